//! The multi-rate, deterministic closed loop.
//!
//! Per physics step $k$ (time $t = k\,\Delta t$, $\Delta t$ = 1 / `rates.physics`):
//! 1. every `physics / control` steps — **tool tick**: reference $y_d(t)$, $R_d(t)$ → tool
//!    controller (Theorem 1 or 2) on the *measured* tool state (motion capture, with latency and
//!    noise) → allocator (timed with `std::time::Instant`, ns) → $\Gamma_1..\Gamma_N$;
//! 2. every `physics / attitude` steps — **attitude tick**: per quadrotor, thrust-direction control
//!    on the onboard (IMU) attitude and rate and the measured tool attitude → $\lambda_i, \tau_i$ →
//!    mixer → 4 saturated rotor thrust commands → plant;
//! 3. a [`Frame`] goes to the recorder at every `log_decimation`-th tool tick, after 1 and 2, with
//!    the plant's true state at $t$;
//! 4. the disturbances at $t$ (tip force profile, wind) are set, the plant steps by $\Delta t$, and
//!    the sensors sample the new state.
//!
//! The loop stops with [`RunError::Diverged`] (never a panic) when the plant reports a NaN or
//! runaway state or the tip error / tool tilt pass the scenario's bounds, and ends cleanly
//! ([`Outcome::Cancelled`]) when the stop flag is raised; in every case the recorder is finished.
//!
//! **Determinism.** Everything but the solve-time field is a function of the scenario and its seed:
//! one seeded ChaCha8 stream for the sensors, fixed iteration order, single-threaded physics.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use smqt_core::alloc::clarabel::ClarabelAllocator;
use smqt_core::alloc::closed_form::ClosedFormAllocator;
use smqt_core::alloc::realtime::RealtimeAllocator;
use smqt_core::alloc::{Allocate, Allocation};
use smqt_core::attitude::QuadAttitudeState;
use smqt_core::control::ToolController;
use smqt_core::stack::ControlStack;
use smqt_core::trajectory::Trajectory;
use smqt_core::{so3, Real, Rot3, SmqtModel, Vec3, Wrench};

use crate::metrics::{Metrics, MetricsAccumulator};
use crate::plant::{self, Excursion, Plant, PlantInit, SimError};
use crate::record::{
    arr3, quat_wxyz as quat, tool_frame, Frame, NoteLevel, QuadFrame, RecordError, Recorder,
    RunInfo,
};
use crate::scenario::{
    same_type, AllocatorKind, ControllerKind, RunConfig, Scenario, ScenarioError,
};
use crate::sensor::Sensors;

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario is invalid (names the field).
    #[error("invalid scenario: {0}")]
    Scenario(#[from] ScenarioError),
    /// The control stack could not be built from valid-looking values.
    #[error("cannot build the controller: {0}")]
    Build(String),
    /// The plant refused its configuration or an input.
    #[error("plant: {0}")]
    Plant(SimError),
    /// The simulation diverged (NaN, runaway state, tip error or tilt past the bounds).
    #[error("run diverged at t = {time:.4} s: {what}")]
    Diverged {
        /// simulated time (s)
        time: f64,
        /// what diverged
        what: String,
    },
    /// The recorder failed.
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// The whole duration was simulated.
    Completed,
    /// The stop flag was raised.
    Cancelled,
}

/// What a run returns.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// How it ended.
    pub outcome: Outcome,
    /// Simulated time reached (s).
    pub simulated_time: f64,
    /// Wall-clock time of the loop.
    pub wall_time: Duration,
    /// Tool ticks run.
    pub tool_ticks: u64,
    /// Metrics of the recorded frames with `t ≥ pass.after` (0 without pass criteria).
    pub metrics: Metrics,
    /// Failed pass criteria (`None` without criteria; empty = passed).
    pub pass_failures: Option<Vec<String>>,
    /// Joint excursions beyond φᵢ reported by the plant.
    pub excursions: Vec<Excursion>,
    /// Largest swing per joint over every physics step (rad).
    pub max_swing: Vec<f64>,
}

impl RunResult {
    /// True when there were criteria and all passed.
    pub fn passed(&self) -> bool {
        matches!(&self.pass_failures, Some(f) if f.is_empty())
    }
}

/// Options of a run besides the scenario.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Raised by the caller (e.g. on Ctrl-C) to end the run cleanly; checked every physics step.
    pub stop: Option<Arc<AtomicBool>>,
}

/// Runs `scenario` (compiled first) for its number of quadrotors.
pub fn run_scenario(
    scenario: &Scenario,
    recorder: &mut dyn Recorder,
    options: &RunOptions,
) -> Result<RunResult, RunError> {
    let compiled = scenario.compile()?;
    crate::with_run_config!(&compiled, N, c => run_config::<N>(c, recorder, options), else Err(
        RunError::Build(crate::sizes::unsupported_message(compiled.quad_count())),
    ))
}

