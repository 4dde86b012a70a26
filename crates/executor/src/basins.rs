//! `facegear basins`: the basins of attraction of one operating point in a plane of initial
//! conditions (README "Basins of attraction").
//!
//! The plane is spanned by two named states; every other state starts at the static
//! equilibrium. Its `nx × ny` cells (centres) are each one start, classified with the core's
//! [`Catalog`] of attractors:
//! 1. *sequential*: the static equilibrium's full response is attractor 0, then the cells of a
//!    coarse sub-grid ([`COARSE_SIDE`] × [`COARSE_SIDE`] evenly spread cells, fewer on a smaller
//!    grid) are run and recorded in cell order;
//! 2. *parallel*, on the rayon pool: the other cells in blocks of [`BLOCK_CELLS`] in cell order,
//!    each block classified against the catalog as it stood after the block before (frozen while
//!    the block runs), then recorded in cell order — an attractor found in a block gets its id
//!    in cell order and captures the starts of the later blocks.
//!
//! The blocks are fixed by the grid, not by the threads, so the rows are the same at any
//! `--threads`.

use std::io::IsTerminal;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use anyhow::Context;
use facegear_core::attractors::{Catalog, Fate, Kind, MatchConfig, Outcome};
use facegear_core::model::{FaceGear, State, STATE_NAMES};
use facegear_core::Params;
use rayon::prelude::*;
use serde_json::{json, Value};

/// How basin cells are told apart: the sweeps' rules, except that quasi-periodic and chaotic
/// sets capture a cell that stays near them for 128 consecutive periods. A plane has tens of
/// thousands of cells and a torus basin would otherwise cost each a full analysis; the price,
/// stated in the README, is that a start in a long chaotic transient that settles elsewhere
/// later is counted for the set (seen in sweeps near ω_h = 1.2675).
const BASIN_MATCH: MatchConfig = MatchConfig {
    rel_tol: 1e-2,
    set_rel_tol: 0.1,
    capture_sections: 16,
    set_capture_sections: Some(128),
    capture_periods: None,
};

use crate::cli::BasinsArgs;
use crate::dataset::basins::{write_attractors, write_basins, AttractorRow, CellRow};
use crate::dataset::{self, DirLock};
use crate::failure::{bad, bad_input};
use crate::job::{job_class, response_config, Workspace};
use crate::manifest::{self, params_json, solver_json, GIT_REVISION, VERSION};
use crate::plot::basins::{basin_figure, BasinAttractor, BasinFigure, BASIN_SIZE};
use crate::plot::format_sig;
use crate::response_cmd::{check_omega, load_params, run_settings, RunSettings};
use crate::signals::Interrupt;
use crate::sweep::{check_output_location, resolve_threads};

/// Largest number of cells along either side of `--grid`.
pub const GRID_MAX_SIDE: usize = 2048;
/// Cells per side of the coarse sub-grid run sequentially first.
pub const COARSE_SIDE: usize = 8;
/// Cells per block of the parallel phase.
pub const BLOCK_CELLS: usize = 4096;
/// The manifest's `format`.
const FORMAT: &str = "facegear-basins/1";

/// The plane of initial conditions: two states, their extents and the cells.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Indices (in [`STATE_NAMES`]) of the two states.
    pub states: [usize; 2],
    /// `(lo, hi)` of each state.
    pub range: [(f64, f64); 2],
    /// Cells along each state.
    pub cells: [usize; 2],
}

