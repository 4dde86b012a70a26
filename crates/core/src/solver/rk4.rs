//! Period-locked explicit Runge–Kutta (classical RK4, and Butcher's order-6 and Cooper–Verner's
//! order-8 formulas, [`Scheme`]) with exact stops on switching surfaces.
//!
//! The step grid is `t0 + j h` with `h = T / steps_per_period` (`T` = [`ForcedSystem::period`],
//! `t0` the reset time, `j` an integer counter, so the grid does not drift): the Poincaré section
//! `τ = k T` of MODEL.md lands on grid points exactly. When a step changes region (the dead-zone
//! kinks `|λ| = b` of `g(λ)` in Eq. 12), the crossing is located as a root of
//! `s ↦ boundary(RK4_step(x_j, s))`, the step is cut there, and the rest of the way to the next
//! grid point is taken with the new region's field, so every step integrates one smooth field and
//! the method keeps its order 4 across the kinks.
//!
//! **Stops off the grid do not perturb the trajectory.** The grid trajectory (grid points and
//! crossing points) is the integrator's state. A stop `t_end` between two grid points is reached by
//! a shortened side step from the last trajectory point; [`Solver::time`] / [`Solver::state`] then
//! report that stop, and the next [`Solver::advance`] continues the grid trajectory from where it
//! was. The result at a grid point is therefore independent of how the span was cut into
//! `advance` calls. The observer sees consecutive, non-overlapping steps: a step that continues
//! the grid trajectory past an earlier off-grid stop is reported from that stop on. A stop within
//! `1e-9 h` of a grid point is taken as that grid point (so `k T` computed by the caller hits the
//! grid even when `steps_per_period` is not a power of two). With
//! [`Rk4Config::dense_stops`], an off-grid stop is instead the cubic Hermite interpolant of the
//! grid step that passes it (no evaluation, `O(h⁴)`), so that samples need not divide the grid.
//!
//! The excitation is tabulated: the system's [`ForcedSystem::forcing`] at the `2n + 1` half-step
//! phases of one period is computed when the grid is anchored, and every whole grid step takes
//! its stage forcing from the table (the stroboscopic grid repeats every period). Crossing and
//! side steps evaluate it. [`Rk4Config::max_step`] sets `n` from the period.
//!
//! The higher-order schemes take 3–8 times longer steps for the same error, so a crossing is
//! a larger share of their work: it is placed in two sub-steps (the step's Hermite guess, then
//! a Hermite refinement exact in value and slope at that guess, `Rk4::refine_crossing`) to
//! `1e-6` of a step, which a kink turns into a local error of `O(δ²)` ≈ 1e-13; the bracketing
//! search remains the fallback. RK4 keeps its bracketing search to `1e-10` of a step.
//!
//! Regions are compared at step ends only: a contact that begins and ends inside one grid step
//! is not seen. A state held on a surface by the field (a sliding mode, impossible for the
//! continuous dead-zone field) is not resolved: after a few zero-length switches the solver
//! takes the grid step across, with an error of the order of the step.

// `!(x > 0.0)` and friends are deliberate: they send NaN down the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{SolveError, Solver, SolverStats, StepObserver};
use crate::system::{ForcedSystem, Forcing, Region, Vector};

/// Settings of the period-locked RK4 integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rk4Config {
    /// Grid steps per forcing period `T` (default 256, as in MODEL.md's reference runs), when
    /// `max_step` is `None`.
    pub steps_per_period: u32,
    /// `Some(h)`: the steps per period follow the period instead, the fewest that keep the step
    /// at most `h`. One accuracy across a frequency sweep: RK4's error goes with `h⁴`, and a
    /// fixed count per period makes low `ω_h` coarse.
    pub max_step: Option<f64>,
    /// Stops off the grid by cubic Hermite interpolation of the step that passes them (`true`),
    /// instead of a side step (`false`, the default). Interpolated stops cost no evaluation and
    /// let the sample count per period differ from the step count; they are accurate to
    /// `O(h⁴)` rather than the step's `O(h⁵)`, and the grid trajectory is the same either way.
    pub dense_stops: bool,
    /// Step budget since the last reset (grid steps, crossing steps and off-grid side steps).
    pub max_steps: u64,
    /// The explicit Runge–Kutta formula taken on the grid (default [`Scheme::Rk4`]).
    pub scheme: Scheme,
}

impl Default for Rk4Config {
    fn default() -> Self {
        Rk4Config {
            steps_per_period: 256,
            max_step: None,
            dense_stops: false,
            max_steps: 50_000_000,
            scheme: Scheme::Rk4,
        }
    }
}

/// The explicit Runge–Kutta formula of the period-locked integrator. A higher order buys a
/// longer step for the same error (the error goes with `h^p`) at more evaluations per step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scheme {
    /// Classical RK4: order 4, 4 evaluations per step.
    #[default]
    Rk4,
    /// Butcher's 7-stage formula (1964): order 6.
    Rk6,
    /// Cooper and Verner's 11-stage formula (1972): order 8.
    Rk8,
}

impl Scheme {
    /// Classical order of the formula.
    pub fn order(self) -> u32 {
        match self {
            Scheme::Rk4 => 4,
            Scheme::Rk6 => 6,
            Scheme::Rk8 => 8,
        }
    }

    /// Right-hand-side evaluations per step.
    pub fn stages(self) -> usize {
        match self {
            Scheme::Rk4 => 4,
            Scheme::Rk6 => RK6.c.len(),
            Scheme::Rk8 => RK8.c.len(),
        }
    }

    /// Phases (fractions of a step) at which the stages sample the time dependence, the step
    /// start first, the step end (1) not included: the columns of the forcing table.
    fn columns(self) -> &'static [f64] {
        match self {
            Scheme::Rk4 => &[0.0, 0.5],
            Scheme::Rk6 => RK6.columns,
            Scheme::Rk8 => RK8.columns,
        }
    }
}

/// An explicit Runge–Kutta tableau with `S` stages; stage `i` samples the time dependence at
/// `columns[col[i]]` of the step (`col[i] = columns.len()`: the step end).
struct Tableau<const S: usize> {
    c: [f64; S],
    a: [[f64; S]; S],
    b: [f64; S],
    col: [usize; S],
    columns: &'static [f64],
}

/// Butcher's sixth-order formula with 7 stages (J. C. Butcher, "On Runge–Kutta processes of high
/// order", J. Austral. Math. Soc. 4, 1964, 179–194).
const RK6: Tableau<7> = Tableau {
    c: [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0, 0.5, 0.5, 1.0],
    a: [
        [0.0; 7],
        [1.0 / 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 2.0 / 3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.0 / 12.0, 1.0 / 3.0, -1.0 / 12.0, 0.0, 0.0, 0.0, 0.0],
        [-1.0 / 16.0, 9.0 / 8.0, -3.0 / 16.0, -3.0 / 8.0, 0.0, 0.0, 0.0],
        [0.0, 9.0 / 8.0, -3.0 / 8.0, -3.0 / 4.0, 0.5, 0.0, 0.0],
        [9.0 / 44.0, -9.0 / 11.0, 63.0 / 44.0, 18.0 / 11.0, 0.0, -16.0 / 11.0, 0.0],
    ],
    b: [11.0 / 120.0, 0.0, 27.0 / 40.0, 27.0 / 40.0, -4.0 / 15.0, -4.0 / 15.0, 11.0 / 120.0],
    col: [0, 1, 3, 1, 2, 2, 4],
    columns: &[0.0, 1.0 / 3.0, 0.5, 2.0 / 3.0],
};

/// √21, for [`RK8`].
const SQRT21: f64 = 4.582_575_694_955_84;
/// The two irrational nodes of [`RK8`], `1/2 ∓ √21/14`.
const CV_LO: f64 = 0.5 - SQRT21 / 14.0;
const CV_HI: f64 = 0.5 + SQRT21 / 14.0;

