//! `smqt.Simulation`: the scenario's closed loop one control tick at a time, for users who bring
//! their own tool controller (a wrench) or their own allocation (thrusts Γ).
//!
//! Each `step` runs what the runner runs in one control period (1 / `rates.control`): the tool
//! command (the user's wrench through the scenario's allocator, the user's Γ, or the scenario's
//! own controller), then for every physics step the attitude tick (thrust-direction control and
//! mixing on the onboard attitude, at `rates.attitude`), the disturbances, the plant step and the
//! sensors. A frame (the same record as the runner's) is kept per tick.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use smqt_core::alloc::{Allocate, Allocation, AllocationStatus};
use smqt_core::attitude::QuadAttitudeState;
use smqt_core::control::{ControlError, Diagnostics, ToolController, ToolReference};
use smqt_core::stack::ControlStack;
use smqt_core::trajectory::Trajectory;
use smqt_core::{so3, Rot3, SmqtModel, ToolState, Vec3, Wrench};
use smqt_sim::metrics::MetricsAccumulator;
use smqt_sim::plant::{self, Plant, PlantInit};
use smqt_sim::record::{arr3, quat_wxyz as quat, tool_frame, Frame, QuadFrame};
use smqt_sim::scenario::{ControllerKind, Reference, RunConfig, Scenario};
use smqt_sim::sensor::Sensors;

use crate::control::{diagnostics_to_py, PyReference, PyToolState};
use crate::convert::{self, py_vec3, py_vec6};
use crate::errors;
use crate::model::{gammas_of, AnyModel, PyModel};

/// Holds the model for the control stack's attitude half (the tool command comes from outside).
struct ModelOnly<const N: usize>(SmqtModel<N>);

impl<const N: usize> ToolController<N> for ModelOnly<N> {
    fn model(&self) -> &SmqtModel<N> {
        &self.0
    }
    fn update(
        &self,
        _state: &ToolState,
        _reference: &ToolReference,
        _tip_force_world: Option<Vec3>,
    ) -> Result<(Wrench, Diagnostics), ControlError> {
        Err(ControlError::NonFiniteState)
    }
}

/// The stack's allocator slot is unused (allocation happens before the attitude tick).
struct NoAllocator;

impl<const N: usize> Allocate<N> for NoAllocator {
    fn allocate(&mut self, wrench: &Wrench) -> Allocation<N> {
        Allocation {
            gammas: [Vec3::zeros(); N],
            status: AllocationStatus::Error,
            residual: Wrench::zero() - *wrench,
            iterations: 0,
            objective: 0.0,
            dual_bound: None,
        }
    }
}

/// What drives one tick.
pub enum Command<const N: usize> {
    /// The scenario's own tool controller.
    BuiltIn,
    /// A wrench [F; M] (tool frame), allocated by the scenario's allocator.
    Wrench(Wrench),
    /// Thrusts Γᵢ (tool frame).
    Gammas([Vec3; N]),
}

/// One closed loop of N quadrotors.
pub struct Sim<const N: usize> {
    /// The scenario as given (for the summary's settling time only).
    scenario: Scenario,
    config: RunConfig<N>,
    model: SmqtModel<N>,
    kind: ControllerKind,
    controller: Box<dyn ToolController<N>>,
    allocator: Box<dyn Allocate<N>>,
    stack: ControlStack<N, ModelOnly<N>, NoAllocator>,
    reference: Reference,
    plant: Box<dyn Plant<N>>,
    sensors: Sensors<N>,
    dt: f64,
    control_div: u64,
    attitude_div: u64,
    k: u64,
    ticks: u64,
    gammas: [Vec3; N],
    contact: Vec3,
    pointing_axis: Vec3,
    frames: Vec<Frame>,
    acc: MetricsAccumulator,
    last_diag: Option<Diagnostics>,
}

fn build_err(e: impl std::fmt::Display) -> PyErr {
    errors::config(e.to_string())
}

