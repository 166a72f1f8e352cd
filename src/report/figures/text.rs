//! Text with subscripts: a label writes `τ_a`, `φ_J` or `τ_{diss}` and gets a lowered,
//! smaller run, as a typeset paper has it (Unicode has subscript digits but no subscript
//! J, a or diss, and a literal underscore beside `τ₁` reads as a typo).

use super::style::FONT;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontTransform;

/// A run of text, on the baseline or lowered.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Run {
    pub text: String,
    pub sub: bool,
}

/// Splits `s` at `_x` (one character) and `_{...}` (a group) into runs.
pub(super) fn runs(s: &str) -> Vec<Run> {
    let mut out: Vec<Run> = Vec::new();
    let push = |out: &mut Vec<Run>, text: String, sub: bool| {
        if text.is_empty() {
            return;
        }
        match out.last_mut() {
            Some(last) if last.sub == sub => last.text.push_str(&text),
            _ => out.push(Run { text, sub }),
        }
    };
    let mut chars = s.chars().peekable();
    let mut plain = String::new();
    while let Some(c) = chars.next() {
        let next = chars.peek().copied();
        if c != '_' || next.is_none_or(char::is_whitespace) {
            plain.push(c);
            continue;
        }
        push(&mut out, std::mem::take(&mut plain), false);
        let sub: String = if next == Some('{') {
            chars.next();
            chars.by_ref().take_while(|&c| c != '}').collect()
        } else {
            chars.next().into_iter().collect()
        };
        push(&mut out, sub, true);
    }
    push(&mut out, plain, false);
    out
}

fn font(size: u32, sub: bool, rotated: bool) -> TextStyle<'static> {
    let size = if sub { size * 7 / 10 } else { size };
    let f = (FONT, size).into_font().color(&BLACK);
    if rotated {
        f.transform(FontTransform::Rotate270)
    } else {
        f
    }
}

/// Width and height in pixels of `s` drawn at `size`.
pub(super) fn size(s: &str, size: u32) -> (u32, u32) {
    let (mut w, mut h) = (0, 0);
    for r in runs(s) {
        // The embedded font always measures; a failure would leave the label unmeasured.
        let (rw, rh) = (FONT, if r.sub { size * 7 / 10 } else { size })
            .into_font()
            .box_size(&r.text)
            .unwrap_or((0, 0));
        w += rw;
        h = h.max(rh);
    }
    (w, h)
}

/// Where a label is anchored.
#[derive(Clone, Copy, Debug)]
pub(super) enum Anchor {
    /// Centred horizontally, top at the point (titles, the x axis's label).
    TopCentre,
    /// Left end at the point, centred vertically (legend entries).
    LeftMiddle,
    /// Rotated to read upwards, centred vertically at the point (the y axis's label).
    Upwards,
}

/// Draws `s` with its subscripts at `at`.
pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: &str,
    at: (i32, i32),
    size_px: u32,
    anchor: Anchor,
) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    let (w, h) = size(s, size_px);
    let (w, h) = (w as i32, h as i32);
    let drop = size_px as i32 * 4 / 10;
    let mut offset = 0;
    for r in runs(s) {
        let rotated = matches!(anchor, Anchor::Upwards);
        let style = font(size_px, r.sub, rotated);
        let shift = if r.sub { drop } else { 0 };
        let pos = match anchor {
            Anchor::TopCentre => (at.0 - w / 2 + offset, at.1 + shift),
            Anchor::LeftMiddle => (at.0 + offset, at.1 - h / 2 + shift),
            // Rotated a quarter turn anticlockwise: the text runs up, its top to the left.
            Anchor::Upwards => (at.0 + shift, at.1 + w / 2 - offset),
        };
        // Measured unrotated: a rotated font's box is its height along x.
        let rw = size(&r.text, if r.sub { size_px * 7 / 10 } else { size_px }).0 as i32;
        root.draw(&Text::new(r.text, pos, style)).map_err(e)?;
        offset += rw;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(text: &str, sub: bool) -> Run {
        Run { text: text.into(), sub }
    }

    #[test]
    fn subscripts_are_one_character_or_a_group() {
        assert_eq!(runs("τ_a / τ₀"), vec![r("τ", false), r("a", true), r(" / τ₀", false)]);
        assert_eq!(runs("τ_{diss}"), vec![r("τ", false), r("diss", true)]);
        assert_eq!(runs("φ_J − φ"), vec![r("φ", false), r("J", true), r(" − φ", false)]);
        assert_eq!(
            runs("β/u_z = 1.2"),
            vec![r("β/u", false), r("z", true), r(" = 1.2", false)]
        );
        assert_eq!(runs("d_s²"), vec![r("d", false), r("s", true), r("²", false)]);
        // An underscore at the end or before a space is kept as it is.
        assert_eq!(runs("a_ b_"), vec![r("a_ b_", false)]);
        assert_eq!(runs("plain"), vec![r("plain", false)]);
    }

    #[test]
    fn a_subscript_is_narrower_than_the_same_text_in_line() {
        super::super::style::register_fonts();
        let (w_sub, _) = size("τ_{diss}", 20);
        let (w_line, _) = size("τdiss", 20);
        assert!(w_sub > 0 && w_sub < w_line, "{w_sub} {w_line}");
    }
}
