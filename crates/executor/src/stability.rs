//! `facegear stability FILE [--out DIR] [--threads N] [--shard K/N] [--resume]`: the stability
//! chart of a `[stability]` file (docs/interface.md "stability charts") — the Floquet
//! multipliers of every cell of ω_h × a parameter, each cell typed by its critical multiplier
//! ([`facegear_core::stability`]), the boundaries between stable and unstable cells located
//! along ω_h, and the chart.
//!
//! The lines of the chart (one parameter value, every ω_h) run on a rayon pool, and a line's
//! cells in parallel too (`mesh = "linear"`: independent cells; `mesh = "orbit"`: each cell's
//! Newton starts from its left neighbour's orbit, so a line's cells run in order and its
//! boundaries in parallel). A finished line is written whole
//! ([`crate::dataset::stability`]), so `--resume` skips it; `--shard K/N` runs the lines with
//! `index % N == K` into `DIR/shard-K-of-N/`, which `facegear merge` joins. The rows depend only
//! on the file. SIGINT/SIGTERM start no further line, write the ones in flight and exit 130/143.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use facegear_core::continuation::Shooter;
use facegear_core::model::FaceGear;
use facegear_core::solver::{Rk4, Rk4Config, SolverStats};
use facegear_core::stability::{linear_cell, locate_boundary, orbit_cell, Boundary, Cell};
use facegear_core::systems::Mathieu;
use facegear_core::{BacklashModel, Params, Vector};
use facegear_planner::{stability_from_file, StabilityMesh, StabilityPlan, StabilitySystem};
use rayon::prelude::*;
use serde_json::{json, Value};

use crate::cli::StabilityArgs;
use crate::dataset::stability::{self as table, BoundaryRow, CellRow};
use crate::dataset::{self, DirLock, STABILITY_FORMAT};
use crate::failure::{bad, bad_input};
use crate::manifest;
use crate::output::{check_output_location, resolve_shard, resolve_threads, shard_dir, Shard};
use crate::signals::Interrupt;

/// Newton tolerance of an orbit cell, `|P(x) − x| ≤ tol (1 + |x|)`.
const NEWTON_TOL: f64 = 1e-10;
/// Newton iterations allowed per orbit cell.
const NEWTON_ITER: u32 = 12;
/// The chart's formats when a run or a merge completes.
const CHART_FORMATS: [crate::plot::Format; 2] =
    [crate::plot::Format::Png, crate::plot::Format::Svg];
/// Evaluations allowed per located boundary.
const LOCATE_ITER: u32 = 60;

/// The period-locked scheme of `[solver]` (the monodromy is the discretised map's).
fn solver_config(plan: &StabilityPlan) -> anyhow::Result<Rk4Config> {
    let s = &plan.solver;
    let Some(scheme) = s.method.scheme() else {
        bad_input!(
            "solver.method: a stability chart takes the period-locked rk4, rk6 or rk8, got `{}`",
            s.method.as_str()
        );
    };
    Ok(Rk4Config {
        steps_per_period: s.steps_per_period,
        max_step: s.max_step,
        dense_stops: false,
        max_steps: s.max_steps,
        scheme,
    })
}

/// The in-contact linear time-varying mesh of `p`: the dead zone replaced by its contact
/// branch, `g(λ) = λ` (the constant offset `b` only shifts the forced response, not the
/// multipliers).
fn linear_mesh(p: &Params) -> Params {
    Params { backlash: BacklashModel::DeadZone, b: 0.0, poly_coeffs: None, ..p.clone() }
}

/// How one line's cells are computed.
#[derive(Clone)]
enum LineModel {
    /// The face gear's linear mesh at these parameters.
    Linear(Params),
    /// The face gear's period-1 orbit at these parameters, settled for `transient` periods.
    Orbit(Params, u32),
    /// The Mathieu equation with (ζ, ε).
    Mathieu(f64, f64),
}

