//! Coexisting attractors of one operating point: several starts, equal attractors merged, and
//! basin fractions from how many starts ended on each.
//!
//! A [`Catalog`] holds the attractors found so far at one operating point, each with the full
//! [`Response`] of the start that found it. A further start ([`Catalog::run_start`]) is first
//! integrated with the plain system only, one forcing period at a time; when its section point
//! stays near one known attractor for [`MatchConfig::capture_sections`] consecutive periods it
//! is counted for that attractor and stops there (early stopping: most starts of a sweep or a
//! basin image cost a few dozen periods, not a job). A start that is not captured within the
//! transient gets the full analysis of a job (transient, window, exponent, class) from where it
//! got to, and is then either merged with a known attractor ([`Catalog::identify`]) or becomes a
//! new one.
//!
//! Equal attractors, with `scale` the length the caller gives (the face gear: its half
//! backlash or static deflection, [`crate::model::FaceGear::attractor_scale`]) and distances in
//! the max norm over all states:
//! - two `period-n` orbits are one when their cycles of `n` section points agree to
//!   `rel_tol × scale` up to a cyclic shift (the same orbit seen from another phase);
//! - two quasi-periodic or chaotic sets are one when the symmetric Hausdorff distance of their
//!   section points is below `max(rel_tol × scale, set_rel_tol × extent, 2 × coverage)`,
//!   `extent` the larger set's max-norm extent and `coverage` the larger largest
//!   nearest-neighbour distance within a set (two finite samples of one set differ by their
//!   gaps; the idea of Attractors.jl's `MatchBySSSetDistance`);
//! - every diverged start is one entry (`diverged`, the attractor at infinity), every failed
//!   start another (`unclassified`), so that the fractions add up to one;
//! - a periodic orbit and a set are never one.
//!
//! A start is captured by a periodic orbit when its section point is within `rel_tol × scale`
//! of a point of the orbit's cycle for `capture_sections` consecutive periods. Sets capture only
//! when `set_capture_sections` is given (not by default: transient chaos), a start within
//! `max(rel_tol × scale, coverage)` of a point of the set (`coverage`: the largest
//! nearest-neighbour distance among the set's points) for that many consecutive periods.
//!
//! Everything here is sequential and a function of its inputs: a catalog filled with the same
//! starts in the same order gives the same attractors, ids and counts on any thread.

pub mod tracks;

use crate::analysis::lyapunov::{Tangent, TangentState};
use crate::analysis::zero_one::SplitMix64;
use crate::analysis::ResponseClass;
use crate::continuation::Shooter;
use crate::response::{run_response_with, Response, ResponseConfig, ResponseWorkspace};
use crate::solver::{NoObserver, Solver};
use crate::system::{ForcedSystem, Vector};

/// How attractors are told apart and when a start is captured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchConfig {
    /// Periodic cycles (and the capture radius of an orbit) agree to `rel_tol × scale`
    /// (default 1e-2).
    pub rel_tol: f64,
    /// Two quasi-periodic or chaotic sets are one below this fraction of their extent
    /// (Hausdorff distance; default 0.1).
    pub set_rel_tol: f64,
    /// Consecutive periods near one periodic orbit that capture a start (default 16).
    pub capture_sections: u32,
    /// Consecutive periods near one quasi-periodic or chaotic set that capture a start;
    /// `None` (the default): a set never captures, and a start that approaches one gets the
    /// full analysis with the job's settling rules. Measured on the default face gear near
    /// ω_h = 1.2675: starts that wandered through a chaotic set's region for 256 periods
    /// still settled on a period-2 orbit afterwards (transient chaos), so any count would
    /// miscount them.
    pub set_capture_sections: Option<u32>,
    /// Longest plain run of a start before it gets the full analysis; `None`: the transient
    /// of the [`ResponseConfig`] in use.
    pub capture_periods: Option<u32>,
}

