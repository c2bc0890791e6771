//! Disturbances: tip-force profiles, wind (steady + discrete gusts) and aerodynamic drag.
//!
//! Every profile is a pure function of time. World frame NED, SI units.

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

use crate::plant::{DisturbanceInput, SimError};

/// One segment of a tip-force profile: a force (world, N) that ramps up from 0 at `start` over
/// `rise` seconds, is held, and (if `end` is set) ramps back to 0 from `end` over `fall` seconds.
/// `rise = 0` / `fall = 0` give steps. Fig. 6 of the paper: steps along N, E and D.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceSegment {
    /// Onset time (s).
    pub start: Real,
    /// Ramp-up time (s), ≥ 0; 0 is a step.
    #[serde(default)]
    pub rise: Real,
    /// Time the ramp-down begins (s), ≥ `start + rise`; `None`: held to the end.
    #[serde(default)]
    pub end: Option<Real>,
    /// Ramp-down time (s), ≥ 0; 0 is a step.
    #[serde(default)]
    pub fall: Real,
    /// Full force, world frame NED (N).
    pub force: Vec3,
}

impl ForceSegment {
    /// Shape factor in [0, 1] at time `t` (s).
    pub fn factor(&self, t: Real) -> Real {
        if t < self.start {
            return 0.0;
        }
        let up = if self.rise > 0.0 {
            ((t - self.start) / self.rise).min(1.0)
        } else {
            1.0
        };
        let down = match self.end {
            None => 1.0,
            Some(end) if t < end => 1.0,
            Some(end) => {
                if self.fall > 0.0 {
                    (1.0 - (t - end) / self.fall).max(0.0)
                } else {
                    0.0
                }
            }
        };
        up.min(down)
    }
    /// The force at time `t` (world, N).
    pub fn at(&self, t: Real) -> Vec3 {
        self.force * self.factor(t)
    }
}

/// A tip-force profile: the sum of its segments.
#[derive(Clone, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TipForceProfile {
    /// The segments (summed).
    #[serde(default)]
    pub segments: Vec<ForceSegment>,
}

impl TipForceProfile {
    /// The tip force at time `t` (world, N).
    pub fn at(&self, t: Real) -> Vec3 {
        self.segments.iter().map(|s| s.at(t)).sum()
    }
}

/// A discrete (1 − cos) gust: $w(t) = \tfrac{A}{2}\left(1 - \cos\frac{2\pi (t - t_0)}{T}\right)$ for
/// $t_0 \le t \le t_0 + T$, zero otherwise (peak $A$ at mid-gust).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gust {
    /// Start time $t_0$ (s).
    pub start: Real,
    /// Duration $T$ (s), > 0.
    pub duration: Real,
    /// Peak wind velocity $A$, world frame (m/s).
    pub amplitude: Vec3,
}

impl Gust {
    /// Gust wind velocity at `t` (world, m/s).
    pub fn at(&self, t: Real) -> Vec3 {
        let s = t - self.start;
        if s < 0.0 || s > self.duration || self.duration <= 0.0 {
            return Vec3::zeros();
        }
        self.amplitude * (0.5 * (1.0 - (2.0 * core::f64::consts::PI * s / self.duration).cos()))
    }
}

/// Wind: steady plus discrete gusts (world frame).
#[derive(Clone, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindConfig {
    /// Steady wind velocity, world (m/s).
    #[serde(default = "zero_vec")]
    pub steady: Vec3,
    /// Gusts (summed on top of the steady wind).
    #[serde(default)]
    pub gusts: Vec<Gust>,
}

fn zero_vec() -> Vec3 {
    Vec3::zeros()
}

impl WindConfig {
    /// Wind velocity at `t` (world, m/s).
    pub fn at(&self, t: Real) -> Vec3 {
        self.steady + self.gusts.iter().map(|g| g.at(t)).sum::<Vec3>()
    }
}

/// All disturbances of a scenario. The drag coefficients go to the plant
/// ([`crate::plant::PlantConfig::drag`]); the profiles are sampled with [`Self::input_at`].
#[derive(Clone, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DisturbanceConfig {
    /// Force at the tool tip.
    pub tip_force: TipForceProfile,
    /// Wind.
    pub wind: WindConfig,
    /// Drag coefficients.
    pub drag: DragCoefficients,
}

impl DisturbanceConfig {
    /// The plant inputs at time `t` (s).
    pub fn input_at(&self, t: Real) -> DisturbanceInput {
        DisturbanceInput {
            tip_force_world: self.tip_force.at(t),
            wind_world: self.wind.at(t),
        }
    }

