//! One control tick, end to end (docs/ARCHITECTURE.md, "Data flow"):
//!
//! reference + measured state → tool controller (Theorem 1 or 2) → $[F_d; M_d]$ → allocator →
//! $\Gamma_1..\Gamma_N$ → per-quadrotor thrust-direction control ($\lambda_i$, $\tau_i$) → mixer →
//! 4 rotor thrusts per quadrotor.
//!
//! The chain is two values that run at their own rates (no rate checks in here):
//! - [`ToolStack`] — the tool half: tool controller and allocator ([`ToolStack::tick`]), or the
//!   allocator alone for a wrench computed elsewhere ([`ToolStack::allocate`]);
//! - [`AttitudeStack`] — the attitude half: per quadrotor the thrust-direction controller and the
//!   rotor mixer ([`AttitudeStack::tick`]), for thrusts $\Gamma_i$ from wherever they come.
//!
//! [`ControlStack`] holds both for a flight computer that runs them at one rate. Nothing
//! allocates and nothing panics.
//!
//! **Bad input.** A non-finite state, reference or measured force makes the tool controller fail;
//! the allocator is then handed a non-finite wrench, which by contract returns status
//! [`AllocationStatus::Error`] with its safe command (the last good thrusts, or level hover before
//! there were any). A non-finite tool attitude or quadrotor state makes the attitude controller
//! return its safe output (zero torque, the quadrotor's own weight as thrust).

use crate::alloc::{Allocate, Allocation, AllocationStatus};
use crate::attitude::{
    thrust_direction_control, AttitudeGains, AttitudeOutput, AttitudeParamError, AttitudeParams,
    QuadAttitudeState, ThrustCommand, YawPolicy,
};
use crate::control::{ControlError, Diagnostics, ToolController, ToolReference};
use crate::mixer::{Mixer, MixerError, MixerOutput, ThrustTorque};
use crate::robust::{Robust, RobustOutput};
use crate::tip_force_filter::TipForceFilter;
use crate::{ExternalWrench, Real, Rot3, SmqtModel, ToolState, Vec3, Wrench};

/// Why an [`AttitudeStack`] (or a [`ControlStack`]) could not be built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StackError {
    /// The model has no quadrotors.
    NoQuadrotors,
    /// Quadrotor `index`'s attitude parameters are invalid.
    Attitude {
        /// quadrotor index
        index: usize,
        /// the reason
        error: AttitudeParamError,
    },
    /// Quadrotor `index`'s mixer parameters are invalid.
    Mixer {
        /// quadrotor index
        index: usize,
        /// the reason
        error: MixerError,
    },
}

impl core::fmt::Display for StackError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            StackError::NoQuadrotors => write!(f, "quadrotors: none given"),
            StackError::Attitude { index, error } => write!(f, "quadrotors[{index}]: {error}"),
            StackError::Mixer { index, error } => write!(f, "quadrotors[{index}]: {error}"),
        }
    }
}

impl core::error::Error for StackError {}

/// The tool-rate half of a tick.
#[derive(Clone, Copy, Debug)]
pub struct ToolTick<const N: usize> {
    /// The desired wrench (zero when the controller failed).
    pub wrench: Wrench,
    /// The controller's diagnostics (default when it failed).
    pub diagnostics: Diagnostics,
    /// The allocation (status `Error` with the safe command when the controller failed).
    pub allocation: Allocation<N>,
    /// Why the controller failed, if it did.
    pub error: Option<ControlError>,
    /// What the robust layer predicted and estimated (`None` without it).
    pub robust: Option<RobustOutput>,
}

/// A measurement of the tool for [`ToolStack::tick_measured`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// The measured tool state.
    pub state: ToolState,
    /// When it was measured (s, the tick's clock).
    pub time: Real,
    /// The measured tip force (world, N); `None` without a force sensor.
    pub tip_force_world: Option<Vec3>,
}

/// The attitude-rate half of a tick, per quadrotor.
#[derive(Clone, Copy, Debug)]
pub struct QuadTick {
    /// Thrust-direction control output ($\lambda_i$, $\tau_i$, $R_{d,i}$, diagnostics).
    pub attitude: AttitudeOutput,
    /// Mixer output (4 rotor thrusts, what they achieve, saturation).
    pub mixer: MixerOutput,
}

