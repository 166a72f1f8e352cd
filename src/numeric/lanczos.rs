//! The lowest eigenvalue of a symmetric operator by Lanczos, with the Ritz residual that
//! says how far an eigenvalue can be from it.
//!
//! No reorthogonalisation: the extreme Ritz value converges regardless (lost orthogonality
//! only brings ghost copies of converged values). The residual |beta_k s_k| of the lowest
//! Ritz pair bounds the distance to an eigenvalue, so a Ritz value below minus its
//! residual proves a negative eigenvalue; a positive one with a small residual is taken as
//! the lowest (a random start overlaps every eigenvector, so none is missed but by
//! unconverged iteration).

use super::tridiagonal;
use rayon::prelude::*;

/// The lowest Ritz value of an iteration and what backs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lowest {
    pub value: f64,
    /// An eigenvalue lies within this of `value`.
    pub residual: f64,
    /// Operator products taken.
    pub products: usize,
    /// The largest Ritz value: the operator's scale, for telling zero from positive.
    pub top: f64,
}

impl Lowest {
    /// A negative eigenvalue is certain: the Ritz value lies below minus its residual,
    /// and below round-off of the operator (`zero_tol` of its scale).
    pub fn negative(&self, zero_tol: f64) -> bool {
        self.value + self.residual < -zero_tol * self.top
    }

    /// The lowest eigenvalue is positive, to relative accuracy `rel_tol`, and above
    /// round-off of the operator (`zero_tol` of its scale).
    pub fn positive(&self, rel_tol: f64, zero_tol: f64) -> bool {
        self.value > zero_tol * self.top && self.residual <= rel_tol * self.value
    }
}

/// Lanczos on `op` (out = A v) from `start`, with `project` applied to every new vector
/// (to keep out a known null space, e.g. translations). Stops once the sign of the lowest
/// eigenvalue is certain (negative, or positive to `rel_tol`), at an invariant subspace,
/// or after `max_steps` products.
pub fn lowest(
    mut op: impl FnMut(&[f64], &mut [f64]),
    project: impl Fn(&mut [f64]),
    mut q: Vec<f64>,
    max_steps: usize,
    rel_tol: f64,
    zero_tol: f64,
) -> Lowest {
    let n = q.len();
    project(&mut q);
    let norm = dot(&q, &q).sqrt();
    assert!(norm > 0.0, "a Lanczos start vector must not vanish");
    q.iter_mut().for_each(|v| *v /= norm);
    let (mut prev, mut w) = (vec![0.0; n], vec![0.0; n]);
    let (mut alpha, mut beta): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
    let mut next_check = 10;
    // The largest |alpha| so far: the scale against which a vanishing beta is judged.
    let mut scale = 0.0f64;
    loop {
        op(&q, &mut w);
        let a = dot(&w, &q);
        let b_prev = beta.last().copied().unwrap_or(0.0);
        for i in 0..n {
            w[i] -= a * q[i] + b_prev * prev[i];
        }
        project(&mut w);
        alpha.push(a);
        let b = dot(&w, &w).sqrt();
        let k = alpha.len();
        scale = scale.max(a.abs());
        let invariant = !(b > 1e-14 * scale.max(b));
        if invariant || k >= next_check || k >= max_steps {
            let ritz = ritz_lowest(&alpha, &beta, if invariant { 0.0 } else { b });
            if invariant || k >= max_steps || ritz.negative(zero_tol) || ritz.positive(rel_tol, zero_tol) {
                return Lowest { products: k, ..ritz };
            }
            // Checks cost O(k) each: space them out as the iteration grows.
            next_check = k + (k / 8).max(10);
        }
        beta.push(b);
        std::mem::swap(&mut prev, &mut q);
        for i in 0..n {
            q[i] = w[i] / b;
        }
    }
}

/// The lowest Ritz value of the tridiagonal (alpha, beta) and its residual, with the next
/// off-diagonal `b_next`.
fn ritz_lowest(alpha: &[f64], beta: &[f64], b_next: f64) -> Lowest {
    let value = tridiagonal::eigenvalue(alpha, beta, 0);
    let s = tridiagonal::eigenvector(alpha, beta, value);
    Lowest {
        value,
        residual: (b_next * s[s.len() - 1]).abs(),
        products: alpha.len(),
        top: tridiagonal::max_eigenvalue(alpha, beta).abs().max(value.abs()),
    }
}

/// Entries per parallel task of a dot product.
const CHUNK: usize = 4096;

/// a . b, summed in fixed chunks and then in chunk order: the same bits on any thread
/// count.
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let parts: Vec<f64> = a
        .par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .map(|(a, b)| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>())
        .collect();
    parts.into_iter().sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A diagonal operator with the given entries.
    fn diagonal(d: &[f64]) -> impl FnMut(&[f64], &mut [f64]) + '_ {
        move |v, out| {
            for i in 0..d.len() {
                out[i] = d[i] * v[i];
            }
        }
    }

    fn start(n: usize) -> Vec<f64> {
        (0..n).map(|i| 1.0 + ((i * 7919) % 13) as f64 / 13.0).collect()
    }

    #[test]
    fn a_small_positive_eigenvalue_is_found_among_large_ones() {
        // A spread of 4000 times the lowest value, whose neighbour is 8 times as far.
        let d: Vec<f64> = (0..500).map(|i| 1e-3 + 4.0 * (i as f64 / 499.0)).collect();
        let l = lowest(diagonal(&d), |_| {}, start(500), 5000, 1e-2, 1e-10);
        assert!(l.positive(1e-2, 1e-10) && l.products < 500, "{l:?}");
        assert!(l.value >= 1e-3 && l.value < 1e-3 * (1.0 + 1e-2), "{l:?}");
    }

    #[test]
    fn a_negative_eigenvalue_is_certain_and_a_projected_one_is_not_seen() {
        let mut d: Vec<f64> = (0..200).map(|i| 0.5 + i as f64 / 100.0).collect();
        d[17] = -2e-4;
        let l = lowest(diagonal(&d), |_| {}, start(200), 2000, 1e-3, 1e-10);
        // Stopped once the sign is certain; a Ritz value never lies below the spectrum.
        assert!(l.negative(1e-10) && l.value >= -2e-4 - 1e-12, "{l:?}");
        // Projecting that coordinate out leaves only the positive ones.
        let l = lowest(diagonal(&d), |v| v[17] = 0.0, start(200), 2000, 1e-3, 1e-10);
        assert!(l.positive(1e-3, 1e-10) && (l.value - 0.5).abs() < 1e-3, "{l:?}");
    }

    #[test]
    fn a_zero_eigenvalue_is_neither_negative_nor_positive() {
        let mut d: Vec<f64> = (0..100).map(|i| 1.0 + i as f64).collect();
        d[3] = 0.0;
        let l = lowest(diagonal(&d), |_| {}, start(100), 2000, 1e-3, 1e-10);
        assert!(!l.negative(1e-10) && !l.positive(1e-3, 1e-10), "{l:?}");
    }
}
