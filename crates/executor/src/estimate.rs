//! `sweep --dry-run`'s time estimate: a small deterministic sample of the grid's jobs run as the
//! sweep runs them (warm-ups, warm starts, settling extensions, the exponent, the extra starts),
//! timed on the threads the sweep would use, and extrapolated per job and per warm-up run.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

use facegear_planner::{Plan, WorkUnit};
use rayon::prelude::*;

use crate::chain::warm_up;
use crate::job::{response_config, Workspace};
use crate::unit::run_job;

/// Units sampled, spread evenly over the shard's units (the first and the last among them).
const SAMPLE_UNITS: usize = 8;
/// Jobs run per sampled unit: a chain segment's first ones (warm-started from its warm-ups, one
/// from the next), or an independent unit's spread over it.
const SAMPLE_JOBS: usize = 3;

/// What the calibration measured.
#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct Calibration {
    /// Jobs run, and those that ended `ok` or `diverged` (not `failed`).
    pub jobs: u64,
    pub completed: u64,
    /// Seconds the jobs took (summed over the threads), and the periods they integrated.
    pub job_secs: f64,
    pub job_periods: u64,
    /// Warm-up runs made, their seconds and periods.
    pub warmups: u64,
    pub warmup_secs: f64,
    pub warmup_periods: u64,
    /// Wall time of the calibration.
    pub wall_secs: f64,
}

impl Calibration {
    fn add(&mut self, o: &Calibration) {
        self.jobs += o.jobs;
        self.completed += o.completed;
        self.job_secs += o.job_secs;
        self.job_periods += o.job_periods;
        self.warmups += o.warmups;
        self.warmup_secs += o.warmup_secs;
        self.warmup_periods += o.warmup_periods;
    }

    /// Seconds of work for `jobs` jobs and `warmups` warm-up runs (None without a completed job).
    pub fn work_secs(&self, jobs: u64, warmups: u64) -> Option<f64> {
        if self.completed == 0 {
            return None;
        }
        let per_job = self.job_secs / self.jobs as f64;
        // Without a sampled warm-up, one costs about a job without its exponent: a job.
        let per_warmup =
            if self.warmups > 0 { self.warmup_secs / self.warmups as f64 } else { per_job };
        Some(per_job * jobs as f64 + per_warmup * warmups as f64)
    }

    /// Periods integrated for `jobs` jobs and `warmups` warm-up runs at the sampled means.
    pub fn periods(&self, jobs: u64, warmups: u64) -> u64 {
        let mean = |p: u64, n: u64| if n == 0 { 0.0 } else { p as f64 / n as f64 };
        let per_job = mean(self.job_periods, self.jobs);
        let per_warmup =
            if self.warmups > 0 { mean(self.warmup_periods, self.warmups) } else { per_job };
        (per_job * jobs as f64 + per_warmup * warmups as f64).round() as u64
    }

    /// Seconds per integrated period (jobs and warm-ups together).
    pub fn secs_per_period(&self) -> Option<f64> {
        let p = self.job_periods + self.warmup_periods;
        (p > 0).then(|| (self.job_secs + self.warmup_secs) / p as f64)
    }
}

/// The sampled unit ids: up to [`SAMPLE_UNITS`] spread evenly over `units` (in order).
pub(crate) fn sample_units(units: &[u64]) -> Vec<u64> {
    let n = units.len();
    let k = n.min(SAMPLE_UNITS);
    let mut ids: Vec<u64> =
        (0..k).map(|i| if k == 1 { units[0] } else { units[i * (n - 1) / (k - 1)] }).collect();
    ids.dedup();
    ids
}

/// The sampled jobs of `unit`: a chain's first [`SAMPLE_JOBS`], or that many spread over an
/// independent unit.
fn sample_jobs(unit: &WorkUnit) -> Vec<u64> {
    let n = unit.jobs.len();
    let k = n.min(SAMPLE_JOBS);
    if unit.warm_start || k <= 1 {
        return unit.jobs[..k].to_vec();
    }
    (0..k).map(|i| unit.jobs[i * (n - 1) / (k - 1)]).collect()
}

