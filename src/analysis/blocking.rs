//! The mean of a correlated time series with its error from blocking (Flyvbjerg and
//! Petersen 1989): average neighbouring pairs repeatedly; the naive error of the block
//! means grows until the blocks are longer than the correlation time and then levels off.
//! The block size is chosen by the criterion of Lee, Needs and Drummond (2011):
//! the smallest B = 2^k with B^3 > 2 n (e_B / e_1)^4. Also the lag at which a series
//! decorrelates, from its autocorrelation.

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
    MeanError {
        mean,
        error: Some(chosen_error(x)),
        samples: n,
    }
}

/// The autocorrelation below which two samples count as decorrelated: e^-2, reached at
/// twice the correlation time of an exponential decay.
pub const DECORRELATED: f64 = 0.1353352832366127;

/// The first lag (in samples) at which the normalised autocorrelation of the series `x`
/// (independent runs of one process, each about its own mean; their lagged products
/// pooled) falls below [`DECORRELATED`], looked for up to a twentieth of the shortest:
/// the mean taken from a run itself lowers its autocorrelation at a lag k of the order of
/// the correlation time by about k / n, which must stay well below the threshold
/// (measured: 30 samples of a series that decorrelates over 39 seem to decorrelate after
/// 7). None when it does not fall that far within it: the runs are too short to measure
/// their own decorrelation (or constant).
pub fn decorrelation_lag(x: &[&[f64]]) -> Option<usize> {
    let centred: Vec<Vec<f64>> = x
        .iter()
        .map(|run| {
            let mean = run.iter().sum::<f64>() / run.len() as f64;
            run.iter().map(|v| v - mean).collect()
        })
        .collect();
    let total: usize = x.iter().map(|r| r.len()).sum();
    let shortest = x.iter().map(|r| r.len()).min()?;
    let c = |k: usize| {
        let lagged = |d: &Vec<f64>| d.iter().zip(&d[k..]).map(|(a, b)| a * b).sum::<f64>();
        centred.iter().map(lagged).sum::<f64>() / total as f64
    };
    let c0 = c(0);
    if !(c0 > 0.0) {
        return None;
    }
    (1..=shortest / 20).find(|&k| c(k) / c0 < DECORRELATED)
}

/// The error blocking chooses.
fn chosen_error(x: &[f64]) -> f64 {
    let n = x.len();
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
    match optimal {
        Some((_, &e)) => e,
        None => errors.iter().cloned().fold(0.0, f64::max),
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
    use crate::analysis::testing::{ar1, gaussians};

    #[test]
    fn recovers_the_error_of_an_ar1_series() {
        // x_t = a x_{t-1} + noise has var(mean) = var(x)/n (1 + a)/(1 - a): for a = 0.9 the
        // error is sqrt(19) times the naive one.
        let (a, n) = (0.9, 1 << 17);
        let x = ar1(a, n, 5);
        let var_x = 1.0 / (1.0 - a * a);
        let expected = (var_x / n as f64 * (1.0 + a) / (1.0 - a)).sqrt();
        let got = blocked_mean(&x).error.unwrap();
        assert!(
            (got / expected - 1.0).abs() < 0.25,
            "blocked error {got:e}, expected {expected:e}"
        );
        assert!(got > 3.0 * naive_error(&x), "blocking must see the correlation");
        // Its autocorrelation a^k falls below e^-2 at k = 2 / -ln(a) = 19 samples.
        let k = decorrelation_lag(&[&x]).unwrap();
        assert!((17..=22).contains(&k), "decorrelation lag {k}");
        // The same from eight shorter runs pooled.
        let runs: Vec<Vec<f64>> = (0..8).map(|s| ar1(a, 1 << 12, 30 + s)).collect();
        let runs: Vec<&[f64]> = runs.iter().map(|r| &r[..]).collect();
        let k = decorrelation_lag(&runs).unwrap();
        assert!((17..=22).contains(&k), "pooled decorrelation lag {k}");
        // 30 samples of a slower series (a = 0.95, 39 samples) cannot show it.
        assert_eq!(decorrelation_lag(&[&ar1(0.95, 30, 6)]), None);
    }

    #[test]
    fn independent_values_keep_the_naive_error() {
        let x = gaussians(4096, 6);
        let e = blocked_mean(&x).error.unwrap();
        let expected = 1.0 / 4096f64.sqrt();
        assert!((e / expected - 1.0).abs() < 0.3, "{e} vs {expected}");
        assert_eq!(blocked_mean(&[2.0]).error, None);
        assert_eq!(decorrelation_lag(&[&x]), Some(1));
        assert_eq!(decorrelation_lag(&[&[1.0; 40]]), None);
    }
}
