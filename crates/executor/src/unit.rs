//! One unit of work (the jobs of one independent unit, or one segment of a chain) run on a
//! worker: each job's response from its start, its summary row, its section points, its
//! attractors, and what it hands to the next job of its chain.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

use facegear_core::model::State;
use facegear_core::response::ResponseConfig;
use facegear_planner::{Plan, WorkUnit};

use crate::dataset::attractors::AttractorRow;
use crate::dataset::{PointsBatch, SideRows, SummaryRow};
use crate::handover::{handover, JoinPoint};
use crate::job::{job_base, push_section_points, Workspace};
use crate::multistart::{job_attractors, StartStats};

/// The rows of one work unit, sent from a worker to the writer.
pub(crate) struct UnitResult {
    pub unit_id: u64,
    pub rows: Vec<SummaryRow>,
    pub points: PointsBatch,
    /// The bifurcations located between the unit's jobs (and its chain predecessor) and the
    /// attractors of its jobs.
    pub side: SideRows,
    /// What the extra starts of its jobs cost.
    pub starts: StartStats,
}

/// Runs the jobs of one independent unit, each from the static equilibrium, and builds their rows.
pub(crate) fn run_unit(
    plan: &Plan,
    unit: &WorkUnit,
    ws: &mut Workspace,
    cfg: &ResponseConfig,
) -> UnitResult {
    let runs: Vec<JobRun> = unit
        .jobs
        .iter()
        .filter_map(|&id| plan.job(id))
        .map(|job| run_job(plan, unit, &job, None, &[], ws, cfg))
        .collect();
    unit_result(plan, unit.unit_id, runs)
}

/// The rows of one unit from its job runs, in run order.
pub(crate) fn unit_result(plan: &Plan, unit_id: u64, runs: Vec<JobRun>) -> UnitResult {
    let n_points: usize = runs.iter().map(|r| r.points.len()).sum();
    let mut points = PointsBatch::with_capacity(plan.output.states.len(), n_points);
    points.axis_names = plan.grid.column_names().iter().map(|n| n.to_string()).collect();
    points.axes = vec![Vec::with_capacity(n_points); points.axis_names.len()];
    let mut rows = Vec::with_capacity(runs.len());
    let (mut side, mut starts) = (SideRows::default(), StartStats::default());
    for mut r in runs {
        points.append(&mut r.points);
        side.attractors.append(&mut r.attractors);
        side.final_states.extend(r.final_state.map(|x| (r.row.job_id, x)));
        starts += r.starts;
        rows.push(r.row);
    }
    UnitResult { unit_id, rows, points, side, starts }
}

/// One job run: its summary row and points, and what a chain needs from it.
pub(crate) struct JobRun {
    pub row: SummaryRow,
    pub points: PointsBatch,
    /// The state the next job of a chain starts from: the final state rounded by
    /// [`handover`] (`None`: the static equilibrium; always `None` in independent units and
    /// after a job that did not end `ok`).
    pub next: Option<State>,
    /// Where the job ended, when on a periodic orbit (what a join compares).
    pub end: Option<JoinPoint>,
    /// Its final state rounded by [`handover`], when it ended `ok` (in every unit, chained or
    /// not): the `final_states` side table.
    pub final_state: Option<State>,
    /// Its attractors (empty with one start per job) and what its extra starts cost.
    pub attractors: Vec<AttractorRow>,
    pub starts: StartStats,
    /// What the next job of a chain gets as further starts: the final states of attractors 1…
    /// ([`crate::multistart::next_neighbours`]; empty with one start per job, in independent
    /// units and after a job that did not end `ok`).
    pub neighbours: Vec<State>,
}

