//! The analysis stages: a point's analyze stage reads its seeds' snapshots and
//! relaxations, the fit stage reads the points. Both run from their parents' payloads like
//! any stage; for a study that is not complete, the same analysis is made from whatever
//! branches are complete in the store (and not stored, since its inputs are not those its
//! key names).

use super::fits::{FitSettings, Fits, fit};
use super::graph::{Branch, Graph, Point, Work};
use super::payload::{Payload, load};
use super::point::{Method, PointAnalysis, PointId, SeedInput, analyze};
use crate::engine::Store;
use crate::{Error, Result};

/// What an analyze stage needs besides its parents' payloads.
pub struct PointPlan<'a> {
    pub id: PointId,
    pub method: &'a Method,
    pub seeds: &'a [u64],
    pub snapshots: usize,
    pub relaxations: bool,
}

/// Analyses a point from its `count` parents' payloads, ordered as in its key: for each
/// seed its snapshots, then its relaxations. They are taken one at a time, and of each
/// only what the analysis needs is kept (a snapshot's samples and strain, not its state).
///
/// Errors: a payload that does not decode or is of the wrong kind, or too few of them
/// (a corrupt object).
pub fn point_from(
    plan: &PointPlan,
    count: usize,
    parents: impl Iterator<Item = Result<Payload>>,
) -> Result<PointAnalysis> {
    let per_seed = plan.snapshots * if plan.relaxations { 2 } else { 1 };
    if count != per_seed * plan.seeds.len() || plan.seeds.is_empty() {
        return Err(Error::Corrupt(format!(
            "an analyze stage of {} seeds needs {} parents, given {count}",
            plan.seeds.len(),
            per_seed * plan.seeds.len(),
        )));
    }
    let mut parents = parents;
    let mut seeds = Vec::new();
    for &seed in plan.seeds {
        seeds.push(seed_input(seed, plan.snapshots, parents.by_ref().take(per_seed))?);
    }
    Ok(analyze(plan.id, plan.method, seeds))
}

/// One seed's samples and relaxations from its snapshots, then its relaxations.
fn seed_input(seed: u64, snapshots: usize, payloads: impl IntoIterator<Item = Result<Payload>>) -> Result<SeedInput> {
    let mut input = SeedInput {
        seed,
        snapshots,
        samples: Vec::new(),
        relaxations: Vec::new(),
        force_evaluations: Some(0),
    };
    let mut strains = Vec::with_capacity(snapshots);
    for (k, p) in payloads.into_iter().enumerate() {
        match p? {
            Payload::Shear {
                state,
                samples,
                force_evaluations,
                ..
            } if k < snapshots => {
                strains.push(state.gamma_total);
                input.samples.extend(samples);
                input.force_evaluations = input.force_evaluations.zip(force_evaluations).map(|(a, b)| a + b);
            }
            Payload::Relax(r) | Payload::Unfinished { record: r, .. } if k >= snapshots => {
                input.relaxations.push((strains[k - snapshots], *r))
            }
            _ => {
                return Err(Error::Corrupt(
                    "an analyze stage's parent holds the wrong kind of payload".into(),
                ));
            }
        }
    }
    Ok(input)
}

/// The fits from the fit stage's parents' payloads (the points, in grid order).
///
/// Errors: a parent that is not a point's analysis.
pub fn fits_from(settings: &FitSettings, parents: Vec<Payload>) -> Result<Fits> {
    let points = parents
        .into_iter()
        .map(|p| match p {
            Payload::Point(a) => Ok(*a),
            _ => Err(Error::Corrupt("a fit stage's parent is not an analysis".into())),
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(fit(&points, settings))
}

/// A point's analysis, as stored, or else made from the branches whose snapshots and
/// relaxations are all stored (None when there is none). Also the branches left out.
///
/// Errors: a stored payload that does not decode.
pub fn point_in_store(graph: &Graph, point: &Point, store: &Store) -> Result<(Option<PointAnalysis>, usize)> {
    if let Some(Payload::Point(a)) = load(store, &point.analysis)? {
        return Ok((Some(*a), 0));
    }
    let Some(Work::Analyze {
        id,
        method,
        snapshots,
        relaxations,
        ..
    }) = graph.get(&point.analysis).map(|s| &s.work)
    else {
        unreachable!("a point's analysis is an analyze stage");
    };
    let mut seeds = Vec::new();
    let mut missing = 0;
    for &b in &point.branches {
        let branch = &graph.branches[b];
        match branch_payloads(branch, *relaxations, store)? {
            Some(payloads) => seeds.push(seed_input(branch.seed, *snapshots, payloads.into_iter().map(Ok))?),
            None => missing += 1,
        }
    }
    let analysis = (!seeds.is_empty()).then(|| analyze(*id, method, seeds));
    Ok((analysis, missing))
}

/// The fits, as stored, or else made from the points `points` gives (asked only then).
///
/// Errors: a stored payload that does not decode.
pub fn fits_in_store(graph: &Graph, points: impl FnOnce() -> Vec<PointAnalysis>, store: &Store) -> Result<Fits> {
    if let Some(Payload::Fits(f)) = load(store, &graph.fits)? {
        return Ok(*f);
    }
    match graph.get(&graph.fits).map(|s| &s.work) {
        Some(Work::Fit(settings)) => Ok(fit(&points(), settings)),
        _ => unreachable!("the fits are a fit stage"),
    }
}

/// A branch's snapshot payloads, then its relaxations'; None unless all are stored.
fn branch_payloads(b: &Branch, relaxations: bool, store: &Store) -> Result<Option<Vec<Payload>>> {
    let relax: &[crate::engine::Key] = if relaxations { &b.relaxations } else { &[] };
    let mut out = Vec::new();
    for key in b.snapshots.iter().chain(relax) {
        match load(store, key)? {
            Some(p) => out.push(p),
            None => return Ok(None),
        }
    }
    Ok(Some(out))
}
