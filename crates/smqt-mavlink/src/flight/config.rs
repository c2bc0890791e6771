//! The flight file, FLIGHT.toml: serde, validation, errors located as `file:line:column` with
//! the key path (the scenario's [`Diagnostic`]).
//!
//! ```toml
//! [flight]
//! rate_hz = 100            # control rate (≥ 100 Hz; PX4 leaves offboard under 2 Hz)
//! ramp_s = 2.0             # ramp from the measured rest pose to the reference, and back
//! mission_s = 10.0         # optional: default the scenario's duration
//! attitude_rate_hz = 100   # ATTITUDE_QUATERNION rate asked of each vehicle in preflight (0: don't; the robust layer's observer needs it)
//! system_id = 245          # ours (and component_id = 191, onboard computer); every system id
//!                          # (ours, the mocap's, each vehicle's) must be unique and not 0
//! land_timeout_s = 30      # after a refused disarm: the wait for every heartbeat to say disarmed
//! # durations: finite, positive; mission_s ≤ 3600 s, [flight] waits ≤ 600 s, [safety] ≤ 10 s
//! signing_key_file = "lab.key"   # optional: MAVLink 2 signing on every link (32 bytes / 64 hex)
//!
//! [scenario]
//! builtin = "s2qt-rectangle"     # or file = "scenarios/x.toml" (relative to this file)
//!
//! [mocap]
//! url = "udpout://127.0.0.1:14600"  # the mocap bridge's link (crate::link::url: udpin://,
//! system_id = 200                   # udpout:// (or udp://), tcp://, serial://)
//!
//! [safety]
//! max_tip_error = 0.3            # m, against the active reference
//! max_tilt_deg = 30              # tool tilt (R0 e3 vs Rd e3)
//! geofence_min = [-3, -3, -3]    # tool centre of mass, world NED (m)
//! geofence_max = [3, 3, 0.5]
//! mocap_timeout_s = 0.2
//! link_timeout_s = 0.5           # a vehicle's attitude stream (ATTITUDE_QUATERNION, ≥ 50 Hz)
//! heartbeat_timeout_s = 3.5      # its HEARTBEAT (1 Hz on PX4 and ArduPilot: 3 missed + margin)
//!
//! [[vehicles]]                   # one per quadrotor, in the scenario's order (two here)
//! system_id = 1
//! url = "udpin://0.0.0.0:14540"  # listen (PX4 SITL sends to 14540 + i); or tcp://IP:5760 ...
//! autopilot = "px4"              # or "ardupilot"
//! thrust_curve = { kind = "scenario" }   # or expo / hover / table, see ThrustCurveSpec
//!
//! [[vehicles]]
//! system_id = 2
//! url = "udpin://0.0.0.0:14541"
//! thrust_curve = { kind = "scenario" }
//! ```

use smqt_core::shown::Num;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use smqt_sim::scenario::diagnostic::{toml_diagnostic, Diagnostic, SpanIndex};
use smqt_sim::scenario::Scenario;

use super::machine::Limits;
use crate::autopilot::Autopilot;
use crate::link::{Endpoint, SigningKey};
use crate::thrust_curve::ThrustCurve;

/// The whole flight file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightFile {
    /// Timing and identity.
    #[serde(default)]
    pub flight: FlightSection,
    /// Model, controller, allocator, reference.
    pub scenario: ScenarioSource,
    /// The tool's state source.
    pub mocap: MocapSpec,
    /// Limits.
    #[serde(default)]
    pub safety: SafetySpec,
    /// One per quadrotor, in the scenario's order.
    pub vehicles: Vec<VehicleSpec>,
}

/// `[flight]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlightSection {
    /// Control rate (Hz).
    pub rate_hz: f64,
    /// Ramp time (s), up and down.
    pub ramp_s: f64,
    /// Mission time (s); `None`: the scenario's duration.
    pub mission_s: Option<f64>,
    /// Setpoints streamed before offboard is asked for (s; PX4 wants > 1 s).
    pub warmup_s: f64,
    /// Longest wait for preflight conditions (s).
    pub preflight_timeout_s: f64,
    /// Command acknowledgement timeout (s).
    pub command_timeout_s: f64,
    /// Attempts per command.
    pub command_attempts: u8,
    /// Longest wait for a phase's vehicle state (armed, in the mode) after the acks (s).
    pub state_timeout_s: f64,
    /// Longest wait, after a refused disarm and the land mode, for every vehicle's heartbeat to
    /// say disarmed (s); past it the flight ends non-zero ("landing timed out").
    pub land_timeout_s: f64,
    /// `ATTITUDE_QUATERNION` rate asked of every vehicle in preflight (Hz,
    /// `MAV_CMD_SET_MESSAGE_INTERVAL`, once a second); 0: ask nothing (the autopilot's stream
    /// rates are configured).
    pub attitude_rate_hz: f64,
    /// Our system id.
    pub system_id: u8,
    /// Our component id.
    pub component_id: u8,
    /// Signing key file (relative to the flight file).
    pub signing_key_file: Option<PathBuf>,
}

