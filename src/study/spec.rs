//! The pipeline file's schema: typed fields with their ranges, checked while parsing (so an
//! error names the line), and the checks across fields after it.

pub use super::numerics::{IntegratorName, Numerics, Positions};
pub use super::values::{
    DeltaZ, Fraction, Mass, MaxStep, MinPoints, Model, Models, ParticleCount, PositiveStrain, Pressure, Rate,
    RelaxTolerance, SeedCount, Seeds, SegmentSteps, ShearTolerance, Skin, Strain, StudyName, Targets, Time, TimeStep,
    show_f64,
};
use super::yaml;

mod convergence;
mod grid;
use crate::Result;
use crate::physics::dynamics::Integrator;
use crate::physics::state::validate_n_phi;
use crate::protocol::defaults::{
    self, DT, DZ_MAX, FIT_MAX, FLOOR, MIN_POINTS, NEAR_JAMMING_MAX_STEP, PHI_J, SAMPLE_EVERY, SCHEDULE_CHECKED_PHI,
    STALL_TIME, TIME_LIMIT,
};
pub use grid::{Grid, GridPoint};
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
    /// How the fits across points are made (in the fit stage's key, no other).
    #[serde(default)]
    pub analysis: Analysis,
    /// Settings that change how a run goes, never what it computes.
    #[serde(default)]
    pub numerics: Numerics,
    /// Errors to reach at every point: the pipeline's seeds and strain are a pilot, and a
    /// point that misses a target is given more strain per seed, then more seeds, within
    /// the caps (absent: the pilot is the study).
    #[serde(default)]
    pub targets: Option<Targets>,
    /// A work-precision study: every snapshot relaxed again, and the steady shear run
    /// again, at each of these time steps (absent: none).
    #[serde(default)]
    pub convergence: Option<Convergence>,
}

/// The time steps of a work-precision study (see `results::convergence`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Convergence {
    /// At least three distinct steps, for an observed order; the two smallest give the
    /// Richardson extrapolation to dt -> 0. A step at which a run is unstable is reported
    /// as such and does not fail the study. Empty (the default): the study's own dt only,
    /// the reference of `shear_rkc`.
    #[serde(default)]
    pub dt: Vec<TimeStep>,
    /// Also the steady shear (E, p, sigma, z) at each step, from the state the snapshots
    /// start from, over the same strain (default true).
    #[serde(default = "default_true")]
    pub shear: bool,
    /// RKC step bounds (tau_0): every RD snapshot is also relaxed by RKC with each, for
    /// the RKC line of the work-precision figure against the same Heun limit.
    #[serde(default)]
    pub rkc: Vec<MaxStep>,
    /// RKC relaxation tolerances (`numerics.relax_tolerance`): every RD snapshot is also
    /// relaxed by RKC stepped by error control with each, against the same Heun limit.
    #[serde(default)]
    pub rkc_tolerance: Vec<RelaxTolerance>,
    /// RKC shear tolerances (d_s): every RD branch's steady shear is also run by
    /// error-controlled RKC with each, from the same equilibrated state, with its own
    /// snapshots and their relaxations, against the Heun shear of the study's dt.
    #[serde(default)]
    pub shear_rkc: Vec<ShearTolerance>,
}

fn default_true() -> bool {
    true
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
    /// Strain sheared and discarded at every later rate (each rung and the grid rate), and
    /// at the first when start_strain is not given. Required only where it is used: with
    /// a ladder rung above a grid rate, without start_strain, or for CD.
    #[serde(default)]
    pub equilibrate_strain: Option<Strain>,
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
    /// A relaxation still above the floor after this time (tau_0) ends: jammed if its state
    /// is a stable minimum, unfinished if not.
    #[serde(default = "default_time_limit")]
    pub time_limit: Time,
    /// A relaxation unfinished at its time limit is continued from there, in stages of
    /// ten times the last limit, up to this time (tau_0); absent: ten times the limit.
    #[serde(default)]
    pub extend_to: Option<Time>,
    /// A relaxation whose p has not fallen by a decade for this long (tau_0) is looked at
    /// for jamming; the look (force balance, the Hessian), not the clock, decides.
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
    /// tau is fitted against phi_J - phi only where phi_J - phi < beta_window (the paper:
    /// 0.006); absent: every density below phi_J.
    #[serde(default)]
    pub beta_window: Option<Fraction>,
}

