//! jampipe: sheared soft disks near jamming (Olsson, PRE 2015), from simulation to figures.
//!
//! Layers: [`physics`] (the model: state, forces, dynamics, contacts; no I/O),
//! [`io`] (configuration files), [`cli`] (argument parsing and nothing else).

pub mod cli;
pub mod error;
pub mod io;
pub mod physics;

pub use error::{Error, Result};