/// Cooper and Verner's eighth-order formula with 11 stages (G. J. Cooper, J. H. Verner, "Some
/// explicit Runge–Kutta methods of high order", SIAM J. Numer. Anal. 9, 1972, 389–405).
const RK8: Tableau<11> = {
    let s = SQRT21;
    let mut a = [[0.0; 11]; 11];
    a[1][0] = 0.5;
    a[2][0] = 0.25;
    a[2][1] = 0.25;
    a[3][0] = 1.0 / 7.0;
    a[3][1] = -1.0 / 14.0 + 3.0 / 98.0 * s;
    a[3][2] = 3.0 / 7.0 - 5.0 / 49.0 * s;
    a[4][0] = 11.0 / 84.0 - s / 84.0;
    a[4][2] = 2.0 / 7.0 - 4.0 / 63.0 * s;
    a[4][3] = 1.0 / 12.0 + s / 252.0;
    a[5][0] = 5.0 / 48.0 - s / 48.0;
    a[5][2] = 0.25 - s / 36.0;
    a[5][3] = -77.0 / 120.0 - 7.0 / 180.0 * s;
    a[5][4] = 63.0 / 80.0 + 7.0 / 80.0 * s;
    a[6][0] = 5.0 / 21.0 + s / 42.0;
    a[6][2] = -48.0 / 35.0 - 92.0 / 315.0 * s;
    a[6][3] = 211.0 / 30.0 + 29.0 / 18.0 * s;
    a[6][4] = -36.0 / 5.0 - 23.0 / 14.0 * s;
    a[6][5] = 9.0 / 5.0 + 13.0 / 35.0 * s;
    a[7][0] = 1.0 / 14.0;
    a[7][4] = 1.0 / 9.0 + s / 42.0;
    a[7][5] = 13.0 / 63.0 + s / 21.0;
    a[7][6] = 1.0 / 9.0;
    a[8][0] = 1.0 / 32.0;
    a[8][4] = 91.0 / 576.0 + 7.0 / 192.0 * s;
    a[8][5] = 11.0 / 72.0;
    a[8][6] = -385.0 / 1152.0 + 25.0 / 384.0 * s;
    a[8][7] = 63.0 / 128.0 - 13.0 / 128.0 * s;
    a[9][0] = 1.0 / 14.0;
    a[9][4] = 1.0 / 9.0;
    a[9][5] = -733.0 / 2205.0 + s / 15.0;
    a[9][6] = 515.0 / 504.0 - 37.0 / 168.0 * s;
    a[9][7] = -51.0 / 56.0 + 11.0 / 56.0 * s;
    a[9][8] = 132.0 / 245.0 - 4.0 / 35.0 * s;
    a[10][4] = -7.0 / 3.0 - 7.0 / 18.0 * s;
    a[10][5] = -2.0 / 5.0 - 28.0 / 45.0 * s;
    a[10][6] = -91.0 / 24.0 + 53.0 / 72.0 * s;
    a[10][7] = 301.0 / 72.0 - 53.0 / 72.0 * s;
    a[10][8] = 28.0 / 45.0 + 28.0 / 45.0 * s;
    a[10][9] = 49.0 / 18.0 + 7.0 / 18.0 * s;
    Tableau {
        c: [0.0, 0.5, 0.5, CV_LO, CV_LO, 0.5, CV_HI, CV_HI, 0.5, CV_LO, 1.0],
        a,
        b: [
            1.0 / 20.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            49.0 / 180.0,
            16.0 / 45.0,
            49.0 / 180.0,
            1.0 / 20.0,
        ],
        col: [0, 2, 2, 1, 1, 2, 3, 3, 2, 1, 4],
        columns: &[0.0, CV_LO, 0.5, CV_HI],
    }
};

/// Most stages of a [`Scheme`].
const MAX_STAGES: usize = 11;

impl Rk4Config {
    /// Grid steps per forcing period of length `period` (0 when the settings give none).
    pub fn steps_for(&self, period: f64) -> u32 {
        match self.max_step {
            None => self.steps_per_period,
            Some(h) => {
                let n = (period / h).ceil();
                if n.is_finite() && n >= 1.0 && n <= f64::from(u32::MAX) {
                    n as u32
                } else {
                    0
                }
            }
        }
    }
}

/// Largest steps per period with a forcing table (2 n + 1 entries of 32 bytes: 1 MiB); finer grids
/// evaluate the forcing at every stage.
const MAX_TABLE_STEPS: usize = 16_384;

/// Relative tolerance (of the step length) of the crossing-time root search. The event function's
/// rounding floor (~1e-14 in `g`) is ~1e-12 of a step in time: a tighter bracket only chases
/// noise, and a kink misplaced by `δ` costs `O(δ²)` locally.
const ROOT_TOL: f64 = 1e-10;
/// Half-width (of the step length) of the bracket put around the Hermite guess of a crossing:
/// above the interpolant's error (~ the step's local error, 1e-8 – 1e-6 here), below the step.
const SEED_DELTA: f64 = 1e-6;
/// [`ROOT_TOL`] of the higher-order schemes: their steps are 4–8 times longer, a kink misplaced
/// by `1e-7` of a step (`4e-8` in τ at `h = 0.4`) still costs only ~`1e-15`, and every probe is
/// a sub-step of 6–10 evaluations.
const ROOT_TOL_HIGH: f64 = 1e-7;
/// Largest estimated crossing-time error (fraction of the step) at which the higher-order
/// schemes take the refined guess without bracketing it (`Rk4::refine_crossing`): `4e-7` in τ
/// at `h = 0.4`, a local error of ~`1e-13`.
const CROSS_TOL_HIGH: f64 = 1e-6;
/// Iteration cap of the root search (the Illinois method converges in ~10 in practice).
const ROOT_MAX_ITER: u32 = 100;
/// Zero-length region switches in a row (a state on a surface, heading back) before the solver
/// stops trusting the event function and takes the trial step as it is.
const MAX_STALLED: u32 = 4;
/// A crossing step shorter than this fraction of its trial step counts as no progress.
pub(crate) const STALL_FRACTION: f64 = 1e-6;

/// The stage vectors of one step (`ks[0]` = `k1` for the tableau formulas) and the stage input.
#[derive(Debug, Clone, Copy)]
struct Stages<const N: usize> {
    tmp: Vector<N>,
    ks: [Vector<N>; MAX_STAGES],
}

/// The classical RK4 combination from `(t0, x)` to `t1`, `k1 = f(t0, x)` given; `field(t, col,
/// y, dy)` evaluates the three later stages (`col` the forcing-table column: 1 the midpoint, 2
/// the step end).
#[inline(always)]
fn rk4_combine<const N: usize, F: FnMut(f64, usize, &Vector<N>, &mut Vector<N>)>(
    t0: f64,
    t1: f64,
    x: &Vector<N>,
    k1: &Vector<N>,
    w: &mut Stages<N>,
    out: &mut Vector<N>,
    mut field: F,
) {
    let h = t1 - t0;
    let hh = 0.5 * h;
    let tm = t0 + hh;
    w.tmp = *x + *k1 * hh;
    field(tm, 1, &w.tmp, &mut w.ks[1]);
    w.tmp = *x + w.ks[1] * hh;
    field(tm, 1, &w.tmp, &mut w.ks[2]);
    w.tmp = *x + w.ks[2] * h;
    field(t1, 2, &w.tmp, &mut w.ks[3]);
    *out = *x + (*k1 + (w.ks[1] + w.ks[2]) * 2.0 + w.ks[3]) * (h / 6.0);
}

/// The combination of a tableau from `(t0, x)` to `t1`, `k1 = f(t0, x)` given; `field(t, col, y,
/// dy)` evaluates the later stages (`col` as in [`Tableau`]).
#[inline(always)]
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
fn tableau_combine<
    const N: usize,
    const S: usize,
    F: FnMut(f64, usize, &Vector<N>, &mut Vector<N>),
>(
    tab: &Tableau<S>,
    t0: f64,
    t1: f64,
    x: &Vector<N>,
    k1: &Vector<N>,
    w: &mut Stages<N>,
    out: &mut Vector<N>,
    mut field: F,
) {
    let h = t1 - t0;
    w.ks[0] = *k1;
    // Stage by stage with a literal index, so that the sums over earlier stages unroll and the
    // tableau's zeros fold away (a loop over the stages is not unrolled: the field is big).
    macro_rules! stage {
        ($i:literal) => {
            if $i < S {
                w.tmp = *x;
                for j in 0..$i {
                    let a = tab.a[$i][j];
                    if a != 0.0 {
                        w.tmp += w.ks[j] * (a * h);
                    }
                }
                let t = if tab.c[$i] == 1.0 { t1 } else { t0 + tab.c[$i] * h };
                field(t, tab.col[$i], &w.tmp, &mut w.ks[$i]);
            }
        };
    }
    stage!(1);
    stage!(2);
    stage!(3);
    stage!(4);
    stage!(5);
    stage!(6);
    stage!(7);
    stage!(8);
    stage!(9);
    stage!(10);
    *out = *x;
    for j in 0..S {
        let b = tab.b[j];
        if b != 0.0 {
            *out += w.ks[j] * (b * h);
        }
    }
}

/// One step of `scheme` from `(t0, x)` to `t1` (`k1 = f(t0, x)` given), `field` as in
/// [`tableau_combine`].
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn scheme_combine<const N: usize, F: FnMut(f64, usize, &Vector<N>, &mut Vector<N>)>(
    scheme: Scheme,
    t0: f64,
    t1: f64,
    x: &Vector<N>,
    k1: &Vector<N>,
    w: &mut Stages<N>,
    out: &mut Vector<N>,
    field: F,
) {
    match scheme {
        Scheme::Rk4 => rk4_combine(t0, t1, x, k1, w, out, field),
        Scheme::Rk6 => tableau_combine(&RK6, t0, t1, x, k1, w, out, field),
        Scheme::Rk8 => tableau_combine(&RK8, t0, t1, x, k1, w, out, field),
    }
}

