//! Locating a switching-surface crossing inside a step: one root finder for every solver.
//!
//! Each solver hands in its own interpolant of the step (the period-locked schemes a cubic
//! [`Hermite`] or a real sub-step, DP5 its dense output, BDF its interpolating polynomial) as the
//! event function `g(s) = boundary(x(s))`, and gets back the first point past the surface from
//! [`illinois`] (the crate's one root finder, [`crate::roots`]) or [`seeded_illinois`] from a
//! close guess. The zero-length-switch guard
//! ([`MAX_STALLED`], [`STALL_FRACTION`]) and the outcome of a crossing ([`Crossing`]) are shared too.

// `!(x > 0.0)` and friends are deliberate: they send NaN down the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub(crate) use crate::roots::{illinois, Bracket};
use crate::system::{ForcedSystem, Region, Vector};

/// Root tolerance (fraction of the step) of the dense-output searches (DP5, BDF): the
/// interpolant costs no evaluation, so the search goes to rounding.
pub(crate) const DENSE_ROOT_TOL: f64 = 1e-12;
/// Relative tolerance (of the step length) of the period-locked RK4 crossing search. The event
/// function's rounding floor (~1e-14 in `g`) is ~1e-12 of a step in time: a tighter bracket
/// only chases noise, and a kink misplaced by `δ` costs `O(δ²)` locally.
pub(crate) const ROOT_TOL: f64 = 1e-10;
/// [`ROOT_TOL`] of the higher-order period-locked schemes: their steps are 4–8 times longer, a
/// kink misplaced by `1e-7` of a step (`4e-8` in τ at `h = 0.4`) still costs only ~`1e-15`, and
/// every probe is a sub-step of 6–10 evaluations.
pub(crate) const ROOT_TOL_HIGH: f64 = 1e-7;
/// Half-width (of the step length) of the bracket put around the Hermite guess of a crossing:
/// above the interpolant's error (~ the step's local error, 1e-8 – 1e-6 here), below the step.
pub(crate) const SEED_DELTA: f64 = 1e-6;
/// Zero-length region switches in a row (a state on a surface, heading back) before a solver
/// stops trusting the event function.
pub(crate) const MAX_STALLED: u32 = 4;
/// A crossing step shorter than this fraction of its trial step counts as no progress.
pub(crate) const STALL_FRACTION: f64 = 1e-6;

/// [`illinois`] started from a close estimate `guess` of the root. `g(guess)`, then `g` at
/// `delta`, `4 delta`, `16 delta` from it towards the root until the sign changes, bracket the
/// root tightly; then each secant iterate is followed by a probe `tol / 2` beyond it, which
/// closes the bracket as soon as the secant is that close. About 4 calls in all, against the ~9
/// that close a whole-step bracket. Falls back to [`illinois`] on what is left. Same contract as
/// [`illinois`]; a guess outside `(a, b)` is ignored.
pub(crate) fn seeded_illinois<F: FnMut(f64) -> f64>(
    mut g: F,
    bracket: Bracket,
    guess: f64,
    delta: f64,
    tol: f64,
) -> f64 {
    let Bracket { mut a, mut ga, mut b, mut gb } = bracket;
    // Evaluates `g(s)` for `s` strictly inside the bracket and moves the end on its side:
    // `Some(true)` for `a`, `Some(false)` for `b`, `None` when `g(s)` is zero or NaN (`b = s`
    // is then the answer).
    let mut probe =
        |s: f64, a: &mut f64, ga: &mut f64, b: &mut f64, gb: &mut f64| -> Option<bool> {
            let gs = g(s);
            if gs > 0.0 {
                (*a, *ga) = (s, gs);
                Some(true)
            } else {
                (*b, *gb) = (s, gs);
                (gs != 0.0 && !gs.is_nan()).then_some(false)
            }
        };
    if guess > a && guess < b {
        let Some(below) = probe(guess, &mut a, &mut ga, &mut b, &mut gb) else {
            return b;
        };
        let mut step = delta;
        for _ in 0..3 {
            let s = if below { guess + step } else { guess - step };
            if b - a <= tol || !(s > a && s < b) {
                break;
            }
            match probe(s, &mut a, &mut ga, &mut b, &mut gb) {
                None => return b,
                Some(side) if side != below => break,
                Some(_) => step *= 4.0,
            }
        }
        for _ in 0..3 {
            if b - a <= tol {
                return b;
            }
            let s = b - gb * (b - a) / (gb - ga);
            if !(s > a && s < b) {
                break;
            }
            let Some(below) = probe(s, &mut a, &mut ga, &mut b, &mut gb) else {
                return b;
            };
            let far = if below { s + 0.5 * tol } else { s - 0.5 * tol };
            if b - a <= tol || !(far > a && far < b) {
                break;
            }
            if probe(far, &mut a, &mut ga, &mut b, &mut gb).is_none() {
                return b;
            }
        }
    }
    illinois(&mut g, Bracket { a, ga, b, gb }, tol)
}

