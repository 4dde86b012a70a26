//! Dormand–Prince 5(4) with FSAL, Hairer's PI step-size controller and initial-step heuristic,
//! and exact stops on switching surfaces.
//!
//! Every trial step integrates the smooth field of the current region. When an accepted step ends
//! in another region (a dead-zone kink `|λ| = b` of `g(λ)` in docs/model.md Eq. 12), the crossing
//! time is located on the step's continuous extension (Hairer's dense output of order 4) as a root
//! of [`ForcedSystem::boundary`], and a real step is taken from the step's start exactly to it;
//! integration continues from there with the neighbouring region's field. No step straddles a
//! kink, so the error estimate and the order remain those of the smooth method.
//!
//! Stops (`t_end` of [`Solver::advance`]) shorten the last step to land on them exactly; the
//! step size wanted before the shortening is kept for the next call. Regions are compared at
//! step ends only (a contact shorter than a step is not seen). A state held on a surface by the
//! field (a sliding mode, impossible for the continuous dead-zone field) is never stepped across
//! by more than the tolerance: the step size collapses and the budget runs out
//! ([`SolveError::TooManySteps`]) rather than return a wrong answer.
//!
//! Reference: E. Hairer, S. P. Nørsett, G. Wanner, *Solving Ordinary Differential Equations I*,
//! §II.4–II.6 and the code DOPRI5.

// `!(x > 0.0)` and friends are deliberate: they send NaN down the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::crossing::{illinois, Bracket, Crossing, DENSE_ROOT_TOL, MAX_STALLED, STALL_FRACTION};
use super::tableau::{DP5, DP5_DENSE, DP5_ERROR};
use super::{SolveError, Solver, SolverStats, StepObserver};
use crate::system::{ForcedSystem, Region, Vector};

/// Settings of the Dormand–Prince 5(4) integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dp5Config {
    /// Relative tolerance of the weighted RMS error norm.
    pub rtol: f64,
    /// Absolute tolerance of the weighted RMS error norm.
    pub atol: f64,
    /// Step budget since the last reset (accepted and rejected steps).
    pub max_steps: u64,
    /// Largest step size (`0` = no limit).
    pub h_max: f64,
    /// First step size (`0` = Hairer's automatic choice).
    pub h_init: f64,
    /// `Some(h)`: no error control, every step has length `h` (shortened only to stop at a
    /// target time or a switching surface). For convergence-order studies.
    pub fixed_step: Option<f64>,
}

impl Default for Dp5Config {
    fn default() -> Self {
        Dp5Config {
            rtol: 1e-9,
            atol: 1e-11,
            max_steps: 50_000_000,
            h_max: 0.0,
            h_init: 0.0,
            fixed_step: None,
        }
    }
}

// The Dormand–Prince 5(4) coefficients, named as in DOPRI5, from the tableau data.
const C2: f64 = DP5.c[1];
const C3: f64 = DP5.c[2];
const C4: f64 = DP5.c[3];
const C5: f64 = DP5.c[4];
const A21: f64 = DP5.a[1][0];
const A31: f64 = DP5.a[2][0];
const A32: f64 = DP5.a[2][1];
const A41: f64 = DP5.a[3][0];
const A42: f64 = DP5.a[3][1];
const A43: f64 = DP5.a[3][2];
const A51: f64 = DP5.a[4][0];
const A52: f64 = DP5.a[4][1];
const A53: f64 = DP5.a[4][2];
const A54: f64 = DP5.a[4][3];
const A61: f64 = DP5.a[5][0];
const A62: f64 = DP5.a[5][1];
const A63: f64 = DP5.a[5][2];
const A64: f64 = DP5.a[5][3];
const A65: f64 = DP5.a[5][4];
const A71: f64 = DP5.a[6][0];
const A73: f64 = DP5.a[6][2];
const A74: f64 = DP5.a[6][3];
const A75: f64 = DP5.a[6][4];
const A76: f64 = DP5.a[6][5];
const E1: f64 = DP5_ERROR[0];
const E3: f64 = DP5_ERROR[2];
const E4: f64 = DP5_ERROR[3];
const E5: f64 = DP5_ERROR[4];
const E6: f64 = DP5_ERROR[5];
const E7: f64 = DP5_ERROR[6];
const D1: f64 = DP5_DENSE[0];
const D3: f64 = DP5_DENSE[2];
const D4: f64 = DP5_DENSE[3];
const D5: f64 = DP5_DENSE[4];
const D6: f64 = DP5_DENSE[5];
const D7: f64 = DP5_DENSE[6];

