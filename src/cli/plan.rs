//! `jampipe plan`: the stages of a pipeline, their keys and status, and the work left.

use super::StudyArgs;
use crate::Result;
use crate::engine::{StageStatus, Store};
use crate::study::Stage;
use crate::study::graph::RELAX_TIME_GUESS;

/// Throughput assumed for the time estimate: one core of this project's benchmark machine.
const PARTICLE_STEPS_PER_CORE_SECOND: f64 = 1.5e7;

/// A dry run: list every stage with its key prefix, status (done, partial with percent,
/// failed, pending) and work in particle-steps. Nothing is computed.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    study: StudyArgs,
    /// Print a JSON array (full keys, kind, status, digest of finished payloads).
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let (_, graph, store) = args.study.open_read(false)?;
    let rows: Vec<(StageStatus, &Stage)> = graph
        .stages
        .iter()
        .map(|s| (StageStatus::of(&s.key, &store), s))
        .collect();
    let guess = relax_time_guess(&rows, &store);
    if args.json {
        print_json(&rows, &store, guess);
        return Ok(());
    }
    println!(
        "{:<12}  {:<11}  {:<13}  {:>15}  stage",
        "key", "kind", "status", "particle-steps"
    );
    let (mut total, mut left) = (0.0, 0.0);
    for (st, s) in &rows {
        let (work, known) = work_of(st, s, &store, guess);
        let done = match st {
            StageStatus::Done { .. } => work,
            StageStatus::Partial { done_steps } => (*done_steps * s.n as u64) as f64,
            _ => 0.0,
        };
        total += work;
        left += (work - done).max(0.0);
        println!(
            "{:<12}  {:<11}  {:<13}  {}{:>14.3e}  {}",
            s.key.short(),
            s.kind.name(),
            status_text(st, s),
            if known { " " } else { "~" },
            work,
            s.label
        );
        if let StageStatus::Failed(why) = st {
            println!("{:<12}  why: {why}", "");
        }
    }
    if rows
        .iter()
        .any(|(st, s)| !s.steps_known() && !matches!(st, StageStatus::Done { .. }))
    {
        println!(
            "~ a relaxation's length is a guess: {guess:.0} steps, {}",
            if rows
                .iter()
                .any(|(st, s)| !s.steps_known() && matches!(st, StageStatus::Done { .. }))
            {
                "the mean of the finished ones"
            } else {
                "until some have finished"
            }
        );
    }
    let hours = left / PARTICLE_STEPS_PER_CORE_SECOND / 3600.0;
    println!(
        "{} stages; work {:.3e} particle-steps in all, {:.3e} left: about {:.2} core-hours at {:.1e} particle-steps per core-second",
        rows.len(),
        total,
        left,
        hours,
        PARTICLE_STEPS_PER_CORE_SECOND
    );
    Ok(())
}

/// The time (tau_0) of a relaxation not yet run: the mean of the finished ones, else the
/// default guess.
fn relax_time_guess(rows: &[(StageStatus, &Stage)], store: &Store) -> f64 {
    let done: Vec<f64> = rows
        .iter()
        .filter(|(st, s)| !s.steps_known() && matches!(st, StageStatus::Done { .. }))
        .filter_map(|(_, s)| Some(store.manifest(&s.key)?.particle_steps as f64 / s.n as f64 * s.dt()?))
        .collect();
    if done.is_empty() {
        RELAX_TIME_GUESS
    } else {
        done.iter().sum::<f64>() / done.len() as f64
    }
}

/// A stage's work in particle-steps and whether it is known (finished, or fixed in
/// advance) rather than guessed.
fn work_of(st: &StageStatus, s: &Stage, store: &Store, relax_time: f64) -> (f64, bool) {
    if let (StageStatus::Done { .. }, Some(m)) = (st, store.manifest(&s.key)) {
        return (m.particle_steps as f64, true);
    }
    if s.steps_known() {
        (s.particle_steps() as f64, true)
    } else {
        (s.steps_if_relaxing_for(relax_time) as f64 * s.n as f64, false)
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
fn stage_json(st: &StageStatus, s: &Stage, store: &Store, relax_time: f64) -> serde_json::Value {
    let digest = match st {
        StageStatus::Done { digest } => Some(digest.clone()),
        _ => None,
    };
    let (particle_steps, known) = work_of(st, s, store, relax_time);
    let steps = if s.n > 0 {
        (particle_steps / s.n as f64).round() as u64
    } else {
        s.steps()
    };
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
        "digest": digest,
        "error": match st { StageStatus::Failed(e) => Some(e.clone()), _ => None },
    })
}

/// The stages as one pretty-printed JSON array, written entry by entry (the same bytes as
/// printing the whole array at once, without holding it: a million stages took 3 GB).
fn print_json(rows: &[(StageStatus, &Stage)], store: &Store, relax_time: f64) {
    use std::io::Write;
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    if rows.is_empty() {
        let _ = writeln!(out, "[]");
        return;
    }
    let _ = writeln!(out, "[");
    for (k, (st, s)) in rows.iter().enumerate() {
        let entry = serde_json::to_string_pretty(&stage_json(st, s, store, relax_time)).expect("json");
        let indented: Vec<String> = entry.lines().map(|l| format!("  {l}")).collect();
        let comma = if k + 1 < rows.len() { "," } else { "" };
        let _ = writeln!(out, "{}{comma}", indented.join("\n"));
    }
    let _ = writeln!(out, "]");
}
