//! The SmQT model: tool, quadrotors, attachments (joint points and joint cones), gravity and the
//! tool-tip offset; its validation; presets; and everything that depends only on geometry
//! (computed once in [`SmqtModel::new`], never per tick).
//!
//! Frames: attachment points $r_i$, cone axes $p_i$ and the tip offset $d$ are in the tool frame {T}
//! (N-E-D axes at the tool's centre of mass). Inertias are about each body's centre of mass, in its
//! own body frame.

use core::fmt;

use crate::check::{self, Bad};
use crate::effectiveness::Effectiveness;
use crate::math;
use crate::so3::skew;
use crate::{Mat3, Real, Vec3, Vec6, Wrench};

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
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ModelParams<const N: usize> {
    /// The tool (with the joints' tool-side parts).
    pub tool: RigidBody,
    /// The quadrotors.
    #[cfg_attr(feature = "serde", serde(with = "serde_arrays"))]
    pub quadrotors: [QuadrotorParams; N],
    /// The attachments, one per quadrotor.
    #[cfg_attr(feature = "serde", serde(with = "serde_arrays"))]
    pub attachments: [Attachment; N],
    /// Gravity $g$ along the world's D axis (m/s²).
    pub gravity: Real,
    /// Tool-tip offset $d$, tool frame, from the tool's centre of mass (m).
    pub tip: Vec3,
}

#[cfg(feature = "serde")]
pub(crate) mod serde_arrays {
    //! serde for `[T; N]` with a const generic `N` (serde derives only up to 32 and not generically).
    use serde::de::{Error, SeqAccess, Visitor};
    use serde::ser::SerializeTuple;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer, T: Serialize, const N: usize>(
        a: &[T; N],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(N)?;
        for x in a {
            t.serialize_element(x)?;
        }
        t.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>, T: Deserialize<'de> + Copy, const N: usize>(
        d: D,
    ) -> Result<[T; N], D::Error> {
        struct V<T, const N: usize>(core::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de> + Copy, const N: usize> Visitor<'de> for V<T, N> {
            type Value = [T; N];
            fn expecting(&self, f: &mut core::fmt::Formatter) -> core::fmt::Result {
                write!(f, "an array of length {N}")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; N], A::Error> {
                let mut out: [Option<T>; N] = [None; N];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = Some(
                        seq.next_element()?
                            .ok_or_else(|| A::Error::invalid_length(i, &self))?,
                    );
                }
                if seq.next_element::<T>()?.is_some() {
                    return Err(A::Error::invalid_length(N + 1, &self));
                }
                let mut arr = [out[0].ok_or_else(|| A::Error::invalid_length(0, &self))?; N];
                for (a, o) in arr.iter_mut().zip(out.iter()) {
                    *a = o.ok_or_else(|| A::Error::invalid_length(0, &self))?;
                }
                Ok(arr)
            }
        }
        if N == 0 {
            return Err(D::Error::custom(
                "an SmQT model needs at least two quadrotors",
            ));
        }
        d.deserialize_tuple(N, V::<T, N>(core::marker::PhantomData))
    }
}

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
                write!(f, "{field}: must be positive and finite (got {value})")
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
                "{field}: too large (got {value:e}): the model's weight, inertia products or moments overflow a 64-bit float"
            ),
            ModelError::ConeAngleOutOfRange { field, value } => write!(
                f,
                "{field}: cone half-angle must be in (0, pi/2] rad, i.e. (0, 90] deg (got {value} rad)"
            ),
            ModelError::ZeroConeAxis { field } => write!(f, "{field}: cone axis must be non-zero"),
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

/// A joint cone $(p_i, \phi_i)$ with its trigonometry cached.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cone {
    /// Unit axis $p_i$ (tool frame).
    pub axis: Vec3,
    /// Half-angle $\phi_i$ (rad).
    pub half_angle: Real,
    /// cos φ.
    pub cos: Real,
    /// sin φ.
    pub sin: Real,
}

