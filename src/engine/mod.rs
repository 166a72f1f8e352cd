//! The stage engine: content-addressed stages (keys over canonical parameter encodings),
//! the store of their payloads and checkpoints, leases between processes, CPU accounting,
//! and the local runner.

pub mod cpu;
pub mod key;
pub mod lease;
pub mod runner;
pub mod store;
pub mod sysinfo;

pub use key::Key;
pub use store::Store;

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
