//! `facegear response`: one operating point — trajectory, Poincaré points, spectrum, class and
//! its evidence, tooth contact — as a human summary, one JSON object, and/or the six-panel figure.

use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use facegear_core::model::STATE_NAMES;
use facegear_core::response::Response;
use facegear_core::Params;
use facegear_planner::{load_params, AnalysisSettings, Method, SolverSettings};
use serde_json::{json, Value};

use crate::cli::ResponseArgs;
use crate::failure::bad_input;
use crate::job::{response_config, Workspace};
use crate::manifest::{params_json, GIT_REVISION, VERSION};
use crate::plot::{response_figure, ResponseFigure};

/// Runs `facegear response`.
pub fn run(args: &ResponseArgs) -> anyhow::Result<ExitCode> {
    let params = match &args.params {
        Some(path) => load_params(path)?,
        None => Params::default(),
    };
    if !(args.omega.is_finite() && args.omega > 0.0) {
        bad_input!("--omega must be a finite number > 0, got {}", args.omega);
    }
    if let Some(b) = args.backlash {
        if !(b.is_finite() && b >= 0.0) {
            bad_input!("--backlash (the dimensionless half backlash) must be a finite number >= 0, got {b}");
        }
    }
    if args.record < 8 {
        bad_input!("--record must be at least 8 periods, got {}", args.record);
    }
    let steps_per_period =
        args.steps_per_period.unwrap_or(SolverSettings::default().steps_per_period);
    if steps_per_period < 4 {
        bad_input!("--steps-per-period must be at least 4, got {steps_per_period}");
    }
    if args.solver.0.is_fixed_step() && args.steps_per_period.is_some() && args.max_step.is_some() {
        bad_input!(
            "{} takes either --steps-per-period (fixed) or --max-step (steps per period from ω_h), not both",
            args.solver.0.as_str()
        );
    }
    if let Some(h) = args.max_step {
        if !(1e-4..=10.0).contains(&h) {
            bad_input!("--max-step must be in [1e-4, 10], got {h}");
        }
    }
    if !(args.rtol.is_finite() && args.rtol > 0.0 && args.rtol < 1.0) {
        bad_input!("--rtol must be in (0, 1), got {}", args.rtol);
    }
    if !(args.atol.is_finite() && args.atol > 0.0) {
        bad_input!("--atol must be > 0, got {}", args.atol);
    }
    let method = args.solver.0;
    let solver = SolverSettings {
        method,
        steps_per_period,
        max_step: args.max_step,
        rtol: args.rtol,
        atol: args.atol,
        ..SolverSettings::default()
    };
    let analysis = AnalysisSettings {
        transient_periods: args.transient,
        record_periods: args.record,
        max_period: 32.min(args.record / 2),
        ..AnalysisSettings::default()
    };
    let backlash = args.backlash.unwrap_or(params.b);
    let mut ws = Workspace::new(&solver);
    let job_params = ws.job_params(&params, backlash).map_err(crate::failure::bad)?;
    let cfg = response_config(&analysis, args.out.is_some());
    let r = ws.run(&job_params, args.omega, None, &cfg).map_err(crate::failure::bad)?;

    let steps_used = ws.steps_per_period_used();
    let report = report_json(args, &job_params, backlash, method, steps_used, &r);
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print!("{}", summary_text(args, backlash, &r));
    }
    if let Some(dir) = &args.out {
        write_outputs(dir, &report, args, backlash, &r)?;
        if !args.json {
            println!("wrote {}", dir.join("response.png").display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn lle_text(lle: Option<f64>) -> String {
    lle.map(|v| format!("{v:+.4e}")).unwrap_or_else(|| "n/a".into())
}

/// The human summary: the class and the evidence behind it.
fn summary_text(args: &ResponseArgs, backlash: f64, r: &Response<12>) -> String {
    let mut s = String::new();
    let e = &r.evidence;
    let _ = writeln!(
        s,
        "omega_h = {}, b = {backlash}, solver = {}",
        args.omega,
        args.solver.0.as_str()
    );
    let _ = writeln!(s, "class: {}  ({})", r.class, r.classification.reason);
    let _ = writeln!(
        s,
        "status: {}{}",
        r.status.as_str(),
        r.status.message().map(|m| format!(" — {m}")).unwrap_or_default()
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
    let f = &r.contact_fractions;
    let _ = writeln!(
        s,
        "tooth contact: {} (time fractions: drive side {:.3}, separated {:.3}, back side {:.3})",
        r.contact.as_str(),
        f.drive,
        f.separation,
        f.back
    );
    let _ = writeln!(s, "lam: min {:.4}, max {:.4}, rms {:.4}", r.lam_min, r.lam_max, r.lam_rms);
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

/// The `--json` object (CONTRACT.md: at least omega, backlash, solver, class, period, lle,
/// contact, poincare, stats).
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
    json!({
        "omega": args.omega,
        "backlash": backlash,
        "solver": method.as_str(),
        "class": r.class.as_str(),
        "period": r.period,
        "lle": r.lle,
        "lle_method": r.lle_method.map(|m| m.as_str()),
        "contact": r.contact.as_str(),
        "contact_fractions": { "drive": r.contact_fractions.drive, "separation": r.contact_fractions.separation, "back": r.contact_fractions.back },
        "status": r.status.as_str(),
        "message": r.status.message(),
        "evidence": {
            "reason": r.classification.reason,
            "disagreement": r.classification.disagreement,
            "period_detected": e.period,
            "points": e.points,
            "distinct_points": e.distinct_points,
            "zero_one_k": e.zero_one_k,
            "spectral_lines": e.line_count,
            "broadband_fraction": e.broadband_fraction,
        },
        "lam_min": r.lam_min, "lam_max": r.lam_max, "lam_rms": r.lam_rms,
        "spectrum_lines": r.lines.iter().map(|l| [l.freq, l.amplitude]).collect::<Vec<_>>(),
        "state_names": STATE_NAMES,
        "first_section": r.first_section,
        "poincare": r.poincare.iter().map(|x| x.iter().copied().collect::<Vec<f64>>()).collect::<Vec<_>>(),
        "stats": {
            "steps": st.steps, "rhs_evals": st.rhs_evals, "jacobians": st.jacobians,
            "lu_factorizations": st.lu_factorizations, "rejected": st.rejected, "crossings": st.crossings,
        },
        "settings": {
            "transient_periods": args.transient, "record_periods": args.record,
            "steps_per_period": steps_used.or(args.steps_per_period).unwrap_or(SolverSettings::default().steps_per_period),
            "steps_per_period_used": steps_used, "max_step": args.max_step, "rtol": args.rtol, "atol": args.atol,
        },
        "params": params_json(params),
        "engine": { "version": VERSION, "git_revision": GIT_REVISION },
    })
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
    let png =
        response_figure(&fig).map_err(|e| anyhow::anyhow!("rendering the response figure: {e}"))?;
    write_file(&dir.join("response.png"), &png)?;
    write_file(&dir.join("response.json"), serde_json::to_string_pretty(report)?.as_bytes())?;
    write_file(&dir.join("samples.csv"), csv.as_bytes())?;
    write_file(&dir.join("poincare.csv"), sec_csv.as_bytes())?;
    write_file(&dir.join("spectrum.csv"), spec_csv.as_bytes())?;
    Ok(())
}

fn write_file(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}
