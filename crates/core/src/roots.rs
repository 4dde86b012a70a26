//! Roots of a scalar function on a bracket, by the Illinois method (regula falsi with the
//! retained end's value halved: superlinear, and never leaving the bracket).
//!
//! One implementation serves every search in the crate: the solvers' switching-surface
//! crossings (`solver::crossing`, the event function along a step's interpolant), the special
//! points of a continued branch (`continuation`, a test function along the arclength, each trial
//! a corrector run that may fail) and the trial rule of bifurcation location between sweep jobs
//! ([`illinois_trial`]: there each trial is a job of its own, so the loop is the caller's).

// `!(x > 0.0)` and friends are deliberate: they send NaN down the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

/// A bracket of a root: `g(a) = ga` and `g(b) = gb` of opposite signs (or `gb = 0`). `a` and
/// `b` may come in either order.
#[derive(Debug, Clone, Copy)]
pub struct Bracket {
    /// One end.
    pub a: f64,
    /// The function's value there.
    pub ga: f64,
    /// The other end.
    pub b: f64,
    /// The function's value there.
    pub gb: f64,
}

impl Bracket {
    /// `|b − a|`.
    pub fn width(&self) -> f64 {
        (self.b - self.a).abs()
    }
}

/// The next abscissa of an Illinois search on `(a, ga), (b, gb)`: the secant point, or the
/// midpoint when the secant point is not strictly inside; `None` when not even the midpoint is
/// (the bracket is at rounding width).
#[inline(always)]
pub fn illinois_trial(a: f64, ga: f64, b: f64, gb: f64) -> Option<f64> {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    let s = b - gb * (b - a) / (gb - ga);
    if s > lo && s < hi {
        return Some(s);
    }
    let m = 0.5 * (a + b);
    (m > lo && m < hi).then_some(m)
}

/// Where an [`illinois_search`] stopped.
#[derive(Debug, Clone, Copy)]
pub struct Search<P> {
    /// The final bracket: `a` on the side of the first end's sign, `b` on the other side (or
    /// where the function was zero or NaN).
    pub bracket: Bracket,
    /// The last trial: its abscissa and the payload `f` returned with its value (`None` when
    /// the bracket was narrow enough from the start).
    pub last: Option<(f64, P)>,
}

/// The Illinois search on `bracket`, to a width of at most `tol`, in at most `max_iter` trials.
/// `f(s)` returns the function's value at `s` (called only strictly inside the bracket) and a
/// payload, or `None` when it cannot be evaluated there, which ends the search with `None`. A
/// zero or NaN value ends it at that trial, which becomes the end `b`.
#[inline(always)]
pub fn illinois_search<P, F>(
    bracket: Bracket,
    tol: f64,
    max_iter: u32,
    mut f: F,
) -> Option<Search<P>>
where
    F: FnMut(f64) -> Option<(f64, P)>,
{
    let Bracket { mut a, mut ga, mut b, mut gb } = bracket;
    // The side of `a` (a zero or NaN value there counts as positive, as a solver's event
    // function at a step start on the surface).
    let a_positive = !(ga < 0.0);
    let mut last = None;
    // +1: the last trial replaced `a`, −1: it replaced `b` (a repeat halves the other value).
    let mut side = 0i8;
    for _ in 0..max_iter {
        if (b - a).abs() <= tol {
            break;
        }
        let Some(s) = illinois_trial(a, ga, b, gb) else {
            break;
        };
        let (gs, payload) = f(s)?;
        last = Some((s, payload));
        if (gs > 0.0) == a_positive && gs != 0.0 && !gs.is_nan() {
            (a, ga) = (s, gs);
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        } else {
            (b, gb) = (s, gs);
            if gs == 0.0 || gs.is_nan() {
                break;
            }
            if side == -1 {
                ga *= 0.5;
            }
            side = -1;
        }
    }
    Some(Search { bracket: Bracket { a, ga, b, gb }, last })
}

/// Iteration cap of [`illinois`] (the method converges in ~10 in practice).
const MAX_ITER: u32 = 100;

/// The root of `g` on `bracket` (`g(a) > 0 ≥ g(b)`, `a < b`) to `b − a ≤ tol`: the end `b` of
/// the final bracket, the side with `g ≤ 0` (for a solver: just past the switching surface).
#[inline(always)]
pub fn illinois<F: FnMut(f64) -> f64>(mut g: F, bracket: Bracket, tol: f64) -> f64 {
    illinois_search(bracket, tol, MAX_ITER, |s| Some((g(s), ())))
        .map_or(bracket.b, |found| found.bracket.b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_simple_root_to_the_tolerance_in_few_trials() {
        let mut calls = 0;
        let bracket = Bracket { a: 0.0, ga: -1.0, b: 2.0, gb: 3.0 };
        let found = illinois_search(bracket, 1e-12, 100, |s: f64| {
            calls += 1;
            Some((s * s * s - 2.0, s))
        })
        .unwrap();
        let (s, payload) = found.last.unwrap();
        let root = 2f64.cbrt();
        assert!((s - root).abs() < 1e-11, "{s}");
        // Narrowed to the tolerance, or stopped on an exact zero.
        assert!(found.bracket.width() <= 1e-12 || found.bracket.gb == 0.0, "{:?}", found.bracket);
        assert_eq!(payload, s);
        assert!(calls < 20, "{calls} calls");
        // The ends keep their sides: `a` where the function is negative, as at the start.
        assert!(found.bracket.ga < 0.0 && found.bracket.gb >= 0.0);
    }

    #[test]
    fn a_failed_evaluation_ends_the_search() {
        let bracket = Bracket { a: 0.0, ga: 1.0, b: 1.0, gb: -1.0 };
        let mut calls = 0;
        let out = illinois_search(bracket, 1e-12, 100, |s: f64| {
            calls += 1;
            (calls < 3).then_some((0.3 - s, ()))
        });
        assert!(out.is_none());
        assert_eq!(calls, 3);
    }

    #[test]
    fn reversed_brackets_and_zeros() {
        // b < a: the same root.
        let g = |s: f64| 0.25 - s;
        let root = illinois(g, Bracket { a: 0.0, ga: 0.25, b: 1.0, gb: -0.75 }, 1e-14);
        assert!((root - 0.25).abs() <= 1e-14 && g(root) <= 0.0);
        let found =
            illinois_search(Bracket { a: 1.0, ga: -0.75, b: 0.0, gb: 0.25 }, 1e-13, 100, |s| {
                Some((g(s), ()))
            })
            .unwrap();
        assert!((found.last.unwrap().0 - 0.25).abs() < 1e-12);
        // A trial where g is exactly zero ends the search there, as `b`.
        let found =
            illinois_search(Bracket { a: 0.0, ga: 1.0, b: 1.0, gb: -1.0 }, 1e-13, 100, |s| {
                Some((0.5 - s, ()))
            })
            .unwrap();
        assert_eq!(found.bracket.b, 0.5);
        assert_eq!(found.bracket.gb, 0.0);
        // Called only strictly inside, never at the ends, even at rounding width.
        let a = 1.0_f64;
        let b = a + f64::EPSILON;
        let found = illinois_search(Bracket { a, ga: 1.0, b, gb: -1.0 }, 0.0, 100, |s| {
            assert!(s > a && s < b);
            Some((1.0, ()))
        })
        .unwrap();
        assert!(found.last.is_none());
    }
}
