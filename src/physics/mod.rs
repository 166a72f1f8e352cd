//! The model and nothing else: bidisperse harmonic disks in a Lees-Edwards box, their
//! forces and observables, neighbour lists, contact analysis and the RD dynamics.
//! No I/O, no YAML, no hashing.

pub mod cd;
pub mod contacts;
pub mod dynamics;
pub mod force;
pub mod geometry;
pub mod integrator;
pub mod limits;
pub mod neighbor;
pub mod rd;
pub mod rkc;
pub mod stability;
pub mod state;

pub use force::Observables;
pub use state::State;

/// The dynamics: how the disks dissipate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
pub enum Model {
    /// Reservoir dissipation: drag against the affine flow (m = 0).
    Rd,
    /// Contact dissipation: drag between disks in contact, with mass.
    Cd,
}

impl Model {
    pub fn name(self) -> &'static str {
        match self {
            Model::Rd => "rd",
            Model::Cd => "cd",
        }
    }
}

/// Radius of the small disks (the small diameter is the unit of length).
pub const RADIUS_SMALL: f64 = 0.5;
/// Radius of the large disks: diameter ratio 1.4.
pub const RADIUS_LARGE: f64 = 0.7;
/// Dissipation constant k_d; with eps = d_s = 1 it sets the time unit tau_0.
pub const K_D: f64 = 1.0;

pub mod measure;
pub use measure::{Measurement, measure};
