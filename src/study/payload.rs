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
/// `protocol::relax::Progress`) changes. 3: states carry low parts of their positions,
/// shear samples the dissipative pressure (objects of format 2 still read, see [`v2`];
/// checkpoints of format 2 are refused, and their stage starts over).
const FORMAT: u32 = 3;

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
        Some((_, bytes)) => Ok(Some(decode_payload(&bytes)?)),
        None => Ok(None),
    }
}

/// A stored object's payload, of this format or of format 2 (read through [`v2`]).
///
/// Errors: bytes of another format or not a valid encoding.
pub fn decode_payload(bytes: &[u8]) -> Result<Payload> {
    match postcard::take_from_bytes::<u32>(bytes) {
        Ok((2, body)) => postcard::from_bytes::<v2::Payload>(body)
            .map_err(|e| Error::Corrupt(format!("undecodable payload of format 2: {e}")))?
            .upgrade(),
        _ => decode::<Payload>(bytes),
    }
}

/// Format 2, the layout before states carried low parts and shear samples p_dis: the
/// simulation payloads convert exactly (no low parts; p_dis = 0, which is RD's value:
/// CD shear stages record p_dis since format 3 and have new keys, so no CD shear object
/// of format 2 is ever asked for). The analyses of format 2 are not read: their stages
/// have new versions, and are recomputed from their parents.
mod v2 {
    use crate::protocol::relax::Relaxation;
    use crate::{Error, Result};
    use serde::Deserialize;

    #[derive(Deserialize)]
    pub struct StateData {
        l: f64,
        gamma: f64,
        gamma_total: f64,
        x: Vec<f64>,
        y: Vec<f64>,
        radius: Vec<f64>,
        ux: Vec<f64>,
        uy: Vec<f64>,
    }

    impl From<StateData> for super::StateData {
        fn from(s: StateData) -> Self {
            super::StateData {
                l: s.l,
                gamma: s.gamma,
                gamma_total: s.gamma_total,
                x: s.x,
                y: s.y,
                radius: s.radius,
                ux: s.ux,
                uy: s.uy,
                lo_x: Vec::new(),
                lo_y: Vec::new(),
            }
        }
    }

    #[derive(Deserialize)]
    pub struct Sample {
        step: u64,
        strain: f64,
        energy: f64,
        pressure: f64,
        shear_stress: f64,
        shear_stress_dis: f64,
        kinetic_energy: f64,
        z: f64,
    }

    impl From<Sample> for super::Sample {
        fn from(s: Sample) -> Self {
            super::Sample {
                step: s.step,
                strain: s.strain,
                energy: s.energy,
                pressure: s.pressure,
                pressure_dis: 0.0,
                shear_stress: s.shear_stress,
                shear_stress_dis: s.shear_stress_dis,
                kinetic_energy: s.kinetic_energy,
                z: s.z,
            }
        }
    }

    /// The variants in format 2's order; an analysis's body is not decoded (its `()`
    /// stands for the variant only).
    #[derive(Deserialize)]
    pub enum Payload {
        Init {
            state: StateData,
        },
        Shear {
            state: StateData,
            steps: u64,
            samples: Vec<Sample>,
        },
        Relax(Box<Relaxation>),
        Point(()),
        Fits(()),
    }

    impl Payload {
        pub fn upgrade(self) -> Result<super::Payload> {
            Ok(match self {
                Payload::Init { state } => super::Payload::Init { state: state.into() },
                Payload::Shear { state, steps, samples } => super::Payload::Shear {
                    state: state.into(),
                    steps,
                    samples: samples.into_iter().map(Into::into).collect(),
                },
                Payload::Relax(r) => super::Payload::Relax(r),
                Payload::Point(_) | Payload::Fits(_) => {
                    return Err(Error::Corrupt(
                        "an analysis stored in format 2: recomputed by this version".into(),
                    ));
                }
            })
        }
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
                pressure_dis: 0.25,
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

    /// Format 2's state: l, gamma, gamma_total, x, y, radius, ux, uy.
    type OldState = (f64, f64, f64, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);
    /// Format 2's sample: step, strain, energy, pressure, sigma, sigma_dis, kinetic, z.
    type OldSample = (u64, f64, f64, f64, f64, f64, f64, f64);

    /// Format 2's layout, written as it was (fields in order, variants by index).
    #[derive(Serialize)]
    enum OldPayload {
        Init {
            state: OldState,
        },
        Shear {
            state: OldState,
            steps: u64,
            samples: Vec<OldSample>,
        },
    }

    /// Objects of format 2 read exactly (no low parts, p_dis = 0); its analyses do not.
    #[test]
    fn format_2_objects_read() {
        let s = StateData::of(&State::random(32, 0.8, 9).unwrap());
        let old_state = (
            s.l,
            s.gamma,
            s.gamma_total,
            s.x.clone(),
            s.y.clone(),
            s.radius.clone(),
            s.ux.clone(),
            s.uy.clone(),
        );
        let old = OldPayload::Shear {
            state: old_state.clone(),
            steps: 11,
            samples: vec![(3, 0.5, 1e-3, 2e-2, 3e-3, 0.0, 0.0, 4.1)],
        };
        let bytes = postcard::to_stdvec(&(2u32, old)).unwrap();
        let Payload::Shear { state, steps, samples } = decode_payload(&bytes).unwrap() else {
            panic!("not a shear payload")
        };
        assert_eq!((state, steps), (s.clone(), 11));
        let want = Sample {
            step: 3,
            strain: 0.5,
            energy: 1e-3,
            pressure: 2e-2,
            pressure_dis: 0.0,
            shear_stress: 3e-3,
            shear_stress_dis: 0.0,
            kinetic_energy: 0.0,
            z: 4.1,
        };
        assert_eq!(samples, vec![want]);
        let init = postcard::to_stdvec(&(2u32, OldPayload::Init { state: old_state })).unwrap();
        assert_eq!(decode_payload(&init).unwrap(), Payload::Init { state: s });
        // Format 2's Point is variant 3: not read.
        assert!(decode_payload(&postcard::to_stdvec(&(2u32, 3u32, 0u8)).unwrap()).is_err());
        // This format reads as itself.
        let now = encode(&Payload::Init {
            state: StateData::of(&State::random(32, 0.8, 9).unwrap()),
        });
        assert!(matches!(decode_payload(&now).unwrap(), Payload::Init { .. }));
    }
}
