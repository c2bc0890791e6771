//! Serving a SITL until its end: real-time pacing or lock-step ([`serve`]).
//!
//! - [`ClockMode::RealTime`]: period $k$ is taken when the wall clock since start reaches
//!   $k\,T_c$; between periods the sockets are polled every [`IDLE_SLEEP`]. When the SITL is more
//!   than [`MAX_LAG`] behind (a slow machine), the periods it missed are skipped: the schedule
//!   moves on and `overruns` counts them (the SITL clock then runs slower than the wall clock).
//! - [`ClockMode::LockStep`]: a period is taken on every complete setpoint round and for every
//!   `MAV_CMD_USER_1` step request (see the module doc of [`super`]); the loop polls every
//!   [`IDLE_SLEEP`] otherwise. With `duration`, it ends at that SITL clock; a lock-step SITL that
//!   nobody drives ends only on `stop` (or the `idle_timeout`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use smqt_sim::record::Recorder;

use super::plant::StepEvent;
use super::vehicle::VehicleNote;
use super::Sitl;

/// Sleep between polls when there is nothing to do.
pub const IDLE_SLEEP: Duration = Duration::from_micros(250);
/// Largest lag of a real-time SITL behind the wall clock before it skips periods (s).
pub const MAX_LAG: f64 = 0.25;

/// How the SITL clock advances.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClockMode {
    /// Paced by the wall clock.
    RealTime,
    /// One period per setpoint round or step request.
    LockStep,
}

/// When to stop serving.
#[derive(Clone, Debug, Default)]
pub struct ServeLimits {
    /// Stop at this SITL clock (s).
    pub duration: Option<f64>,
    /// Stop when raised (Ctrl-C).
    pub stop: Option<std::sync::Arc<AtomicBool>>,
    /// Lock-step: stop after this much wall time without a period.
    pub idle_timeout: Option<Duration>,
}

impl ServeLimits {
    /// Whether the stop flag was raised.
    pub fn stop_requested(&self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
    }
}

/// Why serving ended, and what it counted.
#[derive(Clone, Debug, PartialEq)]
pub struct ServeReport {
    /// `duration`, `stopped`, `idle`.
    pub ended_by: &'static str,
    /// Periods skipped by a real-time SITL that fell behind.
    pub overruns: u64,
    /// The plant's failure, if it failed.
    pub crash: Option<String>,
    /// Wall time served (s).
    pub wall: f64,
    /// Every endpoint's counters at the end.
    pub stats: super::SitlStats,
}

/// Serves `sitl` with `mode` until `limits`; every note (mode changes, failsafes, plant events)
/// is passed to `on_note` as it happens.
pub fn serve<const N: usize>(
    sitl: &mut Sitl<N>,
    mode: ClockMode,
    limits: &ServeLimits,
    recorder: &mut dyn Recorder,
    on_note: &mut dyn FnMut(&VehicleNote),
) -> ServeReport {
    let start = Instant::now();
    let mut overruns = 0u64;
    let mut crash = None;
    let mut pending_steps = 0u64;
    let mut last_progress = Instant::now();
    // real time: the wall time (s since start) of the next period
    let mut next_at = 0.0f64;
    let ended_by = loop {
        if limits.stop_requested() {
            break "stopped";
        }
        if limits.duration.is_some_and(|d| sitl.clock() >= d - 1e-9) {
            break "duration";
        }
        let polled = sitl.poll();
        pending_steps = pending_steps.saturating_add(polled.step_requests);
        let take = match mode {
            ClockMode::RealTime => {
                let now = start.elapsed().as_secs_f64();
                if now - next_at > MAX_LAG {
                    let missed = ((now - next_at) / sitl.period()).floor() as u64;
                    overruns += missed;
                    next_at += missed as f64 * sitl.period();
                }
                now >= next_at
            }
            ClockMode::LockStep => {
                if polled.round_complete {
                    true
                } else if pending_steps > 0 {
                    pending_steps -= 1;
                    true
                } else {
                    false
                }
            }
        };
        if take {
            if let StepEvent::Crashed(why) = sitl.advance(recorder) {
                crash = Some(why);
            }
            next_at += sitl.period();
            last_progress = Instant::now();
            for n in sitl.take_notes() {
                on_note(&n);
            }
        } else {
            if mode == ClockMode::LockStep
                && limits
                    .idle_timeout
                    .is_some_and(|d| last_progress.elapsed() > d)
            {
                break "idle";
            }
            for n in sitl.take_notes() {
                on_note(&n);
            }
            std::thread::sleep(IDLE_SLEEP);
        }
    };
    ServeReport {
        ended_by,
        overruns,
        crash,
        wall: start.elapsed().as_secs_f64(),
        stats: sitl.stats(),
    }
}
