//! `jampipe plan`: the stages of a pipeline, their keys and status, and the work left.

use super::StudyArgs;
use crate::Result;
use crate::engine::Key;
use crate::engine::{StageStatus, Store};
use crate::report::human;
use crate::study::cost::{Costs, LengthSource, Method};
use crate::study::targets::{self, Size};
use crate::study::{Graph, Stage};

/// A dry run: list every stage with its key prefix, status (done, partial with percent,
/// failed, pending) and work in particle-steps (units of dt x N), and the core-hours left
/// at rates measured from the store (or documented defaults). Nothing is computed.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    study: StudyArgs,
    /// Print a JSON array (full keys, kind, status, digest of finished payloads).
    #[arg(long)]
    json: bool,
}

/// The memory of each simulation stage kind at its largest N, and the study's peak against
/// what this machine has (analyses stream their parents: a few MB).
fn print_memory(stages: &[Stage]) {
    let mb = |b: u64| b as f64 / 1e6;
    let mut kinds = Vec::new();
    for kind in crate::study::Kind::ALL {
        let of_kind: Vec<Stage> = stages.iter().filter(|s| s.kind == kind).cloned().collect();
        if let Some((s, bytes)) = super::memory::peak(&of_kind).filter(|(_, b)| *b > 0) {
            kinds.push(format!("{} {:.0} MB (n={})", kind.name(), mb(bytes), s.n));
        }
    }
    let Some((peak, bytes)) = super::memory::peak(stages).filter(|(_, b)| *b > 0) else {
        return;
    };
    let here = super::memory::available().map_or("unknown".to_string(), |b| format!("{:.0} MB", mb(b)));
    println!(
        "memory per stage: {}; peak {:.0} MB ({}), available here {here}",
        kinds.join(", "),
        mb(bytes),
        peak.label
    );
}

pub fn run(args: Args) -> Result<()> {
    let (pipeline, (graph, states), store) = args.study.open_read(false)?;
    let rows: Vec<(StageStatus, &Stage)> = graph
        .stages
        .iter()
        .map(|s| (StageStatus::of(&s.key, &store), s))
        .collect();
    let costs = Costs::learn(&rows, &store);
    if args.json {
        print_json(&rows, &store, &costs);
        return Ok(());
    }
    println!(
        "{:<12}  {:<11}  {:<13}  {:>15}  stage",
        "key", "kind", "status", "particle-steps"
    );
    let mut tally = Tally::default();
    for (st, s) in &rows {
        let (work, known) = tally.add(st, s, &store, &costs);
        println!(
            "{:<12}  {:<11}  {:<13}  {}{:>14}  {}",
            s.key.short(),
            s.kind.name(),
            status_text(st, s),
            if known { " " } else { "~" },
            human(work),
            s.label
        );
        if let StageStatus::Failed(why) = st {
            println!("{:<12}  why: {why}", "");
        }
    }
    let guesses = costs.relax_guesses.get();
    if guesses.iter().sum::<usize>() > 0 {
        let parts: Vec<String> = (LengthSource::ALL.iter().zip(guesses))
            .filter(|(_, k)| *k > 0)
            .map(|(s, k)| format!("{k} {}", s.describe()))
            .collect();
        println!("~ expected relaxation lengths: {}", parts.join("; "));
        if guesses[LengthSource::Flat as usize] > 0 {
            println!("~ nothing is known of some relaxations' lengths: the total below is a lower bound");
        }
    }
    println!(
        "{} stages; work {} particle-steps in all, {} left: about {} force evaluations x N, {}",
        rows.len(),
        human(tally.total),
        human(tally.left),
        human(tally.evaluations_left),
        core_hours(tally.seconds_left)
    );
    let used: Vec<Method> = Method::ALL
        .into_iter()
        .filter(|m| rows.iter().any(|(_, s)| Method::of(s) == Some(*m)))
        .collect();
    let rates: Vec<String> = (costs.rates.iter())
        .filter(|r| used.contains(&r.0))
        .map(|(m, rate, source)| format!("{} {rate:.2e} ({})", m.name(), source.name()))
        .collect();
    if !rates.is_empty() {
        println!("rates in force evaluations x N per core-second: {}", rates.join(", "));
    }
    print_memory(&graph.stages);
    print_targets(&pipeline, &graph, &states, &store, &costs);
    Ok(())
}

/// The work of some stages: all of it and what is left, in particle-steps, and what is
/// left in force evaluations x N and core-seconds.
#[derive(Default)]
struct Tally {
    total: f64,
    left: f64,
    evaluations_left: f64,
    seconds_left: f64,
}

