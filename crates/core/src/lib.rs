//! facegear-core: the non-orthogonal face-gear pair as a dimensionless 6-DOF (12-state) forced
//! system, the integrators that solve it, and the analysis that turns a trajectory into a
//! response class. No I/O, no threads: the planner and the executor build on it.
//!
//! # Brief overview
//!
//! - [`Params`] / [`PhysicalParams`]: the dimensionless parameter set of docs/model.md
//!   (the contract's keys) and the SI set, converted exactly
//!   ([`PhysicalParams::to_dimensionless`]).
//! - [`model::FaceGear`]: the 12-state system at one mesh frequency ω_h (docs/model.md Eq. 12),
//!   with the exact dead zone or the constrained 7th-order polynomial, and its analytic Jacobian.
//! - [`ForcedSystem`]: the trait every solver and analysis is written against — a periodically
//!   forced, piecewise-smooth ODE; [`systems`] has small reference systems with known answers.
//! - [`solver`]: the Gear method ([`solver::Bdf`]), Dormand–Prince 5(4) ([`solver::Dp5`]) and the
//!   period-locked RK4 ([`solver::Rk4`]), all stopping exactly on sections and dead-zone kinks.
//! - [`analysis`] and [`response`]: Poincaré points, spectrum, Lyapunov exponent, 0-1 test,
//!   classification and tooth contact, and the driver of one operating point.
//! - [`continuation`]: periodic orbits followed through folds by shooting and pseudo-arclength.
//! - [`stability`]: Floquet multipliers over a grid of ω_h, cells typed flip / fold / torus,
//!   stability boundaries located on ω_h.
//! - [`roots`]: the one root finder (Illinois) of crossings, special points and bifurcations.
//! - [`attractors`]: the coexisting attractors of one operating point from several starts,
//!   with early stopping and basin fractions.
//!
//! # Example
//!
//! The source's period-2 response at ω_h = 1.22, from the static equilibrium:
//!
//! ```
//! use facegear_core::model::FaceGear;
//! use facegear_core::response::{run_response, ResponseConfig};
//! use facegear_core::solver::{Rk4, Rk4Config};
//! use facegear_core::Params;
//!
//! let params = Params::default(); // tests/data/params/default.json
//! let sys = FaceGear::new(&params, 1.22)?;
//! let cfg = ResponseConfig {
//!     transient_periods: 300,
//!     record_periods: 32,
//!     clearance: sys.clearance(),
//!     ..ResponseConfig::default()
//! };
//! let (mut plain, mut tangent) = (Rk4::<12>::new(Rk4Config::default()), Rk4::<24>::new(Rk4Config::default()));
//! let r = run_response(&sys, &mut plain, &mut tangent, &sys.static_equilibrium(), &cfg);
//! assert_eq!(r.class.as_str(), "period-2");
//! assert!(r.lle.unwrap() < 0.0); // a stable orbit of the stroboscopic map
//! assert_eq!(r.contact.as_str(), "single-sided");
//! # Ok::<(), facegear_core::model::ModelError>(())
//! ```

#![deny(missing_docs)]

pub mod analysis;
pub mod attractors;
pub mod continuation;
pub mod dimensional;
pub mod model;
pub mod params;
pub mod response;
pub mod roots;
pub mod solver;
pub mod stability;
pub mod system;
pub mod systems;

pub use params::{BacklashModel, ParamError, Params, PhysicalParams, RotCoupling};
pub use system::{ForcedSystem, Matrix, Region, Vector};