/// The tool half: a tool controller $C$ (Theorem 1 or 2) and an allocator $A$.
#[derive(Clone, Debug)]
pub struct ToolStack<const N: usize, C, A> {
    controller: C,
    allocator: A,
    robust: Option<Robust>,
    tip_force_filter: Option<TipForceFilter>,
}

impl<const N: usize, C: ToolController<N>, A: Allocate<N>> ToolStack<N, C, A> {
    /// Pairs a controller with an allocator (both built, and so validated, by their owners).
    pub fn new(controller: C, allocator: A) -> Self {
        Self {
            controller,
            allocator,
            robust: None,
            tip_force_filter: None,
        }
    }

    /// The same stack with latency compensation and disturbance estimation (`crate::robust`),
    /// used by [`Self::tick_measured`].
    pub fn with_robust(mut self, robust: Robust) -> Self {
        self.robust = Some(robust);
        self
    }

    /// The same stack with the measured tip force low-passed before it is fed forward
    /// (`crate::tip_force_filter`), used by [`Self::tick_measured`].
    pub fn with_tip_force_filter(mut self, filter: TipForceFilter) -> Self {
        self.tip_force_filter = Some(filter);
        self
    }

    /// The robust layer, if any.
    pub fn robust(&self) -> Option<&Robust> {
        self.robust.as_ref()
    }

    /// The tool controller.
    pub fn controller(&self) -> &C {
        &self.controller
    }
    /// The allocator.
    pub fn allocator(&self) -> &A {
        &self.allocator
    }

    /// Tool controller and allocation (run at the tool-control rate). When the controller fails
    /// the allocator is handed a non-finite wrench: its safe command, status `Error`.
    pub fn tick(
        &mut self,
        state: &ToolState,
        reference: &ToolReference,
        tip_force_world: Option<Vec3>,
    ) -> ToolTick<N> {
        self.law_and_allocation(state, reference, tip_force_world, None)
    }

    /// The law (with `estimate` compensated, if any), then the allocation of its wrench, or of a
    /// non-finite wrench when the law fails (the allocator's safe command, status `Error`).
    fn law_and_allocation(
        &mut self,
        state: &ToolState,
        reference: &ToolReference,
        tip_force_world: Option<Vec3>,
        estimate: Option<&ExternalWrench>,
    ) -> ToolTick<N> {
        match self
            .controller
            .update_compensated(state, reference, tip_force_world, estimate)
        {
            Ok((wrench, diagnostics)) => ToolTick {
                wrench,
                diagnostics,
                allocation: self.allocator.allocate(&wrench),
                error: None,
                robust: None,
            },
            Err(error) => {
                let nan = Wrench::new(Vec3::repeat(Real::NAN), Vec3::repeat(Real::NAN));
                let mut allocation = self.allocator.allocate(&nan);
                allocation.status = AllocationStatus::Error;
                ToolTick {
                    wrench: Wrench::zero(),
                    diagnostics: Diagnostics::default(),
                    allocation,
                    error: Some(error),
                    robust: None,
                }
            }
        }
    }

    /// The thrusts the quadrotors really produced at `t` (tool frame, N), for the robust layer's
    /// history (`Robust::record_applied`); nothing without a robust layer.
    pub fn record_applied(&mut self, t: Real, gammas: &[Vec3; N]) {
        let wrench = self.controller.model().wrench_of(gammas);
        if let Some(r) = self.robust.as_mut() {
            r.record_applied(t, wrench);
        }
    }

    /// The thrusts really sent at `now` (tool frame, N), in place of the allocated ones the tick
    /// at `now` recorded (`Robust::record`: acting from `now + τ_a`): a front end that scales
    /// them (a flight's thrust ramps) or sends none; nothing without a robust layer.
    pub fn record_sent(&mut self, now: Real, gammas: &[Vec3; N]) {
        let wrench = self.controller.model().wrench_of(gammas);
        if let Some(r) = self.robust.as_mut() {
            r.record(now, wrench);
        }
    }

