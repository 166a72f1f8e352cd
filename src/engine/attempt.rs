//! One attempt at one stage: claim its lease, load its parents, run it from its newest
//! checkpoint, publish it; and what came of it, for the runner's schedule.

use super::cpu::Accountant;
use super::exec::{self, Control};
use super::lease::{self, Claim};
use super::progress::Bars;
use super::store::{Manifest, Published, Store};
use super::sysinfo;
use super::task::{Parents, Task};
use crate::Error;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// What every stage of one run shares.
pub(super) struct Run<'a> {
    pub store: &'a Store,
    /// Wall time between mid-stage checkpoints.
    pub checkpoint_every: Duration,
    /// Run stages again that failed before.
    pub retry_failed: bool,
    pub stop: &'a AtomicBool,
    pub bars: &'a Bars,
    pub cpu: &'a Accountant,
}

pub(super) enum Outcome {
    Ran(u64),
    DoneElsewhere,
    /// Another process holds the stage (its description).
    Held(String),
    /// The parent at this position of the stage's parents was unreadable.
    ParentLost(usize),
    Failed(String),
    Fatal(Error),
}

/// A stage's parents, each verified (and then let go: the task reads them again one at a
/// time, see [`Parents`]); Err(position) for one that is missing or unreadable (moved
/// aside, to be computed again), or the outcome for one written by a newer jampipe (left
/// in place: this run cannot go on below it).
fn load_parents<'s, T: Task>(parents: &[&T], store: &'s Store) -> std::result::Result<Parents<'s>, Outcome> {
    let mut keys = Vec::with_capacity(parents.len());
    for (at, parent) in parents.iter().enumerate() {
        let key = parent.key();
        let Some((_, bytes)) = store.load(&key) else {
            return Err(Outcome::ParentLost(at));
        };
        match parent.check(&bytes) {
            Err(e @ Error::Newer(_)) => return Err(Outcome::Fatal(e)),
            Err(e) => {
                store.quarantine(&key, &e.to_string());
                return Err(Outcome::ParentLost(at));
            }
            Ok(()) => keys.push(key),
        }
    }
    Ok(Parents::Stored { keys, store })
}

/// Claims, computes and publishes one stage.
pub(super) fn attempt<T: Task>(task: &T, parents: &[&T], run: &Run, running: impl Fn() -> usize) -> Outcome {
    let Run {
        store,
        checkpoint_every,
        retry_failed,
        stop,
        bars,
        cpu,
    } = *run;
    let key = task.key();
    if store.has(&key) {
        return Outcome::DoneElsewhere;
    }
    let _lease = match lease::claim(store, &key) {
        Ok(Claim::Got(l)) => l,
        Ok(Claim::Held(holder)) => return Outcome::Held(holder),
        Err(e) => return Outcome::Fatal(e),
    };
    // Another process may have published between our check and our claim.
    if store.has(&key) {
        return Outcome::DoneElsewhere;
    }
    // ... or failed at it: the same inputs fail the same way.
    if let Some(why) = store.failure(&key)
        && !retry_failed
    {
        bars.log(&format!(
            "failed before: {} [{}]: {why} (--retry-failed runs it again)",
            task.label(),
            key.short()
        ));
        return Outcome::Failed(why);
    }
    let parents = match load_parents(parents, store) {
        Ok(p) => p,
        Err(outcome) => return outcome,
    };
    let started = sysinfo::now_rfc3339();
    let wall0 = Instant::now();
    let slot = cpu.enter();
    let concurrent = running();
    let bar = bars.start(task);
    let progress = |done: u64, total: u64| bar.set(done, total);
    // Said once the checkpoint is validated (a corrupt one is not resumed from).
    let said = |steps: u64| {
        bars.log(&format!(
            "resuming {} [{}] from its checkpoint at step {steps}",
            task.label(),
            key.short()
        ))
    };
    let ctl = Control {
        checkpoint_every,
        stop,
        progress: &progress,
        resumed: &said,
    };
    let result = exec::run(task, &parents, store, &ctl);
    let wall = wall0.elapsed().as_secs_f64();
    let cpu = cpu.leave(slot);
    let output = match result {
        Ok(out) => out,
        Err(e @ Error::Interrupted(_)) => {
            drop(_lease);
            let kept = match store.checkpoint_progress(&key) {
                Some(steps) => format!("checkpoint at step {steps}"),
                None => "no step done, nothing to keep".into(),
            };
            bar.fail(&format!(
                "stopped {} [{}]: {kept}, lease released",
                task.label(),
                key.short()
            ));
            return Outcome::Fatal(e);
        }
        Err(e @ (Error::Io { .. } | Error::Corrupt(_))) => {
            bar.fail(&format!("stopped {}: {e}", task.label()));
            return Outcome::Fatal(e);
        }
        Err(e) => {
            let why = e.to_string();
            bar.fail(&format!("failed {} [{}]: {why}", task.label(), key.short()));
            return match store.mark_failed(&key, task.label(), &why) {
                Ok(()) => Outcome::Failed(why),
                Err(io) => Outcome::Fatal(io),
            };
        }
    };
    // Work already done by an earlier, interrupted attempt is not this run's work.
    let (steps, resumed) = (output.steps, output.resumed);
    let work = steps.saturating_sub(resumed) * task.size();
    let mut manifest = manifest_of(task, steps * task.size(), started, wall, cpu, concurrent);
    manifest.resumed_particle_steps = resumed.min(steps) * task.size();
    match store.publish(manifest, &output.payload) {
        Ok(published) => {
            store.clear_checkpoints(&key);
            let how = if published == Published::AlreadyThere {
                " (same bytes as another process's)"
            } else {
                ""
            };
            // A stage without steps (a random start, an analysis) has no rate to show.
            let rate = match work {
                0 => String::new(),
                w => format!(", {:.3e} particle-steps/s", w as f64 / wall.max(1e-9)),
            };
            bar.finish(&format!(
                "done {} [{}] in {wall:.1} s{rate}{how}",
                task.label(),
                key.short()
            ));
            Outcome::Ran(work)
        }
        Err(e) => Outcome::Fatal(e),
    }
}

fn manifest_of(
    task: &dyn Task,
    particle_steps: u64,
    started: String,
    wall: f64,
    cpu: f64,
    concurrent: usize,
) -> Manifest {
    let input = task.input();
    let parents = input.parents();
    Manifest {
        key: task.key().hex(),
        kind: input.kind.into(),
        version: input.version,
        label: task.label().to_string(),
        encoding: input.encoding(),
        params: input
            .params()
            .into_iter()
            .map(|(n, v)| (n.to_string(), v.to_json()))
            .collect(),
        parent: parents.first().map(|p| p.hex()),
        parents: if parents.len() > 1 {
            parents.iter().map(|p| p.hex()).collect()
        } else {
            Vec::new()
        },
        digest: String::new(),
        payload_bytes: 0,
        stored_bytes: 0,
        particle_steps,
        jampipe_version: env!("CARGO_PKG_VERSION").into(),
        git_commit: sysinfo::git_commit().into(),
        host: sysinfo::host(),
        started,
        finished: sysinfo::now_rfc3339(),
        wall_seconds: wall,
        cpu_seconds: cpu,
        concurrent_stages: concurrent,
        resumed_particle_steps: 0,
    }
}
