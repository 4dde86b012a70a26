//! Row types and Arrow schemas of the two tables (docs/reference/datasets.md).

use std::path::Path;
use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt32Type, UInt64Type};
use arrow_array::{
    ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt32Array, UInt64Array,
};
use arrow_schema::{ArrowError, DataType, Field, Schema, SchemaRef};

use super::DatasetError;

/// One job's summary: one row of `summary/*.parquet` (columns: [`SUMMARY_COLUMNS`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SummaryRow {
    pub job_id: u64,
    pub omega: f64,
    pub backlash: f64,
    pub direction: String,
    pub class: String,
    pub period: u32,
    pub lle: Option<f64>,
    pub contact: String,
    pub lam_min: Option<f64>,
    pub lam_max: Option<f64>,
    pub lam_rms: Option<f64>,
    pub rhs_evals: u64,
    pub wall_ms: f64,
    pub status: String,
    pub message: Option<String>,
    pub unit_id: u64,
    pub steps: u64,
    pub zero_one_k: Option<f64>,
    pub distinct_points: u32,
    pub spectral_lines: u32,
    pub broadband_fraction: Option<f64>,
    pub separation_fraction: Option<f64>,
    pub backside_fraction: Option<f64>,
    pub settled: Option<bool>,
    pub transient_used: u32,
    pub mu_re: Option<f64>,
    pub mu_im: Option<f64>,
    pub mu_abs: Option<f64>,
    pub lle_err: Option<f64>,
    pub lam_mean: Option<f64>,
    pub lam_std: Option<f64>,
    pub lam_pp: Option<f64>,
    pub dlf: Option<f64>,
    pub n_attractors: u32,
    /// One value per swept parameter key besides omega and backlash (`[grid] zeta_m = …`),
    /// written as trailing Float64 columns named by the key (field metadata role = axis).
    pub axes: Vec<(String, f64)>,
}

/// A column's accessor pair: how a row gives and takes its value.
#[derive(Clone, Copy)]
pub(crate) enum Access {
    U64(fn(&SummaryRow) -> u64, fn(&mut SummaryRow, u64)),
    U32(fn(&SummaryRow) -> u32, fn(&mut SummaryRow, u32)),
    F64(fn(&SummaryRow) -> f64, fn(&mut SummaryRow, f64)),
    OptF64(fn(&SummaryRow) -> Option<f64>, fn(&mut SummaryRow, Option<f64>)),
    Str(fn(&SummaryRow) -> &str, fn(&mut SummaryRow, String)),
    OptStr(fn(&SummaryRow) -> Option<&str>, fn(&mut SummaryRow, Option<String>)),
    OptBool(fn(&SummaryRow) -> Option<bool>, fn(&mut SummaryRow, Option<bool>)),
}

/// One summary column: name, meaning, unit and accessors.
pub(crate) struct Column {
    pub name: &'static str,
    pub description: &'static str,
    pub unit: &'static str,
    pub access: Access,
}

macro_rules! col {
    ($name:ident, $kind:ident, $unit:expr, $desc:expr) => {
        Column {
            name: stringify!($name),
            description: $desc,
            unit: $unit,
            access: col!(@ $kind, $name),
        }
    };
    (@ U64, $f:ident) => { Access::U64(|r| r.$f, |r, v| r.$f = v) };
    (@ U32, $f:ident) => { Access::U32(|r| r.$f, |r, v| r.$f = v) };
    (@ F64, $f:ident) => { Access::F64(|r| r.$f, |r, v| r.$f = v) };
    (@ OptF64, $f:ident) => { Access::OptF64(|r| r.$f, |r, v| r.$f = v) };
    (@ Str, $f:ident) => { Access::Str(|r| &r.$f, |r, v| r.$f = v) };
    (@ OptStr, $f:ident) => { Access::OptStr(|r| r.$f.as_deref(), |r, v| r.$f = v) };
    (@ OptBool, $f:ident) => { Access::OptBool(|r| r.$f, |r, v| r.$f = v) };
}

