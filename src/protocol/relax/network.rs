//! The final contact network of a relaxation: its slowest rate (tau_spec) and the early
//! stop's certificate that the network can no longer change.

use super::GAP_RANGE;
use crate::analysis::hessian::{Bond, Network};
use crate::analysis::spectrum::{Contact, lambda_min, slowest_by_component};
use crate::physics::State;
use crate::physics::contacts::{ContactGeometry, contact_geometry};
use crate::protocol::jamming;

fn network_of(contacts: &[ContactGeometry]) -> Vec<Contact> {
    contacts
        .iter()
        .map(|c| Contact {
            i: c.i,
            j: c.j,
            nx: c.nx,
            ny: c.ny,
            d: c.d,
        })
        .collect()
}

/// 1 / lambda_min of the contact network of `state` (eps = k_d = 1).
pub fn spectral_tau(state: &State) -> Option<f64> {
    let (contacts, _) = contact_geometry(state, 0.0);
    let lambda = lambda_min(state.n(), &network_of(&contacts))?;
    (lambda > 0.0).then(|| 1.0 / lambda)
}

/// Whether the slowest modes provably dominate the rest of the relaxation; returns
/// (tau_spec, margin) when they do, the margin being the smallest over the network's
/// connected components of min_c(a v_c) / |r| (the caller demands more than 2).
///
/// Each component relaxes on its own (M is block-diagonal over them). In a component with
/// slowest unit mode v, write its overlaps as delta = a v + r, r in the faster modes.
/// Under the linear dynamics of the fixed network every delta_c(t) keeps the sign of
/// a v_c as long as a v_c > |r| on every contact (r decays faster than v): no contact
/// opens. No contact closes if the smallest gap between non-touching neighbours exceeds
/// twice the distance a particle can still travel, bounded by (|f|_max + sqrt(2 m_max) |r|)
/// / lambda with m_max the largest diagonal entry of M. With the network fixed, tau_spec
/// (and z_1) are final.
pub fn early_stop_margin(state: &State) -> Option<(f64, f64)> {
    let (geometry, gap) = contact_geometry(state, GAP_RANGE);
    let net = network_of(&geometry);
    let modes = slowest_by_component(state.n(), &net)?;
    let lambda = modes.iter().map(|(_, m)| m.lambda).min_by(f64::total_cmp)?;
    if !(lambda > 0.0) {
        return None;
    }
    let mut margin = f64::INFINITY;
    let mut r_total = 0.0f64;
    for (members, mode) in &modes {
        let delta: Vec<f64> = members.iter().map(|&k| geometry[k].overlap).collect();
        let a: f64 = delta.iter().zip(&mode.vector).map(|(d, v)| d * v).sum();
        let r2: f64 = delta.iter().zip(&mode.vector).map(|(d, v)| (d - a * v).powi(2)).sum();
        let min_main = mode.vector.iter().map(|v| a * v).fold(f64::INFINITY, f64::min);
        let r = r2.sqrt();
        margin = margin.min(if r > 0.0 {
            min_main / r
        } else if min_main > 0.0 {
            f64::INFINITY
        } else {
            0.0
        });
        r_total = r_total.max(r);
    }
    let f_max = max_force(state.n(), &geometry);
    let m_max = geometry.iter().map(|c| 2.0 / (c.d * c.d)).fold(0.0, f64::max);
    let travel = (f_max + (m_max).sqrt() * r_total) / lambda;
    (gap > 2.0 * travel).then_some((1.0 / lambda, margin))
}

/// The largest net contact force on a particle, |sum_c (delta_c / d_c) n_c|.
fn max_force(n: usize, contacts: &[ContactGeometry]) -> f64 {
    let bonds: Vec<Bond> = contacts.iter().map(jamming::bond).collect();
    Network::new(n, &bonds)
        .forces()
        .chunks(2)
        .map(|v| (v[0] * v[0] + v[1] * v[1]).sqrt())
        .fold(0.0, f64::max)
}
