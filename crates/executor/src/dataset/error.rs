//! Errors of the dataset layer, each with the path and the operation it concerns.

use std::path::PathBuf;

/// Everything that can go wrong while creating, committing to, resuming, reading, locking or
/// merging a dataset directory.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatasetError {
    /// A file-system operation failed.
    #[error("cannot {what} {path}: {source}")]
    Io {
        /// The operation, e.g. "create directory".
        what: &'static str,
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Parquet encoding or decoding failed.
    #[error("cannot {what} {path}: {source}")]
    Parquet {
        /// The operation, e.g. "read part".
        what: &'static str,
        /// The part file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: parquet::errors::ParquetError,
    },
    /// Building or decoding an Arrow record batch failed.
    #[error("cannot {what} {path}: {source}")]
    Arrow {
        /// The operation, e.g. "build summary batch".
        what: &'static str,
        /// The part file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: arrow_schema::ArrowError,
    },
    /// A JSON file (manifest) could not be encoded or decoded.
    #[error("cannot {what} {path}: {source}")]
    Json {
        /// The operation, e.g. "parse manifest".
        what: &'static str,
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// `Dataset::create` was pointed at a directory that already holds a dataset.
    #[error(
        "directory {dir} already holds a dataset ({found} exists); use --resume to continue it, \
         or choose another output directory"
    )]
    AlreadyExists {
        /// The dataset directory.
        dir: PathBuf,
        /// The entry that shows it is a dataset.
        found: &'static str,
    },
    /// The directory does not hold a dataset (no `plan.fingerprint`).
    #[error("directory {dir} does not hold a facegear dataset (no {missing})")]
    NotADataset {
        /// The directory.
        dir: PathBuf,
        /// The file that is missing.
        missing: &'static str,
    },
    /// Resuming a directory made from another plan.
    #[error(
        "directory {dir} was made from a different plan (its fingerprint is {stored}, this plan's \
         is {expected}); choose another output directory or rerun the original sweep file"
    )]
    FingerprintMismatch {
        /// The dataset directory.
        dir: PathBuf,
        /// The fingerprint stored in the directory.
        stored: String,
        /// The fingerprint of the plan being run.
        expected: String,
    },
    /// Merge inputs were made from different plans.
    #[error(
        "cannot merge {odd}: it was made from a different plan (fingerprint {odd_fingerprint}) \
         than {first} (fingerprint {first_fingerprint})"
    )]
    MergeFingerprintMismatch {
        /// The first input, whose fingerprint is the reference.
        first: PathBuf,
        /// Its fingerprint.
        first_fingerprint: String,
        /// The input that differs.
        odd: PathBuf,
        /// Its fingerprint.
        odd_fingerprint: String,
    },
    /// A part file is readable but its columns are not the expected ones.
    #[error("part {path} has an unexpected schema: {what}")]
    SchemaMismatch {
        /// The part file.
        path: PathBuf,
        /// What differs.
        what: String,
    },
    /// A part file is damaged or inconsistent with its partner.
    #[error("part {path} is damaged: {what}")]
    CorruptPart {
        /// The part file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// A unit was committed twice (a caller bug).
    #[error("unit {unit_id} is already committed in {dir}")]
    UnitAlreadyCommitted {
        /// The unit id.
        unit_id: u64,
        /// The dataset directory.
        dir: PathBuf,
    },
    /// The rows handed to `commit` are inconsistent (a caller bug).
    #[error("invalid commit to {dir}: {what}")]
    InvalidCommit {
        /// The dataset directory.
        dir: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// The spec handed to `create`/`resume` is invalid.
    #[error("invalid dataset spec for {dir}: {what}")]
    InvalidSpec {
        /// The dataset directory.
        dir: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// The same job id appears in two parts.
    #[error("job {job_id} appears twice: in {first} and in {second}")]
    DuplicateJob {
        /// The job id.
        job_id: u64,
        /// The part (or merge input) where it was seen first.
        first: PathBuf,
        /// The part (or merge input) where it was seen again.
        second: PathBuf,
    },
    /// The same unit id appears in two merge inputs.
    #[error("unit {unit_id} appears in two merge inputs: {first} and {second}")]
    DuplicateUnit {
        /// The unit id.
        unit_id: u64,
        /// The input where it was seen first.
        first: PathBuf,
        /// The input where it was seen again.
        second: PathBuf,
    },
    /// Merge inputs store different state columns.
    #[error("cannot merge {odd}: its points store states {odd_states:?}, {first} stores {first_states:?}")]
    MergeStatesMismatch {
        /// The first input.
        first: PathBuf,
        /// Its state names.
        first_states: Vec<String>,
        /// The input that differs.
        odd: PathBuf,
        /// Its state names.
        odd_states: Vec<String>,
    },
    /// Invalid merge request (no inputs, output is an input, ...).
    #[error("invalid merge: {what}")]
    InvalidMerge {
        /// What is wrong.
        what: String,
    },
    /// Another process holds the directory's OS lock.
    #[error(
        "directory {dir} is in use by {}{on_host} (it holds the lock on {lock}); wait for it to \
         finish or stop it",
        .pid.map_or_else(|| "another facegear process".to_owned(), |p| format!("facegear pid {p}"))
    )]
    Locked {
        /// The locked directory.
        dir: PathBuf,
        /// The lock file.
        lock: PathBuf,
        /// The holder's pid, when the lock file names it.
        pid: Option<u32>,
        /// " on host H" when the holder runs on another host, else empty.
        on_host: String,
    },
}

impl DatasetError {
    /// Shorthand for an [`DatasetError::Io`] error.
    pub(crate) fn io(what: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        DatasetError::Io { what, path: path.into(), source }
    }

    /// Shorthand for a [`DatasetError::Parquet`] error.
    pub(crate) fn parquet(
        what: &'static str,
        path: impl Into<PathBuf>,
        source: parquet::errors::ParquetError,
    ) -> Self {
        DatasetError::Parquet { what, path: path.into(), source }
    }

    /// Shorthand for an [`DatasetError::Arrow`] error.
    pub(crate) fn arrow(
        what: &'static str,
        path: impl Into<PathBuf>,
        source: arrow_schema::ArrowError,
    ) -> Self {
        DatasetError::Arrow { what, path: path.into(), source }
    }
}
