use super::*;
use crate::physics::State;

#[test]
fn round_trip_is_exact() {
    let s = State::random(64, 0.8, 3).unwrap();
    let p = Payload::Shear {
        state: StateData::of(&s),
        steps: 7,
        samples: vec![Sample {
            step: 0,
            strain: 0.1,
            energy: 1e-300,
            pressure: -0.0,
            pressure_dis: 0.25,
            shear_stress: 3.0,
            shear_stress_dis: 0.5,
            kinetic_energy: 0.0,
            z: 4.5,
        }],
        force_evaluations: Some(14),
    };
    let bytes = encode(&p);
    assert_eq!(decode::<Payload>(&bytes).unwrap(), p);
    assert_eq!(
        StateData::of(&p.clone().into_state().unwrap().to_state().unwrap()),
        p.into_state().unwrap()
    );
    assert!(decode::<Payload>(&bytes[..bytes.len() - 3]).is_err());
}

/// Relaxations of format 3 read, with their force evaluations unknown.
#[test]
fn format_3_relaxations_read() {
    use crate::protocol::relax::{Contacts, CurvePoint, Ending, Relaxation};
    let contacts = Contacts {
        contacts: 90,
        z1: Some(3.9),
        rattlers: 7,
    };
    let curve = vec![CurvePoint {
        step: 4,
        energy: 1e-9,
        pressure: 2e-8,
    }];
    // Format 3's Relax is variant 2, its fields in order.
    let old = (
        3u32,
        2u32,
        Ending::Floor,
        812u64,
        3u64,
        curve.clone(),
        contacts,
        contacts,
        1e-3,
        1e-13,
    );
    let bytes = postcard::to_stdvec(&(old, Some(900.0f64), None::<f64>)).unwrap();
    let Payload::Relax(r) = decode_payload(&bytes).unwrap() else {
        panic!("not a relaxation")
    };
    let want = Relaxation {
        ending: Ending::Floor,
        steps: 812,
        list_builds: 3,
        force_evaluations: None,
        curve,
        start: contacts,
        end: contacts,
        p_start: 1e-3,
        p_end: 1e-13,
        tau_spec: Some(900.0),
        early_margin: None,
        stability: None,
        minimum: None,
    };
    assert_eq!(*r, want);
    // Format 5's Relax: the same fields with the count after list_builds.
    let old5 = (
        5u32,
        2u32,
        Ending::Floor,
        812u64,
        3u64,
        Some(1624u64),
        want.curve.clone(),
    );
    let rest = (contacts, contacts, 1e-3, 1e-13, Some(900.0f64), None::<f64>);
    let Payload::Relax(r5) = decode_payload(&postcard::to_stdvec(&(old5, rest)).unwrap()).unwrap() else {
        panic!("not a relaxation")
    };
    assert_eq!(
        *r5,
        Relaxation {
            force_evaluations: Some(1624),
            ..want.clone()
        }
    );
    // Written now, the count, the looks' log and the minimum are kept.
    let now = Payload::Relax(Box::new(Relaxation {
        force_evaluations: Some(1624),
        stability: Some(crate::protocol::relax::StabilityLog {
            looks: 3,
            unstable: 1,
            unstable_from: Some(2e3),
            unstable_to: Some(2e3),
            lowest_curvature: Some(-1e-4),
            products: 900,
            last_reason: Some("negative curvature".into()),
        }),
        minimum: Some(crate::protocol::jamming::Minimum {
            hessian_min: 2e-5,
            residual_before: 1e-3,
            residual: 1e-9,
            newton_steps: 2,
            pressure: 3e-5,
        }),
        ..want
    }));
    assert_eq!(decode_payload(&encode(&now)).unwrap(), now);
}

fn sample(step: u64) -> Sample {
    Sample {
        step,
        strain: 0.5,
        energy: 1e-3,
        pressure: 2e-2,
        pressure_dis: 0.0,
        shear_stress: 3e-3,
        shear_stress_dis: 0.0,
        kinetic_energy: 0.0,
        z: 4.1,
    }
}

