//! The pipeline's promises, in-process: stable keys, identical results on reruns and
//! thread counts, resumption that changes no bit, reuse when a shear is lengthened, and
//! corruption that is detected and repaired.

mod common;

use jampipe::engine::Store;
use jampipe::engine::exec::{self, Control};
use jampipe::engine::runner::{self, Options, Summary};
use jampipe::engine::task::Parents;
use jampipe::physics::dynamics::Integrator;
use jampipe::results;
use jampipe::study::payload::{self, Payload};
use jampipe::study::{Graph, Kind, Pipeline};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Two seeds of 64 disks; snapshots of 50 steps in segments of 20 (so checkpoints fall
/// mid-stage and segments straddle stage ends).
const TINY: &str = "
study: tiny
grid: {n: [64], phi: [0.82], gdot: [1.0e-2]}
seeds: 2
shear: {start_strain: 0.5, equilibrate_strain: 0.2, strain: 0.4, snapshot_every: 0.1, sample_every: 0.02}
numerics: {segment_steps: 20}
";

fn graph(text: &str) -> Graph {
    Graph::expand(&Pipeline::parse(text, "test.yaml").unwrap())
}

fn run_in(text: &str, dir: &Path, threads: usize) -> Summary {
    let g = graph(text);
    let store = Store::open(dir).unwrap();
    let mut opts = Options::new(2, Some(threads));
    opts.checkpoint_every = Duration::ZERO;
    let stop = AtomicBool::new(false);
    runner::run(&g.stages, &store, &opts, &stop).unwrap()
}

/// (key, payload digest) of every stage of the graph, from the store's manifests.
fn digests(text: &str, dir: &Path) -> Vec<(String, String)> {
    let store = Store::open(dir).unwrap();
    graph(text)
        .stages
        .iter()
        .map(|s| (s.key.hex(), store.manifest(&s.key).expect("finished").digest))
        .collect()
}

fn results_of(text: &str, dir: &Path) -> String {
    let out = dir.join("results");
    results::write(&graph(text), &Store::open(dir).unwrap(), &out).unwrap();
    std::fs::read_to_string(out.join("shear.csv")).unwrap()
}

#[test]
fn keys_are_pinned() {
    // The canonical encoding of the first branch's stages and their keys. A change here
    // invalidates every store: it must come with a stage version bump and say so.
    let g = graph(TINY);
    let b = &g.branches[0];
    let mut text = String::new();
    for key in b.preparation.iter().chain(&b.snapshots[..1]) {
        let s = g.get(key).unwrap();
        text += &format!("{} {}\n{}\n", s.key.hex(), s.label, s.input.encoding());
    }
    insta::with_settings!({snapshot_path => "../snapshots", prepend_module_to_snapshot => false}, {
        insta::assert_snapshot!("pipeline_keys", text);
    });
}

/// The keys of every other stage kind and method: Heun and RKC relaxations, RKC shear
/// (equilibration and snapshot), CD's shear and relaxation, a point's analysis and the
/// fits. A change here orphans users' stores: it must come with a version bump.
#[test]
fn keys_of_every_kind_and_method_are_pinned() {
    let mut text = String::new();
    let mut add = |g: &Graph, keys: &[jampipe::engine::Key]| {
        for key in keys {
            let s = g.get(key).unwrap();
            text += &format!("{} {}\n{}\n", s.key.hex(), s.label, s.input.encoding());
        }
    };
    let with_relax = format!("{TINY}relax: {{}}\n");
    let g = graph(&with_relax);
    // A relaxation's first stage and the one that extends it.
    let last = g.branches[0].relaxations[0];
    let first = g.get(&last).and_then(|s| s.extends()).unwrap();
    add(&g, &[first, last, g.points[0].analysis, g.fits]);
    let rkc = with_relax.replace(
        "numerics: {segment_steps: 20}",
        "numerics: {segment_steps: 20, integrator: rkc, shear_integrator: rkc, shear_tolerance: 3.0e-2}",
    );
    let g = graph(&rkc);
    let b = &g.branches[0];
    add(&g, &[b.preparation[1], b.snapshots[0], b.relaxations[0]]);
    // RKC relaxations by error control (numerics.relax_tolerance).
    let controlled = with_relax.replace(
        "numerics: {segment_steps: 20}",
        "numerics: {segment_steps: 20, integrator: rkc, relax_tolerance: 0.3}",
    );
    let g = graph(&controlled);
    let first = g.get(&g.branches[0].relaxations[0]).and_then(|s| s.extends()).unwrap();
    add(&g, &[first]);
    let cd = with_relax.replace("study: tiny", "study: tiny\nmodel: cd");
    let g = graph(&cd);
    let b = &g.branches[0];
    add(&g, &[*b.preparation.last().unwrap(), b.snapshots[0], b.relaxations[0]]);
    insta::with_settings!({snapshot_path => "../snapshots", prepend_module_to_snapshot => false}, {
        insta::assert_snapshot!("pipeline_keys_of_every_kind", text);
    });
}

#[test]
fn formatting_and_explicit_defaults_change_no_key() {
    let reformatted = "
# the same study, written differently
seeds: [0, 1]            # a list instead of a count
shear:
  sample_every: 2.0e-2
  snapshot_every: 0.10
  strain: 4.0e-1
  equilibrate_strain: 0.2
  start_strain: 5e-1
grid:
  gdot: [0.01]
  phi: [0.820]
  n: [64]
numerics: {segment_steps: 20, skin: 0.3}   # skin 0.3 is the default
dt: 0.2
model: [rd]
study: other-name        # the study name is not part of any key
";
    let keys = |g: Graph| g.stages.iter().map(|s| s.key).collect::<Vec<_>>();
    assert_eq!(keys(graph(TINY)), keys(graph(reformatted)));
}

#[test]
fn snapshot_keys_do_not_depend_on_the_shear_length() {
    let short = graph(TINY);
    let long = graph(&TINY.replace("strain: 0.4", "strain: 0.8"));
    assert_eq!(short.branches[0].snapshots.len(), 4);
    assert_eq!(long.branches[0].snapshots.len(), 8);
    assert_eq!(short.branches[0].snapshots[..], long.branches[0].snapshots[..4]);
}

#[test]
fn an_extra_point_has_its_own_seeds_and_snapshots_and_shares_the_ladder() {
    let text = TINY
        .replace(
            "gdot: [1.0e-2]}",
            "gdot: [1.0e-2], extra: [{n: 64, phi: 0.82, gdot: 2.0e-3, seeds: 1, strain: 0.2}]}",
        )
        .replace("shear: {", "shear: {ladder: [1.0e-2], ");
    let g = graph(text.as_str());
    // The grid point's 2 seeds, then the extra point's one seed with 2 snapshots.
    assert_eq!(g.points.len(), 2);
    assert_eq!(g.branches.len(), 3);
    let (grid, extra) = (&g.branches[0], &g.branches[2]);
    assert_eq!((extra.gdot, extra.seed, extra.snapshots.len()), (2e-3, 0, 2));
    assert_eq!(grid.snapshots.len(), 4);
    // It branches from the steady state at 1e-2 that the grid point's seed 0 reached.
    assert_eq!(extra.preparation[..2], grid.preparation[..2]);
    let same = TINY
        .replace("gdot: [1.0e-2]}", "gdot: [1.0e-2, 2.0e-3]}")
        .replace("shear: {", "shear: {ladder: [1.0e-2], ");
    // The same point in the lists has the same stages, its first two snapshots included.
    let listed = &graph(same.as_str()).branches[2];
    assert_eq!(extra.preparation, listed.preparation);
    assert_eq!(extra.snapshots[..], listed.snapshots[..2]);
}

#[test]
fn a_ladder_is_shared_and_recorded_in_the_keys() {
    let text = TINY
        .replace("gdot: [1.0e-2]", "gdot: [1.0e-2, 2.0e-3]")
        .replace("shear: {", "shear: {ladder: [1.0e-2], ");
    let g = graph(text.as_str());
    let [hi, lo] = [&g.branches[0], &g.branches[2]];
    assert_eq!((hi.gdot, lo.gdot), (1e-2, 2e-3));
    // init, then the rung at 1e-2 (shared with the 1e-2 branch), then 2e-3.
    assert_eq!(lo.preparation.len(), 3);
    assert_eq!(lo.preparation[..2], hi.preparation[..2]);
    let rung = g.get(&lo.preparation[2]).unwrap();
    assert_eq!(rung.parent(), Some(hi.preparation[1]));
    assert_eq!(rung.kind, Kind::Equilibrate);
    // 2 seeds x (init + rung 1e-2 + rung 2e-3 + 2 x 4 snapshots): shared stages appear once;
    // then an analyze stage per point (two rates) and the fit across them.
    assert_eq!(g.stages.len(), 2 * (3 + 8) + 2 + 1);
    assert_eq!(g.points.len(), 2);
    assert_eq!(
        g.get(&g.fits).unwrap().input.parents(),
        [g.points[0].analysis, g.points[1].analysis]
    );
}

#[test]
fn reruns_and_thread_counts_give_identical_objects_and_results() {
    let big = TINY.replace("n: [64]", "n: [600]").replace("seeds: 2", "seeds: 1");
    let (a, b, c) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    let first = run_in(&big, a.path(), 1);
    assert_eq!(first.ran.len(), graph(&big).stages.len());
    run_in(&big, b.path(), 1);
    run_in(&big, c.path(), 2);
    let d = digests(&big, a.path());
    assert_eq!(d, digests(&big, b.path()), "rerun");
    assert_eq!(d, digests(&big, c.path()), "two threads");
    let r = results_of(&big, a.path());
    assert_eq!(r, results_of(&big, b.path()));
    assert_eq!(r, results_of(&big, c.path()));
    assert_eq!(r.lines().count(), 2, "header and one branch:\n{r}");
    // A second run on a full store computes nothing.
    let again = run_in(&big, a.path(), 2);
    assert!(again.ran.is_empty());
    assert_eq!(again.reused, d.len());
}

/// The default relaxation path (compensated Heun) and RKC's, in a study with relaxations
/// and analyses: the same objects and every result file on 1, 2 and 4 threads.
#[test]
fn a_study_with_relaxations_gives_the_same_objects_and_results_on_1_2_and_4_threads() {
    let with_relax = TINY
        .replace("n: [64]", "n: [128]")
        .replace("seeds: 2", "seeds: 1")
        .replace("strain: 0.4, snapshot_every: 0.1", "strain: 0.2, snapshot_every: 0.1")
        .replace("numerics: {", "relax: {floor: 1.0e-9}\nnumerics: {");
    for text in [
        with_relax.clone(),
        with_relax.replace("segment_steps: 20", "segment_steps: 20, integrator: rkc"),
    ] {
        let runs: Vec<tempfile::TempDir> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
        for (dir, threads) in runs.iter().zip([1, 2, 4]) {
            run_in(&text, dir.path(), threads);
            let out = dir.path().join("results");
            results::write(&graph(&text), &Store::open(dir.path()).unwrap(), &out).unwrap();
        }
        let g = graph(&text);
        let relax = g.stages.iter().filter(|s| s.kind == Kind::Relax);
        // Two relaxations, each with the stage that would extend it.
        assert_eq!(relax.clone().count(), 4, "{text}");
        assert_eq!(relax.filter(|s| s.extends().is_none()).count(), 2, "{text}");
        let d = digests(&text, runs[0].path());
        for (dir, threads) in runs.iter().zip([1, 2, 4]).skip(1) {
            assert_eq!(d, digests(&text, dir.path()), "{threads} threads");
            let compared = common::assert_same_results(&runs[0].path().join("results"), &dir.path().join("results"));
            assert!(compared >= 10, "{compared} result files");
        }
    }
}

/// The parent payload of TINY's first equilibration: its init stage's random state.
fn equilibration_parents(g: &Graph) -> Parents<'static> {
    let seed = g.branches[0].preparation[0].seed();
    let state = jampipe::physics::State::random(64, 0.82, seed).unwrap();
    let parent = Payload::Init {
        state: jampipe::protocol::canonical::StateData::of(&state),
    };
    Parents::InMemory(vec![payload::encode(&parent)])
}

