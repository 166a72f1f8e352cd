//! Many workers on one store: plain processes, and a real one-node Slurm cluster (Debian's
//! slurmctld/slurmd/munge, started by tests/slurm/cluster.sh) with a signalled worker, a
//! killed worker and a resubmission. Both must give the digests of one plain `run`.
//!
//! The Slurm test skips, saying why, where no cluster can be started (a laptop without
//! Slurm's packages); with JAMPIPE_REQUIRE_SLURM=1 (as `.ci/run` sets) it fails instead.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const STUDY: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/slurm/study.yaml");
const CLUSTER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/slurm/cluster.sh");

fn jampipe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_jampipe"))
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// A plain run of the test study into `store`, results under `results`.
fn plain_run(store: &Path, results: &Path) {
    let out = jampipe()
        .args(["run", STUDY, "--jobs", "2", "--threads", "1", "--store"])
        .arg(store)
        .arg("--results")
        .arg(results)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
}

/// (key -> payload digest) of every object in a store, from the manifests.
fn digests(store: &Path) -> BTreeMap<String, String> {
    let mut all = BTreeMap::new();
    for fan in std::fs::read_dir(store.join("objects")).unwrap() {
        for obj in std::fs::read_dir(fan.unwrap().path()).unwrap() {
            let m = std::fs::read_to_string(obj.unwrap().path().join("manifest.json")).unwrap();
            let v: serde_json::Value = serde_json::from_str(&m).unwrap();
            all.insert(v["key"].as_str().unwrap().into(), v["digest"].as_str().unwrap().into());
        }
    }
    all
}

/// Every result file but those that record how long things took (timings, cost and the
/// CPU-time figure), by path relative to `dir`.
fn result_files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut files = BTreeMap::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if name == "timings.csv" || name == "cost.csv" || name.starts_with("error_against_cpu_time") {
                continue;
            }
            files.insert(p.strip_prefix(dir).unwrap().to_owned(), std::fs::read(&p).unwrap());
        }
    }
    files
}

fn assert_same_study(plain: (&Path, &Path), other: (&Path, &Path)) {
    let a = digests(plain.0);
    assert_eq!(
        a.len(),
        34,
        "the test study has 34 stages (8 relaxations, each with the stage that would extend it)"
    );
    assert_same_objects_and_results(plain, other, "cluster-test");
}

/// The same objects (keys and payload digests) in two stores, and the same result files
/// of `study` but for timings.
fn assert_same_objects_and_results(plain: (&Path, &Path), other: (&Path, &Path), study: &str) {
    let (a, b) = (digests(plain.0), digests(other.0));
    assert_eq!(a, b, "stage digests differ from the plain run");
    let (ra, rb) = (result_files(&plain.1.join(study)), result_files(&other.1.join(study)));
    assert!(ra.len() >= 10, "results: {:?}", ra.keys());
    assert_eq!(ra.keys().collect::<Vec<_>>(), rb.keys().collect::<Vec<_>>());
    for (path, bytes) in &ra {
        assert!(rb[path] == *bytes, "{} differs from the plain run's", path.display());
    }
}

/// The "done <label> [<key>]" lines of a worker's log: the stages it published.
fn published(log: &str) -> Vec<String> {
    log.lines()
        .filter(|l| l.starts_with("done "))
        .filter_map(|l| Some(l.split_once(" [")?.1.split_once(']')?.0.to_string()))
        .collect()
}

