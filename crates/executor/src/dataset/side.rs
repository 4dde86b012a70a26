//! Side tables: parts written beside a summary part, under the same name, in a sub-directory
//! of their own (`bifurcations/`, `attractors/`).
//!
//! A side part carries the rows of the units of the summary part of the same name and is
//! written just before that part's points and summary (the commit point): a side part without
//! its summary part is an orphan of an interrupted commit and is removed on resume
//! ([`remove_orphans`]), its temp files with the others', and `merge` copies it with its summary
//! part. One mechanism for every side table; each table's module holds its rows and columns.

use std::fs::File;
use std::path::Path;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt32Type, UInt64Type};
use arrow_array::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use super::files::{write_parquet, writer_properties};
use super::{DatasetError, SUMMARY_DIR};

/// Sub-directory holding the attractor parts.
pub const ATTRACTORS_DIR: &str = "attractors";
/// Sub-directory holding the bifurcation parts.
pub const BIFURCATIONS_DIR: &str = "bifurcations";
/// Sub-directory holding the final states of the jobs.
pub const FINAL_STATES_DIR: &str = "final_states";
/// Every side table's sub-directory: the list resume and merge walk.
pub const SIDE_DIRS: &[&str] = &[BIFURCATIONS_DIR, ATTRACTORS_DIR, FINAL_STATES_DIR];

/// Writes `batch` as `dir/<sub>/<name>` (temp → fsync → rename), creating the sub-directory;
/// nothing for an empty batch.
pub fn write_part(
    dir: &Path,
    sub: &str,
    name: &str,
    prefix: &str,
    batch: &RecordBatch,
) -> Result<(), DatasetError> {
    if batch.num_rows() == 0 {
        return Ok(());
    }
    let path = dir.join(sub);
    std::fs::create_dir_all(&path).map_err(|e| DatasetError::io("create", &path, e))?;
    write_parquet(&path, name, prefix, &writer_properties(), batch, Vec::new())
}

/// The part files of `dir/<sub>/`, sorted by name.
pub fn part_names(dir: &Path, sub: &str) -> Result<Vec<String>, DatasetError> {
    let path = dir.join(sub);
    if !path.is_dir() {
        return Ok(Vec::new());
    }
    let mut names: Vec<String> = std::fs::read_dir(&path)
        .map_err(|e| DatasetError::io("list", &path, e))?
        .filter_map(|e| e.ok()?.file_name().to_str().map(str::to_string))
        .filter(|n| n.ends_with(".parquet") && !n.starts_with('.'))
        .collect();
    names.sort();
    Ok(names)
}

/// Removes the parts of prefix `prefix` in every side table whose summary part does not exist
/// (an interrupted commit, or a damaged pair removed by the resume repair). Returns how many.
pub fn remove_orphans(dir: &Path, prefix: &str) -> Result<usize, DatasetError> {
    let mut removed = 0;
    let own = format!("part-{prefix}-");
    for sub in SIDE_DIRS {
        for name in part_names(dir, sub)? {
            if name.starts_with(&own) && !dir.join(SUMMARY_DIR).join(&name).exists() {
                let path = dir.join(sub).join(&name);
                std::fs::remove_file(&path).map_err(|e| DatasetError::io("remove", &path, e))?;
                removed += 1;
            }
        }
    }
    Ok(removed)
}

/// Every batch of the committed parts of `dir/<sub>/` (those with a summary part), in part
/// name order, handed to `read` with the part's path.
pub fn read_committed(
    dir: &Path,
    sub: &str,
    mut read: impl FnMut(&RecordBatch) -> Result<(), String>,
) -> Result<(), DatasetError> {
    for name in part_names(dir, sub)? {
        if !dir.join(SUMMARY_DIR).join(&name).exists() {
            continue;
        }
        read_part(&dir.join(sub).join(&name), &mut read)?;
    }
    Ok(())
}

/// Every batch of the Parquet file `path`, handed to `read`.
pub fn read_part(
    path: &Path,
    mut read: impl FnMut(&RecordBatch) -> Result<(), String>,
) -> Result<(), DatasetError> {
    let file = File::open(path).map_err(|e| DatasetError::io("open", path, e))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.build())
        .map_err(|e| DatasetError::parquet("read", path, e))?;
    for batch in reader {
        let batch = batch.map_err(|e| DatasetError::arrow("decode", path.to_owned(), e))?;
        read(&batch).map_err(|what| DatasetError::CorruptPart { path: path.to_owned(), what })?;
    }
    Ok(())
}

/// A side part's batch, its columns read by name (a missing or mistyped column is the `Err`
/// text a [`read_committed`] reader returns): the one set of column readers of every side table.
pub struct Columns<'a>(pub &'a RecordBatch);

impl Columns<'_> {
    fn col(&self, name: &str) -> Result<&arrow_array::ArrayRef, String> {
        self.0.column_by_name(name).ok_or(format!("no column `{name}`"))
    }

    /// A utf8 column (nulls as empty strings).
    pub fn text(&self, name: &str) -> Result<Vec<String>, String> {
        let a = self.col(name)?.as_string_opt::<i32>().ok_or(format!("`{name}` is not utf8"))?;
        Ok(a.iter().map(|v| v.unwrap_or_default().to_string()).collect())
    }

    /// A nullable f64 column.
    pub fn real(&self, name: &str) -> Result<Vec<Option<f64>>, String> {
        let c = self.col(name)?;
        let a = c.as_primitive_opt::<Float64Type>().ok_or(format!("`{name}` is not f64"))?;
        Ok(a.iter().collect())
    }

    /// A u32 column (nulls as 0).
    pub fn u32s(&self, name: &str) -> Result<Vec<u32>, String> {
        let c = self.col(name)?;
        let a = c.as_primitive_opt::<UInt32Type>().ok_or(format!("`{name}` is not u32"))?;
        Ok(a.iter().map(|v| v.unwrap_or(0)).collect())
    }

    /// A u64 column (nulls as 0).
    pub fn u64s(&self, name: &str) -> Result<Vec<u64>, String> {
        let c = self.col(name)?;
        let a = c.as_primitive_opt::<UInt64Type>().ok_or(format!("`{name}` is not u64"))?;
        Ok(a.iter().map(|v| v.unwrap_or(0)).collect())
    }
}
