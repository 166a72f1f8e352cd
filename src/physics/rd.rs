//! RD dynamics (reservoir dissipation, m = 0): k_d (dr_i/dt - gdot y_i xhat) = f_i,
//! integrated with Heun's method (explicit trapezoid).
//!
//! In the box frame the rate is dr_i/dt = f_i / k_d + gdot y_i xhat and dgamma/dt = gdot;
//! this is the spec's sheared-coordinate equation written for r = (x + gamma y, y).

use super::force::{CHUNK, Observables, Particles, Sums, chunk_forces, forces_and_observables};
use super::geometry::LeesEdwards;
use super::geometry::two_sum;
use super::integrator::{
    Core, Largest, MAX_STEP_DISPLACEMENT, STABILITY_CHECK_EVERY, STABILITY_MARGIN, max_displacement_sq,
};
use super::limits;
use super::stability::max_stiffness;
use super::{K_D, State};
use crate::{Error, Result, input_err};
use rayon::prelude::*;

/// Parameters of an RD run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RdParams {
    /// Shear rate gammadot >= 0 (0 relaxes).
    pub gdot: f64,
    /// Time step in tau_0, > 0.
    pub dt: f64,
    /// Neighbour-list skin, > 0.
    pub skin: f64,
    /// Refuse a dt beyond Heun's linear stability limit (on by default; off only for
    /// experiments that probe the limit itself).
    pub stability_check: bool,
    /// Compensated positions (see `geometry::two_sum`): for relaxations, whose steps near
    /// the floor are below the spacing of doubles. Positions keep low parts, updates carry
    /// their rounding into them, and forces see separations taken from both parts, so an
    /// overlap is resolved to about 1e-16 whatever ulp(L) is.
    pub compensated: bool,
}

impl Default for RdParams {
    fn default() -> Self {
        RdParams {
            gdot: 0.0,
            dt: limits::DT.default,
            skin: limits::SKIN.default,
            stability_check: true,
            compensated: false,
        }
    }
}

impl RdParams {
    /// Errors: a negative or non-finite rate, a dt or skin outside [`limits::DT`],
    /// [`limits::SKIN`].
    pub fn validate(&self) -> Result<()> {
        if !(self.gdot.is_finite() && self.gdot >= 0.0) {
            return Err(input_err!(
                "gdot = {}: the shear rate must be finite and >= 0",
                self.gdot
            ));
        }
        limits::DT.check("dt", self.dt)?;
        limits::SKIN.check("skin", self.skin)?;
        Ok(())
    }
}

/// An RD run: the state plus the integrator's scratch arrays and neighbour list.
///
/// A Heun step is two fused passes, each computing one chunk's forces into a small local
/// buffer and updating that chunk's particles at once: (1) predictor, from r into v0 and
/// r_p; (2) corrector, from r_p into r (in place: pass 2 reads neighbours from r_p only).
pub struct Rd {
    core: Core,
    params: RdParams,
    /// Velocity at the start of the step (after [`Rd::observe`]: the forces).
    vx: Vec<f64>,
    vy: Vec<f64>,
    /// Predicted positions, with their low parts when compensated (else empty).
    xp: Vec<f64>,
    yp: Vec<f64>,
    lo_xp: Vec<f64>,
    lo_yp: Vec<f64>,
    /// Largest squared list displacement of the current positions.
    moved_sq: f64,
}

/// The state and counters every run has ([`Core`]'s accessors) read through the run.
impl std::ops::Deref for Rd {
    type Target = Core;
    fn deref(&self) -> &Core {
        &self.core
    }
}

/// What a predictor pass reports: observables (if recorded) and max |f|^2.
#[derive(Clone, Copy, Default)]
struct Predicted {
    sums: Sums,
    force_sq: Largest,
}

impl Predicted {
    fn merge(self, o: Predicted) -> Predicted {
        Predicted {
            sums: self.sums.plus(o.sums),
            force_sq: self.force_sq.merge(o.force_sq),
        }
    }
}

