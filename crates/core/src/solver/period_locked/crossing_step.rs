//! The crossing step of the period-locked schemes: a trial step that changed region is cut at
//! the switching surface, found from the step's Hermite guess by a Hermite refinement (the
//! higher-order schemes) or the shared bracketing search ([`seeded_illinois`]), and the
//! trajectory steps to it.

use super::{PeriodLocked, Scheme};
use crate::solver::crossing::{
    seeded_illinois, Bracket, Crossing, Hermite, MAX_STALLED, ROOT_TOL, ROOT_TOL_HIGH, SEED_DELTA,
    STALL_FRACTION,
};
use crate::solver::tableau::{scheme_step, StepSpan};
use crate::solver::StepObserver;
use crate::system::{ForcedSystem, Region, Vector};

/// Largest estimated crossing-time error (fraction of the step) at which the higher-order
/// schemes take the refined guess without bracketing it (`refine_crossing`): `4e-7` in τ at
/// `h = 0.4`, a local error of ~`1e-13`.
const CROSS_TOL_HIGH: f64 = 1e-6;

/// A trial step from the trajectory point `(t, x)` that ends past the surface between `from`
/// and `to`, and what the search knows of it.
struct CutStep<'a, const N: usize> {
    from: Region,
    to: Region,
    /// Length of the trial step.
    s_full: f64,
    /// The Hermite guess of the crossing (from the step's start).
    guess: f64,
    /// `boundary` at the start (positive) and at the trial end (not positive).
    g0: f64,
    g1: f64,
    /// Slopes at the start (`k1`) and at the trial end (in the field of `from`).
    k1: &'a Vector<N>,
    f1: &'a Vector<N>,
}

impl<const N: usize> PeriodLocked<N> {
    /// The trial step from `(t, x)` (slope `k1`) to `target` ended in region `to != region`:
    /// locate the crossing and step to it, or decide to accept the trial step.
    #[cold]
    pub(super) fn cross<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        target: f64,
        to: Region,
        k1: &Vector<N>,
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
            self.k1 = None;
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
        let step = Hermite { x0: &self.x, f0: k1, x1: &self.trial, f1: &f1, h: s_full };
        let guess = s_full * step.root(sys, from, to, g0, g1);
        let cut = CutStep { from, to, s_full, guess, g0, g1, k1, f1: &f1 };
        let refined = match self.config.scheme {
            Scheme::Rk4 => None,
            _ => self.refine_crossing(sys, &cut),
        };
        let s = match refined {
            Some((s, xs)) => {
                self.x_past = xs;
                s
            }
            None => self.bracket_crossing(sys, &cut),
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
        self.k1 = None;
        Crossing::Handled
    }

    /// The grid step to `target` (in `trial`, slope `k1` at its start) has both ends in
    /// `region`, but its interpolant leaves the region at the fraction `th` of the step
    /// ([`ForcedSystem::excursion`]): a sub-step to `th` tells. When the state there is across
    /// a surface, the crossing before it is located and stepped to (as for a step that ends
    /// across) and `true` returned; otherwise the interpolant's dip was not real, `trial` is
    /// restored and the grid step stands (`false`).
    #[cold]
    pub(super) fn dip<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        target: f64,
        th: f64,
        k1: &Vector<N>,
        obs: &mut O,
    ) -> bool {
        let full = self.trial;
        let scheme = self.config.scheme;
        let t_mid = self.t + th * (target - self.t);
        let step = StepSpan { t0: self.t, t1: t_mid, x: &self.x, k1, region: self.region };
        scheme_step(scheme, sys, step, &mut self.w, &mut self.trial);
        self.stats.rhs_evals += scheme.stages() as u64 - 1;
        let to = sys.region(&self.trial);
        if to == self.region || !crate::solver::all_finite(&self.trial) {
            self.trial = full;
            return false;
        }
        match self.cross(sys, t_mid, to, k1, obs) {
            Crossing::Handled | Crossing::Retry => {}
            Crossing::AcceptThen(r) => {
                // The crossing is at the sub-step's end: that sub-step is the crossing step.
                let from = self.region;
                self.stats.steps += 1;
                // `self.k1` is still the slope `k1` at the step start (`cross` leaves it).
                self.keep_prev();
                self.t = t_mid;
                self.x = self.trial;
                Self::report(obs, &mut self.t_reported, t_mid, &self.x, from);
                self.region = r;
                self.k1 = None;
            }
        }
        true
    }

    /// The crossing of a higher-order trial step in two sub-steps (Newton-like): a sub-step to
    /// the step's Hermite guess gives the exact state and slope there; the cubic Hermite between
    /// that point and the bracket end across the surface, exact in value and slope at the guess,
    /// puts the root within about the square of the first guess's error; a sub-step to it is
    /// the crossing. The state may lie a hair before the surface: a kink misplaced by `δ` costs
    /// `O(δ²)`, and `δ ≤ CROSS_TOL_HIGH · s_full` is checked by a secant estimate. `None` when
    /// that check fails (the bracketing search runs instead).
    fn refine_crossing<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        cut: &CutStep<'_, N>,
    ) -> Option<(f64, Vector<N>)> {
        let CutStep { from, to, s_full, guess, g0, g1, k1, f1 } = *cut;
        if !(guess > 0.0 && guess < s_full) {
            return None;
        }
        let scheme = self.config.scheme;
        let evals = scheme.stages() as u64 - 1;
        let t = self.t;
        let mut xg = Vector::<N>::zeros();
        let to_guess = StepSpan { t0: t, t1: t + guess, x: &self.x, k1, region: from };
        scheme_step(scheme, sys, to_guess, &mut self.w, &mut xg);
        let gg = sys.boundary(&xg, from, to);
        let mut fg = Vector::<N>::zeros();
        sys.rhs(t + guess, &xg, from, &mut fg);
        self.stats.rhs_evals += evals + 1;
        let s1 = if gg > 0.0 {
            let len = s_full - guess;
            let step = Hermite { x0: &xg, f0: &fg, x1: &self.trial, f1, h: len };
            guess + len * step.root(sys, from, to, gg, g1)
        } else if gg < 0.0 {
            let step = Hermite { x0: &self.x, f0: k1, x1: &xg, f1: &fg, h: guess };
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
        let to_root = StepSpan { t0: t + guess, t1: t + s1, x: &xg, k1: &fg, region: from };
        scheme_step(Scheme::Rk4, sys, to_root, &mut self.w, &mut xs);
        self.stats.rhs_evals += 3;
        let gs = sys.boundary(&xs, from, to);
        // Secant estimate of the distance from s1 to the root.
        let error = (gs * (s1 - guess) / (gs - gg)).abs();
        (error <= CROSS_TOL_HIGH * s_full).then_some((s1, xs))
    }

    /// The crossing of a trial step by the bracketing search: [`seeded_illinois`] on
    /// `s ↦ boundary(step(x, s))` from the Hermite guess, to [`ROOT_TOL`] (RK4) or
    /// [`ROOT_TOL_HIGH`]; `x_past` gets the state at the returned end (past the surface).
    fn bracket_crossing<S: ForcedSystem<N>>(&mut self, sys: &S, cut: &CutStep<'_, N>) -> f64 {
        let CutStep { from, to, s_full, guess, g0, g1, k1, .. } = *cut;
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
        let (x, w, x_past, stats) = (&self.x, &mut self.w, &mut self.x_past, &mut self.stats);
        let mut xs = Vector::<N>::zeros();
        let s = seeded_illinois(
            |s| {
                let part = StepSpan { t0: t, t1: t + s, x, k1, region: from };
                scheme_step(scheme, sys, part, w, &mut xs);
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
