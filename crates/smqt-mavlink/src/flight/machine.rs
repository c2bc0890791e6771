//! The flight's state machine. Pure: the caller passes the time and what it observed
//! ([`Observation`]), the machine answers with the commands to send (through a callback) and
//! what to stream ([`Output`]). Every transition is kept with its time and reason
//! ([`Machine::transitions`]).
//!
//! ```text
//! Preflight ─(all heartbeats and attitudes fresh, mocap fresh, batteries ≥ min, tool in the geofence)→
//! Arm ─(every ARM acked and every heartbeat armed)→
//! Stream ─(warmup_s of setpoints: PX4 wants ≥ 1 s before offboard)→
//! Offboard ─(every SET_MODE acked and every heartbeat in the external mode)→
//! RampUp ─(ramp_s, from the measured rest pose to the reference's start)→
//! Mission ─(mission_s)→ RampDown ─(ramp_s, back to the rest pose)→
//! Disarm ─(every DISARM acked, or the vehicle sent to its land mode)→ Done
//!
//! any phase ─(abort cause)→ Abort(reason) ─(every vehicle's land mode acked or given up)→ Aborted
//! ```
//!
//! **Abort causes** ([`AbortReason`]): tip error or tool tilt past its bound (from Stream on:
//! earlier the tool rests and nothing commands it), the tool outside the geofence, mocap staler
//! than its timeout, a vehicle's link staler than its timeout, a stop request (Ctrl-C), a
//! command refused or unanswered, a vehicle leaving the external mode during the flight
//! (its own failsafe), a non-finite setpoint, a phase that waited longer than its timeout.
//! On abort every vehicle is sent its autopilot's land mode (PX4 AUTO.LAND, ArduPilot LAND) with
//! retries, and the stream stops (a vehicle that misses its land command leaves offboard on the
//! stream's loss: PX4's `COM_OBL_RC_ACT`, ArduPilot's `GUID_TIMEOUT`).
//!
//! Streaming: from Stream to RampDown the caller sends every vehicle its setpoint each tick;
//! in Preflight, Arm, Disarm and after an abort it does not.

use mavlink::dialects::common::{MavMessage, COMMAND_LONG_DATA};

use crate::autopilot::{Autopilot, Command, CommandStep, CommandTracker, Mode, VehicleStatus};

/// Where a flight is.
#[derive(Clone, Debug, PartialEq)]
pub enum Phase {
    /// Waiting for every precondition.
    Preflight,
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
    /// Disarming.
    Disarm,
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
            Phase::Arm => "arm",
            Phase::Stream => "stream",
            Phase::Offboard => "offboard",
            Phase::RampUp => "ramp-up",
            Phase::Mission => "mission",
            Phase::RampDown => "ramp-down",
            Phase::Disarm => "disarm",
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

/// What the caller knows about one vehicle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VehicleObservation {
    /// Seconds since its last heartbeat (`None`: never).
    pub heartbeat_age_s: Option<f64>,
    /// Seconds since its last attitude (`None`: never).
    pub attitude_age_s: Option<f64>,
    /// Its last heartbeat's status.
    pub status: Option<VehicleStatus>,
    /// Battery voltage (V), if reported.
    pub battery_v: Option<f64>,
}

/// One tick's inputs.
#[derive(Clone, Copy, Debug)]
pub struct Observation<'a> {
    /// Now (s).
    pub t: f64,
    /// Seconds since the last mocap sample (`None`: never).
    pub mocap_age_s: Option<f64>,
    /// The tool's centre of mass (NED m), when measured.
    pub tool_position: Option<[f64; 3]>,
    /// Tip error against the active reference (m).
    pub tip_error: f64,
    /// Tool tilt against the active reference (deg).
    pub tilt_deg: f64,
    /// All this tick's setpoints were finite.
    pub setpoints_finite: bool,
    /// The vehicles.
    pub vehicles: &'a [VehicleObservation],
    /// A stop request, with its name.
    pub stop: Option<&'a str>,
}

