//! Figure tests: render synthetic data, decode the PNG, check size and coloured pixels; the SVG
//! of each figure parses as XML.

use super::palette::{class_colour, contact_colour};
use super::*;
use std::collections::BTreeSet;
use std::f64::consts::PI;

/// Asserts that `bytes` is a well-formed XML document with an `svg` root.
pub(super) fn well_formed(bytes: &[u8]) {
    let text = std::str::from_utf8(bytes).expect("SVG is UTF-8");
    let doc = roxmltree::Document::parse(text).unwrap_or_else(|e| panic!("SVG is not XML: {e}"));
    assert_eq!(doc.root_element().tag_name().name(), "svg");
}

fn map(title: &str, cells: Vec<RegimeCell>) -> RegimeMapFigure {
    RegimeMapFigure {
        title: title.into(),
        x_label: "ω_h".into(),
        y_label: "backlash b".into(),
        note: None,
        colouring: MapColouring::Class,
        cells,
        marks: Vec::new(),
        lines: Vec::new(),
    }
}

fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn at(img: &(u32, u32, Vec<u8>), x: i32, y: i32) -> [u8; 3] {
    let i = ((y as u32 * img.0 + x as u32) * 3) as usize;
    [img.2[i], img.2[i + 1], img.2[i + 2]]
}

/// Pixels of exactly colour `c` in the rectangle.
fn count(
    img: &(u32, u32, Vec<u8>),
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
    pred: impl Fn([u8; 3]) -> bool,
) -> usize {
    (y0..y1)
        .flat_map(|y| (x0..x1).map(move |x| (x, y)))
        .filter(|&(x, y)| pred(at(img, x, y)))
        .count()
}

fn dark(c: [u8; 3]) -> bool {
    c.iter().all(|&v| v < 80)
}

fn write_debug(name: &str, bytes: &[u8]) {
    if let Ok(dir) = std::env::var("PLOT_DEBUG_DIR") {
        let _ = std::fs::write(format!("{dir}/{name}"), bytes);
    }
}

pub(super) fn synthetic_response() -> ResponseFigure {
    let omega = 1.22;
    let period = 2.0 * PI / omega;
    let n = 3000;
    let t_end = 10.0 * period;
    let tau: Vec<f64> = (0..n).map(|i| t_end * i as f64 / (n - 1) as f64).collect();
    // A period-2-like signal: fundamental plus a subharmonic.
    let lam: Vec<f64> =
        tau.iter().map(|&t| 3.0 * (omega * t).cos() + 1.2 * (0.5 * omega * t).sin()).collect();
    let dlam: Vec<f64> = tau
        .iter()
        .map(|&t| -3.0 * omega * (omega * t).sin() + 0.6 * omega * (0.5 * omega * t).cos())
        .collect();
    let ddlam: Vec<f64> = tau
        .iter()
        .map(|&t| {
            -3.0 * omega * omega * (omega * t).cos() - 0.3 * omega * omega * (0.5 * omega * t).sin()
        })
        .collect();
    // Section points on a closed curve, as for a quasi-periodic response.
    let poincare_lam: Vec<f64> = (0..60).map(|k| 2.0 + 1.5 * (k as f64 * 2.4).cos()).collect();
    let poincare_dlam: Vec<f64> = (0..60).map(|k| 0.7 * (k as f64 * 2.4).sin()).collect();
    ResponseFigure {
        omega,
        backlash: Some(2.893),
        class: "period-2".into(),
        lle: Some(-0.0173),
        tau,
        lam,
        dlam,
        ddlam,
        history_periods: Some(4.0),
        poincare_lam,
        poincare_dlam,
        spectrum_freq: vec![0.5, 1.0, 1.5, 2.0, 3.0],
        spectrum_amp: vec![1.2, 3.0, 0.2, 0.4, 0.1],
        spectrum_max_freq: 4.0,
    }
}