impl Cone {
    fn new(axis: Vec3, half_angle: Real) -> Self {
        Self {
            axis,
            half_angle,
            cos: math::cos(half_angle),
            sin: math::sin(half_angle),
        }
    }
    /// Eq. (1) as a signed residual: $p^\top\Gamma - |\Gamma|\cos\phi$ (N); ≥ 0 inside the cone.
    pub fn residual(&self, gamma: &Vec3) -> Real {
        self.axis.dot(gamma) - gamma.norm() * self.cos
    }
    /// True when Γ satisfies eq. (1) up to `tol` (N).
    pub fn contains(&self, gamma: &Vec3, tol: Real) -> bool {
        self.residual(gamma) >= -tol
    }
    /// Angular margin $\phi - \angle(\Gamma, p)$ (rad): positive inside; φ for Γ = 0.
    pub fn margin(&self, gamma: &Vec3) -> Real {
        if gamma.norm() == 0.0 {
            return self.half_angle;
        }
        self.half_angle - crate::so3::angle_between_vectors(gamma, &self.axis)
    }
}

/// The actuation analysis of Prop. 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Actuation {
    /// rank of $B(r)$: 6 (fully actuated) or 5 (two quadrotors, or collinear attachments).
    pub rank: usize,
    /// For rank 5: the unit wrench direction $n$ with $n^\top B = 0$, i.e. the only wrench direction
    /// no thrusts can produce. With $u$ the unit direction of the joint line and $r_1$ a point on it,
    /// $n = [r_1\times u;\ u] / |[r_1\times u;\ u]|$, so $n^\top [F; M] \propto u^\top(M - r_1\times F)$
    /// is the moment about the joint line.
    pub missing_direction: Option<Vec6>,
    /// For rank 5: the joint line, as (a point on it, unit direction), tool frame.
    pub joint_line: Option<(Vec3, Vec3)>,
}

impl Actuation {
    /// rank B = 6.
    pub fn fully_actuated(&self) -> bool {
        self.rank == 6
    }
}

/// A validated SmQT model with the geometry-only quantities precomputed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmqtModel<const N: usize> {
    params: ModelParams<N>,
    cones: [Cone; N],
    /// $B(r)$ by blocks (eq. 4).
    effectiveness: Effectiveness<N>,
    /// $[m g e_3;\ g\,s\times e_3]$: the wrench that holds the level tool at rest (tool frame).
    hover_wrench: Wrench,
    mass_total: Real,
    /// Σ m_i r_i (kg·m), tool frame.
    first_moment: Vec3,
    /// J̄ = J₀ − Σ m_i S(r_i)² (kg·m²).
    inertia_bar: Mat3,
    thrust_max: [Real; N],
    actuation: Actuation,
    /// $(\bar J + S(s)^2/m)^{-1}$, $s = \sum m_i r_i$: inverse of the Schur complement of M (constant).
    schur_inv: Mat3,
}

fn check_positive(field: Field, value: Real) -> Result<(), ModelError> {
    check::positive(value).map_err(|bad| match bad {
        Bad::NonFinite => ModelError::NonFinite { field },
        Bad::NonPositive(value) => ModelError::NonPositive { field, value },
    })
}

/// An inertia $J$ (kg·m²) of a real body: finite, symmetric, positive definite, every principal
/// moment at most the sum of the other two, and $\det J$ finite.
///
/// The checks run on $S = \operatorname{sym}(J)/s$ with $s = \max|J_{kl}|$ (entries in [-1, 1]),
/// so that no minor overflows or underflows whatever the unit scale:
/// - positive definite: Sylvester's leading principal minors of $S$ > 1e-15;
/// - a body: $J = \tfrac12\operatorname{tr}(J) I - \Sigma$ with $\Sigma = \int \rho\,x x^\top$ the
///   second-moment matrix, which must be positive semidefinite; its eigenvalues are
///   $\tfrac12(J_l + J_m - J_k)$, so this is the triangle inequality on the principal moments, checked
///   (without eigenvalues) as: every principal minor of $\Sigma / s$ ≥ −1e-9 (a relative tolerance
///   that admits a flat plate, $J_z = J_x + J_y$, computed in floating point);
/// - size: $\det J = s^3 \det S$ finite. With the triangle inequality this bounds every moment to
///   about 1e102 kg·m², so that products of two moments (M, $\bar J$ and their inverses) stay finite.
fn check_inertia(field: Field, j: &Mat3) -> Result<(), ModelError> {
    if !math::all_finite(j) {
        return Err(ModelError::NonFinite { field });
    }
    let scale = j.abs().max();
    if scale <= 0.0 || (j - j.transpose()).abs().max() > 1e-9 * scale {
        return Err(ModelError::InertiaNotSpd { field });
    }
    let s = (j + j.transpose()) * (0.5 / scale);
    let m1 = s[(0, 0)];
    let m2 = s[(0, 0)] * s[(1, 1)] - s[(0, 1)] * s[(1, 0)];
    let m3 = s.determinant();
    if m1 <= 1e-15 || m2 <= 1e-15 || m3 <= 1e-15 {
        return Err(ModelError::InertiaNotSpd { field });
    }
    let sigma = Mat3::identity() * (0.5 * s.trace()) - s;
    let tol = -1e-9;
    let minor2 = |a: usize, b: usize| sigma[(a, a)] * sigma[(b, b)] - sigma[(a, b)] * sigma[(b, a)];
    if sigma[(0, 0)] < tol
        || sigma[(1, 1)] < tol
        || sigma[(2, 2)] < tol
        || minor2(0, 1) < tol
        || minor2(0, 2) < tol
        || minor2(1, 2) < tol
        || sigma.determinant() < tol
    {
        return Err(ModelError::InertiaNotPhysical { field });
    }
    if !(scale * scale * scale * m3).is_finite() {
        return Err(ModelError::TooLarge {
            field,
            value: scale,
        });
    }
    Ok(())
}

