//! `facegear slurm`: writes a ready sbatch job-array script, a dependent merge job and a small
//! submit wrapper for a sweep, or for a basins run (`facegear slurm --shards N --out DIR --
//! basins FLAGS`; docs/guide/cluster.md).
//!
//! Three files, side by side (`NAME` is the `--script` path without `.sbatch`):
//! - `NAME.sbatch`: the array, `--array=0-(N-1)`; task K runs
//!   `facegear sweep SWEEP --out OUT --shard K/N --resume`, so it writes `OUT/shard-K-of-N/` and a
//!   requeued (or resubmitted) task continues what it had committed. `--resume` on a directory
//!   that holds no dataset yet simply starts. A basins run's task K runs
//!   `facegear basins FLAGS --out OUT --shard K/N --resume` the same way.
//! - `NAME.merge.sbatch`: `facegear merge OUT --out OUT/merged`, one CPU.
//! - `NAME.submit.sh`: `sbatch --parsable "$@" NAME.sbatch`, then (with the same extra
//!   arguments) the merge script with
//!   `--dependency=afterok:<array job id> --kill-on-invalid-dep=yes`; prints both job ids.
//!
//! Every path in the scripts is absolute (the binary from [`std::env::current_exe`] unless
//! `--binary`), so they can be submitted from any directory. The shard index is passed explicitly
//! (`--shard ${SLURM_ARRAY_TASK_ID}/N`), not left to `SLURM_ARRAY_TASK_COUNT`, so that resubmitting
//! a subset (`sbatch --array=2,5 NAME.sbatch`) still runs shards 2 and 5 of N.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use facegear_planner::plan_from_file;

use crate::cli::SlurmArgs;
use crate::failure::{bad, bad_input};

/// Slurm's default `MaxArraySize` is 1001 (task ids 0..=1000).
const DEFAULT_MAX_ARRAY_SIZE: u32 = 1001;

/// Everything the three scripts are made from; paths absolute.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptSpec {
    /// The sweep's name (for job names and comments).
    pub sweep_name: String,
    /// The facegear binary the jobs run.
    pub binary: PathBuf,
    /// The facegear command and its arguments before `--out`: `sweep FILE` or `basins FLAGS`
    /// (paths absolute).
    pub command: Vec<String>,
    /// The sweep's output directory; shard K writes `out/shard-K-of-N/`.
    pub out: PathBuf,
    /// Where Slurm writes the tasks' stdout/stderr (`out/logs`).
    pub logs: PathBuf,
    /// The merged dataset (`out/merged`).
    pub merged: PathBuf,
    /// What the merge job runs on the merged dataset after the merge (the facegear arguments
    /// before `--out MERGED`; empty: nothing): a 2-D sweep's pass over neighbouring chains,
    /// which needs the whole grid (`sweep FILE`, then `--out MERGED --resume`).
    pub after_merge: Vec<String>,
    /// N, the number of array tasks.
    pub shards: u32,
    /// `--cpus-per-task` (the sweep takes its thread count from `SLURM_CPUS_PER_TASK`).
    pub cpus_per_task: u32,
    /// `--time`, Slurm syntax.
    pub time: String,
    /// `--partition`, if any.
    pub partition: Option<String>,
    /// The array script.
    pub array_script: PathBuf,
    /// The merge script.
    pub merge_script: PathBuf,
    /// The submit wrapper.
    pub submit_script: PathBuf,
}

/// What the array runs: a name, the command before `--out`, the default output directory, and
/// what the merge job runs after the merge ([`ScriptSpec::after_merge`]).
struct Target {
    name: String,
    command: Vec<String>,
    out: Option<PathBuf>,
    after_merge: Vec<String>,
}

