//! `facegear continue`, and `plot` / `merge` / `report` of its datasets, end to end: the
//! contract's columns with their metadata, the two-parameter curve table, bad input refused with
//! exit 2 naming the key before anything is written, rows that do not depend on threads, shards
//! or resuming, stable branch points that are the brute-force sweep's periodic points with its
//! multipliers, and the curves drawn over a sweep's regime map.

use std::collections::BTreeMap;
use std::path::Path;

use crate::common::{data, facegear, run, scratch, stderr, sweep_ok, table_rows};

/// One cell of a Parquet table read by [`read_table`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Cell {
    F(f64),
    U(u64),
    S(String),
    B(bool),
    Null,
}

impl Cell {
    pub(crate) fn f(&self) -> f64 {
        match self {
            Cell::F(v) => *v,
            c => panic!("not f64: {c:?}"),
        }
    }
    pub(crate) fn u(&self) -> u64 {
        match self {
            Cell::U(v) => *v,
            c => panic!("not an integer: {c:?}"),
        }
    }
    pub(crate) fn s(&self) -> Option<&str> {
        match self {
            Cell::S(v) => Some(v),
            _ => None,
        }
    }
}

pub(crate) type Row = BTreeMap<String, Cell>;

/// Every row of the Parquet file `path`, or of every Parquet file of the directory `path`, by
/// column name. `described`: assert that every field has a non-empty description.
pub(crate) fn read_table(path: &Path, described: bool) -> Vec<Row> {
    use arrow_array::{Array, BooleanArray, Float64Array, StringArray, UInt32Array, UInt64Array};
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let mut files: Vec<std::path::PathBuf> = if path.is_dir() {
        std::fs::read_dir(path)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
            .collect()
    } else {
        vec![path.to_owned()]
    };
    files.sort();
    let mut rows = Vec::new();
    for f in files {
        let reader =
            ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(&f).unwrap()).unwrap();
        for field in reader.schema().fields().iter().filter(|_| described) {
            assert!(
                field.metadata().get("description").is_some_and(|d| !d.is_empty()),
                "{}: {} has no description",
                f.display(),
                field.name()
            );
        }
        for batch in reader.build().unwrap() {
            let batch = batch.unwrap();
            let schema = batch.schema();
            for i in 0..batch.num_rows() {
                let mut row = Row::new();
                for (c, field) in schema.fields().iter().enumerate() {
                    let col = batch.column(c);
                    let any = col.as_any();
                    let v = if col.is_null(i) {
                        Cell::Null
                    } else if let Some(a) = any.downcast_ref::<Float64Array>() {
                        Cell::F(a.value(i))
                    } else if let Some(a) = any.downcast_ref::<UInt64Array>() {
                        Cell::U(a.value(i))
                    } else if let Some(a) = any.downcast_ref::<UInt32Array>() {
                        Cell::U(u64::from(a.value(i)))
                    } else if let Some(a) = any.downcast_ref::<StringArray>() {
                        Cell::S(a.value(i).to_string())
                    } else if let Some(a) = any.downcast_ref::<BooleanArray>() {
                        Cell::B(a.value(i))
                    } else {
                        panic!("unexpected column type {:?} of {}", field.data_type(), field.name())
                    };
                    row.insert(field.name().clone(), v);
                }
                rows.push(row);
            }
        }
    }
    rows
}

