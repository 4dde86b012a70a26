//! The [`Plan`]: resolved settings, the jobs and work units (computed on demand from the grid,
//! never stored), the fingerprint, a description and a size estimate.

use std::fmt::Write as _;
use std::path::PathBuf;

use facegear_core::Params;

use crate::fingerprint::Fnv64;

/// The 12 state names in state-vector order (docs/reference/datasets.md): `lam` is λ.
pub const STATE_NAMES: [&str; 12] =
    ["y1", "z1", "y2", "z2", "x2", "lam", "dy1", "dz1", "dy2", "dz2", "dx2", "dlam"];

/// The integrator: the one list of methods, defined in the core.
pub use facegear_core::solver::Method;

/// `[solver]` settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SolverSettings {
    /// The integrator (default `rk4`).
    pub method: Method,
    /// Fixed steps per forcing period for `rk4`, `rk6` and `rk8` (default 256).
    pub steps_per_period: u32,
    /// Largest step in τ (`solver.max_step`, default unset). For `rk4` it replaces
    /// `steps_per_period` (and likewise for `rk6`, `rk8`): each job takes the fewest steps per period that keep the step at
    /// most this; for `gear` and `dp5` it caps the step.
    pub max_step: Option<f64>,
    /// Relative tolerance for `gear` and `dp5` (default 1e-9).
    pub rtol: f64,
    /// Absolute tolerance for `gear` and `dp5` (default 1e-11).
    pub atol: f64,
    /// Step budget per job (default 50 000 000); a job that exceeds it is a `failed` row.
    pub max_steps: u64,
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            method: Method::Rk4,
            steps_per_period: 256,
            max_step: None,
            rtol: 1e-9,
            atol: 1e-11,
            max_steps: 50_000_000,
        }
    }
}

/// `[analysis]` settings.
#[derive(Debug, Clone, PartialEq)]
pub struct AnalysisSettings {
    /// Forcing periods integrated and discarded before recording (default 1000).
    pub transient_periods: u32,
    /// Forcing periods recorded: one Poincaré point each (default 256, at least 8).
    pub record_periods: u32,
    /// Samples per period kept over the record for λ statistics and the spectrum (default 64).
    pub samples_per_period: u32,
    /// Largest period n a `period-n` class may have (default 32, capped at record_periods / 2
    /// when not given; at most record_periods / 2 when given).
    pub max_period: u32,
    /// Compute the largest Lyapunov exponent (default true).
    pub lyapunov: bool,
    /// Longest transient: a job whose section is still converging after `transient_periods`
    /// keeps integrating (a window at a time) until it has settled or this is reached (default
    /// 10 × `transient_periods`; equal to it keeps the transient fixed).
    pub max_transient_periods: u32,
    /// Locate the bifurcations between neighbouring jobs (default true): `[analysis] locate`.
    pub locate: bool,
    /// Width of the final bracket on the axis a bifurcation is located on (default 1e-6;
    /// positive and below the grid step): `[analysis] locate_tol`.
    pub locate_tol: f64,
    /// Starts per job (default 1, the usual start alone): `[analysis] initial_states`. With
    /// more, each job also runs seeded starts and tells its coexisting attractors apart
    /// (docs/guide/attractors.md).
    pub initial_states: u32,
    /// Seed of the seeded starts (default 0): `[analysis] seed`.
    pub seed: u64,
}

/// Default of [`AnalysisSettings::locate_tol`].
pub const DEFAULT_LOCATE_TOL: f64 = 1e-6;

impl Default for AnalysisSettings {
    fn default() -> Self {
        AnalysisSettings {
            transient_periods: 1000,
            record_periods: 256,
            samples_per_period: 64,
            max_period: 32,
            lyapunov: true,
            max_transient_periods: 10_000,
            locate: true,
            locate_tol: DEFAULT_LOCATE_TOL,
            initial_states: 1,
            seed: 0,
        }
    }
}

/// `[output]` settings.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputSettings {
    /// Output directory as written (default `results/<name>`), relative to the working directory.
    pub dir: PathBuf,
    /// Indices into the 12-state vector of the states stored per Poincaré point, in column order.
    pub states: Vec<usize>,
    /// Their names ([`STATE_NAMES`]), the Parquet column names.
    pub state_names: Vec<&'static str>,
}

