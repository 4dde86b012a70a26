//! Test functions of the special points and their location on a branch.
//!
//! Along the branch every accepted point carries the values of the test functions; a change of
//! sign between two neighbours brackets a special point, which is then located on the arclength
//! by the Illinois method ([`crate::roots::illinois_search`]), each trial point corrected onto
//! the branch with the arclength constraint, until the bracket is below the tolerance (1e-8 by default) in arclength — hence
//! in the parameter, whose rate along the unit tangent is at most 1.
//!
//! | label | test function | crosses zero when |
//! |---|---|---|
//! | `fold` | `t_p`, the parameter component of the unit tangent | a multiplier passes +1 and the parameter turns |
//! | `branch-point` | `det [Φ − I, ∂F/∂p; tᵀ]` | a multiplier passes +1 and the parameter does not turn |
//! | `period-doubling` | `det(Φ + I)` | a real multiplier passes −1 |
//! | `neimark-sacker` | `Re Π_{i<j} (μ_i μ_j − 1)` (the bialternate-product determinant `det(Φ ⊙ Φ − I)`) | a complex pair passes the circle (`μ μ̄ = |μ|² = 1`), or a real pair has `μ_i μ_j = 1` (a neutral saddle: located, then dropped) |
//! | `grazing` | `λ_min ∓ b`, `λ_max ∓ b` | an extreme of the orbit touches a kink surface |
//!
//! Every test function is continuous along the branch. (The Neimark–Sacker test was `|μ| − 1`
//! of the complex pair nearest the circle; that jumps from `+d` to `−d` where the nearest pair
//! changes — one pair outside at `1 + d`, another inside at `1 − d` — and where a pair meets the
//! real axis, so it reported such points as Neimark–Sacker points and, when a real crossing and
//! such a jump fell in one step, missed the crossing: the face gear at b = 1.0, 1.5, 1.75 near
//! ω_h = 1.608.) A located zero of the product is a Neimark–Sacker point only if a complex pair
//! there is within [`NS_MODULUS_TOL`] of the circle ([`neimark_sacker_pair`]).
//!
//! Two zeros of one test function inside one step leave it with the same sign at both ends:
//! [`Tests::distance_to_zero`] is what the stepping uses to keep its steps short of the nearest
//! Neimark–Sacker point the last step was heading for (`arclength`, "step guard").

use super::{Label, OrbitStats};
use nalgebra::{Complex, DMatrix};

/// The values of the test functions at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tests {
    /// Parameter component of the unit tangent.
    pub fold: f64,
    /// Determinant of the bordered Jacobian.
    pub branch: f64,
    /// `det(Φ + I)`.
    pub flip: f64,
    /// `Re Π_{i<j} (μ_i μ_j − 1)` over the multipliers: zero where a complex pair is on the
    /// circle (or a real pair's product is 1).
    pub torus: f64,
    /// `λ_min − b, λ_min + b, λ_max − b, λ_max + b` (with a clearance).
    pub graze: Option<[f64; 4]>,
    /// `||μ| − 1|` of the complex pair nearest the circle (none when every multiplier is real):
    /// the step guard's measure of how near a Neimark–Sacker point is (not a test function: it
    /// does not change sign).
    pub pair_gap: Option<f64>,
}

impl Tests {
    /// The test values at a point: tangent parameter component, bordered Jacobian, monodromy
    /// `phi`, multipliers, orbit extremes and the half width `b`.
    pub fn new(
        t_p: f64,
        bordered: &DMatrix<f64>,
        phi: &DMatrix<f64>,
        multipliers: &[Complex<f64>],
        orbit: Option<(OrbitStats, f64)>,
    ) -> Self {
        let n = phi.nrows();
        let flip = (phi + DMatrix::<f64>::identity(n, n)).determinant();
        let one = Complex::new(1.0, 0.0);
        let mut product = one;
        for (i, a) in multipliers.iter().enumerate() {
            for b in &multipliers[i + 1..] {
                product *= a * b - one;
            }
        }
        let torus = product.re;
        let pair_gap = multipliers
            .iter()
            .filter(|m| m.im.abs() > 1e-7 * m.norm().max(1e-300))
            .map(|m| (m.norm() - 1.0).abs())
            .min_by(f64::total_cmp);
        Tests {
            fold: t_p,
            branch: bordered.clone().determinant(),
            flip,
            torus,
            graze: orbit.map(|(o, b)| [o.lam_min - b, o.lam_min + b, o.lam_max - b, o.lam_max + b]),
            pair_gap,
        }
    }

