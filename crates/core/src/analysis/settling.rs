//! The settle test's measures of one recorded window (docs/guide/settling.md): how far a
//! periodic section still is from its orbit, whether a non-periodic section is stationary, and
//! which shorter period a converging section may still collapse to. The driver
//! (`response.rs`) combines them into its verdict.

use crate::system::Vector;

/// Largest difference of the halves' means, in pooled standard deviations.
pub const STATIONARY_MEAN: f64 = 0.5;
/// Largest ratio of the halves' standard deviations.
pub const STATIONARY_STD: f64 = 2.0;

/// Remaining drift `r_n / (1 − |μ|)` of a period-`n` section (`r_n` the largest
/// `|P_{k+n} − P_k|` over the last cycle): the geometric-series distance of the last point to
/// the orbit it converges to. Infinite when `|μ| ≥ 1`.
pub fn remaining_drift<const N: usize>(points: &[Vector<N>], n: usize, mu_abs: f64) -> f64 {
    let len = points.len();
    if len < 2 * n {
        return f64::INFINITY;
    }
    let r = (len - n..len).map(|k| (points[k] - points[k - n]).amax()).fold(0.0, f64::max);
    if mu_abs < 1.0 {
        r / (1.0 - mu_abs)
    } else {
        f64::INFINITY
    }
}

/// Stationarity of a non-periodic section: the probe's section values over the two halves of
/// the window have means within [`STATIONARY_MEAN`] pooled standard deviations and standard
/// deviations within a factor [`STATIONARY_STD`] of each other.
pub fn stationary(series: &[f64]) -> bool {
    let h = series.len() / 2;
    if h < 4 {
        return true;
    }
    let stats = |s: &[f64]| {
        let m = s.iter().sum::<f64>() / s.len() as f64;
        let v = s.iter().map(|x| (x - m).powi(2)).sum::<f64>() / s.len() as f64;
        (m, v.sqrt())
    };
    let (ma, sa) = stats(&series[..h]);
    let (mb, sb) = stats(&series[series.len() - h..]);
    let (_, s) = stats(series);
    if s == 0.0 {
        return true;
    }
    (ma - mb).abs() <= STATIONARY_MEAN * s
        && sa <= STATIONARY_STD * sb.max(1e-300)
        && sb <= STATIONARY_STD * sa.max(1e-300)
}

/// The points the last cycle of a period-`n` section converges to, with `mu` the critical
/// multiplier of the n-period map (`|μ| < 1`): the section's n-period iterates of one phase,
/// `x_j`, approach their limit `L` along that mode, `x_j − L = Re(c μ^j)`, which
/// `(E − μ)(E − μ̄)` annihilates, so `L = (x_{j+2} − 2 Re μ x_{j+1} + |μ|² x_j) / |1 − μ|²`
/// (exact for a real mode and for a rotating pair alike). The last cycle itself when there is
/// no such multiplier or fewer than three cycles.
pub fn cycle_limits<const N: usize>(
    points: &[Vector<N>],
    n: usize,
    mu: Option<(f64, f64)>,
) -> Vec<Vector<N>> {
    let len = points.len();
    match mu.filter(|(re, im)| re.hypot(*im) < 1.0) {
        Some((re, im)) if len >= 3 * n => {
            let m2 = re * re + im * im;
            let den = (1.0 - re).powi(2) + im * im;
            (len - n..len)
                .map(|k| (points[k] - points[k - n] * (2.0 * re) + points[k - 2 * n] * m2) / den)
                .collect()
        }
        _ => points[len.saturating_sub(n)..].to_vec(),
    }
}

/// The smallest divisor `d` of the cycle's length `n` whose shifts `|C_{i+d} − C_i|` are within
/// `radius`: the period a section whose cycle (or cycle limits, [`cycle_limits`]) is `cycle`
/// collapses to.
pub fn collapsed_period<const N: usize>(cycle: &[Vector<N>], radius: f64) -> u32 {
    let n = cycle.len();
    (1..n)
        .filter(|&d| n.is_multiple_of(d))
        .find(|&d| (0..n - d).all(|i| (cycle[i + d] - cycle[i]).amax() <= radius))
        .unwrap_or(n) as u32
}

/// Fewest cycles of a period-`n` section over which [`drifting_away`] judges a drift.
pub const DRIFT_CYCLES: usize = 8;

