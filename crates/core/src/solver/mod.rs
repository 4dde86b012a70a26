//! Integrators for [`ForcedSystem`]s: the Gear method (variable-order variable-step BDF,
//! [`bdf`]), Dormand–Prince 5(4) ([`dp5`]) and the period-locked explicit Runge–Kutta schemes
//! ([`period_locked`]; tableaux in `tableau`, the shared crossing search in `crossing`, the list
//! of method names in [`method`]).
//!
//! All three share one contract, [`Solver`]: `advance(sys, t_end, observer)` integrates from the
//! current time to `t_end` and reports the state there, stopping on every switching surface of a
//! piecewise-smooth field so that no step straddles a kink, and reporting every accepted step to
//! a [`StepObserver`]. The Gear method and Dormand–Prince shorten (or split) their last steps
//! to land on a stop, so a stop is a point of their trajectory; the period-locked schemes keep
//! their grid, and a stop between grid points is a side step from the grid trajectory or, with
//! `dense_stops`, the Hermite interpolant of the step that passes it.

pub mod affine;
pub mod bdf;
pub(crate) mod crossing;
pub mod dp5;
/// The exact dead-zone oscillator, the kink reference of every solver's tests.
#[cfg(test)]
#[path = "exact_dead_zone_tests.rs"]
mod exact_dead_zone;
pub mod method;
pub mod period_locked;
pub(crate) mod tableau;

use crate::system::{ForcedSystem, Region, Vector};

pub use affine::{Affine, AffineConfig, AffineError, MapCache};
pub use bdf::{Bdf, BdfConfig};
pub use dp5::{Dp5, Dp5Config};
pub use method::Method;
pub use period_locked::{PeriodLocked, PeriodLockedConfig, Rk4, Rk4Config, Scheme};

/// Work counters of one integration, cumulative since the last [`Solver::reset`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolverStats {
    /// Accepted steps.
    pub steps: u64,
    /// Right-hand-side evaluations.
    pub rhs_evals: u64,
    /// Jacobian evaluations (Gear method).
    pub jacobians: u64,
    /// LU factorizations of the Newton iteration matrix (Gear method).
    pub lu_factorizations: u64,
    /// Rejected steps (error test or Newton failures).
    pub rejected: u64,
    /// Switching-surface crossings located and stepped to.
    pub crossings: u64,
}

/// Why an integration stopped before reaching its target time.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolveError {
    /// The step size fell below what the floating-point time can resolve.
    #[error("step size {h:e} too small at t = {t}")]
    StepSizeTooSmall {
        /// Time of the failure.
        t: f64,
        /// Step size attempted.
        h: f64,
    },
    /// The step budget ([`max_steps`](BdfConfig::max_steps)) was used up.
    #[error("step budget of {max_steps} steps exhausted at t = {t}")]
    TooManySteps {
        /// Time reached.
        t: f64,
        /// The budget.
        max_steps: u64,
    },
    /// The state or its derivative became NaN or infinite.
    #[error("state became non-finite at t = {t}")]
    NonFinite {
        /// Time of the failure.
        t: f64,
    },
    /// Too many consecutive error-test or Newton failures.
    #[error("{failures} consecutive step failures at t = {t}")]
    TooManyFailures {
        /// Time of the failure.
        t: f64,
        /// Consecutive failures.
        failures: u32,
    },
    /// The exact piecewise-linear propagation cannot take this system.
    #[error(transparent)]
    Affine(#[from] AffineError),
}

/// Receives every accepted step: it went from `t0` to `t1` with the smooth field of `region`
/// (constant over the step, since steps end on switching surfaces) and ended in state `x1`.
pub trait StepObserver<const N: usize> {
    /// Called once per accepted step.
    fn on_step(&mut self, t0: f64, t1: f64, x1: &Vector<N>, region: Region);
}

/// An observer that ignores every step.
pub struct NoObserver;

impl<const N: usize> StepObserver<N> for NoObserver {
    #[inline]
    fn on_step(&mut self, _t0: f64, _t1: f64, _x1: &Vector<N>, _region: Region) {}
}

impl<const N: usize, F: FnMut(f64, f64, &Vector<N>, Region)> StepObserver<N> for F {
    #[inline]
    fn on_step(&mut self, t0: f64, t1: f64, x1: &Vector<N>, region: Region) {
        self(t0, t1, x1, region)
    }
}

/// True when every component of `v` is finite: one sum in four independent lanes (a NaN or an
/// infinity anywhere makes it non-finite), cheaper per step than a sequential fold.
#[inline(always)]
pub(crate) fn all_finite<const N: usize>(v: &Vector<N>) -> bool {
    let a = v.as_slice();
    let mut s = [0.0f64; 4];
    let mut chunks = a.chunks_exact(4);
    for c in &mut chunks {
        for (acc, x) in s.iter_mut().zip(c) {
            *acc += *x;
        }
    }
    for (acc, x) in s.iter_mut().zip(chunks.remainder()) {
        *acc += *x;
    }
    ((s[0] + s[1]) + (s[2] + s[3])).is_finite()
}

/// The common contract of the integrators. A solver value is its own workspace (stages,
/// history, Jacobian, LU): allocated once, reused for every step and every job.
pub trait Solver<const N: usize> {
    /// Start afresh at `(t0, x0)`: clears the step history and the statistics.
    fn reset(&mut self, t0: f64, x0: &Vector<N>);

    /// Integrate from the current time to exactly `t_end` (> current time), stopping on every
    /// region change, reporting each accepted step to `observer`. `sys` must be the same system
    /// from one reset to the next: solvers keep what they derived from it (stage derivatives,
    /// Jacobians, the RK4 forcing table).
    fn advance<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        t_end: f64,
        observer: &mut O,
    ) -> Result<(), SolveError>;

    /// Current time.
    fn time(&self) -> f64;

    /// Current state.
    fn state(&self) -> &Vector<N>;

    /// Work counters since the last reset.
    fn stats(&self) -> SolverStats;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_finite_sees_any_bad_component() {
        let mut v = Vector::<12>::from_fn(|i, _| i as f64 - 5.5);
        assert!(all_finite(&v));
        for i in 0..12 {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let keep = v[i];
                v[i] = bad;
                assert!(!all_finite(&v), "component {i} = {bad}");
                v[i] = keep;
            }
        }
        let mut w = Vector::<2>::new(1.0, 2.0);
        assert!(all_finite(&w));
        w[1] = f64::NAN;
        assert!(!all_finite(&w));
    }
}
