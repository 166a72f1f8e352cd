//! The work-precision study (a pipeline's `convergence:` section): every snapshot relaxed,
//! and every steady shear run, at each time step of the section.
//!
//! - `convergence.csv`: one row per relaxation (or steady shear) and step: its values,
//!   status (`done`, `failed` with the reason, e.g. an unstable step, or `missing`) and
//!   cost (particle-steps, CPU seconds).
//! - `work_precision.csv`: per point, quantity and step: the mean over the point's
//!   relaxations (or seeds) with its statistical error, the Richardson extrapolation to
//!   dt -> 0, the difference from it (per relaxation for relaxation quantities, since each
//!   starts from one stored state), the observed order and the cost; `within_stat_error`
//!   says whether the step's bias is below the statistical error of the point's mean.
//! - `figures/work_precision_relax.*` and `work_precision_shear.*`: the relative error of
//!   each quantity against the work spent (force evaluations x N of a relaxation,
//!   particle-steps of a steady shear), one line per method and model.
//!
//! Heun's runs at each dt give the limit; RKC's runs (`convergence.rkc`, one per step
//! bound) are compared against that same limit, relaxation by relaxation.
//!
//! A relaxation's single values converge in dt only from a state that sheared (a local
//! minimum's basin is then wide); from a random start the network it ends in is chaotic in
//! dt, and only distributions compare.

use super::PointResult;
use crate::Result;
use crate::analysis::richardson::{HEUN_ORDER, Sequence};
use crate::analysis::stats::mean;
use crate::engine::store::Store;
use crate::physics::dynamics::Integrator;
use crate::protocol::summary::summarize;
use crate::report::Table;
use crate::report::figures::Figure;
use crate::study::graph::{Branch, DtRuns, Graph, Work};
use crate::study::payload::{self, Payload};

mod figures;
mod rows;
mod shear_rows;
mod sheared;
mod statistics;
mod status;

use figures::Lines;
use rows::{RUN_COLUMNS, SUMMARY_COLUMNS, run_row, summary_row};
use shear_rows::{per_point, shear_start};
use status::relaxation_cost;

/// The quantities of a relaxation and of a steady shear, in column order.
const RELAX_QUANTITIES: [&str; 4] = ["tau1", "tau_spec", "z1", "rattlers"];
const SHEAR_QUANTITIES: [&str; 4] = ["energy_per_particle", "pressure", "shear_stress", "z"];

/// One run at one step: its values (with statistical errors for a steady shear) and cost.
#[derive(Clone, Debug, Default)]
struct Run {
    dt: f64,
    /// RKC's step bound; None for Heun.
    max_step: Option<f64>,
    /// The tolerance of an error-controlled RKC shear; None for Heun's.
    tolerance: Option<f64>,
    /// Force evaluations of a relaxation (stability estimates included).
    force_evaluations: Option<f64>,
    /// done, failed or missing.
    status: &'static str,
    /// Why it failed (the store's record).
    reason: String,
    values: [Option<f64>; 4],
    errors: [Option<f64>; 4],
    particle_steps: Option<f64>,
    cpu_seconds: Option<f64>,
}

/// The runs of one relaxation start (a snapshot) or one steady shear (a branch), by step.
struct Start<'g> {
    branch: &'g Branch,
    /// The snapshot (1, 2, ...), or 0 for the steady shear.
    snapshot: usize,
    runs: Vec<Run>,
}

/// Whether the study has a convergence section.
pub(super) fn present(graph: &Graph) -> bool {
    graph.branches.iter().any(|b| !b.convergence.is_empty())
}

/// The tables of a convergence section (see the module's comment).
pub(super) struct Tables {
    pub runs: Table,
    pub summary: Table,
    /// relax_statistics.csv: RKC relaxations against Heun's as distributions; None
    /// without RKC relaxations.
    pub statistics: Option<Table>,
    pub figures: Vec<Figure>,
}