impl Default for MatchConfig {
    fn default() -> Self {
        MatchConfig {
            rel_tol: 1e-2,
            set_rel_tol: 0.1,
            capture_sections: 16,
            set_capture_sections: None,
            capture_periods: None,
        }
    }
}

/// Longest period whose cycle [`Catalog::refine`] refines (a Newton iteration costs `12 n`
/// tangent periods).
pub const REFINE_MAX_PERIOD: u32 = 8;
/// Newton's tolerance on `|Pⁿ(x) − x| / (1 + |x|)` in [`Catalog::refine`].
pub const REFINE_NEWTON_TOL: f64 = 1e-10;
/// Newton iterations at most in [`Catalog::refine`].
pub const REFINE_NEWTON_ITER: u32 = 8;

/// What kind of set an attractor is, for matching.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A `period-n` orbit.
    Periodic(u32),
    /// A quasi-periodic or chaotic set.
    Set,
    /// Every start that diverged.
    Diverged,
    /// Every start whose run failed.
    Failed,
}

impl Kind {
    /// The kind of a response.
    pub fn of<const N: usize>(r: &Response<N>) -> Kind {
        match (r.status.as_str(), r.class) {
            ("failed", _) => Kind::Failed,
            ("diverged", _) | (_, ResponseClass::Diverged) => Kind::Diverged,
            (_, ResponseClass::Periodic(n)) => Kind::Periodic(n),
            _ => Kind::Set,
        }
    }
}

/// One attractor of a catalog.
#[derive(Debug, Clone)]
pub struct Attractor<const N: usize> {
    /// Its kind.
    pub kind: Kind,
    /// The full response of the start that found it.
    pub response: Response<N>,
    /// The section points it is matched by: one cycle of a periodic orbit, the whole window of
    /// a set, none for the diverged and failed entries.
    pub points: Vec<Vector<N>>,
    /// Max-norm extent of `points`.
    pub extent: f64,
    /// Largest nearest-neighbour distance among `points` (0 for one point).
    pub coverage: f64,
    /// How many starts ended on it.
    pub starts: u32,
    /// Index (in run order) of the start that found it.
    pub first_start: u32,
}

impl<const N: usize> Attractor<N> {
    fn new(response: Response<N>, first_start: u32, cycle: Option<Vec<Vector<N>>>) -> Attractor<N> {
        let kind = Kind::of(&response);
        let points: Vec<Vector<N>> = match (kind, cycle) {
            (Kind::Periodic(n), Some(c)) if c.len() == n as usize => c,
            (Kind::Periodic(n), _) => response.poincare.iter().take(n as usize).copied().collect(),
            (Kind::Set, _) => response.poincare.clone(),
            (Kind::Diverged | Kind::Failed, _) => Vec::new(),
        };
        let extent = extent(&points);
        let coverage = coverage(&points);
        Attractor { kind, response, points, extent, coverage, starts: 1, first_start }
    }
}

/// Where a start ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fate {
    /// The attractor's index in the catalog.
    pub attractor: usize,
    /// Captured early (plain periods run), or `None` when it got the full analysis.
    pub captured_after: Option<u32>,
    /// It found a new attractor.
    pub new: bool,
}

/// The attractors found at one operating point.
#[derive(Debug, Clone)]
pub struct Catalog<const N: usize> {
    scale: f64,
    cfg: MatchConfig,
    attractors: Vec<Attractor<N>>,
    starts: u32,
}

impl<const N: usize> Catalog<N> {
    /// An empty catalog; `scale` is the length distances are measured against (> 0).
    pub fn new(scale: f64, cfg: MatchConfig) -> Catalog<N> {
        let scale = if scale.is_finite() && scale > 0.0 { scale } else { 1.0 };
        Catalog { scale, cfg, attractors: Vec::new(), starts: 0 }
    }

    /// The attractors, in the order they were found.
    pub fn attractors(&self) -> &[Attractor<N>] {
        &self.attractors
    }

