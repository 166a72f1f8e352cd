//! The local runner: runs the missing stages of a graph, independent branches on
//! `jobs` worker threads, with leases against other processes on the same store, progress
//! bars on a terminal and log lines otherwise.
//!
//! Every stage runs *on* a thread of one pool of `threads` threads (installed there by its
//! worker), not merely calling into it: a stage's parallel loops then split on the thread
//! that runs it, and an idle pool thread steals from whichever stage has work. Calling the
//! pool from outside instead hands every loop across threads and back, which at 1024
//! particles cost half the throughput of two stages at once in system time.

use super::cpu::Accountant;
use super::key::Key;
use super::lease::{self, Claim};
use super::store::{Manifest, Published, Store};
use super::sysinfo;
use crate::study::exec::{self, Control};
use crate::study::graph::{Graph, Stage};
use crate::study::payload::{self, Payload};
use crate::{Error, Result};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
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
}

#[derive(Clone, Debug, PartialEq)]
enum Status {
    Pending,
    Running,
    Done,
    Failed,
    Blocked,
}

struct Sched {
    status: Vec<Status>,
    /// When a stage held by another process may be tried again.
    retry_at: Vec<Instant>,
    summary: Summary,
    /// Set by a fatal error (interrupt, store failure): workers stop picking stages.
    fatal: Option<Error>,
}

enum Pick {
    Run(usize),
    Wait,
    Finished,
}

impl Sched {
    fn pick(&mut self, graph: &Graph) -> Pick {
        if self.fatal.is_some() {
            return Pick::Finished;
        }
        let now = Instant::now();
        let mut waiting = false;
        for (i, st) in graph.stages.iter().enumerate() {
            match self.status[i] {
                Status::Pending => waiting = true,
                Status::Running => {
                    waiting = true;
                    continue;
                }
                _ => continue,
            }
            let parent_done = st
                .parent()
                .is_none_or(|p| self.status[index(graph, &p)] == Status::Done);
            if parent_done && self.retry_at[i] <= now {
                self.status[i] = Status::Running;
                return Pick::Run(i);
            }
        }
        if waiting { Pick::Wait } else { Pick::Finished }
    }

    /// Marks every stage below a failed one as blocked.
    fn block_descendants(&mut self, graph: &Graph) {
        for (i, st) in graph.stages.iter().enumerate() {
            if let (Status::Pending, Some(p)) = (&self.status[i], st.parent())
                && matches!(self.status[index(graph, &p)], Status::Failed | Status::Blocked)
            {
                self.status[i] = Status::Blocked;
                self.summary.blocked += 1;
            }
        }
    }

    fn running(&self) -> usize {
        self.status.iter().filter(|s| **s == Status::Running).count()
    }
}

fn index(graph: &Graph, key: &Key) -> usize {
    graph.position(key).expect("parents are in the graph")
}

/// Runs every stage of `graph` that is not in the store.
///
/// Errors: the run was interrupted, or the store failed. Stages whose physics fails
/// (e.g. an unstable time step) do not stop the run: they are recorded in the store and
/// the summary, and the stages below them are skipped.
pub fn run(graph: &Graph, store: &Store, opts: &Options, stop: &AtomicBool) -> Result<Summary> {
    let mut sched = Sched {
        status: vec![Status::Pending; graph.stages.len()],
        retry_at: vec![Instant::now(); graph.stages.len()],
        summary: Summary::default(),
        fatal: None,
    };
    for (i, st) in graph.stages.iter().enumerate() {
        let readable = match store.load(&st.key) {
            Some((_, bytes)) => match payload::decode::<Payload>(&bytes) {
                Ok(_) => true,
                Err(e) => {
                    store.quarantine(&st.key, &e.to_string());
                    false
                }
            },
            None => false,
        };
        if readable {
            sched.status[i] = Status::Done;
            sched.summary.reused += 1;
        } else if let Some(why) = store.failure(&st.key) {
            if opts.retry_failed {
                store.clear_failure(&st.key);
            } else {
                sched.status[i] = Status::Failed;
                sched.summary.failed.push((st.label.clone(), why));
            }
        }
    }
    sched.block_descendants(graph);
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
            scope.spawn(|| worker(graph, &run, &shared, &pool));
        }
    });
    let sched = shared.0.into_inner().expect("no worker panicked");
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

