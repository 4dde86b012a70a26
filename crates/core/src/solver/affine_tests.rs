use super::*;
use crate::analysis::lyapunov::{Tangent, TangentState};
use crate::model::FaceGear;
use crate::solver::{Dp5, Dp5Config, NoObserver};
use crate::system::Matrix;
use crate::systems::{DeadZoneOscillator, LinearOscillator};
use crate::{BacklashModel, Params};

fn affine<const N: usize, const B: usize>(max_step: f64) -> Affine<N, B> {
    Affine::new(AffineConfig { max_step: Some(max_step), ..AffineConfig::default() })
}

fn dp5<const N: usize>(rtol: f64) -> Dp5<N> {
    Dp5::new(Dp5Config { rtol, atol: rtol * 1e-3, ..Dp5Config::default() })
}

/// The states at `samples` stops per period over `periods` periods from `(0, x0)`.
fn trajectory<const N: usize, S: ForcedSystem<N>, V: Solver<N>>(
    s: &mut V,
    sys: &S,
    x0: &Vector<N>,
    periods: u32,
    samples: u32,
) -> Vec<Vector<N>> {
    let dt = sys.period() / f64::from(samples);
    s.reset(0.0, x0);
    (1..=periods * samples)
        .map(|k| {
            let t = f64::from(k) * dt;
            s.advance(sys, t, &mut NoObserver).unwrap();
            assert!((s.time() - t).abs() <= 1e-12 * t, "{} vs {t}", s.time());
            *s.state()
        })
        .collect()
}

#[test]
fn linear_oscillator_steady_state_at_rounding() {
    let sys = LinearOscillator { zeta: 0.05, force: 0.5, omega: 1.3 };
    let x0 = sys.steady_state(0.0);
    let mut s = affine::<2, 2>(0.4);
    let dt = sys.period() / 7.0;
    let got = trajectory(&mut s, &sys, &x0, 20, 7);
    let worst = got
        .iter()
        .enumerate()
        .map(|(i, x)| (x - sys.steady_state((i + 1) as f64 * dt)).amax())
        .fold(0.0, f64::max);
    eprintln!("affine linear oscillator: worst error {worst:.3e}");
    assert!(worst < 1e-13, "{worst:e}");
}

#[test]
fn dead_zone_oscillator_matches_dp5_with_contacts_inside_one_step() {
    // Loaded contact whose oscillation dips into the clearance near its minimum, for less
    // than a step: above resonance the response is ≈ −A/3 cos(2t) around b + F.
    let sys = DeadZoneOscillator { zeta: 0.05, b: 1.0, force: 1.0, amplitude: 3.05, omega: 2.0 };
    let x0 = Vector::<2>::new(2.0, 0.0);
    let mut a = affine::<2, 2>(0.5);
    let h = sys.period() / f64::from(a.config().steps_for(sys.period()));
    // Grid cells that hold a crossing and its return: a test of the step ends sees none of them.
    let mut crossings: Vec<f64> = Vec::new();
    a.reset(0.0, &x0);
    let mut obs = |_t0: f64, t1: f64, _x: &Vector<2>, _r: Region| {
        let cell = t1 / h;
        if (cell - cell.round()).abs() > 1e-9 {
            crossings.push(t1);
        }
    };
    a.advance(&sys, 20.0 * sys.period(), &mut obs).unwrap();
    let inside: usize =
        crossings.windows(2).filter(|w| (w[0] / h).floor() == (w[1] / h).floor()).count();
    let got = trajectory(&mut a, &sys, &x0, 20, 5);
    let want = trajectory(&mut dp5::<2>(1e-13), &sys, &x0, 20, 5);
    let extent = want.iter().map(|x| x.amax()).fold(0.0, f64::max);
    let worst = got.iter().zip(&want).map(|(g, w)| (g - w).amax()).fold(0.0, f64::max);
    eprintln!(
        "dead-zone oscillator: worst {:.3e} of extent {extent:.3}, {} crossings, {inside} pairs inside one step",
        worst / extent,
        crossings.len()
    );
    assert!(inside >= 2, "the case must hold contacts shorter than a step: {inside}");
    assert!(worst < 1e-11 * extent, "{worst:e}");
}

/// The states at the sections `1..=periods` from `x0` and the orbit's extent (largest state
/// range over 64 samples per period).
fn sections<S: Solver<12>>(
    s: &mut S,
    sys: &FaceGear,
    x0: &Vector<12>,
    periods: u32,
) -> (Vec<Vector<12>>, f64) {
    let all = trajectory(s, sys, x0, periods, 64);
    let (mut lo, mut hi) = (*x0, *x0);
    for x in &all {
        lo = lo.inf(x);
        hi = hi.sup(x);
    }
    (all.iter().skip(63).step_by(64).copied().collect(), (hi - lo).amax())
}

#[test]
fn face_gear_sections_match_dp5_at_1e_13() {
    for omega in [1.03, 1.22] {
        let sys = FaceGear::new(&Params::default(), omega).unwrap();
        let mut d = dp5::<12>(1e-13);
        d.reset(0.0, &sys.static_equilibrium());
        d.advance(&sys, 100.0 * sys.period(), &mut NoObserver).unwrap();
        let x0 = *d.state();
        let (want, extent) = sections(&mut d, &sys, &x0, 10);
        let (got, _) = sections(&mut affine::<12, 12>(0.4), &sys, &x0, 10);
        let worst = got.iter().zip(&want).map(|(g, w)| (g - w).amax()).fold(0.0, f64::max);
        eprintln!(
            "face gear at {omega}: sections within {:.2e} of the extent {extent:.3}",
            worst / extent
        );
        assert!(worst < 1e-10 * extent, "{omega}: {worst:e} of {extent}");
    }
}