/// A sweep file, or a continuation file (one with a `[continuation]` table): its plan must have
/// at least `shards` pieces.
fn sweep_target(file: &Path, shards: u32, cwd: &Path) -> anyhow::Result<Target> {
    let plan = match plan_from_file(file) {
        Ok(plan) => plan,
        Err(e) if e.to_string().contains("`continuation`") => {
            return continuation_target(file, shards, cwd)
        }
        Err(e) => return Err(e.into()),
    };
    if shards == 0 {
        bad_input!("--shards must be at least 1, got 0");
    }
    // Chains are sharded whole (their segments check their joins against each other).
    let pieces = plan.shard_pieces();
    if u64::from(shards) > pieces {
        let what = if plan.grid.direction == facegear_planner::DirectionMode::Independent {
            "work unit(s)"
        } else {
            "warm-started chain(s), each run whole by one shard"
        };
        bad_input!(
            "--shards {shards}: the plan has only {pieces} {what}, so some shards would be empty; use --shards {pieces} or fewer"
        );
    }
    let file = absolute(cwd, &file.canonicalize().unwrap_or_else(|_| file.to_path_buf()));
    let command = vec!["sweep".to_string(), file.to_string_lossy().into_owned()];
    let after_merge =
        if crate::bifurcation_pass::has_pass(&plan) { command.clone() } else { Vec::new() };
    Ok(Target { name: plan.name.clone(), command, out: Some(plan.output.dir.clone()), after_merge })
}

/// A continuation file: shard K runs the backlash values with index % N == K, so there must be
/// at least `shards` of them.
fn continuation_target(file: &Path, shards: u32, cwd: &Path) -> anyhow::Result<Target> {
    let plan = facegear_planner::continuation_from_file(file)?;
    if shards == 0 {
        bad_input!("--shards must be at least 1, got 0");
    }
    let families = plan.continuation.backlash.len();
    if shards as usize > families {
        bad_input!(
            "--shards {shards}: the continuation has only {families} famil{} (one per continuation.backlash value, each run whole by one shard), so some shards would be empty; use --shards {families} or fewer",
            if families == 1 { "y" } else { "ies" }
        );
    }
    let file = absolute(cwd, &file.canonicalize().unwrap_or_else(|_| file.to_path_buf()));
    Ok(Target {
        name: plan.name.clone(),
        command: vec!["continue".into(), file.to_string_lossy().into_owned()],
        out: Some(plan.output.dir.clone()),
        after_merge: Vec::new(),
    })
}

/// `-- basins FLAGS`: checked as `facegear basins` checks them (every shard must get a chunk);
/// `--params` made absolute.
fn basins_target(words: &[String], shards: u32, out: &Path, cwd: &Path) -> anyhow::Result<Target> {
    if words.first().map(String::as_str) != Some("basins") {
        bad_input!("the command after `--` must be `basins FLAGS`, got {:?}", words.join(" "));
    }
    if let Some(w) = words.iter().find(|w| {
        ["--out", "--shard", "--resume"].iter().any(|f| *w == f || w.starts_with(&format!("{f}=")))
    }) {
        bad_input!("-- basins: leave out {w}; the array script sets --out, --shard and --resume");
    }
    if shards == 0 {
        bad_input!("--shards must be at least 1, got 0");
    }
    let mut command: Vec<String> = Vec::with_capacity(words.len());
    let mut params_next = false;
    for w in words {
        let abs = |p: &str| absolute(cwd, Path::new(p)).to_string_lossy().into_owned();
        if params_next {
            command.push(abs(w));
        } else if let Some(p) = w.strip_prefix("--params=") {
            command.push(format!("--params={}", abs(p)));
        } else {
            command.push(w.clone());
        }
        params_next = w == "--params";
    }
    let argv = std::iter::once("facegear".to_string())
        .chain(command.iter().cloned())
        .chain(["--out".to_string(), out.to_string_lossy().into_owned()]);
    let args = match crate::cli::Cli::try_parse_from(argv).map(|c| c.command) {
        Ok(crate::cli::Command::Basins(a)) => a,
        Ok(_) => bad_input!("the command after `--` must be `basins FLAGS`"),
        Err(e) => bad_input!("-- basins: {}", e.to_string().lines().next().unwrap_or_default()),
    };
    crate::basins::check_shards(&args, shards)?;
    Ok(Target { name: "basins".into(), command, out: None, after_merge: Vec::new() })
}

