//! `facegear response`: one operating point, against the reference results in `tests/data/`.

use crate::common::{data, reference, reference_points, run, scratch, stderr, stdout};

fn response_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["response", "--json"];
    all.extend_from_slice(args);
    let out = run(&all);
    assert!(out.status.success(), "facegear {all:?} failed: {}", stderr(&out));
    serde_json::from_str(&stdout(&out))
        .unwrap_or_else(|e| panic!("stdout is not one JSON object ({e}): {}", stdout(&out)))
}

/// (λ, λ') of each recorded section point.
fn lam_points(v: &serde_json::Value) -> Vec<(f64, f64)> {
    v["poincare"]
        .as_array()
        .expect("poincare")
        .iter()
        .map(|p| {
            let p = p.as_array().expect("12 states");
            assert_eq!(p.len(), 12);
            (p[5].as_f64().unwrap(), p[11].as_f64().unwrap())
        })
        .collect()
}

/// Largest distance from each of `ours` to the nearest of `theirs`, relative to their extent.
fn set_distance(ours: &[(f64, f64)], theirs: &[(f64, f64)]) -> f64 {
    let extent = theirs.iter().map(|p| p.0).fold(f64::MIN, f64::max)
        - theirs.iter().map(|p| p.0).fold(f64::MAX, f64::min);
    let extent = extent.max(theirs[0].0.abs());
    ours.iter()
        .map(|a| {
            theirs.iter().map(|b| (a.0 - b.0).abs().max((a.1 - b.1).abs())).fold(f64::MAX, f64::min)
        })
        .fold(0.0, f64::max)
        / extent
}

#[test]
fn the_three_solvers_reproduce_the_reference_period_1_and_period_2_points() {
    for (omega, key) in [("1.03", "1.03"), ("1.22", "1.22")] {
        let theirs = reference_points(key);
        for solver in ["gear", "dp5", "rk4"] {
            let v = response_json(&[
                "--omega",
                omega,
                "--solver",
                solver,
                "--transient",
                "1000",
                "--record",
                "16",
            ]);
            for field in [
                "omega", "backlash", "solver", "class", "period", "lle", "contact", "poincare",
                "stats",
            ] {
                assert!(v.get(field).is_some(), "{solver}: missing `{field}`");
            }
            assert_eq!(v["solver"], solver);
            let stats = &v["stats"];
            assert!(
                stats["steps"].as_u64().unwrap() > 0 && stats["rhs_evals"].as_u64().unwrap() > 0
            );
            if solver == "gear" {
                for f in ["jacobians", "lu_factorizations", "rejected"] {
                    assert!(stats.get(f).is_some(), "gear stats lack `{f}`");
                }
            }
            let ours = lam_points(&v);
            assert_eq!(ours.len(), 16);
            // The reference RK4 has no kink handling: it is itself good to ~5e-5 of the extent.
            let d = set_distance(&ours, &theirs);
            assert!(d < 2e-4, "ω_h = {omega}, {solver}: distance to reference {d:e}");
        }
    }
}

/// The source's four points with its protocol (1000 + 256 periods). At 2.05 the chaos is a long
/// transient (mean lifetime ≈ 2·10⁴ periods) ending on a period-30 orbit (results/README.md):
/// ≈ 6 % of runs are captured within this protocol, so a rounding-level change to a solver can
/// turn this point period-30 — a finding about the point, to be checked with
/// `examples/transient_chaos.rs`, not a reason to move it.
#[test]
fn the_four_regimes_of_the_source() {
    let r = reference();
    for (omega, class) in [
        ("1.03", "period-1"),
        ("1.22", "period-2"),
        ("1.95", "quasi-periodic"),
        ("2.05", "chaotic"),
    ] {
        for solver in ["gear", "rk4"] {
            let v = response_json(&["--omega", omega, "--solver", solver]);
            assert_eq!(v["class"], class, "ω_h = {omega} with {solver}: {}", v["class"]);
            let lle = v["lle"].as_f64().unwrap();
            let want = r["results"][omega]["lle"].as_f64().unwrap();
            let err = v["lle_err"].as_f64();
            eprintln!("{omega} {solver}: lle {lle} ± {err:?} (reference {want})");
            match class {
                // Both are 256- and 300-period Benettin estimates of one exponent: their
                // difference has about √2 × the engine's standard error `lle_err`; two of
                // those (measured 1.6 and 0.6 of them for rk4 and gear).
                "chaotic" => {
                    let e = err.expect("a block standard error");
                    assert!(
                        (lle - want).abs() <= 2.0 * std::f64::consts::SQRT_2 * e,
                        "{omega} {solver}: lle {lle} ± {e} vs {want}"
                    );
                }
                // On a torus the exponent is 0: within two standard errors of it, and the
                // estimate is that precise (measured lle_err 1.6e-3 over 256 periods).
                "quasi-periodic" => {
                    let e = err.expect("a block standard error");
                    assert!(lle.abs() <= 2.0 * e && e <= 2e-3, "{omega} {solver}: lle {lle} ± {e}");
                }
                // A settled periodic orbit's exponent is ln|μ|max / (nT) of its Floquet
                // multipliers: the independent reference's (Newton on the DOP853 monodromy)
                // within 1e-7 (the engine's Floquet exponent: rtol 1e-9 over one or two
                // periods; measured 5e-13 at 1.03). The old bound, 10 % of the RK4
                // reference's Benettin value, passed a 0.6 % error of that value at 1.22.
                _ => {
                    let floquet = crate::references::floquet_exponent(omega.parse().unwrap());
                    assert!(
                        (lle - floquet).abs() <= 1e-7,
                        "{omega} {solver}: lle {lle} vs the Floquet exponent {floquet}"
                    );
                }
            }
        }
    }
}

