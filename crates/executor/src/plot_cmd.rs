//! `facegear plot` (bifurcation diagrams per backlash, up and down overlaid; a regime map for
//! 2-D grids) and `facegear merge` (shard outputs of one plan into one dataset).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use serde_json::json;

use crate::cli::{MergeArgs, PlotArgs};
use crate::dataset::{self, DirLock, SummaryRow};
use crate::failure::{bad, bad_input};
use crate::manifest;
use crate::plot::{
    bifurcation_figure, regime_map_figure, BifurcationFigure, BifurcationJob, BifurcationSeries,
    RegimeCell, RegimeMapFigure,
};

/// Runs `facegear plot DIR`.
pub fn run(args: &PlotArgs) -> anyhow::Result<ExitCode> {
    if !args.dir.join(dataset::FINGERPRINT_FILE).exists() {
        bad_input!(
            "{} is not a facegear dataset (no {} file)",
            args.dir.display(),
            dataset::FINGERPRINT_FILE
        );
    }
    for p in plot_dir(&args.dir)? {
        println!("wrote {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// A key for grouping by backlash value (exact bits).
fn key(b: f64) -> u64 {
    b.to_bits()
}

/// Renders a dataset's figures into its directory; returns the files written.
pub fn plot_dir(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let summary = dataset::read_summary(dir).context("reading the summary")?;
    let points = dataset::read_points(dir).context("reading the points")?;
    let name = dataset::read_manifest(dir)
        .ok()
        .and_then(|m| m["sweep"]["name"].as_str().map(str::to_string))
        .unwrap_or_else(|| dir.display().to_string());
    let lam = points.state("lam");
    let mut written = Vec::new();
    // Section λ per job.
    let mut lam_by_job: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
    if let Some(lam) = lam {
        for (i, job) in points.points.job_id.iter().enumerate() {
            lam_by_job.entry(*job).or_default().push(lam[i]);
        }
    }
    let backlashes: BTreeSet<u64> = summary.iter().map(|r| key(r.backlash)).collect();
    let omegas: BTreeSet<u64> = summary.iter().map(|r| key(r.omega)).collect();
    if lam.is_some() {
        for &b in &backlashes {
            let rows: Vec<&SummaryRow> = summary.iter().filter(|r| key(r.backlash) == b).collect();
            let series = |dirs: &[&str], label: &str| -> Option<BifurcationSeries> {
                let jobs: Vec<BifurcationJob> = rows
                    .iter()
                    .filter(|r| dirs.contains(&r.direction.as_str()))
                    .map(|r| BifurcationJob {
                        omega: r.omega,
                        class: r.class.clone(),
                        lam: lam_by_job.get(&r.job_id).cloned().unwrap_or_default(),
                    })
                    .collect();
                (!jobs.is_empty()).then(|| BifurcationSeries { label: label.into(), jobs })
            };
            let primary = series(
                &["up", "independent"],
                if rows.iter().any(|r| r.direction == "up") { "up" } else { "independent" },
            );
            let secondary = series(&["down"], "down");
            let (primary, secondary) = match (primary, secondary) {
                (Some(p), s) => (p, s),
                (None, Some(s)) => (s, None),
                (None, None) => continue,
            };
            let bval = f64::from_bits(b);
            let fig = BifurcationFigure { sweep: name.clone(), backlash: bval, primary, secondary };
            let png = bifurcation_figure(&fig)
                .map_err(|e| anyhow::anyhow!("rendering the bifurcation diagram: {e}"))?;
            let file = if backlashes.len() == 1 {
                dir.join("bifurcation.png")
            } else {
                dir.join(format!("bifurcation-b{bval:.4}.png"))
            };
            std::fs::write(&file, png).with_context(|| format!("writing {}", file.display()))?;
            written.push(file);
        }
    } else {
        eprintln!("facegear: the dataset stores no `lam` column: no bifurcation diagram");
    }
    if backlashes.len() > 1 && omegas.len() > 1 {
        let directions: BTreeSet<&str> = summary.iter().map(|r| r.direction.as_str()).collect();
        for d in &directions {
            let cells: Vec<RegimeCell> = summary
                .iter()
                .filter(|r| r.direction == *d)
                .map(|r| RegimeCell {
                    omega: r.omega,
                    backlash: r.backlash,
                    class: if r.status == "failed" { "failed".into() } else { r.class.clone() },
                })
                .collect();
            let fig = RegimeMapFigure { sweep: format!("{name} ({d})"), cells };
            let png = regime_map_figure(&fig)
                .map_err(|e| anyhow::anyhow!("rendering the regime map: {e}"))?;
            let file = if directions.len() == 1 {
                dir.join("regime-map.png")
            } else {
                dir.join(format!("regime-map-{d}.png"))
            };
            std::fs::write(&file, png).with_context(|| format!("writing {}", file.display()))?;
            written.push(file);
        }
    }
    Ok(written)
}

/// Runs `facegear merge DIR... --out DIR`: the inputs must be the complete set of shards of one
/// plan (a single DIR holding `shard-K-of-N/` subdirectories stands for all of them).
pub fn merge(args: &MergeArgs) -> anyhow::Result<ExitCode> {
    let mut inputs: Vec<PathBuf> = Vec::new();
    for d in &args.dirs {
        if d.join(dataset::FINGERPRINT_FILE).exists() {
            inputs.push(d.clone());
            continue;
        }
        let mut subs: Vec<PathBuf> = std::fs::read_dir(d)
            .map_err(|e| bad(format!("{}: {e}", d.display())))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("shard-"))
                    && p.join(dataset::FINGERPRINT_FILE).exists()
            })
            .collect();
        if subs.is_empty() {
            bad_input!(
                "{} is neither a dataset nor a directory of shard-K-of-N datasets",
                d.display()
            );
        }
        subs.sort();
        inputs.extend(subs);
    }
    // Every shard 0..N-1 of one N, each present once and complete.
    let mut shards: BTreeMap<u32, (PathBuf, serde_json::Value)> = BTreeMap::new();
    let mut count: Option<u32> = None;
    let mut incomplete: Vec<String> = Vec::new();
    for d in &inputs {
        let m = dataset::read_manifest(d).map_err(bad)?;
        let (Some(k), Some(n)) = (m["shard"]["index"].as_u64(), m["shard"]["count"].as_u64())
        else {
            bad_input!("{}: its manifest names no shard", d.display());
        };
        let (k, n) = (k as u32, n as u32);
        match count {
            None => count = Some(n),
            Some(c) if c != n => bad_input!(
                "{} is shard {k} of {n}, but another input is a shard of {c}",
                d.display()
            ),
            _ => {}
        }
        if m["run"]["finished"].is_null() {
            incomplete.push(format!(
                "{} (shard {k} of {n}): resume it with `{}`",
                d.display(),
                resume_command(&m, d, k, n)
            ));
        }
        if let Some((other, _)) = shards.insert(k, (d.clone(), m)) {
            bad_input!("shard {k} given twice: {} and {}", other.display(), d.display());
        }
    }
    if !incomplete.is_empty() {
        bad_input!("{} input(s) not complete:\n  {}", incomplete.len(), incomplete.join("\n  "));
    }
    let n = count.unwrap_or(0);
    let missing: Vec<String> =
        (0..n).filter(|k| !shards.contains_key(k)).map(|k| k.to_string()).collect();
    if !missing.is_empty() {
        bad_input!("missing shard(s) {} of {n}", missing.join(", "));
    }
    if args.out.join(dataset::FINGERPRINT_FILE).exists() {
        bad_input!("{} already holds a dataset", args.out.display());
    }
    let ordered: Vec<PathBuf> = shards.values().map(|(d, _)| d.clone()).collect();
    std::fs::create_dir_all(&args.out)
        .map_err(|e| bad(format!("cannot create {}: {e}", args.out.display())))?;
    let lock = DirLock::acquire(&args.out).map_err(bad)?;
    let report = match dataset::merge(&ordered, &args.out) {
        Ok(r) => r,
        Err(
            e @ (dataset::DatasetError::MergeFingerprintMismatch { .. }
            | dataset::DatasetError::DuplicateJob { .. }
            | dataset::DatasetError::MergeStatesMismatch { .. }),
        ) => {
            return Err(bad(e));
        }
        Err(e) => return Err(anyhow::Error::new(e).context("merging")),
    };
    let counts = dataset::summary_counts(&args.out)?;
    let first = &shards.values().next().map(|(_, m)| m.clone()).unwrap_or_default();
    let mut m = first.clone();
    m["shard"] = json!({ "index": null, "count": n, "merged": true });
    m["run"]["finished"] = json!(manifest::now_rfc3339());
    m["counts"] = json!({ "class": counts.class, "status": counts.status });
    m["merged_from"] = json!(shards
        .iter()
        .zip(&report.inputs)
        .map(|((k, (d, sm)), st)| json!({
            "shard": k, "dir": d, "status": "complete", "finished": sm["run"]["finished"],
            "units": st.units, "summary_rows": st.summary_rows, "points_rows": st.points_rows,
        }))
        .collect::<Vec<_>>());
    dataset::write_manifest(&args.out, &m)?;
    drop(lock);
    println!(
        "merged {n} shard(s) into {}: {} jobs ({})",
        args.out.display(),
        counts.rows,
        manifest::counts_line(&counts)
    );
    Ok(ExitCode::SUCCESS)
}

/// The command that resumes shard `k` of `n` in `dir` (`OUT/shard-K-of-N`, made by
/// `facegear sweep FILE --out OUT --shard K/N`): the sweep file from its manifest.
fn resume_command(manifest: &serde_json::Value, dir: &Path, k: u32, n: u32) -> String {
    let quote = |s: &str| {
        if s.chars().all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@".contains(c)) {
            s.to_string()
        } else {
            format!("'{}'", s.replace('\'', "'\\''"))
        }
    };
    let file = match manifest["sweep"]["origin"].as_str() {
        Some(o) if o != facegear_planner::DEFAULT_ORIGIN => format!(" {}", quote(o)),
        _ => String::new(),
    };
    let base = match dir.parent() {
        _ if n <= 1 => dir.display().to_string(),
        Some(p) if !p.as_os_str().is_empty() => p.display().to_string(),
        _ => ".".to_string(),
    };
    let shard = if n > 1 { format!(" --shard {k}/{n}") } else { String::new() };
    format!("facegear sweep{file} --out {}{shard} --resume", quote(&base))
}
