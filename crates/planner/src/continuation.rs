//! Continuation files (docs/reference/sweep-file.md "[continuation]"): a sweep file whose
//! `[model]`, `[solver]`,
//! `[analysis]` and `[output]` apply, with a `[continuation]` table instead of (or beside) a
//! `[grid]`. Parsing and the checks that need no integration; the executor checks that the start
//! settles on the stated period before any work (exit 2 naming `continuation.period`).

// `!(x > 0.0)` is deliberate: NaN fails the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::path::Path;

use facegear_core::Params;

use crate::document::{self, Section};
use crate::error::PlanError;
use crate::fingerprint::Fnv64;
use crate::grid::{read_axis, AxisRule};
use crate::params_file::ParamSet;
use crate::plan::{hash_settings, AnalysisSettings, OutputSettings, SolverSettings};
use crate::sweep::{read_analysis, read_model, read_output, read_solver};
use facegear_core::model::STATE_NAMES;

const TOP_KEYS: &[&str] = &[
    "name",
    "description",
    "model",
    "grid",
    "solver",
    "analysis",
    "output",
    "plan",
    "continuation",
];

/// The keys of `[continuation]`.
pub const CONTINUATION_KEYS: &[&str] =
    &["omega", "backlash", "period", "start_omega", "step", "max_points", "switch", "switch_depth"];

/// The `[continuation]` table, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct ContinuationSettings {
    /// Lower end of the ω_h range.
    pub omega_start: f64,
    /// Upper end of the ω_h range.
    pub omega_stop: f64,
    /// One family per value (default: the model's b): a list or `{ start, stop, count }`, as a
    /// `[grid]` axis (sorted, distinct).
    pub backlash: Vec<f64>,
    /// Period of the starting orbit, in forcing periods.
    pub period: u32,
    /// ω_h of the starting orbit (default: `omega.start`), inside the range.
    pub start_omega: f64,
    /// Initial arclength step (> 0).
    pub step: f64,
    /// Points per branch.
    pub max_points: u32,
    /// Levels of period-doubling branch switching (0 when `switch = false`).
    pub switch_depth: u32,
}

/// A parsed continuation file.
#[derive(Debug, Clone)]
pub struct ContinuationPlan {
    /// The file's `name`.
    pub name: String,
    /// The file as given.
    pub source_text: String,
    /// Where it came from.
    pub origin: String,
    /// The resolved model.
    pub params: Params,
    /// `[solver]`.
    pub solver: SolverSettings,
    /// `[analysis]` (its `transient_periods` settle the start orbit).
    pub analysis: AnalysisSettings,
    /// `[output]`: its `states` are the section states the branches table stores (all 12
    /// unless given).
    pub output: OutputSettings,
    /// `[continuation]`.
    pub continuation: ContinuationSettings,
    /// Hash of everything that determines the branches (not the name, output directory or
    /// comments; of `[analysis]` only `transient_periods`).
    pub fingerprint: String,
}

/// The fingerprint of a continuation file: the resolved parameters, the solver, the transient
/// that settles the start orbits, the stored states and the `[continuation]` table.
fn fingerprint(
    params: &Params,
    solver: &SolverSettings,
    analysis: &AnalysisSettings,
    states: &[&str],
    c: &ContinuationSettings,
) -> String {
    use std::fmt::Write as _;
    let mut h = Fnv64::new();
    let bits = |x: f64| format!("{:016x}", x.to_bits());
    let _ = writeln!(h, "facegear-continuation/1");
    // Only the transient settles anything here.
    let analysis =
        AnalysisSettings { transient_periods: analysis.transient_periods, ..Default::default() };
    let output =
        OutputSettings { dir: Default::default(), states: Vec::new(), state_names: Vec::new() };
    hash_settings(&mut h, params, solver, &analysis, &output);
    let _ = writeln!(h, "states={}", states.join(","));
    let ContinuationSettings {
        omega_start,
        omega_stop,
        backlash,
        period,
        start_omega,
        step,
        max_points,
        switch_depth,
    } = c;
    let _ = writeln!(
        h,
        "continuation={} {} {} {period} {} {} {max_points} {switch_depth}",
        bits(*omega_start),
        bits(*omega_stop),
        backlash.iter().map(|&b| bits(b)).collect::<Vec<_>>().join(","),
        bits(*start_omega),
        bits(*step),
    );
    h.hex()
}

