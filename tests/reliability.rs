//! Reliability (issue 6): bad input, crashes, a full disk, concurrency, blow-ups and signals,
//! each through the `facegear` binary. RELIABILITY.md maps every promise to the test here that
//! proves it. Sweeps are tiny (RK4 at 64 steps per period, 20 + 16 periods) so that the whole
//! module runs in well under a minute on two cores.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt32Type, UInt64Type};
use arrow_array::{Array, RecordBatch};
use arrow_schema::DataType;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::common::{cannot_check, facegear, repo, scratch, stderr, SplitMix64};

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// The solver and analysis settings of every sweep here: cheap but real jobs.
/// A fixed 20-period transient (`max_transient_periods` = `transient_periods`): these tests are
/// about I/O and statuses, and their row counts and budgets assume the fixed length.
const TINY: &str = "[solver]\nmethod = \"rk4\"\nsteps_per_period = 64\n[analysis]\ntransient_periods = 20\nmax_transient_periods = 20\nrecord_periods = 16\n";

/// A tiny sweep file's text: `grid` is the body of its `[grid]` table, `extra` more tables.
fn sweep_text(name: &str, grid: &str, extra: &str) -> String {
    format!("name = \"{name}\"\n[grid]\n{grid}\n{TINY}{extra}")
}

/// Writes `text` to `dir/name` and returns the path.
fn write_file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write file");
    p
}

/// The sweep interrupted, killed and resumed below: 256 independent one-job units (the writer
/// commits every 64 units, so an uninterrupted run makes about four commits).
fn long_sweep(dir: &Path) -> PathBuf {
    let text = sweep_text(
        "reliability-long",
        "omega = { start = 0.6, stop = 2.4, count = 128 }\nbacklash = [1.0, 2.893238129686217]\ndirection = \"independent\"",
        "[plan]\nchunk_size = 1\n",
    );
    write_file(dir, "long.toml", &text)
}

/// Runs `facegear sweep FILE --out OUT ARGS...` to completion.
fn sweep(file: &Path, out: &Path, args: &[&str]) -> Output {
    sweep_cmd(file, out, args).output().expect("spawn facegear")
}

fn sweep_cmd(file: &Path, out: &Path, args: &[&str]) -> Command {
    let mut c = facegear();
    c.arg("sweep").arg(file).arg("--out").arg(out).args(args);
    c
}

/// Starts a sweep in the background (stdout/stderr piped).
fn spawn_sweep(file: &Path, out: &Path, args: &[&str]) -> Child {
    sweep_cmd(file, out, args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn facegear")
}

fn assert_success(o: &Output, what: &str) {
    assert!(o.status.success(), "{what} failed ({:?}): {}", o.status, stderr(o));
    assert!(!stderr(o).contains("panicked"), "{what} panicked: {}", stderr(o));
}

/// Sends `sig` to `child`.
fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) with a pid we spawned and own.
    let r = unsafe { libc::kill(child.id() as libc::pid_t, sig) };
    assert_eq!(r, 0, "kill({}, {sig})", child.id());
}

/// Waits for `cond` (polling every millisecond) until `limit`; true if it became true. Not a
/// timed assertion: the limit only keeps a broken run from hanging the test.
fn wait_for(limit: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < limit {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    cond()
}

/// The committed summary part files of a dataset directory.
fn summary_parts(dir: &Path) -> Vec<PathBuf> {
    parts(&dir.join("summary"))
}

fn parts(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
                .filter(|p| !p.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.')))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// One cell as canonical text (floats by their bits, so NaN equals NaN and -0 differs from 0).
fn cell(col: &dyn Array, i: usize) -> String {
    if col.is_null(i) {
        return "null".into();
    }
    match col.data_type() {
        DataType::UInt64 => col.as_primitive::<UInt64Type>().value(i).to_string(),
        DataType::UInt32 => col.as_primitive::<UInt32Type>().value(i).to_string(),
        DataType::Float64 => {
            format!("{:016x}", col.as_primitive::<Float64Type>().value(i).to_bits())
        }
        DataType::Utf8 => format!("{:?}", col.as_string::<i32>().value(i)),
        DataType::Boolean => col.as_boolean().value(i).to_string(),
        other => panic!("unexpected column type {other}"),
    }
}

/// All rows of the part files in `dir`, each as "col=value;..." with the columns sorted by name
/// and `skip` left out, sorted.
fn rows_of(dir: &Path, skip: &[&str]) -> Vec<String> {
    let mut rows = Vec::new();
    for part in parts(dir) {
        let file = File::open(&part).expect("open part");
        let reader = ParquetRecordBatchReaderBuilder::try_new(file)
            .unwrap_or_else(|e| panic!("{} is not Parquet: {e}", part.display()))
            .build()
            .expect("reader");
        for batch in reader {
            let batch: RecordBatch = batch.expect("batch");
            let schema = batch.schema();
            let mut cols: Vec<(String, usize)> = schema
                .fields()
                .iter()
                .enumerate()
                .filter(|(_, f)| !skip.contains(&f.name().as_str()))
                .map(|(i, f)| (f.name().clone(), i))
                .collect();
            cols.sort();
            for r in 0..batch.num_rows() {
                let row: Vec<String> = cols
                    .iter()
                    .map(|(n, i)| format!("{n}={}", cell(batch.column(*i).as_ref(), r)))
                    .collect();
                rows.push(row.join(";"));
            }
        }
    }
    rows.sort();
    rows
}

/// A dataset's content: every summary column except `wall_ms`, and every points row.
#[derive(Debug, PartialEq)]
struct Digest {
    summary: Vec<String>,
    points: Vec<String>,
}

fn digest(dir: &Path) -> Digest {
    Digest {
        summary: rows_of(&dir.join("summary"), &["wall_ms"]),
        points: rows_of(&dir.join("points"), &[]),
    }
}

/// Asserts `dir` holds exactly the rows of `want` (and says how it differs).
fn assert_same_rows(dir: &Path, want: &Digest, what: &str) {
    let got = digest(dir);
    assert_eq!(got.summary.len(), want.summary.len(), "{what}: summary row count");
    assert_eq!(got.points.len(), want.points.len(), "{what}: points row count");
    for (a, b) in got.summary.iter().zip(&want.summary) {
        assert_eq!(a, b, "{what}: summary rows differ");
    }
    assert!(got.points == want.points, "{what}: points rows differ");
}

/// The uninterrupted run of [`long_sweep`], computed once for all tests that compare to it.
fn long_reference() -> &'static Digest {
    &long_reference_timed().0
}

/// The uninterrupted reference run of [`long_sweep`] and its wall time (kill moments are drawn
/// as fractions of it, so the soak kills runs however fast the machine is).
fn long_reference_timed() -> &'static (Digest, Duration) {
    static REF: OnceLock<(Digest, Duration)> = OnceLock::new();
    REF.get_or_init(|| {
        let dir = scratch("long-reference");
        let file = long_sweep(&dir);
        let out = dir.join("out");
        let started = std::time::Instant::now();
        let o = sweep(&file, &out, &["--threads", "2"]);
        let wall = started.elapsed();
        assert_success(&o, "the uninterrupted reference sweep");
        let d = digest(&out);
        assert_eq!(d.summary.len(), 256);
        assert_eq!(d.points.len(), 256 * 16);
        assert!(
            d.summary.iter().all(|r| r.contains("status=\"ok\"")),
            "the reference rows are all ok"
        );
        (d, wall)
    })
}

/// Every file below `dir` with its bytes (for "unchanged" checks).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut map = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else { continue };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                map.insert(p.clone(), std::fs::read(&p).unwrap_or_default());
            }
        }
    }
    map
}

