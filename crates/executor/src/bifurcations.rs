//! Bifurcations of a sweep (issue 15): the changes between neighbouring jobs of a chain,
//! located by trial jobs and typed (`facegear_core::analysis::bifurcation`), and
//! `facegear bifurcations DIR [--json]`.
//!
//! Along a warm-started chain every pair of consecutive jobs whose class, period, contact class
//! or critical multiplier (inside / outside the unit circle) differ is located on ω_h: each trial
//! job runs at a value inside the bracket from the state the chain handed from the from-job to
//! the to-job (the from-job's final state), so it stays on the from-job's branch, with the
//! sweep's solver and analysis settings — an ordinary job whose result is a function of the plan
//! alone. A trial that fails or diverges is a response like any other (it narrows from the far
//! side). The pairs of one unit are located in parallel on the sweep's pool once the unit is
//! resolved, and their rows travel with the unit's rows into the same commit, so threads,
//! segments, shards and `--resume` do not change the table.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use facegear_core::analysis::bifurcation::{
    classify, doubled_before, fold_jump, Crossing, Kind, Locator, Side, TestFunction,
};
use facegear_core::model::State;
use facegear_core::response::{Response, ResponseConfig};
use facegear_core::Params;
use facegear_planner::{ChainAxis, Job, Plan};
use rayon::prelude::*;
use serde_json::json;

use crate::cli::BifurcationsArgs;
use crate::dataset::bifurcations::{counts_by_type, read_bifurcations, BifurcationRow};
use crate::dataset::SummaryRow;
use crate::failure::bad;
use crate::job::{job_base, job_class, Workspace};

/// The cost of locating, for the manifest and the log.
#[derive(Debug, Default)]
pub struct LocateStats {
    /// Changes located.
    pub located: AtomicU64,
    /// Trial jobs run.
    pub trials: AtomicU64,
    /// Wall time of the locations, summed over workers (ns).
    pub nanos: AtomicU64,
}

/// The side of a summary row.
pub(crate) fn side_of(row: &SummaryRow) -> Side {
    Side::new(&row.class, row.period, &row.contact, row.mu_re.zip(row.mu_im))
        .with_size(row.lam_pp, row.lam_mean)
}

/// The grid axis a change is located on: what a trial job moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Axis {
    Omega,
    Backlash,
}

impl Axis {
    /// The `axis` column value.
    pub fn name(self) -> &'static str {
        match self {
            Axis::Omega => "omega",
            Axis::Backlash => "backlash",
        }
    }

    /// A row's value on this axis.
    pub fn of(self, row: &SummaryRow) -> f64 {
        match self {
            Axis::Omega => row.omega,
            Axis::Backlash => row.backlash,
        }
    }

    /// `job` moved to `x` on this axis.
    fn moved(self, job: &Job, x: f64) -> Job {
        let mut at = *job;
        match self {
            Axis::Omega => at.omega = x,
            Axis::Backlash => at.backlash = x,
        }
        at
    }
}

/// Two neighbouring jobs: the from-job's row, the to-job's row, the state each trial job
/// starts from, and the final states the neighbours' flip multipliers are computed from.
/// Between consecutive jobs of a chain the trial start is the state the chain handed from the
/// from-job to the to-job (the from-job's final state); between independent jobs it is what
/// the from-job started from (the static equilibrium); between neighbouring chains the lower
/// neighbour's final state.
pub(crate) struct Pair {
    pub axis: Axis,
    pub from: SummaryRow,
    pub to: SummaryRow,
    /// Each trial's start (`None`: the static equilibrium).
    pub start: Option<State>,
    /// The from-job's final state (`None` after a job not `ok`).
    pub from_end: Option<State>,
    /// The to-job's final state (`None` after a job not `ok`).
    pub to_end: Option<State>,
    /// The line of the grid the pair lies on (the pass over neighbouring chains spreads its
    /// budget over lines; 0 for the pairs of a chain).
    pub line: u64,
}

