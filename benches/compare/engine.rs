//! The engine's side of the comparison harness (benches/compare/run.sh): the reference job
//! (default face-gear parameters, ω_h = 1.22, 300 transient + 200 recorded periods, one stop per
//! period) integrated with one of the engine's solvers, timed (best of `repeats`), its Poincaré
//! points written to a text file.
//!
//! Usage: `compare_engine METHOD TOL OUT [REPEATS] [--job]` with METHOD `rk4`, `rk6` or `rk8`
//! (the period-locked schemes, TOL = steps per period), `dp5` or `gear` (TOL = rtol, atol = rtol / 100). `--job` also times the full
//! response job (analysis and Lyapunov exponent) with the same solver settings.
//!
//! OUT gets one line `time_s <best seconds> steps <accepted steps> rhs <evaluations>`, one line
//! `extent <12 values>` (range of each state over the recorded window, at every step end), then
//! the section points x(kT), k = 300..=500, one line of 12 values each.

use std::io::Write;
use std::time::Instant;

use facegear_core::model::{FaceGear, State};
use facegear_core::response::{run_response, ResponseConfig};
use facegear_core::solver::{
    Bdf, BdfConfig, Dp5, Dp5Config, NoObserver, Rk4, Rk4Config, Scheme, Solver,
};
use facegear_core::{Params, Region, Vector};

const OMEGA: f64 = 1.22;
const TRANSIENT: u32 = 300;
const RECORD: u32 = 200;

struct Run {
    points: Vec<State>,
    lo: State,
    hi: State,
}

fn trajectory<S: Solver<12>>(sys: &FaceGear, s: &mut S, x0: &State) -> Run {
    use facegear_core::ForcedSystem;
    s.reset(0.0, x0);
    let period = sys.period();
    let mut points = Vec::with_capacity(RECORD as usize + 1);
    for k in 1..=TRANSIENT {
        s.advance(sys, f64::from(k) * period, &mut NoObserver).expect("transient");
    }
    let (mut lo, mut hi) = (*s.state(), *s.state());
    points.push(*s.state());
    for k in TRANSIENT + 1..=TRANSIENT + RECORD {
        let mut obs = |_: f64, _: f64, x: &Vector<12>, _: Region| {
            lo = lo.inf(x);
            hi = hi.sup(x);
        };
        s.advance(sys, f64::from(k) * period, &mut obs).expect("record");
        points.push(*s.state());
    }
    Run { points, lo, hi }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        eprintln!("usage: compare_engine rk4|rk6|rk8|dp5|gear TOL OUT [REPEATS] [--job]");
        std::process::exit(2);
    }
    let method = args[1].as_str();
    let tol: f64 = args[2].parse().expect("TOL is a number");
    let out = &args[3];
    let repeats: usize = args.get(4).and_then(|r| r.parse().ok()).unwrap_or(3);
    let job = args.iter().any(|a| a == "--job");
    let p = Params::default();
    let sys = FaceGear::new(&p, OMEGA).expect("default model");
    let x0 = sys.static_equilibrium();
    let scheme = match method {
        "rk6" => Scheme::Rk6,
        "rk8" => Scheme::Rk8,
        _ => Scheme::Rk4,
    };
    // Interpolated samples, as in the executor's jobs.
    let rk4 = Rk4Config {
        steps_per_period: tol as u32,
        scheme,
        dense_stops: true,
        ..Rk4Config::default()
    };
    let dp5 = Dp5Config { rtol: tol, atol: tol / 100.0, ..Dp5Config::default() };
    let bdf = BdfConfig { rtol: tol, atol: tol / 100.0, ..BdfConfig::default() };
    let mut best = f64::INFINITY;
    let mut run = None;
    let mut stats = Default::default();
    for _ in 0..repeats.max(1) {
        let t0 = Instant::now();
        let (r, st) = match method {
            "rk4" | "rk6" | "rk8" => {
                let mut s = Rk4::<12>::new(rk4);
                let r = trajectory(&sys, &mut s, &x0);
                (r, s.stats())
            }
            "dp5" => {
                let mut s = Dp5::<12>::new(dp5);
                let r = trajectory(&sys, &mut s, &x0);
                (r, s.stats())
            }
            "gear" => {
                let mut s = Bdf::<12>::new(bdf);
                let r = trajectory(&sys, &mut s, &x0);
                (r, s.stats())
            }
            other => panic!("unknown method {other}"),
        };
        best = best.min(t0.elapsed().as_secs_f64());
        run = Some(r);
        stats = st;
    }
    let mut job_time = f64::NAN;
    if job {
        let cfg = ResponseConfig {
            transient_periods: TRANSIENT,
            record_periods: RECORD,
            clearance: Some(p.b),
            ..ResponseConfig::default()
        };
        for _ in 0..repeats.max(1) {
            let t0 = Instant::now();
            let class = match method {
                "rk4" | "rk6" | "rk8" => {
                    run_response(
                        &sys,
                        &mut Rk4::<12>::new(rk4),
                        &mut Rk4::<24>::new(rk4),
                        &x0,
                        &cfg,
                    )
                    .class
                }
                "dp5" => {
                    run_response(
                        &sys,
                        &mut Dp5::<12>::new(dp5),
                        &mut Dp5::<24>::new(dp5),
                        &x0,
                        &cfg,
                    )
                    .class
                }
                _ => {
                    run_response(
                        &sys,
                        &mut Bdf::<12>::new(bdf),
                        &mut Bdf::<24>::new(bdf),
                        &x0,
                        &cfg,
                    )
                    .class
                }
            };
            let dt = t0.elapsed().as_secs_f64();
            job_time = if job_time.is_nan() { dt } else { job_time.min(dt) };
            std::hint::black_box(class);
        }
    }
    let run = run.expect("at least one run");
    let mut f = std::io::BufWriter::new(std::fs::File::create(out).expect("create OUT"));
    writeln!(
        f,
        "time_s {best:e} steps {} rhs {} jac {} lu {} rejected {} job_s {job_time:e}",
        stats.steps, stats.rhs_evals, stats.jacobians, stats.lu_factorizations, stats.rejected
    )
    .expect("write");
    let ext: Vec<String> = (0..12).map(|i| format!("{:.17e}", run.hi[i] - run.lo[i])).collect();
    writeln!(f, "extent {}", ext.join(" ")).expect("write");
    for x in &run.points {
        let v: Vec<String> = x.iter().map(|c| format!("{c:.17e}")).collect();
        writeln!(f, "{}", v.join(" ")).expect("write");
    }
}
