//! Attractor tracks: one id for one attractor across the grid points where it persists.
//!
//! Each job numbers its own attractors (`0` is the one its usual start found). Along a line of
//! the grid (the jobs that differ only in the chained axis, ω_h by default, in axis order), the
//! attractors of neighbouring jobs are matched, and a matched attractor keeps its predecessor's
//! track; an attractor that matches nothing starts a new track (the idea of Attractors.jl's
//! `global_continuation`, with a distance between the attractors' λ statistics instead of their
//! full section sets, so that it needs only the attractor table).
//!
//! Matching, between job `k − 1` and job `k` of a line:
//! - the distance of two attractors is the max norm of the differences of their λ minimum,
//!   maximum and RMS, over the larger of the two jobs' scales
//!   ([`crate::model::FaceGear::attractor_scale`]);
//! - pairs closer than `tol` are matched one to one, closest first (ties: lower indices first):
//!   an attractor that splits goes on as the nearer half, and two that merge go on as the nearer
//!   one;
//! - a periodic orbit may go on as a set and the other way round (a period doubling, a torus
//!   birth, the onset of chaos change the class, not the attractor); diverged starts go on only
//!   as diverged ones, and failed ones are never matched.
//!
//! Track ids are numbered from 0 in the order the attractors are first seen: lines in increasing
//! order of their key, then positions, then attractor index. Tracks are a function of the table alone: the
//! same rows in any order give the same ids.

/// What an attractor is, for matching.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackKind {
    /// A periodic orbit, or a quasi-periodic or chaotic set.
    Bounded,
    /// The attractor at infinity.
    Diverged,
    /// A start the engine could not classify.
    Failed,
}

/// One attractor of one job, as [`assign_tracks`] sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    /// The line the job lies on (equal for jobs that differ only in the chained axis).
    pub line: u64,
    /// The job's value of the chained axis.
    pub position: f64,
    /// The attractor's index within its job.
    pub attractor: u32,
    /// Bounded, diverged or failed.
    pub kind: TrackKind,
    /// λ minimum, maximum and RMS over the attractor's window.
    pub lam: [f64; 3],
    /// The length distances are measured against (> 0).
    pub scale: f64,
}

/// Default matching tolerance: 5 % of the scale in each of the three λ statistics.
pub const TRACK_TOL: f64 = 0.05;

/// The track of each point, in the order of `points`.
pub fn assign_tracks(points: &[TrackPoint], tol: f64) -> Vec<u32> {
    // Order: line, position, attractor.
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| {
        let (p, q) = (&points[a], &points[b]);
        p.line
            .cmp(&q.line)
            .then(p.position.total_cmp(&q.position))
            .then(p.attractor.cmp(&q.attractor))
    });
    let mut tracks = vec![0u32; points.len()];
    let mut next = 0u32;
    let mut i = 0;
    let mut previous: Vec<usize> = Vec::new();
    let mut previous_line = None;
    while i < order.len() {
        // One job: the points of one line at one position.
        let first = &points[order[i]];
        let mut j = i;
        while j < order.len()
            && points[order[j]].line == first.line
            && points[order[j]].position.total_cmp(&first.position).is_eq()
        {
            j += 1;
        }
        let job: Vec<usize> = order[i..j].to_vec();
        if previous_line != Some(first.line) {
            previous.clear();
        }
        let matched = match_jobs(points, &previous, &job, tol);
        for (slot, &k) in job.iter().enumerate() {
            tracks[k] = match matched[slot] {
                Some(from) => tracks[from],
                None => {
                    next += 1;
                    next - 1
                }
            };
        }
        previous = job;
        previous_line = Some(first.line);
        i = j;
    }
    tracks
}

