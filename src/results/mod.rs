//! The study's result files, from the finished stages in the store:
//!
//! - `shear.csv`: steady-shear averages per branch (model, n, phi, gdot, seed), with
//!   blocking errors, over the samples of all its snapshot stages;
//! - `relaxations.csv`: one row per relaxation (tau_1 fitted here from the stored p(t),
//!   tau_spec, contacts), and `curves/<branch>_snap<k>.csv` with each p(t), E(t);
//! - `timings.csv`: per stage, the work and the wall and CPU time it cost when computed;
//! - `points.csv`, `summary.json`, `figures/` (see `points`, `plots`);
//! - `cost.csv` and `figures/error_against_cpu_time.*`: the error of tau_a against the
//!   work and the CPU seconds spent (see `cost`).
//!
//! Everything but the measured seconds (`timings.csv`, `cost.csv`,
//! `error_against_cpu_time`) is a pure function of the stored payloads, so two runs with
//! the same seeds write byte-identical files.

mod cost;
mod plots;
pub mod points;

use crate::protocol::shear::Sample;
use crate::study::graph::{Branch, Graph, Work};
use crate::study::payload::{self, Payload};

use crate::Result;
use crate::analysis::blocking::{MeanError, blocked_mean};
use crate::analysis::fit::FitWindow;
use crate::engine::store::{Manifest, Store};
use crate::error::io_err;
use crate::protocol::relax::{Relaxation, Summary, summarize};
use crate::report::figures::{Figure, Series, draw};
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
    let mut means = Vec::new();
    for b in &graph.branches {
        let m = branch_samples(b, store)?.map(|samples| shear_means(graph, b, &samples));
        match &m {
            Some(m) => shear.push(shear_row(graph, b, m)),
            None => missing += 1,
        }
        means.push(m);
    }
    let mut files = vec![dir.join("shear.csv"), dir.join("timings.csv")];
    shear.write(&files[0])?;
    timings(graph, store).write(&files[1])?;
    let mut summaries = vec![Vec::new(); graph.branches.len()];
    let mut curves = Vec::new();
    if let Some(window) = &graph.fit {
        let (table, curves_missing, figure) = relaxations(graph, store, window, &dir.join("curves"), &mut summaries)?;
        curves.extend(figure);
        files.push(dir.join("relaxations.csv"));
        table.write(&files[2])?;
        missing += curves_missing;
    }
    let mut analysis = points::analyze(graph, store, &means, &summaries);
    files.push(dir.join("points.csv"));
    analysis.table.write(&files[files.len() - 1])?;
    files.push(dir.join("cost.csv"));
    analysis.cost.write(&files[files.len() - 1])?;
    analysis.figures.extend(curves);
    let figures = dir.join("figures");
    std::fs::create_dir_all(&figures).map_err(io_err(&figures))?;
    let mut drawn = Vec::new();
    for fig in &analysis.figures {
        files.extend(draw(fig, &figures)?);
        drawn.push(fig.name.clone());
    }
    analysis.summary["figures"] = serde_json::json!(drawn);
    files.push(dir.join("summary.json"));
    let json = serde_json::to_string_pretty(&analysis.summary).expect("json") + "\n";
    crate::report::write_atomic(&files[files.len() - 1], json.as_bytes())?;
    Ok((files, missing))
}

const RELAX_COLUMNS: [&str; 26] = [
    "model",
    "n",
    "phi",
    "gdot",
    "seed",
    "snapshot",
    "strain",
    "tau1",
    "tau1_err",
    "tau_spec",
    "z1",
    "z1_start",
    "dz1",
    "rattlers",
    "rattlers_start",
    "p_start",
    "p_end",
    "jammed",
    "ending",
    "fit",
    "fit_points",
    "fit_t_start",
    "fit_t_end",
    "fit_max_deviation",
    "steps",
    "particle_steps",
];

