//! Row types and Arrow schemas of the two tables (docs/interface.md "Dataset").

use std::path::Path;
use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt32Type, UInt64Type};
use arrow_array::{
    Array, ArrayRef, Float64Array, RecordBatch, StringArray, UInt32Array, UInt64Array,
};
use arrow_schema::{ArrowError, DataType, Field, Schema, SchemaRef};

use super::DatasetError;

/// One job's summary: one row of `summary/*.parquet`.
///
/// The first fifteen fields are the CONTRACT columns; the rest are evidence columns.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    /// Job id (unique within a plan).
    pub job_id: u64,
    /// Mesh frequency ω_h.
    pub omega: f64,
    /// Dimensionless half backlash b.
    pub backlash: f64,
    /// "independent" | "up" | "down".
    pub direction: String,
    /// `period-N`, `quasi-periodic`, `chaotic` or `diverged`.
    pub class: String,
    /// Period N, 0 when not periodic.
    pub period: u32,
    /// Largest Lyapunov exponent.
    pub lle: f64,
    /// `no-impact`, `single-sided` or `double-sided`.
    pub contact: String,
    /// Minimum of λ over the recorded window.
    pub lam_min: f64,
    /// Maximum of λ over the recorded window.
    pub lam_max: f64,
    /// RMS of λ over the recorded window.
    pub lam_rms: f64,
    /// Right-hand-side evaluations.
    pub rhs_evals: u64,
    /// Wall-clock time of the job in milliseconds.
    pub wall_ms: f64,
    /// "ok" | "diverged" | "failed".
    pub status: String,
    /// Diagnostic message (nullable).
    pub message: Option<String>,
    /// The plan unit this job belongs to.
    pub unit_id: u64,
    /// Accepted integration steps.
    pub steps: u64,
    /// 0–1 test for chaos statistic K.
    pub zero_one_k: f64,
    /// Number of distinct Poincaré points.
    pub distinct_points: u32,
    /// Number of spectral lines in the λ spectrum.
    pub spectral_lines: u32,
    /// Fraction of spectral power that is broadband.
    pub broadband_fraction: f64,
    /// Fraction of time with teeth separated (dead zone).
    pub separation_fraction: f64,
    /// Fraction of time in back-side contact.
    pub backside_fraction: f64,
    /// Mean of λ over the window (null without samples).
    pub lam_mean: Option<f64>,
    /// RMS of λ − mean over the window.
    pub lam_std: Option<f64>,
    /// Peak-to-peak of λ over the window.
    pub lam_pp: Option<f64>,
    /// Dynamic load factor: largest mesh force over the window / static mesh force.
    pub dlf: Option<f64>,
    /// One value per swept parameter key besides omega and backlash (`[grid] zeta_m = …`),
    /// written as trailing Float64 columns named by the key (field metadata role = axis).
    pub axes: Vec<(String, f64)>,
}

/// Field metadata key marking a column as a sweep axis (`facegear.role` = `axis`).
pub const ROLE_KEY: &str = "facegear.role";

/// A non-null Float64 axis column named `name`.
fn axis_field(name: &str) -> Field {
    Field::new(name, DataType::Float64, false).with_metadata(std::collections::HashMap::from([(
        ROLE_KEY.to_string(),
        "axis".to_string(),
    )]))
}

/// The names of the axis columns of a schema (fields whose metadata role is `axis`).
pub(crate) fn axis_names_of(schema: &Schema) -> Vec<String> {
    schema
        .fields()
        .iter()
        .filter(|f| f.metadata().get(ROLE_KEY).map(String::as_str) == Some("axis"))
        .map(|f| f.name().clone())
        .collect()
}

/// The summary schema with one trailing axis column per name.
pub fn summary_schema_with(axis_names: &[String]) -> SchemaRef {
    let base = summary_schema();
    let mut fields: Vec<Field> = base.fields().iter().map(|f| f.as_ref().clone()).collect();
    fields.extend(axis_names.iter().map(|n| axis_field(n)));
    Arc::new(Schema::new(fields))
}

/// Number of summary columns before the axis columns.
pub(crate) fn summary_fixed_columns() -> usize {
    summary_schema().fields().len()
}

