//! facegear-planner: sweep files to plans.
//!
//! A sweep file (TOML, docs/reference/sweep-file.md) names a model, a grid of operating
//! points
//! (ω_h × backlash, traversed independently or as warm-started up/down chains), solver and
//! analysis settings and what to store. The planner parses and validates it — every error
//! names the file, the line and the key, with a did-you-mean for unknown keys — resolves the
//! model parameters (defaults, a parameter file, overrides or a physical SI set converted as
//! docs/model.md's "Scaling" says), expands the grid into [`Job`]s with stable ids, groups them
//! into
//! [`WorkUnit`]s (chunks of independent jobs; chain segments with warm-up runs), and
//! fingerprints everything that determines the output rows. Jobs and units are computed from
//! their ids on demand ([`Plan::job`], [`Plan::unit`]), so a plan's memory does not grow with
//! the grid's job count.
//!
//! **Architecture Invariant:** the plan is a pure function of the sweep text and the parameter
//! file it names. The planner knows nothing of threads or Parquet and writes no files.
//!
//! # Brief overview
//! - [`plan_from_str`], [`plan_from_file`], [`default_plan`] / [`DEFAULT_SWEEP`]: a [`Plan`].
//! - [`Plan::shard`] / [`parse_shard`]: the K-th of N disjoint parts (`--shard K/N`).
//! - [`Plan::estimate`]: jobs, periods, rows and bytes, to refuse a run that won't fit.
//! - [`Plan::describe_units`]: the unit layout in words, for the manifest.
//! - [`params_from_str`], [`load_params`]: parameter files (TOML or JSON).
//!
//! # Example
//! ```
//! use std::path::Path;
//! use facegear_planner::{plan_from_str, Direction};
//!
//! let sweep = r#"
//! name = "demo"
//! [model]
//! zeta_m = 0.06                 # override one dimensionless parameter
//! [grid]
//! omega = { start = 1.0, stop = 2.0, count = 11 }
//! backlash = [1.0, 2.0]
//! direction = "both"
//! [analysis]
//! transient_periods = 200
//! record_periods = 64
//! "#;
//! let plan = plan_from_str(sweep, "demo.toml", Path::new(".")).unwrap();
//! assert_eq!(plan.job_count(), 11 * 2 * 2);
//! assert_eq!(plan.job(0).unwrap().direction, Direction::Up);
//! let shard = plan.shard(0, 2).unwrap();
//! assert!(!shard.is_empty());
//! let unit = plan.unit(shard[0]).unwrap();
//! assert_eq!(unit.jobs.len(), 11);
//! println!("{}", plan.describe_units());
//!
//! let err = plan_from_str("name = \"x\"\n[grid]\nomgea = [1.0]\n", "x.toml", Path::new(".")).unwrap_err();
//! assert_eq!(err.to_string(), "x.toml:3: grid.omgea: unknown key `omgea` (did you mean `omega`?)");
//! ```

#![deny(missing_docs)]

mod continuation;
mod document;
mod error;
mod fingerprint;
mod grid;
pub mod limits;
mod params_file;
mod plan;
mod shard;
mod stability;
mod sweep;

pub use crate::continuation::{
    continuation_from_file, continuation_from_str, ContinuationPlan, ContinuationSettings,
    CONTINUATION_KEYS,
};
pub use crate::error::PlanError;
pub use crate::fingerprint::text_fingerprint;
pub use crate::params_file::{
    load_param_set, load_params, param_set_from_str, params_from_str, Format, ParamSet,
};
pub use crate::plan::{
    AnalysisSettings, ChainAxis, Direction, DirectionMode, Estimate, GridSummary, Job, Method,
    OutputSettings, ParamAxis, Plan, Segment, SolverSettings, SpeedAxis, UnitSettings, WorkUnit,
    MAX_AXIS_COLUMNS, MAX_PARAM_AXES, STATE_NAMES,
};
pub use crate::shard::parse_shard;
pub use crate::stability::{
    stability_from_file, stability_from_str, StabilityMesh, StabilityPlan, StabilitySettings,
    StabilitySystem, MATHIEU_AXES, STABILITY_KEYS,
};
pub use crate::sweep::{
    default_plan, plan_from_file, plan_from_str, speed_factor, DEFAULT_ORIGIN, DEFAULT_SWEEP,
    MAX_JOBS,
};

#[cfg(test)]
mod tests;
