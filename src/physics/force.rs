//! Harmonic contact forces, V = (eps/2) (1 - r/d)^2 for r < d = R_i + R_j, eps = 1, and
//! the observables that come with them: total energy E, pressure p and shear stress sigma.
//!
//! Each particle's force is summed over its own (full) neighbour list in list order, and
//! observables are reduced in fixed chunks of particles, so the result is bit-identical for
//! any number of threads.

use super::geometry::LeesEdwards;
use super::neighbor::NeighborList;
use rayon::prelude::*;
use serde::Serialize;

/// Particles per parallel work item; observables are summed per chunk, then over chunks in
/// order. Fixed, never derived from the thread count.
pub const CHUNK: usize = 1024;

/// Borrowed positions (box frame), radii and ids of the particles a force is computed for.
#[derive(Clone, Copy)]
pub struct Particles<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub radius: &'a [f64],
    pub id: &'a [u32],
}

/// Observables of one configuration, as the spec defines them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Observables {
    /// Total elastic energy E = sum over pairs of V.
    pub energy: f64,
    /// p = (1 / 2L^2) sum_{i<j} r_ij . f_ij.
    pub pressure: f64,
    /// sigma = -(1 / L^2) sum_{i<j} f_ij,x y_ij; positive in steady shear with gdot > 0.
    pub shear_stress: f64,
}

/// Per-chunk sums over the full list (each pair counted twice).
#[derive(Clone, Copy, Default)]
struct Sums {
    energy: f64,
    virial: f64,
    stress_xy: f64,
}

impl Sums {
    fn add(self, o: Sums) -> Sums {
        Sums {
            energy: self.energy + o.energy,
            virial: self.virial + o.virial,
            stress_xy: self.stress_xy + o.stress_xy,
        }
    }
}

/// Force on particle i from its listed neighbours, and (if OBS) its share of the sums.
#[inline(always)]
fn particle_force<const OBS: bool>(
    i: usize,
    g: &LeesEdwards,
    p: &Particles,
    nbrs: &[u32],
) -> (f64, f64, Sums) {
    let (xi, yi, ri) = (p.x[i], p.y[i], p.radius[i]);
    let (mut fx, mut fy) = (0.0, 0.0);
    let mut s = Sums::default();
    for &j in nbrs {
        let j = j as usize;
        let (dx, dy) = g.separation(xi, yi, p.x[j], p.y[j]);
        let d = ri + p.radius[j];
        let r2 = dx * dx + dy * dy;
        if r2 < d * d {
            let inv_d = 1.0 / d;
            if r2 > 0.0 {
                let r = r2.sqrt();
                // |f| / r = delta / (d r) with delta = 1 - r/d.
                let coef = (1.0 / r - inv_d) * inv_d;
                fx += coef * dx;
                fy += coef * dy;
                if OBS {
                    let delta = 1.0 - r * inv_d;
                    s.energy += 0.5 * delta * delta;
                    s.virial += coef * r2;
                    s.stress_xy += coef * dx * dy;
                }
            } else {
                // Coincident centres have no direction: push the lower id along +x, the
                // other along -x (antisymmetric, deterministic, finite).
                fx += if p.id[i] < p.id[j] { inv_d } else { -inv_d };
                if OBS {
                    s.energy += 0.5;
                }
            }
        }
    }
    (fx, fy, s)
}

fn chunk_forces<const OBS: bool>(
    c: usize,
    g: &LeesEdwards,
    p: &Particles,
    nl: &NeighborList,
    fx: &mut [f64],
    fy: &mut [f64],
) -> Sums {
    let mut sums = Sums::default();
    for (k, (fxi, fyi)) in fx.iter_mut().zip(fy.iter_mut()).enumerate() {
        let i = c * CHUNK + k;
        let (ax, ay, s) = particle_force::<OBS>(i, g, p, nl.neighbors(i));
        *fxi = ax;
        *fyi = ay;
        if OBS {
            sums = sums.add(s);
        }
    }
    sums
}

/// Forces alone: what the step loop computes on steps that record nothing.
pub fn forces(g: &LeesEdwards, p: &Particles, nl: &NeighborList, fx: &mut [f64], fy: &mut [f64]) {
    fx.par_chunks_mut(CHUNK)
        .zip(fy.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, (fx, fy))| {
            chunk_forces::<false>(c, g, p, nl, fx, fy);
        });
}

/// Forces and the observables E, p, sigma of the same configuration.
pub fn forces_and_observables(
    g: &LeesEdwards,
    p: &Particles,
    nl: &NeighborList,
    fx: &mut [f64],
    fy: &mut [f64],
) -> Observables {
    let partial: Vec<Sums> = fx
        .par_chunks_mut(CHUNK)
        .zip(fy.par_chunks_mut(CHUNK))
        .enumerate()
        .map(|(c, (fx, fy))| chunk_forces::<true>(c, g, p, nl, fx, fy))
        .collect();
    let total = partial.into_iter().fold(Sums::default(), Sums::add);
    let area = g.l * g.l;
    // The full list counts every pair twice.
    Observables {
        energy: 0.5 * total.energy,
        pressure: 0.5 * total.virial / (2.0 * area),
        shear_stress: -0.5 * total.stress_xy / area,
    }
}

/// sum_i |f_i|^2, reduced in fixed chunks (the dissipated power of RD, times k_d).
pub fn sum_sq(fx: &[f64], fy: &[f64]) -> f64 {
    let partial: Vec<f64> = fx
        .par_chunks(CHUNK)
        .zip(fy.par_chunks(CHUNK))
        .map(|(a, b)| a.iter().zip(b).map(|(x, y)| x * x + y * y).sum::<f64>())
        .collect();
    partial.into_iter().sum()
}
