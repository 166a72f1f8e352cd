//! Reference numbers of a small fixed scene, pinned with insta (snapshots/ at the top).
//! A change here is a change of the physics or of its numerics: say so in the commit.

mod common;

use common::sheared_state;
use jampipe::physics::measure;

/// Rounds to `digits` significant digits for a stable, readable snapshot.
fn sig(v: f64, digits: usize) -> String {
    format!("{:.*e}", digits - 1, v)
}

#[test]
fn sheared_rd_scene() {
    // N = 64, phi = 0.85, seed 1: 2000 RD steps at gdot = 1e-3, dt = 0.2 (strain 0.4).
    let m = measure(&sheared_state(64, 0.85, 1e-3, 2000, 1));
    let text = format!(
        "n = {}\nphi = {}\nstrain = {}\nenergy = {}\npressure = {}\nshear_stress = {}\ncontacts = {}\nz = {}\nz_no_rattlers = {}\nrattlers = {}\n",
        m.n,
        sig(m.phi, 10),
        sig(m.strain, 10),
        sig(m.energy, 10),
        sig(m.pressure, 10),
        sig(m.shear_stress, 10),
        m.contacts,
        sig(m.z, 10),
        sig(m.z_no_rattlers.unwrap(), 10),
        m.rattlers
    );
    insta::with_settings!({snapshot_path => "../snapshots", prepend_module_to_snapshot => false}, {
        insta::assert_snapshot!("sheared_rd_scene", text);
    });
}
