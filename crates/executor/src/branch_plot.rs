//! `facegear plot` of a continuation dataset (the branches of each family) and
//! `facegear plot SWEEP_DIR --branches CONT_DIR` (the branches over the brute-force points of
//! the sweep at the same backlash, and the two-parameter curves over the sweep's ω_h × b regime
//! map).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde_json::Value;

use crate::dataset::branches::{self, BranchRow};
use crate::dataset::CONTINUATION_FORMAT as FORMAT;
use crate::dataset::{self};
use crate::failure::bad_input;
use crate::plot::branches::{
    branches_figure, BranchCurve, BranchPoint, BranchesFigure, SpecialPoint, SweepOverlay,
    BRANCHES_SIZE,
};
use crate::plot::{regime_map_figure, Format, MapLine, RegimeMapFigure, REGIME_MAP_SIZE};
use crate::view::{axis_label, points_by_job, state_label, DatasetView, PlotOptions, Spec};

/// Whether `dir` holds a continuation dataset (its manifest's format, else a `branches/`
/// directory without a `summary/`).
pub fn is_continuation(dir: &Path) -> bool {
    match dataset::read_manifest(dir) {
        Ok(m) => m["format"] == FORMAT,
        Err(_) => dir.join(branches::BRANCHES_DIR).is_dir() && !dir.join("summary").is_dir(),
    }
}

/// One family's rows with the index of the plotted state.
struct Family {
    backlash: f64,
    rows: Vec<BranchRow>,
    state: usize,
}

/// Reads every family of a continuation dataset; `state` picks the section coordinate (exit 2
/// when a family does not store it; default `lam`, or, when the families do not store it
/// (`[output] states`), the first state stored, with a log line). Returns the families and the
/// state drawn.
fn families(dir: &Path, state: Option<&str>) -> anyhow::Result<(Vec<Family>, String)> {
    let mut out = Vec::new();
    let mut chosen = state.map(str::to_string);
    for path in branches::family_files(dir)?.values() {
        let f =
            branches::open_family(path).with_context(|| format!("reading {}", path.display()))?;
        let state = chosen.get_or_insert_with(|| {
            if f.state_names.iter().any(|s| s == "lam") || f.state_names.is_empty() {
                return "lam".to_string();
            }
            eprintln!(
                "facegear: {} stores no lam; drawing {} (choose with --state)",
                dir.display(),
                f.state_names[0]
            );
            f.state_names[0].clone()
        });
        let Some(state_ix) = f.state_names.iter().position(|s| s == state) else {
            bad_input!(
                "--state {state}: {} stores no such state (it stores: {})",
                path.display(),
                f.state_names.join(", ")
            );
        };
        let backlash = f.rows.first().map_or(f64::NAN, |r| r.backlash);
        out.push(Family { backlash, rows: f.rows, state: state_ix });
    }
    if out.is_empty() {
        anyhow::bail!("{} has no branches written yet: nothing to plot", dir.display());
    }
    Ok((out, chosen.unwrap_or_else(|| "lam".into())))
}

/// The partial-dataset note of a continuation manifest (`None` when complete).
fn note(m: &Value, written: usize) -> Option<String> {
    crate::view::partial_note(m, written, "families")
}

fn point(r: &BranchRow, state: usize) -> BranchPoint {
    BranchPoint {
        x: r.omega,
        section: r.state.get(state).copied().unwrap_or(f64::NAN),
        max: r.lam_max,
        pp: r.lam_pp,
        stable: r.stable,
    }
}

/// The branches and special points of one family.
fn curves(f: &Family) -> (Vec<BranchCurve>, Vec<SpecialPoint>) {
    let mut by_branch: BTreeMap<u32, BranchCurve> = BTreeMap::new();
    let mut specials = Vec::new();
    for r in &f.rows {
        let p = point(r, f.state);
        by_branch
            .entry(r.branch)
            .or_insert_with(|| BranchCurve { period: r.period, points: Vec::new() })
            .points
            .push(p);
        if let Some(l) = &r.label {
            specials.push(SpecialPoint { at: p, label: l.clone() });
        }
    }
    (by_branch.into_values().collect(), specials)
}

fn suffix(n: usize, b: f64) -> String {
    if n > 1 {
        format!("-b{b:.4}")
    } else {
        String::new()
    }
}

/// A figure of a continuation dataset, ready to render.
pub enum Figure {
    /// The branches of one family (over a sweep's points or alone).
    Branches(BranchesFigure),
    /// Two-parameter curves, over a regime map or without cells.
    Map(RegimeMapFigure),
}

impl Figure {
    /// The figure's bytes in `format`, at `size` or the figure's default.
    pub fn render(&self, format: Format, size: Option<(u32, u32)>) -> anyhow::Result<Vec<u8>> {
        match self {
            Figure::Branches(f) => branches_figure(f, format, size.unwrap_or(BRANCHES_SIZE)),
            Figure::Map(f) => regime_map_figure(f, format, size.unwrap_or(REGIME_MAP_SIZE)),
        }
        .map_err(|e| anyhow::anyhow!("rendering a figure: {e}"))
    }

