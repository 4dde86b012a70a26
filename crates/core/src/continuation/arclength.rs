//! Pseudo-arclength continuation of fixed points of `Pⁿ` in one parameter `p`.
//!
//! The unknowns are `y = (x, p)` (`N + 1` numbers). From a point `y_k` with unit tangent `t_k`
//! (the null vector of `J = [Φ − I, ∂Pⁿ/∂p]`, oriented along the previous one), the predictor is
//! `y_k + h t_k` and the corrector is Newton's method on `Pⁿ(x) − x = 0`,
//! `t_k · (y − y_k) = h`: its matrix `[J; t_kᵀ]` stays regular at a fold, so the branch is
//! followed around it. `∂Pⁿ/∂p` is a central difference of two plain runs. The step grows
//! (×1.5) after a corrector that converged in ≤ 2 iterations, shrinks (×0.6) after ≥ 5, and is
//! halved and retried when the corrector fails or the tangent turns by more than ~18°; the
//! branch ends (label `end` and a reason) below the smallest step, at the range's ends (located
//! exactly on them) or after `max_points`.
//!
//! Step guard: a special point is seen only as a change of sign of its test function between
//! two points, so two zeros inside one step cancel — a complex pair out of the unit circle and
//! back in within one step is no Neimark–Sacker point at all. After each accepted step the next
//! one is therefore capped at [`GUARD`] times the distance at which the complex pair nearest
//! the circle would reach it, by linear extrapolation of `||μ| − 1|` over that step
//! ([`Tests::distance_to_zero`]), but never below the initial `step`: approaching the circle
//! the steps shrink geometrically to `step`, cross it there, and grow again (×1.5) once the pair
//! moves away from it. Two crossings more than `step` apart in arclength thus fall on different
//! steps unless the pair turns back within one step before the first. Deterministic (a function
//! of the points only); it costs 5–6 % more points on the face gear's period-1 family
//! (BENCHMARKS.md "Continuation"). The other test functions are not guarded (their zeros come
//! singly or, at folds, with the corrector's own step reduction).
//!
//! At a period doubling, with switching on, the period-`2n` branch is started from the
//! eigenvector `v` of the multiplier −1: predictor `(x* + h v, p*)`, corrector with the
//! constraint `(v, 0) · (y − y*) = h` on `P²ⁿ` — the period-doubled orbit is a pitchfork of `P²ⁿ`
//! there with tangent `(v, 0)`. Recursively to `switch_depth` levels. A switched branch ends
//! where it crosses a branch of its parent's period again (`Pᵐ(x) − x`, m the parent's period,
//! turns through zero between two points): at another period doubling, or back at its own —
//! a closed loop of period-2n orbits would otherwise be followed round until `max_points`; a
//! period doubling such a crossing ran into starts no second branch (the same one, reversed).

use super::events::{neimark_sacker_pair, Tests};
use super::{Branch, ContinuationError, Family, Label, Point, Shooter};
use crate::analysis::lyapunov::{Tangent, TangentState};
use crate::roots::{illinois_search, Bracket};
use crate::solver::Solver;
use crate::system::{ForcedSystem, Vector};
use nalgebra::{Complex, DMatrix, DVector};

/// The step guard's safety factor: the next step is at most this fraction of the extrapolated
/// distance to the nearest zero of a test function (and at least the initial step).
pub const GUARD: f64 = 0.5;

/// Settings of one continuation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Lower end of the parameter range.
    pub p_min: f64,
    /// Upper end of the parameter range.
    pub p_max: f64,
    /// Initial arclength step.
    pub step: f64,
    /// Smallest step before the branch is given up.
    pub step_min: f64,
    /// Largest step.
    pub step_max: f64,
    /// Points per branch (located special points included).
    pub max_points: usize,
    /// Newton tolerance: `|Pⁿ(x) − x| ≤ tol (1 + |x|)`.
    pub tol: f64,
    /// Width of the final arclength bracket of a located special point.
    pub locate_tol: f64,
    /// Newton iterations per correction.
    pub max_newton: u32,
    /// Levels of period-doubling branch switching (0: none).
    pub switch_depth: u32,
    /// Relative parameter step of the central difference `∂Pⁿ/∂p`.
    pub fd_step: f64,
    /// Largest number of branches in one family (the tree is cut beyond it).
    pub max_branches: usize,
}

