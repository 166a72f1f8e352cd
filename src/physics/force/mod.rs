//! Harmonic contact forces, V = (eps/2) (1 - r/d)^2 for r < d = R_i + R_j, eps = 1, and
//! the observables that come with them: total energy E, pressure p and shear stress sigma.
//!
//! Each particle's force is summed over its own (full) neighbour list in list order, and
//! observables are reduced in fixed chunks of particles, so the result is bit-identical for
//! any number of threads.

use super::geometry::LeesEdwards;
use super::neighbor::NeighborList;
use rayon::prelude::*;
use serde::Serialize;

/// Particles per parallel work item; observables are summed per chunk, then over chunks in
/// order. Fixed, never derived from the thread count.
pub const CHUNK: usize = 256;

/// Borrowed positions (box frame), radii and ids of the particles a force is computed for.
#[derive(Clone, Copy)]
pub struct Particles<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub radius: &'a [f64],
    pub id: &'a [u32],
    /// Low parts of the positions (x + lo_x is the position); empty for plain positions.
    pub lo_x: &'a [f64],
    pub lo_y: &'a [f64],
}

impl Particles<'_> {
    /// Whether the positions carry low parts (then separations are taken exactly).
    pub fn fine(&self) -> bool {
        !self.lo_x.is_empty()
    }

    /// Minimum-image separation r_i - r_j, from the low parts too where there are some.
    #[inline(always)]
    pub fn separation(&self, g: &LeesEdwards, i: usize, j: usize) -> (f64, f64) {
        if self.fine() {
            g.separation_fine(
                self.x[i],
                self.y[i],
                self.lo_x[i],
                self.lo_y[i],
                self.x[j],
                self.y[j],
                self.lo_x[j],
                self.lo_y[j],
            )
        } else {
            g.separation(self.x[i], self.y[i], self.x[j], self.y[j])
        }
    }
}

/// Observables of one configuration, as the spec defines them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Observables {
    /// Total elastic energy E = sum over pairs of V.
    pub energy: f64,
    /// p = (1 / 2L^2) sum_{i<j} r_ij . f_ij.
    pub pressure: f64,
    /// sigma = -(1 / L^2) sum_{i<j} f_ij,x y_ij; positive in steady shear with gdot > 0.
    pub shear_stress: f64,
}

/// Per-chunk sums over the full list (each pair counted twice). Combine the chunks' sums
/// with [`Sums::plus`] in chunk order, then [`Sums::observables`].
#[derive(Clone, Copy, Default)]
pub struct Sums {
    energy: f64,
    virial: f64,
    stress_xy: f64,
    /// Touching pairs (each counted from both sides).
    contacts: f64,
}

impl Sums {
    pub fn plus(self, o: Sums) -> Sums {
        Sums {
            energy: self.energy + o.energy,
            virial: self.virial + o.virial,
            stress_xy: self.stress_xy + o.stress_xy,
            contacts: self.contacts + o.contacts,
        }
    }

    /// The number of touching pairs N_c (overlap > 0).
    pub fn contacts(self) -> f64 {
        0.5 * self.contacts
    }

    /// The energy E, from the sums over all particles.
    pub fn energy(self) -> f64 {
        0.5 * self.energy
    }

    /// E, p and sigma from the sums over all particles, in a box of side `l`.
    pub fn observables(self, l: f64) -> Observables {
        let area = l * l;
        // The full list counts every pair twice.
        Observables {
            energy: 0.5 * self.energy,
            pressure: 0.5 * self.virial / (2.0 * area),
            shear_stress: -0.5 * self.stress_xy / area,
        }
    }
}

/// One particle's sums over its list: force, and (for observables) energy, virial
/// sum r.f and sum f_x y.
#[derive(Clone, Copy, Default)]
struct ParticleSums {
    fx: f64,
    fy: f64,
    energy: f64,
    virial: f64,
    stress_xy: f64,
    contacts: f64,
    /// Some listed pair has r = 0 exactly.
    coincident: bool,
}

