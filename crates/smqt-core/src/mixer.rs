//! Rotor mixer of an X quadrotor: collective thrust $\lambda$ and body torque $\tau$ to four rotor
//! thrusts $f_1..f_4 \in [0, f_{\max}]$, with a documented saturation priority, and the inverse map
//! (rotor thrusts to $\lambda, \tau$) for simulators.
//!
//! ## Geometry (FRD body frame: x forward, y right, z down)
//! The rotors sit at `arm_length` $L$ from the centre, at azimuths measured from forward towards
//! right; with $d = L/\sqrt2$:
//!
//! | rotor | azimuth | position $(x, y)$ | place       | spin (seen from above) | yaw sign $s_j$ |
//! |-------|---------|-------------------|-------------|------------------------|----------------|
//! | 1     | +45°    | $(+d, +d)$        | front right | counter-clockwise      | +1             |
//! | 2     | −135°   | $(-d, -d)$        | rear left   | counter-clockwise      | +1             |
//! | 3     | −45°    | $(+d, -d)$        | front left  | clockwise              | −1             |
//! | 4     | +135°   | $(-d, +d)$        | rear right  | clockwise              | −1             |
//!
//! (the PX4 "quad x" numbering). Rotor $j$ pushes the body with $-f_j e_3$ (up) at $r_j$, so its
//! moment is $r_j \times (-f_j e_3) = f_j(-y_j, x_j, 0)$. A rotor spinning counter-clockwise seen
//! from above has its spin vector along $-e_3$; its drag reaction on the body is
//! $+k_m\varpi_j^2 e_3 = +c_\tau f_j e_3$ with $c_\tau = k_m/k_f$ (m)
//! ([`QuadrotorParams::torque_per_thrust`]); a positive $\tau_z$ (FRD) turns the nose right.
//! Hence the effectiveness map
//! $$\begin{bmatrix}\lambda\\ \tau_x\\ \tau_y\\ \tau_z\end{bmatrix} =
//! \begin{bmatrix}1 & 1 & 1 & 1\\ -d & d & d & -d\\ d & -d & d & -d\\ c_\tau & c_\tau & -c_\tau & -c_\tau
//! \end{bmatrix} f .$$
//! Its rows are orthogonal, so the inverse is
//! $f = \tfrac14\big(\lambda\,u_\lambda + \tfrac{\tau_x}{d}u_x + \tfrac{\tau_y}{d}u_y + \tfrac{\tau_z}{c_\tau}u_z\big)$
//! with $u_\lambda = (1,1,1,1)$, $u_x = (-1,1,1,-1)$, $u_y = (1,-1,1,-1)$, $u_z = (1,1,-1,-1)$.
//!
//! ## Saturation: thrust first, then roll/pitch, then yaw
//! 1. $\lambda$ is clamped to $[0, 4f_{\max}]$; the base $f^\lambda = \frac\lambda4 u_\lambda$ is then
//!    feasible and the total thrust is *never* given up beyond this clamp.
//! 2. The roll/pitch part $f^{xy}$ is scaled by the largest $\alpha\in[0,1]$ with
//!    $f^\lambda + \alpha f^{xy} \in [0, f_{\max}]^4$ (closed form: the minimum over rotors of the
//!    distance to the violated bound divided by the rotor's increment). Scaling keeps the direction
//!    of $(\tau_x, \tau_y)$, which is what the thrust-direction controller needs.
//! 3. The yaw part $f^{z}$ is scaled by the largest $\beta \in [0,1]$ with
//!    $f^\lambda + \alpha f^{xy} + \beta f^z \in [0, f_{\max}]^4$.
//!
//! When the request is feasible, $\alpha = \beta = 1$ and it is reproduced exactly. The result is
//! finally clamped to $[0, f_{\max}]$ (only rounding can move it) and the *achieved* $(\lambda, \tau)$
//! is computed from the returned rotor thrusts by the forward map. Non-finite request components
//! are replaced by 0 and flagged. Everything is allocation- and panic-free.

use core::fmt;

use crate::math;
use crate::model::QuadrotorParams;
use crate::{Real, Vec3};

/// Collective thrust and body torque of one quadrotor.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ThrustTorque {
    /// $\lambda$: collective thrust (N), along $-e_3$ of the body.
    pub thrust: Real,
    /// $\tau$: body torque, FRD body frame (N·m).
    pub torque: Vec3,
}

