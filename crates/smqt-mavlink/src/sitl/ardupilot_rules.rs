//! What a SITL vehicle does with arming, mode commands and setpoints when it plays ArduCopter
//! in GUIDED_NOGPS: one pure state machine per vehicle ([`ArduCopterVehicle`]), time in seconds
//! of the SITL clock. Written from ArduPilot's documentation and a reading of ArduCopter's
//! source (4.5–4.7: `mode.h`, `AP_Arming_Copter.cpp`, `GCS_MAVLink_Copter.cpp`,
//! `land_detector.cpp`, `mode_land.cpp`); no ArduPilot code is used.
//!
//! Behaviour modelled:
//! - **Modes** (the heartbeat's `custom_mode` is the mode number, `MAV_CMD_DO_SET_MODE` param2):
//!   STABILIZE (0, the boot mode by default: ArduCopter's `INITIAL_MODE`), GUIDED_NOGPS (20),
//!   LAND (9). Any of them may be entered armed or disarmed; another number is refused
//!   (`MAV_RESULT_UNSUPPORTED` here; ArduCopter has more modes than this SITL flies).
//! - **Arming** (`MAV_CMD_COMPONENT_ARM_DISARM`): refused in a mode that does not allow arming —
//!   LAND among them ("Arm: LAND mode not armable", `Mode::allows_arming` false for LAND) —
//!   answered `MAV_RESULT_FAILED` (ArduPilot's answer to any failed arm or disarm). GUIDED_NOGPS
//!   allows arming from a ground station; STABILIZE does, and then the RC throttle applies: no RC
//!   here, so zero throttle, the motors idle. Arming sets the land detector's "landed".
//! - **Disarm** from a ground station: refused (`MAV_RESULT_FAILED`) while the land detector
//!   says flying ("do not allow disarm via mavlink if we think we are flying",
//!   `AP_Arming_Copter::disarm`), unless forced (param2 = 21196).
//! - **Setpoints** (`SET_ATTITUDE_TARGET`): dropped unless the vehicle is in a guided mode
//!   (`handle_message_set_attitude_target`: "exit if vehicle is not in Guided mode"); in
//!   GUIDED_NOGPS with `GUID_OPTIONS` bit 3 the thrust is the linear thrust fraction
//!   $T/T_{\max}$ (the SITL plant's curve is linear for ArduPilot).
//! - **Land detector**: "landed" once the vehicle has been on the ground for
//!   [`ArduParams::land_detect_s`] (`LAND_DETECTOR_TRIGGER_SEC` = 1 s; ArduCopter also wants the
//!   throttle at its lower limit and no acceleration — on the SITL's ground the plant is not
//!   stepped, which stands for both); "flying" as soon as the plant flies.
//! - **LAND**: level, descend (the SITL plant's descent, [`super::plant::land_thrust`]), and
//!   disarm once landed (`ModeLand`: disarm when `land_complete` at ground idle).
//!
//! Not modelled: RC, pre-arm checks, `GUID_TIMEOUT`, `DISARM_DELAY`'s auto-disarm, EKF, fences.

use super::px4_rules::{Demand, Setpoint, Verdict, FORCE_MAGIC};

/// ArduCopter mode numbers (`ArduCopter/mode.h`, `Mode::Number`).
pub mod number {
    /// STABILIZE
    pub const STABILIZE: u32 = 0;
    /// LAND
    pub const LAND: u32 = 9;
    /// GUIDED_NOGPS
    pub const GUIDED_NOGPS: u32 = 20;
}

/// The timing of the rules (s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArduParams {
    /// On the ground this long → "landed" (`LAND_DETECTOR_TRIGGER_SEC`, 1 s).
    pub land_detect_s: f64,
}

impl Default for ArduParams {
    fn default() -> Self {
        Self { land_detect_s: 1.0 }
    }
}

