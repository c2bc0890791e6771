//! ArduPilot SITL's "JSON" physics interface, smqt's side (issue #25: smqt-sim's plant as the
//! physics of N ArduCopter SITL processes). Written from the interface's published description
//! (ArduPilot's `libraries/SITL/examples/JSON/readme.md`) and the behaviour of its
//! implementation (`libraries/SITL/SIM_JSON.cpp`), which are the reference; no code of theirs.
//!
//! **SITL → physics** (UDP, to port 9002 + 10 · instance): one binary servo packet per SITL
//! frame, little-endian:
//!
//! ```text
//! u16 magic = 18458 | u16 frame_rate (Hz) | u32 frame_count | u16 pwm[16]   (40 bytes)
//! u16 magic = 29569 | u16 frame_rate (Hz) | u32 frame_count | u16 pwm[32]   (72 bytes, SERVO_32_ENABLE)
//! ```
//!
//! PWM in µs (1000–2000 typically; 0 = a channel without output). `frame_count` grows by one per
//! frame; with no reply for a second SITL sends the same frame again (the same count); a count
//! that goes backwards is a restarted SITL.
//!
//! **Physics → SITL** (UDP, back to the address the packet came from): one JSON object per
//! step, preceded and followed by a newline (SITL parses the text between the last two line
//! ends it holds, so the first reply must be preceded by one too):
//!
//! ```text
//! {"timestamp":T,"imu":{"gyro":[p,q,r],"accel_body":[ax,ay,az]},"position":[n,e,d],"velocity":[vn,ve,vd],"quaternion":[w,x,y,z]}
//! ```
//!
//! `timestamp` the physics time (s, absolute; a timestamp that goes backwards resets SITL's
//! clock), `imu.gyro` body rates (rad/s, FRD), `imu.accel_body` the specific force (m/s², FRD: what
//! an accelerometer reads, −g·e₃ in the body frame at rest), `position` and `velocity` NED
//! (m, m/s) from the origin, `quaternion` body → NED `[w, x, y, z]`. SITL's parser finds each
//! key with a substring search and reads its value right after `"key":` — **no space after a
//! colon** — and a vector with `sscanf("[%f, %f, %f]")`, so the numbers are plain decimals.
//!
//! [`QuadXMotors`] turns a packet's PWM into the rotor thrusts and body wrench of ArduCopter's
//! quad-X frame (`MOT_PWM_MIN`/`MAX`, `MOT_SPIN_MIN`/`MAX`, `MOT_THST_EXPO`).

use core::fmt::Write as _;

/// The magic of a 16-channel servo packet.
pub const MAGIC_16: u16 = 18458;
/// The magic of a 32-channel servo packet (`SERVO_32_ENABLE = 1`).
pub const MAGIC_32: u16 = 29569;
/// The UDP port SITL instance 0 sends its servo packets to; instance `i` uses `9002 + 10 i`.
pub const BASE_PORT: u16 = 9002;

/// The physics port of SITL instance `instance` (`9002 + 10 · instance`), `None` past 65535.
pub fn physics_port(instance: u16) -> Option<u16> {
    instance
        .checked_mul(10)
        .and_then(|o| BASE_PORT.checked_add(o))
}

/// One servo packet from SITL.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ServoPacket {
    /// The SITL frame rate (Hz): the step the physics should take is 1/rate.
    pub frame_rate: u16,
    /// The frame counter.
    pub frame_count: u32,
    /// PWM per channel (µs); channels past `channels` are 0.
    pub pwm: [u16; 32],
    /// 16 or 32.
    pub channels: u8,
}

/// Why a datagram is not a servo packet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ServoPacketError {
    /// Neither 40 nor 72 bytes.
    Length(usize),
    /// The magic does not match the length's.
    Magic(u16),
}

impl core::fmt::Display for ServoPacketError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Length(n) => write!(
                f,
                "not an ArduPilot servo packet: {n} bytes (40 for 16 channels, 72 for 32)"
            ),
            Self::Magic(m) => write!(
                f,
                "not an ArduPilot servo packet: magic {m} (18458 for 16 channels, 29569 for 32)"
            ),
        }
    }
}

impl std::error::Error for ServoPacketError {}

impl ServoPacket {
    /// The frame of a vehicle whose autopilot is gone ([`super::lockstep::Lockstep::retire`]):
    /// every channel at PWM 0 (below `MOT_PWM_MIN`, so every motor below `MOT_SPIN_MIN`: no
    /// thrust, [`QuadXMotors::rotor_thrust`]), frame rate 0 (it sets no time step).
    pub const fn motors_off() -> Self {
        Self {
            frame_rate: 0,
            frame_count: 0,
            pwm: [0; 32],
            channels: 16,
        }
    }

