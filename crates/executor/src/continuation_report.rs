//! `facegear report CONT_DIR` for a continuation dataset: `CONT_DIR/report.html`, one
//! self-contained page (no scripts, no network, figures inlined as SVG) — the continuation's
//! settings, the families (points, branches, stable points, special points per label), the
//! special points of every branch with their multipliers, the two-parameter curves when the
//! dataset has its curve table, the figures of `facegear plot CONT_DIR`, and the file as given.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde_json::Value;

use crate::branch_plot::continuation_figures;
use crate::dataset::branches::{self, BranchRow};
use crate::dataset::{self, curves};
use crate::html::{esc, finish_report, inline_svg, json_text, MAX_TABLE_ROWS, STYLE};
use crate::plot::{format_sig, Format};

/// One table row of cells.
fn row(out: &mut String, cells: &[String], head: bool) {
    let tag = if head { "th" } else { "td" };
    out.push_str("<tr>");
    for c in cells {
        let _ = write!(out, "<{tag}>{}</{tag}>", esc(c));
    }
    out.push_str("</tr>");
}

/// A number with its full precision (special points are located to 1e-8).
fn num(v: f64) -> String {
    format!("{v:.10}").trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Writes `dir/report.html` of a continuation dataset; returns its path.
pub fn write_report(dir: &Path) -> anyhow::Result<PathBuf> {
    let m = dataset::read_manifest(dir).unwrap_or(Value::Null);
    let name = m["sweep"]["name"].as_str().unwrap_or("continuation").to_string();
    let files = branches::family_files(dir)?;
    let mut fams: Vec<(usize, Vec<BranchRow>)> = Vec::new();
    for (index, path) in &files {
        let f =
            branches::open_family(path).with_context(|| format!("reading {}", path.display()))?;
        fams.push((*index, f.rows));
    }
    let (figures, note) = continuation_figures(dir, None)?;
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{} — facegear continuation report</title><style>{STYLE}</style></head><body>\n",
        esc(&name)
    );
    let _ = writeln!(h, "<h1>{} — facegear continuation report</h1>", esc(&name));
    let total: usize = fams.iter().map(|(_, r)| r.len()).sum();
    let _ = writeln!(
        h,
        "<p>{} of {} families written, {total} points; started {}, finished {}; engine {} ({}).</p>",
        fams.len(),
        esc(&json_text(&m["plan"]["families"])),
        esc(&json_text(&m["run"]["started"])),
        esc(&json_text(&m["run"]["finished"])),
        esc(&json_text(&m["engine"]["version"])),
        esc(&json_text(&m["engine"]["git_revision"])),
    );
    if let Some(n) = &note {
        let _ = writeln!(h, "<p class=\"partial\">{}</p>", esc(n));
    }

    h.push_str("<h2>Families</h2>\n<table class=\"rows\">");
    let labels = crate::two_parameter::CURVE_LABELS;
    let mut head: Vec<String> =
        ["family", "b", "branches", "periods", "points", "stable"].map(String::from).to_vec();
    head.extend(labels.iter().map(|l| l.to_string()));
    head.push("end".into());
    row(&mut h, &head, true);
    for (index, rows) in &fams {
        let mut periods: Vec<u32> = rows.iter().map(|r| r.period).collect();
        periods.sort_unstable();
        periods.dedup();
        let n_branches = rows.iter().map(|r| r.branch).max().map_or(0, |b| b + 1);
        let count = |l: &str| rows.iter().filter(|r| r.label.as_deref() == Some(l)).count();
        let mut cells = vec![
            index.to_string(),
            rows.first().map_or("—".into(), |r| format_sig(r.backlash, 6)),
            n_branches.to_string(),
            periods.iter().map(u32::to_string).collect::<Vec<_>>().join(", "),
            rows.len().to_string(),
            rows.iter().filter(|r| r.stable).count().to_string(),
        ];
        cells.extend(labels.iter().map(|l| count(l).to_string()));
        cells.push(count("end").to_string());
        row(&mut h, &cells, false);
    }
    h.push_str("</table>\n");

    let specials: Vec<&BranchRow> =
        fams.iter().flat_map(|(_, r)| r.iter()).filter(|r| r.label.is_some()).collect();
    let _ = writeln!(h, "<h2>Special points ({})</h2>", specials.len());
    h.push_str("<table class=\"rows\">");
    row(
        &mut h,
        &[
            "b", "branch", "parent", "period", "point", "label", "omega", "mu_re", "mu_im", "|mu|",
            "stable", "lam_min", "lam_max", "message",
        ]
        .map(String::from),
        true,
    );
    for r in specials.iter().take(MAX_TABLE_ROWS) {
        row(
            &mut h,
            &[
                format_sig(r.backlash, 6),
                r.branch.to_string(),
                r.parent.map_or("—".into(), |p| p.to_string()),
                r.period.to_string(),
                r.point.to_string(),
                r.label.clone().unwrap_or_default(),
                num(r.omega),
                format!("{:.6}", r.mu_re),
                format!("{:.6}", r.mu_im),
                format!("{:.6}", r.mu_abs),
                r.stable.to_string(),
                format!("{:.5}", r.lam_min),
                format!("{:.5}", r.lam_max),
                r.message.clone().unwrap_or_default(),
            ],
            false,
        );
    }
    h.push_str("</table>\n");
    if specials.len() > MAX_TABLE_ROWS {
        let _ = writeln!(
            h,
            "<p>… and {} more (query branches/*.parquet).</p>",
            specials.len() - MAX_TABLE_ROWS
        );
    }

    if let Some(rows) = curves::read_curves(dir)? {
        let mut by_curve: BTreeMap<u32, Vec<&curves::CurveRow>> = BTreeMap::new();
        for r in &rows {
            by_curve.entry(r.curve).or_default().push(r);
        }
        let _ = writeln!(
            h,
            "<h2>Two-parameter curves ({}, {})</h2>",
            by_curve.len(),
            curves::CURVES_FILE
        );
        h.push_str("<table class=\"rows\">");
        row(
            &mut h,
            &["curve", "label", "period", "points", "(omega, b) in increasing b"].map(String::from),
            true,
        );
        for (c, pts) in by_curve.iter().take(MAX_TABLE_ROWS) {
            let path = pts
                .iter()
                .map(|p| format!("({}, {})", format_sig(p.omega, 6), format_sig(p.backlash, 4)))
                .collect::<Vec<_>>()
                .join(" ");
            row(
                &mut h,
                &[
                    c.to_string(),
                    pts[0].label.clone(),
                    pts[0].period.to_string(),
                    pts.len().to_string(),
                    path,
                ],
                false,
            );
        }
        h.push_str("</table>\n");
    }

    h.push_str("<h2>Figures</h2>\n");
    for (stem, fig) in &figures {
        let svg = inline_svg(fig.render(Format::Svg, None)?);
        let _ = writeln!(
            h,
            "<figure id=\"{}\">{svg}<figcaption>{}</figcaption></figure>",
            esc(stem),
            esc(fig.title())
        );
    }

    let r = &m["resolved"];
    let tables = [&r["continuation"], &r["solver"], &r["analysis"], &m["plan"], &m["shard"]];
    finish_report(h, &m, &tables, "Continuation file", dir)
}
