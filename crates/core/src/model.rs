//! The non-orthogonal face-gear pair: the dimensionless 6-DOF, 12-state system of docs/model.md
//! ("Dimensionless 6-DOF system (Eq. 12, corrected and verified)", explicit form), its analytic
//! Jacobian, the static equilibrium it starts from, and the backlash models (exact dead zone,
//! the constrained 7th-order polynomial fit).

use crate::params::{BacklashModel, ParamError, Params};
use crate::system::{ForcedSystem, Forcing, Matrix, Region, Vector};
use crate::systems::{deadzone_boundary, deadzone_excursion, deadzone_neighbour, deadzone_region};

/// The 12-state vector `[y1, z1, y2, z2, x2, lam, dy1, dz1, dy2, dz2, dx2, dlam]`.
pub type State = Vector<12>;

/// State names in state-vector order (docs/reference/datasets.md: `lam`, never `lambda`).
pub const STATE_NAMES: [&str; 12] =
    ["y1", "z1", "y2", "z2", "x2", "lam", "dy1", "dz1", "dy2", "dz2", "dx2", "dlam"];

/// Index of λ in the state vector.
pub const LAM: usize = 5;
/// Index of λ' in the state vector.
pub const DLAM: usize = 11;

/// Most transmission-error harmonics the model holds (fixed-size storage for the hot loop).
pub const MAX_ERROR_HARMONICS: usize = 8;

/// A trajectory beyond this magnitude in any state (λ units: 10 µm each by default) is diverged.
pub const DIVERGENCE_BOUND: f64 = 1e4;

/// Largest |λ| at which [`FaceGear::fastest_rate`] samples a poly7 mesh's slope.
const POLY_RATE_REACH: f64 = 10.0;

/// Why a model could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A parameter is out of range.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// The forcing frequency is not a positive finite number.
    #[error("omega must be a finite number > 0, got {omega}")]
    Omega {
        /// The offending frequency.
        omega: f64,
    },
    /// More transmission-error harmonics than the model holds.
    #[error("e_bar has {count} harmonics; at most {max} are supported")]
    TooManyHarmonics {
        /// Number given.
        count: usize,
        /// Maximum.
        max: usize,
    },
    /// The constrained polynomial fit failed.
    #[error("poly7 backlash fit failed: {reason}")]
    PolyFit {
        /// What went wrong.
        reason: String,
    },
}

/// The mesh-force nonlinearity `g(λ)` in λ units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mesh {
    /// `g(λ) = λ` (zero backlash, or `b = 0` with the dead zone).
    Linear,
    /// The dead zone of half width `b` (three regions: −1, 0, 1).
    DeadZone {
        /// Half width b̄.
        b: f64,
    },
    /// `g_p(λ) = a1 λ + a3 λ³ + a5 λ⁵ + a7 λ⁷`.
    Poly7 {
        /// `[a1, a3, a5, a7]`.
        coeffs: [f64; 4],
    },
}

impl Mesh {
    /// `g(λ)` evaluated with the smooth field of `region`, and its derivative.
    #[inline(always)]
    pub fn eval(&self, lam: f64, region: Region) -> (f64, f64) {
        match *self {
            Mesh::Linear => (lam, 1.0),
            Mesh::DeadZone { b } => match region {
                1 => (lam - b, 1.0),
                -1 => (lam + b, 1.0),
                _ => (0.0, 0.0),
            },
            Mesh::Poly7 { coeffs: [a1, a3, a5, a7] } => {
                let l2 = lam * lam;
                let g = lam * (a1 + l2 * (a3 + l2 * (a5 + l2 * a7)));
                let dg = a1 + l2 * (3.0 * a3 + l2 * (5.0 * a5 + l2 * 7.0 * a7));
                (g, dg)
            }
        }
    }

