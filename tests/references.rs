//! The engine against an independent second implementation of the face-gear model:
//! `tests/reference/facegear_ref.py` (Python + SciPy, no code shared with the engine: DOP853 at
//! rtol = atol = 1e-12 with terminal events on λ = ±b, Newton shooting on the stroboscopic map
//! with the monodromy from the variational equations, pseudo-arclength continuation with its
//! special points refined by the secant on their test functions). Its outputs, with provenance,
//! are `tests/data/reference/independent_default.json` (the default pair) and
//! `independent_second.json` (b = 2.0, ζ_m = 0.07); `tests/reference/README.md` says how to
//! re-run it and what each field is.
//!
//! The engine's located points run its default RK4 at 256 steps per period, so they differ from
//! the reference by that scheme's O(h⁴) error. Measured on the period-1 family (0.5 – 2.5): at
//! most 3.0e-8 in ω_h (the grazings near 0.55, where the period is longest), 3.4e-9 at 1.1577;
//! at 512 steps per period the 8 points of `sweeps/continuation-switch.toml` are 15 – 24x
//! closer (2.1e-10 at 1.1577, the O(h⁴) ratio is 16), so it is the discretisation and not a
//! disagreement of the models. Each bound below is 10x the
//! largest difference measured for its kind (the reference's own error, ~1e-10 in ω_h from its
//! tolerance, is below all of them).

use std::path::Path;

use crate::common::{data, repo, run, scratch, stderr, stdout};
use crate::continuation::read_table;