impl Plane {
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.cells[0] * self.cells[1]
    }

    /// `(ix, iy)` of cell `c` (row-major: `c = iy · nx + ix`).
    pub fn index(&self, c: usize) -> (usize, usize) {
        (c % self.cells[0], c / self.cells[0])
    }

    /// The centre of cell `c`.
    pub fn centre(&self, c: usize) -> (f64, f64) {
        let (ix, iy) = self.index(c);
        let at = |k: usize, i: usize| {
            let (lo, hi) = self.range[k];
            lo + (i as f64 + 0.5) * (hi - lo) / self.cells[k] as f64
        };
        (at(0, ix), at(1, iy))
    }

    /// The start of cell `c`: `base` (the static equilibrium) with the plane's two states set.
    pub fn start(&self, base: &State, c: usize) -> State {
        let (x, y) = self.centre(c);
        let mut s = *base;
        s[self.states[0]] = x;
        s[self.states[1]] = y;
        s
    }

    /// The cells of the coarse sub-grid, in cell order: `min(COARSE_SIDE, n)` evenly spread
    /// columns (the `k`-th at `⌊(2k + 1) n / (2 COARSE_SIDE)⌋`) times as many rows.
    pub fn coarse_cells(&self) -> Vec<usize> {
        let spread = |n: usize| -> Vec<usize> {
            let k = COARSE_SIDE.min(n);
            (0..k).map(|i| (2 * i + 1) * n / (2 * k)).collect()
        };
        let (xs, ys) = (spread(self.cells[0]), spread(self.cells[1]));
        ys.iter().flat_map(|&iy| xs.iter().map(move |&ix| iy * self.cells[0] + ix)).collect()
    }
}

/// `--plane X,Y`: two distinct state names.
pub fn parse_plane(s: &str) -> anyhow::Result<[usize; 2]> {
    let names: Vec<&str> = s.split(',').map(str::trim).collect();
    let [x, y] = names[..] else {
        bad_input!("--plane must be two state names X,Y (e.g. lam,dlam), got {s:?}");
    };
    let index = |name: &str| -> anyhow::Result<usize> {
        match STATE_NAMES.iter().position(|n| *n == name) {
            Some(i) => Ok(i),
            None => bad_input!(
                "--plane names an unknown state {name:?}; the states are {}",
                STATE_NAMES.join(", ")
            ),
        }
    };
    let (ix, iy) = (index(x)?, index(y)?);
    if ix == iy {
        bad_input!("--plane names the state {x:?} twice; give two different states");
    }
    Ok([ix, iy])
}

/// `--range LO:HI,LO:HI`: finite, `LO < HI` on both.
pub fn parse_range(s: &str) -> anyhow::Result<[(f64, f64); 2]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [a, b] = parts[..] else {
        bad_input!("--range must be LO:HI,LO:HI (one interval per state of --plane), got {s:?}");
    };
    let interval = |p: &str| -> anyhow::Result<(f64, f64)> {
        let Some((lo, hi)) = p.split_once(':') else {
            bad_input!("--range interval {p:?} must be LO:HI");
        };
        let num = |v: &str| v.trim().parse::<f64>().ok().filter(|v| v.is_finite());
        let (Some(lo), Some(hi)) = (num(lo), num(hi)) else {
            bad_input!("--range interval {p:?}: LO and HI must be finite numbers");
        };
        if lo >= hi {
            bad_input!(
                "--range interval {p:?} is {}: LO must be below HI",
                if lo == hi { "empty" } else { "inverted" }
            );
        }
        Ok((lo, hi))
    };
    Ok([interval(a)?, interval(b)?])
}

/// `--grid NxM`: each side 1 to [`GRID_MAX_SIDE`].
pub fn parse_grid(s: &str) -> anyhow::Result<[usize; 2]> {
    let Some((n, m)) = s.split_once(['x', 'X']) else {
        bad_input!("--grid must be NxM (cells along each state of --plane), got {s:?}");
    };
    let side = |v: &str| -> anyhow::Result<usize> {
        match v.trim().parse::<usize>() {
            Ok(k) if (1..=GRID_MAX_SIDE).contains(&k) => Ok(k),
            Ok(0) => bad_input!("--grid {s}: a side of zero cells"),
            Ok(k) => bad_input!("--grid {s}: {k} cells on a side, at most {GRID_MAX_SIDE}"),
            Err(_) => bad_input!("--grid {s}: {v:?} is not a whole number of cells"),
        }
    };
    Ok([side(n)?, side(m)?])
}

