//! Sweep files (docs/reference/sweep-file.md): parsing, validation (every error names the
//! key
//! and the line) and resolution into a [`Plan`].

use std::path::{Path, PathBuf};

use crate::document::{self, as_list, as_str, Section, Value};
use crate::error::{suggest, PlanError};
use crate::grid::{read_axis, AxisRule};
use crate::limits::{self, IntLimit, RealLimit};
use crate::params_file::{
    apply_axis_value, has_physical, load_param_set, non_scalar_hint, physical_set,
    read_param_table, ParamSet, AXIS_KEYS,
};
use crate::plan::{
    fingerprint, AnalysisSettings, ChainAxis, DirectionMode, GridSummary, JobIndex, Method,
    OutputSettings, ParamAxis, Plan, SolverSettings, SpeedAxis, UnitSettings, MAX_PARAM_AXES,
    STATE_NAMES,
};

/// The embedded default sweep (`sweeps/default.toml`), run by `facegear sweep` without a file.
pub const DEFAULT_SWEEP: &str = include_str!("../../../sweeps/default.toml");

/// The origin reported for [`DEFAULT_SWEEP`].
pub const DEFAULT_ORIGIN: &str = "<built-in default sweep>";

/// Most jobs one plan may have.
pub const MAX_JOBS: usize = 10_000_000;

const TOP_KEYS: &[&str] =
    &["name", "description", "model", "grid", "solver", "analysis", "output", "plan"];

/// The plan of [`DEFAULT_SWEEP`].
pub fn default_plan() -> Result<Plan, PlanError> {
    plan_from_str(DEFAULT_SWEEP, DEFAULT_ORIGIN, Path::new("."))
}

/// Reads a sweep file; a `model.params` file is found relative to the sweep file's directory.
pub fn plan_from_file(path: &Path) -> Result<Plan, PlanError> {
    let (text, origin, base) = document::read_file(path)?;
    plan_from_str(&text, &origin, base)
}

/// Parses and validates a sweep file's text into a [`Plan`]. `origin` names it in errors;
/// `base_dir` is where a relative `model.params` path is looked up.
pub fn plan_from_str(text: &str, origin: &str, base_dir: &Path) -> Result<Plan, PlanError> {
    let table = document::parse_toml(text, origin)?;
    let root = Section { origin, path: "", table: &table, line: None };
    root.check_keys(TOP_KEYS)?;

    let (name, _) = root
        .str("name")?
        .ok_or_else(|| root.err(None, "name", "is required (a name for the sweep)"))?;
    let name_line = root.get("name").and_then(|e| e.item.line);
    check_name(origin, name_line, name)?;
    let description = root.str("description")?.map(|(s, _)| s.to_string());

    let param_set = read_model(&root, base_dir)?;
    let grid = read_grid(&root, &param_set)?;
    let params = param_set.params;
    let solver = read_solver(&root)?;
    check_method_mesh(&root, &solver, &params)?;
    let analysis = read_analysis(&root)?;
    check_locate_tol(&root, &analysis, &grid)?;
    let output = read_output(&root, name)?;
    let layout = read_layout(&root)?;

    let fingerprint = fingerprint(
        &params,
        &solver,
        &analysis,
        &output,
        JobIndex { grid: &grid, settings: &layout },
    );
    Ok(Plan {
        name: name.to_string(),
        description,
        source_text: text.to_string(),
        origin: origin.to_string(),
        params,
        solver,
        analysis,
        output,
        layout,
        grid,
        fingerprint,
    })
}