/// One step of `scheme` from `(t0, x)` to `t1` with the smooth field of `region`, `k1` =
/// `f(t0, x)` given (`stages − 1` right-hand-side evaluations).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn scheme_step<const N: usize, S: ForcedSystem<N>>(
    scheme: Scheme,
    sys: &S,
    t0: f64,
    t1: f64,
    x: &Vector<N>,
    k1: &Vector<N>,
    region: Region,
    w: &mut Stages<N>,
    out: &mut Vector<N>,
) {
    scheme_combine(scheme, t0, t1, x, k1, w, out, |t, _, y, dy| sys.rhs(t, y, region, dy));
}

/// [`scheme_step`] over one whole grid step with the system's time dependence taken from the
/// forcing table: `row` holds the step's columns and, last, the step end (`k1` was evaluated
/// with the table too).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn scheme_step_tabulated<const N: usize, S: ForcedSystem<N>>(
    scheme: Scheme,
    sys: &S,
    t0: f64,
    t1: f64,
    x: &Vector<N>,
    k1: &Vector<N>,
    region: Region,
    row: &[Forcing],
    w: &mut Stages<N>,
    out: &mut Vector<N>,
) {
    scheme_combine(scheme, t0, t1, x, k1, w, out, |t, col, y, dy| {
        sys.rhs_forced(t, &row[col], y, region, dy)
    });
}

/// `a` and `b` agree to rounding (a few ulps of the larger of `|a|` and `scale`).
#[inline(always)]
fn same_time(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= 8.0 * f64::EPSILON * a.abs().max(scale)
}

/// Root of a scalar function `g` bracketed by `g(a) = ga > 0 ≥ g(b) = gb`, by the Illinois
/// (modified regula falsi) method, to `b - a ≤ tol`. Returns the end `b` of the final bracket
/// (the side with `g ≤ 0`, past the switching surface); `g` is called only strictly inside the
/// bracket. Shared by the RK4 and DP5 crossing searches.
pub(crate) fn illinois<F: FnMut(f64) -> f64>(
    mut g: F,
    mut a: f64,
    mut ga: f64,
    mut b: f64,
    mut gb: f64,
    tol: f64,
) -> f64 {
    let mut side = 0i8;
    for _ in 0..ROOT_MAX_ITER {
        if b - a <= tol {
            break;
        }
        let mut s = b - gb * (b - a) / (gb - ga);
        if !(s > a && s < b) {
            s = 0.5 * (a + b);
            if !(s > a && s < b) {
                break;
            }
        }
        let gs = g(s);
        if gs > 0.0 {
            a = s;
            ga = gs;
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        } else {
            b = s;
            gb = gs;
            if gs == 0.0 || gs.is_nan() {
                break;
            }
            if side == -1 {
                ga *= 0.5;
            }
            side = -1;
        }
    }
    b
}

/// [`illinois`] started from a close estimate `guess` of the root. `g(guess)`, then `g` at
/// `delta`, `4 delta`, `16 delta` from it towards the root until the sign changes, bracket the
/// root tightly; then each secant iterate is followed by a probe `tol / 2` beyond it, which
/// closes the bracket as soon as the secant is that close. About 4 calls in all, against the ~9
/// that close a whole-step bracket. Falls back to [`illinois`] on what is left. Same contract as
/// [`illinois`]; a guess outside `(a, b)` is ignored.
#[allow(clippy::too_many_arguments)]
pub(crate) fn seeded_illinois<F: FnMut(f64) -> f64>(
    mut g: F,
    mut a: f64,
    mut ga: f64,
    mut b: f64,
    mut gb: f64,
    guess: f64,
    delta: f64,
    tol: f64,
) -> f64 {
    // Evaluates `g(s)` for `s` strictly inside the bracket and moves the end on its side:
    // `Some(true)` for `a`, `Some(false)` for `b`, `None` when `g(s)` is zero or NaN (`b = s`
    // is then the answer).
    let mut probe =
        |s: f64, a: &mut f64, ga: &mut f64, b: &mut f64, gb: &mut f64| -> Option<bool> {
            let gs = g(s);
            if gs > 0.0 {
                (*a, *ga) = (s, gs);
                Some(true)
            } else {
                (*b, *gb) = (s, gs);
                (gs != 0.0 && !gs.is_nan()).then_some(false)
            }
        };
    if guess > a && guess < b {
        let Some(below) = probe(guess, &mut a, &mut ga, &mut b, &mut gb) else {
            return b;
        };
        let mut step = delta;
        for _ in 0..3 {
            let s = if below { guess + step } else { guess - step };
            if b - a <= tol || !(s > a && s < b) {
                break;
            }
            match probe(s, &mut a, &mut ga, &mut b, &mut gb) {
                None => return b,
                Some(side) if side != below => break,
                Some(_) => step *= 4.0,
            }
        }
        for _ in 0..3 {
            if b - a <= tol {
                return b;
            }
            let s = b - gb * (b - a) / (gb - ga);
            if !(s > a && s < b) {
                break;
            }
            let Some(below) = probe(s, &mut a, &mut ga, &mut b, &mut gb) else {
                return b;
            };
            let far = if below { s + 0.5 * tol } else { s - 0.5 * tol };
            if b - a <= tol || !(far > a && far < b) {
                break;
            }
            if probe(far, &mut a, &mut ga, &mut b, &mut gb).is_none() {
                return b;
            }
        }
    }
    illinois(&mut g, a, ga, b, gb, tol)
}

/// The cubic Hermite interpolant at `θ ∈ [0, 1]` of a step of length `h` from `x0` (slope `f0`)
/// to `x1` (slope `f1`).
#[inline(always)]
fn hermite<const N: usize>(
    x0: &Vector<N>,
    f0: &Vector<N>,
    x1: &Vector<N>,
    f1: &Vector<N>,
    h: f64,
    th: f64,
) -> Vector<N> {
    let (t2, t3) = (th * th, th * th * th);
    let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
    let h10 = (t3 - 2.0 * t2 + th) * h;
    let h01 = -2.0 * t3 + 3.0 * t2;
    let h11 = (t3 - t2) * h;
    x0 * h00 + f0 * h10 + x1 * h01 + f1 * h11
}

/// Root `θ ∈ (0, 1)` of `g` along the cubic Hermite interpolant of a step from `x0` (slope
/// `f0`) to `x1` (slope `f1`) of length `h`: a guess of the crossing good to the step's local
/// error, at the price of boundary evaluations only.
#[allow(clippy::too_many_arguments)]
fn hermite_root<const N: usize, S: ForcedSystem<N>>(
    sys: &S,
    from: Region,
    to: Region,
    x0: &Vector<N>,
    f0: &Vector<N>,
    x1: &Vector<N>,
    f1: &Vector<N>,
    h: f64,
    g0: f64,
    g1: f64,
) -> f64 {
    illinois(|th| sys.boundary(&hermite(x0, f0, x1, f1, h, th), from, to), 0.0, g0, 1.0, g1, 1e-13)
}

/// What to do with a trial step that ended in another region.
enum Crossing {
    /// The solver moved (to the crossing, or switched region in place): start a new trial step.
    Handled,
    /// Accept the trial step as it is, then continue in `region`.
    AcceptThen(Region),
}

/// Period-locked classical RK4 for a [`ForcedSystem`] (see the module documentation).
///
/// Per grid step: 4 right-hand-side evaluations and one [`ForcedSystem::region`] call; each
/// crossing adds ~3 evaluations per root-search iteration. No allocation.
#[derive(Debug, Clone)]
pub struct Rk4<const N: usize> {
    config: Rk4Config,
    /// Time of the last point of the grid trajectory (grid point or crossing).
    t: f64,
    /// State at `t`.
    x: Vector<N>,
    /// Region whose field is integrated from `t` on.
    region: Region,
    /// `region` has been set from the state (done at the first advance after a reset).
    region_known: bool,
    /// Grid anchor (the reset time).
    t0: f64,
    /// Grid step `T / steps_per_period` (0 until the first advance).
    h: f64,
    /// Index of the last grid point passed: `t0 + j h ≤ t < t0 + (j + 1) h`.
    j: u64,
    /// `j mod n`: the row of the forcing table (kept beside `j`, no division per step).
    j_phase: usize,
    /// Grid steps per period (`h = T / n`) and the period they were set for, set with `h`.
    n: usize,
    period: f64,
    /// `f(t, x)` in `region`, reused by every trial step from `(t, x)`.
    k1: Vector<N>,
    k1_valid: bool,
    /// Start of the last accepted step (time, state, slope), for `dense_stops`.
    t_prev: f64,
    x_prev: Vector<N>,
    f_prev: Vector<N>,
    prev_valid: bool,
    /// The last stop, when it is off the grid trajectory (`off_grid`).
    t_out: f64,
    x_out: Vector<N>,
    off_grid: bool,
    /// End of the last step reported to an observer.
    t_reported: f64,
    /// Trial step end state and the crossing search's state on the far side of the surface.
    trial: Vector<N>,
    x_past: Vector<N>,
    w: Stages<N>,
    stats: SolverStats,
    stalled: u32,
    /// Recent error of the Hermite crossing guess (fraction of the step), for the bracket the
    /// higher-order schemes put around it: their long steps make the guess 1e-5 – 1e-2 off.
    seed_error: f64,
    /// The system's [`ForcedSystem::forcing`] at the half-step phases `t0 + m h/2`,
    /// `m = 0..=2 steps_per_period` (empty when the system has none): whole grid steps take
    /// their stage forcing from here instead of evaluating it. Rebuilt when the grid is
    /// anchored (the first advance after a reset: one system between resets).
    table: Vec<Forcing>,
}

