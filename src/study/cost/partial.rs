//! What a checkpointed relaxation has left: its own decay so far, extrapolated, rather
//! than the mean length of the finished ones (which a slow relaxation near phi_J
//! outlives: a plan then said nothing was left of a stage with hours to go).

use super::super::compute::expected_relax_steps;
use super::super::graph::{Stage, Work};
use super::super::payload;
use crate::engine::{Key, StageStatus, Store};
use std::collections::HashMap;

/// The expected length (units of dt, its own part) of every checkpointed relax stage of
/// `stages`, as the progress bar estimates it: ln p falling at its average rate so far,
/// up to the stage's limit.
pub(super) fn partial_lengths(stages: &[(StageStatus, &Stage)], store: &Store) -> HashMap<Key, f64> {
    let mut lengths = HashMap::new();
    for (st, s) in stages {
        let (StageStatus::Partial { .. }, Work::Relax { settings, .. }) = (st, &s.work) else {
            continue;
        };
        let Some((own_done, bytes)) = store.load_checkpoint(&s.key) else {
            continue;
        };
        let Ok(at) = payload::decode_relax_checkpoint(&bytes) else {
            continue;
        };
        // One at or past the limit is not this stage's: the estimate's range is empty.
        if at.done_steps >= (settings.time_limit / settings.dt) as u64 {
            continue;
        }
        // The checkpoint counts the relaxation's steps; the stage's own began where
        // the stage it extends stopped.
        let from = at.done_steps.saturating_sub(own_done);
        let whole = expected_relax_steps(&at, settings);
        lengths.insert(s.key, whole.saturating_sub(from).max(own_done) as f64);
    }
    lengths
}
