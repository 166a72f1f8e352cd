//! `summary.json`: the study's fits (as stored by its fit stage) and the figures drawn.

use crate::analysis::powerlaw::{CommonExponent, PowerLaw};
use crate::protocol::relax::Ending;
use crate::study::fits::Fits;
use crate::study::point::PointAnalysis;
use serde_json::{Value, json};

/// What the lists of a fit against phi_J - phi mean, and what they cannot show.
const SELECTION: &str = "entered: below phi_J (imposed for tau and tau_diss; tau_free_phi_j fits it too over the same densities), inside beta_window, with a tau_a that has an error, and within 2 combined standard errors of tau_a at the adjacent rate: with errors of 10-40 % that is a failure to detect a rate dependence, not a demonstration of its absence. rate_dependent: beyond 2 standard errors. A density in no list has too few measured relaxations for an error.";

/// What a reader must know about the points: correlated snapshots, stuck relaxations.
pub(super) fn warnings(points: &[super::PointResult]) -> Vec<String> {
    let analyses = || points.iter().map(|p| &p.analysis);
    analyses()
        .filter_map(correlated)
        .chain(analyses().filter_map(stuck))
        .collect()
}

fn point_name(a: &PointAnalysis) -> String {
    format!(
        "{} n={} phi={} gdot={}",
        a.id.model.name(),
        a.id.n,
        a.id.phi,
        crate::report::num(a.id.gdot)
    )
}

/// A point with relaxations that ended `stuck`: left out of every mean, which may then
/// be low, since their decay time is unknown (beyond half their run).
fn stuck(a: &PointAnalysis) -> Option<String> {
    let k = a.stats.stuck;
    let looks = a.relaxations.iter().filter(|r| r.summary.ending == Ending::Stuck);
    let unstable: u32 = looks.map(|r| r.summary.unstable_looks).sum();
    (k > 0).then(|| {
        format!(
            "{}: {k} of {} relaxations stuck at the time limit (p fell by less than a factor e over the \
             last half of the run; {unstable} jamming looks found negative curvature in them): left out of \
             tau_a and tau_a_with_partial, which may be low by as much as their decay times, unknown",
            point_name(a),
            a.stats.count
        )
    })
}

/// A point whose snapshots are closer than its steady shear's decorrelation strain: its
/// relaxations are correlated, and its errors come from groups of snapshots.
fn correlated(a: &PointAnalysis) -> Option<String> {
    if a.stats.block == Some(1) || a.relaxations.is_empty() {
        return None;
    }
    let point = point_name(a);
    let lags = format!(
        "lag-1 correlation of tau_1 {}, of z_1 {}",
        a.stats.lag1_tau1.map_or("unknown".into(), |r| format!("{r:.2}")),
        a.stats.lag1_z1.map_or("unknown".into(), |r| format!("{r:.2}"))
    );
    Some(match (a.stats.block, a.decorrelation_strain) {
        (Some(b), Some(d)) => format!(
            "{point}: snapshots {:.3} apart in strain, closer than the steady shear's decorrelation \
             strain {d:.3}: their relaxations are correlated ({lags}); errors jackknifed over groups of \
             {b} consecutive snapshots (never below the plain jackknife's)",
            a.snapshot_strain
        ),
        _ => format!(
            "{point}: the steady shear of a seed is too short to measure its decorrelation strain \
             (more than a twentieth of it), so snapshots {:.3} apart may be correlated ({lags}); {}",
            a.snapshot_strain,
            match a.seeds {
                1 => "errors as if they were independent (one seed: no grouping is possible; use more \
                      seeds or a longer shear.strain for errors that allow for it)"
                    .to_string(),
                k => format!(
                    "errors jackknifed over the {k} seeds (never below the plain jackknife's), so they \
                     hold as they are; a longer shear.strain per seed would let them be grouped in \
                     blocks of snapshots, more seeds would narrow them"
                ),
            }
        ),
    })
}

/// Where each point stands against the pipeline's targets, in grid order (summary.json
/// and `status --json`).
pub fn targets(graph: &crate::study::Graph, targets: &[crate::study::targets::PointTargets]) -> Value {
    let rows: Vec<Value> = graph
        .points
        .iter()
        .zip(targets)
        .map(|(p, t)| {
            json!({
                "model": p.id.model.name(), "n": p.id.n, "phi": p.id.phi, "gdot": p.id.gdot,
                "seeds": t.size.seeds, "snapshots_per_seed": t.size.snapshots,
                "status": t.status, "summary": t.describe(),
                "reached": t.reached().iter().map(|r| json!({
                    "quantity": r.quantity, "relative": r.relative, "error": r.error,
                    "target": r.target, "met": r.met(),
                })).collect::<Vec<_>>(),
                "predicted_from_pilot": t.pilot_prediction.map(|(s, capped)| json!({
                    "seeds": s.seeds, "snapshots_per_seed": s.snapshots, "caps_stop_short": capped,
                })),
                "history": t.history.iter().map(|(s, reached)| json!({
                    "seeds": s.seeds, "snapshots_per_seed": s.snapshots,
                    "errors": reached.iter().map(|r| (r.quantity.to_string(), json!(r.error))).collect::<serde_json::Map<_, _>>(),
                })).collect::<Vec<_>>(),
            })
        })
        .collect();
    Value::Array(rows)
}

/// Which delta z_1 every fit uses.
const DZ1: &str = "4 - 4/N' - z1, N' the disks of the rattler-free core: twice the floppy modes per disk, 0 at the most contacts an unjammed core can have; relaxations.csv also has dz1_paper = 4 - z1 (N -> infinity), larger by 4/N'";

