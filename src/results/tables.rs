//! The per-branch and per-stage tables: `shear.csv` (steady-shear means of each seed),
//! `relaxations.csv` with `curves/` (each relaxation's measurements and its p(t), E(t)),
//! and `timings.csv` (the measured cost of each stage).

use super::PointResult;
use crate::Result;
use crate::analysis::blocking::MeanError;
use crate::engine::Key;
use crate::engine::store::Store;
use crate::error::io_err;
use crate::protocol::relax::Relaxation;
use crate::protocol::relax::roundoff_pressure;
use crate::protocol::shear::ShearMeans;
use crate::report::figures::{Figure, Series};
use crate::report::{Table, num, opt, text};
use crate::study::graph::{Branch, Graph, Point, Work};
use crate::study::payload::{self, Payload};
use crate::study::point::RelaxRecord;
use std::path::Path;

/// At most this many points' curves in the figure (one each).
const CURVES_SHOWN: usize = 12;

/// The branch of `point` with `seed`.
fn branch_of<'g>(graph: &'g Graph, point: &Point, seed: u64) -> &'g Branch {
    point
        .branches
        .iter()
        .map(|&b| &graph.branches[b])
        .find(|b| b.seed == seed)
        .expect("an analysed seed is a branch of its point")
}

/// shear.csv: one row per seed of every analysed point.
///
/// Errors: a stored preparation stage whose payload does not decode.
pub(super) fn shear(graph: &Graph, store: &Store, points: &[PointResult]) -> Result<Table> {
    let mut t = Table::new(&SHEAR_COLUMNS);
    for p in points {
        for s in &p.analysis.shear {
            let b = branch_of(graph, p.point, s.seed);
            let mut row = shear_row(graph, b, &s.means);
            row.push(integrator_of(graph, b).to_string());
            row.push(opt_count(preparation_evaluations(b, store)?));
            row.push(opt_count(s.force_evaluations));
            t.push(row);
        }
    }
    Ok(t)
}

/// The integrator of a branch's steady shear (its first snapshot stage's).
fn integrator_of(graph: &Graph, b: &Branch) -> &'static str {
    match b.snapshots.first().and_then(|k| graph.get(k)).map(|s| &s.work) {
        Some(Work::Shear { integrator, .. }) => integrator.name(),
        _ => "",
    }
}

/// Force evaluations of a branch's preparation (its equilibrate stages; init takes none),
/// from their payloads (None: one was stored before they were counted).
fn preparation_evaluations(b: &Branch, store: &Store) -> Result<Option<u64>> {
    let mut total = Some(0);
    for key in &b.preparation {
        if let Some(Payload::Shear { force_evaluations, .. }) = payload::load(store, key)? {
            total = total.zip(force_evaluations).map(|(a, b)| a + b);
        }
    }
    Ok(total)
}

fn opt_count(v: Option<u64>) -> String {
    v.map_or(String::new(), |v| v.to_string())
}

