//! The study's figures from its points and fits: tau and tau_diss against phi_J - phi,
//! tau and A_p eta_p against phi, tau_1 against delta z_1, geometric against arithmetic
//! means, z_1 against z_1^start, and the spreads against N. A figure whose data the study
//! lacks is not drawn; summary.json lists the figures that were.

use super::headline::Counts;
use super::{PointResult, cost};
use crate::analysis::powerlaw::PowerLaw;
use crate::analysis::stats::Estimate;
use crate::physics::Model;
use crate::report::figures::{Figure, FitLine, Series};
use crate::study::fits::Fits;
use crate::study::point::PointAnalysis;

/// The paper's A_p: tau -> A_p eta_p as gdot -> 0.
const A_P: f64 = 36.0;

/// The figures the study's data support.
pub(super) fn figures(results: &[PointResult], fits: &Fits) -> Vec<Figure> {
    let points: Vec<&PointAnalysis> = results.iter().map(|r| &r.analysis).collect();
    let points = points.as_slice();
    [
        tau_against_phi(points, fits, Which::Tau),
        tau_against_phi(points, fits, Which::TauDiss),
        tau_and_eta_p(points),
        tau1_against_dz1(points, fits),
        cd_against_rd_at_equal_dz1(points, fits),
        means(points),
        z1_against_start(points),
        spreads(points, fits),
        error_against_work(results, false),
        error_against_work(results, true),
    ]
    .into_iter()
    .flatten()
    .filter(|f| f.series.iter().any(|s| !s.points.is_empty()))
    .collect()
}

/// The density symbol (DejaVu Sans draws it open, as physics texts do, not as a capital).
pub(super) const PHI: &str = "φ";

/// A shear rate typeset for a legend: `γ̇ = 10^{−4}`, `2×10^{−5}` (raised by the figure's
/// text).
fn rate(gdot: f64) -> String {
    let k = gdot.log10().floor() as i32;
    let m = gdot / 10f64.powi(k);
    let (m, k) = if (m - 10.0).abs() < 1e-9 { (1.0, k + 1) } else { (m, k) };
    let power = format!("10^{{{}}}", k.to_string().replace('-', "−"));
    if (m - 1.0).abs() < 1e-9 {
        format!("γ̇={power}")
    } else {
        format!("γ̇={}×{power}", crate::report::human(m))
    }
}

/// A legend's name for a group of points, in one vocabulary: `RD N=256 φ=0.82 γ̇=10^{−4}`
/// (the parts the group has).
pub(super) fn tag(model: Model, n: Option<usize>, phi: Option<f64>, gdot: Option<f64>) -> String {
    let mut out = model.name().to_uppercase();
    if let Some(n) = n {
        out += &format!(" N={n}");
    }
    if let Some(phi) = phi {
        out += &format!(" {PHI}={}", crate::report::density(phi));
    }
    if let Some(g) = gdot {
        out += &format!(" {}", rate(g));
    }
    out
}

fn point(x: f64, e: Option<Estimate>) -> Option<(f64, f64, Option<f64>)> {
    e.map(|e| (x, e.value, e.error))
}

/// Groups of points by a key, in first-appearance order.
fn groups<'a, K: PartialEq + Copy>(
    points: &[&'a PointAnalysis],
    key: impl Fn(&PointAnalysis) -> K,
) -> Vec<(K, Vec<&'a PointAnalysis>)> {
    let mut out: Vec<(K, Vec<&PointAnalysis>)> = Vec::new();
    for &p in points {
        let k = key(p);
        match out.iter_mut().find(|(g, _)| *g == k) {
            Some((_, v)) => v.push(p),
            None => out.push((k, vec![p])),
        }
    }
    out
}

/// The line of a power-law fit, labelled with its exponent (negated when `negate`, as
/// beta is for tau ~ x^-beta); None when the fit has no finite line.
fn fit_line(f: Option<&PowerLaw>, negate: bool, label: String, of_series: usize) -> Option<FitLine> {
    let f = f?;
    if ![f.exponent, f.amplitude, f.x_min, f.x_max]
        .iter()
        .all(|v| v.is_finite())
    {
        return None;
    }
    let shown = if negate { -f.exponent } else { f.exponent };
    Some(FitLine {
        label: format!("{label} = {shown:.2} ± {:.2} ({} points)", f.exponent_err, f.points),
        amplitude: f.amplitude,
        exponent: f.exponent,
        x_min: f.x_min,
        x_max: f.x_max,
        of_series: Some(of_series),
        dashed: false,
    })
}

