//! One job: the face-gear model at one (ω_h, b), integrated with the chosen solver and analysed.
//! A [`Workspace`] holds every solver's state and the analysis buffers: one per worker thread,
//! reused for every job it runs.

use facegear_core::analysis::bifurcation::Crossing;
use facegear_core::analysis::{ContactFractions, Undecided};
use facegear_core::attractors::{Catalog, Fate, MatchConfig};
use facegear_core::model::{FaceGear, ModelError, State, DIVERGENCE_BOUND, STATE_NAMES};
use facegear_core::response::{
    run_response_with, Response, ResponseConfig, ResponseStatus, ResponseWorkspace,
};
use facegear_core::solver::{
    Affine, AffineConfig, Bdf, BdfConfig, Dp5, Dp5Config, MapCache, Rk4, Rk4Config,
};
use facegear_core::{BacklashModel, Params};
use facegear_planner::{AnalysisSettings, Method, Plan, SolverSettings};

use crate::dataset::PointsBatch;

/// `$body` with `$plain`, `$tangent` bound to the workspace's solver pair of its method: the
/// one place where the method picks the solver types (each arm is `$body` at other types).
macro_rules! with_solvers {
    ($ws:expr, |$plain:ident, $tangent:ident| $body:expr) => {
        match $ws.method {
            Method::Rk4 | Method::Rk6 | Method::Rk8 => {
                let ($plain, $tangent) = (&mut $ws.rk4, &mut $ws.rk4_tangent);
                $body
            }
            Method::Dp5 => {
                let ($plain, $tangent) = (&mut $ws.dp5, &mut $ws.dp5_tangent);
                $body
            }
            Method::Gear => {
                let ($plain, $tangent) = (&mut $ws.bdf, &mut $ws.bdf_tangent);
                $body
            }
            Method::Affine => {
                let ($plain, $tangent) = (&mut $ws.affine, &mut $ws.affine_tangent);
                $body
            }
        }
    };
}

/// Every solver's state (plain 12-state and tangent 24-state) and the analysis workspace.
pub struct Workspace {
    method: Method,
    rk4: Rk4<12>,
    rk4_tangent: Rk4<24>,
    dp5: Dp5<12>,
    dp5_tangent: Dp5<24>,
    bdf: Bdf<12>,
    bdf_tangent: Bdf<24>,
    /// The exact piecewise-linear pair: one map cache, so the tangent runs reuse the plain
    /// run's tables (and every job of the thread those of its ω_h).
    affine: Affine<12, 12>,
    affine_tangent: Affine<24, 12>,
    analysis: ResponseWorkspace,
    /// The last fitted polynomial, keyed by (b, poly_range) bits: chains and chunks share b.
    poly_cache: Option<((u64, u64), [f64; 4])>,
    /// Steps per period of the last period-locked run (`None` for gear and dp5).
    last_steps: Option<u32>,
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
        let affine = AffineConfig {
            steps_per_period: s.steps_per_period,
            max_step: s.max_step,
            max_steps: s.max_steps,
        };
        let cache = MapCache::new();
        Workspace {
            method: s.method,
            rk4: Rk4::new(rk4),
            rk4_tangent: Rk4::new(rk4),
            dp5: Dp5::new(dp5),
            dp5_tangent: Dp5::new(dp5),
            bdf: Bdf::new(bdf),
            bdf_tangent: Bdf::new(bdf),
            affine: Affine::with_cache(affine, cache.clone()),
            affine_tangent: Affine::with_cache(affine, cache),
            analysis: ResponseWorkspace::new(),
            poly_cache: None,
            last_steps: None,
        }
    }

    /// The parameters of one job: the resolved set with the job's half backlash. A poly7 mesh
    /// whose given coefficients belong to another b is refitted for this b (docs/model.md's fit).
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
        self.last_steps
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
        self.last_steps = match self.method {
            Method::Affine => {
                Some(self.affine.config().steps_for(facegear_core::ForcedSystem::period(&sys)))
            }
            m => m.is_fixed_step().then(|| self.rk4.config().steps_for_system(&sys)),
        };
        let ws = &mut self.analysis;
        Ok(with_solvers!(self, |plain, tangent| run_response_with(
            &sys, plain, tangent, &x0, &cfg, ws
        )))
    }
}

