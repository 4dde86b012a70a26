//! The model's parameters: the dimensionless set of docs/model.md (keys of
//! `tests/data/params/default.json`) and the physical SI set of
//! `tests/data/params/dimensional.json`, with validation that names the key.

use std::f64::consts::PI;

/// Backlash model of the mesh force (docs/model.md, "Dimensional model" and "7th-order
/// polynomial").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BacklashModel {
    /// The exact dead zone `g(λ)` of half width `b` (piecewise linear, kinks at |λ| = b).
    DeadZone,
    /// The odd 7th-order polynomial fit `g_p(λ) = a1 λ + a3 λ³ + a5 λ⁵ + a7 λ⁷`.
    Poly7,
}

impl BacklashModel {
    /// The key value used in parameter files: `"deadzone"` or `"poly7"`.
    pub fn as_str(self) -> &'static str {
        match self {
            BacklashModel::DeadZone => "deadzone",
            BacklashModel::Poly7 => "poly7",
        }
    }
    /// Parses `"deadzone"` or `"poly7"`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "deadzone" => Some(BacklashModel::DeadZone),
            "poly7" => Some(BacklashModel::Poly7),
            _ => None,
        }
    }
}

/// Torque-arm choice `c_t` of the rotational coupling (docs/model.md, "Torque-arm choice").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RotCoupling {
    /// The paper's literal choice, `c_t = 1` (so `c_rot = cos α`).
    Paper,
    /// The energy-consistent base-radius arm, `c_t = cos α` (so `c_rot = cos² α`).
    Consistent,
}

impl RotCoupling {
    /// The key value used in parameter files: `"paper"` or `"consistent"`.
    pub fn as_str(self) -> &'static str {
        match self {
            RotCoupling::Paper => "paper",
            RotCoupling::Consistent => "consistent",
        }
    }
    /// Parses `"paper"` or `"consistent"`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "paper" => Some(RotCoupling::Paper),
            "consistent" => Some(RotCoupling::Consistent),
            _ => None,
        }
    }
    /// The torque arm factor `c_t` for pressure angle `alpha` (rad).
    pub fn torque_arm(self, alpha: f64) -> f64 {
        match self {
            RotCoupling::Paper => 1.0,
            RotCoupling::Consistent => alpha.cos(),
        }
    }
}

/// The dimensionless parameter set (docs/model.md, "Scaling"); field names are the contract's keys.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// Pressure angle α in degrees.
    pub alpha_deg: f64,
    /// Shaft angle δ in degrees.
    pub delta_deg: f64,
    /// Mass ratio μ1 = Me/M1.
    pub mu1: f64,
    /// Mass ratio μ2 = Me/M2.
    pub mu2: f64,
    /// Support stiffness κ_y1.
    pub kappa_y1: f64,
    /// Support damping ratio ζ_y1.
    pub zeta_y1: f64,
    /// Support stiffness κ_z1.
    pub kappa_z1: f64,
    /// Support damping ratio ζ_z1.
    pub zeta_z1: f64,
    /// Support stiffness κ_y2.
    pub kappa_y2: f64,
    /// Support damping ratio ζ_y2.
    pub zeta_y2: f64,
    /// Support stiffness κ_z2.
    pub kappa_z2: f64,
    /// Support damping ratio ζ_z2.
    pub zeta_z2: f64,
    /// Support stiffness κ_x2.
    pub kappa_x2: f64,
    /// Support damping ratio ζ_x2.
    pub zeta_x2: f64,
    /// Mesh damping ratio ζ_m.
    pub zeta_m: f64,
    /// Mesh stiffness harmonics ε_i = Ak_i/km (i = 1..5).
    pub eps: [f64; 5],
    /// Mesh stiffness phases θk_i (rad).
    pub theta_k: [f64; 5],
    /// Mean load f1m (already carrying c_rot, docs/model.md).
    pub f1m: f64,
    /// Amplitude of the optional variable load f1v(τ) = f1v_amp cos(ω_h τ + f1v_phase); 0 in the source.
    pub f1v_amp: f64,
    /// Phase of the variable load (rad).
    pub f1v_phase: f64,
    /// Transmission-error harmonics ē_i = Ae_i/bc (any number of terms).
    pub e_bar: Vec<f64>,
    /// Transmission-error phases θe_i (rad), one per `e_bar` term.
    pub theta_e: Vec<f64>,
    /// Dimensionless HALF backlash b̄ = b/bc (≥ 0; 0 makes the mesh linear).
    pub b: f64,
    /// Backlash model.
    pub backlash: BacklashModel,
    /// Torque-arm choice.
    pub rot_coupling: RotCoupling,
    /// Half range L of the polynomial fit (λ units).
    pub poly_range: f64,
    /// Explicit polynomial `[a1, a3, a5, a7]`; `None` = fit it (docs/model.md's constrained fit).
    pub poly_coeffs: Option<[f64; 4]>,
}

