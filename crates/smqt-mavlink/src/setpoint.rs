//! The command of one quadrotor: allocated $\Gamma_i$ (tool frame, N) and the measured tool
//! attitude $R_0$ → desired attitude quaternion and normalised thrust → MAVLink
//! `SET_ATTITUDE_TARGET` (PX4 offboard, ArduPilot GUIDED_NOGPS).
//!
//! ## Frames
//! smqt's world is North-East-Down, its bodies Forward-Right-Down (docs/ARCHITECTURE.md); rotations
//! body → world. MAVLink's `SET_ATTITUDE_TARGET.q` is the rotation from `MAV_FRAME_BODY_FRD` to
//! `MAV_FRAME_LOCAL_NED` as a Hamilton quaternion `[w, x, y, z]`, and the vehicle's thrust acts
//! along its **−body z** axis. So the frame change from smqt to MAVLink is the identity,
//! [`q_ned_frd_from_smqt`], written out so that it is one function to change. Motion-capture
//! systems and ROS often publish East-North-Up / Forward-Left-Up poses instead; the explicit change
//! is [`q_ned_frd_from_enu_flu`] (and back, [`q_enu_flu_from_ned_frd`]):
//! $$ R^{ned}_{frd} = T\,R^{enu}_{flu}\,F,\qquad
//!    T = \begin{pmatrix}0&1&0\\1&0&0\\0&0&-1\end{pmatrix}\ (\text{ENU}\to\text{NED}),\qquad
//!    F = \operatorname{diag}(1,-1,-1)\ (\text{FRD}\to\text{FLU}), $$
//! both $T$ and $F$ being their own inverses.
//!
//! ## The thrust vector
//! With $\Gamma_i = \lambda_i R_0^\top R_i e_3$ (docs/ARCHITECTURE.md), the world vector
//! $f_i = R_0\Gamma_i = \lambda_i R_i e_3$ is the quadrotor's body z axis (down, FRD) scaled by its
//! collective thrust; the rotors' force on the quadrotor is $-f_i$ (up when level), which is
//! exactly PX4's "thrust along −body z". Hence
//! $$ b_3 = f_i / |f_i|,\qquad \lambda_i = |f_i| = |\Gamma_i|,\qquad u_i = \text{curve}^{-1}(\lambda_i). $$
//!
//! ## Yaw held: the minimal tilt of a yaw-only attitude
//! The desired attitude is the yaw-only attitude $R_z(\psi)$ tilted by the *shortest* rotation
//! that brings $e_3$ onto $b_3$ (swing–twist decomposition, twist $\psi$ about body z):
//! $$ q_d = q_{\text{tilt}} \otimes q_z(\psi),\qquad
//!    q_z(\psi) = (\cos\tfrac\psi2,\,0,\,0,\,\sin\tfrac\psi2),\qquad
//!    q_{\text{tilt}} = \frac{(1 + c,\; e_3\times b_3)}{\sqrt{2(1+c)}} =
//!    \frac{(1 + b_{3z},\,-b_{3y},\,b_{3x},\,0)}{\sqrt{2(1+b_{3z})}},\quad c = e_3\cdot b_3. $$
//! $q_{\text{tilt}}$ has no z component, so the twist of $q_d$ about body z is exactly $\psi$:
//! $\psi = 2\,\mathrm{atan2}(q_z, q_w)$ — the test's independent check. (smqt-core's own
//! thrust-direction loop projects a heading vector instead, [`smqt_core::attitude::desired_attitude`];
//! both have body z $= b_3$, they differ only in how "yaw" is kept.)
//!
//! Singular and unsafe cases, explicit:
//! - $1 + c <$ [`INVERTED_EPS`] ($b_3$ within about 1e-4 rad of $-e_3$: thrust pointing the
//!   vehicle upside down): the tilt is a half turn about the yawed x axis, $q_{\text{tilt}} = (0,1,0,0)$,
//!   [`SetpointFlags::inverted`] set. Never reached by a tool allocation (the cones keep $b_3$
//!   near $+e_3$), but defined.
//! - $|\Gamma_i| <$ `min_thrust_for_direction`: the direction is undefined; the attitude is level
//!   with the yaw held ($q_d = q_z(\psi)$), the thrust is that of $|\Gamma_i|$,
//!   [`SetpointFlags::thrust_too_small`] set.
//! - any non-finite $\Gamma_i$, $R_0$ or $\psi$: **idle thrust** ($u = 0$) and a **level attitude**
//!   (yaw held when $\psi$ is finite, else identity), [`SetpointFlags::non_finite_input`] set:
//!   never a NaN on the wire. The flight state machine treats it as an abort cause.
//!
//! Everything here is allocation-free and panic-free: [`SetpointEncoder::encode`] turns the
//! measured state into N framed messages in the caller's buffers.

