//! `facegear continue FILE [--out DIR] [--threads N] [--shard K/N] [--resume]`: the branches of
//! periodic orbits of a `[continuation]` file (docs/guide/continuation.md), one family per
//! backlash value, the families in parallel on a rayon pool.
//!
//! Everything that can be bad input — the file, the solver, every family's start orbit (it must
//! settle on the stated period) and the output directory — is checked before anything is
//! written (exit 2 naming the key). Each family is one file `branches/b{index:04}.parquet`,
//! written whole ([`crate::dataset::branches`]), so `--resume` skips the families already
//! written. `--shard K/N` runs the backlash values with `index % N == K` into
//! `DIR/shard-K-of-N/`, which `facegear merge` joins. A corrector that fails ends its branch with
//! label `end` and the reason; a family whose start cannot even be evaluated is one `end` row.
//! A finished run of the whole file (and `merge`) also writes `DIR/two_parameter.parquet`, the
//! families' special points joined into curves ([`crate::two_parameter`]).

use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use facegear_core::continuation::{
    continue_family, Branch, Clearance, Family, Label, Settings, Shooter,
};
use facegear_core::model::{FaceGear, DLAM, LAM};
use facegear_core::solver::{Rk4, Rk4Config};
use facegear_core::{Params, Vector};
use facegear_planner::{continuation_from_file, ContinuationPlan};
use rayon::prelude::*;
use serde_json::{json, Value};

use crate::cli::ContinueArgs;
use crate::dataset::branches::{self, BranchRow};
use crate::dataset::{self, DirLock};
use crate::failure::{bad, bad_input};
use crate::job::Workspace;
use crate::manifest;
use crate::output::{check_output_location, resolve_shard, resolve_threads, shard_dir, Shard};
use crate::signals::Interrupt;

/// Newton tolerance of the start orbit, `|Pⁿ(x) − x| ≤ tol (1 + |x|)`.
const START_TOL: f64 = 1e-11;
/// Newton iterations allowed for the start orbit.
const START_ITER: u32 = 30;
/// How close `Pⁿ(x)` must be to `x` after the transient for the start to count as settled on
/// period n (relative to `1 + |x|`).
const SETTLED_TOL: f64 = 1e-3;
/// The manifest's `format`.
pub use crate::dataset::CONTINUATION_FORMAT as FORMAT;

/// The face gear in ω_h at one parameter set, watching λ against ±b.
pub struct OmegaFamily {
    params: Params,
    clearance: Clearance,
}

impl OmegaFamily {
    /// The family at `params` (a polynomial mesh watches λ against the set's b).
    pub fn new(params: Params) -> Self {
        let b = FaceGear::new(&params, 1.0).ok().and_then(|s| s.clearance()).unwrap_or(params.b);
        OmegaFamily { params, clearance: Clearance { pos: LAM, vel: DLAM, b } }
    }
}

impl Family<12> for OmegaFamily {
    type System = FaceGear;
    fn system(&self, p: f64) -> Result<FaceGear, String> {
        FaceGear::new(&self.params, p).map_err(|e| e.to_string())
    }
    fn clearance(&self, _p: f64) -> Option<Clearance> {
        Some(self.clearance)
    }
}

type Shoot = Shooter<Rk4<12>, Rk4<24>>;

/// The period-locked scheme of `[solver]` (the shooting map is the discretised one; the planner
/// refuses any other method, naming `solver.method`).
fn solver_config(plan: &ContinuationPlan) -> anyhow::Result<Rk4Config> {
    let s = &plan.solver;
    let scheme = s.method.scheme().ok_or_else(|| {
        anyhow::anyhow!("solver.method `{}` has no period-locked scheme", s.method.as_str())
    })?;
    Ok(Rk4Config {
        steps_per_period: s.steps_per_period,
        max_step: s.max_step,
        dense_stops: false,
        max_steps: s.max_steps,
        scheme,
    })
}

/// The continuation settings of a plan.
pub fn settings(plan: &ContinuationPlan) -> Settings {
    let c = &plan.continuation;
    Settings {
        max_points: c.max_points as usize,
        switch_depth: c.switch_depth,
        ..Settings::new(c.omega_start, c.omega_stop, c.step)
    }
}

