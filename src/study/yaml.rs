//! All YAML goes through here: parsing a pipeline file strictly, and turning the
//! deserializer's errors into messages that name the file, the line, the field path, the
//! allowed values and, for a misspelt name, the closest allowed one.

use crate::{Error, input_err};
use serde::de::DeserializeOwned;

/// Parses `text` (the contents of `file`) into `T`, whose types reject unknown fields and
/// out-of-range values.
///
/// Errors: an [`Error::Input`] of the form `FILE:LINE:COLUMN: PATH: what is wrong`.
pub fn parse<T: DeserializeOwned>(text: &str, file: &str) -> Result<T, Error> {
    bounded(text, file)?;
    serde_yaml::from_str::<T>(text).map_err(|e| {
        let at_start = e.location().is_some_and(|l| l.line() == 1 && l.column() == 1);
        let msg = strip_location(&e.to_string());
        if at_start && msg.starts_with("invalid type") {
            return not_a_pipeline(text, file);
        }
        let place = match e.location() {
            Some(l) => format!("{file}:{}:{}", l.line(), l.column()),
            None => file.to_string(),
        };
        Error::Input(format!("{place}: {}", shorten(&explain(&msg))))
    })
}

/// A file whose whole text is not a YAML mapping: most often another kind of file (a
/// configuration given where a pipeline goes). One short line, not the file quoted back.
fn not_a_pipeline(text: &str, file: &str) -> Error {
    let first: String = text.lines().next().unwrap_or("").chars().take(40).collect();
    let what = if file.ends_with(".xyz") || text.contains("Lattice=") {
        " (it looks like a configuration, an extended XYZ file: those go to measure, relax and simulate --config)"
    } else {
        ""
    };
    input_err!(
        "{file}: not a pipeline file: a pipeline is a YAML mapping with study:, grid:, shear: ...; the file starts with `{first}`{what}"
    )
}

/// Messages quote values back; a value the size of a file is cut short.
const MAX_MESSAGE: usize = 400;

fn shorten(msg: &str) -> String {
    if msg.len() <= MAX_MESSAGE {
        return msg.to_string();
    }
    let mut end = MAX_MESSAGE;
    while !msg.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}... ({} characters in all)", &msg[..end], msg.len())
}

/// The largest pipeline file read, and the deepest nesting of brackets in it: far beyond
/// any real study (a grid of a million values fits), and small enough that the YAML
/// parser, whose time grows with the square of the nesting, answers at once.
const MAX_BYTES: usize = 16 << 20;
const MAX_NESTING: usize = 64;

/// Errors: a file larger or more deeply nested than any pipeline needs.
fn bounded(text: &str, file: &str) -> Result<(), Error> {
    if text.len() > MAX_BYTES {
        return Err(input_err!(
            "{file}: {} bytes; a pipeline file has at most {MAX_BYTES}",
            text.len()
        ));
    }
    let (mut depth, mut line) = (0usize, 1usize);
    for b in text.bytes() {
        match b {
            b'[' | b'{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Err(input_err!(
                        "{file}:{line}: brackets nested more than {MAX_NESTING} deep"
                    ));
                }
            }
            b']' | b'}' => depth = depth.saturating_sub(1),
            b'\n' => line += 1,
            _ => {}
        }
    }
    Ok(())
}

/// An error for a value that only a check across fields rejects: located at the first
/// line where `field` (the last part of the path) is written, when there is one.
pub fn field_error(text: &str, file: &str, path: &str, message: &str) -> Error {
    let name = path.rsplit('.').next().unwrap_or(path);
    let name = name.split('[').next().unwrap_or(name);
    let line = text.lines().position(|l| {
        let t = l.trim_start().trim_start_matches(['{', '-', ' ']);
        t.starts_with(&format!("{name}:")) || l.contains(&format!(" {name}:")) || l.contains(&format!("{{{name}:"))
    });
    match line {
        Some(k) => input_err!("{file}:{}: {path}: {message}", k + 1),
        None => input_err!("{file}: {path}: {message}"),
    }
}

