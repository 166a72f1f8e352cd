//! RD by the damped second-order Runge-Kutta-Chebyshev method: the rate
//! dr/dt = f / k_d + gdot y xhat has Jacobian -H / k_d plus the affine part (H the
//! Hessian: symmetric, real spectrum in [0, lambda_max]; the affine part is nilpotent and
//! of size gdot, negligible against lambda_max), so a step of length h with s stages is
//! stable once beta(s) >= h lambda_max / k_d (see [`coefficients`]). A shear's strain
//! advances with the stage times c_j h. The step length is the caller's
//! (the relaxation's schedule); the stages follow from the stiffest rate, estimated by
//! Lanczos at the first step of each run and then after at least [`RATE_CHECK_EVERY`]
//! steps and [`RATE_CHECK_TIME`] tau_0 (Heun checks as often, every 5000 steps = 1000
//! tau_0 at dt = 0.2, with a 2 % margin; RKC keeps a 20 % margin).
//!
//! Stage values are kept as displacements D_j = Y_j - y from the step's start, and
//! forces see Y_j as the start's positions with low parts lo + D_j: separations are
//! exact to the resolution of compensated positions (`geometry::two_sum`) at every stage,
//! and the step ends by adding D_s into the positions with its rounding carried.

pub mod adaptive;
pub mod coefficients;
pub mod control;
pub mod guard;
mod passes;

use super::force::{Observables, Particles, Sums};
use super::geometry::two_sum;
use super::integrator::{Core, Largest, MAX_STEP_DISPLACEMENT};
use super::stability::max_stiffness;
use super::{K_D, State};
use crate::{Error, Result};
use coefficients::Coefficients;
use rayon::prelude::*;

/// Fewest steps and least time (tau_0) between estimates of the stiffest rate (one is
/// made on a run's first step): both, so that neither short steps nor long ones spend a
/// tenth of the force evaluations on estimates (a product costs more than a force
/// evaluation, and one estimate takes 30 to 100).
pub const RATE_CHECK_EVERY: u64 = 50;
pub const RATE_CHECK_TIME: f64 = 1000.0;
/// The Lanczos estimate approaches lambda_max from below (2 % covers that) and the
/// network can stiffen between estimates (a closing contact): the stages cover 1.2 times
/// the estimate.
pub const RATE_MARGIN: f64 = 1.2;

/// An RKC relaxation: the state, the neighbour list and the stage arrays.
pub struct Rkc {
    core: Core,
    skin: f64,
    gdot: f64,
    /// lambda_max / k_d by the last estimate, without margin.
    estimate: f64,
    /// The rate the stages cover: the estimate with [`RATE_MARGIN`], or with
    /// [`guard::ESTIMATE_MARGIN`] plus the rise that new contacts may have caused, where
    /// that is more (compensated runs, the relaxations: see [`guard`]).
    rate: f64,
    /// The contacts of the last estimate and the pairs watched (compensated runs).
    guard: Option<guard::Guard>,
    /// Steps whose stages covered more than the estimate with its margin (new contacts).
    guarded: u64,
    /// Steps and time (tau_0) since the last estimate (None before the first).
    since_estimate: Option<(u64, f64)>,
    /// The rate F(y) at the step's start.
    f0: Pair,
    /// The stage displacements D_{j-1} (`now`) and D_{j-2} (`before`), and the low parts
    /// the forces see for them (lo + D).
    now: Stage,
    before: Stage,
    /// Stages of the last step.
    last_stages: usize,
    /// The coefficients of the last step, with the interval of one stage fewer (0 at the
    /// fewest): kept while a step's h lambda_max falls between the two.
    coefficients: Option<(Coefficients, f64)>,
    /// Positions with low parts (relaxations) or plain doubles (shear, as Heun's).
    fine: bool,
    /// What error-controlled steps carry (see [`adaptive`]).
    control: control::Memory,
    /// The rates F(y_{n+1}) at the end of the last controlled attempt, which become the
    /// next step's `f0` when it is accepted.
    f1: Pair,
    /// Whether `f0` holds the rates at the current state (controlled steps reuse them).
    f0_current: bool,
    /// Largest squared distance of the disks from the list's reference positions (as the
    /// list measures it), at the current state (controlled steps).
    moved_sq: f64,
    /// The overlap scale of the current state, which a controlled step's tolerance is a
    /// fraction of (see [`control::overlap_scale`]; NaN until the rates are primed).
    overlap_scale: f64,
}

