//! Figures as SVG and PNG, drawn like a paper's: log axes where the data span decades
//! (plotted as log10 with decade labels), labelled axes, a legend, error bars, fit lines
//! with their exponent. Text is rendered by a pure-Rust rasteriser (ab_glyph) from a font
//! embedded in the binary (DejaVu Sans, from the dejavu crate: it has the open φ, γ̇ and
//! the primes that physics labels need), so a fresh
//! machine needs no system fonts.

use crate::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

mod axes;
use axes::{axis, axis_ranges, fit_points, linear_ticks, shared_decimals, tick_with};
mod common;
mod style;
pub(super) use style::{FONT, register_fonts};
mod text;
use style::{Marker, colour, dashed_pass, draw_glyph, draw_tick_label, log_tick_labels, log_ticks, marker};
use text::Anchor;

/// One set of points: (x, y, error of y).
#[derive(Clone, Debug, Default)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64, Option<f64>)>,
    /// Join the points with a line (a curve) instead of marking them.
    pub line: bool,
    /// Palette index of the colour (default: the series' own index), so that two series
    /// of one system (e.g. tau and A_p eta_p) can share a colour.
    pub colour: Option<usize>,
    /// Open circles instead of discs (the second of two series sharing a colour).
    pub hollow: bool,
    /// With `line`: also a marker at every point (a few points per line, as in a
    /// work-precision diagram, where the marker tells which method a line is).
    pub marked: bool,
    /// With `line`: dashed (a second family of curves in the same colours, e.g. CD beside
    /// RD).
    pub dashed: bool,
    /// With `line` and not `dashed`: dotted (a third family, e.g. a second shear rate).
    pub dotted: bool,
    /// Errors of x, point by point (empty: none), drawn as horizontal bars.
    pub x_errors: Vec<Option<f64>>,
}

impl Series {
    /// How its line is drawn: dashed wins over dotted; past the palette's colours, dashed.
    fn pattern(&self, n: usize) -> Pattern {
        match (self.dashed || dashed_pass(self.colour.unwrap_or(n)), self.dotted) {
            (true, _) => Pattern::Dashed,
            (false, true) => Pattern::Dotted,
            _ => Pattern::Solid,
        }
    }

    /// The error of x at point `i`, when it has one to draw.
    fn x_error(&self, i: usize) -> Option<f64> {
        self.x_errors
            .get(i)
            .copied()
            .flatten()
            .filter(|e| e.is_finite() && *e > 0.0)
    }
}

/// A line's pattern.
#[derive(Clone, Copy, PartialEq)]
enum Pattern {
    Solid,
    Dashed,
    Dotted,
}

impl Pattern {
    fn of(dashed: bool) -> Pattern {
        if dashed { Pattern::Dashed } else { Pattern::Solid }
    }

    /// (dash, gap) in pixels at unit scale; None for a solid line.
    fn dashes(self) -> Option<(u32, u32)> {
        match self {
            Pattern::Solid => None,
            Pattern::Dashed => Some((8, 5)),
            Pattern::Dotted => Some((2, 4)),
        }
    }
}

/// A fitted power law y = amplitude x^exponent drawn over [x_min, x_max].
#[derive(Clone, Debug)]
pub struct FitLine {
    pub label: String,
    pub amplitude: f64,
    pub exponent: f64,
    pub x_min: f64,
    pub x_max: f64,
    /// The series this line fits (index into `Figure::series`): drawn in its colour.
    pub of_series: Option<usize>,
    /// Dashed (a line carried over from another series, e.g. RD's fit scaled onto CD).
    pub dashed: bool,
}

#[derive(Clone, Debug)]
pub struct Figure {
    /// File stem: <name>.svg and <name>.png.
    pub name: String,
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub log_x: bool,
    pub log_y: bool,
    pub series: Vec<Series>,
    pub fits: Vec<FitLine>,
    /// Draw y = x (for comparisons of two estimates).
    pub diagonal: bool,
}

const SIZE: (u32, u32) = (800, 600);
/// The PNG's pixels per SVG unit.
const PNG_SCALE: u32 = 2;
/// Labels plotters puts on a linear axis (at most).
const LINEAR_LABELS: usize = 8;