/// Particle i's sums, over its list in list order: the reference loop, used where SSE2 is
/// absent and for a chunk's odd last particle; [`particle_pair_sse2`] does the same
/// operations for two particles at a time.
///
/// Each pair term is branch-free: a listed pair that does not touch has overlap 0 and
/// adds exactly 0 (a data-dependent branch here mispredicts and stalls the sqrt/div
/// pipeline); r = 0 adds its energy but no force (see [`coincident_force`]).
///
/// With FINE the positions have low parts and the separation is taken from them too
/// (see [`LeesEdwards::separation_fine`]).
#[inline(always)]
fn particle_scalar<const OBS: bool, const WRAP: bool, const FINE: bool>(
    g: &LeesEdwards,
    p: &Particles,
    i: usize,
    nbrs: &[u32],
) -> ParticleSums {
    let (xi, yi, ri) = (p.x[i], p.y[i], p.radius[i]);
    let (lxi, lyi) = if FINE { (p.lo_x[i], p.lo_y[i]) } else { (0.0, 0.0) };
    let mut acc = ParticleSums::default();
    for &j in nbrs {
        let j = j as usize;
        debug_assert!(j < p.x.len());
        // SAFETY: `check_sizes` ensured the list was built for arrays of this length, and a
        // list holds only slot indices below that length.
        let (xj, yj, rj) = unsafe { (*p.x.get_unchecked(j), *p.y.get_unchecked(j), *p.radius.get_unchecked(j)) };
        let (dx, dy) = if FINE {
            // SAFETY: as above; `check_sizes` also covers the low parts when FINE.
            let (lxj, lyj) = unsafe { (*p.lo_x.get_unchecked(j), *p.lo_y.get_unchecked(j)) };
            if WRAP {
                g.separation_fine(xi, yi, lxi, lyi, xj, yj, lxj, lyj)
            } else {
                ((xi - xj) + (lxi - lxj), (yi - yj) + (lyi - lyj))
            }
        } else if WRAP {
            g.separation(xi, yi, xj, yj)
        } else {
            (xi - xj, yi - yj)
        };
        let d = ri + rj;
        let r2 = dx * dx + dy * dy;
        let r = r2.sqrt();
        let gap = d - r;
        let overlap = if gap > 0.0 { gap } else { 0.0 };
        let r_safe = if r2 > 0.0 { r } else { 1.0 };
        acc.coincident |= r2 == 0.0;
        // |f| / r = delta / (d r) with delta = 1 - r/d: one division per pair.
        let coef = overlap / (r_safe * (d * d));
        acc.fx += coef * dx;
        acc.fy += coef * dy;
        if OBS {
            let delta = overlap / d;
            acc.energy += 0.5 * (delta * delta);
            acc.virial += coef * r2;
            acc.stress_xy += coef * (dx * dy);
            acc.contacts += if overlap > 0.0 { 1.0 } else { 0.0 };
        }
    }
    acc
}

