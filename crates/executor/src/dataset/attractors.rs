//! The coexisting-attractor table, `DIR/attractors/part-<prefix>-<seq>.parquet`
//! (docs/reference/datasets.md "Attractors"): one row per distinct attractor of a job of a
//! multi-start sweep (`[analysis] initial_states > 1`), a side part ([`super::side`]) of the
//! summary part holding the job. Attractor 0 is the one the job's summary row describes.

use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray, UInt32Array, UInt64Array};
use arrow_schema::{DataType, Schema, SchemaRef};

use super::schema::described_field;
use super::DatasetError;

pub use super::side::ATTRACTORS_DIR;

/// One distinct attractor of one job: one row of `attractors/*.parquet`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AttractorRow {
    pub job_id: u64,
    /// Index within the job, in the order found (0: the usual start's).
    pub attractor: u32,
    pub omega: f64,
    pub backlash: f64,
    pub direction: String,
    pub class: String,
    pub period: u32,
    pub lle: Option<f64>,
    pub contact: String,
    pub basin_fraction: f64,
    pub starts: u32,
    pub lam_min: Option<f64>,
    pub lam_max: Option<f64>,
    pub lam_rms: Option<f64>,
    /// The state ([`facegear_core::model::STATE_NAMES`] order) of its first recorded section
    /// point.
    pub section: Vec<f64>,
}

super::attractor_columns::attractor_columns_of!(AttractorRow);

/// Column name, type, nullable, unit, meaning of this table's leading columns (schema, writer,
/// reader). The shared attractor columns follow ([`super::attractor_columns`]), then the
/// section state, one `s_<state>` column per model state.
const COLUMNS: &[(&str, DataType, bool, &str, &str)] = &[
    ("job_id", DataType::UInt64, false, "", "job id (the summary row's)"),
    (
        "attractor",
        DataType::UInt32,
        false,
        "",
        "attractor index within the job, in the order found; 0 is the summary row's",
    ),
    ("omega", DataType::Float64, false, "1", "dimensionless mesh frequency omega_h"),
    ("backlash", DataType::Float64, false, "1", "dimensionless half backlash b"),
    ("direction", DataType::Utf8, false, "", "sweep direction: independent | up | down"),
];

fn section_column(state: &str) -> String {
    format!("s_{state}")
}

/// The Arrow schema of the table, each field with its `description` and `unit` metadata.
pub fn attractors_schema() -> SchemaRef {
    let mut fields: Vec<_> = COLUMNS
        .iter()
        .map(|(name, ty, null, unit, desc)| described_field(name, ty.clone(), *null, unit, desc))
        .collect();
    fields.extend(super::attractor_columns::shared_fields());
    fields.extend(facegear_core::model::STATE_NAMES.iter().map(|s| {
        described_field(
            &section_column(s),
            DataType::Float64,
            true,
            "1",
            &format!("state {s} at the attractor's first recorded section point"),
        )
    }));
    Arc::new(Schema::new(fields))
}

fn to_batch(rows: &[AttractorRow]) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let s = |f: fn(&AttractorRow) -> &str| -> ArrayRef {
        Arc::new(StringArray::from_iter_values(rows.iter().map(f)))
    };
    let f = |g: fn(&AttractorRow) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(rows.iter().map(g)))
    };
    let u = |g: fn(&AttractorRow) -> u32| -> ArrayRef {
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(g)))
    };
    let mut columns = vec![
        Arc::new(UInt64Array::from_iter_values(rows.iter().map(|r| r.job_id))) as ArrayRef,
        u(|r| r.attractor),
        f(|r| r.omega),
        f(|r| r.backlash),
        s(|r| &r.direction),
    ];
    columns.extend(super::attractor_columns::shared_arrays(rows));
    for i in 0..facegear_core::model::STATE_NAMES.len() {
        columns.push(Arc::new(
            rows.iter()
                .map(|r| r.section.get(i).copied().filter(|v| v.is_finite()))
                .collect::<Float64Array>(),
        ));
    }
    RecordBatch::try_new(attractors_schema(), columns)
}

