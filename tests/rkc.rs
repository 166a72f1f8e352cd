//! Relaxations by RKC (`integrator: rkc`) against Heun's: the same tau_1, tau_spec and
//! final network for fewer force evaluations, the same bits on any thread count and
//! across segments and a resume, and clear refusals where RKC does not apply.

mod common;

use common::{on_threads, sheared_state};
use jampipe::analysis::fit::FitWindow;
use jampipe::physics::State;
use jampipe::physics::dynamics::{Dynamics, Integrator, Settings};
use jampipe::protocol::relax::{self, Ending, RelaxSettings, Relaxation};
use jampipe::protocol::summary::{self, Summary};
use std::sync::atomic::AtomicBool;

fn settings(integrator: Integrator) -> RelaxSettings {
    RelaxSettings {
        model: jampipe::physics::Model::Rd,
        mass: 0.0,
        dt: 0.2,
        skin: 0.3,
        floor: 1e-12,
        time_limit: 1e6,
        stall_time: 1e5,
        fit_max: 1e-7,
        early_stop: false,
        compensated: true,
        integrator,
    }
}

const RKC: Integrator = Integrator::Rkc { max_step: 10.0 };

const WINDOW: FitWindow = FitWindow {
    p_max: 1e-7,
    p_min: 1e-11,
    min_points: 5,
};

fn relax(state: &State, s: &RelaxSettings) -> (Relaxation, Summary) {
    let r = relax::run_to_end(state, s, &AtomicBool::new(false), |_| {}).unwrap();
    let summary = summary::summarize(&r, s.dt, &WINDOW, state.n());
    (r, summary)
}

fn relative(a: Option<f64>, b: Option<f64>) -> f64 {
    (a.unwrap() / b.unwrap() - 1.0).abs()
}

#[test]
fn rkc_relaxes_to_heuns_tau_and_network_for_fewer_force_evaluations() {
    for seed in [1, 2] {
        let state = sheared_state(256, 0.82, 1e-3, 5000, seed);
        let (rh, heun) = relax(&state, &settings(Integrator::Heun));
        let (rr, rkc) = relax(&state, &settings(RKC));
        assert_eq!((heun.ending, rkc.ending), (Ending::Floor, Ending::Floor));
        // Heun at 0.2 is itself within ~1e-5 of the continuous tau_1 from sheared states
        // (pipelines/README, work-precision); RKC's own error is below 1e-3.
        assert!(
            relative(rkc.tau1, heun.tau1) < 1e-3,
            "seed {seed}: {:?} {:?}",
            rkc.tau1,
            heun.tau1
        );
        assert!(relative(rkc.tau_spec, heun.tau_spec) < 1e-3, "seed {seed}");
        assert_eq!((rkc.z1, rkc.rattlers), (heun.z1, heun.rattlers), "seed {seed}");
        let (fh, fr) = (rh.force_evaluations.unwrap(), rr.force_evaluations.unwrap());
        // Heun: two per step and its stability checks; RKC at least 4x fewer here.
        assert!(
            fh >= 2 * rh.steps && fh < 2 * rh.steps + rh.steps / 50,
            "{fh} for {} steps",
            rh.steps
        );
        assert!(fr * 4 < fh, "seed {seed}: rkc {fr} against heun {fh} force evaluations");
        // The record's steps are time / dt for both: RKC sees the floor when Heun does
        // (within a step of at most 50 units), ends that step, then runs its Heun tail.
        let reached = rr.steps - relax::rkc::TAIL_STEPS;
        assert!(
            reached.abs_diff(rh.steps) <= 100,
            "rkc {reached} + tail, heun {}",
            rh.steps
        );
    }
}

#[test]
fn rkc_gives_the_same_bits_on_any_thread_count_and_across_a_resume() {
    let state = sheared_state(600, 0.82, 1e-3, 3000, 3);
    let s = settings(RKC);
    let stop = AtomicBool::new(false);
    let whole = |threads| on_threads(threads, || relax::run_to_end(&state, &s, &stop, |_| {}).unwrap());
    let one = whole(1);
    assert_eq!(one, whole(2));
    assert_eq!(one, whole(4));
    // The segments of run_to_end, with the progress encoded and decoded after the second
    // (what a checkpoint and a resume do), on two threads.
    let segment = jampipe::protocol::defaults::SEGMENT_STEPS.default;
    let resumed = on_threads(2, || {
        let mut at = relax::start(&state, &s);
        for k in 0.. {
            match relax::advance(at, segment, &s, &stop).unwrap() {
                relax::Next::Continue(next) => {
                    at = *next;
                    if k == 1 {
                        let bytes = jampipe::study::payload::encode(&at);
                        at = jampipe::study::payload::decode(&bytes).unwrap();
                    }
                }
                relax::Next::Done(r, ..) => return *r,
            }
        }
        unreachable!()
    });
    assert!(one.steps > 2 * segment, "the relaxation must outlast two segments");
    assert_eq!(one, resumed);
}

