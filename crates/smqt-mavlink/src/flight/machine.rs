//! The flight's state machine. Pure: the caller passes the time and what it observed
//! ([`Observation`]), the machine answers with the commands to send (through a callback) and
//! what to stream ([`Output`]). Every transition is kept with its time and reason
//! ([`Machine::transitions`]).
//!
//! ```text
//! Preflight ─(all heartbeats and attitudes fresh, mocap fresh, batteries ≥ min, tool in the geofence;
//!             every vehicle's mode reported)→
//! Mode ─(ArduPilot vehicles only, disarmed: GUIDED_NOGPS acked and in every heartbeat)→
//! Arm ─(every ARM acked and every heartbeat armed)→
//! Stream ─(warmup_s of setpoints, the thrust ramped from idle (0) to the controller's;
//!          PX4 wants ≥ 1 s of them before offboard, ArduPilot takes them from here on)→
//! Offboard ─(PX4 vehicles only: every SET_MODE acked and every heartbeat in the external mode)→
//! RampUp ─(ramp_s, from the measured rest pose to the reference's start)→
//! Mission ─(mission_s)→ RampDown ─(ramp_s, back to the rest pose)→
//! ThrustDown ─(warmup_s, the thrust ramped to zero on the rest pose: the land detector)→
//! Disarm ─(every DISARM acked and every heartbeat disarmed)→ Done
//! Disarm ─(a disarm refused or unconfirmed: the vehicle thinks it flies)→
//! Landing ─(land mode sent to the armed ones; every heartbeat disarmed)→ Done
//! Landing ─(land_timeout_s with a vehicle still armed)→ Aborted (Timeout "landing")
//!
//! any phase ─(abort cause)→ Abort(reason) ─(every armed vehicle's land mode acked or given up)→ Aborted
//! ```
//! Which autopilot wants which order: [`Autopilot::mode_before_arming`]. Phases with nothing to
//! do for the fleet (Mode for PX4 only, Offboard for ArduPilot only) are skipped.
//!
//! **Abort causes** ([`AbortReason`]): tip error or tool tilt past its bound (from Stream on:
//! earlier the tool rests and nothing commands it), the tool outside the geofence, mocap staler
//! than its timeout, a vehicle's link staler than its timeout, a stop request (Ctrl-C), a
//! command refused or unanswered, a vehicle leaving the external mode during the flight
//! (its own failsafe), a non-finite setpoint, a phase that waited longer than its timeout.
//! On abort every vehicle that may be armed (one we sent an arm command to, or whose heartbeat
//! said armed) is sent its autopilot's land mode (PX4 AUTO.LAND, ArduPilot LAND) with retries,
//! and the stream stops (a vehicle that misses its land command leaves offboard on the
//! stream's loss: PX4's `COM_OBL_RC_ACT`, ArduPilot's `GUID_TIMEOUT`); a vehicle never armed is
//! sent nothing.
//!
//! Streaming: from Stream to ThrustDown the caller sends every vehicle its setpoint each tick,
//! its thrust scaled by [`Output::thrust_scale`]; in Preflight, Mode, Arm, Disarm, Landing and
//! after an abort it does not.

use mavlink::dialects::common::{MavMessage, COMMAND_LONG_DATA};

use crate::autopilot::{Autopilot, Command, CommandStep, CommandTracker, Mode, VehicleStatus};

