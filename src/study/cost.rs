//! What a study's stages cost before they run, in the currency both integrators share:
//! force evaluations x N (Heun takes two per step, RKC as many as its stages and its
//! rejected steps need), turned into core-seconds at a rate per method (Heun RD, Heun CD,
//! RKC RD), each measured from the study's own finished stages when it has some, else
//! from the store's other finished Heun stages (other studies', or this study's under an
//! older stage version: a relaxation costs about what it did before a version bump), else
//! the documented default below.
//!
//! What an unfinished stage will take is also learnt from the store: an RKC shear's
//! evaluations per unit of dt from finished RKC shears at the same rate and tolerance, a
//! relaxation's length from the finished relaxations of its model at the nearest N and
//! density (scaled to its density as tau ~ (phi_J - phi)^-beta), and an RKC relaxation's
//! evaluations per unit from finished ones. Each falls back on a default (for lengths,
//! the shipped studies' table, then a flat guess), and the plan says which was used.

mod lengths;
mod partial;
mod relax_rate;
mod shear_table;
use lengths::nearest_length;
pub use lengths::{LengthSource, RELAX_TIME_TABLE};
pub use relax_rate::RKC_RELAX_PER_UNIT;
pub use shear_table::{RKC_SHEAR_N_FACTOR, RKC_SHEAR_PER_UNIT};
use shear_table::{default_shear_per_unit, n_factor};

use super::build::KEYLESS_SEGMENT_STEPS;
use super::graph::{RELAX_TIME_GUESS, Stage, Work};
use super::payload::{self, Payload};
use super::stage::EXTENDED;
use crate::engine::store::Manifest;
use crate::engine::{Key, StageStatus, Store};
use crate::physics::Model;
use crate::physics::dynamics::Integrator;

/// Defaults, in force evaluations x N per core-second, measured on the project's 2-core
/// machine (one thread) on 2026-12-20: `jampipe bench` (phi = 0.83, gdot = 1e-5, work
/// 2e8) gave Heun RD 4.3e7 to 5.2e7 at N = 4096 and 65536 (4.5e7 to 6.1e7 with work
/// 4e7, N = 1024 to 65536), error-controlled RKC 3.8e7 to 5.1e7, CD 2.2e7; `jampipe relax`
/// of a state of N = 4096 at phi = 0.83 sheared at 1e-4 (floor 1e-13): Heun 4.65e7, RKC
/// 3.9e7 (CPU time). The same machine has run 1.6x slower on other days (README,
/// "Performance"), so these are the lower ends; a study's own finished stages replace them.
/// RKC shear: 2.7e7 to 3.8e7 per user-second at N = 1024 to 65536, gdot = 1e-5 to 1e-7,
/// measured beside three other runs on the 2 cores (the protocol of
/// [`RKC_SHEAR_N_FACTOR`], 2026-12-25; 3.1e7 at N = 65536, 1e-6), and `plan` read 3.6e7
/// and 3.7e7 from the stored shears of rkc-relax-near-jamming.yaml and
/// rkc-shear-norm-16384.yaml: 3.5e7 (it was 4.0e7, from a quiet machine's bench). RKC
/// relaxations: `plan` read 2.8e7 from paper-4096.yaml's 96 (N = 1024 and 4096, phi =
/// 0.836-0.840) and 3.0e7 from rkc-relax-near-jamming.yaml's (N = 1024): 3.0e7 (it was
/// 3.9e7, one relaxation of N = 4096 at phi = 0.83).
pub const HEUN_RD_RATE: f64 = 4.5e7;
pub const HEUN_RD_RELAX_RATE: f64 = 4.5e7;
pub const HEUN_CD_RATE: f64 = 2.2e7;
pub const RKC_RD_RATE: f64 = 3.5e7;
pub const RKC_RD_RELAX_RATE: f64 = 3.0e7;

/// How a number was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// The study's own finished stages.
    Store,
    /// Other finished stages in the store (other studies', or older versions of this one's).
    Elsewhere,
    Default,
}

impl Source {
    pub fn name(self) -> &'static str {
        match self {
            Source::Store => "from the store",
            Source::Elsewhere => "from other studies' stages in the store",
            Source::Default => "default",
        }
    }
}

/// The Heun method of a stored stage, from its manifest (None for RKC, whose work is
/// counted in its payload, and for stages that integrate nothing).
fn heun_method(kind: &str, model: Model, integrator: Option<&str>) -> Option<Method> {
    match (kind, model, integrator) {
        (_, _, Some(i)) if i != "heun" => None,
        ("snapshot" | "equilibrate" | "relax", Model::Cd, _) => Some(Method::HeunCd),
        ("snapshot" | "equilibrate", Model::Rd, _) => Some(Method::HeunRd),
        ("relax", Model::Rd, _) => Some(Method::HeunRdRelax),
        _ => None,
    }
}