/// Trial jobs a chain may spend on locating, per job of the chain, and at least
/// [`MIN_CHAIN_TRIALS`]: the cost bound. A trial whose side is read off Newton's orbit (a
/// period doubling's flip multiplier, a Neimark–Sacker point's complex pair, a fold's
/// multiplier nearest +1) runs the sweep's fixed transient without the settling extension and
/// then Newton on the period-n orbit: about 1.5 jobs of the default sweep, where the jobs next
/// to a bifurcation settle slowly; hence 0.15 (every period doubling of the default sweep, 6
/// at 10 trials each, ⌈0.15 × 401⌉ = 61) for a cost below a quarter of the sweep. Changes are
/// located in priority order — period doublings first (a few secant trials each), then jumps
/// between orbits of one period (the folds that end hysteresis loops), then the other changes
/// with a periodic side (a Neimark–Sacker point by the secant too), then changes between
/// non-periodic classes (13 bisection trials each at a grid step of 0.005 and the default
/// tolerance) — each only when its whole allowance still fits; the others are rows with the
/// grid neighbours' type, the grid bracket and no trial (candidates, not located). The
/// allowance is planned from the grid rows alone, so a resumed chain spends the same.
pub const TRIALS_PER_JOB: f64 = 0.15;

/// The smallest trial budget of a chain: one period doubling located.
pub const MIN_CHAIN_TRIALS: u64 = 10;

/// Most trials a period doubling or a Neimark–Sacker point is allowed (the secant on the
/// Newton orbit's multiplier converges in fewer: 4–10 on the default sweep).
const SECANT_TRIALS: u32 = 10;

/// The trial budget of a chain of `jobs` jobs.
pub(crate) fn chain_budget(jobs: u64) -> u64 {
    ((TRIALS_PER_JOB * jobs as f64).ceil() as u64).max(MIN_CHAIN_TRIALS)
}

/// A change to locate, its allowance (`None`: over the budget).
pub(crate) struct Planned {
    pub pair: Pair,
    pub allowance: Option<u32>,
}

/// The changes among `pairs`, in pair order, with the allowance of each from `budget` trials;
/// and the trials allowed in all. Changes are given their allowance in priority order (period
/// doublings, then changes with a periodic side, then the others) and, within one priority, in
/// pair order. With `pass` (the pass over grid neighbours, `crate::bifurcation_pass`) the
/// first change of every line comes before the second of any, and a period doubling is
/// allowed the bisection count (its bracket is a backlash step wide, where the secant starts
/// far from the root) instead of [`SECANT_TRIALS`].
pub(crate) fn plan_locations(
    plan: &Plan,
    pairs: Vec<Pair>,
    budget: u64,
    pass: bool,
) -> (Vec<Planned>, u64) {
    let secant_cap = if pass { u32::MAX } else { SECANT_TRIALS };
    let tol = plan.analysis.locate_tol;
    let mut found: Vec<(u8, u64, usize, Pair, u32)> = Vec::new();
    let mut in_line: std::collections::HashMap<u64, u64> = std::collections::HashMap::new();
    for (i, p) in pairs.into_iter().enumerate() {
        let (from, to) = (side_of(&p.from), side_of(&p.to));
        let (x_from, x_to) = (p.axis.of(&p.from), p.axis.of(&p.to));
        let Some(loc) = Locator::new(x_from, from.clone(), x_to, to.clone(), tol) else {
            continue;
        };
        let periodic = |s: &Side| s.period() > 0;
        let (rank, need) = if matches!(loc.test, TestFunction::Flip { .. }) {
            (0, loc.bisection_trials().min(secant_cap))
        } else if from.jumped(&to) {
            // A jump between orbits of one period: the end of a hysteresis loop (a fold).
            (1, loc.bisection_trials())
        } else if matches!(loc.test, TestFunction::Torus { .. }) {
            (2, loc.bisection_trials().min(secant_cap))
        } else if periodic(&from) || periodic(&to) {
            (2, loc.bisection_trials())
        } else {
            (3, loc.bisection_trials())
        };
        let k = in_line.entry((u64::from(rank) << 56) | p.line).or_default();
        let order = if pass { *k } else { 0 };
        *k += 1;
        found.push((rank, order, i, p, need));
    }
    found.sort_by_key(|f| (f.0, f.1, f.2));
    let mut left = budget;
    let mut allowed = 0;
    let mut planned: Vec<(usize, Planned)> = found
        .into_iter()
        .map(|(_, _, i, pair, need)| {
            let allowance = (u64::from(need) <= left).then(|| {
                left -= u64::from(need);
                allowed += u64::from(need);
                need
            });
            (i, Planned { pair, allowance })
        })
        .collect();
    planned.sort_by_key(|p| p.0);
    (planned.into_iter().map(|p| p.1).collect(), allowed)
}