/// relaxations.csv, writing each relaxation's curve into `curves` on the way, and the
/// figure of the first few curves.
pub(super) fn relaxations(
    graph: &Graph,
    store: &Store,
    points: &[PointResult],
    curves: &Path,
) -> Result<(Table, Option<Figure>)> {
    std::fs::create_dir_all(curves).map_err(io_err(curves))?;
    let mut t = Table::new(&RELAX_COLUMNS);
    let mut shown = Vec::new();
    let mut written = std::collections::HashSet::new();
    // One curve per point (its first relaxation), coloured by density, dashed for CD: the
    // figure shows how the decay slows towards phi_J.
    let mut densities: Vec<f64> = points.iter().map(|p| p.analysis.id.phi).collect();
    densities.sort_by(f64::total_cmp);
    densities.dedup();
    let mut rates: Vec<f64> = points.iter().map(|p| p.analysis.id.gdot).collect();
    rates.sort_by(|a, b| b.total_cmp(a));
    rates.dedup();
    for p in points {
        for (k, r) in p.analysis.relaxations.iter().enumerate() {
            let b = branch_of(graph, p.point, r.seed);
            let key = b.relaxations[r.snapshot - 1];
            let (relaxation, dt) = stored_relaxation(graph, store, &key)?;
            let name = format!(
                "{}_n{}_phi{}_gdot{:e}_seed{}_snap{}.csv",
                b.model.name(),
                b.n,
                b.phi,
                b.gdot,
                b.seed,
                r.snapshot
            );
            curve_table(&relaxation, dt).write(&curves.join(&name))?;
            written.insert(name);
            if k == 0 && shown.len() < CURVES_SHOWN {
                shown.push(curve_series(b, &relaxation, dt, (&densities, &rates)));
            }
            let mut row = relax_row(b, r, relax_settings(graph, &key));
            row.extend(key_and_digest(store, &key));
            t.push(row);
        }
    }
    remove_stale_curves(curves, &written)?;
    let figure = (!shown.is_empty()).then(|| Figure {
        name: "relaxation_curves".into(),
        title: "Pressure during relaxations".into(),
        x_label: "t / τ₀".into(),
        y_label: "p / (ε / d_s²)".into(),
        // Relaxations near phi_J last 10-100 times longer than the rest: on a linear axis
        // most curves crowded into its first few per cent.
        log_x: true,
        log_y: true,
        series: shown,
        fits: vec![],
        diagonal: false,
    });
    Ok((t, figure))
}

/// Removes the curve files of relaxations no longer in the study (after its grid shrank),
/// so that curves/ holds exactly the rows of relaxations.csv.
fn remove_stale_curves(curves: &Path, written: &std::collections::HashSet<String>) -> Result<()> {
    for entry in std::fs::read_dir(curves).map_err(io_err(curves))? {
        let path = entry.map_err(io_err(curves))?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        if name.ends_with(".csv") && !written.contains(name) {
            std::fs::remove_file(&path).map_err(io_err(&path))?;
        }
    }
    Ok(())
}

/// A relaxation's stored record and its time step.
///
/// Errors: the record is missing or unreadable (it was analysed a moment ago).
fn stored_relaxation(graph: &Graph, store: &Store, key: &Key) -> Result<(Relaxation, f64)> {
    let dt = relax_settings(graph, key).dt;
    match payload::load(store, key)?
        .ok_or_else(|| crate::Error::Corrupt(format!("relaxation {} went missing", key.short())))?
    {
        Payload::Relax(r) | Payload::Unfinished { record: r, .. } => Ok((*r, dt)),
        _ => Err(crate::Error::Corrupt(format!(
            "stage {} holds no relaxation",
            key.short()
        ))),
    }
}

/// A relaxation's curve: coloured by its density, dotted at the second shear rate (and
/// dashed at a third, or for CD), its first point (t = 0) left off the log time axis.
fn curve_series(b: &Branch, r: &Relaxation, dt: f64, (densities, rates): (&[f64], &[f64])) -> Series {
    let colour = densities.iter().position(|&phi| phi == b.phi);
    let rate = rates.iter().position(|&g| g == b.gdot).unwrap_or(0);
    Series {
        label: format!(
            "{}, seed {}",
            super::plots::tag(b.model, Some(b.n), Some(b.phi), Some(b.gdot)),
            b.seed
        ),
        points: (r.curve.iter().filter(|c| c.step > 0))
            .map(|c| (c.step as f64 * dt, c.pressure, None))
            .collect(),
        line: true,
        colour,
        dashed: b.model == crate::physics::Model::Cd || rate >= 2,
        dotted: rate == 1,
        ..Default::default()
    }
}

const RELAX_COLUMNS: [&str; 38] = [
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
    "dz1_paper",
    "rattlers",
    "rattlers_start",
    "p_start",
    "p_end",
    "jammed",
    "ending",
    "fit",
    "fit_jumps",
    "fit_points",
    "fit_t_start",
    "fit_t_end",
    "fit_max_deviation",
    "steps",
    "particle_steps",
    "z1_roundoff",
    "integrator",
    "force_evaluations",
    "hessian_min",
    "force_residual",
    "unstable_looks",
    "unstable_time",
    "last_look",
    "key",
    "digest",
];