/// docs/reference/datasets.md "A continuation dataset": the columns of `branches/*.parquet`, in
/// order (then `message`,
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
    // The curve table: the two folds of each family, one curve each over the two b values,
    // every point a fold row of its family's branches.
    let curves = read_table(&out.join("two_parameter.parquet"), true);
    let names: Vec<&str> = curves[0].keys().map(String::as_str).collect();
    for c in ["curve", "label", "period", "point", "omega", "backlash", "branch", "branch_point"] {
        assert!(names.contains(&c), "no column {c} in {names:?}");
    }
    let branches = read_table(&out.join("branches"), true);
    let mut by_curve: BTreeMap<u64, Vec<&Row>> = BTreeMap::new();
    for r in &curves {
        assert_eq!(r["label"].s(), Some("fold"), "{r:?}");
        by_curve.entry(r["curve"].u()).or_default().push(r);
        let source = branches
            .iter()
            .find(|b| {
                b["backlash"] == r["backlash"]
                    && b["branch"] == r["branch"]
                    && b["point"] == r["branch_point"]
            })
            .unwrap_or_else(|| panic!("no branch point for {r:?}"));
        assert_eq!((source["label"].s(), &source["omega"]), (Some("fold"), &r["omega"]));
        assert_eq!(source["mu_re"], r["mu_re"]);
    }
    assert_eq!(by_curve.len(), 2, "{curves:?}");
    for pts in by_curve.values() {
        let b: Vec<f64> = pts.iter().map(|r| r["backlash"].f()).collect();
        assert_eq!(b, [2.5, 2.893238129686217], "{pts:?}");
    }
    // The curves over a sweep's ω_h × b regime maps (up and down), cells and legend included.
    let sweep = dir.join("sweep");
    sweep_ok(&data("small.toml"), &sweep, &[]);
    let o = run(&[
        "plot",
        sweep.to_str().unwrap(),
        "--branches",
        out.to_str().unwrap(),
        "--format",
        "svg",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for d in ["up", "down"] {
        let f = sweep.join(format!("two-parameter-over-map-{d}.svg"));
        let svg = std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        for want in ["fold (F)", "period-1", "with the two-parameter curves of 2 families"] {
            assert!(svg.contains(want), "{} lacks {want:?}", f.display());
        }
    }
    // The report: self-contained, with the families, special points, curves and figures.
    let o = run(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let folds = branches.iter().filter(|b| b["label"].s() == Some("fold")).count();
    let specials = branches.iter().filter(|b| b["label"] != Cell::Null).count();
    for want in [
        "continuation report".to_string(),
        "2 of 2 families written".into(),
        format!("Special points ({specials})"),
        "Two-parameter curves (2, two_parameter.parquet)".into(),
        "<figure id=\"branches-b2.8932\"><svg".into(),
        "<figure id=\"two-parameter\"><svg".into(),
        "step_min".into(),
        "[continuation]".into(),
    ] {
        assert!(html.contains(&want), "report lacks {want:?}");
    }
    assert_eq!(html.matches("<td>fold</td>").count(), folds + 2, "fold rows and curves");
    for bad in ["src=\"http", "href=\"http", "<script", "@import", "url("] {
        assert!(!html.contains(bad), "report contains {bad:?}");
    }
    // It renders, inked and in colour, without console messages (the sweep report's check).
    let (shot, err) = crate::figures::screenshot(&out.join("report.html"), &dir);
    let (inked, colourful) = crate::figures::ink(&shot);
    assert!(inked > 0.02 && colourful, "blank report rendering ({inked}):\n{err}");
    let console: Vec<&str> = err.lines().filter(|l| l.contains("CONSOLE")).collect();
    assert!(console.is_empty(), "console messages: {console:?}");
}

/// The check of a continuation against brute force: at the ω_h of stable branch
/// points, an independent sweep with the same solver settles on the branch's orbit — its
/// section point equals the branch point to 1e-6 of the orbit's λ extent — and its critical
/// Floquet multiplier equals the branch's to 1e-6.
#[test]
fn stable_branch_points_are_the_sweeps_periodic_points_with_its_multipliers() {
    let dir = scratch("continue-vs-sweep");
    let text = std::fs::read_to_string(data("continuation.toml"))
        .unwrap()
        .replace("backlash = [2.893238129686217, 2.5]", "backlash = [2.893238129686217]");
    assert!(text.contains("backlash = [2.893238129686217]\n"));
    let file = dir.join("one.toml");
    std::fs::write(&file, &text).unwrap();
    let cont = dir.join("cont");
    continue_ok(&file, &cont, &[]);
    let branch = read_table(&cont.join("branches"), true);
    // Stable points past the folds near 1.0058 (where the branch is the only orbit), unlabelled.
    let stable: Vec<&Row> = branch
        .iter()
        .filter(|r| r["stable"] == Cell::B(true) && r["label"] == Cell::Null)
        .filter(|r| r["omega"].f() > 1.02)
        .collect();
    assert!(stable.len() >= 4, "{} stable points past 1.02", stable.len());
    let picked: Vec<&Row> = (0..4).map(|k| stable[k * (stable.len() - 1) / 3]).collect();
    let omegas: Vec<String> = picked.iter().map(|r| format!("{:?}", r["omega"].f())).collect();
    let sweep_file = dir.join("at-points.toml");
    std::fs::write(
        &sweep_file,
        format!(
            "name = \"at-branch-points\"\n[grid]\nomega = [{}]\nbacklash = [2.893238129686217]\n\
             direction = \"independent\"\n[solver]\nmethod = \"rk4\"\nsteps_per_period = 128\n\
             [analysis]\ntransient_periods = 200\nrecord_periods = 16\n[output]\nstates = \"all\"\n",
            omegas.join(", ")
        ),
    )
    .unwrap();
    let sweep = dir.join("sweep");
    sweep_ok(&sweep_file, &sweep, &[]);
    let summary = read_table(&sweep.join("summary"), true);
    let points = read_table(&sweep.join("points"), false);
    assert_eq!(summary.len(), 4);
    let states = ["y1", "z1", "y2", "z2", "x2", "lam", "dy1", "dz1", "dy2", "dz2", "dx2", "dlam"];
    for b in &picked {
        let w = b["omega"].f();
        let job = summary.iter().find(|r| r["omega"].f() == w).expect("a job at the point");
        assert_eq!(job["class"].s(), Some("period-1"), "{job:?}");
        let extent = b["lam_pp"].f();
        let pts: Vec<&Row> = points.iter().filter(|p| p["job_id"] == job["job_id"]).collect();
        assert_eq!(pts.len(), 16);
        for p in pts {
            for s in states {
                let d = (p[s].f() - b[s].f()).abs();
                assert!(d <= 1e-6 * extent, "omega {w}: {s} differs by {d:e} (extent {extent})");
            }
        }
        let (re, im) = (job["mu_re"].f(), job["mu_im"].f());
        let (bre, bim) = (b["mu_re"].f(), b["mu_im"].f());
        // A complex pair's member may be either conjugate.
        let d = (re - bre).hypot(im.abs() - bim.abs());
        assert!(d <= 1e-6, "omega {w}: multiplier {re}{im:+}i against the branch's {bre}{bim:+}i");
    }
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
        ("method = \"rk4\"", "method = \"dp5\"", "solver.method"),
        // Three families, one of them twice: refused as `[grid]` refuses it.
        (
            "backlash = [2.893238129686217, 2.5]",
            "backlash = [2.0, 1.0, 2.0]",
            "continuation.backlash",
        ),
        // Keys a continuation has no use for, once silently ignored.
        ("[solver]", "[grid]\nbacklash = [1.0, 2.0]\n[solver]", "grid.backlash"),
        ("[analysis]\n", "[analysis]\ninitial_states = 4\n", "analysis.initial_states"),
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
    let pid = child.id() as libc::pid_t;
    let kill = |sig| assert_eq!(unsafe { libc::kill(pid, sig) }, 0);
    // Frozen (SIGSTOP) and proven mid-run before SIGINT: not exited (a stopped process cannot
    // exit), fewer than the five families written. The signal then lands mid-run on any machine.
    kill(libc::SIGSTOP);
    assert!(child.try_wait().unwrap().is_none(), "the continuation finished before SIGINT");
    let written = std::fs::read_dir(out.join("branches"))
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".parquet"))
        .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
        .count();
    assert!(written < 5, "all five families were written before SIGINT");
    kill(libc::SIGINT);
    kill(libc::SIGCONT);
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(!err.contains("panicked"), "{err}");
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
    assert!(!files.is_empty() && files.len() < 5, "a partial dataset: {files:?}");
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

/// Issue 16: the face gear at b = 1.0 loses stability near ω_h = 1.608 by a complex pair
/// leaving the unit circle (the brute-force up-sweep turns quasi-periodic between 1.605 and
/// 1.610; b = 2.893 has it at 1.60835). The nearest-pair test `|μ| − 1` missed it here: one
/// step spanned the crossing and the place near 1.64 where the pair nearest the circle changes
/// (one pair outside at 1 + d, another inside at 1 − d), so it had the same sign at both ends,
/// and it reported that change as a Neimark–Sacker point where the range was stepped finely.
/// Exactly one Neimark–Sacker point in the range, at a multiplier of modulus 1, stable before it
/// and unstable after.
#[test]
fn the_neimark_sacker_point_at_b_1_is_found_and_no_spurious_one() {
    let dir = scratch("continue-ns");
    let out = dir.join("out");
    continue_ok(&data("continuation-ns.toml"), &out, &[]);
    let rows = read_table(&out.join("branches"), true);
    let ns: Vec<&Row> = rows.iter().filter(|r| r["label"].s() == Some("neimark-sacker")).collect();
    let at: Vec<f64> = ns.iter().map(|r| r["omega"].f()).collect();
    assert_eq!(ns.len(), 1, "Neimark-Sacker points at {at:?}");
    let w = at[0];
    assert!((w - 1.6083).abs() < 2e-3, "Neimark-Sacker point at {w}");
    let (re, im) = (ns[0]["mu_re"].f(), ns[0]["mu_im"].f());
    assert!((ns[0]["mu_abs"].f() - 1.0).abs() < 1e-6 && im.abs() > 0.1, "μ = {re}{im:+}i");
    for r in rows.iter().filter(|r| r["label"] == Cell::Null) {
        assert_eq!(r["stable"], Cell::B(r["omega"].f() < w), "{r:?}");
    }
}

/// The rows of every family of a continuation dataset, by backlash value then branch, in order.
fn branches_by_family(dir: &Path) -> BTreeMap<(u64, u64), Vec<Row>> {
    let mut out: BTreeMap<(u64, u64), Vec<Row>> = BTreeMap::new();
    for r in read_table(&dir.join("branches"), true) {
        out.entry((r["backlash"].f().to_bits(), r["branch"].u())).or_default().push(r);
    }
    out
}

/// The four grazing test functions of a row: λ_min ∓ b, λ_max ∓ b.
fn graze(r: &Row) -> [f64; 4] {
    let b = r["backlash"].f();
    let (lo, hi) = (r["lam_min"].f(), r["lam_max"].f());
    [lo - b, lo + b, hi - b, hi + b]
}

/// Every sign change of a grazing test function between two neighbouring points of a branch is
/// a located `grazing` point between them — where λ_min or λ_max is ±b to 1e-7 — or an
/// `unresolved` one. Over 0.50–0.60 at b = 2 the first grazing (λ_min − b from +0.0133 at
/// 0.5232 to −0.0097 at 0.5276) was dropped without a word: a trial of its search failed to
/// correct and the search `continue`d. At b = 3 (the same orbits shifted by the b difference)
/// the same three grazings at the same ω_h, and the two-parameter table joins each with
/// itself only (three vertical curves, no spurious one).
#[test]
fn every_grazing_sign_change_is_located_with_the_extreme_on_the_surface() {
    let dir = scratch("continue-grazing");
    let out = dir.join("out");
    continue_ok(&data("continuation-grazing.toml"), &out, &[]);
    let mut located: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
    for ((b, _), rows) in branches_by_family(&out) {
        for w in rows.windows(2) {
            let marked = |r: &Row| matches!(r["label"].s(), Some("grazing" | "unresolved"));
            if marked(&w[0]) || marked(&w[1]) {
                continue;
            }
            let (g0, g1) = (graze(&w[0]), graze(&w[1]));
            for i in 0..4 {
                assert!(
                    g0[i] * g1[i] >= 0.0,
                    "b = {}: grazing function {i} changes sign between {} and {} unlabelled",
                    f64::from_bits(b),
                    w[0]["omega"].f(),
                    w[1]["omega"].f()
                );
            }
        }
        for r in rows.iter().filter(|r| r["label"].s() == Some("grazing")) {
            let off = graze(r).iter().map(|v| v.abs()).fold(f64::INFINITY, f64::min);
            assert!(off <= 1e-7, "grazing at {} is {off:e} off the surface: {r:?}", r["omega"].f());
            located.entry(b).or_default().push(r["omega"].f());
        }
        assert!(rows.iter().all(|r| r["label"].s() != Some("unresolved")), "{rows:?}");
    }
    let want = [0.52588, 0.55542, 0.58303];
    assert_eq!(located.len(), 2, "{located:?}");
    for ws in located.values() {
        assert_eq!(ws.len(), 3, "{located:?}");
        for (w, e) in ws.iter().zip(want) {
            assert!((w - e).abs() < 1e-5, "{ws:?}");
        }
    }
    let curves = read_table(&out.join("two_parameter.parquet"), true);
    let mut by_curve: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
    for r in curves.iter().filter(|r| r["label"].s() == Some("grazing")) {
        by_curve.entry(r["curve"].u()).or_default().push(r["omega"].f());
    }
    assert_eq!(by_curve.len(), 3, "{by_curve:?}");
    for ws in by_curve.values() {
        assert!(ws.len() == 2 && (ws[0] - ws[1]).abs() < 1e-6, "{by_curve:?}");
    }
}

/// A `period = 2` continuation from the period-2 orbit at ω_h 1.22: each special point once.
/// Going down the branch reaches the period-1 doubling at 1.1577264 and turns there; it used
/// to go on along the other section point of the same orbits and report everything twice
/// (fold 7, neimark-sacker 4, period-doubling 4 over 1.15–1.25) and to label the turn `fold`.
/// Now it ends there, "rejoined", and the folds, doublings and Neimark–Sacker points are the
/// three, two and two of the hysteresis window, each carrying its own critical multiplier
/// (+1, −1, the pair on the circle).
#[test]
fn a_period_2_continuation_reports_each_special_point_once() {
    let dir = scratch("continue-period2");
    let out = dir.join("out");
    continue_ok(&data("continuation-period2.toml"), &out, &[]);
    let rows = read_table(&out.join("branches"), true);
    let two: Vec<&Row> = rows.iter().filter(|r| r["period"].u() == 2).collect();
    let at = |label: &str| -> Vec<f64> {
        let mut w: Vec<f64> =
            two.iter().filter(|r| r["label"].s() == Some(label)).map(|r| r["omega"].f()).collect();
        w.sort_by(f64::total_cmp);
        w
    };
    let (folds, pds, ns) = (at("fold"), at("period-doubling"), at("neimark-sacker"));
    let near = |got: &[f64], want: &[f64]| {
        got.len() == want.len() && got.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-5)
    };
    assert!(near(&folds, &[1.157332, 1.179479, 1.207390]), "folds {folds:?}");
    assert!(near(&pds, &[1.179881, 1.188908]), "period doublings {pds:?}");
    assert!(near(&ns, &[1.201272, 1.205152]), "Neimark-Sacker {ns:?}");
    let rejoined: Vec<&&Row> = two
        .iter()
        .filter(|r| r["message"].s().is_some_and(|m| m.starts_with("rejoined a period-1 branch")))
        .collect();
    assert_eq!(rejoined.len(), 1, "{rejoined:?}");
    assert_eq!(rejoined[0]["label"].s(), Some("end"));
    assert!((rejoined[0]["omega"].f() - 1.1577264).abs() < 1e-6, "{:?}", rejoined[0]);
    for r in &rows {
        let (re, im) = (r["mu_re"].f(), r["mu_im"].f());
        let d = match r["label"].s() {
            Some("fold") => (re - 1.0).hypot(im),
            Some("period-doubling") => (re + 1.0).hypot(im),
            Some("neimark-sacker") => {
                assert!(im > 0.1, "{r:?}");
                (r["mu_abs"].f() - 1.0).abs()
            }
            _ => 0.0,
        };
        assert!(d < 1e-5, "{:?} at {}: multiplier {re}{im:+}i", r["label"], r["omega"].f());
    }
}

