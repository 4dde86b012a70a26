//! Amplitude spectrum of a uniformly sampled coordinate (the paper's FFT panel, frequency in
//! units of ω_h), its discrete lines and its broadband fraction.
//!
//! The record holds `samples_per_period` samples per forcing period over an integer number
//! `P` of periods, so bin `j` is the frequency `j / P` (× ω_h) and every harmonic and
//! subharmonic `m / n` with `n | P` falls exactly on a bin. The mean is removed, a periodic
//! (DFT-even) Hann window applied, and the one-sided amplitude corrected for the window's
//! coherent gain 1/2: a cosine `A cos(2π j t / P)` on bin `j` reads exactly `A`.

use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

/// Settings of line detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectrumConfig {
    /// A line is a local maximum of the amplitude above `line_threshold × (largest amplitude)`
    /// (default 1e-3).
    pub line_threshold: f64,
    /// Number of strongest lines kept and used for the broadband fraction (default 16).
    pub max_lines: usize,
    /// Half width in bins of the band around each kept line counted as "line" power
    /// (default 2: the Hann main lobe of an off-bin tone).
    pub line_halfwidth: usize,
}

impl Default for SpectrumConfig {
    fn default() -> Self {
        Self { line_threshold: 1e-3, max_lines: 16, line_halfwidth: 2 }
    }
}

/// One discrete line of the spectrum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// Frequency in units of ω_h (bin centre, `j / P`).
    pub freq: f64,
    /// Amplitude (window corrected).
    pub amplitude: f64,
}

/// The analysed spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    /// Bin spacing in units of ω_h (`1 / P`, `P` the number of periods recorded).
    pub freq_step: f64,
    /// One-sided amplitudes, bins `0 ..= n/2` (bin 0 is the removed mean, ≈ 0).
    pub amplitudes: Vec<f64>,
    /// The strongest lines, by decreasing amplitude (at most `max_lines`).
    pub lines: Vec<Line>,
    /// Number of local maxima above the threshold (all of them, not only the kept ones).
    pub line_count: usize,
    /// Fraction of the power (bins ≥ 1) not within `±line_halfwidth` bins of a kept line.
    pub broadband_fraction: f64,
}

/// Why a record cannot be analysed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SpectrumError {
    /// Fewer than 4 samples.
    #[error("signal of {len} samples is too short for a spectrum (need at least 4)")]
    TooShort {
        /// Samples given.
        len: usize,
    },
    /// The length is not an integer number of forcing periods.
    #[error("{len} samples are not a whole number of periods of {samples_per_period} samples")]
    NotWholePeriods {
        /// Samples given.
        len: usize,
        /// Samples per period.
        samples_per_period: u32,
    },
    /// A sample is NaN or infinite.
    #[error("sample {index} is not finite")]
    NonFinite {
        /// Its index.
        index: usize,
    },
}

/// Reusable FFT workspace: the planner, the plan of the last length, the buffers and the window.
/// Create once (per worker) and reuse for every record; a new length is planned once.
pub struct SpectrumWorkspace {
    planner: FftPlanner<f64>,
    plan: Option<Arc<dyn Fft<f64>>>,
    len: usize,
    buffer: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    window: Vec<f64>,
    mask: Vec<bool>,
}

impl Default for SpectrumWorkspace {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for SpectrumWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SpectrumWorkspace").field("len", &self.len).finish_non_exhaustive()
    }
}

impl SpectrumWorkspace {
    /// An empty workspace (nothing planned yet).
    pub fn new() -> Self {
        Self {
            planner: FftPlanner::new(),
            plan: None,
            len: 0,
            buffer: Vec::new(),
            scratch: Vec::new(),
            window: Vec::new(),
            mask: Vec::new(),
        }
    }

    fn prepare(&mut self, n: usize) -> Arc<dyn Fft<f64>> {
        if let (Some(plan), true) = (&self.plan, self.len == n) {
            return Arc::clone(plan);
        }
        let plan = self.planner.plan_fft_forward(n);
        self.scratch = vec![Complex::new(0.0, 0.0); plan.get_inplace_scratch_len()];
        self.buffer = vec![Complex::new(0.0, 0.0); n];
        self.window = (0..n)
            .map(|i| 0.5 * (1.0 - (std::f64::consts::TAU * i as f64 / n as f64).cos()))
            .collect();
        self.mask = vec![false; n / 2 + 1];
        self.len = n;
        self.plan = Some(Arc::clone(&plan));
        plan
    }