/// The weight $m g$ (N), the first moment $\sum m_i r_i$ (kg·m) and $\bar J$ (kg·m²) must be
/// finite: each input is finite, but a huge mass, gravity or attachment point overflows them.
/// The error names the largest contributor: for the weight, gravity when it exceeds the total
/// mass, else the largest mass; for the moments, the farthest attachment point.
fn check_derived<const N: usize>(
    params: &ModelParams<N>,
    weight: Real,
    first_moment: &Vec3,
    inertia_bar: &Mat3,
) -> Result<(), ModelError> {
    if !weight.is_finite() {
        let mut field = Field::ToolMass;
        let mut value = params.tool.mass;
        let mut total = params.tool.mass;
        for (i, q) in params.quadrotors.iter().enumerate() {
            total += q.mass;
            if q.mass > value {
                field = Field::QuadMass(i);
                value = q.mass;
            }
        }
        if params.gravity > total {
            field = Field::Gravity;
            value = params.gravity;
        }
        return Err(ModelError::TooLarge { field, value });
    }
    if !math::all_finite(first_moment) || !math::all_finite(inertia_bar) {
        let mut field = Field::AttachmentPoint(0);
        let mut value: Real = 0.0;
        for (i, a) in params.attachments.iter().enumerate() {
            if largest(&a.r) > value {
                field = Field::AttachmentPoint(i);
                value = largest(&a.r);
            }
        }
        return Err(ModelError::TooLarge { field, value });
    }
    Ok(())
}

/// The largest entry of `v` in magnitude.
fn largest(v: &Vec3) -> Real {
    v.abs().max()
}

fn check_finite_vec(field: Field, v: &Vec3) -> Result<(), ModelError> {
    if math::all_finite(v) {
        Ok(())
    } else {
        Err(ModelError::NonFinite { field })
    }
}

