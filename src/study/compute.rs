//! How each stage kind of the study is computed: the engine's [`Task`] for a [`Stage`],
//! between the parent's payload bytes and this stage's, through the protocol's segment
//! loops (which restart from the canonical state, so a checkpoint at any segment boundary
//! changes no bit of the result).

use super::analyze::{self, PointPlan};
use super::graph::{RELAX_TIME_GUESS, Stage, Work};
use super::payload::{self, Payload};
use crate::engine::key::{Key, KeyInput};
use crate::engine::task::{Advance, Parents, Progress, Task};
use crate::physics::State;
use crate::physics::dynamics::Settings;
use crate::protocol::canonical::StateData;
use crate::protocol::relax::{self, Next, RelaxSettings};
use crate::protocol::shear::{self, ShearPlan, ShearProgress};
use crate::{Error, Result};
use std::sync::atomic::AtomicBool;

impl Task for Stage {
    fn input(&self) -> &KeyInput {
        &self.input
    }

    fn key(&self) -> Key {
        self.key
    }

    fn label(&self) -> &str {
        &self.label
    }

    fn size(&self) -> u64 {
        self.n as u64
    }

    fn planned_steps(&self) -> (u64, bool) {
        (self.steps(), self.steps_known())
    }

    fn optional(&self) -> bool {
        self.optional
    }

    fn check(&self, bytes: &[u8]) -> Result<()> {
        payload::decode_payload(bytes).map(|_| ())
    }

    fn begin(&self, parents: &Parents, checkpoint: Option<&[u8]>) -> Result<Box<dyn Progress + '_>> {
        Ok(match &self.work {
            Work::Init { n, phi } => {
                let state = StateData::of(&State::random(*n, *phi, self.key.seed())?);
                Box::new(Computed(Some(payload::encode(&Payload::Init { state }))))
            }
            Work::Analyze {
                id,
                method,
                seeds,
                snapshots,
                relaxations,
            } => {
                let plan = PointPlan {
                    id: *id,
                    method,
                    seeds,
                    snapshots: *snapshots,
                    relaxations: *relaxations,
                };
                // One parent decoded at a time: an analysis of hundreds of snapshots keeps
                // their summaries, not their states.
                let point = analyze::point_from(&plan, parents.len(), decoded(parents))?;
                Box::new(Computed(Some(payload::encode(&Payload::Point(Box::new(point))))))
            }
            Work::Fit(settings) => {
                let fits = analyze::fits_from(settings, decoded(parents).collect::<Result<_>>()?)?;
                Box::new(Computed(Some(payload::encode(&Payload::Fits(Box::new(fits))))))
            }
            Work::Shear {
                model,
                gdot,
                dt,
                mass,
                steps,
                sample_steps,
                segment_steps,
                skin,
                integrator,
            } => {
                let plan = ShearPlan {
                    settings: Settings {
                        model: *model,
                        gdot: *gdot,
                        dt: *dt,
                        mass: *mass,
                        skin: *skin,
                        compensated: false,
                        integrator: *integrator,
                    },
                    steps: *steps,
                    sample_steps: *sample_steps,
                    segment_steps: *segment_steps,
                };
                let at = match checkpoint {
                    Some(bytes) => payload::decode_shear_checkpoint(bytes)?,
                    None => ShearProgress::start(parent_state(parents)?),
                };
                Box::new(ShearRun { plan, at })
            }
            Work::Relax {
                settings,
                segment_steps,
                ..
            } => {
                let start = match relax_start(parents, settings)? {
                    Ok(at) => at,
                    // The relaxation this one extends ended before its limit: it is this
                    // one too (its bytes, which a run with this limit would give).
                    Err(finished) => return Ok(Box::new(Computed(Some(finished)))),
                };
                // Where this stage takes over: 0, or the step its parent stopped at.
                let from_steps = start.done_steps;
                let at = match checkpoint {
                    Some(bytes) => payload::decode_relax_checkpoint(bytes)?,
                    None => start,
                };
                Box::new(RelaxRun {
                    settings: *settings,
                    segment_steps: *segment_steps,
                    from_steps,
                    at: Some(at),
                })
            }
        })
    }
}

/// The state a child starts from: its one parent's.
fn parent_state(parents: &Parents) -> Result<StateData> {
    payload::decode_payload(&only_parent(parents)?)?
        .into_state()
        .ok_or_else(no_state)
}

/// The payload of a stage's one parent.
///
/// Errors: not exactly one parent, or it left the store.
fn only_parent<'a>(parents: &'a Parents) -> Result<std::borrow::Cow<'a, [u8]>> {
    if parents.len() != 1 {
        return Err(Error::Corrupt(format!(
            "a stage needs one parent, given {}",
            parents.len()
        )));
    }
    parents.get(0)
}

fn no_state() -> Error {
    Error::Corrupt("the parent stage holds no state to continue from".into())
}

