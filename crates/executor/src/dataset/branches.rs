//! The branches table of a continuation dataset (docs/reference/datasets.md): one row per point
//! of a branch of periodic orbits.
//!
//! Layout of a continuation dataset directory `DIR`:
//!
//! ```text
//! DIR/manifest.json              caller-supplied JSON, rewritten atomically
//! DIR/plan.fingerprint           the continuation file's fingerprint (one line)
//! DIR/branches/b<index:04>.parquet  every branch of the family at backlash value number `index`
//! DIR/two_parameter.parquet      the special points joined into curves over b (`curves`)
//! DIR/.lock                      held by a running facegear
//! ```
//!
//! A family's file is written whole (temp file → fsync → rename → fsync directory, the one
//! [`super::files::write_atomic`]), so a file that exists is complete: resuming skips the
//! families whose file decodes and carries the fingerprint (`facegear.fingerprint` key-value
//! metadata), and deletes a damaged one. Every field carries `description` and `unit` metadata.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt32Type};
use arrow_array::{ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt32Array};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::file::metadata::KeyValue;

use super::files::{remove_temp_files, sync_dir, write_atomic, write_parquet, writer_properties};
use super::reader::{key_value, open_builder, read_fingerprint, PartProblem};
use super::schema::described_field;
use super::{DatasetError, FINGERPRINT_FILE, KV_FINGERPRINT};

/// Sub-directory holding the family files.
pub const BRANCHES_DIR: &str = "branches";
/// Parquet key-value metadata key: the family's index in the file's backlash list.
const KV_FAMILY: &str = "facegear.family";
/// Temp-file tag of the family writers (the temp name holds the family's file name).
const TAG: &str = "cont";

/// One point of a branch: one row of `branches/*.parquet`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BranchRow {
    pub branch: u32,
    pub parent: Option<u32>,
    pub point: u32,
    pub omega: f64,
    pub backlash: f64,
    pub period: u32,
    pub stable: bool,
    pub mu_re: f64,
    pub mu_im: f64,
    pub mu_abs: f64,
    pub label: Option<String>,
    pub lam_min: f64,
    pub lam_max: f64,
    pub lam_rms: f64,
    pub lam_pp: f64,
    /// The section state, one value per state name of the table.
    pub state: Vec<f64>,
    pub message: Option<String>,
}

/// The fixed columns before the states: name, type, nullable, unit, meaning.
const FIXED: &[(&str, DataType, bool, &str, &str)] = &[
    ("branch", DataType::UInt32, false, "", "branch id, unique within its family (backlash value)"),
    ("parent", DataType::UInt32, true, "", "the branch this one was switched from at a period doubling (null: a first branch)"),
    ("point", DataType::UInt32, false, "", "index of the point along its branch (arclength order)"),
    ("omega", DataType::Float64, false, "1", "dimensionless mesh frequency omega_h"),
    ("backlash", DataType::Float64, false, "1", "dimensionless half backlash b"),
    ("period", DataType::UInt32, false, "forcing periods", "period n of the orbit (a fixed point of the n-period map)"),
    ("stable", DataType::Boolean, false, "", "every Floquet multiplier strictly inside the unit circle"),
    ("mu_re", DataType::Float64, false, "1", "critical Floquet multiplier of the n-period map, real part: at a special point the one its label is about (nearest +1 at a fold or branch-point, nearest -1 at a period-doubling, the pair member on the unit circle with positive imaginary part at a neimark-sacker point), elsewhere the largest-modulus one"),
    ("mu_im", DataType::Float64, false, "1", "critical Floquet multiplier, imaginary part"),
    ("mu_abs", DataType::Float64, false, "1", "modulus of the critical Floquet multiplier"),
    ("label", DataType::Utf8, true, "", "special point: fold | period-doubling | neimark-sacker | grazing | branch-point | end | unresolved (a test function changed sign but its zero was not located: see message) (null: none)"),
    ("lam_min", DataType::Float64, false, "1", "minimum of lam over the orbit"),
    ("lam_max", DataType::Float64, false, "1", "maximum of lam over the orbit"),
    ("lam_rms", DataType::Float64, false, "1", "root mean square of lam over the orbit"),
    ("lam_pp", DataType::Float64, false, "1", "peak-to-peak of lam over the orbit"),
];
const MESSAGE: (&str, &str) =
    ("message", "why the branch ends here, or the final arclength bracket of a located point");

