//! The store under attack, round two (as processes): a waiting run or worker stops on the
//! first signal; a lease path holding no lease text, a directory or a FIFO is judged by its
//! mtime, shown by status, removed by gc and taken over; no result reads a manifest field
//! that no digest covers; gc leaves the work of a live holder alone; a stale time below
//! the heartbeat is refused.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime};

mod common;

const BIN: &str = env!("CARGO_BIN_EXE_jampipe");

/// Two small branches (a few seconds of work on one thread).
const SMALL: &str = "
study: small
grid: {n: [256], phi: [0.8], gdot: [1.0e-3]}
seeds: 2
shear: {start_strain: 0.5, equilibrate_strain: 0.0, strain: 0.5, snapshot_every: 0.25, sample_every: 0.02}
relax: {}
numerics: {segment_steps: 200}
";

fn jampipe(dir: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.current_dir(dir).args(args).env_remove("JAMPIPE_STORE");
    c
}

fn setup(text: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("pipeline.yaml"), text).unwrap();
    jampipe::engine::Store::open(&dir.path().join("store")).unwrap();
    dir
}

/// The full keys of the pipeline's stages, in order.
fn keys(dir: &Path) -> Vec<String> {
    let out = jampipe(dir, &["plan", "pipeline.yaml", "--json", "--store", "store"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v.as_array()
        .unwrap()
        .iter()
        .map(|s| s["key"].as_str().unwrap().to_string())
        .collect()
}

fn lease_of(dir: &Path, key: &str) -> PathBuf {
    dir.join("store/leases").join(format!("{key}.lease"))
}

/// Sets a path's mtime (of a link, a directory or a FIFO too) without opening it.
fn set_mtime(path: &Path, t: SystemTime) {
    use std::os::unix::ffi::OsStrExt;
    let since = t.duration_since(SystemTime::UNIX_EPOCH).unwrap();
    let spec = libc::timespec {
        tv_sec: since.as_secs() as libc::time_t,
        tv_nsec: since.subsec_nanos() as libc::c_long,
    };
    let name = std::ffi::CString::new(path.as_os_str().as_bytes()).unwrap();
    // SAFETY: a valid C string and two timespecs.
    let rc = unsafe {
        libc::utimensat(
            libc::AT_FDCWD,
            name.as_ptr(),
            [spec, spec].as_ptr(),
            libc::AT_SYMLINK_NOFOLLOW,
        )
    };
    assert_eq!(rc, 0, "utimensat {}", path.display());
}

/// Keeps `path`'s mtime fresh (a live holder elsewhere) until the flag drops.
fn keep_fresh(path: PathBuf) -> Arc<AtomicBool> {
    let on = Arc::new(AtomicBool::new(true));
    let flag = on.clone();
    std::thread::spawn(move || {
        while flag.load(Ordering::Relaxed) {
            if path.exists() {
                set_mtime(&path, SystemTime::now());
            }
            std::thread::sleep(Duration::from_millis(300));
        }
    });
    on
}

/// Waits for a child to exit within `limit`; kills it and fails otherwise.
fn exit_within(child: &mut Child, limit: Duration, what: &str) -> std::process::ExitStatus {
    let deadline = Instant::now() + limit;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("{what}: still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A lease of a process of another host, as its JSON line.
const FOREIGN: &str =
    "{\"host\":\"elsewhere\",\"pid\":4242,\"machine\":\"x\",\"since\":\"2026-01-01T00:00:00Z\",\"nonce\":\"n\"}\n";

#[test]
fn a_waiting_run_or_worker_stops_on_the_first_signal_and_leaves_the_lease_alone() {
    let dir = setup(&SMALL.replace("seeds: 2", "seeds: 1"));
    let first = keys(dir.path()).remove(0);
    let lease = lease_of(dir.path(), &first);
    std::fs::write(&lease, FOREIGN).unwrap();
    let fresh = keep_fresh(lease.clone());
    for (command, signal, code) in [
        ("run", libc::SIGTERM, 143),
        ("run", libc::SIGUSR1, 143),
        ("run", libc::SIGINT, 130),
        ("worker", libc::SIGTERM, 143),
        ("worker", libc::SIGUSR1, 143),
        ("worker", libc::SIGINT, 130),
    ] {
        let mut child = jampipe(
            dir.path(),
            &[command, "pipeline.yaml", "--store", "store", "--results", "r"],
        )
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
        // Every stage waits for the held init: the process can only wait.
        std::thread::sleep(Duration::from_millis(1500));
        assert!(
            child.try_wait().unwrap().is_none(),
            "{command} ended while it should wait"
        );
        // SAFETY: a signal to our own child.
        unsafe { libc::kill(child.id() as i32, signal) };
        let status = exit_within(&mut child, Duration::from_secs(5), command);
        assert_eq!(status.code(), Some(code), "{command} after signal {signal}");
        assert_eq!(
            std::fs::read_to_string(&lease).unwrap(),
            FOREIGN,
            "the holder's lease is kept"
        );
    }
    fresh.store(false, Ordering::Relaxed);
}

/// Plants each thing that is no lease at the first stage's lease path, fresh and then
/// stale: status shows it, a run waits for the fresh one and takes the stale one over.
#[test]
fn a_lease_path_holding_no_text_a_directory_or_a_fifo_is_judged_by_its_mtime() {
    type Plant = fn(&Path);
    let plants: [(&str, Plant); 3] = [
        ("not UTF-8", |p| std::fs::write(p, [0xff, 0xfe, b'\n', 0x1b]).unwrap()),
        ("directory", |p| {
            std::fs::create_dir(p).unwrap();
            std::fs::write(p.join("inside"), "x").unwrap();
        }),
        ("FIFO", |p| {
            let name = std::ffi::CString::new(p.to_str().unwrap()).unwrap();
            // SAFETY: a valid C string.
            assert_eq!(unsafe { libc::mkfifo(name.as_ptr(), 0o644) }, 0);
        }),
    ];
    for (what, plant) in plants {
        let dir = setup(SMALL);
        let first = keys(dir.path()).remove(0);
        let lease = lease_of(dir.path(), &first);
        plant(&lease);
        // Fresh: held by somebody; status says what is there, and never blocks on it.
        let mut status = jampipe(dir.path(), &["status", "pipeline.yaml", "--store", "store"])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        exit_within(&mut status, Duration::from_secs(20), "status");
        let mut text = String::new();
        std::io::Read::read_to_string(status.stdout.as_mut().unwrap(), &mut text).unwrap();
        assert!(text.contains("running: 1 stages (0 stale"), "{what}:\n{text}");
        // Stale: shown so, then removed by gc (which must not block either).
        set_mtime(&lease, SystemTime::now() - Duration::from_secs(3600));
        let out = jampipe(dir.path(), &["status", "pipeline.yaml", "--store", "store"])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("(1 stale") && text.contains("STALE"), "{what}:\n{text}");
        let mut gc = jampipe(dir.path(), &["gc", "--keep", "pipeline.yaml", "--store", "store"])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        assert!(exit_within(&mut gc, Duration::from_secs(20), "gc").success(), "{what}");
        assert!(
            std::fs::symlink_metadata(&lease).is_err(),
            "{what}: gc removed the stale lease path"
        );
        // Planted again and stale: a run takes it over and computes the study.
        plant(&lease);
        set_mtime(&lease, SystemTime::now() - Duration::from_secs(3600));
        let mut run = jampipe(
            dir.path(),
            &["run", "pipeline.yaml", "--store", "store", "--results", "r", "-q"],
        )
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
        let s = exit_within(&mut run, Duration::from_secs(120), "run");
        assert!(s.success(), "{what}: the run took the stale lease over");
    }
}

#[test]
fn no_result_reads_a_manifest_field_outside_the_digest() {
    let text = format!("{SMALL}convergence: {{dt: [0.2, 0.1, 0.05]}}\n");
    let dir = setup(&text);
    let run = |results: &str| {
        let out = jampipe(
            dir.path(),
            &[
                "run",
                "pipeline.yaml",
                "--store",
                "store",
                "--results",
                results,
                "-q",
                "--threads",
                "1",
            ],
        )
        .output()
        .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    };
    run("before");
    // Change every manifest's particle-steps (the JSON stays valid; no digest covers it).
    let mut flipped = 0;
    for entry in common::files_under(&dir.path().join("store/objects")) {
        if entry.extension().is_some_and(|e| e == "json") {
            let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&entry).unwrap()).unwrap();
            if let Some(p) = m["particle_steps"].as_u64() {
                m["particle_steps"] = (p * 2 + 1).into();
                std::fs::write(&entry, serde_json::to_string_pretty(&m).unwrap()).unwrap();
                flipped += 1;
            }
        }
    }
    assert!(flipped > 10, "{flipped} manifests");
    run("after");
    // Every file but the timings (the manifests' record by design: timings.csv, the CPU
    // seconds columns and the CPU-time figure) is the payloads'.
    let (before, after) = (dir.path().join("before/small"), dir.path().join("after/small"));
    assert!(before.join("points.csv").is_file() && before.join("work_precision.csv").is_file());
    let compared = common::assert_same_results(&before, &after);
    assert!(compared >= 15, "{compared} files");
}

#[test]
fn gc_leaves_the_checkpoints_of_a_stage_a_live_worker_holds_whatever_it_keeps() {
    // One long stage of 4096 disks, checkpointed after every segment.
    let long = "
study: long
grid: {n: [4096], phi: [0.8], gdot: [1.0e-4]}
seeds: 1
shear: {start_strain: 2.0, equilibrate_strain: 0.0, strain: 0.1, snapshot_every: 0.1, sample_every: 0.02}
numerics: {segment_steps: 100}
";
    let dir = setup(long);
    std::fs::write(dir.path().join("other.yaml"), SMALL).unwrap();
    let mut child = jampipe(
        dir.path(),
        &[
            "run",
            "pipeline.yaml",
            "--store",
            "store",
            "--threads",
            "1",
            "--checkpoint-seconds",
            "0",
            "-q",
        ],
    )
    .stdout(Stdio::null())
    .stderr(Stdio::null())
    .spawn()
    .unwrap();
    let stage = keys(dir.path())[1].clone();
    let partial = dir.path().join("store/partial").join(&stage);
    let deadline = Instant::now() + Duration::from_secs(60);
    while common::files_under(&partial).is_empty() {
        assert!(Instant::now() < deadline, "no checkpoint");
        std::thread::sleep(Duration::from_millis(50));
    }
    // Forced: the finished init goes, the held stage stays.
    let out = jampipe(
        dir.path(),
        &["gc", "--keep", "other.yaml", "--force", "--store", "store"],
    )
    .output()
    .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("held by") && text.contains("a live lease"), "{text}");
    assert!(
        !common::files_under(&partial).is_empty(),
        "the holder's checkpoints are kept"
    );
    child.kill().unwrap();
    child.wait().unwrap();
}

