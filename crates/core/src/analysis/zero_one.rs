//! The Gottwald–Melbourne 0-1 test for chaos, correlation method (G. A. Gottwald and
//! I. Melbourne, "On the implementation of the 0-1 test for chaos", SIAM J. Appl. Dyn. Syst. 8
//! (2009) 129–145, §3–4).
//!
//! For an observable `φ(j)`, `j = 1..N` (here: one coordinate of the stroboscopic section):
//! translation variables `p_c(n) = Σ_{j≤n} φ(j) cos(jc)`, `q_c(n) = Σ_{j≤n} φ(j) sin(jc)`; mean
//! square displacement `M_c(n) = (1/(N−n)) Σ_{j≤N−n} [p_c(j+n) − p_c(j)]² + [q_c(j+n) − q_c(j)]²`;
//! modified displacement `D_c(n) = M_c(n) − (Eφ)² (1 − cos nc)/(1 − cos c)` for
//! `n ≤ n_cut = N/10`; `K_c` the correlation coefficient of `(n)` and `(D_c(n))`; `K` the median
//! of `K_c` over random `c ∈ (π/5, 4π/5)` (avoiding resonances at 0 and π). `K ≈ 0`: regular
//! (periodic or quasi-periodic), `K ≈ 1`: chaotic.

use std::f64::consts::PI;

/// Settings of the 0-1 test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZeroOneConfig {
    /// Number of random frequencies `c` (default 100).
    pub n_c: usize,
    /// Lower end of the `c` interval (default π/5).
    pub c_min: f64,
    /// Upper end of the `c` interval (default 4π/5).
    pub c_max: f64,
    /// `n_cut = n_cut_fraction × N` (default 0.1).
    pub n_cut_fraction: f64,
    /// Seed of the generator drawing `c` (deterministic results).
    pub seed: u64,
    /// Shortest series tested (default 20); shorter gives `None`.
    pub min_len: usize,
}

impl Default for ZeroOneConfig {
    fn default() -> Self {
        Self {
            n_c: 100,
            c_min: PI / 5.0,
            c_max: 4.0 * PI / 5.0,
            n_cut_fraction: 0.1,
            seed: 0x0123_4567_89ab_cdef,
            min_len: 20,
        }
    }
}

