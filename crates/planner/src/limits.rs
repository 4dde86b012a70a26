//! The admissible range of every setting that both a sweep file and `facegear response` take:
//! one table, read by the sweep reader (which names the key) and by the CLI (which names the
//! flag), so the two cannot drift apart.

/// The range of an integer setting, `min..=max`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IntLimit {
    /// The sweep-file key, e.g. `analysis.record_periods`.
    pub key: &'static str,
    /// The `facegear response` flag, e.g. `--record` (empty when the CLI has none).
    pub flag: &'static str,
    /// Smallest admissible value.
    pub min: i64,
    /// Largest admissible value.
    pub max: i64,
}

impl IntLimit {
    /// `Ok` when `v` is in range, else the message (without the key): `must be >= 8, got 4`.
    pub fn check(&self, v: i64) -> Result<(), String> {
        if v < self.min {
            Err(format!("must be >= {}, got {v}", self.min))
        } else if v > self.max {
            Err(format!("must be <= {}, got {v}", self.max))
        } else {
            Ok(())
        }
    }
}

/// One end of a real interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// No bound on this side.
    Unbounded,
    /// The end value is admissible.
    Closed(f64),
    /// The end value is not admissible.
    Open(f64),
}

/// The range of a real setting (always finite).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealLimit {
    /// The sweep-file key, e.g. `solver.rtol`.
    pub key: &'static str,
    /// The `facegear response` flag, e.g. `--rtol`.
    pub flag: &'static str,
    /// Lower end.
    pub lo: Bound,
    /// Upper end.
    pub hi: Bound,
}

impl RealLimit {
    /// Whether `v` is finite and inside the range.
    pub fn contains(&self, v: f64) -> bool {
        let lo = match self.lo {
            Bound::Unbounded => true,
            Bound::Closed(a) => v >= a,
            Bound::Open(a) => v > a,
        };
        let hi = match self.hi {
            Bound::Unbounded => true,
            Bound::Closed(a) => v <= a,
            Bound::Open(a) => v < a,
        };
        v.is_finite() && lo && hi
    }

    /// The range in words: `in (0, 1)`, `> 0`, `>= 0`, `in [1e-4, 10]`.
    pub fn describe(&self) -> String {
        match (self.lo, self.hi) {
            (Bound::Unbounded, Bound::Unbounded) => "finite".into(),
            (Bound::Open(a), Bound::Unbounded) => format!("> {}", short(a)),
            (Bound::Closed(a), Bound::Unbounded) => format!(">= {}", short(a)),
            (Bound::Unbounded, Bound::Open(b)) => format!("< {}", short(b)),
            (Bound::Unbounded, Bound::Closed(b)) => format!("<= {}", short(b)),
            (lo, hi) => {
                let end = |b: Bound, open: char, closed: char| match b {
                    Bound::Open(a) => (open, a),
                    Bound::Closed(a) => (closed, a),
                    Bound::Unbounded => (open, f64::NAN),
                };
                let ((l, a), (r, b)) = (end(lo, '(', '['), end(hi, ')', ']'));
                format!("in {l}{}, {}{r}", short(a), short(b))
            }
        }
    }

    /// `Ok` when `v` is in range, else the message (without the key): `must be in (0, 1), got 2`.
    pub fn check(&self, v: f64) -> Result<(), String> {
        if self.contains(v) {
            Ok(())
        } else {
            Err(format!("must be {}, got {v}", self.describe()))
        }
    }
}

