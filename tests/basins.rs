//! `facegear basins` end to end: the tables and the image, the fractions, attractor 0 against
//! `facegear response`, rows independent of `--threads`, of `--shard` + `merge` and of a kill +
//! `--resume`, bad input.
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
/// The tests' plane is 32×32: 64 coarse cells and four chunks of the second phase.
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

/// The tests' plane.
const GRID: &str = "32x32";
/// Its cells.
const CELLS: usize = 1024;

/// `facegear basins` with the test settings on the tests' plane, `extra` flags and `--out out`.
fn basins_args<'a>(out: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["basins"];
    args.extend_from_slice(&SETTINGS);
    args.extend_from_slice(&["--grid", GRID, "--format", "png", "--size", "200x150"]);
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    args
}

/// Runs the tests' plane at `threads` into a fresh directory, asserting success.
fn basins_run(name: &str, threads: &str) -> PathBuf {
    let out = scratch(name).join("out");
    let args = basins_args(&out, &["--threads", threads]);
    let o = run(&args);
    assert!(o.status.success(), "facegear {args:?}: {}", stderr(&o));
    assert!(stdout(&o).contains(&format!("attractor(s) over {CELLS} cells")), "{}", stdout(&o));
    out
}

/// Both tables of `a` and `b` have the same rows.
fn assert_same_rows(a: &Path, b: &Path) {
    for f in ["basins.parquet", "attractors.parquet"] {
        assert_eq!(
            rows(&a.join(f)),
            rows(&b.join(f)),
            "{f} of {} and {}",
            a.display(),
            b.display()
        );
    }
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
    for f in ["basins.parquet", "attractors.parquet", "basins.png", "manifest.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    assert_eq!(&std::fs::read(out.join("basins.png")).unwrap()[1..4], b"PNG");

    let cells = read(&out.join("basins.parquet"));
    assert_eq!(cells.num_rows(), CELLS);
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
    assert_eq!(starts.values().iter().sum::<u32>(), CELLS as u32);
    // Every cell names an attractor of the table, and each attractor's count is its cells'.
    let of_cell = cells.column(5).as_primitive::<UInt32Type>();
    for (i, &s) in starts.values().iter().enumerate() {
        assert_eq!(of_cell.values().iter().filter(|&&a| a as usize == i).count(), s as usize);
    }
    assert!(of_cell.values().iter().all(|&a| (a as usize) < n));

    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["format"], "facegear-basins/2");
    assert!(m["engine"]["git_revision"].is_string());
    assert!(m["run"]["finished"].is_string());
    assert_eq!(m["command"][1], "basins");
    assert_eq!(m["resolved"]["plane"]["states"], serde_json::json!(["lam", "dlam"]));
    assert_eq!(m["resolved"]["plane"]["grid"], serde_json::json!([32, 32]));
    assert_eq!(m["resolved"]["phases"]["chunk_cells"], 256);
    assert_eq!(m["shard"], serde_json::json!({ "index": 0, "count": 1 }));
    let chunks = std::fs::read_dir(out.join("cells")).unwrap().count();
    assert_eq!(chunks, 4, "(1024 - 64) cells in chunks of 256");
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
    assert_same_rows(&one, two_threads());
}

/// Two shards, each with its own catalog of the second phase, merged: the rows of one run.
#[test]
fn basins_shards_merged_are_one_run() {
    let dir = scratch("basins-shards");
    let out = dir.join("out");
    for k in ["0/2", "1/2"] {
        let args = basins_args(&out, &["--shard", k, "--threads", "1"]);
        let o = run(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        assert!(stdout(&o).contains("facegear merge"), "{}", stdout(&o));
    }
    assert!(out.join("shard-1-of-2/cells/chunk-000001.parquet").is_file());
    assert!(!out.join("shard-0-of-2/basins.parquet").exists(), "a shard writes no tables");
    let merged = dir.join("merged");
    let o = run(&["merge", out.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "merge: {}", stderr(&o));
    assert_same_rows(&merged, two_threads());
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("manifest.json")).unwrap())
            .unwrap();
    assert!(m["run"]["finished"].is_string());
}

