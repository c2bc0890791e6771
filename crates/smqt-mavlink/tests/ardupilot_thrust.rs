//! The thrust `smqt fly` sends an ArduPilot Copter is the thrust the vehicle makes.
//!
//! Reference: ArduPilot's published on-board chain for `SET_ATTITUDE_TARGET.thrust` with
//! `GUID_OPTIONS` bit 3 (ArduCopter `ModeGuided::angle_control_run` →
//! `AC_AttitudeControl_Multi::set_throttle_out`, angle boost off → `AP_MotorsMulticopter` →
//! `Thrust_Linearization::thrust_to_actuator`), written here from its equations, with battery and
//! air-density compensation at 1 (`MOT_BAT_VOLT_MAX` = 0, sea level):
//!
//! $$ a(u) = s_{\min} + (s_{\max} - s_{\min})\,\frac{(e - 1) + \sqrt{(1 - e)^2 + 4 e u}}{2e}, $$
//!
//! and motors whose thrust follows the curve `MOT_THST_EXPO` = $e$ was tuned for (the premise of
//! that parameter): $T(a) = T_{\max}((1 - e)\,\bar a + e\,\bar a^2)$, $\bar a = (a - s_{\min}) /
//! (s_{\max} - s_{\min})$. So $T(a(u)) = u\,T_{\max}$: whatever the ground sends is read as a
//! thrust fraction. A flight file whose curve is not linear therefore delivers the wrong thrust
//! (the defect: the README told a lab to put `MOT_THST_EXPO` in the flight file too, and at
//! e = 0.65 and 30 % thrust the vehicle made 1.54 × the commanded thrust).
//!
//! Tolerance: the composed chain is the identity up to rounding of one square root and a few
//! products in f64: 1e-12 of $T_{\max}$ (measured ≈ 1e-15).

use std::path::Path;

use smqt_core::{Rot3, Vec3};
use smqt_mavlink::flight::config::Flight;
use smqt_mavlink::setpoint::{attitude_setpoint, DEFAULT_MIN_THRUST_FOR_DIRECTION_N};
use smqt_mavlink::thrust_curve::ThrustCurve;

/// ArduPilot's defaults for a multicopter (`AP_Motors_Thrust_Linearization.cpp`).
const MOT_THST_EXPO: f64 = 0.65;
const MOT_SPIN_MIN: f64 = 0.15;
const MOT_SPIN_MAX: f64 = 0.95;
/// A learnt hover thrust fraction `MOT_THST_HOVER` and the vehicle's weight (N).
const MOT_THST_HOVER: f64 = 0.35;
const WEIGHT_N: f64 = 0.6 * 9.81;

/// `thrust_to_actuator`: thrust fraction → actuator in [0, 1].
fn ardupilot_thrust_to_actuator(u: f64) -> f64 {
    let e = MOT_THST_EXPO;
    let u = u.clamp(0.0, 1.0);
    let ratio = ((e - 1.0) + ((1.0 - e) * (1.0 - e) + 4.0 * e * u).sqrt()) / (2.0 * e);
    MOT_SPIN_MIN + (MOT_SPIN_MAX - MOT_SPIN_MIN) * ratio.clamp(0.0, 1.0)
}

/// The vehicle's motors: actuator → total thrust (N), on the curve `MOT_THST_EXPO` describes.
fn motor_thrust_n(actuator: f64, max_thrust_n: f64) -> f64 {
    let e = MOT_THST_EXPO;
    let a = (actuator - MOT_SPIN_MIN) / (MOT_SPIN_MAX - MOT_SPIN_MIN);
    max_thrust_n * ((1.0 - e) * a + e * a * a)
}

