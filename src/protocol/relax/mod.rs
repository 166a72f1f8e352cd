//! A relaxation: the shear stopped (gdot = 0), the same dynamics run until the pressure
//! falls below a floor, the state is shown to be jammed (`protocol::jamming`), or a time
//! limit passes (unfinished); p(t) and E(t) recorded on a log-spaced time grid; contacts
//! counted at both ends; the slowest rate of the final contact network as a cross-check
//! of the fitted tau_1.
//!
//! The loop advances in segments from a canonical state (see `engine::exec`), so a
//! [`Progress`] is also the checkpoint and resuming changes no bit.

pub mod curve;
mod ending;
mod limit;
mod look;
mod network;
pub mod rkc;

use super::canonical::StateData;
use super::jamming;
use crate::physics::Model;
use crate::physics::State;
use crate::physics::contacts::contact_stats;
use crate::physics::dynamics::{Dynamics, Integrator, Settings};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};

pub use curve::CurvePoint;
use curve::grid_step;
pub use ending::Ending;
pub use limit::limit_stop;
use limit::{at_time_limit, jammed};
pub use look::StabilityLog;
pub use network::{early_stop_margin, spectral_tau};

/// Steps between pressure checks against the floor and the stall rules.
const CHECK_EVERY: u64 = 10;
/// A step moving no particle by more than this many units in the last place of the box
/// side makes no progress (see [`Ending::Frozen`]).
const FROZEN_ULPS: f64 = 1.0;
/// Pressures below this many units in the last place of the resolution of a separation
/// are round-off: overlaps there are within a few ulps of the rounding the forces and
/// the contact count see, and the network (z_1, rattlers) found there is round-off. For
/// plain positions the resolution is ulp(L): measured with updates compensated but
/// forces from the high parts, p = 1e-13 against 1e-11, 28 ulp(L) at N = 256 kept the
/// network in 30 of 32 relaxations, 14 at N = 1024 lost one contact of about 1700, 3.5 at
/// N = 16384 gave 3601 rattlers instead of 1882. With separations taken from both parts
/// (compensated RD) it is the ulp of a contact distance, 2.2e-16, whatever N.
pub const ROUNDOFF_ULPS: f64 = 10.0;

/// The pressure below which a relaxation's network is round-off, for n disks at phi;
/// `fine`: positions with low parts (compensated RD), separations resolved to ulp(d).
pub fn roundoff_pressure(n: usize, phi: f64, fine: bool) -> f64 {
    // The spacing of doubles in [2^k, 2^(k+1)) that holds v.
    let ulp = |v: f64| 2f64.powi(v.log2().floor() as i32 - 52);
    let resolution = if fine {
        ulp(2.0 * crate::physics::RADIUS_LARGE)
    } else {
        ulp(crate::physics::state::box_side(n, phi))
    };
    ROUNDOFF_ULPS * resolution
}

/// Range beyond contact within which the early stop looks for gaps that could close.
const GAP_RANGE: f64 = 0.5;

/// What a relaxation does (all of it is part of the relax stage's key).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelaxSettings {
    pub model: Model,
    /// Disk mass (CD; 0 for RD).
    pub mass: f64,
    pub dt: f64,
    pub skin: f64,
    /// Stop once p is below this.
    pub floor: f64,
    /// Stop after this time in tau_0: jammed if the state then is, unfinished if not.
    pub time_limit: f64,
    /// Look for jamming when p has not fallen by a decade for this long.
    pub stall_time: f64,
    /// The early stop is considered only below this pressure (the fit window's top).
    pub fit_max: f64,
    /// Stop as soon as the slowest mode provably dominates (see [`early_stop_margin`]).
    pub early_stop: bool,
    /// Compensated position updates (RD; see `physics::rd::RdParams::compensated`): no
    /// `frozen` ending then, since steps below the spacing of doubles still count.
    pub compensated: bool,
    /// Heun at dt, or RKC in steps of whole dt (then `steps` count units of dt: time / dt).
    pub integrator: Integrator,
}

/// Contacts of one configuration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Contacts {
    pub contacts: usize,
    /// z without rattlers; None when rattler removal leaves no particle.
    pub z1: Option<f64>,
    pub rattlers: usize,
}

impl Contacts {
    pub fn of(state: &State) -> Contacts {
        let c = contact_stats(state);
        Contacts {
            contacts: c.contacts,
            z1: (c.rattlers < state.n()).then_some(c.z_no_rattlers),
            rattlers: c.rattlers,
        }
    }
}