impl Workspace {
    /// The coexisting attractors of one job (docs/guide/attractors.md): `usual`, the
    /// job's response from its usual start, is attractor 0; each of `extra` is then captured
    /// early by a known attractor or analysed in full (`facegear_core::attractors`), in order.
    pub fn attractors(
        &mut self,
        params: &Params,
        omega: f64,
        usual: &Response<12>,
        extra: &[State],
        cfg: &ResponseConfig,
    ) -> Result<(Catalog<12>, Vec<Fate>), ModelError> {
        let sys = FaceGear::new(params, omega)?;
        let mut cfg = *cfg;
        cfg.clearance = sys.clearance().or(Some(params.b));
        let mut cat = Catalog::new(sys.attractor_scale(params.b), MatchConfig::default());
        let ws = &mut self.analysis;
        let fates = with_solvers!(self, |plain, tangent| fill(
            &mut cat, &sys, plain, tangent, usual, extra, &cfg, ws
        ));
        Ok((cat, fates))
    }

    /// Adds response `r` at `omega` to `catalog`, its periodic cycle refined by Newton with this
    /// workspace's solvers ([`Catalog::add_refined`]): how a usual start enters a catalog.
    pub fn add_refined(
        &mut self,
        catalog: &mut Catalog<12>,
        params: &Params,
        omega: f64,
        r: Response<12>,
    ) -> Result<(usize, bool), ModelError> {
        let sys = FaceGear::new(params, omega)?;
        Ok(with_solvers!(self, |plain, tangent| catalog.add_refined(&sys, plain, tangent, r)))
    }

    /// The multiplier `which`, `(re, im)`, of the period-`n` orbit nearest `x` at `omega`
    /// (`facegear_core::analysis::bifurcation::orbit_multiplier`: Newton, then the monodromy's
    /// eigenvalues), with fresh solvers of this workspace's settings (copies of its own, which
    /// it leaves as they are); `None` when Newton fails or there is no such multiplier.
    pub fn orbit_multiplier(
        &mut self,
        params: &Params,
        omega: f64,
        x: &State,
        n: u32,
        which: Crossing,
    ) -> Option<(f64, f64)> {
        use facegear_core::analysis::bifurcation::orbit_multiplier;
        use facegear_core::continuation::Shooter;
        let sys = FaceGear::new(params, omega).ok()?;
        with_solvers!(self, |plain, tangent| orbit_multiplier(
            &sys,
            &mut Shooter::new(plain.clone(), tangent.clone()),
            x,
            n,
            which
        ))
    }

    /// The period-`n` orbit nearest `x` at `omega` persists: stable, of least period `n`
    /// (`facegear_core::analysis::bifurcation::orbit_persists`), with fresh solvers of this
    /// workspace's settings.
    pub fn orbit_persists(&mut self, params: &Params, omega: f64, x: &State, n: u32) -> bool {
        use facegear_core::analysis::bifurcation::orbit_persists;
        use facegear_core::continuation::Shooter;
        let Ok(sys) = FaceGear::new(params, omega) else { return false };
        with_solvers!(self, |plain, tangent| orbit_persists(
            &sys,
            &mut Shooter::new(plain.clone(), tangent.clone()),
            x,
            n
        ))
    }
}

impl Workspace {
    /// Where one start `x0` at `omega` goes against a frozen attractor catalog
    /// ([`facegear_core::attractors::Catalog::classify_start`] with this workspace's solvers, the clearance set as
    /// [`Self::run`] sets it): captured early by a known attractor, or analysed in full.
    pub fn classify_start(
        &mut self,
        catalog: &facegear_core::attractors::Catalog<12>,
        params: &Params,
        omega: f64,
        x0: &State,
        cfg: &ResponseConfig,
    ) -> Result<facegear_core::attractors::Outcome<12>, ModelError> {
        let sys = FaceGear::new(params, omega)?;
        let mut cfg = *cfg;
        cfg.clearance = sys.clearance().or(Some(params.b));
        let ws = &mut self.analysis;
        Ok(with_solvers!(self, |plain, tangent| catalog
            .classify_start(&sys, plain, tangent, x0, &cfg, ws)))
    }
}

/// The parameter set of one job: the plan's, with the job's parameter-axis values applied (its
/// backlash is applied by `Workspace::job_params`).
pub(crate) fn job_base(plan: &Plan, job: &facegear_planner::Job) -> facegear_core::Params {
    let mut p = plan.params.clone();
    plan.grid.apply(&mut p, job);
    p
}

