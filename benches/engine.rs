//! Criterion benches of the engine (issue 5): one RHS evaluation, the bare period-locked RK4
//! reference loop, one job per solver, the cost of the analysis and of the Lyapunov exponent on
//! top of the bare trajectory, and Parquet write throughput.
//!
//! The job is the reference job: default face-gear parameters, ω_h = 1.22, 300
//! transient and 200 recorded periods, solvers at the sweep defaults (RK4 256 steps/period; Gear and DP5 at
//! rtol 1e-9, atol 1e-11).
//!
//! Parquet: the bench cannot reach the binary's private `dataset` module, so it writes the same
//! points schema (`job_id, omega, backlash, direction, k, lam, dlam`) with the same writer
//! properties (ZSTD level 3, one row group per part) through arrow/parquet directly.
//!
//! Sample sizes and measurement times are small so `cargo bench` completes in a few minutes.

use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray, UInt32Array, UInt64Array};
use arrow_schema::{DataType, Field, Schema};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use facegear_core::model::{FaceGear, State};
use facegear_core::response::{run_response, ResponseConfig};
use facegear_core::solver::{
    Bdf, BdfConfig, Dp5, Dp5Config, NoObserver, Rk4, Rk4Config, Scheme, Solver,
};
use facegear_core::{ForcedSystem, Params};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;

const OMEGA: f64 = 1.22;
const TRANSIENT: u32 = 300;
const RECORD: u32 = 200;
const STEPS_PER_PERIOD: u32 = 256;

fn job_config(lyapunov: bool, b: f64) -> ResponseConfig {
    ResponseConfig {
        transient_periods: TRANSIENT,
        record_periods: RECORD,
        lyapunov,
        clearance: Some(b),
        ..ResponseConfig::default()
    }
}

/// The bare reference loop of the issue: scalar classical RK4 of the explicit dimensionless
/// system (docs/model.md), 12 states in a plain array, excitation κ(τ), F(τ) tabulated once per
/// period at the 2 × steps_per_period stage phases, the dead zone evaluated per stage from λ,
/// no kink handling, no analysis, no observer.
pub struct BareRk4 {
    kappa_s: [f64; 5],
    two_zeta: [f64; 5],
    couple: [f64; 5],
    weight: [f64; 5],
    g_total: f64,
    two_zeta_m: f64,
    b: f64,
    /// κ and F at τ = j h/2, j = 0..=2 spp (one period).
    kappa_tab: Vec<f64>,
    force_tab: Vec<f64>,
    h: f64,
    spp: usize,
}

impl BareRk4 {
    /// Coefficients from `p` (dead-zone mesh) at ω_h = `omega`.
    pub fn new(p: &Params, omega: f64, spp: usize) -> Self {
        let (a, d) = (p.alpha(), p.delta());
        let (p1, p2, p3, p4) = (a.sin(), a.cos(), d.cos(), d.sin());
        let c_rot = p2 * p.rot_coupling.torque_arm(a);
        let period = 2.0 * std::f64::consts::PI / omega;
        let h = period / spp as f64;
        let mut kappa_tab = Vec::with_capacity(2 * spp + 1);
        let mut force_tab = Vec::with_capacity(2 * spp + 1);
        for j in 0..=2 * spp {
            let t = 0.5 * h * j as f64;
            let k = 1.0
                + (0..5)
                    .map(|i| p.eps[i] * ((i as f64 + 1.0) * omega * t + p.theta_k[i]).cos())
                    .sum::<f64>();
            let f = p.f1m
                + omega
                    * omega
                    * p.e_bar
                        .iter()
                        .zip(&p.theta_e)
                        .enumerate()
                        .map(|(i, (e, th))| {
                            let n = i as f64 + 1.0;
                            n * n * e * (n * omega * t + th).cos()
                        })
                        .sum::<f64>();
            kappa_tab.push(k);
            force_tab.push(f);
        }
        BareRk4 {
            kappa_s: [p.kappa_y1, p.kappa_z1, p.kappa_y2, p.kappa_z2, p.kappa_x2],
            two_zeta: [
                2.0 * p.zeta_y1,
                2.0 * p.zeta_z1,
                2.0 * p.zeta_y2,
                2.0 * p.zeta_z2,
                2.0 * p.zeta_x2,
            ],
            couple: [p2 * p.mu1, p1 * p.mu1, -p2 * p.mu2, -p1 * p4 * p.mu2, -p1 * p3 * p.mu2],
            weight: [p2, p1, -p2, -p1 * p4, -p1 * p3],
            g_total: c_rot + p.mu1 + p.mu2,
            two_zeta_m: 2.0 * p.zeta_m,
            b: p.b,
            kappa_tab,
            force_tab,
            h,
            spp,
        }
    }