#[test]
fn max_step_gives_the_same_regimes_with_fewer_steps() {
    // h ≤ 0.05 in τ: 104 steps per period at ω_h = 1.22 instead of the default 256 (the 64
    // samples per period interpolated between grid points), and the same period-2 orbit to 1e-6
    // of its extent.
    let fine = response_json(&[
        "--omega",
        "1.22",
        "--solver",
        "rk4",
        "--transient",
        "300",
        "--record",
        "64",
    ]);
    let coarse = response_json(&[
        "--omega",
        "1.22",
        "--solver",
        "rk4",
        "--transient",
        "300",
        "--record",
        "64",
        "--max-step",
        "0.05",
    ]);
    assert_eq!(coarse["class"], "period-2");
    assert_eq!(coarse["settings"]["max_step"], 0.05);
    let steps = |v: &serde_json::Value| v["stats"]["steps"].as_u64().unwrap();
    let ratio = steps(&fine) as f64 / steps(&coarse) as f64;
    assert!((ratio - 256.0 / 104.0).abs() < 0.03, "steps {} vs {}", steps(&fine), steps(&coarse));
    let (a, b) = (lam_points(&fine), lam_points(&coarse));
    let extent = fine["lam_max"].as_f64().unwrap() - fine["lam_min"].as_f64().unwrap();
    let d = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x.0 - y.0).abs().max((x.1 - y.1).abs()))
        .fold(0.0f64, f64::max);
    assert!(d < 1e-6 * extent, "section points differ by {d:e}");
}

#[test]
fn higher_order_schemes_give_the_same_orbit_with_far_fewer_steps() {
    // rk6 at h ≤ 0.15 and rk8 at h ≤ 0.4 (35 and 13 steps per period at ω_h = 1.22, against
    // rk4's 256) land on the same period-2 orbit to 1e-6 of its extent: the higher orders and
    // the refined crossings keep the accuracy of the long steps.
    let args = ["--omega", "1.22", "--transient", "300", "--record", "64"];
    let with = |extra: &[&str]| response_json(&[&args[..], extra].concat());
    let fine = with(&["--solver", "rk4"]);
    let extent = fine["lam_max"].as_f64().unwrap() - fine["lam_min"].as_f64().unwrap();
    let steps = |v: &serde_json::Value| v["stats"]["steps"].as_u64().unwrap();
    for (solver, h, per_period) in [("rk6", "0.15", 35.0), ("rk8", "0.4", 13.0)] {
        let coarse = with(&["--solver", solver, "--max-step", h]);
        assert_eq!(coarse["class"], "period-2", "{solver}");
        assert_eq!(coarse["lle_method"], "floquet", "{solver}: a settled period-2 orbit");
        assert_eq!(coarse["solver"], solver);
        let ratio = steps(&fine) as f64 / steps(&coarse) as f64;
        assert!(
            ratio > 0.9 * 256.0 / per_period,
            "{solver}: steps {} vs {}",
            steps(&fine),
            steps(&coarse)
        );
        let (a, b) = (lam_points(&fine), lam_points(&coarse));
        let d = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x.0 - y.0).abs().max((x.1 - y.1).abs()))
            .fold(0.0f64, f64::max);
        assert!(d < 1e-6 * extent, "{solver}: section points differ by {d:e}");
    }
}

