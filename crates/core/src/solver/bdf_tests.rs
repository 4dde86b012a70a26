use super::*;
use crate::solver::NoObserver;
use crate::systems::{DeadZoneOscillator, LinearOscillator};

const LIN: LinearOscillator = LinearOscillator { zeta: 0.05, force: 1.0, omega: 0.9 };
const DZ: DeadZoneOscillator =
    DeadZoneOscillator { zeta: 0.05, b: 1.0, force: 0.1, amplitude: 1.5, omega: 1.3 };

fn config(rtol: f64, atol: f64) -> BdfConfig {
    BdfConfig { rtol, atol, ..BdfConfig::default() }
}

/// Runs `periods` forcing periods with `stops` advance calls per period; returns the solver.
fn run<S: ForcedSystem<2>>(
    sys: &S,
    cfg: BdfConfig,
    x0: Vector<2>,
    periods: usize,
    stops: usize,
) -> Bdf<2> {
    let mut s = Bdf::<2>::new(cfg);
    s.reset(0.0, &x0);
    let tp = sys.period();
    for k in 1..=periods * stops {
        let t_end = k as f64 * tp / stops as f64;
        s.advance(sys, t_end, &mut NoObserver).expect("integration failed");
        assert_eq!(s.time().to_bits(), t_end.to_bits(), "stop at {t_end} missed");
    }
    s
}

fn linear_error(cfg: BdfConfig) -> (f64, SolverStats) {
    let s = run(&LIN, cfg, LIN.steady_state(0.0), 20, 64);
    let exact = LIN.steady_state(s.time());
    ((s.state() - exact).amax(), s.stats())
}

#[test]
fn bdf_linear_oscillator_tight_tolerance() {
    let (err, st) = linear_error(config(1e-11, 1e-13));
    println!("linear rtol 1e-11: err {err:.3e} {st:?}");
    assert!(err <= 1e-8, "error {err:e}");
}

#[test]
fn bdf_linear_oscillator_error_scales_with_tolerance() {
    let mut errs = Vec::new();
    for rtol in [1e-6, 1e-8, 1e-10] {
        let (err, st) = linear_error(config(rtol, rtol * 1e-2));
        println!("linear rtol {rtol:e}: err {err:.3e} {st:?}");
        errs.push(err);
    }
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        println!("error ratio per 100x rtol: {ratio:.1}");
        assert!(ratio > 10.0 && ratio < 1000.0, "ratio {ratio}");
    }
}

#[test]
fn bdf_stats_reuse_jacobian_and_lu() {
    let (_, st) = linear_error(BdfConfig::default());
    println!("linear default cfg: {st:?}");
    assert!(st.steps > 100);
    assert!(st.lu_factorizations * 4 < st.steps, "{st:?}");
    assert!(st.jacobians * 20 < st.steps, "{st:?}");
    assert!(st.rhs_evals < 3 * st.steps, "{st:?}");
}

#[test]
fn bdf_fixed_order_convergence() {
    let tp = LIN.period();
    // Steps per period at the coarse level for orders 1..=5.
    let n = [400usize, 200, 100, 64, 48];
    for (q, ndf) in (1..=5).flat_map(|q| [(q, false), (q, true)]) {
        let mut errs = [0.0; 2];
        for (lvl, e) in errs.iter_mut().enumerate() {
            let h = tp / (n[q - 1] << lvl) as f64;
            let cfg = BdfConfig {
                rtol: 1e-14,
                atol: 1e-14,
                fixed_step: Some(h),
                max_order: q,
                ndf,
                ..BdfConfig::default()
            };
            let s = run(&LIN, cfg, LIN.steady_state(0.0), 2, 1);
            *e = (s.state() - LIN.steady_state(s.time())).amax();
        }
        let p = (errs[0] / errs[1]).log2();
        println!(
            "order {q} ndf {ndf}: err {:.3e} -> {:.3e}, observed order {p:.3}",
            errs[0], errs[1]
        );
        assert!((p - q as f64).abs() < 0.3, "order {q}: observed {p}");
    }
}

#[test]
fn bdf_exact_stop() {
    let mut s = Bdf::<2>::new(BdfConfig::default());
    s.reset(0.0, &Vector::<2>::new(0.3, -0.2));
    for t_end in [0.1, 0.1 + 1e-9, 0.7, 1.0 / 3.0 + 1.0, 2.0, 12.345_678_9] {
        s.advance(&DZ, t_end, &mut NoObserver).unwrap();
        assert_eq!(s.time().to_bits(), t_end.to_bits());
    }
}

