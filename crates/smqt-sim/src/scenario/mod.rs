//! Scenario descriptions (serde; TOML files for the CLI): model, controller and gains, allocator,
//! attitude control, reference, initial condition, disturbances, sensors, rates, plant options,
//! duration, seed and optional pass criteria.
//!
//! Every struct is `#[serde(deny_unknown_fields)]`: a misspelt key is an error, not a silent
//! default. Every default is stated beside its field with its unit. Angles in scenario files are in
//! **degrees** and say so in the key (`phi_deg`, `attitude_deg`); everything else is SI (m, s, N,
//! Hz). Attitudes are given as `[roll, pitch, yaw]` in degrees, Z-Y-X convention:
//! $R = R_z(\psi) R_y(\theta) R_x(\phi)$ (tool → world, NED).
//!
//! [`Scenario::validate`] checks every value and returns a [`ScenarioError`] whose `path` names the
//! field (`rates.physics`, `disturbances.tip_force[1].duration`, `model.quadrotors[0].mass`, …).
//!
//! ```
//! let s = smqt_sim::scenario::builtin("s2qt-rectangle").unwrap();
//! s.validate().unwrap();
//! let text = s.to_toml_string().unwrap();
//! let back = smqt_sim::scenario::Scenario::from_toml_str(&text).unwrap();
//! assert_eq!(s, back);
//! ```

use serde::{Deserialize, Serialize};
use smqt_core::{Rot3, Vec3};

use crate::plant::{ConeLimitParams, PlantConfig, PlantKind, RunawayLimits};

mod builtins;
mod compile;
mod control;
pub mod diagnostic;
mod disturbances;
mod error;
mod mismatch;
mod model;
mod pass;
mod plant;
mod rates;
mod reference;
mod sensors;
#[cfg(test)]
mod tests;

pub use crate::config::{
    same_type, AllocatorChoice, AllocatorKind, AttitudeConfig, CompiledScenario, ControllerConfig,
    ControllerKind, DivergenceBounds, PlantModel, Reference, RunConfig, Timing, ToolLaw,
};
pub use crate::error::ScenarioError;

/// The longest run accepted without an explicit `max_duration` (s): one hour, i.e. 720 000
/// frames at the default 200 Hz control rate, about 1.5 GB of MCAP log for three quadrotors.
pub const DEFAULT_MAX_DURATION: f64 = 3600.0;

pub use builtins::*;
pub use control::*;
pub use disturbances::*;
pub use mismatch::MismatchSpec;
pub use model::*;
pub use pass::*;
pub use plant::*;
pub use rates::*;
pub use reference::*;
pub use sensors::*;

fn v3(a: &[f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// The comment `Scenario::to_commented_toml` puts before a section.
fn section_comment(section: &str) -> Option<&'static str> {
    Some(match section {
        "model" => "The model: a preset with overrides (masses kg, lengths m, angles deg).",
        "controller" => "The tool controller (s2qt: Theorem 1, s3qt: Theorem 2) and its gains.",
        "allocator" => "The thrust allocator (the SOCP (6)-(7)) and its settings.",
        "attitude" => "Each quadrotor's thrust-direction controller (inertia-normalised gains).",
        "reference" => "The tool-tip reference (world NED, m; attitudes [roll, pitch, yaw] deg).",
        "initial" => "The initial offset from the reference at t = 0.",
        "disturbances" => "Tip-force pulses (N), wind and gusts (m/s), drag, contact.",
        "sensors" => "Motion capture, onboard attitude and force sensing (rates Hz, noise std).",
        "rates" => "Loop rates (Hz); physics must be a whole multiple of the others.",
        "plant" => "Plant options: cone enforcement, runaway limits, divergence bounds.",
        "pass" => "Pass criteria, checked on the frames with t >= after.",
        "mismatch" => "The plant's true model: how it differs from the controller's [model].",
        _ => return None,
    })
}

/// `[roll, pitch, yaw]` in degrees (Z-Y-X) → rotation (tool → world).
pub fn attitude_from_deg(rpy_deg: &[f64; 3]) -> Rot3 {
    Rot3::from_euler_angles(
        rpy_deg[0].to_radians(),
        rpy_deg[1].to_radians(),
        rpy_deg[2].to_radians(),
    )
}

/// One closed-loop run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name (default `custom`).
    #[serde(default = "default_name")]
    pub name: String,
    /// Free text (default empty).
    #[serde(default)]
    pub description: String,
    /// Simulated duration (s), > 0. Required. At least one control period (1 / `rates.control`)
    /// and at most `max_duration`.
    pub duration: f64,
    /// The longest `duration` accepted (s); default [`DEFAULT_MAX_DURATION`] (one hour, about
    /// 1.5 GB of log for three quadrotors at 200 Hz). A longer run is an explicit choice: set
    /// this to at least the duration (the CLI's `--duration` is checked against it too).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_duration: Option<f64>,
    /// Seed of every random draw (sensor noise); default 0.
    #[serde(default)]
    pub seed: u64,
    /// Physics engine: `rapier` (default) or `reduced`.
    #[serde(default)]
    pub engine: PlantKind,
    /// The model. Required (at least `preset`).
    pub model: ModelSpec,
    /// The tool controller (default: S2QT for two quadrotors, S3QT otherwise, default gains).
    #[serde(default)]
    pub controller: ControllerSpec,
    /// The thrust allocator (default: real-time SOCP).
    #[serde(default)]
    pub allocator: AllocatorSpec,
    /// The per-quadrotor thrust-direction (attitude) controller.
    #[serde(default)]
    pub attitude: AttitudeSpec,
    /// The tool-tip reference. Required.
    pub reference: ReferenceSpec,
    /// Initial condition relative to the reference at t = 0 (default: on the reference).
    #[serde(default)]
    pub initial: InitialSpec,
    /// Tip forces, wind and gusts, drag, contact (default: none).
    #[serde(default)]
    pub disturbances: DisturbanceSpec,
    /// Motion capture, onboard attitude and force sensing.
    #[serde(default)]
    pub sensors: SensorSpec,
    /// Loop rates.
    #[serde(default)]
    pub rates: Rates,
    /// Plant options (cone enforcement, divergence bounds).
    #[serde(default)]
    pub plant: PlantSpec,
    /// How the plant's true model differs from the controller's (default: not at all; see
    /// [`MismatchSpec`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mismatch: Option<MismatchSpec>,
    /// Optional pass criteria checked on the metrics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pass: Option<PassCriteria>,
}

