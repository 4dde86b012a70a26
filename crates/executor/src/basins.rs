//! `facegear basins`: the basins of attraction of one operating point in a plane of initial
//! conditions (docs/guide/attractors.md).
//!
//! The plane is spanned by two named states; every other state starts at the static
//! equilibrium. Its `nx × ny` cells (centres) are each one start, classified with the core's
//! [`Catalog`] of attractors:
//! 1. *first phase*, the same in every run, shard, resume and merge: the static equilibrium's
//!    full response is attractor 0, then the cells of a coarse sub-grid ([`COARSE_SIDE`] ×
//!    [`COARSE_SIDE`] evenly spread cells, fewer on a smaller grid) are classified and recorded
//!    one by one in cell order (sequential: a fraction of a second);
//! 2. *second phase*: the other cells, in chunks of [`CHUNK_CELLS`] in cell order (fixed by the
//!    grid), each cell classified against the first phase's catalog, frozen, so that its outcome
//!    depends on nothing else; every cell of every chunk is on the pool at once (no barrier), and
//!    a finished chunk is recorded in cell order into a copy of that catalog and committed as
//!    `DIR/cells/chunk-<i>.parquet` (resume and `--shard K/N`, chunk `i` to shard `i mod N`);
//! 3. *join*: the chunks' own attractors are matched, chunk by chunk, against the catalog so far
//!    with the catalog's own rules, so attractor ids are numbered by first cell.
//!
//! Nothing depends on the threads, the shards or a resume, so the rows are the same whichever.

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use facegear_core::attractors::{Catalog, Fate, Kind, MatchConfig, Outcome};
use facegear_core::model::{FaceGear, State, STATE_NAMES};
use facegear_core::Params;
use facegear_planner::text_fingerprint;
use rayon::prelude::*;
use serde_json::{json, Value};

/// How basin cells are told apart: the sweeps' rules, except that quasi-periodic and chaotic
/// sets capture a cell that stays near them for 128 consecutive periods. A plane has tens of
/// thousands of cells and a torus basin would otherwise cost each a full analysis; the price,
/// stated in docs/guide/attractors.md, is that a start in a long chaotic transient that
/// settles elsewhere later is counted for the set (seen in sweeps near ω_h = 1.2675).
const BASIN_MATCH: MatchConfig = MatchConfig {
    rel_tol: 1e-2,
    set_rel_tol: 0.1,
    capture_sections: 16,
    set_capture_sections: Some(128),
    capture_periods: None,
};

use crate::cli::BasinsArgs;
use crate::dataset::basins::{write_attractors, write_basins, AttractorRow, CellRow, Chunk};
use crate::dataset::{self, DirLock};
use crate::failure::{bad, bad_input};
use crate::job::{job_class, response_config, Workspace};
use crate::manifest::{self, params_json, solver_json, GIT_REVISION, VERSION};
use crate::output::{
    check_output_location, resolve_shard, resolve_threads, resume_command, shard_dir, Shard,
};
use crate::plot::basins::{basin_figure, BasinAttractor, BasinFigure, BASIN_SIZE};
use crate::plot::format_sig;
use crate::response_cmd::{check_omega, load_params, run_settings, RunSettings};
use crate::signals::Interrupt;

/// Largest number of cells along either side of `--grid`.
pub const GRID_MAX_SIDE: usize = 2048;
/// Cells per side of the coarse sub-grid run sequentially first.
pub const COARSE_SIDE: usize = 8;
/// Cells per chunk of the second phase: the unit of commit, resume and shards.
pub const CHUNK_CELLS: usize = 256;
/// The manifest's `format`.
pub use crate::dataset::BASINS_FORMAT as FORMAT;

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

impl Setup {
    /// The names of the plane's two states.
    fn names(&self) -> [&'static str; 2] {
        self.plane.states.map(|s| STATE_NAMES[s])
    }

    /// The fingerprint of everything that determines the rows (not the threads, shard, output
    /// directory or figure).
    fn fingerprint(&self) -> String {
        text_fingerprint(&format!("{FORMAT}\n{}", resolved_json(self)))
    }
}

