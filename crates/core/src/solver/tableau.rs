//! The explicit Runge–Kutta formulas as data: one [`Tableau`] type, a constant per method
//! (classical RK4, Butcher's RK6, Cooper–Verner's RK8, Dormand–Prince 5(4)), and the stage
//! combination the period-locked schemes take ([`scheme_step`]).
//!
//! Each tableau records, beside `a`, `b`, `c`, the forcing-table column of every stage
//! (`col`), so that a whole grid step can take its time dependence from a table built once per
//! job. RK4 keeps its hand-written combination (`rk4_combine`, the same arithmetic as its
//! tableau but summed in the classical order): a generic sum would change its rounding and so
//! every RK4 dataset. The DP5 solver reads its coefficients from [`DP5`] but keeps its own
//! stage code: its error estimate and dense output read the stages, and a crossing step skips
//! the FSAL stage the generic combination would evaluate.

use crate::system::{ForcedSystem, Forcing, Region, Vector};

/// The explicit Runge–Kutta formula of the period-locked integrator. A higher order buys a
/// longer step for the same error (the error goes with `h^p`) at more evaluations per step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scheme {
    /// Classical RK4: order 4, 4 evaluations per step.
    #[default]
    Rk4,
    /// Butcher's 7-stage formula (1964): order 6.
    Rk6,
    /// Cooper and Verner's 11-stage formula (1972): order 8.
    Rk8,
}

impl Scheme {
    /// Classical order of the formula.
    pub fn order(self) -> u32 {
        match self {
            Scheme::Rk4 => 4,
            Scheme::Rk6 => 6,
            Scheme::Rk8 => 8,
        }
    }

    /// Right-hand-side evaluations per step.
    pub fn stages(self) -> usize {
        match self {
            Scheme::Rk4 => RK4.c.len(),
            Scheme::Rk6 => RK6.c.len(),
            Scheme::Rk8 => RK8.c.len(),
        }
    }

    /// Stability limit on the imaginary axis: the largest `y` with `|R(i y')| ≤ 1` for all
    /// `y' ≤ y`, `R` the formula's stability polynomial (computed from the tableaux: RK4
    /// `2√2`, Butcher's RK6 only 0.60, Cooper–Verner's RK8 3.39). The face gear's fastest modes
    /// are lightly damped, their eigenvalues next to that axis: `h · rate` must stay below this.
    pub fn stability_limit(self) -> f64 {
        match self {
            Scheme::Rk4 => 2.828,
            Scheme::Rk6 => 0.604,
            Scheme::Rk8 => 3.397,
        }
    }

    /// Phases (fractions of a step) at which the stages sample the time dependence, the step
    /// start first, the step end (1) not included: the columns of the forcing table.
    pub(crate) fn columns(self) -> &'static [f64] {
        match self {
            Scheme::Rk4 => RK4.columns,
            Scheme::Rk6 => RK6.columns,
            Scheme::Rk8 => RK8.columns,
        }
    }
}

/// An explicit Runge–Kutta tableau with `S` stages; stage `i` samples the time dependence at
/// `columns[col[i]]` of the step (`col[i] = columns.len()`: the step end).
pub(crate) struct Tableau<const S: usize> {
    pub(crate) c: [f64; S],
    pub(crate) a: [[f64; S]; S],
    pub(crate) b: [f64; S],
    pub(crate) col: [usize; S],
    pub(crate) columns: &'static [f64],
}

/// The classical fourth-order formula (Kutta, 1901), 4 stages. Its combination is
/// `rk4_combine` (same coefficients, classical summation order).
pub(crate) const RK4: Tableau<4> = Tableau {
    c: [0.0, 0.5, 0.5, 1.0],
    a: [[0.0; 4], [0.5, 0.0, 0.0, 0.0], [0.0, 0.5, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]],
    b: [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0],
    col: [0, 1, 1, 2],
    columns: &[0.0, 0.5],
};

