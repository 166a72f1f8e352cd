//! Convergence in the time step: Richardson extrapolation to dt -> 0 and the observed
//! order of a sequence of runs at decreasing dt.

/// The order Heun's method converges at (its global error is O(dt^2)).
pub const HEUN_ORDER: f64 = 2.0;

/// The value at dt -> 0 from the two smallest steps, (h, q_h) and (h2, q_h2) with h < h2,
/// for a method of order `order`: q_h + (q_h - q_h2) / ((h2/h)^order - 1).
pub fn extrapolate((h, q_h): (f64, f64), (h2, q_h2): (f64, f64), order: f64) -> f64 {
    let r = (h2 / h).powf(order);
    q_h + (q_h - q_h2) / (r - 1.0)
}

/// The order observed from three runs at steps h < r h < r^2 h (a constant ratio r):
/// log_r((q3 - q2) / (q2 - q1)). None when the steps are not in one ratio, or the
/// differences do not shrink, in one direction, as the step does (the values are then set
/// by something else than the step: chaos, round-off, the fit's noise, or a changed
/// contact network), so that no order is ever negative or zero.
pub fn observed_order(runs: [(f64, f64); 3]) -> Option<f64> {
    let [(h1, q1), (h2, q2), (h3, q3)] = runs;
    let r = h2 / h1;
    if !(r > 1.0) || ((h3 / h2) / r - 1.0).abs() > 1e-9 {
        return None;
    }
    let ratio = (q3 - q2) / (q2 - q1);
    (ratio.is_finite() && ratio > 1.0).then(|| ratio.ln() / r.ln())
}

/// A quantity measured at several steps: (dt, value), any order.
#[derive(Clone, Debug, Default)]
pub struct Sequence {
    pub runs: Vec<(f64, f64)>,
}

impl Sequence {
    /// The runs by increasing dt, finite values only.
    fn sorted(&self) -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = self.runs.iter().copied().filter(|(_, q)| q.is_finite()).collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    }

    /// The extrapolation at dt -> 0 (order `order`) from the two smallest steps.
    pub fn limit(&self, order: f64) -> Option<f64> {
        let v = self.sorted();
        (v.len() >= 2).then(|| extrapolate(v[0], v[1], order))
    }

    /// The order observed from the three smallest steps.
    pub fn order(&self) -> Option<f64> {
        let v = self.sorted();
        (v.len() >= 3).then(|| observed_order([v[0], v[1], v[2]])).flatten()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_order_error_is_extrapolated_away_and_its_order_observed() {
        // q(h) = 3 + 0.5 h^2 - 0.1 h^3: the limit from h = 0.025, 0.05 to within the cubic
        // term's share, the order from 0.025, 0.05, 0.1 close to 2.
        let q = |h: f64| 3.0 + 0.5 * h * h - 0.1 * h * h * h;
        let s = Sequence {
            runs: [0.4, 0.2, 0.1, 0.05, 0.025].iter().map(|&h| (h, q(h))).collect(),
        };
        let limit = s.limit(HEUN_ORDER).unwrap();
        assert!((limit - 3.0).abs() < 1e-5, "{limit}");
        assert!((q(0.025) - 3.0).abs() > 1e-4, "the plain value is further off");
        let order = s.order().unwrap();
        assert!((order - 2.0).abs() < 0.1, "{order}");
        // Exactly quadratic: exact.
        let exact = extrapolate((0.1, 3.0 + 0.01), (0.2, 3.0 + 0.04), 2.0);
        assert!((exact - 3.0).abs() < 1e-14, "{exact}");
    }

    #[test]
    fn no_order_without_a_monotone_sequence_or_one_ratio() {
        assert_eq!(observed_order([(0.1, 1.0), (0.2, 1.1), (0.4, 1.05)]), None);
        assert_eq!(observed_order([(0.1, 1.0), (0.2, 1.0), (0.4, 1.0)]), None);
        // Differences growing as the step shrinks: no order, not a negative one.
        assert_eq!(observed_order([(0.1, 1.0), (0.2, 1.2), (0.4, 1.3)]), None);
        assert_eq!(observed_order([(0.1, 1.0), (0.2, 1.1), (0.5, 1.5)]), None);
        let first = observed_order([(0.1, 1.0), (0.2, 1.1), (0.4, 1.3)]).unwrap();
        assert!((first - 1.0).abs() < 1e-12, "{first}");
        let s = Sequence { runs: vec![(0.1, 1.0)] };
        assert_eq!((s.limit(2.0), s.order()), (None, None));
    }
}
