//! The pipeline file's schema: typed fields with their ranges, checked while parsing (so an
//! error names the line), and the checks across fields after it.

use super::yaml;
use crate::physics::state::validate_n_phi;
use crate::protocol::defaults::{
    self, DT, DZ_MAX, FIT_MAX, FLOOR, MASS, MIN_POINTS, PHI_J, SAMPLE_EVERY, SEGMENT_STEPS, SKIN, STALL_TIME,
    TIME_LIMIT,
};
use crate::{Error, Result};
use serde::Deserialize;
use std::fmt;
use std::path::Path;

/// A parsed and checked pipeline file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    /// The study's name: results go to results/<study>/.
    pub study: StudyName,
    /// One model or a list.
    #[serde(default)]
    pub model: Models,
    /// Heun time step in tau_0.
    #[serde(default = "default_dt")]
    pub dt: TimeStep,
    /// Disk mass of CD (default 1); only for studies with model cd.
    #[serde(default)]
    pub mass: Option<Mass>,
    pub grid: Grid,
    /// Independent shear runs per grid point: a count (seeds 0..count) or a list.
    #[serde(default)]
    pub seeds: Seeds,
    pub shear: Shear,
    /// Relaxations from every snapshot (absent: none).
    #[serde(default)]
    pub relax: Option<Relax>,
    /// How points and fits are computed from the results (part of no key).
    #[serde(default)]
    pub analysis: Analysis,
    /// Settings that change how a run goes, never what it computes.
    #[serde(default)]
    pub numerics: Numerics,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    pub n: Vec<ParticleCount>,
    pub phi: Vec<Fraction>,
    pub gdot: Vec<Rate>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shear {
    /// Higher shear rates passed through on the way down from the random start, highest
    /// first: a grid rate starts from the steady state of the next higher rung.
    #[serde(default)]
    pub ladder: Vec<Rate>,
    /// Strain sheared at the first rate after the random start (default:
    /// equilibrate_strain).
    #[serde(default)]
    pub start_strain: Option<Strain>,
    /// Strain sheared and discarded at every later rate (each rung and the grid rate).
    pub equilibrate_strain: Strain,
    /// Strain of steady shear that is sampled and snapshotted.
    pub strain: PositiveStrain,
    /// Strain between snapshots; the steady shear is strain / snapshot_every segments.
    pub snapshot_every: PositiveStrain,
    /// Strain between samples of E, p, sigma and z.
    #[serde(default = "default_sample_every")]
    pub sample_every: PositiveStrain,
}

#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Relax {
    /// Stop once p falls below this.
    #[serde(default = "default_floor")]
    pub floor: Pressure,
    /// Top of the tau_1 fit window (the paper: 1e-7); the bottom is 10 x floor.
    #[serde(default = "default_fit_max")]
    pub fit_max: Pressure,
    /// Fewest points in the fit window for a fit.
    #[serde(default = "default_min_points")]
    pub min_points: MinPoints,
    /// A relaxation still above the floor after this time (tau_0) is jammed.
    #[serde(default = "default_time_limit")]
    pub time_limit: Time,
    /// A relaxation whose p has not fallen by a decade for this long (tau_0) is jammed.
    #[serde(default = "default_stall_time")]
    pub stall_time: Time,
    /// Stop once the slowest mode provably dominates and report tau_spec as tau_1.
    #[serde(default)]
    pub early_stop: bool,
}

#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Analysis {
    /// The jamming density of the fits tau ~ (phi_J - phi)^-beta (the paper: 0.8433).
    #[serde(default = "default_phi_j")]
    pub phi_j: Fraction,
    /// tau_1 against delta z_1 is fitted over delta z_1 < dz_max (the paper: 0.08).
    #[serde(default = "default_dz_max")]
    pub dz_max: DeltaZ,
}

impl Default for Analysis {
    fn default() -> Self {
        Analysis {
            phi_j: default_phi_j(),
            dz_max: default_dz_max(),
        }
    }
}

fn default_phi_j() -> Fraction {
    Fraction(PHI_J.default)
}
fn default_dz_max() -> DeltaZ {
    DeltaZ(DZ_MAX.default)
}
fn default_floor() -> Pressure {
    Pressure(FLOOR.default)
}
fn default_fit_max() -> Pressure {
    Pressure(FIT_MAX.default)
}
fn default_min_points() -> MinPoints {
    MinPoints(MIN_POINTS.default)
}
fn default_time_limit() -> Time {
    Time(TIME_LIMIT.default)
}
fn default_stall_time() -> Time {
    Time(STALL_TIME.default)
}

#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Numerics {
    /// Neighbour-list skin (part of the keys: it fixes the summation order of forces).
    #[serde(default = "default_skin")]
    pub skin: Skin,
    /// Steps after which a simulation restarts from its canonical state: the points where
    /// checkpoints can be taken, so a resumed run gives the same bits (part of the keys).
    #[serde(default = "default_segment")]
    pub segment_steps: SegmentSteps,
}

impl Default for Numerics {
    fn default() -> Self {
        Numerics {
            skin: default_skin(),
            segment_steps: default_segment(),
        }
    }
}

