//! `facegear response`: one operating point — trajectory, Poincaré points, spectrum, class and
//! its evidence, tooth contact — as a human summary, one JSON object, and/or the six-panel figure.

use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use facegear_core::model::STATE_NAMES;
use facegear_core::response::Response;
use facegear_core::Params;
use facegear_planner::{
    limits, load_param_set, speed_factor, AnalysisSettings, Method, ParamSet, SolverSettings,
};
use serde_json::{json, Value};

use crate::cli::{ResponseArgs, RunFlags};
use crate::failure::bad_input;
use crate::job::{job_class, job_message, response_config, Workspace};
use crate::manifest::{params_json, GIT_REVISION, VERSION};
use crate::plot::{response_figure, ResponseFigure, RESPONSE_SIZE};

/// What the [`RunFlags`] of one operating point resolve to, checked: the parameter set, the
/// half backlash in force, the `[solver]` and `[analysis]` settings a sweep would have.
pub(crate) struct RunSettings {
    /// The parameter set (`--params`, or the built-in one).
    pub set: ParamSet,
    /// The half backlash (`--backlash`, else the set's `b`).
    pub backlash: f64,
    /// The solver settings.
    pub solver: SolverSettings,
    /// The analysis settings.
    pub analysis: AnalysisSettings,
}

/// The parameter set of `--params` (or the built-in one): read before anything else, since a
/// physical speed needs it.
pub(crate) fn load_params(flags: &RunFlags) -> anyhow::Result<ParamSet> {
    Ok(match &flags.params {
        Some(path) => load_param_set(path)?,
        None => ParamSet::default(),
    })
}

/// Checks the flags (bad input, exit 2, naming the flag) and resolves them.
pub(crate) fn run_settings(flags: &RunFlags, set: ParamSet) -> anyhow::Result<RunSettings> {
    check_flags(flags)?;
    let steps_per_period =
        flags.steps_per_period.unwrap_or(SolverSettings::default().steps_per_period);
    if flags.solver.0.is_fixed_step()
        && flags.steps_per_period.is_some()
        && flags.max_step.is_some()
    {
        bad_input!(
            "{} takes either --steps-per-period (fixed) or --max-step (steps per period from ω_h), not both",
            flags.solver.0.as_str()
        );
    }
    if flags.solver.0.needs_dead_zone()
        && set.params.backlash == facegear_core::BacklashModel::Poly7
    {
        bad_input!(
            "--solver {} propagates the exact dead zone only (it is piecewise linear), but the parameter set's backlash = \"poly7\"",
            flags.solver.0.as_str()
        );
    }
    if let Some(Err(m)) = flags.backlash.map(|b| set.check_backlash(b)) {
        bad_input!("--backlash {m}");
    }
    let solver = SolverSettings {
        method: flags.solver.0,
        steps_per_period,
        max_step: flags.max_step,
        rtol: flags.rtol,
        atol: flags.atol,
        ..SolverSettings::default()
    };
    let max_transient = flags.max_transient.unwrap_or(flags.transient.saturating_mul(10));
    if max_transient < flags.transient {
        bad_input!(
            "--max-transient must be >= --transient = {}, got {max_transient}",
            flags.transient
        );
    }
    let analysis = AnalysisSettings {
        max_transient_periods: max_transient,
        transient_periods: flags.transient,
        record_periods: flags.record,
        max_period: 32.min(flags.record / 2),
        ..AnalysisSettings::default()
    };
    let backlash = flags.backlash.unwrap_or(set.params.b);
    Ok(RunSettings { set, backlash, solver, analysis })
}

/// `--omega` against the sweep file's limit of `omega` (exit 2 naming the flag).
pub(crate) fn check_omega(omega: f64) -> anyhow::Result<()> {
    if let Err(m) = limits::OMEGA.check(omega) {
        bad_input!("{} {m}", limits::OMEGA.flag);
    }
    Ok(())
}