/// Runs `facegear slurm`.
pub fn run(args: &SlurmArgs) -> anyhow::Result<ExitCode> {
    let cwd = std::env::current_dir().map_err(|e| anyhow::anyhow!("the current directory: {e}"))?;
    let target = match (&args.sweep_file, &args.basins[..]) {
        (Some(file), []) => sweep_target(file, args.shards, &cwd)?,
        (None, [_, ..]) => {
            let Some(out) = &args.out else {
                bad_input!("--out: a basins run has no default output directory; give --out DIR");
            };
            basins_target(&args.basins, args.shards, &absolute(&cwd, out), &cwd)?
        }
        (Some(_), [_, ..]) => bad_input!("give a sweep file or `-- basins FLAGS`, not both"),
        (None, []) => bad_input!("give a sweep file, or `-- basins FLAGS` for a basins run"),
    };
    if args.cpus_per_task == 0 {
        bad_input!("--cpus-per-task must be at least 1, got 0");
    }
    check_time(&args.time)?;
    if let Some(p) = &args.partition {
        if p.is_empty() || !p.chars().all(|c| c.is_ascii_alphanumeric() || "_-.,".contains(c)) {
            bad_input!("--partition: expected a Slurm partition name (letters, digits, _ - . and commas), got {p:?}");
        }
    }
    let binary = match &args.binary {
        Some(b) => absolute(&cwd, b),
        None => std::env::current_exe()
            .map_err(|e| anyhow::anyhow!("cannot find this binary's path (pass --binary): {e}"))?,
    };
    if !binary.is_file() {
        bad_input!("--binary: {} is not a file", binary.display());
    }
    let Some(out) = args.out.as_ref().or(target.out.as_ref()) else {
        bad_input!("--out: give the output directory");
    };
    let out = absolute(&cwd, out);
    let logs = out.join("logs");
    for (what, p) in [("output directory", &out), ("log directory", &logs)] {
        if let Some(c) =
            p.to_str().and_then(|s| s.chars().find(|c| c.is_whitespace() || "%\"'\\".contains(*c)))
        {
            bad_input!("{what} {}: Slurm's #SBATCH lines cannot hold a path with {c:?} in it; choose another --out", p.display());
        }
    }
    let array_path = absolute(
        &cwd,
        &args
            .script
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("{}.sbatch", safe_name(&target.name)))),
    );
    let stem = array_path
        .to_string_lossy()
        .strip_suffix(".sbatch")
        .map(str::to_string)
        .unwrap_or_else(|| array_path.to_string_lossy().into_owned());
    let spec = ScriptSpec {
        sweep_name: target.name,
        binary,
        command: target.command,
        after_merge: target.after_merge,
        merged: out.join("merged"),
        out,
        logs,
        shards: args.shards,
        cpus_per_task: args.cpus_per_task,
        time: args.time.clone(),
        partition: args.partition.clone(),
        merge_script: PathBuf::from(format!("{stem}.merge.sbatch")),
        submit_script: PathBuf::from(format!("{stem}.submit.sh")),
        array_script: array_path,
    };

    // Slurm does not create the directories of --output/--error: a task whose log cannot be opened fails.
    std::fs::create_dir_all(&spec.logs).map_err(|e| {
        bad(format!("cannot create the log directory {}: {e}", spec.logs.display()))
    })?;
    if let Some(parent) = spec.array_script.parent() {
        std::fs::create_dir_all(parent)
            .map_err(|e| bad(format!("cannot create {}: {e}", parent.display())))?;
    }
    write_script(&spec.array_script, &array_script(&spec))?;
    write_script(&spec.merge_script, &merge_script(&spec))?;
    write_script(&spec.submit_script, &submit_script(&spec))?;

    println!(
        "wrote {} (array of {} task(s), {} CPU(s) each, time {})",
        spec.array_script.display(),
        spec.shards,
        spec.cpus_per_task,
        spec.time
    );
    println!(
        "wrote {} (merge, after all tasks succeed{})",
        spec.merge_script.display(),
        if spec.after_merge.is_empty() {
            ""
        } else {
            "; then it locates the changes between neighbouring chains on the merged dataset"
        }
    );
    println!("wrote {} (submits both)", spec.submit_script.display());
    println!(
        "shards write {}/shard-K-of-{}/, logs go to {}, the merged dataset to {}",
        spec.out.display(),
        spec.shards,
        spec.logs.display(),
        spec.merged.display()
    );
    println!("submit with: sh {}", spec.submit_script.display());
    if spec.shards > DEFAULT_MAX_ARRAY_SIZE {
        eprintln!(
            "facegear: warning: {} array tasks exceed Slurm's default MaxArraySize ({DEFAULT_MAX_ARRAY_SIZE}); check `scontrol show config | grep MaxArraySize`",
            spec.shards
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Slurm's `--time` forms: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`, `D-H:M:S`, or `UNLIMITED`/`infinite`.
fn check_time(t: &str) -> anyhow::Result<()> {
    let lower = t.to_ascii_lowercase();
    if lower == "unlimited" || lower == "infinite" {
        return Ok(());
    }
    let (days, rest) = match t.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, t),
    };
    let fields: Vec<&str> = rest.split(':').collect();
    let digits = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit());
    let ok = days.is_none_or(digits) && fields.iter().all(|f| digits(f)) && fields.len() <= 3;
    if !ok {
        bad_input!(
            "--time: expected a Slurm time limit such as 30, 02:00:00 or 1-12:00:00, got {t:?}"
        );
    }
    Ok(())
}