/// The limits and times the machine works with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Largest tip error (m).
    pub max_tip_error: f64,
    /// Largest tilt (deg).
    pub max_tilt_deg: f64,
    /// Geofence corners (NED m).
    pub geofence: ([f64; 3], [f64; 3]),
    /// Mocap staleness limit (s).
    pub mocap_timeout_s: f64,
    /// Link staleness limit (s): the newest attitude message's age.
    pub link_timeout_s: f64,
    /// Heartbeat staleness limit (s; heartbeats come at 1 Hz).
    pub heartbeat_timeout_s: f64,
    /// Lowest battery (V; 0: unchecked).
    pub min_battery_v: f64,
    /// Setpoints streamed before offboard (s).
    pub warmup_s: f64,
    /// Ramp time (s).
    pub ramp_s: f64,
    /// Mission time (s).
    pub mission_s: f64,
    /// Preflight wait (s).
    pub preflight_timeout_s: f64,
    /// Command ack timeout (s).
    pub command_timeout_s: f64,
    /// Attempts per command.
    pub command_attempts: u8,
    /// Wait for vehicle state after the acks (s).
    pub state_timeout_s: f64,
}

/// What the reference is this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ReferencePlan {
    /// Hold the rest pose.
    Rest,
    /// Ramp up, `t` s into it.
    RampUp(f64),
    /// The mission reference at `t` s.
    Mission(f64),
    /// Ramp down, `t` s into it.
    RampDown(f64),
}

/// One tick's answer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output {
    /// Send the setpoints this tick.
    pub stream: bool,
    /// The reference to use.
    pub reference: ReferencePlan,
}

/// The flight's state machine for `autopilots.len()` vehicles.
#[derive(Debug)]
pub struct Machine {
    limits: Limits,
    autopilots: Vec<Autopilot>,
    targets: Vec<(u8, u8)>,
    us: (u8, u8),
    phase: Phase,
    since: f64,
    trackers: Vec<Option<CommandTracker>>,
    acked: Vec<bool>,
    transitions: Vec<Transition>,
}

impl Machine {
    /// A machine for vehicles `targets` (system, component) running `autopilots`; `us` is our
    /// (system, component) for acknowledgements.
    pub fn new(
        limits: Limits,
        autopilots: Vec<Autopilot>,
        targets: Vec<(u8, u8)>,
        us: (u8, u8),
    ) -> Self {
        let n = autopilots.len();
        Self {
            limits,
            autopilots,
            targets,
            us,
            phase: Phase::Preflight,
            since: 0.0,
            trackers: vec![None; n],
            acked: vec![false; n],
            transitions: Vec::new(),
        }
    }

    /// The phase.
    pub fn phase(&self) -> &Phase {
        &self.phase
    }

    /// True while a command is still being sent or awaited (after a final phase too: the
    /// caller keeps ticking until the land commands are through).
    pub fn pending(&self) -> bool {
        self.trackers.iter().flatten().any(|t| !t.is_done())
    }

    /// Every transition so far.
    pub fn transitions(&self) -> &[Transition] {
        &self.transitions
    }

    /// Feeds an accepted message from vehicle `index` (acks) at `t`.
    pub fn on_message(&mut self, index: usize, m: &MavMessage, t: f64) {
        if let (MavMessage::COMMAND_ACK(a), Some(Some(tr))) = (m, self.trackers.get_mut(index)) {
            tr.on_ack(a, self.us, t);
        }
    }

    fn go(&mut self, t: f64, to: Phase, reason: impl Into<String>) {
        self.transitions.push(Transition {
            t,
            from: self.phase.name(),
            to: to.name(),
            reason: reason.into(),
        });
        self.phase = to;
        self.since = t;
        for tr in &mut self.trackers {
            *tr = None;
        }
        for a in &mut self.acked {
            *a = false;
        }
    }

    fn abort(&mut self, t: f64, reason: AbortReason) {
        let text = reason.to_string();
        self.go(t, Phase::Abort(reason), text);
        self.start_commands(Command::SetMode(Mode::Land));
    }