impl Settings {
    /// Defaults for the range `[p_min, p_max]` and initial step `step`.
    pub fn new(p_min: f64, p_max: f64, step: f64) -> Self {
        Settings {
            p_min,
            p_max,
            step,
            step_min: step * 1e-4,
            step_max: step * 10.0,
            max_points: 5000,
            tol: 1e-10,
            locate_tol: 1e-8,
            max_newton: 8,
            switch_depth: 3,
            fd_step: 1e-6,
            max_branches: 64,
        }
    }
}

/// A corrected point with everything the stepping needs.
#[derive(Debug, Clone)]
struct Sol<const N: usize> {
    x: Vector<N>,
    p: f64,
    /// Unit tangent `(t_x, t_p)`.
    t: DVector<f64>,
    phi: DMatrix<f64>,
    multipliers: Vec<Complex<f64>>,
    tests: Tests,
    orbit: Option<super::OrbitStats>,
}

impl<const N: usize> Sol<N> {
    fn y(&self) -> DVector<f64> {
        join(&self.x, self.p)
    }

    fn point(&self, label: Option<Label>, message: Option<String>) -> Point<N> {
        Point {
            p: self.p,
            x: self.x,
            multipliers: self.multipliers.clone(),
            stable: self.multipliers.iter().all(|m| m.norm() < 1.0),
            orbit: self.orbit,
            label,
            message,
        }
    }
}

/// A period doubling waiting for its branch.
#[derive(Debug, Clone)]
struct Pending<const N: usize> {
    parent: u32,
    period: u32,
    depth: u32,
    x: Vector<N>,
    p: f64,
    v: DVector<f64>,
}

/// Where a switched branch crossed a branch of its parent's period (`y = (x, p)`, and how far
/// from it a period doubling is the same point).
#[derive(Debug, Clone)]
struct Rejoin {
    y: DVector<f64>,
    radius: f64,
}

/// Where a branch sits in the tree: its id, period and switching depth.
#[derive(Debug, Clone, Copy)]
struct Lineage {
    id: u32,
    period: u32,
    depth: u32,
}

struct Cont<'a, F, P, T, const N: usize, const M: usize> {
    family: &'a F,
    shooter: &'a mut Shooter<P, T>,
    set: Settings,
}

/// The arclength constraint of a correction: `normal · (y − base) = s`.
#[derive(Clone, Copy)]
struct Constraint<'a> {
    normal: &'a DVector<f64>,
    base: &'a DVector<f64>,
    s: f64,
}

/// `y = (x, p)`, the point of the extended space the corrector works in ([`split`] undoes it).
fn join<const N: usize>(x: &Vector<N>, p: f64) -> DVector<f64> {
    let mut y = DVector::zeros(N + 1);
    y.rows_mut(0, N).copy_from(x);
    y[N] = p;
    y
}

fn split<const N: usize>(y: &DVector<f64>) -> (Vector<N>, f64) {
    let mut x = Vector::<N>::zeros();
    x.copy_from(&y.rows(0, N));
    (x, y[N])
}

