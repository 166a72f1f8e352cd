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

/// A k x m triangular lattice of equal disks (radius 0.5) in a square box of side l:
/// rows m (even) apart by l / m, disks k in a row, every other row shifted by half a
/// spacing. All six neighbours overlap when both spacings are below 1.
fn triangular_lattice(k: usize, m: usize, l: f64) -> State {
    let (mut x, mut y) = (Vec::new(), Vec::new());
    let (ax, ay) = (l / k as f64, l / m as f64);
    for row in 0..m {
        for col in 0..k {
            let shift = if row % 2 == 1 { 0.5 * ax } else { 0.0 };
            x.push((col as f64 + 0.25) * ax + shift);
            y.push((row as f64 + 0.5) * ay);
        }
    }
    State::new(l, 0.0, 0.0, x, y, vec![0.5; k * m]).unwrap()
}

#[test]
fn a_newton_path_that_closes_a_contact_defers_the_verdict_to_a_later_look() {
    // A compressed triangular lattice is a stable minimum.
    let lattice = triangular_lattice(7, 8, 6.65);
    let Verdict::Jammed(_, minimum) = look(&lattice).verdict else {
        panic!("the lattice is a stable minimum: {:?}", look(&lattice).verdict)
    };
    assert!(minimum.hessian_min > 0.0 && minimum.newton_steps == 0, "{minimum:?}");
    // One disk pushed 0.07 towards its right neighbour: its left contact opens (spacing
    // 0.95 + 0.07 > 1), every disk keeps at least 5 contacts, N_c >= 2 N' - 1. Force
    // balance lies at the lattice, across the re-closing of that contact: this network is
    // not the one the dynamics ends in, so the look says no (the dynamics re-closes the
    // contact, and a later look finds the lattice jammed). Without the rule that Newton
    // steps keep the contacts, this look would call the displaced state jammed.
    let mut pushed = lattice.clone();
    pushed.x[0] += 0.07;
    let core = Core::of(&pushed);
    assert_eq!(core.bonds.len(), 3 * 56 - 1, "one contact opened");
    assert!(rigid_core(&pushed));
    let verdict = look(&pushed).verdict;
    assert!(
        matches!(verdict, Verdict::Not(why) if why.contains("network changes") || why.contains("no force balance")),
        "{verdict:?}"
    );
}
