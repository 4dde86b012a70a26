//! The two-parameter curve table of a continuation dataset, `DIR/two_parameter.parquet`: one
//! row per point of a curve of special points (folds, period doublings, Neimark–Sacker points,
//! grazings) joined across the backlash values of the families (the joining is the executor's
//! `two_parameter` module; this module holds the rows and columns).
//!
//! Written whole (temp file → fsync → rename, [`super::files::write_parquet`]) once every family
//! of the dataset is written, with the plan fingerprint in its key-value metadata. Every field
//! carries `description` and `unit` metadata.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray, UInt32Array};
use arrow_schema::{DataType, Schema, SchemaRef};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::file::metadata::KeyValue;

use super::files::{write_parquet, writer_properties};
use super::schema::described_field;
use super::side::Columns;
use super::{DatasetError, KV_FINGERPRINT};

/// The table's file name inside the dataset directory.
pub const CURVES_FILE: &str = "two_parameter.parquet";
/// Temp-file tag of its writer.
const TAG: &str = "curves";

/// One point of a two-parameter curve.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CurveRow {
    pub curve: u32,
    pub label: String,
    pub period: u32,
    pub point: u32,
    pub omega: f64,
    pub backlash: f64,
    pub branch: u32,
    pub branch_point: u32,
    pub mu_re: f64,
    pub mu_im: f64,
}

/// The columns: name, type, unit, meaning (none nullable).
const COLUMNS: &[(&str, DataType, &str, &str)] = &[
    ("curve", DataType::UInt32, "", "curve id, unique within the dataset"),
    (
        "label",
        DataType::Utf8,
        "",
        "the special points the curve joins: fold | period-doubling | neimark-sacker | grazing",
    ),
    ("period", DataType::UInt32, "forcing periods", "period n of the branch the points lie on"),
    ("point", DataType::UInt32, "", "index of the point along its curve (increasing backlash)"),
    ("omega", DataType::Float64, "1", "dimensionless mesh frequency omega_h of the special point"),
    (
        "backlash",
        DataType::Float64,
        "1",
        "dimensionless half backlash b of the special point's family",
    ),
    (
        "branch",
        DataType::UInt32,
        "",
        "branch id of the special point in its family's branches/ file",
    ),
    ("branch_point", DataType::UInt32, "", "the special point's `point` index along that branch"),
    (
        "mu_re",
        DataType::Float64,
        "1",
        "critical Floquet multiplier at the special point, real part",
    ),
    (
        "mu_im",
        DataType::Float64,
        "1",
        "critical Floquet multiplier at the special point, imaginary part",
    ),
];

/// The Arrow schema of the curve table.
pub fn curves_schema() -> SchemaRef {
    Arc::new(Schema::new(
        COLUMNS
            .iter()
            .map(|(n, t, u, d)| described_field(n, t.clone(), false, u, d))
            .collect::<Vec<_>>(),
    ))
}

fn to_batch(rows: &[CurveRow]) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let u = |g: &dyn Fn(&CurveRow) -> u32| -> ArrayRef {
        Arc::new(UInt32Array::from(rows.iter().map(g).collect::<Vec<_>>()))
    };
    let f = |g: &dyn Fn(&CurveRow) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from(rows.iter().map(g).collect::<Vec<_>>()))
    };
    let label: ArrayRef =
        Arc::new(StringArray::from(rows.iter().map(|r| r.label.as_str()).collect::<Vec<_>>()));
    RecordBatch::try_new(
        curves_schema(),
        vec![
            u(&|r| r.curve),
            label,
            u(&|r| r.period),
            u(&|r| r.point),
            f(&|r| r.omega),
            f(&|r| r.backlash),
            u(&|r| r.branch),
            u(&|r| r.branch_point),
            f(&|r| r.mu_re),
            f(&|r| r.mu_im),
        ],
    )
}

/// Writes `dir/two_parameter.parquet` atomically (replacing an older one), tagged with the
/// fingerprint.
pub fn write_curves(dir: &Path, fingerprint: &str, rows: &[CurveRow]) -> Result<(), DatasetError> {
    let batch = to_batch(rows)
        .map_err(|e| DatasetError::arrow("build curves batch for", dir.join(CURVES_FILE), e))?;
    let metadata = vec![KeyValue::new(KV_FINGERPRINT.to_owned(), fingerprint.to_owned())];
    write_parquet(dir, CURVES_FILE, TAG, &writer_properties(), &batch, metadata)
}

/// The rows of `dir/two_parameter.parquet`, in file order; `None` when there is no such file.
pub fn read_curves(dir: &Path) -> Result<Option<Vec<CurveRow>>, DatasetError> {
    let path = dir.join(CURVES_FILE);
    let file = match File::open(&path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(DatasetError::io("open", &path, e)),
    };
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.build())
        .map_err(|e| DatasetError::parquet("read", &path, e))?;
    let mut rows = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| DatasetError::arrow("decode", path.clone(), e))?;
        read_batch(&batch, &mut rows)
            .map_err(|what| DatasetError::CorruptPart { path: path.clone(), what })?;
    }
    Ok(Some(rows))
}

fn read_batch(batch: &RecordBatch, rows: &mut Vec<CurveRow>) -> Result<(), String> {
    let c = Columns(batch);
    let (curve, period, point) = (c.u32s("curve")?, c.u32s("period")?, c.u32s("point")?);
    let (branch, branch_point, label) =
        (c.u32s("branch")?, c.u32s("branch_point")?, c.text("label")?);
    let (omega, backlash) = (c.real("omega")?, c.real("backlash")?);
    let (mu_re, mu_im) = (c.real("mu_re")?, c.real("mu_im")?);
    for i in 0..batch.num_rows() {
        let v = |x: &[Option<f64>]| x[i].unwrap_or(f64::NAN);
        rows.push(CurveRow {
            curve: curve[i],
            label: label[i].clone(),
            period: period[i],
            point: point[i],
            omega: v(&omega),
            backlash: v(&backlash),
            branch: branch[i],
            branch_point: branch_point[i],
            mu_re: v(&mu_re),
            mu_im: v(&mu_im),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_rows_round_trip_with_described_fields() {
        let dir = std::env::temp_dir().join(format!("facegear-curves-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        assert_eq!(read_curves(&dir).unwrap(), None);
        let rows = vec![
            CurveRow {
                curve: 0,
                label: "fold".into(),
                period: 1,
                point: 0,
                omega: 1.0055,
                backlash: 2.0,
                branch: 0,
                branch_point: 12,
                mu_re: 1.0,
                mu_im: 0.0,
            },
            CurveRow {
                curve: 1,
                label: "period-doubling".into(),
                period: 2,
                point: 0,
                omega: 1.18,
                backlash: 2.5,
                branch: 2,
                branch_point: 3,
                mu_re: -1.0,
                mu_im: 1e-9,
            },
        ];
        write_curves(&dir, "fp", &rows).unwrap();
        assert_eq!(read_curves(&dir).unwrap(), Some(rows));
        for f in curves_schema().fields() {
            assert!(f.metadata().get("description").is_some_and(|d| !d.is_empty()), "{}", f.name());
            assert!(f.metadata().contains_key("unit"), "{}", f.name());
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
