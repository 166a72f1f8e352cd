//! `jampipe verify`: a published study (its digests file, no store) checked by recomputing
//! its stages in a fresh store, and a tampered digest caught.

mod common;

use common::{jampipe_in, run_to_end};
use std::path::Path;

/// One seed of 64 disks with two relaxations (one extended past a short limit).
const STUDY: &str = "study: published
grid: {n: [64], phi: [0.82], gdot: [1.0e-3]}
seeds: 1
shear: {start_strain: 0.5, equilibrate_strain: 0.2, strain: 0.2, snapshot_every: 0.1}
relax: {time_limit: 200.0, extend_to: 2.0e4, floor: 1.0e-12}
";

/// The rows (kind, key, digest) of a digests file.
fn rows(path: &Path) -> Vec<(String, String, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("kind,key,digest"));
    lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            (c[0].to_string(), c[1].to_string(), c[2].to_string())
        })
        .collect()
}

fn verify(dir: &Path, digests: &str, store: &str, stages: &[&str]) -> std::process::Output {
    let mut args = vec!["verify", "p.yaml", "--digests", digests, "--store", store, "--stages"];
    args.extend_from_slice(stages);
    jampipe_in(dir, &args).output().unwrap()
}

#[test]
fn a_published_study_verifies_in_a_fresh_store_and_a_tampered_digest_fails() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("p.yaml"), STUDY).unwrap();
    run_to_end(dir.path(), "p.yaml", "store");
    let published = dir.path().join("store-results/published/digests");
    let all = rows(&published);
    // Every stage of the study: init, equilibrate, 2 snapshots, 2 relaxations with their
    // extensions (to 2000 and 2e4), analyze, fit.
    assert_eq!(all.len(), 12, "{all:?}");
    let kinds: Vec<&str> = all.iter().map(|r| r.0.as_str()).collect();
    assert_eq!(kinds.iter().filter(|k| **k == "relax").count(), 6);
    // The relaxations table names each row's (last) stage and its digest.
    let table = std::fs::read_to_string(dir.path().join("store-results/published/relaxations.csv")).unwrap();
    let head: Vec<&str> = table.lines().next().unwrap().split(',').collect();
    let (k, d) = (
        head.iter().position(|c| *c == "key").unwrap(),
        head.iter().position(|c| *c == "digest").unwrap(),
    );
    let row: Vec<&str> = table.lines().nth(1).unwrap().split(',').collect();
    assert!(all.iter().any(|r| r.1 == row[k] && r.2 == row[d]), "{row:?}");
    // The second relaxation's last stage, by a prefix, in a store that has nothing: its
    // snapshots, the first relaxation's stages and its own are computed on the way.
    let relax = &row[k][..16];
    let init = &all[0].1[..12];
    let out = verify(dir.path(), published.to_str().unwrap(), "fresh", &[init, relax]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{said}{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(said.matches("recomputed in").count(), 2, "{said}");
    assert!(said.contains("every digest equals the published one"), "{said}");
    assert!(!said.contains("DIFFERS"), "{said}");
    // A digest changed by one character: exit 1, naming the stage.
    let text = std::fs::read_to_string(&published).unwrap();
    let digest = &all[0].2;
    let flipped = format!("{}{}", if digest.starts_with('0') { "1" } else { "0" }, &digest[1..]);
    let tampered = dir.path().join("tampered");
    std::fs::write(&tampered, text.replace(digest.as_str(), &flipped)).unwrap();
    let out = verify(dir.path(), tampered.to_str().unwrap(), "fresh", &[init]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{said}");
    assert!(said.contains(&format!("DIFFERS (here {}", &digest[..12])), "{said}");
    // Bad input: an unknown key, a file that is no digests file (exit 2, before any work).
    let out = verify(dir.path(), published.to_str().unwrap(), "fresh", &["ffffffffffff"]);
    assert_eq!(out.status.code(), Some(2));
    let out = verify(dir.path(), "p.yaml", "fresh", &[init]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a digests file"));
}

#[test]
fn a_sample_of_the_cheapest_stages_verifies() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("p.yaml"), STUDY).unwrap();
    run_to_end(dir.path(), "p.yaml", "store");
    let published = "store-results/published/digests";
    let args = [
        "verify",
        "p.yaml",
        "--digests",
        published,
        "--store",
        "fresh",
        "--sample",
        "2",
        "--cheapest",
    ];
    let out = jampipe_in(dir.path(), &args).output().unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{said}{}", String::from_utf8_lossy(&out.stderr));
    // The two cheapest from an empty store: the init stage (no work) and the first
    // equilibration, whose parent init is checked on the way.
    assert_eq!(said.matches("recomputed in").count(), 2, "{said}");
    assert!(said.contains("init") && said.contains("equilibrate"), "{said}");
}