/// The located changes of `pairs` (those that bracket one), in pair order, within `budget`
/// trials; the pairs run in parallel on the current pool. With `run` false (a replayed unit
/// whose rows are committed) nothing is run. Returns the rows and the trials allowed (what the
/// chain's budget is charged). Nothing when `[analysis] locate = false`.
pub(crate) fn locate_pairs(
    plan: &Plan,
    pairs: Vec<Pair>,
    cfg: &ResponseConfig,
    stats: &LocateStats,
    budget: u64,
    run: bool,
) -> (Vec<BifurcationRow>, u64) {
    // A chain's pairs are located on ω_h only: a chain along backlash or a parameter axis has
    // neighbours at one ω_h, whose "bracket" would be that one point (the pairs of a chain
    // along backlash are located by the pass over grid neighbours, `crate::bifurcation_pass`).
    if !plan.analysis.locate || pairs.is_empty() || plan.grid.chain != ChainAxis::Omega {
        return (Vec::new(), 0);
    }
    let (planned, allowed) = plan_locations(plan, pairs, budget, false);
    if !run {
        return (Vec::new(), allowed);
    }
    (locate_planned(plan, planned, cfg, stats), allowed)
}

/// The rows of `planned` changes, in order, located in parallel on the current pool.
pub(crate) fn locate_planned(
    plan: &Plan,
    planned: Vec<Planned>,
    cfg: &ResponseConfig,
    stats: &LocateStats,
) -> Vec<BifurcationRow> {
    planned
        .into_par_iter()
        .filter_map(|p| locate_pair(plan, &p.pair, p.allowance, cfg, stats))
        .collect()
}

/// Locates one pair on its axis.
/// With no allowance (over the budget) no trial runs: the row keeps the grid neighbours' type,
/// with the grid bracket and 0 trials.
fn locate_pair(
    plan: &Plan,
    pair: &Pair,
    allowance: Option<u32>,
    cfg: &ResponseConfig,
    stats: &LocateStats,
) -> Option<BifurcationRow> {
    let started = Instant::now();
    let job = plan.job(pair.from.job_id)?;
    let to_job = plan.job(pair.to.job_id)?;
    let tol = plan.analysis.locate_tol;
    let axis = pair.axis;
    let (x_from, x_to) = (axis.of(&pair.from), axis.of(&pair.to));
    let (mut from, mut to) = (side_of(&pair.from), side_of(&pair.to));
    let kind = classify(&from, &to)?;
    let test = TestFunction::for_change(kind, &from, &to);
    if allowance.is_none() {
        let loc = Locator::new(x_from, from, x_to, to, tol)?;
        return Some(row_of(plan, &loc, &job, pair));
    }
    let mut ws = Workspace::new(&plan.solver);
    let (from_end, to_end) = (pair.from_end.as_ref(), pair.to_end.as_ref());
    if let Some((which, n)) = test.crossing() {
        from.refine(which, multiplier_at(plan, &job, from_end, n, which, &mut ws));
        to.refine(which, multiplier_at(plan, &to_job, to_end, n, which, &mut ws));
    }
    if doubled_before(&from, &to) {
        // No doubling between the pair: the chain is leaving an orbit that doubled before it.
        stats.nanos.fetch_add(started.elapsed().as_nanos() as u64, Ordering::Relaxed);
        return None;
    }
    // A jump to another orbit of the same period: a fold if the from-orbit's real multiplier
    // nearest +1 is near +1 at the located point (each trial refines its orbit by Newton).
    let fold = fold_jump(&from, &to).then_some(from.period());
    if let Some(n) = fold {
        from.refine(
            Crossing::Fold,
            multiplier_at(plan, &job, from_end, n, Crossing::Fold, &mut ws),
        );
    }
    let mut loc = Locator::new(x_from, from, x_to, to, tol)?;
    loc.max_trials = allowance.unwrap_or(0);
    // Where the side of a trial is read off Newton's orbit (the flip or fold multiplier), the
    // trial needs no settled transient: its end state is Newton's start.
    let newton = loc.test.crossing().is_some() || fold.is_some();
    let fixed = ResponseConfig { max_transient_periods: Some(cfg.transient_periods), ..*cfg };
    let cfg = if newton { &fixed } else { cfg };
    run_trials(plan, pair, &job, &mut loc, fold, &mut ws, cfg);
    if let Some(past) = past_the_doubling(plan, pair, &job, &mut loc, &mut ws, cfg) {
        // The chain's orbit persists past the doubling: the change is its own end.
        loc = past;
    }
    stats.trials.fetch_add(u64::from(loc.trials), Ordering::Relaxed);
    if loc.spurious() {
        // One branch, steep between the grid neighbours: no change.
        stats.nanos.fetch_add(started.elapsed().as_nanos() as u64, Ordering::Relaxed);
        return None;
    }
    stats.located.fetch_add(1, Ordering::Relaxed);
    stats.nanos.fetch_add(started.elapsed().as_nanos() as u64, Ordering::Relaxed);
    Some(row_of(plan, &loc, &job, pair))
}