// ---------------------------------------------------------------------------------------------
// Bad input: the corpus in tests/data/bad/
// ---------------------------------------------------------------------------------------------

/// The header directives of one corpus file (its leading `# key: value` comment lines).
#[derive(Debug, Default)]
struct Case {
    expect: Vec<String>,
    args: Vec<String>,
    out: Option<String>,
    setup: Option<String>,
}

fn parse_case(text: &str) -> Case {
    let mut c = Case::default();
    for line in text.lines() {
        let Some(rest) = line.strip_prefix('#') else { break };
        let Some((key, value)) = rest.split_once(':') else { continue };
        let value = value.trim();
        match key.trim() {
            "expect" => c.expect.push(value.to_string()),
            "args" => c.args.extend(value.split_whitespace().map(str::to_string)),
            "out" => c.out = Some(value.to_string()),
            "setup" => c.setup = Some(value.to_string()),
            _ => {}
        }
    }
    c
}

/// A read-only tmpfs mounted at a directory while the value lives (root only).
struct Mount(PathBuf);

impl Mount {
    fn tmpfs(dir: &Path, options: &str) -> Result<Mount, String> {
        std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
        let o = Command::new("mount")
            .args(["-t", "tmpfs", "-o", options, "tmpfs"])
            .arg(dir)
            .output()
            .map_err(|e| format!("cannot run mount: {e}"))?;
        if o.status.success() {
            Ok(Mount(dir.to_path_buf()))
        } else {
            Err(format!(
                "mount -t tmpfs -o {options} failed: {}",
                String::from_utf8_lossy(&o.stderr).trim()
            ))
        }
    }
}

impl Drop for Mount {
    fn drop(&mut self) {
        let ok = Command::new("umount").arg(&self.0).status().is_ok_and(|s| s.success());
        if !ok {
            let _ = Command::new("umount").arg("-l").arg(&self.0).status();
        }
    }
}

/// Whether this process can write into a directory with mode 0555 (root can).
fn writes_ignore_permissions(scratch: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    let d = scratch.join("perm-probe");
    let _ = std::fs::create_dir_all(&d);
    let _ = std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o555));
    let can = std::fs::write(d.join("x"), b"x").is_ok();
    let _ = std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o755));
    let _ = std::fs::remove_dir_all(&d);
    can
}

