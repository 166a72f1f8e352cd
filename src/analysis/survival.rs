//! Means of right-censored samples: relaxations that end `unfinished` at the time limit
//! give only a lower bound of their tau_1 (the decay of their last half; the decay slows
//! with time), and leaving them out biases the mean of tau_1 low near jamming, where
//! the slowest relaxations are the ones cut off.
//!
//! The Kaplan-Meier estimate of the survival function S(t) = P(tau_1 > t) uses a censored
//! value for what it says (tau_1 is at least c), assuming that what was cut off at c is
//! distributed as the values still at risk beyond c; its integral up to the largest
//! value is the restricted mean. When the largest value is censored, S has not reached
//! 0 there and the restricted mean falls short of the mean by the unseen tail: a lower
//! bound. It is always at least the mean that takes each censored value as exact (the
//! plain bound, points.csv `tau_a_censored_low`), since Kaplan-Meier moves the weight
//! of a censored value onto the larger ones.

/// The Kaplan-Meier restricted mean of `events` (exact values) and `censored` (lower
/// bounds), and whether it is only a lower bound (the largest value is censored).
/// None without values. Ties: events count before censorings at the same value, the
/// usual convention (a censoring at t says the value exceeds t).
pub fn restricted_mean(events: &[f64], censored: &[f64]) -> Option<(f64, bool)> {
    let mut values: Vec<(f64, bool)> = events
        .iter()
        .map(|&t| (t, true))
        .chain(censored.iter().map(|&t| (t, false)))
        .collect();
    if values.is_empty() {
        return None;
    }
    // Events first at equal values (true sorts after false, so compare the negation).
    values.sort_by(|a, b| a.0.total_cmp(&b.0).then((!a.1).cmp(&!b.1)));
    let mut at_risk = values.len() as f64;
    let (mut survival, mut mean, mut last) = (1.0, 0.0, 0.0);
    for (t, event) in values {
        mean += survival * (t - last);
        last = t;
        if event {
            survival *= 1.0 - 1.0 / at_risk;
        }
        at_risk -= 1.0;
    }
    Some((mean, survival > 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_censoring_it_is_the_mean() {
        let (m, bound) = restricted_mean(&[3.0, 1.0, 2.0, 6.0], &[]).unwrap();
        assert!((m - 3.0).abs() < 1e-15 && !bound);
        assert_eq!(restricted_mean(&[], &[]), None);
    }

    #[test]
    fn a_censored_value_below_an_event_moves_its_weight_onto_the_larger_ones() {
        // Values 1, 4 exact and 2 censored: S = 2/3 on [1, 4) (one of three fell at 1;
        // the censoring at 2 leaves one at risk, which falls at 4): mean 1 + 3 x 2/3 = 3.
        let (m, bound) = restricted_mean(&[1.0, 4.0], &[2.0]).unwrap();
        assert!((m - 3.0).abs() < 1e-15 && !bound, "{m}");
        // Above the mean with the censored value taken as exact (7/3), the plain bound:
        // the censored one is at least 2, and the only value above 2 is 4.
        let as_exact = (1.0 + 2.0 + 4.0) / 3.0;
        assert!(m > as_exact, "{m} against {as_exact}");
    }

    #[test]
    fn a_largest_censored_value_makes_it_a_lower_bound() {
        // near-jamming at gdot = 1e-4 (five fitted, one unfinished at a partial 8.225e4):
        // the unfinished one is the largest, so Kaplan-Meier gives the censored-as-exact
        // mean and says it is a bound.
        let fitted = [2.5e4, 2.8e4, 3.0e4, 3.3e4, 3.792e4];
        let (m, bound) = restricted_mean(&fitted, &[8.225e4]).unwrap();
        let exact = (fitted.iter().sum::<f64>() + 8.225e4) / 6.0;
        assert!((m - exact).abs() < 1e-9 * exact && bound, "{m} {exact}");
        // All censored: nothing has fallen, S = 1 up to the largest bound (4), a bound.
        let (m, bound) = restricted_mean(&[], &[2.0, 4.0]).unwrap();
        assert!((m - 4.0).abs() < 1e-15 && bound);
    }

    #[test]
    fn ties_put_events_before_censorings() {
        // An event and a censoring at 2: the event falls with two at risk (S = 1/2 after
        // it), the censoring then leaves nobody: mean 2 x 1, a bound since S = 1/2 > 0.
        let (m, bound) = restricted_mean(&[2.0], &[2.0]).unwrap();
        assert!((m - 2.0).abs() < 1e-15 && bound);
    }
}