fn worker(graph: &Graph, run: &Run, shared: &(Mutex<Sched>, Condvar), pool: &rayon::ThreadPool) {
    let Run {
        store,
        opts,
        stop,
        bars,
        cpu,
    } = *run;
    let (lock, wake) = shared;
    loop {
        let pick = lock.lock().unwrap().pick(graph);
        let i = match pick {
            Pick::Finished => return,
            Pick::Wait => {
                let guard = lock.lock().unwrap();
                let _ = wake.wait_timeout(guard, Duration::from_millis(200)).unwrap();
                continue;
            }
            Pick::Run(i) => i,
        };
        let stage = &graph.stages[i];
        let outcome = pool.install(|| attempt(stage, store, opts, stop, bars, cpu, || lock.lock().unwrap().running()));
        let mut s = lock.lock().unwrap();
        match outcome {
            Outcome::Ran(particle_steps) => {
                s.status[i] = Status::Done;
                s.summary.ran.push((stage.key, stage.label.clone(), particle_steps));
            }
            Outcome::DoneElsewhere => {
                s.status[i] = Status::Done;
                s.summary.by_others += 1;
            }
            Outcome::Held => {
                s.status[i] = Status::Pending;
                s.retry_at[i] = Instant::now() + Duration::from_millis(500);
            }
            Outcome::ParentLost(p) => {
                // The parent's object was corrupt and removed: compute it again first.
                s.status[index(graph, &p)] = Status::Pending;
                s.status[i] = Status::Pending;
            }
            Outcome::Failed(why) => {
                bars.log(&format!("failed {} [{}]: {why}", stage.label, stage.key.short()));
                s.status[i] = Status::Failed;
                s.summary.failed.push((stage.label.clone(), why));
                s.block_descendants(graph);
            }
            Outcome::Fatal(e) => {
                s.status[i] = Status::Pending;
                s.fatal.get_or_insert(e);
                stop.store(true, Ordering::Relaxed);
            }
        }
        wake.notify_all();
    }
}

enum Outcome {
    Ran(u64),
    DoneElsewhere,
    Held,
    ParentLost(Key),
    Failed(String),
    Fatal(Error),
}

/// Claims, computes and publishes one stage.
fn attempt(
    stage: &Stage,
    store: &Store,
    opts: &Options,
    stop: &AtomicBool,
    bars: &Bars,
    cpu: &Accountant,
    running: impl Fn() -> usize,
) -> Outcome {
    if store.has(&stage.key) {
        return Outcome::DoneElsewhere;
    }
    let _lease = match lease::claim(store, &stage.key) {
        Ok(Claim::Got(l)) => l,
        Ok(Claim::Held(_)) => return Outcome::Held,
        Err(e) => return Outcome::Fatal(e),
    };
    // Another process may have published between our check and our claim.
    if store.has(&stage.key) {
        return Outcome::DoneElsewhere;
    }
    let parent = match stage.parent() {
        None => None,
        Some(p) => match store.load(&p).map(|(_, bytes)| payload::decode::<Payload>(&bytes)) {
            Some(Ok(payload)) => Some(payload),
            Some(Err(e)) => {
                store.quarantine(&p, &e.to_string());
                return Outcome::ParentLost(p);
            }
            None => return Outcome::ParentLost(p),
        },
    };
    // Work already done by an earlier, interrupted attempt is not this run's work.
    let resumed = store.checkpoint_progress(&stage.key).unwrap_or(0);
    let started = sysinfo::now_rfc3339();
    let wall0 = Instant::now();
    let slot = cpu.enter();
    let concurrent = running();
    let bar = bars.start(stage);
    let progress = |done: u64, total: u64| bar.set(done, total);
    let ctl = Control {
        checkpoint_every: opts.checkpoint_every,
        stop,
        progress: &progress,
    };
    let result = exec::run(stage, parent.as_ref(), store, &ctl);
    let wall = wall0.elapsed().as_secs_f64();
    let cpu = cpu.leave(slot);
    let payload = match result {
        Ok(p) => p,
        Err(e @ (Error::Interrupted(_) | Error::Io { .. } | Error::Corrupt(_))) => {
            bar.finish(&format!("stopped {}: {e}", stage.label));
            return Outcome::Fatal(e);
        }
        Err(e) => {
            bar.finish(&format!("failed {}", stage.label));
            let why = e.to_string();
            return match store.mark_failed(&stage.key, &stage.label, &why) {
                Ok(()) => Outcome::Failed(why),
                Err(io) => Outcome::Fatal(io),
            };
        }
    };
    let steps = payload.steps();
    let work = steps.saturating_sub(resumed) * stage.n as u64;
    let mut manifest = manifest_of(stage, steps * stage.n as u64, started, wall, cpu, concurrent);
    manifest.resumed_particle_steps = resumed.min(steps) * stage.n as u64;
    match store.publish(manifest, &payload::encode(&payload)) {
        Ok(published) => {
            store.clear_checkpoints(&stage.key);
            let rate = work as f64 / wall.max(1e-9);
            let how = if published == Published::AlreadyThere {
                " (same bytes as another process's)"
            } else {
                ""
            };
            bar.finish(&format!(
                "done {} [{}] in {wall:.1} s, {rate:.3e} particle-steps/s{how}",
                stage.label,
                stage.key.short()
            ));
            Outcome::Ran(work)
        }
        Err(e) => Outcome::Fatal(e),
    }
}

