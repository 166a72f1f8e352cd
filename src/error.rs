//! One error type for the library. `Input` errors are the user's to fix (bad values,
//! malformed files) and map to exit code 2; the others are failures of a run.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A value or file the user gave is outside what jampipe accepts.
    #[error("{0}")]
    Input(String),
    /// The dynamics left the region where the integrator is stable or the neighbour list is
    /// valid; continuing would produce wrong numbers.
    #[error("{0}")]
    Unstable(String),
    /// A stored object or checkpoint failed its digest or could not be decoded.
    #[error("{0}")]
    Corrupt(String),
    /// A stored object was written by a newer jampipe (a payload format this one does not
    /// know): it is left in place, never removed as unreadable.
    #[error("{0}")]
    Newer(String),
    /// Two computations of one stage gave different bytes: a determinism bug.
    #[error("{0}")]
    Determinism(String),
    /// The run was asked to stop (SIGINT or SIGTERM) and left its last checkpoint.
    #[error("{0}")]
    Interrupted(String),
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Exit code for the command line: 2 for bad input, 1 for everything else.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) => 2,
            // The shell's convention for "terminated by a signal" (128 + SIGTERM); the
            // command line uses 130 when the signal was SIGINT (`sysinfo::stopped_exit_code`).
            Error::Interrupted(_) => 143,
            _ => 1,
        }
    }
}

/// Shorthand for an input error with a formatted message.
#[macro_export]
macro_rules! input_err {
    ($($arg:tt)*) => { $crate::error::Error::Input(format!($($arg)*)) };
}

/// An I/O error on `path`, for `map_err`.
pub fn io_err(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_owned(),
        source,
    }
}

/// The most a pipeline file may hold.
pub const MAX_PIPELINE_BYTES: u64 = 16 * 1024 * 1024;

/// The text of a file the user named, of at most `max_bytes`. A missing file, a
/// directory or a special file (a FIFO, /dev/zero: never read), a larger one or one that
/// is not UTF-8 text is the user's to fix (exit 2); other failures are I/O errors.
pub fn read_text(path: &std::path::Path, max_bytes: u64) -> Result<String> {
    use std::io::Read;
    let input = |why: &str| Error::Input(format!("{}: {why}", path.display()));
    let io = |e: std::io::Error| match e.kind() {
        std::io::ErrorKind::NotFound => input("no such file"),
        std::io::ErrorKind::InvalidData => input("not UTF-8 text"),
        _ => Error::Io {
            path: path.to_owned(),
            source: e,
        },
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if meta.is_dir() {
        return Err(input("a directory, not a file"));
    }
    if !meta.is_file() {
        return Err(input("not a regular file (a FIFO, a device?): give a file"));
    }
    let mut text = String::new();
    let file = std::fs::File::open(path).map_err(io)?;
    file.take(max_bytes.saturating_add(1))
        .read_to_string(&mut text)
        .map_err(io)?;
    if text.len() as u64 > max_bytes {
        return Err(input(&format!("larger than {} MB", max_bytes >> 20)));
    }
    Ok(text)
}