/// The start orbit of one family: the response at `start_omega` settled for
/// `transient_periods` from the static equilibrium, then Newton on `Pⁿ(x) − x`. `Err`: why the
/// start is no period-n orbit (bad input).
fn start_orbit(
    plan: &ContinuationPlan,
    fam: &OmegaFamily,
    sh: &mut Shoot,
) -> Result<Vector<12>, String> {
    let c = &plan.continuation;
    let n = c.period;
    let sys = fam.system(c.start_omega)?;
    let transient = plan.analysis.transient_periods.max(1);
    let x = sh.map(&sys, &sys.static_equilibrium(), transient).map_err(|e| e.to_string())?;
    let scale = 1.0 + x.norm();
    let y = sh.map(&sys, &x, n).map_err(|e| e.to_string())?;
    if (y - x).norm() > SETTLED_TOL * scale {
        return Err(format!(
            "the response at start_omega = {} has not settled on a period-{n} orbit after {transient} periods (|P^{n}(x) - x| = {:.2e})",
            c.start_omega,
            (y - x).norm()
        ));
    }
    for d in (1..n).filter(|d| n.is_multiple_of(*d)) {
        let z = sh.map(&sys, &x, d).map_err(|e| e.to_string())?;
        if (z - x).norm() <= SETTLED_TOL * scale {
            return Err(format!(
                "the response at start_omega = {} settles on period {d}, not {n}",
                c.start_omega
            ));
        }
    }
    sh.newton(&sys, &x, n, START_TOL, START_ITER).map(|(x, _)| x).map_err(|e| {
        format!(
            "no period-{n} orbit near the settled response at start_omega = {}: {e}",
            c.start_omega
        )
    })
}

/// The rows of one family; `states`: the indices of the section states stored.
pub fn rows_of(family: &[Branch<12>], backlash: f64, states: &[usize]) -> Vec<BranchRow> {
    let mut rows = Vec::new();
    for b in family {
        for (i, p) in b.points.iter().enumerate() {
            let mu = p.critical();
            let o = p.orbit;
            let lam = p.x[LAM];
            rows.push(BranchRow {
                branch: b.id,
                parent: b.parent,
                point: i as u32,
                omega: p.p,
                backlash,
                period: b.period,
                stable: p.stable,
                mu_re: mu.re,
                mu_im: mu.im,
                mu_abs: mu.norm(),
                label: p.label.map(|l| l.as_str().to_string()),
                lam_min: o.map_or(lam, |o| o.lam_min),
                lam_max: o.map_or(lam, |o| o.lam_max),
                lam_rms: o.map_or(lam.abs(), |o| o.lam_rms),
                lam_pp: o.map_or(0.0, |o| o.lam_pp()),
                state: states.iter().map(|&i| p.x[i]).collect(),
                message: p.message.clone(),
            });
        }
    }
    rows
}

/// One family to run.
struct Job {
    index: usize,
    backlash: f64,
    family: OmegaFamily,
}

/// What a finished family reports.
struct Done {
    index: usize,
    rows: usize,
    wall_s: f64,
    rhs_evals: u64,
}

