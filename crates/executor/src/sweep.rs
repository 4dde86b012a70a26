//! `facegear sweep`: a plan run on a rayon pool, its results streamed through a bounded channel
//! to one writer that commits Parquet parts atomically, with progress, resume and graceful
//! interruption.

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver};
use std::time::{Duration, Instant};

use anyhow::Context;
use facegear_planner::{default_plan, plan_from_file, Plan};
use rayon::prelude::*;

use crate::chain::{replay_units, Chains};
use crate::cli::SweepArgs;
use crate::dataset::{self, Dataset, DatasetSpec, DirLock, PointsBatch, SideRows, SummaryRow};
use crate::estimate::calibrate;
use crate::failure::{bad, bad_input};
use crate::job::{response_config, Workspace};
use crate::manifest;
use crate::multistart::StartStats;
use crate::output::{
    check_disk, check_output_location, resolve_shard, resolve_threads, shard_dir, Shard,
};
use crate::signals::Interrupt;
use crate::unit::{run_unit, UnitResult};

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
    let base = args.out.clone().unwrap_or_else(|| plan.output.dir.clone());
    let dir = shard_dir(&base, shard);
    if args.dry_run {
        return dry_run(&plan, shard, &units, threads, &dir);
    }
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
    // A merged dataset resumed (its pass over grid neighbours) stays a merge of its shards.
    let merged: Vec<(&str, serde_json::Value)> = match dataset::read_manifest(&dir) {
        Ok(m) if args.resume && !m["merged_from"].is_null() => {
            vec![("merged_from", m["merged_from"].clone()), ("shard", m["shard"].clone())]
        }
        _ => Vec::new(),
    };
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
    let resume = crate::output::resume_command(
        &manifest::sweep_manifest(&plan, shard, threads, &started, None, None),
        &dir,
        shard.index,
        shard.count,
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

    // The changes between neighbouring chains and between independent jobs, once the whole
    // grid is here (a shard leaves them to the merged dataset's `--resume`).
    let pass = if shard.count == 1 {
        let (trials, nanos) = (
            outcome.locate.trials.load(Ordering::Relaxed),
            outcome.locate.nanos.load(Ordering::Relaxed),
        );
        let stop = || interrupt.requested();
        let tag = format!("s{}of{}", shard.index, shard.count);
        let p =
            crate::bifurcation_pass::run_pass(&plan, &dir, threads, &tag, &outcome.locate, &stop)
                .map_err(|e| e.context(format!("the sweep stopped; resume with: {resume}")))?;
        if !p.complete || interrupt.requested() {
            eprintln!(
                "facegear: interrupted while locating between neighbours; {} of {} part(s) written. Resume with: {resume}",
                p.parts_written,
                p.parts
            );
            return Ok(ExitCode::from(interrupt.exit_code()));
        }
        if p.parts_this_run > 0 {
            eprintln!(
                "facegear: between neighbours: {} change(s) in {} part(s), {} trial job(s), {:.1} s of work",
                p.changes,
                p.parts_this_run,
                outcome.locate.trials.load(Ordering::Relaxed) - trials,
                (outcome.locate.nanos.load(Ordering::Relaxed) - nanos) as f64 * 1e-9
            );
        }
        Some(p)
    } else {
        None
    };

    let counts = dataset::summary_counts(&dir).context("reading back the summary")?;
    let finished = manifest::now_rfc3339();
    let mut finished_manifest =
        manifest::sweep_manifest(&plan, shard, threads, &started, Some(&finished), Some(&counts));
    finished_manifest["bifurcations"] =
        crate::bifurcations::manifest_entry(&dir, &outcome.locate, &plan);
    for (key, value) in &merged {
        finished_manifest[*key] = value.clone();
    }
    let merged_resume = format!(
        "`{}`",
        crate::output::resume_command(&finished_manifest, Path::new("MERGED"), 0, 1)
    );
    finished_manifest["bifurcations"]["pass"] =
        crate::bifurcation_pass::manifest_entry(&plan, pass.as_ref(), &merged_resume);
    if plan.analysis.initial_states > 1 {
        finished_manifest["attractors"] =
            outcome.starts.manifest_entry(&plan, &dir).context("reading back the attractors")?;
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

/// `sweep --dry-run`: the plan in numbers and a time estimate from a calibration sample of its
/// jobs ([`calibrate`]), on stdout; writes nothing.
fn dry_run(
    plan: &Plan,
    shard: Shard,
    units: &[u64],
    threads: usize,
    dir: &Path,
) -> anyhow::Result<ExitCode> {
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
    println!("units: {} (this shard {}/{}: {})", est.units, shard.index, shard.count, units.len());
    println!("warm-up runs: {}", est.warmup_runs);
    println!("periods integrated: {}", est.periods_total);
    let n = shard.count as u64;
    if est.points_rows_max > est.points_rows {
        println!(
            "points rows: {} of the usual starts, up to {} with every one of the {} starts per job its own attractor",
            est.points_rows / n,
            est.points_rows_max / n,
            plan.analysis.initial_states
        );
        println!(
            "output size: about {:.2} MB, up to {:.2} MB, in {}",
            est.output_bytes_estimate as f64 / n as f64 / 1e6,
            est.output_bytes_max as f64 / n as f64 / 1e6,
            dir.display()
        );
    } else {
        println!("points rows: {}", est.points_rows / n);
        println!(
            "output size: about {:.2} MB in {}",
            est.output_bytes_estimate as f64 / n as f64 / 1e6,
            dir.display()
        );
    }
    // Calibration: a sample of the shard's units run as the sweep runs them (crate::estimate).
    let cal = calibrate(plan, units, threads)?;
    let jobs: u64 = units.iter().filter_map(|&id| plan.unit_len(id)).sum();
    let warmups = est.warmup_runs * units.len() as u64 / est.units.max(1);
    match cal.work_secs(jobs, warmups) {
        Some(work) => {
            // The threads that have a unit to run; no run is shorter than its longest unit.
            let par = threads.min(units.len().max(1)) as f64;
            let longest = units.iter().filter_map(|&id| plan.unit_len(id)).max().unwrap_or(0);
            let unit_warmups = if warmups > 0 { u64::from(plan.layout.warmup) } else { 0 };
            let longest = cal.work_secs(longest, unit_warmups).unwrap_or(0.0);
            println!(
                "estimated time: {:.1} s on {threads} threads ({:.1} µs per period, {} periods counted, \
                 from {} calibration job(s) and {} warm-up run(s) in {:.2} s; {:.1} s of work)",
                (work / par).max(longest.min(work)),
                cal.secs_per_period().unwrap_or(0.0) * 1e6,
                cal.periods(jobs, warmups),
                cal.jobs,
                cal.warmups,
                cal.wall_secs,
                work
            );
        }
        None => println!("estimated time: unknown (the calibration jobs failed)"),
    }
    println!("dry run: nothing was written");
    Ok(ExitCode::SUCCESS)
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
