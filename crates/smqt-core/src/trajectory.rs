//! Reference trajectories for the tool tip: pure, allocation-free functions of time $t$ (s) giving a
//! [`ToolReference`] (tip position, velocity and acceleration in the world frame; the tool attitude
//! $R_d$ with its rates $\omega_d, \dot\omega_d$ in the desired tool frame, $\dot R_d = R_d S(\omega_d)$;
//! and the pointing direction $\gamma_d = R_d e_1$).
//!
//! - [`Hold`]: a constant pose.
//! - [`MinJerk`]: minimum-jerk point-to-point in position, and in orientation by a minimum-jerk
//!   angle along the axis of the relative rotation.
//! - [`Rectangle`]: the vertical rectangle of the paper's Fig. 5, each edge a minimum-jerk segment
//!   (the tip stops at each corner, so velocity and acceleration are continuous and bounded).
//! - [`Circle`]: constant speed on a circle in a coordinate plane.
//!
//! All implement [`Trajectory`] (a scenario's reference, `smqt_sim::scenario::Reference`, is an
//! enum over them). Each has a `validate()` that returns a [`TrajectoryError`] naming the field,
//! the one check of these values (the scenario layer maps the field to its key); `sample` never panics,
//! even on parameters that fail validation (it then returns whatever the arithmetic gives, possibly
//! non-finite, which the controllers reject).
//!
//! ## The minimum-jerk profile
//! With $\tau = \operatorname{clamp}((t - t_0)/T, 0, 1)$:
//! $$s = 10\tau^3 - 15\tau^4 + 6\tau^5,\quad \dot s = \frac{30\tau^2(1-\tau)^2}{T},\quad
//! \ddot s = \frac{60\tau(1-\tau)(1-2\tau)}{T^2},$$
//! zero rate and acceleration at both ends; the peak $|\ddot s|$ is $\frac{10}{\sqrt3}\frac1{T^2}$
//! at $\tau = \frac12 \mp \frac{\sqrt3}{6}$, the peak $\dot s$ is $\frac{15}{8T}$ at $\tau = \frac12$.
//!
//! World frame NED (D down): a vertical rectangle's "top" edge has the smaller D coordinate.

use core::fmt;

use crate::check::{self, Bad};
use crate::control::ToolReference;
use crate::math;
use crate::so3;
use crate::{Real, Rot3, Vec3};

/// Anything that gives a tool reference at time `t` (s).
pub trait Trajectory {
    /// The reference at time `t` (s).
    fn sample(&self, t: Real) -> ToolReference;
}

/// Why trajectory parameters are invalid; names the field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TrajectoryError {
    /// The value must be finite and > 0.
    NonPositive {
        /// the field
        field: &'static str,
        /// its value
        value: Real,
    },
    /// The value (or a component) is NaN or infinite.
    NonFinite {
        /// the field
        field: &'static str,
    },
    /// The matrix is not a rotation (orthonormal with determinant +1, to 1e-9).
    NotARotation {
        /// the field
        field: &'static str,
    },
}

impl fmt::Display for TrajectoryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            TrajectoryError::NonPositive { field, value } => {
                write!(
                    f,
                    "{field}: must be positive and finite (got {})",
                    crate::shown::Num(value)
                )
            }
            TrajectoryError::NonFinite { field } => {
                write!(f, "{field}: must be finite (got NaN or inf)")
            }
            TrajectoryError::NotARotation { field } => {
                write!(f, "{field}: must be a rotation matrix")
            }
        }
    }
}

impl TrajectoryError {
    /// The field this error is about (`period`, `attitude`, …).
    pub fn field(&self) -> &'static str {
        match *self {
            TrajectoryError::NonPositive { field, .. }
            | TrajectoryError::NonFinite { field }
            | TrajectoryError::NotARotation { field } => field,
        }
    }
}

impl core::error::Error for TrajectoryError {}

impl TrajectoryError {
    fn from_bad(field: &'static str, bad: Bad) -> Self {
        match bad {
            Bad::NonFinite => TrajectoryError::NonFinite { field },
            Bad::NonPositive(value) => TrajectoryError::NonPositive { field, value },
        }
    }
}