/// Runs `scenario` into memory: the result and every recorded frame.
pub fn run_to_memory(scenario: &Scenario) -> Result<(RunResult, Vec<Frame>), RunError> {
    let mut rec = crate::record::MemoryRecorder::new();
    let r = run_scenario(scenario, &mut rec, &RunOptions::default())?;
    Ok((r, rec.frames))
}

/// An allocator behind a box, timing each solve (ns, wall clock).
struct Timed<const N: usize> {
    inner: Box<dyn Allocate<N>>,
    last_ns: u64,
}

impl<const N: usize> Allocate<N> for Timed<N> {
    fn allocate(&mut self, wrench: &Wrench) -> Allocation<N> {
        let start = Instant::now();
        let a = self.inner.allocate(wrench);
        self.last_ns = u64::try_from(start.elapsed().as_nanos()).unwrap_or(u64::MAX);
        a
    }
}

/// The run description for the recorder.
pub fn run_info<const N: usize>(config: &RunConfig<N>) -> RunInfo {
    config.run_info()
}

/// The allocator of `config`, boxed.
pub fn build_allocator<const N: usize>(
    config: &RunConfig<N>,
) -> Result<Box<dyn Allocate<N>>, RunError> {
    let model = &config.model;
    let alloc = config.allocator.config;
    Ok(match config.allocator.kind {
        AllocatorKind::Realtime => Box::new(
            RealtimeAllocator::new(model, alloc)
                .map_err(|e| RunError::Build(format!("allocator: {e}")))?,
        ),
        AllocatorKind::Clarabel => Box::new(
            ClarabelAllocator::new(*model, alloc)
                .map_err(|e| RunError::Build(format!("allocator: {e:?}")))?,
        ),
        AllocatorKind::ClosedForm => {
            // compile admits closed-form with exactly two quadrotors only
            let two = same_type::<_, (SmqtModel<2>, smqt_core::alloc::AllocatorConfig<2>)>((
                *model, alloc,
            ));
            let built = two
                .map(|(m, c)| ClosedFormAllocator::new(m, &c))
                .transpose()
                .map_err(|e| RunError::Build(format!("allocator: {e}")))?;
            let boxed: Option<Box<dyn Allocate<N>>> = built.and_then(|a| {
                let b: Box<dyn Allocate<2>> = Box::new(a);
                same_type(b)
            });
            boxed.ok_or_else(|| {
                ScenarioError::new(
                    "allocator.kind",
                    format!("closed-form needs exactly two quadrotors (the model has {N})"),
                )
            })?
        }
    })
}

/// Runs a compiled scenario with its own controller and allocator.
pub fn run_config<const N: usize>(
    config: &RunConfig<N>,
    recorder: &mut dyn Recorder,
    options: &RunOptions,
) -> Result<RunResult, RunError> {
    let controller = config.tool_law()?;
    let allocator = build_allocator(config)?;
    run_with(config, controller, allocator, recorder, options)
}

/// Runs `config` with a given controller and allocator (the configuration's own `controller`
/// and `allocator` are then only used for `tip_force_feedforward` and the run info).
pub fn run_with<const N: usize, C: ToolController<N>>(
    config: &RunConfig<N>,
    controller: C,
    allocator: Box<dyn Allocate<N>>,
    recorder: &mut dyn Recorder,
    options: &RunOptions,
) -> Result<RunResult, RunError> {
    let model = config.model;
    let kind = config.controller.kind();
    let timed = Timed {
        inner: allocator,
        last_ns: 0,
    };
    let mut stack = ControlStack::new(
        controller,
        timed,
        config.attitude.gains,
        config.attitude.yaw,
    )
    .map_err(|e| RunError::Build(e.to_string()))?;

    // --- reference, initial condition, plant, sensors ---
    let init = PlantInit::hover(&model, config.initial_tool);
    let mut plant =
        plant::build(config.engine, model, &config.plant, &init).map_err(RunError::Plant)?;
    let timing = &config.timing;
    let mut sensors = Sensors::<N>::new(&config.sensors, config.seed);
    let pointing_axis = config.pointing_axis();
    let after = config.pass.map(|p| p.after).unwrap_or(0.0);
    let mut acc = MetricsAccumulator::new(after);

    recorder.begin(&config.run_info())?;

    let result = closed_loop(
        config,
        &model,
        &mut stack,
        &config.reference,
        plant.as_mut(),
        &mut sensors,
        recorder,
        &mut acc,
        options,
        LoopParams {
            dt: timing.dt,
            control_div: timing.control_div,
            attitude_div: timing.attitude_div,
            total_steps: timing.total_steps,
            decimation: timing.log_decimation,
            kind,
            pointing_axis,
        },
    );
    // Finish the recorder in every case; a loop error wins over a finish error.
    match result {
        Ok((outcome, ticks, sim_t, wall)) => {
            if outcome == Outcome::Cancelled {
                recorder.note(sim_t, NoteLevel::Warning, "run cancelled")?;
            }
            recorder.finish()?;
            let mut metrics = acc.finish();
            metrics.real_time_factor = Some(sim_t / wall.as_secs_f64().max(1e-12));
            let pass_failures = config.pass.map(|p| metrics.check(&p));
            let jl = plant.joint_limits();
            Ok(RunResult {
                outcome,
                simulated_time: sim_t,
                wall_time: wall,
                tool_ticks: ticks,
                metrics,
                pass_failures,
                excursions: jl.excursions.clone(),
                max_swing: jl.max_swing.to_vec(),
            })
        }
        Err(e) => {
            let t = match &e {
                RunError::Diverged { time, .. } => *time,
                _ => plant.time(),
            };
            let _ = recorder.note(t, NoteLevel::Error, &e.to_string());
            let _ = recorder.finish();
            Err(e)
        }
    }
}

