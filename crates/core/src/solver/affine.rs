//! Exact piecewise-linear propagation ([`Affine`]): for a field that is affine in the state
//! inside each region (the exact dead zone, docs/model.md Eq. 12: `x' = J_r(τ) x + g_r(τ)`),
//! the flow over one grid step in one region is an affine map, the same every period.
//!
//! The grid is the period-locked one (`t0 + j h`, `h = T / n`, `n` from `max_step` or
//! `steps_per_period`). For every step `k` of a period and every region `r` met, a
//! [`table`] holds the flow `x(s) = Φ_{k,r}(s) x(0) + c_{k,r}(s)` at the step's
//! Chebyshev–Lobatto nodes (degree [`poly::DEGREE`]), computed once (RK8 with short sub-steps,
//! at rounding) and shared through a [`MapCache`] by the plain and the tangent solver, across
//! resets, starts and jobs with the same field (the linear part `Φ` also across the regions
//! and half backlashes that share `J`).
//!
//! A step that stays in its region is one product `Φ(h) x + c(h)` (and `Φ(h) v` for each
//! tangent block). Whether it stays is decided from the event polynomial of every surface of
//! the region, `w · x(s) + w0 = Σ a_m T_m`, whose coefficients are one small product with the
//! step's start state: a lower bound clears most steps at once, the others are searched with a
//! second-derivative bound ([`poly::first_zero`]), so a contact that begins and ends inside
//! one step is found. At a crossing the state is the interpolated map at that time, and the
//! new region's flow continues from it through a *virtual start*, the state at the step's
//! start its map would carry there. Stops between grid points (samples) are the interpolated
//! map of the segment that holds them: exact to the tables' precision, not a cubic. Tangent
//! vectors (the blocks past the first of an `N = K B` state, the [`crate::analysis::lyapunov`]
//! system) move with the same matrices: the dead zone's field is continuous across a
//! surface, so the saltation matrix is the identity and a monodromy matrix is the product of
//! the step matrices.
//!
//! Fields that are not affine (the poly7 mesh) are refused ([`AffineError`]).

// `!(x > 0.0)` and friends are deliberate: they send NaN down the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod poly;
pub mod table;

use std::sync::Arc;

use self::poly::{first_zero, node_fractions, NODES};
use self::table::{block, set_block, GridKey, RegionTable};
pub use self::table::{AffineError, MapCache};
use super::{SolveError, Solver, SolverStats, StepObserver};
use crate::system::{ForcedSystem, Matrix, Region, Vector};

/// Longest grid step the tables' polynomials are sized for (τ units): a longer `max_step`, or
/// too few `steps_per_period`, is raised to it.
pub const MAX_AFFINE_STEP: f64 = 0.5;
/// Fewest grid steps per period: the forcing's harmonics (the fifth of the mesh stiffness)
/// must stay within the step polynomial's reach (4 steps per period at ω_h = 2.05 lose 1e-8 of
/// the extent in 60 periods, 8 stay at 3e-14).
pub const MIN_AFFINE_STEPS: u32 = 7;
/// Most region segments in one step (crossings + 1); past them the step ends in its last
/// region (a trajectory held on a surface).
const MAX_SEGMENTS: usize = 8;
/// Root tolerance of a crossing, as a fraction of the step.
const ROOT_TOL: f64 = 1e-14;

/// Settings of the affine propagation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AffineConfig {
    /// Grid steps per period when `max_step` is `None`.
    pub steps_per_period: u32,
    /// `Some(h)`: the fewest steps per period that keep the step at most `h`.
    pub max_step: Option<f64>,
    /// Step budget since the last reset.
    pub max_steps: u64,
}

impl Default for AffineConfig {
    fn default() -> Self {
        AffineConfig { steps_per_period: 16, max_step: Some(0.4), max_steps: 50_000_000 }
    }
}