fn check_positive(field: &'static str, value: Real) -> Result<(), TrajectoryError> {
    check::positive(value).map_err(|bad| TrajectoryError::from_bad(field, bad))
}

fn check_finite_scalar(field: &'static str, value: Real) -> Result<(), TrajectoryError> {
    check::finite(value).map_err(|bad| TrajectoryError::from_bad(field, bad))
}

fn check_finite(field: &'static str, v: &Vec3) -> Result<(), TrajectoryError> {
    if math::all_finite(v) {
        Ok(())
    } else {
        Err(TrajectoryError::NonFinite { field })
    }
}

fn check_rotation(field: &'static str, r: &Rot3) -> Result<(), TrajectoryError> {
    let m = r.matrix();
    if !math::all_finite(m) {
        return Err(TrajectoryError::NonFinite { field });
    }
    let orthonormal = (m.transpose() * m - crate::Mat3::identity()).abs().max() <= 1e-9;
    if !orthonormal || (m.determinant() - 1.0).abs() > 1e-9 {
        return Err(TrajectoryError::NotARotation { field });
    }
    Ok(())
}

/// The minimum-jerk profile $(s, \dot s, \ddot s)$ (module doc) of a segment starting at `t0` (s)
/// lasting `duration` (s) > 0. Before `t0`: (0, 0, 0); after: (1, 0, 0).
pub fn min_jerk_profile(t: Real, t0: Real, duration: Real) -> (Real, Real, Real) {
    let tau = (t - t0) / duration;
    if tau.is_nan() || tau <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    if tau >= 1.0 {
        return (1.0, 0.0, 0.0);
    }
    let t2 = tau * tau;
    let s = t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
    let u = 1.0 - tau;
    let s_dot = 30.0 * t2 * u * u / duration;
    let s_ddot = 60.0 * tau * u * (1.0 - 2.0 * tau) / (duration * duration);
    (s, s_dot, s_ddot)
}

/// A reference with constant attitude `attitude` and the given tip motion.
fn with_attitude(p: Vec3, v: Vec3, a: Vec3, attitude: Rot3) -> ToolReference {
    ToolReference {
        tip_position: p,
        tip_velocity: v,
        tip_acceleration: a,
        attitude,
        omega: Vec3::zeros(),
        omega_dot: Vec3::zeros(),
        pointing: attitude * Vec3::x(),
    }
}

/// Hold a constant tip position and tool attitude.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Hold {
    /// Tip position, world (m).
    pub position: Vec3,
    /// Tool attitude $R_d$ (tool → world).
    pub attitude: Rot3,
}

impl Hold {
    /// Checks the fields.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        check_finite("position", &self.position)?;
        check_rotation("attitude", &self.attitude)
    }
}

impl Trajectory for Hold {
    fn sample(&self, _t: Real) -> ToolReference {
        ToolReference::hold(self.position, self.attitude)
    }
}

/// Minimum-jerk point-to-point motion from (`start`, `start_attitude`) at `t0` to (`end`,
/// `end_attitude`) at `t0 + duration`; holds the start before and the end after.
///
/// Position: $y_d = y_0 + (y_1 - y_0)s$. Orientation: with $\theta a = \log(R_0^\top R_1)$
/// ($|\theta| \le \pi$), $R_d = R_0\exp(S(a)\,\theta s)$, hence (one fixed axis)
/// $\omega_d = a\theta\dot s$, $\dot\omega_d = a\theta\ddot s$ in the desired frame.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MinJerk {
    /// Start tip position, world (m).
    pub start: Vec3,
    /// End tip position, world (m).
    pub end: Vec3,
    /// Start attitude (tool → world).
    pub start_attitude: Rot3,
    /// End attitude (tool → world).
    pub end_attitude: Rot3,
    /// Start time (s).
    pub t0: Real,
    /// Duration (s), > 0.
    pub duration: Real,
}

impl MinJerk {
    /// A translation only (constant attitude).
    pub fn translation(start: Vec3, end: Vec3, attitude: Rot3, t0: Real, duration: Real) -> Self {
        Self {
            start,
            end,
            start_attitude: attitude,
            end_attitude: attitude,
            t0,
            duration,
        }
    }

