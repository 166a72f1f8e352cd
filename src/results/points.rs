//! The analysis of a study per point (model, n, phi, gdot): steady-shear averages over the
//! seeds, relaxation statistics, and the power-law fits across points, written as
//! `points.csv` and `summary.json`.
//!
//! Errors: steady-shear means combine the seeds' blocking errors as independent runs;
//! ratios (mu, tau_diss, tau / eta_p) propagate them to first order as if independent
//! (an overestimate for positively correlated quantities such as E and sigma);
//! relaxation statistics use the jackknife over the relaxations of the point.

use super::ShearMeans;
use crate::analysis::blocking::MeanError;
use crate::analysis::powerlaw::{PowerLaw, fit_power_law};
use crate::analysis::stats::{Estimate, geometric_mean, jackknife, mean, relative_spread, spread};
use crate::engine::key::Key;
use crate::engine::store::{Manifest, Store};
use crate::physics::Model;
use crate::physics::state::box_side;
use crate::protocol::relax::Summary;
use crate::report::{Table, num, opt, text};
use crate::study::graph::{Graph, Kind};
use serde_json::{Value, json};
use std::collections::HashMap;

/// One point of the study and everything measured at it.
pub(super) struct Point {
    pub(super) model: Model,
    pub(super) n: usize,
    pub(super) phi: f64,
    pub(super) gdot: f64,
    seeds: usize,
    strain: f64,
    energy_per_particle: Estimate,
    pressure: Estimate,
    shear_stress: Estimate,
    z: Estimate,
    pub(super) relax: Vec<Summary>,
    /// This point's share of the work of its stages (a shared stage is split between
    /// the branches that use it).
    pub(super) shear_work: f64,
    relax_work: f64,
    /// The same share of the CPU seconds of the equilibrate and snapshot stages, as
    /// measured (not reproducible: only cost.csv and its figure use it).
    pub(super) shear_cpu: f64,
}

const COLUMNS: [&str; 43] = [
    "model",
    "n",
    "phi",
    "gdot",
    "seeds",
    "strain",
    "energy_per_particle",
    "energy_per_particle_err",
    "pressure",
    "pressure_err",
    "shear_stress",
    "shear_stress_err",
    "mu",
    "mu_err",
    "z",
    "z_err",
    "eta_p",
    "eta_p_err",
    "eta",
    "eta_err",
    "tau_diss",
    "tau_diss_err",
    "relaxations",
    "jammed",
    "fitted",
    "tau_a",
    "tau_a_err",
    "tau_g",
    "tau_g_err",
    "with_z1",
    "dz_a",
    "dz_a_err",
    "dz_g",
    "dz_g_err",
    "s_z1",
    "s_z1_err",
    "s_tau1_rel",
    "s_tau1_rel_err",
    "tau_over_eta_p",
    "tau_over_eta_p_err",
    "particle_steps",
    "particle_steps_shear",
    "particle_steps_relax",
];

/// What the analysis of a study produces.
pub struct Analysis {
    /// points.csv.
    pub table: Table,
    /// cost.csv: the error of tau_a against the work and CPU time spent (see `cost`).
    pub cost: Table,
    /// summary.json: the fits, and which figures were drawn or skipped.
    pub summary: Value,
    pub figures: Vec<crate::report::figures::Figure>,
}

/// points.csv, the fits of summary.json and the figures of the points.
pub fn analyze(graph: &Graph, store: &Store, means: &[Option<ShearMeans>], relax: &[Vec<Summary>]) -> Analysis {
    let points = collect(graph, store, means, relax);
    let mut table = Table::new(&COLUMNS);
    for p in &points {
        table.push(row(p));
    }
    let summary = fits(graph, &points);
    let figures = super::plots::figures(graph, &points, &summary);
    Analysis {
        table,
        cost: super::cost::table(&points),
        summary,
        figures,
    }
}

