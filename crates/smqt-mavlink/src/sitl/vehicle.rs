//! One SITL quadrotor as a MAVLink vehicle: its [`Endpoint`], its PX4 rules ([`Px4Vehicle`]) and
//! the messages it answers and publishes.
//!
//! **Publishes** (MAVLink 2, system id = its own, component 1 = `MAV_COMP_ID_AUTOPILOT1`):
//! - `HEARTBEAT` at 1 Hz (SITL clock): `MAV_TYPE_QUADROTOR`, `MAV_AUTOPILOT_PX4`, `base_mode` =
//!   `CUSTOM_MODE_ENABLED` + the PX4 mode's flags + `SAFETY_ARMED` when armed, `custom_mode` =
//!   PX4's main/sub mode ([`super::px4_rules::Mode::custom_mode`]), `system_status` STANDBY
//!   (disarmed), ACTIVE (armed), CRITICAL (failsafe), EMERGENCY (the plant crashed);
//! - `ATTITUDE_QUATERNION` every control period (200 Hz for the built-ins): the quadrotor's
//!   attitude FRD → NED and body rates (the plant's true state; PX4 sends its estimate); and, as
//!   PX4 does too, `ATTITUDE` (roll, pitch, yaw: $R = R_z(\psi) R_y(\theta) R_x(\phi)$) every
//!   [`EULER_EVERY`]-th period (50 Hz at 200 Hz), which is where MAVSDK's `attitude_euler` comes
//!   from;
//! - `SYS_STATUS` and `EXTENDED_SYS_STATE` at 1 Hz: battery (a toy 4S pack, [`battery`]), and
//!   landed state (on ground / in air / landing).
//!
//! **Answers**: `SET_ATTITUDE_TARGET` (attitude + thrust: the setpoint; a type mask that ignores
//! the attitude or the thrust, or a non-unit quaternion, is counted in `bad_setpoints` and
//! ignored); `COMMAND_LONG` — `COMPONENT_ARM_DISARM`, `DO_SET_MODE` (custom PX4 modes), `NAV_LAND`,
//! `REQUEST_MESSAGE` (`AUTOPILOT_VERSION`, `EXTENDED_SYS_STATE`), `REQUEST_AUTOPILOT_CAPABILITIES`,
//! `SET_MESSAGE_INTERVAL` (acknowledged; the rates stay fixed) — each with `COMMAND_ACK`; others
//! `MAV_RESULT_UNSUPPORTED`. `TIMESYNC` requests are answered (what MAVSDK uses for its clock).
//! Commands and setpoints addressed to another system id are counted `foreign` and ignored
//! (target 0 = broadcast is accepted).

use std::net::SocketAddr;

use mavlink::dialects::common::{
    AttitudeTargetTypemask, MavAutopilot, MavCmd, MavLandedState, MavMessage, MavModeFlag,
    MavProtocolCapability, MavResult, MavState, MavSysStatusSensor, MavType, MavVtolState,
    ATTITUDE_DATA, ATTITUDE_QUATERNION_DATA, AUTOPILOT_VERSION_DATA, COMMAND_ACK_DATA,
    COMMAND_LONG_DATA, EXTENDED_SYS_STATE_DATA, HEARTBEAT_DATA, SET_ATTITUDE_TARGET_DATA,
    SYS_STATUS_DATA, TIMESYNC_DATA,
};

use super::ardupilot_rules::{ArduCopterVehicle, ArduMode};
use super::endpoint::{Counters, Endpoint, Received};
use super::frames::{q_ned_frd, rot_from_q_ned_frd};
use super::px4_rules::{Demand, Event, Mode, Px4Params, Px4Vehicle, Setpoint, Verdict};
use smqt_sim::plant::QuadrotorState;

/// `ATTITUDE` (Euler angles) goes out with every `EULER_EVERY`-th `ATTITUDE_QUATERNION`.
pub const EULER_EVERY: u64 = 4;

/// `MAV_COMP_ID_AUTOPILOT1`.
pub const AUTOPILOT_COMPONENT: u8 = 1;

