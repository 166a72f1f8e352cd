//! The rattlers of a balanced minimum, settled: the Newton steps of the jamming test move
//! only the rattler-free core, so the rattlers are left where the dynamics had them, some
//! of them now pressed by the core that moved under them. A state written out as "the
//! minimum" must be one for every disk, so that `measure` on it gives the minimum's
//! pressure: the rattlers descend the energy with the core held fixed until they carry
//! no force.

use super::Core;
use crate::physics::State;
use crate::physics::measure::forces_and_observables_of;

/// Descent step in tau_0 (RD's drag is 1): a rattler has at most a few contacts of
/// stiffness 1/d^2 (0.5 to 1), so this step is stable and a lone contact's overlap falls
/// by a tenth to a fifth per step.
const STEP: f64 = 0.2;
/// The descent stops once no rattler feels more than this share of the core's mean
/// contact force (the force balance the jamming test itself asks of the core).
const FORCE_TOL: f64 = super::RESIDUAL_TOL;
/// Steps at most: from an overlap of 1e-2 d_s to round-off at a tenth per step is about
/// 300; a rattler that slides along a wall of its cage may take longer.
const MAX_STEPS: usize = 100_000;

/// What settling did: how many rattlers there were and the largest force one of them was
/// left with, over the core's mean contact force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settled {
    pub rattlers: usize,
    pub steps: usize,
    pub largest_force: f64,
}

/// Moves the rattlers of `state` (the disks outside its rattler-free core) down the energy
/// with the core fixed until none feels more than [`FORCE_TOL`] of the core's mean contact
/// force, or [`MAX_STEPS`] pass. The core's disks do not move, so the core's contacts and
/// its pressure are the minimum's.
pub fn settle_rattlers(state: &mut State) -> Settled {
    let core = Core::of(state);
    let mut in_core = vec![false; state.n()];
    for &i in &core.slots {
        in_core[i] = true;
    }
    let rattlers: Vec<usize> = (0..state.n()).filter(|&i| !in_core[i]).collect();
    let scale = core.network().mean_contact_force();
    let mut steps = 0;
    loop {
        let (fx, fy, _) = forces_and_observables_of(state);
        let largest = rattlers.iter().map(|&i| fx[i].hypot(fy[i])).fold(0.0, f64::max);
        if largest <= FORCE_TOL * scale || steps == MAX_STEPS || rattlers.is_empty() {
            let largest_force = if scale > 0.0 { largest / scale } else { 0.0 };
            return Settled {
                rattlers: rattlers.len(),
                steps,
                largest_force,
            };
        }
        for &i in &rattlers {
            state.x[i] += STEP * fx[i];
            state.y[i] += STEP * fy[i];
        }
        state.wrap_positions();
        steps += 1;
    }
}