#[test]
fn four_workers_on_one_store_compute_each_stage_once_and_agree_with_a_plain_run() {
    let dir = tempfile::tempdir().unwrap();
    let (store, results) = (dir.path().join("store"), dir.path().join("results"));
    let workers: Vec<_> = (0..4)
        .map(|_| {
            jampipe()
                .args(["worker", STUDY, "--threads", "1", "--idle-exit", "60", "--store"])
                .arg(&store)
                .arg("--results")
                .arg(&results)
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    let logs: Vec<String> = workers
        .into_iter()
        .map(|w| {
            let out = w.wait_with_output().unwrap();
            assert_eq!(
                out.status.code(),
                Some(0),
                "a worker did not end complete:\n{}",
                text(&out)
            );
            text(&out)
        })
        .collect();
    // Every stage published exactly once, over all workers; every worker computed some.
    let mut seen = BTreeSet::new();
    for (i, log) in logs.iter().enumerate() {
        let mine = published(log);
        assert!(
            !mine.is_empty(),
            "worker {i} computed nothing while 4 branches were ready:\n{log}"
        );
        for key in mine {
            assert!(seen.insert(key.clone()), "stage {key} was computed twice");
        }
    }
    assert_eq!(seen.len(), 34, "stages published");
    let plain = tempfile::tempdir().unwrap();
    let (pstore, presults) = (plain.path().join("store"), plain.path().join("results"));
    plain_run(&pstore, &presults);
    assert_same_study((&pstore, &presults), (&store, &results));
}

/// A one-node Slurm cluster in a temporary directory, stopped when dropped.
struct Cluster {
    dir: tempfile::TempDir,
}

impl Cluster {
    fn start() -> Result<Cluster, String> {
        for daemon in [
            "/usr/sbin/slurmctld",
            "/usr/sbin/slurmd",
            "/usr/sbin/munged",
            "/usr/bin/sbatch",
        ] {
            if !Path::new(daemon).exists() {
                return Err(format!(
                    "{daemon} is not installed (`tests/slurm/cluster.sh install` as root)"
                ));
            }
        }
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            return Err("starting slurmd and munged needs root".into());
        }
        let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
        let out = Command::new(CLUSTER)
            .arg("start")
            .arg(dir.path())
            .output()
            .map_err(|e| e.to_string())?;
        let cluster = Cluster { dir };
        if !out.status.success() {
            return Err(format!("the cluster did not start: {}", text(&out)));
        }
        Ok(cluster)
    }

    fn conf(&self) -> PathBuf {
        self.dir.path().join("slurm.conf")
    }

    /// A Slurm command (sbatch, squeue, scancel...) talking to this cluster.
    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", self.conf());
        c
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(CLUSTER).arg("stop").arg(self.dir.path()).status();
    }
}