/// An x and a y array.
#[derive(Default)]
struct Pair {
    x: Vec<f64>,
    y: Vec<f64>,
}

impl Pair {
    fn zeros(n: usize) -> Pair {
        Pair {
            x: vec![0.0; n],
            y: vec![0.0; n],
        }
    }
}

/// One stage value: its displacement D from the step's start, and where the force
/// kernel sees it: the low parts lo + D over the start's positions (compensated), or the
/// positions x + D themselves (plain).
struct Stage {
    d: Pair,
    at: Pair,
}

/// Where the kernel sees particle i of the start `p` displaced by (dx, dy): the low
/// parts lo + D (compensated) or the positions x + D (plain).
#[inline(always)]
fn place(fine: bool, p: &Particles, i: usize, dx: f64, dy: f64) -> (f64, f64) {
    if fine {
        (p.lo_x[i] + dx, p.lo_y[i] + dy)
    } else {
        (p.x[i] + dx, p.y[i] + dy)
    }
}

impl Pair {
    /// The particles of `start` as a stage placed at `self` (see [`place`]) shows them.
    fn seen_over<'a>(&'a self, start: &Particles<'a>, fine: bool) -> Particles<'a> {
        if fine {
            Particles {
                lo_x: &self.x,
                lo_y: &self.y,
                ..*start
            }
        } else {
            Particles {
                x: &self.x,
                y: &self.y,
                ..*start
            }
        }
    }
}

/// What a stage pass reports.
#[derive(Clone, Copy, Default)]
struct Pass {
    sums: Sums,
    /// Largest |D_j|^2.
    step_sq: Largest,
    /// Largest squared list displacement of Y_j.
    moved_sq: Largest,
}

impl Pass {
    fn merge(self, o: Pass) -> Pass {
        Pass {
            sums: self.sums.plus(o.sums),
            step_sq: self.step_sq.merge(o.step_sq),
            moved_sq: self.moved_sq.merge(o.moved_sq),
        }
    }
}

/// Why a step must be made again: a stage left the neighbour list's range.
struct LeftList {
    step: f64,
}

impl std::ops::Deref for Rkc {
    type Target = Core;
    fn deref(&self) -> &Core {
        &self.core
    }
}

impl Rkc {
    /// A run of `state` at shear rate `gdot` (0 relaxes); compensated positions (low parts
    /// are kept).
    pub fn new(state: State, skin: f64, gdot: f64) -> Result<Rkc> {
        Rkc::with_positions(state, skin, gdot, true)
    }

    /// A run with compensated positions (`fine`: low parts kept, separations exact at
    /// every stage) or plain ones (low parts rounded in, the force kernel of Heun's shear).
    pub fn with_positions(state: State, skin: f64, gdot: f64, fine: bool) -> Result<Rkc> {
        super::limits::SKIN.check("skin", skin)?;
        if !(gdot.is_finite() && gdot >= 0.0) {
            return Err(crate::input_err!(
                "gdot = {gdot}: the shear rate must be finite and >= 0"
            ));
        }
        let n = state.n();
        let stage = || Stage {
            d: Pair::zeros(n),
            at: Pair::zeros(n),
        };
        Ok(Rkc {
            core: Core::new(state, skin, fine),
            skin,
            gdot,
            estimate: 0.0,
            rate: 0.0,
            guard: None,
            guarded: 0,
            since_estimate: None,
            f0: Pair::zeros(n),
            now: stage(),
            before: stage(),
            last_stages: 0,
            coefficients: None,
            fine,
            control: control::Memory::default(),
            f1: Pair::default(),
            f0_current: false,
            moved_sq: 0.0,
            overlap_scale: f64::NAN,
        })
    }

    pub fn into_state(self) -> State {
        self.core.state
    }

    /// Stages of the last step.
    pub fn last_stages(&self) -> usize {
        self.last_stages
    }

    /// The stiffest rate lambda_max / k_d the stages of the last step covered.
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// Steps so far whose stages covered more than the estimate with [`RATE_MARGIN`]:
    /// contacts had closed since the estimate (compensated runs, see [`guard`]).
    pub fn guarded_steps(&self) -> u64 {
        self.guarded
    }

