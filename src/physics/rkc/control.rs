//! The step-size controller of error-controlled RKC steps (see [`super::adaptive`]): how
//! long the next step is, from the error of the last, and what a run carries from one step
//! to the next.

use super::coefficients::Coefficients;
use serde::{Deserialize, Serialize};

/// The controller's safety factor (of the paper): steps aim at 0.8 of the tolerated error.
pub const SAFETY: f64 = 0.8;
/// The most a step grows, and the least it shrinks to, from one step to the next.
pub const MAX_GROWTH: f64 = 10.0;
pub const MIN_SHRINK: f64 = 0.1;

/// A rejected step's error beyond which the stiffest rate is estimated again at once.
pub const SUSPECT_ERROR: f64 = 10.0;

/// The least overlap scale a tolerance is taken of (d_s): a state without overlaps
/// (E = 0, the affine flow alone) is held to the round-off of positions in a box of tens
/// of d_s, not to zero.
pub const SCALE_FLOOR: f64 = 1e-12;

/// The overlap scale of a state with elastic energy `energy` and `contacts` touching
/// pairs: sqrt(2E / N_c), the RMS overlap of its contacts relative to their contact
/// distance (about d_s), since E = (1/2) sum over contacts of overlap^2. Controlled steps
/// hold each disk's error to a fraction of it: a scale of the contacts alone, so the same
/// at any N and with any number of free disks, and one that follows the overlaps that p
/// and sigma are made of as they shrink with gdot.
pub fn overlap_scale(energy: f64, contacts: f64) -> f64 {
    let scale = (2.0 * energy / contacts).sqrt();
    if scale.is_finite() {
        scale.max(SCALE_FLOOR)
    } else {
        SCALE_FLOOR
    }
}

/// The least step a relaxation's tolerance is taken of (d_s): far below any displacement
/// a step near the pressure floor makes (1e-18 at p = 1e-13), so that it only keeps a
/// step that moves nothing from dividing by zero.
pub const STEP_FLOOR: f64 = 1e-24;

/// What a controlled step's largest disk error is measured against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Norm {
    /// A fraction of the contacts' RMS overlap at the step's start ([`overlap_scale`]):
    /// shear, whose overlaps set p and sigma.
    Overlap,
    /// A fraction of the step's own largest displacement of a disk (at least
    /// [`STEP_FLOOR`]): relaxations, whose motion slows by orders of magnitude, so that
    /// the step grows as the decay slows and shrinks where contacts change.
    Step,
}

/// What a controlled run is asked for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Control {
    /// The largest local error of any disk's position in a step, as a fraction of the
    /// state's overlap scale ([`overlap_scale`], at the step's start).
    pub tolerance: f64,
    /// The unit of the steps (tau_0): every step is a whole number of it.
    pub dt: f64,
    /// The longest step (tau_0).
    pub max_step: f64,
    /// What `tolerance` is a fraction of.
    pub norm: Norm,
}

/// What a controlled run carries from one step to the next, also across the segments
/// of a stage (it is part of the checkpoint, so a resumed run takes the same steps).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Memory {
    /// The next step's length in tau_0 (0 before the first: one unit).
    pub proposal: f64,
    /// The stiffest rate with its margin, and (steps, time) since it was estimated
    /// (None: to be estimated before the next step).
    pub rate: f64,
    pub since_estimate: Option<(u64, f64)>,
    pub accepted: u64,
    pub rejected: u64,
}

impl Control {
    /// The units of the next step: the proposal in whole units, at least one, at most
    /// `left` and the longest step (`max_step`, and the most stages at `rate`).
    pub fn units(&self, proposal: f64, rate: f64, left: u64) -> u64 {
        let stable = if rate > 0.0 {
            Coefficients::largest_interval() / rate
        } else {
            f64::INFINITY
        };
        let h = proposal.min(self.max_step).min(stable);
        ((h / self.dt).floor() as u64).clamp(1, left.max(1))
    }

    /// The next proposal after a step of h (tau_0), made from `proposal`, was accepted
    /// with error `err`; `clipped`: it was shortened to land on a boundary, so it says
    /// nothing against the longer proposal.
    pub fn after_accept(&self, proposal: f64, h: f64, err: f64, clipped: bool) -> f64 {
        let fac = if err > 0.0 { SAFETY / err.cbrt() } else { MAX_GROWTH };
        let next = h * fac.clamp(MIN_SHRINK, MAX_GROWTH);
        let next = if clipped { next.max(proposal) } else { next };
        next.min(self.max_step)
    }

    /// The length to try after a step of h (tau_0) was rejected with error `err` (> 1).
    pub fn after_reject(h: f64, err: f64) -> f64 {
        h * (SAFETY / err.cbrt()).max(MIN_SHRINK)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const C: Control = Control {
        tolerance: 1e-6,
        dt: 0.2,
        max_step: 50.0,
        norm: Norm::Overlap,
    };

    #[test]
    fn a_step_is_whole_units_within_the_boundary_the_bound_and_the_stage_count() {
        // The first step (no proposal) is one unit; a proposal is cut to whole units.
        assert_eq!(C.units(0.0, 4.0, 1000), 1);
        assert_eq!(C.units(1.1, 4.0, 1000), 5);
        // At most `left` units, at most max_step, at least one unit.
        assert_eq!(C.units(10.0, 4.0, 7), 7);
        assert_eq!(C.units(1e6, 4.0, 10_000), 250);
        assert_eq!(C.units(0.05, 4.0, 1000), 1);
        // At most what the most stages cover at this stiffest rate.
        let stable = Coefficients::largest_interval() / 1e4;
        let free = Control {
            max_step: f64::INFINITY,
            ..C
        };
        assert_eq!(free.units(1e9, 1e4, u64::MAX), (stable / 0.2).floor() as u64);
    }

    #[test]
    fn the_next_step_follows_the_error_within_a_factor_ten() {
        // err = 0.8^3: the step stays; a tiny error grows it tenfold at most; a large one
        // shrinks it tenfold at most.
        let same = C.after_accept(1.0, 1.0, 0.512, false);
        assert!((same - 1.0).abs() < 1e-12, "{same}");
        assert_eq!(C.after_accept(1.0, 1.0, 1e-12, false), 10.0);
        assert_eq!(C.after_accept(1.0, 1.0, 0.0, false), 10.0);
        assert_eq!(C.after_accept(1.0, 2.0, 1e-12, false), 20.0);
        assert_eq!(C.after_accept(1.0, 40.0, 1e-12, false), 50.0, "the bound");
        // A step cut short to land on a boundary keeps the longer proposal.
        assert_eq!(C.after_accept(30.0, 1.0, 0.512, true), 30.0);
        let rejected = Control::after_reject(10.0, 8.0);
        assert!((rejected - 4.0).abs() < 1e-12, "{rejected}");
        assert_eq!(Control::after_reject(10.0, 1e9), 1.0);
    }
}
