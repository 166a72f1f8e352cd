//! The study's figures from its points and fits: tau and tau_diss against phi_J - phi,
//! tau and A_p eta_p against phi, tau_1 against delta z_1, geometric against arithmetic
//! means, z_1 against z_1^start, and the spreads against N. A figure whose data the study
//! lacks is not drawn; summary.json lists the figures that were.

use super::cost;
use super::points::{Point, relax_stats};
use crate::analysis::stats::Estimate;
use crate::physics::Model;
use crate::report::figures::{Figure, FitLine, Series};
use crate::study::graph::Graph;
use serde_json::Value;

/// The paper's A_p: tau -> A_p eta_p as gdot -> 0.
const A_P: f64 = 36.0;

/// The figures the study's data support.
pub(super) fn figures(graph: &Graph, points: &[Point], summary: &Value) -> Vec<Figure> {
    let phi_j = graph.analysis.phi_j.0;
    [
        tau_against_phi(points, summary, phi_j, "tau"),
        tau_against_phi(points, summary, phi_j, "tau_diss"),
        tau_and_eta_p(points),
        tau1_against_dz1(points, summary),
        means(points),
        z1_against_start(points),
        spreads(points, summary),
        error_against_work(points, false),
        error_against_work(points, true),
    ]
    .into_iter()
    .flatten()
    .filter(|f| f.series.iter().any(|s| !s.points.is_empty()))
    .collect()
}

fn point(x: f64, e: Option<Estimate>) -> Option<(f64, f64, Option<f64>)> {
    e.map(|e| (x, e.value, e.error))
}

/// Groups of points by a key, in first-appearance order.
fn groups<K: PartialEq + Copy>(points: &[Point], key: impl Fn(&Point) -> K) -> Vec<(K, Vec<&Point>)> {
    let mut out: Vec<(K, Vec<&Point>)> = Vec::new();
    for p in points {
        let k = key(p);
        match out.iter_mut().find(|(g, _)| *g == k) {
            Some((_, v)) => v.push(p),
            None => out.push((k, vec![p])),
        }
    }
    out
}

/// A fit line from a summary.json entry with amplitude, x range and the exponent under
/// `exponent_key` (negated when `negate`, for beta-style entries).
fn fit_line(entry: &Value, exponent_key: &str, negate: bool, label: String, of_series: usize) -> Option<FitLine> {
    let exponent = entry[exponent_key].as_f64()?;
    let err = entry[format!("{exponent_key}_err")].as_f64().unwrap_or(f64::NAN);
    Some(FitLine {
        label: format!("{label} = {exponent:.2} ± {err:.2}"),
        amplitude: entry["amplitude"].as_f64()?,
        exponent: if negate { -exponent } else { exponent },
        x_min: entry["x_min"].as_f64()?,
        x_max: entry["x_max"].as_f64()?,
        of_series: Some(of_series),
    })
}

fn tau_against_phi(points: &[Point], summary: &Value, phi_j: f64, which: &str) -> Option<Figure> {
    let mut series = Vec::new();
    let mut fits = Vec::new();
    for ((model, n, gdot), at) in groups(points, |p| (p.model, p.n, p.gdot.to_bits())) {
        let gdot = f64::from_bits(gdot);
        let pts = at
            .iter()
            .filter(|p| p.phi < phi_j)
            .filter_map(|p| {
                let e = match which {
                    "tau" => relax_stats(&p.relax).tau_a,
                    _ => Some(p.derived().tau_diss),
                };
                point(phi_j - p.phi, e)
            })
            .collect();
        let tag = format!("{} N={n} gdot={gdot:e}", model.name());
        series.push(Series {
            label: tag.clone(),
            points: pts,
            line: false,
            ..Default::default()
        });
        let entry = summary["tau_against_phi_j_minus_phi"].as_array().and_then(|a| {
            a.iter()
                .find(|f| f["model"] == model.name() && f["n"] == n && f["gdot"].as_f64() == Some(gdot))
        });
        if let Some(entry) = entry {
            fits.extend(fit_line(
                &entry[which],
                "beta",
                true,
                format!("{tag}: β"),
                series.len() - 1,
            ));
        }
    }
    let symbol = if which == "tau" { "τ" } else { "τ_diss" };
    Some(Figure {
        name: format!("{which}_against_phi"),
        title: format!("{symbol} against φ_J − φ (φ_J = {phi_j})"),
        x_label: "φ_J − φ".into(),
        y_label: symbol.into(),
        log_x: true,
        log_y: true,
        series,
        fits,
        diagonal: false,
    })
}

