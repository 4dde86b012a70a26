//! Creating, resuming and committing to a dataset directory.

use std::collections::{BTreeSet, HashSet};
use std::io::Write;
use std::path::{Path, PathBuf};

use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use super::files::{remove, sync_dir};
pub(crate) use super::files::{
    remove_temp_files, write_atomic, write_json, write_parquet, writer_properties,
};
use super::id_ranges::IdRanges;
use super::reader::{
    list_parts, open_points_part, open_summary_part, parse_part_name, part_file_name,
    read_fingerprint, PartProblem,
};
use super::schema::{points_to_batch, summary_to_batch};
use super::{
    DatasetError, PointsBatch, SummaryRow, FINGERPRINT_FILE, KV_FINGERPRINT, KV_POINTS_ROWS,
    KV_UNIT_IDS, MANIFEST_FILE, POINTS_DIR, SUMMARY_DIR,
};

/// What `Dataset::create` and `Dataset::resume` need to know about the run.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetSpec {
    /// The plan's fingerprint; a directory is only resumed by the plan that made it.
    pub fingerprint: String,
    /// The state columns of the points table, e.g. `["lam", "dlam"]`.
    pub state_names: Vec<String>,
    /// The manifest written at create/resume (rewritten by `Dataset::finish`).
    pub manifest: serde_json::Value,
    /// Part-name prefix unique to this writer, e.g. `"s0of1"` for shard 0 of 1 (letters, digits,
    /// `_` and `-`), so shards writing to a shared directory never collide.
    pub part_prefix: String,
}

/// What `Dataset::resume` found and repaired.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ResumeReport {
    /// Leftover temp files (of this writer's prefix) that were deleted.
    pub removed_temp: Vec<PathBuf>,
    /// Points parts of this writer's prefix without a summary part (interrupted commits), deleted.
    pub removed_orphans: Vec<PathBuf>,
    /// Damaged parts that were deleted, with the reason; their units are not committed.
    pub removed_damaged: Vec<(PathBuf, String)>,
    /// Number of intact committed part pairs.
    pub committed_parts: usize,
}

/// A dataset directory open for writing.
#[derive(Debug)]
pub struct Dataset {
    dir: PathBuf,
    fingerprint: String,
    state_names: Vec<String>,
    prefix: String,
    next_seq: u64,
    /// Runs of ids, not one entry per id: memory does not grow with the committed jobs.
    committed_units: IdRanges,
    committed_jobs: IdRanges,
    recovery: ResumeReport,
    props: WriterProperties,
}

/// Column names the state columns must not take.
const RESERVED_POINT_COLUMNS: [&str; 5] = ["job_id", "omega", "backlash", "direction", "k"];

fn validate_spec(dir: &Path, spec: &DatasetSpec) -> Result<(), DatasetError> {
    let invalid = |what: String| DatasetError::InvalidSpec { dir: dir.to_owned(), what };
    let p = &spec.part_prefix;
    if p.is_empty() || !p.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-') {
        return Err(invalid(format!(
            "part prefix {p:?} must be non-empty letters, digits, '_' or '-'"
        )));
    }
    let fp = spec.fingerprint.trim();
    if fp.is_empty() || fp.contains('\n') || fp != spec.fingerprint {
        return Err(invalid(format!(
            "fingerprint {:?} must be one non-empty line without surrounding spaces",
            spec.fingerprint
        )));
    }
    let mut seen = HashSet::new();
    for name in &spec.state_names {
        if name.is_empty() || RESERVED_POINT_COLUMNS.contains(&name.as_str()) || !seen.insert(name)
        {
            return Err(invalid(format!(
                "state name {name:?} is empty, repeated or a reserved column name"
            )));
        }
    }
    Ok(())
}

/// Rewrites `dir/manifest.json` atomically (e.g. after a merge).
pub fn write_manifest(dir: &Path, manifest: &serde_json::Value) -> Result<(), DatasetError> {
    write_json(dir, MANIFEST_FILE, &format!("pid{}", std::process::id()), manifest)
}

fn create_dir(path: &Path) -> Result<(), DatasetError> {
    std::fs::create_dir_all(path).map_err(|e| DatasetError::io("create directory", path, e))
}