/// The toy battery: 4S, 16.8 V full to 14.0 V empty, linear in armed time over
/// `BATTERY_ENDURANCE_S`; current 10 A armed, 0.5 A disarmed.
pub mod battery {
    /// Full-charge voltage (V).
    pub const FULL_V: f64 = 16.8;
    /// Empty voltage (V).
    pub const EMPTY_V: f64 = 14.0;
    /// Armed time that empties the pack (s).
    pub const BATTERY_ENDURANCE_S: f64 = 600.0;
    /// (voltage V, remaining %, current A) after `armed_s` seconds armed.
    pub fn state(armed_s: f64, armed: bool) -> (f64, f64, f64) {
        let used = (armed_s / BATTERY_ENDURANCE_S).clamp(0.0, 1.0);
        let current = if armed { 10.0 } else { 0.5 };
        (
            FULL_V - (FULL_V - EMPTY_V) * used,
            100.0 * (1.0 - used),
            current,
        )
    }
}

/// What a vehicle counted besides its endpoint's counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct VehicleCounters {
    /// Setpoints accepted.
    pub setpoints: u64,
    /// Setpoints ignored (type mask, quaternion, thrust).
    pub bad_setpoints: u64,
    /// Commands answered.
    pub commands: u64,
    /// `ATTITUDE_QUATERNION` sent.
    pub attitude_sent: u64,
    /// `HEARTBEAT` sent.
    pub heartbeats_sent: u64,
}

/// A log line from a vehicle (mode changes, refusals, failsafes).
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleNote {
    /// Vehicle index.
    pub index: usize,
    /// SITL clock (s).
    pub t: f64,
    /// What happened.
    pub text: String,
}

/// Whose rules a SITL vehicle follows.
#[derive(Clone, Debug)]
pub enum Rules {
    /// PX4 in offboard ([`super::px4_rules`]).
    Px4(Px4Vehicle),
    /// ArduCopter in GUIDED_NOGPS ([`super::ardupilot_rules`]).
    ArduCopter(ArduCopterVehicle),
}

impl Rules {
    /// Armed?
    pub fn armed(&self) -> bool {
        match self {
            Rules::Px4(r) => r.armed(),
            Rules::ArduCopter(r) => r.armed(),
        }
    }
    /// What the motors do now.
    pub fn demand(&self) -> Demand {
        match self {
            Rules::Px4(r) => r.demand(),
            Rules::ArduCopter(r) => r.demand(),
        }
    }
    /// The PX4 rules, if these are.
    pub fn px4(&self) -> Option<&Px4Vehicle> {
        match self {
            Rules::Px4(r) => Some(r),
            Rules::ArduCopter(_) => None,
        }
    }
    /// The ArduCopter rules, if these are.
    pub fn ardupilot(&self) -> Option<&ArduCopterVehicle> {
        match self {
            Rules::ArduCopter(r) => Some(r),
            Rules::Px4(_) => None,
        }
    }
    /// In the land mode?
    pub fn landing(&self) -> bool {
        match self {
            Rules::Px4(r) => r.mode() == Mode::Land,
            Rules::ArduCopter(r) => r.mode() == ArduMode::Land,
        }
    }
    /// The mode's name.
    pub fn mode_name(&self) -> &'static str {
        match self {
            Rules::Px4(r) => r.mode().name(),
            Rules::ArduCopter(r) => r.mode().name(),
        }
    }
    /// Forced disarm.
    pub fn kill(&mut self) {
        match self {
            Rules::Px4(r) => r.kill(),
            Rules::ArduCopter(r) => r.kill(),
        }
    }
}

/// One SITL vehicle.
pub struct Vehicle {
    index: usize,
    endpoint: Endpoint,
    rules: Rules,
    counters: VehicleCounters,
    armed_time: f64,
    crashed: bool,
    rx: Vec<Received>,
}

fn verdict_result(v: Verdict) -> MavResult {
    match v {
        Verdict::Accepted => MavResult::MAV_RESULT_ACCEPTED,
        Verdict::TemporarilyRejected => MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        Verdict::Denied => MavResult::MAV_RESULT_DENIED,
        Verdict::Unsupported => MavResult::MAV_RESULT_UNSUPPORTED,
        Verdict::Failed => MavResult::MAV_RESULT_FAILED,
    }
}

impl Vehicle {
    /// Vehicle `index` on `endpoint` with PX4 parameters `params`.
    pub fn new(index: usize, endpoint: Endpoint, params: Px4Params) -> Self {
        Self::with_rules(index, endpoint, Rules::Px4(Px4Vehicle::new(params)))
    }

