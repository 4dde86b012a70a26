//! The two tables of a basins dataset (`facegear basins`, CONTRACT.md "Coexisting attractors"):
//!
//! ```text
//! DIR/manifest.json        what the plane is, every resolved setting, version, git revision
//! DIR/basins.parquet       one row per cell of the plane of initial conditions
//! DIR/attractors.parquet   one row per attractor found
//! ```
//!
//! Each file is written whole through the one atomic writer (temp file → fsync → rename → fsync
//! directory), so a file that exists is complete. Every field carries `description` and `unit`
//! metadata ([`described_field`]).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray, UInt32Array, UInt64Array};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::file::metadata::KeyValue;

use super::schema::described_field;
use super::writer::{write_parquet, writer_properties};
use super::DatasetError;

/// File name of the cell table.
pub const BASINS_FILE: &str = "basins.parquet";
/// File name of the attractor table.
pub const ATTRACTORS_FILE: &str = "attractors.parquet";
/// Temp-file tag of the basins writers.
const TAG: &str = "basins";

/// One cell of the plane: one row of `basins.parquet`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellRow {
    /// Row-major index `iy · nx + ix`.
    pub cell: u64,
    /// Column of the cell (along the first state).
    pub ix: u32,
    /// Row of the cell (along the second state).
    pub iy: u32,
    /// The first state's initial value (the cell's centre).
    pub x: f64,
    /// The second state's initial value.
    pub y: f64,
    /// The attractor the start ended on.
    pub attractor: u32,
    /// Plain periods run before a known attractor captured it; `None`: analysed in full.
    pub captured_after: Option<u32>,
}

/// One attractor: one row of `attractors.parquet` (the contract's columns, then `status`,
/// `first_cell` and `section_points`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AttractorRow {
    pub job_id: u64,
    pub attractor: u32,
    pub class: String,
    pub period: u32,
    pub lle: Option<f64>,
    pub contact: String,
    pub basin_fraction: f64,
    pub starts: u32,
    pub lam_min: Option<f64>,
    pub lam_max: Option<f64>,
    pub lam_rms: Option<f64>,
    pub status: String,
    pub first_cell: Option<u64>,
    pub section_points: u32,
}

/// The schema of `basins.parquet`; the coordinate columns are named by the plane's states.
pub fn basins_schema(x_name: &str, y_name: &str) -> SchemaRef {
    let coord = |name: &str, axis: &str| {
        described_field(
            name,
            DataType::Float64,
            false,
            "1",
            &format!(
                "initial value of state {name} (the {axis} axis of the plane; the cell's centre)"
            ),
        )
    };
    Arc::new(Schema::new(vec![
        described_field("cell", DataType::UInt64, false, "", "cell index iy * nx + ix"),
        described_field("ix", DataType::UInt32, false, "", "column of the cell, from 0"),
        described_field("iy", DataType::UInt32, false, "", "row of the cell, from 0"),
        coord(x_name, "first"),
        coord(y_name, "second"),
        described_field(
            "attractor",
            DataType::UInt32,
            false,
            "",
            "the attractor the start ended on (attractors.parquet)",
        ),
        described_field(
            "captured_after",
            DataType::UInt32,
            true,
            "forcing periods",
            "plain periods before a known attractor captured the start (null: analysed in full)",
        ),
    ]))
}

/// The columns of `attractors.parquet`: name, type, nullable, unit, meaning.
const ATTRACTOR_COLUMNS: &[(&str, DataType, bool, &str, &str)] = &[
    ("job_id", DataType::UInt64, false, "", "job id: always 0 (one operating point)"),
    ("attractor", DataType::UInt32, false, "", "attractor id, in the order found"),
    (
        "class",
        DataType::Utf8,
        false,
        "",
        "period-N | quasi-periodic | chaotic | diverged | unclassified",
    ),
    ("period", DataType::UInt32, false, "forcing periods", "N of period-N, 0 when not periodic"),
    (
        "lle",
        DataType::Float64,
        true,
        "1/tau",
        "largest Lyapunov exponent per unit dimensionless time",
    ),
    (
        "contact",
        DataType::Utf8,
        false,
        "",
        "no-impact | single-sided | double-sided | unclassified",
    ),
    (
        "basin_fraction",
        DataType::Float64,
        false,
        "1",
        "fraction of the plane's cells that ended on it",
    ),
    ("starts", DataType::UInt32, false, "", "cells of the plane that ended on it"),
    ("lam_min", DataType::Float64, true, "1", "minimum of lam over the recorded window"),
    ("lam_max", DataType::Float64, true, "1", "maximum of lam over the recorded window"),
    ("lam_rms", DataType::Float64, true, "1", "root mean square of lam over the recorded window"),
    ("status", DataType::Utf8, false, "", "ok | diverged | failed (of the run that found it)"),
    (
        "first_cell",
        DataType::UInt64,
        true,
        "",
        "the cell whose start found it (null: the static equilibrium's start)",
    ),
    (
        "section_points",
        DataType::UInt32,
        false,
        "",
        "section points it is matched by (one cycle of an orbit, the window of a set)",
    ),
];

/// The schema of `attractors.parquet`.
pub fn attractors_schema() -> SchemaRef {
    Arc::new(Schema::new(
        ATTRACTOR_COLUMNS
            .iter()
            .map(|(n, t, null, u, d)| described_field(n, t.clone(), *null, u, d))
            .collect::<Vec<Field>>(),
    ))
}

