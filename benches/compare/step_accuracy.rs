//! How many RK4 steps per period a given accuracy needs, across ω_h: the evidence behind
//! `max_step = 0.05` in `sweeps/bench.toml` (BENCHMARKS.md, "Accuracy of max_step").
//!
//! For each ω_h (and each backlash given on the command line, default the model's b): 300
//! periods of DP5 at rtol 1e-12 from the static equilibrium reach the attractor; from that state
//! 10 periods of RK4 at several fixed steps per period, of RK4 with `max_step = 0.05` and of DP5
//! at rtol 1e-6 are compared with the tight DP5, section by section. Printed:
//! the largest state error over the 10 sections divided by the attractor's extent (the largest
//! state range over 100 periods sampled 64 times per period).
//!
//! `cargo run --release --example step_accuracy -- [b ...]`

use facegear_core::solver::{
    Affine, AffineConfig, Dp5, Dp5Config, NoObserver, Rk4, Rk4Config, Scheme, Solver,
};
use facegear_core::{model::FaceGear, ForcedSystem, Params, Vector};

const OMEGAS: [f64; 15] =
    [0.5, 0.6, 0.7, 0.8, 0.9, 1.03, 1.22, 1.4, 1.6, 1.8, 1.95, 2.05, 2.2, 2.35, 2.5];
const FIXED: [u32; 6] = [48, 64, 96, 128, 192, 256];
const COMPARED: u32 = 10;

/// Largest state error over the first `COMPARED` sections from `x0`, against `reference`.
fn error<S: Solver<12>>(
    solver: &mut S,
    sys: &FaceGear,
    x0: &Vector<12>,
    reference: &[Vector<12>],
) -> f64 {
    solver.reset(0.0, x0);
    let mut e: f64 = 0.0;
    for (k, r) in reference.iter().enumerate() {
        if solver.advance(sys, (k + 1) as f64 * sys.period(), &mut NoObserver).is_err() {
            return f64::INFINITY;
        }
        e = e.max((solver.state() - r).amax());
    }
    e
}

/// `FACEGEAR_AFFINE="0.4"` (a list of max_step) adds columns for the exact piecewise-linear
/// method; `FACEGEAR_REF_RTOL` sets the reference DP5's rtol (default 1e-12; 1e-13 for the
/// affine columns, whose error is below 1e-12's).
fn affine_steps() -> Vec<f64> {
    let spec = std::env::var("FACEGEAR_AFFINE").unwrap_or_default();
    spec.split(',').filter_map(|h| h.parse().ok()).collect()
}

/// `FACEGEAR_HIGHER="rk6:0.1,rk8:0.2"` adds columns for higher-order schemes at a max_step.
fn higher_order() -> Vec<(Scheme, f64)> {
    let spec = std::env::var("FACEGEAR_HIGHER").unwrap_or_default();
    spec.split(',')
        .filter_map(|item| {
            let (name, h) = item.split_once(':')?;
            let scheme = match name {
                "rk4" => Scheme::Rk4,
                "rk6" => Scheme::Rk6,
                "rk8" => Scheme::Rk8,
                _ => return None,
            };
            Some((scheme, h.parse().ok()?))
        })
        .collect()
}

fn main() {
    let backlash: Vec<f64> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let backlash = if backlash.is_empty() { vec![Params::default().b] } else { backlash };
    let rtol: f64 =
        std::env::var("FACEGEAR_REF_RTOL").ok().and_then(|v| v.parse().ok()).unwrap_or(1e-12);
    let tight = Dp5Config { rtol, atol: rtol * 1e-2, ..Dp5Config::default() };
    for b in backlash {
        let p = Params { b, ..Params::default() };
        println!("b = {b}: error / extent over {COMPARED} sections from the attractor");
        print!("| ω_h | extent |");
        for n in FIXED {
            print!(" rk4 {n} |");
        }
        println!(" rk4 max_step 0.05 (steps) | dp5 rtol 1e-6 |");
        println!("|---:|---:|{}---:|---:|", "---:|".repeat(FIXED.len()));
        for &w in &OMEGAS {
            let Ok(sys) = FaceGear::new(&p, w) else {
                continue;
            };
            let t = sys.period();
            let mut dp = Dp5::<12>::new(tight);
            dp.reset(0.0, &sys.static_equilibrium());
            for k in 1..=300 {
                dp.advance(&sys, f64::from(k) * t, &mut NoObserver).expect("transient");
            }
            let x0 = *dp.state();
            let (mut lo, mut hi) = (x0, x0);
            let mut reference = Vec::new();
            dp.reset(0.0, &x0);
            for k in 1..=100u32 {
                for i in 1..=64 {
                    let ti = (f64::from(k - 1) + f64::from(i) / 64.0) * t;
                    dp.advance(&sys, ti, &mut NoObserver).expect("reference");
                    lo = lo.inf(dp.state());
                    hi = hi.sup(dp.state());
                }
                if k <= COMPARED {
                    reference.push(*dp.state());
                }
            }
            let extent = (hi - lo).amax();
            print!("| {w:.2} | {extent:.3} |");
            for n in FIXED {
                let mut rk =
                    Rk4::<12>::new(Rk4Config { steps_per_period: n, ..Rk4Config::default() });
                print!(" {:.1e} |", error(&mut rk, &sys, &x0, &reference) / extent);
            }
            let rule = Rk4Config { max_step: Some(0.05), ..Rk4Config::default() };
            let mut rk = Rk4::<12>::new(rule);
            let e = error(&mut rk, &sys, &x0, &reference) / extent;
            print!(" {e:.1e} ({}) |", rule.steps_for(t));
            for (scheme, h) in higher_order() {
                let rule = Rk4Config { max_step: Some(h), scheme, ..Rk4Config::default() };
                let mut rk = Rk4::<12>::new(rule);
                let e = error(&mut rk, &sys, &x0, &reference) / extent;
                print!(" {scheme:?} {h}: {e:.1e} ({}) |", rule.steps_for(t));
            }
            for h in affine_steps() {
                let rule = AffineConfig { max_step: Some(h), ..AffineConfig::default() };
                let mut af = Affine::<12, 12>::new(rule);
                let e = error(&mut af, &sys, &x0, &reference) / extent;
                print!(" affine {h}: {e:.1e} ({}) |", rule.steps_for(t));
            }
            let mut d =
                Dp5::<12>::new(Dp5Config { rtol: 1e-6, atol: 1e-8, ..Dp5Config::default() });
            println!(" {:.1e} |", error(&mut d, &sys, &x0, &reference) / extent);
        }
        println!();
    }
}
