//! Whether a relaxation that has stopped decaying quickly is jammed, decided from its state
//! and its curve. A clock (the stall time, the projection to the time limit) only says
//! when to look; it never labels a relaxation jammed by itself.
//!
//! A jammed state is one where the gradient flow ends in a minimum of finite energy: a
//! rigid network holding finite overlaps. Two things must both be seen:
//!
//! 1. **Plateaus.** p and E each approach a positive limit. Over the last half of the run
//!    (times t1 = t/2, t2 = 3t/4, t3 = t), y = y* + A exp(-k (t - t1)) is solved through the
//!    three points; jammed needs y* > [`PLATEAU_SHARE`] y(t3) and an approach that has
//!    been resolved, k (t3 - t1) > 1 (the residual fell by at least e over the window).
//!    An unjammed relaxation decays to zero: its late decay is a single exponential
//!    (the slowest mode), for which y* = 0; a faster mode still present bends the curve
//!    the same way as a plateau would, but gives y* of a small fraction of y.
//! 2. **A rigid core.** The network without rattlers (disks with fewer than three
//!    contacts, removed iteratively) has N_c >= 2 N' - 1 contacts among its N' disks, the
//!    count a frictionless disk packing in a periodic box needs to hold a positive
//!    pressure (d (N' - 1) + 1 in d = 2; z_1 >= 4 - 2/N').
//!
//! A state that fails either test goes on relaxing and is tested again later.

use crate::physics::State;
use crate::physics::contacts::contact_stats;

/// The least share of the current value a plateau must hold to count as positive.
pub const PLATEAU_SHARE: f64 = 0.5;

/// The limit y* and the rate k of an approach y = y* + A exp(-k t).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plateau {
    pub level: f64,
    pub rate: f64,
}

/// The exponential approach through three points (t, y), t1 < t2 < t3, y decreasing;
/// None when the points do not decelerate (a decay at least as fast as linear, or y
/// rising: no plateau can be inferred). Points equal to round-off give the plateau y3.
pub fn plateau(points: [(f64, f64); 3]) -> Option<Plateau> {
    let [(t1, y1), (t2, y2), (t3, y3)] = points;
    let (d1, d2) = (y1 - y2, y2 - y3);
    if (y1 - y3).abs() <= 1e-12 * y3.abs() {
        return Some(Plateau {
            level: y3,
            rate: f64::INFINITY,
        });
    }
    if !(d1 > 0.0 && d2 > 0.0 && t1 < t2 && t2 < t3) {
        return None;
    }
    let (s2, s3) = (t2 - t1, t3 - t1);
    // f(k) = (e^{-k s2} - e^{-k s3}) / (1 - e^{-k s2}) falls from (s3 - s2) / s2 at k = 0
    // to 0: the ratio of successive drops d2 / d1 fixes k.
    let f = |k: f64| ((-k * s2).exp() - (-k * s3).exp()) / -(-k * s2).exp_m1();
    let ratio = d2 / d1;
    if ratio >= (s3 - s2) / s2 {
        return None;
    }
    // Bisection in ln k between rates of 1e-9 and 700 e-folds over the window.
    let (mut lo, mut hi) = ((1e-9 / s3).ln(), (700.0 / s3).ln());
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid.exp()) > ratio {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let k = (0.5 * (lo + hi)).exp();
    let (e2, e3) = ((-k * s2).exp(), (-k * s3).exp());
    Some(Plateau {
        level: y3 - d2 * e3 / (e2 - e3),
        rate: k,
    })
}

/// Whether a plateau fit shows a positive limit, approached over at least one e-fold.
fn positive(p: Option<Plateau>, y3: f64, window: f64) -> bool {
    p.is_some_and(|p| p.level > PLATEAU_SHARE * y3 && p.rate * window > 1.0)
}

/// Whether the rattler-free network of `state` can hold a positive pressure.
pub fn rigid_core(state: &State) -> bool {
    let c = contact_stats(state);
    let core = state.n() - c.rattlers;
    // z_no_rattlers = 2 N_c / N' over the core.
    let contacts = (c.z_no_rattlers * core as f64 / 2.0).round() as usize;
    core >= 2 && contacts + 1 >= 2 * core
}

/// What the jamming test reads of a relaxation: (t, p, E) at about t/2, 3t/4 and t.
pub type Samples = [(f64, f64, f64); 3];

/// The jamming test (see the module's header): both plateaus and a rigid core.
pub fn is_jammed(samples: &Samples, state: &State) -> bool {
    let [a, b, c] = samples;
    let window = c.0 - a.0;
    let p = plateau([(a.0, a.1), (b.0, b.1), (c.0, c.1)]);
    let e = plateau([(a.0, a.2), (b.0, b.2), (c.0, c.2)]);
    positive(p, c.1, window) && positive(e, c.2, window) && rigid_core(state)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(t: [f64; 3], y: impl Fn(f64) -> f64) -> [(f64, f64); 3] {
        t.map(|t| (t, y(t)))
    }

    #[test]
    fn an_offset_exponential_is_recovered() {
        let p = plateau(at([100.0, 151.0, 200.0], |t| 3e-6 + 2e-6 * (-t / 40.0).exp())).unwrap();
        assert!((p.level / 3e-6 - 1.0).abs() < 1e-9, "{p:?}");
        assert!((p.rate * 40.0 - 1.0).abs() < 1e-6, "{p:?}");
    }

    #[test]
    fn a_pure_decay_has_no_plateau() {
        let p = plateau(at([1e5, 1.5e5, 2e5], |t| 1e-6 * (-t / 5e4).exp())).unwrap();
        assert!(p.level.abs() < 1e-12 * 1e-6, "{p:?}");
        // Two modes (the faster still visible) bend the curve like a plateau, a little.
        let y = |t: f64| (-t / 5e4).exp() + 5.0 * (-t / 2e4).exp();
        let two = plateau(at([1e5, 1.5e5, 2e5], y)).unwrap();
        assert!(two.level > 0.0 && two.level < 0.25 * y(2e5), "{two:?}");
        assert!(!positive(Some(two), y(2e5), 1e5));
    }

    #[test]
    fn linear_or_rising_curves_have_no_plateau() {
        assert_eq!(plateau(at([1.0, 2.0, 3.0], |t| 10.0 - t)), None);
        assert_eq!(plateau(at([1.0, 2.0, 3.0], |t| t)), None);
        let flat = plateau(at([1.0, 2.0, 3.0], |_| 0.25)).unwrap();
        assert_eq!(flat.level, 0.25);
    }
}
