//! The batch script `jampipe slurm` writes, run by bash outside Slurm with a stand-in
//! `scontrol` that records its calls: Slurm's warning (USR1 to the script alone) requeues
//! the task, a TERM to the whole job does not, and a second signal makes the worker quit
//! at once without its checkpoint. tests/cluster.rs runs the same script under a real
//! Slurm; this one needs nothing but bash, so it runs everywhere.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const STUDY: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/slurm/study.yaml");
const JOB_ID: &str = "4242";

/// A store, a results folder, the batch script and a stand-in scontrol, in one folder.
struct Setup {
    dir: tempfile::TempDir,
    script: PathBuf,
}

impl Setup {
    fn new() -> Setup {
        let dir = tempfile::tempdir().unwrap();
        let store = dir.path().join("store");
        std::fs::create_dir(&store).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_jampipe"))
            .args(["slurm", STUDY, "--workers", "1", "--dry-run", "--store"])
            .arg(&store)
            .arg("--results")
            .arg(dir.path().join("results"))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let script = dir.path().join("job.sbatch");
        std::fs::write(&script, &out.stdout).unwrap();
        let bin = dir.path().join("bin");
        std::fs::create_dir(&bin).unwrap();
        let scontrol = bin.join("scontrol");
        let record = format!(
            "#!/bin/sh\necho \"$@\" >> '{}'\n",
            dir.path().join("scontrol.calls").display()
        );
        std::fs::write(&scontrol, record).unwrap();
        std::fs::set_permissions(&scontrol, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
        Setup { dir, script }
    }

    fn log(&self) -> PathBuf {
        self.dir.path().join("job.out")
    }

    /// The script started by bash in a process group of its own, as Slurm starts a job
    /// step, once its worker is inside a stage (signalled there, it writes a checkpoint).
    fn start(&self) -> Running {
        let log = std::fs::File::create(self.log()).unwrap();
        let child = Command::new("bash")
            .arg(&self.script)
            .env(
                "PATH",
                format!("{}:/usr/bin:/bin", self.dir.path().join("bin").display()),
            )
            .env("SLURM_JOB_ID", JOB_ID)
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .stdin(Stdio::null())
            .process_group(0)
            .spawn()
            .unwrap();
        wait_for("the worker to start a stage with steps", 120, || {
            read(&self.log())
                .lines()
                .any(|l| l.starts_with("start ") && !l.ends_with(", 0 steps"))
        });
        std::thread::sleep(Duration::from_millis(300));
        let worker = read(&self.log())
            .lines()
            .find_map(|l| {
                l.strip_prefix("worker ")?
                    .split(" pid ")
                    .nth(1)?
                    .split(' ')
                    .next()?
                    .parse()
                    .ok()
            })
            .expect("the worker's first line names its pid");
        Running { child, worker }
    }

    fn scontrol_calls(&self) -> String {
        read(&self.dir.path().join("scontrol.calls"))
    }

    /// The contents of the store's lease files.
    fn leases(&self) -> Vec<String> {
        let dir = self.dir.path().join("store").join("leases");
        let files = std::fs::read_dir(dir).into_iter().flatten();
        files.map(|e| read(&e.unwrap().path())).collect()
    }
}

struct Running {
    child: Child,
    worker: i32,
}

impl Running {
    /// The script's exit code, within `secs` seconds.
    fn exit_code(mut self, secs: u64) -> i32 {
        let deadline = Instant::now() + Duration::from_secs(secs);
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s.code().expect("the script exits by itself, not by a signal");
            }
            assert!(Instant::now() < deadline, "the script did not exit within {secs} s");
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn script_pid(&self) -> i32 {
        self.child.id() as i32
    }
}

fn signal(pid: i32, sig: libc::c_int) {
    // SAFETY: kill(2) with a pid (or -pgid) this test started.
    assert_eq!(unsafe { libc::kill(pid, sig) }, 0, "kill({pid}, {sig})");
}

fn wait_for(what: &str, secs: u64, mut ready: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(secs);
    while !ready() {
        assert!(Instant::now() < deadline, "gave up after {secs} s waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

#[test]
fn the_warning_requeues_a_term_does_not_and_a_second_signal_quits_at_once() {
    let s = Setup::new();

    // Slurm's warning: USR1 to the batch shell alone (--signal=B:USR1). The script passes it
    // on, the worker checkpoints and exits 143, and the script requeues its task.
    let run = s.start();
    signal(run.script_pid(), libc::SIGUSR1);
    assert_eq!(run.exit_code(60), 143, "{}", read(&s.log()));
    let log = read(&s.log());
    assert!(log.contains("jampipe: stopped by a signal after a checkpoint"), "{log}");
    assert_eq!(s.scontrol_calls(), format!("requeue {JOB_ID}\n"), "{log}");
    assert!(
        s.leases().is_empty(),
        "the worker released its lease: {:?}\n{log}",
        s.leases()
    );

    // scancel, preemption or the time limit itself: TERM to every process of the job. The
    // worker checkpoints and exits 143; the script only waits, and does not requeue.
    let run = s.start();
    signal(-run.script_pid(), libc::SIGTERM);
    assert_eq!(run.exit_code(60), 143, "{}", read(&s.log()));
    let log = read(&s.log());
    assert!(
        log.contains("jampipe: TERM received; the worker writes its checkpoint"),
        "{log}"
    );
    assert!(log.contains("jampipe: stopped by a signal after a checkpoint"), "{log}");
    assert!(log.contains("checkpoints written and leases released"), "{log}");
    assert_eq!(
        s.scontrol_calls(),
        format!("requeue {JOB_ID}\n"),
        "no second requeue: {log}"
    );

    // A second signal before the checkpoint: the worker exits at once (130) and leaves its
    // leases for the staleness rule. Both signals are made pending while the worker is
    // stopped, so it handles them one after the other before it can reach a checkpoint.
    let run = s.start();
    let run_worker = run.worker;
    signal(run.worker, libc::SIGSTOP);
    signal(run.worker, libc::SIGTERM);
    signal(run.worker, libc::SIGINT);
    signal(run.worker, libc::SIGCONT);
    assert_eq!(run.exit_code(10), 130, "{}", read(&s.log()));
    let log = read(&s.log());
    assert!(log.contains("jampipe: the worker failed with exit code 130"), "{log}");
    assert!(!log.contains("checkpoints written"), "{log}");
    let held = s.leases();
    let by_worker = format!("\"pid\":{},", run_worker);
    assert!(
        !held.is_empty() && held.iter().all(|l| l.contains(&by_worker)),
        "quitting at once leaves the worker's leases: {held:?}\n{log}"
    );
    assert_eq!(
        s.scontrol_calls(),
        format!("requeue {JOB_ID}\n"),
        "no requeue after a quit: {log}"
    );
}