/// `[output] states` chooses the section states the branches table stores (all 12 without it;
/// it was ignored), and a run of one backlash value writes no two-parameter table (it wrote
/// one-point "curves").
#[test]
fn output_states_are_stored_and_one_family_writes_no_curves() {
    let dir = scratch("continue-states");
    let text = std::fs::read_to_string(data("continuation.toml"))
        .unwrap()
        .replace("backlash = [2.893238129686217, 2.5]", "backlash = [2.893238129686217]");
    let file = dir.join("one.toml");
    std::fs::write(&file, format!("{text}\n[output]\nstates = [\"y1\", \"dlam\"]\n")).unwrap();
    let out = dir.join("out");
    continue_ok(&file, &out, &[]);
    let rows = read_table(&out.join("branches"), true);
    let names: Vec<&str> = rows[0].keys().map(String::as_str).collect();
    for s in ["lam", "z1", "y2", "z2", "x2", "dy1", "dz1", "dy2", "dz2", "dx2"] {
        assert!(!names.contains(&s), "{s} stored: {names:?}");
    }
    assert!(names.contains(&"y1") && names.contains(&"dlam"), "{names:?}");
    assert!(!out.join("two_parameter.parquet").exists(), "one family wrote curves");
    // No lam stored: the figure draws the first stored state and says so.
    let o = run(&["plot", out.to_str().unwrap(), "--format", "svg"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("stores no lam; drawing y1"), "{}", stderr(&o));
    assert!(out.join("branches.svg").exists());
    assert!(!out.join("two-parameter.svg").exists());
}
