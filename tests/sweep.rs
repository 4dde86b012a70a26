//! `facegear sweep`, `plot` and `merge` end to end: the dataset's rows depend only on the sweep
//! file (threads, shards, kills and resumes do not change them), its readers, its figures.

use std::process::Stdio;

use crate::common::{
    data, dataset_rows, dataset_rows_without, facegear, run, scratch, stderr, stdout, sweep_ok,
};

#[test]
fn rows_do_not_depend_on_the_thread_count() {
    let dir = scratch("threads");
    let (one, two) = (dir.join("one"), dir.join("two"));
    sweep_ok(&data("small.toml"), &one, &["--threads", "1"]);
    sweep_ok(&data("small.toml"), &two, &["--threads", "2", "--commit-units", "3"]);
    let (a, b) = (dataset_rows(&one), dataset_rows(&two));
    assert_eq!(a.0.len(), 48, "12 ω × 2 b × 2 directions");
    assert_eq!(a.1.len(), 48 * 24, "24 section points per job");
    assert!(a == b, "--threads 1 and --threads 2 gave different rows");
}

#[test]
fn three_shards_merged_equal_one_run() {
    let dir = scratch("shards");
    let whole = dir.join("whole");
    sweep_ok(&data("small.toml"), &whole, &[]);
    let sharded = dir.join("sharded");
    for k in 0..3 {
        sweep_ok(&data("small.toml"), &sharded, &["--shard", &format!("{k}/3"), "--threads", "1"]);
        assert!(sharded.join(format!("shard-{k}-of-3/manifest.json")).exists());
    }
    // Missing shard: refused, naming it.
    let partial = dir.join("partial");
    let o = run(&[
        "merge",
        sharded.join("shard-0-of-3").to_str().unwrap(),
        sharded.join("shard-2-of-3").to_str().unwrap(),
        "--out",
        partial.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("missing shard(s) 1 of 3"), "{}", stderr(&o));
    let merged = dir.join("merged");
    let o = run(&["merge", sharded.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dataset_rows(&merged) == dataset_rows(&whole), "3 merged shards differ from one run");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("manifest.json")).unwrap())
            .unwrap();
    assert_eq!(manifest["merged_from"].as_array().unwrap().len(), 3);
    assert_eq!(manifest["merged_from"][1]["status"], "complete");
}

#[test]
fn a_shard_of_another_plan_is_refused_by_merge() {
    let dir = scratch("merge-mixed");
    let a = dir.join("a");
    let b = dir.join("b");
    sweep_ok(&data("small.toml"), &a, &["--shard", "0/2"]);
    let other = dir.join("other.toml");
    std::fs::write(
        &other,
        std::fs::read_to_string(data("small.toml")).unwrap().replace("count = 12", "count = 10"),
    )
    .unwrap();
    sweep_ok(&other, &b, &["--shard", "1/2"]);
    let o = run(&[
        "merge",
        a.join("shard-0-of-2").to_str().unwrap(),
        b.join("shard-1-of-2").to_str().unwrap(),
        "--out",
        dir.join("m").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).to_lowercase().contains("fingerprint"), "{}", stderr(&o));
}

