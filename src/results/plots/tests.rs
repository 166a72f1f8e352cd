use super::*;
use crate::analysis::powerlaw::CommonExponent;
use crate::study::point::{Method, PointId, analyze};

#[test]
fn cd_against_rd_counts_each_models_relaxations_and_calls_the_exponent_common() {
    // The legend of the paper's CD / RD comparison says what each model's points rest on
    // (as every other figure with a beta/u_z does), and that the exponent is the two
    // models' common one: it had been labelled RD's, which tau1_against_dz1 fits alone.
    let method = Method {
        snapshot_strain: 0.25,
        dt: 0.2,
        window: None,
        first_stop: None,
    };
    let point = |model| {
        let id = PointId {
            model,
            n: 1024,
            phi: 0.838,
            gdot: 1e-4,
        };
        analyze(id, &method, Vec::new())
    };
    let (rd, cd) = (point(Model::Rd), point(Model::Cd));
    let fits = Fits {
        phi_j: 0.8433,
        dz_max: 0.3,
        beta_window: None,
        tau_against_phi: Vec::new(),
        tau1_against_dz1: Vec::new(),
        f_tau: Vec::new(),
        spreads_against_n: Vec::new(),
        cd_over_rd_at_equal_dz1: Some(CommonExponent {
            exponent: -1.92,
            exponent_err: 0.43,
            amplitude: 1.0,
            ratio: 4.21,
            ratio_err: 1.45,
            points: [9, 6],
            x_ranges: [[0.042, 0.099], [0.066, 0.177]],
            groups: Some(4),
        }),
    };
    let figure = cd_against_rd_at_equal_dz1(&[&rd, &cd], &fits).unwrap();
    for (series, p) in figure.series.iter().zip([&rd, &cd]) {
        let counts = Counts::of(std::iter::once(p)).describe();
        assert!(series.label.ends_with(&counts), "{:?} without {counts:?}", series.label);
    }
    assert_eq!(figure.fits[0].label, "common fit: β/u_z = 1.92 ± 0.43");
    assert_eq!(figure.fits[1].label, "RD fit × 4.21 ± 1.45 (CD/RD)");
}
