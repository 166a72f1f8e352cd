//! The local runner: runs the missing stages of a list of tasks (parents before children), independent branches on
//! `jobs` worker threads, with leases against other processes on the same store, progress
//! bars on a terminal and log lines otherwise.
//!
//! Every stage runs *on* a thread of one pool of `threads` threads (installed there by its
//! worker), not merely calling into it: a stage's parallel loops then split on the thread
//! that runs it, and an idle pool thread steals from whichever stage has work. Calling the
//! pool from outside instead hands every loop across threads and back, which at 1024
//! particles cost half the throughput of two stages at once in system time.

use super::attempt::{Outcome, Run, attempt};
use super::cpu::Accountant;
use super::key::Key;
use super::progress::{Bars, Tally};
use super::store::Store;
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
    /// Say only failures (no progress, no per-stage lines).
    pub quiet: bool,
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
            quiet: false,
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
    /// Optional stages ([`Task::optional`]) that failed: (label, error). They do not
    /// fail the run.
    pub failed_optional: Vec<(String, String)>,
    /// Stages not run because a stage before them failed.
    pub blocked: usize,
    /// Stages neither stored nor failed when the run ended: more than 0 only when it
    /// gave up waiting for others ([`Options::idle_exit`]).
    pub left: usize,
}

impl Summary {
    /// Adds a later run over a larger graph to this one: its computed, failed and
    /// finished-by-others stages; the stages reused stay those found at the first start
    /// (a later run finds this one's stages too), blocked and left are the later run's.
    pub fn then(&mut self, later: Summary) {
        self.ran.extend(later.ran);
        self.by_others += later.by_others;
        self.failed.extend(later.failed);
        self.failed_optional.extend(later.failed_optional);
        self.blocked = later.blocked;
        self.left = later.left;
    }

    /// Records a failed stage, apart when it is optional.
    fn add_failure(&mut self, task: &dyn Task, why: String) {
        let list = match task.optional() {
            true => &mut self.failed_optional,
            false => &mut self.failed,
        };
        list.push((task.label().to_string(), why));
    }
}

#[derive(Clone, Debug, PartialEq)]
enum Status {
    Pending,
    Running,
    Done,
    Failed,
    Blocked,
}

/// Times a stage's parents may vanish before the run gives up (one corrupt object is
/// recomputed; a gc removing the run's work over and over is not outrun).
const MAX_PARENTS_LOST: u32 = 3;

