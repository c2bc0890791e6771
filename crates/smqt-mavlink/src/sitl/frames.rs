//! Frames on the wire: smqt's conventions against MAVLink's, written out once.
//!
//! smqt (docs/ARCHITECTURE.md): a **North-East-Down** world and **forward-right-down** bodies, with
//! rotations body → world. MAVLink's attitude messages (`ATTITUDE_QUATERNION`,
//! `SET_ATTITUDE_TARGET.q`, `ODOMETRY.q`, `ATT_POS_MOCAP.q`) use exactly the same: a Hamilton
//! quaternion $[w, x, y, z]$ rotating FRD body vectors into the NED (local) frame. So between smqt
//! and MAVLink the quaternion is the same rotation: [`q_ned_frd`] and [`rot_from_q_ned_frd`] only
//! change its representation (and narrow to `f32`, about 6e-8 relative).
//!
//! **Thrust.** MAVLink's thrust acts along the body's $-z$ axis (up for a level vehicle). smqt's
//! thrust vector has the opposite sign: $\Gamma_i = \lambda_i R_0^\top R_i e_3$ is along $+z_{body}$,
//! and the rotors' force on the quadrotor is $-\lambda_i R_i e_3$. So a setpoint $(q, u)$ means the
//! smqt thrust vector (world NED, N)
//! $$ f_i = T_i(u)\, R(q)\, e_3 \qquad (\text{force on the vehicle: } -f_i),$$
//! [`thrust_vector_ned`], with $T_i$ the vehicle's thrust curve.
//!
//! **ENU/FLU.** ROS (REP 103), Gazebo and many motion-capture systems use East-North-Up worlds and
//! forward-left-up bodies. For a bridge to those the change is written here explicitly:
//! $R_{enu\leftarrow flu} = T\, R_{ned\leftarrow frd}\, F$ with $T = T^\top = T^{-1}$ the NED→ENU
//! axis swap $[[0,1,0],[1,0,0],[0,0,-1]]$ and $F = F^\top = F^{-1} = \mathrm{diag}(1,-1,-1)$ the
//! FLU→FRD flip ([`enu_flu_from_ned_frd`], [`ned_frd_from_enu_flu`], [`enu_from_ned`]). Nothing in
//! the SITL needs them (both ends speak NED/FRD); they are tested as a round trip and against the
//! known case "level, facing east".

use smqt_core::{Mat3, Rot3, Vec3};

/// A rotation body (FRD) → world (NED) as MAVLink's quaternion `[w, x, y, z]` (Hamilton, unit,
/// scalar part ≥ 0).
pub fn q_ned_frd(r: &Rot3) -> [f32; 4] {
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(r);
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [
        (s * q.w) as f32,
        (s * q.i) as f32,
        (s * q.j) as f32,
        (s * q.k) as f32,
    ]
}

/// MAVLink's quaternion `[w, x, y, z]` (FRD → NED) as a rotation, normalised; `None` when a
/// component is not finite or its norm is not within 10 % of 1 (not a unit quaternion).
pub fn rot_from_q_ned_frd(q: &[f32; 4]) -> Option<Rot3> {
    if !q.iter().all(|c| c.is_finite()) {
        return None;
    }
    let v = nalgebra::Quaternion::new(q[0] as f64, q[1] as f64, q[2] as f64, q[3] as f64);
    let n = v.norm();
    if !(0.9..=1.1).contains(&n) {
        return None;
    }
    Some(nalgebra::UnitQuaternion::from_quaternion(v).to_rotation_matrix())
}

/// smqt's thrust vector $f = T\,R(q)\,e_3$ (world NED, N) of a setpoint attitude `r` (FRD → NED)
/// and thrust `thrust_n` (N): along the body's $+z$, opposite to the force on the vehicle.
pub fn thrust_vector_ned(r: &Rot3, thrust_n: f64) -> Vec3 {
    r * Vec3::z() * thrust_n
}

/// The NED → ENU axis swap $T$ (its own inverse).
pub fn ned_to_enu() -> Mat3 {
    Mat3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
}

/// The FLU ↔ FRD flip $F = \mathrm{diag}(1, -1, -1)$ (its own inverse).
pub fn flu_to_frd() -> Mat3 {
    Mat3::from_diagonal(&Vec3::new(1.0, -1.0, -1.0))
}

/// A world position (or velocity) NED → ENU.
pub fn enu_from_ned(v_ned: &Vec3) -> Vec3 {
    ned_to_enu() * v_ned
}

