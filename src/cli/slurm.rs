//! `jampipe slurm`: an sbatch script for a job array of workers on one shared store,
//! written under the store for the user to read, edit and resubmit, and submitted.

use crate::study::{Graph, Pipeline};
use crate::{Error, Result, input_err};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Submit a study to Slurm as a job array of `jampipe worker`s sharing one store.
///
/// The script (under <store>/slurm/, named by study and date) asks for USR1 before the
/// time limit: each worker then checkpoints, releases its lease and exits 143, and the
/// task requeues itself to go on. Submitting the same script again resumes the study.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The pipeline file (YAML), e.g. pipelines/fss.yaml.
    pipeline: PathBuf,
    /// The store, as an absolute path on a filesystem every node sees (NFS, Lustre, GPFS).
    #[arg(long, env = "JAMPIPE_STORE")]
    store: Option<PathBuf>,
    /// Workers: tasks of the job array.
    #[arg(long)]
    workers: u64,
    /// Time limit of each task, as Slurm writes it (HH:MM:SS, D-HH:MM:SS, MM).
    #[arg(long)]
    time: Option<String>,
    /// Cores per worker; each worker runs its stages on that many threads.
    #[arg(long, default_value_t = 1)]
    cpus_per_task: u32,
    #[arg(long)]
    partition: Option<String>,
    #[arg(long)]
    account: Option<String>,
    /// Memory per task, as Slurm writes it (e.g. 4G); default: the study's largest stage
    /// once per core of the task, and a quarter more (`jampipe plan` shows it).
    #[arg(long)]
    mem: Option<String>,
    /// A further #SBATCH line, e.g. --sbatch "--qos=long" (repeatable).
    #[arg(long = "sbatch", allow_hyphen_values = true)]
    extra: Vec<String>,
    /// Print the script and submit nothing.
    #[arg(long)]
    dry_run: bool,
    /// Directory under which the results go, in <DIR>/<study>/ (default: ./results).
    #[arg(long)]
    results: Option<PathBuf>,
    /// Seconds before the time limit at which Slurm warns the workers (USR1): enough to
    /// finish a segment and write a checkpoint.
    #[arg(long, default_value_t = 300)]
    signal_seconds: u64,
    /// Seconds with nothing to compute after which a worker ends (passed to the worker).
    #[arg(long, default_value_t = 300)]
    idle_exit: u64,
    /// Wall-clock seconds between a worker's checkpoints: what a killed worker loses.
    #[arg(long, default_value_t = 300)]
    checkpoint_seconds: u64,
}

/// A task's memory when --mem is not given: the study's largest stage (`memory::peak`)
/// once per core of the task (a worker runs that many stages at once), with a quarter
/// more for the runtime, in MiB as Slurm writes it. None when no stage simulates.
fn derived_mem(stages: &[crate::study::Stage], cpus: u32) -> Option<String> {
    let (_, bytes) = super::memory::peak(stages).filter(|(_, b)| *b > 0)?;
    let mib = (bytes as f64 * cpus.max(1) as f64 * 1.25 / 1048576.0).ceil().max(100.0);
    Some(format!("{mib:.0}M"))
}

/// The most tasks an array may have here (Slurm's own MaxArraySize is often 1001).
const MAX_WORKERS: u64 = 1_000_000;
/// The most cores a task asks for: more than any node has.
const MAX_CPUS_PER_TASK: u32 = 4096;
/// The longest --idle-exit and --checkpoint-seconds a worker accepts (a year).
const MAX_WORKER_SECONDS: f64 = 3.2e7;

pub fn run(args: Args) -> Result<()> {
    let plan = Plan::check(&args)?;
    let script = plan.script(&args);
    if args.dry_run {
        print!("{script}");
        return Ok(());
    }
    let sbatch = on_path("sbatch").ok_or_else(|| {
        input_err!("sbatch not found on PATH: run this where Slurm's commands are (a login node), or see the script with --dry-run")
    })?;
    let path = plan.write(&script)?;
    let out = Command::new(&sbatch)
        .arg(&path)
        .output()
        .map_err(|e| input_err!("cannot run {}: {e}", sbatch.display()))?;
    let said = String::from_utf8_lossy(&out.stdout).trim().to_string();
    if !out.status.success() {
        let why = String::from_utf8_lossy(&out.stderr);
        let line = why.lines().find(|l| !l.trim().is_empty()).unwrap_or("no message");
        return Err(input_err!(
            "sbatch refused the job ({}): {line}; the script is {}",
            out.status,
            path.display()
        ));
    }
    println!("{said}");
    let job = said.rsplit(' ').next().unwrap_or("JOB");
    println!(
        "script: {} (submit it again with: sbatch {})",
        path.display(),
        path.display()
    );
    println!(
        "follow: squeue -j {job}   |   jampipe status {} --store {}",
        plan.pipeline.display(),
        plan.store.display()
    );
    println!("logs:   {}/{job}_<task>.out", plan.logs.display());
    Ok(())
}

