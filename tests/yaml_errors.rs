//! Every kind of bad pipeline file gets one clear message: file, line, field path, the
//! allowed values, and a suggestion for a misspelt name. Pinned with insta.

use jampipe::study::Pipeline;

const GOOD: &str = "study: s
model: rd
grid:
  n: [256]
  phi: [0.80, 0.83]
  gdot: [1.0e-3]
seeds: 2
shear:
  equilibrate_strain: 1.0
  strain: 2.0
  snapshot_every: 0.5
";

/// (what is wrong, the text with it).
fn cases() -> Vec<(&'static str, String)> {
    vec![
        ("misspelt section", GOOD.replace("shear:", "sheer:")),
        ("misspelt grid field", GOOD.replace("phi:", "phii:")),
        ("misspelt shear field", GOOD.replace("snapshot_every", "snapshot_evry")),
        ("unknown model", GOOD.replace("model: rd", "model: rdd")),
        ("unknown model in a list", GOOD.replace("model: rd", "model: [rd, dc]")),
        ("phi out of range", GOOD.replace("0.83", "1.2")),
        ("odd n", GOOD.replace("[256]", "[255]")),
        ("n not a number", GOOD.replace("[256]", "[many]")),
        ("zero seeds", GOOD.replace("seeds: 2", "seeds: 0")),
        ("negative seed count", GOOD.replace("seeds: 2", "seeds: -3")),
        ("seeds of the wrong type", GOOD.replace("seeds: 2", "seeds: lots")),
        ("dt out of range", GOOD.replace("model: rd", "model: rd\ndt: 0")),
        ("negative shear rate", GOOD.replace("[1.0e-3]", "[-1.0e-3]")),
        (
            "missing section",
            GOOD.replace(
                "shear:\n  equilibrate_strain: 1.0\n  strain: 2.0\n  snapshot_every: 0.5\n",
                "",
            ),
        ),
        ("missing field", GOOD.replace("  strain: 2.0\n", "")),
        ("empty list", GOOD.replace("[0.80, 0.83]", "[]")),
        ("repeated value", GOOD.replace("[0.80, 0.83]", "[0.80, 0.80]")),
        (
            "snapshot interval beyond the strain",
            GOOD.replace("snapshot_every: 0.5", "snapshot_every: 5.0"),
        ),
        (
            "ladder not decreasing",
            GOOD.replace("shear:", "shear:\n  ladder: [1.0e-4, 1.0e-3]"),
        ),
        ("bad study name", GOOD.replace("study: s", "study: ../elsewhere")),
        ("YAML syntax", GOOD.replace("phi: [0.80, 0.83]", "phi: [0.80, 0.83]]")),
        // A flow list may span lines, so YAML reads on into the next key's text.
        (
            "unclosed bracket, lines after it",
            GOOD.replace("phi: [0.80, 0.83]", "phi: [0.80, 0.83"),
        ),
        (
            "unclosed bracket at the end",
            "study: s\ngrid:\n  phi: [0.80, 0.83\n".to_string(),
        ),
        ("not a mapping", "- just\n- a list\n".to_string()),
        (
            "sample interval below one step",
            GOOD.replace("snapshot_every: 0.5", "snapshot_every: 0.5\n  sample_every: 1.0e-6"),
        ),
        (
            "mass in an RD-only study",
            GOOD.replace("model: rd", "model: rd\nmass: 2.0"),
        ),
        ("mass out of range", GOOD.replace("model: rd", "model: cd\nmass: 0")),
        (
            "early stop for CD",
            format!(
                "{}relax: {{early_stop: true}}\n",
                GOOD.replace("model: rd", "model: [rd, cd]")
            ),
        ),
        ("misspelt relax field", format!("{GOOD}relax: {{flor: 1.0e-13}}\n")),
        (
            "no fit window",
            format!("{GOOD}relax: {{floor: 1.0e-8, fit_max: 1.0e-8}}\n"),
        ),
        ("floor out of range", format!("{GOOD}relax:\n  floor: -1.0e-13\n")),
        ("early_stop not a bool", format!("{GOOD}relax: {{early_stop: maybe}}\n")),
        (
            "too few convergence steps",
            format!("{GOOD}relax: {{}}\nconvergence: {{dt: [0.2, 0.1]}}\n"),
        ),
        (
            "repeated convergence step",
            format!("{GOOD}relax: {{}}\nconvergence: {{dt: [0.2, 0.1, 0.2]}}\n"),
        ),
        (
            "convergence step beyond the sample interval",
            format!(
                "{}relax: {{}}\nconvergence: {{dt: [0.4, 0.2, 0.1]}}\n",
                GOOD.replace("snapshot_every: 0.5", "snapshot_every: 0.5\n  sample_every: 3.0e-4")
            ),
        ),
        (
            "convergence with nothing to run",
            format!("{GOOD}convergence: {{dt: [0.2, 0.1, 0.05], shear: false}}\n"),
        ),
        (
            "rkc for cd",
            format!(
                "{}relax: {{}}\nnumerics: {{integrator: rkc}}\n",
                GOOD.replace("model: rd", "model: [rd, cd]")
            ),
        ),
        (
            "rkc without relaxations",
            format!("{GOOD}numerics: {{integrator: rkc}}\n"),
        ),
        (
            "rkc on plain positions",
            format!("{GOOD}relax: {{}}\nnumerics: {{integrator: rkc, positions: plain}}\n"),
        ),
        (
            "rkc step bound without rkc",
            format!("{GOOD}relax: {{}}\nnumerics: {{max_step: 10}}\n"),
        ),
        (
            "rkc step bound out of range",
            format!("{GOOD}relax: {{}}\nnumerics: {{integrator: rkc, max_step: 0}}\n"),
        ),
        (
            "unknown integrator",
            format!("{GOOD}relax: {{}}\nnumerics: {{integrator: rk4}}\n"),
        ),
        (
            "convergence relaxed by rkc",
            format!("{GOOD}relax: {{}}\nnumerics: {{integrator: rkc}}\nconvergence: {{dt: [0.2, 0.1, 0.05]}}\n"),
        ),
        (
            "rkc shear for cd",
            format!(
                "{}numerics: {{shear_integrator: rkc}}\n",
                GOOD.replace("model: rd", "model: [rd, cd]")
            ),
        ),
        (
            "shear tolerance without rkc shear",
            format!("{GOOD}numerics: {{shear_tolerance: 1.0e-2}}\n"),
        ),
        (
            "shear tolerance out of range",
            format!("{GOOD}numerics: {{shear_integrator: rkc, shear_tolerance: 2.0}}\n"),
        ),
        (
            "convergence sheared by rkc",
            format!("{GOOD}numerics: {{shear_integrator: rkc}}\nconvergence: {{shear_rkc: [1.0e-6]}}\n"),
        ),
        ("empty convergence", format!("{GOOD}convergence: {{}}\n")),
        (
            "extra point already on the grid",
            GOOD.replace(
                "gdot: [1.0e-3]",
                "gdot: [1.0e-3]\n  extra: [{n: 256, phi: 0.83, gdot: 1.0e-3}]",
            ),
        ),
        (
            "extra point's strain below one snapshot",
            GOOD.replace(
                "gdot: [1.0e-3]",
                "gdot: [1.0e-3]\n  extra: [{n: 256, phi: 0.83, gdot: 1.0e-4, strain: 0.2}]",
            ),
        ),
        (
            "misspelt extra point field",
            GOOD.replace(
                "gdot: [1.0e-3]",
                "gdot: [1.0e-3]\n  extra: [{n: 256, phi: 0.83, gdot: 1.0e-4, seed: 1}]",
            ),
        ),
    ]
}

