//! Bifurcations between neighbouring jobs of a sweep: detection, typing and the bracket that
//! locates them on the axis.
//!
//! A sweep gives, at each grid point, what the response does ([`Side`]: class, period, contact
//! class, critical Floquet multiplier). Two neighbours along an axis that differ in any of
//! these, or whose critical multipliers lie on either side of the unit circle, bracket a
//! change ([`change`]). Its type ([`Kind`]) follows from both sides ([`classify`]):
//!
//! | type | from → to |
//! |---|---|
//! | `period-doubling` | period n → 2n (or 2n → n), or a real multiplier through −1 at one period |
//! | `fold` | a real multiplier through +1; a jump between periodic classes approached with a real positive critical multiplier above [`FOLD_APPROACH`]; a jump to another orbit of the same period ([`Side::jumped`]) whose from-side has a real multiplier of at least [`FOLD_NEAR`] ([`Side::fold`]) |
//! | `neimark-sacker` | a complex pair through the circle, or periodic (complex critical pair) ↔ quasi-periodic |
//! | `chaos-onset` / `chaos-end` | into / out of `chaotic` |
//! | `grazing` | the class is the same, the contact class changes |
//! | `jump` | any other class change (a crisis, a jump to a coexisting attractor, divergence), or a jump between orbits of one period with no multiplier near +1 |
//! | `unresolved` | trials ran and did not narrow the bracket to the tolerance (a change no trial was spent on keeps its grid type, bracketed by the grid step) |
//!
//! [`Locator`] narrows the bracket with trial results: on a multiplier test function by the
//! Illinois rule ([`crate::roots::illinois_trial`], the one secant step of the crate, with the
//! retained end's value halved), and where no value exists (a class change with
//! no multiplier, or a trial on the far side without one) by bisection on the class. A trial
//! that is neither the from- nor the to-response narrows from the far side (the from-response
//! ends before it).

use crate::analysis::lyapunov::{Tangent, TangentState};
use crate::continuation::Shooter;
use crate::roots::illinois_trial;
use crate::solver::Solver;
use crate::system::{ForcedSystem, Vector};

/// A located period doubling's flip multiplier is within `FLIP_NEAR` of −1 at the point (else
/// the period n → 2n change is a `jump`).
pub const FLIP_NEAR: f64 = 0.05;

/// A real multiplier: `|Im μ| ≤ REAL_TOL · |μ|`.
pub const REAL_TOL: f64 = 1e-7;

/// The multiplier `re + i im` is real (within [`REAL_TOL`]).
pub fn is_real(re: f64, im: f64) -> bool {
    im.abs() <= REAL_TOL * re.hypot(im).max(f64::MIN_POSITIVE)
}

/// A jump between periodic classes is a `fold` when the from-side's critical multiplier is real,
/// positive and at least this (the orbit was losing stability through +1).
pub const FOLD_APPROACH: f64 = 0.5;

/// Two periodic responses of the same period and contact class are different orbits (an
/// attractor jump, as at the end of a hysteresis loop) when their sizes ([`Side::size`]) differ
/// by more than this fraction of the larger and either their means ([`Side::mean`]) by more
/// than [`JUMP_MEAN`] of the larger or the from-side approached with a real critical
/// multiplier of at least [`FOLD_NEAR`]. Along a branch the size changes continuously: on
/// `sweeps/hysteresis.toml` (step 5e-4) neighbours on one branch differ by at most 3.4 % in
/// size, the two jumps at its folds by 19 % and 27 % (means 23 % and 16 %); on the default
/// sweep (step 5e-3) one branch's neighbours differ by up to 16 % in size near its resonance
/// peaks, but by at most 0.8 % in the mean. A detection that is still a steep stretch of one
/// branch has trials that all land on the from-branch, and the location reports no change
/// ([`Locator::spurious`]).
pub const JUMP_REL: f64 = 0.1;

/// See [`JUMP_REL`]: the relative change of the mean that marks another orbit.
pub const JUMP_MEAN: f64 = 0.02;

/// A jump between orbits of one period is a `fold` when the from-side's real multiplier nearest
/// +1 ([`Side::fold`], else a real critical multiplier) is at least this: the orbit was
/// losing its stability through +1. At a located fold (within `locate_tol` of it) the
/// multiplier is within a few 1e-3 of +1 (it goes as 1 − c√|ω − ω_F|).
pub const FOLD_NEAR: f64 = 0.9;

/// Most trials one location takes before it gives up (`unresolved`).
pub const MAX_TRIALS: u32 = 60;

/// The type of a located change (docs/reference/datasets.md "Bifurcations", column `type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    /// A real multiplier through −1: period n → 2n.
    PeriodDoubling,
    /// A real multiplier through +1 (a saddle-node), usually with a jump.
    Fold,
    /// A complex pair through the unit circle: periodic → quasi-periodic.
    NeimarkSacker,
    /// The contact class changes.
    Grazing,
    /// Into chaos.
    ChaosOnset,
    /// Out of chaos.
    ChaosEnd,
    /// A class change with no multiplier crossing.
    Jump,
    /// Not located.
    Unresolved,
}

impl Kind {
    /// Every type, in the contract's order.
    pub const ALL: [Kind; 8] = [
        Kind::PeriodDoubling,
        Kind::Fold,
        Kind::NeimarkSacker,
        Kind::Grazing,
        Kind::ChaosOnset,
        Kind::ChaosEnd,
        Kind::Jump,
        Kind::Unresolved,
    ];

    /// The contract's name.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::PeriodDoubling => "period-doubling",
            Kind::Fold => "fold",
            Kind::NeimarkSacker => "neimark-sacker",
            Kind::Grazing => "grazing",
            Kind::ChaosOnset => "chaos-onset",
            Kind::ChaosEnd => "chaos-end",
            Kind::Jump => "jump",
            Kind::Unresolved => "unresolved",
        }
    }

    /// `(re, im)` is this type's critical multiplier: real and negative at a period doubling
    /// (≈ −1), real and positive at a fold (≈ +1), a complex pair at a Neimark–Sacker point;
    /// no other type has one.
    pub fn is_critical(self, (re, im): (f64, f64)) -> bool {
        match self {
            Kind::PeriodDoubling => is_real(re, im) && re < 0.0,
            Kind::Fold => is_real(re, im) && re > 0.0,
            Kind::NeimarkSacker => !is_real(re, im),
            _ => false,
        }
    }

    /// A short label for figures: `PD`, `F`, `NS`, `G`, `C+`, `C−`, `J`, `?`.
    pub fn short(self) -> &'static str {
        match self {
            Kind::PeriodDoubling => "PD",
            Kind::Fold => "F",
            Kind::NeimarkSacker => "NS",
            Kind::Grazing => "G",
            Kind::ChaosOnset => "C+",
            Kind::ChaosEnd => "C-",
            Kind::Jump => "J",
            Kind::Unresolved => "?",
        }
    }
}

/// The response class reduced to what typing needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Regime {
    /// `period-n`.
    Periodic(u32),
    /// `quasi-periodic`.
    QuasiPeriodic,
    /// `chaotic`.
    Chaotic,
    /// `diverged`, `unclassified` (a failed job) or anything else.
    Other,
}

impl Regime {
    /// From a class name and period as a summary row has them.
    pub fn of(class: &str, period: u32) -> Regime {
        match class {
            "quasi-periodic" => Regime::QuasiPeriodic,
            "chaotic" => Regime::Chaotic,
            c if c.starts_with("period-") && period > 0 => Regime::Periodic(period),
            _ => Regime::Other,
        }
    }
}