fn tau_and_eta_p(points: &[Point]) -> Option<Figure> {
    let mut series = Vec::new();
    // One colour per system: tau as discs, A_p eta_p as open circles.
    for (k, ((model, n, gdot), at)) in groups(points, |p| (p.model, p.n, p.gdot.to_bits()))
        .into_iter()
        .enumerate()
    {
        let tag = format!("{} N={n} gdot={:e}", model.name(), f64::from_bits(gdot));
        series.push(Series {
            label: format!("τ, {tag}"),
            points: at
                .iter()
                .filter_map(|p| point(p.phi, relax_stats(&p.relax).tau_a))
                .collect(),
            colour: Some(k),
            ..Default::default()
        });
        series.push(Series {
            label: format!("{A_P} η_p, {tag}"),
            points: at
                .iter()
                .map(|p| {
                    let e = p.derived().eta_p;
                    (p.phi, A_P * e.value, e.error.map(|x| A_P * x))
                })
                .collect(),
            colour: Some(k),
            hollow: true,
            ..Default::default()
        });
    }
    Some(Figure {
        name: "tau_and_eta_p_against_phi".into(),
        title: format!("τ and A_p η_p (A_p = {A_P}, the paper's) against φ"),
        x_label: "φ".into(),
        y_label: "τ, A_p η_p".into(),
        log_x: false,
        log_y: true,
        series,
        fits: vec![],
        diagonal: false,
    })
}

fn tau1_against_dz1(points: &[Point], summary: &Value) -> Option<Figure> {
    let mut series = Vec::new();
    let mut fits = Vec::new();
    for (model, at) in groups(points, |p| p.model) {
        let pts = at
            .iter()
            .flat_map(|p| p.relax.iter())
            .filter(|s| !s.jammed)
            .filter_map(|s| Some((s.dz1.filter(|d| *d > 0.0)?, s.tau1?, None)))
            .collect();
        series.push(Series {
            label: format!("{} relaxations", model.name()),
            points: pts,
            line: false,
            ..Default::default()
        });
        if let Some(entry) = entry_for(summary, "tau1_against_dz1", model) {
            fits.extend(fit_line(
                &entry["individual"],
                "beta_over_uz",
                true,
                format!("{}: β/u_z", model.name()),
                series.len() - 1,
            ));
        }
    }
    Some(Figure {
        name: "tau1_against_dz1".into(),
        title: "τ₁ against δz₁ = 4 − z₁".into(),
        x_label: "δz₁".into(),
        y_label: "τ₁".into(),
        log_x: true,
        log_y: true,
        series,
        fits,
        diagonal: false,
    })
}

fn entry_for<'a>(summary: &'a Value, key: &str, model: Model) -> Option<&'a Value> {
    summary[key].as_array()?.iter().find(|f| f["model"] == model.name())
}

fn means(points: &[Point]) -> Option<Figure> {
    let pts: Vec<(f64, f64, Option<f64>)> = points
        .iter()
        .filter_map(|p| {
            let r = relax_stats(&p.relax);
            let (a, g) = (r.tau_a?, r.tau_g?);
            Some((a.value, g.value, g.error))
        })
        .collect();
    Some(Figure {
        name: "geometric_against_arithmetic_means".into(),
        title: "Geometric against arithmetic mean of τ₁ per point".into(),
        x_label: "τ_a".into(),
        y_label: "τ_g".into(),
        log_x: true,
        log_y: true,
        series: vec![Series {
            label: "points".into(),
            points: pts,
            line: false,
            ..Default::default()
        }],
        fits: vec![],
        diagonal: true,
    })
}