/// A cell of an independent-cell model at ω.
fn independent_cell(model: &LineModel, cfg: Rk4Config, omega: f64) -> Result<Cell, String> {
    let mut stats = SolverStats::default();
    match model {
        LineModel::Linear(p) => {
            let sys = FaceGear::new(p, omega).map_err(|e| e.to_string())?;
            let mut tangent = Rk4::<24>::new(cfg);
            linear_cell(&sys, &mut tangent, &sys.static_equilibrium(), &mut stats)
                .map_err(|e| e.to_string())
        }
        LineModel::Mathieu(zeta, eps) => {
            let sys = Mathieu { zeta: *zeta, eps: *eps, omega };
            let mut tangent = Rk4::<4>::new(cfg);
            linear_cell(&sys, &mut tangent, &Vector::<2>::zeros(), &mut stats)
                .map_err(|e| e.to_string())
        }
        LineModel::Orbit(..) => Err("an orbit cell needs its start".into()),
    }
}

type Shoot = Shooter<Rk4<12>, Rk4<24>>;

/// The orbit cell at ω from `x0`, or (without a start, or when Newton from it fails) from the
/// response settled for `transient` periods from the static equilibrium.
fn orbit_cell_at(
    p: &Params,
    transient: u32,
    sh: &mut Shoot,
    omega: f64,
    x0: Option<&Vector<12>>,
) -> Result<(Cell, Vector<12>), String> {
    let sys = FaceGear::new(p, omega).map_err(|e| e.to_string())?;
    if let Some(x) = x0 {
        if let Ok(found) = orbit_cell(&sys, sh, x, NEWTON_TOL, NEWTON_ITER) {
            return Ok(found);
        }
    }
    let x = sh.map(&sys, &sys.static_equilibrium(), transient.max(1)).map_err(|e| e.to_string())?;
    orbit_cell(&sys, sh, &x, NEWTON_TOL, NEWTON_ITER).map_err(|e| e.to_string())
}

/// One line's cells (ω ascending) and, for the orbit model, each cell's orbit.
type LineCells = Vec<(f64, Result<Cell, String>, Option<Vector<12>>)>;

/// The cells of one line.
fn line_cells(model: &LineModel, cfg: Rk4Config, omegas: &[f64]) -> LineCells {
    match model {
        LineModel::Orbit(p, transient) => {
            let mut sh = Shooter::new(Rk4::<12>::new(cfg), Rk4::<24>::new(cfg));
            let mut warm: Option<Vector<12>> = None;
            let mut out = Vec::with_capacity(omegas.len());
            for &w in omegas {
                match orbit_cell_at(p, *transient, &mut sh, w, warm.as_ref()) {
                    Ok((c, x)) => {
                        warm = Some(x);
                        out.push((w, Ok(c), Some(x)));
                    }
                    Err(e) => {
                        warm = None;
                        out.push((w, Err(e), None));
                    }
                }
            }
            out
        }
        _ => omegas.par_iter().map(|&w| (w, independent_cell(model, cfg, w), None)).collect(),
    }
}

/// The boundaries between neighbouring cells of one line, in ω order.
fn line_boundaries(
    model: &LineModel,
    cfg: Rk4Config,
    cells: &LineCells,
    tol: f64,
) -> Vec<Boundary> {
    let pairs: Vec<usize> = (1..cells.len())
        .filter(|&i| match (&cells[i - 1].1, &cells[i].1) {
            (Ok(a), Ok(b)) => a.stable() != b.stable(),
            _ => false,
        })
        .collect();
    let located: Vec<Option<Boundary>> = pairs
        .par_iter()
        .map(|&i| {
            let (lo, hi) = (&cells[i - 1], &cells[i]);
            let (Ok(a), Ok(b)) = (&lo.1, &hi.1) else { return None };
            match model {
                LineModel::Orbit(p, transient) => {
                    let mut sh = Shooter::new(Rk4::<12>::new(cfg), Rk4::<24>::new(cfg));
                    // Newton from the orbit of the nearer end.
                    let start = |w: f64| if w - lo.0 <= hi.0 - w { lo.2 } else { hi.2 };
                    locate_boundary((lo.0, *a), (hi.0, *b), tol, LOCATE_ITER, |w| {
                        orbit_cell_at(p, *transient, &mut sh, w, start(w).as_ref())
                            .ok()
                            .map(|r| r.0)
                    })
                }
                _ => locate_boundary((lo.0, *a), (hi.0, *b), tol, LOCATE_ITER, |w| {
                    independent_cell(model, cfg, w).ok()
                }),
            }
        })
        .collect();
    located.into_iter().flatten().collect()
}

