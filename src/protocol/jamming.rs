//! Whether a relaxation's state is jammed: a mechanically stable minimum of the energy at
//! positive pressure. A clock (the stall time, the projection to the time limit) only says
//! when to look; the verdict comes from the state alone, so it does not depend on when
//! the look is made.
//!
//! A look makes three tests on the rattler-free network (disks with fewer than three
//! contacts removed, iteratively), in order of cost:
//!
//! 1. **Count.** N_c >= 2 N' - 1 contacts among the N' disks: what a frictionless disk
//!    packing in a periodic box needs to hold a positive pressure (d (N' - 1) + 1 in
//!    d = 2). Necessary, not sufficient: a compressed square lattice has N_c = 2 N' and is
//!    a saddle.
//! 2. **Force balance in the same network.** Newton steps H dx = F (conjugate gradients on
//!    the network's Hessian, translations projected out) move the network to force
//!    balance: the rms force per disk falls below [`RESIDUAL_TOL`] of the mean contact
//!    force, or below the force resolution of the separations (ten units in their last
//!    place, as `protocol::relax::roundoff_pressure` says) when that is larger. Then the
//!    contact forces, z_1 and p are fixed to that share. Every step must keep exactly the
//!    contacts it started with: a contact that opens or closes on the way means the
//!    network the dynamics will end in is not this one (an unjamming network on its way
//!    down holds N_c = 2 N' - 1 for a long time, but its force balance lies beyond the
//!    opening of a contact). A search direction of negative curvature ends the test:
//!    the state is near a saddle or a rearrangement is pending.
//! 3. **Stability.** At the balanced state, the lowest eigenvalue of the full Hessian
//!    (stiffness and stress terms) off the two translations, by Lanczos, is positive
//!    beyond round-off ([`crate::analysis::hessian::ZERO_TOL`] of the largest).
//!
//! A state that passes is jammed, and the balanced state (not the dynamics' last one) is
//! what z_1 and p_end are measured on. The RD/CD dynamics is the protocol: the Newton
//! steps are taken only once the state is inside the basin of a stable minimum of its
//! own network, where the gradient flow ends in the same place, slowly (at the rate of
//! the lowest eigenvalue). A state that fails goes on relaxing with the dynamics and is
//! looked at again later.

use crate::analysis::hessian::{Bond, LANCZOS_REL_TOL, Network, Solve, ZERO_TOL};
use crate::physics::State;
use crate::physics::contacts::{ContactGeometry, FINE_SKIN, contact_geometry, remove_rattlers};
use crate::physics::geometry::two_sum;
use serde::{Deserialize, Serialize};

/// Force balance: the rms force per disk of the rattler-free network below this share of
/// its mean contact force.
pub const RESIDUAL_TOL: f64 = 1e-6;
/// Units in the last place of the separations' resolution below which a force is
/// round-off (the same ten units as `protocol::relax::ROUNDOFF_ULPS`).
const RESOLUTION_ULPS: f64 = 10.0;
/// Newton steps of one look.
const NEWTON_MAX: u32 = 12;
/// Each Newton step solves its linear system to this relative residual.
const CG_TOL: f64 = 1e-10;
/// Most conjugate-gradient products per Newton step, per coordinate (a well-conditioned
/// network needs about sqrt(lambda_max / lambda_min) of them).
const CG_PER_COORDINATE: usize = 4;

/// The spacing of doubles at the scale of the separations: ulp(L) for plain positions,
/// ulp(d) with low parts (separations taken from both parts).
pub fn resolution(l: f64, fine: bool) -> f64 {
    let ulp = |v: f64| 2f64.powi(v.log2().floor() as i32 - 52);
    if fine {
        ulp(2.0 * crate::physics::RADIUS_LARGE)
    } else {
        ulp(l)
    }
}