/// The Arrow schema: the fixed columns, one Float64 per state, then `message`.
pub fn schema(state_names: &[&str]) -> SchemaRef {
    let mut f: Vec<Field> =
        FIXED.iter().map(|(n, t, null, u, d)| described_field(n, t.clone(), *null, u, d)).collect();
    for name in state_names {
        f.push(described_field(
            name,
            DataType::Float64,
            false,
            "1",
            &format!("state {name} at the section tau = 0 (a fixed point of the n-period map)"),
        ));
    }
    f.push(described_field(MESSAGE.0, DataType::Utf8, true, "", MESSAGE.1));
    Arc::new(Schema::new(f))
}

/// The file name of family `index`.
pub fn family_file(index: usize) -> String {
    format!("b{index:04}.parquet")
}

fn family_index(name: &str) -> Option<usize> {
    let digits = name.strip_prefix('b')?.strip_suffix(".parquet")?;
    if digits.len() < 4 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

fn to_batch(
    state_names: &[&str],
    rows: &[BranchRow],
) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let f64s = |g: &dyn Fn(&BranchRow) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from(rows.iter().map(g).collect::<Vec<_>>()))
    };
    let u32s = |g: &dyn Fn(&BranchRow) -> Option<u32>| -> ArrayRef {
        Arc::new(UInt32Array::from(rows.iter().map(g).collect::<Vec<_>>()))
    };
    let strs = |g: &dyn Fn(&BranchRow) -> Option<String>| -> ArrayRef {
        Arc::new(StringArray::from(rows.iter().map(g).collect::<Vec<_>>()))
    };
    let mut cols: Vec<ArrayRef> = vec![
        u32s(&|r| Some(r.branch)),
        u32s(&|r| r.parent),
        u32s(&|r| Some(r.point)),
        f64s(&|r| r.omega),
        f64s(&|r| r.backlash),
        u32s(&|r| Some(r.period)),
        Arc::new(BooleanArray::from(rows.iter().map(|r| r.stable).collect::<Vec<_>>())),
        f64s(&|r| r.mu_re),
        f64s(&|r| r.mu_im),
        f64s(&|r| r.mu_abs),
        strs(&|r| r.label.clone()),
        f64s(&|r| r.lam_min),
        f64s(&|r| r.lam_max),
        f64s(&|r| r.lam_rms),
        f64s(&|r| r.lam_pp),
    ];
    for i in 0..state_names.len() {
        cols.push(f64s(&|r| r.state.get(i).copied().unwrap_or(f64::NAN)));
    }
    cols.push(strs(&|r| r.message.clone()));
    RecordBatch::try_new(schema(state_names), cols)
}

/// Writes family `index` into `dir/branches/` atomically, tagged with the fingerprint.
pub fn write_family(
    dir: &Path,
    index: usize,
    fingerprint: &str,
    state_names: &[&str],
    rows: &[BranchRow],
) -> Result<PathBuf, DatasetError> {
    let bdir = dir.join(BRANCHES_DIR);
    std::fs::create_dir_all(&bdir).map_err(|e| DatasetError::io("create directory", &bdir, e))?;
    let name = family_file(index);
    if let Some(r) = rows.iter().find(|r| r.state.len() != state_names.len()) {
        return Err(DatasetError::InvalidCommit {
            dir: dir.to_owned(),
            what: format!(
                "branch {} point {} has {} state values, the table stores {}",
                r.branch,
                r.point,
                r.state.len(),
                state_names.len()
            ),
        });
    }
    let batch = to_batch(state_names, rows)
        .map_err(|e| DatasetError::arrow("build branches batch for", bdir.join(&name), e))?;
    let metadata = vec![
        KeyValue::new(KV_FINGERPRINT.to_owned(), fingerprint.to_owned()),
        KeyValue::new(KV_FAMILY.to_owned(), index.to_string()),
    ];
    write_parquet(&bdir, &name, TAG, &writer_properties(), &batch, metadata)?;
    Ok(bdir.join(name))
}

/// A decoded family file.
#[derive(Debug, Clone, PartialEq)]
pub struct FamilyFile {
    /// The family's index.
    pub index: usize,
    /// The fingerprint it was written with.
    pub fingerprint: String,
    /// The names of its state columns.
    pub state_names: Vec<String>,
    /// Its rows, in file order.
    pub rows: Vec<BranchRow>,
}