impl<const N: usize> SmqtModel<N> {
    /// Validates `params` and precomputes the geometry: cones, $B(r)$ (with $S(r_i)$), the total
    /// mass, $\bar J$, the hover wrench, thrust limits and the actuation analysis (Prop. 1).
    ///
    /// Errors name the offending field (see [`ModelError`]).
    pub fn new(params: ModelParams<N>) -> Result<Self, ModelError> {
        if N < 2 {
            return Err(ModelError::TooFewQuadrotors { n: N, needed: 2 });
        }
        check_positive(Field::ToolMass, params.tool.mass)?;
        check_inertia(Field::ToolInertia, &params.tool.inertia)?;
        if !params.gravity.is_finite() {
            return Err(ModelError::NonFinite {
                field: Field::Gravity,
            });
        }
        if params.gravity < 0.0 {
            return Err(ModelError::NonPositive {
                field: Field::Gravity,
                value: params.gravity,
            });
        }
        check_finite_vec(Field::Tip, &params.tip)?;
        let mut cones = [Cone::new(Vec3::z(), 0.5); N];
        let mut points = [Vec3::zeros(); N];
        let mut thrust_max = [0.0; N];
        let mut mass_total = params.tool.mass;
        let mut first_moment = Vec3::zeros();
        let mut inertia_bar = params.tool.inertia;
        for i in 0..N {
            let q = &params.quadrotors[i];
            check_positive(Field::QuadMass(i), q.mass)?;
            check_inertia(Field::QuadInertia(i), &q.inertia)?;
            check_positive(Field::ArmLength(i), q.arm_length)?;
            check_positive(Field::ThrustCoefficient(i), q.rotor_thrust_coefficient)?;
            check_positive(Field::DragCoefficient(i), q.rotor_drag_coefficient)?;
            check_positive(Field::RotorThrustMax(i), q.rotor_thrust_max)?;
            check_positive(Field::MotorTimeConstant(i), q.motor_time_constant)?;
            let a = &params.attachments[i];
            check_finite_vec(Field::AttachmentPoint(i), &a.r)?;
            check_finite_vec(Field::ConeAxis(i), &a.p)?;
            let pn = a.p.norm();
            if pn <= 1e-12 {
                return Err(ModelError::ZeroConeAxis {
                    field: Field::ConeAxis(i),
                });
            }
            if !a.phi.is_finite() {
                return Err(ModelError::NonFinite {
                    field: Field::ConeHalfAngle(i),
                });
            }
            if a.phi <= 0.0 || a.phi > core::f64::consts::FRAC_PI_2 {
                return Err(ModelError::ConeAngleOutOfRange {
                    field: Field::ConeHalfAngle(i),
                    value: a.phi,
                });
            }
            for j in 0..i {
                if (a.r - params.attachments[j].r).norm() < COINCIDENT_TOLERANCE {
                    return Err(ModelError::CoincidentAttachments { i: j, j: i });
                }
            }
            cones[i] = Cone::new(a.p / pn, a.phi);
            points[i] = a.r;
        }
        let effectiveness = Effectiveness::new(&points);
        for i in 0..N {
            let q = &params.quadrotors[i];
            let s_i = &effectiveness.skews()[i];
            thrust_max[i] = q.thrust_max();
            mass_total += q.mass;
            first_moment += points[i] * q.mass;
            inertia_bar -= s_i * s_i * q.mass;
        }
        let g = params.gravity;
        check_derived(&params, mass_total * g, &first_moment, &inertia_bar)?;
        let hover_wrench = Wrench::new(
            Vec3::z() * (mass_total * g),
            first_moment.cross(&Vec3::z()) * g,
        );
        let actuation = analyse_actuation(&params.attachments);
        let s = skew(&first_moment);
        // Schur complement of M's upper-left block: J̄ + S(s)²/m, the inertia about the system's
        // centre of mass (positive definite because J₀ is, see `dynamics`).
        let schur = inertia_bar + s * s / mass_total;
        let schur_inv = match schur.try_inverse() {
            Some(x) => x,
            None => {
                return Err(ModelError::InertiaNotSpd {
                    field: Field::ToolInertia,
                })
            }
        };
        Ok(Self {
            params,
            cones,
            effectiveness,
            hover_wrench,
            mass_total,
            first_moment,
            inertia_bar,
            thrust_max,
            actuation,
            schur_inv,
        })
    }

    /// The parameters this model was built from.
    pub fn params(&self) -> &ModelParams<N> {
        &self.params
    }
    /// The joint cones (unit axes).
    pub fn cones(&self) -> &[Cone; N] {
        &self.cones
    }
    /// The effectiveness matrix $B(r) = [I\cdots I;\ S(r_1)\cdots S(r_N)]$ of eq. (4), by blocks
    /// (built once here; every allocator reads it, see [`Effectiveness`]).
    pub fn effectiveness(&self) -> &Effectiveness<N> {
        &self.effectiveness
    }
    /// The level-hover wrench $[m g e_3;\ g\,s\times e_3]$ ($s = \sum_i m_i r_i$, tool frame, N and
    /// N·m): the wrench $B\Gamma$ that holds the level tool at rest ($U = G$ in eq. 4 with
    /// $R_0 = I$). Allocators start from it and fall back to its allocation.
    pub fn hover_wrench(&self) -> Wrench {
        self.hover_wrench
    }
    /// Attachment point $r_i$ (tool frame, m).
    pub fn r(&self, i: usize) -> Vec3 {
        self.params.attachments[i].r
    }
    /// Total mass $\sum_{i=0}^n m_i$ (kg).
    pub fn mass_total(&self) -> Real {
        self.mass_total
    }
    /// First moment of the quadrotor masses about the tool's centre of mass, $\sum_i m_i r_i$ (kg·m).
    pub fn first_moment(&self) -> Vec3 {
        self.first_moment
    }
    /// $\bar J = J_0 - \sum_i m_i S(r_i)^2$ (kg·m²): the lower-right block of M (eq. 4).
    pub fn inertia_bar(&self) -> Mat3 {
        self.inertia_bar
    }
    /// Gravity (m/s²).
    pub fn gravity(&self) -> Real {
        self.params.gravity
    }
    /// Tool-tip offset $d$ (tool frame, m).
    pub fn tip(&self) -> Vec3 {
        self.params.tip
    }
    /// Largest thrust $\lambda_{\max,i}$ of each quadrotor (N).
    pub fn thrust_max(&self) -> &[Real; N] {
        &self.thrust_max
    }
    /// Inverse of the (constant) Schur complement $\bar J + S(s)^2/m$ of M, $s=\sum_i m_i r_i$.
    pub fn schur_inverse(&self) -> &Mat3 {
        &self.schur_inv
    }
    /// Prop. 1: rank of B and the missing wrench direction.
    pub fn actuation(&self) -> &Actuation {
        &self.actuation
    }

