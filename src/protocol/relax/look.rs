//! The jamming looks of a relaxation: when the clock says to look, the state is tested
//! (`protocol::jamming`), and the relaxation keeps a log of what the looks saw.

use crate::protocol::jamming::{Look, Verdict};
use serde::{Deserialize, Serialize};

/// What the jamming looks of a relaxation saw (part of its checkpoint and its record).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StabilityLog {
    /// Looks made.
    pub looks: u32,
    /// Looks that found negative curvature: the state was near a saddle, or a
    /// rearrangement was pending.
    pub unstable: u32,
    /// The times (tau_0) of the first and the last of those looks.
    pub unstable_from: Option<f64>,
    pub unstable_to: Option<f64>,
    /// The lowest curvature they found (each an upper bound on the lowest eigenvalue of
    /// the Hessian at its look).
    pub lowest_curvature: Option<f64>,
    /// Hessian-vector products of all looks.
    pub products: u64,
    /// Why the last look that did not find the state jammed said so.
    pub last_reason: Option<String>,
}

impl StabilityLog {
    /// Adds a look made at time `t`.
    pub fn record(&mut self, look: &Look, t: f64) {
        self.looks += 1;
        self.products += look.products;
        match &look.verdict {
            Verdict::Jammed(..) => {}
            Verdict::Unstable { curvature } => {
                self.unstable += 1;
                self.unstable_from.get_or_insert(t);
                self.unstable_to = Some(t);
                self.lowest_curvature = Some(self.lowest_curvature.map_or(*curvature, |c| c.min(*curvature)));
                self.last_reason = Some("negative curvature".into());
            }
            Verdict::Not(why) => self.last_reason = Some((*why).into()),
        }
    }

    /// The time between the first and the last look that found negative curvature.
    pub fn unstable_time(&self) -> Option<f64> {
        self.unstable_from.zip(self.unstable_to).map(|(a, b)| b - a)
    }
}
