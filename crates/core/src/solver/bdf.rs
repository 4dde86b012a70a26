//! The Gear method: a variable-order (1–5), variable-step backward differentiation formula
//! integrator with a modified Newton iteration, for the (mildly stiff) dimensionless face-gear
//! system of docs/model.md ("Dimensionless 6-DOF system (Eq. 12, corrected and verified)").
//!
//! Formulation (after SciPy's `_ivp/bdf.py`, Shampine & Reichelt 1997): the history is the
//! backward-difference array `D` of the interpolating polynomial on an equally spaced grid of
//! spacing `h` ("quasi-constant step size"); a change of `h` re-samples that polynomial
//! (`change_d`). Pure BDF by default, the NDF variant (Klopfenstein–Shampine `κ`) on request.
//!
//! Linear algebra (after CVODE): the Jacobian `J` comes from [`ForcedSystem::jacobian`], the
//! iteration matrix `I − c J` (`c = h / α_q`) is LU-factorised on the stack and both are reused
//! across steps (`newton`: a partial-pivoting LU written there, since nalgebra's `LU` needs
//! `Const<N>: DimMin<Const<N>>`, a bound a generic `const N` cannot prove). The LU is refreshed when `c` changed by more than 30 %, after 20 steps, or
//! after a Newton failure; the Jacobian when Newton fails with a stale one, after 50 steps, or
//! when the region of the field changes. A stale `c` is not compensated (CVODE's factor
//! `2 / (1 + c / c_LU)` is right for stiff components only; at the step sizes the accuracy
//! demands here `|h λ|` is small and the plain correction converges faster). The convergence
//! rate is kept across steps (CVODE `crate`), so most steps need a single iteration.
//!
//! Stops: `advance` ends exactly on `t_end`. When a stop is within reach the remaining
//! interval is split into equal steps, so that the regular sample times of the executor (32–64
//! per forcing period) do not disturb the step-size sequence.
//!
//! Switching surfaces (the dead zone `g(λ)` of docs/model.md): after each accepted trial step the
//! region of the new state is compared with the current one; on a change the crossing time is
//! located with the Illinois method on the step's interpolating polynomial, the trial step is
//! discarded and a real step is taken exactly to the crossing, after which the neighbouring
//! region's field is used. The field is continuous there but its Jacobian jumps: the state is
//! only C¹ (λ is C²), so the history restarts at the surface ([`KinkStart`]; by default at
//! order 2 from the Taylor data `f`, `J f + ∂f/∂t` of the new field) and the order rises again
//! as the new history builds up.
//!
//! Here: the type, its settings, the start and restarts of the history and [`Solver`]. By job:
//! `history` (the difference array), `newton` (the corrector and its LU), `control` (one step,
//! its error test, step size and order), `stops` (crossings and short stops).

// Negated comparisons are deliberate: they send NaN down the failure branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod control;
mod history;
mod newton;
mod stops;

use self::history::{differences_from_values, wrms};
use self::newton::StackLu;
use super::tableau::{scheme_step, Scheme, Stages, StepSpan, MAX_STAGES};
use super::{SolveError, Solver, SolverStats, StepObserver};
use crate::system::{ForcedSystem, Matrix, Region, Vector};

