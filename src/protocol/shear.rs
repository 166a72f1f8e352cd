//! Steady shear with sampling: the observables of the state at regular steps, and the
//! segment loop that restarts from the canonical state so that a checkpoint can be taken
//! at any segment boundary without changing a bit of the result.

use super::canonical::StateData;
use crate::analysis::blocking::{MeanError, blocked_mean};
use crate::physics::contacts::contact_stats;
use crate::physics::dynamics::{Dynamics, Settings};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};

/// Observables of the state at the start of step `step` of a stage.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub step: u64,
    /// Accumulated strain gamma_total.
    pub strain: f64,
    pub energy: f64,
    /// p_el + p_dis.
    pub pressure: f64,
    /// The dissipative part of the pressure (CD; 0 for RD).
    pub pressure_dis: f64,
    /// sigma_el + sigma_dis.
    pub shear_stress: f64,
    /// The dissipative part of the shear stress (CD; 0 for RD).
    pub shear_stress_dis: f64,
    /// (m/2) sum |u|^2 (CD; 0 for RD).
    pub kinetic_energy: f64,
    /// Contact number 2 N_c / N (all particles).
    pub z: f64,
}

/// A steady shear part-way: what the next segment needs, and nothing else (also its
/// checkpoint).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShearProgress {
    pub done_steps: u64,
    pub state: StateData,
    pub samples: Vec<Sample>,
}

/// A steady shear: the dynamics, its length and how often it is sampled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShearPlan {
    pub settings: Settings,
    pub steps: u64,
    pub sample_steps: u64,
    pub segment_steps: u64,
}

impl ShearProgress {
    /// A shear about to start from `state`.
    pub fn start(state: StateData) -> ShearProgress {
        ShearProgress {
            done_steps: 0,
            state,
            samples: Vec::new(),
        }
    }
}

/// Runs the next segment (at most `plan.segment_steps` steps) from a canonical state and
/// returns the canonical state after it.
///
/// Errors: unstable dynamics, or `stop` was set (then nothing of the segment is kept).
pub fn segment(at: &ShearProgress, plan: &ShearPlan, stop: &AtomicBool) -> Result<ShearProgress> {
    let done_steps = at.done_steps;
    let len = plan.segment_steps.min(plan.steps.saturating_sub(done_steps));
    let mut samples = at.samples.clone();
    let mut sim = Dynamics::new(at.state.to_state()?, &plan.settings)?;
    for k in done_steps..done_steps + len {
        if stop.load(Ordering::Relaxed) {
            return Err(Error::Interrupted(format!("stopped at step {k}")));
        }
        let record = k % plan.sample_steps == 0;
        // The contact number of the state the step starts from, which is what
        // `step(true)` reports the observables of.
        let z = if record { contact_stats(sim.state()).z } else { 0.0 };
        let strain = sim.state().gamma_total;
        if let Some(o) = sim.step(record)? {
            samples.push(Sample {
                step: k,
                strain,
                energy: o.energy,
                pressure: o.pressure,
                pressure_dis: o.pressure_dis,
                shear_stress: o.shear_stress,
                shear_stress_dis: o.shear_stress_dis,
                kinetic_energy: o.kinetic_energy,
                z,
            });
        }
    }
    Ok(ShearProgress {
        done_steps: done_steps + len,
        state: StateData::of(sim.state()),
        samples,
    })
}

/// Steady-shear averages of one run, each with its blocking error.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShearMeans {
    /// Total energy E (not per particle).
    pub energy: MeanError,
    /// p_el + p_dis (eta_p = p / gdot, as eta = sigma / gdot, from the total).
    pub pressure: MeanError,
    pub pressure_dis: MeanError,
    pub shear_stress: MeanError,
    pub shear_stress_el: MeanError,
    pub shear_stress_dis: MeanError,
    pub kinetic_energy: MeanError,
    pub z: MeanError,
    /// Strain sheared over the samples.
    pub strain: f64,
    pub samples: usize,
}

impl ShearMeans {
    /// The averages of a run's samples, taken over `strain`.
    pub fn of(samples: &[Sample], strain: f64) -> ShearMeans {
        let series = |f: fn(&Sample) -> f64| blocked_mean(&samples.iter().map(f).collect::<Vec<_>>());
        ShearMeans {
            energy: series(|s| s.energy),
            pressure: series(|s| s.pressure),
            pressure_dis: series(|s| s.pressure_dis),
            shear_stress: series(|s| s.shear_stress),
            shear_stress_el: series(|s| s.shear_stress - s.shear_stress_dis),
            shear_stress_dis: series(|s| s.shear_stress_dis),
            kinetic_energy: series(|s| s.kinetic_energy),
            z: series(|s| s.z),
            strain,
            samples: samples.len(),
        }
    }
}
