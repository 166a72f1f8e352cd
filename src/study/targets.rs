//! Precision targets: a pipeline that names the errors it needs at every point. Its seeds
//! and strain are a pilot; a point whose stored analysis misses a target is given more
//! steady-shear strain per seed (more snapshots and relaxations from the same shear, every
//! stored stage reused), then more seeds, within the caps. The size of each extension
//! follows from the analysis alone, so a rerun, a resumed run and every worker extend the
//! same way, and the store stays bit-identical across them.

use super::graph::Graph;
pub use super::graph::Size;
use super::payload::{Payload, load};
use super::point::PointAnalysis;
use super::spec::Pipeline;
pub use super::values::Targets;
use crate::Result;
use crate::engine::{Key, Store};
use serde::Serialize;

/// The most a point's work (seeds x snapshots) grows in one extension: the pilot's error
/// comes from few groups and is itself uncertain by 40-70 % (points.csv
/// `tau_a_err_rel_uncertainty`), so the factor it predicts, its square, can be off by 2-3x;
/// a larger step would risk spending several times what the target needs.
pub const MAX_GROWTH: f64 = 4.0;

/// One target of a point: the error reached (None: the analysis has none, e.g. fewer
/// than two measured relaxations) against the error asked.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Reached {
    pub quantity: &'static str,
    /// Relative (error / value) or absolute, as the target.
    pub relative: bool,
    pub error: Option<f64>,
    pub target: f64,
    /// The quantity has no value at all although the point has relaxations: none of them
    /// gave a tau_1 (all stuck, jammed or refused). More of the same is no way to an
    /// error, so the point stops there.
    pub unmeasurable: bool,
}

impl Reached {
    pub fn met(&self) -> bool {
        self.error.is_some_and(|e| e <= self.target)
    }

    /// The factor of work that would bring the error to the target at 1/sqrt(work); 2
    /// without an error (double the work until there is one).
    pub fn factor(&self) -> f64 {
        self.error.map_or(2.0, |e| (e / self.target).powi(2))
    }
}

/// Where a point stands against its targets.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Its analysis at the current size is not stored yet.
    Pending,
    Met,
    /// It misses a target and is extended to this size.
    Extended(Size),
    /// It misses a target and the caps allow no more work.
    Capped,
}

/// A point's targets: its current size, its status, and the errors of every analysis
/// stored on the way to it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PointTargets {
    pub size: Size,
    pub status: Status,
    /// Every size analysed so far, pilot first, with the errors reached there: the
    /// prediction of each extension checked against what it gave. The last is smaller
    /// than `size` while an extension is pending.
    pub history: Vec<(Size, Vec<Reached>)>,
    /// The size the pilot's errors predicted for meeting every target, and whether the
    /// caps stopped short of it (None before the pilot's analysis).
    pub pilot_prediction: Option<(Size, bool)>,
}

impl PointTargets {
    /// The size of the latest stored analysis (None: none yet).
    pub fn measured_at(&self) -> Option<Size> {
        self.history.last().map(|(s, _)| *s)
    }

    /// The errors of the latest stored analysis (empty: none yet).
    pub fn reached(&self) -> &[Reached] {
        self.history.last().map_or(&[], |(_, r)| r)
    }

    /// One line: `met`, `pending`, `extended to S seeds x K snapshots`, or `capped` with
    /// the targets missed (error above target, or no error).
    pub fn describe(&self) -> String {
        let missed: Vec<String> = self
            .reached()
            .iter()
            .filter(|r| !r.met())
            .map(|r| match r.error {
                Some(e) => format!("{} {e:.2e} > {:.2e}", r.quantity, r.target),
                None if r.unmeasurable => format!(
                    "{} cannot be measured (no relaxation gave a tau_1: all stuck, jammed or refused)",
                    r.quantity
                ),
                None => format!("{} no error", r.quantity),
            })
            .collect();
        match self.status {
            Status::Pending if missed.is_empty() => "pending".into(),
            Status::Pending => format!("pending ({} at the last size)", missed.join(", ")),
            Status::Met => "met".into(),
            Status::Extended(s) => format!(
                "extended to {} seeds x {} snapshots ({})",
                s.seeds,
                s.snapshots,
                missed.join(", ")
            ),
            Status::Capped if self.reached().iter().any(|r| r.unmeasurable) => {
                format!("stopped: {}", missed.join(", "))
            }
            Status::Capped => format!("capped: {} (max_seeds and max_strain reached)", missed.join(", ")),
        }
    }
}

/// The errors a point's analysis reached against each target.
pub fn reached(t: &Targets, a: &PointAnalysis) -> Vec<Reached> {
    t.asked()
        .into_iter()
        .map(|(quantity, target, relative)| {
            let estimate = match quantity {
                "tau_a" => a.stats.tau_a,
                "eta_p" => Some(a.derived.eta_p),
                "tau_diss" => Some(a.derived.tau_diss),
                "z1" => a.stats.z1_a,
                _ => a.stats.dz_a,
            };
            let unmeasurable = estimate.is_none() && a.stats.count > 0;
            let error = estimate.and_then(|e| match relative {
                true => e.error.map(|x| x / e.value.abs()),
                false => e.error,
            });
            Reached {
                quantity,
                relative,
                error: error.filter(|e| e.is_finite()),
                target,
                unmeasurable,
            }
        })
        .collect()
}