    /// The figure's title.
    pub fn title(&self) -> &str {
        match self {
            Figure::Branches(f) => &f.title,
            Figure::Map(f) => &f.title,
        }
    }
}

/// Figures with their file stems.
pub type Figures = Vec<(String, Figure)>;

/// Renders `figures` as `out_dir/<stem>.<format>` in every format of `opts`.
pub fn write_all(
    out_dir: &Path,
    figures: &[(String, Figure)],
    opts: &PlotOptions,
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let mut written = Vec::new();
    for (stem, fig) in figures {
        for &format in &opts.formats {
            let bytes = fig.render(format, opts.size)?;
            let file = out_dir.join(format!("{stem}.{}", format.extension()));
            std::fs::write(&file, bytes).with_context(|| format!("writing {}", file.display()))?;
            written.push(file);
        }
    }
    Ok(written)
}

/// `facegear plot CONT_DIR`: `branches[-b<b>].png/svg`, one figure per family, and
/// `two-parameter.png/svg` with two families or more.
pub fn plot_continuation(dir: &Path, opts: &PlotOptions) -> anyhow::Result<Vec<PathBuf>> {
    let (figures, note) = continuation_figures(dir, opts.state.as_deref())?;
    if let Some(n) = &note {
        eprintln!("facegear: {n}: the figures say so");
    }
    let out_dir = opts.out.clone().unwrap_or_else(|| dir.to_path_buf());
    write_all(&out_dir, &figures, opts)
}

/// The figures of a continuation dataset with their file stems, and its partial-dataset note.
/// `state`: the section coordinate (default `lam`).
pub fn continuation_figures(
    dir: &Path,
    state: Option<&str>,
) -> anyhow::Result<(Figures, Option<String>)> {
    let m = dataset::read_manifest(dir).unwrap_or(Value::Null);
    let (fams, state) = families(dir, state)?;
    let name = m["sweep"]["name"].as_str().unwrap_or("continuation").to_string();
    let note = note(&m, fams.len());
    let mut out = Vec::new();
    for f in &fams {
        let (branches, specials) = curves(f);
        let fig = BranchesFigure {
            title: format!(
                "{name} — branches of periodic orbits, b = {}",
                crate::plot::format_sig(f.backlash, 4)
            ),
            x_label: axis_label("omega"),
            section_label: format!("{} at the section", state_label(&state)),
            note: note.clone(),
            branches,
            specials,
            overlays: Vec::new(),
        };
        out.push((format!("branches{}", suffix(fams.len(), f.backlash)), Figure::Branches(fig)));
    }
    if fams.len() > 1 {
        let fig = RegimeMapFigure {
            title: format!("{name} — two-parameter curves over {} backlash values", fams.len()),
            x_label: axis_label("omega"),
            y_label: axis_label("backlash"),
            note: note.clone(),
            lines: map_lines(&fams),
            ..RegimeMapFigure::default()
        };
        out.push(("two-parameter".into(), Figure::Map(fig)));
    }
    Ok((out, note))
}

/// The special points of every family joined into curves in the ω_h × b plane
/// ([`crate::two_parameter`]), as lines of a regime map.
fn map_lines(fams: &[Family]) -> Vec<MapLine> {
    let rows: Vec<BranchRow> = fams.iter().flat_map(|f| f.rows.iter().cloned()).collect();
    crate::two_parameter::curves(&rows)
        .into_iter()
        .map(|c| MapLine { points: c.xy(), kind: c.label })
        .collect()
}

