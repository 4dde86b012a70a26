//! `facegear plot` and `facegear report` end to end: PNG and SVG figures of a dataset, SVGs that
//! parse as XML and render non-blank in headless Chromium, a self-contained report page that
//! renders without console errors, partial datasets marked and replotted after `--resume`,
//! datasets without `lam`.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::{cannot_check, data, run, scratch, stderr, stdout, sweep_ok};

/// Headless Chromium (Debian's `chromium`, installed by `.ci/run`).
fn chromium() -> PathBuf {
    for c in ["/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"] {
        if Path::new(c).exists() {
            return PathBuf::from(c);
        }
    }
    panic!(
        "these tests render figures in headless Chromium: install it with \
         `apt-get update && apt-get install -y chromium` (.ci/run does)"
    );
}

/// Renders `page` (a local file) headless to a PNG screenshot; returns (PNG bytes, stderr).
pub(crate) fn screenshot(page: &Path, work: &Path) -> (Vec<u8>, String) {
    let profile =
        work.join(format!("chromium-profile-{}", page.file_name().unwrap().to_string_lossy()));
    let _ = std::fs::remove_dir_all(&profile);
    std::fs::create_dir_all(&profile).unwrap();
    let shot = work.join(format!("{}.screenshot.png", page.file_name().unwrap().to_string_lossy()));
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    let o = Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--enable-logging=stderr",
            "--v=0",
            "--window-size=1600,1200",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(&url)
        .output()
        .expect("start chromium");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let bytes = std::fs::read(&shot)
        .unwrap_or_else(|e| panic!("chromium wrote no screenshot of {url} ({e}):\n{err}"));
    (bytes, err)
}

/// Decodes an 8-bit PNG to (width, height, RGB(A) bytes, channels).
fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>, usize) {
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().expect("PNG");
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).expect("PNG frame");
    buf.truncate(info.buffer_size());
    let channels = info.color_type.samples();
    (info.width, info.height, buf, channels)
}

/// Fraction of pixels that are not near-white, and whether more than one non-white colour shows.
pub(crate) fn ink(bytes: &[u8]) -> (f64, bool) {
    let (w, h, buf, ch) = decode(bytes);
    let mut inked = 0usize;
    let mut colours = std::collections::BTreeSet::new();
    for px in buf.chunks(ch) {
        if px[..3].iter().any(|&v| v < 235) {
            inked += 1;
            if colours.len() < 8 {
                colours.insert([px[0] / 32, px[1] / 32, px[2] / 32]);
            }
        }
    }
    (inked as f64 / (f64::from(w) * f64::from(h)), colours.len() > 1)
}

fn well_formed_svg(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{} is not XML: {e}", path.display()));
    assert_eq!(doc.root_element().tag_name().name(), "svg", "{}", path.display());
}