#[test]
fn response_figure_decodes_with_title_and_curves() {
    let fig = synthetic_response();
    let bytes = response_figure(&fig, Format::Png, RESPONSE_SIZE).unwrap();
    write_debug("response.png", &bytes);
    let img = decode(&bytes);
    assert_eq!((img.0, img.1), RESPONSE_SIZE);
    // Title band: dark text in the middle, white in the corner.
    assert!(count(&img, 400, 5, 1400, 65, dark) > 500);
    assert_eq!(at(&img, 2, 2), [255, 255, 255]);
    // Every panel has curve-coloured pixels (blue) and panel (e) red section dots.
    let blue = |c: [u8; 3]| c == [31, 119, 180];
    let red = |c: [u8; 3]| c == [214, 39, 40];
    for i in 0..6 {
        let (x0, y0) = ((i % 3) * 600, 70 + (i / 3) * 515);
        if i != 4 {
            assert!(count(&img, x0, y0, x0 + 600, y0 + 515, blue) > 100, "panel {i}");
        }
    }
    assert!(count(&img, 1200, 590, 1800, 1100, red) == 0);
    assert!(count(&img, 600, 590, 1200, 1100, red) > 100);
    well_formed(&response_figure(&fig, Format::Svg, RESPONSE_SIZE).unwrap());
}

/// The positions of the dashed ±b lines of a response SVG: ('h', y) for horizontal ones,
/// ('v', x) for vertical ones.
fn backlash_lines(svg: &str) -> BTreeSet<(char, i64)> {
    let mut out = BTreeSet::new();
    for tag in svg.split("<polyline").skip(1) {
        let tag = &tag[..tag.find("/>").unwrap_or(tag.len())];
        if !tag.contains("stroke=\"#6E6E6E\"") {
            continue;
        }
        let pts = tag.split("points=\"").nth(1).unwrap().split('"').next().unwrap();
        let xy: Vec<(i64, i64)> = pts
            .split_whitespace()
            .map(|p| {
                let (x, y) = p.split_once(',').unwrap();
                (x.parse().unwrap(), y.parse().unwrap())
            })
            .collect();
        if xy.len() == 2 && xy[0].1 == xy[1].1 {
            out.insert(('h', xy[0].1));
        } else if xy.len() == 2 && xy[0].0 == xy[1].0 {
            out.insert(('v', xy[0].0));
        }
    }
    out
}

/// λ = ±b is drawn only where it lies inside a panel's range: outside, it used to be drawn on
/// the panel's edge (the chaotic ω_h = 2.05 response showed a dashed "line" at λ ≈ 1.45).
#[test]
fn backlash_lines_only_inside_the_panel_range() {
    let fig = synthetic_response();
    let svg =
        String::from_utf8(response_figure(&fig, Format::Svg, RESPONSE_SIZE).unwrap()).unwrap();
    // λ spans about ±4.2: both lines on (a) and (d); the section points span 0.5–3.5: +b only.
    assert_eq!(backlash_lines(&svg).len(), 5, "{:?}", backlash_lines(&svg));
    let mut high = synthetic_response();
    high.lam.iter_mut().for_each(|l| *l += 5.0);
    let svg =
        String::from_utf8(response_figure(&high, Format::Svg, RESPONSE_SIZE).unwrap()).unwrap();
    // λ in 0.8–9.2: only +b on (a), (d) and (e).
    let lines = backlash_lines(&svg);
    assert_eq!(lines.len(), 3, "{lines:?}");
    assert_eq!(lines.iter().filter(|l| l.0 == 'h').count(), 1, "{lines:?}");
}