/// Highest order of the method.
const MAX_ORDER: usize = 5;
/// Rows of the difference array: orders `0..=q`, plus `q + 1` and `q + 2` for error estimates.
const D_ROWS: usize = MAX_ORDER + 3;
/// Newton iterations per attempt.
const NEWTON_MAXITER: usize = 4;
/// Newton convergence: estimated iteration error at most this fraction of the correction
/// the error test allows (`1 / error_const[q]`), as in CVODE (`0.1`).
const NEWTON_TOL: f64 = 0.05;
/// Smallest step-size reduction factor after an error-test failure.
const MIN_FACTOR: f64 = 0.2;
/// Largest step-size growth factor.
const MAX_FACTOR: f64 = 10.0;
/// Step-size reduction after a Newton failure with a fresh Jacobian.
const NEWTON_FAIL_FACTOR: f64 = 0.3;
/// The step size is only increased by at least this factor (fewer rescalings and LUs).
const GROW_THRESHOLD: f64 = 1.2;
/// The step size is only reduced pre-emptively (without an error-test failure) below this factor.
const SHRINK_THRESHOLD: f64 = 0.9;
/// Order and step-size selection happen after `min(q, ORDER_WAIT) + 1` steps at constant
/// spacing.
const ORDER_WAIT: usize = 2;
/// A stop is reached in `k = ceil(r / h_want - STRETCH)` equal steps (a round-off guard: larger
/// values stretch steps beyond the wanted size, which was measured to cost more rejections).
const STRETCH: f64 = 1e-6;
/// After a kink the order-2 start keeps the estimated local error at this fraction of the
/// tolerance (measured: 0.1 needs fewer right-hand sides than 0.5 or 2 on the dead zone).
const KINK_SAFETY: f64 = 0.1;
/// Refactorise when `c = h/α` moved by more than this relative amount since the last LU.
const LU_GAMMA_CHANGE: f64 = 0.3;
/// Refactorise after this many accepted steps with one LU.
const LU_MAX_AGE: u32 = 20;
/// Re-evaluate the Jacobian after this many accepted steps.
const JAC_MAX_AGE: u32 = 50;
/// Consecutive failed attempts of one step before giving up.
const MAX_FAILURES: u32 = 20;
/// RK4 sub-steps per history point when the fixed-step mode builds its start-up history.
const STARTUP_SUBSTEPS: usize = 8;

/// Settings of the Gear integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BdfConfig {
    /// Relative tolerance of the local error (weighted RMS norm, weights `atol + rtol |x_i|`).
    pub rtol: f64,
    /// Absolute tolerance of the local error.
    pub atol: f64,
    /// Step budget: accepted steps since the last reset.
    pub max_steps: u64,
    /// Largest step size (`None`: unbounded).
    pub h_max: Option<f64>,
    /// First step size (also after a [`KinkStart::Restart`]); `0` (or not positive) selects it
    /// automatically (SciPy's `select_initial_step`).
    pub h_init: f64,
    /// Highest order used, `1..=5` (clamped).
    pub max_order: usize,
    /// Verification mode: every step has this size (stops still split the remaining interval
    /// into equal steps), the order is held at `max_order`, there is no error test. The
    /// start-up history is built by classical RK4 integrated *backwards* from `t0`, so the
    /// method has its full order from the first step. Meant for convergence studies on smooth
    /// problems; `None` (the default) is the normal adaptive method.
    pub fixed_step: Option<f64>,
    /// Use the numerical differentiation formulas (NDF, κ of Shampine & Reichelt) instead of
    /// pure BDF: smaller error constants at orders 1–4, the same cost per step.
    pub ndf: bool,
    /// How the history restarts after a switching-surface crossing.
    pub kink_start: KinkStart,
}

impl Default for BdfConfig {
    fn default() -> Self {
        BdfConfig {
            rtol: 1e-9,
            atol: 1e-11,
            max_steps: 50_000_000,
            h_max: None,
            h_init: 0.0,
            max_order: 5,
            fixed_step: None,
            ndf: false,
            kink_start: KinkStart::Order2,
        }
    }
}

/// How the Gear method restarts its history after crossing a switching surface.
///
/// The field is continuous across the dead-zone surface but its Jacobian jumps, so the state is
/// only C¹ there (λ itself is C²): history from before the kink is useless beyond order 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KinkStart {
    /// Order 1 from `[x, h f]` with a freshly selected initial step (SciPy-style restart).
    Restart,
    /// Order 2 from the Taylor polynomial `x + s f + s²/2 (J f + ∂f/∂t)` of the new field
    /// (one Jacobian and three right-hand sides), with a step size estimated from the third
    /// difference of the old history. Measured on the dead-zone oscillator (50 crossings in 20
    /// periods): 8–10 % fewer steps than [`KinkStart::Restart`].
    Order2,
}

