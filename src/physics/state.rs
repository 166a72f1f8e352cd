//! The state of N disks in a Lees-Edwards box, structure-of-arrays.

use super::force::Particles;
use super::geometry::LeesEdwards;
use super::{RADIUS_LARGE, RADIUS_SMALL};
use crate::{Result, input_err};
use rand_pcg::Pcg64;
use rand_pcg::rand_core::{Rng, SeedableRng};

/// Smallest accepted number of particles.
pub const MIN_PARTICLES: usize = 16;

/// The most disks a state may have, on the command line and in pipelines alike (2^26:
/// about 25 GB of memory for a simulation, past any one node's share here).
pub const MAX_PARTICLES: usize = 1 << 26;

/// Positions are box-frame (see [`LeesEdwards`]); arrays may be permuted for memory
/// locality, and `id[k]` is the original index of the particle stored at slot k, so that
/// files and reports always list particles in id order.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    pub l: f64,
    /// Current strain, kept in [-1/2, 1/2) between steps.
    pub gamma: f64,
    /// Accumulated strain gammadot * t (plus the strain of the starting state).
    pub gamma_total: f64,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub radius: Vec<f64>,
    pub id: Vec<u32>,
    /// Non-affine velocities u = v - gdot y xhat (CD carries them; zero for RD, which is
    /// overdamped). With u an image across the Lees-Edwards boundary moves exactly like
    /// its original, so wrapping a position changes no velocity.
    pub ux: Vec<f64>,
    pub uy: Vec<f64>,
    /// Low parts of the positions (x + lo_x is the position, to about 106 bits), kept by
    /// compensated runs (see `geometry::two_sum`); empty for plain positions, which are
    /// exactly x.
    pub lo_x: Vec<f64>,
    pub lo_y: Vec<f64>,
}

/// Packing fraction -> box side, for the bidisperse 50:50 mixture: phi = (N/2) pi
/// (0.5^2 + 0.7^2) / L^2.
pub fn box_side(n: usize, phi: f64) -> f64 {
    let area = n as f64 / 2.0 * std::f64::consts::PI * (RADIUS_SMALL.powi(2) + RADIUS_LARGE.powi(2));
    (area / phi).sqrt()
}

/// Radius of particle `id` of an N-particle bidisperse system: even ids small, odd large.
/// A pure function of the id, so it is the same for every seed and every rerun.
pub fn bidisperse_radius(id: usize) -> f64 {
    if id.is_multiple_of(2) {
        RADIUS_SMALL
    } else {
        RADIUS_LARGE
    }
}

/// Whether a radius is the small disks' (below the midpoint of the two radii).
pub fn is_small(radius: f64) -> bool {
    radius < 0.5 * (RADIUS_SMALL + RADIUS_LARGE)
}

/// Uniform random number in [0, 1) from the top 53 bits; written out here so that the
/// stream of positions never changes with a library's distribution code.
pub fn uniform(rng: &mut Pcg64) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Checks N and phi, the inputs of every generated state.
pub fn validate_n_phi(n: usize, phi: f64) -> Result<()> {
    if n < MIN_PARTICLES || !n.is_multiple_of(2) {
        return Err(input_err!(
            "n = {n}: the number of particles must be even and at least {MIN_PARTICLES}"
        ));
    }
    if n > MAX_PARTICLES {
        return Err(input_err!(
            "n = {n}: at most 2^26 = {MAX_PARTICLES} particles are supported"
        ));
    }
    if !(phi > 0.0 && phi < 1.0) {
        return Err(input_err!("phi = {phi}: the packing fraction must lie in (0, 1)"));
    }
    Ok(())
}

impl State {
    /// N disks at uniformly random positions (seeded Pcg64), strain 0.
    ///
    /// Errors: N odd or below 16, phi outside (0, 1).
    pub fn random(n: usize, phi: f64, seed: u64) -> Result<State> {
        validate_n_phi(n, phi)?;
        let l = box_side(n, phi);
        let mut rng = Pcg64::seed_from_u64(seed);
        let mut x = Vec::with_capacity(n);
        let mut y = Vec::with_capacity(n);
        for _ in 0..n {
            x.push(uniform(&mut rng) * l);
            y.push(uniform(&mut rng) * l);
        }
        let radius = (0..n).map(bidisperse_radius).collect();
        State::new(l, 0.0, 0.0, x, y, radius)
    }

