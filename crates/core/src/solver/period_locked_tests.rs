//! Tests of the period-locked integrator.

use super::*;
use crate::solver::crossing::ROOT_TOL;
use crate::solver::{Dp5, Dp5Config, NoObserver};
use crate::systems::{DeadZoneOscillator, LinearOscillator};

const LINEAR: LinearOscillator = LinearOscillator { zeta: 0.05, force: 0.5, omega: 1.3 };
const DEADZONE: DeadZoneOscillator =
    DeadZoneOscillator { zeta: 0.05, b: 1.0, force: 0.1, amplitude: 1.5, omega: 1.3 };

fn rk4(steps_per_period: u32) -> Rk4<2> {
    Rk4::new(Rk4Config { steps_per_period, ..Rk4Config::default() })
}

/// Advances period by period to `periods * T` and returns the final state.
fn run<S: ForcedSystem<2>, V: Solver<2>>(
    solver: &mut V,
    sys: &S,
    x0: Vector<2>,
    periods: u32,
) -> Vector<2> {
    let t_period = sys.period();
    solver.reset(0.0, &x0);
    for k in 1..=periods {
        solver.advance(sys, f64::from(k) * t_period, &mut NoObserver).unwrap();
    }
    *solver.state()
}

fn sci(v: &[f64]) -> String {
    v.iter().map(|e| format!("{e:.3e}")).collect::<Vec<_>>().join(", ")
}

