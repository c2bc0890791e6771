//! Tool controllers: the desired wrench $[F_d; M_d]$ (tool frame) from the tool's state and a
//! tool-tip reference, by the Lyapunov designs of Theorem 1 (S2QT, under-actuated) and Theorem 2
//! (S3QT and any fully actuated $N \ge 3$).
//!
//! Both are pure functions of (model, gains, state, reference, optional measured tip force) and
//! return the wrench together with [`Diagnostics`] (errors and the Lyapunov value V).

mod law;
pub mod s2qt;
pub mod s3qt;

pub use s2qt::S2qtController;
pub use s3qt::S3qtController;

use crate::{ExternalWrench, ModelError, Real, Rot3, SmqtModel, ToolState, Vec3, Wrench};

/// Gains of the tool laws (Theorems 1 and 2). Immutable parameters; validated by the controllers.
///
/// The Lyapunov function is $V = \tfrac{k_e}{2}|e_y|^2 + \tfrac12 s^\top M s + k_R\Psi$ and its
/// derivative $\dot V = -k_e k_y|e_y|^2 - k_x|\dot e_x|^2 - k_\omega|e_\omega|^2$ (see `law`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Gains {
    /// $k_e$: tip stiffness of the position error in V (N/m); the paper has 1.
    pub k_e: Real,
    /// $k_y$: tip position → desired velocity gain, eq. (11) (1/s).
    pub k_y: Real,
    /// $k_x$: velocity-error damping (N·s/m).
    pub k_x: Real,
    /// $k_\omega$: angular-velocity damping (N·m·s/rad).
    pub k_omega: Real,
    /// $k_R$: attitude stiffness (N·m).
    pub k_r: Real,
}

impl Gains {
    /// Checks that every gain is finite and > 0; the error names the gain.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, v) in [
            ("k_e", self.k_e),
            ("k_y", self.k_y),
            ("k_x", self.k_x),
            ("k_omega", self.k_omega),
            ("k_r", self.k_r),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::Gain { name, value: v });
            }
        }
        Ok(())
    }
}

/// Why a controller could not be built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConfigError {
    /// The model does not suit the controller.
    Model(ModelError),
    /// A gain is not finite and positive.
    Gain {
        /// `k_e`, `k_y`, `k_x`, `k_omega` or `k_r`
        name: &'static str,
        /// the offending value
        value: Real,
    },
    /// The S2QT roll damping gain is negative or not finite.
    RollDamping(Real),
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ConfigError::Model(e) => write!(f, "{e}"),
            ConfigError::Gain { name, value } => {
                write!(f, "gains.{name}: must be positive and finite (got {value})")
            }
            ConfigError::RollDamping(v) => {
                write!(f, "roll_damping: must be finite and >= 0 (got {v})")
            }
        }
    }
}

impl core::error::Error for ConfigError {}

impl From<ModelError> for ConfigError {
    fn from(e: ModelError) -> Self {
        ConfigError::Model(e)
    }
}

/// A tool controller: the desired wrench from state and reference (one call, no hidden order).
pub trait ToolController<const N: usize> {
    /// The model the controller was built for.
    fn model(&self) -> &SmqtModel<N>;
    /// The desired wrench $[F_d; M_d]$ (tool frame) and diagnostics. `tip_force_world` is the
    /// measured external force at the tool tip (world, N), compensated when given; `None` leaves
    /// external forces to the impedance of the law (compliance $1/(k_e + k_x k_y)$ m/N at rest).
    fn update(
        &self,
        state: &ToolState,
        reference: &ToolReference,
        tip_force_world: Option<Vec3>,
    ) -> Result<(Wrench, Diagnostics), ControlError> {
        self.update_compensated(state, reference, tip_force_world, None)
    }
    /// [`Self::update`] with an estimated external wrench at the centre of mass (force world,
    /// torque tool frame; `crate::robust`) compensated as the law compensates a measured one:
    /// $F_d \mathrel{+}= R_0^\top\hat f_e$, $M_d \mathrel{+}= \hat\tau_e$. `None` is exactly `update`.
    fn update_compensated(
        &self,
        state: &ToolState,
        reference: &ToolReference,
        tip_force_world: Option<Vec3>,
        estimate: Option<&ExternalWrench>,
    ) -> Result<(Wrench, Diagnostics), ControlError>;
}

