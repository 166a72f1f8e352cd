//! Lees-Edwards geometry of a square periodic box of side L at strain gamma.
//!
//! Positions are stored in the box frame, r = (x + gamma*y, y) in the spec's sheared
//! coordinates (x, y). The images of a particle sit at r + n*(L, 0) + m*(gamma*L, L):
//! crossing the top of the box shifts x by gamma*L. Storing the box frame keeps files
//! bit-exact on a round trip and makes the remap gamma -> gamma - 1 move nothing.

/// Adding and subtracting 1.5 * 2^52 rounds any |v| < 2^51 to the nearest integer (ties to
/// even) in exact IEEE arithmetic, without a libm call: the hot loop relies on it.
pub(crate) const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// Nearest integer of `v` for |v| < 2^51 (ties to even).
#[inline(always)]
pub fn nearest_int(v: f64) -> f64 {
    (v + ROUND_MAGIC) - ROUND_MAGIC
}

/// a + b as (s, e) with s = fl(a + b) and s + e = a + b exactly (Knuth's TwoSum).
///
/// A relaxation near the floor moves disks by about dt |f| ~ 1e-14 per step, less than
/// the spacing of doubles near L (ulp(L) = 7.1e-15 at N = 1024, 5.7e-14 at N = 65536):
/// plain updates x += dx then stall or round, and the overlaps that decide the contact
/// network drift. Carrying the rounding error e (a position's low part) keeps the
/// trajectory's positions as if computed in about 106-bit precision.
#[inline(always)]
pub fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// a - b as (s, e) with s = fl(a - b) and s + e = a - b exactly: [`two_sum`] of a and -b,
/// written without the negation (the SSE2 force loop does the same operations).
#[inline(always)]
pub fn two_diff(a: f64, b: f64) -> (f64, f64) {
    let s = a - b;
    let bb = s - a;
    (s, (a - (s - bb)) - (b + bb))
}

/// The sheared periodic box: side, inverse side and the current strain in [-1/2, 1/2)
/// (transiently a little beyond during a time step).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeesEdwards {
    pub l: f64,
    pub inv_l: f64,
    pub gamma: f64,
    /// x offset of the image one row up, gamma * L.
    pub row_shift: f64,
}

impl LeesEdwards {
    pub fn new(l: f64, gamma: f64) -> Self {
        LeesEdwards {
            l,
            inv_l: 1.0 / l,
            gamma,
            row_shift: gamma * l,
        }
    }

    /// Minimum-image separation r_i - r_j in the box frame: wrap dy to the nearest image
    /// row, shift x by that row's offset gamma*L, then wrap dx.
    #[inline(always)]
    pub fn separation(&self, xi: f64, yi: f64, xj: f64, yj: f64) -> (f64, f64) {
        let dy0 = yi - yj;
        let rows = nearest_int(dy0 * self.inv_l);
        let dy = dy0 - rows * self.l;
        let dx0 = (xi - xj) - rows * self.row_shift;
        let dx = dx0 - nearest_int(dx0 * self.inv_l) * self.l;
        (dx, dy)
    }

    /// Minimum-image separation of two positions given with their low parts (x + lx is
    /// the position): the differences of the high parts and the image shifts are taken
    /// exactly (TwoSum; y - rows L and x - cols L are exact by Sterbenz's lemma, since a
    /// listed pair is far closer than L/2), so the error is about ulp of the separation
    /// (1e-16), not ulp(L), whatever the box size.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn separation_fine(
        &self,
        xi: f64,
        yi: f64,
        lxi: f64,
        lyi: f64,
        xj: f64,
        yj: f64,
        lxj: f64,
        lyj: f64,
    ) -> (f64, f64) {
        let (sy, ey) = two_diff(yi, yj);
        let rows = nearest_int(sy * self.inv_l);
        let dy = (sy - rows * self.l) + (ey + (lyi - lyj));
        let (sx, ex) = two_diff(xi, xj);
        let (tx, et) = two_diff(sx, rows * self.row_shift);
        let cols = nearest_int(tx * self.inv_l);
        let dx = (tx - cols * self.l) + ((ex + et) + (lxi - lxj));
        (dx, dy)
    }

    /// [`LeesEdwards::wrap`] for a position with low parts (lx, ly): the rounding of the
    /// translation goes into the low parts, so the point moves by exactly a lattice
    /// vector (for |rows| <= 2, where rows * gamma L is exact).
    pub fn wrap_fine(&self, x: f64, y: f64, lx: f64, ly: f64) -> (f64, f64, f64, f64) {
        let rows = floor_i64(y * self.inv_l) as f64;
        let (y1, ey) = two_sum(y, -(rows * self.l));
        let (x1, e1) = two_sum(x, -(rows * self.row_shift));
        let cols = floor_i64(x1 * self.inv_l) as f64;
        let (x2, e2) = two_sum(x1, -(cols * self.l));
        let (y, ly) = into_box_fine(y1, ly + ey, self.l);
        let (x, lx) = into_box_fine(x2, lx + (e1 + e2), self.l);
        (x, y, lx, ly)
    }

    /// The same point as (x, y) with y in [0, L) and x in [0, L): a lattice translation.
    pub fn wrap(&self, x: f64, y: f64) -> (f64, f64) {
        let rows = floor_i64(y * self.inv_l) as f64;
        let y = into_box(y - rows * self.l, self.l);
        let x = x - rows * self.row_shift;
        let x = into_box(x - floor_i64(x * self.inv_l) as f64 * self.l, self.l);
        (x, y)
    }

    /// The lattice translate of box-frame x (at height y) inside the cell spanned by
    /// (L, 0) and (gamma L, L), as files and pictures show it: x - gamma y in [0, L).
    pub fn in_cell(&self, x: f64, y: f64) -> f64 {
        x - floor_i64(self.sheared_x(x, y) * self.inv_l) as f64 * self.l
    }

    /// Sheared coordinate x - gamma*y, in which the image lattice is a plain square one;
    /// the cell list works there.
    #[inline(always)]
    pub fn sheared_x(&self, x: f64, y: f64) -> f64 {
        x - self.gamma * y
    }
}

