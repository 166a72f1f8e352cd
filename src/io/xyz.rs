//! Extended XYZ configuration files, readable by ase (`ase.io.read(f, format="extxyz")`)
//! and OVITO, and read back bit for bit.
//!
//! Line 1 is N; line 2 is
//! `Lattice="L 0 0 gL L 0 0 0 1" Properties=species:S:1:pos:R:3:radius:R:1:size_class:I:1:pos_box:R:2 strain=g gamma_total=G pbc="T T F"`;
//! then one line per particle in id order: species (H for the small disks, He for the
//! large: chemical symbols, which ase requires), the position inside the sheared cell the
//! Lattice declares (x - g y in [0, L), as OVITO draws it), z = 0, the radius, the size
//! class (0 small, 1 large), and the exact box-frame position x y in [0, L)^2 that
//! jampipe computes with (`pos` is a lattice translation of it, which rounding would not
//! invert). Floats are written in Rust's shortest round-trip form.
//!
//! A CD state adds `masses:R:1`, `velo:R:3` (the lab-frame velocity v = u + gdot y xhat,
//! OVITO's), `momenta:R:3` (m v, from which ase takes its velocities), `velo_nonaffine:R:2`
//! (the non-affine u that the dynamics uses: v - gdot y would lose bits) and `gdot=` on the
//! comment line.
//!
//! A state with compensated positions (the low parts of a relaxation's positions) adds
//! `pos_low:R:2`, the low parts of `pos_box`, so that a relaxed state read back has the
//! same separations, contacts and z_1 to the last bit.
//!
//! Reading takes the box-frame position from `pos_box`, else from `pos` (any position:
//! it wraps); the radius from `radius`, else from the species (H or S small, He or L
//! large); u from `velo_nonaffine`, else from `velo` or `momenta / masses` and `gdot`,
//! else the state starts at rest. Any strain is accepted (it remaps). Files written by
//! ase (which keeps every column, with 8 decimals) read back to that precision.

use crate::physics::state::is_small;
use crate::physics::{RADIUS_LARGE, RADIUS_SMALL, State};
use crate::{Error, Result, input_err};
use std::fmt::Write as _;
use std::path::Path;

/// What a file holds besides positions and radii.
#[derive(Clone, Debug, Default)]
pub struct Extras {
    /// Velocities (CD): the shear rate they are written at and the disk mass.
    pub velocities: Option<(f64, f64)>,
    /// More key=value pairs for the comment line (a stage's key and parameters); values
    /// with spaces are quoted.
    pub info: Vec<(String, String)>,
}

/// The file's text for a state (particles in id order, positions wrapped into the box).
pub fn to_string(state: &State) -> String {
    text(state, &Extras::default())
}

/// The file's text with velocities, lab-frame at shear rate `gdot` and non-affine, for
/// disks of mass 1.
pub fn to_string_with_velocities(state: &State, gdot: f64) -> String {
    text(
        state,
        &Extras {
            velocities: Some((gdot, 1.0)),
            ..Default::default()
        },
    )
}

/// The file's text with whatever `extras` asks for.
pub fn to_string_with(state: &State, extras: &Extras) -> String {
    text(state, extras)
}

const PROPERTIES: &str = "species:S:1:pos:R:3:radius:R:1:size_class:I:1:pos_box:R:2";
const VELOCITY_PROPERTIES: &str = ":masses:R:1:velo:R:3:momenta:R:3:velo_nonaffine:R:2";
const LOW_PROPERTIES: &str = ":pos_low:R:2";

fn text(state: &State, extras: &Extras) -> String {
    let mut s = state.in_id_order();
    s.wrap_positions();
    let (l, g) = (s.l, s.geometry());
    let mut out = String::with_capacity(96 + 160 * s.n());
    let _ = writeln!(out, "{}", s.n());
    let (mut props, rate) = match extras.velocities {
        Some((gdot, _)) => (format!("{PROPERTIES}{VELOCITY_PROPERTIES}"), format!(" gdot={gdot}")),
        None => (PROPERTIES.to_string(), String::new()),
    };
    let fine = s.has_low_parts();
    if fine {
        props.push_str(LOW_PROPERTIES);
    }
    let mut info = String::new();
    for (k, v) in &extras.info {
        let quoted = if v.contains(char::is_whitespace) || v.is_empty() {
            format!("\"{v}\"")
        } else {
            v.clone()
        };
        let _ = write!(info, " {k}={quoted}");
    }
    let _ = writeln!(
        out,
        "Lattice=\"{l} 0 0 {} {l} 0 0 0 1\" Properties={props} strain={} gamma_total={}{rate}{info} pbc=\"T T F\"",
        g.row_shift, s.gamma, s.gamma_total
    );
    for i in 0..s.n() {
        let (x, y) = (s.x[i], s.y[i]);
        let small = is_small(s.radius[i]);
        let _ = write!(
            out,
            "{} {} {y} 0 {} {} {x} {y}",
            if small { "H" } else { "He" },
            g.in_cell(x, y),
            s.radius[i],
            u8::from(!small)
        );
        if let Some((gdot, m)) = extras.velocities {
            let vx = s.ux[i] + gdot * y;
            let _ = write!(
                out,
                " {m} {vx} {} 0 {} {} 0 {} {}",
                s.uy[i],
                m * vx,
                m * s.uy[i],
                s.ux[i],
                s.uy[i]
            );
        }
        if fine {
            let _ = write!(out, " {} {}", s.lo_x[i], s.lo_y[i]);
        }
        out.push('\n');
    }
    out
}