/// What one job or trial gives.
#[derive(Debug, Clone, PartialEq)]
pub struct Side {
    /// The class name as a summary row has it (`period-2`, `chaotic`, `diverged`, …).
    pub class: String,
    /// Class and period.
    pub regime: Regime,
    /// Contact class name (`no-impact`, …; `unclassified` without one).
    pub contact: String,
    /// Critical Floquet multiplier `(re, im)` of a periodic response, if computed.
    pub mu: Option<(f64, f64)>,
    /// At a period doubling between periods n and 2n: the real multiplier nearest −1 of the
    /// period-n orbit nearest this response ([`orbit_multiplier`], [`Crossing::Flip`]), stable
    /// or not.
    pub flip: Option<f64>,
    /// The size of the response (the peak-to-peak of its first output, `lam_pp` of a summary
    /// row), when known: tells two orbits of one period apart ([`Side::jumped`]).
    pub size: Option<f64>,
    /// The mean of the same output (`lam_mean`), when known.
    pub mean: Option<f64>,
    /// At a jump between orbits of one period: the real multiplier nearest +1 of the period-n
    /// orbit nearest this response ([`orbit_multiplier`], [`Crossing::Fold`]), stable or not.
    pub fold: Option<f64>,
    /// At a Neimark–Sacker point: the multiplier `(re, im)` of the complex pair nearest the
    /// unit circle of the period-n orbit nearest this response ([`Crossing::Torus`]), inside
    /// or outside.
    pub torus: Option<(f64, f64)>,
}

impl Side {
    /// From a summary row's class, period, contact class and critical multiplier.
    pub fn new(class: &str, period: u32, contact: &str, mu: Option<(f64, f64)>) -> Side {
        Side {
            class: class.to_string(),
            regime: Regime::of(class, period),
            contact: contact.to_string(),
            mu,
            flip: None,
            size: None,
            mean: None,
            fold: None,
            torus: None,
        }
    }

    /// The same side with the size and mean of its first output ([`Side::size`],
    /// [`Side::mean`]).
    pub fn with_size(mut self, size: Option<f64>, mean: Option<f64>) -> Side {
        self.size = size.filter(|s| s.is_finite());
        self.mean = mean.filter(|s| s.is_finite());
        self
    }

    /// The same response as `other` (class, period, contact class) on another orbit: both
    /// periodic, their sizes apart by more than [`JUMP_REL`] of the larger, and their means by
    /// more than [`JUMP_MEAN`] or this side's real critical multiplier at least [`FOLD_NEAR`].
    pub fn jumped(&self, other: &Side) -> bool {
        if !self.same_response(other) || self.period() == 0 {
            return false;
        }
        let apart = |a: Option<f64>, b: Option<f64>, rel: f64| match (a, b) {
            (Some(a), Some(b)) => (a - b).abs() > rel * a.abs().max(b.abs()),
            _ => false,
        };
        let approach =
            matches!(self.mu, Some((re, _)) if re >= FOLD_NEAR) && self.mu_real() == Some(true);
        apart(self.size, other.size, JUMP_REL)
            && (apart(self.mean, other.mean, JUMP_MEAN) || approach)
    }

    /// The from-branch's evidence of a fold: its real multiplier nearest +1 ([`Side::fold`]),
    /// else its critical multiplier when that is real and positive.
    pub fn fold_evidence(&self) -> Option<f64> {
        self.fold
            .or(self.mu.filter(|&(re, _)| re > 0.0 && self.mu_real() == Some(true)).map(|m| m.0))
    }

    /// Records the Newton-refined orbit's multiplier `m` of kind `which` ([`orbit_multiplier`]):
    /// [`Side::flip`], [`Side::fold`] (their real parts) or [`Side::torus`].
    pub fn refine(&mut self, which: Crossing, m: Option<(f64, f64)>) {
        match which {
            Crossing::Flip => self.flip = m.map(|m| m.0),
            Crossing::Fold => self.fold = m.map(|m| m.0),
            Crossing::Torus => self.torus = m,
        }
    }

    /// The period (0 when not periodic).
    pub fn period(&self) -> u32 {
        match self.regime {
            Regime::Periodic(n) => n,
            _ => 0,
        }
    }

    /// `|μ|` of the critical multiplier.
    pub fn mu_abs(&self) -> Option<f64> {
        self.mu.map(|(re, im)| re.hypot(im))
    }

    /// The critical multiplier is real (within [`REAL_TOL`]).
    pub fn mu_real(&self) -> Option<bool> {
        self.mu.map(|(re, im)| is_real(re, im))
    }

    /// Same class and contact class.
    pub fn same_response(&self, other: &Side) -> bool {
        self.class == other.class && self.regime == other.regime && self.contact == other.contact
    }
}

/// `from` and `to` bracket a change: another class, period or contact class, critical
/// multipliers on either side of the unit circle, or another orbit of the same period
/// ([`Side::jumped`]).
pub fn change(from: &Side, to: &Side) -> bool {
    if !from.same_response(to) || from.jumped(to) {
        return true;
    }
    crossed(from, to)
}

/// The critical multipliers lie on either side of the unit circle.
fn crossed(from: &Side, to: &Side) -> bool {
    matches!((from.mu_abs(), to.mu_abs()), (Some(a), Some(b)) if (a < 1.0) != (b < 1.0))
}

/// The type of the change from `from` to `to` (both sides; see the module table). `None` when
/// they do not bracket a change.
pub fn classify(from: &Side, to: &Side) -> Option<Kind> {
    if !change(from, to) {
        return None;
    }
    use Regime::*;
    let crossing = |s: &Side| -> Option<Kind> {
        let (re, _) = s.mu?;
        Some(if !s.mu_real()? {
            Kind::NeimarkSacker
        } else if re < 0.0 {
            Kind::PeriodDoubling
        } else {
            Kind::Fold
        })
    };
    Some(match (from.regime, to.regime) {
        (Periodic(n), Periodic(m)) if m == 2 * n || n == 2 * m => Kind::PeriodDoubling,
        (Periodic(n), Periodic(m)) if n == m => {
            if from.contact == to.contact && !crossed(from, to) {
                // Another orbit of the same period (`jumped`): a fold when the from-orbit's
                // real multiplier was near +1, else a jump to a coexisting orbit.
                match from.fold_evidence() {
                    Some(m) if m >= FOLD_NEAR => Kind::Fold,
                    _ => Kind::Jump,
                }
            } else if from.contact == to.contact {
                // Same class: the multipliers cross the circle. Type from the side outside.
                let outside = if from.mu_abs() >= to.mu_abs() { from } else { to };
                crossing(outside).unwrap_or(Kind::Jump)
            } else {
                Kind::Grazing
            }
        }
        (Periodic(_), Periodic(_)) => {
            let approach = from.mu.filter(|_| from.mu_real() == Some(true));
            match approach {
                Some((re, _)) if re >= FOLD_APPROACH => Kind::Fold,
                _ => Kind::Jump,
            }
        }
        (Periodic(_), QuasiPeriodic) if from.mu_real() == Some(false) => Kind::NeimarkSacker,
        (QuasiPeriodic, Periodic(_)) if to.mu_real() == Some(false) => Kind::NeimarkSacker,
        (a, Chaotic) if a != Chaotic => Kind::ChaosOnset,
        (Chaotic, b) if b != Chaotic => Kind::ChaosEnd,
        (a, b) if a == b && from.class == to.class => Kind::Grazing,
        _ => Kind::Jump,
    })
}

