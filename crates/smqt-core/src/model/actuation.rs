//! The actuation analysis of Prop. 1: the rank of $B(r)$ and, for rank 5, the missing wrench
//! direction and the joint line.

use super::Attachment;
use crate::{Real, Vec3, Vec6};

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

/// Prop. 1 by geometry: rank 6 iff some two difference vectors $r_j - r_1$, $r_k - r_1$ are not
/// parallel. Relative tolerance 1e-9 on the cross product (scaled by the squared spread).
pub(super) fn analyse_actuation<const N: usize>(att: &[Attachment; N]) -> Actuation {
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

#[cfg(test)]
mod tests {
    use crate::model::{ModelParams, SmqtModel};
    use crate::{Real, Vec3, Vec6};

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
}
