//! `[sensors]`: motion capture, onboard attitude and rate, tip force sensing.

use serde::{Deserialize, Serialize};

use super::error::{non_negative, positive};
use super::ScenarioError;

/// Motion capture (tool and quadrotor poses and velocities), onboard attitude/rate, tip force.
///
/// Noise is zero-mean Gaussian, independent per component, drawn from a ChaCha8 stream seeded by
/// the scenario seed. Attitude noise is a rotation $\exp(S(\eta))$ with $\eta \sim N(0, \sigma^2 I)$
/// applied in the body frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// Master switch for every noise below (default true).
    #[serde(default = "yes")]
    pub noise: bool,
    /// Motion-capture rate (Hz); default 200. Must divide the physics rate.
    #[serde(default = "default_mocap_rate")]
    pub rate: f64,
    /// Motion-capture latency (s), ≥ 0; default 0.005. Rounded to whole physics steps.
    #[serde(default = "default_latency")]
    pub latency: f64,
    /// Position noise std (m); default 0.0005.
    #[serde(default = "default_pos_std")]
    pub position_std: f64,
    /// Velocity noise std (m/s); default 0.005.
    #[serde(default = "default_vel_std")]
    pub velocity_std: f64,
    /// Attitude noise std (degrees); default 0.1.
    #[serde(default = "default_att_std")]
    pub attitude_std_deg: f64,
    /// Angular-velocity noise std (rad/s); default 0.01.
    #[serde(default = "default_omega_std")]
    pub omega_std: f64,
    /// Onboard (IMU) quadrotor attitude noise std (degrees), at the attitude rate, no latency;
    /// default 0.2.
    #[serde(default = "default_imu_att_std")]
    pub imu_attitude_std_deg: f64,
    /// Onboard gyro noise std (rad/s); default 0.02.
    #[serde(default = "default_gyro_std")]
    pub gyro_std: f64,
    /// Tip force sensor noise std (N), sampled with the motion capture; default 0.1.
    #[serde(default = "default_force_std")]
    pub force_std: f64,
}

fn yes() -> bool {
    true
}
fn default_mocap_rate() -> f64 {
    200.0
}
fn default_latency() -> f64 {
    0.005
}
fn default_pos_std() -> f64 {
    0.0005
}
fn default_vel_std() -> f64 {
    0.005
}
fn default_att_std() -> f64 {
    0.1
}
fn default_omega_std() -> f64 {
    0.01
}
fn default_imu_att_std() -> f64 {
    0.2
}
fn default_gyro_std() -> f64 {
    0.02
}
fn default_force_std() -> f64 {
    0.1
}

impl Default for SensorSpec {
    fn default() -> Self {
        Self {
            noise: true,
            rate: default_mocap_rate(),
            latency: default_latency(),
            position_std: default_pos_std(),
            velocity_std: default_vel_std(),
            attitude_std_deg: default_att_std(),
            omega_std: default_omega_std(),
            imu_attitude_std_deg: default_imu_att_std(),
            gyro_std: default_gyro_std(),
            force_std: default_force_std(),
        }
    }
}

impl SensorSpec {
    /// Perfect sensing: no noise, no latency, at `rate` Hz.
    pub fn ideal(rate: f64) -> Self {
        Self {
            noise: false,
            rate,
            latency: 0.0,
            ..Self::default()
        }
    }

    pub(super) fn check(&self) -> Result<(), ScenarioError> {
        positive("sensors.rate", self.rate)?;
        non_negative("sensors.latency", self.latency)?;
        non_negative("sensors.position_std", self.position_std)?;
        non_negative("sensors.velocity_std", self.velocity_std)?;
        non_negative("sensors.attitude_std_deg", self.attitude_std_deg)?;
        non_negative("sensors.omega_std", self.omega_std)?;
        non_negative("sensors.imu_attitude_std_deg", self.imu_attitude_std_deg)?;
        non_negative("sensors.gyro_std", self.gyro_std)?;
        non_negative("sensors.force_std", self.force_std)
    }

    /// Noise no larger than the bounds the run stops at (`[plant]`): a position noise σ above
    /// `plant.max_position` (or a speed or rate noise above its bound) puts a typical
    /// measurement beyond the bound, and the run cannot but fail, which `check` must say before
    /// `run` finds it; raising the bound in `[plant]` admits the noise. An angle noise above
    /// 180° is no longer a noise on an angle. (The bounds are the plant's own, not the tip-error
    /// bound: a noise above `plant.max_tip_error` is a legitimate way to make a run fail, which a
    /// study may ask for.)
    pub(super) fn check_against(&self, plant: &super::PlantSpec) -> Result<(), ScenarioError> {
        use smqt_core::shown::Num;
        let pairs = [
            (
                "sensors.position_std",
                self.position_std,
                "plant.max_position",
                plant.max_position,
                "m",
            ),
            (
                "sensors.velocity_std",
                self.velocity_std,
                "plant.max_speed",
                plant.max_speed,
                "m/s",
            ),
            (
                "sensors.omega_std",
                self.omega_std,
                "plant.max_angular_rate",
                plant.max_angular_rate,
                "rad/s",
            ),
            (
                "sensors.gyro_std",
                self.gyro_std,
                "plant.max_angular_rate",
                plant.max_angular_rate,
                "rad/s",
            ),
        ];
        for (key, std, bound_key, bound, unit) in pairs {
            if std > bound {
                return Err(ScenarioError::new(
                    key,
                    format!(
                        "must be at most {bound_key} = {} {unit} (got {}): noise beyond the bound \
                         the run stops at; raise {bound_key} to admit it",
                        Num(bound),
                        Num(std)
                    ),
                ));
            }
        }
        for (key, std) in [
            ("sensors.attitude_std_deg", self.attitude_std_deg),
            ("sensors.imu_attitude_std_deg", self.imu_attitude_std_deg),
        ] {
            if std > 180.0 {
                return Err(ScenarioError::new(
                    key,
                    format!(
                        "must be at most 180 deg (got {}): an angle noise beyond half a turn is \
                         not a noise on an angle",
                        Num(std)
                    ),
                ));
            }
        }
        Ok(())
    }
}
