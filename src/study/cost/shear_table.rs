//! The default cost of an RKC shear per unit of dt, before any shear of the kind has run.

/// Evaluations per unit of dt of error-controlled RKC shear at N = [`TABLE_N`] when no
/// shear of the kind at the same rate and tolerance has finished: per tolerance (a
/// fraction of the contacts' RMS overlap, the error norm of 0.3), (gdot, evaluations per
/// unit; Heun takes 2), measured at N = 4096, phi = 0.838 with `jampipe simulate
/// --integrator rkc --tolerance TOL` (2026-12-24): at 1e-7 over a strain of 0.01 after the
/// steady state at 1e-6, at 1e-6 over 0.02 there, at 1e-5 over 0.05 in the steady state
/// at 1e-5 (paper-4096.yaml's steady shears at N = 4096 took 0.57 at 1e-6 and 0.42 at
/// 1e-7). Interpolated in log gdot (held at the ends) and in log tolerance (beyond the
/// two, extrapolated along the same slope); other N by [`RKC_SHEAR_N_FACTOR`].
pub const RKC_SHEAR_PER_UNIT: [(f64, [(f64, f64); 3]); 2] = [
    (1e-2, [(1e-7, 0.44), (1e-6, 0.57), (1e-5, 0.79)]),
    (3e-2, [(1e-7, 0.32), (1e-6, 0.41), (1e-5, 0.57)]),
];

/// The N of [`RKC_SHEAR_PER_UNIT`].
pub const TABLE_N: usize = 4096;

/// How the evaluations per unit grow with N, relative to [`TABLE_N`]: per gdot, (N,
/// factor). The largest disk's error sees more plastic events at once in a larger
/// system, so the steps shorten as N grows. Measured by one protocol at every N
/// (`jampipe simulate --integrator rkc --tolerance 1e-2`, phi = 0.838, one seed, from a
/// random start: strain 0.2 at 1e-5, then 0.05 at 1e-6, then 0.005 at 1e-7, each rate's
/// evaluations per unit over its own run; 2026-12-25), divided by the protocol's value at
/// N = 4096 (0.831, 0.593, 0.468; at N = 65536 1.046, 0.761, 0.612). Interpolated in
/// log N (and log factor) and in log gdot (held at the rates' ends; beyond the largest N
/// extrapolated along the last segment).
pub const RKC_SHEAR_N_FACTOR: [(f64, [(usize, f64); 4]); 3] = [
    (1e-7, [(1024, 0.780), (4096, 1.0), (16384, 1.094), (65536, 1.308)]),
    (1e-6, [(1024, 0.811), (4096, 1.0), (16384, 1.106), (65536, 1.283)]),
    (1e-5, [(1024, 0.857), (4096, 1.0), (16384, 1.135), (65536, 1.259)]),
];

/// [`RKC_SHEAR_PER_UNIT`] at `gdot` and `tolerance` with `n` disks (see there).
pub(super) fn default_shear_per_unit(n: usize, gdot: f64, tolerance: f64) -> f64 {
    let [(t0, tight), (t1, loose)] = &RKC_SHEAR_PER_UNIT;
    let (a, b) = (at_rate(tight, gdot), at_rate(loose, gdot));
    let f = (tolerance / t0).ln() / (t1 / t0).ln();
    (a.ln() + f * (b.ln() - a.ln())).exp() * n_factor(n, gdot)
}

/// [`RKC_SHEAR_N_FACTOR`] at `n` disks and `gdot`, relative to [`TABLE_N`] (each row's
/// 1.0 there, so the division only keeps the two constants from drifting apart).
pub(super) fn n_factor(n: usize, gdot: f64) -> f64 {
    let rows: Vec<(f64, f64)> = (RKC_SHEAR_N_FACTOR.iter())
        .map(|(g, row)| (*g, along_ln_n(row, n) / along_ln_n(row, TABLE_N)))
        .collect();
    at_rate(&rows, gdot)
}

/// A row of (N, factor) at `n`: interpolated in log N and log factor, held below the
/// smallest N (a small system is cheap however it is guessed), extrapolated along the
/// last segment beyond the largest (a bigger one keeps growing).
fn along_ln_n(row: &[(usize, f64)], n: usize) -> f64 {
    let x = (n.max(1) as f64).ln();
    let ln: Vec<(f64, f64)> = row.iter().map(|&(m, f)| ((m as f64).ln(), f.ln())).collect();
    if x <= ln[0].0 {
        return row[0].1;
    }
    let i = (ln.windows(2).position(|w| x <= w[1].0)).unwrap_or(ln.len() - 2);
    let (a, b) = (ln[i], ln[i + 1]);
    (a.1 + (x - a.0) / (b.0 - a.0) * (b.1 - a.1)).exp()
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
        assert_eq!(default_shear_per_unit(TABLE_N, 1e-7, t1), loose[0].1);
        assert!((default_shear_per_unit(TABLE_N, 1e-6, t0) - tight[1].1).abs() < 1e-12);
        // Held beyond the rates.
        assert_eq!(default_shear_per_unit(TABLE_N, 1e-9, t1), loose[0].1);
        assert_eq!(default_shear_per_unit(TABLE_N, 1e-3, t1), loose[2].1);
        // Half-way in log gdot: half-way in value.
        let mid = default_shear_per_unit(TABLE_N, 10f64.powf(-6.5), t1);
        assert!((mid - 0.5 * (loose[0].1 + loose[1].1)).abs() < 1e-12, "{mid}");
        // Between the tolerances, between their values; a looser one costs less.
        let between = default_shear_per_unit(TABLE_N, 1e-7, (t0 * t1).sqrt());
        assert!(between < tight[0].1 && between > loose[0].1, "{between}");
        assert!(default_shear_per_unit(TABLE_N, 1e-7, 0.1) < loose[0].1);
        assert!(default_shear_per_unit(TABLE_N, 1e-7, 1e-3) > tight[0].1);
    }

    #[test]
    fn the_default_shear_cost_grows_with_n_as_measured_and_beyond_it() {
        let (rate, row) = RKC_SHEAR_N_FACTOR[1];
        // At the table's rates and N, the measured factors.
        for &(n, f) in &row {
            assert!((n_factor(n, rate) - f).abs() < 1e-12, "{n}: {}", n_factor(n, rate));
        }
        assert!((default_shear_per_unit(4 * TABLE_N, rate, 1e-2) - 0.57 * row[2].1).abs() < 1e-12);
        // Half-way between two N in log N: the geometric mean of their factors.
        let mid = n_factor(8192, rate);
        assert!((mid - (row[1].1 * row[2].1).sqrt()).abs() < 1e-12, "{mid}");
        // Held below the smallest N, growing beyond the largest along the last segment.
        assert_eq!(n_factor(64, rate), row[0].1);
        let (big, last) = (n_factor(4 * 65536, rate), row[3].1);
        assert!((big - last * last / row[2].1).abs() < 1e-9, "{big}");
        // Every N costs more per unit than a smaller one, at every rate.
        for g in [1e-8, 1e-7, 3e-7, 1e-6, 1e-5, 1e-4] {
            let f: Vec<f64> = [256, 1024, 2048, 4096, 16384, 65536].map(|n| n_factor(n, g)).into();
            assert_eq!(f[0], f[1], "{g}: held below the smallest N");
            assert!(f[1..].windows(2).all(|w| w[1] > w[0]), "{g}: {f:?}");
        }
    }
}