impl<F, P, T, const N: usize, const M: usize> Cont<'_, F, P, T, N, M>
where
    F: Family<N>,
    P: Solver<N>,
    T: Solver<M>,
    for<'b> Tangent<'b, F::System>: ForcedSystem<M> + TangentState<N, M>,
{
    fn system(&self, p: f64) -> Result<F::System, ContinuationError> {
        self.family.system(p).map_err(|message| ContinuationError::System { p, message })
    }

    /// `Pⁿ(x) − x`, `J = [Φ − I, ∂Pⁿ/∂p]` and the map there.
    fn evaluate(
        &mut self,
        x: &Vector<N>,
        p: f64,
        n: u32,
    ) -> Result<(super::MapEval<N>, DMatrix<f64>), ContinuationError> {
        let sys = self.system(p)?;
        let eval = self.shooter.map_with_monodromy(&sys, x, n, self.family.clearance(p))?;
        let h = self.set.fd_step * p.abs().max(1.0);
        let up = self.shooter.map(&self.system(p + h)?, x, n)?;
        let down = self.shooter.map(&self.system(p - h)?, x, n)?;
        let fp = (up - down) / (2.0 * h);
        let mut j = DMatrix::zeros(N, N + 1);
        for c in 0..N {
            for r in 0..N {
                j[(r, c)] = eval.monodromy[(r, c)] - if r == c { 1.0 } else { 0.0 };
            }
        }
        for r in 0..N {
            j[(r, N)] = fp[r];
        }
        Ok((eval, j))
    }

    /// The point at a converged `(x, p)`: tangent oriented along `t_prev`, multipliers, tests.
    fn finish(
        &self,
        x: Vector<N>,
        p: f64,
        eval: &super::MapEval<N>,
        j: &DMatrix<f64>,
        t_prev: &DVector<f64>,
    ) -> Result<Sol<N>, ContinuationError> {
        let mut a = j.clone().insert_row(N, 0.0);
        a.row_mut(N).copy_from(&t_prev.transpose());
        let mut rhs = DVector::zeros(N + 1);
        rhs[N] = 1.0;
        let t = a
            .clone()
            .lu()
            .solve(&rhs)
            .ok_or_else(|| ContinuationError::Newton("singular tangent system".into()))?;
        let t = t.normalize();
        let mut bordered = j.clone().insert_row(N, 0.0);
        bordered.row_mut(N).copy_from(&t.transpose());
        let phi = DMatrix::from_iterator(N, N, eval.monodromy.iter().copied());
        let mut multipliers: Vec<Complex<f64>> =
            phi.clone().complex_eigenvalues().iter().copied().collect();
        multipliers.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
        let orbit = eval.orbit;
        let b = self.family.clearance(p).map(|c| c.b);
        let tests = Tests::new(t[N], &bordered, &phi, &multipliers, orbit.zip(b));
        Ok(Sol { x, p, t, phi, multipliers, tests, orbit })
    }

    /// Newton's method on `Pⁿ(x) − x = 0`, `normal · (y − base) = s` from `y`.
    fn correct(
        &mut self,
        mut y: DVector<f64>,
        con: Constraint<'_>,
        n: u32,
        t_prev: &DVector<f64>,
    ) -> Result<(Sol<N>, u32), ContinuationError> {
        let Constraint { normal, base, s } = con;
        for it in 0..self.set.max_newton {
            let (x, p) = split::<N>(&y);
            let (eval, j) = self.evaluate(&x, p, n)?;
            let r = eval.image - x;
            let c = normal.dot(&(&y - base)) - s;
            if r.norm() <= self.set.tol * (1.0 + x.norm())
                && c.abs() <= self.set.tol * (1.0 + y.norm())
            {
                return Ok((self.finish(x, p, &eval, &j, t_prev)?, it));
            }
            let mut a = j.insert_row(N, 0.0);
            a.row_mut(N).copy_from(&normal.transpose());
            let mut g = DVector::zeros(N + 1);
            g.rows_mut(0, N).copy_from(&(-r));
            g[N] = -c;
            let dy = a
                .lu()
                .solve(&g)
                .ok_or_else(|| ContinuationError::Newton("singular corrector matrix".into()))?;
            y += dy;
            if !y.iter().all(|v| v.is_finite()) {
                return Err(ContinuationError::Newton("non-finite corrector step".into()));
            }
        }
        Err(ContinuationError::Newton(format!(
            "no convergence in {} iterations",
            self.set.max_newton
        )))
    }

    /// `Pᵐ(x) − x` (`None` when the run fails).
    fn gap(&mut self, x: &Vector<N>, p: f64, m: u32) -> Option<Vector<N>> {
        let sys = self.system(p).ok()?;
        Some(self.shooter.map(&sys, x, m).ok()? - x)
    }

    /// `|Pᵐ(x) − x|` small: the point is an orbit of the shorter period `m`.
    fn is_period(&mut self, x: &Vector<N>, p: f64, m: u32) -> bool {
        self.gap(x, p, m).is_some_and(|d| d.norm() <= 1e-6 * (1.0 + x.norm()))
    }

    /// Follows one branch from `cur` (already in `points`) until it ends; period doublings are
    /// queued in `pending`.
    fn follow(
        &mut self,
        line: Lineage,
        mut cur: Sol<N>,
        points: &mut Vec<Point<N>>,
        pending: &mut Vec<Pending<N>>,
        rejoins: &mut Vec<Rejoin>,
    ) {
        let Lineage { id, period, depth } = line;
        // A branch of even period 2m (a switched one, or one started on a period-2m orbit):
        // `Pᵐ(x) − x` at the current point. It turns through zero where the branch meets a
        // period-m orbit (its period doubling, passed between two points), past which the branch
        // retraces its own orbits shifted by m periods.
        let shorter = (period % 2 == 0).then_some(period / 2);
        let mut gap = shorter.and_then(|m| self.gap(&cur.x, cur.p, m));
        let set = self.set;
        let mut h = set.step;
        let e_p = {
            let mut e = DVector::zeros(N + 1);
            e[N] = 1.0;
            e
        };
        let end = loop {
            if points.len() >= set.max_points {
                break format!("max_points = {} reached", set.max_points);
            }
            let base = cur.y();
            let pred = &base + &cur.t * h;
            let next = match self.correct(
                pred,
                Constraint { normal: &cur.t, base: &base, s: h },
                period,
                &cur.t,
            ) {
                Ok((next, iters)) if next.t.dot(&cur.t) > 0.95 => (next, iters),
                Ok(_) | Err(_) => {
                    h *= 0.5;
                    if h < set.step_min {
                        break format!("corrector failed at the smallest step {:e}", set.step_min);
                    }
                    continue;
                }
            };
            let (mut next, iters) = next;
            let mut s_next = h;
            let mut leaving = None;
            if next.p > set.p_max || next.p < set.p_min {
                let target = if next.p > set.p_max { set.p_max } else { set.p_min };
                let f = (target - cur.p) / (next.p - cur.p);
                let guess = &base + (next.y() - &base) * f;
                match self.correct(
                    guess,
                    Constraint { normal: &e_p, base: &base, s: target - cur.p },
                    period,
                    &cur.t,
                ) {
                    Ok((last, _)) => {
                        s_next = (last.y() - &base).dot(&cur.t);
                        next = last;
                        leaving = Some(format!("reached the end of the range, p = {target}"));
                    }
                    Err(e) => break format!("could not land on the end of the range: {e}"),
                }
            }
            // Special points between cur and next.
            let mut found =
                self.special_points((id, period, depth), &cur, &next, &base, s_next, pending);
            if let Some(m) = shorter {
                if let Some(last) = self.rejoin(m, &cur, &next, &mut gap, &mut found, rejoins) {
                    points.extend(found.into_iter().map(|(_, p)| p));
                    points.push(last);
                    return;
                }
            }
            points.extend(found.into_iter().map(|(_, p)| p));
            if let Some(msg) = leaving {
                points.push(next.point(Some(Label::End), Some(msg)));
                return;
            }
            if let Some(msg) = self.retraced(period, &next, points) {
                points.push(next.point(Some(Label::End), Some(msg)));
                return;
            }
            points.push(next.point(None, None));
            let ahead = next.tests.distance_to_zero(&cur.tests, s_next);
            cur = next;
            if iters <= 2 {
                h = (h * 1.5).min(set.step_max);
            } else if iters >= 5 {
                h = (h * 0.6).max(set.step_min);
            }
            // The step guard (module docs).
            h = h.min((GUARD * ahead).max(set.step));
        };
        match points.last_mut() {
            Some(last) if last.label.is_none() => {
                last.label = Some(Label::End);
                last.message = Some(end);
            }
            _ => {
                if let Some(last) = points.last().cloned() {
                    let mut l = last;
                    l.label = Some(Label::End);
                    l.message = Some(end);
                    points.push(l);
                }
            }
        }
    }

    /// Whether the step from `cur` to `next` of a branch of period `2m` meets a period-`m`
    /// orbit: `Pᵐ(x) − x` (`gap`, updated to `next`'s) turns through zero. Then the branch ends
    /// there, "rejoined", and the place is recorded in `rejoins` (no second branch is switched
    /// onto there). The returned point is its `end`: a fold located in the step at the
    /// period-`m` orbit — the period doubling seen from this branch, where its parameter turns
    /// (a pitchfork of P²ᵐ): it is no fold — with `found` cut after it; else `next`.
    fn rejoin(
        &mut self,
        m: u32,
        cur: &Sol<N>,
        next: &Sol<N>,
        gap: &mut Option<Vector<N>>,
        found: &mut Vec<(f64, Point<N>)>,
        rejoins: &mut Vec<Rejoin>,
    ) -> Option<Point<N>> {
        let (y0, y1) = (cur.y(), next.y());
        let step = (&y1 - &y0).norm();
        let radius = 4.0 * step.max(self.set.step_min);
        let d = self.gap(&next.x, next.p, m);
        let crossed = match (&*gap, &d) {
            (_, Some(dn)) if dn.norm() <= 1e-6 * (1.0 + next.x.norm()) => Some(1.0),
            // Through zero between the points: opposite, and as small as the step (near the
            // crossing |Pᵐ(x) − x| ≈ 2 |x − x*|).
            (Some(dc), Some(dn)) if dc.dot(dn) < 0.0 && dc.norm() + dn.norm() <= 4.0 * step => {
                Some(dc.norm() / (dc.norm() + dn.norm()))
            }
            _ => None,
        };
        *gap = d;
        let f = crossed?;
        // The fold located in this step nearest a period-m orbit, within the crossing's scale:
        // the doubling itself (the corrector's matrix is singular there, two branches of P²ᵐ
        // crossing, so the fold is located only to |Pᵐ(x) − x| ~ 1e-4).
        let doubling = found
            .iter()
            .enumerate()
            .filter(|(_, (_, pt))| pt.label == Some(Label::Fold))
            .filter_map(|(k, (_, pt))| Some((k, self.gap(&pt.x, pt.p, m)?.norm())))
            .filter(|&(_, g)| g <= 4.0 * step)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((k, g)) = doubling {
            found.truncate(k + 1);
            let (_, mut end) = found.pop()?;
            rejoins.push(Rejoin { y: join(&end.x, end.p), radius });
            end.label = Some(Label::End);
            end.message = Some(format!(
                "rejoined a period-{m} branch at its period doubling, p = {:.9} (where this \
                 branch's parameter turns; |P^{m}(x) - x| = {g:.1e})",
                end.p
            ));
            return Some(end);
        }
        let at = &y0 + (&y1 - &y0) * f;
        let msg = format!("rejoined a period-{m} branch near p = {:.6}", at[N]);
        rejoins.push(Rejoin { y: at, radius });
        Some(next.point(Some(Label::End), Some(msg)))
    }

    /// Whether `next` is an orbit this branch (`points`, in order) has already traced: for some
    /// `0 ≤ k < period`, `(Pᵏ(x), p)` lies on the chord between two earlier points, within a
    /// tenth of their distance — the branch closed on itself (`k = 0`; the last three points are
    /// not compared) or arrived at the orbits it traced, shifted by `k` periods (a loop of
    /// period-n orbits through both section points of each). The message of its `end`.
    fn retraced(&mut self, period: u32, next: &Sol<N>, points: &[Point<N>]) -> Option<String> {
        let mut z = next.x;
        for k in 0..period {
            if k > 0 {
                let sys = self.system(next.p).ok()?;
                z = self.shooter.map(&sys, &z, 1).ok()?;
            }
            let upto = if k == 0 { points.len().saturating_sub(3) } else { points.len() };
            if let Some(j) = on_chord(&z, next.p, &points[..upto]) {
                let p = points[j].p;
                return Some(match k {
                    0 => format!("closed: back at point {j} of this branch (p = {p:.6})"),
                    _ => format!(
                        "rejoined its own orbits: the orbit of point {j} (p = {p:.6}) shifted by \
                         {k} period(s)"
                    ),
                });
            }
        }
        None
    }

    /// The special points between `cur` and `next` (`s_next` along `cur`'s unit tangent from
    /// `base`), in arclength order: each sign change of a test function located by
    /// [`Cont::locate`], or, where that fails, an [`Label::Unresolved`] point with the bracket
    /// and the reason. A located period doubling within the switch depth queues its
    /// period-doubled branch in `pending`. `(id, period, depth)`: the branch's lineage.
    fn special_points(
        &mut self,
        (id, period, depth): (u32, u32, u32),
        cur: &Sol<N>,
        next: &Sol<N>,
        base: &DVector<f64>,
        s_next: f64,
        pending: &mut Vec<Pending<N>>,
    ) -> Vec<(f64, Point<N>)> {
        let set = self.set;
        let mut found: Vec<(f64, Point<N>)> = Vec::new();
        for (label, idx) in cur.tests.crossings(&next.tests) {
            let (s, sol, width) = match self.locate(idx, cur, next, base, s_next, period) {
                Ok(at) => at,
                Err(unresolved) => {
                    found.push(unresolved);
                    continue;
                }
            };
            // A zero of the torus test without a complex pair on the circle is a neutral
            // saddle (a real pair with μ_i μ_j = 1), no special point.
            if label == Label::NeimarkSacker && neimark_sacker_pair(&sol.multipliers).is_none() {
                continue;
            }
            if label == Label::PeriodDoubling && depth < set.switch_depth {
                if let Some(v) = null_vector(&(&sol.phi + DMatrix::identity(N, N))) {
                    pending.push(Pending {
                        parent: id,
                        period,
                        depth: depth + 1,
                        x: sol.x,
                        p: sol.p,
                        v,
                    });
                }
            }
            let msg = match label {
                Label::Grazing => {
                    format!("located {}: arclength bracket {width:.1e}", Tests::name(idx))
                }
                _ => format!("located: arclength bracket {width:.1e}"),
            };
            found.push((s, sol.point(Some(label), Some(msg))));
        }
        found.sort_by(|a, b| a.0.total_cmp(&b.0));
        found
    }

    /// The zero of test function `idx` between `cur` (arclength 0 from `base`) and `next`
    /// (`s_next`) by the Illinois search, every trial corrected onto the branch from the chord
    /// between the corrected points nearest it on either side (then, if that fails, from the
    /// tangent line): its arclength, point and final bracket width. `Err`: the
    /// [`Label::Unresolved`] point (the bracket end nearer the zero, with the bracket in ω_h and
    /// why) when a trial could not be corrected.
    fn locate(
        &mut self,
        idx: usize,
        cur: &Sol<N>,
        next: &Sol<N>,
        base: &DVector<f64>,
        s_next: f64,
        period: u32,
    ) -> Result<(f64, Sol<N>, f64), (f64, Point<N>)> {
        let set = self.set;
        let t0 = &cur.t;
        // Corrected points along the step, by arclength: the bracket ends are always two of them.
        let mut known: Vec<(f64, Sol<N>)> = vec![(0.0, cur.clone()), (s_next, next.clone())];
        let mut failure: Option<(f64, String)> = None;
        let (f_lo, f_hi) = (cur.tests.value(idx), next.tests.value(idx));
        let search = match (f_lo, f_hi) {
            (Some(ga), Some(gb)) => {
                // At least one trial, whatever the step: the located point is a trial's.
                let tol = set.locate_tol.min(0.5 * s_next.abs());
                let bracket = Bracket { a: 0.0, ga, b: s_next, gb };
                illinois_search(bracket, tol, 60, |s| {
                    let side = |below: bool| {
                        known
                            .iter()
                            .filter(|k| if below { k.0 < s } else { k.0 > s })
                            .min_by(|a, b| (a.0 - s).abs().total_cmp(&(b.0 - s).abs()))
                    };
                    let (lo, hi) = (side(s_next > 0.0)?, side(s_next < 0.0)?);
                    let chord = lo.1.y() + (hi.1.y() - lo.1.y()) * ((s - lo.0) / (hi.0 - lo.0));
                    let con = Constraint { normal: t0, base, s };
                    let corrected = self
                        .correct(chord.clone(), con, period, t0)
                        .or_else(|_| self.correct(base + t0 * s, con, period, t0))
                        .or_else(|_| {
                            // Near a grazing the discretised map has kinks (contact starting
                            // inside a step) that slow Newton down: more iterations.
                            let newton = self.set.max_newton;
                            self.set.max_newton = 4 * newton;
                            let r = self.correct(chord, con, period, t0);
                            self.set.max_newton = newton;
                            r
                        });
                    match corrected {
                        Ok((sol, _)) => {
                            let v = sol.tests.value(idx)?;
                            known.push((s, sol.clone()));
                            Some((v, sol))
                        }
                        Err(e) => {
                            failure = Some((s, e.to_string()));
                            None
                        }
                    }
                })
            }
            _ => None,
        };
        if let Some(found) = search {
            if let Some((s, sol)) = found.last {
                let width = if found.bracket.gb == 0.0 { 0.0 } else { found.bracket.width() };
                return Ok((s, sol, width));
            }
        }
        let (at, reason) = failure
            .unwrap_or((0.5 * s_next, "the test function could not be evaluated".to_string()));
        // The bracket: the corrected points nearest the failed trial on either side.
        let mut by_s: Vec<&(f64, Sol<N>)> = known.iter().collect();
        by_s.sort_by(|a, b| (a.0 - at).abs().total_cmp(&(b.0 - at).abs()));
        let lo = by_s.iter().find(|k| k.0 <= at).copied().unwrap_or(&known[0]);
        let hi = by_s.iter().find(|k| k.0 >= at).copied().unwrap_or(&known[1]);
        let g = |k: &(f64, Sol<N>)| k.1.tests.value(idx).map_or(f64::INFINITY, f64::abs);
        let nearer = if g(lo) <= g(hi) { lo } else { hi };
        let msg = format!(
            "unresolved {}: the test function changes sign between omega = {:.9} and {:.9} \
             (arclength bracket {:.1e}), not located: {reason}",
            Tests::name(idx),
            lo.1.p.min(hi.1.p),
            lo.1.p.max(hi.1.p),
            (hi.0 - lo.0).abs()
        );
        Err((nearer.0, nearer.1.point(Some(Label::Unresolved), Some(msg))))
    }

    /// The first point of a period-doubled branch: a corrected point off the period-`n` branch.
    fn switch(&mut self, pd: &Pending<N>) -> Option<(Sol<N>, Sol<N>)> {
        let n2 = 2 * pd.period;
        let mut d = DVector::zeros(N + 1);
        d.rows_mut(0, N).copy_from(&pd.v);
        let d = d.normalize();
        let base = join(&pd.x, pd.p);
        let (eval, j) = self.evaluate(&pd.x, pd.p, n2).ok()?;
        let start = self.finish(pd.x, pd.p, &eval, &j, &d).ok()?;
        for h0 in [self.set.step, 2.0 * self.set.step, 4.0 * self.set.step, 0.5 * self.set.step] {
            let y = &base + &d * h0;
            if let Ok((sol, _)) =
                self.correct(y, Constraint { normal: &d, base: &base, s: h0 }, n2, &d)
            {
                if !self.is_period(&sol.x, sol.p, pd.period) {
                    return Some((start, sol));
                }
            }
        }
        None
    }
}

