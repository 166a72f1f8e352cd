//! What a relaxation measured, with tau_1 fitted from its stored p(t): the row of
//! relaxations.csv and the object `jampipe relax --json` prints.

use super::collisions::fit_past_spikes;
use super::relax::{Ending, Relaxation};
use crate::analysis::fit::{FitWindow, NoFit, fit_decay};
use serde::{Deserialize, Serialize};

/// A rise of p by more than this factor from one point of the curve to the next is a
/// collision (in CD, a disk that kept its velocity after the shear stopped hits the
/// network), not part of the network's decay.
pub const JUMP_FACTOR: f64 = 2.0;

/// A fit whose largest |ln p - fit| exceeds this is no single exponential (p off the
/// line by more than 28 % somewhere in the window): its tau_1 is refused. Measured: clean
/// RD fits deviate by 0.009 or less (cd-vs-rd.yaml, N = 256) and 0.014 to 0.06
/// (near-jamming.yaml, N = 1024); CD fits spanning a collision by 1.6 to 7.1.
pub const MAX_DEVIATION: f64 = 0.25;

/// A fit over a stretch of the window cut by a collision or a rise needs p to fall by at
/// least this factor within it: over less than a decade an exponential cannot be told
/// from the fast decay that follows a collision.
/// Measured (cd-vs-rd.yaml, N = 256, once CD's curves had a point per 0.1 of ln p): the
/// stretches of 0.4 to 1.1 e-folds after late collisions gave tau_1 = 85 to 236 (one of
/// them had decayed with tau = 900, then 300, before its last two collisions).
pub const MIN_STRETCH_SPAN: f64 = 10.0;

/// An unfinished relaxation whose partial tau_1 exceeds this fraction of its run is
/// `stuck`: p fell by less than a factor e over the last half of the run (the partial fit
/// spans that half), so the run does not resolve its decay, and its partial tau_1 is a fit
/// to a nearly flat curve, not a lower bound of anything. Measured on cd-vs-rd-dense.yaml
/// (N = 1024, phi = 0.838-0.840, runs of 1e6 tau_0): the 3 unfinished relaxations that sat
/// near saddles (15-19 looks with negative curvature, p_end 3e-5 to 3e-4) have partial
/// tau_1 / run = 0.67, 1.0 and 3400; the 7 still decaying (p_end 1e-12 to 2e-6) 0.056 to
/// 0.37; near-jamming.yaml's 2 unfinished ones 0.074 and 0.082.
pub const STUCK_FRACTION: f64 = 0.5;

/// What a relaxation measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub tau1: Option<f64>,
    pub tau1_err: Option<f64>,
    pub tau_spec: Option<f64>,
    pub z1: Option<f64>,
    pub z1_start: Option<f64>,
    /// delta z_1 at finite N: 4 - 4/N' - z_1, N' the disks of the rattler-free core (see
    /// [`finite_n_dz1`]); every statistic and fit of delta z_1 uses it.
    pub dz1: Option<f64>,
    /// The paper's delta z_1 = 4 - z_1 (its N -> infinity isostatic value), for comparison.
    pub dz1_paper: Option<f64>,
    pub rattlers: usize,
    pub rattlers_start: usize,
    pub p_start: f64,
    pub p_end: f64,
    pub jammed: bool,
    pub ending: Ending,
    /// How tau1 was obtained: fitted (over the whole window), fitted_past_collisions
    /// (over the window less the spikes of passing collisions, see
    /// [`super::collisions`]), fitted_after_jump (over the contiguous falling stretch
    /// after the last collision in the window, when the collisions cannot be stepped over),
    /// fitted_after_rise (after a smaller rise of p, or after p left the window and came
    /// back), fitted_unfinished (a relaxation that did not reach the floor, fitted over the
    /// part of the window it measured), unfinished (tau1 the partial decay of the last
    /// half of the run: an estimate, not a bound), stuck (no tau1; see
    /// [`STUCK_FRACTION`]), tau_spec (early stop),
    /// jammed, not_decaying, too_few_points_K
    /// (K points in the stretch), too_short (a stretch after a collision or rise over
    /// which p fell by less than [`MIN_STRETCH_SPAN`]), or not_exponential (largest deviation above
    /// [`MAX_DEVIATION`]; tau1 is then None, the fit's other numbers are kept).
    pub fit: String,
    /// Collisions (rises of p by more than [`JUMP_FACTOR`]) from or to a point inside
    /// the fit window.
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
    /// Whether the relaxation ran to its end unjammed with a tau_1 that can be trusted,
    /// so that its tau_1 and z_1 enter a point's statistics (an unfinished one is counted
    /// apart: its tau_1 is partial; a refused one apart too, see [`Summary::refused`]).
    pub fn measured(&self) -> bool {
        (self.ended() || self.fit == FITTED_UNFINISHED) && self.tau1.is_some()
    }

    /// Whether the relaxation ran to its end unjammed but its tau_1 was refused: too few
    /// points in the contiguous stretch of the window, not decaying, or not exponential.
    pub fn refused(&self) -> bool {
        self.ended() && self.tau1.is_none()
    }

    fn ended(&self) -> bool {
        !self.jammed && !matches!(self.ending, Ending::Unfinished | Ending::Stuck)
    }
}