/// The radius a species stands for, where a file has no radius column.
fn radius_of_species(species: &str) -> Option<f64> {
    match species {
        "H" | "S" => Some(RADIUS_SMALL),
        "He" | "L" => Some(RADIUS_LARGE),
        _ => None,
    }
}

pub fn write(path: &Path, state: &State) -> Result<()> {
    write_text(path, to_string(state))
}

/// Writes a state with its velocities (CD), lab-frame at shear rate `gdot`, mass 1.
pub fn write_with_velocities(path: &Path, state: &State, gdot: f64) -> Result<()> {
    write_text(path, to_string_with_velocities(state, gdot))
}

/// Writes a state with `extras`.
pub fn write_with(path: &Path, state: &State, extras: &Extras) -> Result<()> {
    write_text(path, to_string_with(state, extras))
}

fn write_text(path: &Path, text: String) -> Result<()> {
    std::fs::write(path, text).map_err(|source| Error::Io {
        path: path.to_owned(),
        source,
    })
}

pub fn read(path: &Path) -> Result<State> {
    read_with_rate(path).map(|(s, _)| s)
}

/// Splits the comment line into key=value pairs; values may be "quoted".
fn key_values(line: &str) -> std::result::Result<Vec<(String, String)>, String> {
    let mut pairs = Vec::new();
    let mut rest = line.trim();
    while !rest.is_empty() {
        let eq = rest
            .find('=')
            .ok_or_else(|| format!("expected key=value, found '{rest}'"))?;
        let key = rest[..eq].trim().to_string();
        if key.is_empty() || key.contains(char::is_whitespace) {
            return Err(format!("malformed key before '=' in '{rest}'"));
        }
        rest = &rest[eq + 1..];
        let value;
        if let Some(quoted) = rest.strip_prefix('"') {
            let end = quoted
                .find('"')
                .ok_or_else(|| format!("unterminated quote in value of {key}"))?;
            value = quoted[..end].to_string();
            rest = &quoted[end + 1..];
        } else {
            let end = rest.find(char::is_whitespace).unwrap_or(rest.len());
            value = rest[..end].to_string();
            rest = &rest[end..];
        }
        pairs.push((key, value));
        rest = rest.trim_start();
    }
    Ok(pairs)
}

/// Column layout from `Properties=name:type:count:...`: the first column of each
/// property jampipe reads, and the total number of columns.
struct Columns {
    species: usize,
    pos: usize,
    radius: Option<usize>,
    pos_box: Option<usize>,
    velo: Option<usize>,
    momenta: Option<usize>,
    masses: Option<usize>,
    velo_nonaffine: Option<usize>,
    pos_low: Option<usize>,
    total: usize,
}

fn columns(spec: &str) -> std::result::Result<Columns, String> {
    let parts: Vec<&str> = spec.split(':').collect();
    if !parts.len().is_multiple_of(3) {
        return Err(format!("Properties '{spec}' is not a list of name:type:count"));
    }
    let (mut species, mut pos, mut radius, mut total) = (None, None, None, 0);
    let (mut velo, mut velo_nonaffine, mut pos_box, mut momenta, mut masses) = (None, None, None, None, None);
    let mut pos_low = None;
    for p in parts.chunks(3) {
        let count: usize = p[2]
            .parse()
            .map_err(|_| format!("Properties: count '{}' of {} is not a number", p[2], p[0]))?;
        match (p[0], p[1], count) {
            ("species", "S", 1) => species = Some(total),
            ("pos", "R", 2 | 3) => pos = Some(total),
            ("radius", "R", 1) => radius = Some(total),
            ("velo", "R", 2 | 3) => velo = Some(total),
            ("velo_nonaffine", "R", 2) => velo_nonaffine = Some(total),
            ("pos_box", "R", 2) => pos_box = Some(total),
            ("momenta", "R", 2 | 3) => momenta = Some(total),
            ("masses", "R", 1) => masses = Some(total),
            ("pos_low", "R", 2) => pos_low = Some(total),
            (
                "species" | "pos" | "radius" | "velo" | "velo_nonaffine" | "pos_box" | "momenta" | "masses" | "pos_low",
                t,
                c,
            ) => {
                return Err(format!("Properties: {} has type {t} and count {c}", p[0]));
            }
            _ => {}
        }
        total += count;
    }
    let need = |c: Option<usize>, name: &str| c.ok_or_else(|| format!("Properties has no {name} column"));
    Ok(Columns {
        species: need(species, "species")?,
        pos: need(pos, "pos")?,
        radius,
        pos_box,
        velo,
        momenta: momenta.filter(|_| masses.is_some()),
        masses,
        velo_nonaffine,
        // Low parts belong to the exact box-frame positions only.
        pos_low: pos_low.filter(|_| pos_box.is_some()),
        total,
    })
}

