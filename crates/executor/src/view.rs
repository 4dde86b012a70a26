//! A dataset opened for its figures and its report: the summary table and manifest, the swept
//! and chain axes, whether it is complete, and the figures it gets (`DatasetView::figures`);
//! column labels, the state to draw, the section points by job.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde_json::Value;

use crate::cli::FigureFormats;
use crate::dataset::{self};
use crate::failure::bad_input;
use crate::plot::table::{self, Table};
use crate::plot::{
    bifurcation_figure, curve_figure, regime_map_figure, AxisMark, BifurcationFigure,
    BifurcationJob, BifurcationSeries, CurveFigure, CurvePanel, CurveSeries, Format, MapColouring,
    MapMark, RegimeCell, RegimeMapFigure, BIFURCATION_SIZE, CURVE_SIZE, REGIME_MAP_SIZE,
};

/// What to plot and where.
#[derive(Debug, Clone)]
pub struct PlotOptions {
    /// The file formats.
    pub formats: Vec<Format>,
    /// The state of the bifurcation diagrams (`None`: lam, else the first stored).
    pub state: Option<String>,
    /// Output directory (`None`: the dataset directory).
    pub out: Option<PathBuf>,
    /// Size of every figure (`None`: each figure's default).
    pub size: Option<(u32, u32)>,
}

impl Default for PlotOptions {
    fn default() -> Self {
        PlotOptions { formats: FigureFormats::Both.list(), state: None, out: None, size: None }
    }
}

/// A figure ready to render.
pub enum Spec {
    /// Bifurcation diagram.
    Bifurcation(BifurcationFigure),
    /// Frequency-response curves.
    Curve(CurveFigure),
    /// Regime or contact map.
    Map(RegimeMapFigure),
}

impl Spec {
    /// The figure's bytes in `format`, at `size` or the figure's default.
    pub fn render(&self, format: Format, size: Option<(u32, u32)>) -> anyhow::Result<Vec<u8>> {
        let r = match self {
            Spec::Bifurcation(f) => bifurcation_figure(f, format, size.unwrap_or(BIFURCATION_SIZE)),
            Spec::Curve(f) => curve_figure(f, format, size.unwrap_or(CURVE_SIZE)),
            Spec::Map(f) => regime_map_figure(f, format, size.unwrap_or(REGIME_MAP_SIZE)),
        };
        r.map_err(|e| anyhow::anyhow!("rendering a figure: {e}"))
    }

    /// The figure's title.
    pub fn title(&self) -> &str {
        match self {
            Spec::Bifurcation(f) => &f.title,
            Spec::Curve(f) => &f.title,
            Spec::Map(f) => &f.title,
        }
    }
}

/// How complete a dataset is.
#[derive(Debug, Clone)]
pub struct Completeness {
    /// Committed summary rows.
    pub rows: usize,
    /// Jobs of the whole plan (from the manifest), when known.
    pub jobs: Option<u64>,
    /// `Some("partial: N of M jobs…")` when the dataset is not the complete plan.
    pub note: Option<String>,
}

/// Reads the completeness from the manifest and the committed rows.
pub fn completeness(m: &Value, rows: usize) -> Completeness {
    let note = partial_note(m, rows, "jobs");
    Completeness { rows, jobs: m["plan"]["jobs"].as_u64(), note }
}

/// `partial: N of M <units> (shard K of N, run not finished)` when a dataset holds fewer than the
/// manifest's `plan.<units>` (`jobs` of a sweep, `families` of a continuation), is one unmerged
/// shard, or its run did not finish; `None` when it is complete.
pub fn partial_note(m: &Value, written: usize, units: &str) -> Option<String> {
    let total = m["plan"][units].as_u64();
    let finished = !m["run"]["finished"].is_null();
    let merged = m["shard"]["merged"].as_bool().unwrap_or(false);
    let shard = match (m["shard"]["index"].as_u64(), m["shard"]["count"].as_u64()) {
        (Some(k), Some(n)) if n > 1 && !merged => Some((k, n)),
        _ => None,
    };
    let short = total.is_some_and(|t| (written as u64) < t);
    (!finished || short || shard.is_some()).then(|| {
        let mut s = match total {
            Some(t) => format!("partial: {written} of {t} {units}"),
            None => format!("partial: {written} {units}"),
        };
        if let Some((k, n)) = shard {
            s += &format!(" (shard {k} of {n})");
        }
        if !finished {
            s += if s.contains('(') { ", run not finished" } else { " (run not finished)" };
        }
        s
    })
}