/// The model of line `index`.
fn line_model(plan: &StabilityPlan, index: usize) -> LineModel {
    match (plan.stability.system, plan.stability.mesh) {
        (StabilitySystem::Mathieu { .. }, _) => {
            let (zeta, eps) = plan.mathieu(index).unwrap_or((0.0, 0.0));
            LineModel::Mathieu(zeta, eps)
        }
        (StabilitySystem::FaceGear, StabilityMesh::Linear) => {
            LineModel::Linear(linear_mesh(&plan.line_params(index)))
        }
        (StabilitySystem::FaceGear, StabilityMesh::Orbit) => {
            LineModel::Orbit(plan.line_params(index), plan.analysis.transient_periods)
        }
    }
}

/// The rows of line `index`: its cells and its located boundaries.
fn run_line(
    plan: &StabilityPlan,
    cfg: Rk4Config,
    index: usize,
) -> (Vec<CellRow>, Vec<BoundaryRow>) {
    let s = &plan.stability;
    let value = s.values[index];
    let model = line_model(plan, index);
    let cells = line_cells(&model, cfg, &s.omegas);
    let boundaries =
        if s.locate { line_boundaries(&model, cfg, &cells, s.locate_tol) } else { Vec::new() };
    let cell_rows = cells
        .iter()
        .map(|(w, c, _)| match c {
            Ok(c) => CellRow {
                omega: *w,
                value,
                rho: Some(c.rho),
                critical: c.critical.map(|k| k.as_str().to_string()),
                mu_re: Some(c.mu.0),
                mu_im: Some(c.mu.1),
                message: None,
            },
            Err(e) => CellRow { omega: *w, value, message: Some(e.clone()), ..Default::default() },
        })
        .collect();
    let boundary_rows = boundaries
        .iter()
        .map(|b| BoundaryRow {
            param: s.param.to_string(),
            value,
            omega: b.omega,
            kind: b.kind.as_str().to_string(),
            mu_re: Some(b.mu.0),
            mu_im: Some(b.mu.1),
            lo: b.lo,
            hi: b.hi,
        })
        .collect();
    (cell_rows, boundary_rows)
}

/// Every input check that can fail before work starts: the solver, each line's model.
fn check_lines(plan: &StabilityPlan) -> anyhow::Result<()> {
    if plan.stability.system != StabilitySystem::FaceGear {
        return Ok(());
    }
    let w = plan.stability.omegas[0];
    for (i, v) in plan.stability.values.iter().enumerate() {
        let p = match line_model(plan, i) {
            LineModel::Linear(p) | LineModel::Orbit(p, _) => p,
            LineModel::Mathieu(..) => continue,
        };
        if let Err(e) = FaceGear::new(&p, w) {
            bad_input!("stability.values: {} = {v}: {e}", plan.stability.param);
        }
    }
    Ok(())
}

