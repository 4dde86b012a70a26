//! Reading a dataset: listing and verifying parts, and loading the committed rows.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::path::{Path, PathBuf};

use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use super::schema::{
    axis_names_of, check_schema, check_summary_schema, points_from_batch, points_schema_full,
    state_names_of, summary_from_batch, ATTRACTOR_COLUMN,
};
use super::{
    DatasetError, PointsBatch, PointsTable, SummaryRow, FINGERPRINT_FILE, KV_FINGERPRINT,
    KV_POINTS_ROWS, KV_UNIT_IDS, MANIFEST_FILE, POINTS_DIR, SUMMARY_DIR,
};

/// The file name of part `seq` of shard prefix `prefix` (same in `summary/` and `points/`).
pub(crate) fn part_file_name(prefix: &str, seq: u64) -> String {
    format!("part-{prefix}-{seq:06}.parquet")
}

/// Splits a part file name into (prefix, seq); `None` for anything else.
pub(crate) fn parse_part_name(name: &str) -> Option<(&str, u64)> {
    let stem = name.strip_prefix("part-")?.strip_suffix(".parquet")?;
    let (prefix, seq) = stem.rsplit_once('-')?;
    if prefix.is_empty() || seq.len() < 6 || !seq.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some((prefix, seq.parse().ok()?))
}

/// The part file names (sorted) in `dir/<sub>`; an absent sub-directory has none.
pub(crate) fn list_parts(dir: &Path, sub: &str) -> Result<Vec<String>, DatasetError> {
    let path = dir.join(sub);
    let entries = match std::fs::read_dir(&path) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(DatasetError::io("list directory", path, e)),
    };
    let mut names = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| DatasetError::io("list directory", &path, e))?;
        if let Some(name) = entry.file_name().to_str() {
            if parse_part_name(name).is_some() {
                names.push(name.to_owned());
            }
        }
    }
    names.sort();
    Ok(names)
}

/// What a verified summary part holds.
#[derive(Debug)]
pub(crate) struct SummaryPart {
    /// The part file.
    pub path: PathBuf,
    /// Unit ids recorded in its key-value metadata.
    pub unit_ids: Vec<u64>,
    /// Row count of its points part, as recorded at commit.
    pub points_rows: u64,
    /// Fingerprint recorded at commit.
    pub fingerprint: Option<String>,
    /// Its rows.
    pub rows: Vec<SummaryRow>,
}

/// Why a part could not be used.
pub(crate) enum PartProblem {
    /// The file is torn, truncated or otherwise unreadable: remove it and redo its units.
    Damaged(String),
    /// The file is intact but not ours (different schema): refuse.
    Fatal(DatasetError),
}

impl PartProblem {
    /// Turns any problem into an error (for readers, which never delete anything).
    pub(crate) fn into_error(self, path: &Path) -> DatasetError {
        match self {
            PartProblem::Damaged(what) => DatasetError::CorruptPart { path: path.to_owned(), what },
            PartProblem::Fatal(e) => e,
        }
    }
}

pub(crate) fn open_builder(
    path: &Path,
) -> Result<ParquetRecordBatchReaderBuilder<File>, PartProblem> {
    let file =
        File::open(path).map_err(|e| PartProblem::Fatal(DatasetError::io("open part", path, e)))?;
    ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|e| PartProblem::Damaged(format!("unreadable Parquet footer ({e})")))
}

pub(crate) fn key_value(
    builder: &ParquetRecordBatchReaderBuilder<File>,
    key: &str,
) -> Option<String> {
    builder
        .metadata()
        .file_metadata()
        .key_value_metadata()?
        .iter()
        .find(|kv| kv.key == key)
        .and_then(|kv| kv.value.clone())
}

