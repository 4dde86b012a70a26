//! One operating point end to end: transient, recorded window (section points, samples,
//! contact clock, Lyapunov exponent), analysis and class.
//!
//! Time line (docs/model.md, "Poincare section"): the solver starts at `(τ = 0, x0)`, runs
//! `transient_periods` periods with a stop at every section `τ = kT`, then records
//! `record_periods` periods: section points `P_k = x(kT)` for `k = k0 .. k0 + R − 1`
//! (`k0 = transient_periods`), `samples_per_period` uniform samples per period (the first on the
//! section), all of them exact solver stops, and ends at `τ = (k0 + R) T`. With
//! `lyapunov = true` the exponent is measured one of two ways:
//! - **Floquet**, when the last [`FLOQUET_TAIL`] transient sections before the warm-up already
//!   repeat with a period `n ≤ floquet_max_period` (to [`FLOQUET_REL_TOL`]): the first solver
//!   integrates the whole run, and after the window the exponent is `ln ρ(Φ) / (n T)`, `Φ` the
//!   monodromy matrix over `n` periods from the window's end (one tangent run per column,
//!   second solver). Exact for the orbit, and `N n` tangent periods instead of
//!   `warmup + R`. Should the window not repeat after all, a Benettin run follows it.
//! - **Benettin** otherwise: the warm-up and the window are integrated as the [`Tangent`]
//!   system `[x; v]` by the second solver, with `v` renormalised at sections.
//!
//! `sys.diverged(x)` is checked at every section (a solver step that overflows is an error
//! of its own).

use crate::analysis::classify::{
    classify, Classification, ClassifyConfig, Evidence, ResponseClass, Undecided,
};
use crate::analysis::contact::{classify_contact, Contact, ContactFractions, RegionClock};
use crate::analysis::lyapunov::{initial_tangent, LyapunovAccumulator, Tangent, TangentState};
use crate::analysis::monodromy::monodromy;
use crate::analysis::poincare::{analyse_section, detect_period, section_tolerance, PeriodConfig};
use crate::analysis::settling::{
    collapsed_period, cycle_limits, drifting_away, remaining_drift, stationary,
};
use crate::analysis::spectrum::{Line, Spectrum, SpectrumWorkspace};
use crate::analysis::zero_one::zero_one_test;
use crate::solver::{NoObserver, SolveError, Solver, SolverStats};
use crate::system::Matrix;
use crate::system::{ForcedSystem, Vector};

/// Settings of one operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResponseConfig {
    /// Forcing periods discarded before recording (default 1000).
    pub transient_periods: u32,
    /// Forcing periods recorded (default 256).
    pub record_periods: u32,
    /// Longest transient (periods): a window whose section is still converging becomes
    /// transient and another window is recorded, until one is settled or the next would start
    /// past this (docs/guide/settling.md). `None`: `transient_periods` (fixed transient).
    pub max_transient_periods: Option<u32>,
    /// Uniform samples per period in the recorded window (default 64).
    pub samples_per_period: u32,
    /// Compute the largest Lyapunov exponent (default true).
    pub lyapunov: bool,
    /// Renormalise the tangent vector at a section when `|v|` leaves `[1/w, w]`, `w` this value
    /// (default 1e3; `1.0` renormalises at every section). The tangent equation is linear in
    /// `v`, so the exponent does not depend on it; a larger window spares solver restarts.
    pub lyapunov_renorm: f64,
    /// Periods at the end of the transient integrated with the tangent system, growth
    /// discarded, so that the tangent vector is aligned when the window starts (default 64;
    /// at most `transient_periods`). Removes the `ln(projection)/t` bias of a random start
    /// direction, which matters for quasi-periodic responses (λ₁ ≈ 0).
    pub lyapunov_warmup: u32,
    /// Longest period (in forcing periods) whose exponent comes from the orbit's Floquet
    /// multipliers instead of the Benettin tangent run (default 8; 0: always Benettin). When
    /// the last [`FLOQUET_TAIL`] transient sections already repeat with a period `n` up to this
    /// (to [`FLOQUET_REL_TOL`]), the window is integrated without the tangent system and the
    /// exponent is `ln ρ(Φ) / (n T)`, `Φ` the monodromy matrix over `n` periods from the
    /// window's end (N tangent runs of `n` periods instead of `warmup + record` periods with
    /// the tangent system). A window that does not repeat after all gets the Benettin run
    /// after it.
    pub floquet_max_period: u32,
    /// Index of the analysed displacement (default 5, λ).
    pub probe: usize,
    /// Index of its derivative (default 11, λ').
    pub probe_rate: usize,
    /// Half backlash `b` for the contact classification (`None`: use the regions the solver
    /// reports, i.e. a smooth mesh with no clearance is always in contact).
    pub clearance: Option<f64>,
    /// Analysis settings and classifier thresholds.
    pub classify: ClassifyConfig,
    /// Keep the samples (probe, rate, acceleration) and the full spectrum in the response.
    pub keep_samples: bool,
}

impl Default for ResponseConfig {
    fn default() -> Self {
        Self {
            transient_periods: 1000,
            record_periods: 256,
            max_transient_periods: None,
            samples_per_period: 64,
            lyapunov: true,
            lyapunov_renorm: 1e3,
            lyapunov_warmup: 64,
            floquet_max_period: 8,
            probe: 5,
            probe_rate: 11,
            clearance: None,
            classify: ClassifyConfig::default(),
            keep_samples: false,
        }
    }
}

/// How the integration ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ResponseStatus {
    /// The whole window was recorded.
    Ok,
    /// The state left the model's domain (or became non-finite, or a step-size failure after
    /// the state grew large).
    Diverged,
    /// The solver failed (step budget, step-size failure on a bounded state, bad settings).
    Failed(String),
}

impl ResponseStatus {
    /// The dataset value: `ok`, `diverged` or `failed`.
    pub fn as_str(&self) -> &'static str {
        match self {
            ResponseStatus::Ok => "ok",
            ResponseStatus::Diverged => "diverged",
            ResponseStatus::Failed(_) => "failed",
        }
    }

    /// The dataset column `message`: the failure text, `None` otherwise.
    pub fn message(&self) -> Option<&str> {
        match self {
            ResponseStatus::Failed(m) => Some(m),
            _ => None,
        }
    }
}

/// How the largest Lyapunov exponent was measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LyapunovMethod {
    /// Benettin: one tangent vector integrated with the trajectory, renormalised at sections.
    Benettin,
    /// From the Floquet multipliers of the period-`n` orbit: `ln ρ(Φ) / (n T)`.
    Floquet {
        /// The orbit's period in forcing periods.
        period: u32,
    },
}

impl LyapunovMethod {
    /// `"benettin"` or `"floquet"`.
    pub fn as_str(&self) -> &'static str {
        match self {
            LyapunovMethod::Benettin => "benettin",
            LyapunovMethod::Floquet { .. } => "floquet",
        }
    }
}

/// Transient section points that must repeat (with a period up to
/// [`ResponseConfig::floquet_max_period`]) for the window to run without the tangent system.
pub const FLOQUET_TAIL: usize = 32;
/// Their tolerance, relative to the largest `|x|` seen: far below the classifier's 1e-3, so
/// only an orbit that has converged takes the Floquet route.
pub const FLOQUET_REL_TOL: f64 = 1e-6;

/// `ln ρ(A)`, the log of the spectral radius, by repeated squaring (Gelfand's formula
/// `ρ = lim ‖A^k‖^(1/k)` at `k = 2^40`) with the scale kept in logs, so neither overflow nor
/// underflow; a complex dominant pair is handled like a real one. `-∞` for a nilpotent `A`.
pub fn log_spectral_radius<const N: usize>(a: &Matrix<N>) -> f64 {
    let mut m = *a;
    let (mut log, mut weight) = (0.0, 1.0);
    for _ in 0..40 {
        let s = m.amax();
        if s == 0.0 {
            return f64::NEG_INFINITY;
        }
        if !s.is_finite() {
            return f64::NAN;
        }
        m /= s;
        log += weight * s.ln();
        m = m * m;
        weight *= 0.5;
    }
    let s = m.amax();
    if s > 0.0 {
        log + weight * s.ln()
    } else {
        f64::NEG_INFINITY
    }
}

/// The last section points of the transient, oldest first once full (a ring of
/// [`FLOQUET_TAIL`] points, empty when the Floquet route is off).
struct Tail<const N: usize> {
    points: Vec<Vector<N>>,
    next: usize,
}

impl<const N: usize> Tail<N> {
    fn new(on: bool) -> Self {
        Self { points: Vec::with_capacity(if on { FLOQUET_TAIL } else { 0 }), next: 0 }
    }

    fn push(&mut self, x: &Vector<N>) {
        if self.points.capacity() == 0 {
            return;
        }
        if self.points.len() < FLOQUET_TAIL {
            self.points.push(*x);
        } else {
            self.points[self.next] = *x;
            self.next = (self.next + 1) % FLOQUET_TAIL;
        }
    }

    /// The period of the kept points when they are a full ring that repeats to
    /// [`FLOQUET_REL_TOL`] of `scale` with a period up to `max_period`.
    fn period(&mut self, scale: f64, max_period: u32) -> Option<u32> {
        if self.points.len() < FLOQUET_TAIL {
            return None;
        }
        self.points.rotate_left(self.next);
        self.next = 0;
        detect_period(&self.points, scale, &PeriodConfig { rel_tol: FLOQUET_REL_TOL, max_period })
    }
}

/// Uniform samples of the recorded window.
#[derive(Debug, Clone, PartialEq)]
pub struct Samples {
    /// Time of the first sample (`k0 T`).
    pub t0: f64,
    /// Sample spacing (`T / samples_per_period`).
    pub dt: f64,
    /// The probe (λ).
    pub displacement: Vec<f64>,
    /// Its rate (λ').
    pub velocity: Vec<f64>,
    /// Its acceleration (λ'', from the right-hand side).
    pub acceleration: Vec<f64>,
}

