//! A seeded fuzz-style property test of `facegear response --json` (issue 12): over random legal
//! parameter sets — damping, mean load, backlash (0 included), ω_h log-spaced over [0.01, 10],
//! both backlash laws, every solver — every row is either consistent (a `period-N` class repeats
//! with period N over the recorded section points within the classifier's tolerance; the contact
//! fractions sum to 1; no NaN anywhere) or carries a non-ok status and a message.
//! Short transients keep the whole run well under a minute.

// `!(x <= tol)` and friends are deliberate: a NaN must count as a problem.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::common::{facegear, scratch, stderr, SplitMix64 as Rng};

/// One random legal case: the parameter file's text and the CLI arguments.
struct Case {
    params: String,
    args: Vec<String>,
}

fn case(rng: &mut Rng, i: usize) -> Case {
    let solvers = ["gear", "dp5", "rk4", "rk6", "rk8"];
    let solver = solvers[i % solvers.len()];
    let poly = rng.unit() < 0.5;
    // ω_h log-spaced over [0.01, 10].
    let omega = 10f64.powf(-2.0 + 3.0 * rng.unit());
    let b = if rng.unit() < 0.2 { 0.0 } else { 0.5 + 4.0 * rng.unit() };
    let zeta_m = 0.02 + 0.08 * rng.unit();
    let f1m = 0.1 + 1.0 * rng.unit();
    let mut params = format!("zeta_m = {zeta_m}\nf1m = {f1m}\nb = {b}\n");
    if poly {
        params.push_str("backlash = \"poly7\"\n");
    }
    let mut args: Vec<String> =
        ["--omega", &omega.to_string(), "--solver", solver, "--transient", "24", "--record", "16"]
            .iter()
            .map(|s| s.to_string())
            .collect();
    if matches!(solver, "rk4" | "rk6" | "rk8") {
        let spp = *rng.pick(&[64u32, 128, 256]);
        args.extend(["--steps-per-period".to_string(), spp.to_string()]);
    } else {
        args.extend(["--rtol", "1e-7", "--atol", "1e-9"].iter().map(|s| s.to_string()));
    }
    Case { params, args }
}

/// The problems with one `response --json` object (empty when the row is consistent or flagged).
fn problems(v: &serde_json::Value, text: &str) -> Vec<String> {
    let mut p = Vec::new();
    if text.contains("NaN") {
        p.push("a NaN in the JSON".to_string());
    }
    let status = v["status"].as_str().unwrap_or("?");
    if status != "ok" {
        if v["message"].as_str().is_none_or(|m| m.is_empty()) {
            p.push(format!("status {status} without a message"));
        }
        return p;
    }
    match v["contact_fractions"].as_object() {
        Some(f) => {
            let sum: f64 = ["drive", "separation", "back"]
                .iter()
                .map(|k| f.get(*k).and_then(|x| x.as_f64()).unwrap_or(f64::NAN))
                .sum();
            if !((sum - 1.0).abs() < 1e-9) {
                p.push(format!("contact fractions sum to {sum}"));
            }
        }
        None => p.push("an ok row without contact fractions".into()),
    }
    for k in ["lam_min", "lam_max", "lam_rms"] {
        if !v[k].is_f64() {
            p.push(format!("an ok row without {k}"));
        }
    }
    let class = v["class"].as_str().unwrap_or("?");
    if let Some(n) = class.strip_prefix("period-").and_then(|n| n.parse::<usize>().ok()) {
        let pts: Vec<Vec<f64>> = v["poincare"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|x| {
                        x.as_array()
                            .map(|c| c.iter().map(|y| y.as_f64().unwrap_or(f64::NAN)).collect())
                            .unwrap_or_default()
                    })
                    .collect()
            })
            .unwrap_or_default();
        // The classifier's tolerance, as it states it: `rel_tol` (1e-3, docs/model.md) of the
        // scale — the extent of the whole recorded trajectory over all states, never less than
        // the section points' own extent — floored at 1e-12 (1 + max |P|); 30× that when its
        // reason says the period was accepted at the loose tolerance. The stated scale is
        // checked against what the row shows of the trajectory (λ's range, the points' extent).
        let reason = v["evidence"]["reason"].as_str().unwrap_or("");
        let factor = if reason.contains("loose") { 30.0 } else { 1.0 };
        let dims = pts.first().map_or(0, |x| x.len());
        let mut extent = 0.0f64;
        for d in 0..dims {
            let (lo, hi) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                (lo.min(x[d]), hi.max(x[d]))
            });
            extent = extent.max(hi - lo);
        }
        let size = pts.iter().flatten().fold(0.0f64, |m, y| m.max(y.abs()));
        let scale = v["evidence"]["section_scale"].as_f64().unwrap_or(f64::NAN);
        let stated = v["evidence"]["section_tolerance"].as_f64().unwrap_or(f64::NAN);
        let lam_range =
            v["lam_max"].as_f64().unwrap_or(f64::NAN) - v["lam_min"].as_f64().unwrap_or(f64::NAN);
        let expected = (1e-3 * scale.max(extent)).max(1e-12 * (1.0 + size));
        if !(scale >= lam_range * (1.0 - 1e-9)) {
            p.push(format!("section scale {scale:e} below the recorded λ range {lam_range:e}"));
        }
        if !((stated - expected).abs() <= 1e-9 * expected) {
            p.push(format!("stated section tolerance {stated:e}, rule gives {expected:e}"));
        }
        let tol = factor * stated * (1.0 + 1e-9);
        let worst = (0..pts.len().saturating_sub(n))
            .flat_map(|k| (0..dims).map(move |d| (k, d)))
            .map(|(k, d)| (pts[k + n][d] - pts[k][d]).abs())
            .fold(0.0f64, f64::max);
        if pts.len() < 2 * n {
            p.push(format!("{class} from {} points", pts.len()));
        } else if worst > tol {
            p.push(format!(
                "{class} but points {n} apart differ by {worst:.3e} > tolerance {tol:.3e} ({reason})"
            ));
        }
    }
    p
}

