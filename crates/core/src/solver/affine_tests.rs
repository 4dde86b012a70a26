use super::*;
use crate::analysis::lyapunov::{Tangent, TangentState};
use crate::model::FaceGear;
use crate::solver::{Dp5, Dp5Config, NoObserver};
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
fn dead_zone_oscillator_matches_dp5_with_short_contacts() {
    // Impacts shorter than a step: contact of a fast, lightly loaded mesh.
    let sys = DeadZoneOscillator { zeta: 0.02, b: 1.0, force: 0.02, amplitude: 1.3, omega: 0.35 };
    let x0 = Vector::<2>::new(0.0, 0.0);
    let mut a = affine::<2, 2>(0.8);
    let mut d = dp5::<2>(1e-13);
    let got = trajectory(&mut a, &sys, &x0, 30, 5);
    let want = trajectory(&mut d, &sys, &x0, 30, 5);
    let extent = want.iter().map(|x| x.amax()).fold(0.0, f64::max);
    let worst = got.iter().zip(&want).map(|(g, w)| (g - w).amax()).fold(0.0, f64::max);
    eprintln!(
        "dead-zone oscillator: worst {:.3e} of extent {extent:.3}; crossings affine {} dp5 {}",
        worst / extent,
        a.stats().crossings,
        d.stats().crossings
    );
    assert!(worst < 1e-10 * extent, "{worst:e}");
    assert_eq!(a.stats().crossings, d.stats().crossings);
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

#[test]
#[ignore]
fn zz_explore() {
    let sys = DeadZoneOscillator { zeta: 0.02, b: 1.0, force: 0.02, amplitude: 1.3, omega: 0.35 };
    let x0 = Vector::<2>::new(0.0, 0.0);
    let d13 = trajectory(&mut dp5::<2>(1e-13), &sys, &x0, 30, 5);
    let d12 = trajectory(&mut dp5::<2>(1e-12), &sys, &x0, 30, 5);
    let d14 = trajectory(&mut dp5::<2>(3e-14), &sys, &x0, 30, 5);
    let a8 = trajectory(&mut affine::<2, 2>(0.8), &sys, &x0, 30, 5);
    let a4 = trajectory(&mut affine::<2, 2>(0.4), &sys, &x0, 30, 5);
    let a2 = trajectory(&mut affine::<2, 2>(0.2), &sys, &x0, 30, 5);
    let diff = |a: &[Vector<2>], b: &[Vector<2>]| a.iter().zip(b).map(|(g, w)| (g - w).amax()).fold(0.0, f64::max);
    for p in [1usize, 2, 5, 10, 20, 30] {
        let n = p * 5;
        eprintln!("period {p}: a8-a4 {:.2e} a4-a2 {:.2e} a2-d14 {:.2e}", diff(&a8[..n], &a4[..n]), diff(&a4[..n], &a2[..n]), diff(&a2[..n], &d14[..n]));
    }
    eprintln!("d12-d13 {:.2e} d14-d13 {:.2e} a8-d14 {:.2e} a4-d14 {:.2e} a2-d14 {:.2e} a8-a4 {:.2e} a4-a2 {:.2e}",
        diff(&d12,&d13), diff(&d14,&d13), diff(&a8,&d14), diff(&a4,&d14), diff(&a2,&d14), diff(&a8,&a4), diff(&a4,&a2));
}

#[test]
#[ignore]
fn zz_explore_gear() {
    for w in [1.03, 1.22, 2.05] {
        let sys = FaceGear::new(&Params::default(), w).unwrap();
        let x0 = sys.static_equilibrium();
        let t0 = std::time::Instant::now();
        let d = trajectory(&mut dp5::<12>(1e-13), &sys, &x0, 60, 1);
        let td = t0.elapsed();
        let t0 = std::time::Instant::now();
        let mut s4 = affine::<12, 12>(0.4);
        let a4 = trajectory(&mut s4, &sys, &x0, 60, 1);
        let ta = t0.elapsed();
        let a2 = trajectory(&mut affine::<12, 12>(0.2), &sys, &x0, 60, 1);
        let a8 = trajectory(&mut affine::<12, 12>(0.8), &sys, &x0, 60, 1);
        let extent = |v: &[Vector<12>]| (0..12).map(|i| { let lo = v.iter().map(|x| x[i]).fold(f64::INFINITY, f64::min); let hi = v.iter().map(|x| x[i]).fold(f64::NEG_INFINITY, f64::max); hi - lo }).fold(0.0, f64::max);
        let e = extent(&d[40..]);
        let diff = |a: &[Vector<12>], b: &[Vector<12>], n: usize| a[..n].iter().zip(&b[..n]).map(|(g, w)| (g - w).amax()).fold(0.0, f64::max) / e;
        for n in [1, 5, 20, 60] {
            eprintln!("w {w} periods {n}: a4-d {:.2e} a2-d {:.2e} a8-d {:.2e} a4-a2 {:.2e} a8-a2 {:.2e}", diff(&a4,&d,n), diff(&a2,&d,n), diff(&a8,&d,n), diff(&a4,&a2,n), diff(&a8,&a2,n));
        }
        eprintln!("  times dp5 {td:?} affine {ta:?} (incl build) stats {:?} built {:?}", s4.stats(), s4.cache().built());
    }
}

#[test]
#[ignore]
fn zz_explore_103() {
    let sys = FaceGear::new(&Params::default(), 1.03).unwrap();
    let x0 = sys.static_equilibrium();
    let d = trajectory(&mut dp5::<12>(1e-13), &sys, &x0, 2, 64);
    let mut s4 = affine::<12, 12>(0.4);
    let a4 = trajectory(&mut s4, &sys, &x0, 2, 64);
    let mut s2 = affine::<12, 12>(0.2);
    let a2 = trajectory(&mut s2, &sys, &x0, 2, 64);
    for i in 0..128 {
        eprintln!("{i} lam {:.6} a4-a2 {:.2e} a4-d {:.2e} a2-d {:.2e}", d[i][5], (a4[i]-a2[i]).amax(), (a4[i]-d[i]).amax(), (a2[i]-d[i]).amax());
    }
}
