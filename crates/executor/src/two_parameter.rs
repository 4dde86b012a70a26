//! Two-parameter curves of a continuation dataset: the special points (folds, period doublings,
//! Neimark–Sacker points, grazings) of every family (one per backlash value) joined into curves
//! in the ω_h × b plane.
//!
//! Joining, family by family in increasing b: a point of the next family continues a curve
//! ending at the previous family's b when both have the same label and period (a grazing: and
//! the same switching surface, λ_min or λ_max at +b or −b) and their ω_h differ by at most
//! [`JOIN_DOMEGA`]; pairs are taken one to one, closest first (ties: lower ω_h
//! first). A point that continues nothing starts a curve; a curve whose family has no
//! continuation ends. A curve is therefore a sampled two-parameter bifurcation curve as far as
//! the backlash list resolves it: between the listed b values it is drawn straight.
//!
//! The curves are also a table, `DIR/two_parameter.parquet` ([`crate::dataset::curves`]): one
//! row per curve point, with the branch point it comes from and its critical multiplier.

use std::path::Path;

use crate::dataset::branches::{self, BranchRow};
use crate::dataset::curves::{self, CurveRow};
use crate::dataset::DatasetError;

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
    /// The points, in increasing b.
    pub points: Vec<CurvePoint>,
}

/// One point of a curve: a special point of one family's branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    pub omega: f64,
    pub backlash: f64,
    /// The branch (within its family) and the point's index along it.
    pub branch: u32,
    pub point: u32,
    /// The critical multiplier there.
    pub mu_re: f64,
    pub mu_im: f64,
}

impl CurvePoint {
    fn of(r: &BranchRow) -> Self {
        CurvePoint {
            omega: r.omega,
            backlash: r.backlash,
            branch: r.branch,
            point: r.point,
            mu_re: r.mu_re,
            mu_im: r.mu_im,
        }
    }
}

impl Curve {
    /// The (ω_h, b) points.
    pub fn xy(&self) -> Vec<(f64, f64)> {
        self.points.iter().map(|p| (p.omega, p.backlash)).collect()
    }
}

/// Which switching surface a grazing row touches: the index of the smallest of
/// `|λ_min − b|, |λ_min + b|, |λ_max − b|, |λ_max + b|` (0 for the other labels). Grazings of
/// different surfaces are different curves.
fn surface(r: &BranchRow) -> usize {
    if r.label.as_deref() != Some("grazing") {
        return 0;
    }
    let b = r.backlash;
    let d = [r.lam_min - b, r.lam_min + b, r.lam_max - b, r.lam_max + b].map(f64::abs);
    (0..4).min_by(|&i, &j| d[i].total_cmp(&d[j])).unwrap_or(0)
}

/// The curves through the special points of `rows` (every family's rows together).
pub fn curves(rows: &[BranchRow]) -> Vec<Curve> {
    let mut out: Vec<Curve> = Vec::new();
    for label in CURVE_LABELS {
        let mut kinds: Vec<(u32, usize)> = rows
            .iter()
            .filter(|r| r.label.as_deref() == Some(label))
            .map(|r| (r.period, surface(r)))
            .collect();
        kinds.sort_unstable();
        kinds.dedup();
        for (period, kind) in kinds {
            let mut pts: Vec<CurvePoint> = rows
                .iter()
                .filter(|r| r.label.as_deref() == Some(label) && r.period == period)
                .filter(|r| surface(r) == kind)
                .filter(|r| r.omega.is_finite() && r.backlash.is_finite())
                .map(CurvePoint::of)
                .collect();
            pts.sort_by(|a, b| a.backlash.total_cmp(&b.backlash).then(a.omega.total_cmp(&b.omega)));
            out.extend(join(label, period, &pts));
        }
    }
    out
}