/// A section that near-repeats with period `n` is drifting away from the orbit it repeats about:
/// over the window its `n`-shifts `P_{k+n} − P_k` of one phase all point the same way (each
/// has a positive inner product with the last of its phase) and the last cycle's are larger
/// than the first cycle's — a slow departure from a periodic orbit whose multiplier is outside
/// the unit circle (`frequency-response.toml`'s down chain at ω_h 2.18 drifts from a period-2
/// saddle by 5e-4 a cycle for hundreds of periods). On a torus the shifts of one phase turn.
pub fn drifting_away<const N: usize>(points: &[Vector<N>], n: usize) -> bool {
    let len = points.len();
    // Over a few cycles the shifts of a torus near a resonance (a loose period n of 20 or so in
    // a 128-point window) turn too little to tell: judged over DRIFT_CYCLES cycles at least.
    if n == 0 || len < DRIFT_CYCLES * n {
        return false;
    }
    let shift = |k: usize| points[k + n] - points[k];
    let last = |k: usize| len - 2 * n + (k % n + n - len % n) % n;
    let steady = (0..len - n).all(|k| shift(k).dot(&shift(last(k))) > 0.0);
    let size = |ks: std::ops::Range<usize>| ks.map(|k| shift(k).norm()).sum::<f64>();
    steady && size(len - 2 * n..len - n) > size(0..n)
}

#[cfg(test)]
mod tests {
    use super::*;

    type V = Vector<2>;

    fn v(a: f64) -> V {
        V::new(a, 0.0)
    }

    #[test]
    fn remaining_drift_is_the_geometric_tail_of_the_last_cycle() {
        // Period 1, shifts 0.1 in the last cycle, |μ| = 0.5: 0.1 / 0.5.
        let pts = [v(1.0), v(1.2), v(1.3)];
        assert!((remaining_drift(&pts, 1, 0.5) - 0.2).abs() < 1e-12);
        assert_eq!(remaining_drift(&pts, 1, 1.0), f64::INFINITY);
        assert_eq!(remaining_drift(&pts, 2, 0.5), f64::INFINITY, "fewer than 2n points");
    }

    #[test]
    fn stationary_tells_a_trend_from_noise() {
        let flat: Vec<f64> = (0..64).map(|k| if k % 2 == 0 { 1.0 } else { -1.0 }).collect();
        assert!(stationary(&flat));
        let trend: Vec<f64> = (0..64).map(f64::from).collect();
        assert!(!stationary(&trend));
        assert!(stationary(&[1.0, 5.0, 9.0]), "too short to judge");
    }

    /// Issue 13, ω_h = 2.2933 at 600 + 200 periods: a period-1 orbit approached along a spiral
    /// (multiplier 0.994 turning 1/25 of a turn a period) repeats with period 25 over the window
    /// and its 25-period drift is within the tolerance, yet it is no period-25 orbit: its last
    /// cycle's 1-shifts are within the tolerance too, so it is period-1.
    #[test]
    fn a_settled_spiral_onto_a_period_1_point_collapses_to_period_1() {
        let (rho, turn) = (0.994f64, std::f64::consts::TAU / 25.0);
        let pts: Vec<V> = (0..200)
            .map(|k| {
                let (r, a) = (1e-4 * rho.powi(k), turn * f64::from(k));
                V::new(1.0 + r * a.cos(), r * a.sin())
            })
            .collect();
        let tol = 1e-4;
        let mu25 = rho.powi(25);
        assert!(remaining_drift(&pts, 25, mu25) < tol, "the 25-map has settled");
        assert!((0..200).all(|k| (pts[k] - pts[k % 25]).amax() <= tol), "repeats with period 25");
        assert!(
            pts.iter().any(|p| (p - pts[0]).amax() > tol),
            "no period-1 window at the tolerance"
        );
        assert_eq!(collapsed_period(&cycle_limits(&pts, 25, Some((mu25, 0.0))), tol), 1);
        assert_eq!(collapsed_period(&pts[175..], tol), 1, "the raw last cycle too");
        // A true period-25 orbit (points far apart) does not collapse.
        let p25: Vec<V> = (0..200).map(|k| v(f64::from(k % 25))).collect();
        assert_eq!(collapsed_period(&cycle_limits(&p25, 25, Some((mu25, 0.0))), tol), 25);
    }

    /// Issue 13, ω_h = 2.185 on the default sweep: a period-1 orbit with multiplier −0.9925
    /// approached from one side; the section alternates, x* ± a·0.9925^k, and repeats with
    /// period 2 over a window while its alternation is above the tolerance. The limits along
    /// the 2-map's multiplier 0.985 coincide: period 1, wherever the alternation stands. A true
    /// period-2 orbit converging along the same multiplier keeps its two limits apart, and a
    /// rotating (complex) mode is not extrapolated.
    #[test]
    fn an_alternation_about_a_period_1_orbit_has_one_limit() {
        let r = -0.9925f64;
        let mu2 = r * r;
        for a in [1e-1, 3e-3, 1.5e-3, 8e-4] {
            let pts: Vec<V> = (0..64).map(|k| v(2.0 + a * r.powi(k))).collect();
            assert_eq!(
                collapsed_period(&cycle_limits(&pts, 2, Some((mu2, 0.0))), 1e-3),
                1,
                "a = {a}"
            );
            let p2: Vec<V> =
                (0..64).map(|k| v(2.0 + 0.5 * f64::from(k % 2) + a * r.powi(k))).collect();
            assert_eq!(
                collapsed_period(&cycle_limits(&p2, 2, Some((mu2, 0.0))), 1e-3),
                2,
                "a = {a}"
            );
        }
        let pts: Vec<V> = (0..64).map(|k| v(2.0 + 0.1 * r.powi(k))).collect();
        assert_eq!(cycle_limits(&pts, 2, None), pts[62..].to_vec(), "no multiplier");
        assert_eq!(cycle_limits(&pts, 2, Some((1.001, 0.0))), pts[62..].to_vec(), "|μ| > 1");
    }

