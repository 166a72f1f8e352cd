//! Turns records into numbers: means with statistical errors, the exponential fit of a
//! relaxation, the contact-network spectrum. No simulation, no I/O.

pub mod blocking;
pub mod fit;
pub mod spectrum;
