//! Aerodynamic drag on the plants' bodies (world frame NED, SI units).

use smqt_core::{Real, Vec3};

/// Aerodynamic drag coefficients. The drag on a body moving at $v$ (world) in wind $w$ (world) is
/// $f = -(c_{lin} + c_{quad}\,|v - w|)\,(v - w)$ (world, N), applied at its centre of mass.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct DragCoefficients {
    /// Linear drag of each quadrotor (N·s/m).
    pub quad_linear: Real,
    /// Quadratic drag of each quadrotor (N·s²/m²).
    pub quad_quadratic: Real,
    /// Linear drag of the tool (N·s/m).
    pub tool_linear: Real,
    /// Quadratic drag of the tool (N·s²/m²).
    pub tool_quadratic: Real,
}

/// Drag force (world, N) on a body with velocity `velocity` in wind `wind` (both world, m/s).
pub fn drag_force(linear: Real, quadratic: Real, velocity: &Vec3, wind: &Vec3) -> Vec3 {
    let v_rel = velocity - wind;
    -v_rel * (linear + quadratic * v_rel.norm())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn drag_opposes_relative_velocity() {
        let f = drag_force(
            0.1,
            0.2,
            &Vec3::new(1.0, 0.0, 0.0),
            &Vec3::new(-1.0, 0.0, 0.0),
        );
        assert_relative_eq!(
            f,
            Vec3::new(-(0.1 + 0.2 * 2.0) * 2.0, 0.0, 0.0),
            epsilon = 1e-14
        );
        // still air, oblique velocity: |f| = (c_lin + c_quad |v|) |v|, opposite to v
        let v = Vec3::new(3.0, -4.0, 0.0);
        let f = drag_force(0.5, 0.1, &v, &Vec3::zeros());
        assert_relative_eq!(f, -v * (0.5 + 0.1 * 5.0), epsilon = 1e-14);
        // moving with the wind: no drag
        assert_eq!(drag_force(0.5, 0.1, &v, &v), Vec3::zeros());
    }
}
