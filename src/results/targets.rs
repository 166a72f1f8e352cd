//! The figure of a study with precision targets: each targeted error, over its target,
//! against the work (relaxations, i.e. seeds x snapshots) at every size the point was
//! analysed at, with the 1/sqrt(work) line the pilot predicts. Where the points follow
//! the line, the extensions were sized right; a target is met below 1.

use super::PointResult;
use crate::report::figures::{Figure, FitLine, Series};

/// The figure, or None when no point was analysed at two sizes.
pub(super) fn error_against_work(points: &[PointResult]) -> Option<Figure> {
    let mut series = Vec::new();
    let mut fits = Vec::new();
    for p in points {
        let Some(t) = p.targets else { continue };
        let (Some((pilot, first)), true) = (t.history.first(), t.history.len() >= 2) else {
            continue;
        };
        let id = &p.analysis.id;
        for (q, r0) in first.iter().enumerate() {
            let Some(e0) = r0.error else { continue };
            let measured: Vec<(f64, f64, Option<f64>)> = t
                .history
                .iter()
                .filter_map(|(size, reached)| Some((size.work(), reached[q].error? / r0.target, None)))
                .collect();
            let x_max = measured.iter().map(|m| m.0).fold(pilot.work(), f64::max);
            fits.push(FitLine {
                label: String::new(),
                amplitude: e0 / r0.target * pilot.work().sqrt(),
                exponent: -0.5,
                x_min: pilot.work(),
                x_max,
                of_series: Some(series.len()),
                dashed: true,
            });
            series.push(Series {
                label: format!(
                    "{} {}",
                    super::plots::tag(id.model, Some(id.n), Some(id.phi), Some(id.gdot)),
                    symbol(r0.quantity)
                ),
                points: measured,
                ..Default::default()
            });
        }
    }
    (!series.is_empty()).then(|| Figure {
        name: "targets_error_against_work".into(),
        title: "Error over target against the work, with the pilot's 1/√work (dashed)".into(),
        x_label: "relaxations (seeds × snapshots per seed)".into(),
        y_label: "error / target (met below 1)".into(),
        log_x: true,
        log_y: true,
        series,
        fits,
        diagonal: false,
    })
}

/// A targeted quantity as the figures typeset it.
fn symbol(quantity: &str) -> &'static str {
    match quantity {
        "tau_a" => "τ_a",
        "eta_p" => "η_p",
        "tau_diss" => "τ_diss",
        "z1" => "z_1",
        _ => "δz_1",
    }
}