/// Waits until `ready` holds, or fails after `secs` seconds saying what was awaited.
fn wait_for(what: &str, secs: u64, mut ready: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(secs);
    while !ready() {
        assert!(Instant::now() < deadline, "gave up after {secs} s waiting for {what}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

/// The pid in the newest "worker <host> pid <P> ..." line of a log.
fn worker_pid(log: &str) -> Option<u32> {
    let line = log
        .lines()
        .rev()
        .find(|l| l.starts_with("worker ") && l.contains(" pid "))?;
    line.split(" pid ").nth(1)?.split(' ').next()?.parse().ok()
}

/// The newest "stopped <label> [<key>]: checkpoint at step <S>" of a log: (key, S).
fn stopped_at(log: &str) -> Option<(String, u64)> {
    let line = log.lines().rev().find(|l| l.starts_with("stopped "))?;
    let key = line.split_once(" [")?.1.split_once(']')?.0.to_string();
    let steps = line
        .split("checkpoint at step ")
        .nth(1)?
        .split(',')
        .next()?
        .parse()
        .ok()?;
    Some((key, steps))
}

/// The manifest of the stage whose key starts with `short`.
fn manifest_of(store: &Path, short: &str) -> serde_json::Value {
    let dir = store.join("objects").join(&short[..2]);
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.file_name().unwrap().to_string_lossy().starts_with(short) {
            return serde_json::from_str(&read(&p.join("manifest.json"))).unwrap();
        }
    }
    panic!("no object {short} in {}", dir.display());
}

#[test]
fn a_slurm_array_survives_a_warning_signal_a_kill_and_a_resubmission() {
    let cluster = match Cluster::start() {
        Ok(c) => c,
        Err(why) if std::env::var_os("JAMPIPE_REQUIRE_SLURM").is_none() => {
            eprintln!("skipped: no Slurm cluster here: {why}");
            return;
        }
        Err(why) => panic!("JAMPIPE_REQUIRE_SLURM is set but no Slurm cluster started: {why}"),
    };
    let dir = tempfile::tempdir().unwrap();
    let (pstore, presults) = (dir.path().join("plain"), dir.path().join("plain-results"));
    plain_run(&pstore, &presults);

    let (store, results) = (dir.path().join("store"), dir.path().join("results"));
    let (job, said) = submit(&cluster, STUDY, "00:30:00", (&store, &results));
    let script = said
        .lines()
        .find_map(|l| l.strip_prefix("script: "))
        .and_then(|l| l.split(' ').next())
        .map(PathBuf::from)
        .unwrap();
    let logs = script.with_extension("");
    let log = |task: u32| logs.join(format!("{job}_{task}.out"));

    // Task 2: killed without warning, mid-stage. First, so that task 1's requeued run is
    // the only worker left and must finish the stage it was warned in itself.
    wait_for("task 2 to work on a stage", 120, || {
        read(&log(2)).lines().last().is_some_and(|x| x.starts_with("start "))
    });
    std::thread::sleep(Duration::from_millis(500));
    let victim = worker_pid(&read(&log(2))).unwrap();
    assert!(
        Command::new("kill")
            .args(["-KILL", &victim.to_string()])
            .status()
            .unwrap()
            .success()
    );
    wait_for("task 2's script to see the kill", 60, || {
        read(&log(2)).contains("failed with exit code 137")
    });

    // Task 1: the time-limit warning, mid-stage. A signal that lands before a stage's first
    // segment ends leaves nothing to checkpoint; then the requeued task is warned again.
    let mut stopped = None;
    for attempt in 1..=3 {
        wait_for("task 1 to work on a stage", 120, || {
            let l = read(&log(1));
            // The worker's first line, once per start of the task (requeues append).
            let starts = l
                .lines()
                .filter(|x| x.starts_with("worker ") && x.contains(" pid "))
                .count();
            starts == attempt && l.lines().last().is_some_and(|x| x.starts_with("start "))
        });
        std::thread::sleep(Duration::from_millis(700));
        let pid = worker_pid(&read(&log(1))).unwrap();
        let sent = cluster
            .cmd("scancel")
            .args(["--signal=USR1", "--batch", &format!("{job}_1")])
            .status()
            .unwrap();
        assert!(sent.success());
        wait_for("task 1's worker to stop", 60, || {
            read(&log(1)).matches("jampipe: stopped by a signal").count() == attempt
        });
        let l = read(&log(1));
        assert!(l.contains("exit 143"), "{l}");
        // Its lease is released: no lease in the store names its pid.
        for e in std::fs::read_dir(store.join("leases")).unwrap() {
            let held = read(&e.unwrap().path());
            assert!(
                !held.contains(&format!("\"pid\":{pid},")),
                "lease kept after exit: {held}"
            );
        }
        if let Some((key, steps)) = stopped_at(&l).filter(|(_, s)| *s > 0) {
            stopped = Some((key, steps));
            break;
        }
    }
    let (stopped_key, steps) = stopped.expect("a warning landed mid-stage with a checkpoint");
    // Task 1 requeued itself: its next start resumes the warned stage from the checkpoint
    // and finishes it, before any resubmission.
    let short = &stopped_key[..12];
    wait_for("task 1's requeued run to finish the warned stage", 300, || {
        let l = read(&log(1));
        let after = l.rsplit("jampipe: stopped by a signal").next().unwrap_or_default();
        after.lines().any(|x| x.starts_with("worker ") && x.contains(" pid "))
            && after.contains(&format!("[{short}] from its checkpoint at step {steps}"))
            && after
                .lines()
                .any(|x| x.starts_with("done ") && x.contains(&format!("[{short}]")))
    });

    // Resubmit the same script, and wait for every task of both arrays to end.
    let again = cluster.cmd("sbatch").arg(&script).output().unwrap();
    assert!(again.status.success(), "{}", text(&again));
    let second = String::from_utf8_lossy(&again.stdout)
        .trim()
        .rsplit(' ')
        .next()
        .unwrap()
        .to_string();
    wait_for("both arrays to finish", 300, || {
        finished(&cluster, &format!("{job},{second}"))
    });

    // The warned stage went on from its checkpoint rather than from the start.
    let m = manifest_of(&store, &stopped_key);
    assert!(
        m["resumed_particle_steps"].as_u64().unwrap() >= steps * 1024,
        "stage {stopped_key} did not resume from its checkpoint at step {steps}: {m}"
    );
    assert_same_study((&pstore, &presults), (&store, &results));
    let extended = targets_by_an_array(&cluster, dir.path());
    eprintln!(
        "slurm: {extended}; job {job} task 2's worker (pid {victim}) killed, task 1 warned mid-stage (checkpoint of {stopped_key} at step {steps}), requeued and finished it from there, job {second} resubmitted; 34 digests and the result files equal to the plain run's"
    );
}

/// `jampipe slurm` of `study` as a 2-task array on the cluster (a lease goes stale after
/// 5 s); returns the job id and what it printed.
fn submit(cluster: &Cluster, study: &str, time: &str, (store, results): (&Path, &Path)) -> (String, String) {
    let out = jampipe()
        .env("SLURM_CONF", cluster.conf())
        .env("JAMPIPE_LEASE_STALE_SECONDS", "5")
        .args(["slurm", study, "--workers", "2", "--time", time, "--store"])
        .arg(store)
        .arg("--results")
        .arg(results)
        .output()
        .unwrap();
    let said = text(&out);
    assert!(out.status.success(), "{said}");
    let job = said
        .lines()
        .find_map(|l| l.strip_prefix("Submitted batch job "))
        .unwrap_or_else(|| panic!("no sbatch line in: {said}"))
        .trim()
        .to_string();
    (job, said)
}

/// Whether every task of the jobs (comma-separated ids) has left the queue.
fn finished(cluster: &Cluster, jobs: &str) -> bool {
    let q = cluster
        .cmd("squeue")
        .args(["-h", "-o", "%i", "-j", jobs])
        .output()
        .unwrap();
    q.status.success() && String::from_utf8_lossy(&q.stdout).trim().is_empty()
}

/// A study with precision targets (tests/fixtures/targeted.yaml) run by a 2-task array:
/// its workers extend it as a plain run does, to the same objects and results.
fn targets_by_an_array(cluster: &Cluster, dir: &Path) -> String {
    let study = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/targeted.yaml");
    let (pstore, presults) = (dir.join("targets-plain"), dir.join("targets-plain-results"));
    let plain = jampipe()
        .args(["run", study, "--threads", "1", "--store"])
        .arg(&pstore)
        .arg("--results")
        .arg(&presults)
        .output()
        .unwrap();
    assert!(plain.status.success(), "{}", text(&plain));
    let (store, results) = (dir.join("targets"), dir.join("targets-results"));
    let (job, _) = submit(cluster, study, "00:10:00", (&store, &results));
    wait_for("the targets array to finish", 300, || finished(cluster, &job));
    // The pilot's stages: what plan lists before anything is stored.
    let planned = jampipe()
        .args(["plan", study, "--json", "--store"])
        .arg(dir.join("nothing"))
        .output()
        .unwrap();
    let pilot = serde_json::from_slice::<Vec<serde_json::Value>>(&planned.stdout)
        .unwrap()
        .len();
    let stored = digests(&pstore).len();
    assert!(stored > pilot, "the plain run extended the pilot: {stored} objects");
    assert_same_objects_and_results((&pstore, &presults), (&store, &results), "targeted");
    format!("targets job {job}: {stored} objects extended from the pilot, equal to a plain run's")
}

/// `jampipe slurm` with the given arguments and PATH.
fn slurm_cmd(args: &[&str], path: &str) -> Output {
    jampipe()
        .env("PATH", path)
        .env_remove("JAMPIPE_STORE")
        .arg("slurm")
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_dry_run_prints_a_requeueable_array_script_with_a_warning_signal() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("store");
    let out = slurm_cmd(
        &[
            STUDY,
            "--workers",
            "8",
            "--time",
            "2-00:00:00",
            "--cpus-per-task",
            "16",
            "--partition",
            "long",
            "--sbatch",
            "--qos=big",
            "--dry-run",
            "--store",
            store.to_str().unwrap(),
        ],
        "/nowhere",
    );
    let script = text(&out);
    assert!(out.status.success(), "{script}");
    for line in [
        "#!/bin/bash",
        "#SBATCH --array=1-8",
        "#SBATCH --cpus-per-task=16",
        "#SBATCH --time=2-00:00:00",
        "#SBATCH --partition=long",
        "#SBATCH --signal=B:USR1@300",
        "#SBATCH --requeue",
        "#SBATCH --qos=big",
        "scontrol requeue \"$SLURM_JOB_ID\"",
    ] {
        assert!(script.contains(line), "no {line:?} in:\n{script}");
    }
    assert!(
        script.contains(" worker '") && script.contains(&format!("--store '{}'", store.display())),
        "{script}"
    );
    assert!(!store.exists(), "a dry run creates nothing");
    // The script is valid bash.
    let f = dir.path().join("s.sbatch");
    std::fs::write(&f, &script).unwrap();
    assert!(Command::new("bash").arg("-n").arg(&f).status().unwrap().success());
}

#[test]
fn bad_submissions_are_refused_with_exit_2_and_nothing_submitted() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("store");
    let store = store.to_str().unwrap();
    // A stand-in sbatch that records being called and refuses, as sbatch does a bad account.
    let bin = dir.path().join("bin");
    std::fs::create_dir(&bin).unwrap();
    let called = dir.path().join("called");
    let fake = bin.join("sbatch");
    std::fs::write(
        &fake,
        format!("#!/bin/sh\ntouch {}\necho 'sbatch: error: Invalid account or account/partition combination specified' >&2\nexit 1\n", called.display()),
    )
    .unwrap();
    std::fs::set_permissions(&fake, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let with_fake = format!("{}:/usr/bin:/bin", bin.display());
    let cases: [(&[&str], &str, &str); 7] = [
        (
            &[STUDY, "--workers", "2", "--store", store],
            "/nowhere",
            "sbatch not found",
        ),
        (&[STUDY, "--workers", "0", "--store", store], &with_fake, "--workers 0"),
        (
            &[STUDY, "--workers", "2", "--store", "relative/store"],
            &with_fake,
            "absolute",
        ),
        (
            &[STUDY, "--workers", "2", "--store", "/no/such/dir/store"],
            &with_fake,
            "does not exist",
        ),
        (
            &["/no/such.yaml", "--workers", "2", "--store", store],
            &with_fake,
            "/no/such.yaml",
        ),
        (
            &[STUDY, "--workers", "2", "--time", "soon", "--store", store],
            &with_fake,
            "--time",
        ),
        (
            &[STUDY, "--workers", "2", "--time", "00:05:00", "--store", store],
            &with_fake,
            "--signal-seconds",
        ),
    ];
    for (args, path, says) in cases {
        let out = slurm_cmd(args, path);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says) && err.lines().count() == 1, "{args:?}: {err}");
        assert!(!called.exists(), "{args:?} reached sbatch");
    }
    // sbatch's own refusal: one line with its message, exit 2.
    let out = slurm_cmd(&[STUDY, "--workers", "2", "--store", store], &with_fake);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("sbatch refused the job") && err.contains("Invalid account"),
        "{err}"
    );
}

