//! RD dynamics (reservoir dissipation, m = 0): k_d (dr_i/dt - gdot y_i xhat) = f_i,
//! integrated with Heun's method (explicit trapezoid).
//!
//! In the box frame the rate is dr_i/dt = f_i / k_d + gdot y_i xhat and dgamma/dt = gdot;
//! this is the spec's sheared-coordinate equation written for r = (x + gamma y, y).

use super::force::{CHUNK, Observables, Particles, Sums, chunk_forces, forces_and_observables};
use super::geometry::LeesEdwards;
use super::limits;
use super::neighbor::{NeighborList, rebuild_for};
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
}

impl Default for RdParams {
    fn default() -> Self {
        RdParams {
            gdot: 0.0,
            dt: limits::DT.default,
            skin: limits::SKIN.default,
            stability_check: true,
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
    state: State,
    params: RdParams,
    nl: NeighborList,
    /// Velocity at the start of the step (after [`Rd::observe`]: the forces).
    vx: Vec<f64>,
    vy: Vec<f64>,
    /// Predicted positions.
    xp: Vec<f64>,
    yp: Vec<f64>,
    steps: u64,
    rebuild_due: bool,
    /// Largest non-affine displacement of one particle in the last step.
    last_step_displacement: f64,
    /// Largest squared list displacement of the current positions.
    moved_sq: f64,
    /// Wall time spent building neighbour lists (for the benchmark's breakdown).
    build_time: std::time::Duration,
    /// Largest stable dt at the last stability check (infinite before the first).
    max_stable_dt: f64,
}

/// Steps between checks of Heun's linear stability (one is made on the first step).
pub const STABILITY_CHECK_EVERY: u64 = 5000;
/// The Lanczos estimate of the stiffest rate approaches it from below: a 2 % margin.
pub const STABILITY_MARGIN: f64 = 1.02;

/// A particle moving more than this (in small diameters) in one step means the integrator
/// has left its stable range: soft contact forces alone move disks far less.
pub const MAX_STEP_DISPLACEMENT: f64 = 1.0;

/// Running maximum that remembers any NaN or infinity it saw (a plain max drops NaN, and
/// a NaN must fail the validity checks, not vanish). Branch-free, so the update loops
/// that carry it stay tight.
#[derive(Clone, Copy, Default)]
struct Largest {
    max: f64,
    /// Some value was NaN or infinite.
    bad: bool,
}

impl Largest {
    #[inline(always)]
    fn see(&mut self, v: f64) {
        self.max = if v > self.max { v } else { self.max };
        self.bad |= !(v < f64::INFINITY);
    }

    fn merge(self, o: Largest) -> Largest {
        Largest {
            max: self.max.max(o.max),
            bad: self.bad | o.bad,
        }
    }

    fn value(self) -> f64 {
        if self.bad { f64::NAN } else { self.max }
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
            state,
            params,
            nl: NeighborList::new(params.skin),
            vx: vec![0.0; n],
            vy: vec![0.0; n],
            xp: vec![0.0; n],
            yp: vec![0.0; n],
            steps: 0,
            rebuild_due: true,
            last_step_displacement: 0.0,
            moved_sq: 0.0,
            build_time: Default::default(),
            max_stable_dt: f64::INFINITY,
        })
    }

    pub fn state(&self) -> &State {
        &self.state
    }

    pub fn into_state(self) -> State {
        self.state
    }

    pub fn params(&self) -> &RdParams {
        &self.params
    }

