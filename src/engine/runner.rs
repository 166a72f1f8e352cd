//! The local runner: runs the missing stages of a list of tasks (parents before children), independent branches on
//! `jobs` worker threads, with leases against other processes on the same store, progress
//! bars on a terminal and log lines otherwise.
//!
//! Every stage runs *on* a thread of one pool of `threads` threads (installed there by its
//! worker), not merely calling into it: a stage's parallel loops then split on the thread
//! that runs it, and an idle pool thread steals from whichever stage has work. Calling the
//! pool from outside instead hands every loop across threads and back, which at 1024
//! particles cost half the throughput of two stages at once in system time.

use super::cpu::Accountant;
use super::exec::{self, Control};
use super::key::Key;
use super::lease::{self, Claim};
use super::progress::Bars;
use super::store::{Manifest, Published, Store};
use super::sysinfo;
use super::task::Task;
use crate::{Error, Result};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

/// How to run (nothing here changes a result).
pub struct Options {
    /// Stages run at once (at most `threads` do).
    pub jobs: usize,
    /// Threads of the pool the stages run on (None: one per core). No result depends on it.
    pub threads: Option<usize>,
    /// Wall time between mid-stage checkpoints.
    pub checkpoint_every: Duration,
    /// Run stages again that failed in an earlier run.
    pub retry_failed: bool,
    /// Progress bars (a terminal) instead of log lines.
    pub bars: bool,
    /// Give up after this long with nothing to compute here (only stages that other
    /// processes hold, or their descendants, left): a worker that would only wait.
    pub idle_exit: Option<Duration>,
    /// How soon a stage another process holds is looked at again.
    pub held_retry: Duration,
}

impl Options {
    /// Options for a plain run: `jobs` stages at once on `threads` threads.
    pub fn new(jobs: usize, threads: Option<usize>) -> Options {
        Options {
            jobs,
            threads,
            checkpoint_every: Duration::from_secs(300),
            retry_failed: false,
            bars: false,
            idle_exit: None,
            held_retry: Duration::from_millis(500),
        }
    }
}

/// What a run did.
#[derive(Debug, Default)]
pub struct Summary {
    /// Stages computed here: (key, label, particle-steps integrated by this run).
    pub ran: Vec<(Key, String, u64)>,
    /// Stages found in the store at the start.
    pub reused: usize,
    /// Stages another process finished while this one ran.
    pub by_others: usize,
    /// Stages that failed: (label, error).
    pub failed: Vec<(String, String)>,
    /// Stages not run because a stage before them failed.
    pub blocked: usize,
    /// Stages neither stored nor failed when the run ended (held by others at an idle exit).
    pub left: usize,
    /// The run ended because it had nothing to compute for [`Options::idle_exit`].
    pub idle: bool,
}

#[derive(Clone, Debug, PartialEq)]
enum Status {
    Pending,
    Running,
    Done,
    Failed,
    Blocked,
}

/// The stages of a run and where each stands.
struct Sched<'t, T> {
    tasks: &'t [T],
    /// Positions of each stage's parents in `tasks`.
    parents: Vec<Vec<usize>>,
    status: Vec<Status>,
    /// When a stage held by another process may be tried again.
    retry_at: Vec<Instant>,
    summary: Summary,
    /// Set by a fatal error (interrupt, store failure): workers stop picking stages.
    fatal: Option<Error>,
    /// When this process last finished computing a stage (or started).
    last_busy: Instant,
    idle_exit: Option<Duration>,
    held_retry: Duration,
}

enum Pick {
    Run(usize),
    Wait,
    Finished,
}

