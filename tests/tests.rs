//! End-to-end tests through the `facegear` binary.
