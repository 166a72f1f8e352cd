//! `jampipe bench`: throughput of the dynamics, in particle-steps per second.

use super::{Model, with_threads};
use crate::physics::State;
use crate::physics::dynamics::{Dynamics, Settings};
use crate::protocol::defaults::{DT, SKIN};
use crate::{Error, Result, input_err};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Instant;

/// Measure particle-steps per second (one Heun step of one particle) against N and threads.
///
/// Each N starts from a random state at --phi, sheared at --gdot for --warmup steps, then
/// timed for about --work particle-steps per thread count. Peak memory is the growth of the
/// process's peak resident set over the N's run, per particle. With --integrator rkc the
/// same time is sheared by error-controlled RKC (--tolerance): particle-steps then count
/// units of dt, and the force evaluations per second compare the cost of one evaluation.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Particle numbers, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "1024,4096,16384,65536,262144")]
    n: Vec<usize>,
    /// Thread counts, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    threads: Vec<usize>,
    /// Dynamics to benchmark.
    #[arg(long, value_enum, default_value_t = Model::Rd)]
    model: Model,
    /// Packing fraction.
    #[arg(long, default_value_t = 0.83)]
    phi: f64,
    /// Shear rate.
    #[arg(long, default_value_t = 1e-5)]
    gdot: f64,
    /// Warm-up steps before timing (from a random start).
    #[arg(long, default_value_t = 1000)]
    warmup: u64,
    /// Particle-steps to time per row (the step count is this over N, at least 20).
    #[arg(long, default_value_t = 4e7)]
    work: f64,
    /// Neighbour-list skin.
    #[arg(long, default_value_t = SKIN.default)]
    skin: f64,
    /// How the timed shear is stepped: heun, or rkc (RD: error-controlled, --tolerance).
    #[arg(long, value_enum, default_value_t = super::IntegratorName::Heun)]
    integrator: super::IntegratorName,
    /// RKC's error tolerance, a fraction of the RMS contact overlap (with --integrator rkc).
    #[arg(long, default_value_t = crate::protocol::defaults::SHEAR_TOLERANCE.default)]
    tolerance: f64,
    /// Print a JSON array, one object per row.
    #[arg(long)]
    json: bool,
    /// A previous `bench --json` output: adds the ratio of throughput against it.
    #[arg(long)]
    baseline: Option<PathBuf>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Row {
    pub model: String,
    /// heun or rkc (rows of older outputs are heun).
    #[serde(default = "heun")]
    pub integrator: String,
    pub n: usize,
    pub threads: usize,
    pub steps: u64,
    pub seconds: f64,
    pub particle_steps_per_s: f64,
    pub rebuilds_per_1000_steps: f64,
    pub bytes_per_particle: f64,
    #[serde(default)]
    pub neighbors_per_particle: f64,
    /// Fraction of the timed wall time spent building neighbour lists.
    #[serde(default)]
    pub build_fraction: f64,
    /// Force evaluations x N per second (0 in older outputs).
    #[serde(default)]
    pub evaluations_per_s: f64,
    #[serde(default)]
    pub ratio_to_baseline: Option<f64>,
}

fn heun() -> String {
    "heun".into()
}

