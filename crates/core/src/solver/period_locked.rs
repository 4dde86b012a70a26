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
//!
//! Here: the settings, the type, stops and `advance`; `grid` anchors the grid and builds the
//! forcing table, `crossing_step` cuts a step at a surface. Tests in `period_locked_tests.rs`.

// `!(x > 0.0)` and friends are deliberate: they send NaN down the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod crossing_step;
mod grid;

use self::grid::Grid;
use super::crossing::{Crossing, Hermite, SEED_DELTA};
use super::tableau::{scheme_step, scheme_step_tabulated, Stages, StepSpan, MAX_STAGES};
use super::{SolveError, Solver, SolverStats, StepObserver};
use crate::system::{ForcedSystem, Forcing, Region, Vector};

pub use super::tableau::Scheme;

/// Settings of the period-locked integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodLockedConfig {
    /// Grid steps per forcing period `T` (default 256, as in docs/model.md's reference runs), when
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
/// `a` and `b` agree to rounding (a few ulps of the larger of `|a|` and `scale`).
#[inline(always)]
fn same_time(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= 8.0 * f64::EPSILON * a.abs().max(scale)
}

/// Start of the last accepted step (time, state, slope): the Hermite interpolant of a step
/// that passes a stop (`dense_stops`).
#[derive(Debug, Clone, Copy)]
struct StepStart<const N: usize> {
    t: f64,
    x: Vector<N>,
    f: Vector<N>,
}

/// A stop off the grid trajectory: its time and state.
#[derive(Debug, Clone, Copy)]
struct OffGrid<const N: usize> {
    t: f64,
    x: Vector<N>,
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
    /// Region whose field is integrated from `t` on (set from the state when the grid is
    /// anchored after a reset).
    region: Region,
    /// The grid, anchored on the first advance after a reset (`None` until then).
    grid: Option<Grid>,
    /// Index of the last grid point passed: `t0 + j h ≤ t < t0 + (j + 1) h`.
    j: u64,
    /// `j mod n`: the row of the forcing table (kept beside `j`, no division per step).
    j_phase: usize,
    /// `f(t, x)` in `region`, reused by every trial step from `(t, x)` (`None`: not evaluated).
    k1: Option<Vector<N>>,
    /// Start of the last accepted step when a stop may be interpolated in it (`dense_stops`).
    prev: Option<StepStart<N>>,
    /// The last stop, when it is off the grid trajectory.
    off_grid: Option<OffGrid<N>>,
    /// End of the last step reported to an observer.
    t_reported: f64,
    /// Trial step end state and the crossing search's state on the far side of the surface.
    trial: Vector<N>,
    x_past: Vector<N>,
    w: Stages<N>,
    stats: SolverStats,
    stalled: u32,
    /// Recent error of the Hermite crossing guess (fraction of the step), for the bracket the
    /// higher-order schemes put around it: their long steps make the guess 1e-5 – 1e-2 off.
    seed_error: f64,
    /// The system's [`ForcedSystem::forcing`] at the stages' phases of one period (empty when
    /// the system has none, see [`Grid`]).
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
            grid: None,
            j: 0,
            j_phase: 0,
            k1: None,
            prev: None,
            off_grid: None,
            t_reported: 0.0,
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
        self.grid.map(|g| g.n as u32)
    }

    /// Region whose field the solver integrates next.
    pub fn region(&self) -> Region {
        self.region
    }

    /// Remembers the point the accepted step from `(t, x)` with slope `k1` starts from (for
    /// `dense_stops`).
    #[inline(always)]
    fn keep_prev(&mut self, k1: &Vector<N>) {
        self.prev = Some(StepStart { t: self.t, x: self.x, f: *k1 });
    }

    /// `k1 = f(t, x)`, evaluated once per trajectory point: from the forcing table when `t` is
    /// a grid point.
    #[inline]
    fn k1<S: ForcedSystem<N>>(&mut self, sys: &S) -> Vector<N> {
        if let Some(k1) = self.k1 {
            return k1;
        }
        let phase = match self.grid {
            Some(g) if !self.table.is_empty() && same_time(self.t, g.point(self.j), g.h) => {
                Some(self.j_phase)
            }
            _ => None,
        };
        let (t, x) = (self.t, self.x);
        let k1 = self.slope(sys, t, &x, phase);
        self.k1 = Some(k1);
        k1
    }

    /// `f(target, trial)` in `region`, evaluated exactly as [`Self::k1`] evaluates the next
    /// step's `k1` once the step to the grid point `target` is accepted.
    #[inline]
    fn end_slope<S: ForcedSystem<N>>(&mut self, sys: &S, grid: Grid, target: f64) -> Vector<N> {
        let phase = (!self.table.is_empty()).then(|| {
            if self.j_phase + 1 == grid.n {
                0
            } else {
                self.j_phase + 1
            }
        });
        let trial = self.trial;
        self.slope(sys, target, &trial, phase)
    }

    /// `f(t, x)` in `region`: with the forcing of the table's row at grid phase `phase` when
    /// `t` is that grid point, else evaluated. One evaluation.
    #[inline]
    fn slope<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        t: f64,
        x: &Vector<N>,
        phase: Option<usize>,
    ) -> Vector<N> {
        let mut f = Vector::<N>::zeros();
        match phase {
            Some(p) => {
                let row = p * self.config.scheme.columns().len();
                sys.rhs_forced(t, &self.table[row], x, self.region, &mut f);
            }
            None => sys.rhs(t, x, self.region, &mut f),
        }
        self.stats.rhs_evals += 1;
        f
    }

    /// The stop `t_end` inside the last accepted step `prev .. t`, by cubic Hermite
    /// interpolation of its ends and slopes (the slope at `t` is the next step's `k1`).
    fn interpolate_stop<S: ForcedSystem<N>>(&mut self, sys: &S, prev: StepStart<N>, t_end: f64) {
        let k1 = self.k1(sys);
        let h = self.t - prev.t;
        let th = ((t_end - prev.t) / h).clamp(0.0, 1.0);
        let step = Hermite { x0: &prev.x, f0: &prev.f, x1: &self.x, f1: &k1, h };
        self.off_grid = Some(OffGrid { t: t_end, x: step.at(th) });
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

    /// Moves the grid trajectory to the grid point `target` (state in `trial`) after an
    /// accepted step in `step_region`, continuing in `region_after`.
    #[inline(always)]
    fn step_to_grid_point<O: StepObserver<N>>(
        &mut self,
        target: f64,
        step_region: Region,
        region_after: Region,
        n: usize,
        observer: &mut O,
    ) {
        self.t = target;
        self.x = self.trial;
        self.j += 1;
        self.j_phase += 1;
        if self.j_phase == n {
            self.j_phase = 0;
        }
        self.k1 = None;
        self.off_grid = None;
        Self::report(observer, &mut self.t_reported, target, &self.x, step_region);
        self.region = region_after;
    }

    /// Ends an advance with a side step to the off-grid stop `t_end` (state in `trial`); a side
    /// step that ended exactly on a surface makes the stop a trajectory point.
    fn side_stop<O: StepObserver<N>>(
        &mut self,
        t_end: f64,
        step_region: Region,
        region_after: Region,
        observer: &mut O,
    ) {
        let stop = OffGrid { t: t_end, x: self.trial };
        Self::report(observer, &mut self.t_reported, t_end, &stop.x, step_region);
        self.off_grid = Some(stop);
        if region_after != step_region {
            self.t = t_end;
            self.x = stop.x;
            self.off_grid = None;
            self.k1 = None;
            self.region = region_after;
        }
    }
}