/// Resolves and checks every input (nothing is written): bad input is an exit-2 error naming
/// the flag.
fn resolve(args: &BasinsArgs) -> anyhow::Result<(Setup, Workspace)> {
    check_omega(args.omega)?;
    let states = parse_plane(&args.plane)?;
    let cells = parse_grid(&args.grid)?;
    let range = args.range.as_deref().map(parse_range).transpose()?;
    let settings = run_settings(&args.run, load_params(&args.run)?)?;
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
    Ok((setup, ws))
}

/// Refuses, before any work, an output directory that holds another run: without `--resume`
/// any run; with it, a run of other settings (naming the first flag that differs).
fn check_resume(dir: &Path, setup: &Setup, resume: bool) -> anyhow::Result<()> {
    if !dir.join(dataset::FINGERPRINT_FILE).exists() {
        return Ok(());
    }
    if !resume {
        bad_input!(
            "output directory {} already holds a basins run; pass --resume to continue it, or choose another --out",
            dir.display()
        );
    }
    let theirs = dataset::read_fingerprint(dir).map_err(bad)?;
    if theirs == setup.fingerprint() {
        return Ok(());
    }
    let old = dataset::read_manifest(dir).map_err(bad)?;
    let new = resolved_json(setup);
    let (o, n) = (&old["resolved"], &new);
    // The flags in the order their values determine the others': the parameter set (its file
    // and its values but b and the fit that follows b) gives the default backlash; the
    // backlash, ω_h and the plane give the default range.
    let set = |file: &Value, params: &Value| {
        let mut p = params.clone();
        if let Some(p) = p.as_object_mut() {
            p.remove("b");
            p.remove("poly_coeffs");
        }
        json!({ "file": file, "params": p })
    };
    let (old_set, new_set) =
        (set(&old["params_file"], &o["params"]), set(&json!(setup.params_file), &n["params"]));
    let params_was = match old["params_file"].as_str() {
        Some(f) => json!(f),
        None => json!("the built-in set"),
    };
    let differs = [
        ("--params", &old_set, &new_set, &params_was),
        ("--omega", &o["omega"], &n["omega"], &o["omega"]),
        ("--backlash", &o["backlash"], &n["backlash"], &o["backlash"]),
        ("--plane", &o["plane"]["states"], &n["plane"]["states"], &o["plane"]["states"]),
        ("--grid", &o["plane"]["grid"], &n["plane"]["grid"], &o["plane"]["grid"]),
        ("--range", &o["plane"]["range"], &n["plane"]["range"], &o["plane"]["range"]),
        ("--params", &o["params"], &n["params"], &params_was),
    ]
    .into_iter()
    .find(|(_, a, b, _)| a != b)
    .map(|(flag, _, _, was)| match was {
        Value::String(s) => format!("{flag} (it was run with {s})"),
        v => format!("{flag} (it was run with {v})"),
    })
    .unwrap_or_else(|| {
        "the solver or analysis flags (--solver, --transient, --record, ...)".to_string()
    });
    bad_input!(
        "cannot --resume into {}: it holds a basins run of other settings; {differs} differs (fingerprint {theirs}, these flags give {})",
        dir.display(),
        setup.fingerprint()
    );
}

/// Every shard must get a chunk.
fn check_shard_count(chunks: &[Vec<usize>], count: u32, flag: &str) -> anyhow::Result<()> {
    let most = chunks.len().max(1);
    if count as usize > most {
        bad_input!(
            "{flag}: the plane has only {} chunk(s) of {CHUNK_CELLS} cells, so some shards would be empty; use at most {most} shards",
            chunks.len()
        );
    }
    Ok(())
}

/// `facegear slurm -- basins FLAGS`: the flags resolve (bad input is exit 2 naming the flag)
/// and the plane has a chunk for each of `shards` shards.
pub fn check_shards(args: &BasinsArgs, shards: u32) -> anyhow::Result<()> {
    let (setup, _) = resolve(args)?;
    check_shard_count(&second_phase_chunks(&setup.plane), shards, &format!("--shards {shards}"))
}

