//! A dataset's committed tables read column by column, by name, for the figures and the
//! report: a column that an older (or newer) dataset lacks is simply absent, so figures of
//! old datasets still draw and new columns are used when present. NaN reads as missing.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::Path;

use anyhow::Context;
use arrow_array::cast::AsArray;
use arrow_array::types::{Float32Type, Float64Type, Int32Type, Int64Type, UInt32Type, UInt64Type};
use arrow_array::Array;
use arrow_schema::DataType;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

/// One column's values (missing values are `None`).
#[derive(Debug, Clone)]
pub enum Column {
    /// Any numeric column, as f64.
    Num(Vec<Option<f64>>),
    /// A text column.
    Text(Vec<Option<String>>),
    /// A boolean column.
    Bool(Vec<Option<bool>>),
}

/// A table: columns by name, all of one length.
#[derive(Debug, Clone, Default)]
pub struct Table {
    /// Column names in file order.
    pub names: Vec<String>,
    columns: BTreeMap<String, Column>,
    /// Row count.
    pub rows: usize,
}

impl Table {
    /// The numeric column `name`.
    pub fn num(&self, name: &str) -> Option<&[Option<f64>]> {
        match self.columns.get(name)? {
            Column::Num(v) => Some(v),
            _ => None,
        }
    }

    /// The text column `name`.
    pub fn text(&self, name: &str) -> Option<&[Option<String>]> {
        match self.columns.get(name)? {
            Column::Text(v) => Some(v),
            _ => None,
        }
    }

    /// The boolean column `name`.
    pub fn bool(&self, name: &str) -> Option<&[Option<bool>]> {
        match self.columns.get(name)? {
            Column::Bool(v) => Some(v),
            _ => None,
        }
    }

    /// Row `i` of column `name` as display text ("" when missing or absent).
    pub fn cell(&self, name: &str, i: usize) -> String {
        match self.columns.get(name) {
            Some(Column::Num(v)) => {
                v[i].map(|x| super::figures::format_sig(x, 6)).unwrap_or_default()
            }
            Some(Column::Text(v)) => v[i].clone().unwrap_or_default(),
            Some(Column::Bool(v)) => v[i].map(|b| b.to_string()).unwrap_or_default(),
            None => String::new(),
        }
    }

    fn append(&mut self, name: &str, col: Column) {
        if !self.columns.contains_key(name) {
            self.names.push(name.to_string());
        }
        match (self.columns.get_mut(name), col) {
            (Some(Column::Num(a)), Column::Num(b)) => a.extend(b),
            (Some(Column::Text(a)), Column::Text(b)) => a.extend(b),
            (Some(Column::Bool(a)), Column::Bool(b)) => a.extend(b),
            (None, c) => {
                self.columns.insert(name.to_string(), c);
            }
            // A column whose type changed between parts: keep the first part's type.
            _ => {}
        }
    }
}

fn column_of(a: &dyn Array) -> Option<Column> {
    let n = a.len();
    let nums = |f: &dyn Fn(usize) -> f64| -> Column {
        Column::Num(
            (0..n)
                .map(|i| if a.is_null(i) { None } else { Some(f(i)).filter(|v| !v.is_nan()) })
                .collect(),
        )
    };
    Some(match a.data_type() {
        DataType::Float64 => nums(&|i| a.as_primitive::<Float64Type>().value(i)),
        DataType::Float32 => nums(&|i| f64::from(a.as_primitive::<Float32Type>().value(i))),
        DataType::UInt64 => nums(&|i| a.as_primitive::<UInt64Type>().value(i) as f64),
        DataType::UInt32 => nums(&|i| f64::from(a.as_primitive::<UInt32Type>().value(i))),
        DataType::Int64 => nums(&|i| a.as_primitive::<Int64Type>().value(i) as f64),
        DataType::Int32 => nums(&|i| f64::from(a.as_primitive::<Int32Type>().value(i))),
        DataType::Utf8 => {
            let s = a.as_string::<i32>();
            Column::Text((0..n).map(|i| (!s.is_null(i)).then(|| s.value(i).to_string())).collect())
        }
        DataType::LargeUtf8 => {
            let s = a.as_string::<i64>();
            Column::Text((0..n).map(|i| (!s.is_null(i)).then(|| s.value(i).to_string())).collect())
        }
        DataType::Boolean => {
            let b = a.as_boolean();
            Column::Bool((0..n).map(|i| (!b.is_null(i)).then(|| b.value(i))).collect())
        }
        _ => return None,
    })
}

/// The committed part files of `dir/sub` (`part-*.parquet`, sorted).
pub fn part_files(dir: &Path, sub: &str) -> anyhow::Result<Vec<String>> {
    let path = dir.join(sub);
    let entries = match std::fs::read_dir(&path) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("listing {}", path.display())),
    };
    let mut names: Vec<String> = entries
        .filter_map(|e| e.ok()?.file_name().to_str().map(str::to_string))
        .filter(|n| n.starts_with("part-") && n.ends_with(".parquet"))
        .collect();
    names.sort();
    Ok(names)
}

/// Reads the files `names` of `dir/sub` into one table; `keep` selects the columns (all when
/// `None`). Unsupported column types are skipped.
pub fn read_parts(
    dir: &Path,
    sub: &str,
    names: &[String],
    keep: Option<&[&str]>,
) -> anyhow::Result<Table> {
    let mut t = Table::default();
    for name in names {
        let path = dir.join(sub).join(name);
        let file = File::open(&path).with_context(|| format!("opening {}", path.display()))?;
        let reader = ParquetRecordBatchReaderBuilder::try_new(file)
            .and_then(|b| b.build())
            .with_context(|| format!("reading {}", path.display()))?;
        for batch in reader {
            let batch = batch.with_context(|| format!("decoding {}", path.display()))?;
            let schema = batch.schema();
            for (f, a) in schema.fields().iter().zip(batch.columns()) {
                if keep.is_some_and(|k| !k.contains(&f.name().as_str())) {
                    continue;
                }
                if let Some(c) = column_of(a.as_ref()) {
                    t.append(f.name(), c);
                }
            }
            t.rows += batch.num_rows();
        }
    }
    Ok(t)
}

/// The committed summary table of a dataset.
pub fn read_summary(dir: &Path) -> anyhow::Result<Table> {
    let names = part_files(dir, "summary")?;
    read_parts(dir, "summary", &names, None)
}
