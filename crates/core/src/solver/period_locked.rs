//! Period-locked explicit Runge–Kutta ([`PeriodLocked`], its formula a [`Scheme`]: RK4, RK6,
//! RK8) with exact stops on switching surfaces.
//!
//! The grid is `t0 + j h`, `h = T / n` (`j` an integer counter: no drift), so the Poincaré
//! section `τ = kT` lands on grid points. A step that changes region is cut at the crossing
//! (located through [`super::crossing`]) and continued with the new region's field: every step
//! integrates one smooth field and the formula keeps its order across the dead-zone kinks.
//!
//! The grid trajectory (grid and crossing points) is the state. A stop between grid points is a
//! side step from it, or with [`PeriodLockedConfig::dense_stops`] the cubic Hermite interpolant of
//! the step that passes it; either way the grid trajectory, and so every result at a grid
//! point, does not depend on how a span is cut into `advance` calls. A stop within `1e-9 h` of a
//! grid point is that grid point. Whole grid steps take the excitation from a table built once
//! per grid ([`ForcedSystem::forcing`] at the stages' phases of one period).
//!
//! The higher-order schemes place a crossing in two sub-steps (Hermite guess, then a Hermite
//! refinement exact at the guess) to `1e-6` of a step, the bracketing search as fallback; RK4
//! brackets to `1e-10`. Regions are compared at step ends only: a contact that begins and ends
//! inside one step is not seen. A state held on a surface (a sliding mode) is stepped across
//! after a few zero-length switches, with an error of the order of the step.

// `!(x > 0.0)` and friends are deliberate: they send NaN down the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::crossing::{
    seeded_illinois, Bracket, Crossing, Hermite, MAX_STALLED, ROOT_TOL, ROOT_TOL_HIGH, SEED_DELTA,
    STALL_FRACTION,
};
use super::tableau::{scheme_step, scheme_step_tabulated, Stages, MAX_STAGES};
use super::{SolveError, Solver, SolverStats, StepObserver};
use crate::system::{ForcedSystem, Forcing, Region, Vector};

pub use super::tableau::Scheme;

/// Settings of the period-locked integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodLockedConfig {
    /// Grid steps per forcing period `T` (default 256, as in MODEL.md's reference runs), when
    /// `max_step` is `None`.
    pub steps_per_period: u32,
    /// `Some(h)`: the steps per period follow the period instead, the fewest that keep the step
    /// at most `h`. One accuracy across a frequency sweep: RK4's error goes with `h⁴`, and a
    /// fixed count per period makes low `ω_h` coarse.
    pub max_step: Option<f64>,
    /// Stops off the grid by cubic Hermite interpolation of the step that passes them (`true`),
    /// instead of a side step (`false`, the default). Interpolated stops cost no evaluation and
    /// let the sample count per period differ from the step count; they are accurate to
    /// `O(h⁴)` rather than the step's `O(h⁵)`, and the grid trajectory is the same either way.
    pub dense_stops: bool,
    /// Step budget since the last reset (grid steps, crossing steps and off-grid side steps).
    pub max_steps: u64,
    /// The explicit Runge–Kutta formula taken on the grid (default [`Scheme::Rk4`]).
    pub scheme: Scheme,
}

impl Default for PeriodLockedConfig {
    fn default() -> Self {
        PeriodLockedConfig {
            steps_per_period: 256,
            max_step: None,
            dense_stops: false,
            max_steps: 50_000_000,
            scheme: Scheme::Rk4,
        }
    }
}

impl PeriodLockedConfig {
    /// Grid steps per forcing period of length `period` the settings ask for (0 when they give
    /// none).
    pub fn steps_for(&self, period: f64) -> u32 {
        match self.max_step {
            None => self.steps_per_period,
            Some(h) => steps_within(period, h),
        }
    }

    /// Grid steps per period actually taken on a system whose fastest rate is `rate`
    /// ([`ForcedSystem::fastest_rate`]): the count asked for ([`Self::steps_for`]), raised
    /// when needed to the fewest that keep `h · rate` within [`STABILITY_SAFETY`] of the
    /// scheme's [`Scheme::stability_limit`]. Beyond that an explicit step returns noise or
    /// diverges; the raise is reported ([`PeriodLocked::steps_per_period`]), never silent.
    pub fn steps_used(&self, period: f64, rate: Option<f64>) -> u32 {
        let asked = self.steps_for(period);
        match rate.filter(|r| r.is_finite() && *r > 0.0) {
            Some(r) if asked > 0 => {
                let h_stable = STABILITY_SAFETY * self.scheme.stability_limit() / r;
                asked.max(steps_within(period, h_stable))
            }
            _ => asked,
        }
    }

