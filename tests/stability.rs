//! `facegear stability` end to end: the damped Mathieu equation's principal tongue against an
//! independent SciPy Floquet computation, the default pair's linear mesh against `response`'s
//! own multipliers at b = 0, rows that do not depend on threads, shards or a kill and
//! `--resume`, bad input refused with exit 2 naming the key, the chart and the report.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use crate::common::{data, facegear, run, scratch, stderr, stdout, table_rows};

/// One located boundary: (value, omega, type, mu_re, mu_im).
type BoundaryRow = (f64, f64, String, f64, f64);

/// The rows of `dir/boundaries/*.parquet`, sorted by value then ω.
fn boundaries(dir: &Path) -> Vec<BoundaryRow> {
    use arrow_array::{Array, Float64Array, StringArray};
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir.join("boundaries")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "parquet") {
            continue;
        }
        let reader = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(&path).unwrap())
            .unwrap()
            .build()
            .unwrap();
        for batch in reader {
            let b = batch.unwrap();
            let f = |name: &str| {
                b.column_by_name(name)
                    .unwrap()
                    .as_any()
                    .downcast_ref::<Float64Array>()
                    .unwrap()
                    .clone()
            };
            let kind = b
                .column_by_name("type")
                .unwrap()
                .as_any()
                .downcast_ref::<StringArray>()
                .unwrap()
                .clone();
            let (value, omega, re, im) = (f("value"), f("omega"), f("mu_re"), f("mu_im"));
            for i in 0..b.num_rows() {
                assert!(!re.is_null(i));
                out.push((
                    value.value(i),
                    omega.value(i),
                    kind.value(i).to_string(),
                    re.value(i),
                    im.value(i),
                ));
            }
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    out
}

fn stability_ok(file: &Path, out: &Path, extra: &[&str]) {
    let mut args = vec!["stability", file.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "facegear {args:?} failed ({:?}): {}", o.status.code(), stderr(&o));
}

/// Both tables' rows, canonical.
fn rows(dir: &Path) -> (Vec<String>, Vec<String>) {
    (table_rows(&dir.join("stability"), &[]), table_rows(&dir.join("boundaries"), &[]))
}

/// The principal tongue's edges of x'' + 2ζx' + (1 + ε cos ωt)x = 0 at four ε: within 1e-6 of
/// SciPy's (DOP853 at rtol 1e-12, the roots of 1 + tr Φ + det Φ: tests/reference/
/// mathieu_tongue.py), typed flip with the multiplier at −1, one tongue per line.
#[test]
fn the_mathieu_tongue_edges_match_an_independent_floquet_computation() {
    let out = scratch("stability-mathieu");
    stability_ok(&data("stability-mathieu.toml"), &out, &[]);
    let reference: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(data("stability-mathieu-reference.json")).unwrap(),
    )
    .unwrap();
    let got = boundaries(&out);
    let lines = reference["lines"].as_array().unwrap();
    assert_eq!(got.len(), 2 * lines.len(), "{got:?}");
    let mut worst = 0.0f64;
    for line in lines {
        let eps = line["eps"].as_f64().unwrap();
        let want: Vec<f64> =
            line["edges"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let mine: Vec<&BoundaryRow> = got.iter().filter(|b| b.0 == eps).collect();
        assert_eq!(mine.len(), want.len(), "eps {eps}: {mine:?}");
        for (b, w) in mine.iter().zip(&want) {
            let err = (b.1 - w).abs();
            worst = worst.max(err);
            assert!(err < 1e-6, "eps {eps}: edge {} vs SciPy {w} ({err:.1e})", b.1);
            assert_eq!(b.2, "flip");
            assert!((b.3 + 1.0).abs() < 1e-6 && b.4 == 0.0, "{b:?}");
        }
    }
    eprintln!("Mathieu tongue edges: largest difference from SciPy {worst:.1e}");
    assert!(out.join("stability.png").is_file() && out.join("stability.svg").is_file());
    let svg = std::fs::read_to_string(out.join("stability.svg")).unwrap();
    assert!(
        svg.contains("flip: mu &lt; -1") || svg.contains("flip: mu < -1"),
        "the legend names the flip cells"
    );
    // The report carries the chart inline and the boundaries.
    let o = run(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("stability report") && html.contains("<svg") && html.contains("1.9067865"),
        "report"
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["format"], "facegear-stability/1");
    assert_eq!(manifest["resolved"]["stability"]["system"]["name"], "mathieu");
    assert_eq!(manifest["counts"]["boundaries"], 8);
    assert!(
        manifest["engine"]["git_revision"].is_string() && manifest["sweep"]["text"].is_string()
    );
}

