//! `[model]`: a preset with overrides, or everything given explicitly; built into
//! `smqt_core`'s validated [`SmqtModel`], whose errors name the field (mapped to `model.…`).

use serde::{Deserialize, Serialize};
use smqt_core::model::{Attachment, ModelParams, QuadrotorParams, RigidBody};
use smqt_core::{Mat3, SmqtModel, Vec3};

use super::{v3, ScenarioError};
pub use crate::presets::Preset;
use crate::sizes::{unsupported_message, AnyModel};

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
    pub(super) fn to_matrix(self) -> Mat3 {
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
    /// Least thrust along the cone axis the allocation keeps (N; `QuadrotorParams::min_axial_thrust`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_axial_thrust: Option<f64>,
}

impl QuadSpec {
    /// True when this spec sets the `QuadrotorParams` field `key` (`mass`, `arm_length`, …).
    fn sets(&self, key: &str) -> bool {
        match key {
            "mass" => self.mass.is_some(),
            "inertia" => self.inertia.is_some(),
            "arm_length" => self.arm_length.is_some(),
            "rotor_thrust_coefficient" => self.rotor_thrust_coefficient.is_some(),
            "rotor_drag_coefficient" => self.rotor_drag_coefficient.is_some(),
            "rotor_thrust_max" => self.rotor_thrust_max.is_some(),
            "motor_time_constant" => self.motor_time_constant.is_some(),
            "min_axial_thrust" => self.min_axial_thrust.is_some(),
            _ => false,
        }
    }

    pub(super) fn apply(&self, q: &mut QuadrotorParams) {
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
        if let Some(v) = self.min_axial_thrust {
            q.min_axial_thrust = v;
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

    pub(super) fn check(&self, n: usize) -> Result<(), ScenarioError> {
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
        // Every value (masses, inertias, attachment points, cone axes and half-angles, …) is
        // checked once, by `SmqtModel::new` when the model is built (`model_error` names the key).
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
        let mut p = ModelParams {
            tool: RigidBody {
                mass: 1.0,
                inertia: Mat3::identity(),
            },
            quadrotors: [smqt_core::model::hummingbird(); N],
            attachments: [Attachment {
                r: Vec3::zeros(),
                p: Vec3::z(),
                phi: 0.5,
            }; N],
            gravity: smqt_core::model::STANDARD_GRAVITY,
            tip: Vec3::zeros(),
        };
        if let Some(preset) = self.preset {
            // the preset's parameters, from the one preset list (`crate::presets`)
            let src = crate::presets::info(preset)
                .model()
                .map_err(|e| model_error(&e))?;
            let replaced = self.attachments.is_some();
            crate::with_model!(&src, m => copy_params(m.params(), &mut p, replaced))?;
        }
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

    /// The validated model for `N` quadrotors (`SmqtModel::new` checks every value); the error
    /// names the scenario key (`model.quadrotors[1].mass`, `model.attachments[0].phi_deg`).
    pub fn build<const N: usize>(&self) -> Result<SmqtModel<N>, ScenarioError> {
        let p = self.params::<N>()?;
        SmqtModel::new(p).map_err(|e| self.where_set(model_error(&e)))
    }

    /// `model.quadrotors[i].key` as the file gives it: unchanged when `quadrotors[i]` sets the
    /// key, `model.quadrotor.key` when the value comes from `[model.quadrotor]` (applied to
    /// every quadrotor), unchanged otherwise (the preset's or the default's value).
    fn where_set(&self, mut e: ScenarioError) -> ScenarioError {
        let Some(rest) = e.path.strip_prefix("model.quadrotors[") else {
            return e;
        };
        let Some((i, key)) = rest.split_once("].") else {
            return e;
        };
        let Ok(i) = i.parse::<usize>() else {
            return e;
        };
        let each = self.quadrotors.as_ref().and_then(|q| q.get(i));
        if each.is_some_and(|q| q.sets(key)) {
            return e;
        }
        if self.quadrotor.is_some_and(|q| q.sets(key)) {
            e.path = format!("model.quadrotor.{key}");
        }
        e
    }
}

fn model_error(e: &smqt_core::ModelError) -> ScenarioError {
    use smqt_core::model::ModelError as E;
    let field = match e {
        E::NonPositive { field, .. }
        | E::NonFinite { field }
        | E::InertiaNotSpd { field }
        | E::InertiaNotPhysical { field }
        | E::TooLarge { field, .. }
        | E::ConeAngleOutOfRange { field, .. }
        | E::MinAxialThrustOutOfRange { field, .. }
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
    match e {
        // the file gives the half-angle in degrees: say it in degrees
        E::ConeAngleOutOfRange { value, .. } => ScenarioError::new(
            path,
            format!(
                "must be in (0, 90] degrees (got {})",
                smqt_core::shown::Num((value.to_degrees() * 1e9).round() / 1e9)
            ),
        ),
        _ => ScenarioError::from_core(path, e),
    }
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

impl AnyModel {
    /// The model described by a scenario's model section, for its number of quadrotors; errors
    /// name the field (`model.…`), an unsupported count names `model.attachments`.
    pub fn from_spec(spec: &ModelSpec) -> Result<Self, ScenarioError> {
        let n = spec.quad_count()?;
        crate::with_quad_count!(n, N => spec.build::<N>().map(|m| AnyModel::from(Box::new(m))),
            else Err(ScenarioError::new("model.attachments", unsupported_message(n))))
    }
}