/// Writes `fig` as SVG and PNG into `dir`; returns the two paths.
///
/// Errors: no finite point to draw, or the files cannot be written.
pub fn draw(fig: &Figure, dir: &Path) -> Result<Vec<PathBuf>> {
    register_fonts();
    let fig = &common::factored(fig);
    let (svg, png) = (
        dir.join(format!("{}.svg", fig.name)),
        dir.join(format!("{}.png", fig.name)),
    );
    let fail = |e: String| Error::Io {
        path: dir.join(&fig.name),
        source: std::io::Error::other(e),
    };
    let width = SIZE.0 + legend_width(fig);
    // Drawn under temporary names and renamed, as the tables are written: a kill while
    // drawing leaves no half figure under the final name.
    let (svg_tmp, png_tmp) = (temporary(dir, &fig.name, "svg"), temporary(dir, &fig.name, "png"));
    let drawn = render(SVGBackend::new(&svg_tmp, (width, SIZE.1)).into_drawing_area(), fig, 1).and_then(|()| {
        // Twice the pixel density: readable at a single column's width.
        let big = (width * PNG_SCALE, SIZE.1 * PNG_SCALE);
        render(BitMapBackend::new(&png_tmp, big).into_drawing_area(), fig, PNG_SCALE)
    });
    if let Err(e) = drawn {
        let _ = std::fs::remove_file(&svg_tmp);
        let _ = std::fs::remove_file(&png_tmp);
        return Err(fail(e));
    }
    for (tmp, path) in [(&svg_tmp, &svg), (&png_tmp, &png)] {
        std::fs::rename(tmp, path).map_err(crate::error::io_err(path))?;
    }
    Ok(vec![svg, png])
}

/// `<name>.tmp-<pid>@<host>.<ext>`: the extension last, which the backends go by; the
/// writer in it, so that the results' cleanup knows a dead writer's leftovers.
fn temporary(dir: &Path, name: &str, ext: &str) -> PathBuf {
    dir.join(format!("{name}.{}.{ext}", super::writer_tag()))
}

/// One entry of the legend: a marker or a line sample, and its label.
struct Entry {
    label: String,
    glyph: Glyph,
}

enum Glyph {
    Marker(Marker, ShapeStyle),
    Line(RGBAColor, Pattern),
}

/// Legend text size and row height (SVG units).
const LEGEND_TEXT: u32 = 15;
const LEGEND_ROW: u32 = 22;

/// The legend's entries: every series with something to draw, every fit with a label
/// (one without is explained by the title), the diagonal.
fn entries(fig: &Figure, k: u32) -> Vec<Entry> {
    let mut out = Vec::new();
    for (n, s) in fig.series.iter().enumerate() {
        if !s
            .points
            .iter()
            .any(|&(x, y, _)| axis(x, fig.log_x).and(axis(y, fig.log_y)).is_some())
        {
            continue;
        }
        let color = colour(s.colour.unwrap_or(n)).to_rgba();
        let glyph = if s.line && !s.marked {
            Glyph::Line(color, s.pattern(n))
        } else {
            Glyph::Marker(marker(n), series_style(s, color, k))
        };
        out.push(Entry {
            label: s.label.clone(),
            glyph,
        });
    }
    for (n, f) in fig.fits.iter().enumerate().filter(|(_, f)| !f.label.is_empty()) {
        let glyph = Glyph::Line(fit_colour(fig, f, n), Pattern::of(f.dashed));
        out.push(Entry {
            label: f.label.clone(),
            glyph,
        });
    }
    if fig.diagonal {
        let glyph = Glyph::Line(BLACK.mix(0.5), Pattern::Solid);
        out.push(Entry {
            label: "y = x".into(),
            glyph,
        });
    }
    out
}

fn series_style(s: &Series, color: RGBAColor, k: u32) -> ShapeStyle {
    if s.hollow {
        color.stroke_width(2 * k)
    } else {
        color.filled()
    }
}

fn fit_colour(fig: &Figure, f: &FitLine, n: usize) -> RGBAColor {
    let of = f
        .of_series
        .map(|i| fig.series.get(i).and_then(|s| s.colour).unwrap_or(i));
    colour(of.unwrap_or(n + 3)).to_rgba()
}

/// Width (SVG units) of the column right of the plot that holds the legend, so that no
/// entry covers a point; 0 without entries.
fn legend_width(fig: &Figure) -> u32 {
    register_fonts();
    let widest = entries(fig, 1)
        .iter()
        .map(|e| text::size(&e.label, LEGEND_TEXT).0)
        .max();
    widest.map_or(0, |w| w + 48)
}