/// Why a mixer cannot be built; names the [`QuadrotorParams`] field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MixerError {
    /// The value must be finite and > 0.
    NonPositive {
        /// the field
        field: &'static str,
        /// its value
        value: Real,
    },
}

impl fmt::Display for MixerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            MixerError::NonPositive { field, value } => {
                write!(f, "{field}: must be positive and finite (got {value})")
            }
        }
    }
}

impl core::error::Error for MixerError {}

/// Azimuth of each rotor from the forward axis towards the right (rad), rotors 1..4.
pub const ROTOR_AZIMUTH: [Real; 4] = [
    core::f64::consts::FRAC_PI_4,
    -3.0 * core::f64::consts::FRAC_PI_4,
    -core::f64::consts::FRAC_PI_4,
    3.0 * core::f64::consts::FRAC_PI_4,
];

/// Yaw sign $s_j$ of each rotor: +1 counter-clockwise seen from above (reaction $+c_\tau f_j e_3$),
/// −1 clockwise.
pub const ROTOR_YAW_SIGN: [Real; 4] = [1.0, 1.0, -1.0, -1.0];

const U_X: [Real; 4] = [-1.0, 1.0, 1.0, -1.0];
const U_Y: [Real; 4] = [1.0, -1.0, 1.0, -1.0];
const U_Z: [Real; 4] = ROTOR_YAW_SIGN;

/// The geometry-dependent constants of one X quadrotor's mixer (computed once).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Mixer {
    /// $d = L/\sqrt2$: lever arm of each rotor about the x and y axes (m).
    lever: Real,
    /// $c_\tau = k_m / k_f$ (m).
    torque_per_thrust: Real,
    /// $f_{\max}$ per rotor (N).
    rotor_thrust_max: Real,
}

/// The result of [`Mixer::mix`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MixerOutput {
    /// $f_1..f_4$ (N), each in $[0, f_{\max}]$; numbering in the module doc.
    pub rotor_thrusts: [Real; 4],
    /// What these rotor thrusts produce (the forward map).
    pub achieved: ThrustTorque,
    /// True when anything of the request was given up ($\lambda$ clamped, $\alpha < 1$ or $\beta < 1$).
    pub saturated: bool,
    /// True when the requested $\lambda$ was outside $[0, 4 f_{\max}]$ and was clamped.
    pub thrust_clamped: bool,
    /// $\alpha$: the factor applied to the roll/pitch torque, in [0, 1].
    pub roll_pitch_scale: Real,
    /// $\beta$: the factor applied to the yaw torque, in [0, 1].
    pub yaw_scale: Real,
    /// A request component was NaN or infinite and was replaced by 0.
    pub non_finite_input: bool,
}

/// Largest $s\in[0,1]$ with $base + s\,v \in [0, f_{\max}]^4$, for a feasible `base`.
fn max_scale(base: &[Real; 4], v: &[Real; 4], f_max: Real) -> Real {
    let mut s: Real = 1.0;
    for (b, d) in base.iter().zip(v.iter()) {
        if *d > 0.0 {
            s = s.min(((f_max - b) / d).max(0.0));
        } else if *d < 0.0 {
            s = s.min((-b / d).max(0.0));
        }
    }
    s
}

fn finite_or_zero(x: Real, flag: &mut bool) -> Real {
    if x.is_finite() {
        x
    } else {
        *flag = true;
        0.0
    }
}

