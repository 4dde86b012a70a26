//! The grid of the period-locked schemes, `t0 + j h` with `h = T / n`, anchored on the first
//! advance after a reset, and the forcing table of one period that whole grid steps read their
//! excitation from.

use super::{PeriodLocked, SolveError};
use crate::system::ForcedSystem;

/// Largest steps per period with a forcing table (2 n + 1 entries of 32 bytes: 1 MiB); finer grids
/// evaluate the forcing at every stage.
const MAX_TABLE_STEPS: usize = 16_384;

/// An anchored grid: `t0 + j h`, `h = period / n`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Grid {
    /// Anchor (the time of the first advance after a reset).
    pub(super) t0: f64,
    /// Step `period / n`.
    pub(super) h: f64,
    /// Grid steps per period.
    pub(super) n: usize,
    /// The forcing period the grid was set for.
    pub(super) period: f64,
}

impl Grid {
    /// Grid point `j`.
    #[inline(always)]
    pub(super) fn point(&self, j: u64) -> f64 {
        self.t0 + j as f64 * self.h
    }
}

impl<const N: usize> PeriodLocked<N> {
    /// The grid of `sys`'s period: on the first advance after a reset the region is set from
    /// the state and the grid anchored at the current time (and the forcing table built:
    /// one system between resets); later advances keep it.
    pub(super) fn start<S: ForcedSystem<N>>(&mut self, sys: &S) -> Result<Grid, SolveError> {
        let period = sys.period();
        match self.grid {
            // The grid of this period is anchored (every advance after the first).
            Some(g) if g.period == period => return Ok(g),
            Some(_) => {}
            None => self.region = sys.region(&self.x),
        }
        let n = self.config.steps_used(period, sys.fastest_rate());
        let h = period / f64::from(n);
        if !(h.is_finite() && h > 0.0) || self.t + h == self.t {
            return Err(SolveError::StepSizeTooSmall { t: self.t, h });
        }
        if let Some(g) = self.grid.filter(|g| g.h == h) {
            return Ok(g);
        }
        // First advance, or a system with another period: anchor the grid here.
        let grid = Grid { t0: self.t, h, n: n as usize, period };
        self.grid = Some(grid);
        self.j = 0;
        self.j_phase = 0;
        self.build_table(sys, &grid);
        Ok(grid)
    }

    /// The system's [`ForcedSystem::forcing`] at the stages' phases of one period (the
    /// scheme's columns of every step, then the period's end); empty when the system has none
    /// or the grid is finer than [`MAX_TABLE_STEPS`].
    fn build_table<S: ForcedSystem<N>>(&mut self, sys: &S, grid: &Grid) {
        self.table.clear();
        if grid.n <= MAX_TABLE_STEPS && sys.forcing(grid.t0).is_some() {
            let columns = self.config.scheme.columns();
            for j in 0..grid.n {
                for &c in columns {
                    if let Some(f) = sys.forcing(grid.t0 + (j as f64 + c) * grid.h) {
                        self.table.push(f);
                    }
                }
            }
            if let Some(f) = sys.forcing(grid.t0 + grid.n as f64 * grid.h) {
                self.table.push(f);
            }
            if self.table.len() != grid.n * columns.len() + 1 {
                self.table.clear();
            }
        }
    }
}
