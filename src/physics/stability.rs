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

/// (A v)_i = sum over the contacts j of i of `pair`(separation, d, v_i - v_j): a
/// symmetric operator built from pair blocks, applied over the neighbour list.
#[allow(clippy::too_many_arguments)]
fn contact_operator(
    g: &LeesEdwards,
    p: &Particles,
    nl: &NeighborList,
    vx: &[f64],
    vy: &[f64],
    hx: &mut [f64],
    hy: &mut [f64],
    pair: impl Fn(f64, f64, f64, f64, f64) -> (f64, f64) + Sync,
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
                    if dx * dx + dy * dy < d * d {
                        let (bx, by) = pair(dx, dy, d, vx[i] - vx[j], vy[i] - vy[j]);
                        ax += bx;
                        ay += by;
                    }
                }
                hx[k] = ax;
                hy[k] = ay;
            }
        });
}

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
    contact_operator(g, p, nl, vx, vy, hx, hy, |dx, dy, d, ux, uy| {
        let r2 = dx * dx + dy * dy;
        if r2 == 0.0 {
            return (0.0, 0.0);
        }
        let r = r2.sqrt();
        let (nx, ny) = (dx / r, dy / r);
        let k_n = 1.0 / (d * d);
        let k_t = -(1.0 - r / d) / (d * r);
        let along = nx * ux + ny * uy;
        (k_t * ux + (k_n - k_t) * along * nx, k_t * uy + (k_n - k_t) * along * ny)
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

/// Estimate of the largest eigenvalue of the Hessian at positions `p` (0 without contacts),
/// with the number of Hessian-vector products it took (each costs about a force evaluation).
pub fn max_stiffness(g: &LeesEdwards, p: &Particles, nl: &NeighborList) -> (f64, u64) {
    let weight = local_stiffness(g, p, nl);
    lanczos_max(&weight, |vx, vy, hx, hy| hessian_times(g, p, nl, vx, vy, hx, hy))
}

/// (L v)_i = sum over contacts j of (v_i - v_j): the contact Laplacian, which is k_d / m
/// times the rate matrix of CD's contact damping.
fn laplacian_times(
    g: &LeesEdwards,
    p: &Particles,
    nl: &NeighborList,
    vx: &[f64],
    vy: &[f64],
    hx: &mut [f64],
    hy: &mut [f64],
) {
    contact_operator(g, p, nl, vx, vy, hx, hy, |_, _, _, ux, uy| (ux, uy));
}

/// Estimate of the largest eigenvalue of the contact Laplacian (0 without contacts): the
/// fastest damping rate of CD is k_d / m times it, up to 2 k_d (contacts of the most
/// crowded particle) / m; with the number of operator products it took.
pub fn max_damping(g: &LeesEdwards, p: &Particles, nl: &NeighborList) -> (f64, u64) {
    let weight = local_stiffness(g, p, nl);
    lanczos_max(&weight, |vx, vy, hx, hy| laplacian_times(g, p, nl, vx, vy, hx, hy))
}

/// The largest eigenvalue of a symmetric operator on 2N-vectors by Lanczos, from a random
/// start weighted by `weight` (where the stiff modes live); with the number of products.
fn lanczos_max(weight: &[f64], op: impl Fn(&[f64], &[f64], &mut [f64], &mut [f64])) -> (f64, u64) {
    let n = weight.len();
    // The stiffest modes are localized on the most strongly connected particles; a start
    // vector weighted towards them (local stiffness to the 4th power) overlaps those modes
    // well even among 10^5 particles, where a uniform random start needs hundreds of
    // steps to find them.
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
        return (0.0, 0);
    }
    qx.iter_mut().chain(qy.iter_mut()).for_each(|v| *v /= norm);
    let (mut px, mut py) = (vec![0.0; n], vec![0.0; n]);
    let (mut wx, mut wy) = (vec![0.0; n], vec![0.0; n]);
    let (mut alpha, mut beta) = (Vec::new(), Vec::new());
    let mut b_prev = 0.0;
    let mut history = Vec::new();
    let mut products = 0;
    for step in 0..LANCZOS_MAX_STEPS.min(2 * n) {
        op(&qx, &qy, &mut wx, &mut wy);
        products += 1;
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
    (max_eigenvalue(&alpha, &beta).max(0.0), products)
}

/// Heun's amplification of a mode with exponent z = h s: 1 + z + z^2 / 2.
fn heun_gain(re: f64, im: f64) -> f64 {
    // (1 + z + z^2/2) for z = re + i im.
    let (r2, i2) = (re * re - im * im, 2.0 * re * im);
    let (a, b) = (1.0 + re + 0.5 * r2, im + 0.5 * i2);
    (a * a + b * b).sqrt()
}

/// Largest stable Heun step for one damped mode m s^2 + c s + k = 0.
fn mode_limit(k: f64, c: f64, mass: f64) -> f64 {
    let (gamma, omega2) = (c / mass, k / mass);
    if gamma <= 0.0 && omega2 <= 0.0 {
        return f64::INFINITY;
    }
    let disc = gamma * gamma - 4.0 * omega2;
    let roots = if disc >= 0.0 {
        [(-0.5 * (gamma + disc.sqrt()), 0.0), (-0.5 * (gamma - disc.sqrt()), 0.0)]
    } else {
        [
            (-0.5 * gamma, 0.5 * (-disc).sqrt()),
            (-0.5 * gamma, -0.5 * (-disc).sqrt()),
        ]
    };
    let stable = |h: f64| roots.iter().all(|&(re, im)| heun_gain(h * re, h * im) <= 1.0 + 1e-12);
    // Bisection from a bracket: h = 0 is stable, a large h is not.
    let (mut lo, mut hi) = (0.0, 1.0);
    while stable(hi) && hi < 1e6 {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if stable(mid) { lo = mid } else { hi = mid }
    }
    lo
}

/// Largest stable Heun step for CD, m d2r/dt2 = -H dr - k_d L dr/dt near a state.
///
/// Every eigenvalue s of the linearised CD obeys m s^2 + k_d l s + h = 0 with l and h the
/// Rayleigh quotients of the contact Laplacian L and the Hessian H on its eigenvector, so
/// 0 <= l <= `damping` (lambda_max of L) and h <= `stiffness` (lambda_max of H). Per
/// contact H's normal part is (1/d^2) (n . dv)^2 and its tangential part is negative, so
/// also h <= rho l with rho = max 1/d^2 over the contacts. The limit returned is the
/// smallest Heun limit over that region (scanned on a grid): a bound that holds for
/// every mode, heavy or light.
pub fn cd_max_stable_dt(stiffness: f64, damping: f64, rho: f64, mass: f64, k_d: f64) -> f64 {
    if damping <= 0.0 {
        return if stiffness > 0.0 { 0.0 } else { f64::INFINITY };
    }
    let mut limit = f64::INFINITY;
    for a in 0..=120 {
        // l from damping * 1e-4 to damping, log-spaced.
        let l = damping * 10f64.powf(-4.0 + 4.0 * a as f64 / 120.0);
        let h_max = stiffness.min(rho * l).max(0.0);
        for b in 0..=16 {
            let h = h_max * b as f64 / 16.0;
            limit = limit.min(mode_limit(h, k_d * l, mass));
        }
    }
    limit
}

#[cfg(test)]
mod cd_tests {
    use super::*;

    #[test]
    fn heun_limits_of_pure_damping_and_pure_oscillation() {
        // A purely damped mode of rate g is stable for h g <= 2.
        assert!((mode_limit(0.0, 10.0, 1.0) - 0.2).abs() < 1e-9);
        // Heavy damping: the fast root is -gamma + omega^2 / gamma + ..., here -9.899.
        let dt = mode_limit(1.0, 10.0, 1.0);
        assert!((dt - 2.0 / (0.5 * (10.0 + 96f64.sqrt()))).abs() < 1e-9, "{dt}");
        // An undamped oscillator is never stable under Heun (|1 + i w h - w^2 h^2/2| > 1):
        // any damping makes a finite limit.
        assert!(mode_limit(4.0, 1e-9, 1.0) < 1e-3);
        // The bound over all modes is below the single stiffest-and-most-damped mode, and
        // equals the pure damping limit for light particles.
        let all = cd_max_stable_dt(5.0, 10.0, 1.0, 1.0, 1.0);
        assert!(all <= mode_limit(5.0, 10.0, 1.0) && (all - 0.2).abs() < 0.01, "{all}");
        // Without damping nothing is stable.
        assert_eq!(cd_max_stable_dt(1.0, 0.0, 1.0, 1.0, 1.0), 0.0);
    }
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
