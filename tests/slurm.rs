//! Cluster sweeps (docs/guide/cluster.md): the scripts `facegear slurm` writes, run on a real
//! single-node Slurm started here (munged, slurmctld, slurmd from `tests/slurm/`), with one array
//! task requeued mid-run; and the shard and merge rules, which need no Slurm.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use arrow_array::{Array, Float64Array, StringArray, UInt32Array, UInt64Array};
use arrow_schema::DataType;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::common::{facegear, repo, run, scratch, stderr, stdout};

/// A small independent grid, one job per work unit (so a requeued task has committed some).
fn sweep_toml(count: u32, transient: u32) -> String {
    format!(
        "name = \"slurm-e2e\"\n\
         [grid]\nomega = {{ start = 0.8, stop = 1.6, count = {count} }}\nbacklash = [2.4533]\ndirection = \"independent\"\n\
         [solver]\nmethod = \"rk4\"\nsteps_per_period = 256\n\
         [analysis]\ntransient_periods = {transient}\nrecord_periods = 32\n\
         [plan]\nchunk_size = 1\n\
         [output]\ndir = \"unused\"\nstates = [\"lam\", \"dlam\"]\n"
    )
}

fn write(path: &Path, text: &str) -> PathBuf {
    std::fs::write(path, text).unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
    path.to_path_buf()
}

fn ok(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed ({:?}):\nstdout: {}\nstderr: {}",
        out.status,
        stdout(out),
        stderr(out)
    );
}

fn manifest(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("manifest.json"))
        .unwrap_or_else(|e| panic!("{}/manifest.json: {e}", dir.display()));
    serde_json::from_str(&text).expect("manifest json")
}

/// Every row of one table (`summary` or `points`) of a dataset, each value exact (f64 as bits),
/// without the columns in `skip`, sorted; and the column names.
fn table(dir: &Path, name: &str, skip: &[&str]) -> (Vec<String>, Vec<Vec<String>>) {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join(name))
        .unwrap_or_else(|e| panic!("{}/{name}: {e}", dir.display()))
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
        .collect();
    files.sort();
    let mut columns: Option<Vec<String>> = None;
    let mut rows = Vec::new();
    for f in files {
        let file = std::fs::File::open(&f).expect("open parquet");
        let reader = ParquetRecordBatchReaderBuilder::try_new(file)
            .expect("parquet")
            .build()
            .expect("reader");
        for batch in reader {
            let batch = batch.expect("batch");
            let schema = batch.schema();
            let keep: Vec<usize> = (0..batch.num_columns())
                .filter(|&i| !skip.contains(&schema.field(i).name().as_str()))
                .collect();
            let names: Vec<String> = keep.iter().map(|&i| schema.field(i).name().clone()).collect();
            match &columns {
                None => columns = Some(names),
                Some(c) => {
                    assert_eq!(c, &names, "{}: columns differ between part files", dir.display())
                }
            }
            for r in 0..batch.num_rows() {
                rows.push(
                    keep.iter()
                        .map(|&i| cell(batch.column(i).as_ref(), r))
                        .collect::<Vec<String>>(),
                );
            }
        }
    }
    rows.sort();
    (columns.unwrap_or_default(), rows)
}

fn cell(a: &dyn Array, r: usize) -> String {
    if a.is_null(r) {
        return "null".into();
    }
    match a.data_type() {
        DataType::Float64 => format!(
            "{:016x}",
            a.as_any().downcast_ref::<Float64Array>().expect("f64").value(r).to_bits()
        ),
        DataType::UInt64 => {
            a.as_any().downcast_ref::<UInt64Array>().expect("u64").value(r).to_string()
        }
        DataType::UInt32 => {
            a.as_any().downcast_ref::<UInt32Array>().expect("u32").value(r).to_string()
        }
        DataType::Utf8 => {
            a.as_any().downcast_ref::<StringArray>().expect("utf8").value(r).to_string()
        }
        DataType::Boolean => a
            .as_any()
            .downcast_ref::<arrow_array::BooleanArray>()
            .expect("bool")
            .value(r)
            .to_string(),
        other => panic!("unexpected column type {other}"),
    }
}

