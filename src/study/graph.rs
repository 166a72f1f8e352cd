//! Expansion of a pipeline file into its stage graph: init -> equilibrate (one per rung of
//! the rate ladder, then the grid rate) -> snapshot 1 -> snapshot 2 -> ..., a relaxation
//! from every snapshot, an analyze stage per point over its seeds' snapshots and
//! relaxations, and one fit stage over the points.
//!
//! The steady shear is the chain of snapshot stages: snapshot k continues snapshot k - 1
//! for one snapshot interval. Its key depends on k and on what came before it, never on
//! how many snapshots follow, so lengthening the shear reuses every existing snapshot.

use super::build::{
    extension_limits, extension_stage, first_stop, fit_stage, fit_window, relax_stage, shear_input, shear_stage,
};
use super::point::{Method, PointId};
use super::spec::{Model, Pipeline, Relax};
use crate::engine::key::{Key, KeyInput, Param};
use crate::physics::dynamics::Integrator;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

pub use super::stage::{Kind, RELAX_TIME_GUESS, Stage, Work};

mod converge;
use converge::at_steps;

/// One steady shear of the grid: a (model, n, phi, gdot, seed) and its stages.
#[derive(Clone, Debug)]
pub struct Branch {
    pub model: Model,
    pub n: usize,
    pub phi: f64,
    pub gdot: f64,
    pub seed: u64,
    /// Init and the equilibrate stages, in order.
    pub preparation: Vec<Key>,
    /// Snapshot stages 1..K, in order: together the steady shear.
    pub snapshots: Vec<Key>,
    /// One relaxation per snapshot, in the same order (empty without a relax section).
    pub relaxations: Vec<Key>,
    /// The work-precision runs, one per step of the convergence section, in its order.
    pub convergence: Vec<DtRuns>,
}

/// A branch's runs at one time step of a work-precision study: its snapshots relaxed
/// again and its steady shear run again, both at `dt`. At the study's own dt these are
/// the branch's relaxations and snapshot chain themselves.
#[derive(Clone, Debug)]
pub struct DtRuns {
    pub dt: f64,
    /// Heun at `dt`; RKC with the study's dt as its unit for the relaxations
    /// (`Integrator::Rkc`), or error-controlled for the shear and its own snapshots'
    /// relaxations (`Integrator::RkcControlled`).
    pub integrator: Integrator,
    /// The steady shear over the study's strain (the snapshot chain at the study's dt, one
    /// stage otherwise); empty when the section leaves out the shear.
    pub shear: Vec<Key>,
    /// One relaxation per snapshot of the branch (empty without a relax section).
    pub relaxations: Vec<Key>,
}

/// A point of the grid: its branches (one per seed) and its analyze stage.
#[derive(Clone, Debug)]
pub struct Point {
    pub id: PointId,
    /// Positions in [`Graph::branches`], in seed order.
    pub branches: Vec<usize>,
    pub analysis: Key,
}

/// The stages of a pipeline, parents before children, each once.
#[derive(Debug)]
pub struct Graph {
    pub stages: Vec<Stage>,
    index: HashMap<Key, usize>,
    pub branches: Vec<Branch>,
    /// The points in grid order (model x n x phi x gdot).
    pub points: Vec<Point>,
    /// The stage of the fits across the points.
    pub fits: Key,
    /// The pipeline at each convergence step other than its own dt, made once for every
    /// branch to build its runs from (shared: the builders borrow it while stages are added).
    at_steps: std::rc::Rc<Vec<Pipeline>>,
}

impl Graph {
    pub fn get(&self, key: &Key) -> Option<&Stage> {
        self.position(key).map(|i| &self.stages[i])
    }

    /// The stages of the relaxation whose last stage is `last`: its first and those that
    /// extend it, in that order.
    pub fn relaxation_stages(&self, last: &Key) -> Vec<Key> {
        let mut chain = vec![*last];
        while let Some(parent) = chain.last().and_then(|k| self.get(k)).and_then(|s| s.extends()) {
            chain.push(parent);
        }
        chain.reverse();
        chain
    }

    /// Where a stage is in [`Graph::stages`].
    pub fn position(&self, key: &Key) -> Option<usize> {
        self.index.get(key).copied()
    }

    /// Expands the grid (model x n x phi x gdot x seed, in that order), each point with
    /// the pipeline's seeds and snapshots.
    pub fn expand(p: &Pipeline) -> Graph {
        Graph::expand_sized(p, &Size::pilots(p))
    }

