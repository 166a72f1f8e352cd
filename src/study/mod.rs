//! The jamming study: the pipeline file's schema and checks, its expansion into a graph of
//! stages, what each stage stores, and how each stage kind is computed.

pub mod graph;
pub mod payload;
pub mod spec;
mod stages;
pub mod yaml;

pub use graph::{Graph, Kind, Stage};
pub use spec::Pipeline;