/// The table row of a finished location (`job`: the from-job). The multiplier columns hold
/// the type's critical multiplier at the point ([`Kind::is_critical`]), the largest-modulus
/// one of the from-end's response its own; the grid's other swept keys their values there.
fn row_of(plan: &Plan, loc: &Locator, job: &Job, pair: &Pair) -> BifurcationRow {
    let point = loc.point();
    let kind = loc.final_kind();
    // A change not located (over the budget) has no multiplier at a located point.
    let critical = loc.mu().filter(|&m| loc.trials > 0 && kind.is_critical(m));
    let largest = loc.lo.side.mu;
    let at = pair.axis.moved(job, point);
    let (x_from, x_to) = (pair.axis.of(&pair.from), pair.axis.of(&pair.to));
    let (id_from, id_to) = (pair.from.job_id, pair.to.job_id);
    let (job_lo, job_hi) = if x_from <= x_to { (id_from, id_to) } else { (id_to, id_from) };
    // A speed column (rpm, mesh_hz) is ω_h times a constant: scaled with ω_h to the point.
    let speed = plan.grid.speed.as_ref().map(|s| s.key);
    let axes = pair
        .from
        .axes
        .iter()
        .map(|(name, v)| {
            let scaled = pair.axis == Axis::Omega && Some(name.as_str()) == speed;
            (name.clone(), if scaled { v * at.omega / pair.from.omega } else { *v })
        })
        .collect();
    BifurcationRow {
        axis: pair.axis.name().to_string(),
        omega: at.omega,
        backlash: at.backlash,
        direction: job.direction.as_str().to_string(),
        kind: kind.as_str().to_string(),
        from_class: loc.from.class.clone(),
        to_class: loc.to.class.clone(),
        from_period: loc.from.period(),
        to_period: loc.to.period(),
        mu_re: critical.map(|m| m.0),
        mu_im: critical.map(|m| m.1),
        mu_max_re: largest.map(|m| m.0),
        mu_max_im: largest.map(|m| m.1),
        lo: loc.lo.x.min(loc.hi.x),
        hi: loc.lo.x.max(loc.hi.x),
        job_lo,
        job_hi,
        job_from: id_from,
        job_to: id_to,
        trials: loc.trials,
        axes,
    }
}

