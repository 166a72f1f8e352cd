//! The value types of a pipeline file: numbers checked against their ranges while they
//! are parsed (so an error names the value's line), the study's name, the models and the
//! seeds.

use crate::physics::state::{MAX_PARTICLES, MIN_PARTICLES};
use crate::protocol::defaults::{
    self, DT, DZ_MAX, FLOOR, MASS, MAX_STEP, MIN_POINTS, RELAX_TOLERANCE, SAMPLE_EVERY, SEGMENT_STEPS, SHEAR_TOLERANCE,
    SKIN, TIME_LIMIT,
};
use serde::Deserialize;
use std::fmt;

/// Declares a newtype over a number that is checked while it is parsed. The check runs
/// inside the deserializer's visit, so its error carries the value's line and path.
macro_rules! checked {
    ($name:ident, $t:ty, $check:expr, $what:expr) => {
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct $name(pub $t);

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
                struct V;
                impl<'de> serde::de::Visitor<'de> for V {
                    type Value = $name;
                    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                        write!(f, "a number ({})", $what)
                    }
                    fn visit_f64<E: serde::de::Error>(self, v: f64) -> std::result::Result<$name, E> {
                        $name::check(<$t as Number>::from_f64(v).map_err(E::custom)?)
                    }
                    fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<$name, E> {
                        $name::check(<$t as Number>::from_u64(v))
                    }
                    fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<$name, E> {
                        match u64::try_from(v) {
                            Ok(u) => self.visit_u64(u),
                            Err(_) => match <$t as Number>::from_f64(v as f64) {
                                Ok(x) => $name::check(x),
                                Err(_) => Err(E::custom(format!(
                                    "{} is out of range: {}",
                                    show_f64(v as f64),
                                    $what
                                ))),
                            },
                        }
                    }
                }
                d.deserialize_any(V)
            }
        }

        impl $name {
            fn check<E: serde::de::Error>(v: $t) -> std::result::Result<$name, E> {
                let ok: fn($t) -> bool = $check;
                if ok(v) {
                    Ok($name(v))
                } else {
                    Err(E::custom(format!("{} is out of range: {}", v.show(), $what)))
                }
            }
        }
    };
}

/// The number types of checked fields, built from what the YAML parser reads.
trait Number: Sized {
    fn from_f64(v: f64) -> std::result::Result<Self, String>;
    fn from_u64(v: u64) -> Self;
    /// The value as a message shows it.
    fn show(&self) -> String;
}

/// A float as a message shows it.
pub use defaults::show as show_f64;

impl Number for f64 {
    fn from_f64(v: f64) -> std::result::Result<f64, String> {
        Ok(v)
    }
    fn from_u64(v: u64) -> f64 {
        v as f64
    }
    fn show(&self) -> String {
        show_f64(*self)
    }
}

impl Number for u64 {
    fn from_f64(v: f64) -> std::result::Result<u64, String> {
        Err(format!("{v} is not a whole number"))
    }
    fn from_u64(v: u64) -> u64 {
        v
    }
    fn show(&self) -> String {
        self.to_string()
    }
}

