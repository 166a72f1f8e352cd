//! jampipe: sheared soft disks near jamming (Olsson, PRE 2015), from simulation to figures.
//!
//! Layers: [`physics`] (the model: state, forces, dynamics, contacts; no I/O),
//! [`analysis`] (means and errors), [`pipeline`] (YAML, stage keys, the store, the runner),
//! [`report`] (tables), [`io`] (configuration files), [`cli`] (argument parsing and
//! nothing else).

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