fn kv(metadata: &[(&str, String)]) -> Vec<KeyValue> {
    metadata.iter().map(|(k, v)| KeyValue::new((*k).to_owned(), v.clone())).collect()
}

/// Writes `dir/basins.parquet` (cells in the order given) with `metadata` as key-value pairs.
pub fn write_basins(
    dir: &Path,
    x_name: &str,
    y_name: &str,
    rows: &[CellRow],
    metadata: &[(&str, String)],
) -> Result<PathBuf, DatasetError> {
    let cols: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from_iter_values(rows.iter().map(|r| r.cell))),
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.ix))),
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.iy))),
        Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.x))),
        Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.y))),
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.attractor))),
        Arc::new(UInt32Array::from(rows.iter().map(|r| r.captured_after).collect::<Vec<_>>())),
    ];
    let batch = RecordBatch::try_new(basins_schema(x_name, y_name), cols)
        .map_err(|e| DatasetError::arrow("build the basins batch for", dir.join(BASINS_FILE), e))?;
    write_parquet(dir, BASINS_FILE, TAG, &writer_properties(), &batch, kv(metadata))?;
    Ok(dir.join(BASINS_FILE))
}

/// Writes `dir/attractors.parquet` with `metadata` as key-value pairs.
pub fn write_attractors(
    dir: &Path,
    rows: &[AttractorRow],
    metadata: &[(&str, String)],
) -> Result<PathBuf, DatasetError> {
    let u32s = |g: fn(&AttractorRow) -> u32| -> ArrayRef {
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(g)))
    };
    let f64s = |g: fn(&AttractorRow) -> Option<f64>| -> ArrayRef {
        // A missing number is null, never NaN.
        Arc::new(Float64Array::from(
            rows.iter().map(|r| g(r).filter(|v| v.is_finite())).collect::<Vec<_>>(),
        ))
    };
    let strs = |g: fn(&AttractorRow) -> &str| -> ArrayRef {
        Arc::new(StringArray::from_iter_values(rows.iter().map(g)))
    };
    let cols: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from_iter_values(rows.iter().map(|r| r.job_id))),
        u32s(|r| r.attractor),
        strs(|r| &r.class),
        u32s(|r| r.period),
        f64s(|r| r.lle),
        strs(|r| &r.contact),
        Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.basin_fraction))),
        u32s(|r| r.starts),
        f64s(|r| r.lam_min),
        f64s(|r| r.lam_max),
        f64s(|r| r.lam_rms),
        strs(|r| &r.status),
        Arc::new(UInt64Array::from(rows.iter().map(|r| r.first_cell).collect::<Vec<_>>())),
        u32s(|r| r.section_points),
    ];
    let batch = RecordBatch::try_new(attractors_schema(), cols).map_err(|e| {
        DatasetError::arrow("build the attractors batch for", dir.join(ATTRACTORS_FILE), e)
    })?;
    write_parquet(dir, ATTRACTORS_FILE, TAG, &writer_properties(), &batch, kv(metadata))?;
    Ok(dir.join(ATTRACTORS_FILE))
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow_array::cast::AsArray;
    use arrow_array::types::{Float64Type, UInt32Type};
    use arrow_array::Array;
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("facegear-basins-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn read(path: &Path) -> RecordBatch {
        let file = std::fs::File::open(path).unwrap();
        let mut reader = ParquetRecordBatchReaderBuilder::try_new(file).unwrap().build().unwrap();
        reader.next().unwrap().unwrap()
    }

    #[test]
    fn both_tables_round_trip_with_their_metadata() {
        let dir = scratch("round-trip");
        let cells = [
            CellRow {
                cell: 0,
                ix: 0,
                iy: 0,
                x: 0.5,
                y: -1.0,
                attractor: 0,
                captured_after: Some(17),
            },
            CellRow { cell: 1, ix: 1, iy: 0, x: 1.5, y: -1.0, attractor: 1, captured_after: None },
        ];
        write_basins(&dir, "lam", "dlam", &cells, &[("facegear.grid", "2x1".into())]).unwrap();
        let b = read(&dir.join(BASINS_FILE));
        assert_eq!(b.num_rows(), 2);
        let schema = b.schema();
        let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
        assert_eq!(names, ["cell", "ix", "iy", "lam", "dlam", "attractor", "captured_after"]);
        for f in schema.fields() {
            assert!(f.metadata().contains_key("description"), "{}", f.name());
            assert!(f.metadata().contains_key("unit"), "{}", f.name());
        }
        let cap = b.column(6).as_primitive::<UInt32Type>();
        assert_eq!((cap.value(0), cap.is_null(1)), (17, true));
        assert_eq!(b.column(3).as_primitive::<Float64Type>().value(1), 1.5);

        let rows = [AttractorRow {
            class: "period-1".into(),
            period: 1,
            lle: Some(f64::NAN),
            contact: "single-sided".into(),
            basin_fraction: 1.0,
            starts: 2,
            status: "ok".into(),
            section_points: 1,
            ..AttractorRow::default()
        }];
        write_attractors(&dir, &rows, &[]).unwrap();
        let a = read(&dir.join(ATTRACTORS_FILE));
        let schema = a.schema();
        let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
        assert_eq!(
            &names[..11],
            [
                "job_id",
                "attractor",
                "class",
                "period",
                "lle",
                "contact",
                "basin_fraction",
                "starts",
                "lam_min",
                "lam_max",
                "lam_rms"
            ]
        );
        assert!(a.column(4).is_null(0), "a NaN is written as null");
        assert!(a.column(12).is_null(0), "first_cell null: the static equilibrium's start");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
