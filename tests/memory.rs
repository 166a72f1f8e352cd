//! Memory before work: a study (or a simulation) that cannot fit in the memory this
//! process may use is refused before anything is computed or stored, under `ulimit -v`
//! as under the machine's own limit, and `slurm` asks for the memory the study needs (and
//! refuses a path it cannot write into its script exactly). An analysis streams its
//! parents: its peak memory does not grow with the number of snapshots it reads.

mod common;

use std::process::Command;

/// A study whose largest stage has 2^24 disks (about 6.7 GB).
const BIG: &str = "study: big
grid: {n: [1024, 16777216], phi: [0.84], gdot: [1.0e-4]}
shear: {start_strain: 0.1, strain: 0.1, snapshot_every: 0.1}
";

/// `jampipe ARGS` in `dir` under an address-space limit of `kb` KiB (`ulimit -v`).
fn limited(dir: &std::path::Path, kb: u64, args: &str) -> std::process::Output {
    Command::new("bash")
        .current_dir(dir)
        .env_remove("JAMPIPE_STORE")
        .arg("-c")
        .arg(format!("ulimit -v {kb}; exec {} {args}", env!("CARGO_BIN_EXE_jampipe")))
        .output()
        .unwrap()
}

#[test]
fn a_study_too_large_for_the_memory_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("big.yaml"), BIG).unwrap();
    for command in ["run", "worker"] {
        let started = std::time::Instant::now();
        let out = limited(dir.path(), 3_000_000, &format!("{command} big.yaml --store s"));
        let said = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{command}: {said}");
        assert!(said.contains("n=16777216") && said.contains("6.7 GB"), "{said}");
        assert!(said.contains("is available here"), "{said}");
        assert!(started.elapsed().as_secs_f64() < 5.0, "refused before the work");
        assert!(!dir.path().join("s").exists(), "{command} created no store");
    }
    // The same stage alone, by `simulate`: refused (exit 2), not aborted (134).
    let out = limited(
        dir.path(),
        3_000_000,
        "simulate --n 16777216 --phi 0.84 --gdot 1e-4 --strain 1e-6",
    );
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn slurm_asks_for_the_memory_of_the_largest_stage() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("big.yaml"), BIG).unwrap();
    let store = dir.path().join("store");
    let script = |extra: &[&str]| {
        let mut args = vec!["slurm", "big.yaml", "--workers", "2", "--dry-run", "--store"];
        args.push(store.to_str().unwrap());
        args.extend_from_slice(extra);
        let out = common::jampipe_in(dir.path(), &args).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap()
    };
    // 2^24 disks x 400 bytes x 1.25, in MiB, once per core.
    let per_core = (16777216.0 * 400.0 * 1.25 / 1048576.0f64).ceil();
    assert!(script(&[]).contains(&format!("#SBATCH --mem={per_core:.0}M\n")));
    let two = script(&["--cpus-per-task", "2"]);
    assert!(
        two.contains(&format!(
            "#SBATCH --mem={:.0}M\n",
            (2.0 * 16777216.0 * 400.0 * 1.25 / 1048576.0f64).ceil()
        )),
        "{two}"
    );
    assert!(script(&["--mem", "64G"]).contains("#SBATCH --mem=64G\n"));
}

#[test]
fn slurm_refuses_a_pipeline_path_that_is_not_utf8() {
    use std::os::unix::ffi::OsStrExt;
    let dir = tempfile::tempdir().unwrap();
    let name = std::ffi::OsStr::from_bytes(b"p\xff.yaml");
    std::fs::write(dir.path().join(name), BIG).unwrap();
    let store = dir.path().join("store");
    let out = common::jampipe_in(dir.path(), &["slurm"])
        .arg(name)
        .args(["--workers", "2", "--dry-run", "--store"])
        .arg(&store)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{said}");
    assert!(said.contains("not UTF-8"), "{said}");
}

#[test]
fn plan_shows_each_stage_kinds_memory_and_the_peak() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("big.yaml"), BIG).unwrap();
    let out = common::jampipe_in(dir.path(), &["plan", "big.yaml", "--store", "s"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let line = said
        .lines()
        .find(|l| l.starts_with("memory per stage:"))
        .expect("a memory line");
    // 2^24 disks x 400 bytes = 6711 MB, for each simulation kind; the peak names its stage.
    assert!(
        line.contains("init 6711 MB (n=16777216)") && line.contains("snapshot 6711 MB"),
        "{line}"
    );
    assert!(
        line.contains("; peak 6711 MB (") && line.contains("available here"),
        "{line}"
    );
}

/// Sixteen snapshots of 65536 disks at a strain of 1e-5 each (one or two steps apiece), and
/// no relaxations: the point's analyze stage has sixteen parents of about 2.2 MB decoded.
const WIDE: &str = "study: wide
model: rd
grid: {n: [65536], phi: [0.80], gdot: [1.0e-5]}
seeds: 1
shear: {start_strain: 1.0e-5, equilibrate_strain: 1.0e-5, strain: 1.6e-4, snapshot_every: 1.0e-5, sample_every: 1.0e-5}
";

/// Runs `jampipe ARGS` in `dir` to its end; its exit code and peak resident memory (KB),
/// from wait4, which reports this one child's peak (getrusage would give the largest of
/// every child so far).
fn peak_kb(dir: &std::path::Path, args: &[&str]) -> (i32, i64) {
    let child = common::jampipe_in(dir, args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut status = 0;
    // SAFETY: rusage is plain data, written by wait4 for the child spawned just above.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = unsafe { libc::wait4(child.id() as i32, &mut status, 0, &mut usage) };
    assert_eq!(pid, child.id() as i32, "wait4");
    (libc::WEXITSTATUS(status), usage.ru_maxrss)
}

#[test]
fn an_analysis_holds_one_parent_at_a_time() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("wide.yaml"), WIDE).unwrap();
    let run = ["run", "wide.yaml", "--store", "s", "--results", "r", "-q"];
    assert_eq!(peak_kb(dir.path(), &run).0, 0, "the study runs");
    // Remove the analyses, so that the next run computes them alone from the stored
    // snapshots (and writes the results).
    let out = common::jampipe_in(dir.path(), &["plan", "wide.yaml", "--json", "--store", "s"])
        .output()
        .unwrap();
    let stages: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let analyses: Vec<&str> = (stages.as_array().unwrap().iter())
        .filter(|s| s["kind"] == "analyze" || s["kind"] == "fit")
        .map(|s| s["key"].as_str().unwrap())
        .collect();
    assert_eq!(analyses.len(), 2, "{stages}");
    for key in analyses {
        std::fs::remove_dir_all(dir.path().join(format!("s/objects/{}/{key}", &key[..2]))).unwrap();
    }
    let (code, kb) = peak_kb(dir.path(), &run);
    assert_eq!(code, 0, "the analyses run");
    // Measured: 17 MB streamed; 52 MB with the sixteen parents decoded at once (a break
    // made on purpose in compute.rs). Sixteen states are 35 MB: the bound lets in about
    // five.
    assert!(
        kb < 28_000,
        "the analysis peaked at {kb} KB: are its parents held at once?"
    );
}
