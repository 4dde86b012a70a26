//! The located-bifurcation table, `DIR/bifurcations/part-<prefix>-<seq>.parquet`
//! (docs/reference/datasets.md "Bifurcations").
//!
//! A bifurcation part is a side part ([`super::side`]): the rows located in the units of the
//! summary part of the same name, committed, repaired and merged with it.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray, UInt32Array, UInt64Array};
use arrow_schema::{DataType, Schema, SchemaRef};

use super::schema::{axis_field, axis_names_of, described_field};
use super::DatasetError;

pub use super::side::BIFURCATIONS_DIR;

/// File-name prefix of the parts of the pass over grid neighbours
/// (`bifurcations/pass-<k:06>.parquet`): written once the whole grid is committed, each
/// committed by its atomic rename (no summary part of its own).
pub const PASS_PREFIX: &str = "pass-";

/// One located change between neighbouring jobs: one row of `bifurcations/*.parquet`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BifurcationRow {
    /// The axis it was located on (`omega`, `backlash`).
    pub axis: String,
    /// The located point.
    pub omega: f64,
    pub backlash: f64,
    /// The chain's direction (`up`, `down`, `independent`).
    pub direction: String,
    /// `period-doubling`, `fold`, …
    pub kind: String,
    /// Class and period at the from-end and the to-end of the final bracket.
    pub from_class: String,
    pub to_class: String,
    pub from_period: u32,
    pub to_period: u32,
    /// The type's critical multiplier at the located point (≈ −1 at a period doubling, ≈ +1
    /// at a fold, the pair on the circle at a Neimark–Sacker point; null for other types and
    /// when none was computed).
    pub mu_re: Option<f64>,
    pub mu_im: Option<f64>,
    /// The largest-modulus multiplier of the response at the from-end of the final bracket.
    pub mu_max_re: Option<f64>,
    pub mu_max_im: Option<f64>,
    /// The final bracket on the axis (ascending).
    pub lo: f64,
    pub hi: f64,
    /// The grid neighbours at the lower and the higher end of the axis.
    pub job_lo: u64,
    pub job_hi: u64,
    /// The grid neighbours the chain goes from (its predecessor) and to.
    pub job_from: u64,
    pub job_to: u64,
    /// Trial jobs the location took.
    pub trials: u32,
    /// The values of the grid's other swept keys at the located point (`rpm`, `zeta_m`, …:
    /// the summary's axis columns), as trailing columns named by the key.
    pub axes: Vec<(String, f64)>,
}

impl BifurcationRow {
    /// Located to `locate_tol`: trials ran and narrowed the bracket (the locator types a row
    /// whose trials did not `unresolved`, and one no trial was spent on keeps `trials = 0`: a
    /// grid-bracketed candidate). The one definition the manifest and the figures use.
    pub fn is_located(&self) -> bool {
        self.trials > 0 && self.kind != "unresolved"
    }
}

