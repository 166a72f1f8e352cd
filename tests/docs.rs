//! The documentation cannot drift from the code: the field reference of docs/pipelines.md
//! is generated from the limits the code checks, every YAML example in the docs goes
//! through `jampipe plan`, pipelines/README.md's stages and work are `plan`'s, every
//! relative link points at a file, and README.md stays a front page.
//!
//! To regenerate the field table after changing a default or a range:
//! `JAMPIPE_WRITE_DOCS=1 cargo test --release --test docs`.

use jampipe::physics::limits::{DT, Limit, MASS, SKIN, show};
use jampipe::physics::state::{MAX_PARTICLES, MIN_PARTICLES};
use jampipe::protocol::defaults::{
    Count, DZ_MAX, FIT_MAX, FLOOR, MAX_STEP, MIN_POINTS, PHI_J, RELAX_TOLERANCE, SAMPLE_EVERY, SEGMENT_STEPS,
    SHEAR_TOLERANCE, STALL_TIME, TIME_LIMIT,
};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The markdown files a user reads.
fn documents() -> Vec<PathBuf> {
    let mut out = vec![
        root().join("README.md"),
        root().join("CONTRIBUTING.md"),
        root().join("CHANGELOG.md"),
        root().join("pipelines/README.md"),
        root().join("pipelines/early-stop/README.md"),
    ];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    out.extend(docs);
    out
}

fn limit(l: &Limit) -> (String, String) {
    (show(l.default), format!("{}{}", l.range(), l.unit))
}

fn count(c: &Count) -> (String, String) {
    let range = if c.high == u64::MAX {
        format!("at least {}", c.low)
    } else {
        format!("[{}, {}]", c.low, c.high)
    };
    (c.default.to_string(), range)
}