fn open_family_inner(path: &Path) -> Result<FamilyFile, PartProblem> {
    let damaged = |what: String| PartProblem::Damaged(what);
    let builder = open_builder(path)?;
    let fingerprint = key_value(&builder, KV_FINGERPRINT)
        .ok_or_else(|| damaged(format!("no {KV_FINGERPRINT} metadata")))?;
    let index: usize = key_value(&builder, KV_FAMILY)
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| damaged(format!("no or bad {KV_FAMILY} metadata")))?;
    let fields = builder.schema().fields().clone();
    let n_fixed = FIXED.len();
    let schema_err = |what: String| {
        PartProblem::Fatal(DatasetError::SchemaMismatch { path: path.to_owned(), what })
    };
    if fields.len() < n_fixed + 1 {
        return Err(schema_err(format!(
            "{} columns, expected at least {}",
            fields.len(),
            n_fixed + 1
        )));
    }
    for ((name, ty, _, _, _), f) in FIXED.iter().zip(fields.iter()) {
        if f.name() != name || f.data_type() != ty {
            return Err(schema_err(format!(
                "column {} is {} {:?}, expected {name} {ty:?}",
                fields.iter().position(|g| g == f).unwrap_or(0),
                f.name(),
                f.data_type()
            )));
        }
    }
    let last = &fields[fields.len() - 1];
    if last.name() != MESSAGE.0 || last.data_type() != &DataType::Utf8 {
        return Err(schema_err(format!("the last column is {}, expected message", last.name())));
    }
    let state_names: Vec<String> =
        fields[n_fixed..fields.len() - 1].iter().map(|f| f.name().clone()).collect();
    let expected_rows = builder.metadata().file_metadata().num_rows();
    let reader = builder.build().map_err(|e| damaged(format!("cannot decode ({e})")))?;
    let mut rows = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| damaged(format!("cannot decode ({e})")))?;
        let c = |i: usize| batch.column(i);
        let u32s = |i: usize| c(i).as_primitive_opt::<UInt32Type>().cloned();
        let f64s = |i: usize| c(i).as_primitive_opt::<Float64Type>().cloned();
        let bad = || damaged("a column of the wrong type".into());
        let (branch, parent, point, period) = (
            u32s(0).ok_or_else(bad)?,
            u32s(1).ok_or_else(bad)?,
            u32s(2).ok_or_else(bad)?,
            u32s(5).ok_or_else(bad)?,
        );
        let fl: Vec<_> = [3, 4, 7, 8, 9, 11, 12, 13, 14]
            .iter()
            .map(|&i| f64s(i).ok_or_else(bad))
            .collect::<Result<_, _>>()?;
        let stable = c(6).as_boolean_opt().ok_or_else(bad)?.clone();
        let label = c(10).as_string_opt::<i32>().ok_or_else(bad)?.clone();
        let message = c(fields.len() - 1).as_string_opt::<i32>().ok_or_else(bad)?.clone();
        let states: Vec<_> = (n_fixed..fields.len() - 1)
            .map(|i| f64s(i).ok_or_else(bad))
            .collect::<Result<_, _>>()?;
        use arrow_array::Array;
        for i in 0..batch.num_rows() {
            rows.push(BranchRow {
                branch: branch.value(i),
                parent: parent.is_valid(i).then(|| parent.value(i)),
                point: point.value(i),
                omega: fl[0].value(i),
                backlash: fl[1].value(i),
                period: period.value(i),
                stable: stable.value(i),
                mu_re: fl[2].value(i),
                mu_im: fl[3].value(i),
                mu_abs: fl[4].value(i),
                label: label.is_valid(i).then(|| label.value(i).to_string()),
                lam_min: fl[5].value(i),
                lam_max: fl[6].value(i),
                lam_rms: fl[7].value(i),
                lam_pp: fl[8].value(i),
                state: states.iter().map(|s| s.value(i)).collect(),
                message: message.is_valid(i).then(|| message.value(i).to_string()),
            });
        }
    }
    if i64::try_from(rows.len()).ok() != Some(expected_rows) {
        return Err(damaged(format!("decoded {} rows, footer says {expected_rows}", rows.len())));
    }
    Ok(FamilyFile { index, fingerprint, state_names, rows })
}

/// Opens and decodes one family file.
pub fn open_family(path: &Path) -> Result<FamilyFile, DatasetError> {
    open_family_inner(path).map_err(|p| p.into_error(path))
}