impl<const N: usize> Rk4<N> {
    /// A solver with the given settings, at `t = 0`, `x = 0` until [`Solver::reset`].
    pub fn new(config: Rk4Config) -> Self {
        let z = Vector::<N>::zeros();
        Rk4 {
            config,
            t: 0.0,
            x: z,
            region: 0,
            region_known: false,
            t0: 0.0,
            h: 0.0,
            j: 0,
            j_phase: 0,
            n: 0,
            period: 0.0,
            k1: z,
            k1_valid: false,
            t_prev: 0.0,
            x_prev: z,
            f_prev: z,
            prev_valid: false,
            t_out: 0.0,
            x_out: z,
            off_grid: false,
            t_reported: 0.0,
            trial: z,
            x_past: z,
            w: Stages { tmp: z, ks: [z; MAX_STAGES] },
            stats: SolverStats::default(),
            stalled: 0,
            seed_error: SEED_DELTA,
            table: Vec::new(),
        }
    }

    /// The settings.
    pub fn config(&self) -> &Rk4Config {
        &self.config
    }

    /// Region whose field the solver integrates next.
    pub fn region(&self) -> Region {
        self.region
    }

    /// Sets the region from the state and the grid step from the period, on the first advance.
    fn start<S: ForcedSystem<N>>(&mut self, sys: &S) -> Result<(), SolveError> {
        if !self.region_known {
            self.region = sys.region(&self.x);
            self.region_known = true;
        }
        let period = sys.period();
        if self.h != 0.0 && period == self.period {
            // The grid of this period is anchored (every advance after the first).
            return Ok(());
        }
        let n = self.config.steps_for(period);
        let h = period / f64::from(n);
        if !(h.is_finite() && h > 0.0) || self.t + h == self.t {
            return Err(SolveError::StepSizeTooSmall { t: self.t, h });
        }
        let mut rebuild = false;
        if h != self.h {
            // First advance, or a system with another period: anchor the grid here.
            self.t0 = self.t;
            self.j = 0;
            self.j_phase = 0;
            self.h = h;
            self.n = n as usize;
            self.period = period;
            rebuild = true;
        }
        // One system between resets (as for the cached `k1`): the table is built when the grid
        // is anchored, i.e. on the first advance after a reset.
        if rebuild {
            self.table.clear();
            if self.n <= MAX_TABLE_STEPS && sys.forcing(self.t0).is_some() {
                let columns = self.config.scheme.columns();
                for j in 0..self.n {
                    for &c in columns {
                        if let Some(f) = sys.forcing(self.t0 + (j as f64 + c) * h) {
                            self.table.push(f);
                        }
                    }
                }
                if let Some(f) = sys.forcing(self.t0 + self.n as f64 * h) {
                    self.table.push(f);
                }
                if self.table.len() != self.n * columns.len() + 1 {
                    self.table.clear();
                }
            }
        }
        Ok(())
    }

    /// Remembers the point the accepted step starts from (for `dense_stops`).
    #[inline(always)]
    fn keep_prev(&mut self) {
        self.t_prev = self.t;
        self.x_prev = self.x;
        self.f_prev = self.k1;
        self.prev_valid = true;
    }

    /// `k1 = f(t, x)` if not known, from the forcing table when `t` is a grid point.
    #[inline]
    fn ensure_k1<S: ForcedSystem<N>>(&mut self, sys: &S) {
        if self.k1_valid {
            return;
        }
        let on_grid =
            !self.table.is_empty() && same_time(self.t, self.t0 + self.j as f64 * self.h, self.h);
        if on_grid {
            let row = self.j_phase * self.config.scheme.columns().len();
            sys.rhs_forced(self.t, &self.table[row], &self.x, self.region, &mut self.k1);
        } else {
            sys.rhs(self.t, &self.x, self.region, &mut self.k1);
        }
        self.stats.rhs_evals += 1;
        self.k1_valid = true;
    }

    /// The stop `t_end` inside the last accepted step `[t_prev, t]`, by cubic Hermite
    /// interpolation of its ends and slopes (the slope at `t` is the next step's `k1`).
    fn interpolate_stop<S: ForcedSystem<N>>(&mut self, sys: &S, t_end: f64) {
        self.ensure_k1(sys);
        let h = self.t - self.t_prev;
        let th = ((t_end - self.t_prev) / h).clamp(0.0, 1.0);
        self.x_out = hermite(&self.x_prev, &self.f_prev, &self.x, &self.k1, h, th);
        self.t_out = t_end;
        self.off_grid = true;
    }

    #[inline]
    fn report<O: StepObserver<N>>(
        obs: &mut O,
        t_reported: &mut f64,
        t1: f64,
        x1: &Vector<N>,
        r: Region,
    ) {
        obs.on_step(t_reported.min(t1), t1, x1, r);
        *t_reported = t_reported.max(t1);
    }