/// The result of one operating point.
#[derive(Debug, Clone, PartialEq)]
pub struct Response<const N: usize> {
    /// Recorded section points; `poincare[i]` is at `τ = (first_section + i) T`.
    pub poincare: Vec<Vector<N>>,
    /// Index `k0` of the first recorded section (`transient_periods`, more when the transient
    /// was extended).
    pub first_section: u32,
    /// Samples, when `keep_samples`.
    pub samples: Option<Samples>,
    /// Response class (for `status = Failed` it is classified from whatever was recorded and
    /// means little).
    pub class: ResponseClass,
    /// `n` for `period-n`, 0 otherwise (dataset column `period`).
    pub period: u32,
    /// Largest Lyapunov exponent per unit τ (None when not computed or not completed).
    pub lle: Option<f64>,
    /// Standard error of `lle` from [`LYAPUNOV_BLOCKS`] block estimates over the window (None
    /// when not computed, or when `lle` comes from the Floquet multipliers).
    pub lle_err: Option<f64>,
    /// How `lle` was measured (None when it was not).
    pub lle_method: Option<LyapunovMethod>,
    /// The Floquet multipliers of the orbit, for a `period-n` class (None otherwise).
    pub floquet: Option<Floquet>,
    /// The window was on its attractor (docs/guide/settling.md); `false` only when the
    /// cap `max_transient_periods` was reached first; None when the run did not complete.
    pub settled: Option<bool>,
    /// Periods discarded before the window (`first_section`).
    pub transient_used: u32,
    /// The evidence the class was decided from.
    pub evidence: Evidence,
    /// The classifier's verdict (class, reason, disagreement flag).
    pub classification: Classification,
    /// Tooth-contact class.
    pub contact: Contact,
    /// Time fractions per dead-zone region over the recorded window.
    pub contact_fractions: ContactFractions,
    /// Minimum of the probe over the samples (None without samples).
    pub lam_min: Option<f64>,
    /// Maximum of the probe over the samples.
    pub lam_max: Option<f64>,
    /// Root mean square of the probe over the samples, `sqrt(mean λ²)`.
    pub lam_rms: Option<f64>,
    /// Mean, dynamic RMS and peak-to-peak of the probe and the dynamic load factor.
    pub load: crate::analysis::LoadStats,
    /// Strongest spectral lines of the probe.
    pub lines: Vec<Line>,
    /// The full spectrum, when `keep_samples`.
    pub spectrum: Option<Spectrum>,
    /// Solver work, summed over both solvers and all restarts.
    pub stats: SolverStats,
    /// How the integration ended.
    pub status: ResponseStatus,
    /// State at the end (the `x` part; for warm starts).
    pub final_state: Vector<N>,
    /// Time at the end (`(k0 + R) T` when completed).
    pub final_time: f64,
}

/// Reusable analysis workspace (the FFT planner and plan): one per worker thread.
#[derive(Debug, Default)]
pub struct ResponseWorkspace {
    /// FFT workspace of the spectrum.
    pub spectrum: SpectrumWorkspace,
}

impl ResponseWorkspace {
    /// A fresh workspace.
    pub fn new() -> Self {
        Self::default()
    }
}

impl std::ops::AddAssign for SolverStats {
    fn add_assign(&mut self, b: SolverStats) {
        self.steps += b.steps;
        self.rhs_evals += b.rhs_evals;
        self.jacobians += b.jacobians;
        self.lu_factorizations += b.lu_factorizations;
        self.rejected += b.rejected;
        self.crossings += b.crossings;
    }
}

/// [`run_response_with`] with a fresh workspace.
pub fn run_response<const N: usize, const M: usize, S, P, T>(
    sys: &S,
    plain: &mut P,
    tangent: &mut T,
    x0: &Vector<N>,
    cfg: &ResponseConfig,
) -> Response<N>
where
    S: ForcedSystem<N>,
    P: Solver<N>,
    T: Solver<M>,
    for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
{
    run_response_with(sys, plain, tangent, x0, cfg, &mut ResponseWorkspace::new())
}

/// Why the recorded window stopped early.
enum Stop {
    Diverged,
    Failed(String),
}

/// Maps a solver error: non-finite, or a step-size failure once the state is far beyond the
/// size it had (100 × max(1, largest |x| seen)), is divergence; anything else a failure.
fn stop_of(err: SolveError, size_now: f64, size_seen: f64) -> Stop {
    let grown = !size_now.is_finite() || size_now > 100.0 * size_seen.max(1.0);
    match err {
        SolveError::NonFinite { .. } => Stop::Diverged,
        SolveError::StepSizeTooSmall { .. } | SolveError::TooManyFailures { .. } if grown => {
            Stop::Diverged
        }
        e => Stop::Failed(e.to_string()),
    }
}

/// Accumulators of the recorded window.
struct Recording<const N: usize> {
    points: Vec<Vector<N>>,
    displacement: Vec<f64>,
    velocity: Vec<f64>,
    acceleration: Vec<f64>,
    lo: Vector<N>,
    hi: Vector<N>,
    lam_min: f64,
    lam_max: f64,
    lam_sq: f64,
    size_seen: f64,
    /// λ statistics and the peak mesh force (docs/reference/datasets.md "Summary").
    load: crate::analysis::LoadAccumulator,
}

impl<const N: usize> Recording<N> {
    fn new(cfg: &ResponseConfig, x0: &Vector<N>, static_force: Option<f64>) -> Self {
        let n = cfg.record_periods as usize * cfg.samples_per_period as usize;
        let keep = if cfg.keep_samples { n } else { 0 };
        Self {
            points: Vec::with_capacity(cfg.record_periods as usize),
            displacement: Vec::with_capacity(n),
            velocity: Vec::with_capacity(keep),
            acceleration: Vec::with_capacity(keep),
            lo: *x0,
            hi: *x0,
            lam_min: f64::INFINITY,
            lam_max: f64::NEG_INFINITY,
            lam_sq: 0.0,
            size_seen: x0.amax(),
            load: crate::analysis::LoadAccumulator::new(static_force),
        }
    }

    /// Largest `|x|` seen so far: the transient's, and the window's from its extremes (the
    /// per-sample `amax` is left out of the sample loop).
    fn size(&self) -> f64 {
        self.size_seen.max(self.lo.amax()).max(self.hi.amax())
    }

    /// Minimum, maximum and RMS of the probe over the samples (None without samples).
    fn probe_extremes(&self) -> (Option<f64>, Option<f64>, Option<f64>) {
        let n_samples = self.displacement.len();
        if n_samples > 0 {
            (Some(self.lam_min), Some(self.lam_max), Some((self.lam_sq / n_samples as f64).sqrt()))
        } else {
            (None, None, None)
        }
    }

    /// The kept samples, the first at `t0`.
    fn take_samples(&mut self, t0: f64, period: f64, cfg: &ResponseConfig) -> Samples {
        Samples {
            t0,
            dt: period / cfg.samples_per_period.max(1) as f64,
            displacement: std::mem::take(&mut self.displacement),
            velocity: std::mem::take(&mut self.velocity),
            acceleration: std::mem::take(&mut self.acceleration),
        }
    }

    fn sample<S: ForcedSystem<N>>(&mut self, sys: &S, t: f64, x: &Vector<N>, cfg: &ResponseConfig) {
        let lam = x[cfg.probe];
        self.displacement.push(lam);
        self.lam_min = self.lam_min.min(lam);
        self.lam_max = self.lam_max.max(lam);
        self.lam_sq += lam * lam;
        // A sample that cannot raise the window's largest mesh force is not evaluated for it.
        let force = match (self.load.force_max(), sys.mesh_force_bound(x)) {
            (Some(max), Some(bound)) if bound < max => None,
            _ => sys.mesh_force(t, x),
        };
        self.load.push(lam, force);
        self.lo = self.lo.inf(x);
        self.hi = self.hi.sup(x);
        if cfg.keep_samples {
            let mut dx = Vector::<N>::zeros();
            sys.rhs(t, x, sys.region(x), &mut dx);
            self.velocity.push(x[cfg.probe_rate]);
            self.acceleration.push(dx[cfg.probe_rate]);
        }
    }
}

/// The Benettin renormalisation rule, the one place it is written: renormalise the tangent
/// vector at a section when `|v|` has left `[1/w, w]` (at every section when `w == 1`).
fn renormalisation_due(norm: f64, w: f64) -> bool {
    norm > w || norm < 1.0 / w || w == 1.0
}

/// Number of blocks the Benettin window is cut into for the exponent's standard error.
pub const LYAPUNOV_BLOCKS: u32 = 8;

/// Block estimates of the exponent: the cumulative log growth at every block boundary.
#[derive(Debug, Clone, Default)]
struct Blocks {
    /// Periods per block (0: no blocks).
    len: u32,
    /// Cumulative log growth (accumulated + ln |v| now) at the boundaries, the first at 0.
    marks: Vec<f64>,
}

impl Blocks {
    fn new(record_periods: u32) -> Self {
        let len = if record_periods >= 2 * LYAPUNOV_BLOCKS {
            record_periods / LYAPUNOV_BLOCKS
        } else {
            0
        };
        Self { len, marks: Vec::with_capacity(LYAPUNOV_BLOCKS as usize + 1) }
    }

    /// After period `j` (1-based) of the window, with the accumulator and the current `|v|`.
    fn mark(&mut self, j: u32, lyap: &LyapunovAccumulator, norm: f64) {
        if self.len > 0
            && j.is_multiple_of(self.len)
            && self.marks.len() <= LYAPUNOV_BLOCKS as usize
        {
            self.marks.push(lyap.log_growth() + norm.ln());
        }
    }

    /// The block exponents (per unit time; empty without blocks).
    fn exponents(&self, period: f64) -> Vec<f64> {
        if self.len == 0 {
            return Vec::new();
        }
        let t = f64::from(self.len) * period;
        self.marks.windows(2).map(|w| (w[1] - w[0]) / t).collect()
    }
}

/// Standard error of the mean of equal-length block exponents (None for fewer than 2).
fn block_error(blocks: &[f64]) -> Option<f64> {
    let n = blocks.len();
    if n < 2 {
        return None;
    }
    let mean = blocks.iter().sum::<f64>() / n as f64;
    let var = blocks.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let se = (var / n as f64).sqrt();
    se.is_finite().then_some(se)
}

/// A Benettin exponent over a window and its block exponents.
type Exponent = (f64, Vec<f64>);

/// Most windows pooled for an undecided class (docs/guide/settling.md): four windows halve
/// one window's error; a class still undecided then stands, flagged `disagreement`.
pub const POOL_WINDOWS: usize = 4;

