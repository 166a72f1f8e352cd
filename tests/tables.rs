//! Columns of the result tables that the code derives rather than copies, checked against
//! their definitions computed here.

use jampipe::engine::Store;
use jampipe::engine::runner::{self, Options};
use jampipe::results;
use jampipe::study::{Graph, Pipeline};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// One seed of 64 disks at phi = 0.83, two snapshots relaxed (at this seed the first
/// unjams to the floor, the second jams), with positions and floor filled in.
fn study(positions: &str, floor: &str) -> String {
    format!(
        "
study: roundoff
grid: {{n: [64], phi: [0.83], gdot: [1.0e-3]}}
seeds: 1
shear: {{start_strain: 0.2, equilibrate_strain: 0.0, strain: 0.2, snapshot_every: 0.1, sample_every: 0.01}}
relax: {{floor: {floor}, early_stop: false, time_limit: 2.0e4}}
numerics: {{positions: {positions}}}
"
    )
}

/// The rows of `results/<study>/relaxations.csv`, as column -> cell.
fn relaxations(text: &str, dir: &Path) -> Vec<BTreeMap<String, String>> {
    let pipeline = Pipeline::parse(text, "test.yaml").unwrap();
    let g = Graph::expand(&pipeline);
    let store = Store::open(dir).unwrap();
    let stop = AtomicBool::new(false);
    let s = runner::run(&g.stages, &store, &Options::new(2, Some(1)), &stop).unwrap();
    assert!(s.failed.is_empty(), "{:?}", s.failed);
    let out = dir.join("results");
    results::write(&g, &store, &out).unwrap();
    let table = std::fs::read_to_string(out.join("relaxations.csv")).unwrap();
    let mut lines = table.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| header.iter().cloned().zip(l.split(',').map(String::from)).collect())
        .collect()
}

/// 10 ulp of v.
fn ten_ulp(v: f64) -> f64 {
    10.0 * 2f64.powi(v.log2().floor() as i32 - 52)
}

/// The side of the box of n disks at phi (half small, half large: radii 0.5 and 0.7).
fn box_side(n: usize, phi: f64) -> f64 {
    let area = n as f64 / 2.0 * std::f64::consts::PI * (0.5f64.powi(2) + 0.7f64.powi(2));
    (area / phi).sqrt()
}

/// Whether each row's z1_roundoff says what it should: a z_1 measured at a pressure below
/// `limit` (10 ulp of what the positions resolve). Returns the rows' (ending, flag).
fn flags_follow_the_definition(rows: &[BTreeMap<String, String>], limit: f64) -> Vec<(String, bool)> {
    rows.iter()
        .map(|r| {
            let p_end: f64 = r["p_end"].parse().unwrap();
            let want = !r["z1"].is_empty() && p_end < limit;
            assert_eq!(r["z1_roundoff"], want.to_string(), "limit {limit:e}: {r:?}");
            (r["ending"].clone(), want)
        })
        .collect()
}

#[test]
fn z1_roundoff_flags_exactly_the_relaxations_that_ended_below_the_positions_resolution() {
    // Compensated positions resolve a separation to ulp(d) (d = 1.4 for two large disks),
    // plain ones to ulp(L).
    let (fine, plain) = (ten_ulp(1.4), ten_ulp(box_side(64, 0.83)));
    assert!(
        (fine - 2.2e-15).abs() < 1e-16 && (1e-14..1e-13).contains(&plain),
        "{fine} {plain}"
    );
    let cases = [
        // A floor below ulp(d): the relaxation that reaches it is flagged.
        ("compensated", "1.0e-15", fine, [("floor", true), ("jammed", false)]),
        // Between the two limits: flagged only if the plain limit were used.
        ("compensated", "1.0e-14", fine, [("floor", false), ("jammed", false)]),
        ("plain", "1.0e-13", plain, [("floor", false), ("jammed", false)]),
    ];
    for (positions, floor, limit, want) in cases {
        let dir = tempfile::tempdir().unwrap();
        let rows = relaxations(&study(positions, floor), dir.path());
        let got = flags_follow_the_definition(&rows, limit);
        let want: Vec<(String, bool)> = want.iter().map(|(e, f)| (e.to_string(), *f)).collect();
        assert_eq!(got, want, "{positions} positions, floor {floor}: {rows:?}");
        if floor == "1.0e-14" {
            let p_end: f64 = rows[0]["p_end"].parse().unwrap();
            assert!(fine < p_end && p_end < plain, "{p_end}");
        }
    }
}
