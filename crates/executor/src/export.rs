//! `facegear export DIR --csv OUT`: every table a dataset holds as a CSV file in OUT, for
//! MATLAB and spreadsheet users. A sweep: `summary.csv`, `points.csv`, and, when the dataset has
//! them, `bifurcations.csv`, `attractors.csv` and `attractor_tracks.csv`; a continuation:
//! `branches.csv` (every family) and `two_parameter.csv`; a basins run: `basins.csv` and
//! `attractors.csv`.
//!
//! Every column of the Parquet files is written, in schema order, with a header row; a null is
//! an empty field, numbers use Rust's shortest round-trip form, strings are quoted when they
//! hold a comma, a quote or a line break. Only committed parts are exported (a points or side
//! part counts when its summary part exists; the parts of the pass over grid neighbours when
//! they exist), in part-name order.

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
use crate::dataset::attractors::ATTRACTORS_DIR;
use crate::dataset::bifurcations::{BIFURCATIONS_DIR, PASS_PREFIX};
use crate::dataset::{self, POINTS_DIR, SUMMARY_DIR};
use crate::failure::bad_input;

/// One CSV file to write: its name in OUT and the Parquet files whose rows it holds.
type Export = (&'static str, Vec<PathBuf>);

/// Runs the command.
pub fn run(args: &ExportArgs) -> anyhow::Result<ExitCode> {
    let tables = tables_of(&args.dir)?;
    std::fs::create_dir_all(&args.csv)
        .with_context(|| format!("creating {}", args.csv.display()))?;
    for (name, files) in &tables {
        let out = args.csv.join(name);
        let rows = write_csv(files, &out)?;
        eprintln!("facegear: exported {rows} rows to {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// The tables of the dataset in `dir`, by kind (exit 2 when it is none, or a basins run that
/// has not finished: its tables are written at the end).
fn tables_of(dir: &Path) -> anyhow::Result<Vec<Export>> {
    let manifest = dataset::read_manifest(dir).ok();
    let format = manifest.as_ref().and_then(|m| m["format"].as_str()).unwrap_or("");
    if crate::branch_plot::is_continuation(dir) {
        let families: Vec<PathBuf> = dataset::branches::family_files(dir)?.into_values().collect();
        let mut out = vec![("branches.csv", families)];
        let curves = dir.join(dataset::curves::CURVES_FILE);
        if curves.is_file() {
            out.push(("two_parameter.csv", vec![curves]));
        }
        return Ok(out);
    }
    if format == dataset::BASINS_FORMAT {
        use dataset::basins::{ATTRACTORS_FILE, BASINS_FILE};
        if !dir.join(BASINS_FILE).is_file() {
            let m = manifest.unwrap_or_default();
            let (k, n) = (m["shard"]["index"].as_u64(), m["shard"]["count"].as_u64());
            let (k, n) = (k.unwrap_or(0) as u32, n.unwrap_or(1) as u32);
            let next = if n > 1 {
                "`facegear merge` the shards and export the merged run".to_string()
            } else {
                format!("resume it with `{}`", crate::output::resume_command(&m, dir, k, n))
            };
            bad_input!(
                "{}: the basins run has not written {BASINS_FILE} yet (its tables are written when every chunk is done): {next}",
                dir.display()
            );
        }
        return Ok(vec![
            ("basins.csv", vec![dir.join(BASINS_FILE)]),
            ("attractors.csv", vec![dir.join(ATTRACTORS_FILE)]),
        ]);
    }
    let summary_dir = dir.join(SUMMARY_DIR);
    if !summary_dir.is_dir() {
        bad_input!("{}: not a facegear dataset (no {SUMMARY_DIR}/ directory)", dir.display());
    }
    let summary = parts(&summary_dir)?;
    let names: Vec<_> =
        summary.iter().filter_map(|p| p.file_name().map(|n| n.to_owned())).collect();
    let committed = |sub: &str, also: &dyn Fn(&str) -> bool| -> Vec<PathBuf> {
        parts(&dir.join(sub))
            .unwrap_or_default()
            .into_iter()
            .filter(|p| {
                p.file_name()
                    .is_some_and(|n| names.iter().any(|m| m == n) || n.to_str().is_some_and(also))
            })
            .collect()
    };
    let points = committed(POINTS_DIR, &|_| false);
    let mut out = vec![("summary.csv", summary), ("points.csv", points)];
    let sides = [
        ("bifurcations.csv", committed(BIFURCATIONS_DIR, &|n| n.starts_with(PASS_PREFIX))),
        ("attractors.csv", committed(ATTRACTORS_DIR, &|_| false)),
    ];
    out.extend(sides.into_iter().filter(|(_, files)| !files.is_empty()));
    let tracks = dir.join(dataset::tracks::TRACKS_FILE);
    if tracks.is_file() {
        out.push(("attractor_tracks.csv", vec![tracks]));
    }
    Ok(out)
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
