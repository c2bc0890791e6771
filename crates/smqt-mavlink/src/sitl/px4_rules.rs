//! What a SITL vehicle does with arming, mode commands and setpoints: PX4's offboard rules as
//! one pure state machine per vehicle ([`Px4Vehicle`]), time in seconds of the SITL clock.
//!
//! PX4 behaviour modelled (PX4 user guide, "Offboard Mode", v1.14–v1.16; parameters of the
//! commander and multicopter position controller):
//! - **Proof of life.** The setpoint stream (`SET_ATTITUDE_TARGET`) counts as alive while
//!   consecutive setpoints are at most [`Px4Params::stream_gap`] = 0.5 s apart (PX4: "> 2 Hz").
//! - **Engage.** Switching to offboard (`MAV_CMD_DO_SET_MODE`, custom main mode 6), and arming
//!   while in offboard, is accepted only after the stream has been alive for
//!   [`Px4Params::stream_min`] = 1 s ("PX4 enables offboard control only after receiving the signal
//!   for more than a second"); before that the command is answered
//!   `MAV_RESULT_TEMPORARILY_REJECTED` (what PX4's commander answers a denied transition).
//!   Switching while disarmed is allowed (PX4 arms in offboard too).
//! - **Loss.** In offboard, no setpoint for [`Px4Params::of_loss_t`] (`COM_OF_LOSS_T`, here 1 s)
//!   triggers the offboard-loss failsafe: the vehicle goes to **Land** (`AUTO.LAND`; PX4's
//!   `COM_OBL_RC_ACT` has Land among its actions, and with no position estimate PX4 falls back to
//!   a descent — the model below). A new stream does not take it back: the ground must send the
//!   mode again.
//! - **Land** (failsafe, `MAV_CMD_DO_SET_MODE` AUTO/LAND or `MAV_CMD_NAV_LAND`): level attitude,
//!   a vertical-speed loop descending at [`Px4Params::land_speed`] (`MPC_LAND_SPEED`, default
//!   0.7 m/s) — see [`crate::sitl::plant`] — and disarm at touchdown (PX4's land detector; here
//!   the tool tip reaching the SITL's ground plane).
//! - **Arming** (`MAV_CMD_COMPONENT_ARM_DISARM`): arm accepted when disarmed (in offboard only with
//!   a live stream, see above); disarm accepted on the ground, refused in flight
//!   (`MAV_RESULT_DENIED`) unless forced (param2 = 21196, PX4's magic number). Armed in a mode
//!   other than offboard or land, the motors idle (no RC: zero throttle).
//!
//! Not modelled: RC, position/altitude modes (refused), pre-arm checks, geofence, battery failsafe.

/// PX4 custom main modes (`px4_custom_mode.h`).
pub mod custom {
    /// MANUAL
    pub const MAIN_MANUAL: u8 = 1;
    /// AUTO (sub mode in bits 24..32)
    pub const MAIN_AUTO: u8 = 4;
    /// OFFBOARD
    pub const MAIN_OFFBOARD: u8 = 6;
    /// STABILIZED
    pub const MAIN_STABILIZED: u8 = 7;
    /// AUTO sub mode LAND
    pub const SUB_AUTO_LAND: u8 = 6;
    /// `HEARTBEAT.custom_mode` of a main and sub mode: `main << 16 | sub << 24`.
    pub const fn custom_mode(main: u8, sub: u8) -> u32 {
        ((main as u32) << 16) | ((sub as u32) << 24)
    }
}

/// PX4's "force" value of `MAV_CMD_COMPONENT_ARM_DISARM.param2`.
pub const FORCE_MAGIC: f32 = 21196.0;

/// The timing parameters of the rules (s, m/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Px4Params {
    /// Longest gap between setpoints for the stream to stay alive (s); PX4 "> 2 Hz": 0.5.
    pub stream_gap: f64,
    /// How long the stream must be alive before offboard is accepted (s); 1.
    pub stream_min: f64,
    /// `COM_OF_LOSS_T`: no setpoint this long in offboard → failsafe Land (s); 1.
    pub of_loss_t: f64,
    /// `MPC_LAND_SPEED`: descent speed in Land (m/s); 0.7.
    pub land_speed: f64,
}

