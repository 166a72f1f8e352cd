//! tau_1 of a network whose decay collisions interrupt. In CD a disk without contacts
//! feels no drag, so after the shear stops free disks keep moving and now and then hit
//! the network: p(t) then jumps and, within one or two points of the curve, falls back
//! onto the network's own exponential decay. At N = 1024 such spikes hit most CD
//! relaxations somewhere in the window (cd-vs-rd-dense.yaml: 5 of 6 at phi = 0.838),
//! often near its end, so a fit only after the last rise is left with one or two points.
//! Here the spikes are left out instead, when the data show that the decay before and
//! after each one is one exponential; otherwise the caller falls back on the stretch
//! after the last rise.

use crate::analysis::fit::{Decay, FitWindow, fit_decay};

/// A spike may last this many points of the curve (the top of the rise and the points
/// still lifted after it); a longer excursion above the line is not a passing collision
/// (measured on cd-vs-rd-dense.yaml's CD curves at N = 1024: in the 4 relaxations fitted
/// past collisions, 18 of 163 window points left out, in runs of 1 or 2; the grid
/// spacing there is 2 % of t, about 7e3 tau_0 at t = 3e5).
pub const MAX_SPIKE_POINTS: usize = 3;

/// The decay fitted to the window's points after p last stood at or above the window's
/// top, leaving out spikes, with how many points were left out; `None` when that part of
/// the window has no rise of p (there is nothing to step over, and the plain rule
/// applies) or when the points do not support one exponential across the rises:
///
/// - the points are left out one at a time, the farthest above the line first, while one
///   lies more than `max_deviation` above it (collisions only add pressure);
/// - each run of left-out points must start where p rose and last at most
///   [`MAX_SPIKE_POINTS`], and after it p must be back on the line (a kept point), below
///   the window, or at the curve's end;
/// - the kept points must number at least the window's minimum and lie within
///   `max_deviation` of the line, both sides.
///
/// A collision that leaves the decay on another line (another network, or a slower mode)
/// fails the second rule: the points after it stay above the line.
pub fn fit_past_spikes(t: &[f64], p: &[f64], w: &FitWindow, max_deviation: f64) -> Option<(Decay, usize)> {
    let entry = (0..p.len()).rev().find(|&k| p[k] >= w.p_max).map_or(0, |k| k + 1);
    let window: Vec<usize> = (entry..p.len()).filter(|&k| w.contains(p[k])).collect();
    if !window.iter().any(|&k| rose(p, k)) {
        return None;
    }
    let mut kept = window.clone();
    let decay = loop {
        let d = fit_at(t, p, &kept, w)?;
        let (worst, above) = worst_above(t, p, &kept, &d);
        if above <= max_deviation {
            break d;
        }
        kept.remove(worst);
    };
    if decay.max_deviation > max_deviation || !spikes_pass(p, w, &window, &kept) {
        return None;
    }
    Some((decay, window.len() - kept.len()))
}

/// Whether p rose at point k of the curve (from k - 1).
fn rose(p: &[f64], k: usize) -> bool {
    k > 0 && p[k] > p[k - 1]
}

/// The decay fitted to the curve's points `at`.
fn fit_at(t: &[f64], p: &[f64], at: &[usize], w: &FitWindow) -> Option<Decay> {
    let ts: Vec<f64> = at.iter().map(|&k| t[k]).collect();
    let ps: Vec<f64> = at.iter().map(|&k| p[k]).collect();
    fit_decay(&ts, &ps, w).ok()
}

/// The position in `kept` of the point farthest above the fitted line, and how far (in
/// ln p). The least-squares line passes through the mean of (t, ln p) over `kept`.
fn worst_above(t: &[f64], p: &[f64], kept: &[usize], d: &Decay) -> (usize, f64) {
    let n = kept.len() as f64;
    let t_mean = kept.iter().map(|&k| t[k]).sum::<f64>() / n;
    let y_mean = kept.iter().map(|&k| p[k].ln()).sum::<f64>() / n;
    let above = |k: usize| p[k].ln() - (y_mean - (t[k] - t_mean) / d.tau);
    kept.iter()
        .enumerate()
        .map(|(i, &k)| (i, above(k)))
        .fold((0, f64::NEG_INFINITY), |m, x| if x.1 > m.1 { x } else { m })
}

