//! What the RD and CD integrators share: the state with its neighbour list, the step and
//! build counters, the list-build bookkeeping around each Heun step, and a maximum that
//! remembers NaN. One copy, so the two models cannot drift apart in how they guard a step.

use super::State;
use super::force::CHUNK;
use super::neighbor::{NeighborList, rebuild_for};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// Steps between checks of Heun's linear stability (one is made on the first step).
pub const STABILITY_CHECK_EVERY: u64 = 5000;
/// The Lanczos estimate of the stiffest rate approaches it from below: a 2 % margin.
pub const STABILITY_MARGIN: f64 = 1.02;

/// A particle moving more than this (in small diameters) in one step means the integrator
/// has left its stable range: soft contact forces alone move disks far less.
pub const MAX_STEP_DISPLACEMENT: f64 = 1.0;

/// A run's state and the bookkeeping either integrator keeps around its steps.
pub struct Core {
    pub(super) state: State,
    pub(super) nl: NeighborList,
    pub(super) steps: u64,
    /// The list must be rebuilt before the next step.
    pub(super) rebuild_due: bool,
    /// Largest distance a particle moved in the last step.
    pub(super) last_step_displacement: f64,
    /// Largest stable dt at the last stability check (infinite before the first).
    pub(super) max_stable_dt: f64,
    /// Wall time spent building neighbour lists (for the benchmark's breakdown).
    build_time: Duration,
    /// Force evaluations so far, stability estimates included (one per operator product).
    pub(super) evaluations: u64,
}

impl Core {
    /// With `compensated`, the positions keep low parts (started at zero if the state has
    /// none); without, a state's low parts are rounded into its positions.
    pub(super) fn new(mut state: State, skin: f64, compensated: bool) -> Core {
        if compensated {
            state.keep_low_parts();
        } else {
            state.drop_low_parts();
        }
        Core {
            state,
            nl: NeighborList::new(skin),
            steps: 0,
            rebuild_due: true,
            last_step_displacement: 0.0,
            max_stable_dt: f64::INFINITY,
            build_time: Duration::default(),
            evaluations: 0,
        }
    }

    pub fn state(&self) -> &State {
        &self.state
    }

    /// Steps taken by this run.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Force evaluations so far: two per Heun step, one per observation, and one per
    /// operator product of the stability estimates.
    pub fn force_evaluations(&self) -> u64 {
        self.evaluations
    }

    /// Neighbour-list builds so far.
    pub fn list_builds(&self) -> u64 {
        self.nl.builds
    }

    /// Wall time spent in neighbour-list builds (with wrapping and reordering).
    pub fn build_seconds(&self) -> f64 {
        self.build_time.as_secs_f64()
    }

    /// Average neighbour-list length per particle (each pair counted for both partners).
    pub fn neighbors_per_particle(&self) -> f64 {
        self.nl.len() as f64 / self.state.n() as f64
    }

    /// The neighbour list as last built.
    pub fn neighbor_list(&self) -> &NeighborList {
        &self.nl
    }

    /// The largest distance a particle moved in the last step.
    pub fn last_step_displacement(&self) -> f64 {
        self.last_step_displacement
    }

    /// Largest stable time step found by the last stability check, with its margin
    /// (infinite before the first step).
    pub fn max_stable_dt(&self) -> f64 {
        self.max_stable_dt
    }

    /// Rebuilds the neighbour list at the current positions (see [`rebuild_for`]).
    ///
    /// Errors: the id of the first particle (by slot) whose position, or with `velocities`
    /// also its non-affine velocity, is not finite; nothing is rebuilt then.
    pub(super) fn rebuild(&mut self, reorder: bool, skin: f64, velocities: bool) -> Result<(), u32> {
        let s = &self.state;
        let bad = (0..s.n()).find(|&i| {
            let moving = !velocities || (s.ux[i].is_finite() && s.uy[i].is_finite());
            !(s.x[i].is_finite() && s.y[i].is_finite() && moving)
        });
        if let Some(i) = bad {
            return Err(s.id[i]);
        }
        let started = Instant::now();
        // Wrapping and reordering carry the low parts along (State::wrap_positions, permute).
        rebuild_for(&mut self.state, &mut self.nl, reorder, skin);
        self.rebuild_due = false;
        self.build_time += started.elapsed();
        Ok(())
    }

    /// Ends a step at strain `gamma_p` (accumulated `gamma_total_p`).
    pub(super) fn finish_step(&mut self, gamma_p: f64, gamma_total_p: f64) {
        self.state.gamma = gamma_p;
        self.state.gamma_total = gamma_total_p;
        self.state.remap_strain();
        self.steps += 1;
    }
}

/// Running maximum that remembers any NaN or infinity it saw (a plain max drops NaN, and
/// a NaN must fail the validity checks, not vanish). Branch-free, so the update loops
/// that carry it stay tight.
#[derive(Clone, Copy, Default)]
pub(super) struct Largest {
    max: f64,
    /// The bits of v * 0 over the values seen, or-ed: those of +-0 while all are finite,
    /// a NaN's once one was NaN or infinite. An integer or has no latency to speak of, so
    /// the loops stay as fast as with a plain maximum (a compare and a flag cost CD 7 %
    /// at N = 65536, a floating-point sum 3.5 %).
    poison: u64,
}

impl Largest {
    #[inline(always)]
    pub(super) fn see(&mut self, v: f64) {
        self.max = self.max.max(v);
        self.poison |= (v * 0.0).to_bits();
    }

    pub(super) fn merge(self, o: Largest) -> Largest {
        Largest {
            max: self.max.max(o.max),
            poison: self.poison | o.poison,
        }
    }

    pub(super) fn value(self) -> f64 {
        if f64::from_bits(self.poison).is_nan() {
            f64::NAN
        } else {
            self.max
        }
    }
}

/// Largest squared non-affine displacement of (x, y) since the last list build (NaN if
/// any is not finite).
pub(super) fn max_displacement_sq(nl: &NeighborList, x: &[f64], y: &[f64], gamma_total: f64) -> f64 {
    x.par_chunks(CHUNK)
        .zip(y.par_chunks(CHUNK))
        .enumerate()
        .map(|(c, (x, y))| {
            let mut m = Largest::default();
            for k in 0..x.len() {
                m.see(nl.displacement_sq(c * CHUNK + k, x[k], y[k], gamma_total));
            }
            m
        })
        .reduce(Largest::default, Largest::merge)
        .value()
}