/// A mode this SITL flies as ArduCopter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArduMode {
    /// STABILIZE (no RC: zero throttle when armed).
    Stabilize,
    /// GUIDED_NOGPS: tracks the latest `SET_ATTITUDE_TARGET`.
    GuidedNoGps,
    /// LAND: the descent, disarm once landed.
    Land,
}

impl ArduMode {
    /// The mode number (`HEARTBEAT.custom_mode`).
    pub fn number(self) -> u32 {
        match self {
            ArduMode::Stabilize => number::STABILIZE,
            ArduMode::GuidedNoGps => number::GUIDED_NOGPS,
            ArduMode::Land => number::LAND,
        }
    }
    /// The mode of a number, `None` for one this SITL does not fly.
    pub fn from_number(n: u32) -> Option<Self> {
        match n {
            number::STABILIZE => Some(ArduMode::Stabilize),
            number::GUIDED_NOGPS => Some(ArduMode::GuidedNoGps),
            number::LAND => Some(ArduMode::Land),
            _ => None,
        }
    }
    /// Its name as ArduPilot prints it.
    pub fn name(self) -> &'static str {
        match self {
            ArduMode::Stabilize => "STABILIZE",
            ArduMode::GuidedNoGps => "GUIDED_NOGPS",
            ArduMode::Land => "LAND",
        }
    }
    /// `Mode::allows_arming` for a ground station's arm.
    pub fn allows_arming(self) -> bool {
        !matches!(self, ArduMode::Land)
    }
}

/// One vehicle's arming, mode and setpoint state as ArduCopter.
#[derive(Clone, Debug)]
pub struct ArduCopterVehicle {
    params: ArduParams,
    armed: bool,
    mode: ArduMode,
    setpoint: Option<Setpoint>,
    /// Since when the vehicle has been on the ground (`None`: flying).
    ground_since: Option<f64>,
    landed: bool,
    dropped_setpoints: u64,
}

impl ArduCopterVehicle {
    /// A disarmed vehicle on the ground in `boot` mode.
    pub fn new(params: ArduParams, boot: ArduMode) -> Self {
        Self {
            params,
            armed: false,
            mode: boot,
            setpoint: None,
            ground_since: Some(f64::NEG_INFINITY),
            landed: true,
            dropped_setpoints: 0,
        }
    }
    /// Armed?
    pub fn armed(&self) -> bool {
        self.armed
    }
    /// The current mode.
    pub fn mode(&self) -> ArduMode {
        self.mode
    }
    /// The land detector's verdict (`ap.land_complete`).
    pub fn landed(&self) -> bool {
        self.landed
    }
    /// Setpoints dropped because the vehicle was not in a guided mode.
    pub fn dropped_setpoints(&self) -> u64 {
        self.dropped_setpoints
    }

    /// A `SET_ATTITUDE_TARGET`: kept in GUIDED_NOGPS, dropped otherwise; returns whether kept.
    pub fn on_setpoint(&mut self, sp: Setpoint) -> bool {
        if self.mode != ArduMode::GuidedNoGps {
            self.dropped_setpoints += 1;
            return false;
        }
        self.setpoint = Some(sp);
        true
    }

    /// `MAV_CMD_COMPONENT_ARM_DISARM` from a ground station; `param2` the force value.
    pub fn on_arm(&mut self, arm: bool, param2: f32) -> Verdict {
        if arm {
            if self.armed {
                return Verdict::Accepted;
            }
            if !self.mode.allows_arming() {
                return Verdict::Failed;
            }
            self.armed = true;
            // AP_Arming_Copter::arm: "landed" until the land detector sees flight
            self.landed = true;
            Verdict::Accepted
        } else {
            if self.armed && !self.landed && param2 != FORCE_MAGIC {
                return Verdict::Failed;
            }
            self.armed = false;
            Verdict::Accepted
        }
    }

    /// A mode change (`None`: a number this SITL does not fly). A new mode forgets the last
    /// setpoint: GUIDED_NOGPS starts from its own level attitude until a setpoint comes.
    pub fn on_set_mode(&mut self, mode: Option<ArduMode>) -> Verdict {
        let Some(mode) = mode else {
            return Verdict::Unsupported;
        };
        if mode != self.mode {
            self.setpoint = None;
        }
        self.mode = mode;
        Verdict::Accepted
    }

