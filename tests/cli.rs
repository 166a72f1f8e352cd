//! The command line as a user meets it: outputs, files and errors.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn jampipe(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_jampipe"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn scratch(name: &str) -> PathBuf {
    static SWEPT: std::sync::Once = std::sync::Once::new();
    SWEPT.call_once(remove_dead_scratch);
    let dir = std::env::temp_dir().join(format!("jampipe-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Removes the scratch directories of earlier test processes that have ended (a test
/// binary cannot remove its own at exit: the tests share it until the last one ends).
fn remove_dead_scratch() {
    let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name.strip_prefix("jampipe-cli-").and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn simulate_writes_trace_and_state_that_measure_reads() {
    let (trace, out) = (scratch("t.csv"), scratch("s.xyz"));
    let o = jampipe(&[
        "simulate",
        "--n",
        "64",
        "--phi",
        "0.85",
        "--seed",
        "3",
        "--gdot",
        "1e-3",
        "--steps",
        "250",
        "--trace",
        trace.to_str().unwrap(),
        "--every",
        "50",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(&trace).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows[0], "step,time,strain,energy,pressure,shear_stress,z");
    assert_eq!(rows.len(), 1 + 6, "rows at steps 0, 50, ..., 250");
    assert!(rows[1].starts_with("0,0,0,"));
    let last: Vec<f64> = rows[6].split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(last[0], 250.0);
    assert!((last[1] - 50.0).abs() < 1e-12 && (last[2] - 0.05).abs() < 1e-12);

    let m = jampipe(&["measure", out.to_str().unwrap(), "--json"]);
    assert!(m.status.success(), "{}", stderr(&m));
    let v: serde_json::Value = serde_json::from_str(&stdout(&m)).unwrap();
    // The trace's last z is the contact number of the state written.
    assert_eq!(v["z"].as_f64().unwrap(), last[6], "{csv}");
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    keys.sort();
    let mut want = vec![
        "n",
        "phi",
        "box",
        "strain",
        "energy",
        "energy_per_particle",
        "pressure",
        "shear_stress",
        "contacts",
        "z",
        "z_no_rattlers",
        "rattlers",
    ];
    want.sort();
    assert_eq!(keys, want);
    assert_eq!(v["n"], 64);
    // The final state's energy agrees with the trace's last row (same configuration).
    let e = v["energy"].as_f64().unwrap();
    assert!(
        (e - last[3]).abs() <= 1e-12 * e.abs(),
        "measure {e} vs trace {}",
        last[3]
    );
    assert!((v["phi"].as_f64().unwrap() - 0.85).abs() < 1e-12);
    // Both numbers above come from one observables code: the file's energy and contacts
    // by brute force over all pairs, from its own columns and sheared box.
    let (energy, contacts) = energy_and_contacts(&std::fs::read_to_string(&out).unwrap());
    assert_eq!(v["contacts"].as_f64().unwrap(), contacts as f64);
    assert!((e - energy).abs() <= 1e-12 * energy, "measure {e} vs pairs {energy}");
    assert_eq!(v["z"].as_f64().unwrap(), 2.0 * contacts as f64 / 64.0);
}

/// E = sum over pairs of (1 - r/d)^2 / 2 (eps = 1) and the number of overlapping pairs of
/// an extended XYZ state, every pair by its nearest image in the Lees-Edwards box.
fn energy_and_contacts(xyz: &str) -> (f64, usize) {
    let mut lines = xyz.lines();
    let n: usize = lines.next().unwrap().trim().parse().unwrap();
    let header = lines.next().unwrap();
    let lattice: Vec<f64> = header
        .split('"')
        .nth(1)
        .unwrap()
        .split(' ')
        .map(|v| v.parse().unwrap())
        .collect();
    let (l, shift) = (lattice[0], lattice[3]);
    let disks: Vec<(f64, f64, f64)> = (lines.take(n))
        .map(|line| {
            let c: Vec<f64> = line
                .split_whitespace()
                .skip(1)
                .take(4)
                .map(|v| v.parse().unwrap())
                .collect();
            (c[0], c[1], c[3])
        })
        .collect();
    let (mut energy, mut contacts) = (0.0, 0);
    for i in 0..n {
        for j in i + 1..n {
            let (mut dx, mut dy) = (disks[i].0 - disks[j].0, disks[i].1 - disks[j].1);
            let k = (dy / l).round();
            (dx, dy) = (dx - k * shift, dy - k * l);
            dx -= (dx / l).round() * l;
            let (r, d) = ((dx * dx + dy * dy).sqrt(), disks[i].2 + disks[j].2);
            if r < d {
                energy += 0.5 * (1.0 - r / d).powi(2);
                contacts += 1;
            }
        }
    }
    (energy, contacts)
}

#[test]
fn strain_sets_the_step_count() {
    let trace = scratch("strain.csv");
    let o = jampipe(&[
        "simulate",
        "--n",
        "16",
        "--phi",
        "0.8",
        "--gdot",
        "0.01",
        "--strain",
        "0.1",
        "--trace",
        trace.to_str().unwrap(),
        "--every",
        "10",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(&trace).unwrap();
    let last = csv.lines().last().unwrap();
    assert!(
        last.starts_with("50,10,"),
        "0.1 / (0.01 * 0.2) = 50 steps; last row {last}"
    );
}

#[test]
fn bad_input_is_a_one_line_error_with_exit_code_2() {
    let missing = scratch("missing.xyz");
    let malformed = scratch("bad.xyz");
    std::fs::write(
        &malformed,
        "3\nLattice=\"10 0 0 0 10 0 0 0 1\" Properties=species:S:1:pos:R:3:radius:R:1\nS 1 1 0 0.5\nL 2 2 0 -0.5\n",
    )
    .unwrap();
    // A count line far beyond what the file holds (it once tried to allocate for it).
    let huge = scratch("huge.xyz");
    std::fs::write(
        &huge,
        "4611686018427387904\nLattice=\"10 0 0 0 10 0 0 0 1\" Properties=species:S:1:pos:R:3:radius:R:1\nS 1 1 0 0.5\n",
    )
    .unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["measure", huge.to_str().unwrap()],
            "file ends after 1 of 4611686018427387904",
        ),
        (vec!["simulate", "--n", "17", "--phi", "0.8", "--steps", "1"], "n = 17"),
        (vec!["simulate", "--n", "8", "--phi", "0.8", "--steps", "1"], "n = 8"),
        (
            vec!["simulate", "--n", "64", "--phi", "1.5", "--steps", "1"],
            "phi = 1.5",
        ),
        (
            vec!["simulate", "--n", "64", "--phi", "0.8", "--dt", "-0.1", "--steps", "1"],
            "dt = -0.1",
        ),
        (
            vec!["simulate", "--n", "64", "--phi", "0.8", "--gdot", "NaN", "--steps", "1"],
            "gdot = NaN",
        ),
        (
            vec![
                "simulate", "--n", "64", "--phi", "0.8", "--gdot", "-1e-3", "--steps", "1",
            ],
            "gdot = -0.001",
        ),
        (
            vec!["simulate", "--n", "64", "--phi", "0.8", "--strain", "1"],
            "--gdot > 0",
        ),
        (vec!["measure", missing.to_str().unwrap()], "no such file"),
        (
            vec!["measure", malformed.to_str().unwrap()],
            "bad.xyz:4: radius -0.5 must be positive",
        ),
        (vec!["bench", "--threads", "0"], "threads = 0"),
        // Checked before the table's header is printed.
        (vec!["bench", "--n", "15"], "n = 15"),
        // Refused before the work, not after it (a long run would be lost).
        (
            vec![
                "simulate",
                "--n",
                "64",
                "--phi",
                "0.8",
                "--steps",
                "100000000",
                "--out",
                "/no/such/dir/o.xyz",
            ],
            "the directory /no/such/dir does not exist",
        ),
        // A configuration where a pipeline goes: one short line, not the file quoted.
        (vec!["plan", huge.to_str().unwrap()], "not a pipeline file"),
        // clap's own refusals, their names included (it puts them on the lines below).
        (vec!["run"], "required arguments were not provided: <PIPELINE>"),
        (vec!["simulate", "--n", "64", "--what"], "unexpected argument '--what'"),
    ];
    for (args, want) in cases {
        let o = jampipe(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: expected '{want}' in: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: one line, got: {err}");
        assert!(
            stdout(&o).is_empty(),
            "{args:?}: nothing on stdout, got: {}",
            stdout(&o)
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn unstable_time_step_fails_clearly() {
    let o = jampipe(&[
        "simulate", "--n", "64", "--phi", "0.85", "--dt", "0.9", "--steps", "200",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("stability limit") && stderr(&o).contains("dt = 0.9"),
        "{}",
        stderr(&o)
    );
    // Beyond the range any state accepts: an input error before any step.
    let o = jampipe(&["simulate", "--n", "64", "--phi", "0.85", "--dt", "5", "--steps", "200"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("dt must lie in (0, 1] tau_0"), "{}", stderr(&o));
}

#[test]
fn reruns_and_thread_counts_write_identical_files() {
    let run = |threads: &str, tag: &str| {
        let (trace, out) = (
            scratch(&format!("rerun-{tag}.csv")),
            scratch(&format!("rerun-{tag}.xyz")),
        );
        let o = jampipe(&[
            "simulate",
            "--n",
            "2048",
            "--phi",
            "0.84",
            "--seed",
            "5",
            "--gdot",
            "1e-3",
            "--steps",
            "300",
            "--threads",
            threads,
            "--trace",
            trace.to_str().unwrap(),
            "--every",
            "25",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        (std::fs::read(trace).unwrap(), std::fs::read(out).unwrap())
    };
    let first = run("1", "a");
    assert_eq!(run("1", "b"), first, "a rerun changed the output");
    assert_eq!(run("2", "c"), first, "two threads changed the output");
}

#[test]
fn cd_runs_from_an_rd_state_and_its_files_carry_velocities() {
    let (rd_out, cd_out, trace) = (scratch("rd.xyz"), scratch("cd.xyz"), scratch("cd.csv"));
    let s = |p: &PathBuf| p.to_str().unwrap().to_string();
    let o = jampipe(&[
        "simulate",
        "--n",
        "256",
        "--phi",
        "0.84",
        "--gdot",
        "1e-3",
        "--steps",
        "2000",
        "--out",
        &s(&rd_out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // From random positions CD at dt = 0.2 is refused with the limit named.
    let o = jampipe(&[
        "simulate", "--model", "cd", "--n", "256", "--phi", "0.84", "--steps", "10",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("dt = 0.2 with m = 1") && stderr(&o).contains("at most"),
        "{}",
        stderr(&o)
    );
    let o = jampipe(&[
        "simulate",
        "--model",
        "cd",
        "--mass",
        "1",
        "--config",
        &s(&rd_out),
        "--gdot",
        "1e-3",
        "--steps",
        "500",
        "--trace",
        &s(&trace),
        "--every",
        "100",
        "--out",
        &s(&cd_out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let t = std::fs::read_to_string(&trace).unwrap();
    assert!(
        t.starts_with(
            "step,time,strain,energy,pressure,shear_stress,kinetic_energy,shear_stress_el,shear_stress_dis,pressure_el,pressure_dis,z\n"
        ),
        "{t}"
    );
    assert_eq!(t.lines().count(), 7);
    let m = jampipe(&["measure", &s(&cd_out), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&m.stdout).unwrap();
    let (el, dis, total) = (
        v["shear_stress_el"].as_f64().unwrap(),
        v["shear_stress_dis"].as_f64().unwrap(),
        v["shear_stress"].as_f64().unwrap(),
    );
    assert!(
        (el + dis - total).abs() < 1e-15 && dis > 0.0 && v["kinetic_energy"].as_f64().unwrap() > 0.0,
        "{v}"
    );
    // CD relaxations: no spectral cross-check, no early stop.
    let r = jampipe(&[
        "relax",
        &s(&cd_out),
        "--model",
        "cd",
        "--json",
        "--floor",
        "1e-9",
        "--fit-max",
        "1e-5",
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert!(v["tau_spec"].is_null() && v["steps"].as_u64().unwrap() > 0, "{v}");
    let r = jampipe(&["relax", &s(&cd_out), "--model", "cd", "--early-stop"]);
    assert_eq!(r.status.code(), Some(2), "{}", stderr(&r));
}

#[test]
fn a_dilute_box_gets_a_bounded_cell_grid() {
    // phi = 1e-300 makes L about 1e150 small diameters: a grid of cells of the cutoff's
    // width could not be allocated (it once panicked), so the cells are wider.
    let o = jampipe(&["simulate", "--n", "64", "--phi", "1e-300", "--steps", "10"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// `jampipe draw` pictures a configuration as SVG or PNG: every disk (and images across
/// the edges) as a circle, the contacts as lines, the caption with N and z_1; with
/// --relax the relaxed state. Other extensions are refused before any work.
#[test]
fn draw_pictures_a_configuration() {
    let state = scratch("draw.xyz");
    let o = jampipe(&[
        "simulate",
        "--n",
        "64",
        "--phi",
        "0.82",
        "--seed",
        "4",
        "--gdot",
        "1e-3",
        "--steps",
        "4000",
        "--out",
        state.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = scratch("draw.svg");
    let o = jampipe(&["draw", state.to_str().unwrap(), "-o", svg.to_str().unwrap(), "--relax"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("relaxed: floor"), "{}", stderr(&o));
    let text = std::fs::read_to_string(&svg).unwrap();
    // Two circles (fill, edge) per disk image, at least one image per disk.
    assert!(
        text.matches("<circle").count() >= 2 * 64,
        "{} circles",
        text.matches("<circle").count()
    );
    assert!(text.contains("N = 64") && text.contains("z_1 = 3."), "caption missing");
    assert!(
        text.matches("<polyline").count() + text.matches("<path").count() > 50,
        "contact lines missing"
    );
    let png = scratch("draw.png");
    let o = jampipe(&["draw", state.to_str().unwrap(), "-o", png.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    let o = jampipe(&["draw", state.to_str().unwrap(), "-o", "x.jpg"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains(".png or .svg"), "{}", stderr(&o));
}

/// The near-jamming classification's CD case, pinned: a CD relaxation (N = 256, phi =
/// 0.82, sheared at 1e-4 after an RD start) whose p(t) jumps once in the fit window from a
/// collision is cut at the jump, its few points after it refused as no single
/// exponential (`not_exponential`), reaches the floor and is not called jammed. (RD's cases, jammed above phi_J and a slow decay, are in tests/relax.rs.)
#[test]
fn a_cd_collision_is_cut_off_the_fit_and_not_called_jammed() {
    let (rd, cd) = (scratch("collide-rd.xyz"), scratch("collide-cd.xyz"));
    let run = |args: &[&str]| {
        let o = jampipe(args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        stdout(&o)
    };
    run(&[
        "simulate",
        "--n",
        "256",
        "--phi",
        "0.82",
        "--seed",
        "4",
        "--gdot",
        "1e-3",
        "--steps",
        "5000",
        "--out",
        rd.to_str().unwrap(),
    ]);
    run(&[
        "simulate",
        "--config",
        rd.to_str().unwrap(),
        "--model",
        "cd",
        "--gdot",
        "1e-4",
        "--steps",
        "5000",
        "--out",
        cd.to_str().unwrap(),
    ]);
    // The curve keeps the top of every rise between its grid points (relax version 5):
    // measured, 6 such tops here, 3 of them collisions (more than 2x) from or into the
    // window, the last 1 point before the window's end, so there is nothing left to fit
    // (since CD's curves take a point per 0.1 of ln p in the window, plain positions see
    // 4 collisions and 1 point after the last, compensated ones 3 and a stretch after
    // it that spans less than a decade of p: `too_short`)
    // (with relax version 4, which saw one collision: `not_exponential` over 5 points
    // on plain positions, `too_few_points_4` compensated). Plain positions (CD's
    // relaxations before they were compensated) and compensated ones agree on no tau_1;
    // floor after 75 201 and 74 781 steps.
    for plain in [true, false] {
        let mut args = vec!["relax", cd.to_str().unwrap(), "--model", "cd", "--json"];
        if plain {
            args.push("--plain-positions");
        }
        let v: serde_json::Value = serde_json::from_str(&run(&args)).unwrap();
        assert_eq!(
            (v["ending"].as_str(), v["jammed"].as_bool()),
            (Some("floor"), Some(false)),
            "{v}"
        );
        let (jumps, fit) = if plain {
            (4, "too_few_points_1")
        } else {
            (3, "too_short")
        };
        assert_eq!(v["fit_jumps"].as_u64(), Some(jumps), "{v}");
        assert_eq!(v["fit"], fit, "{v}");
        assert!(v["tau1"].is_null(), "{v}");
        assert_eq!(v["steps"].as_u64(), Some(if plain { 75_201 } else { 74_781 }), "{v}");
    }
}

#[test]
fn completion_scripts_complete_subcommands_and_options() {
    let o = jampipe(&["completions", "bash"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let script = scratch("completions").join("jampipe.bash");
    std::fs::create_dir_all(script.parent().unwrap()).unwrap();
    std::fs::write(&script, &o.stdout).unwrap();
    // Load the script in bash and ask it what `jampipe r<TAB>` and `jampipe run --qu<TAB>`
    // complete to, as bash would on a key press.
    // bash calls the function with the command, the word being completed and the one before.
    let ask = |words: &str, cword: usize| {
        let w: Vec<&str> = words.split(' ').collect();
        let line = format!(
            "source {}; COMP_WORDS=({words}); COMP_CWORD={cword}; COMP_LINE='{words}'; COMP_POINT=${{#COMP_LINE}}; _jampipe jampipe {} {}; echo \"${{COMPREPLY[@]}}\"",
            script.display(),
            w[cword],
            w[cword - 1]
        );
        let out = Command::new("bash").args(["-c", &line]).output().unwrap();
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    let sub = ask("jampipe r", 1);
    assert!(
        sub.contains("relax") && sub.contains("run") && !sub.contains("bench"),
        "{sub}"
    );
    let opt = ask("jampipe run --qu", 2);
    assert!(opt.contains("--quiet"), "{opt}");
    for shell in ["zsh", "fish"] {
        let o = jampipe(&["completions", shell]);
        assert!(o.status.success() && stdout(&o).contains("relax"), "{shell}");
    }
    let o = jampipe(&["completions", "tcsh"]);
    assert_eq!(o.status.code(), Some(2));
}

/// `relax --integrator rkc`: the same kind of record, with the integrator and the force
/// evaluations that compare its cost with Heun's; refused for CD with the reason.
#[test]
fn relax_by_rkc_reports_its_integrator_and_force_evaluations() {
    let config = scratch("rkc.xyz");
    let o = jampipe(&[
        "simulate",
        "--n",
        "128",
        "--phi",
        "0.82",
        "--seed",
        "2",
        "--gdot",
        "1e-3",
        "--steps",
        "3000",
        "--out",
        config.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let relax = |extra: &[&str]| {
        let mut args = vec!["relax", config.to_str().unwrap(), "--json", "--floor", "1e-12"];
        args.extend(extra);
        let o = jampipe(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let (heun, rkc) = (relax(&[]), relax(&["--integrator", "rkc", "--max-step", "20"]));
    assert_eq!(
        (heun["integrator"].as_str(), rkc["integrator"].as_str()),
        (Some("heun"), Some("rkc"))
    );
    let evaluations = |v: &serde_json::Value| v["force_evaluations"].as_u64().unwrap();
    assert!(evaluations(&rkc) * 3 < evaluations(&heun), "{heun}\n{rkc}");
    let tau = |v: &serde_json::Value| v["tau1"].as_f64().unwrap();
    assert!((tau(&rkc) / tau(&heun) - 1.0).abs() < 1e-3, "{heun}\n{rkc}");
    assert_eq!(heun["rattlers"], rkc["rattlers"]);
    let o = jampipe(&["relax", config.to_str().unwrap(), "--max-step", "20"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("give --integrator rkc"), "{}", stderr(&o));
    let o = jampipe(&[
        "relax",
        config.to_str().unwrap(),
        "--model",
        "cd",
        "--integrator",
        "rkc",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("rkc is for RD"), "{}", stderr(&o));
}

#[test]
fn a_bad_output_path_is_refused_before_the_work_naming_its_option() {
    // A state to relax: 64 disks sheared briefly.
    let state = scratch("paths.xyz");
    let s = state.to_str().unwrap();
    let o = jampipe(&[
        "simulate", "--n", "64", "--phi", "0.84", "--gdot", "1e-3", "--steps", "200", "--out", s,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let results = scratch("paths-results");
    let r = results.to_str().unwrap();
    let cases: [(&[&str], &str); 5] = [
        (
            &["relax", s, "--curve", "/nonexistent/x.csv"],
            "--curve /nonexistent/x.csv",
        ),
        (&["relax", s, "--out", "/nonexistent/x.xyz"], "--out /nonexistent/x.xyz"),
        (
            &[
                "simulate",
                "--n",
                "64",
                "--phi",
                "0.84",
                "--steps",
                "10",
                "--trace",
                "/nonexistent/t.csv",
            ],
            "--trace /nonexistent/t.csv",
        ),
        (
            &["run", "pipelines/quick.yaml", "--store", "/proc/nope", "--results", r],
            "--store /proc/nope",
        ),
        (
            &["run", "pipelines/quick.yaml", "--results", "/proc/nope"],
            "--results /proc/nope",
        ),
    ];
    for (args, named) in cases {
        let started = std::time::Instant::now();
        let o = jampipe(args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(named), "{args:?} should name {named}: {err}");
        // Refused at once: nothing was simulated first.
        assert!(
            started.elapsed().as_secs_f64() < 5.0,
            "{args:?} took {:?}",
            started.elapsed()
        );
    }
    assert!(
        !std::path::Path::new(".jampipe").exists() && !std::path::Path::new("results").exists(),
        "nothing made in the checkout"
    );
}

#[test]
fn measure_stability_tells_a_minimum_from_a_sheared_state() {
    // A sheared state at phi = 0.9 is not at a minimum; its relaxation ends jammed, and
    // `measure --stability` on the relaxed file finds what the relaxation found (the file
    // keeps the low parts).
    let (sheared, relaxed) = (scratch("stab-s.xyz"), scratch("stab-r.xyz"));
    let s = |p: &PathBuf| p.to_str().unwrap().to_string();
    let o = jampipe(&[
        "simulate",
        "--n",
        "64",
        "--phi",
        "0.9",
        "--seed",
        "5",
        "--gdot",
        "1e-3",
        "--steps",
        "500",
        "--out",
        &s(&sheared),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = jampipe(&["relax", &s(&sheared), "--json", "--out", &s(&relaxed)]);
    assert!(r.status.success(), "{}", stderr(&r));
    let r: serde_json::Value = serde_json::from_str(&stdout(&r)).unwrap();
    assert_eq!(r["ending"], "jammed");
    let look = |f: &PathBuf| {
        let m = jampipe(&["measure", &s(f), "--stability", "--json"]);
        assert!(m.status.success(), "{}", stderr(&m));
        serde_json::from_str::<serde_json::Value>(&stdout(&m)).unwrap()["stability"].clone()
    };
    let before = look(&sheared);
    assert_ne!(before["verdict"], "jammed", "{before}");
    let after = look(&relaxed);
    assert_eq!(after["verdict"], "jammed", "{after}");
    // The file holds the disks in id order, the relaxation in cell order, so Lanczos
    // starts from another vector: the eigenvalue agrees to its tolerance (1 %; measured
    // 3e-7 relative).
    let (a, b) = (
        after["hessian_min"].as_f64().unwrap(),
        r["hessian_min"].as_f64().unwrap(),
    );
    assert!((a - b).abs() <= 1e-2 * b, "{a} vs {b}");
    assert_eq!(after["newton_steps"], 0, "the written minimum is balanced: {after}");
    assert!(after["hessian_products"].as_u64().unwrap() > 0 && after["seconds"].as_f64().unwrap() >= 0.0);
    let text = stdout(&jampipe(&["measure", &s(&relaxed), "--stability"]));
    assert!(
        text.contains("stability            jammed") && text.contains("hessian_min"),
        "{text}"
    );
    // relax's text says what the minimum is.
    let text = stdout(&jampipe(&["relax", &s(&sheared)]));
    assert!(
        text.contains("ending      jammed") && text.contains("minimum     lowest Hessian eigenvalue "),
        "{text}"
    );
}

#[test]
fn measure_stability_names_a_hypostatic_core_apart_from_an_empty_one() {
    // Relaxed below jamming, the rattler-free disks keep contacts but too few for a rigid
    // network (the relaxation's z_1); far below, every disk is a rattler. The jamming
    // test says "no rigid core" to both, and measure says which it is.
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let verdict = |phi: &str, name: &str| {
        let (sheared, relaxed) = (scratch(&format!("{name}-s.xyz")), scratch(&format!("{name}-r.xyz")));
        let args = [
            "simulate", "--n", "64", "--phi", phi, "--gdot", "1e-3", "--steps", "2000", "--seed", "2",
        ];
        let o = jampipe(&[&args[..], &["--out", &s(&sheared)]].concat());
        assert!(o.status.success(), "{}", stderr(&o));
        let r = jampipe(&["relax", &s(&sheared), "--json", "--out", &s(&relaxed)]);
        assert!(r.status.success(), "{}", stderr(&r));
        let r: serde_json::Value = serde_json::from_str(&stdout(&r)).unwrap();
        let m = jampipe(&["measure", &s(&relaxed), "--stability", "--json"]);
        assert!(m.status.success(), "{}", stderr(&m));
        let m: serde_json::Value = serde_json::from_str(&stdout(&m)).unwrap();
        (
            r,
            m["z_no_rattlers"].clone(),
            m["stability"]["verdict"].as_str().unwrap().to_string(),
        )
    };
    let (r, z, v) = verdict("0.80", "hypo");
    assert_eq!(r["ending"], "floor", "{r}");
    let z = z.as_f64().expect("a core is left");
    assert!(z < 4.0 && r["z1"].as_f64() == Some(z), "{z} {r}");
    assert!(
        v.starts_with("not jammed: hypostatic core") && v.contains(&format!("{z:.4}")),
        "{v}"
    );
    let (_, z, v) = verdict("0.50", "empty");
    assert!(z.is_null(), "{z}");
    assert_eq!(v, "not jammed: no rigid core (every disk is a rattler)");
}

#[test]
fn relax_out_of_a_jammed_relaxation_is_a_minimum_that_measure_agrees_with() {
    // N = 128 at phi = 0.840 (seed 3) jams; the written state's pressure, rattlers
    // included, is the printed p_end (before the rattlers were settled it was 2.9e-4 above).
    let (sheared, relaxed) = (scratch("jam-s.xyz"), scratch("jam-r.xyz"));
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let args = [
        "simulate", "--n", "128", "--phi", "0.840", "--gdot", "1e-4", "--strain", "1.0", "--seed", "3",
    ];
    let o = jampipe(&[&args[..], &["--out", &s(&sheared)]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let o = jampipe(&["relax", &s(&sheared), "--out", &s(&relaxed), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(summary["ending"], "jammed", "{summary}");
    let o = jampipe(&["measure", &s(&relaxed), "--json"]);
    let m: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let (p, p_end) = (m["pressure"].as_f64().unwrap(), summary["p_end"].as_f64().unwrap());
    assert!((p / p_end - 1.0).abs() < 1e-6, "measure {p} against p_end {p_end}");
    assert!(std::fs::read_to_string(&relaxed).unwrap().contains("rattlers_settled="));
}