/// The Gear method (variable-order variable-step BDF with Newton iteration); see the module
/// documentation. The value is its own workspace: history, Jacobian and LU live inside it.
#[derive(Debug, Clone)]
pub struct Bdf<const N: usize> {
    config: BdfConfig,
    /// `γ_k = Σ_{i≤k} 1/i`.
    gamma: [f64; MAX_ORDER + 1],
    /// `α_k = (1 − κ_k) γ_k`.
    alpha: [f64; MAX_ORDER + 1],
    /// Local error constant of order `k`: `κ_k γ_k + 1/(k+1)`.
    error_const: [f64; MAX_ORDER + 1],
    t: f64,
    x: Vector<N>,
    /// Backward differences at `t` on the grid of spacing `h`.
    d: [Vector<N>; D_ROWS],
    /// Copy of `d` (and its `t`, `h`) at the start of the current step, for re-gridding.
    saved: [Vector<N>; D_ROWS],
    saved_t: f64,
    saved_h: f64,
    h: f64,
    /// Step size the controller asks for.
    h_want: f64,
    order: usize,
    /// Steps taken with the current order and spacing.
    n_equal: usize,
    started: bool,
    region: Region,
    jac: Matrix<N>,
    jac_valid: bool,
    jac_age: u32,
    lu: StackLu<N>,
    lu_valid: bool,
    c_lu: f64,
    lu_age: u32,
    /// Newton convergence-rate estimate, kept across steps (CVODE `crate`).
    conv_rate: f64,
    /// Pending crossing: time of the located switching surface and the region seen beyond it.
    cross: Option<(f64, Region)>,
    /// Time of the last zero-length region switch (chattering guard).
    switched_at: f64,
    stats: SolverStats,
}

impl<const N: usize> Bdf<N> {
    /// A Gear integrator with the given settings (an out-of-range `max_order` is clamped to
    /// `1..=5`). Call [`Solver::reset`] before the first `advance`.
    pub fn new(config: BdfConfig) -> Self {
        let mut config = config;
        config.max_order = config.max_order.clamp(1, MAX_ORDER);
        if let Some(h) = config.fixed_step {
            if !(h > 0.0 && h.is_finite()) {
                config.fixed_step = None;
            }
        }
        let kappa = if config.ndf {
            [0.0, -0.1850, -1.0 / 9.0, -0.0739, -0.0415, 0.0]
        } else {
            [0.0; MAX_ORDER + 1]
        };
        let mut gamma = [0.0; MAX_ORDER + 1];
        for k in 1..=MAX_ORDER {
            gamma[k] = gamma[k - 1] + 1.0 / k as f64;
        }
        let mut alpha = [0.0; MAX_ORDER + 1];
        let mut error_const = [0.0; MAX_ORDER + 1];
        for k in 0..=MAX_ORDER {
            alpha[k] = (1.0 - kappa[k]) * gamma[k];
            error_const[k] = kappa[k] * gamma[k] + 1.0 / (k as f64 + 1.0);
        }
        Bdf {
            config,
            gamma,
            alpha,
            error_const,
            t: 0.0,
            x: Vector::<N>::zeros(),
            d: [Vector::<N>::zeros(); D_ROWS],
            saved: [Vector::<N>::zeros(); D_ROWS],
            saved_t: 0.0,
            saved_h: 0.0,
            h: 0.0,
            h_want: 0.0,
            order: 1,
            n_equal: 0,
            started: false,
            region: 0,
            jac: Matrix::<N>::zeros(),
            jac_valid: false,
            jac_age: 0,
            lu: StackLu::new(),
            lu_valid: false,
            c_lu: 0.0,
            lu_age: 0,
            conv_rate: 1.0,
            cross: None,
            switched_at: f64::NAN,
            stats: SolverStats::default(),
        }
    }

    /// The settings in use (after clamping).
    pub fn config(&self) -> &BdfConfig {
        &self.config
    }

    /// The current order of the method.
    pub fn order(&self) -> usize {
        self.order
    }

    /// The region of the field in use at the current time.
    pub fn region(&self) -> Region {
        self.region
    }

    fn h_max(&self) -> f64 {
        self.config.h_max.filter(|h| *h > 0.0).unwrap_or(f64::INFINITY)
    }

    /// Inverse error weights `1 / (atol + rtol |x_i|)` at the current state.
    fn weights(&self) -> Vector<N> {
        self.x.map(|v| 1.0 / (self.config.atol + self.config.rtol * v.abs()))
    }