    /// Forced disarm (the plant crashed).
    pub fn kill(&mut self) {
        self.armed = false;
    }

    /// The land detector at `t` (`on_ground`: the plant is not flying), and LAND's disarm once
    /// landed. Returns true when LAND disarmed the vehicle this call.
    pub fn tick(&mut self, t: f64, on_ground: bool) -> bool {
        if on_ground {
            let since = *self.ground_since.get_or_insert(t);
            if t - since >= self.params.land_detect_s {
                self.landed = true;
            }
        } else {
            self.ground_since = None;
            self.landed = false;
        }
        if self.mode == ArduMode::Land && self.armed && self.landed {
            self.armed = false;
            return true;
        }
        false
    }

    /// What the motors do now.
    pub fn demand(&self) -> Demand {
        if !self.armed {
            return Demand::Idle;
        }
        match (self.mode, self.setpoint) {
            (ArduMode::GuidedNoGps, Some(sp)) => Demand::Track(sp),
            (ArduMode::Land, _) => Demand::Land,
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

    /// LAND is not armable; GUIDED_NOGPS disarmed, then armed, is; STABILIZE arms but idles.
    #[test]
    fn arming_is_refused_in_land_and_allowed_in_guided_nogps() {
        let mut v = ArduCopterVehicle::new(ArduParams::default(), ArduMode::Land);
        assert_eq!(v.on_arm(true, 0.0), Verdict::Failed);
        assert!(!v.armed());
        assert_eq!(
            v.on_set_mode(Some(ArduMode::GuidedNoGps)),
            Verdict::Accepted
        );
        assert_eq!(v.on_arm(true, 0.0), Verdict::Accepted);
        assert_eq!(v.demand(), Demand::Idle);
        assert!(v.on_setpoint(SP));
        assert_eq!(v.demand(), Demand::Track(SP));
        let mut s = ArduCopterVehicle::new(ArduParams::default(), ArduMode::Stabilize);
        assert_eq!(s.on_arm(true, 0.0), Verdict::Accepted);
        assert!(
            !s.on_setpoint(SP),
            "outside a guided mode a setpoint is dropped"
        );
        assert_eq!((s.demand(), s.dropped_setpoints()), (Demand::Idle, 1));
        assert_eq!(ArduMode::from_number(20), Some(ArduMode::GuidedNoGps));
        assert_eq!(ArduMode::from_number(4), None);
    }

    /// Disarm is refused in the air, accepted a second after touching the ground; LAND
    /// disarms by itself once landed.
    #[test]
    fn disarm_in_the_air_fails_and_land_disarms_once_landed() {
        let mut v = ArduCopterVehicle::new(ArduParams::default(), ArduMode::GuidedNoGps);
        v.on_arm(true, 0.0);
        v.tick(0.0, false);
        assert_eq!(v.on_arm(false, 0.0), Verdict::Failed);
        v.tick(1.0, true);
        assert_eq!(v.on_arm(false, 0.0), Verdict::Failed, "not yet a second");
        v.tick(2.0, true);
        assert_eq!(v.on_arm(false, 0.0), Verdict::Accepted);
        // LAND from the air
        v.on_arm(true, 0.0);
        v.tick(3.0, false);
        v.on_set_mode(Some(ArduMode::Land));
        assert_eq!(v.demand(), Demand::Land);
        assert!(!v.tick(4.0, true));
        assert!(v.tick(5.0, true));
        assert!(!v.armed());
        // forced disarm works in the air
        let mut f = ArduCopterVehicle::new(ArduParams::default(), ArduMode::GuidedNoGps);
        f.on_arm(true, 0.0);
        f.tick(0.0, false);
        assert_eq!(f.on_arm(false, FORCE_MAGIC), Verdict::Accepted);
    }
}
