//! SO(3) helpers: the hat map $S(\cdot)$, its inverse $(\cdot)^\vee$, the exponential and logarithm,
//! the geometric attitude errors used by the controllers, and the projection of a caller's nearly
//! orthonormal matrix onto SO(3) ([`nearest_rotation`]).
//!
//! Rotations are body→world; angular velocities are in the body frame, so the kinematics are
//! $\dot R = R\,S(\omega)$ and one step of length `dt` is $R \exp(S(\omega)\,dt)$.

use crate::math;
use crate::{Mat3, Real, Rot3, Vec3};

/// Below this angle (rad) the exponential and logarithm use their Taylor series.
///
/// At θ = 1e-6 the truncated terms are O(θ⁴) ≈ 1e-24, far below f64 resolution.
pub const SMALL_ANGLE: Real = 1e-6;

/// Hat map: $S(v)$ with $S(v)\,u = v\times u$ (skew-symmetric).
#[inline]
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Vee map: the inverse of [`skew`] on the skew-symmetric part, $(A)^\vee = \tfrac12(A - A^\top)^\vee$
/// for a general $A$ (exact inverse for skew $A$).
#[inline]
pub fn vee(a: &Mat3) -> Vec3 {
    Vec3::new(
        0.5 * (a[(2, 1)] - a[(1, 2)]),
        0.5 * (a[(0, 2)] - a[(2, 0)]),
        0.5 * (a[(1, 0)] - a[(0, 1)]),
    )
}

/// Exponential map $\exp(S(\theta))$ by Rodrigues' formula, with a series below [`SMALL_ANGLE`].
pub fn exp(theta: &Vec3) -> Rot3 {
    let angle = theta.norm();
    let k = skew(theta);
    let (a, b) = if angle < SMALL_ANGLE {
        // sin θ/θ ≈ 1 − θ²/6, (1 − cos θ)/θ² ≈ 1/2 − θ²/24
        (1.0 - angle * angle / 6.0, 0.5 - angle * angle / 24.0)
    } else {
        (
            math::sin(angle) / angle,
            (1.0 - math::cos(angle)) / (angle * angle),
        )
    };
    Rot3::from_matrix_unchecked(Mat3::identity() + k * a + k * k * b)
}

