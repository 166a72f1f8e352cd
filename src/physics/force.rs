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
/// with [`Sums::add`] in chunk order, then [`Sums::observables`].
#[derive(Clone, Copy, Default)]
pub struct Sums {
    energy: f64,
    virial: f64,
    stress_xy: f64,
}

impl Sums {
    pub fn add(self, o: Sums) -> Sums {
        Sums {
            energy: self.energy + o.energy,
            virial: self.virial + o.virial,
            stress_xy: self.stress_xy + o.stress_xy,
        }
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

/// Sums of one particle's pair terms: force, and (for observables) energy, virial
/// sum r.f and sum f_x y, each over two lanes (see [`particle_force`]).
#[derive(Clone, Copy, Default)]
struct LaneSums {
    fx: [f64; 2],
    fy: [f64; 2],
    energy: [f64; 2],
    virial: [f64; 2],
    stress_xy: [f64; 2],
    /// Some listed pair has r = 0 exactly.
    coincident: bool,
}

/// Portable version of the pair loop; [`pair_loop_sse2`] computes exactly the same
/// operations two lanes at a time.
///
/// Neighbours go in pairs: entry 2k into lane 0, entry 2k+1 into lane 1; an odd last
/// entry goes into lane 0. Each pair term is branch-free: a listed pair that does not
/// touch has overlap 0 and adds exactly 0 (a data-dependent branch here mispredicts and
/// stalls the sqrt/div pipeline); r = 0 adds its energy but no force (see
/// [`coincident_force`]).
#[inline(always)]
#[allow(dead_code)]
fn pair_loop_scalar<const OBS: bool, const WRAP: bool>(
    g: &LeesEdwards,
    p: &Particles,
    i: usize,
    nbrs: &[u32],
) -> LaneSums {
    let (xi, yi, ri) = (p.x[i], p.y[i], p.radius[i]);
    let mut acc = LaneSums::default();
    for (k, &j) in nbrs.iter().enumerate() {
        let lane = if k + 1 == nbrs.len() && k % 2 == 0 { 0 } else { k % 2 };
        let j = j as usize;
        debug_assert!(j < p.x.len());
        // SAFETY: `check_sizes` ensured the list was built for arrays of this length, and a
        // list holds only slot indices below that length.
        let (xj, yj, rj) = unsafe { (*p.x.get_unchecked(j), *p.y.get_unchecked(j), *p.radius.get_unchecked(j)) };
        let (dx, dy) = if WRAP {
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
        acc.fx[lane] += coef * dx;
        acc.fy[lane] += coef * dy;
        if OBS {
            let delta = overlap / d;
            acc.energy[lane] += 0.5 * (delta * delta);
            acc.virial[lane] += coef * r2;
            acc.stress_xy[lane] += coef * (dx * dy);
        }
    }
    acc
}

/// The pair loop with SSE2 (part of every x86_64): two neighbours per instruction, the
/// same IEEE operations in the same order as [`pair_loop_scalar`], hence the same bits.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn pair_loop_sse2<const OBS: bool, const WRAP: bool>(
    g: &LeesEdwards,
    p: &Particles,
    i: usize,
    nbrs: &[u32],
) -> LaneSums {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is always present on x86_64; loads are within bounds (see
    // `check_sizes`), and stores go to local arrays.
    unsafe {
        let load = |j: u32, lane1: u32| {
            let (a, b) = (j as usize, lane1 as usize);
            debug_assert!(a < p.x.len() && b < p.x.len());
            (
                _mm_set_pd(*p.x.get_unchecked(b), *p.x.get_unchecked(a)),
                _mm_set_pd(*p.y.get_unchecked(b), *p.y.get_unchecked(a)),
                _mm_set_pd(*p.radius.get_unchecked(b), *p.radius.get_unchecked(a)),
            )
        };
        let xi = _mm_set1_pd(p.x[i]);
        let yi = _mm_set1_pd(p.y[i]);
        let ri = _mm_set1_pd(p.radius[i]);
        let (l, inv_l, shift) = (_mm_set1_pd(g.l), _mm_set1_pd(g.inv_l), _mm_set1_pd(g.row_shift));
        let magic = _mm_set1_pd(super::geometry::ROUND_MAGIC);
        let (zero, one, half) = (_mm_setzero_pd(), _mm_set1_pd(1.0), _mm_set1_pd(0.5));
        let (mut fx, mut fy) = (zero, zero);
        let (mut en, mut vir, mut sxy) = (zero, zero, zero);
        let mut coincident = zero;
        let mut add_pairs = |xj: __m128d, yj: __m128d, rj: __m128d, mask: __m128d| {
            let (dx, dy) = if WRAP {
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
            }
        };
        // Full pairs of entries; an odd last entry runs in lane 0 with lane 1 masked off.
        let ones = _mm_castsi128_pd(_mm_set1_epi64x(-1));
        let mut k = 0;
        while k + 1 < nbrs.len() {
            let (xj, yj, rj) = load(nbrs[k], nbrs[k + 1]);
            add_pairs(xj, yj, rj, ones);
            k += 2;
        }
        if k < nbrs.len() {
            let (xj, yj, rj) = load(nbrs[k], nbrs[k]);
            add_pairs(xj, yj, rj, _mm_castsi128_pd(_mm_set_epi64x(0, -1)));
        }
        let lanes = |v: __m128d| {
            let mut a = [0.0; 2];
            _mm_storeu_pd(a.as_mut_ptr(), v);
            a
        };
        LaneSums {
            fx: lanes(fx),
            fy: lanes(fy),
            energy: lanes(en),
            virial: lanes(vir),
            stress_xy: lanes(sxy),
            coincident: _mm_movemask_pd(coincident) != 0,
        }
    }
}

/// Force on particle i from its listed neighbours, and (if OBS) its share of the sums.
#[inline(always)]
fn particle_force<const OBS: bool>(i: usize, g: &LeesEdwards, p: &Particles, nl: &NeighborList) -> (f64, f64, Sums) {
    let nbrs = nl.neighbors(i);
    // Without images the minimum-image arithmetic subtracts exact zeros: skipping it
    // gives the same bits, faster.
    #[cfg(target_arch = "x86_64")]
    let acc = if nl.is_interior(i) {
        pair_loop_sse2::<OBS, false>(g, p, i, nbrs)
    } else {
        pair_loop_sse2::<OBS, true>(g, p, i, nbrs)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let acc = if nl.is_interior(i) {
        pair_loop_scalar::<OBS, false>(g, p, i, nbrs)
    } else {
        pair_loop_scalar::<OBS, true>(g, p, i, nbrs)
    };
    let mut fx = acc.fx[0] + acc.fx[1];
    let fy = acc.fy[0] + acc.fy[1];
    if acc.coincident {
        fx += coincident_force(i, g, p, nbrs);
    }
    let s = if OBS {
        Sums {
            energy: acc.energy[0] + acc.energy[1],
            virial: acc.virial[0] + acc.virial[1],
            stress_xy: acc.stress_xy[0] + acc.stress_xy[1],
        }
    } else {
        Sums::default()
    };
    (fx, fy, s)
}

/// Coincident centres have no direction: push the lower id along +x, the other along -x
/// with the full-overlap force 1/d (antisymmetric, deterministic, finite). Rarely called.
#[cold]
fn coincident_force(i: usize, g: &LeesEdwards, p: &Particles, nbrs: &[u32]) -> f64 {
    let mut fx = 0.0;
    for &j in nbrs {
        let j = j as usize;
        let (dx, dy) = g.separation(p.x[i], p.y[i], p.x[j], p.y[j]);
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
    assert!(
        p.y.len() == n && p.radius.len() == n && p.id.len() == n && nl.particles() == n,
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
    check_sizes(p, nl);
    assert!(
        fx.len() == fy.len() && c * CHUNK + fx.len() <= p.x.len(),
        "chunk {c} out of range"
    );
    let mut sums = Sums::default();
    for (k, (fxi, fyi)) in fx.iter_mut().zip(fy.iter_mut()).enumerate() {
        let i = c * CHUNK + k;
        let (ax, ay, s) = particle_force::<OBS>(i, g, p, nl);
        *fxi = ax;
        *fyi = ay;
        if OBS {
            sums = sums.add(s);
        }
    }
    sums
}

/// Forces alone: what the step loop computes on steps that record nothing.
pub fn forces(g: &LeesEdwards, p: &Particles, nl: &NeighborList, fx: &mut [f64], fy: &mut [f64]) {
    assert!(fx.len() == p.x.len() && fy.len() == p.x.len(), "one force per particle");
    fx.par_chunks_mut(CHUNK)
        .zip(fy.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, (fx, fy))| {
            chunk_forces::<false>(c, g, p, nl, fx, fy);
        });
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
    partial.into_iter().fold(Sums::default(), Sums::add).observables(g.l)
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
mod tests {
    use super::*;
    use crate::physics::State;

    /// The SSE2 loop and the portable loop must agree bit for bit (so results do not
    /// depend on the machine), on dense states with odd and even list lengths.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn sse2_and_portable_pair_loops_agree_bitwise() {
        for (seed, gamma) in [(1, 0.0), (2, 0.37), (3, -0.49)] {
            let mut s = State::random(300, 0.86, seed).unwrap();
            s.gamma = gamma;
            s.x[7] = s.x[8];
            s.y[7] = s.y[8];
            let g = s.geometry();
            let mut nl = NeighborList::new(0.3);
            nl.build(&g, &s.x, &s.y, &s.radius, 0.0);
            let p = s.particles();
            let bits = |a: LaneSums| [a.fx, a.fy, a.energy, a.virial, a.stress_xy].map(|v| v.map(f64::to_bits));
            let (mut odd, mut interior) = (0, 0);
            for i in 0..s.n() {
                let a = pair_loop_scalar::<true, true>(&g, &p, i, nl.neighbors(i));
                let b = pair_loop_sse2::<true, true>(&g, &p, i, nl.neighbors(i));
                assert_eq!(bits(a), bits(b), "particle {i}");
                assert_eq!(a.coincident, b.coincident);
                if nl.is_interior(i) {
                    interior += 1;
                    let c = pair_loop_scalar::<true, false>(&g, &p, i, nl.neighbors(i));
                    let d = pair_loop_sse2::<true, false>(&g, &p, i, nl.neighbors(i));
                    assert_eq!(bits(a), bits(c), "particle {i}: skipping images changed the bits");
                    assert_eq!(bits(a), bits(d), "particle {i}: skipping images changed the bits");
                }
                odd += nl.neighbors(i).len() % 2;
            }
            assert!(odd > 10, "exercise odd list lengths");
            assert!(
                interior > 100 && interior < s.n(),
                "exercise both loops: {interior} interior"
            );
        }
    }
}