#[test]
fn response_period1_section_point_sits_mid_panel() {
    let mut fig = synthetic_response();
    fig.class = "period-1".into();
    fig.backlash = None;
    fig.lle = None;
    // One section point repeated, with rounding-level noise.
    fig.poincare_lam = (0..300).map(|k| 2.5 + 1e-15 * k as f64).collect();
    fig.poincare_dlam = vec![-0.4; 300];
    let bytes = response_figure(&fig, Format::Png, RESPONSE_SIZE).unwrap();
    write_debug("response_p1.png", &bytes);
    let img = decode(&bytes);
    let red = |c: [u8; 3]| c == [214, 39, 40];
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for y in 590..1100 {
        for x in 600..1200 {
            if red(at(&img, x, y)) {
                sx += f64::from(x);
                sy += f64::from(y);
                n += 1.0;
            }
        }
    }
    assert!(n > 10.0 && n < 100.0, "{n}");
    // The panel's plot area spans roughly x 700..1190, y 630..1035: the dot is near its middle.
    let (cx, cy) = (sx / n, sy / n);
    assert!((880.0..1010.0).contains(&cx) && (760.0..900.0).contains(&cy), "({cx}, {cy})");
}

/// A settled period-1 orbit whose section points drift by 1e-4 (ω_h = 1.03 of the README) is
/// one compact dot in panel (e), not a cloud spread over the panel by a 1e-4-wide range (whose
/// 4-digit tick labels all read the same).
#[test]
fn response_period1_drift_stays_one_dot() {
    let mut fig = synthetic_response();
    fig.class = "period-1".into();
    fig.backlash = None;
    fig.poincare_lam = (0..30).map(|k| 3.0822 + 1e-5 * f64::from(k)).collect();
    fig.poincare_dlam = (0..30).map(|k| 1.7630 - 3e-6 * f64::from(k)).collect();
    let img = decode(&response_figure(&fig, Format::Png, RESPONSE_SIZE).unwrap());
    let red = |c: [u8; 3]| c == [214, 39, 40];
    let (mut x0, mut x1, mut y0, mut y1) = (i32::MAX, 0, i32::MAX, 0);
    for y in 590..1100 {
        for x in 600..1200 {
            if red(at(&img, x, y)) {
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
            }
        }
    }
    assert!(x1 > 0, "no section dots");
    assert!(x1 - x0 < 30 && y1 - y0 < 30, "dots spread over {}x{} px", x1 - x0, y1 - y0);
}

#[test]
fn response_rejects_mismatched_arrays() {
    let mut fig = synthetic_response();
    fig.dlam.pop();
    assert!(matches!(
        response_figure(&fig, Format::Png, RESPONSE_SIZE),
        Err(PlotError::LengthMismatch { expected: 3000, got: 2999, .. })
    ));
}

#[test]
fn response_with_empty_data_still_renders() {
    let bytes = response_figure(
        &ResponseFigure { omega: 1.0, class: "diverged".into(), ..Default::default() },
        Format::Png,
        RESPONSE_SIZE,
    )
    .unwrap();
    let img = decode(&bytes);
    assert_eq!((img.0, img.1), RESPONSE_SIZE);
}

fn bif_job(omega: f64, class: &str, lam: Vec<f64>) -> BifurcationJob {
    BifurcationJob { x: omega, class: class.into(), values: lam, lle: Some(-0.01) }
}

fn bif(
    title: &str,
    primary: BifurcationSeries,
    secondary: Option<BifurcationSeries>,
) -> BifurcationFigure {
    BifurcationFigure {
        title: title.into(),
        x_label: "ω_h".into(),
        y_label: "λ at the Poincaré section".into(),
        note: None,
        primary,
        secondary,
        marks: Vec::new(),
        coexisting: Vec::new(),
    }
}

/// The text of every `<text>` element of an SVG, trimmed (plotters puts it on a line of its own).
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| Some(t[t.find('>')? + 1..t.find("</text>")?].trim().to_string()))
        .collect()
}

