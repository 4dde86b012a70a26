//! The two tables of a basins dataset (`facegear basins`, docs/reference/datasets.md):
//!
//! ```text
//! DIR/manifest.json        what the plane is, every resolved setting, version, git revision
//! DIR/basins.parquet       one row per cell of the plane of initial conditions
//! DIR/attractors.parquet   one row per attractor found
//! DIR/plan.fingerprint     the fingerprint of everything that determines the rows
//! DIR/cells/chunk-<i>.parquet  the committed chunks of cells (resume, shards, merge)
//! ```
//!
//! Each file is written whole through the one atomic writer (temp file → fsync → rename → fsync
//! directory), so a file that exists is complete: a chunk part's presence is its commit point.
//! A chunk part has the columns of `basins.parquet`, its `attractor` numbered within the chunk
//! (the key-value metadata `facegear.new_first_cells` lists the first cell of each attractor the
//! chunk found beyond the first phase's). Every field carries `description` and `unit` metadata
//! ([`described_field`]).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::types::UInt32Type;
use arrow_array::{
    Array, ArrayRef, Float64Array, RecordBatch, StringArray, UInt32Array, UInt64Array,
};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::file::metadata::KeyValue;

use super::files::{remove_temp_files, write_atomic, write_parquet, writer_properties};
use super::reader::{key_value, open_builder};
use super::schema::described_field;
use super::side::{part_names, Columns};
use super::{DatasetError, KV_FINGERPRINT};

/// File name of the cell table.
pub const BASINS_FILE: &str = "basins.parquet";
/// File name of the attractor table.
pub const ATTRACTORS_FILE: &str = "attractors.parquet";
/// Sub-directory of the committed chunk parts.
pub const CELLS_DIR: &str = "cells";
/// Temp-file tag of the basins writers.
const TAG: &str = "basins";
/// Chunk part key-value metadata: the chunk's index.
const KV_CHUNK: &str = "facegear.chunk";
/// Chunk part key-value metadata: JSON array, the first cell of each attractor the chunk found
/// beyond the first phase's (its attractor `first_phase + k` is the k-th).
const KV_NEW_FIRST_CELLS: &str = "facegear.new_first_cells";

/// One committed chunk of cells.
#[derive(Debug, Clone, PartialEq)]
pub struct Chunk {
    /// Its index (chunks are fixed by the grid).
    pub index: usize,
    /// Its cells in cell order, `attractor` numbered within the chunk.
    pub rows: Vec<CellRow>,
    /// The first cell of each attractor the chunk found beyond the first phase's.
    pub new_first_cells: Vec<u64>,
}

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

super::attractor_columns::attractor_columns_of!(AttractorRow);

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

/// This table's leading columns of `attractors.parquet`: name, type, nullable, unit, meaning.
/// The shared attractor columns follow ([`super::attractor_columns`]), then [`TRAILING`].
const LEADING: &[(&str, DataType, bool, &str, &str)] = &[
    ("job_id", DataType::UInt64, false, "", "job id: always 0 (one operating point)"),
    ("attractor", DataType::UInt32, false, "", "attractor id, in the order found"),
];

/// This table's trailing columns of `attractors.parquet`.
const TRAILING: &[(&str, DataType, bool, &str, &str)] = &[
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
    let field = |(n, t, null, u, d): &(&str, DataType, bool, &str, &str)| {
        described_field(n, t.clone(), *null, u, d)
    };
    let mut fields: Vec<Field> = LEADING.iter().map(field).collect();
    fields.extend(super::attractor_columns::shared_fields());
    fields.extend(TRAILING.iter().map(field));
    Arc::new(Schema::new(fields))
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
    let batch = cells_batch(x_name, y_name, rows)
        .map_err(|e| DatasetError::arrow("build the basins batch for", dir.join(BASINS_FILE), e))?;
    write_parquet(dir, BASINS_FILE, TAG, &writer_properties(), &batch, kv(metadata))?;
    Ok(dir.join(BASINS_FILE))
}