impl AffineConfig {
    /// Grid steps per period of length `period`: the count asked for, raised to keep the step
    /// at most [`MAX_AFFINE_STEP`] and the count at least [`MIN_AFFINE_STEPS`].
    pub fn steps_for(&self, period: f64) -> u32 {
        let asked = match self.max_step {
            Some(h) if h > 0.0 => (period / h).ceil(),
            _ => f64::from(self.steps_per_period),
        };
        let n = asked.max((period / MAX_AFFINE_STEP).ceil()).max(f64::from(MIN_AFFINE_STEPS));
        if n.is_finite() && n >= 1.0 && n <= f64::from(u32::MAX) {
            n as u32
        } else {
            0
        }
    }
}

/// The anchored grid.
#[derive(Debug, Clone, Copy)]
struct Grid {
    t0: f64,
    h: f64,
    n: usize,
    period: f64,
    key: GridKey,
}

impl Grid {
    #[inline(always)]
    fn point(&self, j: u64) -> f64 {
        self.t0 + j as f64 * self.h
    }
}

/// One region's piece of a step, up to fraction `u1`: the state `Φ(u) z0 + c(u)`.
#[derive(Debug, Clone, Copy)]
struct Segment<const N: usize> {
    region: Region,
    u1: f64,
    /// The virtual start: the state at the step's start that the region's map carries onto
    /// this segment (block 0 affine, the tangent blocks linear).
    z0: Vector<N>,
}

/// The map of one region from the start of step `k` to the fraction `u` of it, kept for the
/// stops at that phase in later periods.
#[derive(Debug, Clone)]
struct StopMap<const B: usize> {
    table: Arc<RegionTable<B>>,
    u: f64,
    phi: Matrix<B>,
    c: Vector<B>,
}

/// Stop maps kept per grid step (samples per period and regions); stops past them are
/// interpolated from the segment's node states.
const MAX_STOP_MAPS: usize = 48;

/// The step just taken (for stops inside it).
#[derive(Debug, Clone, Copy)]
struct LastStep<const N: usize> {
    t_start: f64,
    k: usize,
    /// Segments in use (0: no step taken since the reset).
    count: usize,
    segs: [Segment<N>; MAX_SEGMENTS],
}

impl<const N: usize> LastStep<N> {
    fn empty() -> Self {
        let seg = Segment { region: 0, u1: 1.0, z0: Vector::zeros() };
        LastStep { t_start: 0.0, k: 0, count: 0, segs: [seg; MAX_SEGMENTS] }
    }
}

/// The exact piecewise-linear propagator of an `N`-state system made of `N / B` blocks: the
/// system itself (`N = B`) or its tangent system (`N = 2B`, [`crate::analysis::lyapunov`]).
/// See the module documentation.
#[derive(Debug, Clone)]
pub struct Affine<const N: usize, const B: usize> {
    config: AffineConfig,
    cache: MapCache<B>,
    nodes: [f64; NODES],
    t: f64,
    x: Vector<N>,
    region: Region,
    grid: Option<Grid>,
    j: u64,
    k: usize,
    /// The tables of regions −1, 0, 1 for the system since the last reset.
    tables: [Option<Arc<RegionTable<B>>>; 3],
    last: LastStep<N>,
    /// Per grid step of the period, the maps of earlier stops.
    stop_maps: Vec<Vec<StopMap<B>>>,
    /// The states at the nodes of one segment of the last step (its index), for stops.
    node_states: Option<(usize, [Vector<N>; NODES])>,
    off_grid: Option<(f64, Vector<N>)>,
    t_reported: f64,
    stats: SolverStats,
}

impl<const N: usize, const B: usize> Affine<N, B> {
    /// A propagator with its own map cache.
    pub fn new(config: AffineConfig) -> Self {
        Self::with_cache(config, MapCache::new())
    }

    /// A propagator whose tables come from (and go to) `cache`: give the plain and the tangent
    /// solver of one thread the same cache.
    pub fn with_cache(config: AffineConfig, cache: MapCache<B>) -> Self {
        assert!(B > 0 && N.is_multiple_of(B), "the state ({N}) must be whole blocks of {B}");
        Affine {
            config,
            cache,
            nodes: node_fractions(),
            t: 0.0,
            x: Vector::zeros(),
            region: 0,
            grid: None,
            j: 0,
            k: 0,
            tables: [None, None, None],
            last: LastStep::empty(),
            node_states: None,
            stop_maps: Vec::new(),
            off_grid: None,
            t_reported: 0.0,
            stats: SolverStats::default(),
        }
    }