/// Appends the section points of response `r` of `job` to `points` (the plan's output states,
/// the job's axis columns `axes`, and `attractor` in multi-start datasets): the one place a
/// points row is built.
pub(crate) fn push_section_points(
    points: &mut PointsBatch,
    plan: &Plan,
    job: &facegear_planner::Job,
    axes: &[(String, f64)],
    r: &Response<12>,
    attractor: Option<u32>,
) {
    let mut values = vec![0.0; plan.output.states.len()];
    let direction = job.direction.as_str();
    for (k, x) in r.poincare.iter().enumerate() {
        for (v, &i) in values.iter_mut().zip(&plan.output.states) {
            *v = x[i];
        }
        points.push(
            job.job_id,
            job.omega,
            job.backlash,
            direction,
            r.first_section + k as u32,
            &values,
        );
        points.push_axes(axes);
        if let Some(a) = attractor {
            points.push_attractor(a);
        }
    }
}

/// Where a class goes in a list of counts: `period-N` by N (period-2 before period-14), then the
/// other classes by name.
pub fn class_order(class: &str) -> (u8, u32, &str) {
    match class.strip_prefix("period-").and_then(|n| n.parse::<u32>().ok()) {
        Some(n) => (0, n, ""),
        None => (1, 0, class),
    }
}

/// `period-1 3, period-2 1, period-14 2, chaotic 4`: class counts in [`class_order`].
pub fn class_counts_line<'a>(counts: impl Iterator<Item = (&'a str, u64)>) -> String {
    let mut v: Vec<(&str, u64)> = counts.collect();
    v.sort_by(|a, b| class_order(a.0).cmp(&class_order(b.0)));
    v.iter().map(|(k, n)| format!("{k} {n}")).collect::<Vec<_>>().join(", ")
}

/// The `contact` value of a job that did not finish its window (`diverged`, `failed`): its
/// contact fractions are missing (null), so it has no contact class. The same string in a
/// summary row and in `response --json`.
pub const CONTACT_UNCLASSIFIED: &str = "unclassified";

/// The class, period, contact class and contact fractions of a job as a summary row and
/// `response` report them: a `failed` job is `unclassified` (period 0), a `diverged` one
/// `diverged`; neither has a contact class (`unclassified`) nor fractions (`None`).
pub fn job_class(r: &Response<12>) -> (String, u32, String, Option<ContactFractions>) {
    match r.status {
        ResponseStatus::Ok => (
            r.class.as_str().into_owned(),
            r.period,
            r.contact.as_str().to_string(),
            Some(r.contact_fractions),
        ),
        ResponseStatus::Diverged => {
            ("diverged".into(), r.period, CONTACT_UNCLASSIFIED.into(), None)
        }
        ResponseStatus::Failed(_) => ("unclassified".into(), 0, CONTACT_UNCLASSIFIED.into(), None),
    }
}

/// The `message` of a job (the same text in a summary row and in `response`): the failure
/// text, where and why a diverged job diverged, or a note that λ left the poly7 fit range.
pub fn job_message(params: &Params, omega: f64, r: &Response<12>) -> Option<String> {
    match r.status {
        ResponseStatus::Failed(ref m) => Some(m.clone()),
        ResponseStatus::Diverged => Some(diverged_message(omega, r)),
        ResponseStatus::Ok => {
            let notes: Vec<String> =
                [poly_range_note(params, r.lam_min, r.lam_max), unsettled_note(r)]
                    .into_iter()
                    .flatten()
                    .collect();
            (!notes.is_empty()).then(|| notes.join("; "))
        }
    }
}

