//! The branches figure of a continuation: λ at the section, max λ and peak-to-peak λ of each
//! branch against the parameter, stable parts solid and unstable parts dashed, special points
//! marked; optionally over the points of a brute-force sweep.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::figures::{
    auto_range, chart, font_px, lighten, no_data, rgb, ticks_for, titled, BACKLASH_LINE,
    HALO_LIGHTEN, INK,
};
use super::palette::class_colour;
use super::render::{de, render, Figure, Format, FAMILY};
use super::PlotError;

/// Default size (width, height) in pixels of [`branches_figure`].
pub const BRANCHES_SIZE: (u32, u32) = (1600, 1300);

/// One point of a branch.
#[derive(Debug, Clone, Copy, Default)]
pub struct BranchPoint {
    /// The parameter (ω_h).
    pub x: f64,
    /// The plotted state at the section.
    pub section: f64,
    /// Largest λ over the orbit.
    pub max: f64,
    /// Peak-to-peak λ over the orbit.
    pub pp: f64,
    /// Every multiplier inside the unit circle.
    pub stable: bool,
}

/// One branch, its points in arclength order.
#[derive(Debug, Clone, Default)]
pub struct BranchCurve {
    /// Period in forcing periods (the colour).
    pub period: u32,
    /// The points.
    pub points: Vec<BranchPoint>,
}

/// A labelled special point (`fold`, `period-doubling`, `neimark-sacker`, `grazing`,
/// `branch-point`, `end`).
#[derive(Debug, Clone, Default)]
pub struct SpecialPoint {
    /// Where it is.
    pub at: BranchPoint,
    /// Its label.
    pub label: String,
}

/// Brute-force points drawn underneath (one sweep direction).
#[derive(Debug, Clone, Default)]
pub struct SweepOverlay {
    /// Legend label, e.g. "sweep up".
    pub label: String,
    /// (x, section value, class): the Poincaré points.
    pub section: Vec<(f64, f64, String)>,
    /// (x, max λ) per job.
    pub max: Vec<(f64, f64)>,
    /// (x, peak-to-peak λ) per job.
    pub pp: Vec<(f64, f64)>,
}

/// Data of the branches figure.
#[derive(Debug, Clone, Default)]
pub struct BranchesFigure {
    /// Title.
    pub title: String,
    /// Label of the parameter axis.
    pub x_label: String,
    /// Label of the section panel's y axis.
    pub section_label: String,
    /// A warning written in red.
    pub note: Option<String>,
    /// The branches.
    pub branches: Vec<BranchCurve>,
    /// The special points.
    pub specials: Vec<SpecialPoint>,
    /// Brute-force sweeps underneath.
    pub overlays: Vec<SweepOverlay>,
}

/// The colour of a branch of period `n`.
pub fn period_colour(n: u32) -> RGBColor {
    match n {
        1 => RGBColor(31, 119, 180),
        2 => RGBColor(255, 127, 14),
        4 => RGBColor(44, 160, 44),
        8 => RGBColor(148, 103, 189),
        _ => RGBColor(140, 86, 75),
    }
}

/// The marker colour of a special point.
fn special_colour(label: &str) -> RGBColor {
    match label {
        "fold" => RGBColor(0, 0, 0),
        "period-doubling" => RGBColor(214, 39, 40),
        "neimark-sacker" => RGBColor(227, 119, 194),
        "grazing" => RGBColor(23, 190, 207),
        "branch-point" => RGBColor(188, 189, 34),
        _ => RGBColor(127, 127, 127),
    }
}

/// The order special points are listed in the legend.
const SPECIALS: [&str; 6] =
    ["fold", "period-doubling", "neimark-sacker", "grazing", "branch-point", "end"];

/// Draws one special-point marker of `label` at pixel `(x, y)` with size `r`.
fn marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    r: i32,
    label: &str,
) -> Result<(), PlotError> {
    let c = special_colour(label);
    match label {
        "fold" => area
            .draw(&Polygon::new(vec![(x, y - r), (x - r, y + r), (x + r, y + r)], c.filled()))
            .map_err(de),
        "period-doubling" => area
            .draw(&Polygon::new(vec![(x, y - r), (x + r, y), (x, y + r), (x - r, y)], c.filled()))
            .map_err(de),
        "neimark-sacker" | "branch-point" => {
            area.draw(&Circle::new((x, y), r, c.stroke_width(2))).map_err(de)
        }
        "grazing" => area
            .draw(&Rectangle::new([(x - r, y - r), (x + r, y + r)], c.stroke_width(2)))
            .map_err(de),
        _ => area.draw(&Cross::new((x, y), r, c.stroke_width(2))).map_err(de),
    }
}

