//! One job: the face-gear model at one (ω_h, b), integrated with the chosen solver and analysed.
//! A [`Workspace`] holds every solver's state and the analysis buffers: one per worker thread,
//! reused for every job it runs.

use facegear_core::model::{FaceGear, ModelError, State};
use facegear_core::response::{run_response_with, Response, ResponseConfig, ResponseWorkspace};
use facegear_core::solver::{Bdf, BdfConfig, Dp5, Dp5Config, Rk4, Rk4Config};
use facegear_core::{BacklashModel, Params};
use facegear_planner::{AnalysisSettings, Method, SolverSettings};

/// Every solver's state (plain 12-state and tangent 24-state) and the analysis workspace.
pub struct Workspace {
    method: Method,
    rk4: Rk4<12>,
    rk4_tangent: Rk4<24>,
    dp5: Dp5<12>,
    dp5_tangent: Dp5<24>,
    bdf: Bdf<12>,
    bdf_tangent: Bdf<24>,
    analysis: ResponseWorkspace,
    /// The last fitted polynomial, keyed by (b, poly_range) bits: chains and chunks share b.
    poly_cache: Option<((u64, u64), [f64; 4])>,
}

impl Workspace {
    /// Solvers configured from the sweep's `[solver]` settings.
    pub fn new(s: &SolverSettings) -> Self {
        let rk4 = Rk4Config {
            steps_per_period: s.steps_per_period,
            max_step: s.max_step,
            // Samples between grid points are interpolated: any steps per period, any samples.
            dense_stops: true,
            max_steps: s.max_steps,
            scheme: s.method.scheme().unwrap_or_default(),
        };
        let dp5 = Dp5Config {
            rtol: s.rtol,
            atol: s.atol,
            max_steps: s.max_steps,
            h_max: s.max_step.unwrap_or(0.0),
            ..Dp5Config::default()
        };
        let bdf = BdfConfig {
            rtol: s.rtol,
            atol: s.atol,
            max_steps: s.max_steps,
            h_max: s.max_step,
            ..BdfConfig::default()
        };
        Workspace {
            method: s.method,
            rk4: Rk4::new(rk4),
            rk4_tangent: Rk4::new(rk4),
            dp5: Dp5::new(dp5),
            dp5_tangent: Dp5::new(dp5),
            bdf: Bdf::new(bdf),
            bdf_tangent: Bdf::new(bdf),
            analysis: ResponseWorkspace::new(),
            poly_cache: None,
        }
    }

    /// The parameters of one job: the resolved set with the job's half backlash. A poly7 mesh
    /// whose given coefficients belong to another b is refitted for this b (MODEL.md's fit).
    pub fn job_params(&mut self, base: &Params, backlash: f64) -> Result<Params, ModelError> {
        let mut p = base.clone();
        p.b = backlash;
        if p.backlash == BacklashModel::Poly7 && (p.poly_coeffs.is_none() || backlash != base.b) {
            let key = (backlash.to_bits(), p.poly_range.to_bits());
            let coeffs = match self.poly_cache {
                Some((k, c)) if k == key => c,
                _ => {
                    let c = facegear_core::model::fit_poly7(backlash, p.poly_range)?.coeffs;
                    self.poly_cache = Some((key, c));
                    c
                }
            };
            p.poly_coeffs = Some(coeffs);
        }
        Ok(p)
    }

    /// Grid steps per period the last period-locked run took (`None` for gear and dp5): the
    /// count asked for, or more when the model's fastest natural frequency needed it.
    pub fn steps_per_period_used(&self) -> Option<u32> {
        if self.method.is_fixed_step() {
            self.rk4.steps_per_period()
        } else {
            None
        }
    }

    /// Runs one operating point from `x0` (the static equilibrium when `None`).
    pub fn run(
        &mut self,
        params: &Params,
        omega: f64,
        x0: Option<&State>,
        cfg: &ResponseConfig,
    ) -> Result<Response<12>, ModelError> {
        let sys = FaceGear::new(params, omega)?;
        let x0 = x0.copied().unwrap_or_else(|| sys.static_equilibrium());
        let mut cfg = *cfg;
        cfg.clearance = sys.clearance().or(Some(params.b));
        let ws = &mut self.analysis;
        Ok(match self.method {
            Method::Rk4 | Method::Rk6 | Method::Rk8 => {
                run_response_with(&sys, &mut self.rk4, &mut self.rk4_tangent, &x0, &cfg, ws)
            }
            Method::Dp5 => {
                run_response_with(&sys, &mut self.dp5, &mut self.dp5_tangent, &x0, &cfg, ws)
            }
            Method::Gear => {
                run_response_with(&sys, &mut self.bdf, &mut self.bdf_tangent, &x0, &cfg, ws)
            }
        })
    }
}

/// The driver's settings from the sweep's `[analysis]` settings.
pub fn response_config(a: &AnalysisSettings, keep_samples: bool) -> ResponseConfig {
    let mut cfg = ResponseConfig {
        transient_periods: a.transient_periods,
        record_periods: a.record_periods,
        samples_per_period: a.samples_per_period,
        lyapunov: a.lyapunov,
        keep_samples,
        ..ResponseConfig::default()
    };
    cfg.classify.period.max_period = a.max_period;
    cfg
}
