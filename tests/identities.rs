//! The physical identities of the model, each as a test (spec: "Both identities are exact
//! and make good tests"; design: "Every physical identity is a test").

mod common;

use common::sheared_state;
use jampipe::physics::State;
use jampipe::physics::contacts::contact_pairs;
use jampipe::physics::force;
use jampipe::physics::geometry::LeesEdwards;
use jampipe::physics::measure::{forces_and_observables_of, observables};
use jampipe::physics::neighbor::NeighborList;
use jampipe::physics::rd::{Rd, RdParams};

fn energy(s: &State) -> f64 {
    observables(s).energy
}

#[test]
fn forces_are_minus_the_energy_gradient() {
    let s = sheared_state(64, 0.88, 1e-3, 200, 11);
    let (fx, fy, _) = forces_and_observables_of(&s);
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for i in 0..s.n() {
        for axis in 0..2 {
            let shifted = |dh: f64| {
                let mut t = s.clone();
                if axis == 0 {
                    t.x[i] += dh
                } else {
                    t.y[i] += dh
                }
                energy(&t)
            };
            let fd = -(shifted(h) - shifted(-h)) / (2.0 * h);
            let f = if axis == 0 { fx[i] } else { fy[i] };
            worst = worst.max((fd - f).abs());
        }
    }
    let scale = fx.iter().map(|f| f.abs()).fold(0.0, f64::max);
    assert!(scale > 1e-3, "the test state must have real forces");
    assert!(worst < 1e-7 * scale.max(1.0), "largest |F + dE/dr| = {worst:e}");
}

#[test]
fn pressure_is_minus_de_dv_under_uniform_scaling() {
    let s = sheared_state(128, 0.87, 1e-3, 300, 12);
    let p = observables(&s).pressure;
    let h = 1e-6;
    let scaled = |lambda: f64| {
        let mut t = s.clone();
        t.l *= lambda;
        t.x.iter_mut().for_each(|v| *v *= lambda);
        t.y.iter_mut().for_each(|v| *v *= lambda);
        (energy(&t), t.l * t.l)
    };
    let ((e_up, v_up), (e_dn, v_dn)) = (scaled(1.0 + h), scaled(1.0 - h));
    let fd = -(e_up - e_dn) / (v_up - v_dn);
    assert!(p > 1e-4);
    assert!((fd - p).abs() < 1e-6 * p, "p = {p:e}, -dE/dV = {fd:e}");
}

#[test]
fn shear_stress_is_de_dgamma_over_v() {
    let s = sheared_state(128, 0.87, 1e-3, 300, 13);
    let sigma = observables(&s).shear_stress;
    let h = 1e-7;
    // At fixed sheared coordinates (x - gamma y, y), a strain change dg moves x by dg * y.
    let strained = |dg: f64| {
        let mut t = s.clone();
        t.gamma += dg;
        for i in 0..t.n() {
            t.x[i] += dg * t.y[i];
        }
        energy(&t)
    };
    let fd = (strained(h) - strained(-h)) / (2.0 * h) / (s.l * s.l);
    assert!(sigma.abs() > 1e-5);
    assert!(
        (fd - sigma).abs() < 1e-6 * sigma.abs(),
        "sigma = {sigma:e}, dE/dgamma / V = {fd:e}"
    );
}

/// Error of the RD energy balance dE/dt = V sigma gdot - sum f^2 / k_d over time `t_end`,
/// the right side integrated by the trapezoid rule on the steps.
fn energy_balance_error(start: &State, gdot: f64, dt: f64, t_end: f64) -> f64 {
    let mut sim = Rd::new(
        start.clone(),
        RdParams {
            gdot,
            dt,
            ..Default::default()
        },
    )
    .unwrap();
    let steps = (t_end / dt).round() as u64;
    let rate = |sim: &mut Rd| {
        let o = sim.observe().unwrap();
        let (fx, fy) = sim.forces();
        (
            o.energy,
            sim.state().l.powi(2) * o.shear_stress * gdot - force::sum_sq(fx, fy),
        )
    };
    let (e0, mut r_prev) = rate(&mut sim);
    let mut integral = 0.0;
    let mut e = e0;
    for _ in 0..steps {
        sim.step(false).unwrap();
        let (e1, r1) = rate(&mut sim);
        integral += 0.5 * dt * (r_prev + r1);
        r_prev = r1;
        e = e1;
    }
    (e - e0) - integral
}

