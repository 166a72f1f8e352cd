//! What a point's tau costs: how the error of tau_a shrinks as its relaxations are added
//! one by one, against the work spent so far — the point's share of the equilibrate and
//! snapshot stages plus its first k relaxations (jammed ones included: they cost time
//! too). Work is counted in particle-steps, which are reproducible, and in CPU seconds as
//! measured when the stages ran, which are not (`cost.csv` holds both, like timings.csv).

use super::PointResult;
use crate::analysis::stats::{jackknife, mean};
use crate::report::{Table, num, opt, text};

/// The state of a point's estimate after its first `relaxations` relaxations.
pub(super) struct Step {
    pub(super) relaxations: usize,
    pub(super) fitted: usize,
    pub(super) particle_steps: f64,
    /// None when a stage's CPU time is unknown.
    pub(super) cpu_seconds: Option<f64>,
    pub(super) tau_a: f64,
    pub(super) tau_a_err: f64,
}

/// Fewest fitted relaxations for which the jackknife error of the mean is shown.
const MIN_FITTED: usize = 3;

/// The steps of one point, from the first with MIN_FITTED fitted relaxations on.
pub(super) fn steps(p: &PointResult) -> Vec<Step> {
    let mut work = p.work.shear;
    let mut cpu = Some(p.work.shear_cpu);
    let mut taus = Vec::new();
    let mut out = Vec::new();
    let relaxations = p.analysis.relaxations.iter().map(|r| &r.summary);
    for (k, (s, relax_cpu)) in relaxations.zip(&p.work.relax_cpu).enumerate() {
        work += (s.steps * p.analysis.id.n as u64) as f64;
        cpu = cpu.zip(*relax_cpu).map(|(a, b)| a + b);
        if let (Some(t), true) = (s.tau1, s.measured()) {
            taus.push(t);
        }
        if taus.len() < MIN_FITTED {
            continue;
        }
        let e = jackknife(&taus, mean);
        if let Some(err) = e.error {
            out.push(Step {
                relaxations: k + 1,
                fitted: taus.len(),
                particle_steps: work,
                cpu_seconds: cpu,
                tau_a: e.value,
                tau_a_err: err,
            });
        }
    }
    out
}

const COLUMNS: [&str; 11] = [
    "model",
    "n",
    "phi",
    "gdot",
    "relaxations",
    "fitted",
    "particle_steps",
    "cpu_seconds",
    "tau_a",
    "tau_a_err",
    "tau_a_rel_err",
];

/// cost.csv: every step of every point.
pub(super) fn table(points: &[PointResult]) -> Table {
    let mut t = Table::new(&COLUMNS);
    for p in points {
        let id = &p.analysis.id;
        for s in steps(p) {
            t.push(vec![
                text(id.model.name()),
                id.n.to_string(),
                id.phi.to_string(),
                num(id.gdot),
                s.relaxations.to_string(),
                s.fitted.to_string(),
                num(s.particle_steps),
                opt(s.cpu_seconds),
                num(s.tau_a),
                num(s.tau_a_err),
                num(s.tau_a_err / s.tau_a),
            ]);
        }
    }
    t
}
