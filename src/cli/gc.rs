//! `jampipe gc`: remove what no kept pipeline reaches.

use super::StoreArgs;
use crate::engine::Key;
use crate::study::Pipeline;
use crate::{Result, input_err};
use std::collections::{HashMap, HashSet};
use std::path::PathBuf;

/// Remove stored objects, checkpoints and failure records that none of the kept
/// pipelines needs, checkpoints of finished stages, leftovers of killed writes and stale
/// leases, and print what and how many bytes.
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
    /// Remove finished stages that no kept pipeline reaches. Without it, gc --keep refuses
    /// when there are any: a store shared by several studies holds the others' stages,
    /// which only their own pipelines (given with --keep) can claim.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    store: StoreArgs,
}

/// Errors: `--keep` without `--force` would remove finished stages (listed by kind): they
/// may be another study's, whose pipeline was not given.
fn refuse_unreached(args: &Args, store: &crate::engine::Store, objects: &[Key], keep: &HashSet<Key>) -> Result<()> {
    if args.all || args.force {
        return Ok(());
    }
    let mut by_kind: std::collections::BTreeMap<String, usize> = Default::default();
    for k in objects.iter().filter(|k| !keep.contains(k)) {
        let kind = store.manifest(k).map_or_else(|| "unreadable".into(), |m| m.kind);
        *by_kind.entry(kind).or_default() += 1;
    }
    if by_kind.is_empty() {
        return Ok(());
    }
    let total: usize = by_kind.values().sum();
    let list: Vec<String> = by_kind.iter().map(|(kind, k)| format!("{k} {kind}")).collect();
    if args.dry_run {
        println!(
            "note: without --dry-run this gc would refuse: it would remove {total} finished stages that the kept pipelines do not reach ({}); add their pipelines with --keep, or --force",
            list.join(", ")
        );
        return Ok(());
    }
    Err(input_err!(
        "gc would remove {total} finished stages that the kept pipelines do not reach ({}): if other studies share this store, add their pipelines with --keep; `--dry-run` lists the stages, `--force` removes them",
        list.join(", ")
    ))
}

/// Errors (even with --force): stored stages extend the targeted study at `path` beyond what
/// its stored analyses reach: they descend from its stages, or from the random start of
/// one of its points' further seeds (up to max_seeds). An analysis of an earlier round is
/// missing, unreadable or keyed by other settings, so the expansion cannot be derived, and
/// removing them would throw away its extension's work.
fn refuse_underived(
    store: &crate::engine::Store,
    objects: &[Key],
    keep: &HashSet<Key>,
    (path, pipeline, reached): (&PathBuf, &Pipeline, &HashSet<Key>),
) -> Result<()> {
    let Some(t) = &pipeline.targets else { return Ok(()) };
    let points: Vec<(usize, f64)> = pipeline.grid.points().iter().map(|&(n, phi, _)| (n, phi)).collect();
    let max_seed = t.max_seeds.0 + pipeline.seeds.0.iter().copied().max().unwrap_or(0) + 1;
    // A random start of this study's grid with a seed its caps may reach.
    let own_start = |m: &crate::engine::store::Manifest| {
        let p = |k: &str| m.params.get(k).and_then(|v| v.as_f64());
        m.kind == "init"
            && matches!((p("n"), p("phi"), p("seed")), (Some(n), Some(phi), Some(seed))
                if seed < max_seed as f64 && points.iter().any(|&(pn, pphi)| pn as f64 == n && pphi == phi))
    };
    let mut extends: HashMap<Key, bool> = HashMap::new();
    let mut found = 0;
    for k in objects.iter().filter(|k| !keep.contains(k)) {
        if descends(store, k, reached, &own_start, &mut extends) {
            found += 1;
        }
    }
    if found == 0 {
        return Ok(());
    }
    Err(input_err!(
        "gc would remove {found} stored stages that extend the targeted study of {} beyond what its stored analyses reach (an analysis of an earlier round is missing, unreadable or was made with other settings), even with --force: `jampipe run {}` recomputes the analyses and reaches them again (if they are another study's on the same grid, add its pipeline with --keep); `gc --all` empties the store",
        path.display(),
        path.display()
    ))
}

