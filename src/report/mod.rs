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

/// A number cell: the shortest form that reads back to the same bits, as a plain decimal
/// from 1e-4 to 1e7 (0.84, 30224.5, 1) and in exponent form outside (1e-13, 2.5e8); empty
/// when undefined.
pub fn num(v: f64) -> String {
    match v.abs() {
        a if !a.is_finite() => String::new(),
        a if a == 0.0 || (1e-4..1e7).contains(&a) => format!("{v}"),
        _ => format!("{v:e}"),
    }
}

/// A number for people: three significant digits (whole numbers up to 1e5 keep all of
/// theirs), plain between 1e-3 and 1e5, else `1.5e-4`; trailing zeros dropped. Files keep
/// [`num`]'s full precision.
pub fn human(v: f64) -> String {
    significant(v, 3, true)
}

/// A packing fraction for a legend: at least three decimals (0.840 beside 0.836, 0.810
/// beside 0.825), all of them where it has more (0.8365).
pub fn density(phi: f64) -> String {
    let s = phi.to_string();
    match s.split_once('.') {
        Some((_, d)) if d.len() >= 3 || s.contains('e') => s,
        _ if phi.is_finite() => format!("{phi:.3}"),
        _ => s,
    }
}

/// An error for people: two significant digits, trailing zeros kept (0.20: they are
/// digits of the error), as [`human`] otherwise.
pub fn human_err(v: f64) -> String {
    significant(v, 2, false)
}

/// A value and its error for people: the error to two significant digits, the value to
/// the same decimal place (2.80 ± 0.30, 10700 ± 1000, 300000 ± 20000), as [`human`] and
/// [`human_err`] when the error leaves 1e-3 ... 1e5, the value 1e-3 ... 1e7, or the error
/// is not a positive number.
pub fn with_error(v: f64, e: f64) -> String {
    let plain = |x: f64| (1e-3..1e5).contains(&x.abs());
    if !(e.is_finite() && e > 0.0 && plain(e) && (plain(v) || v == 0.0 || (1e5..1e7).contains(&v.abs()))) {
        return format!("{} ± {}", human(v), human_err(e));
    }
    // The place of the error's second significant digit: 1 for 0.30 (hundredths), -2
    // for 1000 (hundreds).
    let place = 1 - e.log10().floor() as i32;
    if place >= 0 {
        let d = place as usize;
        return format!("{v:.d$} ± {e:.d$}");
    }
    let unit = 10f64.powi(-place);
    let round = |x: f64| format!("{:.0}", (x / unit).round() * unit);
    format!("{} ± {}", round(v), round(e))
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
    use super::{density, human};

    #[test]
    fn a_density_has_three_decimals_or_all_of_its_own() {
        assert_eq!(density(0.84), "0.840");
        assert_eq!(density(0.836), "0.836");
        assert_eq!(density(0.8365), "0.8365");
        assert_eq!(density(0.8), "0.800");
        assert_eq!(density(f64::NAN), "NaN");
    }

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

    #[test]
    fn number_cells_read_back_to_the_same_bits() {
        let cases = [
            (0.84, "0.84"),
            (2.0, "2"),
            (1e-13, "1e-13"),
            (2.5e8, "2.5e8"),
            (-3.08e4, "-30800"),
            (0.0, "0"),
        ];
        for (v, s) in cases {
            assert_eq!(super::num(v), s);
        }
        for v in [
            0.6000000000003185,
            1.7499999999999531,
            3.4e3,
            9.99e-5,
            1e7,
            1.0 / 3.0,
            -0.0,
        ] {
            assert_eq!(super::num(v).parse::<f64>().unwrap().to_bits(), v.to_bits(), "{v}");
        }
        assert_eq!(super::num(f64::NAN), "");
    }

    #[test]
    fn a_value_has_the_digits_its_error_sets() {
        let cases = [
            ((2.8, 0.30), "2.80 ± 0.30"),
            ((2.6519, 0.8412), "2.65 ± 0.84"),
            ((1.07345e4, 1012.0), "10700 ± 1000"),
            ((54.23, 9.6), "54.2 ± 9.6"),
            ((118.4, 13.2), "118 ± 13"),
            ((0.0, 0.05), "0.000 ± 0.050"),
            ((3.0e5, 2.0e4), "300000 ± 20000"),
            ((3.0e7, 2.0e6), "3e7 ± 2.0e6"),
            ((1.5, f64::NAN), "1.5 ± NaN"),
        ];
        for ((v, e), s) in cases {
            assert_eq!(super::with_error(v, e), s, "{v} {e}");
        }
    }
}
