//! `facegear plot` (bifurcation diagrams against the chain axis with the Lyapunov panel, up and
//! down overlaid; frequency-response curves; regime and contact maps for every pair of swept
//! axes — the figures of a [`DatasetView`]), the `figures.json` record, and the replot of stale
//! figures after a completing `--resume`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use serde_json::{json, Value};

use crate::cli::{FigureFormats, PlotArgs};
use crate::dataset::{self};
use crate::failure::bad_input;
use crate::plot::Format;
use crate::view::{choose_state, points_by_job, stored_states, DatasetView, PlotOptions};

/// The record of the last `plot` of a dataset (in the dataset directory), so that a sweep that
/// completes after a plot of its partial dataset replots the stale figures.
pub const FIGURES_RECORD: &str = "figures.json";

/// Runs `facegear plot DIR`.
pub fn run(args: &PlotArgs) -> anyhow::Result<ExitCode> {
    if !args.dir.join(dataset::FINGERPRINT_FILE).exists() {
        bad_input!(
            "{} is not a facegear dataset (no {} file)",
            args.dir.display(),
            dataset::FINGERPRINT_FILE
        );
    }
    let opts = PlotOptions {
        formats: args.format.list(),
        state: args.state.clone(),
        out: args.out.clone(),
        size: args.size,
    };
    if crate::stability_report::is_stability(&args.dir) {
        let out = opts.out.clone().unwrap_or_else(|| args.dir.clone());
        for p in crate::plot::stability::write_chart(&args.dir, &out, &opts.formats, opts.size)? {
            println!("wrote {}", p.display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    if crate::branch_plot::is_continuation(&args.dir) {
        if args.branches.is_some() {
            bad_input!(
                "--branches goes with a sweep dataset; {} is a continuation",
                args.dir.display()
            );
        }
        for p in crate::branch_plot::plot_continuation(&args.dir, &opts)? {
            println!("wrote {}", p.display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    // `--branches` is checked (and its figures made) before any figure is written.
    let overlay = match &args.branches {
        Some(cont) => {
            Some(crate::branch_plot::overlay_figures(&args.dir, cont, opts.state.as_deref())?)
        }
        None => None,
    };
    for p in plot_dir_with(&args.dir, &opts)? {
        println!("wrote {}", p.display());
    }
    if let Some(figures) = overlay {
        let out_dir = opts.out.clone().unwrap_or_else(|| args.dir.clone());
        for p in crate::branch_plot::write_all(&out_dir, &figures, &opts)? {
            println!("wrote {}", p.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Renders a dataset's figures into its directory with the default options.
pub fn plot_dir(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    plot_dir_with(dir, &PlotOptions::default())
}

/// Renders a dataset's figures; returns the files written. Logs on stderr what it left out and
/// whether the dataset is partial; records what it wrote in [`FIGURES_RECORD`].
pub fn plot_dir_with(dir: &Path, opts: &PlotOptions) -> anyhow::Result<Vec<PathBuf>> {
    let view = DatasetView::open(dir)?;
    let states = stored_states(dir, &view.manifest)?;
    let (state, state_log) = choose_state(opts.state.as_deref(), &states)?;
    if view.summary.rows == 0 {
        anyhow::bail!("{} has no committed rows yet: nothing to plot", dir.display());
    }
    let by_job = match &state {
        Some(s) => Some(points_by_job(dir, s)?),
        None => None,
    };
    let (figures, mut log) = view.figures(state.as_deref().zip(by_job.as_ref()));
    log.extend(state_log);
    if let Some(n) = &view.completeness.note {
        log.push(format!("{n}: the figures say so; replot when the sweep is complete"));
    }
    for line in &log {
        eprintln!("facegear: {line}");
    }
    let out_dir = opts.out.clone().unwrap_or_else(|| dir.to_path_buf());
    std::fs::create_dir_all(&out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let mut written = Vec::new();
    for (stem, spec) in &figures {
        for &format in &opts.formats {
            let bytes = spec.render(format, opts.size)?;
            let file = out_dir.join(format!("{stem}.{}", format.extension()));
            std::fs::write(&file, bytes).with_context(|| format!("writing {}", file.display()))?;
            written.push(file);
        }
    }
    if written.is_empty() {
        anyhow::bail!("nothing to plot in {}", dir.display());
    }
    let record = json!({
        "rows": view.completeness.rows,
        "jobs": view.completeness.jobs,
        "partial": view.completeness.note,
        "state": state,
        "out": opts.out,
        "formats": opts.formats.iter().map(|f| f.extension()).collect::<Vec<_>>(),
        "size": opts.size.map(|(w, h)| [w, h]),
        "files": written,
    });
    if let Err(e) = std::fs::write(dir.join(FIGURES_RECORD), serde_json::to_string_pretty(&record)?)
    {
        eprintln!("facegear: could not record the figures in {}: {e}", dir.display());
    }
    Ok(written)
}

/// After a sweep completes: when the dataset's figures were last drawn from a partial dataset,
/// replots them with the same options (returns the files; empty when nothing was stale).
pub fn replot_stale(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let Ok(text) = std::fs::read_to_string(dir.join(FIGURES_RECORD)) else { return Ok(Vec::new()) };
    let Ok(rec) = serde_json::from_str::<Value>(&text) else { return Ok(Vec::new()) };
    if rec["partial"].is_null() {
        return Ok(Vec::new());
    }
    let formats: Vec<Format> = rec["formats"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|f| match f.as_str()? {
                    "png" => Some(Format::Png),
                    "svg" => Some(Format::Svg),
                    _ => None,
                })
                .collect()
        })
        .unwrap_or_default();
    let size = rec["size"]
        .as_array()
        .and_then(|a| Some((a.first()?.as_u64()? as u32, a.get(1)?.as_u64()? as u32)));
    let opts = PlotOptions {
        formats: if formats.is_empty() { FigureFormats::Both.list() } else { formats },
        state: rec["state"].as_str().map(str::to_string),
        out: rec["out"].as_str().map(PathBuf::from),
        size,
    };
    eprintln!(
        "facegear: the figures were drawn from the partial dataset ({}): replotting",
        rec["partial"].as_str().unwrap_or("partial")
    );
    let written = plot_dir_with(dir, &opts)?;
    // A partial dataset can name its figures differently (one direction present: no `-up`
    // suffix); the files the partial plot wrote that this one did not are stale, and go.
    let stale = rec["files"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|f| f.as_str().map(PathBuf::from))
        .filter(|f| !written.contains(f) && f.is_file());
    for f in stale {
        match std::fs::remove_file(&f) {
            Ok(()) => eprintln!("facegear: removed the stale figure {}", f.display()),
            Err(e) => eprintln!("facegear: could not remove the stale figure {}: {e}", f.display()),
        }
    }
    Ok(written)
}
