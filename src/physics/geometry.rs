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

    /// The same point as (x, y) with y in [0, L) and x in [0, L): a lattice translation.
    pub fn wrap(&self, x: f64, y: f64) -> (f64, f64) {
        let rows = floor_i64(y * self.inv_l) as f64;
        let y = into_box(y - rows * self.l, self.l);
        let x = x - rows * self.row_shift;
        let x = into_box(x - floor_i64(x * self.inv_l) as f64 * self.l, self.l);
        (x, y)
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

    #[test]
    fn wrap_is_a_lattice_translation() {
        let g = LeesEdwards::new(10.0, -0.4);
        let (x, y) = g.wrap(23.0, -1.0);
        assert!((0.0..10.0).contains(&x) && (0.0..10.0).contains(&y));
        let (dx, dy) = g.separation(x, y, 23.0, -1.0);
        assert!(dx.abs() < 1e-12 && dy.abs() < 1e-12);
    }
}