/// Whether every run of the window's points left out of `kept` is a spike: it starts
/// where p rose, lasts at most [`MAX_SPIKE_POINTS`] points of the curve, and is followed
/// by a kept point, a point below the window, or the curve's end.
fn spikes_pass(p: &[f64], w: &FitWindow, window: &[usize], kept: &[usize]) -> bool {
    let left_out: Vec<usize> = window
        .iter()
        .copied()
        .filter(|k| kept.binary_search(k).is_err())
        .collect();
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for &k in &left_out {
        match runs.last_mut() {
            Some((_, last)) if *last + 1 == k => *last = k,
            _ => runs.push((k, k)),
        }
    }
    runs.iter().all(|&(first, last)| {
        let after = last + 1;
        rose(p, first)
            && last - first < MAX_SPIKE_POINTS
            && (after == p.len() || p[after] <= w.p_min || kept.binary_search(&after).is_ok())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: FitWindow = FitWindow {
        p_max: 1e-7,
        p_min: 1e-12,
        min_points: 5,
    };

    /// A decay with tau = 3.45e4 from p = 3e-3, on a grid of 100 points per decade of t,
    /// with `lift` applied to the points: (times, pressures).
    fn curve(lift: impl Fn(usize, f64) -> f64) -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..=600).map(|i| 10f64.powf(i as f64 / 100.0)).collect();
        let p = t
            .iter()
            .enumerate()
            .map(|(i, &t)| lift(i, 3e-3 * (-t / 3.45e4).exp()))
            .collect();
        (t, p)
    }

    /// The grid index of the first point with p below `p`.
    fn below(p: &[f64], at: f64) -> usize {
        p.iter().position(|&x| x < at).unwrap()
    }

    #[test]
    fn spikes_that_fall_back_onto_the_line_are_left_out() {
        let (_, clean) = curve(|_, p| p);
        let (a, b, c) = (below(&clean, 1e-8), below(&clean, 1e-10), below(&clean, 3e-12));
        // A spike of one point (x5), one of two points (x8, then x2), one at the end.
        let (t, p) = curve(|i, p| match i {
            i if i == a => 5.0 * p,
            i if i == b => 8.0 * p,
            i if i == b + 1 => 2.0 * p,
            i if i == c => 6.0 * p,
            _ => p,
        });
        let (d, left_out) = fit_past_spikes(&t, &p, &W, 0.25).expect("fitted past the spikes");
        assert_eq!(left_out, 4);
        assert!((d.tau / 3.45e4 - 1.0).abs() < 1e-9 && d.max_deviation < 1e-9, "{d:?}");
        // A clean decay has nothing to step over.
        assert!(fit_past_spikes(&t, &clean, &W, 0.25).is_none());
    }

    #[test]
    fn a_spike_from_below_the_window_is_left_out() {
        // p has left the window at the bottom when a collision lifts one point back in.
        let (_, clean) = curve(|_, p| p);
        let k = below(&clean, 1e-13);
        let (t, p) = curve(|i, p| if i == k { 1e3 * p } else { p });
        let (d, left_out) = fit_past_spikes(&t, &p, &W, 0.25).unwrap();
        assert_eq!(left_out, 1);
        assert!((d.tau / 3.45e4 - 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_collision_that_leaves_the_decay_on_another_line_is_not_stepped_over() {
        let (t, clean) = curve(|_, p| p);
        let k = below(&clean, 1e-9);
        // From the collision on p decays with tau 5e4 instead of 3.45e4.
        let p: Vec<f64> = (0..t.len())
            .map(|i| match i {
                i if i < k => clean[i],
                _ => 3.0 * clean[k] * (-(t[i] - t[k]) / 5e4).exp(),
            })
            .collect();
        assert!(fit_past_spikes(&t, &p, &W, 0.25).is_none());
        // A spike lasting four points is no passing collision either.
        let (t, p) = curve(|i, p| if (k..k + 4).contains(&i) { 4.0 * p } else { p });
        assert!(fit_past_spikes(&t, &p, &W, 0.25).is_none());
    }

    #[test]
    fn the_window_starts_after_p_last_stood_above_it() {
        // A collision lifts p out of the window; the spike rule then sees only what follows.
        let (_, clean) = curve(|_, p| p);
        let (k, s) = (below(&clean, 1e-8), below(&clean, 1e-10));
        let (t, p) = curve(|i, p| match i {
            i if i == k => 1e-6,
            i if i == s => 5.0 * p,
            _ => p,
        });
        let (d, left_out) = fit_past_spikes(&t, &p, &W, 0.25).unwrap();
        assert_eq!(left_out, 1);
        assert!(d.t_start > t[k] && (d.tau / 3.45e4 - 1.0).abs() < 1e-9, "{d:?}");
    }
}
