//! The Gear method: a variable-order (1–5), variable-step backward differentiation formula
//! integrator with a modified Newton iteration, for the (mildly stiff) dimensionless face-gear
//! system of MODEL.md ("Dimensionless 6-DOF system (Eq. 12, corrected and verified)").
//!
//! Formulation (after SciPy's `_ivp/bdf.py`, Shampine & Reichelt 1997): the history is the
//! backward-difference array `D` of the interpolating polynomial on an equally spaced grid of
//! spacing `h` ("quasi-constant step size"); a change of `h` re-samples that polynomial
//! (`change_d`). Pure BDF by default, the NDF variant (Klopfenstein–Shampine `κ`) on request.
//!
//! Linear algebra (after CVODE): the Jacobian `J` comes from [`ForcedSystem::jacobian`], the
//! iteration matrix `I − c J` (`c = h / α_q`) is LU-factorised on the stack and both are reused
//! across steps. The factorisation is a small partial-pivoting LU on `SMatrix<f64, N, N>`
//! written here: nalgebra's `LU` needs `Const<N>: DimMin<Const<N>>` (via `ToTypenum`), a bound
//! that cannot be proved for a generic `const N` and would leak into every user of `Bdf<N>`. The LU is refreshed when `c` changed by more than 30 %, after 20 steps, or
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
//! Switching surfaces (the dead zone `g(λ)` of MODEL.md): after each accepted trial step the
//! region of the new state is compared with the current one; on a change the crossing time is
//! located with the Illinois method on the step's interpolating polynomial, the trial step is
//! discarded and a real step is taken exactly to the crossing, after which the neighbouring
//! region's field is used. The field is continuous there but its Jacobian jumps: the state is
//! only C¹ (λ is C²), so the history restarts at the surface ([`KinkStart`]; by default at
//! order 2 from the Taylor data `f`, `J f + ∂f/∂t` of the new field) and the order rises again
//! as the new history builds up.

// Negated comparisons are deliberate: they send NaN down the failure branch.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

use super::crossing::{illinois, Bracket, DENSE_ROOT_TOL};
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

/// LU factorisation with partial pivoting of a stack matrix (LAPACK `getrf` layout: unit lower
/// factor below the diagonal, upper factor on and above it, row interchanges in `piv`).
#[derive(Debug, Clone, Copy)]
struct StackLu<const N: usize> {
    lu: Matrix<N>,
    piv: [usize; N],
}

impl<const N: usize> StackLu<N> {
    fn new() -> Self {
        StackLu { lu: Matrix::<N>::identity(), piv: [0; N] }
    }

    /// Factorises `a` in place of the previous factors; false when `a` is (numerically) singular.
    fn factor(&mut self, a: &Matrix<N>) -> bool {
        self.lu = *a;
        let lu = &mut self.lu;
        for k in 0..N {
            let mut p = k;
            let mut max = lu[(k, k)].abs();
            for i in k + 1..N {
                let v = lu[(i, k)].abs();
                if v > max {
                    max = v;
                    p = i;
                }
            }
            if !(max > 0.0 && max.is_finite()) {
                return false;
            }
            self.piv[k] = p;
            if p != k {
                lu.swap_rows(k, p);
            }
            let inv = 1.0 / lu[(k, k)];
            for i in k + 1..N {
                lu[(i, k)] *= inv;
            }
            for j in k + 1..N {
                let a_kj = lu[(k, j)];
                if a_kj != 0.0 {
                    for i in k + 1..N {
                        lu[(i, j)] -= lu[(i, k)] * a_kj;
                    }
                }
            }
        }
        true
    }