/// Checked inputs of a submission.
struct Plan {
    study: String,
    stages: usize,
    /// Memory per task: --mem, else derived from the study's largest stage.
    mem: Option<String>,
    /// The pipeline has targets: the workers add stages as its points extend.
    extends: bool,
    pipeline: PathBuf,
    store: PathBuf,
    results: PathBuf,
    logs: PathBuf,
    name: String,
    jampipe: PathBuf,
}

impl Plan {
    fn check(args: &Args) -> Result<Plan> {
        if args.workers < 1 || args.workers > MAX_WORKERS {
            return Err(input_err!("--workers {}: use 1 to {MAX_WORKERS}", args.workers));
        }
        if !(1..=MAX_CPUS_PER_TASK).contains(&args.cpus_per_task) {
            return Err(input_err!(
                "--cpus-per-task {}: use 1 to {MAX_CPUS_PER_TASK}",
                args.cpus_per_task
            ));
        }
        // The worker's own ranges: a script it would refuse makes every task exit 2.
        for (flag, v) in [
            ("--idle-exit", args.idle_exit),
            ("--checkpoint-seconds", args.checkpoint_seconds),
        ] {
            if v as f64 > MAX_WORKER_SECONDS {
                return Err(input_err!(
                    "{flag} {v}: use 0 to {MAX_WORKER_SECONDS:e} seconds (a year)"
                ));
            }
        }
        let store = args.store.clone().ok_or_else(|| {
            input_err!("give the store with --store /absolute/path (or JAMPIPE_STORE) on a filesystem every node sees")
        })?;
        if !store.is_absolute() {
            return Err(input_err!(
                "--store {}: give an absolute path; the jobs run elsewhere and must find the same store",
                store.display()
            ));
        }
        let parent = store.parent().unwrap_or(Path::new("/"));
        if !store.is_dir() && !parent.is_dir() {
            return Err(input_err!(
                "--store {}: {} does not exist",
                store.display(),
                parent.display()
            ));
        }
        check_time(args)?;
        for line in args
            .extra
            .iter()
            .chain(&args.partition)
            .chain(&args.account)
            .chain(&args.mem)
        {
            if line.contains(['\n', '\r']) || line.trim().is_empty() {
                return Err(input_err!("{line:?}: an #SBATCH option must be one non-empty line"));
            }
        }
        let pipeline = absolute(&args.pipeline)?;
        let spec = Pipeline::read(&pipeline)?;
        // With targets, the stages the stored analyses have grown the study to so far.
        let graph = super::sized(&spec, Graph::expand(&spec), &crate::engine::Store::at(&store))?.0;
        let stages = graph.stages.len();
        let mem = args
            .mem
            .clone()
            .or_else(|| derived_mem(&graph.stages, args.cpus_per_task));
        let extends = spec.targets.is_some();
        let study = spec.study.0.clone();
        let results = absolute(args.results.as_deref().unwrap_or(Path::new("results")))?;
        let name = format!("{study}-{}", stamp(&crate::engine::sysinfo::now_rfc3339()));
        let logs = store.join("slurm").join(&name);
        let jampipe = std::env::current_exe().map_err(|e| Error::Input(format!("cannot find this program: {e}")))?;
        // Every path the script names, the pipeline's and this program's too: written
        // lossily, each array task would fail `no such file` after its wait in the queue.
        for p in [&store, &logs, &results, &pipeline, &jampipe] {
            let Some(text) = p.to_str() else {
                return Err(input_err!(
                    "{}: a path that is not UTF-8 cannot be written into the script exactly",
                    p.display()
                ));
            };
            // The #SBATCH lines hold the first three, unquoted.
            let in_sbatch = [&store, &logs, &results].contains(&p);
            if in_sbatch && text.contains(|c: char| c.is_whitespace() || c == '\'' || c == '"') {
                return Err(input_err!(
                    "{}: #SBATCH lines cannot hold paths with spaces or quotes",
                    p.display()
                ));
            }
        }

        Ok(Plan {
            study,
            stages,
            mem,
            extends,
            pipeline,
            store,
            results,
            logs,
            name,
            jampipe,
        })
    }