/// Column name, type, nullable, unit, meaning: the one list (schema, writer, reader).
const COLUMNS: &[(&str, DataType, bool, &str, &str)] = &[
    ("axis", DataType::Utf8, false, "", "the swept key the change was located on: omega | backlash"),
    ("omega", DataType::Float64, false, "1", "dimensionless mesh frequency omega_h of the located point"),
    ("backlash", DataType::Float64, false, "1", "dimensionless half backlash b of the located point"),
    ("direction", DataType::Utf8, false, "", "sweep direction of the chain: independent | up | down"),
    ("type", DataType::Utf8, false, "", "period-doubling | fold | neimark-sacker | grazing | chaos-onset | chaos-end | jump | unresolved"),
    ("from_class", DataType::Utf8, false, "", "class at the from-end of the final bracket (the chain predecessor's side)"),
    ("to_class", DataType::Utf8, false, "", "class at the to-end of the final bracket"),
    ("from_period", DataType::UInt32, false, "forcing periods", "period at the from-end, 0 when not periodic"),
    ("to_period", DataType::UInt32, false, "forcing periods", "period at the to-end, 0 when not periodic"),
    ("mu_re", DataType::Float64, true, "1", "the type's critical Floquet multiplier at the located point, real part: about -1 at a period doubling, +1 at a fold, on the unit circle at a Neimark-Sacker point; null for other types"),
    ("mu_im", DataType::Float64, true, "1", "the type's critical Floquet multiplier at the located point, imaginary part"),
    ("mu_max_re", DataType::Float64, true, "1", "largest-modulus Floquet multiplier of the response at the from-end of the final bracket, real part"),
    ("mu_max_im", DataType::Float64, true, "1", "largest-modulus Floquet multiplier of the response at the from-end of the final bracket, imaginary part"),
    ("lo", DataType::Float64, false, "1", "lower end of the final bracket on the axis"),
    ("hi", DataType::Float64, false, "1", "upper end of the final bracket on the axis"),
    ("job_lo", DataType::UInt64, false, "", "job id of the grid neighbour at the lower end of the axis"),
    ("job_hi", DataType::UInt64, false, "", "job id of the grid neighbour at the upper end of the axis"),
    ("job_from", DataType::UInt64, false, "", "job id of the grid neighbour the chain comes from (its predecessor; for a down chain the upper one)"),
    ("job_to", DataType::UInt64, false, "", "job id of the grid neighbour the chain goes to"),
    ("trials", DataType::UInt32, false, "", "trial jobs run to locate it"),
];

/// The Arrow schema of the table, each field with its `description` and `unit` metadata, and
/// one trailing axis column per name of `axis_names` (the grid's other swept keys).
pub fn bifurcations_schema(axis_names: &[String]) -> SchemaRef {
    let fixed = COLUMNS
        .iter()
        .map(|(name, ty, null, unit, desc)| described_field(name, ty.clone(), *null, unit, desc));
    Arc::new(Schema::new(fixed.chain(axis_names.iter().map(|n| axis_field(n))).collect::<Vec<_>>()))
}

fn to_batch(rows: &[BifurcationRow]) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let s = |f: fn(&BifurcationRow) -> &str| -> ArrayRef {
        Arc::new(StringArray::from_iter_values(rows.iter().map(f)))
    };
    let f = |g: fn(&BifurcationRow) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(rows.iter().map(g)))
    };
    let o = |g: fn(&BifurcationRow) -> Option<f64>| -> ArrayRef {
        Arc::new(rows.iter().map(|r| g(r).filter(|v| !v.is_nan())).collect::<Float64Array>())
    };
    let u = |g: fn(&BifurcationRow) -> u32| -> ArrayRef {
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(g)))
    };
    let j = |g: fn(&BifurcationRow) -> u64| -> ArrayRef {
        Arc::new(UInt64Array::from_iter_values(rows.iter().map(g)))
    };
    let names: Vec<String> = rows[0].axes.iter().map(|(n, _)| n.clone()).collect();
    let mut columns = vec![
        s(|r| &r.axis),
        f(|r| r.omega),
        f(|r| r.backlash),
        s(|r| &r.direction),
        s(|r| &r.kind),
        s(|r| &r.from_class),
        s(|r| &r.to_class),
        u(|r| r.from_period),
        u(|r| r.to_period),
        o(|r| r.mu_re),
        o(|r| r.mu_im),
        o(|r| r.mu_max_re),
        o(|r| r.mu_max_im),
        f(|r| r.lo),
        f(|r| r.hi),
        j(|r| r.job_lo),
        j(|r| r.job_hi),
        j(|r| r.job_from),
        j(|r| r.job_to),
        u(|r| r.trials),
    ];
    for (i, name) in names.iter().enumerate() {
        let value = |r: &BifurcationRow| r.axes.get(i).filter(|a| &a.0 == name).map(|a| a.1);
        let values: Option<Vec<f64>> = rows.iter().map(value).collect();
        let values = values.ok_or_else(|| {
            arrow_schema::ArrowError::InvalidArgumentError(format!(
                "bifurcation rows with different axis columns ({name})"
            ))
        })?;
        columns.push(Arc::new(Float64Array::from(values)));
    }
    RecordBatch::try_new(bifurcations_schema(&names), columns)
}

