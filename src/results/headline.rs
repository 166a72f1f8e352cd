//! The headline numbers of a study beside the paper's, each with both regimes: what
//! `run` prints at its end and summary.json keeps under `headline`. A row is there only
//! when the study measured it; the paper's value and regime come from its text (Olsson
//! 2015, N = 65536, shear rates down to 1e-9), and the two are different regimes unless
//! the study reaches the paper's.

use crate::analysis::powerlaw::PowerLaw;
use crate::analysis::stats::Estimate;
use crate::physics::Model;
use crate::report::{human, with_error};
use crate::study::fits::Fits;
use crate::study::point::PointAnalysis;
use serde_json::{Value, json};

/// One headline number of the study beside the paper's.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub quantity: String,
    pub value: f64,
    pub error: Option<f64>,
    /// N, densities and rate of the study's number.
    pub regime: String,
    pub paper: f64,
    pub paper_regime: &'static str,
    /// How the relaxations behind the number ended, where it rests on relaxations: so
    /// that a reader sees what was left out where the number is.
    pub relaxations: Option<Counts>,
}

/// The relaxations of the points a headline number rests on, by how they ended.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counts {
    pub count: usize,
    /// With a tau_1 in the means (those unfinished at the last limit with their window
    /// measured among them).
    pub fitted: usize,
    pub fitted_unfinished: usize,
    /// Continued past their first time limit.
    pub extended: usize,
    /// Unfinished at the last limit without a fit of the window: in no mean.
    pub censored: usize,
    pub stuck: usize,
    pub refused: usize,
    pub jammed: usize,
}

impl Counts {
    /// Summed over `points`.
    pub fn of<'a>(points: impl Iterator<Item = &'a PointAnalysis>) -> Counts {
        let mut c = Counts::default();
        for p in points {
            let s = &p.stats;
            c.count += s.count;
            c.fitted += s.fitted;
            c.fitted_unfinished += s.fitted_unfinished;
            c.extended += s.extended;
            c.censored += s.unfinished;
            c.stuck += s.stuck;
            c.jammed += s.jammed;
            c.refused += s.count - s.jammed - s.unfinished - s.stuck - s.fitted;
        }
        c
    }

    /// "105 of 108 fitted (2 unfinished); 4 extended, 2 refused": the categories that
    /// are not empty.
    pub fn describe(&self) -> String {
        let mut text = format!("{} of {} fitted", self.fitted, self.count);
        if self.fitted_unfinished > 0 {
            text += &format!(" ({} unfinished)", self.fitted_unfinished);
        }
        let rest: Vec<String> = [
            (self.extended, "extended"),
            (self.censored, "censored"),
            (self.stuck, "stuck"),
            (self.refused, "refused"),
            (self.jammed, "jammed"),
        ]
        .into_iter()
        .filter(|(k, _)| *k > 0)
        .map(|(k, what)| format!("{k} {what}"))
        .collect();
        if !rest.is_empty() {
            text += &format!("; {}", rest.join(", "));
        }
        text
    }
}

const PAPER_BETA_TAU: f64 = 2.71;
const PAPER_BETA_TAU_DISS: f64 = 2.78;
const PAPER_BETA_TAU_REGIME: &str = "N=65536, phi_J-phi<0.006, gdot->0, phi_J=0.8433";
const PAPER_BETA_UZ_RD: f64 = 2.69;
const PAPER_BETA_UZ_CD: f64 = 2.63;
const PAPER_BETA_UZ_REGIME: &str = "N=65536, relaxations with 4-z_1<0.08 (RD: 1625 of 2719)";
const PAPER_A_P: f64 = 36.0;
const PAPER_A_P_REGIME: &str = "N=65536, gdot->0";
const PAPER_CD_OVER_RD: f64 = 1.5;
const PAPER_CD_OVER_RD_REGIME: &str = "N=65536, equal 4-z_1";

/// The rows the study supports, RD before CD.
pub fn rows(points: &[&PointAnalysis], fits: &Fits) -> Vec<Row> {
    let mut out = Vec::new();
    for model in [Model::Rd, Model::Cd] {
        out.extend(beta_rows(points, fits, model));
        out.extend(beta_over_uz(points, fits, model, false));
        out.extend(beta_over_uz(points, fits, model, true));
        out.extend(a_p(points, model));
    }
    out.extend(cd_over_rd(points, fits));
    out
}

