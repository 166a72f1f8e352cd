//! summarize on curves whose answer is known.

use super::*;
use crate::protocol::relax::{Contacts, CurvePoint};

/// A relaxation whose p(t), sampled every 50 tau_0 up to `t_end`, is `p`.
fn relaxation(p: impl Fn(f64) -> f64, t_end: f64) -> Relaxation {
    let curve: Vec<CurvePoint> = (0..=(t_end / 50.0) as u64)
        .map(|k| {
            let t = 50.0 * k as f64;
            CurvePoint {
                step: (t / 0.2) as u64,
                energy: p(t) * p(t),
                pressure: p(t),
            }
        })
        .collect();
    let none = Contacts {
        contacts: 0,
        z1: None,
        rattlers: 0,
    };
    Relaxation {
        ending: Ending::Floor,
        steps: curve.last().unwrap().step + 1,
        list_builds: 1,
        force_evaluations: None,
        p_start: curve[0].pressure,
        p_end: curve.last().unwrap().pressure,
        curve,
        start: none,
        end: none,
        tau_spec: None,
        early_margin: None,
        stability: None,
        minimum: None,
    }
}

/// tau 100 until t = 1500, then a collision lifts p by 1e3 and it decays with tau 300.
fn collided() -> Relaxation {
    let p = |t: f64| {
        if t < 1500.0 {
            1e-6 * (-t / 100.0).exp()
        } else {
            1e3 * 1e-6 * (-15.0f64).exp() * (-(t - 1500.0) / 300.0).exp()
        }
    };
    relaxation(p, 3000.0)
}

const WIDE: FitWindow = FitWindow {
    p_max: 1e-7,
    p_min: 1e-20,
    min_points: 5,
};

#[test]
fn a_collision_in_the_window_is_cut_off_the_fit() {
    let w = WIDE;
    let s = summarize(&collided(), 0.2, &w, 64);
    assert_eq!((s.fit.as_str(), s.fit_jumps), ("fitted_after_jump", 1));
    assert!((s.tau1.unwrap() / 300.0 - 1.0).abs() < 1e-9, "{s:?}");
    assert!(s.fit_t_start.unwrap() >= 1500.0);
    assert!(s.measured());
    // With too few points after it, no tau_1: the fit never spans the collision.
    let few = FitWindow { min_points: 40, ..w };
    let s = summarize(&collided(), 0.2, &few, 64);
    assert_eq!((s.fit.as_str(), s.fit_jumps, s.tau1), ("too_few_points_31", 1, None));
    assert!(s.refused() && !s.measured());
}

#[test]
fn a_spike_that_falls_back_onto_the_decay_is_stepped_over() {
    // tau 500, and at t = 4000 a collision lifts one point 6x; the next is on the line.
    let p = |t: f64| 1e-8 * (-t / 500.0).exp() * if t == 4000.0 { 6.0 } else { 1.0 };
    let s = summarize(&relaxation(p, 20000.0), 0.2, &WIDE, 64);
    assert_eq!((s.fit.as_str(), s.fit_jumps), ("fitted_past_collisions", 1), "{s:?}");
    assert!((s.tau1.unwrap() / 500.0 - 1.0).abs() < 1e-9 && s.measured(), "{s:?}");
}

#[test]
fn a_collision_that_lifts_p_out_of_the_window_is_counted_and_cut_off() {
    // The replica of issue 25: tau = 1000 down to 2.5e-8, a collision to 5e-7 (above
    // p_max = 1e-7), then tau = 2000. A fit over the whole window was 20 % off.
    let t_hit = 1000.0 * (1e-6f64 / 2.5e-8).ln();
    let p = |t: f64| {
        if t < t_hit {
            1e-6 * (-t / 1000.0).exp()
        } else {
            5e-7 * (-(t - t_hit) / 2000.0).exp()
        }
    };
    let s = summarize(&relaxation(p, 60000.0), 0.2, &WIDE, 64);
    assert_eq!((s.fit.as_str(), s.fit_jumps), ("fitted_after_jump", 1), "{s:?}");
    assert!((s.tau1.unwrap() / 2000.0 - 1.0).abs() < 1e-9, "{s:?}");
}

#[test]
fn a_small_rise_cuts_the_fit_and_a_bent_decay_is_refused() {
    // A rise by 1.5 (below a collision's factor 2) at t = 3000 between tau 500 and 800.
    let p = |t: f64| {
        if t < 3000.0 {
            1e-8 * (-t / 500.0).exp()
        } else {
            1.5e-8 * (-6.0f64).exp() * (-(t - 3000.0) / 800.0).exp()
        }
    };
    let s = summarize(&relaxation(p, 20000.0), 0.2, &WIDE, 64);
    assert_eq!((s.fit.as_str(), s.fit_jumps), ("fitted_after_rise", 0), "{s:?}");
    assert!((s.tau1.unwrap() / 800.0 - 1.0).abs() < 1e-9, "{s:?}");
    // tau 100 bending into tau 1000 with no rise: no single exponential.
    let bent = |t: f64| 1e-8 * ((-t / 100.0).exp() + 1e-6 * (-t / 1000.0).exp());
    let s = summarize(&relaxation(bent, 20000.0), 0.2, &WIDE, 64);
    assert_eq!((s.fit.as_str(), s.tau1), ("not_exponential", None), "{s:?}");
    assert!(s.fit_max_deviation.unwrap() > MAX_DEVIATION && s.refused(), "{s:?}");
    // A clean decay is fitted whole.
    let clean = |t: f64| 1e-8 * (-t / 700.0).exp();
    let s = summarize(&relaxation(clean, 20000.0), 0.2, &WIDE, 64);
    assert_eq!(s.fit, "fitted");
    assert!((s.tau1.unwrap() / 700.0 - 1.0).abs() < 1e-9 && s.fit_max_deviation.unwrap() < 1e-9);
}