/// Runs `facegear basins`.
pub fn run(args: &BasinsArgs) -> anyhow::Result<ExitCode> {
    // Every bad input is refused here, before the output directory is touched.
    let (setup, ws) = resolve(args)?;
    let threads = resolve_threads(args.threads)?;
    let shard = resolve_shard(args.shard.as_deref())?;
    let chunks = second_phase_chunks(&setup.plane);
    check_shard_count(&chunks, shard.count, &format!("--shard {}/{}", shard.index, shard.count))?;
    let dir = &shard_dir(&args.out, shard);
    check_output_location(dir)?;
    check_resume(dir, &setup, args.resume)?;

    let interrupt = Interrupt::install()?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let _lock = DirLock::acquire(dir).map_err(bad)?;
    // Checked again under the lock: another process may have written it meanwhile.
    check_resume(dir, &setup, args.resume)?;
    let fingerprint = setup.fingerprint();
    let removed = dataset::basins::remove_chunk_temps(dir)?;
    if removed > 0 {
        eprintln!("facegear: resume removed {removed} temp file(s) of an interrupted commit");
    }
    let started = manifest::now_rfc3339();
    let started_at = Instant::now();
    let manifest_of =
        |finished: Option<&str>| basins_manifest(&setup, threads, shard, &started, finished);
    dataset::write_manifest(dir, &manifest_of(None))?;
    dataset::branches::write_fingerprint(dir, &fingerprint)?;

    let mut pool = Pool::new(&setup, ws, threads)?;
    let (catalog, coarse_fates) = first_phase(&setup, &mut pool)?;
    let names = setup.names();
    let mut done = dataset::basins::read_chunks(dir, names[0], names[1], &fingerprint)?;
    if args.resume && !done.is_empty() {
        eprintln!(
            "facegear: resuming: {} of {} chunk(s) already committed",
            done.len(),
            chunks.len()
        );
    }
    let mine: Vec<usize> = (0..chunks.len())
        .filter(|i| *i % shard.count as usize == shard.index as usize)
        .filter(|i| done.iter().all(|c| c.index != *i))
        .collect();
    let (fresh, responses) =
        second_phase(&setup, &pool, &catalog, &chunks, &mine, dir, &fingerprint, &interrupt)?;
    done.extend(fresh);
    done.sort_by_key(|c| c.index);
    if interrupt.requested() {
        let mut m = manifest_of(None);
        m["run"]["interrupted"] = json!(true);
        dataset::write_manifest(dir, &m)?;
        eprintln!(
            "facegear: interrupted; {} of {} chunk(s) committed. Resume with: {}",
            done.len(),
            chunks.len(),
            resume_command(&m, dir, shard.index, shard.count)
        );
        return Ok(ExitCode::from(interrupt.exit_code()));
    }
    let finished = |m: &mut Value| {
        m["run"]["wall_s"] = json!(started_at.elapsed().as_secs_f64());
        m["run"]["finished"] = json!(manifest::now_rfc3339());
    };
    if shard.count > 1 {
        let mut m = manifest_of(None);
        finished(&mut m);
        m["counts"] = json!({ "chunks": done.len(), "cells": done.iter().map(|c| c.rows.len()).sum::<usize>() });
        dataset::write_manifest(dir, &m)?;
        println!(
            "shard {}/{}: {} chunk(s) committed in {}; join the shards with `facegear merge {} --out DIR`",
            shard.index,
            shard.count,
            done.len(),
            dir.display(),
            args.out.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    if done.len() != chunks.len() {
        anyhow::bail!("{} of {} chunks are committed after the run", done.len(), chunks.len());
    }
    let (catalog, fates, first_cells) =
        join(&setup, &pool, catalog, &coarse_fates, &done, responses)?;
    let (cell_rows, attractor_rows) = rows(&setup.plane, &catalog, &fates, &first_cells);
    let kv = [
        ("facegear.omega", setup.omega.to_string()),
        ("facegear.plane", names.join(",")),
        ("facegear.grid", format!("{}x{}", setup.plane.cells[0], setup.plane.cells[1])),
    ];
    write_basins(dir, names[0], names[1], &cell_rows, &kv)?;
    write_attractors(dir, &attractor_rows, &kv)?;
    let fig = figure(&setup, &catalog, &attractor_rows, &fates);
    // The formats are drawn at once on the pool (the PNG and the SVG each take about a second
    // of a 200 x 200 plane: serial time that would cap the speed-up).
    let size = args.size.unwrap_or(BASIN_SIZE);
    let images: Vec<_> = pool.pool.install(|| {
        args.format.list().into_par_iter().map(|f| (f, basin_figure(&fig, f, size))).collect()
    });
    for (format, bytes) in images {
        let bytes = bytes.map_err(|e| anyhow::anyhow!("rendering the basin image: {e}"))?;
        let path = dir.join(format!("basins.{}", format.extension()));
        std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))?;
    }
    let mut m = manifest_of(None);
    finished(&mut m);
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

/// `facegear merge` of the shards of one basins run: their chunks are copied byte for byte
/// into `out`, then `out` is finished like a resumed run whose chunks are all committed (the
/// first phase is run again; it is deterministic).
pub fn merge(shards: &BTreeMap<u32, (PathBuf, Value)>, out: &Path) -> anyhow::Result<ExitCode> {
    let Some((_, first)) = shards.values().next() else {
        bad_input!("no shard to merge");
    };
    let command: Vec<String> = first["command"]
        .as_array()
        .map(|a| a.iter().filter_map(|v| v.as_str().map(str::to_string)).collect())
        .unwrap_or_default();
    let mut args = match crate::cli::Cli::try_parse_from(&command).map(|c| c.command) {
        Ok(crate::cli::Command::Basins(a)) => a,
        _ => bad_input!("the shards' manifest holds no basins command line: {command:?}"),
    };
    let mut fingerprint: Option<String> = None;
    for (k, (d, _)) in shards {
        let fp = dataset::read_fingerprint(d).map_err(bad)?;
        match &fingerprint {
            Some(f) if *f != fp => bad_input!(
                "shard {k} ({}) is of another basins run (fingerprint {fp}, the first shard's {f})",
                d.display()
            ),
            _ => fingerprint = Some(fp),
        }
    }
    let fingerprint = fingerprint.unwrap_or_default();
    if out.join(dataset::basins::CELLS_DIR).exists() {
        bad_input!("{} already holds basins chunks; choose another --out", out.display());
    }
    for (d, _) in shards.values() {
        dataset::basins::copy_chunks(d, out).map_err(bad)?;
    }
    dataset::branches::write_fingerprint(out, &fingerprint)?;
    args.out = out.to_path_buf();
    args.shard = Some("0/1".into());
    args.resume = true;
    args.threads = None;
    run(&args)
}

/// One workspace per worker thread of the pool.
struct Pool {
    pool: rayon::ThreadPool,
    workspaces: Vec<Mutex<Workspace>>,
}

impl Pool {
    fn new(setup: &Setup, ws: Workspace, threads: usize) -> anyhow::Result<Pool> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("facegear-worker-{i}"))
            .build()
            .context("starting the worker pool")?;
        let workspaces = std::iter::once(ws)
            .chain((1..threads).map(|_| Workspace::new(&setup.settings.solver)))
            .map(Mutex::new)
            .collect();
        Ok(Pool { pool, workspaces })
    }

    /// Where the start of cell `c` goes against `catalog` (on the calling worker's workspace).
    fn classify(
        &self,
        setup: &Setup,
        catalog: &Catalog<12>,
        c: usize,
    ) -> Result<Outcome<12>, facegear_core::model::ModelError> {
        let worker = rayon::current_thread_index().unwrap_or(0) % self.workspaces.len();
        let mut ws = self.workspaces[worker].lock().unwrap_or_else(|e| e.into_inner());
        let cfg = response_config(&setup.settings.analysis, false);
        let x0 = setup.plane.start(&setup.base, c);
        ws.classify_start(catalog, &setup.params, setup.omega, &x0, &cfg)
    }
}