/// issue 15: located bifurcations are marked on the diagram's axis with their short labels.
#[test]
fn bifurcation_marks_are_drawn_with_their_labels() {
    let jobs = (0..20)
        .map(|i| BifurcationJob {
            x: 1.0 + 0.01 * f64::from(i),
            class: if i < 10 { "period-1".into() } else { "period-2".into() },
            values: vec![0.5, if i < 10 { 0.5 } else { 0.7 }],
            lle: Some(-0.01),
        })
        .collect();
    let mut fig = bif("marks", BifurcationSeries { label: "up".into(), jobs }, None);
    let plain =
        String::from_utf8(bifurcation_figure(&fig, Format::Svg, (800, 600)).unwrap()).unwrap();
    fig.marks =
        vec![AxisMark { x: 1.095, label: "PD".into() }, AxisMark { x: 1.097, label: "G".into() }];
    let svg =
        String::from_utf8(bifurcation_figure(&fig, Format::Svg, (800, 600)).unwrap()).unwrap();
    let labels = svg_texts(&svg);
    assert!(labels.iter().any(|t| t == "PD") && labels.iter().any(|t| t == "G"), "{labels:?}");
    assert!(!svg_texts(&plain).iter().any(|t| t == "PD"));
    assert!(!bifurcation_figure(&fig, Format::Png, (800, 600)).unwrap().is_empty());
}

#[test]
fn bifurcation_dot_at_known_coordinate_has_class_colour() {
    // Frame the data with two corner jobs so the mapping is known: x in [0, 2], y in [−1, 1] padded.
    let mut jobs = vec![bif_job(0.0, "period-1", vec![1.0]), bif_job(2.0, "period-1", vec![-1.0])];
    jobs.push(bif_job(1.0, "chaotic", vec![0.0]));
    let fig = bif(
        "bifurcation diagram, synthetic test",
        BifurcationSeries { label: "up".into(), jobs },
        None,
    );
    let bytes = bifurcation_figure(&fig, Format::Png, BIFURCATION_SIZE).unwrap();
    write_debug("bif_known.png", &bytes);
    let img = decode(&bytes);
    assert_eq!((img.0, img.1), BIFURCATION_SIZE);
    // Find the chaotic-red dot; it must sit midway between the two blue ones.
    let red = class_colour("chaotic");
    let blue = class_colour("period-1");
    let find = |c: [u8; 3]| {
        let mut pts = Vec::new();
        for y in 0..img.1 as i32 {
            for x in 0..img.0 as i32 {
                if at(&img, x, y) == c {
                    pts.push((x, y));
                }
            }
        }
        pts
    };
    let reds = find(red);
    let blues = find(blue);
    // Legend swatches (top right) are also coloured; the data (1, 0), (0, 1), (2, −1) is not there.
    let in_legend = |p: &(i32, i32)| p.0 > img.0 as i32 - 300 && p.1 < 300;
    let reds: Vec<_> = reds.into_iter().filter(|p| !in_legend(p)).collect();
    let blues: Vec<_> = blues.into_iter().filter(|p| !in_legend(p)).collect();
    assert!(!reds.is_empty() && blues.len() >= 2, "{reds:?} {blues:?}");
    let mean = |v: &[(i32, i32)]| {
        (
            v.iter().map(|p| f64::from(p.0)).sum::<f64>() / v.len() as f64,
            v.iter().map(|p| f64::from(p.1)).sum::<f64>() / v.len() as f64,
        )
    };
    let (rx, ry) = mean(&reds);
    let (bx, by) = mean(&blues);
    assert!(
        (rx - bx).abs() <= 1.5 && (ry - by).abs() <= 1.5,
        "red ({rx},{ry}) blue mean ({bx},{by})"
    );
    // Title is dark.
    assert!(count(&img, 300, 10, 1300, 56, dark) > 300);
}

