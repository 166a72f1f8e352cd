//! Running one stage: the physics between a parent's payload and this stage's payload,
//! in segments that restart from the canonical state so that a checkpoint can be taken
//! at any segment boundary without changing a bit of the result.

use super::graph::{Stage, Work};
use super::payload::{self, Checkpoint, Payload, Sample, StateData};
use crate::engine::store::Store;
use crate::physics::State;
use crate::physics::contacts::contact_stats;
use crate::physics::dynamics::{Dynamics, Settings};
use crate::protocol::relax::{self, Next, RelaxSettings};
use crate::{Error, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How a stage is run (none of it changes the result).
pub struct Control<'a> {
    /// Wall time between checkpoints.
    pub checkpoint_every: Duration,
    /// Set when the run must stop (a signal): the stage returns [`Error::Interrupted`].
    pub stop: &'a AtomicBool,
    /// Called after each segment with the steps done so far and the total expected (for a
    /// relaxation, an estimate from the decay of p so far).
    pub progress: &'a (dyn Fn(u64, u64) + Sync),
}

/// Computes a stage from its parent's payload, resuming from its newest checkpoint.
///
/// Errors: the dynamics became unstable, the run was interrupted, or the store failed.
pub fn run(stage: &Stage, parent: Option<&Payload>, store: &Store, ctl: &Control) -> Result<Payload> {
    match &stage.work {
        Work::Init { n, phi } => Ok(Payload::Init {
            state: StateData::of(&State::random(*n, *phi, stage.key.seed())?),
        }),
        Work::Shear {
            model,
            gdot,
            dt,
            mass,
            steps,
            sample_steps,
            segment_steps,
            skin,
        } => {
            let parent = parent.expect("a shear stage has a parent");
            let plan = ShearPlan {
                settings: Settings {
                    model: *model,
                    gdot: *gdot,
                    dt: *dt,
                    mass: *mass,
                    skin: *skin,
                },
                steps: *steps,
                sample_steps: *sample_steps,
                segment_steps: *segment_steps,
            };
            shear(stage, &plan, parent_state(parent)?, store, ctl)
        }
        Work::Relax {
            settings,
            segment_steps,
            ..
        } => {
            let parent = parent.expect("a relax stage has a parent");
            relax_stage(stage, settings, *segment_steps, parent_state(parent)?, store, ctl)
        }
    }
}

fn parent_state(parent: &Payload) -> Result<&StateData> {
    parent
        .state()
        .ok_or_else(|| Error::Corrupt("the parent stage holds no state to continue from".into()))
}

/// Runs a relaxation in segments, checkpointing like a shear stage.
fn relax_stage(
    stage: &Stage,
    settings: &RelaxSettings,
    segment_steps: u64,
    start: &StateData,
    store: &Store,
    ctl: &Control,
) -> Result<Payload> {
    let mut at = match store.load_checkpoint(&stage.key) {
        Some((_, bytes)) => payload::decode::<relax::Progress>(&bytes)?,
        None => relax::start(&start.to_state()?, settings),
    };
    let mut last_checkpoint = Instant::now();
    loop {
        let before = at.clone();
        match relax::advance(at, segment_steps, settings, ctl.stop) {
            Ok(Next::Done(r)) => {
                (ctl.progress)(r.steps, r.steps);
                return Ok(Payload::Relax(r));
            }
            Ok(Next::Continue(next)) => at = *next,
            Err(e @ Error::Interrupted(_)) => {
                if before.done_steps > store.checkpoint_progress(&stage.key).unwrap_or(0) {
                    store.save_checkpoint(&stage.key, before.done_steps, &payload::encode(&before))?;
                }
                return Err(e);
            }
            Err(e) => return Err(e),
        }
        (ctl.progress)(at.done_steps, expected_relax_steps(&at, settings));
        if last_checkpoint.elapsed() >= ctl.checkpoint_every {
            store.save_checkpoint(&stage.key, at.done_steps, &payload::encode(&at))?;
            last_checkpoint = Instant::now();
        }
    }
}

/// Steps a relaxation will take if ln p keeps falling at its average rate so far.
fn expected_relax_steps(at: &relax::Progress, s: &RelaxSettings) -> u64 {
    let limit = (s.time_limit / s.dt) as u64;
    let (Some(first), Some(last)) = (at.curve.first(), at.curve.last()) else {
        return limit;
    };
    let fallen = (first.pressure / last.pressure).ln();
    let total = (first.pressure / s.floor).ln();
    if fallen > 0.0 && total > 0.0 {
        ((at.done_steps as f64 * total / fallen) as u64).clamp(at.done_steps, limit)
    } else {
        limit
    }
}

struct ShearPlan {
    settings: Settings,
    steps: u64,
    sample_steps: u64,
    segment_steps: u64,
}

fn shear(stage: &Stage, plan: &ShearPlan, start: &StateData, store: &Store, ctl: &Control) -> Result<Payload> {
    let mut at = match store.load_checkpoint(&stage.key) {
        Some((_, bytes)) => payload::decode::<Checkpoint>(&bytes)?,
        None => Checkpoint {
            done_steps: 0,
            state: start.clone(),
            samples: Vec::new(),
        },
    };
    let mut last_checkpoint = Instant::now();
    (ctl.progress)(at.done_steps, plan.steps);
    while at.done_steps < plan.steps {
        let len = plan.segment_steps.min(plan.steps - at.done_steps);
        at = match segment(&at, len, plan, ctl.stop) {
            Ok(next) => next,
            Err(e @ Error::Interrupted(_)) => {
                // Keep what the finished segments did: the state at the last boundary.
                if at.done_steps > store.checkpoint_progress(&stage.key).unwrap_or(0) {
                    store.save_checkpoint(&stage.key, at.done_steps, &payload::encode(&at))?;
                }
                return Err(e);
            }
            Err(e) => return Err(e),
        };
        (ctl.progress)(at.done_steps, plan.steps);
        if at.done_steps < plan.steps && last_checkpoint.elapsed() >= ctl.checkpoint_every {
            store.save_checkpoint(&stage.key, at.done_steps, &payload::encode(&at))?;
            last_checkpoint = Instant::now();
        }
    }
    Ok(Payload::Shear {
        state: at.state,
        steps: plan.steps,
        samples: at.samples,
    })
}

/// Runs `len` steps from a canonical state and returns the canonical state after them.
fn segment(at: &Checkpoint, len: u64, plan: &ShearPlan, stop: &AtomicBool) -> Result<Checkpoint> {
    let done_steps = at.done_steps;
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
                shear_stress: o.shear_stress,
                shear_stress_dis: o.shear_stress_dis,
                kinetic_energy: o.kinetic_energy,
                z,
            });
        }
    }
    Ok(Checkpoint {
        done_steps: done_steps + len,
        state: StateData::of(sim.state()),
        samples,
    })
}