/// The branches figure in `format` at `size` (default [`BRANCHES_SIZE`]): three panels over one
/// parameter axis — the section value, max λ, peak-to-peak λ — branches coloured by period,
/// stable solid, unstable dashed, special points marked, sweeps as light dots underneath.
pub fn branches_figure(
    fig: &BranchesFigure,
    format: Format,
    size: (u32, u32),
) -> Result<Vec<u8>, PlotError> {
    render(fig, size, format)
}

/// Runs of equal stability, each sharing its first point with the previous run's last.
fn stability_runs(points: &[BranchPoint]) -> Vec<(bool, Vec<BranchPoint>)> {
    let mut runs: Vec<(bool, Vec<BranchPoint>)> = Vec::new();
    for p in points.iter().filter(|p| p.x.is_finite()) {
        match runs.last_mut() {
            Some((s, run)) if *s == p.stable => run.push(*p),
            Some((_, run)) => {
                let last = run.last().copied();
                runs.push((p.stable, last.into_iter().chain([*p]).collect()));
            }
            None => runs.push((p.stable, vec![*p])),
        }
    }
    runs
}

impl Figure for BranchesFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let (w, h) = root.dim_in_pixel();
        let body = titled(root, &self.title, self.note.as_deref())?;
        let fs = font_px(h.min(1200), 19.0);
        let scale = f64::from(h) / 1000.0;
        let legend_w = (280.0 * fs / 19.0) as u32;
        let (plots, legend) = body.split_horizontally(w.saturating_sub(legend_w));
        let (_, ph) = plots.dim_in_pixel();
        let (top, rest) = plots.split_vertically((f64::from(ph) * 0.44) as u32);
        let (_, rh) = rest.dim_in_pixel();
        let (mid, bottom) = rest.split_vertically(rh / 2);
        let all = || self.branches.iter().flat_map(|b| b.points.iter());
        let xr = auto_range(
            all()
                .map(|p| p.x)
                .chain(self.overlays.iter().flat_map(|o| o.section.iter().map(|s| s.0))),
            0.02,
        );
        type Get = fn(&BranchPoint) -> f64;
        let panels: [(&DrawingArea<DB, Shift>, &str, Get, usize); 3] = [
            (&top, self.section_label.as_str(), |p| p.section, 0),
            (&mid, "max λ over the orbit", |p| p.max, 1),
            (&bottom, "peak-to-peak λ over the orbit", |p| p.pp, 2),
        ];
        let dot = ((1.6 * scale).round() as i32).max(1);
        let mr = ((6.0 * scale).round() as i32).max(3);
        let dash = (10.0 * scale).max(4.0);
        for (area, y_label, get, k) in panels {
            let overlay_y: Vec<f64> = self
                .overlays
                .iter()
                .flat_map(|o| match k {
                    0 => o.section.iter().map(|s| s.1).collect::<Vec<_>>(),
                    1 => o.max.iter().map(|s| s.1).collect(),
                    _ => o.pp.iter().map(|s| s.1).collect(),
                })
                .collect();
            let yr = auto_range(all().map(get).chain(overlay_y), 0.05);
            let xl = if k == 2 { self.x_label.as_str() } else { "" };
            let mut chart = chart!(area, None::<&str>, fs, xr.clone(), yr.clone(), xl, y_label);
            for (n, o) in self.overlays.iter().enumerate() {
                let light = if n == 0 { HALO_LIGHTEN } else { 0.75 };
                match k {
                    0 => chart
                        .draw_series(
                            o.section.iter().filter(|s| s.0.is_finite() && s.1.is_finite()).map(
                                |(x, y, class)| {
                                    Circle::new(
                                        (*x, *y),
                                        dot,
                                        rgb(lighten(class_colour(class), light)).filled(),
                                    )
                                },
                            ),
                        )
                        .map_err(de)?,
                    _ => {
                        let pts = if k == 1 { &o.max } else { &o.pp };
                        let c = rgb(lighten([90, 90, 90], light));
                        chart
                            .draw_series(
                                pts.iter()
                                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                                    .map(|&p| Circle::new(p, dot + 1, c.filled())),
                            )
                            .map_err(de)?
                    }
                };
            }
            for b in &self.branches {
                let c = period_colour(b.period);
                for (stable, run) in stability_runs(&b.points) {
                    let pts: Vec<(f64, f64)> =
                        run.iter().map(|p| (p.x, get(p))).filter(|p| p.1.is_finite()).collect();
                    if stable {
                        chart.draw_series(LineSeries::new(pts, c.stroke_width(3))).map_err(de)?;
                    } else {
                        chart
                            .draw_series(DashedLineSeries::new(
                                pts,
                                dash,
                                dash * 0.7,
                                c.stroke_width(2),
                            ))
                            .map_err(de)?;
                    }
                }
            }
            let plot = chart.plotting_area();
            for s in &self.specials {
                let y = get(&s.at);
                if !(s.at.x.is_finite() && y.is_finite()) {
                    continue;
                }
                let px = plot.map_coordinate(&(s.at.x, y));
                marker(
                    &plot.strip_coord_spec(),
                    (px.0 - plot.get_base_pixel().0, px.1 - plot.get_base_pixel().1),
                    mr,
                    &s.label,
                )?;
            }
            if self.branches.is_empty() && self.overlays.is_empty() {
                no_data(&plot.strip_coord_spec(), fs)?;
            }
            if k == 2 {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(xr.start, 0.0), (xr.end, 0.0)],
                        BACKLASH_LINE.stroke_width(1),
                    )))
                    .map_err(de)?;
            }
        }
        self.legend(&legend, fs, mr)
    }
}