#[test]
fn a_worker_with_nothing_ready_exits_idle_and_status_shows_who_holds_what() {
    let dir = tempfile::tempdir().unwrap();
    // One branch with a long first shear: while it runs, a second worker has nothing to take.
    let one = dir.path().join("one.yaml");
    let text1 = read(Path::new(STUDY))
        .replace("seeds: 4", "seeds: 1")
        .replace("start_strain: 0.5", "start_strain: 3.0");
    std::fs::write(&one, text1).unwrap();
    let store = dir.path().join("store");
    let first = jampipe()
        .args(["worker", one.to_str().unwrap(), "--threads", "1", "--store"])
        .arg(&store)
        .arg("--results")
        .arg(dir.path().join("results"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let status = || {
        let out = jampipe()
            .args(["status", one.to_str().unwrap(), "--json", "--store"])
            .arg(&store)
            .output()
            .unwrap();
        // Before the worker has created the store, status says it is not there.
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap_or_default()
    };
    let mut seen = serde_json::Value::Null;
    wait_for("the first worker to hold the first shear", 60, || {
        seen = status();
        seen["running"][0]["label"]
            .as_str()
            .is_some_and(|l| l.contains("from the random start"))
    });
    let running = &seen["running"][0];
    assert_eq!(running["pid"].as_u64(), Some(u64::from(first.id())), "{seen}");
    assert_eq!(seen["stale_leases"].as_u64(), Some(0));
    assert!(running["seconds_since_heartbeat"].as_f64().unwrap() < 5.0, "{seen}");
    assert!(running["planned_steps"].as_u64().unwrap() > 0, "{seen}");
    let t0 = Instant::now();
    let idle = jampipe()
        .args([
            "worker",
            one.to_str().unwrap(),
            "--threads",
            "1",
            "--idle-exit",
            "1",
            "--store",
        ])
        .arg(&store)
        // Its own results folder, or it would make ./results in the checkout.
        .arg("--results")
        .arg(dir.path().join("results"))
        .output()
        .unwrap();
    assert_eq!(idle.status.code(), Some(3), "{}", text(&idle));
    assert!(text(&idle).contains("idle for 1 s"), "{}", text(&idle));
    assert!(t0.elapsed() < Duration::from_secs(20));
    let out = first.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stdout));
}

