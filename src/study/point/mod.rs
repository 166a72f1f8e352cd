//! The analysis of one point (model, n, phi, gdot) of the study, computed once by the
//! point's analyze stage and stored: each seed's steady-shear means and their combination,
//! each relaxation's tau_1 fit and contacts, and the point's relaxation statistics.
//!
//! Errors: steady-shear means combine the seeds' blocking errors as independent runs;
//! ratios (mu, tau_diss, tau / eta_p) propagate them to first order as if independent
//! (an overestimate for positively correlated quantities such as E and sigma);
//! relaxation statistics use the jackknife over groups of relaxations: one relaxation
//! each when snapshots lie at least one decorrelation strain apart, else blocks of
//! consecutive snapshots of a seed spanning at least twice it, or the seeds when the
//! steady shear is too short to measure its decorrelation (see [`jackknife_block`]).

use crate::analysis::blocking::{MeanError, decorrelation_lag};
use crate::analysis::fit::FitWindow;
use crate::analysis::stats::{
    Estimate, geometric_mean, grouped_jackknife, jackknife, lag1, mean, relative_spread, spread,
};
use crate::physics::Model;
use crate::physics::state::box_side;
use crate::protocol::relax::{Ending, Relaxation};
use crate::protocol::shear::{Sample, ShearMeans};
use crate::protocol::summary::{Summary, summarize};
use serde::{Deserialize, Serialize};

/// Where a point is in the grid.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointId {
    pub model: Model,
    pub n: usize,
    pub phi: f64,
    pub gdot: f64,
}

impl std::fmt::Display for PointId {
    /// `rd n=256 phi=0.83 gdot=1e-4`, as stage labels and command output name a point.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} n={} phi={} gdot={:e}",
            self.model.name(),
            self.n,
            self.phi,
            self.gdot
        )
    }
}

/// One seed's steady-shear means.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeedShear {
    pub seed: u64,
    /// Snapshots the steady shear was cut into.
    pub snapshots: usize,
    pub means: ShearMeans,
    /// Force evaluations of the steady shear (its snapshot stages; None when one of them
    /// was stored before they were counted).
    pub force_evaluations: Option<u64>,
}

/// One relaxation: which snapshot it started from, and what was measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RelaxRecord {
    pub seed: u64,
    /// 1 for the first snapshot of the seed's steady shear.
    pub snapshot: usize,
    /// The accumulated strain of the snapshot.
    pub strain: f64,
    /// Whether it ran past the time limit of its first relax stage (unfinished there, and
    /// continued by the stages that extend it).
    pub extended: bool,
    pub summary: Summary,
}

/// The quantities derived from the steady-shear means.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Derived {
    pub mu: Estimate,
    pub eta_p: Estimate,
    pub eta: Estimate,
    pub tau_diss: Estimate,
}

/// Relaxation statistics of a point: jammed, unfinished and stuck relaxations are counted,
/// and only those that ran to their end unjammed are averaged.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RelaxStats {
    pub count: usize,
    pub jammed: usize,
    /// Stopped by the last time limit (extensions included) in a state not shown to be
    /// jammed, still decaying, with no fit of the window: censored.
    pub unfinished: usize,
    /// Stopped by the time limit without decaying (see `protocol::summary::STUCK_FRACTION`):
    /// in no mean, since their partial fit is to a nearly flat curve and estimates nothing.
    pub stuck: usize,
    /// The mean of the unfinished ones' partial tau_1: an estimate of their tau_1, not a
    /// bound (near phi_J a decay that leaves a saddle speeds up, so the final tau_1 can lie
    /// on either side of it).
    pub tau_partial: Option<f64>,
    pub fitted: usize,
    /// Of the fitted, those that ended unfinished with the fit window measured.
    pub fitted_unfinished: usize,
    /// Relaxations continued past their first time limit (whatever their ending).
    pub extended: usize,
    pub tau_a: Option<Estimate>,
    pub tau_g: Option<Estimate>,
    /// The mean z_1 over the fitted relaxations with a rigid core.
    pub z1_a: Option<Estimate>,
    pub with_z1: usize,
    pub dz_a: Option<Estimate>,
    pub dz_g: Option<Estimate>,
    pub s_z1: Option<Estimate>,
    pub s_tau1_rel: Option<Estimate>,
    /// Consecutive snapshots of a seed per jackknife group (1: each relaxation alone;
    /// None: each seed one group, as the decorrelation strain is not known).
    pub block: Option<usize>,
    /// The lag-1 correlation of tau_1, and of z_1, between consecutive snapshots of a seed
    /// (over the pairs where both are measured; None with fewer than [`MIN_PAIRS`]).
    pub lag1_tau1: Option<f64>,
    pub lag1_z1: Option<f64>,
}