use mavlink::dialects::common::{AttitudeTargetTypemask, SET_ATTITUDE_TARGET_DATA};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion};
use smqt_core::{Rot3, Vec3};

use crate::link::{FrameBuf, Framer};
use crate::thrust_curve::ThrustCurve;

/// Below this $1 + e_3\cdot b_3$ the thrust axis counts as pointing straight up (vehicle
/// inverted; $\approx (10^{-4}\,\text{rad})^2/2$).
pub const INVERTED_EPS: f64 = 5e-9;

/// The default `min_thrust_for_direction` (N): below it a thrust vector has no direction.
pub const DEFAULT_MIN_THRUST_FOR_DIRECTION_N: f64 = 1e-3;

/// The type mask sent: body rates ignored (no feed-forward rates), attitude and thrust used,
/// `thrust_body` not set.
pub fn type_mask() -> AttitudeTargetTypemask {
    AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
        | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
        | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
}

/// ENU → NED axis change $T$ (its own inverse).
fn t_ned_enu() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
}

/// FRD → FLU axis change $F$ (its own inverse).
fn f_flu_frd() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vec3::new(1.0, -1.0, -1.0))
}

/// smqt (NED world, FRD body, body → world) → MAVLink (`BODY_FRD` → `LOCAL_NED`): the identity,
/// written as a function so that the frame change is in one place.
pub fn q_ned_frd_from_smqt(r_world_body: &Rot3) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(r_world_body)
}

/// MAVLink `BODY_FRD` → `LOCAL_NED` → smqt's body → world rotation (identity change).
pub fn smqt_from_q_ned_frd(q_ned_frd: &UnitQuaternion<f64>) -> Rot3 {
    q_ned_frd.to_rotation_matrix()
}

/// A FLU body → ENU world attitude as FRD body → NED world: $T R F$ (module doc).
pub fn q_ned_frd_from_enu_flu(q_enu_flu: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    let r = t_ned_enu() * q_enu_flu.to_rotation_matrix().matrix() * f_flu_frd();
    UnitQuaternion::from_rotation_matrix(&Rot3::from_matrix_unchecked(r))
}

/// A FRD body → NED world attitude as FLU body → ENU world: $T R F$ again.
pub fn q_enu_flu_from_ned_frd(q_ned_frd: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    let r = t_ned_enu() * q_ned_frd.to_rotation_matrix().matrix() * f_flu_frd();
    UnitQuaternion::from_rotation_matrix(&Rot3::from_matrix_unchecked(r))
}

/// A position or velocity in ENU as NED: $(e, n, u) \mapsto (n, e, -u)$.
pub fn ned_from_enu(v_enu: &Vec3) -> Vec3 {
    Vec3::new(v_enu.y, v_enu.x, -v_enu.z)
}

/// A body-frame vector (angular velocity) in FLU as FRD: $(x, y, z) \mapsto (x, -y, -z)$.
pub fn frd_from_flu(v_flu: &Vec3) -> Vec3 {
    Vec3::new(v_flu.x, -v_flu.y, -v_flu.z)
}

/// What was special about a setpoint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SetpointFlags {
    /// A non-finite input: idle thrust, level attitude.
    pub non_finite_input: bool,
    /// $|\Gamma_i|$ below the direction threshold: level attitude, yaw held.
    pub thrust_too_small: bool,
    /// The thrust axis pointed straight up: half-turn tilt.
    pub inverted: bool,
}