/// The family files of `dir/branches/`, by index.
pub fn family_files(dir: &Path) -> Result<BTreeMap<usize, PathBuf>, DatasetError> {
    let bdir = dir.join(BRANCHES_DIR);
    let entries = match std::fs::read_dir(&bdir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(BTreeMap::new()),
        Err(e) => return Err(DatasetError::io("list directory", bdir, e)),
    };
    let mut out = BTreeMap::new();
    for entry in entries {
        let entry = entry.map_err(|e| DatasetError::io("list directory", &bdir, e))?;
        if let Some(i) = entry.file_name().to_str().and_then(family_index) {
            out.insert(i, entry.path());
        }
    }
    Ok(out)
}

/// What [`resume_families`] found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FamilyRecovery {
    /// The families whose file is whole and of this fingerprint: not run again.
    pub done: BTreeSet<usize>,
    /// Leftover temp files deleted.
    pub removed_temp: Vec<PathBuf>,
    /// Damaged family files deleted (their families run again), with the reason.
    pub removed_damaged: Vec<(PathBuf, String)>,
}

/// Prepares `dir` (a continuation dataset of `fingerprint`) for a resumed run: deletes temp
/// files and damaged family files; returns the families that are done. A whole file of another
/// fingerprint, or another schema, is an error (never deleted).
pub fn resume_families(dir: &Path, fingerprint: &str) -> Result<FamilyRecovery, DatasetError> {
    let stored = read_fingerprint(dir)?;
    if stored != fingerprint {
        return Err(DatasetError::FingerprintMismatch {
            dir: dir.to_owned(),
            stored,
            expected: fingerprint.to_owned(),
        });
    }
    let bdir = dir.join(BRANCHES_DIR);
    let mut rec = FamilyRecovery::default();
    remove_temp_files(&bdir, TAG, &mut rec.removed_temp)?;
    for (index, path) in family_files(dir)? {
        match open_family_inner(&path) {
            Ok(f) if f.fingerprint != fingerprint => {
                return Err(DatasetError::FingerprintMismatch {
                    dir: path,
                    stored: f.fingerprint,
                    expected: fingerprint.to_owned(),
                })
            }
            Ok(f) if f.index != index => {
                return Err(DatasetError::CorruptPart {
                    path,
                    what: format!("it records family {}, its name says {index}", f.index),
                })
            }
            Ok(_) => {
                rec.done.insert(index);
            }
            Err(PartProblem::Damaged(what)) => {
                std::fs::remove_file(&path).map_err(|e| DatasetError::io("delete", &path, e))?;
                rec.removed_damaged.push((path, what));
            }
            Err(PartProblem::Fatal(e)) => return Err(e),
        }
    }
    if bdir.exists() {
        sync_dir(&bdir)?;
    }
    Ok(rec)
}

/// Writes `dir/plan.fingerprint` atomically (creating `dir`).
pub fn write_fingerprint(dir: &Path, fingerprint: &str) -> Result<(), DatasetError> {
    std::fs::create_dir_all(dir).map_err(|e| DatasetError::io("create directory", dir, e))?;
    let text = format!("{fingerprint}\n");
    write_atomic(dir, FINGERPRINT_FILE, TAG, |mut file, temp| {
        file.write_all(text.as_bytes()).map_err(|e| DatasetError::io("write", temp, e))?;
        Ok(file)
    })?;
    Ok(())
}

