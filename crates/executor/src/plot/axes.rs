//! Axes: "nice" 1-2-5 tick values, compact tick labels, a data→pixel map, frame, ticks and labels.

use super::canvas::{Canvas, Rect, Rgb};
use super::text::{
    draw_text, draw_text_vertical, text_height, text_width, HAlign, TextStyle, VAlign,
};

/// Frame, tick and label colour.
pub const INK: Rgb = [34, 34, 34];
/// Grid line colour.
const GRID: Rgb = [232, 232, 232];
/// Outward tick length, pixels.
const TICK_LEN: i32 = 6;
/// Scale of tick labels, axis labels and panel titles.
pub const LABEL_SCALE: i32 = 2;

/// The step of "nice" ticks (1, 2 or 5 × 10^k) for about `target` intervals over `span`.
pub fn nice_step(span: f64, target: usize) -> f64 {
    let span = if span.is_finite() && span > 0.0 { span } else { 1.0 };
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * mag >= raw * (1.0 - 1e-9) {
            return m * mag;
        }
    }
    10.0 * mag
}

/// Tick values: the multiples of `step` inside `[lo, hi]` (tolerant to rounding at the ends).
pub fn ticks_with_step(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite() && step.is_finite() && step > 0.0) || hi < lo {
        return Vec::new();
    }
    let k0 = (lo / step - 1e-9).ceil() as i64;
    let k1 = (hi / step + 1e-9).floor() as i64;
    if k1 - k0 > 1000 {
        return Vec::new();
    }
    (k0..=k1).map(|k| if k == 0 { 0.0 } else { k as f64 * step }).collect()
}

/// About `target` nice ticks inside `[lo, hi]` and their step.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, f64) {
    let step = nice_step(hi - lo, target);
    (ticks_with_step(lo, hi, step), step)
}

/// Replaces ASCII hyphen-minus by the typographic minus sign U+2212.
fn typographic_minus(s: String) -> String {
    if s.contains('-') {
        s.replace('-', "\u{2212}")
    } else {
        s
    }
}

/// Decimals needed to show multiples of `step` exactly (step = 1, 2 or 5 × 10^k).
fn decimals_for(step: f64) -> usize {
    (-step.log10() - 1e-9).ceil().max(0.0) as usize
}

/// Compact labels for ticks spaced by `step`: fixed point with just enough decimals
/// ("0", "0.5", "−1.25"), or mantissa-exponent ("2e−5", "1.5e6") for very small or large values.
pub fn format_ticks(values: &[f64], step: f64) -> Vec<String> {
    let max_abs = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let scientific = max_abs >= 1e5 || (max_abs < 1e-3 && max_abs > 0.0);
    values
        .iter()
        .map(|&v| {
            if v.abs() < step * 1e-6 {
                return "0".to_string();
            }
            if scientific {
                let e = (v.abs().log10() + 1e-9).floor() as i32;
                let m = v / 10f64.powi(e);
                let d = decimals_for(step / 10f64.powi(e)).min(3);
                let ms = format!("{m:.d$}");
                let ms = if ms.contains('.') {
                    ms.trim_end_matches('0').trim_end_matches('.').to_string()
                } else {
                    ms
                };
                typographic_minus(format!("{ms}e{e}"))
            } else {
                let d = decimals_for(step).min(10);
                typographic_minus(format!("{v:.d$}"))
            }
        })
        .collect()
}

/// `v` with `sig` significant digits, compact, with a typographic minus ("−0.0173", "2.89").
pub fn format_sig(v: f64, sig: usize) -> String {
    if !v.is_finite() {
        return if v.is_nan() {
            "NaN".into()
        } else if v > 0.0 {
            "∞".into()
        } else {
            "\u{2212}∞".into()
        };
    }
    if v == 0.0 {
        return "0".into();
    }
    let e = (v.abs().log10() + 1e-9).floor() as i32;
    if !(-4..6).contains(&e) {
        let m = v / 10f64.powi(e);
        let d = sig.saturating_sub(1);
        return typographic_minus(format!("{m:.d$}e{e}"));
    }
    let d = (sig as i32 - 1 - e).max(0) as usize;
    typographic_minus(format!("{v:.d$}"))
}