/// A relaxation's p(t) and E(t): step, time, energy, pressure.
pub fn curve_table(r: &Relaxation, dt: f64) -> Table {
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

/// The settings of relax stage `key`.
fn relax_settings<'a>(graph: &'a Graph, key: &Key) -> &'a crate::protocol::relax::RelaxSettings {
    match graph.get(key).map(|s| &s.work) {
        Some(Work::Relax { settings, .. }) => settings,
        _ => unreachable!("a relax stage"),
    }
}

/// One relaxation's row (its settings say whether its positions had low parts and how
/// it was stepped).
fn relax_row(b: &Branch, r: &RelaxRecord, settings: &crate::protocol::relax::RelaxSettings) -> Vec<String> {
    let s = &r.summary;
    let fine = settings.compensated;
    let mut row = branch_cells(b);
    row.extend(vec![
        r.snapshot.to_string(),
        num(r.strain),
        opt(s.tau1),
        opt(s.tau1_err),
        opt(s.tau_spec),
        opt(s.z1),
        opt(s.z1_start),
        opt(s.dz1),
        opt(s.dz1_paper),
        s.rattlers.to_string(),
        s.rattlers_start.to_string(),
        num(s.p_start),
        num(s.p_end),
        s.jammed.to_string(),
        s.ending.name().into(),
        s.fit.clone(),
        s.fit_jumps.to_string(),
        s.fit_points.map_or(String::new(), |k| k.to_string()),
        opt(s.fit_t_start),
        opt(s.fit_t_end),
        opt(s.fit_max_deviation),
        s.steps.to_string(),
        (s.steps * b.n as u64).to_string(),
        // Ended below the positions' resolution: the network counted there is round-off
        // (an early stop ends above it).
        (s.z1.is_some() && s.p_end < roundoff_pressure(b.n, b.phi, fine)).to_string(),
        settings.integrator.name().into(),
        s.force_evaluations.map_or(String::new(), |f| f.to_string()),
        opt(s.hessian_min),
        opt(s.force_residual),
        s.unstable_looks.to_string(),
        opt(s.unstable_time),
        s.last_look.clone().unwrap_or_default(),
    ]);
    row
}

/// A stage's key and the digest of its stored payload (empty while it is not stored): what
/// `jampipe verify` checks a row against.
pub(super) fn key_and_digest(store: &Store, key: &Key) -> [String; 2] {
    [key.hex(), store.manifest(key).map_or(String::new(), |m| m.digest)]
}

/// Every stored stage of the study: kind, key and payload digest, in graph order (the
/// `digests` file that `jampipe verify --digests` reads).
pub(super) fn digests(graph: &Graph, store: &Store) -> Table {
    let mut t = Table::new(&["kind", "key", "digest"]);
    for s in &graph.stages {
        if let Some(m) = store.manifest(&s.key) {
            t.push(vec![s.kind.name().to_string(), s.key.hex(), m.digest]);
        }
    }
    t
}

/// The cells naming a branch: model, n, phi, gdot, seed.
fn branch_cells(b: &Branch) -> Vec<String> {
    vec![
        text(b.model.name()),
        b.n.to_string(),
        b.phi.to_string(),
        num(b.gdot),
        b.seed.to_string(),
    ]
}

const SHEAR_COLUMNS: [&str; 30] = [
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
    "pressure_dis",
    "pressure_dis_err",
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
    "integrator",
    "preparation_force_evaluations",
    "shear_force_evaluations",
];

fn shear_row(graph: &Graph, b: &Branch, m: &ShearMeans) -> Vec<String> {
    let n = b.n as f64;
    let (e, p, sigma, z) = (m.energy, m.pressure, m.shear_stress, m.z);
    let work = |keys: &[Key]| -> u64 {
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
        num(m.pressure_dis.mean),
        opt(m.pressure_dis.error),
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

/// Wall and CPU time per stage as recorded when it was computed (these differ between
/// runs: they are kept out of every other file).
pub(super) fn timings(graph: &Graph, store: &Store) -> Table {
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
