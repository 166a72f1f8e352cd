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
    render(SVGBackend::new(&svg, SIZE).into_drawing_area(), fig).map_err(fail)?;
    render(BitMapBackend::new(&png, SIZE).into_drawing_area(), fig).map_err(fail)?;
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

fn render<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    let pts: Vec<(f64, f64)> = fig
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter_map(|&(x, y, _)| Some((axis(x, fig.log_x)?, axis(y, fig.log_y)?)))
        .collect();
    let (x0, x1) = range(pts.iter().map(|p| p.0)).ok_or("no finite point to draw")?;
    let (y0, y1) = range(pts.iter().map(|p| p.1)).ok_or("no finite point to draw")?;
    let fit_lines: Vec<Vec<(f64, f64)>> = fig.fits.iter().map(|f| fit_points(f, fig)).collect();
    let drawn: Vec<(f64, f64)> = pts.iter().chain(fit_lines.iter().flatten()).copied().collect();
    let (corner, y1) = legend_place(fig, &drawn, (x0, x1), (y0, y1));
    root.fill(&WHITE).map_err(e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&fig.title, (FONT, 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    let (lx, ly) = (fig.log_x, fig.log_y);
    chart
        .configure_mesh()
        .x_desc(&fig.x_label)
        .y_desc(&fig.y_label)
        .x_label_formatter(&|v| tick(*v, lx))
        .y_label_formatter(&|v| tick(*v, ly))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 17))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(e)?;
    for (k, s) in fig.series.iter().enumerate() {
        let color = Palette99::pick(s.colour.unwrap_or(k)).to_rgba();
        let style = if s.hollow {
            color.stroke_width(2)
        } else {
            color.filled()
        };
        let xy: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter_map(|&(x, y, _)| Some((axis(x, lx)?, axis(y, ly)?)))
            .collect();
        let legend = move |(x, y): (i32, i32)| Circle::new((x + 10, y), 4, style);
        if s.line {
            chart
                .draw_series(LineSeries::new(xy, color.stroke_width(2)))
                .map_err(e)?
                .label(&s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            continue;
        }
        chart
            .draw_series(xy.iter().map(|&p| Circle::new(p, 4, style)))
            .map_err(e)?
            .label(&s.label)
            .legend(legend);
        let bars: Vec<(f64, f64, f64)> = s
            .points
            .iter()
            .filter_map(|&(x, y, err)| {
                let err = err?;
                let (px, lo, hi) = (axis(x, lx)?, axis(y - err, ly).unwrap_or(y0), axis(y + err, ly)?);
                Some((px, lo.max(y0), hi.min(y1)))
            })
            .collect();
        chart
            .draw_series(
                bars.into_iter()
                    .map(|(x, lo, hi)| PathElement::new(vec![(x, lo), (x, hi)], color)),
            )
            .map_err(e)?;
    }
    for (k, (f, line)) in fig.fits.iter().zip(fit_lines).enumerate() {
        let of = f
            .of_series
            .map(|i| fig.series.get(i).and_then(|s| s.colour).unwrap_or(i));
        let color = Palette99::pick(of.unwrap_or(k + 20)).to_rgba();
        let drawn = if f.dashed {
            chart.draw_series(DashedLineSeries::new(line, 8, 5, color.stroke_width(2)))
        } else {
            chart.draw_series(LineSeries::new(line, color.stroke_width(2)))
        };
        drawn
            .map_err(e)?
            .label(&f.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    if fig.diagonal {
        let (a, b) = (x0.max(y0), x1.min(y1));
        chart
            .draw_series(LineSeries::new(vec![(a, a), (b, b)], BLACK.mix(0.5)))
            .map_err(e)?
            .label("y = x")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
    }
    chart
        .configure_series_labels()
        .label_font((FONT, 14))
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
}
