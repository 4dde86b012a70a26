//! One full job (transient + record, analysis and exponent included) at one ω_h, timed in
//! process: RK8 at `max_step` against the exact piecewise-linear propagation, cold (the step
//! maps built inside the job: a fresh cache) and warm (the maps of an earlier job at the same
//! ω_h: a shared cache, as the jobs of one ω_h column and the starts of a multi-start or
//! basins run share them). Also the time of the map build alone.
//!
//! `cargo run --profile ci -p facegear-core --example affine_speed -- [omega] [max_step] [reps]`
//!
//! For a profiler: `AFFINE_WARM_ONLY=1` runs only the affine jobs (warm, one cache) and prints
//! their work counters; with `AFFINE_COLD=1` as well, each job gets a fresh cache.

use std::time::Instant;

use facegear_core::model::FaceGear;
use facegear_core::response::{run_response_with, ResponseConfig, ResponseWorkspace};
use facegear_core::solver::{
    Affine, AffineConfig, MapCache, NoObserver, PeriodLocked, PeriodLockedConfig, Scheme, Solver,
};
use facegear_core::{ForcedSystem, Params};

fn main() {
    let args: Vec<f64> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let omega = args.first().copied().unwrap_or(1.22);
    let h = args.get(1).copied().unwrap_or(0.4);
    let reps = args.get(2).copied().unwrap_or(20.0) as usize;
    let sys = FaceGear::new(&Params::default(), omega).expect("model");
    let x0 = sys.static_equilibrium();
    let cfg = ResponseConfig {
        transient_periods: 300,
        record_periods: 200,
        clearance: sys.clearance(),
        ..ResponseConfig::default()
    };
    let mut ws = ResponseWorkspace::new();
    let rk = PeriodLockedConfig {
        max_step: Some(h),
        dense_stops: true,
        scheme: Scheme::Rk8,
        ..PeriodLockedConfig::default()
    };
    let af = AffineConfig { max_step: Some(h), ..AffineConfig::default() };
    let time = |f: &mut dyn FnMut() -> String| {
        let mut best = f64::INFINITY;
        let mut out = String::new();
        for _ in 0..reps {
            let t = Instant::now();
            out = f();
            best = best.min(t.elapsed().as_secs_f64());
        }
        (best, out)
    };
    if std::env::var("AFFINE_WARM_ONLY").is_ok() {
        let shared = MapCache::new();
        for _ in 0..reps {
            let shared =
                if std::env::var("AFFINE_COLD").is_ok() { MapCache::new() } else { shared.clone() };
            let mut p = Affine::<12, 12>::with_cache(af, shared.clone());
            let mut t = Affine::<24, 12>::with_cache(af, shared.clone());
            let r = run_response_with(&sys, &mut p, &mut t, &x0, &cfg, &mut ws);
            let (sp, st) = (p.stats(), t.stats());
            println!("{} plain {sp:?} tangent {st:?}", r.class.as_str());
        }
        return;
    }
    let (t_rk, c_rk) = time(&mut || {
        let (mut p, mut t) = (PeriodLocked::<12>::new(rk), PeriodLocked::<24>::new(rk));
        let r = run_response_with(&sys, &mut p, &mut t, &x0, &cfg, &mut ws);
        format!("{} lle {:?}", r.class.as_str(), r.lle)
    });
    let (t_cold, c_cold) = time(&mut || {
        let cache = MapCache::new();
        let mut p = Affine::<12, 12>::with_cache(af, cache.clone());
        let mut t = Affine::<24, 12>::with_cache(af, cache.clone());
        let r = run_response_with(&sys, &mut p, &mut t, &x0, &cfg, &mut ws);
        format!("{} lle {:?} built {:?}", r.class.as_str(), r.lle, cache.built())
    });
    let shared = MapCache::new();
    let (t_warm, c_warm) = time(&mut || {
        let mut p = Affine::<12, 12>::with_cache(af, shared.clone());
        let mut t = Affine::<24, 12>::with_cache(af, shared.clone());
        let r = run_response_with(&sys, &mut p, &mut t, &x0, &cfg, &mut ws);
        format!("{} lle {:?}", r.class.as_str(), r.lle)
    });
    let (t_build, _) = time(&mut || {
        let mut p = Affine::<12, 12>::new(af);
        p.reset(0.0, &x0);
        // One period from the static equilibrium builds the drive region; then the
        // separation's by starting there.
        p.advance(&sys, sys.period(), &mut NoObserver).expect("build");
        let mut sep = x0;
        sep[5] = 0.0;
        p.reset(0.0, &sep);
        p.advance(&sys, 1e-3, &mut NoObserver).expect("build");
        format!("{:?}", p.cache().built())
    });
    println!("omega_h {omega}, max_step {h}, best of {reps}:");
    println!("  rk8            {:8.3} ms  {c_rk}", t_rk * 1e3);
    println!("  affine (cold)  {:8.3} ms  {c_cold}  ({:.2}x)", t_cold * 1e3, t_rk / t_cold);
    println!("  affine (warm)  {:8.3} ms  {c_warm}  ({:.2}x)", t_warm * 1e3, t_rk / t_warm);
    println!("  map build (drive + separation) {:8.3} ms", t_build * 1e3);
}
