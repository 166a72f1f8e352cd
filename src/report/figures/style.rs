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
/// decades when those are too many, or 1, 1.5, 2, 3 ... 9 x 10^k when they are too few,
/// or evenly spaced ones (a step of 1, 2 or 5 x 10^j) on an axis narrower than those.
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
    if ticks.len() >= 3 {
        return ticks;
    }
    let fine = within(&[1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    if fine.len() >= 3 {
        return fine;
    }
    evenly_spaced(10f64.powf(lo), 10f64.powf(hi))
}

/// Three or more ticks (log10) at multiples of the largest round step (1, 2 or 5 x 10^j)
/// that puts three between a and b.
fn evenly_spaced(a: f64, b: f64) -> Vec<f64> {
    let j = ((b - a) / 3.0).log10().floor();
    let at = |step: f64| -> Vec<f64> {
        let first = (a / step).ceil() as i64;
        (first..)
            .map(|i| i as f64 * step)
            .take_while(|&v| v <= b)
            .map(f64::log10)
            .collect()
    };
    [5.0, 2.0, 1.0, 0.5, 0.2, 0.1]
        .into_iter()
        .map(|m| at(m * 10f64.powf(j)))
        .find(|t| t.len() >= 3)
        .unwrap_or_default()
}

/// The labels of an axis's log ticks (log10 values), each as its base and its exponent
/// (drawn raised and smaller), in one notation for the whole axis: plain numbers with the
/// digits they need when every tick is within 0.01 ... 9999, else 10 or m×10 with the
/// exponent k (the embedded font has superscript digits but no superscript minus), so that
/// no axis reads 5000 beside 10^4 or 10^-3 beside 0.01.
pub(super) fn log_tick_labels(ticks: &[f64]) -> Vec<(String, Option<String>)> {
    let split = |v: f64| {
        let k = v.floor() as i32;
        let m = (10f64.powf(v - k as f64) * 1e6).round() / 1e6;
        if m >= 10.0 { (k + 1, m / 10.0) } else { (k, m) }
    };
    let plain = ticks.iter().all(|&v| (-2..=3).contains(&split(v).0));
    ticks
        .iter()
        .map(|&v| {
            let (k, m) = split(v);
            // The mantissa's decimals: 1.5 has one, 3.25 two (ticks of a narrow axis).
            let digits = (0..3)
                .find(|&d| (m * 10f64.powi(d) - (m * 10f64.powi(d)).round()).abs() < 1e-6)
                .unwrap_or(3);
            if plain {
                let decimals = (digits - k).max(0) as usize;
                return (format!("{:.decimals$}", m * 10f64.powi(k)), None);
            }
            let exponent = Some(k.to_string().replace('-', "−"));
            match (m - 1.0).abs() < 1e-9 {
                true => ("10".into(), exponent),
                false => (format!("{m:.0$}×10", digits as usize), exponent),
            }
        })
        .collect()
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
