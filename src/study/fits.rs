//! The study's fits across points, computed once by its fit stage and stored: tau and
//! tau_diss against phi_J - phi, tau_1 against delta z_1, and the spreads against N.
//! summary.json and the figures both read these structs.

use super::point::PointAnalysis;
use crate::analysis::powerlaw::{
    CommonExponent, CriticalFit, PowerLaw, fit_common_exponent_grouped, fit_critical_power_law, fit_power_law,
    fit_power_law_grouped,
};
use crate::analysis::stats::{Estimate, geometric_mean, grouped_jackknife, jackknife, mean, spread};
use crate::physics::Model;
use crate::protocol::summary::Summary;
use serde::{Deserialize, Serialize};

/// tau = A (phi_J - phi)^-beta and the same for tau_diss, for one (model, n, gdot).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhiFit {
    pub model: Model,
    pub n: usize,
    pub gdot: f64,
    pub tau: Option<PowerLaw>,
    pub tau_diss: Option<PowerLaw>,
    /// tau = A (phi_J - phi)^-beta over the same densities with phi_J fitted too (None
    /// with fewer than 4 of them, or when chi^2 has no minimum in (phi_max, phi_max +
    /// [`FREE_PHI_J_SPAN`]]).
    pub tau_free_phi_j: Option<CriticalFit>,
    /// The densities that entered the fits: below phi_J, inside the window, independent
    /// of the rate, with a tau_a that has a standard error (a point with fewer than two
    /// measured relaxations has none: it is in none of the lists).
    pub entered: Vec<f64>,
    /// Densities left out because tau_a differs beyond 2 standard errors from tau_a at
    /// the adjacent rate (the lower one, or for the lowest rate the next higher): the
    /// gdot -> 0 limit is not reached there.
    pub rate_dependent: Vec<f64>,
    /// Densities below phi_J left out by the window phi_J - phi < beta_window.
    pub outside_window: Vec<f64>,
}

/// How far above the densest fitted density a free phi_J is looked for.
pub const FREE_PHI_J_SPAN: f64 = 0.05;

/// tau_1 = A (delta z_1)^-(beta/u_z) for one model (delta z_1 = 4 - 4/N' - z_1, finite N)
/// over the relaxations with delta z_1 < dz_max, and over the points' arithmetic and
/// geometric means (of the same relaxations: a tau_1, a rigid core, delta z_1 > 0).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DzFit {
    pub model: Model,
    pub individual: Option<PowerLaw>,
    /// The same over the paper's delta z_1, 0 < 4 - z_1 < dz_max (larger by 4/N').
    #[serde(default)]
    pub paper: Option<PowerLaw>,
    pub arithmetic_means: Option<PowerLaw>,
    pub geometric_means: Option<PowerLaw>,
}

/// f_tau(delta z_1) = A (delta z_1)^-(beta/u_z) for one (model, phi, gdot): the fit over
/// all its relaxations with a rigid core, of every N, whatever their delta z_1 (the paper
/// fits f_tau at phi = 0.838 to its finite-size data themselves).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FTau {
    pub model: Model,
    pub phi: f64,
    pub gdot: f64,
    pub law: Option<PowerLaw>,
}

/// The spreads against N for one (model, phi, gdot), each as a power of N.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpreadFit {
    pub model: Model,
    pub phi: f64,
    pub gdot: f64,
    pub s_z1: Option<PowerLaw>,
    pub s_tau1_rel: Option<PowerLaw>,
    pub s_tau1_over_f_tau: Option<PowerLaw>,
}

/// Every fit of a study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fits {
    pub phi_j: f64,
    pub dz_max: f64,
    pub beta_window: Option<f64>,
    pub tau_against_phi: Vec<PhiFit>,
    pub tau1_against_dz1: Vec<DzFit>,
    pub f_tau: Vec<FTau>,
    pub spreads_against_n: Vec<SpreadFit>,
    /// tau_1 of CD over RD at equal delta z_1: both models' relaxations (0 < delta z_1 <
    /// dz_max) fitted with one exponent (the paper: about 1.5).
    pub cd_over_rd_at_equal_dz1: Option<CommonExponent>,
}

impl Fits {
    pub fn phi_fit(&self, model: Model, n: usize, gdot: f64) -> Option<&PhiFit> {
        self.tau_against_phi
            .iter()
            .find(|f| f.model == model && f.n == n && f.gdot == gdot)
    }

