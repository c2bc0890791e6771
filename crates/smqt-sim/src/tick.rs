//! The one control tick of every front end: [`Tick`].
//!
//! A tick is what a ground computer or a simulation does once per control period, whatever
//! moves the tool:
//! 1. **control** ([`Tick::control`]): the measured tool state and the reference $y_d$, $R_d$
//!    through the [`ToolCommand`] — the scenario's tool controller (Theorem 1 or 2) and its
//!    allocator (timed, wall clock), a given wrench through the same allocator, or given thrusts
//!    — to the thrusts $\Gamma_1..\Gamma_N$ (tool frame) that the thrust-direction setpoints are
//!    made from ([`Tick::gammas`]);
//! 2. **close** ([`Tick::close`]): the [`Frame`] of the tick from what the front end observed
//!    (the tool's state, per-quadrotor fields), refused when a controller or actuator output is
//!    not finite; every `log_decimation`-th frame goes to the metrics ([`MetricsAccumulator`])
//!    and the recorder.
//!
//! [`crate::closed_loop::ClosedLoop`] calls it with the plant's true state around it (sensors,
//! attitude loop, physics); `smqt fly` (smqt-mavlink's `flight::run`) with the motion capture as
//! both the true and the measured state, and the vehicles' attitudes; Python's
//! `smqt.Simulation` through the closed loop. The control half is smqt-core's
//! [`ToolStack::tick`] / [`ToolStack::allocate`], the same calls the Cortex-M7 firmware makes
//! (`firmware/cortex-m7/src/ticks.rs`), so a change of the law lands in every front end at once.
//!
//! **Definitions, once.** The tip error $e_y = y - y_d$ with $y = x_0 + R_0 d$; the attitude error
//! angle is the full relative rotation $\angle(R_0, R_d)$ for a fully actuated tool (Theorem 2)
//! and the pointing error $\angle(R_0 a, a_d)$ of the controlled axis $a$ for an S2QT
//! (Theorem 1: the rotation about the joint line is not actuated, so it is not an error of the
//! law) — [`Tick::attitude_error_angle`].
//!
//! **No allocation** ([`ToolCommand::Gammas`]): the frame's `wrench_desired` is $B\Gamma$ of the
//! given thrusts, `wrench_residual` is zero, `alloc_iterations` and `solve_time_ns` are 0 and
//! `alloc_status` is [`AllocStatus::Error`] — the status that means "no allocator produced these
//! thrusts" everywhere (it counts as an infeasible and an error tick in the metrics).

use std::time::Instant;

use smqt_core::alloc::clarabel::ClarabelAllocator;
use smqt_core::alloc::closed_form::ClosedFormAllocator;
use smqt_core::alloc::realtime::RealtimeAllocator;
use smqt_core::alloc::{Allocate, Allocation};
use smqt_core::control::{ControlError, Diagnostics, ToolReference};
use smqt_core::robust::{Robust, RobustOutput};
use smqt_core::stack::{Measurement, ToolStack};
use smqt_core::{so3, Rot3, SmqtModel, ToolState, Vec3, Wrench};

use crate::config::{
    check_allocator_size, same_type, AllocatorKind, ControllerKind, RunConfig, ToolLaw,
};
use crate::error::RunError;
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::record::{
    arr3, quat_wxyz, tool_frame, AllocStatus, Frame, QuadFrame, Recorder, RobustFrame,
};

