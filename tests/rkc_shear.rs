//! Shear by error-controlled RKC (`numerics: {shear_integrator: rkc}`): accuracy that
//! follows the tolerance, samples on Heun's grid, the same bits on any thread count and
//! across a resume, a random start, and the refusals.

mod common;

use common::{on_threads, sheared_state};
use jampipe::engine::Store;
use jampipe::engine::exec::{self, Control};
use jampipe::engine::runner::{self, Options};
use jampipe::physics::State;
use jampipe::physics::dynamics::{Integrator, Settings};
use jampipe::protocol::canonical::StateData;
use jampipe::protocol::shear::{self, ShearPlan, ShearProgress};
use jampipe::study::payload::{self, Payload};
use jampipe::study::{Graph, Pipeline};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

fn plan(integrator: Integrator, gdot: f64, steps: u64, sample_steps: u64, segment_steps: u64) -> ShearPlan {
    ShearPlan {
        settings: Settings {
            model: jampipe::physics::Model::Rd,
            gdot,
            dt: 0.2,
            mass: 0.0,
            skin: 0.3,
            compensated: false,
            integrator,
        },
        steps,
        sample_steps,
        segment_steps,
    }
}

fn rkc(tolerance: f64) -> Integrator {
    Integrator::RkcControlled {
        tolerance,
        max_step: f64::INFINITY,
    }
}

/// Runs a whole shear from `state`, segment by segment.
fn shear_all(state: &State, p: &ShearPlan) -> ShearProgress {
    let mut at = ShearProgress::start(StateData::of(state));
    let never = AtomicBool::new(false);
    while at.done_steps < p.steps {
        at = shear::segment(&at, p, &never).unwrap();
    }
    at
}

/// The strain at a shear's end, as a sample.
fn last(p: &ShearProgress) -> jampipe::protocol::shear::Sample {
    jampipe::protocol::shear::Sample {
        strain: p.state.gamma_total,
        ..p.samples[0]
    }
}

/// Largest distance between the same disks of two states (minimum image in the sheared
/// cell: both are at the same strain).
fn distance(a: &StateData, b: &StateData) -> f64 {
    let (l, gamma) = (a.l, a.gamma);
    (0..a.x.len())
        .map(|i| {
            let mut dy = a.y[i] - b.y[i];
            dy -= l * (dy / l).round();
            let mut dx = a.x[i] - b.x[i] + gamma * dy;
            dx -= l * (dx / l).round();
            dx.hypot(dy)
        })
        .fold(0.0, f64::max)
}

#[test]
fn rkc_shear_follows_the_continuous_trajectory_closer_at_a_tighter_tolerance() {
    let start = sheared_state(256, 0.83, 1e-4, 20_000, 3);
    // 100 tau_0 at gdot = 1e-5: a short stretch, where trajectories can be compared. The
    // reference is Heun at dt = 0.05, 16 times as accurate as at the study's 0.2.
    let steps = 500;
    let at = |integrator, dt: f64| {
        let mut p = plan(integrator, 1e-5, (steps as f64 * 0.2 / dt) as u64, 100, 100_000);
        p.settings.dt = dt;
        shear_all(&start, &p)
    };
    let reference = at(Integrator::Heun, 0.05);
    let heun = at(Integrator::Heun, 0.2);
    let heun_error = distance(&heun.state, &reference.state);
    let mut runs = Vec::new();
    for tolerance in [1e-1, 1e-2, 1e-3] {
        let r = at(rkc(tolerance), 0.2);
        assert_eq!(r.done_steps, steps);
        // The samples lie on Heun's grid, at Heun's strains (to the rounding of fewer,
        // longer additions).
        let grid = |p: &ShearProgress| p.samples.iter().map(|s| s.step).collect::<Vec<_>>();
        assert_eq!(grid(&r), grid(&heun));
        for (a, b) in r
            .samples
            .iter()
            .chain([&last(&r)])
            .zip(heun.samples.iter().chain([&last(&heun)]))
        {
            assert!((a.strain - b.strain).abs() < 1e-14, "{} {}", a.strain, b.strain);
        }
        runs.push((distance(&r.state, &reference.state), r.force_evaluations.unwrap()));
    }
    let evaluations = heun.force_evaluations.unwrap();
    eprintln!("error and evaluations at tolerances 1e-1, 1e-2, 1e-3: {runs:?}; Heun {heun_error:e}, {evaluations}");
    // Measured: the largest distance 2.5e-5, 3.2e-6, 2.3e-6 (Heun at 0.2: 7.1e-8), for
    // 265, 469 and 1517 evaluations (Heun: 1040). The tolerance bounds each step's
    // largest disk error, as a fraction of the contacts' RMS overlap; below 1e-2 the
    // distance over the stretch stops shrinking with it (a plastic event amplifies what
    // is left), so a tighter tolerance buys little here.
    assert!(runs[1].0 < runs[0].0 / 3.0, "{runs:?}");
    assert!(runs[2].0 <= runs[1].0, "{runs:?}");
    assert!(runs[0].0 < 1e-4 && runs[2].0 < 5e-6, "{runs:?}");
    // The gains bounded from both sides (3.9x and 2.2x measured): a control looser or
    // tighter than it says fails one of them.
    let gain = |k: usize| evaluations as f64 / runs[k].1 as f64;
    assert!(gain(0) > 3.0 && gain(0) < 6.0, "{runs:?} against {evaluations}");
    assert!(gain(1) > 1.6 && gain(1) < 3.2, "{runs:?} against {evaluations}");
}