    pub fn dz_fit(&self, model: Model) -> Option<&DzFit> {
        self.tau1_against_dz1.iter().find(|f| f.model == model)
    }
}

/// How the fits are made.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitSettings {
    pub phi_j: f64,
    pub dz_max: f64,
    /// Fit tau against phi_J - phi only below this (None: every density below phi_J).
    pub beta_window: Option<f64>,
}

/// Fits the points of a study (in grid order).
pub fn fit(points: &[PointAnalysis], settings: &FitSettings) -> Fits {
    let FitSettings { phi_j, dz_max, .. } = *settings;
    let tau1_against_dz1 = dz_fits(points, dz_max);
    let f_tau = f_tau_fits(points);
    let of_model = |model: Model| -> Vec<(f64, f64, usize)> {
        let at: Vec<&PointAnalysis> = points.iter().filter(|p| p.id.model == model).collect();
        grouped_pairs(&at).into_iter().filter(|(dz, ..)| *dz < dz_max).collect()
    };
    Fits {
        phi_j,
        dz_max,
        beta_window: settings.beta_window,
        tau_against_phi: phi_fits(points, settings),
        spreads_against_n: spread_fits(points, &f_tau),
        tau1_against_dz1,
        f_tau,
        cd_over_rd_at_equal_dz1: fit_common_exponent_grouped([&of_model(Model::Rd), &of_model(Model::Cd)]),
    }
}

/// Values and errors of estimates, NaN where missing (a power-law fit skips those).
fn values(e: &[Option<Estimate>]) -> (Vec<f64>, Vec<f64>) {
    let y = e.iter().map(|e| e.map_or(f64::NAN, |e| e.value)).collect();
    let err = e.iter().map(|e| e.and_then(|e| e.error).unwrap_or(f64::NAN)).collect();
    (y, err)
}

/// tau and tau_diss against phi_J - phi, per (model, n, gdot), over the densities below
/// phi_J (and within the window) whose tau_a does not depend on the rate.
fn phi_fits(points: &[PointAnalysis], settings: &FitSettings) -> Vec<PhiFit> {
    let phi_j = settings.phi_j;
    let mut keys: Vec<(Model, usize, u64)> = points
        .iter()
        .map(|p| (p.id.model, p.id.n, p.id.gdot.to_bits()))
        .collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .map(|(model, n, gdot)| {
            let mut fit = PhiFit {
                model,
                n,
                gdot: f64::from_bits(gdot),
                tau: None,
                tau_diss: None,
                tau_free_phi_j: None,
                entered: Vec::new(),
                rate_dependent: Vec::new(),
                outside_window: Vec::new(),
            };
            let mut at: Vec<&PointAnalysis> = Vec::new();
            for p in points
                .iter()
                .filter(|p| p.id.model == model && p.id.n == n && p.id.gdot.to_bits() == gdot)
            {
                if !(p.id.phi < phi_j) {
                    continue;
                }
                if settings.beta_window.is_some_and(|w| phi_j - p.id.phi >= w) {
                    fit.outside_window.push(p.id.phi);
                } else if depends_on_rate(p, points) {
                    fit.rate_dependent.push(p.id.phi);
                } else if p.stats.tau_a.and_then(|t| t.error).is_none_or(|e| !(e > 0.0)) {
                    // The weighted fit cannot use it.
                } else {
                    fit.entered.push(p.id.phi);
                    at.push(p);
                }
            }
            let x: Vec<f64> = at.iter().map(|p| phi_j - p.id.phi).collect();
            let (tau, tau_err) = values(&at.iter().map(|p| p.stats.tau_a).collect::<Vec<_>>());
            let (d, d_err) = values(&at.iter().map(|p| Some(p.derived.tau_diss)).collect::<Vec<_>>());
            fit.tau = fit_power_law(&x, &tau, Some(&tau_err));
            let phi: Vec<f64> = at.iter().map(|p| p.id.phi).collect();
            fit.tau_free_phi_j = fit_critical_power_law(&phi, &tau, &tau_err, FREE_PHI_J_SPAN);
            fit.tau_diss = fit_power_law(&x, &d, Some(&d_err));
            fit
        })
        .collect()
}

