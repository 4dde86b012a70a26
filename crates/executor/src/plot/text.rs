//! Text from the embedded font8x8 bitmaps (public domain, 8×8 px), drawn at integer scales with
//! proportional spacing, horizontal or rotated 90° counter-clockwise (y-axis labels).
//!
//! Glyphs: ASCII, Latin-1 (², ±, ×, ·, …) and Greek (λ, ω, τ, ε, …) from font8x8, plus a few
//! hand-made ones: − (U+2212), – (U+2013), — (U+2014), ≤, ≥, ≈, ′. Markup: `_{..}` subscript,
//! `^{..}` superscript (braces required, so a plain `_` is printed as is).

use super::canvas::{Canvas, Rgb};
use font8x8::legacy::{BASIC_LEGACY, GREEK_LEGACY, LATIN_LEGACY};

/// Hand-made 8×8 glyphs (row-major, bit 0 = leftmost pixel, as in font8x8).
const EXTRA_GLYPHS: [(char, [u8; 8]); 7] = [
    ('\u{2212}', [0x00, 0x00, 0x00, 0x7F, 0x00, 0x00, 0x00, 0x00]), // − minus
    ('\u{2013}', [0x00, 0x00, 0x00, 0x7F, 0x00, 0x00, 0x00, 0x00]), // – en dash
    ('\u{2014}', [0x00, 0x00, 0x00, 0xFF, 0x00, 0x00, 0x00, 0x00]), // — em dash
    ('\u{2264}', [0x30, 0x0C, 0x03, 0x0C, 0x30, 0x00, 0x3F, 0x00]), // ≤
    ('\u{2265}', [0x03, 0x0C, 0x30, 0x0C, 0x03, 0x00, 0x3F, 0x00]), // ≥
    ('\u{2248}', [0x00, 0x6E, 0x3B, 0x00, 0x6E, 0x3B, 0x00, 0x00]), // ≈
    ('\u{2032}', [0x0C, 0x0C, 0x06, 0x00, 0x00, 0x00, 0x00, 0x00]), // ′ prime
];

/// A zero without font8x8's slash, as in typeset figures.
const PLAIN_ZERO: [u8; 8] = [0x1E, 0x33, 0x33, 0x33, 0x33, 0x33, 0x1E, 0x00];

/// Shown for characters the font does not have.
const MISSING_GLYPH: [u8; 8] = [0x7E, 0x42, 0x42, 0x42, 0x42, 0x42, 0x7E, 0x00];

/// Width of a blank glyph (space) in font pixels.
const SPACE_COLS: i32 = 3;

/// The 8×8 bitmap for `ch`.
pub fn glyph(ch: char) -> [u8; 8] {
    let cp = ch as u32;
    if ch == '0' {
        return PLAIN_ZERO;
    }
    if cp < 0x80 {
        return BASIC_LEGACY[cp as usize];
    }
    if (0xA0..0x100).contains(&cp) {
        return LATIN_LEGACY[(cp - 0xA0) as usize];
    }
    if (0x390..0x3CA).contains(&cp) {
        return GREEK_LEGACY[(cp - 0x390) as usize];
    }
    EXTRA_GLYPHS.iter().find(|(c, _)| *c == ch).map_or(MISSING_GLYPH, |(_, g)| *g)
}

/// Leftmost and rightmost inked column of a glyph, or `None` when blank.
fn ink_columns(g: &[u8; 8]) -> Option<(i32, i32)> {
    let all = g.iter().fold(0u8, |a, r| a | r);
    if all == 0 {
        return None;
    }
    Some((all.trailing_zeros() as i32, 7 - all.leading_zeros() as i32))
}

/// One glyph placed in text-local pixel coordinates (x right, y down, origin top-left).
struct Placed {
    bits: [u8; 8],
    first_col: i32,
    last_col: i32,
    x: i32,
    y: i32,
    scale: i32,
}