/// Draws the legend in the column left of x = `left`, its first row at `top`.
fn draw_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    entries: &[Entry],
    (left, top): (i32, i32),
    k: u32,
) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    let px = |v: u32| (v * k) as i32;
    for (i, entry) in entries.iter().enumerate() {
        let y = top + px(LEGEND_ROW) * i as i32 + px(LEGEND_ROW) / 2;
        let x = left + px(8);
        match entry.glyph {
            Glyph::Marker(shape, style) => draw_glyph(root, shape, style, (x + px(10), y), px(4))?,
            Glyph::Line(color, pattern) => {
                // A 20-pixel sample of the line, its dashes as the plot draws them.
                let segments: Vec<(i32, i32)> = match pattern.dashes() {
                    None => vec![(x, x + px(20))],
                    Some((dash, gap)) => (0..)
                        .map(|i| x + i * px(dash + gap))
                        .take_while(|&a| a < x + px(20))
                        .map(|a| (a, (a + px(dash)).min(x + px(20))))
                        .collect(),
                };
                for (a, b) in segments {
                    root.draw(&PathElement::new(vec![(a, y), (b, y)], color.stroke_width(2 * k)))
                        .map_err(e)?;
                }
            }
        }
        text::draw(root, &entry.label, (x + px(28), y), k * LEGEND_TEXT, Anchor::LeftMiddle)?;
    }
    Ok(())
}

/// Offsets along x, in pixels at unit scale, of the marker series that share an x value
/// with another, so that none hides another (as papers dodge them); lines stay put, and
/// the offsets of all of them together span at most 40 pixels.
fn dodges(fig: &Figure) -> Vec<f64> {
    let markers: Vec<&Series> = fig.series.iter().filter(|s| !s.line).collect();
    let shares_x = |a: &Series| {
        markers
            .iter()
            .any(|b| !std::ptr::eq(*b, a) && b.points.iter().any(|p| a.points.iter().any(|q| q.0 == p.0)))
    };
    let crowded: Vec<usize> = (0..fig.series.len())
        .filter(|&n| !fig.series[n].line && shares_x(&fig.series[n]))
        .collect();
    let mut out = vec![0.0; fig.series.len()];
    let m = crowded.len() as f64;
    let step = (40.0 / m).min(7.0);
    for (j, &n) in crowded.iter().enumerate() {
        out[n] = (j as f64 - (m - 1.0) / 2.0) * step;
    }
    out
}