/// The summary columns, in order: the one list (schema, writer, reader and the field metadata
/// `description` / `unit` all come from it). The first fifteen are the contract's (docs/reference/datasets.md); `Opt*`
/// columns are nullable (a missing number is null, never NaN). Adding a column: a field in
/// [`SummaryRow`] and a line here.
pub(crate) const SUMMARY_COLUMNS: &[Column] = &[
    col!(job_id, U64, "", "job id, unique within the plan"),
    col!(omega, F64, "1", "dimensionless mesh frequency omega_h"),
    col!(backlash, F64, "1", "dimensionless half backlash b"),
    col!(direction, Str, "", "sweep direction: independent | up | down"),
    col!(class, Str, "", "period-N | quasi-periodic | chaotic | diverged | unclassified"),
    col!(period, U32, "forcing periods", "N of period-N, 0 when not periodic"),
    col!(lle, OptF64, "1/tau", "largest Lyapunov exponent per unit dimensionless time"),
    col!(contact, Str, "", "no-impact | single-sided | double-sided"),
    col!(lam_min, OptF64, "1", "minimum of lam over the recorded window"),
    col!(lam_max, OptF64, "1", "maximum of lam over the recorded window"),
    col!(lam_rms, OptF64, "1", "root mean square of lam over the recorded window"),
    col!(rhs_evals, U64, "", "right-hand-side evaluations"),
    col!(wall_ms, F64, "ms", "wall-clock time of the job"),
    col!(status, Str, "", "ok | diverged | failed"),
    col!(message, OptStr, "", "diagnostic message (why it failed, not settled, ...)"),
    col!(unit_id, U64, "", "the plan unit the job belongs to"),
    col!(steps, U64, "", "accepted integration steps"),
    col!(zero_one_k, OptF64, "1", "0-1 test for chaos statistic K"),
    col!(distinct_points, U32, "", "distinct Poincare points at the period tolerance"),
    col!(spectral_lines, U32, "", "spectral lines of lam above the threshold"),
    col!(broadband_fraction, OptF64, "1", "fraction of spectral power that is broadband"),
    col!(separation_fraction, OptF64, "1", "fraction of time with the teeth separated"),
    col!(backside_fraction, OptF64, "1", "fraction of time in back-side contact"),
    col!(settled, OptBool, "", "the section had converged onto its attractor before the window"),
    col!(transient_used, U32, "forcing periods", "periods discarded before the window"),
    col!(mu_re, OptF64, "1", "critical Floquet multiplier of the n-period map, real part"),
    col!(mu_im, OptF64, "1", "critical Floquet multiplier of the n-period map, imaginary part"),
    col!(mu_abs, OptF64, "1", "modulus of the critical Floquet multiplier"),
    col!(lle_err, OptF64, "1/tau", "standard error of lle from block estimates"),
    col!(lam_mean, OptF64, "1", "mean of lam over the recorded window"),
    col!(lam_std, OptF64, "1", "RMS of lam minus its mean over the recorded window"),
    col!(lam_pp, OptF64, "1", "peak-to-peak of lam over the recorded window"),
    col!(dlf, OptF64, "1", "dynamic load factor: largest mesh force / static mesh force"),
    col!(n_attractors, U32, "", "distinct attractors among the job's starts (1 with one start)"),
];

/// A column with its `description` and `unit` field metadata: every table's fields are made
/// here (summary, points, bifurcations, branches).
pub(crate) fn described_field(
    name: &str,
    ty: DataType,
    nullable: bool,
    unit: &str,
    description: &str,
) -> Field {
    Field::new(name, ty, nullable).with_metadata(std::collections::HashMap::from([
        ("description".to_string(), description.to_string()),
        ("unit".to_string(), unit.to_string()),
    ]))
}

/// Field metadata key marking a column as a sweep axis (`facegear.role` = `axis`).
pub const ROLE_KEY: &str = "facegear.role";

/// The unit of a swept key's column: a physical speed in its own unit, an angle in degrees,
/// the load phase in radians, every other parameter (dimensionless, docs/model.md) `1`.
fn axis_unit(name: &str) -> &'static str {
    match name {
        "rpm" => "rev/min",
        "mesh_hz" => "Hz",
        "f1v_phase" => "rad",
        n if n.ends_with("_deg") => "deg",
        _ => "1",
    }
}

/// A non-null Float64 axis column named `name`, with its `description` and `unit`.
pub(crate) fn axis_field(name: &str) -> Field {
    let description = match name {
        "rpm" => "swept pinion speed (omega holds the omega_h it converts to)".to_string(),
        "mesh_hz" => "swept mesh frequency (omega holds the omega_h it converts to)".to_string(),
        _ => format!("swept parameter {name}"),
    };
    Field::new(name, DataType::Float64, false).with_metadata(std::collections::HashMap::from([
        (ROLE_KEY.to_string(), "axis".to_string()),
        ("description".to_string(), description),
        ("unit".to_string(), axis_unit(name).to_string()),
    ]))
}

