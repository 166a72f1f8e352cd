//! The convergence section's stages (work-precision runs): the same snapshots relaxed,
//! and the same equilibrated state sheared, at each step, RKC bound and tolerance.

use super::super::build::{relax_stage, shear_input, shear_stage};
use super::super::spec::{IntegratorName, MaxStep, Numerics, Pipeline, Relax, RelaxTolerance, ShearTolerance};
use super::{Branch, DtRuns, Graph, Kind};
use crate::engine::key::Param;
use crate::physics::Model;
use crate::physics::dynamics::Integrator;

impl Graph {
    /// The work-precision runs of branch `b` at each step of the convergence section: the
    /// same snapshots relaxed, and the same equilibrated state sheared, at that dt.
    pub(super) fn convergence(&mut self, p: &Pipeline, b: &Branch, tag: &str) -> Vec<DtRuns> {
        let Some(c) = &p.convergence else { return Vec::new() };
        let start = *b.preparation.last().expect("a branch is prepared");
        let at_steps = std::rc::Rc::clone(&self.at_steps);
        let mut out = Vec::new();
        // Without steps of its own, the section runs at the study's dt (the reference).
        let own = [p.dt];
        let steps = if c.dt.is_empty() { &own[..] } else { &c.dt[..] };
        for dt in steps.iter().map(|d| d.0) {
            if dt == p.dt.0 {
                out.push(DtRuns {
                    dt,
                    integrator: Integrator::Heun,
                    shear: if c.shear { b.snapshots.clone() } else { Vec::new() },
                    relaxations: b.relaxations.clone(),
                });
                continue;
            }
            let at = at_steps
                .iter()
                .find(|q| q.dt.0 == dt)
                .expect("a pipeline for every convergence step");
            let mut shear = Vec::new();
            if c.shear {
                let strain = p.shear.strain.0;
                let input =
                    shear_input(at, Kind::Snapshot, start, b.model, b.gdot, strain).param("index", Param::U64(1));
                let label = format!("converge shear dt={dt} {tag}");
                let mut stage = shear_stage(at, Kind::Snapshot, input, b.model, b.n, b.gdot, strain, label);
                stage.optional = true;
                shear.push(self.add(stage));
            }
            let relaxations = match &p.relax {
                Some(r) => (b.snapshots.iter().enumerate())
                    .map(|(k, &snap)| {
                        let label = format!("converge relax dt={dt} snapshot {}/{} {tag}", k + 1, b.snapshots.len());
                        let mut stage = relax_stage(at, r, snap, b.model, b.n, label);
                        stage.optional = true;
                        self.relaxation(at, r, stage)
                    })
                    .collect(),
                None => Vec::new(),
            };
            out.push(DtRuns {
                dt,
                integrator: Integrator::Heun,
                shear,
                relaxations,
            });
        }
        if let (Some(r), Model::Rd) = (&p.relax, b.model) {
            for max_step in c.rkc.iter().map(|m| m.0) {
                out.push(self.rkc_runs(p, r, b, RkcRelax::Schedule(max_step), tag));
            }
            for tolerance in c.rkc_tolerance.iter().map(|t| t.0) {
                out.push(self.rkc_runs(p, r, b, RkcRelax::Controlled(tolerance), tag));
            }
        }
        if b.model == Model::Rd {
            for tolerance in c.shear_rkc.iter().map(|t| t.0) {
                out.push(self.rkc_shear_runs(p, b, tolerance, tag));
            }
        }
        out
    }

    /// The branch's steady shear run again by error-controlled RKC at `tolerance`, from
    /// the state its snapshots start from, in as many snapshots, each relaxed as the
    /// study's own are.
    fn rkc_shear_runs(&mut self, p: &Pipeline, b: &Branch, tolerance: f64, tag: &str) -> DtRuns {
        let at = Pipeline {
            numerics: Numerics {
                shear_integrator: IntegratorName::Rkc,
                shear_tolerance: Some(ShearTolerance(tolerance)),
                shear_max_step: None,
                ..p.numerics
            },
            ..p.clone()
        };
        let mut parent = *b.preparation.last().expect("a branch is prepared");
        let (count, strain) = (b.snapshots.len(), p.shear.snapshot_every.0);
        let mut shear = Vec::new();
        let mut relaxations = Vec::new();
        for k in 1..=count {
            let input =
                shear_input(&at, Kind::Snapshot, parent, b.model, b.gdot, strain).param("index", Param::U64(k as u64));
            let label = format!("converge shear rkc tolerance={tolerance:e} snapshot {k}/{count} {tag}");
            let mut stage = shear_stage(&at, Kind::Snapshot, input, b.model, b.n, b.gdot, strain, label);
            stage.optional = true;
            parent = self.add(stage);
            shear.push(parent);
            if let Some(r) = &p.relax {
                let label = format!("converge relax rkc-sheared tolerance={tolerance:e} snapshot {k}/{count} {tag}");
                let mut stage = relax_stage(p, r, parent, b.model, b.n, label);
                stage.optional = true;
                relaxations.push(self.relaxation(p, r, stage));
            }
        }
        DtRuns {
            dt: p.dt.0,
            integrator: at.numerics.shear_integrator(),
            shear,
            relaxations,
        }
    }

    /// The branch's snapshots relaxed by RKC with steps up to `max_step`.
    fn rkc_runs(&mut self, p: &Pipeline, r: &Relax, b: &Branch, how: RkcRelax, tag: &str) -> DtRuns {
        let (max_step, relax_tolerance, name) = match how {
            RkcRelax::Schedule(m) => (Some(MaxStep(m)), None, format!("max_step={m}")),
            RkcRelax::Controlled(t) => (None, Some(RelaxTolerance(t)), format!("tolerance={t:e}")),
        };
        let at = Pipeline {
            numerics: Numerics {
                integrator: IntegratorName::Rkc,
                max_step,
                relax_tolerance,
                ..p.numerics
            },
            ..p.clone()
        };
        let relaxations = (b.snapshots.iter().enumerate())
            .map(|(k, &snap)| {
                let label = format!(
                    "converge relax rkc {name} snapshot {}/{} {tag}",
                    k + 1,
                    b.snapshots.len()
                );
                let mut stage = relax_stage(&at, r, snap, b.model, b.n, label);
                stage.optional = true;
                self.relaxation(&at, r, stage)
            })
            .collect();
        DtRuns {
            dt: p.dt.0,
            integrator: at.numerics.relax_integrator(),
            shear: Vec::new(),
            relaxations,
        }
    }
}

/// How a convergence section's RKC relaxations step: on the time schedule up to a bound
/// (tau_0), or by error control at a tolerance.
#[derive(Clone, Copy)]
enum RkcRelax {
    Schedule(f64),
    Controlled(f64),
}

/// The pipeline with its dt replaced by each convergence step other than its own.
pub(super) fn at_steps(p: &Pipeline) -> Vec<Pipeline> {
    let steps = p.convergence.iter().flat_map(|c| c.dt.iter());
    steps
        .filter(|dt| dt.0 != p.dt.0)
        .map(|&dt| Pipeline { dt, ..p.clone() })
        .collect()
}
