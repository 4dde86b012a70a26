//! Known answers: the forced linear oscillator (closed form), the hardening and softening
//! Duffing oscillators (first-order harmonic balance), the double-well Duffing period-doubling
//! cascade (brute force through the response driver).

use super::*;
use crate::response::{run_response, ResponseConfig};
use crate::solver::{Rk4, Rk4Config};
use crate::systems::{Duffing, LinearOscillator};

fn shooter(steps: u32) -> Shooter<Rk4<2>, Rk4<4>> {
    let cfg = Rk4Config { steps_per_period: steps, ..Rk4Config::default() };
    Shooter::new(Rk4::new(cfg), Rk4::new(cfg))
}

/// Settles from `x0` for `periods` periods, then Newton on `Pⁿ(x) − x`.
fn start<S: ForcedSystem<2>>(
    sh: &mut Shooter<Rk4<2>, Rk4<4>>,
    sys: &S,
    x0: Vector<2>,
    periods: u32,
    n: u32,
) -> Vector<2> {
    let x = sh.map(sys, &x0, periods).unwrap();
    sh.newton(sys, &x, n, 1e-12, 20).unwrap().0
}

fn labelled<const N: usize>(b: &Branch<N>, l: Label) -> Vec<&Point<N>> {
    b.points.iter().filter(|p| p.label == Some(l)).collect()
}

#[test]
fn linear_oscillator_branch_is_the_analytic_steady_state() {
    let sys = |w: f64| LinearOscillator { zeta: 0.05, force: 1.0, omega: w };
    let mut sh = shooter(512);
    let x0 = sh.newton(&sys(0.5), &Vector::<2>::zeros(), 1, 1e-12, 10).unwrap().0;
    let set = Settings::new(0.5, 1.5, 0.02);
    let branches = continue_family(&FnFamily(sys), &mut sh, &x0, 0.5, 1, &set).unwrap();
    assert_eq!(branches.len(), 1);
    let b = &branches[0];
    assert!(b.points.len() > 20, "{} points", b.points.len());
    for p in &b.points {
        let exact = sys(p.p).steady_state(0.0);
        let err = (p.x - exact).norm();
        assert!(err < 1e-6 * (1.0 + exact.norm()), "ω = {}: {err:e}", p.p);
        // Multipliers of x'' + 2ζx' + x: a pair of modulus exp(−2π ζ / ω).
        let m = (-2.0 * std::f64::consts::PI * 0.05 / p.p).exp();
        assert!((p.critical().norm() - m).abs() < 1e-6, "ω = {}: {:?}", p.p, p.critical());
        assert!(p.stable);
        assert!(matches!(p.label, None | Some(Label::End)), "{:?} at {}", p.label, p.p);
    }
    let last = b.points.last().unwrap();
    assert_eq!(last.label, Some(Label::End));
    assert!((last.p - 1.5).abs() < 1e-12, "{}", last.p);
}