/// A logistic-map cascade standing in for a sweep: period doubling into chaos, classes by count.
fn cascade(n_jobs: usize, per_job: usize, shift: f64) -> Vec<BifurcationJob> {
    (0..n_jobs)
        .map(|i| {
            let w = 0.5 + 2.0 * i as f64 / n_jobs as f64;
            let r = 2.8 + 1.2 * ((w - 0.5) / 2.0) + shift;
            let r = r.min(4.0);
            let mut x: f64 = 0.3;
            for _ in 0..500 {
                x = r * x * (1.0 - x);
            }
            let lam: Vec<f64> = (0..per_job)
                .map(|_| {
                    x = r * x * (1.0 - x);
                    4.0 * x - 2.0
                })
                .collect();
            let mut distinct: Vec<i64> = lam.iter().map(|l| (l * 1e4).round() as i64).collect();
            distinct.sort_unstable();
            distinct.dedup();
            let class = match distinct.len() {
                1 => "period-1".to_string(),
                n if n <= 16 => format!("period-{n}"),
                n if n < per_job / 2 => "quasi-periodic".to_string(),
                _ => "chaotic".to_string(),
            };
            bif_job(w, &class, lam)
        })
        .collect()
}

#[test]
fn bifurcation_half_million_points_render() {
    let jobs = cascade(2000, 125, 0.0);
    let down = cascade(2000, 125, -0.02);
    let fig = bif(
        "synthetic",
        BifurcationSeries { label: "up".into(), jobs },
        Some(BifurcationSeries { label: "down".into(), jobs: down }),
    );
    // Speed is measured by the benchmarks, not asserted here (the machine is shared).
    let bytes = bifurcation_figure(&fig, Format::Png, BIFURCATION_SIZE).unwrap();
    write_debug("bifurcation.png", &bytes);
    let img = decode(&bytes);
    assert_eq!((img.0, img.1), BIFURCATION_SIZE);
    // The SVG draws one marker per pixel bucket, not one per point: it stays a few MB.
    let svg = bifurcation_figure(&fig, Format::Svg, BIFURCATION_SIZE).unwrap();
    write_debug("bifurcation.svg", &svg);
    assert!(svg.len() < 40_000_000, "{} bytes", svg.len());
    well_formed(&svg);
}

#[test]
fn regime_maps_draw_bifurcation_points_one_colour_per_type() {
    let mut cells = Vec::new();
    for b in [0.5, 1.0, 1.5, 2.0] {
        for w in [1.0, 1.1, 1.2, 1.3] {
            cells.push(RegimeCell { x: w, y: b, category: "period-1".into() });
        }
    }
    let mut fig = map("marks", cells);
    let plain = regime_map_figure(&fig, Format::Png, REGIME_MAP_SIZE).unwrap();
    let mark = |x, y, kind: &str, located| MapMark { x, y, kind: kind.into(), located };
    fig.marks = vec![
        mark(1.05, 0.5, "neimark-sacker", true),
        mark(1.07, 1.0, "neimark-sacker", true),
        mark(1.09, 1.5, "neimark-sacker", false),
        mark(1.25, 2.0, "period-doubling", true),
    ];
    let bytes = regime_map_figure(&fig, Format::Png, REGIME_MAP_SIZE).unwrap();
    write_debug("regime-marks.png", &bytes);
    let (w, h) = REGIME_MAP_SIZE;
    let yellow = |c: [u8; 3]| c == super::palette::mark_colour("neimark-sacker");
    let plot_w = w as i32 - 265;
    let before = count(&decode(&plain), 0, 0, plot_w, h as i32, yellow);
    let after = count(&decode(&bytes), 0, 0, plot_w, h as i32, yellow);
    assert_eq!(before, 0);
    assert!(after > 3 * 20, "three yellow dots over the map: {after} pixels");
    let svg =
        String::from_utf8(regime_map_figure(&fig, Format::Svg, REGIME_MAP_SIZE).unwrap()).unwrap();
    for label in ["bifurcations", "neimark-sacker (NS)", "period-doubling (PD)", "grid-bracketed"] {
        assert!(svg.contains(label), "legend lacks {label}");
    }
    assert!(!svg.contains("fold (F)"), "only the types present are listed");
}

