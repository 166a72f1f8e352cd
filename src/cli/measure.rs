//! `jampipe measure`: observables and contacts of one configuration file.

use crate::Result;
use crate::io::xyz;
use crate::physics::measure::{measure, measure_cd};
use crate::protocol::jamming::{self, Look, Verdict};
use std::path::PathBuf;
use std::time::Instant;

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
    /// Also run the jamming test of `jampipe relax` on the state: Newton steps to force
    /// balance in its rattler-free network, then the lowest eigenvalue of the full Hessian
    /// there by Lanczos; print the verdict, the eigenvalue, the force residual, the
    /// Hessian-vector products it took and its wall time (`stability` in --json).
    #[arg(long)]
    stability: bool,
    /// Threads for --stability (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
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
    let stability = match args.stability {
        true => Some(super::with_threads(args.threads, || {
            stability(&state, m.z_no_rattlers)
        })?),
        false => None,
    };
    if args.json {
        // Flattened, so the measurement's keys keep their order and --stability only adds
        // one key at the end.
        #[derive(serde::Serialize)]
        struct Output<'a, M: serde::Serialize> {
            #[serde(flatten)]
            measurement: &'a M,
            #[serde(skip_serializing_if = "Option::is_none")]
            stability: Option<&'a Stability>,
        }
        let out = Output {
            measurement: &m,
            stability: stability.as_ref(),
        };
        println!("{}", serde_json::to_string(&out).expect("a measurement serializes"));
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
        match m.z_no_rattlers {
            Some(z) => println!("z_no_rattlers        {z:.6}"),
            None => println!("z_no_rattlers        none (every disk is a rattler)"),
        }
        println!("rattlers             {}", m.rattlers);
        if let Some(cd) = m.cd {
            println!("pressure_el          {:.6e}", cd.pressure_el);
            println!("pressure_dis         {:.6e}", cd.pressure_dis);
            println!("shear_stress_el      {:.6e}", cd.shear_stress_el);
            println!("shear_stress_dis     {:.6e}", cd.shear_stress_dis);
            println!("kinetic_energy       {:.6e}", cd.kinetic_energy);
            println!("dissipated_power     {:.6e}", cd.dissipated_power);
        }
        if let Some(s) = &stability {
            print_stability(s);
        }
    }
    Ok(())
}

/// What `--stability` found: the jamming test's verdict and, for a jammed state, its
/// minimum; its cost in Hessian-vector products and seconds.
#[derive(serde::Serialize)]
struct Stability {
    verdict: String,
    /// For a jammed state: what `jampipe relax` reports of its minimum.
    hessian_min: Option<f64>,
    force_residual: Option<f64>,
    force_residual_before: Option<f64>,
    newton_steps: Option<u32>,
    pressure_at_balance: Option<f64>,
    /// For an unstable state: a curvature that bounds the lowest eigenvalue above.
    curvature: Option<f64>,
    hessian_products: u64,
    seconds: f64,
}

fn stability(state: &crate::physics::State, z_core: Option<f64>) -> Stability {
    let start = Instant::now();
    let Look { verdict, products } = jamming::look(state);
    let seconds = start.elapsed().as_secs_f64();
    let (verdict, minimum, curvature) = match verdict {
        Verdict::Jammed(_, min) => ("jammed".to_string(), Some(min), None),
        Verdict::Unstable { curvature } => ("unstable".to_string(), None, Some(curvature)),
        Verdict::Not(why) => (format!("not jammed: {}", reason(why, z_core)), None, None),
    };
    Stability {
        verdict,
        hessian_min: minimum.map(|m| m.hessian_min),
        force_residual: minimum.map(|m| m.residual),
        force_residual_before: minimum.map(|m| m.residual_before),
        newton_steps: minimum.map(|m| m.newton_steps),
        pressure_at_balance: minimum.map(|m| m.pressure),
        curvature,
        hessian_products: products,
        seconds,
    }
}

/// The test's reason in words a reader can check against z_no_rattlers: "no rigid core"
/// with disks left means they are hypostatic (z_1 below 4 - 2/N'), not that none are left.
fn reason(why: &str, z_core: Option<f64>) -> String {
    match (why == jamming::NO_RIGID_CORE, z_core) {
        (true, Some(z)) => format!(
            "hypostatic core (z_no_rattlers = {z:.4}: fewer contacts than the 2 per disk, less 1, of a rigid network)"
        ),
        (true, None) => "no rigid core (every disk is a rattler)".into(),
        (false, _) => why.into(),
    }
}

/// The text form: the JSON object's keys in their declared order, those that apply.
fn print_stability(s: &Stability) {
    let v = serde_json::to_value(s).expect("a stability test serializes");
    let keys = [
        "verdict",
        "hessian_min",
        "force_residual",
        "force_residual_before",
        "newton_steps",
        "pressure_at_balance",
        "curvature",
        "hessian_products",
        "seconds",
    ];
    for key in keys {
        match &v[key] {
            serde_json::Value::Null => {}
            serde_json::Value::String(text) => println!("{:<21}{text}", stability_label(key)),
            value => println!("{:<21}{value}", stability_label(key)),
        }
    }
}

/// The verdict's line is named `stability`, as the object that holds it in --json is.
fn stability_label(key: &str) -> &str {
    if key == "verdict" { "stability" } else { key }
}
