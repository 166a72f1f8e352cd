//! Jammed means a stable minimum (protocol/jamming.rs): the cases a rule on the shape of
//! p(t) got wrong, each decided here by the state alone.

mod common;

use common::{in_segments, sheared_state};
use jampipe::physics::State;
use jampipe::physics::dynamics::Integrator;
use jampipe::physics::geometry::two_sum;
use jampipe::physics::measure::measure;
use jampipe::protocol::relax::{self, Ending, RelaxSettings, Relaxation};
use std::sync::atomic::AtomicBool;

fn settings(time_limit: f64) -> RelaxSettings {
    RelaxSettings {
        model: jampipe::physics::Model::Rd,
        mass: 0.0,
        dt: 0.2,
        skin: 0.3,
        floor: 1e-13,
        time_limit,
        stall_time: 1e5,
        fit_max: 1e-7,
        early_stop: false,
        compensated: true,
        integrator: Integrator::Rkc { max_step: 5.0 },
    }
}

fn relax(state: &State, s: &RelaxSettings) -> (Relaxation, State) {
    relax::run_to_end_with_state(state, s, &AtomicBool::new(false), |_| {}).unwrap()
}

#[test]
fn an_unjamming_relaxation_is_not_jammed_at_an_early_look_whatever_the_time_limit() {
    // N = 128 at phi = 0.840 from gdot = 1e-4 (seeds 1 and 2): they decay to the floor
    // (tau_1 = 1.9e3 and 1.0e3, z_1 = 3.68 and 3.74). Looked at early, the network holds
    // N_c >= 2 N' - 1 on its way down and p and E bend as if towards plateaus: relax stage
    // version 3 called seed 1 jammed at t = 870-1470 (z_1 = 4.0, p = 1.6e-3) with time
    // limits 3e3-1e5, and seed 2 at t = 1137 (z_1 = 3.95) with 1e4. Since relax stage
    // version 6 the looks do not depend on the limit: a short stall time brings them
    // forward, and a short limit ends the run with one more look, at the limit.
    for (seed, early) in [(1, vec![300.0, 1e3]), (2, vec![1e3])] {
        let state = sheared_state(128, 0.840, 1e-4, 50_000, seed);
        let (full, _) = relax(&state, &settings(1e6));
        assert_eq!(full.ending, Ending::Floor, "seed {seed}");
        assert!(full.end.z1.unwrap() < 3.8, "{:?}", full.end);
        for stall_time in early {
            let s = RelaxSettings {
                stall_time,
                ..settings(1e6)
            };
            let (r, _) = relax(&state, &s);
            let log = r.stability.as_ref().unwrap();
            assert_eq!(r.ending, Ending::Floor, "seed {seed}, stall time {stall_time}: {log:?}");
            assert!(log.looks >= 2, "{log:?}");
            // The looks do not move the trajectory.
            assert_eq!((r.steps, &r.curve), (full.steps, &full.curve));
        }
        for limit in [3e3, 1e4] {
            let (r, _) = relax(&state, &settings(limit));
            let log = r.stability.as_ref().unwrap();
            assert_eq!(r.ending, Ending::Unfinished, "seed {seed}, time limit {limit}: {log:?}");
            assert!(log.looks >= 1, "{log:?}");
        }
    }
}

/// An 8 x 8 square lattice of equal disks, spacing 0.95, each position moved by up to
/// 1e-9: four contacts each, forces balanced to 1e-9, a saddle of the energy.
fn perturbed_square_lattice() -> State {
    let (k, a) = (8usize, 0.95);
    let jiggle = |m: usize| 1e-9 * ((m * 7919 % 101) as f64 / 101.0 - 0.5);
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for m in 0..k * k {
        x.push(((m % k) as f64 + 0.5) * a + jiggle(m));
        y.push(((m / k) as f64 + 0.5) * a + jiggle(m + 37));
    }
    State::new(k as f64 * a, 0.0, 0.0, x, y, vec![0.5; k * k]).unwrap()
}

#[test]
fn a_saddle_is_not_jammed_and_the_relaxation_goes_on_to_a_minimum() {
    // Looked at after 50 tau_0, p and E are flat (the unstable modes have grown from 1e-9
    // by e^{0.21 t}) and the count holds: a rule on curves and counts calls it jammed.
    let state = perturbed_square_lattice();
    let s = RelaxSettings {
        stall_time: 50.0,
        ..settings(1e5)
    };
    let (r, end) = relax(&state, &s);
    let log = r.stability.as_ref().unwrap();
    assert_eq!(r.ending, Ending::Jammed, "{log:?}");
    assert!(log.unstable >= 1 && log.unstable_from.unwrap() < 100.0, "{log:?}");
    assert!(log.lowest_curvature.unwrap() < 0.0, "{log:?}");
    let m = r.minimum.unwrap();
    assert!(m.hessian_min > 0.0 && m.residual <= 1e-6, "{m:?}");
    let (e0, e1) = (measure(&state).energy, measure(&end).energy);
    assert!(e1 < 0.9 * e0, "the minimum lies below the saddle: {e1} vs {e0}");
    assert!(r.steps as f64 * s.dt > 100.0, "{}", r.steps);
}