/// The from-orbit ends between `from` and `to` at a fold or a jump rather than at a period
/// doubling: two orbits of one period ([`Side::jumped`]), or a period-2n from-orbit and a
/// period-n to-orbit whose period-n flip multipliers ([`Side::flip`], Newton-refined at both
/// ends) lie on one side of −1 — the period-n orbit does not double between them, so the
/// period-2n orbit ends by itself (`hysteresis.toml`'s down chain at 1.1573: the period-2
/// branch's fold beside a stable period-1 orbit with μ ≈ −0.97).
pub fn fold_jump(from: &Side, to: &Side) -> bool {
    let no_flip = matches!((from.flip, to.flip), (Some(a), Some(b)) if (a + 1.0) * (b + 1.0) > 0.0);
    from.jumped(to) || (to.period() > 0 && from.period() == 2 * to.period() && no_flip)
}

/// The period-n orbit doubled before the pair: the from-side is on period n, the to-side on
/// n or 2n, and the period-n flip multipliers ([`Side::flip`], Newton-refined at both ends) are
/// both below −1. The chain is only leaving that orbit slowly, and no doubling lies between
/// them (`hysteresis.toml`'s up chain had a second "doubling" at 2.0200, one grid step after
/// 2.019494).
pub fn doubled_before(from: &Side, to: &Side) -> bool {
    let n = from.period();
    n > 0
        && (to.period() == n || to.period() == 2 * n)
        && matches!((from.flip, to.flip), (Some(a), Some(b)) if a < -1.0 && b < -1.0)
}

/// How a location's test function is read off a trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TestFunction {
    /// Period doubling between periods `n` and `2n`: `μ_re + 1` on a period-`n` response with
    /// a real critical multiplier, `(μ_re − 1) / 4` on a period-`2n` one (the bifurcated
    /// orbit's multiplier leaves +1 four times as fast as the period-n one leaves −1, so the
    /// two continue each other through the root).
    /// When the responses carry [`Side::flip`] (the period-n orbit refined by Newton, so one
    /// smooth function through the root, unaffected by the slow transients near it), `μ + 1`
    /// of that multiplier instead.
    Flip {
        /// The shorter period.
        n: u32,
    },
    /// Neimark–Sacker point of a period-`n` orbit: `|μ| − 1` of the complex pair nearest the
    /// circle of the period-n orbit refined by Newton ([`Side::torus`]); without it, of a
    /// period-n response's critical pair.
    Torus {
        /// The orbit's period.
        n: u32,
    },
    /// `|μ| − 1` on a response of the from-class (a fold).
    Modulus,
    /// No test function: bisection on the class.
    Class,
}

impl TestFunction {
    /// The multiplier of the Newton-refined orbit this test function reads, and the orbit's
    /// period (`None`: it reads the responses' own multipliers or classes).
    pub fn crossing(self) -> Option<(Crossing, u32)> {
        match self {
            TestFunction::Flip { n } => Some((Crossing::Flip, n)),
            TestFunction::Torus { n } => Some((Crossing::Torus, n)),
            TestFunction::Modulus | TestFunction::Class => None,
        }
    }

    /// The test function for a change of type `kind` from `from` to `to`.
    pub fn for_change(kind: Kind, from: &Side, to: &Side) -> TestFunction {
        match (kind, from.regime, to.regime) {
            (Kind::PeriodDoubling, Regime::Periodic(a), Regime::Periodic(b)) => {
                TestFunction::Flip { n: a.min(b) }
            }
            (Kind::NeimarkSacker, Regime::Periodic(n), _)
            | (Kind::NeimarkSacker, _, Regime::Periodic(n)) => TestFunction::Torus { n },
            (Kind::Fold | Kind::NeimarkSacker, _, _) if from.mu.is_some() => TestFunction::Modulus,
            _ => TestFunction::Class,
        }
    }

    /// The value at a trial whose response is `s` on the from-branch side `from`, if any.
    pub fn value(self, from: &Side, s: &Side) -> Option<f64> {
        match (self, s.flip, s.torus) {
            (TestFunction::Flip { .. }, Some(m), _) => return Some(m + 1.0),
            (TestFunction::Torus { .. }, _, Some((re, im))) => return Some(re.hypot(im) - 1.0),
            _ => {}
        }
        let (re, _) = s.mu?;
        match (self, s.regime) {
            (TestFunction::Flip { n }, Regime::Periodic(p)) if s.mu_real() == Some(true) => {
                if p == n {
                    Some(re + 1.0)
                } else if p == 2 * n {
                    Some(0.25 * (re - 1.0))
                } else {
                    None
                }
            }
            (TestFunction::Torus { n }, Regime::Periodic(p))
                if p == n && s.mu_real() == Some(false) =>
            {
                s.mu_abs().map(|a| a - 1.0)
            }
            (TestFunction::Modulus, r) if r == from.regime => s.mu_abs().map(|a| a - 1.0),
            _ => None,
        }
    }
}

/// One end of the bracket: axis value, the response there, the test value.
#[derive(Debug, Clone, PartialEq)]
pub struct End {
    /// Axis value.
    pub x: f64,
    /// Response.
    pub side: Side,
    /// Test function value (when the test function has one there).
    pub value: Option<f64>,
}

/// The bracket of one change and the rule that narrows it.
#[derive(Debug, Clone, PartialEq)]
pub struct Locator {
    /// The grid type of the change (from the two grid neighbours).
    pub kind: Kind,
    /// The from-job's response (the grid neighbour the chain comes from).
    pub from: Side,
    /// The to-job's response.
    pub to: Side,
    /// The test function.
    pub test: TestFunction,
    /// The from-end (the chain predecessor's side).
    pub lo: End,
    /// The to-end.
    pub hi: End,
    /// Trials fed so far.
    pub trials: u32,
    /// Final bracket width asked for.
    pub tol: f64,
    /// Most trials this location may take (default [`MAX_TRIALS`]).
    pub max_trials: u32,
    /// Which end moved last (for the Illinois halving: an end retained twice in a row has its
    /// value halved): -1 the from-end, +1 the to-end.
    side: i8,
    /// The value used for the Illinois secant (halved on repeated retention).
    f_lo: Option<f64>,
    f_hi: Option<f64>,
}

/// Which side of the change a trial landed on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The from-side: the from-end moves to the trial.
    From,
    /// The to-side (or elsewhere): the to-end moves to the trial.
    To,
}

impl Locator {
    /// The bracket between grid neighbours `from` at `x_from` and `to` at `x_to`; `None` when
    /// they do not bracket a change.
    pub fn new(x_from: f64, from: Side, x_to: f64, to: Side, tol: f64) -> Option<Locator> {
        let kind = classify(&from, &to)?;
        let test = TestFunction::for_change(kind, &from, &to);
        let v_lo = test.value(&from, &from);
        let v_hi = test.value(&from, &to);
        // The secant needs a sign change between the ends; without one, bisect.
        let secant = matches!((v_lo, v_hi), (Some(a), Some(b)) if a * b < 0.0);
        let (f_lo, f_hi) = if secant { (v_lo, v_hi) } else { (None, None) };
        Some(Locator {
            kind,
            test,
            from: from.clone(),
            to: to.clone(),
            lo: End { x: x_from, side: from, value: v_lo },
            hi: End { x: x_to, side: to, value: v_hi },
            trials: 0,
            tol,
            max_trials: MAX_TRIALS,
            side: 0,
            f_lo,
            f_hi,
        })
    }