fn orders(errors: &[f64]) -> Vec<f64> {
    errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

use crate::solver::exact_dead_zone as exact;

/// The solver's own RK4 stages, but each evaluated in the region of its own state, with no stop
/// at a kink: what a solver blind to the switching surfaces does.
fn plain_rk4<S: ForcedSystem<2>>(sys: &S, x0: Vector<2>, steps: u32, t_end: f64) -> Vector<2> {
    use crate::solver::tableau::{scheme_combine, Stages, StepSpan, MAX_STAGES};
    let h = t_end / f64::from(steps);
    let (mut x, mut k1, mut next) = (x0, x0, x0);
    let mut w = Stages { tmp: x0, ks: [x0; MAX_STAGES] };
    for j in 0..steps {
        let (t0, t1) = (f64::from(j) * h, f64::from(j + 1) * h);
        sys.rhs(t0, &x, sys.region(&x), &mut k1);
        let step = StepSpan { t0, t1, x: &x, k1: &k1, region: sys.region(&x) };
        scheme_combine(Scheme::Rk4, step, &mut w, &mut next, |t, _, y, dy| {
            sys.rhs(t, y, sys.region(y), dy)
        });
        x = next;
    }
    x
}

#[test]
fn rk4_has_order_4_on_the_linear_oscillator() {
    let x0 = LINEAR.steady_state(0.0);
    let exact = LINEAR.steady_state(20.0 * LINEAR.period());
    let errors: Vec<f64> = [32, 64, 128, 256]
        .iter()
        .map(|&n| (run(&mut rk4(n), &LINEAR, x0, 20) - exact).amax())
        .collect();
    let p = orders(&errors);
    eprintln!("rk4 linear errors {} orders {p:.3?}", sci(&errors));
    assert!(p.iter().all(|&q| (q - 4.0).abs() < 0.3), "orders {p:?}");
}

fn scheme(scheme: Scheme, steps_per_period: u32) -> Rk4<2> {
    Rk4::new(Rk4Config { steps_per_period, scheme, ..Rk4Config::default() })
}

#[test]
fn higher_schemes_have_their_order_on_the_linear_oscillator() {
    let x0 = LINEAR.steady_state(0.0);
    let exact = LINEAR.steady_state(20.0 * LINEAR.period());
    for (sch, ns) in [(Scheme::Rk6, [12, 24, 48]), (Scheme::Rk8, [8, 16, 32])] {
        let errors: Vec<f64> = ns
            .iter()
            .map(|&n| (run(&mut scheme(sch, n), &LINEAR, x0, 20) - exact).amax())
            .collect();
        let p = orders(&errors);
        eprintln!("{sch:?} linear errors {} orders {p:.3?}", sci(&errors));
        let order = f64::from(sch.order());
        assert!(p.iter().all(|&q| (q - order).abs() < 0.4), "{sch:?} orders {p:?}");
    }
}

#[test]
fn higher_schemes_keep_their_order_across_dead_zone_kinks() {
    // The refined crossing (two sub-steps, the kink placed to ~1e-6 of a step) must not
    // cost the formula its order: a misplaced kink would show as order 2.
    let x0 = Vector::<2>::new(0.0, 0.0);
    let periods = 5;
    let x_ref =
        exact::ExactDeadZone::of(&DEADZONE).state_at(x0, f64::from(periods) * DEADZONE.period());
    for (sch, ns) in [(Scheme::Rk6, [24, 48, 96]), (Scheme::Rk8, [16, 32, 64])] {
        let mut crossings = Vec::new();
        let errors: Vec<f64> = ns
            .iter()
            .map(|&n| {
                let mut s = scheme(sch, n);
                let x = run(&mut s, &DEADZONE, x0, periods);
                crossings.push(s.stats().crossings);
                (x - x_ref).amax()
            })
            .collect();
        let p = orders(&errors);
        eprintln!(
            "{sch:?} dead zone errors {} orders {p:.3?} crossings {crossings:?}",
            sci(&errors)
        );
        assert!(crossings.iter().all(|&c| c >= 2 * u64::from(periods)), "{crossings:?}");
        // The formula's order against the exact solution (measured 5.94, 5.94 for RK6 and 7.68,
        // 8.01 for RK8; the reference's error, 1e-14, is below the finest RK8 error 5e-14 x 0.2):
        // a misplaced kink would show as order 2.
        let order = f64::from(sch.order());
        assert!(p.iter().all(|&q| q > order - 0.5), "{sch:?} orders {p:?}");
    }
}

#[test]
fn rk4_reproduces_the_linear_steady_state() {
    let x0 = LINEAR.steady_state(0.0);
    let mut s = rk4(256);
    let x = run(&mut s, &LINEAR, x0, 20);
    let err = (x - LINEAR.steady_state(20.0 * LINEAR.period())).amax();
    eprintln!("rk4 256/period linear error {err:.3e}, stats {:?}", s.stats());
    assert!(err <= 1e-8, "{err}");
    assert_eq!(s.stats().steps, 20 * 256);
    // 4 a step, and the end slope of the last step (the next step's `k1`).
    assert_eq!(s.stats().rhs_evals, 4 * 20 * 256 + 1);
}

#[test]
fn rk4_keeps_order_4_across_dead_zone_kinks() {
    let x0 = Vector::<2>::new(0.0, 0.0);
    let periods = 5;
    let x_ref =
        exact::ExactDeadZone::of(&DEADZONE).state_at(x0, f64::from(periods) * DEADZONE.period());
    let ns = [64, 128, 256, 512];
    let mut crossings = Vec::new();
    let errors: Vec<f64> = ns
        .iter()
        .map(|&n| {
            let mut s = rk4(n);
            let x = run(&mut s, &DEADZONE, x0, periods);
            crossings.push(s.stats().crossings);
            (x - x_ref).amax()
        })
        .collect();
    let t_end = f64::from(periods) * DEADZONE.period();
    let plain: Vec<f64> =
        ns.iter().map(|&n| (plain_rk4(&DEADZONE, x0, n * periods, t_end) - x_ref).amax()).collect();
    let (p, q) = (orders(&errors), orders(&plain));
    eprintln!(
        "rk4 dead zone errors {} orders {p:.3?} crossings {crossings:?}; \
         plain rk4 errors {} orders {q:.3?} (against the exact solution)",
        sci(&errors),
        sci(&plain),
    );
    assert!(crossings.iter().all(|&c| c >= 2 * u64::from(periods)), "{crossings:?}");
    assert!(p.iter().all(|&o| (o - 4.0).abs() < 0.3), "orders {p:?}");
    let q_mean = q.iter().sum::<f64>() / q.len() as f64;
    assert!(q_mean < 3.0, "plain RK4 orders {q:?}");
    assert!(plain[3] > 10.0 * errors[3], "{plain:?} vs {errors:?}");
}

#[test]
fn rk4_stops_exactly_and_the_grid_ignores_the_stops() {
    let sys = DEADZONE;
    let x0 = Vector::<2>::new(0.0, 0.0);
    let span = 10.0 * sys.period();
    // 36 irregular stops in (0, span), then the end.
    let mut seed = 12345u64;
    let mut stops: Vec<f64> = (0..36)
        .map(|_| {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * span
        })
        .collect();
    stops.sort_by(f64::total_cmp);
    stops.push(span);
    let mut many = rk4(256);
    many.reset(0.0, &x0);
    let mut covered = 0.0;
    let mut last = 0.0;
    let mut contiguous = true;
    let mut obs = |t0: f64, t1: f64, _x: &Vector<2>, _r: Region| {
        contiguous &= t0 == last && t1 >= t0;
        covered += t1 - t0;
        last = t1;
    };
    for &t in &stops {
        many.advance(&sys, t, &mut obs).unwrap();
        assert_eq!(many.time().to_bits(), t.to_bits());
    }
    let mut one = rk4(256);
    one.reset(0.0, &x0);
    one.advance(&sys, span, &mut NoObserver).unwrap();
    let diff = (many.state() - one.state()).amax();
    eprintln!("rk4 37 calls vs 1: diff {diff:.3e}; stats {:?} vs {:?}", many.stats(), one.stats());
    assert!(diff <= 1e-12, "{diff}");
    assert!(contiguous && (covered - span).abs() < 1e-9 * span, "{covered} vs {span}");
    assert!(one.stats().crossings > 0);
    assert_eq!(one.time().to_bits(), span.to_bits());
}

#[test]
fn rk4_crossing_steps_end_on_the_surface() {
    let sys = DEADZONE;
    let mut s = rk4(128);
    s.reset(0.0, &Vector::<2>::new(0.0, 0.0));
    let mut worst: f64 = 0.0;
    let mut n_on = 0;
    let mut prev = 0;
    let mut obs = |_t0: f64, _t1: f64, x: &Vector<2>, r: Region| {
        // A step of region r ending on |x| = b ends a crossing.
        let d = (x[0].abs() - sys.b).abs();
        if d < 1e-6 {
            worst = worst.max(d);
            n_on += 1;
        }
        assert!((r - prev).abs() <= 1, "region jump {prev} -> {r}");
        prev = r;
    };
    s.advance(&sys, 10.0 * sys.period(), &mut obs).unwrap();
    eprintln!(
        "rk4 crossings {} steps on the surface {n_on}, worst distance {worst:.3e}",
        s.stats().crossings
    );
    assert_eq!(n_on as u64, s.stats().crossings);
    // The crossing time is bracketed to ROOT_TOL · h (3.7e-12 here, |ẋ| ≤ ~1.5): the step
    // ends that close past the surface.
    let bound = 2.0 * ROOT_TOL * sys.period() / 128.0;
    assert!(worst < bound, "{worst} vs {bound}");
}

#[test]
fn rk4_reports_budget_and_bad_period() {
    let mut s = Rk4::new(Rk4Config { steps_per_period: 16, max_steps: 10, ..Rk4Config::default() });
    s.reset(0.0, &LINEAR.steady_state(0.0));
    let e = s.advance(&LINEAR, LINEAR.period(), &mut NoObserver).unwrap_err();
    assert!(matches!(e, SolveError::TooManySteps { max_steps: 10, .. }), "{e:?}");
    let mut s = Rk4::new(Rk4Config { steps_per_period: 0, ..Rk4Config::default() });
    s.reset(0.0, &LINEAR.steady_state(0.0));
    let e = s.advance(&LINEAR, 1.0, &mut NoObserver).unwrap_err();
    assert!(matches!(e, SolveError::StepSizeTooSmall { .. }), "{e:?}");
}

/// The 12-state face-gear model (dead zone, default parameters, ω_h = 1.22, the P2 target):
/// RK4 with kink handling against a tight DP5, and the cost of one grid step (printed when
/// `FACEGEAR_TIMING` is set).
#[test]
fn rk4_agrees_with_dp5_on_the_face_gear_model() {
    use crate::model::FaceGear;
    use crate::Params;
    let sys = FaceGear::new(&Params::default(), 1.22).unwrap();
    let x0 = sys.static_equilibrium();
    let periods = 20;
    let t_end = f64::from(periods) * sys.period();
    let mut reference = Dp5::new(Dp5Config { rtol: 1e-12, atol: 1e-14, ..Dp5Config::default() });
    reference.reset(0.0, &x0);
    reference.advance(&sys, t_end, &mut NoObserver).unwrap();
    let mut errs = Vec::new();
    for n in [256, 512] {
        let mut s = Rk4::new(Rk4Config { steps_per_period: n, ..Rk4Config::default() });
        s.reset(0.0, &x0);
        s.advance(&sys, t_end, &mut NoObserver).unwrap();
        errs.push((s.state() - reference.state()).amax());
        eprintln!("face gear rk4 {n}/period: stats {:?}", s.stats());
    }
    let scale = reference.state().amax();
    eprintln!(
        "face gear rk4 256, 512 vs dp5 1e-12 after {periods} periods: {} (state scale {scale:.3}); dp5 {:?}",
        sci(&errs),
        reference.stats()
    );
    assert!(errs[0] < 1e-5 * scale && errs[1] < errs[0] / 8.0, "{errs:?}");
    if std::env::var_os("FACEGEAR_TIMING").is_some() {
        let mut s = Rk4::new(Rk4Config::default());
        s.reset(0.0, &x0);
        let start = std::time::Instant::now();
        s.advance(&sys, 400.0 * sys.period(), &mut NoObserver).unwrap();
        let dt = start.elapsed().as_secs_f64();
        eprintln!(
            "face gear rk4 256/period: {:.1} ns per step ({} steps, {} crossings)",
            dt * 1e9 / s.stats().steps as f64,
            s.stats().steps,
            s.stats().crossings
        );
        // The right-hand side alone, for comparison.
        let (mut x, mut dx) = (x0, x0);
        let n = 400_000u32;
        let start = std::time::Instant::now();
        for i in 0..n {
            // Each call depends on the previous one, as RK4's stages do.
            sys.rhs(f64::from(i) * 1e-3 + 1e-30 * dx[11], &x, 1, &mut dx);
            x += dx * 1e-9;
        }
        let dt = start.elapsed().as_secs_f64();
        eprintln!("face gear rhs: {:.1} ns per call ({})", dt * 1e9 / f64::from(n), x[0]);
    }
}

use crate::systems::SlidingMode as Sliding;

#[test]
fn rk4_makes_progress_in_a_sliding_mode() {
    let mut s: Rk4<1> = Rk4::new(Rk4Config { steps_per_period: 64, ..Rk4Config::default() });
    s.reset(0.0, &Vector::<1>::new(0.5));
    s.advance(&Sliding, 3.0, &mut NoObserver).unwrap();
    let st = s.stats();
    eprintln!("rk4 sliding: x(3) = {:.3e}, {st:?}", s.state()[0]);
    assert_eq!(s.time(), 3.0);
    assert!(s.state()[0].abs() <= 2.0 / 64.0, "{}", s.state()[0]);
    assert!(st.steps < 10 * 3 * 64 && st.crossings > 0, "{st:?}");
}

#[test]
fn rk4_starts_on_the_surface() {
    // On λ = b (region 0 by convention) with the force pushing into contact.
    let sys = DEADZONE;
    let x0 = Vector::<2>::new(sys.b, 0.0);
    let t_end = 2.0 * sys.period();
    let mut s = rk4(512);
    s.reset(0.0, &x0);
    s.advance(&sys, t_end, &mut NoObserver).unwrap();
    let mut r = Dp5::new(Dp5Config { rtol: 1e-12, atol: 1e-14, ..Dp5Config::default() });
    r.reset(0.0, &x0);
    r.advance(&sys, t_end, &mut NoObserver).unwrap();
    let diff = (s.state() - r.state()).amax();
    eprintln!("rk4 from the surface: diff to dp5 {diff:.3e}, {:?} / {:?}", s.stats(), r.stats());
    assert!(diff < 1e-8 && s.stats().crossings > 0 && r.stats().crossings > 0, "{diff}");
}

/// The face gear without its forcing hook: every step evaluates the excitation.
struct NoTable<'a>(&'a crate::model::FaceGear);

