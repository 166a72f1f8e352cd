//! jampipe: sheared soft disks near jamming (Olsson, PRE 2015), from simulation to figures.
//!
//! Layers, imports pointing down only: [`cli`] (argument parsing) -> [`results`] (the
//! files of a study, rendered from stored stages) -> [`study`] (the pipeline file, its
//! stages and their analysis) -> [`engine`] (content-addressed stages, the store, the
//! runner; knows nothing of the science), [`protocol`] (the measurements on one state),
//! [`io`] (configuration files), [`report`] (tables and figures) -> [`physics`] (the
//! model; no I/O), [`analysis`] (means, errors, fits) -> [`numeric`].

// `!(x > 0.0)` is written on purpose throughout: unlike `x <= 0.0` it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod analysis;
pub mod cli;
pub mod engine;
pub mod error;
pub mod io;
pub mod numeric;
pub mod physics;
pub mod protocol;
pub mod report;
pub mod results;
pub mod study;

pub use error::{Error, Result};
