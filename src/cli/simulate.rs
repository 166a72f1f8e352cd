//! `jampipe simulate`: dynamics from a configuration file or a random state.

use super::{IntegratorName, Model, with_threads};
use crate::io::xyz;
use crate::physics::State;
use crate::physics::cd::CdObservables;
use crate::physics::contacts::contact_stats;
use crate::physics::dynamics::{Dynamics, Integrator, Settings};
use crate::physics::rd::RdParams;
use crate::protocol::defaults::{DT, SKIN};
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
    /// Dynamics: rd (drag against the affine flow) or cd (drag between disks in contact,
    /// with mass; a CD run from a random start is refused at dt = 0.2 as unstable: start
    /// it from an RD-sheared file).
    #[arg(long, value_enum, default_value_t = Model::Rd)]
    model: Model,
    /// Disk mass of CD (> 0).
    #[arg(long, default_value_t = crate::protocol::defaults::MASS.default, allow_hyphen_values = true)]
    mass: f64,
    /// Shear rate gammadot in 1/tau_0 (>= 0; 0 relaxes the state).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    gdot: f64,
    /// Time step in tau_0 (Heun). A dt beyond Heun's linear stability limit for the state
    /// (measured at the start and every 5000 steps; about 0.25 to 0.29 on random starts,
    /// 0.4 on sheared dense states) is refused with the limit in the message.
    #[arg(long, default_value_t = DT.default, allow_hyphen_values = true)]
    dt: f64,
    /// Number of time steps.
    #[arg(long)]
    steps: Option<u64>,
    /// Strain to run, gammadot * t (instead of --steps).
    #[arg(long, allow_hyphen_values = true)]
    strain: Option<f64>,
    /// Write a CSV trace: step,time,strain,energy,pressure,shear_stress (row 0 is the start);
    /// CD adds kinetic_energy,shear_stress_el,shear_stress_dis,pressure_el,pressure_dis
    /// (pressure and shear_stress are then the totals); the last column is z = 2 N_c / N.
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Steps between trace rows.
    #[arg(long, default_value_t = 100, requires = "trace")]
    every: u64,
    /// Write the final state as extended XYZ (CD: with velocities).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Threads for the force computation (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// How to step: heun (at --dt) or rkc (RD only: damped Runge-Kutta-Chebyshev steps of
    /// a whole number of dt, of --max-step or set by --tolerance; every step ends on a
    /// trace row, so --every caps the step at --every x --dt; the steps counted are units
    /// of dt).
    #[arg(long, value_enum, default_value_t = IntegratorName::Heun)]
    integrator: IntegratorName,
    /// RKC's step in tau_0 (with --integrator rkc) [default: 5]; with --tolerance, the
    /// longest step.
    #[arg(long, allow_hyphen_values = true)]
    max_step: Option<f64>,
    /// RKC steps whose length follows the local error: the largest error of a disk in a
    /// step, as a fraction of the RMS overlap of the contacts (with --integrator rkc; as
    /// shear_tolerance in a pipeline; 1e-2 is the pipelines' default).
    #[arg(long, allow_hyphen_values = true)]
    tolerance: Option<f64>,
    /// Neighbour-list skin in small diameters: speed only. Forces are exact with any skin,
    /// but the skin decides which pairs are listed and so the order of the force sums:
    /// two skins agree to round-off, not bit for bit.
    #[arg(long, default_value_t = SKIN.default, allow_hyphen_values = true)]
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
        (None, Some(n), Some(phi)) => {
            crate::physics::state::validate_n_phi(n, phi)?;
            super::memory::check(n, super::memory::available())?;
            State::random(n, phi, args.seed)
        }
        _ => Err(input_err!(
            "give a starting state: --config FILE.xyz, or --n N --phi PHI [--seed S]"
        )),
    }
}

/// Checks before any work that `path` can be written as the output of `flag`: its
/// directory exists and takes a new file (a probe, removed at once). A bad path found
/// only after the work would lose it.
///
/// Errors (exit 2, naming the option): no such directory, or it refuses a file.
pub(super) fn writable(flag: &str, path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(input_err!(
            "{flag} {}: the directory {} does not exist",
            path.display(),
            dir.display()
        ));
    }
    if path.is_dir() {
        return Err(input_err!("{flag} {}: a directory; give a file name", path.display()));
    }
    let probe = dir.join(format!(".jampipe-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .map_err(|e| input_err!("{flag} {}: cannot write in {} ({e})", path.display(), dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

fn create(path: &Path) -> Result<std::io::BufWriter<std::fs::File>> {
    std::fs::File::create(path)
        .map(std::io::BufWriter::new)
        .map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })
}

