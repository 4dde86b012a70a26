//! The step maps of one contact region: for every grid step of a period, the flow
//! `x(s) = Φ(s) x(0) + c(s)` of the region's affine field at the step's Chebyshev–Lobatto
//! nodes, and the Chebyshev rows of every switching surface's event polynomial. Built by
//! Cooper–Verner RK8 on the matrix equation `Y' = J(t) Y + [0 | g(t)]`, with sub-steps short
//! enough to leave the maps at rounding; cached and shared ([`MapCache`]).
//!
//! A table is found again by its key: the grid (steps per period, step, phase of the anchor)
//! and the field sampled at three fixed phases (`J` and `g` to the bit). The linear part is
//! kept apart from the affine part, so that regions and systems with the same `J(t)` (the two
//! contact regions of the dead zone; every half backlash `b` at one `ω_h`) integrate it once.

use std::sync::{Arc, Mutex};

use super::poly::{coefficient_matrix, node_fractions, DEGREE, NODES};
use crate::solver::tableau::RK8;
use crate::system::{ForcedSystem, Matrix, Region, Vector};

/// Longest RK8 sub-step (τ units) of the map integration: 0.05 and 0.02 give maps whose
/// trajectories agree to 1e-13 of the extent over 60 periods at ω_h = 1.22 (measured).
const SUBSTEP: f64 = 0.05;
/// Sub-steps per forcing period at least (the forcing's fifth harmonic sets the scale at
/// high `ω_h`).
const SUBSTEPS_PER_PERIOD: f64 = 64.0;
/// Phases (fractions of the period) the field is sampled at for a table's key.
const PROBE_PHASES: [f64; 3] = [0.123_456_789, 0.414_213_562, 0.732_050_808];
/// Tables of the linear part a cache keeps (least recently used dropped first).
const PHI_CAPACITY: usize = 8;
/// Region tables a cache keeps.
const REGION_CAPACITY: usize = 24;

/// Why a system cannot be propagated by its step maps.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AffineError {
    /// The field is not affine in the state inside a region (e.g. the polynomial backlash).
    #[error("the field of region {region} is not affine in the state")]
    NotAffine {
        /// The region.
        region: Region,
    },
    /// A switching surface is not a hyperplane of the state.
    #[error("the switching surface from region {from} to {to} is not affine in the state")]
    CurvedSurface {
        /// Region left.
        from: Region,
        /// Region headed for.
        to: Region,
    },
    /// The `N`-state field is not `N / B` copies of a `B`-state one (a tangent system).
    #[error("the field is not made of {blocks} equal blocks")]
    NotBlockDiagonal {
        /// Blocks expected.
        blocks: usize,
    },
}

/// The grid a table belongs to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GridKey {
    /// Steps per period.
    pub(crate) n: usize,
    /// Step length.
    pub(crate) h: f64,
    /// Time of grid point 0 modulo the period (0 when the anchor is a period multiple).
    pub(crate) phase: f64,
}

impl GridKey {
    /// Time of fraction `u` of step `k` (`k < n`), modulo the period.
    #[inline]
    fn time(&self, k: usize, u: f64) -> f64 {
        self.phase + (k as f64 + u) * self.h
    }

    fn same(&self, o: &GridKey) -> bool {
        self.n == o.n
            && self.h.to_bits() == o.h.to_bits()
            && self.phase.to_bits() == o.phase.to_bits()
    }
}

/// A switching surface of a region, `w · x + w0 = 0` (positive inside the region), and the
/// Chebyshev rows of its event polynomial on every step: `a_m = rows[m] · x(0) + q[m]`.
#[derive(Debug, Clone)]
pub(crate) struct Surface<const B: usize> {
    /// The region entered across it.
    pub(crate) entered: Region,
    w: Vector<B>,
    pub(crate) w0: f64,
    /// `w` is minus the previous surface's: the polynomial follows from that one's.
    pub(crate) mirror: bool,
    /// Per step: `NODES` rows (`B` entries and the constant), flat.
    rows: Vec<[f64; NODES]>,
    q: Vec<[f64; NODES]>,
}

