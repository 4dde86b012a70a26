//! issue 15 end to end: the bifurcations of a sweep, located by trial jobs, typed, written to
//! `DIR/bifurcations/` and listed by `facegear bifurcations`.

use std::path::Path;

use crate::common::{run, scratch, stderr, stdout, sweep_ok};

/// The default face-gear pair's up chain across its first period doubling (period-1 →
/// period-2 near ω_h ≈ 1.16 in the default sweep), with the default sweep's step, solver and
/// analysis: 40 jobs, so a trial budget of 10 (a quarter of the jobs).
const PD_SWEEP: &str = "name = \"pd\"
[grid]
omega = { start = 1.1, stop = 1.295, count = 40 }
direction = \"up\"
[solver]
method = \"rk4\"
steps_per_period = 256
[analysis]
transient_periods = 300
record_periods = 64
";

fn bifurcations_json(dir: &Path) -> Vec<serde_json::Value> {
    let o = run(&["bifurcations", dir.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str::<serde_json::Value>(&stdout(&o))
        .expect("json")
        .as_array()
        .expect("array")
        .clone()
}

/// The one row of `rows` that `keep` keeps whose ω_h is within `radius` of `at` (asserted).
fn one_near(
    rows: &[serde_json::Value],
    keep: impl Fn(&serde_json::Value) -> bool,
    at: f64,
    radius: f64,
) -> &serde_json::Value {
    let near: Vec<&serde_json::Value> = rows
        .iter()
        .filter(|r| keep(r))
        .filter(|r| (r["omega"].as_f64().unwrap() - at).abs() < radius)
        .collect();
    assert_eq!(near.len(), 1, "one change within {radius} of {at}: {rows:#?}");
    near[0]
}

#[test]
fn the_first_period_doubling_is_located_typed_and_the_same_at_one_and_two_threads() {
    let dir = scratch("bifurcations-pd");
    let file = dir.join("pd.toml");
    std::fs::write(&file, PD_SWEEP).unwrap();
    let (one, two) = (dir.join("one"), dir.join("two"));
    sweep_ok(&file, &one, &["--threads", "1"]);
    sweep_ok(&file, &two, &["--threads", "2"]);
    let rows = bifurcations_json(&one);
    let pd: Vec<&serde_json::Value> = rows
        .iter()
        .filter(|r| r["type"] == "period-doubling" && r["from_class"] == "period-1")
        .collect();
    assert_eq!(pd.len(), 1, "one period-1 -> period-2 doubling: {rows:#?}");
    let r = pd[0];
    let (lo, hi, w) =
        (r["lo"].as_f64().unwrap(), r["hi"].as_f64().unwrap(), r["omega"].as_f64().unwrap());
    assert!(hi - lo <= 1e-6 && lo <= w && w <= hi, "bracket [{lo}, {hi}] around {w}");
    // The independent reference's doubling (tests/references.rs), which the RK4-256 run moves
    // by its O(h^4) error (3.4e-9 here, bound 10x that): the located point's bracket holds it.
    let want = crate::references::special_omega("flip", 1, 1.1577);
    assert!((w - want).abs() <= (hi - lo) + 3.4e-8, "located {w} vs the reference's {want}");
    assert_eq!(r["to_class"], "period-2");
    let mu = r["mu_re"].as_f64().expect("a multiplier at the located point");
    // The flip multiplier is linear in ω_h through −1 (its slope from the reference's branch
    // beside the doubling, `flip_slope`): within the bracket of the point, |μ + 1| is at most
    // slope × (bracket + shift), 10 % over for the curvature.
    let bound = 1.1 * crate::references::flip_slope("default", 1, want) * ((hi - lo) + 3.4e-8);
    eprintln!("reference {want:.10}: {:+.1e}, |mu + 1| {:.1e} <= {bound:.1e}", w - want, mu + 1.0);
    assert!((mu + 1.0).abs() <= bound, "mu_re {mu}: |mu + 1| above {bound:e}");
    eprintln!("period doubling at omega_h = {w:.8} (mu_re = {mu:.6}, {} trials)", r["trials"]);
    // The changes over the budget are candidates: the grid neighbours' type and the grid step
    // (0.195 / 39) as the bracket, never `unresolved` (that is a location that ran out).
    let candidates: Vec<&serde_json::Value> = rows.iter().filter(|r| r["trials"] == 0).collect();
    assert!(!candidates.is_empty(), "the budget of 10 leaves the later changes: {rows:#?}");
    for c in &candidates {
        assert_ne!(c["type"], "unresolved", "{c}");
        let width = c["hi"].as_f64().unwrap() - c["lo"].as_f64().unwrap();
        assert!((width - 0.005).abs() < 1e-9, "a candidate's bracket is its grid step: {c}");
        assert!(c["mu_re"].is_null(), "no multiplier at a point not located: {c}");
    }
    // The table does not depend on the thread count.
    let table = |d: &Path| stdout(&run(&["bifurcations", d.to_str().unwrap()]));
    assert_eq!(table(&one), table(&two), "--threads 1 and 2 gave different tables");
    assert!(table(&one).contains("period-doubling"));
    // The manifest counts them and reports the cost.
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(one.join("manifest.json")).unwrap()).unwrap();
    let b = &manifest["bifurcations"];
    assert!(b["types"]["period-doubling"].as_u64() >= Some(pd.len() as u64));
    assert_eq!(b["located"]["period-doubling"].as_u64(), Some(pd.len() as u64), "{b}");
    assert_eq!(b["rows"].as_u64(), Some(rows.len() as u64));
    assert!(b["trial_jobs"].as_u64().unwrap() >= 1 && b["seconds_this_run"].as_f64().is_some());
}

#[test]
fn locate_false_writes_no_table_and_leaves_the_rows_alone() {
    let dir = scratch("bifurcations-off");
    let on = dir.join("on.toml");
    let off = dir.join("off.toml");
    let short = PD_SWEEP.replace("count = 40", "count = 3").replace("1.295", "1.17");
    std::fs::write(&on, &short).unwrap();
    std::fs::write(&off, format!("{short}locate = false\n")).unwrap();
    let (a, b) = (dir.join("a"), dir.join("b"));
    sweep_ok(&on, &a, &[]);
    sweep_ok(&off, &b, &[]);
    assert!(!b.join("bifurcations").exists());
    let o = run(&["bifurcations", b.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(2), "nothing was looked for: {}", stderr(&o));
    assert!(stderr(&o).contains("locate = false"), "{}", stderr(&o));
    assert_eq!(
        crate::common::dataset_rows(&a),
        crate::common::dataset_rows(&b),
        "locating changed the summary or points rows"
    );
    let o = run(&["bifurcations", dir.join("nothing").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// The bifurcation table is a function of the plan: two backlash values (two chains, so two
/// shards) give the same table run whole, as two shards merged, and after a lost commit (the
/// last summary part removed, its bifurcation part left an orphan) and `--resume`.
#[test]
fn the_table_is_the_same_after_a_shard_merge_and_after_a_resume() {
    let dir = scratch("bifurcations-shards");
    let file = dir.join("pd2.toml");
    let text = PD_SWEEP
        .replace("count = 40", "count = 20")
        .replace("direction = \"up\"", "direction = \"up\"\nbacklash = [2.5, 2.893238129686217]");
    std::fs::write(&file, text).unwrap();
    let table = |d: &Path| {
        let o = run(&["bifurcations", d.to_str().unwrap(), "--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        stdout(&o)
    };
    let whole = dir.join("whole");
    sweep_ok(&file, &whole, &["--threads", "2"]);
    let rows = bifurcations_json(&whole);
    assert!(
        rows.iter().any(|r| r["trials"].as_u64() > Some(0)),
        "nothing located: no test: {rows:#?}"
    );
    let backlashes: std::collections::BTreeSet<u64> =
        rows.iter().map(|r| r["backlash"].as_f64().unwrap().to_bits()).collect();
    assert_eq!(backlashes.len(), 2, "bifurcations on both chains: {rows:#?}");

    let sharded = dir.join("sharded");
    for k in 0..2 {
        sweep_ok(&file, &sharded, &["--shard", &format!("{k}/2")]);
    }
    let merged = dir.join("merged");
    let o = run(&["merge", sharded.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The two chains are neighbours along backlash in different shards: their changes are
    // located by the `--resume` of the merged dataset.
    sweep_ok(&file, &merged, &["--resume"]);
    assert_eq!(table(&merged), table(&whole), "the table changed in a shard merge");

    let resumed = dir.join("resumed");
    sweep_ok(&file, &resumed, &["--commit-units", "1"]);
    let mut parts: Vec<std::path::PathBuf> =
        std::fs::read_dir(resumed.join("summary")).unwrap().map(|e| e.unwrap().path()).collect();
    parts.sort();
    assert_eq!(parts.len(), 2, "one part per chain");
    let last = parts.pop().unwrap();
    let orphan = resumed.join("bifurcations").join(last.file_name().unwrap());
    assert!(orphan.exists(), "the lost part's chain has its bifurcation part");
    std::fs::remove_file(&last).unwrap();
    let o = sweep_ok(&file, &resumed, &["--resume"]);
    assert_eq!(table(&resumed), table(&whole), "the table changed in a resume: {}", stderr(&o));
}

/// Two backlash values 0.5 and 1.5 at ω_h = 1.1 and 1.12 (the default face-gear pair): at
/// ω_h = 1.1 the period-1 orbit of the b = 0.5 chain and that of the b = 1.5 chain have
/// different contact classes (a grazing between the chains). Budget 10 trials (the pass's
/// minimum): one location, to 1e-3 from the step 1.0 in 10 bisection trials.
const MAP_SWEEP: &str = "name = \"map\"
[grid]
omega = { start = 1.1, stop = 1.12, count = 2 }
backlash = [0.5, 1.5]
direction = \"up\"
[solver]
method = \"rk4\"
steps_per_period = 256
[analysis]
transient_periods = 300
record_periods = 64
locate_tol = 1e-3
";

fn json_table(d: &Path) -> String {
    let o = run(&["bifurcations", d.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    stdout(&o)
}

fn manifest(d: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(d.join("manifest.json")).unwrap()).unwrap()
}

/// Removes the pass's first part and the last summary part (a lost commit), as a kill in the
/// middle of the pass after a lost commit would leave it.
fn lose_a_pass_part_and_a_commit(d: &Path) {
    let pass = d.join("bifurcations").join("pass-000000.parquet");
    assert!(pass.exists(), "the pass wrote its part");
    std::fs::remove_file(&pass).unwrap();
    let mut parts: Vec<std::path::PathBuf> =
        std::fs::read_dir(d.join("summary")).unwrap().map(|e| e.unwrap().path()).collect();
    parts.sort();
    std::fs::remove_file(parts.pop().unwrap()).unwrap();
}

/// issue 15: a change between two chains along backlash (chains along ω_h, one per b) is
/// located to `locate_tol` and typed; the table is the same at 1 and 2 threads, after a
/// 2-shard run merged (each chain in its own shard: the pass runs in the merged dataset's
/// `--resume`) and after a lost pass part and a lost commit and `--resume`.
#[test]
fn a_change_between_chains_along_backlash_is_located_and_the_table_is_a_function_of_the_plan() {
    let dir = scratch("bifurcations-backlash");
    let file = dir.join("map.toml");
    std::fs::write(&file, MAP_SWEEP).unwrap();
    let whole = dir.join("whole");
    sweep_ok(&file, &whole, &["--threads", "2"]);
    let rows = bifurcations_json(&whole);
    let along: Vec<&serde_json::Value> = rows.iter().filter(|r| r["axis"] == "backlash").collect();
    assert!(!along.is_empty(), "no change between the chains: {rows:#?}");
    let located: Vec<&&serde_json::Value> =
        along.iter().filter(|r| r["trials"].as_u64() > Some(0)).collect();
    assert_eq!(located.len(), 1, "the budget of 10 locates one change: {along:#?}");
    let r = located[0];
    let (lo, hi, b) =
        (r["lo"].as_f64().unwrap(), r["hi"].as_f64().unwrap(), r["backlash"].as_f64().unwrap());
    assert!(hi - lo <= 1e-3 && lo <= b && b <= hi && 0.5 < lo && hi < 1.5, "[{lo}, {hi}] {b}");
    assert_eq!(r["omega"].as_f64(), Some(1.1), "located at its grid omega_h: {r}");
    assert_eq!(r["type"], "grazing", "{r}");
    assert_eq!(r["from_class"], r["to_class"], "a contact change within one class: {r}");
    assert_eq!(r["job_lo"].as_u64(), Some(0), "the lower neighbour (b = 0.5) is the from-job");
    eprintln!("grazing between the chains at b = {b:.6} ({} trials)", r["trials"]);
    let m = manifest(&whole);
    assert_eq!(m["bifurcations"]["pass"]["state"], "complete", "{}", m["bifurcations"]);
    assert!(m["bifurcations"]["located"]["grazing"].as_u64() >= Some(1));
    assert!(m["bifurcations"]["trial_jobs"].as_u64() >= r["trials"].as_u64());
    assert!(whole.join("final_states").is_dir(), "the final states are in the dataset");

    let one = dir.join("one");
    sweep_ok(&file, &one, &["--threads", "1"]);
    assert_eq!(json_table(&one), json_table(&whole), "--threads 1 and 2 gave different tables");

    let sharded = dir.join("sharded");
    for k in 0..2 {
        sweep_ok(&file, &sharded, &["--shard", &format!("{k}/2")]);
    }
    let shard = manifest(&sharded.join("shard-0-of-2"));
    assert_eq!(shard["bifurcations"]["pass"]["state"], "pending", "{}", shard["bifurcations"]);
    let merged = dir.join("merged");
    let o = run(&["merge", sharded.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("--resume"), "merge names the command: {}", stderr(&o));
    assert!(
        bifurcations_json(&merged).iter().all(|r| r["axis"] != "backlash"),
        "before the pass the merged table has no rows between the shards' chains"
    );
    sweep_ok(&file, &merged, &["--resume"]);
    assert_eq!(json_table(&merged), json_table(&whole), "the table changed in a shard merge");

    let resumed = dir.join("resumed");
    sweep_ok(&file, &resumed, &["--commit-units", "1"]);
    lose_a_pass_part_and_a_commit(&resumed);
    let o = sweep_ok(&file, &resumed, &["--resume"]);
    assert_eq!(json_table(&resumed), json_table(&whole), "changed in a resume: {}", stderr(&o));
}

/// issue 15: between independent jobs (each from the static equilibrium) the changes along
/// ω_h and along backlash are located, trial jobs starting the way the jobs did; the table is
/// the same at 1 and 2 threads and after a lost pass part and a lost commit and `--resume`.
#[test]
fn changes_between_independent_jobs_are_located_along_both_axes() {
    let dir = scratch("bifurcations-independent");
    let file = dir.join("ind.toml");
    std::fs::write(&file, MAP_SWEEP.replace("\"up\"", "\"independent\"")).unwrap();
    let (one, two) = (dir.join("one"), dir.join("two"));
    sweep_ok(&file, &two, &["--threads", "2", "--commit-units", "1"]);
    let rows = bifurcations_json(&two);
    assert!(rows.iter().all(|r| r["direction"] == "independent"), "{rows:#?}");
    let located: Vec<&serde_json::Value> =
        rows.iter().filter(|r| r["trials"].as_u64() > Some(0)).collect();
    assert!(!located.is_empty(), "nothing located: {rows:#?}");
    for r in &located {
        let width = r["hi"].as_f64().unwrap() - r["lo"].as_f64().unwrap();
        assert!(width <= 1e-3 || r["type"] == "unresolved", "{r}");
    }
    assert!(rows.iter().any(|r| r["axis"] == "backlash"), "no change along backlash: {rows:#?}");
    sweep_ok(&file, &one, &["--threads", "1"]);
    assert_eq!(json_table(&one), json_table(&two), "--threads 1 and 2 gave different tables");
    lose_a_pass_part_and_a_commit(&two);
    sweep_ok(&file, &two, &["--resume"]);
    assert_eq!(json_table(&one), json_table(&two), "the table changed in a resume");
}

/// A sweep file over `sweeps/hysteresis.toml`'s first jump region, with its solver and
/// analysis (RK4, 500 + 128 periods, one unbroken chain): `ranges` of ω_h as (start, stop,
/// count), `direction`, and `extra` lines for `[analysis]`.
fn hysteresis_window(
    name: &str,
    ranges: &[(f64, f64, u32)],
    direction: &str,
    extra: &str,
) -> String {
    let omega: String = ranges
        .iter()
        .map(|(a, b, n)| format!("  {{ start = {a}, stop = {b}, count = {n} }},\n"))
        .collect();
    format!(
        "name = \"{name}\"
[grid]
omega = [
{omega}]
direction = \"{direction}\"
[solver]
method = \"rk4\"
steps_per_period = 256
[analysis]
transient_periods = 500
record_periods = 128
{extra}
[plan]
segment_length = 1000000
"
    )
}

/// A fold located by the existence of its from-orbit to a bracket of width `d` (plus the
/// RK4-256 shift) around the reference's fold at `fold`: the row's multiplier is the from-orbit's
/// at the bracket's from-side end (not at the row's ω_h, the bracket's middle), at most `d` from
/// the fold, so its real multiplier nearest +1 is `1 − a √d'` with `d' ≤ d` and `a` the
/// reference's square-root coefficient there (`fold_law` in the reference file): `0 ≤ 1 − μ ≤
/// a √d`, 10 % over for the law's next term (measured 1 − μ = 1.8e-2, 1.7e-3, 1.3e-2 against
/// 2.5e-2, 3.9e-3, 1.7e-2). The old window, μ in [0.9, 1.001], took a "fold" 0.1 from +1; no
/// bisection to 1e-6 in ω_h can give |μ − 1| ≤ 1e-6 at a fold (that needs d ≤ (1e-6/a)²).
fn assert_fold_multiplier(mu: f64, period: u64, fold: f64, d: f64) {
    let a = crate::references::fold_sqrt_coefficient(period, fold);
    let bound = 1.1 * a * d.sqrt();
    eprintln!("fold {fold:.10}: 1 - mu = {:.2e} <= {bound:.2e} (a = {a:.2})", 1.0 - mu);
    assert!(
        mu <= 1.0 + 1e-9 && 1.0 - mu <= bound,
        "mu {mu}: 1 - mu above a sqrt(d) = {bound:e} (a = {a}, d = {d:e})"
    );
}

/// The two windows of `sweeps/hysteresis.toml`'s first jump region, with its step (5e-4),
/// solver and analysis, around the ends of the loop where its up and down sweeps part
/// (1.1795 – 1.2070): 1.175 – 1.1795 and 1.19 – 1.21 (the chains jump the period-4 window
/// 1.18 – 1.189 of the down branch in one warm-started step).
fn fold_sweep() -> String {
    hysteresis_window("folds", &[(1.175, 1.1795, 10), (1.19, 1.21, 41)], "both", "")
}

/// issue 15 must-show: the jumps at the ends of the hysteresis loop are typed `fold`, from the
/// from-branch's real multiplier nearest +1 at the located point, and located within 1e-5 of
/// the continuation's folds of the period-2 branch (1.207390 up, 1.179479 down:
/// docs/guide/continuation.md, "Branch switching at period doublings").
#[test]
fn the_jumps_at_the_ends_of_the_hysteresis_loop_are_folds() {
    let dir = scratch("bifurcations-folds");
    let file = dir.join("folds.toml");
    std::fs::write(&file, fold_sweep()).unwrap();
    let out = dir.join("out");
    sweep_ok(&file, &out, &[]);
    let rows = bifurcations_json(&out);
    for (direction, fold) in [("up", 1.207390), ("down", 1.179479)] {
        let r = one_near(&rows, |r| r["direction"] == direction, fold, 1e-3);
        assert_eq!(r["type"], "fold", "{r}");
        assert_eq!(r["from_class"], "period-2", "{r}");
        assert_eq!(r["to_class"], "period-2", "another period-2 orbit: {r}");
        let (lo, hi, w) =
            (r["lo"].as_f64().unwrap(), r["hi"].as_f64().unwrap(), r["omega"].as_f64().unwrap());
        assert!(hi - lo <= 1e-6 && lo <= w && w <= hi, "bracket [{lo}, {hi}] around {w}");
        let mu = r["mu_re"].as_f64().expect("the from-orbit's multiplier at the point");
        eprintln!(
            "{direction}: fold at {w:.7} (continuation {fold}), mu {mu:.5}, {} trials",
            r["trials"]
        );
        // The reference's fold, moved by the RK4-256 shift (≤ 3.4e-9 here, bound 10x that): the
        // located point's bracket holds it.
        let want = crate::references::special_omega("fold", 2, fold);
        eprintln!(
            "{direction}: {w:.10} vs {want:.10} ({:+.1e}, bracket {:.1e})",
            w - want,
            hi - lo
        );
        assert!(
            (w - want).abs() <= (hi - lo) + 3.4e-8,
            "{direction}: {w} vs the reference's {want}"
        );
        assert_fold_multiplier(mu, 2, want, (hi - lo) + 3.4e-8);
    }
}

/// The down chain of `sweeps/hysteresis.toml` below its period-4 window (step 5e-4, its
/// solver and analysis): 1.175 – 1.1795 and 1.155 – 1.16, `locate_tol` 2e-5 so that the
/// chain's 10 trials reach both of its folds (5 bisection trials each from the step).
fn down_fold_sweep() -> String {
    let ranges = [(1.155, 1.16, 11), (1.175, 1.1795, 10), (1.19, 1.21, 41)];
    hysteresis_window("down-folds", &ranges, "down", "locate_tol = 2e-5")
}

/// issue 15 must-show, the third place the up and down sweeps of `sweeps/hysteresis.toml`
/// disagree (1.1575): the down chain's return to period 1 is the period-2 branch's fold
/// (continuation: 1.157332), not a period doubling — the period-1 orbit beside it is stable
/// (μ ≈ −0.97), so the period-1 flip multipliers at both ends lie on one side of −1 — typed
/// `fold` from the period-2 orbit's real multiplier nearest +1 and located within 2e-5.
#[test]
fn the_down_chain_leaves_the_period_2_branch_at_its_fold_not_at_a_doubling() {
    let dir = scratch("bifurcations-down-fold");
    let file = dir.join("down.toml");
    std::fs::write(&file, down_fold_sweep()).unwrap();
    let out = dir.join("out");
    sweep_ok(&file, &out, &[]);
    let rows = bifurcations_json(&out);
    let r = one_near(&rows, |_| true, 1.157332, 2e-3);
    assert_eq!(r["type"], "fold", "{r}");
    assert_eq!(
        (r["from_class"].as_str(), r["to_class"].as_str()),
        (Some("period-2"), Some("period-1"))
    );
    let w = r["omega"].as_f64().unwrap();
    let mu = r["mu_re"].as_f64().expect("the period-2 orbit's multiplier at the point");
    // The reference's fold within the locate_tol of this sweep (2e-5) plus the RK4-256 shift.
    let want = crate::references::special_omega("fold", 2, 1.157332);
    eprintln!("down fold: {w:.10} vs {want:.10} ({:+.1e})", w - want);
    assert!((w - want).abs() <= 2e-5 + 3.4e-8, "located {w} vs the reference's {want}: {r}");
    assert_fold_multiplier(mu, 2, want, 2e-5 + 3.4e-8);
}

/// One up window of the default sweep (its step 0.005, solver and analysis), 11 jobs from the
/// static equilibrium at `start`.
fn default_window(name: &str, start: f64) -> String {
    format!(
        "name = \"{name}\"
[grid]
omega = {{ start = {start}, stop = {}, count = 11 }}
direction = \"up\"
[solver]
method = \"rk4\"
steps_per_period = 256
[analysis]
transient_periods = 300
record_periods = 64
",
        start + 0.05
    )
}

/// issue 15: the default sweep's later period doublings, where the jobs next to the point
/// settle slowly (the period-1 orbit's flip multiplier near −1 for hundreds of periods), are
/// located to 1e-6 and typed, each within 1e-5 of the continuation's
/// (docs/guide/continuation.md: 2.01949, 2.18176, 2.33609, 2.43267), with |μ + 1| ≤ 1e-3.
/// Before, the
/// job after 2.18176 and 2.43267 was `period-2` (a decaying alternation about the period-1
/// orbit, settled), so the doubling was bisected in the wrong pair and came out `unresolved`;
/// the job after 2.33609 was `quasi-periodic` (the chain leaving the period-1 orbit, |μ| ≈
/// 1.004, for ~1600 periods), so it was a jump.
#[test]
fn the_late_period_doublings_of_the_default_sweep_are_located() {
    let dir = scratch("bifurcations-late-pd");
    for (start, pd, from, to) in [
        (2.0, 2.01949, "period-1", "period-2"),
        (2.15, 2.18176, "period-2", "period-1"),
        (2.3, 2.33609, "period-1", "period-2"),
        (2.4, 2.43267, "period-2", "period-1"),
    ] {
        let file = dir.join(format!("w{start}.toml"));
        std::fs::write(&file, default_window("late-pd", start)).unwrap();
        let out = dir.join(format!("w{start}"));
        sweep_ok(&file, &out, &[]);
        let rows = bifurcations_json(&out);
        let r = one_near(&rows, |r| r["trials"].as_u64() > Some(0), pd, 5e-3);
        assert_eq!(r["type"], "period-doubling", "{r}");
        assert_eq!((r["from_class"].as_str(), r["to_class"].as_str()), (Some(from), Some(to)));
        let (lo, hi, w) =
            (r["lo"].as_f64().unwrap(), r["hi"].as_f64().unwrap(), r["omega"].as_f64().unwrap());
        assert!(hi - lo <= 1e-6 && lo <= w && w <= hi, "bracket [{lo}, {hi}] around {w}");
        let mu = r["mu_re"].as_f64().expect("a multiplier at the located point");
        // As in the first doubling's test: the reference's point within the bracket plus the
        // RK4-256 shift, the flip multiplier within slope × that of −1.
        let want = crate::references::special_omega("flip", 1, pd);
        assert!((w - want).abs() <= (hi - lo) + 3.4e-8, "located {w} vs the reference's {want}");
        let bound = 1.1 * crate::references::flip_slope("default", 1, want) * ((hi - lo) + 3.4e-8);
        eprintln!(
            "{pd}: {w:.10} vs {want:.10} ({:+.1e}), |mu + 1| {:.1e} <= {bound:.1e}",
            w - want,
            mu + 1.0
        );
        assert!((mu + 1.0).abs() <= bound, "mu_re {mu}: |mu + 1| above {bound:e}: {r}");
    }
}

/// The up chain of [`fold_sweep`] up to 1.206, short of the fold at 1.2074: 43 jobs, a trial
/// budget of 10, and `locate_tol` 2e-5 so that both Neimark–Sacker points fit it (5 trials
/// each from the step of 5e-4).
fn ns_sweep() -> String {
    hysteresis_window("ns", &[(1.175, 1.1795, 10), (1.19, 1.206, 33)], "up", "locate_tol = 2e-5")
}

/// issue 15: the up chain of `sweeps/hysteresis.toml` (the window of [`ns_sweep`]) leaves its
/// period-2 orbit for a torus and comes back: both are `neimark-sacker`, located where the
/// complex pair of the period-2 orbit (refined by Newton at each trial) crosses the circle,
/// |μ| = 1 ± 1e-4 with Im μ ≠ 0, within 1e-5 of the continuation's pair (1.201272, 1.205152:
/// docs/guide/continuation.md, "Branch switching at period doublings"). Before, the first was
/// typed `period-doubling` at 1.2011812
/// (a trial by the point read as period-1) and the second was 1.9e-4 off.
#[test]
fn the_torus_of_the_up_chain_is_born_and_ends_at_neimark_sacker_points() {
    let dir = scratch("bifurcations-ns");
    let file = dir.join("ns.toml");
    std::fs::write(&file, ns_sweep()).unwrap();
    let out = dir.join("out");
    sweep_ok(&file, &out, &[]);
    let rows = bifurcations_json(&out);
    for (ns, from, to) in
        [(1.201272, "period-2", "quasi-periodic"), (1.205152, "quasi-periodic", "period-2")]
    {
        let r = one_near(&rows, |_| true, ns, 5e-4);
        assert_eq!(r["type"], "neimark-sacker", "{r}");
        assert_eq!((r["from_class"].as_str(), r["to_class"].as_str()), (Some(from), Some(to)));
        let w = r["omega"].as_f64().unwrap();
        let (re, im) = (r["mu_re"].as_f64().unwrap(), r["mu_im"].as_f64().unwrap());
        assert!((re.hypot(im) - 1.0).abs() <= 1e-4 && im.abs() > 0.1, "mu {re} + {im}i: {r}");
        // The reference's Neimark–Sacker point within this sweep's locate_tol (2e-5) plus the
        // RK4-256 shift (bound 3.4e-8; measured distances 9.6e-10 and 8.5e-9 in all).
        let want = crate::references::special_omega("ns", 2, ns);
        eprintln!("ns: {w:.10} vs {want:.10} ({:+.1e})", w - want);
        assert!((w - want).abs() <= 2e-5 + 3.4e-8, "located {w} vs the reference's {want}: {r}");
    }
}

/// A sweep file with `sweeps/frequency-response.toml`'s solver and analysis (RK4 at 128 steps,
/// 150 + 32 periods, no exponent) over the ω_h values `omega`, one unbroken chain `direction`.
fn frequency_response_window(name: &str, omega: &[f64], direction: &str) -> String {
    let list: Vec<String> = omega.iter().map(|w| w.to_string()).collect();
    format!(
        "name = \"{name}\"
[grid]
omega = [{}]
direction = \"{direction}\"
[solver]
method = \"rk4\"
steps_per_period = 128
[analysis]
transient_periods = 150
record_periods = 32
lyapunov = false
[plan]
segment_length = 1000
",
        list.join(", ")
    )
}

/// issue 28: a down chain on the period-2 branch past the period-1 orbit's subcritical doubling
/// (2.33609) leaves it at the branch's own fold (the continuation's 2.333189), not at the
/// doubling: the period-2 orbit the chain is on persists (stable) past the doubling, so the
/// doubling is not the change. Before, the row was `period-doubling` at 2.3360858 with μ = −1,
/// the period-1 orbit's multiplier.
#[test]
fn a_down_chain_that_leaves_at_a_fold_is_not_given_the_other_orbits_doubling() {
    let dir = scratch("bifurcations-subcritical");
    let file = dir.join("sub.toml");
    std::fs::write(&file, frequency_response_window("sub", &[2.32, 2.33, 2.34, 2.35], "down"))
        .unwrap();
    let out = dir.join("out");
    sweep_ok(&file, &out, &[]);
    let rows = bifurcations_json(&out);
    assert!(
        rows.iter().all(|r| r["type"] != "period-doubling"),
        "no doubling of the chain's own orbit here: {rows:#?}"
    );
    let r = one_near(&rows, |r| r["to_class"] == "period-1", 2.333189, 5e-3);
    assert_eq!(r["type"], "fold", "{r}");
    assert_eq!(r["from_class"], "period-2", "{r}");
    let w = r["omega"].as_f64().unwrap();
    assert!((w - 2.333189).abs() <= 1e-5, "located {w} vs the continuation's 2.333189: {r}");
    let mu = r["mu_re"].as_f64().expect("the period-2 orbit's multiplier nearest +1");
    assert!((0.9..1.0 + 1e-3).contains(&mu), "mu_re {mu}: {r}");
}

/// issue 28: `sweeps/frequency-response.toml`'s down chain at ω_h 2.18 starts from a period-2
/// orbit that has lost its stability; the section drifts away from it for hundreds of periods
/// (a period-2 alternation moving 5e-4 a cycle). Before, that window was settled
/// `quasi-periodic` (4 distinct points, `lam_pp` 1.652); the only attractor there is the stable
/// period-2 orbit (`lam_pp` 2.26, as the up chain and a 1500-period down chain give).
#[test]
fn a_slow_departure_from_an_unstable_orbit_is_not_settled() {
    let dir = scratch("settle-departure");
    let file = dir.join("departure.toml");
    std::fs::write(&file, frequency_response_window("departure", &[2.18, 2.19], "down")).unwrap();
    let out = dir.join("out");
    sweep_ok(&file, &out, &[]);
    let csv = dir.join("csv");
    let o = run(&["export", out.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(csv.join("summary.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let row = lines
        .map(|l| l.split(',').collect::<Vec<&str>>())
        .find(|r| r[col("omega")] == "2.18")
        .expect("the row at 2.18");
    let (class, settled) = (row[col("class")], row[col("settled")]);
    assert!(
        class == "period-2" || settled == "false",
        "a settled {class} window at 2.18 drifting off the unstable orbit: {row:?}"
    );
    if settled == "true" {
        let pp: f64 = row[col("lam_pp")].parse().unwrap();
        assert!((pp - 2.26).abs() < 0.02, "the stable period-2 orbit's lam_pp 2.26: {pp}");
    }
}

/// issue 28: every bifurcation row names the values of every grid axis. Along ω_h × `zeta_m`
/// the two chains' period doublings near 1.1577 are told apart by their `zeta_m` (before, two
/// rows with identical columns); a sweep over `rpm` gives each row its speed at the located
/// point (ω_h times the same constant as the summary rows).
#[test]
fn every_bifurcation_row_names_every_grid_axis() {
    let dir = scratch("bifurcations-axes");
    let file = dir.join("zeta.toml");
    let text = PD_SWEEP
        .replace("start = 1.1, stop = 1.295, count = 40", "start = 1.15, stop = 1.165, count = 4")
        .replace("direction = \"up\"", "direction = \"up\"\nzeta_m = [0.05, 0.054293647245762265]");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("zeta");
    sweep_ok(&file, &out, &[]);
    let rows = bifurcations_json(&out);
    let zetas: std::collections::BTreeSet<u64> = rows
        .iter()
        .filter(|r| r["type"] == "period-doubling")
        .map(|r| r["zeta_m"].as_f64().expect("a zeta_m value in every row").to_bits())
        .collect();
    assert_eq!(zetas.len(), 2, "one doubling per damping, told apart: {rows:#?}");
    let table = stdout(&run(&["bifurcations", out.to_str().unwrap()]));
    assert!(table.lines().next().unwrap().contains("zeta_m"), "{table}");

    let phys: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(crate::common::data("params/dimensional.json")).unwrap(),
    )
    .unwrap();
    let mut text = String::from("name = \"rpm\"\n[model.physical]\n");
    for (k, v) in phys.as_object().unwrap().iter().filter(|(k, _)| !k.starts_with('_')) {
        text.push_str(&format!("{k} = {v}\n"));
    }
    text.push_str(
        "[grid]\nrpm = { start = 6600.0, stop = 6750.0, count = 4 }\ndirection = \"up\"\n\
         [solver]\nmethod = \"rk4\"\nsteps_per_period = 128\n\
         [analysis]\ntransient_periods = 100\nrecord_periods = 32\nlocate_tol = 1e-4\n",
    );
    let file = dir.join("rpm.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("rpm");
    sweep_ok(&file, &out, &[]);
    let rows = bifurcations_json(&out);
    assert!(!rows.is_empty(), "a change over 6600-6750 rpm (the doubling at 6684)");
    // ω_h = rpm × a constant: the summary's first job gives it.
    let factor = 1.15 / 6600.0;
    for r in &rows {
        let rpm = r["rpm"].as_f64().expect("an rpm value in every row");
        let w = r["omega"].as_f64().unwrap();
        assert!((6600.0..=6750.0).contains(&rpm), "{r}");
        assert!(((w / rpm) / factor - 1.0).abs() < 0.2, "rpm and omega of one point: {r}");
    }
    let ratios: Vec<f64> =
        rows.iter().map(|r| r["omega"].as_f64().unwrap() / r["rpm"].as_f64().unwrap()).collect();
    assert!(ratios.iter().all(|q| (q / ratios[0] - 1.0).abs() < 1e-12), "{ratios:?}");
}

/// issue 28: with no mean load (`f1m = 0`) the teeth never touch: the separation fraction is
/// 1 and the contact class is `no-contact` (before, `no-impact`, the class of permanent
/// contact; a change between the two is a grazing in the table).
#[test]
fn free_flight_is_no_contact() {
    let dir = scratch("contact-free-flight");
    let params = dir.join("free.toml");
    std::fs::write(&params, "f1m = 0.0\n").unwrap();
    let p = params.to_str().unwrap();
    let o = run(&["response", "--params", p, "--omega", "1.0", "--transient", "50", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("json");
    assert_eq!(v["contact_fractions"]["separation"].as_f64(), Some(1.0), "{v}");
    assert_eq!(v["contact"], "no-contact", "{}", v["contact_fractions"]);
}