#[test]
fn an_unfinished_relaxation_that_is_not_decaying_is_stuck() {
    // Runs of 20000 tau_0 cut by the time limit; the partial fit spans the last half.
    let cut = |p: &dyn Fn(f64) -> f64| {
        let mut r = relaxation(p, 20000.0);
        r.ending = Ending::Unfinished;
        summarize(&r, 0.2, &WIDE, 64)
    };
    // tau 8000 (0.4 of the run: p fell by e^1.25 over the last half): still decaying.
    let s = cut(&|t| 1e-3 * (-t / 8000.0).exp());
    assert_eq!((s.ending, s.fit.as_str()), (Ending::Unfinished, "unfinished"));
    assert!((s.tau1.unwrap() / 8000.0 - 1.0).abs() < 1e-9, "{s:?}");
    // tau 12000 (0.6 of the run: by e^0.83): stuck, no tau_1, in no statistic.
    let s = cut(&|t| 1e-3 * (-t / 12000.0).exp());
    assert_eq!(
        (s.ending, s.fit.as_str(), s.tau1),
        (Ending::Stuck, "stuck", None),
        "{s:?}"
    );
    assert!(!s.measured() && !s.refused() && !s.jammed);
    // A rising p, and a flat one, are stuck too.
    for p in [&(|t: f64| 1e-4 * (1.0 + t / 1e5)) as &dyn Fn(f64) -> f64, &|_| 3.2e-4] {
        let s = cut(p);
        assert_eq!((s.ending, s.tau1), (Ending::Stuck, None), "{s:?}");
    }
}

#[test]
fn an_unfinished_relaxation_that_measured_its_window_is_fitted_there() {
    // The paper's window 1e-7 > p > 1e-12; tau 1000 from p = 1e-6, cut at t = 12000
    // (p = 6e-12, above the floor): 195 points in the window, one exponential.
    let paper = FitWindow {
        p_max: 1e-7,
        p_min: 1e-12,
        min_points: 5,
    };
    let cut = |t_end: f64| {
        let mut r = relaxation(|t| 1e-6 * (-t / 1000.0).exp(), t_end);
        r.ending = Ending::Unfinished;
        summarize(&r, 0.2, &paper, 64)
    };
    let s = cut(12000.0);
    assert_eq!((s.ending, s.fit.as_str()), (Ending::Unfinished, FITTED_UNFINISHED));
    assert!((s.tau1.unwrap() / 1000.0 - 1.0).abs() < 1e-9 && s.measured(), "{s:?}");
    assert!(s.fit_points.unwrap() > 150 && s.fit_t_start.unwrap() > 2300.0, "{s:?}");
    // Cut before p reached the window: the partial decay of the last half, counted
    // apart (an estimate, in no mean).
    let s = cut(2000.0);
    assert_eq!((s.ending, s.fit.as_str()), (Ending::Unfinished, "unfinished"));
    assert!(!s.measured() && (s.tau1.unwrap() / 1000.0 - 1.0).abs() < 1e-9, "{s:?}");
    // In the window with too few points for a fit: partial too.
    let s = cut(2400.0);
    assert_eq!(s.fit, "unfinished", "{s:?}");
}

#[test]
fn delta_z1_counts_floppy_modes_at_finite_n() {
    // A core of N' = 60 disks (64 less 4 rattlers) with N_c = 2N' - 2 - 5 contacts has
    // 5 floppy modes: delta z_1 = 2 * 5 / N'; the paper's 4 - z_1 adds 4/N' to it.
    let core = 60;
    let z1 = 2.0 * (2 * core - 2 - 5) as f64 / core as f64;
    assert!((finite_n_dz1(z1, core) - 10.0 / 60.0).abs() < 1e-12);
    let mut r = relaxation(|t| 1e-8 * (-t / 700.0).exp(), 20000.0);
    r.end.z1 = Some(z1);
    r.end.rattlers = 4;
    let s = summarize(&r, 0.2, &WIDE, 64);
    assert!((s.dz1.unwrap() - 10.0 / 60.0).abs() < 1e-12, "{s:?}");
    assert!((s.dz1_paper.unwrap() - s.dz1.unwrap() - 4.0 / 60.0).abs() < 1e-12);
}

#[test]
fn a_stretch_after_a_collision_must_span_a_decade_of_p() {
    // tau 100, then a collision at t = 1500 lifts p to 1e-9 in a window that ends at
    // 2e-10: 0.7 decades of decay after it, too short for a tau_1 however many points.
    let p = |t: f64| {
        if t < 1500.0 {
            1e-6 * (-t / 100.0).exp()
        } else {
            1e-9 * (-(t - 1500.0) / 300.0).exp()
        }
    };
    let w = FitWindow {
        p_max: 1e-7,
        p_min: 2e-10,
        min_points: 5,
    };
    let s = summarize(&relaxation(p, 2100.0), 0.2, &w, 64);
    assert_eq!((s.fit.as_str(), s.fit_jumps, s.tau1), ("too_short", 1, None), "{s:?}");
    assert!(s.refused());
    // The same curve with the window's bottom a decade lower: fitted after the jump.
    let deeper = FitWindow { p_min: 2e-11, ..w };
    let s = summarize(&relaxation(p, 2900.0), 0.2, &deeper, 64);
    assert_eq!(s.fit.as_str(), "fitted_after_jump", "{s:?}");
    assert!((s.tau1.unwrap() / 300.0 - 1.0).abs() < 1e-9, "{s:?}");
}
