//! CD's identities: total force zero, momentum conserved at rest, the energy balance to
//! second order in dt, the dissipative stress and pressure against an all-pairs sum;
//! determinism; velocities through XYZ files; the stability guard.

mod common;

use common::{on_threads, sheared_state};
use jampipe::io::xyz;
use jampipe::physics::State;
use jampipe::physics::cd::{Cd, CdParams};
use jampipe::physics::state::uniform;
use rand_pcg::Pcg64;
use rand_pcg::rand_core::SeedableRng;

/// An RD-sheared dense state with small random non-affine velocities.
fn moving_state(n: usize, phi: f64, seed: u64) -> State {
    let s = sheared_state(n, phi, 1e-3, 2000, seed);
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut v = || 1e-3 * (uniform(&mut rng) - 0.5);
    let (ux, uy) = (0..n).map(|_| (v(), v())).unzip();
    s.with_velocities(ux, uy).unwrap()
}

fn params(gdot: f64, dt: f64) -> CdParams {
    CdParams {
        gdot,
        dt,
        ..Default::default()
    }
}

#[test]
fn total_force_is_zero_and_momentum_is_conserved_at_rest() {
    let mut cd = Cd::new(moving_state(400, 0.84, 1), params(0.0, 0.2)).unwrap();
    cd.observe().unwrap();
    let (fx, fy) = cd.forces();
    let scale: f64 = fx.iter().chain(fy).map(|f| f.abs()).sum();
    assert!(fx.iter().sum::<f64>().abs() < 1e-13 * scale && fy.iter().sum::<f64>().abs() < 1e-13 * scale);
    let momentum = |s: &State| (s.ux.iter().sum::<f64>(), s.uy.iter().sum::<f64>());
    let p0 = momentum(cd.state());
    assert!(p0.0.abs() > 1e-4, "the test needs a net momentum: {p0:?}");
    for _ in 0..1000 {
        cd.step(false).unwrap();
    }
    let p1 = momentum(cd.state());
    assert!(
        (p1.0 - p0.0).abs() < 1e-14 && (p1.1 - p0.1).abs() < 1e-14,
        "{p0:?} -> {p1:?}"
    );
}

/// sigma_dis = -(1/L^2) sum_{i<j} f^dis_x y_ij and p_dis = (1/2L^2) sum_{i<j} r_ij . f^dis,
/// with f^dis = -k_d (v_i - v_j) over touching pairs, and p_el from the elastic forces,
/// summed over all pairs and images independently of the neighbour list: equal to the
/// kernel's to round-off.
#[test]
fn dissipative_stress_and_pressure_match_an_all_pairs_sum() {
    let gdot = 1e-3;
    let s = moving_state(200, 0.84, 3);
    let o = Cd::new(s.clone(), params(gdot, 0.2)).unwrap().observe().unwrap();
    let g = s.geometry();
    let (mut sxy, mut virial, mut virial_el, mut sxy_el) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..s.n() {
        for j in i + 1..s.n() {
            let (dx, dy) = g.separation(s.x[i], s.y[i], s.x[j], s.y[j]);
            let d = s.radius[i] + s.radius[j];
            if dx * dx + dy * dy < d * d {
                // The elastic force (1 - r/d) / d along the separation: r . f = r (1 - r/d) / d.
                let r = (dx * dx + dy * dy).sqrt();
                virial_el += r * (1.0 - r / d) / d;
                sxy_el += (1.0 - r / d) / d * dx / r * dy;
                // v_i - v_j of the touching image: u_i - u_j + gdot dy xhat.
                let (dvx, dvy) = (s.ux[i] - s.ux[j] + gdot * dy, s.uy[i] - s.uy[j]);
                let (fx, fy) = (-dvx, -dvy);
                sxy += fx * dy;
                virial += dx * fx + dy * fy;
            }
        }
    }
    let area = s.l * s.l;
    let (sigma_dis, p_dis) = (-sxy / area, virial / (2.0 * area));
    assert!(
        p_dis.abs() > 1e-6 && sigma_dis.abs() > 1e-6,
        "the test needs moving contacts"
    );
    assert!(
        (o.shear_stress_dis - sigma_dis).abs() < 1e-12 * sigma_dis.abs(),
        "{} vs {sigma_dis}",
        o.shear_stress_dis
    );
    assert!(
        (o.pressure_dis - p_dis).abs() < 1e-12 * p_dis.abs(),
        "{} vs {p_dis}",
        o.pressure_dis
    );
    // The total is the sum of the two, each checked against its own all-pairs sum.
    let p_el = virial_el / (2.0 * area);
    assert!(
        (o.pressure_el - p_el).abs() < 1e-12 * p_el,
        "{} vs {p_el}",
        o.pressure_el
    );
    assert!(((o.pressure - (p_el + p_dis)) / o.pressure).abs() < 1e-12, "{o:?}");
    let sigma_el = -sxy_el / area;
    assert!(
        (o.shear_stress_el - sigma_el).abs() < 1e-12 * sigma_el.abs(),
        "{o:?} vs {sigma_el}"
    );
    assert!(
        ((o.shear_stress - (sigma_el + sigma_dis)) / o.shear_stress).abs() < 1e-12,
        "{o:?}"
    );
}

