//! What one job of a warm-started chain hands to the next: its final state, rounded so that two
//! runs that converged onto one orbit hand over the same bits, and where it ended (what the join
//! of a segment with its chain compares, `crate::chain`).

use facegear_core::model::State;
use facegear_core::response::Response;

/// The grid every state handed from one job of a chain to the next is rounded to (each of the
/// 12 components to the nearest multiple of 2⁻³², about 2.3e-10; exact in f64 below 2²¹):
/// far below the solvers' own error, and coarse enough that two runs that converged onto one
/// periodic orbit hand over the same state to the bit, which is what lets a segment join its
/// chain (measured on `sweeps/default.toml` cut into segments of 50, without the rounding: 0
/// of 8 warm-ups ended on the chain's state to the bit, 168 join checks missed by less than
/// 1e-9 of the λ extent, and the chain was re-run serially).
pub const HANDOVER_GRID: f64 = 1.0 / 4_294_967_296.0;

/// The state a chain hands to its next job: `x` rounded to [`HANDOVER_GRID`]. Every chain,
/// unbroken or segmented, hands over states this way, so segmenting changes no row.
pub fn handover(x: &State) -> State {
    x.map(|v| (v / HANDOVER_GRID).round() * HANDOVER_GRID)
}

/// Two runs at one ω that did not join although their final states agree to this fraction of
/// the λ extent (max norm over the 12 states) are counted as near misses in the log: evidence
/// for how often an exact join is missed by rounding alone.
pub const NEAR_MISS: f64 = 1e-9;

/// Where a run ended, when it ended `ok` on a `period-n` orbit: what a join compares.
#[derive(Debug, Clone, PartialEq)]
pub struct JoinPoint {
    /// n of the `period-n` class.
    pub(crate) period: u32,
    /// λ extent over the window (`lam_max − lam_min`).
    pub(crate) extent: f64,
    /// The state handed to the next job of the chain ([`handover`] of the final state).
    pub(crate) state: State,
}

impl JoinPoint {
    /// The join point of a run: `None` unless it ended `ok`, `period-n`, with a λ extent.
    pub fn of(r: &Response<12>) -> Option<JoinPoint> {
        let extent = r.lam_max? - r.lam_min?;
        (r.status.as_str() == "ok" && r.period > 0 && extent.is_finite() && extent > 0.0)
            .then(|| JoinPoint { period: r.period, extent, state: handover(&r.final_state) })
    }

    /// The same periodic orbit at the same point, to the bit: the same period and the same
    /// handed-over state. The chain's next job is then started from exactly the state the
    /// unbroken chain starts it from, so every later row is the unbroken chain's row (a state
    /// that differs even by rounding is not enough: on a chaotic stretch downstream it grows to
    /// the size of the attractor within one job, and a class decided from a short window can
    /// flip). Chaotic and quasi-periodic runs never join.
    pub fn joins(&self, other: &JoinPoint) -> bool {
        self.period == other.period
            && self.state.iter().zip(other.state.iter()).all(|(a, b)| a.to_bits() == b.to_bits())
    }

    /// Not joined, but the same period and final states within [`NEAR_MISS`] of the larger λ
    /// extent.
    pub fn near(&self, other: &JoinPoint) -> bool {
        let tol = NEAR_MISS * self.extent.max(other.extent);
        self.period == other.period && (self.state - other.state).amax() <= tol
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn handover_rounds_to_the_grid_so_nearby_converged_states_hand_over_the_same_bits() {
        let mut x = State::zeros();
        x[0] = 0.123_456_789_012_345;
        x[5] = -2.5;
        x[11] = 1e-14;
        let h = handover(&x);
        assert!((h - x).amax() <= 0.5 * HANDOVER_GRID);
        assert_eq!(h[5], -2.5, "a multiple of the grid is kept");
        assert_eq!(h[11], 0.0);
        assert_eq!(handover(&h), h, "idempotent");
        let mut y = x;
        y[0] += 1e-13;
        assert_eq!(handover(&y), h, "1e-13 apart, away from a cell edge: the same bits");
        // The rounding is exact: the handed-over value is k · 2^-32.
        let k = h[0] / HANDOVER_GRID;
        assert_eq!(k, k.round());
    }
}