    /// Vehicle `index` on `endpoint` following `rules`.
    pub fn with_rules(index: usize, endpoint: Endpoint, rules: Rules) -> Self {
        Self {
            index,
            endpoint,
            rules,
            counters: VehicleCounters::default(),
            armed_time: 0.0,
            crashed: false,
            rx: Vec::with_capacity(64),
        }
    }
    /// Its rules' state.
    pub fn rules(&self) -> &Rules {
        &self.rules
    }
    /// Mutable rules (touchdown, crash).
    pub fn rules_mut(&mut self) -> &mut Rules {
        &mut self.rules
    }
    /// Marks the plant crashed: disarmed, EMERGENCY in the heartbeat.
    pub fn crash(&mut self) {
        self.crashed = true;
        self.rules.kill();
    }
    /// The endpoint's address.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.endpoint.local_addr().ok()
    }
    /// Its TCP listening address, when it listens (`SitlOptions::tcp_base_port`).
    pub fn tcp_addr(&self) -> Option<SocketAddr> {
        self.endpoint.tcp_addr()
    }
    /// System id.
    pub fn sysid(&self) -> u8 {
        self.endpoint.sysid()
    }
    /// Endpoint counters.
    pub fn link_counters(&self) -> Counters {
        self.endpoint.counters()
    }
    /// Vehicle counters.
    pub fn counters(&self) -> VehicleCounters {
        self.counters
    }

    fn for_us(&self, target_system: u8, target_component: u8) -> bool {
        (target_system == 0 || target_system == self.endpoint.sysid())
            && (target_component == 0 || target_component == AUTOPILOT_COMPONENT)
    }

    /// Reads the socket and handles every accepted frame at SITL time `t`; `flying`: the plant is
    /// in the air. Returns how many setpoints arrived; notes go to `notes`.
    pub fn poll(&mut self, t: f64, flying: bool, notes: &mut Vec<VehicleNote>) -> usize {
        let mut rx = std::mem::take(&mut self.rx);
        rx.clear();
        self.endpoint.receive(&mut rx);
        let mut setpoints = 0;
        for r in rx.drain(..) {
            if self.handle(t, flying, r, notes) {
                setpoints += 1;
            }
        }
        self.rx = rx;
        setpoints
    }

    fn note(&self, t: f64, notes: &mut Vec<VehicleNote>, text: String) {
        notes.push(VehicleNote {
            index: self.index,
            t,
            text,
        });
    }

    /// Handles one frame; true for an accepted setpoint.
    fn handle(&mut self, t: f64, flying: bool, r: Received, notes: &mut Vec<VehicleNote>) -> bool {
        match r.message {
            MavMessage::SET_ATTITUDE_TARGET(sp) => self.on_setpoint(t, &sp, notes),
            MavMessage::COMMAND_LONG(c) => {
                if !self.for_us(c.target_system, c.target_component) {
                    self.endpoint.count_foreign();
                    return false;
                }
                self.on_command(t, flying, &c, notes);
                false
            }
            MavMessage::TIMESYNC(ts) => {
                if ts.tc1 == 0 {
                    let reply = TIMESYNC_DATA {
                        tc1: (t * 1e9) as i64,
                        ts1: ts.ts1,
                        ..Default::default()
                    };
                    self.endpoint.send(&MavMessage::TIMESYNC(reply));
                }
                false
            }
            _ => false,
        }
    }

    /// A setpoint for this vehicle; a refused one is counted, and the first is noted with why.
    fn on_setpoint(
        &mut self,
        t: f64,
        sp: &SET_ATTITUDE_TARGET_DATA,
        notes: &mut Vec<VehicleNote>,
    ) -> bool {
        if !self.for_us(sp.target_system, sp.target_component) {
            self.endpoint.count_foreign();
            return false;
        }
        let ignores = AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
            | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE;
        let why = if sp.type_mask.intersects(ignores) {
            Some(format!(
                "its type mask {:#04x} ignores the attitude or the thrust",
                sp.type_mask.bits()
            ))
        } else if rot_from_q_ned_frd(&sp.q).is_none() {
            Some(format!("q = {:?} is not a unit quaternion", sp.q))
        } else if !sp.thrust.is_finite() {
            Some(format!("thrust = {} is not finite", sp.thrust))
        } else {
            None
        };
        if let Some(why) = why {
            if self.counters.bad_setpoints == 0 {
                self.note(
                    t,
                    notes,
                    format!(
                        "SET_ATTITUDE_TARGET refused (first of its kind; all are counted): {why}"
                    ),
                );
            }
            self.counters.bad_setpoints += 1;
            return false;
        }
        let sp = Setpoint {
            q: sp.q,
            thrust: sp.thrust.clamp(0.0, 1.0),
        };
        match &mut self.rules {
            Rules::Px4(r) => r.on_setpoint(t, sp),
            Rules::ArduCopter(r) => {
                if !r.on_setpoint(sp) {
                    if r.dropped_setpoints() == 1 {
                        self.note(
                            t,
                            notes,
                            "SET_ATTITUDE_TARGET dropped: not in a guided mode (first; all are counted)"
                                .into(),
                        );
                    }
                    return false;
                }
            }
        }
        self.counters.setpoints += 1;
        true
    }

    fn on_command(
        &mut self,
        t: f64,
        flying: bool,
        c: &COMMAND_LONG_DATA,
        notes: &mut Vec<VehicleNote>,
    ) {
        self.counters.commands += 1;
        let before = (self.rules.armed(), self.rules.mode_name());
        let result = match c.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let arm = c.param1 > 0.5;
                verdict_result(match &mut self.rules {
                    Rules::Px4(r) => r.on_arm(t, arm, c.param2, flying),
                    Rules::ArduCopter(r) => r.on_arm(arm, c.param2),
                })
            }
            MavCmd::MAV_CMD_DO_SET_MODE => {
                let custom = (c.param1 as u32)
                    & MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as u32
                    != 0;
                verdict_result(match &mut self.rules {
                    Rules::Px4(r) => {
                        let mode = custom
                            .then(|| Mode::from_custom(c.param2 as u8, c.param3 as u8))
                            .flatten();
                        r.on_set_mode(t, mode)
                    }
                    Rules::ArduCopter(r) => {
                        let mode = custom
                            .then(|| ArduMode::from_number(c.param2 as u32))
                            .flatten();
                        r.on_set_mode(mode)
                    }
                })
            }
            MavCmd::MAV_CMD_NAV_LAND => verdict_result(match &mut self.rules {
                Rules::Px4(r) => r.on_set_mode(t, Some(Mode::Land)),
                Rules::ArduCopter(r) => r.on_set_mode(Some(ArduMode::Land)),
            }),
            MavCmd::MAV_CMD_REQUEST_MESSAGE => match c.param1 as u32 {
                148 => {
                    self.send_autopilot_version();
                    MavResult::MAV_RESULT_ACCEPTED
                }
                245 => {
                    self.send_extended_sys_state(flying);
                    MavResult::MAV_RESULT_ACCEPTED
                }
                0 => {
                    self.send_heartbeat();
                    MavResult::MAV_RESULT_ACCEPTED
                }
                _ => MavResult::MAV_RESULT_UNSUPPORTED,
            },
            // deprecated for REQUEST_MESSAGE, but still sent by older ground stations
            #[allow(deprecated)]
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                self.send_autopilot_version();
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => MavResult::MAV_RESULT_ACCEPTED,
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        };
        let ack = COMMAND_ACK_DATA {
            command: c.command,
            result,
            ..Default::default()
        };
        self.endpoint.send(&MavMessage::COMMAND_ACK(ack));
        let after = (self.rules.armed(), self.rules.mode_name());
        if result != MavResult::MAV_RESULT_ACCEPTED {
            let what = if c.command == MavCmd::MAV_CMD_REQUEST_MESSAGE {
                format!("{:?} (message id {})", c.command, c.param1)
            } else {
                format!("{:?}", c.command)
            };
            self.note(t, notes, format!("{what} refused: {result:?}"));
        } else if after != before {
            self.note(
                t,
                notes,
                format!("{} {}", if after.0 { "armed" } else { "disarmed" }, after.1),
            );
        }
    }

    /// The periodic rules check at `t` (the land detectors, `flying`: the plant is in the air;
    /// PX4's offboard-loss failsafe) and the armed-time integral over `dt`.
    pub fn tick(&mut self, t: f64, dt: f64, flying: bool, notes: &mut Vec<VehicleNote>) {
        if self.rules.armed() {
            self.armed_time += dt;
        }
        match &mut self.rules {
            Rules::Px4(r) => match r.tick(t, !flying) {
                Some(Event::OffboardLost(since)) => self.note(
                    t,
                    notes,
                    format!("offboard lost (no setpoint for {since:.2} s): failsafe AUTO.LAND"),
                ),
                Some(Event::Landed) => self.note(t, notes, "AUTO.LAND: landed, disarmed".into()),
                None => {}
            },
            Rules::ArduCopter(r) => {
                if r.tick(t, !flying) {
                    self.note(t, notes, "LAND: landed, disarmed".into());
                }
            }
        }
    }

    /// `HEARTBEAT`.
    pub fn send_heartbeat(&mut self) {
        let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        let (custom_mode, autopilot, failsafe) = match &self.rules {
            Rules::Px4(r) => {
                base |= match r.mode() {
                    Mode::Manual => MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
                    Mode::Stabilized => {
                        MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
                            | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
                    }
                    Mode::Offboard => {
                        MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
                            | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
                    }
                    Mode::Land => {
                        MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
                            | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
                            | MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED
                    }
                };
                (
                    r.mode().custom_mode(),
                    MavAutopilot::MAV_AUTOPILOT_PX4,
                    r.failsafe(),
                )
            }
            Rules::ArduCopter(r) => {
                base |= MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
                if r.mode() == ArduMode::GuidedNoGps {
                    base |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
                }
                (
                    r.mode().number(),
                    MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                    false,
                )
            }
        };
        if self.rules.armed() {
            base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        let status = if self.crashed {
            MavState::MAV_STATE_EMERGENCY
        } else if failsafe {
            MavState::MAV_STATE_CRITICAL
        } else if self.rules.armed() {
            MavState::MAV_STATE_ACTIVE
        } else {
            MavState::MAV_STATE_STANDBY
        };
        let hb = HEARTBEAT_DATA {
            custom_mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot,
            base_mode: base,
            system_status: status,
            mavlink_version: 3,
        };
        self.endpoint.send(&MavMessage::HEARTBEAT(hb));
        self.counters.heartbeats_sent += 1;
    }

    /// `ATTITUDE_QUATERNION` of `state` at SITL time `t`.
    pub fn send_attitude(&mut self, t: f64, state: &QuadrotorState) {
        let q = q_ned_frd(&state.attitude);
        let msg = ATTITUDE_QUATERNION_DATA {
            time_boot_ms: (t * 1e3) as u32,
            q1: q[0],
            q2: q[1],
            q3: q[2],
            q4: q[3],
            rollspeed: state.omega.x as f32,
            pitchspeed: state.omega.y as f32,
            yawspeed: state.omega.z as f32,
            ..Default::default()
        };
        self.endpoint.send(&MavMessage::ATTITUDE_QUATERNION(msg));
        if self.counters.attitude_sent.is_multiple_of(EULER_EVERY) {
            let (roll, pitch, yaw) = state.attitude.euler_angles();
            let euler = ATTITUDE_DATA {
                time_boot_ms: (t * 1e3) as u32,
                roll: roll as f32,
                pitch: pitch as f32,
                yaw: yaw as f32,
                rollspeed: state.omega.x as f32,
                pitchspeed: state.omega.y as f32,
                yawspeed: state.omega.z as f32,
            };
            self.endpoint.send(&MavMessage::ATTITUDE(euler));
        }
        self.counters.attitude_sent += 1;
    }

    /// `SYS_STATUS` with the battery.
    pub fn send_sys_status(&mut self) {
        let (v, remaining, current) = battery::state(self.armed_time, self.rules.armed());
        let sensors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS;
        let msg = SYS_STATUS_DATA {
            onboard_control_sensors_present: sensors,
            onboard_control_sensors_enabled: sensors,
            onboard_control_sensors_health: sensors,
            voltage_battery: (v * 1e3) as u16,
            current_battery: (current * 100.0) as i16,
            battery_remaining: remaining as i8,
            ..Default::default()
        };
        self.endpoint.send(&MavMessage::SYS_STATUS(msg));
    }

    /// `EXTENDED_SYS_STATE`: landed state.
    pub fn send_extended_sys_state(&mut self, flying: bool) {
        let landed = match (flying, self.rules.landing()) {
            (false, _) => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            (true, true) => MavLandedState::MAV_LANDED_STATE_LANDING,
            (true, false) => MavLandedState::MAV_LANDED_STATE_IN_AIR,
        };
        let msg = EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_MC,
            landed_state: landed,
        };
        self.endpoint.send(&MavMessage::EXTENDED_SYS_STATE(msg));
    }

    /// `AUTOPILOT_VERSION` (MAVLink 2, signing if configured; uid = 0x534d5154_00 + index).
    pub fn send_autopilot_version(&mut self) {
        let msg = AUTOPILOT_VERSION_DATA {
            capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
            uid: 0x534d_5154_0000_0000 + self.index as u64,
            ..Default::default()
        };
        self.endpoint.send(&MavMessage::AUTOPILOT_VERSION(msg));
    }
}
