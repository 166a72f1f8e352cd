//! Running one stage: its task's segments, with a checkpoint every so often and at an
//! interruption, resuming from the newest checkpoint. The one checkpoint/resume loop of
//! every stage kind.

use super::store::Store;
use super::task::{Advance, Parents, Task};
use crate::{Error, Result};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// How a stage is run (none of it changes the result).
pub struct Control<'a> {
    /// Wall time between checkpoints.
    pub checkpoint_every: Duration,
    /// Set when the run must stop (a signal): the stage returns [`Error::Interrupted`].
    pub stop: &'a AtomicBool,
    /// Called after each segment with the steps done so far and the total expected (for a
    /// relaxation, an estimate from the decay of p so far).
    pub progress: &'a (dyn Fn(u64, u64) + Sync),
    /// Called once a checkpoint is validated and resumed from, with its steps.
    pub resumed: &'a (dyn Fn(u64) + Sync),
}

/// A finished stage: its payload bytes, the steps it integrated in all, and those an
/// earlier attempt did (the validated checkpoint it resumed from; 0 when it started over).
#[derive(Debug)]
pub struct Output {
    pub payload: Vec<u8>,
    pub steps: u64,
    pub resumed: u64,
}

/// Computes a stage from its parents' payloads, resuming from its newest checkpoint.
///
/// Errors: the task failed (e.g. unstable dynamics), the run was interrupted (after the
/// state at the last segment boundary was checkpointed), or the store failed.
pub fn run(task: &dyn Task, parents: &Parents, store: &Store, ctl: &Control) -> Result<Output> {
    let key = task.key();
    let resume = store.load_checkpoint(&key);
    let mut at = match task.begin(parents, resume.as_ref().map(|(_, bytes)| bytes.as_slice())) {
        // A checkpoint this version cannot read (an older layout) is not resumed from.
        Err(Error::Corrupt(why)) if resume.is_some() => {
            eprintln!(
                "warning: checkpoint of {} is unreadable ({why}); removed, the stage starts over",
                key.short()
            );
            store.clear_checkpoints(&key);
            task.begin(parents, None)?
        }
        begun => begun?,
    };
    if let Some((done, _)) = resume
        && at.done_steps() != done
    {
        // A checkpoint whose content disagrees with its header is not this stage's.
        eprintln!(
            "warning: checkpoint of {} holds {} steps, not {done}; removed, the stage starts over",
            key.short(),
            at.done_steps()
        );
        store.clear_checkpoints(&key);
        at = task.begin(parents, None)?;
    }
    let resumed = at.done_steps();
    if resumed > 0 {
        (ctl.resumed)(resumed);
    }
    let mut last_checkpoint = Instant::now();
    (ctl.progress)(at.done_steps(), at.expected_steps());
    loop {
        match at.advance(ctl.stop) {
            Ok(Advance::Finished { payload, steps }) => {
                (ctl.progress)(steps, steps);
                return Ok(Output {
                    payload,
                    steps,
                    resumed,
                });
            }
            Ok(Advance::Continue) => {}
            Err(e @ Error::Interrupted(_)) => {
                // Keep what the finished segments did: the state at the last boundary.
                if at.done_steps() > store.checkpoint_progress(&key).unwrap_or(0) {
                    store.save_checkpoint(&key, at.done_steps(), &at.checkpoint())?;
                }
                return Err(e);
            }
            Err(e) => return Err(e),
        }
        // Published meanwhile by the process that took this stage over (this one was
        // thought gone): its object is the result, the same bytes this one would make.
        if store.has(&key)
            && let Some((_, payload)) = store.load(&key)
        {
            eprintln!(
                "note: {} was stored by another process meanwhile: this one stops computing it",
                key.short()
            );
            let steps = at.done_steps();
            return Ok(Output {
                payload,
                steps,
                resumed,
            });
        }
        (ctl.progress)(at.done_steps(), at.expected_steps());
        if last_checkpoint.elapsed() >= ctl.checkpoint_every {
            store.save_checkpoint(&key, at.done_steps(), &at.checkpoint())?;
            last_checkpoint = Instant::now();
        }
    }
}
