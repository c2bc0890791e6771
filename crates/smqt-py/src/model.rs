//! `smqt.Model`: a validated SmQT model of N quadrotors (every N in
//! `smqt_sim::sizes::QUAD_COUNTS`, 2..=8), its reduced dynamics (eq. 4), the input matrix B(r)
//! and the actuation analysis (Prop. 1).
//!
//! The core's models have a const-generic size `N`; `smqt_sim::sizes::AnyModel` holds one of the
//! supported sizes and `smqt_sim::with_model!` runs the same generic code for whichever it is.
//! The presets are `smqt_sim::presets`.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use smqt_core::dynamics::ExternalWrench;
use smqt_core::{Mat3, Real, SmqtModel, ToolState, Vec3};
use smqt_sim::presets;
use smqt_sim::scenario::{AttachmentSpec, InertiaSpec, ModelSpec, QuadSpec, RigidBodySpec};
pub use smqt_sim::sizes::AnyModel;
use smqt_sim::with_model;

use crate::convert::{self, json_to_py, py_mat, py_to_json, py_vec3, py_vec3s, py_vec6};
use crate::errors;
use crate::solver_cache::SolverCache;

/// The preset called `name` (`smqt_sim::presets`).
pub fn preset(name: &str) -> PyResult<AnyModel> {
    let p = presets::by_name(name).ok_or_else(|| errors::config(presets::unknown_message(name)))?;
    p.model()
        .map_err(|e| errors::config(format!("preset {name} is invalid: {e}")))
}

/// From the scenario file's model section (`smqt_sim::scenario::ModelSpec`, JSON form): a preset
/// with overrides, or everything explicit. Errors name the field as the CLI does.
pub fn from_json(v: serde_json::Value) -> PyResult<AnyModel> {
    let spec: ModelSpec =
        serde_json::from_value(v).map_err(|e| errors::config(format!("model: {e}")))?;
    from_spec(&spec)
}

/// From a `ModelSpec` ([`AnyModel::from_spec`] with the error as a `ConfigError`).
pub fn from_spec(spec: &ModelSpec) -> PyResult<AnyModel> {
    AnyModel::from_spec(spec).map_err(|e| errors::config(e.to_string()))
}

/// The explicit model section of `m` (no preset): every parameter.
pub fn to_spec(m: &AnyModel) -> ModelSpec {
    with_model!(m, m => spec_of(m))
}

/// The JSON form of [`to_spec`].
pub fn to_json(m: &AnyModel) -> PyResult<serde_json::Value> {
    serde_json::to_value(to_spec(m)).map_err(|e| errors::config(format!("model: {e}")))
}

/// Reads the (N, 3) thrusts Γ (tool frame, N) as a fixed array.
pub fn gammas_of<const N: usize>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[Vec3; N]> {
    let v = convert::vec3s(obj, name, N)?;
    let mut out = [Vec3::zeros(); N];
    out.copy_from_slice(&v);
    Ok(out)
}

fn rows(m: &Mat3) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