/// tau against phi_J - phi with phi_J fitted too, or a note.
fn free(f: Option<&crate::analysis::powerlaw::CriticalFit>) -> Value {
    match f {
        Some(f) => json!({
            "phi_j": f.x_c, "phi_j_low": f.x_c_low, "phi_j_high": f.x_c_high,
            "beta": -f.law.exponent, "beta_err_at_this_phi_j": f.law.exponent_err,
            "beta_at_phi_j_low_high": [-f.exponent_range[0], -f.exponent_range[1]],
            "amplitude": f.law.amplitude, "points": f.law.points, "chi2_per_dof": f.chi2_per_dof,
        }),
        None => json!({
            "note": format!(
                "fewer than 4 densities entered, or chi^2 has no minimum for phi_J up to {} above the densest: the data do not fix phi_J",
                crate::study::fits::FREE_PHI_J_SPAN
            ),
        }),
    }
}

/// The fits as JSON, with the names of the figures drawn and the warnings.
pub(super) fn json(fits: &Fits, figures: &[String], warnings: &[String]) -> Value {
    let tau_phi: Vec<Value> = fits
        .tau_against_phi
        .iter()
        .map(|f| {
            json!({
                "model": f.model.name(), "n": f.n, "gdot": f.gdot,
                "tau": law(f.tau, "beta", true, "fewer than 3 points with data"),
                "tau_diss": law(f.tau_diss, "beta", true, "fewer than 3 points with data"),
                "tau_free_phi_j": free(f.tau_free_phi_j.as_ref()),
                "entered": f.entered,
                "rate_dependent": f.rate_dependent,
                "outside_window": f.outside_window,
                "selection": SELECTION,
            })
        })
        .collect();
    let dz_note = "fewer than 3 relaxations (or points) with 0 < dz1 < dz_max";
    let tau_dz: Vec<Value> = fits
        .tau1_against_dz1
        .iter()
        .map(|f| {
            json!({
                "model": f.model.name(),
                "individual": law(f.individual, "beta_over_uz", true, dz_note),
                "individual_paper_dz1": law(f.paper, "beta_over_uz", true, "fewer than 3 relaxations with 0 < 4 - z1 < dz_max"),
                "arithmetic_means": law(f.arithmetic_means, "beta_over_uz", true, dz_note),
                "geometric_means": law(f.geometric_means, "beta_over_uz", true, dz_note),
            })
        })
        .collect();
    let f_tau: Vec<Value> = fits
        .f_tau
        .iter()
        .map(|f| {
            json!({
                "model": f.model.name(), "phi": f.phi, "gdot": f.gdot,
                "law": law(f.law, "beta_over_uz", true, "fewer than 3 relaxations with dz1 > 0"),
            })
        })
        .collect();
    let n_note = "fewer than 3 system sizes with data";
    let spreads: Vec<Value> = fits
        .spreads_against_n
        .iter()
        .map(|f| {
            json!({
                "model": f.model.name(), "phi": f.phi, "gdot": f.gdot,
                "s_z1": law(f.s_z1, "exponent", false, n_note),
                "s_tau1_rel": law(f.s_tau1_rel, "exponent", false, n_note),
                "s_tau1_over_f_tau": law(f.s_tau1_over_f_tau, "exponent", false, n_note),
            })
        })
        .collect();
    json!({
        "beta_window": fits.beta_window,
        "phi_j": fits.phi_j,
        "dz_max": fits.dz_max,
        "tau_against_phi_j_minus_phi": tau_phi,
        "dz1": DZ1,
        "tau1_against_dz1": tau_dz,
        "f_tau": f_tau,
        "f_tau_note": "fitted per (model, phi, gdot) over every N, whatever dz1; the spreads scale by the one of their (model, phi, gdot); the paper's f_tau is fitted at phi = 0.838 (N = 1024-65536, gdot -> 0)",
        "spreads_against_n": spreads,
        "cd_over_rd_at_equal_dz1": ratio(fits.cd_over_rd_at_equal_dz1.as_ref(), fits.dz_max),
        "figures": figures,
        "warnings": warnings,
    })
}

/// A power law with its exponent under `name` (negated when `negate`: tau ~ x^-beta is
/// reported as beta), or a note saying why there is none.
fn law(f: Option<PowerLaw>, name: &str, negate: bool, note: &str) -> Value {
    let Some(f) = f else {
        return json!({ "note": note });
    };
    let mut v = json!({
        "amplitude": f.amplitude, "points": f.points, "chi2_per_dof": f.chi2_per_dof,
        "x_min": f.x_min, "x_max": f.x_max,
    });
    v[name] = json!(if negate { -f.exponent } else { f.exponent });
    v[format!("{name}_err")] = json!(f.exponent_err);
    // The independent groups behind the error (absent: the points taken as independent).
    if let Some(g) = f.groups {
        v["error_groups"] = json!(g);
    }
    v
}

/// CD's tau_1 over RD's at equal delta z_1, with the common beta/u_z, or a note.
fn ratio(f: Option<&CommonExponent>, dz_max: f64) -> Value {
    match f {
        Some(f) => json!({
            "ratio": f.ratio, "ratio_err": f.ratio_err,
            "slope": -f.exponent, "slope_err": f.exponent_err,
            "points_rd": f.points[0], "points_cd": f.points[1], "dz_max": dz_max,
            "error_groups": f.groups,
            "dz1_range_rd": f.x_ranges[0], "dz1_range_cd": f.x_ranges[1],
        }),
        None => json!({
            "note": "needs 2 or more RD and CD relaxations each with 0 < dz1 < dz_max",
            "dz_max": dz_max,
        }),
    }
}