    /// The settings.
    pub fn config(&self) -> &AffineConfig {
        &self.config
    }

    /// The map cache.
    pub fn cache(&self) -> &MapCache<B> {
        &self.cache
    }

    /// Grid steps per period of the current grid.
    pub fn steps_per_period(&self) -> Option<u32> {
        self.grid.map(|g| g.n as u32)
    }

    /// Region the solver propagates next.
    pub fn region(&self) -> Region {
        self.region
    }

    fn start<S: ForcedSystem<N>>(&mut self, sys: &S) -> Result<Grid, SolveError> {
        let period = sys.period();
        if let Some(g) = self.grid.filter(|g| g.period == period) {
            return Ok(g);
        }
        let n = self.config.steps_for(period);
        let h = period / f64::from(n);
        if n == 0 || !(h.is_finite() && h > 0.0) || self.t + h == self.t {
            return Err(SolveError::StepSizeTooSmall { t: self.t, h });
        }
        let m = (self.t / period).round();
        let mut phase = self.t - m * period;
        if phase.abs() <= 1e-9 * h {
            phase = 0.0;
        }
        let key = GridKey { n: n as usize, h, phase };
        self.grid = Some(Grid { t0: self.t, h, n: n as usize, period, key });
        self.j = 0;
        self.k = 0;
        self.tables = [None, None, None];
        if self.stop_maps.len() != n as usize {
            self.stop_maps = vec![Vec::new(); n as usize];
        }
        self.region = sys.region(&self.x);
        Ok(self.grid.expect("just set"))
    }