/// Particles a (lane 0) and b (lane 1) with SSE2 (part of every x86_64), each walking its
/// own list in lockstep; the lane whose list is done is masked to exact zeros, which
/// leave its sums unchanged. Per lane these are the operations of [`particle_scalar`] in
/// the same order, hence the same bits.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn particle_pair_sse2<const OBS: bool, const WRAP: bool, const FINE: bool>(
    g: &LeesEdwards,
    p: &Particles,
    a: usize,
    b: usize,
    na: &[u32],
    nb: &[u32],
) -> [ParticleSums; 2] {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is always present on x86_64; loads are within bounds (`check_sizes`;
    // a finished lane loads its own particle), and stores go to local arrays.
    unsafe {
        let load2 = |v: &[f64], ja: usize, jb: usize| {
            debug_assert!(ja < v.len() && jb < v.len());
            _mm_set_pd(*v.get_unchecked(jb), *v.get_unchecked(ja))
        };
        let xi = load2(p.x, a, b);
        let yi = load2(p.y, a, b);
        let ri = load2(p.radius, a, b);
        let (lxi, lyi) = if FINE {
            (load2(p.lo_x, a, b), load2(p.lo_y, a, b))
        } else {
            (_mm_setzero_pd(), _mm_setzero_pd())
        };
        // a - b and its rounding error, as geometry::two_diff.
        let two_diff = |a: __m128d, b: __m128d| {
            let s = _mm_sub_pd(a, b);
            let bb = _mm_sub_pd(s, a);
            (s, _mm_sub_pd(_mm_sub_pd(a, _mm_sub_pd(s, bb)), _mm_add_pd(b, bb)))
        };
        let (l, inv_l, shift) = (_mm_set1_pd(g.l), _mm_set1_pd(g.inv_l), _mm_set1_pd(g.row_shift));
        let magic = _mm_set1_pd(super::geometry::ROUND_MAGIC);
        let (zero, one, half) = (_mm_setzero_pd(), _mm_set1_pd(1.0), _mm_set1_pd(0.5));
        let all = _mm_castsi128_pd(_mm_set1_epi64x(-1));
        let (mut fx, mut fy) = (zero, zero);
        let (mut en, mut vir, mut sxy, mut touching) = (zero, zero, zero, zero);
        let mut coincident = zero;
        let mut add = |ja: usize, jb: usize, mask: __m128d| {
            let (xj, yj, rj) = (load2(p.x, ja, jb), load2(p.y, ja, jb), load2(p.radius, ja, jb));
            let (dx, dy) = if FINE {
                let dlx = _mm_sub_pd(lxi, load2(p.lo_x, ja, jb));
                let dly = _mm_sub_pd(lyi, load2(p.lo_y, ja, jb));
                if WRAP {
                    // As LeesEdwards::separation_fine.
                    let (sy, ey) = two_diff(yi, yj);
                    let rows = _mm_sub_pd(_mm_add_pd(_mm_mul_pd(sy, inv_l), magic), magic);
                    let dy = _mm_add_pd(_mm_sub_pd(sy, _mm_mul_pd(rows, l)), _mm_add_pd(ey, dly));
                    let (sx, ex) = two_diff(xi, xj);
                    let (tx, et) = two_diff(sx, _mm_mul_pd(rows, shift));
                    let cols = _mm_sub_pd(_mm_add_pd(_mm_mul_pd(tx, inv_l), magic), magic);
                    let dx = _mm_add_pd(_mm_sub_pd(tx, _mm_mul_pd(cols, l)), _mm_add_pd(_mm_add_pd(ex, et), dlx));
                    (dx, dy)
                } else {
                    (_mm_add_pd(_mm_sub_pd(xi, xj), dlx), _mm_add_pd(_mm_sub_pd(yi, yj), dly))
                }
            } else if WRAP {
                // Lees-Edwards minimum image, as LeesEdwards::separation.
                let dy0 = _mm_sub_pd(yi, yj);
                let rows = _mm_sub_pd(_mm_add_pd(_mm_mul_pd(dy0, inv_l), magic), magic);
                let dy = _mm_sub_pd(dy0, _mm_mul_pd(rows, l));
                let dx0 = _mm_sub_pd(_mm_sub_pd(xi, xj), _mm_mul_pd(rows, shift));
                let cols = _mm_sub_pd(_mm_add_pd(_mm_mul_pd(dx0, inv_l), magic), magic);
                (_mm_sub_pd(dx0, _mm_mul_pd(cols, l)), dy)
            } else {
                (_mm_sub_pd(xi, xj), _mm_sub_pd(yi, yj))
            };
            let d = _mm_add_pd(ri, rj);
            let r2 = _mm_add_pd(_mm_mul_pd(dx, dx), _mm_mul_pd(dy, dy));
            let r = _mm_sqrt_pd(r2);
            let gap = _mm_sub_pd(d, r);
            let overlap = _mm_and_pd(_mm_and_pd(gap, _mm_cmpgt_pd(gap, zero)), mask);
            let positive = _mm_cmpgt_pd(r2, zero);
            let r_safe = _mm_or_pd(_mm_and_pd(positive, r), _mm_andnot_pd(positive, one));
            coincident = _mm_or_pd(coincident, _mm_and_pd(_mm_cmpeq_pd(r2, zero), mask));
            let coef = _mm_div_pd(overlap, _mm_mul_pd(r_safe, _mm_mul_pd(d, d)));
            fx = _mm_add_pd(fx, _mm_mul_pd(coef, dx));
            fy = _mm_add_pd(fy, _mm_mul_pd(coef, dy));
            if OBS {
                let delta = _mm_div_pd(overlap, d);
                en = _mm_add_pd(en, _mm_mul_pd(half, _mm_mul_pd(delta, delta)));
                vir = _mm_add_pd(vir, _mm_mul_pd(coef, r2));
                sxy = _mm_add_pd(sxy, _mm_mul_pd(coef, _mm_mul_pd(dx, dy)));
                touching = _mm_add_pd(touching, _mm_and_pd(_mm_cmpgt_pd(overlap, zero), one));
            }
        };
        // Both lists in lockstep, then the rest of the longer one with the other lane off.
        let common = na.len().min(nb.len());
        for k in 0..common {
            add(na[k] as usize, nb[k] as usize, all);
        }
        let lane_a = _mm_castsi128_pd(_mm_set_epi64x(0, -1));
        for &j in &na[common..] {
            add(j as usize, b, lane_a);
        }
        let lane_b = _mm_castsi128_pd(_mm_set_epi64x(-1, 0));
        for &j in &nb[common..] {
            add(a, j as usize, lane_b);
        }
        let lanes = |v: __m128d| {
            let mut out = [0.0; 2];
            _mm_storeu_pd(out.as_mut_ptr(), v);
            out
        };
        let (fx, fy, en, vir, sxy) = (lanes(fx), lanes(fy), lanes(en), lanes(vir), lanes(sxy));
        let touching = lanes(touching);
        let hit = _mm_movemask_pd(coincident);
        [0, 1].map(|k| ParticleSums {
            fx: fx[k],
            fy: fy[k],
            energy: en[k],
            virial: vir[k],
            stress_xy: sxy[k],
            contacts: touching[k],
            coincident: hit & (1 << k) != 0,
        })
    }
}

/// Force and (with OBS) sums of particle i from its accumulated pair sums.
#[inline(always)]
fn finish<const OBS: bool>(
    i: usize,
    g: &LeesEdwards,
    p: &Particles,
    nl: &NeighborList,
    acc: ParticleSums,
) -> (f64, f64, Sums) {
    let mut fx = acc.fx;
    if acc.coincident {
        fx += coincident_force(i, g, p, nl.neighbors(i));
    }
    let s = if OBS {
        Sums {
            energy: acc.energy,
            virial: acc.virial,
            stress_xy: acc.stress_xy,
            contacts: acc.contacts,
        }
    } else {
        Sums::default()
    };
    (fx, acc.fy, s)
}

/// Particle i alone, through the reference loop. Without images the minimum-image
/// arithmetic subtracts exact zeros: skipping it gives the same bits, faster.
#[inline(always)]
fn one_particle<const OBS: bool, const FINE: bool>(
    i: usize,
    g: &LeesEdwards,
    p: &Particles,
    nl: &NeighborList,
) -> (f64, f64, Sums) {
    let acc = if nl.is_interior(i) {
        particle_scalar::<OBS, false, FINE>(g, p, i, nl.neighbors(i))
    } else {
        particle_scalar::<OBS, true, FINE>(g, p, i, nl.neighbors(i))
    };
    finish::<OBS>(i, g, p, nl, acc)
}

/// Coincident centres have no direction: push the lower id along +x, the other along -x
/// with the full-overlap force 1/d (antisymmetric, deterministic, finite). Rarely called.
#[cold]
fn coincident_force(i: usize, g: &LeesEdwards, p: &Particles, nbrs: &[u32]) -> f64 {
    let mut fx = 0.0;
    for &j in nbrs {
        let j = j as usize;
        let (dx, dy) = p.separation(g, i, j);
        if dx * dx + dy * dy == 0.0 {
            let f = 1.0 / (p.radius[i] + p.radius[j]);
            fx += if p.id[i] < p.id[j] { f } else { -f };
        }
    }
    fx
}

/// The list must index exactly these particles (this is what makes the unchecked loads in
/// the force loop sound).
fn check_sizes(p: &Particles, nl: &NeighborList) {
    let n = p.x.len();
    let low = !p.fine() || (p.lo_x.len() == n && p.lo_y.len() == n);
    assert!(
        p.y.len() == n && p.radius.len() == n && p.id.len() == n && nl.particles() == n && low,
        "force arrays and neighbour list disagree in length"
    );
}

/// Forces on the particles of chunk `c` (slots c*CHUNK ..), into `fx`, `fy` (one entry
/// per particle of the chunk), and with OBS the chunk's sums for the observables.
/// Callers fuse their per-particle updates after it, chunk by chunk, while the forces are
/// still in cache.
pub fn chunk_forces<const OBS: bool>(
    c: usize,
    g: &LeesEdwards,
    p: &Particles,
    nl: &NeighborList,
    fx: &mut [f64],
    fy: &mut [f64],
) -> Sums {
    // Chosen once per chunk: the plain loop is the shear's hot loop.
    if p.fine() {
        chunk_forces_as::<OBS, true>(c, g, p, nl, fx, fy)
    } else {
        chunk_forces_as::<OBS, false>(c, g, p, nl, fx, fy)
    }
}

#[inline(always)]
fn chunk_forces_as<const OBS: bool, const FINE: bool>(
    c: usize,
    g: &LeesEdwards,
    p: &Particles,
    nl: &NeighborList,
    fx: &mut [f64],
    fy: &mut [f64],
) -> Sums {
    check_sizes(p, nl);
    assert!(
        fx.len() == fy.len() && c * CHUNK + fx.len() <= p.x.len(),
        "chunk {c} out of range"
    );
    let (base, len) = (c * CHUNK, fx.len());
    let mut sums = Sums::default();
    let mut put = |k: usize, (ax, ay, s): (f64, f64, Sums)| {
        fx[k] = ax;
        fy[k] = ay;
        if OBS {
            sums = sums.plus(s);
        }
    };
    let mut k = 0;
    #[cfg(target_arch = "x86_64")]
    while k + 1 < len {
        let (a, b) = (base + k, base + k + 1);
        let (na, nb) = (nl.neighbors(a), nl.neighbors(b));
        let [sa, sb] = if nl.is_interior(a) && nl.is_interior(b) {
            particle_pair_sse2::<OBS, false, FINE>(g, p, a, b, na, nb)
        } else {
            particle_pair_sse2::<OBS, true, FINE>(g, p, a, b, na, nb)
        };
        put(k, finish::<OBS>(a, g, p, nl, sa));
        put(k + 1, finish::<OBS>(b, g, p, nl, sb));
        k += 2;
    }
    while k < len {
        put(k, one_particle::<OBS, FINE>(base + k, g, p, nl));
        k += 1;
    }
    sums
}

/// Forces and the observables E, p, sigma of the same configuration.
pub fn forces_and_observables(
    g: &LeesEdwards,
    p: &Particles,
    nl: &NeighborList,
    fx: &mut [f64],
    fy: &mut [f64],
) -> Observables {
    assert!(fx.len() == p.x.len() && fy.len() == p.x.len(), "one force per particle");
    let partial: Vec<Sums> = fx
        .par_chunks_mut(CHUNK)
        .zip(fy.par_chunks_mut(CHUNK))
        .enumerate()
        .map(|(c, (fx, fy))| chunk_forces::<true>(c, g, p, nl, fx, fy))
        .collect();
    partial.into_iter().fold(Sums::default(), Sums::plus).observables(g.l)
}

/// sum_i |f_i|^2, reduced in fixed chunks (the dissipated power of RD, times k_d).
pub fn sum_sq(fx: &[f64], fy: &[f64]) -> f64 {
    let partial: Vec<f64> = fx
        .par_chunks(CHUNK)
        .zip(fy.par_chunks(CHUNK))
        .map(|(a, b)| a.iter().zip(b).map(|(x, y)| x * x + y * y).sum::<f64>())
        .collect();
    partial.into_iter().sum()
}

#[cfg(test)]
mod tests;
