//! `facegear export DIR --csv OUT`: the committed summary and points tables of a dataset as
//! CSV files (`OUT/summary.csv`, `OUT/points.csv`), for MATLAB and spreadsheet users.
//!
//! Every column of the Parquet parts is written, in schema order, with a header row; a null is
//! an empty field, numbers use Rust's shortest round-trip form, strings are quoted when they
//! hold a comma, a quote or a line break. Only committed parts are exported (a points part
//! counts when its summary part exists), in part-name order.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};
use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, Int64Type, UInt32Type, UInt64Type};
use arrow_array::{Array, RecordBatch};
use arrow_schema::DataType;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::cli::ExportArgs;
use crate::dataset::{POINTS_DIR, SUMMARY_DIR};
use crate::failure::bad_input;

/// Runs the command.
pub fn run(args: &ExportArgs) -> anyhow::Result<ExitCode> {
    let summary_dir = args.dir.join(SUMMARY_DIR);
    if !summary_dir.is_dir() {
        bad_input!("{}: not a facegear dataset (no {SUMMARY_DIR}/ directory)", args.dir.display());
    }
    let summary = parts(&summary_dir)?;
    let names: Vec<_> =
        summary.iter().filter_map(|p| p.file_name().map(|n| n.to_owned())).collect();
    let points: Vec<PathBuf> = parts(&args.dir.join(POINTS_DIR))
        .unwrap_or_default()
        .into_iter()
        .filter(|p| p.file_name().is_some_and(|n| names.iter().any(|m| m == n)))
        .collect();
    std::fs::create_dir_all(&args.csv)
        .with_context(|| format!("creating {}", args.csv.display()))?;
    let rows_s = write_csv(&summary, &args.csv.join("summary.csv"))?;
    let rows_p = write_csv(&points, &args.csv.join("points.csv"))?;
    eprintln!(
        "facegear: exported {rows_s} summary rows to {} and {rows_p} points rows to {}",
        args.csv.join("summary.csv").display(),
        args.csv.join("points.csv").display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The committed-looking Parquet parts of a table directory (temp files start with `.`),
/// sorted by name.
fn parts(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let p = e?.path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if !name.starts_with('.') && name.ends_with(".parquet") {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}

/// Writes all rows of `parts` to `out` (header from the first part); returns the row count.
fn write_csv(parts: &[PathBuf], out: &Path) -> anyhow::Result<u64> {
    let mut w =
        BufWriter::new(File::create(out).with_context(|| format!("creating {}", out.display()))?);
    let mut header: Option<Vec<String>> = None;
    let mut rows = 0u64;
    for path in parts {
        let file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
        let builder = ParquetRecordBatchReaderBuilder::try_new(file)
            .with_context(|| format!("reading {}", path.display()))?;
        let names: Vec<String> =
            builder.schema().fields().iter().map(|f| f.name().clone()).collect();
        match &header {
            None => {
                writeln!(w, "{}", names.iter().map(|n| field(n)).collect::<Vec<_>>().join(","))?;
                header = Some(names);
            }
            Some(h) if *h != names => {
                bail!("{}: columns {names:?} differ from the first part's {h:?}", path.display())
            }
            Some(_) => {}
        }
        for batch in builder.build()? {
            let batch = batch.with_context(|| format!("decoding {}", path.display()))?;
            rows += write_batch(&mut w, &batch, path)?;
        }
    }
    if header.is_none() {
        writeln!(w)?;
    }
    w.flush()?;
    Ok(rows)
}

fn write_batch(w: &mut impl Write, batch: &RecordBatch, path: &Path) -> anyhow::Result<u64> {
    let cols = batch.columns();
    let mut line = String::new();
    for i in 0..batch.num_rows() {
        line.clear();
        for (c, col) in cols.iter().enumerate() {
            if c > 0 {
                line.push(',');
            }
            if col.is_null(i) {
                continue;
            }
            match col.data_type() {
                DataType::Float64 => {
                    let x = col.as_primitive::<Float64Type>().value(i);
                    if x.is_finite() {
                        line.push_str(&x.to_string());
                    } else {
                        line.push_str(&format!("{x}"));
                    }
                }
                DataType::UInt64 => {
                    line.push_str(&col.as_primitive::<UInt64Type>().value(i).to_string())
                }
                DataType::UInt32 => {
                    line.push_str(&col.as_primitive::<UInt32Type>().value(i).to_string())
                }
                DataType::Int64 => {
                    line.push_str(&col.as_primitive::<Int64Type>().value(i).to_string())
                }
                DataType::Boolean => {
                    line.push_str(if col.as_boolean().value(i) { "true" } else { "false" })
                }
                DataType::Utf8 => line.push_str(&field(col.as_string::<i32>().value(i))),
                other => bail!(
                    "{}: column {c} has type {other}, which export does not know",
                    path.display()
                ),
            }
        }
        writeln!(w, "{line}")?;
    }
    Ok(batch.num_rows() as u64)
}

/// A CSV field: quoted (quotes doubled) when it holds a comma, a quote or a line break.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn csv_fields_are_quoted_when_needed() {
        assert_eq!(super::field("ok"), "ok");
        assert_eq!(super::field("a,b"), "\"a,b\"");
        assert_eq!(super::field("say \"hi\""), "\"say \"\"hi\"\"\"");
    }
}