/// Everything the figures of one dataset are made from.
pub struct DatasetView {
    /// The sweep's name.
    pub name: String,
    /// The manifest (`Null` when unreadable).
    pub manifest: Value,
    /// The committed summary table.
    pub summary: Table,
    /// The swept axes present as columns with more than one value, chain axis first.
    pub axes: Vec<String>,
    /// The chain axis (x of bifurcation diagrams and response curves).
    pub chain: String,
    /// How complete it is.
    pub completeness: Completeness,
    /// The located bifurcations (`bifurcations/`; empty when none).
    pub bifurcations: Vec<dataset::bifurcations::BifurcationRow>,
    /// The attractors of each job of a multi-start dataset (`attractors/`; empty when none).
    pub attractors: BTreeMap<u64, Vec<dataset::attractors::AttractorRow>>,
}

/// A label for an axis column.
pub fn axis_label(key: &str) -> String {
    match key {
        "omega" => "ω_h (mesh frequency)".into(),
        "backlash" => "backlash b".into(),
        "rpm" => "pinion speed (rpm)".into(),
        "mesh_hz" => "mesh frequency (Hz)".into(),
        k => k.to_string(),
    }
}

/// A label for a state column.
pub fn state_label(state: &str) -> String {
    match state {
        "lam" => "λ (lam)".into(),
        "dlam" => "dλ/dτ (dlam)".into(),
        s => s.to_string(),
    }
}

/// Distinct finite values of a numeric column.
fn distinct(v: &[Option<f64>]) -> Vec<f64> {
    let set: BTreeSet<u64> =
        v.iter().flatten().filter(|x| x.is_finite()).map(|x| x.to_bits()).collect();
    let mut out: Vec<f64> = set.into_iter().map(f64::from_bits).collect();
    out.sort_by(f64::total_cmp);
    out
}

impl DatasetView {
    /// Reads a dataset's manifest and summary.
    pub fn open(dir: &Path) -> anyhow::Result<DatasetView> {
        let manifest = dataset::read_manifest(dir).unwrap_or(Value::Null);
        // A torn or duplicated part is an error here as for every reader (the columns below are
        // read by name, so a schema older or newer than this binary's still plots).
        if let Err(
            e @ (dataset::DatasetError::CorruptPart { .. }
            | dataset::DatasetError::DuplicateJob { .. }),
        ) = dataset::read_summary(dir)
        {
            return Err(anyhow::Error::new(e).context("reading the summary"));
        }
        let summary = table::read_summary(dir).context("reading the summary")?;
        let name = manifest["sweep"]["name"]
            .as_str()
            .map(str::to_string)
            .unwrap_or_else(|| dir.display().to_string());
        let grid = &manifest["resolved"]["grid"];
        let chain = grid["chain"]
            .as_str()
            .filter(|c| summary.num(c).is_some())
            .unwrap_or("omega")
            .to_string();
        // Candidate axes: the chain, omega, backlash, then every grid key of the manifest.
        let mut candidates = vec![chain.clone(), "omega".into(), "backlash".into()];
        if let Some(obj) = grid.as_object() {
            candidates.extend(obj.keys().filter(|k| *k != "direction" && *k != "chain").cloned());
        }
        if let Some(list) = grid["axes"].as_array() {
            candidates.extend(list.iter().filter_map(|a| {
                a.as_str().map(str::to_string).or_else(|| a["key"].as_str().map(str::to_string))
            }));
        }
        let mut axes: Vec<String> = Vec::new();
        for c in candidates {
            if !axes.contains(&c) && summary.num(&c).is_some_and(|v| distinct(v).len() > 1) {
                axes.push(c);
            }
        }
        // A physical speed axis (`rpm`, `mesh_hz`) and `omega` are one axis (ω_h is the speed
        // times a constant): keep the chain's name for it (the speed key, whose unit the figures
        // then label), never both — else every speed would be a group of its own and the maps
        // a diagonal of speed against ω_h.
        if let Some(speed) = ["rpm", "mesh_hz"].into_iter().find(|s| axes.iter().any(|a| a == s)) {
            let drop = if chain == "omega" { speed } else { "omega" };
            if axes.iter().any(|a| a == "omega") {
                axes.retain(|a| a != drop);
            }
        }
        let completeness = completeness(&manifest, summary.rows);
        let bifurcations = dataset::bifurcations::read_bifurcations(dir).unwrap_or_default();
        let mut attractors: BTreeMap<u64, Vec<dataset::attractors::AttractorRow>> = BTreeMap::new();
        for a in dataset::attractors::read_attractors(dir).unwrap_or_default() {
            attractors.entry(a.job_id).or_default().push(a);
        }
        Ok(DatasetView {
            name,
            manifest,
            summary,
            axes,
            chain,
            completeness,
            bifurcations,
            attractors,
        })
    }