impl<const B: usize> Surface<B> {
    /// The Chebyshev coefficients of the event function on step `k` from the virtual start
    /// `x0` (`x(s) = Φ(s) x0 + c(s)`).
    #[inline]
    pub(crate) fn coefficients(&self, k: usize, x0: &Vector<B>) -> [f64; NODES] {
        let mut a = self.q[k];
        let rows = &self.rows[k * B..(k + 1) * B];
        for (i, row) in rows.iter().enumerate() {
            let xi = x0[i];
            for (am, r) in a.iter_mut().zip(row) {
                *am += r * xi;
            }
        }
        a
    }
}

/// The linear part of one region's flow on every step: `Φ_k(s_j)`, flat (`k · NODES + j`).
#[derive(Debug)]
pub(crate) struct PhiTable<const B: usize> {
    grid: GridKey,
    /// `J` at the probe phases (block 0).
    probe: Vec<f64>,
    pub(crate) phi: Vec<Matrix<B>>,
}

/// The flow of one region on every step: the shared linear part, the affine part `c_k(s_j)`
/// (flat like `phi`), and the surfaces that leave the region.
#[derive(Debug)]
pub(crate) struct RegionTable<const B: usize> {
    pub(crate) region: Region,
    pub(crate) lin: Arc<PhiTable<B>>,
    /// `g` at the probe phases (block 0).
    probe: Vec<f64>,
    pub(crate) c: Vec<Vector<B>>,
    pub(crate) surfaces: Vec<Surface<B>>,
}

impl<const B: usize> RegionTable<B> {
    /// The map of the whole step `k`: `(Φ_k(h), c_k(h))`.
    #[inline(always)]
    pub(crate) fn end(&self, k: usize) -> (&Matrix<B>, &Vector<B>) {
        let i = k * NODES + DEGREE;
        (&self.lin.phi[i], &self.c[i])
    }

    /// `(Φ_k(s_j), c_k(s_j))` at node `j` of step `k`.
    #[inline(always)]
    pub(crate) fn node(&self, k: usize, j: usize) -> (&Matrix<B>, &Vector<B>) {
        let i = k * NODES + j;
        (&self.lin.phi[i], &self.c[i])
    }

    /// `(Φ_k(s), c_k(s))` at the fraction `u` of step `k`, by barycentric interpolation of the
    /// nodes.
    pub(crate) fn at(&self, nodes: &[f64; NODES], k: usize, u: f64) -> (Matrix<B>, Vector<B>) {
        let l = super::poly::lagrange_weights(nodes, u);
        let mut m = Matrix::<B>::zeros();
        let mut c = Vector::<B>::zeros();
        for (j, lj) in l.iter().enumerate() {
            if *lj != 0.0 {
                let (pj, cj) = (&self.lin.phi[k * NODES + j], &self.c[k * NODES + j]);
                for (mi, pi) in m.as_mut_slice().iter_mut().zip(pj.as_slice()) {
                    *mi += lj * pi;
                }
                for (ci, vi) in c.as_mut_slice().iter_mut().zip(cj.as_slice()) {
                    *ci += lj * vi;
                }
            }
        }
        (m, c)
    }
}

/// Tables shared by the solvers of one thread (a workspace's plain and tangent solver and their
/// clones), across resets and jobs.
#[derive(Debug, Clone, Default)]
pub struct MapCache<const B: usize> {
    inner: Arc<Mutex<CacheInner<B>>>,
}

#[derive(Debug, Default)]
struct CacheInner<const B: usize> {
    phi: Vec<Arc<PhiTable<B>>>,
    regions: Vec<Arc<RegionTable<B>>>,
    /// Tables built (linear parts, region tables), for tests and statistics.
    built: (u64, u64),
}

impl<const B: usize> MapCache<B> {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// Linear parts and region tables built so far through this cache.
    pub fn built(&self) -> (u64, u64) {
        self.inner.lock().map(|c| c.built).unwrap_or_default()
    }

