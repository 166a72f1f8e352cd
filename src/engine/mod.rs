//! The stage engine: content-addressed stages (keys over canonical parameter encodings),
//! the [`Task`] a stage kind implements, the one checkpoint/resume loop, the store of
//! payloads and checkpoints, leases between processes, CPU accounting, and the local
//! runner. It knows bytes, keys and parents, and nothing of what a stage computes.

mod attempt;
mod checkpoint;
pub mod cpu;
pub mod exec;
pub mod key;
pub mod lease;
mod progress;
pub mod runner;
pub mod store;
pub mod sysinfo;
pub mod task;
pub mod verify;

pub use key::Key;
pub use store::Store;
pub use task::Task;

/// Where a stage stands in a store.
#[derive(Clone, Debug, PartialEq)]
pub enum StageStatus {
    /// Finished; the SHA-256 of its uncompressed payload.
    Done {
        digest: String,
    },
    /// Checkpointed part-way: steps done.
    Partial {
        done_steps: u64,
    },
    /// Failed in an earlier run, with the error.
    Failed(String),
    Pending,
}

impl StageStatus {
    /// The status of the stage `key` from the store's records, without reading payloads.
    pub fn of(key: &Key, store: &Store) -> StageStatus {
        if let Some(m) = store.manifest(key) {
            return StageStatus::Done { digest: m.digest };
        }
        if let Some(why) = store.failure(key) {
            return StageStatus::Failed(why);
        }
        match store.checkpoint_progress(key) {
            Some(done_steps) => StageStatus::Partial { done_steps },
            None => StageStatus::Pending,
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            StageStatus::Done { .. } => "done",
            StageStatus::Partial { .. } => "partial",
            StageStatus::Failed(_) => "failed",
            StageStatus::Pending => "pending",
        }
    }
}
