//! CD, contact dissipation with mass: m dv_i/dt = f_i^el - k_d sum_{j in contact} (v_i - v_j).
//!
//! Written for the non-affine velocity u = v - gdot y xhat, so that the velocity of an
//! image across the Lees-Edwards boundary is exact: v_i - v_j = u_i - u_j + gdot dy_ij xhat
//! with dy_ij the minimum-image separation. The lab-frame equation is kept exactly:
//!
//!     dr/dt = u + gdot y xhat,    m du/dt = f^el + f^dis - m gdot u_y xhat,
//!
//! integrated by Heun like RD. The dissipative pair forces carry stress too:
//! sigma_dis = -(1/L^2) sum_{i<j} f^dis_ij,x y_ij and p_dis = (1/2L^2) sum_{i<j} r_ij .
//! f^dis_ij, and the dissipated power is sum over contacts k_d |v_i - v_j|^2.

mod kernel;

use super::K_D;
use super::force::{CHUNK, Particles, Sums};
use super::geometry::LeesEdwards;
use super::geometry::two_sum;
use super::integrator::{Core, MAX_STEP_DISPLACEMENT, STABILITY_CHECK_EVERY, STABILITY_MARGIN, max_displacement_sq};
use super::limits;
use super::stability::{cd_max_stable_dt, max_damping, max_stiffness};
use super::state::State;
use crate::{Error, Result, input_err};
use kernel::{DisSums, chunk_total, fold, observables};
use rayon::prelude::*;
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CdParams {
    /// Shear rate gammadot (any finite value; 0 relaxes).
    pub gdot: f64,
    pub dt: f64,
    /// Disk mass m (> 0).
    pub mass: f64,
    pub skin: f64,
    /// Check Heun's linear stability every [`STABILITY_CHECK_EVERY`] steps.
    pub stability_check: bool,
    /// Compensated positions, as RD's (`RdParams::compensated`): low parts kept through
    /// every update and separations taken from both parts, so that a relaxation's
    /// contacts near the floor are not decided by the rounding of positions of size L.
    pub compensated: bool,
}

impl Default for CdParams {
    fn default() -> Self {
        CdParams {
            gdot: 0.0,
            dt: limits::DT.default,
            mass: limits::MASS.default,
            skin: limits::SKIN.default,
            stability_check: true,
            compensated: false,
        }
    }
}

impl CdParams {
    /// Errors: a non-finite rate, or a dt, mass or skin outside its [`limits`] range.
    pub fn validate(&self) -> Result<()> {
        if !self.gdot.is_finite() {
            return Err(input_err!("gdot = {}: must be finite", self.gdot));
        }
        limits::DT.check("dt", self.dt)?;
        limits::MASS.check("mass", self.mass)?;
        limits::SKIN.check("skin", self.skin)?;
        Ok(())
    }
}

/// Observables of a CD state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct CdObservables {
    pub energy: f64,
    /// p_el + p_dis.
    pub pressure: f64,
    /// The elastic pressure, the contact network's (what a relaxation follows).
    pub pressure_el: f64,
    pub pressure_dis: f64,
    /// sigma_el + sigma_dis.
    pub shear_stress: f64,
    pub shear_stress_el: f64,
    pub shear_stress_dis: f64,
    /// (m/2) sum |u|^2 (non-affine).
    pub kinetic_energy: f64,
    /// sum over contacts k_d |v_i - v_j|^2.
    pub dissipated_power: f64,
}

/// A CD run: the state (with velocities), the neighbour list and Heun's scratch arrays.
pub struct Cd {
    core: Core,
    params: CdParams,
    /// Rates at the step's start: dr/dt and du/dt.
    vx: Vec<f64>,
    vy: Vec<f64>,
    ax: Vec<f64>,
    ay: Vec<f64>,
    /// The predictor's state, with the low parts of its positions when compensated.
    xp: Vec<f64>,
    yp: Vec<f64>,
    lo_xp: Vec<f64>,
    lo_yp: Vec<f64>,
    uxp: Vec<f64>,
    uyp: Vec<f64>,
    /// Forces of the last `observe`.
    fx: Vec<f64>,
    fy: Vec<f64>,
}

/// The state and counters every run has ([`Core`]'s accessors) read through the run.
impl std::ops::Deref for Cd {
    type Target = Core;
    fn deref(&self) -> &Core {
        &self.core
    }
}