/// Opens, verifies and decodes a summary part.
pub(crate) fn open_summary_part(path: &Path) -> Result<SummaryPart, PartProblem> {
    let builder = open_builder(path)?;
    check_summary_schema(path, builder.schema()).map_err(PartProblem::Fatal)?;
    let unit_ids: Vec<u64> = key_value(&builder, KV_UNIT_IDS)
        .ok_or_else(|| PartProblem::Damaged(format!("no {KV_UNIT_IDS} metadata")))
        .and_then(|v| {
            serde_json::from_str(&v)
                .map_err(|e| PartProblem::Damaged(format!("bad {KV_UNIT_IDS} metadata ({e})")))
        })?;
    let points_rows: u64 = key_value(&builder, KV_POINTS_ROWS)
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| PartProblem::Damaged(format!("no or bad {KV_POINTS_ROWS} metadata")))?;
    let fingerprint = key_value(&builder, KV_FINGERPRINT);
    let expected_rows = builder.metadata().file_metadata().num_rows();
    let reader =
        builder.build().map_err(|e| PartProblem::Damaged(format!("cannot decode ({e})")))?;
    let mut rows = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| PartProblem::Damaged(format!("cannot decode ({e})")))?;
        summary_from_batch(path, &batch, &mut rows)
            .map_err(|e| PartProblem::Damaged(e.to_string()))?;
    }
    if i64::try_from(rows.len()).ok() != Some(expected_rows) {
        return Err(PartProblem::Damaged(format!(
            "decoded {} rows, footer says {expected_rows}",
            rows.len()
        )));
    }
    Ok(SummaryPart { path: path.to_owned(), unit_ids, points_rows, fingerprint, rows })
}

/// Opens and verifies a points part: its state names must be `expected_states` (when given) and
/// its row count `expected_rows`. Decodes every page; appends the rows to `out` when given.
pub(crate) fn open_points_part(
    path: &Path,
    expected_states: Option<&[String]>,
    expected_rows: u64,
    mut out: Option<&mut PointsBatch>,
) -> Result<Vec<String>, PartProblem> {
    let builder = open_builder(path)?;
    let states = state_names_of(builder.schema());
    let axes = axis_names_of(builder.schema());
    let attractor = builder.schema().index_of(ATTRACTOR_COLUMN).is_ok();
    let expected = points_schema_full(expected_states.unwrap_or(&states), &axes, attractor);
    check_schema(path, &expected, builder.schema()).map_err(PartProblem::Fatal)?;
    let footer_rows = builder.metadata().file_metadata().num_rows();
    if u64::try_from(footer_rows).ok() != Some(expected_rows) {
        return Err(PartProblem::Damaged(format!(
            "holds {footer_rows} rows, its summary part recorded {expected_rows}"
        )));
    }
    let reader =
        builder.build().map_err(|e| PartProblem::Damaged(format!("cannot decode ({e})")))?;
    if let Some(out) = out.as_deref_mut() {
        if out.is_empty() && out.states.is_empty() {
            out.states = vec![Vec::new(); states.len()];
        }
    }
    let mut decoded = 0usize;
    for batch in reader {
        let batch = batch.map_err(|e| PartProblem::Damaged(format!("cannot decode ({e})")))?;
        decoded += batch.num_rows();
        if let Some(out) = out.as_deref_mut() {
            points_from_batch(path, &batch, out)
                .map_err(|e| PartProblem::Damaged(e.to_string()))?;
        }
    }
    if u64::try_from(decoded).ok() != Some(expected_rows) {
        return Err(PartProblem::Damaged(format!(
            "decoded {decoded} rows, expected {expected_rows}"
        )));
    }
    Ok(states)
}

/// The fingerprint stored in `dir/plan.fingerprint` (trimmed).
pub fn read_fingerprint(dir: &Path) -> Result<String, DatasetError> {
    let path = dir.join(FINGERPRINT_FILE);
    match std::fs::read_to_string(&path) {
        Ok(s) => Ok(s.trim().to_owned()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(DatasetError::NotADataset { dir: dir.to_owned(), missing: FINGERPRINT_FILE })
        }
        Err(e) => Err(DatasetError::io("read", path, e)),
    }
}

/// The manifest `dir/manifest.json`.
pub fn read_manifest(dir: &Path) -> Result<serde_json::Value, DatasetError> {
    let path = dir.join(MANIFEST_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| DatasetError::io("read", &path, e))?;
    serde_json::from_str(&text).map_err(|source| DatasetError::Json {
        what: "parse manifest",
        path,
        source,
    })
}

/// Every committed summary part of `dir`, verified, in file-name order. Errors on any damaged
/// part (readers never delete; `Dataset::resume` repairs).
pub(crate) fn committed_summary_parts(dir: &Path) -> Result<Vec<SummaryPart>, DatasetError> {
    read_fingerprint(dir)?;
    let mut parts = Vec::new();
    for name in list_parts(dir, SUMMARY_DIR)? {
        let path = dir.join(SUMMARY_DIR).join(&name);
        parts.push(open_summary_part(&path).map_err(|p| p.into_error(&path))?);
    }
    Ok(parts)
}

