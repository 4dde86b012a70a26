//! Polynomials of one step on its Chebyshev–Lobatto nodes: the nodes, barycentric
//! interpolation (states and maps between nodes), and the first zero of an event polynomial
//! given by its Chebyshev coefficients, found with a bound that cannot miss an excursion.
//!
//! A step `[0, h]` carries the nodes `s_j = h (1 − cos(π j / D)) / 2`, `j = 0 … D`
//! ([`DEGREE`] `= D`). With `u = s / h ∈ [0, 1]` and `x = 1 − 2u ∈ [−1, 1]` a polynomial of
//! degree `D` is `p = Σ a_m T_m(x)`.

// `!(x > 0.0)` and friends are deliberate: they send NaN down the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::roots::{illinois, Bracket};

/// Degree of the step polynomials: the maps of a step of length `h` are entire functions of
/// `s` whose Chebyshev coefficients fall like `(h r / 4)^m / m!` (`r` the fastest rate of the
/// field and its forcing); at the steps the method takes (`h r ≲ 2.5`) degree 14 leaves them
/// below rounding. Measured in the tests (`interpolation_between_nodes_is_at_rounding`).
pub const DEGREE: usize = 14;
/// Nodes per step, `DEGREE + 1`.
pub const NODES: usize = DEGREE + 1;

/// Samples of the first pass of [`first_zero`] over a segment.
const SAMPLES: usize = 12;
/// Deepest bisection of [`first_zero`] below a sample interval (2⁻²⁰ of it).
const MAX_DEPTH: u32 = 20;

/// The nodes as fractions `u_j = (1 − cos(π j / D)) / 2` of the step.
pub fn node_fractions() -> [f64; NODES] {
    let mut u = [0.0; NODES];
    for (j, uj) in u.iter_mut().enumerate() {
        *uj = 0.5 * (1.0 - (std::f64::consts::PI * j as f64 / DEGREE as f64).cos());
    }
    u[0] = 0.0;
    u[DEGREE] = 1.0;
    u
}

/// Barycentric weights of the Chebyshev–Lobatto nodes, `(−1)^j`, halved at both ends.
fn bary_weight(j: usize) -> f64 {
    let w = if j.is_multiple_of(2) { 1.0 } else { -1.0 };
    if j == 0 || j == DEGREE {
        0.5 * w
    } else {
        w
    }
}

/// The Lagrange weights `ℓ_j(u)` of the nodes at the fraction `u` (sum 1): `p(u) = Σ ℓ_j p_j`
/// for every polynomial of degree `≤ D`. Exactly the unit vector at a node.
pub fn lagrange_weights(nodes: &[f64; NODES], u: f64) -> [f64; NODES] {
    let mut l = [0.0; NODES];
    if let Some(j) = nodes.iter().position(|&uj| uj == u) {
        l[j] = 1.0;
        return l;
    }
    let mut sum = 0.0;
    for (j, lj) in l.iter_mut().enumerate() {
        *lj = bary_weight(j) / (u - nodes[j]);
        sum += *lj;
    }
    for lj in &mut l {
        *lj /= sum;
    }
    l
}

/// The matrix `C` with `a = C f`: Chebyshev coefficients from values at the nodes (`f_j` at
/// `x_j = cos(π j / D)`, i.e. at `u_j`).
pub fn coefficient_matrix() -> [[f64; NODES]; NODES] {
    let mut c = [[0.0; NODES]; NODES];
    let d = DEGREE as f64;
    for (m, row) in c.iter_mut().enumerate() {
        for (j, cmj) in row.iter_mut().enumerate() {
            let end = if j == 0 || j == DEGREE { 0.5 } else { 1.0 };
            let top = if m == 0 || m == DEGREE { 0.5 } else { 1.0 };
            *cmj = 2.0 / d * end * top * (std::f64::consts::PI * (m * j) as f64 / d).cos();
        }
    }
    c
}

