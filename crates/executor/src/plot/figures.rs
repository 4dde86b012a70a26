//! The figures: response (six panels), bifurcation diagram with the Lyapunov panel,
//! frequency-response curves, regime map.

use std::collections::HashSet;
use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::palette::{
    attractor_count_colour, class_colour, contact_colour, legend_attractor_counts, legend_classes,
    legend_contacts, legend_stability, mark_colour, short_type, stability_colour,
};
use super::render::{de, render, Figure, Format, FAMILY};
use super::PlotError;

/// Default size (width, height) in pixels of [`response_figure`].
pub const RESPONSE_SIZE: (u32, u32) = (1800, 1100);
/// Default size (width, height) in pixels of [`bifurcation_figure`].
pub const BIFURCATION_SIZE: (u32, u32) = (1600, 1000);
/// Default size (width, height) in pixels of [`curve_figure`].
pub const CURVE_SIZE: (u32, u32) = (1400, 1000);
/// Default size (width, height) in pixels of [`regime_map_figure`].
pub const REGIME_MAP_SIZE: (u32, u32) = (1500, 900);

/// Text and most lines.
pub(super) const INK: RGBColor = RGBColor(20, 20, 20);
/// Line colour of curves (matplotlib's first colour).
const CURVE: RGBColor = RGBColor(31, 119, 180);
/// The second series of curve figures (the downward sweep).
const CURVE_DOWN: RGBColor = RGBColor(255, 127, 14);
/// Poincaré points in the response figure.
const SECTION_DOT: RGBColor = RGBColor(214, 39, 40);
/// Dead-zone marker lines.
pub(super) const BACKLASH_LINE: RGBColor = RGBColor(110, 110, 110);
/// The "partial" note.
const WARNING: RGBColor = RGBColor(200, 0, 0);
/// Colour of grid points without a cell.
const NO_DATA: [u8; 3] = [225, 225, 225];
/// Width of the legend column of the bifurcation diagram and the regime map.
const LEGEND_WIDTH: u32 = 260;

pub(super) fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// Mixes `c` towards white by `t` in [0, 1].
pub(super) fn lighten(c: [u8; 3], t: f64) -> [u8; 3] {
    c.map(|v| (f64::from(v) + (255.0 - f64::from(v)) * t).round() as u8)
}

/// Font size scaled with the figure height (20 px at 900 px).
pub(super) fn font_px(area_height: u32, base: f64) -> f64 {
    (base * f64::from(area_height) / 900.0).max(9.0)
}

/// Data of the six-panel response figure (the source paper's Fig. 3–6).
#[derive(Debug, Clone, Default)]
pub struct ResponseFigure {
    /// Mesh frequency ω_h (title; the spectrum's frequency unit).
    pub omega: f64,
    /// Half backlash b in λ units: shown in the title and as dashed lines at λ = ±b on panels
    /// (a), (d), (e). `None` for the polynomial model.
    pub backlash: Option<f64>,
    /// Solution class (docs/reference/datasets.md `class`), shown in the title.
    pub class: String,
    /// Largest Lyapunov exponent, shown in the title when given.
    pub lle: Option<f64>,
    /// Sample times τ of the steady-state trajectory.
    pub tau: Vec<f64>,
    /// λ(τ) at the sample times.
    pub lam: Vec<f64>,
    /// dλ/dτ at the sample times.
    pub dlam: Vec<f64>,
    /// d²λ/dτ² at the sample times.
    pub ddlam: Vec<f64>,
    /// Panels (a)–(c) show only the last this-many forcing periods (2π/ω_h each) of the samples;
    /// the phase plane (d) shows all of them. `None`: all samples everywhere.
    pub history_periods: Option<f64>,
    /// λ of the Poincaré section points (τ = nT).
    pub poincare_lam: Vec<f64>,
    /// dλ/dτ of the Poincaré section points.
    pub poincare_dlam: Vec<f64>,
    /// Spectrum frequencies in units of ω_h.
    pub spectrum_freq: Vec<f64>,
    /// Spectrum amplitudes of λ at `spectrum_freq`.
    pub spectrum_amp: Vec<f64>,
    /// Upper end of the spectrum's frequency axis (in units of ω_h); 0 or less means 4.
    pub spectrum_max_freq: f64,
}

/// The Poincaré points of one job of a bifurcation sweep.
#[derive(Debug, Clone, Default)]
pub struct BifurcationJob {
    /// The job's value of the chain axis.
    pub x: f64,
    /// The job's class (docs/reference/datasets.md `class`): the colour of its points.
    pub class: String,
    /// The plotted state of its recorded Poincaré points.
    pub values: Vec<f64>,
    /// Its largest Lyapunov exponent (the panel beneath), when known.
    pub lle: Option<f64>,
}

/// One sweep direction of a bifurcation diagram.
#[derive(Debug, Clone, Default)]
pub struct BifurcationSeries {
    /// Legend label, e.g. "up".
    pub label: String,
    /// The jobs, in any order.
    pub jobs: Vec<BifurcationJob>,
}

/// Data of a bifurcation diagram: a Poincaré coordinate against the chain axis.
#[derive(Debug, Clone, Default)]
pub struct BifurcationFigure {
    /// Title.
    pub title: String,
    /// Label of the chain axis (x), e.g. "ω_h".
    pub x_label: String,
    /// Label of the plotted state (y), e.g. "λ at the Poincaré section".
    pub y_label: String,
    /// A warning written on the figure in red, e.g. "partial: 48 of 200 jobs".
    pub note: Option<String>,
    /// Drawn on top as small solid dots in the class colour.
    pub primary: BifurcationSeries,
    /// Drawn underneath as larger light halos in the class colour (e.g. the downward sweep), so
    /// that where both directions agree a dot sits in a halo and where they differ they separate.
    pub secondary: Option<BifurcationSeries>,
    /// Located bifurcations: a tick at the top of the diagram with a short label (`PD`, `F`, …).
    pub marks: Vec<AxisMark>,
    /// Axis values where several attractors coexist (a multi-start sweep): a small triangle at
    /// the foot of the diagram.
    pub coexisting: Vec<f64>,
}