    /// Wrench $B(r)\Gamma = [\sum_i\Gamma_i;\ \sum_i r_i\times\Gamma_i]$ (tool frame) produced by the
    /// thrusts (= [`Effectiveness::wrench_of`]).
    pub fn wrench_of(&self, gammas: &[Vec3; N]) -> Wrench {
        self.effectiveness.wrench_of(gammas)
    }
}

/// Prop. 1 by geometry: rank 6 iff some two difference vectors $r_j - r_1$, $r_k - r_1$ are not
/// parallel. Relative tolerance 1e-9 on the cross product (scaled by the squared spread).
fn analyse_actuation<const N: usize>(att: &[Attachment; N]) -> Actuation {
    let r1 = att[0].r;
    // the farthest point from r1 fixes the line direction
    // (the point itself, not its index: no bounds check, no counter overflow check)
    let mut far_r = r1;
    let mut far_d = 0.0;
    for a in att.iter().skip(1) {
        let d = (a.r - r1).norm();
        if d > far_d {
            far_d = d;
            far_r = a.r;
        }
    }
    let u = (far_r - r1) / far_d;
    let mut off_line: Real = 0.0;
    for a in att.iter().skip(1) {
        off_line = off_line.max((a.r - r1).cross(&u).norm());
    }
    if off_line > 1e-9 * far_d.max(1e-12) {
        return Actuation {
            rank: 6,
            missing_direction: None,
            joint_line: None,
        };
    }
    let m = r1.cross(&u);
    let n = Vec6::new(m.x, m.y, m.z, u.x, u.y, u.z);
    Actuation {
        rank: 5,
        missing_direction: Some(n / n.norm()),
        joint_line: Some((r1, u)),
    }
}

/// The AscTec Hummingbird of the paper's prototype (Sec. IV-A): 0.6 kg, 20 N total thrust.
///
/// Inertia and rotor coefficients are literature estimates for the Hummingbird (arm 0.17 m,
/// Ixx = Iyy ≈ 3.6e-3, Izz ≈ 7.2e-3 kg·m²; k_f = 6.1e-6 N·s²/rad² gives 5 N per rotor near
/// 900 rad/s; k_m/k_f = 0.016 m; 20 ms motors).
pub fn hummingbird() -> QuadrotorParams {
    QuadrotorParams {
        mass: 0.6,
        inertia: Mat3::from_diagonal(&Vec3::new(3.6e-3, 3.6e-3, 7.2e-3)),
        arm_length: 0.17,
        rotor_thrust_coefficient: 6.1e-6,
        rotor_drag_coefficient: 6.1e-6 * 0.016,
        rotor_thrust_max: 5.0,
        motor_time_constant: 0.02,
    }
}