    /// The λ where `g(λ) = load` (the static mesh deflection under mean load `load` ≥ 0).
    pub fn static_deflection(&self, load: f64) -> f64 {
        match *self {
            Mesh::Linear => load,
            Mesh::DeadZone { b } => {
                if load > 0.0 {
                    b + load
                } else if load < 0.0 {
                    -b + load
                } else {
                    0.0
                }
            }
            Mesh::Poly7 { .. } => {
                // g_p is odd and non-decreasing (constrained fit): bracket and bisect.
                let sign = if load < 0.0 { -1.0 } else { 1.0 };
                let target = load.abs();
                let mut hi = 1.0;
                let mut guard = 0;
                while self.eval(hi, 0).0 < target && guard < 200 {
                    hi *= 2.0;
                    guard += 1;
                }
                let mut lo = 0.0;
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    if self.eval(mid, 0).0 < target {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                sign * 0.5 * (lo + hi)
            }
        }
    }
}

/// The face-gear pair at one forcing frequency ω_h: a [`ForcedSystem<12>`] with period
/// `T = 2π/ω_h`. Coefficients are resolved once in [`FaceGear::new`]; the RHS allocates nothing.
#[derive(Debug, Clone)]
pub struct FaceGear {
    omega: f64,
    period: f64,
    mesh: Mesh,
    /// Support stiffnesses κ_s, s = y1, z1, y2, z2, x2.
    kappa: [f64; 5],
    /// Support damping 2 ζ_s.
    two_zeta: [f64; 5],
    /// Coupling of the mesh force into each support: a_s = −(2ζ_s s' + κ_s s) − c_s G.
    couple: [f64; 5],
    /// Weight of each support acceleration in λ'' (explicit form of Eq. 12).
    weight: [f64; 5],
    /// Total coefficient of G in λ'': c_rot + μ1 + μ2.
    g_total: f64,
    two_zeta_m: f64,
    /// Stiffness harmonics ε_i cos θk_i, ε_i sin θk_i.
    k_cos: [f64; 5],
    k_sin: [f64; 5],
    /// Error-force harmonics: −fe(τ) = ω² Σ i² ē_i cos(i ω τ + θe_i), stored pre-multiplied.
    e_cos: [f64; MAX_ERROR_HARMONICS],
    e_sin: [f64; MAX_ERROR_HARMONICS],
    e_count: usize,
    f1m: f64,
    f1v_cos: f64,
    f1v_sin: f64,
    c_rot: f64,
    /// [`FaceGear::fastest_rate`], computed on first use: a period-locked solver asks for it at
    /// every reset (a job resets its solvers a dozen times and more), and it takes two 12 × 12
    /// eigenvalue problems.
    fastest: std::sync::OnceLock<f64>,
    /// Bounds of κ(τ) over τ, `1 ∓ Σ |ε_i|` widened by 1e-9 of the sum (rounding of the
    /// harmonic recurrence): [`ForcedSystem::mesh_force_bound`].
    kappa_lo: f64,
    kappa_hi: f64,
}

impl FaceGear {
    /// Builds the model for `params` at forcing frequency `omega` (ω_h), checking both.
    pub fn new(params: &Params, omega: f64) -> Result<Self, ModelError> {
        params.validate()?;
        if !(omega.is_finite() && omega > 0.0) {
            return Err(ModelError::Omega { omega });
        }
        if params.e_bar.len() > MAX_ERROR_HARMONICS {
            return Err(ModelError::TooManyHarmonics {
                count: params.e_bar.len(),
                max: MAX_ERROR_HARMONICS,
            });
        }
        let alpha = params.alpha();
        let delta = params.delta();
        let (p1, p2) = (alpha.sin(), alpha.cos());
        let (p3, p4) = (delta.cos(), delta.sin());
        let c_rot = p2 * params.rot_coupling.torque_arm(alpha);
        let (mu1, mu2) = (params.mu1, params.mu2);
        let mesh = match params.backlash {
            BacklashModel::DeadZone if params.b == 0.0 => Mesh::Linear,
            BacklashModel::DeadZone => Mesh::DeadZone { b: params.b },
            BacklashModel::Poly7 => Mesh::Poly7 {
                coeffs: match params.poly_coeffs {
                    Some(c) => c,
                    None => fit_poly7(params.b, params.poly_range)?.coeffs,
                },
            },
        };
        let mut k_cos = [0.0; 5];
        let mut k_sin = [0.0; 5];
        for i in 0..5 {
            k_cos[i] = params.eps[i] * params.theta_k[i].cos();
            k_sin[i] = params.eps[i] * params.theta_k[i].sin();
        }
        let mut e_cos = [0.0; MAX_ERROR_HARMONICS];
        let mut e_sin = [0.0; MAX_ERROR_HARMONICS];
        for (i, (e, th)) in params.e_bar.iter().zip(&params.theta_e).enumerate() {
            let n = (i + 1) as f64;
            let amp = omega * omega * n * n * e;
            e_cos[i] = amp * th.cos();
            e_sin[i] = amp * th.sin();
        }
        let spread: f64 = (0..5).map(|i| k_cos[i].hypot(k_sin[i])).sum::<f64>() * (1.0 + 1e-9);
        Ok(FaceGear {
            omega,
            period: 2.0 * std::f64::consts::PI / omega,
            mesh,
            kappa: [
                params.kappa_y1,
                params.kappa_z1,
                params.kappa_y2,
                params.kappa_z2,
                params.kappa_x2,
            ],
            two_zeta: [
                2.0 * params.zeta_y1,
                2.0 * params.zeta_z1,
                2.0 * params.zeta_y2,
                2.0 * params.zeta_z2,
                2.0 * params.zeta_x2,
            ],
            couple: [p2 * mu1, p1 * mu1, -p2 * mu2, -p1 * p4 * mu2, -p1 * p3 * mu2],
            weight: [p2, p1, -p2, -p1 * p4, -p1 * p3],
            g_total: c_rot + mu1 + mu2,
            two_zeta_m: 2.0 * params.zeta_m,
            k_cos,
            k_sin,
            e_cos,
            e_sin,
            e_count: params.e_bar.len(),
            f1m: params.f1m,
            f1v_cos: params.f1v_amp * params.f1v_phase.cos(),
            f1v_sin: params.f1v_amp * params.f1v_phase.sin(),
            c_rot,
            fastest: std::sync::OnceLock::new(),
            kappa_lo: 1.0 - spread,
            kappa_hi: 1.0 + spread,
        })
    }

