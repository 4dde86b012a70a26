//! Warm-started chains split into segments that still give the unbroken chain's rows.
//!
//! The segments of a chain run in parallel, each from its warm-up (the runs at the chain
//! positions before it, the first from the static equilibrium). They are then resolved in
//! chain order, by whichever worker finishes the segment that is next: a segment whose last
//! warm-up run ended on a periodic orbit and hands over the very state (to the bit, after the
//! rounding of [`handover`] that every chain applies) that the chain's true run hands over at
//! that ω ([`JoinPoint::joins`]) keeps its rows; any other segment's jobs are
//! re-run from the chain's true state, one after another, until one of them ends (by the same
//! test) where the segment's own run of that job ended, from which on the segment's rows are
//! kept. The first segment of a chain starts from the static equilibrium, as the unbroken
//! chain does, and needs no check.
//!
//! A segmented chain's rows are therefore the unbroken chain's rows, a function of the plan
//! alone (each decision compares two runs that are themselves functions of the plan), never of
//! threads, shards or resumes; chains are sharded whole (`Plan::shard`), and a resumed chain
//! first re-runs its committed segments (rows not written again) to recover the state its next
//! segment joins.

use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::SyncSender;
use std::sync::{Mutex, MutexGuard};

use facegear_core::model::State;
use facegear_core::response::ResponseConfig;
use facegear_planner::{Plan, Segment, WorkUnit};

use crate::bifurcations::{chain_budget, chain_pairs, locate_pairs, LocateStats};
use crate::dataset::SummaryRow;
use crate::handover::{handover, JoinPoint};
use crate::job::{job_base, Workspace};
use crate::unit::{run_job, unit_result, JobRun, UnitResult};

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

/// Whether two optional join points join (both present and [`JoinPoint::joins`]); near misses
/// are counted in `stats`.
fn joined(a: Option<&JoinPoint>, b: Option<&JoinPoint>, stats: &JoinStats) -> bool {
    match (a, b) {
        (Some(a), Some(b)) if a.joins(b) => true,
        (Some(a), Some(b)) => {
            if a.near(b) {
                stats.near_misses.fetch_add(1, Ordering::Relaxed);
            }
            false
        }
        _ => false,
    }
}

/// What the chain's true run left after a segment: the next job's start, where it ended, and
/// its last row (the from-side of the next segment's first bifurcation pair).
#[derive(Debug, Default)]
struct ChainEnd {
    next: Option<State>,
    /// The further starts handed to the next job (multi-start sweeps).
    neighbours: Vec<State>,
    end: Option<JoinPoint>,
    last: Option<SummaryRow>,
    /// Trials of the chain's locating budget spent so far.
    trials_spent: u64,
}

/// A segment run from its own warm-up.
struct Speculative {
    /// The end of its last warm-up run (at its predecessor's last ω).
    entry: Option<JoinPoint>,
    jobs: Vec<JobRun>,
}

/// One chain's resolution: the next segment to resolve, the true state before it, and the
/// segments run but not yet resolved.
struct Line {
    next: u64,
    before: ChainEnd,
    busy: bool,
    ready: BTreeMap<u64, Speculative>,
}

/// Counts of how joins went, for the log.
#[derive(Debug, Default)]
pub struct JoinStats {
    /// Segments after the first of their chain that were resolved.
    pub segments: AtomicU64,
    /// Of those, the ones that joined after their warm-up (no job re-run).
    pub joined: AtomicU64,
    /// Jobs re-run from the chain's true state.
    pub rerun_jobs: AtomicU64,
    /// Join checks that failed with final states within [`NEAR_MISS`] of each other.
    pub near_misses: AtomicU64,
}

/// The chains of one run (see the module documentation).
pub struct Chains<'a> {
    plan: &'a Plan,
    lines: HashMap<u64, Mutex<Line>>,
    /// Committed units run again only for the state they leave the chain in (rows not sent).
    replay: HashSet<u64>,
    /// How the joins went.
    pub stats: JoinStats,
    /// What locating the bifurcations cost.
    pub locate: LocateStats,
}

fn lock(line: &Mutex<Line>) -> MutexGuard<'_, Line> {
    line.lock().unwrap_or_else(|e| e.into_inner())
}