#[test]
fn regime_map_cells_have_class_colours_and_nonuniform_edges() {
    let omegas = [0.8, 1.0, 1.22, 2.05];
    let bs = [0.5, 1.0, 3.0];
    let mut cells = Vec::new();
    for (j, &b) in bs.iter().enumerate() {
        for (i, &w) in omegas.iter().enumerate() {
            let class = match (i + j) % 4 {
                0 => "period-1",
                1 => "period-2",
                2 => "chaotic",
                _ => "quasi-periodic",
            };
            if !(i == 3 && j == 2) {
                cells.push(RegimeCell { x: w, y: b, category: class.into() });
            }
        }
    }
    let fig = map("regime map, synthetic grid", cells);
    let bytes = regime_map_figure(&fig, Format::Png, REGIME_MAP_SIZE).unwrap();
    write_debug("regime.png", &bytes);
    let img = decode(&bytes);
    assert_eq!((img.0, img.1), REGIME_MAP_SIZE);
    assert!(count(&img, 300, 10, 1200, 56, dark) > 200);
    // Big (ω = 2.05) cells dominate: x edges 0.7, 0.9, 1.11, 1.635, 2.465 → the last column is the
    // widest. Count class colours per column at the bottom row (b = 0.5 cells).
    let (w, h) = REGIME_MAP_SIZE;
    let row_y = h as i32 - 140;
    let mut runs: Vec<([u8; 3], i32)> = Vec::new();
    for x in 0..w as i32 - 265 {
        let c = at(&img, x, row_y);
        match runs.last_mut() {
            Some((pc, n)) if *pc == c => *n += 1,
            _ => runs.push((c, 1)),
        }
    }
    let coloured: Vec<_> =
        runs.into_iter().filter(|(c, n)| *n > 20 && *c != [255, 255, 255]).collect();
    let names: Vec<[u8; 3]> = coloured.iter().map(|r| r.0).collect();
    assert_eq!(
        names,
        [
            class_colour("period-1"),
            class_colour("period-2"),
            class_colour("chaotic"),
            class_colour("quasi-periodic")
        ],
        "{coloured:?}"
    );
    let widths: Vec<f64> = coloured.iter().map(|r| f64::from(r.1)).collect();
    let total: f64 = widths.iter().sum();
    let expect = [0.2, 0.21, 0.525, 0.83].map(|d| d / 1.765);
    for (got, want) in widths.iter().zip(expect) {
        assert!((got / total - want).abs() < 0.015, "{widths:?}");
    }
}

#[test]
fn non_finite_and_extreme_values_do_not_panic() {
    let mut fig = synthetic_response();
    fig.lam[10] = f64::NAN;
    fig.dlam[20] = f64::INFINITY;
    fig.ddlam[30] = -1e300;
    fig.poincare_lam[0] = f64::NAN;
    fig.spectrum_amp[1] = f64::INFINITY;
    fig.lle = Some(f64::NAN);
    assert!(response_figure(&fig, Format::Png, RESPONSE_SIZE).is_ok());
    assert!(response_figure(&fig, Format::Svg, RESPONSE_SIZE).is_ok());

    let jobs = vec![
        bif_job(f64::NAN, "chaotic", vec![1.0]),
        bif_job(1.0, "diverged", vec![f64::INFINITY, -1e300, 1e300, f64::NAN]),
        bif_job(1.1, "period-1", vec![0.5]),
    ];
    let fig = bif(
        "edge",
        BifurcationSeries { label: "up".into(), jobs },
        Some(BifurcationSeries::default()),
    );
    for format in [Format::Png, Format::Svg] {
        assert!(bifurcation_figure(&fig, format, BIFURCATION_SIZE).is_ok());
    }

    let cells = vec![
        RegimeCell { x: 1.0, y: 1.0, category: "period-1".into() },
        RegimeCell { x: f64::NAN, y: 1.0, category: "chaotic".into() },
    ];
    let img = decode(&regime_map_figure(&map("one", cells), Format::Png, REGIME_MAP_SIZE).unwrap());
    assert_eq!((img.0, img.1), REGIME_MAP_SIZE);
    for format in [Format::Png, Format::Svg] {
        assert!(regime_map_figure(&RegimeMapFigure::default(), format, REGIME_MAP_SIZE).is_ok());
        assert!(bifurcation_figure(&BifurcationFigure::default(), format, BIFURCATION_SIZE).is_ok());
        assert!(curve_figure(&CurveFigure::default(), format, CURVE_SIZE).is_ok());
    }
    assert!(matches!(
        curve_figure(&CurveFigure::default(), Format::Png, (0, 10)),
        Err(PlotError::InvalidSize { .. })
    ));
}

