//! Switching surfaces and short stops of the Gear method: the crossing inside a trial step,
//! located with the shared root finder on the trial's interpolating polynomial, and the
//! explicit step over an interval too short for an implicit one.

use super::history::interpolate;
use super::{Bdf, D_ROWS};
use crate::solver::crossing::{illinois, Bracket, DENSE_ROOT_TOL};
use crate::solver::{SolveError, StepObserver};
use crate::system::{ForcedSystem, Region, Vector};

/// Result of the crossing search inside a trial step.
pub(super) enum Located {
    /// The state at the start is already on (or beyond) the surface.
    AtStart,
    /// The surface is at the end of the step (within the time tolerance).
    AtEnd,
    /// The surface is at this fraction of the step (the point returned is just beyond it).
    Inside(f64),
    /// No sign change of the event function (region and boundary disagree): no crossing.
    Nowhere,
}

impl<const N: usize> Bdf<N> {
    /// Locates the first crossing of `boundary(·, region, to)` in the fraction `(0, s_hi]` of
    /// the trial step, on the trial's interpolating polynomial `dt`, with the Illinois method.
    pub(super) fn locate<S: ForcedSystem<N>>(
        &self,
        sys: &S,
        dt: &[Vector<N>; D_ROWS],
        h: f64,
        to: Region,
        s_hi: f64,
    ) -> Located {
        let from = self.region;
        let q = self.order;
        let g0 = sys.boundary(&self.x, from, to);
        if !(g0 > 0.0) {
            return Located::AtStart;
        }
        let mut xs = Vector::<N>::zeros();
        let mut g = |s: f64| {
            interpolate(dt, q, 1.0, 0.0, s - 1.0, &mut xs);
            sys.boundary(&xs, from, to)
        };
        let g1 = if s_hi == 1.0 { sys.boundary(&dt[0], from, to) } else { g(s_hi) };
        if !(g1 < 0.0) {
            return if s_hi == 1.0 { Located::AtEnd } else { Located::Nowhere };
        }
        let tol = DENSE_ROOT_TOL * (self.t.abs() + h) / h;
        let b = illinois(&mut g, Bracket { a: 0.0, ga: g0, b: s_hi, gb: g1 }, tol);
        if 1.0 - b <= tol {
            Located::AtEnd
        } else if b <= tol {
            Located::AtStart
        } else {
            Located::Inside(b)
        }
    }

    /// A remaining interval too short for an implicit step: one explicit Euler step.
    pub(super) fn jump<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        target: f64,
        to_cross: bool,
        observer: &mut O,
    ) -> Result<(), SolveError> {
        let t = self.t;
        let mut f = Vector::<N>::zeros();
        sys.rhs(t, &self.x, self.region, &mut f);
        self.stats.rhs_evals += 1;
        self.x += f * (target - t);
        if !self.x.iter().all(|v| v.is_finite()) {
            return Err(SolveError::NonFinite { t });
        }
        self.d[0] = self.x;
        self.t = target;
        self.stats.steps += 1;
        observer.on_step(t, target, &self.x, self.region);
        if to_cross {
            let to = self.cross.map(|c| c.1).unwrap_or(self.region);
            self.switched_at = target;
            self.enter_region(sys, to, false)?;
        }
        Ok(())
    }
}
