//! The exact solution of the single-degree-of-freedom dead-zone oscillator
//! `x'' + 2ζx' + g(x) = F + A cos(ωt)` (`g` the dead zone of half width `b`, unit stiffness in
//! contact): the reference for every scheme's kink crossing.
//!
//! The field is linear with constant coefficients in each region, so each piece between two
//! crossings has a closed form (a particular solution plus the homogeneous one fitted to the
//! piece's start), and a crossing time is the first root of `x(t) = ±b` on the closed form,
//! found by sampling the piece finely, catching an extremum between samples by the sign of `x'`,
//! and bisecting to the last bit. Nothing here calls the solvers, their root finder or the
//! system's `rhs`: a shared error cannot cancel. Its own error is rounding (about 1e-14 over ten
//! periods, `exact_solution_satisfies_the_ode_and_is_continuous` measures it).
//!
//! Declared once in `solver/mod.rs` (tests only); each solver's test module uses it.

use crate::system::Vector;
use crate::systems::DeadZoneOscillator;

/// The oscillator's parameters (the fields of `systems::DeadZoneOscillator`: only its data is
/// read, never its field or its solvers).
#[derive(Debug, Clone, Copy)]
pub struct ExactDeadZone {
    pub zeta: f64,
    pub b: f64,
    pub force: f64,
    pub amplitude: f64,
    pub omega: f64,
}

/// One smooth piece: region, start time, and the coefficients of its closed form in `s = t − t0`.
#[derive(Debug, Clone, Copy)]
struct Piece {
    region: i32,
    t0: f64,
    /// Constant (contact: the static offset F ± b; gap: the homogeneous constant).
    c0: f64,
    /// Slope of the secular term (gap only: F/(2ζ)), per unit `s`.
    slope: f64,
    /// Forced response P cos ωt + Q sin ωt (in absolute `t`).
    p: f64,
    q: f64,
    /// Homogeneous coefficients: contact `e^{−ζs}(h1 cos ω_d s + h2 sin ω_d s)`; gap `h1 e^{−2ζs}`.
    h1: f64,
    h2: f64,
}

impl ExactDeadZone {
    /// The reference for `sys`.
    pub fn of(sys: &DeadZoneOscillator) -> Self {
        ExactDeadZone {
            zeta: sys.zeta,
            b: sys.b,
            force: sys.force,
            amplitude: sys.amplitude,
            omega: sys.omega,
        }
    }

    /// The exact state at `t` from `x0` at `t = 0`.
    pub fn state_at(&self, x0: Vector<2>, t: f64) -> Vector<2> {
        let [x, v] = self.states(x0[0], x0[1], &[t]).0[0];
        Vector::<2>::new(x, v)
    }

    fn wd(&self) -> f64 {
        (1.0 - self.zeta * self.zeta).sqrt()
    }

    fn region_of(&self, x: f64) -> i32 {
        if x > self.b {
            1
        } else if x < -self.b {
            -1
        } else {
            0
        }
    }

    /// The piece of `region` starting at `(t0, x, v)`.
    fn piece(&self, region: i32, t0: f64, x: f64, v: f64) -> Piece {
        let (z, w, a) = (self.zeta, self.omega, self.amplitude);
        assert!(z > 0.0 && z < 1.0, "the closed forms assume 0 < zeta < 1");
        let (c, s) = ((w * t0).cos(), (w * t0).sin());
        if region == 0 {
            // x'' + 2ζx' = F + A cos ωt.
            let d = w * w + 4.0 * z * z;
            let (p, q) = (-a / d, 2.0 * z * a / (w * d));
            let slope = self.force / (2.0 * z);
            let (xp, vp) = (p * c + q * s, w * (q * c - p * s) + slope);
            // x = c0 + h1 e^{−2ζs} + slope s + forced.
            let h1 = -(v - vp) / (2.0 * z);
            Piece { region, t0, c0: x - xp - h1, slope, p, q, h1, h2: 0.0 }
        } else {
            // x'' + 2ζx' + x = F + r b + A cos ωt.
            let one = 1.0 - w * w;
            let d = one * one + 4.0 * z * z * w * w;
            let (p, q) = (a * one / d, a * 2.0 * z * w / d);
            let c0 = self.force + f64::from(region) * self.b;
            let (xp, vp) = (c0 + p * c + q * s, w * (q * c - p * s));
            let h1 = x - xp;
            let h2 = (v - vp + z * h1) / self.wd();
            Piece { region, t0, c0, slope: 0.0, p, q, h1, h2 }
        }
    }

    /// `(x, x')` of `pc` at time `t`.
    fn eval(&self, pc: &Piece, t: f64) -> (f64, f64) {
        let (z, w) = (self.zeta, self.omega);
        let s = t - pc.t0;
        let (c, sn) = ((w * t).cos(), (w * t).sin());
        let (xf, vf) = (pc.p * c + pc.q * sn, w * (pc.q * c - pc.p * sn));
        if pc.region == 0 {
            let e = (-2.0 * z * s).exp();
            (pc.c0 + pc.h1 * e + pc.slope * s + xf, -2.0 * z * pc.h1 * e + pc.slope + vf)
        } else {
            let wd = self.wd();
            let e = (-z * s).exp();
            let (cd, sd) = ((wd * s).cos(), (wd * s).sin());
            let x = pc.c0 + e * (pc.h1 * cd + pc.h2 * sd) + xf;
            let v = e * ((-z * pc.h1 + wd * pc.h2) * cd + (-z * pc.h2 - wd * pc.h1) * sd) + vf;
            (x, v)
        }
    }

