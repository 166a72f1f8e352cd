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

mod common;
mod style;
pub(super) use style::{FONT, register_fonts};
mod text;
use style::{Marker, colour, dashed_pass, draw_glyph, draw_tick_label, log_tick_label, log_ticks, marker};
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

/// Plotted coordinate of a value on a (maybe log) axis; None when it cannot be drawn.
fn axis(v: f64, log: bool) -> Option<f64> {
    match log {
        true if v > 0.0 && v.is_finite() => Some(v.log10()),
        false if v.is_finite() => Some(v),
        _ => None,
    }
}

/// Tick label of a linear axis, at a precision the axis needs (the tick positions carry
/// float noise); log axes get theirs from `style::log_tick_label`.
fn tick(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e6).contains(&v.abs()) {
        return format!("{v:.2e}");
    }
    let t = super::trim_zeros(format!("{v:.4}"));
    if t == "-0" { "0".into() } else { t }
}

/// The range covering `values`, padded by 5 %.
fn range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 };
    Some((lo - pad, hi + pad))
}

/// A fit line in plotted coordinates over its x range, cut where it leaves the axes'
/// y range (the data's, error bars included), at the crossing: it starts at its first
/// point's x when inside and ends at the axis border when not, instead of stretching the
/// axes (a steep line would) or starting late.
fn fit_points(f: &FitLine, fig: &Figure) -> Vec<(f64, f64)> {
    let Some((_, (y0, y1))) = axis_ranges(fig) else {
        return Vec::new();
    };
    let line: Vec<(f64, f64)> = (0..=50)
        .filter_map(|i| {
            let x = f.x_min * (f.x_max / f.x_min).powf(i as f64 / 50.0);
            Some((axis(x, fig.log_x)?, axis(f.amplitude * x.powf(f.exponent), fig.log_y)?))
        })
        .collect();
    let inside = |y: f64| y >= y0 && y <= y1;
    let mut out = Vec::new();
    for (k, &(x, y)) in line.iter().enumerate() {
        if k > 0 {
            let (xp, yp) = line[k - 1];
            // Entering or leaving: the point on the border between the two samples.
            if inside(y) != inside(yp) {
                let edge = if y.max(yp) > y1 { y1 } else { y0 };
                let t = (edge - yp) / (y - yp);
                out.push((xp + t * (x - xp), edge));
            }
        }
        if inside(y) {
            out.push((x, y));
        }
    }
    out
}

/// The plotted ranges (log10 on log axes) that hold every point and every error bar,
/// padded by 5 %.
fn axis_ranges(fig: &Figure) -> Option<((f64, f64), (f64, f64))> {
    let (lx, ly) = (fig.log_x, fig.log_y);
    let points = || fig.series.iter().flat_map(|s| s.points.iter());
    let xs = points().filter_map(|&(x, y, _)| axis(y, ly).and(axis(x, lx)));
    let ys = points().flat_map(|&(x, y, err)| {
        let drawn = axis(x, lx).and(axis(y, ly));
        let bar = err.filter(|e| e.is_finite() && *e > 0.0);
        // A bar reaching below 0 on a log axis is drawn to the axis's bottom instead.
        let ends = bar.map(|e| [axis(y - e, ly), axis(y + e, ly)]).unwrap_or([None, None]);
        [drawn.and(axis(y, ly)), drawn.and(ends[0]), drawn.and(ends[1])]
    });
    Some((range(xs)?, range(ys.flatten())?))
}

/// One entry of the legend: a marker or a line sample, and its label.
struct Entry {
    label: String,
    glyph: Glyph,
}

enum Glyph {
    Marker(Marker, ShapeStyle),
    Line(RGBAColor, bool),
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
            Glyph::Line(color, s.dashed || dashed_pass(s.colour.unwrap_or(n)))
        } else {
            Glyph::Marker(marker(n), series_style(s, color, k))
        };
        out.push(Entry {
            label: s.label.clone(),
            glyph,
        });
    }
    for (n, f) in fig.fits.iter().enumerate().filter(|(_, f)| !f.label.is_empty()) {
        let glyph = Glyph::Line(fit_colour(fig, f, n), f.dashed);
        out.push(Entry {
            label: f.label.clone(),
            glyph,
        });
    }
    if fig.diagonal {
        let glyph = Glyph::Line(BLACK.mix(0.5), false);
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
            Glyph::Line(color, dashed) => {
                let segments: Vec<(i32, i32)> = if dashed {
                    vec![(x, x + px(8)), (x + px(12), x + px(20))]
                } else {
                    vec![(x, x + px(20))]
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
    let mut mesh = chart.configure_mesh();
    mesh.x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .label_style((FONT, px(15)))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .x_labels(if lx { 0 } else { 8 })
        .y_labels(if ly { 0 } else { 8 });
    mesh.draw().map_err(e)?;
    draw_labels(&root, &chart, fig, k)?;
    let grid = BLACK.mix(0.08);
    let mark = px(5) as i32;
    if lx {
        for v in log_ticks(x0, x1) {
            chart
                .draw_series(LineSeries::new(vec![(v, y0), (v, y1)], grid))
                .map_err(e)?;
            let (x, y) = chart.backend_coord(&(v, y0));
            root.draw(&PathElement::new(vec![(x, y), (x, y + mark)], BLACK))
                .map_err(e)?;
            draw_tick_label(&root, log_tick_label(v), (x, y + 2 * mark), true, px(15))?;
        }
    }
    if ly {
        for v in log_ticks(y0, y1) {
            chart
                .draw_series(LineSeries::new(vec![(x0, v), (x1, v)], grid))
                .map_err(e)?;
            let (x, y) = chart.backend_coord(&(x0, v));
            root.draw(&PathElement::new(vec![(x - mark, y), (x, y)], BLACK))
                .map_err(e)?;
            draw_tick_label(&root, log_tick_label(v), (x - 2 * mark, y), false, px(15))?;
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
        if s.line && (s.dashed || dashed_pass(s.colour.unwrap_or(n))) {
            chart
                .draw_series(DashedLineSeries::new(
                    xy.clone(),
                    px(8),
                    px(5),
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
        for &(x, y, err) in &s.points {
            let Some(err) = err.filter(|e| e.is_finite() && *e > 0.0) else {
                continue;
            };
            let (Some(px_), Some(_), Some(hi)) = (axis(x, lx), axis(y, ly), axis(y + err, ly)) else {
                continue;
            };
            let lo = axis(y - err, ly).unwrap_or(y0);
            let (bx, top) = chart.backend_coord(&(px_, hi));
            let bx = bx + shift;
            let (_, bottom) = chart.backend_coord(&(px_, lo));
            let cap = px(4) as i32;
            let line = color.stroke_width(k);
            for path in [
                vec![(bx, top), (bx, bottom)],
                vec![(bx - cap, top), (bx + cap, top)],
                vec![(bx - cap, bottom), (bx + cap, bottom)],
            ] {
                root.draw(&PathElement::new(path, line)).map_err(e)?;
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