/// Runs one job of `unit` from `start` (the static equilibrium when `None`) and builds its rows;
/// `neighbours` are the further starts its chain neighbour hands it (multi-start sweeps).
#[allow(clippy::too_many_arguments)] // the chain's two hand-overs beside the job's context
pub(crate) fn run_job(
    plan: &Plan,
    unit: &WorkUnit,
    job: &facegear_planner::Job,
    start: Option<&State>,
    neighbours: &[State],
    ws: &mut Workspace,
    cfg: &ResponseConfig,
) -> JobRun {
    let job_id = job.job_id;
    let mut points =
        PointsBatch::with_capacity(plan.output.states.len(), cfg.record_periods as usize);
    let axis_names = plan.grid.column_names();
    let (mut next, mut end, mut final_state) = (None, None, None);
    let (mut attractors, mut starts) = (Vec::new(), StartStats::default());
    let mut handed = Vec::new();
    let multi = plan.analysis.initial_states > 1;
    let started = Instant::now();
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        fault_panic(job.omega);
        let p = ws.job_params(&job_base(plan, job), job.backlash)?;
        ws.run(&p, job.omega, start, cfg).map(|r| (r, p))
    }));
    let wall_ms = started.elapsed().as_secs_f64() * 1e3;
    let direction = job.direction.as_str();
    let mut row = SummaryRow {
        job_id,
        omega: job.omega,
        backlash: job.backlash,
        direction: direction.to_string(),
        class: "unclassified".into(),
        period: 0,
        contact: crate::job::CONTACT_UNCLASSIFIED.into(),
        wall_ms,
        status: "failed".into(),
        unit_id: unit.unit_id,
        axes: axis_names.iter().zip(job.columns).map(|(n, v)| (n.to_string(), v)).collect(),
        n_attractors: 1,
        ..SummaryRow::default()
    };
    match outcome {
        Ok(Ok((r, p))) => {
            let status = r.status.as_str();
            row.status = status.to_string();
            row.message = crate::job::job_message(&p, job.omega, &r);
            row.rhs_evals = r.stats.rhs_evals;
            row.steps = r.stats.steps;
            if status != "failed" {
                row.class = r.class.as_str().into_owned();
                row.period = r.period;
                row.lle = r.lle;
                row.lle_err = r.lle_err;
                row.settled = r.settled;
                row.transient_used = r.transient_used;
                if let Some((re, im)) = r.floquet.as_ref().and_then(|f| f.critical()) {
                    (row.mu_re, row.mu_im, row.mu_abs) = (Some(re), Some(im), Some(re.hypot(im)));
                }
                row.lam_min = r.lam_min;
                row.lam_max = r.lam_max;
                row.lam_rms = r.lam_rms;
                row.lam_mean = r.load.lam_mean;
                row.lam_std = r.load.lam_std;
                row.lam_pp = r.load.lam_pp;
                row.dlf = r.load.dlf;
                row.zero_one_k = r.evidence.zero_one_k;
                row.distinct_points = r.evidence.distinct_points as u32;
                row.spectral_lines = r.evidence.line_count as u32;
                row.broadband_fraction = r.evidence.broadband_fraction;
                if status == "ok" {
                    row.contact = r.contact.as_str().to_string();
                    row.separation_fraction = Some(r.contact_fractions.separation);
                    row.backside_fraction = Some(r.contact_fractions.back);
                } else {
                    row.class = "diverged".into();
                }
                push_section_points(&mut points, plan, job, &row.axes, &r, multi.then_some(0));
                if multi {
                    let found = catch_unwind(AssertUnwindSafe(|| {
                        let warm = start.is_some();
                        job_attractors(plan, job, &p, warm, neighbours, &r, ws, cfg, &mut points)
                    }));
                    match found {
                        Ok(Ok(found)) => {
                            row.n_attractors = found.rows.len() as u32;
                            (attractors, starts) = (found.rows, found.stats);
                            if unit.warm_start && status == "ok" {
                                handed = found.neighbours;
                            }
                        }
                        Ok(Err(e)) => row.message = Some(format!("extra starts: {e}")),
                        Err(_) => row.message = Some("extra starts: internal error (panic)".into()),
                    }
                }
                if status == "ok" {
                    final_state = Some(handover(&r.final_state));
                }
                if unit.warm_start && status == "ok" {
                    next = final_state;
                    end = JoinPoint::of(&r);
                }
            }
        }
        Ok(Err(model_error)) => row.message = Some(model_error.to_string()),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            row.message = Some(format!("internal error (panic): {what}"));
        }
    }
    JobRun { row, points, next, end, final_state, attractors, starts, neighbours: handed }
}

/// Test hook (RELIABILITY.md): with `FACEGEAR_FAULT_PANIC_OMEGA=<ω_h>` set, the job at that ω_h
/// panics, to prove that a panicking job becomes a `failed` row. Read once; unset, it costs a load.
fn fault_panic(omega: f64) {
    static AT: std::sync::OnceLock<Option<f64>> = std::sync::OnceLock::new();
    let at = AT.get_or_init(|| {
        std::env::var("FACEGEAR_FAULT_PANIC_OMEGA").ok().and_then(|v| v.trim().parse().ok())
    });
    if let Some(w) = *at {
        if (omega - w).abs() <= 1e-12 * w.abs() {
            panic!("FACEGEAR_FAULT_PANIC_OMEGA: injected panic at omega_h = {omega}");
        }
    }
}
