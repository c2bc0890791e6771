//! Per-quadrotor thrust-direction control (the paper's Remark 1): each quadrotor $i$ must produce
//! the thrust vector $\Gamma_i$ (tool frame) chosen by the allocator. Its magnitude is the collective
//! thrust, $\lambda_i = |\Gamma_i|$; its direction is produced by turning the quadrotor so that
//! $R_i e_3 \parallel R_0\Gamma_i$ (recall $\Gamma_i = \lambda_i R_0^\top R_i e_3$), which a geometric
//! attitude controller on SO(3) does through the body torque $\tau_i$ of eq. (5).
//!
//! Conventions (see the crate root): NED world, FRD body, $R_i$ body→world, $\omega_i$ in the body
//! frame, the rotors' force on the quadrotor is $-\lambda_i R_i e_3$.
//!
//! ## 1. Desired attitude ([`desired_attitude`])
//! $$\lambda_i = |\Gamma_i|,\qquad b_{3,d} = \frac{R_0\Gamma_i}{|\Gamma_i|},\qquad
//! b_{2,d} = \frac{b_{3,d}\times h}{|b_{3,d}\times h|},\qquad b_{1,d} = b_{2,d}\times b_{3,d},\qquad
//! R_d = [\,b_{1,d}\; b_{2,d}\; b_{3,d}\,]$$
//! where the *heading vector* $h$ (world) comes from the [`YawPolicy`]: a world heading
//! $h = (\cos\psi_d, \sin\psi_d, 0)$, or the tool's N axis $h = R_0 e_1$. This $b_{1,d}$ is the unit
//! vector perpendicular to $b_{3,d}$ closest to $h$ (the projection of $h$ onto the plane
//! $\perp b_{3,d}$): for a level quadrotor, $h = e_1$ gives $R_d = I$.
//!
//! Singular cases, explicit:
//! - $|\Gamma_i| <$ [`AttitudeParams::min_thrust_for_direction`]: the direction is undefined; the
//!   quadrotor *keeps its current thrust direction* ($b_{3,d} = R_i e_3$), $\lambda_i = |\Gamma_i|$,
//!   and [`AttitudeFlags::thrust_too_small`] is set.
//! - $|b_{3,d}\times h| <$ [`HEADING_SINGULAR_SIN`] ($b_{3,d}\parallel h$, e.g. a 90° pitch towards the
//!   heading): the current heading $h = R_i e_1$ is used instead, or, if that is parallel too, any
//!   deterministic perpendicular ([`crate::so3::any_perpendicular`]); [`AttitudeFlags::heading_singular`]
//!   is set. The desired heading may jump when crossing this threshold, the thrust direction never does.
//!
//! ## 2. Attitude controller ([`attitude_control`])
//! The large-angle variant of the geometric controller of Lee, Leok & McClamroch (2010), from
//! T. Lee, "Exponential stability of an attitude tracking control system on SO(3) for large-angle
//! rotational maneuvers", Systems & Control Letters 61 (2012). With $Q = R_d^\top R_i$ and the
//! error function
//! $$\Psi = 2 - \sqrt{1 + \operatorname{tr} Q} = 2 - 2\cos\tfrac{\theta}{2} \in [0, 2],$$
//! ($\theta$ the angle of $Q$), its gradient and the rate error are
//! $$e_R = \frac{(Q - Q^\top)^\vee}{2\sqrt{1 + \operatorname{tr}Q}} = \sin\tfrac{\theta}{2}\,a,\qquad
//! e_\omega = \omega_i - Q^\top\omega_d,$$
//! ($a$ the unit axis of $Q$; $e_R$ is the vector part of the error quaternion with non-negative
//! scalar part). Unlike the classical $e_R = \sin\theta\,a$, $|e_R| = \sin\frac\theta2$ *grows* up to
//! 180°, so the restoring torque does not fade at large errors. Since $\dot Q = Q S(e_\omega)$ and
//! $\frac{d}{dt}\operatorname{tr}Q = -(Q - Q^\top)^\vee\cdot e_\omega$, we have $\dot\Psi = e_R\cdot e_\omega$.
//!
//! The torque (inertia-normalised gains $k_R$ in s⁻², $k_\omega$ in s⁻¹, so one set of gains gives the
//! same bandwidth on every axis and every airframe):
//! $$\tau_i = -J\,(k_R e_R + k_\omega e_\omega) + \omega_i\times J\omega_i -
//!   J\big(S(\omega_i) Q^\top\omega_d - Q^\top\dot\omega_d\big).$$
//! With eq. (5), $J\dot\omega_i = \tau_i - \omega_i\times J\omega_i$, and
//! $\frac{d}{dt}(Q^\top\omega_d) = -S(\omega_i)Q^\top\omega_d + Q^\top\dot\omega_d$ this gives
//! $\dot e_\omega = -k_R e_R - k_\omega e_\omega$, hence for
//! $$V = \tfrac12 |e_\omega|^2 + k_R\Psi,\qquad \dot V = -k_\omega |e_\omega|^2 \le 0,$$
//! (reported as [`AttitudeDiagnostics::lyapunov`], in s⁻²). By LaSalle, every trajectory with
//! $V(0) < 2k_R$ (in particular every one starting at rest short of exactly 180°) converges to
//! $Q = I$; Lee (2012) proves exponential convergence on that set. Linearised,
//! $\ddot\theta = -\tfrac{k_R}{2}\theta - k_\omega\dot\theta$: natural frequency $\sqrt{k_R/2}$, damping
//! ratio $k_\omega / \sqrt{2k_R}$.
//!
//! Exactly at $\theta = \pi$ ($1 + \operatorname{tr}Q < $ [`NEAR_PI_EPS`]) the axis is taken from
//! [`crate::so3::log`] and $e_R = a$ (the limit along any path; $\Psi$ is not differentiable there).
//!
//! **Feed-forward.** $\omega_d, \dot\omega_d$ (desired body frame, $\dot R_d = R_d S(\omega_d)$) are
//! inputs of [`attitude_control`]. [`thrust_direction_control`] passes the values in
//! [`ThrustCommand`]; the default is zero (no feed-forward: $R_d$ is treated as constant over each
//! tick). No finite difference of $R_d$ is taken here; a caller that wants one keeps that state
//! itself.
//!
//! Everything here is a pure function: no allocation, no panics. A non-finite input gives the
//! documented safe output of [`AttitudeOutput::safe`] (zero torque, the fallback thrust) with
//! [`AttitudeFlags::non_finite_input`] set.

