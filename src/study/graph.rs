//! Expansion of a pipeline file into its stage graph: init -> equilibrate (one per rung of
//! the rate ladder, then the grid rate) -> snapshot 1 -> snapshot 2 -> ..., a relaxation
//! from every snapshot, an analyze stage per point over its seeds' snapshots and
//! relaxations, and one fit stage over the points.
//!
//! The steady shear is the chain of snapshot stages: snapshot k continues snapshot k - 1
//! for one snapshot interval. Its key depends on k and on what came before it, never on
//! how many snapshots follow, so lengthening the shear reuses every existing snapshot.

use super::point::{Method, PointId};
use super::spec::{Model, Pipeline, Relax};
use crate::analysis::fit::FitWindow;
use crate::engine::key::{Key, KeyInput, Param};
use crate::protocol::relax::RelaxSettings;
use std::collections::HashMap;

/// The kinds of stage, each with its own version: bump it when what the stage computes
/// changes, and every key below it changes with it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    Init,
    Equilibrate,
    Snapshot,
    Relax,
    /// The analysis of one point over its seeds.
    Analyze,
    /// The fits across the points of a study.
    Fit,
}

impl Kind {
    pub const ALL: [Kind; 6] = [
        Kind::Init,
        Kind::Equilibrate,
        Kind::Snapshot,
        Kind::Relax,
        Kind::Analyze,
        Kind::Fit,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Kind::Init => "init",
            Kind::Equilibrate => "equilibrate",
            Kind::Snapshot => "snapshot",
            Kind::Relax => "relax",
            Kind::Analyze => "analyze",
            Kind::Fit => "fit",
        }
    }

    pub fn version(self) -> u32 {
        match self {
            // 2: the relaxation record gained its list-build count and an optional z_1.
            Kind::Relax => 2,
            _ => 1,
        }
    }
}

/// What a stage computes.
#[derive(Clone, Debug, PartialEq)]
pub enum Work {
    /// Uniformly random positions, seeded from the stage key.
    Init { n: usize, phi: f64 },
    /// Shear the parent's state at `gdot` for `steps` steps, sampling every `sample_steps`.
    Shear {
        model: Model,
        gdot: f64,
        dt: f64,
        /// Disk mass (CD; 0 for RD).
        mass: f64,
        steps: u64,
        sample_steps: u64,
        segment_steps: u64,
        skin: f64,
    },
    /// Relax the parent's state at gdot = 0 (the length is not known in advance).
    Relax {
        model: Model,
        settings: RelaxSettings,
        segment_steps: u64,
    },
    /// Analyse one point from its parents: for each seed in turn, its snapshot stages and
    /// then (with relaxations) its relax stages.
    Analyze {
        id: PointId,
        method: Method,
        seeds: Vec<u64>,
        snapshots: usize,
        relaxations: bool,
    },
    /// Fit across the points, the parents (analyze stages) in grid order.
    Fit { phi_j: f64, dz_max: f64 },
}

/// The skin that stage keys leave out: the value every stage had before skin became a
/// parameter. Frozen, unlike the default (`protocol::defaults::SKIN`), which may be retuned:
/// a key must never stand for results computed with another value.
const KEYLESS_SKIN: f64 = 0.3;
/// The segment length that stage keys leave out, frozen for the same reason.
const KEYLESS_SEGMENT_STEPS: u64 = 10_000;

/// A guess of a relaxation's length for plans, before any has finished.
pub const RELAX_STEPS_GUESS: u64 = 200_000;

#[derive(Clone, Debug)]
pub struct Stage {
    pub kind: Kind,
    pub key: Key,
    pub input: KeyInput,
    pub work: Work,
    /// Particles in the stage's system.
    pub n: usize,
    /// A human-readable name for logs, e.g. "snapshot 3/8 rd n=256 phi=0.83 gdot=1e-4 seed=0".
    pub label: String,
}

impl Stage {
    pub fn parent(&self) -> Option<Key> {
        self.input.parents().first().copied()
    }

    /// Steps this stage integrates (0 for init; for a relaxation, which stops when p has
    /// decayed, a guess: [`RELAX_STEPS_GUESS`] within the time limit).
    pub fn steps(&self) -> u64 {
        match self.work {
            Work::Init { .. } | Work::Analyze { .. } | Work::Fit { .. } => 0,
            Work::Shear { steps, .. } => steps,
            Work::Relax { settings, .. } => RELAX_STEPS_GUESS.min((settings.time_limit / settings.dt) as u64),
        }
    }

    /// Whether [`Stage::steps`] is known in advance (not a guess).
    pub fn steps_known(&self) -> bool {
        !matches!(self.work, Work::Relax { .. })
    }

    /// Work in particle-steps (a guess for a relaxation).
    pub fn particle_steps(&self) -> u64 {
        self.steps() * self.n as u64
    }
}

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
}

impl Graph {
    pub fn get(&self, key: &Key) -> Option<&Stage> {
        self.position(key).map(|i| &self.stages[i])
    }

    /// Where a stage is in [`Graph::stages`].
    pub fn position(&self, key: &Key) -> Option<usize> {
        self.index.get(key).copied()
    }