/// convergence.csv, work_precision.csv, relax_statistics.csv and the two figures.
pub(super) fn tables(graph: &Graph, store: &Store, points: &[PointResult]) -> Result<Tables> {
    let mut runs = Table::new(&RUN_COLUMNS);
    let mut summary = Table::new(&SUMMARY_COLUMNS);
    let mut statistics = Table::new(&statistics::COLUMNS);
    let mut lines = Lines::default();
    for p in points {
        let window = match graph.get(&p.point.analysis).map(|s| &s.work) {
            Some(Work::Analyze { method, .. }) => method.window,
            _ => None,
        };
        let branches: Vec<&Branch> = p.point.branches.iter().map(|&b| &graph.branches[b]).collect();
        let mut relax_starts = Vec::new();
        let mut shear_starts = Vec::new();
        for b in &branches {
            if let Some(w) = &window {
                for k in 0..b.snapshots.len() {
                    relax_starts.push(relax_start(graph, store, b, k, w)?);
                }
            }
            if b.convergence.iter().any(|c| !c.shear.is_empty()) {
                shear_starts.push(shear_start(store, b)?);
            }
        }
        for s in relax_starts.iter().chain(&shear_starts) {
            for r in &s.runs {
                runs.push(run_row(s, r));
            }
        }
        let model = p.point.id.model.name();
        for (q, name) in RELAX_QUANTITIES.iter().enumerate() {
            for row in per_start(&relax_starts, q) {
                lines.add(model, p.point.id.n, name, &row, true);
                summary.push(summary_row(p, name, &row));
            }
        }
        let dt = graph_dt(graph, p);
        statistics::rows(&mut statistics, p, &relax_starts, dt, &Pick::rkc(&relax_starts));
        for (q, name) in SHEAR_QUANTITIES.iter().enumerate() {
            for row in per_point(&shear_starts, q, dt) {
                lines.add(model, p.point.id.n, name, &row, false);
                summary.push(summary_row(p, name, &row));
            }
        }
        if let Some(w) = &window {
            for (name, row) in sheared::rows(store, &branches, w, dt)? {
                summary.push(summary_row(p, name, &row));
            }
        }
    }
    let statistics = (!statistics.is_empty()).then_some(statistics);
    Ok(Tables {
        runs,
        summary,
        statistics,
        figures: lines.figures(),
    })
}

/// The study's own dt: its relaxations' and, so, every point's.
fn graph_dt(graph: &Graph, p: &PointResult) -> f64 {
    match graph.get(&p.point.analysis).map(|s| &s.work) {
        Some(Work::Analyze { method, .. }) => method.dt,
        _ => 0.0,
    }
}

/// A relaxation start's runs: snapshot k of `b` relaxed at every step.
fn relax_start<'g>(
    graph: &Graph,
    store: &Store,
    b: &'g Branch,
    k: usize,
    window: &crate::analysis::fit::FitWindow,
) -> Result<Start<'g>> {
    let mut runs = Vec::new();
    // The relaxations of an RKC shear start from its own snapshots: compared by point.
    for c in b.convergence.iter().filter(|c| !rkc_shear(c)) {
        let Some(key) = c.relaxations.get(k) else { continue };
        let mut run = relaxation_cost(graph, store, key, c.dt);
        match c.integrator {
            Integrator::Rkc { max_step } => run.max_step = Some(max_step),
            Integrator::RkcRelative { tolerance, .. } => run.tolerance = Some(tolerance),
            _ => {}
        }
        if let Some(r) = payload::load(store, key)?.and_then(Payload::into_relaxation) {
            // The work from the record, not the manifest (which no digest covers).
            run.particle_steps = Some((r.steps * b.n as u64) as f64);
            let s = summarize(&r, c.dt, window, b.n);
            run.force_evaluations = s.force_evaluations.map(|f| f as f64);
            if s.measured() {
                let rattlers = s.z1.map(|_| s.rattlers as f64);
                run.values = [s.tau1, s.tau_spec, s.z1, rattlers];
            }
        }
        runs.push(run);
    }
    Ok(Start {
        branch: b,
        snapshot: k + 1,
        runs,
    })
}