    /// [`Self::steps_used`] for `sys`: the count a run on `sys` takes.
    pub fn steps_for_system<const N: usize, S: ForcedSystem<N>>(&self, sys: &S) -> u32 {
        self.steps_used(sys.period(), sys.fastest_rate())
    }
}

/// The fewest steps per period of length `period` that keep the step at most `h` (0 when that
/// is not a count).
fn steps_within(period: f64, h: f64) -> u32 {
    let n = (period / h).ceil();
    if n.is_finite() && n >= 1.0 && n <= f64::from(u32::MAX) {
        n as u32
    } else {
        0
    }
}

/// Fraction of the scheme's [`Scheme::stability_limit`] that `h · rate` may use: half, so
/// that the fastest mode is not only stable but integrated with some accuracy.
pub const STABILITY_SAFETY: f64 = 0.5;

/// Largest steps per period with a forcing table (2 n + 1 entries of 32 bytes: 1 MiB); finer grids
/// evaluate the forcing at every stage.
const MAX_TABLE_STEPS: usize = 16_384;

/// Largest estimated crossing-time error (fraction of the step) at which the higher-order
/// schemes take the refined guess without bracketing it (`Rk4::refine_crossing`): `4e-7` in τ
/// at `h = 0.4`, a local error of ~`1e-13`.
const CROSS_TOL_HIGH: f64 = 1e-6;
/// `a` and `b` agree to rounding (a few ulps of the larger of `|a|` and `scale`).
#[inline(always)]
fn same_time(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= 8.0 * f64::EPSILON * a.abs().max(scale)
}

/// A period-locked explicit Runge–Kutta integrator for a [`ForcedSystem`], its formula the
/// configured [`Scheme`] (see the module documentation).
///
/// Per grid step: [`Scheme::stages`] right-hand-side evaluations and one
/// [`ForcedSystem::region`] call; each crossing adds a few sub-steps. No allocation.
#[derive(Debug, Clone)]
pub struct PeriodLocked<const N: usize> {
    config: PeriodLockedConfig,
    /// Time of the last point of the grid trajectory (grid point or crossing).
    t: f64,
    /// State at `t`.
    x: Vector<N>,
    /// Region whose field is integrated from `t` on.
    region: Region,
    /// `region` has been set from the state (done at the first advance after a reset).
    region_known: bool,
    /// Grid anchor (the reset time).
    t0: f64,
    /// Grid step `T / steps_per_period` (0 until the first advance).
    h: f64,
    /// Index of the last grid point passed: `t0 + j h ≤ t < t0 + (j + 1) h`.
    j: u64,
    /// `j mod n`: the row of the forcing table (kept beside `j`, no division per step).
    j_phase: usize,
    /// Grid steps per period (`h = T / n`) and the period they were set for, set with `h`.
    n: usize,
    period: f64,
    /// `f(t, x)` in `region`, reused by every trial step from `(t, x)`.
    k1: Vector<N>,
    k1_valid: bool,
    /// Start of the last accepted step (time, state, slope), for `dense_stops`.
    t_prev: f64,
    x_prev: Vector<N>,
    f_prev: Vector<N>,
    prev_valid: bool,
    /// The last stop, when it is off the grid trajectory (`off_grid`).
    t_out: f64,
    x_out: Vector<N>,
    off_grid: bool,
    /// End of the last step reported to an observer.
    t_reported: f64,
    /// `f` at the end of the accepted grid step, computed as the next step's `k1` would be:
    /// the end slope of the interpolant that looks for a surface crossed inside the step.
    f_end: Vector<N>,
    /// Trial step end state and the crossing search's state on the far side of the surface.
    trial: Vector<N>,
    x_past: Vector<N>,
    w: Stages<N>,
    stats: SolverStats,
    stalled: u32,
    /// Recent error of the Hermite crossing guess (fraction of the step), for the bracket the
    /// higher-order schemes put around it: their long steps make the guess 1e-5 – 1e-2 off.
    seed_error: f64,
    /// The system's [`ForcedSystem::forcing`] at the half-step phases `t0 + m h/2`,
    /// `m = 0..=2 steps_per_period` (empty when the system has none): whole grid steps take
    /// their stage forcing from here instead of evaluating it. Rebuilt when the grid is
    /// anchored (the first advance after a reset: one system between resets).
    table: Vec<Forcing>,
}