/// Dormand–Prince 5(4), 7 stages with FSAL (the last row of `a` is `b`; E. Hairer, S. P.
/// Nørsett, G. Wanner, *Solving ODEs I*, Table II.5.2). The embedded error weights `b5 − b4` are
/// [`DP5_ERROR`], the dense output of order 4 (Hairer's CONTD5) [`DP5_DENSE`].
pub(crate) const DP5: Tableau<7> = Tableau {
    c: [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0],
    a: [
        [0.0; 7],
        [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0, 0.0],
        [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0, 0.0],
        [
            9017.0 / 3168.0,
            -355.0 / 33.0,
            46732.0 / 5247.0,
            49.0 / 176.0,
            -5103.0 / 18656.0,
            0.0,
            0.0,
        ],
        [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0],
    ],
    b: [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0],
    col: [0, 1, 2, 3, 4, 5, 5],
    columns: &[0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0],
};

/// Error weights `b5 − b4` of [`DP5`] (stage 2 has weight 0).
pub(crate) const DP5_ERROR: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// Dense-output weights of [`DP5`] (Hairer's CONTD5; stage 2 has weight 0).
pub(crate) const DP5_DENSE: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// Butcher's sixth-order formula with 7 stages (J. C. Butcher, "On Runge–Kutta processes of high
/// order", J. Austral. Math. Soc. 4, 1964, 179–194).
pub(crate) const RK6: Tableau<7> = Tableau {
    c: [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0, 0.5, 0.5, 1.0],
    a: [
        [0.0; 7],
        [1.0 / 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 2.0 / 3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.0 / 12.0, 1.0 / 3.0, -1.0 / 12.0, 0.0, 0.0, 0.0, 0.0],
        [-1.0 / 16.0, 9.0 / 8.0, -3.0 / 16.0, -3.0 / 8.0, 0.0, 0.0, 0.0],
        [0.0, 9.0 / 8.0, -3.0 / 8.0, -3.0 / 4.0, 0.5, 0.0, 0.0],
        [9.0 / 44.0, -9.0 / 11.0, 63.0 / 44.0, 18.0 / 11.0, 0.0, -16.0 / 11.0, 0.0],
    ],
    b: [11.0 / 120.0, 0.0, 27.0 / 40.0, 27.0 / 40.0, -4.0 / 15.0, -4.0 / 15.0, 11.0 / 120.0],
    col: [0, 1, 3, 1, 2, 2, 4],
    columns: &[0.0, 1.0 / 3.0, 0.5, 2.0 / 3.0],
};

/// √21, for [`RK8`].
const SQRT21: f64 = 4.582_575_694_955_84;
/// The two irrational nodes of [`RK8`], `1/2 ∓ √21/14`.
const CV_LO: f64 = 0.5 - SQRT21 / 14.0;
const CV_HI: f64 = 0.5 + SQRT21 / 14.0;

