//! An RGB raster with alpha blending, clipping, anti-aliased lines and markers, and PNG encoding.

use super::PlotError;

/// An RGB colour, 8 bits per channel.
pub type Rgb = [u8; 3];

/// White.
pub const WHITE: Rgb = [255, 255, 255];
/// Black.
pub const BLACK: Rgb = [0, 0, 0];

/// Mixes `c` with white: `t = 0` gives `c`, `t = 1` gives white.
pub fn lighten(c: Rgb, t: f64) -> Rgb {
    let t = t.clamp(0.0, 1.0);
    c.map(|v| (f64::from(v) + (255.0 - f64::from(v)) * t).round() as u8)
}

/// `floor(v)` as a pixel index, clamped far outside any canvas so later integer maths cannot overflow.
fn px_floor(v: f64) -> i32 {
    v.floor().clamp(-1e7, 1e7) as i32
}

/// `ceil(v)` as a pixel index, clamped like [`px_floor`].
fn px_ceil(v: f64) -> i32 {
    v.ceil().clamp(-1e7, 1e7) as i32
}

/// An axis-aligned pixel rectangle, `x0 <= x < x1`, `y0 <= y < y1` (y grows downwards).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Left edge (inclusive).
    pub x0: i32,
    /// Top edge (inclusive).
    pub y0: i32,
    /// Right edge (exclusive).
    pub x1: i32,
    /// Bottom edge (exclusive).
    pub y1: i32,
}

impl Rect {
    /// A rectangle from its top-left corner and size.
    pub fn new(x: i32, y: i32, w: i32, h: i32) -> Self {
        Rect { x0: x, y0: y, x1: x + w.max(0), y1: y + h.max(0) }
    }
    /// Width in pixels.
    pub fn width(&self) -> i32 {
        self.x1 - self.x0
    }
    /// Height in pixels.
    pub fn height(&self) -> i32 {
        self.y1 - self.y0
    }
    /// The overlap of two rectangles (possibly empty).
    pub fn intersect(&self, o: &Rect) -> Rect {
        Rect {
            x0: self.x0.max(o.x0),
            y0: self.y0.max(o.y0),
            x1: self.x1.min(o.x1),
            y1: self.y1.min(o.y1),
        }
    }
    /// True when the rectangle contains no pixel.
    pub fn is_empty(&self) -> bool {
        self.x1 <= self.x0 || self.y1 <= self.y0
    }
}

/// A white RGB canvas; every drawing operation honours the current clip rectangle.
pub struct Canvas {
    width: i32,
    height: i32,
    pixels: Vec<u8>,
    clip: Rect,
}

impl Canvas {
    /// A white canvas of `width` × `height` pixels.
    pub fn new(width: u32, height: u32) -> Result<Self, PlotError> {
        if width == 0 || height == 0 || width > 16_384 || height > 16_384 {
            return Err(PlotError::InvalidSize { width, height });
        }
        let (w, h) = (width as i32, height as i32);
        Ok(Canvas {
            width: w,
            height: h,
            pixels: vec![255; (width * height * 3) as usize],
            clip: Rect::new(0, 0, w, h),
        })
    }

    /// Canvas width in pixels.
    pub fn width(&self) -> i32 {
        self.width
    }

    /// Canvas height in pixels.
    pub fn height(&self) -> i32 {
        self.height
    }

    /// Restricts drawing to `r` (intersected with the canvas).
    pub fn set_clip(&mut self, r: Rect) {
        self.clip = r.intersect(&Rect::new(0, 0, self.width, self.height));
    }

    /// Removes the clip rectangle.
    pub fn reset_clip(&mut self) {
        self.clip = Rect::new(0, 0, self.width, self.height);
    }