/// beta from tau and from tau_diss, at the largest N and then the lowest rate that has a
/// fit (the regime nearest the paper's).
fn beta_rows(points: &[&PointAnalysis], fits: &Fits, model: Model) -> Vec<Row> {
    let best = fits
        .tau_against_phi
        .iter()
        .filter(|f| f.model == model && f.tau.is_some())
        .max_by(|a, b| a.n.cmp(&b.n).then(b.gdot.total_cmp(&a.gdot)));
    let Some(f) = best else { return Vec::new() };
    let regime = |law: &PowerLaw| {
        format!(
            "N={}, phi_J-phi={}-{}, gdot={:e}, phi_J={} imposed",
            f.n,
            human(law.x_min),
            human(law.x_max),
            f.gdot,
            fits.phi_j
        )
    };
    // The densities the fit entered, whose tau_a it rests on.
    let entered = (points.iter().copied())
        .filter(|p| p.id.model == model && p.id.n == f.n && p.id.gdot == f.gdot && f.entered.contains(&p.id.phi));
    let relaxations = Some(Counts::of(entered));
    let mut out = Vec::new();
    for (quantity, law, paper) in [
        (name(model, "beta from tau"), f.tau.as_ref(), PAPER_BETA_TAU),
        (
            name(model, "beta from tau_diss"),
            f.tau_diss.as_ref(),
            PAPER_BETA_TAU_DISS,
        ),
    ] {
        if let Some(law) = law {
            out.push(Row {
                quantity,
                value: -law.exponent,
                error: Some(law.exponent_err),
                regime: regime(law),
                paper,
                paper_regime: PAPER_BETA_TAU_REGIME,
                relaxations,
            });
        }
    }
    out
}

/// beta/u_z from the individual relaxations with 0 < delta z_1 < dz_max: the finite-N
/// delta z_1, or (`paper_dz`) the paper's 4 - z_1, whose window holds other relaxations.
fn beta_over_uz(points: &[&PointAnalysis], fits: &Fits, model: Model, paper_dz: bool) -> Option<Row> {
    let fit = fits.dz_fit(model)?;
    let law = if paper_dz {
        fit.paper.as_ref()?
    } else {
        fit.individual.as_ref()?
    };
    let ns = sizes(points, model);
    let paper = if model == Model::Rd {
        PAPER_BETA_UZ_RD
    } else {
        PAPER_BETA_UZ_CD
    };
    Some(Row {
        quantity: name(model, if paper_dz { "beta/u_z over 4-z_1" } else { "beta/u_z" }),
        value: -law.exponent,
        error: Some(law.exponent_err),
        regime: format!(
            "N={ns}, {} relaxations{}, {} in {}-{}",
            law.points,
            law.groups.map_or(String::new(), |g| format!(" in {g} groups")),
            if paper_dz { "4-z_1" } else { "dz1=4-4/N'-z_1" },
            human(law.x_min),
            human(law.x_max)
        ),
        paper,
        paper_regime: PAPER_BETA_UZ_REGIME,
        relaxations: Some(Counts::of(points.iter().copied().filter(|p| p.id.model == model))),
    })
}

/// tau / eta_p at the lowest rate and, there, the lowest density with a value: the point
/// nearest the gdot -> 0 limit in which the paper's A_p holds.
fn a_p(points: &[&PointAnalysis], model: Model) -> Option<Row> {
    let (p, e): (&PointAnalysis, Estimate) = points
        .iter()
        .filter(|p| p.id.model == model)
        .filter_map(|p| p.tau_over_eta_p.map(|e| (*p, e)))
        .min_by(|(a, _), (b, _)| {
            (a.id.gdot.total_cmp(&b.id.gdot))
                .then(b.id.n.cmp(&a.id.n))
                .then(a.id.phi.total_cmp(&b.id.phi))
        })?;
    Some(Row {
        quantity: name(model, "tau/eta_p"),
        value: e.value,
        error: e.error,
        regime: format!("N={}, phi={}, gdot={:e}", p.id.n, p.id.phi, p.id.gdot),
        paper: PAPER_A_P,
        paper_regime: PAPER_A_P_REGIME,
        relaxations: Some(Counts::of(std::iter::once(p))),
    })
}

