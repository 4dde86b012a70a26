//! Stability files (`facegear stability FILE`): a sweep file whose `[model]`, `[solver]`,
//! `[analysis]` and `[output]` apply, with a `[stability]` table — the chart's ω_h axis, the
//! parameter axis (any `[grid]` parameter axis: a scalar model key, `eps_scale`, `e_scale`), the
//! mesh (`linear`: the in-contact linear time-varying mesh; `orbit`: the full model's period-1
//! orbit by Newton shooting) and, for a check against known answers, `system = "mathieu"`, the
//! damped Mathieu equation `x'' + 2 ζ x' + (1 + ε cos ω t) x = 0` with its `zeta` and `eps`
//! (its parameter axis is `eps` or `zeta`). Parsing and every check that needs no integration.

// `!(x > 0.0)` is deliberate: NaN fails the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::path::Path;

use facegear_core::Params;

use crate::document::{self, Section};
use crate::error::PlanError;
use crate::fingerprint::Fnv64;
use crate::grid::{read_axis, AxisRule};
use crate::params_file::{apply_axis_value, AXIS_KEYS};
use crate::plan::{hash_settings, AnalysisSettings, OutputSettings, SolverSettings};
use crate::sweep::{read_analysis, read_model, read_output, read_solver};

const TOP_KEYS: &[&str] =
    &["name", "description", "model", "solver", "analysis", "output", "stability"];

/// The keys of `[stability]`.
pub const STABILITY_KEYS: &[&str] =
    &["omega", "param", "values", "mesh", "system", "zeta", "eps", "locate", "locate_tol"];

/// The parameter axes of `system = "mathieu"`.
pub const MATHIEU_AXES: &[&str] = &["eps", "zeta"];

/// Most cells of one chart.
pub const MAX_CELLS: usize = 4_000_000;

/// Where the multipliers come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StabilityMesh {
    /// The in-contact linear time-varying mesh (the dead zone replaced by its contact branch):
    /// its one-period monodromy.
    Linear,
    /// The full model's period-1 orbit from Newton shooting.
    Orbit,
}

impl StabilityMesh {
    /// The file's name: `linear` or `orbit`.
    pub fn as_str(self) -> &'static str {
        match self {
            StabilityMesh::Linear => "linear",
            StabilityMesh::Orbit => "orbit",
        }
    }
}

/// The system the chart is of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StabilitySystem {
    /// The face-gear pair of `[model]`.
    FaceGear,
    /// The damped Mathieu equation `x'' + 2 ζ x' + (1 + ε cos ω t) x = 0` (ω is the chart's ω_h
    /// axis; the parameter axis replaces `zeta` or `eps`).
    Mathieu {
        /// Damping ratio ζ.
        zeta: f64,
        /// Relative stiffness variation ε.
        eps: f64,
    },
}

/// The `[stability]` table, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilitySettings {
    /// The system.
    pub system: StabilitySystem,
    /// The mesh (always `linear` for the Mathieu equation).
    pub mesh: StabilityMesh,
    /// The ω_h values, ascending.
    pub omegas: Vec<f64>,
    /// The parameter axis's key (also its column name).
    pub param: &'static str,
    /// Its values, ascending.
    pub values: Vec<f64>,
    /// Locate the boundaries between cells along ω_h (default true).
    pub locate: bool,
    /// Width of the final bracket of a located boundary, in ω_h (default 1e-10).
    pub locate_tol: f64,
}

/// A parsed stability file.
#[derive(Debug, Clone)]
pub struct StabilityPlan {
    /// The file's `name`.
    pub name: String,
    /// The file as given.
    pub source_text: String,
    /// Where it came from.
    pub origin: String,
    /// The resolved model (the face gear's; unused by the Mathieu equation).
    pub params: Params,
    /// `[solver]`.
    pub solver: SolverSettings,
    /// `[analysis]` (its `transient_periods` settle the orbit mode's first cell of a line).
    pub analysis: AnalysisSettings,
    /// `[output]`.
    pub output: OutputSettings,
    /// `[stability]`.
    pub stability: StabilitySettings,
    /// Hash of everything that determines the rows (not the name, comments or output keys).
    pub fingerprint: String,
}

impl StabilityPlan {
    /// The face gear's parameters on line `index` of the parameter axis.
    pub fn line_params(&self, index: usize) -> Params {
        let mut p = self.params.clone();
        if let Some(&v) = self.stability.values.get(index) {
            apply_axis_value(&mut p, self.stability.param, v);
        }
        p
    }