    /// The table of `region` on `grid` for `sys`: found by its key or built.
    pub(crate) fn table<const N: usize, S: ForcedSystem<N>>(
        &self,
        sys: &S,
        grid: GridKey,
        region: Region,
    ) -> Result<Arc<RegionTable<B>>, AffineError> {
        let probe = Probe::take::<N, B, S>(sys, grid, region)?;
        let mut guard = match self.inner.lock() {
            Ok(g) => g,
            Err(poisoned) => poisoned.into_inner(),
        };
        let inner = &mut *guard;
        if let Some(i) = inner.regions.iter().position(|t| {
            t.region == region
                && t.lin.grid.same(&grid)
                && t.lin.probe == probe.jac
                && t.probe == probe.g
        }) {
            let t = inner.regions.remove(i);
            inner.regions.push(t.clone());
            return Ok(t);
        }
        let lin = match inner.phi.iter().position(|p| p.grid.same(&grid) && p.probe == probe.jac) {
            Some(i) => {
                let p = inner.phi.remove(i);
                inner.phi.push(p.clone());
                p
            }
            None => {
                let p = Arc::new(build_phi::<N, B, S>(sys, grid, region, probe.jac.clone())?);
                inner.built.0 += 1;
                push_capped(&mut inner.phi, p.clone(), PHI_CAPACITY);
                p
            }
        };
        let t = Arc::new(build_region(sys, grid, region, lin, probe)?);
        inner.built.1 += 1;
        push_capped(&mut inner.regions, t.clone(), REGION_CAPACITY);
        Ok(t)
    }
}

fn push_capped<T>(v: &mut Vec<T>, t: T, cap: usize) {
    if v.len() >= cap {
        v.remove(0);
    }
    v.push(t);
}

/// Block `i` of an `N`-state vector.
#[inline(always)]
pub(crate) fn block<const N: usize, const B: usize>(z: &Vector<N>, i: usize) -> Vector<B> {
    let mut x = Vector::<B>::zeros();
    x.as_mut_slice().copy_from_slice(&z.as_slice()[i * B..(i + 1) * B]);
    x
}

/// Writes block `i` of an `N`-state vector.
#[inline(always)]
pub(crate) fn set_block<const N: usize, const B: usize>(
    z: &mut Vector<N>,
    i: usize,
    x: &Vector<B>,
) {
    z.as_mut_slice()[i * B..(i + 1) * B].copy_from_slice(x.as_slice());
}

/// `J` (block 0) and `g` of region `region` at time `t`, checked to be `N / B` equal blocks
/// with `g` in block 0 only.
fn field_at<const N: usize, const B: usize, S: ForcedSystem<N>>(
    sys: &S,
    t: f64,
    region: Region,
) -> Result<(Matrix<B>, Vector<B>), AffineError> {
    let zero = Vector::<N>::zeros();
    let mut jac = Matrix::<N>::zeros();
    sys.jacobian(t, &zero, region, &mut jac);
    let mut g = Vector::<N>::zeros();
    sys.rhs(t, &zero, region, &mut g);
    let j0: Matrix<B> = jac.fixed_view::<B, B>(0, 0).into_owned();
    let blocks = N / B;
    if blocks == 1 {
        return Ok((j0, block(&g, 0)));
    }
    for bi in 0..blocks {
        for bj in 0..blocks {
            let v = jac.fixed_view::<B, B>(bi * B, bj * B);
            let ok = if bi == bj { v == j0 } else { v.iter().all(|&e| e == 0.0) };
            if !ok {
                return Err(AffineError::NotBlockDiagonal { blocks });
            }
        }
        if bi > 0 && g.as_slice()[bi * B..(bi + 1) * B].iter().any(|&e| e != 0.0) {
            return Err(AffineError::NotBlockDiagonal { blocks });
        }
    }
    Ok((j0, block(&g, 0)))
}

/// The key of a region's field: `J` and `g` at the probe phases, and the check that the field
/// is affine there (`f(x) = J x + g` at a state away from the origin).
struct Probe {
    jac: Vec<f64>,
    g: Vec<f64>,
}

