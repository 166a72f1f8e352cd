//! Precision targets as a user meets them: a study whose pilot misses its targets extends
//! (more strain per seed, then more seeds) until it meets them or its caps stop it; a rerun
//! computes nothing; a run killed during an extension resumes to the same store as one
//! run straight through.

mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Output, Stdio};

/// The study (tests/fixtures/targeted.yaml): one point whose pilot misses its targets.
const STUDY: &str = include_str!("fixtures/targeted.yaml");

use common::jampipe_in as jampipe;

fn run(dir: &Path, store: &str) -> Output {
    common::run_to_end(dir, "p.yaml", store)
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The points.csv row of the study's one point, as (column, value) pairs.
fn point_row(dir: &Path, store: &str) -> std::collections::HashMap<String, String> {
    let text = std::fs::read_to_string(dir.join(format!("{store}-results/targeted/points.csv"))).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    header
        .iter()
        .zip(row)
        .map(|(h, v)| (h.to_string(), v.to_string()))
        .collect()
}

/// Writes `study` as p.yaml and runs it into store "a"; it must have extended its pilot.
fn run_extended(dir: &Path, study: &str) {
    std::fs::write(dir.join("p.yaml"), study).unwrap();
    let out = run(dir, "a");
    assert!(
        stdout(&out).contains("targets: 1 points below their targets extended"),
        "{}",
        stdout(&out)
    );
}

/// The study's summary.json in the results of store `store`.
fn summary(dir: &Path, store: &str) -> serde_json::Value {
    let path = dir.join(format!("{store}-results/targeted/summary.json"));
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// (key, status, payload digest) of every stage of the extended graph.
fn stages(dir: &Path, store: &str) -> Vec<(String, String, String)> {
    common::plan_digests(dir, "p.yaml", store)
}

#[test]
fn a_study_below_its_targets_extends_until_its_caps_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    run_extended(dir.path(), STUDY);
    let row = point_row(dir.path(), "a");
    let (seeds, strain): (usize, f64) = (row["seeds"].parse().unwrap(), row["strain"].parse().unwrap());
    // Extended beyond the pilot (2 seeds x 0.5, strain 1 in all), within the caps (3 x 2.0).
    assert!(
        (2..=3).contains(&seeds) && strain > 1.0 && strain <= 3.0 * 2.0 + 1e-9,
        "{row:?}"
    );
    let status = &row["targets"];
    let summary = summary(dir.path(), "a");
    let point = &summary["targets"][0];
    let figures = summary["figures"].as_array().unwrap();
    assert!(figures.iter().any(|f| f == "targets_error_against_work"), "{figures:?}");
    assert_eq!(point["summary"].as_str().unwrap(), status.trim_matches('"'));
    // The fixture's targets are beyond its caps: stopped by them at their size, with the
    // target missed named.
    assert_eq!(point["status"].as_str(), Some("capped"), "{point}");
    assert_eq!(
        (point["seeds"].as_u64(), point["snapshots_per_seed"].as_u64()),
        (Some(3), Some(8))
    );
    assert!(status.contains("capped: ") && status.contains(" > "), "{status}");
    assert!(
        point["reached"].as_array().unwrap().iter().any(|r| r["met"] == false),
        "{point}"
    );
    // plan says where the point stands; a rerun computes nothing.
    let plan = jampipe(dir.path(), &["plan", "p.yaml", "--store", "a"])
        .output()
        .unwrap();
    let plan = stdout(&plan);
    assert!(
        plan.contains("targets rd n=64 phi=0.8 gdot=1e-2: pilot 2 seeds x 2 snapshots (")
            && plan.contains(" particle-steps), now "),
        "{plan}"
    );
    assert!(plan.contains(" 0 left"), "{plan}");
    // The fixture ends capped at 3 x 8 (tau_a 1.03e-1 > 3.00e-2, the same bytes on every
    // run): plan says which targets the caps stop and the work they ask.
    assert!(
        plan.contains("the caps stop short: 3 x 8: ")
            && plan.contains("where tau_a ")
            && plan.contains(" relaxations ("),
        "{plan}"
    );
    // export and slurm see the extended study: its seeds beyond the pilot's, the growth.
    let export = jampipe(
        dir.path(),
        &["export", "p.yaml", "--store", "a", "--seed", "2", "--out", "s.xyz"],
    )
    .output()
    .unwrap();
    assert!(
        stdout(&export).contains("snapshot 8/8 rd n=64 phi=0.8 gdot=1e-2 seed=2"),
        "{export:?}"
    );
    let store = dir.path().join("a");
    let slurm = jampipe(
        dir.path(),
        &[
            "slurm",
            "p.yaml",
            "--store",
            store.to_str().unwrap(),
            "--workers",
            "2",
            "--dry-run",
        ],
    )
    .output()
    .unwrap();
    assert!(stdout(&slurm).contains("# The pipeline has targets: "), "{slurm:?}");
    // gc keeps every size's stages, the analyses that asked for each extension too.
    let gc = jampipe(dir.path(), &["gc", "--keep", "p.yaml", "--store", "a", "--dry-run"])
        .output()
        .unwrap();
    assert!(stdout(&gc).contains("0 stages or checkpoints"), "{}", stdout(&gc));
    let again = run(dir.path(), "a");
    assert!(stdout(&again).contains("ran 0 stages"), "{}", stdout(&again));
    // A run killed once its first extension has started resumes to the same objects.
    let mut child = jampipe(
        dir.path(),
        &[
            "run",
            "p.yaml",
            "--store",
            "b",
            "--results",
            "b-results",
            "--threads",
            "1",
        ],
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::null())
    .spawn()
    .unwrap();
    let lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let mut extended = false;
    for line in lines {
        if line.unwrap().starts_with("targets: ") {
            extended = true;
            child.kill().unwrap();
            break;
        }
    }
    child.wait().unwrap();
    assert!(extended, "the run extended the pilot");
    // status shows the extension pending, with the errors that asked for it.
    let status = jampipe(dir.path(), &["status", "p.yaml", "--store", "b"])
        .output()
        .unwrap();
    let status = stdout(&status);
    assert!(
        status.contains("targets rd n=64 phi=0.8 gdot=1e-2: ") && status.contains(", pending (tau_a "),
        "{status}"
    );
    // plan prices the extension: the work at the size the stored errors predict, some of it left.
    let plan = jampipe(dir.path(), &["plan", "p.yaml", "--store", "b"])
        .output()
        .unwrap();
    let plan = stdout(&plan);
    let line = plan.lines().find(|l| l.starts_with("targets rd")).unwrap();
    let (_, predicted) = line.split_once("; ").unwrap();
    assert!(
        (predicted.starts_with("predicted to meet them at ") || predicted.starts_with("the caps stop short: "))
            && predicted.contains(" particle-steps (")
            && !predicted.contains("(0 left"),
        "{line}"
    );
    run(dir.path(), "b");
    let (a, b) = (stages(dir.path(), "a"), stages(dir.path(), "b"));
    assert!(
        a.len() > 10 && a.iter().all(|s| s.1 == "done" && !s.2.is_empty()),
        "{a:?}"
    );
    assert_eq!(a, b, "the same stages with the same payloads");
    let compared = common::assert_same_results(&dir.path().join("a-results"), &dir.path().join("b-results"));
    assert!(compared >= 8, "{compared} result files compared");
    // Two runs at once on one store (as two workers) extend the same way.
    let args = [
        "run",
        "p.yaml",
        "--store",
        "c",
        "--results",
        "c-results",
        "--threads",
        "1",
        "--jobs",
        "1",
        "-q",
    ];
    let spawn = || jampipe(dir.path(), &args).stderr(Stdio::null()).spawn().unwrap();
    let two = [spawn(), spawn()];
    for mut child in two {
        assert!(child.wait().unwrap().success());
    }
    assert_eq!(
        stages(dir.path(), "c"),
        a,
        "two runs on one store reach the same stages and payloads"
    );
}

#[test]
fn a_point_that_meets_its_targets_in_the_pilot_is_not_extended() {
    let dir = tempfile::tempdir().unwrap();
    let loose = STUDY.replace("tau_a: 0.03, eta_p: 0.04", "eta_p: 1.0");
    std::fs::write(dir.path().join("p.yaml"), loose).unwrap();
    let out = run(dir.path(), "a");
    assert!(!stdout(&out).contains("targets: "), "{}", stdout(&out));
    let row = point_row(dir.path(), "a");
    assert_eq!(
        (row["seeds"].as_str(), row["targets"].as_str()),
        ("2", "met"),
        "{row:?}"
    );
}

#[test]
fn a_point_that_misses_its_targets_in_the_pilot_extends_until_it_meets_them() {
    let dir = tempfile::tempdir().unwrap();
    // tau_a to 12 %: the pilot's 34 % asks for 4x the work at most, 2 x 8 reaches 11.6 %.
    let reachable = STUDY.replace("tau_a: 0.03, eta_p: 0.04", "tau_a: 0.12, eta_p: 0.04");
    run_extended(dir.path(), &reachable);
    let row = point_row(dir.path(), "a");
    assert_eq!(row["targets"], "met", "{row:?}");
    let summary = summary(dir.path(), "a");
    let point = &summary["targets"][0];
    let history = point["history"].as_array().unwrap();
    assert!(history.len() >= 2, "extended at least once: {point}");
    let (first, last) = (
        &history[0]["errors"]["tau_a"],
        &history[history.len() - 1]["errors"]["tau_a"],
    );
    assert!(
        first.as_f64().unwrap() > 0.12 && last.as_f64().unwrap() <= 0.12,
        "{point}"
    );
    assert!(
        point["reached"].as_array().unwrap().iter().all(|r| r["met"] == true),
        "{point}"
    );
    let again = run(dir.path(), "a");
    assert!(stdout(&again).contains("ran 0 stages"), "{}", stdout(&again));
}

#[test]
fn plan_prices_generous_caps_without_building_them() {
    // Caps of 100 seeds x 800 snapshots (80 000 relaxations, the most a point's caps may
    // ask is 1e5): plan used to expand the study at its predicted size, seconds to minutes
    // and gigabytes; now it prices the growth from the pilot's stages.
    let dir = tempfile::tempdir().unwrap();
    // tau_a to 0.1 % asks far more than the caps: they are priced.
    let generous = STUDY
        .replace("max_seeds: 3, max_strain: 2.0", "max_seeds: 100, max_strain: 200")
        .replace("tau_a: 0.03", "tau_a: 0.001");
    assert_ne!(generous, STUDY);
    let pilot: String = STUDY
        .lines()
        .filter(|l| !l.starts_with("targets:"))
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dir.path().join("pilot.yaml"), pilot).unwrap();
    common::run_to_end(dir.path(), "pilot.yaml", "a");
    std::fs::write(dir.path().join("p.yaml"), generous).unwrap();
    let started = std::time::Instant::now();
    let out = jampipe(dir.path(), &["plan", "p.yaml", "--store", "a"])
        .output()
        .unwrap();
    let said = stdout(&out);
    assert!(out.status.success(), "{said}{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        started.elapsed().as_secs_f64() < 5.0,
        "plan took {:?}",
        started.elapsed()
    );
    let line = said
        .lines()
        .find(|l| l.starts_with("targets "))
        .expect("a targets line");
    // The pilot's 2 x 2 is done; the prediction is priced in particle-steps and core time.
    assert!(line.contains("pilot 2 seeds x 2 snapshots"), "{line}");
    assert!(line.contains("the caps stop short: 100 x 800"), "{line}");
    assert!(
        line.matches("particle-steps").count() >= 3 && line.contains("core-"),
        "{line}"
    );
}

