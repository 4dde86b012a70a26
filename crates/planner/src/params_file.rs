//! Parameter files (TOML or JSON) and the `[model]` overrides of a sweep file: keys, types,
//! finiteness and ranges checked, every error naming the key (and the line in TOML).
//!
//! A table of parameters is read as one of three kinds, told apart by its keys:
//! - **dimensionless** (the keys of `tests/data/params/default.json` plus `f1v_amp`,
//!   `f1v_phase`): applied on top of a base set ([`Params::default`] for a file);
//! - **physical, nested**: a `[physical]` table (`"physical": {…}` in JSON) with the keys of
//!   `tests/data/params/dimensional.json`, applied on top of [`PhysicalParams::default`] and
//!   converted with [`PhysicalParams::to_dimensionless`] (docs/model.md, "Scaling");
//! - **physical, flat**: the keys of `tests/data/params/dimensional.json` at the top, as in that
//!   file itself; recognised by any key that only the physical set has (`km`, `I1`, `Ak`, …).
//!
//! Keys both sets share (`alpha_deg`, `delta_deg`, `theta_k`, `theta_e`, `b`, `backlash`,
//! `rot_coupling`, `poly_range`, `poly_coeffs`) take the units of the kind being read (`b` is in
//! metres in a physical set). Mixing the kinds is an error, except that `f1v_amp` and
//! `f1v_phase`, which have no physical counterpart, may accompany a physical set.
//! `poly_coeffs = "fit"` (or JSON `null`) asks for the fitted polynomial instead of explicit
//! coefficients.

use std::collections::HashMap;
use std::path::Path;

use facegear_core::{BacklashModel, ParamError, Params, PhysicalParams, RotCoupling};

use crate::document::{self, as_f64, as_f64_list, as_str, Entry, Item, Section, Table, Value};
use crate::error::{unknown_key_message, PlanError};

/// The syntax of a parameter file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// TOML (`.toml`).
    Toml,
    /// JSON (`.json`).
    Json,
}

impl Format {
    /// The format named by a path's extension (`.toml` or `.json`, any case).
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "toml" => Some(Format::Toml),
            "json" => Some(Format::Json),
            _ => None,
        }
    }
}

/// Keys only the dimensionless set has.
const DIMLESS_ONLY: &[&str] = &[
    "mu1", "mu2", "kappa_y1", "zeta_y1", "kappa_z1", "zeta_z1", "kappa_y2", "zeta_y2", "kappa_z2",
    "zeta_z2", "kappa_x2", "zeta_x2", "zeta_m", "eps", "f1m", "e_bar",
];
/// Keys of the optional variable load, allowed beside a physical set too.
const LOAD_KEYS: &[&str] = &["f1v_amp", "f1v_phase"];
/// Keys both sets have.
const SHARED: &[&str] = &[
    "alpha_deg",
    "delta_deg",
    "theta_k",
    "theta_e",
    "b",
    "backlash",
    "rot_coupling",
    "poly_range",
    "poly_coeffs",
];
/// Keys only the physical set has.
const PHYS_ONLY: &[&str] = &[
    "z1", "z2", "module_m", "r1", "r2", "I1", "I2", "km", "bc", "M1", "M2", "cy1", "ky1", "cz1",
    "kz1", "cy2", "ky2", "cz2", "kz2", "cx2", "kx2", "cm", "Ak", "F1m", "Ae",
];
/// The key of a nested physical set.
const PHYSICAL: &str = "physical";

/// All dimensionless keys (for suggestions).
fn dimless_keys() -> Vec<&'static str> {
    DIMLESS_ONLY.iter().chain(LOAD_KEYS).chain(SHARED).copied().collect()
}
/// All physical keys (for suggestions).
fn physical_keys() -> Vec<&'static str> {
    PHYS_ONLY.iter().chain(SHARED).copied().collect()
}

