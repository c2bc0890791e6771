//! The exception hierarchy of the Python package.
//!
//! ```text
//! SmqtError(Exception)
//! ├── ConfigError(SmqtError, ValueError)      invalid model, scenario, gains or options
//! ├── InputError(SmqtError, ValueError)       an argument of the wrong type, shape, or not finite
//! ├── InfeasibleError(SmqtError)              a wrench that cannot be produced (strict allocation)
//! └── SimulationError(SmqtError, RuntimeError) a run that failed (diverged, recorder error, …)
//! ```
//!
//! The classes are made at module initialisation with `type(name, bases, dict)` so that they can
//! derive from a built-in class as well (catching `ValueError` keeps working for callers who do
//! not know smqt's classes). The messages are the `Display` texts of the Rust errors, which the
//! CLI prints too.

use pyo3::exceptions::{PyException, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

/// Which exception class.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `ConfigError`
    Config,
    /// `InputError`
    Input,
    /// `InfeasibleError`
    Infeasible,
    /// `SimulationError`
    Simulation,
}

struct Classes {
    base: Py<PyType>,
    config: Py<PyType>,
    input: Py<PyType>,
    infeasible: Py<PyType>,
    simulation: Py<PyType>,
}

static CLASSES: PyOnceLock<Classes> = PyOnceLock::new();

fn make_class<'py>(
    py: Python<'py>,
    name: &str,
    bases: Vec<Bound<'py, PyAny>>,
    doc: &str,
) -> PyResult<Bound<'py, PyType>> {
    let ns = PyDict::new(py);
    ns.set_item("__doc__", doc)?;
    ns.set_item("__module__", "smqt")?;
    let bases = PyTuple::new(py, bases)?;
    let ty = py
        .import("builtins")?
        .getattr("type")?
        .call1((name, bases, ns))?;
    Ok(ty.cast_into::<PyType>()?)
}

/// Creates the classes and adds them to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let base = make_class(
        py,
        "SmqtError",
        vec![py.get_type::<PyException>().into_any()],
        "Base class of every error raised by smqt.",
    )?;
    let config = make_class(
        py,
        "ConfigError",
        vec![
            base.clone().into_any(),
            py.get_type::<PyValueError>().into_any(),
        ],
        "An invalid model, scenario, gain or option. The message names the field \
         (e.g. 'tool.mass: must be positive and finite (got -1)'), as the CLI does.",
    )?;
    let input = make_class(
        py,
        "InputError",
        vec![
            base.clone().into_any(),
            py.get_type::<PyValueError>().into_any(),
        ],
        "An argument of the wrong type or shape, or with NaN/inf values. The message names the \
         argument and the expected shape.",
    )?;
    let infeasible = make_class(
        py,
        "InfeasibleError",
        vec![base.clone().into_any()],
        "The requested wrench cannot be produced under the joint cones and thrust limits \
         (raised by strict allocations; the default returns the best-effort thrusts with \
         status 'best_effort').",
    )?;
    let simulation = make_class(
        py,
        "SimulationError",
        vec![
            base.clone().into_any(),
            py.get_type::<PyRuntimeError>().into_any(),
        ],
        "A simulation that failed: the state diverged, a recorder (MCAP log) failed, or the \
         plant refused an input.",
    )?;
    for (name, ty) in [
        ("SmqtError", &base),
        ("ConfigError", &config),
        ("InputError", &input),
        ("InfeasibleError", &infeasible),
        ("SimulationError", &simulation),
    ] {
        m.add(name, ty)?;
    }
    let _ = CLASSES.set(
        py,
        Classes {
            base: base.unbind(),
            config: config.unbind(),
            input: input.unbind(),
            infeasible: infeasible.unbind(),
            simulation: simulation.unbind(),
        },
    );
    Ok(())
}

/// An exception of class `kind` with `message`.
pub fn error(kind: Kind, message: impl Into<String>) -> PyErr {
    let message: String = message.into();
    Python::attach(|py| match CLASSES.get(py) {
        Some(c) => {
            let ty = match kind {
                Kind::Config => &c.config,
                Kind::Input => &c.input,
                Kind::Infeasible => &c.infeasible,
                Kind::Simulation => &c.simulation,
            };
            PyErr::from_type(ty.bind(py).clone(), message)
        }
        None => match kind {
            Kind::Simulation => PyRuntimeError::new_err(message),
            _ => PyValueError::new_err(message),
        },
    })
}

/// `ConfigError(message)`.
pub fn config(message: impl Into<String>) -> PyErr {
    error(Kind::Config, message)
}

/// `InputError(message)`.
pub fn input(message: impl Into<String>) -> PyErr {
    error(Kind::Input, message)
}

/// `InfeasibleError(message)`.
pub fn infeasible(message: impl Into<String>) -> PyErr {
    error(Kind::Infeasible, message)
}

/// `SimulationError(message)`.
pub fn simulation(message: impl Into<String>) -> PyErr {
    error(Kind::Simulation, message)
}

/// The base class (for `isinstance` checks in Rust, unused for raising).
#[allow(dead_code)]
pub fn base(py: Python<'_>) -> Option<Bound<'_, PyType>> {
    CLASSES.get(py).map(|c| c.base.bind(py).clone())
}