#[test]
fn curve_figure_overlays_up_and_down_and_says_partial() {
    let up: Vec<(f64, f64)> =
        (0..40).map(|i| (0.5 + 0.05 * f64::from(i), f64::from(i % 7))).collect();
    let down: Vec<(f64, f64)> = up.iter().map(|&(x, y)| (x, y + 0.5)).collect();
    let fig = CurveFigure {
        title: "curves".into(),
        x_label: "ω_h".into(),
        note: Some("partial: 40 of 80 jobs".into()),
        panels: vec![
            CurvePanel {
                y_label: "lam_pp".into(),
                series: vec![
                    CurveSeries { label: "up".into(), points: up.clone() },
                    CurveSeries { label: "down".into(), points: down },
                ],
            },
            CurvePanel {
                y_label: "dlf".into(),
                series: vec![CurveSeries { label: "up".into(), points: up }],
            },
        ],
    };
    let bytes = curve_figure(&fig, Format::Png, CURVE_SIZE).unwrap();
    write_debug("curves.png", &bytes);
    let img = decode(&bytes);
    assert_eq!((img.0, img.1), CURVE_SIZE);
    let (w, h) = CURVE_SIZE;
    let (w, h) = (w as i32, h as i32);
    let blue = |c: [u8; 3]| c == [31, 119, 180];
    let orange = |c: [u8; 3]| c == [255, 127, 14];
    // Top panel: both curves; bottom panel: only the up curve.
    assert!(count(&img, 0, 70, w, h / 2, blue) > 300);
    assert!(count(&img, 0, 70, w, h / 2, orange) > 300);
    assert!(count(&img, 0, h / 2 + 40, w, h, blue) > 300);
    assert_eq!(count(&img, 0, h / 2 + 40, w, h, orange), 0);
    // The partial note: red text at the top left.
    let red = |c: [u8; 3]| c[0] > 150 && c[1] < 90 && c[2] < 90;
    assert!(count(&img, 0, 0, 500, 60, red) > 50);
    assert_eq!(count(&img, 0, 60, w, h, red), 0);
    well_formed(&curve_figure(&fig, Format::Svg, CURVE_SIZE).unwrap());
}

/// The legend goes to the free corner: with data high at the right end (a jump near the top
/// of the range, as `sweeps/hysteresis.toml` has at ω_h 2.05) it moves to the upper left; with
/// the upper corners full, below.
#[test]
fn curve_legend_takes_the_corner_without_data() {
    use plotters::chart::SeriesLabelPosition as P;
    let (xr, yr) = (0.0..10.0, 0.0..10.0);
    let rising: Vec<(f64, f64)> =
        (0..=100).map(|i| (0.1 * f64::from(i), 0.1 * f64::from(i))).collect();
    assert!(matches!(
        super::figures::legend_corner(rising.iter().copied(), &xr, &yr),
        P::UpperLeft
    ));
    let falling: Vec<(f64, f64)> = rising.iter().map(|&(x, y)| (x, 10.0 - y)).collect();
    assert!(matches!(
        super::figures::legend_corner(falling.iter().copied(), &xr, &yr),
        P::UpperRight
    ));
    let high: Vec<(f64, f64)> = (0..=100).map(|i| (0.1 * f64::from(i), 9.0)).collect();
    assert!(matches!(super::figures::legend_corner(high.iter().copied(), &xr, &yr), P::LowerRight));
    // Drawn: in an SVG of rising up/down curves the legend's labels sit in the left half.
    let down: Vec<(f64, f64)> = rising.iter().map(|&(x, y)| (x, y + 0.3)).collect();
    let fig = CurveFigure {
        title: "legend".into(),
        x_label: "x".into(),
        note: None,
        panels: vec![CurvePanel {
            y_label: "y".into(),
            series: vec![
                CurveSeries { label: "up".into(), points: rising },
                CurveSeries { label: "down".into(), points: down },
            ],
        }],
    };
    let svg = String::from_utf8(curve_figure(&fig, Format::Svg, CURVE_SIZE).unwrap()).unwrap();
    let x_of = |label: &str| -> f64 {
        let at = svg.find(&format!("\n{label}\n")).unwrap_or_else(|| panic!("no {label} label"));
        let open = svg[..at].rfind("<text").unwrap();
        let tag = &svg[open..at];
        let x = tag.split("x=\"").nth(1).unwrap().split('"').next().unwrap();
        x.parse().unwrap()
    };
    let half = f64::from(CURVE_SIZE.0) / 2.0;
    assert!(x_of("down") < half && x_of("up") < half, "legend not at the upper left");
}

