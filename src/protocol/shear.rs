//! Steady shear with sampling: the observables of the state at regular steps, and the
//! segment loop that restarts from the canonical state so that a checkpoint can be taken
//! at any segment boundary without changing a bit of the result.

use super::canonical::StateData;
use crate::analysis::blocking::{MeanError, blocked_mean};
use crate::physics::State;
use crate::physics::cd::CdObservables;
use crate::physics::contacts::contact_stats;
use crate::physics::dynamics::{Dynamics, Settings, from_rd};
use crate::physics::rkc::Rkc;
use crate::physics::rkc::adaptive::{Control, Memory};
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
    /// Steps of dt done (an RKC step counts the units of dt it spans).
    pub done_steps: u64,
    pub state: StateData,
    pub samples: Vec<Sample>,
    /// Force evaluations so far, stability estimates included (None: resumed from a
    /// checkpoint written before they were counted).
    pub force_evaluations: Option<u64>,
    /// What error-controlled RKC carries between segments (None for Heun).
    pub control: Option<Memory>,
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
            force_evaluations: Some(0),
            control: None,
        }
    }
}

impl Sample {
    /// The sample of `state` (at step `step` of its stage) with its observables `o`.
    fn of(step: u64, state: &State, o: &CdObservables) -> Sample {
        Sample::at(step, state.gamma_total, contact_stats(state).z, o)
    }

    /// The sample at step `step`, accumulated strain `strain` and contact number `z`.
    fn at(step: u64, strain: f64, z: f64, o: &CdObservables) -> Sample {
        Sample {
            step,
            strain,
            energy: o.energy,
            pressure: o.pressure,
            pressure_dis: o.pressure_dis,
            shear_stress: o.shear_stress,
            shear_stress_dis: o.shear_stress_dis,
            kinetic_energy: o.kinetic_energy,
            z,
        }
    }
}

/// Runs the next segment (at most `plan.segment_steps` steps) from a canonical state and
/// returns the canonical state after it.
///
/// Errors: unstable dynamics, or `stop` was set (then nothing of the segment is kept).
pub fn segment(at: &ShearProgress, plan: &ShearPlan, stop: &AtomicBool) -> Result<ShearProgress> {
    let len = plan.segment_steps.min(plan.steps.saturating_sub(at.done_steps));
    let mut sim = Dynamics::new(at.state.to_state()?, &plan.settings)?;
    let (samples, control) = match sim.controlled() {
        Some((run, control)) => (
            controlled(at, len, plan.sample_steps, run, control, stop)?,
            Some(run.memory()),
        ),
        None => (fixed(at, len, plan.sample_steps, &mut sim, stop)?, None),
    };
    Ok(ShearProgress {
        done_steps: at.done_steps + len,
        state: StateData::of(sim.state()),
        samples,
        force_evaluations: at.force_evaluations.map(|e| e + sim.force_evaluations()),
        control,
    })
}

/// `len` steps of dt from `at` by `sim` (one dt per step); the samples so far with
/// those taken on the way.
fn fixed(at: &ShearProgress, len: u64, every: u64, sim: &mut Dynamics, stop: &AtomicBool) -> Result<Vec<Sample>> {
    let mut samples = at.samples.clone();
    for k in at.done_steps..at.done_steps + len {
        stopped(stop, k)?;
        let record = k % every == 0;
        // The strain and contact number of the state the step starts from, which is what
        // `step(true)` reports the observables of.
        let (strain, z) = match record {
            true => (sim.state().gamma_total, contact_stats(sim.state()).z),
            false => (0.0, 0.0),
        };
        if let Some(o) = sim.step(record)? {
            samples.push(Sample::at(k, strain, z, &o));
        }
    }
    Ok(samples)
}

/// `len` units of dt from `at` by error-controlled RKC steps that land on every sample
/// (a multiple of `every`) and on the segment's end; the samples so far with those taken
/// on the way (the observables come from the force evaluation each step ends with).
fn controlled(
    at: &ShearProgress,
    len: u64,
    every: u64,
    run: &mut Rkc,
    control: Control,
    stop: &AtomicBool,
) -> Result<Vec<Sample>> {
    let mut samples = at.samples.clone();
    if let Some(m) = at.control {
        run.resume(m);
    }
    let (mut k, end) = (at.done_steps, at.done_steps + len);
    if let Some(o) = run.prime(k < end && k % every == 0)? {
        samples.push(Sample::of(k, run.state(), &from_rd(o)));
    }
    while k < end {
        stopped(stop, k)?;
        let next_sample = (k / every + 1) * every;
        let left = next_sample.min(end) - k;
        // The segment's end is sampled by the next segment, from its start.
        let taken = run.controlled_step(&control, left, |units| k + units < end && k + units == next_sample)?;
        k += taken.units;
        if let Some(o) = taken.observables {
            samples.push(Sample::of(k, run.state(), &from_rd(o)));
        }
    }
    Ok(samples)
}

/// Errors: `stop` was set (then nothing of the segment is kept).
fn stopped(stop: &AtomicBool, k: u64) -> Result<()> {
    if stop.load(Ordering::Relaxed) {
        return Err(Error::Interrupted(format!(
            "stopped at step {k}; the checkpoint keeps the last segment boundary, and the steps after it are done again on resume"
        )));
    }
    Ok(())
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
