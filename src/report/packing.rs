//! A picture of a packing: disks to scale inside the sheared cell, with their periodic
//! images where they cross its edges, the contact network (line width by contact force)
//! and the rattlers shaded. Colours from Paul Tol's colour-blind-safe palette.

use crate::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// What is drawn, in the cell's own coordinates (lengths in small-disk diameters).
#[derive(Clone, Debug, Default)]
pub struct Packing {
    /// Box side L and strain gamma: the cell is spanned by (L, 0) and (gamma L, L).
    pub l: f64,
    pub gamma: f64,
    /// Centres inside the cell (x - gamma y in [0, L), y in [0, L)) and radii.
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub radius: Vec<f64>,
    pub rattler: Vec<bool>,
    /// Contacts: i, and the vector from i to the touching image of its partner, and the
    /// contact force.
    pub contacts: Vec<(usize, f64, f64, f64)>,
    /// A line under the picture (N, phi, p, z_1 ...).
    pub caption: String,
}

/// Pixels of the longer side of the picture.
const SIZE: u32 = 1400;
const SMALL: RGBColor = RGBColor(0x44, 0x77, 0xAA);
const LARGE: RGBColor = RGBColor(0x66, 0xCC, 0xEE);
const RATTLER: RGBColor = RGBColor(0xDD, 0xDD, 0xDD);
const EDGE: RGBColor = RGBColor(0x33, 0x33, 0x33);

/// Writes the picture as SVG or PNG, by the file's extension.
///
/// Errors: another extension, an empty packing, or the file cannot be written.
pub fn draw(p: &Packing, path: &Path) -> Result<()> {
    if p.x.is_empty() {
        return Err(crate::input_err!("nothing to draw: the packing has no disks"));
    }
    super::figures::register_fonts();
    let (w, h) = canvas(p);
    let fail = |e: String| Error::Io {
        path: path.to_owned(),
        source: std::io::Error::other(e),
    };
    match path.extension().and_then(|e| e.to_str()) {
        Some("svg") => render(SVGBackend::new(path, (w, h)).into_drawing_area(), p).map_err(fail),
        Some("png") => render(BitMapBackend::new(path, (w, h)).into_drawing_area(), p).map_err(fail),
        _ => Err(crate::input_err!(
            "{}: the picture is written as .png or .svg",
            path.display()
        )),
    }
}

/// The cell's extent in x: it leans by gamma L.
fn x_extent(p: &Packing) -> (f64, f64) {
    let shift = p.gamma * p.l;
    (shift.min(0.0), p.l + shift.max(0.0))
}

/// Margin around the cell, in cell units.
fn margin(p: &Packing) -> f64 {
    0.04 * p.l + 1.0
}

fn canvas(p: &Packing) -> (u32, u32) {
    let (x0, x1) = x_extent(p);
    let m = margin(p);
    let (wide, high) = (x1 - x0 + 2.0 * m, p.l + 2.0 * m);
    let scale = SIZE as f64 / wide.max(high);
    // Room for the caption below.
    ((wide * scale).ceil() as u32, (high * scale).ceil() as u32 + 50)
}

fn render<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, p: &Packing) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (x0, x1) = x_extent(p);
    let m = margin(p);
    let scale = SIZE as f64 / (x1 - x0 + 2.0 * m).max(p.l + 2.0 * m);
    let top = ((p.l + 2.0 * m) * scale).ceil();
    let px = |x: f64, y: f64| {
        (
            ((x - x0 + m) * scale).round() as i32,
            (top - (y + m) * scale).round() as i32,
        )
    };
    let shift = p.gamma * p.l;
    // Images of each disk that reach into the cell (in sheared coordinates s = x - gamma y
    // the cell is the square [0, L)^2).
    let images = |i: usize| {
        let (x, y, r) = (p.x[i], p.y[i], p.radius[i]);
        let mut out = Vec::new();
        for row in -1..=1 {
            for col in -1..=1 {
                let (ix, iy) = (x + col as f64 * p.l + row as f64 * shift, y + row as f64 * p.l);
                let s = ix - p.gamma * iy;
                let reach = 2.0 * r;
                if s > -reach && s < p.l + reach && iy > -reach && iy < p.l + reach {
                    out.push((ix, iy));
                }
            }
        }
        out
    };
    for i in 0..p.x.len() {
        let fill = if p.rattler[i] {
            RATTLER
        } else if crate::physics::state::is_small(p.radius[i]) {
            SMALL
        } else {
            LARGE
        };
        let r = ((p.radius[i] * scale).round() as i32).max(1);
        for (ix, iy) in images(i) {
            root.draw(&Circle::new(px(ix, iy), r, fill.mix(0.85).filled()))
                .map_err(e)?;
            root.draw(&Circle::new(px(ix, iy), r, EDGE.stroke_width(1)))
                .map_err(e)?;
        }
    }
    let f_max = p.contacts.iter().map(|c| c.3).fold(0.0, f64::max);
    for &(i, dx, dy, f) in &p.contacts {
        let width = 1 + (5.0 * f / f_max.max(f64::MIN_POSITIVE)).round() as u32;
        let (x, y) = (p.x[i], p.y[i]);
        let line = PathElement::new(vec![px(x, y), px(x + dx, y + dy)], BLACK.stroke_width(width));
        root.draw(&line).map_err(e)?;
    }
    let corners = [(0.0, 0.0), (p.l, 0.0), (p.l + shift, p.l), (shift, p.l), (0.0, 0.0)];
    let outline = PathElement::new(
        corners.iter().map(|&(x, y)| px(x, y)).collect::<Vec<_>>(),
        RED.stroke_width(2),
    );
    root.draw(&outline).map_err(e)?;
    let (_, h) = root.dim_in_pixel();
    root.draw(&Text::new(
        p.caption.clone(),
        (20, h as i32 - 38),
        (super::figures::FONT, 26).into_font().color(&BLACK),
    ))
    .map_err(e)?;
    Ok(())
}