/// Data limits of finite values, or `None` if there are none.
pub fn data_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values.into_iter().filter(|v| v.is_finite()).fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// `[lo, hi]` widened by `frac` of the span on each side (as matplotlib's default margins);
/// a degenerate range is widened to a visible one.
pub fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    let span = hi - lo;
    // Spans at rounding level (e.g. one repeated Poincaré point) count as a single value.
    if !(span.is_finite() && span > 1e-9 * lo.abs().max(hi.abs())) {
        let d = if lo.abs() > 0.0 && lo.is_finite() { lo.abs() * 0.1 } else { 1.0 };
        let c = if lo.is_finite() { lo } else { 0.0 };
        return (c - d, c + d);
    }
    (lo - span * frac, hi + span * frac)
}

/// What an axes shows: ranges, labels, optional panel title, grid.
#[derive(Debug, Clone)]
pub struct AxesConfig {
    /// Panel title above the frame (markup allowed: `_{..}`, `^{..}`).
    pub title: Option<String>,
    /// Label under the x axis.
    pub x_label: String,
    /// Label left of the y axis (drawn vertically).
    pub y_label: String,
    /// Shown x range.
    pub x_range: (f64, f64),
    /// Shown y range.
    pub y_range: (f64, f64),
    /// Light grid lines at the ticks.
    pub grid: bool,
}

/// A laid-out axes: the plot rectangle, its data ranges and tick values.
#[derive(Debug, Clone)]
pub struct Axes {
    /// The plot area (data is clipped to it); the frame is drawn just outside.
    pub rect: Rect,
    x_range: (f64, f64),
    y_range: (f64, f64),
    x_ticks: Vec<f64>,
    x_labels: Vec<String>,
    y_ticks: Vec<f64>,
    y_labels: Vec<String>,
    cfg: AxesConfig,
}

/// Chooses ticks for a `len`-pixel axis: as many as fit with labels `min_gap` px apart.
fn fit_ticks(range: (f64, f64), len: i32, horizontal: bool) -> (Vec<f64>, Vec<String>) {
    let (lo, hi) = range;
    let mut target =
        ((len as f64) / if horizontal { 90.0 } else { 55.0 }).round().clamp(3.0, 10.0) as usize;
    loop {
        let (ticks, step) = nice_ticks(lo, hi, target);
        let labels = format_ticks(&ticks, step);
        let spacing = len as f64 * step / (hi - lo);
        let need = if horizontal {
            labels.iter().map(|l| text_width(l, LABEL_SCALE)).max().unwrap_or(0) as f64 + 16.0
        } else {
            text_height(LABEL_SCALE) as f64 + 10.0
        };
        if spacing >= need || target <= 2 {
            return (ticks, labels);
        }
        target -= 1;
    }
}

impl Axes {
    /// Lays out an axes filling `cell`: margins are sized to the tick labels and axis labels.
    pub fn layout(cell: Rect, cfg: AxesConfig) -> Axes {
        let th = text_height(LABEL_SCALE);
        let top = if cfg.title.is_some() { th + 30 } else { 12 };
        let bottom = TICK_LEN + 6 + th + 10 + th + 8;
        let right = 24;
        let ph = (cell.height() - top - bottom).max(10);
        let fix = |r: (f64, f64)| {
            if r.1 > r.0 && r.0.is_finite() && r.1.is_finite() {
                r
            } else {
                padded(r.0, r.0, 0.0)
            }
        };
        let x_range = fix(cfg.x_range);
        let y_range = fix(cfg.y_range);
        let (y_ticks, y_labels) = fit_ticks(y_range, ph, false);
        let yw = y_labels.iter().map(|l| text_width(l, LABEL_SCALE)).max().unwrap_or(0);
        let left = 10 + th + 12 + yw + 6 + TICK_LEN;
        let pw = (cell.width() - left - right).max(10);
        let (x_ticks, x_labels) = fit_ticks(x_range, pw, true);
        let rect = Rect::new(cell.x0 + left, cell.y0 + top, pw, ph);
        Axes { rect, x_range, y_range, x_ticks, x_labels, y_ticks, y_labels, cfg }
    }

    /// Pixel x (continuous; pixel centres at integer + 0.5) of data `x`.
    pub fn px(&self, x: f64) -> f64 {
        let (lo, hi) = self.x_range;
        f64::from(self.rect.x0) + (x - lo) / (hi - lo) * f64::from(self.rect.width())
    }

    /// Pixel y of data `y` (y grows downwards on the canvas).
    pub fn py(&self, y: f64) -> f64 {
        let (lo, hi) = self.y_range;
        f64::from(self.rect.y1) - (y - lo) / (hi - lo) * f64::from(self.rect.height())
    }

    /// The shown x range.
    pub fn x_range(&self) -> (f64, f64) {
        self.x_range
    }

