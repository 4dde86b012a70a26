//! The pass over grid neighbours (issue 15): the changes between neighbouring jobs that are not
//! consecutive jobs of one warm-started chain — neighbouring chains along backlash (one chain
//! per b in a 2-D map chained along ω_h), and independent jobs along ω_h and backlash — located
//! once every job of the grid is committed.
//!
//! Each location is a function of the committed rows alone: the two neighbours' summary rows
//! and their final states (`DIR/final_states/`). A trial job between two chains starts from the
//! lower neighbour's final state (so it stays on that branch); a trial between independent jobs
//! starts the way they did, from the static equilibrium. The budget (`PASS_TRIALS_PER_JOB` of
//! the grid's jobs) is planned from the rows alone, spread over the grid's lines (the first
//! change of every line before the second of any), and the planned changes are cut into parts
//! of [`PASS_PART_CHANGES`], each written as `bifurcations/pass-<k:06>.parquet` when its
//! locations are done. A part is committed by its atomic rename; a resumed pass runs the parts
//! not yet there. So the rows do not depend on threads, on the order the parts finish, on a
//! kill and `--resume`, or on how the grid was sharded: the pass runs where the whole grid is —
//! at the end of an unsharded `sweep` (or its `--resume`), and for a sharded sweep in
//! `facegear sweep FILE --out MERGED --resume` on the merged dataset (a shard skips it).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use facegear_core::model::State;
use facegear_core::response::ResponseConfig;
use facegear_planner::{ChainAxis, DirectionMode, Plan};
use rayon::prelude::*;
use serde_json::json;

use crate::bifurcations::{
    locate_planned, plan_locations, Axis, LocateStats, Pair, Planned, MIN_CHAIN_TRIALS,
};
use crate::dataset::bifurcations::{self as table, BIFURCATIONS_DIR, PASS_PREFIX};
use crate::dataset::{self, SummaryRow};

/// Trial jobs the pass may spend per job of the grid (and at least [`MIN_CHAIN_TRIALS`]). A
/// trial between neighbouring chains starts from a neighbour's settled state at a nearby
/// backlash: on `sweeps/bifurcation-map.toml` it cost 0.13 s against the 0.57 s of a chain's
/// trial (36 trials in 4.5 s; docs/guide/bifurcations.md), so 0.06 per job stays near a tenth
/// of the sweep there; between independent jobs a trial costs what a job does.
pub const PASS_TRIALS_PER_JOB: f64 = 0.06;

/// Changes per part of the pass: what one interruption can lose.
pub const PASS_PART_CHANGES: usize = 16;

/// The trial budget of the pass over a grid of `jobs` jobs.
pub fn pass_budget(jobs: u64) -> u64 {
    ((PASS_TRIALS_PER_JOB * jobs as f64).ceil() as u64).max(MIN_CHAIN_TRIALS)
}

/// The axes the pass locates on: ω_h unless the grid is chained along it (those pairs are a
/// chain's own), backlash when the grid has two values or more.
fn pass_axes(plan: &Plan) -> Vec<Axis> {
    let warm = plan.grid.direction != DirectionMode::Independent;
    let mut axes = Vec::new();
    if plan.grid.omegas.len() >= 2 && !(warm && plan.grid.chain == ChainAxis::Omega) {
        axes.push(Axis::Omega);
    }
    if plan.grid.backlashes.len() >= 2 {
        axes.push(Axis::Backlash);
    }
    axes
}

/// Whether the plan has pairs for the pass.
pub fn has_pass(plan: &Plan) -> bool {
    plan.analysis.locate && !pass_axes(plan).is_empty()
}

/// A line of the grid along one axis: the direction, the grid index on the other of ω_h and
/// backlash, the parameter axes' values (their bits).
type LineKey = (u8, usize, Vec<u64>);

/// The neighbouring pairs of the pass among the complete grid's `rows` (sorted by job id), in
/// the canonical order: by axis, line, position on the line. The from-job is the lower
/// neighbour on the axis.
pub(crate) fn pass_pairs(
    plan: &Plan,
    rows: &[SummaryRow],
    finals: &HashMap<u64, State>,
) -> Vec<Pair> {
    let warm = plan.grid.direction != DirectionMode::Independent;
    let skip = usize::from(plan.grid.speed.is_some());
    let index = |values: &[f64], v: f64| values.iter().position(|x| x.to_bits() == v.to_bits());
    let mut pairs = Vec::new();
    let mut line_id = 0u64;
    for axis in pass_axes(plan) {
        // Lines: the jobs that differ only in this axis, keyed by direction, the other of
        // ω_h / backlash (its grid index) and the parameter axes' values.
        let mut lines: BTreeMap<LineKey, Vec<(usize, &SummaryRow)>> = BTreeMap::new();
        for row in rows {
            let Some(job) = plan.job(row.job_id) else { continue };
            let (Some(wi), Some(bi)) =
                (index(&plan.grid.omegas, job.omega), index(&plan.grid.backlashes, job.backlash))
            else {
                continue;
            };
            let (on, other) = match axis {
                Axis::Omega => (wi, bi),
                Axis::Backlash => (bi, wi),
            };
            let params: Vec<u64> = job.columns[skip..skip + plan.grid.axes.len()]
                .iter()
                .map(|v| v.to_bits())
                .collect();
            lines.entry((job.direction as u8, other, params)).or_default().push((on, row));
        }
        for (_, mut line) in lines {
            line.sort_by_key(|e| e.0);
            for w in line.windows(2) {
                let ((i, from), (j, to)) = (w[0], w[1]);
                if j != i + 1 {
                    continue;
                }
                let from_end = finals.get(&from.job_id).copied();
                pairs.push(Pair {
                    axis,
                    from: from.clone(),
                    to: to.clone(),
                    start: if warm { from_end } else { None },
                    from_end,
                    to_end: finals.get(&to.job_id).copied(),
                    line: line_id,
                });
            }
            line_id += 1;
        }
    }
    pairs
}