fn cells_batch(
    x_name: &str,
    y_name: &str,
    rows: &[CellRow],
) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let cols: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from_iter_values(rows.iter().map(|r| r.cell))),
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.ix))),
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.iy))),
        Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.x))),
        Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.y))),
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.attractor))),
        Arc::new(UInt32Array::from(rows.iter().map(|r| r.captured_after).collect::<Vec<_>>())),
    ];
    RecordBatch::try_new(basins_schema(x_name, y_name), cols)
}

/// The file name of chunk `index` in [`CELLS_DIR`].
pub fn chunk_name(index: usize) -> String {
    format!("chunk-{index:06}.parquet")
}

/// Commits `chunk` as `dir/cells/chunk-<index>.parquet` (the one atomic writer).
pub fn write_chunk(
    dir: &Path,
    x_name: &str,
    y_name: &str,
    chunk: &Chunk,
    fingerprint: &str,
) -> Result<(), DatasetError> {
    let sub = dir.join(CELLS_DIR);
    std::fs::create_dir_all(&sub).map_err(|e| DatasetError::io("create directory", &sub, e))?;
    let name = chunk_name(chunk.index);
    let batch = cells_batch(x_name, y_name, &chunk.rows)
        .map_err(|e| DatasetError::arrow("build the chunk batch for", sub.join(&name), e))?;
    let metadata = [
        (KV_FINGERPRINT, fingerprint.to_string()),
        (KV_CHUNK, chunk.index.to_string()),
        (KV_NEW_FIRST_CELLS, serde_json::Value::from(chunk.new_first_cells.clone()).to_string()),
    ];
    write_parquet(&sub, &name, TAG, &writer_properties(), &batch, kv(&metadata))
}

/// Copies every chunk part of `from` into `to` byte for byte (the one atomic writer), refusing
/// a chunk `to` already holds (two shards with one chunk).
pub fn copy_chunks(from: &Path, to: &Path) -> Result<usize, DatasetError> {
    let (src, dst) = (from.join(CELLS_DIR), to.join(CELLS_DIR));
    std::fs::create_dir_all(&dst).map_err(|e| DatasetError::io("create directory", &dst, e))?;
    let names = part_names(from, CELLS_DIR)?;
    for name in &names {
        if dst.join(name).exists() {
            return Err(DatasetError::InvalidMerge {
                what: format!("{} is in two inputs", src.join(name).display()),
            });
        }
        let path = src.join(name);
        let bytes = std::fs::read(&path).map_err(|e| DatasetError::io("read", &path, e))?;
        write_atomic(&dst, name, TAG, |mut file, temp| {
            file.write_all(&bytes).map_err(|e| DatasetError::io("write", temp, e))?;
            Ok(file)
        })?;
    }
    Ok(names.len())
}

/// Removes the temp files an interrupted chunk commit left in `dir/cells/`; returns how many.
pub fn remove_chunk_temps(dir: &Path) -> Result<usize, DatasetError> {
    let mut removed = Vec::new();
    remove_temp_files(&dir.join(CELLS_DIR), TAG, &mut removed)?;
    Ok(removed.len())
}

/// Every committed chunk of `dir/cells/` in index order, each checked against `fingerprint`
/// (the states of the plane name the coordinate columns).
pub fn read_chunks(
    dir: &Path,
    x_name: &str,
    y_name: &str,
    fingerprint: &str,
) -> Result<Vec<Chunk>, DatasetError> {
    let sub = dir.join(CELLS_DIR);
    let mut chunks = Vec::new();
    for name in part_names(dir, CELLS_DIR)? {
        let path = sub.join(&name);
        let corrupt = |what: String| DatasetError::CorruptPart { path: path.clone(), what };
        let builder = open_builder(&path).map_err(|p| p.into_error(&path))?;
        let fp = key_value(&builder, KV_FINGERPRINT).unwrap_or_default();
        if fp != fingerprint {
            return Err(corrupt(format!(
                "made by another basins run (fingerprint {fp:?}, this run's {fingerprint})"
            )));
        }
        let index: usize = key_value(&builder, KV_CHUNK)
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| corrupt(format!("no {KV_CHUNK} metadata")))?;
        let new_first_cells: Vec<u64> = key_value(&builder, KV_NEW_FIRST_CELLS)
            .and_then(|v| serde_json::from_str(&v).ok())
            .ok_or_else(|| corrupt(format!("no {KV_NEW_FIRST_CELLS} metadata")))?;
        if name != chunk_name(index) {
            return Err(corrupt(format!("holds chunk {index}")));
        }
        let reader = builder.build().map_err(|e| DatasetError::parquet("read", &path, e))?;
        let mut rows = Vec::new();
        for batch in reader {
            let batch = batch.map_err(|e| DatasetError::arrow("decode", path.clone(), e))?;
            read_cells(&batch, x_name, y_name, &mut rows).map_err(corrupt)?;
        }
        chunks.push(Chunk { index, rows, new_first_cells });
    }
    Ok(chunks)
}

