//! Tool controllers (Theorems 1 and 2): `S2qtController`, `S3qtController`, with the state and
//! reference types `ToolState` and `Reference`.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use smqt_core::control::{
    ControlError, Diagnostics, Gains, S2qtController, S3qtController, ToolController, ToolReference,
};
use smqt_core::{Rot3, ToolState, Vec3, Wrench};

use crate::convert::{self, py_mat, py_vec3, py_vec6};
use crate::errors;
use crate::model::{AnyModel, PyModel};
use smqt_sim::record::quat_wxyz;

fn opt<'a, 'py>(o: &'a Option<Bound<'py, PyAny>>) -> Option<&'a Bound<'py, PyAny>> {
    o.as_ref().filter(|x| !x.is_none())
}

/// The tool's state: position x₀ and velocity ẋ₀ of its centre of mass (world NED, m and m/s),
/// attitude R₀ (tool → world; a (3, 3) matrix or a quaternion [w, x, y, z]) and angular velocity
/// ω₀ (tool frame, rad/s). Omitted fields are zero (identity attitude).
#[pyclass(module = "smqt", name = "ToolState", frozen)]
#[derive(Clone)]
pub struct PyToolState {
    /// The state.
    pub inner: ToolState,
}

#[pymethods]
impl PyToolState {
    #[new]
    #[pyo3(signature = (position=None, velocity=None, attitude=None, omega=None))]
    fn new(
        position: Option<Bound<'_, PyAny>>,
        velocity: Option<Bound<'_, PyAny>>,
        attitude: Option<Bound<'_, PyAny>>,
        omega: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        Ok(Self {
            inner: ToolState {
                position: convert::vec3_or_zero(opt(&position), "position")?,
                velocity: convert::vec3_or_zero(opt(&velocity), "velocity")?,
                attitude: match opt(&attitude) {
                    Some(a) => convert::rotation(a, "attitude")?,
                    None => Rot3::identity(),
                },
                omega: convert::vec3_or_zero(opt(&omega), "omega")?,
            },
        })
    }
    /// x₀, world (m), shape (3,).
    #[getter]
    fn position<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        py_vec3(py, &self.inner.position)
    }
    /// ẋ₀, world (m/s), shape (3,).
    #[getter]
    fn velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        py_vec3(py, &self.inner.velocity)
    }
    /// R₀ (tool → world), shape (3, 3).
    #[getter]
    fn attitude<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py_mat(py, self.inner.attitude.matrix())
    }
    /// R₀ as a unit quaternion [w, x, y, z], shape (4,).
    #[getter]
    fn quaternion<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        convert::arr1(py, &quat_wxyz(&self.inner.attitude))
    }
    /// ω₀, tool frame (rad/s), shape (3,).
    #[getter]
    fn omega<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        py_vec3(py, &self.inner.omega)
    }
    /// Tool-tip position y = x₀ + R₀ d (world, m) for the tip offset `d` (tool frame, m).
    fn tip_position<'py>(
        &self,
        py: Python<'py>,
        d: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let d = convert::vec3(d, "d")?;
        Ok(py_vec3(py, &self.inner.tip_position(&d)))
    }
    fn __repr__(&self) -> String {
        let p = self.inner.position;
        format!(
            "ToolState(position=[{:.4}, {:.4}, {:.4}], ...)",
            p.x, p.y, p.z
        )
    }
}

/// A tool-tip reference at one instant: tip position y_d, velocity ẏ_d, acceleration ÿ_d (world
/// NED; m, m/s, m/s²); desired attitude R_d (tool → world) with ω_d and ω̇_d in the desired tool
/// frame (rad/s, rad/s²), used by the S3QT controller; and the pointing direction γ_d (world,
/// unit) of the joint line, used by the S2QT controller (default: R_d's first column).
#[pyclass(module = "smqt", name = "Reference", frozen)]
#[derive(Clone)]
pub struct PyReference {
    /// The reference.
    pub inner: ToolReference,
}

