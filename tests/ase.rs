//! The file round trip through a real ase: jampipe's extended XYZ files are read by
//! `ase.io.read(..., format="extxyz")` with the right cell, positions inside it, species
//! and (CD) velocities, and what ase writes back is read by jampipe.
//!
//! Needs Python with ase (`JAMPIPE_PYTHON`, default `python3`); without it the test says
//! so and passes, unless `JAMPIPE_REQUIRE_ASE=1` (set by `.ci/run`, which installs ase in
//! a virtual environment), where it fails.

mod common;

use common::sheared_state;
use jampipe::io::xyz;
use jampipe::physics::State;
use std::process::Command;

fn python() -> String {
    std::env::var("JAMPIPE_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Whether ase can be imported; fails the test when it is required and cannot.
fn have_ase() -> bool {
    let ok = Command::new(python())
        .args(["-c", "import ase"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            std::env::var_os("JAMPIPE_REQUIRE_ASE").is_none(),
            "JAMPIPE_REQUIRE_ASE is set but `{} -c 'import ase'` fails",
            python()
        );
        eprintln!(
            "skipped: no ase for `{}` (set JAMPIPE_PYTHON to a Python with ase)",
            python()
        );
    }
    ok
}

/// ase reads `file`, prints what it found as JSON and writes it back to `back`.
const SCRIPT: &str = r#"
import json, sys
import ase.io
a = ase.io.read(sys.argv[1], format="extxyz")
frac = a.get_scaled_positions(wrap=False)
out = {
    "symbols": a.get_chemical_symbols(),
    "cell": a.cell.array.tolist(),
    "pbc": [bool(p) for p in a.pbc],
    "positions": a.positions.tolist(),
    "frac_min": float(frac[:, :2].min()),
    "frac_max": float(frac[:, :2].max()),
    "arrays": sorted(a.arrays.keys()),
    "velocities": a.get_velocities().tolist() if a.has("momenta") else None,
    "info": {k: str(v) for k, v in a.info.items()},
}
ase.io.write(sys.argv[2], a, format="extxyz")
print(json.dumps(out))
"#;

fn through_ase(text: &str, name: &str) -> (serde_json::Value, String) {
    let dir = tempfile::tempdir().unwrap();
    let (file, back) = (dir.path().join(format!("{name}.xyz")), dir.path().join("back.xyz"));
    std::fs::write(&file, text).unwrap();
    let out = Command::new(python())
        .args(["-c", SCRIPT])
        .arg(&file)
        .arg(&back)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "ase failed on {name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    (v, std::fs::read_to_string(&back).unwrap())
}

/// Largest difference of positions (mod L) and radii between two states in id order.
fn distance(a: &State, b: &State) -> f64 {
    let (a, b) = (a.in_id_order(), b.in_id_order());
    let w = |d: f64| d - (d / a.l).round() * a.l;
    (0..a.n())
        .map(|i| {
            w(a.x[i] - b.x[i])
                .abs()
                .max(w(a.y[i] - b.y[i]).abs())
                .max((a.radius[i] - b.radius[i]).abs())
        })
        .fold(0.0, f64::max)
}

#[test]
fn ase_reads_jampipe_files_and_jampipe_reads_what_ase_writes() {
    if !have_ase() {
        return;
    }
    // A sheared state: strain far from 0, so the cell is tilted and positions in the box
    // frame would fall outside it.
    let s = sheared_state(128, 0.84, 1e-2, 1300, 3);
    assert!(s.gamma.abs() > 0.1, "exercise a tilted cell: gamma = {}", s.gamma);
    let text = xyz::to_string(&s);
    let (v, back) = through_ase(&text, "rd");
    let l = s.l;
    let cell = v["cell"].as_array().unwrap();
    let row = |k: usize| -> Vec<f64> {
        cell[k]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    assert_eq!(row(0), vec![l, 0.0, 0.0]);
    assert!(
        (row(1)[0] - s.gamma * l).abs() < 1e-12 && row(1)[1] == l,
        "{:?}",
        row(1)
    );
    assert_eq!(v["pbc"], serde_json::json!([true, true, false]));
    let symbols: Vec<&str> = v["symbols"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert_eq!(symbols.iter().filter(|&&x| x == "H").count(), 64);
    assert_eq!(symbols.iter().filter(|&&x| x == "He").count(), 64);
    // Inside the declared cell (as OVITO draws it): fractional coordinates in [0, 1).
    let (lo, hi) = (v["frac_min"].as_f64().unwrap(), v["frac_max"].as_f64().unwrap());
    assert!(
        lo >= -1e-12 && hi < 1.0 + 1e-12,
        "fractional coordinates in [{lo}, {hi}]"
    );
    for name in ["radius", "size_class", "pos_box"] {
        assert!(
            v["arrays"].as_array().unwrap().iter().any(|a| a == name),
            "ase kept {name}: {}",
            v["arrays"]
        );
    }
    assert_eq!(v["info"]["strain"].as_str().unwrap().parse::<f64>().unwrap(), s.gamma);
    // What ase writes (8 decimals) reads back to that precision, with the strain.
    let again = xyz::parse(&back, "ase.xyz").unwrap();
    assert!(distance(&again, &s) < 1e-7, "{}", distance(&again, &s));
    assert!((again.gamma - s.gamma).abs() < 1e-12 && (again.gamma_total - s.gamma_total).abs() < 1e-12);
    // And jampipe's own round trip stays exact.
    assert_eq!(xyz::to_string(&xyz::parse(&text, "f").unwrap()), text);

    // CD: ase's velocities (from momenta and masses) are the lab-frame ones.
    let gdot = 1e-2;
    let (ux, uy): (Vec<f64>, Vec<f64>) = (0..s.n())
        .map(|i| (1e-3 * (i % 7) as f64, -1e-3 * (i % 5) as f64))
        .unzip();
    let moving = s.clone().with_velocities(ux, uy).unwrap();
    let (v, back) = through_ase(&xyz::to_string_with_velocities(&moving, gdot), "cd");
    let vel = v["velocities"].as_array().expect("ase sees velocities");
    let m = moving.in_id_order();
    let mut wrapped = m.clone();
    wrapped.wrap_positions();
    for (i, v) in vel.iter().enumerate() {
        let vx = v[0].as_f64().unwrap();
        let want = wrapped.ux[i] + gdot * wrapped.y[i];
        assert!((vx - want).abs() < 1e-12, "particle {i}: v_x {vx} against {want}");
        assert!((v[1].as_f64().unwrap() - wrapped.uy[i]).abs() < 1e-12);
    }
    let again = xyz::parse(&back, "ase.xyz").unwrap();
    let du = (0..m.n())
        .map(|i| (again.in_id_order().ux[i] - m.ux[i]).abs())
        .fold(0.0, f64::max);
    assert!(du < 1e-7 && distance(&again, &moving) < 1e-7, "{du}");
}

/// A file as ase writes it from its own Atoms (no radius column, species H and He, an
/// untilted cell): jampipe takes the radii from the species.
#[test]
fn a_file_made_by_ase_alone_is_read() {
    if !have_ase() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("ase.xyz");
    let script = r#"
import sys
from ase import Atoms
a = Atoms("H2He2", positions=[[1, 1, 0], [3, 1, 0], [1, 3, 0], [3.2, 3.1, 0]], cell=[6, 6, 1], pbc=[True, True, False])
a.write(sys.argv[1], format="extxyz")
"#;
    let out = Command::new(python()).args(["-c", script]).arg(&file).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = xyz::read(&file).unwrap();
    assert_eq!(s.radius, vec![0.5, 0.5, 0.7, 0.7]);
    assert_eq!((s.l, s.gamma), (6.0, 0.0));
    assert!((s.x[3] - 3.2).abs() < 1e-12 && (s.y[3] - 3.1).abs() < 1e-12);
}
