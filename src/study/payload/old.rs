//! The layouts of earlier payload formats, read and upgraded to this one: each module is
//! a format as it was written, field for field.

use super::Payload;
use crate::protocol::canonical::StateData;
use crate::protocol::shear::Sample;

/// Format 2, the layout before states carried low parts and shear samples p_dis: the
/// simulation payloads convert exactly (no low parts; p_dis = 0, which is RD's value:
/// CD shear stages record p_dis since format 3 and have new keys, so no CD shear object
/// of format 2 is ever asked for). The analyses of format 2 are not read: their stages
/// have new versions, and are recomputed from their parents.
pub mod v2 {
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
                    force_evaluations: None,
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
pub mod v3 {
    use crate::protocol::canonical::StateData;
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
                stability: None,
                minimum: None,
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
                Payload::Shear { state, steps, samples } => super::Payload::Shear {
                    state,
                    steps,
                    samples,
                    force_evaluations: None,
                },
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

/// Format 4, the layout before shear stages counted their force evaluations (None when
/// read) and their checkpoints carried the count and RKC's controller. Its analyses are
/// not read: the analyze stages have a new version.
pub mod v4 {
    use super::v5::Relaxation;
    use crate::protocol::canonical::StateData;
    use crate::protocol::shear::Sample;
    use crate::{Error, Result};
    use serde::Deserialize;

    /// The variants in format 4's order (an analysis's body is not decoded).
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
                Payload::Shear { state, steps, samples } => super::Payload::Shear {
                    state,
                    steps,
                    samples,
                    force_evaluations: None,
                },
                Payload::Relax(r) => super::Payload::Relax(Box::new((*r).into())),
                Payload::Point(_) | Payload::Fits(_) => {
                    return Err(Error::Corrupt(
                        "an analysis stored in format 4: recomputed by this version".into(),
                    ));
                }
            })
        }
    }

    /// A shear checkpoint of format 4.
    #[derive(Deserialize)]
    pub struct ShearProgress {
        pub done_steps: u64,
        pub state: StateData,
        pub samples: Vec<Sample>,
    }
}

/// Format 5, the layout before relaxations logged their jamming looks and the minimum a
/// jammed one was brought to (both None when read). Its analyses are not read: the
/// analyze stages have a new version.
pub mod v5 {
    use crate::protocol::relax::{Contacts, CurvePoint, Ending};
    use serde::Deserialize;

    #[derive(Deserialize)]
    pub struct Relaxation {
        ending: Ending,
        steps: u64,
        list_builds: u64,
        force_evaluations: Option<u64>,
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
                force_evaluations: r.force_evaluations,
                curve: r.curve,
                start: r.start,
                end: r.end,
                p_start: r.p_start,
                p_end: r.p_end,
                tau_spec: r.tau_spec,
                early_margin: r.early_margin,
                stability: None,
                minimum: None,
            }
        }
    }

    /// Format 5's variants, its relaxations of format 5.
    pub type Payload = super::Simulation<Relaxation>;
}

/// Format 6, the layout before analyses carried the decorrelation strain, the jackknife
/// groups, the lag-1 correlations and the finite-N delta z_1: its simulation payloads are
/// this format's, its analyses are not read (the analyze and fit stages have new
/// versions).
pub mod v6 {
    /// Format 6's variants, its relaxations of this format's layout.
    pub type Payload = super::Simulation<crate::protocol::relax::Relaxation>;
}

/// The variants of formats 5 and 6 in their order, with relaxations of layout `R`: the
/// simulation payloads convert; an analysis's body is not decoded (the analyze and fit
/// stages have new versions, and are recomputed).
#[derive(serde::Deserialize)]
pub enum Simulation<R> {
    Init {
        state: StateData,
    },
    Shear {
        state: StateData,
        steps: u64,
        samples: Vec<Sample>,
        force_evaluations: Option<u64>,
    },
    Relax(Box<R>),
    Point(()),
    Fits(()),
}

impl<R: Into<crate::protocol::relax::Relaxation>> Simulation<R> {
    pub fn upgrade(self) -> crate::Result<Payload> {
        Ok(match self {
            Simulation::Init { state } => Payload::Init { state },
            Simulation::Shear {
                state,
                steps,
                samples,
                force_evaluations,
            } => Payload::Shear {
                state,
                steps,
                samples,
                force_evaluations,
            },
            Simulation::Relax(r) => Payload::Relax(Box::new((*r).into())),
            Simulation::Point(_) | Simulation::Fits(_) => {
                return Err(crate::Error::Corrupt(
                    "an analysis stored in an earlier format: recomputed by this version".into(),
                ));
            }
        })
    }
}