    /// Checks the fields.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        check_finite("start", &self.start)?;
        check_finite("end", &self.end)?;
        check_rotation("start_attitude", &self.start_attitude)?;
        check_rotation("end_attitude", &self.end_attitude)?;
        check_finite_scalar("t0", self.t0)?;
        check_positive("duration", self.duration)
    }
}

impl Trajectory for MinJerk {
    fn sample(&self, t: Real) -> ToolReference {
        let (s, s_dot, s_ddot) = min_jerk_profile(t, self.t0, self.duration);
        let delta = self.end - self.start;
        // relative rotation in the start frame: R_0ᵀ R_1 = exp(S(θ a))
        let rel = self.start_attitude.inverse() * self.end_attitude;
        let theta_a = so3::log(&rel);
        let attitude = self.start_attitude * so3::exp(&(theta_a * s));
        ToolReference {
            tip_position: self.start + delta * s,
            tip_velocity: delta * s_dot,
            tip_acceleration: delta * s_ddot,
            attitude,
            omega: theta_a * s_dot,
            omega_dot: theta_a * s_ddot,
            pointing: attitude * Vec3::x(),
        }
    }
}

/// A vertical plane through the centre of a [`Rectangle`] (or any coordinate plane for a
/// [`Circle`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Plane {
    /// North–Down: horizontal axis N ($e_1$), vertical axis D ($e_3$).
    #[default]
    NorthDown,
    /// East–Down: horizontal axis E ($e_2$), vertical axis D ($e_3$).
    EastDown,
    /// North–East (horizontal; for circles): first axis N, second axis E.
    NorthEast,
}

impl Plane {
    /// The plane's two in-plane unit axes $(u, v)$ (world): $(e_1, e_3)$, $(e_2, e_3)$, $(e_1, e_2)$.
    pub fn axes(&self) -> (Vec3, Vec3) {
        match self {
            Plane::NorthDown => (Vec3::x(), Vec3::z()),
            Plane::EastDown => (Vec3::y(), Vec3::z()),
            Plane::NorthEast => (Vec3::x(), Vec3::y()),
        }
    }
    /// The plane's unit normal $u\times v$ (world).
    pub fn normal(&self) -> Vec3 {
        let (u, v) = self.axes();
        u.cross(&v)
    }
}

/// The rectangle of Fig. 5: a `width` × `height` rectangle centred at `centre` in `plane`, traced
/// once per `period` from `t0`, with a constant tool attitude.
///
/// With $(u, v)$ the plane's axes ([`Plane::axes`]; $v = e_3$ for the vertical planes), the corners in
/// order are $c_0 = -\frac w2 u - \frac h2 v$ (top, "back"), $c_1 = +\frac w2 u - \frac h2 v$,
/// $c_2 = +\frac w2 u + \frac h2 v$, $c_3 = -\frac w2 u + \frac h2 v$ (relative to `centre`).
/// Each edge is one [`min_jerk_profile`] segment whose duration is proportional to its length
/// (so the mean speed is $2(w+h)/T$); the tip stops at every corner. Before `t0` it waits at $c_0$;
/// after, the motion is periodic. Peak acceleration: $\frac{10}{\sqrt3}\,L_e/T_e^2$ on an edge of
/// length $L_e$ and duration $T_e = T L_e / (2(w+h))$.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Rectangle {
    /// Centre, world (m).
    pub centre: Vec3,
    /// Extent along the plane's first axis $u$ (m), > 0.
    pub width: Real,
    /// Extent along the plane's second axis $v$ (m), > 0.
    pub height: Real,
    /// Time of one lap (s), > 0.
    pub period: Real,
    /// Start time (s).
    pub t0: Real,
    /// The plane ([`Plane::NorthDown`] or [`Plane::EastDown`] for Fig. 5).
    pub plane: Plane,
    /// Constant tool attitude (tool → world); Fig. 5 keeps pitch and yaw at zero.
    pub attitude: Rot3,
}