#[test]
fn plot_writes_png_and_svg_that_validate_and_render() {
    let dir = scratch("fig-both");
    let out = dir.join("d");
    sweep_ok(&data("small.toml"), &out, &[]);
    let o = run(&["plot", out.to_str().unwrap(), "--format", "both"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for stem in [
        "bifurcation-b2.0000",
        "bifurcation-b2.8932",
        "frequency-response-b2.0000",
        "frequency-response-b2.8932",
        "regime-map-up",
        "regime-map-down",
        "contact-map-up",
        "contact-map-down",
    ] {
        let png = std::fs::read(out.join(format!("{stem}.png")))
            .unwrap_or_else(|e| panic!("{stem}: {e}"));
        assert_eq!(&png[1..4], b"PNG", "{stem}");
        well_formed_svg(&out.join(format!("{stem}.svg")));
        assert!(stdout(&o).contains(&format!("{stem}.svg")), "{}", stdout(&o));
    }
    // A complete dataset is not marked partial.
    assert!(!stderr(&o).contains("partial"), "{}", stderr(&o));
    // A real renderer draws the SVG: not blank, more than one colour.
    let (shot, err) = screenshot(&out.join("bifurcation-b2.0000.svg"), &dir);
    let (inked, colourful) = ink(&shot);
    assert!(inked > 0.01 && colourful, "blank SVG rendering ({inked}):\n{err}");

    // --size and --out.
    let other = dir.join("figs");
    let o = run(&[
        "plot",
        out.to_str().unwrap(),
        "--format",
        "png",
        "--size",
        "800x600",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (w, h, _, _) = decode(&std::fs::read(other.join("regime-map-up.png")).unwrap());
    assert_eq!((w, h), (800, 600));
    assert!(!other.join("regime-map-up.svg").exists());
    for bad in
        [&["--size", "0x600"][..], &["--size", "800"], &["--format", "gif"], &["--state", "nosuch"]]
    {
        let mut args = vec!["plot", out.to_str().unwrap()];
        args.extend_from_slice(bad);
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
        let flag = bad[0];
        assert!(stderr(&o).contains(flag), "{bad:?}: {}", stderr(&o));
    }
}

// ---------------------------------------------------------------------------------------------
// Read-back: each figure kind checked as a reader checks it (the SVG parsed as XML: its title,
// axis labels, legend and tick range; its marks mapped back through the tick labels onto the
// dataset's rows; the PNG decoded: each class's colour drawn inside the axes)
// ---------------------------------------------------------------------------------------------

/// The summary rows a figure is drawn from (the columns a reader compares with).
#[derive(Debug, Clone)]
struct FigRow {
    omega: f64,
    backlash: f64,
    direction: String,
    class: String,
    contact: String,
    lam_pp: f64,
    lle: f64,
    /// λ at the job's recorded section points.
    section: Vec<f64>,
}

/// The record batches of every Parquet part in `dir`.
fn batches(dir: &Path) -> Vec<arrow_array::RecordBatch> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "parquet") {
            out.extend(batches_of(&p));
        }
    }
    out
}

/// A float column's value (NaN for null).
fn float(b: &arrow_array::RecordBatch, name: &str, i: usize) -> f64 {
    use arrow_array::cast::AsArray;
    use arrow_array::Array;
    let c = b.column(b.schema().index_of(name).unwrap());
    if c.is_null(i) {
        f64::NAN
    } else {
        c.as_primitive::<arrow_array::types::Float64Type>().value(i)
    }
}

fn job_id(b: &arrow_array::RecordBatch, i: usize) -> u64 {
    use arrow_array::cast::AsArray;
    b.column(b.schema().index_of("job_id").unwrap())
        .as_primitive::<arrow_array::types::UInt64Type>()
        .value(i)
}

/// The summary rows of a dataset, each with its section points' λ.
fn fig_rows(dir: &Path) -> Vec<FigRow> {
    use arrow_array::cast::AsArray;
    let mut lam: std::collections::BTreeMap<u64, Vec<f64>> = Default::default();
    for b in batches(&dir.join("points")) {
        for i in 0..b.num_rows() {
            lam.entry(job_id(&b, i)).or_default().push(float(&b, "lam", i));
        }
    }
    let mut rows = Vec::new();
    for b in batches(&dir.join("summary")) {
        let s = |n: &str, i: usize| {
            b.column(b.schema().index_of(n).unwrap()).as_string::<i32>().value(i).to_string()
        };
        for i in 0..b.num_rows() {
            rows.push(FigRow {
                omega: float(&b, "omega", i),
                backlash: float(&b, "backlash", i),
                direction: s("direction", i),
                class: s("class", i),
                contact: s("contact", i),
                lam_pp: float(&b, "lam_pp", i),
                lle: float(&b, "lle", i),
                section: lam.remove(&job_id(&b, i)).unwrap_or_default(),
            });
        }
    }
    rows
}

/// An SVG figure's marks: texts (x, y, text), circles (cx, cy, fill), rectangles
/// (x, y, w, h, fill), polylines (stroke, points), polygons (centre, fill).
#[derive(Default)]
struct Marks {
    texts: Vec<(f64, f64, String)>,
    circles: Vec<(f64, f64, String)>,
    rects: Vec<([f64; 4], String)>,
    lines: Vec<(String, Vec<(f64, f64)>)>,
    /// Filled polygons (markers): the centre of their bounding box and their fill.
    polygons: Vec<(f64, f64, String)>,
}

fn read_marks(path: &Path) -> Marks {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{} is not XML: {e}", path.display()));
    let num = |n: roxmltree::Node, a: &str| n.attribute(a).and_then(|v| v.parse::<f64>().ok());
    let mut m = Marks::default();
    for n in doc.descendants().filter(|n| n.is_element()) {
        let fill = n.attribute("fill").unwrap_or("").to_uppercase();
        match n.tag_name().name() {
            "text" => {
                let t = n.text().unwrap_or("").trim().to_string();
                m.texts.push((num(n, "x").unwrap(), num(n, "y").unwrap(), t));
            }
            "circle" => m.circles.push((num(n, "cx").unwrap(), num(n, "cy").unwrap(), fill)),
            "rect" => {
                let r = ["x", "y", "width", "height"].map(|a| num(n, a).unwrap());
                m.rects.push((r, fill));
            }
            "polygon" => {
                let pts: Vec<(f64, f64)> = n
                    .attribute("points")
                    .unwrap_or("")
                    .split_whitespace()
                    .filter_map(|p| {
                        let (x, y) = p.split_once(',')?;
                        Some((x.parse().ok()?, y.parse().ok()?))
                    })
                    .collect();
                let (x0, x1, y0, y1) = pts.iter().fold(
                    (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY),
                    |a, q| (a.0.min(q.0), a.1.max(q.0), a.2.min(q.1), a.3.max(q.1)),
                );
                m.polygons.push((0.5 * (x0 + x1), 0.5 * (y0 + y1), fill));
            }
            "polyline" => {
                let pts = n
                    .attribute("points")
                    .unwrap_or("")
                    .split_whitespace()
                    .filter_map(|p| {
                        let (x, y) = p.split_once(',')?;
                        Some((x.parse().ok()?, y.parse().ok()?))
                    })
                    .collect();
                m.lines.push((n.attribute("stroke").unwrap_or("").to_uppercase(), pts));
            }
            _ => {}
        }
    }
    m
}

/// One plotting area: its axes' pixel box and the linear maps value → pixel of its tick labels.
#[derive(Debug, Clone, Copy)]
struct Panel {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    /// px = a + b·value along x, and the tick values' range.
    x: (f64, f64, f64, f64),
    y: (f64, f64, f64, f64),
}

impl Panel {
    fn x_value(&self, px: f64) -> f64 {
        (px - self.x.0) / self.x.1
    }
    fn y_value(&self, px: f64) -> f64 {
        (px - self.y.0) / self.y.1
    }
    fn x_px(&self, v: f64) -> f64 {
        self.x.0 + self.x.1 * v
    }
    fn y_px(&self, v: f64) -> f64 {
        self.y.0 + self.y.1 * v
    }
    fn inside(&self, x: f64, y: f64) -> bool {
        x >= self.x0 - 1.0 && x <= self.x1 + 1.0 && y >= self.y0 - 1.0 && y <= self.y1 + 1.0
    }
    /// Asserts that the tick range covers `lo..hi` to within one tick spacing at each end (the
    /// axis shows where the data are) and that both ends map inside the axes.
    fn covers(&self, axis: char, lo: f64, hi: f64, what: &str) {
        let ((t0, t1, a, b), (p0, p1)) = match axis {
            'x' => ((self.x.2, self.x.3, self.x.0, self.x.1), (self.x0, self.x1)),
            _ => ((self.y.2, self.y.3, self.y.0, self.y.1), (self.y0.min(self.y1), self.y1)),
        };
        let spacing = (t1 - t0).abs();
        assert!(
            t0 <= lo + spacing && t1 >= hi - spacing,
            "{what}: {axis} ticks {t0}..{t1}, data {lo}..{hi}"
        );
        for v in [lo, hi] {
            let px = a + b * v;
            assert!(
                px >= p0 - 1.0 && px <= p1 + 1.0,
                "{what}: {axis} = {v} maps to {px}, outside {p0}..{p1}"
            );
        }
    }
}

/// Least-squares line px = a + b·v through the ticks, with the ticks' value range.
fn tick_map(ticks: &[(f64, f64)], what: &str) -> (f64, f64, f64, f64) {
    assert!(ticks.len() >= 2, "{what}: {} tick labels", ticks.len());
    let n = ticks.len() as f64;
    let (mv, mp) = ticks.iter().fold((0.0, 0.0), |(a, b), t| (a + t.0 / n, b + t.1 / n));
    let (sxy, sxx) = ticks
        .iter()
        .fold((0.0, 0.0), |(a, b), t| (a + (t.0 - mv) * (t.1 - mp), b + (t.0 - mv).powi(2)));
    let slope = sxy / sxx;
    let lo = ticks.iter().map(|t| t.0).fold(f64::INFINITY, f64::min);
    let hi = ticks.iter().map(|t| t.0).fold(f64::NEG_INFINITY, f64::max);
    for t in ticks {
        // The labels sit where the line puts them (a wrong or shuffled label would not).
        assert!((mp + slope * (t.0 - mv) - t.1).abs() <= 1.5, "{what}: tick {} off its line", t.0);
    }
    (mp - slope * mv, slope, lo, hi)
}

/// The panels of a figure: a long vertical axis line meeting a long horizontal one at its
/// bottom (plotters draws both as two-point polylines in the axis colour), with the numeric
/// labels beside them as ticks. Sorted top to bottom.
fn panels(m: &Marks, what: &str) -> Vec<Panel> {
    let axis: Vec<&Vec<(f64, f64)>> =
        m.lines.iter().filter(|(s, p)| s == "#141414" && p.len() == 2).map(|(_, p)| p).collect();
    let mut out = Vec::new();
    for v in axis.iter().filter(|p| p[0].0 == p[1].0 && (p[0].1 - p[1].1).abs() > 100.0) {
        let (x0, y0, y1) = (v[0].0, v[0].1.min(v[1].1), v[0].1.max(v[1].1));
        let Some(h) = axis.iter().find(|p| {
            p[0].1 == p[1].1 && (p[0].1 - y1).abs() <= 3.0 && (p[0].0.min(p[1].0) - x0).abs() <= 3.0
        }) else {
            continue;
        };
        let x1 = h[0].0.max(h[1].0);
        let parse = |t: &str| t.replace('−', "-").parse::<f64>().ok();
        let xt: Vec<(f64, f64)> = m
            .texts
            .iter()
            .filter(|t| t.1 > y1 && t.1 <= y1 + 25.0 && t.0 >= x0 - 5.0 && t.0 <= x1 + 5.0)
            .filter_map(|t| Some((parse(&t.2)?, t.0)))
            .collect();
        let yt: Vec<(f64, f64)> = m
            .texts
            .iter()
            .filter(|t| t.0 < x0 && t.0 >= x0 - 40.0 && t.1 >= y0 - 5.0 && t.1 <= y1 + 5.0)
            .filter_map(|t| Some((parse(&t.2)?, t.1)))
            .collect();
        let x = tick_map(&xt, &format!("{what}: x ticks"));
        let y = tick_map(&yt, &format!("{what}: y ticks"));
        out.push(Panel { x0, x1, y0, y1, x, y });
    }
    out.sort_by(|a, b| a.y0.total_cmp(&b.y0));
    assert!(!out.is_empty(), "{what}: no axes found");
    out
}

fn rgb(hex: &str) -> [u8; 3] {
    let v = |i: usize| {
        u8::from_str_radix(&hex[i..i + 2], 16).unwrap_or_else(|_| panic!("colour {hex}"))
    };
    [v(1), v(3), v(5)]
}

/// The colour the legend gives `name`: the swatch (a circle, a filled rectangle or a short line)
/// just left of its label. Distinct labels must get distinct colours.
fn legend_colour(m: &Marks, name: &str, what: &str) -> String {
    let &(tx, ty, _) = m
        .texts
        .iter()
        .find(|t| t.2 == name)
        .unwrap_or_else(|| panic!("{what}: no legend entry {name:?}"));
    let near = |x: f64, y: f64| x < tx && x >= tx - 45.0 && (y - ty).abs() <= 10.0;
    let solid = |f: &str| f.starts_with('#') && f != "#FFFFFF";
    // A circle swatch may be white (the fold marks: white dots with a dark edge).
    m.circles
        .iter()
        .find(|c| near(c.0, c.1) && c.2.starts_with('#'))
        .map(|c| c.2.clone())
        .or_else(|| {
            m.rects
                .iter()
                .find(|(r, f)| near(r[0] + r[2] / 2.0, r[1] + r[3] / 2.0) && solid(f))
                .map(|r| r.1.clone())
        })
        .or_else(|| {
            m.lines
                .iter()
                .find(|(s, p)| p.len() == 2 && near(p[1].0, p[1].1) && solid(s))
                .map(|l| l.0.clone())
        })
        .unwrap_or_else(|| panic!("{what}: no legend swatch beside {name:?}"))
}

/// Asserts the figure's texts include every one of `want`.
fn has_texts(m: &Marks, want: &[&str], what: &str) {
    for w in want {
        assert!(m.texts.iter().any(|t| t.2 == *w), "{what}: no text {w:?}");
    }
}

/// The PNG twin of an SVG figure: same size and the same axes (the dark axis line at the SVG's
/// x0 over the panel's height); every colour in `colours` drawn inside `panel` (on at least 3
/// pixels of exactly that colour) and never in the margins beside the axes (left of the y axis
/// and in the tick-label band under the x axis), and `probes` — (x, y, colour) — read back as
/// that colour (the commonest around the point).
fn check_png(
    path: &Path,
    size: (u32, u32),
    panel: &Panel,
    colours: &[(String, [u8; 3])],
    probes: &[(f64, f64, [u8; 3])],
    what: &str,
) {
    let (w, h, buf, ch) = decode(&std::fs::read(path).unwrap());
    assert_eq!((w, h), size, "{what}: PNG size");
    let px = |x: u32, y: u32| -> [u8; 3] {
        let i = (y * w + x) as usize * ch;
        [buf[i], buf[i + 1], buf[i + 2]]
    };
    let (x0, y0, y1) = (panel.x0.round() as u32, panel.y0.round() as u32, panel.y1.round() as u32);
    let dark = (y0..=y1)
        .filter(|&y| (x0.saturating_sub(1)..=x0 + 1).any(|x| px(x, y).iter().all(|&v| v < 90)))
        .count();
    assert!(dark as f64 >= 0.9 * f64::from(y1 - y0), "{what}: no axis line at x = {x0} in the PNG");
    for (name, c) in colours {
        let (mut inside, mut margin) = (0, 0);
        for y in 0..h {
            for x in 0..w {
                if px(x, y) != *c {
                    continue;
                }
                let (fx, fy) = (f64::from(x), f64::from(y));
                if panel.inside(fx, fy) {
                    inside += 1;
                } else if (fx < panel.x0 - 1.0 && fy >= panel.y0 && fy <= panel.y1)
                    || (fy > panel.y1 + 1.0 && fy <= panel.y1 + 25.0 && fx <= panel.x1)
                {
                    margin += 1;
                }
            }
        }
        assert!(inside >= 3, "{what}: {name} ({c:?}) drawn on {inside} px inside the axes");
        assert_eq!(margin, 0, "{what}: {name} ({c:?}) drawn on {margin} px outside the axes");
    }
    for &(x, y, c) in probes {
        // The commonest colour of the 7×7 pixels around the probe (a small marker drawn over a
        // cell does not hide the cell's colour).
        let (x, y) = (x.round() as u32, y.round() as u32);
        let mut counts: std::collections::BTreeMap<[u8; 3], usize> = Default::default();
        for (i, j) in (x - 3..=x + 3).flat_map(|i| (y - 3..=y + 3).map(move |j| (i, j))) {
            *counts.entry(px(i, j)).or_default() += 1;
        }
        let got = counts.iter().max_by_key(|e| e.1).map(|e| *e.0).unwrap();
        assert_eq!(got, c, "{what}: around pixel ({x}, {y}) the colour is {got:?}, want {c:?}");
    }
}

/// The bifurcation diagram at b = 2.893 of small.toml (up and down chains): title, axis labels,
/// a legend row per class; the ω ticks cover the grid, the λ ticks the section points' λ; every
/// dot of a class colour (the up chain's) in the section panel sits at a job's ω (to 1.5 px),
/// has that job's class and is one of its section points' λ (to 1.5 px);
/// every dot in the lle panel is at its job's lle; the PNG shows every class's colour inside
/// the axes.
fn bifurcation_reads_back(out: &Path, rows: &[FigRow]) {
    let what = "bifurcation-b2.8932";
    let rows: Vec<&FigRow> =
        rows.iter().filter(|r| (r.backlash - 2.893238129686217).abs() < 1e-9).collect();
    let m = read_marks(&out.join(format!("{what}.svg")));
    has_texts(
        &m,
        &[
            "small — bifurcation diagram, b = 2.893",
            "ω_h (mesh frequency)",
            "λ (lam) at the Poincaré section",
            "lle",
            "class",
        ],
        what,
    );
    let mut classes: Vec<&str> = rows.iter().map(|r| r.class.as_str()).collect();
    classes.sort();
    classes.dedup();
    has_texts(&m, &classes, what);
    let p = panels(&m, what);
    assert_eq!(p.len(), 2, "{what}: the section panel and the lle panel");
    let (sec, lle) = (p[0], p[1]);
    let (wmin, wmax) = rows
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, r| (a.0.min(r.omega), a.1.max(r.omega)));
    let lams = rows.iter().flat_map(|r| r.section.iter().copied());
    let (lmin, lmax) =
        lams.fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| (a.0.min(v), a.1.max(v)));
    sec.covers('x', wmin, wmax, what);
    sec.covers('y', lmin, lmax, what);
    let legend: Vec<(&str, String)> =
        classes.iter().map(|c| (*c, legend_colour(&m, c, what))).collect();
    let colour_of = |fill: &str| legend.iter().find(|l| l.1 == fill).map(|l| l.0);
    let up: Vec<&&FigRow> = rows.iter().filter(|r| r.direction == "up").collect();
    let mut seen = std::collections::BTreeSet::new();
    for (panel, is_sec) in [(sec, true), (lle, false)] {
        for (cx, cy, fill) in m.circles.iter().filter(|c| panel.inside(c.0, c.1)) {
            let Some(class) = colour_of(fill) else { continue };
            let w = panel.x_value(*cx);
            let r = up
                .iter()
                .min_by(|a, b| (a.omega - w).abs().total_cmp(&(b.omega - w).abs()))
                .unwrap();
            assert!(
                (panel.x_px(r.omega) - cx).abs() <= 1.5,
                "{what}: a {class} dot at ω = {w}, no job there"
            );
            assert_eq!(
                r.class, class,
                "{what}: the dot at ω = {} has the colour of {class}",
                r.omega
            );
            let v = panel.y_value(*cy);
            let tol = 1.5 / panel.y.1.abs();
            if is_sec {
                let d = r.section.iter().map(|l| (l - v).abs()).fold(f64::INFINITY, f64::min);
                assert!(d <= tol, "{what}: a dot at λ = {v}, ω = {}: no section point", r.omega);
                seen.insert(class);
            } else {
                assert!(
                    (v - r.lle).abs() <= tol,
                    "{what}: lle dot {v} at ω = {}, the row says {}",
                    r.omega,
                    r.lle
                );
            }
        }
    }
    let up_classes: std::collections::BTreeSet<&str> =
        up.iter().map(|r| r.class.as_str()).collect();
    assert_eq!(seen, up_classes, "{what}: classes drawn in the section panel");
    let colours: Vec<(String, [u8; 3])> = legend
        .iter()
        .filter(|l| up_classes.contains(l.0))
        .map(|l| (l.0.to_string(), rgb(&l.1)))
        .collect();
    check_png(&out.join(format!("{what}.png")), (1600, 1000), &sec, &colours, &[], what);
}

