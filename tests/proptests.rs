//! Property tests (proptest): statements that must hold for every input of a kind, tried on a
//! few random ones each run. The seed is fixed (`SEED`) so that CI is reproducible; a failing
//! case is shrunk and printed. Each property is kept cheap (few cases, tiny grids): the module
//! takes well under a CPU-minute in the ci profile.
//!
//! - Shard, merge and resume equivalence: any small grid, split into any number of shards and
//!   merged, or cut after any committed part and resumed, gives the rows of one run.
//! - Continuation of the face gear: at random points of the period-1 and period-2 branches,
//!   the point is a fixed point of the stroboscopic map (|Pⁿ(x) − x| at the Newton tolerance,
//!   by a fresh plain run, not the tangent run Newton used) and its multipliers satisfy
//!   Liouville's formula det Φ = exp ∫ tr J dt; at located folds and flips the critical
//!   multiplier is ±1.
//! - The bifurcation locator, on a synthetic period doubling whose root is known: the located
//!   point lies in the final bracket, the test function changes sign across it, the point is
//!   within the tolerance of the root and its multiplier is −1 there.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use facegear_core::analysis::bifurcation::{Kind, Locator, Side, TestFunction};
use facegear_core::continuation::{continue_family, Branch, Family, Label, Settings, Shooter};
use facegear_core::model::FaceGear;
use facegear_core::solver::{Rk4, Rk4Config};
use facegear_core::{ForcedSystem, Matrix, Params};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

use crate::common::{dataset_rows, run, scratch, stderr, sweep_ok};

/// The fixed seed of every property here (change it to explore other cases locally).
const SEED: u64 = 0x5eed_2026_0033;

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        // No regression files written into the source tree: a failure prints its case.
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(SEED),
        max_shrink_iters: 16,
        ..ProptestConfig::default()
    }
}

// ---------------------------------------------------------------------------------------------
// Shards, merge and resume
// ---------------------------------------------------------------------------------------------

/// A small random sweep: the grid, how it is cut into units, and how a run is split.
#[derive(Debug, Clone)]
struct Grid {
    count: u32,
    start: f64,
    width: f64,
    backlash: Vec<f64>,
    direction: &'static str,
    segment: u32,
}

impl Grid {
    /// The sweep file's text (RK4 at 64 steps per period, 20 + 16 periods: cheap real jobs).
    fn text(&self) -> String {
        let b: Vec<String> = self.backlash.iter().map(|b| format!("{b:?}")).collect();
        format!(
            "name = \"prop\"\n[grid]\nomega = {{ start = {:?}, stop = {:?}, count = {} }}\n\
             backlash = [{}]\ndirection = \"{}\"\n[solver]\nmethod = \"rk4\"\n\
             steps_per_period = 64\n[analysis]\ntransient_periods = 20\n\
             max_transient_periods = 20\nrecord_periods = 16\n[plan]\nsegment_length = {}\n",
            self.start,
            self.start + self.width,
            self.count,
            b.join(", "),
            self.direction,
            self.segment
        )
    }

    fn jobs(&self) -> usize {
        let dirs = if self.direction == "both" { 2 } else { 1 };
        self.count as usize * self.backlash.len() * dirs
    }
}

fn grid() -> impl Strategy<Value = Grid> {
    (
        2u32..=6,
        0.8f64..1.8,
        0.05f64..0.6,
        prop::sample::subsequence(vec![1.0, 2.0, 2.893238129686217], 1..=2),
        prop::sample::select(vec!["independent", "up", "both"]),
        1u32..=4,
    )
        .prop_map(|(count, start, width, backlash, direction, segment)| Grid {
            count,
            start,
            width,
            backlash,
            direction,
            segment,
        })
}