/// `[plan]` settings: how jobs are grouped into work units.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitSettings {
    /// Independent jobs per unit (default 8).
    pub chunk_size: u32,
    /// Chain jobs per segment (default 50).
    pub segment_length: u32,
    /// Preceding chain ω values run, unrecorded, before a segment's first job (default 8).
    pub warmup: u32,
}

impl Default for UnitSettings {
    fn default() -> Self {
        UnitSettings { chunk_size: 8, segment_length: 50, warmup: 8 }
    }
}

/// `grid.direction`: how the ω_h axis is traversed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DirectionMode {
    /// Every job from the static equilibrium.
    Independent,
    /// Warm-started chains in increasing ω_h.
    Up,
    /// Warm-started chains in decreasing ω_h.
    Down,
    /// Both chains (up first).
    Both,
}

impl DirectionMode {
    /// `"independent"`, `"up"`, `"down"` or `"both"`.
    pub fn as_str(self) -> &'static str {
        match self {
            DirectionMode::Independent => "independent",
            DirectionMode::Up => "up",
            DirectionMode::Down => "down",
            DirectionMode::Both => "both",
        }
    }
    /// Parses the four names.
    pub fn parse(s: &str) -> Option<DirectionMode> {
        match s {
            "independent" => Some(DirectionMode::Independent),
            "up" => Some(DirectionMode::Up),
            "down" => Some(DirectionMode::Down),
            "both" => Some(DirectionMode::Both),
            _ => None,
        }
    }
    /// The job directions this mode produces, in job-id order.
    pub fn directions(self) -> &'static [Direction] {
        match self {
            DirectionMode::Independent => &[Direction::Independent],
            DirectionMode::Up => &[Direction::Up],
            DirectionMode::Down => &[Direction::Down],
            DirectionMode::Both => &[Direction::Up, Direction::Down],
        }
    }
}

/// The direction of one job: the dataset's `direction` column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Started from the static equilibrium.
    Independent,
    /// Warm-started from the next lower ω_h.
    Up,
    /// Warm-started from the next higher ω_h.
    Down,
}

impl Direction {
    /// `"independent"`, `"up"` or `"down"` (the `direction` column value).
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Independent => "independent",
            Direction::Up => "up",
            Direction::Down => "down",
        }
    }
}

/// The grid as resolved: sorted distinct axes.
#[derive(Debug, Clone, PartialEq)]
pub struct GridSummary {
    /// ω_h values, ascending.
    pub omegas: Vec<f64>,
    /// Dimensionless half-backlash values, ascending.
    pub backlashes: Vec<f64>,
    /// Traversal.
    pub direction: DirectionMode,
    /// Parameter axes besides ω_h and backlash (`[grid] zeta_m = …`), in the order given.
    pub axes: Vec<ParamAxis>,
    /// The axis warm-started chains follow (`[grid] chain`, default ω_h).
    pub chain: ChainAxis,
    /// When ω_h was given as a physical speed (`rpm` or `mesh_hz`): the key and the conversion.
    pub speed: Option<SpeedAxis>,
}

/// Most parameter axes a grid may have besides ω_h and backlash.
pub const MAX_PARAM_AXES: usize = 3;

/// Most extra columns a job carries: a speed column and the parameter axes.
pub const MAX_AXIS_COLUMNS: usize = MAX_PARAM_AXES + 1;

/// One parameter axis: a scalar parameter key (or `eps_scale`, `e_scale`) and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamAxis {
    /// The key: a scalar key of docs/reference/sweep-file.md "Parameters", `eps_scale` or
    /// `e_scale`.
    pub key: &'static str,
    /// Its values, ascending.
    pub values: Vec<f64>,
}

impl ParamAxis {
    /// Sets this axis's parameter to `value` in `p`: the scalar key, or for `eps_scale` /
    /// `e_scale` every stiffness-variation / error harmonic multiplied by `value`.
    pub fn apply(&self, p: &mut Params, value: f64) {
        crate::params_file::apply_axis_value(p, self.key, value);
    }
}

/// The axis warm-started chains run along.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChainAxis {
    /// ω_h (the default; also when ω_h is given as `rpm` or `mesh_hz`).
    Omega,
    /// The half backlash.
    Backlash,
    /// The parameter axis at this index of [`GridSummary::axes`].
    Param(usize),
}