/// SplitMix64 (Steele, Lea & Flood 2014; the seeding generator of xoshiro): a tiny
/// deterministic generator, enough to draw the test frequencies.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator started from `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A uniform number in `[0, 1)` (53 bits).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// `Σ_j (pa_j − pb_j)² + (qa_j − qb_j)²` over equal-length slices, in four independent sums
/// (a single running sum is bound by the latency of its additions: the mean-square
/// displacement was 5 % of a sweep's time).
#[inline]
fn lag_square_sum(pa: &[f64], pb: &[f64], qa: &[f64], qb: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (pa4, pb4, qa4, qb4) =
        (pa.chunks_exact(4), pb.chunks_exact(4), qa.chunks_exact(4), qb.chunks_exact(4));
    let rest: f64 = pa4
        .remainder()
        .iter()
        .zip(pb4.remainder())
        .zip(qa4.remainder().iter().zip(qb4.remainder()))
        .map(|((a, b), (c, d))| (a - b) * (a - b) + (c - d) * (c - d))
        .sum();
    for (((a, b), c), d) in pa4.zip(pb4).zip(qa4).zip(qb4) {
        for l in 0..4 {
            let (dp, dq) = (a[l] - b[l], c[l] - d[l]);
            acc[l] += dp * dp + dq * dq;
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + rest
}

/// The 0-1 test statistic `K` of `series` (median of `K_c`), or `None` when the series is
/// shorter than `min_len` or holds a non-finite value. A constant series (spread below
/// `1e-12 · (1 + |mean|)`) gives `K = 0`.
pub fn zero_one_test(series: &[f64], cfg: &ZeroOneConfig) -> Option<f64> {
    let n = series.len();
    if n < cfg.min_len.max(20) || series.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mean = series.iter().sum::<f64>() / n as f64;
    let (lo, hi) = series.iter().fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    if hi - lo <= 1e-12 * (1.0 + mean.abs()) {
        return Some(0.0);
    }
    let n_cut = ((n as f64 * cfg.n_cut_fraction) as usize).clamp(2, n - 1);
    let mut p = vec![0.0; n + 1];
    let mut q = vec![0.0; n + 1];
    let mut d = vec![0.0; n_cut];
    let mut ks = Vec::with_capacity(cfg.n_c);
    let mut rng = SplitMix64::new(cfg.seed);
    // ξ = 1..n_cut: mean and spread are fixed.
    let xi_mean = (n_cut as f64 + 1.0) / 2.0;
    let xi_var: f64 = (1..=n_cut).map(|i| (i as f64 - xi_mean).powi(2)).sum();
    for _ in 0..cfg.n_c.max(1) {
        let c = cfg.c_min + (cfg.c_max - cfg.c_min) * rng.next_f64();
        // (cos, sin)((j + 1) c) by rotation, re-seeded exactly every 64 terms: one sin_cos per
        // 64 samples instead of one each, with the drift held at a few ulps.
        let (s1, c1) = c.sin_cos();
        let (mut sn, mut cs) = (0.0, 1.0);
        for (j, &phi) in series.iter().enumerate() {
            if j % 64 == 0 {
                (sn, cs) = ((j + 1) as f64 * c).sin_cos();
            } else {
                (sn, cs) = (sn * c1 + cs * s1, cs * c1 - sn * s1);
            }
            p[j + 1] = p[j] + phi * cs;
            q[j + 1] = q[j] + phi * sn;
        }
        let osc = mean * mean / (1.0 - c.cos());
        for (i, di) in d.iter_mut().enumerate() {
            let lag = i + 1;
            let m =
                lag_square_sum(&p[1 + lag..=n], &p[1..=n - lag], &q[1 + lag..=n], &q[1..=n - lag])
                    / (n - lag) as f64;
            *di = m - osc * (1.0 - (lag as f64 * c).cos());
        }
        let d_mean = d.iter().sum::<f64>() / n_cut as f64;
        let (mut cov, mut d_var) = (0.0, 0.0);
        for (i, &di) in d.iter().enumerate() {
            cov += (i as f64 + 1.0 - xi_mean) * (di - d_mean);
            d_var += (di - d_mean).powi(2);
        }
        let k = if d_var > 0.0 { cov / (xi_var * d_var).sqrt() } else { 0.0 };
        ks.push(k);
    }
    ks.sort_by(f64::total_cmp);
    let m = ks.len();
    Some(if m % 2 == 1 { ks[m / 2] } else { 0.5 * (ks[m / 2 - 1] + ks[m / 2]) })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn logistic(r: f64, n: usize) -> Vec<f64> {
        let mut x = 0.3;
        for _ in 0..1000 {
            x = r * x * (1.0 - x);
        }
        (0..n)
            .map(|_| {
                x = r * x * (1.0 - x);
                x
            })
            .collect()
    }

    // Gottwald & Melbourne, Proc. R. Soc. A 460 (2004) 603, Fig. 1/2 and SIAM J. Appl. Dyn.
    // Syst. 8 (2009) 129: the logistic map x ← r x (1 − x) gives K ≈ 0 in the periodic window
    // r = 3.55 (period 8) and K ≈ 1 at r = 3.97 and r = 4.
    #[test]
    fn logistic_map_periodic_and_chaotic() {
        let cfg = ZeroOneConfig::default();
        let k_per = zero_one_test(&logistic(3.55, 2000), &cfg).unwrap();
        assert!(k_per < 0.1, "r = 3.55: K = {k_per}");
        for r in [3.97, 4.0] {
            let k = zero_one_test(&logistic(r, 2000), &cfg).unwrap();
            assert!(k > 0.8, "r = {r}: K = {k}");
        }
    }

    #[test]
    fn quasi_periodic_rotation_is_regular() {
        // Stroboscopic samples of sin(t) + 0.5 sin(√2 t) at t = 2π k: a rotation by 2π√2.
        let w = 2f64.sqrt();
        let x: Vec<f64> =
            (0..1000).map(|k| 0.5 * (std::f64::consts::TAU * w * k as f64).sin()).collect();
        let k = zero_one_test(&x, &ZeroOneConfig::default()).unwrap();
        assert!(k < 0.1, "K = {k}");
    }

    #[test]
    fn degenerate_inputs() {
        let cfg = ZeroOneConfig::default();
        assert_eq!(zero_one_test(&[1.0; 5], &cfg), None);
        assert_eq!(zero_one_test(&[2.5; 100], &cfg), Some(0.0));
        let mut v = vec![0.1; 100];
        v[3] = f64::NAN;
        assert_eq!(zero_one_test(&v, &cfg), None);
    }

    #[test]
    fn splitmix_is_deterministic_and_uniform() {
        let mut a = SplitMix64::new(1);
        let mut b = SplitMix64::new(1);
        let xs: Vec<f64> = (0..100_000).map(|_| a.next_f64()).collect();
        assert!(xs.iter().all(|&x| (0.0..1.0).contains(&x)));
        assert_eq!(xs[17], {
            (0..17).for_each(|_| {
                b.next_f64();
            });
            b.next_f64()
        });
        let m = xs.iter().sum::<f64>() / xs.len() as f64;
        // σ of the mean of 1e5 uniforms is 9e-4; of a decile count, 95.
        assert!((m - 0.5).abs() < 0.004, "mean {m}");
        for b in 0..10 {
            let c = xs.iter().filter(|&&x| (x * 10.0) as usize == b).count();
            assert!((c as f64 - 10_000.0).abs() < 500.0, "decile {b}: {c}");
        }
    }
}
