//! `manifest.json`: what a dataset is — the sweep file as given and as resolved (every
//! parameter), solver and analysis settings, engine version, git revision, timing, counts.

use std::time::{SystemTime, UNIX_EPOCH};

use facegear_core::response::{ResponseConfig, FLOQUET_REL_TOL, FLOQUET_TAIL};
use facegear_core::Params;
use facegear_planner::{Plan, SolverSettings};
use serde_json::{json, Value};

use crate::output::Shard;

/// The engine version.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
/// The git revision the binary was built from (`-dirty` when the tree had changes).
pub const GIT_REVISION: &str = env!("FACEGEAR_GIT_REV");

/// Jobs per class and per status (read part by part: [`crate::dataset::summary_counts`]).
pub use crate::dataset::SummaryCounts as Counts;

/// `period-1 120, chaotic 3, …` for log lines.
pub fn counts_line(c: &Counts) -> String {
    crate::job::class_counts_line(c.class.iter().map(|(k, v)| (k.as_str(), *v)))
}

/// Every dimensionless parameter, by its contract key.
pub fn params_json(p: &Params) -> Value {
    json!({
        "alpha_deg": p.alpha_deg, "delta_deg": p.delta_deg, "mu1": p.mu1, "mu2": p.mu2,
        "kappa_y1": p.kappa_y1, "zeta_y1": p.zeta_y1, "kappa_z1": p.kappa_z1, "zeta_z1": p.zeta_z1,
        "kappa_y2": p.kappa_y2, "zeta_y2": p.zeta_y2, "kappa_z2": p.kappa_z2, "zeta_z2": p.zeta_z2,
        "kappa_x2": p.kappa_x2, "zeta_x2": p.zeta_x2, "zeta_m": p.zeta_m,
        "eps": p.eps, "theta_k": p.theta_k, "f1m": p.f1m, "f1v_amp": p.f1v_amp, "f1v_phase": p.f1v_phase,
        "e_bar": p.e_bar, "theta_e": p.theta_e, "b": p.b,
        "backlash": p.backlash.as_str(), "rot_coupling": p.rot_coupling.as_str(),
        "poly_range": p.poly_range, "poly_coeffs": p.poly_coeffs,
    })
}

/// The `[solver]` settings as resolved.
pub fn solver_json(s: &SolverSettings) -> Value {
    json!({
        "method": s.method.as_str(), "steps_per_period": s.steps_per_period, "max_step": s.max_step,
        "rtol": s.rtol, "atol": s.atol, "max_steps": s.max_steps,
    })
}

