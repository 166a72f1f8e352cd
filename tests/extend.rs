//! Relaxations continued past their time limit: a relaxation cut short and extended from
//! its progress at the limit ends as one run with the longer limit from the start, bit for
//! bit (RD by Heun and by RKC, CD), and in a study the extension stages give the same
//! records, tables and analysis as a study with the long limit.

mod common;

use common::sheared_state;
use jampipe::engine::Store;
use jampipe::engine::runner::{self, Options};
use jampipe::physics::dynamics::Integrator;
use jampipe::physics::{Model, State};
use jampipe::protocol::relax::{self, Ending, Next, Progress, RelaxSettings, Relaxation};
use jampipe::results;
use jampipe::study::payload::{self, Payload};
use jampipe::study::{Graph, Kind, Pipeline};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

const SEGMENT: u64 = 10_000;

/// Runs a relaxation from `at` to its end in segments; the record and, when it ended at
/// its limit unfinished, the progress there.
fn run_from(mut at: Progress, s: &RelaxSettings) -> (Relaxation, Option<Box<Progress>>) {
    let stop = AtomicBool::new(false);
    loop {
        match relax::advance(at, SEGMENT, s, &stop).unwrap() {
            Next::Continue(next) => at = *next,
            Next::Done(r, _, resume) => return (*r, resume),
        }
    }
}

/// Relaxes `state` with a limit of `short` tau_0, continues it to `long`, and checks that
/// it ends as the run with `long` from the start: the same record, bit for bit.
fn extended_equals_long(state: &State, s: RelaxSettings, short: f64, long: f64) -> Relaxation {
    let cut = RelaxSettings { time_limit: short, ..s };
    let (first, resume) = run_from(relax::start(state, &cut), &cut);
    assert_eq!(first.ending, Ending::Unfinished, "the short run must end at its limit");
    let resume = resume.expect("an unfinished relaxation keeps its progress at the limit");
    assert_eq!(
        resume.done_steps as f64 * s.dt,
        short,
        "the limit falls on a segment end"
    );
    let long_s = RelaxSettings { time_limit: long, ..s };
    let (extended, again) = run_from(*resume, &long_s);
    let (whole, _) = run_from(relax::start(state, &long_s), &long_s);
    assert!(
        matches!(whole.ending, Ending::Floor | Ending::Frozen),
        "{:?}",
        whole.ending
    );
    assert!(again.is_none());
    assert_eq!(format!("{extended:?}"), format!("{whole:?}"));
    assert_eq!(extended, whole);
    whole
}

/// 128 disks at phi = 0.82 sheared at gdot = 1e-3 for a strain of 1 (seed 1).
fn sheared() -> State {
    sheared_state(128, 0.82, 1e-3, 5000, 1)
}

fn rd(integrator: Integrator) -> RelaxSettings {
    RelaxSettings {
        mass: 0.0,
        integrator,
        ..RelaxSettings::defaults(Model::Rd)
    }
}

#[test]
fn an_rd_relaxation_extended_by_heun_ends_as_the_long_run() {
    let r = extended_equals_long(&sheared(), rd(Integrator::Heun), 4000.0, 1e6);
    // It went on well past the short limit.
    assert!(r.steps as f64 * 0.2 > 8000.0, "{}", r.steps);
}

#[test]
fn an_rd_relaxation_extended_by_rkc_ends_as_the_long_run() {
    extended_equals_long(&sheared(), rd(Integrator::Rkc { max_step: 5.0 }), 4000.0, 1e6);
}

#[test]
fn a_cd_relaxation_extended_ends_as_the_long_run() {
    let s = RelaxSettings {
        compensated: false,
        ..RelaxSettings::defaults(Model::Cd)
    };
    extended_equals_long(&sheared(), s, 2000.0, 1e6);
}