impl Default for Px4Params {
    fn default() -> Self {
        Self {
            stream_gap: 0.5,
            stream_min: 1.0,
            of_loss_t: 1.0,
            land_speed: 0.7,
        }
    }
}

/// A vehicle's flight mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// MANUAL (the boot mode here; no RC, so zero throttle when armed).
    Manual,
    /// STABILIZED (as Manual here).
    Stabilized,
    /// OFFBOARD: tracks the latest `SET_ATTITUDE_TARGET`.
    Offboard,
    /// AUTO.LAND: the descent model.
    Land,
}

impl Mode {
    /// `HEARTBEAT.custom_mode` of the mode.
    pub fn custom_mode(self) -> u32 {
        use custom::*;
        match self {
            Mode::Manual => custom_mode(MAIN_MANUAL, 0),
            Mode::Stabilized => custom_mode(MAIN_STABILIZED, 0),
            Mode::Offboard => custom_mode(MAIN_OFFBOARD, 0),
            Mode::Land => custom_mode(MAIN_AUTO, SUB_AUTO_LAND),
        }
    }
    /// The mode of PX4 custom main/sub mode numbers, `None` for a mode this SITL does not fly.
    pub fn from_custom(main: u8, sub: u8) -> Option<Mode> {
        use custom::*;
        match (main, sub) {
            (MAIN_MANUAL, _) => Some(Mode::Manual),
            (MAIN_STABILIZED, _) => Some(Mode::Stabilized),
            (MAIN_OFFBOARD, _) => Some(Mode::Offboard),
            (MAIN_AUTO, SUB_AUTO_LAND) => Some(Mode::Land),
            _ => None,
        }
    }
    /// Its name as PX4 prints it.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Manual => "MANUAL",
            Mode::Stabilized => "STABILIZED",
            Mode::Offboard => "OFFBOARD",
            Mode::Land => "AUTO.LAND",
        }
    }
}

/// The answer to a command (mapped to `MAV_RESULT` by the vehicle).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// `MAV_RESULT_ACCEPTED`
    Accepted,
    /// `MAV_RESULT_TEMPORARILY_REJECTED` (e.g. offboard before 1 s of setpoints)
    TemporarilyRejected,
    /// `MAV_RESULT_DENIED` (e.g. disarm in flight)
    Denied,
    /// `MAV_RESULT_UNSUPPORTED` (a mode this SITL does not fly)
    Unsupported,
    /// `MAV_RESULT_FAILED` (ArduPilot's answer to a refused arm or disarm)
    Failed,
}

/// A setpoint as received: attitude quaternion (FRD → NED, `[w, x, y, z]`) and normalised thrust.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setpoint {
    /// `SET_ATTITUDE_TARGET.q`
    pub q: [f32; 4],
    /// `SET_ATTITUDE_TARGET.thrust` in [0, 1]
    pub thrust: f32,
}

/// What the vehicle's motors are asked to do this period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Demand {
    /// Disarmed, or armed without a flying mode: no thrust.
    Idle,
    /// Offboard: track this setpoint.
    Track(Setpoint),
    /// Land: level, descend at the land speed.
    Land,
}

/// Something that happened, for the log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    /// The offboard-loss failsafe switched to Land (s since the last setpoint).
    OffboardLost(f64),
    /// The land detector disarmed a vehicle in Land on the ground.
    Landed,
}

/// One vehicle's arming, mode and setpoint state.
#[derive(Clone, Debug)]
pub struct Px4Vehicle {
    params: Px4Params,
    armed: bool,
    mode: Mode,
    setpoint: Option<Setpoint>,
    last_setpoint: Option<f64>,
    stream_since: Option<f64>,
    failsafe: bool,
}

