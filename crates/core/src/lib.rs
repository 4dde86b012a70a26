//! facegear-core: the non-orthogonal face-gear pair as a dimensionless 6-DOF (12-state) forced
//! system, the integrators that solve it, and the analysis that turns a trajectory into a
//! response class. No I/O, no threads: the planner and the executor build on it.
//!
//! (Overview and runnable example: see the crate README section below once the API settles.)

#![deny(missing_docs)]

pub mod params;
pub mod system;
pub mod systems;
pub mod solver;
pub mod model;
pub mod dimensional;
pub mod analysis;
pub mod response;

pub use params::{BacklashModel, ParamError, Params, PhysicalParams, RotCoupling};
pub use system::{ForcedSystem, Matrix, Region, Vector};