/// |(E + K)(t) - (E + K)(0) - integral of (V sigma gdot - P_diss - m gdot sum u_x u_y)|
/// over t = 8 (the last term is the kinetic part of the stress).
fn balance_error(dt: f64) -> f64 {
    let gdot = 1e-2;
    let mut cd = Cd::new(moving_state(300, 0.84, 2), params(gdot, dt)).unwrap();
    let steps = (8.0 / dt).round() as usize;
    let power = |cd: &mut Cd| {
        let o = cd.observe().unwrap();
        let s = cd.state();
        let v = s.l * s.l;
        let kinetic_stress: f64 = s.ux.iter().zip(&s.uy).map(|(a, b)| a * b).sum::<f64>();
        (
            o.energy + o.kinetic_energy,
            v * o.shear_stress * gdot - o.dissipated_power - gdot * kinetic_stress,
        )
    };
    let (e0, mut w_prev) = power(&mut cd);
    let mut work = 0.0;
    for _ in 0..steps {
        cd.step(false).unwrap();
        let (_, w) = power(&mut cd);
        work += 0.5 * dt * (w_prev + w);
        w_prev = w;
    }
    let (e1, _) = power(&mut cd);
    (e1 - e0 - work).abs()
}

#[test]
fn energy_balance_holds_to_second_order_in_dt() {
    let errs: Vec<f64> = [0.2, 0.1, 0.05].iter().map(|&dt| balance_error(dt)).collect();
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            ratio > 3.0 && ratio < 5.5,
            "errors {errs:?}: halving dt must divide the error by about 4"
        );
    }
    assert!(errs[0] < 1e-3, "{errs:?}");
}

#[test]
fn bit_identical_for_1_2_and_4_threads() {
    let run = |threads| {
        on_threads(threads, || {
            let mut cd = Cd::new(moving_state(3000, 0.84, 3), params(1e-3, 0.2)).unwrap();
            let mut trace = Vec::new();
            for k in 0..300 {
                if let Some(o) = cd.step(k % 50 == 0).unwrap() {
                    trace.push([o.energy, o.shear_stress_dis, o.kinetic_energy, o.dissipated_power].map(f64::to_bits));
                }
            }
            (cd.into_state(), trace)
        })
    };
    let one = run(1);
    assert!(one.0.has_velocities());
    assert_eq!(run(2), one);
    assert_eq!(run(4), one);
}