/// The Arrow schema of the summary table, in column order.
pub fn summary_schema() -> SchemaRef {
    use DataType::{Float64, UInt32, UInt64, Utf8};
    let f = |name: &str, ty: DataType| Field::new(name, ty, false);
    Arc::new(Schema::new(vec![
        f("job_id", UInt64),
        f("omega", Float64),
        f("backlash", Float64),
        f("direction", Utf8),
        f("class", Utf8),
        f("period", UInt32),
        f("lle", Float64),
        f("contact", Utf8),
        f("lam_min", Float64),
        f("lam_max", Float64),
        f("lam_rms", Float64),
        f("rhs_evals", UInt64),
        f("wall_ms", Float64),
        f("status", Utf8),
        Field::new("message", Utf8, true),
        f("unit_id", UInt64),
        f("steps", UInt64),
        f("zero_one_k", Float64),
        f("distinct_points", UInt32),
        f("spectral_lines", UInt32),
        f("broadband_fraction", Float64),
        f("separation_fraction", Float64),
        f("backside_fraction", Float64),
        Field::new("lam_mean", Float64, true),
        Field::new("lam_std", Float64, true),
        Field::new("lam_pp", Float64, true),
        Field::new("dlf", Float64, true),
    ]))
}

/// The Arrow schema of the points table: `job_id, omega, backlash, direction, k`, then one
/// non-null Float64 column per state name.
#[allow(dead_code)] // the module API (tests, readers); the writer uses points_schema_with
pub fn points_schema(state_names: &[String]) -> SchemaRef {
    points_schema_with(state_names, &[])
}