    /// The first step size: SciPy's `select_initial_step` for a first-order method.
    fn initial_step<S: ForcedSystem<N>>(&mut self, sys: &S, f0: &Vector<N>) -> f64 {
        let h_max = self.h_max();
        if self.config.h_init > 0.0 {
            return self.config.h_init.min(h_max);
        }
        let w = self.weights();
        let d0 = wrms(&self.x, &w);
        let d1 = wrms(f0, &w);
        let mut h0 = if d0 < 1e-5 || d1 < 1e-5 { 1e-6 } else { 0.01 * d0 / d1 };
        h0 = h0.min(h_max);
        let y1 = self.x + f0 * h0;
        let mut f1 = Vector::<N>::zeros();
        sys.rhs(self.t + h0, &y1, self.region, &mut f1);
        self.stats.rhs_evals += 1;
        let d2 = wrms(&(f1 - f0), &w) / h0;
        let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).sqrt()
        };
        let h = (100.0 * h0).min(h1).min(h_max);
        if h.is_finite() && h > 0.0 {
            h
        } else {
            1e-6
        }
    }

    /// Order-1 start at the current state: `D = [x, h f]`.
    fn restart<S: ForcedSystem<N>>(&mut self, sys: &S) -> Result<(), SolveError> {
        let mut f = Vector::<N>::zeros();
        sys.rhs(self.t, &self.x, self.region, &mut f);
        self.stats.rhs_evals += 1;
        if !f.iter().all(|v| v.is_finite()) {
            return Err(SolveError::NonFinite { t: self.t });
        }
        let h = self.initial_step(sys, &f);
        self.d = [Vector::<N>::zeros(); D_ROWS];
        self.d[0] = self.x;
        self.d[1] = f * h;
        self.h = h;
        self.h_want = h;
        self.order = 1;
        self.n_equal = 0;
        Ok(())
    }

    /// First call of `advance` after a reset: region, history, first step.
    fn start<S: ForcedSystem<N>>(&mut self, sys: &S) -> Result<(), SolveError> {
        self.region = sys.region(&self.x);
        if !self.x.iter().all(|v| v.is_finite()) {
            return Err(SolveError::NonFinite { t: self.t });
        }
        match self.config.fixed_step {
            None => self.restart(sys)?,
            Some(h) => self.fixed_startup(sys, h)?,
        }
        self.started = true;
        Ok(())
    }

    /// Fixed-step mode: history points `x(t0 - j h)`, `j = 1..=q`, from classical RK4 integrated
    /// backwards with [`STARTUP_SUBSTEPS`] sub-steps per point, so that the first step already
    /// has order `q = max_order`.
    fn fixed_startup<S: ForcedSystem<N>>(&mut self, sys: &S, h: f64) -> Result<(), SolveError> {
        let q = self.config.max_order;
        let mut v = [Vector::<N>::zeros(); D_ROWS];
        v[0] = self.x;
        let mut y = self.x;
        let mut t = self.t;
        let hs = -h / STARTUP_SUBSTEPS as f64;
        let (mut k1, mut next) = (y, y);
        let mut stages = Stages { tmp: y, ks: [y; MAX_STAGES] };
        for slot in v.iter_mut().take(q + 1).skip(1) {
            for _ in 0..STARTUP_SUBSTEPS {
                sys.rhs(t, &y, self.region, &mut k1);
                let step = StepSpan { t0: t, t1: t + hs, x: &y, k1: &k1, region: self.region };
                scheme_step(Scheme::Rk4, sys, step, &mut stages, &mut next);
                (y, t) = (next, t + hs);
                self.stats.rhs_evals += 4;
            }
            if !y.iter().all(|c| c.is_finite()) {
                return Err(SolveError::NonFinite { t });
            }
            *slot = y;
        }
        self.d = [Vector::<N>::zeros(); D_ROWS];
        differences_from_values(&mut v, q, &mut self.d);
        self.h = h;
        self.h_want = h;
        self.order = q;
        self.n_equal = q + 1;
        Ok(())
    }

    /// Switches to the field beyond a crossed surface and restarts the history there (see
    /// [`KinkStart`]). `after_step`: the step that reached the surface started from the history
    /// in `saved` (false for a zero-length switch, whose reference history is the current one).
    fn enter_region<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        to: Region,
        after_step: bool,
    ) -> Result<(), SolveError> {
        self.region = sys.neighbour(self.region, to);
        self.stats.crossings += 1;
        self.cross = None;
        self.jac_valid = false;
        self.lu_valid = false;
        self.n_equal = 0;
        match self.config.kink_start {
            KinkStart::Restart => self.restart(sys),
            KinkStart::Order2 => {
                let (h_ref, d3) =
                    if after_step { (self.saved_h, self.saved[3]) } else { (self.h, self.d[3]) };
                self.taylor_start(sys, h_ref, &d3)
            }
        }
    }

    /// Order-2 start at the current state from the Taylor polynomial
    /// `x + s f + s²/2 (J f + ∂f/∂t)` of the current region's field (`∂f/∂t` by a central
    /// difference). The step size keeps the third difference `d3` of the reference history
    /// (spacing `h_ref`) within half the error tolerance.
    fn taylor_start<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        h_ref: f64,
        d3: &Vector<N>,
    ) -> Result<(), SolveError> {
        let (t, region) = (self.t, self.region);
        let mut f = Vector::<N>::zeros();
        let mut fp = Vector::<N>::zeros();
        let mut fm = Vector::<N>::zeros();
        sys.rhs(t, &self.x, region, &mut f);
        // Balances the O(dt²) truncation against the rounding of `t + dt` (O(eps |t| / dt)).
        let dt = (f64::EPSILON * (1.0 + t.abs())).cbrt();
        sys.rhs(t + dt, &self.x, region, &mut fp);
        sys.rhs(t - dt, &self.x, region, &mut fm);
        self.stats.rhs_evals += 3;
        sys.jacobian(t, &self.x, region, &mut self.jac);
        self.stats.jacobians += 1;
        self.jac_valid = true;
        self.jac_age = 0;
        let ypp = self.jac * f + (fp - fm) / (2.0 * dt);
        if !(f.iter().all(|v| v.is_finite()) && ypp.iter().all(|v| v.is_finite())) {
            return Err(SolveError::NonFinite { t });
        }
        let w = self.weights();
        let e3 = self.error_const[2] * wrms(d3, &w);
        let mut h = h_ref.min(self.h_want).min(self.h_max());
        if e3 > 0.0 && e3.is_finite() {
            h = h.min(h_ref * (KINK_SAFETY / e3).cbrt());
        }
        if !(h > 0.0 && h.is_finite()) {
            return self.restart(sys);
        }
        let mut v = [Vector::<N>::zeros(); D_ROWS];
        for (j, slot) in v.iter_mut().enumerate().take(3) {
            let s = -(j as f64) * h;
            *slot = self.x + f * s + ypp * (0.5 * s * s);
        }
        self.d = [Vector::<N>::zeros(); D_ROWS];
        differences_from_values(&mut v, 2, &mut self.d);
        self.d[0] = self.x;
        self.h = h;
        self.h_want = h;
        self.order = 2.min(self.config.max_order);
        Ok(())
    }
}