/// The Benettin estimates of consecutive non-periodic windows on one stationary set
/// (docs/guide/settling.md): where one window leaves the exponent within its error of zero, the
/// windows after it are pooled with it — the mean of the window exponents, the standard error
/// of all their blocks — until the pooled exponent decides or the cap is reached.
#[derive(Debug, Default)]
struct Pool {
    /// The pooled windows' exponents.
    values: Vec<f64>,
    /// Their block exponents.
    blocks: Vec<f64>,
    /// The probe's section values of the last pooled window.
    series: Vec<f64>,
}

impl Pool {
    /// Adds a window with Benettin exponent `(value, blocks)` and probe section values
    /// `series`: pooled when the last pooled window and this one are stationary together,
    /// else the pool restarts with it. The pooled exponent and its error.
    fn add(&mut self, value: f64, blocks: &[f64], series: Vec<f64>) -> (f64, Option<f64>) {
        let joined: Vec<f64> = self.series.iter().chain(&series).copied().collect();
        if self.values.is_empty() || !stationary(&joined) {
            self.values.clear();
            self.blocks.clear();
        }
        self.values.push(value);
        self.blocks.extend_from_slice(blocks);
        self.series = series;
        let mean = self.values.iter().sum::<f64>() / self.values.len() as f64;
        (mean, block_error(&self.blocks))
    }

    /// A window that is not pooled (periodic, or no Benettin exponent) ends the pool.
    fn clear(&mut self) {
        self.values.clear();
        self.blocks.clear();
        self.series.clear();
    }
}

/// An exponent measurement: value, standard error (block estimates; `None` from Floquet) and
/// method.
type Measured = (f64, Option<f64>, LyapunovMethod);

/// Records the window with solver `q` on system `y` (the plain system or its tangent) from
/// section `k0`: `x_of` gives the `x` part of a state, `at_section` runs after every period's
/// final stop with the window-relative period count.
// Both systems, the solver, the accumulators and two closures: a struct would only rename them.
#[allow(clippy::too_many_arguments)]
fn record_window<const N: usize, const K: usize, S, Y, Q, X, F>(
    sys: &S,
    y: &Y,
    q: &mut Q,
    cfg: &ResponseConfig,
    k0: u64,
    rec: &mut Recording<N>,
    clock: &mut RegionClock,
    x_of: X,
    mut at_section: F,
) -> Result<(), Stop>
where
    S: ForcedSystem<N>,
    Y: ForcedSystem<K>,
    Q: Solver<K>,
    X: Fn(&Vector<K>) -> Vector<N>,
    F: FnMut(&mut Q, f64, u32) -> Result<(), Stop>,
{
    let period = sys.period();
    let spp = cfg.samples_per_period;
    for k in k0..k0 + cfg.record_periods as u64 {
        let t_sec = k as f64 * period;
        let x = x_of(q.state());
        rec.points.push(x);
        rec.sample(sys, t_sec, &x, cfg);
        for i in 1..=spp {
            let t = if i == spp {
                (k + 1) as f64 * period
            } else {
                t_sec + i as f64 * period / spp as f64
            };
            if let Err(e) = q.advance(y, t, clock) {
                return Err(stop_of(e, x_of(q.state()).amax(), rec.size()));
            }
            let x = x_of(q.state());
            if i < spp {
                rec.sample(sys, t, &x, cfg);
            } else if sys.diverged(&x) || y.diverged(q.state()) {
                // Once a period: a solver step that overflows is already an error
                // (non-finite), and the bound only has to catch a blow-up in time.
                return Err(Stop::Diverged);
            }
        }
        at_section(q, (k + 1) as f64 * period, (k + 1 - k0) as u32)?;
    }
    Ok(())
}

/// The Floquet multipliers of a periodic orbit: the eigenvalues of its monodromy matrix
/// (nalgebra's real Schur form), sorted by decreasing modulus, and `ln ρ(Φ) / (n T)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Floquet {
    /// The orbit's period `n` in forcing periods (the multipliers are those of the `n`-period
    /// map).
    pub period: u32,
    /// All `N` multipliers as `(re, im)`, largest modulus first.
    pub multipliers: Vec<(f64, f64)>,
    /// `ln ρ(Φ) / (n T)`, the exponent of the orbit (None when not finite).
    pub exponent: Option<f64>,
}

impl Floquet {
    /// The multipliers of `phi`, the monodromy matrix of the `n`-period map of a system with
    /// forcing period `period`.
    pub fn of<const N: usize>(phi: &Matrix<N>, n: u32, period: f64) -> Self {
        let d = nalgebra::DMatrix::from_column_slice(N, N, phi.as_slice());
        let mut multipliers: Vec<(f64, f64)> = if phi.iter().all(|v| v.is_finite()) {
            d.complex_eigenvalues().iter().map(|c| (c.re, c.im)).collect()
        } else {
            Vec::new()
        };
        multipliers.sort_by(|a, b| b.0.hypot(b.1).total_cmp(&a.0.hypot(a.1)));
        let l = log_spectral_radius(phi);
        Self {
            period: n,
            multipliers,
            exponent: l.is_finite().then(|| l / (f64::from(n) * period)),
        }
    }

    /// The critical multiplier (largest modulus).
    pub fn critical(&self) -> Option<(f64, f64)> {
        self.multipliers.first().copied()
    }
}

/// The Benettin exponent over `periods` periods after `warm` aligning ones, from `x` at
/// `τ = k0 T` (the window's end, when the window did not repeat after a settled transient).
/// `None` when the tangent run fails.
// The tangent run's own settings (start, warm-up, length, window): no struct outlives the call.
#[allow(clippy::too_many_arguments)]
fn benettin_exponent<const N: usize, const M: usize, S, T>(
    sys: &S,
    tangent: &mut T,
    k0: u64,
    x: &Vector<N>,
    warm: u32,
    periods: u32,
    w: f64,
    stats: &mut SolverStats,
) -> Option<Exponent>
where
    S: ForcedSystem<N>,
    T: Solver<M>,
    for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
{
    let tsys = Tangent::new(sys);
    let pack = <Tangent<'_, S> as TangentState<N, M>>::pack;
    let split = <Tangent<'_, S> as TangentState<N, M>>::split;
    let period = sys.period();
    let warm = u64::from(warm);
    tangent.reset(k0 as f64 * period, &pack(x, &initial_tangent::<N>(0x5eed)));
    let mut lyap = LyapunovAccumulator::new();
    let mut blocks = Blocks::new(periods);
    let mut result = None;
    for j in 1..=warm + u64::from(periods) {
        let t = (k0 + j) as f64 * period;
        if tangent.advance(&tsys, t, &mut NoObserver).is_err() {
            break;
        }
        let (x, v) = split(tangent.state());
        if j > warm {
            lyap.add_time(period);
        }
        if j == warm {
            blocks.marks.push(0.0);
        }
        if j == warm + u64::from(periods) {
            blocks.mark((j - warm) as u32, &lyap, v.norm());
            result = lyap.renormalise(&v).and_then(|_| lyap.exponent());
            break;
        }
        let n = v.norm();
        if j > warm {
            blocks.mark((j - warm) as u32, &lyap, n);
        }
        if renormalisation_due(n, w) || j == warm {
            // At the end of the warm-up the growth so far is discarded (a fresh accumulator).
            let counted = if j > warm {
                lyap.renormalise(&v)
            } else {
                LyapunovAccumulator::new().renormalise(&v)
            };
            let Some(u) = counted else { break };
            *stats += tangent.stats();
            tangent.reset(t, &pack(&x, &u));
        }
    }
    *stats += tangent.stats();
    result.map(|l| (l, blocks.exponents(period)))
}

/// The state of one operating point's integration, shared by its phases.
struct Run<'s, const N: usize, S> {
    sys: &'s S,
    cfg: &'s ResponseConfig,
    period: f64,
    rec: Recording<N>,
    clock: RegionClock,
    stats: SolverStats,
    final_state: Vector<N>,
    final_time: f64,
    /// Index of the current window's first section.
    k0: u64,
    /// The tangent solver has taken over from the plain one (during the transient).
    tangent_started: bool,
    /// The Benettin estimates of the windows so far on one non-periodic set.
    pool: Pool,
}

/// How the window is integrated.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Route {
    /// The plain system (no exponent, or a transient that settled on a short periodic orbit:
    /// the exponent is measured after the window).
    Plain,
    /// The tangent system (Benettin during the window).
    Tangent,
}

impl<'s, const N: usize, S: ForcedSystem<N>> Run<'s, N, S> {
    /// Transient phase: the plain solver from section `from` to `to`, the last sections kept
    /// in `tail`.
    fn transient<P: Solver<N>>(
        &mut self,
        plain: &mut P,
        from: u64,
        to: u64,
        tail: &mut Tail<N>,
    ) -> Result<(), Stop> {
        let r = (|| {
            for k in from + 1..=to {
                let t = k as f64 * self.period;
                if let Err(e) = plain.advance(self.sys, t, &mut NoObserver) {
                    return Err(stop_of(e, plain.state().amax(), self.rec.size_seen));
                }
                let x = plain.state();
                if self.sys.diverged(x) {
                    return Err(Stop::Diverged);
                }
                self.rec.size_seen = self.rec.size_seen.max(x.amax());
                tail.push(x);
            }
            Ok(())
        })();
        self.stats = plain.stats();
        r
    }