    /// Reads a datagram (see the module doc).
    pub fn parse(bytes: &[u8]) -> Result<Self, ServoPacketError> {
        let (channels, magic) = match bytes.len() {
            40 => (16usize, MAGIC_16),
            72 => (32usize, MAGIC_32),
            n => return Err(ServoPacketError::Length(n)),
        };
        let u16_at = |i: usize| u16::from_le_bytes([bytes[i], bytes[i + 1]]);
        let got = u16_at(0);
        if got != magic {
            return Err(ServoPacketError::Magic(got));
        }
        let mut pwm = [0u16; 32];
        for (k, p) in pwm.iter_mut().enumerate().take(channels) {
            *p = u16_at(8 + 2 * k);
        }
        Ok(Self {
            frame_rate: u16_at(2),
            frame_count: u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]),
            pwm,
            channels: channels as u8,
        })
    }

    /// The packet's bytes (what SITL sends; for tests and a stand-in SITL).
    pub fn to_bytes(&self) -> Vec<u8> {
        let (magic, n) = if self.channels == 32 {
            (MAGIC_32, 32)
        } else {
            (MAGIC_16, 16)
        };
        let mut b = Vec::with_capacity(8 + 2 * n);
        b.extend_from_slice(&magic.to_le_bytes());
        b.extend_from_slice(&self.frame_rate.to_le_bytes());
        b.extend_from_slice(&self.frame_count.to_le_bytes());
        for p in &self.pwm[..n] {
            b.extend_from_slice(&p.to_le_bytes());
        }
        b
    }
}

/// What the physics does with a servo packet of one instance (lock-step, deduplicated).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameAction {
    /// A new frame: take its PWM, step when every instance has one, reply with the new state.
    Step,
    /// The frame already answered (SITL resends after a second without a reply): send the last
    /// reply again, do not step.
    Resend,
    /// A count lower than the last: the SITL instance restarted; reset its vehicle, then step.
    Restart,
}

/// The frame counter of one SITL instance, as the physics has seen it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameCounter {
    last: Option<u32>,
}

impl FrameCounter {
    /// Classifies `frame_count` and remembers it.
    pub fn accept(&mut self, frame_count: u32) -> FrameAction {
        let action = match self.last {
            Some(last) if frame_count == last => FrameAction::Resend,
            Some(last) if frame_count < last => FrameAction::Restart,
            _ => FrameAction::Step,
        };
        self.last = Some(frame_count);
        action
    }
}

/// One vehicle's state as its SITL instance reads it (see the module doc for frames and units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicsState {
    /// Physics time (s).
    pub timestamp_s: f64,
    /// Body rates, FRD (rad/s).
    pub gyro_frd: [f64; 3],
    /// Specific force, FRD (m/s²).
    pub accel_body_frd: [f64; 3],
    /// Position from the origin, NED (m).
    pub position_ned: [f64; 3],
    /// Velocity, NED (m/s).
    pub velocity_ned: [f64; 3],
    /// Attitude, body (FRD) → NED, `[w, x, y, z]`.
    pub quaternion: [f64; 4],
}

/// A state that cannot be sent: SITL would read a non-finite value as a number it is not.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NonFinite(pub &'static str);

impl core::fmt::Display for NonFinite {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "the physics state's `{}` is not finite: nothing is sent",
            self.0
        )
    }
}

impl std::error::Error for NonFinite {}

impl PhysicsState {
    /// The reply line, `\n{…}\n`, into `out` (cleared first; reused, so that a running link
    /// allocates nothing once the buffer has grown). Numbers are written with Rust's shortest
    /// round-trip formatting (plain decimals or `e` notation, which `strtod`/`sscanf` read);
    /// a non-finite value is refused.
    pub fn write_json(&self, out: &mut String) -> Result<(), NonFinite> {
        let check = |name: &'static str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(NonFinite(name))
            }
        };
        check("timestamp", &[self.timestamp_s])?;
        check("imu.gyro", &self.gyro_frd)?;
        check("imu.accel_body", &self.accel_body_frd)?;
        check("position", &self.position_ned)?;
        check("velocity", &self.velocity_ned)?;
        check("quaternion", &self.quaternion)?;
        out.clear();
        let v = |out: &mut String, a: &[f64]| {
            out.push('[');
            for (k, x) in a.iter().enumerate() {
                if k > 0 {
                    out.push(',');
                }
                let _ = write!(out, "{x:?}");
            }
            out.push(']');
        };
        let _ = write!(
            out,
            "\n{{\"timestamp\":{:?},\"imu\":{{\"gyro\":",
            self.timestamp_s
        );
        v(out, &self.gyro_frd);
        out.push_str(",\"accel_body\":");
        v(out, &self.accel_body_frd);
        out.push_str("},\"position\":");
        v(out, &self.position_ned);
        out.push_str(",\"velocity\":");
        v(out, &self.velocity_ned);
        out.push_str(",\"quaternion\":");
        v(out, &self.quaternion);
        out.push_str("}\n");
        Ok(())
    }
}

