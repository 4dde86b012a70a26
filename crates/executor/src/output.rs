//! Where a command writes, and with how many threads: the output directory's checks (writable,
//! room on the disk), the shard a process runs (`--shard`, Slurm arrays, Kubernetes indexed jobs)
//! and its directory, and the worker count. Shared by `sweep`, `continue` and `basins`.

use std::path::{Path, PathBuf};

use facegear_planner::{parse_shard, Plan};

use crate::failure::{bad, bad_input};

/// Which part of the plan this process runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K, from 0.
    pub index: u32,
    /// N.
    pub count: u32,
}

/// `--threads`, else `SLURM_CPUS_PER_TASK`, else all cores.
pub(crate) fn resolve_threads(flag: Option<usize>) -> anyhow::Result<usize> {
    if let Some(n) = flag {
        if n == 0 {
            bad_input!("--threads must be at least 1, got 0");
        }
        return Ok(n);
    }
    if let Ok(v) = std::env::var("SLURM_CPUS_PER_TASK") {
        return match v.trim().parse::<usize>() {
            Ok(n) if n > 0 => Ok(n),
            _ => bad_input!("SLURM_CPUS_PER_TASK must be a positive integer, got {v:?}"),
        };
    }
    Ok(std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
}

/// `--shard K/N`, else a Slurm array task (`SLURM_ARRAY_TASK_ID` normalised with
/// `SLURM_ARRAY_TASK_MIN`/`STEP`, of `SLURM_ARRAY_TASK_COUNT`), else a Kubernetes Indexed Job
/// (`JOB_COMPLETION_INDEX` of `FACEGEAR_SHARD_COUNT`), else the whole plan.
pub fn resolve_shard(flag: Option<&str>) -> anyhow::Result<Shard> {
    if let Some(s) = flag {
        let (index, count) = parse_shard(s)?;
        return Ok(Shard { index, count });
    }
    let var = |name: &str| std::env::var(name).ok().filter(|v| !v.trim().is_empty());
    let num = |name: &str, v: String| -> anyhow::Result<u32> {
        match v.trim().parse::<u32>() {
            Ok(n) => Ok(n),
            Err(_) => bad_input!("{name} must be a non-negative integer, got {v:?}"),
        }
    };
    if let (Some(id), Some(count)) = (var("SLURM_ARRAY_TASK_ID"), var("SLURM_ARRAY_TASK_COUNT")) {
        let id = num("SLURM_ARRAY_TASK_ID", id)?;
        let count = num("SLURM_ARRAY_TASK_COUNT", count)?;
        let min = var("SLURM_ARRAY_TASK_MIN")
            .map(|v| num("SLURM_ARRAY_TASK_MIN", v))
            .transpose()?
            .unwrap_or(0);
        let step = var("SLURM_ARRAY_TASK_STEP")
            .map(|v| num("SLURM_ARRAY_TASK_STEP", v))
            .transpose()?
            .unwrap_or(1)
            .max(1);
        if id < min || (id - min) % step != 0 {
            bad_input!("SLURM_ARRAY_TASK_ID {id} is not in the array {min}..(step {step})");
        }
        let index = (id - min) / step;
        if index >= count {
            bad_input!("SLURM_ARRAY_TASK_ID {id} gives shard {index}, but SLURM_ARRAY_TASK_COUNT is {count}");
        }
        return Ok(Shard { index, count });
    }
    if let Some(idx) = var("JOB_COMPLETION_INDEX") {
        let index = num("JOB_COMPLETION_INDEX", idx)?;
        let Some(count) = var("FACEGEAR_SHARD_COUNT") else {
            bad_input!("JOB_COMPLETION_INDEX is set but FACEGEAR_SHARD_COUNT (the Job's completions) is not");
        };
        let count = num("FACEGEAR_SHARD_COUNT", count)?;
        if count == 0 || index >= count {
            bad_input!("JOB_COMPLETION_INDEX {index} is not below FACEGEAR_SHARD_COUNT {count}");
        }
        return Ok(Shard { index, count });
    }
    Ok(Shard { index: 0, count: 1 })
}

/// One shard of N > 1 writes its own dataset below the sweep's directory, so shards sharing a
/// filesystem never collide; `facegear merge` joins them.
pub fn shard_dir(base: &Path, shard: Shard) -> PathBuf {
    if shard.count > 1 {
        base.join(format!("shard-{}-of-{}", shard.index, shard.count))
    } else {
        base.to_path_buf()
    }
}

/// `dir` itself if it exists, else its nearest existing ancestor (`.` for a relative path none
/// of whose ancestors exist): where the output directory will be created.
fn nearest_existing_ancestor(dir: &Path) -> PathBuf {
    let mut probe = dir.to_path_buf();
    while !probe.exists() && probe.pop() {}
    if probe.as_os_str().is_empty() {
        probe = PathBuf::from(".");
    }
    probe
}

/// The nearest existing ancestor of `dir` must be a writable directory.
pub(crate) fn check_output_location(dir: &Path) -> anyhow::Result<()> {
    let probe = nearest_existing_ancestor(dir);
    if !probe.is_dir() {
        bad_input!("output directory {}: {} is not a directory", dir.display(), probe.display());
    }
    let c = std::ffi::CString::new(probe.as_os_str().as_encoded_bytes()).map_err(bad)?;
    // SAFETY: `c` is a valid NUL-terminated path for the duration of the call.
    if unsafe { libc::access(c.as_ptr(), libc::W_OK) } != 0 {
        bad_input!("output directory {}: {} is not writable", dir.display(), probe.display());
    }
    Ok(())
}

/// Refuses a plan whose estimated output would not fit the free disk (before any work).
pub(crate) fn check_disk(plan: &Plan, shard: Shard, dir: &Path) -> anyhow::Result<()> {
    let need = plan.estimate().output_bytes_max / shard.count as u64;
    let probe = nearest_existing_ancestor(dir);
    if let Some(free) = free_bytes(&probe) {
        if need > free {
            bad_input!(
                "grid too large for the disk: the output needs about {} but {} has {} free",
                human_bytes(need),
                probe.display(),
                human_bytes(free)
            );
        }
    }
    Ok(())
}

fn free_bytes(path: &Path) -> Option<u64> {
    let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).ok()?;
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: valid path pointer and an out-parameter of the right type.
    if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
        return None;
    }
    Some(st.f_bavail as u64 * st.f_frsize as u64)
}