impl Tally {
    /// Adds a stage; returns its work in particle-steps and whether that is known (not a
    /// guessed relaxation length).
    fn add(&mut self, st: &StageStatus, s: &Stage, store: &Store, costs: &Costs) -> (f64, bool) {
        let counted = done_units(st, s, store);
        let (units, known) = costs.units(s, counted);
        let work = units * s.n as f64;
        let done = match st {
            StageStatus::Done { .. } => work,
            StageStatus::Partial { done_steps } => (*done_steps * s.n as u64) as f64,
            _ => 0.0,
        };
        let share_left = if work > 0.0 {
            ((work - done) / work).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let cost = costs.of(s, counted);
        self.total += work;
        self.left += (work - done).max(0.0);
        self.evaluations_left += share_left * cost.evaluations;
        self.seconds_left += share_left * costs.seconds(&cost);
        (work, known)
    }

    /// The stages of point `i` of `graph` (each once).
    fn point(graph: &Graph, i: usize, store: &Store, costs: &Costs) -> Tally {
        let mut tally = Tally::default();
        for key in point_keys(graph, i) {
            let s = graph.get(&key).expect("a point's stage is in its graph");
            tally.add(&StageStatus::of(&key, store), s, store, costs);
        }
        tally
    }

    /// `k` times `other`'s work added to this one, all of it left (stages not yet made).
    fn plus(mut self, other: &Tally, k: f64) -> Tally {
        self.total += k * other.total;
        self.left += k * other.total;
        self.evaluations_left += k * other.evaluations_left;
        self.seconds_left += k * other.seconds_left;
        self
    }

    /// Point `i` of `graph` at `size` (at least its size in `graph`), priced without
    /// making the larger graph: its stages as they are, and each seed and snapshot added
    /// at the mean cost of the point's own, as if pending (the caps may allow millions).
    fn point_at(graph: &Graph, i: usize, size: Size, store: &Store, costs: &Costs) -> Tally {
        let now = Tally::point(graph, i, store, costs);
        let point = &graph.points[i];
        let branches: Vec<&crate::study::graph::Branch> = point.branches.iter().map(|&b| &graph.branches[b]).collect();
        let (seeds, snapshots) = (
            branches.len() as f64,
            branches.first().map_or(0, |b| b.snapshots.len()) as f64,
        );
        if seeds == 0.0 || snapshots == 0.0 {
            return now;
        }
        let pending = |keys: &mut dyn Iterator<Item = Key>| {
            let mut t = Tally::default();
            for key in keys {
                let s = graph.get(&key).expect("a point's stage is in its graph");
                t.add(&StageStatus::Pending, s, store, costs);
            }
            t
        };
        let prep = pending(&mut branches.iter().flat_map(|b| b.preparation.iter().copied()));
        let per_snapshot = pending(&mut branches.iter().flat_map(|b| {
            let relax = b.relaxations.iter().flat_map(|k| graph.relaxation_stages(k));
            b.snapshots.iter().copied().chain(relax)
        }));
        let (s2, k2) = (size.seeds as f64, size.snapshots as f64);
        // New snapshots of the seeds there are, then new seeds with every snapshot.
        let more_snapshots = seeds * (k2 - snapshots).max(0.0) / (seeds * snapshots);
        let more_seeds = (s2 - seeds).max(0.0);
        now.plus(&per_snapshot, more_snapshots + more_seeds * k2 / (seeds * snapshots))
            .plus(&prep, more_seeds / seeds)
    }

    /// "1.2e10 particle-steps (3.4e9 left, about 2.1 core-hours)".
    fn describe(&self) -> String {
        format!(
            "{} particle-steps ({} left, {})",
            human(self.total),
            human(self.left),
            core_hours(self.seconds_left)
        )
    }
}

/// Every stage point `i` of `graph` needs: its branches' preparation, snapshots,
/// relaxations and convergence runs, and its analysis; each once, in graph order.
fn point_keys(graph: &Graph, i: usize) -> Vec<Key> {
    let point = &graph.points[i];
    let mut keys: Vec<Key> = vec![point.analysis];
    for b in point.branches.iter().map(|&b| &graph.branches[b]) {
        keys.extend(b.preparation.iter().chain(&b.snapshots));
        keys.extend(b.relaxations.iter().flat_map(|k| graph.relaxation_stages(k)));
        for runs in &b.convergence {
            keys.extend(&runs.shear);
            keys.extend(runs.relaxations.iter().flat_map(|k| graph.relaxation_stages(k)));
        }
    }
    keys.sort_by_key(|k| graph.position(k));
    keys.dedup();
    keys
}

/// Per point of a pipeline with targets: the pilot's size, the current one and where it
/// stands, and the size its stored errors predict for meeting every target (at
/// 1/sqrt(work), within the caps), or that the caps stop short of it (which targets, and
/// how many relaxations they ask); with the point's work in the pilot, now and at the
/// predicted size, at the plan's rates and expected relaxation lengths.
fn print_targets(
    pipeline: &crate::study::Pipeline,
    graph: &Graph,
    states: &[targets::PointTargets],
    store: &Store,
    costs: &Costs,
) {
    let Some(t) = &pipeline.targets else { return };
    let pilot = Size::pilot(pipeline);
    // Per point: the size its latest errors were measured at, and what they predict.
    let predictions: Vec<Option<(Size, (Size, bool))>> = (states.iter())
        .map(|s| {
            let from = s.measured_at().unwrap_or(s.size);
            // No prediction for a target that cannot be measured: nothing to scale.
            let measurable = !s.reached().is_empty() && !s.reached().iter().any(|r| r.unmeasurable);
            measurable.then(|| (from, targets::predicted(t, pipeline, from, s.reached())))
        })
        .collect();
    let pilot_graph = Graph::expand(pipeline);
    for (i, (point, s)) in graph.points.iter().zip(states).enumerate() {
        let at = |size: Size| {
            format!(
                "{} x {}: {}",
                size.seeds,
                size.snapshots,
                Tally::point_at(graph, i, size, store, costs).describe()
            )
        };
        let prediction = match predictions[i] {
            None if s.reached().iter().any(|r| r.unmeasurable) => "stopped: a target cannot be measured".to_string(),
            None => "no errors yet".to_string(),
            Some((_, (size, false))) => format!("predicted to meet them at {}", at(size)),
            Some((from, (size, true))) => {
                let asked = targets::asked(from, s.reached());
                // The targets that alone ask more than the caps allow.
                let beyond: Vec<&str> = (s.reached().iter())
                    .filter(|r| from.work() * r.factor() > size.work())
                    .map(|r| r.quantity)
                    .collect();
                format!(
                    "the caps stop short: {} at most, where {} {} about {asked:.0} relaxations ({:.1}x)",
                    at(size),
                    beyond.join(" and "),
                    if beyond.len() == 1 { "asks" } else { "ask" },
                    asked / size.work()
                )
            }
        };
        println!(
            "targets {}: pilot {} seeds x {} snapshots ({} particle-steps), now {} x {}: {}, {}; {prediction}",
            point.id,
            pilot.seeds,
            pilot.snapshots,
            human(Tally::point(&pilot_graph, i, store, costs).total),
            s.size.seeds,
            s.size.snapshots,
            s.describe(),
            Tally::point(graph, i, store, costs).describe()
        );
    }
}

/// "about 12.3 core-hours", in the unit that keeps the number readable.
fn core_hours(seconds: f64) -> String {
    match seconds {
        s if s < 60.0 => format!("about {s:.0} core-seconds"),
        s if s < 3600.0 => format!("about {:.0} core-minutes", s / 60.0),
        s => format!("about {:.1} core-hours", s / 3600.0),
    }
}

/// A finished stage's length in units of dt (its manifest's particle-steps / N).
fn done_units(st: &StageStatus, s: &Stage, store: &Store) -> Option<f64> {
    match st {
        StageStatus::Done { .. } => store
            .manifest(&s.key)
            .map(|m| m.particle_steps as f64 / s.n.max(1) as f64),
        _ => None,
    }
}

fn status_text(st: &StageStatus, s: &Stage) -> String {
    match st {
        StageStatus::Partial { done_steps } => {
            if s.steps_known() {
                format!("partial {:.0}%", 100.0 * *done_steps as f64 / s.steps().max(1) as f64)
            } else {
                format!("partial {done_steps}")
            }
        }
        other => other.name().to_string(),
    }
}

/// A stage as JSON. Its steps are the stored ones when it is done (a relaxation's length
/// is known only then), else the planned ones, else the guess (`steps_guessed`).
fn stage_json(st: &StageStatus, s: &Stage, store: &Store, costs: &Costs) -> serde_json::Value {
    let digest = match st {
        StageStatus::Done { digest } => Some(digest.clone()),
        _ => None,
    };
    let counted = done_units(st, s, store);
    let (units, known) = costs.units(s, counted);
    let cost = costs.of(s, counted);
    let particle_steps = units * s.n as f64;
    let steps = units.round() as u64;
    let done = match st {
        StageStatus::Done { .. } => steps,
        StageStatus::Partial { done_steps } => *done_steps,
        _ => 0,
    };
    serde_json::json!({
        "key": s.key.hex(),
        "kind": s.kind.name(),
        "label": s.label,
        "parent": s.parent().map(|p| p.hex()),
        "parents": s.input.parents().iter().map(|p| p.hex()).collect::<Vec<_>>(),
        "status": st.name(),
        "steps": steps,
        "steps_guessed": !known,
        "done_steps": done,
        "particle_steps": particle_steps as u64,
        "force_evaluations_x_n": cost.evaluations,
        "core_seconds": costs.seconds(&cost),
        "digest": digest,
        "error": match st { StageStatus::Failed(e) => Some(e.clone()), _ => None },
    })
}

/// The stages as one pretty-printed JSON array, written entry by entry (the same bytes as
/// printing the whole array at once, without holding it: a million stages took 3 GB).
fn print_json(rows: &[(StageStatus, &Stage)], store: &Store, costs: &Costs) {
    use std::io::Write;
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    if rows.is_empty() {
        let _ = writeln!(out, "[]");
        return;
    }
    let _ = writeln!(out, "[");
    for (k, (st, s)) in rows.iter().enumerate() {
        let entry = serde_json::to_string_pretty(&stage_json(st, s, store, costs)).expect("json");
        let indented: Vec<String> = entry.lines().map(|l| format!("  {l}")).collect();
        let comma = if k + 1 < rows.len() { "," } else { "" };
        let _ = writeln!(out, "{}{comma}", indented.join("\n"));
    }
    let _ = writeln!(out, "]");
}