    /// A state from its parts, checked; the strain is remapped into [-1/2, 1/2) and the
    /// positions are wrapped into the box (neither changes any physical quantity).
    ///
    /// Errors: mismatched lengths, non-finite or non-positive values, fewer than 2
    /// particles, or a box too small for the interaction range (two images of one
    /// particle could both touch another).
    pub fn new(l: f64, gamma: f64, gamma_total: f64, x: Vec<f64>, y: Vec<f64>, radius: Vec<f64>) -> Result<State> {
        let n = x.len();
        if y.len() != n || radius.len() != n {
            return Err(input_err!(
                "state arrays disagree: {} x, {} y, {} radii",
                n,
                y.len(),
                radius.len()
            ));
        }
        if n < 2 {
            return Err(input_err!("n = {n}: a state needs at least 2 particles"));
        }
        if !(l.is_finite() && l > 0.0) {
            return Err(input_err!("box side L = {l}: must be finite and positive"));
        }
        if !gamma.is_finite() || !gamma_total.is_finite() {
            return Err(input_err!(
                "strain = {gamma}, gamma_total = {gamma_total}: must be finite"
            ));
        }
        if let Some(i) = (0..n).find(|&i| !(x[i].is_finite() && y[i].is_finite())) {
            return Err(input_err!("particle {i}: position ({}, {}) is not finite", x[i], y[i]));
        }
        if let Some(i) = (0..n).find(|&i| !(radius[i].is_finite() && radius[i] > 0.0)) {
            return Err(input_err!(
                "particle {i}: radius {} must be finite and positive",
                radius[i]
            ));
        }
        let d_max = 2.0 * radius.iter().cloned().fold(0.0, f64::max);
        if l <= 2.0 * d_max {
            return Err(input_err!(
                "box side L = {l:.4} is too small for the interaction range: it must exceed twice the largest contact distance ({:.4}); use more particles or a lower packing fraction",
                2.0 * d_max
            ));
        }
        let mut state = State {
            l,
            gamma,
            gamma_total,
            x,
            y,
            radius,
            id: (0..n as u32).collect(),
            ux: vec![0.0; n],
            uy: vec![0.0; n],
            lo_x: Vec::new(),
            lo_y: Vec::new(),
        };
        state.remap_strain();
        state.wrap_positions();
        Ok(state)
    }

    pub fn n(&self) -> usize {
        self.x.len()
    }

    /// Packing fraction sum(pi r^2) / L^2, summed in id order so it never depends on the
    /// internal permutation.
    pub fn phi(&self) -> f64 {
        let area: f64 = self
            .by_id()
            .map(|k| std::f64::consts::PI * self.radius[k].powi(2))
            .sum();
        area / (self.l * self.l)
    }

    /// Borrowed positions, radii and ids, as the force loop takes them.
    pub fn particles(&self) -> Particles<'_> {
        Particles {
            x: &self.x,
            y: &self.y,
            radius: &self.radius,
            id: &self.id,
            lo_x: &self.lo_x,
            lo_y: &self.lo_y,
        }
    }

    /// Whether the positions carry low parts.
    pub fn has_low_parts(&self) -> bool {
        !self.lo_x.is_empty()
    }

    /// Starts low parts (all zero) if there are none.
    pub fn keep_low_parts(&mut self) {
        if !self.has_low_parts() {
            self.lo_x = vec![0.0; self.n()];
            self.lo_y = vec![0.0; self.n()];
        }
    }

    /// Rounds the positions to doubles, dropping the low parts (for plain runs).
    pub fn drop_low_parts(&mut self) {
        if self.has_low_parts() {
            for i in 0..self.n() {
                self.x[i] += self.lo_x[i];
                self.y[i] += self.lo_y[i];
            }
            self.lo_x.clear();
            self.lo_y.clear();
            self.wrap_positions();
        }
    }

    /// The same state with low parts of the positions (per slot; empty for none).
    ///
    /// Errors: wrong lengths, or low parts not finite or not below the spacing of doubles
    /// at their positions (a low part is a rounding error, never a displacement).
    pub fn with_low_parts(mut self, lo_x: Vec<f64>, lo_y: Vec<f64>) -> Result<State> {
        if lo_x.is_empty() && lo_y.is_empty() {
            self.lo_x.clear();
            self.lo_y.clear();
            return Ok(self);
        }
        if lo_x.len() != self.n() || lo_y.len() != self.n() {
            return Err(input_err!(
                "{} and {} low parts of positions for {} particles",
                lo_x.len(),
                lo_y.len(),
                self.n()
            ));
        }
        let bound = 4.0 * f64::EPSILON * self.l;
        if let Some(i) = (0..self.n()).find(|&i| !(lo_x[i].abs() <= bound && lo_y[i].abs() <= bound)) {
            return Err(input_err!(
                "particle {i}: low parts ({:e}, {:e}) of its position exceed the rounding of the box side",
                lo_x[i],
                lo_y[i]
            ));
        }
        self.lo_x = lo_x;
        self.lo_y = lo_y;
        Ok(self)
    }

    pub fn geometry(&self) -> LeesEdwards {
        LeesEdwards::new(self.l, self.gamma)
    }

    /// Largest contact distance R_i + R_j of any pair.
    pub fn max_contact_distance(&self) -> f64 {
        2.0 * self.radius.iter().cloned().fold(0.0, f64::max)
    }

    /// Brings the strain back into [-1/2, 1/2) by whole units. In a square box gamma and
    /// gamma + 1 are the same lattice, and in the box frame no position moves.
    pub fn remap_strain(&mut self) {
        let shift = (self.gamma + 0.5).floor();
        if shift != 0.0 {
            self.gamma -= shift;
            // Guard the half-open interval against rounding at the edge.
            if self.gamma >= 0.5 {
                self.gamma -= 1.0;
            }
        }
    }

    /// Wraps every position into the square [0, L)^2 by lattice translations.
    pub fn wrap_positions(&mut self) {
        let g = self.geometry();
        if self.has_low_parts() {
            for i in 0..self.n() {
                (self.x[i], self.y[i], self.lo_x[i], self.lo_y[i]) =
                    g.wrap_fine(self.x[i], self.y[i], self.lo_x[i], self.lo_y[i]);
            }
            return;
        }
        for i in 0..self.n() {
            let (x, y) = g.wrap(self.x[i], self.y[i]);
            self.x[i] = x;
            self.y[i] = y;
        }
    }

    /// Reorders the particle slots: slot k takes what slot `order[k]` held.
    pub fn permute(&mut self, order: &[u32]) {
        permute_vec(&mut self.x, order);
        permute_vec(&mut self.y, order);
        permute_vec(&mut self.radius, order);
        permute_vec(&mut self.id, order);
        permute_vec(&mut self.ux, order);
        permute_vec(&mut self.uy, order);
        if self.has_low_parts() {
            permute_vec(&mut self.lo_x, order);
            permute_vec(&mut self.lo_y, order);
        }
    }

    /// The same state with non-affine velocities (per slot).
    ///
    /// Errors: wrong lengths or non-finite values.
    pub fn with_velocities(mut self, ux: Vec<f64>, uy: Vec<f64>) -> Result<State> {
        if ux.len() != self.n() || uy.len() != self.n() {
            return Err(input_err!(
                "{} and {} velocities for {} particles",
                ux.len(),
                uy.len(),
                self.n()
            ));
        }
        if let Some(i) = (0..self.n()).find(|&i| !(ux[i].is_finite() && uy[i].is_finite())) {
            return Err(input_err!(
                "particle {i}: velocity ({}, {}) is not finite",
                ux[i],
                uy[i]
            ));
        }
        self.ux = ux;
        self.uy = uy;
        Ok(self)
    }

    /// Whether any particle moves (beyond the affine flow).
    pub fn has_velocities(&self) -> bool {
        self.ux.iter().chain(&self.uy).any(|&v| v != 0.0)
    }

    /// Slots in id order: the order in which files and reports list particles.
    pub fn by_id(&self) -> impl Iterator<Item = usize> + '_ {
        let mut slot_of = vec![0u32; self.n()];
        for (k, &id) in self.id.iter().enumerate() {
            slot_of[id as usize] = k as u32;
        }
        slot_of.into_iter().map(|k| k as usize)
    }

    /// A copy with the particles stored in id order (for comparisons and output).
    pub fn in_id_order(&self) -> State {
        let order: Vec<u32> = self.by_id().map(|k| k as u32).collect();
        let mut s = self.clone();
        s.permute(&order);
        s
    }
}