    /// The table of region `r`.
    #[inline]
    fn table<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        key: GridKey,
        r: Region,
    ) -> Result<Arc<RegionTable<B>>, SolveError> {
        let idx = match r {
            -1 => 0,
            0 => 1,
            1 => 2,
            _ => return Err(SolveError::Affine(AffineError::NotAffine { region: r })),
        };
        if let Some(t) = &self.tables[idx] {
            return Ok(t.clone());
        }
        let t = self.cache.table(sys, key, r).map_err(SolveError::Affine)?;
        self.tables[idx] = Some(t.clone());
        Ok(t)
    }

    /// The first crossing of a surface of `table` after fraction `u0` of step `k` from the
    /// virtual start `x0` (block 0): its fraction and the region entered.
    #[inline]
    fn next_crossing(
        table: &RegionTable<B>,
        k: usize,
        u0: f64,
        x0: &Vector<B>,
    ) -> Option<(f64, Region)> {
        let mut hit: Option<(f64, Region)> = None;
        let mut prev: Option<([f64; NODES], f64)> = None;
        for s in &table.surfaces {
            let a = match (prev, s.mirror) {
                // `w = −w_prev`: the polynomial is `w0 + w0_prev − p_prev`.
                (Some((pa, pw0)), true) => {
                    let mut a = pa.map(|v| -v);
                    a[0] += pw0 + s.w0;
                    a
                }
                _ => s.coefficients(k, x0),
            };
            prev = Some((a, s.w0));
            if let Some(u) = first_zero(&a, u0, ROOT_TOL) {
                if hit.is_none_or(|(h, _)| u < h) {
                    hit = Some((u, s.entered));
                }
            }
        }
        hit
    }

    /// One whole grid step from the current grid point, its segments reported to `observer`.
    fn step<S: ForcedSystem<N>, O: StepObserver<N>>(
        &mut self,
        sys: &S,
        grid: Grid,
        observer: &mut O,
    ) -> Result<(), SolveError> {
        let k = self.k;
        let t_a = grid.point(self.j);
        let t_b = grid.point(self.j + 1);
        let mut region = self.region;
        let mut z0 = self.x;
        let mut u0 = 0.0;
        let mut table = self.table(sys, grid.key, region)?;
        self.last.t_start = t_a;
        self.last.k = k;
        self.last.count = 0;
        self.node_states = None;
        for i in 0..MAX_SEGMENTS {
            let x0: Vector<B> = block(&z0, 0);
            let hit =
                if i + 1 < MAX_SEGMENTS { Self::next_crossing(&table, k, u0, &x0) } else { None };
            self.last.count = i + 1;
            match hit {
                None => {
                    self.last.segs[i] = Segment { region, u1: 1.0, z0 };
                    let (a, c) = table.end(k);
                    let x1 = apply(a, c, &z0);
                    if !super::all_finite(&x1) {
                        return Err(SolveError::NonFinite { t: t_a });
                    }
                    self.x = x1;
                    report(observer, &mut self.t_reported, t_b, &x1, region);
                    break;
                }
                Some((u, entered)) => {
                    self.last.segs[i] = Segment { region, u1: u, z0 };
                    let (m, c) = table.at(&self.nodes, k, u);
                    let x_star = apply(&m, &c, &z0);
                    if !super::all_finite(&x_star) {
                        return Err(SolveError::NonFinite { t: t_a });
                    }
                    let tc = t_a + u * grid.h;
                    report(observer, &mut self.t_reported, tc.min(t_b), &x_star, region);
                    self.stats.crossings += 1;
                    table = self.table(sys, grid.key, entered)?;
                    let (m2, c2) = table.at(&self.nodes, k, u);
                    z0 = virtual_start(&m2, &c2, &x_star).ok_or(SolveError::NonFinite { t: tc })?;
                    region = entered;
                    u0 = u;
                }
            }
        }
        self.region = region;
        self.t = t_b;
        self.j += 1;
        self.k += 1;
        if self.k == grid.n {
            self.k = 0;
        }
        self.stats.steps += 1;
        Ok(())
    }

    /// The state at `t` inside the last step (its interpolated map).
    fn stop_in_last<S: ForcedSystem<N>>(
        &mut self,
        sys: &S,
        grid: Grid,
        t: f64,
    ) -> Result<(), SolveError> {
        let last = &self.last;
        if last.count == 0 {
            return Ok(());
        }
        let u = ((t - last.t_start) / grid.h).clamp(0.0, 1.0);
        let segs = &last.segs[..last.count];
        let i = segs.iter().position(|s| u <= s.u1).unwrap_or(last.count - 1);
        let (seg, k) = (segs[i], last.k);
        let table = self.table(sys, grid.key, seg.region)?;
        // A stop at the phase of an earlier one (within the rounding of the times) reuses
        // that stop's map: one product per stop.
        let tol = (4.0 * f64::EPSILON * t.abs() / grid.h).max(1e-14);
        let maps = &mut self.stop_maps[k];
        if let Some(m) =
            maps.iter().find(|m| (m.u - u).abs() <= tol && Arc::ptr_eq(&m.table, &table))
        {
            self.off_grid = Some((t, apply(&m.phi, &m.c, &seg.z0)));
            return Ok(());
        }
        if maps.len() >= MAX_STOP_MAPS {
            // Maps of other systems' tables go first.
            maps.retain(|m| Arc::ptr_eq(&m.table, &table));
        }
        if maps.len() < MAX_STOP_MAPS {
            let (phi, c) = table.at(&self.nodes, k, u);
            self.off_grid = Some((t, apply(&phi, &c, &seg.z0)));
            maps.push(StopMap { table, u, phi, c });
            return Ok(());
        }
        if self.node_states.as_ref().is_none_or(|(si, _)| *si != i) {
            // The segment's states at the nodes, once for all the stops in it.
            let mut xs = [Vector::<N>::zeros(); NODES];
            for (j, xj) in xs.iter_mut().enumerate() {
                let (m, c) = table.node(k, j);
                *xj = apply(m, c, &seg.z0);
            }
            self.node_states = Some((i, xs));
        }
        if let Some((_, xs)) = &self.node_states {
            let l = poly::lagrange_weights(&self.nodes, u);
            let mut x = Vector::<N>::zeros();
            for (lj, xj) in l.iter().zip(xs) {
                x += xj * *lj;
            }
            self.off_grid = Some((t, x));
        }
        Ok(())
    }
}

