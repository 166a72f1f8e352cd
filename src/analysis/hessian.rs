//! The elastic energy of a contact network near a configuration: its forces, its Hessian
//! (stiffness and stress terms), the Hessian's lowest eigenvalue with the two translations
//! projected out, and the Newton step to force balance by conjugate gradients.
//!
//! Per contact V(r) = (1 - r/d)^2 / 2 (eps = 1), and the pair block of the Hessian is
//! K = V'' n n^T + (V'/r)(1 - n n^T), V'' = 1/d^2, V' = -(1 - r/d)/d. The second (stress)
//! term is negative for compressed contacts: it is what makes a compressed network with
//! enough contacts a saddle rather than a minimum. Vectors hold (x, y) per particle,
//! interleaved. No simulation, no I/O.

use crate::numeric::lanczos::{self, Lowest, dot};
use nalgebra::{DMatrix, SymmetricEigen};
use rand_pcg::Pcg64;
use rand_pcg::rand_core::{Rng, SeedableRng};
use rayon::prelude::*;

/// One contact: particles i and j, the unit vector n from j to i, the contact distance d
/// and the overlap 1 - r/d (> 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bond {
    pub i: u32,
    pub j: u32,
    pub nx: f64,
    pub ny: f64,
    pub d: f64,
    pub overlap: f64,
}

/// Most operator products of one lowest-eigenvalue estimate up to n = 97 657, and the
/// least above (see [`lanczos_max`]).
pub const LANCZOS_MAX: usize = 20_000;

/// Most operator products of one lowest-eigenvalue estimate on `n` particles. A stable
/// packing's lowest mode is a long-wavelength phonon, lambda_min ~ G / L^2, and Lanczos
/// needs about sqrt(lambda_max / lambda_min) ~ L ~ sqrt(n) products: measured on a stable
/// packing at phi = 0.86 (p = 5e-3), 1461 at n = 4096 and 13659 at n = 2^20 (13 sqrt(n)).
/// Closer to phi_J the shear modulus G falls, so the cap grows as 64 sqrt(n) above the
/// fixed 20 000 (reached at n = 97 657): a jammed state is not left unresolved for want
/// of products.
pub fn lanczos_max(n: usize) -> usize {
    LANCZOS_MAX.max((64.0 * (n as f64).sqrt()) as usize)
}

/// The lowest eigenvalue is known when an eigenvalue lies within this share of it.
pub const LANCZOS_REL_TOL: f64 = 1e-2;
/// Eigenvalues within this share of the largest are round-off of zero: neither a
/// negative mode nor a stable one.
pub const ZERO_TOL: f64 = 1e-10;

/// A network of `n` particles and its bonds (particle indices below n).
pub struct Network<'a> {
    n: usize,
    bonds: &'a [Bond],
    /// Each particle's bonds (CSR: `first[p]..first[p + 1]` into `incident`), so that
    /// H v is gathered per particle: parallel, and the same bits on any thread count.
    first: Vec<usize>,
    incident: Vec<u32>,
}

/// Particles per parallel task of the Hessian product.
const CHUNK: usize = 1024;

/// What a conjugate-gradient solve of H x = b found.
#[derive(Clone, Debug, PartialEq)]
pub enum Solve {
    Solved {
        x: Vec<f64>,
        products: usize,
    },
    /// A search direction p with p^T H p <= 0: H is not positive on the space off the
    /// translations, and `curvature` = p^T H p / p^T p bounds its lowest eigenvalue above.
    NegativeCurvature {
        curvature: f64,
        products: usize,
    },
    NotConverged {
        products: usize,
    },
}

