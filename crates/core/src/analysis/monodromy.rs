//! The monodromy matrix `Φ = ∂Pⁿ/∂x` of the `n`-period stroboscopic map, from `N` runs of the
//! tangent system, one per unit vector. The dead-zone field is continuous across `|λ| = b`, so
//! the saltation matrix at a kink is the identity and `Φ` is the plain product of the pieces'
//! flows; Runge–Kutta methods commute with linearisation, so `Φ` is the exact derivative of the
//! *discretised* map. One routine for the Floquet multipliers of a periodic window
//! ([`crate::response`]) and for shooting ([`crate::continuation`]).

use super::lyapunov::{Tangent, TangentState};
use crate::solver::{NoObserver, SolveError, Solver, SolverStats, StepObserver};
use crate::system::{ForcedSystem, Matrix, Vector};

/// `Pⁿ(x)` and `∂Pⁿ/∂x` at one state.
#[derive(Debug, Clone, Copy)]
pub struct Monodromy<const N: usize> {
    /// `Pⁿ(x)`: the state part of the first tangent run.
    pub image: Vector<N>,
    /// `∂Pⁿ/∂x`, a column per unit vector.
    pub phi: Matrix<N>,
}

/// Why a monodromy matrix could not be computed.
#[derive(Debug, Clone, thiserror::Error)]
pub enum MonodromyError {
    /// A tangent run failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// The orbit or its tangent left the finite numbers, or the model's divergence bound.
    #[error("the orbit diverged")]
    Diverged,
}

/// `Pⁿ` and its derivative from `x` at `τ = k0 T`: `N` tangent runs of `n` periods, the first
/// watched by `first` (the others by none). The work is added to `stats`.
pub fn monodromy<const N: usize, const M: usize, S, T, O>(
    sys: &S,
    tangent: &mut T,
    k0: u64,
    x: &Vector<N>,
    n: u32,
    first: &mut O,
    stats: &mut SolverStats,
) -> Result<Monodromy<N>, MonodromyError>
where
    S: ForcedSystem<N>,
    T: Solver<M>,
    O: StepObserver<M>,
    for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
{
    let tsys = Tangent::new(sys);
    let period = sys.period();
    let mut phi = Matrix::<N>::zeros();
    let mut image = *x;
    for i in 0..N {
        let mut e = Vector::<N>::zeros();
        e[i] = 1.0;
        tangent.reset(k0 as f64 * period, &<Tangent<'_, S> as TangentState<N, M>>::pack(x, &e));
        let mut res = Ok(());
        for k in 1..=u64::from(n) {
            let t = (k0 + k) as f64 * period;
            res = if i == 0 {
                tangent.advance(&tsys, t, first)
            } else {
                tangent.advance(&tsys, t, &mut NoObserver)
            };
            if res.is_err() {
                break;
            }
        }
        *stats += tangent.stats();
        res?;
        let (y, v) = <Tangent<'_, S> as TangentState<N, M>>::split(tangent.state());
        if !y.iter().chain(v.iter()).all(|c| c.is_finite()) || sys.diverged(&y) {
            return Err(MonodromyError::Diverged);
        }
        if i == 0 {
            image = y;
        }
        phi.set_column(i, &v);
    }
    Ok(Monodromy { image, phi })
}