    /// The colour at `(x, y)`, or `None` outside the canvas.
    pub fn pixel(&self, x: i32, y: i32) -> Option<Rgb> {
        if x < 0 || y < 0 || x >= self.width || y >= self.height {
            return None;
        }
        let i = ((y * self.width + x) * 3) as usize;
        Some([self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]])
    }

    /// Blends `c` over pixel `(x, y)` with opacity `a` in [0, 1]; clipped.
    #[inline]
    pub fn blend(&mut self, x: i32, y: i32, c: Rgb, a: f64) {
        let r = &self.clip;
        if x < r.x0 || y < r.y0 || x >= r.x1 || y >= r.y1 || a <= 0.0 {
            return;
        }
        let i = ((y * self.width + x) * 3) as usize;
        if a >= 1.0 {
            self.pixels[i..i + 3].copy_from_slice(&c);
            return;
        }
        for (d, &s) in self.pixels[i..i + 3].iter_mut().zip(&c) {
            let dv = f64::from(*d);
            *d = (dv + (f64::from(s) - dv) * a).round() as u8;
        }
    }

    /// Fills the pixel rectangle `r` with `c` at opacity `a`.
    pub fn fill_rect(&mut self, r: Rect, c: Rgb, a: f64) {
        let r = r.intersect(&self.clip);
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                self.blend(x, y, c, a);
            }
        }
    }

    /// Fills the rectangle between real coordinates, snapping edges to the nearest pixel boundary.
    pub fn fill_rect_f(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: Rgb) {
        let (xa, xb) = (x0.min(x1), x0.max(x1));
        let (ya, yb) = (y0.min(y1), y0.max(y1));
        let r = Rect {
            x0: px_floor(xa + 0.5),
            y0: px_floor(ya + 0.5),
            x1: px_floor(xb + 0.5),
            y1: px_floor(yb + 0.5),
        };
        self.fill_rect(r, c, 1.0);
    }

    /// Draws the outline of `r`, `t` pixels thick, inside `r`.
    pub fn stroke_rect(&mut self, r: Rect, t: i32, c: Rgb) {
        self.fill_rect(Rect { x0: r.x0, y0: r.y0, x1: r.x1, y1: r.y0 + t }, c, 1.0);
        self.fill_rect(Rect { x0: r.x0, y0: r.y1 - t, x1: r.x1, y1: r.y1 }, c, 1.0);
        self.fill_rect(Rect { x0: r.x0, y0: r.y0, x1: r.x0 + t, y1: r.y1 }, c, 1.0);
        self.fill_rect(Rect { x0: r.x1 - t, y0: r.y0, x1: r.x1, y1: r.y1 }, c, 1.0);
    }

    /// Draws an anti-aliased polyline of width `w` pixels through the pixel-space points
    /// (pixel centres at integer + 0.5). Non-finite points break the line. Overlapping segments
    /// are merged by maximum coverage, so dense curves keep a clean edge.
    pub fn polyline(&mut self, pts: &[(f64, f64)], w: f64, c: Rgb, alpha: f64) {
        // The mask covers only the points' bounding box (within the clip).
        let finite = pts.iter().filter(|p| p.0.is_finite() && p.1.is_finite());
        let bb = finite.fold(None, |acc: Option<(f64, f64, f64, f64)>, p| {
            Some(acc.map_or((p.0, p.1, p.0, p.1), |b| {
                (b.0.min(p.0), b.1.min(p.1), b.2.max(p.0), b.3.max(p.1))
            }))
        });
        let Some((xa, ya, xb, yb)) = bb else { return };
        let ext = w + 2.0;
        let clamp = |v: f64| v.clamp(-1e7, 1e7) as i32;
        let area = Rect {
            x0: clamp(xa - ext),
            y0: clamp(ya - ext),
            x1: clamp(xb + ext),
            y1: clamp(yb + ext),
        };
        let mut mask = CoverageMask::new(area.intersect(&self.clip));
        if mask.area.is_empty() {
            return;
        }
        for seg in pts.windows(2) {
            let (p, q) = (seg[0], seg[1]);
            if p.0.is_finite() && p.1.is_finite() && q.0.is_finite() && q.1.is_finite() {
                mask.segment(p, q, w);
            }
        }
        mask.composite(self, c, alpha);
    }

    /// Draws a dashed anti-aliased straight line from `p` to `q` (`dash` on, `gap` off, pixels).
    pub fn dashed_line(
        &mut self,
        p: (f64, f64),
        q: (f64, f64),
        w: f64,
        dash: f64,
        gap: f64,
        c: Rgb,
    ) {
        let (dx, dy) = (q.0 - p.0, q.1 - p.1);
        let len = (dx * dx + dy * dy).sqrt();
        if !len.is_finite() || len <= 0.0 || dash <= 0.0 {
            return;
        }
        let (ux, uy) = (dx / len, dy / len);
        let mut mask = CoverageMask::new(self.clip);
        if mask.area.is_empty() {
            return;
        }
        let mut s = 0.0;
        while s < len {
            let e = (s + dash).min(len);
            mask.segment((p.0 + ux * s, p.1 + uy * s), (p.0 + ux * e, p.1 + uy * e), w);
            s = e + gap.max(0.0);
        }
        mask.composite(self, c, 1.0);
    }

    /// A filled anti-aliased disc of radius `r` centred at the pixel-space point `(cx, cy)`.
    pub fn disc(&mut self, cx: f64, cy: f64, r: f64, c: Rgb, alpha: f64) {
        if !cx.is_finite() || !cy.is_finite() {
            return;
        }
        let ext = r + 1.0;
        let (xa, xb) = (px_floor(cx - ext), px_ceil(cx + ext));
        let (ya, yb) = (px_floor(cy - ext), px_ceil(cy + ext));
        for y in ya..=yb {
            for x in xa..=xb {
                let (px, py) = (f64::from(x) + 0.5 - cx, f64::from(y) + 0.5 - cy);
                let cov = (r + 0.5 - (px * px + py * py).sqrt()).clamp(0.0, 1.0);
                if cov > 0.0 {
                    self.blend(x, y, c, cov * alpha);
                }
            }
        }
    }

    /// Blends a precomputed disc stamp centred on pixel `(x, y)` (fast path for many small dots).
    #[inline]
    pub fn stamp(&mut self, x: i32, y: i32, st: &Stamp, c: Rgb) {
        let n = 2 * st.half + 1;
        for (k, &a) in st.cov.iter().enumerate() {
            let (dx, dy) = ((k as i32 % n) - st.half, (k as i32 / n) - st.half);
            self.blend(x + dx, y + dy, c, a);
        }
    }

    /// An anti-aliased ring (hollow circle) of radius `r` and line width `w`.
    pub fn ring(&mut self, cx: f64, cy: f64, r: f64, w: f64, c: Rgb, alpha: f64) {
        if !cx.is_finite() || !cy.is_finite() {
            return;
        }
        let ext = r + w + 1.0;
        let (xa, xb) = (px_floor(cx - ext), px_ceil(cx + ext));
        let (ya, yb) = (px_floor(cy - ext), px_ceil(cy + ext));
        for y in ya..=yb {
            for x in xa..=xb {
                let (px, py) = (f64::from(x) + 0.5 - cx, f64::from(y) + 0.5 - cy);
                let d = ((px * px + py * py).sqrt() - r).abs();
                let cov = (w * 0.5 + 0.5 - d).clamp(0.0, 1.0);
                if cov > 0.0 {
                    self.blend(x, y, c, cov * alpha);
                }
            }
        }
    }

    /// A filled axis-aligned square of half side `h` centred at `(cx, cy)`, edges anti-aliased.
    pub fn square(&mut self, cx: f64, cy: f64, h: f64, c: Rgb, alpha: f64) {
        if !cx.is_finite() || !cy.is_finite() {
            return;
        }
        let (xa, xb) = (px_floor(cx - h - 1.0), px_ceil(cx + h + 1.0));
        let (ya, yb) = (px_floor(cy - h - 1.0), px_ceil(cy + h + 1.0));
        for y in ya..=yb {
            let cy_ = (h + 0.5 - (f64::from(y) + 0.5 - cy).abs()).clamp(0.0, 1.0);
            for x in xa..=xb {
                let cx_ = (h + 0.5 - (f64::from(x) + 0.5 - cx).abs()).clamp(0.0, 1.0);
                if cx_ * cy_ > 0.0 {
                    self.blend(x, y, c, cx_ * cy_ * alpha);
                }
            }
        }
    }

    /// Encodes the canvas as an 8-bit RGB PNG.
    pub fn encode_png(&self) -> Result<Vec<u8>, PlotError> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_compression(png::Compression::Fast);
            let mut writer = enc.write_header()?;
            writer.write_image_data(&self.pixels)?;
            writer.finish()?;
        }
        Ok(out)
    }
}