/// Lays out `s` at `scale`; returns the glyphs and the total advance width.
fn layout(s: &str, scale: i32) -> (Vec<Placed>, i32) {
    let scale = scale.max(1);
    let small = (scale - 1).max(1);
    let mut out = Vec::new();
    let mut x = 0;
    // Script state: (scale, y offset) for the current run.
    let mut script: Option<(i32, i32)> = None;
    let mut chars = s.chars().peekable();
    while let Some(ch) = chars.next() {
        if (ch == '_' || ch == '^') && chars.peek() == Some(&'{') && script.is_none() {
            chars.next();
            let dy = if ch == '_' { 4 * scale } else { -scale };
            script = Some((small, dy));
            continue;
        }
        if ch == '}' && script.is_some() {
            script = None;
            continue;
        }
        let (sc, dy) = script.unwrap_or((scale, 0));
        let g = glyph(ch);
        match ink_columns(&g) {
            None => x += (SPACE_COLS + 1) * sc,
            Some((a, b)) => {
                out.push(Placed { bits: g, first_col: a, last_col: b, x, y: dy, scale: sc });
                x += (b - a + 2) * sc;
            }
        }
    }
    // Drop the trailing inter-glyph gap.
    let width = if out.is_empty() { x } else { (x - out.last().map_or(0, |p| p.scale)).max(0) };
    (out, width)
}

/// Advance width in pixels of `s` drawn at `scale`.
pub fn text_width(s: &str, scale: i32) -> i32 {
    layout(s, scale).1
}

/// Line height in pixels at `scale` (8 font pixels).
pub fn text_height(scale: i32) -> i32 {
    8 * scale.max(1)
}

/// Horizontal anchoring of a text box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HAlign {
    /// `x` is the left edge.
    Left,
    /// `x` is the centre.
    Center,
    /// `x` is the right edge.
    Right,
}

/// Vertical anchoring of a text box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VAlign {
    /// `y` is the top edge.
    Top,
    /// `y` is the middle.
    Middle,
    /// `y` is the bottom edge.
    Bottom,
}

/// How horizontal text is drawn: size, colour, anchoring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TextStyle {
    /// Integer magnification of the 8×8 font (2 for labels, 3 for titles).
    pub scale: i32,
    /// Text colour.
    pub colour: Rgb,
    /// Horizontal anchor.
    pub h: HAlign,
    /// Vertical anchor.
    pub v: VAlign,
}

/// Draws `s` horizontally, anchored at `(x, y)` as `style` says.
pub fn draw_text(canvas: &mut Canvas, x: i32, y: i32, s: &str, style: &TextStyle) {
    let TextStyle { scale, colour: c, h, v } = *style;
    let (glyphs, w) = layout(s, scale);
    let ht = text_height(scale);
    let x0 = match h {
        HAlign::Left => x,
        HAlign::Center => x - w / 2,
        HAlign::Right => x - w,
    };
    let y0 = match v {
        VAlign::Top => y,
        VAlign::Middle => y - ht / 2,
        VAlign::Bottom => y - ht,
    };
    raster(canvas, &glyphs, c, |u, v| (x0 + u, y0 + v), false);
}

/// Draws `s` rotated 90° counter-clockwise (reading upwards), its box centred at `(cx, cy)`.
pub fn draw_text_vertical(canvas: &mut Canvas, cx: i32, cy: i32, s: &str, scale: i32, c: Rgb) {
    let (glyphs, w) = layout(s, scale);
    let ht = text_height(scale);
    // Text-local (u along the text, v down the line) → canvas: x = left + v, y = bottom − u.
    let left = cx - ht / 2;
    let bottom = cy + w / 2;
    raster(canvas, &glyphs, c, |u, v| (left + v, bottom - u), true);
}