    /// The trial step from `(t, x)` to `target` ended in region `to != region`: locate the
    /// crossing and step to it, or decide to accept the trial step.
    #[cold]
    fn cross<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        target: f64,
        to: Region,
        obs: &mut O,
    ) -> Crossing {
        let from = self.region;
        let g0 = sys.boundary(&self.x, from, to);
        if !(g0 > 0.0) {
            // Sitting on (or past) the surface: the crossing is here, the trajectory leaves.
            if self.stalled >= MAX_STALLED {
                return Crossing::AcceptThen(to);
            }
            self.region = sys.neighbour(from, to);
            self.k1_valid = false;
            self.stats.crossings += 1;
            self.stalled += 1;
            return Crossing::Handled;
        }
        let g1 = sys.boundary(&self.trial, from, to);
        if !(g1 <= 0.0) {
            // Region and event function disagree (not a surface of this pair): resynchronise.
            return Crossing::AcceptThen(to);
        }
        let (t, s_full) = (self.t, target - self.t);
        // The slope at the trial end (in the field of `from`, as the step was taken) seeds the
        // search with the crossing of the step's Hermite interpolant.
        let mut f1 = Vector::<N>::zeros();
        sys.rhs(target, &self.trial, from, &mut f1);
        self.stats.rhs_evals += 1;
        let guess = s_full
            * hermite_root(sys, from, to, &self.x, &self.k1, &self.trial, &f1, s_full, g0, g1);
        let scheme = self.config.scheme;
        let refined = match scheme {
            Scheme::Rk4 => None,
            _ => self.refine_crossing(sys, from, to, s_full, guess, g0, g1, &f1),
        };
        let s = match refined {
            Some((s, xs)) => {
                self.x_past = xs;
                s
            }
            None => self.bracket_crossing(sys, from, to, s_full, guess, g0, g1),
        };
        let entered = sys.neighbour(from, to);
        let t_star = t + s;
        if t_star >= target {
            // The crossing is at the end of the trial step.
            self.stats.crossings += 1;
            return Crossing::AcceptThen(entered);
        }
        self.stats.steps += 1;
        self.stats.crossings += 1;
        // A crossing step of next to no length makes no progress (a state held on the surface).
        self.stalled = if s > STALL_FRACTION * s_full { 0 } else { self.stalled + 1 };
        self.keep_prev();
        self.t = t_star;
        self.x = self.x_past;
        Self::report(obs, &mut self.t_reported, t_star, &self.x, from);
        self.region = entered;
        self.k1_valid = false;
        Crossing::Handled
    }

    /// The crossing of a higher-order trial step in two sub-steps (Newton-like): a sub-step to
    /// the step's Hermite guess gives the exact state and slope there; the cubic Hermite between
    /// that point and the bracket end across the surface, exact in value and slope at the guess,
    /// puts the root within about the square of the first guess's error; a sub-step to it is
    /// the crossing. The state may lie a hair before the surface: a kink misplaced by `δ` costs
    /// `O(δ²)`, and `δ ≤ CROSS_TOL_HIGH · s_full` is checked by a secant estimate. `None` when
    /// that check fails (the bracketing search runs instead).
    #[allow(clippy::too_many_arguments)]
    fn refine_crossing<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        from: Region,
        to: Region,
        s_full: f64,
        guess: f64,
        g0: f64,
        g1: f64,
        f1: &Vector<N>,
    ) -> Option<(f64, Vector<N>)> {
        if !(guess > 0.0 && guess < s_full) {
            return None;
        }
        let scheme = self.config.scheme;
        let evals = scheme.stages() as u64 - 1;
        let t = self.t;
        let mut xg = Vector::<N>::zeros();
        scheme_step(scheme, sys, t, t + guess, &self.x, &self.k1, from, &mut self.w, &mut xg);
        let gg = sys.boundary(&xg, from, to);
        let mut fg = Vector::<N>::zeros();
        sys.rhs(t + guess, &xg, from, &mut fg);
        self.stats.rhs_evals += evals + 1;
        let s1 = if gg > 0.0 {
            let len = s_full - guess;
            guess + len * hermite_root(sys, from, to, &xg, &fg, &self.trial, f1, len, gg, g1)
        } else if gg < 0.0 {
            guess * hermite_root(sys, from, to, &self.x, &self.k1, &xg, &fg, guess, g0, gg)
        } else if gg == 0.0 {
            return Some((guess, xg));
        } else {
            return None;
        };
        if !(s1 > 0.0 && s1 < s_full) {
            return None;
        }
        // From the guess, whose state and slope are exact, the root is `|s1 − guess|` ≈ 1e-3 of
        // a step away: one RK4 step over that (local error ~ its fifth power, ~1e-17) instead
        // of another sub-step of the scheme from the step start.
        let mut xs = Vector::<N>::zeros();
        scheme_step(Scheme::Rk4, sys, t + guess, t + s1, &xg, &fg, from, &mut self.w, &mut xs);
        self.stats.rhs_evals += 3;
        let gs = sys.boundary(&xs, from, to);
        // Secant estimate of the distance from s1 to the root.
        let error = (gs * (s1 - guess) / (gs - gg)).abs();
        (error <= CROSS_TOL_HIGH * s_full).then_some((s1, xs))
    }

    /// The crossing of a trial step by the bracketing search: [`seeded_illinois`] on
    /// `s ↦ boundary(step(x, s))` from the Hermite `guess`, to [`ROOT_TOL`] (RK4) or
    /// [`ROOT_TOL_HIGH`]; `x_past` gets the state at the returned end (past the surface).
    #[allow(clippy::too_many_arguments)]
    fn bracket_crossing<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        from: Region,
        to: Region,
        s_full: f64,
        guess: f64,
        g0: f64,
        g1: f64,
    ) -> f64 {
        self.x_past = self.trial;
        let t = self.t;
        let scheme = self.config.scheme;
        let evals = scheme.stages() as u64 - 1;
        // RK4 keeps its fixed bracket (its results stay bit-identical); the others size it from
        // the recent guess errors.
        let (delta, tol) = match scheme {
            Scheme::Rk4 => (SEED_DELTA, ROOT_TOL),
            _ => ((2.0 * self.seed_error).clamp(1e-9, 0.1), ROOT_TOL_HIGH),
        };
        let (x, k1, w, x_past, stats) =
            (&self.x, &self.k1, &mut self.w, &mut self.x_past, &mut self.stats);
        let mut xs = Vector::<N>::zeros();
        let s = seeded_illinois(
            |s| {
                scheme_step(scheme, sys, t, t + s, x, k1, from, w, &mut xs);
                stats.rhs_evals += evals;
                let g = sys.boundary(&xs, from, to);
                if !(g > 0.0) {
                    *x_past = xs;
                }
                g
            },
            0.0,
            g0,
            s_full,
            g1,
            guess,
            delta * s_full,
            tol * s_full,
        );
        self.seed_error = (0.5 * self.seed_error).max(((s - guess) / s_full).abs());
        s
    }
}

impl<const N: usize> Solver<N> for Rk4<N> {
    fn reset(&mut self, t0: f64, x0: &Vector<N>) {
        self.t = t0;
        self.x = *x0;
        self.region_known = false;
        self.t0 = t0;
        self.h = 0.0;
        self.j = 0;
        self.j_phase = 0;
        self.k1_valid = false;
        self.off_grid = false;
        self.prev_valid = false;
        self.t_out = t0;
        self.t_reported = t0;
        self.stats = SolverStats::default();
        self.stalled = 0;
        self.seed_error = SEED_DELTA;
    }