impl Default for Params {
    /// The built-in default: exactly `tests/data/params/default.json`.
    fn default() -> Self {
        Params {
            alpha_deg: 20.0,
            delta_deg: 61.65870273412147,
            mu1: 0.2094804180781916,
            mu2: 0.09838440965391887,
            kappa_y1: 0.8326222564912642,
            zeta_y1: 0.02945815213086368,
            kappa_z1: 1.298833243213172,
            zeta_z1: 0.025174648302413095,
            kappa_y2: 0.05040350176584684,
            zeta_y2: 0.02780291553186121,
            kappa_z2: 0.046809900283135794,
            zeta_z2: 0.03630510356723443,
            kappa_x2: 0.07199638279958885,
            zeta_x2: 0.020201371527804466,
            zeta_m: 0.054293647245762265,
            eps: [
                0.250312182422719,
                0.0968033301340082,
                0.037096652299226464,
                0.01278231212318116,
                0.004758035979243692,
            ],
            theta_k: [
                2.5307890427815423,
                5.3484537193548904,
                0.6346067029106803,
                6.148944936190503,
                1.4310747384032265,
            ],
            f1m: 0.44610928915393944,
            f1v_amp: 0.0,
            f1v_phase: 0.0,
            e_bar: vec![0.5751463380206803, 0.1488055406809709],
            theta_e: vec![0.8188919414466159, 2.5792833006377487],
            b: 2.893238129686217,
            backlash: BacklashModel::DeadZone,
            rot_coupling: RotCoupling::Paper,
            poly_range: 6.8,
            poly_coeffs: Some([
                0.0,
                0.019537221773720193,
                -0.00016111276870735592,
                3.9541875098983195e-07,
            ]),
        }
    }
}

/// A parameter value that is out of range, named by its key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ParamError {
    /// The value is NaN or infinite.
    #[error("parameter `{key}` must be finite, got {value}")]
    NotFinite {
        /// The key, e.g. `eps[2]`.
        key: String,
        /// The offending value.
        value: f64,
    },
    /// The value is outside its admissible range.
    #[error("parameter `{key}` = {value} is out of range: {expected}")]
    OutOfRange {
        /// The key.
        key: String,
        /// The offending value.
        value: f64,
        /// What is admissible, e.g. "must be > 0".
        expected: &'static str,
    },
    /// The polynomial mesh is to be fitted over [−poly_range, poly_range] but the dead zone's
    /// half width `b` reaches the end of that range: the constrained fit is all zeros there.
    #[error(
        "parameters `b` = {b} and `poly_range` = {poly_range}: the poly7 fit needs b < poly_range (the fit covers [-poly_range, poly_range])"
    )]
    PolyRange {
        /// The half backlash.
        b: f64,
        /// The half range of the fit.
        poly_range: f64,
    },
    /// Two list parameters that go together have different lengths.
    #[error("parameters `{key}` and `{other}` must have the same length ({len} vs {other_len})")]
    LengthMismatch {
        /// First key.
        key: &'static str,
        /// Second key.
        other: &'static str,
        /// Length of the first.
        len: usize,
        /// Length of the second.
        other_len: usize,
    },
}

