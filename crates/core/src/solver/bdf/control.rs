//! One step of the Gear method and its step-size and order control (SciPy `bdf.py`): the
//! spacing towards the next stop, the predictor, the error test, the acceptance, and the choice
//! of the next order and step size.

use super::history::{change_d, interpolate, wrms};
use super::newton::NewtonOutcome;
use super::stops::Located;
use super::{
    Bdf, GROW_THRESHOLD, MAX_FACTOR, MAX_FAILURES, MIN_FACTOR, NEWTON_FAIL_FACTOR, NEWTON_MAXITER,
    ORDER_WAIT, SHRINK_THRESHOLD, STRETCH,
};
use crate::solver::{SolveError, StepObserver};
use crate::system::{ForcedSystem, Region, Vector};

/// One attempt at a step: where it goes and the corrector's predictor.
pub(super) struct Trial<const N: usize> {
    /// Step size of the attempt.
    pub(super) h: f64,
    /// End of the attempt.
    pub(super) t_new: f64,
    /// `c = h / α_q` of the iteration matrix `I − c J`.
    pub(super) c: f64,
    /// Predicted state `Σ_{j≤q} D_j`.
    pub(super) y_pred: Vector<N>,
    /// `ψ = Σ_j γ_j D_j / α_q`.
    pub(super) psi: Vector<N>,
    /// A short last step before a stop, off the grid: the history is re-gridded to the old
    /// spacing after it.
    side_step: bool,
}

/// What the crossing check made of a trial step that passed the error test.
enum Passed {
    /// Accept it; `Some(r)`: it ends on the surface, and the field of `r` follows.
    Accept(Option<Region>),
    /// Not taken: a crossing inside it is now pending, or the region was switched at its start.
    Handled,
}

