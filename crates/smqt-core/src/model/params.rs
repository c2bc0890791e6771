//! The parameters of an SmQT model: the tool's and the quadrotors' mass properties, the rotors,
//! the attachments (joint points and joint cones), gravity and the tool-tip offset (frames: see
//! [`super`]).

use crate::{Mat3, Real, Vec3};

/// Standard gravity (m/s²), the default of every preset.
pub const STANDARD_GRAVITY: Real = 9.81;

/// Mass properties of a rigid body.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RigidBody {
    /// Mass (kg).
    pub mass: Real,
    /// Inertia about the centre of mass, in the body frame (kg·m²). Symmetric positive definite.
    pub inertia: Mat3,
}

/// One quadrotor: mass properties, rotor geometry and actuator limits.
///
/// The rotors sit in an X configuration at `arm_length` from the centre, at ±45° and ±135° from the
/// body's forward axis (see `crate::mixer` for the numbering and spin directions).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct QuadrotorParams {
    /// Mass, including its half of the joint (kg).
    pub mass: Real,
    /// Inertia about its centre of mass, body frame FRD (kg·m²).
    pub inertia: Mat3,
    /// Distance from the body centre to each rotor axis (m).
    pub arm_length: Real,
    /// Rotor thrust coefficient $k_f$: thrust $= k_f\,\varpi^2$ (N·s²/rad²).
    pub rotor_thrust_coefficient: Real,
    /// Rotor drag-torque coefficient $k_m$: reaction torque $= k_m\,\varpi^2$ (N·m·s²/rad²).
    pub rotor_drag_coefficient: Real,
    /// Largest thrust of one rotor (N).
    pub rotor_thrust_max: Real,
    /// First-order motor (thrust) time constant (s).
    pub motor_time_constant: Real,
    /// Least thrust along its cone axis the allocation may give it (N, ≥ 0; 0 = none): every
    /// allocator and the capability SOCPs keep $p_i^\top\Gamma_i \ge$ this, so that the quadrotor
    /// keeps a collective thrust at which its mixer has roll/pitch authority left (at a low
    /// collective two rotors reach zero and the thrust direction can no longer be turned: see
    /// docs/STUDIES.md, "Design optimiser, closed loop"). At most $4 f_{\max}\cos\phi_i$ (the
    /// thrust ball must hold the floor's whole circle).
    #[cfg_attr(feature = "serde", serde(default))]
    pub min_axial_thrust: Real,
}

impl QuadrotorParams {
    /// Drag torque per newton of thrust, $c_\tau = k_m / k_f$ (m).
    pub fn torque_per_thrust(&self) -> Real {
        self.rotor_drag_coefficient / self.rotor_thrust_coefficient
    }
    /// Largest total thrust $\lambda_{\max} = 4 f_{\max}$ (N).
    pub fn thrust_max(&self) -> Real {
        4.0 * self.rotor_thrust_max
    }
}

/// Where and how quadrotor `i` is held: the joint point and the joint cone (eq. 1).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Attachment {
    /// Joint point $r_i$ = the quadrotor's centre of mass, tool frame, relative to the tool's centre
    /// of mass (m).
    pub r: Vec3,
    /// Cone centre axis $p_i$, tool frame; normalised by validation (any non-zero length).
    pub p: Vec3,
    /// Cone half-angle $\phi_i$ (rad), in (0, π/2].
    pub phi: Real,
}

/// Everything that defines an SmQT system with `N` quadrotors. Validate it with [`SmqtModel::new`].
///
/// [`SmqtModel::new`]: super::SmqtModel::new
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ModelParams<const N: usize> {
    /// The tool (with the joints' tool-side parts).
    pub tool: RigidBody,
    /// The quadrotors.
    #[cfg_attr(feature = "serde", serde(with = "crate::model::serde_arrays"))]
    pub quadrotors: [QuadrotorParams; N],
    /// The attachments, one per quadrotor.
    #[cfg_attr(feature = "serde", serde(with = "crate::model::serde_arrays"))]
    pub attachments: [Attachment; N],
    /// Gravity $g$ along the world's D axis (m/s²).
    pub gravity: Real,
    /// Tool-tip offset $d$, tool frame, from the tool's centre of mass (m).
    pub tip: Vec3,
}