/// One located point on the x axis of a bifurcation diagram.
#[derive(Debug, Clone, Default)]
pub struct AxisMark {
    /// Axis value.
    pub x: f64,
    /// Short label.
    pub label: String,
}

/// One curve of a [`CurvePanel`].
#[derive(Debug, Clone, Default)]
pub struct CurveSeries {
    /// Legend label, e.g. "up".
    pub label: String,
    /// (x, y) points; drawn in x order, non-finite y breaks nothing (skipped).
    pub points: Vec<(f64, f64)>,
}

/// One panel of a [`CurveFigure`].
#[derive(Debug, Clone, Default)]
pub struct CurvePanel {
    /// The y label, e.g. "lam_pp (peak-to-peak λ)".
    pub y_label: String,
    /// The curves (the first solid blue with dots, the second orange with rings).
    pub series: Vec<CurveSeries>,
}

/// Data of a frequency-response figure: panels stacked over one shared x axis.
#[derive(Debug, Clone, Default)]
pub struct CurveFigure {
    /// Title.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// A warning written on the figure in red.
    pub note: Option<String>,
    /// The panels, top to bottom.
    pub panels: Vec<CurvePanel>,
}

/// One cell of a regime map.
#[derive(Debug, Clone, Default)]
pub struct RegimeCell {
    /// x of the cell.
    pub x: f64,
    /// y of the cell.
    pub y: f64,
    /// The category shown (a `class`, or a `contact` value).
    pub category: String,
}

/// What the categories of a regime map are.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum MapColouring {
    /// `class` values ([`class_colour`]).
    #[default]
    Class,
    /// `contact` values ([`contact_colour`]).
    Contact,
    /// The number of coexisting attractors of a multi-start job ([`attractor_count_colour`]).
    Attractors,
    /// A stability chart's cells: `stable`, `flip`, `fold`, `torus` ([`stability_colour`]).
    Stability,
}

/// Data of a regime map: a two-axis grid coloured by category.
#[derive(Debug, Clone, Default)]
pub struct RegimeMapFigure {
    /// Title.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// A warning written on the figure in red.
    pub note: Option<String>,
    /// Class or contact colours.
    pub colouring: MapColouring,
    /// The cells; the grid is the sorted distinct x and y values, cell edges midway between
    /// neighbours. A later cell at the same grid point replaces an earlier one; grid points
    /// without a cell are drawn light grey ("no data").
    pub cells: Vec<RegimeCell>,
    /// Bifurcation points drawn over the cells, one colour per type ([`mark_colour`]).
    pub marks: Vec<MapMark>,
    /// Two-parameter bifurcation curves drawn over the cells (a figure without cells takes its
    /// ranges from the curves and marks).
    pub lines: Vec<MapLine>,
}

/// A two-parameter bifurcation curve on a regime map: its points joined by a black line, each
/// point a dot of its type's colour.
#[derive(Debug, Clone, PartialEq)]
pub struct MapLine {
    /// The type (`fold`, `period-doubling`, …).
    pub kind: String,
    /// (x, y) points in order.
    pub points: Vec<(f64, f64)>,
}

/// A bifurcation point on a regime map.
#[derive(Debug, Clone, PartialEq)]
pub struct MapMark {
    pub x: f64,
    pub y: f64,
    /// The type (`period-doubling`, `fold`, …).
    pub kind: String,
    /// Located to `locate_tol` (a larger dot), or a grid-bracketed candidate.
    pub located: bool,
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), PlotError> {
    if expected == got {
        Ok(())
    } else {
        Err(PlotError::LengthMismatch { what, expected, got })
    }
}

/// Range of the finite values, `None` when there are none.
fn data_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let mut r: Option<(f64, f64)> = None;
    for v in values.into_iter().filter(|v| v.is_finite() && v.abs() < 1e150) {
        r = Some(match r {
            None => (v, v),
            Some((lo, hi)) => (lo.min(v), hi.max(v)),
        });
    }
    r
}

/// `lo..hi` widened by `frac` of the span on both sides (a unit span around a single value).
fn padded(lo: f64, hi: f64, frac: f64) -> Range<f64> {
    let span = hi - lo;
    if span > 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
        (lo - frac * span)..(hi + frac * span)
    } else {
        let d = if lo != 0.0 { lo.abs() * 0.05 } else { 0.5 };
        (lo - d)..(hi + d)
    }
}

/// Auto range of finite values with `frac` margins; −1..1 when there are none.
pub(super) fn auto_range(values: impl IntoIterator<Item = f64>, frac: f64) -> Range<f64> {
    data_range(values).map_or(-1.0..1.0, |(lo, hi)| padded(lo, hi, frac))
}

