//! The end of a relaxation at its time limit, at a segment boundary, so that the
//! progress there is a checkpoint from which a longer limit goes on bit for bit.

use super::{CurvePoint, End, Ending, Next, Progress, RelaxSettings, Relaxation, finish, look_at, rkc};
use crate::Result;
use crate::physics::State;
use crate::physics::dynamics::Dynamics;
use crate::protocol::jamming;

/// The steps at which a relaxation with limit `limit` stops there unfinished: the first
/// end of a segment of `segment` steps at or past it.
/// (u64::MAX when that many steps do not fit, as with a tiny dt.)
pub fn limit_stop(limit: f64, dt: f64, segment: u64) -> u64 {
    let segment = segment.max(1);
    let segments = (limit / dt / segment as f64).ceil();
    if !(segments < (u64::MAX / segment / 2) as f64) {
        return u64::MAX;
    }
    // The quotient is rounded: step to the exact first segment end at or past the limit.
    let mut k = (segments as u64).max(1);
    while ((k * segment) as f64 * dt) < limit {
        k += 1;
    }
    while k > 1 && ((k - 1) * segment) as f64 * dt >= limit {
        k -= 1;
    }
    k * segment
}

/// The end of a relaxation at its time limit (at a segment boundary): jammed if a look
/// finds a stable minimum, unfinished otherwise, with the progress before the look kept
/// for a longer limit to continue from (the look and the Heun tail are the record's, not
/// the dynamics').
pub(super) fn at_time_limit(at: Progress, point: CurvePoint, sim: Dynamics, s: &RelaxSettings) -> Result<Next> {
    let resume = Box::new(at.clone());
    let mut at = at;
    if let Some(End::Jammed(minimum_state, minimum)) = look_at(&mut at, sim.state(), point.step as f64 * s.dt) {
        let r = finish(at, point, Ending::Jammed, &minimum_state, None, s.model);
        return Ok(jammed(r, minimum_state, minimum));
    }
    let (sim, last) = if sim.steps_freely() {
        at.push(point);
        let (tail, last) = rkc::heun_tail(&sim, at.done_steps, s)?;
        at.count(&tail);
        (tail, last)
    } else {
        (sim, point)
    };
    let r = finish(at, last, Ending::Unfinished, sim.state(), None, s.model);
    Ok(Next::Done(Box::new(r), Box::new(sim.into_state()), Some(resume)))
}

/// A jammed relaxation's end: its record at the minimum `minimum_state`.
pub(super) fn jammed(r: Relaxation, minimum_state: Box<State>, minimum: jamming::Minimum) -> Next {
    let r = Relaxation {
        p_end: minimum.pressure,
        minimum: Some(minimum),
        ..r
    };
    Next::Done(Box::new(r), minimum_state, None)
}

#[cfg(test)]
mod tests {
    use super::limit_stop;

    #[test]
    fn the_time_limit_stops_a_relaxation_at_the_first_segment_end_past_it() {
        // 1e6 tau_0 at dt 0.2 is 5e6 steps: a whole number of segments of 1e4.
        assert_eq!(limit_stop(1e6, 0.2, 10_000), 5_000_000);
        // 4000 tau_0 = 20 000 steps; 4001 tau_0 needs a third segment.
        assert_eq!(limit_stop(4000.0, 0.2, 10_000), 20_000);
        assert_eq!(limit_stop(4001.0, 0.2, 10_000), 30_000);
        // At least one segment, and no overflow when the steps do not fit.
        assert_eq!(limit_stop(1e-3, 0.2, 10_000), 10_000);
        assert_eq!(limit_stop(1e5, 1e-300, 1000), u64::MAX);
    }
}