use core::fmt;

use crate::math;
use crate::model::{QuadrotorParams, STANDARD_GRAVITY};
use crate::so3::{any_perpendicular, skew, vee};
use crate::{Mat3, Real, Rot3, Vec3};

/// Below this $|b_{3,d}\times h|$ the heading vector is treated as parallel to the thrust direction.
pub const HEADING_SINGULAR_SIN: Real = 1e-3;

/// Below this $1 + \operatorname{tr}Q$ (i.e. $4\cos^2\frac\theta2$; $\theta$ within about 1e-4 rad
/// of π) the attitude error takes its axis from the logarithm.
pub const NEAR_PI_EPS: Real = 1e-8;

/// Gains of the attitude controller, inertia-normalised (see the module doc).
///
/// Small-angle closed loop: $\ddot\theta = -\frac{k_R}{2}\theta - k_\omega\dot\theta$.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AttitudeGains {
    /// $k_R$: attitude gain (s⁻²); natural frequency $\sqrt{k_R/2}$ rad/s.
    pub k_r: Real,
    /// $k_\omega$: rate gain (s⁻¹); damping ratio $k_\omega/\sqrt{2k_R}$.
    pub k_omega: Real,
}

impl Default for AttitudeGains {
    /// $k_R = 800$ s⁻², $k_\omega = 36$ s⁻¹: 20 rad/s (3.2 Hz) natural frequency, damping 0.9.
    /// For the Hummingbird ($J = \operatorname{diag}(3.6, 3.6, 7.2)\cdot 10^{-3}$ kg·m²) this is
    /// $J k_R = (2.9, 2.9, 5.8)$ N·m/rad-equivalent and $J k_\omega = (0.13, 0.13, 0.26)$ N·m·s; it is
    /// well inside a 500 Hz–1 kHz loop and a 20 ms motor time constant (bandwidth 50 rad/s).
    fn default() -> Self {
        Self {
            k_r: 800.0,
            k_omega: 36.0,
        }
    }
}

/// Which attitude parameter is invalid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AttitudeParamError {
    /// The named value must be finite and > 0 (`min_thrust_for_direction`, `fallback_thrust` may be 0).
    NonPositive {
        /// the field
        field: &'static str,
        /// its value
        value: Real,
    },
    /// The inertia is not symmetric positive definite or not finite.
    InertiaNotSpd,
}

impl fmt::Display for AttitudeParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            AttitudeParamError::NonPositive { field, value } => {
                write!(f, "{field}: must be positive and finite (got {value})")
            }
            AttitudeParamError::InertiaNotSpd => {
                write!(
                    f,
                    "inertia: must be a finite symmetric positive definite 3x3 matrix"
                )
            }
        }
    }
}

impl core::error::Error for AttitudeParamError {}

/// Immutable parameters of one quadrotor's thrust-direction controller.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AttitudeParams {
    /// $J_i$: the quadrotor's inertia, body frame (kg·m²).
    pub inertia: Mat3,
    /// The gains.
    pub gains: AttitudeGains,
    /// Below this $|\Gamma_i|$ (N) the thrust direction is undefined and the current one is kept.
    pub min_thrust_for_direction: Real,
    /// Collective thrust (N) output when an input is not finite ("hover-ish"; by default the
    /// quadrotor's own weight $m_i g$ with standard gravity).
    pub fallback_thrust: Real,
}

impl AttitudeParams {
    /// Parameters for `quad` with `gains`: $J$ from the quadrotor, a direction threshold of 1e-3 N
    /// and the fallback thrust $m_i \cdot 9.81$ N. Validated.
    pub fn for_quadrotor(
        quad: &QuadrotorParams,
        gains: AttitudeGains,
    ) -> Result<Self, AttitudeParamError> {
        Self {
            inertia: quad.inertia,
            gains,
            min_thrust_for_direction: 1e-3,
            fallback_thrust: quad.mass * STANDARD_GRAVITY,
        }
        .validate()
    }

    /// Checks every field; returns the parameters unchanged when valid.
    pub fn validate(self) -> Result<Self, AttitudeParamError> {
        let positive = |field: &'static str, value: Real| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(AttitudeParamError::NonPositive { field, value })
            }
        };
        let non_negative = |field: &'static str, value: Real| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(AttitudeParamError::NonPositive { field, value })
            }
        };
        positive("gains.k_r", self.gains.k_r)?;
        positive("gains.k_omega", self.gains.k_omega)?;
        non_negative("min_thrust_for_direction", self.min_thrust_for_direction)?;
        non_negative("fallback_thrust", self.fallback_thrust)?;
        let j = self.inertia;
        let symmetric = (j - j.transpose()).abs().max() <= 1e-12 * j.abs().max();
        if !math::all_finite(&j) || !symmetric || j.cholesky().is_none() {
            return Err(AttitudeParamError::InertiaNotSpd);
        }
        Ok(self)
    }
}