impl<const N: usize> Sim<N> {
    fn new(
        scenario: Scenario,
        config: RunConfig<N>,
        controller: Box<dyn ToolController<N>>,
        allocator: Box<dyn Allocate<N>>,
    ) -> PyResult<Self> {
        let model = config.model;
        let kind = config.controller.kind();
        let stack = ControlStack::new(
            ModelOnly(model),
            NoAllocator,
            config.attitude.gains,
            config.attitude.yaw,
        )
        .map_err(build_err)?;
        let reference = config.reference.clone();
        let init = PlantInit::hover(&model, config.initial_tool);
        let plant = plant::build(config.engine, model, &config.plant, &init)
            .map_err(|e| errors::simulation(format!("plant: {e}")))?;
        let timing = config.timing;
        let dt = timing.dt;
        let control_div = timing.control_div;
        let attitude_div = timing.attitude_div;
        let mut sensors = Sensors::<N>::new(&config.sensors, config.seed);
        sensors.on_physics_step(&plant.state(), &config.disturbances.tip_force_at(0.0));
        let pointing_axis = config.pointing_axis();
        let after = config.pass.map(|p| p.after).unwrap_or(0.0);
        let hover = model.hover_wrench();
        let mut allocator = allocator;
        let gammas = allocator.allocate(&hover).gammas;
        Ok(Self {
            scenario,
            config,
            model,
            kind,
            controller,
            allocator,
            stack,
            reference,
            plant,
            sensors,
            dt,
            control_div,
            attitude_div,
            k: 0,
            ticks: 0,
            gammas,
            contact: Vec3::zeros(),
            pointing_axis,
            frames: Vec::new(),
            acc: MetricsAccumulator::new(after),
            last_diag: None,
        })
    }

    fn time(&self) -> f64 {
        self.k as f64 * self.dt
    }

    fn measured(&self) -> PyResult<smqt_sim::sensor::MocapSample<N>> {
        self.sensors
            .mocap()
            .copied()
            .ok_or_else(|| errors::simulation("no motion-capture sample yet"))
    }

