//! The corrector of the Gear method: the modified Newton iteration on `I − c J` (`c = h / α_q`),
//! with a small partial-pivoting LU on the stack (nalgebra's `LU` needs a `DimMin` bound that a
//! generic `const N` cannot prove) and the rules for reusing the Jacobian and the factors.

// Index loops over the matrix mirror the LAPACK formulas.
#![allow(clippy::needless_range_loop)]

use super::control::Trial;
use super::history::wrms;
use super::{Bdf, JAC_MAX_AGE, LU_GAMMA_CHANGE, LU_MAX_AGE, NEWTON_MAXITER, NEWTON_TOL};
use crate::system::{ForcedSystem, Matrix, Vector};

/// LU factorisation with partial pivoting of a stack matrix (LAPACK `getrf` layout: unit lower
/// factor below the diagonal, upper factor on and above it, row interchanges in `piv`).
#[derive(Debug, Clone, Copy)]
pub(super) struct StackLu<const N: usize> {
    lu: Matrix<N>,
    piv: [usize; N],
}

impl<const N: usize> StackLu<N> {
    pub(super) fn new() -> Self {
        StackLu { lu: Matrix::<N>::identity(), piv: [0; N] }
    }

    /// Factorises `a` in place of the previous factors; false when `a` is (numerically) singular.
    pub(super) fn factor(&mut self, a: &Matrix<N>) -> bool {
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
    pub(super) fn solve(&self, b: &mut Vector<N>) {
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

/// How a Newton iteration ended.
pub(super) enum NewtonOutcome {
    /// Converged after this many iterations.
    Converged(usize),
    /// Diverged or too slow; `true` when a non-finite value was met.
    Failed(bool),
}

impl<const N: usize> Bdf<N> {
    /// The corrector of one attempt: the Newton iteration, with the Jacobian and the LU of
    /// `I − c J` refreshed when stale (a failure with an old Jacobian retries with a new one).
    /// `y` gets the corrected state, `dsum` the correction; `jac_fresh`: the Jacobian was
    /// evaluated during this step.
    pub(super) fn correct<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        trial: &Trial<N>,
        w: &Vector<N>,
        y: &mut Vector<N>,
        dsum: &mut Vector<N>,
        jac_fresh: &mut bool,
    ) -> NewtonOutcome {
        let (t_new, c) = (trial.t_new, trial.c);
        loop {
            if !self.jac_valid || (self.jac_age >= JAC_MAX_AGE && !*jac_fresh) {
                sys.jacobian(t_new, &trial.y_pred, self.region, &mut self.jac);
                self.stats.jacobians += 1;
                self.jac_valid = true;
                self.jac_age = 0;
                self.lu_valid = false;
                *jac_fresh = true;
            }
            if !self.lu_valid
                || (c / self.c_lu - 1.0).abs() > LU_GAMMA_CHANGE
                || self.lu_age >= LU_MAX_AGE
            {
                let m = Matrix::<N>::identity() - self.jac * c;
                self.stats.lu_factorizations += 1;
                if !self.lu.factor(&m) {
                    self.lu_valid = false;
                    return NewtonOutcome::Failed(!m.iter().all(|v| v.is_finite()));
                }
                self.lu_valid = true;
                self.c_lu = c;
                self.lu_age = 0;
                self.conv_rate = 1.0;
            }
            match self.newton(sys, trial, w, y, dsum) {
                NewtonOutcome::Converged(n) => return NewtonOutcome::Converged(n),
                NewtonOutcome::Failed(nonfinite) => {
                    self.lu_valid = false;
                    if !*jac_fresh {
                        self.jac_valid = false;
                        continue;
                    }
                    return NewtonOutcome::Failed(nonfinite);
                }
            }
        }
    }

    /// Modified Newton iteration for `d` in `y = y_pred + d`, `d − c f(t, y) + ψ = 0`.
    fn newton<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        trial: &Trial<N>,
        w: &Vector<N>,
        y: &mut Vector<N>,
        dsum: &mut Vector<N>,
    ) -> NewtonOutcome {
        let (t_new, c, y_pred, psi) = (trial.t_new, trial.c, &trial.y_pred, &trial.psi);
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
}