    /// Starts counted so far.
    pub fn starts(&self) -> u32 {
        self.starts
    }

    /// The fraction of the starts that ended on attractor `i`.
    pub fn basin_fraction(&self, i: usize) -> f64 {
        match self.attractors.get(i) {
            Some(a) if self.starts > 0 => f64::from(a.starts) / f64::from(self.starts),
            _ => 0.0,
        }
    }

    /// The known attractor `r` is on, if any (the rules of the module documentation).
    pub fn identify(&self, r: &Response<N>) -> Option<usize> {
        self.identify_with(r, None)
    }

    /// [`Self::identify`], a periodic response compared by its refined `cycle` when given.
    fn identify_with(&self, r: &Response<N>, cycle: Option<&[Vector<N>]>) -> Option<usize> {
        let probe = Attractor::new(r.clone(), 0, cycle.map(<[_]>::to_vec));
        self.attractors.iter().position(|a| self.same(a, &probe))
    }

    /// Counts a start that ended with response `r`: merged with the attractor it is on, or
    /// added as a new one. Returns the attractor's index and whether it is new.
    pub fn add(&mut self, r: Response<N>) -> (usize, bool) {
        self.add_with(r, None)
    }

    /// [`Self::add`] for a response whose periodic orbit is first refined by Newton's method
    /// ([`Self::refine`]): how the usual start of a job enters its catalog.
    pub fn add_refined<const M: usize, S, P, T>(
        &mut self,
        sys: &S,
        plain: &P,
        tangent: &T,
        r: Response<N>,
    ) -> (usize, bool)
    where
        S: ForcedSystem<N>,
        P: Solver<N> + Clone,
        T: Solver<M> + Clone,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        let cycle = self.refine(sys, plain, tangent, &r);
        self.add_with(r, cycle)
    }

    fn add_with(&mut self, r: Response<N>, cycle: Option<Vec<Vector<N>>>) -> (usize, bool) {
        let start = self.starts;
        self.starts += 1;
        let probe = Attractor::new(r, start, cycle);
        match self.attractors.iter().position(|a| self.same(a, &probe)) {
            Some(i) => {
                self.attractors[i].starts += 1;
                (i, false)
            }
            None => {
                self.attractors.push(probe);
                (self.attractors.len() - 1, true)
            }
        }
    }

    /// The exact cycle of a `period-n` response (`n ≤` [`REFINE_MAX_PERIOD`]): Newton's method
    /// on `Pⁿ(x) − x` from its first section point ([`crate::continuation::Shooter::newton`],
    /// on copies of the solvers), then the `n` section points of the fixed point's orbit.
    /// `None` when the response is not such an orbit, Newton fails, or the fixed point is not
    /// the orbit the response was approaching: farther than `set_rel_tol × scale` from its
    /// first section point, or not attracting (a multiplier of modulus ≥ 1). A slowly attracting orbit (a
    /// multiplier near the unit circle, next to a bifurcation) ends its window still short of
    /// its cycle, by more than the tolerance from one start to the next; its refined cycle does
    /// not, so that it is found once.
    pub fn refine<const M: usize, S, P, T>(
        &self,
        sys: &S,
        plain: &P,
        tangent: &T,
        r: &Response<N>,
    ) -> Option<Vec<Vector<N>>>
    where
        S: ForcedSystem<N>,
        P: Solver<N> + Clone,
        T: Solver<M> + Clone,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        let Kind::Periodic(n) = Kind::of(r) else { return None };
        if n == 0 || n > REFINE_MAX_PERIOD {
            return None;
        }
        let x0 = *r.poincare.first()?;
        let mut shooter = Shooter::new(plain.clone(), tangent.clone());
        let (x, m) = shooter.newton(sys, &x0, n, REFINE_NEWTON_TOL, REFINE_NEWTON_ITER).ok()?;
        // The orbit the start was approaching: near it, and attracting.
        let phi = nalgebra::DMatrix::from_iterator(N, N, m.monodromy.iter().copied());
        let radius = phi.complex_eigenvalues().iter().map(|c| c.norm()).fold(0.0, f64::max);
        if (x - x0).amax() > self.cfg.set_rel_tol * self.scale
            || radius.partial_cmp(&1.0) != Some(std::cmp::Ordering::Less)
        {
            return None;
        }
        let mut cycle = Vec::with_capacity(n as usize);
        cycle.push(x);
        for _ in 1..n {
            let next = shooter.map(sys, cycle.last()?, 1).ok()?;
            cycle.push(next);
        }
        Some(cycle)
    }

    /// Counts one more start for attractor `i` (a capture decided elsewhere).
    pub fn count(&mut self, i: usize) {
        if let Some(a) = self.attractors.get_mut(i) {
            a.starts += 1;
            self.starts += 1;
        }
    }

    fn same(&self, a: &Attractor<N>, b: &Attractor<N>) -> bool {
        let tol = self.cfg.rel_tol * self.scale;
        match (a.kind, b.kind) {
            (Kind::Diverged, Kind::Diverged) | (Kind::Failed, Kind::Failed) => true,
            (Kind::Periodic(n), Kind::Periodic(m)) => {
                n == m && cyclic_match(&a.points, &b.points, tol)
            }
            (Kind::Set, Kind::Set) => {
                // Two finite samples of one set are as far apart as the gaps in them: never
                // below twice the larger coverage.
                let set_tol = tol
                    .max(self.cfg.set_rel_tol * a.extent.max(b.extent))
                    .max(2.0 * a.coverage.max(b.coverage));
                hausdorff(&a.points, &b.points) <= set_tol
            }
            _ => false,
        }
    }

    /// The attractor whose capture radius holds `p` (the nearest, relative to its radius).
    pub fn nearest(&self, p: &Vector<N>) -> Option<usize> {
        let tol = self.cfg.rel_tol * self.scale;
        let mut best: Option<(usize, f64)> = None;
        for (i, a) in self.attractors.iter().enumerate() {
            let radius = match a.kind {
                Kind::Periodic(_) => tol,
                Kind::Set => tol.max(a.coverage),
                Kind::Diverged | Kind::Failed => continue,
            };
            let d = a.points.iter().map(|q| (p - q).amax()).fold(f64::INFINITY, f64::min);
            let ratio = d / radius;
            if ratio < 1.0 && best.is_none_or(|(_, r)| ratio < r) {
                best = Some((i, ratio));
            }
        }
        best.map(|(i, _)| i)
    }

    /// Runs one start `x0` of `sys` and counts it ([`Self::classify_start`], then
    /// [`Self::record`]).
    pub fn run_start<const M: usize, S, P, T>(
        &mut self,
        sys: &S,
        plain: &mut P,
        tangent: &mut T,
        x0: &Vector<N>,
        cfg: &ResponseConfig,
        ws: &mut ResponseWorkspace,
    ) -> Fate
    where
        S: ForcedSystem<N>,
        P: Solver<N> + Clone,
        T: Solver<M> + Clone,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        let outcome = self.classify_start(sys, plain, tangent, x0, cfg, ws);
        self.record(outcome)
    }

    /// Where one start `x0` of `sys` goes, the catalog unchanged (so that many starts can be
    /// classified against one catalog in parallel and recorded afterwards in a fixed order):
    /// captured early by a known attractor, or analysed with `cfg` from where the plain run got
    /// to (the transient shortened by the periods already run, so that its total transient is
    /// the job's), first without the exponent; only a start that found a new attractor then
    /// gets the exponent, from the end of that window after `lyapunov_warmup` periods.
    /// `plain` and `tangent` are the job's solvers.
    pub fn classify_start<const M: usize, S, P, T>(
        &self,
        sys: &S,
        plain: &mut P,
        tangent: &mut T,
        x0: &Vector<N>,
        cfg: &ResponseConfig,
        ws: &mut ResponseWorkspace,
    ) -> Outcome<N>
    where
        S: ForcedSystem<N>,
        P: Solver<N> + Clone,
        T: Solver<M> + Clone,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        let budget = self.cfg.capture_periods.unwrap_or(cfg.transient_periods);
        let (x, done) = match self.capture(sys, plain, x0, budget) {
            Capture::Captured { attractor, periods } => {
                return Outcome::Captured { attractor, periods };
            }
            Capture::Running { state, periods } => (state, periods),
        };
        let mut rest = *cfg;
        rest.transient_periods =
            cfg.transient_periods.saturating_sub(done).max(cfg.lyapunov_warmup);
        // A further start only has to be told apart: its settling may extend its transient by
        // at most one more transient (total at most twice the job's), not to the job's cap.
        rest.max_transient_periods = cfg.max_transient_periods.map(|m| {
            m.saturating_sub(done)
                .min(rest.transient_periods + cfg.transient_periods)
                .max(rest.transient_periods)
        });
        // First without the tangent system (a third of the cost): enough to tell a known
        // attractor, which is all a further start needs.
        let quick = ResponseConfig { lyapunov: false, ..rest };
        let mut r = run_response_with(sys, plain, tangent, &x, &quick, ws);
        // Counted from the start `x0`: the periods of the plain run come first.
        r.transient_used += done;
        r.first_section += done;
        let plain_outcome = matches!(Kind::of(&r), Kind::Diverged | Kind::Failed);
        let cycle = if plain_outcome { None } else { self.refine(sys, plain, tangent, &r) };
        if !cfg.lyapunov || plain_outcome || self.identify_with(&r, cycle.as_deref()).is_some() {
            return Outcome::Analysed { response: Box::new(r), cycle };
        }
        // A new attractor: its exponent (and multipliers) from where that run ended, on the
        // attractor, after the tangent warm-up alone.
        let on = r.final_state;
        let warm = ResponseConfig {
            transient_periods: cfg.lyapunov_warmup,
            max_transient_periods: Some(cfg.lyapunov_warmup),
            ..*cfg
        };
        let mut full = run_response_with(sys, plain, tangent, &on, &warm, ws);
        // Its sections counted from `x0` too: `on` is that run's end.
        let before = r.transient_used + cfg.record_periods;
        full.transient_used += before;
        full.first_section += before;
        full.stats += r.stats;
        // The refined cycle stays the orbit's when the exponent run found the same period.
        let cycle = cycle.filter(|_| Kind::of(&full) == Kind::of(&r));
        Outcome::Analysed { response: Box::new(full), cycle }
    }

    /// Counts a classified start: for its captor, or merged with the attractor its response is
    /// on, or as a new attractor.
    pub fn record(&mut self, outcome: Outcome<N>) -> Fate {
        match outcome {
            Outcome::Captured { attractor, periods } => {
                self.count(attractor);
                Fate { attractor, captured_after: Some(periods), new: false }
            }
            Outcome::Analysed { response, cycle } => {
                let (attractor, new) = self.add_with(*response, cycle);
                Fate { attractor, captured_after: None, new }
            }
        }
    }

    /// The plain run of a start, one period at a time, until it is captured or `budget`
    /// periods have passed (or it diverged or failed: then it is handed on as it is, and the
    /// full analysis reports it).
    fn capture<S, P>(&self, sys: &S, plain: &mut P, x0: &Vector<N>, budget: u32) -> Capture<N>
    where
        S: ForcedSystem<N>,
        P: Solver<N>,
    {
        let period = sys.period();
        plain.reset(0.0, x0);
        let (mut current, mut run) = (None, 0u32);
        for k in 1..=budget {
            let ok = plain.advance(sys, f64::from(k) * period, &mut NoObserver).is_ok();
            let p = *plain.state();
            if !ok || sys.diverged(&p) {
                return Capture::Running { state: *x0, periods: 0 };
            }
            match self.nearest(&p) {
                Some(i) if current == Some(i) => run += 1,
                Some(i) => (current, run) = (Some(i), 1),
                None => (current, run) = (None, 0),
            }
            if let Some(i) = current {
                let needed = match self.attractors[i].kind {
                    Kind::Periodic(_) => Some(self.cfg.capture_sections),
                    _ => self.cfg.set_capture_sections,
                };
                if needed.is_some_and(|n| run >= n.max(1)) {
                    return Capture::Captured { attractor: i, periods: k };
                }
            }
        }
        Capture::Running { state: *plain.state(), periods: budget }
    }
}

