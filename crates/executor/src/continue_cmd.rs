//! `facegear continue FILE [--out DIR] [--threads N] [--shard K/N]`: the branches of periodic
//! orbits of a `[continuation]` file (CONTRACT.md "Continuation"), one family per backlash value,
//! the families in parallel on a rayon pool. Each family is one Parquet file
//! `DIR/branches/b{index:04}.parquet`, written whole or not at all: a re-run skips the families
//! whose file exists (resumable per family). `--shard K/N` runs the backlash values with
//! `index % N == K`. `DIR/manifest.json` records the file, the settings and the files.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use facegear_core::continuation::{continue_family, Clearance, Family, Settings, Shooter};
use facegear_core::model::{FaceGear, DLAM, LAM};
use facegear_core::solver::{Rk4, Rk4Config, Scheme};
use facegear_core::Params;
use facegear_planner::{continuation_from_file, ContinuationPlan, Method};
use rayon::prelude::*;

use crate::cli::ContinueArgs;
use crate::dataset::branches;
use crate::failure::{bad, bad_input};
use crate::job::Workspace;
use crate::sweep::{resolve_shard, resolve_threads};

/// The face gear in ω_h at one parameter set, watching λ against ±b.
struct OmegaFamily {
    params: Params,
}

impl Family<12> for OmegaFamily {
    type System = FaceGear;
    fn system(&self, p: f64) -> Result<FaceGear, String> {
        FaceGear::new(&self.params, p).map_err(|e| e.to_string())
    }
    fn clearance(&self, _p: f64) -> Option<Clearance> {
        let sys = FaceGear::new(&self.params, 1.0).ok()?;
        sys.clearance().map(|b| Clearance { pos: LAM, vel: DLAM, b })
    }
}

fn rk4_config(plan: &ContinuationPlan) -> anyhow::Result<Rk4Config> {
    let s = &plan.solver;
    let scheme = match s.method {
        Method::Rk4 => Scheme::Rk4,
        Method::Rk6 => Scheme::Rk6,
        Method::Rk8 => Scheme::Rk8,
        _ => bad_input!("solver.method: continuation runs on the period-locked rk4, rk6 or rk8"),
    };
    Ok(Rk4Config {
        steps_per_period: s.steps_per_period,
        max_step: s.max_step,
        dense_stops: false,
        max_steps: s.max_steps,
        scheme,
    })
}

type Shoot = Shooter<Rk4<12>, Rk4<24>>;

/// The start orbit of one family: settled for `transient_periods`, then Newton on `Pⁿ − x`.
fn start_orbit(
    plan: &ContinuationPlan,
    fam: &OmegaFamily,
    sh: &mut Shoot,
) -> Result<facegear_core::Vector<12>, String> {
    let c = &plan.continuation;
    let sys = fam.system(c.start_omega)?;
    let x = sh
        .map(&sys, &sys.static_equilibrium(), plan.analysis.transient_periods.max(1))
        .map_err(|e| e.to_string())?;
    let y = sh.map(&sys, &x, c.period).map_err(|e| e.to_string())?;
    let scale = 1.0 + x.norm();
    if (y - x).norm() > 1e-3 * scale {
        return Err(format!(
            "the start at start_omega = {} does not settle on a period-{} orbit in {} periods",
            c.start_omega, c.period, plan.analysis.transient_periods
        ));
    }
    sh.newton(&sys, &x, c.period, 1e-11, 30).map(|(x, _)| x).map_err(|e| e.to_string())
}

/// `facegear continue`.
pub fn run(args: &ContinueArgs) -> anyhow::Result<ExitCode> {
    let plan = continuation_from_file(&args.file)?;
    let threads = resolve_threads(args.threads)?;
    let shard = resolve_shard(args.shard.as_deref())?;
    let cfg = rk4_config(&plan)?;
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from(&plan.output.dir));
    let c = plan.continuation.clone();
    let mine: Vec<(usize, f64)> = c
        .backlash
        .iter()
        .copied()
        .enumerate()
        .filter(|(i, _)| *i as u32 % shard.count == shard.index)
        .collect();
    let dir = out.join("branches");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let families: Vec<(usize, f64, OmegaFamily)> = mine
        .iter()
        .map(|&(i, b)| {
            let mut ws = Workspace::new(&plan.solver);
            let params = ws.job_params(&plan.params, b).map_err(bad)?;
            Ok((i, b, OmegaFamily { params }))
        })
        .collect::<anyhow::Result<_>>()?;
    // Every start orbit first: a period the start does not settle on is bad input (exit 2),
    // reported before any branch is followed.
    let starts: Vec<Result<_, String>> = pool.install(|| {
        families
            .par_iter()
            .map(|(_, _, fam)| {
                let mut sh = Shooter::new(Rk4::<12>::new(cfg), Rk4::<24>::new(cfg));
                start_orbit(&plan, fam, &mut sh)
            })
            .collect()
    });
    let mut x0s = Vec::new();
    for ((_, b, _), s) in families.iter().zip(starts) {
        match s {
            Ok(x) => x0s.push(x),
            Err(e) => bad_input!("continuation.period: backlash {b}: {e}"),
        }
    }
    let set = Settings {
        max_points: c.max_points as usize,
        switch_depth: c.switch_depth,
        ..Settings::new(c.omega_start, c.omega_stop, c.step)
    };
    let results: Vec<anyhow::Result<(usize, usize)>> = pool.install(|| {
        families
            .par_iter()
            .zip(x0s.par_iter())
            .map(|((i, b, fam), x0)| {
                let path = dir.join(format!("b{i:04}.parquet"));
                if path.exists() {
                    return Ok((*i, 0));
                }
                let mut sh = Shooter::new(Rk4::<12>::new(cfg), Rk4::<24>::new(cfg));
                let fam_branches = continue_family(fam, &mut sh, x0, c.start_omega, c.period, &set)
                    .map_err(|e| anyhow::anyhow!("backlash {b}: {e}"))?;
                let rows = branches::rows_of(&fam_branches, *b);
                branches::write(&path, &rows)?;
                Ok((*i, rows.len()))
            })
            .collect()
    });
    let mut files = Vec::new();
    for r in results {
        let (i, n) = r?;
        files.push(serde_json::json!({ "file": format!("branches/b{i:04}.parquet"),
            "backlash": c.backlash[i], "rows_written": n }));
    }
    let manifest = serde_json::json!({
        "kind": "continuation",
        "name": plan.name,
        "origin": plan.origin,
        "source": plan.source_text,
        "engine_version": env!("CARGO_PKG_VERSION"),
        "continuation": {
            "omega": { "start": c.omega_start, "stop": c.omega_stop },
            "backlash": c.backlash,
            "period": c.period,
            "start_omega": c.start_omega,
            "step": c.step,
            "max_points": c.max_points,
            "switch_depth": c.switch_depth,
        },
        "shard": { "index": shard.index, "count": shard.count },
        "files": files,
    });
    let path = out.join(if shard.count > 1 {
        format!("manifest.shard{}.json", shard.index)
    } else {
        "manifest.json".to_string()
    });
    std::fs::write(&path, serde_json::to_string_pretty(&manifest)?)?;
    eprintln!("facegear: {} families in {}", files.len(), dir.display());
    Ok(ExitCode::SUCCESS)
}
