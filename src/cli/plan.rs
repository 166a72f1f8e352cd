//! `jampipe plan`: the stages of a pipeline, their keys and status, and the work left.

use super::StoreArgs;
use crate::Result;
use crate::pipeline::{Graph, Pipeline, StageStatus};
use std::path::PathBuf;

/// Throughput assumed for the time estimate: one core of this project's benchmark machine.
const PARTICLE_STEPS_PER_CORE_SECOND: f64 = 1.5e7;

/// A dry run: list every stage with its key prefix, status (done, partial with percent,
/// failed, pending) and work in particle-steps. Nothing is computed.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The pipeline file (YAML).
    pipeline: PathBuf,
    #[command(flatten)]
    store: StoreArgs,
    /// Print a JSON array (full keys, kind, status, digest of finished payloads).
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let pipeline = Pipeline::read(&args.pipeline)?;
    let graph = Graph::expand(&pipeline);
    let store = args.store.open()?;
    let rows: Vec<(StageStatus, &crate::pipeline::Stage)> =
        graph.stages.iter().map(|s| (StageStatus::of(s, &store), s)).collect();
    if args.json {
        let out: Vec<serde_json::Value> = rows.iter().map(|(st, s)| stage_json(st, s)).collect();
        println!("{}", serde_json::to_string_pretty(&out).expect("json"));
        return Ok(());
    }
    println!(
        "{:<12}  {:<11}  {:<13}  {:>14}  stage",
        "key", "kind", "status", "particle-steps"
    );
    for (st, s) in &rows {
        println!(
            "{:<12}  {:<11}  {:<13}  {:>14.3e}  {}",
            s.key.short(),
            s.kind.name(),
            status_text(st, s),
            s.particle_steps() as f64,
            s.label
        );
    }
    let left: u64 = rows.iter().map(|(st, s)| st.remaining_work(s)).sum();
    let total: u64 = rows.iter().map(|(_, s)| s.particle_steps()).sum();
    let hours = left as f64 / PARTICLE_STEPS_PER_CORE_SECOND / 3600.0;
    println!(
        "{} stages; work {:.3e} particle-steps in all, {:.3e} left: about {:.2} core-hours at {:.1e} particle-steps per core-second",
        rows.len(),
        total as f64,
        left as f64,
        hours,
        PARTICLE_STEPS_PER_CORE_SECOND
    );
    Ok(())
}

fn status_text(st: &StageStatus, s: &crate::pipeline::Stage) -> String {
    match st {
        StageStatus::Partial { done_steps } => {
            format!("partial {:.0}%", 100.0 * *done_steps as f64 / s.steps().max(1) as f64)
        }
        other => other.name().to_string(),
    }
}

fn stage_json(st: &StageStatus, s: &crate::pipeline::Stage) -> serde_json::Value {
    let digest = match st {
        StageStatus::Done { digest } => Some(digest.clone()),
        _ => None,
    };
    let done = match st {
        StageStatus::Done { .. } => s.steps(),
        StageStatus::Partial { done_steps } => *done_steps,
        _ => 0,
    };
    serde_json::json!({
        "key": s.key.hex(),
        "kind": s.kind.name(),
        "label": s.label,
        "parent": s.parent().map(|p| p.hex()),
        "status": st.name(),
        "steps": s.steps(),
        "done_steps": done,
        "particle_steps": s.particle_steps(),
        "digest": digest,
        "error": match st { StageStatus::Failed(e) => Some(e.clone()), _ => None },
    })
}