    /// The forcing frequency ω_h.
    pub fn omega(&self) -> f64 {
        self.omega
    }

    /// The mesh nonlinearity in use.
    pub fn mesh(&self) -> Mesh {
        self.mesh
    }

    /// Half backlash b̄ of the dead zone (0 for a linear or polynomial mesh).
    pub fn clearance(&self) -> Option<f64> {
        match self.mesh {
            Mesh::DeadZone { b } => Some(b),
            _ => None,
        }
    }

    /// The length coexisting attractors are told apart against ([`crate::attractors`]): the
    /// larger of the half backlash `b` and the static mesh deflection `|λ_s|`.
    pub fn attractor_scale(&self, b: f64) -> f64 {
        b.abs().max(self.static_equilibrium()[LAM].abs())
    }

    /// The box seeded starts are drawn from (docs/guide/attractors.md), as centre and
    /// half-widths: centred on the static equilibrium; λ within `±` [`Self::attractor_scale`],
    /// each support coordinate within `±` its static deflection, and every velocity within `±`
    /// ω_h times its coordinate's half-width (a harmonic motion of that amplitude at the mesh
    /// frequency).
    pub fn start_box(&self, b: f64) -> (State, State) {
        let centre = self.static_equilibrium();
        let mut half = State::zeros();
        for s in 0..5 {
            half[s] = centre[s].abs();
        }
        half[LAM] = self.attractor_scale(b);
        for s in 0..6 {
            half[6 + s] = self.omega * half[s];
        }
        (centre, half)
    }

    /// The mean static equilibrium of docs/model.md ("Initial condition used everywhere"):
    /// G = f1m/c_rot, λ = g⁻¹(G), each support displaced by its share of G, velocities 0.
    pub fn static_equilibrium(&self) -> State {
        let g = self.f1m / self.c_rot;
        let mut x = State::zeros();
        for s in 0..5 {
            x[s] = -self.couple[s] * g / self.kappa[s];
        }
        x[LAM] = self.mesh.static_deflection(g);
        x
    }

    /// The Jacobian of Eq. 12 with the mesh stiffness slope `g_lam = κ(τ) g'(λ)` given (the
    /// field is linear in the state but for `g`).
    fn linear_jacobian(&self, g_lam: f64, jac: &mut Matrix<12>) {
        let g_dlam = self.two_zeta_m;
        jac.fill(0.0);
        for s in 0..5 {
            jac[(s, 6 + s)] = 1.0;
            jac[(6 + s, s)] = -self.kappa[s];
            jac[(6 + s, 6 + s)] = -self.two_zeta[s];
            jac[(6 + s, LAM)] = -self.couple[s] * g_lam;
            jac[(6 + s, DLAM)] = -self.couple[s] * g_dlam;
            jac[(DLAM, s)] = -self.weight[s] * self.kappa[s];
            jac[(DLAM, 6 + s)] = -self.weight[s] * self.two_zeta[s];
        }
        jac[(LAM, DLAM)] = 1.0;
        jac[(DLAM, LAM)] = -self.g_total * g_lam;
        jac[(DLAM, DLAM)] = -self.g_total * g_dlam;
    }

    /// The fastest natural rate of the model, an upper estimate of the largest eigenvalue
    /// modulus of the linearised Eq. 12: the mesh at its stiffest (the largest `κ(τ)` of 64
    /// phases times the largest `g'(λ)` on `|λ| ≤ |λ_static| + 2`, which holds the motion of the
    /// default pair) with the supports. The largest eigenvalue grows with the mesh slope, so
    /// one eigen-decomposition there (and one without the mesh) bounds it over the period.
    pub fn fastest_rate(&self) -> f64 {
        let n_phase = 64u32;
        let mut kappa_max: f64 = 0.0;
        for i in 0..n_phase {
            let t = self.period * f64::from(i) / f64::from(n_phase);
            kappa_max = kappa_max.max(self.excitation(t).0.abs());
        }
        let slope_max = match self.mesh {
            Mesh::Linear | Mesh::DeadZone { .. } => 1.0,
            Mesh::Poly7 { .. } => {
                // The polynomial grows like λ⁷ outside its fit range: sample it no further than
                // POLY_RATE_REACH (above the default fit range 6.8), or a set without a static
                // equilibrium would ask for an absurd step count instead of diverging quickly.
                let reach = (self.static_equilibrium()[LAM].abs() + 2.0).min(POLY_RATE_REACH);
                (0..=64)
                    .map(|i| self.mesh.eval(reach * (f64::from(i) / 64.0), 0).1.abs())
                    .fold(0.0, f64::max)
            }
        };
        let mut jac = Matrix::<12>::zeros();
        let mut rate: f64 = 0.0;
        for g_lam in [0.0, kappa_max * slope_max] {
            self.linear_jacobian(g_lam, &mut jac);
            for e in jac.complex_eigenvalues().iter() {
                rate = rate.max(e.norm());
            }
        }
        rate
    }