/// The first phase, the same in every run, shard and merge: the static equilibrium's full
/// response is attractor 0, then the coarse cells are classified and recorded one by one in
/// cell order, each against the catalog so far (on one thread: a coarse cell on an orbit an
/// earlier one found is captured, not analysed in full; 65 starts, a fraction of a second).
/// Returns the catalog and the coarse cells' fates (in cell order).
fn first_phase(setup: &Setup, pool: &mut Pool) -> anyhow::Result<(Catalog<12>, Vec<CellFate>)> {
    let t1 = Instant::now();
    let cfg = response_config(&setup.settings.analysis, false);
    let mut catalog = Catalog::new(setup.scale, BASIN_MATCH);
    let ws = pool.workspaces[0].get_mut().unwrap_or_else(|e| e.into_inner());
    let r0 = ws.run(&setup.params, setup.omega, None, &cfg).map_err(bad)?;
    ws.add_refined(&mut catalog, &setup.params, setup.omega, r0).map_err(bad)?;
    let coarse = setup.plane.coarse_cells();
    let mut fates = Vec::with_capacity(coarse.len());
    for &c in &coarse {
        let x0 = setup.plane.start(&setup.base, c);
        let outcome = ws.classify_start(&catalog, &setup.params, setup.omega, &x0, &cfg);
        fates.push(catalog.record(outcome.map_err(bad)?).into());
    }
    eprintln!(
        "facegear: phase 1: the static equilibrium and {} coarse cells in {:.2} s, {} attractor(s)",
        coarse.len(),
        t1.elapsed().as_secs_f64(),
        catalog.attractors().len()
    );
    Ok((catalog, fates))
}

