//! An RKC relaxation's force evaluations per unit of dt, for plans: learnt from the
//! finished relaxations that stepped the same way, else from those on another step bound
//! scaled to this one, else the default below (scaled the same way).

use crate::physics::dynamics::Integrator;

/// Evaluations per unit of dt of an RKC relaxation on the schedule at max_step 5 when
/// none has finished: near phi_J, where the long relaxations are, paper-4096.yaml's took
/// 0.29 to 0.35 per unit at N = 1024 (mean 0.31 at phi = 0.836-0.840, 45 relaxations) and
/// 0.30 to 0.37 at N = 4096 (mean 0.33, 51; relaxations.csv `force_evaluations` over
/// `particle_steps` / N): about the same at every N, so one number. Away from it less
/// (pipelines/rkc-validation.yaml at phi = 0.83, N = 256: 0.29).
pub const RKC_RELAX_PER_UNIT: f64 = 0.32;

/// The step bound [`RKC_RELAX_PER_UNIT`] was measured at (the default `max_step`).
const TABLE_MAX_STEP: f64 = 5.0;

/// How the evaluations per unit grow as the step bound shrinks, as (from / to)^this. An
/// RKC step of h needs stages growing as sqrt(h), so per unit of time h^-1/2, plus the
/// Heun tail and the early steps below the bound. Measured on the same 24 snapshots
/// (pipelines/rkc-relax-steps.yaml, N = 1024, phi = 0.838, to the floor): 0.306, 0.510
/// and 0.807 per unit at max_step 5, 2 and 1, exponents 0.56 and 0.60; 0.60, so that the
/// bound fss.yaml uses (1) is priced to 1 % (max_step 2 then 4 % high).
pub const RKC_RELAX_STEP_EXPONENT: f64 = 0.6;

/// The step bound of a relaxation on RKC's time schedule (None: Heun or error control).
fn schedule_bound(integrator: Integrator) -> Option<f64> {
    match integrator {
        Integrator::Rkc { max_step } => Some(max_step),
        _ => None,
    }
}

/// Evaluations per unit at step bound `to` from a count made at `from`.
fn scaled(per_unit: f64, from: f64, to: f64) -> f64 {
    per_unit * (from / to).powf(RKC_RELAX_STEP_EXPONENT)
}

/// Evaluations per unit of an RKC relaxation stepping by `integrator`, from `counted`
/// (finished RKC relaxations: how each stepped, its evaluations per unit): the mean of
/// those that stepped the same way; for the schedule, else those on other bounds scaled
/// to this one (a convergence study's bounds differ by 1.7x per factor 2.5), else the
/// default scaled; for error control, else any RKC relaxation's mean, else the default.
pub fn rkc_relax_per_unit(counted: &[(Integrator, f64)], integrator: Integrator) -> f64 {
    let mean = |v: Vec<f64>| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let same = counted.iter().filter(|c| c.0 == integrator).map(|c| c.1).collect();
    if let Some(m) = mean(same) {
        return m;
    }
    match schedule_bound(integrator) {
        Some(to) => {
            let other = (counted.iter())
                .filter_map(|c| Some(scaled(c.1, schedule_bound(c.0)?, to)))
                .collect();
            mean(other).unwrap_or_else(|| scaled(RKC_RELAX_PER_UNIT, TABLE_MAX_STEP, to))
        }
        None => mean(counted.iter().map(|c| c.1).collect()).unwrap_or(RKC_RELAX_PER_UNIT),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCHEDULE_5: Integrator = Integrator::Rkc { max_step: 5.0 };
    const SCHEDULE_2: Integrator = Integrator::Rkc { max_step: 2.0 };
    const CONTROLLED: Integrator = Integrator::RkcRelative {
        tolerance: 0.3,
        max_step: f64::INFINITY,
    };

    #[test]
    fn the_same_stepping_is_taken_as_counted() {
        let counted = [(SCHEDULE_5, 0.3), (SCHEDULE_2, 0.5), (SCHEDULE_2, 0.7)];
        assert_eq!(rkc_relax_per_unit(&counted, SCHEDULE_2), 0.6);
        assert_eq!(rkc_relax_per_unit(&counted, SCHEDULE_5), 0.3);
    }

    #[test]
    fn another_bound_is_scaled_by_the_measured_growth() {
        let got = rkc_relax_per_unit(&[(SCHEDULE_5, 0.306)], SCHEDULE_2);
        // measured: 0.510 at max_step 2 and 0.807 at 1 where 5 took 0.306 (one power:
        // within 5 % of both, 1 % at 1)
        assert!((got / 0.510 - 1.0).abs() < 0.05, "{got}");
        let default_1 = rkc_relax_per_unit(&[], Integrator::Rkc { max_step: 1.0 });
        assert!(
            (default_1 / (RKC_RELAX_PER_UNIT * 0.807 / 0.306) - 1.0).abs() < 0.01,
            "{default_1}"
        );
        assert_eq!(rkc_relax_per_unit(&[], SCHEDULE_5), RKC_RELAX_PER_UNIT);
    }

    #[test]
    fn error_control_is_not_scaled_as_a_schedule() {
        assert_eq!(rkc_relax_per_unit(&[(SCHEDULE_2, 0.5)], CONTROLLED), 0.5);
        assert_eq!(rkc_relax_per_unit(&[], CONTROLLED), RKC_RELAX_PER_UNIT);
        assert_eq!(rkc_relax_per_unit(&[(CONTROLLED, 0.2)], SCHEDULE_5), RKC_RELAX_PER_UNIT);
    }
}