impl<'a> Network<'a> {
    pub fn new(n: usize, bonds: &'a [Bond]) -> Network<'a> {
        let mut first = vec![0usize; n + 1];
        for b in bonds {
            first[b.i as usize + 1] += 1;
            first[b.j as usize + 1] += 1;
        }
        for p in 0..n {
            first[p + 1] += first[p];
        }
        let mut fill = first.clone();
        let mut incident = vec![0u32; 2 * bonds.len()];
        for (k, b) in bonds.iter().enumerate() {
            for p in [b.i as usize, b.j as usize] {
                incident[fill[p]] = k as u32;
                fill[p] += 1;
            }
        }
        Network {
            n,
            bonds,
            first,
            incident,
        }
    }

    /// The contact forces summed per particle: F = -grad E.
    pub fn forces(&self) -> Vec<f64> {
        let mut f = vec![0.0; 2 * self.n];
        for b in self.bonds {
            let k = b.overlap / b.d;
            let (i, j) = (2 * b.i as usize, 2 * b.j as usize);
            f[i] += k * b.nx;
            f[i + 1] += k * b.ny;
            f[j] -= k * b.nx;
            f[j + 1] -= k * b.ny;
        }
        f
    }

    /// The mean magnitude of a contact force, overlap / d (0 without bonds).
    pub fn mean_contact_force(&self) -> f64 {
        let sum: f64 = self.bonds.iter().map(|b| b.overlap / b.d).sum();
        sum / self.bonds.len().max(1) as f64
    }

    /// The pair block K of a bond as (k_nn, k_t): K = k_t 1 + (k_nn - k_t) n n^T.
    fn block(b: &Bond) -> (f64, f64) {
        let r = b.d * (1.0 - b.overlap);
        (1.0 / (b.d * b.d), -b.overlap / (b.d * r))
    }

    /// out = H v: for each particle p, the sum over its bonds to q of K (v_p - v_q).
    pub fn apply(&self, v: &[f64], out: &mut [f64]) {
        out.par_chunks_mut(2 * CHUNK).enumerate().for_each(|(c, out)| {
            for (k, o) in out.chunks_mut(2).enumerate() {
                let p = c * CHUNK + k;
                let (mut hx, mut hy) = (0.0, 0.0);
                for &b in &self.incident[self.first[p]..self.first[p + 1]] {
                    let b = &self.bonds[b as usize];
                    let q = if b.i as usize == p { b.j } else { b.i } as usize;
                    let (k_n, k_t) = Self::block(b);
                    let (ux, uy) = (v[2 * p] - v[2 * q], v[2 * p + 1] - v[2 * q + 1]);
                    let along = (k_n - k_t) * (b.nx * ux + b.ny * uy);
                    hx += k_t * ux + along * b.nx;
                    hy += k_t * uy + along * b.ny;
                }
                (o[0], o[1]) = (hx, hy);
            }
        });
    }

    /// H as a dense matrix (for small networks and tests).
    pub fn dense(&self) -> DMatrix<f64> {
        let m = 2 * self.n;
        let mut h = DMatrix::zeros(m, m);
        for b in self.bonds {
            let (k_n, k_t) = Self::block(b);
            let n = [b.nx, b.ny];
            let (i, j) = (2 * b.i as usize, 2 * b.j as usize);
            for a in 0..2 {
                for c in 0..2 {
                    let k = k_t * f64::from(a == c) + (k_n - k_t) * n[a] * n[c];
                    h[(i + a, i + c)] += k;
                    h[(j + a, j + c)] += k;
                    h[(i + a, j + c)] -= k;
                    h[(j + a, i + c)] -= k;
                }
            }
        }
        h
    }

    /// The eigenvalues of H off the translations, ascending, by a dense solve.
    pub fn dense_spectrum(&self) -> Vec<f64> {
        let mut h = self.dense();
        // Shift the translations above the spectrum (bounded by the largest row sum),
        // then drop the top two.
        let rows = (0..h.nrows()).map(|r| h.row(r).iter().map(|v| v.abs()).sum::<f64>());
        let shift = 2.0 * rows.fold(1.0, f64::max);
        for a in 0..2 {
            let mut t = DMatrix::zeros(2 * self.n, 1);
            for i in 0..self.n {
                t[(2 * i + a, 0)] = 1.0 / (self.n as f64).sqrt();
            }
            h += shift * &t * t.transpose();
        }
        let mut e: Vec<f64> = SymmetricEigen::new(h).eigenvalues.iter().copied().collect();
        e.sort_by(f64::total_cmp);
        e.truncate(e.len().saturating_sub(2));
        e
    }

    /// The lowest eigenvalue of H off the translations, by Lanczos from a fixed
    /// pseudo-random start (so the same network always gives the same bits).
    pub fn lowest(&self) -> Lowest {
        let mut rng = Pcg64::seed_from_u64(0x4e55_1a4e);
        let start: Vec<f64> = (0..2 * self.n)
            .map(|_| (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
            .collect();
        lanczos::lowest(
            |v, out| self.apply(v, out),
            remove_translations,
            start,
            lanczos_max(self.n),
            LANCZOS_REL_TOL,
            ZERO_TOL,
        )
    }

    /// Solves H x = b (b off the translations) by conjugate gradients to |H x - b| <=
    /// `rel_tol` |b|, within `max_products` products.
    pub fn solve(&self, b: &[f64], rel_tol: f64, max_products: usize) -> Solve {
        let m = 2 * self.n;
        let mut x = vec![0.0; m];
        let mut r = b.to_vec();
        remove_translations(&mut r);
        let stop = rel_tol * dot(&r, &r).sqrt();
        let mut p = r.clone();
        let mut hp = vec![0.0; m];
        let mut rr = dot(&r, &r);
        for products in 1..=max_products {
            if rr.sqrt() <= stop {
                return Solve::Solved {
                    x,
                    products: products - 1,
                };
            }
            self.apply(&p, &mut hp);
            remove_translations(&mut hp);
            let php = dot(&p, &hp);
            if !(php > 0.0) {
                return Solve::NegativeCurvature {
                    curvature: php / dot(&p, &p),
                    products,
                };
            }
            let a = rr / php;
            for k in 0..m {
                x[k] += a * p[k];
                r[k] -= a * hp[k];
            }
            let next = dot(&r, &r);
            let beta = next / rr;
            rr = next;
            for k in 0..m {
                p[k] = r[k] + beta * p[k];
            }
        }
        Solve::NotConverged { products: max_products }
    }
}

/// Removes the mean x and the mean y displacement: the two translations, along which the
/// energy of a periodic network does not change.
pub fn remove_translations(v: &mut [f64]) {
    let n = (v.len() / 2).max(1) as f64;
    let (mx, my) = v.chunks(2).fold((0.0, 0.0), |(x, y), c| (x + c[0], y + c[1]));
    for c in v.chunks_mut(2) {
        c[0] -= mx / n;
        c[1] -= my / n;
    }
}

#[cfg(test)]
mod tests;
