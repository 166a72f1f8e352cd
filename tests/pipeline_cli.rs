//! `jampipe run` as a process: killed with SIGKILL at several moments and resumed, it ends
//! with the same store objects and results as an uninterrupted run; two runs on one store
//! share the work without computing any stage twice.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_jampipe");

/// One branch of 1024 disks: 10000 shear steps and two relaxations (about 14000 steps
/// each), in segments of 100 checkpointed after every segment (--checkpoint-seconds 0):
/// about 2.5 s of work on one thread.
const KILLABLE: &str = "
study: killable
grid: {n: [1024], phi: [0.80], gdot: [1.0e-3]}
seeds: 1
shear: {start_strain: 1.0, equilibrate_strain: 0.0, strain: 1.0, snapshot_every: 0.5, sample_every: 0.02}
relax: {}
numerics: {segment_steps: 100}
";

/// KILLABLE sheared by error-controlled RKC (and relaxed by RKC): about 2.7 s on one
/// thread, the controller's memory crossing every 100-unit segment and checkpoint.
const KILLABLE_RKC: &str = "
study: killable
grid: {n: [1024], phi: [0.80], gdot: [1.0e-4]}
seeds: 1
shear: {start_strain: 0.5, equilibrate_strain: 0.0, strain: 0.4, snapshot_every: 0.2, sample_every: 0.02}
relax: {}
numerics: {segment_steps: 100, shear_integrator: rkc, shear_tolerance: 1.0e-2, integrator: rkc}
";

/// Four independent branches for two processes to share.
const SHARED: &str = "
study: shared
grid: {n: [256], phi: [0.8, 0.82], gdot: [1.0e-3]}
seeds: 2
shear: {start_strain: 1.0, equilibrate_strain: 0.0, strain: 1.0, snapshot_every: 0.25, sample_every: 0.02}
numerics: {segment_steps: 500}
";

fn write_pipeline(dir: &Path, text: &str) -> std::path::PathBuf {
    let p = dir.join("pipeline.yaml");
    std::fs::write(&p, text).unwrap();
    p
}

use common::jampipe_in as jampipe;

/// A run of pipeline.yaml into `store`: two stages at once asked for, on one thread.
const TWO_JOBS_ONE_THREAD: [&str; 8] = [
    "run",
    "pipeline.yaml",
    "--store",
    "store",
    "--jobs",
    "2",
    "--threads",
    "1",
];

/// Runs to the end with results in `<store>-results/<study>`.
fn run_to_end(dir: &Path, store: &str) -> Output {
    common::run_to_end(dir, "pipeline.yaml", store)
}

/// (key, status, digest) of every stage, from `jampipe plan --json`.
fn plan(dir: &Path, store: &str) -> Vec<(String, String, String)> {
    common::plan_digests(dir, "pipeline.yaml", store)
}