/// A regime or contact map of small.toml's up chains: title, axis labels, legend; the ω and b
/// ticks cover the grid; every cell of a legend colour is centred on a job (to 1.5 px) whose
/// `key` value (class or contact) the legend gives that colour, every up job has its cell; the
/// PNG shows each colour inside the axes, and the pixel at each job's centre is its colour.
fn map_reads_back(out: &Path, rows: &[FigRow], stem: &str, title: &str, key: fn(&FigRow) -> &str) {
    let up: Vec<&FigRow> = rows.iter().filter(|r| r.direction == "up").collect();
    let m = read_marks(&out.join(format!("{stem}.svg")));
    has_texts(&m, &[title, "ω_h (mesh frequency)", "backlash b"], stem);
    let mut values: Vec<&str> = up.iter().map(|r| key(r)).collect();
    values.sort();
    values.dedup();
    let legend: Vec<(&str, String)> =
        values.iter().map(|v| (*v, legend_colour(&m, v, stem))).collect();
    for (i, a) in legend.iter().enumerate() {
        assert!(
            legend[..i].iter().all(|b| b.1 != a.1),
            "{stem}: {} and another share {}",
            a.0,
            a.1
        );
    }
    let p = panels(&m, stem);
    assert_eq!(p.len(), 1, "{stem}: one map");
    let p = p[0];
    let range = |f: fn(&FigRow) -> f64| {
        up.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, r| (a.0.min(f(r)), a.1.max(f(r))))
    };
    let (w, b) = (range(|r| r.omega), range(|r| r.backlash));
    p.covers('x', w.0, w.1, stem);
    p.covers('y', b.0, b.1, stem);
    let mut covered = vec![0; up.len()];
    for (r, fill) in &m.rects {
        let Some(&(v, _)) = legend.iter().find(|l| l.1 == *fill) else { continue };
        let (cx, cy) = (r[0] + r[2] / 2.0, r[1] + r[3] / 2.0);
        if !p.inside(cx, cy) {
            continue; // the legend's own swatch
        }
        // A rectangle is one cell, or a run of equal cells along ω_h drawn as one: the jobs
        // whose centres lie inside it, on its middle row to 1.5 px, all of its colour.
        let inside: Vec<usize> = (0..up.len())
            .filter(|&i| {
                let (x, y) = (p.x_px(up[i].omega), p.y_px(up[i].backlash));
                x > r[0] && x < r[0] + r[2] && (y - cy).abs() <= 1.5
            })
            .collect();
        assert!(!inside.is_empty(), "{stem}: a {v} cell at ({cx:.1}, {cy:.1}) px holds no job");
        for &i in &inside {
            let row = &up[i];
            assert_eq!(
                key(row),
                v,
                "{stem}: the cell of ω = {}, b = {} has the colour of {v}",
                row.omega,
                row.backlash
            );
            covered[i] += 1;
        }
    }
    assert!(covered.iter().all(|&n| n == 1), "{stem}: cells per job {covered:?}");
    let colours: Vec<(String, [u8; 3])> =
        legend.iter().map(|l| (l.0.to_string(), rgb(&l.1))).collect();
    let probes: Vec<(f64, f64, [u8; 3])> = up
        .iter()
        .map(|r| {
            let c = legend.iter().find(|l| l.0 == key(r)).unwrap();
            // A quarter cell right of the centre: the located points' marks sit on cell edges.
            (p.x_px(r.omega) + 10.0, p.y_px(r.backlash) + 10.0, rgb(&c.1))
        })
        .collect();
    check_png(&out.join(format!("{stem}.png")), (1500, 900), &p, &colours, &probes, stem);
}

