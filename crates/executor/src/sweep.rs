//! `facegear sweep`: a plan run on a rayon pool, its results streamed through a bounded channel
//! to one writer that commits Parquet parts atomically, with progress, resume and graceful
//! interruption.

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver};
use std::time::{Duration, Instant};

use anyhow::Context;
use facegear_core::model::State;
use facegear_core::response::{Response, ResponseConfig};
use facegear_planner::{default_plan, parse_shard, plan_from_file, Plan, WorkUnit};
use rayon::prelude::*;

use crate::chain::{handover, replay_units, Chains, JoinPoint};
use crate::cli::SweepArgs;
use crate::dataset::attractors::AttractorRow;
use crate::dataset::{self, Dataset, DatasetSpec, DirLock, PointsBatch, SideRows, SummaryRow};
use crate::failure::{bad, bad_input};
use crate::job::{response_config, Workspace};
use crate::manifest;
use crate::multistart::{job_attractors, StartStats};
use crate::signals::Interrupt;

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

/// Which part of the plan this process runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K, from 0.
    pub index: u32,
    /// N.
    pub count: u32,
}

/// When the writer commits what it holds: `--commit-units` units, or these, whichever first.
const COMMIT_POINT_ROWS: usize = 200_000;
const COMMIT_INTERVAL: Duration = Duration::from_secs(3);

