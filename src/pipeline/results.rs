//! The study's result files, from the finished stages in the store:
//!
//! - `shear.csv`: steady-shear averages per branch (model, n, phi, gdot, seed), with
//!   blocking errors, over the samples of all its snapshot stages;
//! - `timings.csv`: per stage, the work and the wall and CPU time it cost when computed.
//!
//! Everything but `timings.csv` is a pure function of the stored payloads, so two runs
//! with the same seeds write byte-identical files.

use super::graph::{Branch, Graph};
use super::payload::{self, Payload, Sample};
use super::store::Store;
use crate::Result;
use crate::analysis::blocking::{MeanError, blocked_mean};
use crate::error::io_err;
use crate::report::{Table, num, opt, text};
use std::path::{Path, PathBuf};

/// Writes the result files of `graph` into `dir` (created when missing). Branches whose
/// stages are not all finished are left out and counted.
///
/// Returns the files written and the number of branches left out.
pub fn write(graph: &Graph, store: &Store, dir: &Path) -> Result<(Vec<PathBuf>, usize)> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let mut shear = Table::new(&SHEAR_COLUMNS);
    let mut missing = 0;
    for b in &graph.branches {
        match branch_samples(b, store)? {
            Some(samples) => shear.push(shear_row(graph, b, &samples)),
            None => missing += 1,
        }
    }
    let files = vec![dir.join("shear.csv"), dir.join("timings.csv")];
    shear.write(&files[0])?;
    timings(graph, store).write(&files[1])?;
    Ok((files, missing))
}

const SHEAR_COLUMNS: [&str; 19] = [
    "model",
    "n",
    "phi",
    "gdot",
    "seed",
    "snapshots",
    "strain",
    "samples",
    "energy_per_particle",
    "energy_per_particle_err",
    "pressure",
    "pressure_err",
    "shear_stress",
    "shear_stress_err",
    "mu",
    "z",
    "z_err",
    "preparation_particle_steps",
    "shear_particle_steps",
];

/// The samples of a branch's steady shear, in order; None when a snapshot is missing.
fn branch_samples(b: &Branch, store: &Store) -> Result<Option<Vec<Sample>>> {
    let mut all = Vec::new();
    for key in &b.snapshots {
        let Some((_, bytes)) = store.load(key) else {
            return Ok(None);
        };
        match payload::decode::<Payload>(&bytes)? {
            Payload::Shear { samples, .. } => all.extend(samples),
            Payload::Init { .. } => unreachable!("snapshot stages hold shear payloads"),
        }
    }
    Ok(Some(all))
}

fn shear_row(graph: &Graph, b: &Branch, samples: &[Sample]) -> Vec<String> {
    let series = |f: fn(&Sample) -> f64| blocked_mean(&samples.iter().map(f).collect::<Vec<_>>());
    let n = b.n as f64;
    let e = series(|s| s.energy);
    let p = series(|s| s.pressure);
    let sigma = series(|s| s.shear_stress);
    let z = series(|s| s.z);
    let work = |keys: &[super::key::Key]| -> u64 {
        keys.iter()
            .filter_map(|k| graph.get(k))
            .map(|s| s.particle_steps())
            .sum()
    };
    let strain: f64 = b.snapshots.len() as f64 * strain_of(graph, b);
    let scaled = |m: MeanError| (num(m.mean / n), opt(m.error.map(|x| x / n)));
    let (e_mean, e_err) = scaled(e);
    vec![
        text(b.model.name()),
        b.n.to_string(),
        b.phi.to_string(),
        num(b.gdot),
        b.seed.to_string(),
        b.snapshots.len().to_string(),
        num(strain),
        samples.len().to_string(),
        e_mean,
        e_err,
        num(p.mean),
        opt(p.error),
        num(sigma.mean),
        opt(sigma.error),
        num(sigma.mean / p.mean),
        num(z.mean),
        opt(z.error),
        work(&b.preparation).to_string(),
        work(&b.snapshots).to_string(),
    ]
}

/// Strain of one snapshot interval, as integrated (steps * gdot * dt).
fn strain_of(graph: &Graph, b: &Branch) -> f64 {
    match b.snapshots.first().and_then(|k| graph.get(k)).map(|s| &s.work) {
        Some(super::graph::Work::Shear { gdot, dt, steps, .. }) => *steps as f64 * gdot * dt,
        _ => 0.0,
    }
}

/// Wall and CPU time per stage as recorded when it was computed (these differ between
/// runs: they are kept out of every other file).
fn timings(graph: &Graph, store: &Store) -> Table {
    let mut t = Table::new(&[
        "key",
        "kind",
        "label",
        "particle_steps",
        "wall_seconds",
        "cpu_seconds",
        "concurrent_stages",
        "host",
        "finished",
    ]);
    for st in &graph.stages {
        if let Some(m) = store.manifest(&st.key) {
            t.push(vec![
                m.key,
                m.kind,
                text(&m.label),
                m.particle_steps.to_string(),
                num(m.wall_seconds),
                num(m.cpu_seconds),
                m.concurrent_stages.to_string(),
                text(&m.host),
                m.finished,
            ]);
        }
    }
    t
}
