//! Stability charts: the Floquet multipliers of a periodic orbit over a grid of forcing
//! frequencies, the kind of instability of each cell, and the boundaries between stable and
//! unstable cells located along ω_h.
//!
//! Two sources of multipliers:
//! - a *linear* periodically varying system (the face gear's in-contact linear mesh, the damped
//!   Mathieu equation): its one-period map is affine, so its monodromy matrix — the same at
//!   every state — holds the multipliers ([`linear_cell`]);
//! - the period-1 orbit of the full nonlinear model, found by the continuation's Newton shooting
//!   ([`orbit_cell`], [`crate::continuation::Shooter::newton`]).
//!
//! A cell is stable when its spectral radius `ρ` is at most 1. An unstable cell is typed by its
//! critical (largest-modulus) multiplier: real and negative `flip`, real and positive `fold`,
//! complex `torus`. A boundary between a stable and an unstable cell is the root of `ρ(ω) − 1`,
//! located by the crate's one root finder ([`crate::roots::illinois_search`]); near it, `ρ − 1`
//! is `−(μ + 1)`, `μ − 1` or `|μ| − 1` of the multiplier that crosses.

use crate::analysis::bifurcation::is_real;
use crate::analysis::lyapunov::{Tangent, TangentState};
use crate::analysis::monodromy::{monodromy, MonodromyError};
use crate::continuation::{ContinuationError, Shooter};
use crate::response::Floquet;
use crate::roots::{illinois_search, Bracket};
use crate::solver::{NoObserver, Solver, SolverStats};
use crate::system::{ForcedSystem, Vector};

/// How an unstable cell loses stability: its critical multiplier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Critical {
    /// A real multiplier below −1 (period doubling; a parametric-resonance tongue).
    Flip,
    /// A real multiplier above +1.
    Fold,
    /// A complex pair outside the unit circle (Neimark–Sacker; a combination resonance).
    Torus,
}

impl Critical {
    /// Every kind, in the order of the chart's legend.
    pub const ALL: [Critical; 3] = [Critical::Flip, Critical::Fold, Critical::Torus];

    /// The table's name: `flip`, `fold` or `torus`.
    pub fn as_str(self) -> &'static str {
        match self {
            Critical::Flip => "flip",
            Critical::Fold => "fold",
            Critical::Torus => "torus",
        }
    }

    /// The kind of an unstable critical multiplier `(re, im)`.
    pub fn of(re: f64, im: f64) -> Critical {
        if !is_real(re, im) {
            Critical::Torus
        } else if re < 0.0 {
            Critical::Flip
        } else {
            Critical::Fold
        }
    }
}

/// One cell of a stability chart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// The spectral radius of the monodromy matrix (the largest multiplier modulus).
    pub rho: f64,
    /// The critical multiplier `(re, im)` (largest modulus).
    pub mu: (f64, f64),
    /// `None` when stable (`ρ ≤ 1`), else the kind of the critical multiplier.
    pub critical: Option<Critical>,
}

impl Cell {
    /// The cell of the multipliers `f`; `None` when they are not finite.
    pub fn of(f: &Floquet) -> Option<Cell> {
        let (re, im) = f.critical()?;
        let rho = re.hypot(im);
        if !rho.is_finite() {
            return None;
        }
        let critical = (rho > 1.0).then(|| Critical::of(re, im));
        Some(Cell { rho, mu: (re, im), critical })
    }

    /// The test function of a boundary: `ρ − 1` (≤ 0 stable, > 0 unstable).
    pub fn margin(&self) -> f64 {
        self.rho - 1.0
    }

    /// Every multiplier on or inside the unit circle.
    pub fn stable(&self) -> bool {
        self.critical.is_none()
    }
}