fn dimless_scalar<'p>(p: &'p mut Params, key: &str) -> Option<&'p mut f64> {
    Some(match key {
        "alpha_deg" => &mut p.alpha_deg,
        "delta_deg" => &mut p.delta_deg,
        "mu1" => &mut p.mu1,
        "mu2" => &mut p.mu2,
        "kappa_y1" => &mut p.kappa_y1,
        "zeta_y1" => &mut p.zeta_y1,
        "kappa_z1" => &mut p.kappa_z1,
        "zeta_z1" => &mut p.zeta_z1,
        "kappa_y2" => &mut p.kappa_y2,
        "zeta_y2" => &mut p.zeta_y2,
        "kappa_z2" => &mut p.kappa_z2,
        "zeta_z2" => &mut p.zeta_z2,
        "kappa_x2" => &mut p.kappa_x2,
        "zeta_x2" => &mut p.zeta_x2,
        "zeta_m" => &mut p.zeta_m,
        "f1m" => &mut p.f1m,
        "f1v_amp" => &mut p.f1v_amp,
        "f1v_phase" => &mut p.f1v_phase,
        "b" => &mut p.b,
        "poly_range" => &mut p.poly_range,
        _ => return None,
    })
}

/// The keys `[grid]` may sweep besides `omega` and `backlash`: every scalar dimensionless key
/// (except `b`, which is the `backlash` axis) and the two harmonic scale factors.
pub(crate) const AXIS_KEYS: &[&str] = &[
    "alpha_deg",
    "delta_deg",
    "mu1",
    "mu2",
    "kappa_y1",
    "zeta_y1",
    "kappa_z1",
    "zeta_z1",
    "kappa_y2",
    "zeta_y2",
    "kappa_z2",
    "zeta_z2",
    "kappa_x2",
    "zeta_x2",
    "zeta_m",
    "f1m",
    "f1v_amp",
    "f1v_phase",
    "poly_range",
    "eps_scale",
    "e_scale",
];

/// Parameter keys that are not scalars (and so cannot be a `[grid]` axis), with what to sweep
/// instead.
pub(crate) fn non_scalar_hint(key: &str) -> Option<&'static str> {
    Some(match key {
        "eps" => "a list of 5 harmonics; sweep `eps_scale` to scale them all",
        "e_bar" => "a list of harmonics; sweep `e_scale` to scale them all",
        "theta_k" | "theta_e" => "a list of phases, not a scalar",
        "poly_coeffs" => "a list of 4 coefficients, not a scalar",
        "rot_coupling" => "a string (\"paper\" | \"consistent\"), not a number",
        "b" => "swept as `backlash` (the dimensionless half backlash)",
        _ => return None,
    })
}

/// Sets axis `key` (one of [`AXIS_KEYS`]) to `value` in `p`.
pub(crate) fn apply_axis_value(p: &mut Params, key: &str, value: f64) {
    match key {
        "eps_scale" => p.eps.iter_mut().for_each(|e| *e *= value),
        "e_scale" => p.e_bar.iter_mut().for_each(|e| *e *= value),
        k => {
            if let Some(x) = dimless_scalar(p, k) {
                *x = value;
            }
        }
    }
}

/// The physical set of a parameter table, when it holds one (nested `physical` or flat).
pub(crate) fn physical_set(sec: &Section<'_>) -> Result<Option<PhysicalParams>, PlanError> {
    let read = |inner: &Section<'_>, skip: &[&str]| -> Result<PhysicalParams, PlanError> {
        let mut phys = PhysicalParams::default();
        for e in &inner.table.entries {
            if skip.contains(&e.key.as_str()) {
                continue;
            }
            apply_physical(inner.origin, &inner.key(&e.key), e, &mut phys)?;
        }
        Ok(phys)
    };
    match classify(sec, &["params"], false)? {
        Kind::Nested(entry) => {
            let Value::Table(t) = &entry.item.value else { return Ok(None) };
            let path = sec.key(PHYSICAL);
            let inner = Section { origin: sec.origin, path: &path, table: t, line: entry.line };
            Ok(Some(read(&inner, &[])?))
        }
        Kind::Flat => {
            let mut skip: Vec<&str> = LOAD_KEYS.to_vec();
            skip.push("params");
            Ok(Some(read(sec, &skip)?))
        }
        Kind::Dimensionless => Ok(None),
    }
}