    /// Signed distances to the piece's exit surfaces (positive inside), lower and upper.
    fn inside(&self, pc: &Piece, x: f64) -> f64 {
        match pc.region {
            1 => x - self.b,
            -1 => -self.b - x,
            _ => (self.b - x).min(x + self.b),
        }
    }

    /// The first time in `(t_a, t_b]` where the piece leaves its region, if any.
    fn exit(&self, pc: &Piece, t_a: f64, t_b: f64) -> Option<f64> {
        let g = |t: f64| self.inside(pc, self.eval(pc, t).0);
        let dv = |t: f64| self.eval(pc, t).1;
        let (ga, gb) = (g(t_a), g(t_b));
        if gb < 0.0 {
            return Some(bisect(|t| g(t) >= 0.0, t_a, t_b));
        }
        // Both ends inside: an extremum between them may still leave (a short excursion).
        let (va, vb) = (dv(t_a), dv(t_b));
        if ga >= 0.0 && va * vb < 0.0 {
            let te = bisect(|t| dv(t) * va > 0.0, t_a, t_b);
            if g(te) < 0.0 {
                return Some(bisect(|t| g(t) >= 0.0, t_a, te));
            }
        }
        None
    }

    /// `(x, x')` at each of `times` (ascending, ≥ 0) from `(x0, v0)` at `t = 0`, and the number
    /// of crossings on the way.
    pub fn states(&self, x0: f64, v0: f64, times: &[f64]) -> (Vec<[f64; 2]>, usize) {
        let period = 2.0 * std::f64::consts::PI / self.omega;
        // Samples fine enough that no two extrema of x share one interval (the fastest
        // component has period ≥ min(T, 2π/ω_d)).
        let dt = period.min(2.0 * std::f64::consts::PI / self.wd()) / 512.0;
        let mut pc = self.piece(self.region_of(x0), 0.0, x0, v0);
        let (mut t, mut out, mut crossings) = (0.0, Vec::with_capacity(times.len()), 0);
        let mut next = 0;
        let t_end = times.last().copied().unwrap_or(0.0);
        while next < times.len() {
            let t1 = (t + dt).min(t_end);
            match self.exit(&pc, t, t1) {
                Some(tc) => {
                    while next < times.len() && times[next] <= tc {
                        let (x, v) = self.eval(&pc, times[next]);
                        out.push([x, v]);
                        next += 1;
                    }
                    let (x, v) = self.eval(&pc, tc);
                    let to = if pc.region != 0 {
                        0
                    } else if x > 0.0 {
                        1
                    } else {
                        -1
                    };
                    // On the surface exactly: the closed form's rounding does not carry over.
                    let on = if x > 0.0 { self.b } else { -self.b };
                    pc = self.piece(to, tc, on, v);
                    crossings += 1;
                    t = tc;
                }
                None => {
                    while next < times.len() && times[next] <= t1 {
                        let (x, v) = self.eval(&pc, times[next]);
                        out.push([x, v]);
                        next += 1;
                    }
                    t = t1;
                }
            }
        }
        (out, crossings)
    }
}

/// The boundary between `inside(t) = true` at `lo` and `false` at `hi`, bisected until the
/// interval holds no float between its ends; returns the first `false` end.
fn bisect(inside: impl Fn(f64) -> bool, mut lo: f64, mut hi: f64) -> f64 {
    loop {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            return hi;
        }
        if inside(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
}

#[test]
fn exact_solution_satisfies_the_ode_and_is_continuous() {
    let sys = ExactDeadZone { zeta: 0.05, b: 1.0, force: 0.1, amplitude: 1.5, omega: 1.3 };
    let period = 2.0 * std::f64::consts::PI / sys.omega;
    let n = 10 * 400;
    let times: Vec<f64> = (1..=n).map(|k| f64::from(k) * 10.0 * period / f64::from(n)).collect();
    let (xs, crossings) = sys.states(0.0, 0.0, &times);
    assert!(crossings >= 20, "{crossings} crossings");
    // The ODE by a fourth-order central difference of x' (error h^4/30 |x^(5)| ~ 1e-9 with
    // h = T/400, rounding 1e-15/h ~ 1e-13) wherever the five points share a region.
    let h = times[1] - times[0];
    let mut worst: f64 = 0.0;
    for k in 2..n as usize - 2 {
        let x = xs[k][0];
        let r = sys.region_of(x);
        if (k - 2..=k + 2).any(|j| sys.region_of(xs[j][0]) != r) {
            continue;
        }
        let acc =
            (-xs[k + 2][1] + 8.0 * xs[k + 1][1] - 8.0 * xs[k - 1][1] + xs[k - 2][1]) / (12.0 * h);
        let g = if r == 0 { 0.0 } else { x - f64::from(r) * sys.b };
        let rhs = sys.force + sys.amplitude * (sys.omega * times[k]).cos()
            - 2.0 * sys.zeta * xs[k][1]
            - g;
        worst = worst.max((acc - rhs).abs());
    }
    assert!(worst < 1e-8, "ODE residual {worst:e}");
    // Precision: the same states from the states at t = 5T as the new start (the crossings, the
    // closed forms and the bisection all differ) agree to rounding.
    let half = (n / 2) as usize;
    let rest: Vec<f64> = times[half..].iter().map(|t| t - times[half - 1]).collect();
    // Shift time by a whole number of periods (5T) so the forcing's phase is the same.
    assert!((times[half - 1] - 5.0 * period).abs() < 1e-12);
    let (ys, _) = sys.states(xs[half - 1][0], xs[half - 1][1], &rest);
    let drift =
        ys.iter().zip(&xs[half..]).map(|(a, b)| (a[0] - b[0]).abs().max((a[1] - b[1]).abs()));
    let drift = drift.fold(0.0, f64::max);
    assert!(drift < 1e-12, "restart drift {drift:e}");
}
