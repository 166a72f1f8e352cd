//! `jampipe status`: counts of a pipeline's stages by kind and status, the stages being
//! computed (by whom, how far, how recently heard from), and the store's size.

use super::StudyArgs;
use crate::Result;
use crate::engine::lease::{self, Found};
use crate::engine::{StageStatus, Store, Task};
use crate::study::{Graph, Kind, Stage};
use std::collections::BTreeMap;

/// Count a pipeline's stages by kind and status; list the stages being computed, with the
/// host, pid and Slurm job of their holders, their progress (steps in the newest
/// checkpoint) and the time since the holder's last heartbeat; report the store's size.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    study: StudyArgs,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

const STATUSES: [&str; 4] = ["done", "partial", "pending", "failed"];

pub fn run(args: Args) -> Result<()> {
    crate::engine::lease::stale_setting()?;
    let (pipeline, (graph, targets), store) = args.study.open_read(true)?;
    // Kinds in pipeline order, statuses in a fixed order.
    let mut counts: Vec<(&str, BTreeMap<&str, usize>)> = Kind::ALL
        .iter()
        .map(|k| (k.name(), STATUSES.iter().map(|s| (*s, 0)).collect()))
        .collect();
    for s in &graph.stages {
        let row = counts
            .iter_mut()
            .find(|(k, _)| *k == s.kind.name())
            .expect("every kind");
        *row.1
            .get_mut(StageStatus::of(&s.key, &store).name())
            .expect("every status") += 1;
    }
    let bytes = store.total_bytes();
    let leases = held(&graph, &store);
    let stale = leases.iter().filter(|(_, f)| f.stale).count();
    if args.json {
        let stages: serde_json::Map<String, serde_json::Value> = counts
            .iter()
            .map(|(k, c)| (k.to_string(), serde_json::json!(c)))
            .collect();
        let running: Vec<serde_json::Value> = leases.iter().map(|(s, f)| lease_json(s, f, &store)).collect();
        let v = serde_json::json!({
            "study": pipeline.study.0,
            "stages": stages,
            "running": running,
            "stale_leases": stale,
            "store_bytes": bytes,
            "targets": crate::results::targets_json(&graph, &targets),
        });
        println!("{}", serde_json::to_string_pretty(&v).expect("json"));
        return Ok(());
    }
    println!("study {} (store {})", pipeline.study.0, store.root().display());
    println!(
        "{:<12} {:>8} {:>8} {:>8} {:>8}",
        "kind", "done", "partial", "pending", "failed"
    );
    for (kind, c) in &counts {
        println!(
            "{kind:<12} {:>8} {:>8} {:>8} {:>8}",
            c["done"], c["partial"], c["pending"], c["failed"]
        );
    }
    print_running(&leases, stale, &store);
    for (point, t) in graph.points.iter().zip(&targets) {
        println!(
            "targets {}: {} seeds x {} snapshots, {}",
            point.id,
            t.size.seeds,
            t.size.snapshots,
            t.describe()
        );
    }
    println!("store size: {:.1} MB ({bytes} bytes)", bytes as f64 / 1e6);
    Ok(())
}

/// The stages of the graph that have a lease, with it: not those whose object is stored,
/// which are finished whatever a leftover lease says (the next run removes it).
fn held<'g>(graph: &'g Graph, store: &Store) -> Vec<(&'g Stage, Found)> {
    graph
        .stages
        .iter()
        .filter(|s| !store.has(&s.key))
        .filter_map(|s| lease::find(store, &s.key).map(|f| (s, f)))
        .collect()
}

/// Steps in the newest checkpoint and the steps planned (None: a stage that ends on a
/// condition, a relaxation, has no fixed total).
fn progress(stage: &Stage, store: &Store) -> (u64, Option<u64>) {
    let done = store.checkpoint_progress(&stage.key).unwrap_or(0);
    let (planned, fixed) = stage.planned_steps();
    (done, fixed.then_some(planned))
}

fn lease_json(stage: &Stage, found: &Found, store: &Store) -> serde_json::Value {
    let (done, planned) = progress(stage, store);
    let h = found.holder.clone().unwrap_or_default();
    serde_json::json!({
        "key": stage.key.hex(),
        "label": stage.label,
        "host": h.host,
        "pid": h.pid,
        "slurm_job": h.slurm_job,
        "slurm_array_task": h.slurm_array,
        "since": h.since,
        "checkpoint_steps": done,
        "planned_steps": planned,
        "holder": found.what,
        "seconds_since_heartbeat": if found.ahead { -found.since_heartbeat.as_secs_f64() } else { found.since_heartbeat.as_secs_f64() },
        "stale": found.stale,
    })
}

fn print_running(leases: &[(&Stage, Found)], stale: usize, store: &Store) {
    if leases.is_empty() {
        println!("running: none");
        return;
    }
    println!(
        "running: {} stages ({stale} stale leases, taken over by the next worker)",
        leases.len()
    );
    for (stage, found) in leases {
        let (done, planned) = progress(stage, store);
        let steps = match planned {
            Some(p) if p > 0 => format!("{done}/{p} steps ({:.0}%)", 100.0 * done as f64 / p as f64),
            _ => format!("{done} steps"),
        };
        let who = &found.what;
        let mark = if found.stale { ", STALE" } else { "" };
        let when = match found.ahead {
            true => format!(
                "{:.0} s in the future (its clock is ahead of this one's)",
                found.since_heartbeat.as_secs_f64()
            ),
            false => format!("{:.0} s ago", found.since_heartbeat.as_secs_f64()),
        };
        println!(
            "  {} [{}] {who}: checkpoint at {steps}, heartbeat {when}{mark}",
            stage.label,
            stage.key.short()
        );
    }
}
