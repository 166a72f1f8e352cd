//! Figures as SVG and PNG, drawn like a paper's: log axes where the data span decades
//! (plotted as log10 with decade labels), labelled axes, a legend, error bars, fit lines
//! with their exponent. Text is rendered by a pure-Rust rasteriser (ab_glyph) from a font
//! embedded in the binary (Ubuntu Light, from the epaint_default_fonts crate), so a fresh
//! machine needs no system fonts.

use crate::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use std::path::{Path, PathBuf};
use std::sync::Once;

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

/// Paul Tol's "bright" colour-blind-safe scheme (grey left out: it is the rattlers'
/// colour elsewhere), cycled with five marker shapes, so that 30 series stay distinct.
const PALETTE: [RGBColor; 6] = [
    RGBColor(0x44, 0x77, 0xAA),
    RGBColor(0xEE, 0x66, 0x77),
    RGBColor(0x22, 0x88, 0x33),
    RGBColor(0xCC, 0xBB, 0x44),
    RGBColor(0x66, 0xCC, 0xEE),
    RGBColor(0xAA, 0x33, 0x77),
];

fn colour(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

/// Marker shapes, by series index.
#[derive(Clone, Copy, Debug)]
enum Marker {
    Disc,
    Triangle,
    Square,
    Diamond,
    Cross,
}

fn marker(k: usize) -> Marker {
    [
        Marker::Disc,
        Marker::Triangle,
        Marker::Square,
        Marker::Diamond,
        Marker::Cross,
    ][(k / PALETTE.len() + k) % 5]
}

pub(super) const FONT: &str = "sans-serif";

/// Registers the embedded font (once per process).
pub(super) fn register_fonts() {
    fonts()
}

fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is valid; a failure here would be a broken dependency.
        let _ = register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT);
    });
}

/// Writes `fig` as SVG and PNG into `dir`; returns the two paths.
///
/// Errors: no finite point to draw, or the files cannot be written.
pub fn draw(fig: &Figure, dir: &Path) -> Result<Vec<PathBuf>> {
    fonts();
    let (svg, png) = (
        dir.join(format!("{}.svg", fig.name)),
        dir.join(format!("{}.png", fig.name)),
    );
    let fail = |e: String| Error::Io {
        path: dir.join(&fig.name),
        source: std::io::Error::other(e),
    };
    render(SVGBackend::new(&svg, SIZE).into_drawing_area(), fig, 1).map_err(fail)?;
    // Twice the pixel density: readable at a single column's width.
    let big = (SIZE.0 * PNG_SCALE, SIZE.1 * PNG_SCALE);
    render(BitMapBackend::new(&png, big).into_drawing_area(), fig, PNG_SCALE).map_err(fail)?;
    Ok(vec![svg, png])
}

/// Plotted coordinate of a value on a (maybe log) axis; None when it cannot be drawn.
fn axis(v: f64, log: bool) -> Option<f64> {
    match log {
        true if v > 0.0 && v.is_finite() => Some(v.log10()),
        false if v.is_finite() => Some(v),
        _ => None,
    }
}