/// The meaning of a stored state column (docs/model.md "State vector": displacements over the
/// backlash scale bc, velocities in dimensionless time).
fn state_description(name: &str) -> String {
    let what = |s: &str| match s {
        "y1" => "pinion displacement along y",
        "z1" => "pinion displacement along z",
        "y2" => "face-gear displacement along y",
        "z2" => "face-gear displacement along z",
        "x2" => "face-gear displacement along x",
        "lam" => "mesh deflection lambda (dynamic transmission error)",
        _ => "state",
    };
    match name.strip_prefix('d') {
        Some(base) if !base.is_empty() && what(base) != "state" => {
            format!("d/dtau of the {} at the Poincare section", what(base))
        }
        _ => format!("{} at the Poincare section (over bc)", what(name)),
    }
}

fn is_axis(f: &Field) -> bool {
    f.metadata().get(ROLE_KEY).map(String::as_str) == Some("axis")
}

/// The names of the axis columns of a schema (fields whose metadata role is `axis`).
pub(crate) fn axis_names_of(schema: &Schema) -> Vec<String> {
    schema.fields().iter().filter(|f| is_axis(f)).map(|f| f.name().clone()).collect()
}

/// The summary schema with one trailing axis column per name.
pub fn summary_schema_with(axis_names: &[String]) -> SchemaRef {
    let base = summary_schema();
    let mut fields: Vec<Field> = base.fields().iter().map(|f| f.as_ref().clone()).collect();
    fields.extend(axis_names.iter().map(|n| axis_field(n)));
    Arc::new(Schema::new(fields))
}

fn data_type(a: &Access) -> DataType {
    match a {
        Access::U64(..) => DataType::UInt64,
        Access::U32(..) => DataType::UInt32,
        Access::F64(..) | Access::OptF64(..) => DataType::Float64,
        Access::Str(..) | Access::OptStr(..) => DataType::Utf8,
        Access::OptBool(..) => DataType::Boolean,
    }
}

fn nullable(a: &Access) -> bool {
    matches!(a, Access::OptF64(..) | Access::OptStr(..) | Access::OptBool(..))
}

/// The Arrow schema of the summary table, in column order, each field with its `description`
/// and `unit` metadata.
pub fn summary_schema() -> SchemaRef {
    Arc::new(Schema::new(
        SUMMARY_COLUMNS
            .iter()
            .map(|c| {
                described_field(
                    c.name,
                    data_type(&c.access),
                    nullable(&c.access),
                    c.unit,
                    c.description,
                )
            })
            .collect::<Vec<_>>(),
    ))
}

/// The Arrow schema of the points table: `job_id, omega, backlash, direction, k`, then one
/// non-null Float64 column per state name.
#[allow(dead_code)] // the module API (tests, readers); the writer uses points_schema_with
pub fn points_schema(state_names: &[String]) -> SchemaRef {
    points_schema_with(state_names, &[])
}

/// The points schema with one trailing axis column per name (after the states).
pub fn points_schema_with(state_names: &[String], axis_names: &[String]) -> SchemaRef {
    points_schema_full(state_names, axis_names, false)
}

/// Name of the points column that tells a multi-start job's attractors apart (last, present
/// only in datasets of `[analysis] initial_states > 1`).
pub const ATTRACTOR_COLUMN: &str = "attractor";

/// The points schema with its axis columns and, with `attractor`, the trailing
/// [`ATTRACTOR_COLUMN`].
pub fn points_schema_full(
    state_names: &[String],
    axis_names: &[String],
    attractor: bool,
) -> SchemaRef {
    let mut fields = vec![
        described_field("job_id", DataType::UInt64, false, "", "job id (the summary row's)"),
        described_field(
            "omega",
            DataType::Float64,
            false,
            "1",
            "dimensionless mesh frequency omega_h",
        ),
        described_field("backlash", DataType::Float64, false, "1", "dimensionless half backlash b"),
        described_field(
            "direction",
            DataType::Utf8,
            false,
            "",
            "sweep direction: independent | up | down",
        ),
        described_field(
            "k",
            DataType::UInt32,
            false,
            "forcing periods",
            "section index: the point at tau = k 2 pi / omega_h",
        ),
    ];
    fields.extend(state_names.iter().map(|name| {
        described_field(name.as_str(), DataType::Float64, false, "1", &state_description(name))
    }));
    fields.extend(axis_names.iter().map(|n| axis_field(n)));
    if attractor {
        fields.push(described_field(
            ATTRACTOR_COLUMN,
            DataType::UInt32,
            false,
            "",
            "attractor index within the job (attractors table); 0 is the summary row's",
        ));
    }
    Arc::new(Schema::new(fields))
}

