//! Either model behind one interface, for the commands and the pipeline: a run of RD or
//! CD with the same step, observe and bookkeeping calls.

use super::Model;
use super::State;
use super::cd::{Cd, CdObservables, CdParams};
use super::rd::{Rd, RdParams};
use super::rkc::Rkc;
use super::rkc::adaptive::{Control, Norm};
use crate::{Result, input_err};

/// How the equations of motion are stepped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Integrator {
    /// Heun's method at the fixed step dt (the paper's protocol; every model and rate).
    Heun,
    /// Damped second-order Runge-Kutta-Chebyshev (`physics::rkc`) with steps of a whole
    /// number of dt up to `max_step` tau_0: RD only (relaxations in pipelines, and shear
    /// or relaxation in `jampipe simulate`).
    Rkc { max_step: f64 },
    /// Damped RKC2 with steps set by the local error (`physics::rkc::adaptive`): the RMS
    /// position error per step `tolerance` (d_s), steps of whole dt up to `max_step`
    /// (infinite: no bound but the stage count's). RD only (shear stages and `simulate`).
    RkcControlled { tolerance: f64, max_step: f64 },
    /// Damped RKC2 relaxations with steps set by the local error against the step's own
    /// displacement (`physics::rkc::control::Norm::Step`): the largest disk error per
    /// step at most `tolerance` times the step's largest displacement, steps of whole dt
    /// up to `max_step` (infinite: no bound but the stage count's). RD relaxations only.
    RkcRelative { tolerance: f64, max_step: f64 },
}

impl Integrator {
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Heun => "heun",
            Integrator::Rkc { .. } | Integrator::RkcControlled { .. } | Integrator::RkcRelative { .. } => "rkc",
        }
    }

    /// Why this integrator cannot step `model` (None: it can).
    pub fn refusal(self, model: Model) -> Option<String> {
        let (max_step, bounded) = match self {
            Integrator::Heun => return None,
            Integrator::Rkc { max_step } => (max_step, true),
            Integrator::RkcControlled { tolerance, max_step } | Integrator::RkcRelative { tolerance, max_step } => {
                if !(tolerance.is_finite() && tolerance > 0.0) {
                    return Some(format!(
                        "tolerance = {tolerance}: the RKC error tolerance must be a positive fraction"
                    ));
                }
                (max_step, false)
            }
        };
        if model == Model::Cd {
            return Some(CD_REFUSAL.into());
        }
        if !(max_step > 0.0 && (max_step.is_finite() || !bounded)) {
            return Some(format!(
                "max_step = {max_step}: the RKC step bound must be a positive number of tau_0"
            ));
        }
        None
    }
}

/// Why CD is not stepped by RKC.
pub const CD_REFUSAL: &str = "integrator rkc is for RD: CD's inertia gives its linearised dynamics complex eigenvalues, outside RKC's real stability interval; use integrator heun for CD";

/// What both models share in their parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    pub model: Model,
    pub gdot: f64,
    pub dt: f64,
    /// Disk mass (CD only).
    pub mass: f64,
    pub skin: f64,
    /// Compensated positions (see [`RdParams::compensated`], `CdParams::compensated`; RKC
    /// relaxations always compensate).
    pub compensated: bool,
    pub integrator: Integrator,
}

/// A run of either model.
pub enum Dynamics {
    Rd(Rd),
    Cd(Cd),
    /// RD by RKC, whose steps are `units` of `dt`; with `control`, their length follows
    /// the local error (driven by [`Dynamics::controlled`]).
    Rkc {
        run: Box<Rkc>,
        dt: f64,
        control: Option<Control>,
    },
}

/// RD's observables in CD's record: no dissipative stress or pressure (RD's drag acts
/// against the background, not between disks), no kinetic energy.
pub fn from_rd(o: super::Observables) -> CdObservables {
    CdObservables {
        energy: o.energy,
        pressure: o.pressure,
        pressure_el: o.pressure,
        shear_stress: o.shear_stress,
        shear_stress_el: o.shear_stress,
        ..Default::default()
    }
}

