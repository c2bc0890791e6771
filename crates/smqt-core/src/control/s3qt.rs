//! Theorem 2: full tool-tip pose tracking $(y, R_0) \to (y_d, R_d)$ for any fully actuated model
//! (N ≥ 3 with non-collinear attachments, Prop. 1).
//!
//! The law and its derivation are in `control::law` (module docs): with
//! $s = [\dot e_x; e_\omega]$, $V_2 = \tfrac{k_e}{2}|e_y|^2 + \tfrac12 s^\top M s + k_R\,\tfrac12\mathrm{tr}(I - R_d^\top R_0)$
//! and $\dot V_2 = -k_ek_y|e_y|^2 - k_x|\dot e_x|^2 - k_\omega|e_\omega|^2$. As $e_y$, $\dot e_x$, $e_\omega$
//! vanish, LaSalle on the attitude part leaves the critical points of Ψ, of which $R_0 = R_d$ is
//! the only stable one (almost-global convergence, as in the paper's ref. [17]).

use super::law::{desired_wrench, AttitudeObjective};
use super::{ConfigError, ControlError, Diagnostics, Gains, ToolController, ToolReference};
use crate::{ExternalWrench, ModelError, SmqtModel, ToolState, Vec3, Wrench};

/// Theorem 2's controller. Build once with [`S3qtController::new`]; [`ToolController::update`] each tick.
#[derive(Clone, Copy, Debug)]
pub struct S3qtController<const N: usize> {
    model: SmqtModel<N>,
    gains: Gains,
}

impl<const N: usize> S3qtController<N> {
    /// Checks that the model is fully actuated (rank B = 6) and the gains are positive.
    pub fn new(model: SmqtModel<N>, gains: Gains) -> Result<Self, ConfigError> {
        if N < 3 {
            return Err(ModelError::TooFewQuadrotors { n: N, needed: 3 }.into());
        }
        if !model.actuation().fully_actuated() {
            return Err(ModelError::NotFullyActuated.into());
        }
        gains.validate()?;
        Ok(Self { model, gains })
    }
    /// The gains.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }
    /// Default gains for the S3QT preset (2.3 kg): a tip loop of about 2 rad/s.
    pub fn default_gains() -> Gains {
        Gains {
            k_e: 4.0,
            k_y: 2.5,
            k_x: 8.0,
            k_omega: 2.5,
            k_r: 6.0,
        }
    }
}

impl<const N: usize> ToolController<N> for S3qtController<N> {
    fn model(&self) -> &SmqtModel<N> {
        &self.model
    }
    fn update_compensated(
        &self,
        state: &ToolState,
        reference: &ToolReference,
        tip_force_world: Option<Vec3>,
        estimate: Option<&ExternalWrench>,
    ) -> Result<(Wrench, Diagnostics), ControlError> {
        desired_wrench(
            &self.model,
            &self.gains,
            AttitudeObjective::Full,
            state,
            reference,
            tip_force_world,
            estimate,
        )
    }
}
