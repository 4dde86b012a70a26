//! `facegear report DIR`: `DIR/report.html`, one self-contained page (no scripts, no network,
//! figures inlined as SVG) with what a user checks after an overnight run — the sweep's
//! settings, class / contact / status counts, the figures, the located bifurcations when the
//! dataset has a `bifurcations/` table, and every failed, diverged or unsettled row with its
//! message. A continuation dataset's page is [`crate::continuation_report`]'s.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use crate::cli::ReportArgs;
use crate::dataset;
use crate::failure::bad_input;
use crate::html::{esc, finish_report, inline_svg, json_text, MAX_TABLE_ROWS, STYLE};
use crate::plot::table::{self, Table};
use crate::plot::Format;
use crate::view::{choose_state, points_by_job, stored_states, DatasetView};

/// Runs `facegear report DIR`.
pub fn run(args: &ReportArgs) -> anyhow::Result<ExitCode> {
    if !args.dir.join(dataset::FINGERPRINT_FILE).exists() {
        bad_input!(
            "{} is not a facegear dataset (no {} file)",
            args.dir.display(),
            dataset::FINGERPRINT_FILE
        );
    }
    let path = if crate::stability_report::is_stability(&args.dir) {
        crate::stability_report::write_report(&args.dir)?
    } else if crate::branch_plot::is_continuation(&args.dir) {
        crate::continuation_report::write_report(&args.dir)?
    } else {
        write_report(&args.dir)?
    };
    println!("wrote {}", path.display());
    Ok(ExitCode::SUCCESS)
}

/// Counts of a text column, periodic classes by N.
fn counts(t: &Table, col: &str) -> Vec<(String, usize)> {
    let mut m: BTreeMap<String, usize> = BTreeMap::new();
    for v in t.text(col).unwrap_or(&[]) {
        *m.entry(v.clone().unwrap_or_else(|| "—".into())).or_default() += 1;
    }
    let mut v: Vec<(String, usize)> = m.into_iter().collect();
    v.sort_by_key(|(k, _)| {
        let n = k.strip_prefix("period-").and_then(|n| n.parse::<u32>().ok());
        (n.is_none(), n.unwrap_or(0), k.clone())
    });
    v
}

fn counts_table(out: &mut String, title: &str, rows: &[(String, usize)]) {
    let total: usize = rows.iter().map(|r| r.1).sum();
    let _ = write!(
        out,
        "<table class=\"counts\"><tr><th>{}</th><th>jobs</th><th>%</th></tr>",
        esc(title)
    );
    for (k, n) in rows {
        let pct = if total > 0 { 100.0 * *n as f64 / total as f64 } else { 0.0 };
        let _ = write!(out, "<tr><td>{}</td><td>{n}</td><td>{pct:.1}</td></tr>", esc(k));
    }
    out.push_str("</table>\n");
}

/// A table of the rows `rows` of `t` over the columns `cols` that exist.
fn rows_table(out: &mut String, t: &Table, cols: &[&str], rows: &[usize]) {
    let cols: Vec<&str> = cols.iter().copied().filter(|c| t.names.iter().any(|n| n == c)).collect();
    out.push_str("<table class=\"rows\"><tr>");
    for c in &cols {
        let _ = write!(out, "<th>{}</th>", esc(c));
    }
    out.push_str("</tr>");
    for &i in rows.iter().take(MAX_TABLE_ROWS) {
        out.push_str("<tr>");
        for c in &cols {
            let _ = write!(out, "<td>{}</td>", esc(&t.cell(c, i)));
        }
        out.push_str("</tr>");
    }
    out.push_str("</table>\n");
    if rows.len() > MAX_TABLE_ROWS {
        let _ = writeln!(
            out,
            "<p>… and {} more rows (query the Parquet files).</p>",
            rows.len() - MAX_TABLE_ROWS
        );
    }
}

/// The located-bifurcation table of `dir/bifurcations/` (any Parquet files there), if any.
fn bifurcations(dir: &Path) -> anyhow::Result<Option<Table>> {
    let sub = dir.join("bifurcations");
    if !sub.is_dir() {
        return Ok(None);
    }
    let mut names: Vec<String> = std::fs::read_dir(&sub)
        .with_context(|| format!("listing {}", sub.display()))?
        .filter_map(|e| e.ok()?.file_name().to_str().map(str::to_string))
        .filter(|n| n.ends_with(".parquet"))
        .collect();
    names.sort();
    Ok(Some(table::read_parts(dir, "bifurcations", &names, None)?))
}