    /// Mesh stiffness κ(τ) and the explicit forcing F(τ) = f1m + f1v(τ) − fe(τ) of λ''.
    #[inline(always)]
    fn excitation(&self, t: f64) -> (f64, f64) {
        let (s1, c1) = (self.omega * t).sin_cos();
        // cos(i w t + th) = cos(iwt) cos th - sin(iwt) sin th, by the harmonic recurrence.
        let (mut c, mut s) = (c1, s1);
        let mut kappa = 1.0;
        let mut force = self.f1m + self.f1v_cos * c1 - self.f1v_sin * s1;
        let n = self.e_count.max(5);
        for i in 0..n {
            if i < 5 {
                kappa += self.k_cos[i] * c - self.k_sin[i] * s;
            }
            if i < self.e_count {
                force += self.e_cos[i] * c - self.e_sin[i] * s;
            }
            let cn = c * c1 - s * s1;
            s = s * c1 + c * s1;
            c = cn;
        }
        (kappa, force)
    }

    /// The explicit form of docs/model.md Eq. 12 with the excitation given: support accelerations,
    /// then λ''.
    #[inline(always)]
    fn field(&self, kappa_t: f64, force: f64, x: &State, region: Region, dx: &mut State) {
        let (g, _) = self.mesh.eval(x[LAM], region);
        let mesh_force = self.two_zeta_m * x[DLAM] + kappa_t * g;
        let mut lam_acc = force - self.g_total * mesh_force;
        for s in 0..5 {
            let spring = self.two_zeta[s] * x[6 + s] + self.kappa[s] * x[s];
            dx[s] = x[6 + s];
            dx[6 + s] = -spring - self.couple[s] * mesh_force;
            lam_acc -= self.weight[s] * spring;
        }
        dx[LAM] = x[DLAM];
        dx[DLAM] = lam_acc;
    }
}

impl ForcedSystem<12> for FaceGear {
    fn period(&self) -> f64 {
        self.period
    }

    #[inline]
    fn region(&self, x: &State) -> Region {
        match self.mesh {
            Mesh::DeadZone { b } => deadzone_region(x[LAM], b),
            _ => 0,
        }
    }

    #[inline]
    fn boundary(&self, x: &State, from: Region, to: Region) -> f64 {
        match self.mesh {
            Mesh::DeadZone { b } => deadzone_boundary(x[LAM], b, from, to),
            _ => 1.0,
        }
    }

    #[inline]
    fn neighbour(&self, from: Region, to: Region) -> Region {
        deadzone_neighbour(from, to)
    }

    /// A contact episode (or a separation) shorter than a step: the extremum of the step's
    /// cubic interpolant of λ against ±b.
    #[inline]
    fn excursion(
        &self,
        x0: &State,
        f0: &State,
        x1: &State,
        f1: &State,
        h: f64,
        region: Region,
    ) -> Option<(Region, f64)> {
        match self.mesh {
            Mesh::DeadZone { b } => {
                deadzone_excursion(x0[LAM], f0[LAM], x1[LAM], f1[LAM], h, b, region)
            }
            _ => None,
        }
    }

    /// docs/model.md's dimensionless mesh force `G = 2 ζ_m λ' + κ(τ) g(λ)`.
    fn mesh_force(&self, t: f64, x: &State) -> Option<f64> {
        let (kappa_t, _) = self.excitation(t);
        let (g, _) = self.mesh.eval(x[LAM], self.region(x));
        Some(self.two_zeta_m * x[DLAM] + kappa_t * g)
    }

    /// `2 ζ_m λ' + κ g(λ)` with κ at its bound on the side of `g`'s sign, widened by 1e-12 of
    /// the terms' size (rounding): no `t` gives a larger [`ForcedSystem::mesh_force`].
    fn mesh_force_bound(&self, x: &State) -> Option<f64> {
        let (g, _) = self.mesh.eval(x[LAM], self.region(x));
        let damping = self.two_zeta_m * x[DLAM];
        let kappa = if g >= 0.0 { self.kappa_hi } else { self.kappa_lo };
        Some(damping + kappa * g + 1e-12 * (damping.abs() + self.kappa_hi * g.abs()))
    }