#[test]
fn gc_keeps_an_extension_whose_analyses_cannot_be_read_and_plan_deletes_nothing() {
    // Issue 44: with an analysis setting edited (min_points: 6 re-keys every analysis),
    // the reach fell back to the pilot and `gc --keep --force` removed 46 of 56 stages.
    let dir = tempfile::tempdir().unwrap();
    run_extended(dir.path(), STUDY);
    let objects = || common::files_under(&dir.path().join("a/objects")).len();
    let before = objects();
    let edited = STUDY.replace("relax: {}", "relax: {min_points: 6}");
    assert_ne!(edited, STUDY);
    std::fs::write(dir.path().join("q.yaml"), &edited).unwrap();
    let gc = jampipe(dir.path(), &["gc", "--keep", "q.yaml", "--store", "a", "--force"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&gc.stderr);
    assert_eq!(gc.status.code(), Some(2), "{said}");
    assert!(
        said.contains("extend the targeted study") && said.contains("jampipe run q.yaml"),
        "{said}"
    );
    assert_eq!(objects(), before, "nothing removed");
    // A corrupt analysis: plan (which only reads) reports it and leaves it for the next run.
    // The pilot's analysis, which plan reads to derive the extension.
    let out = jampipe(dir.path(), &["plan", "p.yaml", "--json", "--store", "a"])
        .output()
        .unwrap();
    let stages: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let analysis = (stages.as_array().unwrap().iter())
        .find(|s| s["kind"] == "analyze" && s["status"] == "done")
        .map(|s| s["key"].as_str().unwrap().to_string())
        .unwrap();
    let payload = dir
        .path()
        .join(format!("a/objects/{}/{analysis}/payload.zst", &analysis[..2]));
    assert!(payload.exists(), "{}", payload.display());
    std::fs::write(&payload, b"not zstd").unwrap();
    let plan = jampipe(dir.path(), &["plan", "p.yaml", "--store", "a"])
        .output()
        .unwrap();
    let warned = String::from_utf8_lossy(&plan.stderr);
    assert!(plan.status.success(), "{warned}");
    assert!(warned.contains("left in place"), "plan read the analysis: {warned}");
    assert!(payload.exists(), "plan removed a stored object");
    assert_eq!(objects(), before);
}