#[test]
fn rd_energy_balance_holds_to_second_order() {
    let start = sheared_state(64, 0.86, 1e-2, 1000, 14);
    let (gdot, t_end) = (1e-2, 8.0);
    let errs: Vec<f64> = [0.2, 0.1, 0.05]
        .iter()
        .map(|&dt| energy_balance_error(&start, gdot, dt, t_end).abs())
        .collect();
    eprintln!("energy-balance error at dt = 0.2, 0.1, 0.05: {errs:?}");
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (3.0..5.5).contains(&ratio),
            "errors {errs:?}: halving dt divided the error by {ratio}"
        );
    }
}

#[test]
fn heun_trajectories_converge_at_second_order() {
    let start = sheared_state(64, 0.86, 1e-2, 1000, 15);
    let end = |dt: f64| {
        let mut sim = Rd::new(
            start.clone(),
            RdParams {
                gdot: 1e-2,
                dt,
                ..Default::default()
            },
        )
        .unwrap();
        for _ in 0..(4.0 / dt).round() as u64 {
            sim.step(false).unwrap();
        }
        sim.into_state().in_id_order()
    };
    let (a, b, c) = (end(0.2), end(0.1), end(0.05));
    let dist = max_separation;
    let ratio = dist(&a, &b) / dist(&b, &c);
    eprintln!(
        "trajectory differences {:e} {:e}, ratio {ratio}",
        dist(&a, &b),
        dist(&b, &c)
    );
    assert!(
        (3.0..5.5).contains(&ratio),
        "successive differences shrank by {ratio}, expected ~4"
    );
}

#[test]
fn strain_remap_and_translation_change_no_observable() {
    let s = sheared_state(256, 0.85, 1e-3, 300, 16);
    let base = observables(&s);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(1e-300);
    // The same positions with the tilt gamma + 1 (and gamma - 1): the same lattice.
    let mut nl = NeighborList::new(0.3);
    nl.build(&s.geometry(), &s.x, &s.y, &s.radius, 0.0);
    let p = s.particles();
    let (mut fx, mut fy) = (vec![0.0; s.n()], vec![0.0; s.n()]);
    for shift in [1.0, -1.0, 2.0] {
        let g = LeesEdwards::new(s.l, s.gamma + shift);
        let o = force::forces_and_observables(&g, &p, &nl, &mut fx, &mut fy);
        assert!(
            close(o.energy, base.energy)
                && close(o.pressure, base.pressure)
                && close(o.shear_stress, base.shear_stress),
            "gamma + {shift}: {o:?} vs {base:?}"
        );
    }
    // The spec's remap in sheared coordinates: x_sh += y_sh as gamma drops by 1, positions
    // unchanged; reading a file at strain gamma + 1 must give the same numbers.
    let moved = State::new(
        s.l,
        s.gamma + 1.0,
        s.gamma_total,
        s.x.clone(),
        s.y.clone(),
        s.radius.clone(),
    )
    .unwrap();
    let o = observables(&moved);
    assert!(close(o.energy, base.energy) && close(o.shear_stress, base.shear_stress));
    // A uniform translation, wrapped back into the box.
    let mut t = s.clone();
    t.x.iter_mut().for_each(|v| *v += 0.37 * s.l);
    t.y.iter_mut().for_each(|v| *v += 0.81 * s.l);
    t.wrap_positions();
    let o = observables(&t);
    let near = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs();
    assert!(
        near(o.energy, base.energy) && near(o.pressure, base.pressure) && near(o.shear_stress, base.shear_stress),
        "{o:?} vs {base:?}"
    );
}

#[test]
fn coincident_particles_give_finite_forces() {
    let mut s = State::random(32, 0.8, 17).unwrap();
    s.x[3] = s.x[5];
    s.y[3] = s.y[5];
    let (fx, fy, o) = forces_and_observables_of(&s);
    assert!(fx.iter().chain(&fy).all(|f| f.is_finite()));
    assert!(o.energy.is_finite() && o.pressure.is_finite() && o.shear_stress.is_finite());
    // Momentum: the pair forces are antisymmetric, so the total force vanishes.
    assert!(fx.iter().sum::<f64>().abs() < 1e-12 && fy.iter().sum::<f64>().abs() < 1e-12);
    let mut sim = Rd::new(s, RdParams::default()).unwrap();
    for _ in 0..20 {
        sim.step(false).unwrap();
    }
    assert!(sim.state().x.iter().all(|v| v.is_finite()));
}