/// A two-vehicle flight whose first vehicle is an ArduPilot with `curve` (an inline table).
fn flight_with(curve: &str) -> Result<Flight, String> {
    let text = format!(
        r#"
[scenario]
builtin = "s2qt-rectangle"
[mocap]
url = "udp://127.0.0.1:14600"
system_id = 200
[[vehicles]]
system_id = 1
url = "udp://127.0.0.1:14581"
autopilot = "ardupilot"
thrust_curve = {curve}
[[vehicles]]
system_id = 2
url = "udp://127.0.0.1:14582"
thrust_curve = {{ kind = "scenario" }}
"#
    );
    Flight::from_toml_source("flight.toml", &text, Path::new(".")).map_err(|d| d.to_string())
}

/// Thrust made by the vehicle (N) for a commanded `thrust_n` along its body z.
fn delivered_n(curve: &ThrustCurve, thrust_n: f64, vehicle_max_n: f64) -> f64 {
    let sp = attitude_setpoint(
        &Vec3::new(0.0, 0.0, thrust_n),
        &Rot3::identity(),
        0.0,
        curve,
        DEFAULT_MIN_THRUST_FOR_DIRECTION_N,
    );
    motor_thrust_n(ardupilot_thrust_to_actuator(sp.throttle), vehicle_max_n)
}

#[test]
fn a_hover_calibrated_ardupilot_vehicle_makes_the_commanded_thrust() {
    let f = flight_with(&format!(
        "{{ kind = \"hover\", hover_throttle = {MOT_THST_HOVER}, hover_thrust = {WEIGHT_N} }}"
    ))
    .expect("a hover calibration from MOT_THST_HOVER is accepted");
    let max_n = WEIGHT_N / MOT_THST_HOVER;
    let curve = f.curves[0];
    assert!((curve.max_thrust_n() - max_n).abs() <= 1e-12 * max_n);
    let mut worst = 0.0_f64;
    for k in 0..=100 {
        let t = max_n * f64::from(k) / 100.0;
        worst = worst.max((delivered_n(&curve, t, max_n) - t).abs());
    }
    println!("worst delivered − commanded thrust: {worst:.2e} N of {max_n:.2} N");
    assert!(worst <= 1e-12 * max_n, "{worst} N");
}

/// Every curve a lab could have written for an ArduPilot vehicle (the old README's advice among
/// them) is either refused, naming the key, or delivers the commanded thrust.
#[test]
fn no_accepted_ardupilot_curve_applies_the_expo_twice() {
    let max_n = WEIGHT_N / MOT_THST_HOVER;
    let candidates = [
        (
            format!("{{ kind = \"expo\", max_thrust = {max_n}, expo = {MOT_THST_EXPO} }}"),
            "vehicles[0].thrust_curve.expo",
        ),
        (
            format!(
                "{{ kind = \"hover\", hover_throttle = {MOT_THST_HOVER}, hover_thrust = {WEIGHT_N}, expo = {MOT_THST_EXPO} }}"
            ),
            "vehicles[0].thrust_curve.expo",
        ),
        (
            format!("{{ kind = \"scenario\", expo = {MOT_THST_EXPO} }}"),
            "vehicles[0].thrust_curve.expo",
        ),
        (
            format!("{{ kind = \"table\", points = [[0.5, {}], [1.0, {max_n}]] }}", 0.3 * max_n),
            "vehicles[0].thrust_curve.kind",
        ),
    ];
    for (curve_toml, key) in &candidates {
        match flight_with(curve_toml) {
            Ok(f) => {
                let curve = f.curves[0];
                let vehicle_max = curve.max_thrust_n();
                let t = 0.3 * vehicle_max;
                let ratio = delivered_n(&curve, t, vehicle_max) / t;
                panic!(
                    "accepted {curve_toml}: the vehicle makes {ratio:.3} × the commanded thrust at 30 %"
                );
            }
            Err(msg) => {
                assert!(
                    msg.contains(key),
                    "{curve_toml}: the error names {key}: {msg}"
                );
                assert!(msg.contains("MOT_THST_EXPO"), "{msg}");
            }
        }
    }
}
