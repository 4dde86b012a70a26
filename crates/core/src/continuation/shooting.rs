//! Shooting on the stroboscopic map: a period-`n` orbit is a fixed point of `Pⁿ`, the map from
//! the state at `t = 0` to the state at `t = nT`. Newton's method on `Pⁿ(x) − x` takes the
//! monodromy matrix `Φ = ∂Pⁿ/∂x` from `N` runs of the tangent system
//! ([`crate::analysis::monodromy`], as the Floquet route of [`crate::response`]): the exact
//! derivative of the *discretised* map, so Newton converges quadratically on it.

use super::{Clearance, ContinuationError, OrbitStats};
use crate::analysis::lyapunov::{Tangent, TangentState};
use crate::analysis::monodromy::{monodromy, Monodromy};
use crate::solver::{NoObserver, Solver, SolverStats};
use crate::system::{ForcedSystem, Matrix, Region, Vector};
use crate::systems::hermite_extrema;

/// The two solvers of a shooting run (plain `N` states, tangent `M = 2N`): their own workspaces.
pub struct Shooter<P, T> {
    /// Plain solver (the map itself and its parameter derivative).
    pub plain: P,
    /// Tangent solver (the monodromy matrix).
    pub tangent: T,
    /// Work done so far.
    pub stats: SolverStats,
}

/// `Pⁿ` and its derivative at one state.
#[derive(Debug, Clone, Copy)]
pub struct MapEval<const N: usize> {
    /// `Pⁿ(x)`.
    pub image: Vector<N>,
    /// `∂Pⁿ/∂x`.
    pub monodromy: Matrix<N>,
    /// Extremes of the clearance coordinate over the orbit (when the family has one).
    pub orbit: Option<OrbitStats>,
}

/// Tracks the extremes of one coordinate over a trajectory: step ends, refined inside a step by
/// the extremum of the cubic Hermite interpolant where the velocity changes sign.
struct Extremes {
    prev: Option<(f64, f64, f64)>,
    min: f64,
    max: f64,
    sq: f64,
    time: f64,
}

impl Extremes {
    fn new(x0: f64, v0: f64, t0: f64) -> Self {
        Extremes { prev: Some((t0, x0, v0)), min: x0, max: x0, sq: 0.0, time: 0.0 }
    }

    fn step(&mut self, t1: f64, x1: f64, v1: f64) {
        if let Some((t0, x0, v0)) = self.prev {
            let h = t1 - t0;
            if h > 0.0 {
                self.sq += 0.5 * h * (x0 * x0 + x1 * x1);
                self.time += h;
                if v0 * v1 < 0.0 {
                    for (_, e) in hermite_extrema(x0, v0 * h, x1, v1 * h).into_iter().flatten() {
                        self.min = self.min.min(e);
                        self.max = self.max.max(e);
                    }
                }
            }
        }
        self.min = self.min.min(x1);
        self.max = self.max.max(x1);
        self.prev = Some((t1, x1, v1));
    }

    fn stats(&self) -> OrbitStats {
        let rms = if self.time > 0.0 { (self.sq / self.time).sqrt() } else { self.min.abs() };
        OrbitStats { lam_min: self.min, lam_max: self.max, lam_rms: rms }
    }
}

impl<P, T> Shooter<P, T> {
    /// A shooter with the given solvers.
    pub fn new(plain: P, tangent: T) -> Self {
        Shooter { plain, tangent, stats: SolverStats::default() }
    }

    /// `Pⁿ(x)` (plain run from `t = 0`).
    pub fn map<const N: usize, S>(
        &mut self,
        sys: &S,
        x: &Vector<N>,
        n: u32,
    ) -> Result<Vector<N>, ContinuationError>
    where
        S: ForcedSystem<N>,
        P: Solver<N>,
    {
        let period = sys.period();
        self.plain.reset(0.0, x);
        let mut res = Ok(());
        for k in 1..=n {
            res = self.plain.advance(sys, f64::from(k) * period, &mut NoObserver);
            if res.is_err() {
                break;
            }
        }
        self.stats += self.plain.stats();
        res.map_err(|e| ContinuationError::Solve(e.to_string()))?;
        let y = *self.plain.state();
        if sys.diverged(&y) {
            return Err(ContinuationError::Solve("the orbit diverged".into()));
        }
        Ok(y)
    }

    /// `Pⁿ(x)`, `∂Pⁿ/∂x` and (with `watch`) the extremes of the clearance coordinate.
    pub fn map_with_monodromy<const N: usize, const M: usize, S>(
        &mut self,
        sys: &S,
        x: &Vector<N>,
        n: u32,
        watch: Option<Clearance>,
    ) -> Result<MapEval<N>, ContinuationError>
    where
        S: ForcedSystem<N>,
        T: Solver<M>,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        let mut stats = SolverStats::default();
        let (found, orbit) = match watch {
            Some(c) => {
                let mut ex = Extremes::new(x[c.pos], x[c.vel], 0.0);
                let mut obs = |_t0: f64, t1: f64, z: &Vector<M>, _r: Region| {
                    ex.step(t1, z[c.pos], z[c.vel]);
                };
                let found = monodromy(sys, &mut self.tangent, 0, x, n, &mut obs, &mut stats);
                (found, Some(ex.stats()))
            }
            None => (monodromy(sys, &mut self.tangent, 0, x, n, &mut NoObserver, &mut stats), None),
        };
        self.stats += stats;
        let Monodromy { image, phi } =
            found.map_err(|e| ContinuationError::Solve(e.to_string()))?;
        Ok(MapEval { image, monodromy: phi, orbit })
    }

    /// Newton's method on `Pⁿ(x) − x` at a fixed system, from `x`: the fixed point and the map
    /// there, once `|Pⁿ(x) − x| ≤ tol (1 + |x|)`.
    pub fn newton<const N: usize, const M: usize, S>(
        &mut self,
        sys: &S,
        x0: &Vector<N>,
        n: u32,
        tol: f64,
        max_iter: u32,
    ) -> Result<(Vector<N>, MapEval<N>), ContinuationError>
    where
        S: ForcedSystem<N>,
        T: Solver<M>,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        let mut x = *x0;
        for _ in 0..max_iter {
            let m = self.map_with_monodromy(sys, &x, n, None)?;
            let r = m.image - x;
            if r.norm() <= tol * (1.0 + x.norm()) {
                return Ok((x, m));
            }
            let a = nalgebra::DMatrix::from_iterator(N, N, m.monodromy.iter().copied())
                - nalgebra::DMatrix::<f64>::identity(N, N);
            let g = nalgebra::DVector::from_iterator(N, r.iter().map(|v| -v));
            let dx = a
                .lu()
                .solve(&g)
                .ok_or_else(|| ContinuationError::Newton("singular Newton matrix".into()))?;
            for (xi, di) in x.iter_mut().zip(dx.iter()) {
                *xi += di;
            }
        }
        Err(ContinuationError::Newton(format!("no convergence in {max_iter} iterations")))
    }
}