impl<const N: usize> Solver<N> for PeriodLocked<N> {
    fn reset(&mut self, t0: f64, x0: &Vector<N>) {
        self.t = t0;
        self.x = *x0;
        self.grid = None;
        self.j = 0;
        self.j_phase = 0;
        self.k1 = None;
        self.off_grid = None;
        self.prev = None;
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
        let grid = self.start(sys)?;
        let h = grid.h;
        // A stop this close to a grid point is taken as that grid point.
        let snap = 1e-9 * h;
        let dense = self.config.dense_stops;
        let scheme = self.config.scheme;
        let columns = scheme.columns().len();
        let evals = scheme.stages() as u64 - 1;
        loop {
            if dense && t_end <= self.t {
                if let Some(prev) = self.prev {
                    // The last step passed the stop: interpolate it (or it ended there).
                    if t_end >= self.t - snap {
                        self.off_grid = None;
                    } else {
                        self.interpolate_stop(sys, prev, t_end);
                    }
                    return Ok(());
                }
            }
            let next_grid = grid.point(self.j + 1);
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
            // `k1` does whenever the step starts on a grid point, whatever its end.
            let phase = if !self.table.is_empty()
                && on_grid
                && same_time(target, next_grid, h)
                && same_time(self.t, grid.point(self.j), h)
            {
                Some(self.j_phase * columns)
            } else {
                None
            };
            let k1 = self.k1(sys);
            let step =
                StepSpan { t0: self.t, t1: target, x: &self.x, k1: &k1, region: self.region };
            match phase {
                Some(m) => {
                    let row = &self.table[m..=m + columns];
                    scheme_step_tabulated(scheme, sys, step, row, &mut self.w, &mut self.trial)
                }
                None => scheme_step(scheme, sys, step, &mut self.w, &mut self.trial),
            }
            self.stats.rhs_evals += evals;
            if !super::all_finite(&self.trial) {
                return Err(SolveError::NonFinite { t: self.t });
            }
            let step_region = self.region;
            let mut region_after = step_region;
            let to = sys.region(&self.trial);
            let mut end_slope = None;
            if to != step_region {
                match self.cross(sys, target, to, &k1, observer) {
                    Crossing::Handled | Crossing::Retry => continue,
                    Crossing::AcceptThen(r) => region_after = r,
                }
            } else if on_grid {
                // Both ends in one region: a surface crossed and crossed back inside the step
                // shows in the interpolant whose end slope is the next step's `k1` (no extra
                // evaluation).
                let f1 = self.end_slope(sys, grid, target);
                end_slope = Some(f1);
                let h_step = target - self.t;
                if let Some((_, th)) =
                    sys.excursion(&self.x, &k1, &self.trial, &f1, h_step, step_region)
                {
                    if self.dip(sys, target, th, &k1, observer) {
                        continue;
                    }
                }
            }
            self.stalled = 0;
            self.stats.steps += 1;
            if !on_grid {
                self.side_stop(t_end, step_region, region_after, observer);
                return Ok(());
            }
            // Only a step that passes the stop is interpolated in (a crossing step always
            // keeps its start: `cross`).
            if dense && target > t_end {
                self.keep_prev(&k1);
            } else {
                self.prev = None;
            }
            self.step_to_grid_point(target, step_region, region_after, grid.n, observer);
            self.k1 = end_slope;
            if reached {
                return Ok(());
            }
            if dense && t_end < target {
                if let Some(prev) = self.prev {
                    self.interpolate_stop(sys, prev, t_end);
                }
                return Ok(());
            }
        }
    }

    fn time(&self) -> f64 {
        self.off_grid.map_or(self.t, |s| s.t)
    }

    fn state(&self) -> &Vector<N> {
        match &self.off_grid {
            Some(s) => &s.x,
            None => &self.x,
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