/// Shear objects and checkpoints of format 4 read, their evaluations unknown; shear
/// checkpoints of format 5 read as written; a relaxation's checkpoint of format 4 or 5 (a
/// relax stage of an earlier version, whose key is no longer asked for) is refused.
#[test]
fn format_4_shear_objects_and_checkpoints_read() {
    let state = StateData::of(&State::random(32, 0.8, 5).unwrap());
    // Format 4's Shear is variant 1: state, steps, samples.
    let old = (4u32, 1u32, state.clone(), 9u64, vec![sample(3)]);
    let Payload::Shear {
        force_evaluations,
        steps,
        ..
    } = decode_payload(&postcard::to_stdvec(&old).unwrap()).unwrap()
    else {
        panic!("not a shear payload")
    };
    assert_eq!((steps, force_evaluations), (9, None));
    // A shear checkpoint of format 4: done_steps, state, samples.
    let old = (4u32, 200u64, state.clone(), vec![sample(0), sample(100)]);
    let at = decode_shear_checkpoint(&postcard::to_stdvec(&old).unwrap()).unwrap();
    assert_eq!((at.done_steps, at.force_evaluations, at.control), (200, None, None));
    assert_eq!((at.state, at.samples.len()), (state.clone(), 2));
    // Written now, the count and the controller are kept.
    let now = ShearProgress {
        force_evaluations: Some(77),
        ..ShearProgress::start(state)
    };
    assert_eq!(decode_shear_checkpoint(&encode(&now)).unwrap(), now);
    // Format 3 is refused: its stage starts over.
    assert!(decode_shear_checkpoint(&postcard::to_stdvec(&(3u32, 200u64)).unwrap()).is_err());
    for format in [5, 6, 7] {
        let mut old = encode(&now);
        old[0] = format;
        assert_eq!(decode_shear_checkpoint(&old).unwrap(), now);
    }
    for format in [4u32, 5] {
        let relax = (format, 5u64, 6u64);
        assert!(decode::<(u64, u64)>(&postcard::to_stdvec(&relax).unwrap()).is_err());
    }
    assert_eq!(decode::<(u64, u64)>(&encode(&(5u64, 6u64))).unwrap(), (5, 6));
}

/// Format 2's state: l, gamma, gamma_total, x, y, radius, ux, uy.
type OldState = (f64, f64, f64, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);
/// Format 2's sample: step, strain, energy, pressure, sigma, sigma_dis, kinetic, z.
type OldSample = (u64, f64, f64, f64, f64, f64, f64, f64);

/// Format 2's layout, written as it was (fields in order, variants by index).
#[derive(Serialize)]
enum OldPayload {
    Init {
        state: OldState,
    },
    Shear {
        state: OldState,
        steps: u64,
        samples: Vec<OldSample>,
    },
}

/// Objects of format 2 read exactly (no low parts, p_dis = 0); its analyses do not.
#[test]
fn format_2_objects_read() {
    let s = StateData::of(&State::random(32, 0.8, 9).unwrap());
    let old_state = (
        s.l,
        s.gamma,
        s.gamma_total,
        s.x.clone(),
        s.y.clone(),
        s.radius.clone(),
        s.ux.clone(),
        s.uy.clone(),
    );
    let old = OldPayload::Shear {
        state: old_state.clone(),
        steps: 11,
        samples: vec![(3, 0.5, 1e-3, 2e-2, 3e-3, 0.0, 0.0, 4.1)],
    };
    let bytes = postcard::to_stdvec(&(2u32, old)).unwrap();
    let Payload::Shear {
        state,
        steps,
        samples,
        force_evaluations,
    } = decode_payload(&bytes).unwrap()
    else {
        panic!("not a shear payload")
    };
    assert_eq!((state, steps, force_evaluations), (s.clone(), 11, None));
    let want = Sample {
        step: 3,
        strain: 0.5,
        energy: 1e-3,
        pressure: 2e-2,
        pressure_dis: 0.0,
        shear_stress: 3e-3,
        shear_stress_dis: 0.0,
        kinetic_energy: 0.0,
        z: 4.1,
    };
    assert_eq!(samples, vec![want]);
    let init = postcard::to_stdvec(&(2u32, OldPayload::Init { state: old_state })).unwrap();
    assert_eq!(decode_payload(&init).unwrap(), Payload::Init { state: s });
    // Format 2's Point is variant 3: not read.
    assert!(decode_payload(&postcard::to_stdvec(&(2u32, 3u32, 0u8)).unwrap()).is_err());
    // This format reads as itself.
    let now = encode(&Payload::Init {
        state: StateData::of(&State::random(32, 0.8, 9).unwrap()),
    });
    assert!(matches!(decode_payload(&now).unwrap(), Payload::Init { .. }));
    // Format 7 objects have this format's layout (only relaxation checkpoints changed).
    let mut seven = now.clone();
    seven[0] = 7;
    assert_eq!(decode_payload(&seven).unwrap(), decode_payload(&now).unwrap());
}

/// A relaxation's checkpoint of this format resumes; older ones (relax stages of versions
/// 3 and 4, whose keys are no longer asked for) are refused.
#[test]
fn only_this_formats_relaxation_checkpoints_resume() {
    use crate::protocol::relax::{RelaxSettings, start};
    let settings = RelaxSettings::defaults(crate::physics::Model::Rd);
    let at = start(&State::random(32, 0.8, 5).unwrap(), &settings);
    let now = encode(&at);
    assert_eq!(decode_relax_checkpoint(&now).unwrap(), at);
    for format in [4, 5, 6, 7] {
        let mut old = now.clone();
        old[0] = format;
        assert!(decode_relax_checkpoint(&old).is_err());
    }
}