/// ω_h given as a physical speed: `omega = value × factor`.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedAxis {
    /// `"rpm"` (pinion speed, rev/min) or `"mesh_hz"` (mesh frequency, Hz).
    pub key: &'static str,
    /// The values as given, ascending (ω_h = value × factor, in the same order).
    pub values: Vec<f64>,
    /// ω_h per unit of the key: 2π z1 / (60 ω_n) for rpm, 2π / ω_n for mesh_hz.
    pub factor: f64,
    /// The mesh's natural frequency ω_n = sqrt(km/Me) of the physical set, rad/s.
    pub omega_n: f64,
    /// Pinion teeth z1 of the physical set.
    pub z1: f64,
}

impl GridSummary {
    /// The names of the extra columns every job carries ([`Job::columns`]), in order: the
    /// speed key (when ω_h was given as `rpm` / `mesh_hz`), then the parameter axes.
    pub fn column_names(&self) -> Vec<&'static str> {
        self.speed.iter().map(|s| s.key).chain(self.axes.iter().map(|a| a.key)).collect()
    }

    /// The name of the chain axis (`omega`, `backlash` or the parameter key).
    pub fn chain_key(&self) -> &'static str {
        match self.chain {
            ChainAxis::Omega => self.speed.as_ref().map_or("omega", |s| s.key),
            ChainAxis::Backlash => "backlash",
            ChainAxis::Param(i) => self.axes[i].key,
        }
    }

    /// `base` with the parameter axes set to `job`'s values (backlash is left to the caller,
    /// which replaces `b` per job).
    pub fn apply(&self, base: &mut Params, job: &Job) {
        let skip = usize::from(self.speed.is_some());
        for (i, axis) in self.axes.iter().enumerate() {
            axis.apply(base, job.columns[skip + i]);
        }
    }

    /// Whether the grid has anything beyond the ω_h × backlash grid chained along ω_h (the
    /// fingerprint of such a plan hashes the extra axes; older plans keep theirs).
    fn is_extended(&self) -> bool {
        !self.axes.is_empty() || self.chain != ChainAxis::Omega || self.speed.is_some()
    }
}

/// One operating point: a summary row and `record_periods` points rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Job {
    /// Stable id: `plan.job(i).job_id == i`; ordered by (direction, backlash index, ω index),
    /// independent/up before down: `id = (direction index · nb + backlash index) · nw + ω index`.
    pub job_id: u64,
    /// ω_h.
    pub omega: f64,
    /// Dimensionless half backlash b (replaces the model's `b`).
    pub backlash: f64,
    /// Direction.
    pub direction: Direction,
    /// The values of [`GridSummary::column_names`], in that order; the rest 0.
    pub columns: [f64; MAX_AXIS_COLUMNS],
}

/// A unit of work run by one worker, start to end, in order.
///
/// Independent unit: each job from the static equilibrium. Chain unit (`warm_start`): the first
/// warm-up ω (or, without warm-ups, the first job) starts from the static equilibrium; every
/// later run starts from the final state of the run before it. Warm-up runs are integrated
/// like jobs (transient and record periods) but produce no rows.
#[derive(Debug, Clone, PartialEq)]
pub struct WorkUnit {
    /// Its id: `plan.unit(i).unit_id == i`.
    pub unit_id: u64,
    /// Job ids in run order (ascending ω for up, descending for down).
    pub jobs: Vec<u64>,
    /// ω values run before the first job, in run order; empty for independent units and for
    /// the first segment of a chain.
    pub warmup_omegas: Vec<f64>,
    /// The jobs whose operating points are run, unrecorded, before the first job (the chain
    /// positions before the segment), in run order; `warmup_omegas` holds their ω_h.
    pub warmup_jobs: Vec<u64>,
    /// The backlash of the unit's first job (of every job unless the chain runs along backlash).
    pub backlash: f64,
    /// The direction of every job of the unit.
    pub direction: Direction,
    /// `true` for chain units (each run warm-starts from the previous one).
    pub warm_start: bool,
}

/// Where a chain unit sits on its chain: the line (direction and other-axes combination) and
/// the segment's place on it.
///
/// Segments of one line are consecutive unit ids: segment `index` of line `line` is unit
/// `line · count + index`, and its predecessor on the chain is the unit before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// The chain: `direction index · nb + other-axes index` (with only ω_h and backlash, the
    /// backlash index).
    pub line: u64,
    /// The segment's place on the chain, from 0 (the segment that starts the chain).
    pub index: u64,
    /// Segments on the chain.
    pub count: u64,
}