// the phases, abort reasons and transitions the machine moves through (their own module)
pub use super::phase::{AbortReason, Phase, Transition};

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
    /// Setpoints streamed before offboard (s), the thrust ramped from idle over it; the
    /// thrust's ramp down at the end takes as long.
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
    /// Longest wait in Landing for every vehicle to disarm (s).
    pub land_timeout_s: f64,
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
    /// The factor on every setpoint's thrust, in [0, 1]: the ramp from idle in Stream (0 → 1),
    /// down in ThrustDown (1 → 0), else 1.
    pub thrust_scale: f64,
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
    /// In Abort: the vehicles whose land command was given up (refused or unanswered).
    land_given_up: Vec<usize>,
    acked: Vec<bool>,
    /// Per vehicle: an arm command was sent, or a heartbeat said armed (then it may need to land).
    may_be_armed: Vec<bool>,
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
            land_given_up: Vec::new(),
            acked: vec![false; n],
            may_be_armed: vec![false; n],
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

    /// Aborts: the land mode to every vehicle that may be armed; straight to Aborted if none.
    fn abort(&mut self, t: f64, reason: AbortReason) {
        let text = reason.to_string();
        self.go(t, Phase::Abort(reason.clone()), text);
        let armed = self.may_be_armed.clone();
        self.land_given_up.clear();
        if self.start_commands_for(Command::SetMode(Mode::Land), |i, _| armed[i]) == 0 {
            self.go(
                t,
                Phase::Aborted(reason),
                "no vehicle was armed: no land command sent",
            );
        }
    }

    fn start_commands(&mut self, command: Command) {
        self.start_commands_for(command, |_, _| true);
    }

    /// Starts `command` for the vehicles `which(index, autopilot)` selects; returns how many.
    fn start_commands_for(
        &mut self,
        command: Command,
        which: impl Fn(usize, Autopilot) -> bool,
    ) -> usize {
        let l = self.limits;
        let mut n = 0;
        for (i, tr) in self.trackers.iter_mut().enumerate() {
            let (Some(&ap), Some(&target)) = (self.autopilots.get(i), self.targets.get(i)) else {
                continue;
            };
            if !which(i, ap) {
                continue;
            }
            if command == Command::Arm(true) {
                if let Some(a) = self.may_be_armed.get_mut(i) {
                    *a = true;
                }
            }
            n += 1;
            *tr = Some(CommandTracker::new(
                command,
                ap,
                target,
                l.command_timeout_s,
                l.command_attempts,
            ));
        }
        n
    }

    /// Whether any vehicle wants its external mode before arming (ArduPilot).
    fn any_mode_first(&self) -> bool {
        self.autopilots.iter().any(|a| a.mode_before_arming())
    }

    /// Preflight passed: the vehicles that arm in their external mode are asked for it
    /// (Mode), or, with none, every vehicle is armed (Arm).
    fn after_preflight(&mut self, t: f64, modes: String) {
        let why = format!(
            "every heartbeat, attitude and mocap fresh; batteries and geofence ok; modes: {modes}"
        );
        if self.any_mode_first() {
            self.go(t, Phase::Mode, why);
            self.start_commands_for(Command::SetMode(Mode::External), |_, a| {
                a.mode_before_arming()
            });
        } else {
            self.go(t, Phase::Arm, why);
            self.start_commands(Command::Arm(true));
        }
    }

    /// Warm-up over: the vehicles not yet in their external mode (PX4) are asked for it
    /// (Offboard), or, with none, the ramp up starts.
    fn after_stream(&mut self, t: f64, elapsed: f64) {
        let why = format!("{elapsed:.2} s of setpoints streamed");
        if self.autopilots.iter().all(|a| a.mode_before_arming()) {
            self.go(
                t,
                Phase::RampUp,
                format!("{why}; every vehicle in its external-attitude mode since before arming"),
            );
        } else {
            self.go(t, Phase::Offboard, why);
            self.start_commands_for(Command::SetMode(Mode::External), |_, a| {
                !a.mode_before_arming()
            });
        }
    }

    /// A disarm was refused or not confirmed: the vehicles whose heartbeat still says armed are
    /// sent their land mode, and Landing watches until every one is disarmed.
    fn land_the_armed(&mut self, t: f64, o: &Observation<'_>, why: String) {
        let armed: Vec<bool> = o
            .vehicles
            .iter()
            .map(|v| v.status.is_none_or(|s| s.armed))
            .collect();
        self.go(
            t,
            Phase::Landing,
            format!("{why}; sending the armed ones their land mode"),
        );
        self.start_commands_for(Command::SetMode(Mode::Land), |i, _| {
            armed.get(i).copied().unwrap_or(true)
        });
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
        for (m, v) in self.may_be_armed.iter_mut().zip(o.vehicles) {
            *m |= v.status.is_some_and(|s| s.armed);
        }
        let elapsed = t - self.since;
        match self.phase.clone() {
            Phase::Preflight => {
                if let Some(s) = o.stop {
                    self.abort(t, AbortReason::Stopped(s.to_owned()));
                } else {
                    match self.preflight_missing(o) {
                        None => self.after_preflight(t, self.modes(o)),
                        Some(what) if elapsed > l.preflight_timeout_s => {
                            self.abort(t, AbortReason::Timeout("preflight", what));
                        }
                        Some(_) => {}
                    }
                }
            }
            Phase::Mode | Phase::Arm | Phase::Offboard | Phase::Disarm => {
                let flying = matches!(self.phase, Phase::Offboard);
                if let Some(r) = self.violation(o, flying) {
                    self.abort(t, r);
                } else {
                    match self.run_commands(t, send) {
                        Err((i, what)) => {
                            if matches!(self.phase, Phase::Disarm) {
                                // a vehicle that will not disarm thinks it flies: land it
                                self.land_the_armed(t, o, format!("vehicle {i}: {what}"));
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
                } else if let Some(i) = self.left_external(o, true) {
                    self.abort(t, AbortReason::LeftMode(i));
                } else if elapsed >= l.warmup_s {
                    self.after_stream(t, elapsed);
                }
            }
            Phase::RampUp | Phase::Mission | Phase::RampDown | Phase::ThrustDown => {
                // on the way down the tool settles on its rest: tip and tilt are not flown
                let flying = !matches!(self.phase, Phase::ThrustDown);
                if let Some(r) = self.violation(o, flying) {
                    self.abort(t, r);
                } else if let Some(i) = self.left_external(o, false) {
                    self.abort(t, AbortReason::LeftMode(i));
                } else {
                    let next = match self.phase {
                        Phase::RampUp if elapsed >= l.ramp_s => {
                            Some((Phase::Mission, "ramp up done"))
                        }
                        Phase::Mission if elapsed >= l.mission_s => {
                            Some((Phase::RampDown, "mission time over"))
                        }
                        Phase::RampDown if elapsed >= l.ramp_s => Some((
                            Phase::ThrustDown,
                            "back at the rest pose; ramping the thrust down",
                        )),
                        Phase::ThrustDown if elapsed >= l.warmup_s => {
                            Some((Phase::Disarm, "thrust at zero"))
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
            Phase::Landing => {
                let _ = self.run_commands(t, send);
                let armed: Vec<usize> = o
                    .vehicles
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| v.status.is_none_or(|s| s.armed))
                    .map(|(i, _)| i)
                    .collect();
                if armed.is_empty() {
                    self.go(
                        t,
                        Phase::Done,
                        "every vehicle disarmed (heartbeat) after landing",
                    );
                } else if elapsed > l.land_timeout_s {
                    let which: Vec<String> = armed.iter().map(|i| format!("vehicle {i}")).collect();
                    let reason = AbortReason::Timeout(
                        "landing",
                        format!(
                            "{} still armed after {:.1} s (flight.land_timeout_s)",
                            which.join(", "),
                            l.land_timeout_s
                        ),
                    );
                    self.go(t, Phase::Aborted(reason.clone()), reason.to_string());
                }
            }
            Phase::Abort(reason) => match self.run_commands(t, send) {
                Ok(true) => {
                    let why = if self.land_given_up.is_empty() {
                        "every vehicle acknowledged its land mode".to_string()
                    } else {
                        let gone: Vec<String> = self
                            .land_given_up
                            .iter()
                            .map(|i| format!("vehicle {i}"))
                            .collect();
                        format!(
                            "every other vehicle acknowledged its land mode ({} did not)",
                            gone.join(", ")
                        )
                    };
                    self.go(t, Phase::Aborted(reason), why);
                }
                Ok(false) => {}
                Err((i, what)) => {
                    // give up on that vehicle, keep sending to the others
                    if let Some(tr) = self.trackers.get_mut(i) {
                        *tr = None;
                    }
                    self.land_given_up.push(i);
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
        // the thrust ramps: linear in time over warmup_s (positive: validated)
        let up = (elapsed / l.warmup_s).clamp(0.0, 1.0);
        let (stream, reference, thrust_scale) = match self.phase {
            Phase::Stream => (true, ReferencePlan::Rest, up),
            Phase::Offboard => (true, ReferencePlan::Rest, 1.0),
            Phase::RampUp => (true, ReferencePlan::RampUp(elapsed), 1.0),
            Phase::Mission => (true, ReferencePlan::Mission(elapsed), 1.0),
            Phase::RampDown => (true, ReferencePlan::RampDown(elapsed), 1.0),
            Phase::ThrustDown => (true, ReferencePlan::Rest, 1.0 - up),
            _ => (false, ReferencePlan::Rest, 1.0),
        };
        Output {
            stream,
            reference,
            thrust_scale,
        }
    }

    /// The first vehicle whose heartbeat says it left its external mode or disarmed, among
    /// those that should be in it: from Stream on the ArduPilot ones (in it since before arming;
    /// `stream_only`), from RampUp on all.
    fn left_external(&self, o: &Observation<'_>, stream_only: bool) -> Option<usize> {
        o.vehicles.iter().enumerate().position(|(i, v)| {
            let should = !stream_only
                || self
                    .autopilots
                    .get(i)
                    .is_some_and(|a| a.mode_before_arming());
            should && v.status.is_some_and(|s| !s.external || !s.armed)
        })
    }

    /// Every vehicle's mode as its heartbeat says (`vehicle 0: STABILIZE, disarmed; …`).
    fn modes(&self, o: &Observation<'_>) -> String {
        let each: Vec<String> = o
            .vehicles
            .iter()
            .zip(&self.autopilots)
            .enumerate()
            .map(|(i, (v, ap))| match v.status {
                Some(s) => format!(
                    "vehicle {i}: {} {}",
                    ap.mode_name(s.custom_mode),
                    if s.armed { "armed" } else { "disarmed" }
                ),
                None => format!("vehicle {i}: no heartbeat"),
            })
            .collect();
        each.join(", ")
    }

    /// After the phase's commands: move on when every vehicle's heartbeat agrees.
    fn after_acks(&mut self, o: &Observation<'_>, acked: bool, elapsed: f64) {
        let t = o.t;
        let all = |f: &dyn Fn(&VehicleStatus) -> bool| {
            o.vehicles.iter().all(|v| v.status.as_ref().is_some_and(f))
        };
        let mode_first: Vec<bool> = self
            .autopilots
            .iter()
            .map(|a| a.mode_before_arming())
            .collect();
        let in_mode = o
            .vehicles
            .iter()
            .zip(&mode_first)
            .all(|(v, first)| !first || v.status.is_some_and(|s| s.external));
        match self.phase {
            Phase::Mode if acked && in_mode => {
                self.go(
                    t,
                    Phase::Arm,
                    "every ArduPilot vehicle in GUIDED_NOGPS (acked, heartbeat), disarmed",
                );
                self.start_commands(Command::Arm(true));
            }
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
                self.go(t, Phase::Done, "every vehicle disarmed (acked, heartbeat)");
            }
            _ if elapsed
                > self.limits.state_timeout_s
                    + self.limits.command_timeout_s * f64::from(self.limits.command_attempts) =>
            {
                let name = self.phase.name();
                if matches!(self.phase, Phase::Disarm) {
                    self.land_the_armed(t, o, "disarm not confirmed by every heartbeat".into());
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

    /// What preflight still misses (every missing item, `; `-separated), or `None`.
    fn preflight_missing(&self, o: &Observation<'_>) -> Option<String> {
        let l = &self.limits;
        let mut missing = Vec::new();
        if !o.mocap_age_s.is_some_and(|a| a <= l.mocap_timeout_s) {
            missing.push("no fresh mocap".to_owned());
        }
        for (i, v) in o.vehicles.iter().enumerate() {
            if !v
                .heartbeat_age_s
                .is_some_and(|a| a <= l.heartbeat_timeout_s)
            {
                missing.push(format!("vehicle {i}: no heartbeat"));
            }
            if !v.attitude_age_s.is_some_and(|a| a <= l.link_timeout_s) {
                missing.push(format!("vehicle {i}: no attitude"));
            }
            if l.min_battery_v > 0.0 && !v.battery_v.is_some_and(|b| b >= l.min_battery_v) {
                missing.push(format!("vehicle {i}: battery below {} V", l.min_battery_v));
            }
        }
        match o.tool_position {
            Some(p) if (0..3).all(|k| p[k] >= l.geofence.0[k] && p[k] <= l.geofence.1[k]) => {}
            Some(_) => missing.push("tool outside the geofence".into()),
            None if o.mocap_age_s.is_some() => missing.push("no tool position".into()),
            None => {}
        }
        (!missing.is_empty()).then(|| missing.join("; "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::{ARDUPILOT_MODE_GUIDED_NOGPS, ARDUPILOT_MODE_LAND};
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

    /// A scripted fleet of two vehicles (PX4 by default) that ack and obey every command (no
    /// sockets). As ArduPilot ([`Fake::ardupilot`]) it follows ArduCopter's rules for arming in
    /// LAND and disarming in the air (`airborne`), and lands `land_s` after a LAND command.
    struct Fake {
        m: Machine,
        autopilot: Autopilot,
        airborne: bool,
        land_s: Option<f64>,
        landing_since: [Option<f64>; 2],
        outputs: Vec<(f64, Output, [VehicleStatus; 2])>,
        status: [VehicleStatus; 2],
        obs: [VehicleObservation; 2],
        mocap_age: Option<f64>,
        position: [f64; 3],
        tip_error: f64,
        tilt: f64,
        finite: bool,
        stop: Option<&'static str>,
        obey: bool,
        /// A vehicle that answers nothing (its autopilot died).
        dead: Option<usize>,
        sent: Vec<(usize, COMMAND_LONG_DATA)>,
    }

    impl Fake {
        fn new() -> Self {
            let s = VehicleStatus {
                armed: false,
                external: false,
                landing: false,
                custom_mode: 0,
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
                autopilot: Autopilot::Px4,
                airborne: false,
                land_s: Some(1.0),
                landing_since: [None; 2],
                outputs: Vec::new(),
                status: [s; 2],
                obs: [v; 2],
                mocap_age: Some(0.01),
                position: [0.0, 0.0, -1.0],
                tip_error: 0.01,
                tilt: 1.0,
                finite: true,
                stop: None,
                obey: true,
                dead: None,
                sent: Vec::new(),
            }
        }

        /// Two ArduPilot vehicles booted in `mode` (ArduCopter's custom mode number).
        fn ardupilot(mode: u32) -> Self {
            let mut f = Self::new();
            f.autopilot = Autopilot::Ardupilot;
            f.m = Machine::new(
                limits(),
                vec![Autopilot::Ardupilot; 2],
                vec![(1, 1), (2, 1)],
                (245, 191),
            );
            for s in &mut f.status {
                s.custom_mode = mode;
                s.landing = mode == ARDUPILOT_MODE_LAND;
            }
            f
        }

        fn tick(&mut self, t: f64) -> Output {
            // a landing vehicle touches down land_s after its LAND and disarms (both autopilots)
            let mut touched = false;
            for (s, since) in self.status.iter_mut().zip(self.landing_since.iter_mut()) {
                if let (Some(t0), Some(d)) = (*since, self.land_s) {
                    if t - t0 >= d {
                        s.armed = false;
                        *since = None;
                        touched = true;
                    }
                }
            }
            if touched && self.status.iter().all(|s| !s.armed) {
                self.airborne = false;
            }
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
            self.outputs.push((t, r, self.status));
            for (i, c) in out {
                self.sent.push((i, c.clone()));
                if !self.obey || self.dead == Some(i) {
                    continue;
                }
                // the vehicle obeys and acks
                let ap = self.autopilot;
                let airborne = self.airborne;
                let s = &mut self.status[i];
                let mut result = MavResult::MAV_RESULT_ACCEPTED;
                match c.command {
                    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                        let arm = c.param1 == 1.0;
                        if ap == Autopilot::Ardupilot && arm && s.custom_mode == ARDUPILOT_MODE_LAND
                        {
                            // "Arm: LAND mode not armable"
                            result = MavResult::MAV_RESULT_FAILED;
                        } else if !arm && airborne {
                            // a ground station's disarm in the air: refused
                            result = if ap == Autopilot::Ardupilot {
                                MavResult::MAV_RESULT_FAILED
                            } else {
                                MavResult::MAV_RESULT_DENIED
                            };
                        } else {
                            s.armed = arm;
                        }
                    }
                    MavCmd::MAV_CMD_DO_SET_MODE => {
                        s.custom_mode =
                            ap.custom_mode(if c.param2 == ap.mode_params(Mode::Land).0 {
                                Mode::Land
                            } else {
                                Mode::External
                            });
                        s.external = c.param2 == ap.mode_params(Mode::External).0;
                        s.landing = !s.external;
                        if s.landing && s.armed {
                            self.landing_since[i].get_or_insert(t);
                        }
                    }
                    _ => {}
                }
                let ack = COMMAND_ACK_DATA {
                    command: c.command,
                    result,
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
                "thrust-down",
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

    /// One autopilot dies in the mission: the abort lands the other, and the end names the one
    /// that never acknowledged (not "every vehicle acknowledged").
    #[test]
    fn a_dead_vehicle_is_named_when_the_others_land() {
        let mut f = Fake::new();
        let t = f.run(0.0, 5.5);
        assert_eq!(f.m.phase(), &Phase::Mission);
        f.dead = Some(1);
        f.obs[1].heartbeat_age_s = Some(3.6);
        f.run(t, t + 5.0);
        let tr = f.m.transitions();
        let end = tr.last().unwrap();
        assert!(matches!(
            f.m.phase(),
            Phase::Aborted(AbortReason::LinkLost(1, _))
        ));
        assert_eq!(
            end.reason,
            "every other vehicle acknowledged its land mode (vehicle 1 did not)"
        );
        assert!(tr
            .iter()
            .any(|x| x.reason.starts_with("vehicle 1: SetMode(Land) unanswered")));
        assert!(f.status[0].landing && !f.status[1].landing);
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

    /// The first time vehicle `i` was sent `command` with `param2` (any when `None`).
    fn first_sent(
        f: &Fake,
        i: usize,
        command: MavCmd,
        param1: Option<f32>,
        param2: Option<f32>,
    ) -> Option<usize> {
        f.sent.iter().position(|(j, c)| {
            *j == i
                && c.command == command
                && param1.is_none_or(|p| c.param1 == p)
                && param2.is_none_or(|p| c.param2 == p)
        })
    }

    /// ArduCopter refuses to arm in LAND, where every flight of this bridge ends ("Arm: LAND
    /// mode not armable"): the vehicles are asked for GUIDED_NOGPS disarmed first, seen in it in
    /// their heartbeat, and only then armed; preflight reports every vehicle's mode. Fails on
    /// the order arm → stream → mode (the first arm is refused and the flight aborts).
    #[test]
    fn ardupilot_is_put_in_guided_nogps_before_it_is_armed() {
        let mut f = Fake::ardupilot(ARDUPILOT_MODE_LAND);
        f.run(0.0, 30.0);
        assert_eq!(f.m.phase(), &Phase::Done, "{:#?}", f.m.transitions());
        assert_eq!(
            f.names(),
            [
                "mode",
                "arm",
                "stream",
                "ramp-up",
                "mission",
                "ramp-down",
                "thrust-down",
                "disarm",
                "done"
            ]
        );
        let preflight = &f.m.transitions()[0].reason;
        assert!(
            preflight.contains("vehicle 0: LAND disarmed")
                && preflight.contains("vehicle 1: LAND disarmed"),
            "{preflight}"
        );
        for i in 0..2 {
            let mode = first_sent(&f, i, MavCmd::MAV_CMD_DO_SET_MODE, None, Some(20.0)).unwrap();
            let arm =
                first_sent(&f, i, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, Some(1.0), None).unwrap();
            assert!(
                mode < arm,
                "vehicle {i}: GUIDED_NOGPS at {mode}, arm at {arm}"
            );
        }
        // the arm went out only once every heartbeat said GUIDED_NOGPS (custom mode 20), disarmed
        let arm_t = f.m.transitions()[1].t;
        let (_, _, st) = f.outputs.iter().find(|(t, _, _)| *t >= arm_t).unwrap();
        assert!(st
            .iter()
            .all(|s| s.custom_mode == ARDUPILOT_MODE_GUIDED_NOGPS && !s.armed));
    }

    /// ArduPilot drops setpoints outside a guided mode: every streamed tick of an ArduPilot
    /// fleet comes with both vehicles armed in GUIDED_NOGPS, and the thrust starts at idle (0)
    /// and rises linearly to the controller's over warmup_s (no jump from idle to hover); at the
    /// end it ramps back down to 0 before the disarm.
    #[test]
    fn ardupilot_thrust_ramps_from_idle_after_the_mode_switch() {
        let mut f = Fake::ardupilot(0);
        f.run(0.0, 30.0);
        assert_eq!(f.m.phase(), &Phase::Done, "{:#?}", f.m.transitions());
        let streamed: Vec<_> = f.outputs.iter().filter(|(_, o, _)| o.stream).collect();
        assert!(!streamed.is_empty());
        for (t, _, st) in &streamed {
            assert!(st.iter().all(|s| s.external && s.armed), "t = {t}: {st:?}");
        }
        let scales: Vec<f64> = streamed.iter().map(|(_, o, _)| o.thrust_scale).collect();
        // first setpoint at idle; at most one tick of ramp (0.01 s of 1.2 s) between setpoints
        assert!(scales[0] < 1e-9, "{}", scales[0]);
        assert!(scales
            .windows(2)
            .all(|w| (w[1] - w[0]).abs() <= 0.01 / 1.2 + 1e-9));
        assert!(scales.contains(&1.0));
        assert!(
            *scales.last().unwrap() <= 0.01 / 1.2 + 1e-9,
            "{:?}",
            scales.last()
        );
    }

    /// A ground station's disarm in the air is refused (ArduCopter MAV_RESULT_FAILED, PX4
    /// DENIED): the flight sends the land mode and is done only once every heartbeat says
    /// disarmed; a vehicle that never disarms ends it non-zero after land_timeout_s. Fails when
    /// a refused disarm is reported "done".
    #[test]
    fn a_refused_disarm_lands_and_waits_for_the_heartbeats() {
        for ap in [Autopilot::Ardupilot, Autopilot::Px4] {
            let mut f = if ap == Autopilot::Px4 {
                Fake::new()
            } else {
                Fake::ardupilot(0)
            };
            f.land_s = Some(2.0);
            f.airborne = true;
            f.run(0.0, 60.0);
            assert_eq!(f.m.phase(), &Phase::Done, "{:#?}", f.m.transitions());
            assert!(
                f.names().ends_with(&["disarm", "landing", "done"]),
                "{:?}",
                f.names()
            );
            let done_t = f.m.transitions().last().unwrap().t;
            // never done with a vehicle armed
            for (t, _, st) in &f.outputs {
                if *t > done_t {
                    assert!(st.iter().all(|s| !s.armed));
                }
            }
            assert!(f.status.iter().all(|s| !s.armed));
            // and a vehicle that never comes down: the flight ends aborted, naming it
            let mut f = if ap == Autopilot::Px4 {
                Fake::new()
            } else {
                Fake::ardupilot(0)
            };
            f.land_s = None;
            f.airborne = true;
            f.run(0.0, 90.0);
            assert!(
                matches!(f.m.phase(), Phase::Aborted(AbortReason::Timeout("landing", w)) if w.contains("vehicle 0, vehicle 1")),
                "{:?}",
                f.m.phase()
            );
        }
    }

    /// Preflight against silent links names every one (the mocap and each vehicle), and an
    /// abort before anything was armed sends no land command (it used to send LAND three times
    /// to vehicles that never answered).
    #[test]
    fn preflight_names_every_silent_link_and_lands_no_unarmed_vehicle() {
        let mut f = Fake::new();
        f.mocap_age = None;
        f.obs = [VehicleObservation::default(); 2];
        f.run(0.0, 5.0);
        let Phase::Aborted(AbortReason::Timeout("preflight", what)) = f.m.phase() else {
            panic!("{:?}", f.m.phase());
        };
        for needle in [
            "no fresh mocap",
            "vehicle 0: no heartbeat",
            "vehicle 1: no heartbeat",
            "vehicle 1: no attitude",
        ] {
            assert!(what.contains(needle), "{needle} not in {what}");
        }
        assert!(f.sent.is_empty(), "{:?}", f.sent);
    }
}
