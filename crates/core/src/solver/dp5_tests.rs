use super::*;
use crate::solver::NoObserver;
use crate::systems::{DeadZoneOscillator, LinearOscillator};

const LINEAR: LinearOscillator = LinearOscillator { zeta: 0.05, force: 0.5, omega: 1.3 };
const DEADZONE: DeadZoneOscillator =
    DeadZoneOscillator { zeta: 0.05, b: 1.0, force: 0.1, amplitude: 1.5, omega: 1.3 };

fn dp5(rtol: f64) -> Dp5<2> {
    Dp5::new(Dp5Config { rtol, atol: rtol * 1e-2, ..Dp5Config::default() })
}

/// Advances in `samples` stops per period to `periods * T`, returns the final state.
fn run<S: ForcedSystem<2>>(
    s: &mut Dp5<2>,
    sys: &S,
    x0: Vector<2>,
    periods: u32,
    samples: u32,
) -> Vector<2> {
    let dt = sys.period() / f64::from(samples);
    s.reset(0.0, &x0);
    for k in 1..=periods * samples {
        let t = f64::from(k) * dt;
        s.advance(sys, t, &mut NoObserver).unwrap();
        assert_eq!(s.time().to_bits(), t.to_bits());
    }
    *s.state()
}

fn sci(v: &[f64]) -> String {
    v.iter().map(|e| format!("{e:.3e}")).collect::<Vec<_>>().join(", ")
}

#[test]
fn dp5_error_follows_the_tolerance_on_the_linear_oscillator() {
    let x0 = LINEAR.steady_state(0.0);
    let exact = LINEAR.steady_state(20.0 * LINEAR.period());
    let rtols = [1e-5, 1e-7, 1e-9, 1e-11];
    let mut steps = Vec::new();
    let errors: Vec<f64> = rtols
        .iter()
        .map(|&rtol| {
            let mut s = dp5(rtol);
            let e = (run(&mut s, &LINEAR, x0, 20, 1) - exact).amax();
            steps.push((s.stats().steps, s.stats().rhs_evals, s.stats().rejected));
            e
        })
        .collect();
    eprintln!(
        "dp5 linear rtol {rtols:?}: errors {} (steps, rhs, rejected) {steps:?}",
        sci(&errors)
    );
    for w in errors.windows(2) {
        // Two decades of tolerance buy at least one decade of error.
        assert!(w[1] < 0.1 * w[0], "{errors:?}");
    }
    assert!(errors[3] <= 1e-8, "{errors:?}");
}

#[test]
fn dp5_reproduces_the_linear_steady_state_at_default_tolerances() {
    let x0 = LINEAR.steady_state(0.0);
    let mut s = Dp5::new(Dp5Config::default());
    let x = run(&mut s, &LINEAR, x0, 20, 64);
    let err = (x - LINEAR.steady_state(20.0 * LINEAR.period())).amax();
    eprintln!("dp5 default linear error {err:.3e} with 64 stops/period, stats {:?}", s.stats());
    assert!(err <= 1e-8, "{err}");
}

#[test]
fn dp5_fixed_step_has_order_5() {
    let x0 = LINEAR.steady_state(0.0);
    let exact = LINEAR.steady_state(20.0 * LINEAR.period());
    let ns = [8.0, 16.0, 32.0, 64.0];
    let errors: Vec<f64> = ns
        .iter()
        .map(|&n| {
            let cfg = Dp5Config { fixed_step: Some(LINEAR.period() / n), ..Dp5Config::default() };
            (run(&mut Dp5::new(cfg), &LINEAR, x0, 20, 1) - exact).amax()
        })
        .collect();
    let p: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("dp5 fixed step T/{ns:?}: errors {} orders {p:.3?}", sci(&errors));
    assert!(p.iter().all(|&q| (q - 5.0).abs() < 0.3), "orders {p:?}");
}

#[test]
fn dp5_dense_output_has_local_order_5() {
    // Dense output at θ = 0.3 against a real step to the same time: error ~ h^5.
    let sys = LINEAR;
    let x0 = sys.steady_state(0.0);
    let errs: Vec<f64> = [0.4, 0.2, 0.1]
        .iter()
        .map(|&h| {
            let mut s = Dp5::new(Dp5Config::default());
            s.reset(0.0, &x0);
            s.region = 0;
            s.eval_k1(&sys);
            s.stages(&sys, h, h, true);
            let mut d = Vector::<2>::zeros();
            s.dense(h, 0.3, &mut d);
            s.stages(&sys, 0.3 * h, 0.3 * h, false);
            (d - s.y_new).amax()
        })
        .collect();
    let p: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("dp5 dense output errors {} local orders {p:.3?}", sci(&errs));
    assert!(p.iter().all(|&q| q > 4.5), "{p:?}");
}