/// Why a cell has no multipliers.
#[derive(Debug, Clone, thiserror::Error)]
pub enum StabilityError {
    /// The tangent runs failed or left the finite numbers.
    #[error(transparent)]
    Monodromy(#[from] MonodromyError),
    /// Newton shooting found no period-1 orbit.
    #[error("no period-1 orbit: {0}")]
    Orbit(#[from] ContinuationError),
    /// The monodromy matrix has non-finite entries.
    #[error("the monodromy matrix is not finite")]
    NotFinite,
}

/// The cell of a linear periodically varying system `sys` (affine in the state): the
/// multipliers of its one-period map, whose derivative is the same at every state, from `N`
/// tangent runs at `x` (any state). The work is added to `stats`.
pub fn linear_cell<const N: usize, const M: usize, S, T>(
    sys: &S,
    tangent: &mut T,
    x: &Vector<N>,
    stats: &mut SolverStats,
) -> Result<Cell, StabilityError>
where
    S: ForcedSystem<N>,
    T: Solver<M>,
    for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
{
    let m = monodromy(sys, tangent, 0, x, 1, &mut NoObserver, stats)?;
    Cell::of(&Floquet::of(&m.phi, 1, sys.period())).ok_or(StabilityError::NotFinite)
}

/// The cell of the period-1 orbit of `sys` nearest `x0` (Newton shooting on `P(x) − x` to
/// `|P(x) − x| ≤ tol (1 + |x|)` in at most `max_iter` iterations), and the orbit's state at
/// `τ = 0`.
pub fn orbit_cell<const N: usize, const M: usize, S, P, T>(
    sys: &S,
    shooter: &mut Shooter<P, T>,
    x0: &Vector<N>,
    tol: f64,
    max_iter: u32,
) -> Result<(Cell, Vector<N>), StabilityError>
where
    S: ForcedSystem<N>,
    P: Solver<N>,
    T: Solver<M>,
    for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
{
    let (x, m) = shooter.newton(sys, x0, 1, tol, max_iter)?;
    let cell =
        Cell::of(&Floquet::of(&m.monodromy, 1, sys.period())).ok_or(StabilityError::NotFinite)?;
    Ok((cell, x))
}

/// A stability boundary located on ω_h between two cells.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Boundary {
    /// The located ω_h: the secant root of `ρ − 1` on the final bracket.
    pub omega: f64,
    /// The kind of the instability on the unstable side.
    pub kind: Critical,
    /// The critical multiplier of the unstable cell evaluated nearest the root.
    pub mu: (f64, f64),
    /// The final bracket's lower end.
    pub lo: f64,
    /// The final bracket's upper end.
    pub hi: f64,
}

/// The boundary between the cells `a = (ω_a, cell)` and `b`, one stable and the other not
/// (`None` otherwise): the root of `ρ(ω) − 1` by the Illinois method to a bracket of at most
/// `tol`, in at most `max_iter` evaluations of `eval(ω)` (the cell at ω; `None` when it cannot
/// be computed, which ends the search with `None`).
pub fn locate_boundary<F>(
    a: (f64, Cell),
    b: (f64, Cell),
    tol: f64,
    max_iter: u32,
    mut eval: F,
) -> Option<Boundary>
where
    F: FnMut(f64) -> Option<Cell>,
{
    if a.1.stable() == b.1.stable() {
        return None;
    }
    let bracket = Bracket { a: a.0, ga: a.1.margin(), b: b.0, gb: b.1.margin() };
    // Every cell evaluated (a few tens): the type and multiplier are the unstable one's
    // nearest the root.
    let mut seen = vec![a, b];
    let found = illinois_search(bracket, tol, max_iter, |w| {
        let c = eval(w)?;
        seen.push((w, c));
        Some((c.margin(), c))
    })?;
    let Bracket { a: wa, ga, b: wb, gb } = found.bracket;
    let omega = if gb == 0.0 || ga == gb {
        wb
    } else {
        let s = wb - gb * (wb - wa) / (gb - ga);
        s.clamp(wa.min(wb), wa.max(wb))
    };
    let (_, unstable) = seen
        .iter()
        .filter(|(_, c)| !c.stable())
        .min_by(|x, y| (x.0 - omega).abs().total_cmp(&(y.0 - omega).abs()))?;
    let kind = unstable.critical?;
    Some(Boundary { omega, kind, mu: unstable.mu, lo: wa.min(wb), hi: wa.max(wb) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::{Rk4, Rk4Config, Scheme};
    use crate::systems::Mathieu;

    fn rk8(steps: u32) -> Rk4Config {
        Rk4Config { steps_per_period: steps, scheme: Scheme::Rk8, ..Rk4Config::default() }
    }

    fn mathieu_cell(zeta: f64, eps: f64, omega: f64) -> Cell {
        let sys = Mathieu { zeta, eps, omega };
        let mut tangent = Rk4::<4>::new(rk8(128));
        let mut stats = SolverStats::default();
        linear_cell(&sys, &mut tangent, &Vector::<2>::new(0.3, -0.1), &mut stats).unwrap()
    }

    #[test]
    fn cells_are_typed_by_their_critical_multiplier() {
        let f = |mu: Vec<(f64, f64)>| Floquet { period: 1, multipliers: mu, exponent: None };
        let c = Cell::of(&f(vec![(-1.2, 0.0), (0.3, 0.0)])).unwrap();
        assert_eq!((c.critical, c.rho), (Some(Critical::Flip), 1.2));
        let c = Cell::of(&f(vec![(1.01, 0.0)])).unwrap();
        assert_eq!(c.critical, Some(Critical::Fold));
        let c = Cell::of(&f(vec![(0.6, 0.9), (0.6, -0.9)])).unwrap();
        assert_eq!(c.critical, Some(Critical::Torus));
        let c = Cell::of(&f(vec![(0.6, 0.7), (0.6, -0.7)])).unwrap();
        assert!(c.stable() && c.margin() < 0.0);
        assert!(Cell::of(&f(vec![])).is_none());
        assert!(Cell::of(&f(vec![(f64::NAN, 0.0)])).is_none());
    }

    /// The Mathieu monodromy against Liouville's formula det Φ = exp(−2ζT), and the principal
    /// tongue at ω = 2 (flip) against a stable point away from it.
    #[test]
    fn the_mathieu_monodromy_and_its_principal_tongue() {
        let (zeta, eps) = (0.02, 0.3);
        for omega in [1.3, 1.9, 2.0, 2.4] {
            let sys = Mathieu { zeta, eps, omega };
            let mut tangent = Rk4::<4>::new(rk8(128));
            let mut stats = SolverStats::default();
            let m = monodromy(
                &sys,
                &mut tangent,
                0,
                &Vector::<2>::zeros(),
                1,
                &mut NoObserver,
                &mut stats,
            )
            .unwrap();
            let det = m.phi.determinant();
            let want = (-2.0 * zeta * sys.period()).exp();
            assert!((det - want).abs() < 1e-12, "ω {omega}: det {det}, exp(-2ζT) {want}");
        }
        let inside = mathieu_cell(zeta, eps, 2.0);
        assert_eq!(inside.critical, Some(Critical::Flip), "{inside:?}");
        assert!(inside.mu.0 < -1.0);
        let outside = mathieu_cell(zeta, eps, 1.5);
        assert!(outside.stable(), "{outside:?}");
    }

    /// A boundary is the root of ρ − 1 to the tolerance, typed from the unstable side; cells of
    /// one stability have none.
    #[test]
    fn a_boundary_is_located_to_the_tolerance() {
        // An analytic chart: a flip multiplier −(1 + (ω − 1.3)) for ω > 1.3, stable before.
        let cell = |w: f64| {
            let mu = -(1.0 + (w - 1.3)) * (1.0 + 0.1 * (w - 1.3).powi(2));
            Cell { rho: mu.abs(), mu: (mu, 0.0), critical: (mu < -1.0).then_some(Critical::Flip) }
        };
        let mut calls = 0;
        let b = locate_boundary((1.0, cell(1.0)), (2.0, cell(2.0)), 1e-12, 60, |w| {
            calls += 1;
            Some(cell(w))
        })
        .unwrap();
        assert!((b.omega - 1.3).abs() < 1e-12, "{b:?}");
        assert!(b.hi - b.lo <= 1e-12 || cell(b.omega).margin().abs() < 1e-14, "{b:?}");
        assert_eq!(b.kind, Critical::Flip);
        assert!((b.mu.0 + 1.0).abs() < 1e-9, "{b:?}");
        assert!(calls < 60, "{calls}");
        // The other way round, and no boundary between two stable cells.
        let b2 = locate_boundary((2.0, cell(2.0)), (1.0, cell(1.0)), 1e-12, 60, |w| Some(cell(w)))
            .unwrap();
        assert!((b2.omega - 1.3).abs() < 1e-12);
        assert!(locate_boundary((1.0, cell(1.0)), (1.2, cell(1.2)), 1e-12, 60, |w| Some(cell(w)))
            .is_none());
        // A failed evaluation: no boundary claimed.
        assert!(locate_boundary((1.0, cell(1.0)), (2.0, cell(2.0)), 1e-12, 60, |_| None).is_none());
    }

    /// The Mathieu tongue's left edge at ε = 0.3, ζ = 0.02: where 1 + tr Φ + det Φ = 0 (a
    /// multiplier at −1), which is independent of the ρ − 1 test function.
    #[test]
    fn the_mathieu_edge_has_a_multiplier_at_minus_one() {
        let (zeta, eps) = (0.02, 0.3);
        let b = locate_boundary(
            (1.7, mathieu_cell(zeta, eps, 1.7)),
            (2.0, mathieu_cell(zeta, eps, 2.0)),
            1e-12,
            60,
            |w| Some(mathieu_cell(zeta, eps, w)),
        )
        .unwrap();
        assert_eq!(b.kind, Critical::Flip);
        let sys = Mathieu { zeta, eps, omega: b.omega };
        let mut tangent = Rk4::<4>::new(rk8(128));
        let mut stats = SolverStats::default();
        let m =
            monodromy(&sys, &mut tangent, 0, &Vector::<2>::zeros(), 1, &mut NoObserver, &mut stats)
                .unwrap();
        let char_at_minus_one = 1.0 + m.phi.trace() + m.phi.determinant();
        assert!(char_at_minus_one.abs() < 1e-10, "{b:?}: {char_at_minus_one}");
    }
}
