//! `jampipe verify`: recompute stages of a published study and compare their digests.

use super::StudyArgs;
use super::run::say;
use crate::engine::verify::{self, Check, Verdict};
use crate::engine::{Key, Store, sysinfo};
use crate::study::{Graph, Stage};
use crate::{Error, Result, input_err};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// Check a published study by recomputing some of its stages: each named stage is computed
/// again from its parents (parents missing from the store are computed into it first, and
/// their digests compared too) and the digest of its payload compared with the one the
/// study published (its `digests` file, which `run` writes beside the tables).
///
/// Every stage is bit-reproducible from its parents, so equal digests mean the published
/// numbers are what this version computes. Exit 0 when every digest is equal, 1 when one
/// differs, 2 for bad input.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    study: StudyArgs,
    /// The published digests: results/<study>/digests (columns kind, key, digest).
    #[arg(long)]
    digests: PathBuf,
    /// Stages to recompute: full keys or unique prefixes (as the tables' `key` columns and
    /// `jampipe show` give them).
    #[arg(long, num_args = 1.., required_unless_present = "sample", conflicts_with = "sample")]
    stages: Vec<String>,
    /// Recompute K published stages chosen at random instead.
    #[arg(long, value_name = "K")]
    sample: Option<usize>,
    /// With --sample: the K cheapest (least work left to reach them from this store).
    #[arg(long, requires = "sample")]
    cheapest: bool,
    /// With --sample: the seed of the random choice (default: from the clock; printed).
    #[arg(long, requires = "sample")]
    seed: Option<u64>,
    /// Threads for the force computation (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

pub fn run(a: Args) -> Result<i32> {
    let published = read_digests(&a.digests)?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (_, graph, store, ()) = a.study.open_checked(|_| {
        if let Some(t) = a.threads
            && !(1..=64 * cores).contains(&t)
        {
            return Err(input_err!("--threads {t}: must lie in [1, {}]", 64 * cores));
        }
        Ok(())
    })?;
    let named = match a.sample {
        Some(k) => sample(&graph, &store, &published, k, a.cheapest, a.seed)?,
        None => a
            .stages
            .iter()
            .map(|s| resolve(&graph, &published, s))
            .collect::<Result<_>>()?,
    };
    let scratch_dir = std::env::temp_dir().join(format!("jampipe-verify-{}", std::process::id()));
    let scratch = Store::open(&scratch_dir)?;
    let mut opts = crate::engine::runner::Options::new(cores.min(2), a.threads);
    opts.quiet = true;
    let stop = sysinfo::stop_on_signals();
    let checks = verify::verify(&graph.stages, &named, &published, &store, &scratch, &opts, stop);
    let _ = std::fs::remove_dir_all(&scratch_dir);
    let checks = checks?;
    for c in &checks {
        say!("{}", line(c));
    }
    report(&checks, named.len())
}

/// The closing line, and the exit code: 0 when every digest is equal, 1 otherwise.
fn report(checks: &[Check], named: usize) -> Result<i32> {
    let differ = checks
        .iter()
        .filter(|c| matches!(c.verdict, Verdict::Differs(..)))
        .count();
    let parents = checks.iter().filter(|c| !c.recomputed).count();
    if differ > 0 {
        return Err(Error::Determinism(format!(
            "{differ} of {} checked stages differ from the published digests",
            checks.len()
        )));
    }
    let plural = |k: usize, what: &str| format!("{k} {what}{}", if k == 1 { "" } else { "s" });
    say!(
        "verified: {} recomputed and {} checked, every digest equals the published one",
        plural(named, "stage"),
        plural(parents, "parent")
    );
    Ok(0)
}

/// One check as a line: verdict, key, what was done, label.
fn line(c: &Check) -> String {
    let what = if c.recomputed {
        format!("recomputed in {:.1} s", c.seconds)
    } else {
        "parent".to_string()
    };
    let verdict = match &c.verdict {
        Verdict::Same => "same   ".to_string(),
        Verdict::Differs(here, there) => format!("DIFFERS (here {}, published {})", &here[..12], &there[..12]),
        Verdict::Unpublished(_) => "unpublished".to_string(),
    };
    format!("{verdict} {} {what}: {}", c.key.short(), c.label)
}

