//! The joint cone of eq. (1): $p_i^\top\Gamma_i \ge |\Gamma_i|\cos\phi_i$.

use crate::math;
use crate::{Real, Vec3};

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
    pub(super) fn new(axis: Vec3, half_angle: Real) -> Self {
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
