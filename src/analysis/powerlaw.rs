//! Power laws y = A x^b fitted by weighted least squares of ln y against ln x, each point
//! weighted by its relative error when it has one.

use serde::Serialize;

/// A fitted power law.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct PowerLaw {
    pub exponent: f64,
    pub exponent_err: f64,
    pub amplitude: f64,
    pub points: usize,
    /// chi^2 per degree of freedom (with weights), or the mean squared residual of ln y
    /// without them.
    pub chi2_per_dof: f64,
    pub x_min: f64,
    pub x_max: f64,
    /// The independent groups the exponent's error was computed over (see
    /// [`fit_power_law_grouped`]); None: the points were taken as independent.
    pub groups: Option<usize>,
}

/// Fewest independent groups for a jackknife error of a fit; with fewer, the fit's own
/// error is scaled by sqrt(points / groups), as if each group were one point.
pub const MIN_GROUPS: usize = 3;

/// Fits ln y = ln A + b ln x over the points with x, y > 0 and finite. `y_err`, when
/// given, are absolute errors of y (the weight of a point is (y / y_err)^2); without
/// them the exponent's error comes from the scatter.
///
/// Returns None with fewer than 3 usable points.
pub fn fit_power_law(x: &[f64], y: &[f64], y_err: Option<&[f64]>) -> Option<PowerLaw> {
    let mut pts = Vec::new();
    for k in 0..x.len() {
        let w = match y_err {
            Some(e) if e[k] > 0.0 && e[k].is_finite() => (y[k] / e[k]).powi(2),
            Some(_) => continue,
            None => 1.0,
        };
        if x[k] > 0.0 && y[k] > 0.0 && x[k].is_finite() && y[k].is_finite() {
            pts.push((x[k].ln(), y[k].ln(), w));
        }
    }
    let n = pts.len();
    if n < 3 {
        return None;
    }
    let sw: f64 = pts.iter().map(|p| p.2).sum();
    let mx = pts.iter().map(|p| p.2 * p.0).sum::<f64>() / sw;
    let my = pts.iter().map(|p| p.2 * p.1).sum::<f64>() / sw;
    let sxx: f64 = pts.iter().map(|p| p.2 * (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| p.2 * (p.0 - mx) * (p.1 - my)).sum();
    if !(sxx > 0.0) {
        return None;
    }
    let b = sxy / sxx;
    let a = my - b * mx;
    let chi2: f64 = pts.iter().map(|p| p.2 * (p.1 - a - b * p.0).powi(2)).sum();
    let dof = (n - 2) as f64;
    let chi2_per_dof = chi2 / dof;
    // With weights from errors, var(b) = 1 / sxx, scaled up by chi2/dof when the scatter
    // exceeds the errors; without, the scatter sets it.
    let var_b = match y_err {
        Some(_) => chi2_per_dof.max(1.0) / sxx,
        None => chi2_per_dof / sxx,
    };
    let xs = pts.iter().map(|p| p.0.exp());
    Some(PowerLaw {
        exponent: b,
        exponent_err: var_b.sqrt(),
        amplitude: a.exp(),
        points: n,
        chi2_per_dof,
        x_min: xs.clone().fold(f64::INFINITY, f64::min),
        x_max: xs.fold(0.0, f64::max),
        groups: None,
    })
}

/// [`fit_power_law`] unweighted over points that fall into correlated groups (`group[k]`
/// names point k's: relaxations of one seed, or of one block of its snapshots): the
/// exponent's error is the jackknife over the groups (each left out in turn and the law
/// fitted again), so that correlated points do not count as independent ones: copies of
/// a point within its group leave the error as it was, where the least-squares error
/// would shrink. With fewer than [`MIN_GROUPS`] groups, the least-squares error scaled by
/// sqrt(points / groups).
///
/// Returns None with fewer than 3 usable points.
pub fn fit_power_law_grouped(x: &[f64], y: &[f64], group: &[usize]) -> Option<PowerLaw> {
    assert_eq!(x.len(), group.len(), "one group per point");
    let usable: Vec<usize> = (0..x.len())
        .filter(|&k| x[k] > 0.0 && y[k] > 0.0 && x[k].is_finite() && y[k].is_finite())
        .collect();
    let mut law = fit_power_law(x, y, None)?;
    let mut labels: Vec<usize> = usable.iter().map(|&k| group[k]).collect();
    labels.sort_unstable();
    labels.dedup();
    let g = labels.len();
    law.groups = Some(g);
    let leave_out: Vec<f64> = labels
        .iter()
        .filter_map(|l| {
            let rest: Vec<usize> = usable.iter().copied().filter(|&k| group[k] != *l).collect();
            let (xs, ys): (Vec<f64>, Vec<f64>) = rest.iter().map(|&k| (x[k], y[k])).unzip();
            fit_power_law(&xs, &ys, None).map(|f| f.exponent)
        })
        .collect();
    if g >= MIN_GROUPS && leave_out.len() == g {
        law.exponent_err = crate::analysis::stats::leave_out_error(&leave_out);
    } else {
        law.exponent_err *= (law.points as f64 / g.max(1) as f64).sqrt();
    }
    Some(law)
}

/// Two power laws y = A_g x^b with one exponent b: the ratio of the amplitudes
/// A_2 / A_1 (the factor between the two sets at equal x) with its error.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct CommonExponent {
    pub exponent: f64,
    pub exponent_err: f64,
    /// A_1, the first set's amplitude.
    pub amplitude: f64,
    pub ratio: f64,
    pub ratio_err: f64,
    pub points: [usize; 2],
    /// The x range of each set.
    pub x_ranges: [[f64; 2]; 2],
    /// The independent groups the errors were computed over (see
    /// [`fit_common_exponent_grouped`]); None: the points were taken as independent.
    pub groups: Option<usize>,
}