fn ran_count(out: &Output) -> usize {
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find(|l| l.starts_with("ran ")).expect("a summary line");
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn killed_runs_resume_to_the_same_bits() {
    killed_and_resumed(KILLABLE, "curves/rd_n1024_phi0.8_gdot1e-3_seed0_snap2.csv");
}

#[test]
fn killed_rkc_runs_resume_to_the_same_bits() {
    killed_and_resumed(KILLABLE_RKC, "curves/rd_n1024_phi0.8_gdot1e-4_seed0_snap2.csv");
}

/// Kills runs of `text` at several moments, resumes, and compares every stage and result
/// file (`curve` among them) with an uninterrupted run's.
fn killed_and_resumed(text: &str, curve: &str) {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), text);
    let started = Instant::now();
    run_to_end(dir.path(), "reference");
    let whole = started.elapsed();
    let reference = plan(dir.path(), "reference");
    assert!(reference.iter().all(|(_, status, _)| status == "done"));

    // Kill at moments spread over the run, as shares of the uninterrupted run's time: the
    // first five add up to 0.46 of it, and every attempt redoes at least its start, so
    // the run is killed mid-way at least five times on any machine, even if the killed
    // runs go twice as fast as the reference did (a test running beside it ended).
    let mut kills = 0;
    for share in [0.05, 0.12, 0.08, 0.15, 0.06, 0.1] {
        let delay_ms = (share * whole.as_millis() as f64) as u64;
        let mut child = jampipe(
            dir.path(),
            &[
                "run",
                "pipeline.yaml",
                "--store",
                "killed",
                "--threads",
                "1",
                "--jobs",
                "1",
                "--checkpoint-seconds",
                "0",
            ],
        )
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
        let started = Instant::now();
        while started.elapsed() < Duration::from_millis(delay_ms) {
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL
            kills += 1;
        }
        child.wait().unwrap();
        // Whatever is in the store after a kill is either finished and right, or absent.
        for ((key, status, digest), (rkey, _, rdigest)) in plan(dir.path(), "killed").iter().zip(&reference) {
            assert_eq!(key, rkey);
            if status == "done" {
                assert_eq!(digest, rdigest, "a finished stage after a kill differs");
            }
        }
    }
    assert!(
        kills >= 5,
        "the run must be killed mid-way at least five times (only {kills} in a run of {whole:?})"
    );
    run_to_end(dir.path(), "killed");
    assert_eq!(plan(dir.path(), "killed"), reference);
    for file in ["shear.csv", "relaxations.csv", curve] {
        let read = |store: &str| std::fs::read(dir.path().join(format!("{store}-results/killable/{file}"))).unwrap();
        assert_eq!(read("killed"), read("reference"), "{file}");
    }
    // The stages that resumed from a checkpoint say how much an earlier attempt did (its
    // CPU seconds are not in theirs); a kill lands mid-stage unless within the first
    // 100-step segment (a few ms) of one.
    let timings = std::fs::read_to_string(dir.path().join("killed-results/killable/timings.csv")).unwrap();
    let mut lines = timings.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (total, resumed) = (col("particle_steps"), col("resumed_particle_steps"));
    let mut resumed_stages = 0;
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let (t, r): (u64, u64) = (cells[total].parse().unwrap(), cells[resumed].parse().unwrap());
        assert!(r <= t, "{line}");
        resumed_stages += usize::from(r > 0);
    }
    assert!(resumed_stages >= 1, "some stage resumed from a checkpoint:\n{timings}");
}

#[test]
fn two_runs_on_one_store_compute_each_stage_once() {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), SHARED);
    let spawn = || {
        jampipe(
            dir.path(),
            &[
                "run",
                "pipeline.yaml",
                "--store",
                "store",
                "--threads",
                "1",
                "--jobs",
                "1",
            ],
        )
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    assert!(a.status.success() && b.status.success());
    let stages = plan(dir.path(), "store");
    let (ran_a, ran_b) = (ran_count(&a), ran_count(&b));
    assert_eq!(
        ran_a + ran_b,
        stages.len(),
        "every stage computed exactly once: {ran_a} + {ran_b}"
    );
    assert!(ran_a > 0 && ran_b > 0, "both runs did work: {ran_a}, {ran_b}");
    // And the shared store equals one computed by a single run.
    run_to_end(dir.path(), "alone");
    assert_eq!(plan(dir.path(), "alone"), stages);
}

