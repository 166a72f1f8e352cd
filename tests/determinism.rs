//! Same seeds, same bits: across thread counts and through configuration files.

mod common;

use common::{on_threads, sheared_state};
use jampipe::io::xyz;
use jampipe::physics::Model;
use jampipe::physics::State;
use jampipe::physics::dynamics::{Integrator, Settings};
use jampipe::physics::rd::{Rd, RdParams};
use jampipe::protocol::canonical::StateData;
use jampipe::protocol::relax::{self, RelaxSettings};
use jampipe::protocol::shear::{self, ShearPlan, ShearProgress};
use std::sync::atomic::AtomicBool;

/// A run of several force chunks with a recorded trace, on `threads` threads.
fn run(threads: usize) -> (State, Vec<[u64; 3]>) {
    on_threads(threads, || {
        let mut sim = Rd::new(
            State::random(3000, 0.84, 21).unwrap(),
            RdParams {
                gdot: 1e-3,
                ..Default::default()
            },
        )
        .unwrap();
        let mut trace = Vec::new();
        for k in 0..400 {
            if let Some(o) = sim.step(k % 50 == 0).unwrap() {
                trace.push([o.energy.to_bits(), o.pressure.to_bits(), o.shear_stress.to_bits()]);
            }
        }
        let o = sim.observe().unwrap();
        trace.push([o.energy.to_bits(), o.pressure.to_bits(), o.shear_stress.to_bits()]);
        assert!(sim.list_builds() > 1, "the run must rebuild (and reorder) its list");
        (sim.into_state(), trace)
    })
}

#[test]
fn bit_identical_for_1_2_and_4_threads() {
    let (s1, t1) = run(1);
    for threads in [2, 4] {
        let (s, t) = run(threads);
        assert_eq!(t, t1, "trace differs on {threads} threads");
        assert_eq!(s, s1, "final state differs on {threads} threads");
    }
}

#[test]
fn xyz_round_trip_is_bit_exact() {
    let s = sheared_state(200, 0.85, 1e-2, 700, 22);
    assert!(s.gamma != 0.0 && s.gamma_total > 1.0, "exercise a remapped strain");
    let text = xyz::to_string(&s);
    let back = xyz::parse(&text, "round-trip").unwrap();
    let mut want = s.in_id_order();
    want.wrap_positions();
    assert_eq!(back, want);
    assert_eq!(xyz::to_string(&back), text);
}

#[test]
fn rerun_from_a_written_file_continues_identically() {
    // Writing and reading a configuration loses nothing: continuing from the file gives
    // the same bits as continuing from the in-memory (wrapped, id-ordered) state.
    let s = sheared_state(100, 0.85, 1e-3, 300, 23);
    let mut mem = s.in_id_order();
    mem.wrap_positions();
    let file = xyz::parse(&xyz::to_string(&s), "f").unwrap();
    let go = |st: State| {
        let mut sim = Rd::new(
            st,
            RdParams {
                gdot: 1e-3,
                ..Default::default()
            },
        )
        .unwrap();
        for _ in 0..200 {
            sim.step(false).unwrap();
        }
        sim.into_state()
    };
    assert_eq!(go(mem), go(file));
}

/// A shear at N = 3000 (12 force chunks of 256) with `settings`, on `threads` threads: its
/// samples and final state, as bits.
fn shear_on(threads: usize, state: &State, settings: Settings, steps: u64) -> String {
    let plan = ShearPlan {
        settings,
        steps,
        sample_steps: steps / 5,
        segment_steps: steps / 2,
    };
    on_threads(threads, || {
        let mut at = ShearProgress::start(StateData::of(state));
        let never = AtomicBool::new(false);
        while at.done_steps < plan.steps {
            at = shear::segment(&at, &plan, &never).unwrap();
        }
        format!("{:?}", (at.samples, at.state))
    })
}

fn shear_settings(model: Model, integrator: Integrator) -> Settings {
    Settings {
        model,
        gdot: 1e-4,
        dt: 0.2,
        mass: if model == Model::Cd { 1.0 } else { 0.0 },
        skin: 0.3,
        compensated: false,
        integrator,
    }
}

/// A relaxation at N = 3000 on `threads` threads, cut at its first segment's end past
/// `time_limit`: its record (curve, looks, ending) and last state, as bits.
fn relax_on(threads: usize, state: &State, model: Model, integrator: Integrator, time_limit: f64) -> String {
    let s = RelaxSettings {
        mass: if model == Model::Cd { 1.0 } else { 0.0 },
        time_limit,
        compensated: model == Model::Rd,
        integrator,
        ..RelaxSettings::defaults(model)
    };
    on_threads(threads, || {
        let (r, end) = relax::run_to_end_with_state(state, &s, &AtomicBool::new(false), |_| {}).unwrap();
        format!("{:?}", (r, end))
    })
}

#[test]
fn every_integrator_gives_the_same_bits_on_1_2_and_4_threads_at_n_3000() {
    // Each integrator's sums (forces, RKC's error estimate and spectral bound, CD's
    // contact damping, the relaxations' observables) must not depend on how the disks are
    // split between threads: a break that only RD's shear step would show passes here
    // for none of the others.
    let start = sheared_state(3000, 0.84, 1e-3, 400, 24);
    let rkc_shear = Integrator::RkcControlled {
        tolerance: 1e-2,
        max_step: f64::INFINITY,
    };
    let runs: Vec<(&str, Box<dyn Fn(usize) -> String>)> = vec![
        (
            "RKC shear",
            Box::new(|t| shear_on(t, &start, shear_settings(Model::Rd, rkc_shear), 5000)),
        ),
        (
            "CD shear",
            Box::new(|t| shear_on(t, &start, shear_settings(Model::Cd, Integrator::Heun), 400)),
        ),
        (
            "Heun relaxation",
            Box::new(|t| relax_on(t, &start, Model::Rd, Integrator::Heun, 100.0)),
        ),
        (
            "RKC relaxation",
            Box::new(|t| relax_on(t, &start, Model::Rd, Integrator::Rkc { max_step: 5.0 }, 500.0)),
        ),
        (
            "CD relaxation",
            Box::new(|t| relax_on(t, &start, Model::Cd, Integrator::Heun, 100.0)),
        ),
    ];
    for (name, run) in &runs {
        let one = run(1);
        for threads in [2, 4] {
            assert!(run(threads) == one, "{name} differs on {threads} threads");
        }
    }
}
