//! [`IdRanges`]: a set of `u64` ids stored as disjoint runs of consecutive ids.

use std::collections::BTreeMap;

/// A set of ids kept as maximal runs `first..=last`, so that the dense ids of a plan's jobs and
/// units cost memory per gap, not per id (a whole committed sweep is one run).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct IdRanges {
    /// `first → last` of each run; runs are disjoint and never adjacent.
    runs: BTreeMap<u64, u64>,
    len: u64,
}

impl IdRanges {
    /// The empty set.
    pub fn new() -> Self {
        IdRanges::default()
    }

    /// Whether `id` is in the set.
    pub fn contains(&self, id: u64) -> bool {
        self.runs.range(..=id).next_back().is_some_and(|(_, &last)| last >= id)
    }

    /// Adds `id`; `false` if it was already there.
    pub fn insert(&mut self, id: u64) -> bool {
        let before = self.runs.range(..=id).next_back().map(|(&first, &last)| (first, last));
        if before.is_some_and(|(_, last)| last >= id) {
            return false;
        }
        let after =
            id.checked_add(1).and_then(|next| self.runs.get(&next).map(|&last| (next, last)));
        match (before.filter(|&(_, last)| last + 1 == id), after) {
            (Some((first, _)), Some((next, last))) => {
                self.runs.remove(&next);
                self.runs.insert(first, last);
            }
            (Some((first, _)), None) => {
                self.runs.insert(first, id);
            }
            (None, Some((next, last))) => {
                self.runs.remove(&next);
                self.runs.insert(id, last);
            }
            (None, None) => {
                self.runs.insert(id, id);
            }
        }
        self.len += 1;
        true
    }

    /// The number of ids.
    #[cfg(test)]
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether the set is empty.
    #[cfg(test)]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The number of runs (what the set's memory grows with).
    #[cfg(test)]
    pub fn runs(&self) -> usize {
        self.runs.len()
    }

    /// The ids, ascending.
    #[cfg(test)]
    pub fn iter(&self) -> impl Iterator<Item = u64> + '_ {
        self.runs.iter().flat_map(|(&first, &last)| first..=last)
    }
}

impl FromIterator<u64> for IdRanges {
    fn from_iter<I: IntoIterator<Item = u64>>(ids: I) -> Self {
        let mut r = IdRanges::new();
        r.extend(ids);
        r
    }
}

impl Extend<u64> for IdRanges {
    fn extend<I: IntoIterator<Item = u64>>(&mut self, ids: I) {
        for id in ids {
            self.insert(id);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::IdRanges;
    use std::collections::BTreeSet;

    #[test]
    fn merges_runs_and_matches_a_set() {
        let mut r = IdRanges::new();
        let mut s = BTreeSet::new();
        // A deterministic scramble of 0..500 plus the extremes.
        let ids: Vec<u64> =
            (0..500u64).map(|i| (i * 173) % 500).chain([u64::MAX, u64::MAX - 1, 0, 7]).collect();
        for (n, &id) in ids.iter().enumerate() {
            assert_eq!(r.insert(id), s.insert(id), "insert {id}");
            assert_eq!(r.len(), s.len() as u64);
            if n % 50 == 0 {
                assert!(r.iter().eq(s.iter().copied()));
                assert!((0..510).all(|i| r.contains(i) == s.contains(&i)));
            }
        }
        assert!(r.iter().eq(s.iter().copied()));
        assert_eq!(r.runs(), 2, "0..=499 and MAX-1..=MAX");
        assert!(r.contains(u64::MAX) && !r.contains(500) && !r.contains(u64::MAX - 2));
        assert!(!r.insert(250));
    }

    #[test]
    fn joins_from_both_sides() {
        let mut r = IdRanges::new();
        r.extend([1, 3, 5]);
        assert_eq!(r.runs(), 3);
        r.insert(2);
        assert_eq!(r.runs(), 2);
        r.insert(4);
        assert_eq!(r.runs(), 1);
        r.insert(0);
        assert_eq!((r.runs(), r.len()), (1, 6));
        assert!(r.iter().eq(0..=5));
        assert!(IdRanges::new().is_empty());
    }
}
