//! How each simulation and analysis stage is made from the pipeline file: its key input
//! (with the parameters that keys leave out frozen at their old values) and its work.

use super::fits::FitSettings;
use super::spec::{Model, Pipeline, Positions, Relax};
use super::stage::{Kind, Stage, Work};
use crate::analysis::fit::FitWindow;
use crate::engine::key::{Key, KeyInput, Param};
use crate::physics::dynamics::Integrator;
use crate::protocol::relax::RelaxSettings;

/// The skin that stage keys leave out: the value every stage had before skin became a
/// parameter. Frozen, unlike the default (`protocol::defaults::SKIN`), which may be retuned:
/// a key must never stand for results computed with another value.
const KEYLESS_SKIN: f64 = 0.3;
/// The segment length that stage keys leave out, frozen for the same reason.
pub(super) const KEYLESS_SEGMENT_STEPS: u64 = 10_000;

/// The tau_1 fit window of a study's relaxations (None without a relax section).
pub(super) fn fit_window(p: &Pipeline) -> Option<FitWindow> {
    p.relax.map(|r| FitWindow {
        p_max: r.fit_max.0,
        p_min: 10.0 * r.floor.0,
        min_points: r.min_points.0 as usize,
    })
}

/// The fit stage over the analyze stages `points`, in grid order.
pub(super) fn fit_stage(p: &Pipeline, points: Vec<Key>) -> Stage {
    let settings = FitSettings {
        phi_j: p.analysis.phi_j.0,
        dz_max: p.analysis.dz_max.0,
        beta_window: p.analysis.beta_window.map(|w| w.0),
    };
    let mut input = KeyInput::with_parents(Kind::Fit.name(), Kind::Fit.version(), points)
        .param("phi_j", Param::F64(settings.phi_j))
        .param("dz_max", Param::F64(settings.dz_max));
    if let Some(w) = settings.beta_window {
        input = input.param("beta_window", Param::F64(w));
    }
    Stage {
        kind: Kind::Fit,
        key: input.key(),
        input,
        work: Work::Fit(settings),
        n: 0,
        label: "fit across the points".into(),
        optional: false,
    }
}

/// The relax stage from snapshot `parent`. The fit settings are analysis, not part of the
/// key, except that an early stop is checked only below fit_max.
pub(super) fn relax_stage(p: &Pipeline, r: &Relax, parent: Key, model: Model, n: usize, label: String) -> Stage {
    relax_stage_until(p, r, parent, model, n, label, None, r.time_limit.0)
}

/// The relax stage that continues relaxation `parent` (time limit `from`) to `limit`.
pub(super) fn extension_stage(
    p: &Pipeline,
    r: &Relax,
    parent: Key,
    (model, n): (Model, usize),
    label: String,
    (from, limit): (f64, f64),
) -> Stage {
    relax_stage_until(p, r, parent, model, n, label, Some(from), limit)
}

/// The time limits of the extensions of a relaxation past `r.time_limit`: ten times the
/// last, up to `extend_to` (none when that is the time limit itself).
pub(super) fn extension_limits(r: &Relax) -> Vec<f64> {
    let cap = extend_to(r);
    let mut limits = Vec::new();
    let mut t = r.time_limit.0;
    while t < cap {
        t = (EXTENSION_FACTOR * t).min(cap);
        limits.push(t);
    }
    limits
}

/// The steps at which a relaxation's first stage stops at its time limit (the first
/// segment end at or past it, see `protocol::relax::advance`), when later stages extend it.
pub(super) fn first_stop(p: &Pipeline, r: &Relax) -> Option<u64> {
    if extension_limits(r).is_empty() {
        return None;
    }
    Some(crate::protocol::relax::limit_stop(
        r.time_limit.0,
        p.dt.0,
        p.numerics.segment_steps.0,
    ))
}

/// The longest a relaxation runs: the last limit its extensions reach.
fn extend_to(r: &Relax) -> f64 {
    r.extend_to
        .map_or(EXTEND_FACTOR_DEFAULT * r.time_limit.0, |t| t.0)
        .min(crate::protocol::defaults::TIME_LIMIT.high)
}

/// Without `extend_to`, relaxations unfinished at the time limit are continued to this
/// many times the limit (one extension).
pub const EXTEND_FACTOR_DEFAULT: f64 = 10.0;

/// How much longer each extension of an unfinished relaxation runs than the one before.
pub const EXTENSION_FACTOR: f64 = 10.0;