impl ModelParams<2> {
    /// The paper's S2QT prototype (Sec. IV-A, Fig. 3): two Hummingbirds (0.6 kg, 20 N), tool and
    /// joints 0.34 kg, cones $p_i = e_3$, $\phi_i = 32°$.
    ///
    /// Chosen geometry (the paper gives no numbers): joints 0.70 m apart on the tool's N axis
    /// ($\bar r = 0.35$ m, enough for two 0.54 m rotor spans); the tool's centre of mass 5 cm *below*
    /// the joint line, so $r_{1,2} = (\mp 0.35, 0, -0.05)$ m, which makes the unactuated roll about the
    /// joint line gravity-stable as in the paper; the tip 0.75 m forward at the height of the centre
    /// of mass, $d = (0.75, 0, 0)$ m, i.e. 5 cm below the joint line (the prototype's tip is off the
    /// line too). Tool inertia of a 1 m rod: diag(0.002, 0.030, 0.030) kg·m².
    pub fn s2qt_prototype() -> Self {
        let phi = 32.0f64.to_radians();
        Self {
            tool: RigidBody {
                mass: 0.34,
                inertia: Mat3::from_diagonal(&Vec3::new(0.002, 0.030, 0.030)),
            },
            quadrotors: [hummingbird(); 2],
            attachments: [
                Attachment {
                    r: Vec3::new(-0.35, 0.0, -0.05),
                    p: Vec3::z(),
                    phi,
                },
                Attachment {
                    r: Vec3::new(0.35, 0.0, -0.05),
                    p: Vec3::z(),
                    phi,
                },
            ],
            gravity: STANDARD_GRAVITY,
            tip: Vec3::new(0.75, 0.0, 0.0),
        }
    }

    /// The S2QT of Theorem 1's assumptions, eq. (9): as [`Self::s2qt_prototype`] but with the joint
    /// line through the tool's centre of mass, $r_1 = -r_2 = -\bar r e_1$ ($\bar r = 0.35$ m), and the
    /// tip on that line, $d = \bar d e_1$ ($\bar d = 0.75$ m). Used where Theorem 1 must hold exactly.
    pub fn s2qt_ideal() -> Self {
        let mut p = Self::s2qt_prototype();
        p.attachments[0].r = Vec3::new(-0.35, 0.0, 0.0);
        p.attachments[1].r = Vec3::new(0.35, 0.0, 0.0);
        p.tip = Vec3::new(0.75, 0.0, 0.0);
        p
    }
}