#[pymethods]
impl PyReference {
    #[new]
    #[pyo3(signature = (tip_position, tip_velocity=None, tip_acceleration=None, attitude=None, omega=None, omega_dot=None, pointing=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        tip_position: Bound<'_, PyAny>,
        tip_velocity: Option<Bound<'_, PyAny>>,
        tip_acceleration: Option<Bound<'_, PyAny>>,
        attitude: Option<Bound<'_, PyAny>>,
        omega: Option<Bound<'_, PyAny>>,
        omega_dot: Option<Bound<'_, PyAny>>,
        pointing: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let attitude = match opt(&attitude) {
            Some(a) => convert::rotation(a, "attitude")?,
            None => Rot3::identity(),
        };
        let pointing = match opt(&pointing) {
            Some(p) => {
                let v = convert::vec3(p, "pointing")?;
                let n = v.norm();
                if n < 1e-9 {
                    return Err(errors::input("pointing: must be a non-zero vector"));
                }
                v / n
            }
            None => attitude * Vec3::x(),
        };
        Ok(Self {
            inner: ToolReference {
                tip_position: convert::vec3(&tip_position, "tip_position")?,
                tip_velocity: convert::vec3_or_zero(opt(&tip_velocity), "tip_velocity")?,
                tip_acceleration: convert::vec3_or_zero(
                    opt(&tip_acceleration),
                    "tip_acceleration",
                )?,
                attitude,
                omega: convert::vec3_or_zero(opt(&omega), "omega")?,
                omega_dot: convert::vec3_or_zero(opt(&omega_dot), "omega_dot")?,
                pointing,
            },
        })
    }
    /// y_d, world (m).
    #[getter]
    fn tip_position<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        py_vec3(py, &self.inner.tip_position)
    }
    /// ẏ_d, world (m/s).
    #[getter]
    fn tip_velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        py_vec3(py, &self.inner.tip_velocity)
    }
    /// ÿ_d, world (m/s²).
    #[getter]
    fn tip_acceleration<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        py_vec3(py, &self.inner.tip_acceleration)
    }
    /// R_d (tool → world), shape (3, 3).
    #[getter]
    fn attitude<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py_mat(py, self.inner.attitude.matrix())
    }
    /// ω_d, desired tool frame (rad/s).
    #[getter]
    fn omega<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        py_vec3(py, &self.inner.omega)
    }
    /// ω̇_d, desired tool frame (rad/s²).
    #[getter]
    fn omega_dot<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        py_vec3(py, &self.inner.omega_dot)
    }
    /// γ_d, world (unit).
    #[getter]
    fn pointing<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        py_vec3(py, &self.inner.pointing)
    }
    fn __repr__(&self) -> String {
        let p = self.inner.tip_position;
        format!(
            "Reference(tip_position=[{:.4}, {:.4}, {:.4}], ...)",
            p.x, p.y, p.z
        )
    }
}

/// What a controller reports with each wrench.
#[pyclass(module = "smqt", name = "Diagnostics", frozen, get_all)]
pub struct PyDiagnostics {
    /// e_y = y − y_d: tool-tip position error, world (m), shape (3,).
    pub tip_error: Py<PyAny>,
    /// ė_x = ẋ₀ − ẋ_d: velocity error of the centre of mass, world (m/s), shape (3,).
    pub velocity_error: Py<PyAny>,
    /// Attitude error, tool frame (dimensionless), shape (3,): ½(R_dᵀR₀ − R₀ᵀR_d)^∨ (S3QT) or
    /// the reduced-attitude error of the pointing axis (S2QT).
    pub attitude_error: Py<PyAny>,
    /// Attitude error angle (rad).
    pub attitude_error_angle: f64,
    /// Angular-velocity error, tool frame (rad/s), shape (3,).
    pub omega_error: Py<PyAny>,
    /// The Lyapunov value V of the law.
    pub lyapunov: f64,
    /// The wrench component along the missing direction that was removed (S2QT; 0 otherwise).
    pub unactuated_removed: f64,
}

#[pymethods]
impl PyDiagnostics {
    /// The fields as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("tip_error", self.tip_error.bind(py))?;
        d.set_item("velocity_error", self.velocity_error.bind(py))?;
        d.set_item("attitude_error", self.attitude_error.bind(py))?;
        d.set_item("attitude_error_angle", self.attitude_error_angle)?;
        d.set_item("omega_error", self.omega_error.bind(py))?;
        d.set_item("lyapunov", self.lyapunov)?;
        d.set_item("unactuated_removed", self.unactuated_removed)?;
        Ok(d)
    }
    fn __repr__(&self) -> String {
        format!(
            "Diagnostics(lyapunov={:.6e}, attitude_error_angle={:.4})",
            self.lyapunov, self.attitude_error_angle
        )
    }
}