/// The first `j` with `(x, p)` on the chord from `points[j]` to `points[j + 1]`: within a tenth
/// of the chord's length of it (in `(x, p)`, the branch's own coordinates).
pub(crate) fn on_chord<const N: usize>(
    x: &Vector<N>,
    p: f64,
    points: &[Point<N>],
) -> Option<usize> {
    points.windows(2).position(|w| {
        let (a, b) = (&w[0], &w[1]);
        let (dx, dp) = (b.x - a.x, b.p - a.p);
        let len2 = dx.norm_squared() + dp * dp;
        if len2.is_nan() || len2 <= 0.0 || (p - a.p).abs().min((p - b.p).abs()) > len2.sqrt() {
            return false;
        }
        let (rx, rp) = (x - a.x, p - a.p);
        let t = ((rx.dot(&dx) + rp * dp) / len2).clamp(0.0, 1.0);
        let d2 = (rx - dx * t).norm_squared() + (rp - dp * t).powi(2);
        d2 <= 0.01 * len2
    })
}

/// The right singular vector of the smallest singular value of a square matrix.
fn null_vector(a: &DMatrix<f64>) -> Option<DVector<f64>> {
    let svd = a.clone().svd(false, true);
    let v_t = svd.v_t?;
    let (k, _) = svd.singular_values.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1))?;
    Some(v_t.row(k).transpose())
}

