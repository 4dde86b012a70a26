//! Response analysis: stub for now.
