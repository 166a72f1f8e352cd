//! `jampipe simulate`: dynamics from a configuration file or a random state.

use super::{Model, with_threads};
use crate::io::xyz;
use crate::physics::rd::{DEFAULT_DT, DEFAULT_SKIN, Rd, RdParams};
use crate::physics::{Observables, State};
use crate::{Error, Result, input_err};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Run sheared (or relaxing, --gdot 0) dynamics and write a trace and the final state.
///
/// Start from --config FILE.xyz, or from uniformly random positions (--n, --phi, --seed).
/// Give the length as --steps or as --strain (which needs --gdot > 0).
#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("length").required(true).args(["steps", "strain"])))]
pub struct Args {
    /// Start from this extended XYZ file (its strain and gamma_total are kept).
    #[arg(long, conflicts_with_all = ["n", "phi"])]
    config: Option<PathBuf>,
    /// Number of particles of a random start (even, >= 16).
    #[arg(long, requires = "phi")]
    n: Option<usize>,
    /// Packing fraction of a random start, in (0, 1).
    #[arg(long, requires = "n", allow_hyphen_values = true)]
    phi: Option<f64>,
    /// Seed of a random start (Pcg64).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Dynamics: rd (drag against the affine flow).
    #[arg(long, value_enum, default_value_t = Model::Rd)]
    model: Model,
    /// Shear rate gammadot in 1/tau_0 (>= 0; 0 relaxes the state).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    gdot: f64,
    /// Time step in tau_0 (Heun). A dt beyond Heun's linear stability limit for the state
    /// (measured at the start and every 5000 steps; about 0.25 to 0.29 on random starts,
    /// 0.4 on sheared dense states) is refused with the limit in the message.
    #[arg(long, default_value_t = DEFAULT_DT, allow_hyphen_values = true)]
    dt: f64,
    /// Number of time steps.
    #[arg(long)]
    steps: Option<u64>,
    /// Strain to run, gammadot * t (instead of --steps).
    #[arg(long, allow_hyphen_values = true)]
    strain: Option<f64>,
    /// Write a CSV trace: step,time,strain,energy,pressure,shear_stress (row 0 is the start).
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Steps between trace rows.
    #[arg(long, default_value_t = 100, requires = "trace")]
    every: u64,
    /// Write the final state as extended XYZ.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Threads for the force computation (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Neighbour-list skin in small diameters (speed only; results are exact either way).
    #[arg(long, default_value_t = DEFAULT_SKIN, allow_hyphen_values = true)]
    skin: f64,
}

/// Number of steps from --steps or --strain.
fn step_count(args: &Args) -> Result<u64> {
    match (args.steps, args.strain) {
        (Some(k), _) => Ok(k),
        (None, Some(g)) => {
            if !(g.is_finite() && g >= 0.0) {
                return Err(input_err!("strain = {g}: must be finite and >= 0"));
            }
            if !(args.gdot > 0.0) {
                return Err(input_err!(
                    "--strain {g} needs a shear rate --gdot > 0 (got {})",
                    args.gdot
                ));
            }
            Ok((g / (args.gdot * args.dt) - 1e-9).ceil().max(0.0) as u64)
        }
        (None, None) => Err(input_err!("give the run length as --steps K or --strain G")),
    }
}

fn initial_state(args: &Args) -> Result<State> {
    match (&args.config, args.n, args.phi) {
        (Some(path), _, _) => xyz::read(path),
        (None, Some(n), Some(phi)) => State::random(n, phi, args.seed),
        _ => Err(input_err!(
            "give a starting state: --config FILE.xyz, or --n N --phi PHI [--seed S]"
        )),
    }
}

fn create(path: &Path) -> Result<std::io::BufWriter<std::fs::File>> {
    std::fs::File::create(path)
        .map(std::io::BufWriter::new)
        .map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })
}

fn trace_row(w: &mut impl Write, step: u64, time: f64, strain: f64, o: &Observables) -> std::io::Result<()> {
    writeln!(
        w,
        "{step},{time},{strain},{:e},{:e},{:e}",
        o.energy, o.pressure, o.shear_stress
    )
}

pub fn run(args: Args) -> Result<()> {
    if args.every == 0 {
        return Err(input_err!("every = 0: the trace interval must be at least 1 step"));
    }
    let steps = step_count(&args)?;
    let state = initial_state(&args)?;
    let params = RdParams {
        gdot: args.gdot,
        dt: args.dt,
        skin: args.skin,
        ..Default::default()
    };
    let model = args.model;
    with_threads(args.threads, || run_dynamics(&args, model, state, params, steps))?
}

fn run_dynamics(args: &Args, _model: Model, state: State, params: RdParams, steps: u64) -> Result<()> {
    let n = state.n();
    let mut sim = Rd::new(state, params)?;
    let mut trace = args.trace.as_deref().map(create).transpose()?;
    let io_err = |source| Error::Io {
        path: args.trace.clone().unwrap_or_default(),
        source,
    };
    if let Some(w) = trace.as_mut() {
        writeln!(w, "step,time,strain,energy,pressure,shear_stress").map_err(io_err)?;
    }
    let bar = ProgressBar::new(steps).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} steps  {per_sec}  eta {eta}").expect("a valid template"),
    );
    let start = Instant::now();
    for k in 0..steps {
        let record = trace.is_some() && k % args.every == 0;
        let (time, strain) = (sim.time(), sim.state().gamma_total);
        if let Some(obs) = sim.step(record)? {
            trace_row(trace.as_mut().unwrap(), k, time, strain, &obs).map_err(io_err)?;
        }
        if k % 256 == 0 {
            bar.set_position(k);
        }
    }
    if let Some(w) = trace.as_mut() {
        if steps % args.every == 0 {
            let obs = sim.observe()?;
            trace_row(w, steps, sim.time(), sim.state().gamma_total, &obs).map_err(io_err)?;
        }
        w.flush().map_err(io_err)?;
    }
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    eprintln!(
        "simulate: {steps} steps of {n} particles in {secs:.2} s ({:.3e} particle-steps/s), {} neighbour-list builds, largest stable dt at the last check {:.4}",
        (steps as f64 * n as f64) / secs.max(1e-9),
        sim.list_builds(),
        sim.max_stable_dt()
    );
    if let Some(path) = &args.out {
        xyz::write(path, sim.state())?;
    }
    Ok(())
}