#[test]
fn contact_map_uses_contact_colours_and_svg_is_xml() {
    let mut cells = Vec::new();
    for (i, c) in ["no-impact", "single-sided", "double-sided"].iter().enumerate() {
        for j in 0..3 {
            cells.push(RegimeCell { x: i as f64, y: f64::from(j), category: (*c).into() });
        }
    }
    let mut fig = map("contact", cells);
    fig.colouring = MapColouring::Contact;
    let img = decode(&regime_map_figure(&fig, Format::Png, REGIME_MAP_SIZE).unwrap());
    let (w, h) = REGIME_MAP_SIZE;
    for c in ["no-impact", "single-sided", "double-sided"] {
        let col = contact_colour(c);
        assert!(count(&img, 0, 0, w as i32, h as i32, |p| p == col) > 10_000, "{c}");
    }
    assert_eq!(count(&img, 0, 0, w as i32, h as i32, |p| p == class_colour("period-1")), 0);
    let svg = regime_map_figure(&fig, Format::Svg, REGIME_MAP_SIZE).unwrap();
    well_formed(&svg);
    let text = String::from_utf8(svg).unwrap();
    assert!(text.contains("double-sided") && text.contains("contact"));
}

#[test]
fn curves_break_at_gaps_of_the_axis() {
    let pts: Vec<(f64, f64)> =
        [1.0, 1.01, 1.02, 1.03, 2.0, 2.01, 2.02].iter().map(|&x| (x, 1.0)).collect();
    let segs = super::figures::split_at_gaps(&pts);
    assert_eq!(segs.iter().map(Vec::len).collect::<Vec<_>>(), [4, 3]);
    assert_eq!(super::figures::split_at_gaps(&[]).len(), 0);
}

/// Tick labels of a narrow axis read differently from each other; on an ordinary axis they are
/// `tick`'s 4 significant digits (the two-parameter figure over ω_h 1.00547–1.00585 read
/// "1.006" at all of its 8 ticks).
#[test]
fn ticks_of_a_narrow_axis_are_distinct_and_ordinary_ticks_unchanged() {
    use super::figures::{tick, ticks_for};
    let narrow = ticks_for(&(1.00547..1.00585));
    let labels: Vec<String> = (0..8).map(|i| narrow(&(1.0055 + 4e-5 * f64::from(i)))).collect();
    let distinct: BTreeSet<&String> = labels.iter().collect();
    assert_eq!(distinct.len(), labels.len(), "{labels:?}");
    assert_eq!(labels[0], "1.0055");
    let ordinary = ticks_for(&(0.0..3.0));
    for v in [0.0, 0.5, 1.25, 2.5, 3.0, 1e-13] {
        assert_eq!(ordinary(&v), tick(&v));
    }
    let wide = ticks_for(&(-2000.0..2000.0));
    assert_eq!(wide(&1500.0), tick(&1500.0));
}