impl ForcedSystem<12> for NoTable<'_> {
    fn period(&self) -> f64 {
        self.0.period()
    }
    fn region(&self, x: &Vector<12>) -> Region {
        self.0.region(x)
    }
    fn boundary(&self, x: &Vector<12>, from: Region, to: Region) -> f64 {
        self.0.boundary(x, from, to)
    }
    fn neighbour(&self, from: Region, to: Region) -> Region {
        self.0.neighbour(from, to)
    }
    fn rhs(&self, t: f64, x: &Vector<12>, region: Region, dx: &mut Vector<12>) {
        self.0.rhs(t, x, region, dx)
    }
    fn jacobian(
        &self,
        t: f64,
        x: &Vector<12>,
        region: Region,
        jac: &mut crate::system::Matrix<12>,
    ) {
        self.0.jacobian(t, x, region, jac)
    }
}

#[test]
fn tabulated_forcing_matches_evaluated_forcing_to_rounding() {
    let sys = crate::model::FaceGear::new(&crate::Params::default(), 2.05).unwrap();
    let x0 = sys.static_equilibrium();
    for (sch, n) in [(Scheme::Rk4, 256), (Scheme::Rk6, 24), (Scheme::Rk8, 12)] {
        let cfg = Rk4Config { steps_per_period: n, scheme: sch, ..Rk4Config::default() };
        let (mut a, mut b) = (Rk4::<12>::new(cfg), Rk4::<12>::new(cfg));
        let period = sys.period();
        a.reset(0.0, &x0);
        b.reset(0.0, &x0);
        // Off-grid stops in between (the executor's sample times) and 30 periods of a chaotic
        // orbit would amplify any difference beyond rounding; 4 periods keep it at rounding.
        for k in 1..=4u32 {
            for i in 1..=7 {
                let t = (f64::from(k - 1) + f64::from(i) / 7.0) * period;
                a.advance(&sys, t, &mut NoObserver).unwrap();
                b.advance(&NoTable(&sys), t, &mut NoObserver).unwrap();
            }
        }
        assert_eq!(a.table.len(), n as usize * sch.columns().len() + 1);
        assert!(b.table.is_empty());
        let diff = (a.state() - b.state()).amax();
        assert!(diff < 1e-11 * a.state().amax(), "{sch:?}: {diff:e}");
        assert_eq!(a.stats().steps, b.stats().steps, "{sch:?}");
        assert!(a.stats().crossings > 0, "{:?}", a.stats());
    }
}

