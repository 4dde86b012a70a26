//! The face-gear model through the three solvers: the linear limit against its analytic steady
//! state, and the period-1 / period-2 Poincaré points of the default parameters against a
//! tight-tolerance run.

use facegear_core::model::{FaceGear, State};
use facegear_core::solver::{Bdf, BdfConfig, Dp5, Dp5Config, NoObserver, Rk4, Rk4Config, Solver};
use facegear_core::{ForcedSystem, Matrix, Params, Vector};
use nalgebra::{DMatrix, DVector};

/// The linear limit: b = 0 (g(λ) = λ), ε = 0 (constant mesh stiffness), harmonic error only.
fn linear_params() -> Params {
    Params { b: 0.0, eps: [0.0; 5], ..Params::default() }
}

/// The periodic steady state of the linear model at time `t`: x = x̄ + Σ_i a_i cos(iωt) + b_i sin(iωt),
/// from A x̄ + F̄ = 0 and, per harmonic, [[A, −iω I], [iω I, A]] [a; b] = −[c; s].
fn linear_steady_state(p: &Params, omega: f64, t: f64) -> State {
    let m = FaceGear::new(p, omega).unwrap();
    let mut a = Matrix::<12>::zeros();
    m.jacobian(0.0, &State::zeros(), 0, &mut a);
    let mut f0 = State::zeros();
    m.rhs(0.0, &State::zeros(), 0, &mut f0);
    // Forcing pieces: F(t) = f1m + Σ_i ω² i² ē_i cos(iωt + θ_i) in the λ'' row.
    let mut x = -a
        .lu()
        .solve(&{
            let mut v = State::zeros();
            v[11] = p.f1m;
            v
        })
        .unwrap();
    for (i, (e, th)) in p.e_bar.iter().zip(&p.theta_e).enumerate() {
        let n = (i + 1) as f64;
        let w = n * omega;
        let amp = omega * omega * n * n * e;
        // amp cos(wt + th) = (amp cos th) cos wt − (amp sin th) sin wt.
        let (c, s) = (amp * th.cos(), -amp * th.sin());
        let mut big = DMatrix::<f64>::zeros(24, 24);
        let mut rhs = DVector::<f64>::zeros(24);
        for r in 0..12 {
            for q in 0..12 {
                big[(r, q)] = a[(r, q)];
                big[(12 + r, 12 + q)] = a[(r, q)];
            }
            big[(r, 12 + r)] = -w;
            big[(12 + r, r)] = w;
        }
        rhs[11] = -c;
        rhs[23] = -s;
        let sol = big.lu().solve(&rhs).unwrap();
        let (cw, sw) = ((w * t).cos(), (w * t).sin());
        for r in 0..12 {
            x[r] += sol[r] * cw + sol[12 + r] * sw;
        }
    }
    let _ = f0;
    x
}

fn run_to<S: Solver<12>>(
    solver: &mut S,
    sys: &FaceGear,
    x0: &State,
    periods: &[u32],
) -> Vec<State> {
    solver.reset(0.0, x0);
    periods
        .iter()
        .map(|&k| {
            solver.advance(sys, k as f64 * sys.period(), &mut NoObserver).unwrap();
            *solver.state()
        })
        .collect()
}

#[test]
fn linear_limit_matches_its_analytic_steady_state() {
    let p = linear_params();
    for omega in [0.8, 1.22, 2.05] {
        let sys = FaceGear::new(&p, omega).unwrap();
        let x0 = linear_steady_state(&p, omega, 0.0);
        // The steady state satisfies the ODE (a check of the closed form itself). RK4 runs at
        // 1024 steps/period here: at its default 256 its error is ~(2π/256)⁴-limited, ~1.6e-7.
        let t = 0.4;
        let h = 1e-5;
        let deriv = (linear_steady_state(&p, omega, t + h) - linear_steady_state(&p, omega, t - h))
            / (2.0 * h);
        let mut f = State::zeros();
        sys.rhs(t, &linear_steady_state(&p, omega, t), 0, &mut f);
        assert!((deriv - f).amax() < 1e-7, "closed form: {}", (deriv - f).amax());
        let periods: Vec<u32> = (1..=20).collect();
        let exact: Vec<State> = periods
            .iter()
            .map(|&k| linear_steady_state(&p, omega, k as f64 * sys.period()))
            .collect();
        let scale = exact.iter().map(|x| x.amax()).fold(0.0, f64::max);
        let runs: [(&str, Vec<State>); 3] = [
            (
                "gear",
                run_to(
                    &mut Bdf::<12>::new(BdfConfig {
                        rtol: 1e-11,
                        atol: 1e-13,
                        ..BdfConfig::default()
                    }),
                    &sys,
                    &x0,
                    &periods,
                ),
            ),
            ("dp5", run_to(&mut Dp5::<12>::new(Dp5Config::default()), &sys, &x0, &periods)),
            (
                "rk4",
                run_to(
                    &mut Rk4::<12>::new(Rk4Config {
                        steps_per_period: 1024,
                        ..Rk4Config::default()
                    }),
                    &sys,
                    &x0,
                    &periods,
                ),
            ),
        ];
        for (name, got) in &runs {
            let err = got.iter().zip(&exact).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max);
            eprintln!("linear limit ω_h = {omega}: {name} max error {err:.2e} (scale {scale:.3})");
            assert!(err <= 1e-8, "{name} at ω_h = {omega}: error {err:e}");
        }
    }
}