/// `dir.join(p)` unless `p` is absolute, with `.` components dropped.
fn absolute(dir: &Path, p: &Path) -> PathBuf {
    let joined = if p.is_absolute() { p.to_path_buf() } else { dir.join(p) };
    joined.components().filter(|c| !matches!(c, std::path::Component::CurDir)).collect()
}

/// A name usable as a job name and a file name: letters, digits, `-`, `_`, `.`.
fn safe_name(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || "-_.".contains(c) { c } else { '_' })
        .collect();
    if s.is_empty() {
        "sweep".into()
    } else {
        s
    }
}

/// A POSIX shell word that stands for exactly `s`.
pub fn sh_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "/-_.,:=+@%".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

fn q(p: &Path) -> String {
    sh_quote(&p.to_string_lossy())
}

fn sbatch_common(spec: &ScriptSpec, lines: &mut Vec<String>) {
    lines.push(format!("#SBATCH --time={}", spec.time));
    if let Some(p) = &spec.partition {
        lines.push(format!("#SBATCH --partition={p}"));
    }
    lines.push("#SBATCH --open-mode=append".into());
}

/// What the scripts run, for their comments: `sweep "NAME"`, `continue "NAME"` or `basins`.
fn what(spec: &ScriptSpec) -> String {
    match spec.command.first().map(String::as_str) {
        Some("sweep") | None => format!("sweep {:?}", spec.sweep_name),
        Some("continue") => format!("continue {:?}", spec.sweep_name),
        Some(other) => other.to_string(),
    }
}

/// The job-array script: task K runs shard K of N, always with `--resume`.
pub fn array_script(spec: &ScriptSpec) -> String {
    let name = safe_name(&spec.sweep_name);
    let mut l = vec![
        "#!/bin/bash".to_string(),
        format!("# facegear {} as a Slurm job array of {} task(s); written by `facegear slurm`.", what(spec), spec.shards),
        format!("# Submit with {} (adds the dependent merge job), or alone: sbatch {}", q(&spec.submit_script), q(&spec.array_script)),
        "# Task K runs shard K of N into OUT/shard-K-of-N/ with --resume: a requeued or resubmitted task".into(),
        "# continues from what it had committed. Rerun some shards only with: sbatch --array=2,5 THIS_FILE".into(),
        format!("#SBATCH --job-name=facegear-{name}"),
        format!("#SBATCH --array=0-{}", spec.shards - 1),
        "#SBATCH --ntasks=1".into(),
        format!("#SBATCH --cpus-per-task={}", spec.cpus_per_task),
    ];
    sbatch_common(spec, &mut l);
    l.push("#SBATCH --requeue".into());
    l.push(format!("#SBATCH --output={}/%x-%A_%a.out", spec.logs.display()));
    l.push(format!("#SBATCH --error={}/%x-%A_%a.err", spec.logs.display()));
    l.push("set -eu".into());
    l.push(format!(
        "echo \"facegear: shard ${{SLURM_ARRAY_TASK_ID}}/{} on $(hostname) at $(date -u +%FT%TZ), job ${{SLURM_ARRAY_JOB_ID:-?}}_${{SLURM_ARRAY_TASK_ID}}, restart ${{SLURM_RESTART_COUNT:-0}}, ${{SLURM_CPUS_PER_TASK:-?}} CPU(s)\" >&2",
        spec.shards
    ));
    // A task requeued after its node failed finds the lock file its killed predecessor left
    // (non-empty: a clean release empties it). On a network file system that lock can outlive the
    // node for a while (an NFS lease); Slurm only reruns a task whose previous run is gone, so a
    // new lock file replaces it.
    l.push(format!(
        "lock={}/shard-${{SLURM_ARRAY_TASK_ID}}-of-{}/{}",
        q(&spec.out),
        spec.shards,
        crate::dataset::LOCK_FILE
    ));
    l.push(
        "if [ \"${SLURM_RESTART_COUNT:-0}\" -gt 0 ] && [ -s \"$lock\" ] && [ \"$(sed -n 2p \"$lock\")\" != \"$(cat /proc/sys/kernel/hostname)\" ]; then\n  \
         echo \"facegear: requeued: removing the lock left by the previous run (pid $(sed -n 1p \"$lock\") on $(sed -n 2p \"$lock\"))\" >&2\n  \
         rm -f \"$lock\"\nfi"
            .into(),
    );
    l.push("# Threads: SLURM_CPUS_PER_TASK. exec: SIGTERM (scancel, requeue, time limit) reaches facegear, which commits what is done.".into());
    l.push(format!(
        "exec {} {} --out {} --shard \"${{SLURM_ARRAY_TASK_ID}}/{}\" --resume",
        q(&spec.binary),
        spec.command.iter().map(|w| sh_quote(w)).collect::<Vec<_>>().join(" "),
        q(&spec.out),
        spec.shards
    ));
    l.join("\n") + "\n"
}