// PI controller (Hairer's DOPRI5 defaults).
const BETA: f64 = 0.04;
const EXPO1: f64 = 0.2 - BETA * 0.75;
const SAFE: f64 = 0.9;
/// Largest shrink factor `1/fac1` and largest growth `fac2` of one step.
const FACC1: f64 = 1.0 / 0.2;
const FACC2: f64 = 1.0 / 10.0;
/// A step that would leave less than this fraction of itself before a stop is stretched to it.
const STRETCH: f64 = 1.01;
/// Non-finite trial steps in a row (each retried with a 10× smaller step) before giving up.
const MAX_NONFINITE: u32 = 10;

/// Dormand–Prince 5(4) for a [`ForcedSystem`] (see the module documentation).
///
/// Six right-hand-side evaluations per step (FSAL), one more per crossing plus the crossing step
/// itself. Stages live in the struct: no allocation.
#[derive(Debug, Clone)]
pub struct Dp5<const N: usize> {
    config: Dp5Config,
    t: f64,
    y: Vector<N>,
    region: Region,
    /// Region, first derivative and first step size have been set (at the first advance).
    started: bool,
    /// `k1 = f(t, y)` in `region` is current (FSAL).
    k1_valid: bool,
    /// Step size for the next step.
    h: f64,
    /// Previous accepted error norm (the PI controller's memory).
    facold: f64,
    last_rejected: bool,
    k1: Vector<N>,
    k2: Vector<N>,
    k3: Vector<N>,
    k4: Vector<N>,
    k5: Vector<N>,
    k6: Vector<N>,
    k7: Vector<N>,
    y_new: Vector<N>,
    tmp: Vector<N>,
    stats: SolverStats,
    stalled: u32,
}

