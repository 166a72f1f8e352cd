//! The force loops against each other: SSE2 and portable, with and without images and
//! low parts.

use super::*;
use crate::physics::State;

/// The SSE2 two-particle loop and the portable loop must agree bit for bit (so results
/// do not depend on the machine), with and without the image arithmetic, on dense
/// states whose particles have lists of different lengths.
#[cfg(target_arch = "x86_64")]
#[test]
fn sse2_and_portable_loops_agree_bitwise() {
    let bits = |a: ParticleSums| [a.fx, a.fy, a.energy, a.virial, a.stress_xy].map(f64::to_bits);
    for (seed, gamma) in [(1, 0.0), (2, 0.37), (3, -0.49)] {
        let mut s = State::random(300, 0.86, seed).unwrap();
        s.gamma = gamma;
        s.x[7] = s.x[8];
        s.y[7] = s.y[8];
        let g = s.geometry();
        let mut nl = NeighborList::new(0.3);
        nl.build(&g, &s.x, &s.y, &s.radius, 0.0);
        let p = s.particles();
        let (mut uneven, mut interior, mut coincident) = (0, 0, 0);
        for a in 0..s.n() - 1 {
            let b = a + 1;
            let (na, nb) = (nl.neighbors(a), nl.neighbors(b));
            let [sa, sb] = particle_pair_sse2::<true, true, false>(&g, &p, a, b, na, nb);
            let (ra, rb) = (
                particle_scalar::<true, true, false>(&g, &p, a, na),
                particle_scalar::<true, true, false>(&g, &p, b, nb),
            );
            assert_eq!((bits(sa), sa.coincident), (bits(ra), ra.coincident), "particle {a}");
            assert_eq!((bits(sb), sb.coincident), (bits(rb), rb.coincident), "particle {b}");
            uneven += (na.len() != nb.len()) as usize;
            coincident += sa.coincident as usize;
            if nl.is_interior(a) && nl.is_interior(b) {
                interior += 1;
                let [ta, tb] = particle_pair_sse2::<true, false, false>(&g, &p, a, b, na, nb);
                let ua = particle_scalar::<true, false, false>(&g, &p, a, na);
                assert_eq!(bits(ta), bits(ra), "particle {a}: skipping images changed the bits");
                assert_eq!(bits(tb), bits(rb), "particle {b}: skipping images changed the bits");
                assert_eq!(bits(ua), bits(ra), "particle {a}: skipping images changed the bits");
            }
        }
        assert!(uneven > 100 && coincident > 0, "exercise uneven lists and r = 0");
        assert!(
            interior > 50 && interior < s.n(),
            "exercise both loops: {interior} interior pairs"
        );
    }
}

/// With low parts: the SSE2 and portable loops agree bit for bit, and the low parts
/// move the forces as the displacement they stand for (checked against the plain loop
/// on positions shifted by a low part large enough to be representable there).
#[cfg(target_arch = "x86_64")]
#[test]
fn fine_loops_agree_and_see_the_low_parts() {
    let bits = |a: ParticleSums| [a.fx, a.fy, a.energy, a.virial, a.stress_xy].map(f64::to_bits);
    for (seed, gamma) in [(4, 0.0), (5, 0.41)] {
        let mut s = State::random(300, 0.86, seed).unwrap();
        s.gamma = gamma;
        let ulp = f64::EPSILON * s.l;
        s.lo_x = (0..s.n())
            .map(|i| ((i * 7919) % 13) as f64 / 13.0 * ulp - 0.5 * ulp)
            .collect();
        s.lo_y = (0..s.n())
            .map(|i| ((i * 104729) % 11) as f64 / 11.0 * ulp - 0.5 * ulp)
            .collect();
        let g = s.geometry();
        let mut nl = NeighborList::new(0.3);
        nl.build(&g, &s.x, &s.y, &s.radius, 0.0);
        let p = s.particles();
        let mut wrapped = 0;
        for a in 0..s.n() - 1 {
            let (na, nb) = (nl.neighbors(a), nl.neighbors(a + 1));
            let [sa, _] = particle_pair_sse2::<true, true, true>(&g, &p, a, a + 1, na, nb);
            assert_eq!(
                bits(sa),
                bits(particle_scalar::<true, true, true>(&g, &p, a, na)),
                "particle {a}"
            );
            if nl.is_interior(a) && nl.is_interior(a + 1) {
                let [ta, _] = particle_pair_sse2::<true, false, true>(&g, &p, a, a + 1, na, nb);
                assert_eq!(bits(ta), bits(particle_scalar::<true, false, true>(&g, &p, a, na)));
            } else {
                wrapped += 1;
            }
        }
        assert!(wrapped > 10, "exercise the image arithmetic");
        // Low parts of 1e-6 (far above ulp(L)) against the same shift in the positions.
        let mut shifted = s.clone();
        shifted.lo_x = vec![0.0; s.n()];
        shifted.lo_y = vec![0.0; s.n()];
        let mut big = shifted.clone();
        for i in 0..s.n() {
            big.lo_x[i] = 1e-6 * (i % 3) as f64;
            shifted.x[i] += 1e-6 * (i % 3) as f64;
        }
        let plain = State {
            lo_x: Vec::new(),
            lo_y: Vec::new(),
            ..shifted.clone()
        };
        let (pb, pp) = (big.particles(), plain.particles());
        for i in 0..s.n() {
            let f = particle_scalar::<true, true, true>(&g, &pb, i, nl.neighbors(i));
            let q = particle_scalar::<true, true, false>(&g, &pp, i, nl.neighbors(i));
            assert!(
                (f.fx - q.fx).abs() < 1e-12 && (f.fy - q.fy).abs() < 1e-12,
                "particle {i}"
            );
        }
    }
}
