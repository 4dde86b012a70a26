//! The face-gear model (MODEL.md): written by the lead; stub for now.