/// The relaxation table, writing each curve on the way; also the number of branches with
/// relaxations missing.
fn relaxations(
    graph: &Graph,
    store: &Store,
    window: &FitWindow,
    curves: &Path,
    summaries: &mut [Vec<Summary>],
) -> Result<(Table, usize, Option<Figure>)> {
    std::fs::create_dir_all(curves).map_err(io_err(curves))?;
    let mut t = Table::new(&RELAX_COLUMNS);
    let mut missing = 0;
    // The first few relaxations of the study, for the figure of p(t).
    let mut shown = Vec::new();
    for (bi, b) in graph.branches.iter().enumerate() {
        let mut complete = true;
        for (k, (snap, relax)) in b.snapshots.iter().zip(&b.relaxations).enumerate() {
            let (Some(snap), Some((manifest, relax))) = (load(store, snap)?, load_with_manifest(store, relax)?) else {
                complete = false;
                continue;
            };
            let Payload::Relax(r) = relax else {
                unreachable!("relax stages hold relaxations")
            };
            let dt = match graph.get(&b.relaxations[k]).map(|s| &s.work) {
                Some(Work::Relax { settings, .. }) => settings.dt,
                _ => unreachable!("a relax stage"),
            };
            let name = format!(
                "{}_n{}_phi{}_gdot{:e}_seed{}_snap{}.csv",
                b.model.name(),
                b.n,
                b.phi,
                b.gdot,
                b.seed,
                k + 1
            );
            curve_table(&r, dt).write(&curves.join(name))?;
            if shown.len() < CURVES_SHOWN {
                shown.push(Series {
                    label: format!(
                        "{} N={} phi={} gdot={:e} seed={} snapshot {}",
                        b.model.name(),
                        b.n,
                        b.phi,
                        b.gdot,
                        b.seed,
                        k + 1
                    ),
                    points: r.curve.iter().map(|c| (c.step as f64 * dt, c.pressure, None)).collect(),
                    line: true,
                    ..Default::default()
                });
            }
            let strain = snap.state().map_or(f64::NAN, |s| s.gamma_total);
            let mut s = summarize(&r, dt, window);
            s.cpu_seconds = Some(manifest.stage_cpu_seconds());
            t.push(relax_row(b, k + 1, strain, &s));
            summaries[bi].push(s);
        }
        missing += usize::from(!complete);
    }
    let figure = (!shown.is_empty()).then(|| Figure {
        name: "relaxation_curves".into(),
        title: "Pressure during relaxations".into(),
        x_label: "t / τ₀".into(),
        y_label: "p".into(),
        log_x: false,
        log_y: true,
        series: shown,
        fits: vec![],
        diagonal: false,
    });
    Ok((t, missing, figure))
}

/// Relaxations drawn in the figure of p(t).
const CURVES_SHOWN: usize = 4;

fn load(store: &Store, key: &crate::engine::key::Key) -> Result<Option<Payload>> {
    Ok(load_with_manifest(store, key)?.map(|(_, p)| p))
}

fn load_with_manifest(store: &Store, key: &crate::engine::key::Key) -> Result<Option<(Manifest, Payload)>> {
    match store.load(key) {
        Some((m, bytes)) => Ok(Some((m, payload::decode::<Payload>(&bytes)?))),
        None => Ok(None),
    }
}

fn curve_table(r: &Relaxation, dt: f64) -> Table {
    let mut t = Table::new(&["step", "time", "energy", "pressure"]);
    for c in &r.curve {
        t.push(vec![
            c.step.to_string(),
            num(c.step as f64 * dt),
            num(c.energy),
            num(c.pressure),
        ]);
    }
    t
}

/// One relaxation's row.
fn relax_row(b: &Branch, snapshot: usize, strain: f64, s: &Summary) -> Vec<String> {
    let mut row = branch_cells(b);
    row.extend(vec![
        snapshot.to_string(),
        num(strain),
        opt(s.tau1),
        opt(s.tau1_err),
        opt(s.tau_spec),
        opt(s.z1),
        opt(s.z1_start),
        opt(s.dz1),
        s.rattlers.to_string(),
        s.rattlers_start.to_string(),
        num(s.p_start),
        num(s.p_end),
        s.jammed.to_string(),
        s.ending.into(),
        s.fit.clone(),
        s.fit_points.map_or(String::new(), |k| k.to_string()),
        opt(s.fit_t_start),
        opt(s.fit_t_end),
        opt(s.fit_max_deviation),
        s.steps.to_string(),
        (s.steps * b.n as u64).to_string(),
    ]);
    row
}

