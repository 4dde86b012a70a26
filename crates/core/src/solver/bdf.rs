//! Stub: replaced by the real integrator.

/// Settings of the integrator.
#[derive(Debug, Clone, Copy, Default)]
pub struct BdfConfig {
    /// Step budget.
    pub max_steps: u64,
}

/// The integrator (stub).
pub struct Bdf<const N: usize> {
    _config: BdfConfig,
}