impl Segment {
    /// The unit id of the segment before this one on the chain (`None` for the first).
    pub fn predecessor(self) -> Option<u64> {
        (self.index > 0).then(|| self.line * self.count + self.index - 1)
    }
    /// The unit id of segment `index` of this chain.
    pub fn unit_of(self, index: u64) -> u64 {
        self.line * self.count + index
    }
}

/// A resolved sweep: a pure function of the sweep text and the parameter file it names.
///
/// Jobs and work units are not stored: [`Plan::job`] and [`Plan::unit`] compute them from
/// `grid` and `layout`, so a plan's size does not grow with the number of jobs.
#[derive(Debug, Clone)]
pub struct Plan {
    /// `name`.
    pub name: String,
    /// Optional `description`.
    pub description: Option<String>,
    /// The sweep file as given.
    pub source_text: String,
    /// Where it came from (a path, or `<built-in default>`).
    pub origin: String,
    /// The resolved base parameters (each job replaces `b` with its backlash).
    pub params: Params,
    /// Solver settings.
    pub solver: SolverSettings,
    /// Analysis settings.
    pub analysis: AnalysisSettings,
    /// Output settings.
    pub output: OutputSettings,
    /// Work-unit layout settings.
    pub layout: UnitSettings,
    /// The grid.
    pub grid: GridSummary,
    /// 16 hex digits (FNV-1a 64) over everything that determines the rows.
    pub fingerprint: String,
}

/// A size estimate, so a run can be refused before it starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Estimate {
    /// Jobs (summary rows).
    pub jobs: u64,
    /// Work units.
    pub units: u64,
    /// Warm-up runs (integrated, not recorded).
    pub warmup_runs: u64,
    /// Forcing periods integrated in all, transients and warm-ups included.
    pub periods_total: u64,
    /// Rows of `points/` of the jobs' usual starts (jobs × record_periods).
    pub points_rows: u64,
    /// At most rows of `points/`: with `initial_states = N` a job's further attractors add
    /// their points, up to N attractors per job.
    pub points_rows_max: u64,
    /// Bytes on disk for the whole output directory with [`Estimate::points_rows`].
    pub output_bytes_estimate: u64,
    /// Bytes on disk with [`Estimate::points_rows_max`] (the disk check's bound).
    pub output_bytes_max: u64,
}

/// Bytes of the fixed points columns (job_id, omega, backlash, k, direction) per row, raw.
const POINT_FIXED_BYTES: u64 = 32;
/// Bytes per job of the summary row (numbers, class/contact/status strings, message) and of
/// its final state.
const SUMMARY_ROW_BYTES: u64 = 360;
/// Per committed part: the Parquet footers and metadata of its summary, points and side files.
const PER_PART_BYTES: u64 = 32 * 1024;
/// Work units per committed part at most (`facegear sweep --commit-units`' default).
const UNITS_PER_PART: u64 = 64;
/// Manifest, fingerprint and slack.
const FIXED_BYTES: u64 = 64 * 1024;

impl Plan {
    /// The job with id `id`, or `None` past [`Plan::job_count`].
    pub fn job(&self, id: u64) -> Option<Job> {
        self.index().job(id)
    }

    /// The number of jobs (ids `0..job_count()`).
    pub fn job_count(&self) -> u64 {
        self.index().job_count()
    }

