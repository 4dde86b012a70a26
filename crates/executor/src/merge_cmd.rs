//! `facegear merge DIR... --out DIR`: the complete set of shards of one plan joined into one
//! dataset (sweeps here, continuation and basins datasets by their own `merge`).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use serde_json::json;

use crate::cli::MergeArgs;
use crate::dataset::{self, DirLock};
use crate::failure::{bad, bad_input};
use crate::manifest;
use crate::output::resume_command;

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
    if shards
        .values()
        .next()
        .is_some_and(|(_, m)| m["format"] == crate::dataset::CONTINUATION_FORMAT)
    {
        return crate::continue_cmd::merge(&shards, n, &args.out);
    }
    if shards.values().next().is_some_and(|(_, m)| m["format"] == crate::dataset::STABILITY_FORMAT)
    {
        return crate::stability::merge(&shards, n, &args.out);
    }
    if shards.values().next().is_some_and(|(_, m)| m["format"] == crate::dataset::BASINS_FORMAT) {
        drop(lock);
        return crate::basins::merge(&shards, &args.out);
    }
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
    if m["attractors"].is_object() {
        // The shards' starts add up; the coexisting attractors are the merged dataset's.
        for key in ["extra_starts", "captured_early", "capture_periods"] {
            let sum: u64 =
                shards.values().filter_map(|(_, sm)| sm["attractors"][key].as_u64()).sum();
            m["attractors"][key] = json!(sum);
        }
        m["attractors"]["jobs_with_coexisting_attractors"] =
            json!(crate::multistart::coexisting_jobs(&args.out)?);
        let tracks = dataset::tracks::write_tracks(&args.out, "tracks")
            .context("writing the attractor tracks")?;
        m["attractors"]["tracks"] = json!(tracks);
    }
    dataset::write_manifest(&args.out, &m)?;
    drop(lock);
    if m["bifurcations"]["pass"]["state"] == "pending" {
        // Neighbouring chains may be in different shards: their changes are located on the
        // merged dataset (crate::bifurcation_pass).
        eprintln!(
            "facegear: the changes between neighbouring chains and independent jobs are not located yet; run `facegear sweep {} --out {} --resume` to locate them",
            m["sweep"]["origin"].as_str().unwrap_or("FILE"),
            args.out.display()
        );
    }
    println!(
        "merged {n} shard(s) into {}: {} jobs ({})",
        args.out.display(),
        counts.rows,
        manifest::counts_line(&counts)
    );
    Ok(ExitCode::SUCCESS)
}