/// How the free rotation about the thrust axis (the yaw) is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum YawPolicy {
    /// Keep $b_1$ closest to the world heading $(\cos\psi_d, \sin\psi_d, 0)$; $\psi_d$ in rad,
    /// from North towards East.
    WorldHeading(Real),
    /// Keep $b_1$ closest to the tool's N axis $R_0 e_1$ (the joint line of an S2QT). The default.
    #[default]
    ToolNorth,
}

/// The measured attitude state of one quadrotor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuadAttitudeState {
    /// $R_i$, body → world.
    pub attitude: Rot3,
    /// $\omega_i$, body frame (rad/s).
    pub omega: Vec3,
}

/// What one quadrotor is asked to produce.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrustCommand {
    /// $\Gamma_i$: the thrust vector, tool frame (N).
    pub gamma: Vec3,
    /// $R_0$: the tool's attitude, tool → world.
    pub tool_attitude: Rot3,
    /// The yaw policy.
    pub yaw: YawPolicy,
    /// $\omega_d$: desired angular velocity, desired body frame (rad/s); zero for none.
    pub omega_d: Vec3,
    /// $\dot\omega_d$: desired angular acceleration, desired body frame (rad/s²); zero for none.
    pub omega_dot_d: Vec3,
}

impl ThrustCommand {
    /// A command without rate feed-forward.
    pub fn new(gamma: Vec3, tool_attitude: Rot3, yaw: YawPolicy) -> Self {
        Self {
            gamma,
            tool_attitude,
            yaw,
            omega_d: Vec3::zeros(),
            omega_dot_d: Vec3::zeros(),
        }
    }
}

/// Which special cases a tick met (several may be set at once).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AttitudeFlags {
    /// An input was NaN or infinite: the output is [`AttitudeOutput::safe`]. This is the error flag.
    pub non_finite_input: bool,
    /// $|\Gamma_i|$ was below the direction threshold: the current thrust direction was kept.
    pub thrust_too_small: bool,
    /// The heading vector was parallel to $b_{3,d}$: a fallback heading was used.
    pub heading_singular: bool,
}

/// A desired attitude and thrust from [`desired_attitude`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DesiredAttitude {
    /// $\lambda_i = |\Gamma_i|$ (N).
    pub thrust: Real,
    /// $R_d$, desired body → world; $R_d e_3 = b_{3,d}$.
    pub attitude: Rot3,
    /// The special cases met.
    pub flags: AttitudeFlags,
}

/// What [`attitude_control`] reports besides the torque.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AttitudeDiagnostics {
    /// $\theta$: angle of $R_d^\top R_i$ (rad), in [0, π].
    pub error_angle: Real,
    /// Angle between the thrust axes $R_i e_3$ and $R_d e_3$ (rad), in [0, π].
    pub thrust_direction_error: Real,
    /// $e_R = \sin\frac\theta2\,a$, body frame (dimensionless).
    pub e_r: Vec3,
    /// $e_\omega = \omega_i - R_i^\top R_d\omega_d$, body frame (rad/s).
    pub e_omega: Vec3,
    /// $\Psi = 2 - 2\cos\frac\theta2$ (dimensionless).
    pub psi: Real,
    /// $V = \frac12|e_\omega|^2 + k_R\Psi$ (s⁻²); non-increasing in closed loop with eq. (5).
    pub lyapunov: Real,
    /// Special cases met.
    pub flags: AttitudeFlags,
}

/// The output of one tick of [`thrust_direction_control`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeOutput {
    /// $\lambda_i$: collective thrust (N), ≥ 0.
    pub thrust: Real,
    /// $\tau_i$: body torque, body frame (N·m).
    pub torque: Vec3,
    /// $R_d$: the desired attitude used.
    pub attitude_d: Rot3,
    /// Errors, Lyapunov value and flags.
    pub diagnostics: AttitudeDiagnostics,
}

impl AttitudeOutput {
    /// The safe output for non-finite input: zero torque, [`AttitudeParams::fallback_thrust`],
    /// $R_d = R_i$ if $R_i$ is finite (else $I$), zero diagnostics with the error flag set.
    pub fn safe(params: &AttitudeParams, attitude: &Rot3) -> Self {
        let attitude_d = if math::all_finite(attitude.matrix()) {
            *attitude
        } else {
            Rot3::identity()
        };
        Self {
            thrust: if params.fallback_thrust.is_finite() {
                params.fallback_thrust.max(0.0)
            } else {
                0.0
            },
            torque: Vec3::zeros(),
            attitude_d,
            diagnostics: AttitudeDiagnostics {
                flags: AttitudeFlags {
                    non_finite_input: true,
                    ..AttitudeFlags::default()
                },
                ..AttitudeDiagnostics::default()
            },
        }
    }
}

