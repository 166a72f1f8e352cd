//! `jampipe run`: compute what a pipeline needs and is missing, then write its results.

use super::StudyArgs;
use crate::engine::runner::{self, Options, Summary};
use crate::engine::{Store, sysinfo};
use crate::results;
use crate::study::{Graph, Pipeline};
use crate::{Error, Result, input_err};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Run a pipeline: every stage it needs that is not in the store, resuming partial stages
/// from their last checkpoint, then write results/<study>/ (tables, figures, summary.json)
/// and print the study's headline numbers beside the paper's.
///
/// Stopping with Ctrl-C or SIGTERM saves a checkpoint first; run the same command again to
/// go on. Several runs may share one store: a stage another run is computing is waited
/// for, not computed twice.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    study: StudyArgs,
    /// Stages run at once (independent branches; default: the number of cores). They
    /// share one pool of --threads threads, so small systems keep every core busy.
    #[arg(long)]
    jobs: Option<usize>,
    /// Threads for the force computation (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    #[command(flatten)]
    common: Common,
}

/// What `run` and `worker` share.
#[derive(clap::Args, Debug)]
pub struct Common {
    /// Directory under which the study's results go, in <DIR>/<study>/ (default: results),
    /// so studies sharing one directory keep their files apart.
    #[arg(long)]
    results: Option<PathBuf>,
    /// Wall-clock seconds between mid-stage checkpoints.
    #[arg(long, default_value_t = 300.0)]
    checkpoint_seconds: f64,
    /// Run stages again that failed in an earlier run (e.g. after lowering dt).
    #[arg(long)]
    retry_failed: bool,
    /// Say only failures and the closing summary: no progress, no line per stage.
    #[arg(long, short = 'q')]
    pub(super) quiet: bool,
}