/// One quadrotor's attitude setpoint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeSetpoint {
    /// Desired attitude, `BODY_FRD` → `LOCAL_NED`.
    pub q_ned_frd: UnitQuaternion<f64>,
    /// Desired collective thrust $\lambda_i$ (N).
    pub thrust_n: f64,
    /// Normalised thrust $u_i \in [0, 1]$ from the vehicle's curve.
    pub throttle: f64,
    /// Special cases.
    pub flags: SetpointFlags,
}

/// $q_z(\psi)$; identity for a non-finite $\psi$.
fn q_yaw(yaw_rad: f64) -> UnitQuaternion<f64> {
    if yaw_rad.is_finite() {
        let (s, c) = (0.5 * yaw_rad).sin_cos();
        UnitQuaternion::new_unchecked(Quaternion::new(c, 0.0, 0.0, s))
    } else {
        UnitQuaternion::identity()
    }
}

/// The minimal rotation taking $e_3$ onto the unit vector `b3` (module doc), and whether it was
/// the inverted special case.
fn q_tilt(b3: &Vec3) -> (UnitQuaternion<f64>, bool) {
    let one_plus_c = 1.0 + b3.z;
    if one_plus_c < INVERTED_EPS {
        return (
            UnitQuaternion::new_unchecked(Quaternion::new(0.0, 1.0, 0.0, 0.0)),
            true,
        );
    }
    let q = Quaternion::new(one_plus_c, -b3.y, b3.x, 0.0);
    (UnitQuaternion::new_normalize(q), false)
}

/// The setpoint of one quadrotor (module doc): thrust vector $\Gamma_i$ (tool frame, N), measured
/// tool attitude $R_0$ (tool → world NED), held yaw $\psi$ (rad, about world down), thrust curve.
pub fn attitude_setpoint(
    gamma_tool: &Vec3,
    r0: &Rot3,
    yaw_rad: f64,
    curve: &ThrustCurve,
    min_thrust_for_direction_n: f64,
) -> AttitudeSetpoint {
    let mut flags = SetpointFlags::default();
    let finite = gamma_tool.iter().all(|x| x.is_finite())
        && r0.matrix().iter().all(|x| x.is_finite())
        && yaw_rad.is_finite();
    if !finite {
        flags.non_finite_input = true;
        return AttitudeSetpoint {
            q_ned_frd: q_yaw(yaw_rad),
            thrust_n: 0.0,
            throttle: 0.0,
            flags,
        };
    }
    let f_world = r0 * gamma_tool;
    let thrust_n = f_world.norm();
    let q_d = if thrust_n >= min_thrust_for_direction_n && thrust_n > 0.0 {
        let (tilt, inverted) = q_tilt(&(f_world / thrust_n));
        flags.inverted = inverted;
        tilt * q_yaw(yaw_rad)
    } else {
        flags.thrust_too_small = true;
        q_yaw(yaw_rad)
    };
    AttitudeSetpoint {
        q_ned_frd: q_ned_frd_from_smqt(&q_d.to_rotation_matrix()),
        thrust_n,
        throttle: curve.throttle(thrust_n),
        flags,
    }
}

/// The yaw $\psi$ (rad) of an attitude as its twist about body z: $2\,\mathrm{atan2}(q_z, q_w)$
/// after the minimal tilt is removed — the "yaw" that [`attitude_setpoint`] holds. Used to hold
/// each vehicle's measured yaw at the start of a flight.
pub fn twist_yaw(q_ned_frd: &UnitQuaternion<f64>) -> f64 {
    let b3 = q_ned_frd * Vec3::z();
    let (tilt, _) = q_tilt(&b3);
    let twist = tilt.inverse() * q_ned_frd;
    let yaw = 2.0 * twist.k.atan2(twist.w);
    // wrap to (-π, π]
    if yaw > core::f64::consts::PI {
        yaw - 2.0 * core::f64::consts::PI
    } else if yaw <= -core::f64::consts::PI {
        yaw + 2.0 * core::f64::consts::PI
    } else {
        yaw
    }
}