/// The methods whose rates are told apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    HeunRd,
    HeunRdRelax,
    HeunCd,
    RkcRd,
    RkcRdRelax,
}

impl Method {
    pub const ALL: [Method; 5] = [
        Method::HeunRd,
        Method::HeunRdRelax,
        Method::HeunCd,
        Method::RkcRd,
        Method::RkcRdRelax,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Method::HeunRd => "heun rd shear",
            Method::HeunRdRelax => "heun rd relax",
            Method::HeunCd => "heun cd",
            Method::RkcRd => "rkc rd shear",
            Method::RkcRdRelax => "rkc rd relax",
        }
    }

    fn default_rate(self) -> f64 {
        match self {
            Method::HeunRd => HEUN_RD_RATE,
            Method::HeunRdRelax => HEUN_RD_RELAX_RATE,
            Method::HeunCd => HEUN_CD_RATE,
            Method::RkcRd => RKC_RD_RATE,
            Method::RkcRdRelax => RKC_RD_RELAX_RATE,
        }
    }

    /// Whether Heun's two evaluations per step count its work.
    fn heun(self) -> bool {
        matches!(self, Method::HeunRd | Method::HeunRdRelax | Method::HeunCd)
    }

    /// The method of a simulation stage (None for init and analyses).
    pub fn of(s: &Stage) -> Option<Method> {
        let (model, integrator, relax) = match &s.work {
            Work::Shear { model, integrator, .. } => (*model, *integrator, false),
            Work::Relax { model, settings, .. } => (*model, settings.integrator, true),
            _ => return None,
        };
        Some(match (model, integrator, relax) {
            (Model::Cd, _, _) => Method::HeunCd,
            (Model::Rd, Integrator::Heun, false) => Method::HeunRd,
            (Model::Rd, Integrator::Heun, true) => Method::HeunRdRelax,
            (Model::Rd, _, false) => Method::RkcRd,
            (Model::Rd, _, true) => Method::RkcRdRelax,
        })
    }
}

/// One stage's expected cost.
#[derive(Clone, Copy, Debug)]
pub struct StageCost {
    /// Force evaluations x N, all of the stage.
    pub evaluations: f64,
    /// Whether they were counted (a finished stage) rather than expected.
    pub known: bool,
    pub method: Option<Method>,
}

/// What the store teaches about a study's stages.
pub struct Costs {
    /// Per method: evaluations x N per core-second and where the rate came from.
    pub rates: Vec<(Method, f64, Source)>,
    /// Finished relaxations: (model, N, phi, time in tau_0, how an RKC one stepped and
    /// its evaluations per unit).
    relaxations: Vec<(Model, usize, f64, f64, Option<(Integrator, f64)>)>,
    /// Finished RKC shears: (kind, N, gdot, tolerance, evaluations per unit).
    shears: Vec<(super::Kind, usize, f64, f64, f64)>,
    /// How many relaxation lengths were guessed from each source, in the order of
    /// [`LengthSource::ALL`].
    pub relax_guesses: std::cell::Cell<[usize; 4]>,
    /// Checkpointed relaxations' own expected lengths (units of dt), from their decay.
    partial: std::collections::HashMap<Key, f64>,
}

/// Stages read per method for their counted evaluations (a shear's payload holds its
/// state: a few suffice for a rate).
const SAMPLED: usize = 8;

