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
    #[command(flatten)]
    store: StoreArgs,
}

pub fn run(args: Args) -> Result<()> {
    let store = args.store.existing(true)?;
    let prefix = args.key.to_ascii_lowercase();
    let mut all = store.object_keys();
    all.extend(store.partial_keys());
    all.extend(store.failed_keys());
    all.sort();
    all.dedup();
    let found: Vec<Key> = all.into_iter().filter(|k| k.hex().starts_with(&prefix)).collect();
    let key = match found.as_slice() {
        [k] => *k,
        [] => {
            return Err(input_err!(
                "no stage in {} has a key starting with {prefix:?}",
                store.root().display()
            ));
        }
        many => {
            let list: Vec<String> = many.iter().map(|k| k.short()).collect();
            return Err(input_err!("key prefix {prefix:?} is ambiguous: {}", list.join(", ")));
        }
    };
    let Some(m) = store.manifest(&key) else {
        match (store.failure(&key), store.checkpoint_progress(&key)) {
            (Some(why), _) => println!("{key}: failed: {why}"),
            (None, Some(done)) => println!("{key}: partial, {done} steps checkpointed"),
            _ => println!("{key}: not finished"),
        }
        return Ok(());
    };
    println!("{}", serde_json::to_string_pretty(&m).expect("json"));
    if m.parents.len() > 1 {
        // An analysis: every stage it was computed from.
        println!("inputs:");
        for p in m.parents.iter().filter_map(|p| Key::from_hex(p)) {
            println!("  {} {}", p.short(), label_of(&store, &p));
        }
    }
    println!("parents:");
    let mut seen = std::collections::HashSet::new();
    let mut parent = m.parent.clone();
    // A chain that comes back to a key it passed (a tampered manifest) ends there.
    while let Some(p) = parent.and_then(|p| Key::from_hex(&p)).filter(|p| seen.insert(*p)) {
        println!("  {} {}", p.short(), label_of(&store, &p));
        parent = store.manifest(&p).and_then(|m| m.parent);
    }
    println!("children:");
    for k in store.object_keys() {
        if let Some(c) = store
            .manifest(&k)
            .filter(|c| c.parent.as_deref() == Some(m.key.as_str()) || c.parents.contains(&m.key))
        {
            println!("  {} {}", k.short(), c.label);
        }
    }
    Ok(())
}

/// A stored stage's label, or a note that it is not in the store.
fn label_of(store: &crate::engine::Store, key: &Key) -> String {
    store
        .manifest(key)
        .map_or_else(|| "(not in the store)".to_string(), |m| m.label)
}