use crate::solver::exact_dead_zone as exact;

/// The exact states at the 64 stops per period of 20 periods, from `x0`.
fn exact_trajectory(x0: Vector<2>) -> Vec<Vector<2>> {
    let tp = DZ.period();
    let times: Vec<f64> = (1..=20 * 64).map(|k| k as f64 * tp / 64.0).collect();
    let (xs, crossings) = exact::ExactDeadZone::of(&DZ).states(x0[0], x0[1], &times);
    assert_eq!(crossings, 50, "the exact solution's crossings");
    xs.iter().map(|&[x, v]| Vector::<2>::new(x, v)).collect()
}

/// The states at the 64 stops per period of 20 periods.
fn dead_zone_trajectory(cfg: BdfConfig, x0: Vector<2>) -> (Vec<Vector<2>>, SolverStats) {
    let mut s = Bdf::<2>::new(cfg);
    s.reset(0.0, &x0);
    let tp = DZ.period();
    let mut out = Vec::with_capacity(20 * 64);
    for k in 1..=20 * 64 {
        s.advance(&DZ, k as f64 * tp / 64.0, &mut NoObserver).expect("integration failed");
        out.push(*s.state());
    }
    (out, s.stats())
}

/// RMS over the stops and final-point max-norm deviation of two trajectories.
fn deviation(a: &[Vector<2>], b: &[Vector<2>]) -> (f64, f64) {
    let ss: f64 = a.iter().zip(b).map(|(x, y)| (x - y).amax().powi(2)).sum();
    ((ss / a.len() as f64).sqrt(), (a[a.len() - 1] - b[b.len() - 1]).amax())
}

#[test]
fn bdf_dead_zone_converges_across_kinks() {
    let x0 = Vector::<2>::new(0.0, 0.0);
    let reference = exact_trajectory(x0);
    let mut errs = Vec::new();
    for rtol in [1e-6, 1e-8, 1e-10] {
        let (traj, st) = dead_zone_trajectory(config(rtol, rtol * 1e-2), x0);
        let (rms, last) = deviation(&traj, &reference);
        let (smooth, _) = linear_error(config(rtol, rtol * 1e-2));
        println!(
            "dead zone rtol {rtol:e}: rms err {rms:.3e}, final err {last:.3e} (linear \
             oscillator, no kink: {smooth:.3e}), {st:?}"
        );
        // Every crossing of the exact solution, none more.
        assert_eq!(st.crossings, 50);
        // BDF's global error over 20 periods is 50-560x its tolerance on the smooth linear
        // oscillator (bdf_linear_oscillator_*: the per-step control accumulates over 1 000 -
        // 8 000 steps); the kinks may cost nothing beyond that: measured 0.1-0.5x the smooth
        // error at each tolerance, bound 2x (the exact reference's error is 1e-14).
        assert!(rms < 2.0 * smooth && last < 2.0 * smooth, "rtol {rtol:e}: {rms:e} {last:e}");
        errs.push(rms);
    }
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        println!("rms error ratio per 100x rtol: {ratio:.1}");
        // A variable-order BDF (orders 1-5) gains 100^(1/(q+1)) to 100 per 100x tolerance; a
        // misplaced kink would stall the error at its O(h^2) crossing error.
        assert!(ratio > 10.0 && ratio < 1000.0, "ratio {ratio}");
    }
}

#[test]
fn bdf_kink_start_order2_is_not_costlier_than_restart() {
    let x0 = Vector::<2>::new(0.0, 0.0);
    let reference = exact_trajectory(x0);
    for rtol in [1e-6, 1e-9] {
        let mut steps = [0u64; 2];
        for (i, kink_start) in [KinkStart::Restart, KinkStart::Order2].into_iter().enumerate() {
            let cfg = BdfConfig { kink_start, ..config(rtol, rtol * 1e-2) };
            let (traj, st) = dead_zone_trajectory(cfg, x0);
            let (rms, _) = deviation(&traj, &reference);
            println!("rtol {rtol:e} {kink_start:?}: rms err {rms:.3e} {st:?}");
            // Either start keeps the run's accuracy (the bound of the test above).
            let (smooth, _) = linear_error(config(rtol, rtol * 1e-2));
            assert!(rms < 2.0 * smooth, "{kink_start:?} rtol {rtol:e}: {rms:e} vs {smooth:e}");
            steps[i] = st.steps;
        }
        assert!(steps[1] as f64 <= 1.02 * steps[0] as f64, "{steps:?}");
    }
}