fn physical_scalar<'p>(p: &'p mut PhysicalParams, key: &str) -> Option<&'p mut f64> {
    Some(match key {
        "z1" => &mut p.z1,
        "z2" => &mut p.z2,
        "module_m" => &mut p.module_m,
        "r1" => &mut p.r1,
        "r2" => &mut p.r2,
        "I1" => &mut p.i1,
        "I2" => &mut p.i2,
        "km" => &mut p.km,
        "bc" => &mut p.bc,
        "alpha_deg" => &mut p.alpha_deg,
        "delta_deg" => &mut p.delta_deg,
        "M1" => &mut p.m1,
        "M2" => &mut p.m2,
        "cy1" => &mut p.c_support[0],
        "cz1" => &mut p.c_support[1],
        "cy2" => &mut p.c_support[2],
        "cz2" => &mut p.c_support[3],
        "cx2" => &mut p.c_support[4],
        "ky1" => &mut p.k_support[0],
        "kz1" => &mut p.k_support[1],
        "ky2" => &mut p.k_support[2],
        "kz2" => &mut p.k_support[3],
        "kx2" => &mut p.k_support[4],
        "cm" => &mut p.cm,
        "F1m" => &mut p.f1m,
        "b" => &mut p.b,
        "poly_range" => &mut p.poly_range,
        _ => return None,
    })
}

/// Where each key was set, for naming lines in range errors found later by `validate`.
#[derive(Default)]
struct KeyLines(HashMap<String, Option<usize>>);

impl KeyLines {
    /// The line of a validation key such as `eps[2]` or `e_bar`.
    fn find(&self, key: &str) -> Option<Option<usize>> {
        let base = key.split('[').next().unwrap_or(key);
        self.0.get(base).copied()
    }
}

fn fixed<const N: usize>(origin: &str, key: &str, item: &Item) -> Result<[f64; N], PlanError> {
    let v = as_f64_list(origin, key, item)?;
    <[f64; N]>::try_from(v.as_slice()).map_err(|_| {
        PlanError::invalid(origin, item.line, key, format!("must have {N} values, got {}", v.len()))
    })
}

fn poly(origin: &str, key: &str, item: &Item) -> Result<Option<[f64; 4]>, PlanError> {
    match &item.value {
        Value::Null => Ok(None),
        Value::Str(s) if s == "fit" => Ok(None),
        Value::Str(s) => Err(PlanError::invalid(
            origin,
            item.line,
            key,
            format!("expected [a1, a3, a5, a7] or \"fit\", got \"{s}\""),
        )),
        _ => fixed::<4>(origin, key, item).map(Some),
    }
}

fn backlash(origin: &str, key: &str, item: &Item) -> Result<BacklashModel, PlanError> {
    let s = as_str(origin, key, item)?;
    BacklashModel::parse(s).ok_or_else(|| {
        PlanError::invalid(
            origin,
            item.line,
            key,
            format!("expected \"deadzone\" or \"poly7\", got \"{s}\""),
        )
    })
}

fn rot_coupling(origin: &str, key: &str, item: &Item) -> Result<RotCoupling, PlanError> {
    let s = as_str(origin, key, item)?;
    RotCoupling::parse(s).ok_or_else(|| {
        PlanError::invalid(
            origin,
            item.line,
            key,
            format!("expected \"paper\" or \"consistent\", got \"{s}\""),
        )
    })
}