/// The folds of the first-order harmonic-balance frequency response of
/// `x'' + δ x' + x + β x³ = γ cos ωt`, `x ≈ a cos(ωt − φ)`:
/// `[(1 − ω²) a + ¾ β a³]² + (δ ω a)² = γ²` (Nayfeh & Mook, "Nonlinear Oscillations", Wiley
/// 1979, §4.1.1, Eq. 4.1.17 written for the forcing frequency). A fold in ω is where
/// `∂F/∂a = 0` on the curve `F(a, ω) = 0`; found by scanning `a` on both roots `u = ω²` and
/// bisecting.
fn harmonic_balance_folds(delta: f64, beta: f64, gamma: f64) -> Vec<f64> {
    let roots = |a: f64| -> Option<[f64; 2]> {
        let k = 1.0 + 0.75 * beta * a * a;
        let bq = 2.0 * k - delta * delta;
        let c = k * k - gamma * gamma / (a * a);
        let d = bq * bq - 4.0 * c;
        (d >= 0.0).then(|| [(bq + d.sqrt()) / 2.0, (bq - d.sqrt()) / 2.0])
    };
    let fa = |a: f64, u: f64| {
        let k = (1.0 - u) * a + 0.75 * beta * a * a * a;
        2.0 * k * (1.0 - u + 2.25 * beta * a * a) + 2.0 * delta * delta * u * a
    };
    let g = |a: f64, r: usize| roots(a).map(|u| fa(a, u[r]));
    let mut folds = Vec::new();
    let n = 200_000;
    // A softening curve also turns near the escape amplitude, where the backbone
    // 1 + ¾ β a² vanishes: only the resonance's folds are meant.
    let a_hi = match beta < 0.0 {
        true => (3.0 * gamma / delta).min(0.6 * (4.0 / (3.0 * -beta)).sqrt()),
        false => 3.0 * gamma / delta,
    };
    for r in 0..2 {
        for i in 1..n {
            let (a0, a1) = (a_hi * i as f64 / n as f64, a_hi * (i + 1) as f64 / n as f64);
            let (Some(f0), Some(f1)) = (g(a0, r), g(a1, r)) else { continue };
            if f0 * f1 < 0.0 {
                let (mut lo, mut hi) = (a0, a1);
                for _ in 0..100 {
                    let mid = 0.5 * (lo + hi);
                    match g(mid, r) {
                        Some(fm) if fm * f0 > 0.0 => lo = mid,
                        _ => hi = mid,
                    }
                }
                if let Some(u) = roots(lo) {
                    if u[r] > 0.0 {
                        folds.push(u[r].sqrt());
                    }
                }
            }
        }
    }
    folds.sort_by(f64::total_cmp);
    folds
}

fn duffing_folds(beta: f64, gamma: f64, delta: f64, lo: f64, hi: f64) {
    let sys = move |w: f64| Duffing { delta, alpha: 1.0, beta, gamma, omega: w };
    let hb = harmonic_balance_folds(delta, beta, gamma);
    assert_eq!(hb.len(), 2, "harmonic balance folds {hb:?}");
    let mut sh = shooter(256);
    let x0 = start(&mut sh, &sys(lo), Vector::<2>::zeros(), 200, 1);
    let set = Settings { switch_depth: 0, ..Settings::new(lo, hi, 0.02) };
    let branches = continue_family(&FnFamily(sys), &mut sh, &x0, lo, 1, &set).unwrap();
    let b = &branches[0];
    let folds = labelled(b, Label::Fold);
    assert_eq!(folds.len(), 2, "{:?}", folds.iter().map(|p| p.p).collect::<Vec<_>>());
    let mut ws: Vec<f64> = folds.iter().map(|p| p.p).collect();
    ws.sort_by(f64::total_cmp);
    for (w, h) in ws.iter().zip(&hb) {
        // First-order harmonic balance neglects the third harmonic, O(β a² / 32) relative.
        // Seen: 1.110248 vs 1.110073, 1.120093 vs 1.119521 (hardening); 0.925745 vs 0.925128,
        // 0.942687 vs 0.942625 (softening).
        assert!((w - h).abs() < 1e-3 * h, "fold at {w}, harmonic balance {h}");
    }
    // Located in the discretised map's sense: a multiplier at +1, and the parameter extremal
    // among its neighbours on the branch (the bracket is 1e-8 wide in arclength).
    for (i, p) in b.points.iter().enumerate() {
        if p.label != Some(Label::Fold) {
            continue;
        }
        let mu = p.multipliers.iter().map(|m| (m - Complex::new(1.0, 0.0)).norm());
        let d = mu.fold(f64::INFINITY, f64::min);
        assert!(d < 1e-5, "fold at {}: nearest multiplier to 1 is {d:e} away", p.p);
        let (a, c) = (b.points[i - 1].p, b.points[i + 1].p);
        let s = (p.p - a).signum();
        assert!(s * (p.p - a) >= 0.0 && s * (p.p - c) >= 0.0, "{a} {} {c}", p.p);
        assert!(p.message.as_deref().unwrap_or("").contains("bracket"));
    }
    // Between the folds the branch is unstable (saddles), outside stable.
    for p in &b.points {
        if p.label.is_none() && (p.p < ws[0] - 1e-3 || p.p > ws[1] + 1e-3) {
            assert!(p.stable, "ω = {} outside the folds is unstable", p.p);
        }
    }
    assert!(b.points.iter().any(|p| !p.stable && p.label.is_none()));
    assert_eq!(b.points.last().unwrap().label, Some(Label::End));
    assert!((b.points.last().unwrap().p - hi).abs() < 1e-12);
}

