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

/// Two digests shortened alike, as long as it takes to tell them apart (12 characters
/// at least): a flip past the 12th would otherwise print two equal prefixes.
pub(super) fn told_apart<'a>(a: &'a str, b: &'a str) -> (&'a str, &'a str) {
    let first = a.bytes().zip(b.bytes()).position(|(x, y)| x != y);
    let len = first.map_or(a.len().max(b.len()), |i| (i + 1).max(12));
    (a.get(..len).unwrap_or(a), b.get(..len).unwrap_or(b))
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
/// A write that fails (a full disk) removes what it left.
pub(crate) fn write_synced(path: &Path, bytes: &[u8]) -> Result<()> {
    let written = fs::File::create(path).and_then(|mut f| {
        f.write_all(bytes)?;
        f.sync_all()
    });
    if written.is_err() {
        let _ = fs::remove_file(path);
    }
    written.map_err(io_err(path))
}

/// Flushes a directory's entries (the rename itself) to disk; best effort.
pub(super) fn sync_dir(dir: &Path) {
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digests_differing_late_are_shown_until_they_differ() {
        let a = "0123456789abcdef0123";
        let b = "0123456789abcdef0124";
        assert_eq!(told_apart(a, b), (a, b));
        assert_eq!(
            told_apart("aaaaaaaaaaaaaaaa", "baaaaaaaaaaaaaaa"),
            ("aaaaaaaaaaaa", "baaaaaaaaaaa")
        );
        assert_eq!(
            told_apart("0123456789abcdeX", "0123456789abcdeY"),
            ("0123456789abcdeX", "0123456789abcdeY")
        );
        // A tampered, shorter digest: both whole.
        assert_eq!(told_apart("0123", "0123456789abcdef"), ("0123", "0123456789abcdef"));
    }

    /// The clean-up after a failed write must not touch what it did not create. (A write
    /// that fails after the create, a full disk, is not made to happen here.)
    #[test]
    fn a_failed_create_leaves_what_was_there() {
        let dir = tempfile::tempdir().unwrap();
        // A directory where the file should be: the create fails and nothing is removed.
        let blocked = dir.path().join("blocked");
        fs::create_dir(&blocked).unwrap();
        assert!(write_synced(&blocked, b"x").is_err());
        assert!(blocked.is_dir(), "what was there before is left alone");
        let ok = dir.path().join("ok");
        write_synced(&ok, b"abc").unwrap();
        assert_eq!(fs::read(&ok).unwrap(), b"abc");
    }
}