/// Applies one dimensionless `key = value` to `p`.
fn apply_dimless(origin: &str, full: &str, e: &Entry, p: &mut Params) -> Result<(), PlanError> {
    let item = &e.item;
    if let Some(slot) = dimless_scalar(p, &e.key) {
        *slot = as_f64(origin, full, item)?;
        return Ok(());
    }
    match e.key.as_str() {
        "eps" => p.eps = fixed::<5>(origin, full, item)?,
        "theta_k" => p.theta_k = fixed::<5>(origin, full, item)?,
        "e_bar" => p.e_bar = as_f64_list(origin, full, item)?,
        "theta_e" => p.theta_e = as_f64_list(origin, full, item)?,
        "poly_coeffs" => p.poly_coeffs = poly(origin, full, item)?,
        "backlash" => p.backlash = backlash(origin, full, item)?,
        "rot_coupling" => p.rot_coupling = rot_coupling(origin, full, item)?,
        other => {
            return Err(PlanError::invalid(
                origin,
                e.line,
                full,
                unknown_key_message(other, &dimless_keys()),
            ))
        }
    }
    Ok(())
}

/// Applies one physical `key = value` to `p`.
fn apply_physical(
    origin: &str,
    full: &str,
    e: &Entry,
    p: &mut PhysicalParams,
) -> Result<(), PlanError> {
    let item = &e.item;
    if let Some(slot) = physical_scalar(p, &e.key) {
        *slot = as_f64(origin, full, item)?;
        return Ok(());
    }
    match e.key.as_str() {
        "Ak" => p.ak = fixed::<5>(origin, full, item)?,
        "theta_k" => p.theta_k = fixed::<5>(origin, full, item)?,
        "Ae" => p.ae = as_f64_list(origin, full, item)?,
        "theta_e" => p.theta_e = as_f64_list(origin, full, item)?,
        "poly_coeffs" => p.poly_coeffs = poly(origin, full, item)?,
        "backlash" => p.backlash = backlash(origin, full, item)?,
        "rot_coupling" => p.rot_coupling = rot_coupling(origin, full, item)?,
        other => {
            return Err(PlanError::invalid(
                origin,
                e.line,
                full,
                unknown_key_message(other, &physical_keys()),
            ))
        }
    }
    Ok(())
}

/// Turns a `ParamError` into a [`PlanError`] naming the key as written (with `prefix`) and its
/// line when this table set it.
fn param_error(
    origin: &str,
    prefix: &str,
    lines: &KeyLines,
    fallback_line: Option<usize>,
    e: ParamError,
) -> PlanError {
    let (key, message) = match &e {
        ParamError::NotFinite { key, value } => {
            (key.clone(), format!("must be finite, got {value}"))
        }
        ParamError::OutOfRange { key, value, expected } => {
            (key.clone(), format!("{expected}, got {value}"))
        }
        ParamError::LengthMismatch { key, other, len, other_len } => {
            let key = if lines.find(key).is_some() { key } else { other };
            (key.to_string(), format!("`{key}` ({len} values) and `{other}` ({other_len} values) must have the same length"))
        }
        ParamError::PolyRange { .. } => {
            let key = if lines.find("poly_range").is_some() && lines.find("b").is_none() {
                "poly_range"
            } else {
                "b"
            };
            (key.to_string(), e.to_string())
        }
        _ => (String::new(), e.to_string()),
    };
    let line = lines.find(&key).unwrap_or(fallback_line);
    let full = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
    PlanError::invalid(origin, line, full, message)
}

/// What a parameter table holds.
enum Kind<'a> {
    Dimensionless,
    /// `[physical]` nested table (the entry).
    Nested(&'a Entry),
    Flat,
}