pub fn diagnostics_to_py(py: Python<'_>, d: &Diagnostics) -> PyDiagnostics {
    PyDiagnostics {
        tip_error: py_vec3(py, &d.tip_error).unbind(),
        velocity_error: py_vec3(py, &d.velocity_error).unbind(),
        attitude_error: py_vec3(py, &d.attitude_error).unbind(),
        attitude_error_angle: d.attitude_error_angle,
        omega_error: py_vec3(py, &d.omega_error).unbind(),
        lyapunov: d.lyapunov,
        unactuated_removed: d.unactuated_removed,
    }
}

const GAIN_NAMES: [&str; 5] = ["k_e", "k_y", "k_x", "k_omega", "k_r"];

/// Gains from None (defaults), a dict (missing keys take the defaults) or a Gains-like object.
pub fn gains_arg(obj: Option<&Bound<'_, PyAny>>, defaults: Gains) -> PyResult<Gains> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(defaults);
    };
    let d = obj.cast::<PyDict>().map_err(|_| {
        errors::input(format!(
            "gains: expected a dict with keys {GAIN_NAMES:?}, got {}",
            convert::type_name(obj)
        ))
    })?;
    let mut g = defaults;
    for (k, v) in d.iter() {
        let key: String = k
            .extract()
            .map_err(|_| errors::config("gains: keys must be strings"))?;
        let slot = match key.as_str() {
            "k_e" => &mut g.k_e,
            "k_y" => &mut g.k_y,
            "k_x" => &mut g.k_x,
            "k_omega" => &mut g.k_omega,
            "k_r" => &mut g.k_r,
            _ => {
                return Err(errors::config(format!(
                    "gains.{key}: unknown gain; valid: {}",
                    GAIN_NAMES.join(", ")
                )))
            }
        };
        *slot = v.extract::<f64>().map_err(|_| {
            errors::config(format!(
                "gains.{key}: expected a number, got {}",
                convert::type_name(&v)
            ))
        })?;
    }
    g.validate().map_err(|e| errors::config(e.to_string()))?;
    Ok(g)
}

pub fn gains_to_py<'py>(py: Python<'py>, g: &Gains) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("k_e", g.k_e)?;
    d.set_item("k_y", g.k_y)?;
    d.set_item("k_x", g.k_x)?;
    d.set_item("k_omega", g.k_omega)?;
    d.set_item("k_r", g.k_r)?;
    Ok(d)
}

/// An instance of the class `T` (`smqt.{class}`), or a dict of its constructor's keywords (the
/// class is called with them); anything else is an input error naming `what`.
fn instance_or_kwargs<'py, T: pyo3::PyClass>(
    obj: &Bound<'py, PyAny>,
    what: &str,
    class: &str,
) -> PyResult<Bound<'py, T>> {
    if let Ok(s) = obj.cast::<T>() {
        return Ok(s.clone());
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let cls = obj.py().get_type::<T>();
        return Ok(cls.call((), Some(d))?.cast_into::<T>()?);
    }
    Err(errors::input(format!(
        "{what}: expected smqt.{class} or a dict, got {}",
        convert::type_name(obj)
    )))
}

/// A state from a ToolState or a dict of its constructor's keywords.
pub fn state_arg(obj: &Bound<'_, PyAny>) -> PyResult<ToolState> {
    Ok(
        instance_or_kwargs::<PyToolState>(obj, "state", "ToolState")?
            .get()
            .inner,
    )
}

/// A reference from a Reference or a dict of its constructor's keywords.
pub fn reference_arg(obj: &Bound<'_, PyAny>) -> PyResult<ToolReference> {
    Ok(
        instance_or_kwargs::<PyReference>(obj, "reference", "Reference")?
            .get()
            .inner,
    )
}

fn control_error(e: ControlError) -> PyErr {
    errors::input(e.to_string())
}

fn output<'py>(
    py: Python<'py>,
    r: Result<(Wrench, Diagnostics), ControlError>,
) -> PyResult<(Bound<'py, PyAny>, PyDiagnostics)> {
    let (w, d) = r.map_err(control_error)?;
    Ok((py_vec6(py, &w.to_vector()), diagnostics_to_py(py, &d)))
}

fn model_arg(model: &Bound<'_, PyAny>) -> PyResult<AnyModel> {
    Ok(PyModel::arg(model)?.get().inner.clone())
}

