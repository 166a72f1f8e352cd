//! Verlet neighbour lists built from a cell list, valid under shear.
//!
//! The list holds, for every particle, all j with |r_i - r_j| < R_i + R_j + skin (a full
//! list: each pair appears twice). Summing each particle's force over its own list in a
//! fixed order is what makes the force bit-identical for any number of threads.
//!
//! Validity: between builds, a pair's separation changes by u_i - u_j + dgamma * dy, where
//! u is the non-affine displacement (displacement minus dgamma * y) and dgamma the strain
//! accumulated since the build. No unlisted pair can come into contact while
//! 2 max|u| + |dgamma| (d_max + skin) < skin.

use super::geometry::{LeesEdwards, floor_i64};
use rayon::prelude::*;

/// Candidates tested per vectorized block of a build's scan.
const SCAN_BLOCK: usize = 32;

/// Particles per parallel work item of a build.
const BUILD_CHUNK: usize = 1024;

#[derive(Clone, Debug, Default)]
pub struct NeighborList {
    skin: f64,
    d_max: f64,
    /// CSR: the neighbours of i are nbr[start[i]..start[i+1]].
    start: Vec<u32>,
    nbr: Vec<u32>,
    /// interior[i]: no neighbour of i is reached through a periodic image, so the force loop
    /// may skip the minimum-image arithmetic (it would subtract exact zeros).
    interior: Vec<bool>,
    x_ref: Vec<f64>,
    y_ref: Vec<f64>,
    gamma_total_ref: f64,
    /// Number of builds so far.
    pub builds: u64,
}

/// The cell grid of a build: nc x nc cells of side >= the list cutoff, in sheared
/// coordinates (x - gamma*y, y), where the image lattice is square.
struct Cells {
    nc: usize,
    inv_w: f64,
}

impl Cells {
    /// None when the box is too small for a 5 x 3 stencil of distinct cells; then the list
    /// is built by checking all pairs. At most about 4 cells per particle: a dilute box
    /// (or tiny radii) gets wider cells, not a grid that cannot be allocated.
    fn new(l: f64, cutoff: f64, n: usize) -> Option<Cells> {
        let most = 2 * (n as f64).sqrt().ceil() as usize;
        let nc = (l / cutoff).floor().min(most.max(5) as f64) as usize;
        (nc >= 5).then(|| Cells {
            nc,
            inv_w: nc as f64 / l,
        })
    }

    fn coord(&self, v: f64) -> usize {
        floor_i64(v * self.inv_w).rem_euclid(self.nc as i64) as usize
    }

    fn cell_of(&self, g: &LeesEdwards, x: f64, y: f64) -> (usize, usize) {
        (self.coord(g.sheared_x(x, y)), self.coord(y))
    }

