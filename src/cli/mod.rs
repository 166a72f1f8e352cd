//! Argument parsing and nothing else: one file per subcommand.

mod bench;
mod completions;
mod draw;
mod export;
mod gc;
mod measure;
mod memory;
mod plan;
mod relax;
mod run;
mod show;
mod simulate;
mod slurm;
mod status;
mod verify;
mod worker;

use clap::{Parser, Subcommand, ValueEnum};

/// jampipe: sheared soft disks near jamming, from simulation to figures.
///
/// Units: lengths in small-disk diameters, energies in eps, times in tau_0 = d_s k_d / eps.
#[derive(Parser, Debug)]
#[command(name = "jampipe", version = version(), about, long_about = None, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    Run(run::Args),
    Worker(worker::Args),
    Slurm(slurm::Args),
    Plan(plan::Args),
    Status(status::Args),
    Show(show::Args),
    Export(export::Args),
    Draw(draw::Args),
    Gc(gc::Args),
    Measure(measure::Args),
    Relax(relax::Args),
    Simulate(simulate::Args),
    Verify(verify::Args),
    Bench(bench::Args),
    Completions(completions::Args),
}

/// "0.1.0 (commit 1234abcd5678)": the version and the commit the binary was built from.
fn version() -> &'static str {
    static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TEXT.get_or_init(|| {
        format!(
            "{} (commit {}; stages {}; payload format {})",
            env!("CARGO_PKG_VERSION"),
            crate::engine::sysinfo::git_commit(),
            crate::study::stage::stage_versions(),
            crate::study::payload::FORMAT
        )
    })
}

/// Where the store is: --store, else $JAMPIPE_STORE, else .jampipe/store here.
#[derive(clap::Args, Debug)]
pub struct StoreArgs {
    /// The store directory.
    #[arg(long = "store", env = "JAMPIPE_STORE", default_value = ".jampipe/store")]
    path: std::path::PathBuf,
}

impl StoreArgs {
    /// Opens the store, creating it when needed (commands that compute).
    ///
    /// Errors: the path is a file or a dangling link (the user's to fix), or the store
    /// cannot be created.
    fn open(&self) -> crate::Result<crate::engine::Store> {
        self.check_path()?;
        let p = &self.path;
        std::fs::create_dir_all(p).map_err(|e| crate::input_err!("--store {}: cannot create it ({e})", p.display()))?;
        crate::engine::Store::open(p)
    }

    /// Errors: something that is no directory lies at the store's path.
    fn check_path(&self) -> crate::Result<()> {
        let p = &self.path;
        match std::fs::symlink_metadata(p) {
            Err(_) => Ok(()),
            Ok(_) if p.is_dir() => Ok(()),
            Ok(m) if m.file_type().is_symlink() && !p.exists() => Err(crate::input_err!(
                "--store {}: a symbolic link to nothing; point it at a directory or give another path",
                p.display()
            )),
            Ok(_) => Err(crate::input_err!(
                "--store {}: not a directory (a store is a directory jampipe creates)",
                p.display()
            )),
        }
    }

    /// The store for a command that only reads or removes: creates nothing.
    ///
    /// Errors: with `required`, there is no store at the path.
    fn existing(&self, required: bool) -> crate::Result<crate::engine::Store> {
        self.check_path()?;
        if !crate::engine::Store::exists(&self.path) {
            if required {
                return Err(crate::input_err!(
                    "store not found: {} (nothing is stored there; `jampipe run` creates it)",
                    self.path.display()
                ));
            }
            eprintln!(
                "note: there is no store at {} yet: every stage is pending",
                self.path.display()
            );
        }
        Ok(crate::engine::Store::at(&self.path))
    }
}

/// A pipeline file and the store its stages are kept in.
#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    /// The pipeline file (YAML), e.g. pipelines/quick.yaml.
    pipeline: std::path::PathBuf,
    #[command(flatten)]
    store: StoreArgs,
}