    fn estimate_rate(&mut self) {
        let s = &self.core.state;
        let (g, p) = (s.geometry(), s.particles());
        let (stiffness, products) = max_stiffness(&g, &p, &self.core.nl);
        self.core.evaluations += products;
        self.estimate = stiffness / K_D;
        self.rate = self.estimate * RATE_MARGIN;
        if self.fine {
            self.guard = Some(guard::Guard::new(&g, &p, &self.core.nl));
        }
    }

    /// The rate the stages must cover with the contacts that closed since the estimate,
    /// or may close within the coming step (compensated runs; see [`guard`]).
    fn guard_rate(&mut self) {
        let Some(guard) = &mut self.guard else {
            return;
        };
        let s = &self.core.state;
        // Two disks approach by at most twice the largest displacement of a step, and the
        // next step moves about as far as the last one.
        let reach = 2.0 * self.core.last_step_displacement;
        let rise = guard.rise_bound(&s.geometry(), &s.particles(), &self.core.nl, reach) / K_D;
        let covered = self.estimate * guard::ESTIMATE_MARGIN + rise;
        self.rate = if covered > self.estimate * RATE_MARGIN {
            self.guarded += 1;
            covered
        } else {
            self.estimate * RATE_MARGIN
        };
    }

    fn rebuild(&mut self, reorder: bool, skin: f64) -> Result<()> {
        if let Err(id) = self.core.rebuild(reorder, skin, false) {
            return Err(self.unstable(&format!("particle {id} reached a non-finite position")));
        }
        self.moved_sq = 0.0;
        Ok(())
    }

    fn unstable(&self, what: &str) -> Error {
        Error::Unstable(format!(
            "{what} at RKC step {} ({} stages, stiffest rate {:.3}/tau_0): the dynamics is unstable; reduce the RKC step (max_step) or use integrator: heun",
            self.core.steps, self.last_stages, self.estimate
        ))
    }

    /// The coefficients for a step of length h: the fewest stages covering h lambda_max,
    /// and the interval of one stage fewer.
    fn coefficients_for(&mut self, h: f64) -> Result<(Coefficients, f64)> {
        let z = h * self.rate;
        if let Some((c, below)) = self.coefficients.take()
            && c.beta >= z
            && (below < z || c.stages == coefficients::MIN_STAGES)
        {
            return Ok((c, below));
        }
        let c = Coefficients::covering(z).ok_or_else(|| {
            Error::Input(format!(
                "an RKC step of {h} tau_0 needs more than {} stages at this state's stiffest rate {:.3}/tau_0: use a smaller max_step",
                coefficients::MAX_STAGES,
                self.estimate
            ))
        })?;
        let below = match c.stages {
            coefficients::MIN_STAGES => 0.0,
            s => Coefficients::new(s - 1).beta,
        };
        Ok((c, below))
    }

    /// One step of length h (tau_0). With `record`, the observables of the state at its
    /// start (from the step's first force evaluation).
    ///
    /// Errors: unstable dynamics (non-finite positions, a particle moving more than
    /// [`MAX_STEP_DISPLACEMENT`] in a step), or a step needing too many stages.
    pub fn step(&mut self, h: f64, record: bool) -> Result<Option<Observables>> {
        // f0 is overwritten with this step's start rates: no longer the current state's.
        self.f0_current = false;
        if self.core.rebuild_due {
            self.rebuild(true, self.skin.max(3.0 * self.core.last_step_displacement))?;
        }
        let due = self
            .since_estimate
            .is_none_or(|(steps, time)| steps >= RATE_CHECK_EVERY && time >= RATE_CHECK_TIME);
        if due {
            self.estimate_rate();
            self.since_estimate = Some((0, 0.0));
        }
        self.guard_rate();
        let (c, below) = self.coefficients_for(h)?;
        self.last_stages = c.stages;
        let done = match self.try_step(h, &c, record) {
            Ok(done) => done,
            Err(LeftList { step }) => {
                // A stage left the list's range: rebuild at the start positions (no
                // reorder, so f0 stays aligned) with a skin covering the step, once.
                self.rebuild(false, self.skin.max(3.0 * step + 10.0 * h * self.gdot))?;
                self.try_step(h, &c, record)
                    .map_err(|_| self.unstable("a stage left the neighbour list's range right after a build"))?
            }
        };
        let step = done.step_sq.value().sqrt();
        if !(step <= MAX_STEP_DISPLACEMENT) {
            return Err(self.unstable(&format!("a particle moved {step:.3} small diameters in one step")));
        }
        self.finish(&done, step, h)?;
        if let Some((steps, time)) = &mut self.since_estimate {
            *steps += 1;
            *time += h;
        }
        self.coefficients = Some((c, below));
        Ok(record.then(|| done.sums.observables(self.core.state.l)))
    }