impl ModelParams<3> {
    /// An S3QT like the paper's Fig. 1 / Fig. 7: three Hummingbirds at 120° on a circle of radius
    /// 0.45 m around the tool's centre of mass (quadrotor 1 forward, on the N axis), joints 5 cm
    /// above the centre of mass; tool 0.5 kg, diag(0.02, 0.02, 0.035) kg·m²; tip $d = (0.9, 0, 0)$ m.
    ///
    /// Each cone axis is tilted 30° outward from $e_3$ and has $\phi_i = 65°$, so a hovering
    /// quadrotor ($\Gamma_i \parallel e_3$) sits 35° from its cone boundary and the three cones
    /// together reach slightly past the horizontal: force closure (Prop. 2) holds, i.e. every wrench
    /// direction can be produced.
    pub fn s3qt() -> Self {
        let radius = 0.45;
        let tilt = 30.0f64.to_radians();
        let phi = 65.0f64.to_radians();
        let mk = |k: usize| {
            let th = (k as Real) * 2.0 * core::f64::consts::PI / 3.0;
            let (s, c) = (math::sin(th), math::cos(th));
            Attachment {
                r: Vec3::new(radius * c, radius * s, -0.05),
                p: Vec3::new(math::sin(tilt) * c, math::sin(tilt) * s, math::cos(tilt)),
                phi,
            }
        };
        Self {
            tool: RigidBody {
                mass: 0.5,
                inertia: Mat3::from_diagonal(&Vec3::new(0.02, 0.02, 0.035)),
            },
            quadrotors: [hummingbird(); 3],
            attachments: [mk(0), mk(1), mk(2)],
            gravity: STANDARD_GRAVITY,
            tip: Vec3::new(0.9, 0.0, 0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b_matrix<const N: usize>(m: &SmqtModel<N>) -> nalgebra::DMatrix<Real> {
        let b = m.effectiveness();
        nalgebra::DMatrix::from_fn(6, 3 * N, |row, col| b.entry(row, col))
    }

    /// Prop. 1 against an independent SVD of B.
    #[test]
    fn actuation_rank_matches_svd() {
        let s2 = SmqtModel::new(ModelParams::s2qt_prototype()).unwrap();
        let s3 = SmqtModel::new(ModelParams::s3qt()).unwrap();
        for (rank, b, missing) in [
            (
                s2.actuation().rank,
                b_matrix(&s2),
                s2.actuation().missing_direction,
            ),
            (
                s3.actuation().rank,
                b_matrix(&s3),
                s3.actuation().missing_direction,
            ),
        ] {
            let svd = b.clone().svd(true, false);
            let smax = svd.singular_values.max();
            let numeric = svd
                .singular_values
                .iter()
                .filter(|s| **s > 1e-9 * smax)
                .count();
            assert_eq!(rank, numeric);
            if let Some(n) = missing {
                let n = nalgebra::DVector::from_column_slice(n.as_slice());
                assert!((b.transpose() * &n).norm() < 1e-12);
            }
        }
        assert_eq!(s2.actuation().rank, 5);
        assert_eq!(s3.actuation().rank, 6);
        // the missing direction of the prototype is the moment about the joint line (the N axis
        // through z = -0.05): n ∝ [r1 × e1; e1] = [(0, -0.05, 0) ; (1, 0, 0)]
        let n = s2.actuation().missing_direction.unwrap();
        let expected = Vec6::new(0.0, -0.05, 0.0, 1.0, 0.0, 0.0).normalize();
        assert!((n - expected).norm() < 1e-12 || (n + expected).norm() < 1e-12);
    }

    /// Four collinear attachments: rank 5; perturb one off the line: rank 6.
    #[test]
    fn collinear_is_under_actuated() {
        let mut p = ModelParams::<3>::s3qt();
        p.attachments[0].r = Vec3::new(0.0, 0.0, 0.0);
        p.attachments[1].r = Vec3::new(0.3, 0.1, 0.0);
        p.attachments[2].r = Vec3::new(-0.6, -0.2, 0.0);
        let m = SmqtModel::new(p).unwrap();
        assert_eq!(m.actuation().rank, 5);
        let svd = b_matrix(&m).svd(false, false);
        assert!(svd.singular_values.min() < 1e-12);
        p.attachments[2].r.z = 1e-3;
        let m = SmqtModel::new(p).unwrap();
        assert_eq!(m.actuation().rank, 6);
        let svd = b_matrix(&m).svd(false, false);
        assert!(svd.singular_values.min() > 1e-6);
    }

    /// Inertias that are SPD but of no body (a principal moment above the sum of the other two),
    /// and finite ones too large for the model's products, are refused as such; the flat-plate
    /// limit (the Hummingbird, J_z = J_x + J_y) and a rotated full matrix of a box are accepted.
    #[test]
    fn inertia_triangle_inequality_and_size() {
        let mut p = ModelParams::<3>::s3qt();
        p.tool.inertia = Mat3::from_diagonal(&Vec3::new(1.0, 0.1, 0.1));
        assert_eq!(
            SmqtModel::new(p).unwrap_err(),
            ModelError::InertiaNotPhysical {
                field: Field::ToolInertia
            }
        );
        // the same body rotated: a full matrix with the same eigenvalues
        let r = crate::Rot3::from_euler_angles(0.3, -0.7, 1.1);
        let bad =
            r.matrix() * Mat3::from_diagonal(&Vec3::new(1.0, 0.1, 0.1)) * r.matrix().transpose();
        p.tool.inertia = bad;
        assert!(matches!(
            SmqtModel::new(p),
            Err(ModelError::InertiaNotPhysical { .. })
        ));
        // a box a × b × c: J = m/12 diag(b²+c², a²+c², a²+b²), rotated: a body
        let (a, b, c) = (0.9_f64, 0.1_f64, 0.05_f64);
        let j = Mat3::from_diagonal(&Vec3::new(b * b + c * c, a * a + c * c, a * a + b * b))
            * (0.4 / 12.0);
        p.tool.inertia = r.matrix() * j * r.matrix().transpose();
        assert!(SmqtModel::new(p).is_ok());
        // flat plate limit
        p.tool.inertia = Mat3::from_diagonal(&Vec3::new(3.6e-3, 3.6e-3, 7.2e-3));
        assert!(SmqtModel::new(p).is_ok());
        // 1e308: finite and SPD, but det J overflows
        p.tool.inertia = Mat3::identity() * 1e308;
        assert_eq!(
            SmqtModel::new(p).unwrap_err(),
            ModelError::TooLarge {
                field: Field::ToolInertia,
                value: 1e308
            }
        );
        let msg = SmqtModel::new(p).unwrap_err().to_string();
        assert!(!msg.contains("positive definite"), "{msg}");
        // a tiny (but SPD and physical) inertia stays valid: the checks are scale-free
        p.tool.inertia = Mat3::from_diagonal(&Vec3::new(1.0, 2.0, 2.5)) * 1e-200;
        assert!(SmqtModel::new(p).is_ok());
    }

    /// A finite mass or gravity whose weight overflows, and an attachment point whose moments
    /// overflow, are `TooLarge` at the contributing field.
    #[test]
    fn overflowing_masses_gravity_and_points_are_too_large() {
        let mut p = ModelParams::<3>::s3qt();
        p.tool.mass = 1e308;
        assert_eq!(
            SmqtModel::new(p).unwrap_err(),
            ModelError::TooLarge {
                field: Field::ToolMass,
                value: 1e308
            }
        );
        let mut p = ModelParams::<3>::s3qt();
        p.quadrotors[1].mass = 1e308;
        assert!(matches!(
            SmqtModel::new(p),
            Err(ModelError::TooLarge {
                field: Field::QuadMass(1),
                ..
            })
        ));
        let mut p = ModelParams::<3>::s3qt();
        p.gravity = 1e308;
        assert!(matches!(
            SmqtModel::new(p),
            Err(ModelError::TooLarge {
                field: Field::Gravity,
                ..
            })
        ));
        let mut p = ModelParams::<3>::s3qt();
        p.attachments[2].r = Vec3::new(1e200, 0.0, 0.0);
        assert!(matches!(
            SmqtModel::new(p),
            Err(ModelError::TooLarge {
                field: Field::AttachmentPoint(2),
                ..
            })
        ));
    }

    #[test]
    fn validation_names_each_field() {
        let base = ModelParams::<2>::s2qt_prototype();
        type Case = (fn(&mut ModelParams<2>), &'static str);
        let cases: [Case; 14] = [
            (|p| p.tool.mass = -1.0, "tool.mass"),
            (|p| p.tool.mass = Real::NAN, "tool.mass"),
            (|p| p.tool.inertia[(0, 1)] = 0.1, "tool.inertia"),
            (|p| p.tool.inertia[(2, 2)] = -0.1, "tool.inertia"),
            (|p| p.quadrotors[1].mass = 0.0, "quadrotors[1].mass"),
            (
                |p| p.quadrotors[0].inertia = Mat3::zeros(),
                "quadrotors[0].inertia",
            ),
            (
                |p| p.quadrotors[1].arm_length = Real::INFINITY,
                "quadrotors[1].arm_length",
            ),
            (
                |p| p.quadrotors[0].rotor_thrust_max = 0.0,
                "quadrotors[0].rotor_thrust_max",
            ),
            (
                |p| p.quadrotors[0].motor_time_constant = -0.01,
                "quadrotors[0].motor_time_constant",
            ),
            (|p| p.attachments[1].phi = 0.0, "attachments[1].phi"),
            (|p| p.attachments[0].phi = 1.6, "attachments[0].phi"),
            (|p| p.attachments[1].p = Vec3::zeros(), "attachments[1].p"),
            (
                |p| p.attachments[1].r = p.attachments[0].r,
                "attachments[0].r",
            ),
            (|p| p.gravity = Real::NAN, "gravity"),
        ];
        for (mutate, field) in cases {
            let mut p = base;
            mutate(&mut p);
            let err = SmqtModel::new(p).unwrap_err();
            let text = format!("{err}");
            assert!(text.starts_with(field), "{text} should name {field}");
        }
        assert!(SmqtModel::new(base).is_ok());
        // φ = π/2 (a half-space) is allowed
        let mut p = base;
        p.attachments[0].phi = core::f64::consts::FRAC_PI_2;
        assert!(SmqtModel::new(p).is_ok());
    }

    #[test]
    fn too_few_quadrotors() {
        let p1 = ModelParams::<1> {
            tool: ModelParams::<2>::s2qt_prototype().tool,
            quadrotors: [hummingbird()],
            attachments: [ModelParams::<2>::s2qt_prototype().attachments[0]],
            gravity: 9.81,
            tip: Vec3::zeros(),
        };
        assert_eq!(
            SmqtModel::new(p1).unwrap_err(),
            ModelError::TooFewQuadrotors { n: 1, needed: 2 }
        );
    }
}
