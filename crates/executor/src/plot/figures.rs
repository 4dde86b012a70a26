//! The three figures: response (six panels), bifurcation diagram, regime map.

use super::axes::{data_range, format_sig, padded, Axes, AxesConfig, INK, LABEL_SCALE};
use super::canvas::{lighten, Canvas, Rect, Rgb, Stamp};
use super::legend::{draw_legend, legend_size, LegendEntry, Swatch};
use super::palette::{class_colour, legend_classes};
use super::text::{draw_text, text_width, HAlign, TextStyle, VAlign};
use super::PlotError;

/// Size (width, height) in pixels of [`response_figure`].
pub const RESPONSE_SIZE: (u32, u32) = (1800, 1100);
/// Size (width, height) in pixels of [`bifurcation_figure`].
pub const BIFURCATION_SIZE: (u32, u32) = (1600, 900);
/// Size (width, height) in pixels of [`regime_map_figure`].
pub const REGIME_MAP_SIZE: (u32, u32) = (1500, 900);

/// Scale of figure titles.
const TITLE_SCALE: i32 = 3;
/// Height of the title band at the top of every figure.
const TITLE_BAND: i32 = 64;
/// Line colour of curves (matplotlib's first colour).
const CURVE: Rgb = [31, 119, 180];
/// Poincaré points in the response figure.
const SECTION_DOT: Rgb = [214, 39, 40];
/// Dead-zone marker lines.
const BACKLASH_LINE: Rgb = [110, 110, 110];

/// Data of the six-panel response figure (the source paper's Fig. 3–6).
#[derive(Debug, Clone, Default)]
pub struct ResponseFigure {
    /// Mesh frequency ω_h (title; the spectrum's frequency unit).
    pub omega: f64,
    /// Half backlash b in λ units (docs/model.md `g(lam)`, half width bbar): shown in the title and
    /// as
    /// dashed lines at λ = ±b on panels (a), (d), (e). `None` for the polynomial model.
    pub backlash: Option<f64>,
    /// Solution class (docs/interface.md `class`), shown in the title.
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
    /// λ of the Poincaré section points (docs/model.md: τ = nT).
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
    /// ω_h of the job.
    pub omega: f64,
    /// The job's class (docs/interface.md `class`): the colour of its points.
    pub class: String,
    /// λ of its recorded Poincaré points.
    pub lam: Vec<f64>,
}

/// One sweep direction of a bifurcation diagram.
#[derive(Debug, Clone, Default)]
pub struct BifurcationSeries {
    /// Legend label, e.g. "up".
    pub label: String,
    /// The jobs, in any order.
    pub jobs: Vec<BifurcationJob>,
}

/// Data of a bifurcation diagram: Poincaré λ against ω_h at one backlash value.
#[derive(Debug, Clone, Default)]
pub struct BifurcationFigure {
    /// Sweep name (title).
    pub sweep: String,
    /// Backlash value b of this diagram (title).
    pub backlash: f64,
    /// Drawn on top as small solid dots in the class colour.
    pub primary: BifurcationSeries,
    /// Drawn underneath as larger light halos in the class colour (e.g. the downward sweep), so
    /// that where both directions agree a dot sits in a halo and where they differ they separate.
    pub secondary: Option<BifurcationSeries>,
}

/// One cell of a regime map.
#[derive(Debug, Clone, Default)]
pub struct RegimeCell {
    /// ω_h of the cell.
    pub omega: f64,
    /// Backlash of the cell.
    pub backlash: f64,
    /// The class shown (docs/interface.md `class`).
    pub class: String,
}

/// Data of a regime map: the ω_h × backlash grid coloured by class.
#[derive(Debug, Clone, Default)]
pub struct RegimeMapFigure {
    /// Sweep name (title).
    pub sweep: String,
    /// The cells; the grid is the sorted distinct ω_h and backlash values, cell edges midway
    /// between neighbours. A later cell at the same grid point replaces an earlier one; grid
    /// points without a cell are drawn light grey ("no data").
    pub cells: Vec<RegimeCell>,
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), PlotError> {
    if expected == got {
        Ok(())
    } else {
        Err(PlotError::LengthMismatch { what, expected, got })
    }
}