/// Where (τ, section k) and why (which state, how large) a job diverged.
fn diverged_message(omega: f64, r: &Response<12>) -> String {
    let period = 2.0 * std::f64::consts::PI / omega;
    let t = r.final_time;
    let k = (t / period).floor().max(0.0) as u64;
    let x = &r.final_state;
    let (i, big) = x
        .iter()
        .enumerate()
        .map(|(i, v)| (i, if v.is_finite() { v.abs() } else { f64::INFINITY }))
        .fold((0, 0.0f64), |(bi, bv), (i, v)| if v > bv { (i, v) } else { (bi, bv) });
    let name = STATE_NAMES.get(i).copied().unwrap_or("?");
    let why = if !big.is_finite() {
        format!("the state became non-finite (`{name}`)")
    } else if big >= DIVERGENCE_BOUND {
        format!("|{name}| = {big:.3e} passed the divergence bound {DIVERGENCE_BOUND:e}")
    } else {
        format!(
            "the solver's step size collapsed while the state grew (largest |x| = {big:.3e}, in `{name}`), or the tangent vector overflowed"
        )
    };
    let phase =
        if k < r.first_section as u64 { "in the transient" } else { "in the recorded window" };
    format!("diverged at tau = {t:.6} (section k = {k}, {phase}): {why}")
}

/// For the polynomial mesh: a note when the trajectory left the fit's range (docs/model.md: the fit
/// means nothing there).
pub fn poly_range_note(p: &Params, lam_min: Option<f64>, lam_max: Option<f64>) -> Option<String> {
    let (lam_min, lam_max) = (lam_min?, lam_max?);
    if p.backlash == BacklashModel::Poly7 && (lam_max > p.poly_range || lam_min < -p.poly_range) {
        Some(format!(
            "lam left the poly7 fit range [-{L}, {L}] (lam in [{lam_min:.3}, {lam_max:.3}])",
            L = p.poly_range
        ))
    } else {
        None
    }
}

/// The driver's settings from the sweep's `[analysis]` settings.
pub fn response_config(a: &AnalysisSettings, keep_samples: bool) -> ResponseConfig {
    let mut cfg = ResponseConfig {
        transient_periods: a.transient_periods,
        record_periods: a.record_periods,
        max_transient_periods: Some(a.max_transient_periods),
        samples_per_period: a.samples_per_period,
        lyapunov: a.lyapunov,
        keep_samples,
        ..ResponseConfig::default()
    };
    cfg.classify.period.max_period = a.max_period;
    cfg
}

/// The `message` of a completed row whose window was not settled (the cap was reached).
pub fn unsettled_note(r: &Response<12>) -> Option<String> {
    (r.settled == Some(false)).then(|| match r.classification.undecided {
        Some(Undecided::Expanding) => format!(
            "not settled: after {} transient periods (max_transient_periods) the set was \
                 still expanding steadily (exponent positive beyond its error, the 0-1 test and \
                 the spectrum regular: an orbit or torus being left); the class is the best \
                 guess from the last window",
            r.transient_used
        ),
        Some(_) => format!(
            "not settled: after {} transient periods (max_transient_periods) the exponent \
                 was still within its error of the quasi-periodic/chaotic threshold; the class \
                 is the best guess from the pooled windows",
            r.transient_used
        ),
        None => format!(
            "not settled: the section was still converging or drifting after {} transient \
                 periods (max_transient_periods); the class is the best guess from the last \
                 window",
            r.transient_used
        ),
    })
}

/// A job's catalog with one method's solvers: the usual start's response (its cycle refined),
/// then each further start in order.
#[allow(clippy::too_many_arguments)] // the catalog, the model, the method's two solvers, the starts
fn fill<const M: usize, P, T>(
    cat: &mut Catalog<12>,
    sys: &FaceGear,
    plain: &mut P,
    tangent: &mut T,
    usual: &Response<12>,
    extra: &[State],
    cfg: &ResponseConfig,
    ws: &mut facegear_core::response::ResponseWorkspace,
) -> Vec<Fate>
where
    P: facegear_core::solver::Solver<12> + Clone,
    T: facegear_core::solver::Solver<M> + Clone,
    for<'a> facegear_core::analysis::lyapunov::Tangent<'a, FaceGear>:
        facegear_core::ForcedSystem<M> + facegear_core::analysis::lyapunov::TangentState<12, M>,
{
    cat.add_refined(sys, plain, tangent, usual.clone());
    extra.iter().map(|x| cat.run_start(sys, plain, tangent, x, cfg, ws)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// issue 12, item 14: the class counts in the log were sorted as text.
    #[test]
    fn class_counts_are_sorted_by_period_then_name() {
        let counts = [("period-14", 2), ("chaotic", 4), ("period-2", 1), ("period-1", 3)];
        assert_eq!(
            class_counts_line(counts.into_iter()),
            "period-1 3, period-2 1, period-14 2, chaotic 4"
        );
    }
}
