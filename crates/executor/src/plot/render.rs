//! One figure drawn on either backend: PNG (plotters' bitmap backend into an RGB buffer,
//! encoded with `png`, text from the embedded DejaVu Sans through `ab_glyph`) or SVG.

use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use super::PlotError;

/// DejaVu Sans 2.37 (Debian's fonts-dejavu-core; licence in assets/fonts/DejaVuSans.LICENSE.txt).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The font family every figure names.
pub(super) const FAMILY: &str = "sans-serif";

/// A figure file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Raster image with the embedded font.
    Png,
    /// Vector image (text as text).
    Svg,
}

impl Format {
    /// The file extension.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }
}

/// A figure that can draw itself on any plotters backend.
pub(super) trait Figure {
    /// Draws the whole figure on `root` (already filled white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError>;
}

/// Any backend error as a [`PlotError`].
pub(super) fn de<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}

fn register() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font file is ours and valid; a failure here would be a build defect caught by tests.
        let _ = register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// Renders `fig` at `size` (width, height) px in `format`: the file's bytes.
pub(super) fn render(
    fig: &impl Figure,
    size: (u32, u32),
    format: Format,
) -> Result<Vec<u8>, PlotError> {
    let (w, h) = size;
    if w == 0 || h == 0 || w > 16384 || h > 16384 {
        return Err(PlotError::InvalidSize { width: w, height: h });
    }
    register();
    match format {
        Format::Png => {
            let mut buf = vec![255u8; w as usize * h as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
                root.fill(&WHITE).map_err(de)?;
                fig.draw(&root)?;
                root.present().map_err(de)?;
            }
            let mut out = Vec::new();
            {
                let mut enc = png::Encoder::new(&mut out, w, h);
                enc.set_color(png::ColorType::Rgb);
                enc.set_depth(png::BitDepth::Eight);
                enc.set_compression(png::Compression::Fast);
                let mut writer = enc.write_header()?;
                writer.write_image_data(&buf)?;
            }
            Ok(out)
        }
        Format::Svg => {
            let mut s = String::new();
            {
                let root = SVGBackend::with_string(&mut s, (w, h)).into_drawing_area();
                root.fill(&WHITE).map_err(de)?;
                fig.draw(&root)?;
                root.present().map_err(de)?;
            }
            Ok(s.into_bytes())
        }
    }
}
