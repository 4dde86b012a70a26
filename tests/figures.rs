//! `facegear plot` and `facegear report` end to end: PNG and SVG figures of a dataset, SVGs that
//! parse as XML and render non-blank in headless Chromium, a self-contained report page that
//! renders without console errors, partial datasets marked and replotted after `--resume`,
//! datasets without `lam`.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::{data, run, scratch, stderr, stdout, sweep_ok};

/// Headless Chromium (Debian's `chromium`, installed by `.ci/run`).
fn chromium() -> PathBuf {
    for c in ["/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"] {
        if Path::new(c).exists() {
            return PathBuf::from(c);
        }
    }
    panic!(
        "these tests render figures in headless Chromium: install it with \
         `apt-get update && apt-get install -y chromium` (.ci/run does)"
    );
}

/// Renders `page` (a local file) headless to a PNG screenshot; returns (PNG bytes, stderr).
pub(crate) fn screenshot(page: &Path, work: &Path) -> (Vec<u8>, String) {
    let profile =
        work.join(format!("chromium-profile-{}", page.file_name().unwrap().to_string_lossy()));
    let _ = std::fs::remove_dir_all(&profile);
    std::fs::create_dir_all(&profile).unwrap();
    let shot = work.join(format!("{}.screenshot.png", page.file_name().unwrap().to_string_lossy()));
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    let o = Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--enable-logging=stderr",
            "--v=0",
            "--window-size=1600,1200",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(&url)
        .output()
        .expect("start chromium");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let bytes = std::fs::read(&shot)
        .unwrap_or_else(|e| panic!("chromium wrote no screenshot of {url} ({e}):\n{err}"));
    (bytes, err)
}

/// Decodes an 8-bit PNG to (width, height, RGB(A) bytes, channels).
fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>, usize) {
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().expect("PNG");
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).expect("PNG frame");
    buf.truncate(info.buffer_size());
    let channels = info.color_type.samples();
    (info.width, info.height, buf, channels)
}

/// Fraction of pixels that are not near-white, and whether more than one non-white colour shows.
pub(crate) fn ink(bytes: &[u8]) -> (f64, bool) {
    let (w, h, buf, ch) = decode(bytes);
    let mut inked = 0usize;
    let mut colours = std::collections::BTreeSet::new();
    for px in buf.chunks(ch) {
        if px[..3].iter().any(|&v| v < 235) {
            inked += 1;
            if colours.len() < 8 {
                colours.insert([px[0] / 32, px[1] / 32, px[2] / 32]);
            }
        }
    }
    (inked as f64 / (f64::from(w) * f64::from(h)), colours.len() > 1)
}

fn well_formed_svg(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{} is not XML: {e}", path.display()));
    assert_eq!(doc.root_element().tag_name().name(), "svg", "{}", path.display());
}

