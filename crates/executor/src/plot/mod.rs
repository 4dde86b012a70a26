//! Dependency-light PNG figures (only `png` and `font8x8`): an RGB canvas with anti-aliased
//! lines and markers, an embedded 8×8 bitmap font (2× labels, 3× titles, Greek letters, rotated
//! y labels), axes with 1-2-5 ticks, legends, and the three figures of the engine:
//!
//! - [`response_figure`]: the six panels of the source paper's Fig. 3–6 for one job;
//! - [`bifurcation_figure`]: Poincaré λ against ω_h, coloured by class, up/down overlaid;
//! - [`regime_map_figure`]: the ω_h × backlash grid coloured by class.
//!
//! Every figure takes a plain data struct and returns PNG bytes; the caller writes the file.
//! Colours of classes come from [`class_colour`].

// The drawing toolkit is wider than what the binary calls.
#![allow(dead_code)]

mod axes;
mod canvas;
mod figures;
mod legend;
mod palette;
#[cfg(test)]
mod tests;
mod text;

// Unused until the binary calls the figures.
#[allow(unused_imports)]
pub use figures::{
    bifurcation_figure, regime_map_figure, response_figure, BifurcationFigure, BifurcationJob,
    BifurcationSeries, RegimeCell, RegimeMapFigure, ResponseFigure, BIFURCATION_SIZE,
    REGIME_MAP_SIZE, RESPONSE_SIZE,
};
#[allow(unused_imports)]
pub use palette::class_colour;

/// Why a figure could not be produced.
#[derive(Debug)]
#[non_exhaustive]
pub enum PlotError {
    /// The canvas size is zero or larger than 16384 px.
    InvalidSize {
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
    },
    /// Two arrays that must pair up have different lengths.
    LengthMismatch {
        /// Which array.
        what: &'static str,
        /// Length of the array it pairs with.
        expected: usize,
        /// Its length.
        got: usize,
    },
    /// The PNG encoder failed.
    Encode(png::EncodingError),
}

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlotError::InvalidSize { width, height } => {
                write!(f, "invalid canvas size {width}×{height}")
            }
            PlotError::LengthMismatch { what, expected, got } => {
                write!(f, "length mismatch: {what} has {got} values, expected {expected}")
            }
            PlotError::Encode(e) => write!(f, "PNG encoding failed: {e}"),
        }
    }
}

impl std::error::Error for PlotError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PlotError::Encode(e) => Some(e),
            _ => None,
        }
    }
}

impl From<png::EncodingError> for PlotError {
    fn from(e: png::EncodingError) -> Self {
        PlotError::Encode(e)
    }
}
