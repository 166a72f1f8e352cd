//! What a relaxation measured, with tau_1 fitted from its stored p(t): the row of
//! relaxations.csv and the object `jampipe relax --json` prints.

use super::relax::{Ending, Relaxation};
use crate::analysis::fit::{FitWindow, NoFit, fit_decay};
use serde::{Deserialize, Serialize};

/// A rise of p by more than this factor from one point of the curve to the next is a
/// collision (in CD, a disk that kept its velocity after the shear stopped hits the
/// network), not part of the network's decay.
pub const JUMP_FACTOR: f64 = 2.0;

/// What a relaxation measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub tau1: Option<f64>,
    pub tau1_err: Option<f64>,
    pub tau_spec: Option<f64>,
    pub z1: Option<f64>,
    pub z1_start: Option<f64>,
    pub dz1: Option<f64>,
    pub rattlers: usize,
    pub rattlers_start: usize,
    pub p_start: f64,
    pub p_end: f64,
    pub jammed: bool,
    pub ending: Ending,
    /// How tau1 was obtained: fitted, fitted_after_jump (over the points after the last
    /// collision in the window), fitted_across_jump (too few points after it: the fit
    /// spans a collision and is not clean), unfinished, tau_spec (early stop), jammed,
    /// not_decaying, or too_few_points_K.
    pub fit: String,
    /// Collisions (rises of p by more than [`JUMP_FACTOR`]) inside the fit window.
    pub fit_jumps: usize,
    pub fit_points: Option<usize>,
    pub fit_t_start: Option<f64>,
    pub fit_t_end: Option<f64>,
    pub fit_max_deviation: Option<f64>,
    /// Time / dt at the end (Heun's steps; see `protocol::relax::Relaxation::steps`).
    pub steps: u64,
    pub list_builds: u64,
    /// Force evaluations, stability estimates included (None: relaxed before they were
    /// counted).
    pub force_evaluations: Option<u64>,
    /// For a jammed relaxation: the lowest eigenvalue of the Hessian of its rattler-free
    /// network at the minimum (translations projected out), and the rms force per disk
    /// over the mean contact force there.
    pub hessian_min: Option<f64>,
    pub force_residual: Option<f64>,
    /// Jamming looks that found negative curvature, and the time from the first to the
    /// last of them (tau_0): how long the relaxation sat near saddles.
    pub unstable_looks: u32,
    pub unstable_time: Option<f64>,
    /// Why the last jamming look that did not find the relaxation jammed said so (no
    /// rigid core, negative curvature, the network changes on the way to force balance,
    /// ...); None without such a look.
    pub last_look: Option<String>,
    /// CPU seconds the relaxation cost when it was computed (from its stage's manifest;
    /// measured, so not reproducible: only cost.csv and its figure use it).
    pub cpu_seconds: Option<f64>,
}

impl Summary {
    /// Whether the relaxation ran to its end unjammed, so that its tau_1 and z_1 enter a
    /// point's statistics (an unfinished one is counted apart: its tau_1 is partial).
    pub fn measured(&self) -> bool {
        !self.jammed && self.ending != Ending::Unfinished
    }
}