/// A relaxation part-way: everything the next segment needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    pub done_steps: u64,
    pub state: StateData,
    pub curve: Vec<CurvePoint>,
    pub start: Contacts,
    /// Index of the next time-grid point.
    grid_index: u32,
    /// The last decade mark: p fell below p_ref / 10 last at step step_ref.
    p_ref: f64,
    step_ref: u64,
    /// The next pressure at which the early stop is checked.
    next_early_check: f64,
    /// The jamming test is not made again before this step.
    next_jam_test: u64,
    /// Neighbour-list builds so far (one per segment start, and any the motion needs).
    pub list_builds: u64,
    /// Force evaluations so far (stability estimates and jamming looks included).
    pub force_evaluations: u64,
    /// What the jamming looks saw so far.
    pub stability: StabilityLog,
    /// The highest pressure observed since the last curve point, when it is above that
    /// point's: it enters the curve before the next point, so that a rise that falls
    /// again between two points (a collision lasting less than their spacing) is seen.
    peak: Option<CurvePoint>,
}

/// A finished relaxation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Relaxation {
    pub ending: Ending,
    /// Time / dt at the end (Heun's steps; RKC takes fewer, longer ones).
    pub steps: u64,
    /// Neighbour-list builds of the whole relaxation.
    pub list_builds: u64,
    /// Force evaluations of the whole relaxation, stability estimates included (None:
    /// stored before they were counted).
    pub force_evaluations: Option<u64>,
    pub curve: Vec<CurvePoint>,
    pub start: Contacts,
    pub end: Contacts,
    pub p_start: f64,
    pub p_end: f64,
    /// 1 / lambda_min of the final contact network (None: no contacts, jammed, or the
    /// iteration did not converge).
    pub tau_spec: Option<f64>,
    /// For an early stop: min_c (a v_c) / |r| at the stop (> 2 by construction).
    pub early_margin: Option<f64>,
    /// What the jamming looks saw (None: relaxed before relax stage version 4).
    pub stability: Option<StabilityLog>,
    /// For a jammed relaxation, the minimum it was brought to.
    pub minimum: Option<jamming::Minimum>,
}

/// A relaxation about to start from `state`.
impl Progress {
    /// Whether a rise since the last curve point is held to enter the curve before the
    /// next one (a checkpoint must keep it: tests resume across one).
    pub fn pending_peak(&self) -> bool {
        self.peak.is_some()
    }
}

pub fn start(state: &State, s: &RelaxSettings) -> Progress {
    Progress {
        done_steps: 0,
        state: StateData::of(state),
        curve: Vec::new(),
        start: Contacts::of(state),
        grid_index: 0,
        p_ref: f64::INFINITY,
        step_ref: 0,
        next_early_check: s.fit_max,
        next_jam_test: 0,
        list_builds: 0,
        force_evaluations: 0,
        stability: StabilityLog::default(),
        peak: None,
    }
}

/// Either the relaxation goes on, or it has ended.
pub enum Next {
    Continue(Box<Progress>),
    /// The record, the final state (which the store does not keep; `jampipe relax
    /// --out` writes it) and, for a relaxation that reached its time limit unfinished,
    /// the progress at that limit: a later stage with a longer limit continues from it
    /// exactly as a run with that limit from the start would have gone on.
    Done(Box<Relaxation>, Box<State>, Option<Box<Progress>>),
}

