//! The effectiveness matrix $B(r)$ of eq. (4): how the thrusts $\Gamma_i$ (tool frame) make the
//! wrench on the tool, built once per model ([`crate::SmqtModel::effectiveness`]) and shared by
//! every allocator, the reduced dynamics and the front ends.
//!
//! $$B(r) = \begin{bmatrix} I & \cdots & I\\ S(r_1) & \cdots & S(r_N)\end{bmatrix}\in\mathbb R^{6\times3N},
//! \qquad B\Gamma = \Big[\sum_i\Gamma_i;\ \sum_i r_i\times\Gamma_i\Big],\qquad
//! B_i = \begin{bmatrix} I\\ S(r_i)\end{bmatrix},$$
//! with $r_i$ the joint point of quadrotor $i$ (tool frame, relative to the tool's centre of mass, m)
//! and $S(\cdot)$ the cross-product matrix. Rows are $[F_N, F_E, F_D, M_N, M_E, M_D]$ (tool frame,
//! N and N·m); column $3i + k$ is component $k$ of $\Gamma_i$ (N).
//!
//! Only $r_i$ and $S(r_i)$ are stored (no heap, `Copy`, $12N$ numbers); the dense matrix is read
//! entry by entry ([`Effectiveness::entry`]) by code that needs it whole (clarabel's constraint
//! rows, dense test references, Python's `input_matrix`).

use crate::so3::skew;
use crate::{Mat3, Mat6, Real, Vec3, Wrench};

/// $B(r)$ of a model, by blocks (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Effectiveness<const N: usize> {
    /// joint points $r_i$ (tool frame, m)
    r: [Vec3; N],
    /// $S(r_i)$ (m)
    skew_r: [Mat3; N],
}

impl<const N: usize> Effectiveness<N> {
    /// $B(r)$ for the joint points $r_i$ (tool frame, m).
    pub fn new(r: &[Vec3; N]) -> Self {
        let mut skew_r = [Mat3::zeros(); N];
        for (s, ri) in skew_r.iter_mut().zip(r.iter()) {
            *s = skew(ri);
        }
        Self { r: *r, skew_r }
    }

    /// The joint points $r_i$ (tool frame, m).
    pub fn points(&self) -> &[Vec3; N] {
        &self.r
    }

    /// $S(r_i)$, the moment rows of block $B_i$ (m).
    pub fn skews(&self) -> &[Mat3; N] {
        &self.skew_r
    }

    /// Block $B_i = [I;\ S(r_i)]$ (6×3) of quadrotor `i` (0-based).
    pub fn block(&self, i: usize) -> nalgebra::Matrix6x3<Real> {
        let mut b = nalgebra::Matrix6x3::zeros();
        b.fixed_view_mut::<3, 3>(0, 0).copy_from(&Mat3::identity());
        b.fixed_view_mut::<3, 3>(3, 0).copy_from(&self.skew_r[i]);
        b
    }

    /// Entry (`row`, `col`) of the dense $B$ (6 × 3N): `row` in 0..6, `col` in 0..3N; 0 outside.
    pub fn entry(&self, row: usize, col: usize) -> Real {
        let (i, k) = (col / 3, col % 3);
        if i >= N || row >= 6 {
            return 0.0;
        }
        if row < 3 {
            if row == k {
                1.0
            } else {
                0.0
            }
        } else {
            self.skew_r[i][(row - 3, k)]
        }
    }

    /// $B\Gamma = [\sum_i\Gamma_i;\ \sum_i r_i\times\Gamma_i]$ (tool frame, N and N·m).
    pub fn wrench_of(&self, gammas: &[Vec3; N]) -> Wrench {
        let mut w = Wrench::zero();
        for (gamma, s) in gammas.iter().zip(self.skew_r.iter()) {
            w.force += gamma;
            w.moment += s * gamma;
        }
        w
    }

    /// $B_i J B_i^\top = [J,\ -JS;\ -(JS)^\top,\ -SJS]$ with $S = S(r_i)$ ($S^\top = -S$) for a
    /// symmetric 3×3 `j` (e.g. a projection Jacobian); `j` = I gives the Gram block $B_iB_i^\top$.
    #[inline]
    pub fn congruence(&self, i: usize, j: &Mat3) -> Mat6 {
        let s = &self.skew_r[i];
        let js = j * s;
        let sjs = -(s * js);
        let mut m = Mat6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(j);
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-js));
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-js.transpose()));
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&sjs);
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Blocks, entries, BΓ and B_i J B_iᵀ against a dense B assembled from cross products only.
    #[test]
    fn blocks_entries_and_products_agree_with_cross_products() {
        let r = [
            Vec3::new(-0.35, 0.1, -0.05),
            Vec3::new(0.3, -0.2, 0.04),
            Vec3::new(0.05, 0.45, -0.1),
        ];
        let b = Effectiveness::new(&r);
        // dense B from e_k and r_i × e_k
        let mut dense = nalgebra::SMatrix::<Real, 6, 9>::zeros();
        for (i, ri) in r.iter().enumerate() {
            for k in 0..3 {
                let e = Vec3::ith(k, 1.0);
                let m = ri.cross(&e);
                for row in 0..3 {
                    dense[(row, 3 * i + k)] = e[row];
                    dense[(3 + row, 3 * i + k)] = m[row];
                }
            }
        }
        for row in 0..6 {
            for col in 0..9 {
                assert_eq!(b.entry(row, col), dense[(row, col)], "({row}, {col})");
                assert_eq!(b.block(col / 3)[(row, col % 3)], dense[(row, col)]);
            }
        }
        assert_eq!(b.entry(6, 0), 0.0);
        assert_eq!(b.entry(0, 9), 0.0);
        let gammas = [
            Vec3::new(1.0, -2.0, 7.0),
            Vec3::new(0.5, 0.3, 6.0),
            Vec3::new(-1.0, 0.2, 5.5),
        ];
        let flat = nalgebra::SVector::<Real, 9>::from_iterator(
            gammas.iter().flat_map(|g| g.iter().copied()),
        );
        let expect = dense * flat;
        let w = b.wrench_of(&gammas).to_vector();
        assert!((w - expect).amax() < 1e-14, "{w} vs {expect}");
        let j = Mat3::new(0.7, 0.1, -0.2, 0.1, 0.5, 0.05, -0.2, 0.05, 0.9);
        for i in 0..3 {
            let bi = b.block(i);
            let expect = bi * j * bi.transpose();
            assert!((b.congruence(i, &j) - expect).amax() < 1e-14);
        }
    }
}
