//! Relaxations: tau_1 and z_1 of a small fixed state pinned, tau_spec against tau_1, the
//! early stop against the full relaxation, jammed and dilute states, and resumption.

mod common;

use common::{in_segments, sheared_state};
use jampipe::analysis::fit::FitWindow;
use jampipe::physics::State;
use jampipe::protocol::relax::{self, Ending, RelaxSettings};
use jampipe::protocol::summary::{self, Summary};
use std::sync::atomic::AtomicBool;

fn settings() -> RelaxSettings {
    RelaxSettings {
        mass: 0.0,
        ..RelaxSettings::defaults(jampipe::physics::Model::Rd)
    }
}

const WINDOW: FitWindow = FitWindow {
    p_max: 1e-7,
    p_min: 1e-12,
    min_points: 5,
};

fn relax(state: &State, s: &RelaxSettings) -> (relax::Relaxation, Summary) {
    let r = relax::run_to_end(state, s, &AtomicBool::new(false), |_| {}).unwrap();
    let summary = summary::summarize(&r, s.dt, &WINDOW, state.n());
    (r, summary)
}

/// 128 disks at phi = 0.82 sheared at gdot = 1e-3 for a strain of 1 (seed 1).
fn sheared_082() -> State {
    sheared_state(128, 0.82, 1e-3, 5000, 1)
}

fn sig(v: Option<f64>, digits: usize) -> String {
    v.map_or("none".into(), |v| format!("{:.*e}", digits - 1, v))
}

#[test]
fn a_small_relaxation_is_pinned_and_tau_spec_agrees_with_tau_1() {
    let (r, s) = relax(&sheared_082(), &settings());
    assert!(matches!(r.ending, Ending::Floor | Ending::Frozen), "{:?}", r.ending);
    let (tau1, spec) = (s.tau1.unwrap(), s.tau_spec.unwrap());
    assert!((spec / tau1 - 1.0).abs() < 0.03, "tau_spec {spec} vs tau_1 {tau1}");
    assert!(s.fit_points.unwrap() >= 20, "{s:?}");
    // At this high shear rate the sheared state has no rigid core (every particle is a
    // rattler) and the relaxed one has: z_1^start is undefined here.
    assert_eq!((s.z1_start, s.rattlers_start), (None, 128));
    assert!(s.z1.unwrap() < 4.0);
    let text = format!(
        "tau1 = {}\ntau_spec = {}\nz1 = {}\nz1_start = {}\nrattlers = {}\nrattlers_start = {}\nending = {}\n",
        sig(s.tau1, 5),
        sig(s.tau_spec, 5),
        sig(s.z1, 8),
        sig(s.z1_start, 8),
        s.rattlers,
        s.rattlers_start,
        s.ending
    );
    insta::with_settings!({snapshot_path => "../snapshots", prepend_module_to_snapshot => false, omit_expression => true}, {
        insta::assert_snapshot!("relaxation_n128_phi082", text);
    });
    // Plain position updates give what they gave before compensation existed (their
    // relax stages keep their keys, so they must keep their numbers).
    let plain = RelaxSettings {
        compensated: false,
        ..settings()
    };
    let (_, p) = relax(&sheared_082(), &plain);
    assert_eq!(sig(p.tau1, 5), "1.0614e3", "tau_1 with plain updates");
}