#[test]
fn an_interrupted_stage_resumes_to_the_same_bits() {
    let g = graph(TINY);
    let stage = g.get(&g.branches[0].preparation[1]).unwrap();
    assert_eq!(stage.steps(), 250);
    let parents = equilibration_parents(&g);
    let (whole, parts) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let never = AtomicBool::new(false);
    let uninterrupted = exec::run(
        stage,
        &parents,
        &Store::open(whole.path()).unwrap(),
        &Control {
            checkpoint_every: Duration::from_secs(3600),
            stop: &never,
            progress: &|_, _| {},
            resumed: &|_| {},
        },
    )
    .unwrap();
    let store = Store::open(parts.path()).unwrap();
    // Stop twice, at different points: each time the last finished segment is kept.
    for stop_after in [40, 180] {
        let stop = AtomicBool::new(false);
        let progress = |done: u64, _total: u64| {
            if done >= stop_after {
                stop.store(true, Ordering::Relaxed)
            }
        };
        let ctl = Control {
            checkpoint_every: Duration::from_secs(3600),
            stop: &stop,
            progress: &progress,
            resumed: &|_| {},
        };
        let err = exec::run(stage, &parents, &store, &ctl).unwrap_err();
        assert!(matches!(err, jampipe::Error::Interrupted(_)), "{err}");
        assert_eq!(store.checkpoint_progress(&stage.key), Some(stop_after));
    }
    let resumed = exec::run(
        stage,
        &parents,
        &store,
        &Control {
            checkpoint_every: Duration::from_secs(3600),
            stop: &never,
            progress: &|_, _| {},
            resumed: &|_| {},
        },
    )
    .unwrap();
    assert_eq!(resumed.payload, uninterrupted.payload);
}