impl<const N: usize> Dp5<N> {
    /// A solver with the given settings, at `t = 0`, `y = 0` until [`Solver::reset`].
    pub fn new(config: Dp5Config) -> Self {
        let z = Vector::<N>::zeros();
        Dp5 {
            config,
            t: 0.0,
            y: z,
            region: 0,
            started: false,
            k1_valid: false,
            h: 0.0,
            facold: 1e-4,
            last_rejected: false,
            k1: z,
            k2: z,
            k3: z,
            k4: z,
            k5: z,
            k6: z,
            k7: z,
            y_new: z,
            tmp: z,
            stats: SolverStats::default(),
            stalled: 0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &Dp5Config {
        &self.config
    }

    /// Region whose field the solver integrates next.
    pub fn region(&self) -> Region {
        self.region
    }

    /// Step size the next step will try.
    pub fn step_size(&self) -> f64 {
        self.h
    }

    /// Weighted RMS norm of `v` with the scale `atol + rtol max(|y|, |y_new|)`.
    #[inline]
    fn norm(&self, v: &Vector<N>) -> f64 {
        let (rtol, atol) = (self.config.rtol, self.config.atol);
        let mut sum = 0.0;
        for i in 0..N {
            let sk = atol + rtol * self.y[i].abs().max(self.y_new[i].abs());
            let e = v[i] / sk;
            sum += e * e;
        }
        (sum / N as f64).sqrt()
    }

    #[inline]
    fn eval_k1<S: ForcedSystem<N>>(&mut self, sys: &S) {
        sys.rhs(self.t, &self.y, self.region, &mut self.k1);
        self.stats.rhs_evals += 1;
        self.k1_valid = true;
    }

    /// Hairer's initial step size (HINIT, order 5), with `k1 = f(t, y)` already evaluated.
    fn initial_step<S: ForcedSystem<N>>(&mut self, sys: &S, t_end: f64) -> f64 {
        let (rtol, atol) = (self.config.rtol, self.config.atol);
        let n = N as f64;
        let (mut dnf, mut dny) = (0.0, 0.0);
        for i in 0..N {
            let sk = atol + rtol * self.y[i].abs();
            dnf += (self.k1[i] / sk).powi(2);
            dny += (self.y[i] / sk).powi(2);
        }
        let (dnf, dny) = (dnf / n, dny / n);
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 { 1e-6 } else { (dny / dnf).sqrt() * 0.01 };
        let span = t_end - self.t;
        h = h.min(self.h_limit()).min(span);
        // Explicit Euler step, then the second-derivative estimate.
        self.tmp = self.y + self.k1 * h;
        sys.rhs(self.t + h, &self.tmp, self.region, &mut self.k2);
        self.stats.rhs_evals += 1;
        let mut der2 = 0.0;
        for i in 0..N {
            let sk = atol + rtol * self.y[i].abs();
            der2 += ((self.k2[i] - self.k1[i]) / sk).powi(2);
        }
        let der2 = (der2 / n).sqrt() / h;
        let der12 = der2.abs().max(dnf.sqrt());
        let h1 = if der12 <= 1e-15 {
            (h.abs() * 1e-3).max(1e-6)
        } else {
            (0.01 / der12).powf(1.0 / 5.0)
        };
        (100.0 * h).min(h1).min(self.h_limit())
    }

    #[inline]
    fn h_limit(&self) -> f64 {
        if self.config.h_max > 0.0 {
            self.config.h_max
        } else {
            f64::INFINITY
        }
    }

    /// Stages 2..6 (and 7, the FSAL derivative at the end, when `with_k7`) and the fifth-order
    /// solution `y_new` of a step of length `h` from `(t, y)` ending at `t1`, in `region`.
    #[inline]
    fn stages<S: ForcedSystem<N>>(&mut self, sys: &S, h: f64, t1: f64, with_k7: bool) {
        let (t, r) = (self.t, self.region);
        self.tmp = self.y + self.k1 * (h * A21);
        sys.rhs(t + C2 * h, &self.tmp, r, &mut self.k2);
        self.tmp = self.y + (self.k1 * A31 + self.k2 * A32) * h;
        sys.rhs(t + C3 * h, &self.tmp, r, &mut self.k3);
        self.tmp = self.y + (self.k1 * A41 + self.k2 * A42 + self.k3 * A43) * h;
        sys.rhs(t + C4 * h, &self.tmp, r, &mut self.k4);
        self.tmp = self.y + (self.k1 * A51 + self.k2 * A52 + self.k3 * A53 + self.k4 * A54) * h;
        sys.rhs(t + C5 * h, &self.tmp, r, &mut self.k5);
        self.tmp = self.y
            + (self.k1 * A61 + self.k2 * A62 + self.k3 * A63 + self.k4 * A64 + self.k5 * A65) * h;
        sys.rhs(t1, &self.tmp, r, &mut self.k6);
        self.y_new = self.y
            + (self.k1 * A71 + self.k3 * A73 + self.k4 * A74 + self.k5 * A75 + self.k6 * A76) * h;
        self.stats.rhs_evals += 5;
        if with_k7 {
            sys.rhs(t1, &self.y_new, r, &mut self.k7);
            self.stats.rhs_evals += 1;
        }
    }

    /// Error norm of the last trial step of length `h`.
    #[inline]
    fn error(&mut self, h: f64) -> f64 {
        self.tmp = (self.k1 * E1
            + self.k3 * E3
            + self.k4 * E4
            + self.k5 * E5
            + self.k6 * E6
            + self.k7 * E7)
            * h;
        let e = self.tmp;
        self.norm(&e)
    }

    /// The continuous extension of the last trial step (length `h`) at fraction `theta`.
    #[inline]
    fn dense(&self, h: f64, theta: f64, out: &mut Vector<N>) {
        let th1 = 1.0 - theta;
        for i in 0..N {
            let ydiff = self.y_new[i] - self.y[i];
            let bspl = h * self.k1[i] - ydiff;
            let r4 = ydiff - h * self.k7[i] - bspl;
            let r5 = h
                * (D1 * self.k1[i]
                    + D3 * self.k3[i]
                    + D4 * self.k4[i]
                    + D5 * self.k5[i]
                    + D6 * self.k6[i]
                    + D7 * self.k7[i]);
            out[i] = self.y[i] + theta * (ydiff + th1 * (bspl + theta * (r4 + th1 * r5)));
        }
    }

    /// The accepted trial step of length `h` is in region `to != region` at the fraction `end`
    /// of the step (`1`: its end; less: a surface crossed and crossed back inside the step,
    /// [`ForcedSystem::excursion`]): locate the crossing on the dense output and step exactly
    /// to it, or decide what else to do with the trial (`AcceptThen` for `end < 1`: the dense
    /// output is not across there after all, the step stands as it is).
    #[cold]
    fn cross<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        h: f64,
        t_new: f64,
        to: Region,
        end: f64,
        obs: &mut O,
    ) -> Crossing {
        let from = self.region;
        let g0 = sys.boundary(&self.y, from, to);
        if !(g0 > 0.0) {
            // On (or past) the surface already: the crossing is here.
            if self.stalled >= MAX_STALLED {
                // Held on the surface (a sliding mode, or rounding at a grazing contact): take
                // the trial step across only when it moves the state by less than the tolerance.
                self.tmp = self.y_new - self.y;
                let d = self.tmp;
                return if self.norm(&d) <= 1.0 {
                    Crossing::AcceptThen(to)
                } else {
                    Crossing::Retry
                };
            }
            self.region = sys.neighbour(from, to);
            self.stats.crossings += 1;
            self.stalled += 1;
            self.eval_k1(sys);
            return Crossing::Handled;
        }
        let mut xs = Vector::<N>::zeros();
        let g1 = if end < 1.0 {
            self.dense(h, end, &mut xs);
            sys.boundary(&xs, from, to)
        } else {
            sys.boundary(&self.y_new, from, to)
        };
        if !(g1 <= 0.0) {
            return Crossing::AcceptThen(to);
        }
        // First sign change on a coarse scan of the dense output, then the Illinois search.
        let (mut lo, mut glo, mut hi, mut ghi) = (0.0, g0, end, g1);
        for theta in [0.25 * end, 0.5 * end, 0.75 * end] {
            self.dense(h, theta, &mut xs);
            let g = sys.boundary(&xs, from, to);
            if g > 0.0 {
                (lo, glo) = (theta, g);
            } else {
                (hi, ghi) = (theta, g);
                break;
            }
        }
        let theta = illinois(
            |th| {
                self.dense(h, th, &mut xs);
                sys.boundary(&xs, from, to)
            },
            Bracket { a: lo, ga: glo, b: hi, gb: ghi },
            DENSE_ROOT_TOL,
        );
        let entered = sys.neighbour(from, to);
        let h_star = theta * h;
        let t_star = self.t + h_star;
        self.stats.crossings += 1;
        if t_star >= t_new || theta >= 1.0 {
            return Crossing::AcceptThen(entered);
        }
        self.stages(sys, h_star, t_star, false);
        if !super::all_finite(&self.y_new) {
            // Keep the full trial step (finite) rather than a broken crossing step.
            return Crossing::AcceptThen(entered);
        }
        let t0 = self.t;
        self.t = t_star;
        self.y = self.y_new;
        self.stats.steps += 1;
        self.stalled = if theta > STALL_FRACTION { 0 } else { self.stalled + 1 };
        obs.on_step(t0, t_star, &self.y, from);
        self.region = entered;
        self.eval_k1(sys);
        Crossing::Handled
    }
}

impl<const N: usize> Dp5<N> {
    /// First call of `advance` after a reset: region, `k1`, first step size.
    fn start<S: ForcedSystem<N>>(&mut self, sys: &S, t_end: f64) -> Result<(), SolveError> {
        self.region = sys.region(&self.y);
        self.eval_k1(sys);
        if !super::all_finite(&self.k1) {
            return Err(SolveError::NonFinite { t: self.t });
        }
        self.h = match self.config.fixed_step {
            Some(h) => h,
            None if self.config.h_init > 0.0 => self.config.h_init,
            None => self.initial_step(sys, t_end),
        };
        self.started = true;
        Ok(())
    }

