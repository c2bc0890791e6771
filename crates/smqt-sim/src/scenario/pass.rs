//! `[pass]`: optional pass criteria (degrees in the file, radians in `crate::metrics::Criteria`).

use serde::{Deserialize, Serialize};

use super::error::{finite, non_negative, positive};
use super::ScenarioError;

/// Pass criteria, checked by `crate::metrics::Metrics::check` on frames with `t ≥ after`.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PassCriteria {
    /// Ignore frames before this time (s), e.g. an initial transient; default 0.
    #[serde(default)]
    pub after: f64,
    /// Largest RMS tip error (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_tip_rms: Option<f64>,
    /// Largest tip error (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_tip_error: Option<f64>,
    /// Largest attitude error (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_attitude_error_deg: Option<f64>,
    /// Largest joint swing (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_swing_deg: Option<f64>,
    /// Smallest cone margin (degrees; negative allows excursions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_cone_margin_deg: Option<f64>,
    /// Largest number of tool ticks whose allocation was not `optimal`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_infeasible_ticks: Option<u64>,
}

impl PassCriteria {
    /// The criteria in SI units (degrees → radians), for `crate::metrics::Metrics::check`.
    pub fn criteria(&self) -> crate::metrics::Criteria {
        crate::metrics::Criteria {
            after: self.after,
            max_tip_rms: self.max_tip_rms,
            max_tip_error: self.max_tip_error,
            max_attitude_error: self.max_attitude_error_deg.map(f64::to_radians),
            max_swing: self.max_swing_deg.map(f64::to_radians),
            min_cone_margin: self.min_cone_margin_deg.map(f64::to_radians),
            max_infeasible_ticks: self.max_infeasible_ticks,
        }
    }

    pub(super) fn check(&self) -> Result<(), ScenarioError> {
        non_negative("pass.after", self.after)?;
        for (name, v) in [
            ("max_tip_rms", self.max_tip_rms),
            ("max_tip_error", self.max_tip_error),
            ("max_attitude_error_deg", self.max_attitude_error_deg),
            ("max_swing_deg", self.max_swing_deg),
        ] {
            if let Some(v) = v {
                positive(&format!("pass.{name}"), v)?;
            }
        }
        if let Some(v) = self.min_cone_margin_deg {
            finite("pass.min_cone_margin_deg", v)?;
        }
        Ok(())
    }
}
