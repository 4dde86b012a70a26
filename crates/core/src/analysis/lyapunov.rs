//! The largest Lyapunov exponent from the variational equations integrated with the trajectory
//! (Benettin et al., Meccanica 15 (1980) 9): the augmented system `[x; v]`,
//! `x' = f(τ, x)`, `v' = J(τ, x) v`, with `v` renormalised and the log growth accumulated.
//!
//! **Piecewise-smooth fields.** The tangent system takes its region, switching surfaces and
//! neighbours from the `x` part, so a solver stops on every dead-zone kink exactly as for the
//! plain system and `v` is propagated with the Jacobian of the piece in use. The dead-zone field
//! `g(λ)` is continuous across `|λ| = b` (only its slope jumps), so the saltation matrix at a
//! crossing is the identity and the piecewise Jacobian is the whole story.
//!
//! **Jacobian of the tangent system** (used only by implicit solvers for their Newton matrix):
//! `[[J, 0], [∂(J v)/∂x, J]]` with the lower-left block set to zero, i.e. block-diag(J, J).
//! For the dead-zone face-gear model `J` does not depend on `x` inside a region (the field is
//! piecewise linear in `x`), so this is exact; for the polynomial backlash it is an approximate
//! Newton matrix (the iteration converges, possibly in more iterations).
//!
//! The exponent is per unit of the system's time (τ for the face gear). The `N → M = 2N`
//! implementations are generated for `N = 1, 2, 3, 4, 6, 12` (`M = 2, 4, 6, 8, 12, 24`).

use crate::system::{ForcedSystem, Forcing, Matrix, Region, Vector};

/// The augmented system `[x; v]` of a system `S` with `N` states, `M = 2N` states in all:
/// `x' = f(τ, x)`, `v' = J(τ, x) v` (see the module documentation).
#[derive(Debug, Clone, Copy)]
pub struct Tangent<'a, S: ?Sized> {
    /// The underlying system.
    pub sys: &'a S,
}

impl<'a, S: ?Sized> Tangent<'a, S> {
    /// The tangent system of `sys`.
    pub fn new(sys: &'a S) -> Self {
        Self { sys }
    }
}

/// Packing and unpacking of the augmented state `[x; v]` (implemented with the
/// [`ForcedSystem`] impls of [`Tangent`]).
pub trait TangentState<const N: usize, const M: usize> {
    /// `[x; v]`.
    fn pack(x: &Vector<N>, v: &Vector<N>) -> Vector<M>;
    /// `(x, v)` of `[x; v]`.
    fn split(z: &Vector<M>) -> (Vector<N>, Vector<N>);
}

/// `z[off .. off + N]` as a vector, by a plain slice copy (a `fixed_rows(..).into_owned()`
/// goes through nalgebra's iterator allocation, which is not always inlined: measured at 21 %
/// of a sweep's time once it was not).
#[inline(always)]
fn rows<const N: usize, const M: usize>(z: &Vector<M>, off: usize) -> Vector<N> {
    let mut x = Vector::<N>::zeros();
    x.as_mut_slice().copy_from_slice(&z.as_slice()[off..off + N]);
    x
}

/// Writes `x` into `z[off .. off + N]`.
#[inline(always)]
fn set_rows<const N: usize, const M: usize>(z: &mut Vector<M>, off: usize, x: &Vector<N>) {
    z.as_mut_slice()[off..off + N].copy_from_slice(x.as_slice());
}