/// Every file in tests/data/bad/*.toml: exit 2, its expected fragments in stderr, one clear
/// message (no panic, no backtrace), and no output directory created or changed.
#[test]
fn every_bad_input_is_refused_with_exit_2_naming_the_key() {
    use std::os::unix::fs::PermissionsExt;
    let corpus = repo().join("tests/data/bad");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&corpus)
        .expect("tests/data/bad")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 30, "the corpus has {} files", files.len());
    let root = scratch("bad-corpus");
    let mut failures = Vec::new();
    let mut mounts = Vec::new();
    for file in &files {
        let name = file.file_stem().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(file).expect("read corpus file");
        let case = parse_case(&text);
        assert!(!case.expect.is_empty(), "{name}: no `# expect:` line");
        let work = root.join(&name);
        std::fs::create_dir_all(&work).unwrap();
        let out = match case.out.as_deref() {
            None => work.join("out"),
            Some("under-a-file") => {
                write_file(&work, "a-file", "not a directory");
                work.join("a-file/out")
            }
            Some("read-only") => {
                let ro = work.join("ro");
                std::fs::create_dir_all(&ro).unwrap();
                if writes_ignore_permissions(&root) {
                    match Mount::tmpfs(&ro, "ro,size=1m") {
                        Ok(m) => mounts.push(m),
                        Err(e) => {
                            let why = format!("{name}: running as root and {e}");
                            cannot_check(
                                "every_bad_input_is_refused_with_exit_2_naming_the_key",
                                &why,
                            );
                            continue;
                        }
                    }
                } else {
                    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
                }
                ro.join("out")
            }
            Some(other) => panic!("{name}: unknown `# out: {other}`"),
        };
        let before = match case.setup.as_deref() {
            None => None,
            Some(setup) => {
                let source = match setup {
                    "dataset-of-this-plan" => file.clone(),
                    "dataset-of-another-plan" => {
                        write_file(&work, "other.toml", &sweep_text("other", "omega = [1.1]", ""))
                    }
                    other => panic!("{name}: unknown `# setup: {other}`"),
                };
                let o = sweep(&source, &out, &[]);
                assert_success(&o, &format!("{name}: setting up the existing dataset"));
                Some(snapshot(&out))
            }
        };
        let mut args: Vec<&str> = vec!["sweep"];
        let file_arg = file.to_string_lossy().into_owned();
        args.push(&file_arg);
        let out_arg = out.to_string_lossy().into_owned();
        args.extend(["--out", &out_arg]);
        args.extend(case.args.iter().map(String::as_str));
        let o = facegear()
            .args(&args)
            .env_remove("SLURM_ARRAY_TASK_ID")
            .env_remove("JOB_COMPLETION_INDEX")
            .output()
            .unwrap();
        let err = stderr(&o);
        let mut problems = Vec::new();
        if o.status.code() != Some(2) {
            problems.push(format!("exit {:?}, want 2", o.status.code()));
        }
        for frag in &case.expect {
            if !err.contains(frag.as_str()) {
                problems.push(format!("stderr lacks {frag:?}"));
            }
        }
        if err.contains("panicked") || err.contains("RUST_BACKTRACE") {
            problems.push("it panicked".into());
        }
        if err.matches("(os error").count() > 1 {
            problems.push("the message repeats its cause".into());
        }
        if !o.stdout.is_empty() {
            problems.push("it printed on stdout".into());
        }
        // One clear message: clap's usage errors are one `error:` line plus usage; ours are
        // exactly one `facegear: error:` line.
        let error_lines = err.lines().filter(|l| l.contains("error:")).count();
        if error_lines != 1 {
            problems.push(format!("{error_lines} error lines, want 1"));
        }
        match &before {
            None if out.exists() => problems.push(format!("{} was created", out.display())),
            Some(b) if snapshot(&out) != *b => {
                problems.push("the existing dataset was changed".into())
            }
            _ => {}
        }
        if !problems.is_empty() {
            failures.push(format!("{name}: {} — stderr: {}", problems.join("; "), err.trim()));
        }
    }
    drop(mounts);
    assert!(
        failures.is_empty(),
        "{} of {} corpus files misbehave:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}

/// The fuzz regression corpus (tests/data/fuzz/, provenance in its README): every file but the
/// README. Fails when the directory is missing or thin, so the corpus can never silently vanish.
fn fuzz_corpus() -> Vec<PathBuf> {
    let dir = repo().join("tests/data/fuzz");
    let rd = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("the fuzz regression corpus {} is missing: {e}", dir.display()));
    let mut files: Vec<PathBuf> = rd
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.file_name().is_none_or(|n| n != "README.md"))
        .collect();
    files.sort();
    // 42 files were committed with the corpus: fewer means some were lost.
    assert!(files.len() >= 42, "the fuzz corpus {} has {} inputs", dir.display(), files.len());
    files
}

/// The fuzz target's checks (fuzz/fuzz_targets/parse.rs) as an ordinary test: every regression
/// input of tests/data/fuzz/ (which must exist), every bad-corpus file and every shipped sweep,
/// parsed as a sweep (with its estimate, units and shards), a continuation file, TOML/JSON
/// parameters and a `--shard` string, without a panic.
#[test]
fn fuzz_regression_inputs_parse_without_panicking() {
    use facegear_planner::{
        continuation_from_str, param_set_from_str, params_from_str, parse_shard, plan_from_str,
        Format,
    };
    let mut inputs = fuzz_corpus();
    for dir in ["tests/data/bad", "tests/data/bad/params", "sweeps"] {
        let rd = std::fs::read_dir(repo().join(dir)).unwrap_or_else(|e| panic!("{dir}: {e}"));
        inputs.extend(rd.flatten().map(|e| e.path()).filter(|p| p.is_file()));
    }
    assert!(inputs.len() > 42 + 60, "{} inputs", inputs.len());
    let base = Path::new("/nonexistent/facegear-fuzz");
    let mut parsed = [0usize; 3];
    for path in inputs {
        let bytes = std::fs::read(&path).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        let r = std::panic::catch_unwind(|| {
            let mut ok = [false; 3];
            if let Ok(plan) = plan_from_str(&text, "fuzz.toml", base) {
                ok[0] = true;
                let _ = plan.estimate();
                let _ = plan.describe_units();
                for n in [1, 2, 3] {
                    for k in 0..n {
                        let _ = plan.shard(k, n);
                    }
                }
            }
            ok[1] = continuation_from_str(&text, "fuzz.toml", base).is_ok();
            let _ = params_from_str(&text, Format::Toml, "fuzz.toml");
            let _ = params_from_str(&text, Format::Json, "fuzz.json");
            let _ = param_set_from_str(&text, Format::Toml, "fuzz.toml");
            let _ = param_set_from_str(&text, Format::Json, "fuzz.json");
            ok[2] = parse_shard(text.lines().next().unwrap_or("")).is_ok();
            ok
        });
        let ok = r.unwrap_or_else(|_| panic!("{} panics the parser", path.display()));
        for (n, o) in parsed.iter_mut().zip(ok) {
            *n += usize::from(o);
        }
    }
    // The calls ran on real input, not only on errors: the shipped sweeps parse as sweeps, the
    // continuation sweeps as continuations.
    assert!(parsed[0] >= 10 && parsed[1] >= 3, "parsed as sweep / continuation: {parsed:?}");
}