    /// The Mathieu coefficients `(ζ, ε)` on line `index` (the parameter axis replaces one).
    pub fn mathieu(&self, index: usize) -> Option<(f64, f64)> {
        let StabilitySystem::Mathieu { zeta, eps } = self.stability.system else { return None };
        let v = *self.stability.values.get(index)?;
        Some(if self.stability.param == "zeta" { (v, eps) } else { (zeta, v) })
    }
}

fn fingerprint(
    params: &Params,
    solver: &SolverSettings,
    analysis: &AnalysisSettings,
    s: &StabilitySettings,
) -> String {
    use std::fmt::Write as _;
    let mut h = Fnv64::new();
    let bits = |x: f64| format!("{:016x}", x.to_bits());
    let list = |v: &[f64]| v.iter().map(|&x| bits(x)).collect::<Vec<_>>().join(",");
    let _ = writeln!(h, "facegear-stability/1");
    // Only the transient of the orbit mode changes rows; the stored states do not.
    let transient = match s.mesh {
        StabilityMesh::Orbit => analysis.transient_periods,
        StabilityMesh::Linear => 0,
    };
    let analysis = AnalysisSettings { transient_periods: transient, ..Default::default() };
    let output =
        OutputSettings { dir: Default::default(), states: Vec::new(), state_names: Vec::new() };
    hash_settings(&mut h, params, solver, &analysis, &output);
    let StabilitySettings { system, mesh, omegas, param, values, locate, locate_tol } = s;
    let system = match system {
        StabilitySystem::FaceGear => "face-gear".to_string(),
        StabilitySystem::Mathieu { zeta, eps } => format!("mathieu {} {}", bits(*zeta), bits(*eps)),
    };
    let _ = writeln!(
        h,
        "stability={system} {} omega={} {param}={} locate={locate} {}",
        mesh.as_str(),
        list(omegas),
        list(values),
        bits(*locate_tol)
    );
    h.hex()
}

/// Reads a stability file (a relative `model.params` is found beside it).
pub fn stability_from_file(path: &Path) -> Result<StabilityPlan, PlanError> {
    let (text, origin, base) = document::read_file(path)?;
    stability_from_str(&text, &origin, base)
}

/// A finite coefficient of the Mathieu equation (`zeta ≥ 0`, `eps` any finite value).
fn mathieu_coefficient(s: &Section<'_>, key: &str, default: f64) -> Result<f64, PlanError> {
    match s.f64(key)? {
        None => Ok(default),
        Some((v, line)) if !v.is_finite() || (key == "zeta" && v < 0.0) => Err(s.err(
            line,
            key,
            format!("must be a finite number{}, got {v}", if key == "zeta" { " ≥ 0" } else { "" }),
        )),
        Some((v, _)) => Ok(v),
    }
}