fn default_name() -> String {
    "custom".into()
}

impl Scenario {
    /// Parses a TOML scenario and validates it. Parse errors carry toml's line/column text in
    /// `message` (path `<toml>`, or the key path when toml reports one).
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        let s: Scenario =
            toml::from_str(text).map_err(|e| ScenarioError::new("<toml>", e.to_string()))?;
        s.validate()?;
        Ok(s)
    }

    /// [`Self::from_toml_str`] for a file's text, with the error located in it: `file:line:column`,
    /// the key path, the source line and a hint (the unknown key `phi` is offered `phi_deg`; a
    /// wrong-length vector in the tagged `[reference]` table points at its key, not the header).
    /// This is what `smqt check` prints after `error: ` and what Python's `ConfigError` says for
    /// a scenario file (`smqt.run(path)`, `smqt.Simulation(path)`).
    /// (The diagnostic is boxed: it holds the file name, key path, message, hint and source line.)
    pub fn from_toml_source(file: &str, text: &str) -> Result<Self, Box<diagnostic::Diagnostic>> {
        let s: Scenario = toml::from_str(text)
            .map_err(|e| Box::new(diagnostic::toml_diagnostic(file, text, &e)))?;
        s.validate()
            .map_err(|e| Box::new(diagnostic::locate_validation(file, text, &e, "")))?;
        Ok(s)
    }

    /// The scenario as TOML (every default filled in).
    pub fn to_toml_string(&self) -> Result<String, ScenarioError> {
        toml::to_string(self).map_err(|e| ScenarioError::new("<toml>", e.to_string()))
    }

    /// The scenario as a commented scenario file (what `smqt scenarios --toml NAME` prints and
    /// `scenarios/*.toml` hold): a header naming the scenario, then [`Self::to_toml_string`]
    /// with one comment line before each section saying what it holds.
    pub fn to_commented_toml(&self) -> Result<String, ScenarioError> {
        let body = self.to_toml_string()?;
        let mut out = format!(
            "# {}: {}\n# Generated by `smqt scenarios --toml {}`; every key is documented in \
             scenarios/README.md.\n\n",
            self.name, self.description, self.name
        );
        let mut seen: Vec<&str> = Vec::new();
        for line in body.lines() {
            let header = line.trim_start_matches('[').trim_end_matches(']');
            if line.starts_with('[') {
                let section = header.split('.').next().unwrap_or(header);
                if !seen.contains(&section) {
                    seen.push(section);
                    if let Some(what) = section_comment(section) {
                        out.push_str("# ");
                        out.push_str(what);
                        out.push('\n');
                    }
                }
            }
            out.push_str(line);
            out.push('\n');
        }
        Ok(out)
    }

    /// Number of quadrotors (from the attachments or the preset).
    pub fn quad_count(&self) -> Result<usize, ScenarioError> {
        self.model.quad_count()
    }

    /// The controller kind in effect (explicit, or from the quadrotor count).
    pub fn controller_kind(&self) -> Result<ControllerKind, ScenarioError> {
        Ok(match self.controller.kind {
            Some(k) => k,
            None if self.quad_count()? == 2 => ControllerKind::S2qt,
            None => ControllerKind::S3qt,
        })
    }

    /// The plant configuration (drag, contact, cone enforcement, runaway limits).
    pub fn plant_config(&self) -> PlantConfig {
        PlantConfig {
            drag: self.disturbances.drag.to_coefficients(),
            contact: self.disturbances.contact.as_ref().map(|c| c.to_surface()),
            cone_limit: ConeLimitParams {
                frequency_hz: self.plant.cone_limit_hz,
                damping_ratio: self.plant.cone_limit_damping,
            },
            limits: RunawayLimits {
                max_position: self.plant.max_position,
                max_speed: self.plant.max_speed,
                max_angular_rate: self.plant.max_angular_rate,
            },
        }
    }
}