    fn text(&self, col: &str, i: usize) -> &str {
        self.summary.text(col).and_then(|c| c[i].as_deref()).unwrap_or("")
    }

    /// The bifurcations of the chains among `rows` in direction `d`, as points of the `xa` ×
    /// `ya` map (only maps over ω_h and backlash: the table's two coordinates); `unresolved`
    /// rows are left out.
    fn map_marks(&self, xa: &str, ya: &str, d: &str, rows: &[usize]) -> Vec<MapMark> {
        let coordinate = |b: &dataset::bifurcations::BifurcationRow, key: &str| match key {
            "omega" => Some(b.omega),
            "backlash" => Some(b.backlash),
            _ => None,
        };
        let ids: BTreeSet<u64> =
            rows.iter().filter_map(|&i| self.num("job_id", i)).map(|v| v as u64).collect();
        self.bifurcations
            .iter()
            .filter(|b| b.direction == d && b.kind != "unresolved" && ids.contains(&b.job_lo))
            .filter_map(|b| {
                Some(MapMark {
                    x: coordinate(b, xa)?,
                    y: coordinate(b, ya)?,
                    kind: b.kind.clone(),
                    located: b.is_located(),
                })
            })
            .collect()
    }

    /// Where a located bifurcation lies on the chain axis: its point when it was located on
    /// that axis; on a physical speed axis (`rpm`, `mesh_hz`, located on ω_h) ω_h over the
    /// manifest's conversion factor; `None` on any other axis.
    fn on_chain_axis(&self, b: &dataset::bifurcations::BifurcationRow) -> Option<f64> {
        if b.axis == self.chain {
            return Some(if b.axis == "backlash" { b.backlash } else { b.omega });
        }
        let speed = &self.manifest["resolved"]["grid"]["speed"];
        let factor = speed["omega_per_unit"].as_f64().filter(|f| *f > 0.0)?;
        (b.axis == "omega" && speed["key"].as_str() == Some(self.chain.as_str()))
            .then_some(b.omega / factor)
    }

    fn num(&self, col: &str, i: usize) -> Option<f64> {
        self.summary.num(col).and_then(|c| c[i])
    }

    /// The class shown for row `i` (failed rows as "failed").
    fn class(&self, i: usize) -> String {
        if self.text("status", i) == "failed" {
            "failed".into()
        } else {
            self.text("class", i).to_string()
        }
    }

    /// The contact regime shown for row `i` (failed rows as "failed").
    fn contact(&self, i: usize) -> String {
        if self.text("status", i) == "failed" {
            "failed".into()
        } else {
            self.text("contact", i).to_string()
        }
    }

    /// Groups of row indices by the values of the swept axes other than `skip`, with a file
    /// suffix and a title part for each group (one group without suffix when there is none).
    fn groups(&self, skip: &[&str]) -> Vec<(String, String, Vec<usize>)> {
        let others: Vec<&String> =
            self.axes.iter().filter(|a| !skip.contains(&a.as_str())).collect();
        let mut groups: BTreeMap<Vec<u64>, Vec<usize>> = BTreeMap::new();
        for i in 0..self.summary.rows {
            let key: Vec<u64> =
                others.iter().map(|a| self.num(a, i).unwrap_or(f64::NAN).to_bits()).collect();
            groups.entry(key).or_default().push(i);
        }
        let single = groups.len() == 1;
        let mut out: Vec<(String, String, Vec<usize>)> = groups
            .into_iter()
            .map(|(key, rows)| {
                let vals: Vec<f64> = key.iter().map(|b| f64::from_bits(*b)).collect();
                let suffix = if single {
                    String::new()
                } else {
                    others
                        .iter()
                        .zip(&vals)
                        .map(|(a, v)| {
                            if *a == "backlash" {
                                format!("-b{v:.4}")
                            } else {
                                format!("-{a}{v:.4}")
                            }
                        })
                        .collect()
                };
                let title = others
                    .iter()
                    .zip(&vals)
                    .map(|(a, v)| {
                        format!(
                            "{} = {}",
                            if *a == "backlash" { "b" } else { a.as_str() },
                            crate::plot::format_sig(*v, 4)
                        )
                    })
                    .collect::<Vec<_>>()
                    .join(", ");
                (suffix, title, rows)
            })
            .collect();
        out.sort_by(|a, b| {
            let ka: Vec<f64> =
                a.2.first()
                    .map(|&i| others.iter().map(|o| self.num(o, i).unwrap_or(0.0)).collect())
                    .unwrap_or_default();
            let kb: Vec<f64> =
                b.2.first()
                    .map(|&i| others.iter().map(|o| self.num(o, i).unwrap_or(0.0)).collect())
                    .unwrap_or_default();
            ka.partial_cmp(&kb).unwrap_or(std::cmp::Ordering::Equal)
        });
        out
    }