impl Dynamics {
    /// Errors: invalid parameters.
    pub fn new(state: State, s: &Settings) -> Result<Dynamics> {
        if let Some(why) = s.integrator.refusal(s.model) {
            return Err(input_err!("{why}"));
        }
        match s.integrator {
            Integrator::Rkc { .. } => {
                super::limits::DT.check("dt", s.dt)?;
                return Ok(Dynamics::Rkc {
                    run: Box::new(Rkc::new(state, s.skin, s.gdot)?),
                    dt: s.dt,
                    control: None,
                });
            }
            Integrator::RkcControlled { tolerance, max_step } | Integrator::RkcRelative { tolerance, max_step } => {
                super::limits::DT.check("dt", s.dt)?;
                let norm = match s.integrator {
                    Integrator::RkcRelative { .. } => Norm::Step,
                    _ => Norm::Overlap,
                };
                return Ok(Dynamics::Rkc {
                    run: Box::new(Rkc::with_positions(state, s.skin, s.gdot, s.compensated)?),
                    dt: s.dt,
                    control: Some(Control {
                        tolerance,
                        dt: s.dt,
                        max_step,
                        norm,
                    }),
                });
            }
            Integrator::Heun => {}
        }
        Ok(match s.model {
            Model::Rd => Dynamics::Rd(Rd::new(
                state,
                RdParams {
                    gdot: s.gdot,
                    dt: s.dt,
                    skin: s.skin,
                    compensated: s.compensated,
                    ..Default::default()
                },
            )?),
            Model::Cd => Dynamics::Cd(Cd::new(
                state,
                CdParams {
                    gdot: s.gdot,
                    dt: s.dt,
                    mass: s.mass,
                    skin: s.skin,
                    compensated: s.compensated,
                    ..Default::default()
                },
            )?),
        })
    }

    /// One Heun step; with `record`, the observables of the state at its start (RD's
    /// dissipative stress and kinetic energy are zero).
    pub fn step(&mut self, record: bool) -> Result<Option<CdObservables>> {
        self.step_units(1, record)
    }

    /// One step of `units` times dt: Heun takes one unit per step, RKC any number.
    pub fn step_units(&mut self, units: u64, record: bool) -> Result<Option<CdObservables>> {
        match self {
            Dynamics::Rd(r) => {
                debug_assert_eq!(units, 1, "Heun steps one dt");
                Ok(r.step(record)?.map(from_rd))
            }
            Dynamics::Cd(c) => {
                debug_assert_eq!(units, 1, "Heun steps one dt");
                c.step(record)
            }
            Dynamics::Rkc { run, dt, .. } => Ok(run.step(units as f64 * *dt, record)?.map(from_rd)),
        }
    }

    /// The run and its control when its steps follow the local error (None otherwise).
    pub fn controlled(&mut self) -> Option<(&mut Rkc, Control)> {
        match self {
            Dynamics::Rkc {
                run, control: Some(c), ..
            } => Some((&mut **run, *c)),
            _ => None,
        }
    }

    /// Stages of the last RKC step (None for Heun).
    pub fn rkc_stages(&self) -> Option<usize> {
        match self {
            Dynamics::Rkc { run, .. } => Some(run.last_stages()),
            _ => None,
        }
    }

    /// Whether a step may span several dt (RKC).
    pub fn steps_freely(&self) -> bool {
        matches!(self, Dynamics::Rkc { .. })
    }

    pub fn observe(&mut self) -> Result<CdObservables> {
        match self {
            Dynamics::Rd(r) => r.observe().map(from_rd),
            Dynamics::Cd(c) => c.observe(),
            Dynamics::Rkc { run, .. } => run.observe().map(from_rd),
        }
    }

    /// Force evaluations so far (stability estimates included).
    pub fn force_evaluations(&self) -> u64 {
        self.core().force_evaluations()
    }

    fn core(&self) -> &super::integrator::Core {
        match self {
            Dynamics::Rd(r) => r,
            Dynamics::Cd(c) => c,
            Dynamics::Rkc { run, .. } => run,
        }
    }

    pub fn state(&self) -> &State {
        self.core().state()
    }

    pub fn into_state(self) -> State {
        match self {
            Dynamics::Rd(r) => r.into_state(),
            Dynamics::Cd(c) => c.into_state(),
            Dynamics::Rkc { run, .. } => (*run).into_state(),
        }
    }

    pub fn steps(&self) -> u64 {
        self.core().steps()
    }

    pub fn list_builds(&self) -> u64 {
        self.core().list_builds()
    }

    pub fn max_stable_dt(&self) -> f64 {
        self.core().max_stable_dt()
    }

    /// The largest distance a particle moved in the last step.
    pub fn last_step_displacement(&self) -> f64 {
        self.core().last_step_displacement()
    }

    pub fn build_seconds(&self) -> f64 {
        self.core().build_seconds()
    }

    pub fn neighbors_per_particle(&self) -> f64 {
        self.core().neighbors_per_particle()
    }
}
