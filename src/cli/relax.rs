//! `jampipe relax`: one relaxation of a configuration file, measured as the pipeline does.

use super::Sci;
use super::{IntegratorName, Model, with_threads};
use crate::analysis::fit::FitWindow;
use crate::io::xyz;
use crate::physics::dynamics::Integrator;
use crate::protocol::defaults::{self, DT, FIT_MAX, FLOOR, MASS, MIN_POINTS, SKIN, STALL_TIME, TIME_LIMIT};
use crate::protocol::jamming;
use crate::protocol::relax::{self, Ending, RelaxSettings};
use crate::protocol::summary::{Summary, summarize};
use crate::results::curve_table;
use crate::{Result, input_err};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

/// Relax a configuration (shear rate 0, at the strain in the file) until p falls below the
/// floor, and report tau_1 (fitted to ln p over floor * 10 < p < fit-max), tau_spec (1 /
/// lambda_min of the final contact network), z_1 at both ends and the number of rattlers.
/// A relaxation that reaches a mechanically stable minimum at p > 0 (force balance and a
/// positive lowest Hessian eigenvalue of the rattler-free network) is reported as jammed
/// and not fitted; one still decaying at --time-limit is reported unfinished, with tau1
/// fitted to the last half of its run, and one whose p fell by less than a factor e over
/// that half is reported stuck, without tau1.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The configuration: an extended XYZ file (as `simulate --out` writes), or a key
    /// prefix of a stored init, equilibrate or snapshot stage (as `show` lists them).
    config: String,
    /// Dynamics: rd, or cd (velocities from the file; no tau_spec, no early stop).
    #[arg(long, value_enum, default_value_t = Model::Rd)]
    model: Model,
    /// Disk mass of CD.
    #[arg(long, default_value_t = MASS.default, allow_hyphen_values = true)]
    mass: f64,
    /// Time step in tau_0.
    #[arg(long, default_value_t = DT.default, allow_hyphen_values = true)]
    dt: f64,
    /// Stop once p is below this.
    #[arg(long, default_value_t = Sci(FLOOR.default), allow_hyphen_values = true)]
    floor: Sci,
    /// Top of the fit window.
    #[arg(long, default_value_t = Sci(FIT_MAX.default), allow_hyphen_values = true)]
    fit_max: Sci,
    /// Fewest points in the fit window for a fit.
    #[arg(long, default_value_t = MIN_POINTS.default)]
    min_points: u64,
    /// A relaxation still above the floor at this time (tau_0) ends unfinished, with
    /// tau1 fitted to the last half of its run (stuck, without tau1, if p fell by less
    /// than a factor e over that half).
    #[arg(long, default_value_t = Sci(TIME_LIMIT.default), allow_hyphen_values = true)]
    time_limit: Sci,
    /// The jamming test (force balance and the Hessian of the rigid core) is made once p
    /// has not fallen by a decade for this long (tau_0).
    #[arg(long, default_value_t = Sci(STALL_TIME.default), allow_hyphen_values = true)]
    stall_time: Sci,
    /// Stop once the slowest mode provably dominates; tau_1 is then tau_spec.
    #[arg(long)]
    early_stop: bool,
    /// Plain position updates: x += dx rounded at every step, as before jampipe
    /// compensated them; steps below the spacing of doubles near the floor are then lost.
    #[arg(long)]
    plain_positions: bool,
    /// How to step the relaxation: heun (at --dt, the paper's protocol) or rkc (RD only:
    /// damped Runge-Kutta-Chebyshev steps growing with the time, up to --max-step, then
    /// 500 Heun steps before the final state is measured).
    #[arg(long, value_enum, default_value_t = IntegratorName::Heun)]
    integrator: IntegratorName,
    /// Longest RKC step (tau_0; with --integrator rkc) [default: 5; with --tolerance, none].
    #[arg(long, allow_hyphen_values = true)]
    max_step: Option<f64>,
    /// RKC steps set by the local error instead of the time schedule: the largest error of
    /// a disk in a step, as a fraction of the step's largest displacement (with
    /// --integrator rkc; as relax_tolerance in a pipeline).
    #[arg(long, allow_hyphen_values = true)]
    tolerance: Option<f64>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Write p(t) and E(t): step,time,energy,pressure.
    #[arg(long)]
    curve: Option<PathBuf>,
    /// Write the relaxed configuration (extended XYZ; CD with its velocities): for a
    /// jammed relaxation the minimum, its core balanced and its rattlers settled out of
    /// the core's way (so `measure` on it gives p_end). A compensated relaxation's low parts are in
    /// the `pos_low` column, so reading the file back gives the same contacts and z_1.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    #[command(flatten)]
    store: super::StoreArgs,
}