    /// The figures of the dataset with their file stems, and log lines about what was left out.
    /// `points`: the bifurcation diagrams' state and its values per job (`None`: no diagrams).
    pub fn figures(
        &self,
        points: Option<(&str, &SectionValues)>,
    ) -> (Vec<(String, Spec)>, Vec<String>) {
        let mut out = Vec::new();
        let mut log = Vec::new();
        let note = self.completeness.note.clone();
        let chain = self.chain.as_str();
        let has_chain = self.summary.num(chain).is_some();
        let chain_label = axis_label(chain);
        let dirs_of = |rows: &[usize]| -> BTreeSet<String> {
            rows.iter().map(|&i| self.text("direction", i).to_string()).collect()
        };
        // Bifurcation diagrams and response curves, per group of the other axes.
        if has_chain {
            for (suffix, gtitle, rows) in self.groups(&[chain]) {
                let dirs = dirs_of(&rows);
                let has_up = dirs.contains("up");
                let primary_dirs: &[&str] = &["up", "independent"];
                let label_primary = if has_up { "up" } else { "independent" };
                let in_dirs = |i: usize, ds: &[&str]| ds.contains(&self.text("direction", i));
                let with = |t: &str| {
                    if gtitle.is_empty() {
                        t.to_string()
                    } else {
                        format!("{t}, {gtitle}")
                    }
                };
                if let Some((state, by_job)) = points {
                    let series = |ds: &[&str], label: &str| -> Option<BifurcationSeries> {
                        // Every attractor of a multi-start job, each in its own class colour.
                        let jobs: Vec<BifurcationJob> = rows
                            .iter()
                            .filter(|&&i| in_dirs(i, ds))
                            .filter_map(|&i| {
                                let job = self.num("job_id", i)? as u64;
                                let x = self.num(chain, i)?;
                                let usual = BifurcationJob {
                                    x,
                                    class: self.class(i),
                                    values: by_job.get(&(job, 0)).cloned().unwrap_or_default(),
                                    lle: self.num("lle", i),
                                };
                                let others = self.attractors.get(&job).into_iter().flatten();
                                let others = others.filter(|a| a.attractor > 0).map(move |a| {
                                    BifurcationJob {
                                        x,
                                        class: a.class.clone(),
                                        values: by_job
                                            .get(&(job, a.attractor))
                                            .cloned()
                                            .unwrap_or_default(),
                                        lle: a.lle,
                                    }
                                });
                                Some(std::iter::once(usual).chain(others))
                            })
                            .flatten()
                            .collect();
                        (!jobs.is_empty()).then(|| BifurcationSeries { label: label.into(), jobs })
                    };
                    let (p, s) = (series(primary_dirs, label_primary), series(&["down"], "down"));
                    let pair = match (p, s) {
                        (Some(p), s) => Some((p, s)),
                        (None, Some(s)) => Some((s, None)),
                        (None, None) => None,
                    };
                    // The located points of this group's chains, marked on the axis.
                    let ids: BTreeSet<u64> = rows
                        .iter()
                        .filter_map(|&i| self.num("job_id", i))
                        .map(|v| v as u64)
                        .collect();
                    let marks: Vec<AxisMark> = self
                        .bifurcations
                        .iter()
                        // Located points only: a candidate no trial was spent on is a grid
                        // bracket, not a point.
                        .filter(|b| ids.contains(&b.job_lo) && b.is_located())
                        .filter_map(|b| {
                            Some(AxisMark {
                                x: self.on_chain_axis(b)?,
                                label: crate::plot::short_type(&b.kind).into(),
                            })
                        })
                        .collect();
                    // Where a multi-start job found several attractors.
                    let coexisting: Vec<f64> = rows
                        .iter()
                        .filter(|&&i| self.num("n_attractors", i).is_some_and(|n| n > 1.0))
                        .filter_map(|&i| self.num(chain, i))
                        .collect();
                    if let Some((primary, secondary)) = pair {
                        out.push((
                            format!("bifurcation{suffix}"),
                            Spec::Bifurcation(BifurcationFigure {
                                title: with(&format!("{} — bifurcation diagram", self.name)),
                                x_label: chain_label.clone(),
                                y_label: format!("{} at the Poincaré section", state_label(state)),
                                note: note.clone(),
                                primary,
                                secondary,
                                marks,
                                coexisting,
                            }),
                        ));
                    }
                }
                // Response curves: lam_pp (or lam_max − lam_min), lam_std, dlf when present.
                let xs: Vec<f64> =
                    distinct(&rows.iter().map(|&i| self.num(chain, i)).collect::<Vec<_>>());
                if xs.len() < 2 {
                    continue;
                }
                let mut panels = Vec::new();
                type Getter<'a> = Box<dyn Fn(usize) -> Option<f64> + 'a>;
                let mut quantities: Vec<(String, Getter)> = Vec::new();
                if self.summary.num("lam_pp").is_some() {
                    quantities.push((
                        "lam_pp (peak-to-peak λ)".into(),
                        Box::new(|i| self.num("lam_pp", i)),
                    ));
                } else if self.summary.num("lam_max").is_some()
                    && self.summary.num("lam_min").is_some()
                {
                    quantities.push((
                        "lam_max − lam_min (peak-to-peak λ)".into(),
                        Box::new(|i| Some(self.num("lam_max", i)? - self.num("lam_min", i)?)),
                    ));
                }
                if self.summary.num("lam_std").is_some() {
                    quantities.push((
                        "lam_std (RMS of the dynamic part)".into(),
                        Box::new(|i| self.num("lam_std", i)),
                    ));
                }
                if self.summary.num("dlf").is_some() {
                    quantities.push((
                        "dlf (dynamic load factor)".into(),
                        Box::new(|i| self.num("dlf", i)),
                    ));
                }
                for (label, get) in &quantities {
                    let curve = |ds: &[&str], name: &str| -> Option<CurveSeries> {
                        let points: Vec<(f64, f64)> = rows
                            .iter()
                            .filter(|&&i| in_dirs(i, ds) && self.text("status", i) != "failed")
                            .filter_map(|&i| Some((self.num(chain, i)?, get(i)?)))
                            .collect();
                        (!points.is_empty()).then(|| CurveSeries { label: name.into(), points })
                    };
                    let series: Vec<CurveSeries> =
                        [curve(primary_dirs, label_primary), curve(&["down"], "down")]
                            .into_iter()
                            .flatten()
                            .collect();
                    panels.push(CurvePanel { y_label: label.clone(), series });
                }
                if !panels.is_empty() {
                    let (stem, what) = if ["omega", "rpm", "mesh_hz"].contains(&chain) {
                        ("frequency-response", "frequency response")
                    } else {
                        ("response-curve", "response curve")
                    };
                    out.push((
                        format!("{stem}{suffix}"),
                        Spec::Curve(CurveFigure {
                            title: with(&format!("{} — {what}", self.name)),
                            x_label: chain_label.clone(),
                            note: note.clone(),
                            panels,
                        }),
                    ));
                }
            }
        } else {
            log.push(format!("the summary has no `{chain}` column: no bifurcation diagram"));
        }
        // Regime and contact maps for every pair of swept axes (the others at their first value).
        for a in 0..self.axes.len() {
            for b in a + 1..self.axes.len() {
                let (xa, ya) = (&self.axes[a], &self.axes[b]);
                let rest: Vec<(&String, f64)> = self
                    .axes
                    .iter()
                    .filter(|k| *k != xa && *k != ya)
                    .filter_map(|k| Some((k, *distinct(self.summary.num(k)?).first()?)))
                    .collect();
                let rows: Vec<usize> = (0..self.summary.rows)
                    .filter(|&i| rest.iter().all(|(k, v)| self.num(k, i) == Some(*v)))
                    .collect();
                let dirs = dirs_of(&rows);
                let at = rest
                    .iter()
                    .map(|(k, v)| format!("{k} = {}", crate::plot::format_sig(*v, 4)))
                    .collect::<Vec<_>>()
                    .join(", ");
                let pair = if xa == "omega" && ya == "backlash" {
                    String::new()
                } else {
                    format!("-{xa}-{ya}")
                };
                for d in &dirs {
                    let dsuffix = if dirs.len() == 1 { String::new() } else { format!("-{d}") };
                    let mut maps = vec![
                        ("regime-map", MapColouring::Class, "regime map"),
                        ("contact-map", MapColouring::Contact, "contact regimes"),
                    ];
                    if !self.attractors.is_empty() {
                        maps.push((
                            "attractors-map",
                            MapColouring::Attractors,
                            "coexisting attractors",
                        ));
                    }
                    for (stem, colouring, what) in maps {
                        let cells: Vec<RegimeCell> = rows
                            .iter()
                            .filter(|&&i| self.text("direction", i) == d)
                            .filter_map(|&i| {
                                Some(RegimeCell {
                                    x: self.num(xa, i)?,
                                    y: self.num(ya, i)?,
                                    category: match colouring {
                                        MapColouring::Class => self.class(i),
                                        MapColouring::Contact => self.contact(i),
                                        MapColouring::Attractors => {
                                            let n = self.num("n_attractors", i)?;
                                            crate::plot::attractor_count_label(n as u32)
                                        }
                                        // A sweep's maps are never stability charts.
                                        MapColouring::Stability => return None,
                                    },
                                })
                            })
                            .collect();
                        let mut title = format!("{} — {what} ({d})", self.name);
                        if !at.is_empty() {
                            title += &format!(", {at}");
                        }
                        let marks = self.map_marks(xa, ya, d, &rows);
                        out.push((
                            format!("{stem}{pair}{dsuffix}"),
                            Spec::Map(RegimeMapFigure {
                                title,
                                x_label: axis_label(xa),
                                y_label: axis_label(ya),
                                note: note.clone(),
                                colouring,
                                cells,
                                marks,
                                lines: Vec::new(),
                            }),
                        ));
                    }
                }
            }
        }
        (out, log)
    }
}