/// Groups the branches by point, in grid order; branches without shear results are left
/// out.
fn collect(graph: &Graph, store: &Store, means: &[Option<ShearMeans>], relax: &[Vec<Summary>]) -> Vec<Point> {
    let shares = stage_shares(graph);
    let mut order: Vec<(Model, usize, u64, u64)> = Vec::new();
    let mut groups: HashMap<(Model, usize, u64, u64), Vec<usize>> = HashMap::new();
    for (i, b) in graph.branches.iter().enumerate() {
        if means[i].is_none() {
            continue;
        }
        let k = (b.model, b.n, b.phi.to_bits(), b.gdot.to_bits());
        if !groups.contains_key(&k) {
            order.push(k);
        }
        groups.entry(k).or_default().push(i);
    }
    order
        .iter()
        .map(|k| {
            let members = &groups[k];
            let b0 = &graph.branches[members[0]];
            let ms: Vec<&ShearMeans> = members.iter().filter_map(|&i| means[i].as_ref()).collect();
            let n = b0.n as f64;
            let (mut shear_work, mut relax_work, mut shear_cpu) = (0.0, 0.0, 0.0);
            for &i in members {
                let b = &graph.branches[i];
                for key in b.preparation.iter().chain(&b.snapshots).chain(&b.relaxations) {
                    let share = shares[key] as f64;
                    let manifest = store.manifest(key);
                    let work = stage_work(graph, manifest.as_ref(), key) / share;
                    match graph.get(key).map(|s| s.kind) {
                        Some(Kind::Relax) => relax_work += work,
                        _ => {
                            shear_work += work;
                            shear_cpu += manifest.map_or(0.0, |m| m.stage_cpu_seconds()) / share;
                        }
                    }
                }
            }
            Point {
                model: b0.model,
                n: b0.n,
                phi: b0.phi,
                gdot: b0.gdot,
                seeds: members.len(),
                strain: ms.iter().map(|m| m.strain).sum(),
                energy_per_particle: scale(combine(ms.iter().map(|m| m.energy)), 1.0 / n),
                pressure: combine(ms.iter().map(|m| m.pressure)),
                shear_stress: combine(ms.iter().map(|m| m.shear_stress)),
                z: combine(ms.iter().map(|m| m.z)),
                relax: members.iter().flat_map(|&i| relax[i].iter().cloned()).collect(),
                shear_work,
                relax_work,
                shear_cpu,
            }
        })
        .collect()
}

/// The quantities derived from the steady-shear means.
pub(super) struct Derived {
    mu: Estimate,
    pub(super) eta_p: Estimate,
    eta: Estimate,
    pub(super) tau_diss: Estimate,
}

impl Point {
    pub(super) fn derived(&self) -> Derived {
        let v = box_side(self.n, self.phi).powi(2);
        let (p, sigma) = (self.pressure, self.shear_stress);
        let energy = scale(self.energy_per_particle, self.n as f64);
        Derived {
            mu: product(sigma.value / p.value, &[(sigma, 1.0), (p, -1.0)]),
            eta_p: scale(p, 1.0 / self.gdot),
            eta: scale(sigma, 1.0 / self.gdot),
            // tau_diss = 2 E / (V sigma gdot), E the total energy.
            tau_diss: product(
                2.0 * energy.value / (v * sigma.value * self.gdot),
                &[(energy, 1.0), (sigma, -1.0)],
            ),
        }
    }
}

/// How many branches use each stage (a shared ladder rung is split between them).
fn stage_shares(graph: &Graph) -> HashMap<Key, usize> {
    let mut shares = HashMap::new();
    for b in &graph.branches {
        for key in b.preparation.iter().chain(&b.snapshots).chain(&b.relaxations) {
            *shares.entry(*key).or_insert(0) += 1;
        }
    }
    shares
}

/// A stage's work: as recorded when it was computed, else as planned.
fn stage_work(graph: &Graph, manifest: Option<&Manifest>, key: &Key) -> f64 {
    match manifest {
        Some(m) => m.particle_steps as f64,
        None => graph.get(key).map_or(0.0, |s| s.particle_steps() as f64),
    }
}

/// The mean over independent runs of equal length, with the error of the mean of means.
fn combine(runs: impl Iterator<Item = MeanError>) -> Estimate {
    let runs: Vec<MeanError> = runs.collect();
    let k = runs.len() as f64;
    let value = runs.iter().map(|r| r.mean).sum::<f64>() / k;
    let error = runs
        .iter()
        .map(|r| r.error.map(|e| e * e))
        .sum::<Option<f64>>()
        .map(|v| v.sqrt() / k);
    Estimate { value, error }
}

fn scale(e: Estimate, f: f64) -> Estimate {
    Estimate {
        value: e.value * f,
        error: e.error.map(|x| x * f.abs()),
    }
}

/// a * b^s * c^t ... with relative errors added in quadrature.
fn product(value: f64, parts: &[(Estimate, f64)]) -> Estimate {
    let rel2 = parts
        .iter()
        .map(|(e, power)| e.error.map(|x| (power * x / e.value).powi(2)))
        .sum::<Option<f64>>();
    Estimate {
        value,
        error: rel2.map(|r| r.sqrt() * value.abs()),
    }
}

