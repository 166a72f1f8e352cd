//! `jampipe worker`: one of many processes (a Slurm array task, or started by hand on any
//! machine) that share a store and compute a study together.

use super::StudyArgs;
use super::run::{self, Common, say};
use crate::engine::lease::Holder;
use crate::engine::sysinfo;
use crate::{Error, Result, input_err};
use std::time::{Duration, Instant};

/// Exit code: the study is complete (results written).
pub const EXIT_COMPLETE: i32 = 0;
/// Exit code: nothing to compute here for --idle-exit seconds; other workers hold the
/// stages left (or the stages below them).
pub const EXIT_IDLE: i32 = 3;
/// Exit code: stopped by SIGUSR1, SIGTERM or SIGINT after a checkpoint (128 + SIGTERM;
/// the error's own exit code). Stages that failed give 1, bad input 2.
const EXIT_STOPPED: i32 = 143;

/// Compute a study together with other workers on one store: claim a stage whose parents
/// are stored and that nobody holds, run it, publish it, repeat.
///
/// Exit codes: 0 the study is complete (this worker wrote results/<study>/), 1 stages
/// failed, 2 bad input, 3 idle (nothing to compute for --idle-exit seconds while other
/// workers hold what is left), 143 stopped by SIGUSR1/SIGTERM/SIGINT after writing a
/// checkpoint and releasing its lease (run again, or requeue, to resume).
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    study: StudyArgs,
    /// Threads for the force computation (default: $SLURM_CPUS_PER_TASK, else all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Stages run at once (default: --threads).
    #[arg(long)]
    jobs: Option<usize>,
    /// Seconds with nothing to compute after which the worker exits (code 3), so that an
    /// idle array task does not hold its allocation.
    #[arg(long, default_value_t = 300.0)]
    idle_exit: f64,
    #[command(flatten)]
    common: Common,
}

/// Seconds between looks at a stage another worker holds: often enough to take over a
/// stale lease soon, seldom enough for a shared filesystem with many workers.
const HELD_RETRY: Duration = Duration::from_secs(2);

pub fn run(args: Args) -> Result<i32> {
    crate::engine::lease::stale_setting()?;
    let started = Instant::now();
    if !(0.0..=3.2e7).contains(&args.idle_exit) {
        return Err(input_err!(
            "--idle-exit {}: must lie in [0, 3.2e7] seconds",
            args.idle_exit
        ));
    }
    let (pipeline, graph, store, (mut opts, threads)) = args.study.open_checked(|p| {
        run::check_study_dir(&args.common, p)?;
        if args.threads == Some(0) {
            return Err(input_err!("--threads 0: use at least 1"));
        }
        let threads = match args.threads {
            Some(t) => Some(t),
            None => slurm_cpus()?,
        };
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let jobs = args.jobs.or(threads).unwrap_or(cores);
        Ok((run::options(&args.common, jobs, threads)?, threads))
    })?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    opts.idle_exit = Some(Duration::from_secs_f64(args.idle_exit));
    opts.held_retry = HELD_RETRY;
    let stop = sysinfo::stop_on_signals();
    if !opts.quiet {
        say!(
            "worker {} of study {}: {} stages, store {}, {} threads, {} at once",
            Holder::me().describe(),
            pipeline.study.0,
            graph.stages.len(),
            store.root().display(),
            threads.map_or_else(|| format!("{cores} (all)"), |t| t.to_string()),
            opts.jobs,
        );
    }
    let (graph, summary) = match run::rounds(&pipeline, graph, &store, &opts, stop) {
        Err(Error::Interrupted(why)) => {
            say!("worker {why}: checkpoints written and leases released for the stages it held; exit {EXIT_STOPPED}");
            return Err(Error::Interrupted(why));
        }
        other => other?,
    };
    run::report(&summary, started.elapsed().as_secs_f64());
    run::failures(&summary, &args.study)?;
    if summary.left > 0 {
        say!(
            "worker idle for {} s with nothing to compute: {} stages left to other workers; exit {EXIT_IDLE}",
            args.idle_exit,
            summary.left
        );
        return Ok(EXIT_IDLE);
    }
    // Complete: every worker that sees it so writes the results; they are the same bytes.
    let missing = run::write_results(&args.common, &pipeline, &graph, &store)?;
    if missing > 0 {
        return Err(Error::Corrupt(format!(
            "{} although every stage ran: their stages left the store meanwhile (a gc?); run again",
            super::run::branches_incomplete(missing)
        )));
    }
    say!("study {} complete; exit {EXIT_COMPLETE}", pipeline.study.0);
    Ok(EXIT_COMPLETE)
}

/// The cores Slurm gave this task, if it runs under Slurm with --cpus-per-task.
fn slurm_cpus() -> Result<Option<usize>> {
    match std::env::var("SLURM_CPUS_PER_TASK") {
        Ok(v) if !v.trim().is_empty() => v
            .trim()
            .parse::<usize>()
            .map(Some)
            .map_err(|_| input_err!("SLURM_CPUS_PER_TASK={v:?} is not a number of cores")),
        _ => Ok(None),
    }
}