/// tau_a or tau_diss.
#[derive(Clone, Copy, PartialEq)]
enum Which {
    Tau,
    TauDiss,
}

fn tau_against_phi(points: &[&PointAnalysis], fits: &Fits, which: Which) -> Option<Figure> {
    let phi_j = fits.phi_j;
    let mut series = Vec::new();
    let mut lines = Vec::new();
    for ((model, n, gdot), at) in groups(points, |p| (p.id.model, p.id.n, p.id.gdot.to_bits())) {
        let gdot = f64::from_bits(gdot);
        let pts = at
            .iter()
            .filter(|p| p.id.phi < phi_j)
            .filter_map(|p| {
                let e = match which {
                    Which::Tau => p.stats.tau_a,
                    Which::TauDiss => Some(p.derived.tau_diss),
                };
                point(phi_j - p.id.phi, e)
            })
            .collect();
        let tag = tag(model, Some(n), None, Some(gdot));
        let label = match which {
            // tau_a is a mean over the fitted relaxations: say what was left out.
            Which::Tau => format!("{tag}: {}", Counts::of(at.iter().copied()).describe()),
            Which::TauDiss => tag.clone(),
        };
        series.push(Series {
            label,
            points: pts,
            line: false,
            ..Default::default()
        });
        if let Some(f) = fits.phi_fit(model, n, gdot) {
            let law = if which == Which::Tau { &f.tau } else { &f.tau_diss };
            lines.extend(fit_line(law.as_ref(), true, format!("{tag}: β"), series.len() - 1));
        }
    }
    let (name, symbol, unit) = match which {
        Which::Tau => ("tau", "τ", "τ / τ₀"),
        Which::TauDiss => ("tau_diss", "τ_{diss}", "τ_{diss} / τ₀"),
    };
    Some(Figure {
        name: format!("{name}_against_phi"),
        title: format!("{symbol} against φ_J − φ (φ_J = {phi_j})"),
        x_label: "φ_J − φ".into(),
        y_label: unit.into(),
        log_x: true,
        log_y: true,
        series,
        fits: lines,
        diagonal: false,
    })
}