#[test]
fn the_good_file_parses() {
    let p = Pipeline::parse(GOOD, "pipelines/s.yaml").unwrap();
    assert_eq!(p.snapshots(), 4);
}

/// Every pipeline shipped in pipelines/ reads and expands (a broken example is a bug).
#[test]
fn the_shipped_pipelines_parse() {
    fn yaml_files(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let path = e.unwrap().path();
            if path.is_dir() {
                yaml_files(&path, out);
            } else if path.extension().is_some_and(|x| x == "yaml") {
                out.push(path);
            }
        }
    }
    let mut files = Vec::new();
    yaml_files(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines"),
        &mut files,
    );
    files.sort();
    assert!(files.len() >= 8, "{files:?}");
    for f in &files {
        let p = Pipeline::read(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let g = jampipe::study::graph::Graph::expand(&p);
        assert!(!g.stages.is_empty(), "{}", f.display());
    }
}

#[test]
fn bad_files_get_clear_messages() {
    let mut out = String::new();
    for (what, text) in cases() {
        let e = Pipeline::parse(&text, "pipelines/s.yaml").expect_err(what);
        assert!(matches!(e, jampipe::Error::Input(_)), "{what}: {e}");
        let msg = e.to_string();
        assert!(
            msg.starts_with("pipelines/s.yaml"),
            "{what}: the message names the file: {msg}"
        );
        out += &format!("{what}:\n  {msg}\n");
    }
    insta::with_settings!({snapshot_path => "../snapshots", prepend_module_to_snapshot => false, omit_expression => true}, {
        insta::assert_snapshot!("yaml_errors", out);
    });
}

