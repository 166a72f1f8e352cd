//! A bound on how far the stiffest rate can have risen since the last Lanczos estimate,
//! so that a relaxation's RKC step never has too few stages for a contact that closed
//! in between (the estimate is refreshed only every [`super::RATE_CHECK_TIME`] tau_0).
//!
//! By Weyl's inequality, lambda_max(H) <= lambda_max(H_then) + lambda_max(H - H_then).
//! H is a sum of pair blocks K_ij = V'' n n^T + (V'/r)(1 - n n^T) on (e_i - e_j); the
//! difference holds the blocks of contacts that are new, minus those of contacts that
//! opened, plus the drift of persisting ones. An opened contact removes a block whose
//! normal part is positive (it lowers lambda_max) and whose stress part |V'/r| vanishes
//! as it opens; the persisting blocks drift by the motion since the estimate, which the
//! 2 % margin on the estimate covers in a relaxation (measured: the estimate rose by at
//! most 2.0 % between successive estimates over 899 estimates of an N = 1024,
//! phi = 0.838 relaxation). The new blocks have norm V'' = 1/d^2 (the stress part is
//! smaller for overlaps below half a diameter), so Gershgorin on their Laplacian bounds
//! their sum by 2 max_i sum_{new j} 1/d_ij^2.
//!
//! A pair is counted as new when it is not a contact of the last estimate and its gap is
//! below `reach`, the distance disks may still close within the coming step.
//!
//! A pass over every listed pair costs about four force evaluations (a step of a
//! relaxation has about seven), so each step looks only at a watch list: the pairs that
//! are not contacts of the estimate and have a gap below [`WATCH`] when it is made. Gaps
//! change by at most twice the largest displacement since the list was made (one pass
//! over the positions); it is made anew once the disks may have moved a pair from outside
//! the window to within reach, or the neighbour list was rebuilt (slots reordered).

use crate::physics::force::Particles;
use crate::physics::geometry::LeesEdwards;
use crate::physics::neighbor::NeighborList;
use rayon::prelude::*;

/// The relative margin on a Lanczos estimate, which approaches lambda_max from below
/// (as Heun's check keeps).
pub const ESTIMATE_MARGIN: f64 = 1.02;

/// The gap window of the watch list (small diameters): wide enough that late in a
/// relaxation, where disks move little, one list lasts until the next estimate.
pub const WATCH: f64 = 0.05;

/// The contacts of an estimate and the pairs watched for new contacts.
pub struct Guard {
    contacts: Contacts,
    /// Slot pairs (i < j) out of the estimate's contacts with a gap below [`WATCH`].
    watch: Vec<(u32, u32)>,
    /// The neighbour list's build count when the watch list was made (None before the
    /// first), and the positions (slot order) it was made at.
    made: Option<u64>,
    x: Vec<f64>,
    y: Vec<f64>,
}

impl Guard {
    /// The guard of an estimate made at the state `p`.
    pub fn new(g: &LeesEdwards, p: &Particles, nl: &NeighborList) -> Guard {
        Guard {
            contacts: Contacts::of(g, p, nl),
            watch: Vec::new(),
            made: None,
            x: Vec::new(),
            y: Vec::new(),
        }
    }

    /// [`Contacts::rise_bound`], from the watch list where it is valid.
    pub fn rise_bound(&mut self, g: &LeesEdwards, p: &Particles, nl: &NeighborList, reach: f64) -> f64 {
        let valid = self.made == Some(nl.builds) && 2.0 * self.moved(p) + reach < WATCH;
        if !valid {
            if reach >= WATCH {
                // Moving too fast for a list to last a step (early in a relaxation).
                self.made = None;
                return self.contacts.rise_bound(g, p, nl, reach);
            }
            self.watch = self.contacts.pairs_within(g, p, nl, WATCH);
            self.made = Some(nl.builds);
            (self.x, self.y) = (p.x.to_vec(), p.y.to_vec());
        }
        let mut hits: Vec<(u32, f64)> = Vec::new();
        for &(i, j) in &self.watch {
            let (i, j) = (i as usize, j as usize);
            if within(g, p, i, j, reach) {
                let d = p.radius[i] + p.radius[j];
                hits.push((i as u32, 1.0 / (d * d)));
                hits.push((j as u32, 1.0 / (d * d)));
            }
        }
        hits.sort_by_key(|h| h.0);
        let mut worst: f64 = 0.0;
        for run in hits.chunk_by(|a, b| a.0 == b.0) {
            worst = worst.max(run.iter().map(|h| h.1).sum());
        }
        2.0 * worst
    }

    /// The largest displacement of a disk since the watch list was made.
    fn moved(&self, p: &Particles) -> f64 {
        let sq = (0..p.x.len())
            .into_par_iter()
            .map(|i| (p.x[i] - self.x[i]).powi(2) + (p.y[i] - self.y[i]).powi(2))
            .reduce(|| 0.0, f64::max);
        sq.sqrt()
    }
}

/// The contacts of every disk at the last estimate, by id (CSR over ids, each row
/// sorted), so that reordering the slots between estimates changes nothing.
#[derive(Clone, Debug, Default)]
pub struct Contacts {
    start: Vec<u32>,
    ids: Vec<u32>,
}