// ---------------------------------------------------------------------------------------------
// Crashes: SIGKILL at random moments, torn parts, leftover temp files
// ---------------------------------------------------------------------------------------------

/// Ten SIGKILLs, every one landing mid-run, each followed by `--resume`, end in the rows of an
/// uninterrupted run. The sweep commits every 8 units (32 commits in all) so that there is always
/// work left to kill. Each round waits for a progress marker of its own run (a summary part it
/// committed), then a seeded delay in [0, half the reference's time per commit): the kill falls
/// anywhere in the next commit interval — mid-job, mid-write, mid-rename. Before the kill the run
/// is frozen and proven mid-run ([`freeze_mid_run`]), so a run that finished first fails the test.
#[test]
fn sigkill_at_ten_seeded_moments_then_resume_gives_the_uninterrupted_rows() {
    let (want, wall) = long_reference_timed();
    let total = want.summary.len();
    let dir = scratch("sigkill-soak");
    let file = long_sweep(&dir);
    let out = dir.join("out");
    let commit = ["--commit-units", "8"];
    let per_commit = wall.div_f64((total / 8) as f64);
    let mut rng = SplitMix64(0x5eed_0006);
    let mut committed_at_kill = Vec::new();
    for round in 0..10 {
        let mut args = vec!["--threads", "2"];
        args.extend(commit);
        if round > 0 {
            args.push("--resume");
        }
        let parts_before = summary_parts(&out).len();
        let mut child = spawn_sweep(&file, &out, &args);
        let progressed = wait_for(Duration::from_secs(120), || {
            summary_parts(&out).len() > parts_before || child.try_wait().unwrap().is_some()
        });
        assert!(progressed, "round {round}: no part committed in 120 s");
        std::thread::sleep(per_commit.mul_f64(0.5 * rng.unit()));
        let rows = freeze_mid_run(&mut child, &out, total, &format!("SIGKILL round {round}"));
        signal(&child, libc::SIGKILL);
        let _ = child.wait();
        committed_at_kill.push(rows);
    }
    eprintln!("sigkill soak: 10 kills, all mid-run; committed rows at each: {committed_at_kill:?}");
    let mut args = vec!["--threads", "2", "--resume"];
    args.extend(commit);
    let o = sweep(&file, &out, &args);
    assert_success(&o, "the final --resume");
    assert_same_rows(&out, want, "after SIGKILLs and resumes");
    // No temp files or orphans are left behind.
    for sub in ["summary", "points"] {
        for e in std::fs::read_dir(out.join(sub)).unwrap().flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            assert!(!n.ends_with(".tmp"), "leftover temp file {n}");
        }
    }
    assert_lock_released(&out);
}

/// A torn (truncated) summary part, a truncated points part and a leftover `.tmp` are detected
/// on --resume, their units redone, and never read as data.
#[test]
fn torn_parts_and_temp_files_are_detected_and_redone_on_resume() {
    let want = long_reference();
    let dir = scratch("torn-parts");
    let file = long_sweep(&dir);
    let out = dir.join("out");
    let o = sweep(&file, &out, &["--threads", "2"]);
    assert_success(&o, "the first run");
    let summary = summary_parts(&out);
    let points = parts(&out.join("points"));
    assert!(summary.len() >= 3, "want at least 3 committed parts, got {}", summary.len());

    // 1. Truncate the last summary part to half its size (a torn write).
    let last = summary.last().unwrap();
    let len = std::fs::metadata(last).unwrap().len();
    File::options().write(true).open(last).unwrap().set_len(len / 2).unwrap();
    // 2. Truncate the first part's points file (its summary part is intact).
    let p0 = &points[0];
    let plen = std::fs::metadata(p0).unwrap().len();
    File::options().write(true).open(p0).unwrap().set_len(plen * 2 / 3).unwrap();
    // 3. A copy of the second summary part under a new sequence number, truncated: a torn
    //    commit that repeats committed units.
    let second = &summary[1];
    let copy = second.with_file_name("part-s0of1-000900.parquet");
    std::fs::copy(second, &copy).unwrap();
    let clen = std::fs::metadata(&copy).unwrap().len();
    File::options().write(true).open(&copy).unwrap().set_len(clen - 9).unwrap();
    // 4. Leftover temp files of an interrupted commit, full of rubbish.
    let tmp_s = out.join("summary/.part-s0of1-000901.parquet.s0of1.tmp");
    let tmp_p = out.join("points/.part-s0of1-000901.parquet.s0of1.tmp");
    std::fs::write(&tmp_s, b"PAR1 torn").unwrap();
    std::fs::write(&tmp_p, b"PAR1 torn").unwrap();

    let o = sweep(&file, &out, &["--threads", "2", "--resume"]);
    assert_success(&o, "--resume over damaged parts");
    let err = stderr(&o);
    assert!(err.contains("damaged part"), "the resume reports the damage: {err}");
    assert!(!copy.exists(), "the torn copy is removed");
    assert!(!tmp_s.exists() && !tmp_p.exists(), "the temp files are removed");
    assert_same_rows(&out, want, "after repairing damaged parts");
}

// ---------------------------------------------------------------------------------------------
// Signals
// ---------------------------------------------------------------------------------------------

