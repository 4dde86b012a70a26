//! issue 15 must-show: the period-doubling cascade of the forced twin-well Duffing oscillator
//! `x'' + 0.3 x' − x + x³ = γ cos(1.2 t)`, located by the bifurcation locator in a warm-started
//! sweep along γ and checked against an independent Floquet computation.
//!
//! Known answer: the twin-well Duffing oscillator's orbit in one well doubles its period as the
//! forcing grows — period 1 → 2 → 4 → … → chaos (Holmes 1979, "A nonlinear oscillator with a
//! strange attractor", Phil. Trans. R. Soc. A 292; Guckenheimer & Holmes 1983, "Nonlinear
//! Oscillations, Dynamical Systems, and Bifurcations of Vector Fields", §2.2; Thompson &
//! Stewart, "Nonlinear Dynamics and Chaos", ch. 12); at δ = 0.3, ω = 1.2 between γ = 0.20
//! (period 1) and 0.30 (chaos), period 2 at 0.28 and period 4 at 0.29 (the crate's
//! `duffing_period_doubling_to_chaos` test). The intervals between successive doublings shrink
//! geometrically, by Feigenbaum's δ ≈ 4.669 in the limit; the test's sanity bound on the first
//! ratio is 3–7 (measured: 4.80; doublings at 0.2655818, 0.2866932, 0.2910899).
//!
//! The sweep's jobs and the trials are ordinary responses ([`run_response`]) from the state the
//! chain hands on, the trial's side carries the flip multiplier of the period-n orbit nearest
//! its final state ([`orbit_multiplier`]), as the executor's trial jobs do
//! (crates/executor/src/bifurcations.rs).

use super::*;
use crate::continuation::Shooter;
use crate::response::{run_response, ResponseConfig};
use crate::solver::Rk4;
use crate::system::Vector;
use crate::systems::Duffing;

const DELTA: f64 = 0.3;
const OMEGA: f64 = 1.2;

fn duffing(gamma: f64) -> Duffing {
    Duffing { delta: DELTA, alpha: -1.0, beta: 1.0, gamma, omega: OMEGA }
}

fn shooter() -> Shooter<Rk4<2>, Rk4<4>> {
    Shooter::new(Rk4::<2>::with_steps(256), Rk4::<4>::with_steps(256))
}

/// One job of the sweep (or one trial): the response at γ from `x0`, its side and final state.
/// With `flip = Some(n)` the side carries the flip multiplier of the period-n orbit nearest the
/// final state.
fn job(gamma: f64, x0: &Vector<2>, flip: Option<u32>) -> (Side, Vector<2>) {
    let sys = duffing(gamma);
    let cfg = ResponseConfig {
        transient_periods: 300,
        record_periods: 64,
        max_transient_periods: Some(3000),
        probe: 0,
        probe_rate: 1,
        lyapunov: false,
        ..Default::default()
    };
    let mut p = Rk4::<2>::with_steps(256);
    let mut t = Rk4::<4>::with_steps(256);
    let r = run_response(&sys, &mut p, &mut t, x0, &cfg);
    let mu = r.floquet.as_ref().and_then(|f| f.critical());
    let mut side = Side::new(&r.class.as_str(), r.period, r.contact.as_str(), mu);
    if let Some(n) = flip {
        side.flip =
            orbit_multiplier(&sys, &mut shooter(), &r.final_state, n, Crossing::Flip).map(|m| m.0);
    }
    (side, r.final_state)
}

