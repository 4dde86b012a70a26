//! The stability dataset of `facegear stability` (docs/interface.md "stability charts"): one
//! file per line of the chart (one value of the parameter axis, every ω_h) in each of two
//! tables.
//!
//! ```text
//! DIR/manifest.json                       caller-supplied JSON, rewritten atomically
//! DIR/plan.fingerprint                    the stability file's fingerprint (one line)
//! DIR/stability/line-<index:05>.parquet   one row per cell of line `index` (the commit point)
//! DIR/boundaries/line-<index:05>.parquet  the boundaries located on that line (written first)
//! DIR/stability.png, DIR/stability.svg    the chart, once the dataset is complete
//! DIR/.lock                               held by a running facegear
//! ```
//!
//! Each file is written whole through [`super::files::write_parquet`] (temp file → fsync →
//! rename → fsync directory) with the fingerprint and line index in its key-value metadata.
//! The boundaries file goes first, the cells file last: a line is done exactly when its cells
//! file decodes with the fingerprint. Resuming deletes temp files, damaged files and the
//! boundaries of lines without cells (those lines run again).

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::types::Float64Type;
use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray};
use parquet::file::metadata::KeyValue;

use super::files::{
    remove, remove_temp_files, sync_dir, write_atomic, write_parquet, writer_properties,
};
use super::reader::{key_value, open_builder, read_fingerprint, PartProblem};
use super::schema::{boundaries_schema, stability_schema};
use super::{DatasetError, KV_FINGERPRINT};

/// Sub-directory of the cells.
pub const STABILITY_DIR: &str = "stability";
/// Sub-directory of the located boundaries.
pub const BOUNDARIES_DIR: &str = "boundaries";
/// Parquet key-value metadata key: the line's index on the parameter axis.
const KV_LINE: &str = "facegear.line";
/// Temp-file tag of the line writers.
const TAG: &str = "stab";

/// One cell: one row of `stability/*.parquet`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CellRow {
    pub omega: f64,
    /// The parameter's value (the line's).
    pub value: f64,
    pub rho: Option<f64>,
    pub critical: Option<String>,
    pub mu_re: Option<f64>,
    pub mu_im: Option<f64>,
    pub message: Option<String>,
}

/// One located boundary: one row of `boundaries/*.parquet`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoundaryRow {
    pub param: String,
    pub value: f64,
    pub omega: f64,
    pub kind: String,
    pub mu_re: Option<f64>,
    pub mu_im: Option<f64>,
    pub lo: f64,
    pub hi: f64,
}

/// The file name of line `index` (in both tables).
pub fn line_file(index: usize) -> String {
    format!("line-{index:05}.parquet")
}