/// The field table: (field, default, accepted values, what it is).
fn fields() -> Vec<(String, String, String, &'static str)> {
    let given = |d: &str, r: &str| (d.to_string(), r.to_string());
    let rows: Vec<(&str, (String, String), &str)> = vec![
        (
            "study",
            given("required", "a name usable as a directory"),
            "results go to results/<study>/",
        ),
        (
            "model",
            given("rd", "rd, cd or a list"),
            "RD: drag against the affine flow; CD: drag between disks in contact",
        ),
        ("dt", limit(&DT), "Heun time step"),
        ("mass", limit(&MASS), "disk mass of CD (only with model cd)"),
        (
            "grid.n",
            given("required", &format!("even, in [{MIN_PARTICLES}, {MAX_PARTICLES}]")),
            "numbers of disks (a list)",
        ),
        ("grid.phi", given("required", "(0, 1)"), "packing fractions (a list)"),
        (
            "grid.gdot",
            given("required", "(0, 0.1] 1/tau_0"),
            "shear rates (a list)",
        ),
        (
            "grid.extra",
            given("none", "a list of {n, phi, gdot, seeds, strain}"),
            "points beyond the product of the lists, optionally with fewer seeds (a count) or another steady strain",
        ),
        (
            "seeds",
            given("1", "a count (seeds 0..count) or a list"),
            "independent shear runs per point",
        ),
        (
            "shear.ladder",
            given("none", "decreasing rates in (0, 0.1]"),
            "higher rates passed on the way down",
        ),
        (
            "shear.start_strain",
            given("equilibrate_strain", "[0, 1e4]"),
            "strain from the random start",
        ),
        (
            "shear.equilibrate_strain",
            given("required where used", "[0, 1e4]"),
            "strain discarded at every later rate (with a ladder, without start_strain, or for CD)",
        ),
        (
            "shear.strain",
            given("required", &limit(&SAMPLE_EVERY).1),
            "steady shear, sampled and snapshotted",
        ),
        (
            "shear.snapshot_every",
            given("required", &limit(&SAMPLE_EVERY).1),
            "strain between snapshots",
        ),
        (
            "shear.sample_every",
            limit(&SAMPLE_EVERY),
            "strain between samples of E, p, sigma, z",
        ),
        (
            "relax.floor",
            limit(&FLOOR),
            "a relaxation stops once p is below it (eps/d_s^2)",
        ),
        (
            "relax.fit_max",
            limit(&FIT_MAX),
            "top of the tau_1 fit window; its bottom is 10 x floor",
        ),
        (
            "relax.min_points",
            count(&MIN_POINTS),
            "fewest points of p(t) in the window for a fit",
        ),
        (
            "relax.time_limit",
            limit(&TIME_LIMIT),
            "a relaxation still above the floor then ends jammed or unfinished (or stuck, when not decaying)",
        ),
        (
            "relax.extend_to",
            given("10 x time_limit", "[time_limit, 1e9] tau_0"),
            "an unfinished relaxation is continued from its limit, 10x at a time, up to this",
        ),
        (
            "relax.stall_time",
            limit(&STALL_TIME),
            "p not down a decade for this long: look for jamming",
        ),
        (
            "relax.early_stop",
            given("false", "true or false"),
            "stop once the slowest mode dominates; tau_spec as tau_1",
        ),
        (
            "analysis.phi_j",
            limit(&PHI_J),
            "phi_J imposed in tau ~ (phi_J - phi)^-beta",
        ),
        (
            "analysis.dz_max",
            limit(&DZ_MAX),
            "tau_1 against delta z_1 over 0 < dz1 < dz_max",
        ),
        (
            "analysis.beta_window",
            given("none", "(0, 1)"),
            "fit beta only where phi_J - phi < beta_window",
        ),
        (
            "numerics.skin",
            limit(&SKIN),
            "neighbour-list skin (speed; part of the keys)",
        ),
        (
            "numerics.segment_steps",
            count(&SEGMENT_STEPS),
            "steps between canonical restarts",
        ),
        (
            "numerics.positions",
            given("compensated", "compensated or plain"),
            "RD relaxations' position update",
        ),
        (
            "numerics.integrator",
            given("heun", "heun or rkc (RD)"),
            "how relaxations are stepped",
        ),
        (
            "numerics.max_step",
            limit(&MAX_STEP),
            "longest RKC step of a relaxation (rkc only)",
        ),
        (
            "numerics.relax_tolerance",
            given("none (the time schedule)", &limit(&RELAX_TOLERANCE).1),
            "RKC relaxations by error control: largest disk error over the step's largest displacement (rkc only)",
        ),
        (
            "numerics.shear_integrator",
            given("heun", "heun or rkc (RD)"),
            "how shear stages are stepped",
        ),
        (
            "numerics.shear_tolerance",
            limit(&SHEAR_TOLERANCE),
            "largest disk error of an RKC shear step, a fraction of the RMS contact overlap",
        ),
        (
            "numerics.shear_max_step",
            given("none", &limit(&MAX_STEP).1),
            "longest RKC shear step",
        ),
        (
            "convergence.dt",
            given("the study's dt", "at least 3 distinct steps"),
            "a work-precision study over dt",
        ),
        (
            "convergence.shear",
            given("true", "true or false"),
            "also the steady shear at each dt",
        ),
        (
            "convergence.rkc",
            given("none", &limit(&MAX_STEP).1),
            "RD snapshots also relaxed by RKC with these bounds",
        ),
        (
            "convergence.rkc_tolerance",
            given("none", &limit(&RELAX_TOLERANCE).1),
            "RD snapshots also relaxed by error-controlled RKC with these tolerances",
        ),
        (
            "convergence.shear_rkc",
            given("none", &limit(&SHEAR_TOLERANCE).1),
            "RD steady shears also run by RKC with these tolerances",
        ),
        (
            "targets.tau_a",
            given("none", "(0, 1]"),
            "relative error of tau_a to reach at every point (the seeds and strain above are the pilot)",
        ),
        (
            "targets.eta_p",
            given("none", "(0, 1]"),
            "relative error of eta_p to reach",
        ),
        (
            "targets.tau_diss",
            given("none", "(0, 1]"),
            "relative error of tau_diss to reach",
        ),
        (
            "targets.z1",
            given("none", "(0, 1]"),
            "absolute error of z1_a (mean z_1) to reach",
        ),
        (
            "targets.dz1",
            given("none", "(0, 1]"),
            "absolute error of dz_a (mean finite-N delta z_1) to reach",
        ),
        (
            "targets.max_seeds",
            given("required", "[seeds, 100000]"),
            "the most seeds a point may get",
        ),
        (
            "targets.max_strain",
            given("required", "[shear.strain, 1e4]"),
            "the most steady-shear strain a seed may get",
        ),
    ];
    rows.into_iter()
        .map(|(f, (d, r), w)| (f.to_string(), d, r, w))
        .collect()
}