/// What follows for a point of size `size` whose analysis reached `reached`: met, or
/// extended (more snapshots per seed up to max_strain, then more seeds up to max_seeds,
/// by the largest factor any target asks, at most [`MAX_GROWTH`]), or capped.
pub fn next(t: &Targets, p: &Pipeline, size: Size, reached: &[Reached]) -> Status {
    if reached.iter().all(Reached::met) {
        return Status::Met;
    }
    if reached.iter().any(|r| r.unmeasurable) {
        return Status::Capped;
    }
    let grown = grow(t, p, size, factor(reached).min(MAX_GROWTH));
    if grown == size {
        Status::Capped
    } else {
        Status::Extended(grown)
    }
}

/// The size at which the errors reached at `size` would meet every target, at 1/sqrt(work)
/// and within the caps (what `plan` predicts), and whether the caps stop short of it.
pub fn predicted(t: &Targets, p: &Pipeline, size: Size, reached: &[Reached]) -> (Size, bool) {
    let grown = grow(t, p, size, factor(reached));
    (grown, grown.work() < asked(size, reached))
}

/// The relaxations (seeds x snapshots) the errors reached at `size` ask for every target,
/// at 1/sqrt(work) and without the caps.
pub fn asked(size: Size, reached: &[Reached]) -> f64 {
    (size.work() * factor(reached)).ceil()
}

/// The largest factor of work any target asks (at least 1).
fn factor(reached: &[Reached]) -> f64 {
    reached.iter().map(Reached::factor).fold(1.0, f64::max)
}

/// `size` with `factor` times its work: more snapshots per seed up to max_strain, then
/// more seeds up to max_seeds, rounded up to whole snapshots and seeds.
fn grow(t: &Targets, p: &Pipeline, size: Size, factor: f64) -> Size {
    let need = (size.work() * factor).ceil();
    let max_snapshots = p.snapshots_in(t.max_strain.0);
    let per_seed = (need / size.seeds as f64).ceil() as u64;
    let snapshots = per_seed.clamp(size.snapshots, max_snapshots.max(size.snapshots));
    let seeds = match snapshots as f64 * size.seeds as f64 >= need {
        true => size.seeds,
        false => ((need / snapshots as f64).ceil() as usize).clamp(size.seeds, t.max_seeds.0 as usize),
    };
    Size { seeds, snapshots }
}

/// A pipeline's graph at the sizes its stored analyses lead to.
pub struct Expansion {
    pub graph: Graph,
    /// Where each point of the graph stands (empty without targets).
    pub points: Vec<PointTargets>,
    /// The analyze and fit stages of the smaller sizes on the way (each decided an
    /// extension, so `gc` keeps them: without them the expansion would stop at the pilot).
    pub superseded: Vec<Key>,
}

/// The pipeline's graph with every point at the size its stored analyses lead to (the
/// pilot's without targets), and where each point stands. Deterministic in the store: a
/// point grows only from an analysis stored at its current size.
///
/// Errors: a stored analysis that does not decode.
pub fn expand(p: &Pipeline, store: &Store) -> Result<Expansion> {
    let mut sizes = Size::pilots(p);
    let mut superseded = Vec::new();
    let mut previous: Vec<PointTargets> = Vec::new();
    loop {
        let graph = Graph::expand_sized(p, &sizes);
        let Some(t) = &p.targets else {
            return Ok(Expansion {
                graph,
                points: Vec::new(),
                superseded,
            });
        };
        let mut states = Vec::new();
        for (i, (point, &size)) in graph.points.iter().zip(&sizes).enumerate() {
            let before = previous.get(i);
            // A point that did not grow stands where it stood: its analysis is not read again.
            if let Some(s) = before.filter(|s| s.size == size) {
                states.push(s.clone());
                continue;
            }
            let mut state = before.cloned().unwrap_or(PointTargets {
                size,
                status: Status::Pending,
                history: Vec::new(),
                pilot_prediction: None,
            });
            (state.size, state.status) = (size, Status::Pending);
            if let Some(Payload::Point(a)) = load(store, &point.analysis)? {
                let reached = reached(t, &a);
                state.status = next(t, p, size, &reached);
                state.history.push((size, reached));
                let (pilot, first) = &state.history[0];
                state.pilot_prediction = Some(predicted(t, p, *pilot, first));
            }
            states.push(state);
        }
        let grown: Vec<Size> = states
            .iter()
            .map(|s| match s.status {
                Status::Extended(to) => to,
                _ => s.size,
            })
            .collect();
        if grown == sizes {
            return Ok(Expansion {
                graph,
                points: states,
                superseded,
            });
        }
        superseded.extend(graph.points.iter().map(|pt| pt.analysis));
        superseded.push(graph.fits);
        sizes = grown;
        previous = states;
    }
}

#[cfg(test)]
mod tests;