/// The merge job: all N shards into `OUT/merged` (refuses missing or incomplete shards), then
/// [`ScriptSpec::after_merge`] on it (with the array tasks' CPUs: it runs trial jobs).
pub fn merge_script(spec: &ScriptSpec) -> String {
    let name = safe_name(&spec.sweep_name);
    let mut l = vec![
        "#!/bin/bash".to_string(),
        format!(
            "# Merges the {} shard(s) of facegear {}; written by `facegear slurm`.",
            spec.shards,
            what(spec)
        ),
        format!(
            "# Submitted by {} with --dependency=afterok:<array job id>.",
            q(&spec.submit_script)
        ),
        format!("#SBATCH --job-name=facegear-{name}-merge"),
        "#SBATCH --ntasks=1".into(),
        format!(
            "#SBATCH --cpus-per-task={}",
            if spec.after_merge.is_empty() { 1 } else { spec.cpus_per_task }
        ),
    ];
    sbatch_common(spec, &mut l);
    l.push(format!("#SBATCH --output={}/%x-%j.out", spec.logs.display()));
    l.push(format!("#SBATCH --error={}/%x-%j.err", spec.logs.display()));
    l.push("set -eu".into());
    let merge = format!("{} merge {} --out {}", q(&spec.binary), q(&spec.out), q(&spec.merged));
    if spec.after_merge.is_empty() {
        l.push(format!("exec {merge}"));
    } else {
        l.push(merge);
        l.push("# The changes between neighbouring chains need the whole grid: located on the merged dataset.".into());
        l.push(format!(
            "exec {} {} --out {} --resume",
            q(&spec.binary),
            spec.after_merge.iter().map(|w| sh_quote(w)).collect::<Vec<_>>().join(" "),
            q(&spec.merged)
        ));
    }
    l.join("\n") + "\n"
}

/// The submit wrapper: the array, then the merge job depending on all of its tasks.
pub fn submit_script(spec: &ScriptSpec) -> String {
    [
        "#!/bin/sh".to_string(),
        format!("# Submits facegear {}: the array job, then the merge job after all its tasks succeed.", what(spec)),
        "# Extra arguments go to both sbatch calls, the array's and the merge job's (e.g. --account=X). Written by `facegear slurm`.".into(),
        "set -eu".into(),
        format!("array=$(sbatch --parsable \"$@\" {})", q(&spec.array_script)),
        "array=${array%%;*}".into(),
        format!("merge=$(sbatch --parsable \"$@\" --dependency=afterok:\"$array\" --kill-on-invalid-dep=yes {})", q(&spec.merge_script)),
        "merge=${merge%%;*}".into(),
        format!("echo \"array job $array: {} task(s) writing {}/shard-K-of-{}/\"", spec.shards, spec.out.display(), spec.shards),
        format!("echo \"merge job $merge: after all tasks succeed, writes {}\"", spec.merged.display()),
        format!("echo \"logs: {}/; watch with: squeue -j $array,$merge\"", spec.logs.display()),
    ]
    .join("\n")
        + "\n"
}