/// `Φ z0 + c` on block 0, `Φ z0` on the others.
#[inline(always)]
fn apply<const N: usize, const B: usize>(
    m: &Matrix<B>,
    c: &Vector<B>,
    z0: &Vector<N>,
) -> Vector<N> {
    let mut out = Vector::<N>::zeros();
    for bi in 0..N / B {
        let x: Vector<B> = block(z0, bi);
        let mut y = m * x;
        if bi == 0 {
            y += c;
        }
        set_block(&mut out, bi, &y);
    }
    out
}

/// The virtual start `z0` with `Φ z0 + c = z` (block 0) and `Φ z0 = z` (the others), by
/// Gaussian elimination with partial pivoting on the stack (`None` when `Φ` is singular).
fn virtual_start<const N: usize, const B: usize>(
    m: &Matrix<B>,
    c: &Vector<B>,
    z: &Vector<N>,
) -> Option<Vector<N>> {
    let mut a = *m;
    let mut rhs = *z;
    for i in 0..B {
        rhs[i] -= c[i];
    }
    let blocks = N / B;
    for col in 0..B {
        let (p, big) = (col..B).map(|r| (r, a[(r, col)].abs())).fold((col, -1.0), |best, e| {
            if e.1 > best.1 {
                e
            } else {
                best
            }
        });
        if !(big > 0.0) {
            return None;
        }
        if p != col {
            a.swap_rows(p, col);
            for bi in 0..blocks {
                rhs.swap_rows(bi * B + p, bi * B + col);
            }
        }
        let d = a[(col, col)];
        for r in col + 1..B {
            let f = a[(r, col)] / d;
            if f != 0.0 {
                for cc in col..B {
                    a[(r, cc)] -= f * a[(col, cc)];
                }
                for bi in 0..blocks {
                    rhs[bi * B + r] -= f * rhs[bi * B + col];
                }
            }
        }
    }
    for bi in 0..blocks {
        for r in (0..B).rev() {
            let mut v = rhs[bi * B + r];
            for cc in r + 1..B {
                v -= a[(r, cc)] * rhs[bi * B + cc];
            }
            rhs[bi * B + r] = v / a[(r, r)];
        }
    }
    Some(rhs)
}

#[inline]
fn report<const N: usize, O: StepObserver<N>>(
    obs: &mut O,
    t_reported: &mut f64,
    t1: f64,
    x1: &Vector<N>,
    r: Region,
) {
    obs.on_step(t_reported.min(t1), t1, x1, r);
    *t_reported = t_reported.max(t1);
}

impl<const N: usize, const B: usize> Solver<N> for Affine<N, B> {
    fn reset(&mut self, t0: f64, x0: &Vector<N>) {
        self.t = t0;
        self.x = *x0;
        self.grid = None;
        self.j = 0;
        self.k = 0;
        self.tables = [None, None, None];
        self.last.count = 0;
        self.node_states = None;
        self.off_grid = None;
        self.t_reported = t0;
        self.stats = SolverStats::default();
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
        let grid = self.start(sys)?;
        let snap = 1e-9 * grid.h;
        loop {
            if self.last.count > 0 && t_end <= self.t {
                // The last step passed the stop (or ended on it).
                self.off_grid = None;
                if t_end < self.t - snap {
                    self.stop_in_last(sys, grid, t_end)?;
                }
                return Ok(());
            }
            if self.stats.steps >= self.config.max_steps {
                return Err(SolveError::TooManySteps {
                    t: self.time(),
                    max_steps: self.config.max_steps,
                });
            }
            self.off_grid = None;
            self.step(sys, grid, observer)?;
            if (self.t - t_end).abs() <= snap {
                return Ok(());
            }
        }
    }

    fn time(&self) -> f64 {
        match &self.off_grid {
            Some((t, _)) => *t,
            None => self.t,
        }
    }

    fn state(&self) -> &Vector<N> {
        match &self.off_grid {
            Some((_, x)) => x,
            None => &self.x,
        }
    }

    fn stats(&self) -> SolverStats {
        self.stats
    }
}

#[cfg(test)]
#[path = "affine_tests.rs"]
mod tests;
