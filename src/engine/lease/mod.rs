//! Leases: a stage being computed is claimed by a file created exclusively, refreshed
//! while the work goes on (its mtime is the heartbeat), and taken over when its holder is
//! gone. Leases only avoid duplicate work: correctness never depends on them (two
//! publishers of one key must agree byte for byte).
//!
//! Across hosts (a shared store on NFS or Lustre) a holder is judged by its heartbeat
//! alone; a process id is asked only on the machine that wrote it (same host name, boot
//! and PID namespace), where a dead holder is taken over at once.
//!
//! Takeover is serialised per stale lease: a claimant that finds lease T stale must first
//! create `<lease>.takeover-<hash of T>` exclusively; only the one that did checks that
//! the lease still is T and replaces it atomically (rename). A claimant that read T late,
//! after it was replaced, either fails to create the marker or finds the lease changed,
//! and leaves the new holder alone.

use super::key::Key;
use super::store::Store;
use super::sysinfo;
use crate::Result;
use crate::error::io_err;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::fs;
use std::io::{ErrorKind, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime};

mod seen;
use seen::{Seen, look, remove_any};

/// How often a holder refreshes its lease.
const REFRESH: Duration = Duration::from_secs(2);
/// A lease not refreshed for this long is stale (JAMPIPE_LEASE_STALE_SECONDS overrides).
const STALE_DEFAULT: Duration = Duration::from_secs(60);

/// Who holds a lease: written into the lease file as one line of JSON.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Holder {
    pub host: String,
    pub pid: u32,
    /// Boot id and PID namespace of the holder's machine: a pid means something only
    /// where this matches (empty in leases of older versions).
    #[serde(default)]
    pub machine: String,
    /// When the lease was taken (RFC 3339).
    pub since: String,
    /// Slurm's job id of the holder (SLURM_JOB_ID), if it runs under Slurm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slurm_job: Option<String>,
    /// Slurm's array job and task ("123_4"), if it is a task of a job array.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slurm_array: Option<String>,
    /// Makes every lease's content unique, so that a takeover names the one it replaces.
    #[serde(default)]
    pub nonce: String,
}

impl Holder {
    /// This process, now.
    pub fn me() -> Holder {
        static COUNT: AtomicU64 = AtomicU64::new(0);
        let env = |name: &str| std::env::var(name).ok().filter(|v| !v.is_empty());
        let slurm_array = match (env("SLURM_ARRAY_JOB_ID"), env("SLURM_ARRAY_TASK_ID")) {
            (Some(job), Some(task)) => Some(format!("{job}_{task}")),
            _ => None,
        };
        let nanos = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        Holder {
            host: sysinfo::host(),
            pid: std::process::id(),
            machine: sysinfo::machine_id(),
            since: sysinfo::now_rfc3339(),
            slurm_job: env("SLURM_JOB_ID"),
            slurm_array,
            nonce: format!("{nanos:x}-{}", COUNT.fetch_add(1, Ordering::Relaxed)),
        }
    }

    /// Reads a lease's content; a lease of an older version (no machine, no nonce) too.
    pub fn parse(text: &str) -> Option<Holder> {
        serde_json::from_str(text.trim()).ok()
    }

    /// "host pid 123 (slurm 77_3)" for messages and status.
    /// Every field is printed escaped: a lease is anybody's file, and its text must not
    /// reach a terminal or a log as control characters.
    pub fn describe(&self) -> String {
        let mut s = format!("{} pid {}", self.host.escape_debug(), self.pid);
        match (&self.slurm_array, &self.slurm_job) {
            (Some(a), _) => s.push_str(&format!(" (slurm {})", a.escape_debug())),
            (None, Some(j)) => s.push_str(&format!(" (slurm {})", j.escape_debug())),
            _ => {}
        }
        s
    }

    /// Whether this holder is a process of this machine that no longer runs.
    fn is_dead_here(&self) -> bool {
        !self.machine.is_empty()
            && self.machine == sysinfo::machine_id()
            && self.host == sysinfo::host()
            && !sysinfo::process_alive(self.pid)
    }
}

/// A held lease; dropping it releases the stage.
pub struct Lease {
    path: PathBuf,
    token: String,
    stop: Arc<AtomicBool>,
    heartbeat: Option<JoinHandle<()>>,
}

pub enum Claim {
    Got(Lease),
    /// Another live process holds the stage (described by the lease's contents).
    Held(String),
}

