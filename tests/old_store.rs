//! A store written by the previous version (commit 60cd817: payload format 5, relax stage
//! version 3), kept in tests/fixtures/format5/store: this version uses its preparation
//! and shear objects as they are (their keys did not change), recomputes what changed
//! (relaxations: stage version 4; the analyses), and writes the results a fresh store
//! gives, byte for byte but for the times.

mod common;

use jampipe::engine::Store;
use jampipe::engine::runner::{self, Options, Summary};
use jampipe::results;
use jampipe::study::{Graph, Kind, Pipeline};
use std::path::Path;
use std::sync::atomic::AtomicBool;

const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/format5");

fn graph() -> Graph {
    let text = std::fs::read_to_string(Path::new(FIXTURE).join("study.yaml")).unwrap();
    Graph::expand(&Pipeline::parse(&text, "study.yaml").unwrap())
}

/// Runs the study on the store in `dir` and writes its results to dir/results.
fn run(dir: &Path) -> Summary {
    let g = graph();
    let store = Store::open(dir).unwrap();
    let stop = AtomicBool::new(false);
    let s = runner::run(&g.stages, &store, &Options::new(2, Some(1)), &stop).unwrap();
    assert!(s.failed.is_empty(), "{:?}", s.failed);
    results::write(&g, &store, &dir.join("results")).unwrap();
    s
}

#[test]
fn the_previous_versions_store_is_read_back() {
    let old = tempfile::tempdir().unwrap();
    common::copy_tree(&Path::new(FIXTURE).join("store"), old.path());
    let stored_before = common::files_under(&old.path().join("objects")).len();
    let s = run(old.path());
    let fresh = tempfile::tempdir().unwrap();
    let all = run(fresh.path());
    let g = graph();
    let kind_of = |label: &str| g.stages.iter().find(|t| t.label == *label).unwrap().kind;
    let ran: Vec<String> = s.ran.iter().map(|(_, label, _)| label.clone()).collect();
    // Only relaxations and analyses ran again: init, equilibration and snapshots were read.
    assert!(s.reused > 0, "nothing of the old store was used: {ran:?}");
    for label in &ran {
        assert!(
            matches!(kind_of(label), Kind::Relax | Kind::Analyze | Kind::Fit),
            "{label} was recomputed"
        );
    }
    assert!(ran.iter().any(|l| kind_of(l) == Kind::Relax), "{ran:?}");
    assert_eq!(s.reused + s.ran.len(), all.ran.len(), "{ran:?}");
    eprintln!("read back {} stages of the old store, recomputed {ran:?}", s.reused);
    assert!(stored_before > 0);
    let compared = common::assert_same_results(&old.path().join("results"), &fresh.path().join("results"));
    assert!(compared > 5, "{compared} files compared");
}
