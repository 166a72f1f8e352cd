//! How a relaxation ended: the endings relax stages record, and `stuck`, which the
//! summary assigns from the stored curve.

use serde::{Deserialize, Serialize};

/// How a relaxation ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// p fell below the floor.
    Floor,
    /// The slowest mode dominates and no contact can open or close: tau_spec is final.
    EarlyStop,
    /// Relax stage version 2 and before: no decade of decrease for stall_time, or p would
    /// not reach the floor in time (a clock's verdict, not a physical one; kept so that
    /// old records still read).
    Stalled,
    /// Relax stage version 2 and before: the time limit passed above the floor.
    TimeLimit,
    /// Within a decade of the floor, the steps stopped moving any particle by more than a
    /// unit in the last place of the positions (dt |f|_max < ulp(L)): round-off,
    /// not the dynamics, sets p from here on and the floor cannot be reached. Not
    /// jammed: the decay down to here is recorded and fitted as usual.
    Frozen,
    /// The state is jammed: a stable minimum of its rattler-free network at positive
    /// pressure (see `protocol::jamming`); z_1 and p_end are those of the minimum.
    Jammed,
    /// The time limit passed above the floor in a state not shown to be jammed: tau_1 is
    /// the decay over the last half of the run, a partial estimate.
    Unfinished,
    /// Unfinished, but not decaying: p fell by less than a factor e over the last half of
    /// the run (see `protocol::summary::STUCK_FRACTION`). Assigned by the summary from the
    /// stored curve, never by the dynamics: its tau_1 is not even bounded from below.
    Stuck,
}

impl Ending {
    pub fn jammed(self) -> bool {
        matches!(self, Ending::Stalled | Ending::TimeLimit | Ending::Jammed)
    }

    pub fn name(self) -> &'static str {
        match self {
            Ending::Floor => "floor",
            Ending::EarlyStop => "early_stop",
            Ending::Stalled => "stalled",
            Ending::TimeLimit => "time_limit",
            Ending::Frozen => "frozen",
            Ending::Jammed => "jammed",
            Ending::Unfinished => "unfinished",
            Ending::Stuck => "stuck",
        }
    }
}

impl std::fmt::Display for Ending {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
