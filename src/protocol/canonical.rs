//! A state in canonical form, as stored and as every simulation segment starts from it.

use crate::Result;
use crate::physics::State;
use serde::{Deserialize, Serialize};

/// A state in canonical form: particles in id order, positions wrapped into the box.
/// Every simulation segment starts from this form, so a run resumed from a stored state
/// takes exactly the steps an uninterrupted run takes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateData {
    pub l: f64,
    pub gamma: f64,
    pub gamma_total: f64,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub radius: Vec<f64>,
    /// Non-affine velocities (CD; zeros for RD).
    pub ux: Vec<f64>,
    pub uy: Vec<f64>,
    /// Low parts of the positions (compensated relaxations; empty otherwise).
    pub lo_x: Vec<f64>,
    pub lo_y: Vec<f64>,
}

impl StateData {
    pub fn of(state: &State) -> StateData {
        let mut s = state.in_id_order();
        s.wrap_positions();
        StateData {
            l: s.l,
            gamma: s.gamma,
            gamma_total: s.gamma_total,
            x: s.x,
            y: s.y,
            radius: s.radius,
            ux: s.ux,
            uy: s.uy,
            lo_x: s.lo_x,
            lo_y: s.lo_y,
        }
    }

    /// Errors: the stored arrays do not form a valid state.
    pub fn to_state(&self) -> Result<State> {
        State::new(
            self.l,
            self.gamma,
            self.gamma_total,
            self.x.clone(),
            self.y.clone(),
            self.radius.clone(),
        )?
        .with_velocities(self.ux.clone(), self.uy.clone())?
        .with_low_parts(self.lo_x.clone(), self.lo_y.clone())
    }
}