fn check(key: &str, value: f64, ok: bool, expected: &'static str) -> Result<(), ParamError> {
    if !value.is_finite() {
        return Err(ParamError::NotFinite { key: key.to_string(), value });
    }
    if !ok {
        return Err(ParamError::OutOfRange { key: key.to_string(), value, expected });
    }
    Ok(())
}

fn positive(key: &str, v: f64) -> Result<(), ParamError> {
    check(key, v, v > 0.0, "must be > 0")
}
fn non_negative(key: &str, v: f64) -> Result<(), ParamError> {
    check(key, v, v >= 0.0, "must be >= 0")
}
fn finite(key: &str, v: f64) -> Result<(), ParamError> {
    check(key, v, true, "")
}

/// `b < poly_range`, which the fitted polynomial mesh needs (at `b >= poly_range` the dead zone
/// is flat over the whole fit range and the fit is all zeros).
pub fn check_poly_range(b: f64, poly_range: f64) -> Result<(), ParamError> {
    if b < poly_range {
        Ok(())
    } else {
        Err(ParamError::PolyRange { b, poly_range })
    }
}

impl Params {
    /// Checks every value: finite, masses/stiffnesses > 0, damping ≥ 0, b ≥ 0, α in (0°, 90°),
    /// δ in (0°, 180°), mesh stiffness ε summing below 1 (so κ(τ) > 0), matching list lengths.
    pub fn validate(&self) -> Result<(), ParamError> {
        check(
            "alpha_deg",
            self.alpha_deg,
            self.alpha_deg > 0.0 && self.alpha_deg < 90.0,
            "must be in (0, 90) degrees",
        )?;
        check(
            "delta_deg",
            self.delta_deg,
            self.delta_deg > 0.0 && self.delta_deg < 180.0,
            "must be in (0, 180) degrees",
        )?;
        positive("mu1", self.mu1)?;
        positive("mu2", self.mu2)?;
        for (k, v) in [
            ("kappa_y1", self.kappa_y1),
            ("kappa_z1", self.kappa_z1),
            ("kappa_y2", self.kappa_y2),
            ("kappa_z2", self.kappa_z2),
            ("kappa_x2", self.kappa_x2),
        ] {
            positive(k, v)?;
        }
        for (k, v) in [
            ("zeta_y1", self.zeta_y1),
            ("zeta_z1", self.zeta_z1),
            ("zeta_y2", self.zeta_y2),
            ("zeta_z2", self.zeta_z2),
            ("zeta_x2", self.zeta_x2),
            ("zeta_m", self.zeta_m),
        ] {
            non_negative(k, v)?;
        }
        for i in 0..5 {
            non_negative(&format!("eps[{i}]"), self.eps[i])?;
            finite(&format!("theta_k[{i}]"), self.theta_k[i])?;
        }
        let eps_sum: f64 = self.eps.iter().sum();
        check(
            "eps",
            eps_sum,
            eps_sum < 1.0,
            "the sum of the stiffness harmonics must be < 1 (mesh stiffness stays positive)",
        )?;
        finite("f1m", self.f1m)?;
        finite("f1v_amp", self.f1v_amp)?;
        finite("f1v_phase", self.f1v_phase)?;
        if self.e_bar.len() != self.theta_e.len() {
            return Err(ParamError::LengthMismatch {
                key: "e_bar",
                other: "theta_e",
                len: self.e_bar.len(),
                other_len: self.theta_e.len(),
            });
        }
        for (i, (e, th)) in self.e_bar.iter().zip(&self.theta_e).enumerate() {
            finite(&format!("e_bar[{i}]"), *e)?;
            finite(&format!("theta_e[{i}]"), *th)?;
        }
        non_negative("b", self.b)?;
        positive("poly_range", self.poly_range)?;
        if let Some(c) = self.poly_coeffs {
            for (i, v) in c.iter().enumerate() {
                finite(&format!("poly_coeffs[{i}]"), *v)?;
            }
        }
        if self.backlash == BacklashModel::Poly7 && self.poly_coeffs.is_none() {
            check_poly_range(self.b, self.poly_range)?;
        }
        Ok(())
    }