fn table() -> String {
    let mut out = String::from("| field | default | accepted | what |\n|---|---|---|---|\n");
    for (field, default, range, what) in fields() {
        out += &format!("| `{field}` | {default} | {range} | {what} |\n");
    }
    out
}

#[test]
fn the_field_reference_is_the_codes() {
    let path = root().join("docs/pipelines.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let (open, close) = ("<!-- fields: generated -->\n", "<!-- /fields -->");
    let start = text.find(open).expect("docs/pipelines.md has the field markers") + open.len();
    let end = text[start..].find(close).unwrap() + start;
    let want = table();
    if text[start..end] != want {
        if std::env::var_os("JAMPIPE_WRITE_DOCS").is_some() {
            std::fs::write(&path, format!("{}{want}{}", &text[..start], &text[end..])).unwrap();
        } else {
            panic!(
                "docs/pipelines.md's field table differs from the code; regenerate it with JAMPIPE_WRITE_DOCS=1 cargo test --release --test docs. Wanted:\n{want}"
            );
        }
    }
    // Every field of the schema is in the table: a pipeline naming any other is refused.
    let named: Vec<String> = fields().into_iter().map(|f| f.0).collect();
    for field in [
        "numerics.shear_max_step",
        "relax.stall_time",
        "analysis.beta_window",
        "mass",
    ] {
        assert!(named.iter().any(|f| f == field), "{field}");
    }
}

/// The fenced ```yaml blocks of a markdown text.
fn yaml_blocks(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut current: Option<String> = None;
    for line in text.lines() {
        match (&mut current, line.trim_start()) {
            (None, l) if l.starts_with("```yaml") => current = Some(String::new()),
            (Some(_), l) if l.starts_with("```") => out.push(current.take().unwrap()),
            (Some(block), _) => {
                block.push_str(line);
                block.push('\n');
            }
            _ => {}
        }
    }
    out
}

#[test]
fn every_yaml_example_in_the_docs_plans() {
    let dir = tempfile::tempdir().unwrap();
    let mut checked = 0;
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).unwrap();
        for (k, block) in yaml_blocks(&text).into_iter().enumerate() {
            let file = dir.path().join(format!("example-{checked}.yaml"));
            std::fs::write(&file, &block).unwrap();
            let out = Command::new(env!("CARGO_BIN_EXE_jampipe"))
                .args(["plan", file.to_str().unwrap(), "--store"])
                .arg(dir.path().join("no-store"))
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{} example {}: {}\n{block}",
                doc.display(),
                k + 1,
                String::from_utf8_lossy(&out.stderr)
            );
            checked += 1;
        }
    }
    assert!(checked >= 2, "only {checked} YAML examples found");
}

/// Relative link targets of a markdown text: `[text](target)`, without anchors.
fn links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        let Some(end) = rest.find(')') else { break };
        let target = rest[..end].split('#').next().unwrap_or_default();
        if !target.is_empty() && !target.contains("://") && !target.starts_with("mailto:") {
            out.push(target.to_string());
        }
    }
    out
}

#[test]
fn every_relative_link_points_at_a_file() {
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).unwrap();
        let dir = doc.parent().unwrap_or(Path::new("."));
        for target in links(&text) {
            assert!(
                dir.join(&target).exists(),
                "{}: a link to {target}, which does not exist",
                doc.display()
            );
        }
    }
}

#[test]
fn the_readme_is_a_front_page() {
    let text = std::fs::read_to_string(root().join("README.md")).unwrap();
    let lines = text.lines().count();
    assert!(lines <= 160, "README.md has {lines} lines: depth belongs under docs/");
    for command in [
        "cargo run --release -- run pipelines/quick.yaml",
        "cargo test --release",
        "cargo install --path .",
    ] {
        assert!(text.contains(command), "README.md lacks `{command}`");
    }
}