/// ArduCopter's motor output, inverted: the rotor thrusts a PWM command gives on a quad-X frame
/// (`FRAME_CLASS` 1, `FRAME_TYPE` 1), from the parameters that shape it. ArduPilot writes
/// $pwm = pwm_{min} + (pwm_{max} - pwm_{min})\,a$ with the actuator
/// $a = s_{min} + (s_{max} - s_{min})\,x$, where $x$ inverts the motors' curve
/// $f = (1 - e)x + e x^2$ for the thrust fraction $f$ (`MOT_THST_EXPO` $= e$, no battery
/// scaling in SITL): the physics reads $a$ from the PWM, $x = (a - s_{min})/(s_{max} - s_{min})$
/// clamped to [0, 1] (below `MOT_SPIN_MIN` the motors idle: no thrust), and
/// $T = T_{max}\,((1 - e)x + e x^2)$.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuadXMotors {
    /// `MOT_PWM_MIN`, `MOT_PWM_MAX` (µs); ArduPilot's 1000 and 2000 when 0.
    pub pwm_range: [f64; 2],
    /// `MOT_SPIN_MIN`, `MOT_SPIN_MAX` (defaults 0.15, 0.95).
    pub spin: [f64; 2],
    /// `MOT_THST_EXPO` $e$ (default 0.65).
    pub expo: f64,
    /// Largest thrust of one rotor (N).
    pub rotor_thrust_max: f64,
    /// Arm length: rotor centre to the body's centre (m).
    pub arm_length: f64,
    /// Rotor drag torque per newton of thrust (N·m/N).
    pub yaw_per_thrust: f64,
}

/// ArduCopter's quad-X motors, motor k on servo output k: the angle of its arm from the nose
/// (deg, clockwise seen from above, i.e. about body +z of FRD) and its yaw factor (+1: CCW
/// propeller, whose drag turns the body clockwise; AP_MotorsMatrix's `MOTOR_FRAME_TYPE_X`).
pub const QUAD_X: [(f64, f64); 4] = [(45.0, 1.0), (-135.0, 1.0), (-45.0, -1.0), (135.0, -1.0)];

impl QuadXMotors {
    /// ArduCopter's defaults for the motors' curve and spin range, with this vehicle's rotors.
    pub fn ardupilot_defaults(rotor_thrust_max: f64, arm_length: f64, yaw_per_thrust: f64) -> Self {
        Self {
            pwm_range: [1000.0, 2000.0],
            spin: [0.15, 0.95],
            expo: 0.65,
            rotor_thrust_max,
            arm_length,
            yaw_per_thrust,
        }
    }

    /// The thrust (N) of motor `k`'s PWM (µs).
    pub fn rotor_thrust(&self, pwm_us: u16) -> f64 {
        let [lo, hi] = self.pwm_range;
        let a = (f64::from(pwm_us) - lo) / (hi - lo);
        let [s0, s1] = self.spin;
        let x = ((a - s0) / (s1 - s0)).clamp(0.0, 1.0);
        self.rotor_thrust_max * ((1.0 - self.expo) * x + self.expo * x * x)
    }

    /// The four rotor thrusts (N) of servo outputs 1–4.
    pub fn rotor_thrusts(&self, packet: &ServoPacket) -> [f64; 4] {
        core::array::from_fn(|k| self.rotor_thrust(packet.pwm[k]))
    }