impl Rd {
    /// Errors: invalid parameters.
    pub fn new(state: State, params: RdParams) -> Result<Rd> {
        params.validate()?;
        let n = state.n();
        Ok(Rd {
            core: Core::new(state, params.skin, params.compensated),
            params,
            vx: vec![0.0; n],
            vy: vec![0.0; n],
            xp: vec![0.0; n],
            yp: vec![0.0; n],
            lo_xp: if params.compensated { vec![0.0; n] } else { Vec::new() },
            lo_yp: if params.compensated { vec![0.0; n] } else { Vec::new() },
            moved_sq: 0.0,
        })
    }

    /// The state, ending the run.
    pub fn into_state(self) -> State {
        self.core.state
    }

    pub fn params(&self) -> &RdParams {
        &self.params
    }

    /// Time since the start of this run, steps * dt.
    pub fn time(&self) -> f64 {
        self.core.steps as f64 * self.params.dt
    }

    /// Estimates the largest stable dt at the current state; errors when dt exceeds it.
    fn check_stability(&mut self) -> Result<()> {
        let s = &self.core.state;
        let p = s.particles();
        let (stiffness, products) = max_stiffness(&s.geometry(), &p, &self.core.nl);
        self.core.evaluations += products;
        let rate = stiffness / K_D;
        self.core.max_stable_dt = if rate > 0.0 {
            2.0 / (rate * STABILITY_MARGIN)
        } else {
            f64::INFINITY
        };
        if self.params.dt > self.core.max_stable_dt {
            return Err(Error::Unstable(format!(
                "dt = {} is beyond Heun's stability limit at step {}: the stiffest mode of this state relaxes at rate {:.4}/tau_0, so dt must be at most {:.4} (2 k_d / lambda_max, with a 2% margin); reduce dt (dt: in a pipeline, --dt on the command line)",
                self.params.dt, self.core.steps, rate, self.core.max_stable_dt
            )));
        }
        Ok(())
    }

    /// Forces at the current state, per slot (valid right after [`Rd::observe`]).
    pub fn forces(&self) -> (&[f64], &[f64]) {
        (&self.vx, &self.vy)
    }

    /// Rebuilds the neighbour list at the current positions. With `reorder`, first wraps
    /// the positions into the box and sorts the particle slots by cell for locality (only
    /// between steps: mid-step, the scratch arrays are aligned with the old order).
    fn rebuild(&mut self, reorder: bool, skin: f64) -> Result<()> {
        if let Err(id) = self.core.rebuild(reorder, skin, false) {
            return Err(self.unstable(&format!("particle {id} reached a non-finite position")));
        }
        self.moved_sq = 0.0;
        Ok(())
    }

    fn unstable(&self, what: &str) -> Error {
        Error::Unstable(format!(
            "{what} at step {} (dt = {}, gdot = {}): the dynamics is unstable; the last stability check allowed dt <= {:.4}; reduce dt",
            self.core.steps, self.params.dt, self.params.gdot, self.core.max_stable_dt
        ))
    }

    /// Observables of the current state; its forces are left in [`Rd::forces`].
    pub fn observe(&mut self) -> Result<Observables> {
        if self.core.rebuild_due {
            self.rebuild(true, self.params.skin)?;
        }
        self.core.evaluations += 1;
        let s = &self.core.state;
        let p = s.particles();
        Ok(forces_and_observables(
            &s.geometry(),
            &p,
            &self.core.nl,
            &mut self.vx,
            &mut self.vy,
        ))
    }

