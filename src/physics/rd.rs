//! RD dynamics (reservoir dissipation, m = 0): k_d (dr_i/dt - gdot y_i xhat) = f_i,
//! integrated with Heun's method (explicit trapezoid).
//!
//! In the box frame the rate is dr_i/dt = f_i / k_d + gdot y_i xhat and dgamma/dt = gdot;
//! this is the spec's sheared-coordinate equation written for r = (x + gamma y, y).

use super::force::{self, CHUNK, Observables, Particles};
use super::geometry::LeesEdwards;
use super::neighbor::{NeighborList, spatial_order};
use super::{K_D, State};
use crate::{Error, Result, input_err};
use rayon::prelude::*;

/// The paper's time step, in units of tau_0.
pub const DEFAULT_DT: f64 = 0.2;
/// Default neighbour-list skin (in small diameters): measured fastest at phi ~ 0.83.
pub const DEFAULT_SKIN: f64 = 0.3;

/// Parameters of an RD run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RdParams {
    /// Shear rate gammadot >= 0 (0 relaxes).
    pub gdot: f64,
    /// Time step in tau_0, > 0.
    pub dt: f64,
    /// Neighbour-list skin, > 0.
    pub skin: f64,
}

impl Default for RdParams {
    fn default() -> Self {
        RdParams {
            gdot: 0.0,
            dt: DEFAULT_DT,
            skin: DEFAULT_SKIN,
        }
    }
}

impl RdParams {
    /// Errors: a negative or non-finite rate, a non-positive or non-finite dt or skin.
    pub fn validate(&self) -> Result<()> {
        if !(self.gdot.is_finite() && self.gdot >= 0.0) {
            return Err(input_err!(
                "gdot = {}: the shear rate must be finite and >= 0",
                self.gdot
            ));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(input_err!("dt = {}: the time step must be finite and > 0", self.dt));
        }
        if !(self.skin.is_finite() && self.skin > 0.0 && self.skin <= 2.0) {
            return Err(input_err!(
                "skin = {}: the neighbour-list skin must lie in (0, 2]",
                self.skin
            ));
        }
        Ok(())
    }
}

/// An RD run: the state plus the integrator's scratch arrays and neighbour list.
pub struct Rd {
    state: State,
    params: RdParams,
    nl: NeighborList,
    fx: Vec<f64>,
    fy: Vec<f64>,
    vx: Vec<f64>,
    vy: Vec<f64>,
    xp: Vec<f64>,
    yp: Vec<f64>,
    steps: u64,
    rebuild_due: bool,
    /// Largest non-affine displacement of one particle in the last step.
    last_step_displacement: f64,
}

/// A particle moving more than this (in small diameters) in one step means the integrator
/// has left its stable range: soft contact forces alone move disks far less.
pub const MAX_STEP_DISPLACEMENT: f64 = 1.0;

/// Running maximum that remembers any NaN or infinity it saw (a plain max drops NaN, and
/// a NaN must fail the validity checks, not vanish). Branch-free, so the update loops
/// that carry it stay tight.
#[derive(Clone, Copy, Default)]
struct Largest {
    max: f64,
    /// 0 while every value was finite; NaN after a NaN or infinity (v * 0).
    poison: f64,
}

impl Largest {
    #[inline(always)]
    fn see(&mut self, v: f64) {
        self.max = if v > self.max { v } else { self.max };
        self.poison += v * 0.0;
    }

    fn merge(self, o: Largest) -> Largest {
        Largest {
            max: self.max.max(o.max),
            poison: self.poison + o.poison,
        }
    }

