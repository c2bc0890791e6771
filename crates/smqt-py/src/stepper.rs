//! `smqt.Simulation`: a scenario's closed loop one control period at a time, for users who bring
//! their own tool controller (a wrench) or their own allocation (thrusts Γ).
//!
//! Each `step` is one [`ClosedLoop::step`] of smqt-sim — the same entry the runner (`smqt.run`)
//! loops over — with the scenario's own controller, the user's wrench through the scenario's
//! allocator, or the user's Γ. The frames go to a [`MemoryRecorder`] exactly as `smqt.run`
//! records them (every `rates.log_decimation`-th tick), so that stepping with the scenario's
//! controller reproduces `smqt.run` frame for frame; a divergence raises the same
//! `SimulationError` as `smqt.run` at the same time, and later steps raise too.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use smqt_core::control::{Diagnostics, ToolReference};
use smqt_core::trajectory::Trajectory;
use smqt_core::{ToolState, Vec3, Wrench};
use smqt_sim::closed_loop::{ClosedLoop, ToolCommand};
use smqt_sim::metrics::Metrics;
use smqt_sim::record::{Frame, MemoryRecorder, Recorder};
use smqt_sim::scenario::Scenario;

use crate::control::{diagnostics_to_py, PyReference, PyToolState};
use crate::convert::{self, py_vec3};
use crate::errors;
use crate::model::{gammas_of, AnyModel, PyModel};

/// The tool command of one `step`, before its thrusts are read for the loop's N.
enum PyCommand<'a, 'py> {
    Controller,
    Wrench(Wrench),
    Gammas(&'a Bound<'py, PyAny>),
}

/// One closed loop and its recorded frames.
struct Sim<const N: usize> {
    lp: ClosedLoop<N>,
    memory: MemoryRecorder,
}

/// What the Python class needs of a [`Sim`], whatever its N.
trait Stepper {
    fn step(&mut self, command: PyCommand<'_, '_>) -> PyResult<()>;
    fn time(&self) -> f64;
    fn control_period(&self) -> f64;
    fn measured(&self) -> PyResult<(ToolState, Vec3)>;
    fn true_state(&self) -> ToolState;
    fn reference(&self, t: f64) -> ToolReference;
    fn gammas(&self) -> Vec<Vec3>;
    fn last_diagnostics(&self) -> Option<Diagnostics>;
    fn frames(&self) -> &[Frame];
    fn tool_ticks(&self) -> u64;
    fn metrics(&self) -> Metrics;
}

impl<const N: usize> Stepper for Sim<N> {
    fn step(&mut self, command: PyCommand<'_, '_>) -> PyResult<()> {
        let command = match command {
            PyCommand::Controller => ToolCommand::Controller,
            PyCommand::Wrench(w) => ToolCommand::Wrench(w),
            PyCommand::Gammas(g) => ToolCommand::Gammas(gammas_of::<N>(g, "gammas")?),
        };
        self.lp
            .step(command, &mut self.memory)
            .map(|_| ())
            .map_err(|e| crate::sim::run_error(&e))
    }
    fn time(&self) -> f64 {
        self.lp.time()
    }
    fn control_period(&self) -> f64 {
        self.lp.control_period()
    }
    fn measured(&self) -> PyResult<(ToolState, Vec3)> {
        self.lp
            .measured()
            .map(|m| (m.tool, m.tip_force_world))
            .ok_or_else(|| errors::simulation("no motion-capture sample yet"))
    }
    fn true_state(&self) -> ToolState {
        self.lp.plant().state().tool
    }
    fn reference(&self, t: f64) -> ToolReference {
        self.lp.config().reference.sample(t)
    }
    fn gammas(&self) -> Vec<Vec3> {
        self.lp.gammas().to_vec()
    }
    fn last_diagnostics(&self) -> Option<Diagnostics> {
        self.lp.last_tool().map(|o| o.diagnostics)
    }
    fn frames(&self) -> &[Frame] {
        &self.memory.frames
    }
    fn tool_ticks(&self) -> u64 {
        self.lp.tool_ticks()
    }
    fn metrics(&self) -> Metrics {
        self.lp.metrics()
    }
}

