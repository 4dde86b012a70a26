//! Merging datasets of one plan (e.g. the shards of an array job) into one.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::path::{Path, PathBuf};

use serde_json::json;

use super::files::write_atomic;
use super::reader::{
    committed_summary_parts, open_points_part, parse_part_name, points_part_of, read_fingerprint,
    read_manifest, SummaryPart,
};
use super::writer::{write_manifest, Dataset, DatasetSpec};
use super::{DatasetError, POINTS_DIR, SUMMARY_DIR};

/// Part-name prefix (and temp-file tag) of the merge writer.
const MERGE_TAG: &str = "merge";

/// What one merge input contributed.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeInputStats {
    /// The input directory.
    pub dir: PathBuf,
    /// Committed part pairs copied.
    pub parts: usize,
    /// Committed units.
    pub units: usize,
    /// Summary rows (jobs).
    pub summary_rows: usize,
    /// Points rows.
    pub points_rows: u64,
}

/// The outcome of [`merge`].
#[derive(Debug, Clone, PartialEq)]
pub struct MergeReport {
    /// The common plan fingerprint.
    pub fingerprint: String,
    /// The common state columns (empty if no input has a committed part).
    pub state_names: Vec<String>,
    /// Per input, in the order given.
    pub inputs: Vec<MergeInputStats>,
    /// Every unit id in the output.
    pub units: BTreeSet<u64>,
    /// Total summary rows in the output.
    pub summary_rows: usize,
    /// Total points rows in the output.
    pub points_rows: u64,
}