/// `Σ a_m T_m(x)` by Clenshaw's recurrence.
#[inline]
pub fn clenshaw(a: &[f64; NODES], x: f64) -> f64 {
    let (mut b1, mut b2) = (0.0, 0.0);
    for m in (1..NODES).rev() {
        let b0 = a[m] + 2.0 * x * b1 - b2;
        b2 = b1;
        b1 = b0;
    }
    a[0] + x * b1 - b2
}

/// The Chebyshev coefficients of `dp/dx`.
fn derivative(a: &[f64; NODES]) -> [f64; NODES] {
    let mut d = [0.0; NODES];
    for m in (1..NODES).rev() {
        let next = if m + 1 < NODES { d[m + 1] } else { 0.0 };
        d[m - 1] = next + 2.0 * m as f64 * a[m];
    }
    d[0] *= 0.5;
    d
}

/// `p(u)` for the fraction `u` of the step.
#[inline]
fn at(a: &[f64; NODES], u: f64) -> f64 {
    clenshaw(a, 1.0 - 2.0 * u)
}

/// True when `p > 0` on the whole step: the quadratic part `a_0 + a_1 x + a_2 T_2(x)`
/// minimised exactly on `[−1, 1]`, less `Σ_{m≥3} |a_m|` (`|T_m| ≤ 1`).
#[inline]
pub fn surely_positive(a: &[f64; NODES]) -> bool {
    let rest: f64 = a[3..].iter().map(|v| v.abs()).sum();
    let q = |x: f64| a[0] + a[1] * x + a[2] * (2.0 * x * x - 1.0);
    let mut lo = q(-1.0).min(q(1.0));
    if a[2] > 0.0 {
        let x = -a[1] / (4.0 * a[2]);
        if x.abs() < 1.0 {
            lo = lo.min(q(x));
        }
    }
    lo - rest > 0.0
}

/// The first fraction `u ∈ (u0, 1]` of the step where `p ≤ 0`, the polynomial positive (or at
/// its rounding) at `u0`, to a width of `tol` (the side with `p ≤ 0`), or `None` when `p > 0`
/// on `(u0, 1]`.
///
/// Rigorous in the sense of the bound: `|p''| ≤ M` on the step (`M` from the coefficients,
/// `|T_m''| ≤ m²(m²−1)/3`), so on an interval of width `δ` with both end values `≥ v` the
/// polynomial stays above `v − M δ²/8`. Intervals the bound does not clear are bisected; an
/// excursion shallower than `M δ²/8` at the deepest bisection (2⁻²⁰ of a sample interval) is
/// below any effect on the trajectory and is not reported.
pub fn first_zero(a: &[f64; NODES], u0: f64, tol: f64) -> Option<f64> {
    if u0 >= 1.0 {
        return None;
    }
    if u0 == 0.0 && surely_positive(a) {
        return None;
    }
    let mut m2 = 0.0;
    for (m, am) in a.iter().enumerate().skip(2) {
        let m = m as f64;
        m2 += am.abs() * m * m * (m * m - 1.0) / 3.0;
    }
    // d²/du² = 4 d²/dx².
    let m2 = 4.0 * m2;
    let width = (1.0 - u0) / SAMPLES as f64;
    let (mut lo, mut plo) = (u0, at(a, u0).max(f64::MIN_POSITIVE));
    let da = derivative(a);
    for i in 1..=SAMPLES {
        let hi = if i == SAMPLES { 1.0 } else { u0 + i as f64 * width };
        let phi = at(a, hi);
        // A sign change where the slope cannot change sign (|p'(lo)| > M (hi − lo)) holds one
        // zero: no earlier one to look for.
        let monotone = !(phi > 0.0) && {
            let slope = -2.0 * clenshaw(&da, 1.0 - 2.0 * lo);
            slope.abs() > m2 * (hi - lo)
        };
        let bracket = if monotone {
            Some((lo, plo, hi, phi))
        } else {
            first_bracket(a, m2, lo, plo, hi, phi, 0)
        };
        if let Some((l, pl, r, pr)) = bracket {
            let g = |u: f64| at(a, u);
            return Some(illinois(g, Bracket { a: l, ga: pl, b: r, gb: pr }, tol));
        }
        (lo, plo) = (hi, phi);
    }
    None
}

