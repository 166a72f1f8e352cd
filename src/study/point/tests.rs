//! The point statistics on series whose answer is known (AR(1) snapshots).

use super::*;
use crate::analysis::testing::{ar1, gaussians};
use crate::protocol::summary::{FITTED_UNFINISHED, measured_for_tests};

/// Two seeds of `per_seed` snapshots whose tau_1 = 100 + AR(1) with coefficient `a`.
fn correlated(a: f64, per_seed: usize) -> Vec<RelaxRecord> {
    (0..2u64)
        .flat_map(|seed| {
            let x = ar1(a, per_seed, 20 + seed);
            x.into_iter().enumerate().map(move |(k, v)| RelaxRecord {
                seed: seed + 1,
                snapshot: k + 1,
                strain: 0.1 * (k + 1) as f64,
                extended: false,
                summary: measured_for_tests(100.0 + v, 3.9 + 0.001 * v),
            })
        })
        .collect()
}

#[test]
fn correlated_snapshots_are_jackknifed_in_groups() {
    // AR(1) with a = 0.8: the mean's true error is 3 times the naive one (see
    // analysis::testing::ar1).
    let (a, per_seed) = (0.8, 2000);
    let r = correlated(a, per_seed);
    let n = r.len() as f64;
    let truth = (1.0 / (1.0 - a * a) / n * (1.0 + a) / (1.0 - a)).sqrt();
    let plain = relax_stats(&r, Some(1));
    let grouped = relax_stats(&r, Some(40));
    let (e1, e40) = (
        plain.tau_a.unwrap().error.unwrap(),
        grouped.tau_a.unwrap().error.unwrap(),
    );
    assert!(e1 < 0.45 * truth, "plain {e1:e}, truth {truth:e}");
    assert!((e40 / truth - 1.0).abs() < 0.25, "grouped {e40:e}, truth {truth:e}");
    assert_eq!((plain.block, grouped.block), (Some(1), Some(40)));
    assert_eq!(plain.tau_a.unwrap().value, grouped.tau_a.unwrap().value);
    // The correlation between consecutive snapshots is seen in tau_1 and z_1 alike.
    for lag in [grouped.lag1_tau1, grouped.lag1_z1] {
        assert!((lag.unwrap() - a).abs() < 0.05, "{lag:?}");
    }
    // Independent relaxations show none.
    let r = correlated(0.0, per_seed);
    assert!(relax_stats(&r, Some(1)).lag1_tau1.unwrap().abs() < 0.05);
    // Over the two seeds: one degree of freedom, but independent by construction.
    let seeds = relax_stats(&r, None);
    assert!(seeds.block.is_none());
    // Never below the plain jackknife's (two groups can agree by chance).
    let plain = relax_stats(&r, Some(1)).tau_a.unwrap().error.unwrap();
    assert!(seeds.tau_a.unwrap().error.unwrap() >= plain);
}

#[test]
fn the_group_size_comes_from_the_decorrelation_strain() {
    assert_eq!(jackknife_block(0.25, Some(0.13)), Some(1));
    assert_eq!(jackknife_block(0.1, Some(0.1)), Some(1));
    assert_eq!(jackknife_block(0.1, Some(0.3)), Some(6));
    assert_eq!(jackknife_block(0.1, None), None);
    // A steady shear sampled every 0.01 whose p is AR(1) with a = 0.9 (its
    // autocorrelation falls below e^-2 after 19 samples) and whose E and z are
    // independent noise.
    let p = ar1(0.9, 1 << 14, 3);
    let noise = gaussians(1 << 14, 4);
    let samples: Vec<Sample> = (0..p.len())
        .map(|k| Sample {
            step: k as u64,
            strain: 0.01 * k as f64,
            energy: 1.0 + 1e-3 * noise[k],
            pressure: 1.0 + 1e-3 * p[k],
            pressure_dis: 0.0,
            shear_stress: 0.0,
            shear_stress_dis: 0.0,
            kinetic_energy: 0.0,
            z: 4.0 + 1e-3 * noise[(k + 1) % noise.len()],
        })
        .collect();
    let d = decorrelation_strain(&[&samples]).unwrap();
    assert!((d / 0.19 - 1.0).abs() < 0.2, "decorrelation strain {d}");
    // Two seeds of 30 samples (near-jamming.yaml's) cannot show a decorrelation over 19.
    assert_eq!(decorrelation_strain(&[&samples[..30], &samples[30..60]]), None);
    assert_eq!(decorrelation_strain(&[&samples[..1]]), None);
    assert_eq!(decorrelation_strain(&[]), None);
}