/// The cubic Hermite interpolant of a step of length `h` from `x0` (slope `f0`) to `x1` (slope
/// `f1`): exact in value and slope at both ends, `O(h⁴)` inside.
#[derive(Clone, Copy)]
pub(crate) struct Hermite<'a, const N: usize> {
    pub(crate) x0: &'a Vector<N>,
    pub(crate) f0: &'a Vector<N>,
    pub(crate) x1: &'a Vector<N>,
    pub(crate) f1: &'a Vector<N>,
    pub(crate) h: f64,
}

impl<const N: usize> Hermite<'_, N> {
    /// The interpolant at `θ ∈ [0, 1]`.
    #[inline(always)]
    pub(crate) fn at(&self, th: f64) -> Vector<N> {
        let (t2, t3) = (th * th, th * th * th);
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = (t3 - 2.0 * t2 + th) * self.h;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = (t3 - t2) * self.h;
        self.x0 * h00 + self.f0 * h10 + self.x1 * h01 + self.f1 * h11
    }

    /// Root `θ ∈ (0, 1)` of `boundary(·, from, to)` along the interpolant, `g0`, `g1` its values
    /// at the ends: a guess of the crossing good to the step's local error, at the price of
    /// boundary evaluations only.
    pub(crate) fn root<S: ForcedSystem<N>>(
        &self,
        sys: &S,
        from: Region,
        to: Region,
        g0: f64,
        g1: f64,
    ) -> f64 {
        let bracket = Bracket { a: 0.0, ga: g0, b: 1.0, gb: g1 };
        illinois(|th| sys.boundary(&self.at(th), from, to), bracket, 1e-13)
    }
}

/// What a solver does with a trial step that ended in another region.
pub(crate) enum Crossing {
    /// The solver moved (to the crossing, or switched region in place): start a new trial step.
    Handled,
    /// Reject the trial step and retry with a smaller one (adaptive solvers).
    Retry,
    /// Accept the trial step as it is, then continue in `region`.
    AcceptThen(Region),
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `g(s) = s - r` style functions with a known root: the seeded search returns the far end
    /// of a bracket no wider than `tol`, with `g ≤ 0` there, in a few calls from a close guess,
    /// and still converges from a poor guess or none.
    #[test]
    fn seeded_search_brackets_the_root_in_few_calls() {
        let root = 0.3141592653589793;
        let g = |s: f64| (root - s) * (1.0 + 3.0 * s * s); // > 0 before the root
        let tol = 1e-10;
        for (guess, max_calls) in
            [(root + 3e-8, 5), (root - 3e-8, 5), (root + 2e-6, 8), (0.9, 40), (f64::NAN, 40)]
        {
            let mut calls = 0;
            let b = seeded_illinois(
                |s| {
                    calls += 1;
                    assert!(s > 0.0 && s < 1.0, "called outside the bracket at {s}");
                    g(s)
                },
                Bracket { a: 0.0, ga: g(0.0), b: 1.0, gb: g(1.0) },
                guess,
                1e-6,
                tol,
            );
            assert!(g(b) <= 0.0 && b - root <= tol && b >= root, "guess {guess}: b = {b}");
            assert!(calls <= max_calls, "guess {guess}: {calls} calls");
        }
        // Plain Illinois on the same bracket, for the record: more calls.
        let mut calls = 0;
        let b = illinois(
            |s| {
                calls += 1;
                g(s)
            },
            Bracket { a: 0.0, ga: g(0.0), b: 1.0, gb: g(1.0) },
            tol,
        );
        assert!(g(b) <= 0.0 && b - root <= tol);
        assert!(calls > 5, "{calls}");
    }
}
