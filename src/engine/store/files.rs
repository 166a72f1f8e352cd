//! The store's file helpers: names of temporary files, keys in a directory, sizes and
//! synced writes.

use super::super::key::Key;
use crate::Result;
use crate::error::io_err;
use std::fs;
use std::io::Write;
use std::path::Path;

/// Who writes a temporary file, in its name: the host and a hash of the machine id (boot
/// and PID namespace, as leases name it), so that only the same machine asks whether its
/// pid still runs (two containers with one host name each have a pid 1).
pub fn writer_identity() -> String {
    static ID: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    ID.get_or_init(|| {
        use sha2::{Digest, Sha256};
        let host = super::super::sysinfo::host().replace(['/', '@', '~'], "_");
        let machine = Sha256::digest(super::super::sysinfo::machine_id().as_bytes());
        let short: String = machine[..4].iter().map(|b| format!("{b:02x}")).collect();
        format!("{host}~{short}")
    })
    .clone()
}

/// The first 12 characters of a digest (all of it if shorter: a tampered manifest).
pub(super) fn prefix(digest: &str) -> &str {
    digest.get(..12).unwrap_or(digest)
}

/// Keys named by the entries of `dir` (one level of 2-hex fan-out when `fanned`).
pub(super) fn keys_in(dir: &Path, fanned: bool) -> Vec<Key> {
    let mut keys = Vec::new();
    let Ok(entries) = fs::read_dir(dir) else {
        return keys;
    };
    for e in entries.filter_map(|e| e.ok()) {
        if fanned {
            keys.extend(keys_in(&e.path(), false));
        } else if let Some(k) = e.file_name().to_str().and_then(Key::from_hex) {
            keys.push(k);
        }
    }
    keys.sort();
    keys
}

pub(super) fn dir_bytes(path: &Path) -> u64 {
    match fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => fs::read_dir(path)
            .map(|d| d.filter_map(|e| e.ok()).map(|e| dir_bytes(&e.path())).sum())
            .unwrap_or(0),
        Ok(m) => m.len(),
        Err(_) => 0,
    }
}

/// Writes a file and flushes it to disk, so that a rename after it publishes whole data.
pub(crate) fn write_synced(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut f = fs::File::create(path).map_err(io_err(path))?;
    f.write_all(bytes).map_err(io_err(path))?;
    f.sync_all().map_err(io_err(path))
}

/// Flushes a directory's entries (the rename itself) to disk; best effort.
pub(super) fn sync_dir(dir: &Path) {
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
}