    /// Trials bisection needs to narrow the bracket to the tolerance.
    pub fn bisection_trials(&self) -> u32 {
        let halvings = (self.width() / self.tol).log2().ceil();
        if halvings.is_finite() && halvings > 0.0 {
            (halvings as u32).min(MAX_TRIALS)
        } else {
            0
        }
    }

    /// The bracket width on the axis.
    pub fn width(&self) -> f64 {
        (self.hi.x - self.lo.x).abs()
    }

    /// Done: the bracket is within the tolerance, or the trials are spent.
    pub fn done(&self) -> bool {
        self.width() <= self.tol || self.trials >= self.max_trials
    }

    /// The next trial's axis value (`None` when done): the Illinois point when both ends have a
    /// test value, else the midpoint.
    pub fn next(&self) -> Option<f64> {
        if self.done() {
            return None;
        }
        let mid = 0.5 * (self.lo.x + self.hi.x);
        let x = match (self.f_lo, self.f_hi) {
            (Some(a), Some(b)) => illinois_trial(self.lo.x, a, self.hi.x, b).unwrap_or(mid),
            _ => mid,
        };
        // A trial that would not narrow (rounding at the end of the bracket) is the midpoint.
        let (a, b) = (self.lo.x.min(self.hi.x), self.lo.x.max(self.hi.x));
        Some(if x > a && x < b { x } else { 0.5 * (a + b) })
    }

    /// Which side a trial with response `s` is on: by the sign of the test value when both it
    /// and the from-end's exist, else by the class (the from-response is the from-side, anything
    /// else the to-side).
    pub fn verdict(&self, s: &Side, value: Option<f64>) -> Verdict {
        if self.is_fold_jump() {
            // Between two orbits of one period: the from-orbit still exists at the trial
            // (Newton found a period-n orbit next to its final state, [`Side::fold`]) and the
            // trial is on it (its size is the from-end's). Near a fold the trajectory lingers
            // where the orbit was (the ghost of the saddle-node) for ~1/√|ω − ω_F| periods,
            // so its class alone would put the point beyond the fold.
            let near = match (s.size, self.lo.side.size) {
                (Some(a), Some(b)) => (a - b).abs() <= JUMP_REL * a.abs().max(b.abs()),
                _ => false,
            };
            return if s.fold.is_some() && near { Verdict::From } else { Verdict::To };
        }
        if let (Some(v), Some(f)) = (value, self.lo.value) {
            return if v * f > 0.0 { Verdict::From } else { Verdict::To };
        }
        if s.same_response(&self.lo.side) && !change(&self.lo.side, s) {
            Verdict::From
        } else {
            Verdict::To
        }
    }

    /// Narrows the bracket with the trial at `x` whose response is `s`.
    pub fn feed(&mut self, x: f64, s: Side) {
        self.trials += 1;
        let value = self.test.value(&self.lo.side, &s);
        let end = End { x, side: s, value };
        match self.verdict(&end.side, value) {
            Verdict::From => {
                self.lo = end;
                self.f_lo = value.filter(|_| self.hi.value.is_some());
                if self.side == -1 {
                    self.f_hi = self.f_hi.map(|f| 0.5 * f);
                }
                self.side = -1;
            }
            Verdict::To => {
                self.hi = end;
                self.f_hi = value.filter(|_| self.lo.value.is_some());
                if self.side == 1 {
                    self.f_lo = self.f_lo.map(|f| 0.5 * f);
                }
                self.side = 1;
            }
        }
        // Illinois needs a sign change between the ends' values; without one, bisect.
        if !matches!((self.f_lo, self.f_hi), (Some(a), Some(b)) if a * b < 0.0) {
            self.f_lo = None;
            self.f_hi = None;
        }
    }

    /// The located point: the secant root of the ends' test values when both exist, else the
    /// bracket's midpoint.
    pub fn point(&self) -> f64 {
        match (self.lo.value, self.hi.value) {
            (Some(a), Some(b)) if a * b < 0.0 => {
                let x = self.hi.x - b * (self.hi.x - self.lo.x) / (b - a);
                if x.is_finite() {
                    x
                } else {
                    0.5 * (self.lo.x + self.hi.x)
                }
            }
            _ => 0.5 * (self.lo.x + self.hi.x),
        }
    }

    /// The final type: from the bracket's ends (a trial may have found the change to be another
    /// than the grid neighbours suggest); `unresolved` when trials ran and the bracket is still
    /// wider than the tolerance. A change no trial was spent on (over the cost budget) keeps
    /// the grid neighbours' type: a candidate whose bracket is the grid step.
    pub fn final_kind(&self) -> Kind {
        let kind = self.kind_at_bracket();
        // A located period doubling has its flip multiplier at −1: without one there (Newton
        // found no period-n orbit from the trials' states, or its real multiplier nearest −1 is
        // far from it) the period n → 2n change is a jump to a coexisting orbit (the pass along
        // b at ω_h 1.18–1.24 of `bifurcation-map.toml`, located exactly at trial points).
        let flip_at_point = self.mu().is_some_and(|(re, _)| (re + 1.0).abs() <= FLIP_NEAR);
        let located = self.trials > 0 && self.located();
        if kind == Kind::PeriodDoubling
            && located
            && matches!(self.test, TestFunction::Flip { .. })
            && !flip_at_point
        {
            return Kind::Jump;
        }
        kind
    }

    /// The type from the final bracket's ends (see [`Locator::final_kind`]).
    fn kind_at_bracket(&self) -> Kind {
        if !self.located() {
            return if self.trials == 0 { self.kind } else { Kind::Unresolved };
        }
        if self.is_fold_jump() {
            // The from-orbit ends at the point: a fold when its real multiplier is near +1
            // there (the evidence of the from-end, the last trial on it), else a jump.
            return match self.lo.side.fold_evidence() {
                Some(m) if m >= FOLD_NEAR => Kind::Fold,
                _ => Kind::Jump,
            };
        }
        // (A value of exactly zero at an end is a root there.)
        let bracketed = matches!((self.lo.value, self.hi.value),
            (Some(a), Some(b)) if a * b <= 0.0 && (a != 0.0 || b != 0.0));
        if bracketed && self.test != TestFunction::Class {
            // The test function changes sign across the final bracket: the grid type stands
            // (the ends' classes may be those of slow transients near the point).
            return self.kind;
        }
        match classify(&self.lo.side, &self.hi.side).unwrap_or(self.kind) {
            // Bisected on the class: a periodic end whose complex pair is well inside the
            // circle at the point is no Neimark–Sacker point but a jump into (or out of) a
            // periodic window (hysteresis.toml's down chain entering period-22 at 2.0142,
            // |μ| = 0.71).
            Kind::NeimarkSacker
                if [&self.lo.side, &self.hi.side]
                    .iter()
                    .filter_map(|s| s.mu_abs())
                    .all(|a| a < FOLD_NEAR) =>
            {
                Kind::Jump
            }
            k => k,
        }
    }

    /// The point is known to the tolerance: the bracket is within it, or the test function
    /// changes sign across the bracket and its secant root is within the tolerance of a trial
    /// end (the Illinois rule often converges from one side: one end at the root to 1e-10, the
    /// other a few tolerances away; the linear extrapolation over less than the tolerance is
    /// then exact to its square).
    pub fn located(&self) -> bool {
        if self.width() <= self.tol {
            return true;
        }
        let bracketed = matches!((self.lo.value, self.hi.value), (Some(a), Some(b)) if a * b < 0.0);
        let p = self.point();
        self.test != TestFunction::Class
            && self.trials > 0
            && bracketed
            && (p - self.lo.x).abs().min((p - self.hi.x).abs()) <= self.tol
    }