    #[inline(always)]
    fn rhs(&self, kappa_t: f64, force: f64, x: &[f64; 12], dx: &mut [f64; 12]) {
        let lam = x[5];
        let g = if lam > self.b {
            lam - self.b
        } else if lam < -self.b {
            lam + self.b
        } else {
            0.0
        };
        let mesh = self.two_zeta_m * x[11] + kappa_t * g;
        let mut acc = force - self.g_total * mesh;
        for s in 0..5 {
            let spring = self.two_zeta[s] * x[6 + s] + self.kappa_s[s] * x[s];
            dx[s] = x[6 + s];
            dx[6 + s] = -spring - self.couple[s] * mesh;
            acc -= self.weight[s] * spring;
        }
        dx[5] = x[11];
        dx[11] = acc;
    }

    /// Integrates `periods` whole periods from `x` in place.
    pub fn run(&self, x: &mut [f64; 12], periods: u32) {
        let h = self.h;
        let (mut k1, mut k2, mut k3, mut k4, mut tmp) =
            ([0.0; 12], [0.0; 12], [0.0; 12], [0.0; 12], [0.0; 12]);
        for _ in 0..periods {
            for j in 0..self.spp {
                let (ka, kb, kc) =
                    (self.kappa_tab[2 * j], self.kappa_tab[2 * j + 1], self.kappa_tab[2 * j + 2]);
                let (fa, fb, fc) =
                    (self.force_tab[2 * j], self.force_tab[2 * j + 1], self.force_tab[2 * j + 2]);
                self.rhs(ka, fa, x, &mut k1);
                for i in 0..12 {
                    tmp[i] = x[i] + 0.5 * h * k1[i];
                }
                self.rhs(kb, fb, &tmp, &mut k2);
                for i in 0..12 {
                    tmp[i] = x[i] + 0.5 * h * k2[i];
                }
                self.rhs(kb, fb, &tmp, &mut k3);
                for i in 0..12 {
                    tmp[i] = x[i] + h * k3[i];
                }
                self.rhs(kc, fc, &tmp, &mut k4);
                for i in 0..12 {
                    x[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
                }
            }
        }
    }
}

fn bench_rhs(c: &mut Criterion) {
    let p = Params::default();
    let sys = FaceGear::new(&p, OMEGA).expect("default model");
    let x = sys.static_equilibrium();
    let region = sys.region(&x);
    let mut g = c.benchmark_group("rhs");
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    let mut dx = State::zeros();
    let mut t = 0.0;
    g.bench_function("facegear_rhs", |bch| {
        bch.iter(|| {
            t += 0.013;
            sys.rhs(black_box(t), black_box(&x), region, &mut dx);
            black_box(&dx);
        })
    });
    let mut jac = facegear_core::Matrix::<12>::zeros();
    g.bench_function("facegear_jacobian", |bch| {
        bch.iter(|| {
            t += 0.013;
            sys.jacobian(black_box(t), black_box(&x), region, &mut jac);
            black_box(&jac);
        })
    });
    g.finish();
}

fn bench_bare(c: &mut Criterion) {
    let p = Params::default();
    let sys = FaceGear::new(&p, OMEGA).expect("default model");
    let x0 = sys.static_equilibrium();
    let bare = BareRk4::new(&p, OMEGA, STEPS_PER_PERIOD as usize);
    let mut g = c.benchmark_group("bare_rk4");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2));
    // Throughput in elements = RK4 steps, so criterion prints steps/s (1/ns per step).
    let periods = 100;
    g.throughput(Throughput::Elements(u64::from(periods * STEPS_PER_PERIOD)));
    g.bench_function("100_periods_256spp", |bch| {
        bch.iter(|| {
            let mut x: [f64; 12] = std::array::from_fn(|i| x0[i]);
            bare.run(&mut x, periods);
            black_box(x)
        })
    });
    // The engine's RK4 on the same span, bare trajectory (no analysis, no observer).
    let mut rk =
        Rk4::<12>::new(Rk4Config { steps_per_period: STEPS_PER_PERIOD, ..Rk4Config::default() });
    let period = sys.period();
    g.bench_function("engine_rk4_100_periods_256spp", |bch| {
        bch.iter(|| {
            rk.reset(0.0, &x0);
            for k in 1..=periods {
                rk.advance(&sys, f64::from(k) * period, &mut NoObserver).expect("rk4");
            }
            black_box(*rk.state())
        })
    });
    g.finish();
}