/// The allocator of `config`, boxed. Its settings were validated by [`Scenario::compile`]
/// (`AllocatorConfig::validate`); a refusal here is a build error.
///
/// [`Scenario::compile`]: crate::scenario::Scenario::compile
pub fn build_allocator<const N: usize>(
    config: &RunConfig<N>,
) -> Result<Box<dyn Allocate<N>>, RunError> {
    fn refused(e: impl core::fmt::Display) -> RunError {
        RunError::Build(format!("allocator: {e}"))
    }
    let model = &config.model;
    let alloc = config.allocator.config;
    Ok(match config.allocator.kind {
        AllocatorKind::Realtime => Box::new(RealtimeAllocator::new(model, alloc).map_err(refused)?),
        AllocatorKind::Clarabel => {
            Box::new(ClarabelAllocator::new(*model, alloc).map_err(refused)?)
        }
        AllocatorKind::ClosedForm => {
            // compile admits closed-form with exactly two quadrotors only
            let two = same_type::<_, (SmqtModel<2>, smqt_core::alloc::AllocatorConfig<2>)>((
                *model, alloc,
            ));
            let built = two
                .map(|(m, c)| ClosedFormAllocator::new(m, &c))
                .transpose()
                .map_err(refused)?;
            let boxed: Option<Box<dyn Allocate<N>>> = built.and_then(|a| {
                let b: Box<dyn Allocate<2>> = Box::new(a);
                same_type(b)
            });
            match boxed {
                Some(b) => b,
                None => {
                    check_allocator_size(AllocatorKind::ClosedForm, N)?;
                    return Err(RunError::Build(
                        "closed-form: the model is not SmqtModel<2>".into(),
                    ));
                }
            }
        }
    })
}

/// What drives the tool tick of one control period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ToolCommand<const N: usize> {
    /// The scenario's tool controller on the measured state, then the scenario's allocator.
    Controller,
    /// A desired wrench $[F_d; M_d]$ (tool frame; N, N·m), through the scenario's allocator.
    Wrench(Wrench),
    /// Thrusts $\Gamma_i$ (tool frame, N), used as given: no allocation.
    Gammas([Vec3; N]),
}

/// What the control half of the last tick produced.
#[derive(Clone, Copy, Debug)]
pub struct ToolOutput<const N: usize> {
    /// The desired wrench (tool frame): the controller's (zero when it failed), the given one, or
    /// $B\Gamma$ of given thrusts.
    pub wrench: Wrench,
    /// The controller's diagnostics (default unless the scenario's controller ran and succeeded).
    pub diagnostics: Diagnostics,
    /// The allocation, `None` for given thrusts.
    pub allocation: Option<Allocation<N>>,
    /// Wall-clock time of the allocation (ns; 0 without one). Not deterministic.
    pub solve_time_ns: u64,
    /// Why the scenario's controller failed, if it did.
    pub error: Option<ControlError>,
    /// The robust layer's prediction and estimate (`None` without `[controller.robust]`, or
    /// without the scenario's controller).
    pub robust: Option<RobustOutput>,
}

/// The scenario's allocator, timing each solve (ns, wall clock).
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

/// What a front end observed for the frame of a tick (see [`Tick::close`]).
#[derive(Clone, Debug)]
pub struct Observed<'a> {
    /// Time of the tick (s: simulated, or since the flight's start).
    pub t: f64,
    /// The tool's state for the errors: the plant's true state, or a flight's motion capture.
    pub tool: &'a ToolState,
    /// The tool's state the controller was given.
    pub tool_measured: &'a ToolState,
    /// The tip offset $d$ of `tool` (tool frame, m): the true tool's under `[mismatch]`.
    pub tip_offset: Vec3,
    /// The reference of the tick.
    pub reference: &'a ToolReference,
    /// Per quadrotor, what the front end knows of it.
    pub quads: Vec<QuadFrame>,
    /// External force on the tip (world, N): prescribed plus contact; zero in flight.
    pub tip_force_world: Vec3,
    /// The measured tip force when it is fed forward (world, N: the sensor reading; with
    /// `controller.tip_force_filter` the controller gets its low-pass), if any.
    pub tip_force_measured_world: Option<Vec3>,
    /// Wind at the tick (world, m/s); zero in flight.
    pub wind_world: Vec3,
}

/// The one control tick (module doc): the scenario's tool law and allocator, the thrusts in use,
/// the frame counter and the run's metrics.
pub struct Tick<const N: usize> {
    tool: ToolStack<N, ToolLaw<N>, Timed<N>>,
    model: SmqtModel<N>,
    controller: ControllerKind,
    pointing_axis: Vec3,
    tip_force_feedforward: bool,
    log_decimation: u64,
    gammas: [Vec3; N],
    last: Option<ToolOutput<N>>,
    metrics: MetricsAccumulator,
    ticks: u64,
}