fn manifest_of(
    stage: &Stage,
    particle_steps: u64,
    started: String,
    wall: f64,
    cpu: f64,
    concurrent: usize,
) -> Manifest {
    Manifest {
        key: stage.key.hex(),
        kind: stage.kind.name().into(),
        version: stage.kind.version(),
        label: stage.label.clone(),
        encoding: stage.input.encoding(),
        params: stage
            .input
            .params()
            .into_iter()
            .map(|(n, v)| (n.to_string(), v.to_json()))
            .collect(),
        parent: stage.parent().map(|p| p.hex()),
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

/// Progress display: one bar per running stage on a terminal, or log lines (a start line,
/// one every 30 s, and an end line) when output goes to a file.
struct Bars {
    multi: Option<MultiProgress>,
}

/// Seconds between progress lines in log mode.
const LOG_EVERY: Duration = Duration::from_secs(30);

struct Bar<'a> {
    bars: &'a Bars,
    bar: Option<ProgressBar>,
    label: String,
    /// Whether the stage's length is known (a relaxation's is estimated as it goes).
    known: bool,
    last_log: Mutex<Instant>,
    started: Instant,
}

impl Bars {
    fn new(bars: bool) -> Bars {
        Bars {
            multi: bars.then(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr())),
        }
    }

    fn log(&self, line: &str) {
        match &self.multi {
            Some(m) => {
                let _ = m.println(line);
            }
            None => println!("{line}"),
        }
    }

    fn start(&self, stage: &Stage) -> Bar<'_> {
        let bar = self.multi.as_ref().map(|m| {
            let b = m.add(ProgressBar::new(stage.steps().max(1)));
            b.set_style(
                ProgressStyle::with_template("{bar:30} {percent:>3}% {msg} ({eta} left)").expect("a valid template"),
            );
            b.set_message(stage.label.clone());
            b
        });
        if bar.is_none() {
            self.log(&format!(
                "start {} [{}], {} steps",
                stage.label,
                stage.key.short(),
                stage.steps()
            ));
        }
        Bar {
            bars: self,
            bar,
            label: stage.label.clone(),
            known: stage.steps_known(),
            last_log: Mutex::new(Instant::now()),
            started: Instant::now(),
        }
    }
}

impl Bar<'_> {
    fn set(&self, done: u64, total: u64) {
        match &self.bar {
            Some(b) => {
                b.set_length(total.max(1));
                b.set_position(done);
            }
            None => {
                let mut last = self.last_log.lock().unwrap();
                if last.elapsed() >= LOG_EVERY && done < total {
                    *last = Instant::now();
                    let frac = done as f64 / total as f64;
                    let elapsed = self.started.elapsed().as_secs_f64();
                    let eta = if frac > 0.0 {
                        elapsed * (1.0 - frac) / frac
                    } else {
                        f64::NAN
                    };
                    self.bars.log(&format!(
                        "  {} {:.1}% ({done} of {}{total} steps), about {eta:.0} s left",
                        self.label,
                        100.0 * frac,
                        if self.known { "" } else { "about " }
                    ));
                }
            }
        }
    }

    fn finish(&self, line: &str) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
        self.bars.log(line);
    }
}
