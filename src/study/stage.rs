//! A stage of the study: its kind (with the version in its key), what it computes, and
//! its size.

use super::fits::FitSettings;
use super::point::{Method, PointId};
use super::spec::Model;
use crate::engine::key::{Key, KeyInput};
use crate::physics::dynamics::Integrator;
use crate::protocol::relax::RelaxSettings;

/// The kinds of stage, each with its own version: bump it when what the stage computes
/// changes, and every key below it changes with it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    Init,
    Equilibrate,
    Snapshot,
    Relax,
    /// The analysis of one point over its seeds.
    Analyze,
    /// The fits across the points of a study.
    Fit,
}

/// "init 1, equilibrate 1, snapshot 1, relax 6, analyze 12, fit 7": what this version
/// computes (`--version`, summary.json), so a paper can name the stages behind its numbers.
pub fn stage_versions() -> String {
    let v: Vec<String> = Kind::ALL
        .iter()
        .map(|k| format!("{} {}", k.name(), k.version()))
        .collect();
    v.join(", ")
}

impl Kind {
    pub const ALL: [Kind; 6] = [
        Kind::Init,
        Kind::Equilibrate,
        Kind::Snapshot,
        Kind::Relax,
        Kind::Analyze,
        Kind::Fit,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Kind::Init => "init",
            Kind::Equilibrate => "equilibrate",
            Kind::Snapshot => "snapshot",
            Kind::Relax => "relax",
            Kind::Analyze => "analyze",
            Kind::Fit => "fit",
        }
    }

    pub fn version(self) -> u32 {
        match self {
            // 2: the relaxation record gained its list-build count and an optional z_1.
            // 3: jammed by a physical test (plateaus and a rigid core), not by the clock;
            // unfinished at the time limit otherwise. 4: jammed means a stable minimum (force
            // balance within the network, a positive Hessian), measured at that minimum.
            // 5: the curve keeps the highest p between two of its points when p rose there.
            // 6: the time limit is checked at segment ends and the looks do not depend on
            // it, so that an unfinished relaxation extended by a relax stage with a longer
            // limit (its child) ends as one run with that limit from the start.
            Kind::Relax => 6,
            // 2: unfinished relaxations counted apart. 3: tau_1 fitted after the last
            // collision in the window. 4: shear means with p_el and p_dis (eta_p from the
            // total pressure, as eta from the total stress). 5: relaxation summaries carry
            // their force evaluations. 6: the seeds' steady shears carry theirs. 7: tau_1
            // fitted over the contiguous falling stretch at the window's end, refused when
            // not exponential; refused fits enter no statistic. 8: delta z_1 from the finite-N
            // bound 4 - 4/N'; jackknife over groups of snapshots closer than the steady
            // shear's decorrelation strain; lag-1 correlations of tau_1 and z_1. 9: the
            // Kaplan-Meier restricted mean of tau_1 with the unfinished ones censored.
            // 10: unfinished relaxations that are not decaying are `stuck`, in no mean.
            // 11: tau_1 fitted past the spikes of passing collisions when the decay before
            // and after each is one exponential. 12: an unfinished relaxation that measured
            // the window is fitted there (`fitted_unfinished`) and enters the means; the
            // partial tau_1 of the rest is an estimate (`tau_partial`), no Kaplan-Meier
            // mean (it took the partial values for bounds); extended relaxations counted.
            // 13: a fit over a stretch cut by a collision or a rise needs p to fall by a
            // decade within it, else `too_short`.
            Kind::Analyze => 13,
            // 2: the fits of the points' means take delta z_1 and tau_1 over one subset;
            // tau against phi_J - phi over rate-independent points (and a window); CD over
            // RD at equal delta z_1. 3: f_tau fitted over all relaxations with a rigid core.
            // 4: `entered` lists only the densities fitted (a tau_a with an error).
            // 5: the finite-N delta z_1; f_tau per density; phi_J also fitted free.
            // 6: the fits over single relaxations (beta/u_z, f_tau, CD over RD) take their
            // errors from the jackknife over independent groups (seeds or decorrelated
            // blocks), and s[tau_1 / f_tau] is grouped as the other spreads.
            // 7: beta/u_z also over the paper's delta z_1 = 4 - z_1 (`paper`).
            Kind::Fit => 7,
            _ => 1,
        }
    }
}

