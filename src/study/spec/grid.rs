//! The grid of a pipeline: the product of its lists, and the extra points beyond it.

use super::{Fraction, ParticleCount, Pipeline, PositiveStrain, Rate, SeedCount, show_f64};
use crate::physics::state::validate_n_phi;
use serde::Deserialize;

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    pub n: Vec<ParticleCount>,
    pub phi: Vec<Fraction>,
    pub gdot: Vec<Rate>,
    /// Points beyond the product of the lists (a slow rate at one density, say), each
    /// sheared and relaxed as the grid's own and analysed with them.
    #[serde(default)]
    pub extra: Vec<GridPoint>,
}

/// One (n, phi, gdot) point of `grid.extra`, optionally with fewer (or more) seeds and
/// steady strain than the grid's: a slow rate costs its strain ten times over.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridPoint {
    pub n: ParticleCount,
    pub phi: Fraction,
    pub gdot: Rate,
    /// How many of the pipeline's seeds (then the next unused numbers); default all.
    pub seeds: Option<SeedCount>,
    /// Steady shear per seed; default shear.strain.
    pub strain: Option<PositiveStrain>,
}

impl Grid {
    /// Every (n, phi, gdot) of the study: the product of the lists (n x phi x gdot), then
    /// the extra points in their order.
    pub fn points(&self) -> Vec<(usize, f64, f64)> {
        let mut out = Vec::new();
        for n in &self.n {
            for phi in &self.phi {
                for gdot in &self.gdot {
                    out.push((n.0 as usize, phi.0, gdot.0));
                }
            }
        }
        out.extend(self.extra.iter().map(|e| (e.n.0 as usize, e.phi.0, e.gdot.0)));
        out
    }

    /// The distinct shear rates of every point, in order of first appearance.
    pub fn rates(&self) -> Vec<f64> {
        let mut out: Vec<f64> = Vec::new();
        for (_, _, gdot) in self.points() {
            if !out.iter().any(|r| r.to_bits() == gdot.to_bits()) {
                out.push(gdot);
            }
        }
        out
    }
}

impl Pipeline {
    /// An extra point must be a valid system and not one the lists already give (or another
    /// extra point): it would be computed once and counted twice.
    pub(super) fn check_extra(&self) -> std::result::Result<(), (&'static str, String)> {
        let points = self.grid.points();
        let product = points.len() - self.grid.extra.len();
        for (i, &(n, phi, gdot)) in points.iter().enumerate().skip(product) {
            validate_n_phi(n, phi).map_err(|e| ("grid.extra", e.to_string()))?;
            if let Some(strain) = self.grid.extra[i - product].strain
                && self.snapshots_in(strain.0) == 0
            {
                return Err((
                    "grid.extra",
                    format!(
                        "strain {} at n = {n}, phi = {} is shorter than shear.snapshot_every = {}: there would be no snapshot",
                        show_f64(strain.0),
                        show_f64(phi),
                        show_f64(self.shear.snapshot_every.0)
                    ),
                ));
            }
            if let Some(t) = &self.targets {
                let e = &self.grid.extra[i - product];
                let seeds = e.seeds.map_or(self.seeds.0.len() as u64, |s| s.0);
                let strain = e.strain.map_or(self.shear.strain.0, |s| s.0);
                if seeds > t.max_seeds.0 || strain > t.max_strain.0 {
                    let why = format!(
                        "n = {n}, phi = {}: its seeds and strain must lie within targets.max_seeds and max_strain",
                        show_f64(phi)
                    );
                    return Err(("grid.extra", why));
                }
            }
            let same = |&(m, q, r): &(usize, f64, f64)| {
                m == n && q.to_bits() == phi.to_bits() && r.to_bits() == gdot.to_bits()
            };
            if points[..i].iter().any(same) {
                return Err((
                    "grid.extra",
                    format!(
                        "n = {n}, phi = {}, gdot = {} is already a point of the grid",
                        show_f64(phi),
                        show_f64(gdot)
                    ),
                ));
            }
        }
        Ok(())
    }
}