/// The large-angle attitude error (module doc, §2): returns $(e_R, \Psi, \theta)$ for
/// $Q = R_d^\top R$, with $e_R = (Q-Q^\top)^\vee / (2\sqrt{1+\operatorname{tr}Q}) = \sin\frac\theta2\,a$
/// (body frame of `r`) and $\Psi = 2 - \sqrt{1 + \operatorname{tr}Q}$.
pub fn large_angle_error(r: &Rot3, r_d: &Rot3) -> (Vec3, Real, Real) {
    let q = r_d.matrix().transpose() * r.matrix();
    let trace = q.trace();
    let one_plus = (1.0 + trace).max(0.0);
    let root = math::sqrt(one_plus); // = 2 cos(θ/2)
    let psi = 2.0 - root;
    // vee() already halves: vee(Q) = ½(Q − Qᵀ)^∨, i.e. sin θ · a.
    let sin_axis = vee(&q);
    let angle = math::atan2(sin_axis.norm(), 0.5 * (trace - 1.0));
    if one_plus >= NEAR_PI_EPS {
        // (Q − Qᵀ)^∨ / (2·2cos(θ/2)) = sin θ a / (2 cos(θ/2)) = sin(θ/2) a
        return (sin_axis / root, psi, angle);
    }
    // θ ≈ π: sin(θ/2) ≈ 1, axis from the symmetric part.
    let axis_angle = crate::so3::log(&Rot3::from_matrix_unchecked(q));
    let n = axis_angle.norm();
    let axis = if n > 0.0 { axis_angle / n } else { Vec3::x() };
    (axis * math::sin(0.5 * angle), psi, angle)
}

fn heading_vector(yaw: &YawPolicy, tool_attitude: &Rot3) -> Vec3 {
    match *yaw {
        YawPolicy::WorldHeading(psi) => Vec3::new(math::cos(psi), math::sin(psi), 0.0),
        YawPolicy::ToolNorth => tool_attitude * Vec3::x(),
    }
}

/// Desired attitude and thrust from $\Gamma_i$ (module doc, §1).
///
/// `current` ($R_i$) is only used in the singular cases. Non-finite input gives $\lambda = 0$,
/// $R_d = I$ and [`AttitudeFlags::non_finite_input`] (use [`thrust_direction_control`] for the safe
/// output).
pub fn desired_attitude(
    gamma: &Vec3,
    tool_attitude: &Rot3,
    yaw: &YawPolicy,
    current: &Rot3,
    min_thrust_for_direction: Real,
) -> DesiredAttitude {
    let mut flags = AttitudeFlags::default();
    let yaw_finite = match *yaw {
        YawPolicy::WorldHeading(psi) => psi.is_finite(),
        YawPolicy::ToolNorth => true,
    };
    if !math::all_finite(gamma)
        || !math::all_finite(tool_attitude.matrix())
        || !math::all_finite(current.matrix())
        || !yaw_finite
    {
        flags.non_finite_input = true;
        return DesiredAttitude {
            thrust: 0.0,
            attitude: Rot3::identity(),
            flags,
        };
    }
    let thrust = gamma.norm();
    let b3_d = if thrust >= min_thrust_for_direction && thrust > 0.0 {
        tool_attitude * gamma / thrust
    } else {
        flags.thrust_too_small = true;
        current * Vec3::z()
    };
    let mut b2_d = b3_d.cross(&heading_vector(yaw, tool_attitude));
    if b2_d.norm() < HEADING_SINGULAR_SIN {
        flags.heading_singular = true;
        b2_d = b3_d.cross(&(current * Vec3::x()));
        if b2_d.norm() < HEADING_SINGULAR_SIN {
            b2_d = any_perpendicular(&b3_d);
        }
    }
    let b2_d = b2_d.normalize();
    let b1_d = b2_d.cross(&b3_d);
    // orthonormal by construction; one polar step removes the round-off
    let attitude =
        crate::so3::reorthonormalize(&Rot3::from_matrix_unchecked(Mat3::from_columns(&[
            b1_d, b2_d, b3_d,
        ])));
    DesiredAttitude {
        thrust,
        attitude,
        flags,
    }
}

/// The geometric attitude controller (module doc, §2): body torque $\tau_i$ (N·m) and diagnostics.
///
/// `omega_d`, `omega_dot_d` are in the desired body frame ($\dot R_d = R_d S(\omega_d)$). The caller
/// checks finiteness ([`thrust_direction_control`] does).
pub fn attitude_control(
    params: &AttitudeParams,
    state: &QuadAttitudeState,
    attitude_d: &Rot3,
    omega_d: &Vec3,
    omega_dot_d: &Vec3,
) -> (Vec3, AttitudeDiagnostics) {
    let j = params.inertia;
    let g = params.gains;
    let omega = state.omega;
    let (e_r, psi, angle) = large_angle_error(&state.attitude, attitude_d);
    // Qᵀ = Rᵀ R_d maps the desired body frame into the body frame.
    let q_t = state.attitude.matrix().transpose() * attitude_d.matrix();
    let omega_d_body = q_t * omega_d;
    let e_omega = omega - omega_d_body;
    let torque = -(j * (e_r * g.k_r + e_omega * g.k_omega)) + omega.cross(&(j * omega))
        - j * (skew(&omega) * omega_d_body - q_t * omega_dot_d);
    let b3 = state.attitude * Vec3::z();
    let b3_d = attitude_d * Vec3::z();
    let diagnostics = AttitudeDiagnostics {
        error_angle: angle,
        thrust_direction_error: crate::so3::angle_between_vectors(&b3, &b3_d),
        e_r,
        e_omega,
        psi,
        lyapunov: 0.5 * e_omega.norm_squared() + g.k_r * psi,
        flags: AttitudeFlags::default(),
    };
    (torque, diagnostics)
}

