//! Linear stability of Heun's method on the RD equations.
//!
//! Near a configuration, RD is dr/dt = -H dr / k_d with H the Hessian of the energy. Heun
//! multiplies a mode of rate lambda by 1 - h + h^2/2 per step (h = lambda dt), which stays
//! within [-1, 1] only for h <= 2: the largest stable time step is 2 k_d / lambda_max.
//! lambda_max comes from a Lanczos iteration on H (Hessian-vector products over the
//! neighbour list, no matrix stored), whose largest Ritz value approaches lambda_max from
//! below; the caller adds a margin.

use super::force::{CHUNK, Particles};
use super::geometry::LeesEdwards;
use super::neighbor::NeighborList;
use super::state::uniform;
use crate::numeric::tridiagonal::max_eigenvalue;
use rand_pcg::Pcg64;
use rand_pcg::rand_core::SeedableRng;
use rayon::prelude::*;

/// Most Lanczos steps of one estimate.
pub const LANCZOS_MAX_STEPS: usize = 300;
/// The estimate has converged when the top Ritz value moved by less than this (relative)
/// over the last [`CONVERGENCE_WINDOW`] steps.
const CONVERGENCE_TOL: f64 = 1e-4;
const CONVERGENCE_WINDOW: usize = 10;

/// (H v)_i = sum over contacts j of K_ij (v_i - v_j), with the pair block
/// K = V'' n n^T + (V'/r)(1 - n n^T), V'' = 1/d^2, V' = -(1 - r/d)/d.
fn hessian_times(
    g: &LeesEdwards,
    p: &Particles,
    nl: &NeighborList,
    vx: &[f64],
    vy: &[f64],
    hx: &mut [f64],
    hy: &mut [f64],
) {
    hx.par_chunks_mut(CHUNK)
        .zip(hy.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, (hx, hy))| {
            for k in 0..hx.len() {
                let i = c * CHUNK + k;
                let (mut ax, mut ay) = (0.0, 0.0);
                for &j in nl.neighbors(i) {
                    let j = j as usize;
                    let (dx, dy) = g.separation(p.x[i], p.y[i], p.x[j], p.y[j]);
                    let d = p.radius[i] + p.radius[j];
                    let r2 = dx * dx + dy * dy;
                    if r2 >= d * d || r2 == 0.0 {
                        continue;
                    }
                    let r = r2.sqrt();
                    let (nx, ny) = (dx / r, dy / r);
                    let k_n = 1.0 / (d * d);
                    let k_t = -(1.0 - r / d) / (d * r);
                    let (ux, uy) = (vx[i] - vx[j], vy[i] - vy[j]);
                    let along = nx * ux + ny * uy;
                    ax += k_t * ux + (k_n - k_t) * along * nx;
                    ay += k_t * uy + (k_n - k_t) * along * ny;
                }
                hx[k] = ax;
                hy[k] = ay;
            }
        });
}

/// sum over contacts of V'' = 1/d^2, per particle: where the stiff modes live.
fn local_stiffness(g: &LeesEdwards, p: &Particles, nl: &NeighborList) -> Vec<f64> {
    (0..p.x.len())
        .into_par_iter()
        .map(|i| {
            nl.neighbors(i)
                .iter()
                .map(|&j| {
                    let j = j as usize;
                    let (dx, dy) = g.separation(p.x[i], p.y[i], p.x[j], p.y[j]);
                    let d = p.radius[i] + p.radius[j];
                    if dx * dx + dy * dy < d * d { 1.0 / (d * d) } else { 0.0 }
                })
                .sum()
        })
        .collect()
}

/// Dot product of two 2N-vectors, reduced in fixed chunks (deterministic).
fn dot(ax: &[f64], ay: &[f64], bx: &[f64], by: &[f64]) -> f64 {
    let parts: Vec<f64> = (0..ax.len().div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let r = c * CHUNK..((c + 1) * CHUNK).min(ax.len());
            r.map(|i| ax[i] * bx[i] + ay[i] * by[i]).sum::<f64>()
        })
        .collect();
    parts.into_iter().sum()
}