    fn start_commands(&mut self, command: Command) {
        let l = self.limits;
        for (i, tr) in self.trackers.iter_mut().enumerate() {
            let (Some(&ap), Some(&target)) = (self.autopilots.get(i), self.targets.get(i)) else {
                continue;
            };
            *tr = Some(CommandTracker::new(
                command,
                ap,
                target,
                l.command_timeout_s,
                l.command_attempts,
            ));
        }
    }

    /// Runs the command trackers: sends through `send(index, command)`; returns `Err(index,
    /// what)` for the first failure, and whether every command is accepted.
    fn run_commands(
        &mut self,
        t: f64,
        send: &mut dyn FnMut(usize, COMMAND_LONG_DATA),
    ) -> Result<bool, (usize, String)> {
        let mut all = true;
        for (i, tr) in self.trackers.iter_mut().enumerate() {
            let Some(tr) = tr else {
                continue;
            };
            match tr.poll(t) {
                CommandStep::Send(c) => {
                    send(i, c);
                    all = false;
                }
                CommandStep::Wait => all = false,
                CommandStep::Accepted => {
                    if let Some(a) = self.acked.get_mut(i) {
                        *a = true;
                    }
                }
                CommandStep::Failed(r) => {
                    let what = match r {
                        Some(r) => format!("{:?} refused ({r:?})", tr.command),
                        None => format!(
                            "{:?} unanswered after {} attempts",
                            tr.command,
                            tr.attempts_made()
                        ),
                    };
                    return Err((i, what));
                }
            }
        }
        Ok(all)
    }

    /// The first safety violation in `o`, if any (`flying`: tip and tilt are checked).
    fn violation(&self, o: &Observation<'_>, flying: bool) -> Option<AbortReason> {
        let l = &self.limits;
        if let Some(s) = o.stop {
            return Some(AbortReason::Stopped(s.to_owned()));
        }
        let age = o.mocap_age_s.unwrap_or(f64::INFINITY);
        if age.is_nan() || age > l.mocap_timeout_s {
            return Some(AbortReason::MocapStale(age));
        }
        for (i, v) in o.vehicles.iter().enumerate() {
            // the attitude stream against the link timeout, the 1-Hz heartbeat against its own
            let att = v.attitude_age_s.unwrap_or(f64::INFINITY);
            let hb = v.heartbeat_age_s.unwrap_or(f64::INFINITY);
            if att.is_nan() || att > l.link_timeout_s {
                return Some(AbortReason::LinkLost(i, att));
            }
            if hb.is_nan() || hb > l.heartbeat_timeout_s {
                return Some(AbortReason::LinkLost(i, hb));
            }
        }
        if let Some(p) = o.tool_position {
            let (lo, hi) = l.geofence;
            if (0..3).any(|k| !(p[k] >= lo[k] && p[k] <= hi[k])) {
                return Some(AbortReason::Geofence(p));
            }
        }
        if flying {
            if o.tip_error.is_nan() || o.tip_error > l.max_tip_error {
                return Some(AbortReason::TipError(o.tip_error));
            }
            if o.tilt_deg.is_nan() || o.tilt_deg > l.max_tilt_deg {
                return Some(AbortReason::Tilt(o.tilt_deg));
            }
            if !o.setpoints_finite {
                return Some(AbortReason::NonFinite);
            }
        }
        None
    }