/// Tick label of a plotted coordinate.
fn tick(v: f64, log: bool) -> String {
    if !log {
        // Plain ticks at a precision the axis needs (the tick positions carry float noise).
        if v != 0.0 && !(1e-3..1e4).contains(&v.abs()) {
            return format!("{v:.2e}");
        }
        let t = format!("{v:.4}");
        let t = t.trim_end_matches('0').trim_end_matches('.');
        return if t == "-0" { "0".into() } else { t.to_string() };
    }
    let x = 10f64.powf(v);
    if (v - v.round()).abs() < 1e-9 {
        match v.round() as i32 {
            0 => "1".into(),
            1 => "10".into(),
            e => format!("1e{e}"),
        }
    } else {
        format!("{x:.1e}")
    }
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

/// A fit line in plotted coordinates, within the data's y range (a steep line would
/// otherwise stretch the axes far beyond the points).
fn fit_points(f: &FitLine, fig: &Figure) -> Vec<(f64, f64)> {
    let ys = fig
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter_map(|&(_, y, _)| axis(y, fig.log_y));
    let Some((y0, y1)) = range(ys) else {
        return Vec::new();
    };
    (0..=50)
        .filter_map(|i| {
            let x = f.x_min * (f.x_max / f.x_min).powf(i as f64 / 50.0);
            Some((axis(x, fig.log_x)?, axis(f.amplitude * x.powf(f.exponent), fig.log_y)?))
        })
        .filter(|&(_, y)| y >= y0 && y <= y1)
        .collect()
}

/// Plot area in pixels (the figure less margins, caption and label areas), for placing
/// the legend.
const PLOT_AREA: (f64, f64) = (690.0, 480.0);

/// Where the legend goes: the corner where its box covers the fewest drawn points; when
/// every corner covers some, the y range is raised so the legend sits above the data.
/// Returns the corner and the (maybe raised) top of the y range.
fn legend_place(
    fig: &Figure,
    drawn: &[(f64, f64)],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> (SeriesLabelPosition, f64) {
    let labels: Vec<&str> = fig
        .series
        .iter()
        .map(|s| s.label.as_str())
        .chain(fig.fits.iter().map(|f| f.label.as_str()))
        .chain(fig.diagonal.then_some("y = x"))
        .collect();
    // The box's size as fractions of the plot area (14 px text, 7 px a character).
    let widest = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0) as f64;
    let w = ((widest * 7.0 + 50.0) / PLOT_AREA.0).min(1.0);
    let h = ((labels.len() as f64 * 20.0 + 20.0) / PLOT_AREA.1).min(0.9);
    let unit: Vec<(f64, f64)> = drawn
        .iter()
        .map(|&(x, y)| ((x - x0) / (x1 - x0), (y - y0) / (y1 - y0)))
        .collect();
    let covered = |left: bool, top: bool| {
        unit.iter()
            .filter(|&&(u, v)| (if left { u <= w } else { u >= 1.0 - w }) && (if top { v >= 1.0 - h } else { v <= h }))
            .count()
    };
    let corners = [
        (SeriesLabelPosition::UpperLeft, true, true),
        (SeriesLabelPosition::UpperRight, false, true),
        (SeriesLabelPosition::LowerLeft, true, false),
        (SeriesLabelPosition::LowerRight, false, false),
    ];
    let (best, left, top) = corners
        .iter()
        .min_by_key(|(_, l, t)| covered(*l, *t))
        .cloned()
        .expect("four corners");
    if covered(left, top) == 0 {
        return (best, y1);
    }
    // Raise the top so that the data fill the lower 1 - h of the plot.
    (SeriesLabelPosition::UpperLeft, y0 + (y1 - y0) / (1.0 - h))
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

/// Tick positions (log10) on a log axis from lo to hi: 1, 2, 5 x 10^k, or only the
/// decades when those are too many, or 1, 1.5, 2, 3 ... 9 x 10^k when they are too few.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let within = |mantissas: &[f64]| -> Vec<f64> {
        let mut out = Vec::new();
        for k in (lo.floor() as i32 - 1)..=(hi.ceil() as i32 + 1) {
            for &m in mantissas {
                let v = (m * 10f64.powi(k)).log10();
                if v >= lo && v <= hi {
                    out.push(v);
                }
            }
        }
        out
    };
    let ticks = within(&[1.0, 2.0, 5.0]);
    if ticks.len() > 10 {
        let decades = within(&[1.0]);
        if decades.len() >= 2 {
            return decades;
        }
    }
    if ticks.len() < 3 {
        return within(&[1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    }
    ticks
}

/// The label of a log tick at log10 value v, as its base and its exponent (drawn
/// raised and smaller): 0.01 ... 1000 as plain numbers, else 10 or m×10 with the
/// exponent k (the embedded font has superscript digits but no superscript minus).
fn log_tick_label(v: f64) -> (String, Option<String>) {
    let k = v.floor() as i32;
    let m = (10f64.powf(v - k as f64) * 1e6).round() / 1e6;
    let (k, m) = if m >= 10.0 { (k + 1, m / 10.0) } else { (k, m) };
    if (-2..=3).contains(&k) {
        let x = m * 10f64.powi(k);
        let t = format!("{x:.2}");
        let t = t.trim_end_matches('0').trim_end_matches('.');
        return (t.to_string(), None);
    }
    let exponent = Some(k.to_string().replace('-', "−"));
    if (m - 1.0).abs() < 1e-9 {
        ("10".into(), exponent)
    } else {
        let mantissa = format!("{m:.1}");
        (
            format!("{}×10", mantissa.trim_end_matches('0').trim_end_matches('.')),
            exponent,
        )
    }
}

/// Draws a tick label with a raised exponent, anchored at `at`: horizontally centred
/// below it (x axis) or ending left of it (y axis).
fn draw_tick_label<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (base, exponent): (String, Option<String>),
    at: (i32, i32),
    x_axis: bool,
    size: u32,
) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    let font = (FONT, size).into_font().color(&BLACK);
    let small = (FONT, size * 3 / 4).into_font().color(&BLACK);
    let (wb, hb) = root.estimate_text_size(&base, &font).map_err(e)?;
    let we = match &exponent {
        Some(x) => root.estimate_text_size(x, &small).map_err(e)?.0,
        None => 0,
    };
    let width = (wb + we) as i32;
    let (left, top) = if x_axis {
        (at.0 - width / 2, at.1)
    } else {
        (at.0 - width, at.1 - hb as i32 / 2)
    };
    root.draw(&Text::new(base, (left, top), font)).map_err(e)?;
    if let Some(x) = exponent {
        root.draw(&Text::new(x, (left + wb as i32, top - hb as i32 / 3), small))
            .map_err(e)?;
    }
    Ok(())
}