/// Advances a relaxation by at most `len` steps. The time limit is checked at the end of
/// the segment, so that a relaxation that reaches it unfinished stops at a segment
/// boundary, where its progress is a checkpoint that a longer limit continues bit for bit.
///
/// Errors: unstable dynamics, or `stop` was set.
pub fn advance(mut at: Progress, len: u64, s: &RelaxSettings, stop: &AtomicBool) -> Result<Next> {
    let mut sim = Dynamics::new(at.state.to_state()?, &s.dynamics(s.integrator, s.compensated))?;
    let end = at.done_steps + len;
    let mut k = at.done_steps;
    let mut last = None;
    // Controlled RKC: the observables where the last step ended, the next one's start.
    let mut here = None;
    while k < end {
        if stop.load(Ordering::Relaxed) {
            return Err(Error::Interrupted(format!(
                "stopped at step {k}; the checkpoint keeps step {}, the last segment boundary, and the steps after it are done again on resume",
                at.done_steps
            )));
        }
        let on_grid = k >= grid_step(at.grid_index);
        // An RKC step spans many units: every one is checked.
        let record = on_grid || k.is_multiple_of(CHECK_EVERY) || sim.steps_freely();
        let (units, observed) = match s.integrator {
            Integrator::Rkc { max_step } => {
                let units = rkc::units(k, s.dt, max_step, end - k);
                (units, sim.step_units(units, record)?)
            }
            Integrator::Heun => (1, sim.step_units(1, record)?),
            // The controller's memory starts afresh at every segment, as every segment
            // starts from its canonical state: the same steps on resume.
            Integrator::RkcRelative { .. } => {
                // Steps end on every curve point's step, so the curve is Heun's grid.
                let mut g = at.grid_index;
                while grid_step(g) <= k {
                    g += 1;
                }
                rkc::controlled_step(&mut sim, grid_step(g).min(end) - k, &mut here)?
            }
            Integrator::RkcControlled { .. } => {
                return Err(Error::Input(
                    "relaxations are stepped by heun, by rkc on its time schedule (max_step) or by rkc against the step's displacement (relax_tolerance), not against the overlaps"
                        .into(),
                ));
            }
        };
        let step = k;
        k += units;
        let Some(o) = observed else { continue };
        // The elastic pressure: in CD the dissipative part is the drag of the moving
        // disks, not the network's stress, and the paper's p(t) is the network's.
        let point = CurvePoint {
            step,
            energy: o.energy,
            pressure: o.pressure_el,
        };
        last = Some(point);
        if on_grid {
            at.push(point);
            while grid_step(at.grid_index) <= step {
                at.grid_index += 1;
            }
        } else if curve::dense_in_window(&at, &point, s) {
            at.push(point);
        } else {
            at.note_peak(point);
        }
        let moved = sim.last_step_displacement();
        let ending = match ending_at(&mut at, &point, moved, sim.state(), s) {
            Some(End::Jammed(minimum_state, minimum)) => {
                at.count(&sim);
                let r = finish(at, point, Ending::Jammed, &minimum_state, None, s.model);
                return Ok(jammed(r, minimum_state, minimum));
            }
            Some(End::Plain(ending)) => Some(ending),
            None => None,
        };
        if let Some(ending) = ending {
            let (sim, last) = if sim.steps_freely() {
                at.count(&sim);
                at.push(point);
                rkc::heun_tail(&sim, k, s)?
            } else {
                (sim, point)
            };
            at.count(&sim);
            let r = finish(at, last, ending, sim.state(), None, s.model);
            return Ok(Next::Done(Box::new(r), Box::new(sim.into_state()), None));
        }
        if s.early_stop && point.pressure < at.next_early_check {
            // Checked once per half decade of p below the fit window's top. The
            // certificate covers the fast modes' residue (its r), so RKC needs no tail.
            at.next_early_check = point.pressure / 10f64.sqrt();
            if let Some((tau, margin)) = early_stop_margin(sim.state()).filter(|&(_, m)| m > 2.0) {
                at.count(&sim);
                let r = finish(at, point, Ending::EarlyStop, sim.state(), Some(tau), s.model);
                let r = Relaxation {
                    early_margin: Some(margin),
                    ..r
                };
                return Ok(Next::Done(Box::new(r), Box::new(sim.into_state()), None));
            }
        }
    }
    at.done_steps = end;
    at.count(&sim);
    at.state = StateData::of(sim.state());
    match last {
        Some(point) if end as f64 * s.dt >= s.time_limit => at_time_limit(at, point, sim, s),
        _ => Ok(Next::Continue(Box::new(at))),
    }
}

impl RelaxSettings {
    /// The dynamics of this relaxation (gdot = 0) by `integrator`.
    pub fn dynamics(&self, integrator: Integrator, compensated: bool) -> Settings {
        Settings {
            model: self.model,
            gdot: 0.0,
            dt: self.dt,
            mass: self.mass,
            skin: self.skin,
            compensated,
            integrator,
        }
    }

    /// A relaxation of `model` by Heun with every default (`protocol::defaults`), the
    /// early stop off and compensated positions: what `jampipe relax` does unasked.
    pub fn defaults(model: Model) -> RelaxSettings {
        use super::defaults::{DT, FIT_MAX, FLOOR, MASS, SKIN, STALL_TIME, TIME_LIMIT};
        RelaxSettings {
            model,
            mass: MASS.default,
            dt: DT.default,
            skin: SKIN.default,
            floor: FLOOR.default,
            time_limit: TIME_LIMIT.default,
            stall_time: STALL_TIME.default,
            fit_max: FIT_MAX.default,
            early_stop: false,
            compensated: true,
            integrator: Integrator::Heun,
        }
    }
}

impl Progress {
    /// Adds a finished run's list builds and force evaluations.
    fn count(&mut self, sim: &Dynamics) {
        self.list_builds += sim.list_builds();
        self.force_evaluations += sim.force_evaluations();
    }
}

/// How a relaxation ends: by one of the plain rules, or jammed at a minimum.
enum End {
    Plain(Ending),
    Jammed(Box<State>, jamming::Minimum),
}