    /// All jobs, in id order.
    pub fn jobs(&self) -> impl Iterator<Item = Job> + '_ {
        let l = self.index();
        (0..l.job_count()).filter_map(move |id| l.job(id))
    }

    /// The work unit with id `id` (built on demand), or `None` past [`Plan::unit_count`].
    pub fn unit(&self, id: u64) -> Option<WorkUnit> {
        self.index().unit(id)
    }

    /// The number of jobs of unit `id` (its `jobs.len()`), without building it.
    pub fn unit_len(&self, id: u64) -> Option<u64> {
        self.index().unit_span(id).map(|s| s.end - s.start)
    }

    /// The number of work units (ids `0..unit_count()`).
    pub fn unit_count(&self) -> u64 {
        self.index().unit_count()
    }

    /// Where chain unit `id` sits on its chain; `None` for independent units and past
    /// [`Plan::unit_count`].
    pub fn segment(&self, id: u64) -> Option<Segment> {
        self.index().segment(id)
    }

    /// The number of pieces [`Plan::shard`] deals out: the work units of independent jobs, the
    /// chains of warm-started ones (a chain is never split between shards). More shards than
    /// this leave some empty.
    pub fn shard_pieces(&self) -> u64 {
        let index = self.index();
        if index.chained() {
            index.lines()
        } else {
            index.unit_count()
        }
    }

    /// All work units, in id order (each built on demand).
    pub fn units(&self) -> impl Iterator<Item = WorkUnit> + '_ {
        let l = self.index();
        (0..l.unit_count()).filter_map(move |id| l.unit(id))
    }

    fn index(&self) -> JobIndex<'_> {
        JobIndex { grid: &self.grid, settings: &self.layout }
    }

    /// Sizes: jobs, units, periods integrated, points rows and bytes on disk. Bytes: the points
    /// at their raw size (compressed Parquet of doubles is about that), the summary rows and
    /// final states, each committed part's file overhead, 64 KiB fixed.
    pub fn estimate(&self) -> Estimate {
        let per_run =
            u64::from(self.analysis.transient_periods) + u64::from(self.analysis.record_periods);
        let index = self.index();
        let jobs = index.job_count();
        let units = index.unit_count();
        let warmup_runs = index.warmup_runs();
        let points_rows = jobs * u64::from(self.analysis.record_periods);
        let points_rows_max = points_rows * u64::from(self.analysis.initial_states.max(1));
        // Section states are doubles that barely compress; the fixed columns compress well:
        // about the raw size in all (the small test sweep: 1152 rows of 12 states, 139 kB).
        let row = POINT_FIXED_BYTES + 8 * self.output.states.len() as u64;
        let rest = jobs * SUMMARY_ROW_BYTES
            + (units.div_ceil(UNITS_PER_PART) + 1) * PER_PART_BYTES
            + FIXED_BYTES;
        Estimate {
            jobs,
            units,
            warmup_runs,
            periods_total: (jobs + warmup_runs) * per_run,
            points_rows,
            points_rows_max,
            output_bytes_estimate: points_rows * row + rest,
            output_bytes_max: points_rows_max * row + rest,
        }
    }

    /// How the jobs are grouped into units, in a sentence or two (for the manifest and logs).
    pub fn describe_units(&self) -> String {
        let nw = self.grid.omegas.len();
        let nb = self.grid.backlashes.len();
        let mut axes = format!("{nw} omega x {nb} backlash");
        for a in &self.grid.axes {
            let _ = write!(axes, " x {} {}", a.values.len(), a.key);
        }
        let mut s = format!(
            "{} jobs ({axes} x {}) in {} work units: ",
            self.job_count(),
            self.grid.direction.as_str(),
            self.unit_count()
        );
        match self.grid.direction {
            DirectionMode::Independent => {
                let _ = write!(
                    s,
                    "independent jobs from the static equilibrium, in chunks of up to {} jobs of one backlash value.",
                    self.layout.chunk_size
                );
            }
            mode => {
                let key = self.grid.chain_key();
                let chains = match mode {
                    DirectionMode::Up => format!("one up chain (increasing {key})"),
                    DirectionMode::Down => format!("one down chain (decreasing {key})"),
                    _ => format!(
                        "an up chain (increasing {key}) and then a down chain (decreasing {key})"
                    ),
                };
                let per = if self.grid.is_extended() {
                    "combination of the other axes"
                } else {
                    "backlash value"
                };
                let _ = write!(
                    s,
                    "{chains} per {per}, each job warm-started from the final state of the one before; \
                     chains split into segments of up to {} jobs, every segment after the first preceded by up to \
                     {} warm-up runs at the preceding {key} values (integrated, not recorded) from the static \
                     equilibrium; where a segment's last warm-up run does not end on the periodic orbit and state \
                     the chain reached there, its jobs are re-run from the chain's true state until they rejoin \
                     it, so the rows are those of the unbroken chain up to the attractor.",
                    self.layout.segment_length, self.layout.warmup
                );
            }
        }
        s
    }
}

/// The jobs and units of a grid, computed from their ids (MODEL-independent arithmetic).
///
/// Jobs: `id = (di · nb + bi) · nw + wi` for direction index `di` (in
/// [`DirectionMode::directions`] order), backlash index `bi` and ω index `wi`. Units: every
/// (direction, backlash) line is cut into the same number of units, `ceil(nw / size)` with
/// `size` the chunk size (independent) or the segment length (chains), so unit `u` is piece
/// `u mod per_line` of line `u / per_line`; a piece covers run-order positions
/// `[piece · size, min((piece + 1) · size, nw))`, position `p` being ω index `p` (independent,
/// up) or `nw − 1 − p` (down). A chain piece after the first is preceded by the up to `warmup`
/// positions before it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct JobIndex<'a> {
    pub(crate) grid: &'a GridSummary,
    pub(crate) settings: &'a UnitSettings,
}

