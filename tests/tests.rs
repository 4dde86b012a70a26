//! End-to-end tests through the `facegear` binary (one test crate, a module per area).
//!
//! Their reference parameters and results are in `tests/data/` (provenance in its README).

mod attractors;
mod axes;
mod basins;
mod bifurcations;
mod common;
mod continuation;
mod docs;
mod figures;
mod properties;
mod proptests;
mod references;
mod regimes;
mod reliability;
mod response;
mod slurm;
mod stability;
mod sweep;