/// What one cell's start came to, recorded.
#[derive(Debug, Clone, Copy)]
struct CellFate {
    attractor: usize,
    captured_after: Option<u32>,
}

impl From<Fate> for CellFate {
    fn from(f: Fate) -> Self {
        CellFate { attractor: f.attractor, captured_after: f.captured_after }
    }
}

/// Everything a run works with, resolved and checked.
struct Setup {
    omega: f64,
    params: Params,
    settings: RunSettings,
    plane: Plane,
    /// The static equilibrium: the other states' values.
    base: State,
    /// Length the catalog's tolerances scale with.
    scale: f64,
    /// Whether `--range` was left to the start box.
    default_range: bool,
    /// `--params`, as given.
    params_file: Option<String>,
}

/// Runs `facegear basins`.
pub fn run(args: &BasinsArgs) -> anyhow::Result<ExitCode> {
    // Every bad input is refused here, before the output directory is touched.
    check_omega(args.omega)?;
    let states = parse_plane(&args.plane)?;
    let cells = parse_grid(&args.grid)?;
    let range = args.range.as_deref().map(parse_range).transpose()?;
    let settings = run_settings(&args.run, load_params(&args.run)?)?;
    let threads = resolve_threads(args.threads)?;
    check_output_location(&args.out)?;
    let mut ws = Workspace::new(&settings.solver);
    let params = ws.job_params(&settings.set.params, settings.backlash).map_err(bad)?;
    let sys = FaceGear::new(&params, args.omega).map_err(bad)?;
    let base = sys.static_equilibrium();
    let (centre, half) = sys.start_box(settings.backlash);
    let range = match range {
        Some(r) => r,
        None => {
            let r = states.map(|s| (centre[s] - half[s], centre[s] + half[s]));
            if let Some(k) =
                (0..2).find(|&k| r[k].0.partial_cmp(&r[k].1) != Some(std::cmp::Ordering::Less))
            {
                bad_input!(
                    "--range: the start box of {} is empty (half-width {} at the static equilibrium); give --range LO:HI,LO:HI",
                    STATE_NAMES[states[k]],
                    half[states[k]]
                );
            }
            r
        }
    };
    let setup = Setup {
        omega: args.omega,
        scale: sys.attractor_scale(settings.backlash),
        params,
        settings,
        plane: Plane { states, range, cells },
        base,
        default_range: args.range.is_none(),
        params_file: args.run.params.as_ref().map(|p| p.display().to_string()),
    };

    let interrupt = Interrupt::install()?;
    let dir = &args.out;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let _lock = DirLock::acquire(dir).map_err(bad)?;
    let started = manifest::now_rfc3339();
    let started_at = Instant::now();
    dataset::write_manifest(dir, &basins_manifest(&setup, threads, &started, None))?;

    let (catalog, fates) = match classify(&setup, ws, threads, &interrupt)? {
        Some(done) => done,
        None => {
            let mut m = basins_manifest(&setup, threads, &started, None);
            m["run"]["interrupted"] = json!(true);
            dataset::write_manifest(dir, &m)?;
            eprintln!("facegear: interrupted; nothing written but the manifest (run it again)");
            return Ok(ExitCode::from(interrupt.exit_code()));
        }
    };
    let (cell_rows, attractor_rows) = rows(&setup.plane, &catalog, &fates);
    let names = setup.plane.states.map(|s| STATE_NAMES[s]);
    let kv = [
        ("facegear.omega", setup.omega.to_string()),
        ("facegear.plane", names.join(",")),
        ("facegear.grid", format!("{}x{}", setup.plane.cells[0], setup.plane.cells[1])),
    ];
    write_basins(dir, names[0], names[1], &cell_rows, &kv)?;
    write_attractors(dir, &attractor_rows, &kv)?;
    let fig = figure(&setup, &catalog, &attractor_rows, &fates);
    for format in args.format.list() {
        let bytes = basin_figure(&fig, format, args.size.unwrap_or(BASIN_SIZE))
            .map_err(|e| anyhow::anyhow!("rendering the basin image: {e}"))?;
        let path = dir.join(format!("basins.{}", format.extension()));
        std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))?;
    }
    let finished = manifest::now_rfc3339();
    let mut m = basins_manifest(&setup, threads, &started, Some(&finished));
    m["run"]["wall_s"] = json!(started_at.elapsed().as_secs_f64());
    let analysed = fates.iter().filter(|f| f.captured_after.is_none()).count();
    m["counts"] = json!({
        "cells": fates.len(), "attractors": attractor_rows.len(),
        "analysed_in_full": analysed, "captured": fates.len() - analysed,
    });
    dataset::write_manifest(dir, &m)?;
    println!(
        "omega_h = {}, b = {}: {} attractor(s) over {} cells ({analysed} analysed in full, the others captured early)",
        setup.omega,
        setup.settings.backlash,
        attractor_rows.len(),
        fates.len()
    );
    for a in &attractor_rows {
        println!(
            "  {}: {} (period {}, contact {}), basin fraction {:.4} ({} cells)",
            a.attractor, a.class, a.period, a.contact, a.basin_fraction, a.starts
        );
    }
    println!("wrote {}", dir.display());
    Ok(ExitCode::SUCCESS)
}