/// An attitude FRD → NED as FLU → ENU: $T R F$.
pub fn enu_flu_from_ned_frd(r_ned_frd: &Rot3) -> Rot3 {
    Rot3::from_matrix_unchecked(ned_to_enu() * r_ned_frd.matrix() * flu_to_frd())
}

/// An attitude FLU → ENU as FRD → NED: $T R F$ (the same map: $T$ and $F$ are involutions).
pub fn ned_frd_from_enu_flu(r_enu_flu: &Rot3) -> Rot3 {
    Rot3::from_matrix_unchecked(ned_to_enu() * r_enu_flu.matrix() * flu_to_frd())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quaternion round trip is the identity up to f32 narrowing (about 5e-7 per entry).
    #[test]
    fn quaternion_round_trips() {
        for k in 0..200 {
            let x = k as f64 * 0.37;
            let r = Rot3::from_euler_angles(x.sin() * 3.0, (x * 0.7).cos() * 1.4, x * 1.3);
            let q = q_ned_frd(&r);
            assert!(q[0] >= 0.0);
            let back = rot_from_q_ned_frd(&q).unwrap();
            // each component narrowed to f32 moves by ≤ 2⁻²⁴ ≈ 6e-8; an entry of R(q) is a
            // quadratic form in q whose coefficients sum to ≤ 4 in magnitude, so it moves by
            // ≤ 8 · 6e-8 ≈ 5e-7 (renormalisation adds second order). Matrices, not the angle:
            // acos near the identity loses half the digits.
            let d = (r.matrix() - back.matrix()).amax();
            assert!(d < 5e-7, "{k}: {d}");
        }
        assert!(rot_from_q_ned_frd(&[f32::NAN, 0.0, 0.0, 0.0]).is_none());
        assert!(rot_from_q_ned_frd(&[0.0, 0.0, 0.0, 0.0]).is_none());
    }

    /// MAVLink's convention on known cases (reference: MAVLink's definition, Hamilton FRD → NED):
    /// identity = level facing north; a 90° yaw is `[cos 45°, 0, 0, sin 45°]`; a level vehicle's
    /// thrust vector points down (+z NED) so the force on it points up.
    #[test]
    fn known_quaternions() {
        assert_eq!(q_ned_frd(&Rot3::identity()), [1.0, 0.0, 0.0, 0.0]);
        let yaw90 = Rot3::from_euler_angles(0.0, 0.0, core::f64::consts::FRAC_PI_2);
        let q = q_ned_frd(&yaw90);
        let h = core::f32::consts::FRAC_1_SQRT_2;
        assert!((q[0] - h).abs() < 1e-7 && (q[3] - h).abs() < 1e-7);
        assert!(q[1].abs() < 1e-7 && q[2].abs() < 1e-7);
        let f = thrust_vector_ned(&Rot3::identity(), 10.0);
        assert_eq!(f, Vec3::new(0.0, 0.0, 10.0));
        // pitch up 10° (nose up): the force on the vehicle, -f, leans backwards (south, -x)
        let pitch = Rot3::from_euler_angles(0.0, 10f64.to_radians(), 0.0);
        let force = -thrust_vector_ned(&pitch, 1.0);
        assert!(force.x < 0.0 && force.z < 0.0);
    }

    /// ENU/FLU ⇄ NED/FRD: round trip, and level-facing-east is yaw 90° in NED and the identity in
    /// ENU (REP 103: x east, y north, z up; FLU x forward).
    #[test]
    fn enu_flu_round_trip_and_known_case() {
        for k in 0..100 {
            let x = k as f64 * 0.41;
            let r = Rot3::from_euler_angles(x.cos(), 0.5 * x.sin(), x);
            let back = ned_frd_from_enu_flu(&enu_flu_from_ned_frd(&r));
            // T and F only permute and negate entries: the round trip is exact
            assert_eq!(back.matrix(), r.matrix());
            // a proper rotation
            assert!((enu_flu_from_ned_frd(&r).matrix().determinant() - 1.0).abs() < 1e-12);
        }
        let east_ned = Rot3::from_euler_angles(0.0, 0.0, core::f64::consts::FRAC_PI_2);
        // cos(π/2) = 6.1e-17 in f64: the matrix is the identity to that
        let d = (enu_flu_from_ned_frd(&east_ned).matrix() - Mat3::identity()).amax();
        assert!(d < 1e-16, "{d}");
        assert_eq!(
            enu_from_ned(&Vec3::new(1.0, 2.0, 3.0)),
            Vec3::new(2.0, 1.0, -3.0)
        );
    }
}