/// `facegear stability`.
pub fn run(args: &StabilityArgs) -> anyhow::Result<ExitCode> {
    let plan = stability_from_file(&args.file)?;
    let threads = resolve_threads(args.threads)?;
    let shard = resolve_shard(args.shard.as_deref())?;
    let cfg = solver_config(&plan)?;
    check_lines(&plan)?;
    let base = args.out.clone().unwrap_or_else(|| plan.output.dir.clone());
    let dir = shard_dir(&base, shard);
    check_output_location(&dir)?;
    let exists = dir.join(dataset::FINGERPRINT_FILE).exists();
    if exists && !args.resume {
        bad_input!(
            "output directory {} already holds a dataset; pass --resume to continue it, or choose another --out",
            dir.display()
        );
    }
    let done = if exists {
        match table::resume_lines(&dir, &plan.fingerprint) {
            Ok(r) => r.done,
            Err(e @ dataset::DatasetError::FingerprintMismatch { .. }) => {
                bad_input!("cannot resume into {}: {e}", dir.display())
            }
            Err(e) => return Err(anyhow::Error::new(e).context("resuming the dataset")),
        }
    } else {
        Default::default()
    };
    let lines: Vec<usize> = (0..plan.stability.values.len())
        .filter(|i| *i as u32 % shard.count == shard.index && !done.contains(i))
        .collect();
    std::fs::create_dir_all(&dir)
        .map_err(|e| bad(format!("cannot create output directory {}: {e}", dir.display())))?;
    let lock = DirLock::acquire(&dir).map_err(bad)?;
    if !exists {
        dataset::branches::write_fingerprint(&dir, &plan.fingerprint)?;
    } else {
        eprintln!("facegear: resuming {}: {} line(s) already written", dir.display(), done.len());
    }
    let started = manifest::now_rfc3339();
    dataset::write_manifest(
        &dir,
        &stability_manifest(&plan, shard, threads, &started, None, &dir)?,
    )?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let started_at = Instant::now();
    let interrupt = Interrupt::install()?;
    let fingerprint = plan.fingerprint.as_str();
    let results: Vec<anyhow::Result<()>> = pool.install(|| {
        lines
            .par_iter()
            .map(|&index| {
                if interrupt.requested() {
                    return Ok(());
                }
                let (cells, boundaries) = run_line(&plan, cfg, index);
                table::write_line(
                    &dir,
                    index,
                    fingerprint,
                    plan.stability.param,
                    &cells,
                    &boundaries,
                )
                .with_context(|| format!("writing line {index} of the chart"))
            })
            .collect()
    });
    if let Some(e) = results.into_iter().find_map(Result::err) {
        return Err(e.context(format!(
            "the chart stopped; every line written is kept. Fix the cause, then resume with: {}",
            resume_command(&plan, &dir, shard)
        )));
    }
    if interrupt.requested() {
        dataset::write_manifest(
            &dir,
            &stability_manifest(&plan, shard, threads, &started, None, &dir)?,
        )?;
        eprintln!("facegear: interrupted; resume with: {}", resume_command(&plan, &dir, shard));
        drop(lock);
        return Ok(ExitCode::from(interrupt.exit_code()));
    }
    if shard.count == 1 {
        crate::plot::stability::write_chart(&dir, &dir, &CHART_FORMATS, None)
            .context("drawing the stability chart")?;
    }
    let finished = manifest::now_rfc3339();
    let mut m = stability_manifest(&plan, shard, threads, &started, Some(&finished), &dir)?;
    m["run"]["wall_s"] = json!(started_at.elapsed().as_secs_f64());
    m["run"]["lines_run"] = json!(lines.len());
    dataset::write_manifest(&dir, &m)?;
    eprintln!("facegear: {} in {}", counts_line(&m["counts"]), dir.display());
    drop(lock);
    Ok(ExitCode::SUCCESS)
}

fn counts_line(c: &Value) -> String {
    format!(
        "{} line(s), {} cells ({} stable, {} flip, {} fold, {} torus, {} without multipliers), {} boundaries",
        c["lines"], c["cells"], c["stable"], c["flip"], c["fold"], c["torus"], c["failed"], c["boundaries"]
    )
}

/// The command that resumes this run into `dir` (the shard's directory).
fn resume_command(plan: &StabilityPlan, dir: &Path, shard: Shard) -> String {
    let m = json!({ "format": STABILITY_FORMAT, "sweep": { "origin": plan.origin } });
    crate::output::resume_command(&m, dir, shard.index, shard.count)
}

/// What the line files of `dir` hold.
fn written(dir: &Path) -> anyhow::Result<Value> {
    let (_, cells) = table::read_cells(dir)?;
    let boundaries = table::read_boundaries(dir)?;
    let mut kinds: BTreeMap<&str, u64> = BTreeMap::new();
    for c in &cells {
        let k = match (&c.rho, &c.critical) {
            (None, _) => "failed",
            (Some(_), None) => "stable",
            (Some(_), Some(k)) => k.as_str(),
        };
        *kinds.entry(k).or_insert(0) += 1;
    }
    let n = |k: &str| kinds.get(k).copied().unwrap_or(0);
    Ok(json!({
        "lines": table::lines_written(dir)?.len(), "cells": cells.len(), "stable": n("stable"),
        "flip": n("flip"), "fold": n("fold"), "torus": n("torus"), "failed": n("failed"),
        "boundaries": boundaries.len(),
    }))
}