fn a3(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Every parameter of `m` as the scenario's model section (no preset, full 3×3 inertias, φ in
/// degrees as `phi_deg`).
pub fn spec_of<const N: usize>(m: &SmqtModel<N>) -> ModelSpec {
    let p = m.params();
    ModelSpec {
        preset: None,
        tool: Some(RigidBodySpec {
            mass: Some(p.tool.mass),
            inertia: Some(InertiaSpec::Full(rows(&p.tool.inertia))),
        }),
        quadrotor: None,
        quadrotors: Some(
            p.quadrotors
                .iter()
                .map(|q| QuadSpec {
                    mass: Some(q.mass),
                    inertia: Some(InertiaSpec::Full(rows(&q.inertia))),
                    arm_length: Some(q.arm_length),
                    rotor_thrust_coefficient: Some(q.rotor_thrust_coefficient),
                    rotor_drag_coefficient: Some(q.rotor_drag_coefficient),
                    rotor_thrust_max: Some(q.rotor_thrust_max),
                    motor_time_constant: Some(q.motor_time_constant),
                    min_axial_thrust: (q.min_axial_thrust > 0.0).then_some(q.min_axial_thrust),
                })
                .collect(),
        ),
        attachments: Some(
            p.attachments
                .iter()
                .map(|a| AttachmentSpec {
                    r: a3(&a.r),
                    p: a3(&a.p),
                    phi_deg: a.phi.to_degrees(),
                })
                .collect(),
        ),
        gravity: Some(p.gravity),
        tip: Some(a3(&p.tip)),
    }
}

fn input_matrix<const N: usize>(m: &SmqtModel<N>) -> nalgebra::DMatrix<Real> {
    let b = m.effectiveness();
    nalgebra::DMatrix::from_fn(6, 3 * N, |row, col| b.entry(row, col))
}

/// The actuation analysis of Prop. 1.
#[pyclass(module = "smqt", name = "Actuation", frozen, get_all)]
pub struct PyActuation {
    /// rank of B(r): 6 (fully actuated) or 5 (two quadrotors or collinear attachments).
    pub rank: usize,
    /// True when rank B = 6.
    pub fully_actuated: bool,
    /// For rank 5: the unit wrench direction n with nᵀB = 0, [F_N, F_E, F_D, M_N, M_E, M_D]
    /// (tool frame), shape (6,); None when fully actuated.
    pub missing_direction: Option<Py<PyAny>>,
    /// For rank 5: the joint line as (point (3,), unit direction (3,)), tool frame (m); else None.
    pub joint_line: Option<(Py<PyAny>, Py<PyAny>)>,
}

#[pymethods]
impl PyActuation {
    fn __repr__(&self) -> String {
        format!(
            "Actuation(rank={}, fully_actuated={})",
            self.rank,
            if self.fully_actuated { "True" } else { "False" }
        )
    }
}

/// A validated SmQT model: the tool, N quadrotors, their attachments (joint points rᵢ, cone axes
/// pᵢ, half-angles φᵢ), gravity and the tool-tip offset d.
///
/// Conventions: SI units; world frame NED (gravity +g e₃); tool frame {T} with N-E-D axes at the
/// tool's centre of mass; rotations body → world (R₀); angular velocities in the body's own frame
/// (ω₀ in {T}). Rotations are given as a (3, 3) matrix or a unit quaternion [w, x, y, z].
///
/// Build with `Model.preset(name)`, `Model.from_toml(path)` or `Model.from_dict(d)`.
#[pyclass(module = "smqt", name = "Model", frozen)]
pub struct PyModel {
    /// The model.
    pub inner: AnyModel,
    /// Pristine allocators for `smqt.allocate` (built on first use).
    pub cache: std::sync::Mutex<SolverCache>,
}

impl Clone for PyModel {
    fn clone(&self) -> Self {
        Self::new(self.inner.clone())
    }
}

impl PyModel {
    /// Wraps a model.
    pub fn new(inner: AnyModel) -> Self {
        Self {
            inner,
            cache: std::sync::Mutex::new(SolverCache::default()),
        }
    }

    /// The `model` argument of a function: an `smqt.Model`, or an input error naming its type.
    pub fn arg<'a, 'py>(model: &'a Bound<'py, PyAny>) -> PyResult<&'a Bound<'py, PyModel>> {
        model.cast::<PyModel>().map_err(|_| {
            errors::input(format!(
                "model: expected smqt.Model, got {}",
                convert::type_name(model)
            ))
        })
    }
}

/// Reads a TOML file into JSON; a scenario file's `[model]` table is used when present.
fn toml_file_json(path: &std::path::Path) -> PyResult<serde_json::Value> {
    let text = smqt_sim::input_file::text(path)
        .map_err(|e| errors::config(format!("{}: {e}", path.display())))?;
    let v: serde_json::Value =
        toml::from_str(&text).map_err(|e| errors::config(format!("{}: {e}", path.display())))?;
    Ok(match v.get("model") {
        Some(m) if m.is_object() => m.clone(),
        _ => v,
    })
}

#[pymethods]
impl PyModel {
    /// A model preset: "s2qt-prototype" (the paper's S2QT prototype, Sec. IV-A), "s2qt-ideal"
    /// (Theorem 1's assumptions, eq. 9) or "s3qt" (three quadrotors, Fig. 1/7).
    #[staticmethod]
    fn preset(name: &str) -> PyResult<Self> {
        Ok(Self::new(preset(name)?))
    }

    /// The names of the presets with a one-line description each, as a dict.
    #[staticmethod]
    fn presets(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let d = PyDict::new(py);
        for p in presets::PRESETS {
            d.set_item(p.name, p.description)?;
        }
        Ok(d)
    }

    /// A model from a TOML file: a model file, or a scenario file (its `[model]` table).
    #[staticmethod]
    fn from_toml(path: std::path::PathBuf) -> PyResult<Self> {
        let v = toml_file_json(&path)?;
        Ok(Self::new(from_json(v).map_err(|e| {
            Python::attach(|py| errors::config(format!("{}: {}", path.display(), e.value(py))))
        })?))
    }

    /// A model from a dict with the keys of `to_dict()` (the scenario file's model section).
    /// Raises ConfigError naming the field when a value is missing or invalid.
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyAny>) -> PyResult<Self> {
        if !d.is_instance_of::<PyDict>() {
            return Err(errors::input(format!(
                "d: expected a dict, got {}",
                convert::type_name(d)
            )));
        }
        let v = py_to_json(d, "model")?;
        Ok(Self::new(from_json(v)?))
    }

    /// Every parameter as a dict (masses kg, inertias kg·m² as 3×3 nested lists, attachments rᵢ
    /// and pᵢ in the tool frame (m), φᵢ in rad, tip offset d (m), gravity (m/s²), rotor limits):
    /// the keys of the scenario file's model section. `Model.from_dict(m.to_dict())` is `m`.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &to_json(&self.inner)?)
    }

    /// Number of quadrotors N.
    #[getter]
    fn n(&self) -> usize {
        self.inner.quad_count()
    }

    /// Total mass m = Σᵢ₌₀ⁿ mᵢ of tool and quadrotors (kg).
    #[getter]
    fn mass_total(&self) -> f64 {
        with_model!(&self.inner, m => m.mass_total())
    }

    /// Gravity g along the world's D axis (m/s²).
    #[getter]
    fn g(&self) -> f64 {
        with_model!(&self.inner, m => m.gravity())
    }

    /// Tool-tip offset d from the tool's centre of mass, tool frame (m), shape (3,).
    #[getter]
    fn tip<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        py_vec3(py, &with_model!(&self.inner, m => m.tip()))
    }

    /// Joint points rᵢ (tool frame, m), shape (N, 3).
    #[getter]
    fn attachment_points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v: Vec<Vec3> = with_model!(&self.inner, m => (0..m.params().attachments.len()).map(|i| m.r(i)).collect());
        py_vec3s(py, &v)
    }

    /// Unit cone axes pᵢ (tool frame), shape (N, 3).
    #[getter]
    fn cone_axes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v: Vec<Vec3> =
            with_model!(&self.inner, m => m.cones().iter().map(|c| c.axis).collect());
        py_vec3s(py, &v)
    }

    /// Cone half-angles φᵢ (rad), shape (N,).
    #[getter]
    fn cone_half_angles<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let v: Vec<f64> =
            with_model!(&self.inner, m => m.cones().iter().map(|c| c.half_angle).collect());
        convert::arr1(py, &v)
    }

    /// Largest total thrust λ_max,i = 4 f_max of each quadrotor (N), shape (N,).
    #[getter]
    fn thrust_max<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let v: Vec<f64> = with_model!(&self.inner, m => m.thrust_max().to_vec());
        convert::arr1(py, &v)
    }

    /// J̄ = J₀ − Σ mᵢ S(rᵢ)², the lower-right block of M (kg·m²), shape (3, 3).
    #[getter]
    fn inertia_bar<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py_mat(py, &with_model!(&self.inner, m => m.inertia_bar()))
    }

    /// The lumped inertia M(R₀) of eq. (4), shape (6, 6), symmetric positive definite
    /// (blocks in kg, kg·m, kg·m²). `R0`: tool → world rotation, (3, 3) or quaternion [w, x, y, z].
    #[pyo3(name = "mass_matrix")]
    fn py_mass_matrix<'py>(
        &self,
        py: Python<'py>,
        r0: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let r = convert::rotation(r0, "R0")?;
        py_mat(py, &with_model!(&self.inner, m => m.mass_matrix(&r)))
    }

    /// The Coriolis/centrifugal term C(R₀, ω₀) of eq. (4), shape (6,): first three in the world
    /// frame (N), last three in the tool frame (N·m). `omega0`: tool angular velocity, tool frame
    /// (rad/s).
    #[pyo3(name = "coriolis")]
    fn py_coriolis<'py>(
        &self,
        py: Python<'py>,
        r0: &Bound<'py, PyAny>,
        omega0: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let r = convert::rotation(r0, "R0")?;
        let w = convert::vec3(omega0, "omega0")?;
        Ok(py_vec6(
            py,
            &with_model!(&self.inner, m => m.coriolis(&r, &w)),
        ))
    }

    /// The gravity term G(R₀) of eq. (4), shape (6,): [-m g e₃ (world, N); -g S(Σmᵢrᵢ) R₀ᵀe₃ (tool,
    /// N·m)].
    #[pyo3(name = "gravity")]
    fn py_gravity<'py>(
        &self,
        py: Python<'py>,
        r0: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let r = convert::rotation(r0, "R0")?;
        Ok(py_vec6(
            py,
            &with_model!(&self.inner, m => m.gravity_term(&r)),
        ))
    }

    /// The input matrix B(r) of eq. (7), shape (6, 3N): B Γ = [Σ Γᵢ; Σ rᵢ × Γᵢ] (tool frame), with
    /// Γ the thrusts stacked as [Γ₁; …; Γ_N] (i.e. `gammas.reshape(-1)`).
    fn input_matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py_mat(py, &with_model!(&self.inner, m => input_matrix(m)))
    }

    /// The wrench [F; M] (tool frame, N and N·m about the tool's centre of mass) produced by the
    /// thrusts `gammas` (N, 3), tool frame (N). Shape (6,).
    fn wrench_of<'py>(
        &self,
        py: Python<'py>,
        gammas: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let w = with_model!(&self.inner, m => {
            let g = gammas_of(gammas, "gammas")?;
            m.wrench_of(&g)
        });
        Ok(py_vec6(py, &w.to_vector()))
    }

    /// Forward dynamics of eq. (4): ξ̇ = M⁻¹(R̄BΓ + F_e − C − G), shape (6,) — the tool's linear
    /// acceleration ẍ₀ (world frame, m/s²) then its angular acceleration ω̇₀ (tool frame, rad/s²).
    ///
    /// `R0` tool → world rotation; `omega0` (3,) tool frame (rad/s); `gammas` (N, 3) thrusts Γᵢ,
    /// tool frame (N); `f_ext` (3,) external force at the tool's centre of mass, world frame (N);
    /// `tau_ext` (3,) external torque, tool frame (N·m).
    #[pyo3(signature = (R0, omega0, gammas, f_ext=None, tau_ext=None))]
    #[allow(non_snake_case)]
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        R0: &Bound<'py, PyAny>,
        omega0: &Bound<'py, PyAny>,
        gammas: &Bound<'py, PyAny>,
        f_ext: Option<&Bound<'py, PyAny>>,
        tau_ext: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let state = ToolState {
            position: Vec3::zeros(),
            velocity: Vec3::zeros(),
            attitude: convert::rotation(R0, "R0")?,
            omega: convert::vec3(omega0, "omega0")?,
        };
        let ext = ExternalWrench {
            force_world: convert::vec3_or_zero(f_ext, "f_ext")?,
            torque_tool: convert::vec3_or_zero(tau_ext, "tau_ext")?,
        };
        let xi_dot = with_model!(&self.inner, m => {
            let g = gammas_of(gammas, "gammas")?;
            m.forward_dynamics(&state, &g, &ext)
        });
        Ok(py_vec6(py, &xi_dot))
    }

    /// The actuation analysis of Prop. 1: `rank` of B(r), `fully_actuated`, and for rank 5 the
    /// `missing_direction` n (nᵀB = 0, the moment about the joint line) and the `joint_line`.
    fn actuation(&self, py: Python<'_>) -> PyResult<PyActuation> {
        let a = *with_model!(&self.inner, m => m.actuation());
        Ok(PyActuation {
            rank: a.rank,
            fully_actuated: a.fully_actuated(),
            missing_direction: a.missing_direction.map(|n| py_vec6(py, &n).unbind()),
            joint_line: a
                .joint_line
                .map(|(p, u)| (py_vec3(py, &p).unbind(), py_vec3(py, &u).unbind())),
        })
    }

    /// Force closure (Prop. 2): can every wrench direction be produced under the cones (thrust
    /// unbounded)? Returns a dict: `holds` (bool), `rank` of B, `internal_force_margin` s* (≥ 0,
    /// > 0 iff a strictly internal force exists), `internal_force` ((N, 3), tool frame, N, each
    /// |Γᵢ| ≤ 1) and `angle_margin` (rad; closure survives every φᵢ reduced by it if positive, needs
    /// them widened by −angle_margin if negative; None for rank 5). Solved with clarabel.
    fn force_closure<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let fc = with_model!(&self.inner, m => smqt_core::design::force_closure(m))
            .map_err(|e| errors::config(format!("force closure: {e}")))?;
        let d = PyDict::new(py);
        d.set_item("holds", fc.holds)?;
        d.set_item("rank", fc.rank)?;
        d.set_item("internal_force_margin", fc.internal_force_margin)?;
        d.set_item("internal_force", py_vec3s(py, &fc.internal_force)?)?;
        d.set_item("angle_margin", fc.angle_margin)?;
        Ok(d)
    }

    /// Load capability: for each load axis (force N/E/D at the tool tip, moment N/E/D) and sign,
    /// the largest load (N or N·m) the system can hold while hovering level (`level`) and the
    /// best over tool tilts up to `max_tilt` (rad, default 15° = 0.2618) on a `tilt_steps` grid
    /// per axis (`tilted`: value, roll, pitch in rad), under the cones and thrust limits.
    /// `None` = the hover itself is infeasible. Returns a dict: weight (N), max_tilt, tilt_steps,
    /// entries (a list of dicts: axis, sign, level, tilted).
    #[pyo3(signature = (max_tilt=None, tilt_steps=31))]
    fn capability<'py>(
        &self,
        py: Python<'py>,
        max_tilt: Option<f64>,
        tilt_steps: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut opts = smqt_core::design::CapabilityOptions::default();
        if let Some(t) = max_tilt {
            opts.max_tilt = t;
        }
        opts.tilt_steps = tilt_steps;
        let rep = py
            .detach(|| with_model!(&self.inner, m => smqt_core::design::capability(m, &opts)))
            .map_err(|e| errors::config(format!("capability: {e}")))?;
        let d = PyDict::new(py);
        d.set_item("weight", rep.weight)?;
        d.set_item("max_tilt", rep.options.max_tilt)?;
        d.set_item("tilt_steps", rep.options.tilt_steps)?;
        let entries = pyo3::types::PyList::empty(py);
        for e in &rep.entries {
            let x = PyDict::new(py);
            x.set_item("axis", e.axis.name())?;
            x.set_item("sign", e.sign)?;
            x.set_item("level", e.level)?;
            match e.tilted {
                Some(t) => {
                    let y = PyDict::new(py);
                    y.set_item("value", t.value)?;
                    y.set_item("roll", t.roll)?;
                    y.set_item("pitch", t.pitch)?;
                    x.set_item("tilted", y)?;
                }
                None => x.set_item("tilted", py.None())?,
            }
            entries.append(x)?;
        }
        d.set_item("entries", entries)?;
        Ok(d)
    }

    /// The largest scale a ≥ 0 of the extra wrench `direction` ((6,), [F; M] tool frame) that can
    /// be held on top of the hover wrench at attitude `R0`, under the cones and thrust limits
    /// (N or N·m per unit of `direction`); None when even the hover is infeasible.
    #[allow(non_snake_case)]
    fn max_load(
        &self,
        R0: &Bound<'_, PyAny>,
        direction: &Bound<'_, PyAny>,
    ) -> PyResult<Option<f64>> {
        let r = convert::rotation(R0, "R0")?;
        let v = convert::array_of_shape(direction, "direction", &[6])?;
        let w = smqt_core::Vec6::from_column_slice(&v);
        with_model!(&self.inner, m => smqt_core::design::max_load(m, &r, &w))
            .map_err(|e| errors::config(format!("max_load: {e}")))
    }

    fn __repr__(&self) -> String {
        let mass = with_model!(&self.inner, m => m.mass_total());
        format!(
            "Model(n={}, mass_total={mass:.3} kg)",
            self.inner.quad_count()
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        match other.cast::<PyModel>() {
            Ok(o) => {
                let (a, b) = (to_json(&self.inner).ok(), to_json(&o.get().inner).ok());
                a.is_some() && a == b
            }
            Err(_) => false,
        }
    }

    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        to_json(&self.inner)
            .map(|v| v.to_string())
            .unwrap_or_default()
            .hash(&mut h);
        h.finish()
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyAny>,))> {
        let cls = py.get_type::<PyModel>().getattr("from_dict")?;
        Ok((cls, (self.to_dict(py)?,)))
    }
}
