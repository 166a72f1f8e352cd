//! An extended-precision check of the compensated positions: the same RD relaxation (Heun,
//! dt = 0.2, gdot = 0) carried out in double-double arithmetic (about 106 bits) from a
//! sheared state (N = 64, phi = 0.81) down to p = 1e-15, where plain doubles (ulp(L) =
//! 1.8e-15 here) no longer resolve the overlaps. The compensated run must end with the
//! reference's rattlers, its contacts but those whose gap is below what a separation in
//! doubles resolves, and its positions to 1e-15 (while plain positions are off by more
//! than 1e-13). Measured: after 82 478 steps the positions differ by 1.6e-16 (plain
//! positions: 4.1e-12); 104 of the reference's 107
//! contacts, the other 3 with overlaps of 3e-17 to 8e-17; 15 rattlers in both. 4 s.
//! JAMPIPE_PRECISION_N=256 runs a larger state (phi 0.83; about 80 s, and longer).

mod common;

use common::sheared_state;
use jampipe::physics::State;
use jampipe::physics::contacts::{contact_pairs, remove_rattlers};
use jampipe::physics::rd::{Rd, RdParams};

/// A double-double number hi + lo, |lo| <= ulp(hi) / 2.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Dd {
    hi: f64,
    lo: f64,
}

fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// Dekker's split and product: a * b = p + e exactly.
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let split = |v: f64| {
        let t = 134_217_729.0 * v;
        let h = t - (t - v);
        (h, v - h)
    };
    let p = a * b;
    let ((ah, al), (bh, bl)) = (split(a), split(b));
    (p, ((ah * bh - p) + ah * bl + al * bh) + al * bl)
}

impl Dd {
    fn of(v: f64) -> Dd {
        Dd { hi: v, lo: 0.0 }
    }
    fn norm(hi: f64, lo: f64) -> Dd {
        let (hi, lo) = two_sum(hi, lo);
        Dd { hi, lo }
    }
    fn add(self, o: Dd) -> Dd {
        let (s, e) = two_sum(self.hi, o.hi);
        Dd::norm(s, e + (self.lo + o.lo))
    }
    fn neg(self) -> Dd {
        Dd {
            hi: -self.hi,
            lo: -self.lo,
        }
    }
    fn sub(self, o: Dd) -> Dd {
        self.add(o.neg())
    }
    fn mul(self, o: Dd) -> Dd {
        let (p, e) = two_prod(self.hi, o.hi);
        Dd::norm(p, e + (self.hi * o.lo + self.lo * o.hi))
    }
    fn div(self, o: Dd) -> Dd {
        let q1 = self.hi / o.hi;
        let r = self.sub(o.mul(Dd::of(q1)));
        let q2 = r.hi / o.hi;
        let r = r.sub(o.mul(Dd::of(q2)));
        Dd::of(q1).add(Dd::of(q2)).add(Dd::of(r.hi / o.hi))
    }
    fn sqrt(self) -> Dd {
        let x = self.hi.sqrt();
        let r = self.sub(Dd::of(x).mul(Dd::of(x)));
        Dd::of(x).add(Dd::of(r.hi / (2.0 * x)))
    }
}

/// The relaxation in double-double: positions in id order, a pair list rebuilt whenever
/// a particle has moved 0.2 since the last build (its skin is 0.5), Lees-Edwards images
/// with the same image shift fl(gamma L) as the float64 code.
struct Reference {
    x: Vec<Dd>,
    y: Vec<Dd>,
    radius: Vec<f64>,
    pairs: Vec<(usize, usize)>,
    l: f64,
    row_shift: f64,
    x0: Vec<f64>,
    y0: Vec<f64>,
}

impl Reference {
    fn new(s: &State) -> Reference {
        let s = s.in_id_order();
        let mut r = Reference {
            x: s.x.iter().map(|&v| Dd::of(v)).collect(),
            y: s.y.iter().map(|&v| Dd::of(v)).collect(),
            radius: s.radius.clone(),
            pairs: Vec::new(),
            l: s.l,
            row_shift: s.geometry().row_shift,
            x0: Vec::new(),
            y0: Vec::new(),
        };
        r.build();
        r
    }

