//! One operating point end to end: stub for now.