#[test]
fn hardening_duffing_has_two_folds_at_the_harmonic_balance_frequencies() {
    duffing_folds(0.1, 0.2, 0.1, 0.6, 1.6);
}

#[test]
fn softening_duffing_has_two_folds_at_the_harmonic_balance_frequencies() {
    duffing_folds(-0.04, 0.1, 0.05, 0.7, 1.2);
}

// Double-well Duffing x'' + 0.3 x' − x + x³ = γ cos(1.2 t) from (1, 0): period 1 at γ = 0.20,
// period 2 at 0.28, period 4 at 0.29 (Guckenheimer & Holmes, "Nonlinear Oscillations, Dynamical
// Systems, and Bifurcations of Vector Fields", §2.2), checked here by brute force on either side
// of each located period doubling.
#[test]
fn double_well_duffing_period_doublings_are_located_typed_and_switched() {
    let sys = |g: f64| Duffing { delta: 0.3, alpha: -1.0, beta: 1.0, gamma: g, omega: 1.2 };
    let mut sh = shooter(256);
    let x0 = start(&mut sh, &sys(0.2), Vector::<2>::new(1.0, 0.0), 300, 1);
    let set = Settings { switch_depth: 2, ..Settings::new(0.2, 0.3, 0.005) };
    let branches = continue_family(&FnFamily(sys), &mut sh, &x0, 0.2, 1, &set).unwrap();
    let pd1 = labelled(&branches[0], Label::PeriodDoubling);
    assert_eq!(pd1.len(), 1, "{:?}", pd1.iter().map(|p| p.p).collect::<Vec<_>>());
    let g1 = pd1[0].p;
    let mu = pd1[0].critical();
    assert!((mu.re + 1.0).abs() < 1e-6 && mu.im.abs() < 1e-9, "{mu}");
    let two = branches.iter().find(|b| b.period == 2 && b.parent == Some(0)).expect("period 2");
    assert_eq!(two.points[0].label, Some(Label::BranchPoint));
    assert!((two.points[0].p - g1).abs() < 1e-12);
    let pd2 = labelled(two, Label::PeriodDoubling);
    assert_eq!(pd2.len(), 1, "{:?}", pd2.iter().map(|p| p.p).collect::<Vec<_>>());
    let g2 = pd2[0].p;
    assert!(g1 > 0.2 && g1 < 0.28 && g2 > 0.285 && g2 < 0.29, "{g1} {g2}");
    assert!(branches.iter().any(|b| b.period == 4 && b.parent == Some(two.id)));

    // Brute force on either side.
    let cfg = ResponseConfig {
        probe: 0,
        probe_rate: 1,
        transient_periods: 1500,
        record_periods: 64,
        ..Default::default()
    };
    let rk = Rk4Config::default();
    let class = |g: f64| {
        let (mut p, mut t) = (Rk4::<2>::new(rk), Rk4::<4>::new(rk));
        run_response(&sys(g), &mut p, &mut t, &Vector::<2>::new(1.0, 0.0), &cfg)
    };
    assert_eq!(class(g1 - 0.01).class.as_str(), "period-1");
    let r = class(g1 + 0.01);
    assert_eq!(r.class.as_str(), "period-2");
    // The stable period-2 branch point nearest g1 + 0.01 is the brute-force orbit.
    let near = two
        .points
        .iter()
        .filter(|p| p.stable)
        .min_by(|a, b| (a.p - g1 - 0.01).abs().total_cmp(&(b.p - g1 - 0.01).abs()));
    let near = near.unwrap();
    let mut sh2 = shooter(256);
    let exact = sh2.newton(&sys(g1 + 0.01), &near.x, 2, 1e-12, 20).unwrap().0;
    let d = r.poincare.iter().map(|q| (q - exact).norm()).fold(f64::INFINITY, f64::min);
    assert!(d < 1e-6, "brute-force period-2 point {d:e} from the branch's");
    assert_eq!(class(g2 - 0.002).class.as_str(), "period-2");
}