/// Number of fixed (non-state) columns at the start of the points schema.
pub(crate) const POINTS_FIXED_COLUMNS: usize = 5;

/// Column-oriented Poincaré points, the rows of one points part.
///
/// `states[s][i]` is state `s` (in the dataset's `state_names` order) of row `i`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointsBatch {
    /// Job id of each row.
    pub job_id: Vec<u64>,
    /// ω_h of each row.
    pub omega: Vec<f64>,
    /// Backlash b of each row.
    pub backlash: Vec<f64>,
    /// Sweep direction of each row.
    pub direction: Vec<String>,
    /// Section index k (τ = k·2π/ω_h) of each row.
    pub k: Vec<u32>,
    /// One column per chosen state.
    pub states: Vec<Vec<f64>>,
    /// Names of the axis columns (swept keys besides omega and backlash).
    pub axis_names: Vec<String>,
    /// One column per axis name.
    pub axes: Vec<Vec<f64>>,
    /// The attractor of each row, in a multi-start dataset (`None`: no such column).
    pub attractor: Option<Vec<u32>>,
}

impl PointsBatch {
    /// An empty batch for `n_states` state columns.
    pub fn new(n_states: usize) -> Self {
        PointsBatch { states: vec![Vec::new(); n_states], ..Default::default() }
    }

    /// An empty batch for `n_states` state columns with room for `rows` rows.
    pub fn with_capacity(n_states: usize, rows: usize) -> Self {
        PointsBatch {
            job_id: Vec::with_capacity(rows),
            omega: Vec::with_capacity(rows),
            backlash: Vec::with_capacity(rows),
            direction: Vec::with_capacity(rows),
            k: Vec::with_capacity(rows),
            states: vec![Vec::with_capacity(rows); n_states],
            axis_names: Vec::new(),
            axes: Vec::new(),
            attractor: None,
        }
    }

    /// Appends the axis values of the row just pushed, naming the axis columns on first use.
    pub fn push_axes(&mut self, axes: &[(String, f64)]) {
        if self.axis_names.is_empty() && !axes.is_empty() {
            self.axis_names = axes.iter().map(|(n, _)| n.clone()).collect();
            self.axes = vec![Vec::new(); axes.len()];
        }
        for (column, (_, v)) in self.axes.iter_mut().zip(axes) {
            column.push(*v);
        }
    }

    /// Appends one point. `values` holds one value per state column; a wrong count leaves the
    /// columns of unequal length, which `Dataset::commit` rejects.
    pub fn push(
        &mut self,
        job_id: u64,
        omega: f64,
        backlash: f64,
        direction: &str,
        k: u32,
        values: &[f64],
    ) {
        self.job_id.push(job_id);
        self.omega.push(omega);
        self.backlash.push(backlash);
        self.direction.push(direction.to_owned());
        self.k.push(k);
        if values.len() == self.states.len() {
            for (column, &v) in self.states.iter_mut().zip(values) {
                column.push(v);
            }
        } else if let Some(first) = self.states.first_mut() {
            // Deliberately unbalance the columns so that commit reports the caller bug.
            first.push(f64::NAN);
            first.push(f64::NAN);
        }
    }

    /// Tags the last pushed row with its attractor (a multi-start dataset tags every row).
    pub fn push_attractor(&mut self, attractor: u32) {
        self.attractor.get_or_insert_with(Vec::new).push(attractor);
    }

    /// Appends all rows of `other` (same number of state columns).
    pub fn append(&mut self, other: &mut PointsBatch) {
        if let Some(theirs) = other.attractor.as_mut() {
            self.attractor.get_or_insert_with(Vec::new).append(theirs);
        }
        self.job_id.append(&mut other.job_id);
        self.omega.append(&mut other.omega);
        self.backlash.append(&mut other.backlash);
        self.direction.append(&mut other.direction);
        self.k.append(&mut other.k);
        for (mine, theirs) in self.states.iter_mut().zip(other.states.iter_mut()) {
            mine.append(theirs);
        }
        if self.axis_names.is_empty() && !other.axis_names.is_empty() {
            self.axis_names = other.axis_names.clone();
            self.axes = vec![Vec::new(); other.axes.len()];
        }
        for (mine, theirs) in self.axes.iter_mut().zip(other.axes.iter_mut()) {
            mine.append(theirs);
        }
    }

