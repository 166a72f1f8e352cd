//! The mean of a correlated time series with its error from blocking (Flyvbjerg and
//! Petersen 1989): average neighbouring pairs repeatedly; the naive error of the block
//! means grows until the blocks are longer than the correlation time and then levels off.
//! The block size is chosen by the criterion of Lee, Needs and Drummond (2011):
//! the smallest B = 2^k with B^3 > 2 n (e_B / e_1)^4.

/// Fewest blocks a level must have for its error estimate to count.
const MIN_BLOCKS: usize = 16;

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MeanError {
    pub mean: f64,
    /// Standard error of the mean; None with fewer than 2 samples.
    pub error: Option<f64>,
    pub samples: usize,
}

/// The mean of `x` with its blocked error at the optimal block size; when the series is
/// too short for the criterion, the largest error over the levels that keep at least
/// [`MIN_BLOCKS`] blocks (a conservative bound).
pub fn blocked_mean(x: &[f64]) -> MeanError {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return MeanError {
            mean: if n == 1 { x[0] } else { f64::NAN },
            error: None,
            samples: n,
        };
    }
    let mut level = x.to_vec();
    let mut errors = vec![naive_error(&level)];
    while level.len() / 2 >= MIN_BLOCKS {
        level = level.chunks_exact(2).map(|p| 0.5 * (p[0] + p[1])).collect();
        errors.push(naive_error(&level));
    }
    let e1 = errors[0];
    let optimal = errors.iter().enumerate().find(|&(k, &e)| {
        let b = (1u64 << k) as f64;
        let ratio = if e1 > 0.0 { (e / e1).powi(2) } else { 1.0 };
        b.powi(3) > 2.0 * n as f64 * ratio * ratio
    });
    let error = match optimal {
        Some((_, &e)) => e,
        None => errors.iter().cloned().fold(0.0, f64::max),
    };
    MeanError {
        mean,
        error: Some(error),
        samples: n,
    }
}

/// sqrt(variance / (n - 1)): the error of the mean of n independent values.
fn naive_error(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    (var / (n - 1.0)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_pcg::Pcg64;
    use rand_pcg::rand_core::SeedableRng;

    /// Gaussian numbers by Box-Muller from the crate's own uniform generator.
    fn gaussians(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = Pcg64::seed_from_u64(seed);
        let mut u = || crate::physics::state::uniform(&mut rng);
        (0..n)
            .map(|_| (-2.0 * (1.0 - u()).ln()).sqrt() * (std::f64::consts::TAU * u()).cos())
            .collect()
    }

    #[test]
    fn recovers_the_error_of_an_ar1_series() {
        // x_t = a x_{t-1} + noise has var(mean) = var(x)/n (1 + a)/(1 - a): for a = 0.9 the
        // error is sqrt(19) times the naive one.
        let (a, n) = (0.9, 1 << 17);
        let noise = gaussians(n, 5);
        let mut x = vec![0.0; n];
        for t in 1..n {
            x[t] = a * x[t - 1] + noise[t];
        }
        let var_x = 1.0 / (1.0 - a * a);
        let expected = (var_x / n as f64 * (1.0 + a) / (1.0 - a)).sqrt();
        let got = blocked_mean(&x).error.unwrap();
        assert!(
            (got / expected - 1.0).abs() < 0.25,
            "blocked error {got:e}, expected {expected:e}"
        );
        assert!(got > 3.0 * naive_error(&x), "blocking must see the correlation");
    }

    #[test]
    fn independent_values_keep_the_naive_error() {
        let x = gaussians(4096, 6);
        let e = blocked_mean(&x).error.unwrap();
        let expected = 1.0 / 4096f64.sqrt();
        assert!((e / expected - 1.0).abs() < 0.3, "{e} vs {expected}");
        assert_eq!(blocked_mean(&[2.0]).error, None);
    }
}