/// Writes `rows` as `dir/attractors/<name>` (a side part); nothing for no rows.
pub fn write_part(
    dir: &Path,
    name: &str,
    prefix: &str,
    rows: &[AttractorRow],
) -> Result<(), DatasetError> {
    if rows.is_empty() {
        return Ok(());
    }
    let batch = to_batch(rows).map_err(|e| {
        DatasetError::arrow("build attractors batch for", dir.join(ATTRACTORS_DIR).join(name), e)
    })?;
    super::side::write_part(dir, ATTRACTORS_DIR, name, prefix, &batch)
}

/// Every row of the committed attractor parts, sorted by job id and attractor.
pub fn read_attractors(dir: &Path) -> Result<Vec<AttractorRow>, DatasetError> {
    let mut rows = Vec::new();
    super::side::read_committed(dir, ATTRACTORS_DIR, |batch| read_batch(batch, &mut rows))?;
    rows.sort_by_key(|r| (r.job_id, r.attractor));
    Ok(rows)
}

fn read_batch(batch: &RecordBatch, rows: &mut Vec<AttractorRow>) -> Result<(), String> {
    let c = super::side::Columns(batch);
    let (text, real, u32s) = (|n: &str| c.text(n), |n: &str| c.real(n), |n: &str| c.u32s(n));
    let job = c.u64s("job_id")?;
    let (attractor, period, starts) = (u32s("attractor")?, u32s("period")?, u32s("starts")?);
    let (direction, class, contact) = (text("direction")?, text("class")?, text("contact")?);
    let (omega, backlash, lle, fraction) =
        (real("omega")?, real("backlash")?, real("lle")?, real("basin_fraction")?);
    let (lam_min, lam_max, lam_rms) = (real("lam_min")?, real("lam_max")?, real("lam_rms")?);
    let section: Vec<Vec<Option<f64>>> = facegear_core::model::STATE_NAMES
        .iter()
        .map(|s| real(&section_column(s)))
        .collect::<Result<_, _>>()?;
    for i in 0..batch.num_rows() {
        rows.push(AttractorRow {
            job_id: job[i],
            attractor: attractor[i],
            omega: omega[i].unwrap_or(f64::NAN),
            backlash: backlash[i].unwrap_or(f64::NAN),
            direction: direction[i].clone(),
            class: class[i].clone(),
            period: period[i],
            lle: lle[i],
            contact: contact[i].clone(),
            basin_fraction: fraction[i].unwrap_or(f64::NAN),
            starts: starts[i],
            lam_min: lam_min[i],
            lam_max: lam_max[i],
            lam_rms: lam_rms[i],
            section: section.iter().map(|c| c[i].unwrap_or(f64::NAN)).collect(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::SUMMARY_DIR;

    #[test]
    fn rows_round_trip_and_only_committed_parts_are_read() {
        let dir = std::env::temp_dir().join(format!("facegear-attr-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join(SUMMARY_DIR)).unwrap();
        let row = AttractorRow {
            job_id: 7,
            attractor: 1,
            omega: 1.26,
            backlash: 2.893,
            direction: "up".into(),
            class: "period-2".into(),
            period: 2,
            lle: Some(-0.01),
            contact: "single-sided".into(),
            basin_fraction: 0.25,
            starts: 4,
            lam_min: Some(0.5),
            lam_max: Some(5.0),
            lam_rms: None,
            section: (0..12).map(f64::from).collect(),
        };
        write_part(&dir, "part-a-000000.parquet", "a", std::slice::from_ref(&row)).unwrap();
        write_part(&dir, "part-a-000001.parquet", "a", std::slice::from_ref(&row)).unwrap();
        std::fs::write(dir.join(SUMMARY_DIR).join("part-a-000000.parquet"), b"x").unwrap();
        assert_eq!(read_attractors(&dir).unwrap(), vec![row]);
        assert_eq!(super::super::side::remove_orphans(&dir, "a").unwrap(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