/// Whether a branch's runs are an error-controlled RKC shear (with its own snapshots).
fn rkc_shear(c: &DtRuns) -> bool {
    matches!(c.integrator, Integrator::RkcControlled { .. })
}

/// One row of work_precision.csv before its point's columns.
#[derive(Clone, Debug, Default)]
struct Row {
    dt: f64,
    /// RKC's step bound (its dt is the study's, its unit); None for Heun.
    max_step: Option<f64>,
    /// An RKC shear's tolerance; None for Heun.
    tolerance: Option<f64>,
    /// An RKC shear's difference from Heun's in combined standard errors.
    deviation: Option<f64>,
    /// An RKC shear's difference from Heun's taken seed by seed (both from the seed's one
    /// state): the standard error of its mean from the seeds' scatter (at least 2 seeds),
    /// and the mean over that error.
    seed_error: Option<f64>,
    seed_deviation: Option<f64>,
    /// Runs with a value (relaxations, or seeds for a steady shear).
    count: usize,
    value: Option<f64>,
    stat_error: Option<f64>,
    limit: Option<f64>,
    /// Mean signed difference from the limit (per run), and the median absolute one (a
    /// relaxation that ends in another network at some step is one outlier, not the rule).
    bias: Option<f64>,
    error: Option<f64>,
    /// Relaxations whose z_1 here differs from their z_1 at the smallest step.
    network_changed: Option<usize>,
    order: Option<f64>,
    /// Mean force evaluations of a relaxation.
    force_evaluations: Option<f64>,
    particle_steps: Option<f64>,
    cpu_seconds: Option<f64>,
}

/// Which runs of a start a row is over: Heun at one dt, or RKC with one step bound.
#[derive(Clone, Copy, PartialEq)]
enum Pick {
    Heun(f64),
    /// RKC on its schedule with this step bound.
    Rkc(f64),
    /// RKC by error control at this tolerance.
    Controlled(f64),
}

impl Pick {
    fn run(self, runs: &[Run]) -> Option<&Run> {
        runs.iter().find(|r| match self {
            Pick::Heun(dt) => r.max_step.is_none() && r.tolerance.is_none() && r.dt == dt,
            Pick::Rkc(m) => r.max_step == Some(m),
            Pick::Controlled(t) => r.tolerance == Some(t),
        })
    }

    /// The RKC picks of the starts: every step bound, then every tolerance, increasing.
    fn rkc(starts: &[Start]) -> Vec<Pick> {
        let bounds = rkc_bounds(starts).into_iter().map(Pick::Rkc);
        let tolerances = distinct(starts, |r| r.tolerance).into_iter().map(Pick::Controlled);
        bounds.chain(tolerances).collect()
    }
}