/// A scenario's closed loop, stepped from Python one control tick at a time.
///
/// `Simulation(scenario)` takes a path, a built-in name or a dict (as `smqt.run`). Each
/// `step(...)` advances one control period `dt` = 1 / rates.control (s):
///
/// - `step()` — the scenario's own controller and allocator;
/// - `step(wrench=w)` — your wrench [F_d; M_d] (tool frame; N, N·m), shape (6,), through the
///   scenario's allocator;
/// - `step(gammas=g)` — your thrusts Γᵢ (tool frame, N), shape (N, 3), directly (no allocation:
///   the recorded `alloc_status` is "error", the residual zero).
///
/// Read `state` (the measured tool state your controller should use), `true_state`,
/// `reference()` (the scenario's reference now), `t`; `result()` gives the recorded arrays and
/// metrics like `smqt.run`. The scenario's divergence bounds stop the loop as in `smqt.run`
/// (SimulationError). The GIL is held while stepping (one tick is well under a millisecond).
#[pyclass(module = "smqt", name = "Simulation", unsendable, subclass)]
pub struct PySimulation {
    inner: Box<dyn Stepper>,
    scenario: Scenario,
    model: AnyModel,
    n: usize,
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (scenario, duration=None, seed=None))]
    fn new(
        scenario: &Bound<'_, PyAny>,
        duration: Option<f64>,
        seed: Option<u64>,
    ) -> PyResult<Self> {
        let mut sc = crate::sim::scenario_arg(scenario)?;
        if let Some(d) = duration {
            sc.duration = d;
        }
        if let Some(s) = seed {
            sc.seed = s;
        }
        let compiled = sc
            .compile()
            .map_err(|e| errors::config(format!("invalid scenario: {e}")))?;
        let n = compiled.quad_count();
        let (inner, model) = smqt_sim::with_run_config!(&compiled, N, c => {
            let config = c.clone();
            let info = config.run_info();
            let model = AnyModel::from(Box::new(config.model));
            let lp = ClosedLoop::<N>::new(config)
                .map_err(|e| crate::sim::run_error(&e))?
                .without_end();
            let mut memory = MemoryRecorder::new();
            memory
                .begin(&info)
                .map_err(|e| errors::simulation(e.to_string()))?;
            (Box::new(Sim { lp, memory }) as Box<dyn Stepper>, model)
        }, else return Err(errors::config(format!(
            "model.attachments: {}",
            smqt_sim::sizes::unsupported_message(n)
        ))));
        Ok(Self {
            inner,
            scenario: sc,
            model,
            n,
        })
    }

    /// Advances one control period. Give at most one of `wrench` ((6,), [F; M] tool frame, N and
    /// N·m) and `gammas` ((N, 3), tool frame, N); with neither, the scenario's controller runs.
    /// Returns the time after the step (s).
    #[pyo3(signature = (wrench=None, gammas=None))]
    fn step(
        &mut self,
        wrench: Option<Bound<'_, PyAny>>,
        gammas: Option<Bound<'_, PyAny>>,
    ) -> PyResult<f64> {
        let wrench = wrench.filter(|w| !w.is_none());
        let gammas = gammas.filter(|g| !g.is_none());
        let command = match (&wrench, &gammas) {
            (Some(_), Some(_)) => {
                return Err(errors::input(
                    "step: give either wrench or gammas, not both",
                ))
            }
            (Some(w), None) => {
                let v = convert::array_of_shape(w, "wrench", &[6])?;
                PyCommand::Wrench(Wrench::new(
                    Vec3::new(v[0], v[1], v[2]),
                    Vec3::new(v[3], v[4], v[5]),
                ))
            }
            (None, Some(g)) => PyCommand::Gammas(g),
            (None, None) => PyCommand::Controller,
        };
        self.inner.step(command)?;
        Ok(self.inner.time())
    }

    /// Steps with the scenario's controller until `t` ≥ `until` (s; default the scenario's
    /// duration), in whole control periods. Returns the time reached.
    #[pyo3(signature = (until=None))]
    fn run(&mut self, until: Option<f64>) -> PyResult<f64> {
        let end = until.unwrap_or(self.scenario.duration);
        let period = self.inner.control_period();
        while self.inner.time() + 0.5 * period <= end {
            self.inner.step(PyCommand::Controller)?;
        }
        Ok(self.inner.time())
    }

    /// Simulated time (s).
    #[getter]
    fn t(&self) -> f64 {
        self.inner.time()
    }

    /// The control period 1 / rates.control (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.control_period()
    }

    /// Number of quadrotors.
    #[getter]
    fn n(&self) -> usize {
        self.n
    }

    /// The scenario's duration (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.scenario.duration
    }

    /// The model.
    #[getter]
    fn model(&self) -> PyModel {
        PyModel::new(self.model.clone())
    }

    /// The measured tool state (motion capture: latency and noise as configured) — what a
    /// controller should use.
    #[getter]
    fn state(&self) -> PyResult<PyToolState> {
        let (s, _) = self.inner.measured()?;
        Ok(PyToolState { inner: s })
    }

    /// The plant's true tool state.
    #[getter]
    fn true_state(&self) -> PyToolState {
        PyToolState {
            inner: self.inner.true_state(),
        }
    }

    /// The measured tip force (world, N), shape (3,).
    #[getter]
    fn tip_force_measured<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (_, f) = self.inner.measured()?;
        Ok(py_vec3(py, &f))
    }

    /// The scenario's reference at time `t` (s; default now).
    #[pyo3(signature = (t=None))]
    fn reference(&self, t: Option<f64>) -> PyReference {
        PyReference {
            inner: self.inner.reference(t.unwrap_or(self.inner.time())),
        }
    }

    /// The thrusts Γᵢ in use (tool frame, N), shape (N, 3); zero before the first step.
    #[getter]
    fn gammas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        convert::py_vec3s(py, &self.inner.gammas())
    }

    /// The last tick's diagnostics (defaults unless the built-in controller ran), or None before
    /// the first step.
    fn last_diagnostics(&self, py: Python<'_>) -> Option<crate::control::PyDiagnostics> {
        self.inner
            .last_diagnostics()
            .map(|d| diagnostics_to_py(py, &d))
    }

    /// The recorded ticks so far as a dict of arrays and metrics (wrapped by the Python
    /// `Simulation.result()` into a RunResult).
    fn result_raw<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let frames = self.inner.frames();
        crate::sim::frames_to_dict(py, frames, self.n, &d)?;
        d.set_item(
            "metrics",
            crate::sim::metrics_to_py(py, &self.inner.metrics())?,
        )?;
        let summary = crate::sim::summary_to_py(py, &self.scenario.name, frames, &self.scenario)?;
        d.set_item("summary", summary)?;
        d.set_item("outcome", "stepped")?;
        d.set_item("simulated_time", self.inner.time())?;
        d.set_item("tool_ticks", self.inner.tool_ticks())?;
        d.set_item("name", self.scenario.name.clone())?;
        d.set_item("n", self.n)?;
        d.set_item("pass_failures", py.None())?;
        d.set_item("passed", false)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!("Simulation(n={}, t={:.4} s)", self.n, self.inner.time())
    }
}