/// Draws `fig` at `k` device pixels per unit (1 for SVG, [`PNG_SCALE`] for PNG): the
/// plot on the left (SIZE), the legend in a column on its right.
fn render<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure, k: u32) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    let px = |v: u32| v * k;
    let ((x0, x1), (y0, y1)) = axis_ranges(fig).ok_or("no finite point to draw")?;
    let fit_lines: Vec<Vec<(f64, f64)>> = fig.fits.iter().map(|f| fit_points(f, fig)).collect();
    root.fill(&WHITE).map_err(e)?;
    let (plot, _legend) = root.split_horizontally(px(SIZE.0));
    let (lx, ly) = (fig.log_x, fig.log_y);
    let mut chart = ChartBuilder::on(&plot)
        .margin(px(16))
        .margin_top(px(52))
        .x_label_area_size(px(60))
        .y_label_area_size(px(92))
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    // A log axis gets its own ticks (1, 2, 5 x 10^k, drawn below); a linear one plotters'.
    let (xd, yd) = (
        shared_decimals(&linear_ticks(x0, x1, LINEAR_LABELS)),
        shared_decimals(&linear_ticks(y0, y1, LINEAR_LABELS)),
    );
    let (x_label, y_label) = (|v: &f64| tick_with(*v, xd), |v: &f64| tick_with(*v, yd));
    let mut mesh = chart.configure_mesh();
    mesh.x_label_formatter(&x_label)
        .y_label_formatter(&y_label)
        .label_style((FONT, px(15)))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .x_labels(if lx { 0 } else { LINEAR_LABELS })
        .y_labels(if ly { 0 } else { LINEAR_LABELS });
    mesh.draw().map_err(e)?;
    draw_labels(&root, &chart, fig, k)?;
    let grid = BLACK.mix(0.08);
    let mark = px(5) as i32;
    if lx {
        let ticks = log_ticks(x0, x1);
        for (&v, label) in ticks.iter().zip(log_tick_labels(&ticks)) {
            chart
                .draw_series(LineSeries::new(vec![(v, y0), (v, y1)], grid))
                .map_err(e)?;
            let (x, y) = chart.backend_coord(&(v, y0));
            root.draw(&PathElement::new(vec![(x, y), (x, y + mark)], BLACK))
                .map_err(e)?;
            draw_tick_label(&root, label, (x, y + 2 * mark), true, px(15))?;
        }
    }
    if ly {
        let ticks = log_ticks(y0, y1);
        for (&v, label) in ticks.iter().zip(log_tick_labels(&ticks)) {
            chart
                .draw_series(LineSeries::new(vec![(x0, v), (x1, v)], grid))
                .map_err(e)?;
            let (x, y) = chart.backend_coord(&(x0, v));
            root.draw(&PathElement::new(vec![(x - mark, y), (x, y)], BLACK))
                .map_err(e)?;
            draw_tick_label(&root, label, (x - 2 * mark, y), false, px(15))?;
        }
    }
    let r = px(4) as i32;
    let dodge = dodges(fig);
    for (n, s) in fig.series.iter().enumerate() {
        let shift = (dodge[n] * k as f64).round() as i32;
        let color = colour(s.colour.unwrap_or(n)).to_rgba();
        let style = series_style(s, color, k);
        let xy: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter_map(|&(x, y, _)| Some((axis(x, lx)?, axis(y, ly)?)))
            .collect();
        if let (true, Some((dash, gap))) = (s.line, s.pattern(n).dashes()) {
            chart
                .draw_series(DashedLineSeries::new(
                    xy.clone(),
                    px(dash),
                    px(gap),
                    color.stroke_width(px(2)),
                ))
                .map_err(e)?;
        } else if s.line {
            chart
                .draw_series(LineSeries::new(xy.clone(), color.stroke_width(px(2))))
                .map_err(e)?;
        }
        // A plain line has no bars.
        if s.line && !s.marked {
            continue;
        }
        // Bars with caps, drawn by hand: plotters' ErrorBar also rings the point with a
        // circle, which hides every marker shape but the disc.
        let bar = |path: [(i32, i32); 2]| -> std::result::Result<(), String> {
            root.draw(&PathElement::new(path.to_vec(), color.stroke_width(k)))
                .map_err(e)
        };
        let cap = px(4) as i32;
        for (i, &(x, y, err)) in s.points.iter().enumerate() {
            let (Some(ax), Some(ay)) = (axis(x, lx), axis(y, ly)) else {
                continue;
            };
            if let Some(hi) = err.filter(|e| e.is_finite() && *e > 0.0).and_then(|e| axis(y + e, ly)) {
                let lo = axis(y - err.unwrap_or(0.0), ly).unwrap_or(y0);
                let (bx, top) = chart.backend_coord(&(ax, hi));
                let (bx, bottom) = (bx + shift, chart.backend_coord(&(ax, lo)).1);
                bar([(bx, top), (bx, bottom)])?;
                bar([(bx - cap, top), (bx + cap, top)])?;
                bar([(bx - cap, bottom), (bx + cap, bottom)])?;
            }
            if let Some(hi) = s.x_error(i).and_then(|e| axis(x + e, lx)) {
                let lo = axis(x - s.x_error(i).unwrap_or(0.0), lx).unwrap_or(x0);
                let (right, by) = chart.backend_coord(&(hi, ay));
                let left = chart.backend_coord(&(lo, ay)).0;
                let (left, right) = (left + shift, right + shift);
                bar([(left, by), (right, by)])?;
                bar([(left, by - cap), (left, by + cap)])?;
                bar([(right, by - cap), (right, by + cap)])?;
            }
        }
        for p in xy {
            let (gx, gy) = chart.backend_coord(&p);
            draw_glyph(&root, marker(n), style, (gx + shift, gy), r)?;
        }
    }
    for (n, (f, line)) in fig.fits.iter().zip(fit_lines).enumerate() {
        let color = fit_colour(fig, f, n);
        if f.dashed {
            chart.draw_series(DashedLineSeries::new(line, px(8), px(5), color.stroke_width(px(2))))
        } else {
            chart.draw_series(LineSeries::new(line, color.stroke_width(px(2))))
        }
        .map_err(e)?;
    }
    if fig.diagonal {
        let (a, b) = (x0.max(y0), x1.min(y1));
        chart
            .draw_series(LineSeries::new(vec![(a, a), (b, b)], BLACK.mix(0.5).stroke_width(k)))
            .map_err(e)?;
    }
    let top = chart.plotting_area().get_pixel_range().1.start;
    draw_legend(&root, &entries(fig, k), (px(SIZE.0) as i32, top), k)?;
    root.present().map_err(e)
}

/// The title above the plot and the two axis labels, with their subscripts.
fn draw_labels<DB: DrawingBackend, CT: CoordTranslate>(
    root: &DrawingArea<DB, Shift>,
    chart: &ChartContext<'_, DB, CT>,
    fig: &Figure,
    k: u32,
) -> std::result::Result<(), String> {
    let (xs, ys) = chart.plotting_area().get_pixel_range();
    let px = |v: u32| (v * k) as i32;
    let mid_x = (xs.start + xs.end) / 2;
    text::draw(root, &fig.title, (mid_x, px(14)), k * 22, Anchor::TopCentre)?;
    text::draw(root, &fig.x_label, (mid_x, ys.end + px(34)), k * 18, Anchor::TopCentre)?;
    text::draw(
        root,
        &fig.y_label,
        (px(14), (ys.start + ys.end) / 2),
        k * 18,
        Anchor::Upwards,
    )
}

#[cfg(test)]
mod tests;