impl Cd {
    /// Errors: invalid parameters.
    pub fn new(state: State, params: CdParams) -> Result<Cd> {
        params.validate()?;
        let n = state.n();
        let z = || vec![0.0; n];
        let lo = || if params.compensated { vec![0.0; n] } else { Vec::new() };
        Ok(Cd {
            core: Core::new(state, params.skin, params.compensated),
            params,
            vx: z(),
            vy: z(),
            ax: z(),
            ay: z(),
            xp: z(),
            yp: z(),
            lo_xp: lo(),
            lo_yp: lo(),
            uxp: z(),
            uyp: z(),
            fx: z(),
            fy: z(),
        })
    }

    /// The state, ending the run.
    pub fn into_state(self) -> State {
        self.core.state
    }

    /// Total forces (elastic plus dissipative) per slot, valid right after [`Cd::observe`].
    pub fn forces(&self) -> (&[f64], &[f64]) {
        (&self.fx, &self.fy)
    }

    fn rebuild(&mut self, reorder: bool, skin: f64) -> Result<()> {
        self.core
            .rebuild(reorder, skin, true)
            .map_err(|id| self.unstable(&format!("particle {id} reached a non-finite position or velocity")))
    }

    fn unstable(&self, what: &str) -> Error {
        Error::Unstable(format!(
            "{what} at step {} (dt = {}, m = {}, gdot = {}): the CD dynamics is unstable; the last stability check allowed dt <= {:.4}; reduce dt or raise the mass",
            self.core.steps, self.params.dt, self.params.mass, self.params.gdot, self.core.max_stable_dt
        ))
    }

    /// Estimates the largest stable dt at the current state; errors when dt exceeds it.
    fn check_stability(&mut self) -> Result<()> {
        let s = &self.core.state;
        let (g, p) = (s.geometry(), s.particles());
        let ((stiffness, n_h), (damping, n_l)) =
            (max_stiffness(&g, &p, &self.core.nl), max_damping(&g, &p, &self.core.nl));
        self.core.evaluations += n_h + n_l;
        // rho = max 1/d^2 over contacts: the smallest pair (two small disks) bounds it.
        let d_min = 2.0 * s.radius.iter().cloned().fold(f64::INFINITY, f64::min);
        let rho = 1.0 / (d_min * d_min);
        self.core.max_stable_dt = cd_max_stable_dt(stiffness, damping, rho, self.params.mass, K_D) / STABILITY_MARGIN;
        if self.params.dt > self.core.max_stable_dt {
            return Err(Error::Unstable(format!(
                "dt = {} with m = {} is beyond Heun's stability limit for CD at step {}: the contact damping reaches rate {:.4}/tau_0 (k_d lambda_max(L) / m) and the stiffness {:.4}/tau_0^2, so dt must be at most {:.4} (with a 2% margin); reduce dt or raise the mass (dt: and mass: in a pipeline, --dt and --mass on the command line), or start from an RD-relaxed state",
                self.params.dt,
                self.params.mass,
                self.core.steps,
                K_D * damping / self.params.mass,
                stiffness / self.params.mass,
                self.core.max_stable_dt
            )));
        }
        Ok(())
    }