impl<const N: usize> PeriodLocked<N> {
    /// A solver with the given settings, at `t = 0`, `x = 0` until [`Solver::reset`].
    pub fn new(config: PeriodLockedConfig) -> Self {
        let z = Vector::<N>::zeros();
        PeriodLocked {
            config,
            t: 0.0,
            x: z,
            region: 0,
            region_known: false,
            t0: 0.0,
            h: 0.0,
            j: 0,
            j_phase: 0,
            n: 0,
            period: 0.0,
            k1: z,
            k1_valid: false,
            t_prev: 0.0,
            x_prev: z,
            f_prev: z,
            prev_valid: false,
            t_out: 0.0,
            x_out: z,
            off_grid: false,
            t_reported: 0.0,
            f_end: z,
            trial: z,
            x_past: z,
            w: Stages { tmp: z, ks: [z; MAX_STAGES] },
            stats: SolverStats::default(),
            stalled: 0,
            seed_error: SEED_DELTA,
            table: Vec::new(),
        }
    }

    /// Classical RK4 with `steps_per_period` grid steps per period, the other settings default.
    pub fn with_steps(steps_per_period: u32) -> Self {
        Self::new(PeriodLockedConfig { steps_per_period, ..PeriodLockedConfig::default() })
    }

    /// The settings.
    pub fn config(&self) -> &PeriodLockedConfig {
        &self.config
    }

    /// Grid steps per period of the current grid (set on the first advance after a reset;
    /// more than asked when the system's fastest rate needs it,
    /// [`PeriodLockedConfig::steps_used`]).
    pub fn steps_per_period(&self) -> Option<u32> {
        (self.h != 0.0).then_some(self.n as u32)
    }

    /// Region whose field the solver integrates next.
    pub fn region(&self) -> Region {
        self.region
    }

    /// Sets the region from the state and the grid step from the period, on the first advance.
    fn start<S: ForcedSystem<N>>(&mut self, sys: &S) -> Result<(), SolveError> {
        if !self.region_known {
            self.region = sys.region(&self.x);
            self.region_known = true;
        }
        let period = sys.period();
        if self.h != 0.0 && period == self.period {
            // The grid of this period is anchored (every advance after the first).
            return Ok(());
        }
        let n = self.config.steps_used(period, sys.fastest_rate());
        let h = period / f64::from(n);
        if !(h.is_finite() && h > 0.0) || self.t + h == self.t {
            return Err(SolveError::StepSizeTooSmall { t: self.t, h });
        }
        let mut rebuild = false;
        if h != self.h {
            // First advance, or a system with another period: anchor the grid here.
            self.t0 = self.t;
            self.j = 0;
            self.j_phase = 0;
            self.h = h;
            self.n = n as usize;
            self.period = period;
            rebuild = true;
        }
        // One system between resets (as for the cached `k1`): the table is built when the grid
        // is anchored, i.e. on the first advance after a reset.
        if rebuild {
            self.table.clear();
            if self.n <= MAX_TABLE_STEPS && sys.forcing(self.t0).is_some() {
                let columns = self.config.scheme.columns();
                for j in 0..self.n {
                    for &c in columns {
                        if let Some(f) = sys.forcing(self.t0 + (j as f64 + c) * h) {
                            self.table.push(f);
                        }
                    }
                }
                if let Some(f) = sys.forcing(self.t0 + self.n as f64 * h) {
                    self.table.push(f);
                }
                if self.table.len() != self.n * columns.len() + 1 {
                    self.table.clear();
                }
            }
        }
        Ok(())
    }

    /// Remembers the point the accepted step starts from (for `dense_stops`).
    #[inline(always)]
    fn keep_prev(&mut self) {
        self.t_prev = self.t;
        self.x_prev = self.x;
        self.f_prev = self.k1;
        self.prev_valid = true;
    }