/// Who a vehicle's `SET_ATTITUDE_TARGET` goes to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleTarget {
    /// The vehicle's MAVLink system id.
    pub system_id: u8,
    /// Its autopilot component id (1 = `MAV_COMP_ID_AUTOPILOT1`).
    pub component_id: u8,
    /// Its thrust curve.
    pub curve: ThrustCurve,
    /// The yaw it holds (rad, NED).
    pub yaw_rad: f64,
}

/// The message of one setpoint: `q` as `f32` `[w, x, y, z]` (NED/FRD), thrust $u$ in [0, 1],
/// body rates ignored ([`type_mask`]).
pub fn set_attitude_target(
    sp: &AttitudeSetpoint,
    target: &VehicleTarget,
    time_boot_ms: u32,
) -> SET_ATTITUDE_TARGET_DATA {
    let q = sp.q_ned_frd.quaternion();
    SET_ATTITUDE_TARGET_DATA {
        time_boot_ms,
        target_system: target.system_id,
        target_component: target.component_id,
        type_mask: type_mask(),
        q: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
        body_roll_rate: 0.0,
        body_pitch_rate: 0.0,
        body_yaw_rate: 0.0,
        thrust: sp.throttle.clamp(0.0, 1.0) as f32,
        thrust_body: [0.0; 3],
    }
}

/// Turns one tick's allocation into N framed `SET_ATTITUDE_TARGET` messages, allocation-free.
#[derive(Clone, Debug)]
pub struct SetpointEncoder<const N: usize> {
    /// The vehicles, in allocation order.
    pub targets: [VehicleTarget; N],
    /// Direction threshold (N).
    pub min_thrust_for_direction_n: f64,
}

impl<const N: usize> SetpointEncoder<N> {
    /// The encoder of `targets` with the default direction threshold.
    pub fn new(targets: [VehicleTarget; N]) -> Self {
        Self {
            targets,
            min_thrust_for_direction_n: DEFAULT_MIN_THRUST_FOR_DIRECTION_N,
        }
    }

    /// The N setpoints of thrusts `gammas` (tool frame, N) at the measured tool attitude `r0`.
    pub fn setpoints(&self, gammas: &[Vec3; N], r0: &Rot3) -> [AttitudeSetpoint; N] {
        core::array::from_fn(|i| {
            let (g, t) = (&gammas[i], &self.targets[i]);
            attitude_setpoint(g, r0, t.yaw_rad, &t.curve, self.min_thrust_for_direction_n)
        })
    }