/// Relaxation statistics of a point.
pub(super) struct RelaxStats {
    count: usize,
    jammed: usize,
    fitted: usize,
    pub(super) tau_a: Option<Estimate>,
    pub(super) tau_g: Option<Estimate>,
    with_z1: usize,
    dz_a: Option<Estimate>,
    dz_g: Option<Estimate>,
    pub(super) s_z1: Option<Estimate>,
    pub(super) s_tau1_rel: Option<Estimate>,
}

pub(super) fn relax_stats(relax: &[Summary]) -> RelaxStats {
    let taus: Vec<f64> = relax.iter().filter(|s| !s.jammed).filter_map(|s| s.tau1).collect();
    let dz: Vec<f64> = relax
        .iter()
        .filter(|s| !s.jammed)
        .filter_map(|s| s.dz1)
        .filter(|d| *d > 0.0)
        .collect();
    let z1: Vec<f64> = relax.iter().filter(|s| !s.jammed).filter_map(|s| s.z1).collect();
    let some = |x: &[f64], f: fn(&[f64]) -> f64, min: usize| (x.len() >= min).then(|| jackknife(x, f));
    RelaxStats {
        count: relax.len(),
        jammed: relax.iter().filter(|s| s.jammed).count(),
        fitted: taus.len(),
        tau_a: some(&taus, mean, 1),
        tau_g: some(&taus, geometric_mean, 1),
        with_z1: dz.len(),
        dz_a: some(&dz, mean, 1),
        dz_g: some(&dz, geometric_mean, 1),
        s_z1: some(&z1, spread, 3),
        s_tau1_rel: some(&taus, relative_spread, 3),
    }
}

fn est(e: Option<Estimate>) -> [String; 2] {
    [opt(e.map(|e| e.value)), opt(e.and_then(|e| e.error))]
}

fn row(p: &Point) -> Vec<String> {
    let Derived {
        mu,
        eta_p,
        eta,
        tau_diss,
    } = p.derived();
    let r = relax_stats(&p.relax);
    let tau_over = r
        .tau_a
        .map(|t| product(t.value / eta_p.value, &[(t, 1.0), (eta_p, -1.0)]));
    let mut cells = vec![
        text(p.model.name()),
        p.n.to_string(),
        p.phi.to_string(),
        num(p.gdot),
        p.seeds.to_string(),
        num(p.strain),
    ];
    for e in [
        p.energy_per_particle,
        p.pressure,
        p.shear_stress,
        mu,
        p.z,
        eta_p,
        eta,
        tau_diss,
    ] {
        cells.extend(est(Some(e)));
    }
    cells.extend([r.count.to_string(), r.jammed.to_string(), r.fitted.to_string()]);
    cells.extend(est(r.tau_a));
    cells.extend(est(r.tau_g));
    cells.push(r.with_z1.to_string());
    for e in [r.dz_a, r.dz_g, r.s_z1, r.s_tau1_rel, tau_over] {
        cells.extend(est(e));
    }
    cells.extend([num(p.shear_work + p.relax_work), num(p.shear_work), num(p.relax_work)]);
    cells
}