/// Runs `facegear response`.
pub fn run(args: &ResponseArgs) -> anyhow::Result<ExitCode> {
    let set = load_params(&args.run)?;
    let speed = physical_speed(args, &set)?;
    let resolved;
    let args = match speed {
        Some(sp) => {
            resolved = ResponseArgs { omega: sp.omega, ..args.clone() };
            &resolved
        }
        None => args,
    };
    check_omega(args.omega)?;
    let RunSettings { set, backlash, solver, analysis } = run_settings(&args.run, set)?;
    let params = set.params;
    let method = solver.method;
    let mut ws = Workspace::new(&solver);
    let job_params = ws.job_params(&params, backlash).map_err(crate::failure::bad)?;
    let cfg = response_config(&analysis, args.out.is_some());
    let r = ws.run(&job_params, args.omega, None, &cfg).map_err(crate::failure::bad)?;

    let steps_used = ws.steps_per_period_used();
    let mut report = report_json(args, &job_params, backlash, method, steps_used, &r);
    if let Some(sp) = speed {
        report["speed"] = json!({ sp.key: sp.value, "omega_n": sp.omega_n, "z1": sp.z1 });
    }
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print!("{}", summary_text(args, &job_params, backlash, &r));
    }
    if let Some(dir) = &args.out {
        write_outputs(dir, &report, args, backlash, &r)?;
        if !args.json {
            for format in args.format.list() {
                println!(
                    "wrote {}",
                    dir.join(format!("response.{}", format.extension())).display()
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// ω_h given as a physical speed (`--rpm` or `--mesh-hz`), converted with the physical set's
/// time scale (the same conversion as the `rpm` / `mesh_hz` grid axes).
#[derive(Debug, Clone, Copy)]
struct PhysicalSpeed {
    key: &'static str,
    value: f64,
    omega_n: f64,
    z1: f64,
    omega: f64,
}

fn physical_speed(args: &ResponseArgs, set: &ParamSet) -> anyhow::Result<Option<PhysicalSpeed>> {
    let (key, flag, value) = match (args.rpm, args.mesh_hz) {
        (Some(v), _) => ("rpm", "--rpm", v),
        (None, Some(v)) => ("mesh_hz", "--mesh-hz", v),
        (None, None) => return Ok(None),
    };
    if !(value.is_finite() && value > 0.0) {
        bad_input!("{flag} must be a finite number > 0, got {value}");
    }
    let Some(phys) = &set.physical else {
        bad_input!(
            "{flag} needs a physical parameter set (--params FILE with a [physical] table or the physical keys) to convert to omega_h"
        );
    };
    let omega_n = phys.omega_n();
    let omega = value * speed_factor(key, phys.z1, omega_n);
    Ok(Some(PhysicalSpeed { key, value, omega_n, z1: phys.z1, omega }))
}

/// The flags' ranges: the same table ([`limits`]) the sweep file's keys are checked against.
fn check_flags(flags: &RunFlags) -> anyhow::Result<()> {
    let reals = [
        (&limits::BACKLASH, flags.backlash),
        (&limits::MAX_STEP, flags.max_step),
        (&limits::RTOL, Some(flags.rtol)),
        (&limits::ATOL, Some(flags.atol)),
    ];
    for (limit, value) in reals {
        if let Some(Err(m)) = value.map(|v| limit.check(v)) {
            bad_input!("{} {m}", limit.flag);
        }
    }
    let ints = [
        (&limits::TRANSIENT_PERIODS, Some(flags.transient)),
        (&limits::RECORD_PERIODS, Some(flags.record)),
        (&limits::STEPS_PER_PERIOD, flags.steps_per_period),
    ];
    for (limit, value) in ints {
        if let Some(Err(m)) = value.map(|v| limit.check(i64::from(v))) {
            bad_input!("{} {m}", limit.flag);
        }
    }
    Ok(())
}

fn lle_text(lle: Option<f64>) -> String {
    lle.map(|v| format!("{v:+.4e}")).unwrap_or_else(|| "n/a".into())
}

/// The human summary: the class and the evidence behind it.
fn summary_text(args: &ResponseArgs, params: &Params, backlash: f64, r: &Response<12>) -> String {
    let mut s = String::new();
    let e = &r.evidence;
    let _ = writeln!(
        s,
        "omega_h = {}, b = {backlash}, solver = {}",
        args.omega,
        args.run.solver.0.as_str()
    );
    let (class, _, contact, fractions) = job_class(r);
    let _ = writeln!(s, "class: {class}  ({})", r.classification.reason);
    let _ = writeln!(
        s,
        "status: {}{}",
        r.status.as_str(),
        job_message(params, args.omega, r).map(|m| format!(" — {m}")).unwrap_or_default()
    );
    let _ = writeln!(
        s,
        "evidence: lle = {} per unit tau{}, 0-1 test K = {}, distinct section points = {} of {}, spectral lines = {}, broadband fraction = {}",
        lle_text(r.lle),
        r.lle_method.map(|m| format!(" ({})", m.as_str())).unwrap_or_default(),
        e.zero_one_k.map(|k| format!("{k:.3}")).unwrap_or_else(|| "n/a".into()),
        e.distinct_points,
        e.points,
        e.line_count,
        e.broadband_fraction.map(|b| format!("{b:.2e}")).unwrap_or_else(|| "n/a".into()),
    );
    if r.classification.disagreement {
        let _ =
            writeln!(s, "note: the evidence disagrees; the class follows the Lyapunov exponent");
    }
    match fractions {
        Some(f) => {
            let _ = writeln!(
                s,
                "tooth contact: {contact} (time fractions: drive side {:.3}, separated {:.3}, back side {:.3})",
                f.drive, f.separation, f.back
            );
        }
        None => {
            let _ = writeln!(s, "tooth contact: {contact} (the window was not completed)");
        }
    }
    let num = |v: Option<f64>| v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.4}"));
    let _ =
        writeln!(s, "lam: min {}, max {}, rms {}", num(r.lam_min), num(r.lam_max), num(r.lam_rms));
    let _ = writeln!(
        s,
        "settled: {} after {} transient periods{}",
        r.settled.map_or("n/a", |b| if b { "yes" } else { "no (cap reached)" }),
        r.transient_used,
        r.floquet
            .as_ref()
            .and_then(|f| f.critical())
            .map(|(re, im)| format!(
                ", critical multiplier {re:+.5} {im:+.5}i (|mu| = {:.5})",
                re.hypot(im)
            ))
            .unwrap_or_default()
    );
    let lines: Vec<String> =
        r.lines.iter().take(6).map(|l| format!("{:.4} ({:.3e})", l.freq, l.amplitude)).collect();
    let _ = writeln!(s, "spectrum lines (f/omega_h, amplitude): {}", lines.join(", "));
    if let Some(p) = r.poincare.first() {
        let _ = writeln!(
            s,
            "first section point (k = {}): lam = {:.10}, dlam = {:.10}",
            r.first_section, p[5], p[11]
        );
    }
    let st = r.stats;
    let _ = writeln!(
        s,
        "work: {} steps, {} rhs evals, {} jacobians, {} LU, {} rejected, {} kink crossings",
        st.steps, st.rhs_evals, st.jacobians, st.lu_factorizations, st.rejected, st.crossings
    );
    s
}

/// The `--json` object (docs/reference/commands.md: at least omega, backlash, solver, class,
/// period, lle, contact, poincare, stats).
fn report_json(
    args: &ResponseArgs,
    params: &Params,
    backlash: f64,
    method: Method,
    steps_used: Option<u32>,
    r: &Response<12>,
) -> Value {
    let e = &r.evidence;
    let st = r.stats;
    let (class, period, contact, fractions) = job_class(r);
    let fractions =
        fractions.map(|f| json!({ "drive": f.drive, "separation": f.separation, "back": f.back }));
    json!({
        "omega": args.omega,
        "backlash": backlash,
        "solver": method.as_str(),
        "class": class,
        "period": period,
        "lle": r.lle,
        "lle_method": r.lle_method.map(|m| m.as_str()),
        "lle_err": r.lle_err,
        "settled": r.settled,
        "transient_used": r.transient_used,
        "multipliers": r.floquet.as_ref().map(|f| f.multipliers.iter().map(|&(re, im)| [re, im]).collect::<Vec<_>>()),
        "contact": contact,
        "lam_mean": r.load.lam_mean,
        "lam_std": r.load.lam_std,
        "lam_pp": r.load.lam_pp,
        "dlf": r.load.dlf,
        "contact_fractions": fractions,
        "status": r.status.as_str(),
        "message": job_message(params, args.omega, r),
        "evidence": {
            "reason": r.classification.reason,
            "disagreement": r.classification.disagreement,
            "period_detected": e.period,
            "points": e.points,
            "distinct_points": e.distinct_points,
            "section_scale": e.section_scale,
            "section_tolerance": e.section_tolerance,
            "zero_one_k": e.zero_one_k,
            "spectral_lines": e.line_count,
            "broadband_fraction": e.broadband_fraction,
        },
        "lam_min": finite(r.lam_min), "lam_max": finite(r.lam_max), "lam_rms": finite(r.lam_rms),
        "spectrum_lines": r.lines.iter().map(|l| [l.freq, l.amplitude]).collect::<Vec<_>>(),
        "state_names": STATE_NAMES,
        "first_section": r.first_section,
        "poincare": r.poincare.iter().map(|x| x.iter().copied().collect::<Vec<f64>>()).collect::<Vec<_>>(),
        "stats": {
            "steps": st.steps, "rhs_evals": st.rhs_evals, "jacobians": st.jacobians,
            "lu_factorizations": st.lu_factorizations, "rejected": st.rejected, "crossings": st.crossings,
        },
        "settings": {
            "transient_periods": args.run.transient, "record_periods": args.run.record,
            "steps_per_period": steps_used.or(args.run.steps_per_period).unwrap_or(SolverSettings::default().steps_per_period),
            "steps_per_period_used": steps_used, "max_step": args.run.max_step, "rtol": args.run.rtol, "atol": args.run.atol,
        },
        "params": params_json(params),
        "engine": { "version": VERSION, "git_revision": GIT_REVISION },
    })
}

/// A number for JSON: `None` (null) when it is missing (NaN or infinite).
fn finite(v: Option<f64>) -> Option<f64> {
    v.filter(|v| v.is_finite())
}

/// `DIR/response.png`, `DIR/response.json`, and the data behind the figure as CSV.
fn write_outputs(
    dir: &Path,
    report: &Value,
    args: &ResponseArgs,
    backlash: f64,
    r: &Response<12>,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let samples = r.samples.as_ref();
    let mut fig = ResponseFigure {
        omega: args.omega,
        backlash: Some(backlash),
        class: r.class.as_str().into_owned(),
        lle: r.lle,
        history_periods: Some(8.0),
        poincare_lam: r.poincare.iter().map(|x| x[5]).collect(),
        poincare_dlam: r.poincare.iter().map(|x| x[11]).collect(),
        spectrum_max_freq: 4.0,
        ..ResponseFigure::default()
    };
    let mut csv = String::from("tau,lam,dlam,ddlam\n");
    if let Some(s) = samples {
        for i in 0..s.displacement.len() {
            let tau = s.t0 + i as f64 * s.dt;
            fig.tau.push(tau);
            fig.lam.push(s.displacement[i]);
            fig.dlam.push(s.velocity[i]);
            fig.ddlam.push(s.acceleration[i]);
            let _ = writeln!(
                csv,
                "{tau},{},{},{}",
                s.displacement[i], s.velocity[i], s.acceleration[i]
            );
        }
    }
    let mut spec_csv = String::from("freq_over_omega_h,amplitude\n");
    if let Some(sp) = &r.spectrum {
        for (j, a) in sp.amplitudes.iter().enumerate() {
            let f = j as f64 * sp.freq_step;
            fig.spectrum_freq.push(f);
            fig.spectrum_amp.push(*a);
            let _ = writeln!(spec_csv, "{f},{a}");
        }
    }
    let mut sec_csv = format!("k,{}\n", STATE_NAMES.join(","));
    for (k, x) in r.poincare.iter().enumerate() {
        let vals: Vec<String> = x.iter().map(|v| v.to_string()).collect();
        let _ = writeln!(sec_csv, "{},{}", r.first_section as usize + k, vals.join(","));
    }
    for format in args.format.list() {
        let bytes = response_figure(&fig, format, args.size.unwrap_or(RESPONSE_SIZE))
            .map_err(|e| anyhow::anyhow!("rendering the response figure: {e}"))?;
        write_file(&dir.join(format!("response.{}", format.extension())), &bytes)?;
    }
    write_file(&dir.join("response.json"), serde_json::to_string_pretty(report)?.as_bytes())?;
    write_file(&dir.join("samples.csv"), csv.as_bytes())?;
    write_file(&dir.join("poincare.csv"), sec_csv.as_bytes())?;
    write_file(&dir.join("spectrum.csv"), spec_csv.as_bytes())?;
    Ok(())
}

fn write_file(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}