#[test]
fn max_step_sets_the_steps_per_period_from_the_period() {
    let c = Rk4Config { max_step: Some(0.05), ..Rk4Config::default() };
    let t = |w: f64| 2.0 * std::f64::consts::PI / w;
    // ceil(T / 0.05).
    assert_eq!(c.steps_for(t(0.5)), 252); // 251.3
    assert_eq!(c.steps_for(t(1.0)), 126); // 125.7
    assert_eq!(c.steps_for(t(1.22)), 104); // 103.007
    assert_eq!(c.steps_for(t(2.0)), 63); // 62.8
    assert_eq!(c.steps_for(t(4.0)), 32); // 31.4
                                         // Without max_step: the fixed count; a degenerate period gives 0 (StepSizeTooSmall).
    assert_eq!(Rk4Config::default().steps_for(t(0.5)), 256);
    assert_eq!(c.steps_for(f64::INFINITY), 0);
    assert_eq!(c.steps_for(f64::NAN), 0);
}

#[test]
fn max_step_grid_matches_the_fixed_grid_it_resolves_to() {
    // A max_step run is exactly the fixed-count run with the count it resolves to, table and all.
    let sys = crate::model::FaceGear::new(&crate::Params::default(), 0.8).unwrap();
    let x0 = sys.static_equilibrium();
    let by_step = Rk4Config { max_step: Some(0.05), ..Rk4Config::default() };
    let n = by_step.steps_for(sys.period());
    assert_eq!(n, 158);
    let (mut a, mut b) = (
        Rk4::<12>::new(by_step),
        Rk4::<12>::new(Rk4Config { steps_per_period: n, ..Rk4Config::default() }),
    );
    a.reset(0.0, &x0);
    b.reset(0.0, &x0);
    for k in 1..=20 {
        a.advance(&sys, f64::from(k) * sys.period(), &mut NoObserver).unwrap();
        b.advance(&sys, f64::from(k) * sys.period(), &mut NoObserver).unwrap();
    }
    assert_eq!(a.state(), b.state());
    assert_eq!(a.stats().steps, b.stats().steps);
}