    /// `k1 = f(t, x)` if not known, from the forcing table when `t` is a grid point.
    #[inline]
    fn ensure_k1<S: ForcedSystem<N>>(&mut self, sys: &S) {
        if self.k1_valid {
            return;
        }
        let on_grid =
            !self.table.is_empty() && same_time(self.t, self.t0 + self.j as f64 * self.h, self.h);
        if on_grid {
            let row = self.j_phase * self.config.scheme.columns().len();
            sys.rhs_forced(self.t, &self.table[row], &self.x, self.region, &mut self.k1);
        } else {
            sys.rhs(self.t, &self.x, self.region, &mut self.k1);
        }
        self.stats.rhs_evals += 1;
        self.k1_valid = true;
    }

    /// The stop `t_end` inside the last accepted step `[t_prev, t]`, by cubic Hermite
    /// interpolation of its ends and slopes (the slope at `t` is the next step's `k1`).
    fn interpolate_stop<S: ForcedSystem<N>>(&mut self, sys: &S, t_end: f64) {
        self.ensure_k1(sys);
        let h = self.t - self.t_prev;
        let th = ((t_end - self.t_prev) / h).clamp(0.0, 1.0);
        let step = Hermite { x0: &self.x_prev, f0: &self.f_prev, x1: &self.x, f1: &self.k1, h };
        self.x_out = step.at(th);
        self.t_out = t_end;
        self.off_grid = true;
    }

    #[inline]
    fn report<O: StepObserver<N>>(
        obs: &mut O,
        t_reported: &mut f64,
        t1: f64,
        x1: &Vector<N>,
        r: Region,
    ) {
        obs.on_step(t_reported.min(t1), t1, x1, r);
        *t_reported = t_reported.max(t1);
    }

    /// `f_end = f(target, trial)` in `region`, evaluated exactly as [`Self::ensure_k1`] will
    /// evaluate the next step's `k1` once the step to the grid point `target` is accepted.
    #[inline]
    fn end_slope<S: ForcedSystem<N>>(&mut self, sys: &S, target: f64) {
        if self.table.is_empty() {
            sys.rhs(target, &self.trial, self.region, &mut self.f_end);
        } else {
            let phase = if self.j_phase + 1 == self.n { 0 } else { self.j_phase + 1 };
            let row = phase * self.config.scheme.columns().len();
            sys.rhs_forced(target, &self.table[row], &self.trial, self.region, &mut self.f_end);
        }
        self.stats.rhs_evals += 1;
    }