/// A unit's place: its line (direction and backlash indices) and its run-order positions.
struct UnitSpan {
    di: usize,
    bi: usize,
    start: u64,
    end: u64,
    warmup_start: u64,
}

impl JobIndex<'_> {
    /// Number of dimensions: ω_h, backlash, then the parameter axes.
    fn dims(&self) -> usize {
        2 + self.grid.axes.len()
    }
    fn dim_len(&self, d: usize) -> u64 {
        (match d {
            0 => self.grid.omegas.len(),
            1 => self.grid.backlashes.len(),
            k => self.grid.axes[k - 2].values.len(),
        }) as u64
    }
    /// The dimension warm-started chains (and the positions of a line) run along.
    fn chain_dim(&self) -> usize {
        match self.grid.chain {
            ChainAxis::Omega => 0,
            ChainAxis::Backlash => 1,
            ChainAxis::Param(i) => 2 + i,
        }
    }
    /// Length of one line (the chain axis).
    pub(crate) fn nw(&self) -> u64 {
        self.dim_len(self.chain_dim())
    }
    /// Number of combinations of the other axes.
    fn nb(&self) -> u64 {
        let c = self.chain_dim();
        (0..self.dims()).filter(|&d| d != c).map(|d| self.dim_len(d)).product()
    }
    fn directions(&self) -> &'static [Direction] {
        self.grid.direction.directions()
    }
    pub(crate) fn chained(&self) -> bool {
        self.grid.direction != DirectionMode::Independent
    }
    /// Jobs per unit at most: the chunk size or the segment length (at least 1).
    fn size(&self) -> u64 {
        let s =
            if self.chained() { self.settings.segment_length } else { self.settings.chunk_size };
        u64::from(s.max(1))
    }
    fn per_line(&self) -> u64 {
        self.nw().div_ceil(self.size())
    }
    pub(crate) fn lines(&self) -> u64 {
        self.directions().len() as u64 * self.nb()
    }
    pub(crate) fn job_count(&self) -> u64 {
        self.lines() * self.nw()
    }
    pub(crate) fn unit_count(&self) -> u64 {
        self.lines() * self.per_line()
    }
    /// The index on each dimension of the job at chain position `ci` of the other-axes
    /// combination `bi` (mixed radix over the non-chain dimensions in dimension order, the
    /// first most significant: with only ω_h and backlash, `bi` is the backlash index).
    fn indices(&self, bi: u64, ci: u64) -> [usize; 2 + MAX_PARAM_AXES] {
        let c = self.chain_dim();
        let mut idx = [0usize; 2 + MAX_PARAM_AXES];
        idx[c] = ci as usize;
        let mut rest = bi;
        for d in (0..self.dims()).rev().filter(|&d| d != c) {
            let n = self.dim_len(d);
            idx[d] = (rest % n) as usize;
            rest /= n;
        }
        idx
    }
    pub(crate) fn job(&self, id: u64) -> Option<Job> {
        if id >= self.job_count() {
            return None;
        }
        let (line, wi) = (id / self.nw(), id % self.nw());
        let (di, bi) = (line / self.nb(), line % self.nb());
        let idx = self.indices(bi, wi);
        let mut columns = [0.0; MAX_AXIS_COLUMNS];
        let mut n = 0;
        if let Some(s) = &self.grid.speed {
            columns[0] = s.values[idx[0]];
            n = 1;
        }
        for (k, axis) in self.grid.axes.iter().enumerate() {
            columns[n + k] = axis.values[idx[2 + k]];
        }
        Some(Job {
            job_id: id,
            omega: self.grid.omegas[idx[0]],
            backlash: self.grid.backlashes[idx[1]],
            direction: self.directions()[di as usize],
            columns,
        })
    }
    fn unit_span(&self, id: u64) -> Option<UnitSpan> {
        if id >= self.unit_count() {
            return None;
        }
        let (line, piece) = (id / self.per_line(), id % self.per_line());
        let start = piece * self.size();
        let end = (start + self.size()).min(self.nw());
        let warmup_start = if self.chained() {
            start.saturating_sub(u64::from(self.settings.warmup))
        } else {
            start
        };
        Some(UnitSpan {
            di: (line / self.nb()) as usize,
            bi: (line % self.nb()) as usize,
            start,
            end,
            warmup_start,
        })
    }
    pub(crate) fn segment(&self, id: u64) -> Option<Segment> {
        if !self.chained() || id >= self.unit_count() {
            return None;
        }
        let count = self.per_line();
        Some(Segment { line: id / count, index: id % count, count })
    }
    /// The chain index at run-order position `pos` of a line of direction `direction`.
    fn omega_index(&self, direction: Direction, pos: u64) -> u64 {
        match direction {
            Direction::Down => self.nw() - 1 - pos,
            _ => pos,
        }
    }
    pub(crate) fn unit(&self, id: u64) -> Option<WorkUnit> {
        let s = self.unit_span(id)?;
        let direction = self.directions()[s.di];
        let first = (s.di as u64 * self.nb() + s.bi as u64) * self.nw();
        let warmup_jobs: Vec<u64> =
            (s.warmup_start..s.start).map(|p| first + self.omega_index(direction, p)).collect();
        let first_job = first + self.omega_index(direction, s.start);
        Some(WorkUnit {
            unit_id: id,
            jobs: (s.start..s.end).map(|p| first + self.omega_index(direction, p)).collect(),
            warmup_omegas: warmup_jobs
                .iter()
                .filter_map(|&j| self.job(j))
                .map(|j| j.omega)
                .collect(),
            warmup_jobs,
            backlash: self.job(first_job).map_or(f64::NAN, |j| j.backlash),
            direction,
            warm_start: direction != Direction::Independent,
        })
    }
    /// Warm-up runs of all units.
    pub(crate) fn warmup_runs(&self) -> u64 {
        if !self.chained() {
            return 0;
        }
        let w = u64::from(self.settings.warmup);
        let per_line: u64 = (0..self.per_line()).map(|piece| (piece * self.size()).min(w)).sum();
        per_line * self.lines()
    }
}

