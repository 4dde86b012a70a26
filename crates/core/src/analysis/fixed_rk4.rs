//! Test-only fixed-step classical RK4 implementing [`Solver`] (no kink handling: each step uses
//! the field of the region of its start state). The real, period-locked RK4 lives in
//! `solver::rk4`; this one only lets the analysis be tested on its own.

use crate::solver::{SolveError, Solver, SolverStats, StepObserver};
use crate::system::{ForcedSystem, Vector};

/// Classical RK4 with `steps_per_period` steps per forcing period (shortened to end exactly on
/// every requested stop).
pub(crate) struct FixedRk4<const N: usize> {
    steps_per_period: u32,
    t: f64,
    x: Vector<N>,
    stats: SolverStats,
}

impl<const N: usize> FixedRk4<N> {
    pub(crate) fn new(steps_per_period: u32) -> Self {
        Self { steps_per_period, t: 0.0, x: Vector::<N>::zeros(), stats: SolverStats::default() }
    }
}

impl<const N: usize> Solver<N> for FixedRk4<N> {
    fn reset(&mut self, t0: f64, x0: &Vector<N>) {
        self.t = t0;
        self.x = *x0;
        self.stats = SolverStats::default();
    }

    fn advance<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        t_end: f64,
        observer: &mut O,
    ) -> Result<(), SolveError> {
        let h0 = sys.period() / self.steps_per_period as f64;
        let span = t_end - self.t;
        let n = ((span / h0) - 1e-9).ceil().max(1.0) as u64;
        let h = span / n as f64;
        let (mut k1, mut k2, mut k3, mut k4) = (
            Vector::<N>::zeros(),
            Vector::<N>::zeros(),
            Vector::<N>::zeros(),
            Vector::<N>::zeros(),
        );
        for i in 0..n {
            let t0 = self.t;
            let t1 = if i + 1 == n { t_end } else { t0 + h };
            let r = sys.region(&self.x);
            let x = self.x;
            sys.rhs(t0, &x, r, &mut k1);
            sys.rhs(t0 + 0.5 * h, &(x + 0.5 * h * k1), r, &mut k2);
            sys.rhs(t0 + 0.5 * h, &(x + 0.5 * h * k2), r, &mut k3);
            sys.rhs(t0 + h, &(x + h * k3), r, &mut k4);
            self.x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            self.t = t1;
            self.stats.steps += 1;
            self.stats.rhs_evals += 4;
            if !self.x.iter().all(|v| v.is_finite()) {
                return Err(SolveError::NonFinite { t: t1 });
            }
            observer.on_step(t0, t1, &self.x, r);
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
