//! Continuation of periodic orbits of a one-parameter family of forced systems: stable and
//! unstable branches of fixed points of the stroboscopic map `Pⁿ`, followed through folds by
//! pseudo-arclength, with their Floquet multipliers and special points.
//!
//! - [`shooting`]: `Pⁿ`, its monodromy matrix from the tangent system, Newton on `Pⁿ(x) − x`.
//! - [`arclength`]: the predictor (along the branch tangent), the corrector (Newton on
//!   `Pⁿ(x) − x = 0` bordered by the arclength constraint), step adaptation, the branch tree.
//! - [`events`]: the test functions of the special points (fold, period doubling,
//!   Neimark–Sacker, grazing, branch point) and their location by the Illinois (safeguarded
//!   secant) method on the arclength, to 1e-8.
//!
//! The map is the *discretised* one (the chosen solver's), so a branch point and a brute-force
//! settled orbit computed with the same solver settings agree to the Newton tolerance.

pub mod arclength;
pub mod events;
pub mod shooting;

use crate::system::{ForcedSystem, Vector};
use nalgebra::Complex;

pub use arclength::{continue_family, Settings};
pub use shooting::{MapEval, Shooter};

/// Why a continuation could not start or go on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ContinuationError {
    /// The system could not be built at a parameter value.
    #[error("no system at parameter {p}: {message}")]
    System {
        /// The parameter value.
        p: f64,
        /// The family's message.
        message: String,
    },
    /// An integration failed or diverged.
    #[error("integration failed: {0}")]
    Solve(String),
    /// Newton's method did not converge.
    #[error("Newton: {0}")]
    Newton(String),
}

/// The coordinate whose contact with a switching surface is watched for grazing: the orbit
/// grazes when its extreme value of `x[pos]` touches `±b` (`x[vel]` is that coordinate's rate,
/// used to refine the extremes inside a step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clearance {
    /// Index of the coordinate (λ for the face gear).
    pub pos: usize,
    /// Index of its derivative (λ').
    pub vel: usize,
    /// Half width of the dead zone.
    pub b: f64,
}

/// Extremes and RMS of the clearance coordinate over one orbit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitStats {
    /// Smallest value.
    pub lam_min: f64,
    /// Largest value.
    pub lam_max: f64,
    /// Root mean square over the orbit (time average, trapezoidal).
    pub lam_rms: f64,
}

impl OrbitStats {
    /// Peak-to-peak value.
    pub fn lam_pp(&self) -> f64 {
        self.lam_max - self.lam_min
    }
}

/// A one-parameter family of forced systems.
pub trait Family<const N: usize> {
    /// The system at one parameter value.
    type System: ForcedSystem<N>;
    /// The system at `p`, or a message saying why there is none.
    fn system(&self, p: f64) -> Result<Self::System, String>;
    /// The coordinate watched for grazing at `p`, if any.
    fn clearance(&self, _p: f64) -> Option<Clearance> {
        None
    }
}

/// A family given by a closure, without a clearance.
pub struct FnFamily<G>(pub G);

impl<const N: usize, S: ForcedSystem<N>, G: Fn(f64) -> S> Family<N> for FnFamily<G> {
    type System = S;
    fn system(&self, p: f64) -> Result<S, String> {
        Ok((self.0)(p))
    }
}

/// The special points of a branch (docs/reference/datasets.md, column `label`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Label {
    /// A multiplier through +1 where the parameter turns.
    Fold,
    /// A multiplier through −1.
    PeriodDoubling,
    /// A complex pair through the unit circle.
    NeimarkSacker,
    /// The orbit's extreme clearance coordinate touches a switching surface `±b`.
    Grazing,
    /// A multiplier through +1 where the parameter does not turn (the bordered Jacobian is
    /// singular), and the first point of a branch switched onto at a period doubling.
    BranchPoint,
    /// The last point of a branch (see [`Point::message`] for why).
    End,
    /// A test function changed sign between two points but its zero could not be located (a
    /// trial point's corrector failed): the bracket end nearer the zero, the bracket, the test
    /// function and the reason in [`Point::message`].
    Unresolved,
}

impl Label {
    /// The contract's name.
    pub fn as_str(self) -> &'static str {
        match self {
            Label::Fold => "fold",
            Label::PeriodDoubling => "period-doubling",
            Label::NeimarkSacker => "neimark-sacker",
            Label::Grazing => "grazing",
            Label::BranchPoint => "branch-point",
            Label::End => "end",
            Label::Unresolved => "unresolved",
        }
    }
}

/// One point of a branch: a period-`n` orbit at parameter `p`.
#[derive(Debug, Clone, PartialEq)]
pub struct Point<const N: usize> {
    /// Parameter value.
    pub p: f64,
    /// The section state (a fixed point of `Pⁿ` at `t = 0`).
    pub x: Vector<N>,
    /// The Floquet multipliers of `Pⁿ` (eigenvalues of the monodromy matrix), largest modulus
    /// first.
    pub multipliers: Vec<Complex<f64>>,
    /// Every multiplier strictly inside the unit circle.
    pub stable: bool,
    /// Clearance-coordinate extremes over the orbit (when the family has a clearance).
    pub orbit: Option<OrbitStats>,
    /// Special point, if any.
    pub label: Option<Label>,
    /// Why the branch ends here (with [`Label::End`]), or the locator's final bracket.
    pub message: Option<String>,
}

impl<const N: usize> Point<N> {
    /// The critical multiplier: at a special point the one its label is about — nearest +1 at
    /// a fold or branch point, nearest −1 at a period doubling, the member of the pair on the
    /// unit circle with positive imaginary part at a Neimark–Sacker point — elsewhere (and at
    /// `grazing`, `end`, `unresolved`) the largest-modulus one.
    pub fn critical(&self) -> Complex<f64> {
        let largest = self.multipliers.first().copied().unwrap_or(Complex::new(0.0, 0.0));
        let nearest = |z: f64| {
            let z = Complex::new(z, 0.0);
            let d = |m: &&Complex<f64>| (*m - z).norm();
            self.multipliers.iter().min_by(|a, b| d(a).total_cmp(&d(b))).copied()
        };
        match self.label {
            Some(Label::Fold | Label::BranchPoint) => nearest(1.0),
            Some(Label::PeriodDoubling) => nearest(-1.0),
            Some(Label::NeimarkSacker) => events::neimark_sacker_pair(&self.multipliers),
            _ => None,
        }
        .unwrap_or(largest)
    }
}

/// A branch: a sequence of points of one period, possibly born at a parent's period doubling.
#[derive(Debug, Clone, PartialEq)]
pub struct Branch<const N: usize> {
    /// Index in the returned list.
    pub id: u32,
    /// The branch it was switched from.
    pub parent: Option<u32>,
    /// Period in forcing periods.
    pub period: u32,
    /// The points in arclength order.
    pub points: Vec<Point<N>>,
}

#[cfg(test)]
mod tests;