fn write_script(path: &Path, text: &str) -> anyhow::Result<()> {
    use std::os::unix::fs::PermissionsExt;
    let tmp = path.with_extension("tmp~");
    std::fs::write(&tmp, text).map_err(|e| bad(format!("cannot write {}: {e}", tmp.display())))?;
    std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(0o755))
        .map_err(|e| bad(format!("{}: {e}", tmp.display())))?;
    std::fs::rename(&tmp, path)
        .map_err(|e| bad(format!("cannot write {}: {e}", path.display())))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> ScriptSpec {
        ScriptSpec {
            sweep_name: "paper sweep".into(),
            binary: "/opt/fg bin/facegear".into(),
            command: vec!["sweep".into(), "/home/u/s.toml".into()],
            out: "/scratch/out".into(),
            logs: "/scratch/out/logs".into(),
            merged: "/scratch/out/merged".into(),
            after_merge: Vec::new(),
            shards: 3,
            cpus_per_task: 4,
            time: "02:00:00".into(),
            partition: Some("short".into()),
            array_script: "/home/u/x.sbatch".into(),
            merge_script: "/home/u/x.merge.sbatch".into(),
            submit_script: "/home/u/x.submit.sh".into(),
        }
    }

    #[test]
    fn array_script_has_the_directives_and_the_command() {
        let s = array_script(&spec());
        for line in [
            "#SBATCH --array=0-2",
            "#SBATCH --cpus-per-task=4",
            "#SBATCH --time=02:00:00",
            "#SBATCH --partition=short",
            "#SBATCH --requeue",
            "#SBATCH --open-mode=append",
            "#SBATCH --output=/scratch/out/logs/%x-%A_%a.out",
            "#SBATCH --error=/scratch/out/logs/%x-%A_%a.err",
            "#SBATCH --job-name=facegear-paper_sweep",
            "exec '/opt/fg bin/facegear' sweep /home/u/s.toml --out /scratch/out --shard \"${SLURM_ARRAY_TASK_ID}/3\" --resume",
        ] {
            assert!(s.lines().any(|l| l == line), "missing {line:?} in\n{s}");
        }
        assert!(s.starts_with("#!/bin/bash\n"));
        assert!(s.contains("lock=/scratch/out/shard-${SLURM_ARRAY_TASK_ID}-of-3/.lock\n"), "{s}");
        assert!(s.contains("if [ \"${SLURM_RESTART_COUNT:-0}\" -gt 0 ]"), "{s}");
        // sbatch stops reading directives at the first command.
        let first_cmd = s.lines().position(|l| !l.starts_with('#')).unwrap();
        assert!(s.lines().skip(first_cmd).all(|l| !l.starts_with("#SBATCH")));
    }

    #[test]
    fn no_partition_line_without_a_partition() {
        let mut sp = spec();
        sp.partition = None;
        assert!(!array_script(&sp).contains("--partition"));
        assert!(!merge_script(&sp).contains("--partition"));
    }

    #[test]
    fn merge_and_submit_scripts() {
        let m = merge_script(&spec());
        assert!(
            m.contains(
                "exec '/opt/fg bin/facegear' merge /scratch/out --out /scratch/out/merged\n"
            ),
            "{m}"
        );
        assert!(m.contains("#SBATCH --cpus-per-task=1\n") && !m.contains("--array"));
        let s = submit_script(&spec());
        assert!(s.contains("array=$(sbatch --parsable \"$@\" /home/u/x.sbatch)"), "{s}");
        // issue 12, item 13: the merge job gets the extra arguments (--account=X) too.
        assert!(s.contains("merge=$(sbatch --parsable \"$@\" --dependency="), "{s}");
        assert!(
            s.contains(
                "--dependency=afterok:\"$array\" --kill-on-invalid-dep=yes /home/u/x.merge.sbatch"
            ),
            "{s}"
        );
    }

    #[test]
    fn quoting_and_times() {
        assert_eq!(sh_quote("/a/b-c.toml"), "/a/b-c.toml");
        assert_eq!(sh_quote("a b"), "'a b'");
        assert_eq!(sh_quote("it's"), "'it'\\''s'");
        assert_eq!(sh_quote(""), "''");
        for ok in ["30", "02:00:00", "1-12", "1-12:00:00", "UNLIMITED", "5:00"] {
            assert!(check_time(ok).is_ok(), "{ok}");
        }
        for bad in ["", "2h", "1:2:3:4", "1- 2", "01:00:00\n#SBATCH --x"] {
            assert!(check_time(bad).is_err(), "{bad:?}");
        }
        assert_eq!(safe_name("a b/c"), "a_b_c");
    }
}
