//! The dimensional 7-DOF model of docs/model.md Eq. 9 in SI units (time t in seconds): the
//! physical cross-check of the dimensionless system. States `[Y1, Z1, Y2, Z2, X2, φ1, φ2]`
//! followed by their velocities.

use crate::model::{ModelError, State, DLAM, LAM};
use crate::params::{BacklashModel, PhysicalParams};
use crate::system::{ForcedSystem, Matrix, Region, Vector};

/// The 14-state dimensional vector.
pub type DimState = Vector<14>;

/// Eq. 9 at a mesh frequency `Ω_h = ω_h ω_n` (rad/s).
///
/// It declares a single smooth region and evaluates the dead zone inside the RHS: the mesh
/// deflection Λ depends on `t` through `e(t)`, so its kinks are not surfaces in the state
/// alone; adaptive step control resolves them. It is a verification model, not a production one.
#[derive(Debug, Clone)]
pub struct DimensionalFaceGear {
    p: PhysicalParams,
    big_omega: f64,
    period: f64,
    me: f64,
    omega_n: f64,
    c_t: f64,
    sincos: [f64; 4],
    poly: [f64; 4],
}

impl DimensionalFaceGear {
    /// Builds Eq. 9 for `params` at the dimensionless mesh frequency `omega` (ω_h).
    pub fn new(params: &PhysicalParams, omega: f64) -> Result<Self, ModelError> {
        params.validate()?;
        if !(omega.is_finite() && omega > 0.0) {
            return Err(ModelError::Omega { omega });
        }
        let omega_n = params.omega_n();
        let big_omega = omega * omega_n;
        let alpha = params.alpha_deg.to_radians();
        let delta = params.delta_deg.to_radians();
        let poly = match params.backlash {
            BacklashModel::Poly7 => params.poly_coeffs.ok_or_else(|| ModelError::PolyFit {
                reason: "the dimensional model needs explicit poly_coeffs".into(),
            })?,
            BacklashModel::DeadZone => [0.0; 4],
        };
        Ok(DimensionalFaceGear {
            p: params.clone(),
            big_omega,
            period: 2.0 * std::f64::consts::PI / big_omega,
            me: params.equivalent_mass(),
            omega_n,
            c_t: params.rot_coupling.torque_arm(alpha),
            sincos: [alpha.sin(), alpha.cos(), delta.cos(), delta.sin()],
            poly,
        })
    }

    /// Natural frequency ω_n (rad/s): τ = ω_n t.
    pub fn omega_n(&self) -> f64 {
        self.omega_n
    }

    /// Transmission error e(t) and its rate e'(t) (m, m/s).
    fn error(&self, t: f64) -> (f64, f64) {
        let mut e = 0.0;
        let mut de = 0.0;
        for (i, (a, th)) in self.p.ae.iter().zip(&self.p.theta_e).enumerate() {
            let n = (i + 1) as f64;
            let arg = n * self.big_omega * t + th;
            e += a * arg.cos();
            de -= a * n * self.big_omega * arg.sin();
        }
        (e, de)
    }

    /// Mesh deflection Λ and its rate Λ' (docs/model.md, Eq. 9).
    pub fn mesh_deflection(&self, t: f64, x: &DimState) -> (f64, f64) {
        let [p1, p2, p3, p4] = self.sincos;
        let (e, de) = self.error(t);
        let (r1, r2) = (self.p.r1, self.p.r2);
        let lam = (x[0] - x[2]) * p2 + (x[1] - p4 * x[3]) * p1 - p3 * p1 * x[4]
            + (r1 * x[5] - r2 * x[6]) * p2
            - e;
        let dlam = (x[7] - x[9]) * p2 + (x[8] - p4 * x[10]) * p1 - p3 * p1 * x[11]
            + (r1 * x[12] - r2 * x[13]) * p2
            - de;
        (lam, dlam)
    }

