//! The steady shear's rows of work_precision.csv: each seed's shear at every step and RKC
//! tolerance, combined over the seeds, extrapolated in dt, and RKC's compared with Heun's.

use super::status::cost;
use super::{Row, Run, Start, mean_of, sem, steps_of};
use crate::Result;
use crate::analysis::richardson::{HEUN_ORDER, Sequence};
use crate::analysis::stats::mean;
use crate::engine::store::Store;
use crate::physics::dynamics::Integrator;
use crate::protocol::shear::ShearMeans;
use crate::study::graph::Branch;
use crate::study::payload::{self, Payload};

/// A branch's steady shear at every step and RKC tolerance: the means of its samples
/// with blocking errors.
pub(super) fn shear_start<'g>(store: &Store, b: &'g Branch) -> Result<Start<'g>> {
    let mut runs = Vec::new();
    for c in b.convergence.iter().filter(|c| !c.shear.is_empty()) {
        let mut run = Run {
            dt: c.dt,
            tolerance: match c.integrator {
                Integrator::RkcControlled { tolerance, .. } => Some(tolerance),
                _ => None,
            },
            status: "done",
            particle_steps: Some(0.0),
            cpu_seconds: Some(0.0),
            force_evaluations: Some(0.0),
            ..Default::default()
        };
        let mut samples = Vec::new();
        let mut strain = 0.0;
        for key in &c.shear {
            let part = cost(store, key, c.dt);
            run.cpu_seconds = run.cpu_seconds.zip(part.cpu_seconds).map(|(a, b)| a + b);
            match payload::load(store, key)? {
                Some(Payload::Shear {
                    samples: s,
                    steps,
                    force_evaluations,
                    ..
                }) => {
                    samples.extend(s);
                    strain += steps as f64 * b.gdot * c.dt;
                    run.particle_steps = run.particle_steps.map(|w| w + (steps * b.n as u64) as f64);
                    let f = force_evaluations.map(|f| f as f64);
                    run.force_evaluations = run.force_evaluations.zip(f).map(|(a, b)| a + b);
                }
                _ => (run.status, run.reason) = (part.status, part.reason),
            }
        }
        if run.status == "done" {
            let m = ShearMeans::of(&samples, strain);
            let per = 1.0 / b.n as f64;
            let fields = [
                (m.energy.mean * per, m.energy.error.map(|e| e * per)),
                (m.pressure.mean, m.pressure.error),
                (m.shear_stress.mean, m.shear_stress.error),
                (m.z.mean, m.z.error),
            ];
            for (i, (v, e)) in fields.into_iter().enumerate() {
                run.values[i] = Some(v);
                run.errors[i] = e;
            }
        }
        runs.push(run);
    }
    Ok(Start {
        branch: b,
        snapshot: 0,
        runs,
    })
}

/// Rows of one steady-shear quantity: the seeds' means combined, then extrapolated; then
/// one row per RKC tolerance, compared with Heun's at the study's dt (`study_dt`): an
/// independent trajectory, so by the combined statistical error.
pub(super) fn per_point(starts: &[Start], q: usize, study_dt: f64) -> Vec<Row> {
    let steps = steps_of(starts);
    let mut rows: Vec<Row> = steps
        .iter()
        .map(|&dt| combined(starts, q, dt, |r| r.tolerance.is_none() && r.dt == dt))
        .collect();
    let seq = Sequence {
        runs: rows.iter().filter_map(|r| Some((r.dt, r.value?))).collect(),
    };
    let (limit, order) = (seq.limit(HEUN_ORDER), seq.order());
    for r in &mut rows {
        r.limit = limit;
        r.order = order;
        r.bias = r.value.zip(limit).map(|(v, l)| v - l);
        r.error = r.bias.map(f64::abs);
    }
    let reference = rows.iter().find(|r| r.dt == study_dt).cloned().unwrap_or_default();
    for tolerance in tolerances(starts) {
        let mut row = combined(starts, q, study_dt, |r| r.tolerance == Some(tolerance));
        row.tolerance = Some(tolerance);
        compare(&mut row, reference.value, reference.stat_error);
        let paired = paired_differences(starts, q, study_dt, tolerance);
        row.seed_error = sem(&paired);
        row.seed_deviation = row.seed_error.filter(|e| *e > 0.0).map(|e| mean(&paired) / e);
        rows.push(row);
    }
    rows
}

/// Each start's RKC value at `tolerance` minus its Heun value at the study's dt, for the
/// starts (seeds) that have both: paired, since both shears begin from the seed's one
/// equilibrated state, so their scatter over the seeds is the comparison's error, with no
/// trust in a single run's blocking error.
fn paired_differences(starts: &[Start], q: usize, study_dt: f64, tolerance: f64) -> Vec<f64> {
    let value = |s: &Start, pick: &dyn Fn(&Run) -> bool| s.runs.iter().find(|r| pick(r))?.values[q];
    (starts.iter())
        .filter_map(|s| {
            let rkc = value(s, &|r| r.tolerance == Some(tolerance))?;
            let heun = value(s, &|r| r.tolerance.is_none() && r.dt == study_dt)?;
            Some(rkc - heun)
        })
        .collect()
}

/// A row over one run of each start (those `pick` takes): the mean of their values, the
/// error of that mean from theirs (independent seeds), and their mean cost.
fn combined(starts: &[Start], q: usize, dt: f64, pick: impl Fn(&Run) -> bool) -> Row {
    let at: Vec<&Run> = starts.iter().filter_map(|s| s.runs.iter().find(|r| pick(r))).collect();
    let values: Vec<f64> = at.iter().filter_map(|r| r.values[q]).collect();
    let errors: Vec<f64> = at.iter().filter_map(|r| r.errors[q]).collect();
    let k = values.len() as f64;
    Row {
        dt,
        count: values.len(),
        value: (!values.is_empty()).then(|| mean(&values)),
        stat_error: (errors.len() == values.len() && !errors.is_empty())
            .then(|| errors.iter().map(|e| e * e).sum::<f64>().sqrt() / k),
        force_evaluations: mean_of(at.iter().map(|r| r.force_evaluations)),
        particle_steps: mean_of(at.iter().map(|r| r.particle_steps)),
        cpu_seconds: mean_of(at.iter().map(|r| r.cpu_seconds)),
        ..Default::default()
    }
}

/// Compares `row` with a reference value and its error: the difference, and the
/// difference in combined standard errors.
pub(super) fn compare(row: &mut Row, reference: Option<f64>, reference_error: Option<f64>) {
    row.limit = reference;
    row.bias = row.value.zip(reference).map(|(v, l)| v - l);
    row.error = row.bias.map(f64::abs);
    let combined = row.stat_error.zip(reference_error).map(|(a, b)| a.hypot(b));
    row.deviation = row.bias.zip(combined).filter(|(_, c)| *c > 0.0).map(|(b, c)| b / c);
}

/// The RKC shear tolerances of any start, increasing.
fn tolerances(starts: &[Start]) -> Vec<f64> {
    super::distinct(starts, |r| r.tolerance)
}
