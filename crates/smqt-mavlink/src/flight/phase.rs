//! What a flight's state machine ([`super::machine::Machine`]) moves through: its phases, why it
//! aborts, and the transitions it keeps for the log.

/// Where a flight is.
#[derive(Clone, Debug, PartialEq)]
pub enum Phase {
    /// Waiting for every precondition.
    Preflight,
    /// Asking the vehicles that arm in it (ArduPilot) for the external mode, disarmed.
    Mode,
    /// Arming every vehicle.
    Arm,
    /// Streaming setpoints before offboard.
    Stream,
    /// Asking every vehicle for its external-attitude mode.
    Offboard,
    /// Ramping from the rest pose to the reference.
    RampUp,
    /// Flying the reference.
    Mission,
    /// Ramping back to the rest pose.
    RampDown,
    /// Ramping the thrust down to zero on the rest pose.
    ThrustDown,
    /// Disarming.
    Disarm,
    /// A disarm was refused: the armed vehicles were sent their land mode; waiting until every
    /// heartbeat says disarmed.
    Landing,
    /// Finished normally.
    Done,
    /// Sending every vehicle to its land mode.
    Abort(AbortReason),
    /// Every land command acked or given up.
    Aborted(AbortReason),
}

impl Phase {
    /// Short name for logs.
    pub fn name(&self) -> &'static str {
        match self {
            Phase::Preflight => "preflight",
            Phase::Mode => "mode",
            Phase::Arm => "arm",
            Phase::Stream => "stream",
            Phase::Offboard => "offboard",
            Phase::RampUp => "ramp-up",
            Phase::Mission => "mission",
            Phase::RampDown => "ramp-down",
            Phase::ThrustDown => "thrust-down",
            Phase::Disarm => "disarm",
            Phase::Landing => "landing",
            Phase::Done => "done",
            Phase::Abort(_) => "abort",
            Phase::Aborted(_) => "aborted",
        }
    }

    /// True once the flight is over (Done or Aborted).
    pub fn is_final(&self) -> bool {
        matches!(self, Phase::Done | Phase::Aborted(_))
    }
}

/// Why a flight was aborted.
#[derive(Clone, Debug, PartialEq)]
pub enum AbortReason {
    /// Tip error (m) past the bound.
    TipError(f64),
    /// Tool tilt (deg) past the bound.
    Tilt(f64),
    /// The tool's centre of mass outside the geofence (its position, NED m).
    Geofence([f64; 3]),
    /// No mocap sample for this long (s; infinite: never one).
    MocapStale(f64),
    /// Vehicle `index`'s link silent for this long (s).
    LinkLost(usize, f64),
    /// A stop request (signal).
    Stopped(String),
    /// Vehicle `index` refused or did not answer a command.
    CommandFailed(usize, String),
    /// Vehicle `index` left the external mode.
    LeftMode(usize),
    /// A non-finite setpoint.
    NonFinite,
    /// A phase waited too long (its name and what was missing).
    Timeout(&'static str, String),
}

impl core::fmt::Display for AbortReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            AbortReason::TipError(e) => write!(f, "tip error {e:.3} m past safety.max_tip_error"),
            AbortReason::Tilt(d) => write!(f, "tool tilt {d:.1} deg past safety.max_tilt_deg"),
            AbortReason::Geofence(p) => write!(
                f,
                "tool at [{:.2}, {:.2}, {:.2}] m outside the geofence",
                p[0], p[1], p[2]
            ),
            AbortReason::MocapStale(a) => write!(f, "mocap stale for {a:.3} s"),
            AbortReason::LinkLost(i, a) => write!(f, "vehicle {i}: link silent for {a:.3} s"),
            AbortReason::Stopped(s) => write!(f, "stopped by {s}"),
            AbortReason::CommandFailed(i, what) => write!(f, "vehicle {i}: {what}"),
            AbortReason::LeftMode(i) => write!(f, "vehicle {i} left the external mode"),
            AbortReason::NonFinite => write!(f, "a setpoint was not finite"),
            AbortReason::Timeout(phase, what) => write!(f, "{phase} timed out: {what}"),
        }
    }
}

/// One transition, for the log.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    /// When (s, the caller's clock).
    pub t: f64,
    /// From.
    pub from: &'static str,
    /// To.
    pub to: &'static str,
    /// Why.
    pub reason: String,
}