/// Narrows `loc` with trial jobs until it is done (`fold`: see [`trial`]).
fn run_trials(
    plan: &Plan,
    pair: &Pair,
    job: &Job,
    loc: &mut Locator,
    fold: Option<u32>,
    ws: &mut Workspace,
    cfg: &ResponseConfig,
) {
    while let Some(x) = loc.next() {
        let at = pair.axis.moved(job, x);
        let side = trial(plan, &at, pair.start.as_ref(), loc.test, fold, ws, cfg);
        loc.feed(x, side);
    }
}

/// How far past a located doubling the persistence trial runs ([`past_the_doubling`]), as a
/// fraction of the grid step (and at least ten tolerances).
const PAST_FRACTION: f64 = 0.05;

/// A period-2n → n change located at the period-n orbit's doubling is the change only when the
/// chain's own period-2n orbit ends there (a supercritical doubling seen from the doubled
/// orbit). One trial a little past the point, from the chain's state, tells: when Newton from
/// its end finds a stable orbit of least period 2n there (`Workspace::orbit_persists`), the
/// doubling is subcritical and belongs to the period-n orbit; the chain's orbit goes on to its
/// own fold. Then the change is located between that trial and the to-job by the existence of
/// the from-orbit ([`fold_jump`]: the period-n flip multipliers are on one side of −1 there)
/// and typed by its multiplier nearest +1. `None`: the located doubling stands (the trial
/// past it counted in its trials).
fn past_the_doubling(
    plan: &Plan,
    pair: &Pair,
    job: &Job,
    loc: &mut Locator,
    ws: &mut Workspace,
    cfg: &ResponseConfig,
) -> Option<Locator> {
    let (n2, n) = (loc.from.period(), loc.to.period());
    if n == 0 || n2 != 2 * n || loc.trials == 0 || loc.final_kind() != Kind::PeriodDoubling {
        return None;
    }
    let (x_pd, x_from, x_to) = (loc.point(), pair.axis.of(&pair.from), pair.axis.of(&pair.to));
    let d = (PAST_FRACTION * (x_to - x_from).abs()).max(10.0 * loc.tol);
    let x_past = x_pd + d * (x_to - x_pd).signum();
    if (x_past - x_pd) * (x_to - x_past) <= 0.0 {
        return None;
    }
    let at = pair.axis.moved(job, x_past);
    loc.trials += 1;
    let (r, p) = trial_run(plan, &at, pair.start.as_ref(), ws, cfg)?;
    let persists =
        catch_unwind(AssertUnwindSafe(|| ws.orbit_persists(&p, at.omega, &r.final_state, n2)))
            .unwrap_or(false);
    if !persists {
        return None;
    }
    let side = trial_side(&r, &p, at.omega, TestFunction::Flip { n }, Some(n2), ws);
    let mut past = Locator::new(x_past, side, x_to, loc.to.clone(), loc.tol)?;
    if past.lo.side.period() != n2 || !past.is_fold_jump() {
        return None;
    }
    past.max_trials = past.bisection_trials();
    run_trials(plan, pair, job, &mut past, Some(n2), ws, cfg);
    past.trials += loc.trials;
    Some(past)
}

/// A trial job's response and the parameters it ran with (`None`: it failed or panicked).
fn trial_run(
    plan: &Plan,
    at: &Job,
    start: Option<&State>,
    ws: &mut Workspace,
    cfg: &ResponseConfig,
) -> Option<(Response<12>, Params)> {
    catch_unwind(AssertUnwindSafe(|| {
        let p = ws.job_params(&job_base(plan, at), at.backlash)?;
        ws.run(&p, at.omega, start, cfg).map(|r| (r, p))
    }))
    .ok()?
    .ok()
}

/// One trial job: `at` (a job moved inside the bracket), from `start`. A job that fails (or
/// panics) is `unclassified`, like its summary row would be.
/// At a period doubling (`test` is `Flip`) the trial's side also carries the flip multiplier
/// of the period-n orbit nearest its final state; at a jump between orbits of period `fold`
/// the fold multiplier (real, nearest +1) of the period-`fold` orbit nearest it.
fn trial(
    plan: &Plan,
    at: &Job,
    start: Option<&State>,
    test: TestFunction,
    fold: Option<u32>,
    ws: &mut Workspace,
    cfg: &ResponseConfig,
) -> Side {
    match trial_run(plan, at, start, ws, cfg) {
        Some((r, p)) => trial_side(&r, &p, at.omega, test, fold, ws),
        None => Side::new("unclassified", 0, crate::job::CONTACT_UNCLASSIFIED, None),
    }
}