/// Runs the sample of `units` on `threads` threads, as the sweep would run those jobs.
pub(crate) fn calibrate(plan: &Plan, units: &[u64], threads: usize) -> anyhow::Result<Calibration> {
    let sample = sample_units(units);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.min(sample.len()).max(1))
        .thread_name(|i| format!("facegear-calibration-{i}"))
        .build()?;
    let started = Instant::now();
    let parts: Vec<Calibration> = pool.install(|| {
        sample
            .par_iter()
            .map_init(
                || Workspace::new(&plan.solver),
                |ws, &id| plan.unit(id).map(|u| calibrate_unit(plan, &u, ws)).unwrap_or_default(),
            )
            .collect()
    });
    let mut total = Calibration::default();
    for p in &parts {
        total.add(p);
    }
    total.wall_secs = started.elapsed().as_secs_f64();
    Ok(total)
}

/// One sampled unit: its warm-ups (a chain segment after the first), then its sampled jobs.
fn calibrate_unit(plan: &Plan, unit: &WorkUnit, ws: &mut Workspace) -> Calibration {
    let cfg = response_config(&plan.analysis, false);
    let mut c = Calibration::default();
    let record = u64::from(plan.analysis.record_periods);
    let nominal = u64::from(plan.analysis.transient_periods) + record;
    let mut start = None;
    if unit.warm_start && !unit.warmup_jobs.is_empty() {
        let t = Instant::now();
        (start, _) = warm_up(plan, unit, ws, &cfg);
        c.warmup_secs = t.elapsed().as_secs_f64();
        c.warmups = unit.warmup_jobs.len() as u64;
        // Warm-ups report no transient used: counted at their nominal length.
        c.warmup_periods = c.warmups * nominal;
    }
    for job in sample_jobs(unit).iter().filter_map(|&id| plan.job(id)) {
        let t = Instant::now();
        let run = catch_unwind(AssertUnwindSafe(|| {
            run_job(plan, unit, &job, start.as_ref(), &[], ws, &cfg)
        }));
        c.job_secs += t.elapsed().as_secs_f64();
        c.jobs += 1;
        let Ok(run) = run else {
            start = None;
            continue;
        };
        if run.row.status != "failed" {
            c.completed += 1;
            c.job_periods += u64::from(run.row.transient_used) + record;
        }
        // The extra starts: the captured ones' periods, the others in full.
        let s = run.starts;
        c.job_periods += s.capture_periods + s.starts.saturating_sub(s.captured) * nominal;
        start = if unit.warm_start { run.next } else { None };
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sample_spreads_over_the_units_first_and_last_included() {
        let units: Vec<u64> = (10..110).collect();
        let s = sample_units(&units);
        assert_eq!(s.len(), SAMPLE_UNITS);
        assert_eq!(s.first(), Some(&10));
        assert_eq!(s.last(), Some(&109));
        assert!(s.windows(2).all(|w| w[0] < w[1]), "{s:?}");
        assert_eq!(sample_units(&[7]), vec![7]);
        assert_eq!(sample_units(&[3, 4]), vec![3, 4]);
    }

    #[test]
    fn work_is_extrapolated_per_job_and_per_warmup() {
        let c = Calibration {
            jobs: 4,
            completed: 4,
            job_secs: 2.0,
            job_periods: 4000,
            warmups: 2,
            warmup_secs: 0.2,
            warmup_periods: 400,
            wall_secs: 1.0,
        };
        let w = c.work_secs(100, 10).unwrap();
        assert!((w - (0.5 * 100.0 + 0.1 * 10.0)).abs() < 1e-12, "{w}");
        assert_eq!(c.periods(100, 10), 100 * 1000 + 10 * 200);
        assert!(Calibration::default().work_secs(1, 1).is_none());
    }
}