#[allow(clippy::too_many_arguments)]
fn relax_stage_until(
    p: &Pipeline,
    r: &Relax,
    parent: Key,
    model: Model,
    n: usize,
    label: String,
    extends: Option<f64>,
    limit: f64,
) -> Stage {
    let settings = RelaxSettings {
        model,
        mass: mass_of(p, model),
        dt: p.dt.0,
        skin: p.numerics.skin.0,
        floor: r.floor.0,
        time_limit: limit,
        stall_time: r.stall_time.0,
        fit_max: r.fit_max.0,
        early_stop: r.early_stop,
        compensated: p.numerics.positions == Positions::Compensated,
        integrator: p.numerics.relax_integrator(),
    };
    let mut input = with_model(
        KeyInput::new(Kind::Relax.name(), Kind::Relax.version(), Some(parent)),
        p,
        model,
    )
    .param("dt", Param::F64(settings.dt))
    .param("floor", Param::F64(settings.floor))
    .param("time_limit", Param::F64(settings.time_limit))
    .param("stall_time", Param::F64(settings.stall_time))
    .param_unless("skin", Param::F64(settings.skin), Param::F64(KEYLESS_SKIN))
    .param_unless(
        "segment_steps",
        Param::U64(p.numerics.segment_steps.0),
        Param::U64(KEYLESS_SEGMENT_STEPS),
    );
    // Plain updates keep the keys of the relaxations stored before compensation existed.
    // "compensated" (updates only, forces from the high parts) is no longer computed:
    // its relaxations keep their keys and are never asked for again.
    if settings.compensated {
        input = input.param("positions", Param::Str("compensated_separations".into()));
    }
    // Heun's relaxations keep their keys; RKC's name the method and every constant of its
    // schedule (the step bound and growth, the stages' margin, how often the stiffest rate
    // is estimated, the Heun tail): a retuned constant is a new key, never a stale object.
    if let Integrator::Rkc { max_step } = settings.integrator {
        use crate::physics::rkc::{RATE_CHECK_EVERY, RATE_CHECK_TIME, RATE_MARGIN, coefficients::DAMPING, guard};
        use crate::protocol::relax::rkc::{GROWTH, TAIL_STEPS};
        input = input
            .param("integrator", Param::Str("rkc2_heun_tail".into()))
            .param("max_step", Param::F64(max_step))
            .param("rkc_growth", Param::F64(GROWTH))
            .param("rkc_damping", Param::F64(DAMPING))
            .param("rkc_rate_margin", Param::F64(RATE_MARGIN))
            .param(
                "rkc_rate_check",
                Param::Str(format!("{RATE_CHECK_EVERY} steps, {RATE_CHECK_TIME} tau_0")),
            )
            .param("rkc_tail_steps", Param::U64(TAIL_STEPS))
            // The stages also cover the contacts closed since the estimate (guard.rs).
            .param(
                "rkc_stage_guard",
                Param::Str(format!(
                    "new contacts, watch {}, estimate x{}",
                    guard::WATCH,
                    guard::ESTIMATE_MARGIN
                )),
            );
    }
    if let Integrator::RkcRelative { tolerance, max_step } = settings.integrator {
        use crate::physics::rkc::adaptive::STEP_FLOOR;
        use crate::protocol::relax::rkc::TAIL_STEPS;
        let norm = format!(
            "largest disk error over tolerance x the step's largest displacement, at least {STEP_FLOOR:e} d_s; steps end on the curve grid; controller afresh each segment"
        );
        input = controlled_rkc(input, "rkc2_error_controlled_heun_tail", tolerance, max_step, norm)
            .param("rkc_tail_steps", Param::U64(TAIL_STEPS));
    }
    if r.early_stop {
        input = input
            .param("early_stop", Param::Str("slowest_mode".into()))
            .param("fit_max", Param::F64(settings.fit_max));
    }
    // CD's curves are denser in the fit window (protocol::relax::curve); RD's keys stay.
    if model == Model::Cd {
        use crate::protocol::relax::curve::CD_WINDOW_LN_STEP;
        input = input.param(
            "curve_window",
            Param::Str(format!("a point per {CD_WINDOW_LN_STEP} of ln p below fit_max")),
        );
        if !r.early_stop {
            input = input.param("fit_max", Param::F64(settings.fit_max));
        }
    }
    Stage {
        kind: Kind::Relax,
        key: input.key(),
        input,
        work: Work::Relax {
            model,
            settings,
            segment_steps: p.numerics.segment_steps.0,
            extends,
        },
        n,
        label,
        optional: false,
    }
}

/// The disk mass of a model's stages: CD's (default 1), nothing for RD.
fn mass_of(p: &Pipeline, model: Model) -> f64 {
    match model {
        Model::Rd => 0.0,
        Model::Cd => p.mass.map_or(crate::protocol::defaults::MASS.default, |m| m.0),
    }
}

/// The model's own parameters in a key: CD's mass; RD has none.
fn with_model(input: KeyInput, p: &Pipeline, model: Model) -> KeyInput {
    let input = input.param("model", Param::Str(model.name().into()));
    match model {
        Model::Rd => input,
        Model::Cd => input.param("mass", Param::F64(mass_of(p, model))),
    }
}