/// Theorem 1's controller for two quadrotors (S2QT): tool-tip position tracking with a pointing
/// direction γ_d for the joint line; the moment about the joint line is not actuated and is
/// removed from M_d.
///
/// `gains`: dict with any of k_e (N/m), k_y (1/s), k_x (N·s/m), k_omega (N·m·s/rad), k_r (N·m);
/// missing keys take `S2qtController.default_gains()`.
#[pyclass(module = "smqt", name = "S2qtController", frozen)]
pub struct PyS2qt {
    inner: S2qtController,
}

#[pymethods]
impl PyS2qt {
    #[new]
    #[pyo3(signature = (model, gains=None))]
    fn new(model: &Bound<'_, PyAny>, gains: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let gains = gains_arg(gains, S2qtController::default_gains())?;
        let m = match model_arg(model)? {
            AnyModel::N2(m) => *m,
            other => {
                return Err(errors::config(format!(
                    "{} (this model has {})",
                    smqt_core::ModelError::NotS2qt,
                    other.quad_count()
                )))
            }
        };
        let inner = S2qtController::new(m, gains).map_err(|e| errors::config(e.to_string()))?;
        Ok(Self { inner })
    }

    /// The default gains (dict).
    #[staticmethod]
    fn default_gains(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        gains_to_py(py, &S2qtController::default_gains())
    }

    /// The gains in use (dict).
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        gains_to_py(py, self.inner.gains())
    }

    /// The pointing axis u (tool frame, unit): the joint line.
    #[getter]
    fn pointing_axis<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        py_vec3(py, &self.inner.pointing_axis())
    }

    /// The desired wrench [F_d; M_d] (tool frame; N and N·m about the tool's centre of mass),
    /// shape (6,), and the diagnostics. `state`: ToolState (or dict); `reference`: Reference (or
    /// dict); `tip_force`: measured external force at the tip, world (N), compensated when given.
    #[pyo3(signature = (state, reference, tip_force=None))]
    fn update<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        reference: &Bound<'py, PyAny>,
        tip_force: Option<Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyAny>, PyDiagnostics)> {
        let s = state_arg(state)?;
        let r = reference_arg(reference)?;
        let f = match opt(&tip_force) {
            Some(f) => Some(convert::vec3(f, "tip_force")?),
            None => None,
        };
        output(py, self.inner.update(&s, &r, f))
    }
}

type S3Box<const N: usize> = Box<S3qtController<N>>;

smqt_sim::sized_enum! {
    /// Theorem 2's controller of any size (N = 2 is never built: the constructor refuses it).
    enum AnyS3(S3Box)
}

/// Theorem 2's controller for any fully actuated model (N ≥ 3, non-collinear joints): full
/// tool-tip pose tracking (y, R₀) → (y_d, R_d).
///
/// `gains`: as for S2qtController; defaults `S3qtController.default_gains()`.
#[pyclass(module = "smqt", name = "S3qtController", frozen)]
pub struct PyS3qt {
    inner: AnyS3,
}

#[pymethods]
impl PyS3qt {
    #[new]
    #[pyo3(signature = (model, gains=None))]
    fn new(model: &Bound<'_, PyAny>, gains: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let gains = gains_arg(gains, S3qtController::<3>::default_gains())?;
        let cfg = |e: smqt_core::control::ConfigError| errors::config(e.to_string());
        let model = model_arg(model)?;
        let inner = smqt_sim::with_model!(&model, m => AnyS3::from(Box::new(
            S3qtController::new(*m, gains).map_err(cfg)?
        )));
        Ok(Self { inner })
    }

    /// The default gains (dict).
    #[staticmethod]
    fn default_gains(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        gains_to_py(py, &S3qtController::<3>::default_gains())
    }

    /// The gains in use (dict).
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let g = smqt_sim::dispatch_sized!(&self.inner, AnyS3, c => *c.gains());
        gains_to_py(py, &g)
    }

    /// The desired wrench [F_d; M_d] (tool frame; N and N·m about the tool's centre of mass),
    /// shape (6,), and the diagnostics. Arguments as for `S2qtController.update`.
    #[pyo3(signature = (state, reference, tip_force=None))]
    fn update<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        reference: &Bound<'py, PyAny>,
        tip_force: Option<Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyAny>, PyDiagnostics)> {
        let s = state_arg(state)?;
        let r = reference_arg(reference)?;
        let f = match opt(&tip_force) {
            Some(f) => Some(convert::vec3(f, "tip_force")?),
            None => None,
        };
        let out = smqt_sim::dispatch_sized!(&self.inner, AnyS3, c => c.update(&s, &r, f));
        output(py, out)
    }
}