    /// Steps taken by this run.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Time since the start of this run, steps * dt.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.params.dt
    }

    /// The largest distance a particle moved in the last step's predictor, dt |f|_max / k_d.
    pub fn last_step_displacement(&self) -> f64 {
        self.last_step_displacement
    }

    /// Neighbour-list builds so far.
    pub fn list_builds(&self) -> u64 {
        self.nl.builds
    }

    /// Largest stable time step found by the last stability check, 2 k_d / lambda_max
    /// with a margin (infinite before the first step).
    pub fn max_stable_dt(&self) -> f64 {
        self.max_stable_dt
    }

    /// Estimates the largest stable dt at the current state; errors when dt exceeds it.
    fn check_stability(&mut self) -> Result<()> {
        let s = &self.state;
        let p = s.particles();
        let rate = max_stiffness(&s.geometry(), &p, &self.nl) / K_D;
        self.max_stable_dt = if rate > 0.0 {
            2.0 / (rate * STABILITY_MARGIN)
        } else {
            f64::INFINITY
        };
        if self.params.dt > self.max_stable_dt {
            return Err(Error::Unstable(format!(
                "dt = {} is beyond Heun's stability limit at step {}: the stiffest mode of this state relaxes at rate {:.4}/tau_0, so dt must be at most {:.4} (2 k_d / lambda_max, with a 2% margin); reduce --dt",
                self.params.dt, self.steps, rate, self.max_stable_dt
            )));
        }
        Ok(())
    }

    /// Wall time spent in neighbour-list builds (with wrapping and reordering).
    pub fn build_seconds(&self) -> f64 {
        self.build_time.as_secs_f64()
    }

    /// Average neighbour-list length per particle (each pair counted for both partners).
    pub fn neighbors_per_particle(&self) -> f64 {
        self.nl.len() as f64 / self.state.n() as f64
    }

    /// The neighbour list as last built.
    pub fn neighbor_list(&self) -> &NeighborList {
        &self.nl
    }

    /// Forces at the current state, per slot (valid right after [`Rd::observe`]).
    pub fn forces(&self) -> (&[f64], &[f64]) {
        (&self.vx, &self.vy)
    }

    /// Rebuilds the neighbour list at the current positions. With `reorder`, first wraps
    /// the positions into the box and sorts the particle slots by cell for locality (only
    /// between steps: mid-step, the scratch arrays are aligned with the old order).
    fn rebuild(&mut self, reorder: bool, skin: f64) -> Result<()> {
        let started = std::time::Instant::now();
        let s = &self.state;
        if let Some(i) = (0..s.n()).find(|&i| !(s.x[i].is_finite() && s.y[i].is_finite())) {
            return Err(self.unstable(&format!("particle {} reached a non-finite position", s.id[i])));
        }
        rebuild_for(&mut self.state, &mut self.nl, reorder, skin);
        self.rebuild_due = false;
        self.moved_sq = 0.0;
        self.build_time += started.elapsed();
        Ok(())
    }

    fn unstable(&self, what: &str) -> Error {
        Error::Unstable(format!(
            "{what} at step {} (dt = {}, gdot = {}): the dynamics is unstable; the last stability check allowed dt <= {:.4}; reduce dt",
            self.steps, self.params.dt, self.params.gdot, self.max_stable_dt
        ))
    }

    /// Observables of the current state; its forces are left in [`Rd::forces`].
    pub fn observe(&mut self) -> Result<Observables> {
        if self.rebuild_due {
            self.rebuild(true, self.params.skin)?;
        }
        let s = &self.state;
        let p = s.particles();
        Ok(forces_and_observables(
            &s.geometry(),
            &p,
            &self.nl,
            &mut self.vx,
            &mut self.vy,
        ))
    }

    /// Largest squared non-affine displacement of (x, y) since the last list build.
    fn max_displacement_sq(nl: &NeighborList, x: &[f64], y: &[f64], gamma_total: f64) -> f64 {
        x.par_chunks(CHUNK)
            .zip(y.par_chunks(CHUNK))
            .enumerate()
            .map(|(c, (x, y))| {
                let mut m = Largest::default();
                for k in 0..x.len() {
                    m.see(nl.displacement_sq(c * CHUNK + k, x[k], y[k], gamma_total));
                }
                m
            })
            .reduce(Largest::default, Largest::merge)
            .value()
    }

    /// One Heun step. With `record`, returns the observables of the state at the start of
    /// the step (computed with the step's first force evaluation, so they cost little).
    ///
    /// Errors: the dynamics became unstable (non-finite positions, or a particle moving
    /// more than [`MAX_STEP_DISPLACEMENT`] within one step).
    pub fn step(&mut self, record: bool) -> Result<Option<Observables>> {
        if self.rebuild_due {
            // Far from equilibrium (a random start) one step can move a particle further
            // than half the default skin: widen the skin for such steps.
            self.rebuild(true, self.params.skin.max(3.0 * self.last_step_displacement))?;
        }
        if self.params.stability_check && self.steps.is_multiple_of(STABILITY_CHECK_EVERY) {
            self.check_stability()?;
        }
        let (dt, gdot) = (self.params.dt, self.params.gdot);
        let gamma_p = self.state.gamma + dt * gdot;
        let gamma_total_p = self.state.gamma_total + dt * gdot;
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
        self.last_step_displacement = step_displacement;
        // |u(r_p)| <= |u(r)| (1 + dt gdot) + dt |f|/k_d bounds the predicted displacement
        // without reading the list's reference positions; only where the bound fails is
        // the displacement measured.
        let bound = self.moved_sq.sqrt() * (1.0 + dt * gdot) + step_displacement;
        if !self.nl.is_valid(bound * bound, gamma_total_p)
            && !self.nl.is_valid(
                Self::max_displacement_sq(&self.nl, &self.xp, &self.yp, gamma_total_p),
                gamma_total_p,
            )
        {
            // The predictor left the list's range: rebuild at the step's start positions
            // (no reorder: the scratch arrays must stay aligned) with a skin that covers
            // this step's displacement.
            let skin = self.params.skin.max(3.0 * step_displacement + dt * gdot * 10.0);
            self.rebuild(false, skin)?;
            let moved = Self::max_displacement_sq(&self.nl, &self.xp, &self.yp, gamma_total_p);
            if !self.nl.is_valid(moved, gamma_total_p) {
                return Err(
                    self.unstable("the predicted positions left the neighbour list's range right after a build")
                );
            }
        }
        let moved = self.correct(gamma_p, gamma_total_p);
        self.moved_sq = moved;
        self.state.gamma = gamma_p;
        self.state.gamma_total = gamma_total_p;
        self.state.remap_strain();
        self.steps += 1;
        // Rebuild one step early: the next predictor moves particles about one more step,
        // and a build found due there could not reorder the particles for locality.
        let ahead = moved.sqrt() + 2.0 * step_displacement;
        self.rebuild_due = !self.nl.is_valid(ahead * ahead, gamma_total_p + 2.0 * dt * gdot);
        Ok(record.then(|| pred.sums.observables(self.state.l)))
    }

    /// Pass 1, predictor: forces f at r, v0 = f/k_d + gdot y xhat, r_p = r + dt v0.
    fn predict<const OBS: bool>(&mut self) -> Predicted {
        let (dt, gdot) = (self.params.dt, self.params.gdot);
        let s = &self.state;
        let g = s.geometry();
        let p = s.particles();
        let nl = &self.nl;
        self.xp
            .par_chunks_mut(CHUNK)
            .zip(self.yp.par_chunks_mut(CHUNK))
            .zip(self.vx.par_chunks_mut(CHUNK).zip(self.vy.par_chunks_mut(CHUNK)))
            .enumerate()
            .map(|(c, ((xp, yp), (vx, vy)))| {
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
                    xp[k] = p.x[i] + dt * vx[k];
                    yp[k] = p.y[i] + dt * vy[k];
                    out.force_sq.see(fx[k] * fx[k] + fy[k] * fy[k]);
                }
                out
            })
            // Collected and folded in chunk order: a rayon reduce would add the observables
            // in a tree whose shape depends on the thread count.
            .collect::<Vec<_>>()
            .into_iter()
            .fold(Predicted::default(), Predicted::merge)
    }

    /// Pass 2, corrector: forces f_p at r_p (strain gamma_p), r += dt/2 (v0 + v_p).
    /// Returns the largest squared list displacement of the new positions.
    fn correct(&mut self, gamma_p: f64, gamma_total_p: f64) -> f64 {
        let (half, gdot) = (0.5 * self.params.dt, self.params.gdot);
        let State {
            l, x, y, radius, id, ..
        } = &mut self.state;
        let g = LeesEdwards::new(*l, gamma_p);
        let p = Particles {
            x: &self.xp,
            y: &self.yp,
            radius,
            id,
        };
        let (vx, vy, nl) = (&self.vx, &self.vy, &self.nl);
        x.par_chunks_mut(CHUNK)
            .zip(y.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (x, y))| {
                let (mut fx, mut fy) = ([0.0; CHUNK], [0.0; CHUNK]);
                let len = x.len();
                chunk_forces::<false>(c, &g, &p, nl, &mut fx[..len], &mut fy[..len]);
                let mut moved = Largest::default();
                for k in 0..len {
                    let i = c * CHUNK + k;
                    x[k] += half * (vx[i] + (fx[k] / K_D + gdot * p.y[i]));
                    y[k] += half * (vy[i] + fy[k] / K_D);
                    moved.see(nl.displacement_sq(i, x[k], y[k], gamma_total_p));
                }
                moved
            })
            .reduce(Largest::default, Largest::merge)
            .value()
    }
}
