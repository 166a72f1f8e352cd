//! Every default a user sees, with the range of values accepted, in one place: the
//! pipeline schema (`study::spec`), the command line (`cli`) and the protocol read them
//! from here. The physical ones (dt, skin, mass) are the physics' own limits.
//!
//! These are defaults, free to be retuned: stage keys never depend on them (the values
//! that keys leave out are frozen separately, in `study::graph`).

use crate::physics::Model;
pub use crate::physics::limits::{DT, Limit, MASS, SKIN, show};

const fn pressure(default: f64) -> Limit {
    Limit {
        what: "a pressure",
        default,
        low: 0.0,
        low_open: true,
        high: 1.0,
        high_open: true,
        unit: "",
    }
}

const fn time(default: f64) -> Limit {
    Limit {
        what: "a time",
        default,
        low: 0.0,
        low_open: true,
        high: 1e9,
        high_open: false,
        unit: " tau_0",
    }
}

/// A relaxation stops once p is below this (the paper: 1e-13).
pub const FLOOR: Limit = pressure(1e-13);
/// Top of the tau_1 fit window (the paper: 1e-7); its bottom is 10 x the floor.
pub const FIT_MAX: Limit = pressure(1e-7);
/// A relaxation still above the floor after this time ends: jammed if its state is a
/// stable minimum (`protocol::jamming`), unfinished if not.
pub const TIME_LIMIT: Limit = time(1e6);
/// A relaxation whose p has not fallen by a decade for this long is looked at for
/// jamming (`protocol::jamming`); the look, not the clock, decides.
pub const STALL_TIME: Limit = time(1e5);

/// Longest RKC step of a relaxation (integrator rkc). pipelines/rkc-validation.yaml (48
/// relaxations, RD, N = 256 and 1024, phi = 0.80 and 0.83): at 5 tau_0 every final network
/// was Heun's and tau_1 within 1.2e-4 of the dt -> 0 limit; at 10 and above some networks
/// differed by a contact or two, and at phi = 0.80 (tau_1 ~ 125) tau_1 drifted by 5e-4 to
/// 4e-3.
pub const MAX_STEP: Limit = Limit {
    what: "a time",
    default: 5.0,
    low: 0.0,
    low_open: true,
    high: 1e4,
    high_open: false,
    unit: " tau_0",
};

/// The densest phi at which RKC relaxations at the default [`MAX_STEP`] were checked to
/// end in Heun's networks (N = 1024: 3 of 24 changed at phi = 0.836, 9 of 24 at 0.838,
/// pipelines/rkc-relax-near-jamming.yaml). A pipeline denser than this with a longer
/// bound than [`NEAR_JAMMING_MAX_STEP`] is warned.
pub const SCHEDULE_CHECKED_PHI: f64 = 0.836;

/// The RKC step bound that kept Heun's networks at phi = 0.838 (N = 1024: 2 of 24
/// changed, tau_a 1.005 +- 0.014 of Heun's; pipelines/rkc-relax-steps.yaml).
pub const NEAR_JAMMING_MAX_STEP: f64 = 1.0;

/// The error tolerance of RKC steps in shear (shear_integrator rkc): the largest local
/// error of any disk's position in a step, as a fraction of the RMS overlap of the
/// state's contacts, sqrt(2E/N_c) (see `physics::rkc::adaptive`). The default and its measurements:
/// docs/validation.md, "RKC shear with the error norm of 0.3, against Heun's seed by seed".
pub const SHEAR_TOLERANCE: Limit = Limit {
    what: "a fraction of the overlap scale",
    default: 1e-2,
    low: 1e-8,
    low_open: false,
    high: 1.0,
    high_open: false,
    unit: "",
};

/// The error tolerance of RKC relaxations stepped by error control (`relax_tolerance`,
/// integrator rkc): the largest local error of any disk's position in a step, as a
/// fraction of the step's largest displacement (see `physics::rkc::control::Norm::Step`).
/// No default: without it RKC relaxations step on their time schedule (`max_step`).
pub const RELAX_TOLERANCE: Limit = Limit {
    what: "a fraction of the step's displacement",
    default: 1e-2,
    low: 1e-8,
    low_open: false,
    high: 1.0,
    high_open: false,
    unit: "",
};

/// Strain between samples of E, p, sigma and z during steady shear.
pub const SAMPLE_EVERY: Limit = Limit {
    what: "this strain",
    default: 0.01,
    low: 0.0,
    low_open: true,
    high: 1e4,
    high_open: false,
    unit: "",
};

/// The jamming density of the fits tau ~ (phi_J - phi)^-beta (the paper: 0.8433).
pub const PHI_J: Limit = Limit {
    what: "phi",
    default: 0.8433,
    low: 0.0,
    low_open: true,
    high: 1.0,
    high_open: true,
    unit: "",
};

/// tau_1 against delta z_1 is fitted over delta z_1 < dz_max (the paper: 0.08).
pub const DZ_MAX: Limit = Limit {
    what: "dz_max",
    default: 0.08,
    low: 0.0,
    low_open: true,
    high: 4.0,
    high_open: false,
    unit: "",
};

/// A whole-number parameter's default and accepted range (both ends included).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Count {
    pub what: &'static str,
    pub default: u64,
    pub low: u64,
    pub high: u64,
}

impl Count {
    pub fn contains(&self, v: u64) -> bool {
        (self.low..=self.high).contains(&v)
    }

    /// "min_points must lie in [3, 1000]", or "... must be at least 1" without a top.
    pub fn rule(&self) -> String {
        if self.high == u64::MAX {
            format!("{} must be at least {}", self.what, self.low)
        } else {
            format!("{} must lie in [{}, {}]", self.what, self.low, self.high)
        }
    }
}

/// Fewest points of p(t) in the fit window for a tau_1 fit.
pub const MIN_POINTS: Count = Count {
    what: "min_points",
    default: 5,
    low: 3,
    high: 1000,
};

/// Steps after which a simulation restarts from its canonical state: the points where a
/// checkpoint can be taken without changing a bit.
pub const SEGMENT_STEPS: Count = Count {
    what: "segment_steps",
    default: 10_000,
    low: 1,
    high: u64::MAX,
};

/// The checks across a relaxation's settings: the first that fails, as (field, message),
/// with the field's path in a pipeline file (`relax.fit_max`).
pub fn relax_conflict(
    model: Model,
    dt: f64,
    floor: f64,
    fit_max: f64,
    time_limit: f64,
    early_stop: bool,
) -> Option<(&'static str, String)> {
    if early_stop && model == Model::Cd {
        return Some((
            "relax.early_stop",
            "rests on RD's overdamped network dynamics: it is not available for model cd".into(),
        ));
    }
    if fit_max <= 10.0 * floor {
        return Some((
            "relax.fit_max",
            format!(
                "{} leaves no fit window above 10 x floor = {}",
                show(fit_max),
                show(10.0 * floor)
            ),
        ));
    }
    if time_limit < 100.0 * dt {
        return Some(("relax.time_limit", format!("{time_limit} is shorter than 100 steps")));
    }
    None
}