#[test]
fn compensated_positions_keep_the_network_down_to_the_floor() {
    // 1024 disks (L = 37.9, so doubles near L are 7.1e-15 apart): relaxed to p < 1e-11
    // and to p < 1e-13, the network (z_1, rattlers) and tau_1 must not depend on how far
    // below 1e-11 the relaxation runs (JAMPIPE_TEST_PLAIN=1 runs it with plain positions,
    // which freeze near 1e-13 and lose contacts: the test then fails).
    let mut sim = jampipe::physics::rd::Rd::new(
        sheared_state(1024, 0.83, 1e-3, 5000, 5),
        jampipe::physics::rd::RdParams {
            gdot: 1e-4,
            ..Default::default()
        },
    )
    .unwrap();
    for _ in 0..15_000 {
        sim.step(false).unwrap();
    }
    let state = sim.into_state();
    let compensated = std::env::var_os("JAMPIPE_TEST_PLAIN").is_none();
    let at = |floor: f64| {
        let (r, s) = relax(
            &state,
            &RelaxSettings {
                floor,
                compensated,
                ..settings()
            },
        );
        assert_eq!(
            r.ending,
            Ending::Floor,
            "floor {floor}: no frozen ending with compensation"
        );
        s
    };
    let (a, c) = (at(1e-11), at(1e-13));
    // Separations from both parts of the positions: the same network at both floors.
    // With updates compensated but forces from the high parts alone: 110 rattlers at
    // both, z_1 3.80744 and 3.80525 (one contact of about 1700 lost); plain updates: 115
    // rattlers, z_1 3.7844, frozen.
    assert_eq!(
        (a.rattlers, a.z1),
        (c.rattlers, c.z1),
        "rattlers and z_1 at 1e-11, then at 1e-13"
    );
    assert!(
        (c.tau1.unwrap() / a.tau1.unwrap() - 1.0).abs() < 1e-4,
        "{:?} {:?}",
        c.tau1,
        a.tau1
    );
}

#[test]
fn the_early_stop_gives_the_full_relaxations_tau_1_and_z_1_for_less() {
    let state = sheared_082();
    // Run the full relaxation to 1e-12: below that, contacts whose overlap falls under the
    // positions' round-off are lost (see README), which is not what is compared here.
    let full = relax(
        &state,
        &RelaxSettings {
            floor: 1e-12,
            ..settings()
        },
    );
    let early = relax(
        &state,
        &RelaxSettings {
            early_stop: true,
            ..settings()
        },
    );
    assert_eq!(early.0.ending, Ending::EarlyStop);
    assert!(early.0.early_margin.unwrap() > 2.0);
    let (t_full, t_early) = (full.1.tau1.unwrap(), early.1.tau1.unwrap());
    assert!((t_early / t_full - 1.0).abs() < 1e-3, "{t_early} vs {t_full}");
    assert_eq!(early.1.z1, full.1.z1);
    assert_eq!(early.1.rattlers, full.1.rattlers);
    assert!(
        early.0.steps < full.0.steps * 2 / 3,
        "{} vs {} steps",
        early.0.steps,
        full.0.steps
    );
}

#[test]
fn a_state_above_jamming_is_reported_jammed_not_fitted() {
    let (r, s) = relax(&State::random(64, 0.90, 3).unwrap(), &settings());
    assert_eq!(r.ending, Ending::Jammed);
    assert!(s.jammed && s.tau1.is_none() && s.tau_spec.is_none(), "{s:?}");
    assert_eq!(s.fit, "jammed");
    assert!(s.p_end > 1e-4, "a jammed state keeps its pressure: {}", s.p_end);
    assert!(s.z1.unwrap() > 4.0, "above isostatic: {:?}", s.z1);
}

#[test]
fn a_dilute_state_without_contacts_ends_at_once_without_tau_1() {
    // 64 disks on a square grid of spacing 2 (phi = 0.29): no contact, p = 0.
    let (x, y): (Vec<f64>, Vec<f64>) = (0..64)
        .map(|k| (1.0 + 2.0 * (k % 8) as f64, 1.0 + 2.0 * (k / 8) as f64))
        .unzip();
    let radius = (0..64).map(jampipe::physics::state::bidisperse_radius).collect();
    let state = State::new(16.0, 0.0, 0.0, x, y, radius).unwrap();
    let (r, s) = relax(&state, &settings());
    assert_eq!((r.ending, r.steps, s.p_end), (Ending::Floor, 1, 0.0));
    assert!(s.tau1.is_none() && s.tau_spec.is_none() && !s.jammed, "{s:?}");
    assert_eq!(s.fit, "too_few_points_0");
    assert_eq!((r.end.contacts, s.z1, s.rattlers), (0, None, 64));
}