/// The manifest of a stability dataset: the file as given, the resolved parameters and
/// settings, engine version and git revision, the shard, the run and what is written.
fn stability_manifest(
    plan: &StabilityPlan,
    shard: Shard,
    threads: usize,
    started: &str,
    finished: Option<&str>,
    dir: &Path,
) -> anyhow::Result<Value> {
    let s = &plan.stability;
    let system = match s.system {
        StabilitySystem::FaceGear => json!({ "name": "face-gear" }),
        StabilitySystem::Mathieu { zeta, eps } => json!({
            "name": "mathieu", "equation": "x'' + 2 zeta x' + (1 + eps cos(omega t)) x = 0",
            "zeta": zeta, "eps": eps,
        }),
    };
    let mine = (0..s.values.len()).filter(|i| *i as u32 % shard.count == shard.index).count();
    let span = |v: &[f64]| json!({ "start": v.first(), "stop": v.last(), "count": v.len() });
    Ok(json!({
        "format": STABILITY_FORMAT,
        "engine": { "name": "facegear", "version": manifest::VERSION, "git_revision": manifest::GIT_REVISION },
        "sweep": { "name": plan.name, "origin": plan.origin, "text": plan.source_text },
        "resolved": {
            "params": manifest::params_json(&plan.params),
            "solver": manifest::solver_json(&plan.solver),
            "analysis": { "transient_periods": plan.analysis.transient_periods },
            "stability": {
                "system": system, "mesh": s.mesh.as_str(),
                "mesh_model": match s.mesh {
                    StabilityMesh::Linear => "the in-contact linear time-varying mesh g(lam) = lam: the monodromy of one mesh period",
                    StabilityMesh::Orbit => "the period-1 orbit of the full model by Newton shooting, each cell started from its left neighbour's orbit",
                },
                "omega": span(&s.omegas), "param": s.param, "values": s.values,
                "locate": s.locate, "locate_tol": s.locate_tol, "locate_max_evaluations": LOCATE_ITER,
                "newton_tol": NEWTON_TOL, "newton_iterations": NEWTON_ITER,
                "stable": "rho <= 1", "test_function": "rho - 1",
            },
        },
        "plan": { "fingerprint": plan.fingerprint, "lines": s.values.len(), "lines_in_shard": mine, "cells": s.values.len() * s.omegas.len() },
        "shard": { "index": shard.index, "count": shard.count },
        "run": { "threads": threads, "started": started, "finished": finished },
        "counts": written(dir)?,
    }))
}

/// `facegear merge` of the shards of one stability file: the line files copied into `out`, a
/// manifest that is the first shard's with the merged counts, and the chart.
pub fn merge(
    shards: &BTreeMap<u32, (std::path::PathBuf, Value)>,
    count: u32,
    out: &Path,
) -> anyhow::Result<ExitCode> {
    let ordered: Vec<std::path::PathBuf> = shards.values().map(|(d, _)| d.clone()).collect();
    table::merge_lines(&ordered, out).map_err(crate::failure::merge_failure)?;
    crate::plot::stability::write_chart(out, out, &CHART_FORMATS, None)
        .context("drawing the stability chart")?;
    let mut m = shards.values().next().map(|(_, m)| m.clone()).unwrap_or_default();
    m["shard"] = json!({ "index": null, "count": count, "merged": true });
    m["run"]["finished"] = json!(manifest::now_rfc3339());
    m["counts"] = written(out)?;
    m["merged_from"] = json!(shards
        .iter()
        .map(|(k, (d, sm))| json!({ "shard": k, "dir": d, "finished": sm["run"]["finished"], "counts": sm["counts"] }))
        .collect::<Vec<_>>());
    dataset::write_manifest(out, &m)?;
    println!("merged {count} shard(s) into {}: {}", out.display(), counts_line(&m["counts"]));
    Ok(ExitCode::SUCCESS)
}