impl<'a> Chains<'a> {
    /// The chains of the chain units among `todo` (which holds `replay`).
    pub fn new(plan: &'a Plan, todo: &[u64], replay: &BTreeSet<u64>) -> Chains<'a> {
        let mut lines: HashMap<u64, Line> = HashMap::new();
        for seg in todo.iter().filter_map(|&id| plan.segment(id)) {
            let line = lines.entry(seg.line).or_insert(Line {
                next: seg.index,
                before: ChainEnd::default(),
                busy: false,
                ready: BTreeMap::new(),
            });
            line.next = line.next.min(seg.index);
        }
        Chains {
            plan,
            lines: lines.into_iter().map(|(k, v)| (k, Mutex::new(v))).collect(),
            replay: replay.iter().copied().collect(),
            stats: JoinStats::default(),
            locate: LocateStats::default(),
        }
    }

    /// Runs chain unit `unit` (segment `seg`) from its warm-up, then resolves, in chain order,
    /// whatever of its chain is ready, sending the rows of each resolved unit to `tx` (not
    /// those of replayed units). `stop` ends the resolution early (interrupt, writer failure):
    /// what is not sent is run again on `--resume`.
    pub fn run(
        &self,
        unit: &WorkUnit,
        seg: Segment,
        ws: &mut Workspace,
        cfg: &ResponseConfig,
        tx: &SyncSender<UnitResult>,
        stop: &dyn Fn() -> bool,
    ) {
        let Some(line) = self.lines.get(&seg.line) else { return };
        let spec = self.speculate(unit, ws, cfg);
        let mut g = lock(line);
        g.ready.insert(seg.index, spec);
        if g.busy {
            return;
        }
        g.busy = true;
        loop {
            let index = g.next;
            let Some(spec) = g.ready.remove(&index) else {
                g.busy = false;
                return;
            };
            let before = std::mem::take(&mut g.before);
            drop(g);
            if stop() {
                return;
            }
            let Some(u) = self.plan.unit(seg.unit_of(index)) else { return };
            let runs = self.resolve(&u, index, spec, &before, ws, cfg);
            let replayed = self.replay.contains(&u.unit_id);
            let pairs = chain_pairs(
                before.last.as_ref().map(|r| (r, before.next.as_ref())),
                runs.iter().map(|r| (&r.row, r.next.as_ref())),
            );
            let line_jobs: u64 =
                (0..seg.count).filter_map(|i| self.plan.unit_len(seg.unit_of(i))).sum();
            let budget = chain_budget(line_jobs).saturating_sub(before.trials_spent);
            let (bifurcations, spent) =
                locate_pairs(self.plan, pairs, cfg, &self.locate, budget, !replayed);
            let trials_spent = before.trials_spent + spent;
            let after = match runs.last() {
                Some(r) => ChainEnd {
                    next: r.next,
                    neighbours: r.neighbours.clone(),
                    end: r.end.clone(),
                    last: Some(r.row.clone()),
                    trials_spent,
                },
                None => ChainEnd { trials_spent, ..before },
            };
            if !replayed {
                let mut result = unit_result(self.plan, u.unit_id, runs);
                result.side.bifurcations = bifurcations;
                let _ = tx.send(result);
            }
            g = lock(line);
            g.next = index + 1;
            g.before = after;
        }
    }

    /// The unit's warm-up and jobs in chain order, each job from the one before.
    fn speculate(&self, unit: &WorkUnit, ws: &mut Workspace, cfg: &ResponseConfig) -> Speculative {
        let (mut state, entry) = warm_up(self.plan, unit, ws, cfg);
        let mut jobs = Vec::with_capacity(unit.jobs.len());
        let mut neighbours = Vec::new();
        for job in unit.jobs.iter().filter_map(|&id| self.plan.job(id)) {
            let r = run_job(self.plan, unit, &job, state.as_ref(), &neighbours, ws, cfg);
            (state, neighbours) = (r.next, r.neighbours.clone());
            jobs.push(r);
        }
        Speculative { entry, jobs }
    }

    /// The unit's runs as the unbroken chain gives them, from the true chain state `before`.
    fn resolve(
        &self,
        unit: &WorkUnit,
        index: u64,
        mut spec: Speculative,
        before: &ChainEnd,
        ws: &mut Workspace,
        cfg: &ResponseConfig,
    ) -> Vec<JobRun> {
        if index == 0 {
            return spec.jobs;
        }
        self.stats.segments.fetch_add(1, Ordering::Relaxed);
        // The segment's first job ran without further starts from a neighbour: it joins only
        // when the chain's job before it handed over none either.
        if before.neighbours.is_empty()
            && joined(before.end.as_ref(), spec.entry.as_ref(), &self.stats)
        {
            self.stats.joined.fetch_add(1, Ordering::Relaxed);
            return spec.jobs;
        }
        let mut runs = Vec::with_capacity(spec.jobs.len());
        let (mut state, mut neighbours) = (before.next, before.neighbours.clone());
        for (i, job) in unit.jobs.iter().filter_map(|&id| self.plan.job(id)).enumerate() {
            let r = run_job(self.plan, unit, &job, state.as_ref(), &neighbours, ws, cfg);
            self.stats.rerun_jobs.fetch_add(1, Ordering::Relaxed);
            (state, neighbours) = (r.next, r.neighbours.clone());
            let own = spec.jobs.get(i);
            // Rejoined: the next job gets the very starts the segment's own run gave it.
            let rejoined = own.is_some_and(|s| s.neighbours == r.neighbours)
                && joined(r.end.as_ref(), own.and_then(|s| s.end.as_ref()), &self.stats);
            runs.push(r);
            if rejoined {
                runs.extend(spec.jobs.drain(i + 1..));
                break;
            }
        }
        runs
    }
}

/// The committed chain units of `units` to run again, rows not re-sent, because a later segment
/// of their chain is still to run and joins their final state: every committed segment before
/// the last uncommitted one of its chain. Empty for a fresh run and for independent units.
pub fn replay_units(plan: &Plan, units: &[u64], committed: &BTreeSet<u64>) -> BTreeSet<u64> {
    let mut last_open: HashMap<u64, u64> = HashMap::new();
    for seg in units.iter().filter(|id| !committed.contains(id)).filter_map(|&id| plan.segment(id))
    {
        let e = last_open.entry(seg.line).or_insert(seg.index);
        *e = (*e).max(seg.index);
    }
    units
        .iter()
        .copied()
        .filter(|id| committed.contains(id))
        .filter(|&id| {
            plan.segment(id)
                .is_some_and(|s| last_open.get(&s.line).is_some_and(|&open| s.index < open))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(period: u32, extent: f64, x: f64) -> JoinPoint {
        let mut state = State::zeros();
        state[5] = x;
        JoinPoint { period, extent, state }
    }

    #[test]
    fn joins_need_the_same_period_and_the_same_state_to_the_bit() {
        let a = point(2, 4.0, 1.0);
        assert!(a.joins(&point(2, 4.0, 1.0)));
        let next = point(2, 4.0, f64::from_bits(1.0f64.to_bits() + 1));
        assert!(!a.joins(&next), "one ulp apart");
        assert!(a.near(&next) && a.near(&point(2, 4.0, 1.0 + 3e-9)));
        assert!(!a.near(&point(2, 4.0, 1.0 + 5e-9)), "beyond 1e-9 of the extent 4");
        assert!(!a.joins(&point(1, 4.0, 1.0)) && !a.near(&point(1, 4.0, 1.0)), "another period");
        let stats = JoinStats::default();
        assert!(joined(Some(&a), Some(&a), &stats));
        assert!(!joined(Some(&a), Some(&next), &stats));
        assert_eq!(stats.near_misses.load(Ordering::Relaxed), 1);
        assert!(!joined(Some(&a), None, &stats) && !joined(None, Some(&a), &stats));
        assert!(!joined(None, None, &stats));
    }

    #[test]
    fn replay_covers_the_committed_segments_before_an_open_one() {
        let text = "name = \"r\"\n[grid]\nomega = { start = 1.0, stop = 2.0, count = 10 }\n\
                    backlash = [1.0, 2.0]\ndirection = \"up\"\n[plan]\nsegment_length = 3\n";
        let plan = facegear_planner::plan_from_str(text, "r.toml", std::path::Path::new("."))
            .expect("plan");
        // Two lines of 4 segments: units 0..4 and 4..8.
        assert_eq!(plan.unit_count(), 8);
        let units: Vec<u64> = (0..8).collect();
        // Line 0: 0, 1 committed, 2, 3 open; line 1 complete.
        let committed: BTreeSet<u64> = [0, 1, 4, 5, 6, 7].into_iter().collect();
        let replay = replay_units(&plan, &units, &committed);
        assert_eq!(replay.into_iter().collect::<Vec<_>>(), vec![0, 1]);
        assert!(replay_units(&plan, &units, &BTreeSet::new()).is_empty());
    }
}