    /// The grid neighbours were two orbits of one period ([`Side::jumped`]) but the trials
    /// narrowed the bracket onto a stretch of one orbit: the ends at the tolerance are the same
    /// response. A steep stretch of one branch, no change: the location is dropped.
    pub fn spurious(&self) -> bool {
        self.is_fold_jump()
            && self.trials > 0
            && self.width() <= self.tol
            && self.hi.side == self.to
            && !self.lo.side.jumped(&self.hi.side)
    }

    /// The grid neighbours are two orbits of one period ([`Side::jumped`]), or a period-2n
    /// orbit and a period-n one with no flip between them ([`fold_jump`]): located by the
    /// existence of the from-orbit, typed by its multiplier nearest +1.
    pub fn is_fold_jump(&self) -> bool {
        fold_jump(&self.from, &self.to)
    }

    /// The bracket's ends, the one nearer the located point first.
    fn ends_nearest_point(&self) -> [&End; 2] {
        let p = self.point();
        let mut ends = [&self.lo, &self.hi];
        ends.sort_by(|a, b| (a.x - p).abs().total_cmp(&(b.x - p).abs()));
        ends
    }

    /// The critical multiplier at the located point: at a fold between orbits of one period
    /// the from-end's real multiplier nearest +1 ([`Side::fold`]); at a period doubling the
    /// flip multiplier of the end nearest the point, else the real multiplier of the end on the
    /// period-n orbit (≈ −1 there), else none; at a Neimark–Sacker point the complex pair of the
    /// end nearest it; else the from-end's, else the to-end's.
    pub fn mu(&self) -> Option<(f64, f64)> {
        if self.is_fold_jump() {
            if let Some(m) = self.lo.side.fold {
                return Some((m, 0.0));
            }
        }
        if let TestFunction::Torus { .. } = self.test {
            if let Some(m) = self.ends_nearest_point().iter().find_map(|e| e.side.torus) {
                return Some(m);
            }
        }
        if let TestFunction::Flip { n } = self.test {
            if let Some(m) = self.ends_nearest_point().iter().find_map(|e| e.side.flip) {
                return Some((m, 0.0));
            }
            // Else the period-n end's own multiplier, if real; the period-2n orbit's critical
            // multiplier says nothing about the flip (the pass along b at ω_h 1.18–1.24, where
            // Newton found no period-1 orbit from the trials' states, reported 0.13–0.19).
            return [&self.lo, &self.hi]
                .into_iter()
                .find(|e| e.side.period() == n && e.side.mu_real() == Some(true))
                .and_then(|e| e.side.mu);
        }
        self.lo.side.mu.or(self.hi.side.mu)
    }
}

/// Which multiplier of a Newton-refined orbit a location reads ([`orbit_multiplier`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Crossing {
    /// The real multiplier nearest −1 (a period doubling). `Φ − I` is regular there, so Newton
    /// converges on either side, to the stable or the unstable orbit.
    Flip,
    /// The real multiplier nearest +1 (a fold). `Φ − I` is singular at the fold itself, so
    /// Newton converges only where the orbit exists (ill-conditioned within the tolerance of
    /// the point): beyond it, `None`.
    Fold,
    /// The complex pair nearest the unit circle (a Neimark–Sacker point).
    /// `Φ − I` is regular there too: past the point Newton finds the orbit inside the torus.
    Torus,
}

/// The multiplier `which`, `(re, im)`, of the period-`n` orbit nearest `x` (at `t = 0` of the forcing):
/// Newton on `Pⁿ(x) − x` (to 1e-10), then the eigenvalues of its monodromy — a test function
/// that is smooth through the point, unaffected by the slow transients near it. `None` when
/// Newton fails or the orbit has no such multiplier.
pub fn orbit_multiplier<const N: usize, const M: usize, S, P, T>(
    sys: &S,
    shooter: &mut Shooter<P, T>,
    x: &Vector<N>,
    n: u32,
    which: Crossing,
) -> Option<(f64, f64)>
where
    S: ForcedSystem<N>,
    P: Solver<N>,
    T: Solver<M>,
    for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
{
    let (_, m) = shooter.newton(sys, x, n, 1e-10, 8).ok()?;
    let phi = nalgebra::DMatrix::from_iterator(N, N, m.monodromy.iter().copied());
    let eig = phi.complex_eigenvalues();
    let real = |c: &&nalgebra::Complex<f64>| is_real(c.re, c.im);
    let nearest = |target: f64| {
        eig.iter()
            .filter(real)
            .filter(|c| c.re * target > 0.0)
            .map(|c| (c.re, 0.0))
            .min_by(|a, b| (a.0 - target).abs().total_cmp(&(b.0 - target).abs()))
    };
    match which {
        Crossing::Flip => nearest(-1.0),
        Crossing::Fold => nearest(1.0),
        Crossing::Torus => eig
            .iter()
            .filter(|c| !real(c))
            .min_by(|a, b| (a.norm() - 1.0).abs().total_cmp(&(b.norm() - 1.0).abs()))
            .map(|c| (c.re, c.im)),
    }
}

/// A period-2n orbit found by Newton is a period-n orbit (the period-n orbit is a fixed point
/// of the 2n-period map too) when its points n periods apart differ by at most this, relative to
/// `1 + |x|`.
pub const DISTINCT_TOL: f64 = 1e-6;

/// The period-`n` orbit the chain is on persists at `sys`: Newton on `Pⁿ(x) − x` from `x` (the
/// state a chain's job or trial ends in) converges to an orbit of least period `n` (for even
/// `n`, its points `n/2` periods apart differ by more than [`DISTINCT_TOL`]) whose multipliers
/// all lie inside the unit circle. A period-2n orbit that ends by merging with the period-n
/// orbit at its doubling does not persist past the doubling (Newton finds the period-n orbit,
/// or nothing); one that continues past it to its own fold does.
pub fn orbit_persists<const N: usize, const M: usize, S, P, T>(
    sys: &S,
    shooter: &mut Shooter<P, T>,
    x: &Vector<N>,
    n: u32,
) -> bool
where
    S: ForcedSystem<N>,
    P: Solver<N>,
    T: Solver<M>,
    for<'a> Tangent<'a, S>: ForcedSystem<M> + TangentState<N, M>,
{
    let Ok((orbit, m)) = shooter.newton(sys, x, n, 1e-10, 8) else {
        return false;
    };
    let phi = nalgebra::DMatrix::from_iterator(N, N, m.monodromy.iter().copied());
    if phi.complex_eigenvalues().iter().any(|c| c.norm() >= 1.0) {
        return false;
    }
    if n % 2 == 1 {
        return true;
    }
    match shooter.map(sys, &orbit, n / 2) {
        Ok(half) => (half - orbit).amax() > DISTINCT_TOL * (1.0 + orbit.amax()),
        Err(_) => false,
    }
}

#[cfg(test)]
mod duffing;

#[cfg(test)]
mod tests {
    use super::*;

    fn side(class: &str, period: u32, contact: &str, mu: Option<(f64, f64)>) -> Side {
        Side::new(class, period, contact, mu)
    }

