//! What lies at a lease path, read without blocking and without trusting it to be text.

use super::Holder;
use std::fs;
use std::path::Path;
use std::time::SystemTime;

/// What lies at a lease path: the bytes of a regular file (up to [`MAX_LEASE_BYTES`]), or
/// the kind of anything else (a directory, a FIFO, ...), which is never opened: a reader
/// must not block on a special file nor fail on bytes that are no text.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Seen {
    File(Vec<u8>),
    Other(&'static str, Option<SystemTime>),
}

/// More than a lease ever holds: the rest of a larger file is not read.
const MAX_LEASE_BYTES: u64 = 64 * 1024;

/// What is at `path` now (None: nothing).
pub(super) fn look(path: &Path) -> Option<Seen> {
    use std::io::Read;
    use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
    let meta = fs::symlink_metadata(path).ok()?;
    let t = meta.file_type();
    let kind = match () {
        _ if t.is_file() => None,
        _ if t.is_dir() => Some("directory"),
        _ if t.is_fifo() => Some("FIFO"),
        _ if t.is_symlink() => Some("symbolic link"),
        _ if t.is_socket() => Some("socket"),
        _ => Some("special file"),
    };
    if let Some(kind) = kind {
        return Some(Seen::Other(kind, meta.modified().ok()));
    }
    // Opened without blocking and without following a link: the path may have been
    // replaced by something else since it was looked at.
    let file = fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOFOLLOW)
        .open(path)
        .ok()?;
    if !file.metadata().is_ok_and(|m| m.is_file()) {
        return Some(Seen::Other("special file", meta.modified().ok()));
    }
    let mut bytes = Vec::new();
    file.take(MAX_LEASE_BYTES).read_to_end(&mut bytes).ok()?;
    Some(Seen::File(bytes))
}

impl Seen {
    /// The holder a lease names (None: not a lease this or an older version wrote).
    pub(super) fn holder(&self) -> Option<Holder> {
        match self {
            Seen::File(bytes) => Holder::parse(std::str::from_utf8(bytes).ok()?),
            Seen::Other(..) => None,
        }
    }

    /// Whether this is exactly the lease `token`.
    pub(super) fn is(&self, token: &str) -> bool {
        matches!(self, Seen::File(b) if b == token.as_bytes())
    }

    /// Who holds it, for messages: the holder, else what is there, printably.
    pub(super) fn describe(&self) -> String {
        if let Some(h) = self.holder() {
            return h.describe();
        }
        match self {
            Seen::File(bytes) => match std::str::from_utf8(bytes) {
                Ok(text) => {
                    let shown: String = text.trim().chars().take(80).collect();
                    format!("an unreadable lease {:?}", shown)
                }
                Err(_) => format!("an unreadable lease ({} bytes, not UTF-8)", bytes.len()),
            },
            Seen::Other(kind, _) => format!("a {kind} at the lease path"),
        }
    }

    /// What names this content in a takeover marker.
    pub(super) fn fingerprint(&self) -> Vec<u8> {
        match self {
            Seen::File(bytes) => bytes.clone(),
            Seen::Other(kind, mtime) => format!("{kind} {mtime:?}").into_bytes(),
        }
    }
}

/// Removes whatever is at `path` (a directory with its content).
pub(super) fn remove_any(path: &Path) -> std::io::Result<()> {
    match fs::symlink_metadata(path)?.is_dir() {
        true => fs::remove_dir_all(path),
        false => fs::remove_file(path),
    }
}