/// The digests file: a header `kind,key,digest`, then one stage a line.
///
/// Errors: the file is unreadable or a line is not of that form.
fn read_digests(path: &Path) -> Result<HashMap<Key, String>> {
    let text = std::fs::read_to_string(path).map_err(|e| input_err!("--digests {}: {e}", path.display()))?;
    let mut lines = text.lines();
    if lines.next().map(str::trim) != Some("kind,key,digest") {
        return Err(input_err!(
            "--digests {}: not a digests file (its first line must be kind,key,digest)",
            path.display()
        ));
    }
    let mut out = HashMap::new();
    for (i, l) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let cells: Vec<&str> = l.trim().split(',').collect();
        let parsed = match cells[..] {
            [_, key, digest] if digest.len() == 64 && Key::from_hex(digest).is_some() => {
                Key::from_hex(key).zip(Some(digest))
            }
            _ => None,
        };
        let (key, digest) = parsed
            .ok_or_else(|| input_err!("--digests {} line {}: not kind,key,digest: {l}", path.display(), i + 2))?;
        out.insert(key, digest.to_string());
    }
    Ok(out)
}

/// The stage of the graph that `given` (a key or a unique prefix) names, which must be
/// published.
///
/// Errors: no stage or more than one has that prefix, or the stage is not published.
fn resolve(graph: &Graph, published: &HashMap<Key, String>, given: &str) -> Result<Key> {
    let want = given.to_ascii_lowercase();
    let found: Vec<&Stage> = graph.stages.iter().filter(|s| s.key.hex().starts_with(&want)).collect();
    let stage = match found[..] {
        [s] if !want.is_empty() => s,
        [] | [_] => return Err(input_err!("--stages {given}: no stage of this pipeline has that key")),
        _ => {
            return Err(input_err!(
                "--stages {given}: {} stages start with it; give more of the key",
                found.len()
            ));
        }
    };
    if !published.contains_key(&stage.key) {
        return Err(input_err!(
            "--stages {given}: stage {} ({}) is not in the digests file",
            stage.key.short(),
            stage.label
        ));
    }
    Ok(stage.key)
}

/// `k` published stages: at random (from `seed`, or the clock), or the cheapest to reach.
///
/// Errors: k is 0, or more than the published stages of the pipeline.
fn sample(
    graph: &Graph,
    store: &Store,
    published: &HashMap<Key, String>,
    k: usize,
    cheapest: bool,
    seed: Option<u64>,
) -> Result<Vec<Key>> {
    let candidates: Vec<&Stage> = graph.stages.iter().filter(|s| published.contains_key(&s.key)).collect();
    if k == 0 || k > candidates.len() {
        return Err(input_err!(
            "--sample {k}: must lie in [1, {}] (the published stages of this pipeline)",
            candidates.len()
        ));
    }
    if cheapest {
        let mut costed: Vec<(u64, &Stage)> = candidates
            .iter()
            .map(|s| (cost_to_reach(graph, store, s), *s))
            .collect();
        costed.sort_by_key(|(c, s)| (*c, s.key.hex()));
        return Ok(costed.into_iter().take(k).map(|(_, s)| s.key).collect());
    }
    let seed = seed.unwrap_or_else(|| {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64)
    });
    say!("sample of {k} stages from seed {seed} (--seed {seed} repeats it)");
    use rand_pcg::rand_core::{Rng, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut pool = candidates;
    let mut chosen = Vec::new();
    for _ in 0..k {
        let i = (rng.next_u64() % pool.len() as u64) as usize;
        chosen.push(pool.swap_remove(i).key);
    }
    // Parents before children, as the graph lists them.
    chosen.sort_by_key(|k| graph.position(k));
    Ok(chosen)
}

/// The particle-steps of `s` and of its ancestors that the store does not hold.
fn cost_to_reach(graph: &Graph, store: &Store, s: &Stage) -> u64 {
    let mut seen = HashSet::new();
    let mut todo = vec![s.key];
    let mut total = s.particle_steps();
    while let Some(k) = todo.pop() {
        let Some(st) = graph.get(&k) else { continue };
        for p in st.input.parents() {
            if seen.insert(*p) && !store.has(p) {
                total += graph.get(p).map_or(0, |g| g.particle_steps());
                todo.push(*p);
            }
        }
    }
    total
}