/// Control of a stage run with checkpoints only when it stops.
fn control<'a>(
    stop: &'a AtomicBool,
    progress: &'a (dyn Fn(u64, u64) + Sync),
    resumed: &'a (dyn Fn(u64) + Sync),
) -> Control<'a> {
    Control {
        checkpoint_every: Duration::from_secs(3600),
        stop,
        progress,
        resumed,
    }
}

/// A checkpoint cut short (a full disk, a copy interrupted) and one of an older layout (a
/// shear checkpoint of format 3, framed and digested as today's) are both refused with a
/// warning: the stage starts over from its parents and ends with the same bits.
#[test]
fn a_truncated_or_old_format_checkpoint_is_refused_and_its_stage_starts_over() {
    let g = graph(TINY);
    let stage = g.get(&g.branches[0].preparation[1]).unwrap();
    let parents = equilibration_parents(&g);
    let never = AtomicBool::new(false);
    let resumed_from = std::sync::Mutex::new(Vec::new());
    let said = |steps: u64| resumed_from.lock().unwrap().push(steps);
    let quiet = |_: u64, _: u64| {};
    let whole = tempfile::tempdir().unwrap();
    let want = exec::run(
        stage,
        &parents,
        &Store::open(whole.path()).unwrap(),
        &control(&never, &quiet, &|_| {}),
    )
    .unwrap();
    let checkpoint_file = |dir: &Path| {
        dir.join("partial")
            .join(stage.key.hex())
            .join(format!("ckpt-{:020}.bin", 100))
    };
    type Spoil<'a> = &'a dyn Fn(&Path, &Store);
    let spoil: [(&str, Spoil); 3] = [
        ("kept as it is", &|_, _| {}),
        ("cut to half its length", &|dir, _| {
            let f = checkpoint_file(dir);
            let bytes = std::fs::read(&f).unwrap();
            std::fs::write(&f, &bytes[..bytes.len() / 2]).unwrap();
        }),
        ("replaced by a format-3 shear checkpoint", &|_, store| {
            let old = postcard::to_stdvec(&(3u32, 100u64)).unwrap();
            store.save_checkpoint(&stage.key, 100, &old).unwrap();
        }),
    ];
    for (how, spoil) in spoil {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        // Interrupted after 100 of its 250 steps: a checkpoint at step 100.
        let stop = AtomicBool::new(false);
        let progress = |done: u64, _total: u64| {
            if done >= 100 {
                stop.store(true, Ordering::Relaxed)
            }
        };
        assert!(exec::run(stage, &parents, &store, &control(&stop, &progress, &|_| {})).is_err());
        assert!(checkpoint_file(dir.path()).exists());
        spoil(dir.path(), &store);
        resumed_from.lock().unwrap().clear();
        let out = exec::run(stage, &parents, &store, &control(&never, &quiet, &said)).unwrap();
        assert_eq!(out.payload, want.payload, "{how}");
        let (expect, announced) = if how == "kept as it is" {
            (100, vec![100])
        } else {
            (0, vec![])
        };
        assert_eq!((out.resumed, out.steps), (expect, stage.steps()), "{how}");
        assert_eq!(*resumed_from.lock().unwrap(), announced, "{how}");
        if expect == 0 {
            assert!(
                !checkpoint_file(dir.path()).exists(),
                "{how}: the refused checkpoint is removed"
            );
        }
    }
}

/// A holder that was thought gone (its stage taken over and published meanwhile) stops
/// at its next segment with the stored result; a checkpoint that does not validate is
/// never announced as resumed from.
#[test]
fn a_stage_stored_meanwhile_stops_its_old_holder_and_a_bad_checkpoint_is_not_resumed() {
    let g = graph(TINY);
    let stage = g.get(&g.branches[0].preparation[1]).unwrap();
    let parents = equilibration_parents(&g);
    let (first, second) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let never = AtomicBool::new(false);
    let quiet = |_: u64, _: u64| {};
    let ctl = |progress: &'static (dyn Fn(u64, u64) + Sync)| Control {
        checkpoint_every: Duration::from_secs(3600),
        stop: &never,
        progress,
        resumed: &|_| {},
    };
    // The taker's result, published in the first store through a plain run.
    run_in(TINY, first.path(), 1);
    let taker = Store::open(first.path()).unwrap().load(&stage.key).unwrap().1;
    let store = Store::open(second.path()).unwrap();
    let (from, to) = (first.path().to_path_buf(), second.path().to_path_buf());
    let publish = move |done: u64, _: u64| {
        if (40..60).contains(&done) {
            common::copy_tree(&from.join("objects"), &to.join("objects"));
        }
    };
    let publish: &'static (dyn Fn(u64, u64) + Sync) = Box::leak(Box::new(publish));
    let out = exec::run(stage, &parents, &store, &ctl(publish)).unwrap();
    assert_eq!(out.payload, taker, "the stored result");
    assert!(
        out.steps < stage.steps(),
        "stopped at {} of {}",
        out.steps,
        stage.steps()
    );
    // A checkpoint file whose name says step 140 but whose bytes are no checkpoint.
    let fresh = tempfile::tempdir().unwrap();
    let store = Store::open(fresh.path()).unwrap();
    let dir = fresh.path().join("partial").join(stage.key.hex());
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(format!("ckpt-{:020}.bin", 140)), b"not a checkpoint").unwrap();
    let announced = std::sync::Mutex::new(Vec::new());
    let said = |steps: u64| announced.lock().unwrap().push(steps);
    let c = Control {
        checkpoint_every: Duration::from_secs(3600),
        stop: &never,
        progress: &quiet,
        resumed: &said,
    };
    let out = exec::run(stage, &parents, &store, &c).unwrap();
    assert_eq!((out.resumed, out.steps), (0, stage.steps()));
    assert!(announced.lock().unwrap().is_empty(), "{:?}", announced.lock().unwrap());
}

