//! PX4 and ArduPilot specifics: arming, the mode that takes `SET_ATTITUDE_TARGET`, the land
//! mode, how each reports its mode in `HEARTBEAT`, and `COMMAND_LONG` with `COMMAND_ACK`,
//! timeouts and retries ([`CommandTracker`], pure: time is passed in).
//!
//! ## Commands
//! - Arm / disarm: `MAV_CMD_COMPONENT_ARM_DISARM` (400), param1 = 1 / 0 (never the force value
//!   21196: the autopilot's pre-arm checks stay in charge).
//! - Modes: `MAV_CMD_DO_SET_MODE` (176), param1 = `MAV_MODE_FLAG_CUSTOM_MODE_ENABLED` (1),
//!   param2 = custom main mode, param3 = custom sub mode.
//!   - **PX4** (`px4_custom_mode.h`): OFFBOARD = main mode 6; land = main mode 4 (AUTO), sub mode
//!     6 (LAND). The heartbeat's `custom_mode` carries the main mode in bits 16–23 and the sub
//!     mode in bits 24–31.
//!   - **ArduPilot Copter**: GUIDED_NOGPS = 20, LAND = 9 (param2; the heartbeat's `custom_mode`
//!     is that number).
//! - Armed: `HEARTBEAT.base_mode & MAV_MODE_FLAG_SAFETY_ARMED` (128), both autopilots.
//!
//! ## Parameters a lab must set
//! Names checked against the PX4 and ArduPilot parameter references (PX4 user guide "Offboard
//! Mode", ArduCopter `Parameters.cpp`); values are what this bridge assumes.
//!
//! **PX4** (offboard attitude control):
//! - `COM_RC_IN_MODE` = 4 (no manual control needed; or keep RC as a safety pilot's override);
//! - `COM_OF_LOSS_T` — offboard-loss timeout (s); keep it short (≤ 0.5 s) for a cooperative
//!   tool: a vehicle that stops receiving setpoints must leave offboard quickly;
//! - `COM_OBL_RC_ACT` — what to do on offboard loss (Land for this system: a vehicle holding
//!   position while its partner lands would drag the tool);
//! - external vision, if the vehicles' own EKF uses the mocap: `EKF2_EV_CTRL` (fusion bits),
//!   `EKF2_HGT_REF` (= vision), `EKF2_EV_DELAY`; the bridge itself needs only the vehicles'
//!   attitude estimate, which PX4 has without vision;
//! - `MAV_x_RATE` / `MAV_x_MODE` of the link's MAVLink instance (x = 0, 1, …): enough data rate
//!   for `ATTITUDE_QUATERNION` at ≥ 100 Hz plus the setpoints (set the stream rate with
//!   `MAV_CMD_SET_MESSAGE_INTERVAL` or the instance's mode, e.g. `Onboard`);
//! - `THR_MDL_FAC` — PX4's own thrust linearisation (in its output driver). Linearise once:
//!   either `THR_MDL_FAC` = the motors' exponent and a linear curve on the ground (`expo` = 0),
//!   or `THR_MDL_FAC` = 0 and the motors' exponent in the flight file; `MPC_THR_HOVER` for a
//!   hover calibration.
//!
//! **ArduPilot Copter** (GUIDED_NOGPS):
//! - `GUID_OPTIONS` bit 3 (value 8): "SetAttitudeTarget interprets Thrust As Thrust" — without
//!   it `thrust` is a climb-rate command (0.5 = hold altitude) and the tool would fall;
//! - `GUID_TIMEOUT` — seconds without an update before the vehicle levels (range 0.1–5);
//! - `MOT_THST_EXPO`, `MOT_SPIN_MIN`, `MOT_SPIN_MAX` — ArduPilot linearises its motors itself,
//!   so with bit 3 `thrust` is the thrust fraction $T/T_{\max}$ and the flight file's curve
//!   must be linear ([`Autopilot::thrust_is_linear`]; a non-zero `expo` or a table is refused);
//!   `MOT_THST_HOVER` — the learnt hover thrust fraction: `thrust_curve = { kind = "hover",
//!   hover_throttle = MOT_THST_HOVER, hover_thrust = the vehicle's weight }`;
//! - `ATC_ANGLE_BOOST` = 0 — otherwise ArduPilot divides `thrust` by the cosine of the tilt
//!   (`get_throttle_boosted`) on top of the thrust vector smqt already sized for that tilt;
//! - `MOT_BAT_VOLT_MAX`, `MOT_BAT_VOLT_MIN` — on-board battery compensation (the bridge adds
//!   none of its own);
//! - `FS_GCS_ENABLE`, `FS_GCS_TIMEOUT` — GCS failsafe (land) when the bridge's heartbeats stop;
//! - each vehicle's own system id (must match the flight file) and the ground's: `MAV_SYSID`
//!   and `MAV_GCS_SYSID` from ArduPilot 4.7 on (the MAVLink parameters moved under `MAV_`),
//!   `SYSID_THISMAV` and `SYSID_MYGCS` up to 4.6; `MAV_GCS_SYSID` / `SYSID_MYGCS` =
//!   `flight.system_id` (245 by default) when the vehicle should accept only this ground.
//!
//! ## Order of a flight
//! ArduPilot ([`Autopilot::mode_before_arming`]): GUIDED_NOGPS asked for disarmed and seen in the
//! heartbeat (custom mode 20), then armed, then the thrust ramped from idle to the controller's;
//! PX4: armed, a second of setpoints, then OFFBOARD. At the end the thrust is ramped to zero on
//! the rest pose (ArduCopter's land detector wants the throttle at its lower limit for 1 s,
//! `land_detector.cpp`), then disarmed; a ground-station disarm in the air is refused by both
//! (ArduCopter `AP_Arming_Copter::disarm`: "do not allow disarm via mavlink if we think we are
//! flying", answered `MAV_RESULT_FAILED`), and then the vehicle is sent its land mode and watched
//! until its heartbeat says disarmed.