fn has_entries(path: &Path) -> Result<bool, DatasetError> {
    match std::fs::read_dir(path) {
        Ok(mut entries) => Ok(entries.next().is_some()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(DatasetError::io("list directory", path, e)),
    }
}

impl Dataset {
    /// Makes a new dataset in `dir` (created if needed): `summary/`, `points/`,
    /// `plan.fingerprint` and `manifest.json`. Refuses a directory that already holds a dataset.
    pub fn create(dir: &Path, spec: DatasetSpec) -> Result<Dataset, DatasetError> {
        validate_spec(dir, &spec)?;
        create_dir(dir)?;
        if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
            sync_dir(parent)?;
        }
        if dir.join(FINGERPRINT_FILE).exists() {
            return Err(DatasetError::AlreadyExists {
                dir: dir.to_owned(),
                found: FINGERPRINT_FILE,
            });
        }
        for (sub, found) in [(SUMMARY_DIR, "summary/"), (POINTS_DIR, "points/")] {
            if has_entries(&dir.join(sub))? {
                return Err(DatasetError::AlreadyExists { dir: dir.to_owned(), found });
            }
        }
        create_dir(&dir.join(SUMMARY_DIR))?;
        create_dir(&dir.join(POINTS_DIR))?;
        sync_dir(dir)?;
        write_json(dir, MANIFEST_FILE, &spec.part_prefix, &spec.manifest)?;
        let fingerprint = format!("{}\n", spec.fingerprint);
        write_atomic(dir, FINGERPRINT_FILE, &spec.part_prefix, |mut file, temp| {
            file.write_all(fingerprint.as_bytes())
                .map_err(|e| DatasetError::io("write", temp, e))?;
            Ok(file)
        })?;
        Ok(Dataset {
            dir: dir.to_owned(),
            fingerprint: spec.fingerprint,
            state_names: spec.state_names,
            prefix: spec.part_prefix,
            next_seq: 0,
            committed_units: IdRanges::new(),
            committed_jobs: IdRanges::new(),
            recovery: ResumeReport::default(),
            props: writer_properties(),
        })
    }

    /// Reopens the dataset in `dir` made by the same plan, repairs what an interruption left and
    /// returns it with the set of committed unit ids.
    ///
    /// Refuses a different fingerprint. Deletes this prefix's temp files and orphan points
    /// parts; decodes every committed part (any prefix) and deletes damaged pairs, whose units
    /// are then not committed (see [`Dataset::recovery`]). An intact part with a foreign schema
    /// (other state columns) is an error, never deleted. Rewrites `manifest.json` with
    /// `spec.manifest`.
    pub fn resume(dir: &Path, spec: DatasetSpec) -> Result<(Dataset, BTreeSet<u64>), DatasetError> {
        validate_spec(dir, &spec)?;
        let stored = read_fingerprint(dir)?;
        if stored != spec.fingerprint {
            return Err(DatasetError::FingerprintMismatch {
                dir: dir.to_owned(),
                stored,
                expected: spec.fingerprint,
            });
        }
        let summary_dir = dir.join(SUMMARY_DIR);
        let points_dir = dir.join(POINTS_DIR);
        create_dir(&summary_dir)?;
        create_dir(&points_dir)?;

        let mut report = ResumeReport::default();
        for d in [dir, summary_dir.as_path(), points_dir.as_path()] {
            remove_temp_files(d, &spec.part_prefix, &mut report.removed_temp)?;
        }
        for sub in super::side::SIDE_DIRS {
            let side_dir = dir.join(sub);
            if side_dir.is_dir() {
                remove_temp_files(&side_dir, &spec.part_prefix, &mut report.removed_temp)?;
            }
        }

        let summary_names = list_parts(dir, SUMMARY_DIR)?;
        let points_names: BTreeSet<String> = list_parts(dir, POINTS_DIR)?.into_iter().collect();
        let mut max_seq: Option<u64> = None;
        let mut note_seq = |name: &str| {
            if let Some((prefix, seq)) = parse_part_name(name) {
                if prefix == spec.part_prefix {
                    max_seq = Some(max_seq.map_or(seq, |m| m.max(seq)));
                }
            }
        };
        summary_names.iter().for_each(|n| note_seq(n));
        points_names.iter().for_each(|n| note_seq(n));

        let mut units = BTreeSet::new();
        let mut jobs = IdRanges::new();
        for name in &summary_names {
            let summary_path = summary_dir.join(name);
            let points_path = points_dir.join(name);
            let verdict = open_summary_part(&summary_path).and_then(|part| {
                if !points_names.contains(name) {
                    return Err(PartProblem::Damaged("its points part is missing".into()));
                }
                open_points_part(&points_path, Some(&spec.state_names), part.points_rows, None)
                    .map_err(|p| match p {
                        PartProblem::Damaged(what) => {
                            PartProblem::Damaged(format!("its points part: {what}"))
                        }
                        fatal => fatal,
                    })?;
                Ok(part)
            });
            match verdict {
                Ok(part) => {
                    if let Some(fp) = &part.fingerprint {
                        if *fp != spec.fingerprint {
                            return Err(DatasetError::FingerprintMismatch {
                                dir: summary_path,
                                stored: fp.clone(),
                                expected: spec.fingerprint,
                            });
                        }
                    }
                    for &unit in &part.unit_ids {
                        if !units.insert(unit) {
                            return Err(DatasetError::CorruptPart {
                                path: summary_path,
                                what: format!(
                                    "unit {unit} is also recorded by another summary part"
                                ),
                            });
                        }
                    }
                    for row in &part.rows {
                        if !jobs.insert(row.job_id) {
                            return Err(DatasetError::CorruptPart {
                                path: summary_path,
                                what: format!("job {} is also in another summary part", row.job_id),
                            });
                        }
                    }
                    report.committed_parts += 1;
                }
                Err(PartProblem::Fatal(e)) => return Err(e),
                Err(PartProblem::Damaged(what)) => {
                    // Summary first: once it is gone the pair is uncommitted.
                    remove(&summary_path)?;
                    remove(&points_path)?;
                    report.removed_damaged.push((summary_path, what));
                }
            }
        }
        for name in &points_names {
            let own = parse_part_name(name).is_some_and(|(p, _)| p == spec.part_prefix);
            if own && !summary_dir.join(name).exists() {
                let path = points_dir.join(name);
                if report.removed_damaged.iter().all(|(p, _)| p.file_name() != path.file_name()) {
                    remove(&path)?;
                    report.removed_orphans.push(path);
                }
            }
        }
        super::side::remove_orphans(dir, &spec.part_prefix)?;
        sync_dir(&summary_dir)?;
        sync_dir(&points_dir)?;
        sync_dir(dir)?;
        write_json(dir, MANIFEST_FILE, &spec.part_prefix, &spec.manifest)?;

        let dataset = Dataset {
            dir: dir.to_owned(),
            fingerprint: spec.fingerprint,
            state_names: spec.state_names,
            prefix: spec.part_prefix,
            next_seq: max_seq.map_or(0, |m| m + 1),
            committed_units: units.iter().copied().collect(),
            committed_jobs: jobs,
            recovery: report,
            props: writer_properties(),
        };
        Ok((dataset, units))
    }

    /// Commits `unit_ids` with their summary rows and points as one part pair.
    ///
    /// Checks first (errors are caller bugs): at least one unit, no unit committed before or
    /// listed twice, every row's `unit_id` among `unit_ids`, job ids new and unique, every
    /// point's job among the summary rows, columns of equal length. Then writes
    /// `points/part-<prefix>-<seq>.parquet` and `summary/part-<prefix>-<seq>.parquet` (temp →
    /// fsync → rename → fsync directory each); the summary part is the commit point.
    pub fn commit(
        &mut self,
        unit_ids: &[u64],
        summary: &[SummaryRow],
        points: &PointsBatch,
    ) -> Result<(), DatasetError> {
        let invalid = |what: String| DatasetError::InvalidCommit { dir: self.dir.clone(), what };
        if unit_ids.is_empty() {
            return Err(invalid("no unit ids".into()));
        }
        let mut units = BTreeSet::new();
        for &unit in unit_ids {
            if self.committed_units.contains(unit) {
                return Err(DatasetError::UnitAlreadyCommitted {
                    unit_id: unit,
                    dir: self.dir.clone(),
                });
            }
            if !units.insert(unit) {
                return Err(invalid(format!("unit {unit} is listed twice")));
            }
        }
        let mut jobs = HashSet::with_capacity(summary.len());
        for row in summary {
            if !units.contains(&row.unit_id) {
                return Err(invalid(format!(
                    "job {} belongs to unit {}, which is not among the committed units",
                    row.job_id, row.unit_id
                )));
            }
            if self.committed_jobs.contains(row.job_id) {
                return Err(invalid(format!("job {} is already committed", row.job_id)));
            }
            if !jobs.insert(row.job_id) {
                return Err(invalid(format!(
                    "job {} appears twice in the summary rows",
                    row.job_id
                )));
            }
        }
        if let Some(what) = points.shape_error(self.state_names.len()) {
            return Err(invalid(what));
        }
        if let Some(job) = points.job_id.iter().find(|j| !jobs.contains(j)) {
            return Err(invalid(format!("points of job {job}, which has no summary row")));
        }

        let seq = self.next_seq;
        self.next_seq += 1;
        let name = part_file_name(&self.prefix, seq);
        let points_dir = self.dir.join(POINTS_DIR);
        let summary_dir = self.dir.join(SUMMARY_DIR);

        let points_batch = points_to_batch(&self.state_names, points).map_err(|e| {
            DatasetError::arrow("build points batch for", points_dir.join(&name), e)
        })?;
        let summary_batch = summary_to_batch(summary).map_err(|e| {
            DatasetError::arrow("build summary batch for", summary_dir.join(&name), e)
        })?;
        let metadata = vec![
            KeyValue::new(KV_UNIT_IDS.to_owned(), unit_ids_json(&units)),
            KeyValue::new(KV_POINTS_ROWS.to_owned(), points.len().to_string()),
            KeyValue::new(KV_FINGERPRINT.to_owned(), self.fingerprint.clone()),
        ];

        write_parquet(&points_dir, &name, &self.prefix, &self.props, &points_batch, Vec::new())?;
        write_parquet(&summary_dir, &name, &self.prefix, &self.props, &summary_batch, metadata)?;

        self.committed_units.extend(units);
        self.committed_jobs.extend(jobs);
        Ok(())
    }

    /// [`Dataset::commit`] with the side rows of these units (the bifurcations located in
    /// them, their jobs' attractors): their parts (same name, [`super::side`]) are written
    /// first, so the summary part stays the commit point.
    pub fn commit_with_side(
        &mut self,
        unit_ids: &[u64],
        summary: &[SummaryRow],
        points: &PointsBatch,
        side: &super::SideRows,
    ) -> Result<(), DatasetError> {
        let name = self.next_part_name();
        super::bifurcations::write_part(&self.dir, &name, &self.prefix, &side.bifurcations)?;
        super::attractors::write_part(&self.dir, &name, &self.prefix, &side.attractors)?;
        super::final_states::write_part(&self.dir, &name, &self.prefix, &side.final_states)?;
        self.commit(unit_ids, summary, points)
    }

    /// Rewrites `manifest.json` atomically with the final manifest.
    pub fn finish(&mut self, manifest: serde_json::Value) -> Result<(), DatasetError> {
        write_json(&self.dir, MANIFEST_FILE, &self.prefix, &manifest)
    }

    /// The file name the next [`Dataset::commit`] gives its parts (a bifurcation part written
    /// under this name before the commit belongs to it).
    pub fn next_part_name(&self) -> String {
        part_file_name(&self.prefix, self.next_seq)
    }

    /// What `resume` found and repaired (empty after `create`).
    pub fn recovery(&self) -> &ResumeReport {
        &self.recovery
    }
}

/// The JSON array of unit ids stored in a summary part's metadata.
pub(crate) fn unit_ids_json(units: &BTreeSet<u64>) -> String {
    let list: Vec<u64> = units.iter().copied().collect();
    serde_json::Value::from(list).to_string()
}