/// The side of a trial's response `r` at `omega` (see [`trial`]).
fn trial_side(
    r: &Response<12>,
    p: &Params,
    omega: f64,
    test: TestFunction,
    fold: Option<u32>,
    ws: &mut Workspace,
) -> Side {
    let (class, period, contact, _) = job_class(r);
    let ok = r.status.as_str() == "ok";
    let mu = if r.status.as_str() == "failed" {
        None
    } else {
        r.floquet.as_ref().and_then(|f| f.critical())
    };
    let mut side =
        Side::new(&class, period, &contact, mu).with_size(r.load.lam_pp, r.load.lam_mean);
    let refined = |which, n, ws: &mut Workspace| {
        catch_unwind(AssertUnwindSafe(|| ws.orbit_multiplier(p, omega, &r.final_state, n, which)))
            .ok()
            .flatten()
    };
    let crossings = fold.map(|n| (Crossing::Fold, n)).into_iter().chain(test.crossing());
    for (which, n) in crossings.filter(|_| ok) {
        side.refine(which, refined(which, n, ws));
    }
    side
}

/// The multiplier `which` of the period-n orbit nearest `x` at job `at` (`None` without a
/// state).
fn multiplier_at(
    plan: &Plan,
    at: &Job,
    x: Option<&State>,
    n: u32,
    which: Crossing,
    ws: &mut Workspace,
) -> Option<(f64, f64)> {
    let x = x?;
    catch_unwind(AssertUnwindSafe(|| {
        let p = ws.job_params(&job_base(plan, at), at.backlash).ok()?;
        ws.orbit_multiplier(&p, at.omega, x, n, which)
    }))
    .ok()
    .flatten()
}

/// The consecutive pairs of a chain's runs `rows` (each with the state it handed on), the
/// first paired with the chain's job before them (`before`, with the state it handed on).
pub(crate) fn chain_pairs<'a>(
    before: Option<(&'a SummaryRow, Option<&'a State>)>,
    runs: impl Iterator<Item = (&'a SummaryRow, Option<&'a State>)>,
) -> Vec<Pair> {
    let mut pairs = Vec::new();
    let mut prev = before;
    for (row, next) in runs {
        if let Some((from, start)) = prev {
            pairs.push(Pair {
                axis: Axis::Omega,
                from: from.clone(),
                to: row.clone(),
                start: start.copied(),
                from_end: start.copied(),
                to_end: next.copied(),
                line: 0,
            });
        }
        prev = Some((row, next));
    }
    pairs
}

/// The manifest's `bifurcations` entry: rows per type, and the cost (trial jobs from the table;
/// seconds of this run's locations, summed over workers).
pub(crate) fn manifest_entry(dir: &Path, stats: &LocateStats, plan: &Plan) -> serde_json::Value {
    let rows = read_bifurcations(dir).unwrap_or_default();
    let types: Vec<&str> = Kind::ALL.iter().map(|k| k.as_str()).collect();
    let located: Vec<BifurcationRow> = rows.iter().filter(|r| r.is_located()).cloned().collect();
    json!({
        "locate": plan.analysis.locate,
        "locate_tol": plan.analysis.locate_tol,
        "rows": rows.len(),
        "types": counts_by_type(&rows, &types),
        // The rows located to `locate_tol` (the others are grid-bracketed candidates, or
        // `unresolved`), per type.
        "located": counts_by_type(&located, &types),
        "trial_jobs": rows.iter().map(|r| u64::from(r.trials)).sum::<u64>(),
        "trial_jobs_this_run": stats.trials.load(Ordering::Relaxed),
        "seconds_this_run": stats.nanos.load(Ordering::Relaxed) as f64 * 1e-9,
    })
}