#[test]
fn bdf_starts_on_the_switching_surface() {
    // x = b exactly, pushed into contact: the first step must switch to region 1 at once.
    let sys = DeadZoneOscillator { force: 0.5, amplitude: 0.0, ..DZ };
    let mut s = Bdf::<2>::new(BdfConfig::default());
    s.reset(0.0, &Vector::<2>::new(1.0, 0.0));
    s.advance(&sys, 5.0, &mut NoObserver).unwrap();
    assert_eq!(s.time(), 5.0);
    assert!(s.stats().crossings >= 1, "{:?}", s.stats());
    // Static equilibrium in contact: x = b + F.
    let mut s2 = Bdf::<2>::new(BdfConfig::default());
    s2.reset(0.0, &Vector::<2>::new(1.5, 0.0));
    s2.advance(&sys, 5.0, &mut NoObserver).unwrap();
    assert!((s2.state()[0] - 1.5).abs() < 1e-9, "{:?}", s2.state());
    assert_eq!(s2.stats().crossings, 0);
    assert_eq!(s2.region(), 1);
}

/// `x' = x²` blows up at `t = 1` from `x(0) = 1`.
struct BlowUp;
impl ForcedSystem<1> for BlowUp {
    fn period(&self) -> f64 {
        1.0
    }
    fn rhs(&self, _t: f64, x: &Vector<1>, _r: Region, dx: &mut Vector<1>) {
        dx[0] = x[0] * x[0];
    }
    fn jacobian(&self, _t: f64, x: &Vector<1>, _r: Region, jac: &mut Matrix<1>) {
        jac[(0, 0)] = 2.0 * x[0];
    }
}

#[test]
fn bdf_reports_failures() {
    let mut s = Bdf::<1>::new(BdfConfig { max_steps: 10, ..BdfConfig::default() });
    s.reset(0.0, &Vector::<1>::new(1.0));
    let e = s.advance(&BlowUp, 0.9, &mut NoObserver).unwrap_err();
    assert!(matches!(e, SolveError::TooManySteps { max_steps: 10, .. }), "{e:?}");
    let mut s = Bdf::<1>::new(BdfConfig::default());
    s.reset(0.0, &Vector::<1>::new(1.0));
    let e = s.advance(&BlowUp, 2.0, &mut NoObserver).unwrap_err();
    println!("blow-up: {e} after {:?}", s.stats());
    assert!(s.time() < 1.0 && s.time() > 0.99, "{}", s.time());
    let mut s = Bdf::<1>::new(BdfConfig::default());
    s.reset(0.0, &Vector::<1>::new(f64::NAN));
    let e = s.advance(&BlowUp, 2.0, &mut NoObserver).unwrap_err();
    assert!(matches!(e, SolveError::NonFinite { .. }), "{e:?}");
}

/// A 12-state stand-in for the face gear: a damped chain of six unit masses whose last
/// coordinate is a dead-zone mesh with time-varying stiffness, forced at frequency `omega`.
struct Chain12 {
    omega: f64,
}

impl Chain12 {
    const B: f64 = 0.5;
    fn stiffness(&self, t: f64) -> f64 {
        1.0 + 0.2 * (self.omega * t).cos()
    }
}