    /// The body wrench of rotor thrusts `t` (motor order): total thrust (N, along body −z) and
    /// the torque, FRD (N·m): rotor k at $r_k = L(\cos\theta_k, \sin\theta_k, 0)$ pushing
    /// $-T_k e_3$ gives $r_k \times (-T_k e_3) = (-L\sin\theta_k T_k,\ L\cos\theta_k T_k,\ 0)$,
    /// and its drag $\pm c\,T_k$ about $e_3$.
    pub fn body_wrench(&self, t: &[f64; 4]) -> (f64, [f64; 3]) {
        let mut torque = [0.0; 3];
        for (k, &(deg, yaw)) in QUAD_X.iter().enumerate() {
            let th = deg.to_radians();
            torque[0] -= self.arm_length * th.sin() * t[k];
            torque[1] += self.arm_length * th.cos() * t[k];
            torque[2] += yaw * self.yaw_per_thrust * t[k];
        }
        (t.iter().sum(), torque)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ArduPilot's forward path for a thrust fraction f, written from its published formulas
    /// (AP_Motors_Thrust_Linearization `thrust_to_actuator`, AP_MotorsMulticopter
    /// `output_to_pwm`; lift_max 1, no battery scaling): what a vehicle sends for f.
    fn ardupilot_pwm(m: &QuadXMotors, f: f64) -> f64 {
        let e = m.expo;
        let x = ((e - 1.0) + ((1.0 - e) * (1.0 - e) + 4.0 * e * f).sqrt()) / (2.0 * e);
        let a = m.spin[0] + (m.spin[1] - m.spin[0]) * x;
        m.pwm_range[0] + (m.pwm_range[1] - m.pwm_range[0]) * a
    }

    /// The inverse of ArduPilot's output: the thrust fraction it commands comes back, to the
    /// 1-µs PWM quantisation (the slope of T in PWM is at most T_max (1 + e) / (800 µs), so
    /// half a µs is at most 0.10 % of T_max at the defaults); idle below MOT_SPIN_MIN; the
    /// frame's torques have the signs of its geometry.
    #[test]
    fn pwm_gives_the_thrust_ardupilot_asked_for() {
        let m = QuadXMotors::ardupilot_defaults(5.0, 0.17, 0.016);
        let tol = 0.5 * m.rotor_thrust_max * (1.0 + m.expo) / 800.0;
        for f in [0.0, 0.05, 0.3, 0.5, 0.8, 1.0] {
            let pwm = ardupilot_pwm(&m, f).round() as u16;
            let t = m.rotor_thrust(pwm);
            assert!(
                (t - f * m.rotor_thrust_max).abs() <= tol,
                "f {f}: pwm {pwm}, {t} N"
            );
        }
        assert_eq!(m.rotor_thrust(1000), 0.0);
        assert_eq!(m.rotor_thrust(1149), 0.0); // below spin_min: 1150 µs
        assert_eq!(m.rotor_thrust(2000), m.rotor_thrust_max);
        // equal thrusts: no torque; more on motor 1 (front right, CCW): roll left, pitch up,
        // yaw clockwise
        let (total, tau) = m.body_wrench(&[2.0; 4]);
        assert!(
            (total - 8.0).abs() < 1e-12 && tau.iter().all(|x| x.abs() < 1e-12),
            "{tau:?}"
        );
        let (_, tau) = m.body_wrench(&[3.0, 2.0, 2.0, 2.0]);
        assert!(tau[0] < 0.0 && tau[1] > 0.0 && tau[2] > 0.0, "{tau:?}");
        let l = 0.17 * (45f64.to_radians()).sin();
        assert!(
            (tau[0] + l).abs() < 1e-12
                && (tau[1] - l).abs() < 1e-12
                && (tau[2] - 0.016).abs() < 1e-12
        );
    }

    /// A servo packet laid out by hand from the readme's table parses to its fields; the wrong
    /// length or magic is refused with both expected values named.
    #[test]
    fn servo_packets_are_read_as_published() {
        let mut b = Vec::new();
        b.extend_from_slice(&18458u16.to_le_bytes());
        b.extend_from_slice(&400u16.to_le_bytes());
        b.extend_from_slice(&123_456u32.to_le_bytes());
        for k in 0..16u16 {
            b.extend_from_slice(&(1000 + 10 * k).to_le_bytes());
        }
        let p = ServoPacket::parse(&b).unwrap();
        assert_eq!(
            (p.frame_rate, p.frame_count, p.channels),
            (400, 123_456, 16)
        );
        assert_eq!(p.pwm[0], 1000);
        assert_eq!(p.pwm[15], 1150);
        assert_eq!(p.pwm[16], 0);
        assert_eq!(p.to_bytes(), b);
        let mut b32 = Vec::new();
        b32.extend_from_slice(&29569u16.to_le_bytes());
        b32.extend_from_slice(&1200u16.to_le_bytes());
        b32.extend_from_slice(&7u32.to_le_bytes());
        for k in 0..32u16 {
            b32.extend_from_slice(&(1100 + k).to_le_bytes());
        }
        let p = ServoPacket::parse(&b32).unwrap();
        assert_eq!((p.channels, p.pwm[31]), (32, 1131));
        assert_eq!(p.to_bytes(), b32);
        // a 16-channel magic on a 72-byte packet, a short datagram
        let mut wrong = b32.clone();
        wrong[..2].copy_from_slice(&18458u16.to_le_bytes());
        assert_eq!(
            ServoPacket::parse(&wrong),
            Err(ServoPacketError::Magic(18458))
        );
        let e = ServoPacket::parse(&b[..39]).unwrap_err();
        assert!(e.to_string().contains("39 bytes"), "{e}");
        assert_eq!(physics_port(0), Some(9002));
        assert_eq!(physics_port(3), Some(9032));
        assert_eq!(physics_port(6554), None);
    }

    /// SITL's reading of a reply, as `SIM_JSON.cpp` describes it: the text between the last two
    /// line ends; each key found by substring search (after its section); the value read right
    /// after `key":`; a vector with `sscanf("[%f, %f, %f]")` (a space in a scanf format matches
    /// none or more). Written here from that description, to check our replies against it.
    fn sitl_reads(buffer: &str, section: &str, key: &str, n: usize) -> Option<Vec<f64>> {
        let lines: Vec<&str> = buffer.split('\n').collect();
        if lines.len() < 3 {
            return None; // fewer than two line ends: SITL waits
        }
        let line = lines[lines.len() - 2];
        let mut p = line;
        if !section.is_empty() {
            p = &p[p.find(section)? + section.len() + 1..];
        }
        p = &p[p.find(key)? + key.len() + 2..];
        if n == 1 {
            let end = p.find([',', '}']).unwrap_or(p.len());
            return p[..end].parse().ok().map(|x| vec![x]);
        }
        let inner = p.strip_prefix('[')?;
        let inner = &inner[..inner.find(']')?];
        let v: Vec<f64> = inner
            .split(',')
            .map(|s| s.trim().parse())
            .collect::<Result<_, _>>()
            .ok()?;
        (v.len() == n).then_some(v)
    }

    #[test]
    fn replies_read_back_as_sitl_reads_them() {
        let s = PhysicsState {
            timestamp_s: 12.5,
            gyro_frd: [0.01, -0.25, 1e-9],
            accel_body_frd: [0.0, 0.1, -9.80665],
            position_ned: [1.5, -2.25, -1.0],
            velocity_ned: [0.5, 0.0, -0.125],
            quaternion: [0.9238795325112867, 0.0, 0.0, 0.3826834323650898],
        };
        let mut out = String::new();
        s.write_json(&mut out).unwrap();
        assert!(out.starts_with('\n') && out.ends_with('\n'), "{out:?}");
        assert!(!out.contains(": ") && !out.contains(' '), "{out}");
        // valid JSON, the same values (serde_json: an independent parser)
        let j: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        assert_eq!(j["imu"]["accel_body"][2], -9.80665);
        assert_eq!(j["quaternion"][3], 0.3826834323650898);
        // SITL's reading, for the first reply too (it is preceded by a line end)
        assert_eq!(sitl_reads(&out, "", "timestamp", 1), Some(vec![12.5]));
        assert_eq!(
            sitl_reads(&out, "imu", "gyro", 3),
            Some(s.gyro_frd.to_vec())
        );
        assert_eq!(
            sitl_reads(&out, "imu", "accel_body", 3),
            Some(s.accel_body_frd.to_vec())
        );
        assert_eq!(
            sitl_reads(&out, "", "position", 3),
            Some(s.position_ned.to_vec())
        );
        assert_eq!(
            sitl_reads(&out, "", "velocity", 3),
            Some(s.velocity_ned.to_vec())
        );
        assert_eq!(
            sitl_reads(&out, "", "quaternion", 4),
            Some(s.quaternion.to_vec())
        );
        // without the leading line end SITL would not read the first reply
        assert_eq!(sitl_reads(out.trim_start(), "", "timestamp", 1), None);
        // a NaN is never sent
        let bad = PhysicsState {
            velocity_ned: [f64::NAN, 0.0, 0.0],
            ..s
        };
        assert_eq!(bad.write_json(&mut out), Err(NonFinite("velocity")));
    }

    #[test]
    fn frames_step_once_resend_and_restart() {
        let mut c = FrameCounter::default();
        assert_eq!(c.accept(5), FrameAction::Step);
        assert_eq!(c.accept(5), FrameAction::Resend);
        assert_eq!(c.accept(6), FrameAction::Step);
        assert_eq!(c.accept(9), FrameAction::Step); // lost frames: still one step
        assert_eq!(c.accept(0), FrameAction::Restart);
        assert_eq!(c.accept(1), FrameAction::Step);
    }
}