/// The fits across points and relaxations, as JSON.
fn fits(graph: &Graph, points: &[Point]) -> Value {
    let phi_j = graph.analysis.phi_j.0;
    let dz_max = graph.analysis.dz_max.0;
    let mut out = serde_json::Map::new();
    out.insert("phi_j".into(), json!(phi_j));
    out.insert("dz_max".into(), json!(dz_max));
    // tau and tau_diss against phi_J - phi, per (model, n, gdot).
    let mut tau_phi = Vec::new();
    let mut keys: Vec<(Model, usize, u64)> = points.iter().map(|p| (p.model, p.n, p.gdot.to_bits())).collect();
    keys.sort();
    keys.dedup();
    for (model, n, gdot) in keys {
        let at: Vec<&Point> = points
            .iter()
            .filter(|p| p.model == model && p.n == n && p.gdot.to_bits() == gdot && p.phi < phi_j)
            .collect();
        let x: Vec<f64> = at.iter().map(|p| phi_j - p.phi).collect();
        let stats: Vec<RelaxStats> = at.iter().map(|p| relax_stats(&p.relax)).collect();
        let tau: Vec<f64> = stats.iter().map(|r| r.tau_a.map_or(f64::NAN, |t| t.value)).collect();
        let tau_err: Vec<f64> = stats
            .iter()
            .map(|r| r.tau_a.and_then(|t| t.error).unwrap_or(f64::NAN))
            .collect();
        let diss: Vec<Estimate> = at.iter().map(|p| p.derived().tau_diss).collect();
        let d: Vec<f64> = diss.iter().map(|e| e.value).collect();
        let d_err: Vec<f64> = diss.iter().map(|e| e.error.unwrap_or(f64::NAN)).collect();
        tau_phi.push(json!({
            "model": model.name(), "n": n, "gdot": f64::from_bits(gdot),
            "tau": beta_fit(fit_power_law(&x, &tau, Some(&tau_err))),
            "tau_diss": beta_fit(fit_power_law(&x, &d, Some(&d_err))),
        }));
    }
    out.insert("tau_against_phi_j_minus_phi".into(), Value::Array(tau_phi));
    // tau_1 against delta z_1, per model: individual relaxations and the point means.
    let mut tau_dz = Vec::new();
    let mut f_tau = HashMap::new();
    let mut models: Vec<Model> = points.iter().map(|p| p.model).collect();
    models.sort();
    models.dedup();
    for model in models {
        let at: Vec<&Point> = points.iter().filter(|p| p.model == model).collect();
        let (x, y): (Vec<f64>, Vec<f64>) = at
            .iter()
            .flat_map(|p| p.relax.iter())
            .filter(|s| !s.jammed)
            .filter_map(|s| Some((s.dz1?, s.tau1?)))
            .filter(|(dz, _)| *dz > 0.0 && *dz < dz_max)
            .unzip();
        let stats: Vec<RelaxStats> = at.iter().map(|p| relax_stats(&p.relax)).collect();
        let means = |pick: fn(&RelaxStats) -> (Option<Estimate>, Option<Estimate>)| {
            let (x, y): (Vec<f64>, Vec<f64>) = stats
                .iter()
                .filter_map(|r| {
                    let (dz, tau) = pick(r);
                    Some((dz?.value, tau?.value))
                })
                .filter(|(dz, _)| *dz < dz_max)
                .unzip();
            fit_power_law(&x, &y, None)
        };
        let individual = fit_power_law(&x, &y, None);
        if let Some(f) = individual {
            f_tau.insert(model, f);
        }
        tau_dz.push(json!({
            "model": model.name(),
            "individual": exponent_fit(individual),
            "arithmetic_means": exponent_fit(means(|r| (r.dz_a, r.tau_a))),
            "geometric_means": exponent_fit(means(|r| (r.dz_g, r.tau_g))),
        }));
    }
    out.insert("tau1_against_dz1".into(), Value::Array(tau_dz));
    out.insert("spreads_against_n".into(), spread_fits(points, &f_tau));
    Value::Object(out)
}

/// The spreads s(z_1), s(tau_1)/tau_a and s[tau_1 / f_tau(z_1)] against N, each fitted as
/// a power of N, per (model, phi, gdot) with at least three system sizes. f_tau is the
/// model's power-law fit of tau_1 against delta z_1 over the individual relaxations.
fn spread_fits(points: &[Point], f_tau: &HashMap<Model, PowerLaw>) -> Value {
    let mut keys: Vec<(Model, u64, u64)> = points
        .iter()
        .map(|p| (p.model, p.phi.to_bits(), p.gdot.to_bits()))
        .collect();
    keys.sort();
    keys.dedup();
    let mut out = Vec::new();
    for (model, phi, gdot) in keys {
        let mut at: Vec<&Point> = points
            .iter()
            .filter(|p| p.model == model && p.phi.to_bits() == phi && p.gdot.to_bits() == gdot)
            .collect();
        if at.len() < 3 {
            continue;
        }
        at.sort_by_key(|p| p.n);
        let n: Vec<f64> = at.iter().map(|p| p.n as f64).collect();
        let fit = |pick: &dyn Fn(&Point) -> Option<Estimate>| {
            let e: Vec<Option<Estimate>> = at.iter().map(|p| pick(p)).collect();
            let y: Vec<f64> = e.iter().map(|e| e.map_or(f64::NAN, |e| e.value)).collect();
            let err: Vec<f64> = e.iter().map(|e| e.and_then(|e| e.error).unwrap_or(f64::NAN)).collect();
            power_fit(fit_power_law(&n, &y, Some(&err)))
        };
        let scaled = |p: &Point| -> Option<Estimate> {
            let f = f_tau.get(&model)?;
            let r: Vec<f64> = p
                .relax
                .iter()
                .filter(|s| !s.jammed)
                .filter_map(|s| Some(s.tau1? / (f.amplitude * s.dz1.filter(|d| *d > 0.0)?.powf(f.exponent))))
                .collect();
            (r.len() >= 3).then(|| jackknife(&r, spread))
        };
        out.push(json!({
            "model": model.name(), "phi": f64::from_bits(phi), "gdot": f64::from_bits(gdot),
            "s_z1": fit(&|p| relax_stats(&p.relax).s_z1),
            "s_tau1_rel": fit(&|p| relax_stats(&p.relax).s_tau1_rel),
            "s_tau1_over_f_tau": fit(&scaled),
        }));
    }
    Value::Array(out)
}