    /// Every pair within 0.5 of contact, from the high parts.
    fn build(&mut self) {
        self.pairs.clear();
        for i in 0..self.x.len() {
            for j in i + 1..self.x.len() {
                let (dx, dy) = self.separation(&self.x, &self.y, i, j);
                if dx.hi.hypot(dy.hi) < self.radius[i] + self.radius[j] + 0.5 {
                    self.pairs.push((i, j));
                }
            }
        }
        self.x0 = self.x.iter().map(|v| v.hi).collect();
        self.y0 = self.y.iter().map(|v| v.hi).collect();
    }

    fn moved(&self) -> f64 {
        (0..self.x.len())
            .map(|i| (self.x[i].hi - self.x0[i]).hypot(self.y[i].hi - self.y0[i]))
            .fold(0.0, f64::max)
    }

    /// r_i - r_j of the nearest image, with r = x + dx (the positions moved by d).
    fn separation(&self, x: &[Dd], y: &[Dd], i: usize, j: usize) -> (Dd, Dd) {
        let mut dy = y[i].sub(y[j]);
        let rows = (dy.hi / self.l).round();
        dy = dy.sub(Dd::of(rows * self.l));
        let mut dx = x[i].sub(x[j]).sub(Dd::of(rows * self.row_shift));
        let cols = (dx.hi / self.l).round();
        dx = dx.sub(Dd::of(cols * self.l));
        (dx, dy)
    }

    /// Forces and the pressure at (x, y).
    fn forces(&self, x: &[Dd], y: &[Dd]) -> (Vec<Dd>, Vec<Dd>, f64) {
        let n = x.len();
        let (mut fx, mut fy) = (vec![Dd::default(); n], vec![Dd::default(); n]);
        let mut virial = Dd::default();
        for &(i, j) in &self.pairs {
            let (dx, dy) = self.separation(x, y, i, j);
            let r2 = dx.mul(dx).add(dy.mul(dy));
            let r = r2.sqrt();
            let d = Dd::of(self.radius[i] + self.radius[j]);
            let overlap = d.sub(r);
            if overlap.hi > 0.0 {
                let coef = overlap.div(r.mul(d).mul(d));
                let (ax, ay) = (coef.mul(dx), coef.mul(dy));
                fx[i] = fx[i].add(ax);
                fy[i] = fy[i].add(ay);
                fx[j] = fx[j].sub(ax);
                fy[j] = fy[j].sub(ay);
                virial = virial.add(coef.mul(r2));
            }
        }
        (fx, fy, virial.hi / (2.0 * self.l * self.l))
    }

    /// One Heun step (k_d = 1); returns the pressure at its start.
    fn step(&mut self, dt: f64) -> f64 {
        if self.moved() > 0.2 {
            self.build();
        }
        let dt = Dd::of(dt);
        let half = Dd::of(0.5).mul(dt);
        let (fx, fy, p) = self.forces(&self.x, &self.y);
        let xp: Vec<Dd> = self.x.iter().zip(&fx).map(|(x, f)| x.add(dt.mul(*f))).collect();
        let yp: Vec<Dd> = self.y.iter().zip(&fy).map(|(y, f)| y.add(dt.mul(*f))).collect();
        let (gx, gy, _) = self.forces(&xp, &yp);
        for i in 0..self.x.len() {
            self.x[i] = self.x[i].add(half.mul(fx[i].add(gx[i])));
            self.y[i] = self.y[i].add(half.mul(fy[i].add(gy[i])));
        }
        p
    }

    /// The contacting pairs (by id).
    fn contacts(&self) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        for &(i, j) in &self.pairs {
            let (dx, dy) = self.separation(&self.x, &self.y, i, j);
            let r = dx.mul(dx).add(dy.mul(dy)).sqrt();
            if Dd::of(self.radius[i] + self.radius[j]).sub(r).hi > 0.0 {
                out.push((i as u32, j as u32));
            }
        }
        out
    }
}

/// Contacting pairs of a float64 state, by particle id, sorted.
fn contacts_by_id(s: &State) -> Vec<(u32, u32)> {
    let mut out: Vec<(u32, u32)> = contact_pairs(s)
        .into_iter()
        .map(|(i, j)| {
            let (a, b) = (s.id[i as usize], s.id[j as usize]);
            (a.min(b), a.max(b))
        })
        .collect();
    out.sort();
    out
}