macro_rules! tangent_impl {
    ($n:literal, $m:literal) => {
        impl<S: ForcedSystem<$n> + ?Sized> TangentState<$n, $m> for Tangent<'_, S> {
            #[inline]
            fn pack(x: &Vector<$n>, v: &Vector<$n>) -> Vector<$m> {
                let mut z = Vector::<$m>::zeros();
                set_rows(&mut z, 0, x);
                set_rows(&mut z, $n, v);
                z
            }
            #[inline]
            fn split(z: &Vector<$m>) -> (Vector<$n>, Vector<$n>) {
                (rows(z, 0), rows(z, $n))
            }
        }

        impl<S: ForcedSystem<$n> + ?Sized> ForcedSystem<$m> for Tangent<'_, S> {
            fn fastest_rate(&self) -> Option<f64> {
                // The tangent block has the same linear part: the same eigenvalues.
                self.sys.fastest_rate()
            }

            fn period(&self) -> f64 {
                self.sys.period()
            }
            fn region(&self, z: &Vector<$m>) -> Region {
                self.sys.region(&rows(z, 0))
            }
            fn boundary(&self, z: &Vector<$m>, from: Region, to: Region) -> f64 {
                self.sys.boundary(&rows(z, 0), from, to)
            }
            fn neighbour(&self, from: Region, to: Region) -> Region {
                self.sys.neighbour(from, to)
            }
            #[inline]
            fn rhs(&self, t: f64, z: &Vector<$m>, region: Region, dz: &mut Vector<$m>) {
                let (x, v) = <Self as TangentState<$n, $m>>::split(z);
                let (mut fx, mut jv) = (Vector::<$n>::zeros(), Vector::<$n>::zeros());
                self.sys.rhs_tangent(t, None, &x, &v, region, &mut fx, &mut jv);
                set_rows(dz, 0, &fx);
                set_rows(dz, $n, &jv);
            }
            fn forcing(&self, t: f64) -> Option<Forcing> {
                self.sys.forcing(t)
            }
            #[inline]
            fn rhs_forced(
                &self,
                t: f64,
                f: &Forcing,
                z: &Vector<$m>,
                region: Region,
                dz: &mut Vector<$m>,
            ) {
                let (x, v) = <Self as TangentState<$n, $m>>::split(z);
                let (mut fx, mut jv) = (Vector::<$n>::zeros(), Vector::<$n>::zeros());
                self.sys.rhs_tangent(t, Some(f), &x, &v, region, &mut fx, &mut jv);
                set_rows(dz, 0, &fx);
                set_rows(dz, $n, &jv);
            }
            fn jacobian(&self, t: f64, z: &Vector<$m>, region: Region, jac: &mut Matrix<$m>) {
                let x: Vector<$n> = rows(z, 0);
                let mut j = Matrix::<$n>::zeros();
                self.sys.jacobian(t, &x, region, &mut j);
                jac.fill(0.0);
                jac.fixed_view_mut::<$n, $n>(0, 0).copy_from(&j);
                jac.fixed_view_mut::<$n, $n>($n, $n).copy_from(&j);
            }
            fn diverged(&self, z: &Vector<$m>) -> bool {
                let (x, v) = <Self as TangentState<$n, $m>>::split(z);
                self.sys.diverged(&x) || !v.iter().all(|c| c.is_finite())
            }
        }
    };
}

tangent_impl!(1, 2);
tangent_impl!(2, 4);
tangent_impl!(3, 6);
tangent_impl!(4, 8);
tangent_impl!(6, 12);
tangent_impl!(12, 24);

/// Running sum of the log growth of the tangent vector (Benettin renormalisation).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LyapunovAccumulator {
    log_growth: f64,
    elapsed: f64,
}

impl LyapunovAccumulator {
    /// Nothing accumulated.
    pub fn new() -> Self {
        Self::default()
    }

    /// Starts from a tangent vector of norm `norm` that is not renormalised first: the growth
    /// is counted from that norm (non-positive or non-finite norms count from 1).
    pub fn from_norm(norm: f64) -> Self {
        let base = if norm.is_finite() && norm > 0.0 { norm.ln() } else { 0.0 };
        Self { log_growth: -base, elapsed: 0.0 }
    }

    /// Adds `ln |v|` to the log growth and returns `v / |v|` (`None` when `|v|` is zero or not
    /// finite: the exponent cannot be continued).
    pub fn renormalise<const N: usize>(&mut self, v: &Vector<N>) -> Option<Vector<N>> {
        let norm = v.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return None;
        }
        self.log_growth += norm.ln();
        Some(v / norm)
    }

    /// Adds elapsed time (since the last unit tangent vector was set).
    pub fn add_time(&mut self, dt: f64) {
        self.elapsed += dt;
    }

    /// Log growth accumulated so far.
    pub fn log_growth(&self) -> f64 {
        self.log_growth
    }

    /// Time accumulated so far.
    pub fn elapsed(&self) -> f64 {
        self.elapsed
    }

    /// The exponent: log growth per unit time (`None` before any time has elapsed).
    pub fn exponent(&self) -> Option<f64> {
        (self.elapsed > 0.0).then(|| self.log_growth / self.elapsed)
    }
}