impl ForcedSystem<12> for Chain12 {
    fn period(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.omega
    }
    fn region(&self, x: &Vector<12>) -> Region {
        crate::systems::deadzone_region(x[5], Self::B)
    }
    fn boundary(&self, x: &Vector<12>, from: Region, to: Region) -> f64 {
        crate::systems::deadzone_boundary(x[5], Self::B, from, to)
    }
    fn neighbour(&self, from: Region, to: Region) -> Region {
        crate::systems::deadzone_neighbour(from, to)
    }
    fn rhs(&self, t: f64, x: &Vector<12>, region: Region, dx: &mut Vector<12>) {
        let mut jac = Matrix::<12>::zeros();
        self.jacobian(t, x, region, &mut jac);
        *dx = jac * x;
        let shift = match region {
            1 => Self::B,
            -1 => -Self::B,
            _ => 0.0,
        };
        dx[11] += self.stiffness(t) * shift + 0.3 + 0.4 * (self.omega * t).cos();
    }
    fn jacobian(&self, t: f64, _x: &Vector<12>, region: Region, jac: &mut Matrix<12>) {
        jac.fill(0.0);
        let ks = [4.0, 2.0, 3.0, 1.5, 2.5, 0.0];
        for i in 0..6 {
            jac[(i, 6 + i)] = 1.0;
            // Springs to the ground and between neighbours, proportional damping.
            let mut kii = ks[i];
            if i > 0 {
                kii += 1.0;
                jac[(6 + i, i - 1)] = 1.0;
                jac[(6 + i, 6 + i - 1)] = 0.02;
            }
            if i < 5 {
                kii += 1.0;
                jac[(6 + i, i + 1)] = 1.0;
                jac[(6 + i, 6 + i + 1)] = 0.02;
            }
            if i == 5 && region != 0 {
                kii += self.stiffness(t);
            }
            jac[(6 + i, i)] = -kii;
            jac[(6 + i, 6 + i)] = -0.02 * kii - 0.01;
        }
    }
}

#[test]
fn bdf_twelve_state_chain_with_dead_zone() {
    let sys = Chain12 { omega: 1.1 };
    let tp = sys.period();
    let run12 = |rtol: f64| {
        let mut s = Bdf::<12>::new(BdfConfig { rtol, atol: rtol * 1e-2, ..BdfConfig::default() });
        s.reset(0.0, &Vector::<12>::zeros());
        let mut out = Vec::new();
        for k in 1..=10 * 64 {
            let t_end = k as f64 * tp / 64.0;
            s.advance(&sys, t_end, &mut NoObserver).expect("integration failed");
            assert_eq!(s.time().to_bits(), t_end.to_bits());
            out.push(*s.state());
        }
        (out, s.stats())
    };
    let (reference, st) = run12(1e-12);
    println!("chain12 rtol 1e-12: {st:?}");
    assert!(st.crossings > 0);
    for rtol in [1e-6, 1e-9] {
        let (traj, st) = run12(rtol);
        let err = traj.iter().zip(&reference).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max);
        println!(
            "chain12 rtol {rtol:e}: max err {err:.3e}, {:.0} steps/period, {st:?}",
            st.steps as f64 / 10.0
        );
        assert!(err < 2e4 * rtol, "{err}");
        assert!(st.lu_factorizations * 3 < st.steps && st.jacobians * 10 < st.steps, "{st:?}");
    }
}

#[test]
fn bdf_catches_a_short_excursion_inside_one_step() {
    // In contact: x'' = 1 - (x - 1), x = 2 + 1.001 cos t dips below b = 1 for ~0.09 time
    // units around t = π, much shorter than the steps at loose tolerances.
    let sys = DeadZoneOscillator { zeta: 0.0, b: 1.0, force: 1.0, amplitude: 0.0, omega: 1.0 };
    for rtol in [1e-2, 1e-3, 1e-4, 1e-8] {
        let mut s = Bdf::<2>::new(BdfConfig { rtol, atol: rtol, ..BdfConfig::default() });
        s.reset(0.0, &Vector::<2>::new(3.001, 0.0));
        let mut regions = Vec::new();
        let mut obs = |_t0: f64, _t1: f64, _x: &Vector<2>, r: Region| {
            if regions.last() != Some(&r) {
                regions.push(r);
            }
        };
        s.advance(&sys, 4.0, &mut obs).unwrap();
        println!("rtol {rtol:e}: regions {regions:?} {:?}", s.stats());
        assert_eq!(regions, vec![1, 0, 1], "rtol {rtol}");
        assert_eq!(s.stats().crossings, 2);
    }
}

#[test]
fn bdf_lu_solves() {
    let a = Matrix::<3>::new(0.0, 2.0, 1.0, 1.0, -1.0, 3.0, 4.0, 1.0, 0.5);
    let mut lu = StackLu::<3>::new();
    assert!(lu.factor(&a));
    let x = Vector::<3>::new(1.0, -2.0, 0.5);
    let mut b = a * x;
    lu.solve(&mut b);
    assert!((b - x).amax() < 1e-14, "{b:?}");
    assert!(!lu.factor(&Matrix::<3>::zeros()));
}