impl Costs {
    /// Learns from the finished stages of `stages` in `store`.
    pub fn learn(stages: &[(StageStatus, &Stage)], store: &Store) -> Costs {
        let mut costs = Costs {
            rates: Vec::new(),
            relaxations: Vec::new(),
            shears: Vec::new(),
            relax_guesses: Default::default(),
            partial: partial::partial_lengths(stages, store),
        };
        let mut timed: Vec<(Method, f64, f64)> = Vec::new();
        for (st, s) in stages {
            let (StageStatus::Done { .. }, Some(method)) = (st, Method::of(s)) else {
                continue;
            };
            let Some(m) = store.manifest(&s.key) else { continue };
            let units = m.particle_steps as f64 / s.n.max(1) as f64;
            let heun = method.heun();
            let sampled = timed.iter().filter(|t| t.0 == method).count() < SAMPLED;
            // An RKC extension's record counts the whole relaxation's evaluations, its CPU
            // time only its own: it gives neither a rate (it read 2.4x high) nor a count
            // per unit, so its payload is not read.
            let extension = matches!(s.work, Work::Relax { extends: Some(_), .. });
            let counted = if heun || extension || !(sampled || matches!(s.work, Work::Relax { .. })) {
                None
            } else {
                evaluations_of(store, s)
            };
            // A relaxation's length from the stage that ended it: not from one that only
            // took over a finished record (no steps), nor from one cut at its limit.
            if let Work::Relax { model, settings, .. } = &s.work {
                let span =
                    span_of(store, &m).filter(|&(start, stop)| units > 0.0 && start + units * settings.dt < stop);
                if let Some((start, _)) = span {
                    let time = start + units * settings.dt;
                    // None for an extension (its evaluations are not counted, above).
                    let per_unit = counted.map(|e| (settings.integrator, e / units.max(1.0)));
                    costs.relaxations.push((*model, s.n, phi_of(s), time, per_unit));
                }
            }
            if let (Work::Shear { gdot, integrator, .. }, Some(e)) = (&s.work, counted)
                && let Integrator::RkcControlled { tolerance, .. } = integrator
            {
                costs.shears.push((s.kind, s.n, *gdot, *tolerance, e / units.max(1.0)));
            }
            let work = match (heun, counted) {
                (true, _) => Some(2.0 * m.particle_steps as f64),
                (false, Some(e)) => Some(e * s.n as f64),
                (false, None) => None,
            };
            if let (Some(w), true) = (work, m.cpu_seconds > 0.0 && m.resumed_particle_steps == 0) {
                timed.push((method, w, m.cpu_seconds));
            }
        }
        let elsewhere = costs.learn_elsewhere(stages, store);
        let rate = |timed: &[(Method, f64, f64)], method| {
            let (w, c) = (timed.iter())
                .filter(|t| t.0 == method)
                .fold((0.0, 0.0), |(w, c), t| (w + t.1, c + t.2));
            (c > 0.0).then(|| w / c)
        };
        for method in Method::ALL {
            costs
                .rates
                .push(match (rate(&timed, method), rate(&elsewhere, method)) {
                    (Some(r), _) => (method, r, Source::Store),
                    (None, Some(r)) => (method, r, Source::Elsewhere),
                    (None, None) => (method, method.default_rate(), Source::Default),
                });
        }
        costs
    }

    /// What the store's other finished stages (other studies', as other pipelines made
    /// them) tell: relaxation lengths and RKC shears' evaluations per unit, read from their
    /// manifests (labels and parameters; a plan's estimate, no result) and, for a few RKC
    /// shears, their payloads. Returns their Heun stages' timings (method, evaluations x N,
    /// CPU seconds) for the methods a study has not timed itself yet: a study rerun after
    /// a relaxation's version changed, say, whose old relaxations cost what the new will.
    fn learn_elsewhere(&mut self, stages: &[(StageStatus, &Stage)], store: &Store) -> Vec<(Method, f64, f64)> {
        let own: std::collections::HashSet<crate::engine::Key> = stages.iter().map(|(_, s)| s.key).collect();
        let mut sampled: std::collections::HashMap<(u64, u64, u64), usize> = Default::default();
        let mut timed = Vec::new();
        for key in store.object_keys().into_iter().filter(|k| !own.contains(k)) {
            let Some(m) = store.manifest(&key) else { continue };
            let word = |name: &str| {
                m.label
                    .split_whitespace()
                    .find_map(|w| w.strip_prefix(name)?.parse::<f64>().ok())
            };
            let param = |name: &str| m.params.get(name).and_then(|v| v.as_f64());
            let (Some(n), Some(phi), Some(dt)) = (word("n="), word("phi="), param("dt")) else {
                continue;
            };
            let model = match m.params.get("model").and_then(|v| v.as_str()) {
                Some("cd") => Model::Cd,
                _ => Model::Rd,
            };
            let units = m.particle_steps as f64 / n.max(1.0);
            let rkc = m.params.get("integrator").and_then(|v| v.as_str());
            if let Some(method) = heun_method(&m.kind, model, rkc)
                && m.cpu_seconds > 0.0
                && m.resumed_particle_steps == 0
            {
                timed.push((method, 2.0 * m.particle_steps as f64, m.cpu_seconds));
            }
            match (m.kind.as_str(), rkc) {
                // Relaxations that ended, not cut at their limit; an extension's own part
                // starts where its parent stopped. Without extensions a rerun of a study near
                // phi_J under new relaxation keys (another step bound) was priced from
                // the few that ended within the first limit: 2.7x short for paper-4096.
                ("relax", _) if units > 0.0 => {
                    let Some((start, stop)) = span_of(store, &m) else {
                        continue;
                    };
                    let time = start + units * dt;
                    if time < stop {
                        self.relaxations.push((model, n as usize, phi, time, None))
                    }
                }
                // Only shears of today's error norm: an older key's tolerance meant another.
                ("snapshot" | "equilibrate", Some("rkc2_error_controlled")) if m.params.contains_key("error_norm") => {
                    let (Some(gdot), Some(tolerance)) = (param("gdot"), param("tolerance")) else {
                        continue;
                    };
                    let count = sampled
                        .entry((n as u64, gdot.to_bits(), tolerance.to_bits()))
                        .or_default();
                    if *count >= SAMPLED {
                        continue;
                    }
                    let evaluations = match payload::load(store, &key) {
                        Ok(Some(Payload::Shear { force_evaluations, .. })) => force_evaluations,
                        _ => None,
                    };
                    if let Some(e) = evaluations {
                        let kind = if m.kind == "snapshot" {
                            super::Kind::Snapshot
                        } else {
                            super::Kind::Equilibrate
                        };
                        self.shears
                            .push((kind, n as usize, gdot, tolerance, e as f64 / units.max(1.0)));
                        *count += 1;
                    }
                }
                _ => {}
            }
        }
        timed
    }

