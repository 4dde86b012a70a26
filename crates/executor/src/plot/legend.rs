//! Legend boxes: a framed list of swatches (patch, dot, halo, line) with labels.

use super::axes::{INK, LABEL_SCALE};
use super::canvas::{Canvas, Rect, Rgb, WHITE};
use super::text::{draw_text, text_height, text_width, HAlign, TextStyle, VAlign};

/// What is drawn before a legend label.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Swatch {
    /// No swatch: the label is a bold-ish section heading.
    Heading,
    /// A filled square (regime-map cells).
    Patch(Rgb),
    /// A filled dot of the given radius.
    Dot(Rgb, f64),
    /// A light halo of the given radius (the secondary bifurcation series).
    Halo(Rgb, f64),
    /// A line sample; `true` when dashed.
    Line(Rgb, bool),
}

/// One legend row.
#[derive(Debug, Clone)]
pub struct LegendEntry {
    /// The swatch.
    pub swatch: Swatch,
    /// The label.
    pub label: String,
}

const PAD: i32 = 10;
const SWATCH_W: i32 = 28;
const ROW_GAP: i32 = 10;
/// Extra space above every heading but the first.
const HEADING_GAP: i32 = 8;

fn later_headings(entries: &[LegendEntry]) -> i32 {
    entries.iter().skip(1).filter(|e| e.swatch == Swatch::Heading).count() as i32
}

/// Size in pixels of the legend box for `entries`.
pub fn legend_size(entries: &[LegendEntry]) -> (i32, i32) {
    let th = text_height(LABEL_SCALE);
    let w = entries
        .iter()
        .map(|e| {
            text_width(&e.label, LABEL_SCALE)
                + if e.swatch == Swatch::Heading { 0 } else { SWATCH_W + 8 }
        })
        .max()
        .unwrap_or(0);
    let n = entries.len() as i32;
    (
        w + 2 * PAD,
        n * th + (n - 1).max(0) * ROW_GAP + 2 * PAD + HEADING_GAP * later_headings(entries),
    )
}

/// Draws the legend with its top-left corner at `(x, y)`; returns its rectangle.
pub fn draw_legend(canvas: &mut Canvas, x: i32, y: i32, entries: &[LegendEntry]) -> Rect {
    let (w, h) = legend_size(entries);
    let r = Rect::new(x, y, w, h);
    canvas.fill_rect(r, WHITE, 0.9);
    canvas.stroke_rect(r, 1, [190, 190, 190]);
    let th = text_height(LABEL_SCALE);
    let mut yy = y + PAD;
    for (i, e) in entries.iter().enumerate() {
        if i > 0 && e.swatch == Swatch::Heading {
            yy += HEADING_GAP;
        }
        let cy = f64::from(yy) + f64::from(th) / 2.0;
        let sx = f64::from(x + PAD);
        let mut tx = x + PAD + SWATCH_W + 8;
        match e.swatch {
            Swatch::Heading => tx = x + PAD,
            Swatch::Patch(c) => {
                canvas.fill_rect(Rect::new(x + PAD + 4, yy, SWATCH_W - 8, th), c, 1.0);
                canvas.stroke_rect(Rect::new(x + PAD + 4, yy, SWATCH_W - 8, th), 1, [90, 90, 90]);
            }
            Swatch::Dot(c, rad) => canvas.disc(sx + f64::from(SWATCH_W) / 2.0, cy, rad, c, 1.0),
            Swatch::Halo(c, rad) => canvas.disc(
                sx + f64::from(SWATCH_W) / 2.0,
                cy,
                rad,
                super::canvas::lighten(c, 0.6),
                1.0,
            ),
            Swatch::Line(c, dashed) => {
                let (p, q) = ((sx, cy), (sx + f64::from(SWATCH_W), cy));
                if dashed {
                    canvas.dashed_line(p, q, 1.5, 6.0, 4.0, c);
                } else {
                    canvas.polyline(&[p, q], 2.0, c, 1.0);
                }
            }
        }
        draw_text(
            canvas,
            tx,
            yy,
            &e.label,
            &TextStyle { scale: LABEL_SCALE, colour: INK, h: HAlign::Left, v: VAlign::Top },
        );
        yy += th + ROW_GAP;
    }
    r
}
