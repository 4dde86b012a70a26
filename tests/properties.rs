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