/// Draws the figure title centred in the title band.
fn draw_title(canvas: &mut Canvas, title: &str) {
    let w = canvas.width();
    draw_text(
        canvas,
        w / 2,
        TITLE_BAND / 2 + 2,
        title,
        &TextStyle { scale: TITLE_SCALE, colour: INK, h: HAlign::Center, v: VAlign::Middle },
    );
}

/// Writes "no data" in the middle of an empty axes.
fn no_data(canvas: &mut Canvas, ax: &Axes) {
    let r = ax.rect;
    draw_text(
        canvas,
        (r.x0 + r.x1) / 2,
        (r.y0 + r.y1) / 2,
        "no data",
        &TextStyle {
            scale: LABEL_SCALE,
            colour: [150, 150, 150],
            h: HAlign::Center,
            v: VAlign::Middle,
        },
    );
}

/// Auto range of finite values with `frac` margins; (−1, 1) when there are none.
fn auto_range(values: impl IntoIterator<Item = f64>, frac: f64) -> (f64, f64) {
    data_range(values).map_or((-1.0, 1.0), |(lo, hi)| padded(lo, hi, frac))
}

/// Pixel points of the data pairs.
fn to_pixels(ax: &Axes, xs: &[f64], ys: &[f64]) -> Vec<(f64, f64)> {
    xs.iter().zip(ys).map(|(&x, &y)| (ax.px(x), ax.py(y))).collect()
}

