//! Whether a run of a convergence study is done, failed or missing, and what it cost.

use super::Run;
use crate::engine::Key;
use crate::engine::store::Store;
use crate::study::graph::Graph;

/// A stage's status and CPU seconds: done (with its manifest's CPU seconds, a timing like
/// timings.csv's; its work is read from the payload by the caller), failed (with the reason
/// the store recorded) or missing.
pub(super) fn cost(store: &Store, key: &Key, dt: f64) -> Run {
    let mut run = Run {
        dt,
        ..Default::default()
    };
    if let Some(m) = store.manifest(key) {
        run.status = "done";
        run.cpu_seconds = Some(m.stage_cpu_seconds());
    } else if let Some(why) = store.failure(key) {
        (run.status, run.reason) = ("failed", why);
    } else {
        run.status = "missing";
    }
    run
}

/// As [`cost`] for a relaxation whose last stage is `key`: done when that is stored (CPU
/// seconds summed over the stages that extended it), failed when one of them failed.
pub(super) fn relaxation_cost(graph: &Graph, store: &Store, key: &Key, dt: f64) -> Run {
    let mut chain = graph.relaxation_stages(key);
    chain.reverse();
    let runs: Vec<Run> = chain.iter().map(|k| cost(store, k, dt)).collect();
    match runs.iter().find(|r| r.status == "failed") {
        Some(failed) if runs[0].status != "done" => failed.clone(),
        _ => Run {
            cpu_seconds: (runs[0].status == "done").then(|| runs.iter().filter_map(|r| r.cpu_seconds).sum()),
            ..runs[0].clone()
        },
    }
}
