//! The one abstraction the solvers and the analysis are written against: a periodically forced,
//! piecewise-smooth ODE system with `N` states, `x' = f(t, x)`, `f` T-periodic in `t`.

use nalgebra::{SMatrix, SVector};

/// A state (or tangent) vector with `N` components, on the stack.
pub type Vector<const N: usize> = SVector<f64, N>;
/// An `N x N` matrix (Jacobians, Newton iteration matrices), on the stack.
pub type Matrix<const N: usize> = SMatrix<f64, N, N>;

/// The explicit time dependence of a field at one time, for systems whose field depends on `t`
/// only through a few numbers (the face gear: mesh stiffness κ(τ) and forcing F(τ)). A
/// period-locked solver tabulates it once per period ([`ForcedSystem::forcing`]) instead of
/// evaluating trigonometric series in every right-hand side.
pub type Forcing = [f64; 4];

/// Label of one smooth piece of a piecewise-smooth vector field (`0` for smooth systems).
///
/// The dead-zone mesh has three: `-1` (back-side contact, λ < −b), `0` (separation, |λ| ≤ b),
/// `1` (drive-side contact, λ > b).
pub type Region = i8;

/// A periodically forced ODE system `x' = f(t, x)` with forcing period [`ForcedSystem::period`].
///
/// The vector field may be piecewise smooth: [`ForcedSystem::region`] says which smooth piece a state
/// lies in, and [`ForcedSystem::rhs`] / [`ForcedSystem::jacobian`] evaluate the smooth extension of a
/// given piece, so that a step that ends exactly on a switching surface keeps the order of the
/// method. The solvers locate every change of region inside a step with
/// [`ForcedSystem::boundary`] and stop on it.
pub trait ForcedSystem<const N: usize> {
    /// Period `T` of the explicit time dependence (the stroboscopic section is `t = k T`).
    fn period(&self) -> f64;

    /// The smooth piece of the vector field that contains `x`.
    fn region(&self, _x: &Vector<N>) -> Region {
        0
    }

    /// Event function for leaving region `from` towards region `to`: positive on the `from` side,
    /// zero on the first switching surface met on the way to `to`, continuous in `x`.
    fn boundary(&self, _x: &Vector<N>, _from: Region, _to: Region) -> f64 {
        1.0
    }

    /// The region entered when a trajectory in `from`, heading for a state in `to`, crosses the
    /// surface located with `boundary(x, from, to)`: the neighbour of `from` on the way to `to`.
    /// After stepping onto that surface a solver continues with this region's field.
    fn neighbour(&self, _from: Region, to: Region) -> Region {
        to
    }

    /// A switching surface crossed and crossed back inside one step whose two ends both lie in
    /// `region`, judged from the step's cubic Hermite interpolant (ends `x0`, `x1`, slopes `f0`,
    /// `f1`, length `h`): `Some((to, θ))` when the interpolant is in region `to` at the fraction
    /// `θ ∈ (0, 1)` of the step (at its deepest point across the surface). The solvers then
    /// step to `θ` and locate the crossing before it, so that a contact episode shorter than a
    /// step is not missed. `None` (the default): surfaces are seen at step ends only.
    fn excursion(
        &self,
        _x0: &Vector<N>,
        _f0: &Vector<N>,
        _x1: &Vector<N>,
        _f1: &Vector<N>,
        _h: f64,
        _region: Region,
    ) -> Option<(Region, f64)> {
        None
    }

    /// `dx = f(t, x)` with the smooth field of `region` (in place, no allocation).
    fn rhs(&self, t: f64, x: &Vector<N>, region: Region, dx: &mut Vector<N>);

    /// `jac = ∂f/∂x (t, x)` with the smooth field of `region`.
    fn jacobian(&self, t: f64, x: &Vector<N>, region: Region, jac: &mut Matrix<N>);

    /// The mesh force at `(t, x)` (for the dynamic load factor), or `None` (the default) for a
    /// system without a gear mesh.
    fn mesh_force(&self, _t: f64, _x: &Vector<N>) -> Option<f64> {
        None
    }

    /// An upper bound of [`ForcedSystem::mesh_force`] at `x` over every `t`, or `None` (the
    /// default) when none is known. A sample whose bound is below the largest mesh force of the
    /// window so far cannot raise the dynamic load factor: its force is not evaluated.
    fn mesh_force_bound(&self, _x: &Vector<N>) -> Option<f64> {
        None
    }

    /// The static mesh force (the mean load alone) the dynamic load factor is relative to, or
    /// `None` (the default).
    fn static_mesh_force(&self) -> Option<f64> {
        None
    }

    /// The explicit time dependence of the field at `t` (see [`Forcing`]), or `None` (the
    /// default) when the system does not factor it out. When it is `Some`,
    /// [`ForcedSystem::rhs_forced`] with `forcing(t)` must equal [`ForcedSystem::rhs`] at `t`.
    fn forcing(&self, _t: f64) -> Option<Forcing> {
        None
    }

    /// [`ForcedSystem::rhs`] with the time dependence given as `forcing = forcing(t)` (the
    /// default ignores it and calls `rhs`).
    #[inline]
    fn rhs_forced(
        &self,
        t: f64,
        _forcing: &Forcing,
        x: &Vector<N>,
        region: Region,
        dx: &mut Vector<N>,
    ) {
        self.rhs(t, x, region, dx);
    }

    /// The field of the tangent (variational) system: `dx = f(t, x)` and `dv = ∂f/∂x (t, x) v`,
    /// with `forcing = forcing(t)` when given. The default evaluates [`ForcedSystem::rhs`] and
    /// [`ForcedSystem::jacobian`] and multiplies; a system with a sparse Jacobian overrides it.
    // The per-stage hot path: the field's own arguments plus the tangent's, no struct per call.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn rhs_tangent(
        &self,
        t: f64,
        forcing: Option<&Forcing>,
        x: &Vector<N>,
        v: &Vector<N>,
        region: Region,
        dx: &mut Vector<N>,
        dv: &mut Vector<N>,
    ) {
        match forcing {
            Some(f) => self.rhs_forced(t, f, x, region, dx),
            None => self.rhs(t, x, region, dx),
        }
        let mut j = Matrix::<N>::zeros();
        self.jacobian(t, x, region, &mut j);
        *dv = j * v;
    }

    /// The fastest natural rate of the system: an upper estimate of the largest modulus of the
    /// eigenvalues of its linearised field over the period and the regions, or `None` (the
    /// default) when the system does not know it. Explicit fixed-step solvers bound their step
    /// by it ([`crate::solver::PeriodLockedConfig::steps_for`]): past `h ≈ c / rate` (`c` the
    /// scheme's stability limit) they return noise or diverge. Computed on demand; a solver asks
    /// once per grid.
    fn fastest_rate(&self) -> Option<f64> {
        None
    }

    /// True when the state has left the domain where the model means anything (non-finite, or
    /// beyond a bound): the trajectory is then reported as `diverged`.
    fn diverged(&self, x: &Vector<N>) -> bool {
        !x.iter().all(|v| v.is_finite() && v.abs() < 1e8)
    }
}
