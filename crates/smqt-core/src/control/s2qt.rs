//! Theorem 1: S2QT tool-tip position tracking with a pointing direction $\gamma_d \in S^2$.
//!
//! Two quadrotors (or any collinear set, Prop. 1) cannot produce the moment about the joint line
//! (axis $u$, tool frame; $u = e_1$ in the paper's eq. 9). The law is `control::law`'s with the
//! reduced-attitude objective $\Psi = 1 - \gamma_d^\top R_0 u$, $e_R = (R_0^\top\gamma_d)\times u$,
//! $\omega_r = 0$, followed by removing the moment about the joint line:
//! $M_d \leftarrow M_d - u\,u^\top(M_d - c\times F_d)$ ($c$ a point of the line), which is the
//! paper's $e_1^\top M_d = 0$ when the line passes through the centre of mass.
//!
//! **Exactness.** Under Theorem 1's assumptions — joint line through the centre of mass
//! ($r_1 = -r_2 = -\bar r u$) and tip on it ($d = \bar d u$) — every term of the full law's $M_d$ other
//! than $k_\omega\omega_0$ is orthogonal to $u$, so the removal changes $\dot V_1$ only by dropping
//! the damping of $\omega_u = u^\top\omega_0$:
//! $$\dot V_1 = -k_ek_y|e_y|^2 - k_x|\dot e_x|^2 - k_\omega(|\omega_0|^2 - \omega_u^2) \le 0,$$
//! which is the paper's result ($k_\omega[0;\omega_{0y};\omega_{0z}]$). Roll about $u$ is then
//! unactuated and undamped by the law. With the centre of mass *below* the joint line (the
//! prototype preset) the same law is used as in the paper's experiments; roll about the line is
//! then a pendulum stabilised by gravity, and $V_1$ is no longer guaranteed to decrease (the
//! simulator shows the behaviour).

use super::law::{evaluate, remove_joint_line_moment, AttitudeObjective};
use super::{ConfigError, ControlError, Diagnostics, Gains, ToolController, ToolReference};
use crate::{ModelError, SmqtModel, ToolState, Vec3, Wrench};

/// Theorem 1's controller for two quadrotors.
#[derive(Clone, Copy, Debug)]
pub struct S2qtController {
    model: SmqtModel<2>,
    gains: Gains,
    /// point on the joint line (tool frame, m)
    line_point: Vec3,
    /// unit joint-line direction u (tool frame), from quadrotor 1 to quadrotor 2
    line_dir: Vec3,
}

impl S2qtController {
    /// Builds the controller; the pointing axis is the joint line $u = (r_2 - r_1)/|r_2 - r_1|$.
    pub fn new(model: SmqtModel<2>, gains: Gains) -> Result<Self, ConfigError> {
        gains.validate()?;
        let (c, u) = match model.actuation().joint_line {
            Some(line) => line,
            None => return Err(ModelError::NotS2qt.into()),
        };
        Ok(Self {
            model,
            gains,
            line_point: c,
            line_dir: u,
        })
    }
    /// The gains.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }
    /// The joint-line direction $u$ (tool frame), which is the pointing axis.
    pub fn pointing_axis(&self) -> Vec3 {
        self.line_dir
    }
    /// Default gains for the S2QT presets (1.54 kg).
    pub fn default_gains() -> Gains {
        Gains {
            k_e: 3.0,
            k_y: 2.0,
            k_x: 6.0,
            k_omega: 0.4,
            k_r: 1.5,
        }
    }
}

impl ToolController<2> for S2qtController {
    fn model(&self) -> &SmqtModel<2> {
        &self.model
    }
    fn update(
        &self,
        state: &ToolState,
        reference: &ToolReference,
        tip_force_world: Option<Vec3>,
    ) -> Result<(Wrench, Diagnostics), ControlError> {
        let (w, mut diag) = evaluate(
            &self.model,
            &self.gains,
            AttitudeObjective::Pointing(self.line_dir),
            state,
            reference,
            tip_force_world,
        )?;
        let (w, removed) = remove_joint_line_moment(&w, &self.line_point, &self.line_dir);
        diag.unactuated_removed = removed;
        Ok((w, diag))
    }
}