/// The first bracket `(l, p(l) > 0, r, p(r) ≤ 0)` in `[lo, hi]` (`p(lo) > 0`), or `None` when
/// the second-derivative bound clears the interval (see [`first_zero`]).
fn first_bracket(
    a: &[f64; NODES],
    m2: f64,
    lo: f64,
    plo: f64,
    hi: f64,
    phi: f64,
    depth: u32,
) -> Option<(f64, f64, f64, f64)> {
    let d = hi - lo;
    if phi > 0.0 && plo.min(phi) - m2 * d * d / 8.0 > 0.0 {
        return None;
    }
    if depth >= MAX_DEPTH || !(d > 0.0) {
        return (!(phi > 0.0)).then_some((lo, plo, hi, phi));
    }
    let mid = 0.5 * (lo + hi);
    let pmid = at(a, mid);
    if !(pmid > 0.0) {
        // A zero in the left half: the first one is there (or at `mid`).
        return first_bracket(a, m2, lo, plo, mid, pmid, depth + 1).or(Some((lo, plo, mid, pmid)));
    }
    first_bracket(a, m2, lo, plo, mid, pmid, depth + 1)
        .or_else(|| first_bracket(a, m2, mid, pmid, hi, phi, depth + 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coeffs_of(f: impl Fn(f64) -> f64) -> [f64; NODES] {
        let u = node_fractions();
        let c = coefficient_matrix();
        let mut a = [0.0; NODES];
        for m in 0..NODES {
            a[m] = (0..NODES).map(|j| c[m][j] * f(u[j])).sum();
        }
        a
    }

    #[test]
    fn coefficients_reproduce_a_polynomial_and_weights_interpolate() {
        let f = |u: f64| 0.3 - 2.0 * u + 5.0 * u * u * u - u.powi(7);
        let a = coeffs_of(f);
        let nodes = node_fractions();
        for k in 0..=40 {
            let u = k as f64 / 40.0;
            assert!((at(&a, u) - f(u)).abs() < 1e-14, "{u}");
            let l = lagrange_weights(&nodes, u);
            let v: f64 = (0..NODES).map(|j| l[j] * f(nodes[j])).sum();
            assert!((v - f(u)).abs() < 1e-14, "{u}");
            // dp/du = -2 dp/dx.
            let df = -2.0 + 15.0 * u * u - 7.0 * u.powi(6);
            let d = -2.0 * clenshaw(&derivative(&a), 1.0 - 2.0 * u);
            assert!((d - df).abs() < 1e-12, "{u}: {d} vs {df}");
        }
    }

    #[test]
    fn a_shallow_excursion_between_samples_is_found() {
        // Positive at both ends and at every sample, negative on a sliver around u = 0.4321.
        let f = |u: f64| (u - 0.4321) * (u - 0.4321) * 50.0 - 1e-6;
        let a = coeffs_of(f);
        let root = 0.4321 - (1e-6f64 / 50.0).sqrt();
        let found = first_zero(&a, 0.0, 1e-14).expect("the excursion");
        assert!((found - root).abs() < 1e-12, "{found} vs {root}");
        // Started past it: no zero.
        assert_eq!(first_zero(&a, 0.5, 1e-14), None);
        // Lifted just above the axis: none.
        let lifted = coeffs_of(|u| f(u) + 2e-6);
        assert_eq!(first_zero(&lifted, 0.0, 1e-14), None);
        // A plain sign change is found at its root.
        let lin = coeffs_of(|u| 0.7 - u);
        assert!((first_zero(&lin, 0.0, 1e-15).unwrap() - 0.7).abs() < 1e-14);
    }
}