/// Dense stops: the grid trajectory is the one without stops (bit for bit), the stops are the
/// Hermite interpolant of the step that passes them, accurate to O(h⁴) against a tight DP5.
#[test]
fn dense_stops_interpolate_without_touching_the_grid_trajectory() {
    let sys = crate::model::FaceGear::new(&crate::Params::default(), 1.22).unwrap();
    let x0 = sys.static_equilibrium();
    let period = sys.period();
    let mut stop_errors = Vec::new();
    for n in [100u32, 200] {
        let cfg = Rk4Config { steps_per_period: n, dense_stops: true, ..Rk4Config::default() };
        let (mut dense, mut plain) =
            (Rk4::<12>::new(cfg), Rk4::<12>::new(Rk4Config { dense_stops: false, ..cfg }));
        let mut tight =
            Dp5::<12>::new(Dp5Config { rtol: 1e-12, atol: 1e-14, ..Dp5Config::default() });
        dense.reset(0.0, &x0);
        plain.reset(0.0, &x0);
        tight.reset(0.0, &x0);
        let mut worst: f64 = 0.0;
        let evals_before = |s: &Rk4<12>| s.stats().rhs_evals;
        for k in 1..=10u32 {
            // 64 samples per period: never on a 100- or 200-step grid except at kT.
            for i in 1..64 {
                let t = (f64::from(k - 1) + f64::from(i) / 64.0) * period;
                let e0 = evals_before(&dense);
                dense.advance(&sys, t, &mut NoObserver).unwrap();
                tight.advance(&sys, t, &mut NoObserver).unwrap();
                assert!((dense.time() - t).abs() < 1e-12 * t, "{} vs {t}", dense.time());
                worst = worst.max((dense.state() - tight.state()).amax());
                // A stop costs at most the steps it passes (RK4: 4 evaluations each, plus crossings).
                assert!(evals_before(&dense) - e0 <= 4 * 3 + 40, "stop at {t}");
            }
            let t = f64::from(k) * period;
            dense.advance(&sys, t, &mut NoObserver).unwrap();
            plain.advance(&sys, t, &mut NoObserver).unwrap();
            tight.advance(&sys, t, &mut NoObserver).unwrap();
            assert_eq!(
                dense.state(),
                plain.state(),
                "section {k}: the stops moved the grid trajectory"
            );
        }
        assert_eq!(dense.stats().steps, plain.stats().steps);
        stop_errors.push(worst);
    }
    let ratio = stop_errors[0] / stop_errors[1];
    eprintln!(
        "dense stops: worst error {:.3e} (100 steps) / {:.3e} (200 steps), ratio {ratio:.1}",
        stop_errors[0], stop_errors[1]
    );
    assert!(stop_errors[0] < 1e-5 && ratio > 10.0, "{stop_errors:?}");
}

