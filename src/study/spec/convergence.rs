//! The convergence section's checks against the rest of the pipeline.

use super::{IntegratorName, Model, Pipeline, distinct, show_f64};
use crate::protocol::defaults;

impl Pipeline {
    /// The convergence section's checks: enough distinct steps, each allowed where the
    /// study's own dt is (the relaxation's limits, a sample at least a step apart).
    pub(super) fn check_convergence(&self) -> std::result::Result<(), (&'static str, String)> {
        let Some(c) = &self.convergence else { return Ok(()) };
        distinct("convergence.dt", &c.dt.iter().map(|v| v.0).collect::<Vec<_>>(), |v| {
            v.to_bits()
        })?;
        if c.dt.is_empty() && c.shear_rkc.is_empty() && c.rkc.is_empty() && c.rkc_tolerance.is_empty() {
            return Err((
                "convergence.dt",
                "is empty and so are convergence.rkc, rkc_tolerance and shear_rkc: give time steps, RKC step bounds or tolerances".into(),
            ));
        }
        if !c.dt.is_empty() && c.dt.len() < 3 {
            return Err((
                "convergence.dt",
                format!(
                    "{} steps: give at least 3 (e.g. [0.2, 0.1, 0.05]) so that the order of convergence can be observed",
                    c.dt.len()
                ),
            ));
        }
        if self.numerics.integrator != IntegratorName::Heun && !c.dt.is_empty() {
            return Err((
                "numerics.integrator",
                "a convergence study relaxes by Heun at each dt, its reference: keep integrator: heun and name RKC's step bounds in convergence.rkc".into(),
            ));
        }
        // Shear by RKC is fine where no shear is compared: the relaxations' reference is
        // Heun's relaxation of the same snapshot, however it was sheared.
        if self.numerics.shear_integrator != IntegratorName::Heun && (c.shear || !c.shear_rkc.is_empty()) {
            return Err((
                "numerics.shear_integrator",
                "a convergence study that compares shears runs them by Heun, its reference: keep shear_integrator: heun and name RKC's tolerances in convergence.shear_rkc (or set convergence.shear: false)".into(),
            ));
        }
        distinct("convergence.rkc", &c.rkc.iter().map(|v| v.0).collect::<Vec<_>>(), |v| {
            v.to_bits()
        })?;
        distinct(
            "convergence.shear_rkc",
            &c.shear_rkc.iter().map(|v| v.0).collect::<Vec<_>>(),
            |v| v.to_bits(),
        )?;
        if !c.shear_rkc.is_empty() && !self.model.0.contains(&Model::Rd) {
            return Err((
                "convergence.shear_rkc",
                "RKC shears RD, and this study has no RD branch".into(),
            ));
        }
        distinct(
            "convergence.rkc_tolerance",
            &c.rkc_tolerance.iter().map(|v| v.0).collect::<Vec<_>>(),
            |v| v.to_bits(),
        )?;
        if !(c.rkc.is_empty() && c.rkc_tolerance.is_empty())
            && (self.relax.is_none() || !self.model.0.contains(&Model::Rd))
        {
            return Err((
                "convergence.rkc",
                "RKC relaxes RD snapshots, and this study has no RD relaxations".into(),
            ));
        }
        if self.relax.is_none() && !c.shear {
            return Err((
                "convergence.shear",
                "is false and there is no relax section: nothing would be run at the other steps".into(),
            ));
        }
        for dt in &c.dt {
            if let Some(r) = &self.relax {
                for &model in &self.model.0 {
                    let conflict =
                        defaults::relax_conflict(model, dt.0, r.floor.0, r.fit_max.0, r.time_limit.0, r.early_stop);
                    if let Some((_, msg)) = conflict {
                        return Err(("convergence.dt", format!("at dt = {}: {msg}", show_f64(dt.0))));
                    }
                }
            }
            for gdot in self.grid.rates() {
                if c.shear && self.shear.sample_every.0 < gdot * dt.0 {
                    return Err((
                        "convergence.dt",
                        format!(
                            "{}: one step's strain at gdot = {} exceeds shear.sample_every = {}",
                            show_f64(dt.0),
                            show_f64(gdot),
                            show_f64(self.shear.sample_every.0)
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}