    #[test]
    fn types_from_both_sides() {
        let p1 = side("period-1", 1, "single-sided", Some((-0.9, 0.0)));
        let p2 = side("period-2", 2, "single-sided", Some((0.8, 0.0)));
        assert_eq!(classify(&p1, &p2), Some(Kind::PeriodDoubling));
        assert_eq!(classify(&p2, &p1), Some(Kind::PeriodDoubling), "period halving seen downwards");
        let out = side("period-1", 1, "single-sided", Some((-1.05, 0.0)));
        assert_eq!(classify(&p1, &out), Some(Kind::PeriodDoubling), "a multiplier through -1");
        let plus = side("period-1", 1, "single-sided", Some((0.97, 0.0)));
        let p3 = side("period-3", 3, "double-sided", None);
        assert_eq!(classify(&plus, &p3), Some(Kind::Fold), "a jump approached through +1");
        assert_eq!(classify(&p1, &p3), Some(Kind::Jump), "approached through -1: no fold");
        let torus = side("period-1", 1, "single-sided", Some((0.3, 0.9)));
        let qp = side("quasi-periodic", 0, "single-sided", None);
        assert_eq!(classify(&torus, &qp), Some(Kind::NeimarkSacker));
        assert_eq!(classify(&qp, &torus), Some(Kind::NeimarkSacker));
        let ch = side("chaotic", 0, "single-sided", None);
        assert_eq!(classify(&qp, &ch), Some(Kind::ChaosOnset));
        assert_eq!(classify(&ch, &p3), Some(Kind::ChaosEnd));
        let graze = side("period-1", 1, "no-impact", Some((-0.9, 0.0)));
        assert_eq!(classify(&graze, &p1), Some(Kind::Grazing));
        assert_eq!(classify(&p1, &p1), None);
        let div = side("diverged", 0, "unclassified", None);
        assert_eq!(classify(&p1, &div), Some(Kind::Jump));
        assert_eq!(
            classify(&qp, &side("quasi-periodic", 0, "double-sided", None)),
            Some(Kind::Grazing)
        );
    }

    /// A model period doubling at x* = 0.3: μ_n = -1 - (x - x*) on the period-1 side, the
    /// period-2 orbit's μ = 1 - 4 (x - x*) beyond. The secant converges in few trials.
    #[test]
    fn flip_test_function_locates_fast_and_to_the_tolerance() {
        let at = |x: f64| {
            let s = x - 0.3;
            if s < 0.0 {
                side("period-1", 1, "no-impact", Some((-1.0 - s, 0.0)))
            } else {
                side("period-2", 2, "no-impact", Some((1.0 - 4.0 * s - 3.0 * s * s, 0.0)))
            }
        };
        let mut loc = Locator::new(0.2, at(0.2), 0.4, at(0.4), 1e-9).expect("a change");
        assert_eq!(loc.test, TestFunction::Flip { n: 1 });
        while let Some(x) = loc.next() {
            loc.feed(x, at(x));
        }
        assert_eq!(loc.final_kind(), Kind::PeriodDoubling);
        assert!((loc.point() - 0.3).abs() < 1e-9, "{} {loc:?}", loc.point());
        assert!(loc.trials <= 12, "{} trials", loc.trials);
        let (re, _) = loc.mu().expect("mu");
        assert!((re + 1.0).abs() < 1e-8, "{re}");
    }

    /// After its doubling the period-1 orbit's flip multiplier is below −1 at both ends of a
    /// period-1 → period-2 pair: no doubling between them. One end above −1 (or no flip) is a
    /// doubling to locate; a 2 → 1 pair is not this case.
    #[test]
    fn a_pair_past_the_doubling_has_none_between() {
        let with_flip = |class: &str, n: u32, flip: Option<f64>| {
            let mut s = side(class, n, "no-impact", None);
            s.flip = flip;
            s
        };
        let p1 = |f| with_flip("period-1", 1, f);
        let p2 = |f| with_flip("period-2", 2, f);
        assert!(doubled_before(&p1(Some(-1.00003)), &p2(Some(-1.0008))));
        assert!(!doubled_before(&p1(Some(-0.9992)), &p2(Some(-1.0008))));
        assert!(!doubled_before(&p1(None), &p2(Some(-1.0008))));
        assert!(!doubled_before(&p2(Some(-1.1)), &p1(Some(-1.1))));
    }

    /// A period-1 → period-2 change whose trials never give a flip multiplier near −1 (the
    /// period-1 orbit's is −0.9, the period-2 side a coexisting orbit, the trials switch where
    /// their start leaves one basin): located on the class, typed `jump`, with no multiplier.
    #[test]
    fn a_doubling_without_a_flip_at_the_point_is_a_jump() {
        let at = |x: f64| {
            if x < 0.3 {
                let mut s = side("period-1", 1, "no-impact", Some((-0.9, 0.0)));
                s.flip = Some(-0.9);
                s
            } else {
                side("period-2", 2, "no-impact", Some((0.13, 0.0)))
            }
        };
        let mut loc = Locator::new(0.2, at(0.2), 0.4, at(0.4), 1e-6).expect("a change");
        assert_eq!(loc.kind, Kind::PeriodDoubling, "the grid type");
        while let Some(x) = loc.next() {
            loc.feed(x, at(x));
        }
        assert!(loc.width() <= 1e-6 && (loc.point() - 0.3).abs() < 1e-6, "{loc:?}");
        assert_eq!(loc.final_kind(), Kind::Jump);
        assert_eq!(loc.mu().map(|m| m.0), Some(-0.9), "the flip of the end nearest the point");
    }

    /// A period-2 orbit whose complex pair crosses the circle at x* = 0.3 (|μ| = 1 + s + 2s²,
    /// s = x − x*)
    /// and a torus beyond: the secant on the pair of the Newton orbit ([`Side::torus`], known on
    /// both sides, the torus's inner orbit included) whatever the trial's class, and the point
    /// keeps that pair. Bisected on the class with the pair well inside the circle, the same
    /// change is a jump into a periodic window.
    #[test]
    fn a_torus_birth_is_located_on_the_newton_orbits_complex_pair() {
        let pair = |x: f64| {
            let (r, c) = (1.0 + (x - 0.3) + 2.0 * (x - 0.3).powi(2), 0.78f64.hypot(0.62));
            (0.78 * r / c, 0.62 * r / c)
        };
        let at = |x: f64| {
            let mut s = if x < 0.3 {
                side("period-2", 2, "no-impact", Some(pair(x)))
            } else {
                side("quasi-periodic", 0, "no-impact", None)
            };
            // Trials by the point land on slow transients: read by their Newton orbit.
            s.torus = Some(pair(x));
            s
        };
        let mut loc = Locator::new(0.2, at(0.2), 0.4, at(0.4), 1e-9).expect("a change");
        assert_eq!(loc.kind, Kind::NeimarkSacker);
        assert_eq!(loc.test, TestFunction::Torus { n: 2 });
        while let Some(x) = loc.next() {
            loc.feed(x, at(x));
        }
        assert_eq!(loc.final_kind(), Kind::NeimarkSacker, "{loc:?}");
        assert!((loc.point() - 0.3).abs() < 1e-9, "{} {loc:?}", loc.point());
        assert!(loc.trials <= 12, "{} trials", loc.trials);
        let (re, im) = loc.mu().expect("mu");
        assert!((re.hypot(im) - 1.0).abs() < 1e-8 && im > 0.6, "{re} {im}");
        // Without Newton's pair (no orbit found) and with the periodic end's pair at |μ| 0.7,
        // bisection on the class locates a jump.
        let window = |x: f64| {
            if x < 0.3 {
                side("quasi-periodic", 0, "no-impact", None)
            } else {
                side("period-22", 22, "no-impact", Some((0.4, 0.58)))
            }
        };
        let mut loc = Locator::new(0.2, window(0.2), 0.4, window(0.4), 1e-6).expect("a change");
        assert_eq!(loc.kind, Kind::NeimarkSacker, "the grid type");
        while let Some(x) = loc.next() {
            loc.feed(x, window(x));
        }
        assert!(loc.width() <= 1e-6);
        assert_eq!(loc.final_kind(), Kind::Jump);
    }

