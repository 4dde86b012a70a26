//! The branches table of a continuation (CONTRACT.md "Continuation"): one row per branch point,
//! `DIR/branches/*.parquet`.

use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt32Array};
use arrow_schema::{DataType, Field, Schema};
use facegear_core::continuation::Branch;
use facegear_core::model::STATE_NAMES;

/// One branch point.
#[derive(Debug, Clone, PartialEq)]
pub struct BranchRow {
    /// Branch id (unique within the file's family).
    pub branch: u32,
    /// The branch it was switched from.
    pub parent: Option<u32>,
    /// Index along the branch.
    pub point: u32,
    /// ω_h.
    pub omega: f64,
    /// Half backlash.
    pub backlash: f64,
    /// Period in forcing periods.
    pub period: u32,
    /// Every multiplier inside the unit circle.
    pub stable: bool,
    /// Critical multiplier (largest modulus).
    pub mu_re: f64,
    /// Its imaginary part.
    pub mu_im: f64,
    /// Its modulus.
    pub mu_abs: f64,
    /// Special point, if any.
    pub label: Option<String>,
    /// λ extremes and RMS over the orbit.
    pub lam_min: f64,
    /// Largest λ.
    pub lam_max: f64,
    /// RMS of λ.
    pub lam_rms: f64,
    /// Peak to peak.
    pub lam_pp: f64,
    /// The section state.
    pub state: [f64; 12],
    /// Why the branch ends here / the locator's bracket (nullable).
    pub message: Option<String>,
}

/// The rows of a family of branches at one backlash value.
pub fn rows_of(branches: &[Branch<12>], backlash: f64) -> Vec<BranchRow> {
    let mut rows = Vec::new();
    for b in branches {
        for (i, p) in b.points.iter().enumerate() {
            let mu = p.critical();
            let o = p.orbit;
            let mut state = [0.0; 12];
            state.copy_from_slice(p.x.as_slice());
            rows.push(BranchRow {
                branch: b.id,
                parent: b.parent,
                point: i as u32,
                omega: p.p,
                backlash,
                period: b.period,
                stable: p.stable,
                mu_re: mu.re,
                mu_im: mu.im,
                mu_abs: mu.norm(),
                label: p.label.map(|l| l.as_str().to_string()),
                lam_min: o.map_or(p.x[5], |o| o.lam_min),
                lam_max: o.map_or(p.x[5], |o| o.lam_max),
                lam_rms: o.map_or(p.x[5].abs(), |o| o.lam_rms),
                lam_pp: o.map_or(0.0, |o| o.lam_pp()),
                state,
                message: p.message.clone(),
            });
        }
    }
    rows
}

/// The Arrow schema of the branches table.
pub fn schema() -> Schema {
    let mut f = vec![
        Field::new("branch", DataType::UInt32, false),
        Field::new("parent", DataType::UInt32, true),
        Field::new("point", DataType::UInt32, false),
        Field::new("omega", DataType::Float64, false),
        Field::new("backlash", DataType::Float64, false),
        Field::new("period", DataType::UInt32, false),
        Field::new("stable", DataType::Boolean, false),
        Field::new("mu_re", DataType::Float64, false),
        Field::new("mu_im", DataType::Float64, false),
        Field::new("mu_abs", DataType::Float64, false),
        Field::new("label", DataType::Utf8, true),
        Field::new("lam_min", DataType::Float64, false),
        Field::new("lam_max", DataType::Float64, false),
        Field::new("lam_rms", DataType::Float64, false),
        Field::new("lam_pp", DataType::Float64, false),
    ];
    for name in STATE_NAMES {
        f.push(Field::new(name, DataType::Float64, false));
    }
    f.push(Field::new("message", DataType::Utf8, true));
    Schema::new(f)
}

/// Writes `rows` to `path` (a temporary file renamed into place: a file that exists is whole).
pub fn write(path: &Path, rows: &[BranchRow]) -> anyhow::Result<()> {
    let schema = Arc::new(schema());
    let f64s = |g: &dyn Fn(&BranchRow) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from(rows.iter().map(g).collect::<Vec<_>>()))
    };
    let mut cols: Vec<ArrayRef> = vec![
        Arc::new(UInt32Array::from(rows.iter().map(|r| r.branch).collect::<Vec<_>>())),
        Arc::new(UInt32Array::from(rows.iter().map(|r| r.parent).collect::<Vec<_>>())),
        Arc::new(UInt32Array::from(rows.iter().map(|r| r.point).collect::<Vec<_>>())),
        f64s(&|r| r.omega),
        f64s(&|r| r.backlash),
        Arc::new(UInt32Array::from(rows.iter().map(|r| r.period).collect::<Vec<_>>())),
        Arc::new(BooleanArray::from(rows.iter().map(|r| r.stable).collect::<Vec<_>>())),
        f64s(&|r| r.mu_re),
        f64s(&|r| r.mu_im),
        f64s(&|r| r.mu_abs),
        Arc::new(StringArray::from(rows.iter().map(|r| r.label.clone()).collect::<Vec<_>>())),
        f64s(&|r| r.lam_min),
        f64s(&|r| r.lam_max),
        f64s(&|r| r.lam_rms),
        f64s(&|r| r.lam_pp),
    ];
    for i in 0..12 {
        cols.push(f64s(&|r| r.state[i]));
    }
    cols.push(Arc::new(StringArray::from(
        rows.iter().map(|r| r.message.clone()).collect::<Vec<_>>(),
    )));
    let batch = RecordBatch::try_new(schema.clone(), cols)?;
    let tmp = path.with_extension("parquet.tmp");
    let file = std::fs::File::create(&tmp)?;
    let mut w = parquet::arrow::ArrowWriter::try_new(file, schema, None)?;
    w.write(&batch)?;
    let file = w.into_inner()?;
    file.sync_all()?;
    std::fs::rename(&tmp, path)?;
    Ok(())
}