/// Whether the dataset in `dir` has been finished (its manifest says `run.finished`).
fn finished(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join("manifest.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|m| !m["run"]["finished"].is_null())
}

/// Freezes `child` (SIGSTOP) and proves it is still mid-run: not exited, its dataset not
/// finished and fewer than `total` summary rows committed. A signal sent while it is frozen is
/// then received mid-run, whatever the machine's speed. Returns the committed rows.
fn freeze_mid_run(child: &mut Child, out: &Path, total: usize, what: &str) -> usize {
    signal(child, libc::SIGSTOP);
    // A stopped process cannot exit: if it has not exited by now, it is frozen alive.
    if let Some(status) = child.try_wait().unwrap() {
        panic!("{what}: the run finished ({status:?}) before the signal could be sent mid-run");
    }
    let rows = rows_of(&out.join("summary"), &[]).len();
    assert!(!finished(out), "{what}: the dataset was finished before the signal");
    assert!(rows < total, "{what}: all {total} rows were committed before the signal");
    rows
}

/// SIGINT after the first commit, while the run is provably mid-run (frozen with SIGSTOP after
/// the commit, then SIGINT, then SIGCONT): exit 130, a line saying how to resume, a partial
/// dataset (at least the rows committed before the signal, fewer than all, not finished), and
/// --resume completes it to the uninterrupted rows without redoing the committed units.
#[test]
fn sigint_after_the_first_commit_exits_130_and_resume_completes() {
    let want = long_reference();
    let dir = scratch("sigint");
    let file = long_sweep(&dir);
    let out = dir.join("out");
    let mut child = spawn_sweep(&file, &out, &["--threads", "1"]);
    let committed = wait_for(Duration::from_secs(60), || !summary_parts(&out).is_empty());
    assert!(committed, "no part was committed");
    let before = freeze_mid_run(&mut child, &out, want.summary.len(), "SIGINT");
    signal(&child, libc::SIGINT);
    signal(&child, libc::SIGCONT);
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(130), "exit code after SIGINT: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let line = err
        .lines()
        .find(|l| l.contains("Resume with:"))
        .unwrap_or_else(|| panic!("no resume line: {err}"));
    assert!(line.contains("--resume") && line.contains(&out.display().to_string()), "{line}");
    assert_lock_released(&out);
    // The interrupted dataset is partial: what was committed stays, the rest is missing.
    let partial = digest(&out);
    assert!(
        partial.summary.len() >= before && partial.summary.len() < want.summary.len(),
        "{} rows after SIGINT ({before} committed before it, {} in all)",
        partial.summary.len(),
        want.summary.len()
    );
    assert!(!finished(&out), "a SIGINTed dataset is not finished");
    assert!(partial.summary.iter().all(|r| want.summary.contains(r)), "a partial row differs");
    let o = sweep(&file, &out, &["--threads", "2", "--resume"]);
    assert_success(&o, "--resume after SIGINT");
    assert!(stderr(&o).contains("already committed"), "{}", stderr(&o));
    assert!(finished(&out), "the resumed dataset is finished");
    assert_same_rows(&out, want, "after SIGINT and --resume");
}

// ---------------------------------------------------------------------------------------------
// A closed stdout
// ---------------------------------------------------------------------------------------------

/// `facegear ... | head` with the reader gone: every command that prints to stdout ends like a
/// Unix filter, killed by SIGPIPE with nothing on stderr — no panic ("failed printing to
/// stdout: Broken pipe"), no backtrace, no exit 101. The read end of the child's stdout is
/// closed before it starts, so its first write meets the closed pipe on every run.
#[test]
fn a_closed_stdout_ends_every_printing_command_quietly() {
    use std::os::unix::process::ExitStatusExt;
    let dir = scratch("closed-stdout");
    let data_dir = dir.join("small");
    let small = repo().join("tests/data/small.toml");
    let o = sweep(&small, &data_dir, &["--threads", "2"]);
    assert_success(&o, "the small sweep");
    let (small, data_dir) = (small.to_str().unwrap(), data_dir.to_str().unwrap());
    let dry_out = dir.join("dry");
    let commands: Vec<Vec<&str>> = vec![
        vec!["bifurcations", data_dir],
        vec!["bifurcations", data_dir, "--json"],
        vec!["response", "--omega", "1.03"],
        vec!["response", "--omega", "1.03", "--json"],
        vec!["sweep", small, "--out", dry_out.to_str().unwrap(), "--dry-run"],
        vec!["--help"],
    ];
    for args in &commands {
        let (reader, writer) = std::io::pipe().expect("pipe");
        drop(reader);
        let o = facegear()
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::from(writer))
            .stderr(Stdio::piped())
            .output()
            .expect("spawn facegear");
        let err = stderr(&o);
        assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{args:?}: {err}");
        assert_ne!(o.status.code(), Some(101), "{args:?}: {err}");
        assert_eq!(o.status.signal(), Some(libc::SIGPIPE), "{args:?} ({:?}): {err}", o.status);
    }
}

// ---------------------------------------------------------------------------------------------
// Disk full
// ---------------------------------------------------------------------------------------------

/// Fills `dir` until the file system is full; returns the filler's path.
fn fill_disk(dir: &Path) -> PathBuf {
    use std::io::Write;
    let path = dir.join("filler");
    let mut f = File::create(&path).expect("create filler");
    let block = vec![0xa5u8; 64 * 1024];
    while f.write_all(&block).is_ok() {}
    // Whatever fits in the last partial block, too.
    let small = [0u8; 512];
    while f.write_all(&small).is_ok() {}
    let _ = f.sync_all();
    path
}

