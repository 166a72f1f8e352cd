//! Means over independent measurements with jackknife errors: arithmetic and geometric
//! means, spreads. The jackknife is deterministic (no random resampling), so reruns give
//! the same bits.

/// A value with its statistical error (None when it cannot be estimated, e.g. from one
/// measurement).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Estimate {
    pub value: f64,
    pub error: Option<f64>,
}

/// The jackknife estimate of `f` over the samples `x`: f of all samples, with the error
/// sqrt((n-1)/n sum_k (f_k - f_mean)^2) from the n leave-one-out values f_k.
pub fn jackknife(x: &[f64], f: impl Fn(&[f64]) -> f64) -> Estimate {
    let n = x.len();
    let value = f(x);
    if n < 2 {
        return Estimate { value, error: None };
    }
    let mut rest = Vec::with_capacity(n - 1);
    let leave_out: Vec<f64> = (0..n)
        .map(|k| {
            rest.clear();
            rest.extend(x[..k].iter().chain(&x[k + 1..]));
            f(&rest)
        })
        .collect();
    Estimate {
        value,
        error: Some(leave_out_error(&leave_out)),
    }
}

/// The jackknife over groups: f of all samples, with the error from leaving out one group
/// at a time (`group[k]` names the group of `x[k]`; the groups are taken in the order
/// they first appear). For correlated samples in groups longer than their correlation,
/// the leave-one-group-out values are nearly independent where the leave-one-out ones
/// are not. With every sample its own group it is [`jackknife`]; with one group, no error.
pub fn grouped_jackknife(x: &[f64], group: &[usize], f: impl Fn(&[f64]) -> f64) -> Estimate {
    assert_eq!(x.len(), group.len(), "one group per sample");
    let value = f(x);
    let mut labels: Vec<usize> = Vec::new();
    for g in group {
        if !labels.contains(g) {
            labels.push(*g);
        }
    }
    let n = labels.len();
    if n < 2 {
        return Estimate { value, error: None };
    }
    let mut rest = Vec::with_capacity(x.len());
    let leave_out: Vec<f64> = labels
        .iter()
        .map(|l| {
            rest.clear();
            rest.extend(x.iter().zip(group).filter(|(_, g)| *g != l).map(|(v, _)| *v));
            f(&rest)
        })
        .collect();
    Estimate {
        value,
        error: Some(leave_out_error(&leave_out)),
    }
}

/// sqrt((n-1)/n sum_k (f_k - f_mean)^2) of the n leave-one-out values f_k.
pub fn leave_out_error(leave_out: &[f64]) -> f64 {
    let n = leave_out.len() as f64;
    let m = mean(leave_out);
    (leave_out.iter().map(|v| (v - m) * (v - m)).sum::<f64>() * (n - 1.0) / n).sqrt()
}

/// The lag-1 autocorrelation of a sequence with gaps: over the pairs (x_k, x_{k+1}) where
/// both are present, sum (x_k - m)(x_{k+1} - m) / pairs over sum (x - m)^2 / present, m
/// the mean of the present values. None with fewer than `min_pairs` pairs or no spread.
pub fn lag1(x: &[Option<f64>], min_pairs: usize) -> Option<f64> {
    let present: Vec<f64> = x.iter().flatten().copied().collect();
    let pairs: Vec<(f64, f64)> = x.windows(2).filter_map(|w| Some((w[0]?, w[1]?))).collect();
    if pairs.len() < min_pairs.max(1) {
        return None;
    }
    let m = mean(&present);
    let var = present.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / present.len() as f64;
    let cov = pairs.iter().map(|(a, b)| (a - m) * (b - m)).sum::<f64>() / pairs.len() as f64;
    (var > 0.0).then(|| cov / var)
}

pub fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// exp(<ln x>).
pub fn geometric_mean(x: &[f64]) -> f64 {
    (x.iter().map(|v| v.ln()).sum::<f64>() / x.len() as f64).exp()
}

/// The sample standard deviation (n - 1 in the denominator).
pub fn spread(x: &[f64]) -> f64 {
    let m = mean(x);
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() as f64 - 1.0)).sqrt()
}

/// The standard deviation relative to the mean, s(x) / <x>.
pub fn relative_spread(x: &[f64]) -> f64 {
    spread(x) / mean(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jackknife_of_the_mean_is_the_standard_error() {
        let x: Vec<f64> = (0..50).map(|k| ((k * 37) % 11) as f64).collect();
        let j = jackknife(&x, mean);
        let se = spread(&x) / (x.len() as f64).sqrt();
        assert!((j.value - mean(&x)).abs() < 1e-12);
        assert!((j.error.unwrap() / se - 1.0).abs() < 1e-12, "{:?} vs {se}", j.error);
        assert_eq!(jackknife(&[3.0], mean).error, None);
    }

    #[test]
    fn the_grouped_jackknife_sees_correlations_the_plain_one_misses() {
        use crate::analysis::testing::ar1;
        // AR(1) with a = 0.8: the error of the mean is sqrt((1 + a) / (1 - a)) = 3 times
        // the naive one. Groups of 40 (5 correlation times) recover it; single samples do not.
        let (a, n) = (0.8, 8000);
        let x = ar1(a, n, 11);
        let truth = (1.0 / (1.0 - a * a) / n as f64 * (1.0 + a) / (1.0 - a)).sqrt();
        let plain = jackknife(&x, mean).error.unwrap();
        let groups: Vec<usize> = (0..n).map(|k| k / 40).collect();
        let grouped = grouped_jackknife(&x, &groups, mean).error.unwrap();
        assert!(
            (grouped / truth - 1.0).abs() < 0.25,
            "grouped {grouped:e}, truth {truth:e}"
        );
        assert!(plain < 0.45 * truth, "plain {plain:e}, truth {truth:e}");
        // Its lag-1 correlation is a.
        let opt: Vec<Option<f64>> = x.iter().map(|v| Some(*v)).collect();
        assert!((lag1(&opt, 3).unwrap() - a).abs() < 0.03);
        // Every sample its own group: the plain jackknife, bit for bit; one group: no error.
        let own: Vec<usize> = (0..n).collect();
        assert_eq!(grouped_jackknife(&x, &own, mean), jackknife(&x, mean));
        assert_eq!(grouped_jackknife(&x, &vec![7; n], mean).error, None);
    }

    #[test]
    fn lag1_skips_gaps_and_needs_pairs() {
        // Alternating values: correlation -1 over the pairs that exist.
        let x = [Some(1.0), Some(-1.0), None, Some(-1.0), Some(1.0), Some(-1.0)];
        assert!((lag1(&x, 3).unwrap() + 1.0).abs() < 1e-12);
        assert_eq!(lag1(&x, 4), None);
        assert_eq!(lag1(&[Some(2.0), Some(2.0), Some(2.0)], 1), None);
    }

    #[test]
    fn geometric_mean_below_arithmetic() {
        // y_g / y_a = 1 - s^2 / (2 y_a^2) to second order: checked on a narrow spread.
        let x: Vec<f64> = (0..1000)
            .map(|k| 10.0 * (1.0 + 0.05 * ((k as f64) * 0.61).sin()))
            .collect();
        let (a, g, s) = (mean(&x), geometric_mean(&x), spread(&x));
        let predicted = 1.0 - s * s / (2.0 * a * a);
        assert!((g / a - predicted).abs() < 1e-5, "{} vs {predicted}", g / a);
    }
}