#[test]
fn rkc_shear_gives_the_same_bits_on_1_2_and_4_threads_and_across_segments() {
    let start = sheared_state(600, 0.83, 1e-3, 3000, 4);
    // Segments of 70 units: steps are cut at each segment's end, and the controller's
    // memory crosses them in the checkpoint.
    let whole = plan(rkc(1e-6), 1e-4, 2000, 50, 100_000);
    let cut = plan(rkc(1e-6), 1e-4, 2000, 50, 70);
    let one = on_threads(1, || shear_all(&start, &whole));
    for threads in [2, 4] {
        assert_eq!(
            on_threads(threads, || shear_all(&start, &whole)),
            one,
            "{threads} threads"
        );
    }
    // Through the encoded checkpoint, segment by segment.
    let mut at = ShearProgress::start(StateData::of(&start));
    let never = AtomicBool::new(false);
    let mut segments = 0;
    while at.done_steps < cut.steps {
        let next = shear::segment(&at, &cut, &never).unwrap();
        at = payload::decode_shear_checkpoint(&payload::encode(&next)).unwrap();
        segments += 1;
    }
    assert_eq!(segments, 29);
    // Cutting steps at segment ends changes the steps, not the samples' grid.
    assert_eq!(at.samples.len(), one.samples.len());
    let again = on_threads(2, || {
        let mut at = ShearProgress::start(StateData::of(&start));
        while at.done_steps < cut.steps {
            at = shear::segment(&at, &cut, &never).unwrap();
        }
        at
    });
    assert_eq!(again, at, "segments resumed from checkpoints");
    assert!(at.control.unwrap().accepted > 0);
}

#[test]
fn rkc_shears_a_random_start_without_an_unstable_step() {
    let start = State::random(256, 0.85, 11).unwrap();
    let p = plan(rkc(1e-2), 1e-3, 5000, 100, 10_000);
    let at = shear_all(&start, &p);
    assert!(
        at.samples
            .iter()
            .all(|s| s.pressure.is_finite() && s.energy.is_finite())
    );
    let m = at.control.unwrap();
    // From huge overlaps the controller starts at one dt (always accepted), then grows.
    assert!(m.accepted > 0 && m.accepted < 5000, "{m:?}");
    let last = at.samples.last().unwrap();
    assert!(last.pressure > 0.0 && last.pressure < 0.1, "{last:?}");
}

const STUDY: &str = "
study: rkcshear
grid: {n: [128], phi: [0.83], gdot: [1.0e-3]}
seeds: 1
shear: {start_strain: 0.3, equilibrate_strain: 0.1, strain: 0.2, snapshot_every: 0.1, sample_every: 0.02}
numerics: {segment_steps: 300, shear_integrator: rkc, shear_tolerance: 1.0e-2}
";

fn graph(text: &str) -> Graph {
    Graph::expand(&Pipeline::parse(text, "test.yaml").unwrap())
}

fn digests(text: &str, dir: &Path, threads: usize) -> Vec<String> {
    let g = graph(text);
    let store = Store::open(dir).unwrap();
    let mut opts = Options::new(2, Some(threads));
    opts.checkpoint_every = Duration::ZERO;
    runner::run(&g.stages, &store, &opts, &AtomicBool::new(false)).unwrap();
    g.stages
        .iter()
        .map(|s| store.manifest(&s.key).expect("finished").digest)
        .collect()
}