    /// As [`Graph::expand`], point i (in grid order) with `sizes[i]` seeds and snapshots
    /// per seed: the pipeline's seeds first, then the next unused seed numbers above them.
    /// A point's stages for a larger size include those for a smaller one (snapshot keys do
    /// not depend on how many follow), so a point extended by `targets` reuses its pilot.
    pub fn expand_sized(p: &Pipeline, sizes: &[Size]) -> Graph {
        let mut g = Graph {
            stages: Vec::new(),
            index: HashMap::new(),
            branches: Vec::new(),
            points: Vec::new(),
            fits: Key([0; 32]),
            at_steps: std::rc::Rc::new(at_steps(p)),
        };
        for (id, size) in point_ids(p).into_iter().zip(sizes) {
            let first = g.branches.len();
            for seed in size.seed_numbers(p) {
                let b = g.branch(p, id, seed, size.snapshots);
                g.branches.push(b);
            }
            let point = g.point(p, id, first..g.branches.len());
            g.points.push(point);
        }
        g.fits = g.add(fit_stage(p, g.points.iter().map(|pt| pt.analysis).collect()));
        g
    }

    /// The analyze stage of a point over the branches `members`.
    fn point(&mut self, p: &Pipeline, id: PointId, members: std::ops::Range<usize>) -> Point {
        let branches: Vec<&Branch> = self.branches[members.clone()].iter().collect();
        let parents: Vec<Key> = branches
            .iter()
            .flat_map(|b| b.snapshots.iter().chain(&b.relaxations).copied())
            .collect();
        let snapshot_strain = match branches[0].snapshots.first().and_then(|k| self.get(k)).map(|s| &s.work) {
            Some(Work::Shear { gdot, dt, steps, .. }) => *steps as f64 * gdot * dt,
            _ => 0.0,
        };
        let window = fit_window(p);
        let mut input = KeyInput::with_parents(Kind::Analyze.name(), Kind::Analyze.version(), parents);
        if let Some(w) = &window {
            input = input
                .param("fit_max", Param::F64(w.p_max))
                .param("min_points", Param::U64(w.min_points as u64));
        }
        let seeds: Vec<u64> = branches.iter().map(|b| b.seed).collect();
        let stage = Stage {
            kind: Kind::Analyze,
            key: input.key(),
            input,
            work: Work::Analyze {
                id,
                method: Method {
                    snapshot_strain,
                    dt: p.dt.0,
                    window,
                    first_stop: p.relax.as_ref().and_then(|r| first_stop(p, r)),
                },
                seeds,
                snapshots: branches[0].snapshots.len(),
                relaxations: p.relax.is_some(),
            },
            n: 0,
            label: format!("analyze {id}"),
            optional: false,
        };
        Point {
            id,
            branches: members.collect(),
            analysis: self.add(stage),
        }
    }

    fn add(&mut self, stage: Stage) -> Key {
        let key = stage.key;
        if !self.index.contains_key(&key) {
            self.index.insert(key, self.stages.len());
            self.stages.push(stage);
        }
        key
    }

    fn branch(&mut self, p: &Pipeline, id: PointId, seed: u64, count: u64) -> Branch {
        let PointId { model, n, phi, gdot } = id;
        let tag = format!("{id} seed={seed}");
        let init = KeyInput::new(Kind::Init.name(), Kind::Init.version(), None)
            .param("n", Param::U64(n as u64))
            .param("phi", Param::F64(phi))
            .param("seed", Param::U64(seed));
        let mut parent = self.add(Stage {
            kind: Kind::Init,
            key: init.key(),
            input: init,
            work: Work::Init { n, phi },
            n,
            label: format!("init n={n} phi={phi} seed={seed}"),
            optional: false,
        });
        let mut preparation = vec![parent];
        let mut rates = p.rungs_above(gdot);
        rates.push(gdot);
        if model == Model::Cd {
            // CD from random positions is unstable at dt = 0.2 (the overlaps make its
            // contact damping too fast): it starts from RD's state at the first rate,
            // the same stage an RD branch of this grid point uses.
            let strain = p.shear.start_strain.map_or(p.equilibrate_strain(), |s| s.0);
            let input = shear_input(p, Kind::Equilibrate, parent, Model::Rd, rates[0], strain);
            let label = format!(
                "equilibrate rd n={n} phi={phi} seed={seed} at gdot={:e} from the random start",
                rates[0]
            );
            parent = self.add(shear_stage(
                p,
                Kind::Equilibrate,
                input,
                Model::Rd,
                n,
                rates[0],
                strain,
                label,
            ));
            preparation.push(parent);
        }
        for (i, &rate) in rates.iter().enumerate() {
            let strain = match (i, p.shear.start_strain, model) {
                (0, Some(s), Model::Rd) => s.0,
                _ => p.equilibrate_strain(),
            };
            let input = shear_input(p, Kind::Equilibrate, parent, model, rate, strain);
            let from = match (i, model) {
                (0, Model::Rd) => "the random start".to_string(),
                (0, Model::Cd) => format!("rd at gdot={:e}", rates[0]),
                _ => format!("gdot={:e}", rates[i - 1]),
            };
            let label = format!(
                "equilibrate {} n={n} phi={phi} seed={seed} at gdot={rate:e} from {from}",
                model.name()
            );
            parent = self.add(shear_stage(p, Kind::Equilibrate, input, model, n, rate, strain, label));
            preparation.push(parent);
        }
        let mut snapshots = Vec::new();
        for k in 1..=count {
            let strain = p.shear.snapshot_every.0;
            let input = shear_input(p, Kind::Snapshot, parent, model, gdot, strain).param("index", Param::U64(k));
            let label = format!("snapshot {k}/{count} {tag}");
            parent = self.add(shear_stage(p, Kind::Snapshot, input, model, n, gdot, strain, label));
            snapshots.push(parent);
        }
        let relaxations = match &p.relax {
            Some(r) => snapshots
                .iter()
                .enumerate()
                .map(|(k, &snap)| {
                    let label = format!("relax snapshot {}/{count} {tag}", k + 1);
                    self.relaxation(p, r, relax_stage(p, r, snap, model, n, label))
                })
                .collect(),
            None => Vec::new(),
        };
        let mut b = Branch {
            model,
            n,
            phi,
            gdot,
            seed,
            preparation,
            snapshots,
            relaxations,
            convergence: Vec::new(),
        };
        b.convergence = self.convergence(p, &b, &tag);
        b
    }