/// Two seeds of 64 disks, two snapshots each, relaxed with `relax`.
fn study(relax: &str) -> String {
    format!(
        "
study: ext
grid: {{n: [64], phi: [0.82], gdot: [1.0e-3]}}
seeds: 2
shear: {{start_strain: 0.5, equilibrate_strain: 0.2, strain: 0.2, snapshot_every: 0.1}}
relax: {relax}
"
    )
}

fn graph(text: &str) -> Graph {
    Graph::expand(&Pipeline::parse(text, "test.yaml").unwrap())
}

fn run(text: &str, dir: &Path) {
    let store = Store::open(dir).unwrap();
    let mut opts = Options::new(2, Some(2));
    opts.checkpoint_every = Duration::ZERO;
    runner::run(&graph(text).stages, &store, &opts, &AtomicBool::new(false)).unwrap();
}

/// The stored payload bytes of each relaxation's last stage, in graph order.
fn relaxation_payloads(text: &str, dir: &Path) -> Vec<Vec<u8>> {
    let store = Store::open(dir).unwrap();
    let g = graph(text);
    let keys = g.branches.iter().flat_map(|b| b.relaxations.iter());
    keys.map(|k| store.load(k).expect("stored").1).collect()
}

/// The result tables without the columns that name stage keys or measured CPU time.
fn tables(text: &str, dir: &Path) -> String {
    let out = dir.join("results");
    results::write(&graph(text), &Store::open(dir).unwrap(), &out).unwrap();
    let strip = |name: &str| {
        let t = std::fs::read_to_string(out.join(name)).unwrap();
        common::without_cpu(&t)
    };
    strip("relaxations.csv")
}

#[test]
fn a_study_extends_its_unfinished_relaxations_to_the_long_runs_results() {
    // A limit of 200 tau_0 leaves these relaxations unfinished (their tau_1 is ~400):
    // extended 10x at a time to 2e5 they end as with a limit of 2e5 from the start.
    let short = study("{time_limit: 200.0, extend_to: 2.0e5, floor: 1.0e-12}");
    let long = study("{time_limit: 2.0e5, extend_to: 2.0e5, floor: 1.0e-12}");
    let g = graph(&short);
    let chain = |k| -> usize {
        let mut n = 1;
        let mut key = g.branches[0].relaxations[k];
        while let Some(parent) = g.get(&key).and_then(|s| s.extends()) {
            (n, key) = (n + 1, parent);
        }
        n
    };
    // 200 -> 2000 -> 2e4 -> 2e5: the first stage and three extensions.
    assert_eq!(chain(0), 4);
    assert_eq!(graph(&long).stages.iter().filter(|s| s.extends().is_some()).count(), 0);
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    run(&short, a.path());
    run(&long, b.path());
    let store = Store::open(a.path()).unwrap();
    let first = g.get(&g.branches[0].relaxations[0]).unwrap();
    let mut root = first.key;
    while let Some(parent) = g.get(&root).and_then(|s| s.extends()) {
        root = parent;
    }
    assert!(matches!(
        payload::load(&store, &root).unwrap(),
        Some(Payload::Unfinished { .. })
    ));
    // Each stage of the chain records its own work, none of it as resumed: together they
    // integrated the final record's steps (to the few steps between the last curve point
    // and the segment end at which an unfinished stage stops).
    let chain = g.relaxation_stages(&first.key);
    let manifests: Vec<_> = chain.iter().map(|k| store.manifest(k).unwrap()).collect();
    assert!(manifests.iter().all(|m| m.resumed_particle_steps == 0), "{manifests:?}");
    let own: u64 = manifests.iter().map(|m| m.particle_steps).sum();
    let Some(Payload::Relax(last)) = payload::load(&store, &first.key).unwrap() else {
        panic!("the chain ends at the floor")
    };
    let whole = last.steps * 64;
    assert!(own.abs_diff(whole) < whole / 100, "{own} against {whole}");
    assert_eq!(
        relaxation_payloads(&short, a.path()),
        relaxation_payloads(&long, b.path())
    );
    let (ta, tb) = (tables(&short, a.path()), tables(&long, b.path()));
    assert_eq!(drop_keys(&ta), drop_keys(&tb));
    // Every relaxation of the short study was extended, and points.csv says so.
    let points = std::fs::read_to_string(a.path().join("results/points.csv")).unwrap();
    let (head, row) = (points.lines().next().unwrap(), points.lines().nth(1).unwrap());
    let column = |name: &str| {
        let i = head.split(',').position(|c| c == name).unwrap();
        row.split(',').nth(i).unwrap().to_string()
    };
    assert_eq!((column("extended"), column("unfinished")), ("4".into(), "0".into()));
    assert_eq!(g.stages.iter().filter(|s| s.kind == Kind::Relax).count(), 16);
}