    /// One tick at `o.t`: checks, transitions, commands (through `send`).
    pub fn step(
        &mut self,
        o: &Observation<'_>,
        send: &mut dyn FnMut(usize, COMMAND_LONG_DATA),
    ) -> Output {
        let t = o.t;
        let l = self.limits;
        let elapsed = t - self.since;
        match self.phase.clone() {
            Phase::Preflight => {
                if let Some(s) = o.stop {
                    self.abort(t, AbortReason::Stopped(s.to_owned()));
                } else {
                    match self.preflight_missing(o) {
                        None => {
                            self.go(t, Phase::Arm, "every heartbeat, attitude and mocap fresh; batteries and geofence ok");
                            self.start_commands(Command::Arm(true));
                        }
                        Some(what) if elapsed > l.preflight_timeout_s => {
                            self.abort(t, AbortReason::Timeout("preflight", what));
                        }
                        Some(_) => {}
                    }
                }
            }
            Phase::Arm | Phase::Offboard | Phase::Disarm => {
                let flying = !matches!(self.phase, Phase::Arm);
                if let Some(r) = self.violation(o, flying && !matches!(self.phase, Phase::Disarm)) {
                    self.abort(t, r);
                } else {
                    match self.run_commands(t, send) {
                        Err((i, what)) => {
                            if matches!(self.phase, Phase::Disarm) {
                                // a vehicle that will not disarm is sent to its land mode
                                self.go(t, Phase::Done, format!("vehicle {i}: {what}; landing it"));
                                self.start_commands(Command::SetMode(Mode::Land));
                                let _ = self.run_commands(t, send);
                            } else {
                                self.abort(t, AbortReason::CommandFailed(i, what));
                            }
                        }
                        Ok(acked) => self.after_acks(o, acked, elapsed),
                    }
                }
            }
            Phase::Stream => {
                if let Some(r) = self.violation(o, true) {
                    self.abort(t, r);
                } else if elapsed >= l.warmup_s {
                    self.go(
                        t,
                        Phase::Offboard,
                        format!("{elapsed:.2} s of setpoints streamed"),
                    );
                    self.start_commands(Command::SetMode(Mode::External));
                }
            }
            Phase::RampUp | Phase::Mission | Phase::RampDown => {
                if let Some(r) = self.violation(o, true) {
                    self.abort(t, r);
                } else if let Some(i) = o
                    .vehicles
                    .iter()
                    .position(|v| v.status.is_some_and(|s| !s.external || !s.armed))
                {
                    self.abort(t, AbortReason::LeftMode(i));
                } else {
                    let next = match self.phase {
                        Phase::RampUp if elapsed >= l.ramp_s => {
                            Some((Phase::Mission, "ramp up done"))
                        }
                        Phase::Mission if elapsed >= l.mission_s => {
                            Some((Phase::RampDown, "mission time over"))
                        }
                        Phase::RampDown if elapsed >= l.ramp_s => {
                            Some((Phase::Disarm, "back at the rest pose"))
                        }
                        _ => None,
                    };
                    if let Some((p, why)) = next {
                        let disarm = matches!(p, Phase::Disarm);
                        self.go(t, p, why);
                        if disarm {
                            self.start_commands(Command::Arm(false));
                        }
                    }
                }
            }
            Phase::Abort(reason) => match self.run_commands(t, send) {
                Ok(true) => self.go(
                    t,
                    Phase::Aborted(reason),
                    "every vehicle acknowledged its land mode",
                ),
                Ok(false) => {}
                Err((i, what)) => {
                    // give up on that vehicle, keep sending to the others
                    if let Some(tr) = self.trackers.get_mut(i) {
                        *tr = None;
                    }
                    self.transitions.push(Transition {
                        t,
                        from: "abort",
                        to: "abort",
                        reason: format!("vehicle {i}: {what}"),
                    });
                    if self.trackers.iter().all(|x| x.is_none()) {
                        self.go(t, Phase::Aborted(reason), "land commands sent");
                    }
                }
            },
            Phase::Done | Phase::Aborted(_) => {
                let _ = self.run_commands(t, send);
            }
        }
        let elapsed = t - self.since;
        let (stream, reference) = match self.phase {
            Phase::Stream | Phase::Offboard => (true, ReferencePlan::Rest),
            Phase::RampUp => (true, ReferencePlan::RampUp(elapsed)),
            Phase::Mission => (true, ReferencePlan::Mission(elapsed)),
            Phase::RampDown => (true, ReferencePlan::RampDown(elapsed)),
            _ => (false, ReferencePlan::Rest),
        };
        Output { stream, reference }
    }

