//! One definition of every range: whatever a pipeline file accepts, the physics accepts
//! too, so a study never parses and then fails at run time on a value it was given.

use jampipe::physics::State;
use jampipe::physics::dynamics::{Dynamics, Settings};
use jampipe::protocol::defaults::{DT, MASS, SKIN};
use jampipe::study::graph::Work;
use jampipe::study::{Graph, Pipeline};

fn study(dt: f64, mass: f64, skin: f64) -> String {
    format!(
        "study: edges
model: [rd, cd]
dt: {dt:e}
mass: {mass:e}
numerics: {{skin: {skin:e}}}
grid: {{n: [64], phi: [0.3], gdot: [1.0e-3]}}
seeds: 1
shear: {{equilibrate_strain: 0.001, strain: 0.002, snapshot_every: 0.001, sample_every: 0.001}}
relax: {{}}
"
    )
}

/// The settings every simulating stage of a graph would run with.
fn settings_of(g: &Graph) -> Vec<Settings> {
    g.stages
        .iter()
        .filter_map(|s| match s.work {
            Work::Shear {
                model,
                gdot,
                dt,
                mass,
                skin,
                ..
            } => Some(Settings {
                model,
                gdot,
                dt,
                mass,
                skin,
                compensated: false,
                integrator: jampipe::physics::dynamics::Integrator::Heun,
            }),
            Work::Relax { settings: r, .. } => Some(Settings {
                model: r.model,
                gdot: 0.0,
                dt: r.dt,
                mass: r.mass,
                skin: r.skin,
                compensated: r.compensated,
                integrator: r.integrator,
            }),
            _ => None,
        })
        .collect()
}

#[test]
fn every_value_a_pipeline_accepts_the_physics_accepts() {
    // The edges of each range, and just inside the open ends.
    let tiny = 1e-9;
    for (dt, mass, skin) in [(DT.high, MASS.high, SKIN.high), (tiny, tiny, tiny)] {
        let text = study(dt, mass, skin);
        let p = Pipeline::parse(&text, "edges.yaml").unwrap_or_else(|e| panic!("{e}\n{text}"));
        let settings = settings_of(&Graph::expand(&p));
        assert!(settings.len() > 4, "{settings:?}");
        for s in settings {
            let state = State::random(64, 0.3, 1).unwrap();
            if let Err(e) = Dynamics::new(state, &s) {
                panic!("accepted by the pipeline, refused by the physics: {s:?}: {e}");
            }
        }
    }
}

#[test]
fn a_value_the_physics_refuses_is_a_parse_error() {
    for (field, text) in [
        ("skin", study(0.2, 1.0, 3.0)),
        ("dt", study(1.5, 1.0, 0.3)),
        ("mass", study(0.2, 2e6, 0.3)),
    ] {
        let e = Pipeline::parse(&text, "edges.yaml").unwrap_err();
        assert_eq!(e.exit_code(), 2, "{field}: {e}");
        let msg = e.to_string();
        assert!(msg.starts_with("edges.yaml:") && msg.contains(field), "{field}: {msg}");
    }
}

#[test]
fn the_physics_refuses_what_lies_outside_the_ranges() {
    let state = || State::random(64, 0.3, 1).unwrap();
    let ok = Settings {
        model: jampipe::physics::Model::Cd,
        gdot: 0.0,
        dt: DT.default,
        mass: MASS.default,
        skin: SKIN.default,
        compensated: false,
        integrator: jampipe::physics::dynamics::Integrator::Heun,
    };
    assert!(Dynamics::new(state(), &ok).is_ok());
    for bad in [
        Settings { skin: 3.0, ..ok },
        Settings { dt: 1.5, ..ok },
        Settings { mass: 2e6, ..ok },
    ] {
        let e = Dynamics::new(state(), &bad).err().expect("refused");
        assert_eq!(e.exit_code(), 2, "{e}");
    }
}
