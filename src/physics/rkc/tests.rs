use super::*;
use crate::physics::rd::{Rd, RdParams};

/// A random state relaxed by Heun for 200 tau_0: past the collisions of a random start,
/// in the smooth decay where methods can be compared.
fn decaying(n: usize, seed: u64) -> State {
    let mut rd = Rd::new(
        State::random(n, 0.84, seed).unwrap(),
        RdParams {
            dt: 0.1,
            compensated: true,
            ..Default::default()
        },
    )
    .unwrap();
    for _ in 0..2000 {
        rd.step(false).unwrap();
    }
    rd.into_state()
}

fn heun(state: &State, dt: f64, time: f64) -> State {
    heun_sheared(state, dt, time, 0.0)
}

fn heun_sheared(state: &State, dt: f64, time: f64, gdot: f64) -> State {
    let mut rd = Rd::new(
        state.clone(),
        RdParams {
            dt,
            gdot,
            compensated: true,
            ..Default::default()
        },
    )
    .unwrap();
    for _ in 0..(time / dt).round() as u64 {
        rd.step(false).unwrap();
    }
    rd.into_state()
}

fn rkc(state: &State, h: f64, time: f64) -> Rkc {
    rkc_sheared(state, h, time, 0.0)
}

fn rkc_sheared(state: &State, h: f64, time: f64, gdot: f64) -> Rkc {
    let mut r = Rkc::new(state.clone(), 0.3, gdot).unwrap();
    for _ in 0..(time / h).round() as u64 {
        r.step(h, false).unwrap();
    }
    r
}

/// Largest distance between the same particles (by id) of two states.
fn distance(a: &State, b: &State) -> f64 {
    let at = |s: &State| {
        let mut v: Vec<(u32, f64, f64)> = (0..s.n())
            .map(|i| (s.id[i], s.x[i] + s.lo_x[i], s.y[i] + s.lo_y[i]))
            .collect();
        v.sort_by_key(|t| t.0);
        v
    };
    let l = a.l;
    // Minimum image (no shear here).
    let wrap = |d: f64| d - l * (d / l).round();
    at(a)
        .iter()
        .zip(at(b))
        .map(|(p, q)| wrap(p.1 - q.1).hypot(wrap(p.2 - q.2)))
        .fold(0.0, f64::max)
}

#[test]
fn rkc_converges_at_second_order_to_the_continuous_relaxation() {
    let start = decaying(64, 3);
    // Heun at dt = 0.0025 is within 1e-10 of the continuous path here (measured against
    // 0.005: 7e-11), far below the RKC errors compared.
    let reference = heun(&start, 0.0025, 40.0);
    let moved = distance(&start, &reference);
    let errors: Vec<f64> = [4.0, 2.0, 1.0, 0.5, 0.25]
        .iter()
        .map(|&h| {
            let e = distance(&rkc(&start, h, 40.0).state, &reference);
            // Second order: e <= C h^2, C measured at 3e-5 over a displacement of 0.094.
            assert!(e < 4e-4 * moved * h * h, "h = {h}: error {e:e} over {moved:e}");
            e
        })
        .collect();
    // The constant depends on the stage count, so single halvings vary (measured 2.9 to
    // 27); over four halvings a second-order method gains at least 16^2 / 2.
    assert!(errors[0] / errors[4] > 128.0, "{errors:?}");
}

#[test]
fn rkc_shears_at_second_order_with_the_strain_at_the_stage_times() {
    let start = decaying(64, 7);
    let gdot = 2e-3;
    let reference = heun_sheared(&start, 0.0025, 40.0, gdot);
    let moved = distance(&start, &reference);
    let mut errors = Vec::new();
    for h in [2.0, 1.0, 0.5] {
        let r = rkc_sheared(&start, h, 40.0, gdot);
        assert!((r.state.gamma_total - reference.gamma_total).abs() < 1e-12);
        let e = distance(&r.state, &reference);
        assert!(e < 4e-4 * moved * h * h, "h = {h}: error {e:e} over {moved:e}");
        errors.push(e);
    }
    // Measured 3.7e-4, 1.7e-4, 2.1e-5. With the strain of every stage taken at the
    // step's start instead (c_j = 0) the error at h = 2 was 5.1e-2.
    assert!(errors[2] < 1e-4 && errors[0] / errors[2] > 8.0, "{errors:?}");
}