fn z1_against_start(points: &[Point]) -> Option<Figure> {
    let series = groups(points, |p| p.model)
        .into_iter()
        .map(|(model, at)| Series {
            label: format!("{} relaxations", model.name()),
            points: at
                .iter()
                .flat_map(|p| p.relax.iter())
                .filter_map(|s| Some((s.z1_start?, s.z1?, None)))
                .collect(),
            line: false,
            ..Default::default()
        })
        .collect();
    Some(Figure {
        name: "z1_against_z1_start".into(),
        title: "z₁ of the relaxed state against z₁ of the snapshot".into(),
        x_label: "z₁ start".into(),
        y_label: "z₁".into(),
        log_x: false,
        log_y: false,
        series,
        fits: vec![],
        diagonal: true,
    })
}

fn spreads(points: &[Point], summary: &Value) -> Option<Figure> {
    let fits_of = summary["spreads_against_n"].as_array()?;
    let mut series = Vec::new();
    let mut fits = Vec::new();
    for entry in fits_of {
        let (phi, gdot) = (entry["phi"].as_f64()?, entry["gdot"].as_f64()?);
        let model = entry["model"].as_str()?;
        let at: Vec<&Point> = points
            .iter()
            .filter(|p| p.model.name() == model && p.phi == phi && p.gdot == gdot)
            .collect();
        for (what, symbol) in [("s_z1", "s(z₁)"), ("s_tau1_rel", "s(τ₁)/τ_a")] {
            let pts = at
                .iter()
                .filter_map(|p| {
                    let r = relax_stats(&p.relax);
                    point(p.n as f64, if what == "s_z1" { r.s_z1 } else { r.s_tau1_rel })
                })
                .collect();
            series.push(Series {
                label: format!("{symbol} {model} φ={phi}"),
                points: pts,
                line: false,
                ..Default::default()
            });
            fits.extend(fit_line(
                &entry[what],
                "exponent",
                false,
                format!("{symbol} {model} φ={phi}: exponent"),
                series.len() - 1,
            ));
        }
    }
    Some(Figure {
        name: "spreads_against_n".into(),
        title: "Spreads of z₁ and τ₁ against N".into(),
        x_label: "N".into(),
        y_label: "spread".into(),
        log_x: true,
        log_y: true,
        series,
        fits,
        diagonal: false,
    })
}

/// How the error of tau_a shrinks as relaxations are added, against the work they cost
/// (see `cost`): in particle-steps, which every run reproduces, or in CPU seconds as
/// measured (`error_against_cpu_time`, which differs between runs like timings.csv). An
/// error falling as the inverse square root of the work is a line of slope -1/2.
fn error_against_work(points: &[Point], seconds: bool) -> Option<Figure> {
    let series: Vec<Series> = points
        .iter()
        .filter_map(|p| {
            let steps = cost::steps(p);
            let pts: Option<Vec<_>> = steps
                .iter()
                .map(|s| {
                    let x = if seconds { s.cpu_seconds? } else { s.particle_steps };
                    Some((x, s.tau_a_err / s.tau_a, None))
                })
                .collect();
            let pts = pts?;
            (pts.len() >= 2).then(|| Series {
                label: format!("{} N={} phi={} gdot={:e}", p.model.name(), p.n, p.phi, p.gdot),
                points: pts,
                line: true,
                ..Default::default()
            })
        })
        .collect();
    if series.is_empty() {
        return None;
    }
    let (name, x_label) = if seconds {
        (
            "error_against_cpu_time",
            "CPU seconds (shear share + relaxations so far)",
        )
    } else {
        (
            "error_against_cost",
            "particle-steps (shear share + relaxations so far)",
        )
    };
    Some(Figure {
        name: name.into(),
        title: "Relative error of τ_a against the work spent".into(),
        x_label: x_label.into(),
        y_label: "error of τ_a / τ_a".into(),
        log_x: true,
        log_y: true,
        series,
        fits: vec![],
        diagonal: false,
    })
}