/// The stages of a run and where each stands.
struct Sched<'t, T> {
    tasks: &'t [T],
    /// Positions of each stage's parents in `tasks`.
    parents: Vec<Vec<usize>>,
    status: Vec<Status>,
    /// When a stage held by another process may be tried again.
    retry_at: Vec<Instant>,
    /// How often each stage's parents were found gone (corrupt, or removed by a gc).
    parents_lost: Vec<u32>,
    /// Whether the run said that another process holds the stage.
    held_said: Vec<bool>,
    /// Each stage's planned work in particle-steps (guessed for relaxations).
    planned: Vec<f64>,
    /// The study's overall count and ETA (from the survey on).
    tally: Tally,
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
            parents_lost: vec![0; tasks.len()],
            held_said: vec![false; tasks.len()],
            planned: tasks
                .iter()
                .map(|t| t.planned_steps().0 as f64 * t.size() as f64)
                .collect(),
            tally: Tally::new(0, 0.0),
            summary: Summary::default(),
            fatal: None,
            last_busy: Instant::now(),
            idle_exit: opts.idle_exit,
            held_retry: opts.held_retry,
        }
    }

    fn pick(&mut self, stop: &AtomicBool) -> Pick {
        if self.fatal.is_some() {
            return Pick::Finished;
        }
        // A signal: pick nothing more. With nothing running here (every stage left is
        // held elsewhere, or waits for one that is) the run stops at once, holding
        // nothing; a running stage checkpoints and says so itself.
        if stop.load(Ordering::Relaxed) {
            if self.running() == 0 {
                self.fatal.get_or_insert(Error::Interrupted(
                    "stopped by a signal while waiting for stages that other processes hold".into(),
                ));
            }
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
                self.tally.dropped(self.planned[i]);
            }
        }
    }

    fn running(&self) -> usize {
        self.status.iter().filter(|s| **s == Status::Running).count()
    }

    /// Finds what the store holds already: readable objects are done, recorded failures
    /// failed (or cleared with `retry_failed`); unreadable objects are moved aside.
    ///
    /// Errors: an object written by a newer jampipe (left in place).
    fn survey(&mut self, store: &Store, retry_failed: bool) -> Result<()> {
        for (i, task) in self.tasks.iter().enumerate() {
            let key = task.key();
            let readable = match store.load(&key) {
                Some((_, bytes)) => match task.check(&bytes) {
                    Ok(()) => true,
                    Err(e @ Error::Newer(_)) => return Err(e),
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
                super::lease::clear_finished(store, &key);
            } else if let Some(why) = store.failure(&key) {
                if retry_failed {
                    store.clear_failure(&key);
                } else {
                    self.status[i] = Status::Failed;
                    self.summary.add_failure(task, why);
                }
            }
        }
        self.block_descendants();
        let todo: Vec<usize> = (0..self.tasks.len())
            .filter(|&i| self.status[i] == Status::Pending)
            .collect();
        self.tally = Tally::new(todo.len(), todo.iter().map(|&i| self.planned[i]).sum());
        Ok(())
    }

    /// Records how an attempt at stage `i` went.
    fn record(&mut self, i: usize, outcome: Outcome, bars: &Bars, stop: &AtomicBool) {
        let over = matches!(outcome, Outcome::Ran(_) | Outcome::DoneElsewhere | Outcome::Failed(_));
        if over {
            self.tally.finished(self.planned[i]);
        }
        self.record_status(i, outcome, stop, bars);
        // Said when the count moves (a waiting stage is retried every held_retry).
        if over && self.tasks.len() > 1 {
            bars.study(&self.tally);
        }
    }

    fn record_status(&mut self, i: usize, outcome: Outcome, stop: &AtomicBool, bars: &Bars) {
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
            Outcome::Held(holder) => {
                // Said once per stage, so that a waiting run or worker is not silent.
                if !self.held_said[i] {
                    self.held_said[i] = true;
                    bars.log(&format!(
                        "waiting: {} [{}] is being computed by {holder}",
                        task.label(),
                        task.key().short()
                    ));
                }
                self.status[i] = Status::Pending;
                self.retry_at[i] = Instant::now() + self.held_retry;
            }
            Outcome::ParentLost(p) => {
                // The parent's object was corrupt and removed: compute it again first.
                self.status[self.parents[i][p]] = Status::Pending;
                self.status[i] = Status::Pending;
                self.parents_lost[i] += 1;
                if self.parents_lost[i] > MAX_PARENTS_LOST {
                    // Something keeps removing what this run computes: stop rather than
                    // compute it again for ever.
                    self.fatal.get_or_insert(Error::Corrupt(format!(
                        "the parents of {} left the store {} times during the run: is a `jampipe gc` that does not keep this pipeline running beside it?",
                        task.label(),
                        self.parents_lost[i]
                    )));
                    stop.store(true, Ordering::Relaxed);
                }
            }
            Outcome::Failed(why) => {
                // The attempt has said so, with the reason.
                self.last_busy = Instant::now();
                self.status[i] = Status::Failed;
                self.summary.add_failure(task, why);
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
    sched.survey(store, opts.retry_failed)?;
    let shared = (Mutex::new(sched), Condvar::new());
    let bars = Bars::new(opts.bars, opts.quiet);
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
        checkpoint_every: opts.checkpoint_every,
        retry_failed: opts.retry_failed,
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
        // What was done before the signal, for the closing line.
        Some(Error::Interrupted(why)) => Err(Error::Interrupted(format!(
            "{why}; before it this run finished {} stages and reused {}, {} are left",
            sched.summary.ran.len(),
            sched.summary.reused,
            sched.summary.left
        ))),
        Some(e) => Err(e),
        None => Ok(sched.summary),
    }
}

fn worker<T: Task>(run: &Run, shared: &(Mutex<Sched<T>>, Condvar), pool: &rayon::ThreadPool) {
    let (lock, wake) = shared;
    loop {
        let pick = lock.lock().unwrap().pick(run.stop);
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
        // A panic is a bug: it must stop the run with a message, not leave the stage
        // "running" for the other workers to wait on for ever (its lease is released as
        // the panic unwinds).
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.install(|| attempt(task, &parents, run, || lock.lock().unwrap().running()))
        }))
        .unwrap_or_else(|panic| {
            let why = panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("no message");
            Outcome::Fatal(Error::Corrupt(format!(
                "stage {} stopped on an internal error (a bug in jampipe; please report it): {why}",
                task.label()
            )))
        });
        lock.lock().unwrap().record(i, outcome, run.bars, run.stop);
        wake.notify_all();
    }
}