/// The shortest stale time accepted: two and a half heartbeats, so that a holder is
/// thought gone only after it missed two (at 0.5 s, below one heartbeat, 18 of 35 stages
/// of a study were computed two or three times).
pub const STALE_MIN: Duration = Duration::from_secs(5);

/// The longest stale time accepted: a year.
const STALE_MAX_SECONDS: f64 = 3.2e7;

/// The time after which an unrefreshed lease is stale.
fn stale_after() -> Duration {
    stale_setting().unwrap_or(STALE_DEFAULT)
}

/// JAMPIPE_LEASE_STALE_SECONDS, checked: the commands that take or judge leases call it
/// first, so that a bad value is refused before any work.
///
/// Errors: a value that is no number, below [`STALE_MIN`] or above a year.
pub fn stale_setting() -> Result<Duration> {
    let Ok(text) = std::env::var("JAMPIPE_LEASE_STALE_SECONDS") else {
        return Ok(STALE_DEFAULT);
    };
    match text.trim().parse::<f64>() {
        // Up to a year (what a Duration holds with room, and longer than any job).
        Ok(s) if (STALE_MIN.as_secs_f64()..=STALE_MAX_SECONDS).contains(&s) => Ok(Duration::from_secs_f64(s)),
        _ => Err(crate::input_err!(
            "JAMPIPE_LEASE_STALE_SECONDS = {text:?}: give a number of seconds of at least {} and at most {STALE_MAX_SECONDS:e} (the heartbeat is every {} s; the default is {})",
            STALE_MIN.as_secs(),
            REFRESH.as_secs(),
            STALE_DEFAULT.as_secs()
        )),
    }
}

/// Tries to claim `key`.
///
/// Errors: I/O other than the lease existing.
pub fn claim(store: &Store, key: &Key) -> Result<Claim> {
    let path = store.lease_path(key);
    let token = format!("{}\n", serde_json::to_string(&Holder::me()).expect("json"));
    for _ in 0..4 {
        if create_exclusive(store, &path, &token)? {
            return Ok(Claim::Got(Lease::start(path, token)));
        }
        // Released between our attempt and this look: try again.
        let Some(seen) = look(&path) else { continue };
        if !is_stale(&path, &seen) {
            return Ok(Claim::Held(seen.describe()));
        }
        match take_over(store, &path, &seen, &token)? {
            Takeover::Won => {
                eprintln!(
                    "note: took over the stale lease of stage {} ({})",
                    key.short(),
                    seen.describe()
                );
                return Ok(Claim::Got(Lease::start(path, token)));
            }
            Takeover::Lost => return Ok(Claim::Held(seen.describe())),
            Takeover::Changed => {}
        }
    }
    Ok(Claim::Held(
        look(&path).map_or_else(|| "another process".into(), |s| s.describe()),
    ))
}

/// Creates `path` holding `token` unless it exists; whole or not at all, so that nobody
/// reads a half-written lease: the token is written aside and hard-linked into place.
/// Returns whether we created it.
fn create_exclusive(store: &Store, path: &Path, token: &str) -> Result<bool> {
    let aside = store.temp_path("lease");
    fs::write(&aside, token).map_err(io_err(&aside))?;
    let linked = fs::hard_link(&aside, path);
    let _ = fs::remove_file(&aside);
    match linked {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == ErrorKind::AlreadyExists => Ok(false),
        // A filesystem without hard links: an exclusive create, then the write.
        Err(_) => match fs::OpenOptions::new().write(true).create_new(true).open(path) {
            Ok(mut f) => {
                f.write_all(token.as_bytes()).map_err(io_err(path))?;
                Ok(true)
            }
            Err(e) if e.kind() == ErrorKind::AlreadyExists => Ok(false),
            Err(e) => Err(io_err(path)(e)),
        },
    }
}

enum Takeover {
    /// The stale lease is ours now.
    Won,
    /// Another claimant is taking it over.
    Lost,
    /// The lease changed or went away meanwhile: look again.
    Changed,
}

/// The marker that serialises takeovers of the lease whose content is `seen`.
fn marker_path(path: &Path, seen: &Seen) -> PathBuf {
    let hash = Sha256::digest(seen.fingerprint());
    let hex: String = hash[..8].iter().map(|b| format!("{b:02x}")).collect();
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!("{name}.takeover-{hex}"))
}

