//! `summary.json`: the study's fits (as stored by its fit stage) and the figures drawn.

use crate::analysis::powerlaw::{CommonExponent, PowerLaw};
use crate::study::fits::Fits;
use serde_json::{Value, json};

/// What the lists of a fit against phi_J - phi mean, and what they cannot show.
const SELECTION: &str = "entered: below phi_J (imposed, not fitted), inside beta_window, with a tau_a that has an error, and within 2 combined standard errors of tau_a at the adjacent rate: with errors of 10-40 % that is a failure to detect a rate dependence, not a demonstration of its absence. rate_dependent: beyond 2 standard errors. A density in no list has too few measured relaxations for an error.";

/// The fits as JSON, with the names of the figures drawn.
pub(super) fn json(fits: &Fits, figures: &[String]) -> Value {
    let tau_phi: Vec<Value> = fits
        .tau_against_phi
        .iter()
        .map(|f| {
            json!({
                "model": f.model.name(), "n": f.n, "gdot": f.gdot,
                "tau": law(f.tau, "beta", true, "fewer than 3 points with data"),
                "tau_diss": law(f.tau_diss, "beta", true, "fewer than 3 points with data"),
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
                "f_tau": law(f.f_tau, "beta_over_uz", true, "fewer than 3 relaxations with dz1 > 0"),
                "arithmetic_means": law(f.arithmetic_means, "beta_over_uz", true, dz_note),
                "geometric_means": law(f.geometric_means, "beta_over_uz", true, dz_note),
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
        "tau1_against_dz1": tau_dz,
        "spreads_against_n": spreads,
        "cd_over_rd_at_equal_dz1": ratio(fits.cd_over_rd_at_equal_dz1.as_ref(), fits.dz_max),
        "figures": figures,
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
    v
}

/// CD's tau_1 over RD's at equal delta z_1, with the common beta/u_z, or a note.
fn ratio(f: Option<&CommonExponent>, dz_max: f64) -> Value {
    match f {
        Some(f) => json!({
            "ratio": f.ratio, "ratio_err": f.ratio_err,
            "slope": -f.exponent, "slope_err": f.exponent_err,
            "points_rd": f.points[0], "points_cd": f.points[1], "dz_max": dz_max,
        }),
        None => json!({
            "note": "needs 2 or more RD and CD relaxations each with 0 < dz1 < dz_max",
            "dz_max": dz_max,
        }),
    }
}
