//! Is the chaos at a frequency an attractor or a long transient? From `n` starts next to the
//! static equilibrium (λ perturbed by `i · 1e-6`, `i = 0..n`), integrate up to `max` periods and
//! record when the section points settle on a period-`p` orbit (`p ≤ 32`: 200 successive points
//! with `|P_k − P_{k−p}| < 1e-5` in every state). Prints each start's capture period (or none)
//! and the sorted capture times.
//!
//! At ω_h = 2.05 (the source's chaotic point) most starts end on a period-30 orbit after
//! 10³–4·10⁴ periods: the chaos there is a long-lived transient next to a period-30 window
//! (results/README.md). At 2.06 and 2.08 no start is captured within 2·10⁴ periods.
//!
//! `cargo run --release -p facegear-core --example transient_chaos -- OMEGA [rk4|dp5] [N] [MAX]`

use facegear_core::solver::{Dp5, Dp5Config, NoObserver, Rk4, Rk4Config, Solver};
use facegear_core::{model::FaceGear, ForcedSystem, Params, Vector};

/// The period `p ≤ 32` with which the newest point repeats, if any.
fn repeats(points: &[Vector<12>]) -> Option<usize> {
    let n = points.len();
    (1..=32.min(n.saturating_sub(1))).find(|&p| (points[n - 1] - points[n - 1 - p]).amax() < 1e-5)
}

/// Capture time and period of one start, or `None` within `max` periods.
fn capture<S: Solver<12>>(
    solver: &mut S,
    sys: &FaceGear,
    x0: &Vector<12>,
    max: u32,
) -> Option<(u32, usize)> {
    solver.reset(0.0, x0);
    let mut points = Vec::new();
    let mut run = 0;
    for k in 1..=max {
        solver.advance(sys, f64::from(k) * sys.period(), &mut NoObserver).ok()?;
        points.push(*solver.state());
        match repeats(&points) {
            Some(p) => {
                run += 1;
                if run >= 200 {
                    return Some((k - 200, p));
                }
            }
            None => run = 0,
        }
        if points.len() > 64 {
            points.remove(0);
        }
    }
    None
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let omega: f64 = args.first().and_then(|a| a.parse().ok()).unwrap_or(2.05);
    let method = args.get(1).map_or("rk4", String::as_str).to_string();
    let starts: u32 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(20);
    let max: u32 = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(20_000);
    let Ok(sys) = FaceGear::new(&Params::default(), omega) else {
        eprintln!("bad omega {omega}");
        std::process::exit(2);
    };
    let mut times = Vec::new();
    for i in 0..starts {
        let mut x0 = sys.static_equilibrium();
        x0[5] += 1e-6 * f64::from(i);
        let found = if method == "dp5" {
            capture(
                &mut Dp5::<12>::new(Dp5Config { rtol: 1e-9, atol: 1e-11, ..Dp5Config::default() }),
                &sys,
                &x0,
                max,
            )
        } else {
            capture(&mut Rk4::<12>::new(Rk4Config::default()), &sys, &x0, max)
        };
        match found {
            Some((k, p)) => {
                println!("start {i}: period-{p} from period {k}");
                times.push(k);
            }
            None => println!("start {i}: not periodic within {max} periods"),
        }
    }
    times.sort_unstable();
    println!("omega_h = {omega}, {method}: {}/{starts} starts captured within {max} periods; capture times {times:?}", times.len());
}
