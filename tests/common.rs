//! Helpers shared by the end-to-end tests.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `facegear` binary built for this test run.
pub fn facegear() -> Command {
    Command::new(env!("CARGO_BIN_EXE_facegear"))
}

/// Runs `facegear` with `args`, returning its output.
pub fn run(args: &[&str]) -> Output {
    facegear().args(args).output().expect("spawn facegear")
}

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("repo root")
}

/// A fresh, empty scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("facegear-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The reference results of an independent implementation (`tests/data/reference/`).
pub fn reference() -> serde_json::Value {
    let text = std::fs::read_to_string(data("reference/regimes_default.json")).expect("reference");
    serde_json::from_str(&text).expect("reference json")
}

/// Reference (λ, λ') section points for one frequency key such as "1.03".
pub fn reference_points(omega_key: &str) -> Vec<(f64, f64)> {
    reference()["results"][omega_key]["poincare_lam_dlam"]
        .as_array()
        .expect("points")
        .iter()
        .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .collect()
}

/// Every row of a dataset's `summary/` (without `wall_ms`, which is a timing) and `points/`
/// parts, each as a canonical text line (floats by their bits), sorted: two datasets have the
/// same rows exactly when these are equal.
pub fn dataset_rows(dir: &Path) -> (Vec<String>, Vec<String>) {
    dataset_rows_without(dir, &[])
}

/// [`dataset_rows`] without the summary columns `skip` as well (e.g. `unit_id`, which depends
/// on how the plan groups jobs into units).
pub fn dataset_rows_without(dir: &Path, skip: &[&str]) -> (Vec<String>, Vec<String>) {
    let mut summary_skip = vec!["wall_ms"];
    summary_skip.extend_from_slice(skip);
    (table_rows(&dir.join("summary"), &summary_skip), table_rows(&dir.join("points"), &[]))
}

/// Every row of the Parquet files in `dir` (without the columns `skip`) as canonical text lines
/// (floats by their bits), sorted.
pub fn table_rows(dir: &Path, skip: &[&str]) -> Vec<String> {
    use arrow_array::{Array, BooleanArray, Float64Array, StringArray, UInt32Array, UInt64Array};
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let mut rows = Vec::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
        .collect();
    files.sort();
    for f in files {
        let file = std::fs::File::open(&f).unwrap();
        let reader = ParquetRecordBatchReaderBuilder::try_new(file).unwrap().build().unwrap();
        for batch in reader {
            let batch = batch.unwrap();
            let schema = batch.schema();
            for i in 0..batch.num_rows() {
                let mut line = String::new();
                for (c, field) in schema.fields().iter().enumerate() {
                    if skip.contains(&field.name().as_str()) {
                        continue;
                    }
                    let col = batch.column(c);
                    let v = if col.is_null(i) {
                        "null".to_string()
                    } else if let Some(a) = col.as_any().downcast_ref::<Float64Array>() {
                        format!("{:016x}", a.value(i).to_bits())
                    } else if let Some(a) = col.as_any().downcast_ref::<UInt64Array>() {
                        a.value(i).to_string()
                    } else if let Some(a) = col.as_any().downcast_ref::<UInt32Array>() {
                        a.value(i).to_string()
                    } else if let Some(a) = col.as_any().downcast_ref::<StringArray>() {
                        a.value(i).to_string()
                    } else if let Some(a) = col.as_any().downcast_ref::<BooleanArray>() {
                        a.value(i).to_string()
                    } else {
                        panic!("unexpected column type {:?} of {}", field.data_type(), field.name())
                    };
                    line.push_str(field.name());
                    line.push('=');
                    line.push_str(&v);
                    line.push(' ');
                }
                rows.push(line);
            }
        }
    }
    rows.sort();
    rows
}

/// Runs `facegear sweep FILE --out DIR extra...`, asserting success.
pub fn sweep_ok(file: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["sweep", file.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "facegear {args:?} failed ({:?}): {}", o.status.code(), stderr(&o));
    o
}

/// A test data file under `tests/data/`.
pub fn data(name: &str) -> PathBuf {
    repo().join("tests/data").join(name)
}

/// SplitMix64 (Steele, Lea & Flood 2014, "Fast splittable pseudorandom number generators"): a
/// fixed seed gives the same sequence on every machine, for the seeded tests.
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// One of `items`, uniformly.
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[(self.next() % items.len() as u64) as usize]
    }
}

/// Whether this is CI's run (`.ci/run` is run with `CI=true`).
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true" || v == "1")
}

/// A test that cannot run its check here (a tool, a permission or a service is missing): under
/// `CI=true` a failure saying why; elsewhere a skip said out loud on stderr. Return after it.
pub fn cannot_check(test: &str, why: &str) {
    assert!(!in_ci(), "{test}: CI=true, yet the check cannot run: {why}");
    eprintln!("SKIPPED {test}: {why} (under CI=true this is a failure)");
}