impl<const N: usize> Tick<N> {
    /// The tick of `config`: its tool law, its allocator, its metrics window
    /// (`pass.after`, 0 without pass criteria) and its log decimation.
    pub fn new(config: &RunConfig<N>) -> Result<Self, RunError> {
        let law = config.tool_law()?;
        let allocator = build_allocator(config)?;
        let mut tool = ToolStack::new(
            law,
            Timed {
                inner: allocator,
                last_ns: 0,
            },
        );
        if let Some(r) = config.robust {
            let robust =
                Robust::new(r).map_err(|e| RunError::Build(format!("controller.robust: {e}")))?;
            tool = tool.with_robust(robust);
        }
        if let Some(filter) = config.tip_force_filter {
            tool = tool.with_tip_force_filter(filter);
        }
        Ok(Self {
            tool,
            model: config.model,
            controller: config.controller.kind(),
            pointing_axis: config.pointing_axis(),
            tip_force_feedforward: config.tip_force_feedforward,
            log_decimation: config.timing.log_decimation,
            gammas: [Vec3::zeros(); N],
            last: None,
            metrics: MetricsAccumulator::new(config.pass.map(|p| p.after).unwrap_or(0.0)),
            ticks: 0,
        })
    }

    /// The same tick recording every frame (a flight logs each of its ticks).
    pub fn every_frame(mut self) -> Self {
        self.log_decimation = 1;
        self
    }

    /// The control half at time `now` (s): `command` on the measurement `measured` (the tool
    /// state, its time on the same clock, and the measured tip force, fed forward when the
    /// scenario says so; `None` without a force sensor) and `reference` (of `now + lead()`);
    /// sets the thrusts in use.
    pub fn control(
        &mut self,
        command: &ToolCommand<N>,
        now: f64,
        measured: &Measurement,
        reference: &ToolReference,
    ) -> &ToolOutput<N> {
        let out = match command {
            ToolCommand::Controller => {
                let tick =
                    self.tool
                        .tick_measured(now, measured, reference, self.tip_force_feedforward);
                ToolOutput {
                    wrench: tick.wrench,
                    diagnostics: tick.diagnostics,
                    allocation: Some(tick.allocation),
                    solve_time_ns: self.tool.allocator().last_ns,
                    error: tick.error,
                    robust: tick.robust,
                }
            }
            ToolCommand::Wrench(w) => {
                let a = self.tool.allocate(w);
                ToolOutput {
                    wrench: *w,
                    diagnostics: Diagnostics::default(),
                    allocation: Some(a),
                    solve_time_ns: self.tool.allocator().last_ns,
                    error: None,
                    robust: None,
                }
            }
            ToolCommand::Gammas(g) => ToolOutput {
                wrench: self.model.wrench_of(g),
                diagnostics: Diagnostics::default(),
                allocation: None,
                solve_time_ns: 0,
                error: None,
                robust: None,
            },
        };
        self.gammas = match (command, &out.allocation) {
            (ToolCommand::Gammas(g), _) => *g,
            (_, Some(a)) => a.gammas,
            (_, None) => self.gammas,
        };
        self.last.insert(out)
    }

    /// The attitude error angle of `tool_attitude` against `reference` (rad), by the law's own
    /// definition (module doc): full rotation (S3QT and larger), pointing (S2QT).
    pub fn attitude_error_angle(&self, tool_attitude: &Rot3, reference: &ToolReference) -> f64 {
        match self.controller {
            ControllerKind::S3qt => so3::angle_between(tool_attitude, &reference.attitude),
            ControllerKind::S2qt => so3::angle_between_vectors(
                &(tool_attitude * self.pointing_axis),
                &reference.pointing,
            ),
        }
    }