    /// A class change with no multiplier at x* = 0.123: bisection, one bit a trial; a trial
    /// that fails (another class) narrows from the far side.
    #[test]
    fn class_changes_bisect_and_failed_trials_narrow_from_the_far_side() {
        let at = |x: f64| {
            if x < 0.123 {
                side("quasi-periodic", 0, "single-sided", None)
            } else if x < 0.124 {
                side("unclassified", 0, "unclassified", None)
            } else {
                side("chaotic", 0, "single-sided", None)
            }
        };
        let mut loc = Locator::new(0.1, at(0.1), 0.2, at(0.2), 1e-6).expect("a change");
        assert_eq!(loc.kind, Kind::ChaosOnset);
        while let Some(x) = loc.next() {
            loc.feed(x, at(x));
        }
        assert!(loc.width() <= 1e-6 && (loc.point() - 0.123).abs() <= 1e-6);
        assert_eq!(loc.trials, 17, "log2(0.1 / 1e-6) = 16.6");
        assert_eq!(loc.final_kind(), Kind::Jump, "the end beyond is the failed class");
    }

    /// issue 28: the Illinois rule converged from one side (one end at the flip to 1e-12, the
    /// other 4.9e-6 away, wider than the 1e-6 tolerance): the secant root is within the
    /// tolerance of a trial end, so the doubling is located, not `unresolved`. Without that
    /// (the bracket as wide, the root far from both ends) it stays unresolved.
    #[test]
    fn a_one_sided_secant_at_the_root_is_located() {
        let at = |x: f64| {
            let s = x - 0.3;
            let mut p = if s < 0.0 {
                side("period-1", 1, "no-impact", Some((-1.0 - 20.0 * s, 0.0)))
            } else {
                side("period-2", 2, "no-impact", Some((1.0 - 80.0 * s, 0.0)))
            };
            p.flip = Some(-1.0 - 20.0 * s);
            p
        };
        let mut loc = Locator::new(0.2, at(0.2), 0.4, at(0.4), 1e-6).expect("a change");
        loc.max_trials = 2;
        loc.feed(0.3 - 4.9e-6, at(0.3 - 4.9e-6));
        loc.feed(0.3 + 1e-12, at(0.3 + 1e-12));
        assert!(loc.width() > loc.tol && loc.located(), "{loc:?}");
        assert_eq!(loc.final_kind(), Kind::PeriodDoubling);
        assert!((loc.point() - 0.3).abs() < 1e-9);
        let mut far = Locator::new(0.2, at(0.2), 0.4, at(0.4), 1e-6).expect("a change");
        far.max_trials = 2;
        far.feed(0.29, at(0.29));
        far.feed(0.31, at(0.31));
        assert!(!far.located());
        assert_eq!(far.final_kind(), Kind::Unresolved);
    }

    #[test]
    fn critical_multipliers_by_type() {
        assert!(Kind::PeriodDoubling.is_critical((-0.99998, 0.0)));
        assert!(!Kind::PeriodDoubling.is_critical((1.538, 0.0)), "the largest, not the flip");
        assert!(Kind::Fold.is_critical((0.9993, 0.0)));
        assert!(!Kind::Fold.is_critical((-1.079, 0.0)));
        assert!(Kind::NeimarkSacker.is_critical((0.78, 0.62)));
        assert!(!Kind::NeimarkSacker.is_critical((0.99, 0.0)));
        assert!(!Kind::Jump.is_critical((0.5, 0.0)) && !Kind::Grazing.is_critical((-0.5, 0.0)));
    }

    #[test]
    fn a_change_without_trials_keeps_its_grid_type_and_a_failed_location_is_unresolved() {
        let qp = side("quasi-periodic", 0, "single-sided", None);
        let ch = side("chaotic", 0, "single-sided", None);
        let mut loc = Locator::new(0.1, qp.clone(), 0.105, ch.clone(), 1e-6).expect("a change");
        assert_eq!(loc.final_kind(), Kind::ChaosOnset, "no trial: the grid type, grid bracket");
        assert_eq!(loc.width(), 0.105 - 0.1);
        loc.max_trials = 2;
        while let Some(x) = loc.next() {
            loc.feed(x, if x < 0.1031 { qp.clone() } else { ch.clone() });
        }
        assert_eq!(loc.trials, 2);
        assert!(loc.width() > 1e-6);
        assert_eq!(loc.final_kind(), Kind::Unresolved, "trials ran out above the tolerance");
    }

    /// A model fold at x* = 0.3: below it the from-orbit (size 4, mean 2.8) exists with its real
    /// multiplier nearest +1 at 1 − 3√(x* − x); beyond it the trajectory first lingers where the
    /// orbit was (the same size, but Newton finds no orbit: no fold multiplier), or has jumped
    /// to the other orbit (size 5.2, mean 2.2). The grid from-side's critical multiplier is a
    /// complex pair, so the grid type is `jump`; the located point's evidence makes it a fold.
    #[test]
    fn a_jump_between_orbits_of_one_period_is_a_fold_where_the_from_orbit_ends_through_plus_one() {
        let at = |x: f64, linger: bool| {
            let s = 0.3 - x;
            if s > 0.0 {
                let mut side = side("period-2", 2, "single-sided", Some((0.8, 0.45)))
                    .with_size(Some(4.0 + 0.1 * x), Some(2.8));
                side.fold = Some(1.0 - 3.0 * s.sqrt());
                side
            } else if linger && s > -1e-4 {
                side("period-2", 2, "single-sided", None).with_size(Some(4.03), Some(2.8))
            } else {
                side("period-2", 2, "single-sided", Some((-0.88, 0.0)))
                    .with_size(Some(5.2), Some(2.2))
            }
        };
        let (from, to) = (at(0.2996, false), at(0.3001, false));
        assert!(from.jumped(&to) && change(&from, &to));
        let mut grid = from.clone();
        grid.fold = None;
        assert_eq!(classify(&grid, &to), Some(Kind::Jump), "a complex pair at the grid side");
        assert_eq!(classify(&from, &to), Some(Kind::Fold), "its real multiplier 0.94");
        for linger in [false, true] {
            let mut loc = Locator::new(0.2996, from.clone(), 0.3001, to.clone(), 1e-6).unwrap();
            assert!(loc.is_fold_jump());
            while let Some(x) = loc.next() {
                loc.feed(x, at(x, linger));
            }
            assert_eq!(loc.final_kind(), Kind::Fold, "linger {linger}: {loc:?}");
            assert!((loc.point() - 0.3).abs() <= 1e-6, "linger {linger}: {}", loc.point());
            assert!(!loc.spurious());
            let (re, im) = loc.mu().expect("the from-end's fold multiplier");
            assert!(re > 0.99 && im == 0.0, "{re}");
        }
        // The same jump with the from-orbit's multiplier far from +1: a jump, not a fold.
        let far = |x: f64| {
            let mut s = at(x, false);
            s.fold = s.fold.map(|_| 0.5);
            s
        };
        let mut loc = Locator::new(0.2996, far(0.2996), 0.3001, far(0.3001), 1e-6).unwrap();
        while let Some(x) = loc.next() {
            loc.feed(x, far(x));
        }
        assert_eq!(loc.final_kind(), Kind::Jump);
        // A steep stretch of one branch: every trial is on the from-orbit, no change.
        let steep = |x: f64| {
            let mut side = side("period-1", 1, "single-sided", Some((0.95, 0.0)))
                .with_size(Some(1.0 + 2000.0 * (x - 0.5)), Some(2.8));
            side.fold = Some(0.95);
            side
        };
        let (a, b) = (steep(0.5), steep(0.5001));
        assert!(a.jumped(&b), "an approach through +1 with a 17 % size change");
        let mut loc = Locator::new(0.5, a, 0.5001, b, 1e-6).unwrap();
        while let Some(x) = loc.next() {
            loc.feed(x, steep(x));
        }
        assert!(loc.spurious(), "{loc:?}");
    }