/// Fits ln y = ln A_g + b ln x to two sets of points (x, y > 0) at once, unweighted: one
/// slope, two intercepts; the errors come from the scatter about the common fit.
///
/// Returns None unless each set has 2 usable points and there are 4 in all.
pub fn fit_common_exponent(sets: [&[(f64, f64)]; 2]) -> Option<CommonExponent> {
    let logs = |set: &[(f64, f64)]| -> Vec<(f64, f64)> {
        set.iter()
            .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
            .map(|(x, y)| (x.ln(), y.ln()))
            .collect()
    };
    let [a, b] = sets.map(logs);
    let (na, nb) = (a.len(), b.len());
    if na < 2 || nb < 2 {
        return None;
    }
    let means = |v: &[(f64, f64)]| {
        let n = v.len() as f64;
        (
            v.iter().map(|p| p.0).sum::<f64>() / n,
            v.iter().map(|p| p.1).sum::<f64>() / n,
        )
    };
    let (ma, mb) = (means(&a), means(&b));
    fn centred(v: &[(f64, f64)], m: (f64, f64)) -> impl Iterator<Item = (f64, f64)> + '_ {
        v.iter().map(move |p| (p.0 - m.0, p.1 - m.1))
    }
    let sxx: f64 = centred(&a, ma).chain(centred(&b, mb)).map(|(x, _)| x * x).sum();
    let sxy: f64 = centred(&a, ma).chain(centred(&b, mb)).map(|(x, y)| x * y).sum();
    if !(sxx > 0.0) {
        return None;
    }
    let slope = sxy / sxx;
    let rss: f64 = centred(&a, ma)
        .chain(centred(&b, mb))
        .map(|(x, y)| (y - slope * x).powi(2))
        .sum();
    let s2 = rss / (na + nb - 3).max(1) as f64;
    // ln(A_b / A_a) = (mb.1 - b mb.0) - (ma.1 - b ma.0), whose variance is
    // s^2 (1/na + 1/nb + (mb.0 - ma.0)^2 / sxx).
    let log_ratio = (mb.1 - slope * mb.0) - (ma.1 - slope * ma.0);
    let var = s2 * (1.0 / na as f64 + 1.0 / nb as f64 + (mb.0 - ma.0).powi(2) / sxx);
    let ratio = log_ratio.exp();
    let range = |v: &[(f64, f64)]| {
        let xs = v.iter().map(|p| p.0.exp());
        [xs.clone().fold(f64::INFINITY, f64::min), xs.fold(0.0, f64::max)]
    };
    Some(CommonExponent {
        exponent: slope,
        exponent_err: (s2 / sxx).sqrt(),
        amplitude: (ma.1 - slope * ma.0).exp(),
        ratio,
        ratio_err: ratio * var.sqrt(),
        points: [na, nb],
        x_ranges: [range(&a), range(&b)],
        groups: None,
    })
}

