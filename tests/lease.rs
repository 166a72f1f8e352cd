//! Leases under contention: many processes racing for one stale lease, of a dead holder of
//! this machine or of a silent holder of another host; exactly one may win.
//!
//! The racers are this test binary run again (with JAMPIPE_LEASE_RACER set), so that they
//! are real processes with their own pids, as workers on a shared store are.

mod common;

use jampipe::engine::lease::{self, Claim};
use jampipe::engine::{Key, Store};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant, SystemTime};

const RACERS: usize = 32;
const ROUNDS: usize = 12;

fn key() -> Key {
    Key::from_hex(&"ab".repeat(32)).expect("a key")
}

/// The racer's side: wait for the start file, claim, report, hold until told to stop.
fn race_once(dir: &Path, me: &str) {
    let store = Store::open(&dir.join("store")).unwrap();
    while !dir.join("go").exists() {
        std::thread::sleep(Duration::from_micros(200));
    }
    let claim = lease::claim(&store, &key()).unwrap();
    let word = match &claim {
        Claim::Got(_) => "got",
        Claim::Held(_) => "held",
    };
    // Written aside and renamed into place: the parent counts the results as soon as the
    // files exist, and a file created but not yet written read as no winner (a flake seen
    // once in CI: "winners of one stale lease: 0").
    let aside = dir.join(format!("partial-{me}"));
    std::fs::write(&aside, word).unwrap();
    std::fs::rename(&aside, dir.join(format!("result-{me}"))).unwrap();
    while !dir.join("end").exists() {
        std::thread::sleep(Duration::from_millis(5));
    }
    drop(claim);
}

