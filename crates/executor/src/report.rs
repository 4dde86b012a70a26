//! `facegear report DIR`: `DIR/report.html`, one self-contained page (no scripts, no network,
//! figures inlined as SVG) with what a user checks after an overnight run — the sweep's
//! settings, class / contact / status counts, the figures, the located bifurcations when the
//! dataset has a `bifurcations/` table, and every failed, diverged or unsettled row with its
//! message. A continuation dataset's page is [`crate::continuation_report`]'s; a basins run's
//! ([`write_basins_report`]) has its attractors, its figure and its settings.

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
    let basins =
        dataset::read_manifest(&args.dir).is_ok_and(|m| m["format"] == dataset::BASINS_FORMAT);
    let path = if crate::stability_report::is_stability(&args.dir) {
        crate::stability_report::write_report(&args.dir)?
    } else if crate::branch_plot::is_continuation(&args.dir) {
        crate::continuation_report::write_report(&args.dir)?
    } else if basins {
        write_basins_report(&args.dir)?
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

/// Writes `dir/report.html` of a basins run (`facegear basins`): the attractors with their
/// basin fractions, the figure the run drew (`basins.svg` inlined, else `basins.png` as a data
/// URI), the plane and the settings; a run that has not finished says so and how to go on.
pub fn write_basins_report(dir: &Path) -> anyhow::Result<PathBuf> {
    use crate::dataset::basins::{ATTRACTORS_FILE, BASINS_FILE, CELLS_DIR};
    let m = dataset::read_manifest(dir).unwrap_or(serde_json::Value::Null);
    let r = &m["resolved"];
    let name = format!(
        "basins at omega_h = {}, b = {}",
        json_text(&r["omega"]),
        json_text(&r["backlash"])
    );
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{} — facegear report</title><style>{STYLE}</style></head><body>\n",
        esc(&name)
    );
    let _ = writeln!(h, "<h1>{} — facegear report</h1>", esc(&name));
    let plane = &r["plane"];
    let _ = writeln!(
        h,
        "<p>{} cells of the plane {} × {} ({} × {}); started {}, finished {}; engine {} ({}).</p>",
        json_text(&plane["cells"]),
        esc(&json_text(&plane["states"][0])),
        esc(&json_text(&plane["states"][1])),
        json_text(&plane["grid"][0]),
        json_text(&plane["grid"][1]),
        esc(&json_text(&m["run"]["started"])),
        esc(&json_text(&m["run"]["finished"])),
        esc(&json_text(&m["engine"]["version"])),
        esc(&json_text(&m["engine"]["git_revision"])),
    );
    if !dir.join(BASINS_FILE).is_file() {
        let chunks = std::fs::read_dir(dir.join(CELLS_DIR))
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .filter(|e| e.file_name().to_str().is_some_and(|n| n.ends_with(".parquet")))
                    .count()
            })
            .unwrap_or(0);
        let (k, n) = (m["shard"]["index"].as_u64(), m["shard"]["count"].as_u64());
        let (k, n) = (k.unwrap_or(0) as u32, n.unwrap_or(1) as u32);
        let next = if n > 1 {
            format!("shard {k} of {n}: `facegear merge` the shards for the whole plane")
        } else {
            format!("resume with: {}", crate::output::resume_command(&m, dir, k, n))
        };
        let _ = writeln!(
            h,
            "<p class=\"partial\">partial: {chunks} chunk(s) of cells committed, no {BASINS_FILE} yet; {}</p>",
            esc(&next)
        );
    }
    if dir.join(ATTRACTORS_FILE).is_file() {
        let t = table::read_parts(dir, "", &[ATTRACTORS_FILE.to_string()], None)?;
        let _ = writeln!(h, "<h2>Attractors ({})</h2>", t.rows);
        let cols: Vec<&str> = t.names.iter().map(String::as_str).collect();
        rows_table(&mut h, &t, &cols, &(0..t.rows).collect::<Vec<_>>());
    }
    h.push_str("<h2>Figure</h2>\n");
    let (svg, png) = (dir.join("basins.svg"), dir.join("basins.png"));
    if svg.is_file() {
        let bytes = std::fs::read(&svg).with_context(|| format!("reading {}", svg.display()))?;
        let _ = writeln!(
            h,
            "<figure id=\"basins\">{}<figcaption>{}</figcaption></figure>",
            inline_svg(bytes),
            esc(&name)
        );
    } else if png.is_file() {
        let bytes = std::fs::read(&png).with_context(|| format!("reading {}", png.display()))?;
        let _ = writeln!(
            h,
            "<figure id=\"basins\"><img alt=\"basins\" style=\"max-width:100%\" src=\"data:image/png;base64,{}\"><figcaption>{}</figcaption></figure>",
            base64(&bytes),
            esc(&name)
        );
    } else {
        h.push_str("<p>No figure: the run has not drawn basins.svg or basins.png yet.</p>\n");
    }
    if let Some(words) = m["command"].as_array() {
        let words: Vec<&str> = words.iter().filter_map(|w| w.as_str()).collect();
        let _ = writeln!(h, "<h2>Command</h2>\n<pre>{}</pre>", esc(&words.join(" ")));
    }
    let tables = [&r["plane"], &r["solver"], &r["analysis"], &r["matching"], &r["phases"]];
    finish_report(h, &m, &tables, "Command", dir)
}

/// Standard base64 (RFC 4648, with padding), for an image inlined as a data URI.
fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], chunk.get(1).copied().unwrap_or(0), chunk.get(2).copied().unwrap_or(0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            if i <= chunk.len() {
                out.push(char::from(ABC[(n >> shift) as usize & 63]));
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_is_rfc_4648() {
        for (plain, coded) in
            [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foobar", "Zm9vYmFy")]
        {
            assert_eq!(super::base64(plain.as_bytes()), coded, "{plain:?}");
        }
    }
}