use mavlink::dialects::common::{
    MavCmd, MavModeFlag, MavResult, COMMAND_ACK_DATA, COMMAND_LONG_DATA, HEARTBEAT_DATA,
};
use serde::{Deserialize, Serialize};

/// PX4 custom main mode OFFBOARD.
pub const PX4_MAIN_MODE_OFFBOARD: u8 = 6;
/// PX4 custom main mode AUTO.
pub const PX4_MAIN_MODE_AUTO: u8 = 4;
/// PX4 AUTO sub mode LAND.
pub const PX4_AUTO_SUB_MODE_LAND: u8 = 6;
/// ArduPilot Copter mode GUIDED_NOGPS.
pub const ARDUPILOT_MODE_GUIDED_NOGPS: u32 = 20;
/// ArduPilot Copter mode LAND.
pub const ARDUPILOT_MODE_LAND: u32 = 9;
/// ArduPilot `GUID_OPTIONS` bit 3: SetAttitudeTarget interprets thrust as thrust.
pub const ARDUPILOT_GUID_OPTIONS_THRUST_AS_THRUST: u32 = 1 << 3;

/// Which autopilot a vehicle runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Autopilot {
    /// PX4 (offboard).
    Px4,
    /// ArduPilot Copter (GUIDED_NOGPS).
    Ardupilot,
}

/// A flight mode the bridge asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The external-attitude mode: PX4 OFFBOARD, ArduPilot GUIDED_NOGPS.
    External,
    /// The land mode: PX4 AUTO.LAND, ArduPilot LAND.
    Land,
}

/// What a heartbeat says about a vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VehicleStatus {
    /// Motors armed.
    pub armed: bool,
    /// In the external-attitude mode.
    pub external: bool,
    /// In the land mode.
    pub landing: bool,
    /// The heartbeat's `custom_mode` (for the log: [`Autopilot::mode_name`]).
    pub custom_mode: u32,
}

/// ArduCopter's mode numbers and names (`ArduCopter/mode.h`, `enum class Number`; the
/// heartbeat's `custom_mode`), for the log only.
const ARDUCOPTER_MODES: &[(u32, &str)] = &[
    (0, "STABILIZE"),
    (1, "ACRO"),
    (2, "ALT_HOLD"),
    (3, "AUTO"),
    (4, "GUIDED"),
    (5, "LOITER"),
    (6, "RTL"),
    (7, "CIRCLE"),
    (9, "LAND"),
    (11, "DRIFT"),
    (13, "SPORT"),
    (14, "FLIP"),
    (15, "AUTOTUNE"),
    (16, "POSHOLD"),
    (17, "BRAKE"),
    (18, "THROW"),
    (19, "AVOID_ADSB"),
    (20, "GUIDED_NOGPS"),
    (21, "SMART_RTL"),
    (22, "FLOWHOLD"),
    (23, "FOLLOW"),
    (24, "ZIGZAG"),
    (25, "SYSTEMID"),
    (26, "AUTOROTATE"),
    (27, "AUTO_RTL"),
    (28, "TURTLE"),
];