    /// `G_s = f1m / c_rot`, the mesh force of the static equilibrium.
    fn static_mesh_force(&self) -> Option<f64> {
        Some(self.f1m / self.c_rot)
    }

    /// The explicit form of docs/model.md Eq. 12: support accelerations, then λ''.
    #[inline]
    fn rhs(&self, t: f64, x: &State, region: Region, dx: &mut State) {
        let (kappa_t, force) = self.excitation(t);
        self.field(kappa_t, force, x, region, dx);
    }

    /// `[κ(τ), F(τ), 0, 0]`: the field depends on τ only through these two.
    #[inline]
    fn forcing(&self, t: f64) -> Option<Forcing> {
        let (kappa_t, force) = self.excitation(t);
        Some([kappa_t, force, 0.0, 0.0])
    }

    #[inline]
    fn rhs_forced(&self, _t: f64, f: &Forcing, x: &State, region: Region, dx: &mut State) {
        self.field(f[0], f[1], x, region, dx);
    }

    /// Field and Jacobian-vector product with one excitation evaluation; `J v` by the sparse
    /// structure of the Jacobian (the linearised field, 5 supports + mesh), not a dense product.
    #[inline]
    fn rhs_tangent(
        &self,
        t: f64,
        forcing: Option<&Forcing>,
        x: &State,
        v: &State,
        region: Region,
        dx: &mut State,
        dv: &mut State,
    ) {
        let (kappa_t, force) = match forcing {
            Some(f) => (f[0], f[1]),
            None => self.excitation(t),
        };
        self.field(kappa_t, force, x, region, dx);
        let (_, dg) = self.mesh.eval(x[LAM], region);
        let mesh_force = self.two_zeta_m * v[DLAM] + kappa_t * dg * v[LAM];
        let mut lam_acc = -self.g_total * mesh_force;
        for s in 0..5 {
            let spring = self.two_zeta[s] * v[6 + s] + self.kappa[s] * v[s];
            dv[s] = v[6 + s];
            dv[6 + s] = -spring - self.couple[s] * mesh_force;
            lam_acc -= self.weight[s] * spring;
        }
        dv[LAM] = v[DLAM];
        dv[DLAM] = lam_acc;
    }

    fn jacobian(&self, t: f64, x: &State, region: Region, jac: &mut Matrix<12>) {
        let (kappa_t, _) = self.excitation(t);
        let (_, dg) = self.mesh.eval(x[LAM], region);
        self.linear_jacobian(kappa_t * dg, jac);
    }

    fn fastest_rate(&self) -> Option<f64> {
        Some(*self.fastest.get_or_init(|| FaceGear::fastest_rate(self)))
    }

    fn diverged(&self, x: &State) -> bool {
        !x.iter().all(|v| v.is_finite() && v.abs() < DIVERGENCE_BOUND)
    }
}

/// The result of the constrained least-squares fit of the dead zone (docs/model.md, "7th-order
/// polynomial backlash").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poly7Fit {
    /// `[a1, a3, a5, a7]`.
    pub coeffs: [f64; 4],
    /// RMS error of the fit over the grid on [−L, L].
    pub rms_error: f64,
    /// Largest absolute error over the grid.
    pub max_error: f64,
}