/// `facegear continue`.
pub fn run(args: &ContinueArgs) -> anyhow::Result<ExitCode> {
    let plan = continuation_from_file(&args.file)?;
    let threads = resolve_threads(args.threads)?;
    let shard = resolve_shard(args.shard.as_deref())?;
    let cfg = solver_config(&plan)?;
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
    let recovery = if exists {
        match branches::resume_families(&dir, &plan.fingerprint) {
            Ok(r) => r,
            Err(e @ dataset::DatasetError::FingerprintMismatch { .. }) => {
                bad_input!("cannot resume into {}: {e}", dir.display())
            }
            Err(e) => return Err(anyhow::Error::new(e).context("resuming the dataset")),
        }
    } else {
        Default::default()
    };
    let c = &plan.continuation;
    let mut ws = Workspace::new(&plan.solver);
    let mut jobs = Vec::new();
    for (index, &b) in c.backlash.iter().enumerate() {
        if index as u32 % shard.count != shard.index || recovery.done.contains(&index) {
            continue;
        }
        let params = ws
            .job_params(&plan.params, b)
            .map_err(|e| bad(format!("continuation.backlash: {b}: {e}")))?;
        jobs.push(Job { index, backlash: b, family: OmegaFamily::new(params) });
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let started_at = Instant::now();
    // SIGINT/SIGTERM (the sweep's mechanism): no family starts after it, the families in flight
    // finish and are written whole, then exit 130 (143) with the command that resumes.
    let interrupt = Interrupt::install()?;
    // Every start orbit first: a start that does not settle on the period is bad input,
    // reported before anything is written.
    let starts: Vec<Option<(Result<Vector<12>, String>, u64)>> = pool.install(|| {
        jobs.par_iter()
            .map(|j| {
                if interrupt.requested() {
                    return None;
                }
                let mut sh = Shooter::new(Rk4::<12>::new(cfg), Rk4::<24>::new(cfg));
                Some((start_orbit(&plan, &j.family, &mut sh), sh.stats.rhs_evals))
            })
            .collect()
    });
    let Some(starts) =
        starts.into_iter().collect::<Option<Vec<_>>>().filter(|_| !interrupt.requested())
    else {
        eprintln!("facegear: interrupted before any family was written; nothing changed");
        return Ok(ExitCode::from(interrupt.exit_code()));
    };
    let mut x0s = Vec::with_capacity(jobs.len());
    for (j, (s, _)) in jobs.iter().zip(&starts) {
        match s {
            Ok(x) => x0s.push(*x),
            Err(e) => bad_input!("continuation.period: backlash {}: {e}", j.backlash),
        }
    }

    std::fs::create_dir_all(&dir)
        .map_err(|e| bad(format!("cannot create output directory {}: {e}", dir.display())))?;
    let lock = DirLock::acquire(&dir).map_err(bad)?;
    if !exists {
        branches::write_fingerprint(&dir, &plan.fingerprint)?;
    } else {
        let rec = &recovery;
        eprintln!(
            "facegear: resuming {}: {} of the shard's families already written{}",
            dir.display(),
            rec.done.len(),
            if rec.removed_temp.len() + rec.removed_damaged.len() > 0 {
                format!(
                    " ({} temp file(s), {} damaged family file(s) removed)",
                    rec.removed_temp.len(),
                    rec.removed_damaged.len()
                )
            } else {
                String::new()
            }
        );
    }
    let started = manifest::now_rfc3339();
    dataset::write_manifest(
        &dir,
        &continuation_manifest(&plan, shard, threads, &started, None, &dir)?,
    )?;

    let set = settings(&plan);
    let fingerprint = plan.fingerprint.as_str();
    let results: Vec<anyhow::Result<Option<Done>>> = pool.install(|| {
        jobs.par_iter()
            .zip(x0s.par_iter())
            .zip(starts.par_iter())
            .map(|((j, x0), (_, start_evals))| {
                if interrupt.requested() {
                    return Ok(None);
                }
                let t0 = Instant::now();
                let mut sh = Shooter::new(Rk4::<12>::new(cfg), Rk4::<24>::new(cfg));
                let fam =
                    match continue_family(&j.family, &mut sh, x0, c.start_omega, c.period, &set) {
                        Ok(f) => f,
                        Err(e) => vec![Branch {
                            id: 0,
                            parent: None,
                            period: c.period,
                            points: vec![facegear_core::continuation::Point {
                                p: c.start_omega,
                                x: *x0,
                                multipliers: Vec::new(),
                                stable: false,
                                orbit: None,
                                label: Some(Label::End),
                                message: Some(format!(
                                    "the start orbit could not be continued: {e}"
                                )),
                            }],
                        }],
                    };
                let rows = rows_of(&fam, j.backlash, &plan.output.states);
                branches::write_family(&dir, j.index, fingerprint, &plan.output.state_names, &rows)
                    .with_context(|| format!("writing the family of backlash {}", j.backlash))?;
                let wall_s = t0.elapsed().as_secs_f64();
                eprintln!(
                    "facegear: backlash {}: {} branch(es), {} points ({}) in {wall_s:.1} s",
                    j.backlash,
                    fam.len(),
                    rows.len(),
                    label_line(&label_counts(&rows))
                );
                Ok(Some(Done {
                    index: j.index,
                    rows: rows.len(),
                    wall_s,
                    rhs_evals: sh.stats.rhs_evals + start_evals,
                }))
            })
            .collect()
    });
    let mut done = Vec::new();
    let mut failed = None;
    for r in results {
        match r {
            Ok(d) => done.extend(d),
            Err(e) => failed = failed.or(Some(e)),
        }
    }
    if let Some(e) = failed {
        // The families written are kept (each file is whole); --resume runs the others.
        return Err(e.context(format!(
            "the continuation stopped; every family written is kept. Fix the cause, then resume with: {}",
            resume_command(&plan, &dir, shard)
        )));
    }
    if interrupt.requested() {
        // The manifest stays unfinished (`merge` refuses it) but counts what is written.
        let m = continuation_manifest(&plan, shard, threads, &started, None, &dir)?;
        dataset::write_manifest(&dir, &m)?;
        eprintln!(
            "facegear: interrupted; {} of the shard's {} families written. Resume with: {}",
            m["counts"]["families"].as_u64().unwrap_or(0),
            m["plan"]["families_in_shard"].as_u64().unwrap_or(0),
            resume_command(&plan, &dir, shard)
        );
        drop(lock);
        return Ok(ExitCode::from(interrupt.exit_code()));
    }
    // The two-parameter curve table, once the dataset holds every family (a shard's families
    // are a part: `merge` writes the table of the whole).
    if shard.count == 1 {
        match crate::two_parameter::write_table(&dir, fingerprint)
            .context("writing the two-parameter curve table")?
        {
            Some(n) => eprintln!(
                "facegear: {n} two-parameter curve(s) in {}",
                dir.join(dataset::curves::CURVES_FILE).display()
            ),
            None => eprintln!("facegear: one backlash value: no two-parameter curves"),
        }
    }
    let finished = manifest::now_rfc3339();
    let mut m = continuation_manifest(&plan, shard, threads, &started, Some(&finished), &dir)?;
    m["run"]["wall_s"] = json!(started_at.elapsed().as_secs_f64());
    m["run"]["families_run"] = json!(done
        .iter()
        .map(|d| json!({ "index": d.index, "rows": d.rows, "wall_s": d.wall_s, "rhs_evals": d.rhs_evals }))
        .collect::<Vec<_>>());
    dataset::write_manifest(&dir, &m)?;
    let total: u64 = m["counts"]["rows"].as_u64().unwrap_or(0);
    eprintln!(
        "facegear: {} famil{} ({total} points) in {}",
        m["counts"]["families"].as_u64().unwrap_or(0),
        if m["counts"]["families"].as_u64() == Some(1) { "y" } else { "ies" },
        dir.display()
    );
    drop(lock);
    Ok(ExitCode::SUCCESS)
}

/// The command that resumes this run into `dir` (the shard's directory): the one `merge`
/// prints for an unfinished shard.
fn resume_command(plan: &ContinuationPlan, dir: &Path, shard: Shard) -> String {
    let m = json!({ "format": FORMAT, "sweep": { "origin": plan.origin } });
    crate::output::resume_command(&m, dir, shard.index, shard.count)
}

/// Special points per label.
pub fn label_counts(rows: &[BranchRow]) -> BTreeMap<String, u64> {
    let mut m = BTreeMap::new();
    for r in rows {
        if let Some(l) = &r.label {
            *m.entry(l.clone()).or_insert(0) += 1;
        }
    }
    m
}

fn label_line(m: &BTreeMap<String, u64>) -> String {
    if m.is_empty() {
        return "no special points".into();
    }
    m.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
}

/// The manifest of a continuation dataset: the file as given, the resolved parameters and
/// settings, engine version and git revision, the shard, the run and (read back from the family
/// files in `dir`) what is written.
fn continuation_manifest(
    plan: &ContinuationPlan,
    shard: Shard,
    threads: usize,
    started: &str,
    finished: Option<&str>,
    dir: &Path,
) -> anyhow::Result<Value> {
    let c = &plan.continuation;
    let set = settings(plan);
    let (families, counts) = written(dir)?;
    let mine = (0..c.backlash.len()).filter(|i| *i as u32 % shard.count == shard.index).count();
    Ok(json!({
        "format": FORMAT,
        "engine": { "name": "facegear", "version": manifest::VERSION, "git_revision": manifest::GIT_REVISION },
        "sweep": { "name": plan.name, "origin": plan.origin, "text": plan.source_text },
        "resolved": {
            "params": manifest::params_json(&plan.params),
            "solver": manifest::solver_json(&plan.solver),
            "analysis": { "transient_periods": plan.analysis.transient_periods },
            "continuation": {
                "omega": { "start": c.omega_start, "stop": c.omega_stop },
                "backlash": c.backlash, "period": c.period, "start_omega": c.start_omega,
                "step": c.step, "step_min": set.step_min, "step_max": set.step_max,
                "max_points": c.max_points, "switch_depth": c.switch_depth,
                "newton_tol": set.tol, "max_newton": set.max_newton, "locate_tol": set.locate_tol,
                "fd_step": set.fd_step, "max_branches": set.max_branches,
                "start": { "newton_tol": START_TOL, "settled_tol": SETTLED_TOL },
                "state_columns": plan.output.state_names,
            },
            "poly7_refit": "a poly7 family whose half backlash differs from the parameter set's b uses the constrained fit (docs/model.md) for its own b",
        },
        "plan": { "fingerprint": plan.fingerprint, "families": c.backlash.len(), "families_in_shard": mine },
        "shard": { "index": shard.index, "count": shard.count },
        "run": { "threads": threads, "started": started, "finished": finished },
        "counts": counts,
        "families": families,
    }))
}

/// What the family files of `dir` hold: one entry per family, and the totals.
fn written(dir: &Path) -> anyhow::Result<(Value, Value)> {
    let mut families = Vec::new();
    let (mut rows, mut labels) = (0u64, BTreeMap::<String, u64>::new());
    for (index, path) in branches::family_files(dir)? {
        let f = branches::open_family(&path)?;
        let l = label_counts(&f.rows);
        for (k, v) in &l {
            *labels.entry(k.clone()).or_insert(0) += v;
        }
        rows += f.rows.len() as u64;
        let n_branches = f.rows.iter().map(|r| r.branch).max().map_or(0, |b| b + 1);
        families.push(json!({
            "index": index, "backlash": f.rows.first().map(|r| r.backlash),
            "file": format!("{}/{}", branches::BRANCHES_DIR, branches::family_file(index)),
            "branches": n_branches, "rows": f.rows.len(), "labels": l,
        }));
    }
    let counts = json!({ "families": families.len(), "rows": rows, "labels": labels });
    Ok((Value::from(families), counts))
}

/// `facegear merge` of the shards of one continuation file (`shards`: index → directory and
/// manifest, all `count` of them, complete): the family files copied into `out`, and a manifest
/// that is the first shard's with the merged counts.
pub fn merge(
    shards: &BTreeMap<u32, (std::path::PathBuf, Value)>,
    count: u32,
    out: &Path,
) -> anyhow::Result<ExitCode> {
    let ordered: Vec<std::path::PathBuf> = shards.values().map(|(d, _)| d.clone()).collect();
    branches::merge_families(&ordered, out).map_err(crate::failure::merge_failure)?;
    let fingerprint = dataset::read_fingerprint(out)?;
    crate::two_parameter::write_table(out, &fingerprint)
        .context("writing the two-parameter curve table")?;
    let (families, counts) = written(out)?;
    let mut m = shards.values().next().map(|(_, m)| m.clone()).unwrap_or_default();
    m["shard"] = json!({ "index": null, "count": count, "merged": true });
    m["run"]["finished"] = json!(manifest::now_rfc3339());
    m["counts"] = counts;
    m["families"] = families;
    m["merged_from"] = json!(shards
        .iter()
        .map(|(k, (d, sm))| json!({
            "shard": k, "dir": d, "status": "complete", "finished": sm["run"]["finished"],
            "families": sm["counts"]["families"], "rows": sm["counts"]["rows"],
        }))
        .collect::<Vec<_>>());
    dataset::write_manifest(out, &m)?;
    println!(
        "merged {count} shard(s) into {}: {} families, {} points",
        out.display(),
        m["counts"]["families"],
        m["counts"]["rows"]
    );
    Ok(ExitCode::SUCCESS)
}
