//! `facegear report DIR` for a stability dataset: `DIR/report.html`, one self-contained page —
//! the chart (inline SVG), the cell counts by type, the located boundaries with their
//! multipliers, the settings and the file as given.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::dataset::{self, stability};
use crate::html::{esc, finish_report, inline_svg, json_text, MAX_TABLE_ROWS, STYLE};
use crate::plot::{regime_map_figure, Format, REGIME_MAP_SIZE};

/// Whether `dir` holds a stability dataset.
pub fn is_stability(dir: &Path) -> bool {
    dataset::read_manifest(dir).is_ok_and(|m| m["format"] == dataset::STABILITY_FORMAT)
}

/// A number to the precision boundaries are located to.
fn num(v: f64) -> String {
    format!("{v:.12}").trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Writes `dir/report.html` of a stability dataset; returns its path.
pub fn write_report(dir: &Path) -> anyhow::Result<PathBuf> {
    let m = dataset::read_manifest(dir).unwrap_or(Value::Null);
    let name = m["sweep"]["name"].as_str().unwrap_or("stability").to_string();
    let (param, cells) = stability::read_cells(dir)?;
    let boundaries = stability::read_boundaries(dir)?;
    let param = param.unwrap_or_else(|| "parameter".into());
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{} — facegear stability report</title><style>{STYLE}</style></head><body>\n",
        esc(&name)
    );
    let _ = writeln!(h, "<h1>{} — facegear stability report</h1>", esc(&name));
    let c = &m["counts"];
    let _ = writeln!(
        h,
        "<p>{} of {} lines written ({} cells): {} stable, {} flip, {} fold, {} torus, {} without multipliers; {} boundaries located. Mesh: {}. Started {}, finished {}; engine {} ({}).</p>",
        esc(&json_text(&c["lines"])), esc(&json_text(&m["plan"]["lines"])), esc(&json_text(&c["cells"])),
        esc(&json_text(&c["stable"])), esc(&json_text(&c["flip"])), esc(&json_text(&c["fold"])),
        esc(&json_text(&c["torus"])), esc(&json_text(&c["failed"])), esc(&json_text(&c["boundaries"])),
        esc(&json_text(&m["resolved"]["stability"]["mesh_model"])),
        esc(&json_text(&m["run"]["started"])), esc(&json_text(&m["run"]["finished"])),
        esc(&json_text(&m["engine"]["version"])), esc(&json_text(&m["engine"]["git_revision"])),
    );
    if m["run"]["finished"].is_null() {
        h.push_str("<p class=\"partial\">The run is not finished: the chart shows the lines written so far.</p>\n");
    }
    let mesh = m["resolved"]["stability"]["mesh"].as_str().unwrap_or("?");
    let fig = crate::plot::stability::chart(
        &format!("{name}: stability chart ({mesh} mesh)"),
        &param,
        &cells,
        &boundaries,
    );
    let svg = regime_map_figure(&fig, Format::Svg, REGIME_MAP_SIZE)?;
    let _ = writeln!(h, "<h2>Chart</h2>\n<figure>{}</figure>", inline_svg(svg));
    h.push_str("<h2>Boundaries</h2>\n<table class=\"rows\"><tr>");
    for col in [param.as_str(), "omega", "type", "mu_re", "mu_im", "bracket"] {
        let _ = write!(h, "<th>{}</th>", esc(col));
    }
    h.push_str("</tr>");
    for b in boundaries.iter().take(MAX_TABLE_ROWS) {
        let opt = |v: Option<f64>| v.map_or_else(|| "—".into(), num);
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.1e}</td></tr>",
            num(b.value),
            num(b.omega),
            esc(&b.kind),
            opt(b.mu_re),
            opt(b.mu_im),
            b.hi - b.lo
        );
    }
    h.push_str("</table>\n");
    if boundaries.len() > MAX_TABLE_ROWS {
        let _ = writeln!(
            h,
            "<p>… and {} more (DIR/boundaries/*.parquet).</p>",
            boundaries.len() - MAX_TABLE_ROWS
        );
    }
    let failed: Vec<&stability::CellRow> = cells.iter().filter(|c| c.rho.is_none()).collect();
    if !failed.is_empty() {
        h.push_str("<h2>Cells without multipliers</h2>\n<table class=\"rows\"><tr><th>omega</th><th>value</th><th>message</th></tr>");
        for c in failed.iter().take(MAX_TABLE_ROWS) {
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
                num(c.omega),
                num(c.value),
                esc(c.message.as_deref().unwrap_or(""))
            );
        }
        h.push_str("</table>\n");
    }
    finish_report(
        h,
        &m,
        &[&m["resolved"]["stability"], &m["resolved"]["solver"], &m["run"]],
        "Stability file",
        dir,
    )
}
