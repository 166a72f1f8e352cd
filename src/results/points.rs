//! `points.csv`: one row per point (model, n, phi, gdot) with its steady-shear means over
//! the seeds, its relaxation statistics (from the stored analysis) and its share of the
//! study's work.

use super::PointResult;
use crate::analysis::stats::Estimate;
use crate::report::{Table, num, opt, text};

const COLUMNS: [&str; 46] = [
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
    "tau_unfinished",
    "fitted",
    "refused",
    "tau_a",
    "tau_a_err",
    "tau_g",
    "tau_g_err",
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
    "particle_steps",
    "particle_steps_shear",
    "particle_steps_relax",
];

/// points.csv.
pub(super) fn table(points: &[PointResult]) -> Table {
    let mut t = Table::new(&COLUMNS);
    for p in points {
        t.push(row(p));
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
        opt(r.tau_unfinished),
        r.fitted.to_string(),
        // Ended unjammed but without a tau_1 to trust (see `Summary::refused`).
        (r.count - r.jammed - r.unfinished - r.fitted).to_string(),
    ]);
    cells.extend(est(r.tau_a));
    cells.extend(est(r.tau_g));
    cells.push(r.with_z1.to_string());
    for e in [r.dz_a, r.dz_g, r.s_z1, r.s_tau1_rel, a.tau_over_eta_p] {
        cells.extend(est(e));
    }
    let w = &p.work;
    cells.extend([num(w.shear + w.relax), num(w.shear), num(w.relax)]);
    cells
}
