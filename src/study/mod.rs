//! The jamming study: the pipeline file's schema and checks, its expansion into a graph of
//! stages, what each stage stores, how each stage kind is computed, and the analysis of
//! its points and the fits across them.

pub mod analyze;
mod build;
mod compute;
pub mod cost;
pub mod fits;
pub mod graph;
pub mod numerics;
pub mod payload;
pub mod point;
pub mod spec;
pub mod stage;
pub mod targets;
pub mod values;
pub mod yaml;

pub use graph::{Graph, Kind, Stage};
pub use spec::Pipeline;
