//! The settle test's measures of one recorded window (README "Settled transients"): how far a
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

/// The smallest divisor `d` of `n` whose last-cycle shifts `|P_{k+d} − P_k|` are within
/// `radius`: the period the section may still collapse to.
pub fn collapsed_period<const N: usize>(points: &[Vector<N>], n: u32, radius: f64) -> u32 {
    let len = points.len();
    (1..n)
        .filter(|&d| n.is_multiple_of(d))
        .find(|&d| {
            let d = d as usize;
            len >= n as usize + d
                && (len - n as usize..len - d).all(|k| (points[k + d] - points[k]).amax() <= radius)
        })
        .unwrap_or(n)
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
        assert_eq!(collapsed_period(&pts, 25, tol), 1);
        // A true period-25 orbit (points far apart) does not collapse.
        let p25: Vec<V> = (0..200).map(|k| v(f64::from(k % 25))).collect();
        assert_eq!(collapsed_period(&p25, 25, tol), 25);
    }

    #[test]
    fn a_period_4_section_with_period_2_shifts_collapses_to_2() {
        let pts: Vec<V> = (0..12).map(|k| v(if k % 2 == 0 { 0.0 } else { 1.0 })).collect();
        assert_eq!(collapsed_period(&pts, 4, 1e-9), 2);
        let p4: Vec<V> = (0..12).map(|k| v(f64::from(k % 4))).collect();
        assert_eq!(collapsed_period(&p4, 4, 1e-9), 4);
    }
}