/// `facegear plot SWEEP_DIR --branches CONT_DIR`: `branches-over-sweep[-b<b>]`, each family
/// over the sweep's jobs at its backlash (up, down and independent as separate series), and
/// the two-parameter curves over the regime maps; the figures, nothing written: exit 2 when
/// CONT_DIR is no continuation dataset, does not store `state` (default `lam`), or has no
/// family at a backlash value of the sweep and no two families to draw over its regime map. A
/// family at a backlash value the sweep does not hold gets no figure (a log line says so).
pub fn overlay_figures(
    sweep_dir: &Path,
    cont_dir: &Path,
    state: Option<&str>,
) -> anyhow::Result<Figures> {
    if !is_continuation(cont_dir) {
        bad_input!(
            "--branches {}: not a continuation dataset (made by `facegear continue`)",
            cont_dir.display()
        );
    }
    let (fams, state) = families(cont_dir, state)?;
    let view = DatasetView::open(sweep_dir)?;
    let by_job = points_by_job(sweep_dir, &state)?;
    let cm = dataset::read_manifest(cont_dir).unwrap_or(Value::Null);
    let note = note(&cm, fams.len()).or_else(|| view.completeness.note.clone());
    let s = &view.summary;
    let num = |c: &str, i: usize| s.num(c).and_then(|v| v[i]);
    let text = |c: &str, i: usize| s.text(c).and_then(|v| v[i].clone()).unwrap_or_default();
    let mut figures = Vec::new();
    let mut missing = Vec::new();
    for f in &fams {
        let tol = 1e-9 * f.backlash.abs().max(1.0);
        let mut overlays: BTreeMap<String, SweepOverlay> = BTreeMap::new();
        for i in 0..s.rows {
            if num("backlash", i).is_none_or(|b| (b - f.backlash).abs() > tol)
                || text("status", i) == "failed"
            {
                continue;
            }
            let Some(x) = num("omega", i) else { continue };
            let dir = text("direction", i);
            let class = text("class", i);
            let o = overlays.entry(dir.clone()).or_insert_with(|| SweepOverlay {
                label: format!("sweep {dir}"),
                ..Default::default()
            });
            if let Some(job) = num("job_id", i) {
                for v in by_job.get(&(job as u64, 0)).into_iter().flatten() {
                    o.section.push((x, *v, class.clone()));
                }
            }
            if let Some(v) = num("lam_max", i) {
                o.max.push((x, v));
            }
            let pp = num("lam_pp", i).or_else(|| Some(num("lam_max", i)? - num("lam_min", i)?));
            if let Some(v) = pp {
                o.pp.push((x, v));
            }
        }
        if overlays.is_empty() {
            missing.push(crate::plot::format_sig(f.backlash, 6));
            continue;
        }
        // "up" first (the darker dots), then "down", then anything else.
        let mut list: Vec<SweepOverlay> = Vec::new();
        for key in ["up", "independent", "down"] {
            if let Some(o) = overlays.remove(key) {
                list.push(o);
            }
        }
        list.extend(overlays.into_values());
        let (branches, specials) = curves(f);
        let fig = BranchesFigure {
            title: format!(
                "{} — branches over the sweep, b = {}",
                view.name,
                crate::plot::format_sig(f.backlash, 4)
            ),
            x_label: axis_label("omega"),
            section_label: format!("{} at the section", state_label(&state)),
            note: note.clone(),
            branches,
            specials,
            overlays: list,
        };
        figures.push((
            format!("branches-over-sweep{}", suffix(fams.len(), f.backlash)),
            Figure::Branches(fig),
        ));
    }
    if fams.len() > 1 {
        figures.extend(curves_over_maps(&view, &fams, note.as_ref()));
    }
    missing_families(cont_dir, s, &missing, figures.is_empty())?;
    Ok(figures)
}

/// Logs the families at backlash values `missing` that the sweep `s` does not hold; exit 2
/// when no figure is left (`nothing`).
fn missing_families(
    cont_dir: &Path,
    s: &crate::plot::table::Table,
    missing: &[String],
    nothing: bool,
) -> anyhow::Result<()> {
    if missing.is_empty() {
        return Ok(());
    }
    let holds = held_backlash(s);
    if nothing {
        bad_input!(
            "--branches {}: the sweep holds no job at the continuation's backlash value(s) b = {} (it holds b = {holds}), and there is no regime map to draw two families over",
            cont_dir.display(),
            missing.join(", ")
        );
    }
    eprintln!(
        "facegear: the sweep holds no job at b = {} (it holds b = {holds}): no branches-over-sweep figure for {}",
        missing.join(", "),
        if missing.len() == 1 { "that family" } else { "those families" }
    );
    Ok(())
}

/// The backlash values of a sweep's summary rows, in order, as text.
fn held_backlash(s: &crate::plot::table::Table) -> String {
    let mut values: Vec<f64> = s.num("backlash").unwrap_or(&[]).iter().flatten().copied().collect();
    values.sort_by(f64::total_cmp);
    values.dedup();
    values.iter().map(|b| crate::plot::format_sig(*b, 6)).collect::<Vec<_>>().join(", ")
}

/// `two-parameter-over-map[-<direction>]`: the two-parameter curves of the families drawn over
/// the sweep's ω_h × b regime map of each direction (the sweep's cells and located points, the
/// continuation's curves). None, with a log line, when the sweep has no such map.
fn curves_over_maps(
    view: &DatasetView,
    fams: &[Family],
    note: Option<&String>,
) -> Vec<(String, Figure)> {
    let lines = map_lines(fams);
    let mut out = Vec::new();
    let (maps, _) = view.figures(None);
    for (stem, spec) in maps {
        let Spec::Map(mut fig) = spec else { continue };
        // The class map over (omega, backlash): `regime-map` or `regime-map-<direction>`.
        let Some(rest) = stem.strip_prefix("regime-map") else { continue };
        if !(rest.is_empty() || ["-up", "-down", "-independent"].contains(&rest)) {
            continue;
        }
        fig.title =
            format!("{} with the two-parameter curves of {} families", fig.title, fams.len());
        fig.lines = lines.clone();
        if fig.note.is_none() {
            fig.note = note.cloned();
        }
        out.push((format!("two-parameter-over-map{rest}"), Figure::Map(fig)));
    }
    if out.is_empty() {
        eprintln!(
            "facegear: the sweep has no omega x backlash regime map: no two-parameter-over-map figure"
        );
    }
    out
}