/// Prints a line to stdout; a closed stdout (`run ... | head`) drops it rather than
/// panicking, so the run goes on and keeps its work.
macro_rules! say_line {
    ($($arg:tt)*) => {{
        use std::io::Write;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}
pub(super) use say_line as say;

/// The most stages, or threads, per core that a run accepts.
const MAX_PER_CORE: usize = 64;

/// The longest interval between checkpoints: a year.
const MAX_CHECKPOINT_SECONDS: f64 = 3.2e7;

pub fn run(args: Args) -> Result<()> {
    crate::engine::lease::stale_setting()?;
    let started = Instant::now();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (pipeline, graph, store, opts) = args.study.open_checked(|p| {
        check_study_dir(&args.common, p)?;
        options(&args.common, args.jobs.unwrap_or(cores), args.threads)
    })?;
    let stop = sysinfo::stop_on_signals();
    if !opts.quiet {
        say!(
            "study {}: {} stages, store {}",
            pipeline.study.0,
            graph.stages.len(),
            store.root().display()
        );
    }
    let (graph, summary) = match rounds(&pipeline, graph, &store, &opts, stop) {
        Err(Error::Interrupted(why)) => return Err(stopped(&why, &store, &args.study, &args.common)),
        other => other?,
    };
    let missing = write_results(&args.common, &pipeline, &graph, &store)?;
    report(&summary, started.elapsed().as_secs_f64());
    if missing > 0 {
        say!("{} and left out of the results", branches_incomplete(missing));
    }
    if summary.failed.is_empty() && missing > 0 {
        // Every stage ran, yet some are not in the store: removed meanwhile (a gc).
        return Err(Error::Corrupt(format!(
            "{} although no stage failed: their stages left the store during the run (a gc?); run again to compute them",
            branches_incomplete(missing)
        )));
    }
    failures(&summary, &args.study)
}

/// Runs `graph`; with targets, then the extensions its new analyses ask for
/// (`study::targets`), until no point grows. Returns the last graph and the runs' summary.
///
/// Errors: as [`runner::run`], or a stored analysis that does not decode.
pub(super) fn rounds(
    pipeline: &Pipeline,
    mut graph: Graph,
    store: &Store,
    opts: &Options,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<(Graph, Summary)> {
    let mut summary = runner::run(&graph.stages, store, opts, stop)?;
    while pipeline.targets.is_some() && summary.failed.is_empty() && summary.left == 0 {
        let crate::study::targets::Expansion {
            graph: next,
            points: states,
            ..
        } = crate::study::targets::expand(pipeline, store)?;
        let new = next.stages.iter().filter(|s| graph.get(&s.key).is_none()).count();
        if new == 0 {
            break;
        }
        if !opts.quiet {
            let grown = states
                .iter()
                .filter(|s| s.status == crate::study::targets::Status::Pending)
                .count();
            say!("targets: {grown} points below their targets extended, {new} new stages");
        }
        graph = next;
        summary.then(runner::run(&graph.stages, store, opts, stop)?);
    }
    Ok((graph, summary))
}

/// What a run stopped by a signal says: what it did, that the store keeps it, and the
/// command that resumes.
pub(super) fn stopped(why: &str, store: &Store, study: &StudyArgs, common: &Common) -> Error {
    let results = common
        .results
        .as_ref()
        .map_or(String::new(), |r| format!(" --results {}", r.display()));
    Error::Interrupted(format!(
        "the run stops ({why}). Finished stages and each running stage's last checkpoint stay in {}; `jampipe run {} --store {}{results}` resumes from them",
        store.root().display(),
        study.pipeline.display(),
        store.root().display()
    ))
}

/// "1 branch is incomplete", "3 branches are incomplete".
pub(super) fn branches_incomplete(k: usize) -> String {
    if k == 1 {
        "1 branch is incomplete".into()
    } else {
        format!("{k} branches are incomplete")
    }
}

/// The error for stages that failed, if any did.
pub(super) fn failures(summary: &Summary, study: &StudyArgs) -> Result<()> {
    if summary.failed.is_empty() {
        return Ok(());
    }
    Err(Error::Unstable(format!(
        "{} stages failed ({} skipped below them); `jampipe plan {}` lists them, and --retry-failed runs them again",
        summary.failed.len(),
        summary.blocked,
        study.pipeline.display()
    )))
}

/// Errors: the results directory cannot be made (checked before any work, so that a bad
/// path does not cost a study's results at its end).
fn check_results(common: &Common) -> Result<()> {
    let dir = common.results.clone().unwrap_or_else(|| PathBuf::from("results"));
    std::fs::create_dir_all(&dir).map_err(|e| input_err!("--results {}: cannot create it ({e})", dir.display()))?;
    let probe = dir.join(format!(".jampipe-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| input_err!("--results {}: cannot write there ({e})", dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Checks the values that say how to run (and where the results go) and makes the
/// runner's options.
pub(super) fn options(common: &Common, jobs: usize, threads: Option<usize>) -> Result<Options> {
    // Up to a year: beyond that a Duration would overflow, and no checkpoint is needed.
    if !(0.0..=MAX_CHECKPOINT_SECONDS).contains(&common.checkpoint_seconds) {
        return Err(input_err!(
            "--checkpoint-seconds {}: must lie in [0, {MAX_CHECKPOINT_SECONDS:e}]",
            common.checkpoint_seconds
        ));
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    // More stages or threads than a few per core only cost memory and switching.
    let most = MAX_PER_CORE * cores;
    // --threads first: a worker's --jobs defaults to its --threads, and the option to
    // blame is the one given.
    for (flag, value) in [("--threads", threads), ("--jobs", Some(jobs))] {
        match value {
            Some(0) => return Err(input_err!("{flag} 0: use at least 1")),
            Some(v) if v > most => {
                return Err(input_err!(
                    "{flag} {v}: at most {most} ({MAX_PER_CORE} per core of the {cores} here)"
                ));
            }
            _ => {}
        }
    }
    check_results(common)?;
    let mut opts = Options::new(at_once(jobs, threads.unwrap_or(cores)), threads);
    opts.checkpoint_every = Duration::from_secs_f64(common.checkpoint_seconds);
    opts.retry_failed = common.retry_failed;
    opts.bars = std::io::stdout().is_terminal();
    opts.quiet = common.quiet;
    Ok(opts)
}

/// Stages run at once: each runs on a thread of the pool, so more than its threads would
/// only claim (and lease, keeping other workers off) stages that wait for a thread.
fn at_once(jobs: usize, threads: usize) -> usize {
    if jobs > threads {
        eprintln!(
            "note: --jobs {jobs} with {threads} thread(s): a stage runs on a thread of the pool, so {threads} at once"
        );
    }
    jobs.min(threads)
}

/// Writes results/<study>/ from the store and says which files; returns the number of
/// branches left out because they are incomplete.
/// Where the study's results go: <--results or results>/<study>.
fn study_dir(common: &Common, pipeline: &Pipeline) -> PathBuf {
    common
        .results
        .clone()
        .unwrap_or_else(|| PathBuf::from("results"))
        .join(&pipeline.study.0)
}

/// Errors (exit 2, before any work): something that is no directory lies where the
/// study's results go, so the run would compute everything and then fail to write them.
pub(super) fn check_study_dir(common: &Common, pipeline: &Pipeline) -> Result<()> {
    let dir = study_dir(common, pipeline);
    match std::fs::metadata(&dir) {
        Ok(m) if !m.is_dir() => Err(input_err!(
            "{}: the study's results go there and it is a file; remove it or give --results another directory",
            dir.display()
        )),
        _ => Ok(()),
    }
}

pub(super) fn write_results(common: &Common, pipeline: &Pipeline, graph: &Graph, store: &Store) -> Result<usize> {
    let dir = study_dir(common, pipeline);
    let written = match pipeline.targets {
        Some(_) => results::write_with_targets(
            graph,
            &crate::study::targets::expand(pipeline, store)?.points,
            store,
            &dir,
        )?,
        None => results::write(graph, store, &dir)?,
    };
    if !common.quiet {
        let figures = written
            .files
            .iter()
            .filter(|f| f.parent().is_some_and(|p| p.ends_with("figures")))
            .count();
        say!(
            "results: {}/ ({} files: tables, summary.json and {figures} figure files)",
            dir.display(),
            written.files.len()
        );
        for line in results::headline::lines(&written.headline) {
            say!("{line}");
        }
    }
    // The first two in full; the rest counted (summary.json has every one).
    for w in written.warnings.iter().take(2) {
        eprintln!("warning: {w}");
    }
    if written.warnings.len() > 2 {
        eprintln!(
            "warning: and {} more points with correlated or possibly correlated snapshots (summary.json lists every one under `warnings`)",
            written.warnings.len() - 2
        );
    }
    Ok(written.missing)
}

pub(super) fn report(s: &Summary, wall: f64) {
    let work: u64 = s.ran.iter().map(|(_, _, w)| w).sum();
    say!(
        "ran {} stages ({} particle-steps), reused {}, finished by other runs {}, failed {}, skipped {}; wall time {wall:.1} s",
        s.ran.len(),
        crate::report::human(work as f64),
        s.reused,
        s.by_others,
        s.failed.len(),
        s.blocked
    );
    for (label, why) in &s.failed {
        say!("failed: {label}: {why}");
    }
    if !s.failed_optional.is_empty() {
        // Each was said with its reason as it failed; convergence.csv has them too.
        say!(
            "{} runs of the convergence study failed (a result, not an error: see the lines above and convergence.csv)",
            s.failed_optional.len()
        );
    }
}