/// `[analysis] locate_tol` must be below the grid step of every axis bifurcations are located
/// on (ω_h, and backlash when it has more than one value): the smallest gap between neighbours.
fn check_locate_tol(
    root: &Section<'_>,
    analysis: &AnalysisSettings,
    grid: &GridSummary,
) -> Result<(), PlanError> {
    let step = |v: &[f64]| v.windows(2).map(|w| (w[1] - w[0]).abs()).fold(f64::INFINITY, f64::min);
    let (w, b) = (step(&grid.omegas), step(&grid.backlashes));
    let (axis, smallest) = if w <= b { ("omega", w) } else { ("backlash", b) };
    if analysis.locate && smallest.is_finite() && analysis.locate_tol >= smallest {
        let line =
            sub(root, "analysis")?.and_then(|a| a.get("locate_tol").and_then(|e| e.item.line));
        return Err(PlanError::invalid(
            root.origin,
            line,
            limits::LOCATE_TOL.key,
            format!(
                "must be below the grid step ({smallest:.3e} on {axis}), got {}",
                analysis.locate_tol
            ),
        ));
    }
    Ok(())
}

fn check_name(origin: &str, line: Option<usize>, name: &str) -> Result<(), PlanError> {
    let ok = !name.is_empty()
        && name.len() <= 128
        && name != "."
        && name != ".."
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'));
    if ok {
        Ok(())
    } else {
        Err(PlanError::invalid(
            origin,
            line,
            "name",
            format!("must be 1 to 128 characters from [A-Za-z0-9._-] (and not `.` or `..`), got \"{name}\""),
        ))
    }
}

fn sub<'a>(root: &Section<'a>, key: &'a str) -> Result<Option<Section<'a>>, PlanError> {
    root.table(key, key)
}

/// `[model]`: `params = "FILE"`, parameter overrides, or `[model.physical]`.
pub(crate) fn read_model(root: &Section<'_>, base_dir: &Path) -> Result<ParamSet, PlanError> {
    let Some(model) = sub(root, "model")? else {
        return Ok(ParamSet::default());
    };
    let base = match model.str("params")? {
        None => ParamSet::default(),
        Some((file, line)) => {
            if let Some(p) = has_physical(&model) {
                return Err(model.err(
                    p.line,
                    "physical",
                    format!(
                        "cannot be combined with `model.params` (line {}): give one or the other",
                        line.unwrap_or(0)
                    ),
                ));
            }
            let path = base_dir.join(file);
            load_param_set(&path).map_err(|e| match e {
                PlanError::Io { path, cause, .. } => PlanError::Io {
                    origin: model.origin.to_string(),
                    line,
                    key: model.key("params"),
                    path,
                    cause,
                },
                PlanError::Invalid { origin, line: None, key, message } if key == "file" => {
                    PlanError::invalid(
                        model.origin,
                        line,
                        model.key("params"),
                        format!("{origin}: {message}"),
                    )
                }
                other => other,
            })?
        }
    };
    read_param_table(&model, base, true)
}

/// The keys `[grid]` takes besides the parameter axes.
const GRID_KEYS: &[&str] = &["omega", "backlash", "direction", "chain", "rpm", "mesh_hz"];

