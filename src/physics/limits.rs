//! The physical parameters a user sets, each with its default and the range of values the
//! physics accepts. The pipeline schema and the command line check against these same
//! ranges (through `protocol::defaults`), so a value the pipeline file accepts is never
//! refused at run time.

use crate::{Result, input_err};

/// A parameter's default and accepted range, with the words a message uses for it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limit {
    /// How a message names the value ("dt", "skin", "the mass").
    pub what: &'static str,
    pub default: f64,
    pub low: f64,
    /// Whether `low` itself is excluded.
    pub low_open: bool,
    pub high: f64,
    pub high_open: bool,
    /// The unit after the range in a message, with its leading space ("" for none).
    pub unit: &'static str,
}

impl Limit {
    /// Whether `v` is accepted (never for NaN).
    pub fn contains(&self, v: f64) -> bool {
        let above = if self.low_open { v > self.low } else { v >= self.low };
        let below = if self.high_open { v < self.high } else { v <= self.high };
        above && below
    }

    /// The range as a message shows it, e.g. "(0, 2]".
    pub fn range(&self) -> String {
        format!(
            "{}{}, {}{}",
            if self.low_open { "(" } else { "[" },
            show(self.low),
            show(self.high),
            if self.high_open { ")" } else { "]" }
        )
    }

    /// "dt must lie in (0, 1] tau_0".
    pub fn rule(&self) -> String {
        format!("{} must lie in {}{}", self.what, self.range(), self.unit)
    }

    /// Errors: `v` outside the range, as an input error naming `name` (a flag or field).
    pub fn check(&self, name: &str, v: f64) -> Result<f64> {
        if self.contains(v) {
            Ok(v)
        } else {
            Err(input_err!("{name} = {v}: {}", self.rule()))
        }
    }
}

/// A bound as a message shows it: plain for everyday magnitudes, else with an exponent.
pub fn show(v: f64) -> String {
    if v == 0.0 || (1e-3..1e5).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The Heun time step in tau_0: the paper's 0.2. Whether a dt is stable depends on the
/// state; the dynamics checks that separately.
pub const DT: Limit = Limit {
    what: "dt",
    default: 0.2,
    low: 0.0,
    low_open: true,
    high: 1.0,
    high_open: false,
    unit: " tau_0",
};

/// The neighbour-list skin in small diameters: measured fastest at phi ~ 0.83.
pub const SKIN: Limit = Limit {
    what: "skin",
    default: 0.3,
    low: 0.0,
    low_open: true,
    high: 2.0,
    high_open: false,
    unit: " small diameters",
};

/// The disk mass of CD.
pub const MASS: Limit = Limit {
    what: "the mass",
    default: 1.0,
    low: 0.0,
    low_open: true,
    high: 1e6,
    high_open: false,
    unit: "",
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_say_what_they_hold() {
        assert!(SKIN.contains(2.0) && !SKIN.contains(0.0) && !SKIN.contains(f64::NAN));
        assert_eq!(DT.rule(), "dt must lie in (0, 1] tau_0");
        assert_eq!(MASS.range(), "(0, 1e6]");
        let e = SKIN.check("--skin", 3.0).unwrap_err().to_string();
        assert_eq!(e, "--skin = 3: skin must lie in (0, 2] small diameters");
    }
}