#[test]
fn an_rkc_study_stores_the_same_objects_on_any_thread_count_and_names_its_method_in_the_keys() {
    let dirs = [(); 3].map(|_| tempfile::tempdir().unwrap());
    let one = digests(STUDY, dirs[0].path(), 1);
    assert_eq!(digests(STUDY, dirs[1].path(), 2), one);
    assert_eq!(digests(STUDY, dirs[2].path(), 4), one);
    // Every shear stage is RKC's, with its evaluations counted; Heun's keys are unchanged
    // by naming heun, and differ from RKC's.
    let heun = STUDY.replace(
        "shear_integrator: rkc, shear_tolerance: 1.0e-2",
        "shear_integrator: heun",
    );
    let plain = STUDY.replace(", shear_integrator: rkc, shear_tolerance: 1.0e-2", "");
    let (g, h, p) = (graph(STUDY), graph(&heun), graph(&plain));
    let keys = |g: &Graph| g.stages.iter().map(|s| s.key).collect::<Vec<_>>();
    assert_eq!(keys(&h), keys(&p));
    assert_eq!(keys(&g)[0], keys(&h)[0], "init is no shear");
    assert!(keys(&g)[1..].iter().zip(&keys(&h)[1..]).all(|(a, b)| a != b));
    let store = Store::open(dirs[0].path()).unwrap();
    for key in g.branches[0].preparation[1..].iter().chain(&g.branches[0].snapshots) {
        let Some(Payload::Shear { force_evaluations, .. }) = payload::load(&store, key).unwrap() else {
            panic!("not a shear")
        };
        assert!(force_evaluations.unwrap() > 0);
        let input = &g.get(key).unwrap().input;
        assert!(
            input.encoding().contains("rkc2_error_controlled"),
            "{}",
            input.encoding()
        );
    }
    let csv = {
        let out = dirs[0].path().join("results");
        jampipe::results::write(&g, &store, &out).unwrap();
        std::fs::read_to_string(out.join("shear.csv")).unwrap()
    };
    let (head, row) = csv.split_once('\n').unwrap();
    assert!(head.ends_with(",integrator,preparation_force_evaluations,shear_force_evaluations"));
    let cells: Vec<&str> = row.trim().split(',').collect();
    assert_eq!(cells[cells.len() - 3], "rkc");
    assert!(cells[cells.len() - 1].parse::<u64>().unwrap() > 0);
}

#[test]
fn an_interrupted_rkc_stage_resumes_to_the_same_bits() {
    let g = graph(STUDY);
    // The equilibration from the random start.
    let stage = g.get(&g.branches[0].preparation[1]).unwrap();
    let parent = Payload::Init {
        state: StateData::of(&State::random(128, 0.83, g.branches[0].preparation[0].seed()).unwrap()),
    };
    let parents = jampipe::engine::task::Parents::InMemory(vec![payload::encode(&parent)]);
    let never = AtomicBool::new(false);
    let quiet = |_: u64, _: u64| {};
    let ctl = |stop| Control {
        checkpoint_every: Duration::from_secs(3600),
        stop,
        progress: &quiet,
        resumed: &|_| {},
    };
    let whole = tempfile::tempdir().unwrap();
    let uninterrupted = exec::run(stage, &parents, &Store::open(whole.path()).unwrap(), &ctl(&never)).unwrap();
    let parts = tempfile::tempdir().unwrap();
    let store = Store::open(parts.path()).unwrap();
    for stop_after in [300, 900] {
        let stop = AtomicBool::new(false);
        let progress = |done: u64, _| {
            if done >= stop_after {
                stop.store(true, Ordering::Relaxed)
            }
        };
        let c = Control {
            checkpoint_every: Duration::from_secs(3600),
            stop: &stop,
            progress: &progress,
            resumed: &|_| {},
        };
        let err = exec::run(stage, &parents, &store, &c).unwrap_err();
        assert!(matches!(err, jampipe::Error::Interrupted(_)), "{err}");
        assert_eq!(store.checkpoint_progress(&stage.key), Some(stop_after));
    }
    let resumed = exec::run(stage, &parents, &store, &ctl(&never)).unwrap();
    assert_eq!(resumed.payload, uninterrupted.payload);
}