/// PX4's main modes (`px4_custom_mode.h`), for the log only.
const PX4_MAIN_MODES: &[(u32, &str)] = &[
    (1, "MANUAL"),
    (2, "ALTCTL"),
    (3, "POSCTL"),
    (4, "AUTO"),
    (5, "ACRO"),
    (6, "OFFBOARD"),
    (7, "STABILIZED"),
    (8, "RATTITUDE"),
];

impl Autopilot {
    /// Whether `SET_ATTITUDE_TARGET.thrust` is *always* linear in thrust, $u = T/T_{\max}$, so
    /// that the bridge's thrust curve must be linear (exponent 0, no table).
    ///
    /// ArduPilot Copter with `GUID_OPTIONS` bit 3 passes `thrust` to
    /// `AC_AttitudeControl::set_throttle_out` as a thrust fraction; its motor library then applies
    /// the inverse of its own `MOT_THST_EXPO` curve (`Thrust_Linearization::thrust_to_actuator`:
    /// actuator = `MOT_SPIN_MIN` + (`MOT_SPIN_MAX` − `MOT_SPIN_MIN`)·curve⁻¹(u)) and its battery and
    /// air-density gain. A second inverse curve on the ground applies the expo twice: at the
    /// default `MOT_THST_EXPO` = 0.65 and 30 % thrust the ground would send 0.46, 54 % too much
    /// thrust. PX4 linearises too when `THR_MDL_FAC` > 0 (its output's `FunctionMotors`), but
    /// `THR_MDL_FAC` = 0 is its default and then the ground's curve is the only one: PX4 is
    /// `false` here and the flight file's curve must match `THR_MDL_FAC` (crate doc of
    /// [`crate::thrust_curve`]).
    pub fn thrust_is_linear(self) -> bool {
        matches!(self, Autopilot::Ardupilot)
    }

    /// Whether the vehicle must be in its external-attitude mode *before* it is armed, and the
    /// setpoint stream can only start after that (ArduPilot); else (PX4) it is armed first and
    /// the stream must run before the mode switch.
    ///
    /// ArduCopter: arming is refused in a mode whose `allows_arming` is false — LAND among them
    /// ("Arm: LAND mode not armable", `AP_Arming_Copter::mandatory_checks`), which is where every
    /// flight of this bridge ends; armed in STABILIZE the RC throttle applies; and a
    /// `SET_ATTITUDE_TARGET` outside a guided mode is dropped (`GCS_MAVLINK_Copter::
    /// handle_message_set_attitude_target`: "exit if vehicle is not in Guided mode"), so a
    /// warm-up stream before the switch does nothing. GUIDED_NOGPS may be entered disarmed and
    /// allows arming from a ground station. PX4: OFFBOARD is entered only after ≥ 1 s of
    /// setpoints (PX4 user guide, "Offboard Mode"), armed or not.
    pub fn mode_before_arming(self) -> bool {
        matches!(self, Autopilot::Ardupilot)
    }

    /// The name of a heartbeat's `custom_mode` (`STABILIZE`, `LAND`, `OFFBOARD`, `AUTO.LAND`, or
    /// the number), for preflight's report and the log.
    pub fn mode_name(self, custom_mode: u32) -> String {
        match self {
            Autopilot::Ardupilot => ARDUCOPTER_MODES
                .iter()
                .find(|(n, _)| *n == custom_mode)
                .map_or_else(|| format!("mode {custom_mode}"), |(_, s)| (*s).to_owned()),
            Autopilot::Px4 => {
                let main = (custom_mode >> 16) & 0xFF;
                let sub = (custom_mode >> 24) & 0xFF;
                let name = PX4_MAIN_MODES.iter().find(|(n, _)| *n == main);
                match (name, main, sub) {
                    (_, 4, 6) => "AUTO.LAND".to_owned(),
                    (Some((_, s)), _, 0) => (*s).to_owned(),
                    (Some((_, s)), _, sub) => format!("{s}.{sub}"),
                    (None, ..) => format!("main mode {main} sub mode {sub}"),
                }
            }
        }
    }

