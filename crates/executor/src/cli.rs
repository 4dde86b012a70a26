//! The command line of the `facegear` binary (docs/reference/commands.md: `response`, `sweep`,
//! `plot`, `merge`,
//! plus `slurm`). Parsing only: the commands live in their own modules.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use facegear_core::solver::Method;

/// Nonlinear vibration of a non-orthogonal face-gear pair: one operating point, or whole
/// bifurcation sweeps over mesh frequency and backlash.
#[derive(Debug, Parser)]
#[command(name = "facegear", version, about, propagate_version = true)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// One operating point: trajectory, Poincaré points, spectrum, class, contact.
    Response(ResponseArgs),
    /// A grid of jobs (the embedded default sweep without SWEEP_FILE) into a Parquet dataset.
    Sweep(SweepArgs),
    /// Branches of periodic orbits (stable and unstable, folds, period doublings, grazing) of a
    /// sweep file's `[continuation]` table into a Parquet dataset.
    Continue(ContinueArgs),
    /// A stability chart: the Floquet multipliers over ω_h × a parameter of a `[stability]`
    /// file's linear mesh or periodic orbit, cells typed flip / fold / torus, the boundaries
    /// located along ω_h, into a Parquet dataset and a figure.
    Stability(StabilityArgs),
    /// A dataset's figures (bifurcation diagrams with the Lyapunov panel, frequency-response
    /// curves, regime and contact maps) as PNG and/or SVG.
    Plot(PlotArgs),
    /// Writes DIR/report.html: one self-contained page (settings, counts, figures, problem rows).
    Report(ReportArgs),
    /// Joins the shard outputs of one plan into one dataset.
    Merge(MergeArgs),
    /// Writes a ready sbatch job-array script (and a dependent merge job) for a sweep.
    Slurm(SlurmArgs),
    /// Write a dataset's committed summary and points tables as CSV (OUT/summary.csv,
    /// OUT/points.csv).
    Export(ExportArgs),
    /// Lists a dataset's located bifurcations (DIR/bifurcations/) as a table or JSON.
    Bifurcations(BifurcationsArgs),
    /// Basins of attraction at one operating point: a plane of initial conditions, each cell
    /// classified to an attractor, into Parquet tables and a figure.
    Basins(BasinsArgs),
}

/// `facegear bifurcations DIR [--json]`.
#[derive(Debug, Args)]
pub struct BifurcationsArgs {
    /// The dataset directory.
    pub dir: PathBuf,
    /// One JSON array of row objects on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `facegear export DIR --csv OUT`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The dataset directory.
    pub dir: PathBuf,
    /// The directory the CSV files are written to (created when missing).
    #[arg(long, value_name = "OUT")]
    pub csv: PathBuf,
}

/// An integrator named on the command line: one of the core's [`Method`] list (`gear`, `dp5`,
/// `rk4`, `rk6`, `rk8`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SolverName(pub Method);

impl ValueEnum for SolverName {
    fn value_variants<'a>() -> &'a [Self] {
        const ALL: [SolverName; Method::ALL.len()] = {
            let mut all = [SolverName(Method::Gear); Method::ALL.len()];
            let mut i = 0;
            while i < all.len() {
                all[i] = SolverName(Method::ALL[i]);
                i += 1;
            }
            all
        };
        &ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.0.as_str()))
    }
}