/// [`fit_common_exponent`] over points in correlated groups (the third member of each
/// point names its group; the two sets' groups are apart): the errors of the exponent and
/// of the ratio are the jackknife over the groups, as in [`fit_power_law_grouped`], and
/// with fewer than [`MIN_GROUPS`] groups the scatter's errors scaled by
/// sqrt(points / groups).
pub fn fit_common_exponent_grouped(sets: [&[(f64, f64, usize)]; 2]) -> Option<CommonExponent> {
    let plain = |set: &[(f64, f64, usize)], skip: Option<usize>| -> Vec<(f64, f64)> {
        set.iter().filter(|p| Some(p.2) != skip).map(|p| (p.0, p.1)).collect()
    };
    let mut fit = fit_common_exponent([&plain(sets[0], None), &plain(sets[1], None)])?;
    let usable = |p: &&(f64, f64, usize)| p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite();
    let mut labels: Vec<usize> = sets.iter().flat_map(|s| s.iter().filter(usable).map(|p| p.2)).collect();
    labels.sort_unstable();
    labels.dedup();
    let g = labels.len();
    fit.groups = Some(g);
    let leave_out: Vec<(f64, f64)> = labels
        .iter()
        .filter_map(|&l| {
            let f = fit_common_exponent([&plain(sets[0], Some(l)), &plain(sets[1], Some(l))])?;
            Some((f.exponent, f.ratio.ln()))
        })
        .collect();
    if g >= MIN_GROUPS && leave_out.len() == g {
        let (b, r): (Vec<f64>, Vec<f64>) = leave_out.into_iter().unzip();
        fit.exponent_err = crate::analysis::stats::leave_out_error(&b);
        fit.ratio_err = fit.ratio * crate::analysis::stats::leave_out_error(&r);
    } else {
        let inflate = ((fit.points[0] + fit.points[1]) as f64 / g.max(1) as f64).sqrt();
        fit.exponent_err *= inflate;
        fit.ratio_err *= inflate;
    }
    Some(fit)
}

/// y = A (x_c - x)^-beta with x_c fitted too (phi_J free): the weighted power law of
/// [`fit_power_law`] at each x_c, x_c where its chi^2 is least.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct CriticalFit {
    pub x_c: f64,
    /// Where chi^2 rises by max(1, chi^2 / dof) above its least value (dof = points - 3).
    pub x_c_low: f64,
    pub x_c_high: f64,
    /// The law at x_c; its exponent_err holds x_c fixed.
    pub law: PowerLaw,
    /// The exponent at x_c_low and at x_c_high: the spread that x_c's freedom adds.
    pub exponent_range: [f64; 2],
    pub chi2_per_dof: f64,
}

/// Offsets x_c - max(x) tried, from 1e-5 to `span`, log-spaced.
const CRITICAL_GRID: usize = 400;