impl Mixer {
    /// The mixer of `quad` (arm length, $k_m/k_f$, $f_{\max}$), validated.
    pub fn new(quad: &QuadrotorParams) -> Result<Self, MixerError> {
        let check = |field: &'static str, value: Real| {
            if value.is_finite() && value > 0.0 {
                Ok(value)
            } else {
                Err(MixerError::NonPositive { field, value })
            }
        };
        let arm = check("arm_length", quad.arm_length)?;
        check("rotor_thrust_coefficient", quad.rotor_thrust_coefficient)?;
        check("rotor_drag_coefficient", quad.rotor_drag_coefficient)?;
        let c = check("torque_per_thrust", quad.torque_per_thrust())?;
        let f_max = check("rotor_thrust_max", quad.rotor_thrust_max)?;
        Ok(Self {
            lever: arm * core::f64::consts::FRAC_1_SQRT_2,
            torque_per_thrust: c,
            rotor_thrust_max: f_max,
        })
    }

    /// $f_{\max}$ per rotor (N).
    pub fn rotor_thrust_max(&self) -> Real {
        self.rotor_thrust_max
    }

    /// $d = L/\sqrt2$ (m).
    pub fn lever(&self) -> Real {
        self.lever
    }

    /// $c_\tau = k_m/k_f$ (m).
    pub fn torque_per_thrust(&self) -> Real {
        self.torque_per_thrust
    }

    /// Rotor positions in the body frame (m), rotors 1..4.
    pub fn rotor_positions(&self) -> [Vec3; 4] {
        let d = self.lever;
        [
            Vec3::new(d, d, 0.0),
            Vec3::new(-d, -d, 0.0),
            Vec3::new(d, -d, 0.0),
            Vec3::new(-d, d, 0.0),
        ]
    }

    /// The forward (effectiveness) map: rotor thrusts (N) → $(\lambda, \tau)$. For simulators.
    pub fn forward(&self, f: &[Real; 4]) -> ThrustTorque {
        let mut thrust = 0.0;
        let mut torque = Vec3::zeros();
        let rows = U_X.iter().zip(U_Y.iter()).zip(U_Z.iter());
        for (fj, ((ux, uy), uz)) in f.iter().zip(rows) {
            thrust += fj;
            torque.x += ux * self.lever * fj;
            torque.y += uy * self.lever * fj;
            torque.z += uz * self.torque_per_thrust * fj;
        }
        ThrustTorque { thrust, torque }
    }

    /// Rotor thrusts for a request, saturated with the priority thrust > roll/pitch > yaw (module
    /// doc), and what they achieve.
    pub fn mix(&self, request: &ThrustTorque) -> MixerOutput {
        let f_max = self.rotor_thrust_max;
        let mut non_finite_input = false;
        let lambda = finite_or_zero(request.thrust, &mut non_finite_input);
        let tx = finite_or_zero(request.torque.x, &mut non_finite_input);
        let ty = finite_or_zero(request.torque.y, &mut non_finite_input);
        let tz = finite_or_zero(request.torque.z, &mut non_finite_input);

        let lambda_c = lambda.clamp(0.0, 4.0 * f_max);
        let thrust_clamped = lambda_c != lambda;
        let base = [0.25 * lambda_c; 4];
        let (kx, ky, kz) = (
            0.25 * tx / self.lever,
            0.25 * ty / self.lever,
            0.25 * tz / self.torque_per_thrust,
        );
        let mut v_xy = [0.0; 4];
        let mut v_z = [0.0; 4];
        let rows = U_X.iter().zip(U_Y.iter()).zip(U_Z.iter());
        for ((vxy, vz), ((ux, uy), uz)) in v_xy.iter_mut().zip(v_z.iter_mut()).zip(rows) {
            *vxy = kx * ux + ky * uy;
            *vz = kz * uz;
        }
        let alpha = max_scale(&base, &v_xy, f_max);
        let mut mid = base;
        for (m, v) in mid.iter_mut().zip(v_xy.iter()) {
            *m += alpha * v;
            *m = m.clamp(0.0, f_max);
        }
        let beta = max_scale(&mid, &v_z, f_max);
        let mut rotor_thrusts = mid;
        for (f, v) in rotor_thrusts.iter_mut().zip(v_z.iter()) {
            *f = (*f + beta * v).clamp(0.0, f_max);
        }
        // a rotor thrust can only be non-finite with non-finite parameters; keep the guarantee
        for f in rotor_thrusts.iter_mut() {
            if !f.is_finite() {
                *f = 0.0;
            }
        }
        MixerOutput {
            rotor_thrusts,
            achieved: self.forward(&rotor_thrusts),
            saturated: thrust_clamped || alpha < 1.0 || beta < 1.0,
            thrust_clamped,
            roll_pitch_scale: alpha,
            yaw_scale: beta,
            non_finite_input,
        }
    }
}

/// Rotor speed $\varpi_j = \sqrt{f_j / k_f}$ (rad/s) for a rotor thrust (N) ≥ 0; 0 for ≤ 0.
pub fn rotor_speed(quad: &QuadrotorParams, thrust: Real) -> Real {
    if thrust > 0.0 && quad.rotor_thrust_coefficient > 0.0 {
        math::sqrt(thrust / quad.rotor_thrust_coefficient)
    } else {
        0.0
    }
}
