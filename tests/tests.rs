//! End-to-end tests through the `facegear` binary (one test crate, a module per area).
//!
//! They read `../shared/` (beside the checkout) for the reference parameters and results.

mod common;
mod response;
mod reliability;
mod slurm;
mod sweep;
