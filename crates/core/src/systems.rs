//! Small reference systems with known behaviour, used to verify the solvers and the analysis
//! beyond the face gear.

use crate::system::{ForcedSystem, Matrix, Region, Vector};

/// Forced linear oscillator `x'' + 2 ζ x' + x = F cos(ω t)`; states `[x, x']`.
///
/// Its steady state is known in closed form ([`LinearOscillator::steady_state`]).
#[derive(Debug, Clone, Copy)]
pub struct LinearOscillator {
    /// Damping ratio ζ.
    pub zeta: f64,
    /// Forcing amplitude F.
    pub force: f64,
    /// Forcing frequency ω.
    pub omega: f64,
}

impl LinearOscillator {
    /// The periodic steady state `[x, x']` at time `t`.
    pub fn steady_state(&self, t: f64) -> Vector<2> {
        let (w, z) = (self.omega, self.zeta);
        let re = 1.0 - w * w;
        let im = 2.0 * z * w;
        let den = re * re + im * im;
        // x = A cos(wt) + B sin(wt)
        let a = self.force * re / den;
        let b = self.force * im / den;
        let (s, c) = (w * t).sin_cos();
        Vector::<2>::new(a * c + b * s, -a * w * s + b * w * c)
    }
}

impl ForcedSystem<2> for LinearOscillator {
    fn period(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.omega
    }
    fn rhs(&self, t: f64, x: &Vector<2>, _region: Region, dx: &mut Vector<2>) {
        dx[0] = x[1];
        dx[1] = self.force * (self.omega * t).cos() - 2.0 * self.zeta * x[1] - x[0];
    }
    fn jacobian(&self, _t: f64, _x: &Vector<2>, _region: Region, jac: &mut Matrix<2>) {
        *jac = Matrix::<2>::new(0.0, 1.0, -1.0, -2.0 * self.zeta);
    }
}

/// Forced Duffing oscillator `x'' + δ x' + α x + β x³ = γ cos(ω t)`; states `[x, x']`.
///
/// With `δ = 0.3, α = -1, β = 1, ω = 1.2` it goes period-1 → period-2 → period-4 → chaos as γ
/// grows from 0.20 to 0.50 (Guckenheimer & Holmes, §2.2; Thompson & Stewart, ch. 12).
#[derive(Debug, Clone, Copy)]
pub struct Duffing {
    /// Damping δ.
    pub delta: f64,
    /// Linear stiffness α.
    pub alpha: f64,
    /// Cubic stiffness β.
    pub beta: f64,
    /// Forcing amplitude γ.
    pub gamma: f64,
    /// Forcing frequency ω.
    pub omega: f64,
}

impl ForcedSystem<2> for Duffing {
    fn period(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.omega
    }
    fn rhs(&self, t: f64, x: &Vector<2>, _region: Region, dx: &mut Vector<2>) {
        dx[0] = x[1];
        dx[1] = self.gamma * (self.omega * t).cos()
            - self.delta * x[1]
            - self.alpha * x[0]
            - self.beta * x[0] * x[0] * x[0];
    }
    fn jacobian(&self, _t: f64, x: &Vector<2>, _region: Region, jac: &mut Matrix<2>) {
        *jac = Matrix::<2>::new(0.0, 1.0, -self.alpha - 3.0 * self.beta * x[0] * x[0], -self.delta);
    }
}

/// Single-degree-of-freedom gear mesh with a dead zone (the classic Kahraman–Singh oscillator):
/// `x'' + 2 ζ x' + g(x) = F + A cos(ω t)`, `g` the dead zone of half width `b`; states `[x, x']`.
///
/// The field has a kink at `|x| = b`: regions `-1, 0, 1` as in the face-gear model.
#[derive(Debug, Clone, Copy)]
pub struct DeadZoneOscillator {
    /// Damping ratio ζ.
    pub zeta: f64,
    /// Half backlash b (≥ 0).
    pub b: f64,
    /// Mean force F.
    pub force: f64,
    /// Forcing amplitude A.
    pub amplitude: f64,
    /// Forcing frequency ω.
    pub omega: f64,
}