/// A table without its key and digest columns (the two studies' keys differ).
fn drop_keys(table: &str) -> String {
    let head: Vec<&str> = table.lines().next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..head.len())
        .filter(|&i| !head[i].contains("key") && !head[i].contains("digest"))
        .collect();
    table
        .lines()
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| cells[i]).collect::<Vec<_>>().join(",")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn a_plans_rkc_relax_rate_is_not_inflated_by_extension_stages() {
    // An RKC extension's record counts the whole relaxation's evaluations but its own CPU
    // time only: the rate plan learns must be the first stages' alone, with or without
    // the extensions in view (with them it read 2.4x high on paper-4096's store).
    use jampipe::engine::StageStatus;
    use jampipe::study::cost::{Costs, Method, Source};
    let text = study("{time_limit: 200.0, extend_to: 2.0e4, floor: 1.0e-12}") + "numerics: {integrator: rkc}\n";
    let dir = tempfile::tempdir().unwrap();
    run(&text, dir.path());
    let store = Store::open(dir.path()).unwrap();
    let g = graph(&text);
    assert!(g.stages.iter().any(|s| s.extends().is_some()));
    let rate = |all: bool| {
        let rows: Vec<(StageStatus, &jampipe::study::Stage)> = (g.stages.iter())
            .filter(|s| all || s.extends().is_none())
            .map(|s| (StageStatus::of(&s.key, &store), s))
            .collect();
        let costs = Costs::learn(&rows, &store);
        *costs.rates.iter().find(|r| r.0 == Method::RkcRdRelax).unwrap()
    };
    let (with, without) = (rate(true), rate(false));
    assert_eq!((with.2, without.2), (Source::Store, Source::Store));
    assert_eq!(with.1, without.1, "extensions moved the rate");
}

/// A study of RKC relaxations with `relax`, run, and the same study on another step bound
/// (new relaxation keys, the same snapshots), nothing of it relaxed: the store, the new
/// graph and the old relaxations' lengths (tau_0) in graph order.
struct Rerun {
    _dir: tempfile::TempDir,
    store: Store,
    new: Graph,
    times: Vec<f64>,
}

fn rerun(relax: &str) -> Rerun {
    let old = study(relax) + "numerics: {integrator: rkc}\n";
    let new = study(relax) + "numerics: {integrator: rkc, max_step: 2}\n";
    let dir = tempfile::tempdir().unwrap();
    run(&old, dir.path());
    let store = Store::open(dir.path()).unwrap();
    let (old, new) = (graph(&old), graph(&new));
    let times = (last_relax_keys(&old).iter())
        .map(|k| match payload::load(&store, k).unwrap() {
            Some(Payload::Relax(r)) => r.steps as f64 * 0.2,
            other => panic!("{other:?}"),
        })
        .collect();
    Rerun {
        _dir: dir,
        store,
        new,
        times,
    }
}

/// The last stage of each relaxation of `g`, in graph order.
fn last_relax_keys(g: &Graph) -> Vec<jampipe::engine::Key> {
    g.branches.iter().flat_map(|b| b.relaxations.clone()).collect()
}

