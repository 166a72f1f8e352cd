//! The slowest relaxation rate of a fixed contact network.
//!
//! With the contacts fixed, RD overlaps obey d(delta)/dt = -(eps/k_d) M delta with
//! M = D S S^T D: S the contacts-by-coordinates compatibility matrix (row c: +n_c on
//! particle i, -n_c on j), D = diag(1/d_c). The slowest rate is lambda_min of M and
//! predicts tau_1 = 1 / lambda_min. Small networks use a dense nalgebra eigen-solve; larger
//! ones a Lanczos iteration on M (matrix-free, no reorthogonalisation: its extreme Ritz
//! value converges regardless), checked by the Ritz residual.

use crate::numeric::tridiagonal;
use nalgebra::{DMatrix, SymmetricEigen};

/// One contact: particles i and j, the unit vector n from j to i, the contact distance d.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub i: u32,
    pub j: u32,
    pub nx: f64,
    pub ny: f64,
    pub d: f64,
}

/// Networks up to this many contacts are solved densely.
pub const DENSE_MAX: usize = 400;
/// Most Lanczos steps.
const LANCZOS_MAX: usize = 60_000;
/// Converged when the Ritz residual is below this fraction of the Ritz value: then an
/// eigenvalue lies within that fraction of it.
const RESIDUAL_TOL: f64 = 1e-4;

/// The slowest mode of a network.
#[derive(Clone, Debug, PartialEq)]
pub struct SlowestMode {
    /// lambda_min of M (eps = k_d = 1), per tau_0.
    pub lambda: f64,
    /// The unit eigenvector (one entry per contact), oriented to a positive sum.
    pub vector: Vec<f64>,
    /// Lanczos steps taken (0 for the dense solve).
    pub iterations: usize,
}

/// The operator M on a network of `n` particles.
pub struct Network<'a> {
    n: usize,
    contacts: &'a [Contact],
}