/// The default face gear's period-2 branch born at the subcritical period doubling near
/// ω_h = 1.1577 runs (through its folds) to the period doubling near 1.5110, where it crosses
/// the period-1 branch again: it ends there ("rejoined"), and that doubling starts no second
/// period-2 branch (it would be the same one, reversed).
#[test]
fn a_switched_branch_ends_where_it_rejoins_its_parent_and_starts_no_duplicate() {
    use crate::model::FaceGear;
    use crate::Params;
    let params = Params::default();
    let sys = |w: f64| FaceGear::new(&params, w).unwrap();
    let cfg = Rk4Config { steps_per_period: 128, ..Rk4Config::default() };
    let mut sh: Shooter<Rk4<12>, Rk4<24>> = Shooter::new(Rk4::new(cfg), Rk4::new(cfg));
    let s0 = sys(1.14);
    let x = sh.map(&s0, &s0.static_equilibrium(), 300).unwrap();
    let x0 = sh.newton(&s0, &x, 1, 1e-11, 30).unwrap().0;
    let set = Settings { switch_depth: 1, ..Settings::new(1.14, 1.53, 0.005) };
    let branches = continue_family(&FnFamily(sys), &mut sh, &x0, 1.14, 1, &set).unwrap();
    let pd: Vec<f64> = labelled(&branches[0], Label::PeriodDoubling).iter().map(|p| p.p).collect();
    assert_eq!(pd.len(), 2, "{pd:?}");
    assert!((pd[0] - 1.1577).abs() < 1e-3 && (pd[1] - 1.5110).abs() < 1e-3, "{pd:?}");
    assert_eq!(
        branches.len(),
        2,
        "one period-2 branch: {:?}",
        branches.iter().map(|b| (b.period, b.points.len())).collect::<Vec<_>>()
    );
    let two = &branches[1];
    assert_eq!((two.period, two.parent), (2, Some(0)));
    assert!((two.points[0].p - pd[0]).abs() < 1e-12);
    let last = two.points.last().unwrap();
    assert_eq!(last.label, Some(Label::End));
    let msg = last.message.as_deref().unwrap_or("");
    assert!(
        msg.starts_with("rejoined a period-1 branch at its period doubling, p = 1.51"),
        "{msg}"
    );
    // It ends at the doubling itself, where its parameter turns (a pitchfork of P²): that turn
    // is the doubling seen from the period-2 branch, no fold (one was written there before).
    assert!((last.p - pd[1]).abs() < 1e-6, "ends at {} , the doubling is at {}", last.p, pd[1]);
    let folds: Vec<f64> = labelled(two, Label::Fold).iter().map(|p| p.p).collect();
    assert!(
        folds.iter().all(|f| (f - pd[1]).abs() > 1e-4 && (f - pd[0]).abs() > 1e-4),
        "{folds:?}"
    );
    assert!(two.points.len() < 1000, "{} points", two.points.len());
}

/// Two Neimark–Sacker points 0.02 apart, inside what would be one step: the forced linear
/// oscillator `x'' + 2ζ(p) x' + x = cos(0.7 t)` with the damping `ζ(p) = (p − c)² − w²`
/// negative in a narrow window. Its multipliers are `exp((−ζ ± i√(1 − ζ²)) T)`, `T = 2π/0.7`,
/// a complex pair (phase ≈ 2.69) of modulus `exp(−ζ T)`: it leaves the circle at `p = c − w`
/// and comes back at `c + w` (closed form), its modulus peaking at only `exp(w² T)` = 1.0009
/// between. With steps grown to `step_max` = 0.1 both crossings fall in one step and the test
/// function has the same sign at its ends (no point found without the step guard); the guard
/// keeps the steps short of them.
#[test]
fn a_close_pair_of_neimark_sacker_points_is_not_stepped_over() {
    let (c, w) = (0.66, 0.01);
    let sys =
        move |p: f64| LinearOscillator { zeta: (p - c).powi(2) - w * w, force: 1.0, omega: 0.7 };
    let mut sh = shooter(512);
    let x0 = sh.newton(&sys(0.3), &Vector::<2>::zeros(), 1, 1e-12, 10).unwrap().0;
    let set = Settings { switch_depth: 0, ..Settings::new(0.3, 0.9, 0.01) };
    let branches = continue_family(&FnFamily(sys), &mut sh, &x0, 0.3, 1, &set).unwrap();
    let b = &branches[0];
    let ns: Vec<f64> = labelled(b, Label::NeimarkSacker).iter().map(|p| p.p).collect();
    let path: Vec<String> =
        b.points.iter().map(|p| format!("{:.4}:{:.5}", p.p, p.critical().norm())).collect();
    assert_eq!(ns.len(), 2, "{ns:?}, expected {} and {}; points {path:?}", c - w, c + w);
    for (p, exact) in ns.iter().zip([c - w, c + w]) {
        assert!((p - exact).abs() < 1e-6, "Neimark-Sacker at {p}, closed form {exact}");
    }
    for p in labelled(b, Label::NeimarkSacker) {
        assert!((p.critical().norm() - 1.0).abs() < 1e-7, "{:?}", p.critical());
    }
    // Stable outside the window, unstable inside.
    for p in b.points.iter().filter(|p| p.label.is_none()) {
        assert_eq!(p.stable, (p.p - c).abs() > w, "p = {}", p.p);
    }
    // The guard's price: a few points around the window, not a fine grid over the range.
    assert!(b.points.len() < 40, "{} points", b.points.len());
}