    use crate::response::{run_response, ResponseConfig};
    use crate::solver::Rk4;
    use crate::system::Vector;
    use crate::systems::Mathieu;

    const ZETA: f64 = 0.05;
    const EPS: f64 = 0.5;

    /// An ordinary sweep job on the Mathieu equation: the response from `x0`, its side.
    fn mathieu_job(omega: f64, x0: &Vector<2>) -> (Side, Vector<2>) {
        let sys = Mathieu { zeta: ZETA, eps: EPS, omega };
        let cfg = ResponseConfig {
            transient_periods: 20,
            record_periods: 16,
            max_transient_periods: Some(20),
            probe: 0,
            probe_rate: 1,
            ..Default::default()
        };
        let mut p = Rk4::<2>::with_steps(1024);
        let mut t = Rk4::<4>::with_steps(1024);
        let r = run_response(&sys, &mut p, &mut t, x0, &cfg);
        let mu = r.floquet.as_ref().and_then(|f| f.critical());
        let side = Side::new(&r.class.as_str(), r.period, r.contact.as_str(), mu);
        (side, r.final_state)
    }

    /// The independent Floquet computation: the fundamental matrix over one period by classical
    /// RK4 at 20 000 steps (written out here, not the crate's solvers), and `det(Φ + I)`, which
    /// vanishes where a multiplier is −1.
    fn flip_determinant(omega: f64) -> f64 {
        let period = 2.0 * std::f64::consts::PI / omega;
        let steps = 20_000;
        let h = period / steps as f64;
        let f = |t: f64, y: [f64; 4]| -> [f64; 4] {
            // Columns (x, v) of the fundamental matrix: [x1, v1, x2, v2].
            let k = 1.0 + EPS * (omega * t).cos();
            [y[1], -2.0 * ZETA * y[1] - k * y[0], y[3], -2.0 * ZETA * y[3] - k * y[2]]
        };
        let mut y = [1.0, 0.0, 0.0, 1.0];
        for i in 0..steps {
            let t = i as f64 * h;
            let add = |a: [f64; 4], b: [f64; 4], c: f64| -> [f64; 4] {
                [a[0] + c * b[0], a[1] + c * b[1], a[2] + c * b[2], a[3] + c * b[3]]
            };
            let k1 = f(t, y);
            let k2 = f(t + 0.5 * h, add(y, k1, 0.5 * h));
            let k3 = f(t + 0.5 * h, add(y, k2, 0.5 * h));
            let k4 = f(t + h, add(y, k3, h));
            for j in 0..4 {
                y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        // Φ = [[x1, x2], [v1, v2]]: det(Φ + I) = (x1 + 1)(v2 + 1) − x2 v1.
        (y[0] + 1.0) * (y[3] + 1.0) - y[2] * y[1]
    }

    /// The damped Mathieu equation's principal tongue: a coarse sweep in ω (each job from its
    /// lower neighbour's final state) brackets the lower boundary, where a real multiplier
    /// passes −1, and the locator narrows the bracket with trials that are ordinary jobs.
    /// Returns the finished locator and the independent boundary (bisection on det(Φ + I) to
    /// 1e-12 in the same bracket).
    fn mathieu_boundary() -> (Locator, f64) {
        let grid: Vec<f64> = (0..9).map(|i| 1.5 + 0.05 * i as f64).collect();
        let mut x = Vector::<2>::zeros();
        let mut jobs = Vec::new();
        for &w in &grid {
            let (side, end) = mathieu_job(w, &x);
            x = end;
            jobs.push((w, side, end));
        }
        let i = jobs
            .windows(2)
            .position(|p| change(&p[0].1, &p[1].1))
            .expect("the sweep enters the tongue");
        let (w_lo, from, start) = jobs[i].clone();
        let (w_hi, to, _) = jobs[i + 1].clone();
        let mut loc = Locator::new(w_lo, from, w_hi, to, 1e-7).expect("a change");
        assert_eq!(loc.kind, Kind::PeriodDoubling, "{loc:?}");
        assert_eq!(loc.test, TestFunction::Flip { n: 1 });
        while let Some(w) = loc.next() {
            let (side, _) = mathieu_job(w, &start);
            loc.feed(w, side);
        }
        assert_eq!(loc.final_kind(), Kind::PeriodDoubling);
        // The independent boundary: det(Φ + I) changes sign in the same bracket.
        let (mut a, mut b) = (w_lo, w_hi);
        let fa = flip_determinant(a);
        assert!(fa * flip_determinant(b) < 0.0);
        while b - a > 1e-12 {
            let m = 0.5 * (a + b);
            if flip_determinant(m) * fa > 0.0 {
                a = m;
            } else {
                b = m;
            }
        }
        (loc, 0.5 * (a + b))
    }

    /// issue 15: the locator puts the Mathieu tongue's boundary within 1e-6 of the independent
    /// Floquet computation, in few trials.
    #[test]
    fn mathieu_tongue_boundary_is_located_to_1e_6() {
        let (loc, truth) = mathieu_boundary();
        let located = loc.point();
        eprintln!("located {located:.10} in {} trials, independent {truth:.10}", loc.trials);
        assert!((located - truth).abs() <= 1e-6, "located {located} vs {truth}");
        let (re, im) = loc.mu().expect("mu");
        assert!((re + 1.0).abs() < 1e-5 && im.abs() < 1e-9, "mu {re} {im}");
        assert!(loc.trials <= 15, "{} trials", loc.trials);
    }

    /// issue 16: the continuation's period doubling of the same Mathieu orbit (x = 0, continued
    /// in ω by pseudo-arclength) is where the bifurcation locator puts it, to 1e-6, and where the
    /// independent Floquet computation does.
    #[test]
    fn the_continued_period_doubling_is_where_the_locator_puts_it() {
        use crate::continuation::{continue_family, FnFamily, Label, Settings, Shooter};
        let (loc, truth) = mathieu_boundary();
        let located = loc.point();
        let mut sh = Shooter::new(Rk4::<2>::with_steps(1024), Rk4::<4>::with_steps(1024));
        let set = Settings { switch_depth: 0, ..Settings::new(1.5, 1.9, 0.02) };
        let family = FnFamily(|w: f64| Mathieu { zeta: ZETA, eps: EPS, omega: w });
        let branches =
            continue_family(&family, &mut sh, &Vector::<2>::zeros(), 1.5, 1, &set).expect("branch");
        let pd: Vec<f64> = branches[0]
            .points
            .iter()
            .filter(|p| p.label == Some(Label::PeriodDoubling))
            .map(|p| p.p)
            .collect();
        assert_eq!(pd.len(), 1, "{pd:?}");
        eprintln!("continued {:.10}, located {located:.10}, independent {truth:.10}", pd[0]);
        assert!((pd[0] - located).abs() <= 1e-6, "continued {} vs located {located}", pd[0]);
        assert!((pd[0] - truth).abs() <= 1e-6, "continued {} vs independent {truth}", pd[0]);
    }
}