/// Short numbers for tick labels and titles: up to `sig` significant digits.
pub fn format_sig(v: f64, sig: usize) -> String {
    if !v.is_finite() {
        return "n/a".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return format!("{:.*e}", sig.saturating_sub(1), v);
    }
    let decimals = (sig as i32 - 1 - mag).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

pub(super) fn tick(v: &f64) -> String {
    // Ticks are round numbers: one within rounding of zero is zero.
    format_sig(if v.abs() < 1e-12 { 0.0 } else { *v }, 4)
}

/// Tick labels for an axis over `range`: [`tick`]'s 4 significant digits, or as many more as it
/// takes for labels about a tenth of the span apart to read differently (an axis over
/// 1.00547–1.00585 reads 1.0055, 1.0056, …, not 1.006 eight times).
pub(super) fn ticks_for(range: &Range<f64>) -> impl Fn(&f64) -> String {
    let step = (range.end - range.start).abs() / 10.0;
    move |v: &f64| {
        if !(step > 0.0 && step.is_finite()) || v.abs() < 1e-12 || v.abs() < step * 1e-6 {
            return tick(v);
        }
        let sig = v.abs().log10().floor() - step.log10().floor() + 1.0;
        format_sig(*v, (sig.max(4.0) as usize).min(15))
    }
}

/// The figure's title band; returns the area beneath it.
pub(super) fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    note: Option<&str>,
) -> Result<DrawingArea<DB, Shift>, PlotError> {
    let (w, h) = root.dim_in_pixel();
    let fs = font_px(h.min(1100), 26.0);
    let band = (fs * 2.2) as u32;
    let (top, rest) = root.split_vertically(band);
    top.draw(&Text::new(
        title.to_string(),
        (w as i32 / 2, band as i32 / 2),
        (FAMILY, fs).into_font().color(&INK).pos(Pos::new(HPos::Center, VPos::Center)),
    ))
    .map_err(de)?;
    if let Some(note) = note {
        top.draw(&Text::new(
            note.to_string(),
            (12, band as i32 / 2),
            (FAMILY, fs * 0.8).into_font().color(&WARNING).pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(de)?;
    }
    Ok(rest)
}

/// "no data" in the middle of a plotting area.
pub(super) fn no_data<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fs: f64,
) -> Result<(), PlotError> {
    let (w, h) = area.dim_in_pixel();
    area.draw(&Text::new(
        "no data",
        (w as i32 / 2, h as i32 / 2),
        (FAMILY, fs)
            .into_font()
            .color(&RGBColor(150, 150, 150))
            .pos(Pos::new(HPos::Center, VPos::Center)),
    ))
    .map_err(de)
}

/// A legend row.
enum Swatch {
    /// A bold heading without a swatch.
    Heading,
    /// A filled dot of the colour and radius.
    Dot([u8; 3], i32),
    /// A light ring (halo) of the colour and radius.
    Halo([u8; 3], i32),
    /// A filled square.
    Patch([u8; 3]),
    /// A filled dot of the colour and radius with an ink edge (a bifurcation mark).
    Ring([u8; 3], i32),
}

/// Draws legend rows from the top-left of `area`.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(Swatch, String)],
    fs: f64,
) -> Result<(), PlotError> {
    let row = (fs * 1.5) as i32;
    let x = 10;
    let mut y = (fs * 1.2) as i32;
    let font = (FAMILY, fs).into_font().color(&INK).pos(Pos::new(HPos::Left, VPos::Center));
    let s = (fs * 0.45) as i32;
    for (sw, label) in entries {
        let tx = match sw {
            Swatch::Heading => {
                if y > (fs * 1.2) as i32 {
                    y += row / 3;
                }
                x
            }
            Swatch::Dot(c, r) => {
                area.draw(&Circle::new((x + s, y), *r, rgb(*c).filled())).map_err(de)?;
                x + 2 * s + 12
            }
            Swatch::Halo(c, r) => {
                area.draw(&Circle::new((x + s, y), *r, rgb(lighten(*c, HALO_LIGHTEN)).filled()))
                    .map_err(de)?;
                x + 2 * s + 12
            }
            Swatch::Ring(c, r) => {
                area.draw(&Circle::new((x + s, y), *r, rgb(*c).filled())).map_err(de)?;
                area.draw(&Circle::new((x + s, y), *r, INK.stroke_width(1))).map_err(de)?;
                x + 2 * s + 12
            }
            Swatch::Patch(c) => {
                area.draw(&Rectangle::new([(x, y - s), (x + 2 * s, y + s)], rgb(*c).filled()))
                    .map_err(de)?;
                area.draw(&Rectangle::new([(x, y - s), (x + 2 * s, y + s)], INK.stroke_width(1)))
                    .map_err(de)?;
                x + 2 * s + 12
            }
        };
        area.draw(&Text::new(label.clone(), (tx, y), font.clone())).map_err(de)?;
        y += row;
    }
    Ok(())
}

/// The six-panel response figure in `format` at `size` (default [`RESPONSE_SIZE`]).
///
/// Panels: (a) λ(τ), (b) dλ/dτ, (c) d²λ/dτ² over the last `history_periods` forcing periods,
/// (d) phase plane λ–dλ/dτ, (e) Poincaré map (dots over the faint orbit), (f) amplitude spectrum
/// of λ against f/ω_h (stems, or a line for dense spectra).
pub fn response_figure(
    fig: &ResponseFigure,
    format: Format,
    size: (u32, u32),
) -> Result<Vec<u8>, PlotError> {
    let n = fig.tau.len();
    check_len("lam (vs tau)", n, fig.lam.len())?;
    check_len("dlam (vs tau)", n, fig.dlam.len())?;
    check_len("ddlam (vs tau)", n, fig.ddlam.len())?;
    check_len("poincare_dlam (vs poincare_lam)", fig.poincare_lam.len(), fig.poincare_dlam.len())?;
    check_len("spectrum_amp (vs spectrum_freq)", fig.spectrum_freq.len(), fig.spectrum_amp.len())?;
    render(fig, size, format)
}

/// Finite pairs only.
fn finite_pairs<'a>(xs: &'a [f64], ys: &'a [f64]) -> impl Iterator<Item = (f64, f64)> + 'a {
    xs.iter()
        .zip(ys)
        .map(|(&x, &y)| (x, y))
        .filter(|(x, y)| x.is_finite() && y.is_finite() && x.abs() < 1e150 && y.abs() < 1e150)
}