/// The two phases: the catalog and every cell's fate, or `None` when interrupted.
fn classify(
    setup: &Setup,
    mut ws: Workspace,
    threads: usize,
    interrupt: &Interrupt,
) -> anyhow::Result<Option<(Catalog<12>, Vec<CellFate>)>> {
    let (plane, omega, params) = (&setup.plane, setup.omega, &setup.params);
    let cfg = response_config(&setup.settings.analysis, false);
    let mut catalog = Catalog::new(setup.scale, BASIN_MATCH);
    // Phase 1, sequential: the static equilibrium's response, then the coarse sub-grid.
    let t1 = Instant::now();
    let r0 = ws.run(params, omega, None, &cfg).map_err(bad)?;
    catalog.add(r0);
    let mut fates: Vec<Option<CellFate>> = vec![None; plane.len()];
    for c in plane.coarse_cells() {
        let outcome =
            ws.classify_start(&catalog, params, omega, &plane.start(&setup.base, c), &cfg);
        fates[c] = Some(catalog.record(outcome.map_err(bad)?).into());
    }
    eprintln!(
        "facegear: phase 1: the static equilibrium and {} coarse cells in {:.2} s, {} attractor(s)",
        plane.len() - fates.iter().filter(|f| f.is_none()).count(),
        t1.elapsed().as_secs_f64(),
        catalog.attractors().len()
    );
    // Phase 2, parallel: the other cells in blocks, each against the catalog as it stands.
    let t2 = Instant::now();
    let todo: Vec<usize> = (0..plane.len()).filter(|&c| fates[c].is_none()).collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("facegear-worker-{i}"))
        .build()
        .context("starting the worker pool")?;
    // One workspace per worker, kept across blocks (the main thread's one is worker 0's).
    let workspaces: Vec<Mutex<Workspace>> = std::iter::once(ws)
        .chain((1..threads).map(|_| Workspace::new(&setup.settings.solver)))
        .map(Mutex::new)
        .collect();
    let progress = Progress::new(plane.len(), plane.len() - todo.len());
    let stopped = AtomicBool::new(false);
    for block in todo.chunks(BLOCK_CELLS) {
        let frozen = &catalog;
        let outcomes: Vec<Option<Outcome<12>>> = pool.install(|| {
            block
                .par_iter()
                .with_max_len(1)
                .map(|&c| {
                    if interrupt.requested() {
                        stopped.store(true, Ordering::Relaxed);
                        return Ok(None);
                    }
                    let worker = rayon::current_thread_index().unwrap_or(0) % workspaces.len();
                    let mut ws = workspaces[worker].lock().unwrap_or_else(|e| e.into_inner());
                    let x0 = plane.start(&setup.base, c);
                    let outcome = ws.classify_start(frozen, params, omega, &x0, &cfg)?;
                    progress.inc();
                    Ok(Some(outcome))
                })
                .collect::<Result<Vec<_>, facegear_core::model::ModelError>>()
        })?;
        if stopped.load(Ordering::Relaxed) || outcomes.iter().any(Option::is_none) {
            progress.finish();
            return Ok(None);
        }
        for (&c, outcome) in block.iter().zip(outcomes.into_iter().flatten()) {
            fates[c] = Some(catalog.record(outcome).into());
        }
        progress.log();
    }
    progress.finish();
    eprintln!(
        "facegear: phase 2: {} cells in {:.2} s on {threads} thread(s), {} attractor(s)",
        todo.len(),
        t2.elapsed().as_secs_f64(),
        catalog.attractors().len()
    );
    let fates = fates.into_iter().map(|f| f.expect("every cell was classified")).collect();
    Ok(Some((catalog, fates)))
}

