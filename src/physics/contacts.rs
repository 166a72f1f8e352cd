//! Contacts of a configuration (pairs with r_ij < R_i + R_j), the contact number, and
//! rattler removal: particles with fewer than D + 1 = 3 contacts are removed, with their
//! contacts, until none is left to remove (the 3-core of the contact graph, which does not
//! depend on the order of removal).

use super::State;
use super::neighbor::NeighborList;
use serde::Serialize;

/// Fewest contacts of a particle that is not a rattler in 2D (D + 1).
pub const MIN_CONTACTS: usize = 3;

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ContactStats {
    /// Number of contacting pairs.
    pub contacts: usize,
    /// z = 2 contacts / N.
    pub z: f64,
    /// z over the particles left after rattler removal (0 when none is left).
    pub z_no_rattlers: f64,
    /// Particles removed as rattlers.
    pub rattlers: usize,
}

/// The contacting pairs (i, j), i < j, as slot indices of the state.
pub fn contact_pairs(state: &State) -> Vec<(u32, u32)> {
    // A list with zero skin holds exactly the pairs with r^2 < d^2, the force's own test.
    // With low parts, the list (built from the high parts) gets a skin far above their
    // rounding, and each pair is tested with its exact separation.
    let skin = if state.has_low_parts() { FINE_SKIN } else { 0.0 };
    let mut nl = NeighborList::new(skin);
    nl.build(&state.geometry(), &state.x, &state.y, &state.radius, state.gamma_total);
    let (g, p) = (state.geometry(), state.particles());
    let touching = move |i: usize, j: usize| {
        let (dx, dy) = p.separation(&g, i, j);
        let d = p.radius[i] + p.radius[j];
        dx * dx + dy * dy < d * d
    };
    let nl = &nl;
    (0..state.n())
        .flat_map(|i| {
            nl.neighbors(i)
                .iter()
                .filter(move |&&j| (j as usize) > i && (skin == 0.0 || touching(i, j as usize)))
                .map(move |&j| (i as u32, j))
        })
        .collect()
}

/// The skin of the candidate list when positions have low parts: far above any rounding
/// of the high parts (ulp(L) < 1e-12 for any box that fits in memory), far below a gap.
pub const FINE_SKIN: f64 = 1e-9;

/// A contact's geometry: slots i and j, the unit vector from j to i, the contact distance
/// d = R_i + R_j and the overlap delta = 1 - r/d (> 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactGeometry {
    pub i: u32,
    pub j: u32,
    pub nx: f64,
    pub ny: f64,
    pub d: f64,
    pub overlap: f64,
}

/// Every contact of a state with its geometry, and the smallest gap r - d between two
/// particles that do not touch but lie within `range` of touching (infinite when none).
pub fn contact_geometry(state: &State, range: f64) -> (Vec<ContactGeometry>, f64) {
    let mut nl = NeighborList::new(range);
    nl.build(&state.geometry(), &state.x, &state.y, &state.radius, state.gamma_total);
    let (g, p) = (state.geometry(), state.particles());
    let mut contacts = Vec::new();
    let mut gap = f64::INFINITY;
    for i in 0..state.n() {
        for &j in nl.neighbors(i).iter().filter(|&&j| (j as usize) > i) {
            let j_ = j as usize;
            let (dx, dy) = p.separation(&g, i, j_);
            let d = state.radius[i] + state.radius[j_];
            let r = (dx * dx + dy * dy).sqrt();
            if r < d && r > 0.0 {
                contacts.push(ContactGeometry {
                    i: i as u32,
                    j,
                    nx: dx / r,
                    ny: dy / r,
                    d,
                    overlap: 1.0 - r / d,
                });
            } else if r >= d {
                gap = gap.min(r - d);
            }
        }
    }
    (contacts, gap)
}

/// Which particles survive rattler removal, and how many contacts remain among them.
pub fn remove_rattlers(n: usize, pairs: &[(u32, u32)]) -> (Vec<bool>, usize) {
    let mut adjacency = vec![Vec::new(); n];
    for &(i, j) in pairs {
        adjacency[i as usize].push(j);
        adjacency[j as usize].push(i);
    }
    let mut degree: Vec<usize> = adjacency.iter().map(Vec::len).collect();
    let mut kept = vec![true; n];
    let mut queue: Vec<usize> = (0..n).filter(|&i| degree[i] < MIN_CONTACTS).collect();
    for &i in &queue {
        kept[i] = false;
    }
    while let Some(i) = queue.pop() {
        for &j in &adjacency[i] {
            let j = j as usize;
            if kept[j] {
                degree[j] -= 1;
                if degree[j] < MIN_CONTACTS {
                    kept[j] = false;
                    queue.push(j);
                }
            }
        }
    }
    let remaining = pairs
        .iter()
        .filter(|&&(i, j)| kept[i as usize] && kept[j as usize])
        .count();
    (kept, remaining)
}

/// Contact number with and without rattlers.
pub fn contact_stats(state: &State) -> ContactStats {
    let pairs = contact_pairs(state);
    let n = state.n();
    let (kept, remaining) = remove_rattlers(n, &pairs);
    let survivors = kept.iter().filter(|&&k| k).count();
    ContactStats {
        contacts: pairs.len(),
        z: 2.0 * pairs.len() as f64 / n as f64,
        z_no_rattlers: if survivors > 0 {
            2.0 * remaining as f64 / survivors as f64
        } else {
            0.0
        },
        rattlers: n - survivors,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rattler_removal_cascades() {
        // A triangle-free chain hanging off a rigid K4: removing the chain's end exposes
        // the next link, until only the K4 (every degree 3) remains.
        let mut pairs = vec![(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
        pairs.extend([(3, 4), (4, 5), (5, 6)]);
        let (kept, remaining) = remove_rattlers(8, &pairs);
        assert_eq!(kept, vec![true, true, true, true, false, false, false, false]);
        assert_eq!(remaining, 6);
    }

    /// A k x k square lattice of small disks with spacing a (so 2 * d_max < L = k a).
    fn square_lattice(k: usize, a: f64) -> State {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for row in 0..k {
            for col in 0..k {
                x.push((col as f64 + 0.5) * a);
                y.push((row as f64 + 0.5) * a);
            }
        }
        State::new(k as f64 * a, 0.0, 0.0, x, y, vec![0.5; k * k]).unwrap()
    }

    #[test]
    fn compressed_square_lattice_has_four_contacts_each() {
        let c = contact_stats(&square_lattice(4, 0.95));
        assert_eq!((c.contacts, c.rattlers), (32, 0));
        assert_eq!((c.z, c.z_no_rattlers), (4.0, 4.0));
    }

    #[test]
    fn separated_disks_are_all_rattlers() {
        let c = contact_stats(&square_lattice(4, 1.05));
        assert_eq!((c.contacts, c.rattlers, c.z, c.z_no_rattlers), (0, 16, 0.0, 0.0));
    }
}
