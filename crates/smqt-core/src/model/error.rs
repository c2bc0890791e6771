//! Why a model is invalid: [`ModelError`], and [`Field`], the path of the parameter it is about.

use core::fmt;

use crate::Real;

/// Which parameter a [`ModelError`] is about. `usize` fields are the quadrotor/attachment index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// `tool.mass`
    ToolMass,
    /// `tool.inertia`
    ToolInertia,
    /// `quadrotors[i].mass`
    QuadMass(usize),
    /// `quadrotors[i].inertia`
    QuadInertia(usize),
    /// `quadrotors[i].arm_length`
    ArmLength(usize),
    /// `quadrotors[i].rotor_thrust_coefficient`
    ThrustCoefficient(usize),
    /// `quadrotors[i].rotor_drag_coefficient`
    DragCoefficient(usize),
    /// `quadrotors[i].rotor_thrust_max`
    RotorThrustMax(usize),
    /// `quadrotors[i].motor_time_constant`
    MotorTimeConstant(usize),
    /// `quadrotors[i].min_axial_thrust`
    MinAxialThrust(usize),
    /// `attachments[i].r`
    AttachmentPoint(usize),
    /// `attachments[i].p`
    ConeAxis(usize),
    /// `attachments[i].phi`
    ConeHalfAngle(usize),
    /// `gravity`
    Gravity,
    /// `tip`
    Tip,
    /// the number of quadrotors
    QuadrotorCount,
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Field::ToolMass => write!(f, "tool.mass"),
            Field::ToolInertia => write!(f, "tool.inertia"),
            Field::QuadMass(i) => write!(f, "quadrotors[{i}].mass"),
            Field::QuadInertia(i) => write!(f, "quadrotors[{i}].inertia"),
            Field::ArmLength(i) => write!(f, "quadrotors[{i}].arm_length"),
            Field::ThrustCoefficient(i) => write!(f, "quadrotors[{i}].rotor_thrust_coefficient"),
            Field::DragCoefficient(i) => write!(f, "quadrotors[{i}].rotor_drag_coefficient"),
            Field::RotorThrustMax(i) => write!(f, "quadrotors[{i}].rotor_thrust_max"),
            Field::MotorTimeConstant(i) => write!(f, "quadrotors[{i}].motor_time_constant"),
            Field::MinAxialThrust(i) => write!(f, "quadrotors[{i}].min_axial_thrust"),
            Field::AttachmentPoint(i) => write!(f, "attachments[{i}].r"),
            Field::ConeAxis(i) => write!(f, "attachments[{i}].p"),
            Field::ConeHalfAngle(i) => write!(f, "attachments[{i}].phi"),
            Field::Gravity => write!(f, "gravity"),
            Field::Tip => write!(f, "tip"),
            Field::QuadrotorCount => write!(f, "quadrotors"),
        }
    }
}

/// Why a model is invalid. Small, `Copy`, allocation-free; `Display` names the field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ModelError {
    /// The value must be finite and > 0.
    NonPositive {
        /// the parameter
        field: Field,
        /// the offending value
        value: Real,
    },
    /// The value (or some component) is NaN or infinite.
    NonFinite {
        /// the parameter
        field: Field,
    },
    /// The inertia matrix is not symmetric positive definite.
    InertiaNotSpd {
        /// the parameter
        field: Field,
    },
    /// The inertia matrix is symmetric positive definite but no body has it: a principal moment
    /// exceeds the sum of the other two (the triangle inequality $J_k \le J_l + J_m$).
    InertiaNotPhysical {
        /// the parameter
        field: Field,
    },
    /// The value is finite but so large that the model's derived quantities overflow `f64`
    /// (the weight $m g$, the product of an inertia's principal moments $\det J$, $\bar J$).
    TooLarge {
        /// the parameter
        field: Field,
        /// the offending value (for a matrix or vector: its largest entry in magnitude)
        value: Real,
    },
    /// A cone half-angle outside (0, π/2].
    ConeAngleOutOfRange {
        /// the parameter
        field: Field,
        /// the offending value (rad)
        value: Real,
    },
    /// A least axial thrust below 0 or above $4 f_{\max}\cos\phi_i$ (the largest the thrust ball
    /// holds on the whole cone).
    MinAxialThrustOutOfRange {
        /// the parameter
        field: Field,
        /// the offending value (N)
        value: Real,
        /// the largest accepted (N)
        max: Real,
    },
    /// A zero cone axis.
    ZeroConeAxis {
        /// the parameter
        field: Field,
    },
    /// Two attachment points closer than [`COINCIDENT_TOLERANCE`].
    CoincidentAttachments {
        /// first index
        i: usize,
        /// second index
        j: usize,
    },
    /// Fewer than two quadrotors (or fewer than the controller needs).
    TooFewQuadrotors {
        /// how many there are
        n: usize,
        /// how many are needed
        needed: usize,
    },
    /// The controller needs a fully actuated model (three non-collinear attachments, Prop. 1).
    NotFullyActuated,
    /// The controller needs two attachments (S2QT).
    NotS2qt,
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ModelError::NonPositive { field, value } => {
                write!(f, "{field}: must be positive and finite (got {})", crate::shown::Num(value))
            }
            ModelError::NonFinite { field } => write!(f, "{field}: must be finite (got NaN or inf)"),
            ModelError::InertiaNotSpd { field } => {
                write!(f, "{field}: must be a symmetric positive definite 3x3 matrix")
            }
            ModelError::InertiaNotPhysical { field } => write!(
                f,
                "{field}: not the inertia of a body: a principal moment exceeds the sum of the other two (triangle inequality)"
            ),
            ModelError::TooLarge { field, value } => write!(
                f,
                "{field}: too large (got {}): the model's weight, inertia products or moments overflow a 64-bit float",
                crate::shown::Num(value)
            ),
            ModelError::ConeAngleOutOfRange { field, value } => write!(
                f,
                "{field}: cone half-angle must be in (0, pi/2] rad, i.e. (0, 90] deg (got {} rad)",
                crate::shown::Num(value)
            ),
            ModelError::ZeroConeAxis { field } => write!(f, "{field}: cone axis must be non-zero"),
            ModelError::MinAxialThrustOutOfRange { field, value, max } => write!(
                f,
                "{field}: must be from 0 to {} N (4 × rotor_thrust_max × cos φ: the thrust ball must \
                 hold the floor's whole circle), not {}",
                crate::shown::Num(max),
                crate::shown::Num(value)
            ),
            ModelError::CoincidentAttachments { i, j } => write!(
                f,
                "attachments[{i}].r and attachments[{j}].r coincide (closer than {COINCIDENT_TOLERANCE} m)"
            ),
            ModelError::TooFewQuadrotors { n, needed } => {
                write!(f, "quadrotors: {n} given, at least {needed} needed")
            }
            ModelError::NotFullyActuated => write!(
                f,
                "attachments: the model is under-actuated (rank B = 5); this needs three non-collinear attachment points"
            ),
            ModelError::NotS2qt => write!(f, "quadrotors: the S2QT controller needs exactly two"),
        }
    }
}

impl core::error::Error for ModelError {}

/// Two attachment points closer than this (m) are rejected as coincident.
pub const COINCIDENT_TOLERANCE: Real = 1e-6;