struct Input {
    dir: PathBuf,
    parts: Vec<SummaryPart>,
    states: Option<Vec<String>>,
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// Merges the datasets `inputs` into a new dataset `out` whose rows are their union.
///
/// All inputs must carry the same fingerprint ([`DatasetError::MergeFingerprintMismatch`] names
/// the odd one), the same state columns, and disjoint job and unit ids. Every committed part is
/// verified before anything is written; the parts are then copied byte for byte (points first,
/// then summary, atomically), renamed only where two inputs use the same part name. `out` gets
/// a manifest listing each input, its stats and its own manifest.
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<MergeReport, DatasetError> {
    let invalid = |what: String| DatasetError::InvalidMerge { what };
    if inputs.is_empty() {
        return Err(invalid("no input directories".into()));
    }
    for (i, a) in inputs.iter().enumerate() {
        if same_dir(a, out) {
            return Err(invalid(format!("output {} is also an input", out.display())));
        }
        if inputs[..i].iter().any(|b| same_dir(a, b)) {
            return Err(invalid(format!("input {} is given twice", a.display())));
        }
    }

    // Check everything before writing anything.
    let fingerprint = read_fingerprint(&inputs[0])?;
    let mut loaded = Vec::with_capacity(inputs.len());
    for dir in inputs {
        let fp = read_fingerprint(dir)?;
        if fp != fingerprint {
            return Err(DatasetError::MergeFingerprintMismatch {
                first: inputs[0].clone(),
                first_fingerprint: fingerprint,
                odd: dir.clone(),
                odd_fingerprint: fp,
            });
        }
        let parts = committed_summary_parts(dir)?;
        let mut states: Option<Vec<String>> = None;
        for part in &parts {
            let Some(path) = points_part_of(dir, part)? else { continue };
            let found = open_points_part(&path, states.as_deref(), part.points_rows, None)
                .map_err(|p| p.into_error(&path))?;
            states.get_or_insert(found);
        }
        loaded.push(Input { dir: dir.clone(), parts, states });
    }
    let mut reference: Option<(&Path, &Vec<String>)> = None;
    for input in &loaded {
        let Some(states) = &input.states else { continue };
        match reference {
            None => reference = Some((&input.dir, states)),
            Some((first, first_states)) if first_states != states => {
                return Err(DatasetError::MergeStatesMismatch {
                    first: first.to_owned(),
                    first_states: first_states.clone(),
                    odd: input.dir.clone(),
                    odd_states: states.clone(),
                })
            }
            Some(_) => {}
        }
    }
    let state_names = reference.map(|(_, s)| s.clone()).unwrap_or_default();
    let mut job_owner: BTreeMap<u64, &Path> = BTreeMap::new();
    let mut unit_owner: BTreeMap<u64, &Path> = BTreeMap::new();
    for input in &loaded {
        for part in &input.parts {
            for row in &part.rows {
                if let Some(first) = job_owner.insert(row.job_id, &input.dir) {
                    return Err(DatasetError::DuplicateJob {
                        job_id: row.job_id,
                        first: first.to_owned(),
                        second: input.dir.clone(),
                    });
                }
            }
            for &unit in &part.unit_ids {
                if let Some(first) = unit_owner.insert(unit, &input.dir) {
                    return Err(DatasetError::DuplicateUnit {
                        unit_id: unit,
                        first: first.to_owned(),
                        second: input.dir.clone(),
                    });
                }
            }
        }
    }

    // Write.
    Dataset::create(
        out,
        DatasetSpec {
            fingerprint: fingerprint.clone(),
            state_names: state_names.clone(),
            manifest: json!({ "merge": "in progress" }),
            part_prefix: MERGE_TAG.into(),
        },
    )?;
    let out_summary = out.join(SUMMARY_DIR);
    let out_points = out.join(POINTS_DIR);
    let mut used: BTreeSet<String> = BTreeSet::new();
    let mut stats = Vec::with_capacity(loaded.len());
    let mut manifest_inputs = Vec::with_capacity(loaded.len());
    for (i, input) in loaded.iter().enumerate() {
        let mut st = MergeInputStats {
            dir: input.dir.clone(),
            parts: 0,
            units: 0,
            summary_rows: 0,
            points_rows: 0,
        };
        for part in &input.parts {
            let Some(name) = part.path.file_name().and_then(|n| n.to_str()) else { continue };
            let mut target = name.to_owned();
            if used.contains(&target) {
                let (prefix, seq) = parse_part_name(name).unwrap_or(("x", 0));
                target = format!("part-in{i}_{prefix}-{seq:06}.parquet");
            }
            for side in super::side::SIDE_DIRS {
                let part = input.dir.join(side).join(name);
                if part.exists() {
                    let sub = out.join(side);
                    std::fs::create_dir_all(&sub)
                        .map_err(|e| DatasetError::io("create", &sub, e))?;
                    copy_atomic(&part, &sub, &target)?;
                }
            }
            copy_atomic(&input.dir.join(POINTS_DIR).join(name), &out_points, &target)?;
            copy_atomic(&part.path, &out_summary, &target)?;
            used.insert(target);
            st.parts += 1;
            st.units += part.unit_ids.len();
            st.summary_rows += part.rows.len();
            st.points_rows += part.points_rows;
        }
        manifest_inputs.push(json!({
            "dir": input.dir.display().to_string(),
            "parts": st.parts,
            "units": st.units,
            "summary_rows": st.summary_rows,
            "points_rows": st.points_rows,
            "manifest": read_manifest(&input.dir).unwrap_or(serde_json::Value::Null),
        }));
        stats.push(st);
    }
    let report = MergeReport {
        fingerprint,
        state_names,
        units: unit_owner.keys().copied().collect(),
        summary_rows: stats.iter().map(|s| s.summary_rows).sum(),
        points_rows: stats.iter().map(|s| s.points_rows).sum(),
        inputs: stats,
    };
    write_manifest(
        out,
        &json!({
            "merged": true,
            "fingerprint": report.fingerprint,
            "state_names": report.state_names,
            "units": report.units.len(),
            "summary_rows": report.summary_rows,
            "points_rows": report.points_rows,
            "inputs": manifest_inputs,
        }),
    )?;
    Ok(report)
}

/// Copies `source` to `dir/name` atomically.
fn copy_atomic(source: &Path, dir: &Path, name: &str) -> Result<(), DatasetError> {
    let mut from = File::open(source).map_err(|e| DatasetError::io("open part", source, e))?;
    write_atomic(dir, name, MERGE_TAG, |mut file, temp| {
        std::io::copy(&mut from, &mut file)
            .map_err(|e| DatasetError::io("copy part to", temp, e))?;
        Ok(file)
    })?;
    Ok(())
}
