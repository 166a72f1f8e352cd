//! The study's result files, rendered from the finished stages in the store (the
//! analysis and fits as their stages stored them):
//!
//! - `shear.csv`, `relaxations.csv` with `curves/`, `timings.csv` (see `tables`);
//! - `points.csv` (see `points`), `summary.json` (see `summary`), `figures/` (see `plots`);
//! - `convergence.csv`, `work_precision.csv` and their figures, for a study with a
//!   `convergence:` section (see `convergence`);
//! - `cost.csv` and `figures/error_against_cpu_time.*`: the error of tau_a against the
//!   work and the CPU seconds spent (see `cost`, `work`).
//!
//! Everything but the measured seconds (`timings.csv`, `cost.csv`,
//! `error_against_cpu_time`) is a pure function of the stored payloads, so two runs with
//! the same seeds write byte-identical files. A point whose analysis is not stored (some
//! of its stages failed or have not run) is analysed here from its complete branches.

mod convergence;
mod cost;
pub mod headline;
mod plots;
mod points;
mod summary;
mod tables;
mod targets;

pub use summary::targets as targets_json;
pub use tables::curve_table;
mod work;

use crate::Result;
use crate::engine::store::Store;
use crate::error::io_err;
use crate::report::figures::draw;
use crate::study::analyze::{fits_in_store, point_in_store};
use crate::study::graph::{Graph, Point};
use crate::study::point::PointAnalysis;
use crate::study::targets::PointTargets;
use std::path::{Path, PathBuf};

/// A point's analysis and what it cost.
pub(crate) struct PointResult<'g> {
    pub point: &'g Point,
    pub analysis: PointAnalysis,
    pub work: work::Work,
    /// Where it stands against the pipeline's targets (None: the pipeline has none).
    pub targets: Option<&'g PointTargets>,
}

/// What [`write`] wrote, and what it has to say.
pub struct Written {
    pub files: Vec<PathBuf>,
    /// Branches left out because some of their stages are not finished.
    pub missing: usize,
    /// What a reader of the results must know (also in summary.json under `warnings`).
    pub warnings: Vec<String>,
    /// The study's headline numbers beside the paper's (also in summary.json).
    pub headline: Vec<headline::Row>,
}

/// Writes the result files of `graph` into `dir` (created when missing). Branches whose
/// stages are not all finished are left out and counted.
pub fn write(graph: &Graph, store: &Store, dir: &Path) -> Result<Written> {
    write_with_targets(graph, &[], store, dir)
}

/// As [`write`], for a pipeline with targets: `targets` says where each point of the graph
/// (in its order) stands (`study::targets::expand`).
pub fn write_with_targets(graph: &Graph, targets: &[PointTargets], store: &Store, dir: &Path) -> Result<Written> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    for d in [dir.to_path_buf(), dir.join("figures"), dir.join("curves")] {
        remove_dead_temporaries(&d);
    }
    let (points, missing) = analysed_points(graph, targets, store)?;
    let fits = fits_in_store(graph, || points.iter().map(|p| p.analysis.clone()).collect(), store)?;
    let mut files = Vec::new();
    let mut table = |name: &str, t: crate::report::Table| -> Result<()> {
        files.push(dir.join(name));
        t.write(&dir.join(name))
    };
    table("shear.csv", tables::shear(graph, store, &points)?)?;
    table("timings.csv", tables::timings(graph, store))?;
    let mut figures = Vec::new();
    if graph.branches.iter().any(|b| !b.relaxations.is_empty()) {
        let (t, curves) = tables::relaxations(graph, store, &points, &dir.join("curves"))?;
        table("relaxations.csv", t)?;
        figures.extend(curves);
    }
    table("points.csv", points::table(&points, store))?;
    table("digests", tables::digests(graph, store))?;
    table("cost.csv", cost::table(&points))?;
    let mut all = plots::figures(&points, &fits);
    all.extend(targets::error_against_work(&points));
    all.extend(figures);
    if convergence::present(graph) {
        let t = convergence::tables(graph, store, &points)?;
        table("convergence.csv", t.runs)?;
        table("work_precision.csv", t.summary)?;
        if let Some(s) = t.statistics {
            table("relax_statistics.csv", s)?;
        }
        all.extend(t.figures);
    }
    let figure_dir = dir.join("figures");
    std::fs::create_dir_all(&figure_dir).map_err(io_err(&figure_dir))?;
    let (paths, drawn, unfigured) = draw_all(&all, &figure_dir);
    files.extend(paths);
    let path = dir.join("summary.json");
    let mut warnings = summary::warnings(&points);
    warnings.extend(unfigured);
    let analyses: Vec<&PointAnalysis> = points.iter().map(|p| &p.analysis).collect();
    let headline = headline::rows(&analyses, &fits);
    let mut json = summary::json(&fits, &drawn, &warnings);
    if !targets.is_empty() {
        json["targets"] = summary::targets(graph, targets);
    }
    json["headline"] = headline::json(&headline);
    // What wrote it (not the commit, which would make every build's results differ).
    json["jampipe"] = serde_json::json!({
        "version": env!("CARGO_PKG_VERSION"),
        "stages": crate::study::stage::stage_versions(),
        "payload_format": crate::study::payload::FORMAT,
    });
    let json = serde_json::to_string_pretty(&json).expect("json") + "\n";
    crate::report::write_atomic(&path, json.as_bytes())?;
    files.push(path);
    Ok(Written {
        files,
        missing,
        warnings,
        headline,
    })
}