    /// Writes the script under <store>/slurm/ and creates its log folder.
    fn write(&self, script: &str) -> Result<PathBuf> {
        crate::engine::Store::open(&self.store)?;
        std::fs::create_dir_all(&self.logs).map_err(crate::error::io_err(&self.logs))?;
        let path = self.store.join("slurm").join(format!("{}.sbatch", self.name));
        std::fs::write(&path, script).map_err(crate::error::io_err(&path))?;
        Ok(path)
    }

    fn script(&self, args: &Args) -> String {
        let mut s = String::new();
        let mut line = |l: &str| {
            s.push_str(l);
            s.push('\n');
        };
        line("#!/bin/bash");
        line(&format!(
            "# {} jampipe workers for study {} ({} stages), sharing the store {}.",
            args.workers,
            self.study,
            self.stages,
            self.store.display()
        ));
        if self.extends {
            line(
                "# The pipeline has targets: its points that miss them grow by more snapshots and seeds as the workers store their analyses.",
            );
        }
        line("# Written by `jampipe slurm`. Submitting it again resumes the study from what is stored.");
        line(&format!("#SBATCH --job-name=jampipe-{}", self.study));
        line(&format!("#SBATCH --array=1-{}", args.workers));
        line(&format!("#SBATCH --cpus-per-task={}", args.cpus_per_task));
        if let Some(t) = &args.time {
            line(&format!("#SBATCH --time={t}"));
        }
        for (flag, value) in [
            ("partition", &args.partition),
            ("account", &args.account),
            ("mem", &self.mem),
        ] {
            if let Some(v) = value {
                line(&format!("#SBATCH --{flag}={v}"));
            }
        }
        line(&format!("#SBATCH --signal=B:USR1@{}", args.signal_seconds));
        line("#SBATCH --requeue");
        line("#SBATCH --open-mode=append");
        // A % in the path is one of Slurm's filename patterns unless doubled.
        let logs = self.logs.display().to_string().replace('%', "%%");
        line(&format!("#SBATCH --output={logs}/%A_%a.out"));
        for extra in &args.extra {
            line(&format!("#SBATCH {extra}"));
        }
        line("");
        line(&format!("jampipe={}", quote(&self.jampipe)));
        line(&format!(
            "\"$jampipe\" worker {} --store {} --results {} --idle-exit {} --checkpoint-seconds {} &",
            quote(&self.pipeline),
            quote(&self.store),
            quote(&self.results),
            args.idle_exit,
            args.checkpoint_seconds
        ));
        s.push_str(SIGNALS_AND_EXIT);
        s
    }
}

/// The script's end: signals passed on to the worker, its exit code read and explained.
const SIGNALS_AND_EXIT: &str = r#"worker=$!

# Slurm sends USR1 to this script alone (B:) before the time limit: pass it on; the worker
# checkpoints, releases its lease and exits 143, and this task is requeued to go on.
# TERM (scancel, preemption, the time limit itself) reaches every process of the job, the
# worker too, which checkpoints and exits 143 without a requeue: this script only waits
# (a second TERM would make the worker quit at once, without its checkpoint).
requeue=no
trap 'requeue=yes; kill -USR1 "$worker" 2>/dev/null' USR1
trap 'echo "jampipe: TERM received; the worker writes its checkpoint"' TERM

# A trapped signal ends `wait` early: wait until the worker is gone, then take its status.
code=
while kill -0 "$worker" 2>/dev/null; do wait "$worker"; code=$?; done
wait "$worker"; status=$?; [ "$status" -ne 127 ] && code=$status

case "$code" in
    0) echo "jampipe: study complete, results written" ;;
    3) echo "jampipe: nothing left for this worker to compute (idle exit)"; code=0 ;;
    143) echo "jampipe: stopped by a signal after a checkpoint"
         if [ "$requeue" = yes ]; then scontrol requeue "$SLURM_JOB_ID"; fi ;;
    *) echo "jampipe: the worker failed with exit code $code" ;;
