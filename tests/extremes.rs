//! Stiff and extreme cases, through the command line as a user meets them: each runs
//! correctly, or stops with a one-line error naming the value; no output file or JSON
//! field ever holds NaN or infinity.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `jampipe` with the words of `line` (paths in temporary directories hold no spaces).
fn jampipe(line: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_jampipe"))
        .args(line.split_whitespace())
        .env_remove("JAMPIPE_STORE")
        .output()
        .unwrap()
}

fn ok(line: &str) -> Output {
    let o = jampipe(line);
    assert!(o.status.success(), "{line}: {}", String::from_utf8_lossy(&o.stderr));
    o
}

/// A state of `n` disks at phi = 0.83 sheared to strain 0.5 at gdot = 1e-3.
fn sheared(dir: &Path, n: usize) -> PathBuf {
    let out = dir.join(format!("sheared{n}.xyz"));
    ok(&format!(
        "simulate --n {n} --phi 0.83 --gdot 1e-3 --strain 0.5 --out {}",
        out.display()
    ));
    out
}

/// Panics when a file or text holds a non-finite number.
fn all_finite(what: &str, text: &str) {
    for word in text.split(|c: char| c.is_whitespace() || c == ',' || c == '"' || c == ':' || c == '=') {
        let w = word.to_ascii_lowercase();
        assert!(
            !(w == "nan" || w == "inf" || w == "-inf" || w == "infinity"),
            "{what} holds {word}"
        );
    }
}

fn file_finite(path: &Path) {
    all_finite(&path.display().to_string(), &std::fs::read_to_string(path).unwrap());
}

/// The keys of a JSON object tree whose value is null. serde_json writes NaN and inf as
/// null, so a non-finite number shows only as a null where a number belongs.
fn nulls(v: &serde_json::Value, at: &str, found: &mut Vec<String>) {
    match v {
        serde_json::Value::Null => found.push(at.to_string()),
        serde_json::Value::Object(m) => m.iter().for_each(|(k, x)| nulls(x, k, found)),
        serde_json::Value::Array(a) => a.iter().for_each(|x| nulls(x, at, found)),
        _ => {}
    }
}

/// Fields a relaxation leaves undefined without a rigid core: at the end (the first three)
/// or at the start (the last).
const CORE: [&str; 4] = ["z1", "dz1", "dz1_paper", "z1_start"];
/// Fields defined only for a fitted decay.
const FIT: [&str; 7] = [
    "tau1",
    "tau1_err",
    "tau_spec",
    "fit_points",
    "fit_t_start",
    "fit_t_end",
    "fit_max_deviation",
];

/// Fields defined only for a jammed relaxation (its minimum).
const MINIMUM: [&str; 2] = ["hessian_min", "force_residual"];

/// The relaxation's JSON: every number finite, null only where a value is undefined (a
/// fitted decay has every fit field, a jammed one its minimum's, one that met negative
/// curvature its time near saddles; cpu_seconds is null outside a pipeline).
fn relax_json(file: &Path) -> serde_json::Value {
    let o = ok(&format!("relax {} --json --time-limit 20000", file.display()));
    let text = String::from_utf8(o.stdout).unwrap();
    all_finite("relax --json", &text);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let fitted = v["fit"] == "fitted";
    let jammed = v["jammed"] == true;
    let unstable = v["unstable_looks"].as_u64().unwrap() > 0;
    // z_1 is undefined exactly where every disk is a rattler (no rigid core): a null z_1
    // with a core is a NaN, and fails.
    let n: u64 = std::fs::read_to_string(file)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    let no_core_end = v["rattlers"].as_u64() == Some(n);
    let no_core_start = v["rattlers_start"].as_u64() == Some(n);
    let mut found = Vec::new();
    nulls(&v, "", &mut found);
    found.retain(|k| {
        let k = k.as_str();
        !((no_core_end && CORE[..3].contains(&k))
            || (no_core_start && k == CORE[3])
            || k == "cpu_seconds"
            || k == "stop_certificate"
            || k == "last_look"
            || (!fitted && FIT.contains(&k))
            || (!jammed && MINIMUM.contains(&k))
            || (!unstable && k == "unstable_time"))
    });
    assert!(
        found.is_empty(),
        "relax --json: null (NaN or inf?) at {found:?}: {text}"
    );
    v
}

/// measure's JSON: no null at all (every quantity of a state is defined).
fn measure_json(text: &str) {
    all_finite("measure", text);
    let mut found = Vec::new();
    nulls(&serde_json::from_str(text).unwrap(), "", &mut found);
    assert!(
        found.is_empty(),
        "measure --json: null (NaN or inf?) at {found:?}: {text}"
    );
}

/// Exit code 1 and one line on stderr that names each of `names`.
fn one_line_error(o: &Output, names: &[&str]) {
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{err}");
    for n in names {
        assert!(lines[0].contains(n), "{n} not in: {}", lines[0]);
    }
}

#[test]
fn a_pair_at_full_overlap_has_finite_forces_and_relaxes() {
    let dir = tempfile::tempdir().unwrap();
    let start = sheared(dir.path(), 16);
    // Put disk 1 exactly on disk 0 (both columns: the position in the cell and pos_box).
    let text = std::fs::read_to_string(&start).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let a: Vec<String> = lines[2].split_whitespace().map(String::from).collect();
    let mut b: Vec<String> = lines[3].split_whitespace().map(String::from).collect();
    for k in [1, 2, 6, 7] {
        b[k] = a[k].clone();
    }
    lines[3] = b.join(" ");
    let overlap = dir.path().join("overlap.xyz");
    std::fs::write(&overlap, lines.join("\n") + "\n").unwrap();
    let m = ok(&format!("measure {} --json", overlap.display()));
    measure_json(&String::from_utf8_lossy(&m.stdout));
    let out = dir.path().join("after.xyz");
    ok(&format!(
        "simulate --config {} --gdot 1e-3 --steps 200 --out {}",
        overlap.display(),
        out.display()
    ));
    file_finite(&out);
    let r = relax_json(&overlap);
    assert!(r["steps"].as_u64().unwrap() > 0);
}

