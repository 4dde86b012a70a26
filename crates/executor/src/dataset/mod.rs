//! The sweep dataset: one sweep's output directory (docs/reference/datasets.md).
//!
//! Layout of a dataset directory `DIR`:
//!
//! ```text
//! DIR/manifest.json                          caller-supplied JSON, rewritten atomically
//! DIR/plan.fingerprint                       the plan's fingerprint (one line)
//! DIR/summary/part-<prefix>-<seq:06>.parquet one row per job (schema: `summary_schema`)
//! DIR/points/part-<prefix>-<seq:06>.parquet  one row per Poincaré point (schema: `points_schema`)
//! DIR/bifurcations/part-<prefix>-<seq:06>.parquet  located bifurcations (`bifurcations`)
//! DIR/attractors/part-<prefix>-<seq:06>.parquet    coexisting attractors per job (`attractors`)
//! DIR/final_states/part-<prefix>-<seq:06>.parquet  each `ok` job's final state (`final_states`)
//! DIR/bifurcations/pass-<seq:06>.parquet     changes between neighbouring chains and
//!                                            independent jobs, located once the grid is complete
//! DIR/.lock                                  held by a running facegear (`DirLock`)
//! ```
//!
//! **Commit protocol.** Work is committed in *units* (the planner's indivisible pieces of work; a
//! unit holds one or more jobs). `Dataset::commit` writes a points part and then a summary part
//! with the same sequence number, each as temp file → write → fsync → rename → fsync directory.
//! The summary part's presence is the commit point: its Parquet key-value metadata lists the unit
//! ids it holds (`facegear.unit_ids`), the number of rows of its points part
//! (`facegear.points_rows`) and the plan fingerprint (`facegear.fingerprint`). A points part
//! without a summary part is an orphan of an interrupted commit and is deleted on resume; temp
//! files start with `.` and end in `.tmp`, so `pyarrow.dataset`, `polars.scan_parquet("*.parquet")`
//! and DuckDB never see them.
//!
//! **Architecture invariant:** this module depends on no other executor module; it knows Arrow,
//! Parquet and the file system, nothing about the model.

pub mod attractor_columns;
pub mod attractors;
pub mod bifurcations;
pub mod branches;
pub mod curves;
pub mod final_states;
// The basins dataset of `facegear basins` (its own two files, not parts).
pub mod basins;
mod error;
mod files;
mod id_ranges;
mod lock;
mod merge;
mod reader;
mod schema;
pub mod side;
// The stability dataset of `facegear stability` (one file per chart line in two tables).
pub mod stability;
pub mod tracks;
mod writer;

pub use error::DatasetError;
pub use lock::DirLock;
// The module's API is wider than the binary uses today (its unit tests and merge reports use it).
#[allow(unused_imports)]
pub use merge::{merge, MergeInputStats, MergeReport};
#[allow(unused_imports)]
pub use reader::{
    committed_units, read_fingerprint, read_manifest, read_points, read_summary, summary_counts,
    SummaryCounts,
};
#[allow(unused_imports)]
pub use schema::{points_schema, summary_schema, PointsBatch, PointsTable, SummaryRow};
#[allow(unused_imports)]
pub use writer::{write_manifest, Dataset, DatasetSpec, ResumeReport};

/// File name of the manifest inside a dataset directory.
pub const MANIFEST_FILE: &str = "manifest.json";
/// The manifest `format` of a basins dataset (`facegear basins`).
pub const BASINS_FORMAT: &str = "facegear-basins/2";
/// The manifest `format` of a continuation dataset (`facegear continue`).
pub const CONTINUATION_FORMAT: &str = "facegear-continuation/1";
/// The manifest `format` of a stability dataset (`facegear stability`).
pub const STABILITY_FORMAT: &str = "facegear-stability/1";
/// File name of the plan fingerprint inside a dataset directory.
pub const FINGERPRINT_FILE: &str = "plan.fingerprint";
/// Sub-directory holding the summary parts.
pub const SUMMARY_DIR: &str = "summary";
/// Sub-directory holding the points parts.
pub const POINTS_DIR: &str = "points";
/// File name of the directory lock.
pub const LOCK_FILE: &str = ".lock";

/// Parquet key-value metadata key: JSON array of the unit ids a summary part holds.
pub(crate) const KV_UNIT_IDS: &str = "facegear.unit_ids";
/// Parquet key-value metadata key: number of rows of the matching points part.
pub(crate) const KV_POINTS_ROWS: &str = "facegear.points_rows";
/// Parquet key-value metadata key: the plan fingerprint.
pub(crate) const KV_FINGERPRINT: &str = "facegear.fingerprint";

#[cfg(test)]
mod tests;

/// The side rows of a commit ([`side`]): what its units located and found besides their
/// summary rows and points.
#[derive(Debug, Clone, Default)]
pub struct SideRows {
    /// The bifurcations located in the units.
    pub bifurcations: Vec<bifurcations::BifurcationRow>,
    /// The attractors of their jobs (none with one start per job).
    pub attractors: Vec<attractors::AttractorRow>,
    /// The final states of their jobs that ended `ok`, by job id.
    pub final_states: Vec<(u64, facegear_core::model::State)>,
}

impl SideRows {
    /// Takes all rows of `other`.
    pub fn append(&mut self, other: &mut SideRows) {
        self.bifurcations.append(&mut other.bifurcations);
        self.attractors.append(&mut other.attractors);
        self.final_states.append(&mut other.final_states);
    }

    /// Removes all rows.
    pub fn clear(&mut self) {
        self.bifurcations.clear();
        self.attractors.clear();
        self.final_states.clear();
    }
}
