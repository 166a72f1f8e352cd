//! tau_1: the time constant of an exponential decay p(t) ~ exp(-t / tau_1), by least
//! squares of ln p against t over a window of p.

use serde::{Deserialize, Serialize};

/// Which points enter the fit and how many it needs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitWindow {
    /// Only points with p below this (the paper: 1e-7).
    pub p_max: f64,
    /// Only points with p above this (ten times the relaxation's floor).
    pub p_min: f64,
    /// Fewer points than this in the window are reported, not fitted.
    pub min_points: usize,
}

impl FitWindow {
    /// Whether a pressure lies inside the window (both bounds excluded).
    pub fn contains(&self, p: f64) -> bool {
        p < self.p_max && p > self.p_min
    }
}

/// A fitted decay.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Decay {
    pub tau: f64,
    /// Standard error of tau from the residuals.
    pub tau_err: f64,
    pub points: usize,
    /// First and last time in the window.
    pub t_start: f64,
    pub t_end: f64,
    /// Largest |ln p - fit| over the window: how straight the line is.
    pub max_deviation: f64,
}

/// Why no decay was fitted.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum NoFit {
    /// The window held this many points, fewer than the minimum.
    TooFewPoints(usize),
    /// ln p does not fall over the window.
    NotDecaying,
}

/// Fits ln p = a - t / tau over the points (t, p) inside the window.
pub fn fit_decay(t: &[f64], p: &[f64], w: &FitWindow) -> Result<Decay, NoFit> {
    let (ts, ys): (Vec<f64>, Vec<f64>) = t
        .iter()
        .zip(p)
        .filter(|&(_, &p)| w.contains(p))
        .map(|(&t, &p)| (t, p.ln()))
        .unzip();
    let n = ts.len();
    if n < w.min_points.max(3) {
        return Err(NoFit::TooFewPoints(n));
    }
    let (t_mean, y_mean) = (mean(&ts), mean(&ys));
    let stt: f64 = ts.iter().map(|t| (t - t_mean).powi(2)).sum();
    let sty: f64 = ts.iter().zip(&ys).map(|(t, y)| (t - t_mean) * (y - y_mean)).sum();
    let slope = sty / stt;
    if !(slope < 0.0) {
        return Err(NoFit::NotDecaying);
    }
    let residuals: Vec<f64> = ts
        .iter()
        .zip(&ys)
        .map(|(t, y)| y - (y_mean + slope * (t - t_mean)))
        .collect();
    let rss: f64 = residuals.iter().map(|r| r * r).sum();
    let slope_err = (rss / (n as f64 - 2.0) / stt).sqrt();
    Ok(Decay {
        tau: -1.0 / slope,
        tau_err: slope_err / (slope * slope),
        points: n,
        t_start: ts[0],
        t_end: ts[n - 1],
        max_deviation: residuals.iter().fold(0.0, |m, r| m.max(r.abs())),
    })
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    const WINDOW: FitWindow = FitWindow {
        p_max: 1e-7,
        p_min: 1e-12,
        min_points: 5,
    };

    #[test]
    fn recovers_a_synthetic_exponential() {
        // p = 1e-3 exp(-t / 1234.5) with a 1% multiplicative wiggle, on a log time grid.
        let t: Vec<f64> = (0..400).map(|k| 10f64.powf(k as f64 / 50.0)).collect();
        let p: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(k, &t)| 1e-3 * (-t / 1234.5).exp() * (1.0 + 0.01 * ((k * 7919) % 13) as f64 / 13.0))
            .collect();
        let d = fit_decay(&t, &p, &WINDOW).unwrap();
        assert!((d.tau / 1234.5 - 1.0).abs() < 3.0 * d.tau_err / d.tau + 1e-3, "{d:?}");
        assert!(
            d.tau_err / d.tau < 0.01 && d.points > 5 && d.max_deviation < 0.02,
            "{d:?}"
        );
        // An exact exponential is recovered to rounding.
        let exact: Vec<f64> = t.iter().map(|t| 1e-3 * (-t / 1234.5).exp()).collect();
        let d = fit_decay(&t, &exact, &WINDOW).unwrap();
        assert!((d.tau / 1234.5 - 1.0).abs() < 1e-9 && d.tau_err / d.tau < 1e-9, "{d:?}");
    }

    #[test]
    fn too_few_points_and_growth_are_not_fitted() {
        assert_eq!(
            fit_decay(&[1.0, 2.0], &[1e-8, 1e-9], &WINDOW),
            Err(NoFit::TooFewPoints(2))
        );
        let t: Vec<f64> = (0..10).map(f64::from).collect();
        let rising: Vec<f64> = t.iter().map(|t| 1e-10 * (1.0 + t)).collect();
        assert_eq!(fit_decay(&t, &rising, &WINDOW), Err(NoFit::NotDecaying));
    }
}
