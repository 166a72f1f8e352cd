//! What the engine runs: a stage is a [`Task`] named by its [`KeyInput`], computed from its
//! parents' payload bytes in segments, each of which can end in a checkpoint. The engine
//! sees only bytes; what they mean is the task's business.

use super::key::{Key, KeyInput};
use crate::Result;
use std::sync::atomic::AtomicBool;

/// A stage kind's computation.
pub trait Task: Sync {
    /// What the stage's key is computed from (kind, version, parents, parameters).
    fn input(&self) -> &KeyInput;

    /// The stage's key.
    fn key(&self) -> Key;

    /// A human-readable name for logs, e.g. "snapshot 3/8 rd n=256 phi=0.83 ...".
    fn label(&self) -> &str;

    /// Work per step (particles), to turn steps into particle-steps.
    fn size(&self) -> u64;

    /// Steps the stage will integrate, and whether that is known in advance (a relaxation
    /// stops when its pressure has decayed: its count is a guess).
    fn planned_steps(&self) -> (u64, bool);

    /// Whether the stage may fail without failing the run (its failure is a result, e.g.
    /// a time step found unstable by a convergence study); its descendants are skipped.
    fn optional(&self) -> bool {
        false
    }

    /// Errors unless `bytes` are a payload this task could have written (used to find
    /// stored objects that an older format left unreadable).
    fn check(&self, bytes: &[u8]) -> Result<()>;

    /// Starts the computation from the parents' payloads (in the order of
    /// [`KeyInput::parents`]), or resumes it from the bytes of a checkpoint.
    ///
    /// Errors: a parent's payload or the checkpoint does not decode, or the parameters are
    /// refused by the physics.
    fn begin(&self, parents: &[Vec<u8>], checkpoint: Option<&[u8]>) -> Result<Box<dyn Progress + '_>>;
}

/// A stage part-way through its computation.
pub trait Progress {
    /// Steps integrated so far.
    fn done_steps(&self) -> u64;

    /// Steps expected in all (for a relaxation, an estimate from the decay so far).
    fn expected_steps(&self) -> u64;

    /// Runs the next segment, which ends at a point where a checkpoint reproduces the
    /// uninterrupted run bit for bit.
    ///
    /// Errors: as the physics fails, or `Error::Interrupted` when `stop` was set, in which
    /// case the progress is left at the last segment boundary.
    fn advance(&mut self, stop: &AtomicBool) -> Result<Advance>;

    /// The bytes of a checkpoint at the current segment boundary.
    fn checkpoint(&self) -> Vec<u8>;
}

/// What a segment led to.
pub enum Advance {
    /// More segments follow.
    Continue,
    /// The stage is done: its payload bytes and the steps it integrated in all.
    Finished { payload: Vec<u8>, steps: u64 },
}