/// The forced linear oscillator with a clearance on `x` at `b`, the amplitude there at
/// `omega = 0.8` (closed form), and no system at all for `p` inside `hole` (a run that fails).
struct Holed {
    b: f64,
    hole: (f64, f64),
}

impl Family<2> for Holed {
    type System = LinearOscillator;
    fn system(&self, p: f64) -> Result<LinearOscillator, String> {
        if p > self.hole.0 && p < self.hole.1 {
            return Err(format!("no system at {p}"));
        }
        Ok(LinearOscillator { zeta: 0.05, force: 1.0, omega: p })
    }
    fn clearance(&self, _p: f64) -> Option<Clearance> {
        Some(Clearance { pos: 0, vel: 1, b: self.b })
    }
}

fn amplitude(w: f64) -> f64 {
    let (re, im) = (1.0 - w * w, 2.0 * 0.05 * w);
    1.0 / (re * re + im * im).sqrt()
}

/// A grazing of the linear oscillator: its amplitude reaches `b` at ω = 0.8 (closed form). It is
/// located there, with `λ_max = b` to the bracket's accuracy. With no system near 0.8 (every
/// trial of the search there fails) the sign change is not dropped: it is one `unresolved`
/// point whose message gives the bracket around 0.8, the test function and the reason.
#[test]
fn a_grazing_is_located_to_its_tolerance_or_written_unresolved_with_its_bracket() {
    let b = amplitude(0.8);
    let mut sh = shooter(512);
    let set = Settings { switch_depth: 0, ..Settings::new(0.5, 0.9, 0.02) };
    let x0 = {
        let sys = LinearOscillator { zeta: 0.05, force: 1.0, omega: 0.5 };
        sh.newton(&sys, &Vector::<2>::zeros(), 1, 1e-12, 10).unwrap().0
    };
    let whole = Holed { b, hole: (0.0, 0.0) };
    let branches = continue_family(&whole, &mut sh, &x0, 0.5, 1, &set).unwrap();
    // The orbit is symmetric: λ_max = b and λ_min = −b at the same ω.
    let g = labelled(&branches[0], Label::Grazing);
    assert_eq!(g.len(), 2, "{:?}", g.iter().map(|p| (p.p, &p.message)).collect::<Vec<_>>());
    for (which, edge) in [("lam_max = b", b), ("lam_min = -b", -b)] {
        let p = g.iter().find(|p| p.message.as_deref().unwrap().contains(which)).expect(which);
        let o = p.orbit.unwrap();
        let lam = if edge > 0.0 { o.lam_max } else { o.lam_min };
        assert!((p.p - 0.8).abs() < 1e-6, "grazing at {}, closed form 0.8", p.p);
        assert!((lam - edge).abs() < 1e-9, "{which}: off by {:e}", lam - edge);
        let msg = p.message.as_deref().unwrap();
        assert!(msg.starts_with(&format!("located grazing {which}: arclength bracket")), "{msg}");
    }
    assert!(labelled(&branches[0], Label::Unresolved).is_empty());

    let holed = Holed { b, hole: (0.8 - 2e-4, 0.8 + 2e-4) };
    let branches = continue_family(&holed, &mut sh, &x0, 0.5, 1, &set).unwrap();
    let br = &branches[0];
    assert!(labelled(br, Label::Grazing).is_empty());
    let u = labelled(br, Label::Unresolved);
    assert_eq!(u.len(), 2, "{:?}", br.points.iter().map(|p| (p.p, p.label)).collect::<Vec<_>>());
    for which in ["lam_max = b", "lam_min = -b"] {
        let u = u.iter().find(|p| p.message.as_deref().unwrap().contains(which)).expect(which);
        let msg = u.message.as_deref().unwrap();
        assert!(msg.starts_with(&format!("unresolved grazing {which}: ")), "{msg}");
        assert!(msg.contains("no system at"), "{msg}");
        // The bracket: "between omega = LO and HI", around 0.8, outside the hole.
        let nums: Vec<f64> = msg
            .split("omega = ")
            .nth(1)
            .unwrap()
            .split(" and ")
            .take(2)
            .map(|t| t.split_whitespace().next().unwrap().parse().unwrap())
            .collect();
        let (lo, hi) = (nums[0], nums[1]);
        assert!(lo <= 0.8 - 2e-4 && hi >= 0.8 + 2e-4 && hi - lo < 0.05, "{msg}");
        assert!((u.p - lo).abs() < 1e-9 || (u.p - hi).abs() < 1e-9, "{} {msg}", u.p);
    }
    // The branch goes on past it to the end of the range.
    let last = br.points.last().unwrap();
    assert_eq!((last.label, last.p), (Some(Label::End), 0.9));
}