/// Rows of one relaxation quantity: each start extrapolated on its own, then averaged.
fn per_start(starts: &[Start], q: usize) -> Vec<Row> {
    let steps = steps_of(starts);
    let sequences: Vec<Sequence> = starts.iter().map(|s| sequence(s, q)).collect();
    let limits: Vec<Option<f64>> = sequences.iter().map(|s| s.limit(HEUN_ORDER)).collect();
    // A start that ends in another network at one of the three finest steps jumps there:
    // its differences measure the jump, not the method's order.
    let orders: Vec<f64> = sequences
        .iter()
        .zip(starts)
        .filter(|(_, s)| same_network_at_finest(s, &steps))
        .filter_map(|(seq, _)| seq.order())
        .collect();
    let limit_mean = mean_of(limits.iter().copied());
    let finest: Vec<Option<f64>> = starts
        .iter()
        .map(|s| Pick::Heun(*steps.first()?).run(&s.runs)?.values[2])
        .collect();
    let picks = steps.iter().map(|&dt| Pick::Heun(dt)).chain(Pick::rkc(starts));
    picks
        .map(|pick| {
            let at: Vec<(Option<f64>, &Run)> = starts
                .iter()
                .zip(&limits)
                .filter_map(|(s, &l)| Some((l, pick.run(&s.runs)?)))
                .collect();
            let values: Vec<f64> = at.iter().filter_map(|(_, r)| r.values[q]).collect();
            let diffs: Vec<f64> = at.iter().filter_map(|(l, r)| Some(r.values[q]? - (*l)?)).collect();
            let changed = starts
                .iter()
                .zip(&finest)
                .filter_map(|(s, f)| Some((pick.run(&s.runs)?.values[2]?, (*f)?)))
                .filter(|(z, f)| z != f)
                .count();
            let run_dt = at.first().map_or(0.0, |(_, r)| r.dt);
            let (dt, max_step, tolerance, order) = match pick {
                Pick::Heun(dt) => (dt, None, None, median(orders.clone())),
                Pick::Rkc(m) => (run_dt, Some(m), None, None),
                Pick::Controlled(t) => (run_dt, None, Some(t), None),
            };
            Row {
                dt,
                max_step,
                tolerance,
                count: values.len(),
                value: (!values.is_empty()).then(|| mean(&values)),
                stat_error: sem(&values),
                limit: limit_mean,
                bias: (!diffs.is_empty()).then(|| mean(&diffs)),
                error: median(diffs.iter().map(|d| d.abs()).collect()),
                network_changed: Some(changed),
                order,
                force_evaluations: mean_of(at.iter().map(|(_, r)| r.force_evaluations)),
                particle_steps: mean_of(at.iter().map(|(_, r)| r.particle_steps)),
                cpu_seconds: mean_of(at.iter().map(|(_, r)| r.cpu_seconds)),
                ..Default::default()
            }
        })
        .collect()
}

/// The RKC step bounds of any start, increasing.
fn rkc_bounds(starts: &[Start]) -> Vec<f64> {
    distinct(starts, |r| r.max_step)
}

/// The distinct values of `value` over every run of the starts, increasing.
fn distinct(starts: &[Start], value: impl Fn(&Run) -> Option<f64>) -> Vec<f64> {
    let mut v: Vec<f64> = starts.iter().flat_map(|s| s.runs.iter().filter_map(&value)).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// The Heun steps of any start, increasing.
fn steps_of(starts: &[Start]) -> Vec<f64> {
    distinct(starts, |r| {
        (r.max_step.is_none() && r.tolerance.is_none()).then_some(r.dt)
    })
}

/// Whether a start ends with the same z_1 (or none) at the three finest Heun steps.
fn same_network_at_finest(s: &Start, steps: &[f64]) -> bool {
    let z1: Vec<Option<f64>> = steps
        .iter()
        .take(3)
        .map(|&dt| Pick::Heun(dt).run(&s.runs).and_then(|r| r.values[2]))
        .collect();
    z1.windows(2).all(|w| w[0] == w[1])
}

/// Heun's values of a start by dt.
fn sequence(s: &Start, q: usize) -> Sequence {
    Sequence {
        runs: s
            .runs
            .iter()
            .filter(|r| r.max_step.is_none() && r.tolerance.is_none())
            .filter_map(|r| Some((r.dt, r.values[q]?)))
            .collect(),
    }
}

fn mean_of(v: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = v.flatten().collect();
    (!v.is_empty()).then(|| mean(&v))
}

/// The standard error of the mean of independent values (None for fewer than 2).
fn sem(v: &[f64]) -> Option<f64> {
    (v.len() >= 2).then(|| crate::analysis::stats::spread(v) / (v.len() as f64).sqrt())
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    })
}