/// The points part that pairs with a committed summary part; a missing one is corruption.
pub(crate) fn points_part_of(
    dir: &Path,
    part: &SummaryPart,
) -> Result<Option<PathBuf>, DatasetError> {
    let Some(name) = part.path.file_name() else { return Ok(None) };
    let path = dir.join(POINTS_DIR).join(name);
    if !path.exists() {
        return Err(DatasetError::CorruptPart {
            path: part.path.clone(),
            what: format!("its points part {} is missing", path.display()),
        });
    }
    Ok(Some(path))
}

/// Checks that no job id appears in two parts.
fn check_unique_jobs(parts: &[SummaryPart]) -> Result<(), DatasetError> {
    let mut seen: BTreeMap<u64, &Path> = BTreeMap::new();
    for part in parts {
        for row in &part.rows {
            if let Some(first) = seen.insert(row.job_id, &part.path) {
                return Err(DatasetError::DuplicateJob {
                    job_id: row.job_id,
                    first: first.to_owned(),
                    second: part.path.clone(),
                });
            }
        }
    }
    Ok(())
}

/// All committed summary rows of the dataset in `dir`, sorted by job_id.
pub fn read_summary(dir: &Path) -> Result<Vec<SummaryRow>, DatasetError> {
    let parts = committed_summary_parts(dir)?;
    check_unique_jobs(&parts)?;
    let mut rows: Vec<SummaryRow> = parts.into_iter().flat_map(|p| p.rows).collect();
    rows.sort_by_key(|r| r.job_id);
    Ok(rows)
}

/// All committed points of the dataset in `dir` (the points parts whose summary part exists),
/// sorted by (job_id, k). `state_names` is empty when nothing is committed.
pub fn read_points(dir: &Path) -> Result<PointsTable, DatasetError> {
    let parts = committed_summary_parts(dir)?;
    check_unique_jobs(&parts)?;
    let mut table: Option<PointsTable> = None;
    for part in &parts {
        let Some(path) = points_part_of(dir, part)? else { continue };
        match &mut table {
            None => {
                // The first part tells the state names.
                let mut batch = PointsBatch::default();
                let states = open_points_part(&path, None, part.points_rows, Some(&mut batch))
                    .map_err(|p| p.into_error(&path))?;
                table = Some(PointsTable { state_names: states, points: batch });
            }
            Some(t) => {
                open_points_part(
                    &path,
                    Some(&t.state_names),
                    part.points_rows,
                    Some(&mut t.points),
                )
                .map_err(|p| p.into_error(&path))?;
            }
        }
    }
    let mut table = table.unwrap_or_default();
    table.points.sort_by_job_and_k();
    Ok(table)
}

/// The unit ids committed in the dataset in `dir` (from the summary parts' metadata).
#[allow(dead_code)] // read by the dataset tests; the writer keeps its own set
pub fn committed_units(dir: &Path) -> Result<BTreeSet<u64>, DatasetError> {
    let mut units = BTreeSet::new();
    for part in committed_summary_parts(dir)? {
        for unit in part.unit_ids {
            if !units.insert(unit) {
                return Err(DatasetError::CorruptPart {
                    path: part.path.clone(),
                    what: format!("unit {unit} is also recorded by another summary part"),
                });
            }
        }
    }
    Ok(units)
}

/// Rows per `class` and per `status` over the committed summary parts of `dir`, reading one
/// part at a time (memory does not grow with the dataset).
pub fn summary_counts(dir: &Path) -> Result<SummaryCounts, DatasetError> {
    read_fingerprint(dir)?;
    let mut counts = SummaryCounts::default();
    for name in list_parts(dir, SUMMARY_DIR)? {
        let path = dir.join(SUMMARY_DIR).join(&name);
        let part = open_summary_part(&path).map_err(|p| p.into_error(&path))?;
        for row in &part.rows {
            counts.rows += 1;
            *counts.class.entry(row.class.clone()).or_default() += 1;
            *counts.status.entry(row.status.clone()).or_default() += 1;
        }
    }
    Ok(counts)
}

/// What [`summary_counts`] returns.
#[derive(Debug, Default, Clone)]
pub struct SummaryCounts {
    /// Summary rows.
    pub rows: u64,
    /// Rows per `class` value.
    pub class: BTreeMap<String, u64>,
    /// Rows per `status` value.
    pub status: BTreeMap<String, u64>,
}