/// `12.3 MB`-style sizes for messages.
pub fn human_bytes(n: u64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB"];
    let mut v = n as f64;
    let mut i = 0;
    while v >= 1000.0 && i + 1 < units.len() {
        v /= 1000.0;
        i += 1;
    }
    if i == 0 {
        format!("{n} B")
    } else {
        format!("{v:.1} {}", units[i])
    }
}

/// The command that resumes shard `k` of `n` in `dir` (`OUT/shard-K-of-N`, made by
/// `facegear sweep FILE --out OUT --shard K/N` or `facegear continue FILE --out OUT --shard K/N`,
/// told apart by the manifest's `format`): the sweep or continuation file from its manifest; a
/// basins run's own command line. The one resume hint of every command (interrupts, errors,
/// `merge` of unfinished shards).
pub fn resume_command(manifest: &serde_json::Value, dir: &Path, k: u32, n: u32) -> String {
    let quote = |s: &str| {
        if s.chars().all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@".contains(c)) {
            s.to_string()
        } else {
            format!("'{}'", s.replace('\'', "'\\''"))
        }
    };
    if manifest["format"] == crate::dataset::BASINS_FORMAT {
        // A basins shard is resumed with its own command line.
        // The program as `facegear`, like the other commands' hints.
        let mut words: Vec<String> = manifest["command"]
            .as_array()
            .map(|a| a.iter().skip(1).filter_map(|v| v.as_str()).map(quote).collect())
            .unwrap_or_default();
        words.insert(0, "facegear".into());
        if words.iter().all(|w| w != "--resume") {
            words.push("--resume".into());
        }
        return words.join(" ");
    }
    let continuation = manifest["format"] == crate::dataset::CONTINUATION_FORMAT;
    let stability = manifest["format"] == crate::dataset::STABILITY_FORMAT;
    let file = match manifest["sweep"]["origin"].as_str() {
        // A continuation or stability run always has a file (there is no built-in one).
        Some(o) if continuation || stability || o != facegear_planner::DEFAULT_ORIGIN => {
            format!(" {}", quote(o))
        }
        _ => String::new(),
    };
    let base = match dir.parent() {
        _ if n <= 1 => dir.display().to_string(),
        Some(p) if !p.as_os_str().is_empty() => p.display().to_string(),
        _ => ".".to_string(),
    };
    let shard = if n > 1 { format!(" --shard {k}/{n}") } else { String::new() };
    let command = match (continuation, stability) {
        (true, _) => "continue",
        (_, true) => "stability",
        _ => "sweep",
    };
    format!("facegear {command}{file} --out {}{shard} --resume", quote(&base))
}