impl Default for FlightSection {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            ramp_s: 2.0,
            mission_s: None,
            warmup_s: 1.2,
            preflight_timeout_s: 10.0,
            command_timeout_s: 0.5,
            command_attempts: 3,
            state_timeout_s: 3.0,
            // ArduCopter's LAND descends at LAND_SPEED (0.5 m/s) below LAND_ALT_LOW and
            // disarms about a second after touchdown: 30 s covers a descent from ~10 m
            land_timeout_s: 30.0,
            attitude_rate_hz: 100.0,
            system_id: 245,
            component_id: 191,
            signing_key_file: None,
        }
    }
}

/// `[scenario]`: exactly one of `builtin`, `file`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSource {
    /// A built-in scenario's name.
    pub builtin: Option<String>,
    /// A scenario file (relative to the flight file).
    pub file: Option<PathBuf>,
}

/// `[mocap]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MocapSpec {
    /// The bridge's link ([`crate::link::url`]: `udpin://`, `udpout://`, `tcp://`, `serial://`).
    pub url: String,
    /// The bridge's system id.
    pub system_id: u8,
}

/// `[safety]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetySpec {
    /// Largest tip error (m).
    pub max_tip_error: f64,
    /// Largest tool tilt from the reference's (deg).
    pub max_tilt_deg: f64,
    /// Geofence corner (NED, m).
    pub geofence_min: [f64; 3],
    /// Geofence corner (NED, m).
    pub geofence_max: [f64; 3],
    /// Mocap staleness limit (s).
    pub mocap_timeout_s: f64,
    /// Vehicle link staleness limit (s): the age of its newest attitude message.
    pub link_timeout_s: f64,
    /// Vehicle heartbeat staleness limit (s); heartbeats come at 1 Hz, so this must be above 1 s.
    pub heartbeat_timeout_s: f64,
    /// Lowest battery voltage for preflight (V; 0: not checked).
    pub min_battery_v: f64,
}

impl Default for SafetySpec {
    fn default() -> Self {
        Self {
            max_tip_error: 0.3,
            max_tilt_deg: 30.0,
            geofence_min: [-5.0, -5.0, -5.0],
            geofence_max: [5.0, 5.0, 0.5],
            mocap_timeout_s: 0.2,
            link_timeout_s: 0.5,
            heartbeat_timeout_s: 3.5,
            min_battery_v: 0.0,
        }
    }
}

/// The state machine's limits and times: `[safety]` and `[flight]` as given, the mission
/// `mission_s` long (s). The one place the file's sections become [`Limits`].
pub fn limits(s: &SafetySpec, f: &FlightSection, mission_s: f64) -> Limits {
    Limits {
        max_tip_error: s.max_tip_error,
        max_tilt_deg: s.max_tilt_deg,
        geofence: (s.geofence_min, s.geofence_max),
        mocap_timeout_s: s.mocap_timeout_s,
        link_timeout_s: s.link_timeout_s,
        heartbeat_timeout_s: s.heartbeat_timeout_s,
        min_battery_v: s.min_battery_v,
        warmup_s: f.warmup_s,
        ramp_s: f.ramp_s,
        mission_s,
        preflight_timeout_s: f.preflight_timeout_s,
        command_timeout_s: f.command_timeout_s,
        command_attempts: f.command_attempts,
        state_timeout_s: f.state_timeout_s,
        land_timeout_s: f.land_timeout_s,
    }
}

/// A vehicle's thrust curve in the flight file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum ThrustCurveSpec {
    /// From the scenario's rotor model: $T_{\max}$ = 4 × `rotor_thrust_max`, exponent `expo`.
    Scenario {
        /// Exponent $e$ (default 0: linear).
        #[serde(default)]
        expo: f64,
    },
    /// $T(u) = T_{\max}((1-e)u + eu^2)$.
    Expo {
        /// $T_{\max}$ (N).
        max_thrust: f64,
        /// $e$ (default 0: linear).
        #[serde(default)]
        expo: f64,
    },
    /// A hover calibration.
    Hover {
        /// Throttle that hovers the vehicle alone (ArduPilot: `MOT_THST_HOVER`).
        hover_throttle: f64,
        /// Its weight (N).
        hover_thrust: f64,
        /// $e$ (default 0: linear).
        #[serde(default)]
        expo: f64,
    },
    /// Thrust-stand points `[throttle, thrust_N]`.
    Table {
        /// The points.
        points: Vec<[f64; 2]>,
    },
}

/// `[[vehicles]]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    /// Its system id.
    pub system_id: u8,
    /// Its autopilot component id.
    #[serde(default = "one")]
    pub component_id: u8,
    /// Its link ([`crate::link::url`]: `udpin://`, `udpout://`, `tcp://`, `serial://`).
    pub url: String,
    /// PX4 or ArduPilot.
    #[serde(default = "px4")]
    pub autopilot: Autopilot,
    /// Its thrust curve.
    pub thrust_curve: ThrustCurveSpec,
}

