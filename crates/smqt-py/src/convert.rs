//! Conversions between Python objects and the core's nalgebra types.
//!
//! Inputs: anything `numpy.asarray(x, dtype=float64)` accepts (arrays, lists, tuples, scalars).
//! The shape is checked and every value must be finite; a violation raises `InputError` naming the
//! argument, the expected shape and what was given. Outputs: new `float64` numpy arrays (C order).

use nalgebra::{Quaternion, UnitQuaternion};
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use smqt_core::{so3, Mat3, Rot3, Vec3, Vec6};

use crate::errors;

static ASARRAY: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
static FLOAT64: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

/// A float64 array read from Python: values in C order and the shape.
pub struct Array {
    /// Values, C (row-major) order.
    pub data: Vec<f64>,
    /// Shape.
    pub shape: Vec<usize>,
}

fn shape_text(shape: &[usize]) -> String {
    match shape.len() {
        0 => "() (a scalar)".into(),
        1 => format!("({},)", shape[0]),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The Python type name of `obj` (for messages).
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// Reads `obj` as a float64 array (any shape). Raises `InputError` if it cannot be converted.
pub fn to_array(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Array> {
    let py = obj.py();
    if obj.is_none() {
        return Err(errors::input(format!(
            "{name}: expected an array of real numbers, got None"
        )));
    }
    if obj.is_instance_of::<PyString>() {
        return Err(errors::input(format!(
            "{name}: expected an array of real numbers, got str"
        )));
    }
    let arr: Bound<'_, PyArrayDyn<f64>> = match obj.cast::<PyArrayDyn<f64>>() {
        Ok(a) => a.clone(),
        Err(_) => {
            let asarray = ASARRAY.get_or_try_init(py, || -> PyResult<Py<PyAny>> {
                Ok(py.import("numpy")?.getattr("asarray")?.unbind())
            })?;
            let f64_type = FLOAT64.get_or_try_init(py, || -> PyResult<Py<PyAny>> {
                Ok(py.import("numpy")?.getattr("float64")?.unbind())
            })?;
            let kwargs = PyDict::new(py);
            kwargs.set_item("dtype", f64_type.bind(py))?;
            let converted = asarray.bind(py).call((obj,), Some(&kwargs)).map_err(|e| {
                errors::input(format!(
                    "{name}: expected an array of real numbers, got {} ({})",
                    type_name(obj),
                    e.value(py)
                ))
            })?;
            converted.cast_into::<PyArrayDyn<f64>>().map_err(|_| {
                errors::input(format!(
                    "{name}: expected an array of real numbers, got {}",
                    type_name(obj)
                ))
            })?
        }
    };
    let ro = arr
        .try_readonly()
        .map_err(|e| errors::input(format!("{name}: the array cannot be read ({e})")))?;
    let shape = ro.shape().to_vec();
    let data: Vec<f64> = ro.as_array().iter().copied().collect();
    Ok(Array { data, shape })
}

fn check_finite(a: &Array, name: &str) -> PyResult<()> {
    if a.data.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(errors::input(format!(
            "{name}: every value must be finite (got NaN or inf)"
        )))
    }
}

/// Reads an array of exactly `shape`, finite.
pub fn array_of_shape(obj: &Bound<'_, PyAny>, name: &str, shape: &[usize]) -> PyResult<Vec<f64>> {
    let a = to_array(obj, name)?;
    if a.shape != shape {
        return Err(errors::input(format!(
            "{name}: expected shape {}, got {}",
            shape_text(shape),
            shape_text(&a.shape)
        )));
    }
    check_finite(&a, name)?;
    Ok(a.data)
}

/// A finite scalar.
pub fn scalar(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    if obj.is_instance_of::<PyBool>() {
        return Err(errors::input(format!(
            "{name}: expected a real number, got bool"
        )));
    }
    let a = to_array(obj, name)?;
    if !(a.shape.is_empty() || a.shape == [1]) {
        return Err(errors::input(format!(
            "{name}: expected a real number, got an array of shape {}",
            shape_text(&a.shape)
        )));
    }
    check_finite(&a, name)?;
    Ok(a.data[0])
}

/// A 3-vector (shape (3,)).
pub fn vec3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec3> {
    let d = array_of_shape(obj, name, &[3])?;
    Ok(Vec3::new(d[0], d[1], d[2]))
}

/// An optional 3-vector; `None` gives zero.
pub fn vec3_or_zero(obj: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Vec3> {
    match obj {
        Some(o) if !o.is_none() => vec3(o, name),
        _ => Ok(Vec3::zeros()),
    }
}

/// A 3×3 matrix (shape (3, 3), rows first).
pub fn mat3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Mat3> {
    let d = array_of_shape(obj, name, &[3, 3])?;
    Ok(Mat3::from_row_slice(&d))
}

/// `n` 3-vectors (shape (n, 3)).
pub fn vec3s(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<Vec3>> {
    let d = array_of_shape(obj, name, &[n, 3])?;
    Ok(d.chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect())
}

/// A rotation (tool → world): a (3, 3) rotation matrix (orthonormal within
/// [`so3::ORTHONORMAL_TOL`], det +1; projected onto SO(3) exactly to round-off, so an
/// orthonormal matrix is used unchanged: [`so3::nearest_rotation`]) or a unit quaternion
/// `[w, x, y, z]` (Hamilton; normalised here, must be non-zero). Anything else raises `InputError`
/// naming `name`.
pub fn rotation(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Rot3> {
    let a = to_array(obj, name)?;
    match a.shape.as_slice() {
        [3, 3] => {
            check_finite(&a, name)?;
            let m = Mat3::from_row_slice(&a.data);
            so3::nearest_rotation(&m).map_err(|e| {
                errors::input(format!(
                    "{name}: not a rotation matrix: max |R^T R - I| = {:.2e} (at most {:.0e} \
                     accepted), det = {:.6} (must be > 0); give an orthonormal 3x3 matrix with \
                     det +1 or a quaternion [w, x, y, z]",
                    e.orthonormality_error,
                    so3::ORTHONORMAL_TOL,
                    e.determinant
                ))
            })
        }
        [4] => {
            check_finite(&a, name)?;
            let q = Quaternion::new(a.data[0], a.data[1], a.data[2], a.data[3]);
            if q.norm() < 1e-9 {
                return Err(errors::input(format!(
                    "{name}: the quaternion [w, x, y, z] must be non-zero"
                )));
            }
            Ok(UnitQuaternion::from_quaternion(q).to_rotation_matrix())
        }
        s => Err(errors::input(format!(
            "{name}: expected a rotation matrix of shape (3, 3) or a quaternion [w, x, y, z] of \
             shape (4,), got shape {}",
            shape_text(s)
        ))),
    }
}

/// A new 1-D float64 array.
pub fn arr1<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyAny> {
    PyArray1::from_slice(py, v).into_any()
}

/// A new 2-D float64 array of shape (rows, cols) from row-major values.
pub fn arr2<'py>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    v: Vec<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, v).reshape([rows, cols])?.into_any())
}

/// A new n-D float64 array of `shape` from row-major values.
pub fn arrn<'py>(py: Python<'py>, shape: &[usize], v: Vec<f64>) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, v)
        .reshape(shape.to_vec())?
        .into_any())
}