/// The floor, frozen, jamming and time-limit rules, at a point of p(t).
fn ending_at(
    at: &mut Progress,
    point: &CurvePoint,
    step_displacement: f64,
    state: &State,
    s: &RelaxSettings,
) -> Option<End> {
    let p = point.pressure;
    if p < s.floor {
        return Some(End::Plain(Ending::Floor));
    }
    if p < at.p_ref / 10.0 {
        at.p_ref = p;
        at.step_ref = point.step;
    }
    // Near the floor, a step that moves no particle by more than a few units in the last
    // place of the positions cannot make progress: the dynamics is frozen by round-off.
    if !s.compensated && p <= 10.0 * s.floor && step_displacement < FROZEN_ULPS * f64::EPSILON * state.l {
        return Some(End::Plain(Ending::Frozen));
    }
    if !(point.step >= at.next_jam_test && slowed(at, point, s)) {
        return None;
    }
    let found = look_at(at, state, point.step as f64 * s.dt);
    // Not jammed: relax on, and look again a quarter of the run later.
    at.next_jam_test = point.step + point.step / 4;
    found
}

/// A look for jamming at time t: the clock says when to look; the state says whether it
/// is jammed.
fn look_at(at: &mut Progress, state: &State, t: f64) -> Option<End> {
    let look = jamming::look(state);
    at.force_evaluations += look.products;
    at.stability.record(&look, t);
    match look.verdict {
        jamming::Verdict::Jammed(minimum_state, minimum) => Some(End::Jammed(minimum_state, minimum)),
        _ => None,
    }
}

/// How much longer than the stall time a decay may still need to reach the floor
/// before the state is looked at; and how much shorter the run must be before looks start.
const SLOW_FACTOR: f64 = 10.0;

/// Whether p has slowed down enough to look for jamming: no decade of decrease for the
/// stall time, or, after a tenth of the stall time, the decay rate of the later half of
/// the run would need more than ten stall times to reach the floor. Not the time limit:
/// the looks, like the dynamics, must not depend on it, so that a relaxation continued
/// past its limit goes on as one run with the longer limit from the start (with the
/// default stall time of 1e5 this is the rule that the default limit of 1e6 gave before).
fn slowed(at: &Progress, point: &CurvePoint, s: &RelaxSettings) -> bool {
    let t = point.step as f64 * s.dt;
    if (point.step - at.step_ref) as f64 * s.dt > s.stall_time {
        return true;
    }
    if t <= s.stall_time / SLOW_FACTOR {
        return false;
    }
    let half = at
        .curve
        .iter()
        .rev()
        .find(|c| (c.step as f64) <= 0.5 * point.step as f64);
    half.is_some_and(|h| {
        let rate = (h.pressure / point.pressure).ln() / ((point.step - h.step) as f64 * s.dt);
        !(rate > 0.0) || (point.pressure / s.floor).ln() / rate > SLOW_FACTOR * s.stall_time
    })
}

fn finish(
    mut at: Progress,
    last: CurvePoint,
    ending: Ending,
    state: &State,
    tau: Option<f64>,
    model: Model,
) -> Relaxation {
    at.push(last);
    let curve = at.curve;
    // The spectral prediction is RD's overdamped network dynamics; CD has none.
    let tau_spec = match (ending, tau, model) {
        (_, Some(t), _) => Some(t),
        (Ending::Floor | Ending::Frozen | Ending::Unfinished, None, Model::Rd) => spectral_tau(state),
        _ => None,
    };
    Relaxation {
        ending,
        steps: last.step + 1,
        list_builds: at.list_builds,
        force_evaluations: Some(at.force_evaluations),
        p_start: curve.first().map_or(last.pressure, |c| c.pressure),
        p_end: last.pressure,
        curve,
        start: at.start,
        end: Contacts::of(state),
        tau_spec,
        early_margin: None,
        stability: Some(at.stability),
        minimum: None,
    }
}

/// Runs a relaxation to its end in one go (no checkpoints): for single configurations.
///
/// Errors: unstable dynamics, or `stop` was set.
pub fn run_to_end(state: &State, s: &RelaxSettings, stop: &AtomicBool, progress: impl Fn(u64)) -> Result<Relaxation> {
    run_to_end_with_state(state, s, stop, progress).map(|(r, _)| r)
}

/// [`run_to_end`], also returning the final state.
pub fn run_to_end_with_state(
    state: &State,
    s: &RelaxSettings,
    stop: &AtomicBool,
    progress: impl Fn(u64),
) -> Result<(Relaxation, State)> {
    let mut at = start(state, s);
    loop {
        match advance(at, super::defaults::SEGMENT_STEPS.default, s, stop)? {
            Next::Done(r, state, _) => return Ok((*r, *state)),
            Next::Continue(next) => {
                progress(next.done_steps);
                at = *next;
            }
        }
    }
}