/// Coverage of a disc of radius `r` centred on a pixel centre, for [`Canvas::stamp`].
pub struct Stamp {
    half: i32,
    cov: Vec<f64>,
}

impl Stamp {
    /// The stamp of an anti-aliased disc of radius `r` (as drawn by [`Canvas::disc`]).
    pub fn disc(r: f64) -> Stamp {
        let half = (r + 0.5).ceil().max(0.0) as i32;
        let n = 2 * half + 1;
        let cov = (0..n * n)
            .map(|k| {
                let (dx, dy) = (f64::from(k % n - half), f64::from(k / n - half));
                (r + 0.5 - (dx * dx + dy * dy).sqrt()).clamp(0.0, 1.0)
            })
            .collect();
        Stamp { half, cov }
    }
}

/// Per-pixel coverage in [0, 1] over a rectangle, combined by maximum, composited once.
struct CoverageMask {
    area: Rect,
    cov: Vec<f32>,
    /// Bounding box of touched pixels (relative to the canvas), to composite only what was drawn.
    touched: Option<Rect>,
}

impl CoverageMask {
    fn new(area: Rect) -> Self {
        let n = (area.width().max(0) as usize) * (area.height().max(0) as usize);
        CoverageMask { area, cov: vec![0.0; n], touched: None }
    }

