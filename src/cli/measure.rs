//! `jampipe measure`: observables and contacts of one configuration file.

use crate::Result;
use crate::io::xyz;
use crate::physics::measure::{measure, measure_cd};
use std::path::PathBuf;

/// Print energy, pressure, shear stress and contact numbers of a configuration.
///
/// Pressure and shear stress are the athermal virial expressions of the spec
/// (p = sum r.f / 2L^2, sigma = -sum f_x y / L^2); energy is the total.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Extended XYZ file (as written by `jampipe simulate --out`).
    file: PathBuf,
    /// Print one JSON object with keys n, phi, box, strain, energy, energy_per_particle,
    /// pressure, shear_stress, contacts, z, z_no_rattlers, rattlers; for a file with
    /// velocities (CD) also pressure_el, pressure_dis, shear_stress_el, shear_stress_dis,
    /// kinetic_energy, dissipated_power (pressure and shear_stress are then the totals).
    #[arg(long)]
    json: bool,
    /// Disk mass for the kinetic energy of a file with velocities (CD).
    #[arg(long, default_value_t = crate::protocol::defaults::MASS.default, allow_hyphen_values = true)]
    mass: f64,
}

pub fn run(args: Args) -> Result<()> {
    let (state, gdot) = xyz::read_with_rate(&args.file)?;
    let text = std::fs::read_to_string(&args.file).unwrap_or_default();
    // A file with velocity columns is a CD state: its dissipative stress needs them (and
    // the shear rate they were written at).
    let m = if xyz::has_velocity_columns(&text) {
        measure_cd(&state, gdot, args.mass)?
    } else {
        measure(&state)
    };
    if args.json {
        println!("{}", serde_json::to_string(&m).expect("a measurement serializes"));
    } else {
        // For people: six decimals (of the mantissa for energies and stresses); --json
        // keeps every bit.
        println!("n                    {}", m.n);
        println!("phi                  {:.6}", m.phi);
        println!("box                  {:.6}", m.box_side);
        println!("strain               {:.6}", m.strain);
        println!("energy               {:.6e}", m.energy);
        println!("energy_per_particle  {:.6e}", m.energy_per_particle);
        println!("pressure             {:.6e}", m.pressure);
        println!("shear_stress         {:.6e}", m.shear_stress);
        println!("contacts             {}", m.contacts);
        println!("z                    {:.6}", m.z);
        println!("z_no_rattlers        {:.6}", m.z_no_rattlers);
        println!("rattlers             {}", m.rattlers);
        if let Some(cd) = m.cd {
            println!("pressure_el          {:.6e}", cd.pressure_el);
            println!("pressure_dis         {:.6e}", cd.pressure_dis);
            println!("shear_stress_el      {:.6e}", cd.shear_stress_el);
            println!("shear_stress_dis     {:.6e}", cd.shear_stress_dis);
            println!("kinetic_energy       {:.6e}", cd.kinetic_energy);
            println!("dissipated_power     {:.6e}", cd.dissipated_power);
        }
    }
    Ok(())
}
