//! The reference regimes (`tests/data/reference/regimes_default.json`, an independent RK4 code
//! at 256 steps per period, 1000 periods discarded, from the static equilibrium): their
//! spectral lines at all four operating points, and their quasi-periodic (ω_h = 1.95) and
//! chaotic (2.05) section points, against `facegear response` run with the reference's
//! protocol (RK4 at 256 steps per period, 1000 transient periods; 256 recorded periods for the
//! spectrum, so that both spectra have the same bins, k/256 of ω_h; 300 for the section points,
//! as many as the reference kept).

use crate::common::{reference, run, stderr, stdout};

/// `facegear response --json` at `omega` with the reference's protocol and `record` periods.
fn response(omega: &str, record: &str) -> serde_json::Value {
    let args = ["response", "--json", "--omega", omega, "--solver", "rk4", "--transient", "1000"];
    let mut all = args.to_vec();
    all.extend(["--record", record]);
    let o = run(&all);
    assert!(o.status.success(), "{all:?}: {}", stderr(&o));
    serde_json::from_str(&stdout(&o)).expect("one JSON object")
}

/// Pairs of numbers from a JSON array of two-element arrays.
fn pairs(v: &serde_json::Value) -> Vec<(f64, f64)> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .collect()
}

/// The line at frequency `f` (f/ω_h) on the same bin: both spectra have bins k/256 of ω_h, and
/// the reference gives its frequencies to 4 decimals (so to 5e-5; bins are 3.9e-3 apart).
fn line_at(lines: &[(f64, f64)], f: f64) -> Option<f64> {
    lines.iter().find(|l| (l.0 - f).abs() <= 1e-4).map(|l| l.1)
}

/// Periodic and quasi-periodic motion: every reference line of at least 0.2 % of the largest is
/// an engine line on the same bin, its amplitude within 5e-4 of the largest line. Why 5e-4: the
/// reference RK4 has no kink handling and is good to ~5e-5 of the orbit's extent (its section
/// points against ours, tests/response.rs); the lines measured here differ by at most 2.4e-4 of
/// the largest (1.95's weak line at 0.531). Below 0.2 % the engine lists no line (1.03's
/// harmonics 6–8 are 5e-4 of the largest). Chaotic motion (2.05): its spectrum is broadband and
/// its subharmonic lines change from run to run, so only what is locked to the forcing is
/// compared — the lines at 1 and 2 ω_h within 2 % (measured 0.6 % and 0.2 %: a 256-period
/// average over chaotic motion) — and the strongest subharmonic, at ω_h / 2, is a line of both.
#[test]
fn the_reference_spectral_lines_are_the_engines() {
    let r = reference();
    for omega in ["1.03", "1.22", "1.95", "2.05"] {
        let theirs = pairs(&r["results"][omega]["fft_lines_in_omega_h"]);
        let v = response(omega, "256");
        let ours = pairs(&v["spectrum_lines"]);
        let top = theirs.iter().map(|l| l.1).fold(0.0, f64::max);
        let what = format!("ω_h = {omega} ({})", v["class"]);
        let checked: Vec<&(f64, f64)> = if omega == "2.05" {
            theirs.iter().filter(|l| l.0 == 1.0 || l.0 == 2.0).collect()
        } else {
            theirs.iter().filter(|l| l.1 >= 2e-3 * top).collect()
        };
        assert!(checked.len() >= 2, "{what}: {theirs:?}");
        for &&(f, a) in &checked {
            let b = line_at(&ours, f).unwrap_or_else(|| panic!("{what}: no line at {f}: {ours:?}"));
            let tol = if omega == "2.05" { 0.02 * a } else { 5e-4 * top };
            assert!((a - b).abs() <= tol, "{what}: line at {f}: {b} vs the reference's {a}");
        }
        if omega == "2.05" {
            assert!(line_at(&theirs, 0.5).is_some() && line_at(&ours, 0.5).is_some(), "{what}");
        }
        if omega == "1.95" {
            // The torus's own frequency and its mirror about the forcing (f₂ and 1 − f₂) are the
            // two strongest lines after the forcing in both.
            let strong = |l: &[(f64, f64)]| {
                let mut v: Vec<(f64, f64)> = l.iter().filter(|x| x.0 < 1.0).copied().collect();
                v.sort_by(|a, b| b.1.total_cmp(&a.1));
                (v[0].0.min(v[1].0), v[0].0.max(v[1].0))
            };
            let (a, b) = (strong(&theirs), strong(&ours));
            assert!((a.0 - b.0).abs().max((a.1 - b.1).abs()) <= 1e-4, "{what}: {a:?} vs {b:?}");
            assert!((b.0 + b.1 - 1.0).abs() <= 1e-9, "{what}: {b:?} is no mirror pair");
        }
    }
}