/// Cooper and Verner's eighth-order formula with 11 stages (G. J. Cooper, J. H. Verner, "Some
/// explicit Runge–Kutta methods of high order", SIAM J. Numer. Anal. 9, 1972, 389–405).
pub(crate) const RK8: Tableau<11> = {
    let s = SQRT21;
    let mut a = [[0.0; 11]; 11];
    a[1][0] = 0.5;
    a[2][0] = 0.25;
    a[2][1] = 0.25;
    a[3][0] = 1.0 / 7.0;
    a[3][1] = -1.0 / 14.0 + 3.0 / 98.0 * s;
    a[3][2] = 3.0 / 7.0 - 5.0 / 49.0 * s;
    a[4][0] = 11.0 / 84.0 - s / 84.0;
    a[4][2] = 2.0 / 7.0 - 4.0 / 63.0 * s;
    a[4][3] = 1.0 / 12.0 + s / 252.0;
    a[5][0] = 5.0 / 48.0 - s / 48.0;
    a[5][2] = 0.25 - s / 36.0;
    a[5][3] = -77.0 / 120.0 - 7.0 / 180.0 * s;
    a[5][4] = 63.0 / 80.0 + 7.0 / 80.0 * s;
    a[6][0] = 5.0 / 21.0 + s / 42.0;
    a[6][2] = -48.0 / 35.0 - 92.0 / 315.0 * s;
    a[6][3] = 211.0 / 30.0 + 29.0 / 18.0 * s;
    a[6][4] = -36.0 / 5.0 - 23.0 / 14.0 * s;
    a[6][5] = 9.0 / 5.0 + 13.0 / 35.0 * s;
    a[7][0] = 1.0 / 14.0;
    a[7][4] = 1.0 / 9.0 + s / 42.0;
    a[7][5] = 13.0 / 63.0 + s / 21.0;
    a[7][6] = 1.0 / 9.0;
    a[8][0] = 1.0 / 32.0;
    a[8][4] = 91.0 / 576.0 + 7.0 / 192.0 * s;
    a[8][5] = 11.0 / 72.0;
    a[8][6] = -385.0 / 1152.0 + 25.0 / 384.0 * s;
    a[8][7] = 63.0 / 128.0 - 13.0 / 128.0 * s;
    a[9][0] = 1.0 / 14.0;
    a[9][4] = 1.0 / 9.0;
    a[9][5] = -733.0 / 2205.0 + s / 15.0;
    a[9][6] = 515.0 / 504.0 - 37.0 / 168.0 * s;
    a[9][7] = -51.0 / 56.0 + 11.0 / 56.0 * s;
    a[9][8] = 132.0 / 245.0 - 4.0 / 35.0 * s;
    a[10][4] = -7.0 / 3.0 - 7.0 / 18.0 * s;
    a[10][5] = -2.0 / 5.0 - 28.0 / 45.0 * s;
    a[10][6] = -91.0 / 24.0 + 53.0 / 72.0 * s;
    a[10][7] = 301.0 / 72.0 - 53.0 / 72.0 * s;
    a[10][8] = 28.0 / 45.0 + 28.0 / 45.0 * s;
    a[10][9] = 49.0 / 18.0 + 7.0 / 18.0 * s;
    Tableau {
        c: [0.0, 0.5, 0.5, CV_LO, CV_LO, 0.5, CV_HI, CV_HI, 0.5, CV_LO, 1.0],
        a,
        b: [
            1.0 / 20.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            49.0 / 180.0,
            16.0 / 45.0,
            49.0 / 180.0,
            1.0 / 20.0,
        ],
        col: [0, 2, 2, 1, 1, 2, 3, 3, 2, 1, 4],
        columns: &[0.0, CV_LO, 0.5, CV_HI],
    }
};

/// Most stages of a [`Scheme`].
pub(crate) const MAX_STAGES: usize = 11;

/// The stage vectors of one step (`ks[0]` = `k1` for the tableau formulas) and the stage input.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Stages<const N: usize> {
    pub(crate) tmp: Vector<N>,
    pub(crate) ks: [Vector<N>; MAX_STAGES],
}

/// One explicit step: from `(t0, x)`, its slope `k1 = f(t0, x)` given, to `t1`, in the smooth
/// field of `region`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepSpan<'a, const N: usize> {
    pub(crate) t0: f64,
    pub(crate) t1: f64,
    pub(crate) x: &'a Vector<N>,
    pub(crate) k1: &'a Vector<N>,
    pub(crate) region: Region,
}

/// The classical RK4 combination over `step`; `field(t, col, y, dy)` evaluates the three later
/// stages (`col` the forcing-table column: 1 the midpoint, 2 the step end).
#[inline(always)]
fn rk4_combine<const N: usize, F: FnMut(f64, usize, &Vector<N>, &mut Vector<N>)>(
    step: StepSpan<'_, N>,
    w: &mut Stages<N>,
    out: &mut Vector<N>,
    mut field: F,
) {
    let StepSpan { t0, t1, x, k1, .. } = step;
    let h = t1 - t0;
    let hh = 0.5 * h;
    let tm = t0 + hh;
    w.tmp = *x + *k1 * hh;
    field(tm, 1, &w.tmp, &mut w.ks[1]);
    w.tmp = *x + w.ks[1] * hh;
    field(tm, 1, &w.tmp, &mut w.ks[2]);
    w.tmp = *x + w.ks[2] * h;
    field(t1, 2, &w.tmp, &mut w.ks[3]);
    *out = *x + (*k1 + (w.ks[1] + w.ks[2]) * 2.0 + w.ks[3]) * (h / 6.0);
}

/// The combination of a tableau over `step`; `field(t, col, y, dy)` evaluates the later stages
/// (`col` as in [`Tableau`]).
#[inline(always)]
// The stage loops index the tableau and the stages together, as the formulas do.
#[allow(clippy::needless_range_loop)]
fn tableau_combine<
    const N: usize,
    const S: usize,
    F: FnMut(f64, usize, &Vector<N>, &mut Vector<N>),