#[test]
fn lengthening_the_shear_reuses_every_snapshot() {
    let dir = tempfile::tempdir().unwrap();
    let first = run_in(TINY, dir.path(), 2);
    let longer = TINY.replace("strain: 0.4", "strain: 0.6");
    let second = run_in(&longer, dir.path(), 2);
    // Every simulation stage is reused; the analysis of the point and the fit have new
    // parents, so new keys.
    let analysis = |label: &str| label.starts_with("analyze") || label.starts_with("fit");
    let simulated = first.ran.iter().filter(|(_, label, _)| !analysis(label)).count();
    assert_eq!(first.ran.len() - simulated, 2);
    assert_eq!(second.reused, simulated);
    // Only the two new snapshots of each of the two seeds ran, and the analysis again.
    assert_eq!(second.ran.len(), 4 + 2);
    assert!(second.ran.iter().all(|(_, label, _)| {
        label.starts_with("snapshot 5/6") || label.starts_with("snapshot 6/6") || analysis(label)
    }));
    // And they equal what a fresh run of the longer shear computes.
    let fresh = tempfile::tempdir().unwrap();
    run_in(&longer, fresh.path(), 2);
    assert_eq!(digests(&longer, dir.path()), digests(&longer, fresh.path()));
}

#[test]
fn a_flipped_byte_is_detected_and_the_stage_recomputed() {
    let dir = tempfile::tempdir().unwrap();
    run_in(TINY, dir.path(), 1);
    let before = digests(TINY, dir.path());
    let g = graph(TINY);
    let victim = g.branches[1].snapshots[2];
    let store = Store::open(dir.path()).unwrap();
    let hex = victim.hex();
    let file = dir
        .path()
        .join("objects")
        .join(&hex[..2])
        .join(&hex)
        .join("payload.zst");
    let mut bytes = std::fs::read(&file).unwrap();
    let k = bytes.len() / 2;
    bytes[k] ^= 0x10;
    std::fs::write(&file, bytes).unwrap();
    assert!(store.load(&victim).is_none(), "a corrupt object must not load");
    assert!(!store.has(&victim), "and is moved out of the store");
    let again = run_in(TINY, dir.path(), 1);
    assert_eq!(again.ran.len(), 1, "only the damaged stage is recomputed");
    assert_eq!(again.ran[0].0, victim);
    assert_eq!(digests(TINY, dir.path()), before);
}

#[test]
fn an_unstable_time_step_fails_its_stages_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let text = TINY.replace("study: tiny", "study: tiny\ndt: 0.9");
    let s = run_in(&text, dir.path(), 1);
    assert!(s.ran.iter().all(|(_, l, _)| l.starts_with("init")));
    assert_eq!(s.failed.len(), 2, "{:?}", s.failed);
    assert!(s.failed[0].1.contains("dt = 0.9"), "{}", s.failed[0].1);
    assert!(s.blocked > 0);
    // The failure is remembered, not retried blindly.
    let again = run_in(&text, dir.path(), 1);
    assert!(again.ran.is_empty() && again.failed.len() == 2);
}

#[test]
fn two_publishers_of_one_key_must_agree() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let key = jampipe::engine::Key::digest(b"some stage");
    let manifest = jampipe::engine::store::Manifest {
        key: key.hex(),
        kind: "init".into(),
        version: 1,
        label: "a stage".into(),
        encoding: String::new(),
        params: Default::default(),
        parent: None,
        parents: Vec::new(),
        digest: String::new(),
        payload_bytes: 0,
        stored_bytes: 0,
        particle_steps: 0,
        jampipe_version: String::new(),
        git_commit: String::new(),
        host: String::new(),
        started: String::new(),
        finished: String::new(),
        wall_seconds: 0.0,
        cpu_seconds: 0.0,
        concurrent_stages: 1,
        resumed_particle_steps: 0,
    };
    use jampipe::engine::store::Published;
    assert_eq!(store.publish(manifest.clone(), b"payload").unwrap(), Published::New);
    assert_eq!(
        store.publish(manifest.clone(), b"payload").unwrap(),
        Published::AlreadyThere
    );
    let err = store.publish(manifest, b"other bytes").unwrap_err();
    assert!(matches!(err, jampipe::Error::Determinism(_)), "{err}");
    assert!(err.to_string().contains("determinism bug"), "{err}");
    assert_eq!(store.load(&key).unwrap().1, b"payload", "the first object stays");
}

/// Three densities of 64 disks with relaxations: enough points for every fit to run.
const ANALYZED: &str = "
study: analyzed
grid: {n: [64], phi: [0.76, 0.78, 0.80], gdot: [1.0e-3]}
seeds: 2
shear: {start_strain: 0.5, equilibrate_strain: 0.0, strain: 0.4, snapshot_every: 0.1, sample_every: 0.01}
relax: {}
analysis: {dz_max: 0.5}
";

/// Numbers of a CSV or JSON text rounded to `digits` significant digits.
fn rounded(text: &str, digits: usize) -> String {
    let mut out = String::new();
    let mut token = String::new();
    let flush = |token: &mut String, out: &mut String| {
        match token.parse::<f64>() {
            Ok(v) if token.contains(['.', 'e']) => out.push_str(&format!("{:.*e}", digits - 1, v)),
            _ => out.push_str(token),
        }
        token.clear();
    };
    for c in text.chars() {
        if c.is_ascii_alphanumeric() || c == '.' || c == '-' || c == '+' || c == '_' {
            token.push(c);
        } else {
            flush(&mut token, &mut out);
            out.push(c);
        }
    }
    flush(&mut token, &mut out);
    out
}

/// The stages' CPU seconds (two run at once) add up to no more than the process spent,
/// and cost.csv's error of tau_a shrinks against growing work and CPU time.
fn cost_is_accounted_once(out: &Path, process_cpu: f64) {
    let col = |file: &str, name: &str| -> Vec<f64> {
        let text = std::fs::read_to_string(out.join(file)).unwrap();
        let mut lines = text.lines();
        let i = lines.next().unwrap().split(',').position(|h| h == name).unwrap();
        lines.map(|l| l.split(',').nth(i).unwrap().parse().unwrap()).collect()
    };
    let stages: f64 = col("timings.csv", "cpu_seconds").iter().sum();
    assert!(stages > 0.0 && stages <= process_cpu + 1e-3, "{stages} > {process_cpu}");
    let (work, secs, rel) = (
        col("cost.csv", "particle_steps"),
        col("cost.csv", "cpu_seconds"),
        col("cost.csv", "tau_a_rel_err"),
    );
    let (tau, err) = (col("cost.csv", "tau_a"), col("cost.csv", "tau_a_err"));
    assert!(work.len() >= 2, "cost.csv has steps");
    for i in 0..work.len() {
        assert!((rel[i] - err[i] / tau[i]).abs() <= 1e-12 * rel[i]);
        assert!(secs[i] > 0.0 && secs[i] <= stages);
    }
    // Within one point (rows in order of relaxations), work and seconds only grow.
    let relaxations = col("cost.csv", "relaxations");
    for i in 1..work.len() {
        if relaxations[i] > relaxations[i - 1] {
            assert!(work[i] > work[i - 1] && secs[i] >= secs[i - 1]);
        }
    }
}

/// The cells of a CSV text, as column -> cell per row.
fn csv_rows(text: &str) -> Vec<std::collections::BTreeMap<String, String>> {
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| header.iter().cloned().zip(l.split(',').map(String::from)).collect())
        .collect()
}

