//! What a relaxation measured, with tau_1 fitted from its stored p(t): the row of
//! relaxations.csv and the object `jampipe relax --json` prints.

use super::relax::{Ending, Relaxation};
use crate::analysis::fit::{FitWindow, NoFit, fit_decay};
use serde::{Deserialize, Serialize};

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
    /// How tau1 was obtained: fitted, tau_spec (early stop), jammed, not_decaying, or
    /// too_few_points_K.
    pub fit: String,
    pub fit_points: Option<usize>,
    pub fit_t_start: Option<f64>,
    pub fit_t_end: Option<f64>,
    pub fit_max_deviation: Option<f64>,
    pub steps: u64,
    pub list_builds: u64,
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
        _ => fit_decay(&t, &p, window).map_err(why),
    };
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
            (Ok(_), _) => "fitted".to_string(),
            (Err(why), _) => why.clone(),
        },
        fit_points: decay.map(|d| d.points),
        fit_t_start: decay.map(|d| d.t_start),
        fit_t_end: decay.map(|d| d.t_end),
        fit_max_deviation: decay.map(|d| d.max_deviation),
        steps: r.steps,
        list_builds: r.list_builds,
        cpu_seconds: None,
    }
}
