//! Shooting on the stroboscopic map: a period-`n` orbit is a fixed point of `Pⁿ`, the map from
//! the state at `t = 0` to the state at `t = nT`. Newton's method on `Pⁿ(x) − x` takes the
//! monodromy matrix `Φ = ∂Pⁿ/∂x` from `N` runs of the tangent system (one per unit vector, as
//! the Floquet route of [`crate::response`] does). The dead-zone field is continuous across
//! `|λ| = b`, so the saltation matrix at a kink is the identity and `Φ` is the plain product of
//! the pieces' flows; Runge–Kutta methods commute with linearisation, so `Φ` is the exact
//! derivative of the *discretised* map and Newton converges quadratically on it.

use super::{Clearance, ContinuationError, OrbitStats};
use crate::analysis::lyapunov::{Tangent, TangentState};
use crate::solver::{NoObserver, Solver, SolverStats};
use crate::system::{ForcedSystem, Matrix, Region, Vector};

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
                    if let Some(e) = hermite_extremum(x0, v0 * h, x1, v1 * h) {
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

/// The value at the interior stationary point of the cubic Hermite interpolant on `[0, 1]` with
/// end values `p0, p1` and end slopes `m0, m1` (slopes already scaled by the step).
fn hermite_extremum(p0: f64, m0: f64, p1: f64, m1: f64) -> Option<f64> {
    // p(s) = p0 h00 + m0 h10 + p1 h01 + m1 h11; p'(s) = a s² + b s + c.
    let a = 6.0 * p0 + 3.0 * m0 - 6.0 * p1 + 3.0 * m1;
    let b = -6.0 * p0 - 4.0 * m0 + 6.0 * p1 - 2.0 * m1;
    let c = m0;
    let roots: [f64; 2] = if a.abs() < 1e-14 * (b.abs() + c.abs()) {
        [-c / b, f64::NAN]
    } else {
        let d = b * b - 4.0 * a * c;
        if d < 0.0 {
            return None;
        }
        let q = -0.5 * (b + b.signum() * d.sqrt());
        [q / a, c / q]
    };
    let s = roots.into_iter().find(|s| (0.0..=1.0).contains(s))?;
    let (s2, s3) = (s * s, s * s * s);
    Some(
        p0 * (2.0 * s3 - 3.0 * s2 + 1.0)
            + m0 * (s3 - 2.0 * s2 + s)
            + p1 * (-2.0 * s3 + 3.0 * s2)
            + m1 * (s3 - s2),
    )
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
        let tsys = Tangent::new(sys);
        let period = sys.period();
        let mut phi = Matrix::<N>::zeros();
        let mut image = *x;
        let mut orbit = None;
        for i in 0..N {
            let mut e = Vector::<N>::zeros();
            e[i] = 1.0;
            self.tangent.reset(0.0, &<Tangent<'_, S> as TangentState<N, M>>::pack(x, &e));
            let mut res = Ok(());
            match (i, watch) {
                (0, Some(c)) => {
                    let mut ex = Extremes::new(x[c.pos], x[c.vel], 0.0);
                    let mut obs = |_t0: f64, t1: f64, z: &Vector<M>, _r: Region| {
                        ex.step(t1, z[c.pos], z[c.vel]);
                    };
                    for k in 1..=n {
                        res = self.tangent.advance(&tsys, f64::from(k) * period, &mut obs);
                        if res.is_err() {
                            break;
                        }
                    }
                    orbit = Some(ex.stats());
                }
                _ => {
                    for k in 1..=n {
                        res = self.tangent.advance(&tsys, f64::from(k) * period, &mut NoObserver);
                        if res.is_err() {
                            break;
                        }
                    }
                }
            }
            self.stats += self.tangent.stats();
            res.map_err(|e| ContinuationError::Solve(e.to_string()))?;
            let (y, v) = <Tangent<'_, S> as TangentState<N, M>>::split(self.tangent.state());
            if !y.iter().chain(v.iter()).all(|c| c.is_finite()) || sys.diverged(&y) {
                return Err(ContinuationError::Solve("the orbit diverged".into()));
            }
            if i == 0 {
                image = y;
            }
            phi.set_column(i, &v);
        }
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
