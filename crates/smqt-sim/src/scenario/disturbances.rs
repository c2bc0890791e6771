//! `[disturbances]`: tip-force pulses, wind and gusts, drag, contact (the file format; the
//! run-time profiles are `crate::disturbance`).

use serde::{Deserialize, Serialize};

use super::error::{finite, finite3, non_negative, positive};
use super::{v3, ScenarioError};
use crate::plant::{ContactSurface, DragCoefficients, PlantKind};

/// A trapezoidal tip-force pulse: ramps from 0 to `force` over `ramp` starting at `start`, holds
/// for `hold`, ramps back to 0 over `ramp`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TipForceSpec {
    /// Start of the ramp-up (s).
    pub start: f64,
    /// Ramp time (s), ≥ 0 (0 = a step); default 0.
    #[serde(default)]
    pub ramp: f64,
    /// Time at full force (s), > 0.
    pub hold: f64,
    /// The force at the tool tip, world (N).
    pub force: [f64; 3],
}

/// A discrete "1 − cos" gust: $w(t) = \tfrac12 w_{peak}(1 - \cos(2\pi (t - t_s)/T))$ on $[t_s, t_s + T]$.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GustSpec {
    /// Start time (s).
    pub start: f64,
    /// Duration T (s), > 0.
    pub duration: f64,
    /// Peak wind velocity, world (m/s).
    pub peak: [f64; 3],
}

/// Steady wind plus gusts.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindSpec {
    /// Steady wind velocity, world (m/s); default zero.
    #[serde(default)]
    pub steady: [f64; 3],
    /// Discrete gusts, added to the steady wind.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gusts: Vec<GustSpec>,
}

/// Aerodynamic drag, $f = -(c_{lin} + c_{quad}|v - w|)(v - w)$ per body (see
/// `crate::disturbance::DragCoefficients`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DragSpec {
    /// Each quadrotor, linear (N·s/m); default 0.1.
    #[serde(default = "default_quad_lin")]
    pub quad_linear: f64,
    /// Each quadrotor, quadratic (N·s²/m²); default 0.05 (about 1 N at 4 m/s relative air speed).
    #[serde(default = "default_quad_quad")]
    pub quad_quadratic: f64,
    /// The tool, linear (N·s/m); default 0.02.
    #[serde(default = "default_tool_lin")]
    pub tool_linear: f64,
    /// The tool, quadratic (N·s²/m²); default 0.01.
    #[serde(default = "default_tool_quad")]
    pub tool_quadratic: f64,
}

fn default_quad_lin() -> f64 {
    0.1
}
fn default_quad_quad() -> f64 {
    0.05
}
fn default_tool_lin() -> f64 {
    0.02
}
fn default_tool_quad() -> f64 {
    0.01
}

impl Default for DragSpec {
    fn default() -> Self {
        Self {
            quad_linear: default_quad_lin(),
            quad_quadratic: default_quad_quad(),
            tool_linear: default_tool_lin(),
            tool_quadratic: default_tool_quad(),
        }
    }
}

impl DragSpec {
    pub(super) fn to_coefficients(self) -> DragCoefficients {
        DragCoefficients {
            quad_linear: self.quad_linear,
            quad_quadratic: self.quad_quadratic,
            tool_linear: self.tool_linear,
            tool_quadratic: self.tool_quadratic,
        }
    }
}

/// A rigid plane the tool tip can push on (rapier engine only).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// A point on the plane, world (m).
    pub point: [f64; 3],
    /// Normal pointing towards the tool (free side), world; normalised.
    pub normal: [f64; 3],
    /// Coulomb friction (–); default 0.3.
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Radius of the tip's ball collider (m); default 0.01.
    #[serde(default = "default_tip_radius")]
    pub tip_radius: f64,
}

fn default_friction() -> f64 {
    0.3
}
fn default_tip_radius() -> f64 {
    0.01
}

impl ContactSpec {
    pub(super) fn to_surface(self) -> ContactSurface {
        let n = v3(&self.normal);
        ContactSurface {
            point: v3(&self.point),
            normal: n / n.norm(),
            friction: self.friction,
            tip_radius: self.tip_radius,
        }
    }
}

/// Tip forces, wind, drag and contact.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSpec {
    /// Tip-force pulses (summed); default none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tip_force: Vec<TipForceSpec>,
    /// Wind (default calm).
    #[serde(default)]
    pub wind: WindSpec,
    /// Drag coefficients.
    #[serde(default)]
    pub drag: DragSpec,
    /// Rigid contact surface (rapier only); default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact: Option<ContactSpec>,
}

