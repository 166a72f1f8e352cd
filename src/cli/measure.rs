//! `jampipe measure`: observables and contacts of one configuration file.

use crate::Result;
use crate::io::xyz;
use crate::physics::measure;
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
    /// pressure, shear_stress, contacts, z, z_no_rattlers, rattlers.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let state = xyz::read(&args.file)?;
    let m = measure(&state);
    if args.json {
        println!("{}", serde_json::to_string(&m).expect("a measurement serializes"));
    } else {
        println!("n                    {}", m.n);
        println!("phi                  {}", m.phi);
        println!("box                  {}", m.box_side);
        println!("strain               {}", m.strain);
        println!("energy               {:e}", m.energy);
        println!("energy_per_particle  {:e}", m.energy_per_particle);
        println!("pressure             {:e}", m.pressure);
        println!("shear_stress         {:e}", m.shear_stress);
        println!("contacts             {}", m.contacts);
        println!("z                    {}", m.z);
        println!("z_no_rattlers        {}", m.z_no_rattlers);
        println!("rattlers             {}", m.rattlers);
    }
    Ok(())
}
