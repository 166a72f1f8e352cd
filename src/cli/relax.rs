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
    /// Dynamics: rd, or cd (velocities from the file; no tau_spec, no early stop)
    /// [default: rd; for a stored state a pipeline relaxed, this and the settings below
    /// default to its relax stage's].
    #[arg(long, value_enum)]
    model: Option<Model>,
    /// Disk mass of CD [default: 1].
    #[arg(long, allow_hyphen_values = true)]
    mass: Option<f64>,
    /// Time step in tau_0 [default: 0.2].
    #[arg(long, allow_hyphen_values = true)]
    dt: Option<f64>,
    /// Stop once p is below this [default: 1e-13].
    #[arg(long, allow_hyphen_values = true)]
    floor: Option<Sci>,
    /// Top of the fit window.
    #[arg(long, default_value_t = Sci(FIT_MAX.default), allow_hyphen_values = true)]
    fit_max: Sci,
    /// Fewest points in the fit window for a fit.
    #[arg(long, default_value_t = MIN_POINTS.default)]
    min_points: u64,
    /// A relaxation still above the floor at this time (tau_0) ends unfinished, with
    /// tau1 fitted to the last half of its run (stuck, without tau1, if p fell by less
    /// than a factor e over that half) [default: 1e6].
    #[arg(long, allow_hyphen_values = true)]
    time_limit: Option<Sci>,
    /// The jamming test (force balance and the Hessian of the rigid core) is made once p
    /// has not fallen by a decade for this long (tau_0) [default: 1e5].
    #[arg(long, allow_hyphen_values = true)]
    stall_time: Option<Sci>,
    /// Stop once the slowest mode provably dominates; tau_1 is then tau_spec.
    #[arg(long)]
    early_stop: bool,
    /// Plain position updates: x += dx rounded at every step, as before jampipe
    /// compensated them; steps below the spacing of doubles near the floor are then lost.
    #[arg(long)]
    plain_positions: bool,
    /// How to step the relaxation: heun (at --dt, the paper's protocol) or rkc (RD only:
    /// damped Runge-Kutta-Chebyshev steps growing with the time, up to --max-step, then
    /// 500 Heun steps before the final state is measured) [default: heun].
    #[arg(long, value_enum)]
    integrator: Option<IntegratorName>,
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
    let state = super::export::file_or_stored(&args.config, &args.store)?;
    let stage = stored_stage(&args);
    let settings = settings(&args, stage.as_ref().map(|s| &s.params))?;
    let window = FitWindow {
        p_max: settings.fit_max,
        p_min: 10.0 * settings.floor,
        min_points: args.min_points as usize,
    };
    if let Some(stage) = &stage {
        eprintln!("{}", stage_note(stage, &settings));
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
    let s = summarize(&r, settings.dt, &window, state.n());
    if let Some(path) = &args.curve {
        curve_table(&r, settings.dt).write(path)?;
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

/// The settings a stored relax stage ran with, as its key's parameters.
type StageParams = std::collections::BTreeMap<String, serde_json::Value>;

/// A pipeline's relax stage of the stored state `relax` was given: its key and settings.
struct StoredStage {
    key: String,
    params: StageParams,
}

/// The store's relax stage whose parent is the given key (None for a file, a state no
/// pipeline relaxed, or no store). Where a convergence study relaxed the state by other
/// methods too, the study's own relaxation (not a `converge` stage), so that a flag
/// changes the study's settings and nothing else; among equals the smallest key.
fn stored_stage(args: &Args) -> Option<StoredStage> {
    if std::path::Path::new(&args.config).is_file() {
        return None;
    }
    let store = args.store.existing(true).ok()?;
    let key = super::show::find_key(&store, &args.config).ok()?;
    (store.object_keys().into_iter())
        .filter_map(|k| store.manifest(&k))
        .filter(|m| m.kind == "relax" && m.parent.as_deref() == Some(key.hex().as_str()))
        .min_by_key(|m| (m.label.starts_with("converge"), m.key.clone()))
        .map(|m| StoredStage {
            key: m.key[..12.min(m.key.len())].to_string(),
            params: m.params.into_iter().collect(),
        })
}

/// Says which stage's settings the relaxation takes (those not given as flags).
fn stage_note(stage: &StoredStage, s: &RelaxSettings) -> String {
    let max_step = match s.integrator {
        Integrator::Rkc { max_step } => format!(" --max-step {}", crate::report::human(max_step)),
        _ => String::new(),
    };
    format!(
        "relaxing as the pipeline's stage {} did, but for the flags given: --model {} --integrator {}{max_step} --dt {} --time-limit {} (a flag overrides any of them)",
        stage.key,
        s.model.name(),
        s.integrator.name(),
        crate::report::human(s.dt),
        crate::report::human(s.time_limit),
    )
}

/// The relaxation's settings: each flag given, else the stored stage's, else the default.
///
/// Errors: a value out of its range, or settings that conflict.
fn settings(a: &Args, stage: Option<&StageParams>) -> Result<RelaxSettings> {
    let number = |name: &str| stage.and_then(|p| p.get(name)).and_then(|v| v.as_f64());
    let text = |name: &str| {
        stage
            .and_then(|p| p.get(name))
            .and_then(|v| v.as_str().map(String::from))
    };
    let pick = |flag: Option<f64>, name: &str, default: f64| flag.or_else(|| number(name)).unwrap_or(default);
    let dt = pick(a.dt, "dt", DT.default);
    let mass = pick(a.mass, "mass", MASS.default);
    let floor = pick(a.floor.map(|v| v.0), "floor", FLOOR.default);
    let time_limit = pick(a.time_limit.map(|v| v.0), "time_limit", TIME_LIMIT.default);
    let stall_time = pick(a.stall_time.map(|v| v.0), "stall_time", STALL_TIME.default);
    let model = match (a.model, text("model").as_deref()) {
        (Some(m), _) => m.model(),
        (None, Some("cd")) => crate::physics::Model::Cd,
        _ => crate::physics::Model::Rd,
    };
    // The stage's integrator unless one is named: RKC on its schedule with its bound
    // (an error-controlled stage has a tolerance, which is taken too).
    let stage_rkc = text("integrator").is_some_and(|i| i.starts_with("rkc"));
    let name = a.integrator.unwrap_or(if stage_rkc {
        IntegratorName::Rkc
    } else {
        IntegratorName::Heun
    });
    let from_stage = a.integrator.is_none() && stage_rkc;
    let max_step = a.max_step.or_else(|| number("max_step").filter(|_| from_stage));
    let tolerance = a.tolerance.or_else(|| number("tolerance").filter(|_| from_stage));
    DT.check("--dt", dt)?;
    MASS.check("--mass", mass)?;
    for (name, limit, v) in [
        ("--floor", FLOOR, floor),
        ("--fit-max", FIT_MAX, a.fit_max.0),
        ("--time-limit", TIME_LIMIT, time_limit),
        ("--stall-time", STALL_TIME, stall_time),
    ] {
        limit.check(name, v)?;
    }
    if !MIN_POINTS.contains(a.min_points) {
        return Err(input_err!("--min-points = {}: {}", a.min_points, MIN_POINTS.rule()));
    }
    let early_stop = a.early_stop || text("early_stop").is_some();
    if let Some((field, message)) = defaults::relax_conflict(model, dt, floor, a.fit_max.0, time_limit, early_stop) {
        return Err(input_err!("{}: {message}", flag(field)));
    }
    let integrator = match (name.with_tolerance(max_step, tolerance)?, tolerance) {
        (Integrator::RkcControlled { max_step, .. }, Some(t)) => {
            crate::protocol::defaults::RELAX_TOLERANCE.check("--tolerance", t)?;
            Integrator::RkcRelative { tolerance: t, max_step }
        }
        (i, _) => i,
    };
    let plain = a.plain_positions || text("positions").as_deref() == Some("plain");
    if integrator != Integrator::Heun && plain {
        return Err(input_err!(
            "--plain-positions: integrator rkc keeps compensated positions (its stages are displacements on them)"
        ));
    }
    if let Some(why) = integrator.refusal(model) {
        return Err(input_err!("--integrator rkc: {why}"));
    }
    Ok(RelaxSettings {
        model,
        mass,
        dt,
        skin: SKIN.default,
        floor,
        time_limit,
        stall_time,
        fit_max: a.fit_max.0,
        early_stop,
        compensated: !plain,
        integrator,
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Args as _;

    #[test]
    fn the_help_names_the_defaults_the_code_takes() {
        let command = Args::augment_args(clap::Command::new("relax"));
        let help = |id: &str| {
            let arg = command.get_arguments().find(|a| a.get_id() == id).expect("an argument");
            arg.get_help().map(|h| h.to_string()).unwrap_or_default()
        };
        let human = crate::report::human;
        for (id, default) in [
            ("dt", DT.default),
            ("mass", MASS.default),
            ("floor", FLOOR.default),
            ("time_limit", TIME_LIMIT.default),
            ("stall_time", STALL_TIME.default),
        ] {
            let text = help(id);
            assert!(text.contains(&format!("[default: {}]", human(default))), "{id}: {text}");
        }
    }
}