/// y = A N^exponent.
fn power_fit(f: Option<PowerLaw>) -> Value {
    match f {
        Some(f) => json!({
            "exponent": f.exponent, "exponent_err": f.exponent_err, "amplitude": f.amplitude,
            "points": f.points, "chi2_per_dof": f.chi2_per_dof, "x_min": f.x_min, "x_max": f.x_max,
        }),
        None => json!({"note": "fewer than 3 system sizes with data"}),
    }
}

/// tau = A x^-beta: the fit with beta = -exponent.
fn beta_fit(f: Option<PowerLaw>) -> Value {
    match f {
        Some(f) => json!({
            "beta": -f.exponent, "beta_err": f.exponent_err, "amplitude": f.amplitude,
            "points": f.points, "chi2_per_dof": f.chi2_per_dof, "x_min": f.x_min, "x_max": f.x_max,
        }),
        None => json!({"note": "fewer than 3 points with data"}),
    }
}

/// tau_1 = A (dz_1)^-(beta/u_z): the fit with beta_over_uz = -exponent.
fn exponent_fit(f: Option<PowerLaw>) -> Value {
    match f {
        Some(f) => json!({
            "beta_over_uz": -f.exponent, "beta_over_uz_err": f.exponent_err, "amplitude": f.amplitude,
            "points": f.points, "chi2_per_dof": f.chi2_per_dof, "x_min": f.x_min, "x_max": f.x_max,
        }),
        None => json!({"note": "fewer than 3 relaxations (or points) with 0 < dz1 < dz_max"}),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point of `n` disks whose relaxations spread in z_1 and tau_1 as n^-1/2.
    fn point(n: usize) -> Point {
        let width = 0.5 / (n as f64).sqrt();
        let relax = (0..40)
            .map(|k| {
                // A fixed, symmetric pattern of deviations in [-1, 1].
                let u = ((k * 17) % 40) as f64 / 19.5 - 1.0;
                let z1 = 3.9 + width * u;
                Summary {
                    tau1: Some(100.0 * (1.0 + width * u)),
                    tau1_err: None,
                    tau_spec: None,
                    z1: Some(z1),
                    z1_start: None,
                    dz1: Some(4.0 - z1),
                    rattlers: 0,
                    rattlers_start: 0,
                    p_start: 1e-3,
                    p_end: 1e-13,
                    jammed: false,
                    ending: "floor",
                    fit: "fitted".into(),
                    fit_points: None,
                    fit_t_start: None,
                    fit_t_end: None,
                    fit_max_deviation: None,
                    steps: 1,
                    list_builds: 1,
                    cpu_seconds: None,
                }
            })
            .collect();
        let e = Estimate {
            value: 1.0,
            error: Some(0.1),
        };
        Point {
            model: Model::Rd,
            n,
            phi: 0.838,
            gdot: 1e-7,
            seeds: 1,
            strain: 1.0,
            energy_per_particle: e,
            pressure: e,
            shear_stress: e,
            z: e,
            relax,
            shear_work: 0.0,
            relax_work: 0.0,
            shear_cpu: 0.0,
        }
    }

    #[test]
    fn spreads_recover_a_known_power_of_n() {
        let points: Vec<Point> = [256, 1024, 4096, 16384].into_iter().map(point).collect();
        let f_tau = HashMap::from([(
            Model::Rd,
            PowerLaw {
                exponent: 0.0,
                exponent_err: 0.0,
                amplitude: 100.0,
                points: 3,
                chi2_per_dof: 0.0,
                x_min: 0.0,
                x_max: 0.0,
            },
        )]);
        let v = spread_fits(&points, &f_tau);
        for what in ["s_z1", "s_tau1_rel", "s_tau1_over_f_tau"] {
            let fit = &v[0][what];
            let (e, err) = (fit["exponent"].as_f64().unwrap(), fit["exponent_err"].as_f64().unwrap());
            assert!(
                (e + 0.5).abs() < 0.02 && (e + 0.5).abs() <= 3.0 * err.max(1e-3),
                "{what}: {fit}"
            );
        }
    }
}
