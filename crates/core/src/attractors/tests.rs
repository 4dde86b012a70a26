use super::*;
use crate::response::ResponseConfig;
use crate::solver::Rk4;
use crate::systems::Duffing;

fn cfg2(transient: u32) -> ResponseConfig {
    ResponseConfig {
        probe: 0,
        probe_rate: 1,
        transient_periods: transient,
        record_periods: 64,
        lyapunov_warmup: 16,
        ..Default::default()
    }
}

/// Runs `starts` through a fresh catalog with RK4 at 128 steps per period.
fn catalog_of(
    sys: &Duffing,
    starts: &[Vector<2>],
    cfg: &ResponseConfig,
) -> (Catalog<2>, Vec<Fate>) {
    let mut plain = Rk4::<2>::with_steps(128);
    let mut tangent = Rk4::<4>::with_steps(128);
    let mut ws = ResponseWorkspace::new();
    let mut cat = Catalog::new(1.0, MatchConfig::default());
    let fates = starts
        .iter()
        .map(|x| cat.run_start(sys, &mut plain, &mut tangent, x, cfg, &mut ws))
        .collect();
    (cat, fates)
}

/// The damped, unforced double-well Duffing oscillator `x'' + 0.25 x' − x + x³ = 0` (a nominal
/// period 2π as the section) has two stable equilibria `(±1, 0)`, and its field is odd, so the
/// basins are mirror images (x, x') → (−x, −x'): starts drawn uniformly in a box symmetric
/// about the origin end on either with probability 1/2 each.
#[test]
fn double_well_basins_are_half_each_within_three_sigma() {
    let sys = Duffing { delta: 0.25, alpha: -1.0, beta: 1.0, gamma: 0.0, omega: 1.0 };
    let n = 1000u32;
    let half = Vector::<2>::new(2.0, 2.0);
    let starts: Vec<Vector<2>> =
        (0..n).map(|k| seeded_start(&Vector::<2>::zeros(), &half, 7, 42, k)).collect();
    let (cat, fates) = catalog_of(&sys, &starts, &cfg2(200));
    assert_eq!(
        cat.attractors().len(),
        2,
        "{:?}",
        cat.attractors().iter().map(|a| a.kind).collect::<Vec<_>>()
    );
    assert_eq!(cat.starts(), n);
    let mut wells = Vec::new();
    for (i, a) in cat.attractors().iter().enumerate() {
        assert_eq!(a.kind, Kind::Periodic(1));
        let x = a.points[0];
        assert!((x[0].abs() - 1.0).abs() < 1e-6 && x[1].abs() < 1e-6, "equilibrium {x:?}");
        wells.push(x[0].signum());
        let f = cat.basin_fraction(i);
        let sigma = (0.25 / f64::from(n)).sqrt();
        assert!((f - 0.5).abs() <= 3.0 * sigma, "fraction {f} (3σ = {})", 3.0 * sigma);
    }
    assert!(wells[0] * wells[1] < 0.0, "one attractor per well");
    assert!((cat.basin_fraction(0) + cat.basin_fraction(1) - 1.0).abs() < 1e-12);
    // Early stopping: only the two discoveries got the full analysis.
    let full = fates.iter().filter(|f| f.captured_after.is_none()).count();
    assert_eq!(full, 2, "starts analysed in full");
    assert_eq!(fates.iter().filter(|f| f.new).count(), 2);
    // Each start ends in the well on its side of the stable manifold: mirror starts end in
    // mirror wells.
    let mirrored: Vec<Vector<2>> = starts.iter().take(40).map(|x| -x).collect();
    let (mcat, mfates) = catalog_of(&sys, &mirrored, &cfg2(200));
    for (k, (f, m)) in fates.iter().zip(&mfates).enumerate() {
        let side = cat.attractors()[f.attractor].points[0][0];
        let mside = mcat.attractors()[m.attractor].points[0][0];
        assert!(side * mside < 0.0, "start {k}: {:?} → {side}, mirror → {mside}", starts[k]);
    }
}