impl ForcedSystem<2> for DeadZoneOscillator {
    fn period(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.omega
    }
    fn region(&self, x: &Vector<2>) -> Region {
        deadzone_region(x[0], self.b)
    }
    fn boundary(&self, x: &Vector<2>, from: Region, to: Region) -> f64 {
        deadzone_boundary(x[0], self.b, from, to)
    }
    fn neighbour(&self, from: Region, to: Region) -> Region {
        deadzone_neighbour(from, to)
    }
    fn rhs(&self, t: f64, x: &Vector<2>, region: Region, dx: &mut Vector<2>) {
        let g = match region {
            1 => x[0] - self.b,
            -1 => x[0] + self.b,
            _ => 0.0,
        };
        dx[0] = x[1];
        dx[1] = self.force + self.amplitude * (self.omega * t).cos() - 2.0 * self.zeta * x[1] - g;
    }
    fn jacobian(&self, _t: f64, _x: &Vector<2>, region: Region, jac: &mut Matrix<2>) {
        let dg = if region == 0 { 0.0 } else { 1.0 };
        *jac = Matrix::<2>::new(0.0, 1.0, -dg, -2.0 * self.zeta);
    }
}

/// `x' = −1` for `x > 0`, `+1` for `x ≤ 0`: every trajectory reaches `x = 0` and is held there
/// (a sliding mode) — the worst case for chattering between two regions, used to test that the
/// solvers neither stall nor jump across such a surface.
#[derive(Debug, Clone, Copy)]
pub struct SlidingMode;

impl ForcedSystem<1> for SlidingMode {
    fn period(&self) -> f64 {
        1.0
    }
    fn region(&self, x: &Vector<1>) -> Region {
        Region::from(x[0] > 0.0)
    }
    fn boundary(&self, x: &Vector<1>, from: Region, _to: Region) -> f64 {
        if from == 1 {
            x[0]
        } else {
            -x[0]
        }
    }
    fn rhs(&self, _t: f64, _x: &Vector<1>, region: Region, dx: &mut Vector<1>) {
        dx[0] = if region == 1 { -1.0 } else { 1.0 };
    }
    fn jacobian(&self, _t: f64, _x: &Vector<1>, _r: Region, jac: &mut Matrix<1>) {
        jac.fill(0.0);
    }
}

/// Region of the dead zone `g(λ)` of half width `b` that contains `lam` (boundary points belong
/// to the separation region `0`).
#[inline]
pub fn deadzone_region(lam: f64, b: f64) -> Region {
    if lam > b {
        1
    } else if lam < -b {
        -1
    } else {
        0
    }
}

/// Event function of the dead zone: positive on the `from` side of the first surface
/// (`λ = b` or `λ = −b`) met on the way from region `from` to region `to`.
#[inline]
pub fn deadzone_boundary(lam: f64, b: f64, from: Region, to: Region) -> f64 {
    match (from, to.cmp(&from)) {
        (1, _) => lam - b,
        (-1, _) => -(lam + b),
        (_, std::cmp::Ordering::Greater) => b - lam,
        _ => lam + b,
    }
}

/// The dead-zone region entered from `from` on the way to `to`: regions are ordered `-1, 0, 1`,
/// so the neighbour is one step towards `to`.
#[inline]
pub fn deadzone_neighbour(from: Region, to: Region) -> Region {
    from + (to - from).signum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadzone_boundary_is_positive_on_the_from_side() {
        let b = 1.0;
        assert!(deadzone_boundary(1.5, b, 1, 0) > 0.0 && deadzone_boundary(0.5, b, 1, 0) < 0.0);
        assert!(deadzone_boundary(1.5, b, 1, -1) > 0.0 && deadzone_boundary(0.5, b, 1, -1) < 0.0);
        assert!(deadzone_boundary(0.5, b, 0, 1) > 0.0 && deadzone_boundary(1.5, b, 0, 1) < 0.0);
        assert!(deadzone_boundary(-0.5, b, 0, -1) > 0.0 && deadzone_boundary(-1.5, b, 0, -1) < 0.0);
        assert!(deadzone_boundary(-1.5, b, -1, 0) > 0.0 && deadzone_boundary(-0.5, b, -1, 0) < 0.0);
    }

    #[test]
    fn linear_steady_state_satisfies_the_ode() {
        let s = LinearOscillator { zeta: 0.05, force: 1.0, omega: 0.9 };
        let t = 0.37;
        let h = 1e-5;
        let x = s.steady_state(t);
        let acc = (s.steady_state(t + h)[1] - s.steady_state(t - h)[1]) / (2.0 * h);
        let mut dx = Vector::<2>::zeros();
        s.rhs(t, &x, 0, &mut dx);
        assert!((acc - dx[1]).abs() < 1e-8, "{acc} vs {}", dx[1]);
    }
}
