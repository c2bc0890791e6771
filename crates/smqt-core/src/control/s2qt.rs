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
//! then a pendulum, and $V_1$ is no longer guaranteed to decrease.
//!
//! **Roll damping (beyond the paper).** In closed loop that pendulum is not damped by the law,
//! and the simulator shows its oscillation growing until the tool tips over (≈ 8 s on the
//! prototype preset, with sensor noise and latency). When the centre of mass is off the joint
//! line by $h_\perp$ (tool frame, the perpendicular from the centre of mass to the line), a force
//! at the line has a moment about $u$, so the roll *can* be damped through the lateral force:
//! $$F_d \leftarrow F_d + k_\phi\,\omega_u\,\frac{u\times h_\perp}{|h_\perp|^2},\qquad \omega_u = u^\top\omega_0,$$
//! which (the applied wrench being $-[F_d; M_d]$, and the moment about the line following from the
//! line-moment removal) adds the roll torque $-k_\phi\omega_u$. The default gain is
//! $k_\phi = 2\zeta\sqrt{J_u\, m g |h_\perp|}$ with $\zeta = 0.25$, $J_u = u^\top \bar J u + m|h_\perp|^2$ the
//! inertia about the line and $mg|h_\perp|$ the pendulum's stiffness
//! ([`S2qtController::default_roll_damping`]); it is zero under Theorem 1's assumptions
//! ($h_\perp = 0$), where the law is exactly the paper's. `tests/sim_closed_loop.rs` runs Fig. 5 on
//! the prototype geometry with it.

use super::law::{desired_wrench, remove_joint_line_moment, AttitudeObjective};
use super::{ConfigError, ControlError, Diagnostics, Gains, ToolController, ToolReference};
use crate::{ExternalWrench, ModelError, Real, SmqtModel, ToolState, Vec3, Wrench};

/// Theorem 1's controller for two quadrotors.
#[derive(Clone, Copy, Debug)]
pub struct S2qtController {
    model: SmqtModel<2>,
    gains: Gains,
    /// point on the joint line (tool frame, m)
    line_point: Vec3,
    /// unit joint-line direction u (tool frame), from quadrotor 1 to quadrotor 2
    line_dir: Vec3,
    /// $u \times h_\perp / |h_\perp|^2$ (1/m, tool frame), zero when the line passes through the
    /// centre of mass
    roll_lever: Vec3,
    /// roll damping gain $k_\phi$ (N·m·s/rad)
    roll_damping: Real,
}

impl S2qtController {
    /// Builds the controller; the pointing axis is the joint line $u = (r_2 - r_1)/|r_2 - r_1|$.
    pub fn new(model: SmqtModel<2>, gains: Gains) -> Result<Self, ConfigError> {
        gains.validate()?;
        let (c, u) = match model.actuation().joint_line {
            Some(line) => line,
            None => return Err(ModelError::NotS2qt.into()),
        };
        let h_perp = c - u * c.dot(&u);
        let h2 = h_perp.norm_squared();
        let roll_lever = if h2 > 1e-10 {
            u.cross(&h_perp) / h2
        } else {
            Vec3::zeros()
        };
        let mut out = Self {
            model,
            gains,
            line_point: c,
            line_dir: u,
            roll_lever,
            roll_damping: 0.0,
        };
        out.roll_damping = out.default_roll_damping();
        Ok(out)
    }

    /// The default roll damping $k_\phi = 2\zeta\sqrt{J_u\,m g|h_\perp|}$, $\zeta = 0.25$ (N·m·s/rad;
    /// module documentation); 0 when the joint line passes through the centre of mass.
    pub fn default_roll_damping(&self) -> Real {
        let u = self.line_dir;
        let c = self.line_point;
        let h = (c - u * c.dot(&u)).norm();
        if h <= 1e-5 {
            return 0.0;
        }
        let m = self.model.mass_total();
        let j_u = u.dot(&(self.model.inertia_bar() * u)) + m * h * h;
        2.0 * 0.25 * crate::math::sqrt(j_u * m * self.model.gravity() * h)
    }

    /// Sets the roll damping gain $k_\phi$ (N·m·s/rad, ≥ 0; 0 gives exactly Theorem 1's law).
    /// Errors: a negative or non-finite value.
    pub fn with_roll_damping(mut self, k_phi: Real) -> Result<Self, ConfigError> {
        if !(k_phi.is_finite() && k_phi >= 0.0) {
            return Err(ConfigError::RollDamping(k_phi));
        }
        self.roll_damping = k_phi;
        Ok(self)
    }

    /// The roll damping gain $k_\phi$ (N·m·s/rad).
    pub fn roll_damping(&self) -> Real {
        self.roll_damping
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
    fn update_compensated(
        &self,
        state: &ToolState,
        reference: &ToolReference,
        tip_force_world: Option<Vec3>,
        estimate: Option<&ExternalWrench>,
    ) -> Result<(Wrench, Diagnostics), ControlError> {
        let (w, mut diag) = desired_wrench(
            &self.model,
            &self.gains,
            AttitudeObjective::Pointing(self.line_dir),
            state,
            reference,
            tip_force_world,
            estimate,
        )?;
        // roll damping through the lateral force (module documentation)
        let omega_u = self.line_dir.dot(&state.omega);
        let w = Wrench {
            force: w.force + self.roll_lever * (self.roll_damping * omega_u),
            moment: w.moment,
        };
        let (w, removed) = remove_joint_line_moment(&w, &self.line_point, &self.line_dir);
        diag.unactuated_removed = removed;
        Ok((w, diag))
    }
}