/// Hashes the canonical text of the resolved parameters (bit-exact), solver, analysis and stored
/// states into `h`: the part of a fingerprint shared by sweep plans and continuation files.
pub(crate) fn hash_settings(
    h: &mut Fnv64,
    params: &Params,
    solver: &SolverSettings,
    analysis: &AnalysisSettings,
    output: &OutputSettings,
) {
    let bits = |x: f64| format!("{:016x}", x.to_bits());
    let list = |v: &[f64]| v.iter().map(|&x| bits(x)).collect::<Vec<_>>().join(",");
    // Destructured without `..`: a new field in core fails to compile here until it is hashed.
    let Params {
        alpha_deg,
        delta_deg,
        mu1,
        mu2,
        kappa_y1,
        zeta_y1,
        kappa_z1,
        zeta_z1,
        kappa_y2,
        zeta_y2,
        kappa_z2,
        zeta_z2,
        kappa_x2,
        zeta_x2,
        zeta_m,
        eps,
        theta_k,
        f1m,
        f1v_amp,
        f1v_phase,
        e_bar,
        theta_e,
        b,
        backlash,
        rot_coupling,
        poly_range,
        poly_coeffs,
    } = params;
    for (k, v) in [
        ("alpha_deg", alpha_deg),
        ("delta_deg", delta_deg),
        ("mu1", mu1),
        ("mu2", mu2),
        ("kappa_y1", kappa_y1),
        ("zeta_y1", zeta_y1),
        ("kappa_z1", kappa_z1),
        ("zeta_z1", zeta_z1),
        ("kappa_y2", kappa_y2),
        ("zeta_y2", zeta_y2),
        ("kappa_z2", kappa_z2),
        ("zeta_z2", zeta_z2),
        ("kappa_x2", kappa_x2),
        ("zeta_x2", zeta_x2),
        ("zeta_m", zeta_m),
        ("f1m", f1m),
        ("f1v_amp", f1v_amp),
        ("f1v_phase", f1v_phase),
        ("b", b),
        ("poly_range", poly_range),
    ] {
        let _ = writeln!(h, "params.{k}={}", bits(*v));
    }
    let _ = writeln!(h, "params.eps={}", list(eps));
    let _ = writeln!(h, "params.theta_k={}", list(theta_k));
    let _ = writeln!(h, "params.e_bar={}", list(e_bar));
    let _ = writeln!(h, "params.theta_e={}", list(theta_e));
    let _ = writeln!(h, "params.backlash={}", backlash.as_str());
    let _ = writeln!(h, "params.rot_coupling={}", rot_coupling.as_str());
    match poly_coeffs {
        Some(c) => {
            let _ = writeln!(h, "params.poly_coeffs={}", list(c));
        }
        None => {
            let _ = writeln!(h, "params.poly_coeffs=fit");
        }
    }
    let SolverSettings { method, steps_per_period, max_step, rtol, atol, max_steps } = solver;
    let _ = writeln!(
        h,
        "solver={} {steps_per_period} {} {} {max_steps}",
        method.as_str(),
        bits(*rtol),
        bits(*atol)
    );
    // Only when set, so that plans written before the key existed keep their fingerprint.
    if let Some(m) = max_step {
        let _ = writeln!(h, "solver.max_step={}", bits(*m));
    }
    let AnalysisSettings {
        transient_periods,
        record_periods,
        samples_per_period,
        max_period,
        lyapunov,
        max_transient_periods,
        locate,
        locate_tol,
        initial_states,
        seed,
    } = analysis;
    let _ = writeln!(h, "analysis={transient_periods} {record_periods} {samples_per_period} {max_period} {lyapunov}");
    // Only when it extends the transient, so that fixed-transient plans keep their fingerprint.
    if max_transient_periods != transient_periods {
        let _ = writeln!(h, "analysis.max_transient_periods={max_transient_periods}");
    }
    // The located bifurcations are rows too; only when not the defaults, so that plans written
    // before the keys existed keep their fingerprint.
    if !*locate || locate_tol.to_bits() != DEFAULT_LOCATE_TOL.to_bits() {
        let _ = writeln!(h, "analysis.locate={locate} {}", bits(*locate_tol));
    }
    // The attractors are rows too; only with several starts, for the same reason.
    if *initial_states != 1 {
        let _ = writeln!(h, "analysis.initial_states={initial_states} {seed}");
    }
    let _ = writeln!(h, "output.states={:?}", output.states);
}