    /// The measured tip force the controller uses (world, N): low-passed by the stack's
    /// tip-force filter when it has one (one update per measurement), else as measured.
    fn tip_force(&mut self, measurement: &Measurement) -> Option<Vec3> {
        measurement
            .tip_force_world
            .map(|f| match self.tip_force_filter.as_mut() {
                Some(filter) => filter.update(measurement.time, f),
                None => f,
            })
    }

    /// The robust layer's observer is fed apart from the ticks ([`Self::observe`];
    /// `Robust::observe_apart`); nothing without a robust layer.
    pub fn observe_apart(&mut self) {
        if let Some(r) = self.robust.as_mut() {
            r.observe_apart();
        }
    }

    /// The observer's update on `measurement` (`Robust::observe`: its tip force low-passed by
    /// the stack's filter, if any, like a tick's); nothing without a robust layer.
    pub fn observe(&mut self, measurement: &Measurement) {
        let tip_force = self.tip_force(measurement);
        let model = self.controller.model();
        if let Some(r) = self.robust.as_mut() {
            r.observe(model, &measurement.state, measurement.time, tip_force);
        }
    }

    /// The thrusts measured at `t` (tool frame, N; the previous measurement at `after`) into the
    /// robust layer's history (`Robust::record_measured`); nothing without a robust layer.
    pub fn record_measured(&mut self, after: Real, t: Real, gammas: &[Vec3; N]) {
        let wrench = self.controller.model().wrench_of(gammas);
        if let Some(r) = self.robust.as_mut() {
            r.record_measured(after, t, wrench);
        }
    }

    /// Restarts the robust layer's observer (`Robust::restart_observer`): the tool is held by a
    /// support; nothing without a robust layer.
    pub fn restart_observer(&mut self) {
        if let Some(r) = self.robust.as_mut() {
            r.restart_observer();
        }
    }

    /// The tick at time `now` (s) on a timed measurement: without a robust layer exactly
    /// [`Self::tick`] (the measured tip force fed forward when `feed_forward`); with one, the law
    /// runs on the state predicted at `now + τ_a` with the estimated external wrench
    /// compensated, and the allocated thrusts' wrench is recorded (`crate::robust`, module doc).
    /// The measured tip force, if the stack has a tip-force filter, is low-passed once per tick,
    /// and that one value is both the force fed forward and the observer's known wrench $F_k$
    /// (docs/ROBUST.md, "The known wrench").
    pub fn tick_measured(
        &mut self,
        now: Real,
        measurement: &Measurement,
        reference: &ToolReference,
        feed_forward: bool,
    ) -> ToolTick<N> {
        let tip_force = self.tip_force(measurement);
        let fed = if feed_forward { tip_force } else { None };
        let Some(robust) = self.robust.as_mut() else {
            return self.tick(&measurement.state, reference, fed);
        };
        let model = self.controller.model();
        let out = robust.prepare(model, now, &measurement.state, measurement.time, tip_force);
        let estimate = robust.estimates().then_some(out.compensated);
        let mut tick = self.law_and_allocation(&out.predicted, reference, fed, estimate.as_ref());
        let achieved = self.controller.model().wrench_of(&tick.allocation.gammas);
        if let Some(r) = self.robust.as_mut() {
            r.record(now, achieved);
        }
        tick.robust = Some(out);
        tick
    }

    /// The allocator alone, for a wrench $[F_d; M_d]$ (tool frame) from another controller.
    pub fn allocate(&mut self, wrench: &Wrench) -> Allocation<N> {
        self.allocator.allocate(wrench)
    }
}

/// The attitude half: per quadrotor the thrust-direction controller's parameters and the rotor
/// mixer, and the yaw policy they share.
#[derive(Clone, Debug)]
pub struct AttitudeStack<const N: usize> {
    attitude: [AttitudeParams; N],
    mixers: [Mixer; N],
    yaw: YawPolicy,
}