#[test]
fn a_rerun_writes_identical_results_and_computes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), SHARED);
    let first = run_to_end(dir.path(), "s1");
    let second = run_to_end(dir.path(), "s2");
    assert_eq!(plan(dir.path(), "s1"), plan(dir.path(), "s2"));
    let again = run_to_end(dir.path(), "s1");
    assert_eq!(ran_count(&again), 0);
    assert!(ran_count(&first) > 0 && ran_count(&second) > 0);
    // Log mode counts the study's stages after each one, up to all of them.
    let log = String::from_utf8_lossy(&first.stdout);
    let n = ran_count(&first);
    assert!(log.contains(&format!("study: 1 of {n} stages (")), "{log}");
    assert!(
        log.contains(&format!("study: {n} of {n} stages (100 % of the work)")),
        "{log}"
    );
    // --quiet: only the closing summary.
    let quiet = jampipe(
        dir.path(),
        &["run", "pipeline.yaml", "--store", "s3", "--results", "s3-results", "-q"],
    )
    .output()
    .unwrap();
    assert!(quiet.status.success(), "{}", String::from_utf8_lossy(&quiet.stderr));
    let lines: Vec<String> = String::from_utf8_lossy(&quiet.stdout)
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(lines[0].starts_with(&format!("ran {n} stages")), "{lines:?}");
    let read = |store: &str, file: &str| {
        std::fs::read_to_string(dir.path().join(format!("{store}-results/shared/{file}"))).unwrap()
    };
    assert_eq!(read("s1", "shear.csv").lines().count(), 5, "a header and four branches");
    let mut files: Vec<String> = std::fs::read_dir(dir.path().join("s1-results/shared"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    files.sort();
    assert_eq!(
        files,
        [
            "cost.csv",
            "digests",
            "figures",
            "points.csv",
            "shear.csv",
            "summary.json",
            "timings.csv"
        ]
    );
    // Every file but the measured seconds (timings.csv, cost.csv and the figure of the
    // error against CPU time) is identical between the two runs, figures included.
    for file in ["points.csv", "shear.csv", "summary.json"] {
        assert_eq!(read("s1", file), read("s2", file), "{file}");
    }
    let figures = std::fs::read_dir(dir.path().join("s1-results/shared/figures")).unwrap();
    let mut count = 0;
    for f in figures {
        let name = f.unwrap().file_name().into_string().unwrap();
        if name.starts_with("error_against_cpu_time") {
            continue;
        }
        let bytes =
            |store: &str| std::fs::read(dir.path().join(format!("{store}-results/shared/figures/{name}"))).unwrap();
        assert_eq!(bytes("s1"), bytes("s2"), "{name}");
        count += 1;
    }
    assert!(count >= 2, "the figures of the steady shear are drawn");
    assert_ne!(
        read("s1", "timings.csv"),
        read("s2", "timings.csv"),
        "timings hold measured seconds"
    );
}

#[test]
fn gc_keeps_what_a_pipeline_reaches_and_removes_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), SHARED);
    run_to_end(dir.path(), "store");
    let all = plan(dir.path(), "store").len();
    // Keep a pipeline with one density and two of the four snapshots.
    let kept = SHARED
        .replace("phi: [0.8, 0.82]", "phi: [0.8]")
        .replace(", strain: 1.0,", ", strain: 0.5,");
    std::fs::write(dir.path().join("kept.yaml"), &kept).unwrap();
    let gc = |extra: &[&str]| {
        let mut args = vec!["gc", "--keep", "kept.yaml", "--store", "store"];
        args.extend(extra);
        let out = jampipe(dir.path(), &args).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap()
    };
    let dry = gc(&["--dry-run"]);
    // Removed: both seeds of phi 0.82 (init, equilibrate, 4 snapshots), the last two
    // snapshots of each seed of phi 0.8, and the analysis of both points and their fit
    // (the kept pipeline's point at phi 0.8 has other snapshots, so another analysis).
    let removed = 2 * 6 + 2 * 2 + 3;
    assert!(dry.contains(&format!("{removed} stages")), "{dry}");
    assert_eq!(plan(dir.path(), "store").len(), all, "a dry run removes nothing");
    // Without --force, finished stages of (maybe) another study are not removed.
    let out = jampipe(dir.path(), &["gc", "--keep", "kept.yaml", "--store", "store"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("would remove {} finished stages", removed)) && err.contains("--force"),
        "{err}"
    );
    assert_eq!(plan(dir.path(), "store").len(), all, "a refused gc removes nothing");
    let real = gc(&["--force"]);
    assert!(real.contains(&format!("{removed} stages")), "{real}");
    std::fs::write(dir.path().join("pipeline.yaml"), &kept).unwrap();
    // Every simulation stage is kept; only the analysis of the shorter shear is to do.
    let out = jampipe(dir.path(), &["plan", "pipeline.yaml", "--json", "--store", "store"])
        .output()
        .unwrap();
    let stages: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let to_do: Vec<&str> = stages
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["status"] != "done")
        .map(|s| s["kind"].as_str().unwrap())
        .collect();
    assert_eq!(to_do, ["analyze", "fit"]);
    let refused = jampipe(dir.path(), &["gc", "--store", "store"]).output().unwrap();
    assert_eq!(refused.status.code(), Some(2), "gc without --keep or --all is refused");
}