/// The independent Floquet computation, written out here (not the crate's solvers or
/// shooting): classical RK4 at 2000 steps a period on the Duffing equation and its variational
/// equation together, Newton on `Pⁿ(x) − x` for the period-n orbit from `guess`, and
/// `det(Φ + I)` of its monodromy matrix, which vanishes where a multiplier is −1. Returns the
/// determinant and the orbit's point.
fn flip_determinant(gamma: f64, n: u32, guess: [f64; 2]) -> (f64, [f64; 2]) {
    let period = 2.0 * std::f64::consts::PI / OMEGA;
    let steps = 2000 * n as usize;
    let h = n as f64 * period / steps as f64;
    // y = [x, v, x1, v1, x2, v2]: the state and the two columns of the fundamental matrix.
    let f = |t: f64, y: [f64; 6]| -> [f64; 6] {
        let k = -1.0 + 3.0 * y[0] * y[0];
        [
            y[1],
            gamma * (OMEGA * t).cos() - DELTA * y[1] + y[0] - y[0] * y[0] * y[0],
            y[3],
            -k * y[2] - DELTA * y[3],
            y[5],
            -k * y[4] - DELTA * y[5],
        ]
    };
    let flow = |x: [f64; 2]| -> [f64; 6] {
        let mut y = [x[0], x[1], 1.0, 0.0, 0.0, 1.0];
        let add = |a: [f64; 6], b: [f64; 6], c: f64| -> [f64; 6] {
            std::array::from_fn(|j| a[j] + c * b[j])
        };
        for i in 0..steps {
            let t = i as f64 * h;
            let k1 = f(t, y);
            let k2 = f(t + 0.5 * h, add(y, k1, 0.5 * h));
            let k3 = f(t + 0.5 * h, add(y, k2, 0.5 * h));
            let k4 = f(t + h, add(y, k3, h));
            for j in 0..6 {
                y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        y
    };
    let mut x = guess;
    for _ in 0..30 {
        let y = flow(x);
        // Φ = [[x1, x2], [v1, v2]]; Newton: (Φ − I) dx = −(Pⁿ(x) − x).
        let (a, b, c, d) = (y[2] - 1.0, y[4], y[3], y[5] - 1.0);
        let (r0, r1) = (y[0] - x[0], y[1] - x[1]);
        let det = a * d - b * c;
        let dx = [(-r0 * d + r1 * b) / det, (-r1 * a + r0 * c) / det];
        x = [x[0] + dx[0], x[1] + dx[1]];
        if dx[0].hypot(dx[1]) < 1e-13 {
            break;
        }
    }
    let y = flow(x);
    assert!((y[0] - x[0]).hypot(y[1] - x[1]) < 1e-9, "no period-{n} orbit at γ = {gamma}");
    ((y[2] + 1.0) * (y[5] + 1.0) - y[4] * y[3], x)
}

/// The doubling of the period-n orbit in `[lo, hi]` by the independent computation: bisection
/// on `det(Φ + I)` to 1e-12 from the orbit point `guess` (near the orbit at `lo`).
fn independent_doubling(lo: f64, hi: f64, n: u32, guess: [f64; 2]) -> f64 {
    let (fa, x) = flip_determinant(lo, n, guess);
    let (fb, _) = flip_determinant(hi, n, x);
    assert!(fa * fb < 0.0, "det(Φ + I) keeps its sign on [{lo}, {hi}]: {fa} {fb}");
    let (mut a, mut b) = (lo, hi);
    while b - a > 1e-12 {
        let m = 0.5 * (a + b);
        if flip_determinant(m, n, x).0 * fa > 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

#[test]
fn twin_well_duffing_period_doubling_cascade_is_located_and_typed() {
    // The sweep: γ = 0.25 … 0.295 in steps of 0.001, each job from its lower neighbour's final
    // state (the first from (1, 0), in the right-hand well).
    let grid: Vec<f64> = (0..=45).map(|i| 0.25 + 0.001 * i as f64).collect();
    let mut x = Vector::<2>::new(1.0, 0.0);
    let mut jobs = Vec::new();
    for &g in &grid {
        let start = x;
        let (side, end) = job(g, &x, None);
        x = end;
        jobs.push((g, side, start, end));
    }
    // Every change between neighbours, located as the executor does: the flip multipliers of
    // both grid ends (the from-job's start, the to-job's end), then trials from the state the
    // chain handed from the from-job to the to-job (the from-job's final state).
    let mut located = Vec::new();
    for w in jobs.windows(2) {
        let ((g0, from, start0, end0), (g1, to, _, end1)) = (&w[0], &w[1]);
        if !change(from, to) {
            continue;
        }
        let kind = classify(from, to).expect("a change");
        let (mut from, mut to) = (from.clone(), to.clone());
        let test = TestFunction::for_change(kind, &from, &to);
        let n = match test {
            TestFunction::Flip { n } => n,
            _ => {
                located.push((kind, *g0, *g1, from.period(), to.period(), None));
                continue;
            }
        };
        from.flip =
            orbit_multiplier(&duffing(*g0), &mut shooter(), start0, n, Crossing::Flip).map(|m| m.0);
        to.flip =
            orbit_multiplier(&duffing(*g1), &mut shooter(), end1, n, Crossing::Flip).map(|m| m.0);
        let mut loc = Locator::new(*g0, from, *g1, to, 1e-7).expect("a change");
        loc.max_trials = 12;
        while let Some(g) = loc.next() {
            let (side, _) = job(g, end0, Some(n));
            loc.feed(g, side);
        }
        eprintln!(
            "{:?} P{} -> P{} at γ = {:.10} (bracket {:.1e}, {} trials, μ {:?})",
            loc.final_kind(),
            loc.from.period(),
            loc.to.period(),
            loc.point(),
            loc.width(),
            loc.trials,
            loc.mu()
        );
        let orbit = [end0[0], end0[1]];
        let at = (*g0, *g1);
        located.push((
            loc.final_kind(),
            loc.point(),
            loc.width(),
            n,
            2 * n,
            Some((loc, orbit, at)),
        ));
    }
    // The cascade: the first three changes along γ are the doublings 1 → 2, 2 → 4, 4 → 8.
    let pd: Vec<_> = located.iter().filter(|l| l.0 == Kind::PeriodDoubling).collect();
    assert!(pd.len() >= 3, "{located:?}");
    let mut points = Vec::new();
    for (k, (_, p, width, n, m, loc)) in pd.iter().take(3).enumerate() {
        let (loc, orbit, (lo, hi)) = loc.as_ref().expect("located");
        assert_eq!((*n, *m), (1 << k, 2 << k), "doubling {k}: period {n} -> {m}");
        assert_eq!((loc.from.period(), loc.to.period()), (*n, *m));
        assert!(*width <= 1e-6, "doubling {k} located to {width:e}");
        assert!(loc.trials <= 12, "{} trials", loc.trials);
        let (re, im) = loc.mu().expect("a multiplier at the point");
        assert!((re + 1.0).abs() < 1e-4 && im == 0.0, "μ = {re} {im}");
        // The independent Floquet computation in the same grid bracket.
        let truth = independent_doubling(*lo, *hi, *n, *orbit);
        eprintln!("doubling {k}: located {p:.10}, independent {truth:.10}");
        assert!((p - truth).abs() <= 1e-6, "doubling {k}: located {p} vs {truth}");
        points.push(*p);
    }
    // Within the cited range, and shrinking as a cascade does: the ratio of the intervals
    // between successive doublings is of Feigenbaum's size.
    let (p1, p2, p3) = (points[0], points[1], points[2]);
    assert!(0.25 < p1 && p1 < p2 && p2 < p3 && p3 < 0.30, "{points:?}");
    let ratio = (p2 - p1) / (p3 - p2);
    eprintln!("(p2 - p1) / (p3 - p2) = {ratio:.3}");
    assert!((3.0..7.0).contains(&ratio), "interval ratio {ratio}");
}