    /// The rate of `method` (evaluations x N per core-second).
    pub fn rate(&self, method: Method) -> f64 {
        self.rates
            .iter()
            .find(|r| r.0 == method)
            .map_or(method.default_rate(), |r| r.1)
    }

    /// A stage's cost: counted when it is finished (`done_units`, a manifest's
    /// particle-steps / N), else expected.
    pub fn of(&self, s: &Stage, done_units: Option<f64>) -> StageCost {
        let method = Method::of(s);
        let n = s.n as f64;
        let (units, known) = self.units(s, done_units);
        let per_unit = match (&s.work, method) {
            (_, None) => 0.0,
            (_, Some(m)) if m.heun() => 2.0,
            (Work::Relax { settings, .. }, _) => self.rkc_relax_per_unit(settings.integrator),
            (
                Work::Shear {
                    gdot,
                    integrator: Integrator::RkcControlled { tolerance, .. },
                    ..
                },
                _,
            ) => self.rkc_shear_per_unit(s.kind, s.n, *gdot, *tolerance),
            _ => 2.0,
        };
        // Heun's shear takes two evaluations per step, known in advance; RKC's and a
        // relaxation's length are expected until they have run.
        let fixed = matches!(s.work, Work::Shear { .. }) && method.is_some_and(Method::heun);
        StageCost {
            evaluations: units * per_unit * n,
            known: done_units.is_some() || (known && fixed),
            method,
        }
    }

    /// A stage's length in units of dt (its steps, RKC's counted in units), and whether it
    /// is known: counted when it is finished (`done_units`), fixed for a shear, expected
    /// for a relaxation from its checkpoint's decay, else from the store's lengths.
    pub fn units(&self, s: &Stage, done_units: Option<f64>) -> (f64, bool) {
        match (done_units, &s.work) {
            (Some(u), _) => (u, true),
            (None, Work::Relax { .. }) if self.partial.contains_key(&s.key) => (self.partial[&s.key], false),
            (
                None,
                Work::Relax {
                    settings,
                    model,
                    extends,
                    ..
                },
            ) => {
                let time = self.relax_time(*model, s.n, phi_of(s)).min(settings.time_limit) - extends.unwrap_or(0.0);
                ((time.max(0.0) / settings.dt).floor(), false)
            }
            (None, _) => (s.steps() as f64, true),
        }
    }

    /// Core-seconds of a stage's cost at its method's rate.
    pub fn seconds(&self, c: &StageCost) -> f64 {
        c.method.map_or(0.0, |m| c.evaluations / self.rate(m))
    }

    /// The expected length (tau_0) of a relaxation of `model` with `n` disks at `phi`: the
    /// mean of the store's finished ones at the nearest N and there the nearest density,
    /// else of [`RELAX_TIME_TABLE`]'s, scaled from that density to `phi` as the paper's
    /// tau ~ (phi_J - phi)^-beta; else [`RELAX_TIME_GUESS`]. The source is counted in
    /// `relax_guesses`.
    fn relax_time(&self, model: Model, n: usize, phi: f64) -> f64 {
        let stored: Vec<(usize, f64, f64)> = (self.relaxations.iter())
            .filter(|r| r.0 == model)
            .map(|r| (r.1, r.2, r.3))
            .collect();
        let table: Vec<(usize, f64, f64)> = (RELAX_TIME_TABLE.iter())
            .filter(|r| r.0 == model || model == Model::Cd)
            .map(|r| (r.1, r.2, r.3))
            .collect();
        let (time, source) = match (nearest_length(&stored, n, phi), nearest_length(&table, n, phi)) {
            (Some((t, true)), _) => (t, LengthSource::Store),
            (Some((t, false)), _) => (t, LengthSource::StoreOtherN),
            (None, Some((t, _))) => (t, LengthSource::Table),
            (None, None) => (RELAX_TIME_GUESS, LengthSource::Flat),
        };
        let mut counts = self.relax_guesses.get();
        counts[source as usize] += 1;
        self.relax_guesses.set(counts);
        time
    }