>(
    tab: &Tableau<S>,
    step: StepSpan<'_, N>,
    w: &mut Stages<N>,
    out: &mut Vector<N>,
    mut field: F,
) {
    let StepSpan { t0, t1, x, k1, .. } = step;
    let h = t1 - t0;
    w.ks[0] = *k1;
    // Stage by stage with a literal index, so that the sums over earlier stages unroll and the
    // tableau's zeros fold away (a loop over the stages is not unrolled: the field is big).
    macro_rules! stage {
        ($i:literal) => {
            if $i < S {
                w.tmp = *x;
                for j in 0..$i {
                    let a = tab.a[$i][j];
                    if a != 0.0 {
                        w.tmp += w.ks[j] * (a * h);
                    }
                }
                let t = if tab.c[$i] == 1.0 { t1 } else { t0 + tab.c[$i] * h };
                field(t, tab.col[$i], &w.tmp, &mut w.ks[$i]);
            }
        };
    }
    stage!(1);
    stage!(2);
    stage!(3);
    stage!(4);
    stage!(5);
    stage!(6);
    stage!(7);
    stage!(8);
    stage!(9);
    stage!(10);
    *out = *x;
    for j in 0..S {
        let b = tab.b[j];
        if b != 0.0 {
            *out += w.ks[j] * (b * h);
        }
    }
}

/// One step of `scheme` over `step`, `field` as in [`tableau_combine`].
#[inline(always)]
pub(crate) fn scheme_combine<const N: usize, F: FnMut(f64, usize, &Vector<N>, &mut Vector<N>)>(
    scheme: Scheme,
    step: StepSpan<'_, N>,
    w: &mut Stages<N>,
    out: &mut Vector<N>,
    field: F,
) {
    match scheme {
        Scheme::Rk4 => rk4_combine(step, w, out, field),
        Scheme::Rk6 => tableau_combine(&RK6, step, w, out, field),
        Scheme::Rk8 => tableau_combine(&RK8, step, w, out, field),
    }
}

/// One step of `scheme` over `step` (`stages − 1` right-hand-side evaluations).
#[inline(always)]
pub(crate) fn scheme_step<const N: usize, S: ForcedSystem<N>>(
    scheme: Scheme,
    sys: &S,
    step: StepSpan<'_, N>,
    w: &mut Stages<N>,
    out: &mut Vector<N>,
) {
    let region = step.region;
    scheme_combine(scheme, step, w, out, |t, _, y, dy| sys.rhs(t, y, region, dy));
}

/// [`scheme_step`] over one whole grid step with the system's time dependence taken from the
/// forcing table: `row` holds the step's columns and, last, the step end (`k1` was evaluated
/// with the table too).
#[inline(always)]
pub(crate) fn scheme_step_tabulated<const N: usize, S: ForcedSystem<N>>(
    scheme: Scheme,
    sys: &S,
    step: StepSpan<'_, N>,
    row: &[Forcing],
    w: &mut Stages<N>,
    out: &mut Vector<N>,
) {
    let region = step.region;
    scheme_combine(scheme, step, w, out, |t, col, y, dy| {
        sys.rhs_forced(t, &row[col], y, region, dy)
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tableaux_are_consistent() {
        // Row sums equal the nodes; the weights sum to one; every stage's table column is at
        // its node; the formulas are explicit.
        fn check<const S: usize>(tab: &Tableau<S>) {
            let b: f64 = tab.b.iter().sum();
            assert!((b - 1.0).abs() < 1e-14, "weights sum {b}");
            for i in 0..S {
                let row: f64 = tab.a[i].iter().sum();
                assert!((row - tab.c[i]).abs() < 1e-13, "row {i}: {row} vs {}", tab.c[i]);
                let phase = tab.columns.get(tab.col[i]).copied().unwrap_or(1.0);
                assert_eq!(phase, tab.c[i], "stage {i} column");
                assert!(tab.a[i][i..].iter().all(|&a| a == 0.0), "row {i} is not explicit");
            }
        }
        check(&RK4);
        check(&RK6);
        check(&RK8);
        check(&DP5);
        assert_eq!(DP5.a[6], DP5.b, "DP5 is FSAL");
        assert!(DP5_ERROR.iter().sum::<f64>().abs() < 1e-15);
        assert_eq!((Scheme::Rk4.stages(), Scheme::Rk6.stages(), Scheme::Rk8.stages()), (4, 7, 11));
    }
}