fn number(text: &str, what: &str) -> std::result::Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("{what} '{text}' is not a finite number")),
    }
}

/// Box side and strain from `Lattice="L 0 0 gL L 0 0 0 1"`.
fn lattice(value: &str) -> std::result::Result<(f64, f64), String> {
    let v: Vec<f64> = value
        .split_whitespace()
        .map(|t| number(t, "Lattice entry"))
        .collect::<std::result::Result<_, _>>()?;
    if v.len() != 9 {
        return Err(format!("Lattice has {} numbers, expected 9", v.len()));
    }
    let l = v[0];
    let tol = 1e-12 * l.abs();
    if !(l > 0.0) || v[1] != 0.0 || v[2] != 0.0 || (v[4] - l).abs() > tol || v[5] != 0.0 || v[6] != 0.0 || v[7] != 0.0 {
        return Err(format!(
            "Lattice \"{value}\" is not a square Lees-Edwards box \"L 0 0 gL L 0 0 0 1\""
        ));
    }
    Ok((l, v[3] / l))
}

/// Parses a file's text; `name` is used in error messages (name:line: what).
pub fn parse(text: &str, name: &str) -> Result<State> {
    parse_with_rate(text, name).map(|(s, _)| s)
}

/// Reads a file and the shear rate its velocities were written at (`gdot=`, 0 if absent).
pub fn read_with_rate(path: &Path) -> Result<(State, f64)> {
    // No limit but memory's: a configuration of 10^6 disks is about 100 MB.
    let text = crate::error::read_text(path, u64::MAX)?;
    parse_with_rate(&text, &path.display().to_string())
}

/// Whether a file's text has velocity columns.
pub fn has_velocity_columns(text: &str) -> bool {
    text.lines()
        .nth(1)
        .is_some_and(|l| l.contains(":velo") || l.contains("momenta:"))
}