/// What a plan of `g` learns from `store`.
fn costs_of(g: &Graph, store: &Store) -> jampipe::study::cost::Costs {
    use jampipe::engine::StageStatus;
    let rows: Vec<(StageStatus, &jampipe::study::Stage)> =
        (g.stages.iter()).map(|s| (StageStatus::of(&s.key, store), s)).collect();
    jampipe::study::cost::Costs::learn(&rows, store)
}

#[test]
fn a_plan_prices_a_rerun_under_new_relaxation_keys_from_the_old_runs_extensions() {
    // A study whose relaxations all outlive their first limit, rerun with another RKC step
    // bound: its plan must expect the lengths the old relaxations took, extensions
    // included. It had learnt only from relaxations that ended within their first
    // limit, so near phi_J it priced paper-4096's rerun at 2.7x too little.
    let r = rerun("{time_limit: 200.0, extend_to: 2.0e4, floor: 1.0e-12}");
    // Each old relaxation went beyond its first limit and ended before the cap.
    assert!(r.times.iter().all(|&t| t > 200.0 && t < 2.0e4), "{:?}", r.times);
    let mean = r.times.iter().sum::<f64>() / r.times.len() as f64;
    // The rerun's plan: every relaxation stage pending, its chain expected to the mean.
    let costs = costs_of(&r.new, &r.store);
    for last in last_relax_keys(&r.new) {
        let chain = r.new.relaxation_stages(&last);
        assert!(chain.iter().all(|k| !r.store.has(k)));
        let units: f64 = (chain.iter()).map(|k| costs.units(r.new.get(k).unwrap(), None).0).sum();
        assert!(
            (units * 0.2 / mean - 1.0).abs() < 0.01,
            "{} against {mean}",
            units * 0.2
        );
    }
}

#[test]
fn a_plan_expects_a_checkpointed_relaxation_to_go_on_as_it_decays() {
    // A relaxation checkpointed past the mean length of the finished ones is still
    // decaying: the plan extrapolates its own decay (as its progress bar does) instead of
    // expecting the mean, which had left nothing of it.
    use jampipe::engine::StageStatus;
    use jampipe::study::stage::Work;
    let r = rerun("{time_limit: 2.0e4, extend_to: 2.0e4, floor: 1.0e-12}");
    let (store, times) = (&r.store, &r.times);
    let mean = times.iter().sum::<f64>() / times.len() as f64;
    // The slowest snapshot, relaxed by the new settings to 1.2x the mean's length.
    let slowest = (0..times.len()).max_by(|&a, &b| times[a].total_cmp(&times[b])).unwrap();
    let stage = r.new.get(&last_relax_keys(&r.new)[slowest]).unwrap();
    let Work::Relax { settings, .. } = &stage.work else {
        panic!()
    };
    let state = payload::load(store, &stage.parent().unwrap())
        .unwrap()
        .unwrap()
        .into_state()
        .unwrap();
    let mut at = relax::start(&state.to_state().unwrap(), settings);
    let stop = AtomicBool::new(false);
    while (at.done_steps as f64) * 0.2 < 1.2 * mean {
        match relax::advance(at, SEGMENT, settings, &stop).unwrap() {
            Next::Continue(next) => at = *next,
            Next::Done(..) => panic!("the slowest relaxation ended before 1.2x the mean"),
        }
    }
    store
        .save_checkpoint(&stage.key, at.done_steps, &payload::encode(&at))
        .unwrap();
    assert!(matches!(
        StageStatus::of(&stage.key, store),
        StageStatus::Partial { .. }
    ));
    let expected = costs_of(&r.new, store).units(stage, None).0 * 0.2;
    // More than it has done, and near where the old run of the same snapshot ended.
    let done = at.done_steps as f64 * 0.2;
    assert!(expected > done, "{expected} after {done} done (mean {mean})");
    let actual = times[slowest];
    assert!((expected / actual - 1.0).abs() < 0.2, "{expected} against {actual}");
}
