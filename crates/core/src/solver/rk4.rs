//! Period-locked classical Runge–Kutta 4 with exact stops on switching surfaces.
//!
//! The step grid is `t0 + j h` with `h = T / steps_per_period` (`T` = [`ForcedSystem::period`],
//! `t0` the reset time, `j` an integer counter, so the grid does not drift): the Poincaré section
//! `τ = k T` of MODEL.md lands on grid points exactly. When a step changes region (the dead-zone
//! kinks `|λ| = b` of `g(λ)` in Eq. 12), the crossing is located as a root of
//! `s ↦ boundary(RK4_step(x_j, s))`, the step is cut there, and the rest of the way to the next
//! grid point is taken with the new region's field, so every step integrates one smooth field and
//! the method keeps its order 4 across the kinks.
//!
//! **Stops off the grid do not perturb the trajectory.** The grid trajectory (grid points and
//! crossing points) is the integrator's state. A stop `t_end` between two grid points is reached by
//! a shortened side step from the last trajectory point; [`Solver::time`] / [`Solver::state`] then
//! report that stop, and the next [`Solver::advance`] continues the grid trajectory from where it
//! was. The result at a grid point is therefore independent of how the span was cut into
//! `advance` calls. The observer sees consecutive, non-overlapping steps: a step that continues
//! the grid trajectory past an earlier off-grid stop is reported from that stop on.

use super::{SolveError, Solver, SolverStats, StepObserver};
use crate::system::{ForcedSystem, Region, Vector};

/// Settings of the period-locked RK4 integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rk4Config {
    /// Grid steps per forcing period `T` (default 256, as in MODEL.md's reference runs).
    pub steps_per_period: u32,
    /// Step budget since the last reset (grid steps, crossing steps and off-grid side steps).
    pub max_steps: u64,
}

impl Default for Rk4Config {
    fn default() -> Self {
        Rk4Config { steps_per_period: 256, max_steps: 50_000_000 }
    }
}

/// Relative tolerance (of the step length) of the crossing-time root search.
const ROOT_TOL: f64 = 1e-12;
/// Iteration cap of the root search (the Illinois method converges in ~10 in practice).
const ROOT_MAX_ITER: u32 = 100;
/// Zero-length region switches in a row (a state on a surface, heading back) before the solver
/// stops trusting the event function and takes the trial step as it is.
const MAX_STALLED: u32 = 4;

/// The RK4 stage vectors other than `k1` (the workspace of one step).
#[derive(Debug, Clone, Copy)]
struct Stages<const N: usize> {
    k2: Vector<N>,
    k3: Vector<N>,
    k4: Vector<N>,
    tmp: Vector<N>,
}

/// One classical RK4 step from `(t0, x)` to `t1` with the smooth field of `region`, `k1` =
/// `f(t0, x)` given (3 right-hand-side evaluations).
#[inline(always)]
fn rk4_step<const N: usize, S: ForcedSystem<N>>(
    sys: &S,
    t0: f64,
    t1: f64,
    x: &Vector<N>,
    k1: &Vector<N>,
    region: Region,
    w: &mut Stages<N>,
    out: &mut Vector<N>,
) {
    let h = t1 - t0;
    let hh = 0.5 * h;
    let tm = t0 + hh;
    w.tmp = *x + *k1 * hh;
    sys.rhs(tm, &w.tmp, region, &mut w.k2);
    w.tmp = *x + w.k2 * hh;
    sys.rhs(tm, &w.tmp, region, &mut w.k3);
    w.tmp = *x + w.k3 * h;
    sys.rhs(t1, &w.tmp, region, &mut w.k4);
    *out = *x + (*k1 + (w.k2 + w.k3) * 2.0 + w.k4) * (h / 6.0);
}

/// Root of a scalar function `g` bracketed by `g(a) = ga > 0 ≥ g(b) = gb`, by the Illinois
/// (modified regula falsi) method, to `b - a ≤ tol`. Returns the end `b` of the final bracket
/// (the side with `g ≤ 0`, past the switching surface); `g` is called only strictly inside the
/// bracket. Shared by the RK4 and DP5 crossing searches.
pub(crate) fn illinois<F: FnMut(f64) -> f64>(
    mut g: F,
    mut a: f64,
    mut ga: f64,
    mut b: f64,
    mut gb: f64,
    tol: f64,
) -> f64 {
    let mut side = 0i8;
    for _ in 0..ROOT_MAX_ITER {
        if b - a <= tol {
            break;
        }
        let mut s = b - gb * (b - a) / (gb - ga);
        if !(s > a && s < b) {
            s = 0.5 * (a + b);
            if !(s > a && s < b) {
                break;
            }
        }
        let gs = g(s);
        if gs > 0.0 {
            a = s;
            ga = gs;
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        } else {
            b = s;
            gb = gs;
            if gs == 0.0 || gs.is_nan() {
                break;
            }
            if side == -1 {
                ga *= 0.5;
            }
            side = -1;
        }
    }
    b
}

/// What to do with a trial step that ended in another region.
enum Crossing {
    /// The solver moved (to the crossing, or switched region in place): start a new trial step.
    Handled,
    /// Accept the trial step as it is, then continue in `region`.
    AcceptThen(Region),
}