/// `0.0001` as `1e-4`, `10` as `10`.
fn short(v: f64) -> String {
    if v != 0.0 && v.abs() < 1e-2 {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Forcing frequency ω_h (`grid.omega` values, `--omega`).
pub const OMEGA: RealLimit =
    RealLimit { key: "grid.omega", flag: "--omega", lo: Bound::Open(0.0), hi: Bound::Unbounded };
/// Dimensionless half backlash (`grid.backlash` values, `--backlash`).
pub const BACKLASH: RealLimit = RealLimit {
    key: "grid.backlash",
    flag: "--backlash",
    lo: Bound::Closed(0.0),
    hi: Bound::Unbounded,
};
/// Steps per forcing period of rk4/rk6/rk8.
pub const STEPS_PER_PERIOD: IntLimit =
    IntLimit { key: "solver.steps_per_period", flag: "--steps-per-period", min: 4, max: 1_000_000 };
/// Largest step in τ.
pub const MAX_STEP: RealLimit = RealLimit {
    key: "solver.max_step",
    flag: "--max-step",
    lo: Bound::Closed(1e-4),
    hi: Bound::Closed(10.0),
};
/// Relative tolerance of gear and dp5.
pub const RTOL: RealLimit =
    RealLimit { key: "solver.rtol", flag: "--rtol", lo: Bound::Open(0.0), hi: Bound::Open(1.0) };
/// Absolute tolerance of gear and dp5.
pub const ATOL: RealLimit =
    RealLimit { key: "solver.atol", flag: "--atol", lo: Bound::Open(0.0), hi: Bound::Unbounded };
/// Step budget of one job (no CLI flag).
pub const MAX_STEPS: IntLimit =
    IntLimit { key: "solver.max_steps", flag: "", min: 1, max: i64::MAX };
/// Forcing periods discarded before recording.
pub const TRANSIENT_PERIODS: IntLimit =
    IntLimit { key: "analysis.transient_periods", flag: "--transient", min: 0, max: 10_000_000 };
/// Cap on the transient when the window has not settled (`--max-transient`).
pub const MAX_TRANSIENT_PERIODS: IntLimit = IntLimit {
    key: "analysis.max_transient_periods",
    flag: "--max-transient",
    min: 0,
    max: 100_000_000,
};
/// Forcing periods recorded.
pub const RECORD_PERIODS: IntLimit =
    IntLimit { key: "analysis.record_periods", flag: "--record", min: 8, max: 1_000_000 };
/// Samples per forcing period of the recorded window (no CLI flag).
pub const SAMPLES_PER_PERIOD: IntLimit =
    IntLimit { key: "analysis.samples_per_period", flag: "", min: 1, max: 100_000 };
/// Longest period the classifier looks for (at most `record_periods / 2`; no CLI flag).
pub const MAX_PERIOD: IntLimit =
    IntLimit { key: "analysis.max_period", flag: "", min: 1, max: 1_000_000 };
/// Final bracket width of a located bifurcation (also below the grid step: checked with the
/// grid; no CLI flag).
pub const LOCATE_TOL: RealLimit =
    RealLimit { key: "analysis.locate_tol", flag: "", lo: Bound::Open(0.0), hi: Bound::Unbounded };
/// Starts per job whose attractors are told apart (no CLI flag;
/// docs/guide/attractors.md): 1 is the one usual start.
pub const INITIAL_STATES: IntLimit =
    IntLimit { key: "analysis.initial_states", flag: "", min: 1, max: 1024 };
/// Seed of the seeded starts (no CLI flag).
pub const SEED: IntLimit = IntLimit { key: "analysis.seed", flag: "", min: 0, max: i64::MAX };
/// Jobs per work unit of independent jobs (no CLI flag).
pub const CHUNK_SIZE: IntLimit =
    IntLimit { key: "plan.chunk_size", flag: "", min: 1, max: u32::MAX as i64 };
/// Jobs per chain segment (no CLI flag).
pub const SEGMENT_LENGTH: IntLimit =
    IntLimit { key: "plan.segment_length", flag: "", min: 1, max: u32::MAX as i64 };
/// Warm-up runs before a chain segment (no CLI flag).
pub const WARMUP: IntLimit =
    IntLimit { key: "plan.warmup", flag: "", min: 0, max: u32::MAX as i64 };

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_read_as_written() {
        assert_eq!(RTOL.describe(), "in (0, 1)");
        assert_eq!(MAX_STEP.describe(), "in [1e-4, 10]");
        assert_eq!(ATOL.describe(), "> 0");
        assert_eq!(BACKLASH.describe(), ">= 0");
        assert!(RTOL.check(1.0).unwrap_err().contains("in (0, 1), got 1"));
        assert!(MAX_STEP.contains(1e-4) && MAX_STEP.contains(10.0) && !MAX_STEP.contains(10.5));
        assert!(!OMEGA.contains(0.0) && !OMEGA.contains(f64::INFINITY) && OMEGA.contains(1e-9));
        assert!(!BACKLASH.contains(f64::NAN));
        assert_eq!(RECORD_PERIODS.check(4).unwrap_err(), "must be >= 8, got 4");
    }
}