impl Default for Analysis {
    fn default() -> Self {
        Analysis {
            phi_j: default_phi_j(),
            dz_max: default_dz_max(),
            beta_window: None,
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

fn default_dt() -> TimeStep {
    TimeStep(DT.default)
}
fn default_sample_every() -> PositiveStrain {
    PositiveStrain(SAMPLE_EVERY.default)
}

impl Pipeline {
    /// Reads and checks a pipeline file.
    /// What the user should know before running this pipeline (printed by the commands
    /// that read it): RKC relaxations near phi_J with a step bound longer than the one
    /// validated there, and a relaxation floor below the positions' resolution.
    pub fn warnings(&self) -> Vec<String> {
        let Some(r) = &self.relax else { return Vec::new() };
        let mut out: Vec<String> = self.schedule_warning().into_iter().collect();
        for &model in &self.model.0 {
            // Compensated positions resolve separations to ulp(d), far below any floor allowed.
            let fine = self.numerics.positions == Positions::Compensated;
            let points = self.grid.points();
            let mut sizes: Vec<usize> = points.iter().map(|p| p.0).collect();
            sizes.sort_unstable();
            sizes.dedup();
            for n in sizes {
                // The resolution falls with the box: the densest phi has the smallest box.
                let phi = points.iter().filter(|p| p.0 == n).map(|p| p.1).fold(0.0, f64::max);
                let limit = crate::protocol::relax::roundoff_pressure(n, phi, fine);
                if r.floor.0 < limit {
                    out.push(format!(
                        "relax.floor {:e} is below the positions' resolution for {} at N = {n} (p < {limit:.1e}, 10 ulp of {}): z_1 and rattlers at the floor are round-off there (flagged z1_roundoff in relaxations.csv); a floor of at least {limit:.1e} avoids it{}",
                        r.floor.0,
                        model.name(),
                        if fine { "a contact distance" } else { "the box side" },
                        if model == Model::Rd { ", as do numerics: {positions: compensated}, the default, and early_stop: true for the relaxations it stops" } else { ", as does numerics: {positions: compensated}, the default" }
                    ));
                }
            }
        }
        out
    }

    /// RKC relaxations on the time schedule with a step bound above the one that kept
    /// Heun's networks near phi_J, at a density beyond the one the default was checked at.
    fn schedule_warning(&self) -> Option<String> {
        let Integrator::Rkc { max_step } = self.numerics.relax_integrator() else {
            return None;
        };
        let phi = self.grid.points().iter().map(|p| p.1).fold(0.0, f64::max);
        (phi > SCHEDULE_CHECKED_PHI && max_step > NEAR_JAMMING_MAX_STEP).then(|| {
            format!(
                "numerics.max_step {max_step} at phi = {phi}: near phi_J RKC relaxations on the schedule end in another network than Heun's more often (N = 1024, phi = 0.838, 24 relaxations: 9 at max_step 5, 7 at 2, 2 at 1; tau_a 0.87 +- 0.10 of Heun's at 5) while Heun's networks hold at half its dt; max_step: {NEAR_JAMMING_MAX_STEP} (as fss.yaml) keeps them, at 2.6x the evaluations of 5 and 2.5x fewer than Heun's (docs/validation.md, \"RKC relaxations near phi_J, by statistics\")"
            )
        })
    }

    pub fn read(path: &Path) -> Result<Pipeline> {
        let text = crate::error::read_text(path, crate::error::MAX_PIPELINE_BYTES)?;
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
        distinct("model", &self.model.0, |m| *m as u64)?;
        distinct("grid.n", &g.n.iter().map(|v| v.0).collect::<Vec<_>>(), |v| *v)?;
        distinct("grid.phi", &g.phi.iter().map(|v| v.0).collect::<Vec<_>>(), |v| {
            v.to_bits()
        })?;
        distinct("grid.gdot", &g.gdot.iter().map(|v| v.0).collect::<Vec<_>>(), |v| {
            v.to_bits()
        })?;
        distinct("seeds", &self.seeds.0, |v| *v)?;
        for n in &g.n {
            for phi in &g.phi {
                validate_n_phi(n.0 as usize, phi.0).map_err(|e| ("grid.n", e.to_string()))?;
            }
        }
        self.check_extra()?;
        let s = &self.shear;
        if s.equilibrate_strain.is_none() {
            let why = if s.start_strain.is_none() {
                Some("without start_strain it is the strain sheared from the random start")
            } else if self.model.0.contains(&Model::Cd) {
                Some("CD shears it at its first rate, after RD's start")
            } else if g.rates().iter().any(|&r| !self.rungs_above(r).is_empty()) {
                Some("it is sheared at every rate below the first rung of the ladder")
            } else {
                None
            };
            if let Some(why) = why {
                return Err(("shear.equilibrate_strain", format!("missing: {why}")));
            }
        }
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
            if let Some(t) = r.extend_to.filter(|t| t.0 < r.time_limit.0) {
                return Err((
                    "relax.extend_to",
                    format!(
                        "{} is shorter than relax.time_limit = {}: it is the last limit an unfinished relaxation is continued to",
                        defaults::show(t.0),
                        defaults::show(r.time_limit.0)
                    ),
                ));
            }
        }
        self.numerics.check_integrator(&self.model.0, self.relax.is_some())?;
        self.numerics.check_shear_integrator(&self.model.0)?;
        self.check_convergence()?;
        if let Some(t) = &self.targets {
            t.check(&super::values::Pilot {
                seeds: self.seeds.0.len(),
                strain: self.shear.strain.0,
                snapshot_every: self.shear.snapshot_every.0,
                relax: self.relax.is_some(),
                convergence: self.convergence.is_some(),
            })?;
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
        self.snapshots_in(self.shear.strain.0)
    }

    /// Snapshots in a steady shear of `strain`.
    pub fn snapshots_in(&self, strain: f64) -> u64 {
        (strain / self.shear.snapshot_every.0 + 1e-9).floor() as u64
    }

    /// The rungs a grid rate passes through: the ladder's rates above it.
    /// The strain discarded at every rate after the first (0 where the check found it
    /// unused and it was not given).
    pub fn equilibrate_strain(&self) -> f64 {
        self.shear.equilibrate_strain.map_or(0.0, |s| s.0)
    }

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

/// Errors naming the first value (in list order) that repeats an earlier one, found in
/// O(n log n): a list may hold 100 000 seeds.
fn distinct<T: fmt::Debug>(
    path: &'static str,
    v: &[T],
    key: impl Fn(&T) -> u64,
) -> std::result::Result<(), (&'static str, String)> {
    let mut order: Vec<(u64, usize)> = v.iter().enumerate().map(|(i, x)| (key(x), i)).collect();
    order.sort_unstable();
    let repeat = order.windows(2).filter(|w| w[0].0 == w[1].0).map(|w| w[1].1).min();
    match repeat {
        Some(i) => Err((path, format!("{:?} is listed twice", v[i]))),
        None => Ok(()),
    }
}