/// The committed summary parts of a dataset, sorted.
fn summary_parts(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir.join("summary"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
        .collect();
    v.sort();
    v
}

/// What a kill after the first `keep` committed parts leaves: the later parts (summary and
/// points) gone, the manifest unfinished.
fn cut_after(dir: &Path, keep: usize) {
    for p in &summary_parts(dir)[keep..] {
        std::fs::remove_file(p).unwrap();
        std::fs::remove_file(dir.join("points").join(p.file_name().unwrap())).unwrap();
    }
    let path = dir.join("manifest.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    m["run"]["finished"] = serde_json::Value::Null;
    m["counts"] = serde_json::Value::Null;
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

/// One case: the whole run; `shards` shards merged; the whole run cut after a fraction `cut`
/// of its parts and resumed — all three with exactly the same rows.
fn shards_merge_resume(case: usize, g: &Grid, shards: u32, commit: usize, cut: f64) {
    let dir = scratch(&format!("prop-shards-{case}"));
    let file = dir.join("s.toml");
    std::fs::write(&file, g.text()).unwrap();
    let whole = dir.join("whole");
    sweep_ok(&file, &whole, &["--threads", "2"]);
    let want = dataset_rows(&whole);
    assert_eq!(want.0.len(), g.jobs(), "{g:?}: one row per job");
    assert_eq!(want.1.len(), g.jobs() * 16, "{g:?}: 16 section points per job");

    let sharded = dir.join("sharded");
    for k in 0..shards {
        sweep_ok(&file, &sharded, &["--shard", &format!("{k}/{shards}"), "--threads", "1"]);
    }
    let merged = dir.join("merged");
    let o = run(&["merge", sharded.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{g:?}: merge: {}", stderr(&o));
    assert!(dataset_rows(&merged) == want, "{g:?}: {shards} merged shards differ from one run");

    let cutd = dir.join("cut");
    sweep_ok(&file, &cutd, &["--threads", "2", "--commit-units", &commit.to_string()]);
    let parts = summary_parts(&cutd).len();
    let keep = ((parts as f64) * cut) as usize;
    cut_after(&cutd, keep.min(parts));
    sweep_ok(&file, &cutd, &["--threads", "2", "--resume"]);
    assert!(dataset_rows(&cutd) == want, "{g:?}: cut after {keep} of {parts} parts, resumed");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn any_small_grid_sharded_merged_or_cut_and_resumed_gives_the_rows_of_one_run() {
    let case = std::sync::atomic::AtomicUsize::new(0);
    proptest!(config(6), |(g in grid(), shards in 1u32..=3, commit in 1usize..=3, cut in 0.0f64..1.0)| {
        let n = case.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        shards_merge_resume(n, &g, shards, commit, cut);
    });
}

// ---------------------------------------------------------------------------------------------
// Continuation of the face gear: fixed points and Liouville's formula
// ---------------------------------------------------------------------------------------------

/// The default face gear over ω_h (its clearance watched against b, as `facegear continue`).
struct Omega(Params);

impl Family<12> for Omega {
    type System = FaceGear;
    fn system(&self, p: f64) -> Result<FaceGear, String> {
        FaceGear::new(&self.0, p).map_err(|e| e.to_string())
    }
}

/// RK4 at 256 steps per period (the hysteresis sweep's solver): the map the branch is of.
fn shooter() -> Shooter<Rk4<12>, Rk4<24>> {
    let cfg = Rk4Config::default();
    Shooter::new(Rk4::<12>::new(cfg), Rk4::<24>::new(cfg))
}

/// The period-1 branch of the default pair over ω_h ∈ [1.10, 1.25] and the period-2 branch
/// switched onto at its period doubling (ω_h ≈ 1.1577), computed once.
fn branches() -> &'static [Branch<12>] {
    static B: OnceLock<Vec<Branch<12>>> = OnceLock::new();
    B.get_or_init(|| {
        let fam = Omega(Params::default());
        let mut sh = shooter();
        let sys = fam.system(1.10).unwrap();
        let x = sh.map(&sys, &sys.static_equilibrium(), 600).expect("settle at 1.10");
        let (x0, _) = sh.newton(&sys, &x, 1, 1e-11, 20).expect("period-1 orbit at 1.10");
        let set = Settings { switch_depth: 1, max_points: 200, ..Settings::new(1.10, 1.25, 0.005) };
        let b = continue_family(&fam, &mut sh, &x0, 1.10, 1, &set).expect("continuation");
        assert!(b.iter().any(|b| b.period == 2), "no period-2 branch was switched onto");
        b
    })
}

/// ∫₀^{nT} tr J dt along the orbit from `x`: the trapezoidal rule on `16 n` sub-intervals of
/// a plain RK4 run (tr J is a constant of the face gear, −Σ damping, so any rule is exact up to
/// rounding; the sum still reads J along the orbit, so a region-dependent damping would show).
fn integral_of_trace(sys: &FaceGear, x: &facegear_core::Vector<12>, n: u32) -> f64 {
    let tr = |t: f64, y: &facegear_core::Vector<12>| {
        let mut j = Matrix::<12>::zeros();
        sys.jacobian(t, y, sys.region(y), &mut j);
        j.trace()
    };
    let mut solver = Rk4::<12>::new(Rk4Config::default());
    use facegear_core::solver::{NoObserver, Solver};
    solver.reset(0.0, x);
    let steps = 16 * n;
    let h = f64::from(n) * sys.period() / f64::from(steps);
    let mut prev = tr(0.0, x);
    let mut sum = 0.0;
    for k in 1..=steps {
        let t = f64::from(k) * h;
        solver.advance(sys, t, &mut NoObserver).expect("orbit");
        let now = tr(t, solver.state());
        sum += 0.5 * h * (prev + now);
        prev = now;
    }
    sum
}

/// One branch point: a fixed point of Pⁿ, Liouville's formula, and ±1 at a located fold/flip.
fn check_branch_point(branch: usize, index: usize) {
    let b = &branches()[branch];
    let pt = &b.points[index % b.points.len()];
    let n = b.period;
    let sys = Omega(Params::default()).system(pt.p).unwrap();
    let what = format!("branch {} (period {n}) at ω_h = {}", b.id, pt.p);
    // The Newton tolerance of `Settings::new` (1e-10 relative): the corrected point met it
    // with the tangent run's map; the plain run computes the same discretised map (the same
    // RK4 steps on the first 12 states), so it meets it too, up to rounding: measured ≤ 3e-11,
    // bound 1e-9 (the tolerance ×10).
    let image = shooter().map(&sys, &pt.x, n).expect("map");
    let residual = (image - pt.x).norm();
    assert!(residual <= 1e-9 * (1.0 + pt.x.norm()), "{what}: |Pⁿ(x) − x| = {residual:e}");
    // det Φ is the product of the multipliers; Liouville: det Φ = exp ∫ tr J. The discretised
    // map's determinant differs from the flow's by RK4's error on the linear damping part,
    // O((h λ)⁵) per step: measured 1.0e-8 to 2.5e-8 relative on these branches; bound 1e-7.
    // (A multiplier 1 % off moves det Φ by 1 %.)
    let det = pt.multipliers.iter().fold(nalgebra::Complex::new(1.0, 0.0), |d, m| d * m);
    let want = integral_of_trace(&sys, &pt.x, n).exp();
    assert!(
        (det.re - want).abs() <= 1e-7 * want && det.im.abs() <= 1e-7 * want,
        "{what}: det Φ = {det}, exp ∫ tr J = {want:e}"
    );
    // A located fold has a multiplier at +1, a located flip one at −1 (the locator narrows
    // the arclength bracket to 1e-8; the multiplier moves O(1) per unit arclength near it):
    // measured within 2e-11 of ±1 at 1.157726 (flip), 1.157332, 1.179479, 1.207390 (folds);
    // the bound is the 1e-6.
    let target = match pt.label {
        Some(Label::Fold) => Some(1.0),
        Some(Label::PeriodDoubling) => Some(-1.0),
        _ => None,
    };
    if let Some(t) = target {
        let d = pt.multipliers.iter().map(|m| (m - t).norm()).fold(f64::INFINITY, f64::min);
        assert!(d <= 1e-6, "{what}: {:?} with its nearest multiplier {d:e} from {t}", pt.label);
    }
}

#[test]
fn random_branch_points_are_fixed_points_and_satisfy_liouville() {
    let bs = branches();
    let two = bs.iter().position(|b| b.period == 2).unwrap();
    proptest!(config(12), |(on_two in any::<bool>(), index in 0usize..10_000)| {
        check_branch_point(if on_two { two } else { 0 }, index);
    });
    // The located special points themselves, every one of them.
    for (i, b) in bs.iter().enumerate() {
        for (k, p) in b.points.iter().enumerate() {
            if matches!(p.label, Some(Label::Fold | Label::PeriodDoubling)) {
                check_branch_point(i, k);
            }
        }
    }
    let flips = bs[0].points.iter().filter(|p| p.label == Some(Label::PeriodDoubling)).count();
    assert!(flips >= 1, "no period doubling located on the period-1 branch");
}

// ---------------------------------------------------------------------------------------------
// The bifurcation locator on a synthetic period doubling
// ---------------------------------------------------------------------------------------------

/// A synthetic period doubling at `root`: below it a period-1 response whose real critical
/// multiplier is `−1 + g(root − x)`, above it a period-2 one with `1 − 4 g(x − root)` (the
/// bifurcated orbit's multiplier leaves +1 four times as fast), for the monotone nonlinear
/// `g(d) = a d + c d³`.
fn synthetic(x: f64, root: f64, a: f64, c: f64) -> Side {
    let g = |d: f64| a * d + c * d * d * d;
    if x < root {
        Side::new("period-1", 1, "single-sided", Some((-1.0 + g(root - x), 0.0)))
    } else {
        Side::new("period-2", 2, "single-sided", Some((1.0 - 4.0 * g(x - root), 0.0)))
    }
}

fn locate(lo: f64, hi: f64, root: f64, a: f64, c: f64, tol: f64) {
    let side = |x| synthetic(x, root, a, c);
    let mut loc = Locator::new(lo, side(lo), hi, side(hi), tol).expect("a change to locate");
    assert_eq!(loc.kind, Kind::PeriodDoubling);
    assert_eq!(loc.test, TestFunction::Flip { n: 1 });
    while let Some(x) = loc.next() {
        // Every trial lies strictly inside the current bracket.
        let (a0, b0) = (loc.lo.x.min(loc.hi.x), loc.lo.x.max(loc.hi.x));
        assert!(x > a0 && x < b0, "trial {x} outside ({a0}, {b0})");
        loc.feed(x, side(x));
    }
    let what = format!("bracket [{lo}, {hi}], root {root}, g = {a} d + {c} d³, tol {tol:e}");
    assert!(
        loc.width() <= tol,
        "{what}: not narrowed ({} after {} trials)",
        loc.width(),
        loc.trials
    );
    let (a0, b0) = (loc.lo.x.min(loc.hi.x), loc.lo.x.max(loc.hi.x));
    let p = loc.point();
    assert!(a0 <= p && p <= b0, "{what}: located {p} outside its bracket [{a0}, {b0}]");
    let (vl, vh) = (loc.lo.value.unwrap(), loc.hi.value.unwrap());
    assert!(vl * vh <= 0.0, "{what}: the test function {vl:e}, {vh:e} keeps its sign");
    assert!(a0 <= root && root <= b0, "{what}: the root is outside the final bracket");
    assert!((p - root).abs() <= tol, "{what}: located {p}, {:e} from the root", p - root);
    assert_eq!(loc.final_kind(), Kind::PeriodDoubling, "{what}");
    // The from-end's multiplier is −1 + g(root − x_lo), within g(tol) ≤ (a + c) tol of −1.
    let (re, _) = loc.mu().expect("a multiplier at the point");
    assert!((re + 1.0).abs() <= (a + c) * tol * 1.01, "{what}: μ = {re} at the point");
}

#[test]
fn the_locator_finds_a_known_period_doubling_inside_its_bracket() {
    proptest!(config(64), |(
        lo in 0.5f64..2.0,
        width in 1e-3f64..0.2,
        at in 0.02f64..0.98,
        a in 0.1f64..10.0,
        c in 0.0f64..50.0,
        tol_exp in -10.0f64..-5.0,
    )| {
        let hi = lo + width;
        locate(lo, hi, lo + at * width, a, c, 10f64.powf(tol_exp));
    });
}
