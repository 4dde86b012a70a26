//! Several starts per job (`[analysis] initial_states = N`, docs/guide/attractors.md):
//! the starts of a job, its attractors as rows, and what they cost.
//!
//! Start 0 is the job's usual start (the static equilibrium, or the chain's warm start): its
//! response is the summary row and attractor 0, exactly as with one start. In a chain, the next
//! starts are the final states of the previous job's other attractors ([`next_neighbours`]);
//! then, for a warm-started job, the static equilibrium (the cold start the chain did not
//! take). The others are seeded states in [`FaceGear::start_box`], drawn from `[analysis] seed`,
//! the job id and the start's index alone ([`seeded_start`]), so that threads, shards and
//! resumes draw the same.

use std::path::Path;

use facegear_core::attractors::{seeded_start, Catalog, Fate, Kind};
use facegear_core::model::{FaceGear, State, STATE_NAMES};
use facegear_core::response::{Response, ResponseConfig};
use facegear_core::Params;
use facegear_planner::{Job, Plan};

use crate::dataset::attractors::{read_attractors, AttractorRow};
use crate::dataset::{DatasetError, PointsBatch};
use crate::handover::handover;
use crate::job::{job_class, push_section_points, Workspace};

/// The starts of a job besides its usual one: `initial_states − 1` states. First the final
/// states of the chain neighbour's other attractors (`neighbours`: the attractors 1… of the job
/// before it in its work unit, [`next_neighbours`]), then, for a warm-started job, the static
/// equilibrium, then seeded states; as many as fit.
pub fn extra_starts(
    plan: &Plan,
    job: &Job,
    params: &Params,
    warm: bool,
    neighbours: &[State],
) -> Vec<State> {
    let n = plan.analysis.initial_states.saturating_sub(1) as usize;
    let Ok(sys) = FaceGear::new(params, job.omega) else { return Vec::new() };
    let (centre, half) = sys.start_box(params.b);
    let mut starts: Vec<State> = neighbours.iter().take(n).copied().collect();
    if warm && starts.len() < n {
        starts.push(centre);
    }
    let mut k = 1;
    while starts.len() < n {
        starts.push(seeded_start(&centre, &half, plan.analysis.seed, job.job_id, k));
        k += 1;
    }
    starts
}

/// What a chain hands to its next job besides the warm start: the final states of attractors
/// 1… (those that did not diverge or fail), rounded as the warm start is ([`handover`]).
pub fn next_neighbours(cat: &Catalog<12>) -> Vec<State> {
    cat.attractors()
        .iter()
        .skip(1)
        .filter(|a| matches!(a.kind, Kind::Periodic(_) | Kind::Set))
        .map(|a| handover(&a.response.final_state))
        .collect()
}

/// What the extra starts of committed jobs cost and found, for the log and the manifest.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct StartStats {
    /// Extra starts run (beyond each job's usual one).
    pub starts: u64,
    /// Of those, the ones captured early by a known attractor.
    pub captured: u64,
    /// Plain periods the captured starts ran.
    pub capture_periods: u64,
    /// Jobs with more than one distinct attractor.
    pub coexisting_jobs: u64,
}

impl std::ops::AddAssign for StartStats {
    fn add_assign(&mut self, o: StartStats) {
        self.starts += o.starts;
        self.captured += o.captured;
        self.capture_periods += o.capture_periods;
        self.coexisting_jobs += o.coexisting_jobs;
    }
}

impl StartStats {
    fn of(fates: &[Fate], attractors: usize) -> StartStats {
        let captured: Vec<u32> = fates.iter().filter_map(|f| f.captured_after).collect();
        StartStats {
            starts: fates.len() as u64,
            captured: captured.len() as u64,
            capture_periods: captured.iter().map(|&p| u64::from(p)).sum(),
            coexisting_jobs: u64::from(attractors > 1),
        }
    }