pub fn run(args: Args) -> Result<()> {
    let settings = settings(&args)?;
    let window = FitWindow {
        p_max: args.fit_max.0,
        p_min: 10.0 * args.floor.0,
        min_points: args.min_points as usize,
    };
    let state = super::export::file_or_stored(&args.config, &args.store)?;
    if let Some(note) = stage_settings_note(&args, &settings) {
        eprintln!("{note}");
    }
    // The outputs' paths are checked before the work, not after it.
    if let Some(out) = &args.out {
        super::simulate::writable("--out", out)?;
    }
    if let Some(curve) = &args.curve {
        super::simulate::writable("--curve", curve)?;
    }
    let bar = if std::io::stderr().is_terminal() && !args.json {
        let b = ProgressBar::new_spinner();
        b.set_style(ProgressStyle::with_template("{spinner} {msg}").expect("a valid template"));
        b
    } else {
        ProgressBar::hidden()
    };
    let stop = AtomicBool::new(false);
    let started = std::time::Instant::now();
    let (r, mut relaxed) = with_threads(args.threads, || {
        relax::run_to_end_with_state(&state, &settings, &stop, |done| {
            bar.set_message(format!("{done} steps"))
        })
    })??;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let s = summarize(&r, args.dt, &window, state.n());
    if let Some(path) = &args.curve {
        curve_table(&r, args.dt).write(path)?;
    }
    if let Some(path) = &args.out {
        let mut extras = xyz::Extras::default();
        if settings.model == crate::physics::Model::Cd {
            extras.velocities = Some((0.0, settings.mass));
        }
        extras.info.push(("relaxed_from".into(), args.config.clone()));
        extras.info.push(("ending".into(), s.ending.name().into()));
        if r.minimum.is_some() {
            // The balancing moved only the core: the rattlers it now presses go to their
            // own minimum, so that the file is a minimum of every disk.
            let settled = jamming::settle_rattlers(&mut relaxed);
            extras
                .info
                .push(("rattlers_settled".into(), settled.rattlers.to_string()));
            extras
                .info
                .push(("rattler_force_left".into(), format!("{:.1e}", settled.largest_force)));
        }
        xyz::write_with(path, &relaxed, &extras)?;
    }
    if args.json {
        let mut json = serde_json::to_value(&s).expect("json");
        json["integrator"] = settings.integrator.name().into();
        println!("{json}");
    } else {
        print_summary(&s, state.n(), wall, settings.integrator.name());
    }
    Ok(())
}

fn settings(a: &Args) -> Result<RelaxSettings> {
    DT.check("--dt", a.dt)?;
    MASS.check("--mass", a.mass)?;
    for (name, limit, v) in [
        ("--floor", FLOOR, a.floor.0),
        ("--fit-max", FIT_MAX, a.fit_max.0),
        ("--time-limit", TIME_LIMIT, a.time_limit.0),
        ("--stall-time", STALL_TIME, a.stall_time.0),
    ] {
        limit.check(name, v)?;
    }
    if !MIN_POINTS.contains(a.min_points) {
        return Err(input_err!("--min-points = {}: {}", a.min_points, MIN_POINTS.rule()));
    }
    let model = a.model.model();
    if let Some((field, message)) =
        defaults::relax_conflict(model, a.dt, a.floor.0, a.fit_max.0, a.time_limit.0, a.early_stop)
    {
        return Err(input_err!("{}: {message}", flag(field)));
    }
    let integrator = match (a.integrator.with_tolerance(a.max_step, a.tolerance)?, a.tolerance) {
        (Integrator::RkcControlled { max_step, .. }, Some(t)) => {
            crate::protocol::defaults::RELAX_TOLERANCE.check("--tolerance", t)?;
            Integrator::RkcRelative { tolerance: t, max_step }
        }
        (i, _) => i,
    };
    if integrator != Integrator::Heun && a.plain_positions {
        return Err(input_err!(
            "--plain-positions: integrator rkc keeps compensated positions (its stages are displacements on them)"
        ));
    }
    if let Some(why) = integrator.refusal(model) {
        return Err(input_err!("--integrator rkc: {why}"));
    }
    Ok(RelaxSettings {
        model,
        mass: a.mass,
        dt: a.dt,
        skin: SKIN.default,
        floor: a.floor.0,
        time_limit: a.time_limit.0,
        stall_time: a.stall_time.0,
        fit_max: a.fit_max.0,
        early_stop: a.early_stop,
        compensated: !a.plain_positions,
        integrator,
    })
}

