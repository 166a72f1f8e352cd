//! How figures look: the font, colours and marker shapes, and the ticks of log axes.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use std::sync::Once;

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

pub(super) fn colour(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

/// Whether colour index `k` is in an odd pass through the palette: its lines are then
/// dashed, so that twelve curves stay twelve distinct lines (markers differ by shape).
pub(super) fn dashed_pass(k: usize) -> bool {
    (k / PALETTE.len()) % 2 == 1
}

/// Marker shapes, by series index.
#[derive(Clone, Copy, Debug)]
pub(super) enum Marker {
    Disc,
    Triangle,
    Square,
    Diamond,
    Cross,
}

pub(super) fn marker(k: usize) -> Marker {
    [
        Marker::Disc,
        Marker::Triangle,
        Marker::Square,
        Marker::Diamond,
        Marker::Cross,
    ][(k / PALETTE.len() + k) % 5]
}

pub(in crate::report) const FONT: &str = "sans-serif";

/// Registers the embedded font (once per process).
pub(in crate::report) fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is valid; a failure here would be a broken dependency.
        let _ = register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

/// Tick positions (log10) on a log axis from lo to hi: 1, 2, 5 x 10^k, or only the
/// decades when those are too many, or 1, 1.5, 2, 3 ... 9 x 10^k when they are too few.
pub(super) fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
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
/// raised and smaller): 0.01 ... 1000 as plain numbers with the digits they need, else 10 or m×10 with the
/// exponent k (the embedded font has superscript digits but no superscript minus).
pub(super) fn log_tick_label(v: f64) -> (String, Option<String>) {
    let k = v.floor() as i32;
    let m = (10f64.powf(v - k as f64) * 1e6).round() / 1e6;
    let (k, m) = if m >= 10.0 { (k + 1, m / 10.0) } else { (k, m) };
    if (-2..=3).contains(&k) {
        // As many decimals as the value needs: 0.015 is 1.5 x 10^-2, three of them.
        let fractional = (m - m.round()).abs() > 1e-6;
        let decimals = (fractional as i32 - k).max(0) as usize;
        let x = m * 10f64.powi(k);
        let t = format!("{x:.decimals$}");
        return (t, None);
    }
    let exponent = Some(k.to_string().replace('-', "−"));
    if (m - 1.0).abs() < 1e-9 {
        ("10".into(), exponent)
    } else {
        (format!("{}×10", super::super::trim_zeros(format!("{m:.1}"))), exponent)
    }
}

/// Draws a tick label with a raised exponent, anchored at `at`: horizontally centred
/// below it (x axis) or ending left of it (y axis).
pub(super) fn draw_tick_label<DB: DrawingBackend>(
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

/// A marker centred at the pixel `at` (r: the disc's radius; the other shapes are sized
/// to look as large). Series' markers and the legend's samples are drawn alike.
pub(super) fn draw_glyph<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    shape: Marker,
    style: ShapeStyle,
    (x, y): (i32, i32),
    r: i32,
) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    let q = r + 1;
    match shape {
        Marker::Disc => root.draw(&Circle::new((x, y), r, style)),
        Marker::Triangle => root.draw(&TriangleMarker::new((x, y), q, style)),
        Marker::Square => root.draw(&Rectangle::new([(x - r, y - r), (x + r, y + r)], style)),
        Marker::Diamond => root.draw(&Polygon::new(
            vec![(x, y - q), (x + q, y), (x, y + q), (x - q, y)],
            style,
        )),
        Marker::Cross => root.draw(&Cross::new((x, y), r, style.stroke_width(style.stroke_width.max(2)))),
    }
    .map_err(e)
}