    /// Removes all rows, keeping the allocations.
    pub fn clear(&mut self) {
        self.job_id.clear();
        self.omega.clear();
        self.backlash.clear();
        self.direction.clear();
        self.k.clear();
        self.states.iter_mut().for_each(Vec::clear);
        self.axes.iter_mut().for_each(Vec::clear);
        if let Some(a) = self.attractor.as_mut() {
            a.clear();
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.job_id.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.job_id.is_empty()
    }

    /// Describes the first inconsistency among the column lengths, if any.
    pub(crate) fn shape_error(&self, n_states: usize) -> Option<String> {
        let n = self.len();
        if self.states.len() != n_states {
            return Some(format!(
                "points batch has {} state columns, the dataset stores {n_states}",
                self.states.len()
            ));
        }
        let fixed = [
            ("omega", self.omega.len()),
            ("backlash", self.backlash.len()),
            ("direction", self.direction.len()),
            ("k", self.k.len()),
        ];
        for (name, len) in fixed {
            if len != n {
                return Some(format!("points column {name} has {len} rows, job_id has {n}"));
            }
        }
        if let Some(a) = self.attractor.as_ref().filter(|a| a.len() != n) {
            return Some(format!("points column attractor has {} rows, job_id has {n}", a.len()));
        }
        for (a, column) in self.axes.iter().enumerate() {
            if column.len() != n {
                return Some(format!(
                    "points axis column {a} has {} rows, job_id has {n}",
                    column.len()
                ));
            }
        }
        for (s, column) in self.states.iter().enumerate() {
            if column.len() != n {
                return Some(format!(
                    "points state column {s} has {} rows, job_id has {n} (a push with the wrong \
                     number of state values?)",
                    column.len()
                ));
            }
        }
        None
    }

    /// Reorders the rows by (job_id, k).
    pub(crate) fn sort_by_job_and_k(&mut self) {
        let mut order: Vec<usize> = (0..self.len()).collect();
        let attractor = |i: usize| self.attractor.as_ref().map_or(0, |a| a[i]);
        order.sort_by_key(|&i| (self.job_id[i], attractor(i), self.k[i]));
        if order.iter().enumerate().all(|(a, &b)| a == b) {
            return;
        }
        fn permute<T: Clone>(v: &mut Vec<T>, order: &[usize]) {
            *v = order.iter().map(|&i| v[i].clone()).collect();
        }
        permute(&mut self.job_id, &order);
        permute(&mut self.omega, &order);
        permute(&mut self.backlash, &order);
        permute(&mut self.direction, &order);
        permute(&mut self.k, &order);
        if let Some(a) = self.attractor.as_mut() {
            permute(a, &order);
        }
        for column in self.states.iter_mut().chain(self.axes.iter_mut()) {
            permute(column, &order);
        }
    }
}

/// All committed points of a dataset, sorted by (job_id, k).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointsTable {
    /// Names of the state columns, in order (e.g. `["lam", "dlam"]`).
    pub state_names: Vec<String>,
    /// The rows.
    pub points: PointsBatch,
}

impl PointsTable {
    /// The column of state `name`, if stored.
    pub fn state(&self, name: &str) -> Option<&[f64]> {
        let s = self.state_names.iter().position(|n| n == name)?;
        self.points.states.get(s).map(Vec::as_slice)
    }

    /// Number of rows.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.points.len()
    }
}

