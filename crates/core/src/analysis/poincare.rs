//! The stroboscopic (Poincaré) section `τ = k T`, `T = 2π/ω_h` (docs/model.md, "Poincare section"):
//! attractor extent, period detection and the number of distinct section points.
//!
//! Distances are max-norms over all `N` states. Tolerances are relative to a *scale*: the larger
//! of the section points' own extent and a scale supplied by the caller (the driver passes the
//! extent of the whole recorded trajectory, so that a period-1 orbit, whose section points all
//! coincide, is still judged against the size of its orbit). An absolute floor
//! `1e-12 · (1 + max |P|)` keeps an equilibrium or exactly repeated points at period 1.

use crate::system::Vector;

/// Settings of period detection and point clustering.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodConfig {
    /// Relative tolerance: two section points are equal when their max-norm distance is below
    /// `rel_tol × scale` (default 1e-3, as the reference classifier of docs/model.md).
    pub rel_tol: f64,
    /// Largest period looked for (default 32).
    pub max_period: u32,
}

impl Default for PeriodConfig {
    fn default() -> Self {
        Self { rel_tol: 1e-3, max_period: 32 }
    }
}

/// What the section says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionSummary {
    /// Extent of the section points ([`attractor_extent`]).
    pub extent: f64,
    /// The tolerance actually used (`rel_tol × scale`, floored).
    pub tolerance: f64,
    /// Smallest period `n ≤ max_period`, if any ([`detect_period`]).
    pub period: Option<u32>,
    /// Number of distinct points ([`distinct_points`]).
    pub distinct: usize,
}

/// Extent of a set of points: the largest, over the states, of `max − min` across the points
/// (0 for fewer than two points).
pub fn attractor_extent<const N: usize>(points: &[Vector<N>]) -> f64 {
    let Some(first) = points.first() else { return 0.0 };
    let (mut lo, mut hi) = (*first, *first);
    for p in &points[1..] {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (hi - lo).amax()
}

/// The distance tolerance used for `points` with caller scale `scale`:
/// `rel_tol × max(scale, extent)`, at least `1e-12 · (1 + max |P|)`.
pub fn section_tolerance<const N: usize>(points: &[Vector<N>], scale: f64, rel_tol: f64) -> f64 {
    let extent = attractor_extent(points);
    let size = points.iter().map(|p| p.amax()).fold(0.0, f64::max);
    let s = if scale.is_finite() { scale.max(extent) } else { extent };
    (rel_tol * s).max(1e-12 * (1.0 + size))
}

/// Smallest `n ≤ max_period` such that `max_k |P_{k+n} − P_k| < tol` over all states and all `k`
/// with `k + n` in range, and every point is within `tol` of its first-cycle point
/// `P_{k mod n}` (the section repeats over the whole window, no slow drift), `tol` from [`section_tolerance`]. Needs at least `2n` points to
/// accept `n` (so that every point of the cycle is compared at least once). `None` when no
/// period up to `max_period` fits or there are no points; `Some(1)` for a single point.
pub fn detect_period<const N: usize>(
    points: &[Vector<N>],
    scale: f64,
    cfg: &PeriodConfig,
) -> Option<u32> {
    match points.len() {
        0 => return None,
        1 => return Some(1),
        _ => {}
    }
    let tol = section_tolerance(points, scale, cfg.rel_tol);
    (1..=cfg.max_period).find(|&n| {
        let n = n as usize;
        2 * n <= points.len()
            && points.iter().zip(&points[n..]).all(|(a, b)| (b - a).amax() < tol)
            && points.iter().enumerate().skip(n).all(|(k, b)| (b - points[k % n]).amax() < tol)
    })
}

/// Number of distinct points: greedy clustering, a point joins the first cluster whose
/// representative is within the tolerance of [`section_tolerance`], else starts a new one.
pub fn distinct_points<const N: usize>(points: &[Vector<N>], scale: f64, rel_tol: f64) -> usize {
    let tol = section_tolerance(points, scale, rel_tol);
    let mut reps: Vec<usize> = Vec::new();
    for (i, p) in points.iter().enumerate() {
        if !reps.iter().any(|&r| (points[r] - p).amax() < tol) {
            reps.push(i);
        }
    }
    reps.len()
}

/// Extent, tolerance, period and distinct-point count in one call.
pub fn analyse_section<const N: usize>(
    points: &[Vector<N>],
    scale: f64,
    cfg: &PeriodConfig,
) -> SectionSummary {
    SectionSummary {
        extent: attractor_extent(points),
        tolerance: section_tolerance(points, scale, cfg.rel_tol),
        period: detect_period(points, scale, cfg),
        distinct: distinct_points(points, scale, cfg.rel_tol),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cycle(n: usize, len: usize, noise: f64) -> Vec<Vector<2>> {
        (0..len)
            .map(|k| {
                let j = (k % n) as f64;
                // deterministic tiny jitter
                let e = noise * (((k * 7919) % 13) as f64 / 13.0 - 0.5);
                Vector::<2>::new(j + e, (j * 0.7).sin() + e)
            })
            .collect()
    }

    #[test]
    fn finds_the_smallest_period_and_counts_points() {
        let cfg = PeriodConfig::default();
        for n in [1usize, 2, 3, 4, 7, 16] {
            // Jitter 1e-6 against an orbit of size 1 (the caller's scale).
            let p = cycle(n, 256, 1e-6);
            assert_eq!(detect_period(&p, 1.0, &cfg), Some(n as u32), "period {n}");
            assert_eq!(distinct_points(&p, 1.0, cfg.rel_tol), n, "distinct {n}");
            // Without the scale, the points' own extent sets it (n > 1: extent ≥ 1).
            if n > 1 {
                assert_eq!(detect_period(&p, 0.0, &cfg), Some(n as u32), "period {n}");
            }
        }
    }

    #[test]
    fn equilibrium_and_equal_points_are_period_one() {
        let p = vec![Vector::<2>::new(3.0, -1.0); 50];
        assert_eq!(detect_period(&p, 0.0, &PeriodConfig::default()), Some(1));
        assert_eq!(attractor_extent(&p), 0.0);
        let z = vec![Vector::<2>::zeros(); 10];
        assert_eq!(detect_period(&z, 0.0, &PeriodConfig::default()), Some(1));
        // Period-1 section points with rounding jitter judged against the orbit's size.
        let j = cycle(1, 100, 1e-9);
        assert_eq!(detect_period(&j, 2.0, &PeriodConfig::default()), Some(1));
    }

    #[test]
    fn irrational_rotation_has_no_period() {
        let w = 2.0_f64.sqrt();
        let p: Vec<Vector<2>> = (0..256)
            .map(|k| {
                let a = std::f64::consts::TAU * w * k as f64;
                Vector::<2>::new(a.cos(), a.sin())
            })
            .collect();
        assert_eq!(detect_period(&p, 0.0, &PeriodConfig::default()), None);
        assert!(distinct_points(&p, 0.0, 1e-3) > 200);
    }

    #[test]
    fn period_beyond_the_limit_is_not_reported() {
        let p = cycle(40, 256, 0.0);
        assert_eq!(detect_period(&p, 0.0, &PeriodConfig::default()), None);
        let cfg = PeriodConfig { max_period: 64, ..Default::default() };
        assert_eq!(detect_period(&p, 0.0, &cfg), Some(40));
    }
}