/// The rows of both tables.
fn rows(
    plane: &Plane,
    catalog: &Catalog<12>,
    fates: &[CellFate],
) -> (Vec<CellRow>, Vec<AttractorRow>) {
    let cell_rows: Vec<CellRow> = fates
        .iter()
        .enumerate()
        .map(|(c, f)| {
            let (ix, iy) = plane.index(c);
            let (x, y) = plane.centre(c);
            CellRow {
                cell: c as u64,
                ix: ix as u32,
                iy: iy as u32,
                x,
                y,
                attractor: f.attractor as u32,
                captured_after: f.captured_after,
            }
        })
        .collect();
    let mut starts = vec![0u32; catalog.attractors().len()];
    let mut first_cell = vec![None; catalog.attractors().len()];
    for f in fates {
        starts[f.attractor] += 1;
    }
    // The catalog numbers its starts in record order: the static equilibrium's is 0, then the
    // coarse cells, then the blocks; the cell of start k is found by replaying that order.
    let order: Vec<usize> = {
        let coarse = plane.coarse_cells();
        let mut is_coarse = vec![false; plane.len()];
        coarse.iter().for_each(|&c| is_coarse[c] = true);
        coarse.into_iter().chain((0..plane.len()).filter(|&c| !is_coarse[c])).collect()
    };
    for (i, a) in catalog.attractors().iter().enumerate() {
        first_cell[i] = (a.first_start as usize).checked_sub(1).map(|k| order[k] as u64);
    }
    let n = fates.len().max(1) as f64;
    let attractor_rows = catalog
        .attractors()
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let r = &a.response;
            let (class, period, contact, _) = job_class(r);
            AttractorRow {
                job_id: 0,
                attractor: i as u32,
                class,
                period,
                lle: r.lle,
                contact,
                basin_fraction: f64::from(starts[i]) / n,
                starts: starts[i],
                lam_min: r.lam_min,
                lam_max: r.lam_max,
                lam_rms: r.lam_rms,
                status: r.status.as_str().to_string(),
                first_cell: first_cell[i],
                section_points: match a.kind {
                    Kind::Periodic(_) | Kind::Set => a.points.len() as u32,
                    Kind::Diverged | Kind::Failed => 0,
                },
            }
        })
        .collect();
    (cell_rows, attractor_rows)
}

/// The basin image's data.
fn figure(
    setup: &Setup,
    catalog: &Catalog<12>,
    rows: &[AttractorRow],
    fates: &[CellFate],
) -> BasinFigure {
    let p = &setup.plane;
    let [sx, sy] = p.states;
    BasinFigure {
        title: format!(
            "Basins of attraction at ω_h = {}, b = {} ({}×{} cells)",
            setup.omega,
            format_sig(setup.settings.backlash, 6),
            p.cells[0],
            p.cells[1]
        ),
        x_label: format!("{} at τ = 0", STATE_NAMES[sx]),
        y_label: format!("{} at τ = 0", STATE_NAMES[sy]),
        x_range: p.range[0],
        y_range: p.range[1],
        nx: p.cells[0],
        ny: p.cells[1],
        cells: fates.iter().map(|f| f.attractor as u32).collect(),
        attractors: catalog
            .attractors()
            .iter()
            .zip(rows)
            .map(|(a, r)| BasinAttractor {
                class: r.class.clone(),
                label: format!(
                    "{}: {}, {:.1} %{}",
                    r.attractor,
                    r.class,
                    100.0 * r.basin_fraction,
                    if r.attractor == 0 { " (static eq.)" } else { "" }
                ),
                points: a.points.iter().map(|x| (x[sx], x[sy])).collect(),
            })
            .collect(),
    }
}

