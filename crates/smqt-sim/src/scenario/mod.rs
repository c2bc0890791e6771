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
use smqt_core::alloc::AllocatorConfig;
use smqt_core::attitude::{AttitudeGains, YawPolicy};
use smqt_core::control::{Gains, S2qtController, S3qtController};
use smqt_core::model::{Attachment, ModelParams, QuadrotorParams, RigidBody};
use smqt_core::trajectory::{self, MinJerk};
use smqt_core::{Mat3, Rot3, SmqtModel, Vec3, Vec6};

use crate::plant::{
    ConeLimitParams, ContactSurface, DragCoefficients, PlantConfig, PlantKind, RunawayLimits,
};

mod compile;
pub use compile::{
    same_type, AllocatorChoice, AttitudeConfig, CompiledScenario, ControllerConfig,
    DivergenceBounds, Reference, RunConfig, Timing, ToolLaw,
};

/// A scenario value is invalid; `path` names the field (dotted, with `[i]` indices).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ScenarioError {
    /// The field, e.g. `rates.physics`.
    pub path: String,
    /// What is wrong, with the offending value.
    pub message: String,
}

impl ScenarioError {
    /// An error at `path`.
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            message: message.into(),
        }
    }
}

pub(crate) fn positive(path: &str, v: f64) -> Result<(), ScenarioError> {
    if !v.is_finite() {
        return Err(ScenarioError::new(
            path,
            format!("must be finite (got {v})"),
        ));
    }
    if v <= 0.0 {
        return Err(ScenarioError::new(path, format!("must be > 0 (got {v})")));
    }
    Ok(())
}

fn non_negative(path: &str, v: f64) -> Result<(), ScenarioError> {
    if !v.is_finite() {
        return Err(ScenarioError::new(
            path,
            format!("must be finite (got {v})"),
        ));
    }
    if v < 0.0 {
        return Err(ScenarioError::new(path, format!("must be ≥ 0 (got {v})")));
    }
    Ok(())
}

fn finite(path: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ScenarioError::new(
            path,
            format!("must be finite (got {v})"),
        ))
    }
}

fn finite3(path: &str, v: &[f64; 3]) -> Result<(), ScenarioError> {
    for (k, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(ScenarioError::new(
                format!("{path}[{k}]"),
                format!("must be finite (got {x})"),
            ));
        }
    }
    Ok(())
}

fn v3(a: &[f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// `[roll, pitch, yaw]` in degrees (Z-Y-X) → rotation (tool → world).
pub fn attitude_from_deg(rpy_deg: &[f64; 3]) -> Rot3 {
    Rot3::from_euler_angles(
        rpy_deg[0].to_radians(),
        rpy_deg[1].to_radians(),
        rpy_deg[2].to_radians(),
    )
}

// ---------------------------------------------------------------------------------------------
// The scenario
// ---------------------------------------------------------------------------------------------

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
    /// Simulated duration (s), > 0. Required.
    pub duration: f64,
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

    /// The scenario as TOML (every default filled in).
    pub fn to_toml_string(&self) -> Result<String, ScenarioError> {
        toml::to_string(self).map_err(|e| ScenarioError::new("<toml>", e.to_string()))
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

    /// Checks every value (by compiling, [`Scenario::compile`]); the error names the first bad
    /// field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.compile().map(|_| ())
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

// ---------------------------------------------------------------------------------------------
// Model
// ---------------------------------------------------------------------------------------------

/// A model preset of `smqt_core::model`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// `ModelParams::s2qt_prototype()`: the paper's prototype (joint line 5 cm above the centre of
    /// mass, φ = 32°, tip 0.75 m ahead).
    S2qtPrototype,
    /// `ModelParams::s2qt_ideal()`: Theorem 1's assumptions (joint line and tip through the centre
    /// of mass).
    S2qtIdeal,
    /// `ModelParams::s3qt()`: three quadrotors at 120°, cones tilted 30° outwards, φ = 65°.
    S3qt,
}

impl Preset {
    /// Number of quadrotors of the preset.
    pub fn quad_count(self) -> usize {
        match self {
            Preset::S2qtPrototype | Preset::S2qtIdeal => 2,
            Preset::S3qt => 3,
        }
    }
}

/// An inertia: `[Ixx, Iyy, Izz]` (diagonal) or a full 3×3 row-major matrix (kg·m²).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum InertiaSpec {
    /// Principal moments (kg·m²).
    Diagonal([f64; 3]),
    /// Full matrix, rows (kg·m²).
    Full([[f64; 3]; 3]),
}

impl InertiaSpec {
    fn to_matrix(self) -> Mat3 {
        match self {
            InertiaSpec::Diagonal(d) => Mat3::from_diagonal(&v3(&d)),
            InertiaSpec::Full(m) => Mat3::new(
                m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
            ),
        }
    }
}

/// Tool mass properties. Overrides the preset's; required (both) without a preset.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigidBodySpec {
    /// Mass (kg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// Inertia about the centre of mass, tool frame (kg·m²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia: Option<InertiaSpec>,
}

/// Overrides of a quadrotor's parameters (same keys as `QuadrotorParams`); unset keys keep the
/// preset's (or the Hummingbird's, `smqt_core::model::hummingbird()`, without a preset).
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuadSpec {
    /// Mass (kg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// Inertia, body frame (kg·m²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia: Option<InertiaSpec>,
    /// Centre-to-rotor distance (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm_length: Option<f64>,
    /// Thrust coefficient (N·s²/rad²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotor_thrust_coefficient: Option<f64>,
    /// Drag-torque coefficient (N·m·s²/rad²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotor_drag_coefficient: Option<f64>,
    /// Largest thrust of one rotor (N).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotor_thrust_max: Option<f64>,
    /// Motor time constant (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motor_time_constant: Option<f64>,
}