    /// Pressure angle in radians.
    pub fn alpha(&self) -> f64 {
        self.alpha_deg * PI / 180.0
    }
    /// Shaft angle in radians.
    pub fn delta(&self) -> f64 {
        self.delta_deg * PI / 180.0
    }
}

/// The physical SI parameter set (keys of `tests/data/params/dimensional.json`, the `[physical]`
/// table).
#[derive(Debug, Clone, PartialEq)]
pub struct PhysicalParams {
    /// Pinion teeth.
    pub z1: f64,
    /// Face-gear teeth.
    pub z2: f64,
    /// Module (m).
    pub module_m: f64,
    /// Pinion radius (m).
    pub r1: f64,
    /// Face-gear radius (m).
    pub r2: f64,
    /// Pinion moment of inertia (kg m²).
    pub i1: f64,
    /// Face-gear moment of inertia (kg m²).
    pub i2: f64,
    /// Mean mesh stiffness km (N/m).
    pub km: f64,
    /// Characteristic length bc (m).
    pub bc: f64,
    /// Pressure angle (deg).
    pub alpha_deg: f64,
    /// Shaft angle (deg).
    pub delta_deg: f64,
    /// Pinion mass (kg).
    pub m1: f64,
    /// Face-gear mass (kg).
    pub m2: f64,
    /// Support damping (N s/m): y1, z1, y2, z2, x2.
    pub c_support: [f64; 5],
    /// Support stiffness (N/m): y1, z1, y2, z2, x2.
    pub k_support: [f64; 5],
    /// Mesh damping cm (N s/m).
    pub cm: f64,
    /// Mesh stiffness harmonics Ak_i (N/m).
    pub ak: [f64; 5],
    /// Mesh stiffness phases (rad).
    pub theta_k: [f64; 5],
    /// Mean mesh force F1m (N).
    pub f1m: f64,
    /// Transmission-error amplitudes Ae_i (m).
    pub ae: Vec<f64>,
    /// Transmission-error phases (rad).
    pub theta_e: Vec<f64>,
    /// Half backlash b (m).
    pub b: f64,
    /// Torque-arm choice.
    pub rot_coupling: RotCoupling,
    /// Backlash model.
    pub backlash: BacklashModel,
    /// Polynomial fit half range (m).
    pub poly_range: f64,
    /// Explicit dimensional polynomial `[a1, a3, a5, a7]` of `f(Λ)` in metres (optional).
    pub poly_coeffs: Option<[f64; 4]>,
}

/// The support names in the order of [`PhysicalParams::c_support`] and `k_support`.
pub const SUPPORTS: [&str; 5] = ["y1", "z1", "y2", "z2", "x2"];

impl Default for PhysicalParams {
    /// `tests/data/params/dimensional.json`: the SI set that maps exactly onto [`Params::default`].
    fn default() -> Self {
        PhysicalParams {
            z1: 25.0,
            z2: 80.0,
            module_m: 0.004,
            r1: 0.05,
            r2: 0.16,
            i1: 0.0025,
            i2: 0.18,
            km: 200000000.0,
            bc: 1e-05,
            alpha_deg: 20.0,
            delta_deg: 61.65870273412147,
            m1: 4.179323248229193,
            m2: 8.898629207641786,
            c_support: [
                3721.6177086491048,
                3180.458044858593,
                7478.831475305642,
                9765.873329425162,
                5434.057915737348,
            ],
            k_support: [
                794940418.8991792,
                1240052177.7919724,
                102462375.78321263,
                95157150.30012633,
                146357300.00890657,
            ],
            cm: 1436.8740709662789,
            ak: [
                50062436.48454381,
                19360666.02680164,
                7419330.459845292,
                2556462.424636232,
                951607.1958487384,
            ],
            theta_k: [
                2.5307890427815423,
                5.3484537193548904,
                0.6346067029106803,
                6.148944936190503,
                1.4310747384032265,
            ],
            f1m: 949.4791792253036,
            ae: vec![5.7514633802068036e-06, 1.488055406809709e-06],
            theta_e: vec![0.8188919414466159, 2.5792833006377487],
            b: 2.8932381296862174e-05,
            rot_coupling: RotCoupling::Paper,
            backlash: BacklashModel::DeadZone,
            poly_range: 6.8e-05,
            poly_coeffs: Some([
                0.0,
                195372217.7372019,
                -1.6111276870735586e+16,
                3.954187509898317e+23,
            ]),
        }
    }
}