impl Contacts {
    /// The contacts of the state `p` over the list `nl`.
    pub fn of(g: &LeesEdwards, p: &Particles, nl: &NeighborList) -> Contacts {
        let n = p.x.len();
        let rows: Vec<Vec<u32>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let mut row: Vec<u32> = nl
                    .neighbors(i)
                    .iter()
                    .map(|&j| j as usize)
                    .filter(|&j| within(g, p, i, j, 0.0))
                    .map(|j| p.id[j])
                    .collect();
                row.sort_unstable();
                row
            })
            .collect();
        // Rows in id order.
        let mut by_id: Vec<&Vec<u32>> = vec![&rows[0]; n];
        for (slot, row) in rows.iter().enumerate() {
            by_id[p.id[slot] as usize] = row;
        }
        let mut start = Vec::with_capacity(n + 1);
        let mut ids = Vec::new();
        start.push(0);
        for row in by_id {
            ids.extend_from_slice(row);
            start.push(ids.len() as u32);
        }
        Contacts { start, ids }
    }

    /// The slot pairs (i < j) that are not contacts here and have a gap below `window`.
    fn pairs_within(&self, g: &LeesEdwards, p: &Particles, nl: &NeighborList, window: f64) -> Vec<(u32, u32)> {
        (0..p.x.len())
            .into_par_iter()
            .flat_map_iter(|i| {
                nl.neighbors(i)
                    .iter()
                    .map(|&j| j as usize)
                    .filter(move |&j| i < j && within(g, p, i, j, window) && !self.has(p.id[i], p.id[j]))
                    .map(move |j| (i as u32, j as u32))
            })
            .collect()
    }

    fn has(&self, a: u32, b: u32) -> bool {
        let row = &self.ids[self.start[a as usize] as usize..self.start[a as usize + 1] as usize];
        row.binary_search(&b).is_ok()
    }

    /// 2 max_i sum over the pairs of i that are not contacts here and have a gap below
    /// `reach` of 1/d^2: how far lambda_max can have risen since these contacts (see the
    /// module's comment). 0 when no such pair exists.
    pub fn rise_bound(&self, g: &LeesEdwards, p: &Particles, nl: &NeighborList, reach: f64) -> f64 {
        let worst = (0..p.x.len())
            .into_par_iter()
            .map(|i| {
                let mut sum = 0.0;
                for &j in nl.neighbors(i) {
                    let j = j as usize;
                    if within(g, p, i, j, reach) && !self.has(p.id[i], p.id[j]) {
                        let d = p.radius[i] + p.radius[j];
                        sum += 1.0 / (d * d);
                    }
                }
                sum
            })
            .reduce(|| 0.0, f64::max);
        2.0 * worst
    }
}

/// Far more than plain and compensated separations can differ (a few ulp of L).
const PLAIN_SLACK: f64 = 1e-9;

/// Whether the gap r_ij - d_ij is below `limit`, by the compensated separation where
/// there are low parts. The plain separation decides first: it differs from the
/// compensated one by the low parts (below 1e-15 L), and most pairs are far from `limit`.
#[inline]
fn within(g: &LeesEdwards, p: &Particles, i: usize, j: usize, limit: f64) -> bool {
    let d = p.radius[i] + p.radius[j];
    let (dx, dy) = g.separation(p.x[i], p.y[i], p.x[j], p.y[j]);
    let near = d + limit + PLAIN_SLACK;
    if dx * dx + dy * dy >= near * near {
        return false;
    }
    let (dx, dy) = p.separation(g, i, j);
    let far = d + limit;
    dx * dx + dy * dy < far * far
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::state::{State, bidisperse_radius};

    fn pair_state(separation: f64) -> State {
        // 16 disks on a grid of spacing 3, then the small disk 2 moved beside the small
        // disk 0 (d = 1).
        let n = 16;
        let (mut x, mut y): (Vec<f64>, Vec<f64>) = (0..n)
            .map(|k| (1.5 + 3.0 * (k % 4) as f64, 1.5 + 3.0 * (k / 4) as f64))
            .unzip();
        (x[2], y[2]) = (x[0] + separation, y[0]);
        let radius = (0..n).map(bidisperse_radius).collect();
        State::new(12.0, 0.0, 0.0, x, y, radius).unwrap()
    }

    fn bound(then: &State, now: &State, reach: f64) -> f64 {
        let nl = |s: &State| {
            let mut nl = NeighborList::new(0.5);
            nl.build(&s.geometry(), &s.x, &s.y, &s.radius, s.gamma_total);
            nl
        };
        let contacts = Contacts::of(&then.geometry(), &then.particles(), &nl(then));
        contacts.rise_bound(&now.geometry(), &now.particles(), &nl(now), reach)
    }

    #[test]
    fn a_closing_contact_raises_the_bound_by_twice_its_stiffness() {
        let (open, closed) = (pair_state(1.01), pair_state(0.99));
        // No contact at either: nothing new.
        assert_eq!(bound(&open, &open, 0.0), 0.0);
        // The pair of small disks (d = 1) closed since: 2 / d^2.
        assert_eq!(bound(&open, &closed, 0.0), 2.0);
        // Already a contact at the estimate: not new.
        assert_eq!(bound(&closed, &closed, 0.0), 0.0);
        // Still open but within reach of the coming step: counted.
        assert_eq!(bound(&open, &open, 0.02), 2.0);
        assert_eq!(bound(&open, &open, 0.005), 0.0);
    }
}