    /// Adds a capsule (segment with round caps) of width `w` from `p` to `q`.
    fn segment(&mut self, p: (f64, f64), q: (f64, f64), w: f64) {
        let hw = w * 0.5;
        let ext = hw + 1.0;
        let bb = Rect {
            x0: px_floor(p.0.min(q.0) - ext),
            y0: px_floor(p.1.min(q.1) - ext),
            x1: px_ceil(p.0.max(q.0) + ext) + 1,
            y1: px_ceil(p.1.max(q.1) + ext) + 1,
        }
        .intersect(&self.area);
        if bb.is_empty() {
            return;
        }
        self.touched = Some(match self.touched {
            None => bb,
            Some(t) => Rect {
                x0: t.x0.min(bb.x0),
                y0: t.y0.min(bb.y0),
                x1: t.x1.max(bb.x1),
                y1: t.y1.max(bb.y1),
            },
        });
        let (dx, dy) = (q.0 - p.0, q.1 - p.1);
        let ll = dx * dx + dy * dy;
        let stride = self.area.width() as usize;
        for y in bb.y0..bb.y1 {
            let py = f64::from(y) + 0.5;
            let row = (y - self.area.y0) as usize * stride;
            for x in bb.x0..bb.x1 {
                let px = f64::from(x) + 0.5;
                let t = if ll > 0.0 {
                    (((px - p.0) * dx + (py - p.1) * dy) / ll).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (ex, ey) = (px - (p.0 + t * dx), py - (p.1 + t * dy));
                let d = (ex * ex + ey * ey).sqrt();
                // Thin lines keep their full-width look by widening the coverage ramp to 1 px.
                let cov = (hw + 0.5 - d).clamp(0.0, 1.0).min(if w < 1.0 { w } else { 1.0 }) as f32;
                let i = row + (x - self.area.x0) as usize;
                if cov > self.cov[i] {
                    self.cov[i] = cov;
                }
            }
        }
    }

    fn composite(&self, canvas: &mut Canvas, c: Rgb, alpha: f64) {
        let Some(t) = self.touched else { return };
        let stride = self.area.width() as usize;
        for y in t.y0..t.y1 {
            let row = (y - self.area.y0) as usize * stride;
            for x in t.x0..t.x1 {
                let cov = self.cov[row + (x - self.area.x0) as usize];
                if cov > 0.0 {
                    canvas.blend(x, y, c, f64::from(cov) * alpha);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_limits_drawing() {
        let mut c = Canvas::new(20, 20).unwrap();
        c.set_clip(Rect::new(5, 5, 5, 5));
        c.fill_rect(Rect::new(0, 0, 20, 20), BLACK, 1.0);
        assert_eq!(c.pixel(4, 4), Some(WHITE));
        assert_eq!(c.pixel(5, 5), Some(BLACK));
        assert_eq!(c.pixel(9, 9), Some(BLACK));
        assert_eq!(c.pixel(10, 10), Some(WHITE));
    }

    #[test]
    fn polyline_covers_its_path_and_not_far_away() {
        let mut c = Canvas::new(40, 40).unwrap();
        c.polyline(&[(2.0, 20.5), (38.0, 20.5)], 2.0, BLACK, 1.0);
        assert_eq!(c.pixel(20, 20), Some(BLACK));
        assert_eq!(c.pixel(20, 10), Some(WHITE));
    }

    #[test]
    fn disc_centre_has_full_colour() {
        let mut c = Canvas::new(10, 10).unwrap();
        c.disc(5.0, 5.0, 2.0, [10, 20, 30], 1.0);
        assert_eq!(c.pixel(4, 4), Some([10, 20, 30]));
        assert_eq!(c.pixel(0, 0), Some(WHITE));
    }

    #[test]
    fn stamp_matches_disc_at_pixel_centres() {
        let mut a = Canvas::new(12, 12).unwrap();
        let mut b = Canvas::new(12, 12).unwrap();
        a.disc(6.5, 6.5, 2.8, [200, 10, 10], 1.0);
        b.stamp(6, 6, &Stamp::disc(2.8), [200, 10, 10]);
        assert_eq!(a.pixels, b.pixels);
    }

    #[test]
    fn zero_size_is_an_error() {
        assert!(Canvas::new(0, 10).is_err());
    }
}