#[test]
fn a_long_step_takes_more_stages_and_every_evaluation_is_counted() {
    let start = decaying(64, 4);
    let mut r = Rkc::new(start, 0.3, 0.0).unwrap();
    let mut stages = 0;
    for _ in 0..60 {
        r.step(5.0, false).unwrap();
        stages += r.last_stages() as u64;
    }
    // h lambda_max is far beyond Heun's 2 here: the step needs many stages, and is stable.
    assert!(
        r.rate() * 5.0 > 20.0 && r.last_stages() > 5,
        "rate {} stages {}",
        r.rate(),
        r.last_stages()
    );
    // Stages plus one rate estimate (at step 0; the next is due 1000 tau_0 later), of at
    // least ten products.
    let lanczos = r.force_evaluations() - stages;
    assert!(
        (20..=600).contains(&lanczos),
        "{} evaluations, {stages} in stages",
        r.force_evaluations()
    );
    let o = r.observe().unwrap();
    assert!(o.energy.is_finite() && o.pressure >= 0.0);
}

#[test]
fn rkc_gives_the_same_bits_on_one_and_two_threads() {
    let start = decaying(600, 5);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut r = Rkc::new(start.clone(), 0.3, 0.0).unwrap();
            let mut obs = Vec::new();
            for k in 0..80 {
                obs.push(r.step(0.2 + 0.05 * k as f64, true).unwrap().unwrap().pressure.to_bits());
            }
            let s = r.into_state();
            (obs, s.x.iter().chain(&s.lo_x).map(|v| v.to_bits()).collect::<Vec<_>>())
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn a_step_beyond_the_largest_stage_count_is_refused_with_the_step_named() {
    let mut r = Rkc::new(decaying(64, 6), 0.3, 0.0).unwrap();
    let e = r.step(1e7, false).unwrap_err().to_string();
    assert!(
        e.contains("RKC step of 10000000 tau_0") && e.contains("max_step"),
        "{e}"
    );
}

/// The stiffest rate of `r`'s current state by a fresh estimate (from below, 2 %).
fn fresh_rate(r: &Rkc) -> f64 {
    let s = &r.core.state;
    max_stiffness(&s.geometry(), &s.particles(), &r.core.nl).0 / K_D
}

#[test]
fn stages_cover_a_contact_that_closed_since_the_estimate() {
    let mut r = Rkc::new(decaying(256, 7), 0.3, 0.0).unwrap();
    r.step(0.2, false).unwrap();
    let estimate = r.estimate;
    // Close a contact by hand: the small disk with the most contacts moved onto its
    // nearest small neighbour out of contact (the estimate is not due for 1000 tau_0).
    let s = &r.core.state;
    let (g, p) = (s.geometry(), s.particles());
    let small = |i: usize| s.radius[i] < 0.6;
    let count = |i: usize| {
        r.core
            .nl
            .neighbors(i)
            .iter()
            .filter(|&&j| guard_gap(&g, &p, i, j as usize) < 0.0)
            .count()
    };
    let nearest_open = |i: usize| {
        r.core
            .nl
            .neighbors(i)
            .iter()
            .map(|&j| j as usize)
            .filter(|&j| small(j) && guard_gap(&g, &p, i, j) > 0.0)
            .min_by(|&a, &b| guard_gap(&g, &p, i, a).total_cmp(&guard_gap(&g, &p, i, b)))
    };
    let i = (0..s.n())
        .filter(|&i| small(i) && nearest_open(i).is_some())
        .max_by_key(|&i| count(i))
        .unwrap();
    let j = nearest_open(i).unwrap();
    let (dx, dy) = p.separation(&g, j, i);
    let push = (guard_gap(&g, &p, i, j) + 0.02) / (dx * dx + dy * dy).sqrt();
    r.core.state.x[i] += push * dx;
    r.core.state.y[i] += push * dy;
    let fresh = fresh_rate(&r);
    r.step(0.2, false).unwrap();
    assert_eq!(r.guarded_steps(), 1);
    assert_eq!(r.estimate, estimate, "no new estimate was due");
    // One new pair of small disks: 2 / d^2 = 2 above the estimate's 1.02.
    assert!((r.rate() - (estimate * 1.02 + 2.0 / K_D)).abs() < 1e-12 * r.rate());
    assert!(r.rate() >= fresh, "covered {} below the state's {fresh}", r.rate());
}

#[test]
fn a_relaxation_never_steps_with_fewer_stages_than_its_stiffest_rate_needs() {
    let mut r = Rkc::new(decaying(256, 8), 0.3, 0.0).unwrap();
    r.step(0.2, false).unwrap();
    let mut worst: f64 = 0.0;
    for k in 1..400 {
        let fresh = fresh_rate(&r);
        r.step(0.2 + 0.02 * k as f64, false).unwrap();
        worst = worst.max(fresh / r.rate());
    }
    assert!(worst <= 1.0, "a step covered {worst} of its state's rate");
}

fn guard_gap(g: &crate::physics::geometry::LeesEdwards, p: &Particles, i: usize, j: usize) -> f64 {
    let (dx, dy) = p.separation(g, i, j);
    (dx * dx + dy * dy).sqrt() - (p.radius[i] + p.radius[j])
}