checked!(TimeStep, f64, |v| DT.contains(v), DT.rule());
checked!(Fraction, f64, |v| v > 0.0 && v < 1.0, "phi must lie in (0, 1)");
checked!(
    Rate,
    f64,
    |v| v > 0.0 && v <= 0.1,
    "gdot must lie in (0, 0.1] per tau_0"
);
checked!(
    Strain,
    f64,
    |v| (0.0..=1e4).contains(&v),
    "a strain must lie in [0, 1e4]"
);
checked!(PositiveStrain, f64, |v| SAMPLE_EVERY.contains(v), SAMPLE_EVERY.rule());
checked!(Skin, f64, |v| SKIN.contains(v), SKIN.rule());
checked!(
    ParticleCount,
    u64,
    |v| v >= MIN_PARTICLES as u64 && v % 2 == 0 && v <= MAX_PARTICLES as u64,
    "n must be even, at least 16 and at most 2^26"
);
checked!(Pressure, f64, |v| FLOOR.contains(v), FLOOR.rule());
checked!(Time, f64, |v| TIME_LIMIT.contains(v), TIME_LIMIT.rule());
checked!(MaxStep, f64, |v| MAX_STEP.contains(v), MAX_STEP.rule());
checked!(
    ShearTolerance,
    f64,
    |v| SHEAR_TOLERANCE.contains(v),
    SHEAR_TOLERANCE.rule()
);
checked!(
    RelaxTolerance,
    f64,
    |v| RELAX_TOLERANCE.contains(v),
    RELAX_TOLERANCE.rule()
);
checked!(MinPoints, u64, |v| MIN_POINTS.contains(v), MIN_POINTS.rule());
checked!(DeltaZ, f64, |v| DZ_MAX.contains(v), DZ_MAX.rule());
checked!(Mass, f64, |v| MASS.contains(v), MASS.rule());
checked!(SegmentSteps, u64, |v| SEGMENT_STEPS.contains(v), SEGMENT_STEPS.rule());
checked!(
    ErrorTarget,
    f64,
    // A subnormal target (below 2.2e-308) passes > 0 but is no error anything reaches:
    // its figure and its arithmetic would be of denormals.
    |v: f64| v.is_normal() && v > 0.0 && v <= 1.0,
    "an error target must lie in (0, 1] and be at least 2.2e-308 (a normal number)"
);
checked!(
    SeedCount,
    u64,
    |v| (1..=100_000).contains(&v),
    "a count of seeds must lie in [1, 100000]"
);
checked!(
    SeedCap,
    u64,
    |v| (1..=100_000).contains(&v),
    "max_seeds must lie in [1, 100000]"
);

/// The study's name, used as a directory name.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(try_from = "String")]
pub struct StudyName(pub String);

impl TryFrom<String> for StudyName {
    type Error = String;
    fn try_from(s: String) -> std::result::Result<Self, String> {
        let ok =
            !s.is_empty() && s.len() <= 64 && s.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
        if ok {
            Ok(StudyName(s))
        } else {
            Err(format!(
                "study name {s:?} must be 1 to 64 letters, digits, '-' or '_' (it names a directory)"
            ))
        }
    }
}

pub use crate::physics::Model;

/// `model: rd` or `model: [rd, ...]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Models(pub Vec<Model>);

impl Default for Models {
    fn default() -> Self {
        Models(vec![Model::Rd])
    }
}