/// Starts the tests' plane on one thread, waits for its first committed chunk, sends `signal`,
/// then resumes it: the rows of one run.
fn killed_and_resumed(name: &str, signal: libc::c_int) {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let out = scratch(name).join("out");
    let args = basins_args(&out, &["--threads", "1"]);
    let mut child = crate::common::facegear()
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn facegear");
    let first = out.join("cells").join("chunk-000000.parquet");
    let start = Instant::now();
    while !first.exists() && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(first.exists(), "no chunk committed");
    // SAFETY: kill(2) with a pid we spawned and own.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, signal) }, 0);
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    // After SIGINT, the command the message prints (as a sweep's does) resumes the run.
    let mut printed: Option<Vec<String>> = None;
    if signal == libc::SIGINT {
        assert_eq!(status.code(), Some(130), "{err}");
        let line =
            err.lines().find(|l| l.contains("interrupted")).unwrap_or_else(|| panic!("{err}"));
        let (_, command) =
            line.split_once("Resume with: facegear ").unwrap_or_else(|| panic!("{line}"));
        let words: Vec<String> = command.split_whitespace().map(str::to_string).collect();
        assert!(words.first().is_some_and(|w| w == "basins"), "{line}");
        assert!(words.ends_with(&["--resume".to_string()]), "{line}");
        assert!(command.contains(&format!("--out {}", out.display())), "{line}");
        printed = Some(words);
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap())
                .unwrap();
        assert_eq!(m["run"]["interrupted"], true);
    } else {
        assert_eq!(status.code(), None, "killed: {err}");
    }
    assert!(!out.join("basins.parquet").exists(), "stopped before the end");
    // Without --resume the directory is refused; with it, the run goes on.
    let o = run(&args);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
    let mut resume: Vec<&str> = args.clone();
    resume.push("--resume");
    if let Some(words) = &printed {
        resume = words.iter().map(String::as_str).collect();
    }
    let o = run(&resume);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("already committed"), "{}", stderr(&o));
    assert_same_rows(&out, two_threads());
}

#[test]
fn basins_sigint_then_resume_is_one_run() {
    killed_and_resumed("basins-sigint", libc::SIGINT);
}

#[test]
fn basins_sigkill_then_resume_is_one_run() {
    killed_and_resumed("basins-sigkill", libc::SIGKILL);
}