/// The fit label of a relaxation that ended unfinished but whose decay through the fit
/// window was measured (p fell below fit_max with at least min_points clean points, one
/// exponential by the usual tests): its tau_1 is the paper's, measured above the floor.
pub const FITTED_UNFINISHED: &str = "fitted_unfinished";

/// delta z_1 of a core of `core` disks with contact number z_1: the distance of z_1 from
/// 4 - 4/N', the most an unjammed core can have. With the two translations, a core of N'
/// disks and N_c contacts has n_f = 2N' - 2 - N_c floppy modes, and 4 - 4/N' - z_1 =
/// 2 n_f / N': twice the floppy modes per disk, which is what vanishes at isostaticity.
/// The paper's 4 - z_1 adds 4/N' to it (0.004 to 0.03 at N' = 128 to 1024, as large as
/// its whole fit range delta z_1 < 0.08, and different for each N).
pub fn finite_n_dz1(z1: f64, core: usize) -> f64 {
    4.0 - 4.0 / core as f64 - z1
}

/// A relaxation that ran to the floor with tau_1 = `tau` and z_1 = `z1` (a core of 256
/// disks), nothing else known: for the tests of the statistics.
#[cfg(test)]
pub(crate) fn measured_for_tests(tau: f64, z1: f64) -> Summary {
    Summary {
        tau1: Some(tau),
        tau1_err: None,
        tau_spec: None,
        z1: Some(z1),
        z1_start: None,
        dz1: Some(finite_n_dz1(z1, 256)),
        dz1_paper: Some(4.0 - z1),
        rattlers: 0,
        rattlers_start: 0,
        p_start: 1e-3,
        p_end: 1e-13,
        jammed: false,
        ending: Ending::Floor,
        fit: "fitted".into(),
        fit_jumps: 0,
        fit_points: None,
        fit_t_start: None,
        fit_t_end: None,
        fit_max_deviation: None,
        steps: 1,
        list_builds: 1,
        force_evaluations: None,
        hessian_min: None,
        force_residual: None,
        unstable_looks: 0,
        unstable_time: None,
        last_look: None,
        cpu_seconds: None,
    }
}