/// `[grid]`: `omega` (or `rpm` / `mesh_hz` with a physical set), `backlash`, up to
/// [`MAX_PARAM_AXES`] parameter axes, `direction` and `chain`.
fn read_grid(root: &Section<'_>, param_set: &ParamSet) -> Result<GridSummary, PlanError> {
    let params = &param_set.params;
    let grid = sub(root, "grid")?.ok_or_else(|| {
        root.err(None, "grid", "is required: a [grid] table with at least `omega`")
    })?;
    for e in grid.table.entries.iter().filter(|e| !GRID_KEYS.contains(&e.key.as_str())) {
        if let Some(hint) = non_scalar_hint(&e.key) {
            return Err(grid.err(e.line, &e.key, format!("cannot be a grid axis: {hint}")));
        }
    }
    let allowed: Vec<&str> = GRID_KEYS.iter().chain(AXIS_KEYS).copied().collect();
    grid.check_keys(&allowed)?;

    let speed_entries: Vec<&crate::document::Entry> =
        ["rpm", "mesh_hz"].iter().filter_map(|k| grid.get(k)).collect();
    if speed_entries.len() > 1 {
        return Err(grid.err(
            speed_entries[1].line,
            "mesh_hz",
            "give `rpm` or `mesh_hz`, not both",
        ));
    }
    let (omegas, speed) = match (grid.get("omega"), speed_entries.first()) {
        (Some(_), Some(sp)) => {
            return Err(grid.err(
                sp.line,
                &sp.key,
                "gives ω_h as a physical speed: give `omega` or it, not both",
            ))
        }
        (Some(omega), None) => {
            (read_axis(grid.origin, &grid.key("omega"), &omega.item, AxisRule::Positive)?, None)
        }
        (None, Some(sp)) => {
            let key: &'static str = if sp.key == "rpm" { "rpm" } else { "mesh_hz" };
            let values = read_axis(grid.origin, &grid.key(key), &sp.item, AxisRule::Positive)?;
            let phys = root
                .table("model", "model")?
                .map(|m| physical_set(&m))
                .transpose()?
                .flatten()
                .ok_or_else(|| {
                    grid.err(
                        sp.line,
                        key,
                        "needs a physical parameter set ([model.physical]) to convert to ω_h",
                    )
                })?;
            let omega_n = phys.omega_n();
            let factor = speed_factor(key, phys.z1, omega_n);
            let omegas = values.iter().map(|v| v * factor).collect();
            (omegas, Some(SpeedAxis { key, values, factor, omega_n, z1: phys.z1 }))
        }
        (None, None) => return Err(grid.err(grid.line, "omega", "is required")),
    };
    let backlashes = match grid.get("backlash") {
        None => vec![params.b],
        Some(e) => read_axis(grid.origin, &grid.key("backlash"), &e.item, AxisRule::NonNegative)?,
    };
    // The polynomial mesh at every backlash value: explicit coefficients only at their own b,
    // a fit only below poly_range.
    for &b in &backlashes {
        if let Err(m) = param_set.check_backlash(b) {
            let (key, line) = match grid.get("backlash") {
                Some(e) => (grid.key("backlash"), e.item.line),
                None => ("model.b".to_string(), None),
            };
            return Err(PlanError::invalid(grid.origin, line, key, m));
        }
    }
    let mut axes: Vec<ParamAxis> = Vec::new();
    for e in grid.table.entries.iter() {
        let Some(&key) = AXIS_KEYS.iter().find(|k| **k == e.key) else { continue };
        if axes.len() == MAX_PARAM_AXES {
            return Err(grid.err(
                e.line,
                key,
                format!("at most {MAX_PARAM_AXES} parameter axes besides omega and backlash"),
            ));
        }
        let rule = if key.ends_with("_scale") { AxisRule::NonNegative } else { AxisRule::Any };
        let full = grid.key(key);
        let values = read_axis(grid.origin, &full, &e.item, rule)?;
        for &v in &values {
            let mut p = params.clone();
            apply_axis_value(&mut p, key, v);
            p.validate().map_err(|err| {
                grid.err(e.item.line, key, format!("the value {v} gives invalid parameters: {err}"))
            })?;
        }
        axes.push(ParamAxis { key, values });
    }
    // The swept keys in file order of their kind (ω_h or its speed key, backlash, the
    // parameter axes); the first past the limit is named, with its line.
    let omega_key = speed.as_ref().map_or("omega", |s| s.key);
    let swept: Vec<&str> = [(omega_key, omegas.len()), ("backlash", backlashes.len())]
        .into_iter()
        .chain(axes.iter().map(|a| (a.key, a.values.len())))
        .filter(|&(_, n)| n > 1)
        .map(|(k, _)| k)
        .collect();
    if swept.len() > 3 {
        let key = swept[3];
        return Err(grid.err(
            grid.get(key).and_then(|e| e.line),
            key,
            format!(
                "at most three axes may have more than one value; this grid sweeps {}: {}",
                swept.len(),
                swept.join(", ")
            ),
        ));
    }
    let direction = match grid.str("direction")? {
        None => DirectionMode::Independent,
        Some((s, line)) => DirectionMode::parse(s).ok_or_else(|| {
            grid.err(
                line,
                "direction",
                format!("expected \"independent\", \"up\", \"down\" or \"both\", got \"{s}\""),
            )
        })?,
    };
    let chain = match grid.str("chain")? {
        None => ChainAxis::Omega,
        Some(("omega", _)) => ChainAxis::Omega,
        Some((k, _)) if speed.as_ref().is_some_and(|sp| sp.key == k) => ChainAxis::Omega,
        Some(("backlash", _)) => ChainAxis::Backlash,
        Some((k, line)) => match axes.iter().position(|a| a.key == k) {
            Some(i) => ChainAxis::Param(i),
            None => {
                let mut names: Vec<&str> =
                    vec![speed.as_ref().map_or("omega", |s| s.key), "backlash"];
                names.extend(axes.iter().map(|a| a.key));
                return Err(grid.err(
                    line,
                    "chain",
                    format!("`{k}` is not an axis of this grid; the axes are {}", names.join(", ")),
                ));
            }
        },
    };
    let mut total =
        omegas.len().saturating_mul(backlashes.len()).saturating_mul(direction.directions().len());
    for a in &axes {
        total = total.saturating_mul(a.values.len());
    }
    if total > crate::MAX_JOBS {
        let mut shape = format!("{} omega x {} backlash", omegas.len(), backlashes.len());
        for a in &axes {
            shape.push_str(&format!(" x {} {}", a.values.len(), a.key));
        }
        return Err(grid.err(
            grid.line,
            "omega",
            format!(
                "the grid has {total} jobs ({shape} x {} directions); at most {} are allowed",
                direction.directions().len(),
                crate::MAX_JOBS
            ),
        ));
    }
    Ok(GridSummary { omegas, backlashes, direction, axes, chain, speed })
}