#[test]
fn the_response_figure_and_its_data_are_written() {
    let dir = scratch("response-out");
    let out = run(&[
        "response",
        "--omega",
        "1.22",
        "--transient",
        "200",
        "--record",
        "64",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let png = std::fs::read(dir.join("response.png")).expect("response.png");
    assert_eq!(&png[1..4], b"PNG");
    assert!(stdout(&out).contains("period-2"), "human summary names the class: {}", stdout(&out));
}

#[test]
fn bad_arguments_exit_2_with_a_message() {
    for (args, needle) in [
        (vec!["response", "--omega", "0"], "omega"),
        (vec!["response", "--omega", "-1.5"], "omega"),
        (vec!["response", "--omega", "nan"], "omega"),
        (vec!["response", "--backlash", "-1"], "backlash"),
        (vec!["response", "--solver", "euler"], "solver"),
        (vec!["response", "--params", "/nonexistent/params.json"], "params"),
        (vec!["response", "--record", "0"], "record"),
        (vec!["response", "--max-step", "0"], "max-step"),
        (vec!["response", "--max-step", "nan"], "max-step"),
    ] {
        let out = run(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(
            stderr(&out).to_lowercase().contains(needle),
            "{args:?}: message lacks `{needle}`: {}",
            stderr(&out)
        );
    }
}

/// Issue 12, item 10: the sweep file refuses `steps_per_period` with `max_step`; so does the
/// command line, naming both flags.
#[test]
fn steps_per_period_with_max_step_exits_2_naming_both() {
    for solver in ["rk4", "rk8"] {
        let out =
            run(&["response", "--solver", solver, "--steps-per-period", "64", "--max-step", "0.1"]);
        assert_eq!(out.status.code(), Some(2), "{solver}: {}", stderr(&out));
        let msg = stderr(&out);
        assert!(msg.contains("--steps-per-period") && msg.contains("--max-step"), "{msg}");
    }
}

/// Issue 12, items 3 and 10: at ω_h = 0.01 the default 256 steps per period (h ≈ 2.45) are past
/// RK4's and RK6's stability limit on the model's fastest mode (RK4 gave a quasi-periodic
/// double-sided λ ∈ [−18.6, 27.0], RK6 diverged). The period-locked schemes raise the count
/// and the JSON settings report it; gear gives the period-1 no-impact orbit, λ ∈ [3.24, 3.50].
#[test]
fn period_locked_schemes_raise_their_steps_past_the_stability_limit() {
    let args = ["--omega", "0.01", "--transient", "20", "--record", "8"];
    for solver in ["rk4", "rk6", "rk8"] {
        let v = response_json(&[&args[..], &["--solver", solver][..]].concat());
        assert_eq!(v["status"], "ok", "{solver}: {v}");
        assert_eq!(v["class"], "period-1", "{solver}");
        let (lo, hi) = (v["lam_min"].as_f64().unwrap(), v["lam_max"].as_f64().unwrap());
        assert!(lo > 3.2 && hi < 3.55, "{solver}: λ in [{lo}, {hi}]");
        let used = v["settings"]["steps_per_period_used"].as_u64().unwrap();
        assert!(used > 256, "{solver}: {used} steps per period");
        assert_eq!(v["settings"]["steps_per_period"].as_u64(), Some(used));
    }
    // Where the asked count is within the limit it is the count used.
    let v = response_json(&[
        "--omega",
        "1.22",
        "--transient",
        "20",
        "--record",
        "8",
        "--solver",
        "rk4",
    ]);
    assert_eq!(v["settings"]["steps_per_period_used"].as_u64(), Some(256));
    let v = response_json(&[
        "--omega",
        "1.22",
        "--transient",
        "20",
        "--record",
        "8",
        "--solver",
        "gear",
    ]);
    assert!(v["settings"]["steps_per_period_used"].is_null());
}

/// Issue 12, defect 4: at ω_h = 0.9012 (default set, b = 2.893) the period-1 orbit dips about
/// 0.017 below λ = b for a fraction of a step. RK8 at `max_step = 0.4` (bench.toml's setting,
/// 9 steps a period) saw regions at step ends only and reported `period-11` with 5 distinct
/// points; dp5, gear and RK4 at `max_step = 0.05` give period-1 to 1e-10. Every solver, at its
/// coarse setting, must find the short separation inside the step and agree with the fine run.
#[test]
fn a_contact_episode_shorter_than_a_step_is_not_missed() {
    let base = ["--omega", "0.9012", "--transient", "400", "--record", "64"];
    let fine = response_json(&[&base[..], &["--solver", "rk4", "--max-step", "0.05"][..]].concat());
    assert_eq!(fine["class"], "period-1", "{}", fine["evidence"]);
    let truth = lam_points(&fine)[0];
    for solver in [
        &["--solver", "rk8", "--max-step", "0.4"][..],
        &["--solver", "rk6", "--max-step", "0.4"][..],
        &["--solver", "rk4", "--max-step", "0.2"][..],
        &["--solver", "dp5", "--rtol", "1e-5"][..],
        &["--solver", "gear", "--rtol", "1e-5"][..],
    ] {
        let v = response_json(&[&base[..], solver].concat());
        assert_eq!(v["class"], "period-1", "{solver:?}: {}", v["evidence"]);
        let p = lam_points(&v)[0];
        let d = (p.0 - truth.0).abs().max((p.1 - truth.1).abs());
        assert!(d < 1e-4, "{solver:?}: section point {p:?} against {truth:?}");
        // The separation is seen: two crossings a period at least.
        assert!(v["stats"]["crossings"].as_u64().unwrap() >= 2 * 464, "{solver:?}: {}", v["stats"]);
    }
}

/// Issue 18: `--rpm` / `--mesh-hz` give ω_h as a physical speed with a physical parameter set
/// (docs/model.md "Scaling": ω_h = Ω_h / ω_n, ω_n = sqrt(km / Me), Me = I1 I2 / (I1 r2² + I2
/// r1²); Ω_h = 2π z1 rpm / 60 or 2π f_mesh). The run is the run at that ω_h.
#[test]
fn response_takes_a_physical_speed_with_a_physical_set() {
    let params = crate::common::data("params/dimensional.json");
    let params = params.to_str().unwrap();
    // tests/data/params/dimensional.json: z1 = 25, I1 = 0.0025, I2 = 0.18, r1 = 0.05,
    // r2 = 0.16, km = 2e8.
    let me = 0.0025 * 0.18 / (0.0025 * 0.16f64.powi(2) + 0.18 * 0.05f64.powi(2));
    let omega_n = (2e8 / me).sqrt();
    let short = ["--transient", "40", "--record", "16", "--solver", "rk8", "--params", params];
    let rpm = 3000.0;
    let v = response_json(&[&short[..], &["--rpm", "3000"][..]].concat());
    let want = 2.0 * std::f64::consts::PI * 25.0 * rpm / 60.0 / omega_n;
    let got = v["omega"].as_f64().unwrap();
    assert!((got / want - 1.0).abs() < 1e-12, "omega {got} against {want}");
    assert_eq!(v["speed"]["rpm"].as_f64(), Some(rpm));
    assert!((v["speed"]["omega_n"].as_f64().unwrap() / omega_n - 1.0).abs() < 1e-12);
    // The same run as --omega at that value (its shortest round-trip text).
    let same = response_json(&[&short[..], &["--omega", &got.to_string()][..]].concat());
    assert_eq!(v["poincare"], same["poincare"]);
    // --mesh-hz: the mesh frequency z1 rpm / 60 Hz is the same speed.
    let hz = response_json(&[&short[..], &["--mesh-hz", "1250"][..]].concat());
    assert!((hz["omega"].as_f64().unwrap() / want - 1.0).abs() < 1e-12);
    // Without a physical set, or with --omega too: exit 2 naming the flag.
    for (args, needle) in [
        (vec!["response", "--rpm", "3000"], "--rpm needs a physical parameter set"),
        (vec!["response", "--rpm", "-5", "--params", params], "--rpm must be"),
        (vec!["response", "--rpm", "3000", "--omega", "1.0"], "--omega"),
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
}

/// The exact piecewise-linear method takes the dead zone only: with a poly7 parameter set it is
/// exit 2 before any work, naming the solver and the backlash model; on the dead zone it gives
/// the class and exponent of rk8.
#[test]
fn affine_solver_refuses_poly7_and_matches_rk8_on_the_dead_zone() {
    let dir = scratch("affine-poly7");
    let text = std::fs::read_to_string(data("params/default.json")).unwrap();
    let poly = text.replace("\"backlash\": \"deadzone\"", "\"backlash\": \"poly7\"");
    assert_ne!(poly, text, "the set names its backlash model");
    let file = dir.join("poly7.json");
    std::fs::write(&file, poly).unwrap();
    let out = run(&["response", "--solver", "affine", "--params", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let msg = stderr(&out);
    assert!(
        msg.contains("--solver affine") && msg.contains("backlash") && msg.contains("poly7"),
        "{msg}"
    );

    let json = |solver: &str| -> serde_json::Value {
        let args = ["response", "--omega", "1.22", "--solver", solver, "--max-step", "0.4"];
        let mut a: Vec<&str> = args.to_vec();
        a.extend(["--transient", "300", "--record", "200", "--json"]);
        let out = run(&a);
        assert!(out.status.success(), "{solver}: {}", stderr(&out));
        serde_json::from_str(&stdout(&out)).unwrap()
    };
    let (a, r) = (json("affine"), json("rk8"));
    assert_eq!(a["class"], r["class"]);
    assert_eq!(a["class"], "period-2");
    let (la, lr) = (a["lle"].as_f64().unwrap(), r["lle"].as_f64().unwrap());
    assert!((la - lr).abs() < 1e-6 * lr.abs(), "{la} vs {lr}");
}