impl QuadSpec {
    fn apply(&self, q: &mut QuadrotorParams) {
        if let Some(v) = self.mass {
            q.mass = v;
        }
        if let Some(v) = self.inertia {
            q.inertia = v.to_matrix();
        }
        if let Some(v) = self.arm_length {
            q.arm_length = v;
        }
        if let Some(v) = self.rotor_thrust_coefficient {
            q.rotor_thrust_coefficient = v;
        }
        if let Some(v) = self.rotor_drag_coefficient {
            q.rotor_drag_coefficient = v;
        }
        if let Some(v) = self.rotor_thrust_max {
            q.rotor_thrust_max = v;
        }
        if let Some(v) = self.motor_time_constant {
            q.motor_time_constant = v;
        }
    }
}

/// One attachment (replaces the preset's attachments when given).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttachmentSpec {
    /// Joint point $r_i$, tool frame (m).
    pub r: [f64; 3],
    /// Cone axis $p_i$, tool frame (any non-zero length).
    pub p: [f64; 3],
    /// Cone half-angle $\phi_i$ (degrees), in (0, 90].
    pub phi_deg: f64,
}

/// The model: a preset with overrides, or everything given explicitly.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    /// `s2qt-prototype`, `s2qt-ideal` or `s3qt`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<Preset>,
    /// Tool mass properties.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tool: Option<RigidBodySpec>,
    /// Overrides applied to every quadrotor (before `quadrotors`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quadrotor: Option<QuadSpec>,
    /// Per-quadrotor overrides (length = number of quadrotors).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quadrotors: Option<Vec<QuadSpec>>,
    /// The attachments (replace the preset's; their number sets the number of quadrotors).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attachments: Option<Vec<AttachmentSpec>>,
    /// Gravity (m/s²); default the preset's (9.81).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity: Option<f64>,
    /// Tool-tip offset $d$, tool frame (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip: Option<[f64; 3]>,
}

impl ModelSpec {
    /// A preset without overrides.
    pub fn preset(p: Preset) -> Self {
        Self {
            preset: Some(p),
            ..Self::default()
        }
    }

    /// Number of quadrotors.
    pub fn quad_count(&self) -> Result<usize, ScenarioError> {
        match (&self.attachments, self.preset) {
            (Some(a), _) => Ok(a.len()),
            (None, Some(p)) => Ok(p.quad_count()),
            (None, None) => Err(ScenarioError::new(
                "model",
                "give a `preset` or the `attachments` (and `tool`)",
            )),
        }
    }