impl Probe {
    fn take<const N: usize, const B: usize, S: ForcedSystem<N>>(
        sys: &S,
        grid: GridKey,
        region: Region,
    ) -> Result<Probe, AffineError> {
        let period = grid.h * grid.n as f64;
        let mut jac = Vec::with_capacity(PROBE_PHASES.len() * B * B + 1);
        let mut g = Vec::with_capacity(PROBE_PHASES.len() * B);
        jac.push(period);
        for (i, ph) in PROBE_PHASES.iter().enumerate() {
            let t = ph * period;
            let (j0, g0) = field_at::<N, B, S>(sys, t, region)?;
            jac.extend_from_slice(j0.as_slice());
            g.extend_from_slice(g0.as_slice());
            if i == 0 {
                // Affine in the state: f(x) = J x + g at a state of every component.
                let x = Vector::<N>::from_fn(|k, _| 0.37 + 0.11 * k as f64);
                let mut f = Vector::<N>::zeros();
                sys.rhs(t, &x, region, &mut f);
                let f0: Vector<B> = block(&f, 0);
                let lin: Vector<B> = j0 * block::<N, B>(&x, 0) + g0;
                let scale = 1.0 + lin.amax() + (j0 * block::<N, B>(&x, 0)).amax();
                if (f0 - lin).amax() > 1e-12 * scale {
                    return Err(AffineError::NotAffine { region });
                }
            }
        }
        Ok(Probe { jac, g })
    }
}

/// The stage derivatives of one RK8 step of the matrix equation, reused across sub-steps.
struct Rk8Scratch<const B: usize> {
    kp: [Matrix<B>; 11],
    kc: [Vector<B>; 11],
}

impl<const B: usize> Rk8Scratch<B> {
    fn new() -> Box<Self> {
        Box::new(Rk8Scratch { kp: [Matrix::<B>::zeros(); 11], kc: [Vector::<B>::zeros(); 11] })
    }
}

/// One RK8 step over `[t, t + dt]` of `Φ' = J Φ` (when `linear`) and `c' = J c + g`;
/// `varies` is set when `J` at a stage differs from `j_ref`.
#[allow(clippy::too_many_arguments)]
fn rk8_step<const N: usize, const B: usize, S: ForcedSystem<N>>(
    sys: &S,
    region: Region,
    (t, dt): (f64, f64),
    phi: &mut Matrix<B>,
    c: &mut Vector<B>,
    linear: bool,
    w: &mut Rk8Scratch<B>,
    (j_ref, varies): (&Matrix<B>, &mut bool),
) -> Result<(), AffineError> {
    for i in 0..11 {
        let mut yp = *phi;
        let mut yc = *c;
        for (l, a) in RK8.a[i].iter().enumerate().take(i) {
            if *a != 0.0 {
                let f = a * dt;
                if linear {
                    axpy_matrix(&mut yp, f, &w.kp[l]);
                }
                yc.axpy(f, &w.kc[l], 1.0);
            }
        }
        let (j, g) = field_at::<N, B, S>(sys, t + RK8.c[i] * dt, region)?;
        if j != *j_ref {
            *varies = true;
        }
        if linear {
            j.mul_to(&yp, &mut w.kp[i]);
        }
        j.mul_to(&yc, &mut w.kc[i]);
        w.kc[i] += g;
    }
    for (l, b) in RK8.b.iter().enumerate() {
        if *b != 0.0 {
            if linear {
                axpy_matrix(phi, b * dt, &w.kp[l]);
            }
            c.axpy(b * dt, &w.kc[l], 1.0);
        }
    }
    Ok(())
}

/// `y += f x`, entry by entry.
#[inline(always)]
fn axpy_matrix<const B: usize>(y: &mut Matrix<B>, f: f64, x: &Matrix<B>) {
    for (yi, xi) in y.as_mut_slice().iter_mut().zip(x.as_slice()) {
        *yi += f * xi;
    }
}