    /// Observables of the current state; its total forces are left in [`Cd::forces`].
    pub fn observe(&mut self) -> Result<CdObservables> {
        if self.core.rebuild_due {
            self.rebuild(true, self.params.skin)?;
        }
        self.core.evaluations += 1;
        let s = &self.core.state;
        let (g, p, nl, gdot) = (s.geometry(), s.particles(), &self.core.nl, self.params.gdot);
        let (ux, uy) = (&s.ux, &s.uy);
        let parts: Vec<(Sums, DisSums)> = self
            .fx
            .par_chunks_mut(CHUNK)
            .zip(self.fy.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (fx, fy))| chunk_total::<true>(c, &g, &p, ux, uy, gdot, nl, fx, fy))
            .collect();
        let (el, dis) = fold(parts);
        Ok(observables(el, dis, s.l, self.params.mass))
    }

    /// One Heun step; with `record`, the observables of the state at the step's start.
    ///
    /// Errors: the state is beyond the stability limit, or the dynamics blew up.
    pub fn step(&mut self, record: bool) -> Result<Option<CdObservables>> {
        if self.core.rebuild_due {
            self.rebuild(true, self.params.skin.max(3.0 * self.core.last_step_displacement))?;
        }
        if self.params.stability_check && self.core.steps.is_multiple_of(STABILITY_CHECK_EVERY) {
            self.check_stability()?;
        }
        let (dt, gdot) = (self.params.dt, self.params.gdot);
        let gamma_p = self.core.state.gamma + dt * gdot;
        let gamma_total_p = self.core.state.gamma_total + dt * gdot;
        let (sums, step_displacement) = if record {
            self.predict::<true>()
        } else {
            self.predict::<false>()
        };
        if !(step_displacement <= MAX_STEP_DISPLACEMENT) {
            return Err(self.unstable(&format!(
                "a particle moved {step_displacement:.3} small diameters in one step"
            )));
        }
        self.core.last_step_displacement = step_displacement;
        let moved = self.max_displacement_sq(&self.xp, &self.yp, gamma_total_p);
        if !self.core.nl.is_valid(moved, gamma_total_p) {
            let skin = self.params.skin.max(3.0 * step_displacement + dt * gdot.abs() * 10.0);
            self.rebuild(false, skin)?;
            let moved = self.max_displacement_sq(&self.xp, &self.yp, gamma_total_p);
            if !self.core.nl.is_valid(moved, gamma_total_p) {
                return Err(
                    self.unstable("the predicted positions left the neighbour list's range right after a build")
                );
            }
        }
        self.correct(gamma_p);
        self.core.evaluations += 2;
        self.core.finish_step(gamma_p, gamma_total_p);
        let moved = self
            .max_displacement_sq(&self.core.state.x, &self.core.state.y, gamma_total_p)
            .sqrt();
        let ahead = moved + 2.0 * step_displacement;
        self.core.rebuild_due = !self
            .core
            .nl
            .is_valid(ahead * ahead, gamma_total_p + 2.0 * dt * gdot.abs());
        Ok(record.then(|| observables(sums.0, sums.1, self.core.state.l, self.params.mass)))
    }

    fn max_displacement_sq(&self, x: &[f64], y: &[f64], gamma_total: f64) -> f64 {
        max_displacement_sq(&self.core.nl, x, y, gamma_total)
    }

    /// Pass 1: rates at the start, the predicted state; returns the start's sums and the
    /// largest distance a particle moves in the step, dt |v|_max.
    fn predict<const OBS: bool>(&mut self) -> ((Sums, DisSums), f64) {
        let (dt, gdot, m) = (self.params.dt, self.params.gdot, self.params.mass);
        let s = &self.core.state;
        let (g, p, nl) = (s.geometry(), s.particles(), &self.core.nl);
        let (ux, uy) = (&s.ux, &s.uy);
        let parts: Vec<((Sums, DisSums), f64)> = self
            .xp
            .par_chunks_mut(CHUNK)
            .zip(self.yp.par_chunks_mut(CHUNK))
            .zip(self.uxp.par_chunks_mut(CHUNK).zip(self.uyp.par_chunks_mut(CHUNK)))
            .zip(
                self.vx
                    .par_chunks_mut(CHUNK)
                    .zip(self.vy.par_chunks_mut(CHUNK))
                    .zip(self.ax.par_chunks_mut(CHUNK).zip(self.ay.par_chunks_mut(CHUNK))),
            )
            .enumerate()
            .map(|(c, (((xp, yp), (uxp, uyp)), ((vx, vy), (ax, ay))))| {
                let (mut fx, mut fy) = ([0.0; CHUNK], [0.0; CHUNK]);
                let len = xp.len();
                let sums = chunk_total::<OBS>(c, &g, &p, ux, uy, gdot, nl, &mut fx[..len], &mut fy[..len]);
                let mut fastest: f64 = 0.0;
                for k in 0..len {
                    let i = c * CHUNK + k;
                    vx[k] = ux[i] + gdot * p.y[i];
                    vy[k] = uy[i];
                    ax[k] = fx[k] / m - gdot * uy[i];
                    ay[k] = fy[k] / m;
                    xp[k] = p.x[i] + dt * vx[k];
                    yp[k] = p.y[i] + dt * vy[k];
                    uxp[k] = ux[i] + dt * ax[k];
                    uyp[k] = uy[i] + dt * ay[k];
                    // The non-affine motion; the affine part is the list's budget in strain.
                    fastest = fastest.max(uxp[k].abs().max(ux[i].abs()) + uyp[k].abs().max(uy[i].abs()));
                }
                (sums, dt * fastest)
            })
            .collect();
        let mut fastest: f64 = 0.0;
        let mut sums = (Sums::default(), DisSums::default());
        for ((el, dis), f) in parts {
            sums = (sums.0.plus(el), sums.1.plus(dis));
            fastest = fastest.max(f);
        }
        if self.params.compensated {
            self.predict_low_parts();
        }
        (sums, fastest)
    }

    /// The predicted positions again with their low parts: r_p = r + dt v with the
    /// rounding of the sum carried (`two_sum`), as RD's predictor does.
    fn predict_low_parts(&mut self) {
        let dt = self.params.dt;
        let s = &self.core.state;
        let carry = |r: &mut [f64], lo: &mut [f64], at: &[f64], at_lo: &[f64], v: &[f64]| {
            r.par_iter_mut()
                .zip(lo.par_iter_mut())
                .enumerate()
                .for_each(|(i, (r, lo))| (*r, *lo) = two_sum(at[i], dt * v[i] + at_lo[i]));
        };
        carry(&mut self.xp, &mut self.lo_xp, &s.x, &s.lo_x, &self.vx);
        carry(&mut self.yp, &mut self.lo_yp, &s.y, &s.lo_y, &self.vy);
    }

    /// Pass 2: rates at the predicted state, then r += dt/2 (v0 + v_p), u += dt/2 (a0 + a_p)
    /// (with the rounding of r's update carried in its low parts when compensated).
    fn correct(&mut self, gamma_p: f64) {
        let (half, gdot, m) = (0.5 * self.params.dt, self.params.gdot, self.params.mass);
        let State {
            l,
            x,
            y,
            radius,
            id,
            ux,
            uy,
            lo_x,
            lo_y,
            ..
        } = &mut self.core.state;
        let g = LeesEdwards::new(*l, gamma_p);
        // Empty low parts for plain positions (Core::new dropped any).
        let p = Particles {
            x: &self.xp,
            y: &self.yp,
            radius,
            id,
            lo_x: &self.lo_xp,
            lo_y: &self.lo_yp,
        };
        let (uxp, uyp, nl) = (&self.uxp, &self.uyp, &self.core.nl);
        let (vx, vy, ax, ay) = (&self.vx, &self.vy, &self.ax, &self.ay);
        let chunk = |c: usize,
                     x: &mut [f64],
                     y: &mut [f64],
                     ux: &mut [f64],
                     uy: &mut [f64],
                     lo: Option<(&mut [f64], &mut [f64])>| {
            let (mut fx, mut fy) = ([0.0; CHUNK], [0.0; CHUNK]);
            let len = x.len();
            chunk_total::<false>(c, &g, &p, uxp, uyp, gdot, nl, &mut fx[..len], &mut fy[..len]);
            let mut lo = lo;
            for k in 0..len {
                let i = c * CHUNK + k;
                let dx = half * (vx[i] + (uxp[i] + gdot * p.y[i]));
                let dy = half * (vy[i] + uyp[i]);
                match &mut lo {
                    Some((lo_x, lo_y)) => {
                        (x[k], lo_x[k]) = two_sum(x[k], dx + lo_x[k]);
                        (y[k], lo_y[k]) = two_sum(y[k], dy + lo_y[k]);
                    }
                    None => {
                        x[k] += dx;
                        y[k] += dy;
                    }
                }
                ux[k] += half * (ax[i] + (fx[k] / m - gdot * uyp[i]));
                uy[k] += half * (ay[i] + fy[k] / m);
            }
        };
        let rows = x
            .par_chunks_mut(CHUNK)
            .zip(y.par_chunks_mut(CHUNK))
            .zip(ux.par_chunks_mut(CHUNK).zip(uy.par_chunks_mut(CHUNK)))
            .enumerate();
        if self.params.compensated {
            rows.zip(lo_x.par_chunks_mut(CHUNK).zip(lo_y.par_chunks_mut(CHUNK)))
                .for_each(|((c, ((x, y), (ux, uy))), (lo_x, lo_y))| chunk(c, x, y, ux, uy, Some((lo_x, lo_y))));
        } else {
            rows.for_each(|(c, ((x, y), (ux, uy)))| chunk(c, x, y, ux, uy, None));
        }
    }
}