/// The system, the mesh and the parameter axis of `[stability]`.
fn read_system(
    s: &Section<'_>,
    params: &Params,
) -> Result<(StabilitySystem, StabilityMesh, &'static str, Vec<f64>), PlanError> {
    let system = match s.str("system")? {
        None | Some(("face-gear", _)) => None,
        Some(("mathieu", _)) => Some(StabilitySystem::Mathieu {
            zeta: mathieu_coefficient(s, "zeta", 0.0)?,
            eps: mathieu_coefficient(s, "eps", 0.0)?,
        }),
        Some((v, line)) => {
            return Err(s.err(
                line,
                "system",
                format!("expected \"face-gear\" or \"mathieu\", got \"{v}\""),
            ))
        }
    };
    if system.is_none() {
        for key in ["zeta", "eps"] {
            if let Some(e) = s.get(key) {
                return Err(s.err(e.line, key, "is a coefficient of system = \"mathieu\"; the face gear's parameters go in [model]"));
            }
        }
    }
    let mesh = match s.str("mesh")? {
        None | Some(("linear", _)) => StabilityMesh::Linear,
        Some(("orbit", line)) if system.is_some() => {
            return Err(s.err(line, "mesh", "the Mathieu equation is linear: mesh = \"linear\""))
        }
        Some(("orbit", _)) => StabilityMesh::Orbit,
        Some((v, line)) => {
            return Err(s.err(
                line,
                "mesh",
                format!("expected \"linear\" or \"orbit\", got \"{v}\""),
            ))
        }
    };
    let allowed: &[&'static str] = if system.is_some() { MATHIEU_AXES } else { AXIS_KEYS };
    let (name, line) = s
        .str("param")?
        .ok_or_else(|| s.err(s.line, "param", "is required (the chart's second axis)"))?;
    let Some(&param) = allowed.iter().find(|k| **k == name) else {
        return Err(s.err(
            line,
            "param",
            format!("`{name}` is not a parameter axis here; one of {}", allowed.join(", ")),
        ));
    };
    let entry = s.get("values").ok_or_else(|| s.err(s.line, "values", "is required"))?;
    let rule = if param.ends_with("_scale") || param == "zeta" {
        AxisRule::NonNegative
    } else {
        AxisRule::Any
    };
    let values = read_axis(s.origin, &s.key("values"), &entry.item, rule)?;
    if system.is_none() {
        for &v in &values {
            let mut p = params.clone();
            apply_axis_value(&mut p, param, v);
            p.validate().map_err(|err| {
                s.err(
                    entry.item.line,
                    "values",
                    format!("{param} = {v} gives invalid parameters: {err}"),
                )
            })?;
        }
    }
    Ok((system.unwrap_or(StabilitySystem::FaceGear), mesh, param, values))
}

/// Parses and validates a stability file's text.
pub fn stability_from_str(
    text: &str,
    origin: &str,
    base_dir: &Path,
) -> Result<StabilityPlan, PlanError> {
    let table = document::parse_toml(text, origin)?;
    let root = Section { origin, path: "", table: &table, line: None };
    root.check_keys(TOP_KEYS)?;
    let (name, _) = root
        .str("name")?
        .ok_or_else(|| root.err(None, "name", "is required (a name for the run)"))?;
    let params = read_model(&root, base_dir)?.params;
    let solver = read_solver(&root)?;
    let analysis = read_analysis(&root)?;
    let output = read_output(&root, name)?;
    let s = root.table("stability", "stability")?.ok_or_else(|| {
        root.err(
            None,
            "stability",
            "is required: a [stability] table with `omega`, `param` and `values`",
        )
    })?;
    s.check_keys(STABILITY_KEYS)?;
    let omega = s.get("omega").ok_or_else(|| s.err(s.line, "omega", "is required"))?;
    let omegas = read_axis(origin, &s.key("omega"), &omega.item, AxisRule::Positive)?;
    let (system, mesh, param, values) = read_system(&s, &params)?;
    if omegas.len().saturating_mul(values.len()) > MAX_CELLS {
        return Err(s.err(
            omega.line,
            "omega",
            format!(
                "the chart has {} × {} cells; at most {MAX_CELLS} are allowed",
                omegas.len(),
                values.len()
            ),
        ));
    }
    let locate = s.bool("locate")?.unwrap_or(true);
    let locate_tol = match s.f64("locate_tol")? {
        None => 1e-10,
        Some((v, line)) if !(v > 0.0 && v < 1.0) => {
            return Err(s.err(line, "locate_tol", format!("must be in (0, 1), got {v}")))
        }
        Some((v, _)) => v,
    };
    let stability = StabilitySettings { system, mesh, omegas, param, values, locate, locate_tol };
    let fingerprint = fingerprint(&params, &solver, &analysis, &stability);
    Ok(StabilityPlan {
        name: name.to_string(),
        source_text: text.to_string(),
        origin: origin.to_string(),
        params,
        solver,
        analysis,
        output,
        stability,
        fingerprint,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "name = \"s\"\n[stability]\nomega = { start = 0.3, stop = 3.0, count = 10 }\nparam = \"eps_scale\"\nvalues = { start = 0.0, stop = 2.0, count = 5 }\nmesh = \"linear\"\n";
    const MATHIEU: &str = "name = \"m\"\n[stability]\nsystem = \"mathieu\"\nzeta = 0.02\nomega = [1.8, 2.0]\nparam = \"eps\"\nvalues = [0.2, 0.3]\n";

    fn parse(text: &str) -> Result<StabilityPlan, PlanError> {
        stability_from_str(text, "s.toml", Path::new("."))
    }

    #[test]
    fn the_contract_example_parses() {
        let p = parse(GOOD).unwrap();
        let s = &p.stability;
        assert_eq!((s.omegas.len(), s.values.len(), s.param), (10, 5, "eps_scale"));
        assert_eq!(
            (s.mesh, s.system, s.locate),
            (StabilityMesh::Linear, StabilitySystem::FaceGear, true)
        );
        assert_eq!(p.line_params(4).eps[0], 2.0 * Params::default().eps[0]);
        assert_eq!(p.mathieu(0), None);
        let m = parse(MATHIEU).unwrap();
        assert_eq!(m.stability.system, StabilitySystem::Mathieu { zeta: 0.02, eps: 0.0 });
        assert_eq!(m.mathieu(1), Some((0.02, 0.3)));
        let z = parse(
            &MATHIEU
                .replace("param = \"eps\"", "param = \"zeta\"")
                .replace("zeta = 0.02", "eps = 0.3"),
        )
        .unwrap();
        assert_eq!(z.mathieu(0), Some((0.2, 0.3)));
    }

    #[test]
    fn the_fingerprint_covers_the_table_not_the_name() {
        let a = parse(GOOD).unwrap().fingerprint;
        assert_eq!(parse(&GOOD.replace("\"s\"", "\"t\"")).unwrap().fingerprint, a);
        for (from, to) in [
            ("count = 10", "count = 11"),
            ("mesh = \"linear\"", "mesh = \"orbit\""),
            ("stop = 2.0", "stop = 1.5"),
        ] {
            assert_ne!(parse(&GOOD.replace(from, to)).unwrap().fingerprint, a, "{to}");
        }
        // The transient changes the orbit mode's rows only.
        let lin = |t: &str| {
            parse(&format!("{GOOD}[analysis]\ntransient_periods = {t}\n")).unwrap().fingerprint
        };
        assert_eq!(lin("100"), lin("200"));
        let orbit = GOOD.replace("mesh = \"linear\"", "mesh = \"orbit\"");
        let orb = |t: &str| {
            parse(&format!("{orbit}[analysis]\ntransient_periods = {t}\n")).unwrap().fingerprint
        };
        assert_ne!(orb("100"), orb("200"));
    }

    #[test]
    fn bad_input_names_the_key() {
        let cases = [
            (GOOD, "param = \"eps_scale\"", "param = \"eps\"", "stability.param"),
            (GOOD, "param = \"eps_scale\"", "param = \"b\"", "stability.param"),
            (GOOD, "mesh = \"linear\"", "mesh = \"exact\"", "stability.mesh"),
            (GOOD, "start = 0.3", "start = -0.3", "stability.omega.start"),
            (
                GOOD,
                "mesh = \"linear\"",
                "mesh = \"linear\"\nlocate_tol = 0.0",
                "stability.locate_tol",
            ),
            (GOOD, "mesh = \"linear\"", "mesh = \"linear\"\nzeta = 0.1", "stability.zeta"),
            (GOOD, "mesh = \"linear\"", "msh = \"linear\"", "stability.msh"),
            (GOOD, "start = 0.0", "start = -1.0", "stability.values.start"),
            (MATHIEU, "param = \"eps\"", "param = \"eps_scale\"", "stability.param"),
            (MATHIEU, "zeta = 0.02", "zeta = -0.02", "stability.zeta"),
            (
                MATHIEU,
                "system = \"mathieu\"",
                "system = \"mathieu\"\nmesh = \"orbit\"",
                "stability.mesh",
            ),
            (MATHIEU, "system = \"mathieu\"", "system = \"duffing\"", "stability.system"),
        ];
        for (base, from, to, key) in cases {
            let text = base.replace(from, to);
            assert_ne!(text, base, "{to}");
            let err = parse(&text).unwrap_err();
            assert_eq!(err.key(), Some(key), "{to}: {err}");
        }
        assert_eq!(parse("name = \"s\"\n").unwrap_err().key(), Some("stability"));
        let no_values = GOOD.replace("values = { start = 0.0, stop = 2.0, count = 5 }\n", "");
        assert_eq!(parse(&no_values).unwrap_err().key(), Some("stability.values"));
        // A value that makes the parameters invalid (a negative damping ratio).
        let zeta = GOOD
            .replace("\"eps_scale\"", "\"zeta_m\"")
            .replace("start = 0.0, stop = 2.0", "start = -1.0, stop = 2.0");
        assert_eq!(parse(&zeta).unwrap_err().key(), Some("stability.values"));
    }
}