/// Joins points sorted by (b, ω_h) into curves.
fn join(label: &str, period: u32, pts: &[CurvePoint]) -> Vec<Curve> {
    let mut done: Vec<Curve> = Vec::new();
    let mut open: Vec<Curve> = Vec::new();
    let mut i = 0;
    while i < pts.len() {
        let b = pts[i].backlash;
        let level: Vec<CurvePoint> =
            pts[i..].iter().take_while(|p| p.backlash == b).copied().collect();
        i += level.len();
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (c, curve) in open.iter().enumerate() {
            let last = curve.points[curve.points.len() - 1];
            for (k, p) in level.iter().enumerate() {
                let d = (p.omega - last.omega).abs();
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
        pa.backlash.total_cmp(&pb.backlash).then(pa.omega.total_cmp(&pb.omega))
    });
    done
}

/// The rows of the curve table: curve by curve, each in increasing b.
pub fn table_rows(curves: &[Curve]) -> Vec<CurveRow> {
    let mut rows = Vec::new();
    for (c, curve) in curves.iter().enumerate() {
        for (k, p) in curve.points.iter().enumerate() {
            rows.push(CurveRow {
                curve: c as u32,
                label: curve.label.clone(),
                period: curve.period,
                point: k as u32,
                omega: p.omega,
                backlash: p.backlash,
                branch: p.branch,
                branch_point: p.point,
                mu_re: p.mu_re,
                mu_im: p.mu_im,
            });
        }
    }
    rows
}

/// Reads every family of the continuation dataset `dir` and writes its curves to
/// `dir/two_parameter.parquet` (tagged with `fingerprint`); returns the number of curves, or
/// `None` (and writes nothing) when the dataset has fewer than two families: one backlash value
/// makes no curve over b.
pub fn write_table(dir: &Path, fingerprint: &str) -> Result<Option<usize>, DatasetError> {
    let files = branches::family_files(dir)?;
    if files.len() < 2 {
        return Ok(None);
    }
    let mut rows = Vec::new();
    for path in files.values() {
        rows.extend(branches::open_family(path)?.rows);
    }
    let c = curves(&rows);
    curves::write_curves(dir, fingerprint, &table_rows(&c))?;
    Ok(Some(c.len()))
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
        assert_eq!(fold1[0].xy(), vec![(1.00, 2.0), (0.99, 2.5), (0.98, 3.0)]);
        assert_eq!(fold1[1].xy(), vec![(1.02, 2.0), (1.04, 2.5), (1.06, 3.0)]);
        let pd: Vec<&Curve> = c.iter().filter(|c| c.label == "period-doubling").collect();
        assert_eq!(pd.len(), 1);
        assert_eq!(pd[0].xy(), vec![(1.16, 2.5), (1.17, 3.0)]);
        assert!(c.iter().any(|c| c.label == "fold" && c.period == 2 && c.points.len() == 1));
        assert!(c.iter().all(|c| c.label != "end"));
    }

    #[test]
    fn the_table_numbers_curves_and_their_points_and_keeps_the_branch_points() {
        let mut rows = vec![row(1.00, 2.0, "fold", 1), row(0.99, 2.5, "fold", 1)];
        rows[1].branch = 3;
        rows[1].point = 17;
        rows[1].mu_re = 1.0;
        rows.push(row(1.16, 2.5, "period-doubling", 1));
        let t = table_rows(&curves(&rows));
        let row =
            |curve, label: &str, point, omega, backlash, branch, branch_point, mu_re| CurveRow {
                curve,
                label: label.into(),
                period: 1,
                point,
                omega,
                backlash,
                branch,
                branch_point,
                mu_re,
                mu_im: 0.0,
            };
        assert_eq!(
            t,
            vec![
                row(0, "fold", 0, 1.00, 2.0, 0, 0, 0.0),
                row(0, "fold", 1, 0.99, 2.5, 3, 17, 1.0),
                row(1, "period-doubling", 0, 1.16, 2.5, 0, 0, 0.0),
            ]
        );
    }

    #[test]
    fn grazings_of_different_surfaces_are_different_curves() {
        // λ_min touching +b at b = 1.0 and λ_max touching −b at b = 1.25, 0.02 apart in ω_h:
        // unrelated grazings, two one-point curves; the same surface at both b: one curve.
        let graze = |omega, b: f64, lam_min, lam_max| BranchRow {
            lam_min,
            lam_max,
            ..row(omega, b, "grazing", 1)
        };
        let rows = vec![graze(1.00, 1.0, 1.0, 3.0), graze(1.02, 1.25, -3.0, -1.25)];
        assert_eq!(curves(&rows).len(), 2, "{:#?}", curves(&rows));
        let rows = vec![graze(1.00, 1.0, 1.0, 3.0), graze(1.02, 1.25, 1.25, 3.0)];
        assert_eq!(curves(&rows).len(), 1);
    }

    #[test]
    fn a_jump_larger_than_the_join_step_starts_a_new_curve() {
        let rows = vec![row(1.0, 1.0, "grazing", 1), row(1.2, 1.5, "grazing", 1)];
        assert_eq!(curves(&rows).len(), 2);
    }
}