/// A `Vec3` as a (3,) array.
pub fn py_vec3<'py>(py: Python<'py>, v: &Vec3) -> Bound<'py, PyAny> {
    arr1(py, v.as_slice())
}

/// A `Vec6` as a (6,) array.
pub fn py_vec6<'py>(py: Python<'py>, v: &Vec6) -> Bound<'py, PyAny> {
    arr1(py, v.as_slice())
}

/// A nalgebra matrix as a (rows, cols) array.
pub fn py_mat<'py, R: nalgebra::Dim, C: nalgebra::Dim, S: nalgebra::RawStorage<f64, R, C>>(
    py: Python<'py>,
    m: &nalgebra::Matrix<f64, R, C, S>,
) -> PyResult<Bound<'py, PyAny>> {
    let (r, c) = m.shape();
    let mut v = Vec::with_capacity(r * c);
    for i in 0..r {
        for j in 0..c {
            v.push(m[(i, j)]);
        }
    }
    arr2(py, r, c, v)
}

/// `n` 3-vectors as an (n, 3) array.
pub fn py_vec3s<'py>(py: Python<'py>, vs: &[Vec3]) -> PyResult<Bound<'py, PyAny>> {
    let mut v = Vec::with_capacity(vs.len() * 3);
    for x in vs {
        v.extend_from_slice(x.as_slice());
    }
    arr2(py, vs.len(), 3, v)
}

/// JSON → Python (dicts, lists, floats, ints, str, bool, None).
pub fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else {
                PyFloat::new(py, n.as_f64().unwrap_or(f64::NAN)).into_any()
            }
        }
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| json_to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// Python → JSON. Accepts dicts (string keys), lists, tuples, numpy arrays and scalars, floats,
/// ints, str, bool and None. `path` names the place for error messages.
pub fn py_to_json(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<serde_json::Value> {
    use serde_json::Value;
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::from(i));
        }
        if let Ok(u) = obj.extract::<u64>() {
            return Ok(Value::from(u));
        }
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = serde_json::Map::new();
        for (k, v) in d.iter() {
            let key: String = k.extract().map_err(|_| {
                errors::config(format!(
                    "{path}: keys must be strings (got {})",
                    type_name(&k)
                ))
            })?;
            let sub = if path.is_empty() {
                key.clone()
            } else {
                format!("{path}.{key}")
            };
            map.insert(key, py_to_json(&v, &sub)?);
        }
        return Ok(Value::Object(map));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            out.push(py_to_json(&item?, &format!("{path}[{i}]"))?);
        }
        return Ok(Value::Array(out));
    }
    // numpy arrays and numpy scalars: through tolist()
    if obj.hasattr("tolist")? && obj.hasattr("dtype")? {
        let l = obj.call_method0("tolist")?;
        return py_to_json(&l, path);
    }
    if let Ok(f) = obj.extract::<f64>() {
        if !f.is_finite() {
            return Err(errors::config(format!("{path}: must be finite (got {f})")));
        }
        return Ok(serde_json::Number::from_f64(f)
            .map(Value::Number)
            .unwrap_or(Value::Null));
    }
    Err(errors::config(format!(
        "{path}: unsupported value of type {}",
        type_name(obj)
    )))
}