/// On a small tmpfs: the disk fills after the first commit; the sweep stops with exit 1 and a
/// "no space" message saying how to resume, keeps its committed parts, and completes on
/// --resume once the filler is deleted.
#[test]
fn a_full_disk_stops_the_sweep_cleanly_and_resume_completes() {
    let want = long_reference();
    let dir = scratch("disk-full");
    let file = long_sweep(&dir);
    let mnt = dir.join("mnt");
    let mount = match Mount::tmpfs(&mnt, "size=48m") {
        Ok(m) => m,
        Err(e) => {
            let why = format!("{e} (needs root and mount)");
            cannot_check("a_full_disk_stops_the_sweep_cleanly_and_resume_completes", &why);
            return;
        }
    };
    let out = mnt.join("out");
    let mut child = spawn_sweep(&file, &out, &["--threads", "1"]);
    let committed = wait_for(Duration::from_secs(60), || !summary_parts(&out).is_empty());
    assert!(committed, "no part was committed");
    // Freeze the sweep while the disk is filled, so that its next commit meets a full disk.
    signal(&child, libc::SIGSTOP);
    let kept: Vec<(PathBuf, Vec<u8>)> =
        summary_parts(&out).into_iter().map(|p| (p.clone(), std::fs::read(&p).unwrap())).collect();
    let filler = fill_disk(&mnt);
    signal(&child, libc::SIGCONT);
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(
        !status.success() || kept.len() == summary_parts(&out).len(),
        "it cannot have finished on a full disk"
    );
    eprintln!("disk full, stderr: {}", err.trim());
    assert_eq!(status.code(), Some(1), "exit code on a full disk: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let lower = err.to_lowercase();
    assert!(
        lower.contains("no space") || lower.contains("disk full"),
        "the message says the disk is full: {err}"
    );
    assert!(err.contains("--resume"), "the message says how to resume: {err}");
    for (p, bytes) in &kept {
        assert_eq!(
            &std::fs::read(p).expect("a committed part was deleted"),
            bytes,
            "{} changed",
            p.display()
        );
    }
    assert_lock_released(&out);
    std::fs::remove_file(&filler).unwrap();
    let o = sweep(&file, &out, &["--threads", "2", "--resume"]);
    assert_success(&o, "--resume after freeing space");
    assert_same_rows(&out, want, "after a full disk and --resume");
    drop(mount);
}

// ---------------------------------------------------------------------------------------------
// Concurrency: the directory lock
// ---------------------------------------------------------------------------------------------

/// A clean release leaves `DIR/.lock` empty (the file stays: every run locks the same file).
fn assert_lock_released(dir: &Path) {
    match std::fs::read_to_string(dir.join(".lock")) {
        Ok(text) => assert_eq!(text, "", "the lock is released"),
        Err(e) => assert_eq!(e.kind(), std::io::ErrorKind::NotFound, "{e}"),
    }
}

/// A second sweep into a directory a running one owns is refused naming the owner's pid; after
/// the owner is killed, its OS lock is gone and its lock file is taken over and reported.
#[test]
fn a_second_sweep_into_a_busy_directory_is_refused_and_a_stale_lock_is_replaced() {
    let dir = scratch("lock");
    let file = long_sweep(&dir);
    let out = dir.join("out");
    let mut owner = spawn_sweep(&file, &out, &["--threads", "1"]);
    let locked = wait_for(Duration::from_secs(60), || {
        out.join(".lock").exists() && out.join("plan.fingerprint").exists()
    });
    assert!(locked, "the first sweep never took the lock");
    // Freeze the owner so it cannot finish while the second one tries.
    signal(&owner, libc::SIGSTOP);
    let before = snapshot(&out);
    let o = sweep(&file, &out, &["--threads", "1", "--resume"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("in use by facegear pid {}", owner.id())), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(snapshot(&out), before, "the refused sweep changed nothing");
    let lock = std::fs::read_to_string(out.join(".lock")).unwrap();
    assert_eq!(
        lock.lines().next(),
        Some(owner.id().to_string().as_str()),
        "the lock names the owner"
    );

    // Kill the owner: its lock stays behind, stale.
    signal(&owner, libc::SIGKILL);
    let _ = owner.wait();
    let left = std::fs::read_to_string(out.join(".lock")).unwrap();
    assert_eq!(
        left.lines().next(),
        Some(owner.id().to_string().as_str()),
        "SIGKILL leaves the lock file naming its holder (the OS lock itself is gone)"
    );
    let o = sweep(&file, &out, &["--threads", "2", "--resume"]);
    assert_success(&o, "--resume over a stale lock");
    assert!(
        stderr(&o).contains(&format!("replaced a stale lock left by pid {}", owner.id())),
        "{}",
        stderr(&o)
    );
    assert_lock_released(&out);

    // A hand-written lock of a process that has exited is stale too.
    let mut gone = Command::new("true").spawn().unwrap();
    let gone_pid = gone.id();
    gone.wait().unwrap();
    std::fs::write(out.join(".lock"), format!("{gone_pid}\n")).unwrap();
    let o = sweep(&file, &out, &["--threads", "1", "--resume"]);
    assert_success(&o, "--resume over a dead pid's lock");
    assert!(stderr(&o).contains(&format!("pid {gone_pid}")), "{}", stderr(&o));
}

// ---------------------------------------------------------------------------------------------
// Blow-ups: diverging, over-budget and panicking jobs become rows; the sweep goes on
// ---------------------------------------------------------------------------------------------

/// Summary rows keyed by ω_h (bits) → (status, class, message).
fn statuses(dir: &Path) -> Vec<(f64, String, String, String)> {
    let mut v = Vec::new();
    for part in summary_parts(dir) {
        let reader = ParquetRecordBatchReaderBuilder::try_new(File::open(&part).unwrap())
            .unwrap()
            .build()
            .unwrap();
        for b in reader {
            let b = b.unwrap();
            let col = |n: &str| b.column(b.schema().index_of(n).unwrap()).clone();
            let (omega, status, class, msg) =
                (col("omega"), col("status"), col("class"), col("message"));
            for i in 0..b.num_rows() {
                let m = if msg.is_null(i) {
                    String::new()
                } else {
                    msg.as_string::<i32>().value(i).to_string()
                };
                v.push((
                    omega.as_primitive::<Float64Type>().value(i),
                    status.as_string::<i32>().value(i).to_string(),
                    class.as_string::<i32>().value(i).to_string(),
                    m,
                ));
            }
        }
    }
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v
}

/// A poly7 mesh with a negative a7 (the restoring force turns round outside the fit's range):
/// the trajectory escapes and the job is a `diverged` row; the sweep exits 0.
#[test]
fn a_diverging_poly7_job_is_a_diverged_row_and_the_sweep_goes_on() {
    let dir = scratch("diverge-poly7");
    let text = sweep_text(
        "diverge-poly7",
        "omega = [1.0, 1.5, 2.0]",
        "[model]\nbacklash = \"poly7\"\nf1m = 3.0\npoly_coeffs = [0.0, 0.02, 0.0, -0.01]\n",
    );
    let file = write_file(&dir, "s.toml", &text);
    let out = dir.join("out");
    let o = sweep(&file, &out, &["--threads", "2"]);
    assert_success(&o, "a sweep with diverging jobs");
    let rows = statuses(&out);
    assert_eq!(rows.len(), 3);
    for (w, status, class, _) in &rows {
        assert_eq!((status.as_str(), class.as_str()), ("diverged", "diverged"), "ω_h = {w}");
    }
}

/// A linear mesh (b = 0) without damping, pumped hard (eps[0] = 0.9) in a parametric
/// resonance (ω_h = 2.4), blows up: a `diverged` row, stopped early (fewer RHS evaluations than
/// the job at ω_h = 1 in the same sweep, an `ok` row: it grows only slowly and stays under the
/// divergence bound over the fixed 36 periods; run past ~50 periods it diverges too).
#[test]
fn a_parametrically_unstable_linear_mesh_is_a_diverged_row() {
    let dir = scratch("diverge-linear");
    let zero_damping =
        "zeta_y1 = 0.0\nzeta_z1 = 0.0\nzeta_y2 = 0.0\nzeta_z2 = 0.0\nzeta_x2 = 0.0\nzeta_m = 0.0\n";
    let text = sweep_text(
        "diverge-linear",
        "omega = [1.0, 2.4]\nbacklash = [0.0]",
        &format!("[model]\nb = 0.0\neps = [0.9, 0.0, 0.0, 0.0, 0.0]\n{zero_damping}"),
    );
    let file = write_file(&dir, "s.toml", &text);
    let out = dir.join("out");
    let o = sweep(&file, &out, &["--threads", "2"]);
    assert_success(&o, "a sweep with a parametrically unstable job");
    let rows = statuses(&out);
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0].1, "ok", "ω_h = 1: {rows:?}");
    assert_eq!(
        (rows[1].1.as_str(), rows[1].2.as_str()),
        ("diverged", "diverged"),
        "ω_h = 2.4: {rows:?}"
    );
    let evals = rhs_evals(&out);
    assert!(evals[1] < evals[0], "the diverged job stopped early: {evals:?} RHS evaluations");
}