esac
exit "$code"
"#;

/// Checks --time and that the warning signal comes well inside it.
fn check_time(args: &Args) -> Result<()> {
    if args.signal_seconds < 10 || args.signal_seconds > 65535 {
        return Err(input_err!(
            "--signal-seconds {}: use 10 to 65535 (Slurm's range)",
            args.signal_seconds
        ));
    }
    let Some(t) = &args.time else { return Ok(()) };
    let seconds = slurm_seconds(t)
        .ok_or_else(|| input_err!("--time {t:?}: write it as Slurm does, e.g. 12:00:00 or 2-00:00:00"))?;
    if 2 * args.signal_seconds > seconds {
        return Err(input_err!(
            "--time {t} leaves no work time before the warning --signal-seconds {} (use at least twice that)",
            args.signal_seconds
        ));
    }
    Ok(())
}

/// Seconds of a Slurm time limit: MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS (minutes
/// and seconds below 60 where a larger unit leads, hours below 24 after days), or
/// UNLIMITED / INFINITE (u64::MAX).
fn slurm_seconds(t: &str) -> Option<u64> {
    if t.eq_ignore_ascii_case("unlimited") || t.eq_ignore_ascii_case("infinite") {
        return Some(u64::MAX);
    }
    let num = |s: &str| -> Option<u64> {
        (!s.is_empty() && s.len() <= 6 && s.bytes().all(|b| b.is_ascii_digit())).then(|| s.parse().ok())?
    };
    let (days, rest) = match t.split_once('-') {
        Some((d, rest)) => (num(d)?, Some(rest)),
        None => (0, None),
    };
    let parts: Vec<u64> = rest.unwrap_or(t).split(':').map(num).collect::<Option<_>>()?;
    let hms = match (rest.is_some(), parts.as_slice()) {
        (false, [m]) => m * 60,
        (false, [m, s]) if *s < 60 => m * 60 + s,
        (false, [h, m, s]) if *m < 60 && *s < 60 => h * 3600 + m * 60 + s,
        (true, [h, m, s]) if *h < 24 && *m < 60 && *s < 60 => h * 3600 + m * 60 + s,
        (true, [h]) if *h < 24 => h * 3600,
        (true, [h, m]) if *h < 24 && *m < 60 => h * 3600 + m * 60,
        _ => return None,
    };
    Some(days * 86_400 + hms)
}

/// "2026-12-15T15:40:00Z" as "20261215-154000".
fn stamp(rfc3339: &str) -> String {
    let digits: String = rfc3339.chars().filter(|c| c.is_ascii_digit() || *c == 'T').collect();
    digits.replace('T', "-")
}

/// A path for bash, in single quotes.
fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

fn absolute(p: &Path) -> Result<PathBuf> {
    if p.is_absolute() {
        return Ok(p.to_owned());
    }
    let here = std::env::current_dir().map_err(|e| input_err!("cannot tell the current directory: {e}"))?;
    Ok(here.join(p))
}

/// The program `name` on PATH, if there is one.
fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join(name)).find(|p| p.is_file())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slurm_time_limits() {
        assert_eq!(slurm_seconds("30"), Some(1800));
        assert_eq!(slurm_seconds("30:15"), Some(1815));
        assert_eq!(slurm_seconds("12:00:00"), Some(43_200));
        assert_eq!(slurm_seconds("2-00:00:00"), Some(172_800));
        assert_eq!(slurm_seconds("1-12"), Some(129_600));
        assert_eq!(slurm_seconds("1-00:30"), Some(88_200));
        assert_eq!(slurm_seconds("100:00:00"), Some(360_000));
        assert_eq!(slurm_seconds("UNLIMITED"), Some(u64::MAX));
        assert_eq!(slurm_seconds("infinite"), Some(u64::MAX));
        for bad in [
            "",
            "1:2:3:4",
            "ab",
            "-5",
            "1-",
            "12::00",
            "1e9",
            "25:61:61",
            "10:60",
            "1-24",
            "1-12:60:00",
        ] {
            assert_eq!(slurm_seconds(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn stamps_and_quotes() {
        assert_eq!(stamp("2026-12-15T15:40:09Z"), "20261215-154009");
        assert_eq!(quote(Path::new("/a/it's")), r"'/a/it'\''s'");
    }
}