/// Estimate of the largest eigenvalue of the Hessian at positions `p` (0 without contacts).
pub fn max_stiffness(g: &LeesEdwards, p: &Particles, nl: &NeighborList) -> f64 {
    let n = p.x.len();
    // The stiffest modes are localized on the most strongly connected particles; a start
    // vector weighted towards them (local stiffness to the 4th power) overlaps those modes
    // well even among 10^5 particles, where a uniform random start needs hundreds of
    // steps to find them.
    let weight = local_stiffness(g, p, nl);
    let top = weight.iter().cloned().fold(0.0, f64::max).max(1e-300);
    let mut rng = Pcg64::seed_from_u64(0x5eed);
    let mut qx: Vec<f64> = (0..n)
        .map(|i| (uniform(&mut rng) - 0.5) * (weight[i] / top).powi(4))
        .collect();
    let mut qy: Vec<f64> = (0..n)
        .map(|i| (uniform(&mut rng) - 0.5) * (weight[i] / top).powi(4))
        .collect();
    let norm = dot(&qx, &qy, &qx, &qy).sqrt();
    if !(norm > 0.0) {
        return 0.0;
    }
    qx.iter_mut().chain(qy.iter_mut()).for_each(|v| *v /= norm);
    let (mut px, mut py) = (vec![0.0; n], vec![0.0; n]);
    let (mut wx, mut wy) = (vec![0.0; n], vec![0.0; n]);
    let (mut alpha, mut beta) = (Vec::new(), Vec::new());
    let mut b_prev = 0.0;
    let mut history = Vec::new();
    for step in 0..LANCZOS_MAX_STEPS.min(2 * n) {
        hessian_times(g, p, nl, &qx, &qy, &mut wx, &mut wy);
        let a = dot(&wx, &wy, &qx, &qy);
        for i in 0..n {
            wx[i] -= a * qx[i] + b_prev * px[i];
            wy[i] -= a * qy[i] + b_prev * py[i];
        }
        alpha.push(a);
        let b = dot(&wx, &wy, &wx, &wy).sqrt();
        if !(b > 1e-12 * a.abs().max(1e-300)) {
            break;
        }
        beta.push(b);
        std::mem::swap(&mut px, &mut qx);
        std::mem::swap(&mut py, &mut qy);
        for i in 0..n {
            qx[i] = wx[i] / b;
            qy[i] = wy[i] / b;
        }
        b_prev = b;
        if (step + 1) % CONVERGENCE_WINDOW == 0 {
            let top = max_eigenvalue(&alpha, &beta[..alpha.len() - 1]);
            let settled = history
                .last()
                .is_some_and(|&last: &f64| (top - last).abs() <= CONVERGENCE_TOL * top.abs());
            history.push(top);
            if settled {
                break;
            }
        }
    }
    beta.truncate(alpha.len().saturating_sub(1));
    max_eigenvalue(&alpha, &beta).max(0.0)
}

#[cfg(test)]
mod hessian_tests {
    use super::*;
    use crate::physics::State;
    use crate::physics::measure::forces_and_observables_of;

    #[test]
    fn hessian_product_is_minus_the_force_derivative() {
        let s = State::random(200, 0.86, 5).unwrap();
        let g = s.geometry();
        let mut nl = NeighborList::new(0.3);
        nl.build(&g, &s.x, &s.y, &s.radius, 0.0);
        let p = s.particles();
        let mut rng = Pcg64::seed_from_u64(9);
        let vx: Vec<f64> = (0..s.n()).map(|_| uniform(&mut rng) - 0.5).collect();
        let vy: Vec<f64> = (0..s.n()).map(|_| uniform(&mut rng) - 0.5).collect();
        let (mut hx, mut hy) = (vec![0.0; s.n()], vec![0.0; s.n()]);
        hessian_times(&g, &p, &nl, &vx, &vy, &mut hx, &mut hy);
        let eps = 1e-7;
        let moved = |sign: f64| {
            let mut t = s.clone();
            for i in 0..t.n() {
                t.x[i] += sign * eps * vx[i];
                t.y[i] += sign * eps * vy[i];
            }
            forces_and_observables_of(&t)
        };
        let ((fxp, fyp, _), (fxm, fym, _)) = (moved(1.0), moved(-1.0));
        let mut worst: f64 = 0.0;
        for i in 0..s.n() {
            let fdx = -(fxp[i] - fxm[i]) / (2.0 * eps);
            let fdy = -(fyp[i] - fym[i]) / (2.0 * eps);
            worst = worst.max((fdx - hx[i]).abs()).max((fdy - hy[i]).abs());
        }
        assert!(worst < 1e-6, "largest |Hv + dF/de| = {worst:e}");
    }
}