/// Logarithm map: the rotation vector θ (|θ| ≤ π) with `exp(θ) = r`.
///
/// Near θ = π the axis is taken from the symmetric part of R (the antisymmetric part vanishes there).
pub fn log(r: &Rot3) -> Vec3 {
    let m = r.matrix();
    let cos_angle = ((m.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let angle = math::acos(cos_angle);
    let w = vee(m) * 2.0; // = 2 sin θ · axis
    if angle < SMALL_ANGLE {
        // θ/(2 sin θ) ≈ 1/2 + θ²/12
        return w * (0.5 + angle * angle / 12.0);
    }
    if angle < core::f64::consts::PI - 1e-4 {
        return w * (angle / (2.0 * math::sin(angle)));
    }
    // θ ≈ π: the symmetric part of R is cos θ I + (1 − cos θ) a aᵀ ≈ 2 a aᵀ − I, so
    // b = (sym R + I)/2 = (1 + cos θ)/2 I + (1 − cos θ)/2 a aᵀ has a's direction in its columns to
    // O((π − θ)²). (The antisymmetric part, sin θ S(a), must be left out: it would tilt the axis
    // by O(π − θ).) Take the largest diagonal entry for the axis, fix the sign with w.
    let b = ((m + m.transpose()) * 0.5 + Mat3::identity()) * 0.5;
    let (mut i, mut best) = (0usize, b[(0, 0)]);
    for j in 1..3 {
        if b[(j, j)] > best {
            best = b[(j, j)];
            i = j;
        }
    }
    let mut axis = b.column(i).into_owned() / math::sqrt(best.max(Real::MIN_POSITIVE));
    let n = axis.norm();
    if n > 0.0 {
        axis /= n;
    }
    if axis.dot(&w) < 0.0 {
        axis = -axis;
    }
    axis * angle
}

/// Pulls a nearly orthonormal $R$ (error $\varepsilon = |R^\top R - I|$) back to SO(3) with one
/// step of the Newton iteration of the polar decomposition, $R \leftarrow \tfrac12 R\,(3I - R^\top R)$:
/// the error becomes $O(\varepsilon^2)$, so round-off drift ($\varepsilon \sim 10^{-15}$) is removed
/// in one step. Unlike nalgebra's `renormalize` (an iterative polar decomposition) it is a fixed
/// 54 multiply-adds; it is meant for products of rotations, not for arbitrary matrices.
pub fn reorthonormalize(r: &Rot3) -> Rot3 {
    let m = r.matrix();
    let e = Mat3::identity() * 3.0 - m.transpose() * m;
    Rot3::from_matrix_unchecked(m * e * 0.5)
}

/// Largest entry of $|M^\top M - I|$ that [`nearest_rotation`] accepts as a rotation matrix. Loose
/// enough for matrices printed with 7 significant digits or computed in single precision, tight
/// enough that the projection moves an accepted matrix by at most about that much.
pub const ORTHONORMAL_TOL: Real = 1e-6;

/// Orthonormality reached by [`nearest_rotation`]: $|R^\top R - I| \le$ this (18 ulps of 1: the
/// round-off of a rotation built in floating point, e.g. $2uu^\top - I$, reaches 1e-15), and a
/// matrix already this orthonormal is returned unchanged.
pub const ORTHONORMAL_ROUND_OFF: Real = 4e-15;

/// Why [`nearest_rotation`] does not accept a matrix as a rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NotRotation {
    /// $\max|M^\top M - I|$.
    pub orthonormality_error: Real,
    /// $\det M$.
    pub determinant: Real,
}

/// $\max_{jk} |X^\top X - I|_{jk}$.
pub fn orthonormality_error(x: &Mat3) -> Real {
    (x.transpose() * x - Mat3::identity()).abs().max()
}

/// The rotation for a finite matrix $M$ given by a caller (e.g. through the Python bindings),
/// checked against a tolerance, then projected onto SO(3) exactly to round-off; or why it is not
/// one.
///
/// $M$ is accepted when $\max_{jk}|M^\top M - I|_{jk} \le$ [`ORTHONORMAL_TOL`] and $\det M > 0$;
/// it is then replaced by its orthogonal polar factor $R = M (M^\top M)^{-1/2}$ (the rotation
/// nearest to $M$ in the Frobenius norm), computed by the Newton–Schulz iteration
/// $X \leftarrow \tfrac12 X (3I - X^\top X)$ started **from $M$** ([`reorthonormalize`] is one
/// such step). With $\varepsilon_k = |X_k^\top X_k - I|$ the error becomes
/// $\varepsilon_{k+1} \approx \tfrac34\varepsilon_k^2$, so from the tolerance $10^{-6}$ three steps
/// reach round-off; the iteration does not depend on the rotation angle (180° included). A matrix
/// already orthonormal to round-off ($\varepsilon \le$ [`ORTHONORMAL_ROUND_OFF`]) is used
/// unchanged, bit for bit.
///
/// Not nalgebra's `Rotation3::from_matrix_eps(&m, 1e-12, 20, identity)`: it iterates towards $M$
/// *from the identity* and stops after 20 steps, so for large rotations it has not converged, and
/// it changes an exactly orthonormal input by up to 1e-6 (`tests/rotation_projection.rs`).
///
/// No allocation; at most 8 Newton–Schulz steps.
pub fn nearest_rotation(m: &Mat3) -> Result<Rot3, NotRotation> {
    let err = orthonormality_error(m);
    let det = m.determinant();
    if !(err <= ORTHONORMAL_TOL && det > 0.0) {
        return Err(NotRotation {
            orthonormality_error: err,
            determinant: det,
        });
    }
    let mut x = *m;
    // quadratic convergence: 1e-6 → 1e-12 → round-off; 8 is a bound, not a tuning
    for _ in 0..8 {
        if orthonormality_error(&x) <= ORTHONORMAL_ROUND_OFF {
            break;
        }
        x = *reorthonormalize(&Rot3::from_matrix_unchecked(x)).matrix();
    }
    Ok(Rot3::from_matrix_unchecked(x))
}

/// One step of the body-frame kinematics $\dot R = R S(\omega)$: $R\,\exp(S(\omega)\,dt)$,
/// re-orthonormalised ([`reorthonormalize`]).
pub fn integrate_body(r: &Rot3, omega_body: &Vec3, dt: Real) -> Rot3 {
    reorthonormalize(&(r * exp(&(omega_body * dt))))
}

/// Geometric attitude error of Lee, Leok & McClamroch (2010):
/// $e_R = \tfrac12 (R_d^\top R - R^\top R_d)^\vee$ (body frame of `r`).
///
/// It is the gradient of $\Psi = \tfrac12\operatorname{tr}(I - R_d^\top R)$: $\dot\Psi = e_R^\top(\omega - R^\top R_d\omega_d)$.
#[inline]
pub fn attitude_error(r: &Rot3, r_d: &Rot3) -> Vec3 {
    // `vee` takes the skew part: vee(Q) = ½(Q − Qᵀ)^∨
    vee(&(r_d.matrix().transpose() * r.matrix()))
}

/// $\Psi(R, R_d) = \tfrac12\operatorname{tr}(I - R_d^\top R) \in [0, 2]$; zero iff $R = R_d$.
#[inline]
pub fn attitude_error_function(r: &Rot3, r_d: &Rot3) -> Real {
    0.5 * (3.0 - (r_d.matrix().transpose() * r.matrix()).trace())
}

/// Angle (rad) of the relative rotation $R_d^\top R$, in [0, π].
#[inline]
pub fn angle_between(r: &Rot3, r_d: &Rot3) -> Real {
    let c = ((r_d.matrix().transpose() * r.matrix()).trace() - 1.0) * 0.5;
    math::acos(c)
}

/// Angle (rad) between two non-zero vectors, in [0, π]; zero for a zero vector.
#[inline]
pub fn angle_between_vectors(a: &Vec3, b: &Vec3) -> Real {
    let n = a.norm() * b.norm();
    if n <= 0.0 || !n.is_finite() {
        return 0.0;
    }
    // atan2(|a×b|, a·b) is accurate at small and large angles alike.
    math::atan2(a.cross(b).norm(), a.dot(b))
}

/// A unit vector perpendicular to `v` (any one; deterministic). `v` need not be unit.
pub fn any_perpendicular(v: &Vec3) -> Vec3 {
    let a = v.abs();
    let other = if a.x <= a.y && a.x <= a.z {
        Vec3::x()
    } else if a.y <= a.z {
        Vec3::y()
    } else {
        Vec3::z()
    };
    let p = v.cross(&other);
    let n = p.norm();
    if n > 0.0 {
        p / n
    } else {
        Vec3::x()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn vec3() -> impl Strategy<Value = Vec3> {
        (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64).prop_map(|(x, y, z)| Vec3::new(x, y, z))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn skew_is_cross_product(a in vec3(), b in vec3()) {
            prop_assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-12);
            prop_assert!((skew(&a) + skew(&a).transpose()).norm() == 0.0);
            prop_assert!((vee(&skew(&a)) - a).norm() < 1e-15);
        }

        #[test]
        fn exp_matches_nalgebra_and_is_orthonormal(t in vec3()) {
            let r = exp(&t);
            let reference = Rot3::from_scaled_axis(t);
            prop_assert!((r.matrix() - reference.matrix()).norm() < 1e-12);
            prop_assert!((r.matrix().transpose() * r.matrix() - Mat3::identity()).norm() < 1e-12);
            prop_assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
        }

        #[test]
        fn log_exp_round_trip(t in vec3()) {
            // restrict to |θ| < π where the rotation vector is unique
            prop_assume!(t.norm() < core::f64::consts::PI - 1e-3);
            let back = log(&exp(&t));
            prop_assert!((back - t).norm() < 1e-9, "{back} vs {t}");
        }

        #[test]
        fn exp_log_round_trip_any_rotation(t in vec3()) {
            let r = exp(&t);
            let r2 = exp(&log(&r));
            prop_assert!((r.matrix() - r2.matrix()).norm() < 1e-8);
        }

        #[test]
        fn orthonormal_after_many_updates(w in vec3(), dt in 1e-4..1e-2f64) {
            let mut r = Rot3::identity();
            for k in 0..2_000 {
                let wk = w * (1.0 + 0.1 * ((k as f64) * 0.01).sin());
                r = integrate_body(&r, &wk, dt);
            }
            prop_assert!((r.matrix().transpose() * r.matrix() - Mat3::identity()).norm() < 1e-12);
            prop_assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
        }

        #[test]
        fn attitude_error_is_gradient_of_psi(t in vec3(), td in vec3(), w in vec3()) {
            // dΨ/dt along R(t) = R exp(S(w) t) equals e_R · w (R_d constant): central difference.
            let r = exp(&t);
            let rd = exp(&td);
            let h = 1e-6;
            let psi = |s: f64| attitude_error_function(&(r * exp(&(w * s))), &rd);
            let numeric = (psi(h) - psi(-h)) / (2.0 * h);
            let analytic = attitude_error(&r, &rd).dot(&w);
            prop_assert!((numeric - analytic).abs() < 1e-7, "{numeric} vs {analytic}");
        }
    }

    /// [`nearest_rotation`]: an orthonormal input (here an exact 180° rotation) comes back bit
    /// for bit, a perturbed one is pulled to round-off, a reflection or a matrix beyond the
    /// tolerance is refused (the seeded 10,000-rotation check against an SVD is
    /// `tests/rotation_projection.rs` at the workspace root).
    #[test]
    fn nearest_rotation_keeps_rotations_and_refuses_the_rest() {
        let u = Vec3::new(1.0, 2.0, -0.5).normalize();
        let half_turn = u * u.transpose() * 2.0 - Mat3::identity();
        assert!(orthonormality_error(&half_turn) <= ORTHONORMAL_ROUND_OFF);
        assert_eq!(*nearest_rotation(&half_turn).unwrap().matrix(), half_turn);
        let perturbed = exp(&Vec3::new(0.3, -2.0, 1.0)).matrix() + Mat3::repeat(1e-7);
        let r = nearest_rotation(&perturbed).unwrap();
        assert!(orthonormality_error(r.matrix()) <= ORTHONORMAL_ROUND_OFF);
        assert!((r.matrix() - perturbed).abs().max() < 1e-6);
        let e = nearest_rotation(&(Mat3::identity() * (1.0 + 1e-5))).unwrap_err();
        assert!((e.orthonormality_error - 2e-5).abs() < 1e-9, "{e:?}");
        let mut flip = Mat3::identity();
        flip[(2, 2)] = -1.0;
        assert!(nearest_rotation(&flip).unwrap_err().determinant < 0.0);
    }

    #[test]
    fn log_near_pi() {
        for axis in [Vec3::x(), Vec3::y(), Vec3::new(1.0, 2.0, -0.5).normalize()] {
            let t = axis * (core::f64::consts::PI - 1e-7);
            let back = log(&exp(&t));
            assert_relative_eq!(back.norm(), t.norm(), epsilon = 1e-6);
            assert!((exp(&back).matrix() - exp(&t).matrix()).norm() < 1e-6);
        }
    }

    #[test]
    fn angles() {
        assert_relative_eq!(
            angle_between_vectors(&Vec3::x(), &Vec3::y()),
            core::f64::consts::FRAC_PI_2
        );
        assert_eq!(angle_between_vectors(&Vec3::zeros(), &Vec3::y()), 0.0);
        let p = any_perpendicular(&Vec3::new(0.3, -2.0, 1.0));
        assert!(p.dot(&Vec3::new(0.3, -2.0, 1.0)).abs() < 1e-12);
        assert_relative_eq!(p.norm(), 1.0);
    }
}