#[test]
fn rkc_shear_is_refused_where_it_does_not_apply() {
    let refused = |text: &str| Pipeline::parse(text, "test.yaml").unwrap_err().to_string();
    let cd = refused(&STUDY.replace("study: rkcshear", "study: rkcshear\nmodel: [rd, cd]"));
    assert!(cd.contains("numerics.shear_integrator") && cd.contains("CD"), "{cd}");
    let loose = refused(&STUDY.replace("shear_integrator: rkc, ", ""));
    assert!(
        loose.contains("shear_tolerance") && loose.contains("shear_integrator: rkc"),
        "{loose}"
    );
    let tight = refused(&STUDY.replace("1.0e-2}", "1.0e-9}"));
    assert!(tight.contains("shear_tolerance"), "{tight}");
    let loose = refused(&STUDY.replace("1.0e-2}", "2.0}"));
    assert!(loose.contains("shear_tolerance"), "{loose}");
}

#[test]
fn plans_learn_rkc_costs_and_rates_from_the_store() {
    use jampipe::engine::StageStatus;
    use jampipe::study::cost::{Costs, Method, Source};
    let dir = tempfile::tempdir().unwrap();
    digests(STUDY, dir.path(), 1);
    let store = Store::open(dir.path()).unwrap();
    // The same study sheared twice as long: two snapshots stored, two to come.
    let longer = graph(&STUDY.replace("strain: 0.2,", "strain: 0.4,"));
    let rows: Vec<(StageStatus, &jampipe::study::Stage)> = longer
        .stages
        .iter()
        .map(|s| (StageStatus::of(&s.key, &store), s))
        .collect();
    let costs = Costs::learn(&rows, &store);
    let rate = |m: Method| *costs.rates.iter().find(|r| r.0 == m).unwrap();
    assert_eq!(rate(Method::RkcRd).2, Source::Store);
    assert_eq!(rate(Method::HeunRd).2, Source::Default, "no Heun stage here");
    // Finished snapshots at this rate and tolerance: their evaluations per unit.
    let mut counted = (0.0, 0.0);
    for key in &longer.branches[0].snapshots[..2] {
        let Some(Payload::Shear {
            force_evaluations,
            steps,
            ..
        }) = payload::load(&store, key).unwrap()
        else {
            panic!("stored")
        };
        counted = (counted.0 + force_evaluations.unwrap() as f64, counted.1 + steps as f64);
    }
    let pending = longer.get(&longer.branches[0].snapshots[3]).unwrap();
    assert!(matches!(StageStatus::of(&pending.key, &store), StageStatus::Pending));
    let expected = costs.of(pending, None);
    assert!(!expected.known);
    let per_unit = expected.evaluations / (pending.steps() as f64 * 128.0);
    // Each finished shear counts alike (the two snapshots have equal lengths).
    assert!(
        (per_unit - counted.0 / counted.1).abs() < 1e-12 * per_unit,
        "{per_unit} {counted:?}"
    );
    // At gdot = 1e-3 a tolerance of 1e-6 takes more evaluations than Heun's two per dt
    // (2.78 here): RKC pays at slow shear.
    assert!(per_unit > 0.05 && per_unit < 10.0, "{per_unit}");
    // A larger N of the same study learns from these, scaled by the measured growth with
    // N (gdot = 1e-3 takes the 1e-5 row, N = 128 the smallest N's factor): not as equal.
    let wider = graph(&STUDY.replace("n: [128]", "n: [128, 4096]"));
    let rows: Vec<(StageStatus, &jampipe::study::Stage)> = (wider.stages.iter())
        .map(|s| (StageStatus::of(&s.key, &store), s))
        .collect();
    let costs = Costs::learn(&rows, &store);
    let big = (wider.stages.iter())
        .find(|s| s.n == 4096 && s.kind == jampipe::study::Kind::Snapshot)
        .unwrap();
    let big_per_unit = costs.of(big, None).evaluations / (big.steps() as f64 * 4096.0);
    let (_, row) = jampipe::study::cost::RKC_SHEAR_N_FACTOR[2];
    let scaled = counted.0 / counted.1 * row[1].1 / row[0].1;
    assert!(
        (big_per_unit - scaled).abs() < 1e-12 * scaled,
        "{big_per_unit} {scaled}"
    );
}