    /// The grid step to `target` (in `trial`) has both ends in `region`, but its interpolant
    /// leaves the region at the fraction `th` of the step: a sub-step to `th` tells. When the
    /// state there is across a surface, the crossing before it is located and stepped to (as
    /// for a step that ends across) and `true` returned; otherwise the interpolant's dip was
    /// not real, `trial` is restored and the grid step stands (`false`).
    #[cold]
    fn dip<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        target: f64,
        th: f64,
        obs: &mut O,
    ) -> bool {
        let full = self.trial;
        let scheme = self.config.scheme;
        let t_mid = self.t + th * (target - self.t);
        scheme_step(
            scheme,
            sys,
            self.t,
            t_mid,
            &self.x,
            &self.k1,
            self.region,
            &mut self.w,
            &mut self.trial,
        );
        self.stats.rhs_evals += scheme.stages() as u64 - 1;
        let to = sys.region(&self.trial);
        if to == self.region || !super::all_finite(&self.trial) {
            self.trial = full;
            return false;
        }
        match self.cross(sys, t_mid, to, obs) {
            Crossing::Handled | Crossing::Retry => {}
            Crossing::AcceptThen(r) => {
                // The crossing is at the sub-step's end: that sub-step is the crossing step.
                let from = self.region;
                self.stats.steps += 1;
                self.keep_prev();
                self.t = t_mid;
                self.x = self.trial;
                Self::report(obs, &mut self.t_reported, t_mid, &self.x, from);
                self.region = r;
                self.k1_valid = false;
            }
        }
        true
    }

    /// The trial step from `(t, x)` to `target` ended in region `to != region`: locate the
    /// crossing and step to it, or decide to accept the trial step.
    #[cold]
    fn cross<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        target: f64,
        to: Region,
        obs: &mut O,
    ) -> Crossing {
        let from = self.region;
        let g0 = sys.boundary(&self.x, from, to);
        if !(g0 > 0.0) {
            // Sitting on (or past) the surface: the crossing is here, the trajectory leaves.
            if self.stalled >= MAX_STALLED {
                return Crossing::AcceptThen(to);
            }
            self.region = sys.neighbour(from, to);
            self.k1_valid = false;
            self.stats.crossings += 1;
            self.stalled += 1;
            return Crossing::Handled;
        }
        let g1 = sys.boundary(&self.trial, from, to);
        if !(g1 <= 0.0) {
            // Region and event function disagree (not a surface of this pair): resynchronise.
            return Crossing::AcceptThen(to);
        }
        let (t, s_full) = (self.t, target - self.t);
        // The slope at the trial end (in the field of `from`, as the step was taken) seeds the
        // search with the crossing of the step's Hermite interpolant.
        let mut f1 = Vector::<N>::zeros();
        sys.rhs(target, &self.trial, from, &mut f1);
        self.stats.rhs_evals += 1;
        let step = Hermite { x0: &self.x, f0: &self.k1, x1: &self.trial, f1: &f1, h: s_full };
        let guess = s_full * step.root(sys, from, to, g0, g1);
        let scheme = self.config.scheme;
        let refined = match scheme {
            Scheme::Rk4 => None,
            _ => self.refine_crossing(sys, from, to, s_full, guess, g0, g1, &f1),
        };
        let s = match refined {
            Some((s, xs)) => {
                self.x_past = xs;
                s
            }
            None => self.bracket_crossing(sys, from, to, s_full, guess, g0, g1),
        };
        let entered = sys.neighbour(from, to);
        let t_star = t + s;
        if t_star >= target {
            // The crossing is at the end of the trial step.
            self.stats.crossings += 1;
            return Crossing::AcceptThen(entered);
        }
        self.stats.steps += 1;
        self.stats.crossings += 1;
        // A crossing step of next to no length makes no progress (a state held on the surface).
        self.stalled = if s > STALL_FRACTION * s_full { 0 } else { self.stalled + 1 };
        self.keep_prev();
        self.t = t_star;
        self.x = self.x_past;
        Self::report(obs, &mut self.t_reported, t_star, &self.x, from);
        self.region = entered;
        self.k1_valid = false;
        Crossing::Handled
    }

    /// The crossing of a higher-order trial step in two sub-steps (Newton-like): a sub-step to
    /// the step's Hermite guess gives the exact state and slope there; the cubic Hermite between
    /// that point and the bracket end across the surface, exact in value and slope at the guess,
    /// puts the root within about the square of the first guess's error; a sub-step to it is
    /// the crossing. The state may lie a hair before the surface: a kink misplaced by `δ` costs
    /// `O(δ²)`, and `δ ≤ CROSS_TOL_HIGH · s_full` is checked by a secant estimate. `None` when
    /// that check fails (the bracketing search runs instead).
    #[allow(clippy::too_many_arguments)]
    fn refine_crossing<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        from: Region,
        to: Region,
        s_full: f64,
        guess: f64,
        g0: f64,
        g1: f64,
        f1: &Vector<N>,
    ) -> Option<(f64, Vector<N>)> {
        if !(guess > 0.0 && guess < s_full) {
            return None;
        }
        let scheme = self.config.scheme;
        let evals = scheme.stages() as u64 - 1;
        let t = self.t;
        let mut xg = Vector::<N>::zeros();
        scheme_step(scheme, sys, t, t + guess, &self.x, &self.k1, from, &mut self.w, &mut xg);
        let gg = sys.boundary(&xg, from, to);
        let mut fg = Vector::<N>::zeros();
        sys.rhs(t + guess, &xg, from, &mut fg);
        self.stats.rhs_evals += evals + 1;
        let s1 = if gg > 0.0 {
            let len = s_full - guess;
            let step = Hermite { x0: &xg, f0: &fg, x1: &self.trial, f1, h: len };
            guess + len * step.root(sys, from, to, gg, g1)
        } else if gg < 0.0 {
            let step = Hermite { x0: &self.x, f0: &self.k1, x1: &xg, f1: &fg, h: guess };
            guess * step.root(sys, from, to, g0, gg)
        } else if gg == 0.0 {
            return Some((guess, xg));
        } else {
            return None;
        };
        if !(s1 > 0.0 && s1 < s_full) {
            return None;
        }
        // From the guess, whose state and slope are exact, the root is `|s1 − guess|` ≈ 1e-3 of
        // a step away: one RK4 step over that (local error ~ its fifth power, ~1e-17) instead
        // of another sub-step of the scheme from the step start.
        let mut xs = Vector::<N>::zeros();
        scheme_step(Scheme::Rk4, sys, t + guess, t + s1, &xg, &fg, from, &mut self.w, &mut xs);
        self.stats.rhs_evals += 3;
        let gs = sys.boundary(&xs, from, to);
        // Secant estimate of the distance from s1 to the root.
        let error = (gs * (s1 - guess) / (gs - gg)).abs();
        (error <= CROSS_TOL_HIGH * s_full).then_some((s1, xs))
    }

    /// The crossing of a trial step by the bracketing search: [`seeded_illinois`] on
    /// `s ↦ boundary(step(x, s))` from the Hermite `guess`, to [`ROOT_TOL`] (RK4) or
    /// [`ROOT_TOL_HIGH`]; `x_past` gets the state at the returned end (past the surface).
    #[allow(clippy::too_many_arguments)]
    fn bracket_crossing<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        from: Region,
        to: Region,
        s_full: f64,
        guess: f64,
        g0: f64,
        g1: f64,
    ) -> f64 {
        self.x_past = self.trial;
        let t = self.t;
        let scheme = self.config.scheme;
        let evals = scheme.stages() as u64 - 1;
        // RK4 keeps its fixed bracket (its results stay bit-identical); the others size it from
        // the recent guess errors.
        let (delta, tol) = match scheme {
            Scheme::Rk4 => (SEED_DELTA, ROOT_TOL),
            _ => ((2.0 * self.seed_error).clamp(1e-9, 0.1), ROOT_TOL_HIGH),
        };
        let (x, k1, w, x_past, stats) =
            (&self.x, &self.k1, &mut self.w, &mut self.x_past, &mut self.stats);
        let mut xs = Vector::<N>::zeros();
        let s = seeded_illinois(
            |s| {
                scheme_step(scheme, sys, t, t + s, x, k1, from, w, &mut xs);
                stats.rhs_evals += evals;
                let g = sys.boundary(&xs, from, to);
                if !(g > 0.0) {
                    *x_past = xs;
                }
                g
            },
            Bracket { a: 0.0, ga: g0, b: s_full, gb: g1 },
            guess,
            delta * s_full,
            tol * s_full,
        );
        self.seed_error = (0.5 * self.seed_error).max(((s - guess) / s_full).abs());
        s
    }
}