/// A bad `--shard`, and `--resume` into a run of another plane, ω_h or grid: exit 2 naming the
/// flag, before any work, every file as it was.
#[test]
fn basins_refuses_bad_shards_and_foreign_resumes() {
    let dir = scratch("basins-bad-resume");
    let out = dir.join("out");
    let small = |extra: &[&str]| {
        let mut a: Vec<String> =
            ["basins"].iter().chain(SETTINGS.iter()).map(|s| s.to_string()).collect();
        a.extend(
            ["--grid", "8x8", "--format", "png", "--size", "200x150", "--out"].map(String::from),
        );
        a.push(out.to_str().unwrap().to_string());
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let go = |a: &[String]| run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    for (shard, want) in
        [("2/2", "--shard"), ("1", "--shard"), ("0/0", "--shard"), ("0/2", "--shard 0/2")]
    {
        let o = go(&small(&["--shard", shard]));
        assert_eq!(o.status.code(), Some(2), "{shard}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "{shard}: {}", stderr(&o));
        assert!(!out.exists(), "--shard {shard} touched the output directory");
    }
    let o = go(&small(&[]));
    assert!(o.status.success(), "{}", stderr(&o));
    let before: Vec<(PathBuf, Vec<u8>)> = ["manifest.json", "basins.parquet", "attractors.parquet"]
        .iter()
        .map(|f| (out.join(f), std::fs::read(out.join(f)).unwrap()))
        .collect();
    let swap = |flag: &str, value: &str| {
        let mut a = small(&["--resume"]);
        match a.iter().position(|w| w == flag) {
            Some(i) => a[i + 1] = value.to_string(),
            None => a.extend([flag.to_string(), value.to_string()]),
        }
        a
    };
    for (flag, value) in
        [("--omega", "1.27"), ("--grid", "8x9"), ("--plane", "lam,y1"), ("--range", "0:1,0:1")]
    {
        let o = go(&swap(flag, value));
        assert_eq!(o.status.code(), Some(2), "{flag}: {}", stderr(&o));
        assert!(stderr(&o).contains(&format!("{flag} (it was run with")), "{flag}: {}", stderr(&o));
    }
    for (path, bytes) in &before {
        assert_eq!(&std::fs::read(path).unwrap(), bytes, "{} changed", path.display());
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

/// At ω_h = 1.2575 on a 48×48 plane the chunks find an attractor the first phase did not (a
/// period-12 orbit in one cell, beside the quasi-periodic and period-2 attractors): each
/// shard (three here) finds it with a catalog of its own, and the merge numbers it as one run
/// does. (At 1.25 on the 32×32 plane the chunks used to find four one-cell "period-1"
/// attractors: unsettled period-6 windows collapsed by an unbounded drift radius, now
/// period-6.)
#[test]
fn basins_attractors_the_chunks_find_are_numbered_as_in_one_run() {
    let dir = scratch("basins-chunk-attractors");
    let with_omega = |out: &Path, extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = basins_args(out, extra).iter().map(|s| s.to_string()).collect();
        a[2] = "1.2575".into();
        let g = a.iter().position(|s| s == "--grid").expect("--grid");
        a[g + 1] = "48x48".into();
        a
    };
    let go = |a: &[String]| run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let one = dir.join("one");
    let o = go(&with_omega(&one, &["--threads", "2"]));
    assert!(o.status.success(), "{}", stderr(&o));
    let phase1 = stderr(&o);
    assert!(phase1.contains("coarse cells in") && phase1.contains("2 attractor(s)"), "{phase1}");
    assert!(stdout(&o).contains("3 attractor(s) over"), "one found by the chunks: {}", stdout(&o));
    let out = dir.join("shards");
    for k in ["0/3", "1/3", "2/3"] {
        let o = go(&with_omega(&out, &["--shard", k, "--threads", "1"]));
        assert!(o.status.success(), "{k}: {}", stderr(&o));
    }
    let merged = dir.join("merged");
    let o = run(&["merge", out.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "merge: {}", stderr(&o));
    assert_same_rows(&merged, &one);
}

/// `facegear slurm -- basins FLAGS` writes an array script whose tasks, run here by bash with
/// the array variables Slurm sets, and the merge script give the rows of one run.
#[test]
fn slurm_scripts_of_a_basins_run_run_and_merge_to_one_run() {
    let dir = scratch("basins-slurm");
    let out = dir.join("out");
    let script = dir.join("b.sbatch");
    let mut args = vec!["slurm", "--shards", "2", "--cpus-per-task", "1", "--out"];
    args.push(out.to_str().unwrap());
    args.extend_from_slice(&["--script", script.to_str().unwrap(), "--"]);
    let basins: Vec<&str> = basins_args(&out, &[]);
    // Everything but the trailing `--out DIR`.
    args.extend_from_slice(&basins[..basins.len() - 2]);
    let o = run(&args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.contains("#SBATCH --array=0-1"), "{text}");
    assert!(text.contains(" basins --omega 1.26 "), "{text}");
    assert!(text.contains("--shard \"${SLURM_ARRAY_TASK_ID}/2\" --resume"), "{text}");
    for k in ["0", "1"] {
        let o = std::process::Command::new("bash")
            .arg(&script)
            .env("SLURM_ARRAY_TASK_ID", k)
            .env("SLURM_CPUS_PER_TASK", "1")
            .output()
            .unwrap();
        assert!(o.status.success(), "task {k}: {}", stderr(&o));
    }
    let o = std::process::Command::new("bash").arg(dir.join("b.merge.sbatch")).output().unwrap();
    assert!(o.status.success(), "merge job: {}", stderr(&o));
    assert_same_rows(&out.join("merged"), two_threads());
    // Bad input: a flag the script sets, and more shards than chunks.
    for (extra, want) in [(vec!["--resume"], "leave out --resume"), (vec![], "--shards 9")] {
        let mut bad = vec!["slurm", "--shards", if extra.is_empty() { "9" } else { "2" }, "--out"];
        bad.push(out.to_str().unwrap());
        bad.extend_from_slice(&["--script", script.to_str().unwrap(), "--"]);
        bad.extend_from_slice(&basins[..basins.len() - 2]);
        bad.extend_from_slice(&extra);
        let o = run(&bad);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "{bad:?}: {}", stderr(&o));
    }
}

/// `--resume` with another `--params` names `--params`, not the `--range` that the parameter
/// set's static equilibrium moves (the default range is the start box around it), nor the
/// `--backlash` that follows the set's b.
#[test]
fn basins_resume_with_other_params_names_params() {
    let dir = scratch("basins-resume-params");
    let out = dir.join("out");
    let text = std::fs::read_to_string(crate::common::data("params/default.json")).unwrap();
    let mut set: serde_json::Value = serde_json::from_str(&text).unwrap();
    set["f1m"] = serde_json::json!(set["f1m"].as_f64().unwrap() * 1.5);
    let heavier = dir.join("heavier.json");
    std::fs::write(&heavier, set.to_string()).unwrap();
    let mut b_set = serde_json::from_str::<serde_json::Value>(&text).unwrap();
    b_set["b"] = serde_json::json!(b_set["b"].as_f64().unwrap() * 0.5);
    let narrower = dir.join("narrower.json");
    std::fs::write(&narrower, b_set.to_string()).unwrap();
    let small = |extra: &[&str]| {
        let mut a: Vec<String> =
            ["basins"].iter().chain(SETTINGS.iter()).map(|s| s.to_string()).collect();
        a.extend(["--grid", "4x4", "--format", "png", "--size", "200x150"].map(String::from));
        a.extend(["--out".to_string(), out.to_str().unwrap().to_string()]);
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let go = |a: &[String]| run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let o = go(&small(&[]));
    assert!(o.status.success(), "{}", stderr(&o));
    for set in [&heavier, &narrower] {
        let o = go(&small(&["--resume", "--params", set.to_str().unwrap()]));
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(
            stderr(&o).contains("--params (it was run with the built-in set) differs"),
            "{}: {}",
            set.display(),
            stderr(&o)
        );
    }
    // Both --params and --backlash changed: the parameter set is named first.
    let o = go(&small(&["--resume", "--params", heavier.to_str().unwrap(), "--backlash", "1"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--params (it was run with the built-in set)"), "{}", stderr(&o));
}
