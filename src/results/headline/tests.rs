use super::*;
use crate::study::fits::{DzFit, PhiFit};
use crate::study::point::{Method, PointId, analyze};

fn law(exponent: f64, x_min: f64, x_max: f64, points: usize) -> PowerLaw {
    PowerLaw {
        exponent,
        exponent_err: 0.2,
        amplitude: 1.0,
        points,
        chi2_per_dof: 1.0,
        x_min,
        x_max,
        groups: None,
    }
}

fn phi_fit(n: usize, gdot: f64, beta: f64) -> PhiFit {
    PhiFit {
        model: Model::Rd,
        n,
        gdot,
        tau: Some(law(-beta, 0.0133, 0.0333, 3)),
        tau_diss: Some(law(-1.3, 0.0133, 0.0333, 3)),
        tau_free_phi_j: None,
        entered: vec![0.81, 0.82, 0.83],
        rate_dependent: Vec::new(),
        outside_window: Vec::new(),
    }
}

/// How the test points are read (no stored inputs: their relaxations are set directly).
fn method() -> Method {
    Method {
        snapshot_strain: 0.25,
        dt: 0.2,
        window: None,
        first_stop: None,
    }
}

fn point(n: usize, phi: f64, gdot: f64, tau_over_eta_p: f64) -> PointAnalysis {
    let id = PointId {
        model: Model::Rd,
        n,
        phi,
        gdot,
    };
    let mut p = analyze(id, &method(), Vec::new());
    p.tau_over_eta_p = Some(Estimate {
        value: tau_over_eta_p,
        error: Some(1.0),
    });
    p
}

fn fits(phi: Vec<PhiFit>, dz: Option<PowerLaw>) -> Fits {
    Fits {
        phi_j: 0.8433,
        dz_max: 0.3,
        beta_window: None,
        tau_against_phi: phi,
        tau1_against_dz1: vec![DzFit {
            model: Model::Rd,
            individual: dz,
            paper: None,
            arithmetic_means: None,
            geometric_means: None,
        }],
        f_tau: Vec::new(),
        spreads_against_n: Vec::new(),
        cd_over_rd_at_equal_dz1: None,
    }
}

#[test]
fn beta_comes_from_the_largest_n_and_then_the_lowest_rate() {
    let f = fits(
        vec![
            phi_fit(256, 1e-4, 2.0),
            phi_fit(512, 1e-3, 2.5),
            phi_fit(512, 1e-4, 2.65),
        ],
        Some(law(-1.57, 0.065, 0.298, 28)),
    );
    let points = [point(512, 0.81, 1e-4, 40.0)];
    let refs: Vec<&PointAnalysis> = points.iter().collect();
    let rows = rows(&refs, &f);
    let names: Vec<&str> = rows.iter().map(|r| r.quantity.as_str()).collect();
    assert_eq!(
        names,
        [
            "beta from tau (RD)",
            "beta from tau_diss (RD)",
            "beta/u_z (RD)",
            "tau/eta_p (RD)"
        ]
    );
    assert_eq!(rows[0].value, 2.65, "beta is positive, the exponent negated");
    assert_eq!(
        rows[0].regime,
        "N=512, phi_J-phi=0.0133-0.0333, gdot=1e-4, phi_J=0.8433 imposed"
    );
    assert_eq!(
        (rows[0].paper, rows[1].paper, rows[2].paper, rows[3].paper),
        (2.71, 2.78, 2.69, 36.0)
    );
    assert_eq!(rows[2].regime, "N=512, 28 relaxations, dz1=4-4/N'-z_1 in 0.065-0.298");
}

#[test]
fn a_p_comes_from_the_lowest_rate_and_there_the_lowest_density() {
    let points = [
        point(256, 0.80, 1e-3, 300.0),
        point(256, 0.82, 1e-4, 60.0),
        point(256, 0.81, 1e-4, 42.0),
        point(256, 0.83, 1e-4, 215.0),
    ];
    let refs: Vec<&PointAnalysis> = points.iter().collect();
    let rows = rows(&refs, &fits(Vec::new(), None));
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(
        (rows[0].value, rows[0].regime.as_str()),
        (42.0, "N=256, phi=0.81, gdot=1e-4")
    );
}