/// The model and solver flags of one operating point, shared by `response` and `basins`: the
/// parameter set, the backlash, the integrator and its settings, the transient and the window.
#[derive(Debug, Clone, Args)]
pub struct RunFlags {
    /// Parameter file (TOML or JSON by extension); default: the built-in set.
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Dimensionless half backlash b̄ (default: the parameter set's b).
    #[arg(long, allow_negative_numbers = true)]
    pub backlash: Option<f64>,
    /// Integrator: gear (variable-order BDF), dp5 (Dormand–Prince 5(4)), rk4, rk6, rk8
    /// (period-locked Runge–Kutta of order 4, 6, 8).
    #[arg(long, value_enum, default_value_t = SolverName(Method::Gear))]
    pub solver: SolverName,
    /// Forcing periods discarded before recording.
    #[arg(long, default_value_t = 1000, value_name = "N")]
    pub transient: u32,
    /// Longest transient: a response still converging after --transient periods keeps
    /// integrating until settled or this (default 10 × --transient; equal: fixed transient).
    #[arg(long, value_name = "N")]
    pub max_transient: Option<u32>,
    /// Forcing periods recorded (one Poincaré point each).
    #[arg(long, default_value_t = 256, value_name = "N")]
    pub record: u32,
    /// Steps per forcing period (rk4, rk6, rk8; 256 is RK4's: rk6/rk8 reach the same error
    /// with far fewer, e.g. --max-step 0.15 / 0.4).
    /// Default 256; raised when the model's fastest natural frequency needs more (the JSON
    /// `settings` report the count used). Not together with --max-step.
    #[arg(long, value_name = "N")]
    pub steps_per_period: Option<u32>,
    /// Largest step in τ: rk4, rk6 and rk8 then take the fewest steps per period that keep the
    /// step at most this (instead of --steps-per-period); gear and dp5 cap their step.
    #[arg(long, value_name = "H")]
    pub max_step: Option<f64>,
    /// Relative tolerance (gear, dp5).
    #[arg(long, default_value_t = 1e-9)]
    pub rtol: f64,
    /// Absolute tolerance (gear, dp5).
    #[arg(long, default_value_t = 1e-11)]
    pub atol: f64,
}

/// `facegear response`.
#[derive(Debug, Clone, Args)]
pub struct ResponseArgs {
    /// Dimensionless mesh frequency ω_h.
    #[arg(long, default_value_t = 1.22, allow_negative_numbers = true)]
    pub omega: f64,
    /// Pinion speed in rev/min instead of --omega (needs a physical --params set:
    /// ω_h = 2π z1 rpm / (60 ω_n)).
    #[arg(long, value_name = "N", conflicts_with_all = ["omega", "mesh_hz"], allow_negative_numbers = true)]
    pub rpm: Option<f64>,
    /// Mesh frequency in Hz instead of --omega (needs a physical --params set:
    /// ω_h = 2π f / ω_n).
    #[arg(long, value_name = "F", conflicts_with = "omega", allow_negative_numbers = true)]
    pub mesh_hz: Option<f64>,
    /// The parameter set, backlash, solver, transient and window.
    #[command(flatten)]
    pub run: RunFlags,
    /// Write DIR/response.png (six panels) and the data behind it.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Figure format(s) of --out.
    #[arg(long, value_enum, default_value_t = FigureFormats::Both)]
    pub format: FigureFormats,
    /// Figure size of --out in pixels (default 1800x1100).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Print exactly one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `facegear basins`: the basins of attraction of one operating point in a plane of initial
/// conditions (docs/guide/attractors.md).
#[derive(Debug, Clone, Args)]
pub struct BasinsArgs {
    /// Dimensionless mesh frequency ω_h.
    #[arg(long, allow_negative_numbers = true)]
    pub omega: f64,
    /// The parameter set, backlash, solver, transient and window of every start.
    #[command(flatten)]
    pub run: RunFlags,
    /// The two states spanning the plane of initial conditions (STATE_NAMES; the others at
    /// the static equilibrium).
    #[arg(long, value_name = "X,Y", default_value = "lam,dlam")]
    pub plane: String,
    /// The plane's extent LO:HI,LO:HI in the two states (default: the start box, the static
    /// equilibrium ± its half-widths).
    #[arg(long, value_name = "LO:HI,LO:HI", allow_hyphen_values = true)]
    pub range: Option<String>,
    /// Cells NxM: N along the first state, M along the second (each 1 to 2048).
    #[arg(long, value_name = "NxM", default_value = "200x200")]
    pub grid: String,
    /// The output directory (basins.parquet, attractors.parquet, manifest.json, basins.png).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Worker threads (default: SLURM_CPUS_PER_TASK, else all cores).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub threads: Option<usize>,
    /// Run the chunks with index % N == K, K from 0, into DIR/shard-K-of-N (default: from
    /// SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX when set); `facegear merge` joins them.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Continue an interrupted run in the same directory (committed chunks are kept).
    #[arg(long)]
    pub resume: bool,
    /// Figure format(s).
    #[arg(long, value_enum, default_value_t = FigureFormats::Both)]
    pub format: FigureFormats,
    /// Figure size in pixels (default 1500x1100).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
}

/// `facegear sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Sweep file (TOML); default: the embedded sweeps/default.toml.
    pub sweep_file: Option<PathBuf>,
    /// Output directory (default: the sweep's `[output] dir`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads (default: SLURM_CPUS_PER_TASK, else all cores).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub threads: Option<usize>,
    /// Run the K-th of N disjoint parts of the plan, K from 0 (default: from SLURM_ARRAY_TASK_ID
    /// or JOB_COMPLETION_INDEX when set).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Continue an interrupted run in the same directory.
    #[arg(long)]
    pub resume: bool,
    /// Plot the dataset when the sweep is complete.
    #[arg(long)]
    pub plot: bool,
    /// Work units per committed Parquet part (at most; a part is also committed every few
    /// seconds). Smaller loses less to a kill and makes more files.
    #[arg(long, value_name = "N", default_value_t = 64)]
    pub commit_units: usize,
    /// Print the plan (jobs, units, estimated time from a short calibration run, output size)
    /// and write nothing.
    #[arg(long)]
    pub dry_run: bool,
}

/// `facegear continue`.
#[derive(Debug, Args)]
pub struct ContinueArgs {
    /// Sweep file (TOML) with a `[continuation]` table.
    pub file: PathBuf,
    /// Output directory (default: the file's `[output] dir`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads: families run in parallel (default: SLURM_CPUS_PER_TASK, else all cores).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub threads: Option<usize>,
    /// Run the backlash values with index % N == K, K from 0, into DIR/shard-K-of-N (default:
    /// from SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX when set).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Continue an interrupted run in the same directory (families already written are kept).
    #[arg(long)]
    pub resume: bool,
}

/// `facegear stability`.
#[derive(Debug, Args)]
pub struct StabilityArgs {
    /// Stability file (TOML) with a `[stability]` table.
    pub file: PathBuf,
    /// Output directory (default: the file's `[output] dir`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads: lines and cells run in parallel (default: SLURM_CPUS_PER_TASK, else all
    /// cores).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub threads: Option<usize>,
    /// Run the parameter values with index % N == K, K from 0, into DIR/shard-K-of-N (default:
    /// from SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX when set).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Continue an interrupted run in the same directory (lines already written are kept).
    #[arg(long)]
    pub resume: bool,
}

/// `facegear plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// A dataset directory.
    pub dir: PathBuf,
    /// Figure format(s).
    #[arg(long, value_enum, default_value_t = FigureFormats::Both)]
    pub format: FigureFormats,
    /// The stored state drawn in the bifurcation diagrams (default: lam, else the first stored).
    #[arg(long, value_name = "NAME")]
    pub state: Option<String>,
    /// Where to write the figures (default: the dataset directory).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Size of every figure in pixels (default: each figure's own).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// A continuation dataset (`facegear continue`) whose branches are drawn over this sweep's
    /// bifurcation diagram and frequency response.
    #[arg(long, value_name = "CONT_DIR")]
    pub branches: Option<PathBuf>,
}