    /// Tangent warm-up phase: the last transient periods `from .. to` with the tangent system
    /// from a generic direction, growth discarded. `base` collects the tangent solver's work
    /// over its restarts.
    fn tangent_warmup<const M: usize, T>(
        &mut self,
        tangent: &mut T,
        x: &Vector<N>,
        from: u64,
        to: u64,
        base: &mut SolverStats,
    ) -> Result<(), Stop>
    where
        T: Solver<M>,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        let tsys = Tangent::new(self.sys);
        let pack = <Tangent<'_, S> as TangentState<N, M>>::pack;
        let split = <Tangent<'_, S> as TangentState<N, M>>::split;
        let w = self.cfg.lyapunov_renorm.max(1.0);
        tangent.reset(from as f64 * self.period, &pack(x, &initial_tangent::<N>(0x5eed)));
        for k in from + 1..=to {
            let t = k as f64 * self.period;
            let res = tangent.advance(&tsys, t, &mut NoObserver);
            let (x, v) = split(tangent.state());
            if let Err(e) = res {
                return Err(stop_of(e, x.amax(), self.rec.size_seen));
            }
            if self.sys.diverged(&x) || tsys.diverged(tangent.state()) {
                return Err(Stop::Diverged);
            }
            self.rec.size_seen = self.rec.size_seen.max(x.amax());
            let n = v.norm();
            if renormalisation_due(n, w) {
                let Some(u) = LyapunovAccumulator::new().renormalise(&v) else {
                    return Err(Stop::Diverged);
                };
                *base += tangent.stats();
                tangent.reset(t, &pack(&x, &u));
            }
        }
        Ok(())
    }

    /// Starts a fresh window at state `x`: accumulators and the contact clock.
    fn open_window(&mut self, x: &Vector<N>) {
        let size_seen = self.rec.size();
        self.rec = Recording::new(self.cfg, x, self.sys.static_mesh_force());
        self.rec.size_seen = size_seen;
        self.clock = RegionClock::new(self.cfg.probe, self.cfg.clearance, x[self.cfg.probe]);
    }

    /// Window phase with the plain solver, from section `k0`.
    fn plain_window<P: Solver<N>>(&mut self, plain: &mut P, k0: u64) -> Result<(), Stop> {
        let x = *plain.state();
        self.open_window(&x);
        let (sys, cfg) = (self.sys, self.cfg);
        let r = record_window(
            sys,
            sys,
            plain,
            cfg,
            k0,
            &mut self.rec,
            &mut self.clock,
            |z: &Vector<N>| *z,
            |_, _, _| Ok(()),
        );
        self.stats = plain.stats();
        self.final_state = *plain.state();
        self.final_time = plain.time();
        r
    }

    /// Window phase with the tangent solver (Benettin), from section `k0`; `base` holds the
    /// work of the tangent solver's earlier restarts. The exponent and its block error.
    fn tangent_window<const M: usize, T>(
        &mut self,
        tangent: &mut T,
        k0: u64,
        base: &mut SolverStats,
    ) -> (Result<(), Stop>, Option<Exponent>)
    where
        T: Solver<M>,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        let (sys, cfg, period) = (self.sys, self.cfg, self.period);
        let tsys = Tangent::new(sys);
        let pack = <Tangent<'_, S> as TangentState<N, M>>::pack;
        let split = <Tangent<'_, S> as TangentState<N, M>>::split;
        let w = cfg.lyapunov_renorm.max(1.0);
        let (x_start, v_start) = split(tangent.state());
        self.open_window(&x_start);
        let mut lyap = LyapunovAccumulator::from_norm(v_start.norm());
        let mut blocks = Blocks::new(cfg.record_periods);
        blocks.mark(0, &lyap, v_start.norm());
        let r = record_window(
            sys,
            &tsys,
            tangent,
            cfg,
            k0,
            &mut self.rec,
            &mut self.clock,
            |z: &Vector<M>| split(z).0,
            |q: &mut T, t: f64, j: u32| {
                lyap.add_time(period);
                let (x, v) = split(q.state());
                let n = v.norm();
                blocks.mark(j, &lyap, n);
                if renormalisation_due(n, w) {
                    let u = lyap.renormalise(&v).ok_or(Stop::Diverged)?;
                    *base += q.stats();
                    q.reset(t, &pack(&x, &u));
                }
                Ok(())
            },
        );
        let (x_end, v_end) = split(tangent.state());
        let exponent = if r.is_ok() && lyap.renormalise(&v_end).is_some() {
            lyap.exponent().map(|l| (l, blocks.exponents(period)))
        } else {
            None
        };
        self.stats += *base;
        self.stats += tangent.stats();
        *base = SolverStats::default();
        self.final_state = x_end;
        self.final_time = tangent.time();
        (r, exponent)
    }
}

/// What the settle test concluded about one window (docs/guide/settling.md).
#[derive(Debug, Clone, PartialEq)]
struct Assessment {
    /// The section's period after the remaining-drift check (None: not periodic).
    period: Option<u32>,
    /// The window is on its attractor.
    settled: bool,
}

/// Significance (in standard errors) for a negative exponent to count as contracting.
pub const CONTRACTING_Z: f64 = 3.0;

/// What the latest window concluded: its exponent, its Floquet multipliers and the settle
/// test's verdict (a window that stops early leaves the first two `None` and the verdict of
/// the window before it).
struct Findings {
    measured: Option<Measured>,
    /// The window's own Benettin exponent and block exponents.
    benettin: Option<Exponent>,
    floquet: Option<Floquet>,
    /// The window repeats only at the loose tolerance, and that orbit's critical multiplier is
    /// on or outside the unit circle: no periodic orbit is attracting it.
    loose_repelling: bool,
    assessment: Assessment,
}

/// The section's period in one window: strict, and loose when strict finds none, both judged
/// against `scale` (the window's extent).
struct SectionPeriods {
    strict: Option<u32>,
    loose: Option<u32>,
    scale: f64,
}

/// The loose period test: the strict one's tolerance times `loose_period_factor`.
fn loose_period_config(ccfg: &ClassifyConfig) -> PeriodConfig {
    PeriodConfig { rel_tol: ccfg.period.rel_tol * ccfg.loose_period_factor, ..ccfg.period }
}

/// Why the settings cannot run (`None`: they can).
fn bad_settings<const N: usize, const M: usize>(
    cfg: &ResponseConfig,
    period: f64,
) -> Option<String> {
    if cfg.probe >= N || cfg.probe_rate >= N {
        Some(format!("probe index {} / {} out of range for {N} states", cfg.probe, cfg.probe_rate))
    } else if cfg.lyapunov && M != 2 * N {
        Some(format!("tangent system has {M} states, expected {}", 2 * N))
    } else if cfg.record_periods == 0 || cfg.samples_per_period == 0 {
        Some("record_periods and samples_per_period must be at least 1".to_string())
    } else if !(period.is_finite() && period > 0.0) {
        Some(format!("forcing period {period} is not positive"))
    } else {
        None
    }
}

impl<'s, const N: usize, S: ForcedSystem<N>> Run<'s, N, S> {
    fn new(sys: &'s S, cfg: &'s ResponseConfig, x0: &Vector<N>) -> Self {
        Self {
            sys,
            cfg,
            period: sys.period(),
            rec: Recording::new(cfg, x0, sys.static_mesh_force()),
            clock: RegionClock::new(cfg.probe.min(N - 1), cfg.clearance, 0.0),
            stats: SolverStats::default(),
            final_state: *x0,
            final_time: 0.0,
            k0: u64::from(cfg.transient_periods),
            tangent_started: false,
            pool: Pool::default(),
        }
    }