fn one() -> u8 {
    1
}
fn px4() -> Autopilot {
    Autopilot::Px4
}

/// A validated flight: the file, its scenario, each vehicle's endpoint and curve.
#[derive(Clone, Debug)]
pub struct Flight {
    /// The file as parsed.
    pub file: FlightFile,
    /// The scenario.
    pub scenario: Scenario,
    /// Each vehicle's endpoint.
    pub endpoints: Vec<Endpoint>,
    /// The mocap's endpoint.
    pub mocap_endpoint: Endpoint,
    /// Each vehicle's thrust curve.
    pub curves: Vec<ThrustCurve>,
    /// The signing key file, resolved.
    pub key_path: Option<PathBuf>,
    /// The signing key, read from `key_path` when the file was validated (the one read of it).
    pub key: Option<SigningKey>,
}

/// The longest mission (s): a multirotor's battery lasts 10–30 min; an hour is never a flight,
/// and a bigger number is a typo that would also stretch the flight loop's tick bound.
pub const MAX_MISSION_S: f64 = 3600.0;
/// The longest ramp, warm-up, wait or timeout of `[flight]` (s).
pub const MAX_WAIT_S: f64 = 600.0;
/// The longest staleness limit of `[safety]` (s): past it a vehicle flies blind that long.
pub const MAX_STALE_S: f64 = 10.0;
/// The highest `safety.min_battery_v` (V): above a 14S pack's 58.8 V, with room.
pub const MAX_BATTERY_V: f64 = 100.0;

/// One validation error: the key path and the message.
struct Invalid(String, String);

fn invalid(path: impl Into<String>, msg: impl Into<String>) -> Invalid {
    Invalid(path.into(), msg.into())
}

impl Flight {
    /// Parses and validates `text` (the file `file`; relative paths from `base`).
    pub fn from_toml_source(file: &str, text: &str, base: &Path) -> Result<Self, Box<Diagnostic>> {
        let parsed: FlightFile =
            toml::from_str(text).map_err(|e| Box::new(toml_diagnostic(file, text, &e)))?;
        Self::validate(parsed, base).map_err(|Invalid(path, message)| {
            let index = SpanIndex::new(text);
            let span = index
                .span_of(&path, false)
                .or_else(|| index.nearest(&path).map(|(_, s)| s));
            Box::new(Diagnostic::at(file, text, span, message).with_path(Some(path)))
        })
    }