/// Fits y = A (x_c - x)^b with x_c in (max(x), max(x) + span]: a profile over a
/// log-spaced grid of x_c. Returns None with fewer than 4 points with errors, or when the
/// least chi^2 lies at an end of the grid (no minimum inside: the data do not fix x_c).
pub fn fit_critical_power_law(x: &[f64], y: &[f64], y_err: &[f64], span: f64) -> Option<CriticalFit> {
    let usable = (0..x.len())
        .filter(|&k| y[k] > 0.0 && y_err[k] > 0.0 && y_err[k].is_finite())
        .count();
    if usable < 4 {
        return None;
    }
    let top = x.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let at = |x_c: f64| {
        let d: Vec<f64> = x.iter().map(|v| x_c - v).collect();
        fit_power_law(&d, y, Some(y_err))
    };
    let chi2 = |f: &PowerLaw| f.chi2_per_dof * (f.points - 2) as f64;
    let grid: Vec<(f64, PowerLaw)> = (0..CRITICAL_GRID)
        .filter_map(|k| {
            let x_c = top + 1e-5 * (span / 1e-5).powf(k as f64 / (CRITICAL_GRID - 1) as f64);
            Some((x_c, at(x_c)?))
        })
        .collect();
    let best = (0..grid.len()).min_by(|&a, &b| chi2(&grid[a].1).total_cmp(&chi2(&grid[b].1)))?;
    if best == 0 || best + 1 == grid.len() {
        return None;
    }
    let (x_c, law) = grid[best];
    let dof = (law.points - 3) as f64;
    let chi2_per_dof = chi2(&law) / dof;
    let limit = chi2(&law) + chi2_per_dof.max(1.0);
    let low = (0..best).rev().find(|&k| chi2(&grid[k].1) > limit).map_or(0, |k| k + 1);
    let high = (best..grid.len())
        .find(|&k| chi2(&grid[k].1) > limit)
        .map_or(grid.len() - 1, |k| k - 1);
    Some(CriticalFit {
        x_c,
        x_c_low: grid[low].0,
        x_c_high: grid[high].0,
        law,
        exponent_range: [grid[low].1.exponent, grid[high].1.exponent],
        chi2_per_dof,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y = 50 x^-2.7 at 24 values of x in [0.01, 0.3] with a deterministic 20 % wiggle.
    fn scattered() -> (Vec<f64>, Vec<f64>) {
        let x: Vec<f64> = (0..24).map(|k| 0.01 * 30f64.powf(k as f64 / 23.0)).collect();
        let y = x
            .iter()
            .enumerate()
            .map(|(k, v)| 50.0 * v.powf(-2.7) * (1.0 + 0.2 * ((k * 7 % 11) as f64 / 5.0 - 1.0)))
            .collect();
        (x, y)
    }

    #[test]
    fn copies_within_a_group_do_not_shrink_a_grouped_error() {
        let (x, y) = scattered();
        let own: Vec<usize> = (0..x.len()).collect();
        let independent = fit_power_law_grouped(&x, &y, &own).unwrap();
        // Each point five times, the copies in the point's group: least squares takes them
        // for 120 independent points and its error falls by about sqrt(5); the jackknife
        // over the groups does not move.
        let copies = |v: &[f64]| v.iter().flat_map(|a| [*a; 5]).collect::<Vec<f64>>();
        let (cx, cy) = (copies(&x), copies(&y));
        let groups: Vec<usize> = own.iter().flat_map(|g| [*g; 5]).collect();
        let plain = fit_power_law(&cx, &cy, None).unwrap();
        let grouped = fit_power_law_grouped(&cx, &cy, &groups).unwrap();
        assert!(
            plain.exponent_err < 0.5 * independent.exponent_err,
            "{plain:?} {independent:?}"
        );
        assert!((grouped.exponent - independent.exponent).abs() < 1e-9, "{grouped:?}");
        assert!(
            grouped.exponent_err >= independent.exponent_err * (1.0 - 1e-9),
            "{grouped:?}"
        );
        assert_eq!((grouped.groups, grouped.points), (Some(24), 120));
        // Two groups: too few for a jackknife; least squares as if each were one point.
        let two: Vec<usize> = (0..x.len()).map(|k| k % 2).collect();
        let few = fit_power_law_grouped(&x, &y, &two).unwrap();
        let ols = fit_power_law(&x, &y, None).unwrap();
        assert!(
            (few.exponent_err / ols.exponent_err - 12f64.sqrt()).abs() < 1e-12,
            "{few:?}"
        );
    }

    #[test]
    fn a_common_exponent_over_copies_keeps_its_errors() {
        let (x, y) = scattered();
        let set = |factor: f64, offset: usize, copies: usize| -> Vec<(f64, f64, usize)> {
            (0..x.len())
                .flat_map(|k| std::iter::repeat_n((x[k], factor * y[k], offset + k), copies))
                .collect()
        };
        let one = fit_common_exponent_grouped([&set(1.0, 0, 1), &set(1.5, 100, 1)]).unwrap();
        let many = fit_common_exponent_grouped([&set(1.0, 0, 4), &set(1.5, 100, 4)]).unwrap();
        assert!((one.ratio - 1.5).abs() < 1e-9 && (many.ratio - 1.5).abs() < 1e-9);
        assert!(many.exponent_err >= one.exponent_err * (1.0 - 1e-9), "{many:?} {one:?}");
        assert!(many.ratio_err >= one.ratio_err * (1.0 - 1e-9), "{many:?} {one:?}");
    }

    #[test]
    fn a_free_critical_point_is_found_and_bounded() {
        // tau = 2 (0.843 - phi)^-2.5 at seven densities with a 3 % wiggle and 3 % errors.
        let phi: Vec<f64> = (0..7).map(|k| 0.80 + 0.005 * k as f64).collect();
        let y: Vec<f64> = phi
            .iter()
            .enumerate()
            .map(|(k, p)| 2.0 * (0.843 - p).powf(-2.5) * (1.0 + 0.03 * ((k as f64) * 2.1).sin()))
            .collect();
        let e: Vec<f64> = y.iter().map(|v| 0.03 * v).collect();
        let f = fit_critical_power_law(&phi, &y, &e, 0.1).unwrap();
        assert!(f.x_c_low < 0.843 && 0.843 < f.x_c_high, "{f:?}");
        assert!(f.x_c_high - f.x_c_low < 0.01, "{f:?}");
        let [lo, hi] = f.exponent_range;
        assert!(lo.min(hi) < -2.5 && -2.5 < lo.max(hi), "{f:?}");
        // Exact data: the critical point itself.
        let exact: Vec<f64> = phi.iter().map(|p| 2.0 * (0.843 - p).powf(-2.5)).collect();
        let f = fit_critical_power_law(&phi, &exact, &e, 0.1).unwrap();
        assert!(
            (f.x_c / 0.843 - 1.0).abs() < 2e-4 && (f.law.exponent + 2.5).abs() < 0.02,
            "{f:?}"
        );
        // Three points fix nothing; a pure exponential has no critical point in range.
        assert!(fit_critical_power_law(&phi[..3], &y[..3], &e[..3], 0.1).is_none());
        let flat: Vec<f64> = phi.iter().map(|p| (30.0 * p).exp()).collect();
        assert!(fit_critical_power_law(&phi, &flat, &e, 0.01).is_none());
    }

    #[test]
    fn recovers_a_known_exponent_within_its_error() {
        // y = 3 x^-2.7 with a deterministic 2% wiggle and 2% errors.
        let x: Vec<f64> = (1..30).map(|k| 0.001 * k as f64).collect();
        let y: Vec<f64> = x
            .iter()
            .enumerate()
            .map(|(k, &x)| 3.0 * x.powf(-2.7) * (1.0 + 0.02 * ((k as f64) * 2.3).sin()))
            .collect();
        let e: Vec<f64> = y.iter().map(|y| 0.02 * y).collect();
        let f = fit_power_law(&x, &y, Some(&e)).unwrap();
        assert!((f.exponent + 2.7).abs() < 2.0 * f.exponent_err, "{f:?}");
        assert!(f.exponent_err < 0.05 && f.points == 29, "{f:?}");
        let unweighted = fit_power_law(&x, &y, None).unwrap();
        assert!(
            (unweighted.exponent + 2.7).abs() < 3.0 * unweighted.exponent_err,
            "{unweighted:?}"
        );
    }

    #[test]
    fn too_few_or_degenerate_points_give_no_fit() {
        assert!(fit_power_law(&[1.0, 2.0], &[1.0, 2.0], None).is_none());
        assert!(fit_power_law(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0], None).is_none());
        assert!(fit_power_law(&[1.0, -2.0, 3.0, 0.0], &[1.0, 2.0, 3.0, 4.0], None).is_none());
    }

    #[test]
    fn a_common_exponent_gives_the_ratio_at_equal_x() {
        // y_a = 2 x^-2.5 and y_b = 3 x^-2.5 (ratio 1.5) with a deterministic 3 % wiggle.
        let wiggle = |k: usize| 1.0 + 0.03 * ((k as f64) * 1.7).sin();
        let a: Vec<(f64, f64)> = (1..20)
            .map(|k| (0.01 * k as f64, 2.0 * (0.01 * k as f64).powf(-2.5) * wiggle(k)))
            .collect();
        let b: Vec<(f64, f64)> = (5..15)
            .map(|k| (0.02 * k as f64, 3.0 * (0.02 * k as f64).powf(-2.5) * wiggle(k + 7)))
            .collect();
        let f = fit_common_exponent([&a, &b]).unwrap();
        assert!((f.exponent + 2.5).abs() < 3.0 * f.exponent_err, "{f:?}");
        assert!((f.ratio - 1.5).abs() < 3.0 * f.ratio_err && f.ratio_err < 0.05, "{f:?}");
        assert_eq!(f.points, [19, 10]);
        assert!(fit_common_exponent([&a[..1], &b]).is_none());
    }
}