#[test]
fn a_minimum_approached_with_rising_p_is_jammed_at_the_first_look() {
    // A jammed minimum (N = 128, phi = 0.840, seed 3: lowest Hessian eigenvalue about
    // 9e-4), moved by 1e-5 along a direction that lowers p: relaxing back, E falls while
    // p rises, for a time of order 1 / lambda_min. The look at t = time_limit / 100 finds
    // it stable and brings it to the same minimum; a rule that needs p to fall (or to be
    // flat to 1e-12) waits until the approach has died out.
    let sheared = sheared_state(128, 0.840, 1e-4, 50_000, 3);
    let (r, minimum) = relax(&sheared, &settings(1e6));
    assert_eq!(r.ending, Ending::Jammed);
    // p_end is the rattler-free network's pressure at the minimum; the curve's p is the
    // whole state's (rattlers not yet pushed out of contact add a little).
    let (p_min, p_full) = (r.p_end, measure(&minimum).pressure);
    let direction: Vec<f64> = (0..2 * 128).map(|k| (k * 7919 % 211) as f64 / 211.0 - 0.5).collect();
    let moved = |sign: f64| {
        let mut s = minimum.clone();
        for i in 0..128 {
            (s.x[i], s.lo_x[i]) = two_sum(s.x[i], s.lo_x[i] + sign * 1e-5 * direction[2 * i]);
            (s.y[i], s.lo_y[i]) = two_sum(s.y[i], s.lo_y[i] + sign * 1e-5 * direction[2 * i + 1]);
        }
        s
    };
    let start = [moved(1.0), moved(-1.0)]
        .into_iter()
        .min_by(|a, b| measure(a).pressure.total_cmp(&measure(b).pressure))
        .unwrap();
    assert!(measure(&start).pressure < p_full);
    let s = settings(1e6);
    let (back, end) = relax(&start, &s);
    assert_eq!(back.ending, Ending::Jammed, "{:?}", back.stability);
    // At the look p is still below the minimum's, and rising over the run's last half.
    let last = back.curve.last().unwrap();
    let half = back.curve.iter().rev().find(|c| c.step <= last.step / 2).unwrap();
    assert!(
        half.pressure < last.pressure && last.pressure < p_full,
        "{half:?} {last:?} {p_full}"
    );
    let t = back.steps as f64 * s.dt;
    assert!(t < 1.3e4, "jammed at the first look (t = 1e4), not at t = {t}");
    assert!(
        (back.p_end / p_min - 1.0).abs() < 1e-9,
        "{} vs {p_min}: {:?} {:?} {:?} {:?}",
        back.p_end,
        back.minimum,
        r.minimum,
        back.end,
        r.end
    );
    assert_eq!((back.end.z1, back.end.rattlers), (r.end.z1, r.end.rattlers));
    assert!(measure(&end).energy <= measure(&minimum).energy * (1.0 + 1e-9));
    // While p rises a segment often ends between two curve points with the rise's top
    // pending: resumed from its encoded progress at every segment end, the relaxation is
    // the one run straight (a checkpoint without the pending peak loses curve points).
    let (straight, pending) = in_segments(&start, &s, 1000, false);
    let (resumed, _) = in_segments(&start, &s, 1000, true);
    assert!(
        pending > 0,
        "no segment ended with a rise pending: the check tests nothing"
    );
    assert!(straight == resumed, "resumed at every segment end, the record differs");
}

#[test]
fn a_relaxed_state_keeps_its_low_parts_through_a_file() {
    // The minimum of a compensated relaxation, written and read back: the same bits, so
    // the same contacts, rattlers and z_1 (without the low parts, an N = 4096 state gave
    // z_1 3.77459 and 609 rattlers against the run's 3.78403 and 577).
    let (r, state) = relax(&State::random(64, 0.9, 3).unwrap(), &settings(1e6));
    assert_eq!(r.ending, Ending::Jammed);
    assert!(state.has_low_parts() && state.lo_x.iter().any(|&v| v != 0.0));
    let back = jampipe::io::xyz::parse(&jampipe::io::xyz::to_string(&state), "relaxed.xyz").unwrap();
    let ordered = state.in_id_order();
    assert_eq!((&back.x, &back.y), (&ordered.x, &ordered.y));
    assert_eq!((&back.lo_x, &back.lo_y), (&ordered.lo_x, &ordered.lo_y));
    assert_eq!(relax::Contacts::of(&back), relax::Contacts::of(&state));
    assert_eq!(relax::Contacts::of(&back), r.end);
}

