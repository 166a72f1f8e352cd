//! Turns records into numbers: means with statistical errors (blocking for time series,
//! jackknife for independent measurements), the exponential fit of a relaxation, power-law
//! fits, the contact-network spectrum. No simulation, no I/O.

pub mod blocking;
pub mod fit;
pub mod hessian;
pub mod powerlaw;
pub mod richardson;
pub mod spectrum;
pub mod stats;