impl<const N: usize> Bdf<N> {
    /// Takes one accepted step towards `t_end` (or towards a pending crossing), or locates a
    /// crossing inside the trial step and returns without moving.
    pub(super) fn step<S: ForcedSystem<N>, O: StepObserver<N>>(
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
            let trial = self.trial(target, r, min_step, failures)?;
            let (q, h) = (self.order, trial.h);
            let outcome = self.correct(sys, &trial, &w, &mut y_new, &mut dsum, &mut jac_fresh);
            let n_iter = match outcome {
                NewtonOutcome::Converged(n) => n,
                NewtonOutcome::Failed(nonfinite) => {
                    self.newton_failed(nonfinite, h, &mut failures)?;
                    continue;
                }
            };
            let safety =
                0.9 * (2 * NEWTON_MAXITER + 1) as f64 / (2 * NEWTON_MAXITER + n_iter) as f64;
            let error_norm = self.error_const[q] * wrms(&dsum, &w);
            if self.config.fixed_step.is_none() && !(error_norm <= 1.0) {
                self.error_test_failed(error_norm, safety, h, &mut failures)?;
                continue;
            }
            let cross_to =
                match self.check_crossing(sys, &trial, target, to_cross, &y_new, &dsum)? {
                    Passed::Accept(cross_to) => cross_to,
                    Passed::Handled => return Ok(()),
                };
            self.accept(t, trial.t_new, &y_new, &dsum, observer)?;
            if let Some(to) = cross_to {
                return self.enter_region(sys, to, true);
            }
            if trial.side_step {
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

    /// The next attempt over the remaining `r` to `target`: the stop is reached in equal steps
    /// of at most the wanted size; the history is re-sampled to that spacing and the predictor
    /// formed.
    fn trial(
        &mut self,
        target: f64,
        r: f64,
        min_step: f64,
        failures: u32,
    ) -> Result<Trial<N>, SolveError> {
        let t = self.t;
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
        Ok(Trial { h, t_new, c, y_pred, psi, side_step })
    }

    /// A failed corrector: give up (too many failures, or fixed steps), or retry smaller.
    fn newton_failed(
        &mut self,
        nonfinite: bool,
        h: f64,
        failures: &mut u32,
    ) -> Result<(), SolveError> {
        let t = self.t;
        self.stats.rejected += 1;
        *failures += 1;
        if *failures >= MAX_FAILURES || self.config.fixed_step.is_some() {
            return Err(if nonfinite {
                SolveError::NonFinite { t }
            } else {
                SolveError::TooManyFailures { t, failures: *failures }
            });
        }
        self.h_want = h * NEWTON_FAIL_FACTOR;
        self.n_equal = 0;
        Ok(())
    }

    /// A failed error test: give up, or retry with the step the error asks for (and one order
    /// lower after three failures).
    fn error_test_failed(
        &mut self,
        error_norm: f64,
        safety: f64,
        h: f64,
        failures: &mut u32,
    ) -> Result<(), SolveError> {
        let q = self.order;
        self.stats.rejected += 1;
        *failures += 1;
        if *failures >= MAX_FAILURES {
            return Err(SolveError::TooManyFailures { t: self.t, failures: *failures });
        }
        let factor = (safety * error_norm.powf(-1.0 / (q as f64 + 1.0))).max(MIN_FACTOR);
        self.h_want = h * factor;
        if *failures >= 3 && self.order > 1 {
            self.order -= 1;
        }
        self.n_equal = 0;
        Ok(())
    }

    /// Does the trial step that passed leave the current region? A pending crossing's step ends
    /// on its surface; otherwise the region at the trial's end (and, when it is unchanged, at
    /// its midpoint: out and back within one step) decides whether to search for a crossing.
    fn check_crossing<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        trial: &Trial<N>,
        target: f64,
        to_cross: bool,
        y_new: &Vector<N>,
        dsum: &Vector<N>,
    ) -> Result<Passed, SolveError> {
        let (t, h, q) = (self.t, trial.h, self.order);
        let pending = self.cross.map(|c| c.1).unwrap_or(self.region);
        if to_cross && trial.t_new == target {
            return Ok(Passed::Accept(Some(pending)));
        }
        let mut to = sys.region(y_new);
        let mut s_hi = 1.0;
        let dt = self.trial_history(dsum);
        if to == self.region {
            // Out and back within one step (a grazing contact): look at the midpoint.
            let mut mid = Vector::<N>::zeros();
            interpolate(&dt, q, 1.0, 0.0, -0.5, &mut mid);
            to = sys.region(&mid);
            s_hi = 0.5;
        }
        if to == self.region {
            return Ok(Passed::Accept(None));
        }
        match self.locate(sys, &dt, h, to, s_hi) {
            Located::Nowhere => Ok(Passed::Accept(None)),
            Located::AtEnd => Ok(Passed::Accept(Some(to))),
            Located::Inside(s) => {
                self.cross = Some((t + s * h, to));
                Ok(Passed::Handled)
            }
            Located::AtStart if self.switched_at != t => {
                self.switched_at = t;
                self.enter_region(sys, to, false)?;
                Ok(Passed::Handled)
            }
            // Chattering on the surface: accept the trial as an ordinary step.
            Located::AtStart => Ok(Passed::Accept(None)),
        }
    }

    /// Accepts the trial step from `t` to `t_new`: the history moves to the new point.
    fn accept<O: StepObserver<N>>(
        &mut self,
        t: f64,
        t_new: f64,
        y_new: &Vector<N>,
        dsum: &Vector<N>,
        observer: &mut O,
    ) -> Result<(), SolveError> {
        if !y_new.iter().all(|v| v.is_finite()) {
            return Err(SolveError::NonFinite { t: t_new });
        }
        let q = self.order;
        let d = &mut self.d;
        d[q + 2] = dsum - d[q + 1];
        d[q + 1] = *dsum;
        for i in (0..=q).rev() {
            let next = d[i + 1];
            d[i] += next;
        }
        self.t = t_new;
        self.x = *y_new;
        self.stats.steps += 1;
        self.lu_age += 1;
        self.jac_age += 1;
        observer.on_step(t, t_new, &self.x, self.region);
        Ok(())
    }

    /// Order and step-size selection (SciPy `bdf.py`), after `min(q, ORDER_WAIT) + 1` steps at
    /// constant spacing (SciPy waits `q + 1`; waiting less shortens the climb back to order 5
    /// after each kink restart).
    pub(super) fn select_order(&mut self, error_norm: f64, safety: f64, w: &Vector<N>, h: f64) {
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
}
