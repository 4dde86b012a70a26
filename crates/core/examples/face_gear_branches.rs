//! The period-1 family of the default face gear over ω_h ∈ [0.5, 2.5] (RK4, 256 steps per
//! period, as `sweeps/hysteresis.toml`), its special points and its period-doubled offshoots.
//!
//! `cargo run --release -p facegear-core --example face_gear_branches [b] [switch_depth]`
//! prints one line per special point and a CSV of every branch point on stderr-free stdout.

use facegear_core::continuation::{continue_family, Clearance, Family, Settings, Shooter};
use facegear_core::model::{FaceGear, DLAM, LAM};
use facegear_core::solver::{Rk4, Rk4Config};
use facegear_core::Params;

struct Omega {
    params: Params,
}

impl Family<12> for Omega {
    type System = FaceGear;
    fn system(&self, p: f64) -> Result<FaceGear, String> {
        FaceGear::new(&self.params, p).map_err(|e| e.to_string())
    }
    fn clearance(&self, _p: f64) -> Option<Clearance> {
        Some(Clearance { pos: LAM, vel: DLAM, b: self.params.b })
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut params = Params::default();
    if let Some(b) = args.get(1).and_then(|s| s.parse().ok()) {
        params.b = b;
    }
    let depth: u32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let fam = Omega { params };
    let cfg = Rk4Config::default();
    let mut sh = Shooter::new(Rk4::<12>::new(cfg), Rk4::<24>::new(cfg));
    let t0 = std::time::Instant::now();
    let sys = fam.system(0.5).expect("model");
    let x = sh.map(&sys, &sys.static_equilibrium(), 1000).expect("settle");
    let (x0, _) = sh.newton(&sys, &x, 1, 1e-11, 20).expect("start orbit");
    let set = Settings { switch_depth: depth, ..Settings::new(0.5, 2.5, 0.005) };
    let branches = continue_family(&fam, &mut sh, &x0, 0.5, 1, &set).expect("continuation");
    let wall = t0.elapsed().as_secs_f64();
    println!(
        "# b = {}, {} branches, {:.1} s, {} rhs evals",
        fam.params.b,
        branches.len(),
        wall,
        sh.stats.rhs_evals
    );
    println!("branch,parent,period,point,omega,stable,mu_re,mu_im,mu_abs,label,lam_min,lam_max,lam_pp,message");
    for b in &branches {
        for (i, p) in b.points.iter().enumerate() {
            let mu = p.critical();
            let o = p.orbit.expect("clearance");
            println!(
                "{},{},{},{},{:.10},{},{:.8},{:.8},{:.8},{},{:.8},{:.8},{:.8},{}",
                b.id,
                b.parent.map(|p| p.to_string()).unwrap_or_default(),
                b.period,
                i,
                p.p,
                p.stable,
                mu.re,
                mu.im,
                mu.norm(),
                p.label.map(|l| l.as_str()).unwrap_or(""),
                o.lam_min,
                o.lam_max,
                o.lam_pp(),
                p.message.as_deref().unwrap_or(""),
            );
        }
    }
}