    /// The manifest's `attractors` entry: the starts of this run's jobs, and the jobs of the
    /// dataset in `dir` with coexisting attractors ([`coexisting_jobs`]).
    pub fn manifest_entry(
        &self,
        plan: &Plan,
        dir: &Path,
    ) -> Result<serde_json::Value, DatasetError> {
        Ok(serde_json::json!({
            "initial_states": plan.analysis.initial_states,
            "seed": plan.analysis.seed,
            "extra_starts": self.starts,
            "captured_early": self.captured,
            "capture_periods": self.capture_periods,
            "jobs_with_coexisting_attractors": coexisting_jobs(dir)?,
        }))
    }
}

/// The jobs of the dataset in `dir` with more than one attractor (read from its committed
/// attractor parts, so a merged or resumed dataset counts all its jobs).
pub fn coexisting_jobs(dir: &Path) -> Result<u64, DatasetError> {
    let rows = read_attractors(dir)?;
    let jobs: std::collections::BTreeSet<u64> =
        rows.iter().filter(|r| r.attractor > 0).map(|r| r.job_id).collect();
    Ok(jobs.len() as u64)
}

/// The attractors of one job whose usual start gave `usual`: one row per distinct attractor
/// (attractor 0 first), the section points of attractors 1… appended to `points` tagged
/// with their index (the caller tags attractor 0's), and what the job hands its chain
/// neighbour ([`next_neighbours`]). `Err` when the model cannot be built (the usual run could,
/// so only on a bug).
#[allow(clippy::too_many_arguments)] // the job's context, as run_job has it
pub fn job_attractors(
    plan: &Plan,
    job: &Job,
    params: &Params,
    warm: bool,
    neighbours: &[State],
    usual: &Response<12>,
    ws: &mut Workspace,
    cfg: &ResponseConfig,
    points: &mut PointsBatch,
) -> Result<JobAttractors, facegear_core::model::ModelError> {
    let extra = extra_starts(plan, job, params, warm, neighbours);
    let (cat, fates) = ws.attractors(params, job.omega, usual, &extra, cfg)?;
    let stats = StartStats::of(&fates, cat.attractors().len());
    let rows = rows_of(plan, job, &cat, points);
    Ok(JobAttractors { rows, stats, neighbours: next_neighbours(&cat) })
}

/// What [`job_attractors`] found.
pub struct JobAttractors {
    /// One row per distinct attractor, attractor 0 first.
    pub rows: Vec<AttractorRow>,
    /// What the extra starts cost.
    pub stats: StartStats,
    /// What the job hands its chain neighbour ([`next_neighbours`]).
    pub neighbours: Vec<State>,
}

fn rows_of(
    plan: &Plan,
    job: &Job,
    cat: &Catalog<12>,
    points: &mut PointsBatch,
) -> Vec<AttractorRow> {
    let axes: Vec<(String, f64)> =
        plan.grid.column_names().iter().zip(job.columns).map(|(n, v)| (n.to_string(), v)).collect();
    let direction = job.direction.as_str();
    let mut rows = Vec::with_capacity(cat.attractors().len());
    for (i, a) in cat.attractors().iter().enumerate() {
        let r = &a.response;
        let (class, period, contact, _) = job_class(r);
        rows.push(AttractorRow {
            job_id: job.job_id,
            attractor: i as u32,
            omega: job.omega,
            backlash: job.backlash,
            direction: direction.to_string(),
            class,
            period,
            lle: r.lle,
            contact,
            basin_fraction: cat.basin_fraction(i),
            starts: a.starts,
            lam_min: r.lam_min,
            lam_max: r.lam_max,
            lam_rms: r.lam_rms,
            section: r
                .poincare
                .first()
                .map_or_else(|| vec![f64::NAN; STATE_NAMES.len()], |x| x.iter().copied().collect()),
        });
        if i > 0 {
            push_section_points(points, plan, job, &axes, r, Some(i as u32));
        }
    }
    rows
}
