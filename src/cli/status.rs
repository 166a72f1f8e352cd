//! `jampipe status`: counts of a pipeline's stages by kind and status, and the store's size.

use super::StudyArgs;
use crate::Result;
use crate::engine::StageStatus;
use crate::study::Kind;
use std::collections::BTreeMap;

/// Count a pipeline's stages by kind and status, and report the store's size on disk.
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
    let (pipeline, graph, store) = args.study.open()?;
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
    if args.json {
        let stages: serde_json::Map<String, serde_json::Value> = counts
            .iter()
            .map(|(k, c)| (k.to_string(), serde_json::json!(c)))
            .collect();
        let v = serde_json::json!({ "study": pipeline.study.0, "stages": stages, "store_bytes": bytes });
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
    println!("store size: {:.1} MB ({bytes} bytes)", bytes as f64 / 1e6);
    Ok(())
}