    /// Expands the grid (model x n x phi x gdot x seed, in that order).
    pub fn expand(p: &Pipeline) -> Graph {
        let mut g = Graph {
            stages: Vec::new(),
            index: HashMap::new(),
            branches: Vec::new(),
            points: Vec::new(),
            fits: Key([0; 32]),
        };
        for &model in &p.model.0 {
            for n in &p.grid.n {
                for phi in &p.grid.phi {
                    for gdot in &p.grid.gdot {
                        let id = PointId {
                            model,
                            n: n.0 as usize,
                            phi: phi.0,
                            gdot: gdot.0,
                        };
                        let first = g.branches.len();
                        for &seed in &p.seeds.0 {
                            let b = g.branch(p, model, id.n, id.phi, id.gdot, seed);
                            g.branches.push(b);
                        }
                        let point = g.point(p, id, first..g.branches.len());
                        g.points.push(point);
                    }
                }
            }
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
                },
                seeds,
                snapshots: branches[0].snapshots.len(),
                relaxations: p.relax.is_some(),
            },
            n: 0,
            label: format!(
                "analyze {} n={} phi={} gdot={:e}",
                id.model.name(),
                id.n,
                id.phi,
                id.gdot
            ),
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

    fn branch(&mut self, p: &Pipeline, model: Model, n: usize, phi: f64, gdot: f64, seed: u64) -> Branch {
        let tag = format!("{} n={n} phi={phi} gdot={gdot:e} seed={seed}", model.name());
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
        });
        let mut preparation = vec![parent];
        let mut rates = p.rungs_above(gdot);
        rates.push(gdot);
        if model == Model::Cd {
            // CD from random positions is unstable at dt = 0.2 (the overlaps make its
            // contact damping too fast): it starts from RD's state at the first rate,
            // the same stage an RD branch of this grid point uses.
            let strain = p.shear.start_strain.map_or(p.shear.equilibrate_strain.0, |s| s.0);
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
                _ => p.shear.equilibrate_strain.0,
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
        let count = p.snapshots();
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
                    self.add(relax_stage(p, r, snap, model, n, label))
                })
                .collect(),
            None => Vec::new(),
        };
        Branch {
            model,
            n,
            phi,
            gdot,
            seed,
            preparation,
            snapshots,
            relaxations,
        }
    }
}

/// The tau_1 fit window of a study's relaxations (None without a relax section).
fn fit_window(p: &Pipeline) -> Option<FitWindow> {
    p.relax.map(|r| FitWindow {
        p_max: r.fit_max.0,
        p_min: 10.0 * r.floor.0,
        min_points: r.min_points.0 as usize,
    })
}

/// The fit stage over the analyze stages `points`, in grid order.
fn fit_stage(p: &Pipeline, points: Vec<Key>) -> Stage {
    let (phi_j, dz_max) = (p.analysis.phi_j.0, p.analysis.dz_max.0);
    let input = KeyInput::with_parents(Kind::Fit.name(), Kind::Fit.version(), points)
        .param("phi_j", Param::F64(phi_j))
        .param("dz_max", Param::F64(dz_max));
    Stage {
        kind: Kind::Fit,
        key: input.key(),
        input,
        work: Work::Fit { phi_j, dz_max },
        n: 0,
        label: "fit across the points".into(),
    }
}

/// The relax stage from snapshot `parent`. The fit settings are analysis, not part of the
/// key, except that an early stop is checked only below fit_max.
fn relax_stage(p: &Pipeline, r: &Relax, parent: Key, model: Model, n: usize, label: String) -> Stage {
    let settings = RelaxSettings {
        model,
        mass: mass_of(p, model),
        dt: p.dt.0,
        skin: p.numerics.skin.0,
        floor: r.floor.0,
        time_limit: r.time_limit.0,
        stall_time: r.stall_time.0,
        fit_max: r.fit_max.0,
        early_stop: r.early_stop,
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
    if r.early_stop {
        input = input
            .param("early_stop", Param::Str("slowest_mode".into()))
            .param("fit_max", Param::F64(settings.fit_max));
    }
    Stage {
        kind: Kind::Relax,
        key: input.key(),
        input,
        work: Work::Relax {
            model,
            settings,
            segment_steps: p.numerics.segment_steps.0,
        },
        n,
        label,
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

/// The key input shared by equilibrate and snapshot stages.
fn shear_input(p: &Pipeline, kind: Kind, parent: Key, model: Model, gdot: f64, strain: f64) -> KeyInput {
    with_model(KeyInput::new(kind.name(), kind.version(), Some(parent)), p, model)
        .param("gdot", Param::F64(gdot))
        .param("dt", Param::F64(p.dt.0))
        .param("strain", Param::F64(strain))
        .param("sample_every", Param::F64(p.shear.sample_every.0))
        .param_unless("skin", Param::F64(p.numerics.skin.0), Param::F64(KEYLESS_SKIN))
        .param_unless(
            "segment_steps",
            Param::U64(p.numerics.segment_steps.0),
            Param::U64(KEYLESS_SEGMENT_STEPS),
        )
}

#[allow(clippy::too_many_arguments)]
fn shear_stage(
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
        },
        n,
        label,
    }
}
