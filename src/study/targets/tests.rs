use super::*;

/// Two seeds, 4 snapshots per seed (strain 1, every 0.25), targets on tau_a (5 %) and z1.
fn pipeline(targets: &str) -> Pipeline {
    let text = format!(
        "study: t\ngrid: {{n: [64], phi: [0.82], gdot: [1.0e-2]}}\nseeds: 2\n\
         shear: {{start_strain: 0.5, strain: 1.0, snapshot_every: 0.25}}\nrelax: {{}}\ntargets: {targets}\n"
    );
    Pipeline::parse(&text, "t.yaml").unwrap()
}

fn reached(quantity: &'static str, error: Option<f64>, target: f64) -> Reached {
    Reached {
        unmeasurable: false,
        quantity,
        relative: true,
        error,
        target,
    }
}

const PILOT: Size = Size { seeds: 2, snapshots: 4 };

#[test]
fn a_point_that_meets_every_target_is_not_extended() {
    let p = pipeline("{tau_a: 0.05, z1: 0.01, max_seeds: 8, max_strain: 4}");
    let t = p.targets.unwrap();
    let r = [reached("tau_a", Some(0.05), 0.05), reached("z1", Some(0.002), 0.01)];
    assert_eq!(next(&t, &p, PILOT, &r), Status::Met);
}

#[test]
fn more_strain_first_then_more_seeds() {
    // tau_a at 10 % against 5 %: four times the work, 8 -> 32 relaxations: 16 per seed
    // fit under max_strain = 4 (16 snapshots).
    let p = pipeline("{tau_a: 0.05, max_seeds: 8, max_strain: 4}");
    let t = p.targets.unwrap();
    let r = [reached("tau_a", Some(0.1), 0.05)];
    assert_eq!(
        next(&t, &p, PILOT, &r),
        Status::Extended(Size {
            seeds: 2,
            snapshots: 16
        })
    );
    // With max_strain = 2 (8 snapshots per seed), the rest comes from seeds: 32 / 8 = 4.
    let p = pipeline("{tau_a: 0.05, max_seeds: 8, max_strain: 2}");
    let t = p.targets.unwrap();
    assert_eq!(
        next(&t, &p, PILOT, &r),
        Status::Extended(Size { seeds: 4, snapshots: 8 })
    );
    // The factor is the largest any target asks: eta_p at 3 % against 2 % asks 2.25.
    let p = pipeline("{tau_a: 0.05, eta_p: 0.02, max_seeds: 8, max_strain: 4}");
    let t = p.targets.unwrap();
    let r = [reached("tau_a", Some(0.05), 0.05), reached("eta_p", Some(0.03), 0.02)];
    assert_eq!(
        next(&t, &p, PILOT, &r),
        Status::Extended(Size { seeds: 2, snapshots: 9 })
    );
}

#[test]
fn one_extension_grows_the_work_at_most_four_times_and_the_caps_end_it() {
    let p = pipeline("{tau_a: 0.05, max_seeds: 3, max_strain: 2}");
    let t = p.targets.unwrap();
    // 50 % against 5 % would ask 100 times the work: 4 times, 8 -> 32, capped at 3 x 8.
    let r = [reached("tau_a", Some(0.5), 0.05)];
    assert_eq!(
        next(&t, &p, PILOT, &r),
        Status::Extended(Size { seeds: 3, snapshots: 8 })
    );
    assert_eq!(next(&t, &p, Size { seeds: 3, snapshots: 8 }, &r), Status::Capped);
    // plan's prediction has no growth limit, and says when the caps stop short.
    let (at, short) = predicted(&t, &p, PILOT, &r);
    assert_eq!((at, short), (Size { seeds: 3, snapshots: 8 }, true));
    let p4 = pipeline("{tau_a: 0.05, max_seeds: 100, max_strain: 100}");
    let (at, short) = predicted(&p4.targets.unwrap(), &p4, PILOT, &r);
    assert_eq!(
        (at, short),
        (
            Size {
                seeds: 2,
                snapshots: 400
            },
            false
        )
    );
    // No error yet (one measured relaxation): double the work.
    let r = [reached("tau_a", None, 0.05)];
    assert_eq!(
        next(&t, &p, PILOT, &r),
        Status::Extended(Size { seeds: 2, snapshots: 8 })
    );
}