#[test]
fn velocities_round_trip_through_xyz_bit_exactly() {
    let mut cd = Cd::new(moving_state(200, 0.84, 4), params(1e-2, 0.2)).unwrap();
    for _ in 0..500 {
        cd.step(false).unwrap();
    }
    let s = cd.into_state();
    let text = xyz::to_string_with_velocities(&s, 1e-2);
    assert!(text.lines().nth(1).unwrap().contains("velo:R:3") && text.contains(" gdot=0.01 "));
    let back = xyz::parse(&text, "t").unwrap();
    let mut want = s.in_id_order();
    want.wrap_positions();
    assert_eq!(back, want);
    assert_eq!(xyz::to_string_with_velocities(&back, 1e-2), text);
    // Without velocity columns a state starts at rest.
    assert!(!xyz::parse(&xyz::to_string(&s), "t").unwrap().has_velocities());
    // Lab-frame velocities alone (OVITO's `velo`), or momenta and masses alone (ase's), are
    // converted with the file's gdot. Columns: species 1, pos 3, radius 1, size_class 1,
    // pos_box 2, masses 1, velo 3, momenta 3, velo_nonaffine 2.
    let only = |props: &str, keep: &[usize]| -> String {
        text.lines()
            .enumerate()
            .map(|(k, l)| match k {
                0 => l.to_string(),
                1 => l.replace(":masses:R:1:velo:R:3:momenta:R:3:velo_nonaffine:R:2", props),
                _ => {
                    let f: Vec<&str> = l.split(' ').collect();
                    let mut out: Vec<&str> = f[..8].to_vec();
                    out.extend(keep.iter().map(|&c| f[c]));
                    out.join(" ")
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    for (props, keep) in [
        (":velo:R:3", vec![9, 10, 11]),
        (":masses:R:1:momenta:R:3", vec![8, 12, 13, 14]),
    ] {
        let approx = xyz::parse(&only(props, &keep), "t").unwrap();
        let worst = approx
            .ux
            .iter()
            .zip(&want.ux)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-15, "{props}: {worst}");
    }
}

#[test]
fn a_random_start_at_dt_0_2_is_refused_and_an_rd_prepared_one_runs() {
    let mut cd = Cd::new(State::random(1024, 0.83, 5).unwrap(), params(1e-3, 0.2)).unwrap();
    let e = cd.step(false).unwrap_err().to_string();
    assert!(
        e.contains("dt = 0.2") && e.contains("m = 1") && e.contains("at most 0.1"),
        "{e}"
    );
    let mut cd = Cd::new(sheared_state(1024, 0.83, 1e-3, 2000, 5), params(1e-3, 0.2)).unwrap();
    for _ in 0..200 {
        cd.step(false).unwrap();
    }
    assert!(
        cd.max_stable_dt() > 0.22 && cd.max_stable_dt() < 0.3,
        "{}",
        cd.max_stable_dt()
    );
}

#[test]
fn the_estimated_limit_separates_stable_from_unstable_runs() {
    let state = moving_state(400, 0.84, 6);
    let mut probe = Cd::new(state.clone(), params(0.0, 0.01)).unwrap();
    probe.step(false).unwrap();
    let limit = probe.max_stable_dt() * 1.02;
    let run = |dt: f64| {
        let p = CdParams {
            stability_check: false,
            ..params(0.0, dt)
        };
        let mut cd = Cd::new(state.clone(), p).unwrap();
        for _ in 0..2000 {
            if cd.step(false).is_err() {
                return f64::INFINITY;
            }
        }
        cd.observe().unwrap().kinetic_energy
    };
    // Released elastic energy keeps K near 1e-5 in a stable run; an unstable one grows
    // until the step-size guard stops it (infinite here).
    let (below, above) = (run(0.9 * limit), run(1.15 * limit));
    assert!(below < 1e-3, "stable at 0.9 x the limit {limit}: K = {below:e}");
    assert!(
        above > 1e3 * below,
        "unstable at 1.15 x the limit {limit}: K = {above:e}"
    );
}

/// 16 disks on a grid of spacing 3 in a box of 12 (no contacts), with the small disk 2
/// moved to `at` and every disk moving at `u` along x.
fn grid(at: (f64, f64), u: f64) -> State {
    let n = 16;
    let (mut x, mut y): (Vec<f64>, Vec<f64>) = (0..n)
        .map(|k| (1.5 + 3.0 * (k % 4) as f64, 1.5 + 3.0 * (k / 4) as f64))
        .unzip();
    (x[2], y[2]) = at;
    let radius = (0..n).map(jampipe::physics::state::bidisperse_radius).collect();
    State::new(12.0, 0.0, 0.0, x, y, radius)
        .unwrap()
        .with_velocities(vec![u; n], vec![0.0; n])
        .unwrap()
}

fn compensated(gdot: f64) -> CdParams {
    CdParams {
        compensated: true,
        ..params(gdot, 0.2)
    }
}

#[test]
fn compensated_cd_positions_keep_moves_below_the_spacing_of_doubles() {
    // Issue 24: CD relaxed on plain positions, where a step below half an ulp of a
    // position is lost; compensated, the low parts carry it, as RD's do.
    let u = 3e-17;
    let start = grid((7.5, 1.5), u);
    let run = |p: CdParams| {
        let mut cd = Cd::new(start.clone(), p).unwrap();
        for _ in 0..1000 {
            cd.step(false).unwrap();
        }
        cd.into_state()
    };
    let moved = |s: &State| -> f64 {
        let k = s.id.iter().position(|&i| i == 5).unwrap();
        let lo = s.lo_x.get(k).copied().unwrap_or(0.0);
        (s.x[k] - start.x[5]) + lo
    };
    let expected = 1000.0 * 0.2 * u;
    let (fine, plain) = (run(compensated(0.0)), run(params(0.0, 0.2)));
    assert!(
        (moved(&fine) - expected).abs() < 1e-6 * expected,
        "{} against {expected:e}",
        moved(&fine)
    );
    assert_eq!(moved(&plain), 0.0, "each step rounds away on plain positions");
}

#[test]
fn compensated_cd_sees_an_overlap_held_in_the_low_parts() {
    // Disks 14 and 2 (d = 1) whose high parts are exactly in touch (x = 7.5 and 8.5)
    // and whose low parts overlap them by 5e-16, below half an ulp of 8.5 (8.9e-16)
    // and above that of the separation (1.1e-16): a contact for both the elastic and
    // the dissipative force.
    let mut s = grid((8.5, 10.5), 0.0);
    let k2 = s.id.iter().position(|&i| i == 2).unwrap();
    s.ux[k2] = 1e-3;
    let mut lo = vec![0.0; s.n()];
    lo[k2] = -5e-16;
    let s = s.with_low_parts(lo, vec![0.0; 16]).unwrap();
    let force_on_2 = |p: CdParams| {
        let mut cd = Cd::new(s.clone(), p).unwrap();
        cd.observe().unwrap();
        let k = cd.state().id.iter().position(|&i| i == 2).unwrap();
        cd.forces().0[k]
    };
    // Drag -k_d (v_2 - v_14) = -1e-3 (k_d = 1), the elastic push 5e-16 beside it.
    let f = force_on_2(compensated(0.0));
    assert!((f + 1e-3).abs() < 1e-15, "compensated: {f:e}");
    // Plain positions round the low parts in: 8.5 - 5e-16 is 8.5, no contact.
    assert_eq!(force_on_2(params(0.0, 0.2)), 0.0);
}