/// Where a start went, before it is counted ([`Catalog::classify_start`]).
#[derive(Debug, Clone)]
pub enum Outcome<const N: usize> {
    /// Captured by attractor `attractor` after `periods` plain periods.
    Captured {
        /// Index of the captor in the catalog.
        attractor: usize,
        /// Plain periods run.
        periods: u32,
    },
    /// Not captured: the full response of the start.
    Analysed {
        /// The response.
        response: Box<Response<N>>,
        /// Its refined cycle, when periodic ([`Catalog::refine`]).
        cycle: Option<Vec<Vector<N>>>,
    },
}

enum Capture<const N: usize> {
    Captured { attractor: usize, periods: u32 },
    Running { state: Vector<N>, periods: u32 },
}

/// Max-norm extent of a point set (0 when empty).
fn extent<const N: usize>(points: &[Vector<N>]) -> f64 {
    let Some(first) = points.first() else { return 0.0 };
    let (mut lo, mut hi) = (*first, *first);
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (hi - lo).amax()
}

/// The largest nearest-neighbour distance among `points` (0 for fewer than two).
fn coverage<const N: usize>(points: &[Vector<N>]) -> f64 {
    if points.len() < 2 {
        return 0.0;
    }
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            points
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, q)| (p - q).amax())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

/// Two cycles of equal length agree to `tol` (max norm, every point) up to a cyclic shift.
fn cyclic_match<const N: usize>(a: &[Vector<N>], b: &[Vector<N>], tol: f64) -> bool {
    let n = a.len();
    n == b.len() && n > 0 && (0..n).any(|s| (0..n).all(|k| (a[k] - b[(k + s) % n]).amax() <= tol))
}