/// First-order harmonic balance of the hardening Duffing oscillator
/// `x'' + δ x' + x + β x³ = γ cos(ω t)`: the amplitudes `A` of its period-1 orbits solve
/// `[(1 − ω² + ¾ β A²)² + (δ ω)²] A² = γ²` (Nayfeh & Mook, "Nonlinear Oscillations", 1979,
/// §4.1.1). Returns the real roots in increasing order.
fn harmonic_balance_amplitudes(delta: f64, beta: f64, gamma: f64, omega: f64) -> Vec<f64> {
    // In u = A²: k² u³ + 2 c k u² + (c² + e) u − γ² = 0 with c = 1 − ω², k = ¾ β, e = (δ ω)².
    let (c, k, e) = (1.0 - omega * omega, 0.75 * beta, (delta * omega).powi(2));
    let f = |u: f64| ((c + k * u).powi(2) + e) * u - gamma * gamma;
    let mut roots = Vec::new();
    let (mut u, du) = (0.0, 1e-4);
    while u < 20.0 {
        if f(u) * f(u + du) <= 0.0 {
            let (mut a, mut b) = (u, u + du);
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if f(a) * f(m) <= 0.0 {
                    b = m;
                } else {
                    a = m;
                }
            }
            roots.push((0.5 * (a + b)).sqrt());
        }
        u += du;
    }
    roots
}

/// Inside its hysteresis band the hardening Duffing oscillator has two stable period-1 orbits,
/// the small and the large amplitude of the frequency-response curve, with the unstable middle
/// one between their basins (Nayfeh & Mook 1979, §4.1). Several starts find both, and their
/// amplitudes are the outer harmonic-balance roots (to its first-order error, O(β A²/32)).
#[test]
fn hardening_duffing_in_its_hysteresis_band_has_two_coexisting_orbits() {
    let (delta, beta, gamma, omega) = (0.1, 0.2, 0.25, 1.2);
    let hb = harmonic_balance_amplitudes(delta, beta, gamma, omega);
    assert_eq!(hb.len(), 3, "three harmonic-balance roots {hb:?}");
    let sys = Duffing { delta, alpha: 1.0, beta, gamma, omega };
    let half = Vector::<2>::new(3.0, 3.0);
    let starts: Vec<Vector<2>> =
        (0..48).map(|k| seeded_start(&Vector::<2>::zeros(), &half, 1, 9, k)).collect();
    let (cat, _) = catalog_of(&sys, &starts, &cfg2(600));
    let mut amps: Vec<f64> = cat
        .attractors()
        .iter()
        .map(|a| {
            assert_eq!(a.kind, Kind::Periodic(1), "{}", a.response.class.as_str());
            let (lo, hi) = (a.response.lam_min.unwrap(), a.response.lam_max.unwrap());
            0.5 * (hi - lo)
        })
        .collect();
    amps.sort_by(f64::total_cmp);
    assert_eq!(amps.len(), 2, "amplitudes {amps:?}");
    for (a, h) in amps.iter().zip([hb[0], hb[2]]) {
        assert!((a - h).abs() < 0.02 * h, "amplitude {a}, harmonic balance {h}");
    }
    assert!(cat.basin_fraction(0) > 0.0 && cat.basin_fraction(1) > 0.0);
}

#[test]
fn periodic_orbits_match_up_to_a_cyclic_shift_and_sets_by_hausdorff_distance() {
    let p = |x: f64, v: f64| Vector::<2>::new(x, v);
    let a = [p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)];
    let shifted = [p(1.0, 0.0), p(1.0, 1.0), p(0.0, 0.0)];
    assert!(cyclic_match(&a, &shifted, 1e-12));
    let reversed = [p(0.0, 0.0), p(1.0, 1.0), p(1.0, 0.0)];
    assert!(!cyclic_match(&a, &reversed, 1e-3), "another order is another orbit");
    assert!(!cyclic_match(&a, &a[..2], 1.0), "another period");
    assert_eq!(hausdorff(&a, &shifted), 0.0);
    assert!((hausdorff(&a, &[p(0.0, 0.0), p(1.0, 0.0)]) - 1.0).abs() < 1e-15);
    assert!(hausdorff(&a, &[]).is_infinite());
    assert!((coverage(&a) - 1.0).abs() < 1e-15);
    assert_eq!(extent(&a), 1.0);
}