/// [`parse`], also returning the file's `gdot=` (0 if absent).
pub fn parse_with_rate(text: &str, name: &str) -> Result<(State, f64)> {
    let err = |line: usize, what: String| input_err!("{name}:{line}: {what}");
    let mut lines = text.lines();
    let first = lines.next().ok_or_else(|| err(1, "empty file".into()))?;
    let n: usize = first
        .trim()
        .parse()
        .map_err(|_| err(1, format!("expected the number of particles, found '{}'", first.trim())))?;
    let header = lines
        .next()
        .ok_or_else(|| err(2, "missing the comment line with Lattice and Properties".into()))?;
    let pairs = key_values(header).map_err(|e| err(2, e))?;
    let get = |key: &str| {
        pairs
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(key))
            .map(|(_, v)| v.as_str())
    };
    let (l, lattice_gamma) =
        lattice(get("Lattice").ok_or_else(|| err(2, "no Lattice=\"...\"".into()))?).map_err(|e| err(2, e))?;
    let cols = columns(get("Properties").ok_or_else(|| err(2, "no Properties=...".into()))?).map_err(|e| err(2, e))?;
    let gamma = match get("strain") {
        Some(v) => {
            let g = number(v, "strain").map_err(|e| err(2, e))?;
            if (g - lattice_gamma).abs() > 1e-9 * (1.0 + g.abs()) {
                return Err(err(
                    2,
                    format!("strain={g} disagrees with the Lattice's tilt ({lattice_gamma})"),
                ));
            }
            g
        }
        None => lattice_gamma,
    };
    let gamma_total = match get("gamma_total") {
        Some(v) => number(v, "gamma_total").map_err(|e| err(2, e))?,
        None => gamma,
    };
    let gdot = match get("gdot") {
        Some(v) => number(v, "gdot").map_err(|e| err(2, e))?,
        None => 0.0,
    };
    // Allocate for the particles the text can hold, not for what the count line claims
    // (a short file ends in an error below, before any index reaches past it).
    let held = n.min(text.lines().count().saturating_sub(2));
    let (mut x, mut y, mut radius) = (
        Vec::with_capacity(held),
        Vec::with_capacity(held),
        Vec::with_capacity(held),
    );
    let (mut ux, mut uy) = (vec![0.0; held], vec![0.0; held]);
    let (mut lo_x, mut lo_y) = (Vec::new(), Vec::new());
    for k in 0..n {
        let line_no = k + 3;
        let line = lines
            .next()
            .ok_or_else(|| err(line_no, format!("file ends after {k} of {n} particles")))?;
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != cols.total {
            return Err(err(
                line_no,
                format!("{} columns, Properties says {}", f.len(), cols.total),
            ));
        }
        let read = |col: usize, what: &str| number(f[col], what).map_err(|e| err(line_no, e));
        let (px, py) = match cols.pos_box {
            Some(c) => (c, c + 1),
            None => (cols.pos, cols.pos + 1),
        };
        x.push(read(px, "x")?);
        y.push(read(py, "y")?);
        let r = match cols.radius {
            Some(c) => read(c, "radius")?,
            None => radius_of_species(f[cols.species]).ok_or_else(|| {
                err(
                    line_no,
                    format!(
                        "species '{}' without a radius column: give radius:R:1, or species H (small) or He (large)",
                        f[cols.species]
                    ),
                )
            })?,
        };
        if r <= 0.0 {
            return Err(err(line_no, format!("radius {r} must be positive")));
        }
        radius.push(r);
        if let Some(c) = cols.velo_nonaffine {
            (ux[k], uy[k]) = (read(c, "u_x")?, read(c + 1, "u_y")?);
        } else if let Some(c) = cols.velo {
            // The lab frame's affine part at this y (as written, before any wrapping).
            (ux[k], uy[k]) = (read(c, "v_x")? - gdot * y[k], read(c + 1, "v_y")?);
        } else if let (Some(c), Some(mc)) = (cols.momenta, cols.masses) {
            let m = read(mc, "mass")?;
            if !(m > 0.0) {
                return Err(err(line_no, format!("mass {m} must be positive")));
            }
            (ux[k], uy[k]) = (read(c, "p_x")? / m - gdot * y[k], read(c + 1, "p_y")? / m);
        }
        if let Some(c) = cols.pos_low {
            lo_x.push(read(c, "low part of x")?);
            lo_y.push(read(c + 1, "low part of y")?);
        }
    }
    if let Some((k, extra)) = lines.enumerate().find(|(_, l)| !l.trim().is_empty()) {
        return Err(err(
            n + 3 + k,
            format!("unexpected line after {n} particles: '{extra}'"),
        ));
    }
    // Wrapping a position changes no non-affine velocity, so u is set after State::new.
    State::new(l, gamma, gamma_total, x, y, radius)
        .and_then(|s| {
            if lo_x.is_empty() {
                Ok(s)
            } else {
                s.with_low_parts(lo_x, lo_y)
            }
        })
        .and_then(|s| s.with_velocities(ux, uy))
        .map(|s| (s, gdot))
        .map_err(|e| input_err!("{name}: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn malformed_files_name_the_line() {
        let good = to_string(&State::random(16, 0.8, 1).unwrap());
        let mut lines: Vec<&str> = good.lines().collect();
        lines[5] = "H 1.0 2.0 0 0.5 0 1.0 zz";
        let e = parse(&lines.join("\n"), "f.xyz").unwrap_err().to_string();
        assert!(e.starts_with("f.xyz:6:") && e.contains("'zz'"), "{e}");
        let e = parse(&good.replace("Lattice", "Latice"), "f.xyz")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("f.xyz:2:") && e.contains("Lattice"), "{e}");
        let truncated: String = good.lines().take(10).collect::<Vec<_>>().join("\n");
        let e = parse(&truncated, "f.xyz").unwrap_err().to_string();
        assert!(e.contains("f.xyz:11:") && e.contains("8 of 16"), "{e}");
        let e = parse("abc\n", "f.xyz").unwrap_err().to_string();
        assert!(e.starts_with("f.xyz:1:"), "{e}");
    }

    #[test]
    fn any_strain_and_position_is_accepted() {
        let text = "2\nLattice=\"10 0 0 13 10 0 0 0 1\" Properties=species:S:1:pos:R:3:radius:R:1 pbc=\"T T F\"\nS 25.0 -3.0 0 0.5\nL 1 1 0 0.7\n";
        let s = parse(text, "t").unwrap();
        assert!((s.gamma - 0.3).abs() < 1e-12 && (s.gamma_total - 1.3).abs() < 1e-12);
        assert!(s.x.iter().chain(&s.y).all(|v| (0.0..10.0).contains(v)));
    }
}