/// The linear mesh's chart cell at (ω_h, eps_scale = 1) has the spectral radius of
/// `response --backlash 0`'s Floquet multipliers (the face gear with b = 0 is the linear mesh),
/// by a different route (the response's settled-orbit monodromy).
#[test]
fn the_linear_mesh_cell_has_the_multipliers_of_the_linear_pair() {
    let dir = scratch("stability-linear-vs-response");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("one.toml");
    std::fs::write(
        &file,
        "name = \"one\"\n[solver]\nmethod = \"rk8\"\nmax_step = 0.1\n[stability]\nomega = [1.6, 2.5]\nparam = \"eps_scale\"\nvalues = [1.0]\nmesh = \"linear\"\n",
    )
    .unwrap();
    let out = dir.join("out");
    stability_ok(&file, &out, &[]);
    let cells =
        table_rows(&out.join("stability"), &["message", "critical", "mu_re", "mu_im", "eps_scale"]);
    assert_eq!(cells.len(), 2, "{cells:?}");
    for (w, line) in [(1.6, &cells[0]), (2.5, &cells[1])] {
        let rho_bits = line.split("rho=").nth(1).unwrap().split(' ').next().unwrap();
        let rho = f64::from_bits(u64::from_str_radix(rho_bits, 16).unwrap());
        let o = run(&[
            "response",
            "--backlash",
            "0",
            "--omega",
            &w.to_string(),
            "--solver",
            "rk8",
            "--max-step",
            "0.1",
            "--transient",
            "200",
            "--record",
            "32",
            "--json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        assert_eq!(j["class"], "period-1", "{w}");
        let m = &j["multipliers"][0];
        let radius = m[0].as_f64().unwrap().hypot(m[1].as_f64().unwrap());
        assert!((radius - rho).abs() < 1e-9, "ω {w}: chart ρ {rho}, response |μ| {radius}");
    }
}

/// Starts `facegear stability FILE --out OUT extra...` in the background.
fn spawn(file: &Path, out: &Path, extra: &[&str]) -> std::process::Child {
    facegear()
        .arg("stability")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn facegear")
}

fn line_files(dir: &Path) -> usize {
    std::fs::read_dir(dir.join("stability"))
        .map(|d| {
            d.filter_map(Result::ok)
                .filter(|e| e.file_name().to_string_lossy().ends_with(".parquet"))
                .count()
        })
        .unwrap_or(0)
}

/// The default pair's linear mesh over its principal tongue: identical rows at 1 and 2 threads,
/// from three shards merged, and after a SIGKILL in the middle of the run and `--resume`.
#[test]
fn rows_do_not_depend_on_threads_shards_or_a_kill_and_resume() {
    let file = data("stability-gear.toml");
    let base = scratch("stability-rows");
    let one = base.join("one");
    stability_ok(&file, &one, &["--threads", "1"]);
    let want = rows(&one);
    assert_eq!(want.0.len(), 8 * 17);
    let b = boundaries(&one);
    assert!(b.len() >= 10 && b.iter().all(|r| r.2 == "flip"), "{b:?}");
    assert!(b.iter().all(|r| r.1 > 2.35 && r.1 < 2.7), "{b:?}");

    let two = base.join("two");
    stability_ok(&file, &two, &["--threads", "2"]);
    assert_eq!(rows(&two), want, "2 threads");

    let sharded = base.join("sharded");
    for k in 0..3 {
        stability_ok(&file, &sharded, &["--shard", &format!("{k}/3"), "--threads", "1"]);
    }
    let merged = base.join("merged");
    let o = run(&["merge", sharded.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "merge: {}", stderr(&o));
    assert_eq!(rows(&merged), want, "three shards merged");
    assert!(merged.join("stability.png").is_file());

    // SIGKILL once the first line is written, then --resume.
    let killed = base.join("killed");
    let mut child = spawn(&file, &killed, &["--threads", "1"]);
    let start = Instant::now();
    while line_files(&killed) == 0 && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(1));
    }
    // SAFETY: kill(2) with a pid we spawned and own.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGKILL) }, 0);
    let _ = child.wait();
    let at_kill = line_files(&killed);
    assert!((1..8).contains(&at_kill), "{at_kill} of 8 lines written when killed");
    let o = run(&["stability", file.to_str().unwrap(), "--out", killed.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "without --resume: {}", stderr(&o));
    assert!(stderr(&o).contains("--resume"));
    stability_ok(&file, &killed, &["--resume", "--threads", "2"]);
    assert_eq!(rows(&killed), want, "after a kill and --resume");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(killed.join("manifest.json")).unwrap())
            .unwrap();
    assert_eq!(m["run"]["lines_run"].as_u64(), Some(8 - at_kill as u64));
}

/// Bad input: exit 2 naming the key, before anything is written.
#[test]
fn bad_input_is_refused_naming_the_key() {
    let dir = scratch("stability-bad");
    std::fs::create_dir_all(&dir).unwrap();
    let good = std::fs::read_to_string(data("stability-gear.toml")).unwrap();
    let cases: [(&str, &str, &str); 5] = [
        ("param = \"eps_scale\"", "param = \"eps\"", "stability.param"),
        ("mesh = \"linear\"", "mesh = \"exact\"", "stability.mesh"),
        ("method = \"rk4\"", "method = \"gear\"", "solver.method"),
        ("count = 17", "count = 0", "stability.omega"),
        ("mesh = \"linear\"", "mesh = \"linear\"\nzeta = 0.1", "stability.zeta"),
    ];
    for (i, (from, to, key)) in cases.iter().enumerate() {
        let text = good.replace(from, to);
        assert_ne!(text, good);
        let file = dir.join(format!("bad{i}.toml"));
        std::fs::write(&file, text).unwrap();
        let out: PathBuf = dir.join(format!("out{i}"));
        let o = run(&["stability", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{to}: {}", stderr(&o));
        assert!(stderr(&o).contains(key), "{to}: {}", stderr(&o));
        assert!(!out.exists(), "{to}: wrote {}", out.display());
    }
    // Resuming into a chart of another file is refused.
    let out = dir.join("other");
    let small = dir.join("small.toml");
    std::fs::write(&small, good.replace("count = 8", "count = 1")).unwrap();
    stability_ok(&small, &out, &[]);
    let o = run(&[
        "stability",
        data("stability-gear.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--resume",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}