#[test]
fn groups_stay_within_a_seed_and_lag_pairs_need_neighbours() {
    let r = correlated(0.5, 5);
    // The groups holding a measured tau_1: every relaxation here is measured.
    let mut a = analyze(
        PointId {
            model: Model::Rd,
            n: 256,
            phi: 0.83,
            gdot: 1e-5,
        },
        &Method {
            snapshot_strain: 0.1,
            dt: 0.2,
            window: None,
            first_stop: None,
        },
        Vec::new(),
    );
    a.relaxations = r.clone();
    for (block, groups) in [(Some(1), 10), (Some(2), 6), (None, 2)] {
        a.stats = relax_stats(&a.relaxations, block);
        assert_eq!(a.tau_groups(), groups, "{block:?}");
    }
    let second = 1 << 32;
    assert_eq!(
        group_labels(&r, Some(2)),
        [0, 0, 1, 1, 2, second, second, second | 1, second | 1, second | 2]
    );
    assert_eq!(
        group_labels(&r, None),
        [0, 0, 0, 0, 0, second, second, second, second, second]
    );
    // Ten values, one None between the seeds: 8 pairs.
    let seq = in_sequence(&r, |s| s.tau1);
    assert_eq!((seq.len(), seq.iter().filter(|v| v.is_none()).count()), (11, 1));
}

/// Snapshot `snapshot` of seed 1 (0.1 apart in strain) with its summary.
fn record(snapshot: usize, summary: Summary) -> RelaxRecord {
    RelaxRecord {
        seed: 1,
        snapshot,
        strain: 0.1 * snapshot as f64,
        extended: false,
        summary,
    }
}

#[test]
fn unfinished_relaxations_count_as_measured_only_when_their_window_was_fitted() {
    // Fitted 100, 300; one censored at a partial 200 (out of tau_a, its partial value
    // reported apart); one unfinished whose window was fitted at 500 (in tau_a).
    let mut cut = measured_for_tests(200.0, 3.9);
    (cut.ending, cut.fit) = (Ending::Unfinished, "unfinished".into());
    let mut deep = measured_for_tests(500.0, 3.9);
    (deep.ending, deep.fit) = (Ending::Unfinished, FITTED_UNFINISHED.into());
    let mut r = vec![
        record(1, measured_for_tests(100.0, 3.9)),
        record(2, cut),
        record(3, measured_for_tests(300.0, 3.9)),
        record(4, deep),
    ];
    r[3].extended = true;
    let s = relax_stats(&r, Some(1));
    assert_eq!((s.fitted, s.fitted_unfinished, s.unfinished, s.extended), (3, 1, 1, 1));
    assert!((s.tau_a.unwrap().value - 300.0).abs() < 1e-12);
    assert_eq!(s.tau_partial, Some(200.0));
}

#[test]
fn stuck_relaxations_are_counted_and_in_no_mean() {
    // As above, with the unfinished one stuck instead (a partial fit to a flat curve,
    // 3.4e9 in cd-vs-rd-dense): it enters neither tau_a, nor Kaplan-Meier, nor the partial
    // mean, and is not counted as unfinished or refused.
    let mut stuck = measured_for_tests(3.4e9, 3.9);
    (stuck.ending, stuck.tau1) = (Ending::Stuck, None);
    let r = vec![
        record(1, measured_for_tests(100.0, 3.9)),
        record(2, stuck),
        record(3, measured_for_tests(300.0, 3.9)),
    ];
    let s = relax_stats(&r, Some(1));
    assert_eq!((s.fitted, s.unfinished, s.stuck, s.jammed), (2, 0, 1, 0));
    assert_eq!(s.tau_partial, None);
    assert!((s.tau_a.unwrap().value - 200.0).abs() < 1e-12);
    assert!(!r[1].summary.measured() && !r[1].summary.refused());
}