/// The second phase's cells (every cell but the coarse ones, in cell order) in chunks of
/// [`CHUNK_CELLS`]: fixed by the grid, the unit of commit, resume and shards.
fn second_phase_chunks(plane: &Plane) -> Vec<Vec<usize>> {
    let mut is_coarse = vec![false; plane.len()];
    plane.coarse_cells().into_iter().for_each(|c| is_coarse[c] = true);
    let todo: Vec<usize> = (0..plane.len()).filter(|&c| !is_coarse[c]).collect();
    todo.chunks(CHUNK_CELLS).map(<[usize]>::to_vec).collect()
}

/// The full responses of the cells that found a new attractor in a chunk of this process.
type NewResponses = BTreeMap<usize, Outcome<12>>;

/// The second phase over the chunks `mine`: every cell classified against the first phase's
/// catalog (frozen, so a cell's outcome depends on nothing else), all cells of all chunks on
/// the pool at once; a finished chunk is recorded in cell order into a copy of that catalog
/// and committed. Returns the committed chunks and the responses of their new attractors.
#[allow(clippy::too_many_arguments)]
fn second_phase(
    setup: &Setup,
    pool: &Pool,
    catalog: &Catalog<12>,
    chunks: &[Vec<usize>],
    mine: &[usize],
    dir: &Path,
    fingerprint: &str,
    interrupt: &Interrupt,
) -> anyhow::Result<(Vec<Chunk>, NewResponses)> {
    let t2 = Instant::now();
    let total: usize = mine.iter().map(|&i| chunks[i].len()).sum();
    let progress = Progress::new(total, 0);
    let names = setup.names();
    let committed = Mutex::new((Vec::new(), NewResponses::new()));
    pool.pool.install(|| {
        mine.par_iter().with_max_len(1).try_for_each(|&i| -> anyhow::Result<()> {
            let outcomes: Vec<Option<Outcome<12>>> = chunks[i]
                .par_iter()
                .with_max_len(1)
                .map(|&c| {
                    if interrupt.requested() {
                        return Ok(None);
                    }
                    let outcome = pool.classify(setup, catalog, c)?;
                    progress.inc();
                    Ok(Some(outcome))
                })
                .collect::<Result<_, facegear_core::model::ModelError>>()?;
            let Some(outcomes) = outcomes.into_iter().collect::<Option<Vec<_>>>() else {
                return Ok(());
            };
            let (chunk, responses) = record_chunk(setup, catalog, i, &chunks[i], outcomes);
            dataset::basins::write_chunk(dir, names[0], names[1], &chunk, fingerprint)?;
            let mut c = committed.lock().unwrap_or_else(|e| e.into_inner());
            c.0.push(chunk);
            c.1.extend(responses);
            Ok(())
        })
    })?;
    progress.finish();
    let (done, responses) = committed.into_inner().unwrap_or_else(|e| e.into_inner());
    eprintln!(
        "facegear: phase 2: {} chunk(s), {total} cells in {:.2} s on {} thread(s)",
        done.len(),
        t2.elapsed().as_secs_f64(),
        pool.workspaces.len()
    );
    Ok((done, responses))
}