/// Replaces the stale lease `seen` by `token` if no other claimant is doing so.
fn take_over(store: &Store, path: &Path, seen: &Seen, token: &str) -> Result<Takeover> {
    let marker = marker_path(path, seen);
    match fs::OpenOptions::new().write(true).create_new(true).open(&marker) {
        Ok(_) => {}
        Err(e) if e.kind() == ErrorKind::AlreadyExists => {
            // A claimant that died between marker and rename leaves the marker: once it is
            // as old as a stale lease, it is cleared and the takeover tried again.
            if age(&marker).is_some_and(|a| a > stale_after()) {
                let _ = fs::remove_file(&marker);
                return Ok(Takeover::Changed);
            }
            return Ok(Takeover::Lost);
        }
        Err(e) => return Err(io_err(&marker)(e)),
    }
    let outcome = if look(path).as_ref() != Some(seen) {
        Takeover::Changed
    } else if let Seen::Other("directory", _) = seen {
        // Nothing renames over a directory: it goes, and the lease is claimed afresh (a
        // claimant that creates it first is the new holder).
        let _ = remove_any(path);
        match create_exclusive(store, path, token)? {
            true => Takeover::Won,
            false => Takeover::Lost,
        }
    } else {
        // Only the marker's creator gets here for `seen`, so the lease is still `seen`;
        // a rename replaces a file, a FIFO or a link alike, without opening it.
        let aside = store.temp_path("lease");
        fs::write(&aside, token).map_err(io_err(&aside))?;
        fs::rename(&aside, path).map_err(io_err(path))?;
        Takeover::Won
    };
    // Later claimants that read `seen` find the lease changed: the marker is not needed.
    let _ = fs::remove_file(&marker);
    Ok(outcome)
}

/// How long ago a file was last modified; a time ahead of ours counts as that much ago.
fn age(path: &Path) -> Option<Duration> {
    let modified = fs::symlink_metadata(path).and_then(|m| m.modified()).ok()?;
    Some(match SystemTime::now().duration_since(modified) {
        Ok(age) => age,
        // Refreshed "in the future": a clock that far ahead of ours (or a touched file)
        // must not keep a lease alive for ever; beyond the stale time it counts as stale.
        Err(ahead) => ahead.duration(),
    })
}

/// A lease is stale when its holder is a process of this machine that no longer runs, or
/// when nobody has refreshed it for [`stale_after`] (or its time lies that far ahead).
/// Whatever else lies at the path (an unreadable file, a directory, a FIFO) is judged by
/// its mtime alone.
fn is_stale(path: &Path, seen: &Seen) -> bool {
    if seen.holder().is_some_and(|h| h.is_dead_here()) {
        return true;
    }
    age(path).is_some_and(|a| a > stale_after())
}

/// A lease found in the store, for `status` and `gc`.
#[derive(Clone, Debug)]
pub struct Found {
    /// The holder, if the content could be read.
    pub holder: Option<Holder>,
    /// The holder, or what lies at the lease path, printably.
    pub what: String,
    /// Time since the last heartbeat.
    pub since_heartbeat: Duration,
    /// The last heartbeat lies in the future (the holder's clock is ahead of this one's):
    /// `since_heartbeat` is then how far ahead.
    pub ahead: bool,
    pub stale: bool,
}

/// The lease of `key`, if there is one.
pub fn find(store: &Store, key: &Key) -> Option<Found> {
    let path = store.lease_path(key);
    let seen = look(&path)?;
    Some(Found {
        holder: seen.holder(),
        what: seen.describe(),
        since_heartbeat: age(&path).unwrap_or_default(),
        ahead: fs::symlink_metadata(&path)
            .and_then(|m| m.modified())
            .is_ok_and(|t| t > SystemTime::now()),
        stale: is_stale(&path, &seen),
    })
}

/// Removes the lease of `key` if its object is stored: a finished stage is computed by no
/// one, whatever the lease says (a kill between the publication and the lease's removal
/// leaves one). Returns whether there was one to remove.
pub fn clear_finished(store: &Store, key: &Key) -> bool {
    let path = store.lease_path(key);
    store.has(key) && look(&path).is_some() && remove_any(&path).is_ok()
}