/// Writes `rows` as `dir/bifurcations/<name>` (a side part, [`super::side`]); nothing for no
/// rows.
pub fn write_part(
    dir: &Path,
    name: &str,
    prefix: &str,
    rows: &[BifurcationRow],
) -> Result<(), DatasetError> {
    if rows.is_empty() {
        return Ok(());
    }
    let batch = to_batch(rows).map_err(|e| {
        DatasetError::arrow(
            "build bifurcations batch for",
            dir.join(BIFURCATIONS_DIR).join(name),
            e,
        )
    })?;
    super::side::write_part(dir, BIFURCATIONS_DIR, name, prefix, &batch)
}

/// Every row of the committed bifurcation parts (those with a summary part, and the parts of
/// the pass over grid neighbours), sorted by axis, direction, the from-job and the located
/// point: the table's canonical order.
pub fn read_bifurcations(dir: &Path) -> Result<Vec<BifurcationRow>, DatasetError> {
    let mut rows = Vec::new();
    super::side::read_committed(dir, BIFURCATIONS_DIR, |batch| read_batch(batch, &mut rows))?;
    for name in super::side::part_names(dir, BIFURCATIONS_DIR)? {
        if name.starts_with(PASS_PREFIX) {
            let path = dir.join(BIFURCATIONS_DIR).join(&name);
            super::side::read_part(&path, |batch| read_batch(batch, &mut rows))?;
        }
    }
    rows.sort_by(|a, b| {
        (&a.axis, &a.direction, a.job_from, a.job_to)
            .cmp(&(&b.axis, &b.direction, b.job_from, b.job_to))
            .then(a.omega.total_cmp(&b.omega))
            .then(a.backlash.total_cmp(&b.backlash))
    });
    Ok(rows)
}

fn read_batch(batch: &RecordBatch, rows: &mut Vec<BifurcationRow>) -> Result<(), String> {
    let c = super::side::Columns(batch);
    let (text, real, u32s, u64s) =
        (|n: &str| c.text(n), |n: &str| c.real(n), |n: &str| c.u32s(n), |n: &str| c.u64s(n));
    let (axis, direction, kind) = (text("axis")?, text("direction")?, text("type")?);
    let (from_class, to_class) = (text("from_class")?, text("to_class")?);
    let (from_period, to_period, trials) =
        (u32s("from_period")?, u32s("to_period")?, u32s("trials")?);
    let (omega, backlash, lo, hi) = (real("omega")?, real("backlash")?, real("lo")?, real("hi")?);
    let (mu_re, mu_im) = (real("mu_re")?, real("mu_im")?);
    let (job_lo, job_hi) = (u64s("job_lo")?, u64s("job_hi")?);
    // Tables written before `job_from`, `job_to` and `mu_max_*`: `job_lo`/`job_hi` were the
    // from- and to-neighbours then, and the multiplier columns the largest-modulus one.
    let new = batch.column_by_name("job_from").is_some();
    let (job_from, job_to) =
        if new { (u64s("job_from")?, u64s("job_to")?) } else { (job_lo.clone(), job_hi.clone()) };
    let none = vec![None; batch.num_rows()];
    let (mu_max_re, mu_max_im) =
        if new { (real("mu_max_re")?, real("mu_max_im")?) } else { (none.clone(), none) };
    let names = axis_names_of(&batch.schema());
    let axes: Vec<Vec<Option<f64>>> = names.iter().map(|n| real(n)).collect::<Result<_, _>>()?;
    for i in 0..batch.num_rows() {
        let (from, to) = (job_from[i], job_to[i]);
        let (lo_id, hi_id) =
            if new { (job_lo[i], job_hi[i]) } else { (from.min(to), from.max(to)) };
        rows.push(BifurcationRow {
            axis: axis[i].clone(),
            omega: omega[i].unwrap_or(f64::NAN),
            backlash: backlash[i].unwrap_or(f64::NAN),
            direction: direction[i].clone(),
            kind: kind[i].clone(),
            from_class: from_class[i].clone(),
            to_class: to_class[i].clone(),
            from_period: from_period[i],
            to_period: to_period[i],
            mu_re: mu_re[i],
            mu_im: mu_im[i],
            mu_max_re: mu_max_re[i],
            mu_max_im: mu_max_im[i],
            lo: lo[i].unwrap_or(f64::NAN),
            hi: hi[i].unwrap_or(f64::NAN),
            job_lo: lo_id,
            job_hi: hi_id,
            job_from: from,
            job_to: to,
            trials: trials[i],
            axes: names
                .iter()
                .zip(&axes)
                .map(|(n, v)| (n.clone(), v[i].unwrap_or(f64::NAN)))
                .collect(),
        });
    }
    Ok(())
}

