//! `facegear plot` of a continuation dataset (the branches of each family) and
//! `facegear plot SWEEP_DIR --branches CONT_DIR` (the branches over the brute-force points of
//! the sweep at the same backlash).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde_json::Value;

use crate::continue_cmd::FORMAT;
use crate::dataset::branches::{self, BranchRow};
use crate::dataset::{self};
use crate::failure::bad_input;
use crate::plot::branches::{
    branches_figure, BranchCurve, BranchPoint, BranchesFigure, SpecialPoint, SweepOverlay,
    BRANCHES_SIZE,
};
use crate::plot::{regime_map_figure, MapLine, RegimeMapFigure, REGIME_MAP_SIZE};
use crate::plot_cmd::{axis_label, points_by_job, state_label, DatasetView, PlotOptions};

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

/// Reads every family of a continuation dataset; `state` picks the section coordinate
/// (default `lam`; exit 2 when a family does not store it).
fn families(dir: &Path, state: &str) -> anyhow::Result<Vec<Family>> {
    let mut out = Vec::new();
    for path in branches::family_files(dir)?.values() {
        let f =
            branches::open_family(path).with_context(|| format!("reading {}", path.display()))?;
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
    Ok(out)
}

/// The partial-dataset note of a continuation manifest (`None` when complete).
fn note(m: &Value, written: usize) -> Option<String> {
    let total = m["plan"]["families"].as_u64();
    let merged = m["shard"]["merged"].as_bool().unwrap_or(false);
    let shard = match (m["shard"]["index"].as_u64(), m["shard"]["count"].as_u64()) {
        (Some(k), Some(n)) if n > 1 && !merged => Some((k, n)),
        _ => None,
    };
    let finished = !m["run"]["finished"].is_null();
    let short = total.is_some_and(|t| (written as u64) < t);
    (!finished || short || shard.is_some()).then(|| {
        let mut s = match total {
            Some(t) => format!("partial: {written} of {t} families"),
            None => format!("partial: {written} families"),
        };
        if let Some((k, n)) = shard {
            s += &format!(" (shard {k} of {n})");
        }
        if !finished {
            s += " (run not finished)";
        }
        s
    })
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

fn write(
    out_dir: &Path,
    stem: &str,
    fig: &BranchesFigure,
    opts: &PlotOptions,
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let mut written = Vec::new();
    for &format in &opts.formats {
        let bytes = branches_figure(fig, format, opts.size.unwrap_or(BRANCHES_SIZE))
            .map_err(|e| anyhow::anyhow!("rendering a figure: {e}"))?;
        let file = out_dir.join(format!("{stem}.{}", format.extension()));
        std::fs::write(&file, bytes).with_context(|| format!("writing {}", file.display()))?;
        written.push(file);
    }
    Ok(written)
}

/// `facegear plot CONT_DIR`: `branches[-b<b>].png/svg`, one figure per family.
pub fn plot_continuation(dir: &Path, opts: &PlotOptions) -> anyhow::Result<Vec<PathBuf>> {
    let m = dataset::read_manifest(dir).unwrap_or(Value::Null);
    let state = opts.state.clone().unwrap_or_else(|| "lam".into());
    let fams = families(dir, &state)?;
    let name = m["sweep"]["name"].as_str().unwrap_or("continuation").to_string();
    let note = note(&m, fams.len());
    if let Some(n) = &note {
        eprintln!("facegear: {n}: the figures say so");
    }
    let out_dir = opts.out.clone().unwrap_or_else(|| dir.to_path_buf());
    let mut written = Vec::new();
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
        written.extend(write(
            &out_dir,
            &format!("branches{}", suffix(fams.len(), f.backlash)),
            &fig,
            opts,
        )?);
    }
    if fams.len() > 1 {
        written.extend(two_parameter_figure(&fams, &name, note, &out_dir, opts)?);
    }
    Ok(written)
}

/// `two-parameter.png/svg`: the special points of every family joined into curves in the
/// ω_h × b plane ([`crate::two_parameter`]).
fn two_parameter_figure(
    fams: &[Family],
    name: &str,
    note: Option<String>,
    out_dir: &Path,
    opts: &PlotOptions,
) -> anyhow::Result<Vec<PathBuf>> {
    let rows: Vec<BranchRow> = fams.iter().flat_map(|f| f.rows.iter().cloned()).collect();
    let curves = crate::two_parameter::curves(&rows);
    let fig = RegimeMapFigure {
        title: format!("{name} — two-parameter curves over {} backlash values", fams.len()),
        x_label: axis_label("omega"),
        y_label: axis_label("backlash"),
        note,
        lines: curves.into_iter().map(|c| MapLine { kind: c.label, points: c.points }).collect(),
        ..RegimeMapFigure::default()
    };
    let mut written = Vec::new();
    for &format in &opts.formats {
        let bytes = regime_map_figure(&fig, format, opts.size.unwrap_or(REGIME_MAP_SIZE))
            .map_err(|e| anyhow::anyhow!("rendering a figure: {e}"))?;
        let file = out_dir.join(format!("two-parameter.{}", format.extension()));
        std::fs::write(&file, bytes).with_context(|| format!("writing {}", file.display()))?;
        written.push(file);
    }
    Ok(written)
}

/// `facegear plot SWEEP_DIR --branches CONT_DIR`: `branches-over-sweep[-b<b>].png/svg`, each
/// family over the sweep's jobs at its backlash (up, down and independent as separate series).
pub fn plot_overlay(
    sweep_dir: &Path,
    cont_dir: &Path,
    opts: &PlotOptions,
) -> anyhow::Result<Vec<PathBuf>> {
    if !is_continuation(cont_dir) {
        bad_input!(
            "--branches {}: not a continuation dataset (made by `facegear continue`)",
            cont_dir.display()
        );
    }
    let state = opts.state.clone().unwrap_or_else(|| "lam".into());
    let fams = families(cont_dir, &state)?;
    let view = DatasetView::open(sweep_dir)?;
    let by_job = points_by_job(sweep_dir, &state)?;
    let cm = dataset::read_manifest(cont_dir).unwrap_or(Value::Null);
    let note = note(&cm, fams.len()).or_else(|| view.completeness.note.clone());
    let s = &view.summary;
    let num = |c: &str, i: usize| s.num(c).and_then(|v| v[i]);
    let text = |c: &str, i: usize| s.text(c).and_then(|v| v[i].clone()).unwrap_or_default();
    let out_dir = opts.out.clone().unwrap_or_else(|| sweep_dir.to_path_buf());
    let mut written = Vec::new();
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
            eprintln!(
                "facegear: the sweep has no jobs at b = {}: branches-over-sweep drawn without it",
                f.backlash
            );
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
        written.extend(write(
            &out_dir,
            &format!("branches-over-sweep{}", suffix(fams.len(), f.backlash)),
            &fig,
            opts,
        )?);
    }
    Ok(written)
}