/// One series' markers (and legend entry) in its shape.
fn draw_markers<DB: DrawingBackend, CT: CoordTranslate<From = (f64, f64)>>(
    chart: &mut ChartContext<'_, DB, CT>,
    xy: Vec<(f64, f64)>,
    shape: Marker,
    style: ShapeStyle,
    r: i32,
    label: &str,
) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    let q = r + 1;
    let diamond = move || Polygon::new(vec![(0, -q), (q, 0), (0, q), (-q, 0)], style);
    match shape {
        Marker::Disc => {
            chart
                .draw_series(xy.into_iter().map(|p| Circle::new(p, r, style)))
                .map_err(e)?
                .label(label)
                .legend(move |(x, y)| Circle::new((x + 10, y), r, style));
        }
        Marker::Triangle => {
            chart
                .draw_series(xy.into_iter().map(|p| TriangleMarker::new(p, q, style)))
                .map_err(e)?
                .label(label)
                .legend(move |(x, y)| TriangleMarker::new((x + 10, y), q, style));
        }
        Marker::Square => {
            chart
                .draw_series(
                    xy.into_iter()
                        .map(|p| EmptyElement::at(p) + Rectangle::new([(-r, -r), (r, r)], style)),
                )
                .map_err(e)?
                .label(label)
                .legend(move |(x, y)| Rectangle::new([(x + 10 - r, y - r), (x + 10 + r, y + r)], style));
        }
        Marker::Diamond => {
            chart
                .draw_series(xy.into_iter().map(|p| EmptyElement::at(p) + diamond()))
                .map_err(e)?
                .label(label)
                .legend(move |(x, y)| {
                    Polygon::new(
                        vec![(x + 10, y - q), (x + 10 + q, y), (x + 10, y + q), (x + 10 - q, y)],
                        style,
                    )
                });
        }
        Marker::Cross => {
            let thick = style.stroke_width(2);
            chart
                .draw_series(xy.into_iter().map(|p| Cross::new(p, r, thick)))
                .map_err(e)?
                .label(label)
                .legend(move |(x, y)| Cross::new((x + 10, y), r, thick));
        }
    }
    Ok(())
}

