//! Argument parsing and nothing else: one file per subcommand.

mod bench;
mod measure;
mod simulate;

use clap::{Parser, Subcommand, ValueEnum};

/// jampipe: sheared soft disks near jamming, from simulation to figures.
///
/// Units: lengths in small-disk diameters, energies in eps, times in tau_0 = d_s k_d / eps.
#[derive(Parser, Debug)]
#[command(name = "jampipe", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    Measure(measure::Args),
    Simulate(simulate::Args),
    Bench(bench::Args),
}

/// The dynamics a run integrates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Model {
    /// Reservoir dissipation: drag against the affine flow (m = 0).
    Rd,
}

impl Model {
    pub fn name(self) -> &'static str {
        match self {
            Model::Rd => "rd",
        }
    }
}

/// Runs the command line; returns the process exit code (2 for bad input).
pub fn main() -> i32 {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Measure(a) => measure::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Bench(a) => bench::run(a),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}

/// Runs `f` on a rayon pool of `threads` threads (all cores when None).
pub fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> crate::Result<T> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        if t == 0 {
            return Err(crate::input_err!("threads = 0: use at least 1 thread"));
        }
        builder = builder.num_threads(t);
    }
    let pool = builder
        .build()
        .map_err(|e| crate::input_err!("cannot start {threads:?} threads: {e}"))?;
    Ok(pool.install(f))
}