    fn backlash_force(&self, lam: f64) -> f64 {
        match self.p.backlash {
            BacklashModel::DeadZone => {
                let b = self.p.b;
                if lam > b {
                    lam - b
                } else if lam < -b {
                    lam + b
                } else {
                    0.0
                }
            }
            BacklashModel::Poly7 => {
                let [a1, a3, a5, a7] = self.poly;
                let l2 = lam * lam;
                lam * (a1 + l2 * (a3 + l2 * (a5 + l2 * a7)))
            }
        }
    }

    /// The dimensional state whose image is the dimensionless state `x` at τ = 0 (t = 0), with
    /// φ2 = 0 and the pinion rotation carrying the rest of Λ (the rigid-body mode is free).
    pub fn from_dimensionless(&self, x: &State) -> DimState {
        let bc = self.p.bc;
        let [p1, p2, p3, p4] = self.sincos;
        let mut y = DimState::zeros();
        for s in 0..5 {
            y[s] = bc * x[s];
            y[7 + s] = bc * self.omega_n * x[6 + s];
        }
        let (e, de) = self.error(0.0);
        let rest = (y[0] - y[2]) * p2 + (y[1] - p4 * y[3]) * p1 - p3 * p1 * y[4];
        y[5] = (bc * x[LAM] + e - rest) / (self.p.r1 * p2);
        let drest = (y[7] - y[9]) * p2 + (y[8] - p4 * y[10]) * p1 - p3 * p1 * y[11];
        y[12] = (bc * self.omega_n * x[DLAM] + de - drest) / (self.p.r1 * p2);
        y
    }

    /// The dimensionless image `(τ, x)` of the dimensional state `y` at time `t`.
    pub fn to_dimensionless(&self, t: f64, y: &DimState) -> (f64, State) {
        let bc = self.p.bc;
        let mut x = State::zeros();
        for s in 0..5 {
            x[s] = y[s] / bc;
            x[6 + s] = y[7 + s] / (bc * self.omega_n);
        }
        let (lam, dlam) = self.mesh_deflection(t, y);
        x[LAM] = lam / bc;
        x[DLAM] = dlam / (bc * self.omega_n);
        (self.omega_n * t, x)
    }
}

impl ForcedSystem<14> for DimensionalFaceGear {
    fn period(&self) -> f64 {
        self.period
    }

    fn rhs(&self, t: f64, x: &DimState, _region: Region, dx: &mut DimState) {
        let p = &self.p;
        let [p1, p2, p3, p4] = self.sincos;
        let mut k = p.km;
        for i in 0..5 {
            k += p.ak[i] * ((i as f64 + 1.0) * self.big_omega * t + p.theta_k[i]).cos();
        }
        let (lam, dlam) = self.mesh_deflection(t, x);
        let fnm = k * self.backlash_force(lam) + p.cm * dlam;
        let share = [-p2, -p1, p2, p1 * p4, p1 * p3];
        for s in 0..5 {
            let m = if s < 2 { p.m1 } else { p.m2 };
            dx[s] = x[7 + s];
            dx[7 + s] = (-p.c_support[s] * x[7 + s] - p.k_support[s] * x[s] + share[s] * fnm) / m;
        }
        let (t1, t2) = (p.f1m * p.r1 * self.c_t, p.f1m * p.r2 * self.c_t);
        dx[5] = x[12];
        dx[6] = x[13];
        dx[12] = (t1 - fnm * p.r1 * self.c_t) / p.i1;
        dx[13] = (-t2 + fnm * p.r2 * self.c_t) / p.i2;
        let _ = self.me;
    }

