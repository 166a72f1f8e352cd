//! How the relaxations that end at their time limit count in a study, end to end: a
//! `stuck` one (p fell by less than a factor e over the last half of its run) has no tau_1,
//! is in points.csv's `stuck` count, is left out of tau_a and tau_a_with_partial, and is
//! named in a summary.json warning and the headline's counts.

mod common;

/// N = 128 near phi_J with a limit (2e4 tau_0) too short for the slowest decays and no
/// extension: of its 8 relaxations 2 end stuck, 3 jammed, 2 unfinished (a partial tau_1)
/// and 1 unfinished with its window measured (fitted_unfinished).
const SHORT: &str = "study: stuck
model: rd
grid: {n: [128], phi: [0.84], gdot: [1.0e-4]}
seeds: 2
shear: {start_strain: 0.5, strain: 0.4, snapshot_every: 0.1}
relax: {time_limit: 2.0e4, extend_to: 2.0e4}
";

fn rows(path: &std::path::Path) -> Vec<std::collections::HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row = |l: &str| {
        head.iter()
            .map(|h| h.to_string())
            .zip(l.split(',').map(String::from))
            .collect()
    };
    lines.map(row).collect()
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

#[test]
fn a_stuck_relaxation_is_counted_apart_and_left_out_of_every_mean() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("short.yaml"), SHORT).unwrap();
    let out = common::run_to_end(dir.path(), "short.yaml", "s");
    let said = String::from_utf8_lossy(&out.stderr);
    let results = dir.path().join("s-results/stuck");
    let relaxations = rows(&results.join("relaxations.csv"));
    let ending = |e: &str| relaxations.iter().filter(|r| r["ending"] == e).count();
    assert_eq!(relaxations.len(), 8);
    assert_eq!(
        (ending("stuck"), ending("jammed"), ending("unfinished")),
        (2, 3, 3),
        "{relaxations:?}"
    );
    for r in relaxations.iter().filter(|r| r["ending"] == "stuck") {
        assert_eq!((r["fit"].as_str(), r["tau1"].as_str()), ("stuck", ""), "{r:?}");
        assert!(
            r["z1"].parse::<f64>().unwrap().is_finite(),
            "its network is measured: {r:?}"
        );
    }
    // tau_a: the relaxations whose window was measured; tau_a_with_partial adds the
    // unfinished ones' partial tau_1. Neither has a stuck one.
    let tau = |fits: &[&str]| -> Vec<f64> {
        let counted = relaxations.iter().filter(|r| fits.contains(&r["fit"].as_str()));
        counted.map(|r| r["tau1"].parse().unwrap()).collect()
    };
    let (fitted, partial) = (tau(&["fitted_unfinished"]), tau(&["fitted_unfinished", "unfinished"]));
    assert_eq!((fitted.len(), partial.len()), (1, 3));
    let point = &rows(&results.join("points.csv"))[0];
    let value = |k: &str| point[k].parse::<f64>().unwrap();
    assert_eq!(
        (point["stuck"].as_str(), point["fitted"].as_str()),
        ("2", "1"),
        "{point:?}"
    );
    assert!((value("tau_a") / mean(&fitted) - 1.0).abs() < 1e-12, "{point:?}");
    assert!(
        (value("tau_a_with_partial") / mean(&partial) - 1.0).abs() < 1e-12,
        "{point:?}"
    );
    // Said where a reader of the run and of summary.json looks.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(results.join("summary.json")).unwrap()).unwrap();
    let warned = summary["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|w| w.as_str());
    let stuck: Vec<&str> = warned.filter(|w| w.contains("stuck")).collect();
    assert_eq!(stuck.len(), 1, "{summary}");
    assert!(
        stuck[0].contains("2 of 8 relaxations stuck at the time limit"),
        "{}",
        stuck[0]
    );
    assert!(
        stuck[0].contains("left out of tau_a and tau_a_with_partial"),
        "{}",
        stuck[0]
    );
    assert!(said.contains("2 of 8 relaxations stuck"), "{said}");
    let counts = &summary["headline"][0]["relaxations"];
    assert_eq!(
        (counts["stuck"].as_u64(), counts["count"].as_u64()),
        (Some(2), Some(8)),
        "{counts}"
    );
}
