//! Turns records into numbers: means with statistical errors. No simulation, no I/O.

pub mod blocking;
