//! The binary's signal handling, shared by every command: a closed stdout ends the process the
//! way it ends any Unix filter ([`die_quietly_on_sigpipe`]), and SIGINT/SIGTERM ask a running
//! `sweep` or `continue` to stop after committing what it finished ([`Interrupt`]).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::Context;

/// Exit code after SIGINT (128 + 2): the run is resumable.
pub const EXIT_INTERRUPTED: u8 = 130;
/// Exit code after SIGTERM (128 + 15): the run is resumable.
pub const EXIT_TERMINATED: u8 = 143;

/// Restores the default action of SIGPIPE (Rust's runtime ignores it, so a write to a closed
/// pipe is an `EPIPE` error and `println!` panics with "failed printing to stdout: Broken
/// pipe"). With this, `facegear bifurcations DIR | head -3` ends like `cat FILE | head -3`:
/// killed by SIGPIPE (status 141 in a shell), with no message. Writes to files never raise
/// SIGPIPE, and every dataset file is written to a temp file and renamed, so a run it ends is
/// resumable like one killed otherwise. Uses signal-hook's safe registration (already a
/// dependency for [`Interrupt`]) rather than an `unsafe` `libc::signal` call.
pub fn die_quietly_on_sigpipe() {
    // Failing to install this leaves std's behaviour (a panic on a closed pipe), nothing worse.
    let _ = signal_hook::flag::register_conditional_default(
        signal_hook::consts::SIGPIPE,
        Arc::new(AtomicBool::new(true)),
    );
}

/// SIGINT/SIGTERM: workers stop taking new work, what is done is committed.
pub struct Interrupt {
    int: Arc<AtomicBool>,
    term: Arc<AtomicBool>,
}

impl Interrupt {
    /// Installs the SIGINT and SIGTERM handlers (they only set flags).
    pub fn install() -> anyhow::Result<Self> {
        let int = Arc::new(AtomicBool::new(false));
        let term = Arc::new(AtomicBool::new(false));
        signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&int))
            .context("installing the SIGINT handler")?;
        signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&term))
            .context("installing the SIGTERM handler")?;
        Ok(Interrupt { int, term })
    }

    /// Whether either signal has arrived.
    pub fn requested(&self) -> bool {
        self.int.load(Ordering::Relaxed) || self.term.load(Ordering::Relaxed)
    }

    /// The signal that arrived (SIGTERM before SIGINT), if any.
    pub fn received(&self) -> Option<i32> {
        if self.term.load(Ordering::Relaxed) {
            Some(libc::SIGTERM)
        } else if self.int.load(Ordering::Relaxed) {
            Some(libc::SIGINT)
        } else {
            None
        }
    }

    /// The exit code for the signal that arrived: 143 after SIGTERM, else 130.
    pub fn exit_code(&self) -> u8 {
        if self.received() == Some(libc::SIGTERM) {
            EXIT_TERMINATED
        } else {
            EXIT_INTERRUPTED
        }
    }
}
