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
//! | `neimark-sacker` | `|μ| − 1` of the complex pair nearest the unit circle | a complex pair passes the circle |
//! | `grazing` | `λ_min ∓ b`, `λ_max ∓ b` | an extreme of the orbit touches a kink surface |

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
    /// `|μ| − 1` of the complex pair nearest the circle (none when every multiplier is real).
    pub torus: Option<f64>,
    /// `λ_min − b, λ_min + b, λ_max − b, λ_max + b` (with a clearance).
    pub graze: Option<[f64; 4]>,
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
        let torus = multipliers
            .iter()
            .filter(|m| m.im.abs() > 1e-7 * m.norm().max(1e-300))
            .map(|m| m.norm() - 1.0)
            .min_by(|a, b| a.abs().total_cmp(&b.abs()));
        Tests {
            fold: t_p,
            branch: bordered.clone().determinant(),
            flip,
            torus,
            graze: orbit.map(|(o, b)| [o.lam_min - b, o.lam_min + b, o.lam_max - b, o.lam_max + b]),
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
        if let (Some(a), Some(b)) = (self.torus, next.torus) {
            if a * b < 0.0 {
                out.push((Label::NeimarkSacker, 3));
            }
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
            3 => self.torus,
            i => self.graze.map(|g| g[i - 4]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossings_name_the_changed_functions() {
        let a = Tests { fold: 0.5, branch: 1.0, flip: 1.0, torus: None, graze: None };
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
}
