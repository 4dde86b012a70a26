//! Files written whole and safely, the one way every table and manifest reaches the disk: a
//! temporary name, fsync, rename, fsync of the directory; Parquet with the dataset's writer
//! properties (zstd, key-value metadata); leftover temporary files removed.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use super::DatasetError;

pub(crate) fn writer_properties() -> WriterProperties {
    let level = ZstdLevel::try_new(3).unwrap_or_default();
    WriterProperties::builder().set_compression(Compression::ZSTD(level)).build()
}

/// Fsyncs a directory so that renames and deletions in it are durable.
pub(crate) fn sync_dir(dir: &Path) -> Result<(), DatasetError> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| DatasetError::io("fsync directory", dir, e))
}

/// The temp file name used while writing `name` by the writer tagged `tag`.
pub(crate) fn temp_name(name: &str, tag: &str) -> String {
    format!(".{name}.{tag}.tmp")
}

/// Writes `dir/name` atomically: temp file → `fill` → fsync → rename → fsync `dir`.
pub(crate) fn write_atomic(
    dir: &Path,
    name: &str,
    tag: &str,
    fill: impl FnOnce(File, &Path) -> Result<File, DatasetError>,
) -> Result<PathBuf, DatasetError> {
    let temp = dir.join(temp_name(name, tag));
    let target = dir.join(name);
    let file = File::create(&temp).map_err(|e| DatasetError::io("create", &temp, e))?;
    let result = fill(file, &temp).and_then(|file| {
        file.sync_all().map_err(|e| DatasetError::io("fsync", &temp, e))?;
        drop(file);
        std::fs::rename(&temp, &target)
            .map_err(|e| DatasetError::io("rename temp file to", &target, e))
    });
    if let Err(e) = result {
        let _ = std::fs::remove_file(&temp);
        return Err(e);
    }
    sync_dir(dir)?;
    Ok(target)
}

pub(crate) fn write_json(
    dir: &Path,
    name: &str,
    tag: &str,
    value: &serde_json::Value,
) -> Result<(), DatasetError> {
    let path = dir.join(name);
    // Streamed through a buffer rather than formatted into one string first: a manifest holds
    // the grid axes, so its text grows with the grid.
    write_atomic(dir, name, tag, |file, temp| {
        let mut out = std::io::BufWriter::new(file);
        serde_json::to_writer_pretty(&mut out, value).map_err(|source| {
            if source.is_io() {
                DatasetError::io("write", temp, std::io::Error::from(source))
            } else {
                DatasetError::Json { what: "encode", path: path.clone(), source }
            }
        })?;
        out.write_all(b"\n").map_err(|e| DatasetError::io("write", temp, e))?;
        out.into_inner().map_err(|e| DatasetError::io("write", temp, e.into_error()))
    })?;
    Ok(())
}

/// Deletes this writer's leftover temp files in `dir`.
pub(crate) fn remove_temp_files(
    dir: &Path,
    tag: &str,
    removed: &mut Vec<PathBuf>,
) -> Result<(), DatasetError> {
    let suffix = format!(".{tag}.tmp");
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(DatasetError::io("list directory", dir, e)),
    };
    for entry in entries {
        let entry = entry.map_err(|e| DatasetError::io("list directory", dir, e))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        if name.starts_with('.') && name.ends_with(&suffix) {
            let path = entry.path();
            remove(&path)?;
            removed.push(path);
        }
    }
    Ok(())
}

pub(crate) fn write_parquet(
    dir: &Path,
    name: &str,
    tag: &str,
    props: &WriterProperties,
    batch: &arrow_array::RecordBatch,
    metadata: Vec<KeyValue>,
) -> Result<(), DatasetError> {
    write_atomic(dir, name, tag, |file, temp| {
        let mut writer = ArrowWriter::try_new(file, batch.schema(), Some(props.clone()))
            .map_err(|e| DatasetError::parquet("start writing", temp, e))?;
        writer.write(batch).map_err(|e| DatasetError::parquet("write", temp, e))?;
        for kv in metadata {
            writer.append_key_value_metadata(kv);
        }
        writer.into_inner().map_err(|e| DatasetError::parquet("finish writing", temp, e))
    })?;
    Ok(())
}

pub(crate) fn remove(path: &Path) -> Result<(), DatasetError> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(DatasetError::io("delete", path, e)),
    }
}