    /// The frame of this tick from what the front end observed, refused (the first non-finite
    /// output named) when a controller or actuator output is not finite; every
    /// `log_decimation`-th frame goes to the metrics and `recorder`. Counts the tick.
    pub fn close(
        &mut self,
        obs: Observed<'_>,
        recorder: &mut dyn Recorder,
    ) -> Result<Frame, RunError> {
        let frame = self.frame(obs);
        if let Some(what) = non_finite_output(&frame) {
            return Err(RunError::Diverged {
                time: frame.t,
                what: format!("{what} is not finite"),
            });
        }
        // `k % n == 0` rather than `is_multiple_of` keeps the workspace MSRV (1.85).
        #[allow(clippy::manual_is_multiple_of)]
        if self.ticks % self.log_decimation == 0 {
            self.metrics.push(&frame);
            recorder.record(&frame)?;
        }
        self.ticks += 1;
        Ok(frame)
    }

    fn frame(&self, x: Observed<'_>) -> Frame {
        let r = x.reference;
        let y = x.tool.tip_position(&x.tip_offset);
        let e_y = y - r.tip_position;
        let tool = self.last.as_ref();
        let diag = tool.map(|o| o.diagnostics).unwrap_or_default();
        let alloc = tool.and_then(|o| o.allocation);
        let w = tool
            .map(|o| o.wrench)
            .unwrap_or_else(Wrench::zero)
            .to_vector();
        let res = alloc.map(|a| a.residual.to_vector()).unwrap_or_default();
        Frame {
            t: x.t,
            tick: self.ticks,
            tool: tool_frame(x.tool),
            tool_measured: tool_frame(x.tool_measured),
            tip_position_world: arr3(&y),
            tip_velocity_world: arr3(&x.tool.tip_velocity(&x.tip_offset)),
            tip_ref_position_world: arr3(&r.tip_position),
            tip_ref_velocity_world: arr3(&r.tip_velocity),
            ref_attitude: quat_wxyz(&r.attitude),
            tip_error_world: arr3(&e_y),
            attitude_error_angle: self.attitude_error_angle(&x.tool.attitude, r),
            attitude_error_tool: arr3(&diag.attitude_error),
            velocity_error_world: arr3(&diag.velocity_error),
            wrench_desired: [w[0], w[1], w[2], w[3], w[4], w[5]],
            wrench_residual: [res[0], res[1], res[2], res[3], res[4], res[5]],
            alloc_status: alloc.map_or(AllocStatus::Error, |a| a.status.into()),
            alloc_iterations: alloc.map_or(0, |a| a.iterations),
            solve_time_ns: tool.map_or(0, |o| o.solve_time_ns),
            lyapunov: diag.lyapunov,
            tip_force_world: arr3(&x.tip_force_world),
            tip_force_measured_world: x.tip_force_measured_world.map_or([0.0; 3], |f| arr3(&f)),
            wind_world: arr3(&x.wind_world),
            quads: x.quads,
            robust: tool.and_then(|o| o.robust).map(|r| RobustFrame {
                horizon: r.horizon,
                predicted: tool_frame(&r.predicted),
                predicted_tip_world: arr3(&r.predicted.tip_position(&x.tip_offset)),
                estimate_force_world: arr3(&r.estimate.force_world),
                estimate_torque_tool: arr3(&r.estimate.torque_tool),
                compensated_force_world: arr3(&r.compensated.force_world),
                compensated_torque_tool: arr3(&r.compensated.torque_tool),
                unactuated_moment: r.unactuated_estimate,
            }),
        }
    }

    /// How far ahead of the tick's time the law's state is (s): the reference a front end gives
    /// [`Self::control`] is of `now + lead` (`smqt_core::robust::Robust::lead`; 0 without it).
    pub fn lead(&self) -> f64 {
        self.tool.robust().map_or(0.0, |r| r.lead())
    }

    /// The tool attitude the thrusts of the last tick were computed for: the predicted one with
    /// `[controller.robust] predict`, otherwise `None` (the front end uses its measurement).
    pub fn predicted_attitude(&self) -> Option<Rot3> {
        let r = self.last.as_ref()?.robust?;
        self.tool
            .robust()
            .filter(|l| l.config().predict)
            .map(|_| r.predicted.attitude)
    }