    /// One Heun step. With `record`, returns the observables of the state at the start of
    /// the step (computed with the step's first force evaluation, so they cost little).
    ///
    /// Errors: the dynamics became unstable (non-finite positions, or a particle moving
    /// more than [`MAX_STEP_DISPLACEMENT`] within one step).
    pub fn step(&mut self, record: bool) -> Result<Option<Observables>> {
        if self.core.rebuild_due {
            // Far from equilibrium (a random start) one step can move a particle further
            // than half the default skin: widen the skin for such steps.
            self.rebuild(true, self.params.skin.max(3.0 * self.core.last_step_displacement))?;
        }
        if self.params.stability_check && self.core.steps.is_multiple_of(STABILITY_CHECK_EVERY) {
            self.check_stability()?;
        }
        let (dt, gdot) = (self.params.dt, self.params.gdot);
        let gamma_p = self.core.state.gamma + dt * gdot;
        let gamma_total_p = self.core.state.gamma_total + dt * gdot;
        let pred = if record {
            self.predict::<true>()
        } else {
            self.predict::<false>()
        };
        let step_displacement = dt * pred.force_sq.value().sqrt() / K_D;
        if !(step_displacement <= MAX_STEP_DISPLACEMENT) {
            return Err(self.unstable(&format!(
                "a particle moved {step_displacement:.3} small diameters in one step"
            )));
        }
        self.core.last_step_displacement = step_displacement;
        // |u(r_p)| <= |u(r)| (1 + dt gdot) + dt |f|/k_d bounds the predicted displacement
        // without reading the list's reference positions; only where the bound fails is
        // the displacement measured.
        let bound = self.moved_sq.sqrt() * (1.0 + dt * gdot) + step_displacement;
        if !self.core.nl.is_valid(bound * bound, gamma_total_p)
            && !self.core.nl.is_valid(
                max_displacement_sq(&self.core.nl, &self.xp, &self.yp, gamma_total_p),
                gamma_total_p,
            )
        {
            // The predictor left the list's range: rebuild at the step's start positions
            // (no reorder: the scratch arrays must stay aligned) with a skin that covers
            // this step's displacement.
            let skin = self.params.skin.max(3.0 * step_displacement + dt * gdot * 10.0);
            self.rebuild(false, skin)?;
            let moved = max_displacement_sq(&self.core.nl, &self.xp, &self.yp, gamma_total_p);
            if !self.core.nl.is_valid(moved, gamma_total_p) {
                return Err(
                    self.unstable("the predicted positions left the neighbour list's range right after a build")
                );
            }
        }
        let moved = self.correct(gamma_p, gamma_total_p);
        self.core.evaluations += 2;
        self.moved_sq = moved;
        self.core.finish_step(gamma_p, gamma_total_p);
        // Rebuild one step early: the next predictor moves particles about one more step,
        // and a build found due there could not reorder the particles for locality.
        let ahead = moved.sqrt() + 2.0 * step_displacement;
        self.core.rebuild_due = !self.core.nl.is_valid(ahead * ahead, gamma_total_p + 2.0 * dt * gdot);
        Ok(record.then(|| pred.sums.observables(self.core.state.l)))
    }

    /// Pass 1, predictor: forces f at r, v0 = f/k_d + gdot y xhat, r_p = r + dt v0 (with
    /// low parts, r_p's too).
    fn predict<const OBS: bool>(&mut self) -> Predicted {
        let (dt, gdot) = (self.params.dt, self.params.gdot);
        let s = &self.core.state;
        let g = s.geometry();
        let p = s.particles();
        let nl = &self.core.nl;
        let chunk = |c: usize,
                     xp: &mut [f64],
                     yp: &mut [f64],
                     vx: &mut [f64],
                     vy: &mut [f64],
                     lo: Option<(&mut [f64], &mut [f64])>| {
            let (mut fx, mut fy) = ([0.0; CHUNK], [0.0; CHUNK]);
            let len = xp.len();
            let sums = chunk_forces::<OBS>(c, &g, &p, nl, &mut fx[..len], &mut fy[..len]);
            let mut out = Predicted {
                sums,
                ..Default::default()
            };
            for k in 0..len {
                let i = c * CHUNK + k;
                vx[k] = fx[k] / K_D + gdot * p.y[i];
                vy[k] = fy[k] / K_D;
                out.force_sq.see(fx[k] * fx[k] + fy[k] * fy[k]);
            }
            match lo {
                Some((lo_xp, lo_yp)) => {
                    for k in 0..len {
                        let i = c * CHUNK + k;
                        (xp[k], lo_xp[k]) = two_sum(p.x[i], dt * vx[k] + p.lo_x[i]);
                        (yp[k], lo_yp[k]) = two_sum(p.y[i], dt * vy[k] + p.lo_y[i]);
                    }
                }
                None => {
                    for k in 0..len {
                        let i = c * CHUNK + k;
                        xp[k] = p.x[i] + dt * vx[k];
                        yp[k] = p.y[i] + dt * vy[k];
                    }
                }
            }
            out
        };
        let rows = self
            .xp
            .par_chunks_mut(CHUNK)
            .zip(self.yp.par_chunks_mut(CHUNK))
            .zip(self.vx.par_chunks_mut(CHUNK).zip(self.vy.par_chunks_mut(CHUNK)))
            .enumerate();
        // Collected and folded in chunk order: a rayon reduce would add the observables
        // in a tree whose shape depends on the thread count.
        let parts: Vec<Predicted> = if p.fine() {
            rows.zip(self.lo_xp.par_chunks_mut(CHUNK).zip(self.lo_yp.par_chunks_mut(CHUNK)))
                .map(|((c, ((xp, yp), (vx, vy))), lo)| chunk(c, xp, yp, vx, vy, Some(lo)))
                .collect()
        } else {
            rows.map(|(c, ((xp, yp), (vx, vy)))| chunk(c, xp, yp, vx, vy, None))
                .collect()
        };
        parts.into_iter().fold(Predicted::default(), Predicted::merge)
    }