    /// Solves `A x = b` in place.
    fn solve(&self, b: &mut Vector<N>) {
        let lu = &self.lu;
        for k in 0..N {
            let p = self.piv[k];
            if p != k {
                b.swap_rows(k, p);
            }
        }
        for j in 0..N {
            let bj = b[j];
            if bj != 0.0 {
                for i in j + 1..N {
                    b[i] -= lu[(i, j)] * bj;
                }
            }
        }
        for j in (0..N).rev() {
            b[j] /= lu[(j, j)];
            let bj = b[j];
            for i in 0..j {
                b[i] -= lu[(i, j)] * bj;
            }
        }
    }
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

/// How a Newton iteration ended.
enum NewtonOutcome {
    /// Converged after this many iterations.
    Converged(usize),
    /// Diverged or too slow; `true` when a non-finite value was met.
    Failed(bool),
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
        let (mut k1, mut k2, mut k3, mut k4) = (y, y, y, y);
        for slot in v.iter_mut().take(q + 1).skip(1) {
            for _ in 0..STARTUP_SUBSTEPS {
                sys.rhs(t, &y, self.region, &mut k1);
                sys.rhs(t + 0.5 * hs, &(y + k1 * (0.5 * hs)), self.region, &mut k2);
                sys.rhs(t + 0.5 * hs, &(y + k2 * (0.5 * hs)), self.region, &mut k3);
                sys.rhs(t + hs, &(y + k3 * hs), self.region, &mut k4);
                y += (k1 + (k2 + k3) * 2.0 + k4) * (hs / 6.0);
                t += hs;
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

    /// Re-grids the history after a step that ended at `self.t` with state `self.x`: the new
    /// history (spacing `h_new`, order `q`) interpolates `self.x` and the polynomial of the saved
    /// history (the one at the start of the step) at `t − j h_new`.
    fn regrid(&mut self, h_new: f64, q: usize) {
        let mut v = [Vector::<N>::zeros(); D_ROWS];
        v[0] = self.x;
        let q_old = self.order;
        for (j, slot) in v.iter_mut().enumerate().take(q + 1).skip(1) {
            let tj = self.t - j as f64 * h_new;
            interpolate(&self.saved, q_old, self.saved_h, self.saved_t, tj, slot);
        }
        let mut d = [Vector::<N>::zeros(); D_ROWS];
        differences_from_values(&mut v, q, &mut d);
        self.d[..=q].copy_from_slice(&d[..=q]);
        self.h = h_new;
        self.order = q;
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

    /// Modified Newton iteration for `d` in `y = y_pred + d`, `d − c f(t, y) + ψ = 0`.
    #[allow(clippy::too_many_arguments)]
    fn newton<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        t_new: f64,
        c: f64,
        y_pred: &Vector<N>,
        psi: &Vector<N>,
        w: &Vector<N>,
        y: &mut Vector<N>,
        dsum: &mut Vector<N>,
    ) -> NewtonOutcome {
        let tol = NEWTON_TOL / self.error_const[self.order];
        *y = *y_pred;
        *dsum = Vector::<N>::zeros();
        let mut f = Vector::<N>::zeros();
        let mut dy_norm_old = 0.0;
        for k in 0..NEWTON_MAXITER {
            sys.rhs(t_new, y, self.region, &mut f);
            self.stats.rhs_evals += 1;
            let mut dy = f * c - psi - *dsum;
            self.lu.solve(&mut dy);
            let dy_norm = wrms(&dy, w);
            if !dy_norm.is_finite() {
                return NewtonOutcome::Failed(true);
            }
            if k > 0 {
                let rate = dy_norm / dy_norm_old;
                self.conv_rate = (0.3 * self.conv_rate).max(rate);
                if rate >= 1.0
                    || rate.powi((NEWTON_MAXITER - k) as i32) / (1.0 - rate) * dy_norm > tol
                {
                    return NewtonOutcome::Failed(false);
                }
            }
            *y += dy;
            *dsum += dy;
            let r = self.conv_rate;
            if dy_norm == 0.0 || (r < 1.0 && r / (1.0 - r) * dy_norm < tol) {
                return NewtonOutcome::Converged(k + 1);
            }
            dy_norm_old = dy_norm;
        }
        NewtonOutcome::Failed(false)
    }

    /// Takes one accepted step towards `t_end` (or towards a pending crossing), or locates a
    /// crossing inside the trial step and returns without moving.
    fn step<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        t_end: f64,
        observer: &mut O,
    ) -> Result<(), SolveError> {
        let t = self.t;
        if self.stats.steps >= self.config.max_steps {
            return Err(SolveError::TooManySteps { t, max_steps: self.config.max_steps });
        }
        let (target, to_cross) = match self.cross {
            Some((tc, _)) => (tc, true),
            None => (t_end, false),
        };
        let min_step = 10.0 * f64::EPSILON * t.abs().max(target.abs()).max(1e-290);
        let r = target - t;
        if r <= min_step {
            return self.jump(sys, target, to_cross, observer);
        }
        self.saved = self.d;
        self.saved_t = t;
        self.saved_h = self.h;
        let w = self.weights();
        let mut failures = 0u32;
        let mut jac_fresh = false;
        let mut y_new = Vector::<N>::zeros();
        let mut dsum = Vector::<N>::zeros();
        loop {
            let h_target = match self.config.fixed_step {
                Some(hf) => hf,
                None => self.h_want.min(self.h_max()),
            };
            let k = (r / h_target - STRETCH).ceil().max(1.0);
            let (h, t_new) = if k <= 1.0 { (r, target) } else { (r / k, t + r / k) };
            if !(h >= min_step) {
                return Err(SolveError::StepSizeTooSmall { t, h });
            }
            // A short last step before a stop is taken off the grid and the history re-gridded
            // to the old spacing afterwards (no huge re-scaling of the history).
            let side_step = k <= 1.0 && h < 0.5 * self.saved_h && failures == 0;
            if h != self.h {
                let factor = h / self.h;
                change_d(&mut self.d, self.order, factor);
                if (factor - 1.0).abs() > 1e-6 && !side_step {
                    self.n_equal = 0;
                }
                self.h = h;
            }
            let q = self.order;
            let mut y_pred = self.d[0];
            let mut psi = Vector::<N>::zeros();
            for j in 1..=q {
                y_pred += self.d[j];
                psi.axpy(self.gamma[j], &self.d[j], 1.0);
            }
            psi /= self.alpha[q];
            let c = h / self.alpha[q];

            let outcome = loop {
                if !self.jac_valid || (self.jac_age >= JAC_MAX_AGE && !jac_fresh) {
                    sys.jacobian(t_new, &y_pred, self.region, &mut self.jac);
                    self.stats.jacobians += 1;
                    self.jac_valid = true;
                    self.jac_age = 0;
                    self.lu_valid = false;
                    jac_fresh = true;
                }
                if !self.lu_valid
                    || (c / self.c_lu - 1.0).abs() > LU_GAMMA_CHANGE
                    || self.lu_age >= LU_MAX_AGE
                {
                    let m = Matrix::<N>::identity() - self.jac * c;
                    self.stats.lu_factorizations += 1;
                    if !self.lu.factor(&m) {
                        self.lu_valid = false;
                        break NewtonOutcome::Failed(!m.iter().all(|v| v.is_finite()));
                    }
                    self.lu_valid = true;
                    self.c_lu = c;
                    self.lu_age = 0;
                    self.conv_rate = 1.0;
                }
                match self.newton(sys, t_new, c, &y_pred, &psi, &w, &mut y_new, &mut dsum) {
                    NewtonOutcome::Converged(n) => break NewtonOutcome::Converged(n),
                    NewtonOutcome::Failed(nonfinite) => {
                        self.lu_valid = false;
                        if !jac_fresh {
                            self.jac_valid = false;
                            continue;
                        }
                        break NewtonOutcome::Failed(nonfinite);
                    }
                }
            };
            let n_iter = match outcome {
                NewtonOutcome::Converged(n) => n,
                NewtonOutcome::Failed(nonfinite) => {
                    self.stats.rejected += 1;
                    failures += 1;
                    if failures >= MAX_FAILURES || self.config.fixed_step.is_some() {
                        return Err(if nonfinite {
                            SolveError::NonFinite { t }
                        } else {
                            SolveError::TooManyFailures { t, failures }
                        });
                    }
                    self.h_want = h * NEWTON_FAIL_FACTOR;
                    self.n_equal = 0;
                    continue;
                }
            };

            let safety =
                0.9 * (2 * NEWTON_MAXITER + 1) as f64 / (2 * NEWTON_MAXITER + n_iter) as f64;
            let error_norm = self.error_const[q] * wrms(&dsum, &w);
            if self.config.fixed_step.is_none() && !(error_norm <= 1.0) {
                self.stats.rejected += 1;
                failures += 1;
                if failures >= MAX_FAILURES {
                    return Err(SolveError::TooManyFailures { t, failures });
                }
                let factor = (safety * error_norm.powf(-1.0 / (q as f64 + 1.0))).max(MIN_FACTOR);
                self.h_want = h * factor;
                if failures >= 3 && self.order > 1 {
                    self.order -= 1;
                }
                self.n_equal = 0;
                continue;
            }

            // The trial step passed: does it leave the current region?
            let mut crossing_step = to_cross && t_new == target;
            let mut cross_to = self.cross.map(|c| c.1).unwrap_or(self.region);
            if !crossing_step {
                let mut to = sys.region(&y_new);
                let mut s_hi = 1.0;
                let dt = self.trial_history(&dsum);
                if to == self.region {
                    // Out and back within one step (a grazing contact): look at the midpoint.
                    let mut mid = Vector::<N>::zeros();
                    interpolate(&dt, q, 1.0, 0.0, -0.5, &mut mid);
                    to = sys.region(&mid);
                    s_hi = 0.5;
                }
                if to != self.region {
                    match self.locate(sys, &dt, h, to, s_hi) {
                        Located::Nowhere => {}
                        Located::AtEnd => {
                            crossing_step = true;
                            cross_to = to;
                        }
                        Located::Inside(s) => {
                            self.cross = Some((t + s * h, to));
                            return Ok(());
                        }
                        Located::AtStart => {
                            if self.switched_at != t {
                                self.switched_at = t;
                                return self.enter_region(sys, to, false);
                            }
                            // Chattering on the surface: accept the trial as an ordinary step.
                        }
                    }
                }
            }

            // Accept.
            if !y_new.iter().all(|v| v.is_finite()) {
                return Err(SolveError::NonFinite { t: t_new });
            }
            let d = &mut self.d;
            d[q + 2] = dsum - d[q + 1];
            d[q + 1] = dsum;
            for i in (0..=q).rev() {
                let next = d[i + 1];
                d[i] += next;
            }
            self.t = t_new;
            self.x = y_new;
            self.stats.steps += 1;
            self.lu_age += 1;
            self.jac_age += 1;
            observer.on_step(t, t_new, &self.x, self.region);

            if crossing_step {
                return self.enter_region(sys, cross_to, true);
            }
            if side_step {
                let (q_hi, q_hi2) = (self.saved[q + 1], self.saved[q + 2]);
                self.regrid(self.saved_h, q);
                self.d[q + 1] = q_hi;
                self.d[q + 2] = q_hi2;
                return Ok(());
            }
            self.n_equal += 1;
            if self.config.fixed_step.is_some() {
                if self.order < self.config.max_order && self.n_equal > self.order {
                    self.order += 1;
                    self.n_equal = 0;
                }
                return Ok(());
            }
            if self.n_equal > q.min(ORDER_WAIT) {
                self.select_order(error_norm, safety, &w, h);
            }
            return Ok(());
        }
    }

    /// Order and step-size selection (SciPy `bdf.py`), after `min(q, ORDER_WAIT) + 1` steps at
    /// constant spacing (SciPy waits `q + 1`; waiting less shortens the climb back to order 5
    /// after each kink restart).
    fn select_order(&mut self, error_norm: f64, safety: f64, w: &Vector<N>, h: f64) {
        let q = self.order;
        let err_m =
            if q > 1 { self.error_const[q - 1] * wrms(&self.d[q], w) } else { f64::INFINITY };
        let err_p = if q < self.config.max_order {
            self.error_const[q + 1] * wrms(&self.d[q + 2], w)
        } else {
            f64::INFINITY
        };
        let factors = [
            err_m.powf(-1.0 / q as f64),
            error_norm.powf(-1.0 / (q as f64 + 1.0)),
            err_p.powf(-1.0 / (q as f64 + 2.0)),
        ];
        let mut best = 1;
        for i in [0, 2] {
            if factors[i] > factors[best] {
                best = i;
            }
        }
        let factor = (safety * factors[best]).min(MAX_FACTOR);
        let new_order = q + best - 1;
        if new_order != q || !(SHRINK_THRESHOLD..GROW_THRESHOLD).contains(&factor) {
            self.order = new_order;
            self.h_want = (h * factor).min(self.h_max());
            self.n_equal = 0;
        }
    }

    /// The trial step's difference array (based at `t + h`, spacing `h`): `D` after the update.
    fn trial_history(&self, dsum: &Vector<N>) -> [Vector<N>; D_ROWS] {
        let q = self.order;
        let mut dt = [Vector::<N>::zeros(); D_ROWS];
        dt[q + 1] = *dsum;
        for i in (0..=q).rev() {
            dt[i] = self.d[i] + dt[i + 1];
        }
        dt
    }

    /// Locates the first crossing of `boundary(·, region, to)` in the fraction `(0, s_hi]` of
    /// the trial step, on the trial's interpolating polynomial `dt`, with the Illinois method.
    fn locate<S: ForcedSystem<N>>(
        &self,
        sys: &S,
        dt: &[Vector<N>; D_ROWS],
        h: f64,
        to: Region,
        s_hi: f64,
    ) -> Located {
        let from = self.region;
        let q = self.order;
        let g0 = sys.boundary(&self.x, from, to);
        if !(g0 > 0.0) {
            return Located::AtStart;
        }
        let mut xs = Vector::<N>::zeros();
        let mut g = |s: f64| {
            interpolate(dt, q, 1.0, 0.0, s - 1.0, &mut xs);
            sys.boundary(&xs, from, to)
        };
        let g1 = if s_hi == 1.0 { sys.boundary(&dt[0], from, to) } else { g(s_hi) };
        if !(g1 < 0.0) {
            return if s_hi == 1.0 { Located::AtEnd } else { Located::Nowhere };
        }
        let tol = DENSE_ROOT_TOL * (self.t.abs() + h) / h;
        let b = illinois(&mut g, Bracket { a: 0.0, ga: g0, b: s_hi, gb: g1 }, tol);
        if 1.0 - b <= tol {
            Located::AtEnd
        } else if b <= tol {
            Located::AtStart
        } else {
            Located::Inside(b)
        }
    }

    /// A remaining interval too short for an implicit step: one explicit Euler step.
    fn jump<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        target: f64,
        to_cross: bool,
        observer: &mut O,
    ) -> Result<(), SolveError> {
        let t = self.t;
        let mut f = Vector::<N>::zeros();
        sys.rhs(t, &self.x, self.region, &mut f);
        self.stats.rhs_evals += 1;
        self.x += f * (target - t);
        if !self.x.iter().all(|v| v.is_finite()) {
            return Err(SolveError::NonFinite { t });
        }
        self.d[0] = self.x;
        self.t = target;
        self.stats.steps += 1;
        observer.on_step(t, target, &self.x, self.region);
        if to_cross {
            let to = self.cross.map(|c| c.1).unwrap_or(self.region);
            self.switched_at = target;
            self.enter_region(sys, to, false)?;
        }
        Ok(())
    }
}

/// Result of the crossing search inside a trial step.
enum Located {
    /// The state at the start is already on (or beyond) the surface.
    AtStart,
    /// The surface is at the end of the step (within the time tolerance).
    AtEnd,
    /// The surface is at this fraction of the step (the point returned is just beyond it).
    Inside(f64),
    /// No sign change of the event function (region and boundary disagree): no crossing.
    Nowhere,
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

/// Weighted RMS norm `sqrt(mean((v_i w_i)²))`.
#[inline]
fn wrms<const N: usize>(v: &Vector<N>, w: &Vector<N>) -> f64 {
    let mut s = 0.0;
    for i in 0..N {
        let x = v[i] * w[i];
        s += x * x;
    }
    (s / N as f64).sqrt()
}

/// `R` of SciPy's `compute_R`: re-sampling matrix of the difference array for a spacing
/// change by `factor` (upper-left `(q+1) x (q+1)` block).
fn compute_r(q: usize, factor: f64) -> [[f64; MAX_ORDER + 1]; MAX_ORDER + 1] {
    let mut r = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    for j in 0..=q {
        r[0][j] = 1.0;
    }
    for i in 1..=q {
        for j in 1..=q {
            r[i][j] = r[i - 1][j] * (i as f64 - 1.0 - factor * j as f64) / i as f64;
        }
    }
    r
}

/// Re-samples the difference array `d[0..=q]` from spacing `h` to spacing `factor * h`.
fn change_d<const N: usize>(d: &mut [Vector<N>; D_ROWS], q: usize, factor: f64) {
    let r = compute_r(q, factor);
    let u = compute_r(q, 1.0);
    let mut ru = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    for i in 0..=q {
        for j in 0..=q {
            let mut s = 0.0;
            for k in 0..=q {
                s += r[i][k] * u[k][j];
            }
            ru[i][j] = s;
        }
    }
    let mut out = [Vector::<N>::zeros(); MAX_ORDER + 1];
    for (i, o) in out.iter_mut().enumerate().take(q + 1) {
        for (j, dj) in d.iter().enumerate().take(q + 1) {
            if ru[j][i] != 0.0 {
                o.axpy(ru[j][i], dj, 1.0);
            }
        }
    }
    d[..=q].copy_from_slice(&out[..=q]);
}

/// Evaluates the interpolating polynomial of a difference array (order `q`, spacing `h`, based
/// at `t_base`) at time `t`.
fn interpolate<const N: usize>(
    d: &[Vector<N>; D_ROWS],
    q: usize,
    h: f64,
    t_base: f64,
    t: f64,
    out: &mut Vector<N>,
) {
    let sigma = (t - t_base) / h;
    *out = d[0];
    let mut p = 1.0;
    for i in 0..q {
        p *= (sigma + i as f64) / (i as f64 + 1.0);
        out.axpy(p, &d[i + 1], 1.0);
    }
}

/// Backward differences `d[j] = ∇^j v_0` (`j = 0..=q`) of values `v[i]` at `t − i h`
/// (`v` is overwritten).
fn differences_from_values<const N: usize>(
    v: &mut [Vector<N>; D_ROWS],
    q: usize,
    d: &mut [Vector<N>; D_ROWS],
) {
    d[0] = v[0];
    for j in 1..=q {
        for i in 0..=q - j {
            let next = v[i + 1];
            v[i] -= next;
        }
        d[j] = v[0];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::NoObserver;
    use crate::systems::{DeadZoneOscillator, LinearOscillator};

    const LIN: LinearOscillator = LinearOscillator { zeta: 0.05, force: 1.0, omega: 0.9 };
    const DZ: DeadZoneOscillator =
        DeadZoneOscillator { zeta: 0.05, b: 1.0, force: 0.1, amplitude: 1.5, omega: 1.3 };

    fn config(rtol: f64, atol: f64) -> BdfConfig {
        BdfConfig { rtol, atol, ..BdfConfig::default() }
    }

    /// Runs `periods` forcing periods with `stops` advance calls per period; returns the solver.
    fn run<S: ForcedSystem<2>>(
        sys: &S,
        cfg: BdfConfig,
        x0: Vector<2>,
        periods: usize,
        stops: usize,
    ) -> Bdf<2> {
        let mut s = Bdf::<2>::new(cfg);
        s.reset(0.0, &x0);
        let tp = sys.period();
        for k in 1..=periods * stops {
            let t_end = k as f64 * tp / stops as f64;
            s.advance(sys, t_end, &mut NoObserver).expect("integration failed");
            assert_eq!(s.time().to_bits(), t_end.to_bits(), "stop at {t_end} missed");
        }
        s
    }

    fn linear_error(cfg: BdfConfig) -> (f64, SolverStats) {
        let s = run(&LIN, cfg, LIN.steady_state(0.0), 20, 64);
        let exact = LIN.steady_state(s.time());
        ((s.state() - exact).amax(), s.stats())
    }

    #[test]
    fn bdf_linear_oscillator_tight_tolerance() {
        let (err, st) = linear_error(config(1e-11, 1e-13));
        println!("linear rtol 1e-11: err {err:.3e} {st:?}");
        assert!(err <= 1e-8, "error {err:e}");
    }

    #[test]
    fn bdf_linear_oscillator_error_scales_with_tolerance() {
        let mut errs = Vec::new();
        for rtol in [1e-6, 1e-8, 1e-10] {
            let (err, st) = linear_error(config(rtol, rtol * 1e-2));
            println!("linear rtol {rtol:e}: err {err:.3e} {st:?}");
            errs.push(err);
        }
        for w in errs.windows(2) {
            let ratio = w[0] / w[1];
            println!("error ratio per 100x rtol: {ratio:.1}");
            assert!(ratio > 10.0 && ratio < 1000.0, "ratio {ratio}");
        }
    }

    #[test]
    fn bdf_stats_reuse_jacobian_and_lu() {
        let (_, st) = linear_error(BdfConfig::default());
        println!("linear default cfg: {st:?}");
        assert!(st.steps > 100);
        assert!(st.lu_factorizations * 4 < st.steps, "{st:?}");
        assert!(st.jacobians * 20 < st.steps, "{st:?}");
        assert!(st.rhs_evals < 3 * st.steps, "{st:?}");
    }

    #[test]
    fn bdf_fixed_order_convergence() {
        let tp = LIN.period();
        // Steps per period at the coarse level for orders 1..=5.
        let n = [400usize, 200, 100, 64, 48];
        for (q, ndf) in (1..=5).flat_map(|q| [(q, false), (q, true)]) {
            let mut errs = [0.0; 2];
            for (lvl, e) in errs.iter_mut().enumerate() {
                let h = tp / (n[q - 1] << lvl) as f64;
                let cfg = BdfConfig {
                    rtol: 1e-14,
                    atol: 1e-14,
                    fixed_step: Some(h),
                    max_order: q,
                    ndf,
                    ..BdfConfig::default()
                };
                let s = run(&LIN, cfg, LIN.steady_state(0.0), 2, 1);
                *e = (s.state() - LIN.steady_state(s.time())).amax();
            }
            let p = (errs[0] / errs[1]).log2();
            println!(
                "order {q} ndf {ndf}: err {:.3e} -> {:.3e}, observed order {p:.3}",
                errs[0], errs[1]
            );
            assert!((p - q as f64).abs() < 0.3, "order {q}: observed {p}");
        }
    }

    #[test]
    fn bdf_exact_stop() {
        let mut s = Bdf::<2>::new(BdfConfig::default());
        s.reset(0.0, &Vector::<2>::new(0.3, -0.2));
        for t_end in [0.1, 0.1 + 1e-9, 0.7, 1.0 / 3.0 + 1.0, 2.0, 12.345_678_9] {
            s.advance(&DZ, t_end, &mut NoObserver).unwrap();
            assert_eq!(s.time().to_bits(), t_end.to_bits());
        }
    }

    /// Crude reference: classical RK4 with the piecewise field evaluated stage by stage.
    fn rk4_reference(
        sys: &DeadZoneOscillator,
        x0: Vector<2>,
        periods: usize,
        per: usize,
    ) -> Vector<2> {
        let h = sys.period() / per as f64;
        let mut x = x0;
        let (mut k1, mut k2, mut k3, mut k4) = (x, x, x, x);
        let f = |t: f64, x: &Vector<2>, out: &mut Vector<2>| sys.rhs(t, x, sys.region(x), out);
        for i in 0..periods * per {
            let t = i as f64 * h;
            f(t, &x, &mut k1);
            f(t + 0.5 * h, &(x + k1 * (0.5 * h)), &mut k2);
            f(t + 0.5 * h, &(x + k2 * (0.5 * h)), &mut k3);
            f(t + h, &(x + k3 * h), &mut k4);
            x += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        }
        x
    }

    /// The states at the 64 stops per period of 20 periods.
    fn dead_zone_trajectory(cfg: BdfConfig, x0: Vector<2>) -> (Vec<Vector<2>>, SolverStats) {
        let mut s = Bdf::<2>::new(cfg);
        s.reset(0.0, &x0);
        let tp = DZ.period();
        let mut out = Vec::with_capacity(20 * 64);
        for k in 1..=20 * 64 {
            s.advance(&DZ, k as f64 * tp / 64.0, &mut NoObserver).expect("integration failed");
            out.push(*s.state());
        }
        (out, s.stats())
    }

    /// RMS over the stops and final-point max-norm deviation of two trajectories.
    fn deviation(a: &[Vector<2>], b: &[Vector<2>]) -> (f64, f64) {
        let ss: f64 = a.iter().zip(b).map(|(x, y)| (x - y).amax().powi(2)).sum();
        ((ss / a.len() as f64).sqrt(), (a[a.len() - 1] - b[b.len() - 1]).amax())
    }

    #[test]
    fn bdf_dead_zone_converges_across_kinks() {
        let x0 = Vector::<2>::new(0.0, 0.0);
        let (reference, st) = dead_zone_trajectory(config(1e-12, 1e-14), x0);
        let xr = reference[reference.len() - 1];
        println!("dead zone reference rtol 1e-12: {xr:?} {st:?}");
        assert!(st.crossings > 0);
        let rk = rk4_reference(&DZ, x0, 20, 20000);
        let drk = (xr - rk).amax();
        println!("|bdf(1e-12) - rk4(20000/period)| = {drk:.3e}");
        assert!(drk < 1e-6);
        let mut errs = Vec::new();
        for rtol in [1e-6, 1e-8, 1e-10] {
            let (traj, st) = dead_zone_trajectory(config(rtol, rtol * 1e-2), x0);
            let (rms, last) = deviation(&traj, &reference);
            println!("dead zone rtol {rtol:e}: rms err {rms:.3e}, final err {last:.3e}, {st:?}");
            assert_eq!(st.crossings, 50);
            errs.push(rms);
        }
        for w in errs.windows(2) {
            let ratio = w[0] / w[1];
            println!("rms error ratio per 100x rtol: {ratio:.1}");
            assert!(ratio > 10.0 && ratio < 1000.0, "ratio {ratio}");
        }
    }

    #[test]
    fn bdf_kink_start_order2_is_not_costlier_than_restart() {
        let x0 = Vector::<2>::new(0.0, 0.0);
        let (reference, _) = dead_zone_trajectory(config(1e-12, 1e-14), x0);
        for rtol in [1e-6, 1e-9] {
            let mut steps = [0u64; 2];
            for (i, kink_start) in [KinkStart::Restart, KinkStart::Order2].into_iter().enumerate() {
                let cfg = BdfConfig { kink_start, ..config(rtol, rtol * 1e-2) };
                let (traj, st) = dead_zone_trajectory(cfg, x0);
                let (rms, _) = deviation(&traj, &reference);
                println!("rtol {rtol:e} {kink_start:?}: rms err {rms:.3e} {st:?}");
                steps[i] = st.steps;
            }
            assert!(steps[1] as f64 <= 1.02 * steps[0] as f64, "{steps:?}");
        }
    }

    #[test]
    fn bdf_starts_on_the_switching_surface() {
        // x = b exactly, pushed into contact: the first step must switch to region 1 at once.
        let sys = DeadZoneOscillator { force: 0.5, amplitude: 0.0, ..DZ };
        let mut s = Bdf::<2>::new(BdfConfig::default());
        s.reset(0.0, &Vector::<2>::new(1.0, 0.0));
        s.advance(&sys, 5.0, &mut NoObserver).unwrap();
        assert_eq!(s.time(), 5.0);
        assert!(s.stats().crossings >= 1, "{:?}", s.stats());
        // Static equilibrium in contact: x = b + F.
        let mut s2 = Bdf::<2>::new(BdfConfig::default());
        s2.reset(0.0, &Vector::<2>::new(1.5, 0.0));
        s2.advance(&sys, 5.0, &mut NoObserver).unwrap();
        assert!((s2.state()[0] - 1.5).abs() < 1e-9, "{:?}", s2.state());
        assert_eq!(s2.stats().crossings, 0);
        assert_eq!(s2.region(), 1);
    }

    /// `x' = x²` blows up at `t = 1` from `x(0) = 1`.
    struct BlowUp;
    impl ForcedSystem<1> for BlowUp {
        fn period(&self) -> f64 {
            1.0
        }
        fn rhs(&self, _t: f64, x: &Vector<1>, _r: Region, dx: &mut Vector<1>) {
            dx[0] = x[0] * x[0];
        }
        fn jacobian(&self, _t: f64, x: &Vector<1>, _r: Region, jac: &mut Matrix<1>) {
            jac[(0, 0)] = 2.0 * x[0];
        }
    }

    #[test]
    fn bdf_reports_failures() {
        let mut s = Bdf::<1>::new(BdfConfig { max_steps: 10, ..BdfConfig::default() });
        s.reset(0.0, &Vector::<1>::new(1.0));
        let e = s.advance(&BlowUp, 0.9, &mut NoObserver).unwrap_err();
        assert!(matches!(e, SolveError::TooManySteps { max_steps: 10, .. }), "{e:?}");
        let mut s = Bdf::<1>::new(BdfConfig::default());
        s.reset(0.0, &Vector::<1>::new(1.0));
        let e = s.advance(&BlowUp, 2.0, &mut NoObserver).unwrap_err();
        println!("blow-up: {e} after {:?}", s.stats());
        assert!(s.time() < 1.0 && s.time() > 0.99, "{}", s.time());
        let mut s = Bdf::<1>::new(BdfConfig::default());
        s.reset(0.0, &Vector::<1>::new(f64::NAN));
        let e = s.advance(&BlowUp, 2.0, &mut NoObserver).unwrap_err();
        assert!(matches!(e, SolveError::NonFinite { .. }), "{e:?}");
    }

    /// A 12-state stand-in for the face gear: a damped chain of six unit masses whose last
    /// coordinate is a dead-zone mesh with time-varying stiffness, forced at frequency `omega`.
    struct Chain12 {
        omega: f64,
    }

    impl Chain12 {
        const B: f64 = 0.5;
        fn stiffness(&self, t: f64) -> f64 {
            1.0 + 0.2 * (self.omega * t).cos()
        }
    }

    impl ForcedSystem<12> for Chain12 {
        fn period(&self) -> f64 {
            2.0 * std::f64::consts::PI / self.omega
        }
        fn region(&self, x: &Vector<12>) -> Region {
            crate::systems::deadzone_region(x[5], Self::B)
        }
        fn boundary(&self, x: &Vector<12>, from: Region, to: Region) -> f64 {
            crate::systems::deadzone_boundary(x[5], Self::B, from, to)
        }
        fn neighbour(&self, from: Region, to: Region) -> Region {
            crate::systems::deadzone_neighbour(from, to)
        }
        fn rhs(&self, t: f64, x: &Vector<12>, region: Region, dx: &mut Vector<12>) {
            let mut jac = Matrix::<12>::zeros();
            self.jacobian(t, x, region, &mut jac);
            *dx = jac * x;
            let shift = match region {
                1 => Self::B,
                -1 => -Self::B,
                _ => 0.0,
            };
            dx[11] += self.stiffness(t) * shift + 0.3 + 0.4 * (self.omega * t).cos();
        }
        fn jacobian(&self, t: f64, _x: &Vector<12>, region: Region, jac: &mut Matrix<12>) {
            jac.fill(0.0);
            let ks = [4.0, 2.0, 3.0, 1.5, 2.5, 0.0];
            for i in 0..6 {
                jac[(i, 6 + i)] = 1.0;
                // Springs to the ground and between neighbours, proportional damping.
                let mut kii = ks[i];
                if i > 0 {
                    kii += 1.0;
                    jac[(6 + i, i - 1)] = 1.0;
                    jac[(6 + i, 6 + i - 1)] = 0.02;
                }
                if i < 5 {
                    kii += 1.0;
                    jac[(6 + i, i + 1)] = 1.0;
                    jac[(6 + i, 6 + i + 1)] = 0.02;
                }
                if i == 5 && region != 0 {
                    kii += self.stiffness(t);
                }
                jac[(6 + i, i)] = -kii;
                jac[(6 + i, 6 + i)] = -0.02 * kii - 0.01;
            }
        }
    }

    #[test]
    fn bdf_twelve_state_chain_with_dead_zone() {
        let sys = Chain12 { omega: 1.1 };
        let tp = sys.period();
        let run12 = |rtol: f64| {
            let mut s =
                Bdf::<12>::new(BdfConfig { rtol, atol: rtol * 1e-2, ..BdfConfig::default() });
            s.reset(0.0, &Vector::<12>::zeros());
            let mut out = Vec::new();
            for k in 1..=10 * 64 {
                let t_end = k as f64 * tp / 64.0;
                s.advance(&sys, t_end, &mut NoObserver).expect("integration failed");
                assert_eq!(s.time().to_bits(), t_end.to_bits());
                out.push(*s.state());
            }
            (out, s.stats())
        };
        let (reference, st) = run12(1e-12);
        println!("chain12 rtol 1e-12: {st:?}");
        assert!(st.crossings > 0);
        for rtol in [1e-6, 1e-9] {
            let (traj, st) = run12(rtol);
            let err = traj.iter().zip(&reference).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max);
            println!(
                "chain12 rtol {rtol:e}: max err {err:.3e}, {:.0} steps/period, {st:?}",
                st.steps as f64 / 10.0
            );
            assert!(err < 2e4 * rtol, "{err}");
            assert!(st.lu_factorizations * 3 < st.steps && st.jacobians * 10 < st.steps, "{st:?}");
        }
    }

    #[test]
    fn bdf_catches_a_short_excursion_inside_one_step() {
        // In contact: x'' = 1 - (x - 1), x = 2 + 1.001 cos t dips below b = 1 for ~0.09 time
        // units around t = π, much shorter than the steps at loose tolerances.
        let sys = DeadZoneOscillator { zeta: 0.0, b: 1.0, force: 1.0, amplitude: 0.0, omega: 1.0 };
        for rtol in [1e-2, 1e-3, 1e-4, 1e-8] {
            let mut s = Bdf::<2>::new(BdfConfig { rtol, atol: rtol, ..BdfConfig::default() });
            s.reset(0.0, &Vector::<2>::new(3.001, 0.0));
            let mut regions = Vec::new();
            let mut obs = |_t0: f64, _t1: f64, _x: &Vector<2>, r: Region| {
                if regions.last() != Some(&r) {
                    regions.push(r);
                }
            };
            s.advance(&sys, 4.0, &mut obs).unwrap();
            println!("rtol {rtol:e}: regions {regions:?} {:?}", s.stats());
            assert_eq!(regions, vec![1, 0, 1], "rtol {rtol}");
            assert_eq!(s.stats().crossings, 2);
        }
    }

    #[test]
    fn bdf_lu_solves() {
        let a = Matrix::<3>::new(0.0, 2.0, 1.0, 1.0, -1.0, 3.0, 4.0, 1.0, 0.5);
        let mut lu = StackLu::<3>::new();
        assert!(lu.factor(&a));
        let x = Vector::<3>::new(1.0, -2.0, 0.5);
        let mut b = a * x;
        lu.solve(&mut b);
        assert!((b - x).amax() < 1e-14, "{b:?}");
        assert!(!lu.factor(&Matrix::<3>::zeros()));
    }
}