#[test]
fn dp5_error_follows_the_tolerance_across_dead_zone_kinks() {
    let x0 = Vector::<2>::new(0.0, 0.0);
    let x_ref = exact::ExactDeadZone::of(&DEADZONE).state_at(x0, 10.0 * DEADZONE.period());
    let rtols = [1e-5, 1e-7, 1e-9, 1e-11];
    let mut stats = Vec::new();
    let errors: Vec<f64> = rtols
        .iter()
        .map(|&rtol| {
            let mut s = dp5(rtol);
            // One stop per period, so the tolerance, not the stops, sets the steps.
            let e = (run(&mut s, &DEADZONE, x0, 10, 1) - x_ref).amax();
            stats.push((s.stats().steps, s.stats().rhs_evals, s.stats().crossings));
            e
        })
        .collect();
    eprintln!(
        "dp5 dead zone rtol {rtols:?}: errors against the exact solution {} (steps, rhs, \
         crossings) {stats:?}",
        sci(&errors)
    );
    // A fifth-order error per unit tolerance: 100x less rtol gives 100^(5/6) ~ 46x less error
    // for an error-per-step controller; 10x is the bound a misplaced kink (a local error of
    // order h^2 at each crossing, not scaled by rtol) cannot meet.
    for w in errors.windows(2) {
        assert!(w[1] < 0.1 * w[0], "{errors:?}");
    }
    // The global error of an error-per-step controller over 10 damped periods is about the
    // tolerance times |x| (measured: error/rtol = 1.7, 0.49, 0.002, 0.15); 10x rtol is the
    // bound. The reference's own error is rounding, 1e-14.
    for (e, rtol) in errors.iter().zip(rtols) {
        assert!(*e < 10.0 * rtol, "rtol {rtol:e}: error {e:e}");
    }
    assert!(stats.iter().all(|s| s.2 >= 20), "{stats:?}");
}

use crate::solver::exact_dead_zone as exact;

#[test]
fn dp5_crossing_steps_end_on_the_surface() {
    let sys = DEADZONE;
    let mut s = Dp5::new(Dp5Config::default());
    s.reset(0.0, &Vector::<2>::new(0.0, 0.0));
    let mut near = 0;
    let mut worst: f64 = 0.0;
    let mut prev = 0;
    let mut obs = |_t0: f64, _t1: f64, x: &Vector<2>, r: Region| {
        let d = (x[0].abs() - sys.b).abs();
        if d < 1e-6 {
            near += 1;
            worst = worst.max(d);
        }
        assert!((r - prev).abs() <= 1, "region jump {prev} -> {r}");
        prev = r;
    };
    s.advance(&sys, 10.0 * sys.period(), &mut obs).unwrap();
    eprintln!(
        "dp5 crossings {}, steps ending on the surface {near}, worst {worst:.3e}",
        s.stats().crossings
    );
    assert_eq!(near as u64, s.stats().crossings);
    assert!(worst < 1e-9, "{worst}");
}

#[test]
fn dp5_stops_exactly_and_keeps_its_step_size() {
    let sys = DEADZONE;
    let mut s = Dp5::new(Dp5Config::default());
    s.reset(0.0, &Vector::<2>::new(0.0, 0.0));
    let mut last = 0.0;
    let mut contiguous = true;
    let mut obs = |t0: f64, t1: f64, _x: &Vector<2>, _r: Region| {
        contiguous &= t0 == last && t1 > t0;
        last = t1;
    };
    for t in [1e-3, 0.123456789, 0.5, 3.0, 3.0000001, 17.25] {
        s.advance(&sys, t, &mut obs).unwrap();
        assert_eq!(s.time().to_bits(), t.to_bits());
    }
    assert!(contiguous && s.stats().crossings > 0, "{:?}", s.stats());
    // A tiny stop does not shrink the step wanted next.
    let h = s.step_size();
    s.advance(&sys, 17.25 + 1e-9, &mut NoObserver).unwrap();
    assert!(s.step_size() >= h, "{} < {h}", s.step_size());
}

#[test]
fn dp5_reports_budget_and_step_size_failures() {
    let mut s = Dp5::new(Dp5Config { max_steps: 5, ..Dp5Config::default() });
    s.reset(0.0, &LINEAR.steady_state(0.0));
    let e = s.advance(&LINEAR, 100.0, &mut NoObserver).unwrap_err();
    assert!(matches!(e, SolveError::TooManySteps { max_steps: 5, .. }), "{e:?}");
    let mut s = Dp5::new(Dp5Config { fixed_step: Some(0.0), ..Dp5Config::default() });
    s.reset(0.0, &LINEAR.steady_state(0.0));
    let e = s.advance(&LINEAR, 1.0, &mut NoObserver).unwrap_err();
    assert!(matches!(e, SolveError::StepSizeTooSmall { .. }), "{e:?}");
}

use crate::systems::SlidingMode as Sliding;

#[test]
fn dp5_never_jumps_across_a_sliding_surface() {
    // DP5 cannot follow a sliding mode without straddling steps; it must stop with an error
    // rather than step across by more than the tolerance.
    let mut s: Dp5<1> = Dp5::new(Dp5Config { max_steps: 20_000, ..Dp5Config::default() });
    s.reset(0.0, &Vector::<1>::new(0.5));
    let e = s.advance(&Sliding, 3.0, &mut NoObserver).unwrap_err();
    let st = s.stats();
    eprintln!("dp5 sliding: {e}, x = {:.3e}, {st:?}", s.state()[0]);
    assert!(matches!(e, SolveError::TooManySteps { .. }), "{e:?}");
    assert!(s.time() >= 0.5 - 1e-12 && s.state()[0].abs() <= 1e-9, "{}", s.state()[0]);
}