/// The fingerprint over the canonical text of everything that determines the rows: the resolved
/// parameters (bit-exact), solver, analysis, stored states, jobs and units. Not the name, the
/// output directory, the origin or the comments.
pub(crate) fn fingerprint(
    params: &Params,
    solver: &SolverSettings,
    analysis: &AnalysisSettings,
    output: &OutputSettings,
    index: JobIndex<'_>,
) -> String {
    let mut h = Fnv64::new();
    let bits = |x: f64| format!("{:016x}", x.to_bits());
    let list = |v: &[f64]| v.iter().map(|&x| bits(x)).collect::<Vec<_>>().join(",");
    let _ = writeln!(h, "facegear-plan/1");
    hash_settings(&mut h, params, solver, analysis, output);
    // Only for chains with a handover (the executor rounds the state handed from job to job to
    // 2^-32 and verifies segment joins to the bit, so those rows changed once); independent jobs
    // and chains of one job keep their fingerprint.
    if index.chained() && index.nw() > 1 {
        let _ = writeln!(h, "chain.handover=round-2^-32 joins=verified/1");
    }
    // Only for grids with more than ω_h × backlash chained along ω_h, so that plans written
    // before parameter axes existed keep their fingerprint.
    let grid = index.grid;
    let extended = grid.is_extended();
    let columns = grid.column_names().len();
    if extended {
        for a in &grid.axes {
            let _ = writeln!(h, "grid.axis {}={}", a.key, list(&a.values));
        }
        if let Some(sp) = &grid.speed {
            let _ = writeln!(h, "grid.speed {}={} {}", sp.key, list(&sp.values), bits(sp.factor));
        }
        let _ = writeln!(h, "grid.chain={}", grid.chain_key());
    }
    for j in (0..index.job_count()).filter_map(|id| index.job(id)) {
        let _ = write!(
            h,
            "job {} {} {} {}",
            j.job_id,
            j.direction.as_str(),
            bits(j.omega),
            bits(j.backlash)
        );
        if extended {
            let _ = write!(h, " [{}]", list(&j.columns[..columns]));
        }
        let _ = writeln!(h);
    }
    for u in (0..index.unit_count()).filter_map(|id| index.unit(id)) {
        let _ = writeln!(
            h,
            "unit {} {} {} {} {:?} [{}]",
            u.unit_id,
            u.direction.as_str(),
            bits(u.backlash),
            u.warm_start,
            u.jobs,
            list(&u.warmup_omegas)
        );
    }
    h.hex()
}
