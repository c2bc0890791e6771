//! `[controller]`, `[allocator]` and `[attitude]`: the tool controller and its gains, the thrust
//! allocator, the per-quadrotor thrust-direction controller.

use serde::{Deserialize, Serialize};
use smqt_core::alloc::AllocatorConfig;
use smqt_core::attitude::{AttitudeGains, YawPolicy};
use smqt_core::control::Gains;
use smqt_core::robust::{RobustConfig, RobustError};
use smqt_core::Vec6;

use super::error::finite;
use super::ScenarioError;
use crate::config::{AllocatorKind, ControllerKind};

/// Gains of the tool law; unset gains take the controller's default.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsSpec {
    /// $k_e$: tip stiffness in V (N/m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_e: Option<f64>,
    /// $k_y$: tip position → desired velocity (1/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_y: Option<f64>,
    /// $k_x$: velocity-error damping (N·s/m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_x: Option<f64>,
    /// $k_\omega$: angular damping (N·m·s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_omega: Option<f64>,
    /// $k_R$: attitude stiffness (N·m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_r: Option<f64>,
}

impl GainsSpec {
    /// The gains over `base`.
    pub fn resolve(&self, base: Gains) -> Gains {
        Gains {
            k_e: self.k_e.unwrap_or(base.k_e),
            k_y: self.k_y.unwrap_or(base.k_y),
            k_x: self.k_x.unwrap_or(base.k_x),
            k_omega: self.k_omega.unwrap_or(base.k_omega),
            k_r: self.k_r.unwrap_or(base.k_r),
        }
    }
}

/// The tool controller.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// `s2qt` or `s3qt`; default from the number of quadrotors.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<ControllerKind>,
    /// Gains (default: the controller's defaults).
    #[serde(default)]
    pub gains: GainsSpec,
    /// Feed the measured tip force forward (the $f_e$ terms of Theorems 1/2); default `false`,
    /// i.e. external forces meet the law's impedance (compliance $1/(k_e + k_x k_y)$ m/N at rest).
    #[serde(default)]
    pub tip_force_feedforward: bool,
    /// Time constant τ (s, > 0) of a first-order low-pass on the measured tip force before it is
    /// fed forward (`smqt_core::tip_force_filter`: lag ≈ τ on a ramp, white-noise std × ≈ √(T/2τ)
    /// at sample period T); unset: the raw measurement. The filtered force is the one the
    /// controller uses: fed forward and, with a robust observer, its known wrench $F_k$
    /// (docs/ROBUST.md, "The known wrench"). Needs `tip_force_feedforward = true` or an observer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip_force_filter: Option<f64>,
    /// S2QT only: the roll damping gain $k_\phi$ (N·m·s/rad, ≥ 0) through the lateral force, for a
    /// centre of mass off the joint line (`smqt_core::control::s2qt`, beyond the paper); unset:
    /// `S2qtController::default_roll_damping` (0 when the line passes through the centre of mass);
    /// 0: exactly Theorem 1's law.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_damping: Option<f64>,
    /// Latency compensation and disturbance estimation around the law (docs/ROBUST.md, keys and
    /// units there; `smqt_core::robust::RobustConfig`); absent: the paper's law alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust: Option<RobustConfig>,
}

/// The allocator and its settings; an unset key takes `AllocatorConfig::default()`'s value (the
/// defaults are written there once, and in scenarios/README.md for the reader).
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AllocatorSpec {
    /// `realtime` (default), `clarabel` or `closed-form`.
    #[serde(default)]
    pub kind: AllocatorKind,
    /// Enforce $|\Gamma_i| \le \lambda_{\max,i}$.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thrust_limits: Option<bool>,
    /// ρ of the soft problem.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rho: Option<f64>,
    /// Residual weights $[F_N, F_E, F_D, M_N, M_E, M_D]$.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual_weights: Option<[f64; 6]>,
    /// Residual tolerance (N, N·m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
    /// Iteration bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_iterations: Option<u32>,
    /// Per-quadrotor objective weights.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<Vec<f64>>,
}