/// The sub-steps of node interval `j` of step `k`: `(start, length, count)`.
fn substeps(grid: GridKey, k: usize, u: &[f64; NODES], j: usize) -> (f64, f64, usize) {
    let period = grid.h * grid.n as f64;
    let sub = SUBSTEP.min(period / SUBSTEPS_PER_PERIOD);
    let (t0, t1) = (grid.time(k, u[j]), grid.time(k, u[j + 1]));
    let m = ((t1 - t0) / sub).ceil().max(1.0) as usize;
    (t0, (t1 - t0) / m as f64, m)
}

/// Integrates the nodes of one step from `Φ = I`, `c = 0`: `phi_out` and `c_out` when the
/// linear part is not known (`phi_in` `None`), else `c_out` alone. Returns whether `J`
/// differed from `j_ref` at any stage.
#[allow(clippy::too_many_arguments)]
fn integrate_step<const N: usize, const B: usize, S: ForcedSystem<N>>(
    sys: &S,
    grid: GridKey,
    k: usize,
    region: Region,
    phi_out: &mut [Matrix<B>],
    c_out: &mut [Vector<B>],
    linear: bool,
    (w, j_ref): (&mut Rk8Scratch<B>, &Matrix<B>),
) -> Result<bool, AffineError> {
    let u = node_fractions();
    let mut phi = Matrix::<B>::identity();
    let mut c = Vector::<B>::zeros();
    let mut varies = false;
    if linear {
        phi_out[0] = phi;
    }
    c_out[0] = c;
    for j in 0..DEGREE {
        let (t0, dt, m) = substeps(grid, k, &u, j);
        for i in 0..m {
            let span = (t0 + i as f64 * dt, dt);
            rk8_step::<N, B, S>(
                sys,
                region,
                span,
                &mut phi,
                &mut c,
                linear,
                w,
                (j_ref, &mut varies),
            )?;
        }
        if linear {
            phi_out[j + 1] = phi;
        }
        c_out[j + 1] = c;
    }
    Ok(varies)
}

/// True when `J` is `j_ref` at every stage time of step `k` (the step's flow then has the
/// same linear part as any other such step).
fn constant_over_step<const N: usize, const B: usize, S: ForcedSystem<N>>(
    sys: &S,
    grid: GridKey,
    k: usize,
    region: Region,
    j_ref: &Matrix<B>,
) -> bool {
    let u = node_fractions();
    for j in 0..DEGREE {
        let (t0, dt, m) = substeps(grid, k, &u, j);
        for i in 0..m {
            for cl in RK8.c {
                match field_at::<N, B, S>(sys, t0 + (i as f64 + cl) * dt, region) {
                    Ok((jj, _)) if jj == *j_ref => {}
                    _ => return false,
                }
            }
        }
    }
    true
}

/// The linear part of `region` on every step of `grid`. A `J` constant in time (the
/// separated mesh) integrates one step and copies it, after checking `J` at every stage time
/// of the others.
fn build_phi<const N: usize, const B: usize, S: ForcedSystem<N>>(
    sys: &S,
    grid: GridKey,
    region: Region,
    probe: Vec<f64>,
) -> Result<PhiTable<B>, AffineError> {
    let mut phi = vec![Matrix::<B>::identity(); grid.n * NODES];
    let mut c = [Vector::<B>::zeros(); NODES];
    let mut w = Rk8Scratch::new();
    let (j_ref, _) = field_at::<N, B, S>(sys, grid.time(0, 0.0), region)?;
    let mut constant = false;
    for k in 0..grid.n {
        if constant && constant_over_step::<N, B, S>(sys, grid, k, region, &j_ref) {
            phi.copy_within(0..NODES, k * NODES);
            continue;
        }
        let out = &mut phi[k * NODES..(k + 1) * NODES];
        let varies =
            integrate_step::<N, B, S>(sys, grid, k, region, out, &mut c, true, (&mut w, &j_ref))?;
        if k == 0 {
            constant = !varies;
        }
    }
    Ok(PhiTable { grid, probe, phi })
}