/// Classifies a table's keys; fails on unknown keys and on mixed kinds. `allow` are extra keys
/// the caller handles itself (`params` in `[model]`); `flat_physical` allows the flat form.
fn classify<'a>(
    sec: &Section<'a>,
    allow: &[&str],
    flat_physical: bool,
) -> Result<Kind<'a>, PlanError> {
    let mut all: Vec<&str> = dimless_keys();
    all.extend(PHYS_ONLY);
    all.push(PHYSICAL);
    all.extend(allow);
    sec.check_keys(&all)?;
    let nested = sec.get(PHYSICAL);
    let first_phys = sec.table.entries.iter().find(|e| PHYS_ONLY.contains(&e.key.as_str()));
    let first_dimless = |skip_shared: bool| {
        sec.table.entries.iter().find(|e| {
            DIMLESS_ONLY.contains(&e.key.as_str())
                || (!skip_shared && SHARED.contains(&e.key.as_str()))
        })
    };
    if let Some(n) = nested {
        if let Some(e) = first_dimless(false).or(first_phys) {
            return Err(sec.err(
                e.line,
                &e.key,
                format!(
                    "cannot be combined with the physical set `{}` (line {}): give either physical or dimensionless parameters",
                    sec.key(PHYSICAL),
                    n.line.map_or("?".to_string(), |l| l.to_string())
                ),
            ));
        }
        return Ok(Kind::Nested(n));
    }
    if let Some(p) = first_phys {
        if !flat_physical {
            return Err(sec.err(
                p.line,
                &p.key,
                format!("is a physical parameter: put it in the `{}` table", sec.key(PHYSICAL)),
            ));
        }
        if let Some(e) = first_dimless(true) {
            return Err(sec.err(
                e.line,
                &e.key,
                format!(
                    "is dimensionless but this set is physical (it has `{}`): give either physical or dimensionless parameters",
                    p.key
                ),
            ));
        }
        return Ok(Kind::Flat);
    }
    Ok(Kind::Dimensionless)
}

/// Applies the load keys `f1v_amp`, `f1v_phase` (allowed beside physical sets).
fn apply_load_keys(
    sec: &Section<'_>,
    p: &mut Params,
    lines: &mut KeyLines,
) -> Result<(), PlanError> {
    for e in sec.table.entries.iter().filter(|e| LOAD_KEYS.contains(&e.key.as_str())) {
        apply_dimless(sec.origin, &sec.key(&e.key), e, p)?;
        lines.0.insert(e.key.clone(), e.line);
    }
    Ok(())
}

/// Reads a physical table (`sec` holds only physical keys) into dimensionless parameters.
fn read_physical(sec: &Section<'_>, skip: &[&str]) -> Result<(Params, PhysicalParams), PlanError> {
    let mut phys = PhysicalParams::default();
    let mut lines = KeyLines::default();
    for e in &sec.table.entries {
        if skip.contains(&e.key.as_str()) {
            continue;
        }
        apply_physical(sec.origin, &sec.key(&e.key), e, &mut phys)?;
        lines.0.insert(e.key.clone(), e.line);
    }
    let d = PhysicalParams::default();
    if sec.get("poly_coeffs").is_none() && (phys.b != d.b || phys.poly_range != d.poly_range) {
        // The built-in coefficients belong to the built-in b and poly_range: refit.
        phys.poly_coeffs = None;
    }
    let params = phys.to_dimensionless().map_err(|err| {
        // Keys such as `eps` come from the dimensionless set computed from this one.
        let derived = match &err {
            ParamError::NotFinite { key, .. } | ParamError::OutOfRange { key, .. } => {
                DIMLESS_ONLY.contains(&key.split('[').next().unwrap_or(key))
            }
            _ => false,
        };
        let mut e = param_error(sec.origin, sec.path, &lines, sec.line, err);
        if let PlanError::Invalid { message, .. } = &mut e {
            if derived {
                message.push_str(" (derived from the physical set)");
            }
        }
        e
    })?;
    Ok((params, phys))
}