impl Px4Vehicle {
    /// A disarmed vehicle in MANUAL that has seen no setpoint.
    pub fn new(params: Px4Params) -> Self {
        Self {
            params,
            armed: false,
            mode: Mode::Manual,
            setpoint: None,
            last_setpoint: None,
            stream_since: None,
            failsafe: false,
        }
    }
    /// Armed?
    pub fn armed(&self) -> bool {
        self.armed
    }
    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }
    /// True after the offboard-loss failsafe fired (until the next accepted mode change).
    pub fn failsafe(&self) -> bool {
        self.failsafe
    }
    /// The latest setpoint, if any.
    pub fn setpoint(&self) -> Option<Setpoint> {
        self.setpoint
    }

    /// The stream is alive at `t` and has been for at least `stream_min`.
    pub fn stream_established(&self, t: f64) -> bool {
        match (self.stream_since, self.last_setpoint) {
            (Some(since), Some(last)) => {
                t - last <= self.params.stream_gap && t - since >= self.params.stream_min
            }
            _ => false,
        }
    }

    /// A `SET_ATTITUDE_TARGET` arrived at `t`.
    pub fn on_setpoint(&mut self, t: f64, sp: Setpoint) {
        let alive = self
            .last_setpoint
            .is_some_and(|last| t - last <= self.params.stream_gap);
        if !alive {
            self.stream_since = Some(t);
        }
        self.last_setpoint = Some(t);
        self.setpoint = Some(sp);
    }

    /// `MAV_CMD_COMPONENT_ARM_DISARM` at `t`; `flying`: the vehicle is in the air; `param2`: the
    /// force value.
    pub fn on_arm(&mut self, t: f64, arm: bool, param2: f32, flying: bool) -> Verdict {
        if arm {
            if self.armed {
                return Verdict::Accepted;
            }
            if self.mode == Mode::Offboard && !self.stream_established(t) {
                return Verdict::TemporarilyRejected;
            }
            self.armed = true;
            Verdict::Accepted
        } else {
            if flying && param2 != FORCE_MAGIC {
                return Verdict::Denied;
            }
            self.armed = false;
            Verdict::Accepted
        }
    }

    /// A mode change to `mode` at `t`.
    pub fn on_set_mode(&mut self, t: f64, mode: Option<Mode>) -> Verdict {
        let Some(mode) = mode else {
            return Verdict::Unsupported;
        };
        if mode == Mode::Offboard && !self.stream_established(t) {
            return Verdict::TemporarilyRejected;
        }
        self.mode = mode;
        self.failsafe = false;
        Verdict::Accepted
    }

    /// Forced disarm (the plant crashed).
    pub fn kill(&mut self) {
        self.armed = false;
    }

    /// The periodic check at `t`, `on_ground`: the plant is not in the air. The land detector
    /// runs at every check, as PX4's does: a vehicle in Land on the ground disarms — also one
    /// that reached Land after the touchdown (its LAND command lost and its offboard-loss
    /// failsafe a second later, while the other vehicle had already set the tool down: with a
    /// one-shot touchdown rule it stayed armed, and `smqt fly` timed out waiting; seen once in a
    /// faulted-flight test with 10 % loss). Then the offboard-loss failsafe.
    pub fn tick(&mut self, t: f64, on_ground: bool) -> Option<Event> {
        if on_ground && self.armed && self.mode == Mode::Land {
            self.armed = false;
            return Some(Event::Landed);
        }
        if self.mode != Mode::Offboard {
            return None;
        }
        let since = self.last_setpoint.map_or(f64::INFINITY, |last| t - last);
        if since >= self.params.of_loss_t {
            self.mode = Mode::Land;
            self.failsafe = true;
            return Some(Event::OffboardLost(since));
        }
        None
    }

    /// What the motors do now.
    pub fn demand(&self) -> Demand {
        if !self.armed {
            return Demand::Idle;
        }
        match (self.mode, self.setpoint) {
            (Mode::Offboard, Some(sp)) => Demand::Track(sp),
            (Mode::Land, _) => Demand::Land,
            _ => Demand::Idle,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SP: Setpoint = Setpoint {
        q: [1.0, 0.0, 0.0, 0.0],
        thrust: 0.5,
    };

    /// Setpoints every `dt` from `from` to `to`; returns the time of the last one (a sum of
    /// `dt`s, not exactly `to`).
    fn stream(v: &mut Px4Vehicle, from: f64, to: f64, dt: f64) -> f64 {
        let (mut t, mut last) = (from, from);
        while t <= to + 1e-12 {
            v.on_setpoint(t, SP);
            last = t;
            t += dt;
        }
        last
    }

    /// PX4's custom-mode encoding (`union px4_custom_mode`: main in byte 2, sub in byte 3).
    #[test]
    fn custom_modes_encode_like_px4() {
        assert_eq!(Mode::Offboard.custom_mode(), 0x0006_0000);
        assert_eq!(Mode::Land.custom_mode(), 0x0604_0000);
        assert_eq!(Mode::from_custom(4, 6), Some(Mode::Land));
        assert_eq!(Mode::from_custom(4, 3), None);
        assert_eq!(Mode::from_custom(3, 0), None);
    }

    /// Offboard needs one second of a live stream; a gap over 0.5 s starts the second again.
    #[test]
    fn offboard_needs_one_second_of_setpoints() {
        let mut v = Px4Vehicle::new(Px4Params::default());
        assert_eq!(v.on_arm(0.0, true, 0.0, false), Verdict::Accepted);
        assert_eq!(
            v.on_set_mode(0.0, Some(Mode::Offboard)),
            Verdict::TemporarilyRejected
        );
        stream(&mut v, 0.0, 0.9, 0.01);
        assert_eq!(
            v.on_set_mode(0.9, Some(Mode::Offboard)),
            Verdict::TemporarilyRejected
        );
        // a 0.6-s gap: the stream restarts at 1.5
        stream(&mut v, 1.5, 2.4, 0.01);
        assert_eq!(
            v.on_set_mode(2.4, Some(Mode::Offboard)),
            Verdict::TemporarilyRejected
        );
        stream(&mut v, 2.41, 2.5, 0.01);
        assert_eq!(v.on_set_mode(2.5, Some(Mode::Offboard)), Verdict::Accepted);
        assert_eq!(v.demand(), Demand::Track(SP));
    }

    /// The stream stops: Land after COM_OF_LOSS_T, disarm at touchdown; disarm refused in flight.
    #[test]
    fn loss_lands_and_touchdown_disarms() {
        let mut v = Px4Vehicle::new(Px4Params::default());
        let last = stream(&mut v, 0.0, 1.2, 0.01);
        v.on_arm(1.2, true, 0.0, false);
        assert_eq!(v.on_set_mode(1.2, Some(Mode::Offboard)), Verdict::Accepted);
        // COM_OF_LOSS_T = 1 s after the last setpoint, within 1 ns ((last + 1) − last is not
        // exactly 1 in floating point)
        assert_eq!(v.tick(last + 1.0 - 1e-9, false), None);
        assert!(matches!(
            v.tick(last + 1.0 + 1e-9, false),
            Some(Event::OffboardLost(_))
        ));
        assert_eq!((v.mode(), v.demand()), (Mode::Land, Demand::Land));
        assert!(v.failsafe());
        assert_eq!(v.on_arm(3.0, false, 0.0, true), Verdict::Denied);
        assert_eq!(v.tick(3.0, false), None); // in the air: still armed
        assert!(v.armed());
        assert_eq!(v.tick(3.01, true), Some(Event::Landed));
        assert!(!v.armed());
        assert_eq!(v.demand(), Demand::Idle);
    }

    /// A vehicle that reaches Land after the tool is down (its failsafe a second late, the
    /// other vehicle having set the tool down) still disarms: the detector runs at every check.
    #[test]
    fn land_after_touchdown_still_disarms() {
        let mut v = Px4Vehicle::new(Px4Params::default());
        let last = stream(&mut v, 0.0, 1.2, 0.01);
        v.on_arm(1.2, true, 0.0, false);
        assert_eq!(v.on_set_mode(1.2, Some(Mode::Offboard)), Verdict::Accepted);
        // on the ground in offboard (the tool already down): armed until its failsafe
        assert_eq!(v.tick(last + 0.5, true), None);
        assert!(v.armed());
        assert!(matches!(
            v.tick(last + 1.1, true),
            Some(Event::OffboardLost(_))
        ));
        assert_eq!(v.tick(last + 1.11, true), Some(Event::Landed));
        assert!(!v.armed());
    }

    /// A forced disarm works in flight; unsupported modes are refused and change nothing.
    #[test]
    fn force_disarm_and_unsupported_modes() {
        let mut v = Px4Vehicle::new(Px4Params::default());
        v.on_arm(0.0, true, 0.0, false);
        assert_eq!(v.on_set_mode(0.0, None), Verdict::Unsupported);
        assert_eq!(v.mode(), Mode::Manual);
        assert_eq!(v.on_arm(0.0, false, FORCE_MAGIC, true), Verdict::Accepted);
        assert!(!v.armed());
    }
}
