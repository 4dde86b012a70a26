//! Placeholder binary (the lead rewrites it); declares the plotting module so it is compiled and tested.

mod plot;

fn main() {}