    /// The spectrum of `signal` (`samples_per_period` samples per forcing period over a whole
    /// number of periods).
    pub fn analyse(
        &mut self,
        signal: &[f64],
        samples_per_period: u32,
        cfg: &SpectrumConfig,
    ) -> Result<Spectrum, SpectrumError> {
        let n = signal.len();
        if n < 4 {
            return Err(SpectrumError::TooShort { len: n });
        }
        let spp = samples_per_period as usize;
        if spp == 0 || (n / spp) * spp != n {
            return Err(SpectrumError::NotWholePeriods { len: n, samples_per_period });
        }
        if let Some(index) = signal.iter().position(|v| !v.is_finite()) {
            return Err(SpectrumError::NonFinite { index });
        }
        let periods = (n / spp) as f64;
        let plan = self.prepare(n);
        let mean = signal.iter().sum::<f64>() / n as f64;
        for ((b, &s), &w) in self.buffer.iter_mut().zip(signal).zip(&self.window) {
            *b = Complex::new((s - mean) * w, 0.0);
        }
        plan.process_with_scratch(&mut self.buffer, &mut self.scratch);

        let half = n / 2;
        // One-sided amplitude with Hann coherent gain 1/2: A_j = 4 |X_j| / n (0 < j < n/2),
        // 2 |X_j| / n at j = 0 and j = n/2 (no mirror image).
        let amplitudes: Vec<f64> = (0..=half)
            .map(|j| {
                let g = if j == 0 || 2 * j == n { 2.0 } else { 4.0 };
                g * self.buffer[j].norm() / n as f64
            })
            .collect();

        let top = amplitudes[1..].iter().copied().fold(0.0, f64::max);
        let threshold = cfg.line_threshold * top;
        let mut peaks: Vec<usize> = (1..=half)
            .filter(|&j| {
                let a = amplitudes[j];
                let left = amplitudes[j - 1];
                let right = if j < half { amplitudes[j + 1] } else { 0.0 };
                a > 0.0 && a > threshold && a > left && a >= right
            })
            .collect();
        let line_count = peaks.len();
        peaks.sort_by(|&a, &b| amplitudes[b].total_cmp(&amplitudes[a]));
        peaks.truncate(cfg.max_lines);

        self.mask.iter_mut().for_each(|m| *m = false);
        for &j in &peaks {
            let lo = j.saturating_sub(cfg.line_halfwidth).max(1);
            let hi = (j + cfg.line_halfwidth).min(half);
            self.mask[lo..=hi].iter_mut().for_each(|m| *m = true);
        }
        let (mut total, mut in_lines) = (0.0, 0.0);
        for (a, &m) in amplitudes.iter().zip(&self.mask).skip(1) {
            total += a * a;
            if m {
                in_lines += a * a;
            }
        }
        let broadband_fraction =
            if total > 0.0 { ((total - in_lines) / total).max(0.0) } else { 0.0 };
        let lines = peaks
            .iter()
            .map(|&j| Line { freq: j as f64 / periods, amplitude: amplitudes[j] })
            .collect();
        Ok(Spectrum { freq_step: 1.0 / periods, amplitudes, lines, line_count, broadband_fraction })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    fn sampled(periods: usize, spp: usize, f: impl Fn(f64) -> f64) -> Vec<f64> {
        // t in units of the forcing period T (ω_h t / 2π).
        (0..periods * spp).map(|i| f(i as f64 / spp as f64)).collect()
    }

    #[test]
    fn cosine_at_twice_the_forcing_frequency() {
        // 0.7 cos(2 ω_h τ) + offset: one line at 2.0 ω_h with amplitude 0.7 (±1 %).
        let x = sampled(256, 64, |t| 1.5 + 0.7 * (TAU * 2.0 * t + 0.3).cos());
        let mut ws = SpectrumWorkspace::new();
        let s = ws.analyse(&x, 64, &SpectrumConfig::default()).unwrap();
        let l = s.lines[0];
        assert!((l.freq - 2.0).abs() < 1e-12, "freq {}", l.freq);
        assert!((l.amplitude - 0.7).abs() < 0.007, "amp {}", l.amplitude);
        assert_eq!(s.line_count, 1);
        assert!(s.broadband_fraction < 1e-12, "broadband {}", s.broadband_fraction);
        assert!(s.amplitudes[0] < 1e-9, "mean not removed: {}", s.amplitudes[0]);
    }

    #[test]
    fn subharmonic_and_off_bin_lines() {
        let w2 = 2f64.sqrt();
        let x = sampled(256, 32, |t| (TAU * 0.5 * t).sin() + 0.5 * (TAU * w2 * t).sin());
        let mut ws = SpectrumWorkspace::new();
        let s = ws.analyse(&x, 32, &SpectrumConfig::default()).unwrap();
        assert_eq!(s.line_count, 2, "{:?}", &s.lines);
        assert!((s.lines[0].freq - 0.5).abs() < 1e-12);
        assert!((s.lines[1].freq - w2).abs() < 1.0 / 256.0);
        // Off-bin: scalloping loss of Hann is at most 1.42 dB (factor 0.85).
        assert!(s.lines[1].amplitude > 0.42 && s.lines[1].amplitude <= 0.5);
        assert!(s.broadband_fraction < 0.01, "broadband {}", s.broadband_fraction);
        // Reuse with another length re-plans.
        let y = sampled(100, 32, |t| (TAU * 3.0 * t).cos());
        let s2 = ws.analyse(&y, 32, &SpectrumConfig::default()).unwrap();
        assert!(
            (s2.lines[0].freq - 3.0).abs() < 1e-12 && (s2.lines[0].amplitude - 1.0).abs() < 1e-9
        );
    }

    #[test]
    fn noise_is_broadband() {
        let mut g = crate::analysis::SplitMix64::new(7);
        let x: Vec<f64> = (0..4096).map(|_| g.next_f64() - 0.5).collect();
        let s = SpectrumWorkspace::new().analyse(&x, 16, &SpectrumConfig::default()).unwrap();
        assert!(s.broadband_fraction > 0.8, "broadband {}", s.broadband_fraction);
        assert!(s.line_count > 100);
    }

    #[test]
    fn bad_records_are_errors() {
        let mut ws = SpectrumWorkspace::new();
        let c = SpectrumConfig::default();
        assert_eq!(ws.analyse(&[1.0, 2.0], 1, &c), Err(SpectrumError::TooShort { len: 2 }));
        assert!(matches!(
            ws.analyse(&[0.0; 10], 4, &c),
            Err(SpectrumError::NotWholePeriods { .. })
        ));
        assert_eq!(
            ws.analyse(&[0.0, f64::NAN, 0.0, 0.0], 4, &c),
            Err(SpectrumError::NonFinite { index: 1 })
        );
    }
}