    fn value(self) -> f64 {
        self.max + self.poison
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
            fx: vec![0.0; n],
            fy: vec![0.0; n],
            vx: vec![0.0; n],
            vy: vec![0.0; n],
            xp: vec![0.0; n],
            yp: vec![0.0; n],
            steps: 0,
            rebuild_due: true,
            last_step_displacement: 0.0,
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

    /// Neighbour-list builds so far.
    pub fn list_builds(&self) -> u64 {
        self.nl.builds
    }

    /// Average neighbour-list length per particle (each pair counted for both partners).
    pub fn neighbors_per_particle(&self) -> f64 {
        self.nl.len() as f64 / self.state.n() as f64
    }

    /// Heap bytes of the run's arrays (state, scratch, neighbour list).
    pub fn heap_bytes(&self) -> usize {
        let s = &self.state;
        let state = 8 * (s.x.capacity() + s.y.capacity() + s.radius.capacity()) + 4 * s.id.capacity();
        let scratch = 8 * (self.fx.capacity() * 6);
        state + scratch + self.nl.heap_bytes()
    }

    /// The neighbour list as last built.
    pub fn neighbor_list(&self) -> &NeighborList {
        &self.nl
    }

    /// Forces at the current state (valid after [`Rd::observe`]).
    pub fn forces(&self) -> (&[f64], &[f64]) {
        (&self.fx, &self.fy)
    }

    /// Rebuilds the neighbour list at the current positions. With `reorder`, first wraps
    /// the positions into the box and sorts the particle slots by cell for locality (only
    /// between steps: mid-step, the scratch arrays are aligned with the old order).
    fn rebuild(&mut self, reorder: bool, skin: f64) -> Result<()> {
        let s = &self.state;
        if let Some(i) = (0..s.n()).find(|&i| !(s.x[i].is_finite() && s.y[i].is_finite())) {
            return Err(self.unstable(&format!("particle {} reached a non-finite position", s.id[i])));
        }
        let s = &mut self.state;
        if reorder {
            s.wrap_positions();
            if let Some(order) = spatial_order(&s.geometry(), &s.x, &s.y, s.max_contact_distance() + skin) {
                s.permute(&order);
            }
        }
        self.nl.set_skin(skin);
        self.nl.build(&s.geometry(), &s.x, &s.y, &s.radius, s.gamma_total);
        self.rebuild_due = false;
        Ok(())
    }

    fn unstable(&self, what: &str) -> Error {
        Error::Unstable(format!(
            "{what} at step {} (dt = {}, gdot = {}): the dynamics is unstable at this time step; reduce dt (Heun on RD is stable up to dt ~ 0.37 on dense states)",
            self.steps, self.params.dt, self.params.gdot
        ))
    }

    /// Forces (and optionally observables) at positions (x, y) and strain gamma.
    fn eval(
        nl: &NeighborList,
        s: &State,
        x: &[f64],
        y: &[f64],
        gamma: f64,
        fx: &mut [f64],
        fy: &mut [f64],
        record: bool,
    ) -> Option<Observables> {
        let g = LeesEdwards::new(s.l, gamma);
        let p = Particles {
            x,
            y,
            radius: &s.radius,
            id: &s.id,
        };
        if record {
            Some(force::forces_and_observables(&g, &p, nl, fx, fy))
        } else {
            force::forces(&g, &p, nl, fx, fy);
            None
        }
    }

    /// Observables of the current state (and the forces, see [`Rd::forces`]).
    pub fn observe(&mut self) -> Result<Observables> {
        if self.rebuild_due {
            self.rebuild(true, self.params.skin)?;
        }
        let s = &self.state;
        Ok(Self::eval(&self.nl, s, &s.x, &s.y, s.gamma, &mut self.fx, &mut self.fy, true).unwrap())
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
        let (dt, gdot) = (self.params.dt, self.params.gdot);
        let obs = Self::eval(
            &self.nl,
            &self.state,
            &self.state.x,
            &self.state.y,
            self.state.gamma,
            &mut self.fx,
            &mut self.fy,
            record,
        );
        let gamma_p = self.state.gamma + dt * gdot;
        let gamma_total_p = self.state.gamma_total + dt * gdot;
        let (max_f2, moved) = self.predict(dt, gdot, gamma_total_p);
        let step_displacement = dt * max_f2.sqrt() / K_D;
        if !(step_displacement <= MAX_STEP_DISPLACEMENT) {
            return Err(self.unstable(&format!(
                "a particle moved {step_displacement:.3} small diameters in one step"
            )));
        }
        self.last_step_displacement = step_displacement;
        if !self.nl.is_valid(moved, gamma_total_p) {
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
        Self::eval(
            &self.nl,
            &self.state,
            &self.xp,
            &self.yp,
            gamma_p,
            &mut self.fx,
            &mut self.fy,
            false,
        );
        let moved = self.correct(dt, gdot, gamma_total_p);
        self.state.gamma = gamma_p;
        self.state.gamma_total = gamma_total_p;
        self.state.remap_strain();
        self.steps += 1;
        self.rebuild_due = !self.nl.is_valid(moved, gamma_total_p);
        Ok(obs)
    }

    /// Predictor: v0 = f(r)/k_d + gdot y xhat, r_p = r + dt v0. Returns max |f|^2 and the
    /// largest squared list displacement of r_p (at accumulated strain `gamma_total_p`).
    fn predict(&mut self, dt: f64, gdot: f64, gamma_total_p: f64) -> (f64, f64) {
        let s = &self.state;
        let (x, y, fx, fy, nl) = (&s.x, &s.y, &self.fx, &self.fy, &self.nl);
        let (f2, moved) = self
            .xp
            .par_chunks_mut(CHUNK)
            .zip(self.yp.par_chunks_mut(CHUNK))
            .zip(self.vx.par_chunks_mut(CHUNK).zip(self.vy.par_chunks_mut(CHUNK)))
            .enumerate()
            .map(|(c, ((xp, yp), (vx, vy)))| {
                let (mut f2, mut moved) = (Largest::default(), Largest::default());
                for k in 0..xp.len() {
                    let i = c * CHUNK + k;
                    vx[k] = fx[i] / K_D + gdot * y[i];
                    vy[k] = fy[i] / K_D;
                    xp[k] = x[i] + dt * vx[k];
                    yp[k] = y[i] + dt * vy[k];
                    f2.see(fx[i] * fx[i] + fy[i] * fy[i]);
                    moved.see(nl.displacement_sq(i, xp[k], yp[k], gamma_total_p));
                }
                (f2, moved)
            })
            .reduce(Default::default, |a, b| (a.0.merge(b.0), a.1.merge(b.1)));
        (f2.value(), moved.value())
    }

    /// Corrector: r += dt/2 (v0 + v_p), with v_p from the forces at the predicted point.
    /// Returns the largest squared list displacement of the new positions.
    fn correct(&mut self, dt: f64, gdot: f64, gamma_total: f64) -> f64 {
        let half = 0.5 * dt;
        let (yp, fx, fy, vx, vy, nl) = (&self.yp, &self.fx, &self.fy, &self.vx, &self.vy, &self.nl);
        let s = &mut self.state;
        s.x.par_chunks_mut(CHUNK)
            .zip(s.y.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (x, y))| {
                let mut moved = Largest::default();
                for k in 0..x.len() {
                    let i = c * CHUNK + k;
                    x[k] += half * (vx[i] + (fx[i] / K_D + gdot * yp[i]));
                    y[k] += half * (vy[i] + fy[i] / K_D);
                    moved.see(nl.displacement_sq(i, x[k], y[k], gamma_total));
                }
                moved
            })
            .reduce(Largest::default, Largest::merge)
            .value()
    }
}
