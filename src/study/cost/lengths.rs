//! A relaxation's expected length for plans: the nearest N and density of the lengths
//! known (the store's, else the shipped studies' table), scaled to the density as the
//! paper's tau ~ (phi_J - phi)^-beta.

use super::RELAX_TIME_GUESS;
use crate::physics::Model;

/// Where a plan's expected relaxation length came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LengthSource {
    /// The store's finished relaxations of the same N.
    Store,
    /// The store's finished relaxations of another N (the nearest): tau_1 near phi_J
    /// depends on N, so this is rougher.
    StoreOtherN,
    /// [`RELAX_TIME_TABLE`], measured by the shipped studies.
    Table,
    /// [`RELAX_TIME_GUESS`]: nothing known, and near phi_J far too short.
    Flat,
}

impl LengthSource {
    pub const ALL: [LengthSource; 4] = [Self::Store, Self::StoreOtherN, Self::Table, Self::Flat];

    pub fn describe(self) -> String {
        match self {
            Self::Store => "from the store's finished relaxations at this N".into(),
            Self::StoreOtherN => "from the store's at another N".into(),
            Self::Table => "from the lengths the shipped studies measured (RD's for CD)".into(),
            Self::Flat => format!("from the flat guess of {RELAX_TIME_GUESS:.0} tau_0 (a lower bound near phi_J)"),
        }
    }
}

/// Mean relaxation lengths in tau_0 (from the steady state to p = 1e-13, extensions
/// included) that the shipped studies measured on this machine: (model, N, phi, mean
/// time, relaxations). quick.yaml (RD, gdot = 1e-4, RKC), near-jamming.yaml (gdot = 1e-4
/// and 1e-5, Heun) and rkc-relax-near-jamming.yaml at phi = 0.836 (gdot = 1e-5, Heun), 2026-12-24;
/// paper-4096.yaml at N = 4096 (gdot = 1e-6, RKC, relaxations.csv `steps` x dt),
/// 2026-12-25: the length is the dynamics', whichever integrator took it. They span 5e3
/// to 3e6: a flat guess is off by a factor 70 near phi_J.
pub const RELAX_TIME_TABLE: [(Model, usize, f64, f64, usize); 8] = [
    (Model::Rd, 256, 0.81, 5.3e3, 36),
    (Model::Rd, 256, 0.82, 1.14e4, 36),
    (Model::Rd, 256, 0.83, 6.6e4, 36),
    (Model::Rd, 1024, 0.836, 4.1e5, 24),
    (Model::Rd, 1024, 0.838, 7.0e5, 12),
    (Model::Rd, 4096, 0.836, 2.2e5, 15),
    (Model::Rd, 4096, 0.838, 6.9e5, 15),
    (Model::Rd, 4096, 0.840, 2.9e6, 15),
];

/// The paper's exponent and phi_J for scaling a relaxation length between densities,
/// tau ~ (phi_J - phi)^-beta; a factor beyond [1/30, 30] is not trusted to hold.
const SCALING_BETA: f64 = 2.7;
const SCALING_PHI_J: f64 = 0.8433;
const SCALING_CAP: f64 = 30.0;

/// The mean length of `lengths` (N, phi, time) at the N nearest `n` (in ln N) and there
/// the phi nearest `phi`, scaled to `phi`; with whether that N is `n` itself.
pub(super) fn nearest_length(lengths: &[(usize, f64, f64)], n: usize, phi: f64) -> Option<(f64, bool)> {
    let ln_gap = |m: usize| ((m as f64) / (n as f64)).ln().abs();
    let n_gap = lengths.iter().map(|r| ln_gap(r.0)).fold(f64::INFINITY, f64::min);
    let at_n: Vec<&(usize, f64, f64)> = lengths.iter().filter(|r| ln_gap(r.0) == n_gap).collect();
    let phi_gap = at_n.iter().map(|r| (r.1 - phi).abs()).fold(f64::INFINITY, f64::min);
    let nearest: Vec<&&(usize, f64, f64)> = at_n.iter().filter(|r| (r.1 - phi).abs() == phi_gap).collect();
    let from = nearest.first()?.1;
    let mean = nearest.iter().map(|r| r.2).sum::<f64>() / nearest.len() as f64;
    Some((mean * density_factor(from, phi), n_gap == 0.0))
}

/// How much longer a relaxation at `to` is than at `from`: ((phi_J - to) / (phi_J -
/// from))^-beta, within [1/cap, cap]; 1 at or above phi_J, where it does not hold.
fn density_factor(from: f64, to: f64) -> f64 {
    let (a, b) = (SCALING_PHI_J - from, SCALING_PHI_J - to);
    if a <= 0.0 || b <= 0.0 {
        return 1.0;
    }
    (b / a).powf(-SCALING_BETA).clamp(1.0 / SCALING_CAP, SCALING_CAP)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_relaxation_length_comes_from_the_nearest_n_then_phi_scaled_to_its_density() {
        let lengths = [(256, 0.81, 5e3), (256, 0.83, 6e4), (256, 0.83, 8e4), (1024, 0.838, 7e5)];
        // The same N and phi: the mean of the relaxations there.
        assert_eq!(nearest_length(&lengths, 256, 0.83), Some((7e4, true)));
        // Another density of that N: the nearest one's, scaled as (phi_J - phi)^-2.7.
        let (t, same_n) = nearest_length(&lengths, 256, 0.825).unwrap();
        let factor = ((SCALING_PHI_J - 0.825) / (SCALING_PHI_J - 0.83)).powf(-SCALING_BETA);
        assert!(same_n && (t / (7e4 * factor) - 1.0).abs() < 1e-12 && t < 7e4, "{t}");
        // An N with no lengths: the nearest N's (in ln N), said to be another N's.
        assert_eq!(nearest_length(&lengths, 4096, 0.838), Some((7e5, false)));
        assert_eq!(nearest_length(&lengths, 128, 0.81), Some((5e3, false)));
        // At or above phi_J the scaling does not hold: the nearest density's length; and
        // a factor is held within the cap.
        assert_eq!(nearest_length(&lengths, 1024, 0.85), Some((7e5, true)));
        assert_eq!(density_factor(0.70, 0.843), SCALING_CAP);
        assert!(nearest_length(&[], 256, 0.83).is_none());
    }

    #[test]
    fn the_shipped_table_measured_what_the_flat_guess_misses_near_phi_j() {
        // The table's lengths near phi_J are 5-70x the flat guess: the reason for it.
        let near: Vec<f64> = (RELAX_TIME_TABLE.iter())
            .filter(|r| r.2 >= 0.836)
            .map(|r| r.3)
            .collect();
        assert!(
            !near.is_empty() && near.iter().all(|&t| t > 5.0 * RELAX_TIME_GUESS),
            "{near:?}"
        );
        // Sorted by N, then phi, with the lengths growing toward phi_J at each N.
        for w in RELAX_TIME_TABLE.windows(2) {
            assert!((w[0].1, w[0].2) < (w[1].1, w[1].2));
            if w[0].1 == w[1].1 {
                assert!(w[0].3 < w[1].3);
            }
        }
    }
}