/// `facegear report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A dataset directory.
    pub dir: PathBuf,
}

/// Which figure files to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FigureFormats {
    /// PNG only.
    Png,
    /// SVG only.
    Svg,
    /// PNG and SVG.
    Both,
}

impl FigureFormats {
    /// The formats, PNG first.
    pub fn list(self) -> Vec<crate::plot::Format> {
        use crate::plot::Format;
        match self {
            FigureFormats::Png => vec![Format::Png],
            FigureFormats::Svg => vec![Format::Svg],
            FigureFormats::Both => vec![Format::Png, Format::Svg],
        }
    }
}

/// `WxH` in pixels, each 64 to 16384.
fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("expected WxH, got {s:?}"))?;
    let side = |v: &str| -> Result<u32, String> {
        match v.trim().parse::<u32>() {
            Ok(n) if (64..=16384).contains(&n) => Ok(n),
            _ => Err(format!("each side of WxH must be an integer from 64 to 16384, got {v:?}")),
        }
    };
    Ok((side(w)?, side(h)?))
}

/// `facegear merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Shard output directories of one plan.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// The merged dataset's directory.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// `facegear slurm`.
#[derive(Debug, Args)]
pub struct SlurmArgs {
    /// Sweep file (TOML); or none, and `-- basins FLAGS` after the other flags.
    pub sweep_file: Option<PathBuf>,
    /// Number of array tasks.
    #[arg(long, value_name = "N")]
    pub shards: u32,
    /// Slurm partition.
    #[arg(long)]
    pub partition: Option<String>,
    /// Time limit per array task (Slurm syntax, e.g. 02:00:00).
    #[arg(long, default_value = "04:00:00")]
    pub time: String,
    /// CPUs per array task.
    #[arg(long, default_value_t = 2)]
    pub cpus_per_task: u32,
    /// Output directory of the sweep (shards go below it).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Where to write the script (default: <sweep name>.sbatch in the current directory).
    #[arg(long, value_name = "FILE")]
    pub script: Option<PathBuf>,
    /// The facegear binary the jobs run (default: this one's absolute path).
    #[arg(long, value_name = "PATH")]
    pub binary: Option<PathBuf>,
    /// A basins run instead of a sweep: `-- basins FLAGS` (every flag but --out, --shard and
    /// --resume, which the array script sets; --out is required).
    #[arg(last = true, value_name = "basins FLAGS")]
    pub basins: Vec<String>,
}