/// Fewest pairs of consecutive measured snapshots for a lag-1 correlation.
pub const MIN_PAIRS: usize = 3;

/// Everything measured at one point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointAnalysis {
    pub id: PointId,
    pub seeds: usize,
    /// Strain of steady shear, summed over the seeds.
    pub strain: f64,
    pub energy_per_particle: Estimate,
    pub pressure: Estimate,
    pub shear_stress: Estimate,
    pub z: Estimate,
    /// Strain between snapshots, and the strain over which the steady shear decorrelates:
    /// the largest lag at which the autocorrelation of p, E or z (the seeds pooled) first
    /// falls below e^-2, times the strain between samples (None when one of them does not
    /// fall that far within a twentieth of a seed's shear: too short to tell, see
    /// `analysis::blocking::decorrelation_lag`).
    pub snapshot_strain: f64,
    pub decorrelation_strain: Option<f64>,
    pub derived: Derived,
    pub stats: RelaxStats,
    /// tau_a / eta_p (the paper's A_p as gdot -> 0).
    pub tau_over_eta_p: Option<Estimate>,
    /// The seeds, in order.
    pub shear: Vec<SeedShear>,
    /// The relaxations, seed by seed, snapshot by snapshot.
    pub relaxations: Vec<RelaxRecord>,
}

/// What one seed contributes: its steady-shear samples, and each relaxation with the
/// strain of the snapshot it started from.
pub struct SeedInput {
    pub seed: u64,
    pub snapshots: usize,
    pub samples: Vec<Sample>,
    pub relaxations: Vec<(f64, Relaxation)>,
    /// Force evaluations of the snapshot stages (None: one was stored without its count).
    pub force_evaluations: Option<u64>,
}

/// How a point's inputs are read.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Method {
    /// Strain of one snapshot interval, as integrated (steps * gdot * dt).
    pub snapshot_strain: f64,
    /// The relaxations' time step (steps -> time).
    pub dt: f64,
    /// The tau_1 fit window (None when the study has no relaxations).
    pub window: Option<FitWindow>,
    /// The steps at which a relaxation's first relax stage stops at its time limit, when
    /// later stages extend it (None: no extensions); a record longer than that was extended.
    pub first_stop: Option<u64>,
}

/// Analyses a point from its seeds (at least one).
pub fn analyze(id: PointId, method: &Method, seeds: Vec<SeedInput>) -> PointAnalysis {
    let decorrelation = decorrelation_strain(&seeds.iter().map(|s| &s.samples[..]).collect::<Vec<_>>());
    let mut shear = Vec::new();
    let mut relaxations = Vec::new();
    for s in seeds {
        let strain = s.snapshots as f64 * method.snapshot_strain;
        shear.push(SeedShear {
            seed: s.seed,
            snapshots: s.snapshots,
            means: ShearMeans::of(&s.samples, strain),
            force_evaluations: s.force_evaluations,
        });
        if let Some(window) = &method.window {
            for (k, (strain, r)) in s.relaxations.iter().enumerate() {
                relaxations.push(RelaxRecord {
                    seed: s.seed,
                    snapshot: k + 1,
                    strain: *strain,
                    extended: method.first_stop.is_some_and(|steps| r.steps > steps),
                    summary: summarize(r, method.dt, window, id.n),
                });
            }
        }
    }
    let n = id.n as f64;
    let ms: Vec<&ShearMeans> = shear.iter().map(|s| &s.means).collect();
    let energy_per_particle = scale(combine(ms.iter().map(|m| m.energy)), 1.0 / n);
    let pressure = combine(ms.iter().map(|m| m.pressure));
    let shear_stress = combine(ms.iter().map(|m| m.shear_stress));
    let derived = derive(&id, energy_per_particle, pressure, shear_stress);
    let stats = relax_stats(&relaxations, jackknife_block(method.snapshot_strain, decorrelation));
    let eta_p = derived.eta_p;
    PointAnalysis {
        id,
        seeds: shear.len(),
        strain: ms.iter().map(|m| m.strain).sum(),
        energy_per_particle,
        pressure,
        shear_stress,
        z: combine(ms.iter().map(|m| m.z)),
        snapshot_strain: method.snapshot_strain,
        decorrelation_strain: decorrelation,
        derived,
        stats,
        tau_over_eta_p: stats
            .tau_a
            .map(|t| product(t.value / eta_p.value, &[(t, 1.0), (eta_p, -1.0)])),
        shear,
        relaxations,
    }
}