/// `manifest.json`: the command line, every resolved setting, the engine.
fn basins_manifest(setup: &Setup, threads: usize, started: &str, finished: Option<&str>) -> Value {
    let (s, a, p) = (&setup.settings, &setup.settings.analysis, &setup.plane);
    let m = BASIN_MATCH;
    json!({
        "format": FORMAT,
        "engine": { "name": "facegear", "version": VERSION, "git_revision": GIT_REVISION },
        "command": std::env::args().collect::<Vec<_>>(),
        "resolved": {
            "omega": setup.omega,
            "backlash": s.backlash,
            "params": params_json(&setup.params),
            "params_file": setup.params_file,
            "solver": solver_json(&s.solver),
            "analysis": {
                "transient_periods": a.transient_periods, "record_periods": a.record_periods,
                "max_transient_periods": a.max_transient_periods,
                "samples_per_period": a.samples_per_period, "max_period": a.max_period,
                "lyapunov": a.lyapunov,
            },
            "plane": {
                "states": p.states.map(|i| STATE_NAMES[i]),
                "range": p.range.map(|(lo, hi)| [lo, hi]),
                "range_rule": if setup.default_range {
                    "the start box: the static equilibrium +- FaceGear::start_box half-widths (lam: +- max(b, static deflection); a velocity: +- omega_h times its coordinate's half-width)"
                } else { "--range" },
                "grid": p.cells,
                "cells": p.len(),
                "cell_rule": "cell c = iy * nx + ix starts at the centre lo + (i + 0.5) (hi - lo) / n of each state; every other state at the static equilibrium",
                "static_equilibrium": STATE_NAMES.iter().zip(setup.base.iter()).map(|(n, v)| (n.to_string(), json!(v))).collect::<serde_json::Map<_, _>>(),
            },
            "phases": {
                "coarse_side": COARSE_SIDE,
                "coarse_cells": p.coarse_cells().len(),
                "block_cells": BLOCK_CELLS,
                "rule": "phase 1 (sequential): the static equilibrium's full response is attractor 0, then the coarse sub-grid's cells are recorded in cell order; phase 2 (parallel): the other cells in blocks of block_cells in cell order, each block classified against the catalog as it stood after the block before, then recorded in cell order",
            },
            "matching": {
                "scale": setup.scale, "rel_tol": m.rel_tol, "set_rel_tol": m.set_rel_tol,
                "capture_sections": m.capture_sections,
                "set_capture_sections": m.set_capture_sections,
                "capture_periods": m.capture_periods.unwrap_or(a.transient_periods),
            },
        },
        "run": { "threads": threads, "started": started, "finished": finished },
    })
}

/// indicatif on a terminal; a plain log line every few seconds elsewhere.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    done: std::sync::atomic::AtomicUsize,
    start_done: usize,
    started: Instant,
    last_log: Mutex<Instant>,
}

