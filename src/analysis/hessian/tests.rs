use super::*;

/// The bonds among disks of diameter 1 at `points` in a periodic lx x ly box.
fn bonds_of(points: &[(f64, f64)], lx: f64, ly: f64) -> Vec<Bond> {
    let wrap = |v: f64, l: f64| v - l * (v / l).round();
    let mut bonds = Vec::new();
    for i in 0..points.len() {
        for j in 0..i {
            let (dx, dy) = (wrap(points[i].0 - points[j].0, lx), wrap(points[i].1 - points[j].1, ly));
            let r = (dx * dx + dy * dy).sqrt();
            if r < 1.0 {
                bonds.push(Bond {
                    i: i as u32,
                    j: j as u32,
                    nx: dx / r,
                    ny: dy / r,
                    d: 1.0,
                    overlap: 1.0 - r,
                });
            }
        }
    }
    bonds
}

/// A k x k square lattice of spacing a: every disk touches its four neighbours.
fn square(k: usize, a: f64) -> (Vec<(f64, f64)>, f64) {
    let points = (0..k * k).map(|m| ((m % k) as f64 * a, (m / k) as f64 * a)).collect();
    (points, k as f64 * a)
}

/// A triangular lattice of spacing a, `cols` x `rows` (rows even), slightly perturbed:
/// six contacts each, stable under compression.
fn triangular(cols: usize, rows: usize, a: f64) -> (Vec<(f64, f64)>, f64, f64) {
    let h = a * 3f64.sqrt() / 2.0;
    let points = (0..cols * rows)
        .map(|m| {
            let (c, r) = (m % cols, m / cols);
            let jiggle = 1e-3 * ((m * 7919 % 101) as f64 / 101.0 - 0.5);
            (c as f64 * a + 0.5 * a * (r % 2) as f64 + jiggle, r as f64 * h - jiggle)
        })
        .collect();
    (points, cols as f64 * a, rows as f64 * h)
}

#[test]
fn the_operator_is_the_dense_matrix_and_forces_sum_to_zero() {
    let (points, lx, ly) = triangular(6, 6, 0.97);
    let bonds = bonds_of(&points, lx, ly);
    assert_eq!(bonds.len(), 3 * 36);
    let net = Network::new(36, &bonds);
    let h = net.dense();
    assert!((&h - h.transpose()).amax() < 1e-15, "H is symmetric");
    let v: Vec<f64> = (0..72).map(|k| (k as f64 * 0.37).sin()).collect();
    let mut out = vec![0.0; 72];
    net.apply(&v, &mut out);
    for r in 0..72 {
        let want: f64 = (0..72).map(|c| h[(r, c)] * v[c]).sum();
        assert!((out[r] - want).abs() < 1e-13, "row {r}: {} vs {want}", out[r]);
    }
    let f = net.forces();
    let (fx, fy) = f.chunks(2).fold((0.0, 0.0), |(x, y), c| (x + c[0], y + c[1]));
    assert!(fx.abs() < 1e-15 && fy.abs() < 1e-15);
}

#[test]
fn a_compressed_square_lattice_is_a_saddle_with_the_known_lowest_mode() {
    // Four contacts each (N_c = 2N: the count of a rigid packing), but a staggered
    // transverse shift of a row meets only the stress term of the bonds along it:
    // lambda = 4 V'/r = -4 (1 - a) / a at q = (pi, 0), whatever the size.
    let a = 0.95;
    let (points, l) = square(8, a);
    let bonds = bonds_of(&points, l, l);
    assert_eq!(bonds.len(), 2 * 64);
    let net = Network::new(64, &bonds);
    let want = -4.0 * (1.0 - a) / a;
    let dense = net.dense_spectrum();
    assert!((dense[0] - want).abs() < 1e-12, "{} vs {want}", dense[0]);
    let l = net.lowest();
    assert!(l.negative(ZERO_TOL) && l.value >= want - 1e-12, "{l:?}");
    // Conjugate gradients see the negative curvature.
    let b: Vec<f64> = (0..128).map(|k| (k as f64 * 1.3).cos()).collect();
    assert!(
        matches!(net.solve(&b, 1e-10, 1000), Solve::NegativeCurvature { curvature, .. } if curvature < 0.0),
        "{:?}",
        net.solve(&b, 1e-10, 1000)
    );
}

#[test]
fn lanczos_finds_the_lowest_mode_of_a_stable_lattice_and_cg_solves_it() {
    let (points, lx, ly) = triangular(10, 10, 0.98);
    let bonds = bonds_of(&points, lx, ly);
    let net = Network::new(100, &bonds);
    let dense = net.dense_spectrum();
    assert!(
        dense[0] > 1e-3,
        "a compressed triangular lattice is stable: {}",
        dense[0]
    );
    let l = net.lowest();
    assert!(l.positive(LANCZOS_REL_TOL, ZERO_TOL), "{l:?}");
    assert!(
        (l.value / dense[0] - 1.0).abs() < LANCZOS_REL_TOL,
        "{} vs {}",
        l.value,
        dense[0]
    );
    let mut b: Vec<f64> = (0..200).map(|k| (k as f64 * 0.71).sin()).collect();
    remove_translations(&mut b);
    let Solve::Solved { x, .. } = net.solve(&b, 1e-12, 2000) else {
        panic!("{:?}", net.solve(&b, 1e-12, 2000))
    };
    let mut hx = vec![0.0; 200];
    net.apply(&x, &mut hx);
    let err = hx.iter().zip(&b).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    assert!(err < 1e-10 * dot(&b, &b).sqrt(), "residual {err}");
}

#[test]
fn translations_are_the_null_space_that_is_projected() {
    let (points, lx, ly) = triangular(6, 6, 0.97);
    let bonds = bonds_of(&points, lx, ly);
    let net = Network::new(36, &bonds);
    let shift: Vec<f64> = (0..72).map(|k| if k % 2 == 0 { 0.3 } else { -0.2 }).collect();
    let mut out = vec![1.0; 72];
    net.apply(&shift, &mut out);
    assert!(out.iter().all(|v| v.abs() < 1e-15), "a translation costs no energy");
    let mut v = shift.clone();
    remove_translations(&mut v);
    assert!(v.iter().all(|x| x.abs() < 1e-15));
}

#[test]
fn the_lanczos_cap_grows_as_the_phonon_gap_closes() {
    // Fixed up to n = 97 657, then 64 sqrt(n): 65 536 products at n = 2^20, where a
    // stable packing at phi = 0.86 needed 13 659.
    assert_eq!(lanczos_max(4096), LANCZOS_MAX);
    assert_eq!(lanczos_max(97_000), LANCZOS_MAX);
    assert_eq!(lanczos_max(1 << 20), 65_536);
    assert!(lanczos_max(1 << 20) > 4 * 13_659);
}