    /// One control period.
    fn step(&mut self, command: Command<N>) -> PyResult<()> {
        let t = self.time();
        let meas = self.measured()?;
        let r = self.reference.sample(t);
        let feedforward = self.config.tip_force_feedforward;
        let (wrench, diag, alloc) = match command {
            Command::Gammas(g) => (self.model.wrench_of(&g), Diagnostics::default(), None),
            Command::Wrench(w) => {
                let a = self.allocator.allocate(&w);
                (w, Diagnostics::default(), Some(a))
            }
            Command::BuiltIn => {
                let f = feedforward.then_some(meas.tip_force_world);
                let (w, d) = self
                    .controller
                    .update(&meas.tool, &r, f)
                    .map_err(|e| errors::simulation(format!("controller: {e}")))?;
                let a = self.allocator.allocate(&w);
                (w, d, Some(a))
            }
        };
        if let Command::Gammas(g) = command {
            self.gammas = g;
        } else if let Some(a) = &alloc {
            self.gammas = a.gammas;
        }
        self.last_diag = Some(diag);
        let dist = self.config.disturbances.clone();
        for j in 0..self.control_div {
            let t = self.time();
            let mut qt_now = None;
            if self.k.is_multiple_of(self.attitude_div) {
                let truth = self.plant.state();
                let mut quads = [QuadAttitudeState {
                    attitude: Rot3::identity(),
                    omega: Vec3::zeros(),
                }; N];
                for (q, s) in quads.iter_mut().zip(truth.quadrotors.iter()) {
                    let (att, w) = self.sensors.imu(s);
                    *q = QuadAttitudeState {
                        attitude: att,
                        omega: w,
                    };
                }
                let qt = self
                    .stack
                    .attitude_tick(&self.gammas, &meas.tool.attitude, &quads);
                let mut cmds = [[0.0; 4]; N];
                for (c, q) in cmds.iter_mut().zip(qt.iter()) {
                    *c = q.mixer.rotor_thrusts;
                }
                self.plant
                    .set_rotor_commands(&cmds)
                    .map_err(|e| errors::simulation(format!("t = {t:.4} s: {e}")))?;
                qt_now = Some(qt);
            }
            let tip_force = dist.tip_force_at(t);
            let wind = dist.wind_at(t);
            if j == 0 {
                let truth = self.plant.state();
                let d = self.model.tip();
                let y = truth.tool.tip_position(&d);
                let e_y = y - r.tip_position;
                let att_err = match self.kind {
                    ControllerKind::S3qt => so3::angle_between(&truth.tool.attitude, &r.attitude),
                    ControllerKind::S2qt => so3::angle_between_vectors(
                        &(truth.tool.attitude * self.pointing_axis),
                        &r.pointing,
                    ),
                };
                let thrusts = self.plant.rotor_thrusts();
                let r0t = truth.tool.attitude.inverse();
                let cones = *self.model.cones();
                let quads = (0..N)
                    .map(|i| {
                        let s = &truth.quadrotors[i];
                        let axis = r0t * (s.attitude * Vec3::z());
                        let swing = truth.swing[i];
                        let qt = qt_now.as_ref().map(|q| q[i]);
                        QuadFrame {
                            position_world: arr3(&s.position),
                            velocity_world: arr3(&s.velocity),
                            attitude: quat(&s.attitude),
                            omega_body: arr3(&s.omega),
                            gamma_tool: arr3(&self.gammas[i]),
                            lambda_cmd: qt.map(|q| q.attitude.thrust).unwrap_or(0.0),
                            lambda: thrusts[i].iter().sum(),
                            thrust_axis_tool: arr3(&axis),
                            swing,
                            cone_margin: cones[i].half_angle - swing,
                            gamma_cone_margin: cones[i].margin(&self.gammas[i]),
                            rotor_thrusts: thrusts[i],
                            rotor_commands: qt.map(|q| q.mixer.rotor_thrusts).unwrap_or([0.0; 4]),
                            torque_cmd_body: qt
                                .map(|q| arr3(&q.attitude.torque))
                                .unwrap_or([0.0; 3]),
                        }
                    })
                    .collect();
                let w = wrench.to_vector();
                let res = match &alloc {
                    Some(a) => a.residual.to_vector(),
                    None => smqt_core::Vec6::zeros(),
                };
                let frame = Frame {
                    t,
                    tick: self.ticks,
                    tool: tool_frame(&truth.tool),
                    tool_measured: tool_frame(&meas.tool),
                    tip_position_world: arr3(&y),
                    tip_velocity_world: arr3(&truth.tool.tip_velocity(&d)),
                    tip_ref_position_world: arr3(&r.tip_position),
                    tip_ref_velocity_world: arr3(&r.tip_velocity),
                    ref_attitude: quat(&r.attitude),
                    tip_error_world: arr3(&e_y),
                    attitude_error_angle: att_err,
                    attitude_error_tool: arr3(&diag.attitude_error),
                    velocity_error_world: arr3(&diag.velocity_error),
                    wrench_desired: [w[0], w[1], w[2], w[3], w[4], w[5]],
                    wrench_residual: [res[0], res[1], res[2], res[3], res[4], res[5]],
                    alloc_status: match &alloc {
                        Some(a) => a.status.into(),
                        None => smqt_sim::record::AllocStatus::Optimal,
                    },
                    alloc_iterations: alloc.as_ref().map(|a| a.iterations).unwrap_or(0),
                    solve_time_ns: 0,
                    lyapunov: diag.lyapunov,
                    tip_force_world: arr3(&(tip_force + self.contact)),
                    tip_force_measured_world: if feedforward {
                        arr3(&meas.tip_force_world)
                    } else {
                        [0.0; 3]
                    },
                    wind_world: arr3(&wind),
                    quads,
                };
                self.acc.push(&frame);
                self.frames.push(frame);
                self.ticks += 1;
            }
            self.plant
                .set_disturbance(&plant::DisturbanceInput {
                    tip_force_world: tip_force,
                    wind_world: wind,
                })
                .map_err(|e| errors::simulation(format!("t = {t:.4} s: {e}")))?;
            self.plant
                .step(self.dt)
                .map_err(|e| errors::simulation(format!("t = {t:.4} s: {e}")))?;
            self.contact = self.plant.tip_contact_force().unwrap_or_else(Vec3::zeros);
            self.sensors.on_physics_step(
                &self.plant.state(),
                &(dist.tip_force_at(t + self.dt) + self.contact),
            );
            self.k += 1;
        }
        Ok(())
    }
}