/// A chart with the common mesh style in a panel.
macro_rules! chart {
    ($area:expr, $caption:expr, $fs:expr, $x:expr, $y:expr, $xl:expr, $yl:expr) => {{
        let mut b = ChartBuilder::on($area);
        b.margin(($fs * 0.6) as u32)
            .x_label_area_size(($fs * 2.6) as u32)
            .y_label_area_size(($fs * 4.4) as u32);
        if let Some(c) = $caption {
            b.caption(c, (FAMILY, $fs * 1.05).into_font().color(&INK));
        }
        let (xr, yr) = ($x, $y);
        let (xt, yt) = (ticks_for(&xr), ticks_for(&yr));
        let mut chart = b.build_cartesian_2d(xr, yr).map_err(de)?;
        chart
            .configure_mesh()
            .x_desc($xl)
            .y_desc($yl)
            .x_labels(7)
            .y_labels(6)
            .x_label_formatter(&xt)
            .y_label_formatter(&yt)
            .label_style((FAMILY, $fs * 0.85).into_font().color(&INK))
            .axis_desc_style((FAMILY, $fs).into_font().color(&INK))
            .bold_line_style(RGBColor(225, 225, 225))
            .light_line_style(RGBColor(244, 244, 244))
            .axis_style(INK.stroke_width(1))
            .draw()
            .map_err(de)?;
        chart
    }};
}
pub(super) use chart;

impl Figure for ResponseFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let fig = self;
        let mut title = format!("ω_h = {:.3}", fig.omega);
        if let Some(b) = fig.backlash {
            title += &format!(", b = {b:.3}");
        }
        title += &format!(" — {}", fig.class);
        if let Some(l) = fig.lle {
            title += &format!(" (lle = {})", format_sig(l, 3));
        }
        let body = titled(root, &title, None)?;
        let (_, h) = root.dim_in_pixel();
        let fs = font_px(h, 17.0);
        // Samples shown in the time histories: the last `history_periods` forcing periods.
        let start = match (fig.history_periods, fig.tau.last()) {
            (Some(p), Some(&t_end)) if fig.omega > 0.0 && p > 0.0 => {
                let t0 = t_end - p * 2.0 * std::f64::consts::PI / fig.omega;
                fig.tau.iter().position(|&t| t >= t0).unwrap_or(0)
            }
            _ => 0,
        };
        let tau = &fig.tau[start..];
        let panels = body.split_evenly((2, 3));
        let tau_range =
            data_range(tau.iter().copied()).map_or(0.0..1.0, |(a, b)| padded(a, b, 0.0));
        let b = fig.backlash.filter(|b| b.is_finite());
        // The lines λ = ±b that fall inside a panel's λ range (one outside would be drawn on
        // the panel's edge, where it reads as a line at the edge's value).
        let within = |b: Option<f64>, r: &Range<f64>| -> Vec<f64> {
            b.map(|b| [-b, b]).into_iter().flatten().filter(|v| r.contains(v)).collect()
        };
        let dash = |a: (f64, f64), c: (f64, f64)| {
            DashedLineSeries::new(vec![a, c], 8, 5, BACKLASH_LINE.stroke_width(2))
        };

        let histories: [(&str, &str, &[f64]); 3] = [
            ("(a) displacement λ(τ)", "λ", &fig.lam[start..]),
            ("(b) velocity dλ/dτ", "dλ/dτ", &fig.dlam[start..]),
            ("(c) acceleration d²λ/dτ²", "d²λ/dτ²", &fig.ddlam[start..]),
        ];
        for (i, (ptitle, ylabel, ys)) in histories.iter().enumerate() {
            let yr = auto_range(ys.iter().copied(), 0.06);
            let mut chart =
                chart!(&panels[i], Some(*ptitle), fs, tau_range.clone(), yr.clone(), "τ", *ylabel);
            if i == 0 {
                for v in within(b, &yr) {
                    chart
                        .draw_series(dash((tau_range.start, v), (tau_range.end, v)))
                        .map_err(de)?;
                }
            }
            chart
                .draw_series(LineSeries::new(finite_pairs(tau, ys), CURVE.stroke_width(2)))
                .map_err(de)?;
            if tau.is_empty() {
                no_data(&chart.plotting_area().strip_coord_spec(), fs)?;
            }
        }

        // (d) phase plane.
        let xr = auto_range(fig.lam.iter().copied(), 0.06);
        let yr = auto_range(fig.dlam.iter().copied(), 0.06);
        let mut chart =
            chart!(&panels[3], Some("(d) phase plane"), fs, xr.clone(), yr.clone(), "λ", "dλ/dτ");
        for v in within(b, &xr) {
            chart.draw_series(dash((v, yr.start), (v, yr.end))).map_err(de)?;
        }
        chart
            .draw_series(LineSeries::new(finite_pairs(&fig.lam, &fig.dlam), CURVE.stroke_width(1)))
            .map_err(de)?;
        if fig.lam.is_empty() {
            no_data(&chart.plotting_area().strip_coord_spec(), fs)?;
        }

        // (e) Poincaré map over the faint orbit. Each side spans at least a twentieth of the
        // orbit's own extent: a settled period-n orbit's points, a drift of 1e-4 apart, show as n
        // dots, not as a cloud across a panel whose 4-digit ticks all read the same.
        let at_least = |r: Range<f64>, orbit: &[f64]| -> Range<f64> {
            let min_span = data_range(orbit.iter().copied()).map_or(0.0, |(lo, hi)| hi - lo) / 20.0;
            let (mid, span) = (0.5 * (r.start + r.end), r.end - r.start);
            if span < min_span {
                (mid - 0.5 * min_span)..(mid + 0.5 * min_span)
            } else {
                r
            }
        };
        let xr = at_least(auto_range(fig.poincare_lam.iter().copied(), 0.08), &fig.lam);
        let yr = at_least(auto_range(fig.poincare_dlam.iter().copied(), 0.08), &fig.dlam);
        let mut chart =
            chart!(&panels[4], Some("(e) Poincaré map"), fs, xr.clone(), yr.clone(), "λ", "dλ/dτ");
        for v in within(b, &xr) {
            chart.draw_series(dash((v, yr.start), (v, yr.end))).map_err(de)?;
        }
        let inside = |(x, y): &(f64, f64)| xr.contains(x) && yr.contains(y);
        chart
            .draw_series(LineSeries::new(
                finite_pairs(&fig.lam, &fig.dlam).filter(inside),
                RGBColor(200, 200, 200).stroke_width(1),
            ))
            .map_err(de)?;
        let r = if fig.poincare_lam.len() > 2000 { 2 } else { 4 };
        let mut seen = HashSet::new();
        chart
            .draw_series(
                finite_pairs(&fig.poincare_lam, &fig.poincare_dlam)
                    .filter(|p| seen.insert(chart_key(p, &xr, &yr)))
                    .map(|p| Circle::new(p, r, SECTION_DOT.filled())),
            )
            .map_err(de)?;
        if fig.poincare_lam.is_empty() {
            no_data(&chart.plotting_area().strip_coord_spec(), fs)?;
        }

        // (f) amplitude spectrum.
        let fmax = if fig.spectrum_max_freq > 0.0 { fig.spectrum_max_freq } else { 4.0 };
        let shown: Vec<(f64, f64)> = finite_pairs(&fig.spectrum_freq, &fig.spectrum_amp)
            .filter(|(f, _)| *f >= 0.0 && *f <= fmax)
            .collect();
        let amax = shown.iter().fold(0.0f64, |m, p| m.max(p.1.abs()));
        let yr = 0.0..if amax > 0.0 { amax * 1.08 } else { 1.0 };
        let mut chart = chart!(
            &panels[5],
            Some("(f) amplitude spectrum of λ"),
            fs,
            0.0..fmax,
            yr,
            "f / ω_h",
            "amplitude"
        );
        if shown.len() > 400 {
            chart
                .draw_series(LineSeries::new(shown.iter().copied(), CURVE.stroke_width(2)))
                .map_err(de)?;
        } else {
            for &(f, a) in &shown {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(f, 0.0), (f, a)],
                        CURVE.stroke_width(2),
                    )))
                    .map_err(de)?;
            }
            chart
                .draw_series(shown.iter().map(|&p| Circle::new(p, 4, CURVE.filled())))
                .map_err(de)?;
        }
        if shown.is_empty() {
            no_data(&chart.plotting_area().strip_coord_spec(), fs)?;
        }
        Ok(())
    }
}