fn rattlers(n: usize, pairs: &[(u32, u32)]) -> usize {
    remove_rattlers(n, pairs).0.iter().filter(|&&k| !k).count()
}

#[test]
fn compensated_positions_follow_a_double_double_relaxation_to_p_1e_15() {
    let (n, phi, seed) = match std::env::var("JAMPIPE_PRECISION_N").ok().and_then(|v| v.parse().ok()) {
        Some(n) => (n, 0.83, 1),
        None => (64, 0.81, 2),
    };
    let start = sheared_state(n, phi, 1e-3, 4000, seed);
    let mut reference = Reference::new(&start);
    let run = |compensated: bool| {
        Rd::new(
            start.clone(),
            RdParams {
                compensated,
                ..Default::default()
            },
        )
        .unwrap()
    };
    let (mut fine, mut plain) = (run(true), run(false));
    let mut steps = 0;
    let mut p = f64::INFINITY;
    while p > 1e-15 {
        assert!(steps < 400_000, "the reference did not reach p = 1e-15 (p = {p:e})");
        p = reference.step(0.2);
        fine.step(false).unwrap();
        plain.step(false).unwrap();
        steps += 1;
    }
    let want = reference.contacts();
    let (got, plain_got) = (contacts_by_id(fine.state()), contacts_by_id(plain.state()));
    eprintln!(
        "after {steps} steps (p = {p:.2e}): double-double {} contacts, {} rattlers; compensated {} / {}; plain {} / {}",
        want.len(),
        rattlers(n, &want),
        got.len(),
        rattlers(n, &got),
        plain_got.len(),
        rattlers(n, &plain_got)
    );
    assert!(rattlers(n, &want) < n, "the test needs a rigid core");
    // A separation in doubles resolves gaps to about ulp(d) = 2.2e-16 at best: a contact
    // whose reference gap is within two of those may go either way.
    let unresolved = |c: &(u32, u32)| {
        let (i, j) = (c.0 as usize, c.1 as usize);
        let (dx, dy) = reference.separation(&reference.x, &reference.y, i, j);
        let r = dx.mul(dx).add(dy.mul(dy)).sqrt();
        let gap = r.sub(Dd::of(reference.radius[i] + reference.radius[j])).hi;
        eprintln!("contact {c:?}: reference gap {gap:.2e}");
        gap.abs() < 2.0 * 2f64.powi(-52)
    };
    let differ: Vec<(u32, u32)> = want
        .iter()
        .filter(|c| !got.contains(c))
        .chain(got.iter().filter(|c| !want.contains(c)))
        .copied()
        .collect();
    assert!(
        differ.iter().all(unresolved),
        "contacts {differ:?} differ from the reference's beyond the resolution of a separation"
    );
    assert_eq!(rattlers(n, &got), rattlers(n, &want), "rattlers");
    // Positions (x + lo for the compensated run) against the reference, in id order.
    let off = |s: &State| {
        let s = s.in_id_order();
        let lo = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(0.0);
        (0..n)
            .map(|i| {
                let dx = (s.x[i] - reference.x[i].hi) + (lo(&s.lo_x, i) - reference.x[i].lo);
                let dy = (s.y[i] - reference.y[i].hi) + (lo(&s.lo_y, i) - reference.y[i].lo);
                // Mod L: either may have wrapped.
                let w = |v: f64| v - (v / s.l).round() * s.l;
                w(dx).hypot(w(dy))
            })
            .fold(0.0, f64::max)
    };
    let (fine_off, plain_off) = (off(fine.state()), off(plain.state()));
    eprintln!("largest position difference from the reference: compensated {fine_off:.2e}, plain {plain_off:.2e}");
    // Measured 1.6e-16 and 4.1e-12: bounds a factor 6 and 40 away, so that a compensation
    // that lost its low parts (the plain run's error) fails both.
    assert!(fine_off < 1e-15, "positions {fine_off:e} from the reference");
    assert!(
        plain_off > 1e-13,
        "plain positions only {plain_off:e} from the reference: the check cannot tell"
    );
}