/// One trace row: the observables `o` and the contact number `z` of the state at `step`.
#[allow(clippy::too_many_arguments)]
fn trace_row(
    w: &mut impl Write,
    model: Model,
    step: u64,
    time: f64,
    strain: f64,
    o: &CdObservables,
    z: f64,
) -> std::io::Result<()> {
    write!(
        w,
        "{step},{time},{strain},{:e},{:e},{:e}",
        o.energy, o.pressure, o.shear_stress
    )?;
    if model == Model::Cd {
        write!(
            w,
            ",{:e},{:e},{:e},{:e},{:e}",
            o.kinetic_energy, o.shear_stress_el, o.shear_stress_dis, o.pressure_el, o.pressure_dis
        )?;
    }
    write!(w, ",{z}")?;
    writeln!(w)
}

pub fn run(args: Args) -> Result<()> {
    if args.every == 0 {
        return Err(input_err!("every = 0: the trace interval must be at least 1 step"));
    }
    let steps = step_count(&args)?;
    // The output's directory is checked before the work, not after it.
    if let Some(out) = &args.out {
        writable("--out", out)?;
    }
    if let Some(trace) = &args.trace {
        writable("--trace", trace)?;
    }
    let state = initial_state(&args)?;
    let settings = Settings {
        model: args.model.model(),
        gdot: args.gdot,
        dt: args.dt,
        mass: args.mass,
        skin: args.skin,
        // A relaxation (gdot = 0) keeps low parts of its positions, as the relax stage's
        // does: near the floor its steps are below the spacing of doubles.
        compensated: args.gdot == 0.0,
        integrator: args.integrator.with_tolerance(args.max_step, args.tolerance)?,
    };
    if args.model == Model::Rd {
        RdParams {
            gdot: args.gdot,
            dt: args.dt,
            skin: args.skin,
            ..Default::default()
        }
        .validate()?;
    }
    if args.out.is_none() && args.trace.is_none() {
        eprintln!("note: neither --out nor --trace is given: the run is timed, and nothing is saved");
    }
    with_threads(args.threads, || run_dynamics(&args, state, &settings, steps))?
}

/// The fixed-step loop (Heun, or RKC of --max-step): `steps` units of dt, a trace row
/// every `every` from the state each row's step starts from. Returns whether RKC steps
/// were cut short by the rows.
fn fixed(
    sim: &mut Dynamics,
    settings: &Settings,
    steps: u64,
    every: u64,
    tracing: bool,
    bar: &ProgressBar,
    row: &mut impl FnMut(u64, f64, &CdObservables, f64) -> Result<()>,
) -> Result<bool> {
    let most = match settings.integrator {
        Integrator::Rkc { max_step } => ((max_step / settings.dt).floor() as u64).max(1),
        _ => 1,
    };
    let mut k = 0;
    while k < steps {
        let record = tracing && k.is_multiple_of(every);
        let next_row = (k / every + 1) * every;
        let units = most.min(next_row - k).min(steps - k);
        let strain = sim.state().gamma_total;
        // The contact number of the state the step starts from, whose observables it reports.
        let z = if record { contact_stats(sim.state()).z } else { 0.0 };
        if let Some(obs) = sim.step_units(units, record)? {
            row(k, strain, &obs, z)?;
        }
        if k / 256 != (k + units) / 256 {
            bar.set_position(k);
        }
        k += units;
    }
    Ok(tracing && most > every && every < steps)
}