/// A resolved parameter set and where its `poly_coeffs` were written, if the user wrote them.
///
/// Coefficients the user did not write (the built-in set's) belong to the built-in `b` and
/// `poly_range`: a set that changes either of them without giving `poly_coeffs` is refitted
/// (`poly_coeffs = None`). Coefficients the user wrote belong to the `b` of the table that
/// wrote them: changing `b` or `poly_range` later (a `[model]` override, a `grid.backlash` value,
/// `--backlash`) is an error naming both keys.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSet {
    /// The parameters.
    pub params: Params,
    /// `origin:line: key` of the explicit `poly_coeffs`; `None` when they are the built-in set's
    /// or fitted.
    pub poly_coeffs_given: Option<String>,
    /// The physical set the parameters were converted from, when they were (it knows the time
    /// scale ω_n and the pinion's teeth: physical speeds convert to ω_h).
    pub physical: Option<PhysicalParams>,
}

impl Default for ParamSet {
    /// The built-in set ([`Params::default`]), no explicit coefficients.
    fn default() -> Self {
        ParamSet { params: Params::default(), poly_coeffs_given: None, physical: None }
    }
}

impl ParamSet {
    /// Checks that the polynomial mesh can be used at half backlash `b` (a grid value, a CLI
    /// flag): explicit coefficients only at their own `b`; a fit only for `b < poly_range`.
    /// The message (the caller prefixes the key or flag that gives `b`) names `poly_coeffs` or
    /// `poly_range`. Always `Ok` for the dead-zone mesh.
    pub fn check_backlash(&self, b: f64) -> Result<(), String> {
        let p = &self.params;
        if p.backlash != BacklashModel::Poly7 {
            return Ok(());
        }
        if let Some(given) = &self.poly_coeffs_given {
            if b != p.b {
                return Err(format!(
                    "b = {b} differs from b = {} that the explicit `poly_coeffs` ({given}) were given for; give `poly_coeffs` for this b, or `poly_coeffs = \"fit\"` to fit them for every b",
                    p.b
                ));
            }
            return Ok(());
        }
        if p.poly_coeffs.is_some() && b == p.b {
            return Ok(());
        }
        facegear_core::params::check_poly_range(b, p.poly_range).map_err(|_| {
            format!(
                "b = {b} must be below `poly_range` = {} for the fitted poly7 polynomial (the fit covers [-poly_range, poly_range]); raise `poly_range`",
                p.poly_range
            )
        })
    }
}