/// The key input shared by equilibrate and snapshot stages. A CD shear stage records the
/// dissipative pressure since payload format 3; its key says so, so that no CD sample
/// stored before (without p_dis) stands for one. RD's keys are unchanged: its p_dis is 0.
pub(super) fn shear_input(p: &Pipeline, kind: Kind, parent: Key, model: Model, gdot: f64, strain: f64) -> KeyInput {
    let mut input = with_model(KeyInput::new(kind.name(), kind.version(), Some(parent)), p, model);
    if model == Model::Cd {
        input = input.param("records", Param::Str("pressure_dis".into()));
    }
    let input = input
        .param("gdot", Param::F64(gdot))
        .param("dt", Param::F64(p.dt.0))
        .param("strain", Param::F64(strain))
        .param("sample_every", Param::F64(p.shear.sample_every.0))
        .param_unless("skin", Param::F64(p.numerics.skin.0), Param::F64(KEYLESS_SKIN))
        .param_unless(
            "segment_steps",
            Param::U64(p.numerics.segment_steps.0),
            Param::U64(KEYLESS_SEGMENT_STEPS),
        );
    with_shear_integrator(input, shear_integrator_of(p, model))
}

/// The integrator of a model's shear stages: the pipeline's for RD, Heun for CD.
fn shear_integrator_of(p: &Pipeline, model: Model) -> Integrator {
    match model {
        Model::Rd => p.numerics.shear_integrator(),
        Model::Cd => Integrator::Heun,
    }
}

/// Heun's shear keys are unchanged; RKC's name the method, its tolerance and every
/// constant of the controller and of the stage count, so that a retuned constant is a new
/// key, never a stale object.
pub(super) fn with_shear_integrator(input: KeyInput, integrator: Integrator) -> KeyInput {
    let Integrator::RkcControlled { tolerance, max_step } = integrator else {
        return input;
    };
    use crate::physics::rkc::adaptive::SCALE_FLOOR;
    let norm = format!(
        "largest disk error over tolerance x sqrt(2E/N_c) (RMS contact overlap) at the step's start, at least {SCALE_FLOOR:e} d_s"
    );
    controlled_rkc(input, "rkc2_error_controlled", tolerance, max_step, norm)
        .param("positions", Param::Str("plain".into()))
}

/// The key parameters of error-controlled RKC, shear's and relaxations' alike: the
/// method, the tolerance, what it is measured against (`norm`), every constant of the
/// controller and of the stage count, and the step bound when there is one.
fn controlled_rkc(input: KeyInput, method: &str, tolerance: f64, max_step: f64, norm: String) -> KeyInput {
    use crate::physics::rkc::adaptive::{MAX_GROWTH, MIN_SHRINK, SAFETY, SUSPECT_ERROR};
    use crate::physics::rkc::{RATE_CHECK_EVERY, RATE_CHECK_TIME, RATE_MARGIN, coefficients::DAMPING};
    let input = input
        .param("integrator", Param::Str(method.into()))
        .param("tolerance", Param::F64(tolerance))
        .param("error_norm", Param::Str(norm))
        .param("rkc_damping", Param::F64(DAMPING))
        .param("rkc_rate_margin", Param::F64(RATE_MARGIN))
        .param(
            "rkc_rate_check",
            Param::Str(format!(
                "{RATE_CHECK_EVERY} steps, {RATE_CHECK_TIME} tau_0, rejections above {SUSPECT_ERROR}"
            )),
        )
        .param(
            "rkc_controller",
            Param::Str(format!(
                "elementary, safety {SAFETY}, factors {MIN_SHRINK} to {MAX_GROWTH}"
            )),
        );
    match max_step.is_finite() {
        true => input.param("max_step", Param::F64(max_step)),
        false => input,
    }
}

#[allow(clippy::too_many_arguments)]
pub(super) fn shear_stage(
    p: &Pipeline,
    kind: Kind,
    input: KeyInput,
    model: Model,
    n: usize,
    gdot: f64,
    strain: f64,
    label: String,
) -> Stage {
    let dt = p.dt.0;
    let strain_per_step = gdot * dt;
    Stage {
        kind,
        key: input.key(),
        input,
        work: Work::Shear {
            model,
            gdot,
            dt,
            mass: mass_of(p, model),
            steps: (strain / strain_per_step).round() as u64,
            sample_steps: ((p.shear.sample_every.0 / strain_per_step).round() as u64).max(1),
            segment_steps: p.numerics.segment_steps.0,
            skin: p.numerics.skin.0,
            integrator: shear_integrator_of(p, model),
        },
        n,
        label,
        optional: false,
    }
}
