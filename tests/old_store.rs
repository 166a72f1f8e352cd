//! Stores written by earlier versions, kept in tests/fixtures/formatN/store: commit 60cd817
//! (payload format 5, relax stage version 3), b06846e (payload format 6, analyze 7) and
//! e187a58 (payload format 7, relax 4, analyze 9). This version uses their objects whose
//! keys did not change as they are, recomputes what changed (the relaxations, now stage
//! version 6, and the analyses), and writes the results a fresh store gives, byte for
//! byte but for the times and the digests of the old objects it read.

mod common;

use jampipe::engine::Store;
use jampipe::engine::runner::{self, Options, Summary};
use jampipe::results;
use jampipe::study::{Graph, Kind, Pipeline};
use std::path::Path;
use std::sync::atomic::AtomicBool;

fn fixture(format: u32) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/fixtures/format{format}"))
}

fn graph(fixture: &Path) -> Graph {
    let text = std::fs::read_to_string(fixture.join("study.yaml")).unwrap();
    Graph::expand(&Pipeline::parse(&text, "study.yaml").unwrap())
}

/// Runs the study of `fixture` on the store in `dir` and writes its results to dir/results.
fn run(fixture: &Path, dir: &Path) -> Summary {
    let g = graph(fixture);
    let store = Store::open(dir).unwrap();
    let stop = AtomicBool::new(false);
    let s = runner::run(&g.stages, &store, &Options::new(2, Some(1)), &stop).unwrap();
    assert!(s.failed.is_empty(), "{:?}", s.failed);
    results::write(&g, &store, &dir.join("results")).unwrap();
    s
}

/// Runs the study of the fixture of `format` on a copy of its store and on an empty one;
/// returns the kinds of stage recomputed on the copy.
fn read_back(format: u32) -> Vec<Kind> {
    let fixture = fixture(format);
    let old = tempfile::tempdir().unwrap();
    common::copy_tree(&fixture.join("store"), old.path());
    let stored_before = common::files_under(&old.path().join("objects")).len();
    let s = run(&fixture, old.path());
    let fresh = tempfile::tempdir().unwrap();
    let all = run(&fixture, fresh.path());
    let g = graph(&fixture);
    let kind_of = |label: &str| g.stages.iter().find(|t| t.label == *label).unwrap().kind;
    let ran: Vec<String> = s.ran.iter().map(|(_, label, _)| label.clone()).collect();
    assert!(s.reused > 0, "nothing of the old store was used: {ran:?}");
    assert_eq!(s.reused + s.ran.len(), all.ran.len(), "{ran:?}");
    eprintln!(
        "read back {} stages of the format-{format} store, recomputed {ran:?}",
        s.reused
    );
    assert!(stored_before > 0);
    // The digests file lists each stored object's digest: an object of an older payload
    // format keeps its own bytes' (read as an upgraded payload, never rewritten), so only
    // the stages recomputed here share the fresh store's digests.
    let (old_digests, fresh_digests) = (digests_of(old.path()), digests_of(fresh.path()));
    assert_eq!(old_digests.len(), fresh_digests.len());
    for ((kind, key, digest), fresh) in old_digests.iter().zip(&fresh_digests) {
        assert_eq!((kind, key), (&fresh.0, &fresh.1));
        if ran
            .iter()
            .any(|l| g.get(&jampipe::engine::Key::from_hex(key).unwrap()).unwrap().label == *l)
        {
            assert_eq!(digest, &fresh.2, "{kind} {key}");
        }
    }
    let compared = common::assert_same_results(&old.path().join("results"), &fresh.path().join("results"));
    assert!(compared > 5, "{compared} files compared");
    let mut kinds: Vec<Kind> = ran.iter().map(|l| kind_of(l)).collect();
    kinds.sort();
    kinds.dedup();
    kinds
}

/// The rows of the digests file of the results in `dir`, which it then removes.
fn digests_of(dir: &Path) -> Vec<(String, String, String)> {
    let path = dir.join("results/digests");
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            (c[0].to_string(), c[1].to_string(), c[2].to_string())
        })
        .collect()
}

#[test]
fn the_format_5_store_is_read_back() {
    // Init, equilibration and snapshots were read; relaxations (relax 4) and analyses ran.
    assert_eq!(read_back(5), [Kind::Relax, Kind::Analyze, Kind::Fit]);
}

#[test]
fn the_format_6_store_is_read_back() {
    // Init, equilibration and snapshots were read; relaxations (relax 5) and analyses ran.
    assert_eq!(read_back(6), [Kind::Relax, Kind::Analyze, Kind::Fit]);
}

#[test]
fn the_format_7_store_is_read_back() {
    // Format 7 objects have this format's layout: read as they are. Relaxations (relax 5,
    // whose curves keep the tops of rises between grid points) and analyses ran.
    assert_eq!(read_back(7), [Kind::Relax, Kind::Analyze, Kind::Fit]);
}