/// Guard against v == L after a floor-based wrap of a value just below 0 (rounding).
fn into_box(v: f64, l: f64) -> f64 {
    if v >= l || v < 0.0 { 0.0 } else { v }
}

/// [`into_box`] for a high part with its low part: a high part rounded onto L (or below
/// 0) becomes 0 and the low part keeps the exact remainder, so the point does not move.
fn into_box_fine(v: f64, lo: f64, l: f64) -> (f64, f64) {
    if v >= l {
        // v - L is exact: v is within rounding of L.
        (0.0, lo + (v - l))
    } else if v < 0.0 {
        (0.0, lo + v)
    } else {
        (v, lo)
    }
}

/// floor(v) as an integer without a libm call (x86_64's baseline has no rounding
/// instruction); exact for |v| < 2^62.
#[inline(always)]
pub fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    t - ((t as f64) > v) as i64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_int_matches_round_away_from_ties() {
        for &v in &[0.0, 0.49, 0.51, -0.49, -0.51, 1.7, -2.3, 12345.6] {
            assert_eq!(nearest_int(v), f64::round(v), "v = {v}");
        }
        assert_eq!(nearest_int(0.5), 0.0);
        assert_eq!(nearest_int(1.5), 2.0);
    }

    #[test]
    fn separation_sees_the_shifted_image_across_the_top() {
        // j just below the top edge, i just above the bottom: the image of j one row down
        // sits at x_j - gamma*L.
        let g = LeesEdwards::new(10.0, 0.3);
        let (dx, dy) = g.separation(5.0, 0.1, 5.0 + 3.0, 9.9);
        assert!((dy - 0.2).abs() < 1e-12);
        assert!((dx - (-3.0 + 3.0)).abs() < 1e-12, "dx = {dx}");
    }

    /// Positions given as high + low parts: the fine separation and wrap are exact where
    /// the plain ones lose ulp(L).
    #[test]
    fn fine_separation_and_wrap_keep_the_low_parts() {
        let l = 151.5;
        let g = LeesEdwards::new(l, 0.3);
        let tiny = 1e-15;
        // i just above the bottom edge, j just below the top: its image one row down is at
        // x_j - gamma L, 0.3 to the right of i.
        let (xi, yi) = (0.2, 0.1);
        let (xj, yj) = g.wrap(0.5 + 0.3 * l, l - 0.2);
        let (dx, dy) = g.separation_fine(xi, yi, tiny, -tiny, xj, yj, -tiny, tiny);
        let (px, py) = g.separation(xi, yi, xj, yj);
        assert!((dy - py).abs() < 1e-13 && (dx - px).abs() < 1e-13);
        // The low parts are resolved to about ulp(0.3), where the plain separation of the
        // high parts alone is off by up to ulp(L) = 2.8e-14.
        let (dx0, dy0) = g.separation_fine(xi, yi, 0.0, 0.0, xj, yj, 0.0, 0.0);
        assert!(((dx - dx0) - 2.0 * tiny).abs() < 1e-16, "dx - dx0 = {:e}", dx - dx0);
        assert!(((dy - dy0) + 2.0 * tiny).abs() < 1e-16, "dy - dy0 = {:e}", dy - dy0);
        // Wrap moves the point by a lattice vector exactly: separation from the original 0.
        for (x, y) in [(-0.3, 5.0), (l + 0.7, -0.01), (3.0, l + 1e-3), (1e-3, -1e-3)] {
            let (wx, wy, lx, ly) = g.wrap_fine(x, y, tiny, tiny);
            assert!((0.0..l).contains(&wx) && (0.0..l).contains(&wy));
            let (sx, sy) = g.separation_fine(wx, wy, lx, ly, x, y, tiny, tiny);
            assert!(
                sx.abs() < 1e-28 && sy.abs() < 1e-28,
                "({x}, {y}): moved by ({sx:e}, {sy:e})"
            );
        }
    }

    #[test]
    fn wrap_is_a_lattice_translation() {
        let g = LeesEdwards::new(10.0, -0.4);
        let (x, y) = g.wrap(23.0, -1.0);
        assert!((0.0..10.0).contains(&x) && (0.0..10.0).contains(&y));
        let (dx, dy) = g.separation(x, y, 23.0, -1.0);
        assert!(dx.abs() < 1e-12 && dy.abs() < 1e-12);
    }
}