#[test]
fn a_look_gives_the_same_bits_on_any_thread_count() {
    // Thousands of disks, so that the Hessian products and the dot products run in
    // several parallel chunks; the look at the minimum of a relaxation, and at a state
    // far from it.
    let (_, minimum) = relax(&State::random(3000, 0.9, 2).unwrap(), &settings(1e6));
    for state in [minimum, State::random(3000, 0.9, 5).unwrap()] {
        let looks: Vec<_> = [1, 2, 4]
            .map(|t| common::on_threads(t, || jampipe::protocol::jamming::look(&state)))
            .into();
        assert!(looks[0].products > 0);
        assert!(
            looks.iter().all(|l| *l == looks[0]),
            "{:?}",
            looks.iter().map(|l| l.products).collect::<Vec<_>>()
        );
    }
}

#[test]
fn a_minimum_with_its_rattlers_settled_has_the_minimums_pressure_and_the_cores_positions() {
    // The Newton balancing of the jamming test moves only the rattler-free core, so the
    // state it ends in presses some rattlers: `measure` on it (what a user gets from
    // `relax --out`) is above p_end. Settling the rattlers with the core fixed makes it
    // a minimum of every disk.
    let sheared = sheared_state(128, 0.840, 1e-4, 50_000, 3);
    let (r, balanced) = relax(&sheared, &settings(1e6));
    assert_eq!(r.ending, Ending::Jammed);
    let before = measure(&balanced).pressure;
    assert!(
        before / r.p_end - 1.0 > 1e-4,
        "the balanced state presses its rattlers: {before} vs {}",
        r.p_end
    );
    let mut settled = balanced.clone();
    let s = jampipe::protocol::jamming::settle_rattlers(&mut settled);
    assert!(s.rattlers > 0 && s.largest_force <= 1e-6, "{s:?}");
    let after = measure(&settled);
    assert!(
        (after.pressure / r.p_end - 1.0).abs() < 1e-6,
        "{} vs {}",
        after.pressure,
        r.p_end
    );
    assert_eq!(after.rattlers, s.rattlers);
    // Only rattlers moved: every disk that moved is one of them.
    let moved = (0..128)
        .filter(|&i| settled.x[i] != balanced.x[i] || settled.y[i] != balanced.y[i])
        .count();
    assert!(
        moved > 0 && moved <= s.rattlers,
        "{moved} moved, {} rattlers",
        s.rattlers
    );
}

#[test]
fn a_force_balanced_saddle_is_rejected_by_the_hessian_alone() {
    // The square lattice without its jiggle: every force balances by symmetry and every
    // disk has four contacts, so the count holds and no Newton step is taken; only the
    // lowest eigenvalue of the Hessian (negative: the lattice buckles under its pressure)
    // says it is no minimum.
    let mut lattice = perturbed_square_lattice();
    let (k, a) = (8usize, 0.95);
    for m in 0..k * k {
        lattice.x[m] = ((m % k) as f64 + 0.5) * a;
        lattice.y[m] = ((m / k) as f64 + 0.5) * a;
    }
    let m = measure(&lattice);
    assert_eq!((m.contacts, m.rattlers), (2 * k * k, 0), "{m:?}");
    let look = jampipe::protocol::jamming::look(&lattice);
    match look.verdict {
        jampipe::protocol::jamming::Verdict::Unstable { curvature } => assert!(curvature < 0.0, "{curvature}"),
        v => panic!("a balanced saddle must be unstable by its Hessian, not {v:?}"),
    }
    assert!(look.products > 0, "the Lanczos products were counted");
}

#[test]
fn a_hypostatic_network_at_the_floor_is_rejected_by_its_contact_count_alone() {
    // An unjamming relaxation at the floor: its rattler-free core keeps contacts (every
    // disk at least three), fewer than the 2 N' - 1 a rigid network needs. Only the count
    // rejects it before any Newton step; without the count the Newton and Hessian tests
    // would give another verdict.
    let (r, end) = relax(&sheared_state(128, 0.82, 1e-3, 5000, 1), &settings(1e6));
    assert_eq!(r.ending, Ending::Floor);
    let m = measure(&end);
    let core = (m.n - m.rattlers) as f64;
    assert!(core >= 16.0 && m.z_no_rattlers.unwrap() < 4.0 - 2.0 / core, "{m:?}");
    let look = jampipe::protocol::jamming::look(&end);
    assert_eq!(look.verdict, jampipe::protocol::jamming::Verdict::Not("no rigid core"));
    assert_eq!(look.products, 0, "rejected before any Hessian product");
}