#[test]
fn rkc_relaxes_a_dilute_state_and_a_pair_at_full_overlap() {
    // No contacts left: the rate estimate is 0, the steps still work, z_1 is undefined.
    let (r, s) = relax(&State::random(64, 0.3, 4).unwrap(), &settings(RKC));
    assert_eq!((r.ending, s.z1, s.rattlers), (Ending::Floor, None, 64));
    // Two disks on top of each other (the force is the pair's fixed push apart).
    let mut pair = State::random(16, 0.5, 2).unwrap();
    (pair.x[1], pair.y[1]) = (pair.x[0], pair.y[0]);
    let (r, _) = relax(&pair, &settings(RKC));
    assert!(r.p_end.is_finite() && r.p_end < 1e-12 && r.curve.iter().all(|c| c.pressure.is_finite()));
}

#[test]
fn rkc_is_refused_for_cd_and_bad_rates_with_the_reason() {
    let base = Settings {
        model: jampipe::physics::Model::Rd,
        gdot: 0.0,
        dt: 0.2,
        mass: 0.0,
        skin: 0.3,
        compensated: true,
        integrator: RKC,
    };
    let state = || State::random(64, 0.8, 1).unwrap();
    let err = |s: Settings| Dynamics::new(state(), &s).err().expect("refused").to_string();
    let cd = err(Settings {
        model: jampipe::physics::Model::Cd,
        mass: 1.0,
        ..base
    });
    assert!(
        cd.contains("rkc is for RD") && cd.contains("use integrator heun"),
        "{cd}"
    );
    let shear = err(Settings { gdot: -1e-4, ..base });
    assert!(shear.contains("gdot = -0.0001"), "{shear}");
    let bound = err(Settings {
        integrator: Integrator::Rkc { max_step: -1.0 },
        ..base
    });
    assert!(bound.contains("max_step = -1"), "{bound}");
    assert!(Dynamics::new(state(), &base).is_ok());
}

#[test]
fn rkc_finds_a_state_above_jamming_jammed_and_relaxes_sixteen_disks() {
    let (r, s) = relax(&State::random(64, 0.95, 3).unwrap(), &settings(RKC));
    assert_eq!(r.ending, Ending::Jammed, "{s:?}");
    assert!(s.z1.unwrap() > 4.0 && r.p_end.is_finite() && r.p_end > 1e-4, "{s:?}");
    let (r, _) = relax(&State::random(16, 0.8, 1).unwrap(), &settings(RKC));
    assert!(r.curve.iter().all(|c| c.pressure.is_finite() && c.energy.is_finite()));
}