/// What a look found that a relaxation's record keeps.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Minimum {
    /// The lowest eigenvalue of the Hessian off the translations at the balanced state.
    pub hessian_min: f64,
    /// The rms force per disk over the mean contact force, at the look and at balance.
    pub residual_before: f64,
    pub residual: f64,
    pub newton_steps: u32,
    /// The pressure of the rattler-free network at balance: the minimum's pressure, since
    /// at a minimum a rattler (fewer than three contacts) carries no force, even where the
    /// dynamics has not yet pushed it out of contact.
    pub pressure: f64,
}

/// The verdict of one look.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// A stable minimum at positive pressure: the balanced state and how it was found.
    Jammed(Box<State>, Minimum),
    /// Negative curvature (a conjugate-gradient direction, or a Lanczos value below minus
    /// its residual): `curvature` bounds the lowest eigenvalue from above.
    Unstable { curvature: f64 },
    /// Not jammed for the reason given (no rigid core, the network changes on the way to
    /// force balance, no balance reached, an eigenvalue not resolved from zero).
    Not(&'static str),
}

/// A look's verdict and the Hessian-vector products it took (each costs about a force
/// evaluation).
#[derive(Clone, Debug, PartialEq)]
pub struct Look {
    pub verdict: Verdict,
    pub products: u64,
}

/// A contact as a bond of the Hessian's network (same slots).
pub fn bond(c: &ContactGeometry) -> Bond {
    Bond {
        i: c.i,
        j: c.j,
        nx: c.nx,
        ny: c.ny,
        d: c.d,
        overlap: c.overlap,
    }
}

/// The rattler-free network of a state: its slots, and its bonds in dense indices.
#[derive(PartialEq)]
struct Core {
    slots: Vec<usize>,
    bonds: Vec<Bond>,
}

impl Core {
    fn of(state: &State) -> Core {
        let range = if state.has_low_parts() { FINE_SKIN } else { 0.0 };
        let (geometry, _) = contact_geometry(state, range);
        let pairs: Vec<(u32, u32)> = geometry.iter().map(|c| (c.i, c.j)).collect();
        let (kept, _) = remove_rattlers(state.n(), &pairs);
        let mut index = vec![u32::MAX; state.n()];
        let slots: Vec<usize> = (0..state.n()).filter(|&i| kept[i]).collect();
        for (k, &i) in slots.iter().enumerate() {
            index[i] = k as u32;
        }
        let mut bonds: Vec<Bond> = geometry
            .iter()
            .filter(|c| kept[c.i as usize] && kept[c.j as usize])
            .map(|c| Bond {
                i: index[c.i as usize],
                j: index[c.j as usize],
                ..bond(c)
            })
            .collect();
        // In pair order, whatever order the neighbour list found them in.
        bonds.sort_by_key(|b| (b.i, b.j));
        Core { slots, bonds }
    }

    fn same_contacts(&self, other: &Core) -> bool {
        self.slots == other.slots
            && self.bonds.len() == other.bonds.len()
            && self
                .bonds
                .iter()
                .zip(&other.bonds)
                .all(|(a, b)| (a.i, a.j) == (b.i, b.j))
    }

    fn network(&self) -> Network<'_> {
        Network::new(self.slots.len(), &self.bonds)
    }

    /// The virial pressure of the bonds, sum r f / (2 L^2): with r = d (1 - overlap) and
    /// f = overlap / d, r f = (1 - overlap) overlap.
    fn pressure(&self, l: f64) -> f64 {
        let virial: f64 = self.bonds.iter().map(|b| (1.0 - b.overlap) * b.overlap).sum();
        virial / (2.0 * l * l)
    }

    /// The rms force per disk.
    fn residual(&self) -> f64 {
        let f = self.network().forces();
        (f.iter().map(|v| v * v).sum::<f64>() / self.slots.len() as f64).sqrt()
    }
}

/// Whether the rattler-free network of `state` has the contacts to hold a positive
/// pressure (test 1 of the module's header).
pub fn rigid_core(state: &State) -> bool {
    let core = Core::of(state);
    enough_contacts(&core)
}

fn enough_contacts(core: &Core) -> bool {
    core.slots.len() >= 2 && core.bonds.len() + 1 >= 2 * core.slots.len()
}