impl<'t, T: Task> Sched<'t, T> {
    fn new(tasks: &'t [T], opts: &Options) -> Sched<'t, T> {
        let index: HashMap<Key, usize> = tasks.iter().enumerate().map(|(i, t)| (t.key(), i)).collect();
        let parents = tasks
            .iter()
            .map(|t| {
                t.input()
                    .parents()
                    .iter()
                    .map(|p| *index.get(p).expect("parents come before their children"))
                    .collect()
            })
            .collect();
        Sched {
            tasks,
            parents,
            status: vec![Status::Pending; tasks.len()],
            retry_at: vec![Instant::now(); tasks.len()],
            summary: Summary::default(),
            fatal: None,
            last_busy: Instant::now(),
            idle_exit: opts.idle_exit,
            held_retry: opts.held_retry,
        }
    }

    fn pick(&mut self) -> Pick {
        if self.fatal.is_some() {
            return Pick::Finished;
        }
        let now = Instant::now();
        let mut waiting = false;
        for i in 0..self.tasks.len() {
            match self.status[i] {
                Status::Pending => waiting = true,
                Status::Running => {
                    waiting = true;
                    continue;
                }
                _ => continue,
            }
            let parents_done = self.parents[i].iter().all(|&p| self.status[p] == Status::Done);
            if parents_done && self.retry_at[i] <= now {
                self.status[i] = Status::Running;
                return Pick::Run(i);
            }
        }
        if !waiting {
            return Pick::Finished;
        }
        // Nothing ready, nothing computing here, for long enough: stop waiting for others.
        if let Some(limit) = self.idle_exit
            && self.running() == 0
            && self.last_busy.elapsed() >= limit
        {
            self.summary.idle = true;
            return Pick::Finished;
        }
        Pick::Wait
    }

    /// Marks every stage below a failed one as blocked.
    fn block_descendants(&mut self) {
        for i in 0..self.tasks.len() {
            let below_failure = self.parents[i]
                .iter()
                .any(|&p| matches!(self.status[p], Status::Failed | Status::Blocked));
            if self.status[i] == Status::Pending && below_failure {
                self.status[i] = Status::Blocked;
                self.summary.blocked += 1;
            }
        }
    }

    fn running(&self) -> usize {
        self.status.iter().filter(|s| **s == Status::Running).count()
    }

    /// Finds what the store holds already: readable objects are done, recorded failures
    /// failed (or cleared with `retry_failed`); unreadable objects are moved aside.
    fn survey(&mut self, store: &Store, retry_failed: bool) {
        for (i, task) in self.tasks.iter().enumerate() {
            let key = task.key();
            let readable = match store.load(&key) {
                Some((_, bytes)) => match task.check(&bytes) {
                    Ok(()) => true,
                    Err(e) => {
                        store.quarantine(&key, &e.to_string());
                        false
                    }
                },
                None => false,
            };
            if readable {
                self.status[i] = Status::Done;
                self.summary.reused += 1;
            } else if let Some(why) = store.failure(&key) {
                if retry_failed {
                    store.clear_failure(&key);
                } else {
                    self.status[i] = Status::Failed;
                    self.summary.failed.push((task.label().to_string(), why));
                }
            }
        }
        self.block_descendants();
    }

    /// Records how an attempt at stage `i` went.
    fn record(&mut self, i: usize, outcome: Outcome, bars: &Bars, stop: &AtomicBool) {
        let task = &self.tasks[i];
        match outcome {
            Outcome::Ran(particle_steps) => {
                self.last_busy = Instant::now();
                self.status[i] = Status::Done;
                self.summary
                    .ran
                    .push((task.key(), task.label().to_string(), particle_steps));
            }
            Outcome::DoneElsewhere => {
                self.status[i] = Status::Done;
                self.summary.by_others += 1;
            }
            Outcome::Held => {
                self.status[i] = Status::Pending;
                self.retry_at[i] = Instant::now() + self.held_retry;
            }
            Outcome::ParentLost(p) => {
                // The parent's object was corrupt and removed: compute it again first.
                self.status[self.parents[i][p]] = Status::Pending;
                self.status[i] = Status::Pending;
            }
            Outcome::Failed(why) => {
                self.last_busy = Instant::now();
                bars.log(&format!("failed {} [{}]: {why}", task.label(), task.key().short()));
                self.status[i] = Status::Failed;
                self.summary.failed.push((task.label().to_string(), why));
                self.block_descendants();
            }
            Outcome::Fatal(e) => {
                self.status[i] = Status::Pending;
                self.fatal.get_or_insert(e);
                stop.store(true, Ordering::Relaxed);
            }
        }
    }
}

/// Runs every stage of `tasks` (parents before children) that is not in the store.
///
/// Errors: the run was interrupted, or the store failed. Stages whose computation fails
/// (e.g. an unstable time step) do not stop the run: they are recorded in the store and
/// the summary, and the stages below them are skipped.
pub fn run<T: Task>(tasks: &[T], store: &Store, opts: &Options, stop: &AtomicBool) -> Result<Summary> {
    let mut sched = Sched::new(tasks, opts);
    sched.survey(store, opts.retry_failed);
    let shared = (Mutex::new(sched), Condvar::new());
    let bars = Bars::new(opts.bars);
    let cpu = Accountant::new();
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = opts.threads {
        pool = pool.num_threads(t.max(1));
    }
    let pool = pool
        .build()
        .map_err(|e| Error::Input(format!("cannot start {:?} threads: {e}", opts.threads)))?;
    let run = Run {
        store,
        opts,
        stop,
        bars: &bars,
        cpu: &cpu,
    };
    std::thread::scope(|scope| {
        for _ in 0..opts.jobs.max(1) {
            scope.spawn(|| worker(&run, &shared, &pool));
        }
    });
    let mut sched = shared.0.into_inner().expect("no worker panicked");
    sched.summary.left = sched
        .status
        .iter()
        .filter(|s| matches!(s, Status::Pending | Status::Running))
        .count();
    match sched.fatal {
        Some(e) => Err(e),
        None => Ok(sched.summary),
    }
}

/// What every stage of one run shares.
struct Run<'a> {
    store: &'a Store,
    opts: &'a Options,
    stop: &'a AtomicBool,
    bars: &'a Bars,
    cpu: &'a Accountant,
}