/// A pixel-sized bucket of a data point (drawing one marker per bucket keeps SVGs small).
fn chart_key(p: &(f64, f64), xr: &Range<f64>, yr: &Range<f64>) -> (i32, i32) {
    let q = |v: f64, r: &Range<f64>| ((v - r.start) / (r.end - r.start) * 2000.0).round() as i32;
    (q(p.0, xr), q(p.1, yr))
}

/// Radius of the primary series' dots and of the secondary series' halos (px at 1000 px height).
const DOT_RADIUS: f64 = 1.3;
const HALO_RADIUS: f64 = 3.2;
/// How much the halos are lightened towards white.
pub(super) const HALO_LIGHTEN: f64 = 0.55;

/// The bifurcation diagram in `format` at `size` (default [`BIFURCATION_SIZE`]): the Poincaré
/// coordinate against the chain axis, coloured by class ([`class_colour`]), the largest Lyapunov
/// exponent in a panel beneath; the legend lists the classes present and, with a secondary
/// series, which marker is which direction.
pub fn bifurcation_figure(
    fig: &BifurcationFigure,
    format: Format,
    size: (u32, u32),
) -> Result<Vec<u8>, PlotError> {
    render(fig, size, format)
}

impl BifurcationFigure {
    fn series(&self) -> Vec<&BifurcationSeries> {
        std::iter::once(&self.primary).chain(self.secondary.as_ref()).collect()
    }
}