/// Where a relax stage starts: from its parent's state (a snapshot), or, extending a
/// relaxation with a shorter limit, from that relaxation's progress at its limit; Err
/// with the parent's payload when the relaxation it extends has ended before its limit.
fn relax_start(parents: &Parents, s: &RelaxSettings) -> Result<std::result::Result<relax::Progress, Vec<u8>>> {
    let bytes = only_parent(parents)?;
    match payload::decode_payload(&bytes)? {
        Payload::Unfinished { resume, .. } => Ok(Ok(*resume)),
        Payload::Relax(_) => Ok(Err(bytes.to_vec())),
        other => {
            let state = other.into_state().ok_or_else(no_state)?;
            Ok(Ok(relax::start(&state.to_state()?, s)))
        }
    }
}

/// The parents' payloads, each read and decoded when the iterator reaches it.
fn decoded<'a>(parents: &'a Parents) -> impl Iterator<Item = Result<Payload>> + 'a {
    (0..parents.len()).map(|i| payload::decode_payload(&parents.get(i)?))
}

/// A stage computed in one go when it begins (random positions, an analysis): its
/// payload, until the engine takes it.
struct Computed(Option<Vec<u8>>);

impl Progress for Computed {
    fn done_steps(&self) -> u64 {
        0
    }

    fn expected_steps(&self) -> u64 {
        0
    }

    fn advance(&mut self, _stop: &AtomicBool) -> Result<Advance> {
        let payload = self.0.take().expect("advance after the stage finished");
        Ok(Advance::Finished { payload, steps: 0 })
    }

    fn checkpoint(&self) -> Vec<u8> {
        Vec::new()
    }
}

struct ShearRun {
    plan: ShearPlan,
    at: ShearProgress,
}

impl Progress for ShearRun {
    fn done_steps(&self) -> u64 {
        self.at.done_steps
    }

    fn expected_steps(&self) -> u64 {
        self.plan.steps
    }

    fn advance(&mut self, stop: &AtomicBool) -> Result<Advance> {
        if self.at.done_steps < self.plan.steps {
            self.at = shear::segment(&self.at, &self.plan, stop)?;
        }
        if self.at.done_steps < self.plan.steps {
            return Ok(Advance::Continue);
        }
        // Once per stage, so the copy costs nothing beside the steps.
        Ok(Advance::Finished {
            payload: payload::encode(&Payload::Shear {
                state: self.at.state.clone(),
                steps: self.plan.steps,
                samples: self.at.samples.clone(),
                force_evaluations: self.at.force_evaluations,
            }),
            steps: self.plan.steps,
        })
    }

    fn checkpoint(&self) -> Vec<u8> {
        payload::encode(&self.at)
    }
}

struct RelaxRun {
    settings: RelaxSettings,
    segment_steps: u64,
    /// Where this stage took the relaxation over (an extension: its parent's stop).
    from_steps: u64,
    /// None only after the relaxation has finished.
    at: Option<relax::Progress>,
}

// Steps count from where this stage took the relaxation over (an extension starts at its
// parent's stop): its checkpoints, progress and manifest are its own work, not the
// relaxation's, which the stage it extends already did (and was charged for).
impl Progress for RelaxRun {
    fn done_steps(&self) -> u64 {
        self.at
            .as_ref()
            .map_or(0, |at| at.done_steps.saturating_sub(self.from_steps))
    }

    fn expected_steps(&self) -> u64 {
        let whole = match &self.at {
            Some(at) => expected_relax_steps(at, &self.settings),
            None => (RELAX_TIME_GUESS.min(self.settings.time_limit) / self.settings.dt) as u64,
        };
        whole.saturating_sub(self.from_steps)
    }

    fn advance(&mut self, stop: &AtomicBool) -> Result<Advance> {
        let at = self.at.take().expect("advance after the relaxation finished");
        // The segment consumes its start; on an interruption the start is kept.
        match relax::advance(at.clone(), self.segment_steps, &self.settings, stop) {
            Ok(Next::Continue(next)) => {
                self.at = Some(*next);
                Ok(Advance::Continue)
            }
            Ok(Next::Done(r, _, resume)) => Ok(Advance::Finished {
                // This stage's own steps: an extension's start is its parent's work.
                steps: r.steps.saturating_sub(self.from_steps),
                payload: payload::encode(&match resume {
                    Some(resume) => Payload::Unfinished { record: r, resume },
                    None => Payload::Relax(r),
                }),
            }),
            Err(e) => {
                self.at = Some(at);
                Err(e)
            }
        }
    }

    fn checkpoint(&self) -> Vec<u8> {
        payload::encode(self.at.as_ref().expect("a checkpoint before the relaxation finished"))
    }
}

/// Steps a relaxation will take if ln p keeps falling at its average rate so far.
pub(super) fn expected_relax_steps(at: &relax::Progress, s: &RelaxSettings) -> u64 {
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
