//! What each point cost: its share of the work of the stages its branches ran (a stage
//! shared by several branches, such as a ladder rung, is split between them), in
//! particle-steps as recorded, and the CPU seconds as measured (not reproducible: only
//! cost.csv and its CPU-time figure use them).

use crate::engine::Key;
use crate::engine::store::{Manifest, Store};
use crate::study::graph::{Graph, Kind, Point};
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
            let work = stage_work(graph, manifest.as_ref(), key) / share;
            match graph.get(key).map(|s| s.kind) {
                Some(Kind::Relax) => {
                    w.relax += work;
                    relax_cpu.insert(*key, manifest.map(|m| m.stage_cpu_seconds()));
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

/// A stage's work: as recorded when it was computed, else as planned.
fn stage_work(graph: &Graph, manifest: Option<&Manifest>, key: &Key) -> f64 {
    match manifest {
        Some(m) => m.particle_steps as f64,
        None => graph.get(key).map_or(0.0, |s| s.particle_steps() as f64),
    }
}