    /// `(param2, param3)` of `MAV_CMD_DO_SET_MODE` for `mode`.
    pub fn mode_params(self, mode: Mode) -> (f32, f32) {
        match (self, mode) {
            (Autopilot::Px4, Mode::External) => (f32::from(PX4_MAIN_MODE_OFFBOARD), 0.0),
            (Autopilot::Px4, Mode::Land) => (
                f32::from(PX4_MAIN_MODE_AUTO),
                f32::from(PX4_AUTO_SUB_MODE_LAND),
            ),
            (Autopilot::Ardupilot, Mode::External) => (ARDUPILOT_MODE_GUIDED_NOGPS as f32, 0.0),
            (Autopilot::Ardupilot, Mode::Land) => (ARDUPILOT_MODE_LAND as f32, 0.0),
        }
    }

    /// The heartbeat's `custom_mode` of `mode`.
    pub fn custom_mode(self, mode: Mode) -> u32 {
        match (self, mode) {
            (Autopilot::Px4, Mode::External) => u32::from(PX4_MAIN_MODE_OFFBOARD) << 16,
            (Autopilot::Px4, Mode::Land) => {
                (u32::from(PX4_MAIN_MODE_AUTO) << 16) | (u32::from(PX4_AUTO_SUB_MODE_LAND) << 24)
            }
            (Autopilot::Ardupilot, Mode::External) => ARDUPILOT_MODE_GUIDED_NOGPS,
            (Autopilot::Ardupilot, Mode::Land) => ARDUPILOT_MODE_LAND,
        }
    }

    /// What a vehicle's heartbeat says. PX4's main mode is compared alone for OFFBOARD (its sub
    /// mode is 0 there), main and sub mode for LAND.
    pub fn status(self, hb: &HEARTBEAT_DATA) -> VehicleStatus {
        let armed = hb
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        let custom = hb
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED);
        let (external, landing) = match self {
            Autopilot::Px4 => {
                let main = (hb.custom_mode >> 16) & 0xFF;
                let sub = (hb.custom_mode >> 24) & 0xFF;
                (
                    main == u32::from(PX4_MAIN_MODE_OFFBOARD),
                    main == u32::from(PX4_MAIN_MODE_AUTO)
                        && sub == u32::from(PX4_AUTO_SUB_MODE_LAND),
                )
            }
            Autopilot::Ardupilot => (
                hb.custom_mode == ARDUPILOT_MODE_GUIDED_NOGPS,
                hb.custom_mode == ARDUPILOT_MODE_LAND,
            ),
        };
        VehicleStatus {
            armed,
            external: custom && external,
            landing: custom && landing,
            custom_mode: hb.custom_mode,
        }
    }
}

/// A command the bridge sends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    /// Arm (true) or disarm.
    Arm(bool),
    /// Set a mode.
    SetMode(Mode),
}

impl Command {
    /// The MAVLink command id.
    pub fn mav_cmd(self) -> MavCmd {
        match self {
            Command::Arm(_) => MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            Command::SetMode(_) => MavCmd::MAV_CMD_DO_SET_MODE,
        }
    }

    /// The `COMMAND_LONG` to `target` (system, component), attempt `confirmation` (0 first).
    pub fn to_long(
        self,
        autopilot: Autopilot,
        target: (u8, u8),
        confirmation: u8,
    ) -> COMMAND_LONG_DATA {
        let (p1, p2, p3) = match self {
            Command::Arm(on) => (if on { 1.0 } else { 0.0 }, 0.0, 0.0),
            Command::SetMode(m) => {
                let (p2, p3) = autopilot.mode_params(m);
                (
                    f32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits()),
                    p2,
                    p3,
                )
            }
        };
        COMMAND_LONG_DATA {
            param1: p1,
            param2: p2,
            param3: p3,
            param4: 0.0,
            param5: 0.0,
            param6: 0.0,
            param7: 0.0,
            command: self.mav_cmd(),
            target_system: target.0,
            target_component: target.1,
            confirmation,
        }
    }
}

/// `MAVLINK_MSG_ID_ATTITUDE_QUATERNION`.
pub const ATTITUDE_QUATERNION_ID: u32 = 31;