    /// The test functions that change sign from `self` to `next`: the label and the index of
    /// the function (for [`Tests::value`]). A branch point is not reported together with a fold
    /// or a period doubling (a bordered determinant also changes sign with a wild flip).
    pub fn crossings(&self, next: &Tests) -> Vec<(Label, usize)> {
        let mut out = Vec::new();
        let fold = self.fold * next.fold < 0.0;
        let flip = self.flip * next.flip < 0.0;
        if fold {
            out.push((Label::Fold, 0));
        }
        if !fold && !flip && self.branch * next.branch < 0.0 {
            out.push((Label::BranchPoint, 1));
        }
        if flip {
            out.push((Label::PeriodDoubling, 2));
        }
        if self.torus * next.torus < 0.0 {
            out.push((Label::NeimarkSacker, 3));
        }
        if let (Some(a), Some(b)) = (self.graze, next.graze) {
            for i in 0..4 {
                if a[i] * b[i] < 0.0 {
                    out.push((Label::Grazing, 4 + i));
                }
            }
        }
        out
    }

    /// The value of test function `index` (see [`Tests::crossings`]); `None` when it does not
    /// exist at this point.
    pub fn value(&self, index: usize) -> Option<f64> {
        match index {
            0 => Some(self.fold),
            1 => Some(self.branch),
            2 => Some(self.flip),
            3 => Some(self.torus),
            i => self.graze.map(|g| g[i - 4]),
        }
    }

    /// What test function `index` (see [`Tests::crossings`]) is zero at: its name in messages.
    pub fn name(index: usize) -> &'static str {
        match index {
            0 => "fold (t_p = 0)",
            1 => "branch point (bordered determinant = 0)",
            2 => "period doubling (det(Phi + I) = 0)",
            3 => "neimark-sacker (Re prod(mu_i mu_j - 1) = 0)",
            4 => "grazing lam_min = b",
            5 => "grazing lam_min = -b",
            6 => "grazing lam_max = b",
            _ => "grazing lam_max = -b",
        }
    }

    /// How far along the branch (in arclength) the nearest Neimark–Sacker point lies that the
    /// step from `prev` to `self` (length `s`) was heading for: the linear extrapolation
    /// `s g / (g_prev − g)` of `g = ||μ| − 1|` of the complex pair nearest the circle when it
    /// decreased; infinity otherwise. The step guard of `arclength` uses it. Only this measure
    /// is extrapolated: with the period-doubling and grazing functions too, the face gear's
    /// period-1 family at b = 1.0, 1.5, 1.75 took 23–26 % more points instead of 5.5–5.7 %
    /// (BENCHMARKS.md "Continuation"), and no special point was found that the pair's measure
    /// alone missed.
    pub fn distance_to_zero(&self, prev: &Tests, s: f64) -> f64 {
        match (self.pair_gap, prev.pair_gap) {
            (Some(g), Some(g0)) if g < g0 => s.abs() * g / (g0 - g),
            _ => f64::INFINITY,
        }
    }
}

/// How close to the unit circle (in modulus) a complex pair must be at a located zero of the
/// Neimark–Sacker test function for the point to be one (the bracket is 1e-8 in arclength, so
/// a genuine crossing is within ~1e-7; a neutral saddle has no complex pair near the circle).
pub const NS_MODULUS_TOL: f64 = 1e-4;