/// The six-panel response figure as PNG bytes (1800 × 1100 px).
///
/// Panels: (a) λ(τ), (b) dλ/dτ, (c) d²λ/dτ² over the last `history_periods` forcing periods,
/// (d) phase plane λ–dλ/dτ, (e) Poincaré map (dots over the faint orbit), (f) amplitude spectrum
/// of λ against f/ω_h (stems, or a line for dense spectra).
pub fn response_figure(fig: &ResponseFigure) -> Result<Vec<u8>, PlotError> {
    let n = fig.tau.len();
    check_len("lam (vs tau)", n, fig.lam.len())?;
    check_len("dlam (vs tau)", n, fig.dlam.len())?;
    check_len("ddlam (vs tau)", n, fig.ddlam.len())?;
    check_len("poincare_dlam (vs poincare_lam)", fig.poincare_lam.len(), fig.poincare_dlam.len())?;
    check_len("spectrum_amp (vs spectrum_freq)", fig.spectrum_freq.len(), fig.spectrum_amp.len())?;
    let (w, h) = RESPONSE_SIZE;
    let mut canvas = Canvas::new(w, h)?;

    let mut title = format!("ω_{{h}} = {:.3}", fig.omega);
    if let Some(b) = fig.backlash {
        title += &format!(", b = {:.3}", b);
    }
    title += &format!(" — {}", fig.class);
    if let Some(l) = fig.lle {
        title += &format!(" (lle = {})", format_sig(l, 3));
    }
    draw_title(&mut canvas, &title);
    if fig.backlash.is_some() {
        let label = "λ = ±b (backlash)";
        let lw = text_width(label, LABEL_SCALE);
        let x = canvas.width() - 24 - lw;
        let y = f64::from(TITLE_BAND / 2 + 2);
        canvas.dashed_line(
            (f64::from(x - 44), y),
            (f64::from(x - 12), y),
            1.5,
            6.0,
            4.0,
            BACKLASH_LINE,
        );
        draw_text(
            &mut canvas,
            x,
            TITLE_BAND / 2 + 2,
            label,
            &TextStyle { scale: LABEL_SCALE, colour: INK, h: HAlign::Left, v: VAlign::Middle },
        );
    }

    // Samples shown in the time histories: the last `history_periods` forcing periods.
    let start = match (fig.history_periods, fig.tau.last()) {
        (Some(p), Some(&t_end)) if fig.omega > 0.0 && p > 0.0 => {
            let t0 = t_end - p * 2.0 * std::f64::consts::PI / fig.omega;
            fig.tau.iter().position(|&t| t >= t0).unwrap_or(0)
        }
        _ => 0,
    };
    let tau = &fig.tau[start..];

    let cols = 3;
    let cw = w as i32 / cols;
    let ch = (h as i32 - TITLE_BAND) / 2;
    let cell = |i: i32| Rect::new((i % cols) * cw, TITLE_BAND + (i / cols) * ch, cw, ch);
    let tau_range = data_range(tau.iter().copied()).unwrap_or((0.0, 1.0));

    let histories: [(&str, &str, &[f64]); 3] = [
        ("(a) displacement λ(τ)", "λ", &fig.lam[start..]),
        ("(b) velocity dλ/dτ", "dλ/dτ", &fig.dlam[start..]),
        ("(c) acceleration d²λ/dτ²", "d²λ/dτ²", &fig.ddlam[start..]),
    ];
    for (i, (ptitle, ylabel, ys)) in histories.iter().enumerate() {
        let ax = Axes::layout(
            cell(i as i32),
            AxesConfig {
                title: Some((*ptitle).into()),
                x_label: "τ".into(),
                y_label: (*ylabel).into(),
                x_range: tau_range,
                y_range: auto_range(ys.iter().copied(), 0.06),
                grid: true,
            },
        );
        ax.draw_background(&mut canvas);
        ax.clip(&mut canvas);
        if i == 0 {
            backlash_lines(&mut canvas, &ax, fig.backlash, false);
        }
        canvas.polyline(&to_pixels(&ax, tau, ys), 1.6, CURVE, 1.0);
        if tau.is_empty() {
            no_data(&mut canvas, &ax);
        }
        ax.draw_frame(&mut canvas);
    }

    // (d) phase plane.
    let lam_range = auto_range(fig.lam.iter().copied(), 0.06);
    let dlam_range = auto_range(fig.dlam.iter().copied(), 0.06);
    let ax = Axes::layout(
        cell(3),
        AxesConfig {
            title: Some("(d) phase plane".into()),
            x_label: "λ".into(),
            y_label: "dλ/dτ".into(),
            x_range: lam_range,
            y_range: dlam_range,
            grid: true,
        },
    );
    ax.draw_background(&mut canvas);
    ax.clip(&mut canvas);
    backlash_lines(&mut canvas, &ax, fig.backlash, true);
    canvas.polyline(&to_pixels(&ax, &fig.lam, &fig.dlam), 1.2, CURVE, 1.0);
    if fig.lam.is_empty() {
        no_data(&mut canvas, &ax);
    }
    ax.draw_frame(&mut canvas);

    // (e) Poincaré map over the faint orbit.
    let ax = Axes::layout(
        cell(4),
        AxesConfig {
            title: Some("(e) Poincaré map".into()),
            x_label: "λ".into(),
            y_label: "dλ/dτ".into(),
            x_range: auto_range(fig.poincare_lam.iter().copied(), 0.08),
            y_range: auto_range(fig.poincare_dlam.iter().copied(), 0.08),
            grid: true,
        },
    );
    ax.draw_background(&mut canvas);
    ax.clip(&mut canvas);
    backlash_lines(&mut canvas, &ax, fig.backlash, true);
    canvas.polyline(&to_pixels(&ax, &fig.lam, &fig.dlam), 1.0, [200, 200, 200], 1.0);
    let r = if fig.poincare_lam.len() > 2000 { 1.6 } else { 3.0 };
    for (x, y) in to_pixels(&ax, &fig.poincare_lam, &fig.poincare_dlam) {
        canvas.disc(x, y, r, SECTION_DOT, 1.0);
    }
    if fig.poincare_lam.is_empty() {
        no_data(&mut canvas, &ax);
    }
    ax.draw_frame(&mut canvas);

    // (f) amplitude spectrum.
    let fmax = if fig.spectrum_max_freq > 0.0 { fig.spectrum_max_freq } else { 4.0 };
    let shown: Vec<(f64, f64)> = fig
        .spectrum_freq
        .iter()
        .zip(&fig.spectrum_amp)
        .filter(|(f, a)| f.is_finite() && a.is_finite() && **f >= 0.0 && **f <= fmax)
        .map(|(&f, &a)| (f, a))
        .collect();
    let amax = shown.iter().fold(0.0f64, |m, p| m.max(p.1.abs()));
    let ax = Axes::layout(
        cell(5),
        AxesConfig {
            title: Some("(f) amplitude spectrum of λ".into()),
            x_label: "f / ω_{h}".into(),
            y_label: "amplitude".into(),
            x_range: (0.0, fmax),
            y_range: (0.0, if amax > 0.0 { amax * 1.08 } else { 1.0 }),
            grid: true,
        },
    );
    ax.draw_background(&mut canvas);
    ax.clip(&mut canvas);
    if shown.len() > 400 {
        let pts: Vec<(f64, f64)> = shown.iter().map(|&(f, a)| (ax.px(f), ax.py(a))).collect();
        canvas.polyline(&pts, 1.4, CURVE, 1.0);
    } else {
        for &(f, a) in &shown {
            let (x, y0, y1) = (ax.px(f), ax.py(0.0), ax.py(a));
            canvas.polyline(&[(x, y0), (x, y1)], 2.0, CURVE, 1.0);
            canvas.disc(x, y1, 3.0, CURVE, 1.0);
        }
    }
    if shown.is_empty() {
        no_data(&mut canvas, &ax);
    }
    ax.draw_frame(&mut canvas);

    canvas.encode_png()
}