/// `MAV_CMD_SET_MESSAGE_INTERVAL` asking `target` (system, component) to stream
/// `ATTITUDE_QUATERNION` at `rate_hz` (param2: the interval in µs). Neither autopilot streams it
/// fast enough by default for `safety.link_timeout_s` (ArduPilot not at all: its `SRx_EXTRA1`
/// rates cover `ATTITUDE`), so `smqt fly` asks during preflight; a vehicle that ignores it fails
/// preflight on a stale attitude.
pub fn attitude_stream_request(target: (u8, u8), rate_hz: f64) -> COMMAND_LONG_DATA {
    COMMAND_LONG_DATA {
        param1: ATTITUDE_QUATERNION_ID as f32,
        param2: (1e6 / rate_hz) as f32,
        param3: 0.0,
        param4: 0.0,
        param5: 0.0,
        param6: 0.0,
        param7: 0.0,
        command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        target_system: target.0,
        target_component: target.1,
        confirmation: 0,
    }
}

/// What a [`CommandTracker`] wants done now.
#[derive(Clone, Debug, PartialEq)]
pub enum CommandStep {
    /// Send (or resend) this command now.
    Send(COMMAND_LONG_DATA),
    /// Waiting for the acknowledgement.
    Wait,
    /// Acknowledged with `MAV_RESULT_ACCEPTED`.
    Accepted,
    /// Refused (the result) or unanswered after every attempt (`None`).
    Failed(Option<MavResult>),
}

/// One command in flight: sent, resent every `timeout_s` up to `attempts` times, done on its
/// `COMMAND_ACK`. `MAV_RESULT_IN_PROGRESS` extends the wait without a resend.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandTracker {
    /// The command.
    pub command: Command,
    autopilot: Autopilot,
    target: (u8, u8),
    timeout_s: f64,
    attempts: u8,
    sent: u8,
    last_sent_s: f64,
    result: Option<Result<(), Option<MavResult>>>,
}

impl CommandTracker {
    /// A tracker for `command` to `target`; nothing is sent until [`CommandTracker::poll`].
    pub fn new(
        command: Command,
        autopilot: Autopilot,
        target: (u8, u8),
        timeout_s: f64,
        attempts: u8,
    ) -> Self {
        Self {
            command,
            autopilot,
            target,
            timeout_s,
            attempts: attempts.max(1),
            sent: 0,
            last_sent_s: f64::NEG_INFINITY,
            result: None,
        }
    }

    /// What to do at `now_s`.
    pub fn poll(&mut self, now_s: f64) -> CommandStep {
        match self.result {
            Some(Ok(())) => return CommandStep::Accepted,
            Some(Err(r)) => return CommandStep::Failed(r),
            None => {}
        }
        if now_s - self.last_sent_s < self.timeout_s {
            return CommandStep::Wait;
        }
        if self.sent >= self.attempts {
            self.result = Some(Err(None));
            return CommandStep::Failed(None);
        }
        let long = self.command.to_long(self.autopilot, self.target, self.sent);
        self.sent += 1;
        self.last_sent_s = now_s;
        CommandStep::Send(long)
    }

    /// Feeds an acknowledgement (ignored unless it is for this command and addressed to `us`
    /// or to everyone) at `now_s`.
    pub fn on_ack(&mut self, ack: &COMMAND_ACK_DATA, us: (u8, u8), now_s: f64) {
        if ack.command != self.command.mav_cmd() || self.result.is_some() || self.sent == 0 {
            return;
        }
        let to_us = (ack.target_system == 0 || ack.target_system == us.0)
            && (ack.target_component == 0 || ack.target_component == us.1);
        if !to_us {
            return;
        }
        match ack.result {
            MavResult::MAV_RESULT_ACCEPTED => self.result = Some(Ok(())),
            MavResult::MAV_RESULT_IN_PROGRESS => self.last_sent_s = now_s,
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED => {
                // try again at the next timeout, counted as an attempt
            }
            other => self.result = Some(Err(Some(other))),
        }
    }

    /// True once accepted, refused or given up.
    pub fn is_done(&self) -> bool {
        self.result.is_some()
    }

    /// Attempts made so far.
    pub fn attempts_made(&self) -> u8 {
        self.sent
    }
}

#[cfg(test)]
mod tests {