    /// All phases from `x0` (module documentation): the transient, then windows until one is
    /// settled or the cap is reached (each unsettled window becomes transient). The latest
    /// window's conclusions go to `found`.
    fn integrate<const M: usize, P, T>(
        &mut self,
        plain: &mut P,
        tangent: &mut T,
        x0: &Vector<N>,
        found: &mut Findings,
        ws: &mut ResponseWorkspace,
    ) -> Result<(), Stop>
    where
        P: Solver<N>,
        T: Solver<M>,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        let cfg = self.cfg;
        plain.reset(0.0, x0);
        if self.sys.diverged(x0) {
            return Err(Stop::Diverged);
        }
        let warm = if cfg.lyapunov { cfg.lyapunov_warmup.min(cfg.transient_periods) } else { 0 };
        let mut base = SolverStats::default();
        let route = self.transient_phases(plain, tangent, warm, &mut base)?;
        let cap =
            cfg.max_transient_periods.unwrap_or(cfg.transient_periods).max(cfg.transient_periods);
        loop {
            found.measured = None;
            found.benettin = None;
            found.floquet = None;
            found.loose_repelling = false;
            self.window(route, plain, tangent, &mut base, found)?;
            let k_end = self.k0 + u64::from(cfg.record_periods);
            let periods = self.section_periods();
            self.exponent_after_window(route, tangent, k_end, warm, &periods, found);
            found.assessment = self.assess(&periods, found, ws);
            if found.assessment.settled || k_end > u64::from(cap) {
                // Only the last window's multipliers reach the response.
                self.collapse_floquet(route, tangent, k_end, found);
                break;
            }
            self.k0 = k_end;
        }
        Ok(())
    }

    /// Phases 1 and 2, the transient: the plain solver, and the last `warm` periods with the
    /// tangent system (growth discarded) so that `v` is aligned with the most expanding
    /// direction when the window starts; unless the transient has already settled on a short
    /// periodic orbit, whose exponent is measured after the window. The route of the windows.
    fn transient_phases<const M: usize, P, T>(
        &mut self,
        plain: &mut P,
        tangent: &mut T,
        warm: u32,
        base: &mut SolverStats,
    ) -> Result<Route, Stop>
    where
        P: Solver<N>,
        T: Solver<M>,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        let cfg = self.cfg;
        let plain_periods = (cfg.transient_periods - warm) as u64;
        let floquet_on = cfg.lyapunov && cfg.floquet_max_period > 0;
        let mut tail = Tail::new(floquet_on);
        self.transient(plain, 0, plain_periods, &mut tail)?;
        let tail_period =
            if floquet_on { tail.period(self.rec.size_seen, cfg.floquet_max_period) } else { None };
        let route =
            if !cfg.lyapunov || tail_period.is_some() { Route::Plain } else { Route::Tangent };
        match route {
            Route::Plain => self.transient(plain, plain_periods, self.k0, &mut tail)?,
            Route::Tangent => {
                self.tangent_started = true;
                let x = *plain.state();
                let r = self.tangent_warmup(tangent, &x, plain_periods, self.k0, base);
                if r.is_err() {
                    self.stats += *base;
                    self.stats += tangent.stats();
                }
                r?;
            }
        }
        Ok(route)
    }

    /// Phase 3, one window from section `k0` on the route's solver; the Benettin exponent of
    /// a tangent window goes to `found`.
    fn window<const M: usize, P, T>(
        &mut self,
        route: Route,
        plain: &mut P,
        tangent: &mut T,
        base: &mut SolverStats,
        found: &mut Findings,
    ) -> Result<(), Stop>
    where
        P: Solver<N>,
        T: Solver<M>,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        match route {
            Route::Plain => self.plain_window(plain, self.k0),
            Route::Tangent => {
                if self.k0 > u64::from(self.cfg.transient_periods) {
                    // A later window: restart the counters (the state is kept).
                    let (t, z) = (tangent.time(), *tangent.state());
                    tangent.reset(t, &z);
                }
                let (r, e) = self.tangent_window(tangent, self.k0, base);
                r?;
                found.benettin = e;
                Ok(())
            }
        }
    }

    /// The period of the window just recorded.
    fn section_periods(&self) -> SectionPeriods {
        let ccfg = &self.cfg.classify;
        let scale = (self.rec.hi - self.rec.lo).amax();
        let strict = detect_period(&self.rec.points, scale, &ccfg.period);
        let loose = if strict.is_none() {
            detect_period(&self.rec.points, scale, &loose_period_config(ccfg))
        } else {
            None
        };
        SectionPeriods { strict, loose, scale }
    }

    /// Phase 4, after the window ending at section `k_end`: the Floquet multipliers of every
    /// periodic window (strict or loose) from the monodromy matrix at the window's end (the
    /// tangent solver's state is kept for the next window) — those of a loose period only when
    /// the orbit attracts (`|μ| < 1`: a periodic orbit still settling; otherwise the section
    /// merely comes close to repeating, as on a torus near a resonance); a Benettin run after
    /// the window when the transient repeated but the window does not; a Floquet exponent, when
    /// there is one, is the exponent, else the Benettin one, pooled over the consecutive
    /// non-periodic windows on one stationary set ([`Pool`]).
    fn exponent_after_window<const M: usize, T>(
        &mut self,
        route: Route,
        tangent: &mut T,
        k_end: u64,
        warm: u32,
        periods: &SectionPeriods,
        found: &mut Findings,
    ) where
        T: Solver<M>,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        let (sys, cfg) = (self.sys, self.cfg);
        if let Some(n) = periods.strict.or(periods.loose).filter(|_| M == 2 * N) {
            found.floquet = self.floquet_at(route, tangent, k_end, n);
            let repels = |f: &Floquet| f.critical().is_some_and(|(re, im)| re.hypot(im) >= 1.0);
            if periods.strict.is_none() && found.floquet.as_ref().is_some_and(repels) {
                found.floquet = None;
                found.loose_repelling = true;
            }
        }
        if cfg.lyapunov && route == Route::Plain && found.floquet.is_none() {
            let mut extra = SolverStats::default();
            let w = cfg.lyapunov_renorm.max(1.0);
            found.benettin = benettin_exponent(
                sys,
                tangent,
                k_end,
                &self.final_state,
                warm,
                cfg.record_periods,
                w,
                &mut extra,
            );
            self.stats += extra;
        }
        if !cfg.lyapunov {
            return;
        }
        let floquet = found.floquet.as_ref().and_then(|f| f.exponent.map(|l| (l, f.period)));
        let non_periodic =
            periods.strict.is_none() && (periods.loose.is_none() || found.loose_repelling);
        found.measured = match (floquet, &found.benettin) {
            (Some((f, n)), _) => {
                self.pool.clear();
                Some((f, None, LyapunovMethod::Floquet { period: n }))
            }
            (None, Some((l, blocks))) if non_periodic => {
                let probe = cfg.probe.min(N - 1);
                let series = self.rec.points.iter().map(|p| p[probe]).collect();
                let (l, err) = self.pool.add(*l, blocks, series);
                Some((l, err, LyapunovMethod::Benettin))
            }
            (None, Some((l, blocks))) => {
                self.pool.clear();
                Some((*l, block_error(blocks), LyapunovMethod::Benettin))
            }
            (None, None) => {
                self.pool.clear();
                None
            }
        };
    }

    /// The Floquet multipliers of the `n`-period map at the window's end (section `k_end`),
    /// from the window's final state; the tangent solver's state is kept for the next window.
    fn floquet_at<const M: usize, T>(
        &mut self,
        route: Route,
        tangent: &mut T,
        k_end: u64,
        n: u32,
    ) -> Option<Floquet>
    where
        T: Solver<M>,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        let saved = (tangent.time(), *tangent.state());
        let mut extra = SolverStats::default();
        let sys = self.sys;
        let f = monodromy(sys, tangent, k_end, &self.final_state, n, &mut NoObserver, &mut extra)
            .ok()
            .map(|m| Floquet::of(&m.phi, n, self.period));
        self.stats += extra;
        if route == Route::Tangent {
            tangent.reset(saved.0, &saved.1);
        }
        f
    }

    /// A section the settle test collapsed from period n to a divisor d gets the multipliers
    /// of the d-period map (the n-period map's are their (n/d)-th powers, and their signs are
    /// lost), and its exponent from them.
    fn collapse_floquet<const M: usize, T>(
        &mut self,
        route: Route,
        tangent: &mut T,
        k_end: u64,
        found: &mut Findings,
    ) where
        T: Solver<M>,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        let Some(d) = found.assessment.period else { return };
        if found.floquet.as_ref().is_none_or(|f| d >= f.period) {
            return;
        }
        found.floquet = self.floquet_at(route, tangent, k_end, d);
        if let Some(l) =
            found.floquet.as_ref().and_then(|f| f.exponent).filter(|_| self.cfg.lyapunov)
        {
            found.measured = Some((l, None, LyapunovMethod::Floquet { period: d }));
        }
    }

    /// The settle test of the window just recorded (docs/guide/settling.md): a strict
    /// period whose remaining drift is within the section tolerance, or a non-periodic section
    /// that is neither loosely periodic, nor contracting, nor drifting.
    fn assess(
        &self,
        periods: &SectionPeriods,
        found: &Findings,
        ws: &mut ResponseWorkspace,
    ) -> Assessment {
        let (cfg, points) = (self.cfg, &self.rec.points);
        let ccfg = &cfg.classify;
        let tol = section_tolerance(points, periods.scale, ccfg.period.rel_tol);
        match (periods.strict, &found.floquet) {
            (Some(n), Some(f)) => {
                let mu = f.critical().map_or(0.0, |(re, im)| re.hypot(im));
                let drift = remaining_drift(points, n as usize, mu);
                // The section collapses to a divisor d of n when the limits its last cycle
                // converges to (along the critical multiplier) repeat with period d: a slow
                // spiral onto a fixed point, or an alternation about a period-1 orbit whose
                // multiplier is near −1, repeats with period n over a window, and is period-d,
                // settled or not.
                let d = collapsed_period(&cycle_limits(points, n as usize, f.critical()), tol);
                Assessment { period: Some(d), settled: drift < tol }
            }
            (Some(n), None) => Assessment { period: Some(n), settled: true },
            (None, _) => {
                let contracting = found.measured.is_some_and(|(l, err, _)| {
                    l < ccfg.converging_lle
                        || (l < 0.0 && l + CONTRACTING_Z * err.unwrap_or(0.0) < 0.0)
                });
                let probe = cfg.probe.min(N - 1);
                let series: Vec<f64> = points.iter().map(|p| p[probe]).collect();
                let converging = periods.loose.is_some() && !found.loose_repelling;
                // Near-repeating on a repelling orbit and expanding steadily (positive beyond
                // its error): most often a saddle cycle being left slowly.
                let departing = found.loose_repelling
                    && found.measured.is_some_and(|(l, err, _)| {
                        err.is_some_and(|e| l > 0.0 && l > CONTRACTING_Z * e)
                    });
                // A window the classifier leaves undecided is not settled while fewer than
                // POOL_WINDOWS windows are pooled: the next windows pool their exponent with
                // it, and after that the class stands (flagged `disagreement`). A departing
                // window likewise. A regular-looking set that expands steadily
                // (`Undecided::Expanding`) is never settled: it is being left.
                // Near-repeating about a repelling orbit and drifting away from it steadily:
                // the chain is leaving the orbit it came from, whatever the exponent says.
                let leaving = found.loose_repelling
                    && periods.loose.is_some_and(|n| drifting_away(points, n as usize));
                let settled = !converging && !contracting && !leaving && stationary(&series) && {
                    let pooled = self.pool.values.len() >= POOL_WINDOWS;
                    let (ev, _) = self.evidence(Some(None), found, false, ws);
                    match classify(&ev, ccfg).undecided {
                        Some(Undecided::Expanding) => false,
                        Some(_) => pooled,
                        None => pooled || !departing,
                    }
                };
                Assessment { period: None, settled }
            }
        }
    }

    /// A run that stopped during the transient ends where the solver then in use stands.
    fn stopped_in_transient<const M: usize, P, T>(&mut self, plain: &P, tangent: &T)
    where
        P: Solver<N>,
        T: Solver<M>,
        for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
    {
        if self.tangent_started && M == 2 * N {
            self.final_state = <Tangent<'_, S> as TangentState<N, M>>::split(tangent.state()).0;
            self.final_time = tangent.time();
        } else {
            self.final_state = *plain.state();
            self.final_time = plain.time();
        }
    }

    /// The evidence of the window just recorded (section, 0-1 test, spectrum, exponent), and
    /// its spectrum. `period`: the settle test's period of a completed run (`None`: the run did
    /// not complete; the section's own period and no exponent).
    fn evidence(
        &self,
        period: Option<Option<u32>>,
        found: &Findings,
        diverged: bool,
        ws: &mut ResponseWorkspace,
    ) -> (Evidence, Option<Spectrum>) {
        let (cfg, rec) = (self.cfg, &self.rec);
        let ccfg = &cfg.classify;
        let scale = (rec.hi - rec.lo).amax();
        let section = analyse_section(&rec.points, scale, &ccfg.period);
        let loose_period = detect_period(&rec.points, scale, &loose_period_config(ccfg));
        let probe = cfg.probe.min(N - 1);
        let series: Vec<f64> = rec.points.iter().map(|p| p[probe]).collect();
        let zero_one_k = zero_one_test(&series, &ccfg.zero_one);
        let spectrum =
            ws.spectrum.analyse(&rec.displacement, cfg.samples_per_period, &ccfg.spectrum).ok();
        let (lle, lle_err) = match found.measured {
            Some((l, e, _)) if cfg.lyapunov && period.is_some() => (Some(l), e),
            _ => (None, None),
        };
        let evidence = Evidence {
            diverged,
            period: period.unwrap_or(section.period).filter(|_| !rec.points.is_empty()),
            loose_period,
            points: rec.points.len(),
            distinct_points: section.distinct,
            section_scale: scale,
            section_tolerance: section.tolerance,
            lle,
            lle_err,
            zero_one_k,
            line_count: spectrum.as_ref().map_or(0, |s| s.line_count),
            broadband_fraction: spectrum.as_ref().map(|s| s.broadband_fraction),
        };
        (evidence, spectrum)
    }

    /// The analysis of what was recorded (section, 0-1 test, spectrum, class, contact, load)
    /// and the response.
    fn respond(
        self,
        outcome: Result<(), Stop>,
        found: Findings,
        ws: &mut ResponseWorkspace,
    ) -> Response<N> {
        let (status, diverged) = match outcome {
            Ok(()) => (ResponseStatus::Ok, false),
            Err(Stop::Diverged) => (ResponseStatus::Diverged, true),
            Err(Stop::Failed(m)) => (ResponseStatus::Failed(m), false),
        };
        let completed = status == ResponseStatus::Ok;
        let period_found = completed.then_some(found.assessment.period);
        let (evidence, spectrum) = self.evidence(period_found, &found, diverged, ws);
        let lle_method = evidence.lle.and(found.measured.map(|(_, _, m)| m));
        let (lle, lle_err) = (evidence.lle, evidence.lle_err);
        let Run { cfg, period, mut rec, clock, stats, final_state, final_time, k0, .. } = self;
        let ccfg = &cfg.classify;
        let classification = classify(&evidence, ccfg);
        let floquet =
            found.floquet.filter(|f| classification.class == ResponseClass::Periodic(f.period));
        let contact_fractions = clock.fractions();
        let contact = classify_contact(&contact_fractions, ccfg.contact_min_fraction);
        let (lam_min, lam_max, lam_rms) = rec.probe_extremes();
        let load = rec.load.stats();
        let lines = spectrum.as_ref().map_or_else(Vec::new, |s| s.lines.clone());
        let first_section = u32::try_from(k0).unwrap_or(u32::MAX);
        let samples = cfg.keep_samples.then(|| rec.take_samples(k0 as f64 * period, period, cfg));
        Response {
            poincare: rec.points,
            first_section,
            samples,
            class: classification.class,
            period: classification.class.period(),
            lle,
            lle_err,
            lle_method,
            floquet,
            settled: completed.then_some(found.assessment.settled),
            transient_used: first_section,
            evidence,
            classification,
            contact,
            contact_fractions,
            lam_min,
            lam_max,
            lam_rms,
            load,
            lines,
            spectrum: if cfg.keep_samples { spectrum } else { None },
            stats,
            status,
            final_state,
            final_time,
        }
    }
}

