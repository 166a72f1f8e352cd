//! Everything `jampipe measure` reports about one configuration.

use super::contacts::{ContactStats, contact_stats};
use super::force::forces_and_observables;
use super::neighbor::NeighborList;
use super::{Observables, State};
use serde::Serialize;

/// Observables and contact statistics of a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Measurement {
    pub n: usize,
    pub phi: f64,
    #[serde(rename = "box")]
    pub box_side: f64,
    pub strain: f64,
    pub energy: f64,
    pub energy_per_particle: f64,
    pub pressure: f64,
    pub shear_stress: f64,
    pub contacts: usize,
    pub z: f64,
    /// z of the rattler-free core; None (null in JSON) when every disk is a rattler.
    pub z_no_rattlers: Option<f64>,
    pub rattlers: usize,
    /// CD's parts, for a state with velocities: `shear_stress` is then their sum.
    #[serde(flatten)]
    pub cd: Option<CdParts>,
}

/// The elastic and dissipative shear stress, kinetic energy and dissipated power of a
/// CD state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CdParts {
    pub pressure_el: f64,
    pub pressure_dis: f64,
    pub shear_stress_el: f64,
    pub shear_stress_dis: f64,
    pub kinetic_energy: f64,
    pub dissipated_power: f64,
}

/// The measurement of a CD state moving at shear rate `gdot` (disk mass `mass`).
///
/// Errors: invalid gdot or mass.
pub fn measure_cd(state: &State, gdot: f64, mass: f64) -> crate::Result<Measurement> {
    let params = super::cd::CdParams {
        gdot,
        mass,
        stability_check: false,
        ..Default::default()
    };
    let o = super::cd::Cd::new(state.clone(), params)?.observe()?;
    let mut m = measure(state);
    m.shear_stress = o.shear_stress;
    m.pressure = o.pressure;
    m.cd = Some(CdParts {
        pressure_el: o.pressure_el,
        pressure_dis: o.pressure_dis,
        shear_stress_el: o.shear_stress_el,
        shear_stress_dis: o.shear_stress_dis,
        kinetic_energy: o.kinetic_energy,
        dissipated_power: o.dissipated_power,
    });
    Ok(m)
}

/// Forces (per slot) and observables of a state, from a zero-skin neighbour list (exactly
/// the contacts).
pub fn forces_and_observables_of(state: &State) -> (Vec<f64>, Vec<f64>, Observables) {
    let g = state.geometry();
    // The force adds nothing for a listed pair out of contact; with low parts the list of
    // the high parts needs a margin over their rounding.
    let skin = if state.has_low_parts() {
        super::contacts::FINE_SKIN
    } else {
        0.0
    };
    let mut nl = NeighborList::new(skin);
    nl.build(&g, &state.x, &state.y, &state.radius, state.gamma_total);
    let (mut fx, mut fy) = (vec![0.0; state.n()], vec![0.0; state.n()]);
    let p = state.particles();
    let obs = forces_and_observables(&g, &p, &nl, &mut fx, &mut fy);
    (fx, fy, obs)
}

/// Observables of a state.
pub fn observables(state: &State) -> Observables {
    forces_and_observables_of(state).2
}

pub fn measure(state: &State) -> Measurement {
    let obs = observables(state);
    let ContactStats {
        contacts,
        z,
        z_no_rattlers,
        rattlers,
    } = contact_stats(state);
    Measurement {
        n: state.n(),
        phi: state.phi(),
        box_side: state.l,
        strain: state.gamma,
        energy: obs.energy,
        energy_per_particle: obs.energy / state.n() as f64,
        pressure: obs.pressure,
        shear_stress: obs.shear_stress,
        contacts,
        z,
        z_no_rattlers: (rattlers < state.n()).then_some(z_no_rattlers),
        rattlers,
        cd: None,
    }
}
