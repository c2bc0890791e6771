//! `smqt._native`: the compiled half of the `smqt` Python package (pyo3).
//!
//! Thin bindings over smqt-core (model, dynamics, allocation, controllers) and smqt-sim
//! (scenarios, closed-loop runner, MCAP logs). The Python package `smqt` (python/smqt) re-exports
//! everything and adds the pure-Python helpers; see its docstrings and `_native.pyi`.
//!
//! Conventions (as in smqt-core): SI units; world frame North-East-Down with gravity +g e₃; tool
//! frame {T} N-E-D at the tool's centre of mass; rotations body → world, given as (3, 3) matrices
//! or unit quaternions [w, x, y, z]; angular velocities in the body's own frame. Arrays in and out
//! are float64 numpy arrays.
#![forbid(unsafe_code)]
// No unwrap, expect or panic outside tests (issue #21): an error is a value the caller handles.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod alloc;
pub mod control;
pub mod convert;
pub mod design;
pub mod errors;
pub mod model;
pub mod sim;
pub mod solver_cache;
pub mod stepper;
pub mod study;

use pyo3::prelude::*;

/// The compiled core of smqt (use the `smqt` package, which re-exports it).
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<model::PyModel>()?;
    m.add_class::<model::PyActuation>()?;
    m.add_class::<alloc::PyAllocation>()?;
    m.add_class::<alloc::PyAllocator>()?;
    m.add_function(wrap_pyfunction!(alloc::allocate, m)?)?;
    m.add_class::<control::PyToolState>()?;
    m.add_class::<control::PyReference>()?;
    m.add_class::<control::PyDiagnostics>()?;
    m.add_class::<control::PyS2qt>()?;
    m.add_class::<control::PyS3qt>()?;
    m.add_function(wrap_pyfunction!(sim::run_raw, m)?)?;
    m.add_function(wrap_pyfunction!(sim::scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(sim::scenario_dict, m)?)?;
    m.add_function(wrap_pyfunction!(sim::scenario_toml, m)?)?;
    m.add_class::<stepper::PySimulation>()?;
    m.add_class::<study::PyStudy>()?;
    m.add_function(wrap_pyfunction!(design::design_optimize, m)?)?;
    Ok(())
}