#[test]
fn a_study_without_fits_has_no_headline_and_the_lines_fit_80_columns() {
    assert!(rows(&[], &fits(Vec::new(), None)).is_empty());
    let f = fits(vec![phi_fit(1024, 1e-7, 2.65)], Some(law(-1.57, 0.065, 0.298, 1625)));
    let lines = lines(&rows(&[], &f));
    // Each row: the numbers, both regimes, and the relaxations' endings it rests on.
    assert_eq!(lines.len(), 1 + 3 * 4);
    for l in &lines {
        assert!(l.chars().count() <= 80, "{} columns: {l}", l.chars().count());
    }
    // Every kind of ending said, and broken to fit.
    let all = Counts {
        count: 2719,
        fitted: 1625,
        fitted_unfinished: 12,
        extended: 400,
        censored: 30,
        stuck: 20,
        refused: 900,
        jammed: 144,
    };
    assert_eq!(
        all.describe(),
        "1625 of 2719 fitted (12 unfinished); 400 extended, 30 censored, 20 stuck, 900 refused, 144 jammed"
    );
    let text = format!("relaxations {}", all.describe());
    let broken = wrapped(&text, &" ".repeat(13), 80);
    assert_eq!(broken.len(), 2, "{broken:?}");
    assert!(broken.iter().all(|l| l.chars().count() <= 80), "{broken:?}");
    assert_eq!(broken.join(" ").split_whitespace().collect::<Vec<_>>().join(" "), text);
    // Only what is there.
    let plain = Counts {
        count: 28,
        fitted: 26,
        refused: 2,
        ..Counts::default()
    };
    assert_eq!(plain.describe(), "26 of 28 fitted; 2 refused");
}

#[test]
fn cd_over_rd_says_equal_only_where_the_ranges_overlap() {
    let ratio = |rd: [f64; 2], cd: [f64; 2]| {
        let mut f = fits(Vec::new(), None);
        f.cd_over_rd_at_equal_dz1 = Some(crate::analysis::powerlaw::CommonExponent {
            exponent: -2.0,
            exponent_err: 0.3,
            amplitude: 1.0,
            ratio: 1.23,
            ratio_err: 0.33,
            points: [10, 6],
            x_ranges: [rd, cd],
            groups: Some(8),
        });
        rows(&[], &f).pop().unwrap()
    };
    let apart = ratio([0.064, 0.1], [0.12, 0.2]);
    assert_eq!(apart.quantity, "CD/RD tau_1 (dz1 apart)");
    assert_eq!(apart.regime, "10 RD, dz1 0.064-0.1; 6 CD, dz1 0.12-0.2: no overlap");
    let equal = ratio([0.064, 0.15], [0.12, 0.2]);
    assert_eq!(equal.quantity, "CD/RD tau_1 at equal dz1");
    assert_eq!(
        equal.regime,
        "10 RD, dz1 0.064-0.15; 6 CD, dz1 0.12-0.2; overlap 0.12-0.15: 0 RD, 0 CD"
    );
}

#[test]
fn cd_over_rd_counts_the_relaxations_where_both_models_have_some() {
    // RD at delta z_1 0.05-0.10, CD at 0.07-0.18: the comparison at equal delta z_1
    // rests on the 2 RD and 1 CD relaxations in 0.07-0.10 (cd-vs-rd-dense.yaml: 1 CD).
    use crate::protocol::summary::measured_for_tests;
    use crate::study::point::RelaxRecord;
    let point = |model, dz1s: &[f64]| {
        let records = (dz1s.iter().enumerate())
            .map(|(k, &d)| {
                let mut summary = measured_for_tests(1e4 / d, 4.0 - d);
                summary.dz1 = Some(d);
                RelaxRecord {
                    seed: 1 + k as u64 % 2,
                    snapshot: 1 + k,
                    strain: 0.1 * (1 + k) as f64,
                    extended: false,
                    summary,
                }
            })
            .collect();
        let id = PointId {
            model,
            n: 1024,
            phi: 0.838,
            gdot: 1e-4,
        };
        let mut p = analyze(id, &method(), Vec::new());
        p.relaxations = records;
        p
    };
    let rd = point(Model::Rd, &[0.05, 0.06, 0.08, 0.1]);
    let cd = point(Model::Cd, &[0.07, 0.12, 0.15, 0.18]);
    let mut f = fits(Vec::new(), None);
    f.cd_over_rd_at_equal_dz1 = Some(crate::analysis::powerlaw::CommonExponent {
        exponent: -2.0,
        exponent_err: 0.3,
        amplitude: 1.0,
        ratio: 4.2,
        ratio_err: 1.4,
        points: [4, 4],
        x_ranges: [[0.05, 0.1], [0.07, 0.18]],
        groups: Some(4),
    });
    let row = rows(&[&rd, &cd], &f).pop().unwrap();
    assert_eq!(
        row.regime,
        "4 RD, dz1 0.05-0.1; 4 CD, dz1 0.07-0.18; overlap 0.07-0.1: 2 RD, 1 CD"
    );
    // A regime longer than a line is broken to fit 80 columns.
    for l in lines(&[row]) {
        assert!(l.chars().count() <= 80, "{} columns: {l}", l.chars().count());
    }
}