/// Resident-set figures of this process from /proc (Linux), in bytes.
fn rss_bytes(field: &str) -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// Resets the kernel's peak-RSS mark to the current RSS (Linux clear_refs, value 5).
fn reset_peak_rss() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn bench_n(args: &Args, n: usize) -> Result<Vec<Row>> {
    reset_peak_rss();
    let rss0 = rss_bytes("VmRSS:").unwrap_or(0.0);
    let settings = Settings {
        model: args.model.model(),
        gdot: args.gdot,
        dt: DT.default,
        mass: crate::protocol::defaults::MASS.default,
        skin: args.skin,
        compensated: false,
        integrator: args.integrator.with_tolerance(
            None,
            (args.integrator == super::IntegratorName::Rkc).then_some(args.tolerance),
        )?,
    };
    let rd = Settings {
        model: crate::physics::Model::Rd,
        integrator: crate::physics::dynamics::Integrator::Heun,
        ..settings
    };
    // The warm-up is RD for both models: CD from a random start is unstable at dt = 0.2.
    let warm = with_threads(None, || -> Result<State> {
        let mut sim = Dynamics::new(State::random(n, args.phi, 1)?, &rd)?;
        for _ in 0..args.warmup {
            sim.step(false)?;
        }
        Ok(sim.into_state())
    })??;
    let steps = ((args.work / n as f64).ceil() as u64).max(20);
    let mut rows = Vec::new();
    for &threads in &args.threads {
        let row = with_threads(Some(threads), || -> Result<Row> {
            let mut sim = Dynamics::new(warm.clone(), &settings)?;
            advance(&mut sim, 1)?; // first list build, outside the timing
            let (builds0, build_s0, evaluations0) = (sim.list_builds(), sim.build_seconds(), sim.force_evaluations());
            let start = Instant::now();
            advance(&mut sim, steps)?;
            let seconds = start.elapsed().as_secs_f64();
            let evaluations = (sim.force_evaluations() - evaluations0) as f64;
            Ok(Row {
                model: args.model.name().into(),
                integrator: settings.integrator.name().into(),
                n,
                threads,
                steps,
                seconds,
                particle_steps_per_s: steps as f64 * n as f64 / seconds,
                rebuilds_per_1000_steps: 1000.0 * (sim.list_builds() - builds0) as f64 / steps as f64,
                bytes_per_particle: 0.0,
                neighbors_per_particle: sim.neighbors_per_particle(),
                build_fraction: (sim.build_seconds() - build_s0) / seconds,
                evaluations_per_s: evaluations * n as f64 / seconds,
                ratio_to_baseline: None,
            })
        })??;
        rows.push(row);
    }
    let peak = rss_bytes("VmHWM:").unwrap_or(0.0);
    for r in &mut rows {
        r.bytes_per_particle = (peak - rss0).max(0.0) / n as f64;
    }
    Ok(rows)
}

/// `units` steps of dt: Heun's one by one, controlled RKC's as its steps fall.
fn advance(sim: &mut Dynamics, units: u64) -> Result<()> {
    let Some((run, control)) = sim.controlled() else {
        for _ in 0..units {
            sim.step(false)?;
        }
        return Ok(());
    };
    let mut k = 0;
    while k < units {
        k += run.controlled_step(&control, units - k, |_| false)?.units;
    }
    Ok(())
}

const TABLE_HEADER: [&str; 12] = [
    "model",
    "method",
    "n",
    "threads",
    "steps",
    "particle-steps/s",
    "rebuilds/1000",
    "build %",
    "bytes/particle",
    "neighbours",
    "evaluations/s",
    "ratio",
];

fn table_line(cells: &[String; 12]) -> String {
    let widths = [5, 6, 8, 7, 9, 16, 13, 7, 14, 10, 14, 6];
    cells
        .iter()
        .zip(widths)
        .map(|(c, w)| format!("{c:>w$}"))
        .collect::<Vec<_>>()
        .join(" ")
}

impl Row {
    fn cells(&self) -> [String; 12] {
        [
            self.model.clone(),
            self.integrator.clone(),
            self.n.to_string(),
            self.threads.to_string(),
            self.steps.to_string(),
            format!("{:.4e}", self.particle_steps_per_s),
            format!("{:.2}", self.rebuilds_per_1000_steps),
            format!("{:.1}", 100.0 * self.build_fraction),
            format!("{:.1}", self.bytes_per_particle),
            format!("{:.2}", self.neighbors_per_particle),
            format!("{:.4e}", self.evaluations_per_s),
            self.ratio_to_baseline.map_or("-".into(), |r| format!("{r:.3}")),
        ]
    }
}

fn load_baseline(path: &PathBuf) -> Result<Vec<Row>> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.clone(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| input_err!("{}: not a `jampipe bench --json` output: {e}", path.display()))
}

pub fn run(args: Args) -> Result<()> {
    if let Some(&t) = args.threads.iter().find(|&&t| t == 0) {
        return Err(input_err!("threads = {t}: use at least 1 thread"));
    }
    let baseline = args.baseline.as_ref().map(load_baseline).transpose()?;
    // Every N is checked before the table starts: an error comes alone, not under a header.
    for &n in &args.n {
        crate::physics::state::validate_n_phi(n, args.phi)?;
    }
    if !args.json {
        println!("{}", table_line(&TABLE_HEADER.map(String::from)));
    }
    let mut all = Vec::new();
    for &n in &args.n {
        for mut row in bench_n(&args, n)? {
            row.ratio_to_baseline = baseline.as_ref().and_then(|b| {
                b.iter()
                    .find(|o| {
                        (&o.model, &o.integrator, o.n, o.threads) == (&row.model, &row.integrator, row.n, row.threads)
                    })
                    .map(|o| row.particle_steps_per_s / o.particle_steps_per_s)
            });
            if !args.json {
                println!("{}", table_line(&row.cells()));
            }
            all.push(row);
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&all).expect("rows serialize"));
    }
    Ok(())
}
