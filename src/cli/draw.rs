//! `jampipe draw`: a picture of a configuration.

use super::{Model, StoreArgs, with_threads};
use crate::physics::State;
use crate::physics::contacts::{contact_geometry, remove_rattlers};
use crate::protocol::relax::{self, RelaxSettings};
use crate::report::packing::{self, Packing};
use crate::{Result, input_err};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

/// Draw a configuration: disks to scale in the sheared cell (periodic images where they
/// cross its edges), the contact network with line width by contact force, rattlers
/// shaded grey, and N, phi, p, z and z_1 below. The configuration is an extended XYZ file
/// or a stored state's key prefix; with --relax it is relaxed first (as `jampipe relax`
/// with its defaults) and the relaxed state is drawn.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// An extended XYZ file, or a key prefix of a stored init, equilibrate or snapshot stage.
    what: String,
    /// The picture: .png or .svg.
    #[arg(long, short = 'o')]
    out: PathBuf,
    /// Relax the configuration first (shear stopped, to p < 1e-13) and draw the result.
    #[arg(long)]
    relax: bool,
    /// Dynamics of the relaxation (with --relax).
    #[arg(long, value_enum, default_value_t = Model::Rd)]
    model: Model,
    /// Threads of the relaxation (default: all cores). The picture does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    #[command(flatten)]
    store: StoreArgs,
}

pub fn run(args: Args) -> Result<()> {
    if !matches!(args.out.extension().and_then(|e| e.to_str()), Some("png" | "svg")) {
        return Err(input_err!(
            "{}: the picture is written as .png or .svg",
            args.out.display()
        ));
    }
    super::simulate::writable("--out", &args.out)?;
    let state = super::export::file_or_stored(&args.what, &args.store)?;
    let state = if args.relax {
        let settings = RelaxSettings::defaults(args.model.model());
        let stop = AtomicBool::new(false);
        let (r, relaxed) = with_threads(args.threads, || {
            relax::run_to_end_with_state(&state, &settings, &stop, |_| {})
        })??;
        eprintln!("relaxed: {} after {} steps", r.ending, r.steps);
        relaxed
    } else {
        state
    };
    packing::draw(&picture(&state), &args.out)?;
    println!("wrote {}", args.out.display());
    Ok(())
}

/// What the picture shows of a state.
fn picture(state: &State) -> Packing {
    let s = state.in_id_order();
    let g = s.geometry();
    let (contacts, _) = contact_geometry(&s, 0.0);
    let pairs: Vec<(u32, u32)> = contacts.iter().map(|c| (c.i, c.j)).collect();
    // Which disks to shade; the caption's numbers are `jampipe measure`'s.
    let (kept, _) = remove_rattlers(s.n(), &pairs);
    let m = crate::physics::measure::measure(&s);
    let z1 = m
        .z_no_rattlers
        .map_or("- (no rigid core)".into(), |z| format!("{z:.4}"));
    Packing {
        l: s.l,
        gamma: s.gamma,
        x: (0..s.n()).map(|i| g.in_cell(s.x[i], s.y[i])).collect(),
        y: s.y.clone(),
        radius: s.radius.clone(),
        rattler: kept.iter().map(|k| !k).collect(),
        // From i towards its partner's touching image: -(n) r, with |f| = overlap / d.
        contacts: contacts
            .iter()
            .map(|c| {
                let r = c.d * (1.0 - c.overlap);
                (c.i as usize, -c.nx * r, -c.ny * r, c.overlap / c.d)
            })
            .collect(),
        caption: format!(
            "N = {}, phi = {:.4}, strain {:.4}, p = {:.3e}, z = {:.4}, z_1 = {z1}, rattlers {}",
            s.n(),
            s.phi(),
            s.gamma_total,
            m.pressure,
            m.z,
            m.rattlers
        ),
    }
}