/// Runs `facegear sweep`.
pub fn run(args: &SweepArgs) -> anyhow::Result<ExitCode> {
    // Everything that can be bad input is checked before the output directory is touched.
    let plan = match &args.sweep_file {
        Some(path) => plan_from_file(path)?,
        None => default_plan()?,
    };
    let threads = resolve_threads(args.threads)?;
    if args.commit_units == 0 {
        bad_input!("--commit-units must be at least 1, got 0");
    }
    let shard = resolve_shard(args.shard.as_deref())?;
    let units = plan.shard(shard.index, shard.count)?;
    if args.dry_run {
        return dry_run(&plan, shard, units.len() as u64, threads);
    }
    let base = args.out.clone().unwrap_or_else(|| plan.output.dir.clone());
    let dir = shard_dir(&base, shard);
    check_output_location(&dir)?;
    check_disk(&plan, shard, &dir)?;
    if !args.resume && dir.join(dataset::FINGERPRINT_FILE).exists() {
        bad_input!(
            "output directory {} already holds a dataset; pass --resume to continue it, or choose another --out",
            dir.display()
        );
    }
    if args.resume && dir.join(dataset::FINGERPRINT_FILE).exists() {
        let theirs = dataset::read_fingerprint(&dir).map_err(bad)?;
        if theirs != plan.fingerprint {
            bad_input!(
                "cannot resume into {}: it was made from a different plan (fingerprint {theirs}, this sweep file gives {})",
                dir.display(),
                plan.fingerprint
            );
        }
    }

    std::fs::create_dir_all(&dir)
        .map_err(|e| bad(format!("cannot create output directory {}: {e}", dir.display())))?;
    let lock = DirLock::acquire(&dir).map_err(bad)?;
    if let Some(pid) = lock.replaced_stale() {
        eprintln!("facegear: replaced a stale lock left by pid {pid} (no longer running)");
    }

    let started = manifest::now_rfc3339();
    let spec = DatasetSpec {
        fingerprint: plan.fingerprint.clone(),
        state_names: plan.output.state_names.iter().map(|s| s.to_string()).collect(),
        manifest: manifest::sweep_manifest(&plan, shard, threads, &started, None, None),
        part_prefix: format!("s{}of{}", shard.index, shard.count),
    };
    let (mut data, committed) = if dir.join(dataset::FINGERPRINT_FILE).exists() {
        let (d, c) = Dataset::resume(&dir, spec).context("resuming the dataset")?;
        let rec = d.recovery();
        let repaired =
            rec.removed_temp.len() + rec.removed_orphans.len() + rec.removed_damaged.len();
        if repaired > 0 {
            eprintln!(
                "facegear: resume cleaned {} temp file(s), {} orphan part(s), {} damaged part(s)",
                rec.removed_temp.len(),
                rec.removed_orphans.len(),
                rec.removed_damaged.len()
            );
        }
        (d, c)
    } else {
        (Dataset::create(&dir, spec).context("creating the dataset")?, Default::default())
    };

    // Unit ids only (8 bytes a unit): each unit is built by the worker that runs it.
    let unit_len = |id: &u64| plan.unit_len(*id).unwrap_or(0) as usize;
    let total_jobs: usize = units.iter().map(unit_len).sum();
    // A chain resumed in the middle first re-runs its committed segments (their rows are not
    // written again) for the state its next segment joins (crate::chain).
    let replay = replay_units(&plan, &units, &committed);
    let open: Vec<u64> = units.iter().copied().filter(|id| !committed.contains(id)).collect();
    let done_jobs: usize = total_jobs - open.iter().map(unit_len).sum::<usize>();
    let todo: Vec<u64> =
        units.into_iter().filter(|id| !committed.contains(id) || replay.contains(id)).collect();
    drop(committed);
    if args.resume && done_jobs > 0 {
        eprintln!(
            "facegear: resuming {}: {done_jobs} of {total_jobs} jobs already committed",
            dir.display()
        );
    }
    if !replay.is_empty() {
        eprintln!(
            "facegear: re-running {} committed chain segment(s) ({} jobs, rows not rewritten) for the state the chain continues from",
            replay.len(),
            replay.iter().map(unit_len).sum::<usize>()
        );
    }
    // The committed jobs' classes, so that the progress line's counts add up to its job count.
    let done_classes: BTreeMap<String, usize> = if done_jobs > 0 {
        dataset::summary_counts(&dir)
            .map(|c| c.class.into_iter().map(|(k, v)| (k, v as usize)).collect())
            .unwrap_or_default()
    } else {
        BTreeMap::new()
    };

    let interrupt = Interrupt::install()?;
    let resume = format!(
        "facegear sweep {} --out {} --resume{}",
        args.sweep_file.as_ref().map(|p| p.display().to_string()).unwrap_or_default(),
        base.display(),
        if shard.count > 1 {
            format!(" --shard {}/{}", shard.index, shard.count)
        } else {
            String::new()
        }
    );
    let run = RunSpec {
        plan: &plan,
        threads,
        commit_units: args.commit_units,
        interrupt: &interrupt,
        total_jobs,
        done_jobs,
        done_classes,
        replay: &replay,
    };
    let outcome = execute(&run, &todo, &mut data).map_err(|e| {
        let full = format!("{e:#}").contains("No space left on device")
            || e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>().and_then(|io| io.raw_os_error())
                    == Some(libc::ENOSPC)
            });
        let what = if full { "disk full (no space left on device)" } else { "the sweep stopped" };
        e.context(format!(
            "{what}; every committed part is kept. Fix the cause, then resume with: {resume}"
        ))
    })?;

    if interrupt.requested() {
        eprintln!(
            "facegear: interrupted; {} jobs committed. Resume with: {resume}",
            outcome.committed_jobs + done_jobs
        );
        return Ok(ExitCode::from(interrupt.exit_code()));
    }

    let counts = dataset::summary_counts(&dir).context("reading back the summary")?;
    let finished = manifest::now_rfc3339();
    let mut finished_manifest =
        manifest::sweep_manifest(&plan, shard, threads, &started, Some(&finished), Some(&counts));
    finished_manifest["bifurcations"] =
        crate::bifurcations::manifest_entry(&dir, &outcome.locate, &plan);
    if plan.analysis.initial_states > 1 {
        finished_manifest["attractors"] = outcome.starts.manifest_entry(&plan);
        let tracks = dataset::tracks::write_tracks(&dir, "tracks")
            .context("writing the attractor tracks")?;
        finished_manifest["attractors"]["tracks"] = serde_json::json!(tracks);
        let st = &outcome.starts;
        eprintln!(
            "facegear: {} extra start(s), {} captured early ({:.0} periods each on average); {} job(s) with coexisting attractors",
            st.starts,
            st.captured,
            st.capture_periods as f64 / st.captured.max(1) as f64,
            st.coexisting_jobs
        );
    }
    data.finish(finished_manifest)?;
    eprintln!(
        "facegear: {} jobs in {} ({})",
        counts.rows,
        dir.display(),
        manifest::counts_line(&counts)
    );
    drop(lock);
    if args.plot {
        let written = crate::plot_cmd::plot_dir(&dir)?;
        for p in written {
            eprintln!("facegear: wrote {}", p.display());
        }
        eprintln!("facegear: wrote {}", crate::report::write_report(&dir)?.display());
    } else {
        // Figures drawn from this dataset while it was partial are stale now: redraw them.
        for p in crate::plot_cmd::replot_stale(&dir)? {
            eprintln!("facegear: wrote {}", p.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `--threads`, else `SLURM_CPUS_PER_TASK`, else all cores.
pub(crate) fn resolve_threads(flag: Option<usize>) -> anyhow::Result<usize> {
    if let Some(n) = flag {
        if n == 0 {
            bad_input!("--threads must be at least 1, got 0");
        }
        return Ok(n);
    }
    if let Ok(v) = std::env::var("SLURM_CPUS_PER_TASK") {
        return match v.trim().parse::<usize>() {
            Ok(n) if n > 0 => Ok(n),
            _ => bad_input!("SLURM_CPUS_PER_TASK must be a positive integer, got {v:?}"),
        };
    }
    Ok(std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
}

/// `--shard K/N`, else a Slurm array task (`SLURM_ARRAY_TASK_ID` normalised with
/// `SLURM_ARRAY_TASK_MIN`/`STEP`, of `SLURM_ARRAY_TASK_COUNT`), else a Kubernetes Indexed Job
/// (`JOB_COMPLETION_INDEX` of `FACEGEAR_SHARD_COUNT`), else the whole plan.
pub fn resolve_shard(flag: Option<&str>) -> anyhow::Result<Shard> {
    if let Some(s) = flag {
        let (index, count) = parse_shard(s)?;
        return Ok(Shard { index, count });
    }
    let var = |name: &str| std::env::var(name).ok().filter(|v| !v.trim().is_empty());
    let num = |name: &str, v: String| -> anyhow::Result<u32> {
        match v.trim().parse::<u32>() {
            Ok(n) => Ok(n),
            Err(_) => bad_input!("{name} must be a non-negative integer, got {v:?}"),
        }
    };
    if let (Some(id), Some(count)) = (var("SLURM_ARRAY_TASK_ID"), var("SLURM_ARRAY_TASK_COUNT")) {
        let id = num("SLURM_ARRAY_TASK_ID", id)?;
        let count = num("SLURM_ARRAY_TASK_COUNT", count)?;
        let min = var("SLURM_ARRAY_TASK_MIN")
            .map(|v| num("SLURM_ARRAY_TASK_MIN", v))
            .transpose()?
            .unwrap_or(0);
        let step = var("SLURM_ARRAY_TASK_STEP")
            .map(|v| num("SLURM_ARRAY_TASK_STEP", v))
            .transpose()?
            .unwrap_or(1)
            .max(1);
        if id < min || (id - min) % step != 0 {
            bad_input!("SLURM_ARRAY_TASK_ID {id} is not in the array {min}..(step {step})");
        }
        let index = (id - min) / step;
        if index >= count {
            bad_input!("SLURM_ARRAY_TASK_ID {id} gives shard {index}, but SLURM_ARRAY_TASK_COUNT is {count}");
        }
        return Ok(Shard { index, count });
    }
    if let Some(idx) = var("JOB_COMPLETION_INDEX") {
        let index = num("JOB_COMPLETION_INDEX", idx)?;
        let Some(count) = var("FACEGEAR_SHARD_COUNT") else {
            bad_input!("JOB_COMPLETION_INDEX is set but FACEGEAR_SHARD_COUNT (the Job's completions) is not");
        };
        let count = num("FACEGEAR_SHARD_COUNT", count)?;
        if count == 0 || index >= count {
            bad_input!("JOB_COMPLETION_INDEX {index} is not below FACEGEAR_SHARD_COUNT {count}");
        }
        return Ok(Shard { index, count });
    }
    Ok(Shard { index: 0, count: 1 })
}

/// One shard of N > 1 writes its own dataset below the sweep's directory, so shards sharing a
/// filesystem never collide; `facegear merge` joins them.
pub fn shard_dir(base: &Path, shard: Shard) -> PathBuf {
    if shard.count > 1 {
        base.join(format!("shard-{}-of-{}", shard.index, shard.count))
    } else {
        base.to_path_buf()
    }
}

/// `dir` itself if it exists, else its nearest existing ancestor (`.` for a relative path none
/// of whose ancestors exist): where the output directory will be created.
fn nearest_existing_ancestor(dir: &Path) -> PathBuf {
    let mut probe = dir.to_path_buf();
    while !probe.exists() && probe.pop() {}
    if probe.as_os_str().is_empty() {
        probe = PathBuf::from(".");
    }
    probe
}

/// The nearest existing ancestor of `dir` must be a writable directory.
pub(crate) fn check_output_location(dir: &Path) -> anyhow::Result<()> {
    let probe = nearest_existing_ancestor(dir);
    if !probe.is_dir() {
        bad_input!("output directory {}: {} is not a directory", dir.display(), probe.display());
    }
    let c = std::ffi::CString::new(probe.as_os_str().as_encoded_bytes()).map_err(bad)?;
    // SAFETY: `c` is a valid NUL-terminated path for the duration of the call.
    if unsafe { libc::access(c.as_ptr(), libc::W_OK) } != 0 {
        bad_input!("output directory {}: {} is not writable", dir.display(), probe.display());
    }
    Ok(())
}

/// Refuses a plan whose estimated output would not fit the free disk (before any work).
fn check_disk(plan: &Plan, shard: Shard, dir: &Path) -> anyhow::Result<()> {
    let need = plan.estimate().output_bytes_estimate / shard.count as u64;
    let probe = nearest_existing_ancestor(dir);
    if let Some(free) = free_bytes(&probe) {
        if need > free {
            bad_input!(
                "grid too large for the disk: the output needs about {} but {} has {} free",
                human_bytes(need),
                probe.display(),
                human_bytes(free)
            );
        }
    }
    Ok(())
}

fn free_bytes(path: &Path) -> Option<u64> {
    let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).ok()?;
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: valid path pointer and an out-parameter of the right type.
    if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
        return None;
    }
    Some(st.f_bavail as u64 * st.f_frsize as u64)
}

/// `12.3 MB`-style sizes for messages.
pub fn human_bytes(n: u64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB"];
    let mut v = n as f64;
    let mut i = 0;
    while v >= 1000.0 && i + 1 < units.len() {
        v /= 1000.0;
        i += 1;
    }
    if i == 0 {
        format!("{n} B")
    } else {
        format!("{v:.1} {}", units[i])
    }
}

struct Outcome {
    committed_jobs: usize,
    /// What locating the bifurcations cost in this run.
    locate: crate::bifurcations::LocateStats,
    /// What the extra starts of this run's jobs cost and found.
    starts: StartStats,
}

/// Runs `todo` on `threads` workers; this thread is the writer.
/// What one run of a shard works with.
struct RunSpec<'a> {
    plan: &'a Plan,
    threads: usize,
    /// Units per committed part (`--commit-units`).
    commit_units: usize,
    interrupt: &'a Interrupt,
    /// Jobs of the shard, and those already committed before this run.
    total_jobs: usize,
    done_jobs: usize,
    /// Classes of the jobs committed before this run.
    done_classes: BTreeMap<String, usize>,
    /// Committed chain units run again for the state their successors join (rows not sent).
    replay: &'a std::collections::BTreeSet<u64>,
}

fn execute(run: &RunSpec<'_>, todo: &[u64], data: &mut Dataset) -> anyhow::Result<Outcome> {
    let (plan, threads, interrupt) = (run.plan, run.threads, run.interrupt);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("facegear-worker-{i}"))
        .build()
        .context("starting the worker pool")?;
    let (tx, rx) = sync_channel::<UnitResult>(2 * threads);
    let cfg = response_config(&plan.analysis, false);
    let writer_failed = AtomicBool::new(false);
    let in_flight = AtomicUsize::new(0);
    let mut chains = Chains::new(plan, todo, run.replay);
    let outcome = std::thread::scope(|scope| {
        let writer_failed = &writer_failed;
        let in_flight = &in_flight;
        let chains = &chains;
        let stop = move || interrupt.requested() || writer_failed.load(Ordering::Relaxed);
        scope.spawn(move || {
            pool.install(|| {
                todo.par_iter().with_max_len(1).for_each_init(
                    || (tx.clone(), Workspace::new(&plan.solver)),
                    |(tx, ws), &unit_id| {
                        if stop() {
                            return;
                        }
                        let Some(unit) = plan.unit(unit_id) else { return };
                        in_flight.fetch_add(1, Ordering::Relaxed);
                        match plan.segment(unit_id) {
                            Some(seg) => chains.run(&unit, seg, ws, &cfg, tx, &stop),
                            None => {
                                let _ = tx.send(run_unit(plan, &unit, ws, &cfg));
                            }
                        }
                    },
                );
            });
            drop(tx);
        });
        let r = write_loop(run, rx, data);
        if r.is_err() {
            writer_failed.store(true, Ordering::Relaxed);
        }
        r
    });
    let l = &chains.locate;
    let located = l.located.load(Ordering::Relaxed);
    if located > 0 {
        eprintln!(
            "facegear: located {located} bifurcation(s) with {} trial job(s), {:.1} s of work",
            l.trials.load(Ordering::Relaxed),
            l.nanos.load(Ordering::Relaxed) as f64 * 1e-9
        );
    }
    let s = &chains.stats;
    let segments = s.segments.load(Ordering::Relaxed);
    if segments > 0 {
        eprintln!(
            "facegear: chain joins: {} of {segments} segment(s) joined the chain after their warm-up; {} job(s) re-run from the chain's state; {} join check(s) missed by less than 1e-9 of the extent",
            s.joined.load(Ordering::Relaxed),
            s.rerun_jobs.load(Ordering::Relaxed),
            s.near_misses.load(Ordering::Relaxed)
        );
    }
    outcome.map(|o| Outcome { locate: std::mem::take(&mut chains.locate), ..o })
}