impl PointAnalysis {
    /// The summaries of the relaxations that ran to their end unjammed.
    pub fn measured(&self) -> impl Iterator<Item = &Summary> {
        self.relaxations.iter().map(|r| &r.summary).filter(|s| s.measured())
    }

    /// The measured relaxations' summaries, each with its jackknife group (the groups of
    /// tau_a's error: a seed, or a block of its snapshots; see [`RelaxStats::block`]).
    pub fn measured_in_groups(&self) -> impl Iterator<Item = (&Summary, usize)> {
        let groups = group_labels(&self.relaxations, self.stats.block);
        self.relaxations
            .iter()
            .zip(groups)
            .map(|(r, g)| (&r.summary, g))
            .filter(|(s, _)| s.measured())
    }

    /// The summaries of the censored relaxations (unfinished, partial tau_1).
    pub fn unfinished(&self) -> impl Iterator<Item = &Summary> {
        self.relaxations
            .iter()
            .map(|r| &r.summary)
            .filter(|s| s.ending == Ending::Unfinished && !s.measured())
    }

    /// The jackknife groups that hold a measured tau_1: the degrees of freedom of tau_a's
    /// error (plus one).
    pub fn tau_groups(&self) -> usize {
        let labels = group_labels(&self.relaxations, self.stats.block);
        let mut measured: Vec<usize> = self
            .relaxations
            .iter()
            .zip(labels)
            .filter(|(r, _)| r.summary.measured())
            .map(|(_, g)| g)
            .collect();
        measured.sort();
        measured.dedup();
        measured.len()
    }
}

fn derive(id: &PointId, energy_per_particle: Estimate, p: Estimate, sigma: Estimate) -> Derived {
    let v = box_side(id.n, id.phi).powi(2);
    let energy = scale(energy_per_particle, id.n as f64);
    Derived {
        mu: product(sigma.value / p.value, &[(sigma, 1.0), (p, -1.0)]),
        eta_p: scale(p, 1.0 / id.gdot),
        eta: scale(sigma, 1.0 / id.gdot),
        // tau_diss = 2 E / (V sigma gdot), E the total energy.
        tau_diss: product(
            2.0 * energy.value / (v * sigma.value * id.gdot),
            &[(energy, 1.0), (sigma, -1.0)],
        ),
    }
}

/// The mean over independent runs, with their errors combined.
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

/// The decorrelation strain of the seeds' steady shears (see [`PointAnalysis`]).
pub fn decorrelation_strain(seeds: &[&[Sample]]) -> Option<f64> {
    let first = seeds.first()?;
    let spacing = (first.last()?.strain - first.first()?.strain) / (first.len() as f64 - 1.0);
    let series = |f: fn(&Sample) -> f64| -> Vec<Vec<f64>> { seeds.iter().map(|s| s.iter().map(f).collect()).collect() };
    let lag = |runs: Vec<Vec<f64>>| decorrelation_lag(&runs.iter().map(|r| &r[..]).collect::<Vec<_>>());
    let lags = [series(|s| s.pressure), series(|s| s.energy), series(|s| s.z)].map(lag);
    let slowest = lags.into_iter().collect::<Option<Vec<usize>>>()?.into_iter().max()?;
    Some(slowest as f64 * spacing)
}

/// Snapshots per jackknife group: 1 when snapshots lie at least the decorrelation strain
/// apart (their correlation is then below about e^-2), else enough consecutive ones to
/// span twice it, so that neighbouring groups are nearly independent (for an exponential
/// autocorrelation, a group twice the decorrelation strain long gives about 0.87 of the
/// error: computed, not measured).
/// None when the decorrelation strain is not known: the groups are then the seeds, the
/// one grouping that is independent by construction.
pub fn jackknife_block(snapshot_strain: f64, decorrelation_strain: Option<f64>) -> Option<usize> {
    match decorrelation_strain {
        Some(d) if snapshot_strain < d => Some((2.0 * d / snapshot_strain).ceil() as usize),
        Some(_) => Some(1),
        None => None,
    }
}