/// The manifest of a sweep's dataset (`finished`/`counts` once complete).
pub fn sweep_manifest(
    plan: &Plan,
    shard: Shard,
    threads: usize,
    started: &str,
    finished: Option<&str>,
    counts: Option<&Counts>,
) -> Value {
    let est = plan.estimate();
    json!({
        "format": "facegear-dataset/1",
        "engine": { "name": "facegear", "version": VERSION, "git_revision": GIT_REVISION },
        "sweep": { "name": plan.name, "description": plan.description, "origin": plan.origin, "text": plan.source_text },
        "resolved": {
            "params": params_json(&plan.params),
            "solver": solver_json(&plan.solver),
            "analysis": {
                "transient_periods": plan.analysis.transient_periods, "record_periods": plan.analysis.record_periods,
                "samples_per_period": plan.analysis.samples_per_period, "max_period": plan.analysis.max_period,
                "lyapunov": plan.analysis.lyapunov,
                "locate": plan.analysis.locate, "locate_tol": plan.analysis.locate_tol,
                "max_transient_periods": plan.analysis.max_transient_periods,
                "lyapunov_method": {
                    "floquet_max_period": ResponseConfig::default().floquet_max_period,
                    "settled_sections": FLOQUET_TAIL, "settled_rel_tol": FLOQUET_REL_TOL,
                    "rule": "a transient whose last sections repeat with period n <= floquet_max_period gets lle = ln(spectral radius of the n-period monodromy matrix) / (n T) (Floquet); any other response the Benettin estimate over lyapunov_warmup + record periods",
                },
            },
            "output": { "dir": plan.output.dir, "states": plan.output.state_names },
            "grid": {
                "omega": plan.grid.omegas, "backlash": plan.grid.backlashes, "direction": plan.grid.direction.as_str(),
                "axes": plan.grid.axes.iter().map(|a| json!({ "key": a.key, "values": a.values })).collect::<Vec<_>>(),
                "columns": plan.grid.column_names(),
                "chain": plan.grid.chain_key(),
                "speed": plan.grid.speed.as_ref().map(|s| json!({
                    "key": s.key, "values": s.values, "omega_per_unit": s.factor,
                    "omega_n_rad_per_s": s.omega_n, "z1": s.z1,
                    "rule": if s.key == "rpm" {
                        "omega_h = 2 pi (rpm / 60) z1 / omega_n (mesh frequency = pinion speed x teeth, over the mesh natural frequency sqrt(km/Me))"
                    } else {
                        "omega_h = 2 pi mesh_hz / omega_n (omega_n = sqrt(km/Me))"
                    },
                })),
            },
            "poly7_refit": "a poly7 job whose half backlash differs from the parameter set's b uses the constrained fit (docs/model.md) for its own b",
        },
        "plan": {
            "fingerprint": plan.fingerprint, "jobs": est.jobs, "units": est.units, "warmup_runs": est.warmup_runs,
            "periods_total": est.periods_total, "units_layout": plan.describe_units(),
        },
        "shard": { "index": shard.index, "count": shard.count },
        "run": { "threads": threads, "started": started, "finished": finished },
        "counts": counts.map(|c| json!({ "class": c.class, "status": c.status })),
    })
}

/// The current UTC time as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn now_rfc3339() -> String {
    let secs =
        SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil-from-days (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z", rem / 3600, (rem % 3600) / 60, rem % 60)
}

#[cfg(test)]
mod tests {
    use std::time::{SystemTime, UNIX_EPOCH};

    /// Seconds since 1970 of a `YYYY-MM-DDTHH:MM:SSZ` stamp, by counting whole years and months
    /// (not the civil-from-days arithmetic under test).
    fn epoch_seconds(t: &str) -> i64 {
        let num = |r: std::ops::Range<usize>| -> i64 { t[r].parse().expect("digits") };
        let (y, mo, d) = (num(0..4), num(5..7), num(8..10));
        let leap = |y: i64| (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
        let mut days: i64 = (1970..y).map(|y| if leap(y) { 366 } else { 365 }).sum();
        let months = [31, if leap(y) { 29 } else { 28 }, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
        days += months[..(mo - 1) as usize].iter().sum::<i64>() + d - 1;
        days * 86_400 + num(11..13) * 3600 + num(14..16) * 60 + num(17..19)
    }

    /// The stamp has the shape `YYYY-MM-DDTHH:MM:SSZ` and is now: within a second of the clock
    /// read just before and after it (a wrong day, month or leap-year rule is off by ≥ 1 day).
    #[test]
    fn timestamps_look_right() {
        let clock = || SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs() as i64;
        let before = clock();
        let t = super::now_rfc3339();
        let after = clock();
        assert_eq!(t.len(), 20, "{t}");
        for (i, c) in t.char_indices() {
            let want = match i {
                4 | 7 => '-',
                10 => 'T',
                13 | 16 => ':',
                19 => 'Z',
                _ => '0',
            };
            assert!(if want == '0' { c.is_ascii_digit() } else { c == want }, "{t} at {i}");
        }
        let s = epoch_seconds(&t);
        assert!(before <= s && s <= after, "{t} is {s}, the clock said {before}..{after}");
        // The counting itself, on dates whose epoch seconds are known (`date -u -d ... +%s`).
        assert_eq!(epoch_seconds("1970-01-01T00:00:00Z"), 0);
        assert_eq!(epoch_seconds("2000-03-01T00:00:00Z"), 951_868_800);
        assert_eq!(epoch_seconds("2026-12-24T03:31:19Z"), 1_798_083_079);
    }
}