/// Largest distance from each of `a` to the nearest of `b` (max norm over the 12 states).
fn set_distance(a: &[State], b: &[State]) -> f64 {
    a.iter().map(|x| b.iter().map(|y| (x - y).amax()).fold(f64::MAX, f64::min)).fold(0.0, f64::max)
}

#[test]
fn the_three_solvers_agree_on_the_period_1_and_period_2_points() {
    let p = Params::default();
    for omega in [1.03, 1.22] {
        let sys = FaceGear::new(&p, omega).unwrap();
        let x0 = sys.static_equilibrium();
        let sections: Vec<u32> = (1000..1004).collect();
        let tight = run_to(
            &mut Dp5::<12>::new(Dp5Config { rtol: 1e-13, atol: 1e-15, ..Dp5Config::default() }),
            &sys,
            &x0,
            &sections,
        );
        // The attractor's extent: the range of λ over a densely sampled period-2 window.
        let mut probe = Dp5::<12>::new(Dp5Config::default());
        probe.reset(0.0, &tight[0]);
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for j in 1..=256 {
            probe.advance(&sys, 2.0 * sys.period() * j as f64 / 256.0, &mut NoObserver).unwrap();
            lo = lo.min(probe.state()[5]);
            hi = hi.max(probe.state()[5]);
        }
        let extent = hi - lo;
        assert!(extent > 1.0, "extent {extent}");
        let runs: [(&str, Vec<State>); 3] = [
            ("gear", run_to(&mut Bdf::<12>::new(BdfConfig::default()), &sys, &x0, &sections)),
            ("dp5", run_to(&mut Dp5::<12>::new(Dp5Config::default()), &sys, &x0, &sections)),
            ("rk4", run_to(&mut Rk4::<12>::new(Rk4Config::default()), &sys, &x0, &sections)),
        ];
        for (name, got) in &runs {
            let d = set_distance(got, &tight).max(set_distance(&tight, got)) / extent;
            eprintln!("ω_h = {omega}: {name} vs tight DP5: {d:.2e} of the extent {extent:.3}");
            assert!(d <= 1e-6, "{name} at ω_h = {omega}: {d:e} of the extent");
        }
    }
}

#[test]
fn the_dead_zone_costs_the_solvers_no_order() {
    // RK4 across the kinks: halving the step cuts the section error ~16× (order 4).
    let p = Params::default();
    let sys = FaceGear::new(&p, 1.22).unwrap();
    let x0 = sys.static_equilibrium();
    let sections = [40u32];
    let tight = run_to(
        &mut Dp5::<12>::new(Dp5Config { rtol: 1e-13, atol: 1e-15, ..Dp5Config::default() }),
        &sys,
        &x0,
        &sections,
    );
    let err = |n: u32| {
        let got = run_to(
            &mut Rk4::<12>::new(Rk4Config { steps_per_period: n, ..Rk4Config::default() }),
            &sys,
            &x0,
            &sections,
        );
        (got[0] - tight[0]).amax()
    };
    let (e1, e2, e3) = (err(64), err(128), err(256));
    let (o1, o2) = ((e1 / e2).log2(), (e2 / e3).log2());
    eprintln!("RK4 on the face gear: errors {e1:.2e} {e2:.2e} {e3:.2e}, orders {o1:.2} {o2:.2}");
    assert!(o1 > 3.5 && o2 > 3.5, "orders {o1} {o2}");
    let _ = Vector::<12>::zeros();
}