/// The cells naming a branch: model, n, phi, gdot, seed.
pub(crate) fn branch_cells(b: &Branch) -> Vec<String> {
    vec![
        text(b.model.name()),
        b.n.to_string(),
        b.phi.to_string(),
        num(b.gdot),
        b.seed.to_string(),
    ]
}

const SHEAR_COLUMNS: [&str; 25] = [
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
    "shear_stress_el",
    "shear_stress_el_err",
    "shear_stress_dis",
    "shear_stress_dis_err",
    "kinetic_energy",
    "kinetic_energy_err",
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
            _ => unreachable!("snapshot stages hold shear payloads"),
        }
    }
    Ok(Some(all))
}

/// Steady-shear averages of one branch, each with its blocking error.
#[derive(Clone, Copy, Debug)]
pub struct ShearMeans {
    /// Total energy E (not per particle).
    pub energy: MeanError,
    pub pressure: MeanError,
    pub shear_stress: MeanError,
    pub shear_stress_el: MeanError,
    pub shear_stress_dis: MeanError,
    pub kinetic_energy: MeanError,
    pub z: MeanError,
    pub strain: f64,
    pub samples: usize,
}

fn shear_means(graph: &Graph, b: &Branch, samples: &[Sample]) -> ShearMeans {
    let series = |f: fn(&Sample) -> f64| blocked_mean(&samples.iter().map(f).collect::<Vec<_>>());
    ShearMeans {
        energy: series(|s| s.energy),
        pressure: series(|s| s.pressure),
        shear_stress: series(|s| s.shear_stress),
        shear_stress_el: series(|s| s.shear_stress - s.shear_stress_dis),
        shear_stress_dis: series(|s| s.shear_stress_dis),
        kinetic_energy: series(|s| s.kinetic_energy),
        z: series(|s| s.z),
        strain: b.snapshots.len() as f64 * strain_of(graph, b),
        samples: samples.len(),
    }
}

fn shear_row(graph: &Graph, b: &Branch, m: &ShearMeans) -> Vec<String> {
    let n = b.n as f64;
    let (e, p, sigma, z) = (m.energy, m.pressure, m.shear_stress, m.z);
    let work = |keys: &[crate::engine::key::Key]| -> u64 {
        keys.iter()
            .filter_map(|k| graph.get(k))
            .map(|s| s.particle_steps())
            .sum()
    };
    let scaled = |m: MeanError| (num(m.mean / n), opt(m.error.map(|x| x / n)));
    let (e_mean, e_err) = scaled(e);
    let mut row = branch_cells(b);
    row.extend(vec![
        b.snapshots.len().to_string(),
        num(m.strain),
        m.samples.to_string(),
        e_mean,
        e_err,
        num(p.mean),
        opt(p.error),
        num(sigma.mean),
        opt(sigma.error),
        num(m.shear_stress_el.mean),
        opt(m.shear_stress_el.error),
        num(m.shear_stress_dis.mean),
        opt(m.shear_stress_dis.error),
        num(m.kinetic_energy.mean),
        opt(m.kinetic_energy.error),
        num(sigma.mean / p.mean),
        num(z.mean),
        opt(z.error),
        work(&b.preparation).to_string(),
        work(&b.snapshots).to_string(),
    ]);
    row
}

/// Strain of one snapshot interval, as integrated (steps * gdot * dt).
fn strain_of(graph: &Graph, b: &Branch) -> f64 {
    match b.snapshots.first().and_then(|k| graph.get(k)).map(|s| &s.work) {
        Some(Work::Shear { gdot, dt, steps, .. }) => *steps as f64 * gdot * dt,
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
        "resumed_particle_steps",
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
                m.resumed_particle_steps.to_string(),
                text(&m.host),
                m.finished,
            ]);
        }
    }
    t
}