/// At a special point the multiplier columns hold the multiplier its label is about, not the
/// largest: a period doubling on an unstable branch (largest 1.538), a fold (largest −1.079),
/// a Neimark–Sacker pair inside a larger real multiplier; elsewhere the largest.
#[test]
fn the_critical_multiplier_of_a_special_point_is_the_one_its_label_is_about() {
    let c = |re: f64, im: f64| Complex::new(re, im);
    let point = |label, multipliers: Vec<Complex<f64>>| Point::<2> {
        p: 1.0,
        x: Vector::<2>::zeros(),
        multipliers,
        stable: false,
        orbit: None,
        label,
        message: None,
    };
    let pd = point(Some(Label::PeriodDoubling), vec![c(1.538, 0.0), c(-1.0, 0.0), c(0.2, 0.0)]);
    assert_eq!(pd.critical(), c(-1.0, 0.0));
    let fold = point(Some(Label::Fold), vec![c(-1.079, 0.0), c(1.0, 0.0)]);
    assert_eq!(fold.critical(), c(1.0, 0.0));
    let ns = point(Some(Label::NeimarkSacker), vec![c(-1.3, 0.0), c(0.6, -0.8), c(0.6, 0.8)]);
    assert_eq!(ns.critical(), c(0.6, 0.8));
    let plain = point(None, vec![c(1.538, 0.0), c(-1.0, 0.0)]);
    assert_eq!(plain.critical(), c(1.538, 0.0));
}

/// A branch that comes back onto its own points is recognised: a point on the chord between
/// two earlier points (within a tenth of their distance) is found, one beside it is not.
#[test]
fn a_point_on_an_earlier_chord_of_the_branch_is_found() {
    let pt = |p: f64, x0: f64| Point::<2> {
        p,
        x: Vector::<2>::new(x0, 0.0),
        multipliers: Vec::new(),
        stable: true,
        orbit: None,
        label: None,
        message: None,
    };
    // A circle of 12 points in (x, p).
    let pts: Vec<Point<2>> = (0..12)
        .map(|i| {
            let a = std::f64::consts::TAU * f64::from(i) / 12.0;
            pt(1.0 + 0.1 * a.cos(), 0.1 * a.sin())
        })
        .collect();
    let mid = |i: usize| ((pts[i].x + pts[i + 1].x) * 0.5, 0.5 * (pts[i].p + pts[i + 1].p));
    let (x, p) = mid(2);
    assert_eq!(arclength::on_chord(&x, p, &pts), Some(2));
    // Half a chord length off the circle: not on it.
    let off = Vector::<2>::new(x[0] * 1.3, x[1] * 1.3);
    assert_eq!(arclength::on_chord(&off, p, &pts), None);
}