#[test]
fn random_legal_parameter_sets_give_consistent_or_flagged_rows() {
    let dir = scratch("properties");
    let mut rng = Rng(0x5EED_F00D_2026_0012);
    let mut failures = Vec::new();
    let cases = 40;
    let mut ok = 0;
    for i in 0..cases {
        let c = case(&mut rng, i);
        let file = dir.join(format!("p{i}.toml"));
        std::fs::write(&file, &c.params).unwrap();
        let o = facegear()
            .args(["response", "--json", "--params", file.to_str().unwrap()])
            .args(&c.args)
            .output()
            .unwrap();
        let what = format!("case {i}: {} {}", c.params.replace('\n', "; "), c.args.join(" "));
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        if o.status.code() != Some(0) {
            failures.push(format!("{what}: exit {:?}: {}", o.status.code(), stderr(&o).trim()));
            continue;
        }
        let v: serde_json::Value = match serde_json::from_str(&text) {
            Ok(v) => v,
            Err(e) => {
                failures.push(format!("{what}: not JSON ({e})"));
                continue;
            }
        };
        ok += usize::from(v["status"] == "ok");
        for p in problems(&v, &text) {
            failures.push(format!("{what}: {p} [class {}, status {}]", v["class"], v["status"]));
        }
    }
    assert!(
        failures.is_empty(),
        "{} problem(s) over {cases} random cases:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // A flagged row passes the checks above, so without a floor a run whose every row failed
    // with a message would pass. Every case here is legal and damped (ζ_m ≥ 0.02, no
    // divergence is expected), so a non-ok row is a solver or budget failure: the 40 seeded
    // cases gave 40 ok rows; the floor of 90 % leaves room for a few legitimately hard cases
    // (an adaptive solver at ω_h ≈ 0.01 over its step budget) and fails a wholesale failure.
    assert!(ok * 10 >= cases * 9, "only {ok} of {cases} random legal cases gave an ok row");
}

/// The summary rows of a dataset as `column → value` maps (through `facegear export --csv`).
fn summary_rows(dir: &std::path::Path) -> Vec<std::collections::HashMap<String, String>> {
    let csv = dir.with_extension("csv");
    let o = facegear()
        .args(["export", dir.to_str().unwrap(), "--csv", csv.to_str().unwrap()])
        .output()
        .expect("spawn facegear");
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(csv.join("summary.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines.map(|l| head.iter().cloned().zip(l.split(',').map(String::from)).collect()).collect()
}

/// A chain of the default pair at half backlash `b` and damping `zeta_m` over `omega`, with
/// `sweeps/frequency-response.toml`'s solver and analysis but the exponent on (without it a
/// 32-period window's chaotic / quasi-periodic call rests on the spectrum alone, and a settled
/// `chaotic` row with a broadband fraction of 2.7e-3 — threshold 2e-3 — and K = 0.19 was
/// quasi-periodic four times longer: ω_h 2.0212, b 2.5, ζ 0.045), `scale` times its transient.
fn chain_file(omega: &[f64], direction: &str, b: f64, zeta_m: f64, scale: u32) -> String {
    let list: Vec<String> = omega.iter().map(|w| format!("{w:.6}")).collect();
    format!(
        "name = \"chain\"
[grid]
omega = [{}]
direction = \"{direction}\"
backlash = [{b}]
zeta_m = [{zeta_m}]
[solver]
method = \"rk4\"
steps_per_period = 128
[analysis]
transient_periods = {}
max_transient_periods = {}
record_periods = 32
[plan]
segment_length = 1000
",
        list.join(", "),
        150 * scale,
        1500 * scale
    )
}

fn sweep_dir(file: &std::path::Path, out: &std::path::Path) {
    let o = facegear()
        .args(["sweep", file.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .expect("spawn facegear");
    assert!(o.status.success(), "{}", stderr(&o));
}

fn bifurcation_rows(dir: &std::path::Path) -> Vec<serde_json::Value> {
    let o = facegear().args(["bifurcations", dir.to_str().unwrap(), "--json"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap().as_array().unwrap().clone()
}

/// issue 28 must-show: seeded random short up and down chains across the default pair's known
/// bifurcations in 0.5–2.5 (the doublings 1.1577, 2.0195, 2.1818, 2.3361, 2.4327, the folds
/// 1.1795, 1.2074, 2.3332; the first chain is the down chain 2.35 – 2.33 across the subcritical
/// one), at the default half backlash and damping and at two others. Every
/// row names the grid's swept keys; every located row's type agrees with the multiplier of the
/// chain's own orbit at the point (−1 flip, +1 fold, |μ| = 1 pair; none for other types); a
/// doubling seen from the doubled orbit is where that orbit ends (a chain from the from-job to
/// just past the point is no longer on it); and every `settled` row has the class of a run
/// four times longer.
#[test]
fn bifurcation_rows_agree_with_the_from_orbit_and_settled_rows_with_a_longer_run() {
    let dir = scratch("bifurcation-property");
    let mut rng = Rng(0x5EED_0028);
    let centres = [1.1577, 1.1795, 1.2074, 2.0195, 2.1818, 2.3332, 2.3361, 2.4327];
    let pairs = [(2.893238129686217, 0.054293647245762265), (2.5, 0.045), (3.2, 0.065)];
    let mut located = 0;
    for case in 0..6 {
        let centre = *rng.pick(&centres);
        let (b, zeta) = if case < 3 { pairs[0] } else { *rng.pick(&pairs[1..]) };
        let step = 0.004 + 0.006 * rng.unit();
        let start = centre - step * (0.5 + rng.unit());
        let mut omega: Vec<f64> = (0..3).map(|i| start + step * f64::from(i)).collect();
        let mut direction = if rng.unit() < 0.5 { "up" } else { "down" };
        if case == 0 {
            // The chain: the period-2 branch past the subcritical doubling to its fold.
            (omega, direction) = (vec![2.33, 2.34, 2.35], "down");
        }
        let what = format!("case {case}: {direction} {omega:?} b {b} zeta_m {zeta}");
        let file = dir.join(format!("c{case}.toml"));
        std::fs::write(&file, chain_file(&omega, direction, b, zeta, 1)).unwrap();
        let out = dir.join(format!("c{case}"));
        sweep_dir(&file, &out);
        let rows = summary_rows(&out);
        for r in bifurcation_rows(&out) {
            assert!(r["zeta_m"].as_f64() == Some(zeta), "{what}: the row names zeta_m: {r}");
            let (mu_re, mu_im) = (r["mu_re"].as_f64(), r["mu_im"].as_f64().unwrap_or(0.0));
            let kind = r["type"].as_str().unwrap();
            if r["trials"].as_u64() == Some(0) || kind == "unresolved" {
                continue;
            }
            located += 1;
            match (kind, mu_re) {
                ("period-doubling", Some(m)) => assert!((m + 1.0).abs() <= 0.05, "{what}: {r}"),
                ("fold", Some(m)) => assert!(m >= 0.9 && mu_im == 0.0, "{what}: {r}"),
                ("neimark-sacker", Some(m)) => {
                    assert!((m.hypot(mu_im) - 1.0).abs() <= 1e-3 && mu_im != 0.0, "{what}: {r}")
                }
                ("period-doubling" | "fold" | "neimark-sacker", None) => {
                    panic!("{what}: a located {kind} without its multiplier: {r}")
                }
                (_, m) => assert!(m.is_none(), "{what}: no critical multiplier for {kind}: {r}"),
            }
            let (from_n, to_n) = (r["from_period"].as_u64().unwrap(), r["to_period"].as_u64());
            if kind == "period-doubling" && Some(from_n) == to_n.map(|n| 2 * n) {
                // The doubled orbit ends at the point: just past it the chain is off it.
                let job = |id: &serde_json::Value| {
                    rows.iter()
                        .find(|s| s["job_id"].parse::<u64>().ok() == id.as_u64())
                        .expect("job")
                        .clone()
                };
                let (from, to) = (job(&r["job_from"]), job(&r["job_to"]));
                let w: f64 = r["omega"].as_f64().unwrap();
                let w_from: f64 = from["omega"].parse().unwrap();
                let w_to: f64 = to["omega"].parse().unwrap();
                let past = w + 0.05 * (w_to - w_from);
                let check = dir.join(format!("c{case}-past.toml"));
                std::fs::write(&check, chain_file(&[w_from, past], direction, b, zeta, 1)).unwrap();
                let check_out = dir.join(format!("c{case}-past"));
                sweep_dir(&check, &check_out);
                let after = summary_rows(&check_out);
                let p = after.iter().find(|s| s["omega"].parse::<f64>().unwrap() != w_from);
                let p = p.expect("the job past the point");
                let pp = |s: &std::collections::HashMap<String, String>| -> f64 {
                    s["lam_pp"].parse().unwrap_or(f64::NAN)
                };
                let still_on = p["class"] == from["class"]
                    && p["settled"] == "true"
                    && (pp(p) - pp(&to)).abs() > 0.1 * pp(p).max(pp(&to));
                assert!(!still_on, "{what}: the from-orbit persists past the doubling {r}: {p:?}");
            }
        }
        // Settled rows against a run four times longer.
        let long_file = dir.join(format!("c{case}-long.toml"));
        std::fs::write(&long_file, chain_file(&omega, direction, b, zeta, 4)).unwrap();
        let long = dir.join(format!("c{case}-long"));
        sweep_dir(&long_file, &long);
        let long_rows = summary_rows(&long);
        for r in rows.iter().filter(|r| r["settled"] == "true") {
            let l = long_rows.iter().find(|l| l["job_id"] == r["job_id"]).expect("same job");
            // The one call a settled window leaves open: chaotic or quasi-periodic with its
            // exponent within 3 errors of zero (the classifier's `WithinError`, settled once 4
            // windows are pooled, flagged; 2.0151 at b 2.5, ζ 0.045: +0.021 ± 0.010 chaotic by
            // its broadband spectrum, +0.018 ± 0.011 quasi-periodic four times longer).
            let num = |k: &str| r[k].parse::<f64>().ok();
            let open =
                matches!((num("lle"), num("lle_err")), (Some(x), Some(e)) if x.abs() <= 3.0 * e);
            let irregular = |c: &str| c == "chaotic" || c == "quasi-periodic";
            if open && irregular(&r["class"]) && irregular(&l["class"]) {
                continue;
            }
            assert_eq!(r["class"], l["class"], "{what}: settled row vs 4x longer: {r:?} {l:?}");
        }
    }
    assert!(located >= 3, "the chains located too few changes ({located}) to test anything");
}
