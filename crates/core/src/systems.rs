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

/// Damped Mathieu equation `x'' + 2 ζ x' + (1 + ε cos(ω t)) x = 0`; states `[x, x']`.
///
/// Linear with a periodic coefficient: `x = 0` is a period-1 orbit whose Floquet multipliers
/// are those of the fundamental matrix over one period `2π/ω`. Near `ω = 2` (the principal
/// parametric resonance) a real multiplier passes −1 on the boundary of the instability tongue.
#[derive(Debug, Clone, Copy)]
pub struct Mathieu {
    /// Damping ratio ζ.
    pub zeta: f64,
    /// Relative stiffness variation ε.
    pub eps: f64,
    /// Frequency ω of the stiffness variation.
    pub omega: f64,
}

impl ForcedSystem<2> for Mathieu {
    fn period(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.omega
    }
    fn rhs(&self, t: f64, x: &Vector<2>, _region: Region, dx: &mut Vector<2>) {
        dx[0] = x[1];
        dx[1] = -2.0 * self.zeta * x[1] - (1.0 + self.eps * (self.omega * t).cos()) * x[0];
    }
    fn jacobian(&self, t: f64, _x: &Vector<2>, _region: Region, jac: &mut Matrix<2>) {
        let k = 1.0 + self.eps * (self.omega * t).cos();
        *jac = Matrix::<2>::new(0.0, 1.0, -k, -2.0 * self.zeta);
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
    fn excursion(
        &self,
        x0: &Vector<2>,
        f0: &Vector<2>,
        x1: &Vector<2>,
        f1: &Vector<2>,
        h: f64,
        region: Region,
    ) -> Option<(Region, f64)> {
        deadzone_excursion(x0[0], f0[0], x1[0], f1[0], h, self.b, region)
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

/// The dead zone's [`ForcedSystem::excursion`]: the interior extrema of the cubic Hermite
/// interpolant of `λ` over a step (ends `l0`, `l1`, rates `d0`, `d1`, length `h`), earliest
/// first; the first one outside `region` gives `(its region, its θ)`.
#[inline]
pub fn deadzone_excursion(
    l0: f64,
    d0: f64,
    l1: f64,
    d1: f64,
    h: f64,
    b: f64,
    region: Region,
) -> Option<(Region, f64)> {
    let (s0, s1) = (d0 * h, d1 * h);
    // Most steps are far from both surfaces: the interpolant lies within its end values widened
    // by 4/27 of the end slopes (the largest |h10|, |h11| of the Hermite basis on [0, 1]). Where
    // that band (taken a little wider, for rounding) stays in `region`, no extremum can leave it.
    let reach = 0.15 * (s0.abs() + s1.abs()) + 1e-12 * (l0.abs() + l1.abs());
    let (lo, hi) = (l0.min(l1) - reach, l0.max(l1) + reach);
    let stays = match region {
        0 => lo >= -b && hi <= b,
        1 => lo > b,
        _ => hi < -b,
    };
    if stays {
        return None;
    }
    hermite_extrema(l0, s0, l1, s1)
        .into_iter()
        .flatten()
        .map(|(th, y)| (deadzone_region(y, b), th))
        .find(|&(r, _)| r != region)
}

/// The interior extrema `(θ, p(θ))`, `θ ∈ (0, 1)` ascending, of the cubic Hermite polynomial `p`
/// with `p(0) = y0`, `p(1) = y1`, `p'(0) = s0`, `p'(1) = s1` (slopes per unit `θ`).
pub fn hermite_extrema(y0: f64, s0: f64, y1: f64, s1: f64) -> [Option<(f64, f64)>; 2] {
    let p = |th: f64| {
        let (t2, t3) = (th * th, th * th * th);
        (2.0 * t3 - 3.0 * t2 + 1.0) * y0
            + (t3 - 2.0 * t2 + th) * s0
            + (-2.0 * t3 + 3.0 * t2) * y1
            + (t3 - t2) * s1
    };
    // p'(θ) = a θ² + b θ + c.
    let a = 6.0 * (y0 - y1) + 3.0 * (s0 + s1);
    let b = 6.0 * (y1 - y0) - 4.0 * s0 - 2.0 * s1;
    let c = s0;
    let inside = |th: f64| (th > 0.0 && th < 1.0).then(|| (th, p(th)));
    let scale = a.abs().max(b.abs()).max(c.abs());
    if !(scale > 0.0 && scale.is_finite()) {
        return [None, None];
    }
    if a.abs() <= 1e-12 * scale {
        // Quadratic p: one extremum at −c/b.
        return [if b != 0.0 { inside(-c / b) } else { None }, None];
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return [None, None];
    }
    // The numerically stable pair of roots.
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    let (r1, r2) = if q != 0.0 { (q / a, c / q) } else { (0.0, -b / a) };
    let (lo, hi) = if r1 <= r2 { (r1, r2) } else { (r2, r1) };
    match (inside(lo), inside(hi)) {
        (None, x) => [x, None],
        (x, y) => [x, y],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_extrema_of_known_cubics() {
        // p(θ) = θ(1 − θ): p(0) = p(1) = 0, p'(0) = 1, p'(1) = −1, one maximum 1/4 at 1/2.
        let [e, none] = hermite_extrema(0.0, 1.0, 0.0, -1.0);
        let (th, y) = e.unwrap();
        assert!((th - 0.5).abs() < 1e-15 && (y - 0.25).abs() < 1e-15 && none.is_none());
        // p(θ) = 16θ³ − 24θ² + 9θ (p(0) = 0, p(1) = 1, p'(0) = p'(1) = 9): a maximum 1 at
        // θ = 1/4 and a minimum 0 at θ = 3/4.
        let [a, b] = hermite_extrema(0.0, 9.0, 1.0, 9.0);
        let (t1, y1) = a.unwrap();
        let (t2, y2) = b.unwrap();
        assert!((t1 - 0.25).abs() < 1e-14 && (t2 - 0.75).abs() < 1e-14, "{t1} {t2}");
        assert!((y1 - 1.0).abs() < 1e-14 && (y2 - 0.0).abs() < 1e-14, "{y1} {y2}");
        // A monotone cubic has none.
        assert_eq!(hermite_extrema(0.0, 1.0, 1.0, 1.0), [None, None]);
    }

    #[test]
    fn a_dip_below_the_backlash_inside_a_step_is_an_excursion() {
        let b = 1.0;
        // λ from 1.2 down to a minimum under b and back up to 1.2 within the step.
        let (th_region, th) = deadzone_excursion(1.2, -2.0, 1.2, 2.0, 1.0, b, 1).unwrap();
        assert_eq!(th_region, 0);
        assert!((th - 0.5).abs() < 1e-12);
        // The same dip staying above b, and a separation step that stays inside the gap: none.
        assert_eq!(deadzone_excursion(1.2, -0.4, 1.2, 0.4, 1.0, b, 1), None);
        assert_eq!(deadzone_excursion(0.5, -0.4, 0.5, 0.4, 1.0, b, 0), None);
        // Out of the gap into back contact and back.
        assert_eq!(deadzone_excursion(-0.9, -2.0, -0.9, 2.0, 1.0, b, 0).map(|r| r.0), Some(-1));
    }

    /// The band test that skips most steps gives the answer of the full extremum search on
    /// every input, near the surfaces and far from them (a law, over pseudo-random steps).
    #[test]
    fn the_quick_band_test_never_changes_an_excursion() {
        let full = |l0: f64, d0: f64, l1: f64, d1: f64, h: f64, b: f64, region: Region| {
            hermite_extrema(l0, d0 * h, l1, d1 * h)
                .into_iter()
                .flatten()
                .map(|(th, y)| (deadzone_region(y, b), th))
                .find(|&(r, _)| r != region)
        };
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut uniform = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut found, mut skipped) = (0, 0);
        for _ in 0..200_000 {
            let b = 0.5 + 3.0 * uniform();
            let l0 = (uniform() - 0.5) * 4.0 * b;
            let l1 = l0 + (uniform() - 0.5) * 0.5 * b;
            let (d0, d1) = ((uniform() - 0.5) * 4.0, (uniform() - 0.5) * 4.0);
            let h = 0.4 * uniform();
            let region = deadzone_region(l0, b);
            let quick = deadzone_excursion(l0, d0, l1, d1, h, b, region);
            assert_eq!(quick, full(l0, d0, l1, d1, h, b, region), "{l0} {d0} {l1} {d1} {h} {b}");
            found += usize::from(quick.is_some());
            let reach = 0.15 * (d0 * h).abs() + 0.15 * (d1 * h).abs();
            skipped += usize::from(l0.min(l1) - reach > b || l0.max(l1) + reach < b);
        }
        // Both kinds of step were drawn.
        assert!(found > 100 && skipped > 100_000, "{found} excursions, {skipped} far steps");
    }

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