/// `rhs_evals` of the summary rows, in ω_h order.
fn rhs_evals(dir: &Path) -> Vec<u64> {
    let mut v = Vec::new();
    for part in summary_parts(dir) {
        let reader = ParquetRecordBatchReaderBuilder::try_new(File::open(&part).unwrap())
            .unwrap()
            .build()
            .unwrap();
        for b in reader {
            let b = b.unwrap();
            let w = b
                .column(b.schema().index_of("omega").unwrap())
                .as_primitive::<Float64Type>()
                .clone();
            let n = b
                .column(b.schema().index_of("rhs_evals").unwrap())
                .as_primitive::<UInt64Type>()
                .clone();
            v.extend((0..b.num_rows()).map(|i| (w.value(i), n.value(i))));
        }
    }
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v.into_iter().map(|(_, n)| n).collect()
}

/// `[solver] max_steps` too small for a job: a `failed` row with a message; the sweep exits 0.
#[test]
fn a_job_over_its_step_budget_is_a_failed_row_with_its_message() {
    let dir = scratch("max-steps");
    let text = sweep_text("max-steps", "omega = [1.0, 1.3]", "")
        .replace("steps_per_period = 64", "steps_per_period = 64\nmax_steps = 100");
    let file = write_file(&dir, "s.toml", &text);
    let out = dir.join("out");
    let o = sweep(&file, &out, &["--threads", "2"]);
    assert_success(&o, "a sweep over its step budget");
    let rows = statuses(&out);
    assert_eq!(rows.len(), 2);
    for (w, status, _, msg) in &rows {
        assert_eq!(status, "failed", "ω_h = {w}");
        assert!(msg.contains("step"), "ω_h = {w}: the message names the step budget: {msg:?}");
    }
}