/// Whether a point's tau_a differs by more than 2 combined standard errors from tau_a
/// at the adjacent rate of the same (model, n, phi): the lower rate, or for the lowest
/// the next higher. A point without another rate, or without errors, is not judged.
fn depends_on_rate(p: &PointAnalysis, points: &[PointAnalysis]) -> bool {
    let mut rates: Vec<&PointAnalysis> = points
        .iter()
        .filter(|q| q.id.model == p.id.model && q.id.n == p.id.n && q.id.phi == p.id.phi)
        .collect();
    rates.sort_by(|a, b| a.id.gdot.total_cmp(&b.id.gdot));
    let k = rates
        .iter()
        .position(|q| q.id.gdot == p.id.gdot)
        .expect("p is among them");
    let other = match k {
        0 => rates.get(1),
        _ => rates.get(k - 1),
    };
    let (Some(a), Some(b)) = (p.stats.tau_a, other.and_then(|q| q.stats.tau_a)) else {
        return false;
    };
    match (a.error, b.error) {
        (Some(ea), Some(eb)) => (a.value - b.value).abs() > 2.0 * ea.hypot(eb),
        _ => false,
    }
}

/// tau_1 against delta z_1 per model.
fn dz_fits(points: &[PointAnalysis], dz_max: f64) -> Vec<DzFit> {
    let mut models: Vec<Model> = points.iter().map(|p| p.id.model).collect();
    models.sort();
    models.dedup();
    let mut fits = Vec::new();
    for model in models {
        let at: Vec<&PointAnalysis> = points.iter().filter(|p| p.id.model == model).collect();
        let single = |dz: fn(&Summary) -> Option<f64>| {
            let (x, y, g) = unzip3(grouped_pairs_by(&at, dz).into_iter().filter(|(d, ..)| *d < dz_max));
            fit_power_law_grouped(&x, &y, &g)
        };
        // A point's means of delta z_1 and tau_1 over one subset: its relaxations with both.
        let means = |average: fn(&[f64]) -> f64| {
            let (x, y): (Vec<f64>, Vec<f64>) = at
                .iter()
                .filter_map(|p| {
                    let (dz, tau): (Vec<f64>, Vec<f64>) = pairs(p).unzip();
                    (!dz.is_empty()).then(|| (average(&dz), average(&tau)))
                })
                .filter(|(dz, _)| *dz < dz_max)
                .unzip();
            fit_power_law(&x, &y, None)
        };
        fits.push(DzFit {
            model,
            individual: single(|s| s.dz1),
            paper: single(|s| s.dz1_paper),
            arithmetic_means: means(mean),
            geometric_means: means(geometric_mean),
        });
    }
    fits
}

/// f_tau per (model, phi, gdot), over the relaxations of every N.
fn f_tau_fits(points: &[PointAnalysis]) -> Vec<FTau> {
    let mut keys: Vec<(Model, u64, u64)> = points.iter().map(slice_key).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .map(|key| {
            let at: Vec<&PointAnalysis> = points.iter().filter(|p| slice_key(p) == key).collect();
            let (dz, tau, g) = unzip3(grouped_pairs(&at));
            FTau {
                model: key.0,
                phi: f64::from_bits(key.1),
                gdot: f64::from_bits(key.2),
                law: fit_power_law_grouped(&dz, &tau, &g),
            }
        })
        .collect()
}

/// (model, phi, gdot) of an f_tau, comparable.
fn slice_key_of(f: &FTau) -> (Model, u64, u64) {
    (f.model, f.phi.to_bits(), f.gdot.to_bits())
}

/// (model, phi, gdot) of a point, comparable.
fn slice_key(p: &PointAnalysis) -> (Model, u64, u64) {
    (p.id.model, p.id.phi.to_bits(), p.id.gdot.to_bits())
}

/// (delta z_1, tau_1) of a point's measured relaxations with both, delta z_1 > 0.
fn pairs(p: &PointAnalysis) -> impl Iterator<Item = (f64, f64)> + '_ {
    p.measured()
        .filter_map(|s| Some((s.dz1.filter(|d| *d > 0.0)?, s.tau1?)))
}