impl Rectangle {
    /// Checks the fields.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        check_finite("centre", &self.centre)?;
        check_positive("width", self.width)?;
        check_positive("height", self.height)?;
        check_positive("period", self.period)?;
        check_finite_scalar("t0", self.t0)?;
        check_rotation("attitude", &self.attitude)
    }

    /// The four corners $c_0..c_3$, world (m).
    pub fn corners(&self) -> [Vec3; 4] {
        let (u, v) = self.plane.axes();
        let (hw, hh) = (0.5 * self.width, 0.5 * self.height);
        [
            self.centre - u * hw - v * hh,
            self.centre + u * hw - v * hh,
            self.centre + u * hw + v * hh,
            self.centre - u * hw + v * hh,
        ]
    }

    /// The times (s, from the start of a lap) at which the tip is at corners $c_1, c_2, c_3, c_0$.
    pub fn corner_times(&self) -> [Real; 4] {
        let perimeter = 2.0 * (self.width + self.height);
        let tw = self.period * self.width / perimeter;
        let th = self.period * self.height / perimeter;
        [tw, tw + th, 2.0 * tw + th, self.period]
    }
}

impl Trajectory for Rectangle {
    fn sample(&self, t: Real) -> ToolReference {
        let [c0, c1, c2, c3] = self.corners();
        let [t1, t2, t3, _] = self.corner_times();
        let elapsed = t - self.t0;
        let local = if elapsed > 0.0 {
            elapsed - self.period * math::floor(elapsed / self.period)
        } else {
            0.0
        };
        let (from, to, start, duration) = if local < t1 {
            (c0, c1, 0.0, t1)
        } else if local < t2 {
            (c1, c2, t1, t2 - t1)
        } else if local < t3 {
            (c2, c3, t2, t3 - t2)
        } else {
            (c3, c0, t3, self.period - t3)
        };
        let (s, s_dot, s_ddot) = min_jerk_profile(local, start, duration);
        let delta = to - from;
        with_attitude(
            from + delta * s,
            delta * s_dot,
            delta * s_ddot,
            self.attitude,
        )
    }
}

/// A circle of `radius` around `centre` in `plane`, one lap per `period`, constant tool attitude:
/// $y_d = c + \rho(\cos\varphi\,u + \sin\varphi\,v)$, $\varphi = \varphi_0 + 2\pi(t - t_0)/T$ (from $u$
/// towards $v$). Defined for every $t$ (no start transient): velocity $\rho\dot\varphi$ tangent,
/// acceleration $\rho\dot\varphi^2$ towards the centre.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Circle {
    /// Centre, world (m).
    pub centre: Vec3,
    /// Radius $\rho$ (m), > 0.
    pub radius: Real,
    /// Time of one lap $T$ (s), > 0.
    pub period: Real,
    /// Phase reference time $t_0$ (s).
    pub t0: Real,
    /// Phase at $t_0$, $\varphi_0$ (rad).
    pub phase: Real,
    /// The plane.
    pub plane: Plane,
    /// Constant tool attitude (tool → world).
    pub attitude: Rot3,
}

impl Circle {
    /// Checks the fields.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        check_finite("centre", &self.centre)?;
        check_positive("radius", self.radius)?;
        check_positive("period", self.period)?;
        check_finite_scalar("t0", self.t0)?;
        check_finite_scalar("phase", self.phase)?;
        check_rotation("attitude", &self.attitude)
    }
}