/// The error-controlled RKC loop: steps that land on every trace row, each row from the
/// force evaluation that ends the step reaching it. Returns whether the rows cut steps
/// short (the controller proposed a longer one than a row's interval).
fn controlled(
    run: &mut crate::physics::rkc::Rkc,
    control: &crate::physics::rkc::adaptive::Control,
    steps: u64,
    every: u64,
    bar: &ProgressBar,
    row: &mut impl FnMut(u64, f64, &CdObservables, f64) -> Result<()>,
) -> Result<bool> {
    use crate::physics::dynamics::from_rd;
    let mut cut = false;
    if let Some(o) = run.prime(steps > 0)? {
        row(0, run.state().gamma_total, &from_rd(o), contact_stats(run.state()).z)?;
    }
    let mut k = 0;
    while k < steps {
        let next_row = (k / every + 1) * every;
        let left = next_row.min(steps) - k;
        // The last row is written after the loop, as for the fixed steps.
        let taken = run.controlled_step(control, left, |u| k + u < steps && k + u == next_row)?;
        cut |= run.memory().proposal > every as f64 * control.dt;
        if k / 256 != (k + taken.units) / 256 {
            bar.set_position(k);
        }
        k += taken.units;
        if let Some(o) = taken.observables {
            row(k, run.state().gamma_total, &from_rd(o), contact_stats(run.state()).z)?;
        }
    }
    Ok(cut && every < steps)
}

fn run_dynamics(args: &Args, state: State, settings: &Settings, steps: u64) -> Result<()> {
    let n = state.n();
    let model = args.model;
    let mut sim = Dynamics::new(state, settings)?;
    let mut trace = args.trace.as_deref().map(create).transpose()?;
    let io_err = |source| Error::Io {
        path: args.trace.clone().unwrap_or_default(),
        source,
    };
    if let Some(w) = trace.as_mut() {
        let extra = if model == Model::Cd {
            ",kinetic_energy,shear_stress_el,shear_stress_dis,pressure_el,pressure_dis"
        } else {
            ""
        };
        writeln!(w, "step,time,strain,energy,pressure,shear_stress{extra},z").map_err(io_err)?;
    }
    let bar = ProgressBar::new(steps).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} steps  {per_sec}  eta {eta}").expect("a valid template"),
    );
    let start = Instant::now();
    let tracing = trace.is_some();
    let every = if tracing { args.every } else { steps.max(1) };
    let mut row = |k: u64, strain: f64, o: &CdObservables, z: f64| match trace.as_mut() {
        Some(w) => trace_row(w, model, k, k as f64 * settings.dt, strain, o, z).map_err(io_err),
        None => Ok(()),
    };
    let cut = match sim.controlled() {
        Some((run, control)) => controlled(run, &control, steps, every, &bar, &mut row)?,
        None => fixed(&mut sim, settings, steps, every, tracing, &bar, &mut row)?,
    };
    if cut {
        eprintln!(
            "note: RKC steps end on every trace row, so none was longer than --every x --dt = {} tau_0: a larger --every lets them grow",
            args.every as f64 * settings.dt
        );
    }
    if let Some(w) = trace.as_mut() {
        if steps.is_multiple_of(args.every) {
            let obs = sim.observe()?;
            let (strain, z) = (sim.state().gamma_total, contact_stats(sim.state()).z);
            trace_row(w, model, steps, steps as f64 * settings.dt, strain, &obs, z).map_err(io_err)?;
        }
        w.flush().map_err(io_err)?;
    }
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    let controlled = sim.controlled().map(|(run, _)| (run.memory(), run.last_stages()));
    let stable = match (controlled, sim.rkc_stages(), sim.max_stable_dt()) {
        (Some((m, stages)), _, _) => {
            format!(
                "{} RKC steps ({} rejected), {stages} stages in the last",
                m.accepted, m.rejected
            )
        }
        (None, Some(s), _) => format!("{s} stages in the last RKC step"),
        (None, None, dt) if dt.is_finite() => format!("largest stable dt at the last check {dt:.4}"),
        _ => "no stability check made".into(),
    };
    // No steps, no rate to show.
    let rate = match steps {
        0 => String::new(),
        _ => format!(" ({:.3e} particle-steps/s)", (steps as f64 * n as f64) / secs.max(1e-9)),
    };
    eprintln!(
        "simulate: {steps} steps of {n} particles in {secs:.2} s{rate}, {} force evaluations ({}), {} neighbour-list builds, {stable}",
        sim.force_evaluations(),
        settings.integrator.name(),
        sim.list_builds(),
    );
    if let Some(path) = &args.out {
        match model {
            Model::Rd => xyz::write(path, sim.state())?,
            Model::Cd => xyz::write_with_velocities(path, sim.state(), settings.gdot)?,
        }
    }
    Ok(())
}