    /// The shown y range.
    pub fn y_range(&self) -> (f64, f64) {
        self.y_range
    }

    /// Column of the 1-px tick or grid line at data `x`.
    fn tick_col(&self, x: f64) -> i32 {
        (self.px(x).floor() as i32).clamp(self.rect.x0 - 1, self.rect.x1)
    }

    /// Row of the 1-px tick or grid line at data `y`.
    fn tick_row(&self, y: f64) -> i32 {
        (self.py(y).floor() as i32).clamp(self.rect.y0 - 1, self.rect.y1)
    }

    /// Grid lines (if configured); draw before the data.
    pub fn draw_background(&self, canvas: &mut Canvas) {
        if !self.cfg.grid {
            return;
        }
        let r = self.rect;
        for &t in &self.x_ticks {
            let c = self.tick_col(t);
            canvas.fill_rect(Rect { x0: c, y0: r.y0, x1: c + 1, y1: r.y1 }, GRID, 1.0);
        }
        for &t in &self.y_ticks {
            let rr = self.tick_row(t);
            canvas.fill_rect(Rect { x0: r.x0, y0: rr, x1: r.x1, y1: rr + 1 }, GRID, 1.0);
        }
    }

    /// Restricts drawing to the plot area (call before drawing data).
    pub fn clip(&self, canvas: &mut Canvas) {
        canvas.set_clip(self.rect);
    }