/// Fits `g_p(λ) = a1 λ + a3 λ³ + a5 λ⁵ + a7 λ⁷` to the dead zone of half width `b` over
/// [−L, L] by least squares on a fine uniform grid, CONSTRAINED to g_p'(λ) ≥ 0 on [0, 3L] and
/// a7 > 0 (docs/model.md: the plain fit has a negative-stiffness well and, for L/b < 2.5, a
/// reversing spring force that lets trajectories escape). A primal active-set QP in 4 unknowns.
pub fn fit_poly7(b: f64, range: f64) -> Result<Poly7Fit, ModelError> {
    if !(b.is_finite() && b >= 0.0 && range.is_finite() && range > 0.0) {
        return Err(ModelError::PolyFit {
            reason: format!("needs b >= 0 and poly_range > 0, got b = {b}, poly_range = {range}"),
        });
    }
    crate::params::check_poly_range(b, range)?;
    // Work in u = λ/L so the normal equations are well scaled; g is odd, so fit on [0, L].
    const GRID: usize = 4001;
    let mut h = nalgebra::Matrix4::<f64>::zeros(); // A^T A
    let mut r = nalgebra::Vector4::<f64>::zeros(); // A^T y
    let basis = |u: f64| {
        let u2 = u * u;
        nalgebra::Vector4::new(u, u * u2, u * u2 * u2, u * u2 * u2 * u2)
    };
    let dead = |lam: f64| if lam > b { lam - b } else { 0.0 };
    for i in 0..GRID {
        let u = i as f64 / (GRID - 1) as f64;
        let phi = basis(u);
        h += phi * phi.transpose();
        r += phi * dead(u * range);
    }
    // Constraints c . w >= lo: g_p' >= 0 at points u in [0, 3] (u = λ/L, w the scaled
    // coefficients) and w4 >= tiny. A semi-infinite constraint, handled by exchange: solve with
    // a few points, add the worst violator of a fine grid, repeat.
    let deriv_row = |u: f64| {
        let u2 = u * u;
        nalgebra::Vector4::new(1.0, 3.0 * u2, 5.0 * u2 * u2, 7.0 * u2 * u2 * u2)
    };
    let mut cons: Vec<(nalgebra::Vector4<f64>, f64)> = vec![
        (deriv_row(0.0), 0.0),
        (deriv_row(3.0), 0.0),
        (nalgebra::Vector4::new(0.0, 0.0, 0.0, 1.0), 1e-12),
    ];
    let mut w = nalgebra::Vector4::zeros();
    let mut converged = false;
    for _ in 0..12 {
        w = small_qp(&h, &r, &cons)
            .ok_or_else(|| ModelError::PolyFit { reason: "no feasible active set".into() })?;
        let (mut worst_u, mut worst) = (0.0, 0.0);
        for j in 0..=6000 {
            let u = 3.0 * j as f64 / 6000.0;
            let d = deriv_row(u).dot(&w);
            if d < worst {
                worst = d;
                worst_u = u;
            }
        }
        if worst >= -1e-12 {
            converged = true;
            break;
        }
        cons.push((deriv_row(worst_u), 0.0));
    }
    if !converged {
        return Err(ModelError::PolyFit { reason: "constraint exchange did not converge".into() });
    }
    let coeffs = [w[0] / range, w[1] / range.powi(3), w[2] / range.powi(5), w[3] / range.powi(7)];
    let mesh = Mesh::Poly7 { coeffs };
    let (mut sq, mut max) = (0.0f64, 0.0f64);
    for i in 0..GRID {
        let lam = range * i as f64 / (GRID - 1) as f64;
        let e = mesh.eval(lam, 0).0 - dead(lam);
        sq += e * e;
        max = max.max(e.abs());
    }
    Ok(Poly7Fit { coeffs, rms_error: (sq / GRID as f64).sqrt(), max_error: max })
}