/// Builds the summary record batch.
pub(crate) fn summary_to_batch(rows: &[SummaryRow]) -> Result<RecordBatch, ArrowError> {
    let columns: Vec<ArrayRef> = SUMMARY_COLUMNS
        .iter()
        .map(|c| -> ArrayRef {
            match c.access {
                Access::U64(get, _) => {
                    Arc::new(UInt64Array::from_iter_values(rows.iter().map(get)))
                }
                Access::U32(get, _) => {
                    Arc::new(UInt32Array::from_iter_values(rows.iter().map(get)))
                }
                Access::F64(get, _) => {
                    Arc::new(Float64Array::from_iter_values(rows.iter().map(get)))
                }
                Access::OptF64(get, _) => Arc::new(
                    // A NaN that slipped through is written as null too.
                    rows.iter().map(|r| get(r).filter(|v| !v.is_nan())).collect::<Float64Array>(),
                ),
                Access::Str(get, _) => {
                    Arc::new(StringArray::from_iter_values(rows.iter().map(get)))
                }
                Access::OptStr(get, _) => Arc::new(rows.iter().map(get).collect::<StringArray>()),
                Access::OptBool(get, _) => Arc::new(rows.iter().map(get).collect::<BooleanArray>()),
            }
        })
        .collect();
    let names: Vec<String> =
        rows.first().map_or_else(Vec::new, |r| r.axes.iter().map(|(n, _)| n.clone()).collect());
    let mut columns = columns;
    for i in 0..names.len() {
        columns.push(Arc::new(Float64Array::from_iter_values(
            rows.iter().map(|r| r.axes.get(i).map_or(f64::NAN, |a| a.1)),
        )));
    }
    RecordBatch::try_new(summary_schema_with(&names), columns)
}

/// Checks a summary part's schema: every column it has must be one of [`SUMMARY_COLUMNS`] with
/// the same type, and the CONTRACT columns must be there. Datasets written before a column
/// existed (or when NaN stood for null: non-nullable float columns) are read as they are.
pub(crate) fn check_summary_schema(path: &Path, actual: &Schema) -> Result<(), DatasetError> {
    let mismatch = |what: String| DatasetError::SchemaMismatch { path: path.to_owned(), what };
    for f in actual.fields().iter().filter(|f| !is_axis(f)) {
        let Some(c) = SUMMARY_COLUMNS.iter().find(|c| c.name == f.name()) else {
            return Err(mismatch(format!("unknown column {}", f.name())));
        };
        let ty = data_type(&c.access);
        if &ty != f.data_type() {
            return Err(mismatch(format!(
                "column {} {} where {ty} was expected",
                f.name(),
                f.data_type()
            )));
        }
    }
    for c in &SUMMARY_COLUMNS[..15] {
        if actual.field_with_name(c.name).is_err() {
            return Err(mismatch(format!("column {} is missing", c.name)));
        }
    }
    Ok(())
}

/// Builds the points record batch (the caller has checked the shape).
pub(crate) fn points_to_batch(
    state_names: &[String],
    points: &PointsBatch,
) -> Result<RecordBatch, ArrowError> {
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from(points.job_id.clone())),
        Arc::new(Float64Array::from(points.omega.clone())),
        Arc::new(Float64Array::from(points.backlash.clone())),
        Arc::new(StringArray::from_iter_values(points.direction.iter())),
        Arc::new(UInt32Array::from(points.k.clone())),
    ];
    columns
        .extend(points.states.iter().map(|c| Arc::new(Float64Array::from(c.clone())) as ArrayRef));
    columns.extend(points.axes.iter().map(|c| Arc::new(Float64Array::from(c.clone())) as ArrayRef));
    if let Some(a) = &points.attractor {
        columns.push(Arc::new(UInt32Array::from(a.clone())));
    }
    let schema = points_schema_full(state_names, &points.axis_names, points.attractor.is_some());
    RecordBatch::try_new(schema, columns)
}

/// Checks that `actual` has exactly the columns of `expected` (names, types, nullability).
pub(crate) fn check_schema(
    path: &Path,
    expected: &Schema,
    actual: &Schema,
) -> Result<(), DatasetError> {
    let mismatch = |what: String| DatasetError::SchemaMismatch { path: path.to_owned(), what };
    if expected.fields().len() != actual.fields().len() {
        let names = |s: &Schema| s.fields().iter().map(|f| f.name().clone()).collect::<Vec<_>>();
        return Err(mismatch(format!(
            "columns {:?}, expected {:?}",
            names(actual),
            names(expected)
        )));
    }
    for (e, a) in expected.fields().iter().zip(actual.fields()) {
        if e.name() != a.name()
            || e.data_type() != a.data_type()
            || e.is_nullable() != a.is_nullable()
        {
            return Err(mismatch(format!(
                "column {} {}{} where {} {}{} was expected",
                a.name(),
                a.data_type(),
                if a.is_nullable() { " (nullable)" } else { "" },
                e.name(),
                e.data_type(),
                if e.is_nullable() { " (nullable)" } else { "" },
            )));
        }
    }
    Ok(())
}