#[test]
fn verlet_list_holds_every_contact_after_long_shear() {
    // A list that has survived many steps must still hold every contact (checked against a
    // fresh zero-skin list), and give the same forces up to summation order.
    let mut sim = Rd::new(
        State::random(512, 0.84, 18).unwrap(),
        RdParams {
            gdot: 1e-2,
            ..Default::default()
        },
    )
    .unwrap();
    let mut checked = 0;
    for _ in 0..3000 {
        sim.step(false).unwrap();
        if sim.steps().is_multiple_of(250) {
            sim.observe().unwrap();
            let nl = sim.neighbor_list();
            for (i, j) in contact_pairs(sim.state()) {
                assert!(
                    nl.neighbors(i as usize).contains(&j),
                    "contact {i}-{j} missing at step {}",
                    sim.steps()
                );
                checked += 1;
            }
            let (fx, fy) = sim.forces();
            let (gx, gy, _) = forces_and_observables_of(sim.state());
            let worst = (0..fx.len())
                .map(|i| (fx[i] - gx[i]).abs().max((fy[i] - gy[i]).abs()))
                .fold(0.0, f64::max);
            assert!(worst < 1e-15, "forces differ by {worst:e} at step {}", sim.steps());
        }
    }
    assert!(checked > 1000);
    assert!(
        sim.list_builds() < 3000 / 5,
        "the list should be reused: {} builds",
        sim.list_builds()
    );
}

/// Largest separation of two states of the same particles (id order).
fn max_separation(a: &State, b: &State) -> f64 {
    let (a, b) = (a.in_id_order(), b.in_id_order());
    let g = a.geometry();
    (0..a.n())
        .map(|i| {
            let (dx, dy) = g.separation(a.x[i], a.y[i], b.x[i], b.y[i]);
            dx.hypot(dy)
        })
        .fold(0.0, f64::max)
}

#[test]
fn stability_limit_is_where_heun_starts_to_amplify_perturbations() {
    // A jammed, relaxed state (phi = 0.86 > phi_J): its contact network is fixed, so the
    // linear analysis applies. Two copies 1e-9 apart separate beyond the estimated limit
    // 2 k_d / lambda_max and converge below it.
    let mut sim = Rd::new(State::random(256, 0.86, 31).unwrap(), RdParams::default()).unwrap();
    for _ in 0..20000 {
        sim.step(false).unwrap();
    }
    let limit = sim.max_stable_dt() * 1.02; // without the margin
    assert!((0.3..0.5).contains(&limit), "limit {limit}");
    let base = sim.into_state();
    let mut kicked = base.clone();
    for i in 0..kicked.n() {
        kicked.x[i] += 1e-9 * ((i * 7919 % 101) as f64 / 101.0 - 0.5);
    }
    let separation_after = |dt: f64| {
        let run = |s: &State| {
            let params = RdParams {
                dt,
                stability_check: false,
                ..Default::default()
            };
            let mut sim = Rd::new(s.clone(), params).unwrap();
            for _ in 0..400 {
                sim.step(false).unwrap();
            }
            sim.into_state()
        };
        max_separation(&run(&base), &run(&kicked))
    };
    let start = max_separation(&base, &kicked);
    let (below, above) = (separation_after(0.95 * limit), separation_after(1.05 * limit));
    eprintln!("limit {limit:.4}: separation {start:.2e} -> {below:.2e} at 0.95x, {above:.2e} at 1.05x");
    assert!(below < 2.0 * start, "stable side grew: {start:e} -> {below:e}");
    // The growth saturates where the unstable mode opens a contact (at the scale of the
    // smallest overlaps, here ~1e-7), so two decades is the clear signature.
    assert!(
        above > 1e2 * start,
        "unstable side did not grow: {start:e} -> {above:e}"
    );
    // With the check on, the unstable time step is refused with the limit in the message.
    let err = Rd::new(
        base.clone(),
        RdParams {
            dt: 1.05 * limit,
            ..Default::default()
        },
    )
    .unwrap()
    .step(false)
    .unwrap_err();
    assert!(err.to_string().contains("stability limit"), "{err}");
    assert!(
        Rd::new(
            base,
            RdParams {
                dt: 0.95 * limit,
                ..Default::default()
            }
        )
        .unwrap()
        .step(false)
        .is_ok()
    );
}