impl<'de> Deserialize<'de> for Models {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Models;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a model name or a list of them")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<Models, E> {
                model_named(v).map(|m| Models(vec![m]))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<Models, A::Error> {
                let mut out = Vec::new();
                while let Some(name) = seq.next_element::<String>()? {
                    out.push(model_named(&name)?);
                }
                Ok(Models(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// The model of a name, with serde's "unknown variant" error (which the YAML layer turns
/// into the allowed values and a suggestion).
fn model_named<E: serde::de::Error>(name: &str) -> std::result::Result<Model, E> {
    const ALLOWED: &[&str] = &["rd", "cd"];
    match name {
        "rd" => Ok(Model::Rd),
        "cd" => Ok(Model::Cd),
        other => Err(E::unknown_variant(other, ALLOWED)),
    }
}

/// `seeds: 4` (seeds 0, 1, 2, 3) or `seeds: [1, 5]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Seeds(pub Vec<u64>);

impl Default for Seeds {
    fn default() -> Self {
        Seeds(vec![0])
    }
}

impl<'de> Deserialize<'de> for Seeds {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Seeds;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a count of seeds (1 to 100000) or a list of seed numbers")
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<Seeds, E> {
                if (1..=100_000).contains(&v) {
                    Ok(Seeds((0..v).collect()))
                } else {
                    Err(E::custom(format!(
                        "{v} is out of range: a count must lie in [1, 100000]"
                    )))
                }
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<Seeds, E> {
                Err(E::custom(format!(
                    "{v} is out of range: a count must lie in [1, 100000]"
                )))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<Seeds, A::Error> {
                let mut out = Vec::new();
                while let Some(s) = seq.next_element::<u64>()? {
                    // As many as a count may give.
                    if out.len() == 100_000 {
                        return Err(serde::de::Error::custom(
                            "a list of more than 100000 seeds: at most 100000, as for a count",
                        ));
                    }
                    out.push(s);
                }
                Ok(Seeds(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// The most snapshots (each with its relaxation) that a point's target caps may reach.
pub const MAX_CAPPED_SNAPSHOTS: f64 = 1e5;

/// The `targets:` section.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Targets {
    /// Relative error (error / value) of tau_a, the mean tau_1.
    #[serde(default)]
    pub tau_a: Option<ErrorTarget>,
    /// Relative error of eta_p = p / gdot.
    #[serde(default)]
    pub eta_p: Option<ErrorTarget>,
    /// Relative error of tau_diss = 2E / (V sigma gdot).
    #[serde(default)]
    pub tau_diss: Option<ErrorTarget>,
    /// Absolute error of z1_a, the mean z_1.
    #[serde(default)]
    pub z1: Option<ErrorTarget>,
    /// Absolute error of dz_a, the mean delta z_1 (finite-N, 4 - 4/N' - z_1).
    #[serde(default)]
    pub dz1: Option<ErrorTarget>,
    /// The most seeds a point may have.
    pub max_seeds: SeedCap,
    /// The most steady-shear strain a seed may have (at least shear.strain).
    pub max_strain: Strain,
}

/// What the targets are checked against: the pilot's seeds and strain and the sections
/// the pipeline has.
pub struct Pilot {
    pub seeds: usize,
    pub strain: f64,
    pub snapshot_every: f64,
    pub relax: bool,
    pub convergence: bool,
}

impl Targets {
    /// The targets named: (quantity, target, relative).
    pub fn asked(&self) -> Vec<(&'static str, f64, bool)> {
        [
            ("tau_a", self.tau_a, true),
            ("eta_p", self.eta_p, true),
            ("tau_diss", self.tau_diss, true),
            ("z1", self.z1, false),
            ("dz1", self.dz1, false),
        ]
        .into_iter()
        .filter_map(|(q, v, rel)| v.map(|v| (q, v.0, rel)))
        .collect()
    }

    /// The checks against the rest of the pipeline; an error is (field path, message).
    pub fn check(&self, p: &Pilot) -> std::result::Result<(), (&'static str, String)> {
        if self.asked().is_empty() {
            return Err((
                "targets",
                "names no error: give at least one of tau_a, eta_p, tau_diss, z1, dz1".into(),
            ));
        }
        if [self.tau_a, self.z1, self.dz1].iter().any(Option::is_some) && !p.relax {
            return Err((
                "targets",
                "tau_a, z1 and dz1 come from relaxations, and this pipeline has no relax section".into(),
            ));
        }
        if (self.max_seeds.0 as usize) < p.seeds {
            let why = format!("{} is below the pilot's {} seeds", self.max_seeds.0, p.seeds);
            return Err(("targets.max_seeds", why));
        }
        if self.max_strain.0 < p.strain {
            let why = format!("{} is below the pilot's shear.strain = {}", self.max_strain.0, p.strain);
            return Err(("targets.max_strain", why));
        }
        if self.max_strain.0 / p.snapshot_every > 1e5 {
            let why = "max_strain / shear.snapshot_every is above 100000 snapshots".into();
            return Err(("targets.max_strain", why));
        }
        // Every snapshot is a few stages of the graph that run, plan and gc hold in
        // memory: the caps must describe a study a machine can hold.
        let capped = self.max_seeds.0 as f64 * (self.max_strain.0 / p.snapshot_every).floor();
        if capped > MAX_CAPPED_SNAPSHOTS {
            let why = format!(
                "max_seeds x max_strain / shear.snapshot_every = {capped:.0} snapshots per point: at most {MAX_CAPPED_SNAPSHOTS:.0} (lower either cap)"
            );
            return Err(("targets.max_seeds", why));
        }
        if p.convergence {
            return Err((
                "targets",
                "a work-precision study (convergence) runs every snapshot at every step: give it fixed seeds and strain"
                    .into(),
            ));
        }
        Ok(())
    }
}