/// The state names of a points schema (the columns after `k`).
pub(crate) fn state_names_of(schema: &Schema) -> Vec<String> {
    schema
        .fields()
        .iter()
        .skip(POINTS_FIXED_COLUMNS)
        .filter(|f| !is_axis(f) && f.name() != ATTRACTOR_COLUMN)
        .map(|f| f.name().clone())
        .collect()
}

fn column_error(path: &Path, index: usize) -> DatasetError {
    DatasetError::SchemaMismatch {
        path: path.to_owned(),
        what: format!("column {index} has an unexpected type"),
    }
}

fn u64s(path: &Path, batch: &RecordBatch, i: usize) -> Result<Vec<u64>, DatasetError> {
    let a =
        batch.column(i).as_primitive_opt::<UInt64Type>().ok_or_else(|| column_error(path, i))?;
    Ok(a.values().to_vec())
}

fn u32s(path: &Path, batch: &RecordBatch, i: usize) -> Result<Vec<u32>, DatasetError> {
    let a =
        batch.column(i).as_primitive_opt::<UInt32Type>().ok_or_else(|| column_error(path, i))?;
    Ok(a.values().to_vec())
}

fn f64s(path: &Path, batch: &RecordBatch, i: usize) -> Result<Vec<f64>, DatasetError> {
    let a =
        batch.column(i).as_primitive_opt::<Float64Type>().ok_or_else(|| column_error(path, i))?;
    Ok(a.values().to_vec())
}

fn strings(
    path: &Path,
    batch: &RecordBatch,
    i: usize,
) -> Result<Vec<Option<String>>, DatasetError> {
    let a = batch.column(i).as_string_opt::<i32>().ok_or_else(|| column_error(path, i))?;
    Ok(a.iter().map(|v| v.map(str::to_owned)).collect())
}

fn required_strings(
    path: &Path,
    batch: &RecordBatch,
    i: usize,
) -> Result<Vec<String>, DatasetError> {
    strings(path, batch, i)?
        .into_iter()
        .map(|v| {
            v.ok_or_else(|| DatasetError::CorruptPart {
                path: path.to_owned(),
                what: format!("null in non-nullable column {i}"),
            })
        })
        .collect()
}

/// Decodes a summary record batch (schema already checked) into rows, appending to `out`.
/// Columns the part does not have keep their default (null, 0); NaN in a float column that
/// is nullable today (older datasets) reads as null.
pub(crate) fn summary_from_batch(
    path: &Path,
    batch: &RecordBatch,
    out: &mut Vec<SummaryRow>,
) -> Result<(), DatasetError> {
    let n = batch.num_rows();
    let mut rows = vec![SummaryRow::default(); n];
    let schema = batch.schema();
    for c in SUMMARY_COLUMNS {
        let Ok(i) = schema.index_of(c.name) else { continue };
        match c.access {
            Access::U64(_, set) => {
                for (r, v) in rows.iter_mut().zip(u64s(path, batch, i)?) {
                    set(r, v);
                }
            }
            Access::U32(_, set) => {
                for (r, v) in rows.iter_mut().zip(u32s(path, batch, i)?) {
                    set(r, v);
                }
            }
            Access::F64(_, set) => {
                for (r, v) in rows.iter_mut().zip(f64s(path, batch, i)?) {
                    set(r, v);
                }
            }
            Access::OptF64(_, set) => {
                let a = batch
                    .column(i)
                    .as_primitive_opt::<Float64Type>()
                    .ok_or_else(|| column_error(path, i))?;
                for (r, v) in rows.iter_mut().zip(a.iter()) {
                    set(r, v.filter(|v| !v.is_nan()));
                }
            }
            Access::Str(_, set) => {
                for (r, v) in rows.iter_mut().zip(required_strings(path, batch, i)?) {
                    set(r, v);
                }
            }
            Access::OptStr(_, set) => {
                for (r, v) in rows.iter_mut().zip(strings(path, batch, i)?) {
                    set(r, v);
                }
            }
            Access::OptBool(_, set) => {
                let a = batch.column(i).as_boolean_opt().ok_or_else(|| column_error(path, i))?;
                for (r, v) in rows.iter_mut().zip(a.iter()) {
                    set(r, v);
                }
            }
        }
    }
    for name in axis_names_of(schema.as_ref()) {
        let Ok(i) = schema.index_of(&name) else { continue };
        for (r, v) in rows.iter_mut().zip(f64s(path, batch, i)?) {
            r.axes.push((name.clone(), v));
        }
    }
    out.append(&mut rows);
    Ok(())
}

