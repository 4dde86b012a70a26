//! The HTML pieces both reports are made of (`report.rs` for sweeps, `continuation_report.rs`
//! for continuation datasets): escaping, key-value and JSON blocks, inline SVG, the style sheet.

use std::fmt::Write as _;

use serde_json::Value;

/// The report's file name inside the dataset directory.
pub const REPORT_FILE: &str = "report.html";

/// Rows shown at most in each table of the report.
pub(crate) const MAX_TABLE_ROWS: usize = 2000;

/// Text safe inside HTML elements and attributes.
pub(crate) fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// A JSON value as short text.
pub(crate) fn json_text(v: &Value) -> String {
    match v {
        Value::Null => "—".into(),
        Value::String(s) => s.clone(),
        Value::Array(a) if a.len() > 12 => {
            format!("{} values: {} … {}", a.len(), json_text(&a[0]), json_text(&a[a.len() - 1]))
        }
        v => v.to_string(),
    }
}

/// A two-column table of an object's entries (nested objects flattened with dots).
pub(crate) fn kv_table(out: &mut String, v: &Value) {
    fn walk(rows: &mut Vec<(String, String)>, prefix: &str, v: &Value) {
        match v {
            Value::Object(m) => {
                for (k, x) in m {
                    let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    walk(rows, &key, x);
                }
            }
            v => rows.push((prefix.to_string(), json_text(v))),
        }
    }
    let mut rows = Vec::new();
    walk(&mut rows, "", v);
    out.push_str("<table class=\"kv\">");
    for (k, v) in rows {
        let _ = write!(out, "<tr><th>{}</th><td>{}</td></tr>", esc(&k), esc(&v));
    }
    out.push_str("</table>\n");
}

/// The SVG text for inlining (without an XML declaration).
pub(crate) fn inline_svg(bytes: Vec<u8>) -> String {
    let s = String::from_utf8(bytes).unwrap_or_default();
    match s.find("<svg") {
        Some(i) => s[i..].to_string(),
        None => s,
    }
}

/// The end of a report: its settings (`tables`, each a JSON object of the manifest), the
/// resolved parameters and the input file as given (headed `file_heading`), then the page is
/// closed and written to `dir/report.html`; returns its path.
pub(crate) fn finish_report(
    mut h: String,
    m: &Value,
    tables: &[&Value],
    file_heading: &str,
    dir: &std::path::Path,
) -> anyhow::Result<std::path::PathBuf> {
    use anyhow::Context;
    h.push_str("<h2>Settings</h2>\n");
    for t in tables {
        kv_table(&mut h, t);
    }
    h.push_str("<h3>Parameters</h3>\n");
    kv_table(&mut h, &m["resolved"]["params"]);
    if let Some(text) = m["sweep"]["text"].as_str() {
        let _ = writeln!(h, "<h3>{file_heading}</h3>");
        let _ = writeln!(h, "<pre>{}</pre>", esc(text));
    }
    h.push_str("</body></html>\n");
    let path = dir.join(REPORT_FILE);
    std::fs::write(&path, h).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// The style sheet of both reports.
pub(crate) const STYLE: &str =
    "body{font-family:sans-serif;margin:2em auto;max-width:1600px;color:#141414;padding:0 1em}\
h1{font-size:1.6em}h2{margin-top:1.6em;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;margin:0.5em 1.5em 0.5em 0;font-size:0.9em}\
td,th{border:1px solid #ccc;padding:2px 8px;text-align:left;vertical-align:top}\
th{background:#f2f2f2}.counts{display:inline-table}\
.partial{color:#c00;font-weight:bold;font-size:1.2em}\
figure{margin:1em 0}figure svg{max-width:100%;height:auto;border:1px solid #ddd}\
pre{background:#f6f6f6;padding:0.8em;overflow:auto}";
