//! `[mismatch]`: the plant's model differs from the controller's.
//!
//! Without the section the plant and the controller share one model. With it, the controller,
//! the allocator and the attitude loop keep the scenario's `[model]`, and the plant (rapier or
//! reduced) is built from a **true model** derived from it:
//!
//! | key | unit | true model |
//! | --- | --- | --- |
//! | `tool_mass_scale` | — | $m_0' = s_m m_0$ |
//! | `tool_inertia_scale` | — | $J_0' = s_J J_0$ (about the true centre of mass) |
//! | `tool_com_offset` | m, tool frame | the true centre of mass is at $c$ from the model's |
//! | `tip_offset` | m, tool frame | the true tip is at $d + \delta$ from the model's centre of mass |
//! | `phi_deg_delta` | deg | every joint's true cone half-angle is $\phi_i + \Delta\phi$ |
//! | `quad_mass_scale` | — | every quadrotor's true mass is $s_q m_i$ |
//! | `motor_time_constant_scale` | — | every motor's true time constant is $s_\tau \tau_i$ |
//!
//! **Frames.** The plant's tool frame has its origin at the true centre of mass, so its
//! attachment points and tip are $r_i' = r_i - c$ and $d' = d + \delta - c$ (tool axes unchanged).
//! The motion capture, the divergence bounds and the frames see the tool where the controller's
//! model puts its origin, the model's centre of mass: position $x = x_0' - R_0 c$, velocity
//! $\dot x = \dot x_0' - R_0(\omega_0 \times c)$ ($\omega_0$ in the tool frame), attitude and
//! angular velocity unchanged; the true tip there is at $d + \delta$. The joints and the
//! quadrotors are where the model says ($x + R_0 r_i$).

use serde::{Deserialize, Serialize};
use smqt_core::{Real, SmqtModel, Vec3};

use super::error::{finite, finite3, positive};
use super::ScenarioError;
use crate::config::PlantModel;

fn one() -> f64 {
    1.0
}

/// `[mismatch]`: how the plant's true model differs from the controller's (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MismatchSpec {
    /// True tool mass / model tool mass (> 0); default 1.
    #[serde(default = "one")]
    pub tool_mass_scale: f64,
    /// True tool inertia / model tool inertia (> 0); default 1.
    #[serde(default = "one")]
    pub tool_inertia_scale: f64,
    /// True centre of mass from the model's, tool frame (m); default 0.
    #[serde(default)]
    pub tool_com_offset: [f64; 3],
    /// True tip from the model's tip, tool frame (m); default 0.
    #[serde(default)]
    pub tip_offset: [f64; 3],
    /// Added to every cone half-angle (degrees); default 0. The result must stay in (0, 90].
    #[serde(default)]
    pub phi_deg_delta: f64,
    /// True quadrotor mass / model quadrotor mass (> 0); default 1.
    #[serde(default = "one")]
    pub quad_mass_scale: f64,
    /// True motor time constant / model motor time constant (> 0); default 1.
    #[serde(default = "one")]
    pub motor_time_constant_scale: f64,
}

impl Default for MismatchSpec {
    fn default() -> Self {
        Self {
            tool_mass_scale: 1.0,
            tool_inertia_scale: 1.0,
            tool_com_offset: [0.0; 3],
            tip_offset: [0.0; 3],
            phi_deg_delta: 0.0,
            quad_mass_scale: 1.0,
            motor_time_constant_scale: 1.0,
        }
    }
}

impl MismatchSpec {
    /// The true model of `model` (errors name `mismatch.*`).
    pub fn plant_model<const N: usize>(
        &self,
        model: &SmqtModel<N>,
    ) -> Result<PlantModel<N>, ScenarioError> {
        for (k, v) in [
            ("tool_mass_scale", self.tool_mass_scale),
            ("tool_inertia_scale", self.tool_inertia_scale),
            ("quad_mass_scale", self.quad_mass_scale),
            ("motor_time_constant_scale", self.motor_time_constant_scale),
        ] {
            positive(&format!("mismatch.{k}"), v)?;
        }
        finite3("mismatch.tool_com_offset", &self.tool_com_offset)?;
        finite3("mismatch.tip_offset", &self.tip_offset)?;
        finite("mismatch.phi_deg_delta", self.phi_deg_delta)?;
        let v3 = |a: &[f64; 3]| Vec3::new(a[0], a[1], a[2]);
        let c = v3(&self.tool_com_offset);
        let tip = model.tip() + v3(&self.tip_offset);
        let mut p = *model.params();
        p.tool.mass *= self.tool_mass_scale;
        p.tool.inertia *= self.tool_inertia_scale;
        p.tip = tip - c;
        let dphi: Real = self.phi_deg_delta.to_radians();
        for a in p.attachments.iter_mut() {
            a.r -= c;
            a.phi += dphi;
            if !(a.phi > 0.0 && a.phi <= core::f64::consts::FRAC_PI_2 + 1e-12) {
                return Err(ScenarioError::new(
                    "mismatch.phi_deg_delta",
                    format!(
                        "a true cone half-angle of {} deg is outside (0, 90]",
                        smqt_core::shown::fixed(a.phi.to_degrees(), 6)
                    ),
                ));
            }
            a.phi = a.phi.min(core::f64::consts::FRAC_PI_2);
        }
        for q in p.quadrotors.iter_mut() {
            q.mass *= self.quad_mass_scale;
            q.motor_time_constant *= self.motor_time_constant_scale;
        }
        let true_model = SmqtModel::new(p).map_err(|e| {
            ScenarioError::new("mismatch", format!("the true model is invalid: {e}"))
        })?;
        Ok(PlantModel {
            model: true_model,
            com_offset: c,
            tip,
        })
    }
}