impl Figure for BifurcationFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let (w, h) = root.dim_in_pixel();
        let body = titled(root, &self.title, self.note.as_deref())?;
        let fs = font_px(h.min(1200), 19.0);
        let scale = f64::from(h) / 1000.0;
        let series = self.series();
        let jobs = || series.iter().flat_map(|s| s.jobs.iter());
        let xr = auto_range(jobs().map(|j| j.x), 0.02);
        let yr = auto_range(jobs().flat_map(|j| j.values.iter().copied()), 0.05);
        let lr = auto_range(jobs().filter_map(|j| j.lle).chain([0.0]), 0.08);

        let mut entries = vec![(Swatch::Heading, "class".to_string())];
        let dot = (4.0 * scale).max(2.0) as i32;
        for (label, c) in legend_classes(jobs().map(|j| j.class.as_str())) {
            entries.push((Swatch::Dot(c, dot + 1), label));
        }
        if !self.coexisting.is_empty() {
            entries.push((Swatch::Dot([20, 20, 20], dot / 2 + 1), "▲ several attractors".into()));
        }
        if let Some(sec) = &self.secondary {
            entries.push((Swatch::Heading, "sweep direction".into()));
            entries.push((
                Swatch::Dot([20, 20, 20], dot / 2 + 1),
                format!("{} (dots)", self.primary.label),
            ));
            entries.push((Swatch::Halo([20, 20, 20], dot + 2), format!("{} (halos)", sec.label)));
        }
        let legend_w = (f64::from(LEGEND_WIDTH) * fs / 19.0) as u32;
        let (plots, legend) = body.split_horizontally(w.saturating_sub(legend_w));
        let (_, ph) = plots.dim_in_pixel();
        let (top, bottom) = plots.split_vertically((f64::from(ph) * 0.7) as u32);

        let mut chart =
            chart!(&top, None::<&str>, fs, xr.clone(), yr.clone(), "", self.y_label.as_str());
        let halo = ((HALO_RADIUS * scale).round() as i32).max(2);
        let dotr = ((DOT_RADIUS * scale).round() as i32).max(1);
        let draw = |chart: &mut ChartContext<'_, DB, _>,
                    s: &BifurcationSeries,
                    r: i32,
                    light: f64|
         -> Result<(), PlotError> {
            let mut seen = HashSet::new();
            chart
                .draw_series(s.jobs.iter().flat_map(|j| {
                    let c = rgb(lighten(class_colour(&j.class), light));
                    j.values
                        .iter()
                        .map(move |&v| (j.x, v, c))
                        .filter(|(x, v, _)| x.is_finite() && v.is_finite())
                        .filter(|(x, v, c)| {
                            seen.insert((chart_key(&(*x, *v), &xr, &yr), c.0, c.1, c.2))
                        })
                        .map(move |(x, v, c)| Circle::new((x, v), r, c.filled()))
                        .collect::<Vec<_>>()
                }))
                .map_err(de)?;
            Ok(())
        };
        if let Some(sec) = &self.secondary {
            draw(&mut chart, sec, halo, HALO_LIGHTEN)?;
        }
        draw(&mut chart, &self.primary, dotr, 0.0)?;
        // Where several attractors coexist: a triangle on the bottom edge.
        let tri = ((5.0 * scale).round() as i32).max(3);
        chart
            .draw_series(
                self.coexisting
                    .iter()
                    .filter(|x| x.is_finite())
                    .map(|&x| TriangleMarker::new((x, yr.start), tri, INK.filled())),
            )
            .map_err(de)?;
        // Located bifurcations: a dark tick down from the top edge, the label beneath it
        // (labels of points closer than a label's width alternate between two rows).
        let tick = (yr.end - yr.start) * 0.04;
        let mut last_x = f64::NEG_INFINITY;
        let mut row = 0;
        let min_gap = (xr.end - xr.start) * 0.018;
        for m in self.marks.iter().filter(|m| m.x.is_finite()) {
            row = if m.x - last_x < min_gap { (row + 1) % 2 } else { 0 };
            last_x = m.x;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(m.x, yr.end), (m.x, yr.end - tick)],
                    INK.stroke_width(((1.5 * scale).round() as u32).max(1)),
                )))
                .map_err(de)?;
            let y = yr.end - tick * (1.2 + 1.1 * f64::from(row));
            let style =
                (FAMILY, fs * 0.6).into_font().color(&INK).pos(Pos::new(HPos::Center, VPos::Top));
            chart
                .draw_series(std::iter::once(Text::new(m.label.clone(), (m.x, y), style)))
                .map_err(de)?;
        }
        if jobs().all(|j| j.values.is_empty()) {
            no_data(&chart.plotting_area().strip_coord_spec(), fs)?;
        }

        let mut chart =
            chart!(&bottom, None::<&str>, fs, xr.clone(), lr, self.x_label.as_str(), "lle");
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(xr.start, 0.0), (xr.end, 0.0)],
                BACKLASH_LINE.stroke_width(1),
            )))
            .map_err(de)?;
        // The secondary series as light halos underneath, the primary as dots on top.
        let mut lle_series: Vec<(&BifurcationSeries, i32, f64)> = Vec::new();
        if let Some(sec) = &self.secondary {
            lle_series.push((sec, halo + 1, HALO_LIGHTEN));
        }
        lle_series.push((&self.primary, dotr + 1, 0.0));
        for (s, r, light) in lle_series {
            chart
                .draw_series(s.jobs.iter().filter_map(|j| {
                    let l = j.lle.filter(|l| l.is_finite() && j.x.is_finite())?;
                    let c = rgb(lighten(class_colour(&j.class), light));
                    Some(Circle::new((j.x, l), r, c.filled()))
                }))
                .map_err(de)?;
        }
        draw_legend(&legend, &entries, fs)
    }
}

/// The corner of a panel for its legend: the one of upper right, upper left, lower right, lower
/// left (in that order of preference) whose box — the outer quarter of the x range by the outer
/// third of the y range — holds the fewest points, so that the legend hides no data where a
/// corner is free (the jumps at the right end of a frequency response reach the top).
pub(super) fn legend_corner(
    points: impl Iterator<Item = (f64, f64)>,
    xr: &Range<f64>,
    yr: &Range<f64>,
) -> SeriesLabelPosition {
    let (xw, yw) = (xr.end - xr.start, yr.end - yr.start);
    let mut counts = [0usize; 4];
    for (x, y) in points.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        let (fx, fy) = ((x - xr.start) / xw, (y - yr.start) / yw);
        let (right, left) = (fx >= 0.75, fx <= 0.25);
        let (top, bottom) = (fy >= 2.0 / 3.0, fy <= 1.0 / 3.0);
        for (i, inside) in
            [right && top, left && top, right && bottom, left && bottom].into_iter().enumerate()
        {
            counts[i] += usize::from(inside);
        }
    }
    match (0..4).min_by_key(|&i| (counts[i], i)) {
        Some(1) => SeriesLabelPosition::UpperLeft,
        Some(2) => SeriesLabelPosition::LowerRight,
        Some(3) => SeriesLabelPosition::LowerLeft,
        _ => SeriesLabelPosition::UpperRight,
    }
}

/// The frequency-response figure (curves against one axis, one panel per quantity) in `format`
/// at `size` (default [`CURVE_SIZE`]).
pub fn curve_figure(
    fig: &CurveFigure,
    format: Format,
    size: (u32, u32),
) -> Result<Vec<u8>, PlotError> {
    render(fig, size, format)
}