fn line_index(name: &str) -> Option<usize> {
    let digits = name.strip_prefix("line-")?.strip_suffix(".parquet")?;
    if digits.len() < 5 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

type Columns = Vec<ArrayRef>;

fn f64s(v: impl Iterator<Item = f64>) -> ArrayRef {
    Arc::new(Float64Array::from(v.collect::<Vec<_>>()))
}

fn opt_f64s(v: impl Iterator<Item = Option<f64>>) -> ArrayRef {
    Arc::new(Float64Array::from(v.collect::<Vec<_>>()))
}

fn strs(v: impl Iterator<Item = Option<String>>) -> ArrayRef {
    Arc::new(StringArray::from(v.collect::<Vec<_>>()))
}

fn cell_columns(rows: &[CellRow]) -> Columns {
    vec![
        f64s(rows.iter().map(|r| r.omega)),
        f64s(rows.iter().map(|r| r.value)),
        opt_f64s(rows.iter().map(|r| r.rho)),
        strs(rows.iter().map(|r| r.critical.clone())),
        opt_f64s(rows.iter().map(|r| r.mu_re)),
        opt_f64s(rows.iter().map(|r| r.mu_im)),
        strs(rows.iter().map(|r| r.message.clone())),
    ]
}

fn boundary_columns(rows: &[BoundaryRow]) -> Columns {
    vec![
        strs(rows.iter().map(|r| Some(r.param.clone()))),
        f64s(rows.iter().map(|r| r.value)),
        f64s(rows.iter().map(|r| r.omega)),
        strs(rows.iter().map(|r| Some(r.kind.clone()))),
        opt_f64s(rows.iter().map(|r| r.mu_re)),
        opt_f64s(rows.iter().map(|r| r.mu_im)),
        f64s(rows.iter().map(|r| r.lo)),
        f64s(rows.iter().map(|r| r.hi)),
    ]
}

fn write_table(
    dir: &Path,
    sub: &str,
    index: usize,
    fingerprint: &str,
    schema: arrow_schema::SchemaRef,
    columns: Columns,
) -> Result<(), DatasetError> {
    let tdir = dir.join(sub);
    std::fs::create_dir_all(&tdir).map_err(|e| DatasetError::io("create directory", &tdir, e))?;
    let name = line_file(index);
    let batch = RecordBatch::try_new(schema, columns)
        .map_err(|e| DatasetError::arrow("build the batch of", tdir.join(&name), e))?;
    let metadata = vec![
        KeyValue::new(KV_FINGERPRINT.to_owned(), fingerprint.to_owned()),
        KeyValue::new(KV_LINE.to_owned(), index.to_string()),
    ];
    write_parquet(&tdir, &name, TAG, &writer_properties(), &batch, metadata)
}

/// Writes line `index` of the chart (parameter `param`): its boundaries, then its cells (the
/// commit point), each file atomically and tagged with the fingerprint.
pub fn write_line(
    dir: &Path,
    index: usize,
    fingerprint: &str,
    param: &str,
    cells: &[CellRow],
    boundaries: &[BoundaryRow],
) -> Result<(), DatasetError> {
    write_table(
        dir,
        BOUNDARIES_DIR,
        index,
        fingerprint,
        boundaries_schema(),
        boundary_columns(boundaries),
    )?;
    write_table(
        dir,
        STABILITY_DIR,
        index,
        fingerprint,
        stability_schema(param),
        cell_columns(cells),
    )
}

/// The line files of `dir/sub/`, by index.
fn line_files(dir: &Path, sub: &str) -> Result<BTreeMap<usize, PathBuf>, DatasetError> {
    let tdir = dir.join(sub);
    let entries = match std::fs::read_dir(&tdir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(BTreeMap::new()),
        Err(e) => return Err(DatasetError::io("list directory", tdir, e)),
    };
    let mut out = BTreeMap::new();
    for entry in entries {
        let entry = entry.map_err(|e| DatasetError::io("list directory", &tdir, e))?;
        if let Some(i) = entry.file_name().to_str().and_then(line_index) {
            out.insert(i, entry.path());
        }
    }
    Ok(out)
}

/// A decoded line file: its index, fingerprint and record batches.
struct LineFile {
    index: usize,
    fingerprint: String,
    batches: Vec<RecordBatch>,
}

fn open_line(path: &Path, expected: &arrow_schema::Schema) -> Result<LineFile, PartProblem> {
    let damaged = PartProblem::Damaged;
    let builder = open_builder(path)?;
    let fingerprint = key_value(&builder, KV_FINGERPRINT)
        .ok_or_else(|| damaged(format!("no {KV_FINGERPRINT} metadata")))?;
    let index = key_value(&builder, KV_LINE)
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| damaged(format!("no or bad {KV_LINE} metadata")))?;
    let fields = builder.schema().fields().clone();
    let same = fields.len() == expected.fields().len()
        && fields.iter().zip(expected.fields()).enumerate().all(|(i, (a, b))| {
            // The parameter's column (the second of a cells file) is named by the file's axis.
            a.data_type() == b.data_type() && (a.name() == b.name() || i == 1)
        });
    if !same {
        return Err(PartProblem::Fatal(DatasetError::SchemaMismatch {
            path: path.to_owned(),
            what: "not a facegear stability table of this version".into(),
        }));
    }
    let expected_rows = builder.metadata().file_metadata().num_rows();
    let reader = builder.build().map_err(|e| damaged(format!("cannot decode ({e})")))?;
    let batches: Vec<RecordBatch> =
        reader.collect::<Result<_, _>>().map_err(|e| damaged(format!("cannot decode ({e})")))?;
    let rows: usize = batches.iter().map(RecordBatch::num_rows).sum();
    if i64::try_from(rows).ok() != Some(expected_rows) {
        return Err(damaged(format!("decoded {rows} rows, footer says {expected_rows}")));
    }
    Ok(LineFile { index, fingerprint, batches })
}

fn column_f64(b: &RecordBatch, i: usize) -> Vec<Option<f64>> {
    b.column(i).as_primitive_opt::<Float64Type>().map_or_else(Vec::new, |a| a.iter().collect())
}

fn column_str(b: &RecordBatch, i: usize) -> Vec<Option<String>> {
    b.column(i)
        .as_string_opt::<i32>()
        .map_or_else(Vec::new, |a| a.iter().map(|s| s.map(str::to_string)).collect())
}

