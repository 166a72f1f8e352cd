//! Relaxations from the snapshots of an RKC shear against those from Heun's: per point,
//! the mean tau_1 and z_1 over each shear's relaxations. The snapshots are different
//! states, so the means compare by their combined standard errors, not one by one.

use super::shear_rows::compare;
use super::{Row, mean_of, sem};
use crate::Result;
use crate::analysis::fit::FitWindow;
use crate::analysis::stats::mean;
use crate::engine::Key;
use crate::engine::store::Store;
use crate::physics::dynamics::Integrator;
use crate::protocol::summary::summarize;
use crate::study::graph::Branch;
use crate::study::payload::{self, Payload};

/// The quantities compared, with their names in work_precision.csv: tau_1 over the
/// relaxations with a fit (the point's tau_a), z_1 over those with a rigid core (delta
/// z_1 = 4 - z_1 differs by the same amount).
const QUANTITIES: [&str; 2] = ["tau_a", "z1_a"];

/// The relaxations of each shear of the point's branches: Heun's (the study's own), then
/// each RKC tolerance's.
fn shears(branches: &[&Branch]) -> Vec<(Option<f64>, Vec<Key>)> {
    let mut out = vec![(
        None,
        branches.iter().flat_map(|b| b.relaxations.clone()).collect::<Vec<_>>(),
    )];
    for b in branches {
        for c in &b.convergence {
            let Integrator::RkcControlled { tolerance, .. } = c.integrator else {
                continue;
            };
            match out.iter_mut().find(|(t, _)| *t == Some(tolerance)) {
                Some((_, keys)) => keys.extend(&c.relaxations),
                None => out.push((Some(tolerance), c.relaxations.clone())),
            }
        }
    }
    out
}

/// Rows (quantity, row) of the point's RKC shears' relaxations against Heun's; none
/// when the point has no RKC shear with relaxations.
///
/// Errors: a stored relaxation whose payload does not decode.
pub(super) fn rows(
    store: &Store,
    branches: &[&Branch],
    window: &FitWindow,
    dt: f64,
) -> Result<Vec<(&'static str, Row)>> {
    let shears = shears(branches);
    if shears.len() < 2 || shears[1..].iter().all(|(_, k)| k.is_empty()) {
        return Ok(Vec::new());
    }
    // The branches are of one point, so of one n.
    let n = branches[0].n;
    let mut measured = Vec::new();
    for (tolerance, keys) in &shears {
        let mut values = [Vec::new(), Vec::new()];
        let mut evaluations = Vec::new();
        for key in keys {
            let Some(r) = payload::load(store, key)?.and_then(Payload::into_relaxation) else {
                continue;
            };
            let s = summarize(&r, dt, window, n);
            evaluations.push(s.force_evaluations.map(|f| f as f64));
            if !s.measured() {
                continue;
            }
            values[0].extend(s.tau1);
            values[1].extend(s.z1);
        }
        measured.push((*tolerance, values, mean_of(evaluations.into_iter())));
    }
    let mut out = Vec::new();
    for (q, name) in QUANTITIES.iter().enumerate() {
        let row = |tolerance: Option<f64>, values: &[f64], force_evaluations| Row {
            dt,
            tolerance,
            count: values.len(),
            value: (!values.is_empty()).then(|| mean(values)),
            stat_error: sem(values),
            force_evaluations,
            ..Default::default()
        };
        let (_, heun, f) = &measured[0];
        let reference = row(None, &heun[q], *f);
        let (value, error) = (reference.value, reference.stat_error);
        out.push((*name, reference));
        for (tolerance, values, f) in &measured[1..] {
            let mut r = row(*tolerance, &values[q], *f);
            compare(&mut r, value, error);
            out.push((*name, r));
        }
    }
    Ok(out)
}