/// Rows per type, every type of `types` listed (zero when absent).
pub fn counts_by_type(rows: &[BifurcationRow], types: &[&str]) -> BTreeMap<String, u64> {
    let mut m: BTreeMap<String, u64> = types.iter().map(|t| (t.to_string(), 0)).collect();
    for r in rows {
        *m.entry(r.kind.clone()).or_default() += 1;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::SUMMARY_DIR;

    #[test]
    fn rows_round_trip_and_orphans_are_removed() {
        let dir = std::env::temp_dir().join(format!("facegear-bif-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join(SUMMARY_DIR)).unwrap();
        let row = BifurcationRow {
            axis: "omega".into(),
            omega: 1.16,
            backlash: 2.5,
            direction: "up".into(),
            kind: "period-doubling".into(),
            from_class: "period-1".into(),
            to_class: "period-2".into(),
            from_period: 1,
            to_period: 2,
            mu_re: Some(-0.9999),
            mu_im: None,
            mu_max_re: Some(-0.9999),
            mu_max_im: Some(0.0),
            lo: 1.1599995,
            hi: 1.1600004,
            job_lo: 3,
            job_hi: 4,
            job_from: 4,
            job_to: 3,
            trials: 9,
            axes: vec![("zeta_m".into(), 0.07), ("rpm".into(), 2100.0)],
        };
        write_part(&dir, "part-a-000000.parquet", "a", std::slice::from_ref(&row)).unwrap();
        write_part(&dir, "part-a-000001.parquet", "a", std::slice::from_ref(&row)).unwrap();
        // Only the first has its summary part (the commit point).
        std::fs::write(dir.join(SUMMARY_DIR).join("part-a-000000.parquet"), b"x").unwrap();
        assert_eq!(read_bifurcations(&dir).unwrap(), vec![row.clone()]);
        let (remove_orphans, part_names) =
            (super::super::side::remove_orphans, super::super::side::part_names);
        assert_eq!(remove_orphans(&dir, "b").unwrap(), 0, "another prefix's parts are kept");
        assert_eq!(remove_orphans(&dir, "a").unwrap(), 1);
        assert_eq!(
            part_names(&dir, BIFURCATIONS_DIR).unwrap(),
            vec!["part-a-000000.parquet".to_string()]
        );
        let counts = counts_by_type(&[row], &["fold", "period-doubling"]);
        assert_eq!(counts.get("period-doubling"), Some(&1));
        assert_eq!(counts.get("fold"), Some(&0));
        let schema = bifurcations_schema(&["zeta_m".to_string()]);
        assert!(schema.fields().iter().all(|f| f.metadata().contains_key("description")));
        assert_eq!(axis_names_of(&schema), ["zeta_m"]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
