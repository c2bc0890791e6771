//! The SmQT model: tool, quadrotors, attachments (joint points and joint cones), gravity and the
//! tool-tip offset; its validation; presets; and everything that depends only on geometry
//! (computed once in [`SmqtModel::new`], never per tick).
//!
//! Frames: attachment points $r_i$, cone axes $p_i$ and the tip offset $d$ are in the tool frame {T}
//! (N-E-D axes at the tool's centre of mass). Inertias are about each body's centre of mass, in its
//! own body frame.

mod actuation;
mod cone;
mod error;
mod params;
mod presets;
#[cfg(feature = "serde")]
pub(crate) mod serde_arrays;
mod validate;

pub use actuation::Actuation;
pub use cone::Cone;
pub use error::{Field, ModelError, COINCIDENT_TOLERANCE};
pub use params::{Attachment, ModelParams, QuadrotorParams, RigidBody, STANDARD_GRAVITY};
pub use presets::hummingbird;

use crate::effectiveness::Effectiveness;
use crate::so3::skew;
use crate::{Mat3, Real, Vec3, Wrench};

use actuation::analyse_actuation;
use validate::{check_derived, check_finite_vec, check_inertia, check_positive};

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
            let floor_max = q.thrust_max() * cones[i].cos;
            let floor = q.min_axial_thrust;
            if !(floor >= 0.0 && floor <= floor_max) {
                return Err(ModelError::MinAxialThrustOutOfRange {
                    field: Field::MinAxialThrust(i),
                    value: floor,
                    max: floor_max,
                });
            }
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
    /// Per quadrotor the least axial thrust $p_i^\top\Gamma_i$ the allocation keeps (N; 0 = none).
    pub fn min_axial_thrust(&self) -> [Real; N] {
        core::array::from_fn(|i| self.params.quadrotors[i].min_axial_thrust)
    }
    /// Whether any quadrotor has a least axial thrust.
    pub fn has_axial_floor(&self) -> bool {
        self.params
            .quadrotors
            .iter()
            .any(|q| q.min_axial_thrust > 0.0)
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