/// The frequency-response curves at b = 2.893: title, axis labels, the up/down legend; in the
/// lam_pp panel the ticks cover the rows' lam_pp and every vertex of the up curve (the legend's
/// colour) is an up job's (ω, lam_pp) to 1.5 px, one per job; the PNG shows the curve inside
/// the axes.
fn curve_reads_back(out: &Path, rows: &[FigRow]) {
    let stem = "frequency-response-b2.8932";
    let up: Vec<&FigRow> = rows
        .iter()
        .filter(|r| r.direction == "up" && (r.backlash - 2.893238129686217).abs() < 1e-9)
        .collect();
    let m = read_marks(&out.join(format!("{stem}.svg")));
    has_texts(
        &m,
        &[
            "small — frequency response, b = 2.893",
            "lam_pp (peak-to-peak λ)",
            "ω_h (mesh frequency)",
            "up",
            "down",
        ],
        stem,
    );
    let p = panels(&m, stem);
    assert_eq!(p.len(), 3, "{stem}: lam_pp, lam_std and dlf panels");
    let top = p[0];
    let colour = legend_colour(&m, "up", stem);
    assert_ne!(colour, legend_colour(&m, "down", stem), "{stem}: up and down look alike");
    let range = |f: fn(&FigRow) -> f64| {
        up.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, r| (a.0.min(f(r)), a.1.max(f(r))))
    };
    let (w, pp) = (range(|r| r.omega), range(|r| r.lam_pp));
    top.covers('x', w.0, w.1, stem);
    top.covers('y', pp.0, pp.1, stem);
    let curve: Vec<&(f64, f64)> = m
        .lines
        .iter()
        .filter(|(s, pts)| {
            *s == colour && pts.len() > 2 && pts.iter().all(|q| top.inside(q.0, q.1))
        })
        .flat_map(|(_, pts)| pts)
        .collect();
    let mut hit = vec![0; up.len()];
    for q in &curve {
        let (i, r) = up
            .iter()
            .enumerate()
            .min_by(|a, b| {
                (top.x_px(a.1.omega) - q.0).abs().total_cmp(&(top.x_px(b.1.omega) - q.0).abs())
            })
            .unwrap();
        assert!(
            (top.x_px(r.omega) - q.0).abs() <= 1.5,
            "{stem}: a vertex at x = {} is at no job",
            q.0
        );
        let v = top.y_value(q.1);
        assert!(
            (top.y_px(r.lam_pp) - q.1).abs() <= 1.5,
            "{stem}: lam_pp {v} at ω = {}, the row says {}",
            r.omega,
            r.lam_pp
        );
        hit[i] += 1;
    }
    assert!(hit.iter().all(|&n| n == 1), "{stem}: vertices per up job {hit:?}");
    check_png(
        &out.join(format!("{stem}.png")),
        (1400, 1000),
        &top,
        &[("up".into(), rgb(&colour))],
        &[],
        stem,
    );
}

/// The response figure of the period-2 point ω_h = 1.22 (`response --out DIR --format both`):
/// its title states the operating point, class and exponent of response.json; the Poincaré-map
/// panel's ticks cover the section points, its dots are exactly the recorded section points
/// (each dot on one, each point under a dot, to 1.5 px), at two places (period 2); the PNG
/// shows the dots' colour there.
#[test]
fn the_response_figure_reads_back_as_its_json() {
    let dir = scratch("fig-response-readback");
    let o = run(&[
        "response",
        "--omega",
        "1.22",
        "--solver",
        "rk4",
        "--transient",
        "300",
        "--record",
        "32",
        "--out",
        dir.to_str().unwrap(),
        "--format",
        "both",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let what = "response.svg";
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("response.json")).unwrap()).unwrap();
    assert_eq!(v["class"], "period-2", "{v}");
    let f = |k: &str| v[k].as_f64().unwrap();
    let title = format!(
        "ω_h = {:.3}, b = {:.3} — period-2 (lle = {:.4})",
        f("omega"),
        f("backlash"),
        f("lle")
    );
    let m = read_marks(&dir.join(what));
    has_texts(&m, &[&title, "(e) Poincaré map", "(f) amplitude spectrum of λ", "f / ω_h"], what);
    let all = panels(&m, what);
    assert_eq!(all.len(), 6, "{what}: six panels");
    let (tx, ty, _) = m.texts.iter().find(|t| t.2 == "(e) Poincaré map").unwrap().clone();
    let p = *all
        .iter()
        .filter(|p| p.x0 <= tx && tx <= p.x1 && p.y0 > ty)
        .min_by(|a, b| a.y0.total_cmp(&b.y0))
        .expect("the Poincaré panel");
    let points: Vec<(f64, f64)> = v["poincare"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| (x[5].as_f64().unwrap(), x[11].as_f64().unwrap()))
        .collect();
    assert_eq!(points.len(), 32);
    let range = |c: fn(&(f64, f64)) -> f64| {
        points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |a, q| (a.0.min(c(q)), a.1.max(c(q))))
    };
    let (l, d) = (range(|q| q.0), range(|q| q.1));
    p.covers('x', l.0, l.1, what);
    p.covers('y', d.0, d.1, what);
    let dots: Vec<&(f64, f64, String)> = m.circles.iter().filter(|c| p.inside(c.0, c.1)).collect();
    let at = |q: &(f64, f64)| (p.x_px(q.0), p.y_px(q.1));
    for c in &dots {
        let near = points.iter().any(|q| (at(q).0 - c.0).hypot(at(q).1 - c.1) <= 1.5);
        assert!(
            near,
            "{what}: a dot at ({}, {}) is no section point",
            p.x_value(c.0),
            p.y_value(c.1)
        );
    }
    for q in &points {
        let near = dots.iter().any(|c| (at(q).0 - c.0).hypot(at(q).1 - c.1) <= 1.5);
        assert!(near, "{what}: the section point {q:?} is not drawn");
    }
    let mut places: Vec<(i64, i64)> =
        dots.iter().map(|c| (c.0.round() as i64, c.1.round() as i64)).collect();
    places.sort();
    places.dedup_by(|a, b| (a.0 - b.0).abs() <= 1 && (a.1 - b.1).abs() <= 1);
    assert_eq!(places.len(), 2, "{what}: a period-2 orbit's section points at {places:?}");
    let colour = rgb(&dots[0].2);
    let probes: Vec<(f64, f64, [u8; 3])> =
        places.iter().map(|q| (q.0 as f64, q.1 as f64, colour)).collect();
    let png = dir.join("response.png");
    let (w, h, _, _) = decode(&std::fs::read(&png).unwrap());
    check_png(&png, (w, h), &p, &[("section points".into(), colour)], &probes, "response.png");
}