    /// MAVLink's SET_MESSAGE_INTERVAL: param1 the message id (ATTITUDE_QUATERNION = 31 in
    /// common.xml), param2 the interval in microseconds: 100 Hz → 10,000 µs (exact in f32).
    #[test]
    fn the_attitude_stream_request_is_message_31_at_the_interval() {
        use mavlink::MessageData;
        let c = attitude_stream_request((3, 1), 100.0);
        assert_eq!(c.command, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL);
        assert_eq!((c.param1, c.param2), (31.0, 10_000.0));
        assert_eq!((c.target_system, c.target_component), (3, 1));
        assert_eq!(
            mavlink::dialects::common::ATTITUDE_QUATERNION_DATA::ID,
            ATTITUDE_QUATERNION_ID
        );
    }

    use super::*;
    use mavlink::dialects::common::{MavAutopilot, MavState, MavType};

    fn hb(base: MavModeFlag, custom: u32) -> HEARTBEAT_DATA {
        HEARTBEAT_DATA {
            custom_mode: custom,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: base,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }
    }

    /// PX4's custom_mode union (px4_custom_mode.h): `{ uint16 reserved; uint8 main; uint8 sub }`
    /// little-endian, i.e. main << 16 | sub << 24 — an independent derivation of the layout.
    #[test]
    fn px4_mode_layout_and_status() {
        let bytes = [0u8, 0, PX4_MAIN_MODE_AUTO, PX4_AUTO_SUB_MODE_LAND];
        assert_eq!(
            Autopilot::Px4.custom_mode(Mode::Land),
            u32::from_le_bytes(bytes)
        );
        let flags = MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
            | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        let s = Autopilot::Px4.status(&hb(flags, Autopilot::Px4.custom_mode(Mode::External)));
        assert!(s.armed && s.external && !s.landing);
        let s = Autopilot::Px4.status(&hb(
            MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            4 << 16 | 6 << 24,
        ));
        assert!(!s.armed && s.landing && !s.external);
        let s = Autopilot::Ardupilot.status(&hb(flags, 20));
        assert!(s.external);
        assert_eq!(Autopilot::Ardupilot.mode_params(Mode::Land), (9.0, 0.0));
        assert_eq!(Autopilot::Px4.mode_params(Mode::External), (6.0, 0.0));
    }

    fn ack(cmd: MavCmd, result: MavResult) -> COMMAND_ACK_DATA {
        COMMAND_ACK_DATA {
            command: cmd,
            result,
            target_system: 245,
            target_component: 191,
            ..Default::default()
        }
    }

    #[test]
    fn tracker_retries_then_fails_and_accepts_on_ack() {
        let mut t = CommandTracker::new(Command::Arm(true), Autopilot::Px4, (1, 1), 0.5, 3);
        let CommandStep::Send(m) = t.poll(0.0) else {
            panic!()
        };
        assert_eq!((m.param1, m.confirmation, m.target_system), (1.0, 0, 1));
        assert_eq!(t.poll(0.2), CommandStep::Wait);
        let CommandStep::Send(m) = t.poll(0.5) else {
            panic!()
        };
        assert_eq!(m.confirmation, 1);
        let CommandStep::Send(_) = t.poll(1.0) else {
            panic!()
        };
        assert_eq!(t.poll(1.5), CommandStep::Failed(None));

        let mut t = CommandTracker::new(
            Command::SetMode(Mode::External),
            Autopilot::Px4,
            (1, 1),
            0.5,
            3,
        );
        let CommandStep::Send(m) = t.poll(0.0) else {
            panic!()
        };
        assert_eq!((m.param1, m.param2), (1.0, 6.0));
        // an ack of another command or to another system is ignored
        t.on_ack(
            &ack(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                MavResult::MAV_RESULT_ACCEPTED,
            ),
            (245, 191),
            0.1,
        );
        let mut other = ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED);
        other.target_system = 9;
        t.on_ack(&other, (245, 191), 0.1);
        assert_eq!(t.poll(0.2), CommandStep::Wait);
        t.on_ack(
            &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
            (245, 191),
            0.3,
        );
        assert_eq!(t.poll(0.3), CommandStep::Accepted);

        let mut t = CommandTracker::new(Command::Arm(true), Autopilot::Ardupilot, (1, 1), 0.5, 3);
        let _ = t.poll(0.0);
        t.on_ack(
            &ack(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                MavResult::MAV_RESULT_DENIED,
            ),
            (245, 191),
            0.1,
        );
        assert_eq!(
            t.poll(0.2),
            CommandStep::Failed(Some(MavResult::MAV_RESULT_DENIED))
        );
    }
}
