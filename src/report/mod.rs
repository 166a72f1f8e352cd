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

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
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

/// A number for people: three significant digits (whole numbers up to 1e5 keep all of
/// theirs), plain between 1e-3 and 1e5, else `1.5e-4`; trailing zeros dropped. Files keep
/// [`num`]'s full precision.
pub fn human(v: f64) -> String {
    significant(v, 3, true)
}

/// An error for people: two significant digits, trailing zeros kept (0.20: they are
/// digits of the error), as [`human`] otherwise.
pub fn human_err(v: f64) -> String {
    significant(v, 2, false)
}

fn significant(v: f64, digits: i32, trim: bool) -> String {
    let trim_zeros = |s: String| if trim { trim_zeros(s) } else { s };
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let decimals = (digits - 1 - a.log10().floor() as i32).max(0) as usize;
        return trim_zeros(format!("{v:.decimals$}"));
    }
    let decimals = (digits - 1) as usize;
    let s = format!("{v:.decimals$e}");
    let (mantissa, exponent) = s.split_once('e').expect("exponent form");
    format!("{}e{exponent}", trim_zeros(mantissa.to_string()))
}

/// A decimal without its trailing zeros (and point): "0.1500" -> "0.15", "12.000" ->
/// "12"; a whole number as it is.
fn trim_zeros(s: String) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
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
    let tmp = path.with_extension(writer_tag());
    std::fs::write(&tmp, bytes).map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io_err(path))
}

/// `tmp-<pid>@<host>`: what a temporary file of this process is tagged with, so that a
/// dead writer's leftovers can be told apart (see `results`).
pub(crate) fn writer_tag() -> String {
    // The kernel's host name, as gethostname gives it (report sits below the engine).
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_else(|_| "unknown".into());
    let host = host.trim().replace(['/', '@'], "_");
    format!("tmp-{}@{host}", std::process::id())
}

#[cfg(test)]
mod tests {
    use super::human;

    #[test]
    fn numbers_for_people_have_three_significant_digits() {
        let cases = [
            (2.0, "2"),
            (1.4999999999998674, "1.5"),
            (2.6519642180939913, "2.65"),
            (0.013300000000000095, "0.0133"),
            (246.71170010914975, "247"),
            (2379.145, "2379"),
            (1.0e-4, "1e-4"),
            (1.5e-4, "1.5e-4"),
            (-3.08e4, "-30800"),
            (2.5e8, "2.5e8"),
            (0.0, "0"),
            (99.96, "100"),
        ];
        assert_eq!(super::human_err(0.2119031573477494), "0.21");
        assert_eq!(super::human_err(3.48), "3.5");
        assert_eq!(super::human_err(0.2026), "0.20");
        assert_eq!(super::human_err(1.5e-4), "1.5e-4");
        for (v, s) in cases {
            assert_eq!(human(v), s, "{v}");
        }
    }
}