/// (delta z_1, tau_1, group) of the points' measured relaxations with both, delta z_1 > 0:
/// the group is the point's jackknife group of the relaxation, apart for each point
/// (different points are independent runs). `grouped_pairs_by` takes delta z_1 by `dz`.
fn grouped_pairs(points: &[&PointAnalysis]) -> Vec<(f64, f64, usize)> {
    grouped_pairs_by(points, |s| s.dz1)
}
fn grouped_pairs_by(points: &[&PointAnalysis], dz: fn(&Summary) -> Option<f64>) -> Vec<(f64, f64, usize)> {
    points
        .iter()
        .enumerate()
        .flat_map(|(i, p)| {
            p.measured_in_groups()
                .filter_map(move |(s, g)| Some((dz(s).filter(|d| *d > 0.0)?, s.tau1?, (i << 48) | g)))
        })
        .collect()
}

fn unzip3(v: impl IntoIterator<Item = (f64, f64, usize)>) -> (Vec<f64>, Vec<f64>, Vec<usize>) {
    let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
    for (x, y, g) in v {
        a.push(x);
        b.push(y);
        c.push(g);
    }
    (a, b, c)
}

/// The spreads s(z_1), s(tau_1)/tau_a and s[tau_1 / f_tau(z_1)] against N, each fitted as
/// a power of N, per (model, phi, gdot) with at least three system sizes. f_tau is that
/// (model, phi, gdot)'s fit of tau_1 against delta z_1 over the relaxations of every N.
fn spread_fits(points: &[PointAnalysis], f_tau: &[FTau]) -> Vec<SpreadFit> {
    let mut keys: Vec<(Model, u64, u64)> = points.iter().map(slice_key).collect();
    keys.sort();
    keys.dedup();
    let mut out = Vec::new();
    for (model, phi, gdot) in keys {
        let mut at: Vec<&PointAnalysis> = points.iter().filter(|p| slice_key(p) == (model, phi, gdot)).collect();
        if at.len() < 3 {
            continue;
        }
        at.sort_by_key(|p| p.id.n);
        let n: Vec<f64> = at.iter().map(|p| p.id.n as f64).collect();
        let fit = |pick: &dyn Fn(&PointAnalysis) -> Option<Estimate>| {
            let (y, err) = values(&at.iter().map(|p| pick(p)).collect::<Vec<_>>());
            fit_power_law(&n, &y, Some(&err))
        };
        let scaled = |p: &PointAnalysis| -> Option<Estimate> {
            let f = f_tau.iter().find(|f| slice_key_of(f) == (model, phi, gdot))?.law?;
            let (r, g): (Vec<f64>, Vec<usize>) = p
                .measured_in_groups()
                .filter_map(|(s, g)| {
                    Some((
                        s.tau1? / (f.amplitude * s.dz1.filter(|d| *d > 0.0)?.powf(f.exponent)),
                        g,
                    ))
                })
                .unzip();
            // Grouped as s(z_1) and s(tau_1)/tau_a are (and never below the plain error).
            (r.len() >= 3)
                .then(|| crate::study::point::at_least_plain(grouped_jackknife(&r, &g, spread), jackknife(&r, spread)))
        };
        out.push(SpreadFit {
            model,
            phi: f64::from_bits(phi),
            gdot: f64::from_bits(gdot),
            s_z1: fit(&|p| p.stats.s_z1),
            s_tau1_rel: fit(&|p| p.stats.s_tau1_rel),
            s_tau1_over_f_tau: fit(&scaled),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::summary::{Summary, measured_for_tests};
    use crate::study::point::{Method, PointId, RelaxRecord, analyze};

    /// A point of `n` disks whose relaxations spread in z_1 and tau_1 as n^-1/2.
    fn point(n: usize) -> PointAnalysis {
        let width = 0.5 / (n as f64).sqrt();
        let id = PointId {
            model: Model::Rd,
            n,
            phi: 0.838,
            gdot: 1e-7,
        };
        let method = Method {
            snapshot_strain: 1.0,
            dt: 0.2,
            window: None,
            first_stop: None,
        };
        let mut p = analyze(id, &method, Vec::new());
        p.relaxations = (0..40)
            .map(|k| {
                // A fixed, symmetric pattern of deviations in [-1, 1].
                let u = ((k * 17) % 40) as f64 / 19.5 - 1.0;
                let z1 = 3.9 + width * u;
                let summary = Summary {
                    dz1: Some(4.0 - z1),
                    ..measured_for_tests(100.0 * (1.0 + width * u), z1)
                };
                RelaxRecord {
                    seed: 0,
                    snapshot: k + 1,
                    strain: 1.0,
                    extended: false,
                    summary,
                }
            })
            .collect();
        p.stats = crate::study::point::relax_stats(&p.relaxations, Some(1));
        p
    }

    #[test]
    fn correlated_copies_do_not_report_a_smaller_error_than_their_independent_part() {
        // 40 independent relaxations (each its own jackknife group), and the same study
        // with every relaxation four times in a row (four correlated snapshots, grouped
        // in blocks of 4): beta/u_z, f_tau and s[tau_1 / f_tau] keep their errors.
        let indep = point(256);
        let mut copies = indep.clone();
        copies.relaxations = (indep.relaxations.iter())
            .flat_map(|r| {
                (0..4).map(move |c| RelaxRecord {
                    snapshot: 4 * (r.snapshot - 1) + c + 1,
                    ..r.clone()
                })
            })
            .collect();
        copies.stats = crate::study::point::relax_stats(&copies.relaxations, Some(4));
        let fit = |p: &PointAnalysis| dz_fits(std::slice::from_ref(p), 1.0)[0].individual.unwrap();
        let (a, b) = (fit(&indep), fit(&copies));
        assert_eq!((a.points, b.points, a.groups, b.groups), (40, 160, Some(40), Some(40)));
        assert!(b.exponent_err >= a.exponent_err * (1.0 - 1e-9), "{b:?} against {a:?}");
        let (x, y): (Vec<f64>, Vec<f64>) = copies.measured().map(|s| (s.dz1.unwrap(), s.tau1.unwrap())).unzip();
        let plain = fit_power_law(&x, &y, None).unwrap();
        assert!(
            plain.exponent_err < 0.6 * a.exponent_err,
            "least squares shrinks: {plain:?}"
        );
        let f = |p: &PointAnalysis| f_tau_fits(std::slice::from_ref(p))[0].law.unwrap();
        assert!(f(&copies).exponent_err >= f(&indep).exponent_err * (1.0 - 1e-9));
    }

    #[test]
    fn refused_fits_count_for_nothing_and_a_density_without_a_tau_error_is_not_entered() {
        // Four densities; at the last only one relaxation keeps its tau_1, the others'
        // fits refused (not exponential): they leave tau_a, z_1 and delta z_1 alike.
        let at = |phi: f64, measured: usize| {
            let mut p = point(256);
            p.id.phi = phi;
            for r in p.relaxations.iter_mut().skip(measured) {
                r.summary.tau1 = None;
                r.summary.fit = "not_exponential".into();
            }
            p.stats = crate::study::point::relax_stats(&p.relaxations, Some(1));
            p
        };
        let points = vec![at(0.80, 40), at(0.81, 40), at(0.82, 40), at(0.83, 1)];
        let last = &points[3].stats;
        assert_eq!((last.count, last.fitted, last.with_z1), (40, 1, 1));
        assert!(last.tau_a.unwrap().error.is_none() && last.s_z1.is_none());
        let settings = FitSettings {
            phi_j: 0.8433,
            dz_max: 0.5,
            beta_window: None,
        };
        let fits = phi_fits(&points, &settings);
        assert_eq!(fits[0].entered, vec![0.80, 0.81, 0.82]);
        assert_eq!(fits[0].tau.unwrap().points, 3);
    }

    #[test]
    fn spreads_recover_a_known_power_of_n() {
        let points: Vec<PointAnalysis> = [256, 1024, 4096, 16384].into_iter().map(point).collect();
        let f_tau = [FTau {
            model: Model::Rd,
            phi: 0.838,
            gdot: 1e-7,
            law: Some(PowerLaw {
                exponent: 0.0,
                exponent_err: 0.0,
                amplitude: 100.0,
                points: 3,
                chi2_per_dof: 0.0,
                x_min: 0.0,
                x_max: 0.0,
                groups: None,
            }),
        }];
        let fits = spread_fits(&points, &f_tau);
        let f = &fits[0];
        for (what, law) in [
            ("s_z1", f.s_z1),
            ("s_tau1_rel", f.s_tau1_rel),
            ("s_tau1_over_f_tau", f.s_tau1_over_f_tau),
        ] {
            let law = law.unwrap_or_else(|| panic!("{what}: no fit"));
            let (e, err) = (law.exponent, law.exponent_err);
            assert!(
                (e + 0.5).abs() < 0.02 && (e + 0.5).abs() <= 3.0 * err.max(1e-3),
                "{what}: {law:?}"
            );
        }
    }
}