    fn check(&self, n: usize) -> Result<(), ScenarioError> {
        if let Some(q) = &self.quadrotors {
            if q.len() != n {
                return Err(ScenarioError::new(
                    "model.quadrotors",
                    format!("{} entries given, the model has {n} quadrotors", q.len()),
                ));
            }
        }
        if self.preset.is_none() {
            let tool = self.tool.unwrap_or_default();
            if tool.mass.is_none() {
                return Err(ScenarioError::new(
                    "model.tool.mass",
                    "required without a preset",
                ));
            }
            if tool.inertia.is_none() {
                return Err(ScenarioError::new(
                    "model.tool.inertia",
                    "required without a preset",
                ));
            }
        }
        if let Some(a) = &self.attachments {
            for (i, at) in a.iter().enumerate() {
                finite3(&format!("model.attachments[{i}].r"), &at.r)?;
                finite3(&format!("model.attachments[{i}].p"), &at.p)?;
                let path = format!("model.attachments[{i}].phi_deg");
                finite(&path, at.phi_deg)?;
                if at.phi_deg <= 0.0 || at.phi_deg > 90.0 {
                    return Err(ScenarioError::new(
                        path,
                        format!("must be in (0, 90] degrees (got {})", at.phi_deg),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The model parameters for `N` quadrotors.
    pub fn params<const N: usize>(&self) -> Result<ModelParams<N>, ScenarioError> {
        let n = self.quad_count()?;
        if n != N {
            return Err(ScenarioError::new(
                "model",
                format!("the model has {n} quadrotors, not {N}"),
            ));
        }
        let base_quad = smqt_core::model::hummingbird();
        let mut p: ModelParams<N> = match self.preset {
            Some(preset) => {
                let mut out = ModelParams {
                    tool: RigidBody {
                        mass: 1.0,
                        inertia: Mat3::identity(),
                    },
                    quadrotors: [base_quad; N],
                    attachments: [Attachment {
                        r: Vec3::zeros(),
                        p: Vec3::z(),
                        phi: 0.5,
                    }; N],
                    gravity: smqt_core::model::STANDARD_GRAVITY,
                    tip: Vec3::zeros(),
                };
                match preset {
                    Preset::S2qtPrototype | Preset::S2qtIdeal => {
                        let src = if preset == Preset::S2qtIdeal {
                            ModelParams::<2>::s2qt_ideal()
                        } else {
                            ModelParams::<2>::s2qt_prototype()
                        };
                        copy_params(&src, &mut out, self.attachments.is_some())?;
                    }
                    Preset::S3qt => {
                        copy_params(
                            &ModelParams::<3>::s3qt(),
                            &mut out,
                            self.attachments.is_some(),
                        )?;
                    }
                }
                out
            }
            None => ModelParams {
                tool: RigidBody {
                    mass: 1.0,
                    inertia: Mat3::identity(),
                },
                quadrotors: [base_quad; N],
                attachments: [Attachment {
                    r: Vec3::zeros(),
                    p: Vec3::z(),
                    phi: 0.5,
                }; N],
                gravity: smqt_core::model::STANDARD_GRAVITY,
                tip: Vec3::zeros(),
            },
        };
        if let Some(t) = &self.tool {
            if let Some(m) = t.mass {
                p.tool.mass = m;
            }
            if let Some(j) = t.inertia {
                p.tool.inertia = j.to_matrix();
            }
        }
        if let Some(all) = &self.quadrotor {
            for q in p.quadrotors.iter_mut() {
                all.apply(q);
            }
        }
        if let Some(each) = &self.quadrotors {
            for (q, o) in p.quadrotors.iter_mut().zip(each.iter()) {
                o.apply(q);
            }
        }
        if let Some(a) = &self.attachments {
            for (dst, src) in p.attachments.iter_mut().zip(a.iter()) {
                *dst = Attachment {
                    r: v3(&src.r),
                    p: v3(&src.p),
                    phi: src.phi_deg.to_radians(),
                };
            }
        }
        if let Some(g) = self.gravity {
            p.gravity = g;
        }
        if let Some(d) = &self.tip {
            p.tip = v3(d);
        }
        Ok(p)
    }

    /// The validated model for `N` quadrotors; model errors are prefixed with `model.`.
    pub fn build<const N: usize>(&self) -> Result<SmqtModel<N>, ScenarioError> {
        let p = self.params::<N>()?;
        SmqtModel::new(p).map_err(|e| model_error(&e))
    }
}

fn model_error(e: &smqt_core::ModelError) -> ScenarioError {
    use smqt_core::model::ModelError as E;
    let field = match e {
        E::NonPositive { field, .. }
        | E::NonFinite { field }
        | E::InertiaNotSpd { field }
        | E::ConeAngleOutOfRange { field, .. }
        | E::ZeroConeAxis { field } => Some(field.to_string()),
        E::CoincidentAttachments { j, .. } => Some(format!("attachments[{j}].r")),
        _ => None,
    };
    let path = match field {
        // The scenario key for the half-angle is `phi_deg`.
        Some(f) if f.ends_with(".phi") => format!("model.{f}_deg"),
        Some(f) => format!("model.{f}"),
        None => "model".into(),
    };
    ScenarioError::new(path, e.to_string())
}

fn copy_params<const M: usize, const N: usize>(
    src: &ModelParams<M>,
    dst: &mut ModelParams<N>,
    attachments_replaced: bool,
) -> Result<(), ScenarioError> {
    if M != N && !attachments_replaced {
        return Err(ScenarioError::new(
            "model.preset",
            format!("the preset has {M} quadrotors, not {N}"),
        ));
    }
    dst.tool = src.tool;
    dst.gravity = src.gravity;
    dst.tip = src.tip;
    for i in 0..N {
        dst.quadrotors[i] = src.quadrotors[i.min(M - 1)];
        if i < M {
            dst.attachments[i] = src.attachments[i];
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Controller, allocator, attitude
// ---------------------------------------------------------------------------------------------

/// Which tool controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Theorem 1 (two quadrotors, pointing objective).
    S2qt,
    /// Theorem 2 (fully actuated, full pose).
    S3qt,
}

impl ControllerKind {
    /// `s2qt` / `s3qt`.
    pub fn as_str(self) -> &'static str {
        match self {
            ControllerKind::S2qt => "s2qt",
            ControllerKind::S3qt => "s3qt",
        }
    }
    /// The controller's default gains (`S2qtController::default_gains`, `S3qtController::default_gains`).
    pub fn default_gains(self) -> Gains {
        match self {
            ControllerKind::S2qt => S2qtController::default_gains(),
            ControllerKind::S3qt => S3qtController::<3>::default_gains(),
        }
    }
}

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
    /// S2QT only: the roll damping gain $k_\phi$ (N·m·s/rad, ≥ 0) through the lateral force, for a
    /// centre of mass off the joint line (`smqt_core::control::s2qt`, beyond the paper); unset:
    /// `S2qtController::default_roll_damping` (0 when the line passes through the centre of mass);
    /// 0: exactly Theorem 1's law.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_damping: Option<f64>,
}

/// Which allocator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AllocatorKind {
    /// `smqt_core::alloc::realtime::RealtimeAllocator` (dual Newton, no heap). Default.
    #[default]
    Realtime,
    /// `smqt_core::alloc::clarabel::ClarabelAllocator` (interior point, reference).
    Clarabel,
    /// `smqt_core::alloc::closed_form::ClosedFormAllocator` (eqs. 14–16; two quadrotors only).
    ClosedForm,
}

impl AllocatorKind {
    /// `realtime`, `clarabel`, `closed-form`.
    pub fn as_str(self) -> &'static str {
        match self {
            AllocatorKind::Realtime => "realtime",
            AllocatorKind::Clarabel => "clarabel",
            AllocatorKind::ClosedForm => "closed-form",
        }
    }
}

/// The allocator and its settings (unset keys: `AllocatorConfig::default()`).
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AllocatorSpec {
    /// `realtime` (default), `clarabel` or `closed-form`.
    #[serde(default)]
    pub kind: AllocatorKind,
    /// Enforce $|\Gamma_i| \le \lambda_{\max,i}$ (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thrust_limits: Option<bool>,
    /// ρ of the soft problem (default 1e4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rho: Option<f64>,
    /// Residual weights $[F_N, F_E, F_D, M_N, M_E, M_D]$ (default [1, 1, 10, 1, 1, 1]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual_weights: Option<[f64; 6]>,
    /// Residual tolerance (N, N·m; default 1e-10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
    /// Iteration bound (default 200).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_iterations: Option<u32>,
    /// Per-quadrotor objective weights (default 1 each).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<Vec<f64>>,
}

impl AllocatorSpec {
    fn check(&self, n: usize) -> Result<(), ScenarioError> {
        if self.kind == AllocatorKind::ClosedForm && n != 2 {
            return Err(ScenarioError::new(
                "allocator.kind",
                format!("closed-form needs exactly two quadrotors (the model has {n})"),
            ));
        }
        if let Some(r) = self.rho {
            positive("allocator.rho", r)?;
        }
        if let Some(w) = &self.residual_weights {
            for (k, x) in w.iter().enumerate() {
                positive(&format!("allocator.residual_weights[{k}]"), *x)?;
            }
        }
        if let Some(t) = self.tolerance {
            positive("allocator.tolerance", t)?;
        }
        if self.max_iterations == Some(0) {
            return Err(ScenarioError::new(
                "allocator.max_iterations",
                "must be ≥ 1 (got 0)",
            ));
        }
        if let Some(w) = &self.weights {
            if w.len() != n {
                return Err(ScenarioError::new(
                    "allocator.weights",
                    format!("{} weights given, the model has {n} quadrotors", w.len()),
                ));
            }
            for (k, x) in w.iter().enumerate() {
                positive(&format!("allocator.weights[{k}]"), *x)?;
            }
        }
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
    /// $k_R$, inertia-normalised (s⁻²); default 800 (natural frequency 20 rad/s).
    #[serde(default = "default_att_kr")]
    pub k_r: f64,
    /// $k_\omega$, inertia-normalised (s⁻¹); default 36 (damping 0.9).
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
    fn check(&self) -> Result<(), ScenarioError> {
        positive("attitude.k_r", self.k_r)?;
        positive("attitude.k_omega", self.k_omega)?;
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

// ---------------------------------------------------------------------------------------------
// Reference
// ---------------------------------------------------------------------------------------------

/// A plane of a rectangle or circle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlaneSpec {
    /// North–Down (vertical).
    #[default]
    NorthDown,
    /// East–Down (vertical).
    EastDown,
    /// North–East (horizontal).
    NorthEast,
}

impl PlaneSpec {
    fn to_core(self) -> trajectory::Plane {
        match self {
            PlaneSpec::NorthDown => trajectory::Plane::NorthDown,
            PlaneSpec::EastDown => trajectory::Plane::EastDown,
            PlaneSpec::NorthEast => trajectory::Plane::NorthEast,
        }
    }
}

/// One minimum-jerk move of a [`ReferenceSpec::Waypoints`] sequence.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointSpec {
    /// Start time of the move (s).
    pub t0: f64,
    /// Duration of the move (s), > 0.
    pub duration: f64,
    /// Target tip position, world (m).
    pub tip: [f64; 3],
    /// Target attitude `[roll, pitch, yaw]` (degrees); default level.
    #[serde(default)]
    pub attitude_deg: [f64; 3],
}

/// The tool-tip reference (`kind = "hold" | "min-jerk" | "rectangle" | "circle" | "waypoints"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ReferenceSpec {
    /// A constant pose.
    Hold {
        /// Tip position, world (m).
        tip: [f64; 3],
        /// Attitude `[roll, pitch, yaw]` (degrees); default level.
        #[serde(default)]
        attitude_deg: [f64; 3],
    },
    /// One minimum-jerk move.
    MinJerk {
        /// Start tip position, world (m).
        start: [f64; 3],
        /// End tip position, world (m).
        end: [f64; 3],
        /// Start attitude (degrees); default level.
        #[serde(default)]
        start_attitude_deg: [f64; 3],
        /// End attitude (degrees); default level.
        #[serde(default)]
        end_attitude_deg: [f64; 3],
        /// Start time (s).
        t0: f64,
        /// Duration (s), > 0.
        duration: f64,
    },
    /// The vertical rectangle of Fig. 5 (`smqt_core::trajectory::Rectangle`).
    Rectangle {
        /// Centre, world (m).
        centre: [f64; 3],
        /// Extent along the plane's first axis (m).
        width: f64,
        /// Extent along the plane's second axis (m).
        height: f64,
        /// Time of one lap (s).
        period: f64,
        /// Start time (s); the tip waits at the first corner before.
        t0: f64,
        /// Plane (default `north-down`).
        #[serde(default)]
        plane: PlaneSpec,
        /// Constant attitude (degrees); default level (pitch and yaw zero, as in Fig. 5).
        #[serde(default)]
        attitude_deg: [f64; 3],
    },
    /// Constant speed on a circle (`smqt_core::trajectory::Circle`).
    Circle {
        /// Centre, world (m).
        centre: [f64; 3],
        /// Radius (m).
        radius: f64,
        /// Lap time (s).
        period: f64,
        /// Phase reference time (s).
        #[serde(default)]
        t0: f64,
        /// Phase at t0 (degrees).
        #[serde(default)]
        phase_deg: f64,
        /// Plane (default `north-down`).
        #[serde(default)]
        plane: PlaneSpec,
        /// Constant attitude (degrees).
        #[serde(default)]
        attitude_deg: [f64; 3],
    },
    /// A start pose followed by minimum-jerk moves (non-overlapping, in time order).
    Waypoints {
        /// Start tip position, world (m).
        start: [f64; 3],
        /// Start attitude (degrees); default level.
        #[serde(default)]
        start_attitude_deg: [f64; 3],
        /// The moves.
        moves: Vec<WaypointSpec>,
    },
}

impl ReferenceSpec {
    fn check(&self) -> Result<(), ScenarioError> {
        match self {
            ReferenceSpec::Hold { tip, attitude_deg } => {
                finite3("reference.tip", tip)?;
                finite3("reference.attitude_deg", attitude_deg)?;
            }
            ReferenceSpec::MinJerk {
                start,
                end,
                start_attitude_deg,
                end_attitude_deg,
                t0,
                duration,
            } => {
                finite3("reference.start", start)?;
                finite3("reference.end", end)?;
                finite3("reference.start_attitude_deg", start_attitude_deg)?;
                finite3("reference.end_attitude_deg", end_attitude_deg)?;
                finite("reference.t0", *t0)?;
                positive("reference.duration", *duration)?;
            }
            ReferenceSpec::Rectangle {
                centre,
                width,
                height,
                period,
                t0,
                attitude_deg,
                ..
            } => {
                finite3("reference.centre", centre)?;
                positive("reference.width", *width)?;
                positive("reference.height", *height)?;
                positive("reference.period", *period)?;
                finite("reference.t0", *t0)?;
                finite3("reference.attitude_deg", attitude_deg)?;
            }
            ReferenceSpec::Circle {
                centre,
                radius,
                period,
                t0,
                phase_deg,
                attitude_deg,
                ..
            } => {
                finite3("reference.centre", centre)?;
                positive("reference.radius", *radius)?;
                positive("reference.period", *period)?;
                finite("reference.t0", *t0)?;
                finite("reference.phase_deg", *phase_deg)?;
                finite3("reference.attitude_deg", attitude_deg)?;
            }
            ReferenceSpec::Waypoints {
                start,
                start_attitude_deg,
                moves,
            } => {
                finite3("reference.start", start)?;
                finite3("reference.start_attitude_deg", start_attitude_deg)?;
                let mut end = f64::NEG_INFINITY;
                for (i, m) in moves.iter().enumerate() {
                    let p = format!("reference.moves[{i}]");
                    finite(&format!("{p}.t0"), m.t0)?;
                    positive(&format!("{p}.duration"), m.duration)?;
                    finite3(&format!("{p}.tip"), &m.tip)?;
                    finite3(&format!("{p}.attitude_deg"), &m.attitude_deg)?;
                    if m.t0 < end {
                        return Err(ScenarioError::new(
                            format!("{p}.t0"),
                            format!(
                                "starts at {} s, before the previous move ends ({end} s)",
                                m.t0
                            ),
                        ));
                    }
                    end = m.t0 + m.duration;
                }
            }
        }
        Ok(())
    }

    /// The reference as a sampled trajectory.
    pub fn build(&self) -> Reference {
        match self {
            ReferenceSpec::Hold { tip, attitude_deg } => Reference::Hold(trajectory::Hold {
                position: v3(tip),
                attitude: attitude_from_deg(attitude_deg),
            }),
            ReferenceSpec::MinJerk {
                start,
                end,
                start_attitude_deg,
                end_attitude_deg,
                t0,
                duration,
            } => Reference::MinJerk(MinJerk {
                start: v3(start),
                end: v3(end),
                start_attitude: attitude_from_deg(start_attitude_deg),
                end_attitude: attitude_from_deg(end_attitude_deg),
                t0: *t0,
                duration: *duration,
            }),
            ReferenceSpec::Rectangle {
                centre,
                width,
                height,
                period,
                t0,
                plane,
                attitude_deg,
            } => Reference::Rectangle(trajectory::Rectangle {
                centre: v3(centre),
                width: *width,
                height: *height,
                period: *period,
                t0: *t0,
                plane: plane.to_core(),
                attitude: attitude_from_deg(attitude_deg),
            }),
            ReferenceSpec::Circle {
                centre,
                radius,
                period,
                t0,
                phase_deg,
                plane,
                attitude_deg,
            } => Reference::Circle(trajectory::Circle {
                centre: v3(centre),
                radius: *radius,
                period: *period,
                t0: *t0,
                phase: phase_deg.to_radians(),
                plane: plane.to_core(),
                attitude: attitude_from_deg(attitude_deg),
            }),
            ReferenceSpec::Waypoints {
                start,
                start_attitude_deg,
                moves,
            } => {
                let mut out = Vec::with_capacity(moves.len().max(1));
                let mut from = (v3(start), attitude_from_deg(start_attitude_deg));
                for m in moves {
                    let to = (v3(&m.tip), attitude_from_deg(&m.attitude_deg));
                    out.push(MinJerk {
                        start: from.0,
                        end: to.0,
                        start_attitude: from.1,
                        end_attitude: to.1,
                        t0: m.t0,
                        duration: m.duration,
                    });
                    from = to;
                }
                if out.is_empty() {
                    out.push(MinJerk::translation(from.0, from.0, from.1, 0.0, 1.0));
                }
                Reference::Sequence(out)
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Initial condition
// ---------------------------------------------------------------------------------------------

/// Initial condition: the tool at rest, offset from the reference at t = 0, quadrotors aligned
/// with the tool and hovering (`PlantInit::hover`).
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Tip position offset from $y_d(0)$, world (m); default zero.
    #[serde(default)]
    pub tip_offset: [f64; 3],
    /// Attitude offset `[roll, pitch, yaw]` (degrees) applied in the tool frame:
    /// $R_0(0) = R_d(0)\,R(\text{offset})$; default zero.
    #[serde(default)]
    pub attitude_offset_deg: [f64; 3],
}

impl InitialSpec {
    fn check(&self) -> Result<(), ScenarioError> {
        finite3("initial.tip_offset", &self.tip_offset)?;
        finite3("initial.attitude_offset_deg", &self.attitude_offset_deg)
    }
}

// ---------------------------------------------------------------------------------------------
// Disturbances
// ---------------------------------------------------------------------------------------------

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
    fn to_coefficients(self) -> DragCoefficients {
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
    fn to_surface(self) -> ContactSurface {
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
    fn check(&self, engine: PlantKind) -> Result<(), ScenarioError> {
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
}

// ---------------------------------------------------------------------------------------------
// Sensors, rates, plant
// ---------------------------------------------------------------------------------------------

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

    fn check(&self) -> Result<(), ScenarioError> {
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
}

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
                "{rate} Hz must divide the physics rate {physics} Hz (physics / rate = {ratio}; \
                 the physics rate must be at least this rate and an integer multiple of it)"
            ),
        ));
    }
    Ok(k as u64)
}

impl Rates {
    fn check(&self, sensors: &SensorSpec) -> Result<(), ScenarioError> {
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
                    self.attitude, self.physics
                ),
            ));
        }
        if self.physics < self.control {
            return Err(ScenarioError::new(
                "rates.physics",
                format!(
                    "must be ≥ the control rate ({} Hz) (got {} Hz)",
                    self.control, self.physics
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
                    self.physics, sensors.rate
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
    fn check(&self) -> Result<(), ScenarioError> {
        positive("plant.cone_limit_hz", self.cone_limit_hz)?;
        non_negative("plant.cone_limit_damping", self.cone_limit_damping)?;
        positive("plant.max_position", self.max_position)?;
        positive("plant.max_speed", self.max_speed)?;
        positive("plant.max_angular_rate", self.max_angular_rate)?;
        positive("plant.max_tip_error", self.max_tip_error)?;
        positive("plant.max_tilt_deg", self.max_tilt_deg)
    }
}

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

    fn check(&self) -> Result<(), ScenarioError> {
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

// ---------------------------------------------------------------------------------------------
// Built-in scenarios
// ---------------------------------------------------------------------------------------------

/// Names of the built-in scenarios.
pub fn builtin_names() -> &'static [&'static str] {
    &[
        "s2qt-rectangle",
        "s2qt-impedance",
        "s3qt-pose",
        "s2qt-gust",
        "s3qt-gust",
    ]
}

/// A built-in scenario by name (see [`builtin_names`]).
pub fn builtin(name: &str) -> Option<Scenario> {
    Some(match name {
        "s2qt-rectangle" => s2qt_rectangle(),
        "s2qt-impedance" => s2qt_impedance(),
        "s3qt-pose" => s3qt_pose(),
        "s2qt-gust" => s2qt_gust(),
        "s3qt-gust" => s3qt_gust(),
        _ => return None,
    })
}

fn base(name: &str, description: &str, preset: Preset, reference: ReferenceSpec) -> Scenario {
    Scenario {
        name: name.into(),
        description: description.into(),
        duration: 10.0,
        seed: 1,
        engine: PlantKind::Rapier,
        model: ModelSpec::preset(preset),
        controller: ControllerSpec::default(),
        allocator: AllocatorSpec::default(),
        attitude: AttitudeSpec::default(),
        reference,
        initial: InitialSpec::default(),
        disturbances: DisturbanceSpec::default(),
        sensors: SensorSpec::default(),
        rates: Rates::default(),
        plant: PlantSpec::default(),
        pass: None,
    }
}

/// Gains of the S2QT scenarios: tip loop $k_y$ = 2.5 1/s, velocity damping $k_x$ = 8 N·s/m
/// (≈ 5.2 1/s on 1.54 kg), $k_e$ = 3 N/m; pointing stiffness $k_R$ = 10 N·m and damping
/// $k_\omega$ = 1.6 N·m·s, i.e. about 7.5 rad/s and ζ ≈ 0.6 on the pitch/yaw inertia
/// $\bar J$ ≈ 0.18 kg·m² — stiff enough that a 2 N force at the 0.75 m tip (1.5 N·m) turns the
/// tool by only a few degrees, and still well below the quadrotors' 20 rad/s attitude loop.
pub fn s2qt_gains() -> GainsSpec {
    GainsSpec {
        k_e: Some(3.0),
        k_y: Some(2.5),
        k_x: Some(8.0),
        k_omega: Some(1.6),
        k_r: Some(10.0),
    }
}

/// Gains of the S3QT scenarios: $k_y$ = 2.5 1/s, $k_x$ = 10 N·s/m (≈ 4.3 1/s on 2.3 kg),
/// $k_\omega$ = 2.5 N·m·s, $k_R$ = 8 N·m.
pub fn s3qt_gains() -> GainsSpec {
    GainsSpec {
        k_e: Some(4.0),
        k_y: Some(2.5),
        k_x: Some(10.0),
        k_omega: Some(2.5),
        k_r: Some(8.0),
    }
}

/// Fig. 5: the S2QT's tip (Theorem 1 geometry, `s2qt-ideal`: joint line and tip through the
/// centre of mass) traces a vertical 0.4 m × 0.3 m rectangle in the North–Down
/// plane (20 s per lap, one lap after 2 s at the first corner) with pitch and yaw held at zero.
pub fn s2qt_rectangle() -> Scenario {
    let mut s = base(
        "s2qt-rectangle",
        "Fig. 5: S2QT tip tracks a vertical rectangle, pitch and yaw held at zero",
        Preset::S2qtIdeal,
        ReferenceSpec::Rectangle {
            centre: [0.0, 0.0, -1.5],
            width: 0.4,
            height: 0.3,
            period: 20.0,
            t0: 2.0,
            plane: PlaneSpec::NorthDown,
            attitude_deg: [0.0, 0.0, 0.0],
        },
    );
    s.duration = 24.0;
    s.controller.gains = s2qt_gains();
    s.pass = Some(PassCriteria {
        after: 0.0,
        max_tip_rms: Some(0.01),
        max_tip_error: Some(0.05),
        ..PassCriteria::default()
    });
    s
}

/// Fig. 6: S2QT (tip on the joint line through the centre of mass) holds its tip while 2 N
/// trapezoidal forces push it along N, then E, then D; no force feed-forward (impedance).
pub fn s2qt_impedance() -> Scenario {
    let mut s = base(
        "s2qt-impedance",
        "Fig. 6: S2QT impedance to tip forces along N, E and D",
        Preset::S2qtIdeal,
        ReferenceSpec::Hold {
            tip: [0.0, 0.0, -1.5],
            attitude_deg: [0.0, 0.0, 0.0],
        },
    );
    s.duration = 27.0;
    s.controller.gains = s2qt_gains();
    let pulse = |start: f64, force: [f64; 3]| TipForceSpec {
        start,
        ramp: 0.5,
        hold: 5.0,
        force,
    };
    s.disturbances.tip_force = vec![
        pulse(2.0, [2.0, 0.0, 0.0]),
        pulse(10.0, [0.0, 2.0, 0.0]),
        pulse(18.0, [0.0, 0.0, 2.0]),
    ];
    s.pass = Some(PassCriteria {
        min_cone_margin_deg: Some(0.0),
        ..PassCriteria::default()
    });
    s
}

/// Fig. 7: S3QT full pose tracking — starts 0.15 m and (5°, −5°, 10°) off, then two minimum-jerk
/// pose changes (up to 20° yaw and 10° pitch/roll).
pub fn s3qt_pose() -> Scenario {
    let mut s = base(
        "s3qt-pose",
        "Fig. 7: S3QT tool-tip pose tracking",
        Preset::S3qt,
        ReferenceSpec::Waypoints {
            start: [0.0, 0.0, -1.5],
            start_attitude_deg: [0.0, 0.0, 0.0],
            moves: vec![
                WaypointSpec {
                    t0: 6.0,
                    duration: 4.0,
                    tip: [0.3, 0.2, -1.8],
                    attitude_deg: [0.0, 10.0, 20.0],
                },
                WaypointSpec {
                    t0: 14.0,
                    duration: 4.0,
                    tip: [0.0, -0.2, -1.6],
                    attitude_deg: [10.0, 0.0, -15.0],
                },
            ],
        },
    );
    s.duration = 26.0;
    s.initial = InitialSpec {
        tip_offset: [0.1, -0.1, 0.05],
        attitude_offset_deg: [5.0, -5.0, 10.0],
    };
    s.controller.gains = s3qt_gains();
    s.pass = Some(PassCriteria {
        after: 22.0,
        max_tip_error: Some(0.01),
        max_attitude_error_deg: Some(1.0),
        ..PassCriteria::default()
    });
    s
}

fn gust(mut s: Scenario) -> Scenario {
    // A lateral (East) 1 − cos gust of 6 m/s over 2 s acting on the quadrotors only.
    s.disturbances.wind.gusts = vec![GustSpec {
        start: 3.0,
        duration: 2.0,
        peak: [0.0, 6.0, 0.0],
    }];
    s.disturbances.drag.tool_linear = 0.0;
    s.disturbances.drag.tool_quadratic = 0.0;
    s.duration = 10.0;
    s
}

/// A lateral 6 m/s (1 − cos, 2 s) gust on the S2QT's (`s2qt-ideal`) quadrotors while hovering.
pub fn s2qt_gust() -> Scenario {
    let mut s = gust(base(
        "s2qt-gust",
        "S2QT hover under a lateral gust on the quadrotors",
        Preset::S2qtIdeal,
        ReferenceSpec::Hold {
            tip: [0.0, 0.0, -1.5],
            attitude_deg: [0.0, 0.0, 0.0],
        },
    ));
    s.controller.gains = s2qt_gains();
    s
}

/// A lateral 6 m/s (1 − cos, 2 s) gust on the S3QT's quadrotors while hovering.
pub fn s3qt_gust() -> Scenario {
    let mut s = gust(base(
        "s3qt-gust",
        "S3QT hover under a lateral gust on the quadrotors",
        Preset::S3qt,
        ReferenceSpec::Hold {
            tip: [0.0, 0.0, -1.5],
            attitude_deg: [0.0, 0.0, 0.0],
        },
    ));
    s.controller.gains = s3qt_gains();
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_validate_and_round_trip_through_toml() {
        for name in builtin_names() {
            let s = builtin(name).unwrap();
            s.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
            let text = s.to_toml_string().unwrap();
            let back =
                Scenario::from_toml_str(&text).unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
            assert_eq!(s, back, "{name}");
        }
        assert!(builtin("nope").is_none());
    }

    #[test]
    fn minimal_toml_takes_defaults() {
        let s = Scenario::from_toml_str(
            r#"
            duration = 2.0
            [model]
            preset = "s3qt"
            [reference]
            kind = "hold"
            tip = [0.0, 0.0, -1.0]
            "#,
        )
        .unwrap();
        assert_eq!(s.rates, Rates::default());
        assert_eq!(s.controller_kind().unwrap(), ControllerKind::S3qt);
        assert_eq!(s.quad_count().unwrap(), 3);
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let e = Scenario::from_toml_str(
            r#"
            duration = 2.0
            [model]
            preset = "s3qt"
            [reference]
            kind = "hold"
            tip = [0.0, 0.0, -1.0]
            [rates]
            physicz = 1000.0
            "#,
        )
        .unwrap_err();
        assert!(e.message.contains("physicz"), "{e}");
        let e = Scenario::from_toml_str(
            r#"
            duration = 2.0
            [model]
            preset = "s3qt"
            [reference]
            kind = "hold"
            tip = [0.0, 0.0, -1.0]
            speed = 3
            "#,
        )
        .unwrap_err();
        assert!(e.message.contains("speed"), "{e}");
    }

    fn err_path(f: impl FnOnce(&mut Scenario)) -> String {
        let mut s = s2qt_rectangle();
        f(&mut s);
        s.validate().unwrap_err().path
    }

    #[test]
    fn bad_values_name_the_field() {
        assert_eq!(err_path(|s| s.rates.physics = -1.0), "rates.physics");
        assert_eq!(err_path(|s| s.rates.control = f64::NAN), "rates.control");
        assert_eq!(err_path(|s| s.rates.physics = 100.0), "rates.physics");
        assert_eq!(err_path(|s| s.rates.control = 300.0), "rates.control");
        assert_eq!(err_path(|s| s.duration = 0.0), "duration");
        assert_eq!(err_path(|s| s.duration = f64::NAN), "duration");
        assert_eq!(err_path(|s| s.sensors.latency = -0.1), "sensors.latency");
        assert_eq!(err_path(|s| s.sensors.rate = 300.0), "sensors.rate");
        assert_eq!(
            err_path(|s| s.controller.gains.k_x = Some(-2.0)),
            "controller.gains.k_x"
        );
        assert_eq!(
            err_path(|s| s.controller.roll_damping = Some(-0.1)),
            "controller.roll_damping"
        );
        assert_eq!(
            err_path(|s| s.controller.kind = Some(ControllerKind::S3qt)),
            "controller.kind"
        );
        assert_eq!(
            err_path(|s| s.model.quadrotors = Some(vec![
                QuadSpec::default(),
                QuadSpec {
                    mass: Some(-1.0),
                    ..QuadSpec::default()
                }
            ])),
            "model.quadrotors[1].mass"
        );
        assert_eq!(
            err_path(|s| s.model.tool = Some(RigidBodySpec {
                mass: Some(f64::NAN),
                inertia: None
            })),
            "model.tool.mass"
        );
        assert_eq!(
            err_path(|s| s.disturbances.tip_force = vec![TipForceSpec {
                start: 1.0,
                ramp: 0.0,
                hold: -1.0,
                force: [1.0, 0.0, 0.0]
            }]),
            "disturbances.tip_force[0].hold"
        );
        assert_eq!(
            err_path(|s| s.model.attachments = Some(vec![
                AttachmentSpec {
                    r: [-0.3, 0.0, 0.0],
                    p: [0.0, 0.0, 1.0],
                    phi_deg: 30.0
                },
                AttachmentSpec {
                    r: [0.3, 0.0, 0.0],
                    p: [0.0, 0.0, 1.0],
                    phi_deg: 95.0
                },
            ])),
            "model.attachments[1].phi_deg"
        );
        assert_eq!(
            err_path(|s| {
                s.engine = PlantKind::Reduced;
                s.disturbances.contact = Some(ContactSpec {
                    point: [1.0, 0.0, 0.0],
                    normal: [-1.0, 0.0, 0.0],
                    friction: 0.3,
                    tip_radius: 0.01,
                });
            }),
            "disturbances.contact"
        );
    }

    #[test]
    fn overrides_apply() {
        let mut m = ModelSpec::preset(Preset::S2qtPrototype);
        m.quadrotor = Some(QuadSpec {
            rotor_thrust_max: Some(6.0),
            ..QuadSpec::default()
        });
        m.tip = Some([1.0, 0.0, 0.0]);
        let p = m.params::<2>().unwrap();
        assert_eq!(p.quadrotors[1].rotor_thrust_max, 6.0);
        assert_eq!(p.tip, Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(
            p.attachments,
            ModelParams::<2>::s2qt_prototype().attachments
        );
        assert!(m.params::<3>().is_err());
    }

    #[test]
    fn waypoints_sample_in_order() {
        let s = s3qt_pose();
        let r = s.reference.build();
        use smqt_core::trajectory::Trajectory;
        let a = r.sample(0.0);
        let b = r.sample(12.0);
        let c = r.sample(100.0);
        assert!((a.tip_position - Vec3::new(0.0, 0.0, -1.5)).norm() < 1e-12);
        assert!((b.tip_position - Vec3::new(0.3, 0.2, -1.8)).norm() < 1e-12);
        assert!((c.tip_position - Vec3::new(0.0, -0.2, -1.6)).norm() < 1e-12);
    }
}