#[test]
fn gc_removes_stale_leases_and_checkpoints_of_finished_stages_but_not_live_leases() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("store");
    plain_run(&store, &dir.path().join("results"));
    let leases = store.join("leases");
    let stale = leases.join(format!("{}.lease", "cd".repeat(32)));
    std::fs::write(
        &stale,
        "{\"host\":\"gone\",\"pid\":7,\"since\":\"2026-01-01T00:00:00Z\"}\n",
    )
    .unwrap();
    let old = std::time::SystemTime::now() - Duration::from_secs(7200);
    std::fs::File::options()
        .write(true)
        .open(&stale)
        .unwrap()
        .set_modified(old)
        .unwrap();
    let live = leases.join(format!("{}.lease", "ce".repeat(32)));
    std::fs::write(
        &live,
        "{\"host\":\"busy\",\"pid\":8,\"since\":\"2026-01-01T00:00:00Z\"}\n",
    )
    .unwrap();
    // A finished stage whose checkpoints were left (a kill after publishing).
    let key = digests(&store).into_keys().next().unwrap();
    let partial = store.join("partial").join(&key);
    std::fs::create_dir_all(&partial).unwrap();
    std::fs::write(partial.join("ckpt-00000000000000002000.bin"), vec![0u8; 4096]).unwrap();
    let out = jampipe()
        .args(["gc", "--keep", STUDY, "--store"])
        .arg(&store)
        .output()
        .unwrap();
    let said = text(&out);
    assert!(out.status.success(), "{said}");
    assert!(said.contains("removed 1 stale leases"), "{said}");
    assert!(
        said.contains(&format!("checkpoints of finished stage {}", &key[..12])),
        "{said}"
    );
    assert!(!stale.exists() && live.exists() && !partial.exists());
    assert_eq!(digests(&store).len(), 34, "gc --keep keeps every stage");
}
