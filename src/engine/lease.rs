//! Leases: a stage being computed is claimed by a file created exclusively, refreshed
//! while the work goes on, and taken over when its holder is gone (a dead process on this
//! host, or no refresh for a while on any host). Leases only avoid duplicate work:
//! correctness never depends on them (two publishers of one key must agree byte for byte).

use super::key::Key;
use super::store::Store;
use super::sysinfo;
use crate::Result;
use crate::error::io_err;
use std::fs;
use std::io::{ErrorKind, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime};

/// How often a holder refreshes its lease.
const REFRESH: Duration = Duration::from_secs(2);
/// A lease not refreshed for this long is stale (JAMPIPE_LEASE_STALE_SECONDS overrides).
const STALE_DEFAULT: Duration = Duration::from_secs(60);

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

fn stale_after() -> Duration {
    std::env::var("JAMPIPE_LEASE_STALE_SECONDS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        // A value that is no finite duration (inf, 1e300) keeps the default.
        .filter(|s| *s > 0.0 && *s <= 1e9)
        .map(Duration::from_secs_f64)
        .unwrap_or(STALE_DEFAULT)
}

/// Tries to claim `key`.
///
/// Errors: I/O other than the lease existing.
pub fn claim(store: &Store, key: &Key) -> Result<Claim> {
    let path = store.lease_path(key);
    let token = format!(
        "{{\"pid\":{},\"host\":{:?},\"since\":{:?}}}\n",
        std::process::id(),
        sysinfo::host(),
        sysinfo::now_rfc3339()
    );
    for _ in 0..3 {
        match fs::OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(mut f) => {
                f.write_all(token.as_bytes()).map_err(io_err(&path))?;
                return Ok(Claim::Got(Lease::start(path, token)));
            }
            Err(e) if e.kind() == ErrorKind::AlreadyExists => {
                let holder = fs::read_to_string(&path).unwrap_or_default();
                if !is_stale(&path, &holder) {
                    return Ok(Claim::Held(holder.trim().to_string()));
                }
                // Take over: move the stale lease aside (one claimant wins the rename),
                // then create a fresh one.
                let tomb = store.temp_path("stale-lease");
                if fs::rename(&path, &tomb).is_ok() {
                    eprintln!(
                        "note: taking over the stale lease of stage {} ({})",
                        key.short(),
                        holder.trim()
                    );
                    let _ = fs::remove_file(tomb);
                }
            }
            Err(e) => return Err(io_err(&path)(e)),
        }
    }
    let holder = fs::read_to_string(&path).unwrap_or_default();
    Ok(Claim::Held(holder.trim().to_string()))
}

/// A lease is stale when its holder is a process of this host that no longer runs, or when
/// nobody has refreshed it for [`stale_after`] (or its time lies further than that ahead).
fn is_stale(path: &std::path::Path, holder: &str) -> bool {
    if let Ok(v) = serde_json::from_str::<serde_json::Value>(holder) {
        let same_host = v["host"].as_str() == Some(sysinfo::host().as_str());
        if let (true, Some(pid)) = (same_host, v["pid"].as_u64())
            && !sysinfo::process_alive(pid as u32)
        {
            return true;
        }
    }
    let Ok(modified) = fs::metadata(path).and_then(|m| m.modified()) else {
        return false;
    };
    match SystemTime::now().duration_since(modified) {
        Ok(age) => age > stale_after(),
        // Refreshed "in the future": a clock that far ahead of ours (or a touched file)
        // must not keep a lease alive for ever; beyond the stale time it counts as stale.
        Err(ahead) => ahead.duration() > stale_after(),
    }
}

impl Lease {
    fn start(path: PathBuf, token: String) -> Lease {
        let stop = Arc::new(AtomicBool::new(false));
        let (p, s) = (path.clone(), stop.clone());
        let heartbeat = std::thread::spawn(move || {
            let tick = Duration::from_millis(100);
            let mut since = Duration::ZERO;
            while !s.load(Ordering::Relaxed) {
                std::thread::sleep(tick);
                since += tick;
                if since >= REFRESH {
                    since = Duration::ZERO;
                    if let Ok(f) = fs::File::options().write(true).open(&p) {
                        let _ = f.set_modified(SystemTime::now());
                    }
                }
            }
        });
        Lease {
            path,
            token,
            stop,
            heartbeat: Some(heartbeat),
        }
    }
}

impl Drop for Lease {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.heartbeat.take() {
            let _ = h.join();
        }
        // Remove only our own lease: after a takeover the file may be someone else's.
        if fs::read_to_string(&self.path).is_ok_and(|t| t == self.token) {
            let _ = fs::remove_file(&self.path);
        }
    }
}