fn tau_and_eta_p(points: &[&PointAnalysis]) -> Option<Figure> {
    let mut series = Vec::new();
    // One colour per system: tau as discs, A_p eta_p as open circles.
    for (k, ((model, n, gdot), at)) in groups(points, |p| (p.id.model, p.id.n, p.id.gdot.to_bits()))
        .into_iter()
        .enumerate()
    {
        let tag = tag(model, Some(n), None, Some(f64::from_bits(gdot)));
        series.push(Series {
            label: format!("τ, {tag}"),
            points: at.iter().filter_map(|p| point(p.id.phi, p.stats.tau_a)).collect(),
            colour: Some(k),
            ..Default::default()
        });
        series.push(Series {
            label: format!("{A_P} η_p, {tag}"),
            points: at
                .iter()
                .map(|p| {
                    let e = p.derived.eta_p;
                    (p.id.phi, A_P * e.value, e.error.map(|x| A_P * x))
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
        y_label: "τ / τ₀, A_p η_p / (ε τ₀ / d_s²)".into(),
        log_x: false,
        log_y: true,
        series,
        fits: vec![],
        diagonal: false,
    })
}

fn tau1_against_dz1(points: &[&PointAnalysis], fits: &Fits) -> Option<Figure> {
    let mut series = Vec::new();
    let mut lines = Vec::new();
    let mut unfitted = Vec::new();
    for (model, of_model) in groups(points, |p| p.id.model) {
        // One series per N, phi and (where the model has several) rate, in colour and
        // marker; the model's fit in the first's colour.
        let first = series.len();
        let rates = groups(&of_model, |p| p.id.gdot.to_bits()).len();
        for ((n, phi, gdot), at) in groups(&of_model, |p| (p.id.n, p.id.phi, p.id.gdot.to_bits())) {
            let pts = at
                .iter()
                .flat_map(|p| p.measured())
                .filter_map(|s| Some((s.dz1.filter(|d| *d > 0.0)?, s.tau1?, None)))
                .collect();
            let colour = series.len();
            let tag = tag(model, Some(n), Some(phi), (rates > 1).then_some(f64::from_bits(gdot)));
            series.push(Series {
                label: format!("{tag}: {}", Counts::of(at.iter().copied()).describe()),
                points: pts,
                line: false,
                colour: Some(colour),
                ..Default::default()
            });
            // Censored relaxations, at their partial tau_1 (an estimate): shown, not fitted.
            let partial: Vec<_> = at
                .iter()
                .flat_map(|p| p.unfinished())
                .filter_map(|s| Some((s.dz1.filter(|d| *d > 0.0)?, s.tau1?, None)))
                .collect();
            if !partial.is_empty() {
                series.push(Series {
                    label: format!("{tag} unfinished (partial τ₁)"),
                    points: partial,
                    colour: Some(colour),
                    hollow: true,
                    ..Default::default()
                });
            }
        }
        let line = fits.dz_fit(model).and_then(|f| {
            fit_line(
                f.individual.as_ref(),
                true,
                format!("{}: β/u_z", tag(model, None, None, None)),
                first,
            )
        });
        if line.is_none() {
            unfitted.push(model.name().to_uppercase());
        }
        lines.extend(line);
    }
    // A figure without its line says why, where the reader looks for it.
    let title = match unfitted.is_empty() {
        true => "τ₁ against δz₁ = 4 − 4/N′ − z₁".to_string(),
        false => format!(
            "τ₁ against δz₁ = 4 − 4/N′ − z₁ (no fit for {}: fewer than 3 with δz₁ < {})",
            unfitted.join(", "),
            fits.dz_max
        ),
    };
    Some(Figure {
        name: "tau1_against_dz1".into(),
        title,
        x_label: "δz₁".into(),
        y_label: "τ₁ / τ₀".into(),
        log_x: true,
        log_y: true,
        series,
        fits: lines,
        diagonal: false,
    })
}

/// The relaxations of both models below dz_max with their common-exponent fit: RD's line,
/// and the same line times CD/RD (dashed) over CD's points. Drawn only when both fit.
fn cd_against_rd_at_equal_dz1(points: &[&PointAnalysis], fits: &Fits) -> Option<Figure> {
    let f = fits.cd_over_rd_at_equal_dz1.as_ref()?;
    let relaxations = |model: Model| -> Vec<(f64, f64, Option<f64>)> {
        points
            .iter()
            .filter(|p| p.id.model == model)
            .flat_map(|p| p.measured())
            .filter_map(|s| Some((s.dz1.filter(|d| *d > 0.0 && *d < fits.dz_max)?, s.tau1?, None)))
            .collect()
    };
    // Each model's counts beside its points: how many were fitted, extended, left out.
    let counts = |m: Model| Counts::of(points.iter().copied().filter(|p| p.id.model == m)).describe();
    let series = [Model::Rd, Model::Cd].map(|m| Series {
        label: format!("{}: {}", tag(m, None, None, None), counts(m)),
        points: relaxations(m),
        ..Default::default()
    });
    let line = |k: usize, amplitude: f64, label: String| FitLine {
        label,
        amplitude,
        exponent: f.exponent,
        x_min: f.x_ranges[k][0],
        x_max: f.x_ranges[k][1],
        of_series: Some(k),
        dashed: k == 1,
    };
    Some(Figure {
        name: "cd_against_rd_at_equal_dz1".into(),
        title: "τ₁ against δz₁: one exponent for both, CD/RD at equal δz₁".into(),
        x_label: "δz₁".into(),
        y_label: "τ₁ / τ₀".into(),
        log_x: true,
        log_y: true,
        series: series.to_vec(),
        fits: vec![
            line(
                0,
                f.amplitude,
                // The exponent is both models', not RD's alone (tau1_against_dz1 has that).
                format!("common fit: β/u_z = {:.2} ± {:.2}", -f.exponent, f.exponent_err),
            ),
            line(
                1,
                f.amplitude * f.ratio,
                format!("RD fit × {:.2} ± {:.2} (CD/RD)", f.ratio, f.ratio_err),
            ),
        ],
        diagonal: false,
    })
}

fn means(points: &[&PointAnalysis]) -> Option<Figure> {
    let pairs: Vec<(Estimate, Estimate)> = points
        .iter()
        .filter_map(|p| Some((p.stats.tau_a?, p.stats.tau_g?)))
        .collect();
    Some(Figure {
        name: "geometric_against_arithmetic_means".into(),
        title: "Geometric against arithmetic mean of τ₁ per point".into(),
        x_label: "τ_a / τ₀ (arithmetic mean)".into(),
        y_label: "τ_g / τ₀ (geometric mean)".into(),
        log_x: true,
        log_y: true,
        series: vec![Series {
            label: "points".into(),
            points: pairs.iter().map(|(a, g)| (a.value, g.value, g.error)).collect(),
            x_errors: pairs.iter().map(|(a, _)| a.error).collect(),
            line: false,
            ..Default::default()
        }],
        fits: vec![],
        diagonal: true,
    })
}

fn z1_against_start(points: &[&PointAnalysis]) -> Option<Figure> {
    // A series per model, N, phi and (where the study has several) rate: states sheared
    // at another rate start from other networks.
    let rates = groups(points, |p| p.id.gdot.to_bits()).len();
    let series = groups(points, |p| (p.id.model, p.id.n, p.id.phi, p.id.gdot.to_bits()))
        .into_iter()
        .map(|((model, n, phi, gdot), at)| Series {
            label: tag(model, Some(n), Some(phi), (rates > 1).then_some(f64::from_bits(gdot))),
            points: at
                .iter()
                .flat_map(|p| p.relaxations.iter().map(|r| &r.summary))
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

fn spreads(points: &[&PointAnalysis], fits: &Fits) -> Option<Figure> {
    let mut series = Vec::new();
    let mut lines = Vec::new();
    for f in &fits.spreads_against_n {
        let (phi, gdot) = (f.phi, f.gdot);
        let model = tag(f.model, None, Some(phi), Some(gdot));
        let at: Vec<&PointAnalysis> = points
            .iter()
            .copied()
            .filter(|p| p.id.model == f.model && p.id.phi == phi && p.id.gdot == gdot)
            .collect();
        for (of_z1, symbol, law) in [(true, "s(z₁)", &f.s_z1), (false, "s(τ₁)/τ_a", &f.s_tau1_rel)] {
            let pts = at
                .iter()
                .filter_map(|p| point(p.id.n as f64, if of_z1 { p.stats.s_z1 } else { p.stats.s_tau1_rel }))
                .collect();
            series.push(Series {
                label: format!("{symbol} {model}"),
                points: pts,
                line: false,
                ..Default::default()
            });
            lines.extend(fit_line(
                law.as_ref(),
                false,
                format!("{symbol} {model}: x"),
                series.len() - 1,
            ));
        }
    }
    Some(Figure {
        name: "spreads_against_n".into(),
        title: "Spreads of z₁ and τ₁ against N, fits ∝ N^x".into(),
        x_label: "N".into(),
        y_label: "s(z₁), and s(τ₁) / τ_a (relative)".into(),
        log_x: true,
        log_y: true,
        series,
        fits: lines,
        diagonal: false,
    })
}

/// How the error of tau_a shrinks as relaxations are added, against the work they cost
/// (see `cost`): in particle-steps, which every run reproduces, or in CPU seconds as
/// measured (`error_against_cpu_time`, which differs between runs like timings.csv). An
/// error falling as the inverse square root of the work is a line of slope -1/2.
fn error_against_work(points: &[PointResult], seconds: bool) -> Option<Figure> {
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
                label: {
                    let id = &p.analysis.id;
                    tag(id.model, Some(id.n), Some(id.phi), Some(id.gdot))
                },
                points: pts,
                line: true,
                ..Default::default()
            })
        })
        .collect();
    if series.is_empty() {
        return None;
    }
    let (name, x_label, title) = if seconds {
        (
            "error_against_cpu_time",
            "CPU seconds (shear share + relaxations so far)",
            "Relative error of τ_a against the CPU time spent",
        )
    } else {
        (
            "error_against_cost",
            "particle-steps (shear share + relaxations so far)",
            "Relative error of τ_a against the particle-steps spent",
        )
    };
    Some(Figure {
        name: name.into(),
        title: title.into(),
        x_label: x_label.into(),
        y_label: "error of τ_a / τ_a".into(),
        log_x: true,
        log_y: true,
        series,
        fits: vec![],
        diagonal: false,
    })
}

#[cfg(test)]
mod tests;