/// One of the committed reference files, `set` = `default` or `second`.
pub(crate) fn independent(set: &str) -> serde_json::Value {
    let path = data(&format!("reference/independent_{set}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    serde_json::from_str(&text).expect("reference json")
}

/// The reference's special point of `kind` (`flip`, `fold`, `ns`, `graze_p`) on its period-
/// `period` branch nearest `near`, asserted within `radius` and at least 10x nearer than the
/// next one of its kind (two doublings near 0.6405 are 7.7e-4 apart).
pub(crate) fn special(
    set: &str,
    kind: &str,
    period: u64,
    near: f64,
    radius: f64,
) -> serde_json::Value {
    let all = independent(set)["special_points"].as_array().expect("special_points").clone();
    let mut hits: Vec<(f64, serde_json::Value)> = all
        .into_iter()
        .filter(|s| s["kind"] == kind && s["period"].as_u64() == Some(period))
        .map(|s| ((s["omega"].as_f64().unwrap() - near).abs(), s))
        .collect();
    hits.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(
        hits.first().is_some_and(|h| h.0 <= radius),
        "no reference {kind} of period {period} within {radius} of {near}"
    );
    if let Some(next) = hits.get(1) {
        assert!(next.0 > 10.0 * hits[0].0, "two reference {kind}s near {near}: {hits:?}");
    }
    hits.swap_remove(0).1
}

/// The ω_h of [`special`].
pub(crate) fn special_omega(kind: &str, period: u64, near: f64) -> f64 {
    special("default", kind, period, near, 1e-3)["omega"].as_f64().unwrap()
}

/// The square-root law at the reference's fold of period `period` nearest `near`: the real
/// multiplier nearest +1 of an orbit `d` from the fold (in ω_h) is `1 ∓ a √d`; the larger `a` of
/// the two sides (they agree to 2 %).
pub(crate) fn fold_sqrt_coefficient(period: u64, near: f64) -> f64 {
    let law = independent("default")["fold_law"]["folds"].as_array().expect("fold_law").clone();
    let fold = law
        .iter()
        .filter(|f| f["period"].as_u64() == Some(period))
        .min_by(|a, b| {
            let d = |f: &serde_json::Value| (f["omega"].as_f64().unwrap() - near).abs();
            d(a).total_cmp(&d(b))
        })
        .expect("a fold");
    assert!((fold["omega"].as_f64().unwrap() - near).abs() < 1e-3, "{fold}");
    fold["sides"].as_array().unwrap().iter().map(|s| s["a"].as_f64().unwrap()).fold(0.0, f64::max)
}

/// |dμ/dω_h| of the flip multiplier at reference `set`'s doubling of period `period` nearest
/// `near` (the larger of its two sides, `flip_slope` in the reference file).
pub(crate) fn flip_slope(set: &str, period: u64, near: f64) -> f64 {
    let all = independent(set)["flip_slope"]["flips"].as_array().expect("flip_slope").clone();
    let flip = all
        .iter()
        .filter(|f| f["period"].as_u64() == Some(period))
        .min_by(|a, b| {
            let d = |f: &serde_json::Value| (f["omega"].as_f64().unwrap() - near).abs();
            d(a).total_cmp(&d(b))
        })
        .expect("a flip");
    assert!((flip["omega"].as_f64().unwrap() - near).abs() < 1e-3, "{flip}");
    flip["sides"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["slope"].as_f64().unwrap())
        .fold(0.0, f64::max)
}

/// ln|μ|max / (nT) of the reference's orbit at `omega` (the `floquet` entries).
pub(crate) fn floquet_exponent(omega: f64) -> f64 {
    let reference = independent("default");
    let f = reference["floquet"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["omega"].as_f64() == Some(omega))
        .unwrap_or_else(|| panic!("no reference orbit at {omega}"))
        .clone();
    let (re, im) = multiplier(&f, 0);
    let t = 2.0 * std::f64::consts::PI / omega * f["period"].as_f64().unwrap();
    re.hypot(im).ln() / t
}

/// The reference multiplier `i` (ordered by modulus, largest first) of a point, as (re, im).
fn multiplier(point: &serde_json::Value, i: usize) -> (f64, f64) {
    let m = &point["multipliers"][i];
    (m[0].as_f64().unwrap(), m[1].as_f64().unwrap())
}

/// The multiplier of a reference point that the engine writes at a special point of `kind`: the
/// one nearest +1 at a fold, nearest −1 at a flip, the complex one nearest the unit circle at a
/// Neimark–Sacker point, and the largest-modulus one (`multipliers` is sorted by modulus)
/// elsewhere — the rule of the branches table's `mu_re`, `mu_im`.
fn critical_multiplier(point: &serde_json::Value, kind: &str) -> (f64, f64) {
    let n = point["multipliers"].as_array().map_or(0, Vec::len);
    let all = (0..n).map(|i| multiplier(point, i));
    let nearest = |d: &dyn Fn(&(f64, f64)) -> f64| {
        all.clone().min_by(|a, b| d(a).total_cmp(&d(b))).expect("the reference has multipliers")
    };
    match kind {
        "fold" => nearest(&|m| (m.0 - 1.0).hypot(m.1)),
        "flip" => nearest(&|m| (m.0 + 1.0).hypot(m.1)),
        "ns" => nearest(&|m| if m.1 == 0.0 { f64::INFINITY } else { (m.0.hypot(m.1) - 1.0).abs() }),
        _ => multiplier(point, 0),
    }
}

/// The continuation label's reference kind.
fn kind_of(label: &str) -> Option<&'static str> {
    match label {
        "period-doubling" => Some("flip"),
        "fold" => Some("fold"),
        "neimark-sacker" => Some("ns"),
        "grazing" => Some("graze_p"),
        _ => None,
    }
}

/// One labelled special point of a continuation: (label, period, ω_h, the label's critical μ as
/// (re, im), λ_min).
type Special = (String, u64, f64, (f64, f64), f64);

/// `facegear continue FILE`, and every labelled special point of its branches.
fn continued_specials(file: &Path, name: &str) -> Vec<Special> {
    let out = scratch(name).join("out");
    let o = run(&["continue", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "facegear continue {file:?}: {}", stderr(&o));
    read_table(&out.join("branches"), false)
        .into_iter()
        .filter_map(|r| {
            let label = r["label"].s()?.to_string();
            kind_of(&label)?;
            let mu = (r["mu_re"].f(), r["mu_im"].f());
            Some((label, r["period"].u(), r["omega"].f(), mu, r["lam_min"].f()))
        })
        .collect()
}

/// Checks each engine special point against the reference one of its kind and period nearest
/// it: location within `tol_omega`, the label's critical multiplier ([`critical_multiplier`])
/// within `tol_mu` of the reference's, a grazing at λ_min = b. Returns the reference points matched.
fn check_specials(set: &str, specials: &[Special], tol_omega: f64, tol_mu: f64) -> Vec<f64> {
    let b = independent(set)["params"]["b"].as_f64().unwrap();
    let mut matched = Vec::new();
    for (label, period, w, mu, lam_min) in specials {
        let kind = kind_of(label).unwrap();
        let s = special(set, kind, *period, *w, 1e-3);
        let want = s["omega"].as_f64().unwrap();
        let (re, im) = critical_multiplier(&s, kind);
        eprintln!(
            "{label:16} period-{period} engine {w:.10} reference {want:.10} ({:+.2e}); \
             mu {:.9} {:+.9}i vs {re:.9} {im:+.9}i",
            w - want,
            mu.0,
            mu.1
        );
        assert!((w - want).abs() <= tol_omega, "{label} at {w}: the reference's is {want}");
        assert!(
            (mu.0 - re).hypot(mu.1.abs() - im.abs()) <= tol_mu,
            "{label} at {w}: multiplier {mu:?}, the reference's {re} {im}i"
        );
        if kind == "graze_p" {
            // Located on λ_min − b itself, to an arclength bracket ≤ 3.1e-10 (measured
            // |λ_min − b| ≤ 1.4e-10).
            assert!((lam_min - b).abs() <= 1e-9, "grazing at {w}: lam_min {lam_min} vs b {b}");
        }
        matched.push(want);
    }
    matched
}

/// The whole period-1 family over 0.5 – 2.5 (`sweeps/continuation-period1.toml`, RK4 256):
/// every special point of the reference's period-1 branch is found — 5 grazings, 8 period
/// doublings, 6 folds, 6 Neimark–Sacker points — each where the reference has it. Bounds: 3e-7
/// in ω_h (10x the largest RK4-256 shift, 3.0e-8 at the grazings near 0.55); 1.3e-6 on the
/// critical multiplier (10x the largest difference, 1.3e-7 at the grazing 0.5259).
#[test]
fn the_period_1_family_has_the_independent_references_special_points() {
    let specials =
        continued_specials(&repo().join("sweeps/continuation-period1.toml"), "ref-period1");
    assert_all_matched("default", &specials, &check_specials("default", &specials, 3e-7, 1.3e-6));
}

/// Every period-1 special point of reference `set` is one of `matched`, and each once.
fn assert_all_matched(set: &str, specials: &[Special], matched: &[f64]) {
    let reference: Vec<f64> = independent(set)["special_points"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["period"] == 1)
        .map(|s| s["omega"].as_f64().unwrap())
        .collect();
    for w in &reference {
        assert!(
            matched.iter().any(|m| m == w),
            "the reference's special point at {w} has no engine counterpart: {specials:?}"
        );
    }
    assert_eq!(matched.len(), reference.len(), "one engine point per reference point");
}

/// The second parameter set (b = 2.0, ζ_m = 0.07: `tests/data/continuation-second.toml`, the
/// period-1 family over 0.5 – 2.5): every special point of the reference's period-1 branch —
/// 5 grazings, 6 period doublings, 4 folds, 6 Neimark–Sacker points (two of them, 1.84377 and
/// 1.85880, found by the reference's fixed-step scan: its arclength step spanned both) — where
/// the reference has it. Bounds 10x the largest differences measured here: 3e-7 in ω_h (2.9e-8
/// at the grazing 0.5853) and 2.6e-6 on the critical multiplier (2.6e-7 at 0.6484).
#[test]
fn the_second_parameter_sets_family_has_the_independent_references_special_points() {
    let specials = continued_specials(&data("continuation-second.toml"), "ref-second");
    assert_all_matched("second", &specials, &check_specials("second", &specials, 3e-7, 2.6e-6));
}

/// The sweep's locator on the second parameter set: an up chain over 1.14 – 1.19 (the default
/// sweep's step, solver and analysis) locates its first period doubling where the reference
/// has it, 1.1674225164: within the located bracket plus 3.4e-8 (the RK4-256 shift, measured
/// 3.3e-9), its flip multiplier within 1.1 × the reference's slope × that of −1 (measured
/// |μ + 1| = 5.5e-9 against a bound of ~3e-6).
#[test]
fn the_second_sets_first_doubling_is_located_by_the_sweep_where_the_reference_has_it() {
    let dir = scratch("ref-second-pd");
    let file = dir.join("pd.toml");
    let params = data("params/second.json");
    std::fs::write(
        &file,
        format!(
            "name = \"second-pd\"
[model]
params = \"{}\"
[grid]
omega = {{ start = 1.14, stop = 1.19, count = 11 }}
direction = \"up\"
[solver]
method = \"rk4\"
steps_per_period = 256
[analysis]
transient_periods = 300
record_periods = 64
",
            params.display()
        ),
    )
    .unwrap();
    let out = dir.join("out");
    crate::common::sweep_ok(&file, &out, &[]);
    let o = run(&["bifurcations", out.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: Vec<serde_json::Value> = serde_json::from_str(&stdout(&o)).expect("json");
    let pd: Vec<&serde_json::Value> =
        rows.iter().filter(|r| r["type"] == "period-doubling").collect();
    assert_eq!(pd.len(), 1, "{rows:#?}");
    let r = pd[0];
    let (lo, hi, w) =
        (r["lo"].as_f64().unwrap(), r["hi"].as_f64().unwrap(), r["omega"].as_f64().unwrap());
    let want = special("second", "flip", 1, 1.1674, 1e-3)["omega"].as_f64().unwrap();
    let mu = r["mu_re"].as_f64().expect("a multiplier at the located point");
    let bound = 1.1 * flip_slope("second", 1, want) * ((hi - lo) + 3.4e-8);
    eprintln!(
        "second set: doubling at {w:.10} (reference {want:.10}, {:+.1e}, bracket {:.1e}), \
         |mu + 1| {:.1e} (bound {bound:.1e})",
        w - want,
        hi - lo,
        (mu + 1.0).abs()
    );
    assert!(hi - lo <= 1e-6 && lo <= w && w <= hi, "bracket [{lo}, {hi}] around {w}");
    assert!((w - want).abs() <= (hi - lo) + 3.4e-8, "located {w} vs the reference's {want}");
    assert!((mu + 1.0).abs() <= bound, "mu_re {mu}: |mu + 1| above {bound:e}");
}

/// The period-2 offshoot of the first doubling (`sweeps/continuation-switch.toml`, 1.14 –
/// 1.25): the doubling 1.1577264, the folds 1.1573325, 1.2073903, 1.1794793, the
/// Neimark–Sacker pair 1.2012716, 1.2051517 and the period-4 doublings 1.1798814, 1.1889075,
/// each within 3.4e-8 of the reference (10x the largest RK4-256 shift here, 3.35e-9); at a fold
/// or a flip the multiplier of largest modulus is the critical one on this stable-side branch:
/// |μ ∓ 1| ≤ 1e-9 (measured ≤ 1.1e-11: the secant closes the arclength bracket to ≤ 3e-9);
/// the Neimark–Sacker pair within 2e-7 of the reference's (10x the measured 2.2e-8).
#[test]
fn the_period_2_offshoot_has_the_independent_references_special_points() {
    let specials =
        continued_specials(&repo().join("sweeps/continuation-switch.toml"), "ref-switch");
    let matched = check_specials("default", &specials, 3.4e-8, 2e-7);
    assert_eq!(matched.len(), 8, "{specials:?}");
    for (label, _, w, (re, im), _) in &specials {
        let critical = match label.as_str() {
            "period-doubling" => (re + 1.0).abs(),
            "fold" => (re - 1.0).abs(),
            _ => (re.hypot(*im) - 1.0).abs(),
        };
        assert!(critical <= 1e-9, "{label} at {w}: mu {re} {im}i");
    }
}

/// Tolerances of [`settled_orbits_and_their_multipliers_are_the_independent_references`] for
/// one solver setting: (extra response arguments, section points in absolute units, each
/// multiplier, the exponent).
type Setting = (&'static [&'static str], f64, f64, f64);

/// `facegear response` at the source's period-1 and period-2 points (1.03, 1.22, 1000
/// transient periods): the Floquet multipliers of its settled orbit, its exponent
/// ln|μ|max / (nT) and its section points are the reference's Newton orbit. Each bound is 10x
/// the largest difference measured over the two points: with the default Gear solver (rtol
/// 1e-9, the error of the 1000 + 256 periods and of the 1-2 periods of the monodromy) 2.8e-6
/// on a section coordinate, 7.4e-7 on a multiplier and 2.3e-8 on the exponent (measured 2.8e-7,
/// 7.3e-8, 2.3e-9); with DP5 at rtol 1e-12, atol 1e-14 (the reference's own tolerance) 2.9e-10,
/// 1.3e-10 and 8.4e-13 (measured 2.8e-11, 1.3e-11, 8.4e-14): the section points agree to 1e-10.
#[test]
fn settled_orbits_and_their_multipliers_are_the_independent_references() {
    let reference = independent("default");
    let settings: [Setting; 2] = [
        (&[], 2e-6, 3e-7, 7e-9),
        (
            &["--solver", "dp5", "--rtol", "1e-12", "--atol", "1e-14", "--record", "8"],
            2e-10,
            3e-11,
            1e-12,
        ),
    ];
    for (omega, period) in [("1.03", 1u64), ("1.22", 2)] {
        let w: f64 = omega.parse().unwrap();
        let f = reference["floquet"]
            .as_array()
            .unwrap()
            .iter()
            .find(|f| f["omega"].as_f64() == Some(w) && f["period"].as_u64() == Some(period))
            .expect("a reference orbit")
            .clone();
        let section: Vec<Vec<f64>> = f["orbit"]
            .as_array()
            .expect("orbit")
            .iter()
            .map(|p| p.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect())
            .collect();
        assert_eq!(section.len() as u64, period);
        let (r0, j0) = multiplier(&f, 0);
        let lle_ref = r0.hypot(j0).ln() / (2.0 * std::f64::consts::PI / w * period as f64);
        for (extra, tol_x, tol_mu, tol_lle) in settings {
            let mut args = vec!["response", "--json", "--omega", omega];
            args.extend_from_slice(extra);
            let o = run(&args);
            assert!(o.status.success(), "{}", stderr(&o));
            let v: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("json");
            assert_eq!(v["period"].as_u64(), Some(period), "{omega} {extra:?}: {}", v["class"]);
            // Multipliers, both lists by modulus, largest first (a conjugate pair by |Im|).
            let ours: Vec<(f64, f64)> = v["multipliers"]
                .as_array()
                .unwrap()
                .iter()
                .map(|m| (m[0].as_f64().unwrap(), m[1].as_f64().unwrap()))
                .collect();
            assert!(!ours.is_empty(), "{omega}: no multipliers");
            let mut worst_mu: f64 = 0.0;
            for (i, (re, im)) in ours.iter().enumerate() {
                let (r, j) = multiplier(&f, i);
                worst_mu = worst_mu.max((re - r).hypot(im.abs() - j.abs()));
            }
            let lle = v["lle"].as_f64().unwrap();
            // Each recorded point is one of the reference orbit's n points.
            let mut worst_x: f64 = 0.0;
            for p in v["poincare"].as_array().unwrap() {
                let p: Vec<f64> =
                    p.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
                let d = section
                    .iter()
                    .map(|s| s.iter().zip(&p).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max))
                    .fold(f64::MAX, f64::min);
                worst_x = worst_x.max(d);
            }
            eprintln!(
                "{omega} {extra:?}: section within {worst_x:.2e}, {} multipliers within \
                 {worst_mu:.2e}, lle {lle:.14} vs {lle_ref:.14} ({:.1e})",
                ours.len(),
                lle - lle_ref
            );
            assert!(worst_x <= tol_x, "{omega} {extra:?}: section points {worst_x:e} off");
            assert!(worst_mu <= tol_mu, "{omega} {extra:?}: multipliers {ours:?}");
            assert!((lle - lle_ref).abs() <= tol_lle, "{omega} {extra:?}: lle {lle} vs {lle_ref}");
        }
    }
}
