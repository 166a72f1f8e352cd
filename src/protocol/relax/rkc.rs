//! What a relaxation by RKC adds to the loop: the step schedule and the Heun tail that
//! removes the stiff residue before contacts are counted.
//!
//! RKC damps a stiff mode by only about 5 % per step (`physics::rkc::coefficients`), and
//! the slow motion keeps feeding those modes, so right after the last RKC step the
//! overlaps carry a residue of the fast modes; near the floor that residue can decide
//! which of the tiniest contacts survive (in the prototype of issue 16, with steps up to
//! 10 and 50 tau_0: 174 rattlers straight after RKC against 163 after a Heun tail). At
//! dt = 0.2, about half the stability limit, Heun multiplies the fast modes (h lambda
//! near 1) by about 0.5 per step, so a tail of [`TAIL_STEPS`] steps (100 tau_0) leaves
//! only the slow ones. Measured on pipelines/rkc-validation.yaml (48 relaxations): with
//! the default bound of 5 tau_0 every network was Heun's with this tail, with a tail of
//! 2000 steps and with none; with a bound of 10, 3 of 48 differed with a tail of 500 or
//! 2000 steps and 4 of 48 without one. The tail costs 1000 force evaluations.

use super::{CurvePoint, RelaxSettings};
use crate::Result;
use crate::physics::cd::CdObservables;
use crate::physics::dynamics::{Dynamics, Integrator, from_rd};

/// How fast the RKC step grows with the time relaxed: h = dt + GROWTH t. The decay
/// slows as the fast modes die out, so the step can follow the time (2 % of it keeps
/// tau_1 within 1e-4 in the prototype, h up to 10 tau_0).
pub const GROWTH: f64 = 0.02;

/// Heun steps after the RKC steps, before the final state is measured.
pub const TAIL_STEPS: u64 = 500;

/// The units of dt of the RKC step starting at unit k: dt + GROWTH t, at most max_step,
/// at least one dt, and never past the segment's end (`left` units away).
pub fn units(k: u64, dt: f64, max_step: f64, left: u64) -> u64 {
    let h = (dt + GROWTH * k as f64 * dt).min(max_step);
    ((h / dt).floor() as u64).clamp(1, left.max(1))
}

/// One error-controlled RKC step of at most `left` units (`Integrator::RkcRelative`):
/// its units and the observables where it starts, as every other step reports them
/// (every step is checked, as RKC's steps on the schedule are). `here` carries the
/// observables where the last step ended (the force evaluation each step ends with);
/// None at a segment's start, where they are taken with the first rates.
///
/// Errors: unstable dynamics.
pub fn controlled_step(
    sim: &mut Dynamics,
    left: u64,
    here: &mut Option<CdObservables>,
) -> Result<(u64, Option<CdObservables>)> {
    let (run, control) = sim.controlled().expect("a controlled integrator");
    let start = match here.take() {
        Some(o) => o,
        None => from_rd(run.prime(true)?.expect("observables were asked for")),
    };
    let taken = run.controlled_step(&control, left, |_| true)?;
    *here = taken.observables.map(from_rd);
    Ok((taken.units, Some(start)))
}

/// Continues the relaxation of `sim`'s state by Heun at the relaxation's dt for
/// [`TAIL_STEPS`] steps from unit `k`; returns the run and the point at its end.
pub fn heun_tail(sim: &Dynamics, k: u64, s: &RelaxSettings) -> Result<(Dynamics, CurvePoint)> {
    let mut tail = Dynamics::new(sim.state().clone(), &s.dynamics(Integrator::Heun, true))?;
    for _ in 0..TAIL_STEPS {
        tail.step(false)?;
    }
    let o = tail.observe()?;
    let point = CurvePoint {
        step: k + TAIL_STEPS,
        energy: o.energy,
        pressure: o.pressure_el,
    };
    Ok((tail, point))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_step_grows_with_time_up_to_its_bound_in_whole_units() {
        assert_eq!(units(0, 0.2, 10.0, 10_000), 1);
        // t = 100: h = 0.2 + 2 = 2.2, 11 units.
        assert_eq!(units(500, 0.2, 10.0, 10_000), 11);
        assert_eq!(units(1_000_000, 0.2, 10.0, 10_000), 50);
        // Clipped at the segment's end.
        assert_eq!(units(1_000_000, 0.2, 10.0, 7), 7);
        // A bound below dt still steps one dt.
        assert_eq!(units(10, 0.2, 0.1, 100), 1);
    }
}