impl<const N: usize> Solver<N> for PeriodLocked<N> {
    fn reset(&mut self, t0: f64, x0: &Vector<N>) {
        self.t = t0;
        self.x = *x0;
        self.region_known = false;
        self.t0 = t0;
        self.h = 0.0;
        self.j = 0;
        self.j_phase = 0;
        self.k1_valid = false;
        self.off_grid = false;
        self.prev_valid = false;
        self.t_out = t0;
        self.t_reported = t0;
        self.stats = SolverStats::default();
        self.stalled = 0;
        self.seed_error = SEED_DELTA;
    }

    fn advance<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        t_end: f64,
        observer: &mut O,
    ) -> Result<(), SolveError> {
        if !(t_end > self.time()) {
            return Ok(());
        }
        self.start(sys)?;
        let h = self.h;
        // A stop this close to a grid point is taken as that grid point.
        let snap = 1e-9 * h;
        let dense = self.config.dense_stops;
        let scheme = self.config.scheme;
        let columns = scheme.columns().len();
        let evals = scheme.stages() as u64 - 1;
        loop {
            if dense && self.prev_valid && t_end <= self.t {
                // The last step passed the stop: interpolate it (or it ended there).
                if t_end >= self.t - snap {
                    self.off_grid = false;
                } else {
                    self.interpolate_stop(sys, t_end);
                }
                return Ok(());
            }
            let next_grid = self.t0 + (self.j + 1) as f64 * h;
            // `reached`: the step ends at the stop. A stop within `snap` of a grid point is that
            // grid point (the trajectory stays on its grid, the same as without the stop).
            let (target, on_grid, reached) = if next_grid < t_end - snap {
                (next_grid, true, false)
            } else if next_grid <= t_end + snap {
                (next_grid, true, true)
            } else if dense {
                (next_grid, true, false)
            } else {
                (t_end, false, true)
            };
            if self.stats.steps >= self.config.max_steps {
                return Err(SolveError::TooManySteps {
                    t: self.time(),
                    max_steps: self.config.max_steps,
                });
            }
            // A whole grid step (from a grid point to the next) takes its forcing from the table;
            // `k1` does whenever the step starts on a grid point (`ensure_k1`), whatever its end.
            let phase = if !self.table.is_empty()
                && on_grid
                && same_time(target, next_grid, h)
                && same_time(self.t, self.t0 + self.j as f64 * h, h)
            {
                Some(self.j_phase * columns)
            } else {
                None
            };
            self.ensure_k1(sys);
            match phase {
                Some(m) => scheme_step_tabulated(
                    scheme,
                    sys,
                    self.t,
                    target,
                    &self.x,
                    &self.k1,
                    self.region,
                    &self.table[m..=m + columns],
                    &mut self.w,
                    &mut self.trial,
                ),
                None => scheme_step(
                    scheme,
                    sys,
                    self.t,
                    target,
                    &self.x,
                    &self.k1,
                    self.region,
                    &mut self.w,
                    &mut self.trial,
                ),
            }
            self.stats.rhs_evals += evals;
            if !super::all_finite(&self.trial) {
                return Err(SolveError::NonFinite { t: self.t });
            }
            let step_region = self.region;
            let mut region_after = step_region;
            let to = sys.region(&self.trial);
            let mut end_slope = false;
            if to != step_region {
                match self.cross(sys, target, to, observer) {
                    Crossing::Handled | Crossing::Retry => continue,
                    Crossing::AcceptThen(r) => region_after = r,
                }
            } else if on_grid {
                // Both ends in one region: a surface crossed and crossed back inside the step
                // shows in the interpolant whose end slope is the next step's `k1` (no extra
                // evaluation).
                self.end_slope(sys, target);
                end_slope = true;
                let h_step = target - self.t;
                if let Some((_, th)) =
                    sys.excursion(&self.x, &self.k1, &self.trial, &self.f_end, h_step, step_region)
                {
                    if self.dip(sys, target, th, observer) {
                        continue;
                    }
                }
            }
            self.stalled = 0;
            self.stats.steps += 1;
            if on_grid {
                // Only a step that passes the stop is interpolated in (a crossing step always
                // keeps its start: `cross`).
                if dense && target > t_end {
                    self.keep_prev();
                } else {
                    self.prev_valid = false;
                }
                self.t = target;
                self.x = self.trial;
                self.j += 1;
                self.j_phase += 1;
                if self.j_phase == self.n {
                    self.j_phase = 0;
                }
                if end_slope {
                    self.k1 = self.f_end;
                }
                self.k1_valid = end_slope;
                self.off_grid = false;
                Self::report(observer, &mut self.t_reported, target, &self.x, step_region);
                self.region = region_after;
                if reached {
                    return Ok(());
                }
                if dense && t_end < target {
                    self.interpolate_stop(sys, t_end);
                    return Ok(());
                }
            } else {
                self.x_out = self.trial;
                self.t_out = t_end;
                self.off_grid = true;
                Self::report(observer, &mut self.t_reported, t_end, &self.x_out, step_region);
                if region_after != step_region {
                    // The side step ended exactly on a surface: make the stop a trajectory point.
                    self.t = t_end;
                    self.x = self.x_out;
                    self.off_grid = false;
                    self.k1_valid = false;
                    self.region = region_after;
                }
                return Ok(());
            }
        }
    }

    fn time(&self) -> f64 {
        if self.off_grid {
            self.t_out
        } else {
            self.t
        }
    }

    fn state(&self) -> &Vector<N> {
        if self.off_grid {
            &self.x_out
        } else {
            &self.x
        }
    }

    fn stats(&self) -> SolverStats {
        self.stats
    }
}

/// The period-locked integrator under its first name (its default scheme is RK4).
pub type Rk4<const N: usize> = PeriodLocked<N>;
/// [`PeriodLockedConfig`] under its first name.
pub type Rk4Config = PeriodLockedConfig;

#[cfg(test)]
#[path = "period_locked_tests.rs"]
mod tests;
