//! `[plant]`: cone enforcement, runaway limits and the loop's divergence bounds.

use serde::{Deserialize, Serialize};

use super::error::{non_negative, positive};
use super::ScenarioError;
use crate::plant::{ConeLimitParams, RunawayLimits};

/// Plant options.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    /// Cone-limit spring natural frequency (Hz); default 40 (rapier only).
    #[serde(default = "default_cone_hz")]
    pub cone_limit_hz: f64,
    /// Cone-limit damping ratio; default 1.
    #[serde(default = "default_cone_zeta")]
    pub cone_limit_damping: f64,
    /// Runaway bound on any body's |position| (m); default 1e4.
    #[serde(default = "default_max_pos")]
    pub max_position: f64,
    /// Runaway bound on any body's |velocity| (m/s); default 1e3.
    #[serde(default = "default_max_speed")]
    pub max_speed: f64,
    /// Runaway bound on any body's |angular velocity| (rad/s); default 1e3.
    #[serde(default = "default_max_rate")]
    pub max_angular_rate: f64,
    /// The runner stops with a divergence error when the tip error exceeds this (m); default 5.
    #[serde(default = "default_max_tip_error")]
    pub max_tip_error: f64,
    /// The runner stops when the tool tilts more than this from the reference (degrees): the
    /// angle between $R_0 e_3$ and $R_d e_3$; default 75.
    #[serde(default = "default_max_tilt")]
    pub max_tilt_deg: f64,
}

fn default_cone_hz() -> f64 {
    ConeLimitParams::default().frequency_hz
}
fn default_cone_zeta() -> f64 {
    ConeLimitParams::default().damping_ratio
}
fn default_max_pos() -> f64 {
    RunawayLimits::default().max_position
}
fn default_max_speed() -> f64 {
    RunawayLimits::default().max_speed
}
fn default_max_rate() -> f64 {
    RunawayLimits::default().max_angular_rate
}
fn default_max_tip_error() -> f64 {
    5.0
}
fn default_max_tilt() -> f64 {
    75.0
}

impl Default for PlantSpec {
    fn default() -> Self {
        Self {
            cone_limit_hz: default_cone_hz(),
            cone_limit_damping: default_cone_zeta(),
            max_position: default_max_pos(),
            max_speed: default_max_speed(),
            max_angular_rate: default_max_rate(),
            max_tip_error: default_max_tip_error(),
            max_tilt_deg: default_max_tilt(),
        }
    }
}

impl PlantSpec {
    pub(super) fn check(&self) -> Result<(), ScenarioError> {
        positive("plant.cone_limit_hz", self.cone_limit_hz)?;
        non_negative("plant.cone_limit_damping", self.cone_limit_damping)?;
        positive("plant.max_position", self.max_position)?;
        positive("plant.max_speed", self.max_speed)?;
        positive("plant.max_angular_rate", self.max_angular_rate)?;
        positive("plant.max_tip_error", self.max_tip_error)?;
        positive("plant.max_tilt_deg", self.max_tilt_deg)
    }
}