/// ω_h per unit of a physical speed key (docs/model.md "Scaling": ω_h = Ω_h / ω_n, the mesh
/// frequency Ω_h = 2π × pinion speed in rev/s × z1, or 2π × the mesh frequency in Hz).
pub fn speed_factor(key: &str, z1: f64, omega_n: f64) -> f64 {
    let tau = 2.0 * std::f64::consts::PI;
    match key {
        "rpm" => tau * z1 / 60.0 / omega_n,
        _ => tau / omega_n,
    }
}

/// An optional integer setting in its [`IntLimit`], or `default`.
fn int_or(
    sec: Option<&Section<'_>>,
    key: &str,
    limit: IntLimit,
    default: i64,
) -> Result<i64, PlanError> {
    match sec {
        Some(s) => Ok(s.int(key, limit.min, limit.max)?.map_or(default, |(v, _)| v)),
        None => Ok(default),
    }
}

/// `[solver]`.
pub(crate) fn read_solver(root: &Section<'_>) -> Result<SolverSettings, PlanError> {
    let d = SolverSettings::default();
    let Some(s) = sub(root, "solver")? else {
        return Ok(d);
    };
    s.check_keys(&["method", "steps_per_period", "max_step", "rtol", "atol", "max_steps"])?;
    let method = match s.str("method")? {
        None => d.method,
        Some((m, line)) => Method::parse(m).ok_or_else(|| {
            s.err(
                line,
                "method",
                format!("expected \"gear\", \"dp5\", \"rk4\", \"rk6\", \"rk8\" or \"affine\", got \"{m}\""),
            )
        })?,
    };
    let real = |limit: &RealLimit, key: &str| -> Result<Option<(f64, Option<usize>)>, PlanError> {
        match s.f64(key)? {
            Some((v, line)) => match limit.check(v) {
                Ok(()) => Ok(Some((v, line))),
                Err(m) => Err(s.err(line, key, m)),
            },
            None => Ok(None),
        }
    };
    let rtol = real(&limits::RTOL, "rtol")?.map_or(d.rtol, |(v, _)| v);
    let atol = real(&limits::ATOL, "atol")?.map_or(d.atol, |(v, _)| v);
    let max_step = match real(&limits::MAX_STEP, "max_step")? {
        None => None,
        Some((_, line)) if method.is_fixed_step() && s.get("steps_per_period").is_some() => {
            return Err(s.err(
                line,
                "max_step",
                format!(
                    "{} takes either steps_per_period (fixed) or max_step (steps per period from ω_h), not both",
                    method.as_str()
                ),
            ));
        }
        Some((v, _)) => Some(v),
    };
    Ok(SolverSettings {
        method,
        steps_per_period: int_or(
            Some(&s),
            "steps_per_period",
            limits::STEPS_PER_PERIOD,
            i64::from(d.steps_per_period),
        )? as u32,
        max_step,
        rtol,
        atol,
        max_steps: int_or(Some(&s), "max_steps", limits::MAX_STEPS, d.max_steps as i64)? as u64,
    })
}