/// Draws `figures` into `dir`: the files, the names drawn, and a warning for each figure
/// that could not be drawn (said, never the end of the results).
fn draw_all(figures: &[crate::report::figures::Figure], dir: &Path) -> (Vec<PathBuf>, Vec<String>, Vec<String>) {
    let (mut files, mut drawn, mut failed) = (Vec::new(), Vec::new(), Vec::new());
    for fig in figures {
        match draw(fig, dir) {
            Ok(paths) => {
                files.extend(paths);
                drawn.push(fig.name.clone());
            }
            Err(e) => failed.push(format!("figure {} not drawn: {e}", fig.name)),
        }
    }
    (files, drawn, failed)
}

/// Every point with at least one complete branch, in grid order, and the number of
/// branches left out.
fn analysed_points<'g>(
    graph: &'g Graph,
    targets: &'g [PointTargets],
    store: &Store,
) -> Result<(Vec<PointResult<'g>>, usize)> {
    let shares = work::stage_shares(graph);
    let mut points = Vec::new();
    let mut missing = 0;
    for (i, point) in graph.points.iter().enumerate() {
        let (analysis, left_out) = point_in_store(graph, point, store)?;
        missing += left_out;
        if let Some(analysis) = analysis {
            let work = work::of_point(graph, store, &shares, point, &analysis);
            points.push(PointResult {
                point,
                analysis,
                work,
                targets: targets.get(i),
            });
        }
    }
    Ok((points, missing))
}

/// Removes the `<file>.tmp-<pid>@<host>` files that a writer of this host killed mid-write
/// left in `dir` (those of a live process are its writes in progress; another host's are
/// left alone, as its pids cannot be asked from here).
fn remove_dead_temporaries(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let here = crate::engine::sysinfo::host().replace(['/', '@'], "_");
    for e in entries.filter_map(|e| e.ok()) {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some((_, writer)) = name.rsplit_once(".tmp-") else {
            continue;
        };
        // Without @<host> (before 0.1 of it): a write of this host. A figure's temporary
        // keeps its extension after the host (the drawing backends go by it).
        let writer = writer
            .strip_suffix(".png")
            .or_else(|| writer.strip_suffix(".svg"))
            .unwrap_or(writer);
        let (pid, host) = writer.split_once('@').unwrap_or((writer, &here));
        let pid = pid.parse::<u32>().ok();
        if host == here && pid.is_some_and(|pid| !crate::engine::sysinfo::process_alive(pid)) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::figures::{Figure, Series};

    #[test]
    fn a_figure_that_cannot_be_drawn_is_a_warning_and_the_others_are_drawn_whole() {
        let figure = |name: &str, y: f64| Figure {
            name: name.into(),
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            log_x: false,
            log_y: true,
            series: vec![Series {
                label: "data".into(),
                points: vec![(1.0, y, None), (2.0, 2.0 * y, None)],
                ..Default::default()
            }],
            fits: vec![],
            diagonal: false,
        };
        let dir = tempfile::tempdir().unwrap();
        // Negative values on a log axis: no finite point to draw.
        let (files, drawn, failed) = draw_all(&[figure("bad", -1.0), figure("good", 1.0)], dir.path());
        assert_eq!(drawn, ["good"]);
        assert_eq!(failed.len(), 1, "{failed:?}");
        assert!(failed[0].starts_with("figure bad not drawn: "), "{failed:?}");
        assert_eq!(files.len(), 2);
        // Only final names remain: the temporaries were renamed or removed.
        let mut names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        assert_eq!(names, ["good.png", "good.svg"]);
    }
}