/// The bare trajectory of a job: transient + record periods, one stop per period, no analysis.
fn bare_trajectory<S: Solver<12>>(sys: &FaceGear, solver: &mut S, x0: &State) -> State {
    solver.reset(0.0, x0);
    let period = sys.period();
    for k in 1..=(TRANSIENT + RECORD) {
        solver.advance(sys, f64::from(k) * period, &mut NoObserver).expect("bare trajectory");
    }
    *solver.state()
}

fn bench_jobs(c: &mut Criterion) {
    let p = Params::default();
    let sys = FaceGear::new(&p, OMEGA).expect("default model");
    let x0 = sys.static_equilibrium();
    let rk4 = Rk4Config { steps_per_period: STEPS_PER_PERIOD, ..Rk4Config::default() };
    // bench.toml's method: RK8 at h ≤ 0.4 (13 steps per period here), samples interpolated.
    let rk8 = Rk4Config {
        max_step: Some(0.4),
        scheme: Scheme::Rk8,
        dense_stops: true,
        ..Rk4Config::default()
    };
    let mut g = c.benchmark_group("job_w1.22_300+200");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(4));
    for (name, lyap) in [("full", true), ("no_lyapunov", false)] {
        let cfg = job_config(lyap, p.b);
        g.bench_with_input(BenchmarkId::new("rk4", name), &cfg, |bch, cfg| {
            let (mut a, mut b) = (Rk4::<12>::new(rk4), Rk4::<24>::new(rk4));
            bch.iter(|| black_box(run_response(&sys, &mut a, &mut b, &x0, cfg).class))
        });
        g.bench_with_input(BenchmarkId::new("rk8", name), &cfg, |bch, cfg| {
            let (mut a, mut b) = (Rk4::<12>::new(rk8), Rk4::<24>::new(rk8));
            bch.iter(|| black_box(run_response(&sys, &mut a, &mut b, &x0, cfg).class))
        });
        g.bench_with_input(BenchmarkId::new("dp5", name), &cfg, |bch, cfg| {
            let (mut a, mut b) =
                (Dp5::<12>::new(Dp5Config::default()), Dp5::<24>::new(Dp5Config::default()));
            bch.iter(|| black_box(run_response(&sys, &mut a, &mut b, &x0, cfg).class))
        });
        g.bench_with_input(BenchmarkId::new("gear", name), &cfg, |bch, cfg| {
            let (mut a, mut b) =
                (Bdf::<12>::new(BdfConfig::default()), Bdf::<24>::new(BdfConfig::default()));
            bch.iter(|| black_box(run_response(&sys, &mut a, &mut b, &x0, cfg).class))
        });
    }
    g.bench_function(BenchmarkId::new("rk4", "bare_trajectory"), |bch| {
        let mut s = Rk4::<12>::new(rk4);
        bch.iter(|| black_box(bare_trajectory(&sys, &mut s, &x0)))
    });
    g.bench_function(BenchmarkId::new("rk8", "bare_trajectory"), |bch| {
        let mut s = Rk4::<12>::new(rk8);
        bch.iter(|| black_box(bare_trajectory(&sys, &mut s, &x0)))
    });
    g.bench_function(BenchmarkId::new("dp5", "bare_trajectory"), |bch| {
        let mut s = Dp5::<12>::new(Dp5Config::default());
        bch.iter(|| black_box(bare_trajectory(&sys, &mut s, &x0)))
    });
    g.bench_function(BenchmarkId::new("gear", "bare_trajectory"), |bch| {
        let mut s = Bdf::<12>::new(BdfConfig::default());
        bch.iter(|| black_box(bare_trajectory(&sys, &mut s, &x0)))
    });
    g.finish();
}

