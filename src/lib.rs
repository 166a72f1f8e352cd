//! jampipe: sheared soft disks near jamming (Olsson, PRE 2015), from simulation to figures.
//!
//! Layers: [`physics`] (the model: state, forces, dynamics, contacts; no I/O),
//! [`io`] (configuration files), [`cli`] (argument parsing and nothing else).

pub mod error;
pub mod physics;
pub mod io;
pub mod cli;

pub use error::{Error, Result};