impl<const N: usize> AttitudeStack<N> {
    /// Attitude parameters and mixers for every quadrotor of `model`, with the gains `gains`
    /// (scaled per quadrotor by its inertia) and the yaw policy `yaw`.
    pub fn new(
        model: &SmqtModel<N>,
        gains: AttitudeGains,
        yaw: YawPolicy,
    ) -> Result<Self, StackError> {
        let quads = &model.params().quadrotors;
        let Some(q0) = quads.first() else {
            return Err(StackError::NoQuadrotors);
        };
        let att0 = AttitudeParams::for_quadrotor(q0, gains)
            .map_err(|error| StackError::Attitude { index: 0, error })?;
        let mix0 = Mixer::new(q0).map_err(|error| StackError::Mixer { index: 0, error })?;
        let mut attitude = [att0; N];
        let mut mixers = [mix0; N];
        // A range, not `enumerate`: its counter carries an overflow check, a panic path in the
        // firmware's build (overflow checks on, panic-never link).
        for i in 0..N {
            let q = &quads[i];
            attitude[i] = AttitudeParams::for_quadrotor(q, gains)
                .map_err(|error| StackError::Attitude { index: i, error })?;
            mixers[i] = Mixer::new(q).map_err(|error| StackError::Mixer { index: i, error })?;
        }
        Ok(Self {
            attitude,
            mixers,
            yaw,
        })
    }

    /// The mixers.
    pub fn mixers(&self) -> &[Mixer; N] {
        &self.mixers
    }

    /// Thrust-direction control and mixing for every quadrotor (run at the attitude rate), for the
    /// thrusts `gammas` (tool frame, N), the tool attitude $R_0$ and each quadrotor's attitude and
    /// body rate.
    pub fn tick(
        &self,
        gammas: &[Vec3; N],
        tool_attitude: &Rot3,
        quads: &[QuadAttitudeState; N],
    ) -> [QuadTick; N] {
        core::array::from_fn(|i| {
            let command = ThrustCommand::new(gammas[i], *tool_attitude, self.yaw);
            let attitude = thrust_direction_control(&self.attitude[i], &command, &quads[i]);
            let mixer = self.mixers[i].mix(&ThrustTorque {
                thrust: attitude.thrust,
                torque: attitude.torque,
            });
            QuadTick { attitude, mixer }
        })
    }
}

/// The whole on-board chain at one rate: a [`ToolStack`] and the [`AttitudeStack`] of the
/// controller's model.
#[derive(Clone, Debug)]
pub struct ControlStack<const N: usize, C, A> {
    tool: ToolStack<N, C, A>,
    attitude: AttitudeStack<N>,
}

impl<const N: usize, C: ToolController<N>, A: Allocate<N>> ControlStack<N, C, A> {
    /// Builds the chain: attitude parameters and mixers come from the controller's model.
    pub fn new(
        controller: C,
        allocator: A,
        attitude_gains: AttitudeGains,
        yaw: YawPolicy,
    ) -> Result<Self, StackError> {
        let attitude = AttitudeStack::new(controller.model(), attitude_gains, yaw)?;
        Ok(Self {
            tool: ToolStack::new(controller, allocator),
            attitude,
        })
    }

    /// The tool half.
    pub fn tool(&self) -> &ToolStack<N, C, A> {
        &self.tool
    }
    /// The tool half, to tick or allocate on its own.
    pub fn tool_mut(&mut self) -> &mut ToolStack<N, C, A> {
        &mut self.tool
    }
    /// The attitude half.
    pub fn attitude(&self) -> &AttitudeStack<N> {
        &self.attitude
    }

    /// A whole tick: [`ToolStack::tick`], then [`AttitudeStack::tick`] on its thrusts and the
    /// state's tool attitude.
    pub fn tick(
        &mut self,
        state: &ToolState,
        reference: &ToolReference,
        tip_force_world: Option<Vec3>,
        quads: &[QuadAttitudeState; N],
    ) -> (ToolTick<N>, [QuadTick; N]) {
        let tool = self.tool.tick(state, reference, tip_force_world);
        let quad = self
            .attitude
            .tick(&tool.allocation.gammas, &state.attitude, quads);
        (tool, quad)
    }
}
