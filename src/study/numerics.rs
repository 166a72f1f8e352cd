//! The pipeline's `numerics:` section: how the dynamics is discretised and stored.

use super::values::{MaxStep, RelaxTolerance, SegmentSteps, ShearTolerance, Skin};
use crate::physics::dynamics::Integrator;
use crate::protocol::defaults::{MAX_STEP, SEGMENT_STEPS, SHEAR_TOLERANCE, SKIN};
use serde::Deserialize;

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
    /// How relaxations (RD and CD) update positions: `compensated` (the default) carries each
    /// update's rounding error into the next, so that steps below the spacing of doubles
    /// near the floor still move the disks; `plain` is the update of jampipe 0.1 before
    /// it (and keeps its stored relaxations' keys). Part of the relax stages' keys.
    #[serde(default)]
    pub positions: Positions,
    /// How relaxations are stepped: `heun` (the default and the paper's protocol) or
    /// `rkc` (RD only: damped Runge-Kutta-Chebyshev steps up to `max_step`, see
    /// `physics::rkc`). Part of the relax keys when rkc.
    #[serde(default)]
    pub integrator: IntegratorName,
    /// Longest RKC step of a relaxation in tau_0 (integrator rkc only).
    pub max_step: Option<MaxStep>,
    /// RKC relaxations stepped by error control: the largest local error of a disk in a
    /// step as a fraction of the step's largest displacement (integrator rkc only;
    /// without it, the time schedule). Part of the relax keys.
    pub relax_tolerance: Option<RelaxTolerance>,
    /// How shear stages (equilibrate, snapshots) are stepped: `heun` (the default, the
    /// paper's protocol) or `rkc` (RD only: RKC steps whose length follows the local
    /// error, see `physics::rkc::adaptive`). Part of the shear keys when rkc.
    #[serde(default)]
    pub shear_integrator: IntegratorName,
    /// The largest local error of a disk in a shear step, as a fraction of the RMS overlap
    /// of the contacts (shear_integrator rkc).
    pub shear_tolerance: Option<ShearTolerance>,
    /// Longest RKC shear step in tau_0 (shear_integrator rkc; default: no bound but the
    /// stage count's and the samples').
    pub shear_max_step: Option<MaxStep>,
}

/// The integrators a pipeline names (see [`Numerics::integrator`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorName {
    #[default]
    Heun,
    Rkc,
}

impl Numerics {
    /// The relaxations' integrator.
    pub fn relax_integrator(&self) -> Integrator {
        match self.integrator {
            IntegratorName::Heun => Integrator::Heun,
            IntegratorName::Rkc => match self.relax_tolerance {
                Some(t) => Integrator::RkcRelative {
                    tolerance: t.0,
                    max_step: self.max_step.map_or(f64::INFINITY, |m| m.0),
                },
                None => Integrator::Rkc {
                    max_step: self.max_step.map_or(MAX_STEP.default, |m| m.0),
                },
            },
        }
    }
}

impl Numerics {
    /// The shear stages' integrator.
    pub fn shear_integrator(&self) -> Integrator {
        match self.shear_integrator {
            IntegratorName::Heun => Integrator::Heun,
            IntegratorName::Rkc => Integrator::RkcControlled {
                tolerance: self.shear_tolerance.map_or(SHEAR_TOLERANCE.default, |t| t.0),
                max_step: self.shear_max_step.map_or(f64::INFINITY, |m| m.0),
            },
        }
    }
}

/// Position updates of relaxations (see [`Numerics::positions`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Positions {
    #[default]
    Compensated,
    Plain,
}

impl Default for Numerics {
    fn default() -> Self {
        Numerics {
            skin: default_skin(),
            segment_steps: default_segment(),
            positions: Positions::default(),
            integrator: IntegratorName::default(),
            max_step: None,
            relax_tolerance: None,
            shear_integrator: IntegratorName::default(),
            shear_tolerance: None,
            shear_max_step: None,
        }
    }
}

fn default_skin() -> Skin {
    Skin(SKIN.default)
}
fn default_segment() -> SegmentSteps {
    SegmentSteps(SEGMENT_STEPS.default)
}

/// The numerics' checks against the rest of the pipeline (called by its `check`): the
/// pipeline's models and whether it has relaxations.
impl Numerics {
    /// RKC relaxes RD only, on compensated positions, and only where there are relaxations.
    pub(super) fn check_integrator(
        &self,
        models: &[crate::physics::Model],
        relaxes: bool,
    ) -> std::result::Result<(), (&'static str, String)> {
        let n = self;
        if n.integrator == IntegratorName::Heun {
            return match (n.max_step, n.relax_tolerance) {
                (Some(_), _) => Err(("numerics.max_step", "is used only by integrator: rkc".into())),
                (_, Some(_)) => Err(("numerics.relax_tolerance", "is used only by integrator: rkc".into())),
                _ => Ok(()),
            };
        }
        if !relaxes {
            return Err((
                "numerics.integrator",
                "rkc steps relaxations, and this study has no relax section".into(),
            ));
        }
        if let Some(why) = models.iter().find_map(|&m| n.relax_integrator().refusal(m)) {
            return Err(("numerics.integrator", why));
        }
        if n.positions == Positions::Plain {
            return Err((
                "numerics.integrator",
                "rkc keeps compensated positions (its stages are displacements on them): drop positions: plain".into(),
            ));
        }
        Ok(())
    }

    /// Shear by RKC is RD's; its tolerance and step bound go with it.
    pub(super) fn check_shear_integrator(
        &self,
        models: &[crate::physics::Model],
    ) -> std::result::Result<(), (&'static str, String)> {
        let n = self;
        if n.shear_integrator == IntegratorName::Heun {
            return match (n.shear_tolerance, n.shear_max_step) {
                (Some(_), _) => Err((
                    "numerics.shear_tolerance",
                    "is used only by shear_integrator: rkc".into(),
                )),
                (_, Some(_)) => Err((
                    "numerics.shear_max_step",
                    "is used only by shear_integrator: rkc".into(),
                )),
                _ => Ok(()),
            };
        }
        if models.contains(&crate::physics::Model::Cd) {
            return Err((
                "numerics.shear_integrator",
                "rkc shears RD only: CD's inertia gives its linearised dynamics complex eigenvalues, outside RKC's real stability interval; a study with model cd (alone or beside rd) shears by heun".into(),
            ));
        }
        Ok(())
    }
}