/// Distance from `a` to the nearest of `set` in the (λ, λ') plane.
fn nearest(a: (f64, f64), set: &[(f64, f64)]) -> f64 {
    set.iter().map(|b| (a.0 - b.0).hypot(a.1 - b.1)).fold(f64::INFINITY, f64::min)
}

/// The largest distance from a point of `set` to its nearest other point: how finely the set
/// samples its curve or attractor.
fn largest_gap(set: &[(f64, f64)]) -> f64 {
    (0..set.len())
        .map(|i| {
            let others: Vec<(f64, f64)> =
                set.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, p)| *p).collect();
            nearest(set[i], &others)
        })
        .fold(0.0, f64::max)
}

/// The engine's (λ, λ') section points.
fn section(v: &serde_json::Value) -> Vec<(f64, f64)> {
    v["poincare"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[5].as_f64().unwrap(), p[11].as_f64().unwrap()))
        .collect()
}

/// Quasi-periodic motion at 1.95: the two sets of 300 points sample one invariant curve, so
/// every point of each lies within the coarser set's largest gap of the other set (measured:
/// ours → theirs 0.0069, theirs → ours 0.0103, gap 0.0144, on a curve 1.13 wide in λ), and
/// their extremes agree to that gap. A shifted or distorted curve (a wrong torus) is farther.
/// Chaotic motion at 2.05: the points are samples of one attractor, sparse (the reference's
/// largest gap is 0.24 of a 2.9-wide set), so at least 90 % of ours lie within that gap of a
/// reference point (measured 98 %) and the mean λ agrees within three standard errors of a
/// 300-point chaotic average (σ/√(300/16): successive points decorrelate over about 16 periods,
/// 1/(LLE·T) at LLE ≈ 0.02 and T = 2π/2.05; measured difference 0.015, bound 0.53).
#[test]
fn the_reference_quasi_periodic_and_chaotic_section_points_are_the_engines() {
    let r = reference();
    let v = response("1.95", "300");
    assert_eq!(v["class"], "quasi-periodic");
    let (ours, theirs) = (section(&v), pairs(&r["results"]["1.95"]["poincare_lam_dlam"]));
    assert_eq!((ours.len(), theirs.len()), (300, 300));
    let gap = largest_gap(&theirs).max(largest_gap(&ours));
    for (a, b, dir) in [(&ours, &theirs, "ours → theirs"), (&theirs, &ours, "theirs → ours")] {
        let d = a.iter().map(|p| nearest(*p, b)).fold(0.0, f64::max);
        assert!(d <= gap, "1.95: {dir}: a point {d} from the other curve (gap {gap})");
    }
    for coord in [0, 1] {
        let ext = |s: &[(f64, f64)], max: bool| {
            let it = s.iter().map(|p| if coord == 0 { p.0 } else { p.1 });
            if max {
                it.fold(f64::NEG_INFINITY, f64::max)
            } else {
                it.fold(f64::INFINITY, f64::min)
            }
        };
        for max in [false, true] {
            let (a, b) = (ext(&ours, max), ext(&theirs, max));
            assert!((a - b).abs() <= gap, "1.95: extreme of coordinate {coord}: {a} vs {b}");
        }
    }

    let v = response("2.05", "300");
    assert_eq!(v["class"], "chaotic");
    let (ours, theirs) = (section(&v), pairs(&r["results"]["2.05"]["poincare_lam_dlam"]));
    let gap = largest_gap(&theirs);
    let near = ours.iter().filter(|p| nearest(**p, &theirs) <= gap).count();
    assert!(near * 10 >= ours.len() * 9, "2.05: {near} of {} points on the attractor", ours.len());
    let mean = |s: &[(f64, f64)]| s.iter().map(|p| p.0).sum::<f64>() / s.len() as f64;
    let m = mean(&theirs);
    let sd = (theirs.iter().map(|p| (p.0 - m).powi(2)).sum::<f64>() / 300.0).sqrt();
    let se = sd / (300.0f64 / 16.0).sqrt();
    let d = (mean(&ours) - m).abs();
    assert!(
        d <= 3.0 * se,
        "2.05: mean λ {} vs the reference's {m} (3 SE = {})",
        mean(&ours),
        3.0 * se
    );
}