impl StudyArgs {
    /// Reads and checks the pipeline file, expands it, and opens the store (creating it).
    /// `check` runs before the store is created, so that bad options leave no empty store.
    ///
    /// Errors: the file is unreadable or invalid, `check` fails, or the store cannot be
    /// created.
    fn open_checked<T>(
        &self,
        check: impl FnOnce(&crate::study::Pipeline) -> crate::Result<T>,
    ) -> crate::Result<(crate::study::Pipeline, crate::study::Graph, crate::engine::Store, T)> {
        let (pipeline, graph) = self.read()?;
        self.store.check_path()?;
        let checked = check(&pipeline)?;
        // Before any work or store: a stage too large for the memory here would be killed
        // (or abort) after its parents had run.
        memory::check_study(&graph.stages, memory::available())?;
        let store = self.store.open()?;
        let (graph, _) = sized(&pipeline, graph, &store)?;
        Ok((pipeline, graph, store, checked))
    }

    /// As [`StudyArgs::open`] for a command that only reads: creates no store (see
    /// [`StoreArgs::existing`]). Also where each point stands against the targets (empty
    /// without them).
    fn open_read(&self, required: bool) -> crate::Result<(crate::study::Pipeline, Sized, crate::engine::Store)> {
        let (pipeline, graph) = self.read()?;
        let store = self.store.existing(required)?;
        let sized = sized(&pipeline, graph, &store)?;
        Ok((pipeline, sized, store))
    }

    /// Reads and checks the pipeline file (printing its warnings) and expands it.
    fn read(&self) -> crate::Result<(crate::study::Pipeline, crate::study::Graph)> {
        let pipeline = crate::study::Pipeline::read(&self.pipeline)?;
        for w in pipeline.warnings() {
            eprintln!("warning: {w}");
        }
        let graph = crate::study::Graph::expand(&pipeline);
        Ok((pipeline, graph))
    }
}

/// A pipeline's graph at the sizes its stored analyses lead to, and where each point
/// stands against the targets.
type Sized = (crate::study::Graph, Vec<crate::study::targets::PointTargets>);

/// The graph of a pipeline with targets at the sizes its stored analyses lead to
/// (`study::targets`), with each point's standing; `pilot` itself without targets.
///
/// Errors: a stored analysis that does not decode.
pub(super) fn sized(
    pipeline: &crate::study::Pipeline,
    pilot: crate::study::Graph,
    store: &crate::engine::Store,
) -> crate::Result<Sized> {
    match pipeline.targets {
        Some(_) => {
            let e = crate::study::targets::expand(pipeline, store)?;
            Ok((e.graph, e.points))
        }
        None => Ok((pilot, Vec::new())),
    }
}

/// A number option whose default `--help` shows as 1e-13, not 0.0000000000001.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sci(pub f64);

impl std::fmt::Display for Sci {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
            write!(f, "{v:e}")
        } else {
            write!(f, "{v}")
        }
    }
}

impl std::str::FromStr for Sci {
    type Err = std::num::ParseFloatError;
    fn from_str(s: &str) -> Result<Sci, Self::Err> {
        s.parse().map(Sci)
    }
}

/// The dynamics a run integrates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Model {
    /// Reservoir dissipation: drag against the affine flow (m = 0).
    Rd,
    /// Contact dissipation: drag between disks in contact, with a disk mass (1 unless set).
    Cd,
}

impl Model {
    /// The physics' model this option names.
    pub fn model(self) -> crate::physics::Model {
        match self {
            Model::Rd => crate::physics::Model::Rd,
            Model::Cd => crate::physics::Model::Cd,
        }
    }

    pub fn name(self) -> &'static str {
        self.model().name()
    }
}

/// How a run is stepped (`--integrator`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum IntegratorName {
    /// Heun at the time step dt (the paper's protocol; every model).
    Heun,
    /// Damped Runge-Kutta-Chebyshev in steps of whole dt (RD only).
    Rkc,
}

impl IntegratorName {
    /// The integrator with RKC's step bound (checked against its range; a bound given to
    /// Heun is refused, since Heun would ignore it).
    pub fn integrator(self, max_step: Option<f64>) -> crate::Result<crate::physics::dynamics::Integrator> {
        self.with_tolerance(max_step, None)
    }

