//! The columns every attractor table has, in one definition: the sweeps' coexisting-attractor
//! parts ([`super::attractors`]) and the basins table ([`super::basins`]) both describe an
//! attractor by these, in this order, between their own leading columns (ids, operating point)
//! and their own trailing ones (section state; status, first cell, section points).

use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, StringArray, UInt32Array};
use arrow_schema::{DataType, Field};

use super::schema::described_field;

/// Column name, type, nullable, unit, meaning of the shared columns.
const SHARED: &[(&str, DataType, bool, &str, &str)] = &[
    (
        "class",
        DataType::Utf8,
        false,
        "",
        "period-N | quasi-periodic | chaotic | diverged | unclassified",
    ),
    ("period", DataType::UInt32, false, "forcing periods", "N of period-N, 0 when not periodic"),
    (
        "lle",
        DataType::Float64,
        true,
        "1/tau",
        "largest Lyapunov exponent of the attractor per unit dimensionless time",
    ),
    (
        "contact",
        DataType::Utf8,
        false,
        "",
        "no-impact | single-sided | double-sided | unclassified",
    ),
    (
        "basin_fraction",
        DataType::Float64,
        false,
        "1",
        "fraction of the starts that ended on it (a sweep job's starts; a basins plane's cells)",
    ),
    ("starts", DataType::UInt32, false, "", "starts that ended on it"),
    ("lam_min", DataType::Float64, true, "1", "minimum of lam over its recorded window"),
    ("lam_max", DataType::Float64, true, "1", "maximum of lam over its recorded window"),
    ("lam_rms", DataType::Float64, true, "1", "root mean square of lam over its recorded window"),
];

/// A row of an attractor table: what the shared columns are read from.
pub trait AttractorColumns {
    fn class(&self) -> &str;
    fn period(&self) -> u32;
    fn lle(&self) -> Option<f64>;
    fn contact(&self) -> &str;
    fn basin_fraction(&self) -> f64;
    fn starts(&self) -> u32;
    fn lam_min(&self) -> Option<f64>;
    fn lam_max(&self) -> Option<f64>;
    fn lam_rms(&self) -> Option<f64>;
}

/// The shared columns' fields, each with its `description` and `unit` metadata.
pub fn shared_fields() -> Vec<Field> {
    SHARED.iter().map(|(n, t, null, u, d)| described_field(n, t.clone(), *null, u, d)).collect()
}

/// The shared columns of `rows`, in [`shared_fields`] order; a missing number (or NaN) is null.
pub fn shared_arrays<R: AttractorColumns>(rows: &[R]) -> Vec<ArrayRef> {
    let text = |g: fn(&R) -> &str| -> ArrayRef {
        Arc::new(StringArray::from_iter_values(rows.iter().map(g)))
    };
    let u32s = |g: fn(&R) -> u32| -> ArrayRef {
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(g)))
    };
    let real = |g: fn(&R) -> Option<f64>| -> ArrayRef {
        Arc::new(rows.iter().map(|r| g(r).filter(|v| v.is_finite())).collect::<Float64Array>())
    };
    vec![
        text(R::class),
        u32s(R::period),
        real(R::lle),
        text(R::contact),
        Arc::new(Float64Array::from_iter_values(rows.iter().map(R::basin_fraction))),
        u32s(R::starts),
        real(R::lam_min),
        real(R::lam_max),
        real(R::lam_rms),
    ]
}

/// Implements [`AttractorColumns`] for a row struct with fields of the columns' names.
macro_rules! attractor_columns_of {
    ($row:ty) => {
        impl $crate::dataset::attractor_columns::AttractorColumns for $row {
            fn class(&self) -> &str {
                &self.class
            }
            fn period(&self) -> u32 {
                self.period
            }
            fn lle(&self) -> Option<f64> {
                self.lle
            }
            fn contact(&self) -> &str {
                &self.contact
            }
            fn basin_fraction(&self) -> f64 {
                self.basin_fraction
            }
            fn starts(&self) -> u32 {
                self.starts
            }
            fn lam_min(&self) -> Option<f64> {
                self.lam_min
            }
            fn lam_max(&self) -> Option<f64> {
                self.lam_max
            }
            fn lam_rms(&self) -> Option<f64> {
                self.lam_rms
            }
        }
    };
}

pub(crate) use attractor_columns_of;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_tables_have_the_shared_columns_in_one_order() {
        let shared: Vec<String> = shared_fields().iter().map(|f| f.name().clone()).collect();
        for schema in [
            super::super::attractors::attractors_schema(),
            super::super::basins::attractors_schema(),
        ] {
            let names: Vec<&String> = schema.fields().iter().map(|f| f.name()).collect();
            let at = names.iter().position(|n| *n == "class").expect("class");
            assert_eq!(names[at..at + shared.len()], shared.iter().collect::<Vec<_>>()[..]);
            for f in shared_fields() {
                assert_eq!(schema.field_with_name(f.name()).unwrap(), &f, "one definition");
            }
        }
    }
}
