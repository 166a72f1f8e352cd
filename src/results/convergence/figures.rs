//! The work-precision figures: relative error against particle-steps, per method, model
//! and quantity.

use super::Row;
use crate::analysis::stats::mean;
use crate::report::figures::{Figure, Series};

/// The work-precision lines: per (method, model, quantity), the points' median relative
/// error against their mean work (force evaluations x N), at each step (Heun's dt, RKC's
/// step bound or tolerance).
#[derive(Default)]
pub(super) struct Lines {
    lines: Vec<Line>,
}

/// One line: its label, whether it is a relaxation quantity, and per step the points'
/// costs and relative errors.
struct Line(String, bool, Vec<AtStep>);

/// (dt or step bound, costs, relative errors).
type AtStep = (f64, Vec<f64>, Vec<f64>);

impl Lines {
    pub(super) fn add(&mut self, model: &str, n: usize, quantity: &str, r: &Row, relax: bool) {
        // Runs stored before evaluations were counted: Heun's two per step (its
        // stability checks add about 1 %).
        let heun = r.max_step.is_none() && r.tolerance.is_none();
        let heun_estimate = || heun.then_some(r.particle_steps? * 2.0);
        let work = r.force_evaluations.map(|f| f * n as f64).or_else(heun_estimate);
        let (Some(cost), Some(e), Some(l)) = (work, r.error, r.limit) else {
            return;
        };
        // A relaxation's tolerance is error-controlled RKC's, a line apart from the schedule's.
        let method = match (heun, relax && r.tolerance.is_some()) {
            (true, _) => "heun",
            (false, true) => "rkc controlled",
            (false, false) => "rkc",
        };
        let label = format!("{method} {model}: {}", symbol(quantity));
        let i = match self.lines.iter().position(|Line(k, _, _)| *k == label) {
            Some(i) => i,
            None => {
                self.lines.push(Line(label, relax, Vec::new()));
                self.lines.len() - 1
            }
        };
        let by_dt = &mut self.lines[i].2;
        let step = r.max_step.or(r.tolerance).unwrap_or(r.dt);
        let j = match by_dt.iter().position(|(dt, _, _)| *dt == step) {
            Some(j) => j,
            None => {
                by_dt.push((step, Vec::new(), Vec::new()));
                by_dt.len() - 1
            }
        };
        by_dt[j].1.push(cost);
        by_dt[j].2.push(e / l.abs());
    }

    pub(super) fn figures(self) -> Vec<Figure> {
        [
            (
                true,
                "relax",
                "a relaxation",
                "force evaluations × N of a relaxation",
                "Heun by dt, RKC by step bound",
            ),
            (
                false,
                "shear",
                "the steady shear",
                "force evaluations × N of the steady shear",
                "Heun by dt, RKC by tolerance",
            ),
        ]
        .into_iter()
        .map(|(relax, name, what, x_label, methods)| Figure {
            name: format!("work_precision_{name}"),
            title: format!("Error against work, {what} ({methods})"),
            x_label: x_label.into(),
            y_label: "|error| / value (against the limit dt = 0)".into(),
            log_x: true,
            log_y: true,
            series: self.series(relax),
            fits: Vec::new(),
            diagonal: false,
        })
        .filter(|f| !f.series.is_empty())
        .collect()
    }

    /// One line per method, model and quantity: the colour names the model and quantity
    /// (shared by the methods), the marker the method (Heun filled, RKC hollow).
    fn series(&self, relax: bool) -> Vec<Series> {
        let mut subjects: Vec<&str> = Vec::new();
        // Only lines with a point a log-log plot can show take a colour (an error of 0,
        // the same network at every step, cannot be drawn).
        let drawable = |by_dt: &Vec<AtStep>| by_dt.iter().any(|(_, _, e)| e.iter().any(|&e| e > 0.0));
        self.lines
            .iter()
            .filter(|Line(_, r, by_dt)| *r == relax && drawable(by_dt))
            .map(|Line(label, _, by_dt)| {
                let (method, subject) = label.split_once(' ').unwrap_or(("", label));
                let colour = subjects.iter().position(|s| *s == subject).unwrap_or_else(|| {
                    subjects.push(subject);
                    subjects.len() - 1
                });
                Series {
                    label: label.clone(),
                    points: by_dt
                        .iter()
                        .filter_map(|(_, costs, errors)| Some((mean(costs), super::median(errors.clone())?, None)))
                        .collect(),
                    line: true,
                    marked: true,
                    colour: Some(colour),
                    hollow: method == "rkc",
                    ..Default::default()
                }
            })
            .collect()
    }
}

fn symbol(quantity: &str) -> &'static str {
    match quantity {
        "tau1" => "τ₁",
        "tau_spec" => "τ_{spec}",
        "z1" => "z₁",
        "rattlers" => "rattlers",
        "energy_per_particle" => "E/N",
        "pressure" => "p",
        "shear_stress" => "σ",
        _ => "z",
    }
}