    /// Checks every value; the error names the field (e.g. `disturbance.wind.gusts[1].duration`).
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |field: String, reason: &str| SimError::InvalidConfig {
            field: "disturbance",
            reason: format!("{field}: {reason}"),
        };
        let fin = |v: &Vec3| v.iter().all(|x| x.is_finite());
        for (k, s) in self.tip_force.segments.iter().enumerate() {
            let f = |n: &str| format!("disturbance.tip_force.segments[{k}].{n}");
            if !s.start.is_finite() {
                return Err(bad(f("start"), "must be finite"));
            }
            if !(s.rise.is_finite() && s.rise >= 0.0) {
                return Err(bad(f("rise"), "must be finite and >= 0"));
            }
            if !(s.fall.is_finite() && s.fall >= 0.0) {
                return Err(bad(f("fall"), "must be finite and >= 0"));
            }
            if let Some(end) = s.end {
                if !(end.is_finite() && end >= s.start + s.rise) {
                    return Err(bad(f("end"), "must be finite and >= start + rise"));
                }
            }
            if !fin(&s.force) {
                return Err(bad(f("force"), "must be finite"));
            }
        }
        if !fin(&self.wind.steady) {
            return Err(bad("disturbance.wind.steady".into(), "must be finite"));
        }
        for (k, g) in self.wind.gusts.iter().enumerate() {
            let f = |n: &str| format!("disturbance.wind.gusts[{k}].{n}");
            if !g.start.is_finite() {
                return Err(bad(f("start"), "must be finite"));
            }
            if !(g.duration.is_finite() && g.duration > 0.0) {
                return Err(bad(f("duration"), "must be finite and > 0"));
            }
            if !fin(&g.amplitude) {
                return Err(bad(f("amplitude"), "must be finite"));
            }
        }
        let d = &self.drag;
        for (name, v) in [
            ("quad_linear", d.quad_linear),
            ("quad_quadratic", d.quad_quadratic),
            ("tool_linear", d.tool_linear),
            ("tool_quadratic", d.tool_quadratic),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(
                    format!("disturbance.drag.{name}"),
                    "must be finite and >= 0",
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn steps_and_ramps_sum() {
        let p = TipForceProfile {
            segments: vec![
                ForceSegment {
                    start: 1.0,
                    rise: 0.0,
                    end: Some(3.0),
                    fall: 0.0,
                    force: Vec3::new(2.0, 0.0, 0.0),
                },
                ForceSegment {
                    start: 2.0,
                    rise: 1.0,
                    end: None,
                    fall: 0.0,
                    force: Vec3::new(0.0, 0.0, -4.0),
                },
            ],
        };
        assert_eq!(p.at(0.5), Vec3::zeros());
        assert_eq!(p.at(1.0), Vec3::new(2.0, 0.0, 0.0));
        assert_relative_eq!(p.at(2.5), Vec3::new(2.0, 0.0, -2.0), epsilon = 1e-12);
        assert_relative_eq!(p.at(3.5), Vec3::new(0.0, 0.0, -4.0), epsilon = 1e-12);
    }

    #[test]
    fn gust_is_one_minus_cos() {
        let g = Gust {
            start: 1.0,
            duration: 2.0,
            amplitude: Vec3::new(0.0, 6.0, 0.0),
        };
        assert_eq!(g.at(0.9), Vec3::zeros());
        assert_relative_eq!(g.at(2.0), Vec3::new(0.0, 6.0, 0.0), epsilon = 1e-12);
        assert_relative_eq!(g.at(1.5), Vec3::new(0.0, 3.0, 0.0), epsilon = 1e-12);
        assert_eq!(g.at(3.1), Vec3::zeros());
        let w = WindConfig {
            steady: Vec3::new(1.0, 0.0, 0.0),
            gusts: vec![g],
        };
        assert_relative_eq!(w.at(2.0), Vec3::new(1.0, 6.0, 0.0), epsilon = 1e-12);
    }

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
    }

    #[test]
    fn deserializes_and_validates() {
        let json = r#"{"tip_force":{"segments":[{"start":1.0,"force":[0.0,2.0,0.0]}]},
                       "wind":{"gusts":[{"start":0.0,"duration":-1.0,"amplitude":[1,0,0]}]}}"#;
        let c: DisturbanceConfig = serde_json::from_str(json).unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("disturbance.wind.gusts[0].duration"), "{e}");
    }
}