/// A points batch like one sweep part: `jobs` jobs × 200 Poincaré points, states lam, dlam.
fn points_batch(jobs: u64) -> RecordBatch {
    let rows = (jobs * 200) as usize;
    let schema = Arc::new(Schema::new(vec![
        Field::new("job_id", DataType::UInt64, false),
        Field::new("omega", DataType::Float64, false),
        Field::new("backlash", DataType::Float64, false),
        Field::new("direction", DataType::Utf8, false),
        Field::new("k", DataType::UInt32, false),
        Field::new("lam", DataType::Float64, false),
        Field::new("dlam", DataType::Float64, false),
    ]));
    let job: Vec<u64> = (0..rows as u64).map(|i| i / 200).collect();
    let omega: Vec<f64> = job.iter().map(|&j| 0.5 + 2.0 * (j % 400) as f64 / 399.0).collect();
    let backlash: Vec<f64> = job.iter().map(|&j| 1.0 + (j / 400) as f64).collect();
    let dir: Vec<&str> = vec!["independent"; rows];
    let k: Vec<u32> = (0..rows as u32).map(|i| 600 + i % 200).collect();
    // Chaotic-looking values (worst case for compression).
    let lam: Vec<f64> = (0..rows).map(|i| 3.0 + ((i as f64) * 0.7391).sin() * 1.7).collect();
    let dlam: Vec<f64> = (0..rows).map(|i| ((i as f64) * 1.3177).cos() * 0.9).collect();
    let cols: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from(job)),
        Arc::new(Float64Array::from(omega)),
        Arc::new(Float64Array::from(backlash)),
        Arc::new(StringArray::from(dir)),
        Arc::new(UInt32Array::from(k)),
        Arc::new(Float64Array::from(lam)),
        Arc::new(Float64Array::from(dlam)),
    ];
    RecordBatch::try_new(schema, cols).expect("batch")
}

fn bench_parquet(c: &mut Criterion) {
    let props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::try_new(3).unwrap_or_default()))
        .build();
    // 64 units × 1 job = the sweep writer's commit batch for independent jobs.
    let batch = points_batch(64);
    let rows = batch.num_rows() as u64;
    let mut g = c.benchmark_group("parquet_points");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2));
    g.throughput(Throughput::Elements(rows));
    let dir = std::env::temp_dir().join(format!("facegear-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("part.parquet");
    g.bench_function("write_12800_rows_zstd3_file", |bch| {
        bch.iter(|| {
            let file = std::fs::File::create(&path).expect("create");
            let mut w =
                ArrowWriter::try_new(file, batch.schema(), Some(props.clone())).expect("writer");
            w.write(&batch).expect("write");
            let f = w.into_inner().expect("finish");
            f.sync_all().expect("fsync");
        })
    });
    g.bench_function("encode_12800_rows_zstd3_memory", |bch| {
        bch.iter(|| {
            let mut w = ArrowWriter::try_new(
                Vec::with_capacity(1 << 20),
                batch.schema(),
                Some(props.clone()),
            )
            .expect("writer");
            w.write(&batch).expect("write");
            black_box(w.into_inner().expect("finish").len())
        })
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench_rhs, bench_bare, bench_jobs, bench_parquet);
criterion_main!(benches);