/// A note when the configuration is a stored state that a pipeline relaxed with other
/// settings than these: `relax KEY` measures with its own flags (Heun by default), and the
/// stage may have run by RKC or to another limit, so its numbers differ slightly.
fn stage_settings_note(args: &Args, s: &RelaxSettings) -> Option<String> {
    if std::path::Path::new(&args.config).is_file() {
        return None;
    }
    let store = args.store.existing(true).ok()?;
    let key = super::show::find_key(&store, &args.config).ok()?;
    let stage = store.object_keys().into_iter().find_map(|k| {
        let m = store.manifest(&k)?;
        (m.kind == "relax" && m.parent.as_deref() == Some(key.hex().as_str())).then_some(m)
    })?;
    let param = |name: &str| stage.params.get(name);
    let number = |name: &str| param(name).and_then(|v| v.as_f64());
    let rkc = param("integrator")
        .and_then(|v| v.as_str())
        .is_some_and(|i| i.starts_with("rkc"));
    let mut flags = Vec::new();
    if rkc != (s.integrator != Integrator::Heun) {
        flags.push(format!("--integrator {}", if rkc { "rkc" } else { "heun" }));
    }
    let max_step = match s.integrator {
        Integrator::Rkc { max_step } => Some(max_step),
        _ => None,
    };
    let ours = [
        ("dt", Some(s.dt)),
        ("floor", Some(s.floor)),
        ("time_limit", Some(s.time_limit)),
        ("stall_time", Some(s.stall_time)),
        ("max_step", max_step),
    ];
    for (name, mine) in ours {
        if let Some(v) = number(name).filter(|v| mine != Some(*v)) {
            flags.push(format!("--{} {}", name.replace('_', "-"), crate::report::human(v)));
        }
    }
    (!flags.is_empty()).then(|| {
        format!(
            "note: the store's relaxation of this state ({}) ran with other settings; to relax it as the pipeline did, add {}",
            &stage.key[..12.min(stage.key.len())],
            flags.join(" ")
        )
    })
}

/// The flag of a pipeline field: relax.fit_max -> --fit-max.
fn flag(field: &str) -> String {
    format!("--{}", field.trim_start_matches("relax.").replace('_', "-"))
}

fn print_summary(s: &Summary, n: usize, wall: f64, integrator: &str) {
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.6e}"));
    println!(
        "ending      {}{}",
        s.ending.name(),
        match s.ending {
            Ending::Jammed => " (jammed: not fitted)",
            Ending::Unfinished => " (unfinished at the time limit: tau1 is the decay of its last half)",
            Ending::Stuck => " (at the time limit, p fell by less than a factor e over the last half: no tau1)",
            _ => "",
        }
    );
    println!("tau1        {} +- {} ({})", show(s.tau1), show(s.tau1_err), s.fit);
    println!("tau_spec    {}", show(s.tau_spec));
    println!(
        "z1          {} (start {}), dz1 {}",
        show(s.z1),
        show(s.z1_start),
        show(s.dz1)
    );
    println!("rattlers    {} (start {})", s.rattlers, s.rattlers_start);
    println!("p           {:.4e} -> {:.4e}", s.p_start, s.p_end);
    println!(
        "steps       {} (time / dt; {:.3e} particle-steps, {wall:.2} s, {:.3e} particle-steps/s), {} list builds",
        s.steps,
        (s.steps * n as u64) as f64,
        (s.steps * n as u64) as f64 / wall.max(1e-9),
        s.list_builds
    );
    // The cost that compares methods: RKC's steps are longer, its "steps" are time / dt.
    println!(
        "cost        {} force evaluations ({integrator}, stability estimates included), {wall:.2} s",
        s.force_evaluations.map_or("-".into(), |f| f.to_string())
    );
    print_looks(s);
}

/// What the jamming looks found: at a jammed end the minimum's curvature and residual
/// force; otherwise how long it sat near saddles and why the last look said no.
fn print_looks(s: &Summary) {
    if let (Some(h), Some(r)) = (s.hessian_min, s.force_residual) {
        println!("minimum     lowest Hessian eigenvalue {h:.4e}, rms force / mean contact force {r:.2e}");
    }
    let over = s
        .unstable_time
        .map_or(String::new(), |t| format!(" over {t:.3e} tau_0"));
    let last = s
        .last_look
        .as_deref()
        .map_or(String::new(), |w| format!("; last look: {w}"));
    if s.unstable_looks > 0 || !last.is_empty() {
        println!("looks       {} with negative curvature{over}{last}", s.unstable_looks);
    }
}