/// For each point of `job`, the point of `before` it goes on from, if any.
fn match_jobs(
    points: &[TrackPoint],
    before: &[usize],
    job: &[usize],
    tol: f64,
) -> Vec<Option<usize>> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (a, &pa) in before.iter().enumerate() {
        for (b, &pb) in job.iter().enumerate() {
            if let Some(d) = distance(&points[pa], &points[pb]) {
                if d < tol {
                    pairs.push((d, a, b));
                }
            }
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let mut taken_before = vec![false; before.len()];
    let mut matched = vec![None; job.len()];
    for (_, a, b) in pairs {
        if !taken_before[a] && matched[b].is_none() {
            taken_before[a] = true;
            matched[b] = Some(before[a]);
        }
    }
    matched
}

/// The matching distance of two attractors (`None`: never the same).
fn distance(p: &TrackPoint, q: &TrackPoint) -> Option<f64> {
    match (p.kind, q.kind) {
        (TrackKind::Diverged, TrackKind::Diverged) => Some(0.0),
        (TrackKind::Bounded, TrackKind::Bounded) => {
            let scale = p.scale.max(q.scale);
            let d = (0..3).map(|k| (p.lam[k] - q.lam[k]).abs()).fold(0.0, f64::max);
            (d.is_finite() && scale > 0.0).then(|| d / scale)
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(line: u64, position: f64, attractor: u32, lam: [f64; 3]) -> TrackPoint {
        TrackPoint { line, position, attractor, kind: TrackKind::Bounded, lam, scale: 1.0 }
    }

    /// Two branches: A drifts slowly over the whole line; B exists at positions 3..=5, far from
    /// A, and is found first (attractor 0) at position 4. A third attractor C near B's last
    /// place appears at 8, after B has gone: a new track.
    fn fixture() -> Vec<TrackPoint> {
        let mut v = Vec::new();
        for k in 0..10 {
            let x = f64::from(k);
            let a = [0.1 + 0.01 * x, 1.0 + 0.01 * x, 0.5];
            let b = [-2.0 + 0.02 * x, 3.0, 1.5];
            match k {
                3 | 5 => {
                    v.push(point(7, x, 0, a));
                    v.push(point(7, x, 1, b));
                }
                4 => {
                    v.push(point(7, x, 0, b));
                    v.push(point(7, x, 1, a));
                }
                8 => {
                    v.push(point(7, x, 0, a));
                    v.push(point(7, x, 1, [-1.9, 3.0, 1.5]));
                }
                _ => v.push(point(7, x, 0, a)),
            }
        }
        v
    }

    #[test]
    fn a_branch_keeps_its_track_and_a_gap_starts_a_new_one() {
        let v = fixture();
        let t = assign_tracks(&v, TRACK_TOL);
        let of = |pos: f64, lam0: f64| {
            let i = v.iter().position(|p| p.position == pos && p.lam[0] == lam0).unwrap();
            t[i]
        };
        // A keeps track 0 everywhere, whatever its index within the job.
        for k in 0..10 {
            let x = f64::from(k);
            assert_eq!(of(x, 0.1 + 0.01 * x), 0, "A at {x}");
        }
        // B is track 1 at 3, 4 and 5 (index 1, 0, 1).
        for x in [3.0, 4.0, 5.0] {
            assert_eq!(of(x, -2.0 + 0.02 * x), 1, "B at {x}");
        }
        // C, after a gap, is a new track.
        assert_eq!(of(8.0, -1.9), 2);
    }

    #[test]
    fn tracks_do_not_depend_on_row_order() {
        let v = fixture();
        let t = assign_tracks(&v, TRACK_TOL);
        let mut perm: Vec<usize> = (0..v.len()).collect();
        perm.reverse();
        perm.swap(1, 5);
        let shuffled: Vec<TrackPoint> = perm.iter().map(|&i| v[i]).collect();
        let ts = assign_tracks(&shuffled, TRACK_TOL);
        for (k, &i) in perm.iter().enumerate() {
            assert_eq!(ts[k], t[i]);
        }
    }

    #[test]
    fn lines_are_separate_and_diverged_goes_on_only_as_diverged() {
        let mut v = vec![point(1, 0.0, 0, [0.0, 1.0, 0.5]), point(2, 0.5, 0, [0.0, 1.0, 0.5])];
        v.push(TrackPoint { kind: TrackKind::Diverged, ..point(1, 1.0, 0, [0.0, 1.0, 0.5]) });
        v.push(TrackPoint { kind: TrackKind::Diverged, ..point(1, 2.0, 0, [9.0, 9.0, 9.0]) });
        v.push(TrackPoint { kind: TrackKind::Failed, ..point(1, 3.0, 0, [0.0, 1.0, 0.5]) });
        v.push(TrackPoint { kind: TrackKind::Failed, ..point(1, 4.0, 0, [0.0, 1.0, 0.5]) });
        let t = assign_tracks(&v, TRACK_TOL);
        // Line 1: bounded 0, diverged 1 (not the bounded one), diverged again 1, failed 2, 3.
        // Line 2 (ordered after line 1): its own track 4.
        assert_eq!(t, vec![0, 4, 1, 1, 2, 3]);
    }

    #[test]
    fn one_to_one_the_nearer_goes_on() {
        // One attractor splits into two: the nearer keeps the track, the other is new.
        let v = vec![
            point(0, 0.0, 0, [0.0, 1.0, 0.5]),
            point(0, 1.0, 0, [0.0, 1.03, 0.5]),
            point(0, 1.0, 1, [0.0, 1.01, 0.5]),
        ];
        assert_eq!(assign_tracks(&v, TRACK_TOL), vec![0, 1, 0]);
    }
}