/// Decodes a points record batch (schema already checked) and appends it to `out`.
pub(crate) fn points_from_batch(
    path: &Path,
    batch: &RecordBatch,
    out: &mut PointsBatch,
) -> Result<(), DatasetError> {
    out.job_id.extend(u64s(path, batch, 0)?);
    out.omega.extend(f64s(path, batch, 1)?);
    out.backlash.extend(f64s(path, batch, 2)?);
    out.direction.extend(required_strings(path, batch, 3)?);
    out.k.extend(u32s(path, batch, 4)?);
    for (s, column) in out.states.iter_mut().enumerate() {
        column.extend(f64s(path, batch, POINTS_FIXED_COLUMNS + s)?);
    }
    let names = axis_names_of(batch.schema().as_ref());
    if out.axis_names.is_empty() && !names.is_empty() {
        out.axes = vec![Vec::new(); names.len()];
        out.axis_names = names.clone();
    }
    let first = POINTS_FIXED_COLUMNS + out.states.len();
    for (a, column) in out.axes.iter_mut().enumerate() {
        column.extend(f64s(path, batch, first + a)?);
    }
    if let Ok(i) = batch.schema().index_of(ATTRACTOR_COLUMN) {
        out.attractor.get_or_insert_with(Vec::new).extend(u32s(path, batch, i)?);
    }
    Ok(())
}

/// The columns of `stability/*.parquet` after `omega` and the parameter's column: name, type,
/// unit, meaning (all nullable: a cell whose multipliers could not be computed has nulls and a
/// message).
pub(crate) const STABILITY_COLUMNS: &[(&str, DataType, &str, &str)] = &[
    ("rho", DataType::Float64, "1", "spectral radius of the one-period monodromy matrix (largest Floquet multiplier modulus); <= 1 stable"),
    ("critical", DataType::Utf8, "", "how the cell is unstable, from its critical multiplier: flip (real < -1) | fold (real > 1) | torus (complex pair outside the unit circle); null when stable"),
    ("mu_re", DataType::Float64, "1", "critical (largest-modulus) Floquet multiplier, real part"),
    ("mu_im", DataType::Float64, "1", "critical Floquet multiplier, imaginary part"),
    ("message", DataType::Utf8, "", "why the cell has no multipliers (null when it has them)"),
];

/// The Arrow schema of `stability/*.parquet`: `omega`, the parameter axis's column `param`
/// (an axis column), then [`STABILITY_COLUMNS`].
pub(crate) fn stability_schema(param: &str) -> SchemaRef {
    let mut f = vec![
        described_field(
            "omega",
            DataType::Float64,
            false,
            "1",
            "dimensionless mesh frequency omega_h (the Mathieu equation: its frequency omega)",
        ),
        axis_field(param),
    ];
    f.extend(
        STABILITY_COLUMNS.iter().map(|(n, t, u, d)| described_field(n, t.clone(), true, u, d)),
    );
    Arc::new(Schema::new(f))
}

/// The columns of `boundaries/*.parquet`: name, type, nullable, unit, meaning.
pub(crate) const BOUNDARY_COLUMNS: &[(&str, DataType, bool, &str, &str)] = &[
    ("param", DataType::Utf8, false, "", "the chart's parameter axis (its key)"),
    ("value", DataType::Float64, false, "1", "the parameter's value on this line of the chart"),
    ("omega", DataType::Float64, false, "1", "the located boundary: omega_h where the spectral radius crosses 1"),
    ("type", DataType::Utf8, false, "", "the instability on the unstable side: flip | fold | torus"),
    ("mu_re", DataType::Float64, true, "1", "critical Floquet multiplier at the boundary (the unstable evaluation nearest it), real part"),
    ("mu_im", DataType::Float64, true, "1", "critical Floquet multiplier at the boundary, imaginary part"),
    ("lo", DataType::Float64, false, "1", "the final bracket on omega_h, lower end"),
    ("hi", DataType::Float64, false, "1", "the final bracket on omega_h, upper end"),
];

/// The Arrow schema of `boundaries/*.parquet` ([`BOUNDARY_COLUMNS`]).
pub(crate) fn boundaries_schema() -> SchemaRef {
    Arc::new(Schema::new(
        BOUNDARY_COLUMNS
            .iter()
            .map(|(n, t, null, u, d)| described_field(n, t.clone(), *null, u, d))
            .collect::<Vec<_>>(),
    ))
}
