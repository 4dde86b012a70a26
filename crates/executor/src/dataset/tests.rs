//! Tests of the dataset layer: round trip, recovery, locking, merging, readability by pyarrow.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use serde_json::json;

use super::reader::{parse_part_name, part_file_name};
use super::*;

/// A fresh directory under the system temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> TempDir {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let path = std::env::temp_dir()
            .join(format!("facegear-dataset-{}-{name}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        TempDir(path)
    }
    fn join(&self, p: &str) -> PathBuf {
        self.0.join(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        // FACEGEAR_TEST_KEEP_DIRS=1 keeps the directories for inspection with other tools.
        if std::env::var_os("FACEGEAR_TEST_KEEP_DIRS").is_some() {
            eprintln!("kept {}", self.0.display());
            return;
        }
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn states() -> Vec<String> {
    vec!["lam".into(), "dlam".into()]
}

fn spec(fingerprint: &str, prefix: &str) -> DatasetSpec {
    DatasetSpec {
        fingerprint: fingerprint.into(),
        state_names: states(),
        manifest: json!({ "name": "test", "started": "now" }),
        part_prefix: prefix.into(),
    }
}

fn row(job_id: u64, unit_id: u64) -> SummaryRow {
    let x = job_id as f64;
    SummaryRow {
        job_id,
        omega: 0.5 + 0.01 * x,
        backlash: 2.4533,
        direction: if job_id & 1 == 0 { "up".into() } else { "down".into() },
        class: format!("period-{}", 1 + job_id % 3),
        period: (1 + job_id % 3) as u32,
        lle: (job_id != 3).then_some(-0.1 * x),
        contact: "single-sided".into(),
        lam_min: Some(-x),
        lam_max: Some(x),
        lam_rms: Some(0.5 * x),
        rhs_evals: 1000 + job_id,
        wall_ms: 1.25 * x,
        status: "ok".into(),
        message: if job_id & 3 == 0 { Some(format!("note {job_id}")) } else { None },
        unit_id,
        steps: 250 + job_id,
        zero_one_k: Some(0.01),
        distinct_points: 3,
        spectral_lines: 7,
        broadband_fraction: Some(0.02),
        separation_fraction: Some(0.3),
        backside_fraction: Some(0.0),
        settled: Some(job_id != 5),
        transient_used: 600 + job_id as u32,
        mu_re: Some(-0.5),
        mu_im: Some(0.25),
        mu_abs: Some(0.5f64.hypot(0.25)),
        lle_err: None,
        lam_mean: Some(0.1 * x),
        lam_std: if job_id.is_multiple_of(2) { None } else { Some(0.2 * x) },
        lam_pp: Some(2.0 * x),
        dlf: Some(1.0 + x),
        n_attractors: 1,
        axes: Vec::new(),
    }
}

/// Issue 18: every points column (fixed, states, axes, attractor) carries its meaning and unit
/// too, and axis columns their own unit.
#[test]
fn every_points_column_has_its_meaning_and_unit() {
    let names: Vec<String> =
        facegear_core::model::STATE_NAMES.iter().map(|s| s.to_string()).collect();
    let axes: Vec<String> = ["zeta_m", "rpm", "mesh_hz", "delta_deg", "f1v_phase"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let schema = super::schema::points_schema_full(&names, &axes, true);
    for f in schema.fields() {
        let m = f.metadata();
        assert!(
            m.get("description").is_some_and(|d| !d.is_empty()),
            "{} has no description",
            f.name()
        );
        assert!(m.contains_key("unit"), "{} has no unit", f.name());
    }
    let unit = |n: &str| schema.field_with_name(n).unwrap().metadata()["unit"].clone();
    assert_eq!(unit("zeta_m"), "1");
    assert_eq!(unit("rpm"), "rev/min");
    assert_eq!(unit("mesh_hz"), "Hz");
    assert_eq!(unit("delta_deg"), "deg");
    assert_eq!(unit("f1v_phase"), "rad");
    assert_eq!(unit("k"), "forcing periods");
    let desc = |n: &str| schema.field_with_name(n).unwrap().metadata()["description"].clone();
    assert!(desc("lam").contains("mesh deflection"), "{}", desc("lam"));
    assert!(desc("dlam").starts_with("d/dtau of the mesh deflection"), "{}", desc("dlam"));
    assert!(desc("x2").contains("face-gear displacement along x"), "{}", desc("x2"));
    // The summary's axis columns get the same metadata.
    let s = super::schema::summary_schema_with(&axes);
    assert_eq!(s.field_with_name("rpm").unwrap().metadata()["unit"], "rev/min");
}

#[test]
fn missing_numbers_are_null_and_every_summary_column_has_its_meaning_and_unit() {
    use arrow_array::Array;
    let schema = summary_schema();
    for f in schema.fields() {
        assert!(!f.metadata()["description"].is_empty(), "{}", f.name());
        assert!(f.metadata().contains_key("unit"), "{}", f.name());
    }
    for name in ["lle", "lam_min", "zero_one_k", "settled", "mu_re", "lle_err"] {
        assert!(schema.field_with_name(name).unwrap().is_nullable(), "{name}");
    }
    let mut r = row(3, 0);
    r.lam_max = Some(f64::NAN); // a NaN that slipped through is written as null
    let batch = super::schema::summary_to_batch(&[r.clone()]).unwrap();
    let lle = batch.column(schema.index_of("lle").unwrap());
    assert_eq!(lle.null_count(), 1);
    assert_eq!(batch.column(schema.index_of("lam_max").unwrap()).null_count(), 1);
    let mut back = Vec::new();
    super::schema::summary_from_batch(std::path::Path::new("x"), &batch, &mut back).unwrap();
    assert_eq!(back[0].lle, None);
    assert_eq!(back[0].lam_max, None);
    assert_eq!(back[0].settled, Some(true));
    assert_eq!(back[0].transient_used, 603);
}

#[test]
fn an_old_summary_without_the_new_columns_and_with_nan_is_read() {
    use arrow_array::{ArrayRef, Float64Array, RecordBatch};
    // The CONTRACT columns only, lle NaN as older engines wrote it, non-nullable fields.
    let full = super::schema::summary_to_batch(&[row(1, 0)]).unwrap();
    let names: Vec<&str> = super::schema::SUMMARY_COLUMNS[..15].iter().map(|c| c.name).collect();
    let mut fields = Vec::new();
    let mut columns: Vec<ArrayRef> = Vec::new();
    for n in &names {
        let i = full.schema().index_of(n).unwrap();
        let f = full.schema().field(i).clone();
        fields.push(arrow_schema::Field::new(f.name(), f.data_type().clone(), *n == "message"));
        columns.push(if *n == "lle" {
            std::sync::Arc::new(Float64Array::from(vec![f64::NAN]))
        } else {
            full.column(i).clone()
        });
    }
    let schema = std::sync::Arc::new(arrow_schema::Schema::new(fields));
    super::schema::check_summary_schema(std::path::Path::new("old"), &schema).unwrap();
    let old = RecordBatch::try_new(schema, columns).unwrap();
    let mut rows = Vec::new();
    super::schema::summary_from_batch(std::path::Path::new("old"), &old, &mut rows).unwrap();
    assert_eq!(rows[0].lle, None);
    assert_eq!(rows[0].lam_min, Some(-1.0));
    assert_eq!((rows[0].settled, rows[0].mu_re, rows[0].transient_used), (None, None, 0));
}

/// Units 0.. each with two jobs (2u, 2u+1) and three points per job (k = 2, 0, 1: unsorted).
fn unit_rows(units: &[u64]) -> (Vec<SummaryRow>, PointsBatch) {
    let mut rows = Vec::new();
    let mut points = PointsBatch::new(2);
    for &u in units {
        for job in [2 * u, 2 * u + 1] {
            let r = row(job, u);
            for k in [2u32, 0, 1] {
                points.push(
                    job,
                    r.omega,
                    r.backlash,
                    &r.direction,
                    k,
                    &[job as f64 + 0.1 * k as f64, -(k as f64)],
                );
            }
            rows.push(r);
        }
    }
    (rows, points)
}

fn commit_units(ds: &mut Dataset, units: &[u64]) {
    let (rows, points) = unit_rows(units);
    ds.commit(units, &rows, &points).unwrap();
}

fn units(list: &[u64]) -> BTreeSet<u64> {
    list.iter().copied().collect()
}

fn expected_summary(units: &[u64]) -> Vec<SummaryRow> {
    let mut rows = unit_rows(units).0;
    rows.sort_by_key(|r| r.job_id);
    rows
}

#[test]
fn part_names_parse() {
    assert_eq!(part_file_name("s0of1", 3), "part-s0of1-000003.parquet");
    assert_eq!(parse_part_name("part-s0of1-000003.parquet"), Some(("s0of1", 3)));
    assert_eq!(parse_part_name("part-a-b-1234567.parquet"), Some(("a-b", 1234567)));
    assert_eq!(parse_part_name(".part-s0of1-000003.parquet.s0of1.tmp"), None);
    assert_eq!(parse_part_name("part--000003.parquet"), None);
    assert_eq!(parse_part_name("part-x-12.parquet"), None);
}

#[test]
fn three_commits_read_back_identical() {
    let tmp = TempDir::new("roundtrip");
    let mut ds = Dataset::create(&tmp.0, spec("fp1", "s0of1")).unwrap();
    commit_units(&mut ds, &[4, 5]);
    commit_units(&mut ds, &[0]);
    commit_units(&mut ds, &[2, 1, 3]);
    ds.finish(json!({ "finished": true })).unwrap();

    assert_eq!(read_summary(&tmp.0).unwrap(), expected_summary(&[0, 1, 2, 3, 4, 5]));
    let table = read_points(&tmp.0).unwrap();
    assert_eq!(table.state_names, states());
    assert_eq!(table.len(), 6 * 2 * 3);
    for i in 0..table.len() {
        let (job, k) = (table.points.job_id[i], table.points.k[i]);
        assert_eq!((job, k), ((i / 3) as u64, (i % 3) as u32), "row {i} not sorted");
        let r = row(job, job / 2);
        assert_eq!(table.points.omega[i], r.omega);
        assert_eq!(table.points.direction[i], r.direction);
        assert_eq!(table.state("lam").unwrap()[i], job as f64 + 0.1 * k as f64);
        assert_eq!(table.state("dlam").unwrap()[i], -(k as f64));
    }
    assert_eq!(committed_units(&tmp.0).unwrap(), units(&[0, 1, 2, 3, 4, 5]));
    assert_eq!(read_manifest(&tmp.0).unwrap(), json!({ "finished": true }));
    assert_eq!(read_fingerprint(&tmp.0).unwrap(), "fp1");
    for seq in 0..3 {
        let name = part_file_name("s0of1", seq);
        assert!(tmp.join(SUMMARY_DIR).join(&name).exists());
        assert!(tmp.join(POINTS_DIR).join(&name).exists());
    }
}

#[test]
fn create_refuses_existing_dataset_and_resume_needs_one() {
    let tmp = TempDir::new("exists");
    Dataset::create(&tmp.0, spec("fp1", "s0of1")).unwrap();
    let err = Dataset::create(&tmp.0, spec("fp1", "s0of1")).unwrap_err();
    assert!(matches!(err, DatasetError::AlreadyExists { .. }), "{err}");
    assert!(err.to_string().contains("already holds a dataset"), "{err}");
    let empty = TempDir::new("empty");
    let err = Dataset::resume(&empty.0, spec("fp1", "s0of1")).unwrap_err();
    assert!(matches!(err, DatasetError::NotADataset { .. }), "{err}");
}

#[test]
fn invalid_specs_are_refused() {
    let tmp = TempDir::new("badspec");
    let mut s = spec("fp1", "s0/of1");
    assert!(matches!(Dataset::create(&tmp.0, s.clone()), Err(DatasetError::InvalidSpec { .. })));
    s.part_prefix = "s0of1".into();
    s.state_names = vec!["lam".into(), "k".into()];
    assert!(matches!(Dataset::create(&tmp.0, s.clone()), Err(DatasetError::InvalidSpec { .. })));
    s.state_names = vec!["lam".into(), "lam".into()];
    assert!(matches!(Dataset::create(&tmp.0, s.clone()), Err(DatasetError::InvalidSpec { .. })));
    s.state_names = states();
    s.fingerprint = "a\nb".into();
    assert!(matches!(Dataset::create(&tmp.0, s), Err(DatasetError::InvalidSpec { .. })));
}

#[test]
fn fingerprint_mismatch_is_refused() {
    let tmp = TempDir::new("fpmismatch");
    let mut ds = Dataset::create(&tmp.0, spec("fp1", "s0of1")).unwrap();
    commit_units(&mut ds, &[0]);
    drop(ds);
    let err = Dataset::resume(&tmp.0, spec("fp2", "s0of1")).unwrap_err();
    assert!(matches!(err, DatasetError::FingerprintMismatch { .. }), "{err}");
    assert!(err.to_string().contains("was made from a different plan"), "{err}");
    // Nothing was touched.
    assert_eq!(committed_units(&tmp.0).unwrap(), units(&[0]));
}

#[test]
fn double_commit_is_refused() {
    let tmp = TempDir::new("double");
    let mut ds = Dataset::create(&tmp.0, spec("fp1", "s0of1")).unwrap();
    commit_units(&mut ds, &[0, 1]);
    let (rows, points) = unit_rows(&[1]);
    let err = ds.commit(&[1], &rows, &points).unwrap_err();
    assert!(matches!(err, DatasetError::UnitAlreadyCommitted { unit_id: 1, .. }), "{err}");
    let (rows, points) = unit_rows(&[2]);
    let err = ds.commit(&[2, 2], &rows, &points).unwrap_err();
    assert!(matches!(err, DatasetError::InvalidCommit { .. }), "{err}");
    drop(ds);
    // Also across a resume.
    let (mut ds, committed) = Dataset::resume(&tmp.0, spec("fp1", "s0of1")).unwrap();
    assert_eq!(committed, units(&[0, 1]));
    let (rows, points) = unit_rows(&[0]);
    let err = ds.commit(&[0], &rows, &points).unwrap_err();
    assert!(matches!(err, DatasetError::UnitAlreadyCommitted { unit_id: 0, .. }), "{err}");
    // Refused commits wrote nothing.
    assert_eq!(read_summary(&tmp.0).unwrap(), expected_summary(&[0, 1]));
}

#[test]
fn inconsistent_commits_are_refused() {
    let tmp = TempDir::new("inconsistent");
    let mut ds = Dataset::create(&tmp.0, spec("fp1", "s0of1")).unwrap();
    let (rows, _) = unit_rows(&[0]);
    // Row of a unit not listed.
    let err = ds.commit(&[1], &rows, &PointsBatch::new(2)).unwrap_err();
    assert!(matches!(err, DatasetError::InvalidCommit { .. }), "{err}");
    // Point of a job without summary row.
    let mut points = PointsBatch::new(2);
    points.push(99, 1.0, 1.0, "up", 0, &[0.0, 0.0]);
    let err = ds.commit(&[0], &rows, &points).unwrap_err();
    assert!(err.to_string().contains("job 99"), "{err}");
    // Wrong number of state values.
    let mut points = PointsBatch::new(2);
    points.push(0, 1.0, 1.0, "up", 0, &[0.0]);
    let err = ds.commit(&[0], &rows, &points).unwrap_err();
    assert!(matches!(err, DatasetError::InvalidCommit { .. }), "{err}");
    // Wrong number of state columns.
    let err = ds.commit(&[0], &rows, &PointsBatch::new(3)).unwrap_err();
    assert!(matches!(err, DatasetError::InvalidCommit { .. }), "{err}");
    // Empty unit list.
    let err = ds.commit(&[], &[], &PointsBatch::new(2)).unwrap_err();
    assert!(matches!(err, DatasetError::InvalidCommit { .. }), "{err}");
    // A job twice across commits.
    commit_units(&mut ds, &[0]);
    let mut rows = unit_rows(&[1]).0;
    rows[0].job_id = 0;
    let err = ds.commit(&[1], &rows, &PointsBatch::new(2)).unwrap_err();
    assert!(err.to_string().contains("job 0 is already committed"), "{err}");
    assert_eq!(committed_units(&tmp.0).unwrap(), units(&[0]));
}

#[test]
fn resume_removes_leftover_temp_files() {
    let tmp = TempDir::new("resume-temp");
    let mut ds = Dataset::create(&tmp.0, spec("fp1", "s0of1")).unwrap();
    commit_units(&mut ds, &[0, 1]);
    drop(ds);
    let temps = [
        tmp.join("summary/.part-s0of1-000001.parquet.s0of1.tmp"),
        tmp.join("points/.part-s0of1-000001.parquet.s0of1.tmp"),
        tmp.join(".manifest.json.s0of1.tmp"),
    ];
    for t in &temps {
        std::fs::write(t, b"half-written").unwrap();
    }
    // Another shard's temp file is not ours to delete.
    let foreign = tmp.join("points/.part-s1of2-000000.parquet.s1of2.tmp");
    std::fs::write(&foreign, b"in flight").unwrap();

    let (mut ds, committed) = Dataset::resume(&tmp.0, spec("fp1", "s0of1")).unwrap();
    assert_eq!(committed, units(&[0, 1]));
    let mut removed = ds.recovery().removed_temp.clone();
    removed.sort();
    let mut expected = temps.to_vec();
    expected.sort();
    assert_eq!(removed, expected);
    assert!(temps.iter().all(|t| !t.exists()));
    assert!(foreign.exists());
    assert_eq!(ds.recovery().committed_parts, 1);
    commit_units(&mut ds, &[2]);
    assert!(tmp.join(SUMMARY_DIR).join(part_file_name("s0of1", 1)).exists());
    assert_eq!(read_summary(&tmp.0).unwrap(), expected_summary(&[0, 1, 2]));
}

#[test]
fn resume_removes_orphan_points_part() {
    let tmp = TempDir::new("resume-orphan");
    let mut ds = Dataset::create(&tmp.0, spec("fp1", "s0of1")).unwrap();
    commit_units(&mut ds, &[0]);
    commit_units(&mut ds, &[1, 2]);
    drop(ds);
    // Interrupted between the points part and the summary part of commit 1.
    let name = part_file_name("s0of1", 1);
    std::fs::remove_file(tmp.join(SUMMARY_DIR).join(&name)).unwrap();
    assert_eq!(read_summary(&tmp.0).unwrap(), expected_summary(&[0]));
    assert_eq!(read_points(&tmp.0).unwrap().len(), 6, "orphan points must not be read");

    let (mut ds, committed) = Dataset::resume(&tmp.0, spec("fp1", "s0of1")).unwrap();
    assert_eq!(committed, units(&[0]));
    assert_eq!(ds.recovery().removed_orphans, vec![tmp.join(POINTS_DIR).join(&name)]);
    assert!(!tmp.join(POINTS_DIR).join(&name).exists());
    commit_units(&mut ds, &[1, 2]);
    assert_eq!(read_summary(&tmp.0).unwrap(), expected_summary(&[0, 1, 2]));
    assert_eq!(read_points(&tmp.0).unwrap().len(), 18);
}

fn cut_in_half(path: &Path) {
    let bytes = std::fs::read(path).unwrap();
    std::fs::write(path, &bytes[..bytes.len() / 2]).unwrap();
}

#[test]
fn resume_removes_truncated_summary_part() {
    let tmp = TempDir::new("resume-torn");
    let mut ds = Dataset::create(&tmp.0, spec("fp1", "s0of1")).unwrap();
    commit_units(&mut ds, &[0]);
    commit_units(&mut ds, &[1, 2]);
    commit_units(&mut ds, &[3]);
    drop(ds);
    let name = part_file_name("s0of1", 1);
    cut_in_half(&tmp.join(SUMMARY_DIR).join(&name));
    // Readers report it instead of skipping it.
    let err = read_summary(&tmp.0).unwrap_err();
    assert!(matches!(err, DatasetError::CorruptPart { .. }), "{err}");

    let (mut ds, committed) = Dataset::resume(&tmp.0, spec("fp1", "s0of1")).unwrap();
    assert_eq!(committed, units(&[0, 3]));
    let damaged = &ds.recovery().removed_damaged;
    assert_eq!(damaged.len(), 1);
    assert_eq!(damaged[0].0, tmp.join(SUMMARY_DIR).join(&name));
    assert!(!tmp.join(SUMMARY_DIR).join(&name).exists());
    assert!(!tmp.join(POINTS_DIR).join(&name).exists());
    assert!(ds.recovery().removed_orphans.is_empty());
    commit_units(&mut ds, &[1, 2]);
    // The new part takes a fresh sequence number.
    assert!(tmp.join(SUMMARY_DIR).join(part_file_name("s0of1", 3)).exists());
    assert_eq!(read_summary(&tmp.0).unwrap(), expected_summary(&[0, 1, 2, 3]));
    assert_eq!(committed_units(&tmp.0).unwrap(), units(&[0, 1, 2, 3]));
}

#[test]
fn resume_removes_pair_with_truncated_points_part() {
    let tmp = TempDir::new("resume-torn-points");
    let mut ds = Dataset::create(&tmp.0, spec("fp1", "s0of1")).unwrap();
    commit_units(&mut ds, &[0]);
    commit_units(&mut ds, &[1]);
    drop(ds);
    cut_in_half(&tmp.join(POINTS_DIR).join(part_file_name("s0of1", 0)));
    let (ds, committed) = Dataset::resume(&tmp.0, spec("fp1", "s0of1")).unwrap();
    assert_eq!(committed, units(&[1]));
    assert_eq!(ds.recovery().removed_damaged.len(), 1);
    assert!(!tmp.join(SUMMARY_DIR).join(part_file_name("s0of1", 0)).exists());
    assert_eq!(read_points(&tmp.0).unwrap().len(), 6);
}

#[test]
fn resume_refuses_parts_with_other_states() {
    let tmp = TempDir::new("resume-states");
    let mut ds = Dataset::create(&tmp.0, spec("fp1", "s0of1")).unwrap();
    commit_units(&mut ds, &[0]);
    drop(ds);
    let mut other = spec("fp1", "s0of1");
    other.state_names = vec!["lam".into()];
    let err = Dataset::resume(&tmp.0, other).unwrap_err();
    assert!(matches!(err, DatasetError::SchemaMismatch { .. }), "{err}");
    // The intact parts were not deleted.
    assert_eq!(committed_units(&tmp.0).unwrap(), units(&[0]));
}

/// Set in the child process of `a_lock_held_by_a_killed_child_process_is_free_afterwards`: the
/// directory it locks before waiting to be killed.
const LOCK_CHILD_DIR: &str = "FACEGEAR_TEST_LOCK_CHILD_DIR";
/// What that child prints once it holds the lock.
const LOCK_CHILD_READY: &str = "facegear-lock-child: locked";

/// A child process killed when dropped (so a failed assertion leaves no process behind).
struct KillOnDrop(std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn lock_file_text(dir: &Path) -> String {
    std::fs::read_to_string(dir.join(LOCK_FILE)).unwrap()
}

#[test]
fn a_lock_held_by_a_killed_child_process_is_free_afterwards() {
    if let Some(dir) = std::env::var_os(LOCK_CHILD_DIR) {
        // The child (this test binary run again, this test only): lock, say so, wait.
        use std::io::Write;
        let _lock = DirLock::acquire(Path::new(&dir)).unwrap();
        println!("{LOCK_CHILD_READY}");
        std::io::stdout().flush().unwrap();
        std::thread::sleep(std::time::Duration::from_secs(60));
        return;
    }
    use std::io::BufRead;
    let tmp = TempDir::new("lock-killed");
    // This test's name as the harness knows it: the module path without the crate.
    let module = module_path!().split_once("::").map_or(module_path!(), |(_, m)| m);
    let name = format!("{module}::a_lock_held_by_a_killed_child_process_is_free_afterwards");
    let mut child = KillOnDrop(
        std::process::Command::new(std::env::current_exe().unwrap())
            .args([name.as_str(), "--exact", "--nocapture", "--test-threads=1"])
            .env(LOCK_CHILD_DIR, &tmp.0)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    );
    let pid = child.0.id();
    let mut out = std::io::BufReader::new(child.0.stdout.take().unwrap());
    let mut line = String::new();
    while !line.contains(LOCK_CHILD_READY) {
        line.clear();
        assert_ne!(out.read_line(&mut line).unwrap(), 0, "the child exited before locking");
    }

    // While the child lives, the directory is refused, naming it.
    let err = DirLock::acquire(&tmp.0).unwrap_err();
    assert!(matches!(err, DatasetError::Locked { pid: Some(p), .. } if p == pid), "{err}");
    let says = format!("directory {} is in use by facegear pid {pid}", tmp.0.display());
    assert!(err.to_string().contains(&says), "{err}");
    assert_eq!(lock_file_text(&tmp.0).lines().next(), Some(pid.to_string().as_str()));

    // Killed (no chance to clean up), its lock is gone with it: taken over, reported as stale.
    child.0.kill().unwrap();
    child.0.wait().unwrap();
    let lock = DirLock::acquire(&tmp.0).unwrap();
    assert_eq!(lock.replaced_stale(), Some(pid));
    let text = lock_file_text(&tmp.0);
    assert_eq!(text.lines().next(), Some(std::process::id().to_string().as_str()));
    // A clean release empties the file; the next lock finds nothing stale.
    drop(lock);
    assert_eq!(lock_file_text(&tmp.0), "", "released");
    let lock = DirLock::acquire(&tmp.0).unwrap();
    assert_eq!(lock.replaced_stale(), None);
}

#[test]
fn two_lockers_of_one_directory_conflict() {
    let tmp = TempDir::new("lock-two");
    let first = DirLock::acquire(&tmp.0).unwrap();
    let err = DirLock::acquire(&tmp.0).unwrap_err();
    let me = std::process::id();
    assert!(matches!(err, DatasetError::Locked { pid: Some(p), .. } if p == me), "{err}");
    assert!(err.to_string().contains(&format!("in use by facegear pid {me} (")), "{err}");
    #[cfg(unix)]
    {
        // The message names the holder the file names (locks are advisory on Unix, so the file
        // can be rewritten under the lock here): another host is said, garbage is not guessed at.
        std::fs::write(tmp.join(LOCK_FILE), "4242\nsome-other-host\n").unwrap();
        let err = DirLock::acquire(&tmp.0).unwrap_err().to_string();
        assert!(err.contains("in use by facegear pid 4242 on host some-other-host"), "{err}");
        std::fs::write(tmp.join(LOCK_FILE), "garbage").unwrap();
        let err = DirLock::acquire(&tmp.0).unwrap_err().to_string();
        assert!(err.contains("in use by another facegear process"), "{err}");
    }
    drop(first);
    let second = DirLock::acquire(&tmp.0).unwrap();
    assert_eq!(second.replaced_stale(), None, "a clean release is not stale");
}

#[test]
fn an_unlocked_lock_file_is_taken_over_whatever_it_says() {
    let tmp = TempDir::new("lock-leftover");
    std::fs::create_dir_all(&tmp.0).unwrap();
    let me = std::process::id().to_string();
    // The OS lock decides, not the content: a leftover from another host (its node died), a
    // pid alone, an empty file (a clean release) and garbage are all free.
    for (content, stale) in
        [("4242\nsome-other-host\n", Some(4242)), ("4243\n", Some(4243)), ("", None), ("x\n", None)]
    {
        std::fs::write(tmp.join(LOCK_FILE), content).unwrap();
        let lock = DirLock::acquire(&tmp.0).unwrap();
        assert_eq!(lock.replaced_stale(), stale, "{content:?}");
        assert_eq!(lock_file_text(&tmp.0).lines().next(), Some(me.as_str()), "{content:?}");
    }
}

#[test]
fn merge_of_disjoint_datasets_is_the_union() {
    let tmp = TempDir::new("merge");
    let (a, b, out) = (tmp.join("a"), tmp.join("b"), tmp.join("out"));
    let mut da = Dataset::create(&a, spec("fp1", "s0of2")).unwrap();
    commit_units(&mut da, &[0, 2]);
    commit_units(&mut da, &[4]);
    let mut db = Dataset::create(&b, spec("fp1", "s1of2")).unwrap();
    commit_units(&mut db, &[1, 3]);
    let report = merge(&[a.clone(), b.clone()], &out).unwrap();
    assert_eq!(report.units, units(&[0, 1, 2, 3, 4]));
    assert_eq!(report.summary_rows, 10);
    assert_eq!(report.points_rows, 30);
    assert_eq!(report.inputs[0].parts, 2);
    assert_eq!(report.inputs[1].units, 2);
    assert_eq!(report.state_names, states());

    let mut union_summary = read_summary(&a).unwrap();
    union_summary.extend(read_summary(&b).unwrap());
    union_summary.sort_by_key(|r| r.job_id);
    assert_eq!(read_summary(&out).unwrap(), union_summary);
    assert_eq!(read_summary(&out).unwrap(), expected_summary(&[0, 1, 2, 3, 4]));
    let mut union_points = read_points(&a).unwrap();
    union_points.points.append(&mut read_points(&b).unwrap().points);
    union_points.points.sort_by_job_and_k();
    assert_eq!(read_points(&out).unwrap(), union_points);
    assert_eq!(read_fingerprint(&out).unwrap(), "fp1");
    assert_eq!(committed_units(&out).unwrap(), units(&[0, 1, 2, 3, 4]));
    let manifest = read_manifest(&out).unwrap();
    assert_eq!(manifest["inputs"].as_array().unwrap().len(), 2);
    assert_eq!(manifest["inputs"][1]["summary_rows"], 4);
    assert_eq!(manifest["inputs"][0]["manifest"]["name"], "test");
    // The output is a dataset like any other: a second merge into it is refused.
    let err = merge(std::slice::from_ref(&a), &out).unwrap_err();
    assert!(matches!(err, DatasetError::AlreadyExists { .. }), "{err}");
}

#[test]
fn merge_renames_colliding_part_names() {
    let tmp = TempDir::new("merge-collide");
    let (a, b, out) = (tmp.join("a"), tmp.join("b"), tmp.join("out"));
    let mut da = Dataset::create(&a, spec("fp1", "s0of1")).unwrap();
    commit_units(&mut da, &[0]);
    let mut db = Dataset::create(&b, spec("fp1", "s0of1")).unwrap();
    commit_units(&mut db, &[1]);
    merge(&[a, b], &out).unwrap();
    assert_eq!(read_summary(&out).unwrap(), expected_summary(&[0, 1]));
    assert!(out.join(SUMMARY_DIR).join("part-in1_s0of1-000000.parquet").exists());
}

#[test]
fn merge_refuses_mismatched_fingerprints_and_overlaps() {
    let tmp = TempDir::new("merge-bad");
    let (a, b, c, out) = (tmp.join("a"), tmp.join("b"), tmp.join("c"), tmp.join("out"));
    let mut da = Dataset::create(&a, spec("fp1", "s0of2")).unwrap();
    commit_units(&mut da, &[0]);
    let mut db = Dataset::create(&b, spec("fp2", "s1of2")).unwrap();
    commit_units(&mut db, &[1]);
    let mut dc = Dataset::create(&c, spec("fp1", "s1of2")).unwrap();
    commit_units(&mut dc, &[0]);

    let err = merge(&[a.clone(), b.clone()], &out).unwrap_err();
    match &err {
        DatasetError::MergeFingerprintMismatch { odd, .. } => assert_eq!(odd, &b),
        other => panic!("unexpected {other}"),
    }
    assert!(err.to_string().contains(&b.display().to_string()), "{err}");
    let err = merge(&[a.clone(), c.clone()], &out).unwrap_err();
    assert!(matches!(err, DatasetError::DuplicateJob { job_id: 0, .. }), "{err}");
    assert!(!out.exists(), "a refused merge writes nothing");
    let err = merge(&[a.clone(), a.clone()], &out).unwrap_err();
    assert!(matches!(err, DatasetError::InvalidMerge { .. }), "{err}");
    let err = merge(std::slice::from_ref(&a), &a).unwrap_err();
    assert!(matches!(err, DatasetError::InvalidMerge { .. }), "{err}");
}

/// Writes a dataset and checks, with pyarrow when it is installed, the column types as the
/// CONTRACT states them. Without python3 + pyarrow the check is skipped (said on stderr).
#[test]
fn pyarrow_reads_the_dataset() {
    let tmp = TempDir::new("pyarrow");
    let mut ds = Dataset::create(&tmp.0, spec("fp1", "s0of1")).unwrap();
    commit_units(&mut ds, &[0, 1]);
    commit_units(&mut ds, &[2]);
    // A leftover temp file and an orphan must not confuse `*.parquet` globs.
    std::fs::write(tmp.join("summary/.part-s0of1-000009.parquet.s0of1.tmp"), b"x").unwrap();
    let script = r#"
import sys, pyarrow as pa, pyarrow.dataset as pads
d = sys.argv[1]
s = pads.dataset(d + "/summary", format="parquet").to_table()
p = pads.dataset(d + "/points", format="parquet").to_table()
want = {"job_id": pa.uint64(), "omega": pa.float64(), "backlash": pa.float64(),
        "direction": pa.string(), "class": pa.string(), "period": pa.uint32(), "lle": pa.float64(),
        "contact": pa.string(), "lam_min": pa.float64(), "lam_max": pa.float64(),
        "lam_rms": pa.float64(), "rhs_evals": pa.uint64(), "wall_ms": pa.float64(),
        "status": pa.string(), "message": pa.string(), "unit_id": pa.uint64(),
        "distinct_points": pa.uint32(), "zero_one_k": pa.float64()}
for k, t in want.items():
    assert s.schema.field(k).type == t, (k, s.schema.field(k).type)
assert s.schema.field("message").nullable and not s.schema.field("job_id").nullable
assert s.schema.field("settled").type == pa.bool_() and s.schema.field("lle").nullable
assert s.column("lle").null_count == 1, s.column("lle").null_count
assert s.schema.field("mu_abs").metadata[b"unit"] == b"1"
assert s.num_rows == 6, s.num_rows
assert sorted(s.column("job_id").to_pylist()) == list(range(6))
assert s.column("message").null_count == 4
pw = {"job_id": pa.uint64(), "omega": pa.float64(), "backlash": pa.float64(),
      "direction": pa.string(), "k": pa.uint32(), "lam": pa.float64(), "dlam": pa.float64()}
assert p.schema.names == list(pw), p.schema.names
for k, t in pw.items():
    assert p.schema.field(k).type == t, (k, p.schema.field(k).type)
assert p.num_rows == 18, p.num_rows
print("pyarrow", pa.__version__, "ok", s.num_rows, p.num_rows)
"#;
    let out = std::process::Command::new("python3").arg("-c").arg("import pyarrow").output();
    if !out.is_ok_and(|o| o.status.success()) {
        // CI (`CI=true`, .ci/run installs pyarrow) must run the check; elsewhere a loud skip.
        let ci = std::env::var("CI").is_ok_and(|v| v == "true" || v == "1");
        assert!(!ci, "CI=true, yet python3 with pyarrow is not installed: the check cannot run");
        eprintln!("SKIPPED: python3 with pyarrow not available: pyarrow check skipped");
        return;
    }
    let out =
        std::process::Command::new("python3").arg("-c").arg(script).arg(&tmp.0).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "pyarrow check failed:\n{stdout}\n{stderr}");
    eprintln!("{stdout}");
}

#[test]
fn axis_columns_round_trip_and_are_not_states() {
    let tmp = TempDir::new("axes");
    let mut ds = Dataset::create(&tmp.0, spec("fp-axes", "s0of1")).unwrap();
    let (mut rows, mut points) = unit_rows(&[0]);
    let axes = |job: u64| vec![("zeta_m".to_string(), 0.01 * job as f64), ("f1m".into(), 1.5)];
    for r in &mut rows {
        r.axes = axes(r.job_id);
    }
    for i in 0..points.len() {
        let a = axes(points.job_id[i]);
        points.push_axes(&a);
    }
    ds.commit(&[0], &rows, &points).unwrap();
    ds.finish(json!({ "finished": true })).unwrap();
    let back = read_summary(&tmp.0).unwrap();
    assert_eq!(back, rows);
    assert_eq!(back[1].lam_std, Some(0.2), "nullable gear-dynamics columns");
    assert_eq!(back[0].lam_std, None);
    let table = read_points(&tmp.0).unwrap();
    assert_eq!(table.state_names, states(), "axis columns are not states");
    assert_eq!(table.points.axis_names, vec!["zeta_m".to_string(), "f1m".into()]);
    for i in 0..table.len() {
        assert_eq!(table.points.axes[0][i], 0.01 * table.points.job_id[i] as f64);
        assert_eq!(table.points.axes[1][i], 1.5);
    }
}