/// out[k] = v[order[k]].
pub fn permute_vec<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
    let permuted: Vec<T> = order.iter().map(|&k| v[k as usize]).collect();
    *v = permuted;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_side_gives_the_requested_phi() {
        let s = State::random(64, 0.83, 1).unwrap();
        assert!((s.phi() - 0.83).abs() < 1e-12);
        assert_eq!(s.radius.iter().filter(|&&r| r == RADIUS_SMALL).count(), 32);
    }

    #[test]
    fn same_seed_same_state_other_seed_other_state() {
        assert_eq!(State::random(32, 0.8, 7).unwrap(), State::random(32, 0.8, 7).unwrap());
        assert_ne!(
            State::random(32, 0.8, 7).unwrap().x,
            State::random(32, 0.8, 8).unwrap().x
        );
    }

    #[test]
    fn bad_n_and_phi_are_input_errors() {
        for (n, phi) in [
            (15, 0.8),
            (17, 0.8),
            (8, 0.8),
            (32, 0.0),
            (32, 1.0),
            (32, f64::NAN),
            (32, -0.1),
        ] {
            let err = State::random(n, phi, 0).unwrap_err();
            assert_eq!(err.exit_code(), 2, "n={n} phi={phi}: {err}");
        }
    }

    #[test]
    fn tiny_box_is_rejected() {
        let err = State::new(2.5, 0.0, 0.0, vec![0.0, 1.0], vec![0.0, 1.0], vec![0.7, 0.7]).unwrap_err();
        assert!(err.to_string().contains("too small"), "{err}");
    }

    #[test]
    fn strain_remaps_into_half_open_interval() {
        for g in [0.5, 1.49, -0.5, -0.51, 3.2, -7.6] {
            let s = State::new(10.0, g, g, vec![1.0, 5.0], vec![1.0, 5.0], vec![0.5, 0.7]).unwrap();
            assert!((-0.5..0.5).contains(&s.gamma), "{g} -> {}", s.gamma);
            assert!(((g - s.gamma) - (g - s.gamma).round()).abs() < 1e-12);
        }
    }
}