/// CD tau_1 over RD tau_1 at equal delta z_1: said so only where the two delta z_1
/// ranges overlap; otherwise the ratio is the common power law's extrapolation between
/// them, and the row says that and both ranges.
fn cd_over_rd(points: &[&PointAnalysis], fits: &Fits) -> Option<Row> {
    let c = fits.cd_over_rd_at_equal_dz1.as_ref()?;
    let [rd, cd] = c.x_ranges;
    let overlap = rd[0] <= cd[1] && cd[0] <= rd[1];
    let range = |r: [f64; 2]| format!("{}-{}", human(r[0]), human(r[1]));
    // How many of each model lie where both have relaxations: the comparison at equal
    // delta z_1 rests on those, the rest on the common exponent.
    let common = [rd[0].max(cd[0]), rd[1].min(cd[1])];
    let inside = |model: Model| {
        (points.iter().filter(|p| p.id.model == model))
            .flat_map(|p| p.measured())
            .filter(|s| s.tau1.is_some() && s.dz1.is_some_and(|d| d >= common[0] && d <= common[1]))
            .count()
    };
    let tail = match overlap {
        true => format!(
            "; overlap {}: {} RD, {} CD",
            range(common),
            inside(Model::Rd),
            inside(Model::Cd)
        ),
        false => ": no overlap".into(),
    };
    Some(Row {
        quantity: if overlap {
            "CD/RD tau_1 at equal dz1".into()
        } else {
            "CD/RD tau_1 (dz1 apart)".into()
        },
        value: c.ratio,
        error: Some(c.ratio_err),
        regime: format!(
            "{} RD, dz1 {}; {} CD, dz1 {}{tail}",
            c.points[0],
            range(rd),
            c.points[1],
            range(cd)
        ),
        paper: PAPER_CD_OVER_RD,
        paper_regime: PAPER_CD_OVER_RD_REGIME,
        relaxations: Some(Counts::of(points.iter().copied())),
    })
}

fn name(model: Model, what: &str) -> String {
    format!("{what} ({})", model.name().to_uppercase())
}

/// The system sizes of a model's points, as `256` or `128-1024`.
fn sizes(points: &[&PointAnalysis], model: Model) -> String {
    let ns: Vec<usize> = points.iter().filter(|p| p.id.model == model).map(|p| p.id.n).collect();
    match (ns.iter().min(), ns.iter().max()) {
        (Some(a), Some(b)) if a == b => a.to_string(),
        (Some(a), Some(b)) => format!("{a}-{b}"),
        _ => String::new(),
    }
}

/// The rows for summary.json.
pub fn json(rows: &[Row]) -> Value {
    Value::Array(
        rows.iter()
            .map(|r| {
                let mut v = json!({
                    "quantity": r.quantity, "value": r.value, "error": r.error, "regime": r.regime,
                    "paper": r.paper, "paper_regime": r.paper_regime,
                });
                if let Some(c) = r.relaxations {
                    v["relaxations"] = json!({
                        "count": c.count, "fitted": c.fitted, "fitted_unfinished": c.fitted_unfinished,
                        "extended": c.extended, "censored": c.censored, "stuck": c.stuck,
                        "refused": c.refused, "jammed": c.jammed,
                    });
                }
                v
            })
            .collect(),
    )
}

/// The rows as lines for a terminal of 80 columns: the two numbers on one line, each
/// regime on its own; nothing without rows.
pub fn lines(rows: &[Row]) -> Vec<String> {
    if rows.is_empty() {
        return Vec::new();
    }
    let mut out = vec!["headline (this study beside the paper; the regimes differ unless they match):".to_string()];
    for r in rows {
        let value = match r.error {
            Some(e) => with_error(r.value, e),
            None => human(r.value),
        };
        out.push(format!("  {:<26} {:<16} paper {}", r.quantity, value, human(r.paper)));
        out.extend(wrapped(&r.regime, "      here:  ", 80));
        if let Some(c) = r.relaxations {
            out.extend(wrapped(&format!("relaxations {}", c.describe()), &" ".repeat(13), 80));
        }
        out.push(format!("      paper: {}", r.paper_regime));
    }
    out
}

/// `text` after `lead`, broken at spaces into lines of at most `width` columns (the lines
/// after the first indented as far as the lead).
fn wrapped(text: &str, lead: &str, width: usize) -> Vec<String> {
    let mut out = Vec::new();
    let mut line = lead.to_string();
    for word in text.split(' ') {
        if line.len() + word.len() + 1 > width && line.trim().len() > lead.trim().len() {
            out.push(line);
            line = " ".repeat(lead.len());
        }
        if !line.trim().is_empty() && !line.ends_with(' ') {
            line.push(' ');
        }
        line.push_str(word);
    }
    out.push(line);
    out
}

#[cfg(test)]
mod tests;