/// Dashed lines at λ = ±b: horizontal when λ is the y axis, vertical when it is the x axis.
fn backlash_lines(canvas: &mut Canvas, ax: &Axes, b: Option<f64>, lam_on_x: bool) {
    let Some(b) = b.filter(|b| b.is_finite()) else {
        return;
    };
    let r = ax.rect;
    for v in [-b, b] {
        if lam_on_x {
            let x = ax.px(v).floor() + 0.5;
            canvas.dashed_line(
                (x, f64::from(r.y0)),
                (x, f64::from(r.y1)),
                1.5,
                8.0,
                5.0,
                BACKLASH_LINE,
            );
        } else {
            let y = ax.py(v).floor() + 0.5;
            canvas.dashed_line(
                (f64::from(r.x0), y),
                (f64::from(r.x1), y),
                1.5,
                8.0,
                5.0,
                BACKLASH_LINE,
            );
        }
    }
}

/// The pixel containing `v`: tiny dots are centred on it so they stay crisp and same-ω columns align.
fn pixel_of(v: f64) -> i32 {
    v.floor().clamp(-1e6, 1e6) as i32
}

/// Radius of the primary series' dots and of the secondary series' halos.
const DOT_RADIUS: f64 = 1.1;
const HALO_RADIUS: f64 = 2.8;
/// How much the halos are lightened towards white.
const HALO_LIGHTEN: f64 = 0.55;

