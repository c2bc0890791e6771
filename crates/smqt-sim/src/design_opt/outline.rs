//! A tool outline: joint points on a closed polygon of the tool (`[attachment] outline`),
//! parameterised by arc length.
//!
//! With vertices $v_0, \dots, v_{m-1}$ (tool frame, m) and edges $v_k \to v_{k+1 \bmod m}$ of
//! lengths $\ell_k$, perimeter $L = \sum_k \ell_k$, the point at fraction $s \in [0, 1]$ is the
//! point at arc length $sL$ from $v_0$: one decision variable per attachment instead of the
//! box's three, and every value of it a point of the tool. $s = 0$ and $s = 1$ are both $v_0$.

use smqt_core::{Real, Rot3, Vec3};

/// A closed polygon in the tool frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Outline {
    vertices: Vec<Vec3>,
    /// Arc length at each vertex ($0$ at $v_0$, then cumulative), and the perimeter last.
    at: Vec<Real>,
}

impl Outline {
    /// The outline through `vertices` (at least 3, consecutive ones apart: validated by the
    /// design file).
    pub fn new(vertices: &[[f64; 3]]) -> Self {
        let vertices: Vec<Vec3> = vertices
            .iter()
            .map(|v| Vec3::new(v[0], v[1], v[2]))
            .collect();
        let m = vertices.len();
        let mut at = Vec::with_capacity(m + 1);
        let mut s = 0.0;
        at.push(0.0);
        for k in 0..m {
            s += (vertices[(k + 1) % m] - vertices[k]).norm();
            at.push(s);
        }
        Self { vertices, at }
    }

    /// The perimeter $L$ (m).
    pub fn perimeter(&self) -> Real {
        self.at[self.vertices.len()]
    }

    /// The point at fraction `s` of the perimeter from $v_0$ (`s` clamped to [0, 1]).
    pub fn point(&self, s: Real) -> Vec3 {
        let m = self.vertices.len();
        let target = s.clamp(0.0, 1.0) * self.perimeter();
        // the edge k with at[k] ≤ target ≤ at[k + 1]
        let k = self.at[1..m].partition_point(|a| *a < target);
        let len = self.at[k + 1] - self.at[k];
        let t = if len > 0.0 {
            (target - self.at[k]) / len
        } else {
            0.0
        };
        let (a, b) = (self.vertices[k], self.vertices[(k + 1) % m]);
        a + (b - a) * t.clamp(0.0, 1.0)
    }

    /// The fraction of the point of the outline nearest to `p`, and its distance (m).
    pub fn project(&self, p: &Vec3) -> (Real, Real) {
        let m = self.vertices.len();
        let mut best = (0.0, Real::INFINITY);
        for k in 0..m {
            let (a, b) = (self.vertices[k], self.vertices[(k + 1) % m]);
            let e = b - a;
            let len2 = e.norm_squared();
            let t = if len2 > 0.0 {
                ((p - a).dot(&e) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = (a + e * t - p).norm();
            if d < best.1 {
                best = ((self.at[k] + t * len2.sqrt()) / self.perimeter(), d);
            }
        }
        best
    }

    /// Whether `map` takes the outline onto itself: every vertex's image on the polygon within
    /// `tol` (m). A symmetry of the design (its derived attachments) keeps the joints on the tool
    /// only if it is one of the outline's.
    pub fn is_mapped_onto_itself(&self, map: impl Fn(&Vec3) -> Vec3, tol: Real) -> bool {
        self.vertices.iter().all(|v| self.project(&map(v)).1 <= tol)
    }

    /// Whether the rotation by 2π/N about the tool's D axis maps the outline onto itself.
    pub fn has_rotational_symmetry(&self, n: usize, tol: Real) -> bool {
        let rz = Rot3::from_axis_angle(&Vec3::z_axis(), 2.0 * core::f64::consts::PI / n as Real);
        self.is_mapped_onto_itself(|v| rz * v, tol)
    }

    /// Whether the mirror in the tool's N–D plane (y → −y) maps the outline onto itself.
    pub fn has_mirror_symmetry(&self, tol: Real) -> bool {
        self.is_mapped_onto_itself(|v| Vec3::new(v.x, -v.y, v.z), tol)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Outline {
        // a 1 m × 0.5 m rectangle at z = −0.05, perimeter 3 m
        Outline::new(&[
            [0.5, 0.25, -0.05],
            [-0.5, 0.25, -0.05],
            [-0.5, -0.25, -0.05],
            [0.5, -0.25, -0.05],
        ])
    }

    /// Arc length by hand: the rectangle's edges are 1, 0.5, 1, 0.5 m.
    #[test]
    fn points_are_at_their_arc_length() {
        let o = square();
        assert!((o.perimeter() - 3.0).abs() < 1e-15);
        for (s, want) in [
            (0.0, [0.5, 0.25]),
            (1.0 / 6.0, [0.0, 0.25]),
            (1.0 / 3.0, [-0.5, 0.25]),
            (0.5, [-0.5, -0.25]),
            (0.75, [0.25, -0.25]),
            (1.0, [0.5, 0.25]),
        ] {
            let p = o.point(s);
            assert!(
                (p - Vec3::new(want[0], want[1], -0.05)).norm() < 1e-12,
                "s {s}: {p:?}"
            );
            // projecting the point gives its fraction back (s = 1 is v0 again: 0)
            let (back, d) = o.project(&p);
            assert!(d < 1e-12 && (back - s % 1.0).abs() < 1e-12, "s {s}: {back}");
        }
    }

    #[test]
    fn symmetries_are_recognised() {
        let o = square();
        assert!(o.has_mirror_symmetry(1e-9));
        assert!(o.has_rotational_symmetry(2, 1e-9));
        assert!(
            !o.has_rotational_symmetry(4, 1e-9),
            "a rectangle is not 4-fold"
        );
        let hex: Vec<[f64; 3]> = (0..6)
            .map(|k| {
                let a = core::f64::consts::PI / 3.0 * k as f64;
                [0.5 * a.cos(), 0.5 * a.sin(), 0.0]
            })
            .collect();
        let h = Outline::new(&hex);
        assert!(h.has_rotational_symmetry(3, 1e-9) && h.has_rotational_symmetry(6, 1e-9));
        assert!(!h.has_rotational_symmetry(4, 1e-9));
    }
}