#[test]
fn linear_limit_matches_its_harmonic_steady_state() {
    // Constant mesh stiffness, no backlash: a linear time-invariant system under the
    // transmission error's harmonics, solved in closed form per harmonic.
    let p = Params { eps: [0.0; 5], b: 0.0, ..Params::default() };
    let omega = 1.22;
    let sys = FaceGear::new(&p, omega).unwrap();
    let mut jac = Matrix::<12>::zeros();
    sys.jacobian(0.0, &Vector::zeros(), 0, &mut jac);
    // The forcing g(t) = rhs(t, 0), its mean and harmonics from 64 samples (8 harmonics at most).
    let n = 64;
    let g_at = |t: f64| {
        let mut g = Vector::<12>::zeros();
        sys.rhs(t, &Vector::zeros(), 0, &mut g);
        g
    };
    let period = sys.period();
    let mut mean = Vector::<12>::zeros();
    let mut harm = vec![(Vector::<12>::zeros(), Vector::<12>::zeros()); 9];
    for i in 0..n {
        let t = period * i as f64 / n as f64;
        let g = g_at(t);
        mean += g / n as f64;
        for (k, (c, s)) in harm.iter_mut().enumerate().skip(1) {
            let ph = k as f64 * omega * t;
            *c += g * (2.0 * ph.cos() / n as f64);
            *s += g * (2.0 * ph.sin() / n as f64);
        }
    }
    let lu0 = jac.lu();
    let x_mean = -lu0.solve(&mean).unwrap();
    // Per harmonic k, x = a cos(wt) + b sin(wt): J a − w b = −c and J b + w a = −s.
    let mut amps = Vec::new();
    for (k, (c, s)) in harm.iter().enumerate().skip(1) {
        let w = k as f64 * omega;
        let mut m = nalgebra::SMatrix::<f64, 24, 24>::zeros();
        let mut r = nalgebra::SVector::<f64, 24>::zeros();
        for i in 0..12 {
            for j in 0..12 {
                m[(i, j)] = jac[(i, j)];
                m[(12 + i, 12 + j)] = jac[(i, j)];
            }
            m[(i, 12 + i)] = -w;
            m[(12 + i, i)] = w;
            r[i] = -c[i];
            r[12 + i] = -s[i];
        }
        let ab = m.lu().solve(&r).unwrap();
        amps.push((w, ab.fixed_rows::<12>(0).into_owned(), ab.fixed_rows::<12>(12).into_owned()));
    }
    let exact = |t: f64| {
        let mut x = x_mean;
        for (w, a, b) in &amps {
            x += a * (w * t).cos() + b * (w * t).sin();
        }
        x
    };
    let x0 = exact(0.0);
    let mut s = affine::<12, 12>(0.4);
    let got = trajectory(&mut s, &sys, &x0, 20, 8);
    let mut extent: f64 = 0.0;
    let mut worst: f64 = 0.0;
    for (i, x) in got.iter().enumerate() {
        let e = exact(period * (i + 1) as f64 / 8.0);
        extent = extent.max((e - x_mean).amax());
        worst = worst.max((x - e).amax());
    }
    eprintln!("linear limit: worst {:.2e} of the amplitude {extent:.3}", worst / extent);
    assert!(worst < 1e-11 * extent, "{worst:e} of {extent}");
}

#[test]
fn poly7_is_refused() {
    let p = Params { backlash: BacklashModel::Poly7, ..Params::default() };
    let sys = FaceGear::new(&p, 1.22).unwrap();
    let mut s = affine::<12, 12>(0.4);
    s.reset(0.0, &sys.static_equilibrium());
    let e = s.advance(&sys, sys.period(), &mut NoObserver).unwrap_err();
    assert!(matches!(e, SolveError::Affine(AffineError::NotAffine { .. })), "{e:?}");
}

#[test]
fn tangent_blocks_share_the_plain_maps() {
    let sys = FaceGear::new(&Params::default(), 1.22).unwrap();
    let cache = MapCache::<12>::new();
    let cfg = AffineConfig::default();
    let mut plain = Affine::<12, 12>::with_cache(cfg, cache.clone());
    let mut tangent = Affine::<24, 12>::with_cache(cfg, cache.clone());
    let x0 = sys.static_equilibrium();
    plain.reset(0.0, &x0);
    plain.advance(&sys, 20.0 * sys.period(), &mut NoObserver).unwrap();
    let built = cache.built();
    let tsys = Tangent::new(&sys);
    let mut v = Vector::<12>::zeros();
    v[5] = 1.0;
    let z0 = <Tangent<'_, FaceGear> as TangentState<12, 24>>::pack(&x0, &v);
    tangent.reset(0.0, &z0);
    tangent.advance(&tsys, 20.0 * sys.period(), &mut NoObserver).unwrap();
    assert_eq!(cache.built(), built, "the tangent solver found every table");
    let (x, _) = <Tangent<'_, FaceGear> as TangentState<12, 24>>::split(tangent.state());
    assert_eq!(x, *plain.state());
}