impl<'a> Network<'a> {
    pub fn new(n: usize, contacts: &'a [Contact]) -> Network<'a> {
        Network { n, contacts }
    }

    /// out = D S S^T D x; `work` holds 2n per-particle values.
    pub fn apply(&self, x: &[f64], out: &mut [f64], work: &mut Vec<f64>) {
        work.clear();
        work.resize(2 * self.n, 0.0);
        for (c, k) in self.contacts.iter().zip(x) {
            let y = k / c.d;
            let (i, j) = (2 * c.i as usize, 2 * c.j as usize);
            work[i] += y * c.nx;
            work[i + 1] += y * c.ny;
            work[j] -= y * c.nx;
            work[j + 1] -= y * c.ny;
        }
        for (c, o) in self.contacts.iter().zip(out.iter_mut()) {
            let (i, j) = (2 * c.i as usize, 2 * c.j as usize);
            *o = (c.nx * (work[i] - work[j]) + c.ny * (work[i + 1] - work[j + 1])) / c.d;
        }
    }

    /// M as a dense matrix (for small networks and tests).
    pub fn dense(&self) -> DMatrix<f64> {
        let m = self.contacts.len();
        let mut by_particle: Vec<Vec<(usize, f64)>> = vec![Vec::new(); self.n];
        for (k, c) in self.contacts.iter().enumerate() {
            by_particle[c.i as usize].push((k, 1.0));
            by_particle[c.j as usize].push((k, -1.0));
        }
        let mut a = DMatrix::zeros(m, m);
        for list in &by_particle {
            for &(p, sp) in list {
                for &(q, sq) in list {
                    let (cp, cq) = (&self.contacts[p], &self.contacts[q]);
                    a[(p, q)] += sp * sq * (cp.nx * cq.nx + cp.ny * cq.ny) / (cp.d * cq.d);
                }
            }
        }
        a
    }

    /// The slowest mode, or None for a network without contacts or whose iteration did
    /// not converge.
    pub fn slowest_mode(&self) -> Option<SlowestMode> {
        match self.contacts.len() {
            0 => None,
            m if m <= DENSE_MAX => Some(self.dense_slowest()),
            _ => self.lanczos_slowest(),
        }
    }

    fn dense_slowest(&self) -> SlowestMode {
        let eig = SymmetricEigen::new(self.dense());
        let k = (0..eig.eigenvalues.len())
            .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
            .expect("non-empty");
        SlowestMode {
            lambda: eig.eigenvalues[k],
            vector: oriented(eig.eigenvectors.column(k).iter().copied().collect()),
            iterations: 0,
        }
    }

    /// Lanczos from the uniform vector; the Ritz vector is rebuilt by a second pass.
    fn lanczos_slowest(&self) -> Option<SlowestMode> {
        let m = self.contacts.len();
        let start = vec![1.0 / (m as f64).sqrt(); m];
        let (mut alpha, mut beta) = (Vec::new(), Vec::new());
        let mut converged = None;
        let mut next_check = 25;
        self.lanczos(&start, LANCZOS_MAX, |a, next_beta| {
            alpha.push(a);
            let k = alpha.len();
            // Checks grow apart geometrically: each costs O(k) bisection steps.
            if k == next_check || next_beta == 0.0 {
                next_check += (k / 10).max(25);
                let theta = tridiagonal::eigenvalue(&alpha, &beta, 0);
                let s = tridiagonal::eigenvector(&alpha, &beta, theta);
                let residual = (next_beta * s[k - 1]).abs();
                if next_beta == 0.0 || (theta > 0.0 && residual <= RESIDUAL_TOL * theta) {
                    converged = Some((theta, s));
                    return false;
                }
            }
            beta.push(next_beta);
            true
        });
        let (lambda, s) = converged?;
        // Second pass: x = sum_k s_k q_k.
        let mut vector = vec![0.0; m];
        let mut k = 0;
        self.lanczos_vectors(&start, s.len(), |q| {
            for (v, qi) in vector.iter_mut().zip(q) {
                *v += s[k] * qi;
            }
            k += 1;
        });
        let norm = vector.iter().map(|v| v * v).sum::<f64>().sqrt();
        vector.iter_mut().for_each(|v| *v /= norm);
        Some(SlowestMode {
            lambda,
            vector: oriented(vector),
            iterations: s.len(),
        })
    }

    /// The Lanczos recurrence from `start` (unit): calls `step(alpha_k, beta_k+1)` after
    /// each step until it returns false or `max` steps are done.
    fn lanczos(&self, start: &[f64], max: usize, mut step: impl FnMut(f64, f64) -> bool) {
        let m = start.len();
        let (mut q, mut q_prev) = (start.to_vec(), vec![0.0; m]);
        let (mut w, mut work) = (vec![0.0; m], Vec::new());
        let mut beta = 0.0;
        for _ in 0..max {
            self.apply(&q, &mut w, &mut work);
            let alpha = dot(&w, &q);
            for k in 0..m {
                w[k] -= alpha * q[k] + beta * q_prev[k];
            }
            beta = dot(&w, &w).sqrt();
            if !step(alpha, beta) || beta == 0.0 {
                return;
            }
            std::mem::swap(&mut q_prev, &mut q);
            for k in 0..m {
                q[k] = w[k] / beta;
            }
        }
    }

    /// Replays the recurrence, handing each Lanczos vector q_k to `each`.
    fn lanczos_vectors(&self, start: &[f64], count: usize, mut each: impl FnMut(&[f64])) {
        let m = start.len();
        let (mut q, mut q_prev) = (start.to_vec(), vec![0.0; m]);
        let (mut w, mut work) = (vec![0.0; m], Vec::new());
        let mut beta = 0.0;
        for k in 0..count {
            each(&q);
            if k + 1 == count {
                return;
            }
            self.apply(&q, &mut w, &mut work);
            let alpha = dot(&w, &q);
            for i in 0..m {
                w[i] -= alpha * q[i] + beta * q_prev[i];
            }
            beta = dot(&w, &w).sqrt();
            std::mem::swap(&mut q_prev, &mut q);
            for i in 0..m {
                q[i] = w[i] / beta;
            }
        }
    }
}

/// The contact graph's connected components (contacts sharing a particle are connected):
/// M is block-diagonal over them, so each relaxes on its own.
pub fn components(n: usize, contacts: &[Contact]) -> Vec<Vec<usize>> {
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for c in contacts {
        let (a, b) = (root(&mut parent, c.i as usize), root(&mut parent, c.j as usize));
        if a != b {
            parent[a.max(b)] = a.min(b);
        }
    }
    let mut index_of_root = vec![usize::MAX; n];
    let mut out: Vec<Vec<usize>> = Vec::new();
    for (k, c) in contacts.iter().enumerate() {
        let r = root(&mut parent, c.i as usize);
        if index_of_root[r] == usize::MAX {
            index_of_root[r] = out.len();
            out.push(Vec::new());
        }
        out[index_of_root[r]].push(k);
    }
    out
}

/// The slowest mode of each connected component, with the component's contact indices
/// (into `contacts`), in order of first appearance. None when a component's iteration
/// does not converge.
pub fn slowest_by_component(n: usize, contacts: &[Contact]) -> Option<Vec<(Vec<usize>, SlowestMode)>> {
    let mut out = Vec::new();
    for members in components(n, contacts) {
        // Renumber the component's particles densely.
        let mut local = std::collections::HashMap::new();
        let sub: Vec<Contact> = members
            .iter()
            .map(|&k| {
                let c = contacts[k];
                let mut id = |p: u32| {
                    let next = local.len() as u32;
                    *local.entry(p).or_insert(next)
                };
                let (i, j) = (id(c.i), id(c.j));
                Contact { i, j, ..c }
            })
            .collect();
        let mode = Network::new(local.len(), &sub).slowest_mode()?;
        out.push((members, mode));
    }
    Some(out)
}

/// lambda_min of the whole network: the smallest over its components (None without
/// contacts, or when an iteration does not converge).
pub fn lambda_min(n: usize, contacts: &[Contact]) -> Option<f64> {
    slowest_by_component(n, contacts)?
        .iter()
        .map(|(_, m)| m.lambda)
        .min_by(f64::total_cmp)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Flips a vector so that its entries sum to a non-negative number.
fn oriented(mut v: Vec<f64>) -> Vec<f64> {
    if v.iter().sum::<f64>() < 0.0 {
        v.iter_mut().for_each(|x| *x = -*x);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ring of `n` particles on a circle, each touching its two neighbours: a network
    /// whose M is circulant with known spectrum.
    fn ring(n: usize) -> Vec<Contact> {
        (0..n)
            .map(|k| {
                let a = std::f64::consts::TAU * (k as f64 + 0.5) / n as f64;
                // Contact between k and k+1 along the tangent at the midpoint.
                Contact {
                    i: ((k + 1) % n) as u32,
                    j: k as u32,
                    nx: -a.sin(),
                    ny: a.cos(),
                    d: 1.0 + 0.2 * (k % 3) as f64,
                }
            })
            .collect()
    }

    #[test]
    fn lanczos_agrees_with_the_dense_solve() {
        let c = ring(900);
        let net = Network::new(900, &c);
        let dense = net.dense_slowest();
        let lanczos = net.lanczos_slowest().expect("converges");
        assert!(lanczos.iterations > 0);
        assert!(
            (lanczos.lambda / dense.lambda - 1.0).abs() < 1e-3,
            "{} vs {}",
            lanczos.lambda,
            dense.lambda
        );
        let overlap: f64 = lanczos.vector.iter().zip(&dense.vector).map(|(a, b)| a * b).sum();
        assert!(overlap.abs() > 0.99, "eigenvectors agree: overlap {overlap}");
    }

    #[test]
    fn components_are_solved_separately() {
        // Two separate rings: the slowest rate of the whole is the slower ring's.
        let mut c = ring(12);
        c.extend(ring(30).into_iter().map(|k| Contact {
            i: k.i + 12,
            j: k.j + 12,
            ..k
        }));
        let parts = components(42, &c);
        assert_eq!(parts.iter().map(Vec::len).collect::<Vec<_>>(), vec![12, 30]);
        let whole = Network::new(42, &c).dense_slowest().lambda;
        let split = lambda_min(42, &c).unwrap();
        assert!(
            (whole - split).abs() < 1e-12 * whole.abs().max(1e-300),
            "{whole} vs {split}"
        );
    }

    #[test]
    fn operator_matches_the_dense_matrix() {
        let c = ring(12);
        let net = Network::new(12, &c);
        let a = net.dense();
        let x: Vec<f64> = (0..12).map(|k| (k as f64 * 0.7).sin()).collect();
        let mut out = vec![0.0; 12];
        net.apply(&x, &mut out, &mut Vec::new());
        for r in 0..12 {
            let want: f64 = (0..12).map(|s| a[(r, s)] * x[s]).sum();
            assert!((out[r] - want).abs() < 1e-12);
        }
    }
}