impl Figure for CurveFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let (_, h) = root.dim_in_pixel();
        let body = titled(root, &self.title, self.note.as_deref())?;
        let fs = font_px(h.min(1200), 19.0);
        let xr = auto_range(
            self.panels
                .iter()
                .flat_map(|p| p.series.iter())
                .flat_map(|s| s.points.iter().map(|p| p.0)),
            0.02,
        );
        let n = self.panels.len().max(1);
        let areas = body.split_evenly((n, 1));
        for (i, (panel, area)) in self.panels.iter().zip(&areas).enumerate() {
            let yr = auto_range(
                panel.series.iter().flat_map(|s| s.points.iter().map(|p| p.1)).chain([0.0]),
                0.06,
            );
            let xl = if i + 1 == n { self.x_label.as_str() } else { "" };
            let corner =
                legend_corner(panel.series.iter().flat_map(|s| s.points.iter().copied()), &xr, &yr);
            let mut chart =
                chart!(area, None::<&str>, fs, xr.clone(), yr, xl, panel.y_label.as_str());
            for (k, s) in panel.series.iter().enumerate() {
                let mut pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let (c, r) = if k == 0 { (CURVE, 3) } else { (CURVE_DOWN, 5) };
                let segments = split_at_gaps(&pts);
                for (n, seg) in segments.iter().enumerate() {
                    let drawn = chart
                        .draw_series(LineSeries::new(seg.iter().copied(), c.stroke_width(2)))
                        .map_err(de)?;
                    if n == 0 {
                        drawn.label(s.label.clone()).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3))
                        });
                    }
                }
                if k == 0 {
                    chart
                        .draw_series(pts.iter().map(|&p| Circle::new(p, r, c.filled())))
                        .map_err(de)?;
                } else {
                    chart
                        .draw_series(pts.iter().map(|&p| Circle::new(p, r, c.stroke_width(2))))
                        .map_err(de)?;
                }
            }
            if panel.series.iter().all(|s| s.points.is_empty()) {
                no_data(&chart.plotting_area().strip_coord_spec(), fs)?;
            } else if panel.series.len() > 1 {
                chart
                    .configure_series_labels()
                    .position(corner)
                    .background_style(WHITE.mix(0.85))
                    .border_style(INK)
                    .label_font((FAMILY, fs * 0.9).into_font().color(&INK))
                    .draw()
                    .map_err(de)?;
            }
        }
        if self.panels.is_empty() {
            no_data(&body, fs)?;
        }
        Ok(())
    }
}

/// Splits x-sorted points where the x step exceeds five times the median step, so that a curve
/// over disjoint windows of the axis is not bridged across the gap.
pub(super) fn split_at_gaps(pts: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut steps: Vec<f64> =
        pts.windows(2).map(|w| w[1].0 - w[0].0).filter(|d| *d > 0.0).collect();
    steps.sort_by(f64::total_cmp);
    let limit = steps.get(steps.len() / 2).map_or(f64::INFINITY, |m| 5.0 * m);
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    for &p in pts {
        match out.last_mut() {
            Some(seg) if seg.last().is_some_and(|q| p.0 - q.0 <= limit) => seg.push(p),
            _ => out.push(vec![p]),
        }
    }
    out
}

/// Sorted distinct finite values (relative tolerance 1e-9 of the span).
fn grid_values(values: impl IntoIterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let span = v.last().copied().unwrap_or(0.0) - v.first().copied().unwrap_or(0.0);
    let tol = span.abs() * 1e-9;
    v.dedup_by(|a, b| (*a - *b).abs() <= tol);
    v
}

/// Cell edges midway between neighbouring grid values; the outer cells are symmetric.
fn cell_edges(g: &[f64]) -> Vec<f64> {
    match g {
        [] => Vec::new(),
        [v] => {
            let d = if *v != 0.0 { v.abs() * 0.05 } else { 0.5 };
            vec![v - d, v + d]
        }
        _ => {
            let n = g.len();
            let mut e = Vec::with_capacity(n + 1);
            e.push(g[0] - (g[1] - g[0]) / 2.0);
            e.extend(g.windows(2).map(|p| (p[0] + p[1]) / 2.0));
            e.push(g[n - 1] + (g[n - 1] - g[n - 2]) / 2.0);
            e
        }
    }
}

/// Index of the grid value nearest `v`.
fn nearest(g: &[f64], v: f64) -> Option<usize> {
    if g.is_empty() || !v.is_finite() {
        return None;
    }
    let i = g.partition_point(|&x| x < v);
    match i {
        0 => Some(0),
        _ if i >= g.len() => Some(g.len() - 1),
        _ => Some(if (v - g[i - 1]).abs() <= (g[i] - v).abs() { i - 1 } else { i }),
    }
}

/// The regime map (cells coloured by class or contact) in `format` at `size` (default
/// [`REGIME_MAP_SIZE`]).
pub fn regime_map_figure(
    fig: &RegimeMapFigure,
    format: Format,
    size: (u32, u32),
) -> Result<Vec<u8>, PlotError> {
    render(fig, size, format)
}