/// Distance in px from `q` to the polyline through `path`.
fn to_path(q: (f64, f64), path: &[(f64, f64)]) -> f64 {
    path.windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let len2 = dx * dx + dy * dy;
            let t = if len2 > 0.0 { ((q.0 - a.0) * dx + (q.1 - a.1) * dy) / len2 } else { 0.0 };
            let t = t.clamp(0.0, 1.0);
            (q.0 - a.0 - t * dx).hypot(q.1 - a.1 - t * dy)
        })
        .fold((q.0 - path[0].0).hypot(q.1 - path[0].1), f64::min)
}

/// The branches figure of a continuation (`facegear continue` of tests/data/continuation.toml,
/// family b = 2.893): title, axis labels, legend; in the section panel the ticks cover the
/// branch's (ω_h, λ) and every vertex of the period-1 colour lies on the path through the
/// branch points (to 1.5 px), every stable point is a vertex of a solid (width-3) line, and
/// every located fold is marked (a triangle centred within 1.5 px); the PNG shows the branch's
/// colour inside the axes. Then both families over small.toml's up regime map: the map reads
/// back as the sweep's rows and every fold is marked at its (ω_h, b).
#[test]
fn the_branches_figure_reads_back_as_its_branch() {
    use arrow_array::cast::AsArray;
    let dir = scratch("fig-branches-readback");
    let out = dir.join("cont");
    let o = run(&[
        "continue",
        data("continuation.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["plot", out.to_str().unwrap(), "--format", "both"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The family of b = 2.893: (point, ω_h, λ, stable, label), in arclength order.
    let mut pts: Vec<(u32, f64, f64, bool, String)> = Vec::new();
    for b in batches(&out.join("branches")) {
        let col = |n: &str| b.column(b.schema().index_of(n).unwrap()).clone();
        for i in 0..b.num_rows() {
            if (float(&b, "backlash", i) - 2.893238129686217).abs() > 1e-9 {
                continue;
            }
            let label = col("label");
            let label = if arrow_array::Array::is_null(&label, i) {
                String::new()
            } else {
                label.as_string::<i32>().value(i).to_string()
            };
            let point = col("point").as_primitive::<arrow_array::types::UInt32Type>().value(i);
            let stable = col("stable").as_boolean().value(i);
            pts.push((point, float(&b, "omega", i), float(&b, "lam", i), stable, label));
        }
    }
    pts.sort_by_key(|p| p.0);
    assert!(pts.len() > 10, "{} branch points", pts.len());
    let what = "branches-b2.8932";
    let m = read_marks(&out.join(format!("{what}.svg")));
    let title = "continuation-small — branches of periodic orbits, b = 2.893";
    has_texts(
        &m,
        &[
            title,
            "λ (lam) at the section",
            "ω_h (mesh frequency)",
            "period-1",
            "stable",
            "unstable",
            "fold",
        ],
        what,
    );
    let p = panels(&m, what);
    assert_eq!(p.len(), 3, "{what}: section λ, max λ and peak-to-peak panels");
    let sec = p[0];
    let range = |f: fn(&(u32, f64, f64, bool, String)) -> f64| {
        pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, q| (a.0.min(f(q)), a.1.max(f(q))))
    };
    let (w, l) = (range(|q| q.1), range(|q| q.2));
    sec.covers('x', w.0, w.1, what);
    sec.covers('y', l.0, l.1, what);
    let colour = legend_colour(&m, "period-1", what);
    let path: Vec<(f64, f64)> = pts.iter().map(|q| (sec.x_px(q.1), sec.y_px(q.2))).collect();
    let lines: Vec<&(String, Vec<(f64, f64)>)> = m
        .lines
        .iter()
        .filter(|(s, v)| *s == colour && v.iter().all(|q| sec.inside(q.0, q.1)))
        .collect();
    assert!(!lines.is_empty(), "{what}: no branch drawn in {colour}");
    for (_, v) in &lines {
        for q in v {
            let d = to_path(*q, &path);
            assert!(
                d <= 1.5,
                "{what}: a vertex at ω_h = {} is {d:.1} px off the branch",
                sec.x_value(q.0)
            );
        }
    }
    let text = std::fs::read_to_string(out.join(format!("{what}.svg"))).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let solid: Vec<(f64, f64)> = doc
        .descendants()
        .filter(|n| {
            n.has_tag_name("polyline")
                && n.attribute("stroke").is_some_and(|s| s.eq_ignore_ascii_case(&colour))
        })
        .filter(|n| n.attribute("stroke-width") == Some("3"))
        .flat_map(|n| {
            n.attribute("points")
                .unwrap_or("")
                .split_whitespace()
                .filter_map(|p| {
                    let (x, y) = p.split_once(',')?;
                    Some((x.parse::<f64>().ok()?, y.parse::<f64>().ok()?))
                })
                .collect::<Vec<_>>()
        })
        .collect();
    for q in pts.iter().filter(|q| q.3 && q.4.is_empty()) {
        let (x, y) = (sec.x_px(q.1), sec.y_px(q.2));
        let on = solid.iter().any(|s| (s.0 - x).hypot(s.1 - y) <= 1.5);
        assert!(on, "{what}: the stable point at ω_h = {} is not on a solid line", q.1);
    }
    for q in pts.iter().filter(|q| q.4 == "fold") {
        let (x, y) = (sec.x_px(q.1), sec.y_px(q.2));
        let marked = m.polygons.iter().any(|c| (c.0 - x).hypot(c.1 - y) <= 1.5);
        assert!(marked, "{what}: the fold at ω_h = {} is not marked", q.1);
    }
    let png = out.join(format!("{what}.png"));
    let (pw, ph, _, _) = decode(&std::fs::read(&png).unwrap());
    check_png(&png, (pw, ph), &sec, &[("period-1".into(), rgb(&colour))], &[], what);

    // The families over a sweep's regime map (`plot SWEEP --branches CONT`): the map reads back
    // as the sweep's rows, and every fold of both families is marked in the legend's fold
    // colour at its (ω_h, b).
    let sweep = dir.join("sweep");
    sweep_ok(&data("small.toml"), &sweep, &[]);
    let o = run(&[
        "plot",
        sweep.to_str().unwrap(),
        "--branches",
        out.to_str().unwrap(),
        "--format",
        "both",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stem = "two-parameter-over-map-up";
    let title = "small — regime map (up) with the two-parameter curves of 2 families";
    map_reads_back(&sweep, &fig_rows(&sweep), stem, title, |r| &r.class);
    let m = read_marks(&sweep.join(format!("{stem}.svg")));
    let p = panels(&m, stem)[0];
    let fold = legend_colour(&m, "fold (F)", stem);
    let mut folds = 0;
    for b in batches(&out.join("branches")) {
        let label = b.column(b.schema().index_of("label").unwrap()).clone();
        for i in (0..b.num_rows()).filter(|&i| !arrow_array::Array::is_null(&label, i)) {
            if label.as_string::<i32>().value(i) != "fold" {
                continue;
            }
            folds += 1;
            let (x, y) = (p.x_px(float(&b, "omega", i)), p.y_px(float(&b, "backlash", i)));
            let marked = m.circles.iter().any(|c| c.2 == fold && (c.0 - x).hypot(c.1 - y) <= 1.5);
            assert!(marked, "{stem}: the fold at ({x}, {y}) px is not marked");
        }
    }
    assert_eq!(folds, 4, "{stem}: two folds in each of the two families");
}

/// The basins figure (`facegear basins` on an 8×8 plane at ω_h = 1.26, where a chaotic and a
/// period-2 attractor coexist): title, axis labels, one legend row per attractor with its class
/// and basin fraction from attractors.parquet; the ticks cover the plane's starts; every cell's
/// centre lies in exactly one rectangle, of its attractor's legend colour; the PNG shows each
/// attractor's colour inside the axes and at each cell's centre.
#[test]
fn the_basins_figure_reads_back_as_its_cells() {
    use arrow_array::cast::AsArray;
    use arrow_array::types::UInt32Type;
    let dir = scratch("fig-basins-readback");
    let out = dir.join("b");
    let o = run(&[
        "basins",
        "--omega",
        "1.26",
        "--solver",
        "rk8",
        "--max-step",
        "0.4",
        "--transient",
        "150",
        "--record",
        "32",
        "--grid",
        "8x8",
        "--format",
        "both",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cells: Vec<(f64, f64, u32)> = batches_of(&out.join("basins.parquet"))
        .iter()
        .flat_map(|b| {
            let a = b.column(b.schema().index_of("attractor").unwrap()).clone();
            (0..b.num_rows())
                .map(|i| {
                    (
                        float(b, "lam", i),
                        float(b, "dlam", i),
                        a.as_primitive::<UInt32Type>().value(i),
                    )
                })
                .collect::<Vec<_>>()
        })
        .collect();
    assert_eq!(cells.len(), 64);
    let attractors: Vec<(u32, String, f64)> = batches_of(&out.join("attractors.parquet"))
        .iter()
        .flat_map(|b| {
            let a = b.column(b.schema().index_of("attractor").unwrap()).clone();
            let c = b.column(b.schema().index_of("class").unwrap()).clone();
            (0..b.num_rows())
                .map(|i| {
                    let id = a.as_primitive::<UInt32Type>().value(i);
                    (id, c.as_string::<i32>().value(i).to_string(), float(b, "basin_fraction", i))
                })
                .collect::<Vec<_>>()
        })
        .collect();
    assert!(attractors.len() >= 2, "{attractors:?}");
    let what = "basins.svg";
    let m = read_marks(&out.join(what));
    has_texts(&m, &["dlam at τ = 0", "lam at τ = 0", "attractor: class, basin"], what);
    assert!(
        m.texts.iter().any(|t| t.2.starts_with("Basins of attraction at ω_h = 1.26")),
        "{what}: title"
    );
    let mut colours: Vec<(u32, String)> = Vec::new();
    for (id, class, fraction) in &attractors {
        // The legend row: "N: class, P %" (the static equilibrium's attractor says so after it).
        let row = m
            .texts
            .iter()
            .find(|t| t.2.starts_with(&format!("{id}: {class}, {:.1} %", 100.0 * fraction)))
            .unwrap_or_else(|| {
                panic!("{what}: no legend row for attractor {id} ({class}, {fraction})")
            });
        let share = cells.iter().filter(|c| c.2 == *id).count() as f64 / 64.0;
        assert_eq!(share, *fraction, "attractor {id}: basin fraction against its cells");
        colours.push((*id, legend_colour(&m, &row.2, what)));
    }
    let p = panels(&m, what);
    assert_eq!(p.len(), 1, "{what}: one plane");
    let p = p[0];
    let range = |f: fn(&(f64, f64, u32)) -> f64| {
        cells.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, c| (a.0.min(f(c)), a.1.max(f(c))))
    };
    let (l, d) = (range(|c| c.0), range(|c| c.1));
    p.covers('x', l.0, l.1, what);
    p.covers('y', d.0, d.1, what);
    let mut probes = Vec::new();
    for c in &cells {
        let (x, y) = (p.x_px(c.0), p.y_px(c.1));
        let under: Vec<&String> = m
            .rects
            .iter()
            .filter(|(r, f)| {
                colours.iter().any(|k| k.1 == *f)
                    && x >= r[0]
                    && x <= r[0] + r[2]
                    && y >= r[1]
                    && y <= r[1] + r[3]
            })
            .map(|(_, f)| f)
            .collect();
        let want = &colours.iter().find(|k| k.0 == c.2).unwrap().1;
        assert_eq!(under, [want], "{what}: the cell at ({}, {}) of attractor {}", c.0, c.1, c.2);
        // A sixth of a cell off the centre, where the start's own marker is not.
        probes.push((x + 20.0, y + 20.0, rgb(want)));
    }
    let named: Vec<(String, [u8; 3])> =
        colours.iter().map(|k| (format!("attractor {}", k.0), rgb(&k.1))).collect();
    let png = out.join("basins.png");
    let (w, h, _, _) = decode(&std::fs::read(&png).unwrap());
    check_png(&png, (w, h), &p, &named, &probes, "basins.png");
}

/// The record batches of one Parquet file.
fn batches_of(path: &Path) -> Vec<arrow_array::RecordBatch> {
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    ParquetRecordBatchReaderBuilder::try_new(file)
        .unwrap()
        .build()
        .unwrap()
        .map(|b| b.unwrap())
        .collect()
}

/// The bifurcation diagram, the frequency-response curves, the regime map and the contact map
/// of one dataset, each read back from its SVG and its PNG against the dataset's rows.
#[test]
fn every_figure_kind_reads_back_as_the_datasets_rows() {
    let dir = scratch("fig-readback");
    let out = dir.join("d");
    sweep_ok(&data("small.toml"), &out, &[]);
    let o = run(&["plot", out.to_str().unwrap(), "--format", "both"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = fig_rows(&out);
    assert_eq!(rows.len(), 48);
    bifurcation_reads_back(&out, &rows);
    curve_reads_back(&out, &rows);
    map_reads_back(&out, &rows, "regime-map-up", "small — regime map (up)", |r| &r.class);
    map_reads_back(&out, &rows, "contact-map-up", "small — contact regimes (up)", |r| &r.contact);
}

#[test]
fn report_is_self_contained_and_renders_without_console_errors() {
    let dir = scratch("fig-report");
    let out = dir.join("d");
    // sweep --plot writes the figures and the report.
    let o = sweep_ok(&data("small.toml"), &out, &["--plot"]);
    assert!(stderr(&o).contains("report.html"), "{}", stderr(&o));
    let o = run(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = out.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();
    for want in
        ["<svg", "regime map", "bifurcation diagram", "period-1", "single-sided", "Settings"]
    {
        assert!(html.contains(want), "report lacks {want:?}");
    }
    // No network: nothing is loaded from elsewhere.
    for bad in ["src=\"http", "href=\"http", "<script", "@import", "url("] {
        assert!(!html.contains(bad), "report contains {bad:?}");
    }
    // The bifurcation heading tells the located rows from the grid-bracketed candidates (it
    // said "Located bifurcations (N)" of all N rows).
    let o = run(&["bifurcations", out.to_str().unwrap(), "--json"]);
    let rows: Vec<serde_json::Value> = serde_json::from_str(&stdout(&o)).unwrap();
    let located = rows
        .iter()
        .filter(|r| r["trials"].as_u64().unwrap() > 0 && r["type"] != "unresolved")
        .count();
    let heading = format!(
        "<h2>Bifurcations ({} rows: {located} located, {} candidates or unresolved)</h2>",
        rows.len(),
        rows.len() - located
    );
    assert!(!rows.is_empty() && html.contains(&heading), "no {heading:?} in the report");
    let (shot, err) = screenshot(&page, &dir);
    let (inked, colourful) = ink(&shot);
    assert!(inked > 0.02 && colourful, "blank report rendering ({inked}):\n{err}");
    let console: Vec<&str> = err.lines().filter(|l| l.contains("CONSOLE")).collect();
    assert!(console.is_empty(), "console messages: {console:?}");
    let o = run(&["report", dir.join("nothing-here").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
}

/// Removes the last committed summary part (and its points part) and clears `run.finished`:
/// what a dataset looks like after a kill.
fn truncate_like_a_kill(dir: &Path) {
    let mut parts: Vec<PathBuf> = std::fs::read_dir(dir.join("summary"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
        .collect();
    parts.sort();
    assert!(parts.len() >= 2, "need at least two parts: {parts:?}");
    for p in &parts[parts.len() / 2..] {
        std::fs::remove_file(p).unwrap();
        std::fs::remove_file(dir.join("points").join(p.file_name().unwrap())).unwrap();
    }
    let path = dir.join("manifest.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    m["run"]["finished"] = serde_json::Value::Null;
    m["counts"] = serde_json::Value::Null;
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

#[test]
fn partial_datasets_are_marked_and_replotted_after_resume() {
    let dir = scratch("fig-partial");
    let out = dir.join("d");
    sweep_ok(&data("small.toml"), &out, &["--commit-units", "2"]);
    let complete = std::fs::read(out.join("regime-map-up.png")).ok();
    assert!(complete.is_none(), "no figures without --plot");
    truncate_like_a_kill(&out);
    let o = run(&["plot", out.to_str().unwrap(), "--format", "png"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = stderr(&o);
    assert!(log.contains("partial: ") && log.contains(" of 48 jobs"), "{log}");
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("figures.json")).unwrap()).unwrap();
    assert!(rec["partial"].as_str().unwrap().starts_with("partial: "), "{rec}");
    // Which parts survive the kill depends on the order the jobs finished in: when only one
    // direction survives, the map has no `-up`/`-down` suffix; when only one backlash value
    // survives, the dataset is one-dimensional and its figure is the bifurcation diagram.
    let drawn = |prefix: &str| -> Vec<PathBuf> {
        rec["files"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| PathBuf::from(f.as_str().unwrap()))
            .filter(|f| {
                let name = f.file_name().unwrap().to_str().unwrap();
                name.starts_with(prefix) && name.ends_with(".png")
            })
            .collect()
    };
    let mut maps = drawn("regime-map");
    if maps.is_empty() {
        maps = drawn("bifurcation");
    }
    assert!(!maps.is_empty(), "no figure drawn from the partial dataset: {rec}");
    let partial_map = maps.iter().find(|f| f.ends_with("regime-map-up.png")).unwrap_or(&maps[0]);
    let partial_png = std::fs::read(partial_map).unwrap();
    // The note is drawn in red in the title band (top-left).
    let (w, _, buf, ch) = decode(&partial_png);
    let red = (0..50u32)
        .flat_map(|y| (0..500u32).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let i = (y * w + x) as usize * ch;
            buf[i] > 150 && buf[i + 1] < 90 && buf[i + 2] < 90
        })
        .count();
    assert!(red > 50, "no red partial note ({red} px)");

    // Resume completes the sweep and redraws the stale figures (without --plot).
    let o = sweep_ok(&data("small.toml"), &out, &["--resume"]);
    assert!(stderr(&o).contains("replotting"), "{}", stderr(&o));
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("figures.json")).unwrap()).unwrap();
    assert!(rec["partial"].is_null(), "{rec}");
    assert_eq!(rec["rows"], 48);
    let fresh = std::fs::read(out.join("regime-map-up.png")).unwrap();
    assert_ne!(fresh, partial_png);
    assert!(!out.join("regime-map-up.svg").exists(), "replotted with the recorded formats");
    assert!(out.join("regime-map-down.png").exists());
    assert!(!out.join("regime-map.png").exists(), "a stale figure of the partial plot remains");

    // A single shard is partial too.
    let shard = dir.join("shard");
    sweep_ok(&data("small.toml"), &shard, &["--shard", "0/2"]);
    let o = run(&["plot", shard.join("shard-0-of-2").to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("(shard 0 of 2)"), "{}", stderr(&o));
}

#[test]
fn plot_without_lam_draws_the_stored_state() {
    let dir = scratch("fig-nolam");
    let sweep = dir.join("nolam.toml");
    let text = std::fs::read_to_string(data("small.toml")).unwrap();
    std::fs::write(&sweep, text.replace("states = \"all\"", "states = [\"dlam\"]")).unwrap();
    let out = dir.join("d");
    sweep_ok(&sweep, &out, &[]);
    let o = run(&["plot", out.to_str().unwrap(), "--format", "svg"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("no `lam` column"), "{}", stderr(&o));
    let svg = std::fs::read_to_string(out.join("bifurcation-b2.0000.svg")).unwrap();
    assert!(svg.contains("(dlam) at the Poincaré section"), "{}", &svg[..400]);
    let o = run(&["plot", out.to_str().unwrap(), "--state", "lam"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--state lam") && stderr(&o).contains("dlam"), "{}", stderr(&o));
}

#[test]
fn response_out_writes_svg_on_request() {
    let dir = scratch("fig-response");
    let o = run(&[
        "response",
        "--omega",
        "1.22",
        "--solver",
        "rk4",
        "--transient",
        "100",
        "--record",
        "32",
        "--out",
        dir.to_str().unwrap(),
        "--format",
        "svg",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    well_formed_svg(&dir.join("response.svg"));
    assert!(!dir.join("response.png").exists());
    assert!(stdout(&o).contains("response.svg"));
}

/// A sweep over the pinion speed (`[grid] rpm` with a physical set): one bifurcation diagram
/// and one frequency response against rpm, the located period doubling marked at its speed —
/// not one figure per ω_h and a map of rpm against ω_h (ω_h is the speed times a constant).
#[test]
fn a_sweep_over_rpm_plots_against_the_speed() {
    let dir = scratch("fig-rpm");
    let phys: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data("params/dimensional.json")).unwrap())
            .unwrap();
    let mut text = String::from("name = \"rpm\"\n[model.physical]\n");
    for (k, v) in phys.as_object().unwrap().iter().filter(|(k, _)| !k.starts_with('_')) {
        text.push_str(&format!("{k} = {v}\n"));
    }
    // ω_h 1.09–1.25 over 6300–7200 rpm: the period doubling at ω_h = 1.1577 (6684 rpm).
    text.push_str(
        "[grid]\nrpm = { start = 6300.0, stop = 7200.0, count = 10 }\ndirection = \"up\"\n\
         [solver]\nmethod = \"rk4\"\nsteps_per_period = 128\n\
         [analysis]\ntransient_periods = 100\nrecord_periods = 32\nlocate_tol = 1e-4\n\
         [plan]\nsegment_length = 10\n",
    );
    let file = dir.join("rpm.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("d");
    sweep_ok(&file, &out, &["--threads", "1"]);
    let o = run(&["plot", out.to_str().unwrap(), "--format", "svg"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut written: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".svg"))
        .collect();
    written.sort();
    assert_eq!(written, ["bifurcation.svg", "frequency-response.svg"], "{}", stdout(&o));
    let svg = std::fs::read_to_string(out.join("bifurcation.svg")).unwrap();
    assert!(svg.contains("pinion speed (rpm)"), "no rpm axis label");
    assert!(svg.contains("\nPD\n"), "the located period doubling is not marked");
    let curve = std::fs::read_to_string(out.join("frequency-response.svg")).unwrap();
    assert!(curve.contains("pinion speed (rpm)"), "no rpm axis label on the response curve");
}

/// Rewrites a dataset as an older engine wrote it: the summary with only the columns of the
/// first plotters-backend datasets (the contract's and the first extensions: no `lam_pp`,
/// `lam_std`, `dlf`, `settled`, multipliers or attractors), no field metadata, and a manifest
/// without the grid's `axes`, `columns`, `chain` and `speed`. Python with pyarrow does it
/// (the engine's own writer cannot write an old schema).
const OLD_DATASET_PY: &str = r#"
import sys, glob, json, shutil, pyarrow as pa, pyarrow.parquet as pq
d = sys.argv[1]
keep = ["job_id", "omega", "backlash", "direction", "class", "period", "lle", "contact",
        "lam_min", "lam_max", "lam_rms", "rhs_evals", "wall_ms", "status", "message", "unit_id",
        "steps", "zero_one_k", "distinct_points", "spectral_lines", "broadband_fraction",
        "separation_fraction", "backside_fraction"]
# The new dataset's columns carry meaning and unit (issue 18), points included.
for table in ["summary", "points"]:
    s = pq.read_schema(sorted(glob.glob(d + "/" + table + "/*.parquet"))[0])
    for f in s:
        assert f.metadata and f.metadata.get(b"description") and b"unit" in f.metadata, (table, f.name)
for table, cols in [("summary", keep), ("points", None)]:
    for f in glob.glob(d + "/" + table + "/*.parquet"):
        kv = {k: v for k, v in pq.read_metadata(f).metadata.items() if k != b"ARROW:schema"}
        t = pq.read_table(f)
        cols = cols or t.column_names
        fields = [pa.field(n, t.schema.field(n).type, t.schema.field(n).nullable) for n in cols]
        old = pa.Table.from_arrays([t[n] for n in cols], schema=pa.schema(fields, metadata=kv))
        pq.write_table(old, f, compression="zstd")
m = json.load(open(d + "/manifest.json"))
for k in ["axes", "columns", "chain", "speed"]:
    m["resolved"]["grid"].pop(k, None)
m.pop("bifurcations", None)
json.dump(m, open(d + "/manifest.json", "w"), indent=1)
shutil.rmtree(d + "/bifurcations", ignore_errors=True)
print("old dataset written")
"#;

#[test]
fn an_old_dataset_still_plots_reports_and_exports() {
    let have = Command::new("python3").args(["-c", "import pyarrow"]).status();
    if !have.is_ok_and(|s| s.success()) {
        let test = "an_old_dataset_still_plots_reports_and_exports";
        cannot_check(test, "python3 with pyarrow is not installed (.ci/run installs it)");
        return;
    }
    let dir = scratch("fig-old");
    let out = dir.join("d");
    sweep_ok(&data("small.toml"), &out, &[]);
    let o = Command::new("python3").args(["-c", OLD_DATASET_PY]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
    let o = run(&["plot", out.to_str().unwrap(), "--format", "svg"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for stem in ["bifurcation-b2.0000", "frequency-response-b2.8932", "regime-map-up"] {
        well_formed_svg(&out.join(format!("{stem}.svg")));
    }
    // Without lam_pp the curve is lam_max − lam_min; the absent panels are left out.
    let curve = std::fs::read_to_string(out.join("frequency-response-b2.8932.svg")).unwrap();
    assert!(curve.contains("lam_max − lam_min"), "no lam_max − lam_min panel");
    assert!(!curve.contains("dynamic load factor"), "a dlf panel without a dlf column");
    let o = run(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = dir.join("csv");
    let o = run(&["export", out.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let head = std::fs::read_to_string(csv.join("summary.csv")).unwrap();
    assert!(head.lines().next().unwrap().ends_with(",backside_fraction"), "{}", &head[..200]);
}

/// The files in `dir` (none when it does not exist), sorted.
fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|r| r.filter_map(|e| e.ok()?.file_name().to_str().map(str::to_string)).collect())
        .unwrap_or_default();
    v.sort();
    v
}

/// `plot SWEEP --branches CONT --out X` checks `--branches` before writing anything: a
/// directory that is no continuation, or a continuation none of whose backlash values the sweep
/// holds, is exit 2 naming `--branches` with X left empty. A family at a backlash value the
/// sweep does not hold gets no branches-over-sweep figure (it would be the branches alone under
/// an "over the sweep" title), and the log says so.
#[test]
fn plot_checks_branches_before_writing_and_draws_only_the_sweeps_backlash_values() {
    let dir = scratch("plot-branches-checks");
    let sweep = dir.join("sweep");
    sweep_ok(&data("small.toml"), &sweep, &[]);
    let cont = dir.join("cont");
    let o = run(&[
        "continue",
        data("continuation.toml").to_str().unwrap(),
        "--out",
        cont.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(data("continuation.toml")).unwrap();
    let other_file = dir.join("other-b.toml");
    std::fs::write(
        &other_file,
        text.replace("backlash = [2.893238129686217, 2.5]", "backlash = [2.5]"),
    )
    .unwrap();
    let other = dir.join("other-b");
    let o = run(&["continue", other_file.to_str().unwrap(), "--out", other.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));

    let plot = |branches: &Path, out: &Path| {
        run(&[
            "plot",
            sweep.to_str().unwrap(),
            "--branches",
            branches.to_str().unwrap(),
            "--format",
            "svg",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    for (bad, want) in [(&sweep, "not a continuation dataset"), (&other, "no job at")] {
        let out = dir.join(format!("out-{}", bad.file_name().unwrap().to_str().unwrap()));
        let o = plot(bad, &out);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains("--branches") && stderr(&o).contains(want), "{}", stderr(&o));
        assert_eq!(files_in(&out), Vec::<String>::new(), "--branches {}", bad.display());
    }
    let out = dir.join("out");
    let o = plot(&cont, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let files = files_in(&out);
    assert!(files.contains(&"branches-over-sweep-b2.8932.svg".to_string()), "{files:?}");
    assert!(!files.iter().any(|f| f.starts_with("branches-over-sweep-b2.5000")), "{files:?}");
    assert!(stderr(&o).contains("holds no job at b = 2.5"), "{}", stderr(&o));
}

/// The data rows of a CSV file (its lines but the header).
fn csv_rows(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().count().saturating_sub(1)
}

/// Each dataset kind reports and exports what it holds: a basins run's report has its
/// attractors and its figure (it said "0 of ? jobs committed / No figures"), its export the
/// cells and the attractors; a continuation exports its branches and two-parameter curves; a
/// sweep exports its bifurcation and attractor tables beside the summary and the points (export
/// refused the first two kinds, "not a facegear dataset", and never wrote the side tables).
#[test]
fn every_dataset_kind_reports_and_exports_what_it_holds() {
    let dir = scratch("kinds-report-export");
    let basins = |name: &str, format: &str| {
        let out = dir.join(name);
        let o = run(&[
            "basins",
            "--omega",
            "1.26",
            "--solver",
            "rk8",
            "--max-step",
            "0.4",
            "--transient",
            "150",
            "--record",
            "32",
            "--grid",
            "8x8",
            "--format",
            format,
            "--size",
            "300x200",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        out
    };
    let b_svg = basins("basins-svg", "svg");
    let o = run(&["report", b_svg.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(b_svg.join("report.html")).unwrap();
    for want in ["Attractors (", "basin_fraction", "<figure id=\"basins\"><svg", "64 cells", "rk8"]
    {
        assert!(html.contains(want), "basins report lacks {want:?}");
    }
    assert!(!html.contains("jobs committed") && !html.contains("No figures"), "a sweep's page");
    let b_png = basins("basins-png", "png");
    let o = run(&["report", b_png.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(b_png.join("report.html")).unwrap();
    assert!(html.contains("src=\"data:image/png;base64,iVBORw0KGgo"), "no inlined PNG");
    let csv = dir.join("csv-basins");
    let o = run(&["export", b_svg.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(csv_rows(&csv.join("basins.csv")), 64);
    assert!(csv_rows(&csv.join("attractors.csv")) >= 1);

    let cont = dir.join("cont");
    let o = run(&[
        "continue",
        data("continuation.toml").to_str().unwrap(),
        "--out",
        cont.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = dir.join("csv-cont");
    let o = run(&["export", cont.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cont.join("manifest.json")).unwrap())
            .unwrap();
    let points = m["counts"]["rows"].as_u64().unwrap_or_else(|| panic!("{}", m["counts"]));
    assert_eq!(csv_rows(&csv.join("branches.csv")) as u64, points);
    let header = std::fs::read_to_string(csv.join("branches.csv")).unwrap();
    assert!(header.lines().next().unwrap().contains("label"), "{}", header.lines().next().unwrap());
    assert!(csv_rows(&csv.join("two_parameter.csv")) >= 2);

    let file = dir.join("multi.toml");
    let text = std::fs::read_to_string(data("small.toml")).unwrap();
    std::fs::write(
        &file,
        text.replace("record_periods = 24", "record_periods = 24\ninitial_states = 3"),
    )
    .unwrap();
    let sweep = dir.join("sweep");
    sweep_ok(&file, &sweep, &[]);
    let csv = dir.join("csv-sweep");
    let o = run(&["export", sweep.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(csv_rows(&csv.join("summary.csv")), 48);
    assert_eq!(
        csv_rows(&csv.join("points.csv")),
        48 * 24 + {
            // The further attractors' points are in the points table too.
            let o = run(&["bifurcations", sweep.to_str().unwrap(), "--json"]);
            assert!(o.status.success(), "{}", stderr(&o));
            let rows: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
            assert_eq!(csv_rows(&csv.join("bifurcations.csv")), rows.as_array().unwrap().len());
            assert!(!rows.as_array().unwrap().is_empty(), "the small sweep has located changes");
            24 * (csv_rows(&csv.join("attractors.csv")) - 48)
        }
    );
    assert!(csv_rows(&csv.join("attractor_tracks.csv")) >= 1);
}
