//! Turns records into numbers: means with statistical errors (blocking for time series,
//! jackknife for independent measurements), the exponential fit of a relaxation, power-law
//! fits, the contact-network spectrum. No simulation, no I/O.

pub mod blocking;
pub mod fit;
pub mod hessian;
pub mod powerlaw;
pub mod richardson;
pub mod spectrum;
pub mod stats;

/// Synthetic series for the tests of the statistics.
#[cfg(test)]
pub(crate) mod testing {
    use rand_pcg::Pcg64;
    use rand_pcg::rand_core::SeedableRng;

    /// Gaussian numbers by Box-Muller from the crate's own uniform generator.
    pub fn gaussians(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = Pcg64::seed_from_u64(seed);
        let mut u = || crate::physics::state::uniform(&mut rng);
        (0..n)
            .map(|_| (-2.0 * (1.0 - u()).ln()).sqrt() * (std::f64::consts::TAU * u()).cos())
            .collect()
    }

    /// x_t = a x_{t-1} + noise_t from x_0 = 0, unit Gaussian noise: var(x) = 1 / (1 - a^2),
    /// and the mean of n values has the variance var(x) / n (1 + a) / (1 - a) for n >> 1 / (1 - a).
    pub fn ar1(a: f64, n: usize, seed: u64) -> Vec<f64> {
        let noise = gaussians(n, seed);
        let mut x = vec![0.0; n];
        for t in 1..n {
            x[t] = a * x[t - 1] + noise[t];
        }
        x
    }
}
