//! `facegear basins` end to end: the tables and the image, the fractions, attractor 0 against
//! `facegear response`, rows independent of `--threads`, bad input.
//!
//! The operating point is ω_h = 1.26 of the default pair, inside the second window where the up
//! and down sweeps of `sweeps/hysteresis.toml` differ: with these short settings the static
//! equilibrium's start ends quasi-periodic and about half the plane on a period-2 orbit.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt32Type, UInt64Type};
use arrow_array::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::common::{run, scratch, stderr, stdout, table_rows};

/// The solver and window of every start: short, so that a 16×16 plane takes about a second.
const SETTINGS: [&str; 10] = [
    "--omega",
    "1.26",
    "--solver",
    "rk8",
    "--max-step",
    "0.4",
    "--transient",
    "150",
    "--record",
    "32",
];

/// Runs the 16×16 plane at `threads` into a fresh directory, asserting success.
fn basins_run(name: &str, threads: &str) -> PathBuf {
    let dir = scratch(name);
    let out = dir.join("out");
    let mut args = vec!["basins"];
    args.extend_from_slice(&SETTINGS);
    args.extend_from_slice(&["--grid", "16x16", "--threads", threads, "--out"]);
    args.push(out.to_str().unwrap());
    let o = run(&args);
    assert!(o.status.success(), "facegear {args:?}: {}", stderr(&o));
    assert!(stdout(&o).contains("attractor(s) over 256 cells"), "{}", stdout(&o));
    out
}

/// The two-thread run, shared by the tests that read it.
fn two_threads() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| basins_run("basins-t2", "2"))
}

fn read(path: &Path) -> RecordBatch {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).unwrap();
    // One batch for the whole (small) file.
    let mut reader = builder.with_batch_size(1 << 20).build().unwrap();
    reader.next().unwrap().unwrap()
}

/// Canonical rows of one Parquet file (floats by their bits).
fn rows(path: &Path) -> Vec<String> {
    let dir = path.with_extension("rows");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(path, dir.join("t.parquet")).unwrap();
    table_rows(&dir, &[])
}