/// A closed loop of any supported size.
pub enum AnySim {
    /// N = 2
    N2(Box<Sim<2>>),
    /// N = 3
    N3(Box<Sim<3>>),
    /// N = 4
    N4(Box<Sim<4>>),
    /// N = 6
    N6(Box<Sim<6>>),
}

macro_rules! sim_dispatch {
    ($sim:expr, $s:ident => $body:expr) => {
        match $sim {
            AnySim::N2($s) => $body,
            AnySim::N3($s) => $body,
            AnySim::N4($s) => $body,
            AnySim::N6($s) => $body,
        }
    };
}

fn build_sim<const N: usize>(scenario: Scenario, config: RunConfig<N>) -> PyResult<Sim<N>> {
    let controller: Box<dyn ToolController<N>> = Box::new(config.tool_law().map_err(build_err)?);
    let allocator = smqt_sim::runner::build_allocator(&config).map_err(build_err)?;
    Sim::new(scenario, config, controller, allocator)
}

/// A scenario's closed loop, stepped from Python one control tick at a time.
///
/// `Simulation(scenario)` takes a path, a built-in name or a dict (as `smqt.run`). Each
/// `step(...)` advances one control period `dt` = 1 / rates.control (s):
///
/// - `step()` — the scenario's own controller and allocator;
/// - `step(wrench=w)` — your wrench [F_d; M_d] (tool frame; N, N·m), shape (6,), through the
///   scenario's allocator;
/// - `step(gammas=g)` — your thrusts Γᵢ (tool frame, N), shape (N, 3), directly.
///
/// Read `state` (the measured tool state your controller should use), `true_state`,
/// `reference()` (the scenario's reference now), `t`; `result()` gives the recorded arrays and
/// metrics like `smqt.run`. The GIL is held while stepping (one tick is well under a millisecond).
#[pyclass(module = "smqt", name = "Simulation", unsendable, subclass)]
pub struct PySimulation {
    inner: AnySim,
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
        use smqt_sim::scenario::CompiledScenario as C;
        let inner = match compiled {
            C::N2(c) => AnySim::N2(Box::new(build_sim(sc, *c)?)),
            C::N3(c) => AnySim::N3(Box::new(build_sim(sc, *c)?)),
            C::N4(c) => AnySim::N4(Box::new(build_sim(sc, *c)?)),
            C::N6(c) => AnySim::N6(Box::new(build_sim(sc, *c)?)),
            _ => {
                return Err(errors::config(format!(
                    "model.attachments: {n} quadrotors are not supported (2, 3, 4 or 6)"
                )))
            }
        };
        Ok(Self { inner, n })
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
        if wrench.is_some() && gammas.is_some() {
            return Err(errors::input(
                "step: give either wrench or gammas, not both",
            ));
        }
        let w = match &wrench {
            Some(w) => {
                let v = convert::array_of_shape(w, "wrench", &[6])?;
                Some(Wrench::new(
                    Vec3::new(v[0], v[1], v[2]),
                    Vec3::new(v[3], v[4], v[5]),
                ))
            }
            None => None,
        };
        macro_rules! go {
            ($s:expr) => {{
                let cmd = match (&w, &gammas) {
                    (Some(w), _) => Command::Wrench(*w),
                    (None, Some(g)) => Command::Gammas(gammas_of(g, "gammas")?),
                    (None, None) => Command::BuiltIn,
                };
                $s.step(cmd)?;
                Ok($s.time())
            }};
        }
        sim_dispatch!(&mut self.inner, s => go!(s))
    }

    /// Steps with the scenario's controller until `t` ≥ `until` (s; default the scenario's
    /// duration). Returns the time reached.
    #[pyo3(signature = (until=None))]
    fn run(&mut self, until: Option<f64>) -> PyResult<f64> {
        sim_dispatch!(&mut self.inner, s => {
            let end = until.unwrap_or(s.config.duration);
            let period = s.dt * s.control_div as f64;
            while s.time() + 0.5 * period <= end {
                s.step(Command::BuiltIn)?;
            }
            Ok(s.time())
        })
    }

    /// Simulated time (s).
    #[getter]
    fn t(&self) -> f64 {
        sim_dispatch!(&self.inner, s => s.time())
    }

    /// The control period 1 / rates.control (s).
    #[getter]
    fn dt(&self) -> f64 {
        sim_dispatch!(&self.inner, s => s.dt * s.control_div as f64)
    }

    /// Number of quadrotors.
    #[getter]
    fn n(&self) -> usize {
        self.n
    }

    /// The scenario's duration (s).
    #[getter]
    fn duration(&self) -> f64 {
        sim_dispatch!(&self.inner, s => s.config.duration)
    }

    /// The model.
    #[getter]
    fn model(&self) -> PyModel {
        PyModel::new(match &self.inner {
            AnySim::N2(s) => AnyModel::N2(Box::new(s.model)),
            AnySim::N3(s) => AnyModel::N3(Box::new(s.model)),
            AnySim::N4(s) => AnyModel::N4(Box::new(s.model)),
            AnySim::N6(s) => AnyModel::N6(Box::new(s.model)),
        })
    }

    /// The measured tool state (motion capture: latency and noise as configured) — what a
    /// controller should use.
    #[getter]
    fn state(&self) -> PyResult<PyToolState> {
        let s = sim_dispatch!(&self.inner, s => s.measured()?.tool);
        Ok(PyToolState { inner: s })
    }

    /// The plant's true tool state.
    #[getter]
    fn true_state(&self) -> PyToolState {
        let s = sim_dispatch!(&self.inner, s => s.plant.state().tool);
        PyToolState { inner: s }
    }

    /// The measured tip force (world, N), shape (3,).
    #[getter]
    fn tip_force_measured<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let f = sim_dispatch!(&self.inner, s => s.measured()?.tip_force_world);
        Ok(py_vec3(py, &f))
    }

    /// The scenario's reference at time `t` (s; default now).
    #[pyo3(signature = (t=None))]
    fn reference(&self, t: Option<f64>) -> PyReference {
        let r = sim_dispatch!(&self.inner, s => s.reference.sample(t.unwrap_or(s.time())));
        PyReference { inner: r }
    }

    /// The thrusts Γᵢ in use (tool frame, N), shape (N, 3).
    #[getter]
    fn gammas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let g: Vec<Vec3> = sim_dispatch!(&self.inner, s => s.gammas.to_vec());
        convert::py_vec3s(py, &g)
    }

    /// The last tick's wrench desired (6,) and diagnostics (defaults unless the built-in
    /// controller ran), or None before the first step.
    fn last_diagnostics(&self, py: Python<'_>) -> Option<crate::control::PyDiagnostics> {
        let d = sim_dispatch!(&self.inner, s => s.last_diag);
        d.map(|d| diagnostics_to_py(py, &d))
    }

    /// The recorded ticks so far as a dict of arrays and metrics (wrapped by the Python
    /// `Simulation.result()` into a RunResult).
    fn result_raw<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let (frames, metrics, name) =
            sim_dispatch!(&self.inner, s => (&s.frames, s.acc.finish(), s.config.name.clone()));
        crate::sim::frames_to_dict(py, frames, self.n, &d)?;
        d.set_item("metrics", crate::sim::metrics_to_py(py, &metrics)?)?;
        let summary = sim_dispatch!(&self.inner, s => crate::sim::summary_to_py(py, &s.scenario.name, &s.frames, &s.scenario)?);
        d.set_item("summary", summary)?;
        d.set_item("outcome", "stepped")?;
        let t = self.t();
        d.set_item("simulated_time", t)?;
        d.set_item("tool_ticks", frames.len())?;
        d.set_item("name", name)?;
        d.set_item("n", self.n)?;
        d.set_item("pass_failures", py.None())?;
        d.set_item("passed", false)?;
        let _ = py_vec6;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!("Simulation(n={}, t={:.4} s)", self.n, self.t())
    }
}