/// A method that takes the exact dead zone only (`affine`) with the poly7 mesh: an error
/// naming `method` and `backlash`.
pub(crate) fn check_method_mesh(
    root: &Section<'_>,
    solver: &SolverSettings,
    params: &facegear_core::Params,
) -> Result<(), PlanError> {
    if solver.method.needs_dead_zone() && params.backlash == facegear_core::BacklashModel::Poly7 {
        let message = format!(
            "\"{}\" propagates the exact dead zone only (it is piecewise linear), but the model's backlash = \"poly7\"; use backlash = \"deadzone\" or another method",
            solver.method.as_str()
        );
        return Err(match sub(root, "solver")? {
            Some(s) => s.err(s.get("method").and_then(|e| e.item.line), "method", message),
            None => root.err(None, "solver.method", message),
        });
    }
    Ok(())
}

/// `[analysis]`.
pub(crate) fn read_analysis(root: &Section<'_>) -> Result<AnalysisSettings, PlanError> {
    let d = AnalysisSettings::default();
    let a = sub(root, "analysis")?;
    if let Some(a) = &a {
        a.check_keys(&[
            "transient_periods",
            "record_periods",
            "samples_per_period",
            "max_period",
            "lyapunov",
            "max_transient_periods",
            "locate",
            "locate_tol",
            "initial_states",
            "seed",
        ])?;
    }
    let a = a.as_ref();
    let transient =
        int_or(a, "transient_periods", limits::TRANSIENT_PERIODS, i64::from(d.transient_periods))?
            as u32;
    let record =
        int_or(a, "record_periods", limits::RECORD_PERIODS, i64::from(d.record_periods))? as u32;
    let samples = int_or(
        a,
        "samples_per_period",
        limits::SAMPLES_PER_PERIOD,
        i64::from(d.samples_per_period),
    )? as u32;
    // Unset, max_period is the default capped at record_periods / 2; set, it must fit.
    let default_max = d.max_period.min(record / 2);
    let max_period = int_or(a, "max_period", limits::MAX_PERIOD, i64::from(default_max))? as u32;
    if max_period > record / 2 {
        let line = a.and_then(|a| a.get("max_period")).and_then(|e| e.item.line);
        return Err(PlanError::invalid(
            root.origin,
            line,
            "analysis.max_period",
            format!(
                "must be <= record_periods / 2 = {} (a period-n orbit needs 2n recorded periods), got {max_period}",
                record / 2
            ),
        ));
    }
    let lyapunov = match a {
        Some(a) => a.bool("lyapunov")?.unwrap_or(d.lyapunov),
        None => d.lyapunov,
    };
    let default_cap = i64::from(transient).saturating_mul(10).min(100_000_000);
    let max_transient =
        int_or(a, "max_transient_periods", limits::MAX_TRANSIENT_PERIODS, default_cap)? as u32;
    if max_transient < transient {
        let line = a.and_then(|a| a.get("max_transient_periods")).and_then(|e| e.item.line);
        return Err(PlanError::invalid(
            root.origin,
            line,
            "analysis.max_transient_periods",
            format!("must be >= transient_periods = {transient}, got {max_transient}"),
        ));
    }
    let locate = match a {
        Some(a) => a.bool("locate")?.unwrap_or(d.locate),
        None => d.locate,
    };
    let locate_tol = match a.map(|a| a.f64("locate_tol")).transpose()?.flatten() {
        None => d.locate_tol,
        Some((v, line)) => match limits::LOCATE_TOL.check(v) {
            Ok(()) => v,
            Err(m) => return Err(PlanError::invalid(root.origin, line, limits::LOCATE_TOL.key, m)),
        },
    };
    let initial_states =
        int_or(a, "initial_states", limits::INITIAL_STATES, i64::from(d.initial_states))? as u32;
    let seed = int_or(a, "seed", limits::SEED, d.seed as i64)? as u64;
    Ok(AnalysisSettings {
        initial_states,
        seed,
        locate,
        locate_tol,
        max_transient_periods: max_transient,
        transient_periods: transient,
        record_periods: record,
        samples_per_period: samples,
        max_period,
        lyapunov,
    })
}