/// Runs one round with `stale` as the lease's content and returns how many racers won.
fn round(dir: &Path, stale: &str, mtime: SystemTime) -> usize {
    let store = Store::open(&dir.join("store")).unwrap();
    let path = store.root().join("leases").join(format!("{}.lease", key().hex()));
    std::fs::write(&path, stale).unwrap();
    std::fs::File::options()
        .write(true)
        .open(&path)
        .unwrap()
        .set_modified(mtime)
        .unwrap();
    let exe = std::env::current_exe().unwrap();
    let children: Vec<_> = (0..RACERS)
        .map(|i| {
            Command::new(&exe)
                .args(["--exact", "racer", "--ignored", "--nocapture", "--test-threads=1"])
                .env("JAMPIPE_LEASE_RACER", dir)
                .env("JAMPIPE_LEASE_RACER_ID", i.to_string())
                .env("JAMPIPE_LEASE_STALE_SECONDS", "30")
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    // Let every racer reach the start line, then start them together.
    std::thread::sleep(Duration::from_millis(300));
    std::fs::write(dir.join("go"), "").unwrap();
    let results: Vec<PathBuf> = (0..RACERS).map(|i| dir.join(format!("result-{i}"))).collect();
    let deadline = Instant::now() + Duration::from_secs(60);
    while !results.iter().all(|r| r.exists()) {
        assert!(Instant::now() < deadline, "racers did not report within a minute");
        std::thread::sleep(Duration::from_millis(10));
    }
    let won = results
        .iter()
        .filter(|r| std::fs::read_to_string(r).unwrap() == "got")
        .count();
    std::fs::write(dir.join("end"), "").unwrap();
    for mut c in children {
        assert!(c.wait().unwrap().success(), "a racer failed");
    }
    for f in ["go", "end"] {
        std::fs::remove_file(dir.join(f)).unwrap();
    }
    for r in results {
        std::fs::remove_file(r).unwrap();
    }
    // Every racer released what it held, and no takeover marker is left behind.
    let left: Vec<_> = std::fs::read_dir(store.root().join("leases")).unwrap().collect();
    assert!(left.is_empty(), "leases left behind: {left:?}");
    won
}

/// The racer entry point, run only by `round` as a child (`--ignored`): ignored in a normal
/// run rather than counted as a test that passed while doing nothing.
#[test]
#[ignore = "a child process of the lease races, started by them"]
fn racer() {
    if let Ok(dir) = std::env::var("JAMPIPE_LEASE_RACER") {
        race_once(Path::new(&dir), &std::env::var("JAMPIPE_LEASE_RACER_ID").unwrap());
    }
}

#[test]
fn exactly_one_of_many_processes_takes_over_a_silent_lease_of_another_host() {
    let dir = tempfile::tempdir().unwrap();
    let silent = SystemTime::now() - Duration::from_secs(3600);
    for r in 0..ROUNDS {
        let stale = format!(
            "{{\"host\":\"node-{r}\",\"pid\":4242,\"machine\":\"other\",\"since\":\"2026-01-01T00:00:00Z\",\"nonce\":\"{r}\"}}\n"
        );
        assert_eq!(
            round(dir.path(), &stale, silent),
            1,
            "round {r}: winners of one stale lease"
        );
    }
}

#[test]
fn exactly_one_of_many_processes_takes_over_the_lease_of_a_dead_local_process() {
    let dir = tempfile::tempdir().unwrap();
    // A process that ran here and is gone: its lease was refreshed just now.
    let mut child = Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    let host = jampipe::engine::sysinfo::host();
    let machine = jampipe::engine::sysinfo::machine_id();
    for r in 0..ROUNDS {
        let stale = serde_json::json!({
            "host": host, "pid": dead, "machine": machine,
            "since": "2026-01-01T00:00:00Z", "nonce": format!("dead-{r}"),
        });
        let won = round(dir.path(), &format!("{stale}\n"), SystemTime::now());
        assert_eq!(won, 1, "round {r}: winners of a dead process's lease");
    }
}

#[test]
fn a_live_holders_lease_is_never_taken() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let Claim::Got(held) = lease::claim(&store, &key()).unwrap() else {
        panic!("a free lease is claimed");
    };
    let Claim::Held(who) = lease::claim(&store, &key()).unwrap() else {
        panic!("a held lease is not claimed twice");
    };
    assert!(who.contains(&format!("pid {}", std::process::id())), "{who}");
    let found = lease::find(&store, &key()).expect("the lease is there");
    assert!(!found.stale);
    assert_eq!(found.holder.unwrap().pid, std::process::id());
    drop(held);
    assert!(lease::find(&store, &key()).is_none(), "released on drop");
}

#[test]
fn a_lease_left_on_a_finished_stage_is_not_running_and_the_next_run_removes_it() {
    // A kill 0-15 ms after a publication left the stage's lease (issue 44): status called
    // the finished study "running", and later runs kept the leases.
    let dir = tempfile::tempdir().unwrap();
    let study = "study: done\ngrid: {n: [64], phi: [0.8], gdot: [1.0e-2]}\n\
                 shear: {start_strain: 0.2, strain: 0.2, snapshot_every: 0.1}\n";
    std::fs::write(dir.path().join("p.yaml"), study).unwrap();
    common::run_to_end(dir.path(), "p.yaml", "s");
    let stored: Vec<String> = common::plan_digests(dir.path(), "p.yaml", "s")
        .into_iter()
        .map(|(key, status, _)| {
            assert_eq!(status, "done");
            key
        })
        .collect();
    // Live-looking leases (a fresh heartbeat, a host that is not this one) on two of them.
    let leases = dir.path().join("s/leases");
    std::fs::create_dir_all(&leases).unwrap();
    for key in &stored[..2] {
        let holder = "{\"host\":\"elsewhere\",\"pid\":7,\"since\":\"2026-01-01T00:00:00Z\"}\n";
        std::fs::write(leases.join(format!("{key}.lease")), holder).unwrap();
    }
    let status = common::jampipe_in(dir.path(), &["status", "p.yaml", "--store", "s"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&status.stdout);
    assert!(status.status.success() && said.contains("running: none"), "{said}");
    let out = common::jampipe_in(dir.path(), &["run", "p.yaml", "--store", "s", "-q"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let left: Vec<_> = std::fs::read_dir(&leases).unwrap().collect();
    assert!(left.is_empty(), "{left:?}");
}