/// Each point's tau_a and its error are the mean of the tau_1 of its relaxations with a
/// measured tau_1 (relaxations.csv) and the larger of their standard error and the
/// jackknife error over the groups points.csv names (`jackknife_block` consecutive
/// snapshots of a seed, or the seeds), to the last bits of the CSV.
fn means_are_those_of_the_relaxations(points: &str, relaxations: &str) {
    let relaxations = csv_rows(relaxations);
    for p in csv_rows(points) {
        let block: Option<usize> = p["jackknife_block"].parse().ok();
        let (taus, groups): (Vec<f64>, Vec<(String, usize)>) = relaxations
            .iter()
            .filter(|r| r["phi"] == p["phi"] && r["gdot"] == p["gdot"] && r["n"] == p["n"])
            .filter(|r| r["jammed"] == "false" && r["ending"] != "unfinished")
            .filter_map(|r| {
                let snapshot: usize = r["snapshot"].parse().unwrap();
                let group = (r["seed"].clone(), block.map_or(0, |b| (snapshot - 1) / b));
                Some((r["tau1"].parse::<f64>().ok()?, group))
            })
            .unzip();
        let n = taus.len() as f64;
        let mean = taus.iter().sum::<f64>() / n;
        let var = taus.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let mut labels = groups.clone();
        labels.sort();
        labels.dedup();
        let leave_out: Vec<f64> = labels
            .iter()
            .map(|l| {
                let rest: Vec<f64> = taus
                    .iter()
                    .zip(&groups)
                    .filter(|(_, g)| *g != l)
                    .map(|(t, _)| *t)
                    .collect();
                rest.iter().sum::<f64>() / rest.len() as f64
            })
            .collect();
        let g = labels.len() as f64;
        let m = leave_out.iter().sum::<f64>() / g;
        let grouped = (leave_out.iter().map(|v| (v - m).powi(2)).sum::<f64>() * (g - 1.0) / g).sqrt();
        let expected = (var / n).sqrt().max(grouped);
        let (tau_a, err): (f64, f64) = (p["tau_a"].parse().unwrap(), p["tau_a_err"].parse().unwrap());
        assert_eq!(taus.len().to_string(), p["fitted"], "{p:?}");
        assert!((tau_a - mean).abs() <= 1e-12 * mean, "{tau_a} vs {mean}");
        assert!((err - expected).abs() <= 1e-9 * err, "{err} vs {expected}");
    }
}

