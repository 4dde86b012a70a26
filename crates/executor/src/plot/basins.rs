//! The basin image of `facegear basins`: the plane of initial conditions, each cell coloured by
//! the attractor its start ended on, each attractor's section points drawn on top, and a legend
//! with every attractor's class and basin fraction.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::figures::{font_px, rgb, ticks_for, titled, INK};
use super::render::{de, render, Figure, Format, FAMILY};
use super::PlotError;

/// Default size (width, height) in pixels of [`basin_figure`].
pub const BASIN_SIZE: (u32, u32) = (1500, 1100);

/// Colours of the attractors in id order (then repeated lighter); `diverged` is black and
/// `unclassified` grey whatever its id.
const ATTRACTOR_COLOURS: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [188, 189, 34],
    [23, 190, 207],
    [255, 187, 120],
];

/// Width of the legend column.
const LEGEND_WIDTH: u32 = 380;

/// One attractor of the figure.
#[derive(Debug, Clone, Default)]
pub struct BasinAttractor {
    /// Its class (`period-1`, `chaotic`, `diverged`, …).
    pub class: String,
    /// Its legend text (id, class, basin fraction).
    pub label: String,
    /// Its section points in the plane's two states.
    pub points: Vec<(f64, f64)>,
}

/// Data of a basin image.
#[derive(Debug, Clone, Default)]
pub struct BasinFigure {
    /// Title.
    pub title: String,
    /// Label of the x axis (the first state).
    pub x_label: String,
    /// Label of the y axis (the second state).
    pub y_label: String,
    /// The plane's extent along x.
    pub x_range: (f64, f64),
    /// The plane's extent along y.
    pub y_range: (f64, f64),
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// The attractor of every cell, row-major (`iy · nx + ix`).
    pub cells: Vec<u32>,
    /// The attractors, by id.
    pub attractors: Vec<BasinAttractor>,
}

/// The colour of attractor `id` of class `class`.
pub fn attractor_colour(id: usize, class: &str) -> [u8; 3] {
    match class {
        "diverged" => [0, 0, 0],
        "unclassified" => [150, 150, 150],
        _ => {
            let c = ATTRACTOR_COLOURS[id % ATTRACTOR_COLOURS.len()];
            let round = (id / ATTRACTOR_COLOURS.len()) as f64;
            c.map(|v| (f64::from(v) + (255.0 - f64::from(v)) * (0.35 * round).min(0.8)) as u8)
        }
    }
}

/// The basin image in `format` at `size` (default [`BASIN_SIZE`]).
pub fn basin_figure(
    fig: &BasinFigure,
    format: Format,
    size: (u32, u32),
) -> Result<Vec<u8>, PlotError> {
    if fig.cells.len() != fig.nx * fig.ny {
        return Err(PlotError::LengthMismatch {
            what: "cells",
            expected: fig.nx * fig.ny,
            got: fig.cells.len(),
        });
    }
    render(fig, size, format)
}

/// `lo..hi` widened to hold every value of `extra`, with a margin when it had to widen.
fn covering(lo: f64, hi: f64, extra: impl Iterator<Item = f64>) -> Range<f64> {
    let (mut a, mut b) = (lo, hi);
    for v in extra.filter(|v| v.is_finite()) {
        a = a.min(v);
        b = b.max(v);
    }
    let pad = 0.03 * (b - a);
    (if a < lo { a - pad } else { lo })..(if b > hi { b + pad } else { hi })
}

impl Figure for BasinFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let (w, h) = root.dim_in_pixel();
        let body = titled(root, &self.title, None)?;
        let fs = font_px(h.min(1200), 19.0);
        let legend_w = (f64::from(LEGEND_WIDTH) * fs / 19.0) as u32;
        let (plot, legend) = body.split_horizontally(w.saturating_sub(legend_w));
        let (x0, x1) = self.x_range;
        let (y0, y1) = self.y_range;
        let xr =
            covering(x0, x1, self.attractors.iter().flat_map(|a| a.points.iter().map(|p| p.0)));
        let yr =
            covering(y0, y1, self.attractors.iter().flat_map(|a| a.points.iter().map(|p| p.1)));
        let mut b = ChartBuilder::on(&plot);
        b.margin((fs * 0.6) as u32)
            .x_label_area_size((fs * 2.6) as u32)
            .y_label_area_size((fs * 4.4) as u32);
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
        let colour = |id: u32| {
            let class = self.attractors.get(id as usize).map_or("unclassified", |a| &a.class);
            attractor_colour(id as usize, class)
        };
        // One rectangle per run of equal cells in a row (small SVG files for large grids).
        let (dx, dy) = ((x1 - x0) / self.nx.max(1) as f64, (y1 - y0) / self.ny.max(1) as f64);
        let mut rects = Vec::new();
        for iy in 0..self.ny {
            let row = &self.cells[iy * self.nx..(iy + 1) * self.nx];
            let mut start = 0;
            while start < row.len() {
                let id = row[start];
                let end =
                    row[start..].iter().position(|&c| c != id).map_or(row.len(), |k| start + k);
                let (ya, yb) = (y0 + iy as f64 * dy, y0 + (iy + 1) as f64 * dy);
                let (xa, xb) = (x0 + start as f64 * dx, x0 + end as f64 * dx);
                rects.push(Rectangle::new([(xa, ya), (xb, yb)], rgb(colour(id)).filled()));
                start = end;
            }
        }
        chart.draw_series(rects).map_err(de)?;
        chart
            .draw_series(std::iter::once(Rectangle::new([(x0, y0), (x1, y1)], INK.stroke_width(1))))
            .map_err(de)?;
        // Each point in its attractor's colour in a black ring on a white halo, so that it
        // shows on any basin; the few points of an orbit larger than a set's many.
        let base = (fs * 0.3).max(3.0);
        for (id, a) in self.attractors.iter().enumerate() {
            let fill = rgb(attractor_colour(id, &a.class));
            let r = if a.points.len() <= 32 { (1.6 * base) as i32 } else { base as i32 };
            let pts: Vec<(f64, f64)> =
                a.points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, r + 3, WHITE.filled())))
                .map_err(de)?;
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, r + 1, INK.filled())))
                .map_err(de)?;
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, r - 1, fill.filled())))
                .map_err(de)?;
        }
        draw_legend(&legend, &self.attractors, fs)
    }
}

