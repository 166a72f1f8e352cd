//! What each point cost: its share of the work of the stages its branches ran (a stage
//! shared by several branches, such as a ladder rung, is split between them), in
//! particle-steps from the payloads (a shear's are fixed by its plan, a relaxation's are in
//! its record; never the manifest's, which no digest covers), and the CPU seconds as
//! measured (not reproducible: only cost.csv and its CPU-time figure use them).

use crate::engine::Key;
use crate::engine::store::Store;
use crate::study::graph::{Graph, Kind, Point};
use crate::study::payload;
use crate::study::point::PointAnalysis;
use std::collections::HashMap;

/// A point's share of the study's work.
#[derive(Clone, Debug, Default)]
pub struct Work {
    /// Particle-steps of the equilibrate and snapshot stages.
    pub shear: f64,
    /// Particle-steps of the relaxations.
    pub relax: f64,
    /// CPU seconds of the equilibrate and snapshot stages.
    pub shear_cpu: f64,
    /// CPU seconds of each relaxation, in the analysis's order (None where not recorded).
    pub relax_cpu: Vec<Option<f64>>,
}

/// How many branches use each stage.
pub fn stage_shares(graph: &Graph) -> HashMap<Key, usize> {
    let mut shares = HashMap::new();
    for b in &graph.branches {
        for key in b.preparation.iter().chain(&b.snapshots).chain(&b.relaxations) {
            *shares.entry(*key).or_insert(0) += 1;
        }
    }
    shares
}

/// The work of the branches of `point` that its analysis covers.
pub fn of_point(
    graph: &Graph,
    store: &Store,
    shares: &HashMap<Key, usize>,
    point: &Point,
    analysis: &PointAnalysis,
) -> Work {
    let covered = |seed: u64| analysis.shear.iter().any(|s| s.seed == seed);
    let mut w = Work::default();
    // Read each manifest once: the relaxations' CPU seconds are kept for their rows.
    let mut relax_cpu = HashMap::new();
    for &b in &point.branches {
        let b = &graph.branches[b];
        if !covered(b.seed) {
            continue;
        }
        for key in b.preparation.iter().chain(&b.snapshots).chain(&b.relaxations) {
            let share = shares[key] as f64;
            let manifest = store.manifest(key);
            let work = stage_work(graph, store, key) / share;
            match graph.get(key).map(|s| s.kind) {
                Some(Kind::Relax) => {
                    w.relax += work;
                    relax_cpu.insert(*key, relaxation_cpu(graph, store, key));
                }
                _ => {
                    w.shear += work;
                    w.shear_cpu += manifest.map_or(0.0, |m| m.stage_cpu_seconds()) / share;
                }
            }
        }
    }
    w.relax_cpu = analysis
        .relaxations
        .iter()
        .map(|r| {
            let b = point
                .branches
                .iter()
                .map(|&b| &graph.branches[b])
                .find(|b| b.seed == r.seed)?;
            *relax_cpu.get(b.relaxations.get(r.snapshot - 1)?)?
        })
        .collect();
    w
}

/// The CPU seconds of the relaxation whose last stage is `key`: of its stages that ran
/// (None when the last is not stored).
fn relaxation_cpu(graph: &Graph, store: &Store, key: &Key) -> Option<f64> {
    store.manifest(key)?;
    let stages = graph.relaxation_stages(key);
    Some(
        stages
            .iter()
            .filter_map(|k| store.manifest(k))
            .map(|m| m.stage_cpu_seconds())
            .sum(),
    )
}

/// A stage's work in particle-steps: a relaxation's (the whole relaxation's, when `key` is
/// the last of the stages that extend it) from its stored record (0 while it is not
/// stored), a shear's as planned (its steps are fixed).
fn stage_work(graph: &Graph, store: &Store, key: &Key) -> f64 {
    let Some(stage) = graph.get(key) else { return 0.0 };
    match stage.kind {
        // The record of a relaxation's last stage spans the stages that extended it.
        Kind::Relax => match payload::load(store, key) {
            Ok(Some(p)) => p.relaxation().map_or(0.0, |r| (r.steps * stage.n as u64) as f64),
            _ => 0.0,
        },
        _ => stage.particle_steps() as f64,
    }
}
