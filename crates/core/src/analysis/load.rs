//! Gear-dynamics outputs of the recorded window (docs/reference/datasets.md "Summary"): the mean,
//! dynamic RMS and peak-to-peak of the transmission error λ, and the dynamic load factor.
//!
//! With docs/model.md's scaling the dimensionless mesh force is `G = 2 ζ_m λ' + κ(τ) g(λ)` and the
//! static mesh force (mean load alone, no excitation) is `G_s = f1m / c_rot`. The dynamic load
//! factor is `dlf = max_window G / G_s`: 1 for a rigid quasi-static mesh, > 1 when vibration
//! raises the peak tooth load (and 0 < dlf < 1 never happens while the teeth stay in contact
//! on average).

/// Running sums over the window's samples: one `push` per uniform sample.
#[derive(Debug, Clone, Copy)]
pub struct LoadAccumulator {
    n: u64,
    mean: f64,
    m2: f64,
    min: f64,
    max: f64,
    force_max: Option<f64>,
    static_force: Option<f64>,
}

/// What the window gave; every field `None` without samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoadStats {
    /// Mean of λ over the window.
    pub lam_mean: Option<f64>,
    /// RMS of λ − mean (the dynamic part), population form.
    pub lam_std: Option<f64>,
    /// max λ − min λ over the window.
    pub lam_pp: Option<f64>,
    /// Largest mesh force over the window / static mesh force; `None` for systems without a
    /// mesh or a static load ≤ 0.
    pub dlf: Option<f64>,
}

impl LoadAccumulator {
    /// An empty accumulator; `static_force` is the static mesh force the factor is relative to.
    pub fn new(static_force: Option<f64>) -> Self {
        LoadAccumulator {
            n: 0,
            mean: 0.0,
            m2: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            force_max: None,
            static_force: static_force.filter(|&f| f > 0.0 && f.is_finite()),
        }
    }

    /// Adds one sample: λ and the mesh force there (when the system has one).
    #[inline]
    pub fn push(&mut self, lam: f64, force: Option<f64>) {
        // Welford: stable for a small dynamic part on a large mean.
        self.n += 1;
        let d = lam - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (lam - self.mean);
        self.min = self.min.min(lam);
        self.max = self.max.max(lam);
        if let Some(f) = force {
            self.force_max = Some(self.force_max.map_or(f, |m: f64| m.max(f)));
        }
    }

    /// The largest mesh force pushed so far.
    #[inline]
    pub fn force_max(&self) -> Option<f64> {
        self.force_max
    }

    /// The statistics; non-finite results are `None`.
    pub fn stats(&self) -> LoadStats {
        if self.n == 0 {
            return LoadStats::default();
        }
        let finite = |x: f64| Some(x).filter(|x| x.is_finite());
        LoadStats {
            lam_mean: finite(self.mean),
            lam_std: finite((self.m2 / self.n as f64).max(0.0).sqrt()),
            lam_pp: finite(self.max - self.min),
            dlf: match (self.force_max, self.static_force) {
                (Some(f), Some(s)) => finite(f / s),
                _ => None,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampled_cosine() {
        // λ = 3 + 2 cos θ at 64 uniform phases: mean 3, RMS of the dynamic part 2/√2, pp 4;
        // force = λ with static 3: dlf = 5/3.
        let mut a = LoadAccumulator::new(Some(3.0));
        for i in 0..64 {
            let lam = 3.0 + 2.0 * (i as f64 * std::f64::consts::TAU / 64.0).cos();
            a.push(lam, Some(lam));
        }
        let s = a.stats();
        assert!((s.lam_mean.unwrap() - 3.0).abs() < 1e-14);
        assert!((s.lam_std.unwrap() - 2f64.sqrt()).abs() < 1e-14);
        assert!((s.lam_pp.unwrap() - 4.0).abs() < 1e-14);
        assert!((s.dlf.unwrap() - 5.0 / 3.0).abs() < 1e-14);
    }

    #[test]
    fn empty_and_without_mesh() {
        assert_eq!(LoadAccumulator::new(Some(1.0)).stats(), LoadStats::default());
        let mut a = LoadAccumulator::new(None);
        a.push(1.0, Some(2.0));
        assert_eq!(a.stats().dlf, None);
        let mut a = LoadAccumulator::new(Some(0.0));
        a.push(1.0, Some(2.0));
        assert_eq!(a.stats().dlf, None, "no static load: no factor");
        assert_eq!(a.stats().lam_std, Some(0.0));
    }
}