fn default_dt() -> TimeStep {
    TimeStep(DT.default)
}
fn default_skin() -> Skin {
    Skin(SKIN.default)
}
fn default_segment() -> SegmentSteps {
    SegmentSteps(SEGMENT_STEPS.default)
}
fn default_sample_every() -> PositiveStrain {
    PositiveStrain(SAMPLE_EVERY.default)
}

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
    |v| v >= 16 && v % 2 == 0 && v <= 1 << 26,
    "n must be even, at least 16 and at most 2^26"
);
checked!(Pressure, f64, |v| FLOOR.contains(v), FLOOR.rule());
checked!(Time, f64, |v| TIME_LIMIT.contains(v), TIME_LIMIT.rule());
checked!(MinPoints, u64, |v| MIN_POINTS.contains(v), MIN_POINTS.rule());
checked!(DeltaZ, f64, |v| DZ_MAX.contains(v), DZ_MAX.rule());
checked!(Mass, f64, |v| MASS.contains(v), MASS.rule());
checked!(SegmentSteps, u64, |v| SEGMENT_STEPS.contains(v), SEGMENT_STEPS.rule());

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
                    out.push(s);
                }
                Ok(Seeds(out))
            }
        }
        d.deserialize_any(V)
    }
}

impl Pipeline {
    /// Reads and checks a pipeline file.
    pub fn read(path: &Path) -> Result<Pipeline> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })?;
        Pipeline::parse(&text, &path.display().to_string())
    }

    /// Parses and checks the text of a pipeline file named `file` (for messages).
    pub fn parse(text: &str, file: &str) -> Result<Pipeline> {
        let p: Pipeline = yaml::parse(text, file)?;
        p.check()
            .map_err(|(path, msg)| yaml::field_error(text, file, path, &msg))?;
        Ok(p)
    }

    /// Checks across fields; an error is (field path, message).
    fn check(&self) -> std::result::Result<(), (&'static str, String)> {
        let g = &self.grid;
        non_empty("model", self.model.0.len())?;
        non_empty("grid.n", g.n.len())?;
        non_empty("grid.phi", g.phi.len())?;
        non_empty("grid.gdot", g.gdot.len())?;
        non_empty("seeds", self.seeds.0.len())?;
        distinct("model", &self.model.0)?;
        distinct("grid.n", &g.n.iter().map(|v| v.0).collect::<Vec<_>>())?;
        distinct("grid.phi", &g.phi.iter().map(|v| v.0).collect::<Vec<_>>())?;
        distinct("grid.gdot", &g.gdot.iter().map(|v| v.0).collect::<Vec<_>>())?;
        distinct("seeds", &self.seeds.0)?;
        for n in &g.n {
            for phi in &g.phi {
                validate_n_phi(n.0 as usize, phi.0).map_err(|e| ("grid.n", e.to_string()))?;
            }
        }
        let s = &self.shear;
        if s.ladder.windows(2).any(|w| w[1].0 >= w[0].0) {
            return Err((
                "shear.ladder",
                "the rungs must be strictly decreasing (highest rate first)".into(),
            ));
        }
        if s.snapshot_every.0 > s.strain.0 * (1.0 + 1e-12) {
            return Err((
                "shear.snapshot_every",
                format!(
                    "{} is larger than shear.strain = {}: there would be no snapshot",
                    s.snapshot_every.0, s.strain.0
                ),
            ));
        }
        if s.sample_every.0 > s.snapshot_every.0 * (1.0 + 1e-12) {
            return Err((
                "shear.sample_every",
                format!(
                    "{} is larger than shear.snapshot_every = {}",
                    s.sample_every.0, s.snapshot_every.0
                ),
            ));
        }
        let snapshots = (s.strain.0 / s.snapshot_every.0 + 1e-9).floor();
        if snapshots > 1e5 {
            return Err((
                "shear.snapshot_every",
                format!("strain / snapshot_every = {snapshots:.0} snapshots: at most 100000"),
            ));
        }
        let has_cd = self.model.0.contains(&Model::Cd);
        if self.mass.is_some() && !has_cd {
            return Err(("mass", "is used only by model cd; this study is RD only".into()));
        }
        if let Some(r) = &self.relax {
            for &model in &self.model.0 {
                let (dt, floor, fit_max, time_limit) = (self.dt.0, r.floor.0, r.fit_max.0, r.time_limit.0);
                if let Some(e) = defaults::relax_conflict(model, dt, floor, fit_max, time_limit, r.early_stop) {
                    return Err(e);
                }
            }
        }
        for gdot in &g.gdot {
            let strain_per_step = gdot.0 * self.dt.0;
            if s.sample_every.0 < strain_per_step {
                return Err((
                    "shear.sample_every",
                    format!(
                        "{} is less than one step's strain (gdot dt = {}): sample at least one step apart",
                        show_f64(s.sample_every.0),
                        show_f64(strain_per_step)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Snapshots per steady shear: the largest k with k * snapshot_every <= strain.
    pub fn snapshots(&self) -> u64 {
        (self.shear.strain.0 / self.shear.snapshot_every.0 + 1e-9).floor() as u64
    }

    /// The rungs a grid rate passes through: the ladder's rates above it.
    pub fn rungs_above(&self, gdot: f64) -> Vec<f64> {
        self.shear.ladder.iter().map(|r| r.0).filter(|&r| r > gdot).collect()
    }
}

fn non_empty(path: &'static str, len: usize) -> std::result::Result<(), (&'static str, String)> {
    if len == 0 {
        Err((path, "the list is empty: give at least one value".into()))
    } else {
        Ok(())
    }
}

fn distinct<T: PartialEq + fmt::Debug>(path: &'static str, v: &[T]) -> std::result::Result<(), (&'static str, String)> {
    for (i, a) in v.iter().enumerate() {
        if v[..i].contains(a) {
            return Err((path, format!("{a:?} is listed twice")));
        }
    }
    Ok(())
}