/// Receives unit results, commits them in batches, shows progress.
fn write_loop(
    run: &RunSpec<'_>,
    rx: Receiver<UnitResult>,
    data: &mut Dataset,
) -> anyhow::Result<Outcome> {
    let (plan, commit_units) = (run.plan, run.commit_units);
    let mut progress = Progress::new(run.total_jobs, run.done_jobs, &run.done_classes);
    let mut pending_units: Vec<u64> = Vec::new();
    let mut pending_rows: Vec<SummaryRow> = Vec::new();
    let mut pending_points = PointsBatch::new(plan.output.states.len());
    let mut pending_side = SideRows::default();
    let mut starts = StartStats::default();
    let mut last_commit = Instant::now();
    let mut committed_jobs = 0usize;
    let mut error: Option<anyhow::Error> = None;
    loop {
        let msg = rx.recv_timeout(Duration::from_millis(500));
        match msg {
            Ok(mut unit) => {
                if error.is_none() {
                    for r in &unit.rows {
                        progress.count(&r.class, &r.status);
                    }
                    pending_units.push(unit.unit_id);
                    pending_rows.append(&mut unit.rows);
                    pending_points.append(&mut unit.points);
                    pending_side.append(&mut unit.side);
                    starts += unit.starts;
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
        progress.tick();
        let due = pending_units.len() >= commit_units
            || pending_points.len() >= COMMIT_POINT_ROWS
            || (!pending_units.is_empty() && last_commit.elapsed() >= COMMIT_INTERVAL);
        if due && error.is_none() {
            match data.commit_with_side(
                &pending_units,
                &pending_rows,
                &pending_points,
                &pending_side,
            ) {
                Ok(()) => {
                    committed_jobs += pending_rows.len();
                    pending_units.clear();
                    pending_rows.clear();
                    pending_points.clear();
                    pending_side.clear();
                    last_commit = Instant::now();
                }
                Err(e) => error = Some(anyhow::Error::new(e).context("committing results")),
            }
        }
    }
    if error.is_none() && !pending_units.is_empty() {
        match data.commit_with_side(&pending_units, &pending_rows, &pending_points, &pending_side) {
            Ok(()) => committed_jobs += pending_rows.len(),
            Err(e) => error = Some(anyhow::Error::new(e).context("committing results")),
        }
    }
    progress.finish();
    match error {
        Some(e) => Err(e),
        None => Ok(Outcome { committed_jobs, locate: Default::default(), starts }),
    }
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
        rows.push(r.row);
        side.attractors.append(&mut r.attractors);
        starts += r.starts;
    }
    UnitResult { unit_id, rows, points, side, starts }
}

/// The warm-up runs of a chain unit, in run order, the first from the static equilibrium (no
/// exponent): the state the unit's first job starts from, and where the last run ended when on
/// a periodic orbit (what the join with the segment before compares).
pub(crate) fn warm_up(
    plan: &Plan,
    unit: &WorkUnit,
    ws: &mut Workspace,
    cfg: &ResponseConfig,
) -> (Option<State>, Option<JoinPoint>) {
    let warm_cfg = ResponseConfig { lyapunov: false, ..*cfg };
    let (mut state, mut end) = (None, None);
    for warm in unit.warmup_jobs.iter().filter_map(|&id| plan.job(id)) {
        let r = catch_unwind(AssertUnwindSafe(|| {
            let p = ws.job_params(&job_base(plan, &warm), warm.backlash)?;
            ws.run(&p, warm.omega, state.as_ref(), &warm_cfg)
        }));
        (state, end) = match r {
            Ok(Ok(resp)) if resp.status.as_str() == "ok" => {
                (Some(handover(&resp.final_state)), JoinPoint::of(&resp))
            }
            _ => (None, None),
        };
    }
    (state, end)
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
    let (mut next, mut end) = (None, None);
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
                if unit.warm_start && status == "ok" {
                    next = Some(handover(&r.final_state));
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
    JobRun { row, points, next, end, attractors, starts, neighbours: handed }
}

/// Appends the section points of response `r` of `job` to `points` (the plan's output states,
/// the job's axis columns `axes`, and `attractor` in multi-start datasets): the one place a
/// points row is built.
pub(crate) fn push_section_points(
    points: &mut PointsBatch,
    plan: &Plan,
    job: &facegear_planner::Job,
    axes: &[(String, f64)],
    r: &Response<12>,
    attractor: Option<u32>,
) {
    let mut values = vec![0.0; plan.output.states.len()];
    let direction = job.direction.as_str();
    for (k, x) in r.poincare.iter().enumerate() {
        for (v, &i) in values.iter_mut().zip(&plan.output.states) {
            *v = x[i];
        }
        points.push(
            job.job_id,
            job.omega,
            job.backlash,
            direction,
            r.first_section + k as u32,
            &values,
        );
        points.push_axes(axes);
        if let Some(a) = attractor {
            points.push_attractor(a);
        }
    }
}

/// `sweep --dry-run`: the plan in numbers and a time estimate from one or two calibration jobs
/// (the grid's first and last), on stdout; writes nothing.
fn dry_run(plan: &Plan, shard: Shard, units: u64, threads: usize) -> anyhow::Result<ExitCode> {
    let est = plan.estimate();
    let mut axes = vec![
        format!("omega: {} values", plan.grid.omegas.len()),
        format!("backlash: {} values", plan.grid.backlashes.len()),
    ];
    if let Some(sp) = &plan.grid.speed {
        axes[0] = format!(
            "omega: {} values (from {}, omega_h = {} x {})",
            sp.values.len(),
            sp.key,
            sp.key,
            sp.factor
        );
    }
    axes.extend(plan.grid.axes.iter().map(|a| format!("{}: {} values", a.key, a.values.len())));
    println!("sweep {} (fingerprint {})", plan.name, plan.fingerprint);
    println!("axes: {}", axes.join("; "));
    println!("direction: {}, chain along {}", plan.grid.direction.as_str(), plan.grid.chain_key());
    println!("jobs: {}", est.jobs);
    println!("units: {} (this shard {}/{}: {units})", est.units, shard.index, shard.count);
    println!("warm-up runs: {}", est.warmup_runs);
    println!("periods integrated: {}", est.periods_total);
    println!("points rows: {}", est.points_rows);
    println!(
        "output size: about {:.1} MB in {}",
        est.output_bytes_estimate as f64 / 1e6,
        plan.output.dir.display()
    );
    // Calibration: the first and the last job, from the static equilibrium.
    let cfg = response_config(&plan.analysis, false);
    let mut ws = Workspace::new(&plan.solver);
    let last = plan.job_count().saturating_sub(1);
    let ids: Vec<u64> = if last == 0 { vec![0] } else { vec![0, last] };
    let started = Instant::now();
    let mut runs = 0u32;
    for job in ids.iter().filter_map(|&id| plan.job(id)) {
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            let p = ws.job_params(&job_base(plan, &job), job.backlash)?;
            ws.run(&p, job.omega, None, &cfg)
        }));
        if matches!(outcome, Ok(Ok(_))) {
            runs += 1;
        }
    }
    let secs = started.elapsed().as_secs_f64();
    let per_run =
        u64::from(plan.analysis.transient_periods) + u64::from(plan.analysis.record_periods);
    if runs > 0 && per_run > 0 {
        let per_period = secs / (f64::from(runs) * per_run as f64);
        let total = per_period * est.periods_total as f64;
        let par = threads.min(units.max(1) as usize).max(1) as f64;
        println!(
            "estimated time: {:.1} s on {threads} threads ({:.2} ms per period from {runs} calibration job(s) in {:.2} s; {:.1} s of work)",
            total / par,
            per_period * 1e3,
            secs,
            total
        );
    } else {
        println!("estimated time: unknown (the calibration jobs failed)");
    }
    println!("dry run: nothing was written");
    Ok(ExitCode::SUCCESS)
}

