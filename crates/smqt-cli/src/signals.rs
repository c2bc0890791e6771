//! Stopping a run cleanly on SIGINT, SIGTERM and SIGHUP.
//!
//! [`StopSignals::install`] registers one handler for the three signals (the `signal-hook`
//! crate, async-signal-safe): it raises the run's stop flag, which the runner checks before
//! every control period, and records which signal came. The run then ends as `Cancelled`, the
//! log is finished (summary section, footer) and renamed into place, the summary printed, and
//! the process exits with 128 + the signal's number (130, 143, 129), as a shell reports a
//! process killed by that signal.
//!
//! A **second** of these signals while the first is being handled (a run stuck while
//! finishing, a user pressing Ctrl-C twice) runs the signal's default action: the process dies
//! at once, leaving its temporary `NAME.XXXXXX.partial` log (see [`crate::output`]) for
//! `smqt recover`.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use signal_hook::consts::signal::{SIGHUP, SIGINT, SIGTERM};

/// The signals that stop a run.
pub const STOP_SIGNALS: [i32; 3] = [SIGINT, SIGTERM, SIGHUP];

/// The stop flag of a run and the signal that raised it.
#[derive(Debug)]
pub struct StopSignals {
    /// Raised by any of [`STOP_SIGNALS`]; give it to the runner.
    pub stop: Arc<AtomicBool>,
    which: Arc<AtomicUsize>,
}

impl StopSignals {
    /// Registers the handlers (for the rest of the process). A registration that fails leaves
    /// that signal's default action, with a warning.
    pub fn install() -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let which = Arc::new(AtomicUsize::new(0));
        for sig in STOP_SIGNALS {
            // the default action on a second signal must be registered before the flag
            let registered = signal_hook::flag::register_conditional_default(sig, stop.clone())
                .and_then(|_| signal_hook::flag::register_usize(sig, which.clone(), sig as usize))
                .and_then(|_| signal_hook::flag::register(sig, stop.clone()));
            if let Err(e) = registered {
                crate::output::print_stderr(&format!(
                    "warning: cannot handle signal {sig} ({e}); it will end the run without finishing the log"
                ));
            }
        }
        Self { stop, which }
    }

    /// The signal that stopped the run, if any.
    pub fn received(&self) -> Option<i32> {
        match self.which.load(Ordering::SeqCst) {
            0 => None,
            s => i32::try_from(s).ok(),
        }
    }
}

/// The exit code of a run stopped by `signal` (128 + its number; 130 when unknown).
pub fn exit_code(signal: Option<i32>) -> u8 {
    signal
        .and_then(|s| u8::try_from(128 + s).ok())
        .unwrap_or(130)
}

/// The signal's name (`SIGINT`, …) for messages.
pub fn name(signal: Option<i32>) -> &'static str {
    match signal {
        Some(SIGINT) => "SIGINT (Ctrl-C)",
        Some(SIGTERM) => "SIGTERM",
        Some(SIGHUP) => "SIGHUP",
        _ => "a stop request",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes() {
        assert_eq!(exit_code(Some(SIGINT)), 130);
        assert_eq!(exit_code(Some(SIGTERM)), 143);
        assert_eq!(exit_code(Some(SIGHUP)), 129);
        assert_eq!(exit_code(None), 130);
    }
}