    /// As [`IntegratorName::integrator`]; with a `tolerance`, RKC's steps follow the local
    /// error (at most `max_step` when one is given).
    pub fn with_tolerance(
        self,
        max_step: Option<f64>,
        tolerance: Option<f64>,
    ) -> crate::Result<crate::physics::dynamics::Integrator> {
        use crate::physics::dynamics::Integrator;
        use crate::protocol::defaults::{MAX_STEP, SHEAR_TOLERANCE};
        if self == IntegratorName::Heun {
            if let Some(h) = max_step {
                return Err(crate::input_err!(
                    "--max-step {h} is the RKC step bound: give --integrator rkc with it"
                ));
            }
            if let Some(t) = tolerance {
                return Err(crate::input_err!(
                    "--tolerance {t} is the RKC error tolerance: give --integrator rkc with it"
                ));
            }
            return Ok(Integrator::Heun);
        }
        if let Some(h) = max_step {
            MAX_STEP.check("--max-step", h)?;
        }
        Ok(match tolerance {
            Some(t) => {
                SHEAR_TOLERANCE.check("--tolerance", t)?;
                Integrator::RkcControlled {
                    tolerance: t,
                    max_step: max_step.unwrap_or(f64::INFINITY),
                }
            }
            None => Integrator::Rkc {
                max_step: max_step.unwrap_or(MAX_STEP.default),
            },
        })
    }
}

/// Runs the command line; returns the process exit code (2 for bad input).
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return usage_error(e),
    };
    if !matches!(cli.command, Command::Run(_) | Command::Worker(_)) {
        // A listing piped into `head` ends quietly when the pipe closes, as cat does;
        // `run` instead drops its log lines and goes on (it must keep its work).
        // SAFETY: called before any thread starts; SIG_DFL is a valid disposition.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
    let result = match cli.command {
        Command::Run(a) => run::run(a).map(|()| 0),
        Command::Worker(a) => worker::run(a),
        Command::Slurm(a) => slurm::run(a).map(|()| 0),
        Command::Plan(a) => plan::run(a).map(|()| 0),
        Command::Status(a) => status::run(a).map(|()| 0),
        Command::Show(a) => show::run(a).map(|()| 0),
        Command::Export(a) => export::run(a).map(|()| 0),
        Command::Draw(a) => draw::run(a).map(|()| 0),
        Command::Gc(a) => gc::run(a).map(|()| 0),
        Command::Measure(a) => measure::run(a).map(|()| 0),
        Command::Relax(a) => relax::run(a).map(|()| 0),
        Command::Simulate(a) => simulate::run(a).map(|()| 0),
        Command::Verify(a) => verify::run(a),
        Command::Bench(a) => bench::run(a).map(|()| 0),
        Command::Completions(a) => completions::run(a).map(|()| 0),
    };
    match result {
        Ok(code) => code,
        Err(crate::Error::Interrupted(why)) => {
            // Not an error: the user asked it to stop.
            eprintln!("stopped: {why}");
            crate::engine::sysinfo::stopped_exit_code()
        }
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}

/// A command line clap refused, said in one line as every other error is (help and
/// version requests print as clap prints them). Returns the exit code.
fn usage_error(e: clap::Error) -> i32 {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        let _ = e.print();
        return e.exit_code();
    }
    let text = e.render().to_string();
    eprintln!(
        "error: {} (see jampipe --help, or jampipe COMMAND --help)",
        first_paragraph(&text)
    );
    2
}

/// The first paragraph of clap's message on one line: a missing argument's name is on the
/// lines below "the following required arguments were not provided:".
fn first_paragraph(text: &str) -> String {
    let lines: Vec<&str> = (text.lines().map(str::trim))
        .skip_while(|l| l.is_empty())
        .take_while(|l| !l.is_empty())
        .collect();
    match lines.join(" ") {
        one if one.is_empty() => "bad arguments".to_string(),
        one => one.trim_start_matches("error: ").to_string(),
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