/// Follows the period-`period` family from the fixed point `x0` of `P^period` at `p0` (already
/// converged, e.g. by [`Shooter::newton`]) over `[p_min, p_max]`: towards `p_max` and, when
/// `p0 > p_min`, towards `p_min` as a second branch; then the period-doubled branches born on
/// them, breadth first, to `switch_depth` levels. Never fails: a branch whose start cannot be
/// evaluated is a single `end` point, a failing corrector ends its branch with a reason.
pub fn continue_family<const N: usize, const M: usize, F, P, T>(
    family: &F,
    shooter: &mut Shooter<P, T>,
    x0: &Vector<N>,
    p0: f64,
    period: u32,
    set: &Settings,
) -> Result<Vec<Branch<N>>, ContinuationError>
where
    F: Family<N>,
    P: Solver<N>,
    T: Solver<M>,
    for<'b> Tangent<'b, F::System>: ForcedSystem<M> + TangentState<N, M>,
{
    let mut cont = Cont::<F, P, T, N, M> { family, shooter, set: *set };
    let mut branches = Vec::new();
    let mut pending = Vec::new();
    let mut rejoins: Vec<Rejoin> = Vec::new();
    let (eval, j) = cont.evaluate(x0, p0, period)?;
    let mut dirs = vec![1.0];
    if p0 > set.p_min + set.locate_tol {
        dirs.push(-1.0);
    }
    if p0 >= set.p_max - set.locate_tol {
        dirs = vec![-1.0];
    }
    for dir in dirs {
        let mut e = DVector::zeros(N + 1);
        e[N] = dir;
        let start = cont.finish(*x0, p0, &eval, &j, &e)?;
        let id = branches.len() as u32;
        let mut points = vec![start.point(None, None)];
        cont.follow(
            Lineage { id, period, depth: 0 },
            start,
            &mut points,
            &mut pending,
            &mut rejoins,
        );
        branches.push(Branch { id, parent: None, period, points });
    }
    let mut next = 0;
    while next < pending.len() && branches.len() < set.max_branches {
        let pd = pending[next].clone();
        let (parent, period, depth) = (pd.parent, pd.period, pd.depth);
        next += 1;
        // A period doubling that an earlier switched branch ran into is where that branch
        // ends: the branch born here is the same one, followed the other way.
        let y = join(&pd.x, pd.p);
        if rejoins.iter().any(|r| (&y - &r.y).norm() <= r.radius) {
            continue;
        }
        let Some((start, first)) = cont.switch(&pd) else { continue };
        let id = branches.len() as u32;
        let mut points = vec![
            start.point(
                Some(Label::BranchPoint),
                Some(format!("period doubling of branch {parent}")),
            ),
            first.point(None, None),
        ];
        cont.follow(
            Lineage { id, period: 2 * period, depth },
            first,
            &mut points,
            &mut pending,
            &mut rejoins,
        );
        branches.push(Branch { id, parent: Some(parent), period: 2 * period, points });
    }
    Ok(branches)
}