    /// Pass 2, corrector: forces f_p at r_p (strain gamma_p), r += dt/2 (v0 + v_p).
    /// Returns the largest squared list displacement of the new positions.
    fn correct(&mut self, gamma_p: f64, gamma_total_p: f64) -> f64 {
        let (half, gdot) = (0.5 * self.params.dt, self.params.gdot);
        let State {
            l,
            x,
            y,
            radius,
            id,
            lo_x,
            lo_y,
            ..
        } = &mut self.core.state;
        let g = LeesEdwards::new(*l, gamma_p);
        let p = Particles {
            x: &self.xp,
            y: &self.yp,
            radius,
            id,
            lo_x: &self.lo_xp,
            lo_y: &self.lo_yp,
        };
        let (vx, vy, nl) = (&self.vx, &self.vy, &self.core.nl);
        // One chunk: its forces at r_p, then its positions moved; with `lo`, compensated.
        let chunk = |c: usize, x: &mut [f64], y: &mut [f64], mut lo: Option<(&mut [f64], &mut [f64])>| {
            let (mut fx, mut fy) = ([0.0; CHUNK], [0.0; CHUNK]);
            let len = x.len();
            chunk_forces::<false>(c, &g, &p, nl, &mut fx[..len], &mut fy[..len]);
            // The corrector's displacement of slot k of the chunk (particle i).
            let step = |k: usize, i: usize| {
                (
                    half * (vx[i] + (fx[k] / K_D + gdot * p.y[i])),
                    half * (vy[i] + fy[k] / K_D),
                )
            };
            let mut moved = Largest::default();
            // The choice is made once per chunk, not per particle: the plain loop is the
            // shear's hot loop.
            match &mut lo {
                Some((lo_x, lo_y)) => {
                    for k in 0..len {
                        let i = c * CHUNK + k;
                        let (dx, dy) = step(k, i);
                        // The step plus what earlier steps lost to rounding.
                        (x[k], lo_x[k]) = two_sum(x[k], dx + lo_x[k]);
                        (y[k], lo_y[k]) = two_sum(y[k], dy + lo_y[k]);
                        moved.see(nl.displacement_sq(i, x[k], y[k], gamma_total_p));
                    }
                }
                None => {
                    for k in 0..len {
                        let i = c * CHUNK + k;
                        let (dx, dy) = step(k, i);
                        x[k] += dx;
                        y[k] += dy;
                        moved.see(nl.displacement_sq(i, x[k], y[k], gamma_total_p));
                    }
                }
            }
            moved
        };
        let rows = x.par_chunks_mut(CHUNK).zip(y.par_chunks_mut(CHUNK)).enumerate();
        let moved = if p.fine() {
            rows.zip(lo_x.par_chunks_mut(CHUNK).zip(lo_y.par_chunks_mut(CHUNK)))
                .map(|((c, (x, y)), (lo_x, lo_y))| chunk(c, x, y, Some((lo_x, lo_y))))
                .reduce(Largest::default, Largest::merge)
        } else {
            rows.map(|(c, (x, y))| chunk(c, x, y, None))
                .reduce(Largest::default, Largest::merge)
        };
        moved.value()
    }
}