/// Minimises ½ wᵀHw − rᵀw subject to cᵢ·w ≥ loᵢ for a handful of constraints (H positive
/// definite) by enumerating active sets: each candidate solves its KKT system; the answer is the
/// feasible candidate with non-negative multipliers (unique for a strictly convex problem).
fn small_qp(
    h: &nalgebra::Matrix4<f64>,
    r: &nalgebra::Vector4<f64>,
    cons: &[(nalgebra::Vector4<f64>, f64)],
) -> Option<nalgebra::Vector4<f64>> {
    use nalgebra::{DMatrix, DVector};
    let m = cons.len().min(16);
    let mut best: Option<(f64, nalgebra::Vector4<f64>)> = None;
    for mask in 0u32..(1 << m) {
        let active: Vec<usize> = (0..m).filter(|i| mask & (1 << i) != 0).collect();
        if active.len() > 4 {
            continue;
        }
        let n = 4 + active.len();
        let mut kkt = DMatrix::<f64>::zeros(n, n);
        let mut rhs = DVector::<f64>::zeros(n);
        for i in 0..4 {
            for j in 0..4 {
                kkt[(i, j)] = h[(i, j)];
            }
            rhs[i] = r[i];
        }
        for (k, &ci) in active.iter().enumerate() {
            for i in 0..4 {
                kkt[(4 + k, i)] = cons[ci].0[i];
                kkt[(i, 4 + k)] = cons[ci].0[i];
            }
            rhs[4 + k] = cons[ci].1;
        }
        let Some(sol) = kkt.lu().solve(&rhs) else { continue };
        let w = nalgebra::Vector4::new(sol[0], sol[1], sol[2], sol[3]);
        // H w + Cᵀν = r with μ = −ν ≥ 0 for active inequalities.
        if (0..active.len()).any(|k| -sol[4 + k] < -1e-12) {
            continue;
        }
        if cons.iter().take(m).any(|(c, lo)| c.dot(&w) < lo - 1e-12 * (1.0 + lo.abs())) {
            continue;
        }
        let obj = 0.5 * w.dot(&(h * w)) - r.dot(&w);
        if best.as_ref().is_none_or(|(b, _)| obj < *b) {
            best = Some((obj, w));
        }
    }
    best.map(|(_, w)| w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-300)
    }

    #[test]
    fn static_equilibrium_is_a_rest_point_of_the_mean_system() {
        // With the harmonics off, the static equilibrium has zero acceleration everywhere.
        let mut p = Params { eps: [0.0; 5], e_bar: vec![0.0, 0.0], ..Params::default() };
        for backlash in [BacklashModel::DeadZone, BacklashModel::Poly7] {
            p.backlash = backlash;
            let m = FaceGear::new(&p, 1.22).unwrap();
            let x = m.static_equilibrium();
            let mut dx = State::zeros();
            m.rhs(0.3, &x, m.region(&x), &mut dx);
            assert!(dx.amax() < 1e-12, "{backlash:?}: {dx}");
        }
        let m = FaceGear::new(&Params::default(), 1.22).unwrap();
        let x = m.static_equilibrium();
        let g = p.f1m / 20f64.to_radians().cos();
        assert!(rel(x[LAM], p.b + g) < 1e-14);
    }

    #[test]
    fn rhs_matches_the_printed_equation_12() {
        // Check the explicit form against the implicit form of docs/model.md Eq. 12 at a
        // random state:
        // lam'' + c_rot G + p1 p3 x2'' − p2 y1'' + p2 y2'' − p1 z1'' + p1 p4 z2'' = f1m − fe.
        let p = Params::default();
        let m = FaceGear::new(&p, 1.95).unwrap();
        let x = State::from_fn(|i, _| {
            0.3 * ((i as f64) * 1.7).sin() + if i == LAM { 4.0 } else { 0.0 }
        });
        let t = 0.77;
        let mut dx = State::zeros();
        m.rhs(t, &x, m.region(&x), &mut dx);
        let (a, d) = (p.alpha(), p.delta());
        let (p1, p2, p3, p4) = (a.sin(), a.cos(), d.cos(), d.sin());
        let w = 1.95;
        let kappa = 1.0
            + (0..5)
                .map(|i| p.eps[i] * ((i as f64 + 1.0) * w * t + p.theta_k[i]).cos())
                .sum::<f64>();
        let g = x[LAM] - p.b;
        let big_g = 2.0 * p.zeta_m * x[DLAM] + kappa * g;
        let fe = -w
            * w
            * (0..2)
                .map(|i| {
                    ((i + 1) as f64).powi(2)
                        * p.e_bar[i]
                        * ((i as f64 + 1.0) * w * t + p.theta_e[i]).cos()
                })
                .sum::<f64>();
        let lhs = dx[DLAM] + p2 * big_g + p1 * p3 * dx[10] - p2 * dx[6] + p2 * dx[8] - p1 * dx[7]
            + p1 * p4 * dx[9];
        assert!((lhs - (p.f1m - fe)).abs() < 1e-12, "{lhs} vs {}", p.f1m - fe);
        // The support equations as printed.
        let y1dd = -(2.0 * p.zeta_y1 * x[6] + p.kappa_y1 * x[0]) - p2 * p.mu1 * big_g;
        assert!((dx[6] - y1dd).abs() < 1e-14);
        let x2dd = -(2.0 * p.zeta_x2 * x[10] + p.kappa_x2 * x[4]) + p1 * p3 * p.mu2 * big_g;
        assert!((dx[10] - x2dd).abs() < 1e-14);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let mut p = Params::default();
        for backlash in [BacklashModel::DeadZone, BacklashModel::Poly7] {
            p.backlash = backlash;
            let m = FaceGear::new(&p, 2.05).unwrap();
            for lam in [4.1, 0.5, -3.5] {
                let mut x = State::from_fn(|i, _| 0.2 * ((i as f64) * 2.3).cos());
                x[LAM] = lam;
                let region = m.region(&x);
                let t = 1.3;
                let mut jac = Matrix::<12>::zeros();
                m.jacobian(t, &x, region, &mut jac);
                for j in 0..12 {
                    let h = 1e-6;
                    let (mut xp, mut xm) = (x, x);
                    xp[j] += h;
                    xm[j] -= h;
                    let (mut fp, mut fm) = (State::zeros(), State::zeros());
                    m.rhs(t, &xp, region, &mut fp);
                    m.rhs(t, &xm, region, &mut fm);
                    for i in 0..12 {
                        let fd = (fp[i] - fm[i]) / (2.0 * h);
                        assert!(
                            (fd - jac[(i, j)]).abs() < 1e-7 * (1.0 + fd.abs()),
                            "{backlash:?} lam {lam} ({i},{j}): fd {fd} vs {}",
                            jac[(i, j)]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn forced_and_tangent_fields_match_rhs_and_jacobian() {
        let mut p = Params::default();
        for backlash in [BacklashModel::DeadZone, BacklashModel::Poly7] {
            p.backlash = backlash;
            let m = FaceGear::new(&p, 1.22).unwrap();
            for lam in [4.1, 0.5, -3.5] {
                let mut x = State::from_fn(|i, _| 0.2 * ((i as f64) * 2.3).cos());
                x[LAM] = lam;
                let v = State::from_fn(|i, _| ((i as f64) * 0.77 + 0.1).sin());
                let (r, t) = (m.region(&x), 3.7);
                let (mut dx, mut dxf, mut dxt, mut dv) =
                    (State::zeros(), State::zeros(), State::zeros(), State::zeros());
                m.rhs(t, &x, r, &mut dx);
                let f = m.forcing(t).unwrap();
                m.rhs_forced(t, &f, &x, r, &mut dxf);
                assert_eq!(dx, dxf);
                let mut jac = Matrix::<12>::zeros();
                m.jacobian(t, &x, r, &mut jac);
                for forcing in [None, Some(&f)] {
                    m.rhs_tangent(t, forcing, &x, &v, r, &mut dxt, &mut dv);
                    assert_eq!(dx, dxt);
                    let jv = jac * v;
                    assert!(
                        (dv - jv).amax() < 1e-14 * (1.0 + jv.amax()),
                        "{backlash:?} lam {lam}: {dv} vs {jv}"
                    );
                }
            }
        }
    }

    #[test]
    fn harmonic_recurrence_matches_direct_cosines() {
        let p = Params {
            e_bar: vec![0.5, 0.1, 0.05, 0.02, 0.01, 0.003, 0.001],
            theta_e: vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7],
            ..Params::default()
        };
        let w = 1.37;
        let m = FaceGear::new(&p, w).unwrap();
        for t in [0.0, 0.4, 17.3, 1234.5] {
            let (k, f) = m.excitation(t);
            let kd = 1.0
                + (0..5)
                    .map(|i| p.eps[i] * ((i as f64 + 1.0) * w * t + p.theta_k[i]).cos())
                    .sum::<f64>();
            let fd = p.f1m
                + w * w
                    * (0..7)
                        .map(|i| {
                            ((i + 1) as f64).powi(2)
                                * p.e_bar[i]
                                * ((i as f64 + 1.0) * w * t + p.theta_e[i]).cos()
                        })
                        .sum::<f64>();
            assert!((k - kd).abs() < 1e-12 && (f - fd).abs() < 1e-11, "t {t}: {k} {kd} {f} {fd}");
        }
    }

    #[test]
    fn constrained_poly7_fit_reproduces_model_md() {
        let p = Params::default();
        let fit = fit_poly7(p.b, p.poly_range).unwrap();
        let want = p.poly_coeffs.unwrap();
        // docs/model.md: a1 = 0 on its bound, a3 = 1.9537222e-02, a5 = -1.6111277e-04,
        // a7 = 3.9541875e-07, rms 0.157, max 0.44. The grid of the fit is not specified, so
        // allow 1 %.
        assert!(fit.coeffs[0].abs() < 1e-9, "a1 = {}", fit.coeffs[0]);
        for (i, &w) in want.iter().enumerate().skip(1) {
            assert!(rel(fit.coeffs[i], w) < 0.01, "a{}: {} vs {w}", 2 * i + 1, fit.coeffs[i]);
        }
        assert!((fit.rms_error - 0.157).abs() < 0.005, "rms {}", fit.rms_error);
        assert!((fit.max_error - 0.44).abs() < 0.02, "max {}", fit.max_error);
        // The constraint holds: g' >= 0 on [0, 3L].
        let mesh = Mesh::Poly7 { coeffs: fit.coeffs };
        for j in 0..=3000 {
            let lam = 3.0 * p.poly_range * j as f64 / 3000.0;
            assert!(mesh.eval(lam, 0).1 >= -1e-12);
        }
    }

    /// The bound that lets a sample skip its mesh force is never below the force, at any time,
    /// for the dead zone and the polynomial, in contact and apart.
    #[test]
    fn the_mesh_force_bound_holds_at_every_time() {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut uniform = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let poly = Params { backlash: BacklashModel::Poly7, ..Params::default() };
        for (params, omega) in [(Params::default(), 1.22), (poly, 0.9), (Params::default(), 7.0)] {
            let sys = FaceGear::new(&params, omega).unwrap();
            let mut tight: f64 = f64::INFINITY;
            for _ in 0..20_000 {
                let mut x = State::zeros();
                x[LAM] = (uniform() - 0.5) * 4.0 * params.b.max(1.0);
                x[DLAM] = (uniform() - 0.5) * 6.0;
                let bound = sys.mesh_force_bound(&x).unwrap();
                for _ in 0..8 {
                    let t = uniform() * 50.0 * sys.period();
                    let f = sys.mesh_force(t, &x).unwrap();
                    assert!(f <= bound, "force {f} above its bound {bound} at t = {t}, x = {x}");
                    tight = tight.min(bound - f);
                }
            }
            // A bound, not a blanket: it comes within a small margin of the force somewhere.
            assert!(tight < 0.05, "the bound is never close: {tight}");
        }
    }

    #[test]
    fn bad_omega_and_params_are_named() {
        let p = Params::default();
        for w in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(FaceGear::new(&p, w), Err(ModelError::Omega { .. })));
        }
        let p = Params { kappa_x2: -1.0, ..Params::default() };
        assert!(FaceGear::new(&p, 1.0).unwrap_err().to_string().contains("kappa_x2"));
    }
}
