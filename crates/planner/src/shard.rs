//! Shards: the K-th of N disjoint parts of a plan (`--shard K/N`): round-robin over units for
//! independent jobs, round-robin over whole chains for warm-started ones (a chain's segments
//! check their joins against each other, so they run where their predecessor's state is known).

use crate::error::PlanError;
use crate::plan::Plan;

const ORIGIN: &str = "command line";
const KEY: &str = "--shard";

/// Parses `"K/N"` (K counted from 0, 0 ≤ K < N).
///
/// ```
/// assert_eq!(facegear_planner::parse_shard("2/8").unwrap(), (2, 8));
/// assert!(facegear_planner::parse_shard("8/8").is_err());
/// ```
pub fn parse_shard(s: &str) -> Result<(u32, u32), PlanError> {
    let bad = |why: &str| {
        PlanError::invalid(
            ORIGIN,
            None,
            KEY,
            format!("expected K/N with 0 <= K < N, got `{s}`{why}"),
        )
    };
    let (k, n) = s.trim().split_once('/').ok_or_else(|| bad(""))?;
    let k: u32 = k.trim().parse().map_err(|_| bad(" (K is not a whole number)"))?;
    let n: u32 = n.trim().parse().map_err(|_| bad(" (N is not a whole number)"))?;
    check(k, n)?;
    Ok((k, n))
}

fn check(k: u32, n: u32) -> Result<(), PlanError> {
    if n == 0 {
        return Err(PlanError::invalid(ORIGIN, None, KEY, format!("N must be >= 1, got {k}/{n}")));
    }
    if k >= n {
        return Err(PlanError::invalid(
            ORIGIN,
            None,
            KEY,
            format!("K must be < N (K counts from 0), got {k}/{n}"),
        ));
    }
    Ok(())
}

impl Plan {
    /// The unit ids of shard `k` of `n`, ascending ([`Plan::unit`] builds each unit):
    /// independent units whose id is `k` modulo `n`; chain units whose chain (line) is `k`
    /// modulo `n`, so every segment of a chain is in the same shard as its predecessor.
    /// Deterministic; the `n` shards are disjoint and together hold every unit (a shard may be
    /// empty when `n` exceeds the number of units, or of chains).
    pub fn shard(&self, k: u32, n: u32) -> Result<Vec<u64>, PlanError> {
        check(k, n)?;
        let (k, n) = (u64::from(k), u64::from(n));
        Ok((0..self.unit_count())
            .filter(|&id| match self.segment(id) {
                Some(s) => s.line % n == k,
                None => id % n == k,
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_parse(input: &str, expected: &str) {
        let e = parse_shard(input).unwrap_err().to_string();
        assert!(e.contains(expected), "{input}: {e}");
        assert!(e.contains("--shard"), "{input}: {e}");
    }

    #[test]
    fn parses() {
        assert_eq!(parse_shard("0/1").unwrap(), (0, 1));
        assert_eq!(parse_shard(" 3 / 4 ").unwrap(), (3, 4));
        check_parse("4/4", "K must be < N");
        check_parse("0/0", "N must be >= 1");
        check_parse("1", "expected K/N");
        check_parse("-1/4", "K is not");
        check_parse("1/x", "N is not");
    }
}
