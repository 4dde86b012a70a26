//! The list of integrators a user can name (`[solver] method`, `--solver`): defined once here,
//! with the names, their parsing and the period-locked scheme each one takes. The planner, the
//! CLI and the executor all use this list.

use super::Scheme;

/// An integrator, by the name a sweep file or the command line gives it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// Variable-order BDF (Gear) with event location: stiff and adaptive.
    Gear,
    /// Dormand–Prince 5(4), adaptive.
    Dp5,
    /// Period-locked classical RK4 (`steps_per_period` steps per forcing period).
    Rk4,
    /// Butcher's sixth-order formula on the same period-locked grid as `rk4`.
    Rk6,
    /// Cooper and Verner's eighth-order formula on the same grid.
    Rk8,
    /// Exact piecewise-linear propagation of the dead-zone mesh ([`super::Affine`]): step maps
    /// on the same grid, at rounding.
    Affine,
}

impl Method {
    /// Every method, in the order the documentation lists them.
    pub const ALL: [Method; 6] =
        [Method::Gear, Method::Dp5, Method::Rk4, Method::Rk6, Method::Rk8, Method::Affine];

    /// The name of every method, in the order of [`Method::ALL`].
    pub const NAMES: [&'static str; 6] = ["gear", "dp5", "rk4", "rk6", "rk8", "affine"];

    /// `"gear"`, `"dp5"`, `"rk4"`, `"rk6"`, `"rk8"` or `"affine"`.
    pub fn as_str(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// The method named `s` (one of [`Method::NAMES`]).
    pub fn parse(s: &str) -> Option<Method> {
        Self::ALL.into_iter().find(|m| m.as_str() == s)
    }

    /// The period-locked scheme of `rk4`, `rk6`, `rk8` (`None` for the adaptive methods and
    /// `affine`).
    pub fn scheme(self) -> Option<Scheme> {
        match self {
            Method::Gear | Method::Dp5 | Method::Affine => None,
            Method::Rk4 => Some(Scheme::Rk4),
            Method::Rk6 => Some(Scheme::Rk6),
            Method::Rk8 => Some(Scheme::Rk8),
        }
    }

    /// The period-locked fixed-step methods (`rk4`, `rk6`, `rk8`, `affine`): `steps_per_period`
    /// or `max_step` set their grid.
    pub fn is_fixed_step(self) -> bool {
        self.scheme().is_some() || self == Method::Affine
    }

    /// True when the method takes the exact dead zone only (`affine`: the poly7 mesh is not
    /// piecewise linear).
    pub fn needs_dead_zone(self) -> bool {
        self == Method::Affine
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_to_their_method() {
        for (m, name) in Method::ALL.into_iter().zip(Method::NAMES) {
            assert_eq!(m.as_str(), name);
            assert_eq!(Method::parse(name), Some(m));
        }
        assert_eq!(Method::parse("RK4"), None);
        assert_eq!(Method::parse("bdf"), None);
        assert_eq!(Method::Rk8.scheme(), Some(Scheme::Rk8));
        assert!(!Method::Dp5.is_fixed_step() && Method::Rk6.is_fixed_step());
        assert!(Method::Affine.is_fixed_step() && Method::Affine.scheme().is_none());
        assert!(Method::Affine.needs_dead_zone() && !Method::Rk8.needs_dead_zone());
    }
}
