//! Stub: replaced by the real integrator.

/// Settings of the integrator.
#[derive(Debug, Clone, Copy, Default)]
pub struct Rk4Config {
    /// Step budget.
    pub max_steps: u64,
}

/// The integrator (stub).
pub struct Rk4<const N: usize> {
    _config: Rk4Config,
}