/// Writes `dir/report.html`; returns its path.
pub fn write_report(dir: &Path) -> anyhow::Result<PathBuf> {
    let view = DatasetView::open(dir)?;
    let m = &view.manifest;
    let t = &view.summary;
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{} — facegear report</title><style>{STYLE}</style></head><body>\n",
        esc(&view.name)
    );
    let _ = writeln!(h, "<h1>{} — facegear report</h1>", esc(&view.name));
    if let Some(d) = m["sweep"]["description"].as_str() {
        let _ = writeln!(h, "<p>{}</p>", esc(d));
    }
    let jobs = view.completeness.jobs.map(|j| j.to_string()).unwrap_or_else(|| "?".into());
    let _ = writeln!(
        h,
        "<p>{} of {jobs} jobs committed; started {}, finished {}; engine {} ({}).</p>",
        view.completeness.rows,
        esc(&json_text(&m["run"]["started"])),
        esc(&json_text(&m["run"]["finished"])),
        esc(&json_text(&m["engine"]["version"])),
        esc(&json_text(&m["engine"]["git_revision"])),
    );
    if let Some(n) = &view.completeness.note {
        let _ = writeln!(h, "<p class=\"partial\">{}</p>", esc(n));
    }

    h.push_str("<h2>Counts</h2>\n");
    counts_table(&mut h, "class", &counts(t, "class"));
    counts_table(&mut h, "contact", &counts(t, "contact"));
    counts_table(&mut h, "status", &counts(t, "status"));
    if let Some(s) = t.bool("settled") {
        let n = s.iter().filter(|v| **v == Some(false)).count();
        counts_table(
            &mut h,
            "settled",
            &[("settled".into(), s.len() - n), ("unsettled".into(), n)],
        );
    }

    h.push_str("<h2>Figures</h2>\n");
    let states = stored_states(dir, m).unwrap_or_default();
    let (state, state_log) = choose_state(None, &states)?;
    if let Some(l) = state_log {
        let _ = writeln!(h, "<p>{}</p>", esc(&l));
    }
    let by_job = match &state {
        Some(s) => Some(points_by_job(dir, s)?),
        None => None,
    };
    let (figures, log) = view.figures(state.as_deref().zip(by_job.as_ref()));
    for l in log {
        let _ = writeln!(h, "<p>{}</p>", esc(&l));
    }
    if figures.is_empty() {
        h.push_str("<p>No figures: the dataset has no rows yet.</p>\n");
    }
    for (stem, spec) in &figures {
        let svg = inline_svg(spec.render(Format::Svg, None)?);
        let _ = writeln!(
            h,
            "<figure id=\"{}\">{svg}<figcaption>{}</figcaption></figure>",
            esc(stem),
            esc(spec.title())
        );
    }

    let axes: Vec<&str> = view.axes.iter().map(String::as_str).collect();
    if let Some(b) = bifurcations(dir)? {
        // Located to `locate_tol` (BifurcationRow::is_located: trials ran, not `unresolved`);
        // the other rows are grid-bracketed candidates or unresolved, and the heading says so.
        let located = (0..b.rows)
            .filter(|&i| {
                let trials = b.num("trials").and_then(|c| c[i]).unwrap_or(0.0);
                let kind = b.text("type").and_then(|c| c[i].as_deref()).unwrap_or("");
                trials > 0.0 && kind != "unresolved"
            })
            .count();
        let _ = writeln!(
            h,
            "<h2>Bifurcations ({} rows: {located} located, {} candidates or unresolved)</h2>",
            b.rows,
            b.rows - located
        );
        let cols: Vec<&str> = b.names.iter().map(String::as_str).collect();
        rows_table(&mut h, &b, &cols, &(0..b.rows).collect::<Vec<_>>());
    }

    let problem: Vec<usize> = (0..t.rows)
        .filter(|&i| {
            let status = t.text("status").and_then(|c| c[i].as_deref()).unwrap_or("ok");
            let unsettled = t.bool("settled").is_some_and(|c| c[i] == Some(false));
            status != "ok" || unsettled
        })
        .collect();
    let _ = writeln!(h, "<h2>Failed, diverged and unsettled rows ({})</h2>", problem.len());
    if problem.is_empty() {
        h.push_str("<p>None: every row has status ok");
        h.push_str(if t.bool("settled").is_some() { " and settled.</p>\n" } else { ".</p>\n" });
    } else {
        let mut cols = vec!["job_id", "direction"];
        cols.extend(axes.iter().copied().filter(|a| *a != "omega" && *a != "backlash"));
        cols.extend(["omega", "backlash", "class", "contact", "status", "settled", "message"]);
        rows_table(&mut h, t, &cols, &problem);
    }

    let r = &m["resolved"];
    finish_report(h, m, &[&r["solver"], &r["analysis"], &r["grid"], &m["plan"]], "Sweep file", dir)
}