/// A tool-tip reference at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ToolReference {
    /// $y_d$: desired tool-tip position, world (m).
    pub tip_position: Vec3,
    /// $\dot y_d$, world (m/s).
    pub tip_velocity: Vec3,
    /// $\ddot y_d$, world (m/s²).
    pub tip_acceleration: Vec3,
    /// $R_d$: desired tool attitude (tool → world); used by the fully actuated controller.
    pub attitude: Rot3,
    /// $\omega_d$: desired angular velocity, in the desired tool frame (rad/s): $\dot R_d = R_d S(\omega_d)$.
    pub omega: Vec3,
    /// $\dot\omega_d$, desired tool frame (rad/s²).
    pub omega_dot: Vec3,
    /// $\gamma_d \in S^2$: desired pointing direction of the tool's joint line (world, unit);
    /// used by the S2QT controller. Normally $R_d$'s first column.
    pub pointing: Vec3,
}

impl ToolReference {
    /// Hold the tip at `tip_position` with attitude `attitude` (pointing = its N axis).
    pub fn hold(tip_position: Vec3, attitude: Rot3) -> Self {
        Self {
            tip_position,
            tip_velocity: Vec3::zeros(),
            tip_acceleration: Vec3::zeros(),
            attitude,
            omega: Vec3::zeros(),
            omega_dot: Vec3::zeros(),
            pointing: attitude * Vec3::x(),
        }
    }
    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        use crate::math::all_finite;
        all_finite(&self.tip_position)
            && all_finite(&self.tip_velocity)
            && all_finite(&self.tip_acceleration)
            && all_finite(self.attitude.matrix())
            && all_finite(&self.omega)
            && all_finite(&self.omega_dot)
            && all_finite(&self.pointing)
    }
}

/// What a controller reports with each wrench.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Diagnostics {
    /// $e_y = y - y_d$: tool-tip position error, world (m).
    pub tip_error: Vec3,
    /// $\dot e_x = \dot x_0 - \dot x_d$: velocity error of the centre of mass, world (m/s).
    pub velocity_error: Vec3,
    /// Attitude error: $\tfrac12(R_d^\top R_0 - R_0^\top R_d)^\vee$ (S3QT) or $e_1\times R_0^\top\gamma_d$
    /// (S2QT), tool frame (dimensionless).
    pub attitude_error: Vec3,
    /// Attitude error angle (rad): of $R_d^\top R_0$ (S3QT) or between $R_0 e_1$ and $\gamma_d$ (S2QT).
    pub attitude_error_angle: Real,
    /// Angular-velocity error $\omega_0 - R_0^\top R_d\omega_d$, tool frame (rad/s).
    pub omega_error: Vec3,
    /// The Lyapunov value V of the law (J-like units, see each controller).
    pub lyapunov: Real,
    /// The wrench component along the missing direction that was removed (S2QT; 0 otherwise).
    pub unactuated_removed: Real,
}

/// Why a controller gave no wrench. The caller holds its last command or hovers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControlError {
    /// The state has a NaN or infinite component.
    NonFiniteState,
    /// The reference has a NaN or infinite component.
    NonFiniteReference,
    /// The measured tip force has a NaN or infinite component.
    NonFiniteForce,
    /// Finite inputs gave a non-finite wrench (values too large).
    Overflow,
}

impl core::fmt::Display for ControlError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ControlError::NonFiniteState => write!(f, "tool state is not finite"),
            ControlError::NonFiniteReference => write!(f, "reference is not finite"),
            ControlError::NonFiniteForce => write!(f, "measured tip force is not finite"),
            ControlError::Overflow => write!(f, "controller output overflowed (inputs too large)"),
        }
    }
}

impl core::error::Error for ControlError {}