/// The affine part and the surfaces of `region` on `grid`, its linear part `lin` given.
fn build_region<const N: usize, const B: usize, S: ForcedSystem<N>>(
    sys: &S,
    grid: GridKey,
    region: Region,
    lin: Arc<PhiTable<B>>,
    probe: Probe,
) -> Result<RegionTable<B>, AffineError> {
    let mut c = vec![Vector::<B>::zeros(); grid.n * NODES];
    let mut unused = [Matrix::<B>::zeros(); NODES];
    let mut w = Rk8Scratch::new();
    let j_ref = Matrix::<B>::zeros();
    for k in 0..grid.n {
        let out = &mut c[k * NODES..(k + 1) * NODES];
        integrate_step::<N, B, S>(sys, grid, k, region, &mut unused, out, false, (&mut w, &j_ref))?;
    }
    let mut surfaces: Vec<Surface<B>> = Vec::new();
    for to in [-1, 0, 1] {
        if to == region {
            continue;
        }
        let Some((w, w0)) = hyperplane::<N, B, S>(sys, region, to)? else { continue };
        if surfaces.iter().any(|s| s.w == w && s.w0 == w0) {
            continue;
        }
        let entered = sys.neighbour(region, to);
        let mut surface = surface_rows(&lin, &c, grid.n, w, w0, entered);
        surface.mirror = surfaces.last().is_some_and(|p| p.w == -w);
        surfaces.push(surface);
    }
    Ok(RegionTable { region, lin, probe: probe.g, c, surfaces })
}

/// The surface from `from` towards `to` as `w · x + w0` (block 0), `None` when the event
/// function is a positive constant (no surface).
fn hyperplane<const N: usize, const B: usize, S: ForcedSystem<N>>(
    sys: &S,
    from: Region,
    to: Region,
) -> Result<Option<(Vector<B>, f64)>, AffineError> {
    let zero = Vector::<N>::zeros();
    let w0 = sys.boundary(&zero, from, to);
    let mut w = Vector::<B>::zeros();
    for i in 0..B {
        let mut e = zero;
        e[i] = 1.0;
        w[i] = sys.boundary(&e, from, to) - w0;
    }
    let x = Vector::<N>::from_fn(|k, _| 1.3 - 0.21 * k as f64);
    let direct = sys.boundary(&x, from, to);
    let lin = w.dot(&block::<N, B>(&x, 0)) + w0;
    if (direct - lin).abs() > 1e-12 * (1.0 + direct.abs() + w.amax() * x.amax()) {
        return Err(AffineError::CurvedSurface { from, to });
    }
    if w.iter().all(|&v| v == 0.0) && w0 > 0.0 {
        return Ok(None);
    }
    Ok(Some((w, w0)))
}

/// The Chebyshev rows of the surface `w · x + w0` on every step.
fn surface_rows<const B: usize>(
    lin: &PhiTable<B>,
    c: &[Vector<B>],
    n: usize,
    w: Vector<B>,
    w0: f64,
    entered: Region,
) -> Surface<B> {
    let cm = coefficient_matrix();
    let mut rows = vec![[0.0; NODES]; n * B];
    let mut q = vec![[0.0; NODES]; n];
    for k in 0..n {
        // Node values of the event function: (wᵀ Φ_j) x0 + (w · c_j + w0).
        let mut row_j = [Vector::<B>::zeros(); NODES];
        let mut q_j = [0.0; NODES];
        for j in 0..NODES {
            row_j[j] = lin.phi[k * NODES + j].tr_mul(&w);
            q_j[j] = w.dot(&c[k * NODES + j]) + w0;
        }
        for m in 0..NODES {
            let mut qm = 0.0;
            for j in 0..NODES {
                qm += cm[m][j] * q_j[j];
                for i in 0..B {
                    rows[k * B + i][m] += cm[m][j] * row_j[j][i];
                }
            }
            q[k][m] = qm;
        }
    }
    Surface { entered, w, w0, mirror: false, rows, q }
}
