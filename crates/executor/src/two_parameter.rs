//! Two-parameter curves of a continuation dataset: the special points (folds, period doublings,
//! Neimark–Sacker points, grazings) of every family (one per backlash value) joined into curves
//! in the ω_h × b plane.
//!
//! Joining, family by family in increasing b: a point of the next family continues a curve
//! ending at the previous family's b when both have the same label and period and their ω_h
//! differ by at most [`JOIN_DOMEGA`]; pairs are taken one to one, closest first (ties: lower ω_h
//! first). A point that continues nothing starts a curve; a curve whose family has no
//! continuation ends. A curve is therefore a sampled two-parameter bifurcation curve as far as
//! the backlash list resolves it: between the listed b values it is drawn straight.

use crate::dataset::branches::BranchRow;

/// Largest ω_h step between two consecutive points of one curve.
pub const JOIN_DOMEGA: f64 = 0.05;

/// The labels that make curves (`end` and `branch-point` do not).
pub const CURVE_LABELS: [&str; 4] = ["fold", "period-doubling", "neimark-sacker", "grazing"];

/// One two-parameter curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// `fold`, `period-doubling`, `neimark-sacker` or `grazing`.
    pub label: String,
    /// Period of the branch the points lie on.
    pub period: u32,
    /// (ω_h, b), in increasing b.
    pub points: Vec<(f64, f64)>,
}

/// The curves through the special points of `rows` (every family's rows together).
pub fn curves(rows: &[BranchRow]) -> Vec<Curve> {
    let mut out: Vec<Curve> = Vec::new();
    for label in CURVE_LABELS {
        let mut periods: Vec<u32> =
            rows.iter().filter(|r| r.label.as_deref() == Some(label)).map(|r| r.period).collect();
        periods.sort_unstable();
        periods.dedup();
        for period in periods {
            let mut pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.label.as_deref() == Some(label) && r.period == period)
                .filter(|r| r.omega.is_finite() && r.backlash.is_finite())
                .map(|r| (r.omega, r.backlash))
                .collect();
            pts.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.total_cmp(&b.0)));
            out.extend(join(label, period, &pts));
        }
    }
    out
}

/// Joins points sorted by (b, ω_h) into curves.
fn join(label: &str, period: u32, pts: &[(f64, f64)]) -> Vec<Curve> {
    let mut done: Vec<Curve> = Vec::new();
    let mut open: Vec<Curve> = Vec::new();
    let mut i = 0;
    while i < pts.len() {
        let b = pts[i].1;
        let level: Vec<(f64, f64)> = pts[i..].iter().take_while(|p| p.1 == b).copied().collect();
        i += level.len();
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (c, curve) in open.iter().enumerate() {
            let last = curve.points[curve.points.len() - 1];
            for (k, p) in level.iter().enumerate() {
                let d = (p.0 - last.0).abs();
                if d <= JOIN_DOMEGA {
                    pairs.push((d, k, c));
                }
            }
        }
        pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
        let mut taken = vec![false; open.len()];
        let mut placed: Vec<Option<usize>> = vec![None; level.len()];
        for (_, k, c) in pairs {
            if !taken[c] && placed[k].is_none() {
                taken[c] = true;
                placed[k] = Some(c);
            }
        }
        let mut next: Vec<Curve> = Vec::new();
        for (k, p) in level.iter().enumerate() {
            match placed[k] {
                Some(c) => {
                    let mut curve = std::mem::replace(
                        &mut open[c],
                        Curve { label: String::new(), period: 0, points: Vec::new() },
                    );
                    curve.points.push(*p);
                    next.push(curve);
                }
                None => next.push(Curve { label: label.to_string(), period, points: vec![*p] }),
            }
        }
        for (c, curve) in open.into_iter().enumerate() {
            if !taken[c] {
                done.push(curve);
            }
        }
        open = next;
    }
    done.extend(open);
    done.sort_by(|a, b| {
        let (pa, pb) = (a.points[0], b.points[0]);
        pa.1.total_cmp(&pb.1).then(pa.0.total_cmp(&pb.0))
    });
    done
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(omega: f64, backlash: f64, label: &str, period: u32) -> BranchRow {
        BranchRow { omega, backlash, period, label: Some(label.into()), ..BranchRow::default() }
    }

    #[test]
    fn points_of_one_label_and_period_join_across_backlash_values() {
        // Two folds per family that move apart as b grows, a period doubling in two families,
        // a fold of a period-2 branch (another curve), an `end` (no curve).
        let rows = vec![
            row(1.00, 2.0, "fold", 1),
            row(1.02, 2.0, "fold", 1),
            row(0.99, 2.5, "fold", 1),
            row(1.04, 2.5, "fold", 1),
            row(0.98, 3.0, "fold", 1),
            row(1.06, 3.0, "fold", 1),
            row(1.16, 2.5, "period-doubling", 1),
            row(1.17, 3.0, "period-doubling", 1),
            row(1.30, 3.0, "fold", 2),
            row(1.50, 3.0, "end", 1),
        ];
        let c = curves(&rows);
        let fold1: Vec<&Curve> = c.iter().filter(|c| c.label == "fold" && c.period == 1).collect();
        assert_eq!(fold1.len(), 2, "{c:#?}");
        assert_eq!(fold1[0].points, vec![(1.00, 2.0), (0.99, 2.5), (0.98, 3.0)]);
        assert_eq!(fold1[1].points, vec![(1.02, 2.0), (1.04, 2.5), (1.06, 3.0)]);
        let pd: Vec<&Curve> = c.iter().filter(|c| c.label == "period-doubling").collect();
        assert_eq!(pd.len(), 1);
        assert_eq!(pd[0].points, vec![(1.16, 2.5), (1.17, 3.0)]);
        assert!(c.iter().any(|c| c.label == "fold" && c.period == 2 && c.points.len() == 1));
        assert!(c.iter().all(|c| c.label != "end"));
    }

    #[test]
    fn a_jump_larger_than_the_join_step_starts_a_new_curve() {
        let rows = vec![row(1.0, 1.0, "grazing", 1), row(1.2, 1.5, "grazing", 1)];
        assert_eq!(curves(&rows).len(), 2);
    }
}