/// The cells of every line file of `dir`, line by line, and the parameter's name.
pub fn read_cells(dir: &Path) -> Result<(Option<String>, Vec<CellRow>), DatasetError> {
    let mut param = None;
    let mut rows = Vec::new();
    for path in line_files(dir, STABILITY_DIR)?.values() {
        let f = open_line(path, &stability_schema("param")).map_err(|p| p.into_error(path))?;
        for b in &f.batches {
            param.get_or_insert_with(|| b.schema().field(1).name().clone());
            let (w, v, rho, mre, mim) = (
                column_f64(b, 0),
                column_f64(b, 1),
                column_f64(b, 2),
                column_f64(b, 4),
                column_f64(b, 5),
            );
            let (crit, msg) = (column_str(b, 3), column_str(b, 6));
            for i in 0..b.num_rows() {
                rows.push(CellRow {
                    omega: w[i].unwrap_or(f64::NAN),
                    value: v[i].unwrap_or(f64::NAN),
                    rho: rho[i],
                    critical: crit[i].clone(),
                    mu_re: mre[i],
                    mu_im: mim[i],
                    message: msg[i].clone(),
                });
            }
        }
    }
    Ok((param, rows))
}

/// The boundaries of every line of `dir` that has its cells (a boundaries file without them is
/// an interrupted line's).
pub fn read_boundaries(dir: &Path) -> Result<Vec<BoundaryRow>, DatasetError> {
    let done = line_files(dir, STABILITY_DIR)?;
    let mut rows = Vec::new();
    for (index, path) in line_files(dir, BOUNDARIES_DIR)? {
        if !done.contains_key(&index) {
            continue;
        }
        let f = open_line(&path, &boundaries_schema()).map_err(|p| p.into_error(&path))?;
        for b in &f.batches {
            let (param, kind) = (column_str(b, 0), column_str(b, 3));
            let f: Vec<Vec<Option<f64>>> =
                [1, 2, 4, 5, 6, 7].iter().map(|&i| column_f64(b, i)).collect();
            for i in 0..b.num_rows() {
                rows.push(BoundaryRow {
                    param: param[i].clone().unwrap_or_default(),
                    value: f[0][i].unwrap_or(f64::NAN),
                    omega: f[1][i].unwrap_or(f64::NAN),
                    kind: kind[i].clone().unwrap_or_default(),
                    mu_re: f[2][i],
                    mu_im: f[3][i],
                    lo: f[4][i].unwrap_or(f64::NAN),
                    hi: f[5][i].unwrap_or(f64::NAN),
                });
            }
        }
    }
    Ok(rows)
}

/// The lines of `dir` whose cells file is whole.
pub fn lines_written(dir: &Path) -> Result<BTreeSet<usize>, DatasetError> {
    Ok(line_files(dir, STABILITY_DIR)?.into_keys().collect())
}

/// What [`resume_lines`] found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LineRecovery {
    /// The lines whose cells file is whole and of this fingerprint: not run again.
    pub done: BTreeSet<usize>,
    /// Temp files, damaged files and boundaries of unfinished lines deleted.
    pub removed: Vec<PathBuf>,
}

/// Prepares `dir` (a stability dataset of `fingerprint`) for a resumed run. A whole file of
/// another fingerprint, or of another schema, is an error (never deleted).
pub fn resume_lines(dir: &Path, fingerprint: &str) -> Result<LineRecovery, DatasetError> {
    let stored = read_fingerprint(dir)?;
    if stored != fingerprint {
        return Err(DatasetError::FingerprintMismatch {
            dir: dir.to_owned(),
            stored,
            expected: fingerprint.to_owned(),
        });
    }
    let mut rec = LineRecovery::default();
    for (sub, schema) in
        [(STABILITY_DIR, stability_schema("param")), (BOUNDARIES_DIR, boundaries_schema())]
    {
        let tdir = dir.join(sub);
        remove_temp_files(&tdir, TAG, &mut rec.removed)?;
        for (index, path) in line_files(dir, sub)? {
            match open_line(&path, &schema) {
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
                        what: format!("it records line {}, its name says {index}", f.index),
                    })
                }
                Ok(_) if sub == STABILITY_DIR => {
                    rec.done.insert(index);
                }
                Ok(_) if rec.done.contains(&index) => {}
                Ok(_) | Err(PartProblem::Damaged(_)) => {
                    remove(&path)?;
                    rec.removed.push(path);
                }
                Err(PartProblem::Fatal(e)) => return Err(e),
            }
        }
        if tdir.exists() {
            sync_dir(&tdir)?;
        }
    }
    Ok(rec)
}