/// What the pass did, for the manifest and the log.
#[derive(Debug, Default)]
pub struct PassOutcome {
    /// Changes found between neighbours (rows of the pass).
    pub changes: u64,
    /// Parts in all, those written (by this run or before) and those written by this run.
    pub parts: u64,
    pub parts_written: u64,
    pub parts_this_run: u64,
    /// The trials the budget allows the changes given one, and the budget.
    pub trials_allowed: u64,
    pub budget: u64,
    /// Every part is written.
    pub complete: bool,
}

/// The name of part `k` of the pass.
fn part_name(k: usize) -> String {
    format!("{PASS_PREFIX}{k:06}.parquet")
}

/// Runs the pass over the complete dataset in `dir` on `threads` workers, writing the parts
/// not yet written; `stop` ends it between parts (what is not written is run on `--resume`).
/// `tag` names this writer's temp files (removed by a resume of the same writer).
pub fn run_pass(
    plan: &Plan,
    dir: &Path,
    threads: usize,
    tag: &str,
    stats: &LocateStats,
    stop: &(dyn Fn() -> bool + Sync),
) -> anyhow::Result<PassOutcome> {
    let mut out = PassOutcome { complete: true, ..Default::default() };
    if !has_pass(plan) {
        return Ok(out);
    }
    let rows = dataset::read_summary(dir).context("reading the summary for the pass")?;
    let finals = dataset::final_states::read_final_states(dir)
        .context("reading the final states for the pass")?;
    let pairs = pass_pairs(plan, &rows, &finals);
    drop(rows);
    out.budget = pass_budget(plan.job_count());
    let (planned, allowed) = plan_locations(plan, pairs, out.budget, true);
    out.trials_allowed = allowed;
    out.changes = planned.len() as u64;
    let mut parts: Vec<Vec<Planned>> = Vec::new();
    for p in planned {
        match parts.last_mut() {
            Some(last) if last.len() < PASS_PART_CHANGES => last.push(p),
            _ => parts.push(vec![p]),
        }
    }
    out.parts = parts.len() as u64;
    let bif_dir = dir.join(BIFURCATIONS_DIR);
    // A part written before is kept when it reads back; a damaged one is run again.
    let todo: Vec<(usize, Vec<Planned>)> = parts
        .into_iter()
        .enumerate()
        .filter(|(k, _)| {
            let path = bif_dir.join(part_name(*k));
            if !path.exists() {
                return true;
            }
            let intact = dataset::side::read_part(&path, |_| Ok(())).is_ok();
            if !intact {
                eprintln!("facegear: pass part {} is damaged: located again", path.display());
                let _ = std::fs::remove_file(&path);
            }
            !intact
        })
        .collect();
    out.parts_written = out.parts - todo.len() as u64;
    if todo.is_empty() {
        return Ok(out);
    }
    let cfg: ResponseConfig = crate::job::response_config(&plan.analysis, false);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("facegear-locate-{i}"))
        .build()
        .context("starting the worker pool")?;
    let stopped = AtomicBool::new(false);
    let results: Vec<anyhow::Result<bool>> = pool.install(|| {
        todo.into_par_iter()
            .with_max_len(1)
            .map(|(k, part)| {
                if stop() {
                    stopped.store(true, Ordering::Relaxed);
                    return Ok(false);
                }
                let rows = locate_planned(plan, part, &cfg, stats);
                table::write_part(dir, &part_name(k), tag, &rows)
                    .with_context(|| format!("writing pass part {k}"))?;
                Ok(true)
            })
            .collect()
    });
    for r in results {
        if r? {
            out.parts_this_run += 1;
            out.parts_written += 1;
        }
    }
    out.complete = !stopped.load(Ordering::Relaxed);
    Ok(out)
}

/// The manifest's `bifurcations.pass` entry: `state` `complete`, `off` (no pairs, or locate
/// off) or `pending` (a shard: run on the merged dataset), with the pass's numbers.
pub fn manifest_entry(
    plan: &Plan,
    outcome: Option<&PassOutcome>,
    resume: &str,
) -> serde_json::Value {
    if !has_pass(plan) {
        return json!({ "state": "off" });
    }
    match outcome {
        Some(o) if o.complete => json!({
            "state": "complete",
            "changes": o.changes,
            "parts": o.parts,
            "parts_this_run": o.parts_this_run,
            "budget": o.budget,
            "trials_allowed": o.trials_allowed,
        }),
        _ => json!({
            "state": "pending",
            "how": format!(
                "the changes between neighbouring chains (along backlash) and between independent jobs are located once the whole grid is in one dataset: after `facegear merge`, run {resume}"
            ),
        }),
    }
}
