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

use super::K_D;
use super::force::{CHUNK, Observables, Particles, Sums, chunk_forces};
use super::geometry::LeesEdwards;
use super::integrator::{Core, MAX_STEP_DISPLACEMENT, STABILITY_CHECK_EVERY, STABILITY_MARGIN, max_displacement_sq};
use super::limits;
use super::neighbor::NeighborList;
use super::stability::{cd_max_stable_dt, max_damping, max_stiffness};
use super::state::State;
use crate::{Error, Result, input_err};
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
}

impl Default for CdParams {
    fn default() -> Self {
        CdParams {
            gdot: 0.0,
            dt: limits::DT.default,
            mass: limits::MASS.default,
            skin: limits::SKIN.default,
            stability_check: true,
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

/// Per-chunk sums of the dissipative terms over the full list (pairs counted twice).
#[derive(Clone, Copy, Default)]
struct DisSums {
    stress_xy: f64,
    virial: f64,
    power: f64,
    kinetic: f64,
}

impl DisSums {
    fn plus(self, o: DisSums) -> DisSums {
        DisSums {
            stress_xy: self.stress_xy + o.stress_xy,
            virial: self.virial + o.virial,
            power: self.power + o.power,
            kinetic: self.kinetic + o.kinetic,
        }
    }
}

fn observables(el: Sums, dis: DisSums, l: f64, mass: f64) -> CdObservables {
    let Observables {
        energy,
        pressure,
        shear_stress,
    } = el.observables(l);
    let sigma_dis = -0.5 * dis.stress_xy / (l * l);
    // As the elastic pressure: the full list counts each pair twice.
    let p_dis = 0.5 * dis.virial / (2.0 * l * l);
    CdObservables {
        energy,
        pressure: pressure + p_dis,
        pressure_el: pressure,
        pressure_dis: p_dis,
        shear_stress: shear_stress + sigma_dis,
        shear_stress_el: shear_stress,
        shear_stress_dis: sigma_dis,
        kinetic_energy: 0.5 * mass * dis.kinetic,
        dissipated_power: 0.5 * dis.power,
    }
}

/// Adds the dissipative forces -k_d sum_j (v_i - v_j) over the contacts of the chunk's
/// particles to `fx`, `fy`; with OBS, returns the chunk's dissipative sums.
#[allow(clippy::too_many_arguments)]
fn add_dissipation<const OBS: bool>(
    c: usize,
    g: &LeesEdwards,
    p: &Particles,
    ux: &[f64],
    uy: &[f64],
    gdot: f64,
    nl: &NeighborList,
    fx: &mut [f64],
    fy: &mut [f64],
) -> DisSums {
    let n = p.x.len();
    assert!(
        p.y.len() == n && p.radius.len() == n && ux.len() == n && uy.len() == n && nl.particles() == n,
        "dissipation arrays and neighbour list disagree in length"
    );
    let mut sums = DisSums::default();
    for k in 0..fx.len() {
        let i = c * CHUNK + k;
        let acc = if nl.is_interior(i) {
            particle_dissipation::<OBS, false>(g, p, ux, uy, gdot, i, nl.neighbors(i))
        } else {
            particle_dissipation::<OBS, true>(g, p, ux, uy, gdot, i, nl.neighbors(i))
        };
        fx[k] += acc[0];
        fy[k] += acc[1];
        if OBS {
            sums.stress_xy += acc[2];
            sums.power += acc[3];
            sums.virial += acc[4];
            sums.kinetic += ux[i] * ux[i] + uy[i] * uy[i];
        }
    }
    sums
}

/// One particle's dissipative force and (with OBS) stress, power and virial terms, over
/// its list.
/// Branch-free: a listed pair out of contact is weighted by exactly 0 (a branch on the
/// contact test mispredicts often and costs more than the arithmetic it saves).
#[inline(always)]
fn particle_dissipation<const OBS: bool, const WRAP: bool>(
    g: &LeesEdwards,
    p: &Particles,
    ux: &[f64],
    uy: &[f64],
    gdot: f64,
    i: usize,
    nbrs: &[u32],
) -> [f64; 5] {
    let (xi, yi, ri, uxi, uyi) = (p.x[i], p.y[i], p.radius[i], ux[i], uy[i]);
    let (mut ax, mut ay, mut stress, mut power, mut virial) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &j in nbrs {
        let j = j as usize;
        // SAFETY: add_dissipation checked that every array has the list's length, and a
        // list holds only slot indices below it.
        let (xj, yj, rj, uxj, uyj) = unsafe {
            (
                *p.x.get_unchecked(j),
                *p.y.get_unchecked(j),
                *p.radius.get_unchecked(j),
                *ux.get_unchecked(j),
                *uy.get_unchecked(j),
            )
        };
        let (dx, dy) = if WRAP {
            g.separation(xi, yi, xj, yj)
        } else {
            (xi - xj, yi - yj)
        };
        let d = ri + rj;
        let w = if dx * dx + dy * dy < d * d { K_D } else { 0.0 };
        // v_i - v_j of the image actually touching i.
        let dvx = uxi - uxj + gdot * dy;
        let dvy = uyi - uyj;
        ax -= w * dvx;
        ay -= w * dvy;
        if OBS {
            stress -= w * dvx * dy;
            power += w * (dvx * dvx + dvy * dvy);
            // r_ij . f^dis_ij with f^dis_ij = -w (v_i - v_j).
            virial -= w * (dvx * dx + dvy * dy);
        }
    }
    [ax, ay, stress, power, virial]
}

/// Elastic plus dissipative forces on chunk `c`, into chunk-local buffers.
#[allow(clippy::too_many_arguments)]
fn chunk_total<const OBS: bool>(
    c: usize,
    g: &LeesEdwards,
    p: &Particles,
    ux: &[f64],
    uy: &[f64],
    gdot: f64,
    nl: &NeighborList,
    fx: &mut [f64],
    fy: &mut [f64],
) -> (Sums, DisSums) {
    let el = chunk_forces::<OBS>(c, g, p, nl, fx, fy);
    let dis = add_dissipation::<OBS>(c, g, p, ux, uy, gdot, nl, fx, fy);
    (el, dis)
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
    /// The predictor's state.
    xp: Vec<f64>,
    yp: Vec<f64>,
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
        Ok(Cd {
            core: Core::new(state, params.skin, false),
            params,
            vx: z(),
            vy: z(),
            ax: z(),
            ay: z(),
            xp: z(),
            yp: z(),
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
        (sums, fastest)
    }

    /// Pass 2: rates at the predicted state, then r += dt/2 (v0 + v_p), u += dt/2 (a0 + a_p).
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
            ..
        } = &mut self.core.state;
        let g = LeesEdwards::new(*l, gamma_p);
        // CD keeps no low parts (Core::new drops any).
        let p = Particles {
            x: &self.xp,
            y: &self.yp,
            radius,
            id,
            lo_x: &[],
            lo_y: &[],
        };
        let (uxp, uyp, nl) = (&self.uxp, &self.uyp, &self.core.nl);
        let (vx, vy, ax, ay) = (&self.vx, &self.vy, &self.ax, &self.ay);
        x.par_chunks_mut(CHUNK)
            .zip(y.par_chunks_mut(CHUNK))
            .zip(ux.par_chunks_mut(CHUNK).zip(uy.par_chunks_mut(CHUNK)))
            .enumerate()
            .for_each(|(c, ((x, y), (ux, uy)))| {
                let (mut fx, mut fy) = ([0.0; CHUNK], [0.0; CHUNK]);
                let len = x.len();
                chunk_total::<false>(c, &g, &p, uxp, uyp, gdot, nl, &mut fx[..len], &mut fy[..len]);
                for k in 0..len {
                    let i = c * CHUNK + k;
                    x[k] += half * (vx[i] + (uxp[i] + gdot * p.y[i]));
                    y[k] += half * (vy[i] + uyp[i]);
                    ux[k] += half * (ax[i] + (fx[k] / m - gdot * uyp[i]));
                    uy[k] += half * (ay[i] + fy[k] / m);
                }
            });
    }
}

fn fold(parts: Vec<(Sums, DisSums)>) -> (Sums, DisSums) {
    parts
        .into_iter()
        .fold((Sums::default(), DisSums::default()), |(a, b), (c, d)| {
            (a.plus(c), b.plus(d))
        })
}
