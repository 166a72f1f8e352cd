//! What stored objects and checkpoints hold, and their byte encoding (postcard: fixed
//! little-endian floats, so equal values give equal bytes).

use crate::physics::State;
use crate::protocol::relax::Relaxation;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// Bump when the layout of [`Payload`] or [`Checkpoint`] changes.
const FORMAT: u32 = 2;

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
        .with_velocities(self.ux.clone(), self.uy.clone())
    }
}

/// Observables of the state at the start of step `step` of a stage.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub step: u64,
    /// Accumulated strain gamma_total.
    pub strain: f64,
    pub energy: f64,
    pub pressure: f64,
    /// sigma_el + sigma_dis.
    pub shear_stress: f64,
    /// The dissipative part of the shear stress (CD; 0 for RD).
    pub shear_stress_dis: f64,
    /// (m/2) sum |u|^2 (CD; 0 for RD).
    pub kinetic_energy: f64,
    /// Contact number 2 N_c / N (all particles).
    pub z: f64,
}

/// The result of a stage.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Payload {
    Init {
        state: StateData,
    },
    Shear {
        state: StateData,
        steps: u64,
        samples: Vec<Sample>,
    },
    /// A relaxation's record (its final state is not kept: nothing downstream needs it).
    Relax(Box<Relaxation>),
}

impl Payload {
    /// The state a child stage starts from (None for a relaxation, which has no children).
    pub fn state(&self) -> Option<&StateData> {
        match self {
            Payload::Init { state } | Payload::Shear { state, .. } => Some(state),
            Payload::Relax(_) => None,
        }
    }

    /// Steps the stage integrated.
    pub fn steps(&self) -> u64 {
        match self {
            Payload::Init { .. } => 0,
            Payload::Shear { steps, .. } => *steps,
            Payload::Relax(r) => r.steps,
        }
    }
}

/// A shear stage part-way: what the next segment needs, and nothing else.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    pub done_steps: u64,
    pub state: StateData,
    pub samples: Vec<Sample>,
}

#[derive(Serialize, Deserialize)]
struct Framed<T> {
    format: u32,
    body: T,
}

/// The canonical bytes of a value (before compression; the digest is taken over these).
pub fn encode<T: Serialize>(body: &T) -> Vec<u8> {
    postcard::to_stdvec(&Framed { format: FORMAT, body }).expect("payloads serialize")
}

/// Errors: bytes of another format or not a valid encoding.
pub fn decode<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> Result<T> {
    let framed: Framed<T> =
        postcard::from_bytes(bytes).map_err(|e| Error::Corrupt(format!("undecodable payload: {e}")))?;
    if framed.format != FORMAT {
        return Err(Error::Corrupt(format!(
            "payload format {} (this jampipe reads format {FORMAT})",
            framed.format
        )));
    }
    Ok(framed.body)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact() {
        let s = State::random(64, 0.8, 3).unwrap();
        let p = Payload::Shear {
            state: StateData::of(&s),
            steps: 7,
            samples: vec![Sample {
                step: 0,
                strain: 0.1,
                energy: 1e-300,
                pressure: -0.0,
                shear_stress: 3.0,
                shear_stress_dis: 0.5,
                kinetic_energy: 0.0,
                z: 4.5,
            }],
        };
        let bytes = encode(&p);
        assert_eq!(decode::<Payload>(&bytes).unwrap(), p);
        assert_eq!(
            StateData::of(&p.state().unwrap().to_state().unwrap()),
            *p.state().unwrap()
        );
        assert!(decode::<Payload>(&bytes[..bytes.len() - 3]).is_err());
    }
}