/// A chunk's outcomes recorded in cell order into a copy of the first phase's catalog: its
/// cells' attractors (numbered within the chunk) and the full responses of the cells that
/// found attractors beyond the first phase's.
fn record_chunk(
    setup: &Setup,
    first: &Catalog<12>,
    index: usize,
    cells: &[usize],
    outcomes: Vec<Outcome<12>>,
) -> (Chunk, NewResponses) {
    let mut local = first.clone();
    let mut responses = NewResponses::new();
    let mut new_first_cells = Vec::new();
    let mut rows = Vec::with_capacity(cells.len());
    for (&c, outcome) in cells.iter().zip(outcomes) {
        // The outcome itself (response and refined cycle), for the join.
        let response = matches!(outcome, Outcome::Analysed { .. }).then(|| outcome.clone());
        let fate = local.record(outcome);
        if fate.new {
            new_first_cells.push(c as u64);
            if let Some(r) = response {
                responses.insert(c, r);
            }
        }
        rows.push(cell_row(&setup.plane, c, fate.into()));
    }
    (Chunk { index, rows, new_first_cells }, responses)
}

fn cell_row(plane: &Plane, c: usize, f: CellFate) -> CellRow {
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
}

/// Joins the first phase and every chunk (in chunk order) into one catalog: each chunk's new
/// attractors are matched against the catalog so far with the catalog's own rules (their
/// responses from this process, else run again: a cell's outcome is deterministic), so the
/// numbering is by first cell and does not depend on how the chunks were split. Returns the
/// catalog, every cell's fate and each attractor's first cell (None: the static equilibrium).
fn join(
    setup: &Setup,
    pool: &Pool,
    first: Catalog<12>,
    coarse_fates: &[CellFate],
    chunks: &[Chunk],
    mut responses: NewResponses,
) -> anyhow::Result<(Catalog<12>, Vec<CellFate>, Vec<Option<u64>>)> {
    let plane = &setup.plane;
    let missing: Vec<usize> = chunks
        .iter()
        .flat_map(|c| c.new_first_cells.iter().map(|&f| f as usize))
        .filter(|f| !responses.contains_key(f))
        .collect();
    let rerun: Vec<(usize, Outcome<12>)> = pool.pool.install(|| {
        missing
            .par_iter()
            .with_max_len(1)
            .map(|&c| pool.classify(setup, &first, c).map(|o| (c, o)))
            .collect::<Result<_, _>>()
    })?;
    for (c, outcome) in rerun {
        if !matches!(outcome, Outcome::Analysed { .. }) {
            anyhow::bail!("cell {c} found a new attractor, but run again it was captured");
        }
        responses.insert(c, outcome);
    }
    let mut fates: Vec<Option<CellFate>> = vec![None; plane.len()];
    // The first phase's starts: the static equilibrium's, then the coarse cells in cell order.
    let coarse = plane.coarse_cells();
    let mut first_cells: Vec<Option<u64>> = first
        .attractors()
        .iter()
        .map(|a| (a.first_start as usize).checked_sub(1).map(|k| coarse[k] as u64))
        .collect();
    for (&c, &f) in coarse.iter().zip(coarse_fates) {
        fates[c] = Some(f);
    }
    let mut catalog = first.clone();
    let n1 = first.attractors().len();
    for chunk in chunks {
        let mut map: Vec<usize> = (0..n1).collect();
        for &f in &chunk.new_first_cells {
            let o = responses.remove(&(f as usize)).context("a new attractor's response")?;
            let fate = catalog.record(o);
            let (id, new) = (fate.attractor, fate.new);
            if new {
                first_cells.push(Some(f));
            }
            map.push(id);
        }
        for row in &chunk.rows {
            let local = row.attractor as usize;
            let Some(&global) = map.get(local) else {
                anyhow::bail!(
                    "chunk {}: cell {} names attractor {local}, unknown",
                    chunk.index,
                    row.cell
                );
            };
            fates[row.cell as usize] =
                Some(CellFate { attractor: global, captured_after: row.captured_after });
        }
    }
    let fates = fates
        .into_iter()
        .enumerate()
        .map(|(c, f)| f.with_context(|| format!("cell {c} is in no committed chunk")))
        .collect::<anyhow::Result<_>>()?;
    Ok((catalog, fates, first_cells))
}