#[test]
fn a_stale_time_below_the_heartbeat_is_refused_before_any_work() {
    let dir = setup(SMALL);
    for value in ["0.5", "-3", "nan", "soon", "inf", "4e7"] {
        let out = jampipe(dir.path(), &["run", "pipeline.yaml", "--store", "store"])
            .env("JAMPIPE_LEASE_STALE_SECONDS", value)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{value}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("JAMPIPE_LEASE_STALE_SECONDS") && err.contains("at least 5"),
            "{err}"
        );
    }
    assert!(
        common::files_under(&dir.path().join("store/objects")).is_empty(),
        "nothing computed"
    );
}

#[test]
fn bad_paths_and_options_are_refused_before_any_work_and_leave_no_store() {
    let dir = setup(SMALL);
    std::fs::write(dir.path().join("afile"), "").unwrap();
    std::os::unix::fs::symlink("/nonexistent/jampipe", dir.path().join("dangling")).unwrap();
    let refused = |args: &[&str], says: &str| {
        let out = jampipe(dir.path(), args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    };
    refused(
        &["run", "pipeline.yaml", "--store", "afile"],
        "--store afile: not a directory",
    );
    refused(
        &["run", "pipeline.yaml", "--store", "dangling"],
        "a symbolic link to nothing",
    );
    refused(
        &["worker", "pipeline.yaml", "--store", "new1", "--threads", "0"],
        "--threads 0",
    );
    refused(&["run", "pipeline.yaml", "--store", "new2", "--jobs", "0"], "--jobs 0");
    refused(
        &["run", "pipeline.yaml", "--store", "new3", "--results", "/proc/nope"],
        "--results /proc/nope",
    );
    refused(&["run", "pipeline.yaml", "--bogus"], "unexpected argument '--bogus'");
    refused(&["plan", "/dev/zero"], "not a regular file");
    refused(&["plan", "."], "a directory");
    for store in ["new1", "new2", "new3"] {
        assert!(!dir.path().join(store).exists(), "bad input created the store {store}");
    }
}

/// gc in another PID namespace with the same host name (a container beside the workers):
/// a write in progress by a live process of this one is not its to judge by pid, and is
/// kept; gc here removes a dead writer's leftover and keeps the live one.
#[test]
fn gc_from_another_pid_namespace_leaves_live_writes_alone() {
    let probe = Command::new("unshare")
        .args(["--pid", "--fork", "--mount-proc", "true"])
        .stderr(Stdio::null())
        .status();
    if !probe.is_ok_and(|s| s.success()) {
        // Required where CI runs as root (`.ci/run` sets it): there the skip would hide
        // the test.
        assert!(
            std::env::var_os("JAMPIPE_REQUIRE_UNSHARE").is_none(),
            "JAMPIPE_REQUIRE_UNSHARE is set but `unshare --pid --fork --mount-proc true` fails"
        );
        eprintln!("skipped: `unshare --pid --fork --mount-proc` cannot run here (needs root or user namespaces)");
        return;
    }
    let dir = setup(SMALL);
    let tmp = dir.path().join("store/tmp");
    let here = jampipe::engine::store::writer_identity();
    // This test process is alive; a pid beyond pid_t never is.
    let live = tmp.join(format!("ckpt-{}-0@{here}", std::process::id()));
    let dead = tmp.join(format!("ckpt-4294967295-0@{here}"));
    for d in [&live, &dead] {
        std::fs::create_dir_all(d).unwrap();
        std::fs::write(d.join("payload.zst"), b"x").unwrap();
    }
    let out = Command::new("unshare")
        .args([
            "--pid",
            "--fork",
            "--mount-proc",
            BIN,
            "gc",
            "--all",
            "--store",
            "store",
        ])
        .current_dir(dir.path())
        .env_remove("JAMPIPE_STORE")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(live.exists(), "a live write of another namespace is kept");
    assert!(
        dead.exists(),
        "another namespace cannot ask a pid: a fresh entry is kept"
    );
    let out = jampipe(dir.path(), &["gc", "--all", "--store", "store"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(live.exists(), "gc here keeps a live writer's entry");
    assert!(!dead.exists(), "gc here removes a dead writer's entry");
}

#[test]
fn an_object_of_a_newer_format_is_left_in_place_and_stops_the_run() {
    // An older jampipe that met a newer one's objects removed them as unreadable: a shared
    // store lost work. Now such an object stops the run and stays.
    let dir = setup(SMALL);
    let run = || {
        jampipe(
            dir.path(),
            &["run", "pipeline.yaml", "--store", "store", "-q", "--threads", "1"],
        )
        .output()
        .unwrap()
    };
    assert!(run().status.success());
    let key = keys(dir.path())[0].clone();
    let object = dir.path().join("store/objects").join(&key[..2]).join(&key);
    let packed = std::fs::read(object.join("payload.zst")).unwrap();
    let mut bytes = zstd::decode_all(&packed[..]).unwrap();
    assert!(bytes[0] < 0x7f, "the format is one varint byte");
    bytes[0] += 1;
    std::fs::write(object.join("payload.zst"), zstd::encode_all(&bytes[..], 3).unwrap()).unwrap();
    let manifest = object.join("manifest.json");
    let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    m["digest"] = jampipe::engine::Key::digest(&bytes).hex().into();
    std::fs::write(&manifest, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    let out = run();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("newer than this jampipe"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(object.join("payload.zst")).unwrap(),
        zstd::encode_all(&bytes[..], 3).unwrap()
    );
}

#[test]
fn a_file_where_the_results_go_is_refused_before_any_work() {
    // Issue 44: every stage ran, then `R/small: File exists`, exit 1.
    let dir = setup(SMALL);
    std::fs::create_dir_all(dir.path().join("R")).unwrap();
    std::fs::write(dir.path().join("R/small"), "not a directory").unwrap();
    for command in ["run", "worker"] {
        let out = jampipe(
            dir.path(),
            &[command, "pipeline.yaml", "--store", "store", "--results", "R"],
        )
        .output()
        .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{command}: {err}");
        assert!(err.contains("R/small") && err.contains("is a file"), "{err}");
    }
    assert!(
        common::files_under(&dir.path().join("store/objects")).is_empty(),
        "nothing computed"
    );
}

#[test]
fn a_worker_blames_the_option_it_was_given() {
    // Issue 44: `worker --threads 129` was reported as `--jobs 129` (its jobs default to
    // its threads).
    let dir = setup(SMALL);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (64 * cores + 1).to_string();
    let out = jampipe(
        dir.path(),
        &["worker", "pipeline.yaml", "--store", "store", "--threads", &threads],
    )
    .output()
    .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("--threads {threads}")) && !err.contains("--jobs"),
        "{err}"
    );
}