    fn rkc_relax_per_unit(&self, integrator: Integrator) -> f64 {
        let counted: Vec<(Integrator, f64)> = self.relaxations.iter().filter_map(|r| r.4).collect();
        relax_rate::rkc_relax_per_unit(&counted, integrator)
    }

    /// Evaluations per unit of an RKC shear stage of `kind` with `n` disks at `gdot` and
    /// `tolerance`: the mean of the finished ones at both, first of that kind at that N,
    /// then of any kind there (a steady shear's snapshots are no equilibration's
    /// transient), then the same at the nearest N (in log N) scaled to `n` by the
    /// measured growth with N ([`n_factor`]: another N's unscaled would mislead);
    /// otherwise the default table.
    pub fn rkc_shear_per_unit(&self, kind: super::Kind, n: usize, gdot: f64, tolerance: f64) -> f64 {
        let gap = |m: usize| ((m as f64) / (n as f64)).ln().abs();
        for (same_n, same_kind) in [(true, true), (true, false), (false, true), (false, false)] {
            let like = |s: &&(super::Kind, usize, f64, f64, f64)| {
                s.2 == gdot && s.3 == tolerance && (!same_kind || s.0 == kind) && (!same_n || s.1 == n)
            };
            let Some(nearest) = (self.shears.iter().filter(like))
                .min_by(|a, b| gap(a.1).total_cmp(&gap(b.1)))
                .map(|s| s.1)
            else {
                continue;
            };
            let found: Vec<f64> = (self.shears.iter().filter(like))
                .filter(|s| s.1 == nearest)
                .map(|s| s.4)
                .collect();
            let mean = found.iter().sum::<f64>() / found.len() as f64;
            return mean * n_factor(n, gdot) / n_factor(nearest, gdot);
        }
        default_shear_per_unit(n, gdot, tolerance)
    }
}

/// Where a stored relaxation stage took its relaxation over and where it stops at its
/// limit (tau_0): each stage of a chain stops at the first segment end at or past its
/// limit and at least a segment past where it began (an extension begins where its parent
/// stopped, a first stage at 0). The stage's own work is [start, end], end < stop unless
/// the limit cut it.
fn span_of(store: &Store, m: &Manifest) -> Option<(f64, f64)> {
    let number = |m: &Manifest, name: &str| m.params.get(name).and_then(|v| v.as_f64());
    let parent_of = |m: &Manifest| (m.parent.as_deref().and_then(Key::from_hex)).and_then(|k| store.manifest(&k));
    let mut limits = vec![number(m, "time_limit")?];
    let mut at = m.label.contains(EXTENDED).then(|| parent_of(m)).flatten();
    while let Some(p) = at {
        limits.push(number(&p, "time_limit")?);
        at = p.label.contains(EXTENDED).then(|| parent_of(&p)).flatten();
    }
    let dt = number(m, "dt")?;
    let segment = number(m, "segment_steps").map_or(KEYLESS_SEGMENT_STEPS, |s| s as u64);
    let (mut start, mut stop) = (0, 0);
    for &limit in limits.iter().rev() {
        start = stop;
        stop = crate::protocol::relax::limit_stop(limit, dt, segment).max(start + segment);
    }
    Some((start as f64 * dt, stop as f64 * dt))
}

/// The packing fraction of a stage, from its label's "phi=" (every simulation stage names
/// its point there).
fn phi_of(s: &Stage) -> f64 {
    s.label
        .split_whitespace()
        .find_map(|w| w.strip_prefix("phi=")?.parse().ok())
        .unwrap_or(f64::NAN)
}

/// A finished stage's counted force evaluations (None: not counted, or not readable).
fn evaluations_of(store: &Store, s: &Stage) -> Option<f64> {
    match payload::load(store, &s.key).ok()?? {
        Payload::Shear { force_evaluations, .. } => force_evaluations.map(|e| e as f64),
        Payload::Relax(r) | Payload::Unfinished { record: r, .. } => r.force_evaluations.map(|e| e as f64),
        _ => None,
    }
}
