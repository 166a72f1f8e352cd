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
/// shear samples the dissipative pressure (objects of format 2 still read, see [`v2`]).
/// 4: relaxations count their force evaluations (objects of format 3 read, see [`v3`]).
/// Checkpoints of an older format are refused, and their stage starts over.
const FORMAT: u32 = 4;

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
        Ok((3, body)) => postcard::from_bytes::<v3::Payload>(body)
            .map_err(|e| Error::Corrupt(format!("undecodable payload of format 3: {e}")))?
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
    use super::v3::Relaxation;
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
                Payload::Relax(r) => super::Payload::Relax(Box::new((*r).into())),
                Payload::Point(_) | Payload::Fits(_) => {
                    return Err(Error::Corrupt(
                        "an analysis stored in format 2: recomputed by this version".into(),
                    ));
                }
            })
        }
    }
}

/// Format 3, the layout before relaxations counted their force evaluations (None when
/// read). Its analyses are not read: the analyze stages have a new version.
mod v3 {
    use super::StateData;
    use crate::protocol::relax::{Contacts, CurvePoint, Ending};
    use crate::protocol::shear::Sample;
    use crate::{Error, Result};
    use serde::Deserialize;

    #[derive(Deserialize)]
    pub struct Relaxation {
        ending: Ending,
        steps: u64,
        list_builds: u64,
        curve: Vec<CurvePoint>,
        start: Contacts,
        end: Contacts,
        p_start: f64,
        p_end: f64,
        tau_spec: Option<f64>,
        early_margin: Option<f64>,
    }

    impl From<Relaxation> for crate::protocol::relax::Relaxation {
        fn from(r: Relaxation) -> Self {
            crate::protocol::relax::Relaxation {
                ending: r.ending,
                steps: r.steps,
                list_builds: r.list_builds,
                force_evaluations: None,
                curve: r.curve,
                start: r.start,
                end: r.end,
                p_start: r.p_start,
                p_end: r.p_end,
                tau_spec: r.tau_spec,
                early_margin: r.early_margin,
            }
        }
    }

    /// The variants in format 3's order (an analysis's body is not decoded).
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
                Payload::Init { state } => super::Payload::Init { state },
                Payload::Shear { state, steps, samples } => super::Payload::Shear { state, steps, samples },
                Payload::Relax(r) => super::Payload::Relax(Box::new((*r).into())),
                Payload::Point(_) | Payload::Fits(_) => {
                    return Err(Error::Corrupt(
                        "an analysis stored in format 3: recomputed by this version".into(),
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

    /// Relaxations of format 3 read, with their force evaluations unknown.
    #[test]
    fn format_3_relaxations_read() {
        use crate::protocol::relax::{Contacts, CurvePoint, Ending, Relaxation};
        let contacts = Contacts {
            contacts: 90,
            z1: Some(3.9),
            rattlers: 7,
        };
        let curve = vec![CurvePoint {
            step: 4,
            energy: 1e-9,
            pressure: 2e-8,
        }];
        // Format 3's Relax is variant 2, its fields in order.
        let old = (
            3u32,
            2u32,
            Ending::Floor,
            812u64,
            3u64,
            curve.clone(),
            contacts,
            contacts,
            1e-3,
            1e-13,
        );
        let bytes = postcard::to_stdvec(&(old, Some(900.0f64), None::<f64>)).unwrap();
        let Payload::Relax(r) = decode_payload(&bytes).unwrap() else {
            panic!("not a relaxation")
        };
        let want = Relaxation {
            ending: Ending::Floor,
            steps: 812,
            list_builds: 3,
            force_evaluations: None,
            curve,
            start: contacts,
            end: contacts,
            p_start: 1e-3,
            p_end: 1e-13,
            tau_spec: Some(900.0),
            early_margin: None,
        };
        assert_eq!(*r, want);
        // Written now, the count is kept.
        let now = Payload::Relax(Box::new(Relaxation {
            force_evaluations: Some(1624),
            ..want
        }));
        assert_eq!(decode_payload(&encode(&now)).unwrap(), now);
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