impl AllocatorSpec {
    pub(super) fn check(&self, n: usize) -> Result<(), ScenarioError> {
        // the sizes are checked once, by `crate::config::check_sizes` (in `compile`)
        if let Some(w) = &self.weights {
            if w.len() != n {
                return Err(ScenarioError::new(
                    "allocator.weights",
                    format!("{} weights given, the model has {n} quadrotors", w.len()),
                ));
            }
        }
        // The values are checked once, by `AllocatorConfig::validate` (in `compile`).
        Ok(())
    }

    /// The allocator configuration for `N` quadrotors.
    pub fn config<const N: usize>(&self) -> AllocatorConfig<N> {
        let mut c = AllocatorConfig::<N>::default();
        if let Some(v) = self.thrust_limits {
            c.thrust_limits = v;
        }
        if let Some(v) = self.rho {
            c.rho = v;
        }
        if let Some(w) = self.residual_weights {
            c.residual_weights = Vec6::from_column_slice(&w);
        }
        if let Some(v) = self.tolerance {
            c.tolerance = v;
        }
        if let Some(v) = self.max_iterations {
            c.max_iterations = v;
        }
        if let Some(w) = &self.weights {
            for (dst, src) in c.weights.iter_mut().zip(w.iter()) {
                *dst = *src;
            }
        }
        c
    }
}

/// The per-quadrotor thrust-direction controller (`smqt_core::attitude`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttitudeSpec {
    /// $k_R$, inertia-normalised (s⁻²); default `AttitudeGains::default().k_r`.
    #[serde(default = "default_att_kr")]
    pub k_r: f64,
    /// $k_\omega$, inertia-normalised (s⁻¹); default `AttitudeGains::default().k_omega`.
    #[serde(default = "default_att_kw")]
    pub k_omega: f64,
    /// Quadrotor heading: unset (default) = along the tool's N axis; else a world heading (degrees
    /// from North towards East).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_deg: Option<f64>,
}

fn default_att_kr() -> f64 {
    AttitudeGains::default().k_r
}
fn default_att_kw() -> f64 {
    AttitudeGains::default().k_omega
}

impl Default for AttitudeSpec {
    fn default() -> Self {
        Self {
            k_r: default_att_kr(),
            k_omega: default_att_kw(),
            yaw_deg: None,
        }
    }
}

impl AttitudeSpec {
    pub(super) fn check(&self) -> Result<(), ScenarioError> {
        // The gains are checked once, by `AttitudeParams::validate` (in `compile`).
        if let Some(y) = self.yaw_deg {
            finite("attitude.yaw_deg", y)?;
        }
        Ok(())
    }
    /// The gains.
    pub fn gains(&self) -> AttitudeGains {
        AttitudeGains {
            k_r: self.k_r,
            k_omega: self.k_omega,
        }
    }
    /// The yaw policy.
    pub fn yaw(&self) -> YawPolicy {
        match self.yaw_deg {
            None => YawPolicy::ToolNorth,
            Some(d) => YawPolicy::WorldHeading(d.to_radians()),
        }
    }
}

/// A refused `[controller.robust]` setting, at its key.
pub(crate) fn robust_error(e: &RobustError) -> ScenarioError {
    let key = match e {
        RobustError::ActuationDelay(_) => "actuation_delay",
        RobustError::MaxStep(_) => "max_step",
        RobustError::ObserverGain(_) | RobustError::ObserverTooFast { .. } => "observer_gain",
        RobustError::Limit(key, _) | RobustError::SecondOrder(key, _) => key,
        RobustError::IntegralTooFast { .. } => "observer_integral_gain",
        RobustError::Horizon { .. } => "actuation_delay",
    };
    ScenarioError::from_core(format!("controller.robust.{key}"), e)
}