/// The keys of a sweep file that mean nothing to a continuation: exit 2 naming the first given.
/// `[grid]` (the range is `continuation.omega`, the families `continuation.backlash`), `[plan]`
/// (no work units) and `[analysis] initial_states` / `seed` (each family starts from one
/// orbit, the response settled from the static equilibrium at `start_omega`).
fn reject_sweep_keys(root: &Section<'_>) -> Result<(), PlanError> {
    for (table, meaning) in [
        ("grid", "the range is continuation.omega and the families continuation.backlash"),
        ("plan", "a continuation has no work units: one family per backlash value"),
    ] {
        if let Some(t) = root.table(table, table)? {
            let (key, line) = match t.table.entries.first() {
                Some(e) => (t.key(&e.key), e.line),
                None => (table.to_string(), t.line),
            };
            return Err(PlanError::invalid(
                root.origin,
                line,
                key,
                format!("has no meaning in a continuation file ({meaning}); remove [{table}]"),
            ));
        }
    }
    if let Some(a) = root.table("analysis", "analysis")? {
        for key in ["initial_states", "seed"] {
            if let Some(e) = a.get(key) {
                return Err(a.err(
                    e.line,
                    key,
                    "has no meaning in a continuation file: each family starts from one orbit, \
                     the response settled from the static equilibrium at continuation.start_omega",
                ));
            }
        }
    }
    Ok(())
}

/// Reads a continuation file (a relative `model.params` is found beside it).
pub fn continuation_from_file(path: &Path) -> Result<ContinuationPlan, PlanError> {
    let (text, origin, base) = document::read_file(path)?;
    continuation_from_str(&text, &origin, base)
}

/// The shooting map is the period-locked one: `solver.method` must be rk4, rk6 or rk8.
fn check_shooting_method(root: &Section<'_>, solver: &SolverSettings) -> Result<(), PlanError> {
    if solver.method.scheme().is_some() {
        return Ok(());
    }
    let line = root.table("solver", "solver")?.and_then(|s| s.get("method")?.item.line);
    Err(PlanError::invalid(
        root.origin,
        line,
        "solver.method",
        format!(
            "continuation shoots with the period-locked rk4, rk6 or rk8, got `{}`",
            solver.method.as_str()
        ),
    ))
}

/// `continuation.backlash` (a grid axis: a list or `{ start, stop, count }`; the model's b when
/// absent), with the polynomial mesh checked at every value (the `[grid]` check).
fn read_backlash(c: &Section<'_>, param_set: &ParamSet) -> Result<Vec<f64>, PlanError> {
    let backlash = match c.get("backlash") {
        None => vec![param_set.params.b],
        Some(e) => read_axis(c.origin, &c.key("backlash"), &e.item, AxisRule::NonNegative)?,
    };
    for &b in &backlash {
        if let Err(m) = param_set.check_backlash(b) {
            let line = c.get("backlash").and_then(|e| e.item.line);
            let key = if c.get("backlash").is_some() { "continuation.backlash" } else { "model.b" };
            return Err(PlanError::invalid(c.origin, line, key, m));
        }
    }
    Ok(backlash)
}