/// The points schema with one trailing axis column per name (after the states).
pub fn points_schema_with(state_names: &[String], axis_names: &[String]) -> SchemaRef {
    let mut fields = vec![
        Field::new("job_id", DataType::UInt64, false),
        Field::new("omega", DataType::Float64, false),
        Field::new("backlash", DataType::Float64, false),
        Field::new("direction", DataType::Utf8, false),
        Field::new("k", DataType::UInt32, false),
    ];
    fields
        .extend(state_names.iter().map(|name| Field::new(name.as_str(), DataType::Float64, false)));
    fields.extend(axis_names.iter().map(|n| axis_field(n)));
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

    /// Appends all rows of `other` (same number of state columns).
    pub fn append(&mut self, other: &mut PointsBatch) {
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
    }

    /// Number of rows.
    #[allow(dead_code)]
    pub fn len(&self) -> usize {
        self.job_id.len()
    }

    /// Whether there are no rows.
    #[allow(dead_code)]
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
        order.sort_by_key(|&i| (self.job_id[i], self.k[i]));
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
    #[allow(dead_code)]
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are no rows.
    #[allow(dead_code)]
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// Builds the summary record batch.
pub(crate) fn summary_to_batch(rows: &[SummaryRow]) -> Result<RecordBatch, ArrowError> {
    fn col<T, A: Array + 'static>(
        rows: &[SummaryRow],
        get: impl Fn(&SummaryRow) -> T,
        make: impl Fn(Vec<T>) -> A,
    ) -> ArrayRef {
        Arc::new(make(rows.iter().map(get).collect()))
    }
    let s = |get: fn(&SummaryRow) -> &str| -> ArrayRef {
        Arc::new(StringArray::from_iter_values(rows.iter().map(get)))
    };
    let columns: Vec<ArrayRef> = vec![
        col(rows, |r| r.job_id, UInt64Array::from),
        col(rows, |r| r.omega, Float64Array::from),
        col(rows, |r| r.backlash, Float64Array::from),
        s(|r| &r.direction),
        s(|r| &r.class),
        col(rows, |r| r.period, UInt32Array::from),
        col(rows, |r| r.lle, Float64Array::from),
        s(|r| &r.contact),
        col(rows, |r| r.lam_min, Float64Array::from),
        col(rows, |r| r.lam_max, Float64Array::from),
        col(rows, |r| r.lam_rms, Float64Array::from),
        col(rows, |r| r.rhs_evals, UInt64Array::from),
        col(rows, |r| r.wall_ms, Float64Array::from),
        s(|r| &r.status),
        Arc::new(rows.iter().map(|r| r.message.as_deref()).collect::<StringArray>()),
        col(rows, |r| r.unit_id, UInt64Array::from),
        col(rows, |r| r.steps, UInt64Array::from),
        col(rows, |r| r.zero_one_k, Float64Array::from),
        col(rows, |r| r.distinct_points, UInt32Array::from),
        col(rows, |r| r.spectral_lines, UInt32Array::from),
        col(rows, |r| r.broadband_fraction, Float64Array::from),
        col(rows, |r| r.separation_fraction, Float64Array::from),
        col(rows, |r| r.backside_fraction, Float64Array::from),
        col(rows, |r| r.lam_mean, Float64Array::from),
        col(rows, |r| r.lam_std, Float64Array::from),
        col(rows, |r| r.lam_pp, Float64Array::from),
        col(rows, |r| r.dlf, Float64Array::from),
    ];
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
    RecordBatch::try_new(points_schema_with(state_names, &points.axis_names), columns)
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

/// The state names of a points schema (the columns after `k`, axis columns left out).
pub(crate) fn state_names_of(schema: &Schema) -> Vec<String> {
    schema
        .fields()
        .iter()
        .skip(POINTS_FIXED_COLUMNS)
        .filter(|f| f.metadata().get(ROLE_KEY).map(String::as_str) != Some("axis"))
        .map(|f| f.name().clone())
        .collect()
}

fn opt_f64s(path: &Path, batch: &RecordBatch, i: usize) -> Result<Vec<Option<f64>>, DatasetError> {
    let a =
        batch.column(i).as_primitive_opt::<Float64Type>().ok_or_else(|| column_error(path, i))?;
    Ok(a.iter().collect())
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
pub(crate) fn summary_from_batch(
    path: &Path,
    batch: &RecordBatch,
    out: &mut Vec<SummaryRow>,
) -> Result<(), DatasetError> {
    let job_id = u64s(path, batch, 0)?;
    let omega = f64s(path, batch, 1)?;
    let backlash = f64s(path, batch, 2)?;
    let direction = required_strings(path, batch, 3)?;
    let class = required_strings(path, batch, 4)?;
    let period = u32s(path, batch, 5)?;
    let lle = f64s(path, batch, 6)?;
    let contact = required_strings(path, batch, 7)?;
    let lam_min = f64s(path, batch, 8)?;
    let lam_max = f64s(path, batch, 9)?;
    let lam_rms = f64s(path, batch, 10)?;
    let rhs_evals = u64s(path, batch, 11)?;
    let wall_ms = f64s(path, batch, 12)?;
    let status = required_strings(path, batch, 13)?;
    let message = strings(path, batch, 14)?;
    let unit_id = u64s(path, batch, 15)?;
    let steps = u64s(path, batch, 16)?;
    let zero_one_k = f64s(path, batch, 17)?;
    let distinct_points = u32s(path, batch, 18)?;
    let spectral_lines = u32s(path, batch, 19)?;
    let broadband_fraction = f64s(path, batch, 20)?;
    let separation_fraction = f64s(path, batch, 21)?;
    let backside_fraction = f64s(path, batch, 22)?;
    let lam_mean = opt_f64s(path, batch, 23)?;
    let lam_std = opt_f64s(path, batch, 24)?;
    let lam_pp = opt_f64s(path, batch, 25)?;
    let dlf = opt_f64s(path, batch, 26)?;
    let fixed = summary_fixed_columns();
    let axis_names = axis_names_of(batch.schema().as_ref());
    let axis_values = (0..axis_names.len())
        .map(|a| f64s(path, batch, fixed + a))
        .collect::<Result<Vec<_>, _>>()?;
    let mut direction = direction.into_iter();
    let mut class = class.into_iter();
    let mut contact = contact.into_iter();
    let mut status = status.into_iter();
    let mut message = message.into_iter();
    out.reserve(job_id.len());
    for i in 0..job_id.len() {
        out.push(SummaryRow {
            job_id: job_id[i],
            omega: omega[i],
            backlash: backlash[i],
            direction: direction.next().unwrap_or_default(),
            class: class.next().unwrap_or_default(),
            period: period[i],
            lle: lle[i],
            contact: contact.next().unwrap_or_default(),
            lam_min: lam_min[i],
            lam_max: lam_max[i],
            lam_rms: lam_rms[i],
            rhs_evals: rhs_evals[i],
            wall_ms: wall_ms[i],
            status: status.next().unwrap_or_default(),
            message: message.next().flatten(),
            unit_id: unit_id[i],
            steps: steps[i],
            zero_one_k: zero_one_k[i],
            distinct_points: distinct_points[i],
            spectral_lines: spectral_lines[i],
            broadband_fraction: broadband_fraction[i],
            separation_fraction: separation_fraction[i],
            backside_fraction: backside_fraction[i],
            lam_mean: lam_mean[i],
            lam_std: lam_std[i],
            lam_pp: lam_pp[i],
            dlf: dlf[i],
            axes: axis_names.iter().zip(&axis_values).map(|(n, v)| (n.clone(), v[i])).collect(),
        });
    }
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
    Ok(())
}