/// What a stage computes.
#[derive(Clone, Debug, PartialEq)]
pub enum Work {
    /// Uniformly random positions, seeded from the stage key.
    Init { n: usize, phi: f64 },
    /// Shear the parent's state at `gdot` for `steps` steps, sampling every `sample_steps`.
    Shear {
        model: Model,
        gdot: f64,
        dt: f64,
        /// Disk mass (CD; 0 for RD).
        mass: f64,
        steps: u64,
        sample_steps: u64,
        segment_steps: u64,
        skin: f64,
        /// Heun at dt, or error-controlled RKC in steps of whole dt (RD).
        integrator: Integrator,
    },
    /// Relax the parent's state at gdot = 0 (the length is not known in advance); or, when
    /// `extends` holds the time limit of the parent relaxation, continue that relaxation
    /// from its limit to this one's if it ended there unfinished (its record otherwise).
    Relax {
        model: Model,
        settings: RelaxSettings,
        segment_steps: u64,
        extends: Option<f64>,
    },
    /// Analyse one point from its parents: for each seed in turn, its snapshot stages and
    /// then (with relaxations) its relax stages.
    Analyze {
        id: PointId,
        method: Method,
        seeds: Vec<u64>,
        snapshots: usize,
        relaxations: bool,
    },
    /// Fit across the points, the parents (analyze stages) in grid order.
    Fit(FitSettings),
}

/// What the label of a relax stage that extends another says (plans tell them apart by it
/// in the manifests of other studies).
pub const EXTENDED: &str = " extended to";

/// A guess of a relaxation's length in tau_0 for plans, before any has finished
/// (200 000 steps at dt = 0.2).
pub const RELAX_TIME_GUESS: f64 = 40_000.0;

#[derive(Clone, Debug)]
pub struct Stage {
    pub kind: Kind,
    pub key: Key,
    pub input: KeyInput,
    pub work: Work,
    /// Particles in the stage's system.
    pub n: usize,
    /// A human-readable name for logs, e.g. "snapshot 3/8 rd n=256 phi=0.83 gdot=1e-4 seed=0".
    pub label: String,
    /// A stage that may fail without failing the study: a convergence run at a time step
    /// that turns out unstable is a result ("unstable at dt = 0.4"), not an error.
    pub optional: bool,
}

impl Stage {
    pub fn parent(&self) -> Option<Key> {
        self.input.parents().first().copied()
    }

    /// Steps this stage integrates (0 for init; for a relaxation, which stops when p has
    /// decayed, a guess: [`RELAX_TIME_GUESS`] within the time limit).
    pub fn steps(&self) -> u64 {
        self.steps_if_relaxing_for(RELAX_TIME_GUESS)
    }

    /// As [`Stage::steps`], with a relaxation's length guessed as `time` (tau_0): the
    /// same time is more steps at a smaller dt.
    pub fn steps_if_relaxing_for(&self, time: f64) -> u64 {
        match self.work {
            Work::Init { .. } | Work::Analyze { .. } | Work::Fit { .. } => 0,
            Work::Shear { steps, .. } => steps,
            Work::Relax { settings, extends, .. } => {
                ((time.min(settings.time_limit) - extends.unwrap_or(0.0)).max(0.0) / settings.dt) as u64
            }
        }
    }

    /// The relaxation this stage extends past its time limit (its parent), if it does.
    pub fn extends(&self) -> Option<Key> {
        match self.work {
            Work::Relax { extends: Some(_), .. } => self.parent(),
            _ => None,
        }
    }

    /// The time step of a simulation stage (None for init and analyses).
    pub fn dt(&self) -> Option<f64> {
        match self.work {
            Work::Shear { dt, .. } => Some(dt),
            Work::Relax { settings, .. } => Some(settings.dt),
            _ => None,
        }
    }

    /// Whether [`Stage::steps`] is known in advance (not a guess).
    pub fn steps_known(&self) -> bool {
        !matches!(self.work, Work::Relax { .. })
    }

    /// Work in particle-steps (a guess for a relaxation).
    pub fn particle_steps(&self) -> u64 {
        self.steps() * self.n as u64
    }
}