/// Period-locked classical RK4 for a [`ForcedSystem`] (see the module documentation).
///
/// Per grid step: 4 right-hand-side evaluations and one [`ForcedSystem::region`] call; each
/// crossing adds ~3 evaluations per root-search iteration. No allocation.
#[derive(Debug, Clone)]
pub struct Rk4<const N: usize> {
    config: Rk4Config,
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
    /// `f(t, x)` in `region`, reused by every trial step from `(t, x)`.
    k1: Vector<N>,
    k1_valid: bool,
    /// The last stop, when it is off the grid trajectory (`off_grid`).
    t_out: f64,
    x_out: Vector<N>,
    off_grid: bool,
    /// End of the last step reported to an observer.
    t_reported: f64,
    /// Trial step end state and the crossing search's state on the far side of the surface.
    trial: Vector<N>,
    x_past: Vector<N>,
    w: Stages<N>,
    stats: SolverStats,
    stalled: u32,
}

impl<const N: usize> Rk4<N> {
    /// A solver with the given settings, at `t = 0`, `x = 0` until [`Solver::reset`].
    pub fn new(config: Rk4Config) -> Self {
        let z = Vector::<N>::zeros();
        Rk4 {
            config,
            t: 0.0,
            x: z,
            region: 0,
            region_known: false,
            t0: 0.0,
            h: 0.0,
            j: 0,
            k1: z,
            k1_valid: false,
            t_out: 0.0,
            x_out: z,
            off_grid: false,
            t_reported: 0.0,
            trial: z,
            x_past: z,
            w: Stages { k2: z, k3: z, k4: z, tmp: z },
            stats: SolverStats::default(),
            stalled: 0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &Rk4Config {
        &self.config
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
        let h = sys.period() / f64::from(self.config.steps_per_period);
        if !(h.is_finite() && h > 0.0) || self.t + h == self.t {
            return Err(SolveError::StepSizeTooSmall { t: self.t, h });
        }
        if h != self.h {
            // First advance, or a system with another period: anchor the grid here.
            self.t0 = self.t;
            self.j = 0;
            self.h = h;
        }
        Ok(())
    }

    #[inline]
    fn report<O: StepObserver<N>>(obs: &mut O, t_reported: &mut f64, t1: f64, x1: &Vector<N>, r: Region) {
        obs.on_step(t_reported.min(t1), t1, x1, r);
        *t_reported = t_reported.max(t1);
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
        self.x_past = self.trial;
        let (x, k1, w, x_past, stats) =
            (&self.x, &self.k1, &mut self.w, &mut self.x_past, &mut self.stats);
        let mut xs = Vector::<N>::zeros();
        let s = illinois(
            |s| {
                rk4_step(sys, t, t + s, x, k1, from, w, &mut xs);
                stats.rhs_evals += 3;
                let g = sys.boundary(&xs, from, to);
                if !(g > 0.0) {
                    *x_past = xs;
                }
                g
            },
            0.0,
            g0,
            s_full,
            g1,
            ROOT_TOL * s_full,
        );
        let entered = sys.neighbour(from, to);
        let t_star = t + s;
        if t_star >= target {
            // The crossing is at the end of the trial step.
            self.stats.crossings += 1;
            return Crossing::AcceptThen(entered);
        }
        self.stats.steps += 1;
        self.stats.crossings += 1;
        self.stalled = if t_star > t { 0 } else { self.stalled + 1 };
        self.t = t_star;
        self.x = self.x_past;
        Self::report(obs, &mut self.t_reported, t_star, &self.x, from);
        self.region = entered;
        self.k1_valid = false;
        Crossing::Handled
    }
}

impl<const N: usize> Solver<N> for Rk4<N> {
    fn reset(&mut self, t0: f64, x0: &Vector<N>) {
        self.t = t0;
        self.x = *x0;
        self.region_known = false;
        self.t0 = t0;
        self.h = 0.0;
        self.j = 0;
        self.k1_valid = false;
        self.off_grid = false;
        self.t_out = t0;
        self.t_reported = t0;
        self.stats = SolverStats::default();
        self.stalled = 0;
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
        loop {
            let next_grid = self.t0 + (self.j + 1) as f64 * h;
            let (target, on_grid) = if next_grid < t_end - snap {
                (next_grid, true)
            } else if next_grid <= t_end + snap {
                (t_end, true)
            } else {
                (t_end, false)
            };
            if self.stats.steps >= self.config.max_steps {
                return Err(SolveError::TooManySteps {
                    t: self.time(),
                    max_steps: self.config.max_steps,
                });
            }
            if !self.k1_valid {
                sys.rhs(self.t, &self.x, self.region, &mut self.k1);
                self.stats.rhs_evals += 1;
                self.k1_valid = true;
            }
            rk4_step(sys, self.t, target, &self.x, &self.k1, self.region, &mut self.w, &mut self.trial);
            self.stats.rhs_evals += 3;
            if !self.trial.sum().is_finite() {
                return Err(SolveError::NonFinite { t: self.t });
            }
            let step_region = self.region;
            let mut region_after = step_region;
            let to = sys.region(&self.trial);
            if to != step_region {
                match self.cross(sys, target, to, observer) {
                    Crossing::Handled => continue,
                    Crossing::AcceptThen(r) => region_after = r,
                }
            }
            self.stalled = 0;
            self.stats.steps += 1;
            if on_grid {
                self.t = target;
                self.x = self.trial;
                self.j += 1;
                self.k1_valid = false;
                self.off_grid = false;
                Self::report(observer, &mut self.t_reported, target, &self.x, step_region);
                self.region = region_after;
                if target == t_end {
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