    /// A period-2 orbit approached along a rotating pair of its 2-map (μ = 0.78 + 0.62i, |μ|
    /// = 0.996: hysteresis.toml near its Neimark–Sacker point at 1.2012) keeps its two limits
    /// apart however slowly it converges; a period-1 point approached by a spiral whose 28-map
    /// multiplier is 0.988 (a period-28 window over the record) has one limit, given three cycles.
    #[test]
    fn a_rotating_mode_extrapolates_to_its_limits() {
        let mu = (0.78f64, 0.62f64);
        let (rho, th) = (mu.0.hypot(mu.1), mu.1.atan2(mu.0));
        let pts: Vec<V> = (0..64)
            .map(|k| {
                let (j, ph) = (f64::from(k / 2), f64::from(k % 2));
                let r = 0.05 * rho.powf(j);
                V::new(1.0 + 2.0 * ph + r * (th * j).cos(), 0.5 * ph + r * (th * j).sin())
            })
            .collect();
        let lim = cycle_limits(&pts, 2, Some(mu));
        assert!((lim[0] - V::new(1.0, 0.0)).amax() < 1e-12, "{:?}", lim[0]);
        assert!((lim[1] - V::new(3.0, 0.5)).amax() < 1e-12, "{:?}", lim[1]);
        assert_eq!(collapsed_period(&lim, 1e-3), 2);
        let (rho1, th1) = (0.988f64.powf(1.0 / 28.0), std::f64::consts::TAU / 28.0);
        let spiral: Vec<V> = (0..96)
            .map(|k| {
                let (r, a) = (0.2 * rho1.powi(k), th1 * f64::from(k));
                V::new(2.0 + r * a.cos(), r * a.sin())
            })
            .collect();
        assert_eq!(collapsed_period(&spiral[68..], 1e-3), 28, "the raw cycle does not collapse");
        assert_eq!(collapsed_period(&cycle_limits(&spiral, 28, Some((0.988, 0.0))), 1e-3), 1);
        assert_eq!(cycle_limits(&spiral[..64], 28, Some((0.988, 0.0))).len(), 28);
    }

    /// A period-2 alternation leaving a saddle along its real multiplier 1.0075 of the 2-map
    /// drifts away; the same alternation converging does not, nor do points turning on a
    /// closed curve about a period-2 orbit (a torus).
    #[test]
    fn a_departure_from_a_saddle_drifts_away_and_a_torus_does_not() {
        let alternation = |mu2: f64| -> Vec<V> {
            (0..32)
                .map(|k| {
                    let d = 1e-2 * mu2.powi(k / 2);
                    let ph = f64::from(k % 2);
                    V::new(2.9 - 0.12 * ph + d * (1.0 - 2.0 * ph), 1.5 - 0.12 * ph)
                })
                .collect()
        };
        assert!(drifting_away(&alternation(1.0075), 2));
        assert!(!drifting_away(&alternation(0.99), 2), "converging");
        let torus: Vec<V> = (0..32)
            .map(|k| {
                let (a, ph) = (0.3 * f64::from(k / 2), f64::from(k % 2));
                let r = 1e-2 * 1.01f64.powf(a);
                V::new(2.0 + ph + r * a.cos(), r * a.sin())
            })
            .collect();
        assert!(!drifting_away(&torus, 2), "turning shifts, growing slowly");
        assert!(!drifting_away(&alternation(1.0075)[..5], 2), "too short to judge");
    }

    #[test]
    fn a_period_4_section_with_period_2_shifts_collapses_to_2() {
        let pts: Vec<V> = (0..12).map(|k| v(if k % 2 == 0 { 0.0 } else { 1.0 })).collect();
        assert_eq!(collapsed_period(&pts[8..], 1e-9), 2);
        let p4: Vec<V> = (0..12).map(|k| v(f64::from(k % 4))).collect();
        assert_eq!(collapsed_period(&p4[8..], 1e-9), 4);
    }
}