/// (beta, its error, amplitude, chi^2 per degree of freedom) of y = A (phi_J - phi)^(-beta) fitted to the points'
/// `column` by weighted least squares of ln y (weights (y / y_err)^2), the error scaled
/// by chi^2 per degree of freedom when above 1.
fn power_law_fit(points: &str, column: &str, phi_j: f64) -> (f64, f64, f64, f64) {
    let (mut s, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut pts = Vec::new();
    for p in csv_rows(points) {
        let phi: f64 = p["phi"].parse().unwrap();
        let y: f64 = p[column].parse().unwrap();
        let e: f64 = p[&format!("{column}_err")].parse().unwrap();
        let (x, y, w) = ((phi_j - phi).ln(), y.ln(), (y / e).powi(2));
        (s, sx, sy, sxx, sxy) = (s + w, sx + w * x, sy + w * y, sxx + w * x * x, sxy + w * x * y);
        pts.push((x, y, w));
    }
    let d = s * sxx - sx * sx;
    let b = (s * sxy - sx * sy) / d;
    let a = (sxx * sy - sx * sxy) / d;
    let chi2: f64 = pts.iter().map(|(x, y, w)| w * (y - a - b * x).powi(2)).sum();
    let per_dof = chi2 / (pts.len() as f64 - 2.0);
    (-b, (per_dof.max(1.0) * s / d).sqrt(), a.exp(), per_dof)
}

/// Every column of the result tables is described in docs/outputs.md (an `X_err` by its
/// `X` and the rule for errors), so the outputs' reference cannot fall behind the files.
fn every_column_is_documented(out: &Path) {
    let docs = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/outputs.md")).unwrap();
    assert!(
        docs.contains("A column `X_err` is the standard error of\n`X`"),
        "the rule for _err columns"
    );
    let mut missing = Vec::new();
    for table in ["shear.csv", "relaxations.csv", "points.csv", "cost.csv", "timings.csv"] {
        let text = std::fs::read_to_string(out.join(table)).unwrap();
        for column in text.lines().next().unwrap().split(',') {
            let base = column.strip_suffix("_err").unwrap_or(column);
            if !docs.contains(&format!("`{column}`")) && !docs.contains(&format!("`{base}`")) {
                missing.push(format!("{table}: {column}"));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "columns docs/outputs.md does not describe: {missing:?}"
    );
}

/// The legend of tau_a against phi says, beside the points, how many relaxations the
/// means rest on: "F of R fitted" summed over the points (one N and rate here).
fn legends_count_the_relaxations(out: &Path, points: &str) {
    let rows = csv_rows(points);
    let sum = |column: &str| rows.iter().map(|r| r[column].parse::<usize>().unwrap()).sum::<usize>();
    let want = format!("{} of {} fitted", sum("fitted"), sum("relaxations"));
    let svg = std::fs::read_to_string(out.join("figures/tau_against_phi.svg")).unwrap();
    assert!(svg.contains(&want), "tau_against_phi.svg does not say {want:?}");
}

#[test]
fn the_analysis_of_a_small_study_is_pinned() {
    let dir = tempfile::tempdir().unwrap();
    let cpu0 = jampipe::engine::sysinfo::cpu_seconds();
    run_in(ANALYZED, dir.path(), 2);
    let cpu = jampipe::engine::sysinfo::cpu_seconds() - cpu0;
    let out = dir.path().join("results");
    results::write(&graph(ANALYZED), &Store::open(dir.path()).unwrap(), &out).unwrap();
    cost_is_accounted_once(&out, cpu);
    every_column_is_documented(&out);
    let points = std::fs::read_to_string(out.join("points.csv")).unwrap();
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert_eq!(points.lines().count(), 4, "a header and three points");
    let mut v: serde_json::Value = serde_json::from_str(&summary).unwrap();
    let relaxations = std::fs::read_to_string(out.join("relaxations.csv")).unwrap();
    means_are_those_of_the_relaxations(&points, &relaxations);
    // The fits of tau_a and tau_diss against phi_J - phi, by the normal equations here. At
    // N = 64 and phi <= 0.80 their exponents are noise (1.6 +- 1.6): the snapshot pins
    // the fits' structure, this the numbers' arithmetic.
    let phi_j = v["phi_j"].as_f64().unwrap();
    for (name, column) in [("tau", "tau_a"), ("tau_diss", "tau_diss")] {
        let fit = &mut v["tau_against_phi_j_minus_phi"][0][name];
        let (beta, beta_err, amplitude, chi2_per_dof) = power_law_fit(&points, column, phi_j);
        let numbers = [
            ("beta", beta),
            ("beta_err", beta_err),
            ("amplitude", amplitude),
            ("chi2_per_dof", chi2_per_dof),
        ];
        for (key, want) in numbers {
            let got = fit[key].as_f64().unwrap();
            assert!((got - want).abs() <= 1e-9 * want.abs(), "{name} {key}: {got} vs {want}");
            fit[key] = serde_json::Value::String("checked".into());
        }
        // The headline's row of this beta is the same fit (at N = 64 its numbers are
        // noise, so the snapshot pins the row's form and these its arithmetic).
        let quantity = format!("beta from {name} (RD)");
        let rows = v["headline"].as_array_mut().unwrap();
        let row = rows.iter_mut().find(|r| r["quantity"] == quantity.as_str()).unwrap();
        for (key, want) in [("value", beta), ("error", beta_err)] {
            let got = row[key].as_f64().unwrap();
            assert!(
                (got - want).abs() <= 1e-9 * want.abs(),
                "{quantity} {key}: {got} vs {want}"
            );
            row[key] = serde_json::Value::String("checked".into());
        }
    }
    // Each listed figure exists as SVG and PNG; one without data (no relaxation of this
    // small study has a rigid core at both ends) is skipped, not drawn empty.
    let drawn: Vec<&str> = v["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    assert!(
        drawn.contains(&"tau_against_phi") && !drawn.contains(&"z1_against_z1_start"),
        "{drawn:?}"
    );
    for name in &drawn {
        for ext in ["svg", "png"] {
            let f = out.join("figures").join(format!("{name}.{ext}"));
            assert!(std::fs::metadata(&f).unwrap().len() > 1000, "{}", f.display());
        }
    }
    legends_count_the_relaxations(&out, &points);
    let summary = serde_json::to_string_pretty(&v).unwrap();
    let text = format!("{}\n{}", rounded(&points, 4), rounded(&summary, 4));
    insta::with_settings!({snapshot_path => "../snapshots", prepend_module_to_snapshot => false, omit_expression => true}, {
        insta::assert_snapshot!("analysis_small_study", text);
    });
}

#[test]
fn a_cd_branch_starts_from_the_rd_state_of_its_grid_point() {
    let text = TINY.replace("study: tiny", "study: tiny\nmodel: [rd, cd]\nmass: 2.0");
    let g = graph(&text);
    let (rd, cd) = (&g.branches[0], &g.branches[2]);
    assert_eq!((rd.model.name(), cd.model.name()), ("rd", "cd"));
    // init and RD's equilibrate from the random start are shared; CD then equilibrates.
    assert_eq!(cd.preparation[..2], rd.preparation[..2]);
    let first_cd = g.get(&cd.preparation[2]).unwrap();
    assert!(first_cd.input.encoding().contains("param model str:\"cd\""));
    assert!(
        first_cd
            .input
            .encoding()
            .contains(&format!("param mass f64:{:016x}", 2.0f64.to_bits()))
    );
    // RD keys are unchanged by adding CD to the study.
    assert_eq!(graph(TINY).branches[0].snapshots, rd.snapshots);
    // And the CD branch runs.
    let dir = tempfile::tempdir().unwrap();
    let s = run_in(&text, dir.path(), 2);
    assert!(s.failed.is_empty(), "{:?}", s.failed);
}

#[test]
fn the_analysis_is_stored_and_keyed_by_its_inputs_and_settings() {
    let dir = tempfile::tempdir().unwrap();
    let first = run_in(ANALYZED, dir.path(), 2);
    let g = graph(ANALYZED);
    // The kinds of stage a run ran, by the first word of their labels.
    let kinds = |s: &Summary| {
        let mut k: Vec<String> = s
            .ran
            .iter()
            .map(|(_, label, _)| label.split(' ').next().unwrap().into())
            .collect();
        k.sort();
        k.dedup();
        k
    };
    assert_eq!(first.failed, vec![]);
    // One analysis per point, over both seeds' snapshots and relaxations, and one fit.
    assert_eq!(g.points.len(), 3);
    let point = g.get(&g.points[0].analysis).unwrap();
    assert_eq!(point.kind, Kind::Analyze);
    assert_eq!(point.input.parents().len(), 2 * (4 + 4));
    assert_eq!(g.get(&g.fits).unwrap().input.parents().len(), 3);
    // The stored fit is what summary.json shows.
    let store = Store::open(dir.path()).unwrap();
    let (_, bytes) = store.load(&g.fits).unwrap();
    let Payload::Fits(fits) = payload::decode::<Payload>(&bytes).unwrap() else {
        panic!("the fit stage holds the fits")
    };
    let out = dir.path().join("results");
    results::write(&g, &store, &out).unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let beta = -fits.tau_against_phi[0].tau.unwrap().exponent;
    assert_eq!(v["tau_against_phi_j_minus_phi"][0]["tau"]["beta"].as_f64(), Some(beta));
    // Another phi_J is another fit, and nothing else; the first fit stays stored.
    let other_phi_j = ANALYZED.replace("{dz_max: 0.5}", "{dz_max: 0.5, phi_j: 0.85}");
    let second = run_in(&other_phi_j, dir.path(), 2);
    assert_eq!(second.ran.len(), 1);
    assert_eq!(kinds(&second), ["fit"]);
    assert!(store.has(&g.fits));
    // Another fit window is another analysis of every point (and so another fit), with
    // no simulation.
    let other_window = ANALYZED.replace("relax: {}", "relax: {fit_max: 1.0e-8}");
    let third = run_in(&other_window, dir.path(), 2);
    assert_eq!(third.ran.len(), 3 + 1);
    assert_eq!(kinds(&third), ["analyze", "fit"]);
}

#[test]
fn a_checkpoint_is_resumed_only_by_its_own_stage() {
    let reference = tempfile::tempdir().unwrap();
    run_in(TINY, reference.path(), 1);
    let g = graph(TINY);
    let (a, b) = (g.branches[0].preparation[1], g.branches[1].preparation[1]);
    let stage = g.get(&a).unwrap();
    let parent = Payload::Init {
        state: jampipe::protocol::canonical::StateData::of(
            &jampipe::physics::State::random(64, 0.82, g.branches[0].preparation[0].seed()).unwrap(),
        ),
    };
    // An interrupted run of stage a leaves its checkpoint at 40 steps.
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let stop = AtomicBool::new(false);
    let progress = |done: u64, _: u64| {
        if done >= 40 {
            stop.store(true, Ordering::Relaxed)
        }
    };
    let ctl = Control {
        checkpoint_every: Duration::from_secs(3600),
        stop: &stop,
        progress: &progress,
        resumed: &|_| {},
    };
    assert!(exec::run(stage, &Parents::InMemory(vec![payload::encode(&parent)]), &store, &ctl).is_err());
    let partial = |k: &jampipe::engine::Key| dir.path().join("partial").join(k.hex());
    let own = partial(&a).join(format!("ckpt-{:020}.bin", 40));
    assert!(own.is_file());
    // Planted: a's checkpoint in b's folder, and a copy of it renamed to claim more steps.
    std::fs::create_dir_all(partial(&b)).unwrap();
    std::fs::copy(&own, partial(&b).join(format!("ckpt-{:020}.bin", 40))).unwrap();
    std::fs::copy(&own, partial(&a).join(format!("ckpt-{:020}.bin", 99_999_999))).unwrap();
    assert_eq!(store.load_checkpoint(&b), None, "another stage's checkpoint is refused");
    assert_eq!(
        store.load_checkpoint(&a).map(|(done, _)| done),
        Some(40),
        "a renamed one too"
    );
    run_in(TINY, dir.path(), 1);
    assert_eq!(digests(TINY, dir.path()), digests(TINY, reference.path()));
}

#[test]
fn a_manifest_with_a_short_digest_is_recomputed_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    run_in(TINY, dir.path(), 1);
    let before = digests(TINY, dir.path());
    let victim = graph(TINY).branches[0].snapshots[1];
    let hex = victim.hex();
    let manifest = dir
        .path()
        .join("objects")
        .join(&hex[..2])
        .join(&hex)
        .join("manifest.json");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let digest = before.iter().find(|(k, _)| *k == hex).unwrap().1.clone();
    std::fs::write(&manifest, text.replace(&digest, "abc")).unwrap();
    let again = run_in(TINY, dir.path(), 1);
    assert_eq!(again.ran.len(), 1, "{:?}", again.ran);
    assert_eq!(digests(TINY, dir.path()), before);
}

#[test]
fn results_left_half_written_by_a_dead_writer_are_cleared() {
    let dir = tempfile::tempdir().unwrap();
    run_in(TINY, dir.path(), 1);
    let out = dir.path().join("results");
    std::fs::create_dir_all(out.join("figures")).unwrap();
    // A pid above the kernel's limit (4194304) is no process.
    let dead = out.join("shear.tmp-4294967295");
    let dead_figure = out.join("figures/means.tmp-4294967295");
    let live = out.join(format!("notes.tmp-{}", std::process::id()));
    // Another host's write in progress (a worker on another node of a shared filesystem):
    // its pid means nothing here.
    let foreign = out.join("points.tmp-4294967295@another-node");
    for f in [&dead, &dead_figure, &live, &foreign] {
        std::fs::write(f, "half").unwrap();
    }
    results::write(&graph(TINY), &Store::open(dir.path()).unwrap(), &out).unwrap();
    assert!(!dead.exists() && !dead_figure.exists());
    assert!(live.exists(), "a live writer's file is left alone");
    assert!(foreign.exists(), "another host's write is left alone");
}

#[test]
fn a_checkpoint_saved_while_another_publisher_clears_them_is_no_error() {
    // Two processes compute one stage; the first publishes and clears partial/<key>/
    // while the second saves checkpoints: the second must go on, not die.
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let g = graph(TINY);
    let stage = &g.stages[0];
    run_in(TINY, dir.path(), 1);
    assert!(store.has(&stage.key));
    let done = std::sync::atomic::AtomicBool::new(false);
    let failed = std::thread::scope(|s| {
        s.spawn(|| {
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                store.clear_checkpoints(&stage.key);
            }
        });
        let failed = (0..2000u64).find_map(|step| store.save_checkpoint(&stage.key, step + 1, b"state").err());
        done.store(true, std::sync::atomic::Ordering::Relaxed);
        failed
    });
    assert!(
        failed.is_none(),
        "a checkpoint beside a clearing publisher failed: {failed:?}"
    );
}

#[test]
fn a_stray_file_where_an_object_goes_is_replaced_without_recursing() {
    // A rename onto a file fails with ENOTDIR, not "exists": publication must move the
    // file aside once and publish, not retry for ever.
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let g = graph(TINY);
    let key = g.stages[0].key.hex();
    let fan = dir.path().join("objects").join(&key[..2]);
    std::fs::create_dir_all(&fan).unwrap();
    std::fs::write(fan.join(&key), b"not an object").unwrap();
    run_in(TINY, dir.path(), 1);
    assert!(
        store.load(&g.stages[0].key).is_some(),
        "the stage is published over the stray file"
    );
    let left: Vec<_> = std::fs::read_dir(dir.path().join("tmp")).unwrap().collect();
    assert!(left.is_empty(), "nothing left in tmp/: {left:?}");
}

/// A task that panics when it starts (a bug), for the runner's handling of panics.
struct Panicking {
    input: jampipe::engine::key::KeyInput,
}

impl jampipe::engine::Task for Panicking {
    fn input(&self) -> &jampipe::engine::key::KeyInput {
        &self.input
    }
    fn key(&self) -> jampipe::engine::Key {
        self.input.key()
    }
    fn label(&self) -> &str {
        "a panicking stage"
    }
    fn size(&self) -> u64 {
        1
    }
    fn planned_steps(&self) -> (u64, bool) {
        (1, true)
    }
    fn check(&self, _: &[u8]) -> jampipe::Result<()> {
        Ok(())
    }
    fn begin(&self, _: &Parents, _: Option<&[u8]>) -> jampipe::Result<Box<dyn jampipe::engine::task::Progress + '_>> {
        panic!("index out of bounds (on purpose)")
    }
}

