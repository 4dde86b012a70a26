//! Response analysis: what a recorded trajectory of a periodically forced system is.
//!
//! - [`poincare`]: the stroboscopic section `τ = k T` — attractor extent, period detection,
//!   number of distinct points;
//! - [`spectrum`]: the amplitude spectrum of a uniformly sampled coordinate (Hann window,
//!   frequency in units of the forcing frequency ω_h), its discrete lines and broadband fraction;
//! - [`zero_one`]: the Gottwald–Melbourne 0-1 test for chaos (correlation method);
//! - [`lyapunov`]: the largest Lyapunov exponent from the variational equations
//!   ([`Tangent`] system, Benettin renormalisation);
//! - [`monodromy`]: the monodromy matrix of the `n`-period map from `N` tangent runs (the Floquet
//!   multipliers of a periodic window, and shooting);
//! - [`classify`]: the response class (`period-N`, `quasi-periodic`, `chaotic`, `diverged`)
//!   from the collected [`Evidence`];
//! - [`load`]: transmission-error statistics and the dynamic load factor of the window;
//! - [`contact`]: tooth contact (`no-impact`, `single-sided`, `double-sided`) from the time spent
//!   in each dead-zone region;
//! - [`bifurcation`]: changes between neighbouring sweep points — detection, typing (period
//!   doubling, fold, Neimark–Sacker, grazing, chaos onset/end, jump) and the bracket that
//!   locates them (Illinois on a multiplier test function, bisection on the class);
//! - [`settling`]: the settle test's measures of a window (remaining drift, stationarity, the
//!   period a converging section collapses to).
//!
//! Everything here is pure computation on data already in memory: no I/O, no threads.

pub mod bifurcation;
pub mod classify;
pub mod contact;
pub mod load;
pub mod lyapunov;
pub mod monodromy;
pub mod poincare;
pub mod settling;
pub mod spectrum;
pub mod zero_one;

pub use classify::{classify, Classification, ClassifyConfig, Evidence, ResponseClass, Undecided};
pub use contact::{classify_contact, Contact, ContactFractions, RegionClock};
pub use load::{LoadAccumulator, LoadStats};
pub use lyapunov::{LyapunovAccumulator, Tangent};
pub use poincare::{
    analyse_section, attractor_extent, detect_period, distinct_points, PeriodConfig, SectionSummary,
};
pub use spectrum::{Line, Spectrum, SpectrumConfig, SpectrumError, SpectrumWorkspace};
pub use zero_one::{zero_one_test, SplitMix64, ZeroOneConfig};
