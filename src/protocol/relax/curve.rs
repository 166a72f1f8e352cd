//! The recorded p(t), E(t) of a relaxation: points on a logarithmic time grid, and the
//! highest p between two of them when p rose there.

use super::Progress;
use serde::{Deserialize, Serialize};

/// Points of the time grid per decade of steps.
const GRID_PER_DECADE: f64 = 100.0;

/// CD curves also take a point whenever p is below the fit window's top and ln p fell by
/// this much since the last point: a late collision leaves a stretch too short in time
/// for the log grid (2 to 4 points) but long in ln p, and the fit needs the points.
pub const CD_WINDOW_LN_STEP: f64 = 0.1;

/// Whether an observed point off the time grid joins the curve: a CD relaxation's in the
/// fit window, once ln p fell by [`CD_WINDOW_LN_STEP`] since the last point.
pub(super) fn dense_in_window(at: &Progress, point: &CurvePoint, s: &super::RelaxSettings) -> bool {
    s.model == crate::physics::Model::Cd
        && point.pressure < s.fit_max
        && at
            .curve
            .last()
            .is_some_and(|c| point.pressure < c.pressure * (-CD_WINDOW_LN_STEP).exp())
}

/// One point of p(t), E(t) (time = step * dt).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    pub step: u64,
    pub energy: f64,
    pub pressure: f64,
}

/// The step of grid point m: round(10^(m / GRID_PER_DECADE)), and 0 for m = 0.
pub(super) fn grid_step(m: u32) -> u64 {
    if m == 0 {
        0
    } else {
        10f64.powf((m - 1) as f64 / GRID_PER_DECADE).round() as u64
    }
}

impl Progress {
    /// Appends `point` to the curve (once per step), after the peak it passed, if any.
    pub(super) fn push(&mut self, point: CurvePoint) {
        if let Some(peak) = self.peak.take().filter(|p| p.step < point.step) {
            self.curve.push(peak);
        }
        if self.curve.last().is_none_or(|c| c.step != point.step) {
            self.curve.push(point);
        }
    }

    /// Keeps `point` as the pending peak when p is above the last curve point's and the
    /// peak's so far.
    pub(super) fn note_peak(&mut self, point: CurvePoint) {
        let level = match (self.peak, self.curve.last()) {
            (Some(peak), _) => peak.pressure,
            (None, Some(last)) => last.pressure,
            (None, None) => return,
        };
        if point.pressure > level {
            self.peak = Some(point);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::State;
    use crate::protocol::relax::{RelaxSettings, start};

    fn progress() -> Progress {
        start(
            &State::random(16, 0.8, 1).unwrap(),
            &RelaxSettings::defaults(crate::physics::Model::Rd),
        )
    }

    fn at(step: u64, pressure: f64) -> CurvePoint {
        CurvePoint {
            step,
            energy: 0.0,
            pressure,
        }
    }

    #[test]
    fn a_rise_that_falls_again_between_two_points_keeps_its_top() {
        // Grid points at 100 and 200; between them p falls, rises 3x to 9e-8 (a collision
        // lasting 40 steps) and falls below its old level: the top enters the curve.
        let mut c = progress();
        c.push(at(100, 4e-8));
        for (step, p) in [(120, 3e-8), (140, 6e-8), (150, 9e-8), (160, 5e-8), (180, 2e-8)] {
            c.note_peak(at(step, p));
        }
        c.push(at(200, 1e-8));
        let steps: Vec<u64> = c.curve.iter().map(|p| p.step).collect();
        assert_eq!(steps, [100, 150, 200]);
        assert_eq!(c.curve[1].pressure, 9e-8);
        assert!(c.peak.is_none());
    }

    #[test]
    fn a_steady_decay_adds_no_points() {
        let mut c = progress();
        c.push(at(100, 4e-8));
        for k in 1..100 {
            c.note_peak(at(100 + k, 4e-8 * (-(k as f64) / 50.0).exp()));
        }
        c.push(at(200, 4e-8 * (-2.0f64).exp()));
        assert_eq!(c.curve.len(), 2);
        // A rise that stays below the last point's level is not a rise of the curve.
        c.note_peak(at(210, 1e-9));
        c.note_peak(at(220, 3e-9));
        c.push(at(300, 1e-9));
        assert_eq!(c.curve.len(), 3);
    }

    #[test]
    fn a_peak_at_the_last_point_is_that_point() {
        let mut c = progress();
        c.push(at(100, 4e-8));
        c.note_peak(at(150, 5e-8));
        c.push(at(150, 5e-8));
        assert_eq!(c.curve.iter().map(|p| p.step).collect::<Vec<_>>(), [100, 150]);
    }
}