/// Parses and validates a continuation file's text.
pub fn continuation_from_str(
    text: &str,
    origin: &str,
    base_dir: &Path,
) -> Result<ContinuationPlan, PlanError> {
    let table = document::parse_toml(text, origin)?;
    let root = Section { origin, path: "", table: &table, line: None };
    root.check_keys(TOP_KEYS)?;
    let (name, _) = root
        .str("name")?
        .ok_or_else(|| root.err(None, "name", "is required (a name for the run)"))?;
    let param_set = read_model(&root, base_dir)?;
    let params = param_set.params.clone();
    let solver = read_solver(&root)?;
    check_shooting_method(&root, &solver)?;
    let analysis = read_analysis(&root)?;
    reject_sweep_keys(&root)?;
    let mut output = read_output(&root, name)?;
    let states_given = root.table("output", "output")?.is_some_and(|o| o.get("states").is_some());
    if !states_given {
        output.states = (0..STATE_NAMES.len()).collect();
        output.state_names = STATE_NAMES.to_vec();
    }
    let c = root.table("continuation", "continuation")?.ok_or_else(|| {
        root.err(None, "continuation", "is required: a [continuation] table with `omega`")
    })?;
    c.check_keys(CONTINUATION_KEYS)?;
    let omega = c
        .table("omega", "continuation.omega")?
        .ok_or_else(|| c.err(c.line, "omega", "is required"))?;
    omega.check_keys(&["start", "stop"])?;
    let (start, l0) =
        omega.f64("start")?.ok_or_else(|| omega.err(omega.line, "start", "is required"))?;
    let (stop, l1) =
        omega.f64("stop")?.ok_or_else(|| omega.err(omega.line, "stop", "is required"))?;
    if !(start > 0.0) {
        return Err(omega.err(l0, "start", format!("must be > 0, got {start}")));
    }
    if !(stop > start) {
        return Err(omega.err(l1, "stop", format!("must be > start = {start}, got {stop}")));
    }
    let backlash = read_backlash(&c, &param_set)?;
    let period = c.int("period", 1, 64)?.map_or(1, |(v, _)| v as u32);
    let start_omega = match c.f64("start_omega")? {
        None => start,
        Some((w, line)) => {
            if !(w >= start && w <= stop) {
                return Err(c.err(
                    line,
                    "start_omega",
                    format!("the range [{start}, {stop}] has no start orbit: start_omega = {w} lies outside it"),
                ));
            }
            w
        }
    };
    let step = match c.f64("step")? {
        None => 0.005,
        Some((s, line)) => {
            if !(s > 0.0) {
                return Err(c.err(line, "step", format!("must be > 0, got {s}")));
            }
            s
        }
    };
    let max_points = c.int("max_points", 2, 10_000_000)?.map_or(5000, |(v, _)| v as u32);
    let switch = c.bool("switch")?.unwrap_or(true);
    let depth = c.int("switch_depth", 0, 8)?.map_or(3, |(v, _)| v as u32);
    let continuation = ContinuationSettings {
        omega_start: start,
        omega_stop: stop,
        backlash,
        period,
        start_omega,
        step,
        max_points,
        switch_depth: if switch { depth } else { 0 },
    };
    let fingerprint = fingerprint(&params, &solver, &analysis, &output.state_names, &continuation);
    Ok(ContinuationPlan {
        name: name.to_string(),
        source_text: text.to_string(),
        origin: origin.to_string(),
        params,
        solver,
        analysis,
        output,
        continuation,
        fingerprint,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "name = \"c\"\n[continuation]\nomega = { start = 0.5, stop = 2.5 }\nbacklash = [2.893]\nperiod = 1\nstart_omega = 0.5\nstep = 0.005\nmax_points = 5000\nswitch = true\n";

    fn parse(text: &str) -> Result<ContinuationPlan, PlanError> {
        continuation_from_str(text, "c.toml", Path::new("."))
    }

    #[test]
    fn the_contract_example_parses() {
        let p = parse(GOOD).unwrap();
        let c = &p.continuation;
        assert_eq!((c.omega_start, c.omega_stop, c.period, c.switch_depth), (0.5, 2.5, 1, 3));
        assert_eq!(c.backlash, vec![2.893]);
        assert_eq!((c.step, c.max_points, c.start_omega), (0.005, 5000, 0.5));
    }

    #[test]
    fn the_fingerprint_covers_the_table_not_the_name_or_comments() {
        let a = parse(GOOD).unwrap().fingerprint;
        assert_eq!(a.len(), 16);
        assert_eq!(parse(&GOOD.replace("\"c\"", "\"d\"")).unwrap().fingerprint, a);
        assert_eq!(parse(&format!("# note\n{GOOD}")).unwrap().fingerprint, a);
        for (from, to) in [("step = 0.005", "step = 0.004"), ("switch = true", "switch = false")] {
            assert_ne!(parse(&GOOD.replace(from, to)).unwrap().fingerprint, a, "{to}");
        }
    }

    #[test]
    fn bad_input_names_the_key() {
        let cases = [
            ("step = 0.005", "step = 0.0", "continuation.step"),
            ("step = 0.005", "step = -1.0", "continuation.step"),
            ("start_omega = 0.5", "start_omega = 3.0", "continuation.start_omega"),
            ("period = 1", "period = 0", "continuation.period"),
            ("switch = true", "swtich = true", "continuation.swtich"),
            ("stop = 2.5", "stop = 0.1", "continuation.omega.stop"),
        ];
        for (from, to, key) in cases {
            let err = parse(&GOOD.replace(from, to)).unwrap_err();
            assert_eq!(err.key(), Some(key), "{to}: {err}");
        }
        assert!(parse("name = \"c\"\n").unwrap_err().to_string().contains("continuation"));
    }

    #[test]
    fn backlash_is_a_grid_axis_distinct_and_sorted() {
        let with = |b: &str| parse(&GOOD.replace("backlash = [2.893]", b));
        let err = with("backlash = [2.0, 1.0, 2.0]").unwrap_err();
        assert_eq!(err.key(), Some("continuation.backlash"), "{err}");
        assert!(err.to_string().contains("duplicate value 2"), "{err}");
        let c = with("backlash = { start = 1.0, stop = 2.0, count = 3 }").unwrap().continuation;
        assert_eq!(c.backlash, vec![1.0, 1.5, 2.0]);
        assert_eq!(with("backlash = [2.0, 1.0]").unwrap().continuation.backlash, vec![1.0, 2.0]);
        assert_eq!(with("backlash = [-1.0]").unwrap_err().key(), Some("continuation.backlash[0]"));
    }

    #[test]
    fn keys_with_no_meaning_in_a_continuation_and_a_non_shooting_method_are_refused() {
        let cases = [
            ("[grid]\nbacklash = [1.0]\n", "grid.backlash"),
            ("[grid]\nomega = [1.0]\n", "grid.omega"),
            ("[plan]\nchunk_size = 4\n", "plan.chunk_size"),
            ("[analysis]\ninitial_states = 4\n", "analysis.initial_states"),
            ("[analysis]\nseed = 3\n", "analysis.seed"),
            ("[solver]\nmethod = \"gear\"\n", "solver.method"),
            ("[solver]\nmethod = \"dp5\"\n", "solver.method"),
        ];
        for (table, key) in cases {
            let err = parse(&format!("{GOOD}{table}")).unwrap_err();
            assert_eq!(err.key(), Some(key), "{table}: {err}");
        }
        assert!(parse(&format!("{GOOD}[solver]\nmethod = \"rk8\"\n")).is_ok());
    }

    #[test]
    fn output_states_are_the_stored_states_all_twelve_by_default() {
        let all = parse(GOOD).unwrap();
        assert_eq!(all.output.state_names, STATE_NAMES.to_vec());
        let two = parse(&format!("{GOOD}[output]\nstates = [\"lam\", \"y1\"]\n")).unwrap();
        assert_eq!(two.output.state_names, vec!["lam", "y1"]);
        assert_ne!(two.fingerprint, all.fingerprint);
        let err = parse(&format!("{GOOD}[output]\nstates = [\"lambda\"]\n")).unwrap_err();
        assert_eq!(err.key(), Some("output.states[0]"), "{err}");
    }
}