struct LoopParams {
    dt: f64,
    control_div: u64,
    attitude_div: u64,
    total_steps: u64,
    decimation: u64,
    kind: ControllerKind,
    pointing_axis: Vec3,
}

// `k % n == 0` rather than `is_multiple_of` keeps the workspace MSRV (1.85).
#[allow(clippy::too_many_arguments, clippy::manual_is_multiple_of)]
fn closed_loop<const N: usize, C: ToolController<N>>(
    config: &RunConfig<N>,
    model: &SmqtModel<N>,
    stack: &mut ControlStack<N, C, Timed<N>>,
    reference: &impl Trajectory,
    plant: &mut dyn Plant<N>,
    sensors: &mut Sensors<N>,
    recorder: &mut dyn Recorder,
    acc: &mut MetricsAccumulator,
    options: &RunOptions,
    lp: LoopParams,
) -> Result<(Outcome, u64, f64, Duration), RunError> {
    let start = Instant::now();
    let dist = &config.disturbances;
    let feedforward = config.tip_force_feedforward;
    let max_tip = config.bounds.max_tip_error;
    let max_tilt = config.bounds.max_tilt;
    let cones = *model.cones();

    let mut contact = Vec3::zeros();
    sensors.on_physics_step(&plant.state(), &dist.tip_force_at(0.0));

    let mut gammas = [Vec3::zeros(); N];
    let mut last_tool: Option<smqt_core::stack::ToolTick<N>> = None;
    let mut last_quads: Option<[smqt_core::stack::QuadTick; N]> = None;
    let mut tool_ticks = 0u64;
    let mut outcome = Outcome::Completed;
    let mut k = 0u64;
    while k < lp.total_steps {
        if options
            .stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
        {
            outcome = Outcome::Cancelled;
            break;
        }
        let t = k as f64 * lp.dt;
        let Some(meas) = sensors.mocap().copied() else {
            return Err(RunError::Diverged {
                time: t,
                what: "no sensor sample".into(),
            });
        };
        let tool_tick_now = k % lp.control_div == 0;
        let mut ref_now = None;
        if tool_tick_now {
            let r = reference.sample(t);
            let f_meas = feedforward.then_some(meas.tip_force_world);
            let tick = stack.tool_tick(&meas.tool, &r, f_meas);
            gammas = tick.allocation.gammas;
            last_tool = Some(tick);
            ref_now = Some(r);
        }
        if k % lp.attitude_div == 0 {
            let truth = plant.state();
            let mut quads = [QuadAttitudeState {
                attitude: Rot3::identity(),
                omega: Vec3::zeros(),
            }; N];
            for (q, s) in quads.iter_mut().zip(truth.quadrotors.iter()) {
                let (r, w) = sensors.imu(s);
                *q = QuadAttitudeState {
                    attitude: r,
                    omega: w,
                };
            }
            let qt = stack.attitude_tick(&gammas, &meas.tool.attitude, &quads);
            let mut cmds = [[0.0; 4]; N];
            for (c, q) in cmds.iter_mut().zip(qt.iter()) {
                *c = q.mixer.rotor_thrusts;
            }
            plant
                .set_rotor_commands(&cmds)
                .map_err(|e| RunError::Diverged {
                    time: t,
                    what: e.to_string(),
                })?;
            last_quads = Some(qt);
        }
        let tip_force = dist.tip_force_at(t);
        let wind = dist.wind_at(t);
        if tool_tick_now {
            let truth = plant.state();
            let r = ref_now.unwrap_or_else(|| reference.sample(t));
            let d = model.tip();
            let y = truth.tool.tip_position(&d);
            let e_y = y - r.tip_position;
            let att_err = match lp.kind {
                ControllerKind::S3qt => so3::angle_between(&truth.tool.attitude, &r.attitude),
                ControllerKind::S2qt => so3::angle_between_vectors(
                    &(truth.tool.attitude * lp.pointing_axis),
                    &r.pointing,
                ),
            };
            if !e_y.norm().is_finite() || e_y.norm() > max_tip {
                return Err(RunError::Diverged {
                    time: t,
                    what: format!(
                        "tip error {:.3} m exceeds plant.max_tip_error = {max_tip} m",
                        e_y.norm()
                    ),
                });
            }
            let tilt = so3::angle_between_vectors(
                &(truth.tool.attitude * Vec3::z()),
                &(r.attitude * Vec3::z()),
            );
            if !tilt.is_finite() || tilt > max_tilt {
                return Err(RunError::Diverged {
                    time: t,
                    what: format!(
                        "tool tilt {:.1} deg exceeds plant.max_tilt_deg = {} deg",
                        tilt.to_degrees(),
                        // the limit as the file gave it, in degrees (not 75.00000000000001)
                        (max_tilt.to_degrees() * 1e9).round() / 1e9
                    ),
                });
            }
            if tool_ticks % lp.decimation == 0 {
                let tick = last_tool.as_ref();
                let qts = last_quads.as_ref();
                let thrusts = plant.rotor_thrusts();
                let r0t = truth.tool.attitude.inverse();
                let quads = (0..N)
                    .map(|i| {
                        let s = &truth.quadrotors[i];
                        let axis = r0t * (s.attitude * Vec3::z());
                        let swing = truth.swing[i];
                        let qt = qts.map(|q| q[i]);
                        QuadFrame {
                            position_world: arr3(&s.position),
                            velocity_world: arr3(&s.velocity),
                            attitude: quat(&s.attitude),
                            omega_body: arr3(&s.omega),
                            gamma_tool: arr3(&gammas[i]),
                            lambda_cmd: qt.map(|q| q.attitude.thrust).unwrap_or(0.0),
                            lambda: thrusts[i].iter().sum(),
                            thrust_axis_tool: arr3(&axis),
                            swing,
                            cone_margin: cones[i].half_angle - swing,
                            gamma_cone_margin: cones[i].margin(&gammas[i]),
                            rotor_thrusts: thrusts[i],
                            rotor_commands: qt.map(|q| q.mixer.rotor_thrusts).unwrap_or([0.0; 4]),
                            torque_cmd_body: qt
                                .map(|q| arr3(&q.attitude.torque))
                                .unwrap_or([0.0; 3]),
                        }
                    })
                    .collect();
                let (wrench, diag, alloc) = match tick {
                    Some(t) => (t.wrench, t.diagnostics, Some(t.allocation)),
                    None => (Wrench::zero(), Default::default(), None),
                };
                let w = wrench.to_vector();
                let res = alloc.map(|a| a.residual.to_vector()).unwrap_or_default();
                let frame = Frame {
                    t,
                    tick: tool_ticks,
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
                    alloc_status: alloc
                        .map(|a| a.status.into())
                        .unwrap_or(crate::record::AllocStatus::Error),
                    alloc_iterations: alloc.map(|a| a.iterations).unwrap_or(0),
                    solve_time_ns: stack.allocator().last_ns,
                    lyapunov: diag.lyapunov,
                    tip_force_world: arr3(&(tip_force + contact)),
                    tip_force_measured_world: if feedforward {
                        arr3(&meas.tip_force_world)
                    } else {
                        [0.0; 3]
                    },
                    wind_world: arr3(&wind),
                    quads,
                };
                acc.push(&frame);
                recorder.record(&frame)?;
            }
            tool_ticks += 1;
        }
        plant
            .set_disturbance(&plant::DisturbanceInput {
                tip_force_world: tip_force,
                wind_world: wind,
            })
            .map_err(|e| RunError::Diverged {
                time: t,
                what: e.to_string(),
            })?;
        plant.step(lp.dt).map_err(|e| match e {
            SimError::Diverged { time, what } => RunError::Diverged { time, what },
            other => RunError::Plant(other),
        })?;
        contact = plant.tip_contact_force().unwrap_or_else(Vec3::zeros);
        sensors.on_physics_step(&plant.state(), &(dist.tip_force_at(t + lp.dt) + contact));
        k += 1;
    }
    let sim_t = k as f64 * lp.dt;
    Ok((outcome, tool_ticks, sim_t, start.elapsed()))
}

/// Simulated time (s) per wall-clock second of a result.
pub fn real_time_factor(r: &RunResult) -> Real {
    r.simulated_time / r.wall_time.as_secs_f64().max(1e-12)
}