#[test]
fn phi_095_shears_and_its_relaxation_is_jammed() {
    let dir = tempfile::tempdir().unwrap();
    let (out, trace) = (dir.path().join("dense.xyz"), dir.path().join("dense.csv"));
    ok(&format!(
        "simulate --n 256 --phi 0.95 --gdot 1e-3 --steps 2000 --trace {} --every 100 --out {}",
        trace.display(),
        out.display()
    ));
    file_finite(&out);
    file_finite(&trace);
    let r = relax_json(&out);
    assert_eq!(r["ending"], "jammed", "{r}");
    assert!(r["z1"].as_f64().unwrap() > 4.0, "{r}");
}

#[test]
fn sixteen_disks_run_and_relax() {
    let dir = tempfile::tempdir().unwrap();
    let out = sheared(dir.path(), 16);
    file_finite(&out);
    let r = relax_json(&out);
    assert!(r["ending"].is_string() && r["steps"].as_u64().unwrap() > 0, "{r}");
    // Below 16 is refused, naming the value.
    let o = jampipe("simulate --n 14 --phi 0.83 --steps 1");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("14"));
}

#[test]
fn a_million_disks_take_a_few_steps() {
    // 2^20 disks from a random start at phi = 0.83: memory and the cell grid at that size,
    // the stability check's Lanczos estimate included (most of the 10-20 s).
    let dir = tempfile::tempdir().unwrap();
    let trace = dir.path().join("big.csv");
    ok(&format!(
        "simulate --n 1048576 --phi 0.83 --gdot 1e-3 --steps 2 --trace {} --every 1",
        trace.display()
    ));
    file_finite(&trace);
    let text = std::fs::read_to_string(&trace).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 3);
    // The overdamped dynamics lowers the energy of a random start.
    assert!(rows[2][3] < rows[0][3], "{text}");
}

#[test]
fn the_highest_shear_rate_runs_and_a_far_higher_one_fails_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let (out, trace) = (dir.path().join("fast.xyz"), dir.path().join("fast.csv"));
    ok(&format!(
        "simulate --n 256 --phi 0.83 --gdot 0.1 --strain 2 --trace {} --every 10 --out {}",
        trace.display(),
        out.display()
    ));
    file_finite(&out);
    file_finite(&trace);
    // Far beyond: the disks outrun the neighbour list in one step, and the run says so.
    let o = jampipe(&format!(
        "simulate --n 256 --phi 0.83 --gdot 5 --steps 1 --out {}",
        out.display()
    ));
    one_line_error(&o, &["gdot = 5", "unstable"]);
}

#[test]
fn a_relaxation_that_ends_without_contacts_reports_no_core() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("dilute.xyz");
    ok(&format!(
        "simulate --n 256 --phi 0.5 --gdot 1e-3 --steps 100 --out {}",
        out.display()
    ));
    let r = relax_json(&out);
    assert_eq!(r["ending"], "floor", "{r}");
    assert!(r["z1"].is_null() && r["dz1"].is_null(), "no rigid core: {r}");
    assert_eq!(r["rattlers"], 256);
    let relaxed = dir.path().join("relaxed.xyz");
    ok(&format!("relax {} --out {}", out.display(), relaxed.display()));
    file_finite(&relaxed);
    let m = ok(&format!("measure {} --json", relaxed.display()));
    // What overlaps are left at the floor are a few e-14 deep and hold no rigid core.
    let v: serde_json::Value = serde_json::from_slice(&m.stdout).unwrap();
    // Every disk a rattler: z of the core is undefined, null (as the CSVs leave z_1 empty).
    assert_eq!(v["rattlers"].as_u64(), Some(256), "{v}");
    assert!(v["z_no_rattlers"].is_null(), "{v}");
    assert!(v["pressure"].as_f64().unwrap() < 1e-13, "{v}");
}

#[test]
fn cd_with_a_tiny_mass_is_refused_naming_it_and_a_large_mass_runs() {
    let dir = tempfile::tempdir().unwrap();
    let (out, trace) = (dir.path().join("heavy.xyz"), dir.path().join("heavy.csv"));
    let cd = "simulate --n 256 --phi 0.83 --model cd --gdot 1e-3";
    let o = jampipe(&format!("{cd} --mass 0.01 --steps 100 --out {}", out.display()));
    one_line_error(&o, &["m = 0.01", "dt = 0.2", "dt must be at most"]);
    assert!(!out.exists(), "nothing written after the error");
    ok(&format!(
        "{cd} --mass 100 --steps 2000 --trace {} --every 100 --out {}",
        trace.display(),
        out.display()
    ));
    file_finite(&out);
    file_finite(&trace);
    // A tiny mass is stable at a step it allows.
    ok(&format!(
        "simulate --config {} --model cd --mass 0.01 --dt 0.001 --gdot 1e-3 --steps 200 --trace {} --every 50",
        out.display(),
        trace.display()
    ));
    file_finite(&trace);
}