/// `facegear bifurcations DIR [--json]`: the table, and what it leaves out (a pass not run
/// yet, a partial dataset, axes that are not located) after it (on stderr with `--json`). Exit
/// 2, saying what the directory is and what to run, where there is no table at all.
pub fn run(args: &BifurcationsArgs) -> anyhow::Result<ExitCode> {
    if !args.dir.join(crate::dataset::FINGERPRINT_FILE).exists() {
        crate::failure::bad_input!("{} is not a facegear dataset", args.dir.display());
    }
    let notes = table_notes(&args.dir)?;
    let rows = read_bifurcations(&args.dir).map_err(bad)?;
    if args.json {
        let list: Vec<serde_json::Value> = rows.iter().map(row_json).collect();
        println!("{}", serde_json::to_string_pretty(&serde_json::Value::from(list))?);
        for n in &notes {
            eprintln!("facegear: note: {n}");
        }
        return Ok(ExitCode::SUCCESS);
    }
    println!("{}", table_text(&rows));
    for n in &notes {
        println!("note: {n}");
    }
    Ok(ExitCode::SUCCESS)
}

/// What the bifurcation table of the dataset in `dir` leaves out, from its manifest; exit 2
/// (naming what the directory is and what to run) where it has no table: a continuation or
/// basins dataset, a sweep with `locate = false`, a grid with nothing located along it.
fn table_notes(dir: &Path) -> anyhow::Result<Vec<String>> {
    use crate::failure::bad_input;
    let shown = dir.display();
    let m = crate::dataset::read_manifest(dir).unwrap_or(serde_json::Value::Null);
    if m["format"] == crate::dataset::CONTINUATION_FORMAT {
        bad_input!(
            "{shown} is a continuation dataset (`facegear continue`), not a sweep dataset: its special points (folds, period doublings, Neimark-Sacker and grazing points) are the labelled rows of {shown}/branches/; `facegear report {shown}` lists them and `facegear plot {shown}` marks them"
        );
    }
    if m["format"] == crate::dataset::BASINS_FORMAT {
        bad_input!(
            "{shown} is a basins run of one operating point (`facegear basins`), not a sweep dataset: nothing is located there; its attractors are in {shown}/attractors.parquet (`facegear report {shown}`)"
        );
    }
    let locate =
        m["resolved"]["analysis"]["locate"].as_bool().or(m["bifurcations"]["locate"].as_bool());
    if locate == Some(false) {
        bad_input!(
            "{shown}: no bifurcation was looked for (the sweep file has `[analysis] locate = false`): set `locate = true` and run the sweep into a new --out"
        );
    }
    let grid = &m["resolved"]["grid"];
    let count = |v: &serde_json::Value| v.as_array().map_or(0, Vec::len);
    // Changes are located along ω_h and backlash (a chain's own pairs and the pass over grid
    // neighbours), never along a parameter axis.
    let unlocated: Vec<&str> = grid["axes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|a| count(&a["values"]) >= 2)
        .filter_map(|a| a["key"].as_str())
        .collect();
    let located = grid.is_object() && (count(&grid["omega"]) >= 2 || count(&grid["backlash"]) >= 2);
    if grid.is_object() && !located {
        let what = if unlocated.is_empty() {
            "the grid has one omega and one backlash value, so there is no neighbour to locate a change between".to_string()
        } else {
            format!(
                "location along {0} is not supported (changes are located along omega and backlash, and this grid has one value of each); the summary rows' class, period and contact columns show the changes along {0}",
                unlocated.join(" and ")
            )
        };
        bad_input!("{shown} has no bifurcation table: {what}");
    }
    let mut notes = Vec::new();
    if !unlocated.is_empty() {
        notes.push(format!(
            "changes along {0} are not located (location along {0} is not supported): the rows are changes along omega and backlash only",
            unlocated.join(" and ")
        ));
    }
    let shard = (m["shard"]["index"].as_u64(), m["shard"]["count"].as_u64());
    let unmerged_shard = matches!(shard, (Some(_), Some(n)) if n > 1);
    let rows = crate::dataset::summary_counts(dir).map(|c| c.rows).unwrap_or(0);
    if let Some(partial) = crate::view::partial_note(&m, rows as usize, "jobs") {
        let (k, n) = (shard.0.unwrap_or(0) as u32, shard.1.unwrap_or(1) as u32);
        let resume = if m["run"]["finished"].is_null() {
            format!("; resume with: {}", crate::output::resume_command(&m, dir, k, n))
        } else {
            String::new()
        };
        notes.push(format!("{partial}: the table holds the committed jobs' changes only{resume}"));
    }
    if m["bifurcations"]["pass"]["state"] == "pending" {
        let run = crate::output::resume_command(&m, Path::new("MERGED"), 0, 1);
        notes.push(if unmerged_shard {
            format!(
                "pass pending: the changes between neighbouring chains and independent jobs are located on the merged dataset: `facegear merge` the shards, then run `{run}`"
            )
        } else {
            format!(
                "pass pending: the changes between neighbouring chains and independent jobs are not located yet: run `{}`",
                crate::output::resume_command(&m, dir, 0, 1)
            )
        });
    }
    Ok(notes)
}

fn row_json(r: &BifurcationRow) -> serde_json::Value {
    let mut v = json!({
        "axis": r.axis, "omega": r.omega, "backlash": r.backlash, "direction": r.direction,
        "type": r.kind, "from_class": r.from_class, "to_class": r.to_class,
        "from_period": r.from_period, "to_period": r.to_period, "mu_re": r.mu_re,
        "mu_im": r.mu_im, "mu_max_re": r.mu_max_re, "mu_max_im": r.mu_max_im, "lo": r.lo,
        "hi": r.hi, "job_lo": r.job_lo, "job_hi": r.job_hi, "job_from": r.job_from,
        "job_to": r.job_to, "trials": r.trials,
    });
    for (name, value) in &r.axes {
        v[name.as_str()] = json!(value);
    }
    v
}

/// The rows as an aligned text table (also the tables of docs/guide/bifurcations.md, as
/// Markdown with `|`).
pub(crate) fn table_text(rows: &[BifurcationRow]) -> String {
    // The grid's other swept keys (every row of one dataset has the same), after backlash.
    let keys: Vec<&str> =
        rows.first().map_or(Vec::new(), |r| r.axes.iter().map(|(n, _)| n.as_str()).collect());
    let mut head = vec!["axis", "direction", "omega", "backlash"];
    head.extend(&keys);
    head.extend(["type", "from", "to", "mu", "bracket", "trials"]);
    let mut lines: Vec<Vec<String>> = vec![head.iter().map(|s| s.to_string()).collect()];
    for r in rows {
        let mu = match (r.mu_re, r.mu_im) {
            (Some(re), Some(im)) if im.abs() > 0.0 => format!("{re:.5}{im:+.5}i"),
            (Some(re), _) => format!("{re:.6}"),
            _ => "-".into(),
        };
        let mut line = vec![
            r.axis.clone(),
            r.direction.clone(),
            format!("{:.7}", r.omega),
            format!("{:.4}", r.backlash),
        ];
        line.extend(r.axes.iter().map(|(_, v)| format!("{v:.6}")));
        line.extend([
            r.kind.clone(),
            r.from_class.clone(),
            r.to_class.clone(),
            mu,
            format!("{:.1e}", r.hi - r.lo),
            r.trials.to_string(),
        ]);
        lines.push(line);
    }
    let widths: Vec<usize> = (0..head.len())
        .map(|c| lines.iter().map(|l| l.get(c).map_or(0, String::len)).max().unwrap_or(0))
        .collect();
    let mut out = String::new();
    for (i, l) in lines.iter().enumerate() {
        let cells: Vec<String> =
            l.iter().zip(&widths).map(|(s, w)| format!("{s:<w$}", w = *w)).collect();
        out.push_str(cells.join("  ").trim_end());
        if i + 1 < lines.len() {
            out.push('\n');
        }
    }
    if rows.is_empty() {
        out.push_str("\n(no bifurcations located)");
    }
    out
}