/// The rows of both tables.
fn rows(
    plane: &Plane,
    catalog: &Catalog<12>,
    fates: &[CellFate],
    first_cells: &[Option<u64>],
) -> (Vec<CellRow>, Vec<AttractorRow>) {
    let cell_rows: Vec<CellRow> =
        fates.iter().enumerate().map(|(c, &f)| cell_row(plane, c, f)).collect();
    let mut starts = vec![0u32; catalog.attractors().len()];
    for f in fates {
        starts[f.attractor] += 1;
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
                first_cell: first_cells.get(i).copied().flatten(),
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

/// `manifest.json`: the command line, every resolved setting, the shard, the engine.
fn basins_manifest(
    setup: &Setup,
    threads: usize,
    shard: Shard,
    started: &str,
    finished: Option<&str>,
) -> Value {
    json!({
        "format": FORMAT,
        "engine": { "name": "facegear", "version": VERSION, "git_revision": GIT_REVISION },
        "command": std::env::args().collect::<Vec<_>>(),
        "resolved": resolved_json(setup),
        "params_file": setup.params_file,
        "fingerprint": setup.fingerprint(),
        "shard": { "index": shard.index, "count": shard.count },
        "run": { "threads": threads, "started": started, "finished": finished },
    })
}

/// The manifest's `resolved`: every setting that determines the rows (what the fingerprint
/// hashes).
fn resolved_json(setup: &Setup) -> Value {
    let (s, a, p) = (&setup.settings, &setup.settings.analysis, &setup.plane);
    let m = BASIN_MATCH;
    json!({
        "omega": setup.omega,
        "backlash": s.backlash,
        "params": params_json(&setup.params),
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
            "chunk_cells": CHUNK_CELLS,
            "rule": "first phase: the static equilibrium's full response is attractor 0, then the coarse sub-grid's cells are classified and recorded one by one in cell order, each against the catalog so far; second phase: every other cell is classified against the first phase's catalog (frozen) and recorded in chunks of chunk_cells in cell order, each chunk into its own copy of that catalog; join: the chunks' own attractors are matched chunk by chunk against the catalog so far, so ids go by first cell",
        },
        "matching": {
            "scale": setup.scale, "rel_tol": m.rel_tol, "set_rel_tol": m.set_rel_tol,
            "capture_sections": m.capture_sections,
            "set_capture_sections": m.set_capture_sections,
            "capture_periods": m.capture_periods.unwrap_or(a.transient_periods),
        },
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

    #[test]
    fn the_second_phase_chunks_are_fixed_by_the_grid_and_cover_every_other_cell() {
        let p = Plane { states: [5, 11], range: [(0.0, 1.0), (0.0, 1.0)], cells: [40, 30] };
        let chunks = second_phase_chunks(&p);
        let coarse = p.coarse_cells();
        assert_eq!(chunks.len(), (1200 - 64usize).div_ceil(CHUNK_CELLS));
        assert!(chunks[..chunks.len() - 1].iter().all(|c| c.len() == CHUNK_CELLS));
        let all: Vec<usize> = chunks.concat();
        assert!(all.windows(2).all(|w| w[0] < w[1]), "cell order");
        assert_eq!(all.len() + coarse.len(), p.len());
        assert!(coarse.iter().all(|c| !all.contains(c)));
        let bad = |n: u32| bad_message(check_shard_count(&chunks, n, "--shard 0/N"));
        assert!(check_shard_count(&chunks, chunks.len() as u32, "--shard").is_ok());
        assert!(bad(chunks.len() as u32 + 1).contains("--shard 0/N: the plane has only 5 chunk(s)"));
        // A plane of coarse cells only has no chunk; one shard still runs it.
        let tiny = Plane { cells: [8, 8], ..p };
        assert!(second_phase_chunks(&tiny).is_empty());
        assert!(check_shard_count(&[], 1, "--shard").is_ok());
    }
}