    /// A step of length `h` with error `err` (`fac11 = err^EXPO1`) was accepted: the PI
    /// proposal for the next step (`h_want` when the step is fixed, at least `h_want` after a
    /// step `truncated` to hit a stop).
    fn accepted(&mut self, h: f64, err: f64, fac11: f64, h_want: f64, truncated: bool) -> f64 {
        let mut h_next = if self.config.fixed_step.is_none() {
            let fac = (fac11 / self.facold.powf(BETA) / SAFE).clamp(FACC2, FACC1);
            let mut hn = h / fac;
            if self.last_rejected {
                hn = hn.min(h);
            }
            self.facold = err.max(1e-4);
            hn
        } else {
            h_want
        };
        if truncated && h_next >= h {
            // A step shortened to hit a stop says nothing against the step wanted before.
            h_next = h_next.max(h_want);
        }
        self.last_rejected = false;
        h_next
    }
}

impl<const N: usize> Solver<N> for Dp5<N> {
    fn reset(&mut self, t0: f64, x0: &Vector<N>) {
        self.t = t0;
        self.y = *x0;
        self.started = false;
        self.k1_valid = false;
        self.h = 0.0;
        self.facold = 1e-4;
        self.last_rejected = false;
        self.stats = SolverStats::default();
        self.stalled = 0;
    }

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
            self.start(sys, t_end)?;
        }
        let adaptive = self.config.fixed_step.is_none();
        let mut nonfinite = 0u32;
        while self.t < t_end {
            if !self.k1_valid {
                self.eval_k1(sys);
            }
            if self.stats.steps + self.stats.rejected >= self.config.max_steps {
                return Err(SolveError::TooManySteps {
                    t: self.t,
                    max_steps: self.config.max_steps,
                });
            }
            let h_want = self.h.min(self.h_limit());
            if !(h_want > 0.0) || 0.1 * h_want <= self.t.abs() * f64::EPSILON {
                return Err(SolveError::StepSizeTooSmall { t: self.t, h: h_want });
            }
            let remaining = t_end - self.t;
            let (h, t_new, truncated) = if remaining <= STRETCH * h_want {
                (remaining, t_end, remaining < h_want)
            } else {
                (h_want, self.t + h_want, false)
            };
            self.stages(sys, h, t_new, true);
            let err = if adaptive { self.error(h) } else { 0.0 };
            if !(err.is_finite() && super::all_finite(&self.y_new)) {
                if !super::all_finite(&self.k1) {
                    return Err(SolveError::NonFinite { t: self.t });
                }
                nonfinite += 1;
                if nonfinite >= MAX_NONFINITE {
                    return Err(SolveError::NonFinite { t: self.t });
                }
                self.stats.rejected += 1;
                self.h = 0.1 * h;
                self.last_rejected = true;
                continue;
            }
            nonfinite = 0;
            let fac11 = err.powf(EXPO1);
            if err > 1.0 {
                self.stats.rejected += 1;
                self.h = h / FACC1.min(fac11 / SAFE);
                self.last_rejected = true;
                continue;
            }
            let h_next = self.accepted(h, err, fac11, h_want, truncated);
            let step_region = self.region;
            let mut region_after = step_region;
            let mut to = sys.region(&self.y_new);
            let mut end = 1.0;
            if to == step_region {
                // Both ends in one region: a surface crossed and crossed back inside the step
                // shows in the Hermite interpolant of the ends and their slopes (FSAL: `k7`).
                if let Some((r, th)) =
                    sys.excursion(&self.y, &self.k1, &self.y_new, &self.k7, h, step_region)
                {
                    (to, end) = (r, th);
                }
            }
            if to != step_region {
                match self.cross(sys, h, t_new, to, end, observer) {
                    Crossing::Handled => {
                        self.h = h_next;
                        continue;
                    }
                    Crossing::Retry => {
                        self.stats.rejected += 1;
                        self.h = 0.1 * h;
                        self.last_rejected = true;
                        continue;
                    }
                    Crossing::AcceptThen(r) if end >= 1.0 => region_after = r,
                    Crossing::AcceptThen(_) => {}
                }
            }
            self.stalled = 0;
            let t0 = self.t;
            self.t = t_new;
            self.y = self.y_new;
            std::mem::swap(&mut self.k1, &mut self.k7);
            self.stats.steps += 1;
            self.h = h_next;
            observer.on_step(t0, t_new, &self.y, step_region);
            if region_after != step_region {
                self.region = region_after;
                self.k1_valid = false;
            }
        }
        Ok(())
    }

    fn time(&self) -> f64 {
        self.t
    }

    fn state(&self) -> &Vector<N> {
        &self.y
    }

    fn stats(&self) -> SolverStats {
        self.stats
    }
}

#[cfg(test)]
#[path = "dp5_tests.rs"]
mod tests;
