//! Figures through the `plotters` crate, as PNG (rendered with the embedded DejaVu Sans, no
//! system fonts) or SVG (text as `<text>` in a sans-serif family, for papers):
//!
//! - [`response_figure`]: the six panels of the source paper's Fig. 3–6 for one job;
//! - [`bifurcation_figure`]: a Poincaré coordinate against the chain axis coloured by class, up
//!   and down overlaid, with the largest Lyapunov exponent in a panel beneath;
//! - [`curve_figure`]: frequency-response curves (`lam_pp`, `lam_std`, `dlf` against the axis);
//! - [`regime_map_figure`]: any two axes' grid coloured by class, or by contact regime.
//!
//! Every figure takes a plain data struct and returns the file's bytes; the caller writes it.
//! Colours of classes come from [`class_colour`], of contact regimes from [`contact_colour`].

pub mod basins;
pub mod branches;
mod figures;
mod palette;
mod render;
pub mod stability;
pub mod table;
#[cfg(test)]
mod tests;

pub use figures::format_sig;
pub use figures::{
    bifurcation_figure, curve_figure, regime_map_figure, response_figure, AxisMark,
    BifurcationFigure, BifurcationJob, BifurcationSeries, CurveFigure, CurvePanel, CurveSeries,
    MapColouring, MapLine, MapMark, RegimeCell, RegimeMapFigure, ResponseFigure, BIFURCATION_SIZE,
    CURVE_SIZE, REGIME_MAP_SIZE, RESPONSE_SIZE,
};
pub use palette::{attractor_count_label, short_type};
pub use render::Format;

/// Why a figure could not be produced.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// The canvas size is zero or larger than 16384 px.
    #[error("invalid figure size {width}×{height} (each side 1 to 16384 px)")]
    InvalidSize {
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
    },
    /// Two arrays that must pair up have different lengths.
    #[error("length mismatch: {what} has {got} values, expected {expected}")]
    LengthMismatch {
        /// Which array.
        what: &'static str,
        /// Length of the array it pairs with.
        expected: usize,
        /// Its length.
        got: usize,
    },
    /// The drawing backend failed.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// The PNG encoder failed.
    #[error("PNG encoding failed: {0}")]
    Encode(#[from] png::EncodingError),
}