#[test]
fn a_dilute_random_start_separates_its_overlapping_pairs() {
    // phi = 0.3 from random positions: the few overlapping pairs and clusters push apart
    // with rates of order 2 / d^2, which is what tau_1 measures; no rigid core exists.
    let (r, s) = relax(&State::random(64, 0.3, 4).unwrap(), &settings());
    assert!(!r.ending.jammed(), "{:?}", r.ending);
    let tau = s.tau1.unwrap();
    assert!(tau > 0.1 && tau < 10.0, "{s:?}");
    assert_eq!((s.z1, s.rattlers), (None, 64));
}

#[test]
fn a_relaxation_resumed_from_its_progress_takes_the_same_steps() {
    // Stop after two segments, keep the progress (what a checkpoint holds), go on.
    let state = sheared_state(64, 0.8, 1e-3, 2000, 5);
    let s = settings();
    let stop = AtomicBool::new(false);
    let whole = relax::run_to_end(&state, &s, &stop, |_| {}).unwrap();
    let mut at = relax::start(&state, &s);
    for _ in 0..2 {
        match relax::advance(at, 700, &s, &stop).unwrap() {
            relax::Next::Continue(next) => at = *next,
            relax::Next::Done(..) => panic!("the relaxation must outlast two segments"),
        }
    }
    let bytes = jampipe::study::payload::encode(&at);
    let mut at: relax::Progress = jampipe::study::payload::decode(&bytes).unwrap();
    let resumed = loop {
        match relax::advance(at, 10_000, &s, &stop).unwrap() {
            relax::Next::Continue(next) => at = *next,
            relax::Next::Done(r, ..) => break *r,
        }
    };
    // Segments restart the dynamics from the canonical state, so only segment lengths that
    // agree give the same bits: compare with the same segmentation done in one process.
    let mut at = relax::start(&state, &s);
    for _ in 0..2 {
        if let relax::Next::Continue(next) = relax::advance(at, 700, &s, &stop).unwrap() {
            at = *next;
        } else {
            unreachable!()
        }
    }
    let straight = loop {
        match relax::advance(at, 10_000, &s, &stop).unwrap() {
            relax::Next::Continue(next) => at = *next,
            relax::Next::Done(r, ..) => break *r,
        }
    };
    assert_eq!(resumed, straight);
    // And the physics does not depend on the segmentation beyond round-off.
    let (a, b) = (
        summary::summarize(&whole, 0.2, &WINDOW, state.n()),
        summary::summarize(&resumed, 0.2, &WINDOW, state.n()),
    );
    assert!((a.tau1.unwrap() / b.tau1.unwrap() - 1.0).abs() < 1e-6);
}

#[test]
fn a_slow_decay_is_not_called_jammed_by_the_clock() {
    // A stall time far below the time p takes to fall a decade (about 2400 tau_0 here):
    // the old rule called this relaxation jammed after 100 tau_0. The jamming test finds
    // no plateau and no rigid core, so it relaxes on to the floor, step for step as with
    // the default stall time.
    let state = sheared_082();
    let (full, s_full) = relax(&state, &settings());
    let impatient = RelaxSettings {
        stall_time: 100.0,
        ..settings()
    };
    let (r, s) = relax(&state, &impatient);
    assert!(matches!(r.ending, Ending::Floor | Ending::Frozen), "{:?}", r.ending);
    assert_eq!((r.steps, s.tau1), (full.steps, s_full.tau1));
    assert!(s.measured());
}

#[test]
fn a_relaxation_stopped_by_the_time_limit_is_unfinished_with_a_partial_tau_1() {
    let state = sheared_082();
    let (_, full) = relax(&state, &settings());
    let short = RelaxSettings {
        time_limit: 8000.0,
        ..settings()
    };
    let (r, s) = relax(&state, &short);
    assert_eq!(r.ending, Ending::Unfinished);
    assert!(!s.jammed && !s.measured(), "{s:?}");
    assert_eq!(s.fit, "unfinished");
    // The decay of the last half of the run (t = 4000 to 8000 tau_0) is nearly the
    // slowest mode's alone: close to the full relaxation's tau_1 (measured: 0.3 %
    // apart). At 1500 to 3000 tau_0 it is 13 % below: a partial estimate, counted apart.
    let (partial, tau1) = (s.tau1.unwrap(), full.tau1.unwrap());
    assert!((partial / tau1 - 1.0).abs() < 0.02, "partial {partial} against {tau1}");
    assert!(s.fit_t_start.unwrap() >= 4000.0, "{s:?}");
    assert!(s.tau_spec.is_some(), "RD's spectral estimate of the current network");
}