/// A floor below 10 ulp of the box side is warned about, per N, and only there.
#[test]
fn a_floor_below_the_positions_resolution_is_warned_about() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines");
    // fss.yaml: RD with compensated positions resolves separations to ulp(d): no warning.
    let fss = Pipeline::read(&dir.join("fss.yaml")).unwrap();
    assert!(fss.warnings().is_empty(), "{:?}", fss.warnings());
    // The same with plain positions warns at N = 4096 and 65536 (L = 75.8 and 303).
    let text = std::fs::read_to_string(dir.join("fss.yaml")).unwrap();
    // (Its relaxations then by Heun: RKC's need compensated positions.)
    let numerics = text.lines().find(|l| l.starts_with("numerics:")).unwrap();
    let plain = text.replace(numerics, "numerics: {positions: plain, shear_integrator: rkc}");
    let plain = Pipeline::parse(&plain, "fss-plain").unwrap();
    let warned = plain.warnings();
    assert_eq!(warned.len(), 2, "{warned:?}");
    assert!(
        warned[0].contains("N = 4096") && warned[1].contains("N = 65536"),
        "{warned:?}"
    );
    assert!(warned[1].contains("5.7e-13"), "{warned:?}");
    assert!(Pipeline::read(&dir.join("quick.yaml")).unwrap().warnings().is_empty());
    // 10 ulp(L): L = 37.9 at N = 1024, phi = 0.83, where doubles are 2^-47 apart; with low
    // parts 10 ulp of a contact distance in [1, 2).
    use jampipe::protocol::relax::roundoff_pressure;
    assert_eq!(roundoff_pressure(1024, 0.83, false), 10.0 * 2f64.powi(-47));
    assert_eq!(roundoff_pressure(65536, 0.83, true), 10.0 * 2f64.powi(-52));
}

#[test]
fn equilibrate_strain_is_required_only_where_it_is_used() {
    // One rate, a start strain, RD: nothing is equilibrated after the start.
    let unused = GOOD.replace("  equilibrate_strain: 1.0\n", "  start_strain: 1.0\n");
    assert!(Pipeline::parse(&unused, "s.yaml").is_ok());
    let needs = |text: String, why: &str| {
        let e = Pipeline::parse(&text, "s.yaml").expect_err(why).to_string();
        assert!(e.contains("shear.equilibrate_strain") && e.contains(why), "{e}");
    };
    needs(GOOD.replace("  equilibrate_strain: 1.0\n", ""), "without start_strain");
    needs(
        unused.replace("shear:", "shear:\n  ladder: [1.0e-2]"),
        "below the first rung",
    );
    needs(unused.replace("model: rd", "model: cd"), "CD shears it");
}

/// RKC relaxations on the schedule beyond the density its default bound was checked at
/// are warned about unless the bound is the one that kept Heun's networks there.
#[test]
fn a_long_rkc_bound_near_jamming_is_warned_about() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines");
    // paper-4096.yaml relaxes at the default 5 up to phi = 0.840.
    let paper = Pipeline::read(&dir.join("paper-4096.yaml")).unwrap().warnings();
    assert_eq!(paper.len(), 1, "{paper:?}");
    assert!(
        paper[0].contains("max_step 5 at phi = 0.84") && paper[0].contains("max_step: 1"),
        "{paper:?}"
    );
    // fss.yaml at max_step 1 is not; the same at 2 is.
    let text = std::fs::read_to_string(dir.join("fss.yaml")).unwrap();
    assert!(text.contains("max_step: 1}"));
    let at_2 = Pipeline::parse(&text.replace("max_step: 1}", "max_step: 2}"), "fss-2").unwrap();
    assert_eq!(at_2.warnings().len(), 1, "{:?}", at_2.warnings());
    // Heun relaxations (near-jamming.yaml) and densities the default was checked at
    // (phi = 0.836) are not.
    assert!(
        Pipeline::read(&dir.join("near-jamming.yaml"))
            .unwrap()
            .warnings()
            .is_empty()
    );
    let at_836 = text
        .replace("max_step: 1}", "max_step: 5}")
        .replace("phi: [0.838]", "phi: [0.836]");
    assert!(Pipeline::parse(&at_836, "fss-836").unwrap().warnings().is_empty());
}
