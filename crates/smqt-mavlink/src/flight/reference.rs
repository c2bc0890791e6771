//! The ramps: from the measured rest pose to the mission reference's start, and from its end
//! back to the rest pose.
//!
//! With $T$ the ramp time, $s = t/T \in [0, 1]$ and the smoothstep $\sigma(s) = 3s^2 - 2s^3$
//! ($\sigma' = 0$ at both ends, so the reference starts and stops at rest):
//! $$ y_d(t) = y_a + \sigma(s)(y_b - y_a),\quad \dot y_d = \frac{\sigma'(s)}{T}(y_b - y_a),\quad
//!    \ddot y_d = \frac{\sigma''(s)}{T^2}(y_b - y_a), $$
//! $$ R_d(t) = R_a \exp\!\big(\sigma(s)\,\theta\big),\quad \theta = \log(R_a^\top R_b),\quad
//!    \omega_d = \frac{\sigma'(s)}{T}\theta,\quad \dot\omega_d = \frac{\sigma''(s)}{T^2}\theta $$
//! (a constant body axis, so $\omega_d$ is exact in the desired frame), and the S2QT pointing
//! turns with the attitude, $\gamma_d = R_d(t) R_b^\top \gamma_b$, which ends at $\gamma_b$.
//! Outside $[0, T]$ the ramp holds its end points (at rest).

use smqt_core::control::ToolReference;
use smqt_core::{so3, Rot3, Vec3};

/// $(\sigma, \sigma', \sigma'')$ at $s$ (clamped to [0, 1]).
pub fn smoothstep(s: f64) -> (f64, f64, f64) {
    if s.is_nan() || s <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    if s >= 1.0 {
        return (1.0, 0.0, 0.0);
    }
    (s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s), 6.0 - 12.0 * s)
}

/// The reference at `t` (s) of a ramp of `duration` (s) from `a` to `b` (only their poses and
/// `b`'s pointing are used: the ramp starts and ends at rest).
pub fn ramp(a: &ToolReference, b: &ToolReference, t: f64, duration: f64) -> ToolReference {
    let (sig, dsig, ddsig) = smoothstep(t / duration);
    let dy = b.tip_position - a.tip_position;
    let theta = so3::log(&(a.attitude.inverse() * b.attitude));
    let attitude: Rot3 = a.attitude * so3::exp(&(theta * sig));
    let pointing = attitude * (b.attitude.inverse() * b.pointing);
    ToolReference {
        tip_position: a.tip_position + dy * sig,
        tip_velocity: dy * (dsig / duration),
        tip_acceleration: dy * (ddsig / (duration * duration)),
        attitude,
        omega: theta * (dsig / duration),
        omega_dot: theta * (ddsig / (duration * duration)),
        pointing,
    }
}

/// A reference holding `r`'s pose at rest.
pub fn at_rest(r: &ToolReference) -> ToolReference {
    ToolReference {
        tip_velocity: Vec3::zeros(),
        tip_acceleration: Vec3::zeros(),
        omega: Vec3::zeros(),
        omega_dot: Vec3::zeros(),
        ..*r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ramp's derivatives equal central differences of its values (an independent check of
    /// the chain rule), and it ends exactly on `b`'s pose at rest.
    #[test]
    fn derivatives_match_differences_and_ends_hold() {
        let a = ToolReference::hold(Vec3::new(0.0, 0.0, -0.2), Rot3::identity());
        let b = ToolReference::hold(
            Vec3::new(0.5, -0.3, -1.2),
            so3::exp(&Vec3::new(0.1, -0.2, 0.4)),
        );
        let (t_total, h) = (2.0, 1e-5);
        for k in 1..20 {
            let t = k as f64 * 0.1;
            let r = ramp(&a, &b, t, t_total);
            let (rp, rm) = (ramp(&a, &b, t + h, t_total), ramp(&a, &b, t - h, t_total));
            let v = (rp.tip_position - rm.tip_position) / (2.0 * h);
            assert!((v - r.tip_velocity).norm() < 1e-8);
            let acc = (rp.tip_velocity - rm.tip_velocity) / (2.0 * h);
            assert!((acc - r.tip_acceleration).norm() < 1e-7);
            // body rate: log(R(t)^T R(t+h)) / h
            let w = so3::log(&(rm.attitude.inverse() * rp.attitude)) / (2.0 * h);
            assert!((w - r.omega).norm() < 1e-7);
        }
        let end = ramp(&a, &b, 2.5, t_total);
        assert!((end.tip_position - b.tip_position).norm() < 1e-15);
        assert!(so3::angle_between(&end.attitude, &b.attitude) < 1e-12);
        assert!(end.tip_velocity.norm() == 0.0 && end.omega.norm() == 0.0);
        assert!((end.pointing - b.pointing).norm() < 1e-12);
        let start = ramp(&a, &b, -1.0, t_total);
        assert_eq!(start.tip_position, a.tip_position);
    }
}