/// The default step bound (max_step 5) where README quotes it (phi = 0.83, tau_1 of a few
/// thousand): tau_1 and tau_spec as Heun's to the measured accuracy, the same networks,
/// and the measured gain in force evaluations, with margins of 2-3x, not orders.
#[test]
fn rkc_at_the_default_bound_keeps_heuns_tau_and_network_for_the_measured_gain() {
    let default = Integrator::Rkc {
        max_step: jampipe::protocol::defaults::MAX_STEP.default,
    };
    let (mut heun_evals, mut rkc_evals, mut offs) = (0, 0, Vec::new());
    for seed in [1, 2, 3] {
        let state = sheared_state(256, 0.83, 1e-3, 5000, seed);
        let (rh, heun) = relax(&state, &settings(Integrator::Heun));
        let (rr, rkc) = relax(&state, &settings(default));
        assert_eq!((heun.ending, rkc.ending), (Ending::Floor, Ending::Floor), "seed {seed}");
        assert_eq!((rkc.z1, rkc.rattlers), (heun.z1, heun.rattlers), "seed {seed}");
        let off = relative(rkc.tau1, heun.tau1).max(relative(rkc.tau_spec, heun.tau_spec));
        eprintln!(
            "seed {seed}: tau1 {:?} / {:?}, off {off:.2e}, evaluations {} / {}",
            rkc.tau1,
            heun.tau1,
            rr.force_evaluations.unwrap(),
            rh.force_evaluations.unwrap()
        );
        offs.push(off);
        heun_evals += rh.force_evaluations.unwrap();
        rkc_evals += rr.force_evaluations.unwrap();
    }
    // Measured (2026-12-24): tau_1 off by 3.9e-4, 2.0e-3 and 2.8e-4 (single relaxations;
    // README's 1.4e-5 is the median of 12 against the dt -> 0 limit), 6.74x fewer
    // evaluations in all. The gain is bounded from both sides: a step bound twice the
    // default gives 9.4x (and 4e-3 off), a looser control passes any one-sided check.
    offs.sort_by(f64::total_cmp);
    let (median, worst) = (offs[1], offs[2]);
    let gain = heun_evals as f64 / rkc_evals as f64;
    eprintln!("median {median:.2e}, worst {worst:.2e}, gain {gain:.2}");
    assert!(
        median < 1e-3,
        "tau_1 or tau_spec off by {median:.2e} in the median (measured 3.9e-4)"
    );
    assert!(worst < 5e-3, "tau_1 or tau_spec off by {worst:.2e} (measured 2.0e-3)");
    assert!(
        gain > 5.5 && gain < 8.5,
        "{gain:.2}x fewer evaluations (measured 6.74x)"
    );
}

/// RKC relaxations stepped by error control against the step's displacement
/// (`relax_tolerance`).
const CONTROLLED: Integrator = Integrator::RkcRelative {
    tolerance: 0.3,
    max_step: f64::INFINITY,
};

#[test]
fn error_controlled_rkc_relaxes_to_heuns_tau_and_network_and_the_same_bits_on_resume() {
    let state = sheared_state(256, 0.82, 1e-3, 5000, 1);
    let (rh, heun) = relax(&state, &settings(Integrator::Heun));
    let (rc, controlled) = relax(&state, &settings(CONTROLLED));
    assert_eq!((heun.ending, controlled.ending), (Ending::Floor, Ending::Floor));
    eprintln!(
        "tau_1 {:?} against {:?}, {} against {} force evaluations",
        controlled.tau1,
        heun.tau1,
        rc.force_evaluations.unwrap(),
        rh.force_evaluations.unwrap()
    );
    // Measured: tau_1 8.2e-3 above Heun's for 14.5x fewer evaluations. A tolerance
    // against the step's displacement bounds the decay rate's error per step only to
    // about the tolerance itself: looser than the schedule's 1e-3 (docs/methods.md, "RKC
    // relaxations by error control").
    assert!(
        relative(controlled.tau1, heun.tau1) < 1.5e-2,
        "{:?} {:?}",
        controlled.tau1,
        heun.tau1
    );
    assert_eq!((controlled.z1, controlled.rattlers), (heun.z1, heun.rattlers));
    // 14.5x fewer evaluations, bounded from both sides as the schedule's gain above.
    let gain = rh.force_evaluations.unwrap() as f64 / rc.force_evaluations.unwrap() as f64;
    assert!(
        gain > 10.0 && gain < 20.0,
        "{gain:.2}x fewer evaluations (measured 14.5x)"
    );
    // Every segment starts the controller afresh from its canonical state, so a resume
    // from the encoded progress takes the same steps, on any thread count.
    let s = settings(CONTROLLED);
    let stop = AtomicBool::new(false);
    let segment = jampipe::protocol::defaults::SEGMENT_STEPS.default;
    let resumed = on_threads(2, || {
        let mut at = relax::start(&state, &s);
        loop {
            match relax::advance(at, segment, &s, &stop).unwrap() {
                relax::Next::Continue(next) => {
                    let bytes = jampipe::study::payload::encode(&*next);
                    at = jampipe::study::payload::decode(&bytes).unwrap();
                }
                relax::Next::Done(r, ..) => return *r,
            }
        }
    });
    assert!(rc.steps > 2 * segment, "the relaxation must outlast two segments");
    assert_eq!(rc, resumed);
    assert_eq!(rc, on_threads(4, || relax(&state, &s).0));
}
