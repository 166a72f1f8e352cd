//! Checking published digests by recomputation: a stage is computed again from its
//! parents (which are computed first, into the given store, where they are missing) and
//! its payload's digest compared with the one published. Since every stage is
//! bit-reproducible from its parents, equal digests mean equal results.

use super::exec::{self, Control};
use super::key::Key;
use super::runner::{self, Options};
use super::store::Store;
use super::task::{Parents, Task};
use crate::Result;
use std::collections::{HashMap, HashSet};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// What a check found for one stage.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// The recomputed payload has the published digest.
    Same,
    /// It has another: (recomputed, published).
    Differs(String, String),
    /// The stage is not in the published list (a parent computed on the way, say).
    Unpublished(String),
}

/// One stage's check: what it is, how it was reached, and the verdict.
#[derive(Clone, Debug)]
pub struct Check {
    pub key: Key,
    pub label: String,
    /// Recomputed here from its parents (a named stage), or a parent: found in the store or
    /// computed into it on the way (its stored digest is compared).
    pub recomputed: bool,
    pub verdict: Verdict,
    /// Wall seconds the recomputation took (0 for a parent).
    pub seconds: f64,
}

/// Recomputes each of `named` (keys of `tasks`) from its parents and compares the digest
/// with `published` (key -> hex digest); the parents themselves are computed into `store`
/// where missing (by the runner, with `opts`) and their stored digests compared too.
/// `scratch` receives the named stages' checkpoints, so that a recomputation never resumes
/// from one the store holds.
///
/// Errors: a stage failed, the run was interrupted, or the store failed.
pub fn verify<T: Task + Clone>(
    tasks: &[T],
    named: &[Key],
    published: &HashMap<Key, String>,
    store: &Store,
    scratch: &Store,
    opts: &Options,
    stop: &AtomicBool,
) -> Result<Vec<Check>> {
    let index: HashMap<Key, usize> = tasks.iter().enumerate().map(|(i, t)| (t.key(), i)).collect();
    // A named stage that is another's ancestor is computed on the way too (and then
    // recomputed on its own).
    let before: Vec<T> = ancestors(tasks, &index, named)
        .iter()
        .map(|&i| tasks[i].clone())
        .collect();
    let summary = runner::run(&before, store, opts, stop)?;
    if let Some((label, why)) = summary.failed.first() {
        return Err(crate::Error::Unstable(format!("parent {label} failed: {why}")));
    }
    let mut checks = Vec::new();
    for t in &before {
        let stored = store.manifest(&t.key()).map(|m| m.digest).unwrap_or_default();
        checks.push(Check {
            key: t.key(),
            label: t.label().to_string(),
            recomputed: false,
            verdict: compare(&t.key(), &stored, published),
            seconds: 0.0,
        });
    }
    for key in named {
        let t = &tasks[index[key]];
        let started = Instant::now();
        let digest = recompute(t, store, scratch, stop)?;
        checks.push(Check {
            key: *key,
            label: t.label().to_string(),
            recomputed: true,
            verdict: compare(key, &digest, published),
            seconds: started.elapsed().as_secs_f64(),
        });
    }
    Ok(checks)
}

/// The digest of `task`'s payload computed afresh from its stored parents.
fn recompute(task: &dyn Task, store: &Store, scratch: &Store, stop: &AtomicBool) -> Result<String> {
    scratch.clear_checkpoints(&task.key());
    let parents = Parents::Stored {
        keys: task.input().parents().to_vec(),
        store,
    };
    let ctl = Control {
        checkpoint_every: Duration::from_secs(3600),
        stop,
        progress: &|_, _| {},
        resumed: &|_| {},
    };
    let out = exec::run(task, &parents, scratch, &ctl)?;
    scratch.clear_checkpoints(&task.key());
    Ok(Key::digest(&out.payload).hex())
}

fn compare(key: &Key, digest: &str, published: &HashMap<Key, String>) -> Verdict {
    match published.get(key) {
        Some(p) if p == digest => Verdict::Same,
        Some(p) => Verdict::Differs(digest.to_string(), p.clone()),
        None => Verdict::Unpublished(digest.to_string()),
    }
}

/// The positions in `tasks` of every ancestor of `named`, parents before children.
fn ancestors<T: Task>(tasks: &[T], index: &HashMap<Key, usize>, named: &[Key]) -> Vec<usize> {
    let mut seen = HashSet::new();
    let mut todo: Vec<Key> = named
        .iter()
        .filter_map(|k| index.get(k))
        .flat_map(|&i| tasks[i].input().parents().to_vec())
        .collect();
    while let Some(k) = todo.pop() {
        if let Some(&i) = index.get(&k)
            && seen.insert(i)
        {
            todo.extend(tasks[i].input().parents().iter().copied());
        }
    }
    // The graph lists parents before children: its order is a topological one.
    let mut out: Vec<usize> = seen.into_iter().collect();
    out.sort_unstable();
    out
}
