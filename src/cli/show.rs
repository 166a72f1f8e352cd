//! `jampipe show KEY`: one stored stage's manifest, what it was computed from (every input
//! of an analysis, and the chain of first parents to the root) and its children.

use super::StoreArgs;
use crate::engine::Key;
use crate::{Result, input_err};

/// Show a stored stage: its manifest, its parents up to the root and its children.
/// A unique prefix of the key is enough.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The key, or a unique prefix of it.
    key: String,
    /// Print one JSON object: status ("done", "failed", "partial", "unfinished"), and for a
    /// done stage its manifest, inputs, parents (first parents up to the root) and children
    /// (each as {key, label}).
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    store: StoreArgs,
}

pub fn run(args: Args) -> Result<()> {
    let store = args.store.existing(true)?;
    let key = find_key(&store, &args.key)?;
    show(&args, &store, key)
}

/// The one key in the store (objects, partial stages, failure records) that starts with
/// `prefix`.
///
/// Errors: none does, or several do.
pub(super) fn find_key(store: &crate::engine::Store, prefix: &str) -> Result<Key> {
    let prefix = prefix.to_ascii_lowercase();
    let mut all = store.object_keys();
    all.extend(store.partial_keys());
    all.extend(store.failed_keys());
    all.sort();
    all.dedup();
    let found: Vec<Key> = all.into_iter().filter(|k| k.hex().starts_with(&prefix)).collect();
    match found.as_slice() {
        [k] => Ok(*k),
        [] => Err(input_err!(
            "no stage in {} has a key starting with {prefix:?}",
            store.root().display()
        )),
        many => {
            let list: Vec<String> = many.iter().map(|k| k.short()).collect();
            Err(input_err!("key prefix {prefix:?} is ambiguous: {}", list.join(", ")))
        }
    }
}

fn show(args: &Args, store: &crate::engine::Store, key: Key) -> Result<()> {
    let Some(m) = store.manifest(&key) else {
        let (status, text) = match (store.failure(&key), store.checkpoint_progress(&key)) {
            (Some(why), _) => ("failed", format!("failed: {why}")),
            (None, Some(done)) => ("partial", format!("partial, {done} steps checkpointed")),
            _ => ("unfinished", "not finished".to_string()),
        };
        if args.json {
            let v = serde_json::json!({"key": key.hex(), "status": status, "detail": text});
            println!("{}", serde_json::to_string_pretty(&v).expect("json"));
        } else {
            println!("{key}: {text}");
        }
        return Ok(());
    };
    let entry = |k: &Key| (*k, label_of(store, k));
    let inputs: Vec<(Key, String)> = if m.parents.len() > 1 {
        m.parents
            .iter()
            .filter_map(|p| Key::from_hex(p))
            .map(|k| entry(&k))
            .collect()
    } else {
        Vec::new()
    };
    let mut parents = Vec::new();
    let mut seen = std::collections::HashSet::new();
    let mut parent = m.parent.clone();
    // A chain that comes back to a key it passed (a tampered manifest) ends there.
    while let Some(p) = parent.and_then(|p| Key::from_hex(&p)).filter(|p| seen.insert(*p)) {
        parents.push(entry(&p));
        parent = store.manifest(&p).and_then(|m| m.parent);
    }
    let children: Vec<(Key, String)> = store
        .object_keys()
        .into_iter()
        .filter_map(|k| {
            store
                .manifest(&k)
                .filter(|c| c.parent.as_deref() == Some(m.key.as_str()) || c.parents.contains(&m.key))
                .map(|c| (k, c.label))
        })
        .collect();
    if args.json {
        let list = |v: &[(Key, String)]| -> Vec<serde_json::Value> {
            v.iter()
                .map(|(k, l)| serde_json::json!({"key": k.hex(), "label": l}))
                .collect()
        };
        let v = serde_json::json!({
            "key": key.hex(),
            "status": "done",
            "manifest": m,
            "inputs": list(&inputs),
            "parents": list(&parents),
            "children": list(&children),
        });
        println!("{}", serde_json::to_string_pretty(&v).expect("json"));
        return Ok(());
    }
    println!("{}", serde_json::to_string_pretty(&m).expect("json"));
    let print = |title: &str, v: &[(Key, String)]| {
        println!("{title}:");
        for (k, l) in v {
            println!("  {} {l}", k.short());
        }
    };
    if !inputs.is_empty() {
        // An analysis: every stage it was computed from.
        print("inputs", &inputs);
    }
    print("parents", &parents);
    print("children", &children);
    Ok(())
}

/// A stored stage's label, or a note that it is not in the store.
fn label_of(store: &crate::engine::Store, key: &Key) -> String {
    store
        .manifest(key)
        .map_or_else(|| "(not in the store)".to_string(), |m| m.label)
}