#[test]
fn killed_and_resumed_equals_uninterrupted() {
    let dir = scratch("kill");
    let whole = dir.join("whole");
    let started = std::time::Instant::now();
    sweep_ok(&data("independent.toml"), &whole, &[]);
    let wall = started.elapsed();
    let (want_summary, want_points) = dataset_rows(&whole);
    let victim = dir.join("victim");
    let mut kills = 0;
    // Kill moments as fractions of the uninterrupted run's wall time, whatever the machine's speed.
    for fraction in [0.15, 0.35, 0.5, 0.7] {
        let mut child = facegear()
            .args([
                "sweep",
                data("independent.toml").to_str().unwrap(),
                "--out",
                victim.to_str().unwrap(),
                "--resume",
                "--commit-units",
                "1",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(wall.mul_f64(fraction));
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL
            kills += 1;
        }
        let _ = child.wait();
    }
    assert!(kills >= 2, "the sweep finished too fast to be killed ({kills} kills)");
    let o = sweep_ok(&data("independent.toml"), &victim, &["--resume"]);
    let (got_summary, got_points) = dataset_rows(&victim);
    assert_eq!(got_summary.len(), want_summary.len(), "{}", stderr(&o));
    assert!(got_summary == want_summary, "summary rows differ after kill/resume");
    assert!(got_points == want_points, "points rows differ after kill/resume");
}

/// A chain over period-2, quasi-periodic and chaotic motion (ω_h 1.21 – 1.31 of the default
/// model), in segments of `segment` jobs with 2 warm-up runs each.
fn chain_sweep(dir: &std::path::Path, segment: u32) -> std::path::PathBuf {
    let path = dir.join(format!("chain-{segment}.toml"));
    let text = format!(
        "name = \"chain\"\n[grid]\nomega = {{ start = 1.21, stop = 1.31, count = 21 }}\ndirection = \"up\"\n\
         [solver]\nmethod = \"rk4\"\nsteps_per_period = 256\n\
         [analysis]\ntransient_periods = 200\nrecord_periods = 64\nmax_transient_periods = 200\n\
         [plan]\nsegment_length = {segment}\nwarmup = 2\n[output]\nstates = [\"lam\", \"dlam\"]\n"
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// Issue 13: a warm-started chain cut into segments gives the unbroken chain's rows, whatever the
/// segment length, threads or a resume in the middle of the chain (before, each segment
/// restarted from the static equilibrium: every row moved, and with segments of 3 the job at
/// ω_h = 1.27 came out quasi-periodic instead of period-2).
#[test]
fn segmented_chains_give_the_unbroken_chains_rows() {
    let dir = scratch("segments");
    let unbroken = dir.join("unbroken");
    sweep_ok(&chain_sweep(&dir, 21), &unbroken, &["--threads", "1"]);
    let want = dataset_rows_without(&unbroken, &["unit_id"]);
    assert_eq!(want.0.len(), 21);
    let classes = |rows: &[String]| -> Vec<String> {
        rows.iter()
            .map(|r| r.split(' ').find(|f| f.starts_with("class=")).unwrap().to_string())
            .collect()
    };
    let c = classes(&want.0);
    for class in ["class=period-2", "class=chaotic"] {
        assert!(c.iter().any(|x| x == class), "the chain should cross {class}: {c:?}");
    }
    for (segment, threads) in [(5, "2"), (3, "1")] {
        let out = dir.join(format!("seg{segment}"));
        let o = sweep_ok(&chain_sweep(&dir, segment), &out, &["--threads", threads]);
        let log = stderr(&o);
        let got = dataset_rows_without(&out, &["unit_id"]);
        assert_eq!(classes(&got.0), c, "segments of {segment}: classes differ");
        assert!(got == want, "segments of {segment}: rows differ from the unbroken chain's\n{log}");
        assert!(log.contains("chain joins: "), "{log}");
    }
    // Some segments join after their warm-up (the period-2 stretch), others are re-run.
    let o = sweep_ok(&chain_sweep(&dir, 5), &dir.join("seg5-again"), &["--threads", "1"]);
    let log = stderr(&o);
    let joins = log.lines().find(|l| l.contains("chain joins: ")).unwrap();
    assert!(!joins.contains("chain joins: 0 of"), "no segment joined after its warm-up: {joins}");
    assert!(!joins.contains("; 0 job(s) re-run"), "no job was re-run: {joins}");

    // Killed after 4 of 7 units (one part each): the resume re-runs the 4 committed segments
    // for the chain's state and gives the same rows.
    let out = dir.join("resumed");
    sweep_ok(&chain_sweep(&dir, 3), &out, &["--threads", "1", "--commit-units", "1"]);
    let mut parts: Vec<_> = std::fs::read_dir(out.join("summary"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".parquet"))
        .collect();
    parts.sort();
    assert_eq!(parts.len(), 7, "{parts:?}");
    for name in &parts[4..] {
        std::fs::remove_file(out.join("summary").join(name)).unwrap();
        std::fs::remove_file(out.join("points").join(name)).unwrap();
    }
    let o = sweep_ok(&chain_sweep(&dir, 3), &out, &["--threads", "2", "--resume"]);
    let log = stderr(&o);
    assert!(log.contains("re-running 4 committed chain segment(s)"), "{log}");
    assert!(dataset_rows_without(&out, &["unit_id"]) == want, "resumed rows differ\n{log}");
}

#[test]
fn an_existing_dataset_is_not_overwritten_and_another_plan_is_not_resumed() {
    let dir = scratch("existing");
    let out = dir.join("d");
    sweep_ok(&data("small.toml"), &out, &[]);
    let before = dataset_rows(&out);
    let o = run(&["sweep", data("small.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
    let o = run(&[
        "sweep",
        data("independent.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--resume",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("different plan"), "{}", stderr(&o));
    assert!(dataset_rows(&out) == before);
    // Resuming a complete dataset does nothing and succeeds.
    sweep_ok(&data("small.toml"), &out, &["--resume"]);
    assert!(dataset_rows(&out) == before);
}

#[test]
fn the_manifest_records_what_made_the_dataset() {
    let dir = scratch("manifest");
    let out = dir.join("d");
    sweep_ok(&data("small.toml"), &out, &[]);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["sweep"]["text"], std::fs::read_to_string(data("small.toml")).unwrap());
    assert_eq!(m["resolved"]["params"]["zeta_m"], 0.054293647245762265);
    assert_eq!(m["resolved"]["solver"]["method"], "rk4");
    assert_eq!(m["resolved"]["analysis"]["record_periods"], 24);
    assert!(m["engine"]["version"].is_string() && m["engine"]["git_revision"].is_string());
    assert!(m["run"]["started"].is_string() && m["run"]["finished"].is_string());
    let total: u64 =
        m["counts"]["status"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum();
    assert_eq!(total, 48);
}

#[test]
fn the_paper_regimes_sweep_finds_the_four_regimes() {
    let dir = scratch("paper");
    let out = dir.join("d");
    sweep_ok(&crate::common::repo().join("sweeps/paper-regimes.toml"), &out, &[]);
    let (summary, _) = dataset_rows(&out);
    let want =
        [(1.03, "period-1"), (1.22, "period-2"), (1.95, "quasi-periodic"), (2.05, "chaotic")];
    assert_eq!(summary.len(), 4);
    for (omega, class) in want {
        let tag = format!("omega={:016x} ", f64::to_bits(omega));
        let row = summary
            .iter()
            .find(|r| r.contains(&tag))
            .unwrap_or_else(|| panic!("no row for {omega}"));
        assert!(row.contains(&format!("class={class} ")), "ω_h = {omega}: {row}");
        assert!(row.contains("status=ok "), "{row}");
    }
}

#[test]
fn python_readers_read_the_dataset_as_is() {
    let dir = scratch("readers");
    let out = dir.join("d");
    sweep_ok(&data("small.toml"), &out, &["--commit-units", "4"]);
    let have = std::process::Command::new("python3")
        .args(["-c", "import pyarrow, polars, duckdb"])
        .status()
        .is_ok_and(|s| s.success());
    if !have {
        assert!(
            std::env::var("CI").is_err(),
            "CI must have pyarrow, polars and duckdb (.ci/run installs them)"
        );
        eprintln!("SKIPPED python_readers_read_the_dataset_as_is: pyarrow/polars/duckdb not installed (bash .ci/run installs them)");
        return;
    }
    let o = std::process::Command::new("python3")
        .arg(crate::common::repo().join("tests/readers.py"))
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "readers.py failed:\n{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("pyarrow ok, polars ok, duckdb ok"));
}

#[test]
fn plots_are_written_for_1d_and_2d_grids() {
    let dir = scratch("plots");
    let out = dir.join("d");
    sweep_ok(&data("small.toml"), &out, &[]);
    let o = run(&["plot", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "bifurcation-b2.0000.png",
        "bifurcation-b2.8932.png",
        "regime-map-up.png",
        "regime-map-down.png",
    ] {
        let bytes = std::fs::read(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!(&bytes[1..4], b"PNG", "{f}");
    }
    let o = run(&["plot", dir.join("nothing-here").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
}

/// `facegear bifurcations DIR` says what a directory without a sweep's bifurcation table is and
/// what to run, exit 2 (it used to print "(no bifurcations located)", exit 0): a continuation
/// dataset, a basins run, a sweep with `locate = false`, a chain along `zeta_m` at one ω_h and
/// one b (nothing located along it). A merged 2-D map whose pass has not run lists its chains'
/// rows and says the pass is pending with the command that runs it; after that command, no note.
#[test]
fn bifurcations_says_what_a_dataset_without_a_complete_table_is() {
    let dir = scratch("bifurcations-kinds");
    let table = |d: &std::path::Path| run(&["bifurcations", d.to_str().unwrap()]);
    let refused = |d: &std::path::Path, want: &str| {
        let o = table(d);
        assert_eq!(o.status.code(), Some(2), "{}: {}{}", d.display(), stdout(&o), stderr(&o));
        assert!(stderr(&o).contains(want), "{}: {}", d.display(), stderr(&o));
        assert!(stdout(&o).is_empty(), "{}", stdout(&o));
    };
    let cont = dir.join("cont");
    let o = run(&[
        "continue",
        data("continuation.toml").to_str().unwrap(),
        "--out",
        cont.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    refused(&cont, "is a continuation dataset");
    refused(&cont, "/branches/");

    let basins = dir.join("basins");
    let o = run(&[
        "basins",
        "--omega",
        "1.26",
        "--solver",
        "rk8",
        "--max-step",
        "0.4",
        "--transient",
        "100",
        "--record",
        "16",
        "--grid",
        "2x2",
        "--format",
        "png",
        "--out",
        basins.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    refused(&basins, "is a basins run");

    let off_file = dir.join("off.toml");
    let text = std::fs::read_to_string(data("small.toml")).unwrap();
    std::fs::write(
        &off_file,
        text.replace("record_periods = 24", "record_periods = 24\nlocate = false"),
    )
    .unwrap();
    let off = dir.join("off");
    sweep_ok(&off_file, &off, &[]);
    refused(&off, "locate = false");

    let zeta_file = dir.join("zeta.toml");
    std::fs::write(
        &zeta_file,
        "name = \"zeta\"\n[grid]\nomega = [1.22]\nzeta_m = { start = 0.04, stop = 0.08, count = 3 }\n\
         chain = \"zeta_m\"\ndirection = \"up\"\n[solver]\nmethod = \"rk4\"\nsteps_per_period = 64\n\
         [analysis]\ntransient_periods = 40\nrecord_periods = 16\nlyapunov = false\n",
    )
    .unwrap();
    let zeta = dir.join("zeta");
    sweep_ok(&zeta_file, &zeta, &[]);
    refused(&zeta, "location along zeta_m is not supported");

    let sharded = dir.join("sharded");
    for k in 0..2 {
        sweep_ok(&data("small.toml"), &sharded, &["--shard", &format!("{k}/2")]);
    }
    let shard = table(&sharded.join("shard-0-of-2"));
    assert!(shard.status.success(), "{}", stderr(&shard));
    assert!(
        stdout(&shard).contains("note: partial: 24 of 48 jobs (shard 0 of 2)"),
        "{}",
        stdout(&shard)
    );
    assert!(
        stdout(&shard).contains("note: pass pending") && stdout(&shard).contains("facegear merge"),
        "{}",
        stdout(&shard)
    );
    let merged = dir.join("merged");
    let o = run(&["merge", sharded.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = table(&merged);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let note = text
        .lines()
        .find(|l| l.starts_with("note: pass pending"))
        .unwrap_or_else(|| panic!("{text}"));
    assert!(!text.contains("partial"), "{text}");
    let (_, command) = note.split_once("run `facegear ").unwrap_or_else(|| panic!("{note}"));
    let words: Vec<&str> = command.trim_end_matches('`').split_whitespace().collect();
    assert_eq!(words[..2], ["sweep", data("small.toml").to_str().unwrap()], "{note}");
    let o = run(&words);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = table(&merged);
    assert!(o.status.success() && !stdout(&o).contains("note:"), "{}", stdout(&o));
    // The JSON rows are the same; the notes go to stderr.
    let o = run(&["bifurcations", sharded.join("shard-1-of-2").to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(serde_json::from_str::<serde_json::Value>(&stdout(&o)).unwrap().is_array());
    assert!(stderr(&o).contains("note: pass pending"), "{}", stderr(&o));
}

/// Bytes of every file below `dir`.
fn bytes_below(dir: &std::path::Path) -> u64 {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| if p.is_dir() { bytes_below(&p) } else { p.metadata().unwrap().len() })
        .sum()
}

/// `sweep --dry-run` names the directory the sweep would write (`--out`, a shard's own below it;
/// it printed the file's `[output] dir`), writes nothing there, and its size estimate is within
/// 2× of what the sweep writes (it was 5.1 MB for the small sweep's 0.25 MB); with
/// `initial_states` the points rows of further attractors are counted as a range.
#[test]
fn dry_run_names_the_output_and_estimates_its_size() {
    let dir = scratch("dry-run-size");
    let out = dir.join("out");
    let dry = |file: &std::path::Path, extra: &[&str]| {
        let mut args =
            vec!["sweep", file.to_str().unwrap(), "--dry-run", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = run(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(!out.exists(), "a dry run wrote {}", out.display());
        stdout(&o)
    };
    let mb = |text: &str| -> f64 {
        let line = text.lines().find(|l| l.starts_with("output size: about ")).unwrap();
        line["output size: about ".len()..].split(' ').next().unwrap().parse().unwrap()
    };
    let text = dry(&data("small.toml"), &[]);
    assert!(text.contains(&format!("MB in {}", out.display())), "{text}");
    let shard = dry(&data("small.toml"), &["--shard", "1/2"]);
    assert!(shard.contains(&format!("MB in {}", out.join("shard-1-of-2").display())), "{shard}");
    assert!(shard.contains("points rows: 576"), "{shard}");
    sweep_ok(&data("small.toml"), &out, &[]);
    let written = bytes_below(&out) as f64 / 1e6;
    let estimate = mb(&text);
    assert!(estimate < 2.0 * written && written < 2.0 * estimate, "{estimate} MB for {written} MB");

    let multi = dir.join("multi.toml");
    let small = std::fs::read_to_string(data("small.toml")).unwrap();
    std::fs::write(
        &multi,
        small.replace("record_periods = 24", "record_periods = 24\ninitial_states = 3"),
    )
    .unwrap();
    let _ = std::fs::remove_dir_all(&out);
    let text = dry(&multi, &[]);
    assert!(text.contains("points rows: 1152 of the usual starts, up to 3456"), "{text}");
}

/// `sweep --dry-run` calibrates its time on a sample of the units run as the sweep runs them
/// (it ran the grid's first and last job from the static equilibrium and assumed the nominal
/// transient + record for every job): chain segments with their warm-ups, and the periods the
/// jobs integrate counted (settling extensions, the extra starts of `initial_states`).
#[test]
fn dry_run_calibrates_on_a_sample_of_units_and_counts_the_periods() {
    let dir = scratch("dry-run-time");
    let small = std::fs::read_to_string(data("small.toml")).unwrap();
    let dry = |name: &str, text: &str| -> (u64, u64, u64, u64) {
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        let out = dir.join("out");
        let o =
            run(&["sweep", file.to_str().unwrap(), "--dry-run", "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = stdout(&o);
        let num = |after: &str| -> u64 {
            let at = text.find(after).unwrap_or_else(|| panic!("{after:?} not in\n{text}"));
            let digits: String = text[at + after.len()..]
                .chars()
                .skip_while(|c| *c == ' ')
                .take_while(|c| c.is_ascii_digit())
                .collect();
            digits.parse().unwrap_or_else(|_| panic!("no number after {after:?} in\n{text}"))
        };
        let line = text.lines().find(|l| l.starts_with("estimated time: ")).unwrap();
        let field = |word: &str| -> u64 {
            let before = &line[..line.find(word).unwrap_or_else(|| panic!("{word:?}: {line}"))];
            before.trim_end().rsplit(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap()
        };
        (
            num("periods integrated:"),
            field("periods counted"),
            field("calibration job(s)"),
            field("warm-up run(s)"),
        )
    };
    // 48 jobs of 4 chains in 12 segments of 4, 16 warm-up runs, 60 + 24 periods each.
    let capped =
        small.replace("record_periods = 24", "record_periods = 24\nmax_transient_periods = 60");
    let (nominal, counted, jobs, warmups) = dry("capped.toml", &capped);
    assert_eq!(nominal, (48 + 16) * 84);
    assert_eq!(counted, nominal, "no transient extension: every job and warm-up 84 periods");
    assert_eq!(jobs, 8 * 3, "three jobs of each of eight sampled segments");
    assert!(warmups > 0 && warmups % 2 == 0, "later segments' warm-ups run: {warmups}");
    let (nominal, settled, ..) = dry("settling.toml", &small);
    assert!(settled >= nominal, "settling only extends: {settled} < {nominal}");
    let multi = capped.replace("record_periods = 24", "record_periods = 24\ninitial_states = 3");
    let (nominal, counted, ..) = dry("multi.toml", &multi);
    assert!(counted > nominal, "the extra starts' periods are counted: {counted} <= {nominal}");
}