/// The stored states (the manifest's `resolved.output.states`, else the points' columns).
pub fn stored_states(dir: &Path, m: &Value) -> anyhow::Result<Vec<String>> {
    if let Some(list) = m["resolved"]["output"]["states"].as_array() {
        return Ok(list.iter().filter_map(|s| s.as_str().map(str::to_string)).collect());
    }
    Ok(dataset::read_points(dir).context("reading the points")?.state_names)
}

/// Picks the bifurcation diagrams' state: `requested` (exit 2 when not stored), else `lam`, else
/// the first stored state (with a log line); `None` when nothing is stored.
pub fn choose_state(
    requested: Option<&str>,
    states: &[String],
) -> anyhow::Result<(Option<String>, Option<String>)> {
    if let Some(s) = requested {
        if !states.iter().any(|x| x == s) {
            bad_input!(
                "--state {s}: the dataset stores no such state (it stores: {})",
                if states.is_empty() { "none".to_string() } else { states.join(", ") }
            );
        }
        return Ok((Some(s.to_string()), None));
    }
    if states.iter().any(|x| x == "lam") {
        return Ok((Some("lam".into()), None));
    }
    Ok(match states.first() {
        Some(s) => (
            Some(s.clone()),
            Some(format!(
                "the dataset stores no `lam` column: the bifurcation diagrams show `{s}`"
            )),
        ),
        None => (None, Some("the dataset stores no section points: no bifurcation diagram".into())),
    })
}

/// The section values of `state` per job and attractor (0 unless the dataset is
/// multi-start).
pub fn points_by_job(dir: &Path, state: &str) -> anyhow::Result<SectionValues> {
    let points = dataset::read_points(dir).context("reading the points")?;
    let mut by_job: SectionValues = BTreeMap::new();
    let attractor = |i: usize| points.points.attractor.as_ref().map_or(0, |a| a[i]);
    if let Some(values) = points.state(state) {
        for (i, (job, v)) in points.points.job_id.iter().zip(values).enumerate() {
            if v.is_finite() {
                by_job.entry((*job, attractor(i))).or_default().push(*v);
            }
        }
    }
    Ok(by_job)
}

/// Section values of one state per (job id, attractor).
pub type SectionValues = BTreeMap<(u64, u32), Vec<f64>>;