    /// Reads and validates a flight file.
    pub fn from_path(path: &Path) -> Result<Self, Box<Diagnostic>> {
        let shown = smqt_sim::show_path::show(path).to_string();
        let text = smqt_sim::input_file::text(path).map_err(|e| {
            Box::new(Diagnostic::at(
                &shown,
                "",
                None,
                format!("cannot read the flight file: {e}"),
            ))
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        Self::from_toml_source(&shown, &text, base)
    }

    fn validate(file: FlightFile, base: &Path) -> Result<Self, Invalid> {
        let f = &file.flight;
        // every duration: a finite, positive number of seconds, at most `max`
        let seconds = |path: &str, v: f64, max: f64| {
            if v.is_finite() && v > 0.0 && v <= max {
                Ok(())
            } else {
                Err(invalid(
                    path,
                    format!(
                        "must be a positive number of seconds, at most {} s (got {})",
                        Num(max),
                        Num(v)
                    ),
                ))
            }
        };
        let positive = |path: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(
                    path,
                    format!("must be a positive number (got {})", Num(v)),
                ))
            }
        };
        if !(f.rate_hz.is_finite() && (100.0..=1000.0).contains(&f.rate_hz)) {
            return Err(invalid(
                "flight.rate_hz",
                format!("must be in [100, 1000] Hz (got {})", Num(f.rate_hz)),
            ));
        }
        seconds("flight.ramp_s", f.ramp_s, MAX_WAIT_S)?;
        if let Some(m) = f.mission_s {
            seconds("flight.mission_s", m, MAX_MISSION_S)?;
        }
        if !(f.warmup_s.is_finite() && f.warmup_s >= 1.0 && f.warmup_s <= MAX_WAIT_S) {
            return Err(invalid(
                "flight.warmup_s",
                format!("must be at least 1 s (PX4 wants a second of setpoints before offboard) and at most {MAX_WAIT_S} s (got {})", Num(f.warmup_s)),
            ));
        }
        if !(f.attitude_rate_hz == 0.0 || (10.0..=1000.0).contains(&f.attitude_rate_hz)) {
            return Err(invalid(
                "flight.attitude_rate_hz",
                format!(
                    "must be 0 (ask nothing) or in [10, 1000] Hz (got {})",
                    Num(f.attitude_rate_hz)
                ),
            ));
        }
        seconds(
            "flight.preflight_timeout_s",
            f.preflight_timeout_s,
            MAX_WAIT_S,
        )?;
        seconds("flight.command_timeout_s", f.command_timeout_s, MAX_WAIT_S)?;
        seconds("flight.state_timeout_s", f.state_timeout_s, MAX_WAIT_S)?;
        seconds("flight.land_timeout_s", f.land_timeout_s, MAX_WAIT_S)?;
        if f.command_attempts == 0 {
            return Err(invalid("flight.command_attempts", "must be at least 1"));
        }
        if f.system_id == 0 {
            return Err(invalid(
                "flight.system_id",
                "must be 1..=255 (0 addresses every system)",
            ));
        }
        if f.component_id == 0 {
            return Err(invalid(
                "flight.component_id",
                "must be 1..=255 (0 addresses every component)",
            ));
        }
        let s = &file.safety;
        positive("safety.max_tip_error", s.max_tip_error)?;
        if !(s.max_tilt_deg.is_finite() && s.max_tilt_deg > 0.0 && s.max_tilt_deg <= 90.0) {
            return Err(invalid("safety.max_tilt_deg", "must be in (0, 90] degrees"));
        }
        seconds("safety.mocap_timeout_s", s.mocap_timeout_s, MAX_STALE_S)?;
        seconds("safety.link_timeout_s", s.link_timeout_s, MAX_STALE_S)?;
        if !(s.heartbeat_timeout_s.is_finite()
            && s.heartbeat_timeout_s > 1.0
            && s.heartbeat_timeout_s <= MAX_STALE_S)
        {
            return Err(invalid(
                "safety.heartbeat_timeout_s",
                format!(
                    "must be more than 1 s (autopilots send HEARTBEAT at 1 Hz) and at most {MAX_STALE_S} s, the longest staleness of [safety] (got {})",
                    Num(s.heartbeat_timeout_s)
                ),
            ));
        }
        // a battery level above any pack's (a 14S pack is 58.8 V full; 100 V leaves room for
        // any multirotor's) can never be met: preflight could never pass
        if !(s.min_battery_v.is_finite() && (0.0..=MAX_BATTERY_V).contains(&s.min_battery_v)) {
            return Err(invalid(
                "safety.min_battery_v",
                format!(
                    "must be from 0 to {MAX_BATTERY_V} V (got {}): above any multirotor pack, preflight could never pass",
                    Num(s.min_battery_v)
                ),
            ));
        }
        for k in 0..3 {
            let (lo, hi) = (s.geofence_min[k], s.geofence_max[k]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(invalid(
                    "safety.geofence_max",
                    format!("geofence_min[{k}] = {lo} must be below geofence_max[{k}] = {hi}"),
                ));
            }
        }
        let scenario = match (&file.scenario.builtin, &file.scenario.file) {
            (Some(name), None) => smqt_sim::scenario::builtin(name).ok_or_else(|| {
                invalid(
                    "scenario.builtin",
                    format!(
                        "unknown built-in `{name}` (one of {})",
                        smqt_sim::scenario::builtin_names().join(", ")
                    ),
                )
            })?,
            (None, Some(path)) => {
                let p = base.join(path);
                let text = smqt_sim::input_file::text(&p).map_err(|e| {
                    invalid(
                        "scenario.file",
                        format!("cannot read {}: {e}", smqt_sim::show_path::show(&p)),
                    )
                })?;
                Scenario::from_toml_source(&smqt_sim::show_path::show(&p).to_string(), &text)
                    .map_err(|d| {
                        invalid("scenario.file", format!("the scenario is invalid:\n{d}"))
                    })?
            }
            _ => {
                return Err(invalid(
                    "scenario",
                    "give exactly one of `builtin` and `file`",
                ))
            }
        };
        let n = scenario
            .quad_count()
            .map_err(|e| invalid("scenario", e.to_string()))?;
        if file.vehicles.len() != n {
            return Err(invalid(
                "vehicles",
                format!(
                    "the scenario has {n} quadrotors, the flight file {} vehicles",
                    file.vehicles.len()
                ),
            ));
        }
        let compiled = scenario
            .compile()
            .map_err(|e| invalid("scenario", e.to_string()))?;
        if scenario.controller.tip_force_feedforward {
            // the flight's tick is given no tip force (no sensor on board): the law would feed
            // forward zero, silently unlike the scenario it names
            return Err(invalid(
                "scenario",
                "its controller feeds the measured tip force forward \
                 (controller.tip_force_feedforward = true), but a flight measures no tip force: \
                 set it to false in the scenario",
            ));
        }
        if let Some(r) = scenario
            .controller
            .robust
            .filter(|r| r.observer_gain > 0.0 && f.attitude_rate_hz == 0.0)
        {
            // the observer integrates the thrusts as the quadrotors apply them, which a flight
            // measures from the vehicles' ATTITUDE_QUATERNION stream (run.rs)
            return Err(invalid(
                "flight.attitude_rate_hz",
                format!(
                    "0 asks for no attitude stream, but the scenario's robust layer runs the \
                     disturbance observer (controller.robust.observer_gain = {}), which needs \
                     the thrusts as the vehicles apply them, from their attitudes: ask for the \
                     stream (e.g. 100) or set observer_gain = 0",
                    r.observer_gain
                ),
            ));
        }
        let rotor_max = rotor_thrust_max(&compiled);
        let mut endpoints = Vec::new();
        let mut curves = Vec::new();
        for (i, v) in file.vehicles.iter().enumerate() {
            let at = |k: &str| format!("vehicles[{i}].{k}");
            if v.system_id == 0 {
                return Err(invalid(
                    at("system_id"),
                    "must be 1..=255 (0 addresses every system)",
                ));
            }
            if v.system_id == f.system_id {
                return Err(invalid(
                    at("system_id"),
                    format!(
                        "{} is ours (flight.system_id): every system id must be unique",
                        v.system_id
                    ),
                ));
            }
            if v.system_id == file.mocap.system_id {
                return Err(invalid(
                    at("system_id"),
                    format!(
                        "{} is the mocap's (mocap.system_id): every system id must be unique",
                        v.system_id
                    ),
                ));
            }
            if let Some(j) = file.vehicles[..i]
                .iter()
                .position(|w| w.system_id == v.system_id)
            {
                return Err(invalid(
                    at("system_id"),
                    format!("{} is used twice (also vehicles[{j}].system_id): every system id must be unique", v.system_id),
                ));
            }
            endpoints.push(Endpoint::parse(&v.url).map_err(|e| invalid(at("url"), e))?);
            if v.autopilot.thrust_is_linear() {
                linear_curve_only(&v.thrust_curve)
                    .map_err(|(key, why)| invalid(at(&format!("thrust_curve.{key}")), why))?;
            }
            let curve = match &v.thrust_curve {
                ThrustCurveSpec::Scenario { expo } => {
                    let t = rotor_max.get(i).copied().unwrap_or(0.0) * 4.0;
                    ThrustCurve::expo(t, *expo)
                }
                ThrustCurveSpec::Expo { max_thrust, expo } => ThrustCurve::expo(*max_thrust, *expo),
                ThrustCurveSpec::Hover {
                    hover_throttle,
                    hover_thrust,
                    expo,
                } => ThrustCurve::from_hover(*hover_throttle, *hover_thrust, *expo),
                ThrustCurveSpec::Table { points } => {
                    let pts: Vec<(f64, f64)> = points.iter().map(|p| (p[0], p[1])).collect();
                    ThrustCurve::table(&pts)
                }
            }
            .map_err(|e| invalid(at("thrust_curve"), e.to_string()))?;
            curves.push(curve);
        }
        let mocap_endpoint =
            Endpoint::parse(&file.mocap.url).map_err(|e| invalid("mocap.url", e))?;
        // two listening links cannot bind one address: refused here, not at the flight's start
        let listening = endpoints.iter().chain(std::iter::once(&mocap_endpoint));
        let keys = (0..file.vehicles.len())
            .map(|i| format!("vehicles[{i}].url"))
            .chain(std::iter::once("mocap.url".to_owned()));
        let mut bound: Vec<(std::net::SocketAddr, String)> = Vec::new();
        for (ep, key) in listening.zip(keys) {
            if let Some(a) = ep.listen_addr() {
                if let Some((_, first)) = bound.iter().find(|(b, _)| b.port() == a.port()) {
                    return Err(invalid(
                        key,
                        format!("listens on port {} as {first} does: every udpin:// link needs its own port", a.port()),
                    ));
                }
                bound.push((a, key));
            }
        }
        if file.mocap.system_id == 0 {
            return Err(invalid(
                "mocap.system_id",
                "must be 1..=255 (0 addresses every system)",
            ));
        }
        if file.mocap.system_id == f.system_id {
            return Err(invalid(
                "mocap.system_id",
                format!(
                    "{} is ours (flight.system_id): every system id must be unique",
                    f.system_id
                ),
            ));
        }
        let key_path = f.signing_key_file.as_ref().map(|p| base.join(p));
        let key = match &key_path {
            Some(p) => {
                Some(SigningKey::from_file(p).map_err(|e| invalid("flight.signing_key_file", e))?)
            }
            None => None,
        };
        Ok(Self {
            file,
            scenario,
            endpoints,
            mocap_endpoint,
            curves,
            key_path,
            key,
        })
    }

    /// The control period (s).
    pub fn period_s(&self) -> f64 {
        1.0 / self.file.flight.rate_hz
    }
}