/// A deterministic unit start vector for the tangent part (generic direction: components drawn
/// from [`SplitMix64`](crate::analysis::SplitMix64) in `[−1, 1)`, normalised).
pub fn initial_tangent<const N: usize>(seed: u64) -> Vector<N> {
    let mut g = crate::analysis::SplitMix64::new(seed);
    let v = Vector::<N>::from_fn(|_, _| 2.0 * g.next_f64() - 1.0);
    let n = v.norm();
    if n > 0.0 {
        v / n
    } else {
        let mut e = Vector::<N>::zeros();
        e[0] = 1.0;
        e
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::solver::Rk4;
    use crate::solver::{NoObserver, Solver};

    /// The Lorenz system (σ, ρ, β), autonomous: a nominal period 1.0 sets the renormalisation
    /// interval and the section.
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct Lorenz {
        pub sigma: f64,
        pub rho: f64,
        pub beta: f64,
    }

    impl ForcedSystem<3> for Lorenz {
        fn period(&self) -> f64 {
            1.0
        }
        fn rhs(&self, _t: f64, x: &Vector<3>, _r: Region, dx: &mut Vector<3>) {
            dx[0] = self.sigma * (x[1] - x[0]);
            dx[1] = x[0] * (self.rho - x[2]) - x[1];
            dx[2] = x[0] * x[1] - self.beta * x[2];
        }
        fn jacobian(&self, _t: f64, x: &Vector<3>, _r: Region, j: &mut Matrix<3>) {
            *j = Matrix::<3>::new(
                -self.sigma,
                self.sigma,
                0.0,
                self.rho - x[2],
                -1.0,
                -x[0],
                x[1],
                x[0],
                -self.beta,
            );
        }
    }

    pub(crate) const LORENZ: Lorenz = Lorenz { sigma: 10.0, rho: 28.0, beta: 8.0 / 3.0 };

    // Sprott, "Chaos and Time-Series Analysis" (Oxford, 2003), Appendix A (Table A.1): the Lorenz
    // attractor at σ = 10, ρ = 28, β = 8/3 has Lyapunov exponents (0.9056, 0, −14.5723).
    #[test]
    fn lorenz_largest_exponent() {
        let tan = Tangent::new(&LORENZ);
        let mut rk = Rk4::<6>::with_steps(200); // h = 0.005
        let x0 = Vector::<3>::new(1.0, 1.0, 20.0);
        rk.reset(0.0, &Tangent::<Lorenz>::pack(&x0, &initial_tangent::<3>(3)));
        rk.advance(&tan, 50.0, &mut NoObserver).unwrap();
        let mut acc = LyapunovAccumulator::new();
        let mut t = 50.0;
        for _ in 0..5000 {
            let (x, v) = Tangent::<Lorenz>::split(rk.state());
            let u = acc.renormalise(&v).unwrap();
            rk.reset(t, &Tangent::<Lorenz>::pack(&x, &u));
            t += 1.0;
            rk.advance(&tan, t, &mut NoObserver).unwrap();
            acc.add_time(1.0);
        }
        let (_, v) = Tangent::<Lorenz>::split(rk.state());
        acc.renormalise(&v).unwrap();
        let lle = acc.exponent().unwrap();
        assert!((lle - 0.9056).abs() < 0.02 * 0.9056, "Lorenz LLE {lle}");
    }

    #[test]
    fn tangent_rhs_is_f_and_jv() {
        let tan = Tangent::new(&LORENZ);
        let x = Vector::<3>::new(1.0, -2.0, 3.0);
        let v = Vector::<3>::new(0.5, 0.25, -1.0);
        let z = Tangent::<Lorenz>::pack(&x, &v);
        let mut dz = Vector::<6>::zeros();
        tan.rhs(0.0, &z, 0, &mut dz);
        let (fx, jv) = Tangent::<Lorenz>::split(&dz);
        // J v against a central difference of f along v.
        let h = 1e-6;
        let (mut fp, mut fm, mut f0) =
            (Vector::<3>::zeros(), Vector::<3>::zeros(), Vector::<3>::zeros());
        LORENZ.rhs(0.0, &(x + h * v), 0, &mut fp);
        LORENZ.rhs(0.0, &(x - h * v), 0, &mut fm);
        LORENZ.rhs(0.0, &x, 0, &mut f0);
        assert!((fx - f0).amax() == 0.0);
        assert!((jv - (fp - fm) / (2.0 * h)).amax() < 1e-6);
        let mut jac = Matrix::<6>::zeros();
        tan.jacobian(0.0, &z, 0, &mut jac);
        assert_eq!(jac.fixed_view::<3, 3>(3, 0).amax(), 0.0);
        assert_eq!(jac.fixed_view::<3, 3>(3, 3), jac.fixed_view::<3, 3>(0, 0));
    }

    #[test]
    fn regions_come_from_the_x_part() {
        let dz = crate::systems::DeadZoneOscillator {
            zeta: 0.05,
            b: 1.0,
            force: 0.1,
            amplitude: 0.5,
            omega: 1.0,
        };
        let tan = Tangent::new(&dz);
        let z = Vector::<4>::new(1.5, 0.0, -100.0, 0.0); // v far in region −1: ignored
        assert_eq!(tan.region(&z), 1);
        assert!(tan.boundary(&z, 1, 0) > 0.0);
        assert_eq!(tan.neighbour(1, -1), 0);
        assert!(!tan.diverged(&z));
        assert!(tan.diverged(&Vector::<4>::new(0.0, 0.0, f64::NAN, 0.0)));
    }
}