/// The complex multiplier (of positive imaginary part) within [`NS_MODULUS_TOL`] of the unit
/// circle, nearest it: the Neimark–Sacker pair of a located zero of the test function.
pub fn neimark_sacker_pair(multipliers: &[Complex<f64>]) -> Option<Complex<f64>> {
    multipliers
        .iter()
        .filter(|m| m.im > 1e-7 * m.norm() && (m.norm() - 1.0).abs() <= NS_MODULUS_TOL)
        .min_by(|a, b| (a.norm() - 1.0).abs().total_cmp(&(b.norm() - 1.0).abs()))
        .copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossings_name_the_changed_functions() {
        let a =
            Tests { fold: 0.5, branch: 1.0, flip: 1.0, torus: -1.0, graze: None, pair_gap: None };
        let mut b = a;
        b.fold = -0.5;
        b.branch = -1.0;
        assert_eq!(a.crossings(&b), vec![(Label::Fold, 0)]);
        b.fold = 0.5;
        assert_eq!(a.crossings(&b), vec![(Label::BranchPoint, 1)]);
        b.branch = 1.0;
        b.flip = -2.0;
        assert_eq!(a.crossings(&b), vec![(Label::PeriodDoubling, 2)]);
    }

    #[test]
    fn the_torus_test_is_continuous_where_a_pair_meets_the_real_axis_or_the_nearest_changes() {
        let tests = |m: &[Complex<f64>]| {
            let phi = DMatrix::<f64>::identity(m.len(), m.len());
            Tests::new(1.0, &phi, &phi, m, None).torus
        };
        let c = |re: f64, im: f64| Complex::new(re, im);
        // A pair on the circle at ±i·0.6 + 0.8: zero; inside: negative, outside: positive
        // (the other factors, with a multiplier 0.1, are negative in pairs).
        let on = tests(&[c(0.8, 0.6), c(0.8, -0.6), c(0.1, 0.0)]);
        assert!(on.abs() < 1e-15, "{on}");
        let inside = tests(&[c(0.79, 0.6), c(0.79, -0.6), c(0.1, 0.0)]);
        let outside = tests(&[c(0.81, 0.6), c(0.81, -0.6), c(0.1, 0.0)]);
        assert!(inside * outside < 0.0, "{inside} {outside}");
        // A pair near −1 at modulus 1.0001 meeting the real axis: no sign change (the old
        // nearest-pair test jumped here, to the next pair inside the circle).
        let r = 1.0001f64;
        let before = tests(&[
            c(-r * 0.999, r * (1.0 - 0.999f64.powi(2)).sqrt()),
            c(-r * 0.999, -r * (1.0 - 0.999f64.powi(2)).sqrt()),
            c(0.3, 0.5),
            c(0.3, -0.5),
        ]);
        let after = tests(&[c(-r * 1.01, 0.0), c(-r / 1.01, 0.0), c(0.3, 0.5), c(0.3, -0.5)]);
        assert!(before * after > 0.0, "{before} {after}");
        // One pair outside, at 1.044 then 1.050, another inside, at 0.95 then 0.96: the pair
        // nearest the circle changes (the old test jumped from +0.044 to −0.04), no sign change.
        let a = tests(&[c(1.0, 0.3), c(1.0, -0.3), c(0.0, 0.95), c(0.0, -0.95)]);
        let b = tests(&[c(1.0, 0.32), c(1.0, -0.32), c(0.0, 0.96), c(0.0, -0.96)]);
        assert!(a * b > 0.0, "{a} {b}");
        // Located zeros: a Neimark–Sacker pair only with a complex pair on the circle.
        assert!(neimark_sacker_pair(&[c(0.8, 0.6), c(0.8, -0.6)]).is_some());
        assert!(neimark_sacker_pair(&[c(2.0, 0.0), c(0.5, 0.0)]).is_none());
    }

    #[test]
    fn distance_to_zero_extrapolates_the_functions_heading_for_zero() {
        let a = Tests {
            fold: 0.5,
            branch: 1.0,
            flip: 1.0,
            torus: -0.3,
            graze: None,
            pair_gap: Some(0.3),
        };
        let b = Tests { pair_gap: Some(0.1), flip: 2.0, fold: 0.1, ..a };
        // The pair's gap: 0.3 → 0.1 over 0.2, zero 0.1 further; the fold function, heading
        // for zero too, is not extrapolated.
        assert!((b.distance_to_zero(&a, 0.2) - 0.1).abs() < 1e-15);
        assert_eq!(a.distance_to_zero(&a, 0.2), f64::INFINITY);
        assert_eq!(a.distance_to_zero(&b, 0.2), f64::INFINITY);
        let real = Tests { pair_gap: None, ..b };
        assert_eq!(real.distance_to_zero(&a, 0.2), f64::INFINITY);
    }
}