    /// The thrusts the quadrotors really produced at `t` (tool frame, N), for the robust layer
    /// (`smqt_core::robust::Robust::record_applied`); nothing without it.
    pub fn record_applied(&mut self, t: f64, gammas: &[Vec3; N]) {
        self.tool.record_applied(t, gammas);
    }

    /// The thrusts really sent at `now` (tool frame, N), in place of those the last
    /// [`Self::control`] at `now` allocated, for the robust layer's history
    /// (`smqt_core::stack::ToolStack::record_sent`; a flight's thrust ramps); nothing without it.
    pub fn record_sent(&mut self, now: f64, gammas: &[Vec3; N]) {
        self.tool.record_sent(now, gammas);
    }

    /// The robust layer's observer is fed apart ([`Self::observe`]), once the applied thrusts
    /// cover a measurement's time (`smqt_core::robust::Robust::observe_apart`); nothing without
    /// it.
    pub fn observe_apart(&mut self) {
        self.tool.observe_apart();
    }

    /// The observer's update on `measured` (after [`Self::observe_apart`]).
    pub fn observe(&mut self, measured: &Measurement) {
        self.tool.observe(measured);
    }

    /// The thrusts measured at `t` (tool frame, N; the previous measurement at `after`) into
    /// the robust layer's history, in place of the commands recorded for `(after, t]` and before
    /// those for later times (a flight's vehicle attitudes); nothing without it.
    pub fn record_measured(&mut self, after: f64, t: f64, gammas: &[Vec3; N]) {
        self.tool.record_measured(after, t, gammas);
    }

    /// Restarts the robust layer's observer: the tool is held by a support the model does not
    /// know (`smqt_core::robust::MomentumObserver::restart`); nothing without it.
    pub fn restart_observer(&mut self) {
        self.tool.restart_observer();
    }

    /// Whether the scenario feeds the measured tip force forward.
    pub fn feeds_tip_force_forward(&self) -> bool {
        self.tip_force_feedforward
    }
    /// The thrusts in use (tool frame, N); zero before the first tick.
    pub fn gammas(&self) -> &[Vec3; N] {
        &self.gammas
    }
    /// What the last control half produced, `None` before the first.
    pub fn last(&self) -> Option<&ToolOutput<N>> {
        self.last.as_ref()
    }
    /// Ticks closed (recorded or not).
    pub fn ticks(&self) -> u64 {
        self.ticks
    }
    /// The metrics of the recorded frames so far.
    pub fn metrics(&self) -> Metrics {
        self.metrics.finish()
    }
    /// The model the tick controls.
    pub fn model(&self) -> &SmqtModel<N> {
        &self.model
    }
}

/// The first non-finite controller or actuator output of a frame, by name (the true state is
/// the plant's business: its runaway limits stop a NaN or runaway state).
pub(crate) fn non_finite_output(f: &Frame) -> Option<&'static str> {
    let all = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !all(&f.wrench_desired) {
        return Some("the desired wrench");
    }
    if !all(&f.wrench_residual) {
        return Some("the allocation residual");
    }
    if !f.lyapunov.is_finite() {
        return Some("the Lyapunov value");
    }
    if !f.attitude_error_angle.is_finite()
        || !all(&f.attitude_error_tool)
        || !all(&f.velocity_error_world)
    {
        return Some("the controller's errors");
    }
    if !all(&f.tip_force_measured_world) {
        return Some("the measured tip force");
    }
    for q in &f.quads {
        if !all(&q.gamma_tool) {
            return Some("a thrust vector Γ");
        }
        if !all(&q.rotor_commands) || !q.lambda_cmd.is_finite() || !all(&q.torque_cmd_body) {
            return Some("a rotor command");
        }
        if !q.gamma_cone_margin.is_finite() {
            return Some("a thrust cone margin");
        }
    }
    None
}