/// The state moved by `alpha` times the displacement `dx` of the core's disks (with low
/// parts, the update is compensated as the dynamics' is).
fn displaced(state: &State, core: &Core, dx: &[f64], alpha: f64) -> State {
    let mut s = state.clone();
    let fine = s.has_low_parts();
    for (k, &i) in core.slots.iter().enumerate() {
        let (ux, uy) = (alpha * dx[2 * k], alpha * dx[2 * k + 1]);
        if fine {
            (s.x[i], s.lo_x[i]) = two_sum(s.x[i], ux + s.lo_x[i]);
            (s.y[i], s.lo_y[i]) = two_sum(s.y[i], uy + s.lo_y[i]);
        } else {
            s.x[i] += ux;
            s.y[i] += uy;
        }
    }
    s.wrap_positions();
    s
}

/// The jamming test (see the module's header) on `state`.
pub fn look(state: &State) -> Look {
    let mut products = 0u64;
    let verdict = test(state, &mut products);
    Look { verdict, products }
}

/// The verdict's reason when the rattler-free disks have fewer contacts than a rigid
/// network needs (2 per disk, less 1): hypostatic, or no disk left at all. Stored in the
/// relax payloads' `last_look`, so its words are part of their bytes.
pub const NO_RIGID_CORE: &str = "no rigid core";

fn test(state: &State, products: &mut u64) -> Verdict {
    let mut core = Core::of(state);
    if !enough_contacts(&core) {
        return Verdict::Not(NO_RIGID_CORE);
    }
    let mean_force = core.network().mean_contact_force();
    let floor = RESOLUTION_ULPS * resolution(state.l, state.has_low_parts());
    let target = (RESIDUAL_TOL * mean_force).max(floor);
    let mut s = state.clone();
    let mut residual = core.residual();
    let residual_before = residual / mean_force;
    let mut steps = 0;
    while residual > target {
        if steps == NEWTON_MAX {
            return Verdict::Not("no force balance within the Newton steps");
        }
        let net = core.network();
        let dx = match net.solve(&net.forces(), CG_TOL, CG_PER_COORDINATE * 2 * core.slots.len()) {
            Solve::Solved { x, products: p } => {
                *products += p as u64;
                x
            }
            Solve::NegativeCurvature { curvature, products: p } => {
                *products += p as u64;
                return Verdict::Unstable { curvature };
            }
            Solve::NotConverged { products: p } => {
                *products += p as u64;
                return Verdict::Not("the Newton step did not converge");
            }
        };
        let Some((next, next_core, r)) = descend(&s, &core, &dx, residual) else {
            return Verdict::Not("the network changes on the way to force balance");
        };
        (s, core, residual) = (next, next_core, r);
        steps += 1;
    }
    let lowest = core.network().lowest();
    *products += lowest.products as u64;
    if lowest.negative(ZERO_TOL) {
        return Verdict::Unstable {
            curvature: lowest.value,
        };
    }
    if !lowest.positive(LANCZOS_REL_TOL, ZERO_TOL) {
        return Verdict::Not("the Hessian's lowest eigenvalue is not resolved from zero");
    }
    let minimum = Minimum {
        hessian_min: lowest.value,
        residual_before,
        residual: residual / core.network().mean_contact_force(),
        newton_steps: steps,
        pressure: core.pressure(s.l),
    };
    Verdict::Jammed(Box::new(s), minimum)
}

/// A Newton step, halved until the residual falls (at most four times), that keeps the
/// core's contacts: the new state, its core and its residual.
fn descend(state: &State, core: &Core, dx: &[f64], residual: f64) -> Option<(State, Core, f64)> {
    let mut alpha = 1.0;
    for _ in 0..5 {
        let next = displaced(state, core, dx, alpha);
        let next_core = Core::of(&next);
        if !core.same_contacts(&next_core) {
            return None;
        }
        let r = next_core.residual();
        if r < residual {
            return Some((next, next_core, r));
        }
        alpha *= 0.5;
    }
    None
}

mod settle;
pub use settle::{Settled, settle_rattlers};

#[cfg(test)]
mod tests;
