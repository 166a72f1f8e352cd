use super::*;

/// A k x k square lattice of equal disks (radius 0.5) with spacing a.
fn square_lattice(k: usize, a: f64) -> State {
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for m in 0..k * k {
        x.push(((m % k) as f64 + 0.5) * a);
        y.push(((m / k) as f64 + 0.5) * a);
    }
    State::new(k as f64 * a, 0.0, 0.0, x, y, vec![0.5; k * k]).unwrap()
}

#[test]
fn a_compressed_square_lattice_passes_the_count_but_is_a_saddle() {
    let state = square_lattice(8, 0.95);
    assert!(rigid_core(&state), "N_c = 2 N'");
    let look = look(&state);
    let Verdict::Unstable { curvature } = look.verdict else {
        panic!("{look:?}")
    };
    // The staggered transverse mode: 4 V'/r = -4 (1 - a) / a.
    let want = -4.0 * 0.05 / 0.95;
    assert!(curvature >= want - 1e-12 && curvature < 0.0, "{curvature} vs {want}");
    assert!(look.products > 0);
}

#[test]
fn the_network_hessian_is_the_derivative_of_its_forces() {
    // A random state at phi = 0.9: the core's forces and Hessian against central
    // differences of the positions, with the contacts unchanged by the small moves.
    let state = State::random(64, 0.9, 7).unwrap();
    let core = Core::of(&state);
    assert!(core.slots.len() > 32, "{}", core.slots.len());
    let m = 2 * core.slots.len();
    let v: Vec<f64> = (0..m).map(|k| (k as f64 * 0.61).sin()).collect();
    let eps = 1e-7;
    let (plus, minus) = (
        Core::of(&displaced(&state, &core, &v, eps)),
        Core::of(&displaced(&state, &core, &v, -eps)),
    );
    assert!(core.same_contacts(&plus) && core.same_contacts(&minus));
    let (fp, fm) = (plus.network().forces(), minus.network().forces());
    let mut hv = vec![0.0; m];
    core.network().apply(&v, &mut hv);
    let scale = hv.iter().map(|h| h.abs()).fold(0.0, f64::max);
    for k in 0..m {
        let fd = -(fp[k] - fm[k]) / (2.0 * eps);
        assert!((fd - hv[k]).abs() < 1e-6 * scale, "coordinate {k}: {fd} vs {}", hv[k]);
    }
}

#[test]
fn a_random_start_far_from_balance_is_not_jammed() {
    // Far above jamming but far from force balance: the Newton iteration meets negative
    // curvature (or contacts that change), so the look says no, whatever the count.
    let state = State::random(64, 0.9, 3).unwrap();
    assert!(rigid_core(&state));
    assert!(!matches!(look(&state).verdict, Verdict::Jammed(..)));
}

#[test]
fn too_few_contacts_are_no_rigid_core_before_any_hessian_work() {
    // An 8 x 8 lattice with a gap across the box in x: the disks of the first and last
    // column have 3 contacts (no rattler), N_c = 120 < 2 N' - 1 = 127.
    let (k, a, b) = (8, 0.9, 0.925);
    let l = k as f64 * b;
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for m in 0..k * k {
        x.push(((m % k) as f64 + 0.5) * a);
        y.push(((m / k) as f64 + 0.5) * b);
    }
    let state = State::new(l, 0.0, 0.0, x, y, vec![0.5; k * k]).unwrap();
    let core = Core::of(&state);
    assert_eq!((core.slots.len(), core.bonds.len()), (64, 120));
    assert!(!rigid_core(&state));
    assert_eq!(
        look(&state),
        Look {
            verdict: Verdict::Not("no rigid core"),
            products: 0
        }
    );
}