/// Fills each set glyph pixel as a `scale`×`scale` block through the local→canvas map `at`.
fn raster(
    canvas: &mut Canvas,
    glyphs: &[Placed],
    c: Rgb,
    at: impl Fn(i32, i32) -> (i32, i32),
    rotated: bool,
) {
    for p in glyphs {
        for (row, bits) in p.bits.iter().enumerate() {
            for col in p.first_col..=p.last_col {
                if bits & (1 << col) == 0 {
                    continue;
                }
                let u = p.x + (col - p.first_col) * p.scale;
                let v = p.y + row as i32 * p.scale;
                for dv in 0..p.scale {
                    for du in 0..p.scale {
                        // When rotated, local u grows upwards: shift by one so blocks tile exactly.
                        let (x, y) =
                            if rotated { at(u + du + 1, v + dv) } else { at(u + du, v + dv) };
                        canvas.blend(x, y, c, 1.0);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::canvas::{BLACK, WHITE};

    #[test]
    fn width_is_proportional_and_scales() {
        // "1" has 6 inked columns; "." has 2; at scale 2 widths double.
        assert_eq!(text_width("1", 1), 6);
        assert_eq!(text_width(".", 1), 2);
        assert_eq!(text_width("1.", 1), 6 + 1 + 2);
        assert_eq!(text_width("1.", 2), 2 * (6 + 1 + 2));
        assert_eq!(text_width("", 2), 0);
        assert!(text_width("mmm", 2) > text_width("iii", 2));
    }

    #[test]
    fn subscript_is_smaller_than_plain() {
        assert!(text_width("ω_{h}", 2) < text_width("ωh", 2));
        // A plain underscore without braces is printed.
        assert_eq!(
            text_width("a_b", 1),
            text_width("a", 1) + text_width("_", 1) + text_width("b", 1) + 2
        );
    }

    #[test]
    fn greek_and_extra_glyphs_exist() {
        for ch in ['λ', 'ω', 'τ', 'ε', '−', '—', '≤', '²', '′', '±'] {
            assert_ne!(glyph(ch), MISSING_GLYPH, "{ch}");
            assert!(ink_columns(&glyph(ch)).is_some(), "{ch}");
        }
        assert_eq!(glyph('\u{4E00}'), MISSING_GLYPH);
    }

    #[test]
    fn drawn_text_inks_its_box_only() {
        let mut c = Canvas::new(100, 40).unwrap();
        draw_text(
            &mut c,
            10,
            10,
            "H",
            &TextStyle { scale: 2, colour: BLACK, h: HAlign::Left, v: VAlign::Top },
        );
        let w = text_width("H", 2);
        let dark = (0..100)
            .flat_map(|x| (0..40).map(move |y| (x, y)))
            .filter(|&(x, y)| c.pixel(x, y) == Some(BLACK));
        for (x, y) in dark {
            assert!((10..10 + w).contains(&x) && (10..26).contains(&y), "({x},{y})");
        }
        assert_eq!(c.pixel(10, 10), Some(BLACK)); // 'H' has ink in its top-left
        assert_eq!(c.pixel(5, 5), Some(WHITE));
    }

    #[test]
    fn vertical_text_is_taller_than_wide() {
        let mut c = Canvas::new(60, 200).unwrap();
        draw_text_vertical(&mut c, 30, 100, "HHHH", 2, BLACK);
        let dark: Vec<(i32, i32)> = (0..60)
            .flat_map(|x| (0..200).map(move |y| (x, y)))
            .filter(|&(x, y)| c.pixel(x, y) == Some(BLACK))
            .collect();
        let (xmin, xmax) =
            (dark.iter().map(|p| p.0).min().unwrap(), dark.iter().map(|p| p.0).max().unwrap());
        let (ymin, ymax) =
            (dark.iter().map(|p| p.1).min().unwrap(), dark.iter().map(|p| p.1).max().unwrap());
        assert!(xmax - xmin < 16 && ymax - ymin > 40);
    }
}