/// The legend: a heading, one patch and label per attractor, and the marker of section points.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    attractors: &[BasinAttractor],
    fs: f64,
) -> Result<(), PlotError> {
    let row = (fs * 1.5) as i32;
    let (x, s) = (10, (fs * 0.45) as i32);
    let mut y = (fs * 1.2) as i32;
    let font = (FAMILY, fs * 0.9).into_font().color(&INK).pos(Pos::new(HPos::Left, VPos::Center));
    area.draw(&Text::new("attractor: class, basin", (x, y), font.clone())).map_err(de)?;
    y += row;
    for (id, a) in attractors.iter().enumerate() {
        let c = attractor_colour(id, &a.class);
        area.draw(&Rectangle::new([(x, y - s), (x + 2 * s, y + s)], rgb(c).filled()))
            .map_err(de)?;
        area.draw(&Rectangle::new([(x, y - s), (x + 2 * s, y + s)], INK.stroke_width(1)))
            .map_err(de)?;
        area.draw(&Text::new(a.label.clone(), (x + 2 * s + 12, y), font.clone())).map_err(de)?;
        y += row;
    }
    y += row / 2;
    let r = (fs * 0.3).max(3.0) as i32;
    area.draw(&Circle::new((x + s, y), r + 1, INK.filled())).map_err(de)?;
    area.draw(&Circle::new((x + s, y), r - 1, WHITE.filled())).map_err(de)?;
    area.draw(&Text::new("section points (τ = kT), in", (x + 2 * s + 12, y), font.clone()))
        .map_err(de)?;
    area.draw(&Text::new("their attractor's colour", (x + 2 * s + 12, y + row), font))
        .map_err(de)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn figure() -> BasinFigure {
        BasinFigure {
            title: "basins".into(),
            x_label: "lam".into(),
            y_label: "dlam".into(),
            x_range: (-1.0, 1.0),
            y_range: (-2.0, 2.0),
            nx: 4,
            ny: 3,
            cells: vec![0, 0, 1, 1, 0, 1, 1, 1, 0, 0, 0, 2],
            attractors: vec![
                BasinAttractor {
                    class: "period-1".into(),
                    label: "0: period-1, 50 %".into(),
                    points: vec![(0.1, 0.2)],
                },
                BasinAttractor {
                    class: "period-1".into(),
                    label: "1: period-1, 41.7 %".into(),
                    // Outside the plane: the axes widen to show it.
                    points: vec![(1.5, -0.5), (0.3, 0.1)],
                },
                BasinAttractor {
                    class: "diverged".into(),
                    label: "2: diverged".into(),
                    points: vec![],
                },
            ],
        }
    }

    #[test]
    fn a_basin_image_renders_in_both_formats() {
        let png = basin_figure(&figure(), Format::Png, (600, 400)).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let svg =
            String::from_utf8(basin_figure(&figure(), Format::Svg, (600, 400)).unwrap()).unwrap();
        assert!(svg.contains("<svg") && svg.contains("41.7 %"));
        let mut bad = figure();
        bad.cells.pop();
        assert!(matches!(
            basin_figure(&bad, Format::Png, (600, 400)),
            Err(PlotError::LengthMismatch { .. })
        ));
    }

    #[test]
    fn attractors_of_one_class_get_distinct_colours() {
        let c: Vec<[u8; 3]> = (0..12).map(|i| attractor_colour(i, "period-1")).collect();
        for i in 0..c.len() {
            for j in 0..i {
                assert_ne!(c[i], c[j], "{i} vs {j}");
            }
        }
        assert_eq!(attractor_colour(3, "diverged"), [0, 0, 0]);
    }
}