#[test]
fn plot_writes_png_and_svg_that_validate_and_render() {
    let dir = scratch("fig-both");
    let out = dir.join("d");
    sweep_ok(&data("small.toml"), &out, &[]);
    let o = run(&["plot", out.to_str().unwrap(), "--format", "both"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for stem in [
        "bifurcation-b2.0000",
        "bifurcation-b2.8932",
        "frequency-response-b2.0000",
        "frequency-response-b2.8932",
        "regime-map-up",
        "regime-map-down",
        "contact-map-up",
        "contact-map-down",
    ] {
        let png = std::fs::read(out.join(format!("{stem}.png")))
            .unwrap_or_else(|e| panic!("{stem}: {e}"));
        assert_eq!(&png[1..4], b"PNG", "{stem}");
        well_formed_svg(&out.join(format!("{stem}.svg")));
        assert!(stdout(&o).contains(&format!("{stem}.svg")), "{}", stdout(&o));
    }
    // A complete dataset is not marked partial.
    assert!(!stderr(&o).contains("partial"), "{}", stderr(&o));
    // A real renderer draws the SVG: not blank, more than one colour.
    let (shot, err) = screenshot(&out.join("bifurcation-b2.0000.svg"), &dir);
    let (inked, colourful) = ink(&shot);
    assert!(inked > 0.01 && colourful, "blank SVG rendering ({inked}):\n{err}");

    // --size and --out.
    let other = dir.join("figs");
    let o = run(&[
        "plot",
        out.to_str().unwrap(),
        "--format",
        "png",
        "--size",
        "800x600",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (w, h, _, _) = decode(&std::fs::read(other.join("regime-map-up.png")).unwrap());
    assert_eq!((w, h), (800, 600));
    assert!(!other.join("regime-map-up.svg").exists());
    for bad in
        [&["--size", "0x600"][..], &["--size", "800"], &["--format", "gif"], &["--state", "nosuch"]]
    {
        let mut args = vec!["plot", out.to_str().unwrap()];
        args.extend_from_slice(bad);
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
        let flag = bad[0];
        assert!(stderr(&o).contains(flag), "{bad:?}: {}", stderr(&o));
    }
}

#[test]
fn report_is_self_contained_and_renders_without_console_errors() {
    let dir = scratch("fig-report");
    let out = dir.join("d");
    // sweep --plot writes the figures and the report.
    let o = sweep_ok(&data("small.toml"), &out, &["--plot"]);
    assert!(stderr(&o).contains("report.html"), "{}", stderr(&o));
    let o = run(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = out.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();
    for want in
        ["<svg", "regime map", "bifurcation diagram", "period-1", "single-sided", "Settings"]
    {
        assert!(html.contains(want), "report lacks {want:?}");
    }
    // No network: nothing is loaded from elsewhere.
    for bad in ["src=\"http", "href=\"http", "<script", "@import", "url("] {
        assert!(!html.contains(bad), "report contains {bad:?}");
    }
    // The bifurcation heading tells the located rows from the grid-bracketed candidates (it
    // said "Located bifurcations (N)" of all N rows).
    let o = run(&["bifurcations", out.to_str().unwrap(), "--json"]);
    let rows: Vec<serde_json::Value> = serde_json::from_str(&stdout(&o)).unwrap();
    let located = rows
        .iter()
        .filter(|r| r["trials"].as_u64().unwrap() > 0 && r["type"] != "unresolved")
        .count();
    let heading = format!(
        "<h2>Bifurcations ({} rows: {located} located, {} candidates or unresolved)</h2>",
        rows.len(),
        rows.len() - located
    );
    assert!(!rows.is_empty() && html.contains(&heading), "no {heading:?} in the report");
    let (shot, err) = screenshot(&page, &dir);
    let (inked, colourful) = ink(&shot);
    assert!(inked > 0.02 && colourful, "blank report rendering ({inked}):\n{err}");
    let console: Vec<&str> = err.lines().filter(|l| l.contains("CONSOLE")).collect();
    assert!(console.is_empty(), "console messages: {console:?}");
    let o = run(&["report", dir.join("nothing-here").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
}

/// Removes the last committed summary part (and its points part) and clears `run.finished`:
/// what a dataset looks like after a kill.
fn truncate_like_a_kill(dir: &Path) {
    let mut parts: Vec<PathBuf> = std::fs::read_dir(dir.join("summary"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
        .collect();
    parts.sort();
    assert!(parts.len() >= 2, "need at least two parts: {parts:?}");
    for p in &parts[parts.len() / 2..] {
        std::fs::remove_file(p).unwrap();
        std::fs::remove_file(dir.join("points").join(p.file_name().unwrap())).unwrap();
    }
    let path = dir.join("manifest.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    m["run"]["finished"] = serde_json::Value::Null;
    m["counts"] = serde_json::Value::Null;
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

#[test]
fn partial_datasets_are_marked_and_replotted_after_resume() {
    let dir = scratch("fig-partial");
    let out = dir.join("d");
    sweep_ok(&data("small.toml"), &out, &["--commit-units", "2"]);
    let complete = std::fs::read(out.join("regime-map-up.png")).ok();
    assert!(complete.is_none(), "no figures without --plot");
    truncate_like_a_kill(&out);
    let o = run(&["plot", out.to_str().unwrap(), "--format", "png"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = stderr(&o);
    assert!(log.contains("partial: ") && log.contains(" of 48 jobs"), "{log}");
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("figures.json")).unwrap()).unwrap();
    assert!(rec["partial"].as_str().unwrap().starts_with("partial: "), "{rec}");
    // Which parts survive the kill depends on the order the jobs finished in: when only one
    // direction survives, the map has no `-up`/`-down` suffix; when only one backlash value
    // survives, the dataset is one-dimensional and its figure is the bifurcation diagram.
    let drawn = |prefix: &str| -> Vec<PathBuf> {
        rec["files"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| PathBuf::from(f.as_str().unwrap()))
            .filter(|f| {
                let name = f.file_name().unwrap().to_str().unwrap();
                name.starts_with(prefix) && name.ends_with(".png")
            })
            .collect()
    };
    let mut maps = drawn("regime-map");
    if maps.is_empty() {
        maps = drawn("bifurcation");
    }
    assert!(!maps.is_empty(), "no figure drawn from the partial dataset: {rec}");
    let partial_map = maps.iter().find(|f| f.ends_with("regime-map-up.png")).unwrap_or(&maps[0]);
    let partial_png = std::fs::read(partial_map).unwrap();
    // The note is drawn in red in the title band (top-left).
    let (w, _, buf, ch) = decode(&partial_png);
    let red = (0..50u32)
        .flat_map(|y| (0..500u32).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let i = (y * w + x) as usize * ch;
            buf[i] > 150 && buf[i + 1] < 90 && buf[i + 2] < 90
        })
        .count();
    assert!(red > 50, "no red partial note ({red} px)");

    // Resume completes the sweep and redraws the stale figures (without --plot).
    let o = sweep_ok(&data("small.toml"), &out, &["--resume"]);
    assert!(stderr(&o).contains("replotting"), "{}", stderr(&o));
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("figures.json")).unwrap()).unwrap();
    assert!(rec["partial"].is_null(), "{rec}");
    assert_eq!(rec["rows"], 48);
    let fresh = std::fs::read(out.join("regime-map-up.png")).unwrap();
    assert_ne!(fresh, partial_png);
    assert!(!out.join("regime-map-up.svg").exists(), "replotted with the recorded formats");
    assert!(out.join("regime-map-down.png").exists());
    assert!(!out.join("regime-map.png").exists(), "a stale figure of the partial plot remains");

    // A single shard is partial too.
    let shard = dir.join("shard");
    sweep_ok(&data("small.toml"), &shard, &["--shard", "0/2"]);
    let o = run(&["plot", shard.join("shard-0-of-2").to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("(shard 0 of 2)"), "{}", stderr(&o));
}

#[test]
fn plot_without_lam_draws_the_stored_state() {
    let dir = scratch("fig-nolam");
    let sweep = dir.join("nolam.toml");
    let text = std::fs::read_to_string(data("small.toml")).unwrap();
    std::fs::write(&sweep, text.replace("states = \"all\"", "states = [\"dlam\"]")).unwrap();
    let out = dir.join("d");
    sweep_ok(&sweep, &out, &[]);
    let o = run(&["plot", out.to_str().unwrap(), "--format", "svg"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("no `lam` column"), "{}", stderr(&o));
    let svg = std::fs::read_to_string(out.join("bifurcation-b2.0000.svg")).unwrap();
    assert!(svg.contains("(dlam) at the Poincaré section"), "{}", &svg[..400]);
    let o = run(&["plot", out.to_str().unwrap(), "--state", "lam"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--state lam") && stderr(&o).contains("dlam"), "{}", stderr(&o));
}

#[test]
fn response_out_writes_svg_on_request() {
    let dir = scratch("fig-response");
    let o = run(&[
        "response",
        "--omega",
        "1.22",
        "--solver",
        "rk4",
        "--transient",
        "100",
        "--record",
        "32",
        "--out",
        dir.to_str().unwrap(),
        "--format",
        "svg",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    well_formed_svg(&dir.join("response.svg"));
    assert!(!dir.join("response.png").exists());
    assert!(stdout(&o).contains("response.svg"));
}

/// A sweep over the pinion speed (`[grid] rpm` with a physical set): one bifurcation diagram
/// and one frequency response against rpm, the located period doubling marked at its speed —
/// not one figure per ω_h and a map of rpm against ω_h (ω_h is the speed times a constant).
#[test]
fn a_sweep_over_rpm_plots_against_the_speed() {
    let dir = scratch("fig-rpm");
    let phys: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data("params/dimensional.json")).unwrap())
            .unwrap();
    let mut text = String::from("name = \"rpm\"\n[model.physical]\n");
    for (k, v) in phys.as_object().unwrap().iter().filter(|(k, _)| !k.starts_with('_')) {
        text.push_str(&format!("{k} = {v}\n"));
    }
    // ω_h 1.09–1.25 over 6300–7200 rpm: the period doubling at ω_h = 1.1577 (6684 rpm).
    text.push_str(
        "[grid]\nrpm = { start = 6300.0, stop = 7200.0, count = 10 }\ndirection = \"up\"\n\
         [solver]\nmethod = \"rk4\"\nsteps_per_period = 128\n\
         [analysis]\ntransient_periods = 100\nrecord_periods = 32\nlocate_tol = 1e-4\n\
         [plan]\nsegment_length = 10\n",
    );
    let file = dir.join("rpm.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("d");
    sweep_ok(&file, &out, &["--threads", "1"]);
    let o = run(&["plot", out.to_str().unwrap(), "--format", "svg"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut written: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".svg"))
        .collect();
    written.sort();
    assert_eq!(written, ["bifurcation.svg", "frequency-response.svg"], "{}", stdout(&o));
    let svg = std::fs::read_to_string(out.join("bifurcation.svg")).unwrap();
    assert!(svg.contains("pinion speed (rpm)"), "no rpm axis label");
    assert!(svg.contains("\nPD\n"), "the located period doubling is not marked");
    let curve = std::fs::read_to_string(out.join("frequency-response.svg")).unwrap();
    assert!(curve.contains("pinion speed (rpm)"), "no rpm axis label on the response curve");
}

/// Rewrites a dataset as an older engine wrote it: the summary with only the columns of the
/// first plotters-backend datasets (the contract's and the first extensions: no `lam_pp`,
/// `lam_std`, `dlf`, `settled`, multipliers or attractors), no field metadata, and a manifest
/// without the grid's `axes`, `columns`, `chain` and `speed`. Python with pyarrow does it
/// (the engine's own writer cannot write an old schema).
const OLD_DATASET_PY: &str = r#"
import sys, glob, json, shutil, pyarrow as pa, pyarrow.parquet as pq
d = sys.argv[1]
keep = ["job_id", "omega", "backlash", "direction", "class", "period", "lle", "contact",
        "lam_min", "lam_max", "lam_rms", "rhs_evals", "wall_ms", "status", "message", "unit_id",
        "steps", "zero_one_k", "distinct_points", "spectral_lines", "broadband_fraction",
        "separation_fraction", "backside_fraction"]
# The new dataset's columns carry meaning and unit (issue 18), points included.
for table in ["summary", "points"]:
    s = pq.read_schema(sorted(glob.glob(d + "/" + table + "/*.parquet"))[0])
    for f in s:
        assert f.metadata and f.metadata.get(b"description") and b"unit" in f.metadata, (table, f.name)
for table, cols in [("summary", keep), ("points", None)]:
    for f in glob.glob(d + "/" + table + "/*.parquet"):
        kv = {k: v for k, v in pq.read_metadata(f).metadata.items() if k != b"ARROW:schema"}
        t = pq.read_table(f)
        cols = cols or t.column_names
        fields = [pa.field(n, t.schema.field(n).type, t.schema.field(n).nullable) for n in cols]
        old = pa.Table.from_arrays([t[n] for n in cols], schema=pa.schema(fields, metadata=kv))
        pq.write_table(old, f, compression="zstd")
m = json.load(open(d + "/manifest.json"))
for k in ["axes", "columns", "chain", "speed"]:
    m["resolved"]["grid"].pop(k, None)
m.pop("bifurcations", None)
json.dump(m, open(d + "/manifest.json", "w"), indent=1)
shutil.rmtree(d + "/bifurcations", ignore_errors=True)
print("old dataset written")
"#;

#[test]
fn an_old_dataset_still_plots_reports_and_exports() {
    let have = Command::new("python3").args(["-c", "import pyarrow"]).status();
    if !have.is_ok_and(|s| s.success()) {
        assert!(std::env::var("CI").is_err(), "CI must have pyarrow (.ci/run installs it)");
        eprintln!("SKIPPED an_old_dataset_still_plots_reports_and_exports: no pyarrow");
        return;
    }
    let dir = scratch("fig-old");
    let out = dir.join("d");
    sweep_ok(&data("small.toml"), &out, &[]);
    let o = Command::new("python3").args(["-c", OLD_DATASET_PY]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
    let o = run(&["plot", out.to_str().unwrap(), "--format", "svg"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for stem in ["bifurcation-b2.0000", "frequency-response-b2.8932", "regime-map-up"] {
        well_formed_svg(&out.join(format!("{stem}.svg")));
    }
    // Without lam_pp the curve is lam_max − lam_min; the absent panels are left out.
    let curve = std::fs::read_to_string(out.join("frequency-response-b2.8932.svg")).unwrap();
    assert!(curve.contains("lam_max − lam_min"), "no lam_max − lam_min panel");
    assert!(!curve.contains("dynamic load factor"), "a dlf panel without a dlf column");
    let o = run(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = dir.join("csv");
    let o = run(&["export", out.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let head = std::fs::read_to_string(csv.join("summary.csv")).unwrap();
    assert!(head.lines().next().unwrap().ends_with(",backside_fraction"), "{}", &head[..200]);
}

/// The files in `dir` (none when it does not exist), sorted.
fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|r| r.filter_map(|e| e.ok()?.file_name().to_str().map(str::to_string)).collect())
        .unwrap_or_default();
    v.sort();
    v
}

/// `plot SWEEP --branches CONT --out X` checks `--branches` before writing anything: a
/// directory that is no continuation, or a continuation none of whose backlash values the sweep
/// holds, is exit 2 naming `--branches` with X left empty. A family at a backlash value the
/// sweep does not hold gets no branches-over-sweep figure (it would be the branches alone under
/// an "over the sweep" title), and the log says so.
#[test]
fn plot_checks_branches_before_writing_and_draws_only_the_sweeps_backlash_values() {
    let dir = scratch("plot-branches-checks");
    let sweep = dir.join("sweep");
    sweep_ok(&data("small.toml"), &sweep, &[]);
    let cont = dir.join("cont");
    let o = run(&[
        "continue",
        data("continuation.toml").to_str().unwrap(),
        "--out",
        cont.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(data("continuation.toml")).unwrap();
    let other_file = dir.join("other-b.toml");
    std::fs::write(
        &other_file,
        text.replace("backlash = [2.893238129686217, 2.5]", "backlash = [2.5]"),
    )
    .unwrap();
    let other = dir.join("other-b");
    let o = run(&["continue", other_file.to_str().unwrap(), "--out", other.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));

    let plot = |branches: &Path, out: &Path| {
        run(&[
            "plot",
            sweep.to_str().unwrap(),
            "--branches",
            branches.to_str().unwrap(),
            "--format",
            "svg",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    for (bad, want) in [(&sweep, "not a continuation dataset"), (&other, "no job at")] {
        let out = dir.join(format!("out-{}", bad.file_name().unwrap().to_str().unwrap()));
        let o = plot(bad, &out);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains("--branches") && stderr(&o).contains(want), "{}", stderr(&o));
        assert_eq!(files_in(&out), Vec::<String>::new(), "--branches {}", bad.display());
    }
    let out = dir.join("out");
    let o = plot(&cont, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let files = files_in(&out);
    assert!(files.contains(&"branches-over-sweep-b2.8932.svg".to_string()), "{files:?}");
    assert!(!files.iter().any(|f| f.starts_with("branches-over-sweep-b2.5000")), "{files:?}");
    assert!(stderr(&o).contains("holds no job at b = 2.5"), "{}", stderr(&o));
}

/// The data rows of a CSV file (its lines but the header).
fn csv_rows(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().count().saturating_sub(1)
}

/// Each dataset kind reports and exports what it holds: a basins run's report has its
/// attractors and its figure (it said "0 of ? jobs committed / No figures"), its export the
/// cells and the attractors; a continuation exports its branches and two-parameter curves; a
/// sweep exports its bifurcation and attractor tables beside the summary and the points (export
/// refused the first two kinds, "not a facegear dataset", and never wrote the side tables).
#[test]
fn every_dataset_kind_reports_and_exports_what_it_holds() {
    let dir = scratch("kinds-report-export");
    let basins = |name: &str, format: &str| {
        let out = dir.join(name);
        let o = run(&[
            "basins",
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
            "--grid",
            "8x8",
            "--format",
            format,
            "--size",
            "300x200",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        out
    };
    let b_svg = basins("basins-svg", "svg");
    let o = run(&["report", b_svg.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(b_svg.join("report.html")).unwrap();
    for want in ["Attractors (", "basin_fraction", "<figure id=\"basins\"><svg", "64 cells", "rk8"]
    {
        assert!(html.contains(want), "basins report lacks {want:?}");
    }
    assert!(!html.contains("jobs committed") && !html.contains("No figures"), "a sweep's page");
    let b_png = basins("basins-png", "png");
    let o = run(&["report", b_png.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(b_png.join("report.html")).unwrap();
    assert!(html.contains("src=\"data:image/png;base64,iVBORw0KGgo"), "no inlined PNG");
    let csv = dir.join("csv-basins");
    let o = run(&["export", b_svg.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(csv_rows(&csv.join("basins.csv")), 64);
    assert!(csv_rows(&csv.join("attractors.csv")) >= 1);

    let cont = dir.join("cont");
    let o = run(&[
        "continue",
        data("continuation.toml").to_str().unwrap(),
        "--out",
        cont.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = dir.join("csv-cont");
    let o = run(&["export", cont.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cont.join("manifest.json")).unwrap())
            .unwrap();
    let points = m["counts"]["rows"].as_u64().unwrap_or_else(|| panic!("{}", m["counts"]));
    assert_eq!(csv_rows(&csv.join("branches.csv")) as u64, points);
    let header = std::fs::read_to_string(csv.join("branches.csv")).unwrap();
    assert!(header.lines().next().unwrap().contains("label"), "{}", header.lines().next().unwrap());
    assert!(csv_rows(&csv.join("two_parameter.csv")) >= 2);

    let file = dir.join("multi.toml");
    let text = std::fs::read_to_string(data("small.toml")).unwrap();
    std::fs::write(
        &file,
        text.replace("record_periods = 24", "record_periods = 24\ninitial_states = 3"),
    )
    .unwrap();
    let sweep = dir.join("sweep");
    sweep_ok(&file, &sweep, &[]);
    let csv = dir.join("csv-sweep");
    let o = run(&["export", sweep.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(csv_rows(&csv.join("summary.csv")), 48);
    assert_eq!(
        csv_rows(&csv.join("points.csv")),
        48 * 24 + {
            // The further attractors' points are in the points table too.
            let o = run(&["bifurcations", sweep.to_str().unwrap(), "--json"]);
            assert!(o.status.success(), "{}", stderr(&o));
            let rows: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
            assert_eq!(csv_rows(&csv.join("bifurcations.csv")), rows.as_array().unwrap().len());
            assert!(!rows.as_array().unwrap().is_empty(), "the small sweep has located changes");
            24 * (csv_rows(&csv.join("attractors.csv")) - 48)
        }
    );
    assert!(csv_rows(&csv.join("attractor_tracks.csv")) >= 1);
}