fn worker<T: Task>(run: &Run, shared: &(Mutex<Sched<T>>, Condvar), pool: &rayon::ThreadPool) {
    let (lock, wake) = shared;
    loop {
        let pick = lock.lock().unwrap().pick();
        let i = match pick {
            Pick::Finished => return,
            Pick::Wait => {
                let guard = lock.lock().unwrap();
                let _ = wake.wait_timeout(guard, Duration::from_millis(200)).unwrap();
                continue;
            }
            Pick::Run(i) => i,
        };
        let (task, parents) = {
            let s = lock.lock().unwrap();
            (
                &s.tasks[i],
                s.parents[i].iter().map(|&p| &s.tasks[p]).collect::<Vec<&T>>(),
            )
        };
        let outcome = pool.install(|| attempt(task, &parents, run, || lock.lock().unwrap().running()));
        lock.lock().unwrap().record(i, outcome, run.bars, run.stop);
        wake.notify_all();
    }
}

enum Outcome {
    Ran(u64),
    DoneElsewhere,
    Held,
    /// The parent at this position of the stage's parents was unreadable.
    ParentLost(usize),
    Failed(String),
    Fatal(Error),
}

/// The verified payloads of a stage's parents; Err(position) for one that is missing or
/// unreadable (moved aside, to be computed again).
fn load_parents<T: Task>(parents: &[&T], store: &Store) -> std::result::Result<Vec<Vec<u8>>, usize> {
    let mut loaded = Vec::with_capacity(parents.len());
    for (at, parent) in parents.iter().enumerate() {
        let key = parent.key();
        let Some((_, bytes)) = store.load(&key) else {
            return Err(at);
        };
        if let Err(e) = parent.check(&bytes) {
            store.quarantine(&key, &e.to_string());
            return Err(at);
        }
        loaded.push(bytes);
    }
    Ok(loaded)
}

/// Claims, computes and publishes one stage.
fn attempt<T: Task>(task: &T, parents: &[&T], run: &Run, running: impl Fn() -> usize) -> Outcome {
    let Run {
        store,
        opts,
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
        Ok(Claim::Held(_)) => return Outcome::Held,
        Err(e) => return Outcome::Fatal(e),
    };
    // Another process may have published between our check and our claim.
    if store.has(&key) {
        return Outcome::DoneElsewhere;
    }
    // ... or failed at it: the same inputs fail the same way.
    if let Some(why) = store.failure(&key)
        && !opts.retry_failed
    {
        return Outcome::Failed(why);
    }
    let parents = match load_parents(parents, store) {
        Ok(p) => p,
        Err(at) => return Outcome::ParentLost(at),
    };
    // Work already done by an earlier, interrupted attempt is not this run's work.
    let resumed = store.checkpoint_progress(&key).unwrap_or(0);
    let started = sysinfo::now_rfc3339();
    let wall0 = Instant::now();
    let slot = cpu.enter();
    let concurrent = running();
    let bar = bars.start(task);
    let progress = |done: u64, total: u64| bar.set(done, total);
    let ctl = Control {
        checkpoint_every: opts.checkpoint_every,
        stop,
        progress: &progress,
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
            bar.finish(&format!(
                "stopped {} [{}]: {kept}, lease released",
                task.label(),
                key.short()
            ));
            return Outcome::Fatal(e);
        }
        Err(e @ (Error::Io { .. } | Error::Corrupt(_))) => {
            bar.finish(&format!("stopped {}: {e}", task.label()));
            return Outcome::Fatal(e);
        }
        Err(e) => {
            bar.finish(&format!("failed {}", task.label()));
            let why = e.to_string();
            return match store.mark_failed(&key, task.label(), &why) {
                Ok(()) => Outcome::Failed(why),
                Err(io) => Outcome::Fatal(io),
            };
        }
    };
    let steps = output.steps;
    let work = steps.saturating_sub(resumed) * task.size();
    let mut manifest = manifest_of(task, steps * task.size(), started, wall, cpu, concurrent);
    manifest.resumed_particle_steps = resumed.min(steps) * task.size();
    match store.publish(manifest, &output.payload) {
        Ok(published) => {
            store.clear_checkpoints(&key);
            let rate = work as f64 / wall.max(1e-9);
            let how = if published == Published::AlreadyThere {
                " (same bytes as another process's)"
            } else {
                ""
            };
            bar.finish(&format!(
                "done {} [{}] in {wall:.1} s, {rate:.3e} particle-steps/s{how}",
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