#[test]
fn basins_writes_both_tables_the_image_and_the_manifest() {
    let out = two_threads();
    for f in ["basins.parquet", "attractors.parquet", "basins.png", "basins.svg", "manifest.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    assert_eq!(&std::fs::read(out.join("basins.png")).unwrap()[1..4], b"PNG");

    let cells = read(&out.join("basins.parquet"));
    assert_eq!(cells.num_rows(), 256);
    let schema = cells.schema();
    let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
    assert_eq!(names, ["cell", "ix", "iy", "lam", "dlam", "attractor", "captured_after"]);
    let ids = cells.column(0).as_primitive::<UInt64Type>();
    assert!(ids.values().iter().enumerate().all(|(i, &c)| c == i as u64), "cell order");

    let att = read(&out.join("attractors.parquet"));
    let n = att.num_rows();
    assert!(n >= 2, "two coexisting attractors at omega_h 1.26, got {n}");
    let a_schema = att.schema();
    let a_names: Vec<&str> = a_schema.fields().iter().map(|f| f.name().as_str()).collect();
    assert_eq!(
        a_names[..11],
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
    for f in schema.fields().iter().chain(a_schema.fields().iter()) {
        for key in ["description", "unit"] {
            assert!(f.metadata().contains_key(key), "{} has no {key}", f.name());
        }
    }
    let fractions = att.column(6).as_primitive::<Float64Type>();
    let starts = att.column(7).as_primitive::<UInt32Type>();
    let sum: f64 = fractions.values().iter().sum();
    assert!((sum - 1.0).abs() < 1e-12, "fractions sum to {sum}");
    assert_eq!(starts.values().iter().sum::<u32>(), 256);
    // Every cell names an attractor of the table, and each attractor's count is its cells'.
    let of_cell = cells.column(5).as_primitive::<UInt32Type>();
    for (i, &s) in starts.values().iter().enumerate() {
        assert_eq!(of_cell.values().iter().filter(|&&a| a as usize == i).count(), s as usize);
    }
    assert!(of_cell.values().iter().all(|&a| (a as usize) < n));

    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["format"], "facegear-basins/1");
    assert!(m["engine"]["git_revision"].is_string());
    assert!(m["run"]["finished"].is_string());
    assert_eq!(m["command"][1], "basins");
    assert_eq!(m["resolved"]["plane"]["states"], serde_json::json!(["lam", "dlam"]));
    assert_eq!(m["resolved"]["plane"]["grid"], serde_json::json!([16, 16]));
    assert_eq!(m["resolved"]["solver"]["method"], "rk8");
    assert!(m["resolved"]["params"]["zeta_m"].is_number());
    assert_eq!(m["counts"]["attractors"], n);
}

/// Attractor 0 is the static equilibrium's response: what `facegear response` gives there.
#[test]
fn attractor_zero_is_the_static_equilibriums_response() {
    let out = two_threads();
    let mut args = vec!["response", "--json"];
    args.extend_from_slice(&SETTINGS);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let att = read(&out.join("attractors.parquet"));
    let class = att.column(2).as_string::<i32>().value(0);
    let period = att.column(3).as_primitive::<UInt32Type>().value(0);
    let lle = att.column(4).as_primitive::<Float64Type>().value(0);
    assert_eq!(class, r["class"].as_str().unwrap());
    assert_eq!(u64::from(period), r["period"].as_u64().unwrap());
    assert_eq!(lle, r["lle"].as_f64().unwrap(), "the same run");
    assert!(att.column(12).is_null(0), "first_cell of attractor 0 is null");
}

#[test]
fn basins_rows_are_the_same_at_one_and_two_threads() {
    let one = basins_run("basins-t1", "1");
    let two = two_threads();
    for f in ["basins.parquet", "attractors.parquet"] {
        assert_eq!(rows(&one.join(f)), rows(&two.join(f)), "{f}");
    }
}

#[test]
fn basins_refuses_bad_input_naming_the_flag_before_any_work() {
    let dir = scratch("basins-bad");
    let out = dir.join("out");
    let missing = dir.join("missing.toml");
    let cases: [(&[&str], &str); 11] = [
        (&["--plane", "lam,lambda"], "--plane names an unknown state \"lambda\""),
        (&["--plane", "dlam,dlam"], "--plane names the state \"dlam\" twice"),
        (&["--plane", "lam"], "--plane must be two state names"),
        (&["--range", "1:1,0:1"], "--range interval \"1:1\" is empty"),
        (&["--range", "0:1,2:-2"], "--range interval \"2:-2\" is inverted"),
        (&["--range", "0:1"], "--range must be LO:HI,LO:HI"),
        (&["--grid", "0x16"], "--grid 0x16: a side of zero cells"),
        (&["--grid", "16x4096"], "at most 2048"),
        (&["--params", missing.to_str().unwrap()], "missing.toml"),
        (&["--omega", "-1"], "--omega"),
        (&["--threads", "0"], "--threads"),
    ];
    for (extra, want) in cases {
        let mut args = vec!["basins", "--omega", "1.26", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "{args:?}: want {want:?} in {}", stderr(&o));
        assert!(!out.exists(), "{args:?} touched the output directory");
    }
}

/// SIGINT during phase 2: exit 130 after the cells in flight, the manifest says so, no table
/// is written.
#[test]
fn sigint_stops_basins_with_exit_130_and_no_tables() {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let dir = scratch("basins-sigint");
    let out = dir.join("out");
    // 200 x 200 cells of 500 + 64 periods: tens of seconds, far longer than the wait below.
    let mut child = crate::common::facegear()
        .args(["basins", "--omega", "1.26", "--solver", "rk8", "--max-step", "0.4"])
        .args(["--transient", "500", "--record", "64", "--threads", "2", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn facegear");
    let start = Instant::now();
    while !out.join("manifest.json").exists() && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(500));
    // SAFETY: kill(2) with a pid we spawned and own.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) }, 0);
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["run"]["interrupted"], true);
    assert!(m["run"]["finished"].is_null());
    assert!(!out.join("basins.parquet").exists() && !out.join("attractors.parquet").exists());
}
