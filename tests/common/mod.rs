//! Helpers shared by the integration tests.
#![allow(dead_code)]

use jampipe::physics::State;
use jampipe::physics::rd::{Rd, RdParams};

/// A sheared dense state: random start relaxed and sheared by RD.
pub fn sheared_state(n: usize, phi: f64, gdot: f64, steps: u64, seed: u64) -> State {
    let mut sim = Rd::new(
        State::random(n, phi, seed).unwrap(),
        RdParams {
            gdot,
            ..Default::default()
        },
    )
    .unwrap();
    for _ in 0..steps {
        sim.step(false).unwrap();
    }
    sim.into_state()
}

/// Runs `f` on a rayon pool with `threads` threads.
pub fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// Asserts that two results directories hold the same files with the same bytes, but for
/// what records time (timings.csv, the CPU-time figure, the `cpu_seconds` columns of the
/// tables); returns the number of files compared.
pub fn assert_same_results(a: &std::path::Path, b: &std::path::Path) -> usize {
    let (mut left, mut right) = (files_under(a), files_under(b));
    left.sort();
    right.sort();
    let names: Vec<_> = left.iter().map(|f| f.strip_prefix(a).unwrap().to_path_buf()).collect();
    let theirs: Vec<_> = right.iter().map(|f| f.strip_prefix(b).unwrap().to_path_buf()).collect();
    assert_eq!(names, theirs, "the same result files");
    let mut compared = 0;
    for name in names {
        let shown = name.display().to_string();
        if shown.ends_with("timings.csv") || shown.contains("cpu_time") {
            continue;
        }
        let (x, y) = (
            std::fs::read(a.join(&name)).unwrap(),
            std::fs::read(b.join(&name)).unwrap(),
        );
        if shown.ends_with(".csv") {
            let (x, y) = (String::from_utf8(x).unwrap(), String::from_utf8(y).unwrap());
            assert_eq!(without_cpu(&x), without_cpu(&y), "{shown}");
        } else {
            assert!(x == y, "{shown} differs");
        }
        compared += 1;
    }
    compared
}

/// A CSV table without its CPU seconds columns (timings).
pub fn without_cpu(table: &str) -> String {
    let mut lines = table.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let keep: Vec<bool> = header.iter().map(|h| !h.contains("cpu_seconds")).collect();
    let pick = |line: &str| -> String {
        let cells: Vec<&str> = line.split(',').collect();
        let kept: Vec<&str> = cells.iter().zip(&keep).filter(|(_, k)| **k).map(|(c, _)| *c).collect();
        kept.join(",")
    };
    std::iter::once(pick(&header.join(",")))
        .chain(lines.map(pick))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Every file under `dir`, at any depth.
pub fn files_under(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files_under(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// Copies the files and folders under `from` into `to` (created as needed).
pub fn copy_tree(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if src.is_dir() {
            copy_tree(&src, &dst);
        } else {
            std::fs::copy(&src, &dst).unwrap();
        }
    }
}

/// The jampipe binary run in `dir` with `args`, blind to the user's $JAMPIPE_STORE.
pub fn jampipe_in(dir: &std::path::Path, args: &[&str]) -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_jampipe"));
    c.current_dir(dir).args(args).env_remove("JAMPIPE_STORE");
    c
}

/// (key, status, payload digest) of every stage of `pipeline` in `store`, from
/// `jampipe plan --json` run in `dir` (the manifests record wall times, the digests not).
pub fn plan_digests(dir: &std::path::Path, pipeline: &str, store: &str) -> Vec<(String, String, String)> {
    let out = jampipe_in(dir, &["plan", pipeline, "--json", "--store", store])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let field = |s: &serde_json::Value, k: &str| s[k].as_str().unwrap_or("").to_string();
    v.as_array()
        .unwrap()
        .iter()
        .map(|s| (field(s, "key"), field(s, "status"), field(s, "digest")))
        .collect()
}

/// `jampipe run PIPELINE` in `dir` to the end, one stage at a time on one thread, with
/// results in `<store>-results/<study>`; asserts it succeeded.
pub fn run_to_end(dir: &std::path::Path, pipeline: &str, store: &str) -> std::process::Output {
    let results = format!("{store}-results");
    let args = [
        "run",
        pipeline,
        "--store",
        store,
        "--results",
        &results,
        "--threads",
        "1",
        "--jobs",
        "1",
    ];
    let out = jampipe_in(dir, &args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    out
}

/// Runs the relaxation `s` from `state` in segments of `len` steps, its progress encoded
/// and decoded (what a checkpoint holds) after every segment when `resume`: the record,
/// and how many segment ends had a rise pending between two curve points.
pub fn in_segments(
    state: &State,
    s: &jampipe::protocol::relax::RelaxSettings,
    len: u64,
    resume: bool,
) -> (jampipe::protocol::relax::Relaxation, usize) {
    use jampipe::protocol::relax::{self, Next};
    use jampipe::study::payload;
    let stop = std::sync::atomic::AtomicBool::new(false);
    let (mut at, mut pending) = (relax::start(state, s), 0);
    loop {
        match relax::advance(at, len, s, &stop).unwrap() {
            Next::Continue(next) => {
                pending += usize::from(next.pending_peak());
                at = match resume {
                    true => payload::decode(&payload::encode(&*next)).unwrap(),
                    false => *next,
                };
            }
            Next::Done(r, ..) => return (*r, pending),
        }
    }
}