/// Merges continuation datasets of one fingerprint (the shards of one file) into `out`: every
/// family file is verified, then copied byte for byte. Returns the rows merged. The caller
/// writes the manifest.
pub fn merge_families(inputs: &[PathBuf], out: &Path) -> Result<usize, DatasetError> {
    let first = inputs
        .first()
        .ok_or_else(|| DatasetError::InvalidMerge { what: "no input directories".into() })?;
    let fingerprint = read_fingerprint(first)?;
    let mut owner: BTreeMap<usize, (PathBuf, PathBuf)> = BTreeMap::new();
    let mut rows = 0;
    for dir in inputs {
        let fp = read_fingerprint(dir)?;
        if fp != fingerprint {
            return Err(DatasetError::MergeFingerprintMismatch {
                first: first.clone(),
                first_fingerprint: fingerprint,
                odd: dir.clone(),
                odd_fingerprint: fp,
            });
        }
        for (index, path) in family_files(dir)? {
            let f = open_family(&path)?;
            if f.fingerprint != fingerprint {
                return Err(DatasetError::MergeFingerprintMismatch {
                    first: first.clone(),
                    first_fingerprint: fingerprint,
                    odd: path,
                    odd_fingerprint: f.fingerprint,
                });
            }
            rows += f.rows.len();
            if let Some((other, _)) = owner.insert(index, (dir.clone(), path)) {
                return Err(DatasetError::InvalidMerge {
                    what: format!(
                        "family {index} is in both {} and {}",
                        other.display(),
                        dir.display()
                    ),
                });
            }
        }
    }
    write_fingerprint(out, &fingerprint)?;
    let bdir = out.join(BRANCHES_DIR);
    std::fs::create_dir_all(&bdir).map_err(|e| DatasetError::io("create directory", &bdir, e))?;
    for (index, (_, path)) in owner {
        let mut from = File::open(&path).map_err(|e| DatasetError::io("open", &path, e))?;
        write_atomic(&bdir, &family_file(index), TAG, |mut file, temp| {
            std::io::copy(&mut from, &mut file)
                .map_err(|e| DatasetError::io("copy family file to", temp, e))?;
            Ok(file)
        })?;
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(n: u32) -> Vec<BranchRow> {
        (0..n)
            .map(|i| BranchRow {
                branch: i / 3,
                parent: (i >= 3).then_some(0),
                point: i % 3,
                omega: 1.0 + f64::from(i) * 0.01,
                backlash: 2.5,
                period: if i >= 3 { 2 } else { 1 },
                stable: i % 2 == 0,
                mu_re: -0.5,
                mu_im: 0.25,
                mu_abs: 0.5f64.hypot(0.25),
                label: (i == 2).then(|| "fold".into()),
                lam_min: -1.0,
                lam_max: 2.0,
                lam_rms: 1.1,
                lam_pp: 3.0,
                state: vec![f64::from(i), -f64::from(i)],
                message: (i == 2).then(|| "located".into()),
            })
            .collect()
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("fg-branches-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_family_round_trips_with_its_metadata() {
        let dir = scratch("roundtrip");
        write_fingerprint(&dir, "abc").unwrap();
        let path = write_family(&dir, 7, "abc", &["lam", "dlam"], &rows(5)).unwrap();
        assert!(path.ends_with("branches/b0007.parquet"));
        let f = open_family(&path).unwrap();
        assert_eq!((f.index, f.fingerprint.as_str()), (7, "abc"));
        assert_eq!(f.state_names, vec!["lam", "dlam"]);
        assert_eq!(f.rows, rows(5));
        let s = schema(&["lam"]);
        for fld in s.fields() {
            assert!(!fld.metadata()["description"].is_empty(), "{}", fld.name());
            assert!(fld.metadata().contains_key("unit"), "{}", fld.name());
        }
        let rec = resume_families(&dir, "abc").unwrap();
        assert_eq!(rec.done, BTreeSet::from([7]));
        assert!(matches!(
            resume_families(&dir, "other"),
            Err(DatasetError::FingerprintMismatch { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_damaged_family_is_deleted_on_resume_and_families_merge() {
        let dir = scratch("damaged");
        write_fingerprint(&dir, "fp").unwrap();
        let good = write_family(
            &dir,
            0,
            "fp",
            &["lam"],
            &rows(3)
                .into_iter()
                .map(|mut r| {
                    r.state.truncate(1);
                    r
                })
                .collect::<Vec<_>>(),
        )
        .unwrap();
        let torn = dir.join(BRANCHES_DIR).join(family_file(1));
        let bytes = std::fs::read(&good).unwrap();
        std::fs::write(&torn, &bytes[..bytes.len() / 2]).unwrap();
        std::fs::write(dir.join(BRANCHES_DIR).join(".b0002.parquet.cont.tmp"), b"x").unwrap();
        let rec = resume_families(&dir, "fp").unwrap();
        assert_eq!(rec.done, BTreeSet::from([0]));
        assert_eq!((rec.removed_damaged.len(), rec.removed_temp.len()), (1, 1));
        assert!(!torn.exists());
        let other = scratch("damaged-other");
        write_fingerprint(&other, "fp").unwrap();
        let mut r = rows(1);
        r[0].state.truncate(1);
        write_family(&other, 1, "fp", &["lam"], &r).unwrap();
        let out = scratch("damaged-merged");
        assert_eq!(merge_families(&[dir.clone(), other.clone()], &out).unwrap(), 4);
        let merged: usize =
            family_files(&out).unwrap().values().map(|p| open_family(p).unwrap().rows.len()).sum();
        assert_eq!(merged, 4);
        assert!(merge_families(&[dir.clone(), dir.clone()], &scratch("twice")).is_err());
        for d in [dir, other, out] {
            let _ = std::fs::remove_dir_all(&d);
        }
    }
}