/// A job that panics (the `FACEGEAR_FAULT_PANIC_OMEGA` test hook) is a `failed` row whose
/// message carries the panic; its neighbours are `ok` rows.
#[test]
fn a_panicking_job_is_a_failed_row_and_the_sweep_goes_on() {
    let dir = scratch("panic-hook");
    let text = sweep_text("panic-hook", "omega = [1.0, 1.25, 1.5]", "");
    let file = write_file(&dir, "s.toml", &text);
    let out = dir.join("out");
    let o = sweep_cmd(&file, &out, &["--threads", "2"])
        .env("FACEGEAR_FAULT_PANIC_OMEGA", "1.25")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = statuses(&out);
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[0].1, "ok");
    assert_eq!(rows[2].1, "ok");
    assert_eq!(rows[1].1, "failed");
    assert!(
        rows[1].3.contains("panic") && rows[1].3.contains("FACEGEAR_FAULT_PANIC_OMEGA"),
        "{:?}",
        rows[1].3
    );
}

// ---------------------------------------------------------------------------------------------
// Issue 12: no silent wrong answers in `facegear response`.

/// `facegear response --json` with cheap settings (RK4, 64 steps per period, 20 + 16 periods).
fn response_json(
    dir: &Path,
    params: Option<&str>,
    args: &[&str],
) -> (Option<i32>, serde_json::Value, String) {
    let mut all: Vec<String> = vec!["response".into(), "--json".into()];
    if let Some(text) = params {
        let p = write_file(dir, "p.toml", text);
        all.extend(["--params".into(), p.display().to_string()]);
    }
    for a in ["--solver", "rk4", "--steps-per-period", "64", "--transient", "20", "--record", "16"]
    {
        all.push(a.into());
    }
    all.extend(args.iter().map(|s| s.to_string()));
    let o = facegear().args(&all).output().unwrap();
    let v = serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null);
    (o.status.code(), v, stderr(&o))
}

/// Item 1: `b = 5` in a poly7 parameter file (and `--backlash 5` on top) kept the polynomial
/// fitted for b = 2.893; now the polynomial is the fit for b = 5, as `poly_coeffs = "fit"` gives.
#[test]
fn poly7_with_another_b_uses_the_polynomial_of_that_b() {
    let dir = scratch("poly7-b");
    let default = facegear_core::Params::default().poly_coeffs.unwrap();
    let coeffs = |v: &serde_json::Value| -> Vec<f64> {
        v["params"]["poly_coeffs"]
            .as_array()
            .expect("poly_coeffs")
            .iter()
            .map(|c| c.as_f64().unwrap())
            .collect()
    };
    let (code, fit, err) =
        response_json(&dir, Some("backlash = \"poly7\"\nb = 5\npoly_coeffs = \"fit\"\n"), &[]);
    assert_eq!(code, Some(0), "{err}");
    for extra in [&[][..], &["--backlash", "5"][..]] {
        let (code, v, err) = response_json(&dir, Some("backlash = \"poly7\"\nb = 5\n"), extra);
        assert_eq!(code, Some(0), "{err}");
        assert_ne!(coeffs(&v), default.to_vec(), "{extra:?}: still the polynomial of b = 2.893");
        assert_eq!(coeffs(&v), coeffs(&fit), "{extra:?}");
        assert_eq!(v["lam_max"], fit["lam_max"], "{extra:?}");
    }
    // Explicit coefficients belong to their b: another --backlash is refused, naming both.
    let (code, _, err) = response_json(
        &dir,
        Some("backlash = \"poly7\"\npoly_coeffs = [0.0, 0.02, -0.0002, 4e-7]\n"),
        &["--backlash", "4"],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--backlash") && err.contains("poly_coeffs"), "{err}");
}

/// Item 2: poly7 with b >= poly_range fitted all zeros and every job diverged after 0 steps
/// with no message; now exit 2 naming `b` (or `--backlash`) and `poly_range`.
#[test]
fn poly7_with_b_past_poly_range_is_refused_naming_both_keys() {
    let dir = scratch("poly7-range");
    let (code, _, err) = response_json(&dir, Some("backlash = \"poly7\"\nb = 10\n"), &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("b:") && err.contains("`poly_range`"), "{err}");
    let (code, _, err) = response_json(&dir, Some("backlash = \"poly7\"\n"), &["--backlash", "7"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--backlash") && err.contains("`poly_range`"), "{err}");
}

/// Item 8: a diverged `response` said `contact: "no-impact"` with fractions summing to 0 while
/// the sweep row said `unclassified`; now the same strings as the row, null fractions, and a
/// message saying where and why.
#[test]
fn a_diverged_response_says_what_the_sweep_row_says_and_where_it_diverged() {
    let dir = scratch("response-diverged");
    let (code, v, err) = response_json(
        &dir,
        Some("backlash = \"poly7\"\nf1m = 3.0\npoly_coeffs = [0.0, 0.02, 0.0, -0.01]\n"),
        &["--omega", "1.0"],
    );
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["status"], "diverged", "{v}");
    assert_eq!(v["class"], "diverged", "{v}");
    assert_eq!(v["contact"], "unclassified", "{v}");
    assert!(v["contact_fractions"].is_null(), "{v}");
    let m = v["message"].as_str().unwrap_or_else(|| panic!("no message: {v}"));
    assert!(m.contains("diverged at tau = ") && m.contains("section k = "), "{m}");
}

/// Item 9: `response` did not say when λ left the poly7 fit range; the sweep row did.
#[test]
fn response_says_when_lam_leaves_the_poly7_fit_range() {
    let dir = scratch("response-poly-range");
    let (code, v, err) =
        response_json(&dir, Some("backlash = \"poly7\"\nb = 2.0\npoly_range = 3.0\n"), &[]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["status"], "ok", "{v}");
    assert!(v["lam_max"].as_f64().unwrap() > 3.0, "the case must leave the range: {v}");
    let m = v["message"].as_str().unwrap_or_else(|| panic!("no message: {v}"));
    assert!(m.contains("lam left the poly7 fit range [-3, 3]"), "{m}");
}
