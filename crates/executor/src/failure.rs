//! How failures leave the binary: a bad-input error (exit 2) names the field; anything else is 1.

use std::fmt;

/// Bad input — usage, sweep file, parameters, a directory of another plan: exit 2, before any
/// work starts and without touching what is already written.
#[derive(Debug)]
pub struct BadInput(pub String);

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// Returns early with a [`BadInput`] error built like `format!`.
macro_rules! bad_input {
    ($($arg:tt)*) => {
        return Err(anyhow::Error::new($crate::failure::BadInput(format!($($arg)*))))
    };
}
pub(crate) use bad_input;

/// Wraps any displayable error as bad input.
pub fn bad(err: impl fmt::Display) -> anyhow::Error {
    anyhow::Error::new(BadInput(err.to_string()))
}

/// A failed merge of a run's whole-file parts (continuation families, stability lines): shards
/// of another plan or a set that does not fit together are bad input (exit 2), anything else
/// (I/O) is not.
pub fn merge_failure(err: crate::dataset::DatasetError) -> anyhow::Error {
    use crate::dataset::DatasetError::{InvalidMerge, MergeFingerprintMismatch};
    match err {
        e @ (MergeFingerprintMismatch { .. } | InvalidMerge { .. }) => bad(e),
        e => anyhow::Error::new(e).context("merging"),
    }
}

/// The process exit code for `err`: 2 for bad input anywhere in its chain, 1 otherwise.
pub fn exit_code(err: &anyhow::Error) -> u8 {
    if err.chain().any(|e| e.is::<BadInput>() || e.is::<facegear_planner::PlanError>()) {
        2
    } else {
        1
    }
}