/// Means and spreads over a point's relaxations, with jackknife errors over groups of
/// `block` consecutive snapshots of a seed (None: over the seeds).
pub fn relax_stats(relax: &[RelaxRecord], block: Option<usize>) -> RelaxStats {
    let block = block.map(|b| b.max(1));
    let group = group_labels(relax, block);
    // `value` of each measured relaxation that has one, with its group.
    let select = |value: &dyn Fn(&Summary) -> Option<f64>| -> (Vec<f64>, Vec<usize>) {
        relax
            .iter()
            .zip(&group)
            .filter(|(r, _)| r.summary.measured())
            .filter_map(|(r, g)| Some((value(&r.summary)?, *g)))
            .unzip()
    };
    let taus = select(&|s| s.tau1);
    let dz = select(&|s| s.dz1.filter(|d| *d > 0.0));
    let z1 = select(&|s| s.z1);
    let summaries = || relax.iter().map(|r| &r.summary);
    let partial: Vec<f64> = summaries()
        .filter(|s| s.ending == Ending::Unfinished && !s.measured())
        .filter_map(|s| s.tau1)
        .collect();
    let some = |(x, g): &(Vec<f64>, Vec<usize>), f: fn(&[f64]) -> f64, min: usize| {
        (x.len() >= min).then(|| at_least_plain(grouped_jackknife(x, g, f), jackknife(x, f)))
    };
    RelaxStats {
        count: relax.len(),
        jammed: summaries().filter(|s| s.jammed).count(),
        unfinished: summaries()
            .filter(|s| s.ending == Ending::Unfinished && !s.measured())
            .count(),
        stuck: summaries().filter(|s| s.ending == Ending::Stuck).count(),
        tau_partial: (!partial.is_empty()).then(|| mean(&partial)),
        fitted: taus.0.len(),
        fitted_unfinished: summaries()
            .filter(|s| s.measured() && s.ending == Ending::Unfinished)
            .count(),
        extended: relax.iter().filter(|r| r.extended).count(),
        tau_a: some(&taus, mean, 1),
        tau_g: some(&taus, geometric_mean, 1),
        z1_a: some(&z1, mean, 1),
        with_z1: dz.0.len(),
        dz_a: some(&dz, mean, 1),
        dz_g: some(&dz, geometric_mean, 1),
        s_z1: some(&z1, spread, 3),
        s_tau1_rel: some(&taus, relative_spread, 3),
        block,
        lag1_tau1: lag1(&in_sequence(relax, |s| s.tau1), MIN_PAIRS),
        lag1_z1: lag1(&in_sequence(relax, |s| s.z1), MIN_PAIRS),
    }
}

/// The grouped estimate with an error no smaller than the plain jackknife's: positive
/// correlation between relaxations only adds to the error, and an error from few groups
/// (two seeds: one degree of freedom) can come out small by chance. With a single group
/// (one seed), the plain error: the warning of the results says it assumes independence.
pub(crate) fn at_least_plain(grouped: Estimate, plain: Estimate) -> Estimate {
    let error = match (grouped.error, plain.error) {
        (Some(g), Some(p)) => Some(g.max(p)),
        (g, p) => g.or(p),
    };
    Estimate { error, ..grouped }
}

/// The jackknife group of each relaxation: its seed and its block of `block` consecutive
/// snapshots (groups never span two seeds; without a block, the seed alone).
fn group_labels(relax: &[RelaxRecord], block: Option<usize>) -> Vec<usize> {
    let mut seeds: Vec<u64> = Vec::new();
    relax
        .iter()
        .map(|r| {
            let k = seeds.iter().position(|&s| s == r.seed).unwrap_or_else(|| {
                seeds.push(r.seed);
                seeds.len() - 1
            });
            (k << 32) | block.map_or(0, |b| (r.snapshot - 1) / b)
        })
        .collect()
}

/// The measured relaxations' `value` in snapshot order, None where a relaxation is not
/// measured, with a None between seeds so that no pair spans two of them.
fn in_sequence(relax: &[RelaxRecord], value: fn(&Summary) -> Option<f64>) -> Vec<Option<f64>> {
    let mut out = Vec::with_capacity(relax.len() + 8);
    for (k, r) in relax.iter().enumerate() {
        let next_in_seed = k > 0 && relax[k - 1].seed == r.seed && relax[k - 1].snapshot + 1 == r.snapshot;
        if k > 0 && !next_in_seed {
            out.push(None);
        }
        out.push(Some(&r.summary).filter(|s| s.measured()).and_then(value));
    }
    out
}

#[cfg(test)]
mod tests;
