//! `[rates]`: the loop rates and the log decimation.

use serde::{Deserialize, Serialize};
use smqt_core::shown::Num;

use super::error::positive;
use super::{ScenarioError, SensorSpec};

/// Loop rates (Hz) and log decimation. Physics must be an integer multiple of every other rate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rates {
    /// Physics step rate (Hz); default 1000.
    #[serde(default = "default_physics")]
    pub physics: f64,
    /// Attitude (thrust-direction) control rate (Hz); default 500.
    #[serde(default = "default_attitude_rate")]
    pub attitude: f64,
    /// Tool control (controller + allocator) rate (Hz); default 200.
    #[serde(default = "default_control")]
    pub control: f64,
    /// Record one frame every this many tool ticks (≥ 1); default 1.
    #[serde(default = "default_decimation")]
    pub log_decimation: u32,
}

fn default_physics() -> f64 {
    1000.0
}
fn default_attitude_rate() -> f64 {
    500.0
}
fn default_control() -> f64 {
    200.0
}
fn default_decimation() -> u32 {
    1
}

impl Default for Rates {
    fn default() -> Self {
        Self {
            physics: default_physics(),
            attitude: default_attitude_rate(),
            control: default_control(),
            log_decimation: default_decimation(),
        }
    }
}

/// The ratio `physics / rate` as a whole number, or an error naming `path`.
pub fn steps_per(physics: f64, rate: f64, path: &str) -> Result<u64, ScenarioError> {
    let ratio = physics / rate;
    let k = ratio.round();
    if k < 1.0 || (ratio - k).abs() > 1e-9 * ratio.max(1.0) {
        return Err(ScenarioError::new(
            path,
            format!(
                "{} Hz must divide the physics rate {} Hz (physics / rate = {}; \
                 the physics rate must be at least this rate and an integer multiple of it)",
                Num(rate),
                Num(physics),
                Num(ratio)
            ),
        ));
    }
    Ok(k as u64)
}

impl Rates {
    pub(super) fn check(&self, sensors: &SensorSpec) -> Result<(), ScenarioError> {
        positive("rates.physics", self.physics)?;
        positive("rates.attitude", self.attitude)?;
        positive("rates.control", self.control)?;
        if self.log_decimation == 0 {
            return Err(ScenarioError::new(
                "rates.log_decimation",
                "must be ≥ 1 (got 0)",
            ));
        }
        if self.physics < self.attitude {
            return Err(ScenarioError::new(
                "rates.physics",
                format!(
                    "must be ≥ the attitude rate ({} Hz) (got {} Hz)",
                    Num(self.attitude),
                    Num(self.physics)
                ),
            ));
        }
        if self.physics < self.control {
            return Err(ScenarioError::new(
                "rates.physics",
                format!(
                    "must be ≥ the control rate ({} Hz) (got {} Hz)",
                    Num(self.control),
                    Num(self.physics)
                ),
            ));
        }
        steps_per(self.physics, self.attitude, "rates.attitude")?;
        steps_per(self.physics, self.control, "rates.control")?;
        if self.physics < sensors.rate {
            return Err(ScenarioError::new(
                "sensors.rate",
                format!(
                    "must be ≤ the physics rate ({} Hz) (got {} Hz)",
                    Num(self.physics),
                    Num(sensors.rate)
                ),
            ));
        }
        steps_per(self.physics, sensors.rate, "sensors.rate")?;
        Ok(())
    }
    /// Physics step (s).
    pub fn dt(&self) -> f64 {
        1.0 / self.physics
    }
}