    /// One tick: the N setpoints, each framed by its vehicle's `framers[i]` (sequence, signing)
    /// into `out[i]`. Returns the setpoints (for the log).
    pub fn encode(
        &self,
        gammas: &[Vec3; N],
        r0: &Rot3,
        time_boot_ms: u32,
        framers: &mut [Framer; N],
        out: &mut [FrameBuf; N],
    ) -> [AttitudeSetpoint; N] {
        let sps = self.setpoints(gammas, r0);
        for ((sp, t), (framer, buf)) in sps
            .iter()
            .zip(self.targets.iter())
            .zip(framers.iter_mut().zip(out.iter_mut()))
        {
            framer.frame(&set_attitude_target(sp, t, time_boot_ms), buf);
        }
        sps
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use smqt_core::so3::exp;

    fn curve() -> ThrustCurve {
        ThrustCurve::expo(30.0, 0.3).unwrap()
    }

    /// A deterministic spread of directions (golden spiral) and attitudes.
    fn cases() -> Vec<(Vec3, Rot3, f64)> {
        (0..400)
            .map(|k| {
                let kf = k as f64;
                let z = 1.0 - 2.0 * (kf + 0.5) / 400.0;
                let phi = kf * 2.399_963_229_728_653;
                let r = (1.0 - z * z).sqrt();
                let dir = Vec3::new(r * phi.cos(), r * phi.sin(), z);
                let r0 = exp(&Vec3::new(
                    0.3 * (kf * 0.7).sin(),
                    -0.2 * kf.cos(),
                    1.3 * kf,
                ));
                let gamma = r0.inverse() * dir * (1.0 + 0.05 * kf);
                (gamma, r0, -3.0 + 6.0 * ((kf * 0.37) % 1.0))
            })
            .collect()
    }

    /// Body z of $q_d$ is $b_3 = R_0\Gamma/|\Gamma|$ to a derived bound. $q_{\text{tilt}} \propto
    /// (1 + b_{3z}, -b_{3y}, b_{3x}, 0)$ has $|q|^2 = 2(1 + b_{3z})$ only if $|b_3| = 1$; the
    /// computed $b_3$ is unit to $\delta \le 3\varepsilon$, and the normalisation then scales the
    /// rotated $e_3$'s horizontal part by $1 - \delta/(2(1 + b_{3z}))$: an error of
    /// $3\varepsilon\,|b_{3,xy}|/(2(1 + b_{3z}))$, large near the inverted case ($b_{3z} \to -1$:
    /// 2.4e-15 seen at $b_{3z} = -0.9975$), plus a few roundings (2e-15) for the products and the
    /// yaw factor, which leaves $e_3$ fixed.
    #[test]
    fn body_z_is_the_thrust_direction_and_yaw_is_kept() {
        for (gamma, r0, yaw) in cases() {
            let sp = attitude_setpoint(&gamma, &r0, yaw, &curve(), 1e-3);
            let b3 = (r0 * gamma).normalize();
            if sp.flags.inverted {
                continue;
            }
            let z = sp.q_ned_frd * Vec3::z();
            let tol = 2e-15 + 3.0 * f64::EPSILON * b3.xy().norm() / (2.0 * (1.0 + b3.z));
            assert!((z - b3).norm() < tol, "{z} vs {b3} (bound {tol:e})");
            assert!((sp.q_ned_frd.quaternion().norm() - 1.0).abs() < 1e-15);
            // independent reference: nalgebra's shortest arc, then the yaw
            let reference = UnitQuaternion::rotation_between(&Vec3::z(), &b3).unwrap()
                * UnitQuaternion::from_axis_angle(&Vec3::z_axis(), yaw);
            assert!(sp.q_ned_frd.angle_to(&reference) < 1e-7, "{b3}");
            // the twist about body z is the yaw
            let e = (twist_yaw(&sp.q_ned_frd) - yaw).rem_euclid(2.0 * core::f64::consts::PI);
            assert!(
                e < 1e-12 || (2.0 * core::f64::consts::PI - e) < 1e-12,
                "{e}"
            );
            assert!((sp.thrust_n - gamma.norm()).abs() < 1e-12);
            assert!((curve().thrust_n(sp.throttle) - sp.thrust_n).abs() < 1e-9);
        }
    }

    /// Level thrust with yaw ψ is exactly $q_z(ψ)$ (a level vehicle's attitude), the heading of
    /// body x is ψ.
    #[test]
    fn level_thrust_gives_the_yaw_only_attitude() {
        let sp = attitude_setpoint(
            &Vec3::new(0.0, 0.0, 6.0),
            &Rot3::identity(),
            0.7,
            &curve(),
            1e-3,
        );
        let x = sp.q_ned_frd * Vec3::x();
        assert!((x.y.atan2(x.x) - 0.7).abs() < 1e-15);
        assert!(((sp.q_ned_frd * Vec3::z()) - Vec3::z()).norm() < 1e-15);
    }

    #[test]
    fn frame_changes_round_trip_and_match_the_axes() {
        for (_, r0, _) in cases().into_iter().take(50) {
            let q = UnitQuaternion::from_rotation_matrix(&r0);
            // matrices compared entry by entry (an angle from acos near 0 is only good to
            // ~1e-8); each way is a quaternion ↔ matrix conversion (a square root and a few
            // products: a few ulp) and an exact signed permutation ($T$, $F$)
            let back = q_ned_frd_from_enu_flu(&q_enu_flu_from_ned_frd(&q));
            let d = (back.to_rotation_matrix().matrix() - q.to_rotation_matrix().matrix()).amax();
            assert!(d < 2e-15, "ENU/FLU round trip {d:e}");
            let d = (smqt_from_q_ned_frd(&q_ned_frd_from_smqt(&r0)).matrix() - r0.matrix()).amax();
            assert!(d < 2e-15, "smqt round trip {d:e}");
            // a vector through both: R_ned v_frd = ned_from_enu(R_enu flu_from_frd(v))
            let v = Vec3::new(0.3, -1.2, 0.5);
            let q_enu = q_enu_flu_from_ned_frd(&q);
            let lhs = q * v;
            let rhs = ned_from_enu(&(q_enu * frd_from_flu(&v)));
            assert!((lhs - rhs).norm() < 1e-12);
        }
        // level, nose north in NED = level, nose north in ENU: (FLU x = north = ENU y)
        let q = q_enu_flu_from_ned_frd(&UnitQuaternion::identity());
        assert!(((q * Vec3::x()) - Vec3::y()).norm() < 1e-15);
        assert!(((q * Vec3::z()) - Vec3::z()).norm() < 1e-15);
    }

    #[test]
    fn non_finite_input_is_idle_and_level_never_nan() {
        let bad = [
            (Vec3::new(f64::NAN, 0.0, 1.0), Rot3::identity(), 0.3),
            (Vec3::new(0.0, f64::INFINITY, 1.0), Rot3::identity(), 0.3),
            (
                Vec3::new(0.0, 0.0, 5.0),
                Rot3::from_matrix_unchecked(Matrix3::from_element(f64::NAN)),
                0.3,
            ),
            (Vec3::new(0.0, 0.0, 5.0), Rot3::identity(), f64::NAN),
        ];
        for (g, r0, yaw) in bad {
            let sp = attitude_setpoint(&g, &r0, yaw, &curve(), 1e-3);
            assert!(sp.flags.non_finite_input);
            assert_eq!(sp.throttle, 0.0);
            assert!(((sp.q_ned_frd * Vec3::z()) - Vec3::z()).norm() < 1e-15);
            let t = VehicleTarget {
                system_id: 1,
                component_id: 1,
                curve: curve(),
                yaw_rad: yaw,
            };
            let m = set_attitude_target(&sp, &t, 0);
            assert!(m.q.iter().all(|x| x.is_finite()) && m.thrust == 0.0);
        }
        // zero thrust: level, yaw held
        let sp = attitude_setpoint(&Vec3::zeros(), &Rot3::identity(), 0.4, &curve(), 1e-3);
        assert!(sp.flags.thrust_too_small && sp.throttle == 0.0);
        assert!((twist_yaw(&sp.q_ned_frd) - 0.4).abs() < 1e-15);
        // thrust straight up (inverted): defined, unit
        let sp = attitude_setpoint(
            &Vec3::new(0.0, 0.0, -5.0),
            &Rot3::identity(),
            0.0,
            &curve(),
            1e-3,
        );
        assert!(sp.flags.inverted);
        assert!(((sp.q_ned_frd * Vec3::z()) + Vec3::z()).norm() < 1e-15);
    }

    #[test]
    fn message_fields() {
        let t = VehicleTarget {
            system_id: 7,
            component_id: 1,
            curve: curve(),
            yaw_rad: 0.0,
        };
        let sp = attitude_setpoint(
            &Vec3::new(1.0, 0.5, 9.0),
            &Rot3::identity(),
            0.0,
            &curve(),
            1e-3,
        );
        let m = set_attitude_target(&sp, &t, 1234);
        assert_eq!(
            (m.target_system, m.target_component, m.time_boot_ms),
            (7, 1, 1234)
        );
        assert_eq!(m.type_mask.bits(), 0b111);
        let n: f32 = m.q.iter().map(|x| x * x).sum::<f32>().sqrt();
        assert!((n - 1.0).abs() < 2.0 * f32::EPSILON);
        assert!((m.thrust as f64 - sp.throttle).abs() < 1e-7);
    }
}
