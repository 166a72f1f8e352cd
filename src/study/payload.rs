//! What stored objects and checkpoints hold, and their byte encoding (postcard: fixed
//! little-endian floats, so equal values give equal bytes).

use super::fits::Fits;
use super::point::PointAnalysis;
use crate::engine::{Key, Store};
use crate::protocol::canonical::StateData;
use crate::protocol::relax::Relaxation;
use crate::protocol::shear::Sample;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// Bump when the layout of [`Payload`] or of a checkpoint (`protocol::shear::ShearProgress`,
/// `protocol::relax::Progress`) changes.
const FORMAT: u32 = 2;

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
    /// The analysis of one point.
    Point(Box<PointAnalysis>),
    /// The fits across the points.
    Fits(Box<Fits>),
}

impl Payload {
    /// The state a child stage starts from, taken out of the payload (None for a
    /// relaxation or an analysis, which have no state).
    pub fn into_state(self) -> Option<StateData> {
        match self {
            Payload::Init { state } | Payload::Shear { state, .. } => Some(state),
            _ => None,
        }
    }
}

/// The decoded payload of a stored stage; None when it is not stored.
///
/// Errors: the stored bytes pass their digest but do not decode.
pub fn load(store: &Store, key: &Key) -> Result<Option<Payload>> {
    match store.load(key) {
        Some((_, bytes)) => Ok(Some(decode::<Payload>(&bytes)?)),
        None => Ok(None),
    }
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
    use crate::physics::State;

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
            StateData::of(&p.clone().into_state().unwrap().to_state().unwrap()),
            p.into_state().unwrap()
        );
        assert!(decode::<Payload>(&bytes[..bytes.len() - 3]).is_err());
    }
}