impl PhysicalParams {
    /// Checks every value (finite, masses/inertias/stiffnesses/radii > 0, damping ≥ 0, b ≥ 0, …).
    pub fn validate(&self) -> Result<(), ParamError> {
        for (k, v) in [
            ("z1", self.z1),
            ("z2", self.z2),
            ("module_m", self.module_m),
            ("r1", self.r1),
            ("r2", self.r2),
            ("I1", self.i1),
            ("I2", self.i2),
            ("km", self.km),
            ("bc", self.bc),
            ("M1", self.m1),
            ("M2", self.m2),
            ("poly_range", self.poly_range),
        ] {
            positive(k, v)?;
        }
        check(
            "alpha_deg",
            self.alpha_deg,
            self.alpha_deg > 0.0 && self.alpha_deg < 90.0,
            "must be in (0, 90) degrees",
        )?;
        check(
            "delta_deg",
            self.delta_deg,
            self.delta_deg > 0.0 && self.delta_deg < 180.0,
            "must be in (0, 180) degrees",
        )?;
        for (i, support) in SUPPORTS.iter().enumerate() {
            non_negative(&format!("c{support}"), self.c_support[i])?;
            positive(&format!("k{support}"), self.k_support[i])?;
            non_negative(&format!("Ak[{i}]"), self.ak[i])?;
            finite(&format!("theta_k[{i}]"), self.theta_k[i])?;
        }
        non_negative("cm", self.cm)?;
        finite("F1m", self.f1m)?;
        non_negative("b", self.b)?;
        if self.ae.len() != self.theta_e.len() {
            return Err(ParamError::LengthMismatch {
                key: "Ae",
                other: "theta_e",
                len: self.ae.len(),
                other_len: self.theta_e.len(),
            });
        }
        for (i, (a, th)) in self.ae.iter().zip(&self.theta_e).enumerate() {
            finite(&format!("Ae[{i}]"), *a)?;
            finite(&format!("theta_e[{i}]"), *th)?;
        }
        Ok(())
    }

    /// Equivalent mass Me = I1 I2 / (I1 r2² + I2 r1²) (docs/model.md, "Elimination of the
    /// rotations").
    pub fn equivalent_mass(&self) -> f64 {
        self.i1 * self.i2 / (self.i1 * self.r2 * self.r2 + self.i2 * self.r1 * self.r1)
    }

    /// Natural frequency ω_n = sqrt(km/Me) (rad/s), the time scale of τ.
    pub fn omega_n(&self) -> f64 {
        (self.km / self.equivalent_mass()).sqrt()
    }

