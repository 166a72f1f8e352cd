//! `points.csv`: one row per point (model, n, phi, gdot) with its steady-shear means over
//! the seeds, its relaxation statistics (from the stored analysis) and its share of the
//! study's work.

use super::PointResult;
use crate::analysis::stats::Estimate;
use crate::report::{Table, num, opt, text};

const COLUMNS: [&str; 62] = [
    "model",
    "n",
    "phi",
    "gdot",
    "seeds",
    "strain",
    "energy_per_particle",
    "energy_per_particle_err",
    "pressure",
    "pressure_err",
    "shear_stress",
    "shear_stress_err",
    "mu",
    "mu_err",
    "z",
    "z_err",
    "eta_p",
    "eta_p_err",
    "eta",
    "eta_err",
    "tau_diss",
    "tau_diss_err",
    "relaxations",
    "jammed",
    "unfinished",
    "stuck",
    "tau_partial",
    "fitted",
    "refused",
    "tau_a",
    "tau_a_err",
    "tau_a_with_partial",
    "fitted_unfinished",
    "extended",
    "tau_g",
    "tau_g_err",
    "z1_a",
    "z1_a_err",
    "with_z1",
    "dz_a",
    "dz_a_err",
    "dz_g",
    "dz_g_err",
    "s_z1",
    "s_z1_err",
    "s_tau1_rel",
    "s_tau1_rel_err",
    "tau_over_eta_p",
    "tau_over_eta_p_err",
    "snapshot_strain",
    "decorrelation_strain",
    "jackknife_block",
    "jackknife_groups",
    "tau_a_err_rel_uncertainty",
    "lag1_tau1",
    "lag1_z1",
    "particle_steps",
    "particle_steps_shear",
    "particle_steps_relax",
    "targets",
    "key",
    "digest",
];

/// points.csv, each row ending with its analyze stage's key and stored digest (empty for a
/// point analysed from an incomplete study, which is not stored).
pub(super) fn table(points: &[PointResult], store: &crate::engine::Store) -> Table {
    let mut t = Table::new(&COLUMNS);
    for p in points {
        let mut cells = row(p);
        cells.extend(super::tables::key_and_digest(store, &p.point.analysis));
        t.push(cells);
    }
    t
}

fn est(e: Option<Estimate>) -> [String; 2] {
    [opt(e.map(|e| e.value)), opt(e.and_then(|e| e.error))]
}

fn row(p: &PointResult) -> Vec<String> {
    let (a, d, r) = (&p.analysis, &p.analysis.derived, &p.analysis.stats);
    let mut cells = vec![
        text(a.id.model.name()),
        a.id.n.to_string(),
        a.id.phi.to_string(),
        num(a.id.gdot),
        a.seeds.to_string(),
        num(a.strain),
    ];
    for e in [
        a.energy_per_particle,
        a.pressure,
        a.shear_stress,
        d.mu,
        a.z,
        d.eta_p,
        d.eta,
        d.tau_diss,
    ] {
        cells.extend(est(Some(e)));
    }
    cells.extend([
        r.count.to_string(),
        r.jammed.to_string(),
        r.unfinished.to_string(),
        r.stuck.to_string(),
        opt(r.tau_partial),
        r.fitted.to_string(),
        // Ended unjammed but without a tau_1 to trust (see `Summary::refused`).
        (r.count - r.jammed - r.unfinished - r.stuck - r.fitted).to_string(),
    ]);
    cells.extend(est(r.tau_a));
    cells.push(opt(with_partial(r)));
    cells.push(r.fitted_unfinished.to_string());
    cells.push(r.extended.to_string());
    cells.extend(est(r.tau_g));
    cells.extend(est(r.z1_a));
    cells.push(r.with_z1.to_string());
    for e in [r.dz_a, r.dz_g, r.s_z1, r.s_tau1_rel, a.tau_over_eta_p] {
        cells.extend(est(e));
    }
    let groups = a.tau_groups();
    cells.extend([
        num(a.snapshot_strain),
        opt(a.decorrelation_strain),
        r.block.map_or("seed".to_string(), |b| b.to_string()),
        groups.to_string(),
        // The relative uncertainty of an error from k groups: 1 / sqrt(2 (k - 1)) (71 % from
        // two seeds, 21 % from 12 relaxations).
        opt(error_uncertainty(groups)),
        opt(r.lag1_tau1),
        opt(r.lag1_z1),
    ]);
    let w = &p.work;
    cells.extend([num(w.shear + w.relax), num(w.shear), num(w.relax)]);
    cells.push(text(&p.targets.map_or(String::new(), |t| t.describe())));
    cells
}

/// 1 / sqrt(2 (k - 1)), the relative standard deviation of an error estimated from k
/// independent groups (Gaussian values); None below 2 groups.
fn error_uncertainty(groups: usize) -> Option<f64> {
    (groups >= 2).then(|| 1.0 / (2.0 * (groups as f64 - 1.0)).sqrt())
}

/// The mean tau_1 over the measured relaxations and those censored at the last time
/// limit, each of these counted at its partial tau_1 (an estimate: near phi_J the final
/// tau_1 can be above or below it). With tau_a, which leaves them out, it brackets the
/// effect of the censoring as far as the partial values tell. Jammed and stuck ones are in
/// neither. None without censored relaxations.
fn with_partial(r: &crate::study::point::RelaxStats) -> Option<f64> {
    let partial = r.tau_partial?;
    let measured = r.tau_a.map_or(0.0, |t| t.value * r.fitted as f64);
    Some((measured + partial * r.unfinished as f64) / (r.fitted + r.unfinished) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::point::RelaxStats;

    #[test]
    fn an_error_from_few_groups_is_itself_uncertain() {
        assert_eq!(error_uncertainty(1), None);
        assert!((error_uncertainty(2).unwrap() - 0.5f64.sqrt()).abs() < 1e-15);
        assert!((error_uncertainty(13).unwrap() - 1.0 / 24f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn the_censored_mean_counts_unfinished_relaxations_at_their_partial_tau() {
        // near-jamming.yaml at gdot = 1e-4: 5 measured (tau_a 3.0784e4), 1 unfinished
        // (partial tau_1 8.2250e4), 0 jammed.
        let mut r = RelaxStats {
            count: 6,
            jammed: 0,
            unfinished: 1,
            stuck: 0,
            tau_partial: Some(8.2250e4),
            fitted: 5,
            fitted_unfinished: 0,
            extended: 1,
            tau_a: Some(Estimate {
                value: 3.0784e4,
                error: Some(3.05e3),
            }),
            tau_g: None,
            z1_a: None,
            with_z1: 0,
            dz_a: None,
            dz_g: None,
            s_z1: None,
            s_tau1_rel: None,
            block: Some(1),
            lag1_tau1: None,
            lag1_z1: None,
        };
        let with = with_partial(&r).unwrap();
        assert!((with - (5.0 * 3.0784e4 + 8.2250e4) / 6.0).abs() < 1e-9 * with, "{with}");
        // Only unfinished ones: their partial mean.
        (r.fitted, r.tau_a) = (0, None);
        assert_eq!(with_partial(&r), Some(8.2250e4));
        r.tau_partial = None;
        assert_eq!(with_partial(&r), None);
    }
}