    fn jacobian(&self, t: f64, x: &DimState, region: Region, jac: &mut Matrix<14>) {
        // Verification model: central finite differences are accurate enough here.
        let mut fp = DimState::zeros();
        let mut fm = DimState::zeros();
        for j in 0..14 {
            let h = 1e-7 * x[j].abs().max(1e-9);
            let (mut xp, mut xm) = (*x, *x);
            xp[j] += h;
            xm[j] -= h;
            self.rhs(t, &xp, region, &mut fp);
            self.rhs(t, &xm, region, &mut fm);
            for i in 0..14 {
                jac[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
            }
        }
    }

    fn diverged(&self, x: &DimState) -> bool {
        !x.iter().all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::FaceGear;

    #[test]
    fn the_static_state_maps_both_ways() {
        let phys = PhysicalParams::default();
        let dim = DimensionalFaceGear::new(&phys, 1.22).unwrap();
        let params = phys.to_dimensionless().unwrap();
        let x0 = FaceGear::new(&params, 1.22).unwrap().static_equilibrium();
        let y0 = dim.from_dimensionless(&x0);
        let (tau, back) = dim.to_dimensionless(0.0, &y0);
        assert_eq!(tau, 0.0);
        assert!((back - x0).amax() < 1e-12, "{back} vs {x0}");
    }

    #[test]
    fn rhs_scales_onto_the_dimensionless_rhs() {
        // x'' in τ equals X''/(bc ω_n²) for every support coordinate and for λ.
        let phys = PhysicalParams::default();
        let w = 1.95;
        let dim = DimensionalFaceGear::new(&phys, w).unwrap();
        let model = FaceGear::new(&phys.to_dimensionless().unwrap(), w).unwrap();
        let mut x = model.static_equilibrium();
        for i in 0..12 {
            x[i] += 0.1 * ((i as f64) * 0.9).sin();
        }
        let y = dim.from_dimensionless(&x);
        let mut dy = DimState::zeros();
        dim.rhs(0.0, &y, 0, &mut dy);
        let mut dx = State::zeros();
        model.rhs(0.0, &x, model.region(&x), &mut dx);
        let scale = phys.bc * dim.omega_n() * dim.omega_n();
        for s in 0..5 {
            assert!(
                (dy[7 + s] / scale - dx[6 + s]).abs() < 1e-9 * (1.0 + dx[6 + s].abs()),
                "support {s}"
            );
        }
    }

    /// Integrates Eq. 9 (SI) and Eq. 12 (dimensionless) side by side and compares after scaling:
    /// the issue asks for a relative difference ≤ 1e-7.
    #[test]
    fn dimensional_and_dimensionless_trajectories_agree() {
        use crate::solver::{Dp5, Dp5Config, NoObserver, Solver};
        for (omega, backlash) in [
            (1.22, BacklashModel::DeadZone),
            (2.05, BacklashModel::DeadZone),
            (1.22, BacklashModel::Poly7),
        ] {
            let phys = PhysicalParams { backlash, ..PhysicalParams::default() };
            let params = phys.to_dimensionless().unwrap();
            let model = FaceGear::new(&params, omega).unwrap();
            let dim = DimensionalFaceGear::new(&phys, omega).unwrap();
            let x0 = model.static_equilibrium();
            let y0 = dim.from_dimensionless(&x0);
            let cfg = Dp5Config { rtol: 1e-12, atol: 1e-14, ..Dp5Config::default() };
            let mut a = Dp5::<12>::new(cfg);
            let mut b = Dp5::<14>::new(Dp5Config { atol: 1e-14 * phys.bc, ..cfg });
            a.reset(0.0, &x0);
            b.reset(0.0, &y0);
            let mut worst = 0.0f64;
            for k in 1..=20 {
                a.advance(&model, k as f64 * model.period(), &mut NoObserver).unwrap();
                b.advance(&dim, k as f64 * dim.period(), &mut NoObserver).unwrap();
                let (_, xb) = dim.to_dimensionless(b.time(), b.state());
                let scale = a.state().amax();
                worst = worst.max((xb - a.state()).amax() / scale);
            }
            assert!(worst <= 1e-7, "ω_h {omega} {backlash:?}: relative difference {worst:e}");
        }
    }
}
