//! The checks of [`SmqtModel::new`](super::SmqtModel::new) on the parameters (mass properties,
//! inertias, overflow of derived quantities), each naming the offending [`Field`].

use super::{Field, ModelError, ModelParams};
use crate::check::{self, Bad};
use crate::math;
use crate::{Mat3, Real, Vec3};

pub(super) fn check_positive(field: Field, value: Real) -> Result<(), ModelError> {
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
pub(super) fn check_inertia(field: Field, j: &Mat3) -> Result<(), ModelError> {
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
pub(super) fn check_derived<const N: usize>(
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

pub(super) fn check_finite_vec(field: Field, v: &Vec3) -> Result<(), ModelError> {
    if math::all_finite(v) {
        Ok(())
    } else {
        Err(ModelError::NonFinite { field })
    }
}

#[cfg(test)]
mod tests {
    use crate::model::{hummingbird, Field, ModelError, ModelParams, SmqtModel};
    use crate::{Mat3, Real, Vec3};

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
        let cases: [Case; 17] = [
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
            (
                |p| p.quadrotors[1].min_axial_thrust = -0.5,
                "quadrotors[1].min_axial_thrust",
            ),
            (
                // above 4 f_max cos φ (20 N × cos 65° ≈ 8.5 N for the presets)
                |p| p.quadrotors[0].min_axial_thrust = 20.0,
                "quadrotors[0].min_axial_thrust",
            ),
            (
                |p| p.quadrotors[0].min_axial_thrust = Real::NAN,
                "quadrotors[0].min_axial_thrust",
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