/// 2000 CD steps at gdot = 1e-3 from an RD state: a CD steady state, velocities and all.
fn cd_steady_state(rd: &State) -> State {
    let params = jampipe::physics::cd::CdParams {
        gdot: 1e-3,
        ..Default::default()
    };
    let mut sim = jampipe::physics::cd::Cd::new(rd.clone(), params).unwrap();
    for _ in 0..2000 {
        sim.step(false).unwrap();
    }
    sim.into_state()
}

#[test]
fn rd_and_cd_relaxations_resumed_at_every_segment_end_are_the_ones_run_straight() {
    // The progress encoded and decoded (what a checkpoint holds) after every segment,
    // against the same segments run in one process: RD at phi = 0.82, and CD (a
    // relaxation with inertia, its resume not tested elsewhere) from a CD steady state.
    // tests/jamming.rs resumes one across pending peaks.
    let rd = sheared_082();
    let mut cd_settings = RelaxSettings::defaults(jampipe::physics::Model::Cd);
    cd_settings.time_limit = 2e4;
    let cd = cd_steady_state(&rd);
    for (name, state, s, len) in [("RD", &rd, settings(), 3000), ("CD", &cd, cd_settings, 500)] {
        let (straight, _) = in_segments(state, &s, len, false);
        let (resumed, _) = in_segments(state, &s, len, true);
        assert!(
            straight == resumed,
            "{name}: resumed at every segment end, the record differs"
        );
        assert!(
            straight.curve.len() > 300 && straight.steps > 20 * len,
            "{name}: {straight:?}"
        );
    }
}

#[test]
fn a_cd_curve_has_a_point_per_tenth_of_ln_p_in_the_fit_window() {
    // CD from a CD steady state of 128 disks, to the floor: below fit_max the curve takes
    // a point whenever ln p fell by 0.1 (the log time grid alone left 2-4 points after a
    // late collision); RD's curve of the same state stays on the time grid.
    let rd_state = sheared_state(128, 0.82, 1e-3, 4000, 5);
    let cd_state = cd_steady_state(&rd_state);
    let cd_settings = RelaxSettings::defaults(jampipe::physics::Model::Cd);
    let (cd, _) = in_segments(&cd_state, &cd_settings, 100_000, false);
    let (rd, _) = in_segments(&rd_state, &settings(), 100_000, false);
    let window = |r: &jampipe::protocol::relax::Relaxation| -> Vec<f64> {
        (r.curve.iter().map(|c| c.pressure))
            .filter(|&p| p < cd_settings.fit_max && p > 10.0 * cd_settings.floor)
            .collect()
    };
    let (cd_window, rd_window) = (window(&cd), window(&rd));
    assert_eq!(cd.ending.name(), "floor", "{:?}", cd.ending);
    // ln(1e-7 / 1e-12) = 11.5: at least 115 points on the way down.
    assert!(cd_window.len() >= 115, "{} CD points in the window", cd_window.len());
    // Nine in ten steps between points are 0.1 in ln p (observed every 10 steps); the
    // others follow the tops of collisions, which p leaves faster.
    let mut drops: Vec<f64> = cd_window.windows(2).map(|w| (w[0] / w[1]).ln().abs()).collect();
    drops.sort_by(f64::total_cmp);
    let p90 = drops[drops.len() * 9 / 10];
    assert!(p90 < 0.12, "CD: 90 % of the steps in ln p below {p90}");
    // RD: the grid's 100 points per decade of time, fewer in a decay this fast.
    assert!(rd_window.len() < cd_window.len() / 2, "{} RD points", rd_window.len());
}
