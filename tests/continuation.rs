//! `facegear continue`, and `plot` / `merge` of its datasets, end to end: the contract's
//! columns with their metadata, bad input refused with exit 2 naming the key before anything is
//! written, rows that do not depend on threads, shards or resuming.

use std::path::Path;

use crate::common::{data, facegear, run, scratch, stderr, table_rows};

/// CONTRACT.md "Continuation": the columns of `branches/*.parquet`, in order (then `message`,
/// an extension).
const CONTRACT_COLUMNS: [&str; 27] = [
    "branch", "parent", "point", "omega", "backlash", "period", "stable", "mu_re", "mu_im",
    "mu_abs", "label", "lam_min", "lam_max", "lam_rms", "lam_pp", "y1", "z1", "y2", "z2", "x2",
    "lam", "dy1", "dz1", "dy2", "dz2", "dx2", "dlam",
];

fn continue_ok(file: &Path, out: &Path, extra: &[&str]) {
    let mut args = vec!["continue", file.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "facegear {args:?} failed ({:?}): {}", o.status.code(), stderr(&o));
}

fn branch_rows(dir: &Path) -> Vec<String> {
    table_rows(&dir.join("branches"), &[])
}

#[test]
fn a_small_continuation_writes_the_contract_columns_and_plots() {
    let dir = scratch("continue");
    let out = dir.join("out");
    continue_ok(&data("continuation.toml"), &out, &["--threads", "2"]);
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    for file in ["b0000.parquet", "b0001.parquet"] {
        let f = std::fs::File::open(out.join("branches").join(file)).expect(file);
        let reader = ParquetRecordBatchReaderBuilder::try_new(f).unwrap();
        let schema = reader.schema().clone();
        let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
        assert_eq!(names[..CONTRACT_COLUMNS.len()], CONTRACT_COLUMNS, "{file}");
        assert_eq!(names[CONTRACT_COLUMNS.len()..], ["message"]);
        for f in schema.fields() {
            assert!(
                f.metadata().get("description").is_some_and(|d| !d.is_empty()),
                "{} has no description",
                f.name()
            );
            assert!(f.metadata().contains_key("unit"), "{} has no unit", f.name());
        }
        let batches: Vec<_> = reader.build().unwrap().map(|b| b.unwrap()).collect();
        let rows: usize = batches.iter().map(|b| b.num_rows()).sum();
        assert!(rows >= 4, "{file}: {rows} rows");
        // The branch reaches the end of the range: its last point is labelled `end` at 1.08.
        use arrow_array::{Array, Float64Array, StringArray};
        let last = batches.last().unwrap();
        let n = last.num_rows() - 1;
        let col = |name: &str| last.column(schema.index_of(name).unwrap()).clone();
        let label = col("label");
        let label = label.as_any().downcast_ref::<StringArray>().unwrap();
        assert_eq!(label.value(n), "end");
        let omega = col("omega");
        let omega = omega.as_any().downcast_ref::<Float64Array>().unwrap();
        assert!((omega.value(n) - 1.08).abs() < 1e-9, "{}", omega.value(n));
        assert!((0..omega.len()).all(|i| (1.0 - 1e-12..=1.08 + 1e-12).contains(&omega.value(i))));
    }
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["format"], "facegear-continuation/1");
    assert!(m["engine"]["git_revision"].is_string() && m["engine"]["version"].is_string());
    assert!(m["sweep"]["text"].as_str().unwrap().contains("[continuation]"));
    assert!(m["resolved"]["params"]["zeta_m"].is_number());
    assert_eq!(m["resolved"]["solver"]["method"], "rk4");
    assert_eq!(m["resolved"]["continuation"]["backlash"].as_array().unwrap().len(), 2);
    assert_eq!(m["counts"]["families"], 2);
    assert!(!m["run"]["finished"].is_null());
    // Figures: one per family.
    let o = run(&["plot", out.to_str().unwrap(), "--format", "png", "--size", "800x650"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["branches-b2.8932.png", "branches-b2.5000.png", "two-parameter.png"] {
        let bytes = std::fs::read(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!(&bytes[1..4], b"PNG", "{f}");
    }
    // The two folds of each family joined across the two backlash values: two fold curves.
    let o = run(&["plot", out.to_str().unwrap(), "--format", "svg"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = std::fs::read_to_string(out.join("two-parameter.svg")).unwrap();
    assert!(svg.contains("fold (F)"), "no fold curve in the two-parameter figure");
    assert!(!svg.contains("period-doubling (PD)"), "no period doubling in this range");
}

#[test]
fn bad_continuation_input_exits_2_naming_the_key_and_writes_nothing() {
    let dir = scratch("continue-bad");
    let good = std::fs::read_to_string(data("continuation.toml")).unwrap();
    let cases = [
        ("step = 0.02", "step = 0.0", "continuation.step"),
        ("step = 0.02", "step = -0.1", "continuation.step"),
        ("start_omega = 1.0", "start_omega = 3.0", "continuation.start_omega"),
        // The start at ω_h = 1.0 is a period-1 orbit: not period 2.
        ("period = 1", "period = 2", "continuation.period"),
        ("switch = false", "swtich = false", "continuation.swtich"),
        ("method = \"rk4\"", "method = \"gear\"", "solver.method"),
    ];
    for (i, (from, to, key)) in cases.iter().enumerate() {
        assert!(good.contains(from), "{from}");
        let file = dir.join(format!("bad{i}.toml"));
        std::fs::write(&file, good.replace(from, to)).unwrap();
        let out = dir.join(format!("out{i}"));
        let o = run(&["continue", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{to}: {}", stderr(&o));
        assert!(stderr(&o).contains(key), "{to}: stderr does not name {key}: {}", stderr(&o));
        assert!(!out.exists(), "{to}: the output directory was created");
    }
}

#[test]
fn resumed_and_sharded_runs_give_the_rows_of_one_run() {
    let dir = scratch("continue-resume");
    let file = data("continuation.toml");
    let whole = dir.join("whole");
    continue_ok(&file, &whole, &["--threads", "1"]);
    let rows = branch_rows(&whole);
    assert!(rows.len() >= 8, "{} rows", rows.len());
    // Without --resume an existing dataset is refused.
    let o = run(&["continue", file.to_str().unwrap(), "--out", whole.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
    // A run killed after its first family (the second's file missing, a temp file left):
    // --resume runs only the missing family and gives the same rows.
    let killed = dir.join("killed");
    continue_ok(&file, &killed, &["--threads", "2"]);
    std::fs::remove_file(killed.join("branches/b0001.parquet")).unwrap();
    std::fs::write(killed.join("branches/.b0001.parquet.cont.tmp"), b"torn").unwrap();
    continue_ok(&file, &killed, &["--resume"]);
    assert!(branch_rows(&killed) == rows, "resumed rows differ from one run");
    assert!(!killed.join("branches/.b0001.parquet.cont.tmp").exists());
    // Two shards merged.
    let sharded = dir.join("sharded");
    for k in 0..2 {
        continue_ok(&file, &sharded, &["--shard", &format!("{k}/2")]);
        assert!(sharded.join(format!("shard-{k}-of-2/branches/b000{k}.parquet")).exists());
    }
    let merged = dir.join("merged");
    // An unfinished shard (its manifest not finished) is refused, with the `continue` command
    // that completes it; that command, run as printed, makes the merge go through.
    let manifest_1 = sharded.join("shard-1-of-2/manifest.json");
    let mut m1: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&manifest_1).unwrap()).unwrap();
    m1["run"]["finished"] = serde_json::Value::Null;
    std::fs::write(&manifest_1, serde_json::to_string_pretty(&m1).unwrap()).unwrap();
    let o = run(&["merge", sharded.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let want = format!(
        "`facegear continue {} --out {} --shard 1/2 --resume`",
        file.display(),
        sharded.display()
    );
    assert!(stderr(&o).contains(&want), "no `{want}` in: {}", stderr(&o));
    assert!(!stderr(&o).contains("facegear sweep"), "{}", stderr(&o));
    run_printed(&want);
    assert!(!merged.join("manifest.json").exists(), "the refused merge wrote a dataset");
    let o = run(&["merge", sharded.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(branch_rows(&merged) == rows, "merged shards differ from one run");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("manifest.json")).unwrap())
            .unwrap();
    assert_eq!(m["shard"]["merged"], true);
    assert_eq!(m["counts"]["families"], 2);
    // Resuming with a changed file is refused.
    let other = dir.join("other.toml");
    std::fs::write(
        &other,
        std::fs::read_to_string(&file).unwrap().replace("step = 0.02", "step = 0.03"),
    )
    .unwrap();
    let o =
        run(&["continue", other.to_str().unwrap(), "--out", whole.to_str().unwrap(), "--resume"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("fingerprint"), "{}", stderr(&o));
}

/// Runs a command line the binary printed, `` `facegear ARGS...` `` (no quoting: the test
/// paths have no spaces), asserting success.
fn run_printed(line: &str) {
    let args: Vec<&str> = line.trim_matches('`').split_whitespace().collect();
    assert_eq!(args.first(), Some(&"facegear"), "{line}");
    let o = run(&args[1..]);
    assert!(o.status.success(), "{line} failed ({:?}): {}", o.status.code(), stderr(&o));
}

/// Ctrl-C during `facegear continue` (the sweep's mechanism): no family starts after it, the
/// one in flight is written whole, the manifest stays unfinished, exit 130 with the exact
/// `continue ... --resume` command; no temp file is left and the lock is released; `merge`
/// refuses the unfinished dataset naming the same command; that command completes it to the
/// rows of an uninterrupted run.
#[test]
fn sigint_during_a_continuation_exits_130_and_resume_completes() {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let dir = scratch("continue-sigint");
    // Five families, one thread: the signal comes after the first is written.
    let text = std::fs::read_to_string(data("continuation.toml")).unwrap().replace(
        "backlash = [2.893238129686217, 2.5]",
        "backlash = [2.893238129686217, 2.5, 2.6, 2.7, 2.8]",
    );
    assert!(text.contains("2.6, 2.7"));
    let file = dir.join("five.toml");
    std::fs::write(&file, text).unwrap();
    let whole = dir.join("whole");
    continue_ok(&file, &whole, &["--threads", "2"]);
    let rows = branch_rows(&whole);
    let out = dir.join("out");
    let mut child = facegear()
        .args(["continue", file.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(["--threads", "1"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn facegear");
    let first = out.join("branches/b0000.parquet");
    let start = Instant::now();
    while !first.exists() && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(first.exists(), "no family was written");
    // SAFETY: kill(2) with a pid we spawned and own.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) }, 0);
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(!err.contains("panicked"), "{err}");
    if status.success() {
        eprintln!("note: the continuation finished before SIGINT arrived; the interrupt path was not exercised");
        assert!(branch_rows(&out) == rows, "the run SIGINT missed differs from one run");
        return;
    }
    assert_eq!(status.code(), Some(130), "exit code after SIGINT: {err}");
    let want = format!("facegear continue {} --out {} --resume", file.display(), out.display());
    let line = err
        .lines()
        .find(|l| l.contains("Resume with:"))
        .unwrap_or_else(|| panic!("no resume line: {err}"));
    assert!(line.ends_with(&want), "{line}");
    let files: Vec<String> = std::fs::read_dir(out.join("branches"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(files.iter().all(|f| f.ends_with(".parquet") && !f.starts_with('.')), "{files:?}");
    assert!(!files.is_empty(), "{files:?}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert!(m["run"]["finished"].is_null(), "{m:#}");
    assert_eq!(m["counts"]["families"].as_u64(), Some(files.len() as u64));
    match std::fs::read_to_string(out.join(".lock")) {
        Ok(text) => assert_eq!(text, "", "the lock is released"),
        Err(e) => assert_eq!(e.kind(), std::io::ErrorKind::NotFound, "{e}"),
    }
    // merge refuses the unfinished dataset and names the same command.
    let merged = dir.join("merged");
    let o = run(&["merge", out.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains(&format!("`{want}`")), "no `{want}` in: {}", stderr(&o));
    run_printed(&want);
    assert!(branch_rows(&out) == rows, "resumed rows differ from one run");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert!(!m["run"]["finished"].is_null());
    assert_eq!(m["counts"]["families"], 5);
}
