//! What the engine runs: a stage is a [`Task`] named by its [`KeyInput`], computed from its
//! parents' payload bytes in segments, each of which can end in a checkpoint. The engine
//! sees only bytes; what they mean is the task's business.

use super::key::{Key, KeyInput};
use super::store::Store;
use crate::{Error, Result};
use std::borrow::Cow;
use std::sync::atomic::AtomicBool;

/// A stage's parents' payloads, in the order of [`KeyInput::parents`]: held in memory, or
/// read from the store one at a time when asked, so that a stage of many parents (a
/// point's analysis over hundreds of snapshots) holds one in memory, not all.
pub enum Parents<'a> {
    InMemory(Vec<Vec<u8>>),
    /// Verified by the engine before the stage begins; read again on each `get`.
    Stored {
        keys: Vec<Key>,
        store: &'a Store,
    },
}

impl Parents<'_> {
    pub fn len(&self) -> usize {
        match self {
            Parents::InMemory(b) => b.len(),
            Parents::Stored { keys, .. } => keys.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The payload of parent `i`.
    ///
    /// Errors: `i` is out of range, or the parent left the store since it was verified.
    pub fn get(&self, i: usize) -> Result<Cow<'_, [u8]>> {
        let missing = || Error::Corrupt(format!("a stage's parent {i} of {} is not in the store", self.len()));
        match self {
            Parents::InMemory(b) => b.get(i).map(|v| Cow::Borrowed(v.as_slice())).ok_or_else(missing),
            Parents::Stored { keys, store } => {
                let key = keys.get(i).ok_or_else(missing)?;
                store.load(key).map(|(_, bytes)| Cow::Owned(bytes)).ok_or_else(missing)
            }
        }
    }
}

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
    fn begin(&self, parents: &Parents, checkpoint: Option<&[u8]>) -> Result<Box<dyn Progress + '_>>;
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