/// The parameter set of one job: the plan's, with the job's parameter-axis values applied (its
/// backlash is applied by `Workspace::job_params`).
pub(crate) fn job_base(plan: &Plan, job: &facegear_planner::Job) -> facegear_core::Params {
    let mut p = plan.params.clone();
    plan.grid.apply(&mut p, job);
    p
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

/// indicatif on a terminal; a plain log line every few seconds elsewhere.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    done: usize,
    start_done: usize,
    started: Instant,
    last_log: Instant,
    classes: BTreeMap<String, usize>,
}

impl Progress {
    /// `done_classes` are the classes of the `done` jobs committed before (counted as
    /// `resumed` when they do not add up to `done`).
    fn new(total: usize, done: usize, done_classes: &BTreeMap<String, usize>) -> Self {
        let mut classes = done_classes.clone();
        if classes.values().sum::<usize>() != done {
            classes = BTreeMap::new();
            if done > 0 {
                classes.insert("resumed".to_string(), done);
            }
        }
        let bar = if std::io::stderr().is_terminal() {
            let b = indicatif::ProgressBar::new(total as u64);
            let style = indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30.cyan/blue}] {pos}/{len} jobs, {per_sec}, ETA {eta} {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> ");
            b.set_style(style);
            b.set_position(done as u64);
            b.enable_steady_tick(Duration::from_millis(200));
            Some(b)
        } else {
            None
        };
        Progress {
            bar,
            total,
            done,
            start_done: done,
            started: Instant::now(),
            last_log: Instant::now(),
            classes,
        }
    }

    fn count(&mut self, class: &str, status: &str) {
        self.done += 1;
        let key = if status == "failed" { "failed" } else { class };
        *self.classes.entry(key.to_string()).or_default() += 1;
        if let Some(b) = &self.bar {
            b.set_position(self.done as u64);
            b.set_message(self.class_line());
        }
    }

    fn class_line(&self) -> String {
        crate::job::class_counts_line(self.classes.iter().map(|(k, v)| (k.as_str(), *v as u64)))
    }

    fn tick(&mut self) {
        if self.bar.is_none() && self.last_log.elapsed() >= Duration::from_secs(5) {
            self.last_log = Instant::now();
            self.log_line();
        }
    }

    fn log_line(&self) {
        let secs = self.started.elapsed().as_secs_f64();
        let rate = (self.done - self.start_done) as f64 / secs.max(1e-9);
        let left = self.total - self.done;
        let eta = if rate > 0.0 { format!("{:.0} s", left as f64 / rate) } else { "?".into() };
        eprintln!(
            "facegear: {}/{} jobs ({:.0}%), {rate:.1} jobs/s, ETA {eta}; {}",
            self.done,
            self.total,
            100.0 * self.done as f64 / self.total.max(1) as f64,
            self.class_line()
        );
    }

    fn finish(&mut self) {
        match &self.bar {
            Some(b) => b.finish_and_clear(),
            None => self.log_line(),
        }
    }
}
