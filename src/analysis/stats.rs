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
    let m = mean(&leave_out);
    let var = leave_out.iter().map(|v| (v - m) * (v - m)).sum::<f64>() * (n as f64 - 1.0) / n as f64;
    Estimate {
        value,
        error: Some(var.sqrt()),
    }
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