impl DisturbanceSpec {
    pub(super) fn check(&self, engine: PlantKind) -> Result<(), ScenarioError> {
        for (i, p) in self.tip_force.iter().enumerate() {
            let b = format!("disturbances.tip_force[{i}]");
            finite(&format!("{b}.start"), p.start)?;
            non_negative(&format!("{b}.ramp"), p.ramp)?;
            positive(&format!("{b}.hold"), p.hold)?;
            finite3(&format!("{b}.force"), &p.force)?;
        }
        finite3("disturbances.wind.steady", &self.wind.steady)?;
        for (i, g) in self.wind.gusts.iter().enumerate() {
            let b = format!("disturbances.wind.gusts[{i}]");
            finite(&format!("{b}.start"), g.start)?;
            positive(&format!("{b}.duration"), g.duration)?;
            finite3(&format!("{b}.peak"), &g.peak)?;
        }
        let d = &self.drag;
        non_negative("disturbances.drag.quad_linear", d.quad_linear)?;
        non_negative("disturbances.drag.quad_quadratic", d.quad_quadratic)?;
        non_negative("disturbances.drag.tool_linear", d.tool_linear)?;
        non_negative("disturbances.drag.tool_quadratic", d.tool_quadratic)?;
        if let Some(c) = &self.contact {
            if engine != PlantKind::Rapier {
                return Err(ScenarioError::new(
                    "disturbances.contact",
                    "a contact surface needs engine = \"rapier\"",
                ));
            }
            finite3("disturbances.contact.point", &c.point)?;
            finite3("disturbances.contact.normal", &c.normal)?;
            if v3(&c.normal).norm() < 1e-9 {
                return Err(ScenarioError::new(
                    "disturbances.contact.normal",
                    "must be non-zero",
                ));
            }
            non_negative("disturbances.contact.friction", c.friction)?;
            positive("disturbances.contact.tip_radius", c.tip_radius)?;
        }
        Ok(())
    }

    /// The wind and the drag against the bounds the run can integrate, each refused at its own
    /// key (not later at `[plant]`, where the dry control period found the overflow):
    /// - a tip-force pulse with $|F|\,\Delta t / m > $ `plant.max_speed` would do so within one
    ///   physics step;
    /// - a wind (steady, or steady plus a gust's peak) faster than `plant.max_speed` would push
    ///   the bodies past the speed bound the run stops at;
    /// - drag $F = -(c_{lin} + c_{quad} s)\,v_{rel}$ on a body of mass $m$ decays its relative
    ///   speed at the rate $\lambda = (c_{lin} + c_{quad} s)/m$; the physics step $\Delta t$
    ///   applies it as an explicit force, which is stable only for $\lambda \Delta t < 2$ and
    ///   faithful for $\lambda \Delta t \le 1$. Checked at the largest relative speed the run
    ///   admits, $s = $ `plant.max_speed` + the fastest wind, for the lightest quadrotor and for
    ///   the tool. The defaults give $\lambda \Delta t \approx 10^{-1}$.
    pub(super) fn check_against(
        &self,
        max_speed: f64,
        physics_dt: f64,
        quad_mass_min: f64,
        tool_mass: f64,
        mass_total: f64,
    ) -> Result<(), ScenarioError> {
        use smqt_core::shown::Num;
        // a tip-force pulse that alone would push the whole system past plant.max_speed within
        // one physics step (|F| dt / m): the run could only stop as diverged at its onset
        for (i, p) in self.tip_force.iter().enumerate() {
            let f = v3(&p.force).norm();
            if f * physics_dt / mass_total > max_speed {
                return Err(ScenarioError::new(
                    format!("disturbances.tip_force[{i}].force"),
                    format!(
                        "a force of {} N would push the tool ({} kg with its quadrotors) past \
                         plant.max_speed = {} m/s within one physics step; the run could only \
                         stop as diverged",
                        Num(f),
                        Num(mass_total),
                        Num(max_speed)
                    ),
                ));
            }
        }
        let norm = |a: &[f64; 3]| v3(a).norm();
        let steady = norm(&self.wind.steady);
        let mut winds = vec![("disturbances.wind.steady".to_string(), steady)];
        for (i, g) in self.wind.gusts.iter().enumerate() {
            let w = v3(&self.wind.steady) + v3(&g.peak);
            winds.push((format!("disturbances.wind.gusts[{i}].peak"), w.norm()));
        }
        let mut fastest = 0.0_f64;
        for (key, w) in &winds {
            if *w > max_speed {
                return Err(ScenarioError::new(
                    key,
                    format!(
                        "a wind of {} m/s is faster than plant.max_speed = {} m/s, the speed the \
                         run stops at; raise plant.max_speed to admit it",
                        Num(*w),
                        Num(max_speed)
                    ),
                ));
            }
            fastest = fastest.max(*w);
        }
        let s = max_speed + fastest;
        let d = &self.drag;
        for (lin_key, quad_key, lin, quad, body, m) in [
            (
                "disturbances.drag.quad_linear",
                "disturbances.drag.quad_quadratic",
                d.quad_linear,
                d.quad_quadratic,
                "the lightest quadrotor",
                quad_mass_min,
            ),
            (
                "disturbances.drag.tool_linear",
                "disturbances.drag.tool_quadratic",
                d.tool_linear,
                d.tool_quadratic,
                "the tool",
                tool_mass,
            ),
        ] {
            // the two parts of λ Δt; the key named is the larger one's
            let (lin_part, quad_part) = (lin / m * physics_dt, quad * s / m * physics_dt);
            let key = if lin_part >= quad_part {
                lin_key
            } else {
                quad_key
            };
            let total = lin_part + quad_part;
            if total > 1.0 {
                return Err(ScenarioError::new(
                    key,
                    format!(
                        "drag this strong stops {body} ({} kg) within one physics step: \
                         (c_lin + c_quad s) dt / m = {} > 1 at s = {} m/s (plant.max_speed plus \
                         the fastest wind), which the explicit step cannot integrate; lower it, \
                         or raise rates.physics",
                        Num(m),
                        Num(total),
                        Num(s)
                    ),
                ));
            }
        }
        Ok(())
    }
}