/// Fits tau_1 over `window`, unless the relaxation jammed (never fitted), stopped early
/// (tau_1 = tau_spec, which the early stop certified) or is unfinished (tau_1 is then the
/// decay of ln p over the last half of its time, whatever the window: a partial
/// estimate, labelled `unfinished`).
pub fn summarize(r: &Relaxation, dt: f64, window: &FitWindow) -> Summary {
    let t: Vec<f64> = r.curve.iter().map(|c| c.step as f64 * dt).collect();
    let p: Vec<f64> = r.curve.iter().map(|c| c.pressure).collect();
    let why = |e: NoFit| match e {
        NoFit::TooFewPoints(k) => format!("too_few_points_{k}"),
        NoFit::NotDecaying => "not_decaying".to_string(),
    };
    let cut = after_last_jump(&p, window);
    let fit = match r.ending {
        Ending::EarlyStop => Err("tau_spec".to_string()),
        e if e.jammed() => Err("jammed".to_string()),
        Ending::Unfinished => {
            let half = t.partition_point(|&x| x < 0.5 * t.last().copied().unwrap_or(0.0));
            let open = FitWindow {
                p_max: f64::INFINITY,
                p_min: 0.0,
                ..*window
            };
            fit_decay(&t[half..], &p[half..], &open).map_err(why)
        }
        _ => {
            let from = cut.unwrap_or(0);
            fit_decay(&t[from..], &p[from..], window).map_err(why)
        }
    };
    let jumps = jumps(&p, window).count();
    let decay = fit.as_ref().ok();
    Summary {
        tau1: match r.ending {
            Ending::EarlyStop => r.tau_spec,
            _ => decay.map(|d| d.tau),
        },
        tau1_err: decay.map(|d| d.tau_err),
        tau_spec: r.tau_spec,
        z1: r.end.z1,
        z1_start: r.start.z1,
        dz1: r.end.z1.map(|z| 4.0 - z),
        rattlers: r.end.rattlers,
        rattlers_start: r.start.rattlers,
        p_start: r.p_start,
        p_end: r.p_end,
        jammed: r.ending.jammed(),
        ending: r.ending,
        fit: match (&fit, r.ending) {
            (Ok(_), Ending::Unfinished) => "unfinished".to_string(),
            (Ok(_), _) if cut.is_some() => "fitted_after_jump".to_string(),
            (Ok(_), _) if jumps > 0 => "fitted_across_jump".to_string(),
            (Ok(_), _) => "fitted".to_string(),
            (Err(why), _) => why.clone(),
        },
        fit_jumps: jumps,
        fit_points: decay.map(|d| d.points),
        fit_t_start: decay.map(|d| d.t_start),
        fit_t_end: decay.map(|d| d.t_end),
        fit_max_deviation: decay.map(|d| d.max_deviation),
        steps: r.steps,
        list_builds: r.list_builds,
        force_evaluations: r.force_evaluations,
        hessian_min: r.minimum.map(|m| m.hessian_min),
        force_residual: r.minimum.map(|m| m.residual),
        unstable_looks: r.stability.as_ref().map_or(0, |l| l.unstable),
        unstable_time: r.stability.as_ref().and_then(|l| l.unstable_time()),
        last_look: r.stability.as_ref().and_then(|l| l.last_reason.clone()),
        cpu_seconds: None,
    }
}

/// Positions k of the curve where p rose by more than [`JUMP_FACTOR`] from k - 1, with
/// p_k inside the window.
fn jumps<'a>(p: &'a [f64], w: &FitWindow) -> impl Iterator<Item = usize> + 'a {
    let (lo, hi) = (w.p_min, w.p_max);
    (1..p.len()).filter(move |&k| p[k] > JUMP_FACTOR * p[k - 1] && p[k] < hi && p[k] > lo)
}

/// Where the fit starts when it is cut: after the last collision in the window, if enough
/// points of the window follow it (the decay that reaches the floor, of the network whose
/// z_1 is measured). None without a collision, or with too few points after it (the fit
/// then spans the collision, and says so).
fn after_last_jump(p: &[f64], w: &FitWindow) -> Option<usize> {
    let last = jumps(p, w).last()?;
    let after = p[last..].iter().filter(|&&x| x < w.p_max && x > w.p_min).count();
    (after >= w.min_points.max(3)).then_some(last)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::relax::{Contacts, CurvePoint};

    /// p(t) on a grid of 10 tau_0: tau 100 until t = 1500, then a collision lifts p by
    /// 1e3 and it decays with tau 300.
    fn collided() -> Relaxation {
        let curve: Vec<CurvePoint> = (0..=60)
            .map(|k| {
                let t = 50.0 * k as f64;
                let p = if t < 1500.0 {
                    1e-6 * (-t / 100.0).exp()
                } else {
                    1e3 * 1e-6 * (-15.0f64).exp() * (-(t - 1500.0) / 300.0).exp()
                };
                CurvePoint {
                    step: (t / 0.2) as u64,
                    energy: p * p,
                    pressure: p,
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

    #[test]
    fn a_collision_in_the_window_is_cut_off_the_fit() {
        let w = FitWindow {
            p_max: 1e-7,
            p_min: 1e-20,
            min_points: 5,
        };
        let s = summarize(&collided(), 0.2, &w);
        assert_eq!((s.fit.as_str(), s.fit_jumps), ("fitted_after_jump", 1));
        assert!((s.tau1.unwrap() / 300.0 - 1.0).abs() < 1e-9, "{s:?}");
        assert!(s.fit_t_start.unwrap() >= 1500.0);
        // With too few points after it, the fit spans the collision and says so.
        let across = FitWindow { min_points: 40, ..w };
        let s = summarize(&collided(), 0.2, &across);
        assert_eq!((s.fit.as_str(), s.fit_jumps), ("fitted_across_jump", 1));
        assert!(s.fit_max_deviation.unwrap() > 1.0, "{s:?}");
        let late = FitWindow { min_points: 100, ..w };
        let s = summarize(&collided(), 0.2, &late);
        assert_eq!((s.fit.as_str(), s.fit_jumps), ("too_few_points_56", 1));
    }
}