/// The symmetric Hausdorff distance of two point sets (max norm); infinite when one is empty.
pub fn hausdorff<const N: usize>(a: &[Vector<N>], b: &[Vector<N>]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return f64::INFINITY;
    }
    let directed = |from: &[Vector<N>], to: &[Vector<N>]| {
        from.iter()
            .map(|p| to.iter().map(|q| (p - q).amax()).fold(f64::INFINITY, f64::min))
            .fold(0.0, f64::max)
    };
    directed(a, b).max(directed(b, a))
}

/// Start `k` of a seeded set: `center + u ⊙ half_width`, each `u_i` uniform in `[−1, 1)`,
/// drawn from `seed` and `key` (a job id, a cell index) alone, so that the same start comes out
/// on any thread, shard or resume.
pub fn seeded_start<const N: usize>(
    center: &Vector<N>,
    half_width: &Vector<N>,
    seed: u64,
    key: u64,
    k: u32,
) -> Vector<N> {
    let mixed = SplitMix64::new(seed ^ 0x5851_f42d_4c95_7f2d).next_u64()
        ^ SplitMix64::new(key.wrapping_mul(0x2545_f491_4f6c_dd1d)).next_u64()
        ^ u64::from(k).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    let mut rng = SplitMix64::new(mixed);
    let mut x = *center;
    for (xi, w) in x.iter_mut().zip(half_width.iter()) {
        *xi += (2.0 * rng.next_f64() - 1.0) * w;
    }
    x
}

#[cfg(test)]
mod tests;
