//! The final-state table, `DIR/final_states/part-<prefix>-<seq>.parquet`: for every job that
//! ended `ok`, the state its run ended in (rounded like the state a chain hands on,
//! `crate::handover`), a side part ([`super::side`]) of the summary part holding the job.
//!
//! It is what locating a change between two jobs that are not consecutive in one chain needs
//! (the trial jobs between neighbouring chains along backlash start from the lower neighbour's
//! final state, and the flip multipliers of both neighbours are computed from theirs): with it
//! in the dataset, that location is a function of the committed rows alone, so it can run once
//! both neighbours are committed, in whichever process sees both (docs/reference/datasets.md
//! "Bifurcations").

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, RecordBatch, UInt64Array};
use arrow_schema::{DataType, Schema, SchemaRef};
use facegear_core::model::{State, STATE_NAMES};

use super::schema::described_field;
use super::DatasetError;

pub use super::side::FINAL_STATES_DIR;

fn state_column(state: &str) -> String {
    format!("s_{state}")
}

/// The Arrow schema: `job_id u64`, then `s_<state> f64` for the 12 model states.
pub fn final_states_schema() -> SchemaRef {
    let mut fields =
        vec![described_field("job_id", DataType::UInt64, false, "", "job id (the summary row's)")];
    fields.extend(STATE_NAMES.iter().map(|s| {
        described_field(
            &state_column(s),
            DataType::Float64,
            false,
            "1",
            &format!(
                "state {s} at the end of the job's run (rounded to 2^-32, the state a chain hands on)"
            ),
        )
    }));
    Arc::new(Schema::new(fields))
}

fn to_batch(rows: &[(u64, State)]) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let mut columns: Vec<ArrayRef> =
        vec![Arc::new(UInt64Array::from_iter_values(rows.iter().map(|r| r.0)))];
    for i in 0..STATE_NAMES.len() {
        columns.push(Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.1[i]))));
    }
    RecordBatch::try_new(final_states_schema(), columns)
}

/// Writes `rows` (job id, final state) as `dir/final_states/<name>` (a side part); nothing for
/// no rows.
pub fn write_part(
    dir: &Path,
    name: &str,
    prefix: &str,
    rows: &[(u64, State)],
) -> Result<(), DatasetError> {
    if rows.is_empty() {
        return Ok(());
    }
    let batch = to_batch(rows).map_err(|e| {
        DatasetError::arrow(
            "build final states batch for",
            dir.join(FINAL_STATES_DIR).join(name),
            e,
        )
    })?;
    super::side::write_part(dir, FINAL_STATES_DIR, name, prefix, &batch)
}

/// The final state of every committed job that has one, by job id.
pub fn read_final_states(dir: &Path) -> Result<HashMap<u64, State>, DatasetError> {
    let mut out = HashMap::new();
    super::side::read_committed(dir, FINAL_STATES_DIR, |batch| {
        let c = super::side::Columns(batch);
        let job = c.u64s("job_id")?;
        let cols: Vec<Vec<Option<f64>>> =
            STATE_NAMES.iter().map(|s| c.real(&state_column(s))).collect::<Result<_, _>>()?;
        for (i, &id) in job.iter().enumerate() {
            let x = State::from_fn(|k, _| cols[k][i].unwrap_or(f64::NAN));
            out.insert(id, x);
        }
        Ok(())
    })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::SUMMARY_DIR;

    #[test]
    fn states_round_trip_to_the_bit_and_only_committed_parts_are_read() {
        let dir = std::env::temp_dir().join(format!("facegear-final-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join(SUMMARY_DIR)).unwrap();
        let x = State::from_fn(|k, _| 0.1 * k as f64 - 1.0 / 3.0);
        write_part(&dir, "part-a-000000.parquet", "a", &[(7, x)]).unwrap();
        write_part(&dir, "part-a-000001.parquet", "a", &[(8, x)]).unwrap();
        std::fs::write(dir.join(SUMMARY_DIR).join("part-a-000000.parquet"), b"x").unwrap();
        let read = read_final_states(&dir).unwrap();
        assert_eq!(read.len(), 1, "the uncommitted part is not read");
        assert!(read[&7].iter().zip(x.iter()).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert_eq!(super::super::side::remove_orphans(&dir, "a").unwrap(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
