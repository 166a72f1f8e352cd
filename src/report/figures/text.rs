//! Text with subscripts and superscripts: a label writes `τ_a`, `φ_J` or `τ_{diss}` and
//! gets a lowered, smaller run, `10^{−4}` a raised one, as a typeset paper has it
//! (Unicode has subscript digits but no subscript J, a or diss, the embedded font no
//! superscript minus, and a literal underscore beside `τ₁` reads as a typo).

use super::style::FONT;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontTransform;

/// Where a run sits: on the baseline, lowered or raised.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Place {
    Line,
    Sub,
    Sup,
}

/// A run of text and its place.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Run {
    pub text: String,
    pub place: Place,
}

impl Run {
    fn size(&self, size: u32) -> u32 {
        if self.place == Place::Line { size } else { size * 7 / 10 }
    }
}

/// Splits `s` at `_x` / `^x` (one character) and `_{...}` / `^{...}` (a group) into runs.
pub(super) fn runs(s: &str) -> Vec<Run> {
    let mut out: Vec<Run> = Vec::new();
    let push = |out: &mut Vec<Run>, text: String, place: Place| {
        if text.is_empty() {
            return;
        }
        match out.last_mut() {
            Some(last) if last.place == place => last.text.push_str(&text),
            _ => out.push(Run { text, place }),
        }
    };
    let mut chars = s.chars().peekable();
    let mut plain = String::new();
    while let Some(c) = chars.next() {
        let next = chars.peek().copied();
        let place = match c {
            '_' => Place::Sub,
            '^' => Place::Sup,
            _ => Place::Line,
        };
        if place == Place::Line || next.is_none_or(char::is_whitespace) {
            plain.push(c);
            continue;
        }
        push(&mut out, std::mem::take(&mut plain), Place::Line);
        let group: String = if next == Some('{') {
            chars.next();
            chars.by_ref().take_while(|&c| c != '}').collect()
        } else {
            chars.next().into_iter().collect()
        };
        push(&mut out, group, place);
    }
    push(&mut out, plain, Place::Line);
    out
}

fn font(size: u32, rotated: bool) -> TextStyle<'static> {
    let f = (FONT, size).into_font().color(&BLACK);
    if rotated {
        f.transform(FontTransform::Rotate270)
    } else {
        f
    }
}

/// The combining dot above (γ̇): drawn by hand, since the rasteriser places a combining
/// mark after its base instead of over it (the dot of γ̇= sat on the =).
const COMBINING_DOT: char = '\u{307}';
/// The spacing dot above, centred over the base in its place.
const DOT: &str = "\u{2d9}";

/// `s` in pieces, each with whether its last character carries a dot above.
fn pieces(s: &str) -> Vec<(String, bool)> {
    let mut out: Vec<(String, bool)> = vec![(String::new(), false)];
    for c in s.chars() {
        let last = out.last_mut().expect("never empty");
        match c {
            COMBINING_DOT => {
                last.1 = true;
                out.push((String::new(), false));
            }
            c => last.0.push(c),
        }
    }
    out.retain(|(t, _)| !t.is_empty());
    out
}

/// Width and height in pixels of the plain text `t` (no runs) at `size`.
fn plain_size(t: &str, size: u32) -> (u32, u32) {
    let t: String = t.chars().filter(|&c| c != COMBINING_DOT).collect();
    // The embedded font always measures; a failure would leave the label unmeasured.
    (FONT, size).into_font().box_size(&t).unwrap_or((0, 0))
}

/// Width and height in pixels of `s` drawn at `size`.
pub(super) fn size(s: &str, size: u32) -> (u32, u32) {
    let (mut w, mut h) = (0, 0);
    for r in runs(s) {
        let (rw, rh) = plain_size(&r.text, r.size(size));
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

/// Draws `s` with its subscripts and superscripts at `at`.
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
    let rotated = matches!(anchor, Anchor::Upwards);
    // Where text `offset` pixels along the line and `shift` down from its top starts.
    let pos = |offset: i32, shift: i32| match anchor {
        Anchor::TopCentre => (at.0 - w / 2 + offset, at.1 + shift),
        Anchor::LeftMiddle => (at.0 + offset, at.1 - h / 2 + shift),
        // Rotated a quarter turn anticlockwise: the text runs up, its top to the left.
        Anchor::Upwards => (at.0 + shift, at.1 + w / 2 - offset),
    };
    let mut offset = 0;
    for r in runs(s) {
        let size = r.size(size_px);
        let style = font(size, rotated);
        // Pixels down (the upwards text: to the right) from the line's top.
        let shift = match r.place {
            Place::Line => 0,
            Place::Sub => drop,
            Place::Sup => -drop / 2,
        };
        for (text, dotted) in pieces(&r.text) {
            // Measured unrotated: a rotated font's box is its height along x.
            let pw = plain_size(&text, size).0 as i32;
            if dotted {
                let last = text.chars().last().map(String::from).unwrap_or_default();
                let (lw, dw) = (plain_size(&last, size).0 as i32, plain_size(DOT, size).0 as i32);
                let dot_at = pos(offset + pw - lw + (lw - dw) / 2, shift);
                root.draw(&Text::new(DOT, dot_at, style.clone())).map_err(e)?;
            }
            root.draw(&Text::new(text, pos(offset, shift), style.clone()))
                .map_err(e)?;
            offset += pw;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(text: &str, sub: bool) -> Run {
        let place = if sub { Place::Sub } else { Place::Line };
        Run {
            text: text.into(),
            place,
        }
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
        let sup = |text: &str| Run {
            text: text.into(),
            place: Place::Sup,
        };
        assert_eq!(runs("γ̇ = 10^{−4}"), vec![r("γ̇ = 10", false), sup("−4")]);
        assert_eq!(runs("x^2_i"), vec![r("x", false), sup("2"), r("i", true)]);
    }

    #[test]
    fn a_subscript_is_narrower_than_the_same_text_in_line() {
        super::super::style::register_fonts();
        let (w_sub, _) = size("τ_{diss}", 20);
        let (w_line, _) = size("τdiss", 20);
        assert!(w_sub > 0 && w_sub < w_line, "{w_sub} {w_line}");
    }

    #[test]
    fn a_dot_above_sits_over_its_letter_and_takes_no_width() {
        super::super::style::register_fonts();
        let p = |t: &str, dotted| (t.to_string(), dotted);
        assert_eq!(pieces("γ̇=10"), vec![p("γ", true), p("=10", false)]);
        assert_eq!(pieces("a γ̇ b γ̇"), vec![p("a γ", true), p(" b γ", true)]);
        assert_eq!(pieces("plain"), vec![p("plain", false)]);
        assert_eq!(size("γ̇=10^{−4}", 20), size("γ=10^{−4}", 20));
    }
}
