//! Where things go on the axes: plotted coordinates (log10 on log axes), the ranges that
//! hold every point and error bar, linear tick labels, fit lines clipped to the axes.

use super::{Figure, FitLine};

/// Plotted coordinate of a value on a (maybe log) axis; None when it cannot be drawn.
pub(super) fn axis(v: f64, log: bool) -> Option<f64> {
    match log {
        true if v > 0.0 && v.is_finite() => Some(v.log10()),
        false if v.is_finite() => Some(v),
        _ => None,
    }
}

/// Tick label of a linear axis, at a precision the axis needs (the tick positions carry
/// float noise); log axes get theirs from `style::log_tick_label`.
pub(super) fn tick(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e6).contains(&v.abs()) {
        return format!("{v:.2e}");
    }
    let t = super::super::trim_zeros(format!("{v:.4}"));
    if t == "-0" { "0".into() } else { t }
}

/// The ticks plotters draws on a linear axis over `lo..hi` with `labels` labels.
pub(super) fn linear_ticks(lo: f64, hi: f64, labels: usize) -> Vec<f64> {
    use plotters::coord::{ranged1d::Ranged, types::RangedCoordf64};
    RangedCoordf64::from(lo..hi).key_points(labels)
}

/// Decimals that every tick of a linear axis shares: the most that any one needs (so
/// 0.836 and 0.840 rather than 0.836 and 0.84).
pub(super) fn shared_decimals(ticks: &[f64]) -> usize {
    let decimals = |v: &f64| tick(*v).split_once('.').map_or(0, |(_, d)| d.len());
    ticks.iter().filter(|v| !v.is_nan()).map(decimals).max().unwrap_or(0)
}

/// [`tick`] with `decimals` digits after the point (plain labels only; -0.000 reads 0.000).
pub(super) fn tick_with(v: f64, decimals: usize) -> String {
    let t = tick(v);
    if t.contains('e') || decimals == 0 {
        return t;
    }
    let s = format!("{v:.decimals$}");
    match s.strip_prefix('-') {
        Some(r) if r.chars().all(|c| c == '0' || c == '.') => r.to_string(),
        _ => s,
    }
}

/// The range covering `values`, padded by 5 %.
fn range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 };
    Some((lo - pad, hi + pad))
}

/// A fit line in plotted coordinates over its x range, cut where it leaves the axes'
/// y range (the data's, error bars included), at the crossing: it starts at its first
/// point's x when inside and ends at the axis border when not, instead of stretching the
/// axes (a steep line would) or starting late.
pub(super) fn fit_points(f: &FitLine, fig: &Figure) -> Vec<(f64, f64)> {
    let Some((_, (y0, y1))) = axis_ranges(fig) else {
        return Vec::new();
    };
    // On log-log axes a power law is a straight line: its two ends, so that the pixel
    // rounding of intermediate samples puts no kinks in it.
    let samples = if fig.log_x && fig.log_y { 1 } else { 50 };
    let line: Vec<(f64, f64)> = (0..=samples)
        .filter_map(|i| {
            let x = f.x_min * (f.x_max / f.x_min).powf(i as f64 / samples as f64);
            Some((axis(x, fig.log_x)?, axis(f.amplitude * x.powf(f.exponent), fig.log_y)?))
        })
        .collect();
    let mut out: Vec<(f64, f64)> = Vec::new();
    for pair in line.windows(2) {
        let ((xa, ya), (xb, yb)) = (pair[0], pair[1]);
        // The part of the segment inside [y0, y1], as t from a (0) to b (1).
        let d = yb - ya;
        let (t0, t1) = if d == 0.0 {
            if ya < y0 || ya > y1 {
                continue;
            }
            (0.0, 1.0)
        } else {
            let (ta, tb) = ((y0 - ya) / d, (y1 - ya) / d);
            (ta.min(tb).max(0.0), ta.max(tb).min(1.0))
        };
        if t0 > t1 {
            continue;
        }
        let at = |t: f64| (xa + t * (xb - xa), ya + t * (yb - ya));
        if out.last() != Some(&at(t0)) {
            out.push(at(t0));
        }
        out.push(at(t1));
    }
    out
}

/// The plotted ranges (log10 on log axes) that hold every point and every error bar,
/// padded by 5 %.
pub(super) fn axis_ranges(fig: &Figure) -> Option<((f64, f64), (f64, f64))> {
    let (lx, ly) = (fig.log_x, fig.log_y);
    let points = || {
        fig.series
            .iter()
            .flat_map(|s| s.points.iter().enumerate().map(move |(i, p)| (s, i, *p)))
    };
    // A bar reaching below 0 on a log axis is drawn to the axis's end instead.
    let ends = |v: f64, e: Option<f64>, log: bool| {
        let e = e.filter(|e| e.is_finite() && *e > 0.0);
        e.map(|e| [axis(v - e, log), axis(v + e, log)]).unwrap_or([None, None])
    };
    let xs = points().flat_map(|(s, i, (x, y, _))| {
        let drawn = axis(x, lx).and(axis(y, ly));
        let [a, b] = ends(x, s.x_error(i), lx);
        [drawn.and(axis(x, lx)), drawn.and(a), drawn.and(b)]
    });
    let ys = points().flat_map(|(_, _, (x, y, err))| {
        let drawn = axis(x, lx).and(axis(y, ly));
        let [a, b] = ends(y, err, ly);
        [drawn.and(axis(y, ly)), drawn.and(a), drawn.and(b)]
    });
    Some((range(xs.flatten())?, range(ys.flatten())?))
}