/// Reads a parameter table on top of `base`.
///
/// `sec.path` prefixes key names in errors (`model` in a sweep file, `""` in a parameter
/// file). In a sweep's `[model]` (`in_model`), `params` is skipped (the caller has resolved it
/// into `base`), a flat physical set is not allowed, and a nested one replaces `base`.
pub(crate) fn read_param_table(
    sec: &Section<'_>,
    base: ParamSet,
    in_model: bool,
) -> Result<ParamSet, PlanError> {
    let allow: &[&str] = if in_model { &["params"] } else { &[] };
    let given_here = |sec: &Section<'_>| {
        sec.get("poly_coeffs").and_then(|e| match e.item.value {
            Value::Null => None,
            Value::Str(_) => None,
            _ => Some(match e.line {
                Some(l) => format!("{}:{l}: {}", sec.origin, sec.key("poly_coeffs")),
                None => format!("{}: {}", sec.origin, sec.key("poly_coeffs")),
            }),
        })
    };
    match classify(sec, allow, !in_model)? {
        Kind::Nested(entry) => {
            let Value::Table(t) = &entry.item.value else {
                return Err(sec.err(
                    entry.item.line,
                    PHYSICAL,
                    format!("expected a table, got {}", entry.item.value.type_name()),
                ));
            };
            let path = sec.key(PHYSICAL);
            let inner = Section { origin: sec.origin, path: &path, table: t, line: entry.line };
            inner.check_keys(&physical_keys())?;
            let (mut p, phys) = read_physical(&inner, &[])?;
            let mut lines = KeyLines::default();
            apply_load_keys(sec, &mut p, &mut lines)?;
            p.validate().map_err(|e| param_error(sec.origin, sec.path, &lines, sec.line, e))?;
            Ok(ParamSet { params: p, poly_coeffs_given: given_here(&inner), physical: Some(phys) })
        }
        Kind::Flat => {
            let mut skip: Vec<&str> = LOAD_KEYS.to_vec();
            skip.extend(allow);
            let (mut p, phys) = read_physical(sec, &skip)?;
            let mut lines = KeyLines::default();
            apply_load_keys(sec, &mut p, &mut lines)?;
            p.validate().map_err(|e| param_error(sec.origin, sec.path, &lines, sec.line, e))?;
            Ok(ParamSet { params: p, poly_coeffs_given: given_here(sec), physical: Some(phys) })
        }
        Kind::Dimensionless => {
            let mut p = base.params.clone();
            let mut lines = KeyLines::default();
            for e in &sec.table.entries {
                if allow.contains(&e.key.as_str()) {
                    continue;
                }
                apply_dimless(sec.origin, &sec.key(&e.key), e, &mut p)?;
                lines.0.insert(e.key.clone(), e.line);
            }
            let mut given = base.poly_coeffs_given;
            if sec.get("poly_coeffs").is_some() {
                given = given_here(sec);
            } else if p.b != base.params.b || p.poly_range != base.params.poly_range {
                // The inherited coefficients belong to the base's b and poly_range.
                let key = if p.b != base.params.b { "b" } else { "poly_range" };
                if let Some(g) = given.as_ref().filter(|_| p.backlash == BacklashModel::Poly7) {
                    return Err(PlanError::invalid(
                        sec.origin,
                        lines.find(key).flatten(),
                        sec.key(key),
                        format!(
                            "changes {key} but the explicit `poly_coeffs` ({g}) were given for b = {}, poly_range = {}: give `poly_coeffs` for the new {key} too, or `poly_coeffs = \"fit\"`",
                            base.params.b, base.params.poly_range
                        ),
                    ));
                }
                // A dead-zone mesh does not use them: they are dropped, never kept for another b.
                p.poly_coeffs = None;
                given = None;
            }
            p.validate().map_err(|e| param_error(sec.origin, sec.path, &lines, sec.line, e))?;
            // Dimensionless overrides leave the physical time scale as it was.
            Ok(ParamSet { params: p, poly_coeffs_given: given, physical: base.physical })
        }
    }
}

/// Whether `sec` holds a nested physical set (for the sweep's `params` + `[model.physical]`
/// conflict check).
pub(crate) fn has_physical<'a>(sec: &Section<'a>) -> Option<&'a Entry> {
    sec.get(PHYSICAL)
}

/// Reads a parameter set from text.
///
/// Omitted keys take [`Params::default`] (or, in a physical set, [`PhysicalParams::default`]);
/// `origin` (usually the path) names the file in errors.
///
/// ```
/// use facegear_planner::{params_from_str, Format};
/// let p = params_from_str("b = 1.5\nbacklash = \"poly7\"\n", Format::Toml, "inline.toml").unwrap();
/// assert_eq!(p.b, 1.5);
/// let err = params_from_str("kapa_y1 = 1.0", Format::Toml, "inline.toml").unwrap_err();
/// assert!(err.to_string().contains("did you mean `kappa_y1`"));
/// ```
pub fn params_from_str(text: &str, format: Format, origin: &str) -> Result<Params, PlanError> {
    param_set_from_str(text, format, origin).map(|s| s.params)
}

/// [`params_from_str`] with where the explicit `poly_coeffs` were written ([`ParamSet`]).
pub fn param_set_from_str(text: &str, format: Format, origin: &str) -> Result<ParamSet, PlanError> {
    let table: Table = match format {
        Format::Toml => document::parse_toml(text, origin)?,
        Format::Json => document::parse_json(text, origin)?,
    };
    let sec = Section { origin, path: "", table: &table, line: None };
    read_param_table(&sec, ParamSet::default(), false)
}