#[test]
fn a_lease_dated_in_the_future_does_not_block_its_stage_for_ever() {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), SHARED);
    let stages = plan(dir.path(), "store");
    let (first, ..) = &stages[0];
    jampipe::engine::Store::open(&dir.path().join("store")).unwrap();
    // Held by a process of another host whose clock runs a day ahead.
    let lease = dir.path().join("store/leases").join(format!("{first}.lease"));
    std::fs::write(
        &lease,
        "{\"pid\":1,\"host\":\"elsewhere\",\"since\":\"2099-01-01T00:00:00Z\"}\n",
    )
    .unwrap();
    let ahead = std::time::SystemTime::now() + Duration::from_secs(86_400);
    std::fs::File::options()
        .write(true)
        .open(&lease)
        .unwrap()
        .set_modified(ahead)
        .unwrap();
    // status says the heartbeat lies ahead, not "86400 s ago".
    let status = jampipe(dir.path(), &["status", "pipeline.yaml", "--store", "store"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&status.stdout);
    assert!(
        said.contains("s in the future (its clock is ahead of this one's)"),
        "{said}"
    );
    // A stale time that is no duration (inf, above a year) is refused, not made 60 s.
    for value in ["inf", "1e10"] {
        let out = jampipe(dir.path(), &["run", "pipeline.yaml", "--store", "store"])
            .env("JAMPIPE_LEASE_STALE_SECONDS", value)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{value}");
    }
    let mut child = jampipe(
        dir.path(),
        &["run", "pipeline.yaml", "--store", "store", "--results", "r"],
    )
    .stdout(Stdio::null())
    .spawn()
    .unwrap();
    // The run takes the lease over at once; one still blocked after a minute is killed.
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("the run is blocked by the lease");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(status.success());
    assert!(plan(dir.path(), "store").iter().all(|(_, status, _)| status == "done"));
}

#[test]
fn absurd_job_thread_and_checkpoint_values_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), SHARED);
    for args in [
        ["--jobs", "18446744073709551615"],
        ["--threads", "100000"],
        ["--jobs", "0"],
        ["--checkpoint-seconds", "1e20"],
        ["--checkpoint-seconds", "nan"],
    ] {
        let mut all = vec!["run", "pipeline.yaml", "--store", "store"];
        all.extend(args);
        let mut child = jampipe(dir.path(), &all)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Refused at once; a run that took such a value would spin (it once did).
        let deadline = Instant::now() + Duration::from_secs(30);
        while child.try_wait().unwrap().is_none() {
            if Instant::now() > deadline {
                child.kill().unwrap();
                panic!("{args:?} was not refused");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(args[0]) && err.lines().count() == 1, "{args:?}: {err}");
    }
}

#[test]
fn a_closed_stdout_neither_panics_nor_stops_a_run() {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), SHARED);
    // `jampipe run ... | head -1`: the reader goes away after the first line.
    let mut child = jampipe(
        dir.path(),
        &["run", "pipeline.yaml", "--store", "store", "--results", "r"],
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let mut first = [0u8; 1];
    use std::io::Read;
    child.stdout.take().unwrap().read_exact(&mut first).unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && !err.contains("panicked"), "{err}");
    assert!(plan(dir.path(), "store").iter().all(|(_, status, _)| status == "done"));
    // `jampipe plan ... | head -1` ends quietly: a plan of 26 000 stages (about 3 MB,
    // far more than a pipe holds) is still being written when the reader goes.
    std::fs::write(dir.path().join("big.yaml"), SHARED.replace("seeds: 2", "seeds: 2000")).unwrap();
    let mut child = jampipe(dir.path(), &["plan", "big.yaml", "--store", "store"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdout.take().unwrap().read_exact(&mut first).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"));
}

#[test]
fn a_missing_or_binary_pipeline_file_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("binary.yaml"), [0xff, 0xfe, 0x00, 0x41]).unwrap();
    for (file, want) in [("absent.yaml", "no such file"), ("binary.yaml", "not UTF-8 text")] {
        let out = jampipe(dir.path(), &["plan", file, "--store", "store"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains(want), "{file}: {err}");
    }
}