    /// Adds relax stage `first` and the stages that extend it past its time limit (see
    /// [`extension_limits`]); returns the last, whose record is the relaxation's.
    fn relaxation(&mut self, p: &Pipeline, r: &Relax, first: Stage) -> Key {
        let (model, n, optional) = match first.work {
            Work::Relax { model, .. } => (model, first.n, first.optional),
            _ => unreachable!("a relaxation starts with a relax stage"),
        };
        let base = first.label.clone();
        let mut from = r.time_limit.0;
        let mut key = self.add(first);
        for limit in extension_limits(r) {
            let label = format!("{base}{} t={limit:e}", super::stage::EXTENDED);
            let mut stage = extension_stage(p, r, key, (model, n), label, (from, limit));
            stage.optional = optional;
            key = self.add(stage);
            from = limit;
        }
        key
    }
}

/// A point's work: its seeds, and the snapshots (each with its relaxation) per seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Size {
    pub seeds: usize,
    pub snapshots: u64,
}

impl Size {
    /// The pipeline's own seeds and snapshots.
    pub fn pilot(p: &Pipeline) -> Size {
        Size {
            seeds: p.seeds.0.len(),
            snapshots: p.snapshots(),
        }
    }

    /// Every point's own seeds and snapshots, in grid order: the pipeline's, or an extra
    /// point's where it names them.
    pub fn pilots(p: &Pipeline) -> Vec<Size> {
        let pilot = Size::pilot(p);
        let extra = p.grid.extra.iter().map(|e| Size {
            seeds: e.seeds.map_or(pilot.seeds, |s| s.0 as usize),
            snapshots: e.strain.map_or(pilot.snapshots, |s| p.snapshots_in(s.0)),
        });
        let product = vec![pilot; p.grid.points().len() - p.grid.extra.len()];
        let one_model: Vec<Size> = product.into_iter().chain(extra).collect();
        p.model.0.iter().flat_map(|_| one_model.iter().copied()).collect()
    }

    /// The seed numbers: the pipeline's, then the smallest numbers not among them.
    pub fn seed_numbers(&self, p: &Pipeline) -> Vec<u64> {
        let mut out: Vec<u64> = p.seeds.0.iter().copied().take(self.seeds).collect();
        let mut next = 0;
        while out.len() < self.seeds {
            if !p.seeds.0.contains(&next) {
                out.push(next);
            }
            next += 1;
        }
        out
    }

    pub fn work(&self) -> f64 {
        self.seeds as f64 * self.snapshots as f64
    }
}

/// The grid's points in grid order (model x (n x phi x gdot, then the extra points)).
pub fn point_ids(p: &Pipeline) -> Vec<PointId> {
    let points = p.grid.points();
    let each_model = |&model: &Model| {
        points
            .iter()
            .map(move |&(n, phi, gdot)| PointId { model, n, phi, gdot })
    };
    p.model.0.iter().flat_map(each_model).collect()
}