/// Issue 12, item 3: at ω_h = 0.01 the default 256 steps per period give h ≈ 2.45, past the
/// stability limit of RK4 and RK6 on the face gear's fastest mode. The count is raised to the
/// scheme's bound; where the asked count is within it (the default sweep's 256 per period at
/// ω_h ≥ 0.5, bench.toml's rk8 `max_step = 0.4`), it is kept.
#[test]
fn steps_are_raised_to_the_stability_bound_of_the_fastest_mode() {
    use crate::model::FaceGear;
    use crate::Params;
    let low = FaceGear::new(&Params::default(), 0.01).unwrap();
    let rate = low.fastest_rate();
    eprintln!("face gear fastest rate {rate:.4}");
    assert!(rate.is_finite() && rate > 1.0, "{rate}");
    for sch in [Scheme::Rk4, Scheme::Rk6, Scheme::Rk8] {
        let cfg = PeriodLockedConfig { scheme: sch, ..PeriodLockedConfig::default() };
        let n = cfg.steps_for_system(&low);
        let h = low.period() / f64::from(n);
        assert!(h * rate <= STABILITY_SAFETY * sch.stability_limit() * (1.0 + 1e-12), "{sch:?}");
        if sch != Scheme::Rk8 {
            assert!(n > 256, "{sch:?}: {n}");
        }
        // The run stays on the period-1 no-impact orbit (gear and dp5: λ ∈ [3.24, 3.50]).
        let mut s = PeriodLocked::<12>::new(cfg);
        s.reset(0.0, &low.static_equilibrium());
        s.advance(&low, 2.0 * low.period(), &mut NoObserver).unwrap();
        assert_eq!(s.steps_per_period(), Some(n));
        let lam = s.state()[5];
        assert!((3.2..3.55).contains(&lam), "{sch:?}: λ = {lam}");
    }
    for omega in [0.5, 1.22, 2.5] {
        let sys = FaceGear::new(&Params::default(), omega).unwrap();
        let rk4 = PeriodLockedConfig::default();
        assert_eq!(rk4.steps_for_system(&sys), 256, "ω_h = {omega}");
        let rk8 = PeriodLockedConfig { scheme: Scheme::Rk8, max_step: Some(0.4), ..rk4 };
        assert_eq!(rk8.steps_for_system(&sys), rk8.steps_for(sys.period()), "ω_h = {omega}");
    }
}
