//! Rotation matrices given by callers: checked against a tolerance, then projected onto SO(3)
//! exactly to round-off.
//!
//! A caller's matrix $M$ is accepted when $\max_{jk}|M^\top M - I|_{jk} \le$ [`ORTHONORMAL_TOL`] and
//! $\det M > 0$; it is then replaced by its orthogonal polar factor $R = M (M^\top M)^{-1/2}$ (the
//! rotation nearest to $M$ in the Frobenius norm), computed by the Newton–Schulz iteration
//! $X \leftarrow \tfrac12 X (3I - X^\top X)$ started **from $M$** (`smqt_core::so3::reorthonormalize`
//! is one such step). With $\varepsilon_k = |X_k^\top X_k - I|$ the error becomes
//! $\varepsilon_{k+1} \approx \tfrac34\varepsilon_k^2$, so from the tolerance $10^{-6}$ three steps
//! reach round-off; the iteration does not depend on the rotation angle (180° included). A matrix
//! already orthonormal to round-off ($\varepsilon \le$ [`ROUND_OFF`]) is used unchanged, bit for bit.
//!
//! (The projection this replaces, nalgebra's `Rotation3::from_matrix_eps(&m, 1e-12, 20,
//! identity)`, iterates towards $M$ *from the identity* and stops after 20 steps: for large
//! rotations it has not converged, and an exactly orthonormal input came back changed by up to
//! 1e-6.)
//!
//! The module needs only `smqt_core`'s nalgebra types, so the root package's test
//! `tests/rotation_projection.rs` includes this file and checks the very code the bindings run.

use smqt_core::{Mat3, Rot3};

/// Largest entry of $|M^\top M - I|$ accepted as a rotation matrix. Loose enough for matrices
/// printed with 7 significant digits or computed in single precision, tight enough that the
/// projection moves an accepted matrix by at most about that much.
pub const ORTHONORMAL_TOL: f64 = 1e-6;

/// Orthonormality reached by the projection: $|R^\top R - I| \le$ this (18 ulps of 1: the
/// round-off of a rotation built in floating point, e.g. $2uu^\top - I$, reaches 1e-15), and a
/// matrix already this orthonormal is returned unchanged.
pub const ROUND_OFF: f64 = 4e-15;

/// Why a matrix is not accepted as a rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NotRotation {
    /// $\max|M^\top M - I|$.
    pub orthonormality_error: f64,
    /// $\det M$.
    pub determinant: f64,
}

/// $\max_{jk} |X^\top X - I|_{jk}$.
pub fn orthonormality_error(x: &Mat3) -> f64 {
    (x.transpose() * x - Mat3::identity()).abs().max()
}

/// The rotation for a finite matrix `m` (module doc), or why it is not one.
pub fn project(m: &Mat3) -> Result<Rot3, NotRotation> {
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
        if orthonormality_error(&x) <= ROUND_OFF {
            break;
        }
        x = *smqt_core::so3::reorthonormalize(&Rot3::from_matrix_unchecked(x)).matrix();
    }
    Ok(Rot3::from_matrix_unchecked(x))
}