#[test]
fn the_release_is_named_alike_everywhere() {
    // Cargo.toml's version is the newest release in CHANGELOG.md and CITATION.cff's, and
    // `jampipe --version` names it with the stage versions it computes.
    let version = env!("CARGO_PKG_VERSION");
    let changelog = std::fs::read_to_string(root().join("CHANGELOG.md")).unwrap();
    let newest = changelog
        .lines()
        .filter_map(|l| l.strip_prefix("## "))
        .find(|h| h.starts_with(|c: char| c.is_ascii_digit()) && h.contains(" ("))
        .expect("a released version in CHANGELOG.md");
    assert!(
        newest.starts_with(&format!("{version} (")),
        "{newest} against {version}"
    );
    let citation = std::fs::read_to_string(root().join("CITATION.cff")).unwrap();
    assert!(citation.contains(&format!("\nversion: {version}\n")), "CITATION.cff");
    let date = newest.trim_start_matches(|c: char| c != '(').trim_matches(['(', ')']);
    assert!(citation.contains(&format!("\ndate-released: {date}\n")), "{date}");
    assert!(root().join("LICENSE").exists());
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_jampipe"))
        .arg("--version")
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(said.starts_with(&format!("jampipe {version} (commit ")), "{said}");
    for kind in jampipe::study::Kind::ALL {
        assert!(said.contains(&format!("{} {}", kind.name(), kind.version())), "{said}");
    }
}

/// The long options of `jampipe <command> --help` (not --help itself).
fn options_of(command: &str) -> Vec<String> {
    let out = Command::new(env!("CARGO_BIN_EXE_jampipe"))
        .args([command, "--help"])
        .output()
        .unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    let mut found: Vec<String> = text
        .lines()
        .filter_map(|l| {
            let l = l.trim_start();
            let l = l
                .strip_prefix("-")
                .filter(|r| r.as_bytes().get(1) == Some(&b','))
                .map_or(l, |r| r[2..].trim_start());
            let name = l
                .strip_prefix("--")?
                .split(|c: char| !(c.is_ascii_alphanumeric() || c == '-'))
                .next()?;
            (name != "help" && name != "version" && !name.is_empty()).then(|| format!("--{name}"))
        })
        .collect();
    found.dedup();
    found
}

#[test]
fn the_command_reference_names_every_option_of_every_command() {
    // Each command's entry in docs/commands.md (from its "- `jampipe <command>" line to the
    // next entry) names every option its --help lists.
    let docs = std::fs::read_to_string(root().join("docs/commands.md")).unwrap();
    let commands = [
        "run",
        "worker",
        "slurm",
        "plan",
        "status",
        "show",
        "export",
        "draw",
        "gc",
        "measure",
        "relax",
        "simulate",
        "verify",
        "bench",
        "completions",
    ];
    let mut missing = Vec::new();
    for command in commands {
        let start = format!("- `jampipe {command}");
        let Some(at) = docs.find(&start) else {
            missing.push(format!("{command}: no entry"));
            continue;
        };
        let rest = &docs[at + start.len()..];
        let entry = &rest[..rest.find("\n- `jampipe ").unwrap_or(rest.len())];
        for option in options_of(command) {
            let named = entry.match_indices(&option).any(|(i, _)| {
                let next = entry[i + option.len()..].chars().next();
                !next.is_some_and(|c| c.is_ascii_alphanumeric() || c == '-')
            });
            if !named {
                missing.push(format!("{command} {option}"));
            }
        }
    }
    assert!(missing.is_empty(), "docs/commands.md does not name: {missing:?}");
}

/// (stages, particle-steps, any relaxation length guessed) of `jampipe plan` of a
/// pipeline on an empty store.
fn planned(pipeline: &Path, store: &Path) -> (usize, f64, bool) {
    let out = Command::new(env!("CARGO_BIN_EXE_jampipe"))
        .arg("plan")
        .arg(pipeline)
        .arg("--json")
        .arg("--store")
        .arg(store)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stages: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    let work = stages.iter().map(|s| s["particle_steps"].as_f64().unwrap()).sum();
    let guessed = stages.iter().any(|s| s["steps_guessed"] == true);
    (stages.len(), work, guessed)
}

/// The first number in a table cell: `63 (the pilot)` -> 63, `2.2e12 ~` -> 2.2e12.
fn leading_number(cell: &str) -> f64 {
    let text: String = cell
        .trim()
        .chars()
        .take_while(|c| c.is_ascii_digit() || ".e+-".contains(*c))
        .collect();
    text.parse().unwrap_or_else(|_| panic!("no number in {cell:?}"))
}