/// One tick of thrust-direction control: [`desired_attitude`] then [`attitude_control`].
///
/// Returns $\lambda_i$, $\tau_i$, $R_d$ and diagnostics. Any non-finite input (command, state,
/// feed-forward) gives [`AttitudeOutput::safe`]. Feed them to [`crate::mixer::Mixer::mix`].
///
/// ```
/// use approx::assert_relative_eq;
/// use smqt_core::attitude::*;
/// use smqt_core::{model::hummingbird, Rot3, Vec3};
///
/// let params = AttitudeParams::for_quadrotor(&hummingbird(), AttitudeGains::default()).unwrap();
/// // a level tool asks for 6 N straight down in the tool frame (the quadrotor hovers level)
/// let cmd = ThrustCommand::new(Vec3::new(0.0, 0.0, 6.0), Rot3::identity(), YawPolicy::ToolNorth);
/// let level = QuadAttitudeState { attitude: Rot3::identity(), omega: Vec3::zeros() };
/// let out = thrust_direction_control(&params, &cmd, &level);
/// assert_relative_eq!(out.thrust, 6.0);
/// assert_relative_eq!(out.torque, Vec3::zeros());
/// // tilted by 30° about North: the torque rolls it back (negative roll)
/// let tilted = QuadAttitudeState {
///     attitude: Rot3::from_axis_angle(&Vec3::x_axis(), 30f64.to_radians()),
///     omega: Vec3::zeros(),
/// };
/// let out = thrust_direction_control(&params, &cmd, &tilted);
/// assert!(out.torque.x < 0.0);
/// assert_relative_eq!(out.diagnostics.thrust_direction_error, 30f64.to_radians(), epsilon = 1e-12);
/// ```
pub fn thrust_direction_control(
    params: &AttitudeParams,
    command: &ThrustCommand,
    state: &QuadAttitudeState,
) -> AttitudeOutput {
    if !math::all_finite(&state.omega)
        || !math::all_finite(&command.omega_d)
        || !math::all_finite(&command.omega_dot_d)
    {
        return AttitudeOutput::safe(params, &state.attitude);
    }
    let desired = desired_attitude(
        &command.gamma,
        &command.tool_attitude,
        &command.yaw,
        &state.attitude,
        params.min_thrust_for_direction,
    );
    if desired.flags.non_finite_input {
        return AttitudeOutput::safe(params, &state.attitude);
    }
    let (torque, mut diagnostics) = attitude_control(
        params,
        state,
        &desired.attitude,
        &command.omega_d,
        &command.omega_dot_d,
    );
    diagnostics.flags = desired.flags;
    if !math::all_finite(&torque) {
        // only reachable with non-finite parameters
        return AttitudeOutput::safe(params, &state.attitude);
    }
    AttitudeOutput {
        thrust: desired.thrust,
        torque,
        attitude_d: desired.attitude,
        diagnostics,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::quad_attitude_step;
    use crate::mixer::{Mixer, ThrustTorque};
    use crate::model::{hummingbird, ModelParams, SmqtModel};
    use crate::so3::{angle_between_vectors, exp};
    use proptest::prelude::*;

    /// splitmix64: a tiny deterministic generator for the many-case loops.
    struct Rng(u64);
    impl Rng {
        fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
        }
        fn unit(&mut self) -> Vec3 {
            loop {
                let v = Vec3::new(
                    self.uniform(-1.0, 1.0),
                    self.uniform(-1.0, 1.0),
                    self.uniform(-1.0, 1.0),
                );
                let n = v.norm();
                if n > 0.1 && n <= 1.0 {
                    return v / n;
                }
            }
        }
        fn rotation(&mut self) -> Rot3 {
            exp(&(self.unit() * self.uniform(0.0, core::f64::consts::PI)))
        }
    }

    fn params() -> AttitudeParams {
        AttitudeParams::for_quadrotor(&hummingbird(), AttitudeGains::default()).unwrap()
    }

    fn model() -> SmqtModel<2> {
        SmqtModel::new(ModelParams::s2qt_prototype()).unwrap()
    }

    fn vec3() -> impl Strategy<Value = Vec3> {
        (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64).prop_map(|(x, y, z)| Vec3::new(x, y, z))
    }

    /// One closed-loop run of eq. (5) from `r_i0` at rest towards the command; returns the first time
    /// (s) after which the thrust-direction error stays below `tol` (rad), or None, and the final
    /// error. `mixer` puts the saturating rotor mixer in the loop.
    fn run(
        command: &ThrustCommand,
        r_i0: Rot3,
        omega0: Vec3,
        t_end: f64,
        dt: f64,
        tol: f64,
        mixer: Option<&Mixer>,
    ) -> (Option<f64>, f64, f64) {
        let p = params();
        let m = model();
        let mut state = QuadAttitudeState {
            attitude: r_i0,
            omega: omega0,
        };
        let b3_d = (command.tool_attitude * command.gamma).normalize();
        let steps = (t_end / dt).round() as usize;
        let mut settled: Option<f64> = None;
        let mut err = 0.0;
        let mut full = 0.0;
        for k in 0..=steps {
            let out = thrust_direction_control(&p, command, &state);
            assert!(!out.diagnostics.flags.non_finite_input);
            err = angle_between_vectors(&(state.attitude * Vec3::z()), &b3_d);
            full = out.diagnostics.error_angle;
            if err < tol {
                settled.get_or_insert(k as f64 * dt);
            } else {
                settled = None;
            }
            let tau = match mixer {
                Some(mx) => {
                    mx.mix(&ThrustTorque {
                        thrust: out.thrust,
                        torque: out.torque,
                    })
                    .achieved
                    .torque
                }
                None => out.torque,
            };
            let (r, w) = quad_attitude_step(&m, 0, &state.attitude, &state.omega, &tau, dt);
            state = QuadAttitudeState {
                attitude: r,
                omega: w,
            };
        }
        (settled, err, full)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]

        /// $\dot\Psi = e_R\cdot\omega$ (central difference) and $|e_R| = \sin(\theta/2)$, any angle.
        #[test]
        fn large_angle_error_is_gradient_of_psi(t in vec3(), td in vec3(), w in vec3()) {
            let r = exp(&t);
            let rd = exp(&td);
            let h = 1e-6;
            let psi = |s: f64| large_angle_error(&(r * exp(&(w * s))), &rd).1;
            let numeric = (psi(h) - psi(-h)) / (2.0 * h);
            let (e_r, psi0, angle) = large_angle_error(&r, &rd);
            prop_assume!(angle < core::f64::consts::PI - 1e-3);
            prop_assert!((numeric - e_r.dot(&w)).abs() < 1e-6, "{} vs {}", numeric, e_r.dot(&w));
            // independent: the angle of R_dᵀR from nalgebra
            let reference = (rd.inverse() * r).angle();
            prop_assert!((angle - reference).abs() < 1e-9);
            prop_assert!((e_r.norm() - (0.5 * reference).sin()).abs() < 1e-9);
            prop_assert!((psi0 - (2.0 - 2.0 * (0.5 * reference).cos())).abs() < 1e-9);
            // e_R is along the axis of R_dᵀR (same sign as its rotation vector)
            let axis = (rd.inverse() * r).scaled_axis();
            prop_assert!(e_r.dot(&axis) >= 0.0);
        }

        /// $R_d$ is a rotation, its third column is $R_0\Gamma/|\Gamma|$, $\lambda = |\Gamma|$, and
        /// $b_1$ is the normalised projection of the heading onto the plane ⊥ $b_3$.
        #[test]
        fn desired_attitude_aligns_thrust_and_heading(
            g in vec3(), t0 in vec3(), psi in -4.0..4.0f64, tool_north in any::<bool>()
        ) {
            prop_assume!(g.norm() > 0.05);
            let r0 = exp(&t0);
            let yaw = if tool_north { YawPolicy::ToolNorth } else { YawPolicy::WorldHeading(psi) };
            let d = desired_attitude(&g, &r0, &yaw, &Rot3::identity(), 1e-3);
            let rd = d.attitude.matrix();
            prop_assert!((rd.transpose() * rd - Mat3::identity()).norm() < 1e-12);
            prop_assert!((rd.determinant() - 1.0).abs() < 1e-12);
            prop_assert!((d.thrust - g.norm()).abs() < 1e-12);
            let b3 = r0.matrix() * g / g.norm();
            prop_assert!((rd.column(2) - b3).norm() < 1e-12);
            let h = if tool_north { r0.matrix().column(0).into_owned() } else {
                Vec3::new(psi.cos(), psi.sin(), 0.0)
            };
            let proj = h - b3 * h.dot(&b3);
            if proj.norm() > 1e-2 {
                prop_assert!(!d.flags.heading_singular);
                prop_assert!((rd.column(0) - proj.normalize()).norm() < 1e-9);
            }
        }

        /// The closed-loop Lyapunov function $V = \frac12|e_\omega|^2 + k_R\Psi$ never increases along
        /// eq. (5) (fine step, so the zero-order hold error is negligible), from large errors and
        /// non-zero initial rates.
        #[test]
        fn lyapunov_never_increases(seed in any::<u64>()) {
            let mut rng = Rng(seed);
            let p = params();
            let m = model();
            let command = ThrustCommand::new(rng.unit() * 8.0, rng.rotation(), YawPolicy::WorldHeading(rng.uniform(-3.0, 3.0)));
            let rd = desired_attitude(&command.gamma, &command.tool_attitude, &command.yaw, &Rot3::identity(), 1e-3).attitude;
            let mut state = QuadAttitudeState {
                attitude: rd * exp(&(rng.unit() * rng.uniform(0.0, 170f64.to_radians()))),
                omega: rng.unit() * rng.uniform(0.0, 3.0),
            };
            let dt = 2e-4;
            let v0 = thrust_direction_control(&p, &command, &state).diagnostics.lyapunov;
            let mut v_prev = v0;
            for _ in 0..2_500 {
                let out = thrust_direction_control(&p, &command, &state);
                prop_assert!(out.diagnostics.lyapunov <= v_prev + 1e-6 * v0.max(1.0),
                    "V rose from {} to {}", v_prev, out.diagnostics.lyapunov);
                v_prev = out.diagnostics.lyapunov;
                let (r, w) = quad_attitude_step(&m, 0, &state.attitude, &state.omega, &out.torque, dt);
                state = QuadAttitudeState { attitude: r, omega: w };
            }
            prop_assert!(v_prev < 1e-3 * v0.max(1e-9));
        }
    }

    /// From thrust-direction errors up to 170° about many random axes (and random yaw), at rest,
    /// the thrust direction is within 0.5° after 2 s and stays there, with eq. (5) at 1 kHz.
    #[test]
    fn converges_from_170_degrees() {
        let mut rng = Rng(7);
        let mut worst: f64 = 0.0;
        for case in 0..200 {
            let r0 = rng.rotation();
            let gamma = rng.unit() * rng.uniform(2.0, 15.0);
            let yaw = if case % 2 == 0 {
                YawPolicy::ToolNorth
            } else {
                YawPolicy::WorldHeading(rng.uniform(-3.1, 3.1))
            };
            let command = ThrustCommand::new(gamma, r0, yaw);
            let rd = desired_attitude(&gamma, &r0, &yaw, &Rot3::identity(), 1e-3).attitude;
            let b3_d = rd * Vec3::z();
            // tilt the thrust axis by θ about a random axis ⊥ b3_d, plus a random yaw about b3
            let theta = if case < 50 {
                170f64.to_radians()
            } else {
                rng.uniform(10f64.to_radians(), 170f64.to_radians())
            };
            let n = b3_d.cross(&rng.unit()).normalize();
            let r_i0 = exp(&(n * theta)) * rd * exp(&(Vec3::z() * rng.uniform(-3.1, 3.1)));
            let start = angle_between_vectors(&(r_i0 * Vec3::z()), &b3_d);
            assert!((start - theta).abs() < 1e-9);
            let (settled, err, full) = run(
                &command,
                r_i0,
                Vec3::zeros(),
                2.0,
                1e-3,
                0.5f64.to_radians(),
                None,
            );
            let t = settled.unwrap_or_else(|| panic!("case {case}: not settled, error {err} rad"));
            assert!(
                err < 1e-4,
                "case {case}: final thrust-direction error {err}"
            );
            assert!(full < 1e-3, "case {case}: final attitude error {full}");
            worst = worst.max(t);
        }
        // with k_R = 800 s⁻², k_ω = 36 s⁻¹ the slowest case settles in about 0.34 s
        assert!(worst < 0.5, "slowest settling {worst} s");
        println!("slowest settling to 0.5 deg from <= 170 deg: {worst:.3} s");
    }

    /// The same from 170° with the saturating Hummingbird mixer in the loop (torque limited to what
    /// four 5 N rotors around a hover thrust can give): still converges, more slowly.
    #[test]
    fn converges_from_170_degrees_through_the_mixer() {
        let mixer = Mixer::new(&hummingbird()).unwrap();
        let mut rng = Rng(11);
        let mut worst: f64 = 0.0;
        for case in 0..40 {
            let r0 = rng.rotation();
            let gamma = rng.unit() * 8.0;
            let command = ThrustCommand::new(gamma, r0, YawPolicy::ToolNorth);
            let rd = desired_attitude(&gamma, &r0, &command.yaw, &Rot3::identity(), 1e-3).attitude;
            let n = (rd * Vec3::z()).cross(&rng.unit()).normalize();
            let r_i0 = exp(&(n * 170f64.to_radians())) * rd;
            let (settled, err, _) = run(
                &command,
                r_i0,
                Vec3::zeros(),
                3.0,
                1e-3,
                0.5f64.to_radians(),
                Some(&mixer),
            );
            let t = settled.unwrap_or_else(|| panic!("case {case}: not settled, error {err} rad"));
            worst = worst.max(t);
        }
        assert!(worst < 1.0, "slowest settling {worst} s");
        println!("through the mixer: slowest settling from 170 deg: {worst:.3} s");
    }

    /// Tracking a rotating desired attitude with the rate feed-forward: the error goes to zero
    /// (without feed-forward it would lag by about $k_\omega\,|\omega_d| / (k_R/2)$ rad).
    #[test]
    fn feedforward_tracks_a_rotating_reference() {
        let p = params();
        let m = model();
        // R_d(t) = R_a exp(S(w t + ½ a t²)) about a fixed axis: ω_d = (w + a t) axis, ω̇_d = a axis
        let axis = Vec3::new(0.3, -0.5, 0.8).normalize();
        let (w, a) = (2.0, 0.5);
        let r_a = exp(&Vec3::new(0.2, 0.1, -0.3));
        let rd = |t: f64| r_a * exp(&(axis * (w * t + 0.5 * a * t * t)));
        let mut state = QuadAttitudeState {
            attitude: exp(&Vec3::new(1.5, 0.0, 0.0)) * rd(0.0),
            omega: Vec3::zeros(),
        };
        let dt = 1e-3;
        let mut last = (0.0, 0.0);
        for k in 0..3000 {
            let t = k as f64 * dt;
            let (tau, diag) =
                attitude_control(&p, &state, &rd(t), &(axis * (w + a * t)), &(axis * a));
            last = (diag.error_angle, diag.e_omega.norm());
            let (r, om) = quad_attitude_step(&m, 0, &state.attitude, &state.omega, &tau, dt);
            state = QuadAttitudeState {
                attitude: r,
                omega: om,
            };
        }
        assert!(last.0 < 1e-3, "attitude error {} rad", last.0);
        assert!(last.1 < 1e-2, "rate error {} rad/s", last.1);
    }

    /// Near exactly 180° the error does not vanish (it is a unit vector) and the torque is finite.
    #[test]
    fn error_at_180_degrees_is_defined() {
        for axis in [Vec3::x(), Vec3::y(), Vec3::new(1.0, -2.0, 0.5).normalize()] {
            for delta in [0.0, 1e-9, 1e-6, 1e-3] {
                let r = exp(&(axis * (core::f64::consts::PI - delta)));
                let (e_r, psi, angle) = large_angle_error(&r, &Rot3::identity());
                assert!((e_r.norm() - 1.0).abs() < 1e-6, "{e_r}");
                assert!(e_r.cross(&axis).norm() < 1e-5);
                assert!((psi - 2.0).abs() < 1e-3);
                assert!((angle - (core::f64::consts::PI - delta)).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn non_finite_input_gives_the_safe_output() {
        let p = params();
        let good = ThrustCommand::new(
            Vec3::new(0.0, 0.0, 7.0),
            Rot3::identity(),
            YawPolicy::ToolNorth,
        );
        let state = QuadAttitudeState {
            attitude: exp(&Vec3::new(0.1, 0.2, 0.3)),
            omega: Vec3::new(0.1, 0.0, 0.0),
        };
        let mut cases = [good; 5];
        cases[0].gamma.x = f64::NAN;
        cases[1].tool_attitude = Rot3::from_matrix_unchecked(Mat3::from_element(f64::NAN));
        cases[2].yaw = YawPolicy::WorldHeading(f64::INFINITY);
        cases[3].omega_d.z = f64::NAN;
        cases[4].omega_dot_d.y = f64::NEG_INFINITY;
        for (k, c) in cases.iter().enumerate() {
            let out = thrust_direction_control(&p, c, &state);
            assert!(out.diagnostics.flags.non_finite_input, "case {k}");
            assert_eq!(out.torque, Vec3::zeros());
            assert!((out.thrust - 0.6 * 9.81).abs() < 1e-12);
            assert_eq!(out.attitude_d, state.attitude);
        }
        let mut bad_state = state;
        bad_state.omega.y = f64::NAN;
        let out = thrust_direction_control(&p, &good, &bad_state);
        assert!(out.diagnostics.flags.non_finite_input);
        assert_eq!(out.torque, Vec3::zeros());
        bad_state.attitude = Rot3::from_matrix_unchecked(Mat3::from_element(f64::NAN));
        bad_state.omega = Vec3::zeros();
        let out = thrust_direction_control(&p, &good, &bad_state);
        assert!(out.diagnostics.flags.non_finite_input);
        assert_eq!(out.attitude_d, Rot3::identity());
        // and the good command is fine
        let out = thrust_direction_control(&p, &good, &state);
        assert_eq!(out.diagnostics.flags, AttitudeFlags::default());
    }

    /// $|\Gamma| \to 0$: the current thrust axis is kept, the torque only damps the rates.
    #[test]
    fn zero_thrust_keeps_the_current_direction() {
        let p = params();
        let state = QuadAttitudeState {
            attitude: exp(&Vec3::new(0.4, -0.2, 0.1)),
            omega: Vec3::new(0.5, 0.0, 0.0),
        };
        for g in [Vec3::zeros(), Vec3::new(1e-5, 0.0, -1e-5)] {
            let c = ThrustCommand::new(g, exp(&Vec3::new(0.0, 0.3, 0.0)), YawPolicy::ToolNorth);
            let out = thrust_direction_control(&p, &c, &state);
            assert!(out.diagnostics.flags.thrust_too_small);
            assert!(!out.diagnostics.flags.non_finite_input);
            assert!(out.thrust <= 1e-4);
            assert!(out.diagnostics.thrust_direction_error < 1e-9);
            assert!(math::all_finite(&out.torque));
        }
    }

    /// Thrust axis along the heading (90° pitch towards North): a fallback heading, a valid R_d.
    #[test]
    fn heading_parallel_to_thrust_is_explicit() {
        let p = params();
        let state = QuadAttitudeState {
            attitude: Rot3::identity(),
            omega: Vec3::zeros(),
        };
        for current in [
            Rot3::identity(),
            exp(&Vec3::new(0.0, -core::f64::consts::FRAC_PI_2, 0.0)),
        ] {
            let d = desired_attitude(
                &Vec3::new(5.0, 0.0, 0.0),
                &Rot3::identity(),
                &YawPolicy::WorldHeading(0.0),
                &current,
                1e-3,
            );
            assert!(d.flags.heading_singular);
            let m = d.attitude.matrix();
            assert!((m.transpose() * m - Mat3::identity()).norm() < 1e-12);
            assert!((m.column(2) - Vec3::x()).norm() < 1e-12);
        }
        let c = ThrustCommand::new(
            Vec3::new(5.0, 0.0, 0.0),
            Rot3::identity(),
            YawPolicy::WorldHeading(0.0),
        );
        let out = thrust_direction_control(&p, &c, &state);
        assert!(out.diagnostics.flags.heading_singular);
        assert!(
            (out.diagnostics.thrust_direction_error - core::f64::consts::FRAC_PI_2).abs() < 1e-9
        );
    }

    #[test]
    fn parameter_validation_names_the_field() {
        let q = hummingbird();
        let bad = AttitudeGains {
            k_r: 0.0,
            k_omega: 1.0,
        };
        let e = AttitudeParams::for_quadrotor(&q, bad).unwrap_err();
        assert!(format!("{e}").starts_with("gains.k_r"));
        let bad = AttitudeGains {
            k_r: 1.0,
            k_omega: f64::NAN,
        };
        let e = AttitudeParams::for_quadrotor(&q, bad).unwrap_err();
        assert!(format!("{e}").starts_with("gains.k_omega"));
        let mut q2 = q;
        q2.inertia[(0, 0)] = -1.0;
        assert_eq!(
            AttitudeParams::for_quadrotor(&q2, AttitudeGains::default()),
            Err(AttitudeParamError::InertiaNotSpd)
        );
        let mut p = params();
        p.fallback_thrust = -1.0;
        assert!(format!("{}", p.validate().unwrap_err()).starts_with("fallback_thrust"));
    }
}