#[test]
fn added_seeds_are_the_smallest_numbers_not_in_the_pilot() {
    let text = "study: t\ngrid: {n: [64], phi: [0.82], gdot: [1.0e-2]}\nseeds: [1, 5]\n\
                shear: {start_strain: 0.5, strain: 1.0, snapshot_every: 0.25}\n";
    let p = Pipeline::parse(text, "t.yaml").unwrap();
    let size = Size { seeds: 4, snapshots: 4 };
    assert_eq!(size.seed_numbers(&p), vec![1, 5, 0, 2]);
    assert_eq!(Size::pilot(&p), Size { seeds: 2, snapshots: 4 });
}

#[test]
fn the_section_is_checked() {
    let bad = |targets: &str, relax: bool| {
        let text = format!(
            "study: t\ngrid: {{n: [64], phi: [0.82], gdot: [1.0e-2]}}\nseeds: 2\n\
             shear: {{start_strain: 0.5, strain: 1.0, snapshot_every: 0.25}}\n{}targets: {targets}\n",
            if relax { "relax: {}\n" } else { "" }
        );
        Pipeline::parse(&text, "t.yaml").unwrap_err().to_string()
    };
    assert!(bad("{max_seeds: 4, max_strain: 2}", true).contains("names no error"));
    assert!(bad("{tau_a: 0.05, max_seeds: 4, max_strain: 2}", false).contains("no relax section"));
    assert!(bad("{eta_p: 0.05, max_seeds: 1, max_strain: 2}", false).contains("below the pilot's 2 seeds"));
    assert!(bad("{eta_p: 0.05, max_seeds: 4, max_strain: 0.5}", false).contains("below the pilot's shear.strain"));
    assert!(bad("{eta_p: 0, max_seeds: 4, max_strain: 2}", false).contains("(0, 1]"));
    // A target below the normal numbers (issue 44: accepted, then every run failed on its
    // figure).
    assert!(bad("{tau_a: 1.0e-310, max_seeds: 4, max_strain: 2}", true).contains("normal number"));
    // Caps a machine cannot hold (issue 44: plan died building 1e5 seeds x 4e4 snapshots).
    let e = bad("{tau_a: 0.05, max_seeds: 100000, max_strain: 1.0e4}", true);
    assert!(
        e.contains("targets.max_seeds") && e.contains("4000000000 snapshots per point"),
        "{e}"
    );
    let within = "study: t\ngrid: {n: [64], phi: [0.82], gdot: [1.0e-2]}\nseeds: 2\n\
                  shear: {start_strain: 0.5, strain: 1.0, snapshot_every: 0.25}\nrelax: {}\n\
                  targets: {tau_a: 0.05, max_seeds: 100, max_strain: 200}\n";
    assert!(
        Pipeline::parse(within, "t.yaml").is_ok(),
        "80000 snapshots per point are allowed"
    );
}

#[test]
fn a_seed_list_is_capped_as_a_count_is() {
    let list = |k: usize| {
        let seeds: Vec<String> = (0..k).map(|s| s.to_string()).collect();
        format!(
            "study: t\ngrid: {{n: [64], phi: [0.82], gdot: [1.0e-2]}}\nseeds: [{}]\n\
             shear: {{start_strain: 0.5, strain: 1.0, snapshot_every: 0.25}}\n",
            seeds.join(", ")
        )
    };
    assert!(Pipeline::parse(&list(100_000), "t.yaml").is_ok());
    let e = Pipeline::parse(&list(100_001), "t.yaml").unwrap_err().to_string();
    assert!(e.contains("more than 100000 seeds"), "{e}");
}

#[test]
fn a_target_that_cannot_be_measured_stops_the_point() {
    // Issue 44: every relaxation stuck, so tau_a has no value at all; the point grew to
    // its caps (2 x 2 -> 3 x 8) with no error behind it. Without a value it stops.
    let p = pipeline("{tau_a: 0.05, eta_p: 0.5, max_seeds: 8, max_strain: 4}");
    let t = p.targets.unwrap();
    let stuck = Reached {
        unmeasurable: true,
        ..reached("tau_a", None, 0.05)
    };
    let r = [stuck, reached("eta_p", Some(0.1), 0.5)];
    assert_eq!(next(&t, &p, PILOT, &r), Status::Capped);
    let state = PointTargets {
        size: PILOT,
        status: Status::Capped,
        history: vec![(PILOT, r.to_vec())],
        pilot_prediction: None,
    };
    assert!(
        state.describe().starts_with("stopped: tau_a cannot be measured"),
        "{}",
        state.describe()
    );
    // Merely no error yet (one fitted relaxation): the point grows as before.
    let r = [reached("tau_a", None, 0.05)];
    assert!(matches!(next(&t, &p, PILOT, &r), Status::Extended(_)));
}