fn read_cells(
    batch: &RecordBatch,
    x_name: &str,
    y_name: &str,
    rows: &mut Vec<CellRow>,
) -> Result<(), String> {
    let c = Columns(batch);
    let (cell, ix, iy, attractor) =
        (c.u64s("cell")?, c.u32s("ix")?, c.u32s("iy")?, c.u32s("attractor")?);
    let (x, y) = (c.real(x_name)?, c.real(y_name)?);
    let captured = batch
        .column_by_name("captured_after")
        .and_then(|a| a.as_primitive_opt::<UInt32Type>())
        .ok_or("no u32 column `captured_after`")?;
    for i in 0..batch.num_rows() {
        rows.push(CellRow {
            cell: cell[i],
            ix: ix[i],
            iy: iy[i],
            x: x[i].unwrap_or(f64::NAN),
            y: y[i].unwrap_or(f64::NAN),
            attractor: attractor[i],
            captured_after: captured.is_valid(i).then(|| captured.value(i)),
        });
    }
    Ok(())
}

/// Writes `dir/attractors.parquet` with `metadata` as key-value pairs.
pub fn write_attractors(
    dir: &Path,
    rows: &[AttractorRow],
    metadata: &[(&str, String)],
) -> Result<PathBuf, DatasetError> {
    let mut cols: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from_iter_values(rows.iter().map(|r| r.job_id))),
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.attractor))),
    ];
    // A missing number is null, never NaN.
    cols.extend(super::attractor_columns::shared_arrays(rows));
    cols.extend([
        Arc::new(StringArray::from_iter_values(rows.iter().map(|r| r.status.as_str()))) as ArrayRef,
        Arc::new(UInt64Array::from(rows.iter().map(|r| r.first_cell).collect::<Vec<_>>())),
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.section_points))),
    ]);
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

    #[test]
    fn chunks_round_trip_are_checked_against_the_fingerprint_and_copied_once() {
        let dir = scratch("chunks");
        let rows = vec![
            CellRow { cell: 3, ix: 3, iy: 0, x: 0.5, y: -1.0, attractor: 2, captured_after: None },
            CellRow {
                cell: 4,
                ix: 0,
                iy: 1,
                x: 1.5,
                y: 1.0,
                attractor: 0,
                captured_after: Some(9),
            },
        ];
        let chunk = Chunk { index: 1, rows, new_first_cells: vec![3] };
        write_chunk(&dir, "lam", "dlam", &chunk, "abc").unwrap();
        std::fs::write(dir.join(CELLS_DIR).join(".chunk-000002.parquet.basins.tmp"), b"x").unwrap();
        assert_eq!(read_chunks(&dir, "lam", "dlam", "abc").unwrap(), vec![chunk.clone()]);
        let e = read_chunks(&dir, "lam", "dlam", "other").unwrap_err();
        assert!(e.to_string().contains("another basins run"), "{e}");
        assert_eq!(remove_chunk_temps(&dir).unwrap(), 1);
        let to = scratch("chunks-copy");
        assert_eq!(copy_chunks(&dir, &to).unwrap(), 1);
        assert_eq!(read_chunks(&to, "lam", "dlam", "abc").unwrap(), vec![chunk]);
        assert!(copy_chunks(&dir, &to).unwrap_err().to_string().contains("two inputs"));
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir_all(&to);
    }
}
