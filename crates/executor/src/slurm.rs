//! `facegear slurm`: writes a ready sbatch job-array script (and a dependent merge job).
//! (Filled in by the cluster issue.)

use std::process::ExitCode;

use crate::cli::SlurmArgs;
use crate::failure::bad_input;

/// Runs `facegear slurm`.
pub fn run(args: &SlurmArgs) -> anyhow::Result<ExitCode> {
    let _ = args;
    bad_input!("facegear slurm is not available in this build yet")
}