/// Merges stability datasets of one fingerprint (the shards of one file) into `out`: every
/// finished line's two files copied byte for byte. Returns the lines merged.
pub fn merge_lines(inputs: &[PathBuf], out: &Path) -> Result<usize, DatasetError> {
    let first = inputs
        .first()
        .ok_or_else(|| DatasetError::InvalidMerge { what: "no input directories".into() })?;
    let fingerprint = read_fingerprint(first)?;
    let mut owner: BTreeMap<usize, PathBuf> = BTreeMap::new();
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
        for index in lines_written(dir)? {
            if let Some(other) = owner.insert(index, dir.clone()) {
                return Err(DatasetError::InvalidMerge {
                    what: format!(
                        "line {index} is in both {} and {}",
                        other.display(),
                        dir.display()
                    ),
                });
            }
        }
    }
    super::branches::write_fingerprint(out, &fingerprint)?;
    for (index, dir) in &owner {
        for sub in [BOUNDARIES_DIR, STABILITY_DIR] {
            let path = dir.join(sub).join(line_file(*index));
            let tdir = out.join(sub);
            std::fs::create_dir_all(&tdir)
                .map_err(|e| DatasetError::io("create directory", &tdir, e))?;
            let mut from = File::open(&path).map_err(|e| DatasetError::io("open", &path, e))?;
            write_atomic(&tdir, &line_file(*index), TAG, |mut file, temp| {
                std::io::copy(&mut from, &mut file)
                    .map_err(|e| DatasetError::io("copy line file to", temp, e))?;
                Ok(file)
            })?;
        }
    }
    Ok(owner.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("fg-stability-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn cells(value: f64) -> Vec<CellRow> {
        vec![
            CellRow {
                omega: 1.0,
                value,
                rho: Some(0.9),
                mu_re: Some(-0.9),
                mu_im: Some(0.0),
                ..Default::default()
            },
            CellRow {
                omega: 2.0,
                value,
                rho: Some(1.2),
                critical: Some("flip".into()),
                mu_re: Some(-1.2),
                mu_im: Some(0.0),
                ..Default::default()
            },
            CellRow { omega: 3.0, value, message: Some("no orbit".into()), ..Default::default() },
        ]
    }

    fn boundary(value: f64) -> Vec<BoundaryRow> {
        vec![BoundaryRow {
            param: "eps_scale".into(),
            value,
            omega: 1.5,
            kind: "flip".into(),
            mu_re: Some(-1.0),
            mu_im: Some(0.0),
            lo: 1.5,
            hi: 1.5 + 1e-10,
        }]
    }

    #[test]
    fn lines_round_trip_resume_and_merge() {
        let dir = scratch("lines");
        super::super::branches::write_fingerprint(&dir, "fp").unwrap();
        write_line(&dir, 0, "fp", "eps_scale", &cells(0.5), &boundary(0.5)).unwrap();
        write_line(&dir, 2, "fp", "eps_scale", &cells(1.5), &boundary(1.5)).unwrap();
        let (param, rows) = read_cells(&dir).unwrap();
        assert_eq!(param.as_deref(), Some("eps_scale"));
        assert_eq!(rows, [cells(0.5), cells(1.5)].concat());
        assert_eq!(read_boundaries(&dir).unwrap(), [boundary(0.5), boundary(1.5)].concat());
        for f in
            stability_schema("eps_scale").fields().iter().chain(boundaries_schema().fields().iter())
        {
            assert!(!f.metadata()["description"].is_empty(), "{}", f.name());
            assert!(f.metadata().contains_key("unit"), "{}", f.name());
        }
        // An interrupted line: boundaries without cells, a torn cells file, a temp file.
        write_line(&dir, 3, "fp", "eps_scale", &cells(2.0), &boundary(2.0)).unwrap();
        std::fs::remove_file(dir.join(STABILITY_DIR).join(line_file(3))).unwrap();
        let good = std::fs::read(dir.join(STABILITY_DIR).join(line_file(0))).unwrap();
        std::fs::write(dir.join(STABILITY_DIR).join(line_file(1)), &good[..good.len() / 2])
            .unwrap();
        std::fs::write(dir.join(STABILITY_DIR).join(".line-00004.parquet.stab.tmp"), b"x").unwrap();
        assert_eq!(
            read_boundaries(&dir).unwrap().len(),
            2,
            "an unfinished line's boundaries are not read"
        );
        let rec = resume_lines(&dir, "fp").unwrap();
        assert_eq!(rec.done, BTreeSet::from([0, 2]));
        assert_eq!(rec.removed.len(), 3, "{:?}", rec.removed);
        assert!(matches!(
            resume_lines(&dir, "other"),
            Err(DatasetError::FingerprintMismatch { .. })
        ));
        // Merge with a shard holding line 1; a line in two inputs is refused.
        let other = scratch("lines-other");
        super::super::branches::write_fingerprint(&other, "fp").unwrap();
        write_line(&other, 1, "fp", "eps_scale", &cells(1.0), &[]).unwrap();
        let out = scratch("lines-merged");
        assert_eq!(merge_lines(&[dir.clone(), other.clone()], &out).unwrap(), 3);
        assert_eq!(read_cells(&out).unwrap().1.len(), 9);
        assert!(merge_lines(&[dir.clone(), dir.clone()], &scratch("lines-twice")).is_err());
        for d in [dir, other, out] {
            let _ = std::fs::remove_dir_all(&d);
        }
    }
}