impl BranchesFigure {
    fn legend<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        fs: f64,
        mr: i32,
    ) -> Result<(), PlotError> {
        let row = (fs * 1.5) as i32;
        let mut y = (fs * 1.2) as i32;
        let x = 10;
        let font = (FAMILY, fs).into_font().color(&INK).pos(Pos::new(HPos::Left, VPos::Center));
        let text = |y: i32, tx: i32, s: &str| -> Result<(), PlotError> {
            area.draw(&Text::new(s.to_string(), (tx, y), font.clone())).map_err(de)
        };
        let mut periods: Vec<u32> = self.branches.iter().map(|b| b.period).collect();
        periods.sort_unstable();
        periods.dedup();
        text(y, x, "branch period")?;
        y += row;
        for p in &periods {
            let c = period_colour(*p);
            area.draw(&PathElement::new(vec![(x, y), (x + 36, y)], c.stroke_width(3)))
                .map_err(de)?;
            text(y, x + 46, &format!("period-{p}"))?;
            y += row;
        }
        y += row / 3;
        area.draw(&PathElement::new(vec![(x, y), (x + 36, y)], INK.stroke_width(3))).map_err(de)?;
        text(y, x + 46, "stable")?;
        y += row;
        for seg in 0..3 {
            let x0 = x + seg * 14;
            area.draw(&PathElement::new(vec![(x0, y), (x0 + 8, y)], INK.stroke_width(2)))
                .map_err(de)?;
        }
        text(y, x + 46, "unstable")?;
        y += row;
        let present: Vec<&str> = SPECIALS
            .iter()
            .copied()
            .filter(|l| self.specials.iter().any(|s| s.label == *l))
            .collect();
        if !present.is_empty() {
            y += row / 3;
            text(y, x, "special points")?;
            y += row;
            for l in present {
                marker(area, (x + 18, y), mr, l)?;
                text(y, x + 46, l)?;
                y += row;
            }
        }
        if !self.overlays.is_empty() {
            y += row / 3;
            text(y, x, "brute force (dots)")?;
            y += row;
            for (n, o) in self.overlays.iter().enumerate() {
                let light = if n == 0 { HALO_LIGHTEN } else { 0.75 };
                area.draw(&Circle::new(
                    (x + 18, y),
                    mr / 2 + 1,
                    rgb(lighten([90, 90, 90], light)).filled(),
                ))
                .map_err(de)?;
                text(y, x + 46, &o.label)?;
                y += row;
            }
            text(y, x, "section points coloured by class")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fig() -> BranchesFigure {
        let pts: Vec<BranchPoint> = (0..50)
            .map(|i| {
                let x = 0.5 + f64::from(i) * 0.04;
                BranchPoint {
                    x,
                    section: x.sin(),
                    max: 1.0 + x,
                    pp: x,
                    stable: !(20..30).contains(&i),
                }
            })
            .collect();
        BranchesFigure {
            title: "t".into(),
            x_label: "ω_h".into(),
            section_label: "λ".into(),
            note: None,
            specials: vec![
                SpecialPoint { at: pts[20], label: "fold".into() },
                SpecialPoint { at: pts[30], label: "period-doubling".into() },
            ],
            branches: vec![BranchCurve { period: 1, points: pts }],
            overlays: vec![SweepOverlay {
                label: "sweep up".into(),
                section: vec![(1.0, 0.5, "period-1".into())],
                max: vec![(1.0, 2.0)],
                pp: vec![(1.0, 1.0)],
            }],
        }
    }

    #[test]
    fn the_branches_figure_renders_both_formats() {
        let png = branches_figure(&fig(), Format::Png, (800, 700)).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let svg =
            String::from_utf8(branches_figure(&fig(), Format::Svg, (800, 700)).unwrap()).unwrap();
        assert!(svg.contains("period-doubling") && svg.contains("unstable"), "legend missing");
    }

    #[test]
    fn stability_runs_share_their_boundary_points() {
        let f = fig();
        let runs = stability_runs(&f.branches[0].points);
        assert_eq!(runs.iter().map(|r| r.0).collect::<Vec<_>>(), vec![true, false, true]);
        assert_eq!(runs[1].1.first().map(|p| p.x), runs[0].1.last().map(|p| p.x));
        assert_eq!(runs.iter().map(|r| r.1.len()).sum::<usize>(), 50 + 2);
    }
}
