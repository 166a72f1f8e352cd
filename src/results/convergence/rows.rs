//! The columns and rows of convergence.csv and work_precision.csv.

use super::{Row, Run, Start};
use crate::report::{num, opt, text};
use crate::results::PointResult;

/// The method of a run or row: heun, or rkc (with its step bound in max_step, or for a
/// shear its tolerance).
fn method(max_step: Option<f64>, tolerance: Option<f64>) -> &'static str {
    if max_step.is_some() || tolerance.is_some() {
        "rkc"
    } else {
        "heun"
    }
}

pub(super) const RUN_COLUMNS: [&str; 22] = [
    "model",
    "n",
    "phi",
    "gdot",
    "seed",
    "snapshot",
    "method",
    "dt",
    "max_step",
    "tolerance",
    "status",
    "reason",
    "tau1",
    "tau_spec",
    "z1",
    "rattlers",
    "energy_per_particle",
    "pressure",
    "shear_stress",
    "force_evaluations",
    "particle_steps",
    "cpu_seconds",
];

pub(super) fn run_row(s: &Start, r: &Run) -> Vec<String> {
    let b = s.branch;
    let (relax, shear) = if s.snapshot > 0 {
        (r.values, [None; 4])
    } else {
        ([None; 4], r.values)
    };
    let mut row = vec![
        b.model.name().to_string(),
        b.n.to_string(),
        num(b.phi),
        num(b.gdot),
        b.seed.to_string(),
        if s.snapshot > 0 {
            s.snapshot.to_string()
        } else {
            "shear".into()
        },
        method(r.max_step, r.tolerance).into(),
        num(r.dt),
        opt(r.max_step),
        opt(r.tolerance),
        r.status.into(),
        text(&r.reason),
    ];
    row.extend(relax.iter().map(|v| opt(*v)));
    row.extend(shear[..3].iter().map(|v| opt(*v)));
    row.push(opt(r.force_evaluations));
    row.push(opt(r.particle_steps));
    row.push(opt(r.cpu_seconds));
    row
}

pub(super) const SUMMARY_COLUMNS: [&str; 25] = [
    "model",
    "n",
    "phi",
    "gdot",
    "quantity",
    "method",
    "dt",
    "max_step",
    "tolerance",
    "count",
    "value",
    "stat_error",
    "limit",
    "bias",
    "error",
    "relative_error",
    "order",
    "within_stat_error",
    "deviation",
    "seed_error",
    "seed_deviation",
    "network_changed",
    "force_evaluations",
    "particle_steps",
    "cpu_seconds",
];

pub(super) fn summary_row(p: &PointResult, quantity: &str, r: &Row) -> Vec<String> {
    let id = &p.point.id;
    let relative = r.error.zip(r.limit).map(|(e, l)| e / l.abs());
    let within = r.bias.zip(r.stat_error).map(|(b, s)| b.abs() <= s);
    vec![
        id.model.name().to_string(),
        id.n.to_string(),
        num(id.phi),
        num(id.gdot),
        quantity.into(),
        method(r.max_step, r.tolerance).into(),
        num(r.dt),
        opt(r.max_step),
        opt(r.tolerance),
        r.count.to_string(),
        opt(r.value),
        opt(r.stat_error),
        opt(r.limit),
        opt(r.bias),
        opt(r.error),
        opt(relative),
        opt(r.order),
        within.map_or(String::new(), |w| w.to_string()),
        opt(r.deviation),
        opt(r.seed_error),
        opt(r.seed_deviation),
        r.network_changed.map_or(String::new(), |c| c.to_string()),
        opt(r.force_evaluations),
        opt(r.particle_steps),
        opt(r.cpu_seconds),
    ]
}