/// Fits tau_1 over `window`, unless the relaxation jammed (never fitted), stopped early
/// (tau_1 = tau_spec, which the early stop certified) or is unfinished (tau_1 is then the
/// decay of ln p over the last half of its time, whatever the window: a partial
/// estimate, labelled `unfinished`; or no tau_1 and the ending `stuck` when that decay is
/// slower than [`STUCK_FRACTION`] of the run, or p did not fall).
/// `n` is the number of disks (the core is n less the rattlers).
pub fn summarize(r: &Relaxation, dt: f64, window: &FitWindow, n: usize) -> Summary {
    let t: Vec<f64> = r.curve.iter().map(|c| c.step as f64 * dt).collect();
    let p: Vec<f64> = r.curve.iter().map(|c| c.pressure).collect();
    let why = |e: NoFit| match e {
        NoFit::TooFewPoints(k) => format!("too_few_points_{k}"),
        NoFit::NotDecaying => "not_decaying".to_string(),
    };
    let stretch = stretch(&p, window);
    let t_end = t.last().copied().unwrap_or(0.0);
    let in_window = || match fit_past_spikes(&t, &p, window, MAX_DEVIATION) {
        Some((d, _)) => Ok((d, "fitted_past_collisions")),
        None => fit_decay(&t[stretch.from..], &p[stretch.from..], window)
            .map_err(why)
            .and_then(|d| {
                // A window without a cut starts at its top: it spans what the run measured.
                let cut = !matches!(stretch.cut, Cut::None);
                match cut && span(&p[stretch.from..], window) < MIN_STRETCH_SPAN {
                    true => Err("too_short".to_string()),
                    false => Ok((d, stretch.label())),
                }
            }),
    };
    // An unfinished relaxation that measured its decay through the window has its tau_1
    // (the floor is only where the run may stop), and is then not unfinished for the fit.
    let window_fit = (r.ending == Ending::Unfinished)
        .then(in_window)
        .and_then(|f| f.ok())
        .filter(|(d, _)| d.max_deviation <= MAX_DEVIATION);
    // Otherwise its decay over the last half of its time, whatever the window.
    let partial = (r.ending == Ending::Unfinished && window_fit.is_none()).then(|| {
        let half = t.partition_point(|&x| x < 0.5 * t_end);
        let open = FitWindow {
            p_max: f64::INFINITY,
            p_min: 0.0,
            ..*window
        };
        fit_decay(&t[half..], &p[half..], &open)
    });
    let ending = match &partial {
        Some(Ok(d)) if d.tau > STUCK_FRACTION * t_end => Ending::Stuck,
        Some(Err(NoFit::NotDecaying)) => Ending::Stuck,
        _ => r.ending,
    };
    let fit = match (r.ending, partial, window_fit) {
        (Ending::EarlyStop, ..) => Err("tau_spec".to_string()),
        (e, ..) if e.jammed() => Err("jammed".to_string()),
        (_, Some(partial), _) => partial.map(|d| (d, "unfinished")).map_err(why),
        (_, None, Some((d, _))) => Ok((d, FITTED_UNFINISHED)),
        _ => in_window(),
    };
    let label = fit.as_ref().map_or("", |f| f.1);
    let fit = fit.map(|f| f.0);
    let jumps = jumps(&p, window).count();
    let fitted = fit.as_ref().ok();
    // An unfinished relaxation's partial decay is reported as it is, straight or not; a
    // stuck one's is no decay time.
    let decay = fitted.filter(|d| match ending {
        Ending::Unfinished => true,
        Ending::Stuck => false,
        _ => d.max_deviation <= MAX_DEVIATION,
    });
    Summary {
        tau1: match r.ending {
            Ending::EarlyStop => r.tau_spec,
            _ => decay.map(|d| d.tau),
        },
        tau1_err: decay.map(|d| d.tau_err),
        tau_spec: r.tau_spec,
        z1: r.end.z1,
        z1_start: r.start.z1,
        dz1: r.end.z1.map(|z| finite_n_dz1(z, n - r.end.rattlers)),
        dz1_paper: r.end.z1.map(|z| 4.0 - z),
        rattlers: r.end.rattlers,
        rattlers_start: r.start.rattlers,
        p_start: r.p_start,
        p_end: r.p_end,
        jammed: r.ending.jammed(),
        ending,
        fit: match (&fit, ending) {
            (_, Ending::Stuck) => "stuck".to_string(),
            (Ok(_), Ending::Unfinished) => label.to_string(),
            (Ok(_), _) if decay.is_none() => "not_exponential".to_string(),
            (Ok(_), _) => label.to_string(),
            (Err(why), _) => why.clone(),
        },
        fit_jumps: jumps,
        fit_points: fitted.map(|d| d.points),
        fit_t_start: fitted.map(|d| d.t_start),
        fit_t_end: fitted.map(|d| d.t_end),
        fit_max_deviation: fitted.map(|d| d.max_deviation),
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

/// Positions k of the curve where p rose by more than [`JUMP_FACTOR`] from k - 1, from
/// or to a point inside the window (a collision that lifts p out of it counts).
fn jumps<'a>(p: &'a [f64], w: &FitWindow) -> impl Iterator<Item = usize> + 'a {
    let w = *w;
    (1..p.len()).filter(move |&k| p[k] > JUMP_FACTOR * p[k - 1] && (w.contains(p[k]) || w.contains(p[k - 1])))
}

/// The part of the curve tau_1 is fitted to: from `from` to the last point of the window,
/// the longest stretch over which p stays inside the window and falls at every point.
/// Before it, p rose or left the window: the decay after that is the one that reaches the
/// floor, of the network whose z_1 is measured; a fit across it would mix two decays.
struct Stretch {
    from: usize,
    cut: Cut,
}

/// What ended the stretch's walk back from the window's last point.
enum Cut {
    /// Nothing: the stretch is all of the window.
    None,
    /// A rise of p by more than [`JUMP_FACTOR`] (a collision).
    Jump,
    /// A smaller rise, or p outside the window before the stretch and inside it again.
    Rise,
}

impl Stretch {
    fn label(&self) -> &'static str {
        match self.cut {
            Cut::None => "fitted",
            Cut::Jump => "fitted_after_jump",
            Cut::Rise => "fitted_after_rise",
        }
    }
}

/// How far p falls over the points of `p` in the window: the largest over the smallest.
fn span(p: &[f64], w: &FitWindow) -> f64 {
    let (lo, hi) =
        (p.iter().filter(|&&x| w.contains(x))).fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    hi / lo
}

fn stretch(p: &[f64], w: &FitWindow) -> Stretch {
    let inside = |k: usize| w.contains(p[k]);
    let Some(last) = (0..p.len()).rev().find(|&k| inside(k)) else {
        return Stretch {
            from: 0,
            cut: Cut::None,
        };
    };
    let mut from = last;
    while from > 0 && inside(from - 1) && p[from - 1] > p[from] {
        from -= 1;
    }
    // Points before `from` are left out of the fit; without a cut none of them is inside
    // the window anyway.
    let cut = match (0..from).find(|&k| inside(k)) {
        None => Cut::None,
        Some(first) if jumps(p, w).any(|k| k > first && k <= from) => Cut::Jump,
        Some(_) => Cut::Rise,
    };
    Stretch { from, cut }
}

#[cfg(test)]
mod tests;