/// The bifurcation diagram (Poincaré λ against ω_h) as PNG bytes (1600 × 900 px).
///
/// Points are coloured by their job's class ([`class_colour`]); the legend lists the classes present
/// and, with a secondary series, which marker is which direction. Renders 500k points in well
/// under a second (release build).
pub fn bifurcation_figure(fig: &BifurcationFigure) -> Result<Vec<u8>, PlotError> {
    let (w, h) = BIFURCATION_SIZE;
    let mut canvas = Canvas::new(w, h)?;
    draw_title(
        &mut canvas,
        &format!("{} — bifurcation diagram, b = {}", fig.sweep, format_sig(fig.backlash, 4)),
    );

    let series: Vec<&BifurcationSeries> =
        std::iter::once(&fig.primary).chain(fig.secondary.as_ref()).collect();
    let jobs = || series.iter().flat_map(|s| s.jobs.iter());
    let x_range = auto_range(jobs().map(|j| j.omega), 0.02);
    let y_range = auto_range(jobs().flat_map(|j| j.lam.iter().copied()), 0.05);

    let mut entries = vec![LegendEntry { swatch: Swatch::Heading, label: "class".into() }];
    for (label, c) in legend_classes(jobs().map(|j| j.class.as_str())) {
        entries.push(LegendEntry { swatch: Swatch::Dot(c, 5.0), label });
    }
    if let Some(sec) = &fig.secondary {
        entries.push(LegendEntry { swatch: Swatch::Heading, label: "sweep direction".into() });
        entries.push(LegendEntry {
            swatch: Swatch::Dot(INK, 2.5),
            label: format!("{} (dots)", fig.primary.label),
        });
        entries.push(LegendEntry {
            swatch: Swatch::Halo(INK, 5.0),
            label: format!("{} (halos)", sec.label),
        });
    }
    let (lw, _) = legend_size(&entries);

    let cell = Rect::new(0, TITLE_BAND, w as i32 - lw - 24, h as i32 - TITLE_BAND);
    let ax = Axes::layout(
        cell,
        AxesConfig {
            title: None,
            x_label: "ω_{h}".into(),
            y_label: "λ at the Poincaré section".into(),
            x_range,
            y_range,
            grid: true,
        },
    );
    ax.draw_background(&mut canvas);
    ax.clip(&mut canvas);
    let draw = |canvas: &mut Canvas, s: &BifurcationSeries, st: &Stamp, lighten_by: f64| {
        for job in &s.jobs {
            let c = lighten(class_colour(&job.class), lighten_by);
            let x = pixel_of(ax.px(job.omega));
            for &l in &job.lam {
                let y = ax.py(l);
                if y.is_finite() {
                    canvas.stamp(x, pixel_of(y), st, c);
                }
            }
        }
    };
    if let Some(sec) = &fig.secondary {
        draw(&mut canvas, sec, &Stamp::disc(HALO_RADIUS), HALO_LIGHTEN);
    }
    draw(&mut canvas, &fig.primary, &Stamp::disc(DOT_RADIUS), 0.0);
    if jobs().all(|j| j.lam.is_empty()) {
        no_data(&mut canvas, &ax);
    }
    ax.draw_frame(&mut canvas);
    draw_legend(&mut canvas, ax.rect.x1 + 16, ax.rect.y0, &entries);
    canvas.encode_png()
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

/// Colour of grid points without a cell.
const NO_DATA: Rgb = [225, 225, 225];

/// The regime map (ω_h × backlash cells coloured by class) as PNG bytes (1500 × 900 px).
pub fn regime_map_figure(fig: &RegimeMapFigure) -> Result<Vec<u8>, PlotError> {
    let (w, h) = REGIME_MAP_SIZE;
    let mut canvas = Canvas::new(w, h)?;
    draw_title(&mut canvas, &format!("{} — regime map", fig.sweep));

    let gx = grid_values(fig.cells.iter().map(|c| c.omega));
    let gy = grid_values(fig.cells.iter().map(|c| c.backlash));
    let (ex, ey) = (cell_edges(&gx), cell_edges(&gy));
    let mut grid: Vec<Option<&str>> = vec![None; gx.len() * gy.len()];
    for c in &fig.cells {
        if let (Some(i), Some(j)) = (nearest(&gx, c.omega), nearest(&gy, c.backlash)) {
            grid[j * gx.len() + i] = Some(c.class.as_str());
        }
    }

    let mut entries = vec![LegendEntry { swatch: Swatch::Heading, label: "class".into() }];
    for (label, c) in legend_classes(grid.iter().flatten().copied()) {
        entries.push(LegendEntry { swatch: Swatch::Patch(c), label });
    }
    if grid.iter().any(Option::is_none) {
        entries.push(LegendEntry { swatch: Swatch::Patch(NO_DATA), label: "no data".into() });
    }
    let (lw, _) = legend_size(&entries);

    let range = |e: &[f64]| match (e.first(), e.last()) {
        (Some(&a), Some(&b)) => (a, b),
        _ => (0.0, 1.0),
    };
    let ax = Axes::layout(
        Rect::new(0, TITLE_BAND, w as i32 - lw - 24, h as i32 - TITLE_BAND),
        AxesConfig {
            title: None,
            x_label: "ω_{h}".into(),
            y_label: "backlash b".into(),
            x_range: range(&ex),
            y_range: range(&ey),
            grid: false,
        },
    );
    ax.clip(&mut canvas);
    for j in 0..gy.len() {
        for i in 0..gx.len() {
            let c = grid[j * gx.len() + i].map_or(NO_DATA, class_colour);
            canvas.fill_rect_f(ax.px(ex[i]), ax.py(ey[j]), ax.px(ex[i + 1]), ax.py(ey[j + 1]), c);
        }
    }
    if fig.cells.is_empty() {
        no_data(&mut canvas, &ax);
    }
    ax.draw_frame(&mut canvas);
    draw_legend(&mut canvas, ax.rect.x1 + 16, ax.rect.y0, &entries);
    canvas.encode_png()
}