    fn advance<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        t_end: f64,
        observer: &mut O,
    ) -> Result<(), SolveError> {
        if !(t_end > self.time()) {
            return Ok(());
        }
        self.start(sys)?;
        let h = self.h;
        // A stop this close to a grid point is taken as that grid point.
        let snap = 1e-9 * h;
        let dense = self.config.dense_stops;
        let scheme = self.config.scheme;
        let columns = scheme.columns().len();
        let evals = scheme.stages() as u64 - 1;
        loop {
            if dense && self.prev_valid && t_end <= self.t {
                // The last step passed the stop: interpolate it (or it ended there).
                if t_end >= self.t - snap {
                    self.off_grid = false;
                } else {
                    self.interpolate_stop(sys, t_end);
                }
                return Ok(());
            }
            let next_grid = self.t0 + (self.j + 1) as f64 * h;
            // `reached`: the step ends at the stop. A stop within `snap` of a grid point is that
            // grid point (the trajectory stays on its grid, the same as without the stop).
            let (target, on_grid, reached) = if next_grid < t_end - snap {
                (next_grid, true, false)
            } else if next_grid <= t_end + snap {
                (next_grid, true, true)
            } else if dense {
                (next_grid, true, false)
            } else {
                (t_end, false, true)
            };
            if self.stats.steps >= self.config.max_steps {
                return Err(SolveError::TooManySteps {
                    t: self.time(),
                    max_steps: self.config.max_steps,
                });
            }
            // A whole grid step (from a grid point to the next) takes its forcing from the table;
            // `k1` does whenever the step starts on a grid point (`ensure_k1`), whatever its end.
            let phase = if !self.table.is_empty()
                && on_grid
                && same_time(target, next_grid, h)
                && same_time(self.t, self.t0 + self.j as f64 * h, h)
            {
                Some(self.j_phase * columns)
            } else {
                None
            };
            self.ensure_k1(sys);
            match phase {
                Some(m) => scheme_step_tabulated(
                    scheme,
                    sys,
                    self.t,
                    target,
                    &self.x,
                    &self.k1,
                    self.region,
                    &self.table[m..=m + columns],
                    &mut self.w,
                    &mut self.trial,
                ),
                None => scheme_step(
                    scheme,
                    sys,
                    self.t,
                    target,
                    &self.x,
                    &self.k1,
                    self.region,
                    &mut self.w,
                    &mut self.trial,
                ),
            }
            self.stats.rhs_evals += evals;
            if !super::all_finite(&self.trial) {
                return Err(SolveError::NonFinite { t: self.t });
            }
            let step_region = self.region;
            let mut region_after = step_region;
            let to = sys.region(&self.trial);
            if to != step_region {
                match self.cross(sys, target, to, observer) {
                    Crossing::Handled => continue,
                    Crossing::AcceptThen(r) => region_after = r,
                }
            }
            self.stalled = 0;
            self.stats.steps += 1;
            if on_grid {
                // Only a step that passes the stop is interpolated in (a crossing step always
                // keeps its start: `cross`).
                if dense && target > t_end {
                    self.keep_prev();
                } else {
                    self.prev_valid = false;
                }
                self.t = target;
                self.x = self.trial;
                self.j += 1;
                self.j_phase += 1;
                if self.j_phase == self.n {
                    self.j_phase = 0;
                }
                self.k1_valid = false;
                self.off_grid = false;
                Self::report(observer, &mut self.t_reported, target, &self.x, step_region);
                self.region = region_after;
                if reached {
                    return Ok(());
                }
                if dense && t_end < target {
                    self.interpolate_stop(sys, t_end);
                    return Ok(());
                }
            } else {
                self.x_out = self.trial;
                self.t_out = t_end;
                self.off_grid = true;
                Self::report(observer, &mut self.t_reported, t_end, &self.x_out, step_region);
                if region_after != step_region {
                    // The side step ended exactly on a surface: make the stop a trajectory point.
                    self.t = t_end;
                    self.x = self.x_out;
                    self.off_grid = false;
                    self.k1_valid = false;
                    self.region = region_after;
                }
                return Ok(());
            }
        }
    }

    fn time(&self) -> f64 {
        if self.off_grid {
            self.t_out
        } else {
            self.t
        }
    }

    fn state(&self) -> &Vector<N> {
        if self.off_grid {
            &self.x_out
        } else {
            &self.x
        }
    }

    fn stats(&self) -> SolverStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::{Dp5, Dp5Config, NoObserver};
    use crate::systems::{DeadZoneOscillator, LinearOscillator};

    const LINEAR: LinearOscillator = LinearOscillator { zeta: 0.05, force: 0.5, omega: 1.3 };
    const DEADZONE: DeadZoneOscillator =
        DeadZoneOscillator { zeta: 0.05, b: 1.0, force: 0.1, amplitude: 1.5, omega: 1.3 };

    fn rk4(steps_per_period: u32) -> Rk4<2> {
        Rk4::new(Rk4Config { steps_per_period, ..Rk4Config::default() })
    }

    /// Advances period by period to `periods * T` and returns the final state.
    fn run<S: ForcedSystem<2>, V: Solver<2>>(
        solver: &mut V,
        sys: &S,
        x0: Vector<2>,
        periods: u32,
    ) -> Vector<2> {
        let t_period = sys.period();
        solver.reset(0.0, &x0);
        for k in 1..=periods {
            solver.advance(sys, f64::from(k) * t_period, &mut NoObserver).unwrap();
        }
        *solver.state()
    }

    fn sci(v: &[f64]) -> String {
        v.iter().map(|e| format!("{e:.3e}")).collect::<Vec<_>>().join(", ")
    }

    fn orders(errors: &[f64]) -> Vec<f64> {
        errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
    }

    /// RK4 that evaluates the true piecewise field at every stage, ignoring the kinks.
    fn plain_rk4<S: ForcedSystem<2>>(sys: &S, x0: Vector<2>, steps: u32, t_end: f64) -> Vector<2> {
        let h = t_end / f64::from(steps);
        let f = |t: f64, x: &Vector<2>| {
            let mut dx = Vector::<2>::zeros();
            sys.rhs(t, x, sys.region(x), &mut dx);
            dx
        };
        let mut x = x0;
        for j in 0..steps {
            let t = f64::from(j) * h;
            let k1 = f(t, &x);
            let k2 = f(t + 0.5 * h, &(x + k1 * (0.5 * h)));
            let k3 = f(t + 0.5 * h, &(x + k2 * (0.5 * h)));
            let k4 = f(t + h, &(x + k3 * h));
            x += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        }
        x
    }

    #[test]
    fn rk4_has_order_4_on_the_linear_oscillator() {
        let x0 = LINEAR.steady_state(0.0);
        let exact = LINEAR.steady_state(20.0 * LINEAR.period());
        let errors: Vec<f64> = [32, 64, 128, 256]
            .iter()
            .map(|&n| (run(&mut rk4(n), &LINEAR, x0, 20) - exact).amax())
            .collect();
        let p = orders(&errors);
        eprintln!("rk4 linear errors {} orders {p:.3?}", sci(&errors));
        assert!(p.iter().all(|&q| (q - 4.0).abs() < 0.3), "orders {p:?}");
    }

    fn scheme(scheme: Scheme, steps_per_period: u32) -> Rk4<2> {
        Rk4::new(Rk4Config { steps_per_period, scheme, ..Rk4Config::default() })
    }

    #[test]
    fn higher_schemes_have_their_order_on_the_linear_oscillator() {
        let x0 = LINEAR.steady_state(0.0);
        let exact = LINEAR.steady_state(20.0 * LINEAR.period());
        for (sch, ns) in [(Scheme::Rk6, [12, 24, 48]), (Scheme::Rk8, [8, 16, 32])] {
            let errors: Vec<f64> = ns
                .iter()
                .map(|&n| (run(&mut scheme(sch, n), &LINEAR, x0, 20) - exact).amax())
                .collect();
            let p = orders(&errors);
            eprintln!("{sch:?} linear errors {} orders {p:.3?}", sci(&errors));
            let order = f64::from(sch.order());
            assert!(p.iter().all(|&q| (q - order).abs() < 0.4), "{sch:?} orders {p:?}");
        }
    }

    #[test]
    fn higher_schemes_keep_their_order_across_dead_zone_kinks() {
        // The refined crossing (two sub-steps, the kink placed to ~1e-6 of a step) must not
        // cost the formula its order: a misplaced kink would show as order 2.
        let x0 = Vector::<2>::new(0.0, 0.0);
        let periods = 5;
        let mut reference =
            Dp5::new(Dp5Config { rtol: 1e-13, atol: 1e-15, ..Dp5Config::default() });
        let x_ref = run(&mut reference, &DEADZONE, x0, periods);
        for (sch, ns) in [(Scheme::Rk6, [24, 48, 96]), (Scheme::Rk8, [16, 32, 64])] {
            let mut crossings = Vec::new();
            let errors: Vec<f64> = ns
                .iter()
                .map(|&n| {
                    let mut s = scheme(sch, n);
                    let x = run(&mut s, &DEADZONE, x0, periods);
                    crossings.push(s.stats().crossings);
                    (x - x_ref).amax()
                })
                .collect();
            let p = orders(&errors);
            eprintln!(
                "{sch:?} dead zone errors {} orders {p:.3?} crossings {crossings:?}",
                sci(&errors)
            );
            assert!(crossings.iter().all(|&c| c >= 2 * u64::from(periods)), "{crossings:?}");
            let order = f64::from(sch.order());
            assert!(p.iter().all(|&q| q > order - 1.0), "{sch:?} orders {p:?}");
        }
    }

    #[test]
    fn tableaux_are_consistent() {
        // Row sums equal the nodes; the weights sum to one; every stage's table column is at
        // its node.
        fn check<const S: usize>(tab: &Tableau<S>) {
            let b: f64 = tab.b.iter().sum();
            assert!((b - 1.0).abs() < 1e-14, "weights sum {b}");
            for i in 0..S {
                let row: f64 = tab.a[i].iter().sum();
                assert!((row - tab.c[i]).abs() < 1e-13, "row {i}: {row} vs {}", tab.c[i]);
                let phase = tab.columns.get(tab.col[i]).copied().unwrap_or(1.0);
                assert_eq!(phase, tab.c[i], "stage {i} column");
                assert!(tab.a[i][i..].iter().all(|&a| a == 0.0), "row {i} is not explicit");
            }
        }
        check(&RK6);
        check(&RK8);
        assert_eq!((Scheme::Rk6.stages(), Scheme::Rk8.stages()), (7, 11));
    }

    #[test]
    fn rk4_reproduces_the_linear_steady_state() {
        let x0 = LINEAR.steady_state(0.0);
        let mut s = rk4(256);
        let x = run(&mut s, &LINEAR, x0, 20);
        let err = (x - LINEAR.steady_state(20.0 * LINEAR.period())).amax();
        eprintln!("rk4 256/period linear error {err:.3e}, stats {:?}", s.stats());
        assert!(err <= 1e-8, "{err}");
        assert_eq!(s.stats().steps, 20 * 256);
        assert_eq!(s.stats().rhs_evals, 4 * 20 * 256);
    }

    #[test]
    fn rk4_keeps_order_4_across_dead_zone_kinks() {
        let x0 = Vector::<2>::new(0.0, 0.0);
        let periods = 5;
        let mut reference =
            Dp5::new(Dp5Config { rtol: 1e-13, atol: 1e-15, ..Dp5Config::default() });
        let x_ref = run(&mut reference, &DEADZONE, x0, periods);
        let ns = [64, 128, 256, 512];
        let mut crossings = Vec::new();
        let errors: Vec<f64> = ns
            .iter()
            .map(|&n| {
                let mut s = rk4(n);
                let x = run(&mut s, &DEADZONE, x0, periods);
                crossings.push(s.stats().crossings);
                (x - x_ref).amax()
            })
            .collect();
        let t_end = f64::from(periods) * DEADZONE.period();
        let plain: Vec<f64> = ns
            .iter()
            .map(|&n| (plain_rk4(&DEADZONE, x0, n * periods, t_end) - x_ref).amax())
            .collect();
        let (p, q) = (orders(&errors), orders(&plain));
        eprintln!(
            "rk4 dead zone errors {} orders {p:.3?} crossings {crossings:?}; \
             plain rk4 errors {} orders {q:.3?}; reference stats {:?}",
            sci(&errors),
            sci(&plain),
            reference.stats()
        );
        assert!(crossings.iter().all(|&c| c >= 2 * u64::from(periods)), "{crossings:?}");
        assert!(p.iter().all(|&o| (o - 4.0).abs() < 0.3), "orders {p:?}");
        let q_mean = q.iter().sum::<f64>() / q.len() as f64;
        assert!(q_mean < 3.0, "plain RK4 orders {q:?}");
        assert!(plain[3] > 10.0 * errors[3], "{plain:?} vs {errors:?}");
    }

    #[test]
    fn rk4_stops_exactly_and_the_grid_ignores_the_stops() {
        let sys = DEADZONE;
        let x0 = Vector::<2>::new(0.0, 0.0);
        let span = 10.0 * sys.period();
        // 36 irregular stops in (0, span), then the end.
        let mut seed = 12345u64;
        let mut stops: Vec<f64> = (0..36)
            .map(|_| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64 * span
            })
            .collect();
        stops.sort_by(f64::total_cmp);
        stops.push(span);
        let mut many = rk4(256);
        many.reset(0.0, &x0);
        let mut covered = 0.0;
        let mut last = 0.0;
        let mut contiguous = true;
        let mut obs = |t0: f64, t1: f64, _x: &Vector<2>, _r: Region| {
            contiguous &= t0 == last && t1 >= t0;
            covered += t1 - t0;
            last = t1;
        };
        for &t in &stops {
            many.advance(&sys, t, &mut obs).unwrap();
            assert_eq!(many.time().to_bits(), t.to_bits());
        }
        let mut one = rk4(256);
        one.reset(0.0, &x0);
        one.advance(&sys, span, &mut NoObserver).unwrap();
        let diff = (many.state() - one.state()).amax();
        eprintln!(
            "rk4 37 calls vs 1: diff {diff:.3e}; stats {:?} vs {:?}",
            many.stats(),
            one.stats()
        );
        assert!(diff <= 1e-12, "{diff}");
        assert!(contiguous && (covered - span).abs() < 1e-9 * span, "{covered} vs {span}");
        assert!(one.stats().crossings > 0);
        assert_eq!(one.time().to_bits(), span.to_bits());
    }

    #[test]
    fn rk4_crossing_steps_end_on_the_surface() {
        let sys = DEADZONE;
        let mut s = rk4(128);
        s.reset(0.0, &Vector::<2>::new(0.0, 0.0));
        let mut worst: f64 = 0.0;
        let mut n_on = 0;
        let mut prev = 0;
        let mut obs = |_t0: f64, _t1: f64, x: &Vector<2>, r: Region| {
            // A step of region r ending on |x| = b ends a crossing.
            let d = (x[0].abs() - sys.b).abs();
            if d < 1e-6 {
                worst = worst.max(d);
                n_on += 1;
            }
            assert!((r - prev).abs() <= 1, "region jump {prev} -> {r}");
            prev = r;
        };
        s.advance(&sys, 10.0 * sys.period(), &mut obs).unwrap();
        eprintln!(
            "rk4 crossings {} steps on the surface {n_on}, worst distance {worst:.3e}",
            s.stats().crossings
        );
        assert_eq!(n_on as u64, s.stats().crossings);
        // The crossing time is bracketed to ROOT_TOL · h (3.7e-12 here, |ẋ| ≤ ~1.5): the step
        // ends that close past the surface.
        let bound = 2.0 * ROOT_TOL * sys.period() / 128.0;
        assert!(worst < bound, "{worst} vs {bound}");
    }

    #[test]
    fn rk4_reports_budget_and_bad_period() {
        let mut s =
            Rk4::new(Rk4Config { steps_per_period: 16, max_steps: 10, ..Rk4Config::default() });
        s.reset(0.0, &LINEAR.steady_state(0.0));
        let e = s.advance(&LINEAR, LINEAR.period(), &mut NoObserver).unwrap_err();
        assert!(matches!(e, SolveError::TooManySteps { max_steps: 10, .. }), "{e:?}");
        let mut s = Rk4::new(Rk4Config { steps_per_period: 0, ..Rk4Config::default() });
        s.reset(0.0, &LINEAR.steady_state(0.0));
        let e = s.advance(&LINEAR, 1.0, &mut NoObserver).unwrap_err();
        assert!(matches!(e, SolveError::StepSizeTooSmall { .. }), "{e:?}");
    }

    /// The 12-state face-gear model (dead zone, default parameters, ω_h = 1.22, the P2 target):
    /// RK4 with kink handling against a tight DP5, and the cost of one grid step (printed when
    /// `FACEGEAR_TIMING` is set).
    #[test]
    fn rk4_agrees_with_dp5_on_the_face_gear_model() {
        use crate::model::FaceGear;
        use crate::Params;
        let sys = FaceGear::new(&Params::default(), 1.22).unwrap();
        let x0 = sys.static_equilibrium();
        let periods = 20;
        let t_end = f64::from(periods) * sys.period();
        let mut reference =
            Dp5::new(Dp5Config { rtol: 1e-12, atol: 1e-14, ..Dp5Config::default() });
        reference.reset(0.0, &x0);
        reference.advance(&sys, t_end, &mut NoObserver).unwrap();
        let mut errs = Vec::new();
        for n in [256, 512] {
            let mut s = Rk4::new(Rk4Config { steps_per_period: n, ..Rk4Config::default() });
            s.reset(0.0, &x0);
            s.advance(&sys, t_end, &mut NoObserver).unwrap();
            errs.push((s.state() - reference.state()).amax());
            eprintln!("face gear rk4 {n}/period: stats {:?}", s.stats());
        }
        let scale = reference.state().amax();
        eprintln!(
            "face gear rk4 256, 512 vs dp5 1e-12 after {periods} periods: {} (state scale {scale:.3}); dp5 {:?}",
            sci(&errs),
            reference.stats()
        );
        assert!(errs[0] < 1e-5 * scale && errs[1] < errs[0] / 8.0, "{errs:?}");
        if std::env::var_os("FACEGEAR_TIMING").is_some() {
            let mut s = Rk4::new(Rk4Config::default());
            s.reset(0.0, &x0);
            let start = std::time::Instant::now();
            s.advance(&sys, 400.0 * sys.period(), &mut NoObserver).unwrap();
            let dt = start.elapsed().as_secs_f64();
            eprintln!(
                "face gear rk4 256/period: {:.1} ns per step ({} steps, {} crossings)",
                dt * 1e9 / s.stats().steps as f64,
                s.stats().steps,
                s.stats().crossings
            );
            // The right-hand side alone, for comparison.
            let (mut x, mut dx) = (x0, x0);
            let n = 400_000u32;
            let start = std::time::Instant::now();
            for i in 0..n {
                // Each call depends on the previous one, as RK4's stages do.
                sys.rhs(f64::from(i) * 1e-3 + 1e-30 * dx[11], &x, 1, &mut dx);
                x += dx * 1e-9;
            }
            let dt = start.elapsed().as_secs_f64();
            eprintln!("face gear rhs: {:.1} ns per call ({})", dt * 1e9 / f64::from(n), x[0]);
        }
    }

    use crate::systems::SlidingMode as Sliding;

    #[test]
    fn rk4_makes_progress_in_a_sliding_mode() {
        let mut s: Rk4<1> = Rk4::new(Rk4Config { steps_per_period: 64, ..Rk4Config::default() });
        s.reset(0.0, &Vector::<1>::new(0.5));
        s.advance(&Sliding, 3.0, &mut NoObserver).unwrap();
        let st = s.stats();
        eprintln!("rk4 sliding: x(3) = {:.3e}, {st:?}", s.state()[0]);
        assert_eq!(s.time(), 3.0);
        assert!(s.state()[0].abs() <= 2.0 / 64.0, "{}", s.state()[0]);
        assert!(st.steps < 10 * 3 * 64 && st.crossings > 0, "{st:?}");
    }

    #[test]
    fn rk4_starts_on_the_surface() {
        // On λ = b (region 0 by convention) with the force pushing into contact.
        let sys = DEADZONE;
        let x0 = Vector::<2>::new(sys.b, 0.0);
        let t_end = 2.0 * sys.period();
        let mut s = rk4(512);
        s.reset(0.0, &x0);
        s.advance(&sys, t_end, &mut NoObserver).unwrap();
        let mut r = Dp5::new(Dp5Config { rtol: 1e-12, atol: 1e-14, ..Dp5Config::default() });
        r.reset(0.0, &x0);
        r.advance(&sys, t_end, &mut NoObserver).unwrap();
        let diff = (s.state() - r.state()).amax();
        eprintln!(
            "rk4 from the surface: diff to dp5 {diff:.3e}, {:?} / {:?}",
            s.stats(),
            r.stats()
        );
        assert!(diff < 1e-8 && s.stats().crossings > 0 && r.stats().crossings > 0, "{diff}");
    }

    /// The face gear without its forcing hook: every step evaluates the excitation.
    struct NoTable<'a>(&'a crate::model::FaceGear);

    impl ForcedSystem<12> for NoTable<'_> {
        fn period(&self) -> f64 {
            self.0.period()
        }
        fn region(&self, x: &Vector<12>) -> Region {
            self.0.region(x)
        }
        fn boundary(&self, x: &Vector<12>, from: Region, to: Region) -> f64 {
            self.0.boundary(x, from, to)
        }
        fn neighbour(&self, from: Region, to: Region) -> Region {
            self.0.neighbour(from, to)
        }
        fn rhs(&self, t: f64, x: &Vector<12>, region: Region, dx: &mut Vector<12>) {
            self.0.rhs(t, x, region, dx)
        }
        fn jacobian(
            &self,
            t: f64,
            x: &Vector<12>,
            region: Region,
            jac: &mut crate::system::Matrix<12>,
        ) {
            self.0.jacobian(t, x, region, jac)
        }
    }

    #[test]
    fn tabulated_forcing_matches_evaluated_forcing_to_rounding() {
        let sys = crate::model::FaceGear::new(&crate::Params::default(), 2.05).unwrap();
        let x0 = sys.static_equilibrium();
        for (sch, n) in [(Scheme::Rk4, 256), (Scheme::Rk6, 24), (Scheme::Rk8, 12)] {
            let cfg = Rk4Config { steps_per_period: n, scheme: sch, ..Rk4Config::default() };
            let (mut a, mut b) = (Rk4::<12>::new(cfg), Rk4::<12>::new(cfg));
            let period = sys.period();
            a.reset(0.0, &x0);
            b.reset(0.0, &x0);
            // Off-grid stops in between (the executor's sample times) and 30 periods of a chaotic
            // orbit would amplify any difference beyond rounding; 4 periods keep it at rounding.
            for k in 1..=4u32 {
                for i in 1..=7 {
                    let t = (f64::from(k - 1) + f64::from(i) / 7.0) * period;
                    a.advance(&sys, t, &mut NoObserver).unwrap();
                    b.advance(&NoTable(&sys), t, &mut NoObserver).unwrap();
                }
            }
            assert_eq!(a.table.len(), n as usize * sch.columns().len() + 1);
            assert!(b.table.is_empty());
            let diff = (a.state() - b.state()).amax();
            assert!(diff < 1e-11 * a.state().amax(), "{sch:?}: {diff:e}");
            assert_eq!(a.stats().steps, b.stats().steps, "{sch:?}");
            assert!(a.stats().crossings > 0, "{:?}", a.stats());
        }
    }

    #[test]
    fn max_step_sets_the_steps_per_period_from_the_period() {
        let c = Rk4Config { max_step: Some(0.05), ..Rk4Config::default() };
        let t = |w: f64| 2.0 * std::f64::consts::PI / w;
        // ceil(T / 0.05).
        assert_eq!(c.steps_for(t(0.5)), 252); // 251.3
        assert_eq!(c.steps_for(t(1.0)), 126); // 125.7
        assert_eq!(c.steps_for(t(1.22)), 104); // 103.007
        assert_eq!(c.steps_for(t(2.0)), 63); // 62.8
        assert_eq!(c.steps_for(t(4.0)), 32); // 31.4
                                             // Without max_step: the fixed count; a degenerate period gives 0 (StepSizeTooSmall).
        assert_eq!(Rk4Config::default().steps_for(t(0.5)), 256);
        assert_eq!(c.steps_for(f64::INFINITY), 0);
        assert_eq!(c.steps_for(f64::NAN), 0);
    }

    #[test]
    fn max_step_grid_matches_the_fixed_grid_it_resolves_to() {
        // A max_step run is exactly the fixed-count run with the count it resolves to, table and all.
        let sys = crate::model::FaceGear::new(&crate::Params::default(), 0.8).unwrap();
        let x0 = sys.static_equilibrium();
        let by_step = Rk4Config { max_step: Some(0.05), ..Rk4Config::default() };
        let n = by_step.steps_for(sys.period());
        assert_eq!(n, 158);
        let (mut a, mut b) = (
            Rk4::<12>::new(by_step),
            Rk4::<12>::new(Rk4Config { steps_per_period: n, ..Rk4Config::default() }),
        );
        a.reset(0.0, &x0);
        b.reset(0.0, &x0);
        for k in 1..=20 {
            a.advance(&sys, f64::from(k) * sys.period(), &mut NoObserver).unwrap();
            b.advance(&sys, f64::from(k) * sys.period(), &mut NoObserver).unwrap();
        }
        assert_eq!(a.state(), b.state());
        assert_eq!(a.stats().steps, b.stats().steps);
    }

    /// `g(s) = s - r` style functions with a known root: the seeded search returns the far end
    /// of a bracket no wider than `tol`, with `g ≤ 0` there, in a few calls from a close guess,
    /// and still converges from a poor guess or none.
    #[test]
    fn seeded_search_brackets_the_root_in_few_calls() {
        let root = 0.3141592653589793;
        let g = |s: f64| (root - s) * (1.0 + 3.0 * s * s); // > 0 before the root
        let tol = 1e-10;
        for (guess, max_calls) in
            [(root + 3e-8, 5), (root - 3e-8, 5), (root + 2e-6, 8), (0.9, 40), (f64::NAN, 40)]
        {
            let mut calls = 0;
            let b = seeded_illinois(
                |s| {
                    calls += 1;
                    assert!(s > 0.0 && s < 1.0, "called outside the bracket at {s}");
                    g(s)
                },
                0.0,
                g(0.0),
                1.0,
                g(1.0),
                guess,
                1e-6,
                tol,
            );
            assert!(g(b) <= 0.0 && b - root <= tol && b >= root, "guess {guess}: b = {b}");
            assert!(calls <= max_calls, "guess {guess}: {calls} calls");
        }
        // Plain Illinois on the same bracket, for the record: more calls.
        let mut calls = 0;
        let b = illinois(
            |s| {
                calls += 1;
                g(s)
            },
            0.0,
            g(0.0),
            1.0,
            g(1.0),
            tol,
        );
        assert!(g(b) <= 0.0 && b - root <= tol);
        assert!(calls > 5, "{calls}");
    }

    /// Dense stops: the grid trajectory is the one without stops (bit for bit), the stops are the
    /// Hermite interpolant of the step that passes them, accurate to O(h⁴) against a tight DP5.
    #[test]
    fn dense_stops_interpolate_without_touching_the_grid_trajectory() {
        let sys = crate::model::FaceGear::new(&crate::Params::default(), 1.22).unwrap();
        let x0 = sys.static_equilibrium();
        let period = sys.period();
        let mut stop_errors = Vec::new();
        for n in [100u32, 200] {
            let cfg = Rk4Config { steps_per_period: n, dense_stops: true, ..Rk4Config::default() };
            let (mut dense, mut plain) =
                (Rk4::<12>::new(cfg), Rk4::<12>::new(Rk4Config { dense_stops: false, ..cfg }));
            let mut tight =
                Dp5::<12>::new(Dp5Config { rtol: 1e-12, atol: 1e-14, ..Dp5Config::default() });
            dense.reset(0.0, &x0);
            plain.reset(0.0, &x0);
            tight.reset(0.0, &x0);
            let mut worst: f64 = 0.0;
            let evals_before = |s: &Rk4<12>| s.stats().rhs_evals;
            for k in 1..=10u32 {
                // 64 samples per period: never on a 100- or 200-step grid except at kT.
                for i in 1..64 {
                    let t = (f64::from(k - 1) + f64::from(i) / 64.0) * period;
                    let e0 = evals_before(&dense);
                    dense.advance(&sys, t, &mut NoObserver).unwrap();
                    tight.advance(&sys, t, &mut NoObserver).unwrap();
                    assert!((dense.time() - t).abs() < 1e-12 * t, "{} vs {t}", dense.time());
                    worst = worst.max((dense.state() - tight.state()).amax());
                    // A stop costs at most the steps it passes (4 evaluations each, plus crossings).
                    assert!(evals_before(&dense) - e0 <= 4 * 3 + 40, "stop at {t}");
                }
                let t = f64::from(k) * period;
                dense.advance(&sys, t, &mut NoObserver).unwrap();
                plain.advance(&sys, t, &mut NoObserver).unwrap();
                tight.advance(&sys, t, &mut NoObserver).unwrap();
                assert_eq!(
                    dense.state(),
                    plain.state(),
                    "section {k}: the stops moved the grid trajectory"
                );
            }
            assert_eq!(dense.stats().steps, plain.stats().steps);
            stop_errors.push(worst);
        }
        let ratio = stop_errors[0] / stop_errors[1];
        eprintln!(
            "dense stops: worst error {:.3e} (100 steps) / {:.3e} (200 steps), ratio {ratio:.1}",
            stop_errors[0], stop_errors[1]
        );
        assert!(stop_errors[0] < 1e-5 && ratio > 10.0, "{stop_errors:?}");
    }
}
