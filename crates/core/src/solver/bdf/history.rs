//! The history of the Gear method: the backward-difference array `D` of the interpolating
//! polynomial on an equally spaced grid (SciPy `bdf.py`), its re-sampling when the spacing
//! changes (`change_d`), its evaluation between grid points, and the weighted norm of the
//! error tests.

// Index loops over the difference array mirror the formulas.
#![allow(clippy::needless_range_loop)]

use super::{Bdf, D_ROWS, MAX_ORDER};
use crate::system::Vector;

impl<const N: usize> Bdf<N> {
    /// Re-grids the history after a step that ended at `self.t` with state `self.x`: the new
    /// history (spacing `h_new`, order `q`) interpolates `self.x` and the polynomial of the saved
    /// history (the one at the start of the step) at `t − j h_new`.
    pub(super) fn regrid(&mut self, h_new: f64, q: usize) {
        let mut v = [Vector::<N>::zeros(); D_ROWS];
        v[0] = self.x;
        let q_old = self.order;
        for (j, slot) in v.iter_mut().enumerate().take(q + 1).skip(1) {
            let tj = self.t - j as f64 * h_new;
            interpolate(&self.saved, q_old, self.saved_h, self.saved_t, tj, slot);
        }
        let mut d = [Vector::<N>::zeros(); D_ROWS];
        differences_from_values(&mut v, q, &mut d);
        self.d[..=q].copy_from_slice(&d[..=q]);
        self.h = h_new;
        self.order = q;
    }

    /// The trial step's difference array (based at `t + h`, spacing `h`): `D` after the update.
    pub(super) fn trial_history(&self, dsum: &Vector<N>) -> [Vector<N>; D_ROWS] {
        let q = self.order;
        let mut dt = [Vector::<N>::zeros(); D_ROWS];
        dt[q + 1] = *dsum;
        for i in (0..=q).rev() {
            dt[i] = self.d[i] + dt[i + 1];
        }
        dt
    }
}

/// Weighted RMS norm `sqrt(mean((v_i w_i)²))`.
#[inline]
pub(super) fn wrms<const N: usize>(v: &Vector<N>, w: &Vector<N>) -> f64 {
    let mut s = 0.0;
    for i in 0..N {
        let x = v[i] * w[i];
        s += x * x;
    }
    (s / N as f64).sqrt()
}

/// `R` of SciPy's `compute_R`: re-sampling matrix of the difference array for a spacing
/// change by `factor` (upper-left `(q+1) x (q+1)` block).
fn compute_r(q: usize, factor: f64) -> [[f64; MAX_ORDER + 1]; MAX_ORDER + 1] {
    let mut r = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    for j in 0..=q {
        r[0][j] = 1.0;
    }
    for i in 1..=q {
        for j in 1..=q {
            r[i][j] = r[i - 1][j] * (i as f64 - 1.0 - factor * j as f64) / i as f64;
        }
    }
    r
}

/// Re-samples the difference array `d[0..=q]` from spacing `h` to spacing `factor * h`.
pub(super) fn change_d<const N: usize>(d: &mut [Vector<N>; D_ROWS], q: usize, factor: f64) {
    let r = compute_r(q, factor);
    let u = compute_r(q, 1.0);
    let mut ru = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    for i in 0..=q {
        for j in 0..=q {
            let mut s = 0.0;
            for k in 0..=q {
                s += r[i][k] * u[k][j];
            }
            ru[i][j] = s;
        }
    }
    let mut out = [Vector::<N>::zeros(); MAX_ORDER + 1];
    for (i, o) in out.iter_mut().enumerate().take(q + 1) {
        for (j, dj) in d.iter().enumerate().take(q + 1) {
            if ru[j][i] != 0.0 {
                o.axpy(ru[j][i], dj, 1.0);
            }
        }
    }
    d[..=q].copy_from_slice(&out[..=q]);
}

/// Evaluates the interpolating polynomial of a difference array (order `q`, spacing `h`, based
/// at `t_base`) at time `t`.
pub(super) fn interpolate<const N: usize>(
    d: &[Vector<N>; D_ROWS],
    q: usize,
    h: f64,
    t_base: f64,
    t: f64,
    out: &mut Vector<N>,
) {
    let sigma = (t - t_base) / h;
    *out = d[0];
    let mut p = 1.0;
    for i in 0..q {
        p *= (sigma + i as f64) / (i as f64 + 1.0);
        out.axpy(p, &d[i + 1], 1.0);
    }
}

/// Backward differences `d[j] = ∇^j v_0` (`j = 0..=q`) of values `v[i]` at `t − i h`
/// (`v` is overwritten).
pub(super) fn differences_from_values<const N: usize>(
    v: &mut [Vector<N>; D_ROWS],
    q: usize,
    d: &mut [Vector<N>; D_ROWS],
) {
    d[0] = v[0];
    for j in 1..=q {
        for i in 0..=q - j {
            let next = v[i + 1];
            v[i] -= next;
        }
        d[j] = v[0];
    }
}
