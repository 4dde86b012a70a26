//! Attractor tracks of a multi-start dataset, `DIR/attractor_tracks.parquet`
//! (docs/reference/datasets.md "Attractors"): for each row of the attractor table, the id of
//! the attractor across the grid ([`facegear_core::attractors::tracks`]), matched between
//! neighbouring jobs of
//! each line along the chained axis (ω_h unless `[grid] chain` names another).
//!
//! The file is derived: a function of the committed summary and attractor tables and the
//! manifest's chain axis, written whenever a dataset is completed (the sweep's end, a completed
//! `--resume`, `merge`), so that threads, shards and resumes give the same tracks.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, RecordBatch, UInt32Array, UInt64Array};
use arrow_schema::{DataType, Schema, SchemaRef};
use facegear_core::attractors::tracks::{assign_tracks, TrackKind, TrackPoint, TRACK_TOL};

use super::attractors::{read_attractors, AttractorRow};
use super::files::{write_parquet, writer_properties};
use super::schema::described_field;
use super::{DatasetError, SummaryRow};

/// A line of the grid: the direction and the bits of every coordinate but the chained axis.
type LineKey = (String, Vec<u64>);

/// The derived track file, beside the manifest.
pub const TRACKS_FILE: &str = "attractor_tracks.parquet";

/// Column name, type, unit, meaning: the one list (schema, writer, reader).
const COLUMNS: &[(&str, DataType, &str, &str)] = &[
    ("job_id", DataType::UInt64, "", "job id (the summary row's)"),
    ("attractor", DataType::UInt32, "", "attractor index within the job (the attractor table's)"),
    (
        "track",
        DataType::UInt32,
        "",
        "the attractor's id across the grid: equal for the same attractor at neighbouring grid points of one line along the chained axis",
    ),
];

/// The track file's schema.
pub fn tracks_schema() -> SchemaRef {
    Arc::new(Schema::new(
        COLUMNS
            .iter()
            .map(|(n, t, unit, meaning)| described_field(n, t.clone(), false, unit, meaning))
            .collect::<Vec<_>>(),
    ))
}

/// The track of each attractor row (same order): lines are the jobs equal in everything but the
/// chained axis `chain` (direction, backlash and the parameter axes), positions the chained
/// axis's values; the scale of each attractor is the larger of `|b|` and its largest `|λ|`.
pub fn tracks_of(summary: &[SummaryRow], rows: &[AttractorRow], chain: &str) -> Vec<u32> {
    let jobs: HashMap<u64, &SummaryRow> = summary.iter().map(|s| (s.job_id, s)).collect();
    let mut lines: BTreeMap<LineKey, u64> = BTreeMap::new();
    let keys: Vec<Option<(LineKey, f64)>> = rows
        .iter()
        .map(|r| {
            let s = jobs.get(&r.job_id)?;
            let mut coords = Vec::with_capacity(1 + s.axes.len());
            let mut position = None;
            let named = std::iter::once(("omega", s.omega))
                .chain(std::iter::once(("backlash", s.backlash)))
                .chain(s.axes.iter().map(|(k, v)| (k.as_str(), *v)));
            for (k, v) in named {
                if k == chain {
                    position = Some(v);
                } else if k != "omega" || !s.axes.iter().any(|(a, _)| a == chain) {
                    // ω_h given as a speed axis is that axis: ω_h is not a coordinate besides it.
                    coords.push(v.to_bits());
                }
            }
            Some(((s.direction.clone(), coords), position.unwrap_or(s.omega)))
        })
        .collect();
    for (key, _) in keys.iter().flatten() {
        let n = lines.len() as u64;
        lines.entry(key.clone()).or_insert(n);
    }
    // Line ids in key order, so that numbering does not depend on row order.
    let order: HashMap<LineKey, u64> =
        lines.keys().enumerate().map(|(i, k)| (k.clone(), i as u64)).collect();
    let points: Vec<TrackPoint> = rows
        .iter()
        .zip(&keys)
        .map(|(r, key)| {
            let (line, position) = match key {
                Some((k, p)) => (order[k], *p),
                None => (u64::MAX, r.omega),
            };
            let lam = [r.lam_min, r.lam_max, r.lam_rms].map(|v| v.unwrap_or(f64::NAN));
            let kind = match r.class.as_str() {
                "diverged" => TrackKind::Diverged,
                "unclassified" => TrackKind::Failed,
                _ => TrackKind::Bounded,
            };
            let scale = lam[..2].iter().fold(r.backlash.abs(), |m, v| m.max(v.abs()));
            TrackPoint { line, position, attractor: r.attractor, kind, lam, scale }
        })
        .collect();
    assign_tracks(&points, TRACK_TOL)
}

/// Computes the tracks of the dataset in `dir` and writes [`TRACKS_FILE`] (replacing an older
/// one); nothing when the dataset has no attractor rows. Returns the number of tracks.
pub fn write_tracks(dir: &Path, prefix: &str) -> Result<u32, DatasetError> {
    let rows = read_attractors(dir)?;
    if rows.is_empty() {
        return Ok(0);
    }
    let summary = super::read_summary(dir)?;
    let manifest = super::read_manifest(dir)?;
    let chain = manifest["grid"]["chain"].as_str().unwrap_or("omega");
    let tracks = tracks_of(&summary, &rows, chain);
    let columns: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from_iter_values(rows.iter().map(|r| r.job_id))),
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.attractor))),
        Arc::new(UInt32Array::from_iter_values(tracks.iter().copied())),
    ];
    let path = dir.join(TRACKS_FILE);
    let batch = RecordBatch::try_new(tracks_schema(), columns)
        .map_err(|e| DatasetError::arrow("build the track batch for", &path, e))?;
    write_parquet(dir, TRACKS_FILE, prefix, &writer_properties(), &batch, Vec::new())?;
    Ok(tracks.iter().max().map_or(0, |m| m + 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(job_id: u64, omega: f64, backlash: f64) -> SummaryRow {
        SummaryRow { job_id, omega, backlash, direction: "up".into(), ..SummaryRow::default() }
    }

    fn attractor(job_id: u64, attractor: u32, lam: [f64; 3]) -> AttractorRow {
        AttractorRow {
            job_id,
            attractor,
            class: "period-1".into(),
            lam_min: Some(lam[0]),
            lam_max: Some(lam[1]),
            lam_rms: Some(lam[2]),
            backlash: 1.0,
            ..AttractorRow::default()
        }
    }

    #[test]
    fn lines_differ_in_backlash_and_positions_are_the_chain_axis() {
        // Jobs 0, 1 at b = 1 (ω 1.0, 1.1), jobs 2, 3 at b = 2: the same λ statistics, but two
        // lines, so two tracks; along ω each line keeps its own.
        let s = [
            summary(0, 1.0, 1.0),
            summary(1, 1.1, 1.0),
            summary(2, 1.0, 2.0),
            summary(3, 1.1, 2.0),
        ];
        let rows: Vec<AttractorRow> = (0..4).map(|j| attractor(j, 0, [0.0, 1.0, 0.5])).collect();
        assert_eq!(tracks_of(&s, &rows, "omega"), vec![0, 0, 1, 1]);
        // Chained along backlash instead: lines are the ω values.
        assert_eq!(tracks_of(&s, &rows, "backlash"), vec![0, 1, 0, 1]);
    }
}
