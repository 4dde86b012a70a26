//! End-to-end tests through the `facegear` binary (one test crate, a module per area).
//!
//! They read `../shared/` (beside the checkout) for the reference parameters and results.

mod common;
mod reliability;
mod response;
mod slurm;
mod sweep;
