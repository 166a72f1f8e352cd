//! CD's force kernel: the elastic forces plus the dissipative pair forces
//! -k_d sum_j (v_i - v_j) over each disk's contacts, and their sums for the observables.

use super::CdObservables;
use crate::physics::K_D;
use crate::physics::force::{CHUNK, Observables, Particles, Sums, chunk_forces};
use crate::physics::geometry::LeesEdwards;
use crate::physics::neighbor::NeighborList;

/// Per-chunk sums of the dissipative terms over the full list (pairs counted twice).
#[derive(Clone, Copy, Default)]
pub(super) struct DisSums {
    stress_xy: f64,
    virial: f64,
    power: f64,
    kinetic: f64,
}

impl DisSums {
    pub(super) fn plus(self, o: DisSums) -> DisSums {
        DisSums {
            stress_xy: self.stress_xy + o.stress_xy,
            virial: self.virial + o.virial,
            power: self.power + o.power,
            kinetic: self.kinetic + o.kinetic,
        }
    }
}

pub(super) fn observables(el: Sums, dis: DisSums, l: f64, mass: f64) -> CdObservables {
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
        let nbrs = nl.neighbors(i);
        let acc = match (p.fine(), nl.is_interior(i)) {
            (false, true) => particle_dissipation::<OBS, false, false>(g, p, ux, uy, gdot, i, nbrs),
            (false, false) => particle_dissipation::<OBS, true, false>(g, p, ux, uy, gdot, i, nbrs),
            (true, true) => particle_dissipation::<OBS, false, true>(g, p, ux, uy, gdot, i, nbrs),
            (true, false) => particle_dissipation::<OBS, true, true>(g, p, ux, uy, gdot, i, nbrs),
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

/// Squared separations this far from d^2 decide the contact test from the plain
/// positions even when there are low parts: plain and compensated separations differ
/// by a few ulp(L), below 1e-12 for any box jampipe allows.
const FINE_SLACK: f64 = 1e-9;

/// One particle's dissipative force and (with OBS) stress, power and virial terms, over
/// its list. With FINE (low parts) a pair within [`FINE_SLACK`] of contact takes its
/// contact test from both parts, so that it agrees with the elastic force's; the pair's
/// stress and virial terms take the plain separation (they differ from the compensated
/// ones in the last bits, and only the reported p_dis and sigma_dis see them).
/// Branch-free on the plain path: a listed pair out of contact is weighted by exactly 0
/// (a branch on the contact test mispredicts often and costs more than the arithmetic
/// it saves).
#[inline(always)]
fn particle_dissipation<const OBS: bool, const WRAP: bool, const FINE: bool>(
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
        let r2 = dx * dx + dy * dy;
        let mut touching = r2 < d * d;
        // Rare, so the branch predicts well (one taken for every pair would mispredict).
        if FINE && (r2 - d * d).abs() < FINE_SLACK {
            let (fx, fy) = p.separation(g, i, j);
            touching = fx * fx + fy * fy < d * d;
        }
        let w = if touching { K_D } else { 0.0 };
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
pub(super) fn chunk_total<const OBS: bool>(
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

pub(super) fn fold(parts: Vec<(Sums, DisSums)>) -> (Sums, DisSums) {
    parts
        .into_iter()
        .fold((Sums::default(), DisSums::default()), |(a, b), (c, d)| {
            (a.plus(c), b.plus(d))
        })
}