#[test]
fn gc_leaves_another_hosts_live_writes_alone() {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), SHARED);
    jampipe::engine::Store::open(&dir.path().join("store")).unwrap();
    let tmp = dir.path().join("store/tmp");
    // A write in progress on another node (its pid means nothing here), one of another
    // node untouched for two days, one of a dead process of this machine, and one named
    // by this host alone (an older version's name, or another PID namespace's: judged by
    // age like another node's, so kept while fresh).
    let live = tmp.join("ckpt-4294967295-1@another-node~0badcafe");
    let old = tmp.join("ckpt-2-0@another-node~0badcafe");
    let here = jampipe::engine::store::writer_identity();
    let dead = tmp.join(format!("ckpt-4294967295-0@{here}"));
    let host_only = tmp.join(format!("ckpt-4294967295-2@{}", jampipe::engine::sysinfo::host()));
    for d in [&live, &old, &dead, &host_only] {
        std::fs::create_dir_all(d).unwrap();
        std::fs::write(d.join("payload.zst"), b"x").unwrap();
    }
    let two_days_ago = std::time::SystemTime::now() - Duration::from_secs(2 * 86_400);
    std::fs::File::open(&old).unwrap().set_modified(two_days_ago).unwrap();
    let out = jampipe(dir.path(), &["gc", "--all", "--store", "store"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(live.exists(), "another host's write in progress is kept");
    assert!(host_only.exists(), "a fresh write named by the host alone is kept");
    assert!(!old.exists() && !dead.exists(), "leftovers are removed");
}

#[test]
fn gc_on_a_read_only_store_reports_nothing_removed_and_fails() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
    write_pipeline(dir.path(), SHARED);
    run_to_end(dir.path(), "store");
    let store = dir.path().join("store");
    let objects_before = std::fs::read_dir(store.join("objects")).unwrap().count();
    // Root ignores file modes: there the store is read-only to an unprivileged user.
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    let out = if root {
        if Command::new("runuser").arg("--help").output().is_err() {
            // CI runs as root and has runuser (util-linux): there the skip is a failure.
            assert!(
                std::env::var_os("JAMPIPE_REQUIRE_RUNUSER").is_none(),
                "JAMPIPE_REQUIRE_RUNUSER is set but runuser is missing"
            );
            eprintln!("skipped: running as root without runuser, the store cannot be made read-only");
            return;
        }
        Command::new("runuser")
            .args(["-u", "nobody", "--", BIN, "gc", "--all", "--store"])
            .arg(&store)
            .env_remove("JAMPIPE_STORE")
            .output()
            .unwrap()
    } else {
        let mut stack = vec![store.clone()];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                }
            }
            std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o555)).unwrap();
        }
        jampipe(dir.path(), &["gc", "--all", "--store", "store"])
            .output()
            .unwrap()
    };
    let said = String::from_utf8_lossy(&out.stdout);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "gc on a read-only store must fail: {said}");
    assert!(!said.lines().any(|l| l.starts_with("removed ")), "{said}");
    assert!(said.contains("could not remove"), "{said}");
    assert!(err.contains("could not be removed"), "{err}");
    assert!(
        said.contains("0 stages or checkpoints") && said.contains("freed 0.0 MB (0 bytes)"),
        "{said}"
    );
    assert_eq!(
        std::fs::read_dir(store.join("objects")).unwrap().count(),
        objects_before
    );
}

/// Ctrl-C exits 130 and SIGTERM 143 (the shell's 128 + signal), each after saying which
/// checkpoint it kept; the next run says it resumes from it.
#[test]
fn a_signal_sets_the_exit_code_and_the_rerun_resumes() {
    let dir = tempfile::tempdir().unwrap();
    // Snapshots of 20 000 steps (about 1.5 s each): a signal sent once a checkpoint exists
    // lands inside a stage that has one.
    let long = KILLABLE.replace("strain: 1.0, snapshot_every: 0.5", "strain: 8.0, snapshot_every: 4.0");
    assert_ne!(long, KILLABLE);
    write_pipeline(dir.path(), &long);
    let checkpoints = |dir: &Path| -> std::collections::HashSet<PathBuf> {
        let Ok(stages) = std::fs::read_dir(dir.join("s/partial")) else {
            return Default::default();
        };
        stages
            .flatten()
            .filter_map(|s| std::fs::read_dir(s.path()).ok())
            .flat_map(|files| files.flatten())
            .map(|f| f.path())
            .filter(|f| f.file_name().is_some_and(|n| n.to_string_lossy().starts_with("ckpt-")))
            .collect()
    };
    let mut said = String::new();
    for (signal, code) in [(libc::SIGINT, 130), (libc::SIGTERM, 143)] {
        let before = checkpoints(dir.path());
        let mut child = jampipe(
            dir.path(),
            &[
                "run",
                "pipeline.yaml",
                "--store",
                "s",
                "--threads",
                "1",
                "--jobs",
                "1",
                "--checkpoint-seconds",
                "0",
            ],
        )
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
        // Wait for a new checkpoint of the stage in progress (the first run: any).
        let deadline = Instant::now() + Duration::from_secs(60);
        while checkpoints(dir.path()).is_subset(&before) && child.try_wait().unwrap().is_none() {
            assert!(Instant::now() < deadline, "no checkpoint appeared");
            std::thread::sleep(Duration::from_millis(5));
        }
        // SAFETY: kill on the pid of a child this test owns.
        assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
        let deadline = Instant::now() + Duration::from_secs(60);
        while child.try_wait().unwrap().is_none() {
            assert!(Instant::now() < deadline, "the run did not stop after signal {signal}");
            std::thread::sleep(Duration::from_millis(20));
        }
        let out = child.wait_with_output().unwrap();
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(out.status.code(), Some(code), "signal {signal}: {text}");
        // Which checkpoint was kept (or that the stage had none yet: a signal can land
        // between two stages).
        assert!(
            text.contains("checkpoint at step") || text.contains("nothing to keep"),
            "{text}"
        );
        // It says that the run stops, what it did, and how to resume (the command, with
        // the store it was given); not "error".
        assert!(
            text.contains("stopped: the run stops")
                && text.contains("before it this run finished")
                && text.contains("`jampipe run pipeline.yaml --store s` resumes from them")
                && !text.contains("error:"),
            "{text}"
        );
        // A stop within a stage says which step its checkpoint keeps.
        if text.contains("stopped at step") {
            assert!(text.contains("the checkpoint keeps"), "{text}");
        }
        said.push_str(&text);
    }
    let out = run_to_end(dir.path(), "s");
    said.push_str(&String::from_utf8_lossy(&out.stdout));
    assert!(said.contains("checkpoint at step"), "no run kept a checkpoint: {said}");
    assert!(
        said.contains("resuming ") && said.contains("from its checkpoint at step"),
        "{said}"
    );
}