/// The driver of one operating point (module documentation): `plain` integrates the transient
/// (and the window when `lyapunov = false`), `tangent` the window as the [`Tangent`] system
/// (`M = 2N`). Never panics on bad settings: they give `status = Failed`.
pub fn run_response_with<const N: usize, const M: usize, S, P, T>(
    sys: &S,
    plain: &mut P,
    tangent: &mut T,
    x0: &Vector<N>,
    cfg: &ResponseConfig,
    ws: &mut ResponseWorkspace,
) -> Response<N>
where
    S: ForcedSystem<N>,
    P: Solver<N>,
    T: Solver<M>,
    for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
{
    let mut run = Run::new(sys, cfg, x0);
    let mut found = Findings {
        measured: None,
        benettin: None,
        floquet: None,
        loose_repelling: false,
        assessment: Assessment { period: None, settled: false },
    };
    let outcome = match bad_settings::<N, M>(cfg, run.period) {
        Some(msg) => Err(Stop::Failed(msg)),
        None => {
            let r = run.integrate(plain, tangent, x0, &mut found, ws);
            if r.is_err() && run.final_time == 0.0 {
                run.stopped_in_transient(plain, tangent);
            }
            r
        }
    };
    run.respond(outcome, found, ws)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::Rk4;
    use crate::systems::Duffing;

    fn duffing(gamma: f64) -> Duffing {
        Duffing { delta: 0.3, alpha: -1.0, beta: 1.0, gamma, omega: 1.2 }
    }

    fn run2<S: ForcedSystem<2>>(
        sys: &S,
        x0: Vector<2>,
        cfg: &ResponseConfig,
        spp: u32,
    ) -> Response<2> {
        let mut p = Rk4::<2>::with_steps(spp);
        let mut t = Rk4::<4>::with_steps(spp);
        run_response(sys, &mut p, &mut t, &x0, cfg)
    }

    fn cfg2() -> ResponseConfig {
        ResponseConfig {
            probe: 0,
            probe_rate: 1,
            transient_periods: 500,
            record_periods: 256,
            ..Default::default()
        }
    }

    // Duffing x'' + 0.3 x' − x + x³ = γ cos(1.2 t) from (1, 0): period 1 at γ = 0.20, period 2
    // at 0.28, period 4 at 0.29, chaos at 0.50 (Guckenheimer & Holmes, "Nonlinear Oscillations,
    // Dynamical Systems, and Bifurcations of Vector Fields", §2.2; Thompson & Stewart,
    // "Nonlinear Dynamics and Chaos", ch. 12). Verified here with RK4 at 256 steps/period;
    // explored values: γ = 0.285 still period 2, 0.295–0.34 chaotic, 0.37 period 5.
    #[test]
    fn duffing_period_doubling_to_chaos() {
        let cases = [(0.20, "period-1"), (0.28, "period-2"), (0.29, "period-4"), (0.50, "chaotic")];
        for (g, expected) in cases {
            let r = run2(&duffing(g), Vector::<2>::new(1.0, 0.0), &cfg2(), 256);
            assert_eq!(r.status, ResponseStatus::Ok);
            assert_eq!(r.class.as_str(), expected, "γ = {g}: {:?}", r.evidence);
            let lle = r.lle.unwrap();
            if expected == "chaotic" {
                assert!(lle > 0.05, "γ = {g}: lle {lle}");
                assert!(r.evidence.zero_one_k.unwrap() > 0.8, "{:?}", r.evidence);
                assert!(r.evidence.broadband_fraction.unwrap() > 0.05, "{:?}", r.evidence);
                assert!(r.evidence.distinct_points > 200);
            } else {
                assert!(lle < -0.01, "γ = {g}: lle {lle}");
                assert_eq!(r.evidence.distinct_points as u32, r.period);
            }
            assert_eq!(r.poincare.len(), 256);
            assert_eq!(r.first_section, 500);
            let t_end = 756.0 * duffing(g).period();
            assert!((r.final_time - t_end).abs() < 1e-9 * t_end);
        }
    }

    #[test]
    fn plain_window_without_lyapunov_matches() {
        let cfg = ResponseConfig { lyapunov: false, ..cfg2() };
        let sys = duffing(0.28);
        let r = run2(&sys, Vector::<2>::new(1.0, 0.0), &cfg, 256);
        assert_eq!(r.class.as_str(), "period-2");
        assert_eq!(r.lle, None);
        let benettin = ResponseConfig { floquet_max_period: 0, ..cfg2() };
        let r2 = run2(&sys, Vector::<2>::new(1.0, 0.0), &benettin, 256);
        // The window is periodic, so the exponent comes from the multipliers (issue 12 item 11).
        assert_eq!(r2.lle_method, Some(LyapunovMethod::Floquet { period: 2 }));
        // Same trajectory, whichever solver integrated the window.
        assert!((r.final_state - r2.final_state).amax() < 1e-9);
        assert!((r.poincare[100] - r2.poincare[100]).amax() < 1e-9);
        // RK4: 4 evaluations a step, 256 steps a period, summed over both solvers, and the
        // monodromy matrix (2 columns of 2 periods); plus, per solver run, the end slope of its
        // last step (the next step's `k1`), which a reset discards.
        assert_eq!(r2.stats.steps, 756 * 256 + 2 * 2 * 256);
        let evals = 4 * (756 * 256 + 2 * 2 * 256);
        assert!((evals..evals + 64).contains(&r2.stats.rhs_evals), "{:?}", r2.stats);
    }

    #[test]
    fn a_settled_periodic_orbit_gets_its_exponent_from_the_floquet_multipliers() {
        // The period-2 Duffing orbit: the transient's last sections repeat, so the window runs
        // without the tangent system and the exponent is ln ρ(Φ) / 2T, Φ over 2 periods (two
        // tangent runs of 2 periods). It agrees with the Benettin estimate over the window.
        let sys = duffing(0.28);
        let x0 = Vector::<2>::new(1.0, 0.0);
        let floquet = run2(&sys, x0, &cfg2(), 256);
        let benettin = run2(&sys, x0, &ResponseConfig { floquet_max_period: 0, ..cfg2() }, 256);
        assert_eq!(floquet.lle_method, Some(LyapunovMethod::Floquet { period: 2 }));
        assert_eq!(floquet.class.as_str(), "period-2");
        // The same grid trajectory; the tangent runs re-anchor the period-locked grid, so the
        // sections agree to rounding rather than bit for bit.
        assert_eq!(floquet.poincare.len(), benettin.poincare.len());
        let d = floquet
            .poincare
            .iter()
            .zip(&benettin.poincare)
            .map(|(a, b)| (a - b).amax())
            .fold(0.0f64, f64::max);
        assert!(d < 1e-9, "sections differ by {d:e}");
        assert_eq!(floquet.stats.steps, 756 * 256 + 2 * 2 * 256);
        let (f, b) = (floquet.lle.unwrap(), benettin.lle.unwrap());
        eprintln!("floquet {f:e} benettin {b:e}");
        assert!(f < 0.0 && (f - b).abs() < 0.02 * b.abs(), "floquet {f} vs benettin {b}");
    }

    /// Duffing whose forcing jumps from γ = 0.20 (period 1) to 0.50 (chaos) at `t_on`.
    struct SwitchedDuffing {
        t_on: f64,
    }

    impl ForcedSystem<2> for SwitchedDuffing {
        fn period(&self) -> f64 {
            duffing(0.2).period()
        }
        fn rhs(&self, t: f64, x: &Vector<2>, r: crate::system::Region, dx: &mut Vector<2>) {
            duffing(if t < self.t_on { 0.20 } else { 0.50 }).rhs(t, x, r, dx)
        }
        fn jacobian(&self, t: f64, x: &Vector<2>, r: crate::system::Region, j: &mut Matrix<2>) {
            duffing(0.2).jacobian(t, x, r, j)
        }
    }

    #[test]
    fn a_window_that_does_not_repeat_after_a_settled_transient_gets_benettin_after_it() {
        // The transient settles on the period-1 orbit (Floquet route taken), then the forcing
        // turns chaotic exactly at the window: the window does not repeat, so the exponent is
        // the Benettin run after the window, positive, and the class is chaotic.
        let cfg = cfg2();
        let sys = SwitchedDuffing {
            t_on: f64::from(cfg.transient_periods) * duffing(0.2).period() - 1e-9,
        };
        let r = run2(&sys, Vector::<2>::new(1.0, 0.0), &cfg, 256);
        assert_eq!(r.status, ResponseStatus::Ok);
        assert_eq!(r.class.as_str(), "chaotic", "{:?}", r.evidence);
        assert_eq!(r.lle_method, Some(LyapunovMethod::Benettin));
        let lle = r.lle.unwrap();
        assert!(lle > 0.05, "lle {lle}");
        // Plain transient and window (756 periods), then warm-up + window again with the tangent.
        assert_eq!(r.stats.steps, (756 + 64 + 256) * 256);
        // The same chaos measured the usual way, for scale.
        let usual = run2(&duffing(0.5), Vector::<2>::new(1.0, 0.0), &cfg, 256).lle.unwrap();
        assert!(lle > 0.5 * usual && lle < 2.0 * usual, "{lle} vs {usual}");
    }

    #[test]
    fn spectral_radius_by_squaring() {
        // A rotation-scaling block (complex pair 0.5 e^{±i}) beside a real 0.3, and a Jordan
        // block with eigenvalue −0.9: ln ρ exactly, whatever the non-normality.
        let (c, s) = (1.0f64.cos(), 1.0f64.sin());
        let a = Matrix::<3>::new(0.5 * c, -0.5 * s, 0.0, 0.5 * s, 0.5 * c, 0.0, 0.0, 0.0, 0.3);
        assert!((log_spectral_radius(&a) - 0.5f64.ln()).abs() < 1e-12);
        let j = Matrix::<2>::new(-0.9, 50.0, 0.0, -0.9);
        assert!(
            (log_spectral_radius(&j) - 0.9f64.ln()).abs() < 1e-9,
            "{}",
            log_spectral_radius(&j)
        );
        assert_eq!(log_spectral_radius(&Matrix::<2>::new(0.0, 1.0, 0.0, 0.0)), f64::NEG_INFINITY);
    }

    #[test]
    fn samples_are_uniform_and_consistent() {
        let sys = duffing(0.20);
        let cfg = ResponseConfig {
            keep_samples: true,
            samples_per_period: 16,
            record_periods: 32,
            ..cfg2()
        };
        let r = run2(&sys, Vector::<2>::new(1.0, 0.0), &cfg, 256);
        let s = r.samples.as_ref().unwrap();
        assert_eq!(s.displacement.len(), 32 * 16);
        assert_eq!(s.velocity.len(), 32 * 16);
        assert_eq!(s.acceleration.len(), 32 * 16);
        // Every 16th sample is a section point.
        for (k, p) in r.poincare.iter().enumerate() {
            assert_eq!(s.displacement[16 * k], p[0]);
            assert_eq!(s.velocity[16 * k], p[1]);
        }
        // Acceleration is the ODE's: x'' = γ cos ωt − δ x' − α x − β x³ at the section (t = kT).
        let p = r.poincare[3];
        let acc = sys.gamma - sys.delta * p[1] + p[0] - p[0].powi(3);
        assert!((s.acceleration[48] - acc).abs() < 1e-9);
        assert!((s.dt - sys.period() / 16.0).abs() < 1e-15);
        let lmax = s.displacement.iter().copied().fold(f64::MIN, f64::max);
        assert_eq!(r.lam_max, Some(lmax));
        let rms = (s.displacement.iter().map(|v| v * v).sum::<f64>() / 512.0).sqrt();
        assert!((r.lam_rms.unwrap() - rms).abs() < 1e-12);
        let sp = r.spectrum.as_ref().unwrap();
        assert!((sp.lines[0].freq - 1.0).abs() < 1e-12, "{:?}", sp.lines);
    }

    /// `s = sin t + 0.5 sin √2 t` as a linear conservative system, states `[s, w, s', w']`
    /// with `w = 0.5 sin √2 t`: `s'' = −s − w`, `w'' = −2 w`; nominal forcing period 2π.
    struct TwoTone;
    impl ForcedSystem<4> for TwoTone {
        fn period(&self) -> f64 {
            std::f64::consts::TAU
        }
        fn rhs(&self, _t: f64, x: &Vector<4>, _r: crate::system::Region, dx: &mut Vector<4>) {
            *dx = Vector::<4>::new(x[2], x[3], -x[0] - x[1], -2.0 * x[1]);
        }
        fn jacobian(
            &self,
            _t: f64,
            _x: &Vector<4>,
            _r: crate::system::Region,
            j: &mut crate::system::Matrix<4>,
        ) {
            j.fill(0.0);
            j[(0, 2)] = 1.0;
            j[(1, 3)] = 1.0;
            j[(2, 0)] = -1.0;
            j[(2, 1)] = -1.0;
            j[(3, 1)] = -2.0;
        }
    }

    #[test]
    fn two_frequency_signal_is_quasi_periodic() {
        let h = 0.5 * 2f64.sqrt();
        let x0 = Vector::<4>::new(0.0, 0.0, 1.0 + h, h);
        let cfg =
            ResponseConfig { probe: 0, probe_rate: 2, transient_periods: 10, ..Default::default() };
        let mut p = Rk4::<4>::with_steps(256);
        let mut t = Rk4::<8>::with_steps(256);
        let r = run_response(&TwoTone, &mut p, &mut t, &x0, &cfg);
        assert_eq!(r.status, ResponseStatus::Ok);
        assert_eq!(r.evidence.period, None);
        assert_eq!(
            r.class.as_str(),
            "quasi-periodic",
            "{:?} {}",
            r.evidence,
            r.classification.reason
        );
        assert!(r.evidence.zero_one_k.unwrap() < 0.15, "{:?}", r.evidence);
        assert!(r.lle.unwrap().abs() < 1e-3, "{:?}", r.lle);
        assert_eq!(r.evidence.line_count, 2, "{:?}", r.lines);
        assert!((r.lines[0].freq - 1.0).abs() < 1e-9 && (r.lines[0].amplitude - 1.0).abs() < 1e-3);
        assert!((r.lines[1].freq - 2f64.sqrt()).abs() <= 0.5 / 256.0, "{:?}", r.lines);
        assert!(r.evidence.broadband_fraction.unwrap() < 0.01);
    }

    // Sprott (2003), Appendix A: Lorenz σ = 10, ρ = 28, β = 8/3 has λ₁ = 0.9056; through the
    // driver, with the default renormalisation window.
    #[test]
    fn lorenz_through_the_driver() {
        let sys = crate::analysis::lyapunov::tests::LORENZ;
        let cfg = ResponseConfig {
            probe: 0,
            probe_rate: 1,
            transient_periods: 50,
            record_periods: 5000,
            samples_per_period: 4,
            ..Default::default()
        };
        let mut p = Rk4::<3>::with_steps(200);
        let mut t = Rk4::<6>::with_steps(200);
        let r = run_response(&sys, &mut p, &mut t, &Vector::<3>::new(1.0, 1.0, 20.0), &cfg);
        let lle = r.lle.unwrap();
        assert!((lle - 0.9056).abs() < 0.02 * 0.9056, "lle {lle}");
        assert_eq!(r.class.as_str(), "chaotic");
    }

    #[test]
    fn dead_zone_contact_regimes() {
        use crate::systems::DeadZoneOscillator;
        // Heavily loaded, small excitation: permanent drive-side contact.
        let loaded =
            DeadZoneOscillator { zeta: 0.05, b: 1.0, force: 0.5, amplitude: 0.05, omega: 0.7 };
        let cfg = ResponseConfig {
            probe: 0,
            probe_rate: 1,
            clearance: Some(1.0),
            transient_periods: 200,
            record_periods: 64,
            ..Default::default()
        };
        let r = run2(&loaded, Vector::<2>::new(1.5, 0.0), &cfg, 256);
        assert_eq!(r.contact, Contact::NoImpact, "{:?}", r.contact_fractions);
        assert!((r.contact_fractions.drive - 1.0).abs() < 1e-12);
        // Lightly loaded, strong excitation near resonance: contact loss.
        let light =
            DeadZoneOscillator { zeta: 0.05, b: 1.0, force: 0.1, amplitude: 0.3, omega: 1.0 };
        let r = run2(&light, Vector::<2>::new(1.1, 0.0), &cfg, 256);
        let f = r.contact_fractions;
        assert!(
            f.separation > 0.0 && (f.back + f.separation + f.drive - 1.0).abs() < 1e-12,
            "{f:?}"
        );
        assert_ne!(r.contact, Contact::NoImpact, "{f:?}");
        assert!(r.lam_min.unwrap() < 1.0);
    }

    /// `x' = x` (period 1): grows without bound.
    struct Blowup;
    impl ForcedSystem<2> for Blowup {
        fn period(&self) -> f64 {
            1.0
        }
        fn rhs(&self, _t: f64, x: &Vector<2>, _r: crate::system::Region, dx: &mut Vector<2>) {
            *dx = 2.0 * x;
        }
        fn jacobian(
            &self,
            _t: f64,
            _x: &Vector<2>,
            _r: crate::system::Region,
            j: &mut crate::system::Matrix<2>,
        ) {
            *j = 2.0 * crate::system::Matrix::<2>::identity();
        }
    }

    #[test]
    fn divergence_and_bad_settings() {
        let cfg = ResponseConfig {
            probe: 0,
            probe_rate: 1,
            transient_periods: 100,
            ..Default::default()
        };
        let r = run2(&Blowup, Vector::<2>::new(1.0, 0.0), &cfg, 64);
        assert_eq!(r.status, ResponseStatus::Diverged);
        assert_eq!(r.class.as_str(), "diverged");
        assert_eq!(r.status.as_str(), "diverged");
        assert!(r.final_time > 0.0 && r.final_time < 100.0);
        // Divergence inside the window keeps the points recorded so far.
        let cfg_w = ResponseConfig { transient_periods: 0, ..cfg };
        let r = run2(&Blowup, Vector::<2>::new(1e-6, 0.0), &cfg_w, 64);
        assert_eq!(r.class, ResponseClass::Diverged);
        assert!(!r.poincare.is_empty() && r.poincare.len() < 256, "{}", r.poincare.len());
        let bad = ResponseConfig { probe: 5, ..cfg };
        let r = run2(&duffing(0.2), Vector::<2>::new(1.0, 0.0), &bad, 64);
        assert!(matches!(r.status, ResponseStatus::Failed(_)), "{:?}", r.status);
        assert!(r.status.message().unwrap().contains("probe"));
    }

    // The four regimes of the shared reference (reference/regimes_default.json: RK4 256
    // steps/period without kink handling, 1000 transient periods, from the static equilibrium):
    // period-1 at ω_h = 1.03 (λ₁ = −0.020), period-2 at 1.22 (−0.017), quasi-periodic at 1.95
    // (+9.2e-5), chaotic at 2.05 (+0.0197). Same integration here with the test RK4 (256
    // recorded periods). Measured here: λ₁ = −0.0204, −0.0178, +9.1e-4, +0.0184; K = −0.21,
    // −0.03, 0.20, 0.70; broadband fraction 4e-7, 1e-6, 1.7e-4, 9.0e-3; the strongest lines
    // match the reference's (1.03: 1.0 ω_h at 1.5294 vs 1.5296; 1.22: 0.5 ω_h at 2.0405).
    #[test]
    fn face_gear_reference_regimes() {
        use crate::model::FaceGear;
        let params = crate::Params::default();
        let cases = [
            (1.03, "period-1", -0.0202),
            (1.22, "period-2", -0.0173),
            (1.95, "quasi-periodic", 9.2e-5),
            (2.05, "chaotic", 0.0197),
        ];
        for (omega, expected, lle_ref) in cases {
            let sys = FaceGear::new(&params, omega).unwrap();
            let cfg = ResponseConfig { clearance: sys.clearance(), ..Default::default() };
            let mut p = Rk4::<12>::with_steps(256);
            let mut t = Rk4::<24>::with_steps(256);
            let r = run_response(&sys, &mut p, &mut t, &sys.static_equilibrium(), &cfg);
            assert_eq!(r.class.as_str(), expected, "ω_h = {omega}: {:?}", r.evidence);
            assert_eq!(r.status, ResponseStatus::Ok);
            let lle = r.lle.unwrap();
            match expected {
                "chaotic" => assert!(lle > 0.5 * lle_ref && lle < 2.0 * lle_ref, "{omega}: {lle}"),
                "quasi-periodic" => assert!(lle.abs() < 2e-3, "{omega}: {lle}"),
                _ => assert!((lle - lle_ref).abs() < 0.1 * lle_ref.abs(), "{omega}: {lle}"),
            }
            // Contact loss on the drive flank only (λ ≥ 0.36 > −b everywhere).
            assert_eq!(r.contact, Contact::SingleSided, "{:?}", r.contact_fractions);
        }
    }

    /// Product of the multipliers (complex), i.e. det Φ.
    fn det(f: &Floquet) -> (f64, f64) {
        f.multipliers.iter().fold((1.0, 0.0), |(a, b), &(c, d)| (a * c - b * d, a * d + b * c))
    }

    // The damped linear oscillator x'' + 2ζx' + x = F cos ωt: its monodromy matrix is
    // exp(A T), multipliers exp((−ζ ± i√(1−ζ²)) T) (any text on linear ODEs, e.g. Jordan &
    // Smith, "Nonlinear Ordinary Differential Equations", §9.2), and Liouville's formula
    // det Φ = exp(∫ tr A dτ) = exp(−2ζT).
    #[test]
    fn floquet_multipliers_of_the_linear_oscillator_are_analytic() {
        use crate::systems::LinearOscillator;
        let sys = LinearOscillator { zeta: 0.05, force: 1.0, omega: 0.9 };
        let cfg = ResponseConfig { transient_periods: 300, record_periods: 64, ..cfg2() };
        let r = run2(&sys, Vector::<2>::new(0.0, 0.0), &cfg, 256);
        assert_eq!(r.class.as_str(), "period-1");
        assert_eq!(r.settled, Some(true));
        let f = r.floquet.as_ref().expect("multipliers of a periodic job");
        let t = sys.period();
        let (re, im) = (-0.05 * t, (1.0f64 - 0.05 * 0.05).sqrt() * t);
        let expected = (re.exp() * im.cos(), re.exp() * im.sin().abs());
        let (mr, mi) = f.critical().unwrap();
        assert!((mr - expected.0).abs() < 1e-6 && (mi.abs() - expected.1).abs() < 1e-6, "{f:?}");
        let (dr, di) = det(f);
        assert!((dr - (-0.1 * t).exp()).abs() < 1e-8 && di.abs() < 1e-10, "det {dr} {di}");
        // The exponent is the Floquet one: ln|μ| / T = −ζ.
        assert!((r.lle.unwrap() + 0.05).abs() < 1e-6, "{:?}", r.lle);
        assert_eq!(r.lle_method, Some(LyapunovMethod::Floquet { period: 1 }));
    }

    #[test]
    fn liouville_holds_for_the_reported_multipliers_of_the_period_2_duffing_orbit() {
        // tr J = −δ everywhere, so det Φ over 2 periods is exp(−2δT).
        let sys = duffing(0.28);
        let r = run2(&sys, Vector::<2>::new(1.0, 0.0), &cfg2(), 256);
        assert_eq!(r.class.as_str(), "period-2");
        let f = r.floquet.as_ref().unwrap();
        assert_eq!(f.period, 2);
        let (dr, di) = det(f);
        let expected = (-0.3 * 2.0 * sys.period()).exp();
        assert!((dr - expected).abs() < 1e-6 * expected && di.abs() < 1e-9, "{dr} vs {expected}");
        let mu = f.critical().unwrap();
        assert!(mu.0.hypot(mu.1) < 1.0);
    }

    #[test]
    fn a_multiplier_close_to_minus_one_is_never_period_2() {
        // Forced at twice the damped frequency: T √(1−ζ²) = π, both multipliers
        // −exp(−ζT) ≈ −0.9997; from (1, 0) the section alternates about the period-1 orbit and
        // decays slowly, which over a window of 64 periods looks like a period-2 cycle.
        use crate::systems::LinearOscillator;
        // At every ζ below the section's alternation decays by less than half a window, so
        // some window ends where it is within the section tolerance but twice it is not (the
        // band where the raw points repeat with period 2 and not with period 1).
        for (zeta, transient, cap) in [
            (1e-4, 100, 100),
            (1e-4, 100, 2000),
            (1e-4, 200, 20000),
            (3e-4, 100, 20000),
            (1e-3, 100, 20000),
            (2e-3, 100, 20000),
        ] {
            let omega = 2.0 * (1.0f64 - zeta * zeta).sqrt();
            let sys = LinearOscillator { zeta, force: 1.0, omega };
            let cfg = ResponseConfig {
                transient_periods: transient,
                max_transient_periods: Some(cap),
                record_periods: 64,
                ..cfg2()
            };
            let r = run2(&sys, Vector::<2>::new(1.0, 0.0), &cfg, 256);
            assert_ne!(r.class.as_str(), "period-2", "ζ {zeta}, cap {cap}: {:?}", r.evidence);
            assert!(r.class.as_str() == "period-1" || r.settled == Some(false), "{:?}", r.settled);
            if r.settled == Some(false) {
                assert!(
                    r.transient_used + 64 > cap,
                    "unsettled before the cap: {}",
                    r.transient_used
                );
            }
        }
    }

    /// Issue 13: consecutive windows on one stationary set pool their exponents (the mean of the
    /// windows, the error of all their blocks, which shrinks like 1/√blocks); a window that is
    /// not stationary together with the last one restarts the pool, and so does `clear`.
    #[test]
    fn stationary_windows_pool_their_exponents() {
        let noise = |k: usize| ((k * 7919) % 101) as f64 / 101.0 - 0.5;
        let series = |shift: f64| (0..200).map(|k| shift + noise(k)).collect::<Vec<f64>>();
        let blocks = |centre: f64, k0: usize| {
            (0..8).map(|k| centre + 4e-3 * noise(k0 + 13 * k)).collect::<Vec<f64>>()
        };
        let mut pool = Pool::default();
        let (l1, e1) = pool.add(1e-3, &blocks(1e-3, 0), series(0.0));
        assert_eq!(l1, 1e-3);
        let e1 = e1.unwrap();
        assert!((e1 - block_error(&blocks(1e-3, 0)).unwrap()).abs() < 1e-15);
        let mut e = e1;
        for w in 1..16 {
            let (l, err) = pool.add(3e-3, &blocks(3e-3, 8 * w), series(0.0));
            assert_eq!(pool.values.len(), w + 1);
            assert!((l - (1e-3 + 3e-3 * w as f64) / (w + 1) as f64).abs() < 1e-15);
            e = err.unwrap();
        }
        assert!(e < 0.4 * e1, "16 windows: {e} against one window's {e1}");
        // A window on another set (the mean moved by many standard deviations) restarts.
        let (l, _) = pool.add(5e-3, &blocks(5e-3, 999), series(10.0));
        assert_eq!((l, pool.values.len()), (5e-3, 1));
        pool.clear();
        let (l, _) = pool.add(2e-3, &blocks(2e-3, 5), series(10.0));
        assert_eq!((l, pool.values.len()), (2e-3, 1), "after clear the next window starts anew");
    }

    #[test]
    fn the_exponent_has_a_block_error_bar() {
        let r = run2(&duffing(0.5), Vector::<2>::new(1.0, 0.0), &cfg2(), 256);
        assert_eq!(r.class.as_str(), "chaotic");
        let (l, e) = (r.lle.unwrap(), r.lle_err.unwrap());
        assert!(e > 0.0 && e < 0.3 * l, "lle {l} ± {e}");
    }
}