    /// Counting sort of the particles by cell (row-major), stable in the slot index.
    /// Returns (start offsets per cell, particles in cell order).
    fn sort(&self, g: &LeesEdwards, x: &[f64], y: &[f64]) -> (Vec<u32>, Vec<u32>) {
        let ncell = self.nc * self.nc;
        let cell: Vec<u32> = (0..x.len())
            .map(|i| {
                let (cx, cy) = self.cell_of(g, x[i], y[i]);
                (cy * self.nc + cx) as u32
            })
            .collect();
        let mut start = vec![0u32; ncell + 1];
        for &c in &cell {
            start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut sorted = vec![0u32; x.len()];
        for (i, &c) in cell.iter().enumerate() {
            sorted[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        (start, sorted)
    }
}

/// Slot order that puts particles of one cell (row-major) next to each other in memory,
/// so that a particle's neighbours are near it in the arrays.
pub fn spatial_order(g: &LeesEdwards, x: &[f64], y: &[f64], cutoff: f64) -> Option<Vec<u32>> {
    Cells::new(g.l, cutoff, x.len()).map(|cells| cells.sort(g, x, y).1)
}

impl NeighborList {
    /// An empty list with the given skin; call [`NeighborList::build`] before use.
    pub fn new(skin: f64) -> Self {
        NeighborList {
            skin,
            ..Default::default()
        }
    }

    /// Changes the skin used by the next build.
    pub fn set_skin(&mut self, skin: f64) {
        self.skin = skin;
    }

    /// Largest pair cutoff: the largest contact distance plus the skin.
    pub fn cutoff(&self) -> f64 {
        self.d_max + self.skin
    }

    pub fn neighbors(&self, i: usize) -> &[u32] {
        &self.nbr[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// Whether particle i reaches all its neighbours without a periodic image.
    #[inline(always)]
    pub fn is_interior(&self, i: usize) -> bool {
        self.interior[i]
    }

    /// Number of particles the list was built for (0 before the first build).
    pub fn particles(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    /// Total entries (twice the number of listed pairs).
    pub fn len(&self) -> usize {
        self.nbr.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nbr.is_empty()
    }

    /// Builds the list for positions (x, y) at strain `g.gamma` (which must lie in
    /// [-1/2, 1/2]) and accumulated strain `gamma_total`.
    pub fn build(&mut self, g: &LeesEdwards, x: &[f64], y: &[f64], radius: &[f64], gamma_total: f64) {
        let n = x.len();
        self.d_max = 2.0 * radius.iter().cloned().fold(0.0, f64::max);
        let skin = self.skin;
        let cells = Cells::new(g.l, self.cutoff(), n);
        let sorted_cells = cells.as_ref().map(|c| c.sort(g, x, y));
        let in_range = |i: usize, j: usize| {
            let (dx, dy) = g.separation(x[i], y[i], x[j], y[j]);
            let rc = radius[i] + radius[j] + skin;
            dx * dx + dy * dy < rc * rc
        };
        // Raw coordinate differences of a listed pair change by less than the skin until the
        // next build (positions are not wrapped in between); below L/4 they stay far from
        // the L/2 where the nearest image would switch.
        let quarter = 0.25 * g.l;
        let may_skip_images = quarter > 2.0 * (self.cutoff() + skin);
        let direct = |i: usize, j: usize| (x[i] - x[j]).abs() < quarter && (y[i] - y[j]).abs() < quarter;
        // After a reorder the slots are in cell order, and a cell's particles are a run.
        let slots_in_cell_order = sorted_cells
            .as_ref()
            .is_some_and(|(_, sorted)| sorted.iter().enumerate().all(|(k, &j)| j as usize == k));
        // Appends the slots j in a..b (j != i) within range of i. Branch-free: the range
        // test vectorizes and the append is a conditional advance, because a branch per
        // candidate (most are out of range) mispredicts and dominated the build.
        let scan = |i: usize, a: usize, b: usize, list: &mut Vec<u32>| {
            let (xi, yi, ri) = (x[i], y[i], radius[i]);
            let mut near = [false; SCAN_BLOCK];
            for block in (a..b).step_by(SCAN_BLOCK) {
                let end = (block + SCAN_BLOCK).min(b);
                for (flag, ((&xj, &yj), &rj)) in near
                    .iter_mut()
                    .zip(x[block..end].iter().zip(&y[block..end]).zip(&radius[block..end]))
                {
                    let (dx, dy) = g.separation(xi, yi, xj, yj);
                    let rc = ri + rj + skin;
                    *flag = dx * dx + dy * dy < rc * rc;
                }
                let base = list.len();
                list.resize(base + (end - block), 0);
                let mut m = base;
                for (k, &flag) in near[..end - block].iter().enumerate() {
                    list[m] = (block + k) as u32;
                    m += (flag && block + k != i) as usize;
                }
                list.truncate(m);
            }
        };
        let chunks: Vec<(Vec<u32>, Vec<u32>, Vec<bool>)> = (0..n.div_ceil(BUILD_CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut counts = Vec::with_capacity(BUILD_CHUNK);
                let mut interior = Vec::with_capacity(BUILD_CHUNK);
                let mut list = Vec::with_capacity(BUILD_CHUNK * 12);
                for i in c * BUILD_CHUNK..((c + 1) * BUILD_CHUNK).min(n) {
                    let before = list.len();
                    match (&cells, &sorted_cells) {
                        (Some(cells), Some((start, _))) if slots_in_cell_order => {
                            // Each stencil row's five cells are one run of slots (two runs
                            // where the columns wrap): scan them straight from the arrays.
                            let (cx, cy) = cells.cell_of(g, x[i], y[i]);
                            let nc = cells.nc;
                            for oy in [nc - 1, 0, 1] {
                                let row = (cy + oy) % nc * nc;
                                let (lo, hi) = ((cx + nc - 2) % nc, (cx + 2) % nc);
                                if lo < hi {
                                    scan(i, start[row + lo] as usize, start[row + hi + 1] as usize, &mut list);
                                } else {
                                    scan(i, start[row + lo] as usize, start[row + nc] as usize, &mut list);
                                    scan(i, start[row] as usize, start[row + hi + 1] as usize, &mut list);
                                }
                            }
                        }
                        (Some(cells), Some((start, sorted))) => {
                            let (cx, cy) = cells.cell_of(g, x[i], y[i]);
                            let nc = cells.nc as i64;
                            // |dy| < cutoff spans one row either way; with |gamma| <= 1/2
                            // the sheared |dx| < 1.5 cutoff spans two columns either way.
                            for oy in -1..=1i64 {
                                let row = (cy as i64 + oy).rem_euclid(nc) as usize * cells.nc;
                                for ox in -2..=2i64 {
                                    let cell = row + (cx as i64 + ox).rem_euclid(nc) as usize;
                                    for &j in &sorted[start[cell] as usize..start[cell + 1] as usize] {
                                        if j as usize != i && in_range(i, j as usize) {
                                            list.push(j);
                                        }
                                    }
                                }
                            }
                        }
                        _ => list.extend((0..n as u32).filter(|&j| j as usize != i && in_range(i, j as usize))),
                    }
                    // Ascending j: a fixed order, and neighbours close in memory come together.
                    list[before..].sort_unstable();
                    counts.push((list.len() - before) as u32);
                    interior.push(may_skip_images && list[before..].iter().all(|&j| direct(i, j as usize)));
                }
                (counts, list, interior)
            })
            .collect();
        self.start.clear();
        self.start.push(0);
        self.nbr.clear();
        self.interior.clear();
        for (counts, list, interior) in chunks {
            self.interior.extend_from_slice(&interior);
            for c in counts {
                let last = *self.start.last().unwrap();
                self.start.push(last + c);
            }
            self.nbr.extend_from_slice(&list);
        }
        self.x_ref.clear();
        self.x_ref.extend_from_slice(x);
        self.y_ref.clear();
        self.y_ref.extend_from_slice(y);
        self.gamma_total_ref = gamma_total;
        self.builds += 1;
    }

    /// Squared non-affine displacement of particle i since the build.
    #[inline(always)]
    pub fn displacement_sq(&self, i: usize, x: f64, y: f64, gamma_total: f64) -> f64 {
        let dgamma = gamma_total - self.gamma_total_ref;
        let ux = (x - self.x_ref[i]) - dgamma * self.y_ref[i];
        let uy = y - self.y_ref[i];
        ux * ux + uy * uy
    }

    /// Whether the list is still complete for positions whose largest squared non-affine
    /// displacement is `max_disp_sq`, at accumulated strain `gamma_total`. A NaN
    /// displacement is never valid.
    pub fn is_valid(&self, max_disp_sq: f64, gamma_total: f64) -> bool {
        if self.start.is_empty() {
            return false;
        }
        let dgamma = (gamma_total - self.gamma_total_ref).abs();
        let budget = self.skin - dgamma * (self.d_max + self.skin);
        budget > 0.0 && 4.0 * max_disp_sq < budget * budget
    }
}

/// Builds `nl` for `state` with `skin`. With `reorder`, first wraps the positions into the
/// box and sorts the particle slots by cell for memory locality (only between steps: a
/// caller's mid-step scratch arrays are aligned with the old order). Returns the new
/// order of the slots when it changed (slot k holds what slot order[k] held).
pub fn rebuild_for(state: &mut super::State, nl: &mut NeighborList, reorder: bool, skin: f64) -> Option<Vec<u32>> {
    let mut order = None;
    if reorder {
        state.wrap_positions();
        order = spatial_order(
            &state.geometry(),
            &state.x,
            &state.y,
            state.max_contact_distance() + skin,
        );
        if let Some(order) = &order {
            state.permute(order);
        }
    }
    nl.set_skin(skin);
    nl.build(&state.geometry(), &state.x, &state.y, &state.radius, state.gamma_total);
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::State;

    /// Every pair within the cutoff, by brute force over all pairs.
    fn brute_force(s: &State, skin: f64) -> Vec<Vec<u32>> {
        let g = s.geometry();
        (0..s.n())
            .map(|i| {
                (0..s.n() as u32)
                    .filter(|&j| {
                        let (dx, dy) = g.separation(s.x[i], s.y[i], s.x[j as usize], s.y[j as usize]);
                        let rc = s.radius[i] + s.radius[j as usize] + skin;
                        j as usize != i && dx * dx + dy * dy < rc * rc
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn cell_build_finds_exactly_the_brute_force_pairs_at_any_strain() {
        for gamma in [-0.5, -0.31, 0.0, 0.27, 0.4999] {
            let mut s = State::random(400, 0.84, 3).unwrap();
            s.gamma = gamma;
            s.wrap_positions();
            let mut nl = NeighborList::new(0.3);
            nl.build(&s.geometry(), &s.x, &s.y, &s.radius, 0.0);
            assert!(
                Cells::new(s.l, nl.cutoff(), s.n()).is_some(),
                "test must exercise the cell path"
            );
            let want = brute_force(&s, 0.3);
            for (i, w) in want.iter().enumerate() {
                assert_eq!(nl.neighbors(i), &w[..], "gamma {gamma}, particle {i}");
            }
        }
    }

    #[test]
    fn cell_ordered_build_finds_exactly_the_brute_force_pairs() {
        // After a reorder the build scans runs of slots straight from the arrays.
        for gamma in [-0.45, 0.0, 0.33] {
            let mut s = State::random(500, 0.85, 4).unwrap();
            s.gamma = gamma;
            s.wrap_positions();
            let order = spatial_order(&s.geometry(), &s.x, &s.y, 1.4 + 0.3).unwrap();
            s.permute(&order);
            let mut nl = NeighborList::new(0.3);
            nl.build(&s.geometry(), &s.x, &s.y, &s.radius, 0.0);
            let want = brute_force(&s, 0.3);
            for (i, w) in want.iter().enumerate() {
                assert_eq!(nl.neighbors(i), &w[..], "gamma {gamma}, particle {i}");
            }
        }
    }

    #[test]
    fn validity_budget_shrinks_with_strain_and_displacement() {
        let s = State::random(64, 0.8, 1).unwrap();
        let mut nl = NeighborList::new(0.3);
        nl.build(&s.geometry(), &s.x, &s.y, &s.radius, 0.0);
        assert!(nl.is_valid(0.0, 0.0));
        assert!(nl.is_valid(0.149f64.powi(2), 0.0));
        assert!(!nl.is_valid(0.151f64.powi(2), 0.0));
        assert!(!nl.is_valid(0.0, 0.3 / 1.7));
        assert!(!nl.is_valid(f64::NAN, 0.0));
    }
}