    /// The stages of one step; the final displacement D_s is left in `now`.
    fn try_step(&mut self, h: f64, c: &Coefficients, record: bool) -> std::result::Result<Pass, LeftList> {
        self.core.evaluations += 1;
        let first = if record {
            self.first::<true>(h * c.mu_tilde[1], c.c[1] * h)
        } else {
            self.first::<false>(h * c.mu_tilde[1], c.c[1] * h)
        };
        self.check_range(&first, c.c[1] * h)?;
        let mut last = first;
        for j in 2..=c.stages {
            self.core.evaluations += 1;
            let k = [c.mu[j], c.nu[j], h * c.mu_tilde[j], h * c.gamma_tilde[j]];
            // The rate at Y_{j-1} (c_{j-1} h into the step), the new stage at c_j h.
            let pass = self.stage::<true>(k, c.c[j - 1] * h, c.c[j] * h);
            std::mem::swap(&mut self.now, &mut self.before);
            self.check_range(&pass, c.c[j] * h)?;
            last = Pass {
                sums: first.sums,
                ..pass
            };
        }
        Ok(last)
    }

    /// Whether the stage `elapsed` into the step lies in the list's range.
    fn check_range(&self, pass: &Pass, elapsed: f64) -> std::result::Result<(), LeftList> {
        let gamma_total = self.core.state.gamma_total + self.gdot * elapsed;
        if self.core.nl.is_valid(pass.moved_sq.value(), gamma_total) {
            Ok(())
        } else {
            Err(LeftList {
                step: pass.step_sq.value().sqrt(),
            })
        }
    }

    /// Ends the step: the positions move by D_s (in `now`), their rounding carried in the
    /// low parts; decides whether the list must be rebuilt before the next step.
    fn finish(&mut self, done: &Pass, step: f64, h: f64) -> Result<()> {
        self.move_to_last_stage();
        self.core.last_step_displacement = step;
        let strain = self.gdot * h;
        let (gamma, gamma_total) = (self.core.state.gamma + strain, self.core.state.gamma_total + strain);
        self.core.finish_step(gamma, gamma_total);
        // The next step moves particles about as far as this one; rebuild before it
        // would leave the list's range.
        let ahead = done.moved_sq.value().sqrt() + 2.0 * step;
        self.core.rebuild_due = !self.core.nl.is_valid(ahead * ahead, gamma_total + 2.0 * strain);
        Ok(())
    }

    /// Moves the positions by D_s (in `now`): compensated, their rounding carried in the
    /// low parts; plain, to the stage's positions x + D_s, which the forces of the last
    /// stage saw.
    fn move_to_last_stage(&mut self) {
        let State { x, y, lo_x, lo_y, .. } = &mut self.core.state;
        if !self.fine {
            std::mem::swap(x, &mut self.now.at.x);
            std::mem::swap(y, &mut self.now.at.y);
            return;
        }
        let d = &self.now.d;
        x.par_iter_mut()
            .zip(lo_x.par_iter_mut())
            .zip(d.x.par_iter())
            .for_each(|((x, lo), &d)| (*x, *lo) = two_sum(*x, d + *lo));
        y.par_iter_mut()
            .zip(lo_y.par_iter_mut())
            .zip(d.y.par_iter())
            .for_each(|((y, lo), &d)| (*y, *lo) = two_sum(*y, d + *lo));
    }

    /// Observables of the current state (one force evaluation).
    pub fn observe(&mut self) -> Result<Observables> {
        if self.core.rebuild_due {
            self.rebuild(true, self.skin)?;
        }
        self.core.evaluations += 1;
        self.f0_current = false;
        let s = &self.core.state;
        Ok(super::force::forces_and_observables(
            &s.geometry(),
            &s.particles(),
            &self.core.nl,
            &mut self.f0.x,
            &mut self.f0.y,
        ))
    }
}

#[cfg(test)]
mod tests;