/// `[output]`.
pub(crate) fn read_output(root: &Section<'_>, name: &str) -> Result<OutputSettings, PlanError> {
    let default_states = ["lam", "dlam"];
    let o = sub(root, "output")?;
    if let Some(o) = &o {
        o.check_keys(&["dir", "states"])?;
    }
    let dir = match o.as_ref().map(|o| o.str("dir")).transpose()?.flatten() {
        None => PathBuf::from(format!("results/{name}")),
        Some(("", line)) => {
            return Err(PlanError::invalid(root.origin, line, "output.dir", "must not be empty"))
        }
        Some((d, _)) => PathBuf::from(d),
    };
    let mut states = Vec::new();
    match o.as_ref().and_then(|o| o.get("states")) {
        None => states
            .extend(default_states.iter().filter_map(|s| STATE_NAMES.iter().position(|n| n == s))),
        Some(e) => {
            let key = "output.states";
            match &e.item.value {
                Value::Str(s) if s == "all" => states.extend(0..STATE_NAMES.len()),
                Value::Str(s) => {
                    return Err(PlanError::invalid(
                        root.origin,
                        e.item.line,
                        key,
                        format!("expected \"all\" or a list of state names, got \"{s}\""),
                    ))
                }
                _ => {
                    let items = as_list(root.origin, key, &e.item)?;
                    if items.is_empty() {
                        return Err(PlanError::invalid(
                            root.origin,
                            e.item.line,
                            key,
                            "the list is empty",
                        ));
                    }
                    for (i, it) in items.iter().enumerate() {
                        let k = format!("{key}[{i}]");
                        let s = as_str(root.origin, &k, it)?;
                        let idx = STATE_NAMES.iter().position(|n| *n == s).ok_or_else(|| {
                            let hint = match s {
                                "lambda" => Some("lam"),
                                "dlambda" => Some("dlam"),
                                _ => suggest(s, &STATE_NAMES),
                            };
                            let hint =
                                hint.map_or(String::new(), |h| format!(" (did you mean `{h}`?)"));
                            PlanError::invalid(
                                root.origin,
                                it.line,
                                &k,
                                format!(
                                    "unknown state `{s}`{hint}; states are {}",
                                    STATE_NAMES.join(", ")
                                ),
                            )
                        })?;
                        if states.contains(&idx) {
                            return Err(PlanError::invalid(
                                root.origin,
                                it.line,
                                &k,
                                format!("state `{s}` is listed twice"),
                            ));
                        }
                        states.push(idx);
                    }
                }
            }
        }
    }
    let state_names = states.iter().map(|&i| STATE_NAMES[i]).collect();
    Ok(OutputSettings { dir, states, state_names })
}

/// `[plan]` (facegear's extension): work-unit layout.
fn read_layout(root: &Section<'_>) -> Result<UnitSettings, PlanError> {
    let d = UnitSettings::default();
    let p = sub(root, "plan")?;
    if let Some(p) = &p {
        p.check_keys(&["chunk_size", "segment_length", "warmup"])?;
    }
    let p = p.as_ref();
    Ok(UnitSettings {
        chunk_size: int_or(p, "chunk_size", limits::CHUNK_SIZE, i64::from(d.chunk_size))? as u32,
        segment_length: int_or(
            p,
            "segment_length",
            limits::SEGMENT_LENGTH,
            i64::from(d.segment_length),
        )? as u32,
        warmup: int_or(p, "warmup", limits::WARMUP, i64::from(d.warmup))? as u32,
    })
}