#[test]
fn seeded_starts_depend_on_seed_key_and_index_only() {
    let c = Vector::<2>::new(1.0, -1.0);
    let w = Vector::<2>::new(0.5, 2.0);
    let a = seeded_start(&c, &w, 3, 10, 4);
    assert_eq!(a, seeded_start(&c, &w, 3, 10, 4));
    assert_ne!(a, seeded_start(&c, &w, 3, 10, 5));
    assert_ne!(a, seeded_start(&c, &w, 3, 11, 4));
    assert_ne!(a, seeded_start(&c, &w, 4, 10, 4));
    // In the box, and spread over it.
    let xs: Vec<Vector<2>> = (0..2000).map(|k| seeded_start(&c, &w, 0, 0, k)).collect();
    assert!(xs.iter().all(|x| (x[0] - 1.0).abs() <= 0.5 && (x[1] + 1.0).abs() <= 2.0));
    let mean = xs.iter().map(|x| x[0]).sum::<f64>() / 2000.0;
    assert!((mean - 1.0).abs() < 0.03, "mean {mean}");
    assert!(xs.iter().any(|x| x[0] > 1.45) && xs.iter().any(|x| x[0] < 0.55));
}

/// An overdamped, forced linear oscillator `x'' + 2 x' + 3.2e-5 x = cos t` has one orbit, with
/// a real multiplier e^{−2π·1.6e-5} ≈ 0.9999 per period (critical slowing down): starts offset
/// along the slow mode stay offset through any practical transient, each window already
/// `period-1` to the classifier's tolerance, yet more than the catalog's 1 % apart. Newton's
/// method on P(x) − x refines each to the exact orbit, so the catalog finds one attractor, at
/// the analytic steady state x(0) = γ(α − ω²)/D, x'(0) = γ δ ω²/D, D = (α − ω²)² + (δ ω)².
#[test]
fn a_slowly_attracting_orbit_is_found_once_at_its_refined_cycle() {
    let (delta, alpha, gamma, omega) = (2.0, 3.2e-5, 1.0, 1.0);
    let sys = Duffing { delta, alpha, beta: 0.0, gamma, omega };
    let w2 = omega * omega;
    let d = (alpha - w2).powi(2) + (delta * omega).powi(2);
    let exact = Vector::<2>::new(gamma * (alpha - w2) / d, gamma * delta * w2 / d);
    let starts = [0.0, 0.05, -0.05].map(|dx| exact + Vector::<2>::new(dx, 0.0));
    let cfg = ResponseConfig { max_transient_periods: Some(20), ..cfg2(20) };
    // Without refinement the three windows are three orbits: the case this test is about.
    let mut plain = Rk4::<2>::with_steps(128);
    let mut tangent = Rk4::<4>::with_steps(128);
    let mut ws = ResponseWorkspace::new();
    let mut unrefined = Catalog::new(1.0, MatchConfig::default());
    for x in &starts {
        let r = run_response_with(&sys, &mut plain, &mut tangent, x, &cfg, &mut ws);
        assert_eq!(Kind::of(&r), Kind::Periodic(1), "{:?}", r.class);
        unrefined.add(r);
    }
    assert_eq!(unrefined.attractors().len(), 3, "the windows already agree: no test");
    let (cat, fates) = catalog_of(&sys, &starts, &cfg);
    assert_eq!(cat.attractors().len(), 1, "{fates:?}");
    assert_eq!(cat.attractors()[0].starts, 3);
    let p = cat.attractors()[0].points[0];
    assert!((p - exact).amax() < 1e-6, "refined point {p:?}, exact {exact:?}");
}