/// The deserializer appends " at line L column C"; the location is printed first instead.
fn strip_location(msg: &str) -> String {
    match msg.rfind(" at line ") {
        Some(k) if msg[k..].contains(" column ") => msg[..k].to_string(),
        _ => msg.to_string(),
    }
}

/// Rewrites serde's "unknown field `x`, expected one of `a`, `b`" (and the same for enum
/// variants) to name the allowed values and the closest one.
fn explain(msg: &str) -> String {
    // A list field given one value: say how to write it.
    if let Some(rest) = msg.strip_suffix(", expected a sequence")
        && let Some(k) = rest.find("invalid type: ")
    {
        let value = rest[k..].split('`').nth(1).unwrap_or("");
        return format!("{rest}, expected a list: write [{value}]");
    }
    for what in ["unknown field", "unknown variant"] {
        let Some(start) = msg.find(what) else { continue };
        let quoted = backquoted(&msg[start..]);
        let Some((given, allowed)) = quoted.split_first() else {
            continue;
        };
        let prefix = &msg[..start];
        if allowed.is_empty() {
            return format!("{prefix}{what} `{given}`: nothing is allowed here");
        }
        let list = allowed.iter().map(|a| format!("`{a}`")).collect::<Vec<_>>().join(", ");
        let hint = match closest(given, allowed) {
            Some(c) => format!("; did you mean `{c}`?"),
            None => String::new(),
        };
        return format!("{prefix}{what} `{given}`; allowed: {list}{hint}");
    }
    msg.to_string()
}

/// The strings between pairs of backquotes, in order.
fn backquoted(s: &str) -> Vec<String> {
    s.split('`').skip(1).step_by(2).map(str::to_string).collect()
}

/// The allowed name nearest to `given`, when it is near enough to be a misspelling.
fn closest<'a>(given: &str, allowed: &'a [String]) -> Option<&'a str> {
    allowed
        .iter()
        .map(|a| (strsim::damerau_levenshtein(given, a), a))
        .filter(|(d, a)| *d <= 2.max(a.len() / 3))
        .min_by_key(|(d, _)| *d)
        .map(|(_, a)| a.as_str())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggests_the_nearest_field() {
        let m = explain("grid: unknown field `phii`, expected one of `n`, `phi`, `gdot`");
        assert_eq!(
            m,
            "grid: unknown field `phii`; allowed: `n`, `phi`, `gdot`; did you mean `phi`?"
        );
        let m = explain("unknown field `zzzzzz`, expected `n` or `phi`");
        assert_eq!(m, "unknown field `zzzzzz`; allowed: `n`, `phi`");
    }

    #[test]
    fn another_kind_of_file_gets_one_short_line() {
        let xyz = format!(
            "64\nLattice=\"9.5 0 0 0 9.5 0 0 0 1\" Properties=species:S:1:pos:R:3 {}\n",
            "S 1 2 0 ".repeat(5000)
        );
        let e = parse::<crate::study::spec::Pipeline>(&xyz, "s.xyz")
            .unwrap_err()
            .to_string();
        assert!(
            e.len() < 300 && e.contains("not a pipeline file") && e.contains("extended XYZ"),
            "{e}"
        );
        let e = parse::<crate::study::spec::Pipeline>("just some words\n", "p.yaml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a pipeline file") && !e.contains("XYZ"), "{e}");
        assert!(shorten(&"x".repeat(5000)).len() < 450);
    }

    #[test]
    fn a_single_value_for_a_list_says_how_to_write_it() {
        let e = parse::<crate::study::spec::Pipeline>(
            "study: x\ngrid: {n: 128, phi: [0.8], gdot: [1e-3]}\nshear: {}\n",
            "p.yaml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("grid.n") && e.contains("write [128]"), "{e}");
    }
}