/// Waits for a child with a deadline; kills it and fails the test if it hangs.
fn wait_or_kill(mut child: std::process::Child, secs: u64, what: &str) -> std::process::ExitStatus {
    let deadline = Instant::now() + Duration::from_secs(secs);
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("{what} did not end within {secs} s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn show_ends_on_a_manifest_that_is_its_own_parent() {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), SHARED);
    run_to_end(dir.path(), "store");
    let (key, _, _) = plan(dir.path(), "store").into_iter().nth(1).unwrap();
    // --json is one object, nothing else on stdout: the equilibrate stage's chain and
    // children.
    let out = jampipe(dir.path(), &["show", &key[..12], "--json", "--store", "store"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("show --json prints one JSON value");
    assert_eq!(v["status"], "done");
    assert_eq!(v["manifest"]["key"], key.as_str());
    assert_eq!(v["parents"].as_array().unwrap().len(), 1, "{v}");
    assert!(!v["children"].as_array().unwrap().is_empty(), "{v}");
    let manifest = dir
        .path()
        .join("store/objects")
        .join(&key[..2])
        .join(&key)
        .join("manifest.json");
    let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    m["parent"] = serde_json::Value::String(key.clone());
    std::fs::write(&manifest, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    let child = jampipe(dir.path(), &["show", &key[..12], "--store", "store"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_or_kill(child, 30, "show of a self-parented manifest");
}

#[test]
fn a_run_beside_a_looping_gc_ends_and_never_exits_0_with_branches_missing() {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), SHARED);
    let other = dir.path().join("other.yaml");
    let other_text = SHARED.replace("study: shared", "study: other").replace("0.82", "0.84");
    std::fs::write(&other, other_text).unwrap();
    let run = jampipe(dir.path(), &TWO_JOBS_ONE_THREAD)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = run.id();
    // gc keeps only the other study: everything the run publishes may vanish under it.
    let stop = std::sync::atomic::AtomicBool::new(false);
    let (out, gcs) = std::thread::scope(|s| {
        let looping = s.spawn(|| {
            let mut n = 0;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let _ = jampipe(
                    dir.path(),
                    &["gc", "--keep", "other.yaml", "--force", "--store", "store"],
                )
                .output();
                n += 1;
            }
            n
        });
        let watchdog = s.spawn(|| {
            let deadline = Instant::now() + Duration::from_secs(120);
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                if Instant::now() > deadline {
                    let _ = Command::new("kill").args(["-KILL", &pid.to_string()]).status();
                    return true;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
            false
        });
        let out = run.wait_with_output().unwrap();
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        assert!(
            !watchdog.join().unwrap(),
            "the run did not end within 2 minutes beside a gc"
        );
        (out, looping.join().unwrap())
    });
    assert!(gcs > 0, "gc ran beside the run");
    let said = String::from_utf8_lossy(&out.stdout);
    let err = String::from_utf8_lossy(&out.stderr);
    if out.status.success() {
        assert!(!said.contains("incomplete"), "exit 0 with branches missing:\n{said}");
    } else {
        assert!(
            err.contains("left the store") && err.lines().filter(|l| l.starts_with("error:")).count() == 1,
            "{err}"
        );
    }
}

#[test]
fn commands_that_only_read_create_no_store() {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), SHARED);
    // plan shows every stage pending, with a note, and leaves no store behind.
    let out = jampipe(dir.path(), &["plan", "pipeline.yaml", "--store", "nowhere"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no store at nowhere yet"));
    // status, show and gc say the store is not there (exit 2).
    for args in [
        &["status", "pipeline.yaml", "--store", "nowhere"][..],
        &["show", "abcdef", "--store", "nowhere"][..],
        &["gc", "--all", "--store", "nowhere"][..],
    ] {
        let out = jampipe(dir.path(), args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("store not found: nowhere"), "{args:?}: {err}");
    }
    assert!(
        !dir.path().join("nowhere").exists(),
        "a read-only command created the store"
    );
}

/// `jampipe export` writes a stored snapshot, named by a key prefix or by a pipeline and a
/// selection, as the same file either way, with the stage on the comment line; an
/// ambiguous selection and a missing directory are refused with exit 2.
#[test]
fn export_writes_a_stored_snapshot() {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), SHARED);
    run_to_end(dir.path(), "store");
    let export = |args: &[&str]| {
        let mut all = vec!["export"];
        all.extend(args);
        all.extend(["--store", "store"]);
        jampipe(dir.path(), &all).output().unwrap()
    };
    let out = export(&[
        "pipeline.yaml",
        "--phi",
        "0.82",
        "--seed",
        "1",
        "--snapshot",
        "3",
        "-o",
        "a.xyz",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let said = String::from_utf8_lossy(&out.stdout);
    let key = said.split('(').nth(1).unwrap().split(':').next().unwrap().to_string();
    assert!(
        said.contains("snapshot 3/4") && said.contains("phi=0.82") && said.contains("seed=1"),
        "{said}"
    );
    let out = export(&[&key, "-o", "b.xyz"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (a, b) = (
        std::fs::read_to_string(dir.path().join("a.xyz")).unwrap(),
        std::fs::read_to_string(dir.path().join("b.xyz")).unwrap(),
    );
    assert_eq!(a, b);
    let header = a.lines().nth(1).unwrap();
    assert!(
        header.contains(&format!("jampipe_key={key}")) && header.contains("jampipe_stage=snapshot"),
        "{header}"
    );
    assert!(
        header.contains("jampipe_stage_sheared_strain=0.25") && header.contains(" strain="),
        "{header}"
    );
    let state = jampipe::io::xyz::parse(&a, "a.xyz").unwrap();
    assert_eq!(state.n(), 256);
    // relax takes the same key prefix, and the file it names gives the same relaxation.
    let relax = |what: &str| {
        let out = jampipe(dir.path(), &["relax", what, "--store", "store", "--json"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        (v["tau1"].clone(), v["z1"].clone(), v["steps"].clone())
    };
    assert_eq!(relax(&key), relax("a.xyz"));
    // Refusals: several branches match; a relaxation; a missing directory.
    let many = export(&["pipeline.yaml", "--phi", "0.82", "-o", "c.xyz"]);
    assert_eq!(many.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&many.stderr).contains("2 branches match"));
    let no_dir = export(&[&key, "-o", "no/such/dir/c.xyz"]);
    assert_eq!(no_dir.status.code(), Some(2));
    assert!(!dir.path().join("c.xyz").exists());
}

/// More stages at once than threads would claim stages that wait for a thread (and lease
/// them away from other workers): --jobs is cut to --threads, with a note.
#[test]
fn more_jobs_than_threads_are_cut_to_the_threads() {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), SHARED);
    let out = jampipe(dir.path(), &TWO_JOBS_ONE_THREAD).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("note: --jobs 2 with 1 thread(s)"), "{err}");
}

/// A one-snapshot study (N = 64) with `extra` appended, run into `dir/store`: its plan's
/// stages as JSON.
fn stored_note_study(dir: &Path, extra: &str) -> serde_json::Value {
    write_pipeline(
        dir,
        &format!(
            "study: note\ngrid: {{n: [64], phi: [0.80], gdot: [1.0e-3]}}\nshear: {{start_strain: 0.2, strain: 0.1, snapshot_every: 0.1}}\nrelax: {{}}\n{extra}\n"
        ),
    );
    assert!(run_to_end(dir, "store").status.success());
    let out = jampipe(dir, &["plan", "pipeline.yaml", "--json", "--store", "store"])
        .output()
        .unwrap();
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn relax_of_a_snapshot_that_a_convergence_study_relaxed_takes_the_studys_own_settings() {
    // Heun relaxes the snapshot for the study and RKC at three max_steps for its
    // convergence section: `relax KEY` takes the study's relaxation, whatever the keys.
    let dir = tempfile::tempdir().unwrap();
    let stages = stored_note_study(dir.path(), "convergence: {shear: false, rkc: [5, 10, 20]}");
    let stages = stages.as_array().unwrap();
    let snapshot = (stages.iter().find(|s| s["kind"] == "snapshot")).unwrap()["key"]
        .as_str()
        .unwrap();
    let own = (stages.iter())
        .find(|s| s["kind"] == "relax" && s["label"].as_str().unwrap().starts_with("relax "))
        .unwrap()["key"]
        .as_str()
        .unwrap();
    let o = jampipe(dir.path(), &["relax", &snapshot[..12], "--store", "store", "--json"])
        .output()
        .unwrap();
    let note = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{note}");
    assert!(
        note.contains(&format!("stage {} did", &own[..12])) && note.contains("--integrator heun"),
        "{note}"
    );
}

#[test]
fn relax_of_a_stored_snapshot_relaxes_it_as_its_pipeline_did() {
    // The pipeline relaxed its snapshot by RKC; `relax KEY` takes the stage's settings
    // (and says so) unless a flag overrides one: its tau_1 is the stage's to the bit.
    let dir = tempfile::tempdir().unwrap();
    let stages = stored_note_study(dir.path(), "numerics: {integrator: rkc}");
    let key_of = |kind: &str| {
        (stages.as_array().unwrap().iter())
            .find(|s| s["kind"] == kind)
            .map(|s| s["key"].as_str().unwrap().to_string())
            .unwrap()
    };
    let (snapshot, stage) = (key_of("snapshot"), key_of("relax"));
    let relax = |extra: &[&str]| {
        let args = [&["relax", &snapshot[..12], "--store", "store", "--json"], extra].concat();
        let o = jampipe(dir.path(), &args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        (json, String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (json, note) = relax(&[]);
    assert!(
        note.contains(&format!("relaxing as the pipeline's stage {} did", &stage[..12]))
            && note.contains("--integrator rkc --max-step 5"),
        "{note}"
    );
    assert_eq!(json["integrator"], "rkc");
    // The relaxation's row in relaxations.csv (the study's one; keyed by the stage that
    // would extend it, which it ended before): the same tau_1, bit for bit.
    let table = std::fs::read_to_string(dir.path().join("store-results/note/relaxations.csv")).unwrap();
    let header: Vec<&str> = table.lines().next().unwrap().split(',').collect();
    assert_eq!(table.lines().count(), 2, "{table}");
    let row: Vec<&str> = table.lines().nth(1).unwrap().split(',').collect();
    let tau1: f64 = row[header.iter().position(|h| *h == "tau1").unwrap()].parse().unwrap();
    assert_eq!(json["tau1"].as_f64().unwrap().to_bits(), tau1.to_bits(), "{json}");
    // A flag overrides the stage's integrator: Heun's tau_1 is another number.
    let (heun, _) = relax(&["--integrator", "heun"]);
    assert_eq!(heun["integrator"], "heun");
    assert_ne!(heun["tau1"], json["tau1"], "{heun}");
}

#[test]
fn a_study_of_1024_disks_with_rkc_relaxations_is_the_same_on_1_2_and_4_threads() {
    // N = 1024: four force chunks per thread on 4 threads, so every parallel sum of the
    // RKC shear and relaxation is split differently; the stored objects and the result
    // tables must not notice (tests/determinism.rs checks each integrator at N = 3000).
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), KILLABLE_RKC);
    let mut digests = Vec::new();
    for threads in ["1", "2", "4"] {
        let store = format!("store-{threads}");
        let results = format!("{store}-results");
        let args = [
            "run",
            "pipeline.yaml",
            "--store",
            &store,
            "--results",
            &results,
            "--threads",
            threads,
        ];
        let o = jampipe(dir.path(), &args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        digests.push(plan(dir.path(), &store));
    }
    assert!(digests[0].iter().all(|(_, status, _)| status == "done"));
    assert_eq!(digests[0], digests[1], "2 threads");
    assert_eq!(digests[0], digests[2], "4 threads");
    let files = common::assert_same_results(
        &dir.path().join("store-1-results/killable"),
        &dir.path().join("store-4-results/killable"),
    );
    assert!(files >= 8, "{files} files compared");
}