/// Reads a parameter file, TOML or JSON by its extension.
pub fn load_params(path: &Path) -> Result<Params, PlanError> {
    load_param_set(path).map(|s| s.params)
}

/// [`load_params`] with where the explicit `poly_coeffs` were written ([`ParamSet`]).
pub fn load_param_set(path: &Path) -> Result<ParamSet, PlanError> {
    let origin = path.display().to_string();
    let format = Format::from_path(path).ok_or_else(|| {
        PlanError::invalid(&origin, None, "file", "a parameter file must end in .toml or .json")
    })?;
    let text = crate::document::read_text(path, &origin)?;
    param_set_from_str(&text, format, &origin)
}

#[cfg(test)]
mod poly_tests {
    use super::*;

    fn set(text: &str) -> Result<ParamSet, PlanError> {
        param_set_from_str(text, Format::Toml, "p.toml")
    }

    /// issue 12, item 1: `b = 5` on the built-in set kept the polynomial of b = 2.893.
    #[test]
    fn inherited_poly_coeffs_never_belong_to_another_b() {
        let s = set("backlash = \"poly7\"\nb = 5\n").unwrap();
        assert_eq!(s.params.poly_coeffs, None, "refitted for b = 5");
        assert_eq!(s.poly_coeffs_given, None);
        let s = set("backlash = \"poly7\"\npoly_range = 8\n").unwrap();
        assert_eq!(s.params.poly_coeffs, None, "refitted for the new range");
        // Unchanged b and range: the source's coefficients, as before.
        let s = set("backlash = \"poly7\"\n").unwrap();
        assert_eq!(s.params.poly_coeffs, Params::default().poly_coeffs);
        // A physical set with another b is refitted too.
        let s = set("[physical]\nb = 4e-5\nbackend = 1\n");
        assert!(s.is_err(), "unknown key still refused");
        let s = set("[physical]\nb = 4e-5\nbacklash = \"poly7\"\n").unwrap();
        assert_eq!(s.params.poly_coeffs, None);
    }

    #[test]
    fn explicit_poly_coeffs_belong_to_their_b() {
        let s = set("backlash = \"poly7\"\nb = 5\npoly_coeffs = [0, 0.02, 0, 1e-7]\n").unwrap();
        assert_eq!(s.params.poly_coeffs, Some([0.0, 0.02, 0.0, 1e-7]));
        assert_eq!(s.poly_coeffs_given.as_deref(), Some("p.toml:3: poly_coeffs"));
        s.check_backlash(5.0).unwrap();
        let m = s.check_backlash(4.0).unwrap_err();
        assert!(m.contains("`poly_coeffs` (p.toml:3: poly_coeffs)"), "{m}");
        // Inherited coefficients: any b below the range is fitted, none at or above it.
        let s = set("backlash = \"poly7\"\n").unwrap();
        s.check_backlash(4.0).unwrap();
        assert!(s.check_backlash(6.8).unwrap_err().contains("`poly_range` = 6.8"));
        // The dead zone has no polynomial.
        ParamSet::default().check_backlash(100.0).unwrap();
    }

    /// issue 12, item 2: b >= poly_range fitted all zeros; now exit 2 naming both keys.
    #[test]
    fn a_fit_at_b_past_poly_range_is_refused_naming_both_keys() {
        let e = set("backlash = \"poly7\"\nb = 10\n").unwrap_err().to_string();
        assert!(e.starts_with("p.toml:2: b: ") && e.contains("`poly_range`"), "{e}");
        let e = set("backlash = \"poly7\"\nb = 3\npoly_range = 2\n").unwrap_err().to_string();
        assert!(e.contains("`b`") && e.contains("`poly_range`"), "{e}");
        // The dead zone does not care.
        set("b = 10\n").unwrap();
    }
}