/// `lam_mean`, `lam_std`, `lam_pp` and `dlf` of the linear limit against its analytic steady
/// state: λ(τ) and the mesh force G = 2 ζ_m λ' + λ (κ = 1, g(λ) = λ) of `linear_steady_state`
/// at the window's sample phases; the static force is G_s = f1m / c_rot = λ̄.
#[test]
fn load_outputs_match_the_linear_steady_state() {
    use facegear_core::response::{run_response, ResponseConfig};
    let mut p = linear_params();
    p.e_bar = vec![0.5];
    p.theta_e = vec![0.3];
    let omega = 1.1;
    let sys = FaceGear::new(&p, omega).unwrap();
    let cfg = ResponseConfig {
        transient_periods: 20,
        record_periods: 16,
        samples_per_period: 128,
        lyapunov: false,
        clearance: sys.clearance(),
        ..ResponseConfig::default()
    };
    let x0 = linear_steady_state(&p, omega, 0.0);
    let rk = Rk4Config { steps_per_period: 512, ..Rk4Config::default() };
    let r = run_response(&sys, &mut Rk4::<12>::new(rk), &mut Rk4::<24>::new(rk), &x0, &cfg);
    let period = 2.0 * std::f64::consts::PI / omega;
    let n = (cfg.record_periods * cfg.samples_per_period) as usize;
    let (mut lo, mut hi, mut g_max, mut sum, mut sq) = (f64::MAX, f64::MIN, f64::MIN, 0.0, 0.0);
    let lam: Vec<f64> = (0..n)
        .map(|j| {
            let t = f64::from(cfg.transient_periods) * period
                + j as f64 * period / f64::from(cfg.samples_per_period);
            let x = linear_steady_state(&p, omega, t);
            g_max = g_max.max(2.0 * p.zeta_m * x[11] + x[5]);
            x[5]
        })
        .collect();
    for &l in &lam {
        lo = lo.min(l);
        hi = hi.max(l);
        sum += l;
    }
    let mean = sum / n as f64;
    for &l in &lam {
        sq += (l - mean) * (l - mean);
    }
    let g_static = sys.static_mesh_force().unwrap();
    assert!((mean - g_static).abs() < 1e-6 * g_static, "λ̄ = G_s for b = 0: {mean} vs {g_static}");
    let load = r.load;
    let close = |got: Option<f64>, want: f64, what: &str| {
        let got = got.unwrap_or_else(|| panic!("{what} missing"));
        assert!((got - want).abs() < 1e-6 * want.abs().max(1.0), "{what}: {got} vs {want}");
    };
    close(load.lam_mean, mean, "lam_mean");
    close(load.lam_std, (sq / n as f64).sqrt(), "lam_std");
    close(load.lam_pp, hi - lo, "lam_pp");
    close(load.dlf, g_max / g_static, "dlf");
    // The analytic amplitude itself: one harmonic, λ − λ̄ = Re(X e^{iωτ}), so |X| from the
    // steady state at τ = 0 and a quarter period later; std = |X|/√2 exactly (uniform samples
    // of a sinusoid), pp = 2|X| and dlf = 1 + |X| |1 + 2iζ_m ω| / G_s up to the sampling of
    // the peaks (1 − cos(π/128) ≈ 3e-4).
    let re = linear_steady_state(&p, omega, 0.0)[5] - g_static;
    let im = linear_steady_state(&p, omega, period / 4.0)[5] - g_static;
    let amp = re.hypot(im);
    assert!(amp > 0.1, "the excitation must move λ: {amp}");
    close(load.lam_std, amp / 2f64.sqrt(), "lam_std = |X|/√2");
    let pp = load.lam_pp.unwrap();
    assert!((pp - 2.0 * amp).abs() < 1e-3 * amp && pp <= 2.0 * amp + 1e-9, "pp {pp} vs {amp}");
    let peak = 1.0 + amp * (1.0 + (2.0 * p.zeta_m * omega).powi(2)).sqrt() / g_static;
    let dlf = load.dlf.unwrap();
    assert!((dlf - peak).abs() < 1e-3 * peak && dlf <= peak + 1e-9, "dlf {dlf} vs {peak}");
}