impl Trajectory for Circle {
    fn sample(&self, t: Real) -> ToolReference {
        let (u, v) = self.plane.axes();
        let rate = 2.0 * core::f64::consts::PI / self.period;
        let phi = self.phase + rate * (t - self.t0);
        let (s, c) = (math::sin(phi), math::cos(phi));
        let radial = u * c + v * s;
        let tangent = v * c - u * s;
        with_attitude(
            self.centre + radial * self.radius,
            tangent * (self.radius * rate),
            -radial * (self.radius * rate * rate),
            self.attitude,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::so3::{exp, vee};
    use proptest::prelude::*;

    const H: f64 = 1e-5;

    /// Central differences of position and velocity against velocity and acceleration, and
    /// $R_d^\top\dot R_d$ (central difference) against $S(\omega_d)$, $\dot\omega_d$ against the
    /// difference of $\omega_d$, at time `t`.
    fn check_derivatives<T: Trajectory>(traj: &T, t: f64, tol: f64) {
        let r = traj.sample(t);
        let (rm, rp) = (traj.sample(t - H), traj.sample(t + H));
        let v_fd = (rp.tip_position - rm.tip_position) / (2.0 * H);
        let a_fd = (rp.tip_velocity - rm.tip_velocity) / (2.0 * H);
        let scale_v = 1.0 + r.tip_velocity.norm();
        let scale_a = 1.0 + r.tip_acceleration.norm();
        assert!(
            (v_fd - r.tip_velocity).norm() < tol * scale_v,
            "t = {t}: velocity {} vs finite difference {}",
            r.tip_velocity,
            v_fd
        );
        assert!(
            (a_fd - r.tip_acceleration).norm() < tol * scale_a,
            "t = {t}: acceleration {} vs finite difference {}",
            r.tip_acceleration,
            a_fd
        );
        let r_dot = (rp.attitude.matrix() - rm.attitude.matrix()) / (2.0 * H);
        let omega_fd = vee(&(r.attitude.matrix().transpose() * r_dot));
        assert!(
            (omega_fd - r.omega).norm() < tol * (1.0 + r.omega.norm()),
            "t = {t}: omega {} vs finite difference {}",
            r.omega,
            omega_fd
        );
        let omega_dot_fd = (rp.omega - rm.omega) / (2.0 * H);
        assert!(
            (omega_dot_fd - r.omega_dot).norm() < tol * (1.0 + r.omega_dot.norm()),
            "t = {t}: omega_dot {} vs finite difference {}",
            r.omega_dot,
            omega_dot_fd
        );
        assert!((r.pointing - r.attitude * Vec3::x()).norm() < 1e-12);
        let m = r.attitude.matrix();
        assert!((m.transpose() * m - crate::Mat3::identity()).norm() < 1e-9);
    }

    fn rectangle(plane: Plane) -> Rectangle {
        Rectangle {
            centre: Vec3::new(1.0, -0.5, -1.5),
            width: 0.8,
            height: 0.4,
            period: 12.0,
            t0: 1.0,
            plane,
            attitude: exp(&Vec3::new(0.0, 0.0, 0.3)),
        }
    }

    /// Distance from `p` to the boundary of the axis-aligned rectangle (independent of the code's
    /// segment logic: the nearest of the four edges as line segments).
    fn distance_to_boundary(rect: &Rectangle, p: &Vec3) -> f64 {
        let c = rect.corners();
        let mut best = f64::INFINITY;
        for k in 0..4 {
            let (a, b) = (c[k], c[(k + 1) % 4]);
            let ab = b - a;
            let s = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
            best = best.min((p - (a + ab * s)).norm());
        }
        best
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        #[test]
        fn min_jerk_derivatives_match_finite_differences(
            t in -1.0..6.0f64, a in -2.0..2.0f64, b in -2.0..2.0f64, c in -2.0..2.0f64,
            axis in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64), angle in 0.0..3.0f64,
        ) {
            let traj = MinJerk {
                start: Vec3::new(a, b, c),
                end: Vec3::new(-b, c, a + 1.0),
                start_attitude: exp(&Vec3::new(0.3, -0.2, 1.0)),
                end_attitude: exp(&Vec3::new(0.3, -0.2, 1.0)) * exp(&(Vec3::new(axis.0, axis.1, axis.2 + 1.5).normalize() * angle)),
                t0: 0.5,
                duration: 3.0,
            };
            prop_assert!(traj.validate().is_ok());
            check_derivatives(&traj, t, 1e-6);
        }

        #[test]
        fn rectangle_derivatives_and_geometry(t in -2.0..40.0f64, east in any::<bool>()) {
            let rect = rectangle(if east { Plane::EastDown } else { Plane::NorthDown });
            prop_assert!(rect.validate().is_ok());
            let r = rect.sample(t);
            // in its plane, on its boundary
            let n = rect.plane.normal();
            prop_assert!((r.tip_position - rect.centre).dot(&n).abs() < 1e-12);
            prop_assert!(r.tip_velocity.dot(&n).abs() < 1e-12);
            prop_assert!(distance_to_boundary(&rect, &r.tip_position) < 1e-12);
            // bounded acceleration: the peak of the longest... each edge's own peak bound
            let perimeter = 2.0 * (rect.width + rect.height);
            let bound = |l: f64| 10.0 / 3f64.sqrt() * l / (rect.period * l / perimeter).powi(2);
            let max_bound = bound(rect.width).max(bound(rect.height));
            prop_assert!(r.tip_acceleration.norm() <= max_bound * (1.0 + 1e-9));
            // derivatives, away from the corner instants where the one-sided pieces meet
            let local = (t - rect.t0).rem_euclid(rect.period);
            let near_corner = rect.corner_times().iter().any(|tc| (local - tc).abs() < 1e-3)
                || local < 1e-3;
            if !near_corner && t > rect.t0 + 1e-3 {
                check_derivatives(&rect, t, 1e-6);
            }
        }

        #[test]
        fn circle_derivatives_and_geometry(
            t in -5.0..20.0f64, rho in 0.1..2.0f64, period in 1.0..20.0f64, k in 0..3usize
        ) {
            let plane = [Plane::NorthDown, Plane::EastDown, Plane::NorthEast][k];
            let c = Circle {
                centre: Vec3::new(0.5, 0.2, -1.0),
                radius: rho,
                period,
                t0: 2.0,
                phase: 0.3,
                plane,
                attitude: Rot3::identity(),
            };
            prop_assert!(c.validate().is_ok());
            check_derivatives(&c, t, 1e-6);
            let r = c.sample(t);
            prop_assert!(((r.tip_position - c.centre).norm() - rho).abs() < 1e-12);
            prop_assert!((r.tip_position - c.centre).dot(&plane.normal()).abs() < 1e-12);
            let w = 2.0 * core::f64::consts::PI / period;
            prop_assert!((r.tip_velocity.norm() - rho * w).abs() < 1e-12);
            prop_assert!((r.tip_acceleration.norm() - rho * w * w).abs() < 1e-9);
        }
    }

    /// Continuity at every segment boundary: position, velocity and acceleration agree on both
    /// sides (velocity and acceleration are zero at the corners).
    #[test]
    fn rectangle_is_continuous_at_corners_and_passes_through_them() {
        for plane in [Plane::NorthDown, Plane::EastDown] {
            let rect = rectangle(plane);
            let corners = rect.corners();
            let times = rect.corner_times();
            for lap in 0..3 {
                for (k, tc) in times.iter().enumerate() {
                    let t = rect.t0 + lap as f64 * rect.period + tc;
                    let at = rect.sample(t);
                    let corner = corners[(k + 1) % 4];
                    assert!((at.tip_position - corner).norm() < 1e-12, "corner {k}");
                    for e in [1e-7, -1e-7] {
                        let near = rect.sample(t + e);
                        assert!((near.tip_position - at.tip_position).norm() < 1e-9);
                        assert!(near.tip_velocity.norm() < 1e-5);
                        assert!(near.tip_acceleration.norm() < 1e-4);
                    }
                }
            }
            // before t0: waiting at c0
            let before = rect.sample(rect.t0 - 5.0);
            assert!((before.tip_position - corners[0]).norm() < 1e-12);
            assert_eq!(before.tip_velocity, Vec3::zeros());
            // top edge first: c0 → c1 at constant height (smaller D), then down c1 → c2
            let mid_top = rect.sample(rect.t0 + 0.5 * times[0]);
            assert!((mid_top.tip_position.z - (rect.centre.z - 0.5 * rect.height)).abs() < 1e-12);
            let mid_side = rect.sample(rect.t0 + 0.5 * (times[0] + times[1]));
            assert!(mid_side.tip_velocity.z > 0.0);
            // the peak speed on the top edge is 15/8 · w / T_w (independent formula)
            let tw = times[0];
            assert!((mid_top.tip_velocity.norm() - 15.0 / 8.0 * rect.width / tw).abs() < 1e-9);
        }
    }

    #[test]
    fn min_jerk_end_points_and_hold() {
        let r1 = exp(&Vec3::new(0.0, 0.5, 2.0));
        let traj = MinJerk {
            start: Vec3::new(0.0, 0.0, -1.0),
            end: Vec3::new(1.0, 2.0, -2.0),
            start_attitude: Rot3::identity(),
            end_attitude: r1,
            t0: 1.0,
            duration: 2.0,
        };
        for (t, p, r) in [
            (0.0, traj.start, Rot3::identity()),
            (1.0, traj.start, Rot3::identity()),
            (3.0, traj.end, r1),
            (10.0, traj.end, r1),
        ] {
            let s = traj.sample(t);
            assert!((s.tip_position - p).norm() < 1e-12);
            assert!((s.attitude.matrix() - r.matrix()).norm() < 1e-12);
            assert!(s.tip_velocity.norm() < 1e-12 && s.tip_acceleration.norm() < 1e-12);
            assert!(s.omega.norm() < 1e-12 && s.omega_dot.norm() < 1e-12);
        }
        // midpoint: half way, at peak speed 15/8 · |Δ| / T, half the relative angle
        let mid = traj.sample(2.0);
        let delta = traj.end - traj.start;
        assert!((mid.tip_position - (traj.start + delta * 0.5)).norm() < 1e-12);
        assert!((mid.tip_velocity.norm() - 15.0 / 8.0 * delta.norm() / 2.0).abs() < 1e-12);
        let half = (Rot3::identity().inverse() * mid.attitude).angle();
        assert!((half - 0.5 * r1.angle()).abs() < 1e-9);
        let hold = Hold {
            position: Vec3::new(1.0, 2.0, 3.0),
            attitude: r1,
        };
        let h = hold.sample(5.0);
        assert_eq!(h.tip_position, hold.position);
        assert_eq!(h.omega, Vec3::zeros());
        assert!((h.pointing - r1 * Vec3::x()).norm() < 1e-15);
    }

    #[test]
    fn validation_names_the_field() {
        let rect = rectangle(Plane::NorthDown);
        let bad_rect = |r: Rectangle| (r.validate(), r.sample(0.5));
        let bad_jerk = |m: MinJerk| (m.validate(), m.sample(0.5));
        // (what validate says, a sample of the invalid trajectory), the field to be named
        type Case = ((Result<(), TrajectoryError>, ToolReference), &'static str);
        let cases: [Case; 9] = [
            (
                bad_rect(Rectangle {
                    period: 0.0,
                    ..rect
                }),
                "period",
            ),
            (
                bad_rect(Rectangle {
                    width: -1.0,
                    ..rect
                }),
                "width",
            ),
            (
                bad_rect(Rectangle {
                    height: f64::NAN,
                    ..rect
                }),
                "height",
            ),
            (
                bad_rect(Rectangle {
                    centre: Vec3::new(0.0, f64::INFINITY, 0.0),
                    ..rect
                }),
                "centre",
            ),
            (
                bad_rect(Rectangle {
                    attitude: Rot3::from_matrix_unchecked(crate::Mat3::identity() * 2.0),
                    ..rect
                }),
                "attitude",
            ),
            (
                bad_jerk(MinJerk::translation(
                    Vec3::zeros(),
                    Vec3::x(),
                    Rot3::identity(),
                    0.0,
                    0.0,
                )),
                "duration",
            ),
            (
                bad_jerk(MinJerk::translation(
                    Vec3::zeros(),
                    Vec3::x(),
                    Rot3::identity(),
                    f64::NAN,
                    1.0,
                )),
                "t0",
            ),
            (
                {
                    let c = Circle {
                        centre: Vec3::zeros(),
                        radius: 0.0,
                        period: 1.0,
                        t0: 0.0,
                        phase: 0.0,
                        plane: Plane::NorthEast,
                        attitude: Rot3::identity(),
                    };
                    (c.validate(), c.sample(0.5))
                },
                "radius",
            ),
            (
                {
                    let h = Hold {
                        position: Vec3::new(f64::NAN, 0.0, 0.0),
                        attitude: Rot3::identity(),
                    };
                    (h.validate(), h.sample(0.5))
                },
                "position",
            ),
        ];
        // (sampling an invalid trajectory, above, never panics)
        for ((result, _sample), field) in cases {
            let e = result.unwrap_err();
            assert!(format!("{e}").starts_with(field), "{e} should name {field}");
            assert_eq!(e.field(), field);
        }
        assert!(rect.validate().is_ok());
    }
}