    /// After the phase's commands: move on when every vehicle's heartbeat agrees.
    fn after_acks(&mut self, o: &Observation<'_>, acked: bool, elapsed: f64) {
        let t = o.t;
        let all = |f: &dyn Fn(&VehicleStatus) -> bool| {
            o.vehicles.iter().all(|v| v.status.as_ref().is_some_and(f))
        };
        match self.phase {
            Phase::Arm if acked && all(&|s| s.armed) => {
                self.go(t, Phase::Stream, "every vehicle armed (acked, heartbeat)");
            }
            Phase::Offboard if acked && all(&|s| s.external && s.armed) => {
                self.go(
                    t,
                    Phase::RampUp,
                    "every vehicle in its external-attitude mode",
                );
            }
            Phase::Disarm if acked && all(&|s| !s.armed) => {
                self.go(t, Phase::Done, "every vehicle disarmed");
            }
            _ if elapsed
                > self.limits.state_timeout_s
                    + self.limits.command_timeout_s * f64::from(self.limits.command_attempts) =>
            {
                let name = self.phase.name();
                if matches!(self.phase, Phase::Disarm) {
                    self.go(
                        t,
                        Phase::Done,
                        "disarm not confirmed by every heartbeat; landing them",
                    );
                    self.start_commands(Command::SetMode(Mode::Land));
                } else {
                    self.abort(
                        t,
                        AbortReason::Timeout(
                            name,
                            "vehicle state did not follow the acknowledged command".into(),
                        ),
                    );
                }
            }
            _ => {}
        }
    }

