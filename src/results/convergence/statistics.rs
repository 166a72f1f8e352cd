//! RKC relaxations against Heun's as distributions (relax_statistics.csv): near phi_J a
//! relaxation that passes a saddle ends in a network that any perturbation may change, so
//! one relaxation's tau_1 or z_1 is a sample, and the methods agree when their samples
//! come from one distribution. Per point and RKC step bound, over the snapshots relaxed
//! by both (Heun at the study's dt and RKC):
//!
//! - `tau_a` of each (the mean tau_1) and their ratio, `z1_a` of each and their
//!   difference, with errors from the jackknife over the seeds (a seed's snapshots come
//!   from one shear and are correlated; the seeds are independent);
//! - the median of the per-snapshot ratio tau_1(RKC) / tau_1(Heun), jackknifed alike;
//! - `networks_changed`: snapshots whose z_1 differs between the two;
//! - a two-sample Kolmogorov-Smirnov test of delta z_1 = 4 - z_1 (`dz1_ks`, the largest
//!   distance between the two empirical distributions, and its asymptotic p-value
//!   `dz1_ks_p`). The two samples come from the same snapshots, so they are positively
//!   correlated and the p-value is conservative: a small one is a real difference.

use super::{Pick, Start};
use crate::analysis::stats::{Estimate, grouped_jackknife, mean};
use crate::report::{Table, num, opt};
use crate::results::PointResult;

pub(super) const COLUMNS: [&str; 25] = [
    "model",
    "n",
    "phi",
    "gdot",
    "max_step",
    "tolerance",
    "relaxations",
    "groups",
    "tau_a_heun",
    "tau_a_heun_error",
    "tau_a_rkc",
    "tau_a_rkc_error",
    "tau_a_ratio",
    "tau_a_ratio_error",
    "tau1_ratio_median",
    "tau1_ratio_median_error",
    "z1_a_heun",
    "z1_a_rkc",
    "z1_a_difference",
    "z1_a_difference_error",
    "networks_changed",
    "dz1_ks",
    "dz1_ks_p",
    "force_evaluations_heun",
    "force_evaluations_rkc",
];

/// One snapshot relaxed by both methods: (tau_1, z_1) of each, its seed, and the force
/// evaluations of each.
struct Pair {
    heun: (Option<f64>, Option<f64>),
    rkc: (Option<f64>, Option<f64>),
    seed: usize,
    evaluations: (Option<f64>, Option<f64>),
}

/// The point's rows, one per RKC step bound or tolerance.
pub(super) fn rows(table: &mut Table, p: &PointResult, starts: &[Start], study_dt: f64, picks: &[Pick]) {
    for &pick in picks {
        let pairs: Vec<Pair> = (starts.iter())
            .filter_map(|s| {
                let (h, r) = (Pick::Heun(study_dt).run(&s.runs)?, pick.run(&s.runs)?);
                Some(Pair {
                    heun: (h.values[0], h.values[2]),
                    rkc: (r.values[0], r.values[2]),
                    seed: s.branch.seed as usize,
                    evaluations: (h.force_evaluations, r.force_evaluations),
                })
            })
            .collect();
        if !pairs.is_empty() {
            table.push(row(p, pick, &pairs));
        }
    }
}

fn row(p: &PointResult, pick: Pick, pairs: &[Pair]) -> Vec<String> {
    let id = &p.point.id;
    let both = |f: fn(&Pair) -> (Option<f64>, Option<f64>)| -> (Vec<(f64, f64)>, Vec<usize>) {
        let kept: Vec<(f64, f64, usize)> = (pairs.iter())
            .filter_map(|x| {
                let (a, b) = f(x);
                Some((a?, b?, x.seed))
            })
            .collect();
        (
            kept.iter().map(|k| (k.0, k.1)).collect(),
            kept.iter().map(|k| k.2).collect(),
        )
    };
    let (tau, tau_groups) = both(|x| (x.heun.0, x.rkc.0));
    let (z1, z1_groups) = both(|x| (x.heun.1, x.rkc.1));
    // Each value of a pair, flattened as [heun_0, rkc_0, heun_1, ...] for the jackknife.
    let flat = |v: &[(f64, f64)]| v.iter().flat_map(|&(a, b)| [a, b]).collect::<Vec<_>>();
    let doubled = |g: &[usize]| g.iter().flat_map(|&s| [s, s]).collect::<Vec<_>>();
    let side = |v: &[f64], k: usize| v.iter().skip(k).step_by(2).copied().collect::<Vec<_>>();
    let (tau_flat, tau_g) = (flat(&tau), doubled(&tau_groups));
    let (z1_flat, z1_g) = (flat(&z1), doubled(&z1_groups));
    let of = |v: &[f64], g: &[usize], f: &dyn Fn(&[f64]) -> f64| (!v.is_empty()).then(|| grouped_jackknife(v, g, f));
    let tau_heun = of(&tau_flat, &tau_g, &|v| mean(&side(v, 0)));
    let tau_rkc = of(&tau_flat, &tau_g, &|v| mean(&side(v, 1)));
    let tau_ratio = of(&tau_flat, &tau_g, &|v| mean(&side(v, 1)) / mean(&side(v, 0)));
    let median_ratio = of(&tau_flat, &tau_g, &|v| {
        median(side(v, 1).iter().zip(side(v, 0)).map(|(r, h)| r / h).collect())
    });
    let z1_diff = of(&z1_flat, &z1_g, &|v| mean(&side(v, 1)) - mean(&side(v, 0)));
    let changed = z1.iter().filter(|(h, r)| h != r).count();
    // The test takes every measured z_1 of each method, paired or not.
    let dz1 = |f: fn(&Pair) -> Option<f64>| pairs.iter().filter_map(f).map(|z| 4.0 - z).collect::<Vec<_>>();
    let ks = two_sample_ks(&dz1(|x| x.heun.1), &dz1(|x| x.rkc.1));
    let evaluations = |f: fn(&Pair) -> Option<f64>| {
        let v: Vec<f64> = pairs.iter().filter_map(f).collect();
        (!v.is_empty()).then(|| mean(&v))
    };
    let groups = {
        let mut g: Vec<usize> = pairs.iter().map(|x| x.seed).collect();
        g.sort_unstable();
        g.dedup();
        g.len()
    };
    let value = |e: Option<Estimate>| opt(e.map(|e| e.value));
    let error = |e: Option<Estimate>| opt(e.and_then(|e| e.error));
    vec![
        id.model.name().to_string(),
        id.n.to_string(),
        num(id.phi),
        num(id.gdot),
        match pick {
            Pick::Rkc(m) => num(m),
            _ => String::new(),
        },
        match pick {
            Pick::Controlled(t) => num(t),
            _ => String::new(),
        },
        pairs.len().to_string(),
        groups.to_string(),
        value(tau_heun),
        error(tau_heun),
        value(tau_rkc),
        error(tau_rkc),
        value(tau_ratio),
        error(tau_ratio),
        value(median_ratio),
        error(median_ratio),
        opt((!z1.is_empty()).then(|| mean(&z1.iter().map(|p| p.0).collect::<Vec<_>>()))),
        opt((!z1.is_empty()).then(|| mean(&z1.iter().map(|p| p.1).collect::<Vec<_>>()))),
        value(z1_diff),
        error(z1_diff),
        changed.to_string(),
        opt(ks.map(|k| k.0)),
        opt(ks.map(|k| k.1)),
        opt(evaluations(|x| x.evaluations.0)),
        opt(evaluations(|x| x.evaluations.1)),
    ]
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    match v.len() {
        0 => f64::NAN,
        k if k % 2 == 1 => v[m],
        _ => 0.5 * (v[m - 1] + v[m]),
    }
}