/// Draws `fig` at `k` device pixels per unit (1 for SVG, [`PNG_SCALE`] for PNG).
fn render<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure, k: u32) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    let px = |v: u32| v * k;
    let pts: Vec<(f64, f64)> = fig
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter_map(|&(x, y, _)| Some((axis(x, fig.log_x)?, axis(y, fig.log_y)?)))
        .collect();
    let ((x0, x1), (y0, y1)) = axis_ranges(fig).ok_or("no finite point to draw")?;
    let fit_lines: Vec<Vec<(f64, f64)>> = fig.fits.iter().map(|f| fit_points(f, fig)).collect();
    let drawn: Vec<(f64, f64)> = pts.iter().chain(fit_lines.iter().flatten()).copied().collect();
    let (corner, y1) = legend_place(fig, &drawn, (x0, x1), (y0, y1));
    root.fill(&WHITE).map_err(e)?;
    let (lx, ly) = (fig.log_x, fig.log_y);
    let mut chart = ChartBuilder::on(&root)
        .caption(&fig.title, (FONT, px(22)))
        .margin(px(16))
        .x_label_area_size(px(52))
        .y_label_area_size(px(84))
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    // A log axis gets its own ticks (1, 2, 5 x 10^k, drawn below); a linear one plotters'.
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(&fig.x_label)
        .y_desc(&fig.y_label)
        .x_label_formatter(&|v| tick(*v, false))
        .y_label_formatter(&|v| tick(*v, false))
        .label_style((FONT, px(15)))
        .axis_desc_style((FONT, px(18)))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .x_labels(if lx { 0 } else { 8 })
        .y_labels(if ly { 0 } else { 8 });
    mesh.draw().map_err(e)?;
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
    for (n, s) in fig.series.iter().enumerate() {
        let k_colour = s.colour.unwrap_or(n);
        let color = colour(k_colour).to_rgba();
        let style = if s.hollow {
            color.stroke_width(px(2))
        } else {
            color.filled()
        };
        let xy: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter_map(|&(x, y, _)| Some((axis(x, lx)?, axis(y, ly)?)))
            .collect();
        if s.line {
            chart
                .draw_series(LineSeries::new(xy, color.stroke_width(px(2))))
                .map_err(e)?
                .label(&s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            continue;
        }
        let bars: Vec<(f64, f64, f64, f64)> = s
            .points
            .iter()
            .filter_map(|&(x, y, err)| {
                let err = err.filter(|e| e.is_finite() && *e > 0.0)?;
                let (px_, py) = (axis(x, lx)?, axis(y, ly)?);
                Some((px_, axis(y - err, ly).unwrap_or(y0), py, axis(y + err, ly)?))
            })
            .collect();
        chart
            .draw_series(
                bars.into_iter()
                    .map(|(x, lo, mid, hi)| ErrorBar::new_vertical(x, lo, mid, hi, color.stroke_width(k), px(8))),
            )
            .map_err(e)?;
        draw_markers(&mut chart, xy, marker(n), style, r, &s.label)?;
    }
    for (n, (f, line)) in fig.fits.iter().zip(fit_lines).enumerate() {
        let of = f
            .of_series
            .map(|i| fig.series.get(i).and_then(|s| s.colour).unwrap_or(i));
        let color = colour(of.unwrap_or(n + 3)).to_rgba();
        let drawn = if f.dashed {
            chart.draw_series(DashedLineSeries::new(line, px(8), px(5), color.stroke_width(px(2))))
        } else {
            chart.draw_series(LineSeries::new(line, color.stroke_width(px(2))))
        };
        drawn
            .map_err(e)?
            .label(&f.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    if fig.diagonal {
        let (a, b) = (x0.max(y0), x1.min(y1));
        chart
            .draw_series(LineSeries::new(vec![(a, a), (b, b)], BLACK.mix(0.5).stroke_width(k)))
            .map_err(e)?
            .label("y = x")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
    }
    chart
        .configure_series_labels()
        .label_font((FONT, px(15)))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(corner)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scatter(points: Vec<(f64, f64)>) -> Figure {
        Figure {
            name: "t".into(),
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            log_x: false,
            log_y: false,
            series: vec![Series {
                label: "data".into(),
                points: points.iter().map(|&(x, y)| (x, y, None)).collect(),
                ..Default::default()
            }],
            fits: vec![],
            diagonal: false,
        }
    }

    #[test]
    fn the_legend_avoids_the_data() {
        // A falling line leaves the upper right and the lower left empty.
        let line: Vec<(f64, f64)> = (0..=20).map(|i| (i as f64, 20.0 - i as f64)).collect();
        let fig = scatter(line.clone());
        let (corner, top) = legend_place(&fig, &line, (0.0, 20.0), (0.0, 20.0));
        assert!(matches!(corner, SeriesLabelPosition::UpperRight), "{corner:?}");
        assert_eq!(top, 20.0);
        // Data in every corner: the y range is raised above them.
        let corners = vec![(0.0, 0.0), (0.0, 20.0), (20.0, 0.0), (20.0, 20.0)];
        let (_, top) = legend_place(&scatter(corners.clone()), &corners, (0.0, 20.0), (0.0, 20.0));
        assert!(top > 20.0, "{top}");
    }

    #[test]
    fn draws_a_log_log_figure_with_fit_and_error_bars() {
        let dir = tempfile::tempdir().unwrap();
        let fig = Figure {
            name: "t".into(),
            title: "tau against phi_J - phi".into(),
            x_label: "φ_J − φ".into(),
            y_label: "τ".into(),
            log_x: true,
            log_y: true,
            series: vec![Series {
                label: "gdot = 1e-4".into(),
                points: (1..6)
                    .map(|k| (0.01 * k as f64, 10.0 / (0.01 * k as f64), Some(1.0)))
                    .collect(),
                line: false,
                ..Default::default()
            }],
            fits: vec![FitLine {
                label: "beta = 1.00(2)".into(),
                amplitude: 10.0,
                exponent: -1.0,
                x_min: 0.01,
                x_max: 0.05,
                of_series: Some(0),
                dashed: false,
            }],
            diagonal: false,
        };
        let files = draw(&fig, dir.path()).unwrap();
        assert!(std::fs::read_to_string(&files[0]).unwrap().contains("gdot = 1e-4"));
        assert!(std::fs::metadata(&files[1]).unwrap().len() > 5000);
        let empty = Figure {
            series: vec![],
            fits: vec![],
            ..fig
        };
        assert!(draw(&empty, dir.path()).is_err());
    }

    /// Every point and both ends of every error bar lie inside the plotted ranges, on log
    /// and linear axes (a bar reaching below zero on a log axis is drawn to the bottom).
    #[test]
    fn axis_ranges_hold_every_point_and_error_bar() {
        for (log_x, log_y) in [(false, false), (true, true), (false, true)] {
            let points: Vec<(f64, f64, Option<f64>)> = (1..40)
                .map(|k| {
                    let x = 0.001 * k as f64 * k as f64;
                    let y = 1e3 / x;
                    // Bars of 1 % to 300 % of the value, some absent.
                    let err = (k % 4 != 0).then_some(y * 0.01 * ((k * 37) % 300) as f64);
                    (x, y, err)
                })
                .collect();
            let fig = Figure {
                log_x,
                log_y,
                series: vec![Series {
                    points: points.clone(),
                    ..Default::default()
                }],
                ..scatter(vec![])
            };
            let ((x0, x1), (y0, y1)) = axis_ranges(&fig).unwrap();
            let inside = |v: Option<f64>, lo: f64, hi: f64| v.is_none_or(|v| v >= lo && v <= hi);
            for (x, y, err) in points {
                assert!(
                    inside(axis(x, log_x), x0, x1) && inside(axis(y, log_y), y0, y1),
                    "({x}, {y})"
                );
                if let Some(e) = err {
                    assert!(
                        inside(axis(y + e, log_y), y0, y1),
                        "bar top of ({x}, {y}) +- {e} outside [{y0}, {y1}]"
                    );
                    assert!(inside(axis(y - e, log_y), y0, y1), "bar bottom of ({x}, {y}) +- {e}");
                }
            }
        }
    }

    #[test]
    fn log_ticks_are_1_2_5_with_powers_of_ten() {
        let text = |v: f64| match log_tick_label(v) {
            (b, Some(x)) => format!("{b}^{x}"),
            (b, None) => b,
        };
        let t: Vec<String> = log_ticks(-3.1, -0.9).into_iter().map(text).collect();
        assert_eq!(t, ["10^−3", "2×10^−3", "5×10^−3", "0.01", "0.02", "0.05", "0.1"]);
        let t: Vec<String> = log_ticks(1.69, 2.25).into_iter().map(text).collect();
        assert_eq!(t, ["50", "60", "70", "80", "90", "100", "150"]);
        // Many decades: only the decades.
        assert_eq!(log_ticks(0.0, 8.0).len(), 9);
        assert_eq!(text(13.0f64.log10() + 5.0), "1.3×10^6");
    }
}
