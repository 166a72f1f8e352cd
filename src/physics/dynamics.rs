//! Either model behind one interface, for the commands and the pipeline: a run of RD or
//! CD with the same step, observe and bookkeeping calls.

use super::Model;
use super::State;
use super::cd::{Cd, CdObservables, CdParams};
use super::rd::{Rd, RdParams};
use crate::Result;

/// What both models share in their parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    pub model: Model,
    pub gdot: f64,
    pub dt: f64,
    /// Disk mass (CD only).
    pub mass: f64,
    pub skin: f64,
    /// Compensated position updates (RD only; see [`RdParams::compensated`]).
    pub compensated: bool,
}

/// A run of either model.
pub enum Dynamics {
    Rd(Rd),
    Cd(Cd),
}

/// RD's observables in CD's record: no dissipative stress or pressure (RD's drag acts
/// against the background, not between disks), no kinetic energy.
fn from_rd(o: super::Observables) -> CdObservables {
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
                    ..Default::default()
                },
            )?),
        })
    }

    /// One Heun step; with `record`, the observables of the state at its start (RD's
    /// dissipative stress and kinetic energy are zero).
    pub fn step(&mut self, record: bool) -> Result<Option<CdObservables>> {
        match self {
            Dynamics::Rd(r) => Ok(r.step(record)?.map(from_rd)),
            Dynamics::Cd(c) => c.step(record),
        }
    }

    pub fn observe(&mut self) -> Result<CdObservables> {
        match self {
            Dynamics::Rd(r) => r.observe().map(from_rd),
            Dynamics::Cd(c) => c.observe(),
        }
    }

    pub fn state(&self) -> &State {
        match self {
            Dynamics::Rd(r) => r.state(),
            Dynamics::Cd(c) => c.state(),
        }
    }

    pub fn into_state(self) -> State {
        match self {
            Dynamics::Rd(r) => r.into_state(),
            Dynamics::Cd(c) => c.into_state(),
        }
    }

    pub fn steps(&self) -> u64 {
        match self {
            Dynamics::Rd(r) => r.steps(),
            Dynamics::Cd(c) => c.steps(),
        }
    }

    pub fn list_builds(&self) -> u64 {
        match self {
            Dynamics::Rd(r) => r.list_builds(),
            Dynamics::Cd(c) => c.list_builds(),
        }
    }

    pub fn max_stable_dt(&self) -> f64 {
        match self {
            Dynamics::Rd(r) => r.max_stable_dt(),
            Dynamics::Cd(c) => c.max_stable_dt(),
        }
    }

    /// The largest distance a particle moved in the last step.
    pub fn last_step_displacement(&self) -> f64 {
        match self {
            Dynamics::Rd(r) => r.last_step_displacement(),
            Dynamics::Cd(c) => c.last_step_displacement(),
        }
    }

    pub fn build_seconds(&self) -> f64 {
        match self {
            Dynamics::Rd(r) => r.build_seconds(),
            Dynamics::Cd(c) => c.build_seconds(),
        }
    }

    pub fn neighbors_per_particle(&self) -> f64 {
        match self {
            Dynamics::Rd(r) => r.neighbors_per_particle(),
            Dynamics::Cd(c) => c.neighbors_per_particle(),
        }
    }
}