#[test]
fn a_plan_takes_heun_rates_from_other_stages_in_the_store_before_its_defaults() {
    use jampipe::engine::StageStatus;
    use jampipe::study::cost::{Costs, Method, Source};
    let heun = STUDY.replace(
        "shear_integrator: rkc, shear_tolerance: 1.0e-2",
        "shear_integrator: heun",
    ) + "relax: {floor: 1.0e-9}\n";
    let dir = tempfile::tempdir().unwrap();
    digests(&heun, dir.path(), 1);
    let store = Store::open(dir.path()).unwrap();
    let rates = |g: &Graph| {
        let rows: Vec<(StageStatus, &jampipe::study::Stage)> = (g.stages.iter())
            .map(|s| (StageStatus::of(&s.key, &store), s))
            .collect();
        Costs::learn(&rows, &store).rates
    };
    let own = rates(&graph(&heun));
    // Another seed: none of its stages is stored, so it learns from the stored study's.
    let other = rates(&graph(&heun.replace("seeds: 1", "seeds: [7]")));
    for m in [Method::HeunRd, Method::HeunRdRelax] {
        let (a, b) = (
            own.iter().find(|r| r.0 == m).unwrap(),
            other.iter().find(|r| r.0 == m).unwrap(),
        );
        assert_eq!((a.2, b.2), (Source::Store, Source::Elsewhere), "{}", m.name());
        assert!((a.1 - b.1).abs() < 1e-9 * a.1, "{}: {a:?} {b:?}", m.name());
    }
    let cd = other.iter().find(|r| r.0 == Method::HeunCd).unwrap();
    assert_eq!(cd.2, Source::Default, "no CD stage stored");
}

/// A cluster of overlapping disks (seeded) in the middle of a box of `rows` x `rows`
/// sites 3 d_s apart, the sites away from the cluster holding free disks that touch
/// nothing: the same cluster whatever the number of free disks around it.
fn cluster_among_free(rows: usize) -> State {
    use jampipe::physics::state::bidisperse_radius;
    let l = 3.0 * rows as f64;
    let c = 0.5 * l;
    let (mut x, mut y, mut radius) = (Vec::new(), Vec::new(), Vec::new());
    // Eight disks on a ring of radius 0.9: each overlaps its neighbours on the ring.
    for k in 0..8 {
        let a = k as f64 * std::f64::consts::TAU / 8.0 + 0.05 * (k * k) as f64;
        x.push(c + 0.9 * a.cos());
        y.push(c + 0.9 * a.sin());
        radius.push(bidisperse_radius(k));
    }
    for i in 0..rows {
        for j in 0..rows {
            let (px, py) = (1.5 + 3.0 * i as f64, 1.5 + 3.0 * j as f64);
            if (px - c).hypot(py - c) > 4.5 {
                x.push(px);
                y.push(py);
                radius.push(bidisperse_radius(x.len()));
            }
        }
    }
    State::new(l, 0.0, 0.0, x, y, radius).unwrap()
}

#[test]
fn the_error_norm_holds_a_local_event_alike_however_many_disks_sit_around_it() {
    use jampipe::physics::rkc::Rkc;
    use jampipe::physics::rkc::control::{Control, Norm};
    // A cluster relaxing among free disks: 8 overlapping disks among 32, and among 1152.
    // An RMS over all coordinates would let the larger system's steps err sqrt(1160 /
    // 40) = 5.4 times more per disk, so take about 1.75 times fewer (the controller's
    // cube root): 0.57 times the steps. The largest disk's error against the contacts'
    // overlap scale takes the same steps while the stage counts agree; they differ
    // later, since the stiffest rate is estimated by Lanczos over all 2N coordinates
    // (measured: 169 and 194 steps, the same 145 first).
    let c = Control {
        tolerance: 1e-2,
        dt: 0.2,
        max_step: f64::INFINITY,
        norm: Norm::Overlap,
    };
    let run = |rows: usize| {
        let state = cluster_among_free(rows);
        let n = state.n();
        let mut r = Rkc::with_positions(state, 0.3, 0.0, false).unwrap();
        let (mut k, mut steps) = (0u64, Vec::new());
        while k < 2000 {
            let taken = r.controlled_step(&c, 2000 - k, |_| false).unwrap();
            k += taken.units;
            steps.push(taken.units);
        }
        (n, steps)
    };
    let (small, large) = (run(6), run(34));
    assert_eq!((small.0, large.0), (40, 1160));
    let ratio = large.1.len() as f64 / small.1.len() as f64;
    eprintln!("{} and {} steps", small.1.len(), large.1.len());
    assert!((0.8..=1.25).contains(&ratio), "{small:?} {large:?}");
    assert_eq!(small.1[..100], large.1[..100]);
    // The steps grew from one unit: the norm, not the first step's rule, set them.
    assert!(small.1[..100].iter().any(|&u| u >= 2), "{small:?}");
}