impl Progress {
    fn new(total: usize, done: usize) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total as u64);
            let style = indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30.cyan/blue}] {pos}/{len} cells, {per_sec}, ETA {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> ");
            b.set_style(style);
            b.set_position(done as u64);
            b.enable_steady_tick(Duration::from_millis(200));
            b
        });
        Progress {
            bar,
            total,
            done: done.into(),
            start_done: done,
            started: Instant::now(),
            last_log: Mutex::new(Instant::now()),
        }
    }

    fn inc(&self) {
        self.done.fetch_add(1, Ordering::Relaxed);
        match &self.bar {
            Some(b) => b.inc(1),
            None => {
                let mut last = self.last_log.lock().unwrap_or_else(|e| e.into_inner());
                if last.elapsed() >= Duration::from_secs(5) {
                    *last = Instant::now();
                    self.log();
                }
            }
        }
    }

    fn log(&self) {
        if self.bar.is_some() {
            return;
        }
        let done = self.done.load(Ordering::Relaxed);
        let rate = (done - self.start_done) as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
        let eta = if rate > 0.0 {
            format!("{:.0} s", (self.total - done) as f64 / rate)
        } else {
            "?".into()
        };
        eprintln!(
            "facegear: {done}/{} cells ({:.0}%), {rate:.1} cells/s, ETA {eta}",
            self.total,
            100.0 * done as f64 / self.total.max(1) as f64
        );
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::failure::exit_code;

    fn bad_message(r: anyhow::Result<impl std::fmt::Debug>) -> String {
        let e = r.expect_err("bad input");
        assert_eq!(exit_code(&e), 2, "{e:#}");
        e.to_string()
    }

    #[test]
    fn planes_name_two_distinct_known_states() {
        assert_eq!(parse_plane("lam,dlam").unwrap(), [5, 11]);
        assert_eq!(parse_plane(" y1 , dz2 ").unwrap(), [0, 9]);
        assert!(bad_message(parse_plane("lam,lambda")).contains("unknown state \"lambda\""));
        assert!(bad_message(parse_plane("lam,lam")).contains("twice"));
        assert!(bad_message(parse_plane("lam")).contains("--plane"));
        assert!(bad_message(parse_plane("lam,dlam,y1")).contains("--plane"));
    }

    #[test]
    fn ranges_are_finite_and_increasing() {
        assert_eq!(parse_range("-1:2,0.5:1e1").unwrap(), [(-1.0, 2.0), (0.5, 10.0)]);
        assert!(bad_message(parse_range("1:1,0:1")).contains("empty"));
        assert!(bad_message(parse_range("0:1,2:-2")).contains("inverted"));
        assert!(bad_message(parse_range("0:1")).contains("--range"));
        assert!(bad_message(parse_range("0:nan,0:1")).contains("finite"));
        assert!(bad_message(parse_range("0-1,0:1")).contains("LO:HI"));
    }

    #[test]
    fn grids_have_sides_from_one_to_the_cap() {
        assert_eq!(parse_grid("200x100").unwrap(), [200, 100]);
        assert_eq!(parse_grid("1X2048").unwrap(), [1, 2048]);
        assert!(bad_message(parse_grid("0x10")).contains("zero"));
        assert!(bad_message(parse_grid("10x2049")).contains("at most 2048"));
        assert!(bad_message(parse_grid("10")).contains("NxM"));
        assert!(bad_message(parse_grid("10x-1")).contains("whole number"));
    }

    #[test]
    fn cells_are_row_major_centres_and_the_coarse_grid_is_spread() {
        let p = Plane { states: [5, 11], range: [(0.0, 4.0), (-1.0, 1.0)], cells: [4, 2] };
        assert_eq!(p.len(), 8);
        assert_eq!(p.index(5), (1, 1));
        assert_eq!(p.centre(5), (1.5, 0.5));
        let s = p.start(&State::from_element(7.0), 0);
        assert_eq!((s[5], s[11], s[0]), (0.5, -0.5, 7.0));
        // Fewer cells than COARSE_SIDE: every cell.
        assert_eq!(p.coarse_cells(), (0..8).collect::<Vec<_>>());
        let big = Plane { cells: [200, 16], ..p };
        let c = big.coarse_cells();
        assert_eq!(c.len(), 64);
        assert!(c.windows(2).all(|w| w[0] < w[1]), "cell order");
        assert_eq!(big.index(c[0]), (12, 1));
        assert_eq!(big.index(c[63]), (187, 15));
    }
}