/// The two-sample Kolmogorov-Smirnov statistic D of `a` and `b` (the largest distance
/// between their empirical distribution functions) and its asymptotic p-value
/// Q_KS((sqrt(n_e) + 0.12 + 0.11 / sqrt(n_e)) D), n_e = n_a n_b / (n_a + n_b) (Stephens'
/// approximation, good from n_e of about 4). None if either sample is empty.
pub fn two_sample_ks(a: &[f64], b: &[f64]) -> Option<(f64, f64)> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let sorted = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v
    };
    let (a, b) = (sorted(a), sorted(b));
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (mut i, mut j, mut d) = (0, 0, 0.0f64);
    while i < a.len() && j < b.len() {
        // Step past every copy of the smaller value in both, then compare.
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / na - j as f64 / nb).abs());
    }
    let ne = na * nb / (na + nb);
    let lambda = (ne.sqrt() + 0.12 + 0.11 / ne.sqrt()) * d;
    Some((d, kolmogorov_q(lambda)))
}

/// Q_KS(lambda) = 2 sum_{j>=1} (-1)^(j-1) exp(-2 j^2 lambda^2), 1 at lambda = 0.
fn kolmogorov_q(lambda: f64) -> f64 {
    if lambda < 0.2 {
        return 1.0;
    }
    let mut sum = 0.0;
    for j in 1..=100 {
        let j = j as f64;
        let term = (-2.0 * j * j * lambda * lambda).exp();
        sum += if j as u64 % 2 == 1 { term } else { -term };
        if term < 1e-12 {
            break;
        }
    }
    (2.0 * sum).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ks_test_tells_one_distribution_from_a_shifted_one() {
        // Equal samples: D = 0, p = 1.
        let a: Vec<f64> = (0..24).map(|k| k as f64).collect();
        assert_eq!(two_sample_ks(&a, &a), Some((0.0, 1.0)));
        // Interleaved samples of one distribution: D = 1/24, p near 1.
        let b: Vec<f64> = a.iter().map(|x| x + 0.5).collect();
        let (d, p) = two_sample_ks(&a, &b).unwrap();
        assert!((d - 1.0 / 24.0).abs() < 1e-12 && p > 0.99, "{d} {p}");
        // Disjoint samples: D = 1, p tiny.
        let c: Vec<f64> = a.iter().map(|x| x + 100.0).collect();
        let (d, p) = two_sample_ks(&a, &c).unwrap();
        assert!(d == 1.0 && p < 1e-8, "{d} {p}");
        // Shifted by half the range: D = 0.5; Q_KS(lambda) at n_e = 12 from the series:
        // lambda = (sqrt(12) + 0.12 + 0.11 / sqrt(12)) 0.5 = 1.8080, Q = 0.00291.
        let e: Vec<f64> = a.iter().map(|x| x + 12.0).collect();
        let (d, p) = two_sample_ks(&a, &e).unwrap();
        assert!((d - 0.5).abs() < 1e-12, "{d}");
        assert!((p - 0.00291).abs() < 5e-5, "{p}");
        assert_eq!(two_sample_ks(&a, &[]), None);
    }

    #[test]
    fn ties_across_the_samples_are_stepped_past_together() {
        // Repeated values, some in both samples: the distributions are compared after
        // every copy of a value.
        let a = [1.0, 1.0, 2.0, 3.0];
        let b = [1.0, 2.0, 2.0, 3.0, 1.0, 3.0, 2.0, 1.0];
        let (d, _) = two_sample_ks(&a, &b).unwrap();
        // F_a(1) = 0.5, F_b(1) = 0.375; F_a(2) = 0.75, F_b(2) = 0.75.
        assert!((d - 0.125).abs() < 1e-12, "{d}");
    }
}
