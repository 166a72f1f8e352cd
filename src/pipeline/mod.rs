//! The pipeline: the YAML schema and its checks, expansion into a graph of stages with
//! content-addressed keys, the store (zstd objects, checkpoints, leases), the local runner,
//! and the study's result files.

mod cost;
mod cpu;
pub mod exec;
pub mod graph;
pub mod key;
pub mod lease;
pub mod payload;
pub mod plots;
pub mod points;
pub mod relax;
pub mod results;
pub mod runner;
pub mod spec;
pub mod store;
pub mod sysinfo;
pub mod yaml;

pub use graph::{Graph, Kind, Stage};
pub use key::Key;
pub use spec::Pipeline;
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
    /// The status of `stage` from the store's records, without reading payloads.
    pub fn of(stage: &Stage, store: &Store) -> StageStatus {
        if let Some(m) = store.manifest(&stage.key) {
            return StageStatus::Done { digest: m.digest };
        }
        if let Some(why) = store.failure(&stage.key) {
            return StageStatus::Failed(why);
        }
        match store.checkpoint_progress(&stage.key) {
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