#[test]
fn a_panicking_stage_stops_the_run_with_an_error_instead_of_hanging_it() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let tasks = [Panicking {
        input: jampipe::engine::key::KeyInput::new("panics", 1, None),
    }];
    let (tx, rx) = std::sync::mpsc::channel();
    let store2 = store.clone();
    std::thread::spawn(move || {
        let opts = Options::new(2, Some(1));
        let stop = AtomicBool::new(false);
        let _ = tx.send(
            runner::run(&tasks, &store2, &opts, &stop)
                .map(|_| ())
                .map_err(|e| e.to_string()),
        );
    });
    let result = rx
        .recv_timeout(Duration::from_secs(60))
        .expect("the run ended within a minute");
    let err = result.expect_err("a panicking stage fails the run");
    assert!(err.contains("internal error") && err.contains("on purpose"), "{err}");
    assert!(
        std::fs::read_dir(dir.path().join("leases")).unwrap().next().is_none(),
        "lease released"
    );
}

/// After the grid shrinks, curves/ holds the curves of the relaxations still in the study
/// and nothing else.
#[test]
fn a_shrunk_grid_leaves_no_stale_curves() {
    let dir = tempfile::tempdir().unwrap();
    run_in(ANALYZED, dir.path(), 2);
    let out = dir.path().join("results");
    let curves = || -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(out.join("curves"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    results::write(&graph(ANALYZED), &Store::open(dir.path()).unwrap(), &out).unwrap();
    let before = curves();
    let shrunk = ANALYZED.replace("phi: [0.76, 0.78, 0.80]", "phi: [0.76]");
    results::write(&graph(&shrunk), &Store::open(dir.path()).unwrap(), &out).unwrap();
    let after = curves();
    assert_eq!(before.len(), 3 * after.len(), "{before:?} -> {after:?}");
    assert!(after.iter().all(|f| f.contains("phi0.76_")), "{after:?}");
    let rows = std::fs::read_to_string(out.join("relaxations.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(rows, after.len());
}

/// A work-precision study: each snapshot relaxed, and the steady shear run, at every step
/// of the convergence section; the study's own dt reuses its stages, an unstable step is a
/// result and not a failure, and the errors shrink with dt.
#[test]
fn a_convergence_study_runs_every_step_and_reports_the_errors() {
    let text = TINY.replace("numerics: {segment_steps: 20}\n", "")
        + "relax: {floor: 1.0e-10}\nconvergence: {dt: [0.9, 0.2, 0.1, 0.05], rkc: [10]}\n";
    let text = text.replace("seeds: 2", "seeds: 1");
    let g = graph(&text);
    let b = &g.branches[0];
    // The Heun steps, then RKC at the study's dt (its unit).
    assert_eq!(
        b.convergence.iter().map(|c| c.dt).collect::<Vec<_>>(),
        [0.9, 0.2, 0.1, 0.05, 0.2]
    );
    assert_eq!(b.convergence[4].integrator, Integrator::Rkc { max_step: 10.0 });
    assert!(b.convergence[4].shear.is_empty());
    // At the study's dt: its own snapshot chain and relaxations, not new stages.
    assert_eq!(b.convergence[1].relaxations, b.relaxations);
    assert_eq!(b.convergence[1].shear, b.snapshots);
    for c in &b.convergence {
        for key in c.relaxations.iter().chain(&c.shear) {
            assert_eq!(
                g.get(key).unwrap().optional,
                c.dt != 0.2 || c.integrator != Integrator::Heun,
                "{}",
                g.get(key).unwrap().label
            );
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let s = run_in(&text, dir.path(), 1);
    // dt = 0.9 is beyond RD's stability limit: every run there fails, and only there.
    assert!(s.failed.is_empty(), "{:?}", s.failed);
    assert_eq!(
        s.failed_optional.len(),
        1 + b.snapshots.len(),
        "{:?}",
        s.failed_optional
    );
    assert!(
        s.failed_optional
            .iter()
            .all(|(l, why)| l.contains("dt=0.9") && why.contains("dt = 0.9"))
    );
    let out = dir.path().join("results");
    results::write(&g, &Store::open(dir.path()).unwrap(), &out).unwrap();
    let runs = std::fs::read_to_string(out.join("convergence.csv")).unwrap();
    let failed = runs.lines().filter(|l| l.contains(",0.9,,,failed,")).count();
    assert_eq!(failed, 1 + b.snapshots.len(), "{runs}");
    // tau_1 of RD: the error against the extrapolation shrinks from 0.2 to 0.05, and at
    // 0.2 it lies far inside the point's statistical error (single relaxations from a
    // sheared state converge in dt).
    let table = std::fs::read_to_string(out.join("work_precision.csv")).unwrap();
    let header: Vec<&str> = table.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let row_of = |quantity: &str, method: &str, dt: &str| -> Vec<String> {
        let line = table
            .lines()
            .find(|l| {
                let c: Vec<&str> = l.split(',').collect();
                c[col("quantity")] == quantity && c[col("dt")] == dt && c[col("method")] == method
            })
            .unwrap_or_else(|| panic!("{quantity} at {dt}: {table}"));
        line.split(',').map(String::from).collect()
    };
    let row = |quantity: &str, dt: &str| row_of(quantity, "heun", dt);
    let rel = |dt: &str| row("tau1", dt)[col("relative_error")].parse::<f64>().unwrap();
    assert!(rel("0.05") < rel("0.2") && rel("0.2") < 1e-3, "{table}");
    assert_eq!(row("tau1", "0.2")[col("within_stat_error")], "true", "{table}");
    assert_eq!(row("tau1", "0.9")[col("count")], "0");
    // Heun is second order: the steady shear's means (one trajectory per dt, differences
    // of 1e-9 to 1e-7 here) show it, measured 2.31 (energy), 1.57 (p), 1.93 (sigma).
    for q in ["energy_per_particle", "pressure", "shear_stress"] {
        let order = row(q, "0.2")[col("order")].parse::<f64>().unwrap();
        assert!((1.5..2.5).contains(&order), "{q}: observed order {order}");
    }
    // tau_1's is lower (0.94 and 1.71 for the two starts whose differences shrink, median
    // 1.33): it is fitted over a window that starts and ends on the curve's grid of steps,
    // whose times move with dt, so besides Heun's O(dt^2) it carries a jitter of the
    // window's placement that does not shrink smoothly (relative differences of 1e-5 to
    // 3e-4). It must still say that the error shrinks.
    let order = row("tau1", "0.2")[col("order")].parse::<f64>().unwrap();
    assert!((1.0..2.5).contains(&order), "tau_1's observed order {order}");
    // The steady shear's quantities at each stable step, with their errors.
    assert!(!row("pressure", "0.1")[col("stat_error")].is_empty(), "{table}");
    // RKC against the same limit: within 2e-3 (median over the relaxations; at this
    // max_step of 10, twice the validated default, tau_1 drifts by 5e-4 to 4e-3, see
    // protocol::defaults::MAX_STEP; measured 5.9e-4 before the stage guard and 1.1e-3
    // with it, whose extra stages move the trajectory), for fewer evaluations; at N = 64 one start ends in another network already at Heun's 0.2
    // than at 0.05, and RKC changes no more networks than Heun at 0.2 does.
    let rkc = row_of("tau1", "rkc", "0.2");
    assert_eq!(rkc[col("max_step")], "10");
    let rkc_error = rkc[col("relative_error")].parse::<f64>().unwrap();
    assert!(rkc_error < 2e-3, "{table}");
    let evaluations = |r: &[String]| r[col("force_evaluations")].parse::<f64>().unwrap();
    assert!(evaluations(&rkc) < evaluations(&row("tau1", "0.2")), "{table}");
    let changed = |r: Vec<String>| r[col("network_changed")].parse::<usize>().unwrap();
    assert!(
        changed(row_of("z1", "rkc", "0.2")) <= changed(row("z1", "0.2")),
        "{table}"
    );
    assert!(out.join("figures/work_precision_relax.svg").exists());
}