/// The merged dataset has exactly the rows of the local one: every summary column but
/// `wall_ms`, and every point.
fn assert_same_rows(merged: &Path, local: &Path) {
    let (mc, ms) = table(merged, "summary", &["wall_ms"]);
    let (lc, ls) = table(local, "summary", &["wall_ms"]);
    assert_eq!(mc, lc, "summary columns");
    assert!(!ls.is_empty());
    assert_eq!(ms.len(), ls.len(), "summary row count");
    assert!(
        ms == ls,
        "summary rows differ: first difference {:?}",
        ms.iter().zip(&ls).find(|(a, b)| a != b)
    );
    let (mc, mp) = table(merged, "points", &[]);
    let (lc, lp) = table(local, "points", &[]);
    assert_eq!(mc, lc, "points columns");
    assert!(!lp.is_empty());
    assert_eq!(mp.len(), lp.len(), "points row count");
    assert!(
        mp == lp,
        "points differ: first difference {:?}",
        mp.iter().zip(&lp).find(|(a, b)| a != b)
    );
}

// ---------------------------------------------------------------------------------------------
// Shards and merge without Slurm.

#[test]
fn shard_comes_from_slurm_and_kubernetes_variables_and_resume_on_an_empty_dir_starts() {
    let dir = scratch("shard-env");
    let sweep = write(&dir.join("s.toml"), &sweep_toml(6, 20));
    let out = dir.join("out");
    // An array --array=4-8:2 of 3 tasks: task id 6 is shard 1 of 3. --resume where nothing exists yet.
    let o = facegear()
        .args(["sweep", sweep.to_str().unwrap(), "--out", out.to_str().unwrap(), "--resume"])
        .env("SLURM_ARRAY_TASK_ID", "6")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .env("SLURM_ARRAY_TASK_MIN", "4")
        .env("SLURM_ARRAY_TASK_STEP", "2")
        .env("SLURM_CPUS_PER_TASK", "1")
        .output()
        .expect("spawn");
    ok(&o, "sweep as array task 6 of 4-8:2");
    let m = manifest(&out.join("shard-1-of-3"));
    assert_eq!(m["shard"]["index"], 1, "{m}");
    assert_eq!(m["shard"]["count"], 3, "{m}");
    assert!(!m["run"]["finished"].is_null());
    // A Kubernetes Indexed Job: JOB_COMPLETION_INDEX of FACEGEAR_SHARD_COUNT.
    let o = facegear()
        .args(["sweep", sweep.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .env("JOB_COMPLETION_INDEX", "2")
        .env("FACEGEAR_SHARD_COUNT", "3")
        .output()
        .expect("spawn");
    ok(&o, "sweep as indexed job 2 of 3");
    assert_eq!(manifest(&out.join("shard-2-of-3"))["shard"]["index"], 2);
    // A task id outside the array is bad input, before anything is written.
    let o = facegear()
        .args(["sweep", sweep.to_str().unwrap(), "--out", dir.join("bad").to_str().unwrap()])
        .env("SLURM_ARRAY_TASK_ID", "5")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .env("SLURM_ARRAY_TASK_MIN", "4")
        .env("SLURM_ARRAY_TASK_STEP", "2")
        .output()
        .expect("spawn");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("SLURM_ARRAY_TASK_ID 5"), "{}", stderr(&o));
    assert!(!dir.join("bad").exists());
}

#[test]
fn merge_refuses_missing_incomplete_and_mismatched_shards_and_lists_them() {
    let dir = scratch("merge-rules");
    let sweep = write(&dir.join("s.toml"), &sweep_toml(6, 20));
    let other = write(&dir.join("other.toml"), &sweep_toml(6, 21));
    let out = dir.join("out");
    let s = |file: &Path, k: u32, base: &Path| {
        let shard = format!("{k}/3");
        ok(
            &run(&[
                "sweep",
                file.to_str().unwrap(),
                "--out",
                base.to_str().unwrap(),
                "--shard",
                &shard,
                "--threads",
                "1",
            ]),
            "sweep shard",
        );
    };
    s(&sweep, 0, &out);
    s(&sweep, 1, &out);
    // Missing shard 2.
    let o = run(&["merge", out.to_str().unwrap(), "--out", dir.join("m1").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("missing shard(s) 2 of 3"), "{}", stderr(&o));
    // Shard 2 of another plan (one more transient period).
    let alien = dir.join("alien");
    s(&other, 2, &alien);
    let o = run(&[
        "merge",
        out.join("shard-0-of-3").to_str().unwrap(),
        out.join("shard-1-of-3").to_str().unwrap(),
        alien.join("shard-2-of-3").to_str().unwrap(),
        "--out",
        dir.join("m2").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).to_lowercase().contains("fingerprint"), "{}", stderr(&o));
    assert!(!dir.join("m2").join("manifest.json").exists());
    // Shard 2 incomplete (its manifest has no `finished`, as after a kill).
    s(&sweep, 2, &out);
    let s2 = out.join("shard-2-of-3");
    let mut m = manifest(&s2);
    m["run"]["finished"] = serde_json::Value::Null;
    std::fs::write(s2.join("manifest.json"), serde_json::to_string_pretty(&m).unwrap()).unwrap();
    // Shard 1 too: merge names both and gives a command that runs (no `…`).
    let s1 = out.join("shard-1-of-3");
    let s1_manifest = std::fs::read_to_string(s1.join("manifest.json")).unwrap();
    let mut m1 = manifest(&s1);
    m1["run"]["finished"] = serde_json::Value::Null;
    std::fs::write(s1.join("manifest.json"), serde_json::to_string_pretty(&m1).unwrap()).unwrap();
    let o = run(&["merge", out.to_str().unwrap(), "--out", dir.join("m3").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("2 input(s) not complete"), "{err}");
    for k in [1, 2] {
        let want = format!(
            "(shard {k} of 3): resume it with `facegear sweep {} --out {} --shard {k}/3 --resume`",
            sweep.display(),
            out.display()
        );
        assert!(err.contains(&want), "want {want:?} in {err}");
    }
    assert!(!err.contains('…'), "{err}");
    std::fs::write(s1.join("manifest.json"), s1_manifest).unwrap();
    // Resumed to completion, the three merge; the manifest lists each shard's status.
    ok(
        &run(&[
            "sweep",
            sweep.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--shard",
            "2/3",
            "--resume",
        ]),
        "resume shard 2",
    );
    let merged = dir.join("merged");
    ok(&run(&["merge", out.to_str().unwrap(), "--out", merged.to_str().unwrap()]), "merge");
    let m = manifest(&merged);
    let from = m["merged_from"].as_array().expect("merged_from");
    assert_eq!(from.len(), 3, "{m}");
    for (k, f) in from.iter().enumerate() {
        assert_eq!(f["shard"], k as u64, "{f}");
        assert_eq!(f["status"], "complete", "{f}");
    }
    assert_eq!(m["shard"]["merged"], true);
    let local = dir.join("local");
    ok(
        &run(&[
            "sweep",
            sweep.to_str().unwrap(),
            "--out",
            local.to_str().unwrap(),
            "--threads",
            "2",
        ]),
        "local sweep",
    );
    assert_same_rows(&merged, &local);
}

/// issue 12, item 13: `sh NAME.submit.sh --account=X` gives the extra arguments to the merge
/// job's sbatch too (a cluster that requires an account refused the merge job). A stand-in
/// `sbatch` on PATH records its arguments, so no cluster is needed.
#[test]
fn submit_script_passes_extra_arguments_to_both_sbatch_calls() {
    use std::os::unix::fs::PermissionsExt;
    let dir = scratch("submit-args");
    let sweep = write(&dir.join("s.toml"), &sweep_toml(4, 20));
    let script = dir.join("x.sbatch");
    ok(
        &run(&[
            "slurm",
            sweep.to_str().unwrap(),
            "--script",
            script.to_str().unwrap(),
            "--shards",
            "2",
        ]),
        "facegear slurm",
    );
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let log = dir.join("sbatch.log");
    let fake = write(
        &bin.join("sbatch"),
        &format!("#!/bin/sh\necho \"$*\" >> '{}'\necho 4242\n", log.display()),
    );
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    let o = Command::new("sh")
        .arg(dir.join("x.submit.sh"))
        .arg("--account=X")
        .env("PATH", path)
        .output()
        .unwrap();
    ok(&o, "sh x.submit.sh --account=X");
    let calls = std::fs::read_to_string(&log).unwrap();
    let calls: Vec<&str> = calls.lines().collect();
    assert_eq!(calls.len(), 2, "{calls:?}");
    assert!(calls[0].contains("--account=X") && calls[0].ends_with("x.sbatch"), "{calls:?}");
    assert!(
        calls[1].contains("--account=X") && calls[1].contains("--dependency=afterok:4242"),
        "{calls:?}"
    );
}

#[test]
fn slurm_command_refuses_bad_input() {
    let dir = scratch("slurm-bad");
    let sweep = write(&dir.join("s.toml"), &sweep_toml(4, 20));
    let script = dir.join("x.sbatch");
    for (args, needle) in [
        (vec!["--shards", "0"], "--shards must be at least 1"),
        (vec!["--shards", "5"], "only 4 work unit(s)"),
        (vec!["--shards", "2", "--time", "2h"], "--time"),
        (vec!["--shards", "2", "--partition", "a b"], "--partition"),
        (vec!["--shards", "2", "--binary", "/nonexistent/facegear"], "--binary"),
    ] {
        let mut all = vec!["slurm", sweep.to_str().unwrap(), "--script", script.to_str().unwrap()];
        all.extend(args.iter().copied());
        let o = run(&all);
        assert_eq!(o.status.code(), Some(2), "{all:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{all:?}: {}", stderr(&o));
        assert!(!script.exists(), "{all:?} wrote a script");
    }
}

// ---------------------------------------------------------------------------------------------
// A real Slurm.

/// A private single-node cluster (tests/slurm/start.sh); stopped by its pid files on drop, after
/// cancelling the jobs this test submitted.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    jobs: Vec<String>,
}

impl Cluster {
    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }
    fn out(&self, program: &str, args: &[&str]) -> Output {
        self.cmd(program).args(args).output().unwrap_or_else(|e| panic!("spawn {program}: {e}"))
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        if !self.jobs.is_empty() {
            let _ = self.cmd("scancel").args(&self.jobs).output();
        }
        let stop = repo().join("tests/slurm/stop.sh");
        let _ = Command::new("bash").arg(stop).arg(&self.dir).status();
    }
}

fn have(program: &str) -> bool {
    Command::new("sh")
        .arg("-c")
        .arg(format!("command -v {program}"))
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn slurm_binaries_present() -> bool {
    ["munged", "munge", "slurmctld", "slurmd", "sbatch", "squeue", "scontrol", "sinfo"]
        .iter()
        .all(|b| have(b))
}

/// Whether a Slurm can be started here; installs it (tests/slurm/install.sh) when missing.
/// In CI (CI=true) anything missing is a failure; elsewhere a skip, said out loud.
fn slurm_available() -> bool {
    let ci = std::env::var("CI").is_ok_and(|v| v == "true" || v == "1");
    let root = unsafe { libc::geteuid() } == 0;
    if !slurm_binaries_present() {
        let install = Command::new("bash").arg(repo().join("tests/slurm/install.sh")).output();
        if !slurm_binaries_present() {
            let why = match install {
                Ok(o) => format!("tests/slurm/install.sh: {}{}", stdout(&o), stderr(&o)),
                Err(e) => format!("cannot run tests/slurm/install.sh: {e}"),
            };
            assert!(!ci, "CI=true but Slurm is not available: {why}");
            eprintln!("SKIPPED slurm job-array test: Slurm/munge binaries missing and not installable here: {why}");
            return false;
        }
    }
    if !root {
        assert!(
            !ci,
            "CI=true but not root: the single-node Slurm (slurmd, munged as munge) needs root"
        );
        eprintln!(
            "SKIPPED slurm job-array test: not root, so slurmd and munged cannot be started here"
        );
        return false;
    }
    true
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").expect("bind").local_addr().expect("addr").port()
}

fn start_cluster(dir: &Path) -> Cluster {
    let mut cluster =
        Cluster { dir: dir.to_path_buf(), conf: dir.join("slurm.conf"), jobs: Vec::new() };
    let (a, b) = (free_port(), free_port());
    let o = Command::new("bash")
        .arg(repo().join("tests/slurm/start.sh"))
        .arg(dir)
        .env("CTLD_PORT", a.to_string())
        .env("SLURMD_PORT", b.to_string())
        .output()
        .expect("spawn start.sh");
    let conf =
        stdout(&o).lines().rev().find_map(|l| l.strip_prefix("SLURM_CONF=").map(PathBuf::from));
    match conf {
        Some(c) if o.status.success() => cluster.conf = c,
        _ => panic!(
            "tests/slurm/start.sh failed ({:?}): {}{}\nslurmctld log:\n{}",
            o.status,
            stdout(&o),
            stderr(&o),
            tail(&dir.join("log/slurmctld.log"))
        ),
    }
    cluster
}

fn tail(p: &Path) -> String {
    let t = std::fs::read_to_string(p).unwrap_or_else(|e| format!("({}: {e})", p.display()));
    let lines: Vec<&str> = t.lines().collect();
    lines[lines.len().saturating_sub(30)..].join("\n")
}

/// Everything the jobs wrote to their logs, for failure messages.
fn logs(dir: &Path) -> String {
    let mut s = String::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        let mut paths: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
        paths.sort();
        for p in paths {
            s += &format!(
                "--- {}\n{}\n",
                p.display(),
                std::fs::read_to_string(&p).unwrap_or_default()
            );
        }
    }
    s
}

fn wait_for(
    what: &str,
    timeout: Duration,
    mut done: impl FnMut() -> bool,
    context: impl Fn() -> String,
) {
    let start = Instant::now();
    while !done() {
        assert!(
            start.elapsed() < timeout,
            "timed out after {timeout:?} waiting for {what}\n{}",
            context()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[test]
fn a_slurm_job_array_with_a_requeued_task_merges_to_the_local_rows() {
    if !slurm_available() {
        return;
    }
    let t0 = Instant::now();
    let dir = scratch("slurm-array");
    let mut cluster = start_cluster(&dir.join("cluster"));
    eprintln!("slurm test: cluster up after {:.1} s", t0.elapsed().as_secs_f64());

    let sweep = write(&dir.join("sweep.toml"), &sweep_toml(54, 4000));
    // The single-process reference runs meanwhile (it only competes for the cores).
    let local = dir.join("local");
    let reference: Child = facegear()
        .args([
            "sweep",
            sweep.to_str().unwrap(),
            "--out",
            local.to_str().unwrap(),
            "--threads",
            "1",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn local sweep");

    let out = dir.join("cluster-out");
    let script = dir.join("job.sbatch");
    let o = run(&[
        "slurm",
        sweep.to_str().unwrap(),
        "--shards",
        "3",
        "--cpus-per-task",
        "1",
        "--time",
        "00:10:00",
        "--out",
        out.to_str().unwrap(),
        "--script",
        script.to_str().unwrap(),
    ]);
    ok(&o, "facegear slurm");
    let text = std::fs::read_to_string(&script).expect("array script");
    for line in [
        "#SBATCH --array=0-2",
        "#SBATCH --cpus-per-task=1",
        "#SBATCH --time=00:10:00",
        "#SBATCH --requeue",
        "#SBATCH --open-mode=append",
    ] {
        assert!(text.lines().any(|l| l == line), "{line} missing:\n{text}");
    }
    assert!(
        text.contains(env!("CARGO_BIN_EXE_facegear")),
        "the script should name this binary by its absolute path:\n{text}"
    );

    let submit = dir.join("job.submit.sh");
    let o = cluster.cmd("sh").arg(&submit).output().expect("spawn submit");
    ok(&o, "job.submit.sh");
    let id_after = |prefix: &str| -> String {
        let s = stdout(&o);
        let rest = s.split(prefix).nth(1).unwrap_or_else(|| panic!("no `{prefix}` in: {s}"));
        rest.chars().take_while(|c| c.is_ascii_digit()).collect()
    };
    let (array, merge) = (id_after("array job "), id_after("merge job "));
    cluster.jobs = vec![array.clone(), merge.clone()];
    eprintln!(
        "slurm test: submitted array {array} and merge {merge} at {:.1} s",
        t0.elapsed().as_secs_f64()
    );

    // Requeue task 1 once it has been running a moment (its shard has some jobs done).
    let logdir = out.join("logs");
    let shard1 = out.join("shard-1-of-3");
    wait_for(
        "array task 1 to start",
        Duration::from_secs(60),
        || shard1.join("plan.fingerprint").exists(),
        || logs(&logdir),
    );
    std::thread::sleep(Duration::from_millis(1000));
    let task1 = format!("{array}_1");
    let o = cluster.out("scontrol", &["requeue", &task1]);
    ok(&o, "scontrol requeue");
    eprintln!("slurm test: requeued {task1} at {:.1} s", t0.elapsed().as_secs_f64());
    // While it waits to rerun, pretend its first run died on another node and left its lock (as
    // after a node failure): the rerun must clear it, not stop at "in use".
    let log1_path = logdir.join(format!("facegear-slurm-e2e-{array}_1.err"));
    wait_for(
        "the requeued task 1 to be pending again",
        Duration::from_secs(30),
        || {
            let interrupted =
                std::fs::read_to_string(&log1_path).is_ok_and(|t| t.contains("interrupted"));
            interrupted
                && stdout(&cluster.out("squeue", &["-h", "-j", &task1, "-o", "%T"])).trim()
                    == "PENDING"
        },
        || logs(&logdir),
    );
    write(&shard1.join(".lock"), "4000000\nanother-node\n1\n");

    let jobs = format!("{array},{merge}");
    wait_for(
        "the array and the merge job to leave the queue",
        Duration::from_secs(150),
        || {
            let o = cluster.out("squeue", &["-h", "-j", &jobs, "-o", "%i %T"]);
            o.status.success() && stdout(&o).trim().is_empty()
        },
        || {
            format!(
                "squeue: {}\n{}\nslurmctld:\n{}",
                stdout(&cluster.out("squeue", &["-a"])),
                logs(&logdir),
                tail(&dir.join("cluster/log/slurmctld.log"))
            )
        },
    );
    eprintln!("slurm test: all jobs done at {:.1} s", t0.elapsed().as_secs_f64());

    // Task 1 was interrupted, rerun (SLURM_RESTART_COUNT=1) and resumed from what it had committed.
    let log1 = std::fs::read_to_string(&log1_path)
        .unwrap_or_else(|e| panic!("task 1 log: {e}\n{}", logs(&logdir)));
    let restart =
        log1.find("restart 1,").unwrap_or_else(|| panic!("task 1 was not rerun:\n{log1}"));
    assert!(
        log1[..restart].contains("interrupted"),
        "task 1 was not interrupted mid-run by the requeue:\n{log1}"
    );
    assert!(
        log1[restart..]
            .contains("removing the lock left by the previous run (pid 4000000 on another-node)"),
        "{log1}"
    );
    let resumed = log1[restart..]
        .lines()
        .find(|l| l.contains("resuming"))
        .unwrap_or_else(|| panic!("the rerun did not resume:\n{log1}"));
    let done: usize = resumed
        .rsplit(": ")
        .next()
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(
        done > 0 && done < 18,
        "the rerun should start from some but not all of shard 1's 18 jobs: {resumed}"
    );

    // Threads from SLURM_CPUS_PER_TASK; the merge job ran after all tasks and lists them.
    for k in 0..3 {
        assert_eq!(
            manifest(&out.join(format!("shard-{k}-of-3")))["run"]["threads"],
            1,
            "shard {k}: threads should come from SLURM_CPUS_PER_TASK"
        );
    }
    let merged = out.join("merged");
    assert!(
        merged.join("manifest.json").exists(),
        "the merge job wrote nothing:\n{}",
        logs(&logdir)
    );
    let m = manifest(&merged);
    let from = m["merged_from"].as_array().expect("merged_from");
    assert_eq!(from.len(), 3, "{m}");
    assert!(from.iter().all(|f| f["status"] == "complete"), "{m}");

    let reference = reference.wait_with_output().expect("local sweep");
    ok(&reference, "local sweep");
    assert_same_rows(&merged, &local);
    eprintln!("slurm test: done in {:.1} s", t0.elapsed().as_secs_f64());
    drop(cluster);
}

/// Runs the array script `script` for tasks 0..n, then its merge script, with bash here (the
/// scripts are plain bash; Slurm only sets `SLURM_ARRAY_TASK_ID`).
fn run_scripts_locally(script: &Path, n: u32) {
    for k in 0..n {
        let o = Command::new("bash")
            .arg(script)
            .env("SLURM_ARRAY_TASK_ID", k.to_string())
            .env_remove("SLURM_ARRAY_TASK_COUNT")
            .output()
            .unwrap();
        ok(&o, &format!("task {k} of {}", script.display()));
    }
    let merge = script.with_extension("merge.sbatch");
    ok(&Command::new("bash").arg(&merge).output().unwrap(), "the merge script");
}

/// `facegear slurm` of a continuation file (it said "unknown key `continuation`"): the array
/// runs `continue FILE --shard K/N --resume`, one family per backlash value, and the merge job
/// joins them into the local run's branches; more shards than families is exit 2. A 2-D sweep's
/// merge job also runs the pass over neighbouring chains on the merged dataset (it was left
/// pending: the merged table lacked the changes between the shards' chains).
#[test]
fn slurm_scripts_run_continuations_and_the_merge_job_locates_between_chains() {
    let dir = scratch("slurm-cont-pass");
    let cont = crate::common::data("continuation.toml");
    let out = dir.join("cont-out");
    let script = dir.join("cont.sbatch");
    let args = |shards: &str| {
        run(&[
            "slurm",
            cont.to_str().unwrap(),
            "--shards",
            shards,
            "--out",
            out.to_str().unwrap(),
            "--script",
            script.to_str().unwrap(),
        ])
    };
    let o = args("3");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--shards 3") && stderr(&o).contains("2 families"),
        "{}",
        stderr(&o)
    );
    ok(&args("2"), "facegear slurm CONT");
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.contains(&format!(" continue {} --out ", cont.display())), "{text}");
    run_scripts_locally(&script, 2);
    let local = dir.join("cont-local");
    ok(&run(&["continue", cont.to_str().unwrap(), "--out", local.to_str().unwrap()]), "continue");
    let merged = out.join("merged");
    assert_eq!(manifest(&merged)["counts"]["families"], 2);
    assert_eq!(
        crate::common::table_rows(&merged.join("branches"), &[]),
        crate::common::table_rows(&local.join("branches"), &[]),
        "the merged branches are the local run's"
    );

    let small = crate::common::data("small.toml");
    let out = dir.join("map-out");
    let script = dir.join("map.sbatch");
    ok(
        &run(&[
            "slurm",
            small.to_str().unwrap(),
            "--shards",
            "2",
            "--out",
            out.to_str().unwrap(),
            "--script",
            script.to_str().unwrap(),
        ]),
        "facegear slurm SWEEP",
    );
    let merge = std::fs::read_to_string(script.with_extension("merge.sbatch")).unwrap();
    assert!(
        merge.contains(&format!(
            " sweep {} --out {}/merged --resume",
            small.display(),
            out.display()
        )),
        "{merge}"
    );
    run_scripts_locally(&script, 2);
    let merged = out.join("merged");
    let m = manifest(&merged);
    assert_eq!(m["bifurcations"]["pass"]["state"], "complete", "{}", m["bifurcations"]);
    let local = dir.join("map-local");
    crate::common::sweep_ok(&small, &local, &[]);
    let table = |d: &Path| stdout(&run(&["bifurcations", d.to_str().unwrap(), "--json"]));
    assert_eq!(table(&merged), table(&local), "the merged table is the local run's");
}
