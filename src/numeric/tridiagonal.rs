//! Symmetric tridiagonal matrices (diagonal `a`, off-diagonal `b`, len(b) = len(a) - 1):
//! single eigenvalues by bisection on the Sturm count, eigenvectors by inverse iteration.
//! O(n) per evaluation, so a Lanczos loop can check convergence often.

/// Number of eigenvalues below x.
fn count_below(a: &[f64], b: &[f64], x: f64) -> usize {
    let mut count = 0;
    let mut q = 1.0;
    for i in 0..a.len() {
        let off = if i > 0 { b[i - 1] * b[i - 1] / q } else { 0.0 };
        q = a[i] - x - off;
        if q == 0.0 {
            q = -1e-300;
        }
        if q < 0.0 {
            count += 1;
        }
    }
    count
}

/// The k-th smallest eigenvalue (k = 0 the smallest), to relative precision 1e-13.
pub fn eigenvalue(a: &[f64], b: &[f64], k: usize) -> f64 {
    assert!(k < a.len() && b.len() + 1 == a.len());
    // Gershgorin bounds bracket every eigenvalue.
    let radius = |i: usize| (if i > 0 { b[i - 1].abs() } else { 0.0 }) + (if i < b.len() { b[i].abs() } else { 0.0 });
    let mut hi = (0..a.len()).map(|i| a[i] + radius(i)).fold(f64::MIN, f64::max);
    let mut lo = (0..a.len()).map(|i| a[i] - radius(i)).fold(f64::MAX, f64::min);
    let scale = hi.abs().max(lo.abs()).max(1e-300);
    for _ in 0..400 {
        let mid = 0.5 * (lo + hi);
        if count_below(a, b, mid) > k {
            hi = mid
        } else {
            lo = mid
        }
        if hi - lo <= 1e-13 * scale {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The largest eigenvalue.
pub fn max_eigenvalue(a: &[f64], b: &[f64]) -> f64 {
    eigenvalue(a, b, a.len() - 1)
}

/// A unit eigenvector for the eigenvalue `lambda` (from [`eigenvalue`]), by inverse
/// iteration with a slightly shifted, tridiagonal solve.
pub fn eigenvector(a: &[f64], b: &[f64], lambda: f64) -> Vec<f64> {
    let n = a.len();
    let shift = lambda - 1e-10 * lambda.abs().max(1e-300);
    let mut v = vec![1.0; n];
    for _ in 0..4 {
        v = solve_shifted(a, b, shift, &v);
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            break;
        }
        v.iter_mut().for_each(|x| *x /= norm);
    }
    v
}

/// Solves (T - s I) x = rhs by Gaussian elimination without pivoting (the Thomas
/// algorithm); tiny pivots are nudged, which inverse iteration tolerates.
fn solve_shifted(a: &[f64], b: &[f64], s: f64, rhs: &[f64]) -> Vec<f64> {
    let n = a.len();
    let mut diag = vec![0.0; n];
    let mut x = rhs.to_vec();
    diag[0] = a[0] - s;
    for i in 1..n {
        if diag[i - 1].abs() < 1e-300 {
            diag[i - 1] = 1e-300;
        }
        let m = b[i - 1] / diag[i - 1];
        diag[i] = a[i] - s - m * b[i - 1];
        x[i] -= m * x[i - 1];
    }
    if diag[n - 1].abs() < 1e-300 {
        diag[n - 1] = 1e-300;
    }
    x[n - 1] /= diag[n - 1];
    for i in (0..n - 1).rev() {
        x[i] = (x[i] - b[i] * x[i + 1]) / diag[i];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn laplacian_eigenpairs() {
        // tridiag(-1, 2, -1) of size m: lambda_k = 2 - 2 cos(pi k / (m + 1)), k = 1..m, with
        // eigenvector sin(pi k i / (m + 1)).
        let m = 30;
        let (a, b) = (vec![2.0; m], vec![-1.0; m - 1]);
        let want = |k: usize| 2.0 - 2.0 * (PI * k as f64 / (m as f64 + 1.0)).cos();
        assert!((eigenvalue(&a, &b, 0) - want(1)).abs() < 1e-12);
        assert!((eigenvalue(&a, &b, 1) - want(2)).abs() < 1e-12);
        assert!((max_eigenvalue(&a, &b) - want(m)).abs() < 1e-12);
        let v = eigenvector(&a, &b, eigenvalue(&a, &b, 0));
        let norm = (2.0 / (m as f64 + 1.0)).sqrt();
        for (i, vi) in v.iter().enumerate() {
            let exact = norm * (PI * (i + 1) as f64 / (m as f64 + 1.0)).sin();
            assert!((vi.abs() - exact).abs() < 1e-8, "{i}: {vi} vs {exact}");
        }
    }
}
