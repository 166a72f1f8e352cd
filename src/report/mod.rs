//! Tables (CSV) and figures (SVG, PNG) from analysis results. Numbers are written in Rust's shortest round-trip
//! form, so equal results give byte-identical files.

pub mod figures;
pub mod packing;

use crate::Result;
use crate::error::io_err;
use std::path::Path;

/// A CSV table built row by row.
pub struct Table {
    header: Vec<&'static str>,
    rows: Vec<Vec<String>>,
}

impl Table {
    pub fn new(header: &[&'static str]) -> Table {
        Table {
            header: header.to_vec(),
            rows: Vec::new(),
        }
    }

    /// Adds a row. Panics when its width differs from the header's (a programming error).
    pub fn push(&mut self, row: Vec<String>) {
        assert_eq!(row.len(), self.header.len(), "row width");
        self.rows.push(row);
    }

    pub fn to_csv(&self) -> String {
        let mut out = self.header.join(",") + "\n";
        for r in &self.rows {
            out += &r.join(",");
            out.push('\n');
        }
        out
    }

    /// Writes the table, replacing the file in one rename.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_csv().as_bytes())
    }
}

/// A number cell: shortest round-trip exponent form; empty when undefined.
pub fn num(v: f64) -> String {
    if v.is_finite() { format!("{v:e}") } else { String::new() }
}

/// An optional number cell.
pub fn opt(v: Option<f64>) -> String {
    v.map(num).unwrap_or_default()
}

/// A text cell, quoted when it holds a comma or a quote.
pub fn text(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Writes a file through a temporary name beside it and a rename. The name carries pid
/// and host (`<stem>.tmp-<pid>@<host>`): workers of several hosts may write one results
/// folder on a shared filesystem at once, with the same pids.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    // The kernel's host name, as gethostname gives it (report sits below the engine).
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_else(|_| "unknown".into());
    let host = host.trim().replace(['/', '@'], "_");
    let tmp = path.with_extension(format!("tmp-{}@{host}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io_err(path))
}