#[test]
fn the_pipeline_tables_stages_and_work_are_plans() {
    // pipelines/README.md's stages and work columns are `plan`'s on an empty store (to
    // the two digits shown), with `~` exactly where plan guesses relaxation lengths: a
    // change to a pipeline or to the stage graph that moves them fails here.
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("pipelines/README.md")).unwrap();
    let mut rows = 0;
    for line in text.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = line.split(" | ").collect();
        let name = cells[0].trim_start_matches("| `").split('`').next().unwrap();
        let files: Vec<PathBuf> = match name.strip_suffix('/') {
            Some(sub) => {
                let mut f: Vec<PathBuf> = std::fs::read_dir(root().join("pipelines").join(sub))
                    .unwrap()
                    .map(|e| e.unwrap().path())
                    .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
                    .collect();
                f.sort();
                f
            }
            None => vec![root().join("pipelines").join(name)],
        };
        assert!(!files.is_empty(), "{name}");
        for file in files {
            let (stages, work, guessed) = planned(&file, &dir.path().join("empty"));
            assert_eq!(leading_number(cells[3]) as usize, stages, "{name}: stages");
            let shown = leading_number(cells[4]);
            assert!(
                (shown / work - 1.0).abs() < 0.06,
                "{name}: work {shown:e} against plan's {work:e}"
            );
            assert_eq!(cells[4].contains('~'), guessed, "{name}: the ~ of guessed lengths");
        }
        rows += 1;
    }
    assert!(rows >= 15, "only {rows} pipelines in the table");
    // The tutorial's count of the main job's stages is plan's too.
    let (stages, _, _) = planned(&root().join("pipelines/quick.yaml"), &dir.path().join("empty"));
    let tutorial = std::fs::read_to_string(root().join("docs/tutorial.md")).unwrap();
    for said in [format!("builds {stages} stages"), format!("reused {stages}`")] {
        assert!(tutorial.contains(&said), "docs/tutorial.md lacks `{said}`");
    }
}

/// GitHub's anchors of a markdown file's headings: lower case, punctuation but `-` and `_`
/// dropped, spaces as `-`, a repeated heading numbered `-1`, `-2`, ...
fn anchors(text: &str) -> Vec<String> {
    let (mut out, mut bases): (Vec<String>, Vec<String>) = (Vec::new(), Vec::new());
    let mut fenced = false;
    for line in text.lines() {
        if line.starts_with("```") {
            fenced = !fenced;
        }
        let Some(title) = line
            .trim_start_matches('#')
            .strip_prefix(' ')
            .filter(|_| !fenced && line.starts_with('#'))
        else {
            continue;
        };
        let slug: String = (title.trim().to_lowercase().chars())
            .filter(|c| c.is_alphanumeric() || " -_".contains(*c))
            .map(|c| if c == ' ' { '-' } else { c })
            .collect();
        let repeats = bases.iter().filter(|b| **b == slug).count();
        out.push(match repeats {
            0 => slug.clone(),
            k => format!("{slug}-{k}"),
        });
        bases.push(slug);
    }
    out
}

#[test]
fn every_anchor_names_a_heading() {
    // A link `file.md#anchor` (or `#anchor` within a page) lands on a heading: a renamed
    // heading breaks its cross-references here, not for a reader.
    let mut checked = 0;
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).unwrap();
        let mut rest = text.as_str();
        while let Some(i) = rest.find("](") {
            rest = &rest[i + 2..];
            let Some(end) = rest.find(')') else { break };
            let target = &rest[..end];
            let Some((file, anchor)) = target.split_once('#').filter(|_| !target.contains("://")) else {
                continue;
            };
            let page = match file {
                "" => doc.clone(),
                f => doc.parent().unwrap().join(f),
            };
            if page.extension().is_none_or(|x| x != "md") {
                continue;
            }
            let headings = anchors(&std::fs::read_to_string(&page).unwrap());
            assert!(
                headings.iter().any(|h| h == anchor),
                "{}: a link to {target}, but {} has no heading with that anchor",
                doc.display(),
                page.display()
            );
            checked += 1;
        }
    }
    assert!(checked >= 10, "only {checked} anchored links");
}
