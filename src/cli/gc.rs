//! `jampipe gc`: remove what no kept pipeline reaches.

use super::StoreArgs;
use crate::engine::Key;
use crate::study::{Graph, Pipeline};
use crate::{Result, input_err};
use std::collections::HashSet;
use std::path::PathBuf;

/// Remove stored objects, checkpoints and failure records that none of the kept
/// pipelines needs, and print what and how many bytes.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Keep everything these pipelines reach (repeatable).
    #[arg(long)]
    keep: Vec<PathBuf>,
    /// Keep nothing: empty the store.
    #[arg(long, conflicts_with = "keep")]
    all: bool,
    /// Only list what would be removed.
    #[arg(long)]
    dry_run: bool,
    #[command(flatten)]
    store: StoreArgs,
}

pub fn run(args: Args) -> Result<()> {
    if args.keep.is_empty() && !args.all {
        return Err(input_err!(
            "give --keep PIPELINE.yaml (repeatable) or, to remove everything, --all"
        ));
    }
    let mut keep = HashSet::new();
    for p in &args.keep {
        let graph = Graph::expand(&Pipeline::read(p)?);
        keep.extend(graph.stages.iter().map(|s| s.key));
    }
    let store = args.store.open()?;
    let mut all: Vec<Key> = store.object_keys();
    all.extend(store.partial_keys());
    all.extend(store.failed_keys());
    all.sort();
    all.dedup();
    let (mut count, mut bytes, mut stuck) = (0, 0, 0);
    for k in all.into_iter().filter(|k| !keep.contains(k)) {
        let size = store.bytes_of(&k);
        let label = store
            .manifest(&k)
            .map(|m| m.label)
            .unwrap_or_else(|| "(unfinished)".into());
        if args.dry_run {
            println!("would remove {} {label} {size} bytes", k.short());
        } else {
            store.remove(&k);
            // Report what is gone, not what was asked (a read-only store keeps all).
            if store.bytes_of(&k) > 0 {
                println!("could not remove {} {label}", k.short());
                stuck += 1;
                continue;
            }
            println!("removed {} {label} {size} bytes", k.short());
        }
        count += 1;
        bytes += size;
    }
    let (tmp_count, tmp_bytes, tmp_stuck) = store.clean_tmp(args.dry_run);
    let verb = if args.dry_run { "would free" } else { "freed" };
    println!(
        "{count} stages and {tmp_count} leftovers of killed writes, {verb} {:.1} MB ({} bytes)",
        (bytes + tmp_bytes) as f64 / 1e6,
        bytes + tmp_bytes
    );
    if stuck + tmp_stuck > 0 {
        return Err(crate::error::Error::Io {
            path: store.root().to_owned(),
            source: std::io::Error::other(format!(
                "{} stages and {tmp_stuck} leftovers could not be removed",
                stuck
            )),
        });
    }
    Ok(())
}