/// Removes stale leases and leftover takeover markers (or, with `dry_run`, counts them).
/// A lease removed here while its stage is being taken over only lets the taker create it
/// afresh.
pub fn sweep(store: &Store, dry_run: bool) -> usize {
    let Ok(dir) = fs::read_dir(store.root().join("leases")) else {
        return 0;
    };
    let mut removed = 0;
    for e in dir.filter_map(|e| e.ok()) {
        let path = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        let stale = if name.contains(".takeover-") {
            age(&path).is_some_and(|a| a > stale_after())
        } else {
            look(&path).is_some_and(|seen| is_stale(&path, &seen))
        };
        if stale && (dry_run || remove_any(&path).is_ok()) {
            removed += 1;
        }
    }
    removed
}

impl Lease {
    fn start(path: PathBuf, token: String) -> Lease {
        let stop = Arc::new(AtomicBool::new(false));
        let (p, s, t) = (path.clone(), stop.clone(), token.clone());
        let heartbeat = std::thread::spawn(move || heartbeat(&p, &t, &s));
        Lease {
            path,
            token,
            stop,
            heartbeat: Some(heartbeat),
        }
    }
}

/// Refreshes the lease's mtime every [`REFRESH`] while it is still ours.
fn heartbeat(path: &Path, token: &str, stop: &AtomicBool) {
    let tick = Duration::from_millis(100);
    let mut since = Duration::ZERO;
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(tick);
        since += tick;
        if since < REFRESH {
            continue;
        }
        since = Duration::ZERO;
        if !look(path).is_some_and(|seen| seen.is(token)) {
            // Released meanwhile: the holder sets the flag before it removes the file.
            if stop.load(Ordering::Acquire) {
                return;
            }
            // Taken over (we were thought gone: a pause longer than the stale time). The
            // work goes on; its result is the same bytes the new holder will publish.
            eprintln!(
                "warning: lease {} was taken over by another process; this one goes on without it",
                path.display()
            );
            return;
        }
        if let Ok(f) = fs::File::options().write(true).open(path) {
            let _ = f.set_modified(SystemTime::now());
        }
    }
}

impl Drop for Lease {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        // Removed before the heartbeat is joined (it sleeps up to 0.1 s), so that a kill
        // right after a publication leaves no lease of a finished stage; removed only
        // when it is ours: after a takeover the file is someone else's.
        if look(&self.path).is_some_and(|seen| seen.is(&self.token)) {
            let _ = fs::remove_file(&self.path);
        }
        if let Some(h) = self.heartbeat.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The heartbeat README promises: a held lease's mtime is refreshed every 2 s (a lease
    /// dated an hour back comes back to now within one refresh, then advances about
    /// every 2 s), and a released lease is gone.
    #[test]
    fn a_held_lease_is_refreshed_every_two_seconds_and_removed_on_release() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let key = crate::engine::Key::digest(b"heartbeat");
        let Claim::Got(lease) = claim(&store, &key).unwrap() else {
            panic!("an empty store's lease is free")
        };
        let path = store.lease_path(&key);
        let hour_ago = SystemTime::now() - Duration::from_secs(3600);
        fs::File::options()
            .write(true)
            .open(&path)
            .unwrap()
            .set_modified(hour_ago)
            .unwrap();
        let t0 = std::time::Instant::now();
        let mut refreshes = Vec::new();
        let mut last = hour_ago;
        while t0.elapsed() < Duration::from_millis(6500) {
            let m = fs::metadata(&path).unwrap().modified().unwrap();
            if m != last {
                refreshes.push(t0.elapsed().as_secs_f64());
                last = m;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(age(&path).unwrap() < Duration::from_secs(3), "{refreshes:?}");
        assert!((3..=4).contains(&refreshes.len()), "refreshed at {refreshes:?} s");
        assert!(refreshes[0] <= 2.3, "first refresh at {refreshes:?} s");
        for w in refreshes.windows(2) {
            let gap = w[1] - w[0];
            assert!((1.8..2.6).contains(&gap), "refreshed at {refreshes:?} s");
        }
        drop(lease);
        assert!(!path.exists(), "released");
    }

    #[test]
    fn a_lease_is_described_without_its_control_characters() {
        let h = Holder {
            host: "evil\u{1b}[2J\nhost".into(),
            pid: 7,
            ..Default::default()
        };
        let d = h.describe();
        assert!(!d.contains('\u{1b}') && !d.contains('\n'), "{d}");
        let odd = Seen::File(b"\x1b[31mred\n".to_vec()).describe();
        assert!(!odd.contains('\u{1b}') && !odd.contains('\n'), "{odd}");
        assert_eq!(
            Seen::File(vec![0xff, 0xfe]).describe(),
            "an unreadable lease (2 bytes, not UTF-8)"
        );
    }
}
