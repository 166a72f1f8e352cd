//! `jampipe export`: a stored configuration as an extended XYZ file.

use super::{Model, StoreArgs};
use crate::engine::{Key, Store};
use crate::io::xyz;
use crate::study::payload::{self, Payload};
use crate::study::{Graph, Pipeline};
use crate::{Result, input_err};
use std::path::PathBuf;

/// Write a stored state (an init, equilibrate or snapshot stage) as an extended XYZ file
/// that ase and OVITO read, with the stage's key, kind, label and parameters on the
/// comment line as jampipe_key=, jampipe_stage=, jampipe_label= and jampipe_<param>= (CD
/// states with their velocities). Name the stage by a key prefix, or by
/// a pipeline file and a selection (--model, --n, --phi, --gdot, --seed, --snapshot; any
/// that the pipeline leaves no choice in may be omitted). A relaxation stores no state:
/// relax its snapshot with `jampipe relax KEY --out RELAXED.xyz` (a key prefix or a file).
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A key prefix of a stored stage, or a pipeline file (.yaml).
    what: String,
    /// The file to write.
    #[arg(long, short = 'o')]
    out: PathBuf,
    /// With a pipeline: the branch's model.
    #[arg(long)]
    model: Option<Model>,
    /// With a pipeline: the branch's number of disks.
    #[arg(long)]
    n: Option<usize>,
    /// With a pipeline: the branch's packing fraction.
    #[arg(long)]
    phi: Option<f64>,
    /// With a pipeline: the branch's shear rate (in 1/tau_0).
    #[arg(long)]
    gdot: Option<f64>,
    /// With a pipeline: the branch's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Snapshot 1..K of the branch (default: the last).
    #[arg(long)]
    snapshot: Option<usize>,
    #[command(flatten)]
    store: StoreArgs,
}

pub fn run(args: Args) -> Result<()> {
    super::simulate::writable("--out", &args.out)?;
    let store = args.store.existing(true)?;
    let key = if args.what.ends_with(".yaml") || args.what.ends_with(".yml") {
        // With targets, the branches the study has grown to (more seeds than the pilot's).
        let pipeline = Pipeline::read(std::path::Path::new(&args.what))?;
        select(&args, &super::sized(&pipeline, Graph::expand(&pipeline), &store)?.0)?
    } else {
        super::show::find_key(&store, &args.what)?
    };
    let (state, extras) = stored_state(&store, &key)?;
    xyz::write_with(&args.out, &state, &extras)?;
    println!(
        "wrote {} ({}: {})",
        args.out.display(),
        key.short(),
        label(&store, &key)
    );
    Ok(())
}

/// The snapshot the selection names in the pipeline's graph.
///
/// Errors: no branch, or more than one, matches; the snapshot is out of range.
fn select(args: &Args, graph: &Graph) -> Result<Key> {
    let matches: Vec<_> = graph
        .branches
        .iter()
        .filter(|b| {
            args.model.is_none_or(|m| m.model() == b.model)
                && args.n.is_none_or(|n| n == b.n)
                && args.phi.is_none_or(|p| p == b.phi)
                && args.gdot.is_none_or(|g| g == b.gdot)
                && args.seed.is_none_or(|s| s == b.seed)
        })
        .collect();
    let b = match matches.as_slice() {
        [b] => *b,
        [] => return Err(input_err!("no branch of {} matches the selection", args.what)),
        many => {
            let list: Vec<String> = many
                .iter()
                .take(6)
                .map(|b| {
                    format!(
                        "{} n={} phi={} gdot={:e} seed={}",
                        b.model.name(),
                        b.n,
                        b.phi,
                        b.gdot,
                        b.seed
                    )
                })
                .collect();
            return Err(input_err!(
                "{} branches match; narrow the selection with --model, --n, --phi, --gdot, --seed (e.g. {})",
                many.len(),
                list.join("; ")
            ));
        }
    };
    let k = args.snapshot.unwrap_or(b.snapshots.len());
    if k == 0 || k > b.snapshots.len() {
        return Err(input_err!(
            "--snapshot {k}: the branch has snapshots 1 to {}",
            b.snapshots.len()
        ));
    }
    Ok(b.snapshots[k - 1])
}

/// The state `what` names: an extended XYZ file if there is one at that path, else a key
/// prefix of a stored init, equilibrate or snapshot stage (as `relax` and `draw` take it).
///
/// Errors: no such file and no such stage, or the stage holds no state.
pub(super) fn file_or_stored(what: &str, store: &super::StoreArgs) -> Result<crate::physics::State> {
    let path = std::path::Path::new(what);
    if path.is_file() {
        return xyz::read(path);
    }
    let store = store.existing(true)?;
    let key = super::show::find_key(&store, what)?;
    Ok(stored_state(&store, &key)?.0)
}

/// A stored stage's state and what goes on its comment line.
///
/// Errors: the stage is not stored, or holds no state (a relaxation, an analysis).
pub(super) fn stored_state(store: &Store, key: &Key) -> Result<(crate::physics::State, xyz::Extras)> {
    let m = store
        .manifest(key)
        .ok_or_else(|| input_err!("stage {} is not finished: nothing to export", key.short()))?;
    let payload = payload::load(store, key)?.ok_or_else(|| input_err!("stage {} is not stored", key.short()))?;
    let state = match payload {
        Payload::Init { state } | Payload::Shear { state, .. } => state.to_state()?,
        Payload::Relax(_) | Payload::Unfinished { .. } => {
            let parent = m.parent.as_deref().map_or("?", |p| p.get(..12).unwrap_or(p));
            return Err(input_err!(
                "stage {} is a relaxation, whose final state is not stored: export its snapshot ({parent}) and run `jampipe relax FILE.xyz --out RELAXED.xyz`",
                key.short()
            ));
        }
        Payload::Point(_) | Payload::Fits(_) => {
            return Err(input_err!(
                "stage {} is an analysis: it holds no configuration",
                key.short()
            ));
        }
    };
    let param = |name: &str| m.params.get(name).and_then(|v| v.as_f64());
    let mut extras = xyz::Extras::default();
    if m.params.get("model").and_then(|v| v.as_str()) == Some("cd") {
        extras.velocities = Some((param("gdot").unwrap_or(0.0), param("mass").unwrap_or(1.0)));
    }
    // Prefixed: a stage's own `strain` (how far it sheared) and `gdot` must not be read
    // as the file's strain and rate.
    extras.info.push(("jampipe_key".into(), m.key.clone()));
    extras.info.push(("jampipe_stage".into(), m.kind.clone()));
    extras.info.push(("jampipe_label".into(), m.label.clone()));
    for (k, v) in &m.params {
        let text = match v {
            serde_json::Value::String(s) => s.clone(),
            other => other.to_string(),
        };
        // The stage's `strain` is how far it sheared (a snapshot: the interval), beside
        // the file's `strain`, where the state is: named for what it is.
        let name = if k == "strain" {
            "jampipe_stage_sheared_strain".to_string()
        } else {
            format!("jampipe_{k}")
        };
        extras.info.push((name, text));
    }
    Ok((state, extras))
}

fn label(store: &Store, key: &Key) -> String {
    store.manifest(key).map_or_else(String::new, |m| m.label)
}
