//! The default cost of an RKC shear per unit of dt, before any shear of the kind has run.

/// Evaluations per unit of dt of error-controlled RKC shear when no shear of the kind at
/// the same rate and tolerance has finished: per tolerance (a fraction of the contacts'
/// RMS overlap, the error norm of 0.3), (gdot, evaluations per unit; Heun takes 2),
/// measured at N = 4096, phi = 0.838 with `jampipe simulate --integrator rkc --tolerance
/// TOL` (2026-12-24): at 1e-7 over a strain of 0.01 after the steady state at 1e-6, at
/// 1e-6 over 0.02 there, at 1e-5 over 0.05 in the steady state at 1e-5. N = 1024 took
/// less (0.33 and 0.25 at 1e-7): the largest disk's error sees more plastic events at
/// once in a larger system, so fss.yaml's N = 65536 may take more; its own finished
/// stages then set the plan. Interpolated in log gdot (held at the ends) and in log
/// tolerance (beyond the two, extrapolated along the same slope).
pub const RKC_SHEAR_PER_UNIT: [(f64, [(f64, f64); 3]); 2] = [
    (1e-2, [(1e-7, 0.44), (1e-6, 0.57), (1e-5, 0.79)]),
    (3e-2, [(1e-7, 0.32), (1e-6, 0.41), (1e-5, 0.57)]),
];

/// [`RKC_SHEAR_PER_UNIT`] at `gdot` and `tolerance` (see there).
pub(super) fn default_shear_per_unit(gdot: f64, tolerance: f64) -> f64 {
    let [(t0, tight), (t1, loose)] = &RKC_SHEAR_PER_UNIT;
    let (a, b) = (at_rate(tight, gdot), at_rate(loose, gdot));
    let f = (tolerance / t0).ln() / (t1 / t0).ln();
    (a.ln() + f * (b.ln() - a.ln())).exp()
}

/// A (gdot, value) table at `gdot`, interpolated in log gdot and held at the ends.
fn at_rate(t: &[(f64, f64)], gdot: f64) -> f64 {
    let (first, last) = (t[0], t[t.len() - 1]);
    if gdot <= first.0 {
        return first.1;
    }
    if gdot >= last.0 {
        return last.1;
    }
    let w = t.windows(2).find(|w| gdot <= w[1].0).expect("gdot within the table");
    let f = (gdot / w[0].0).ln() / (w[1].0 / w[0].0).ln();
    w[0].1 + f * (w[1].1 - w[0].1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_shear_table_interpolates_in_log_gdot_and_tolerance() {
        let [(t0, tight), (t1, loose)] = RKC_SHEAR_PER_UNIT;
        assert_eq!(default_shear_per_unit(1e-7, t1), loose[0].1);
        assert!((default_shear_per_unit(1e-6, t0) - tight[1].1).abs() < 1e-12);
        // Held beyond the rates.
        assert_eq!(default_shear_per_unit(1e-9, t1), loose[0].1);
        assert_eq!(default_shear_per_unit(1e-3, t1), loose[2].1);
        // Half-way in log gdot: half-way in value.
        let mid = default_shear_per_unit(10f64.powf(-6.5), t1);
        assert!((mid - 0.5 * (loose[0].1 + loose[1].1)).abs() < 1e-12, "{mid}");
        // Between the tolerances, between their values; a looser one costs less.
        let between = default_shear_per_unit(1e-7, (t0 * t1).sqrt());
        assert!(between < tight[0].1 && between > loose[0].1, "{between}");
        assert!(default_shear_per_unit(1e-7, 0.1) < loose[0].1);
        assert!(default_shear_per_unit(1e-7, 1e-3) > tight[0].1);
    }
}