/// Whether `key` or one of its ancestors (by the manifests' parents) is in `reached` or is
/// an `own_start`; memoized in `seen`.
fn descends(
    store: &crate::engine::Store,
    key: &Key,
    reached: &HashSet<Key>,
    own_start: &dyn Fn(&crate::engine::store::Manifest) -> bool,
    seen: &mut HashMap<Key, bool>,
) -> bool {
    let mut chain = Vec::new();
    let mut at = Some(*key);
    let answer = loop {
        let Some(k) = at else { break false };
        if reached.contains(&k) {
            break true;
        }
        if let Some(&known) = seen.get(&k) {
            break known;
        }
        chain.push(k);
        let Some(m) = store.manifest(&k) else { break false };
        if own_start(&m) {
            break true;
        }
        at = m.parent.as_deref().and_then(Key::from_hex);
    };
    for k in chain {
        seen.insert(k, answer);
    }
    answer
}

pub fn run(args: Args) -> Result<()> {
    crate::engine::lease::stale_setting()?;
    if args.keep.is_empty() && !args.all {
        return Err(input_err!(
            "give --keep PIPELINE.yaml (repeatable) or, to remove everything, --all"
        ));
    }
    let store = args.store.existing(true)?;
    let mut keep = HashSet::new();
    let mut targeted = Vec::new();
    for p in &args.keep {
        // With targets, the stages of every extension the stored analyses asked for too.
        let pipeline = Pipeline::read(p)?;
        let e = crate::study::targets::expand(&pipeline, &store)?;
        let reached: HashSet<Key> = e.graph.stages.iter().map(|s| s.key).chain(e.superseded).collect();
        if pipeline.targets.is_some() {
            targeted.push((p.clone(), pipeline, reached.clone()));
        }
        keep.extend(reached);
    }
    let objects = store.object_keys();
    if !args.all {
        for (path, pipeline, reached) in &targeted {
            refuse_underived(&store, &objects, &keep, (path, pipeline, reached))?;
        }
    }
    refuse_unreached(&args, &store, &objects, &keep)?;
    let mut all: Vec<Key> = objects;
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
        // A stage a live worker holds is its work in progress, whatever --keep says: its
        // checkpoints are what a kill would resume from.
        if let Some(lease) = crate::engine::lease::find(&store, &k).filter(|l| !l.stale) {
            println!("kept {} {label}: held by {} (a live lease)", k.short(), lease.what);
            continue;
        }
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
    let (done_ckpt, done_bytes) = finished_checkpoints(&store, args.dry_run);
    count += done_ckpt;
    bytes += done_bytes;
    let (tmp_count, tmp_bytes, tmp_stuck) = store.clean_tmp(args.dry_run);
    let leases = crate::engine::lease::sweep(&store, args.dry_run);
    if leases > 0 {
        let verb = if args.dry_run { "would remove" } else { "removed" };
        println!("{verb} {leases} stale leases (of workers gone without releasing them)");
    }
    let verb = if args.dry_run { "would free" } else { "freed" };
    println!(
        "{count} stages or checkpoints and {tmp_count} leftovers of killed writes, {verb} {:.1} MB ({} bytes)",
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

/// Checkpoints of stages that are stored (a worker killed between publishing a stage and
/// clearing its checkpoints leaves them): nothing will resume from them.
fn finished_checkpoints(store: &crate::engine::Store, dry_run: bool) -> (usize, u64) {
    let (mut count, mut bytes) = (0, 0);
    for k in store.partial_keys().into_iter().filter(|k| store.has(k)) {
        let size = store.checkpoint_bytes(&k);
        if !dry_run {
            store.clear_checkpoints(&k);
        }
        let verb = if dry_run { "would remove" } else { "removed" };
        println!("{verb} the checkpoints of finished stage {} ({size} bytes)", k.short());
        count += 1;
        bytes += size;
    }
    (count, bytes)
}