impl<const N: usize> Solver<N> for Bdf<N> {
    fn reset(&mut self, t0: f64, x0: &Vector<N>) {
        self.t = t0;
        self.x = *x0;
        self.d = [Vector::<N>::zeros(); D_ROWS];
        self.h = 0.0;
        self.h_want = 0.0;
        self.order = 1;
        self.n_equal = 0;
        self.started = false;
        self.region = 0;
        self.jac_valid = false;
        self.jac_age = 0;
        self.lu_valid = false;
        self.lu_age = 0;
        self.conv_rate = 1.0;
        self.cross = None;
        self.switched_at = f64::NAN;
        self.stats = SolverStats::default();
    }

    /// Integrates to exactly `t_end`. The first call after a reset takes the region from
    /// `sys.region(x0)`. A `t_end` not after the current time does nothing.
    fn advance<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        t_end: f64,
        observer: &mut O,
    ) -> Result<(), SolveError> {
        if !(t_end > self.t) {
            return Ok(());
        }
        if !self.started {
            self.start(sys)?;
        }
        while self.t < t_end {
            self.step(sys, t_end, observer)?;
        }
        Ok(())
    }

    fn time(&self) -> f64 {
        self.t
    }

    fn state(&self) -> &Vector<N> {
        &self.x
    }

    fn stats(&self) -> SolverStats {
        self.stats
    }
}

#[cfg(test)]
#[path = "bdf_tests.rs"]
mod tests;
