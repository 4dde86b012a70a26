//! The stability chart of `facegear stability`: the ω_h × parameter cells shaded by stability
//! and instability type (flip, fold, torus), the located boundaries joined line to line into
//! curves — the regime map's figure ([`super::regime_map_figure`]) with the stability palette.

use std::path::{Path, PathBuf};

use super::figures::{MapColouring, MapLine, RegimeCell, RegimeMapFigure, REGIME_MAP_SIZE};
use super::{regime_map_figure, Format};
use crate::dataset::stability::{read_boundaries, read_cells, BoundaryRow, CellRow};

/// The chart's file stem in the dataset directory (`stability.png`, `stability.svg`).
pub const CHART_STEM: &str = "stability";

/// The bifurcation type (a mark colour of the regime map) a boundary's instability draws as.
fn mark_kind(kind: &str) -> &'static str {
    match kind {
        "flip" => "period-doubling",
        "fold" => "fold",
        _ => "neimark-sacker",
    }
}

/// The cell category of a row: `stable`, its critical type, or `failed`.
fn category(c: &CellRow) -> String {
    match (&c.rho, &c.critical) {
        (None, _) => "failed".into(),
        (Some(_), None) => "stable".into(),
        (Some(_), Some(k)) => k.clone(),
    }
}

/// The boundaries joined into curves: along the parameter axis, each boundary continues the
/// curve of the same type whose last point is on the previous line and nearest in ω_h (one to
/// one, nearest pairs first, at most `reach` apart); any other starts a curve.
pub fn boundary_curves(boundaries: &[BoundaryRow], reach: f64) -> Vec<MapLine> {
    let mut values: Vec<f64> = boundaries.iter().map(|b| b.value).collect();
    values.sort_by(f64::total_cmp);
    values.dedup();
    // Open curves: (kind, points, index of the line of the last point).
    type Open = (String, Vec<(f64, f64)>, usize);
    let mut curves: Vec<Open> = Vec::new();
    for (j, &v) in values.iter().enumerate() {
        let here: Vec<&BoundaryRow> = boundaries.iter().filter(|b| b.value == v).collect();
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (bi, b) in here.iter().enumerate() {
            for (ci, c) in curves.iter().enumerate() {
                let last = c.1.last().map_or(f64::NAN, |p| p.0);
                let d = (last - b.omega).abs();
                if c.2 + 1 == j && c.0 == b.kind && d <= reach {
                    pairs.push((d, bi, ci));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut used_b, mut used_c) = (vec![false; here.len()], vec![false; curves.len()]);
        for (_, bi, ci) in pairs {
            if !used_b[bi] && !used_c[ci] {
                used_b[bi] = true;
                used_c[ci] = true;
                curves[ci].1.push((here[bi].omega, v));
                curves[ci].2 = j;
            }
        }
        for (_, b) in here.iter().enumerate().filter(|(i, _)| !used_b[*i]) {
            curves.push((b.kind.clone(), vec![(b.omega, v)], j));
        }
    }
    curves
        .into_iter()
        .map(|(kind, points, _)| MapLine { kind: mark_kind(&kind).to_string(), points })
        .collect()
}

/// The chart's figure data.
pub fn chart(
    title: &str,
    param: &str,
    cells: &[CellRow],
    boundaries: &[BoundaryRow],
) -> RegimeMapFigure {
    let mut omegas: Vec<f64> = cells.iter().map(|c| c.omega).collect();
    omegas.sort_by(f64::total_cmp);
    omegas.dedup();
    let step = omegas.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
    let reach = if step.is_finite() { 4.0 * step } else { f64::INFINITY };
    RegimeMapFigure {
        title: title.to_string(),
        x_label: "omega_h".into(),
        y_label: param.to_string(),
        note: None,
        colouring: MapColouring::Stability,
        cells: cells
            .iter()
            .map(|c| RegimeCell { x: c.omega, y: c.value, category: category(c) })
            .collect(),
        marks: Vec::new(),
        lines: boundary_curves(boundaries, reach),
    }
}

/// Draws the chart of the stability dataset `dir` into `out/stability.png` and `.svg` (the
/// formats `formats`, at `size`, default [`REGIME_MAP_SIZE`]); returns their paths.
pub fn write_chart(
    dir: &Path,
    out: &Path,
    formats: &[Format],
    size: Option<(u32, u32)>,
) -> anyhow::Result<Vec<PathBuf>> {
    let (param, cells) = read_cells(dir)?;
    let boundaries = read_boundaries(dir)?;
    let m = crate::dataset::read_manifest(dir).unwrap_or_default();
    let name = m["sweep"]["name"].as_str().unwrap_or("stability");
    let mesh = m["resolved"]["stability"]["mesh"].as_str().unwrap_or("?");
    let param = param.unwrap_or_else(|| "parameter".into());
    let fig = chart(&format!("{name}: stability chart ({mesh} mesh)"), &param, &cells, &boundaries);
    std::fs::create_dir_all(out).map_err(|e| anyhow::anyhow!("creating {}: {e}", out.display()))?;
    let mut written = Vec::new();
    for &format in formats {
        let bytes = regime_map_figure(&fig, format, size.unwrap_or(REGIME_MAP_SIZE))?;
        let path = out.join(format!("{CHART_STEM}.{}", format.extension()));
        std::fs::write(&path, bytes)
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(value: f64, omega: f64, kind: &str) -> BoundaryRow {
        BoundaryRow {
            param: "eps".into(),
            value,
            omega,
            kind: kind.into(),
            lo: omega,
            hi: omega,
            ..Default::default()
        }
    }

    #[test]
    fn boundaries_join_into_one_curve_per_edge() {
        // A tongue's two edges widening over three lines, and a fold edge on the last line.
        let rows = vec![
            b(0.1, 1.95, "flip"),
            b(0.1, 2.05, "flip"),
            b(0.2, 1.9, "flip"),
            b(0.2, 2.1, "flip"),
            b(0.3, 1.85, "flip"),
            b(0.3, 2.15, "flip"),
            b(0.3, 1.0, "fold"),
        ];
        let curves = boundary_curves(&rows, 0.2);
        assert_eq!(curves.len(), 3, "{curves:?}");
        let left = curves.iter().find(|c| c.points[0] == (1.95, 0.1)).unwrap();
        assert_eq!(left.points, vec![(1.95, 0.1), (1.9, 0.2), (1.85, 0.3)]);
        assert_eq!(left.kind, "period-doubling");
        assert!(curves.iter().any(|c| c.kind == "fold" && c.points.len() == 1));
        // Too far apart: separate curves.
        assert_eq!(boundary_curves(&rows[..4], 0.01).len(), 4);
    }

    /// A fine chart's SVG draws one rectangle per run of equal cells along ω, not one per cell
    /// (the default chart's 43 821 cells were 3.8 MB of SVG).
    #[test]
    fn equal_cells_along_omega_are_one_rectangle() {
        let cells: Vec<CellRow> = (0..2)
            .flat_map(|j| {
                (0..300).map(move |i| CellRow {
                    omega: 1.0 + 0.01 * f64::from(i),
                    value: f64::from(j),
                    rho: Some(if (100..150).contains(&i) { 1.1 } else { 0.9 }),
                    critical: (100..150).contains(&i).then(|| "flip".to_string()),
                    ..Default::default()
                })
            })
            .collect();
        let fig = chart("t", "eps", &cells, &[]);
        let svg =
            String::from_utf8(regime_map_figure(&fig, Format::Svg, (800, 500)).unwrap()).unwrap();
        let rects = svg.matches("<rect").count();
        assert!(rects < 40, "{rects} rectangles for 2 lines of 3 runs");
    }
}
