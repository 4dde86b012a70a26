//! Stub: replaced by the real integrator.

/// Settings of the integrator.
#[derive(Debug, Clone, Copy, Default)]
pub struct Dp5Config {
    /// Step budget.
    pub max_steps: u64,
}

/// The integrator (stub).
pub struct Dp5<const N: usize> {
    _config: Dp5Config,
}