/// A curve for an autopilot that takes linear thrust ([`Autopilot::thrust_is_linear`]): exponent
/// 0 and no table, else the key (below `thrust_curve`) and why.
fn linear_curve_only(spec: &ThrustCurveSpec) -> Result<(), (&'static str, String)> {
    const WHY: &str = "ArduPilot linearises its motors itself (MOT_THST_EXPO): with GUID_OPTIONS \
                       bit 3 its `thrust` is the thrust fraction T/T_max, so a curve here would \
                       apply the expo twice";
    match spec {
        ThrustCurveSpec::Scenario { expo }
        | ThrustCurveSpec::Expo { expo, .. }
        | ThrustCurveSpec::Hover { expo, .. }
            if *expo != 0.0 =>
        {
            Err((
                "expo",
                format!("must be 0 for ArduPilot (got {}): {WHY}; set MOT_THST_EXPO on the vehicle instead", Num(*expo)),
            ))
        }
        ThrustCurveSpec::Table { .. } => Err((
            "kind",
            format!("a table is refused for ArduPilot: {WHY}; give `hover` (hover_throttle = MOT_THST_HOVER) or `expo` with max_thrust"),
        )),
        _ => Ok(()),
    }
}

/// Each quadrotor's largest rotor thrust (N) in a compiled scenario.
fn rotor_thrust_max(compiled: &smqt_sim::scenario::CompiledScenario) -> Vec<f64> {
    smqt_sim::with_run_config!(compiled, N, c => c.run_info().attachments.iter().map(|a| a.rotor_thrust_max).collect(), else Vec::new())
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[flight]
rate_hz = 100
[scenario]
builtin = "s2qt-rectangle"
[mocap]
url = "udp://127.0.0.1:14600"
system_id = 200
[[vehicles]]
system_id = 1
url = "udp://127.0.0.1:14581"
thrust_curve = { kind = "scenario" }
[[vehicles]]
system_id = 2
url = "udp://127.0.0.1:14582"
autopilot = "ardupilot"
thrust_curve = { kind = "hover", hover_throttle = 0.4, hover_thrust = 5.9 }
"#;

    #[test]
    fn a_good_file_validates() {
        let f = Flight::from_toml_source("f.toml", GOOD, Path::new(".")).unwrap();
        assert_eq!(f.curves.len(), 2);
        assert_eq!(f.file.vehicles[1].autopilot, Autopilot::Ardupilot);
        assert!(f.curves[0].max_thrust_n() > 0.0);
    }

    /// The error of GOOD with `from` replaced by `to`.
    fn refused(from: &str, to: &str) -> Diagnostic {
        let bad = GOOD.replace(from, to);
        *Flight::from_toml_source("f.toml", &bad, Path::new(".")).unwrap_err()
    }

    /// A scenario whose robust layer runs the observer flies with the vehicles' attitude stream
    /// (the applied thrusts) and is refused without it, at `flight.attitude_rate_hz`.
    #[test]
    fn an_observer_scenario_needs_the_attitude_stream() {
        let dir = std::env::temp_dir().join(format!("smqt-obs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut sc = smqt_sim::scenario::builtin("s2qt-rectangle").unwrap();
        sc.controller.robust = Some(smqt_core::robust::RobustConfig {
            predict: true,
            observer_gain: 5.0,
            ..Default::default()
        });
        std::fs::write(dir.join("obs.toml"), sc.to_commented_toml().unwrap()).unwrap();
        let text = GOOD.replace("builtin = \"s2qt-rectangle\"", "file = \"obs.toml\"");
        let ok = Flight::from_toml_source("f.toml", &text, &dir);
        let off = text.replace("rate_hz = 100", "rate_hz = 100\nattitude_rate_hz = 0");
        let refused = Flight::from_toml_source("f.toml", &off, &dir);
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(ok.is_ok(), "{:?}", ok.err());
        let d = *refused.unwrap_err();
        assert_eq!(
            d.key_path.as_deref(),
            Some("flight.attitude_rate_hz"),
            "{}",
            d.message
        );
        assert!(d.message.contains("observer_gain = 5"), "{}", d.message);
    }

    /// A scenario whose law feeds the tip force forward is refused: a flight measures none.
    #[test]
    fn a_tip_force_feedforward_scenario_is_refused() {
        let dir = std::env::temp_dir().join(format!("smqt-ff-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut sc = smqt_sim::scenario::builtin("s2qt-rectangle").unwrap();
        sc.controller.tip_force_feedforward = true;
        std::fs::write(dir.join("ff.toml"), sc.to_commented_toml().unwrap()).unwrap();
        let text = GOOD.replace("builtin = \"s2qt-rectangle\"", "file = \"ff.toml\"");
        let d = *Flight::from_toml_source("f.toml", &text, &dir).unwrap_err();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(d.key_path.as_deref(), Some("scenario"), "{}", d.message);
        assert!(d.message.contains("tip_force_feedforward"), "{}", d.message);
        // the same scenario without it is accepted
        sc.controller.tip_force_feedforward = false;
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("ff.toml"), sc.to_commented_toml().unwrap()).unwrap();
        let ok = Flight::from_toml_source("f.toml", &text, &dir);
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(ok.is_ok(), "{:?}", ok.err());
    }

    #[test]
    fn errors_are_located() {
        let at = |d: &Diagnostic| (d.line, d.key_path.clone());
        let key = |k: &str| Some(k.to_owned());
        let d = refused("rate_hz = 100", "rate_hz = 10");
        assert_eq!(at(&d), (Some(3), key("flight.rate_hz")));
        let d = refused("system_id = 2\n", "system_id = 2\nspeed = 3\n");
        assert!(d.message.contains("unknown field `speed`"), "{}", d.message);
        assert_eq!(d.line, Some(15));
        let d = refused("udp://127.0.0.1:14582", "udp://nowhere");
        assert_eq!(at(&d), (Some(15), key("vehicles[1].url")));
        let d = refused("system_id = 2\n", "system_id = 1\n");
        assert!(d.message.contains("used twice"));
        let d = refused("rate_hz = 100", "rate_hz = 100\nattitude_rate_hz = 5");
        assert_eq!(at(&d), (Some(4), key("flight.attitude_rate_hz")));
        let off = GOOD.replace("rate_hz = 100", "rate_hz = 100\nattitude_rate_hz = 0");
        assert!(Flight::from_toml_source("f.toml", &off, Path::new(".")).is_ok());
    }

    /// Every class of flight file that cannot fly is refused at its key, with the line: system
    /// ids not unique across ours, the mocap's and the vehicles' (or 0); a UDP port 0, an
    /// unspecified, broadcast or multicast peer; a serial baud of 0 or past MAX_BAUD, or no
    /// device; durations not finite, not positive, or past their stated maximum.
    #[test]
    fn every_unflyable_class_is_refused_at_its_key() {
        let cases: &[(&str, &str, &str, &str)] = &[
            // (from, to, key, words in the message)
            (
                "rate_hz = 100",
                "rate_hz = 100\nsystem_id = 200",
                "mocap.system_id",
                "unique",
            ),
            (
                "system_id = 2\n",
                "system_id = 200\n",
                "vehicles[1].system_id",
                "mocap",
            ),
            (
                "system_id = 2\n",
                "system_id = 245\n",
                "vehicles[1].system_id",
                "ours",
            ),
            (
                "system_id = 2\n",
                "system_id = 1\n",
                "vehicles[1].system_id",
                "vehicles[0]",
            ),
            (
                "system_id = 2\n",
                "system_id = 0\n",
                "vehicles[1].system_id",
                "0",
            ),
            (
                "rate_hz = 100",
                "rate_hz = 100\nsystem_id = 0",
                "flight.system_id",
                "0",
            ),
            (
                "rate_hz = 100",
                "rate_hz = 100\ncomponent_id = 0",
                "flight.component_id",
                "0",
            ),
            (
                "udp://127.0.0.1:14582",
                "udp://127.0.0.1:0",
                "vehicles[1].url",
                "port 0",
            ),
            (
                "udp://127.0.0.1:14600",
                "udp://127.0.0.1:0",
                "mocap.url",
                "port 0",
            ),
            (
                "udp://127.0.0.1:14582",
                "udp://255.255.255.255:14582",
                "vehicles[1].url",
                "broadcast",
            ),
            (
                "udp://127.0.0.1:14582",
                "udp://0.0.0.0:14582",
                "vehicles[1].url",
                "unspecified",
            ),
            (
                "udp://127.0.0.1:14582",
                "udp://[::]:14582",
                "vehicles[1].url",
                "unspecified",
            ),
            (
                "udp://127.0.0.1:14582",
                "udp://239.1.2.3:14582",
                "vehicles[1].url",
                "multicast",
            ),
            (
                "udp://127.0.0.1:14582",
                "serial:///dev/ttyUSB0:0",
                "vehicles[1].url",
                "baud",
            ),
            (
                "udp://127.0.0.1:14582",
                "tcp://localhost:5760",
                "vehicles[1].url",
                "no host names) and a port, e.g. tcp://127.0.0.1:5760",
            ),
            (
                "udp://127.0.0.1:14582",
                "udpin://127.0.0.1:0",
                "vehicles[1].url",
                "port 0",
            ),
            (
                "udp://127.0.0.1:14600",
                "mavlink://127.0.0.1:14600",
                "mocap.url",
                "accepted: udpin://IP:PORT (listen), udpout://IP:PORT",
            ),
            (
                "udp://127.0.0.1:14582",
                "serial:///dev/ttyUSB0:4294967295",
                "vehicles[1].url",
                "baud",
            ),
            (
                "udp://127.0.0.1:14582",
                "serial://:57600",
                "vehicles[1].url",
                "device",
            ),
            (
                "rate_hz = 100",
                "rate_hz = 100\nmission_s = 1e308",
                "flight.mission_s",
                "3600",
            ),
            (
                "rate_hz = 100",
                "rate_hz = 100\nramp_s = 1e308",
                "flight.ramp_s",
                "600",
            ),
            (
                "rate_hz = 100",
                "rate_hz = 100\nwarmup_s = 1e308",
                "flight.warmup_s",
                "600",
            ),
            (
                "rate_hz = 100",
                "rate_hz = 100\npreflight_timeout_s = 1e308",
                "flight.preflight_timeout_s",
                "600",
            ),
            (
                "rate_hz = 100",
                "rate_hz = 100\ncommand_timeout_s = 1e308",
                "flight.command_timeout_s",
                "600",
            ),
            (
                "rate_hz = 100",
                "rate_hz = 100\nstate_timeout_s = inf",
                "flight.state_timeout_s",
                "600",
            ),
            (
                "rate_hz = 100",
                "rate_hz = 100\nland_timeout_s = nan",
                "flight.land_timeout_s",
                "600",
            ),
            (
                "rate_hz = 100",
                "rate_hz = 100\nland_timeout_s = -1",
                "flight.land_timeout_s",
                "positive",
            ),
            (
                "[[vehicles]]\nsystem_id = 1",
                "[safety]\nmocap_timeout_s = 1e308\n[[vehicles]]\nsystem_id = 1",
                "safety.mocap_timeout_s",
                "10",
            ),
            (
                "[[vehicles]]\nsystem_id = 1",
                "[safety]\nlink_timeout_s = 1e308\n[[vehicles]]\nsystem_id = 1",
                "safety.link_timeout_s",
                "10",
            ),
            (
                "[[vehicles]]\nsystem_id = 1",
                "[safety]\nheartbeat_timeout_s = 1e308\n[[vehicles]]\nsystem_id = 1",
                "safety.heartbeat_timeout_s",
                "at most 10 s",
            ),
            // issue #24's trial: 11 s passed (the bound was the waits' 600 s, not [safety]'s 10),
            // and a battery level no pack reaches passed, so preflight could never pass
            (
                "[[vehicles]]\nsystem_id = 1",
                "[safety]\nheartbeat_timeout_s = 11\n[[vehicles]]\nsystem_id = 1",
                "safety.heartbeat_timeout_s",
                "at most 10 s",
            ),
            (
                "[[vehicles]]\nsystem_id = 1",
                "[safety]\nmin_battery_v = 1e308\n[[vehicles]]\nsystem_id = 1",
                "safety.min_battery_v",
                "from 0 to 100 V (got 1e308)",
            ),
        ];
        for (from, to, key, words) in cases {
            assert!(GOOD.contains(from), "{from}");
            let d = refused(from, to);
            assert_eq!(d.key_path.as_deref(), Some(*key), "{to}: {}", d.message);
            assert!(d.line.is_some() && d.column.is_some(), "{to}: no line:col");
            assert!(
                d.message.contains(words),
                "{to}: `{words}` not in {}",
                d.message
            );
        }
        // the bounds themselves are accepted
        let ok = GOOD.replace(
            "rate_hz = 100",
            "rate_hz = 100\nmission_s = 3600\nland_timeout_s = 600",
        );
        assert!(Flight::from_toml_source("f.toml", &ok, Path::new(".")).is_ok());
    }

    /// Every link form is accepted in a flight file; two `udpin://` links on one port are
    /// refused at the second, naming the first.
    #[test]
    fn every_link_form_is_accepted_and_a_shared_udpin_port_is_refused() {
        let text = GOOD
            .replace("udp://127.0.0.1:14600", "udpin://0.0.0.0:14550")
            .replace("udp://127.0.0.1:14581", "tcp://127.0.0.1:5760")
            .replace("udp://127.0.0.1:14582", "udpin://127.0.0.1:14541");
        let f = Flight::from_toml_source("f.toml", &text, Path::new(".")).unwrap();
        assert!(matches!(f.endpoints[0], Endpoint::Tcp { .. }));
        assert!(matches!(f.endpoints[1], Endpoint::UdpIn { .. }));
        assert!(matches!(f.mocap_endpoint, Endpoint::UdpIn { .. }));
        let shared = text.replace("udpin://0.0.0.0:14550", "udpin://0.0.0.0:14541");
        let d = *Flight::from_toml_source("f.toml", &shared, Path::new(".")).unwrap_err();
        assert_eq!(d.key_path.as_deref(), Some("mocap.url"), "{}", d.message);
        assert!(d.line.is_some() && d.column.is_some());
        assert!(d.message.contains("vehicles[1].url"), "{}", d.message);
    }

    /// The signing key is read once, when the file is validated, bounded: a key file on
    /// /dev/zero is refused "too large" at once (it used to be read forever).
    #[test]
    fn the_key_is_read_at_validation_and_bounded() {
        let text = GOOD.replace(
            "rate_hz = 100",
            "rate_hz = 100\nsigning_key_file = \"/dev/zero\"",
        );
        let d = *Flight::from_toml_source("f.toml", &text, Path::new(".")).unwrap_err();
        assert_eq!(d.key_path.as_deref(), Some("flight.signing_key_file"));
        assert!(d.message.contains("too large"), "{}", d.message);
        let dir = std::env::temp_dir().join(format!("smqt-key-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("lab.key"), "ab".repeat(32)).unwrap();
        let text = GOOD.replace(
            "rate_hz = 100",
            "rate_hz = 100\nsigning_key_file = \"lab.key\"",
        );
        let f = Flight::from_toml_source("f.toml", &text, &dir);
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(f.unwrap().key.is_some());
    }
}