impl Figure for RegimeMapFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let (w, h) = root.dim_in_pixel();
        let body = titled(root, &self.title, self.note.as_deref())?;
        let fs = font_px(h.min(1200), 19.0);
        let gx = grid_values(self.cells.iter().map(|c| c.x));
        let gy = grid_values(self.cells.iter().map(|c| c.y));
        let (ex, ey) = (cell_edges(&gx), cell_edges(&gy));
        let mut grid: Vec<Option<&str>> = vec![None; gx.len() * gy.len()];
        for c in &self.cells {
            if let (Some(i), Some(j)) = (nearest(&gx, c.x), nearest(&gy, c.y)) {
                grid[j * gx.len() + i] = Some(c.category.as_str());
            }
        }
        let colour = |c: &str| match self.colouring {
            MapColouring::Class => class_colour(c),
            MapColouring::Contact => contact_colour(c),
            MapColouring::Attractors => attractor_count_colour(c),
            MapColouring::Stability => stability_colour(c),
        };
        let (heading, rows) = match self.colouring {
            MapColouring::Class => ("class", legend_classes(grid.iter().flatten().copied())),
            MapColouring::Contact => ("contact", legend_contacts(grid.iter().flatten().copied())),
            MapColouring::Attractors => {
                ("coexisting", legend_attractor_counts(grid.iter().flatten().copied()))
            }
            MapColouring::Stability => ("cells", legend_stability(grid.iter().flatten().copied())),
        };
        let mut entries = Vec::new();
        if !rows.is_empty() {
            entries.push((Swatch::Heading, heading.to_string()));
        }
        entries.extend(rows.into_iter().map(|(label, c)| (Swatch::Patch(c), label)));
        if grid.iter().any(Option::is_none) {
            entries.push((Swatch::Patch(NO_DATA), "no data".into()));
        }
        // Without cells: the curves' and marks' extent.
        let drawn: Vec<(f64, f64)> = self
            .lines
            .iter()
            .flat_map(|l| l.points.iter().copied())
            .chain(self.marks.iter().map(|m| (m.x, m.y)))
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        let spread = |v: Vec<f64>| match data_range(v) {
            Some((a, b)) => {
                let pad = if b > a { 0.05 * (b - a) } else { 0.5 * a.abs().max(1.0) };
                vec![a - pad, b + pad]
            }
            None => Vec::new(),
        };
        let (ex, ey) = if self.cells.is_empty() {
            (
                spread(drawn.iter().map(|p| p.0).collect()),
                spread(drawn.iter().map(|p| p.1).collect()),
            )
        } else {
            (ex, ey)
        };
        let range = |e: &[f64]| match (e.first(), e.last()) {
            (Some(&a), Some(&b)) => a..b,
            _ => 0.0..1.0,
        };
        let legend_w = (f64::from(LEGEND_WIDTH) * fs / 19.0) as u32;
        let (plot, legend) = body.split_horizontally(w.saturating_sub(legend_w));
        let mut b = ChartBuilder::on(&plot);
        b.margin((fs * 0.6) as u32)
            .x_label_area_size((fs * 2.6) as u32)
            .y_label_area_size((fs * 4.4) as u32);
        let (xr, yr) = (range(&ex), range(&ey));
        let (xt, yt) = (ticks_for(&xr), ticks_for(&yr));
        let mut chart = b.build_cartesian_2d(xr, yr).map_err(de)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .x_label_formatter(&xt)
            .y_label_formatter(&yt)
            .label_style((FAMILY, fs * 0.85).into_font().color(&INK))
            .axis_desc_style((FAMILY, fs).into_font().color(&INK))
            .axis_style(INK.stroke_width(1))
            .draw()
            .map_err(de)?;
        // One rectangle per run of equal colours along x (a fine grid's SVG stays small).
        let mut rects = Vec::new();
        for j in (0..gy.len()).filter(|_| !self.cells.is_empty()) {
            let at = |i: usize| grid[j * gx.len() + i].map_or(NO_DATA, colour);
            let mut i0 = 0;
            while i0 < gx.len() {
                let c = at(i0);
                let mut i1 = i0 + 1;
                while i1 < gx.len() && at(i1) == c {
                    i1 += 1;
                }
                rects.push(Rectangle::new([(ex[i0], ey[j]), (ex[i1], ey[j + 1])], rgb(c).filled()));
                i0 = i1;
            }
        }
        chart.draw_series(rects).map_err(de)?;
        // Bifurcation points, types in the contract's order, candidates before located ones.
        let kinds: Vec<&str> = facegear_core::analysis::bifurcation::Kind::ALL
            .iter()
            .map(|k| k.as_str())
            .filter(|k| {
                self.marks.iter().any(|m| m.kind == *k) || self.lines.iter().any(|l| l.kind == *k)
            })
            .collect();
        let radius = |located: bool| ((fs * if located { 0.42 } else { 0.26 }) as i32).max(2);
        for line in &self.lines {
            let pts: Vec<(f64, f64)> = line
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            chart.draw_series([PathElement::new(pts.clone(), INK.stroke_width(2))]).map_err(de)?;
            for p in pts {
                let r = radius(true);
                chart
                    .draw_series([
                        Circle::new(p, r, rgb(mark_colour(&line.kind)).filled()),
                        Circle::new(p, r, INK.stroke_width(1)),
                    ])
                    .map_err(de)?;
            }
        }
        for located in [false, true] {
            let dots = self
                .marks
                .iter()
                .filter(|m| m.located == located && m.x.is_finite() && m.y.is_finite());
            for m in dots {
                let r = radius(located);
                chart
                    .draw_series([
                        Circle::new((m.x, m.y), r, rgb(mark_colour(&m.kind)).filled()),
                        Circle::new((m.x, m.y), r, INK.stroke_width(1)),
                    ])
                    .map_err(de)?;
            }
        }
        if !kinds.is_empty() {
            entries.push((Swatch::Heading, "bifurcations".into()));
            for k in kinds {
                entries.push((
                    Swatch::Ring(mark_colour(k), radius(true)),
                    format!("{k} ({})", short_type(k)),
                ));
            }
            if self.marks.iter().any(|m| !m.located) {
                entries.push((Swatch::Heading, "small: grid-bracketed".into()));
            }
        }
        if self.cells.is_empty() && drawn.is_empty() {
            no_data(&chart.plotting_area().strip_coord_spec(), fs)?;
        }
        draw_legend(&legend, &entries, fs)
    }
}