    /// What preflight still misses, or `None`.
    fn preflight_missing(&self, o: &Observation<'_>) -> Option<String> {
        let l = &self.limits;
        if !o.mocap_age_s.is_some_and(|a| a <= l.mocap_timeout_s) {
            return Some("no fresh mocap".into());
        }
        for (i, v) in o.vehicles.iter().enumerate() {
            if !v
                .heartbeat_age_s
                .is_some_and(|a| a <= l.heartbeat_timeout_s)
            {
                return Some(format!("vehicle {i}: no heartbeat"));
            }
            if !v.attitude_age_s.is_some_and(|a| a <= l.link_timeout_s) {
                return Some(format!("vehicle {i}: no attitude"));
            }
            if l.min_battery_v > 0.0 && !v.battery_v.is_some_and(|b| b >= l.min_battery_v) {
                return Some(format!("vehicle {i}: battery below {} V", l.min_battery_v));
            }
        }
        match o.tool_position {
            Some(p) if (0..3).all(|k| p[k] >= l.geofence.0[k] && p[k] <= l.geofence.1[k]) => None,
            Some(_) => Some("tool outside the geofence".into()),
            None => Some("no tool position".into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{MavCmd, MavResult, COMMAND_ACK_DATA};

    /// The default `[safety]` and `[flight]` (smqt-mavlink's flight file), a 5-s mission, and
    /// shorter preflight and state waits than the defaults (10 s, 3 s) to keep the scripted
    /// fleets short.
    fn limits() -> Limits {
        use crate::flight::config::{limits, FlightSection, SafetySpec};
        Limits {
            preflight_timeout_s: 3.0,
            state_timeout_s: 2.0,
            ..limits(&SafetySpec::default(), &FlightSection::default(), 5.0)
        }
    }

    /// A scripted fleet of two PX4 vehicles that ack and obey every command (no sockets).
    struct Fake {
        m: Machine,
        status: [VehicleStatus; 2],
        obs: [VehicleObservation; 2],
        mocap_age: Option<f64>,
        position: [f64; 3],
        tip_error: f64,
        tilt: f64,
        finite: bool,
        stop: Option<&'static str>,
        obey: bool,
        sent: Vec<(usize, COMMAND_LONG_DATA)>,
    }

    impl Fake {
        fn new() -> Self {
            let s = VehicleStatus {
                armed: false,
                external: false,
                landing: false,
            };
            let v = VehicleObservation {
                heartbeat_age_s: Some(0.05),
                attitude_age_s: Some(0.01),
                status: Some(s),
                battery_v: Some(16.0),
            };
            Self {
                m: Machine::new(
                    limits(),
                    vec![Autopilot::Px4; 2],
                    vec![(1, 1), (2, 1)],
                    (245, 191),
                ),
                status: [s; 2],
                obs: [v; 2],
                mocap_age: Some(0.01),
                position: [0.0, 0.0, -1.0],
                tip_error: 0.01,
                tilt: 1.0,
                finite: true,
                stop: None,
                obey: true,
                sent: Vec::new(),
            }
        }

        fn tick(&mut self, t: f64) -> Output {
            for (o, s) in self.obs.iter_mut().zip(self.status) {
                o.status = Some(s);
            }
            let obs = self.obs;
            let o = Observation {
                t,
                mocap_age_s: self.mocap_age,
                tool_position: Some(self.position),
                tip_error: self.tip_error,
                tilt_deg: self.tilt,
                setpoints_finite: self.finite,
                vehicles: &obs,
                stop: self.stop,
            };
            let mut out = Vec::new();
            let r = self.m.step(&o, &mut |i, c| out.push((i, c)));
            for (i, c) in out {
                self.sent.push((i, c.clone()));
                if !self.obey {
                    continue;
                }
                // the vehicle obeys and acks
                let s = &mut self.status[i];
                match c.command {
                    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => s.armed = c.param1 == 1.0,
                    MavCmd::MAV_CMD_DO_SET_MODE => {
                        s.external = c.param2 == 6.0;
                        s.landing = c.param2 == 4.0 && c.param3 == 6.0;
                    }
                    _ => {}
                }
                let ack = COMMAND_ACK_DATA {
                    command: c.command,
                    result: MavResult::MAV_RESULT_ACCEPTED,
                    target_system: 245,
                    target_component: 191,
                    ..Default::default()
                };
                self.m.on_message(i, &MavMessage::COMMAND_ACK(ack), t);
            }
            r
        }

        /// Ticks at 100 Hz from `t0` to `t1`.
        fn run(&mut self, t0: f64, t1: f64) -> f64 {
            let mut t = t0;
            while t < t1 && !self.m.phase().is_final() {
                self.tick(t);
                t += 0.01;
            }
            t
        }

        fn names(&self) -> Vec<&'static str> {
            self.m.transitions().iter().map(|x| x.to).collect()
        }
    }

    #[test]
    fn a_nominal_flight_visits_every_phase_in_order() {
        let mut f = Fake::new();
        let mut streamed = 0;
        let mut t = 0.0;
        while t < 30.0 && !f.m.phase().is_final() {
            if f.tick(t).stream {
                streamed += 1;
            }
            t += 0.01;
        }
        assert_eq!(
            f.names(),
            [
                "arm",
                "stream",
                "offboard",
                "ramp-up",
                "mission",
                "ramp-down",
                "disarm",
                "done"
            ]
        );
        // stream ≥ warmup before offboard was asked: the first SET_MODE comes ≥ 1.2 s after arm
        let tr = f.m.transitions();
        assert!(tr[2].t - tr[1].t >= 1.2 - 1e-9);
        assert!(streamed as f64 * 0.01 >= 10.0, "{streamed}");
        assert!(f.status.iter().all(|s| !s.armed));
    }

    fn aborts_with(setup: impl Fn(&mut Fake), expect: impl Fn(&AbortReason) -> bool) {
        let mut f = Fake::new();
        // fly into the mission
        let t = f.run(0.0, 5.5);
        assert_eq!(f.m.phase(), &Phase::Mission, "{:?}", f.m.transitions());
        setup(&mut f);
        let before = f.sent.len();
        f.run(t, t + 3.0);
        let Phase::Aborted(r) = f.m.phase() else {
            panic!("{:?}", f.m.phase());
        };
        assert!(expect(r), "{r:?}");
        // every vehicle was sent its land mode (PX4 AUTO.LAND: main 4, sub 6)
        for i in 0..2 {
            assert!(f.sent[before..].iter().any(|(j, c)| *j == i
                && c.command == MavCmd::MAV_CMD_DO_SET_MODE
                && (c.param2, c.param3) == (4.0, 6.0)));
        }
        assert!(f.names().contains(&"abort"));
        // the transition says why
        let abort = f.m.transitions().iter().find(|x| x.to == "abort").unwrap();
        assert!(!abort.reason.is_empty());
    }

    #[test]
    fn every_abort_cause_lands_every_vehicle() {
        aborts_with(
            |f| f.tip_error = 0.5,
            |r| matches!(r, AbortReason::TipError(_)),
        );
        aborts_with(|f| f.tilt = 40.0, |r| matches!(r, AbortReason::Tilt(_)));
        aborts_with(
            |f| f.position = [0.0, 0.0, 1.0],
            |r| matches!(r, AbortReason::Geofence(_)),
        );
        aborts_with(
            |f| f.mocap_age = Some(0.5),
            |r| matches!(r, AbortReason::MocapStale(_)),
        );
        aborts_with(
            |f| f.mocap_age = None,
            |r| matches!(r, AbortReason::MocapStale(a) if a.is_infinite()),
        );
        aborts_with(
            |f| f.obs[1].heartbeat_age_s = Some(3.6),
            |r| matches!(r, AbortReason::LinkLost(1, _)),
        );
        aborts_with(
            |f| f.obs[0].attitude_age_s = None,
            |r| matches!(r, AbortReason::LinkLost(0, _)),
        );
        aborts_with(
            |f| f.stop = Some("SIGINT"),
            |r| matches!(r, AbortReason::Stopped(s) if s == "SIGINT"),
        );
        aborts_with(
            |f| f.finite = false,
            |r| matches!(r, AbortReason::NonFinite),
        );
        aborts_with(
            |f| f.status[1].external = false,
            |r| matches!(r, AbortReason::LeftMode(1)),
        );
        aborts_with(
            |f| f.tip_error = f64::NAN,
            |r| matches!(r, AbortReason::TipError(_)),
        );
    }

    #[test]
    fn refused_or_unanswered_commands_abort() {
        // nobody answers: the arm command is retried 3 times then the flight aborts
        let mut f = Fake::new();
        f.obey = false;
        f.run(0.0, 10.0);
        let arms = f
            .sent
            .iter()
            .filter(|(_, c)| c.command == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM)
            .count();
        assert_eq!(arms, 6, "3 attempts × 2 vehicles");
        assert!(matches!(f.m.transitions()[1].to, "abort"));
        assert!(matches!(
            f.m.phase(),
            Phase::Aborted(AbortReason::CommandFailed(_, _))
        ));
    }

    #[test]
    fn preflight_waits_then_times_out() {
        let mut f = Fake::new();
        f.obs[1].heartbeat_age_s = None;
        f.run(0.0, 2.0);
        assert_eq!(f.m.phase(), &Phase::Preflight);
        f.run(2.0, 5.0);
        assert!(
            matches!(f.m.phase(), Phase::Aborted(AbortReason::Timeout("preflight", w)) if w.contains("vehicle 1"))
        );
        // ctrl-c in preflight
        let mut f = Fake::new();
        f.mocap_age = None;
        f.stop = Some("SIGINT");
        f.run(0.0, 1.0);
        assert!(matches!(
            f.m.phase(),
            Phase::Aborted(AbortReason::Stopped(_))
        ));
    }

    #[test]
    fn link_loss_during_stream_aborts_before_offboard() {
        let mut f = Fake::new();
        let t = f.run(0.0, 0.5);
        assert_eq!(f.m.phase(), &Phase::Stream);
        f.obs[0].attitude_age_s = Some(1.0);
        f.run(t, t + 1.0);
        assert!(matches!(
            f.m.phase(),
            Phase::Aborted(AbortReason::LinkLost(0, _))
        ));
        assert!(!f
            .sent
            .iter()
            .any(|(_, c)| c.command == MavCmd::MAV_CMD_DO_SET_MODE && c.param2 == 6.0));
    }
}