    /// The dimensionless set, exactly as docs/model.md's "Scaling" section defines it.
    pub fn to_dimensionless(&self) -> Result<Params, ParamError> {
        self.validate()?;
        let me = self.equivalent_mass();
        let wn = self.omega_n();
        let alpha = self.alpha_deg.to_radians();
        let c_rot = alpha.cos() * self.rot_coupling.torque_arm(alpha);
        let mass = |j: usize| if j < 2 { self.m1 } else { self.m2 };
        let zeta = |j: usize| self.c_support[j] / (2.0 * mass(j) * wn);
        let kappa = |j: usize| self.k_support[j] / (mass(j) * wn * wn);
        let poly_coeffs = self.poly_coeffs.map(|[a1, a3, a5, a7]| {
            // f(Λ)/bc = Σ a_k Λ^k / bc = Σ (a_k bc^{k-1}) λ^k
            let bc = self.bc;
            [a1, a3 * bc.powi(2), a5 * bc.powi(4), a7 * bc.powi(6)]
        });
        let p = Params {
            alpha_deg: self.alpha_deg,
            delta_deg: self.delta_deg,
            mu1: me / self.m1,
            mu2: me / self.m2,
            kappa_y1: kappa(0),
            zeta_y1: zeta(0),
            kappa_z1: kappa(1),
            zeta_z1: zeta(1),
            kappa_y2: kappa(2),
            zeta_y2: zeta(2),
            kappa_z2: kappa(3),
            zeta_z2: zeta(3),
            kappa_x2: kappa(4),
            zeta_x2: zeta(4),
            zeta_m: self.cm / (2.0 * me * wn),
            eps: self.ak.map(|a| a / self.km),
            theta_k: self.theta_k,
            f1m: c_rot * self.f1m / (self.km * self.bc),
            f1v_amp: 0.0,
            f1v_phase: 0.0,
            e_bar: self.ae.iter().map(|a| a / self.bc).collect(),
            theta_e: self.theta_e.clone(),
            b: self.b / self.bc,
            backlash: self.backlash,
            rot_coupling: self.rot_coupling,
            poly_range: self.poly_range / self.bc,
            poly_coeffs,
        };
        p.validate()?;
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid() {
        Params::default().validate().unwrap();
        PhysicalParams::default().validate().unwrap();
    }

    #[test]
    fn physical_default_maps_onto_dimensionless_default() {
        let p = PhysicalParams::default().to_dimensionless().unwrap();
        let d = Params::default();
        let rel = |a: f64, b: f64| if b == 0.0 { a.abs() } else { ((a - b) / b).abs() };
        let pairs = [
            (p.mu1, d.mu1),
            (p.mu2, d.mu2),
            (p.kappa_y1, d.kappa_y1),
            (p.zeta_y1, d.zeta_y1),
            (p.kappa_z1, d.kappa_z1),
            (p.zeta_z1, d.zeta_z1),
            (p.kappa_y2, d.kappa_y2),
            (p.zeta_y2, d.zeta_y2),
            (p.kappa_z2, d.kappa_z2),
            (p.zeta_z2, d.zeta_z2),
            (p.kappa_x2, d.kappa_x2),
            (p.zeta_x2, d.zeta_x2),
            (p.zeta_m, d.zeta_m),
            (p.f1m, d.f1m),
            (p.b, d.b),
            (p.poly_range, d.poly_range),
        ];
        for (i, (a, b)) in pairs.iter().enumerate() {
            assert!(rel(*a, *b) < 1e-12, "pair {i}: {a} vs {b}");
        }
        for i in 0..5 {
            assert!(rel(p.eps[i], d.eps[i]) < 1e-12);
        }
        for i in 0..2 {
            assert!(rel(p.e_bar[i], d.e_bar[i]) < 1e-12);
        }
        let (pc, dc) = (p.poly_coeffs.unwrap(), d.poly_coeffs.unwrap());
        for i in 1..4 {
            assert!(rel(pc[i], dc[i]) < 1e-9, "poly {i}: {} vs {}", pc[i], dc[i]);
        }
    }

    #[test]
    fn validation_names_the_key() {
        let p = Params { b: -1.0, ..Params::default() };
        assert!(p.validate().unwrap_err().to_string().contains("`b`"));
        let mut p = Params::default();
        p.eps[2] = f64::NAN;
        assert!(p.validate().unwrap_err().to_string().contains("eps[2]"));
        let mut p = Params::default();
        p.theta_e.pop();
        assert!(matches!(p.validate(), Err(ParamError::LengthMismatch { .. })));
    }

    #[test]
    fn a_fitted_poly7_needs_b_below_poly_range() {
        // issue 12, item 2: b = 10 over the range 6.8 fitted all zeros and every job diverged.
        let mut p =
            Params { backlash: BacklashModel::Poly7, poly_coeffs: None, ..Params::default() };
        p.b = 10.0;
        let msg = p.validate().unwrap_err().to_string();
        assert!(msg.contains("`b`") && msg.contains("`poly_range`"), "{msg}");
        p.b = 6.8;
        assert!(matches!(p.validate(), Err(ParamError::PolyRange { .. })));
        p.b = 6.0;
        p.validate().unwrap();
        // Explicit coefficients are the user's polynomial: no fit, no such limit.
        p.b = 10.0;
        p.poly_coeffs = Some([0.0, 0.02, 0.0, 1e-7]);
        p.validate().unwrap();
    }
}