    /// Frame, ticks, tick labels, axis labels and title; draw after the data.
    pub fn draw_frame(&self, canvas: &mut Canvas) {
        canvas.reset_clip();
        let r = self.rect;
        let frame = Rect { x0: r.x0 - 1, y0: r.y0 - 1, x1: r.x1 + 1, y1: r.y1 + 1 };
        canvas.stroke_rect(frame, 1, INK);
        let th = text_height(LABEL_SCALE);
        for (t, l) in self.x_ticks.iter().zip(&self.x_labels) {
            let c = self.tick_col(*t);
            canvas.fill_rect(
                Rect { x0: c, y0: r.y1 + 1, x1: c + 1, y1: r.y1 + 1 + TICK_LEN },
                INK,
                1.0,
            );
            draw_text(
                canvas,
                c + 1,
                r.y1 + 1 + TICK_LEN + 5,
                l,
                &TextStyle { scale: LABEL_SCALE, colour: INK, h: HAlign::Center, v: VAlign::Top },
            );
        }
        let mut yw = 0;
        for (t, l) in self.y_ticks.iter().zip(&self.y_labels) {
            let rr = self.tick_row(*t);
            canvas.fill_rect(
                Rect { x0: r.x0 - 1 - TICK_LEN, y0: rr, x1: r.x0 - 1, y1: rr + 1 },
                INK,
                1.0,
            );
            draw_text(
                canvas,
                r.x0 - 1 - TICK_LEN - 6,
                rr + 1,
                l,
                &TextStyle { scale: LABEL_SCALE, colour: INK, h: HAlign::Right, v: VAlign::Middle },
            );
            yw = yw.max(text_width(l, LABEL_SCALE));
        }
        let xl_y = r.y1 + 1 + TICK_LEN + 5 + th + 10;
        draw_text(
            canvas,
            (r.x0 + r.x1) / 2,
            xl_y,
            &self.cfg.x_label,
            &TextStyle { scale: LABEL_SCALE, colour: INK, h: HAlign::Center, v: VAlign::Top },
        );
        let yl_x = r.x0 - 1 - TICK_LEN - 6 - yw - 12 - th / 2;
        draw_text_vertical(canvas, yl_x, (r.y0 + r.y1) / 2, &self.cfg.y_label, LABEL_SCALE, INK);
        if let Some(title) = &self.cfg.title {
            draw_text(
                canvas,
                (r.x0 + r.x1) / 2,
                r.y0 - 10,
                title,
                &TextStyle {
                    scale: LABEL_SCALE,
                    colour: INK,
                    h: HAlign::Center,
                    v: VAlign::Bottom,
                },
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_ticks(lo: f64, hi: f64, target: usize, expected: &[f64]) {
        let (t, _) = nice_ticks(lo, hi, target);
        assert_eq!(t.len(), expected.len(), "{lo}..{hi}: {t:?}");
        for (a, b) in t.iter().zip(expected) {
            assert!((a - b).abs() < 1e-12, "{lo}..{hi}: {t:?}");
        }
    }

    #[test]
    fn nice_ticks_use_1_2_5_steps() {
        check_ticks(0.0, 1.0, 5, &[0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        check_ticks(0.0, 10.0, 5, &[0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        check_ticks(-3.3, 3.3, 7, &[-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0]);
        check_ticks(0.8, 2.05, 5, &[1.0, 1.5, 2.0]);
        check_ticks(0.0, 4.0, 4, &[0.0, 1.0, 2.0, 3.0, 4.0]);
        check_ticks(-0.021, 0.019, 4, &[-0.02, -0.01, 0.0, 0.01]);
        assert_eq!(nice_step(7.0, 7), 1.0);
        assert_eq!(nice_step(1.4, 7), 0.2);
        assert_eq!(nice_step(3.0, 7), 0.5);
        assert_eq!(nice_step(300.0, 3), 100.0);
    }

    #[test]
    fn ticks_degenerate_inputs_give_nothing_or_something_sane() {
        assert!(ticks_with_step(1.0, 0.0, 0.1).is_empty());
        assert!(ticks_with_step(0.0, 1.0, 0.0).is_empty());
        assert!(ticks_with_step(f64::NAN, 1.0, 0.1).is_empty());
        assert_eq!(nice_step(0.0, 5), 0.2);
    }

    #[test]
    fn tick_labels_are_compact() {
        let f = |v: &[f64], s: f64| format_ticks(v, s);
        assert_eq!(f(&[0.0, 0.5, 1.0, 1.5], 0.5), ["0", "0.5", "1.0", "1.5"]);
        assert_eq!(f(&[-2.0, 0.0, 2.0], 2.0), ["\u{2212}2", "0", "2"]);
        assert_eq!(
            f(&[-0.02, -0.01, 0.0, 0.01], 0.01),
            ["\u{2212}0.02", "\u{2212}0.01", "0", "0.01"]
        );
        assert_eq!(f(&[0.0, 1e-4, 2e-4], 1e-4), ["0", "1e\u{2212}4", "2e\u{2212}4"]);
        assert_eq!(f(&[0.0, 2e5, 4e5], 2e5), ["0", "2e5", "4e5"]);
        assert_eq!(f(&[1.5e-4, 2.0e-4], 5e-5), ["1.5e\u{2212}4", "2e\u{2212}4"]);
        // Fine steps around a large value stay fixed point.
        assert_eq!(f(&[2.9995, 3.0, 3.0005], 5e-4), ["2.9995", "3.0000", "3.0005"]);
        // Values that are zero up to rounding print as "0", never "−0.0".
        assert_eq!(f(&[-1e-17], 0.1), ["0"]);
    }

    #[test]
    fn significant_digit_format() {
        assert_eq!(format_sig(-0.0173, 3), "\u{2212}0.0173");
        assert_eq!(format_sig(2.893, 4), "2.893");
        assert_eq!(format_sig(1.22, 4), "1.220");
        assert_eq!(format_sig(1234.7, 3), "1235");
        assert_eq!(format_sig(0.0, 3), "0");
        assert_eq!(format_sig(3.0e-7, 2), "3.0e-7".replace('-', "\u{2212}"));
    }

    #[test]
    fn padding_and_ranges() {
        assert_eq!(padded(0.0, 10.0, 0.05), (-0.5, 10.5));
        assert_eq!(padded(2.0, 2.0, 0.05), (1.8, 2.2));
        assert_eq!(padded(0.0, 0.0, 0.05), (-1.0, 1.0));
        let (lo, hi) = padded(3.0, 3.0 + 1e-14, 0.05);
        assert!((lo - 2.7).abs() < 1e-9 && (hi - 3.3).abs() < 1e-9);
        assert_eq!(data_range([3.0, f64::NAN, -1.0, 2.0]), Some((-1.0, 3.0)));
        assert_eq!(data_range([f64::NAN]), None);
    }

    #[test]
    fn data_maps_into_the_plot_rectangle() {
        let cfg = AxesConfig {
            title: Some("t".into()),
            x_label: "x".into(),
            y_label: "y".into(),
            x_range: (0.0, 10.0),
            y_range: (-1.0, 1.0),
            grid: true,
        };
        let ax = Axes::layout(Rect::new(0, 0, 600, 400), cfg);
        assert!((ax.px(0.0) - f64::from(ax.rect.x0)).abs() < 1e-9);
        assert!((ax.px(10.0) - f64::from(ax.rect.x1)).abs() < 1e-9);
        assert!((ax.py(-1.0) - f64::from(ax.rect.y1)).abs() < 1e-9);
        assert!(ax.rect.x0 > 40 && ax.rect.y1 < 360 && ax.rect.x1 <= 600);
    }
}
