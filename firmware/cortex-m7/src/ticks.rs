//! The two control ticks the firmware runs, written against smqt-core's public API only, and
//! shared word for word with the host comparison (`tests/firmware_compare.rs` includes this file
//! with `#[path]`), so that both sides run the same calls on the same inputs.
//!
//! One tick, for `N` quadrotors (docs/ARCHITECTURE.md, "Data flow"; the same chain as
//! `smqt_core::stack::ControlStack::tick`):
//! 1. tool controller `update` (Theorem 2 for the S3QT, Theorem 1 for the S2QT) → $[F_d; M_d]$;
//! 2. allocator `allocate` (real-time SOCP for the S3QT, closed form eqs. 14–16 for the S2QT)
//!    → $\Gamma_1..\Gamma_N$ (tool frame);
//! 3. per quadrotor `attitude::thrust_direction_control` → $\lambda_i$, $\tau_i$;
//! 4. per quadrotor `Mixer::mix` → 4 saturated rotor thrusts.
//!
//! A controller error (non-finite input) hands the allocator a NaN wrench, which by contract
//! returns its safe command with status `Error`, as the stack does.
//!
//! **Rows.** A recorded input row is a flat `[f64; _]` (layout below, SI units, world NED, tool
//! and body frames as in smqt-core); quaternions are `[w, x, y, z]` (Hamilton, body → world). An
//! output row ([`Commands::write_row`]) is the wrench, the allocation status and iterations, the
//! Γᵢ, and per quadrotor λᵢ, τᵢ and the 4 rotor thrusts.
//!
//! **The robust ticks** ([`RobustTick`]): the same chain with smqt-core's robust layer
//! (docs/ROBUST.md) on, through the calls the host's shared tick makes (`smqt_sim::tick::Tick`):
//! `ToolStack::with_robust` and `ToolStack::tick_measured` (observer, predictor, the law with the
//! estimate compensated, allocation, the allocated wrench recorded), then the attitude half of
//! step 3–4 for the predicted tool attitude, as the simulation's attitude loop does. The recorded rows carry
//! no time stamps: row `k` is taken as the tick at $t_k = k\,\Delta$ with $\Delta$ the
//! recording's row spacing (`states::S3QT_SPACING`, `states::S2QT_SPACING`: the time between two
//! recorded frames, so the 150 recorded rows sit at their own times in the run and the stressed
//! rows continue the timeline), and its measurement as taken at $t_k - \ell$ with a configured
//! latency $\ell$ ([`ROBUST_LATENCY`]). Its output row is the command row followed by
//! [`ROBUST_EXTRA`] values of the layer ([`RobustCommands::write_row`]).

use smqt_core::alloc::{Allocate, Allocation, AllocationStatus, AllocatorConfig};
use smqt_core::alloc::{ClosedFormAllocator, RealtimeAllocator};
use smqt_core::attitude::{
    thrust_direction_control, AttitudeGains, AttitudeParams, QuadAttitudeState, ThrustCommand,
    YawPolicy,
};
use smqt_core::control::{Gains, S2qtController, S3qtController, ToolController, ToolReference};
use smqt_core::mixer::{Mixer, ThrustTorque};
use smqt_core::robust::{Robust, RobustConfig, RobustOutput};
use smqt_core::stack::{Measurement, ToolStack};
use smqt_core::{
    ExternalWrench, Mat3, ModelParams, Real, Rot3, SmqtModel, ToolState, Vec3, Wrench,
};

/// Input row: tool state $x_0$ (3), $\dot x_0$ (3), $R_0$ quaternion (4), $\omega_0$ (3).
pub const STATE_LEN: usize = 13;
/// Input row: reference $y_d$ (3), $\dot y_d$ (3), $\ddot y_d$ (3), $R_d$ quaternion (4),
/// $\omega_d$ (3), $\dot\omega_d$ (3), pointing $\gamma_d$ (3).
pub const REFERENCE_LEN: usize = 22;
/// Input row, per quadrotor: $R_i$ quaternion (4), $\omega_i$ (3).
pub const QUAD_LEN: usize = 7;

/// Length of an input row for `n` quadrotors.
pub const fn input_len(n: usize) -> usize {
    STATE_LEN + REFERENCE_LEN + n * QUAD_LEN
}

/// Length of an output row for `n` quadrotors: wrench (6), status code and iterations (2),
/// $\Gamma_i$ (3n), per quadrotor λ (1), τ (3), rotor thrusts (4).
pub const fn output_len(n: usize) -> usize {
    8 + 3 * n + 8 * n
}

/// The rotation matrix of the unit quaternion $q = (w, x, y, z)$ (Hamilton):
/// $R = (w^2 - |v|^2) I + 2 v v^\top + 2 w S(v)$, written out; no normalisation (the recorded
/// quaternions are unit to rounding).
pub fn rotation_of(q: &[Real; 4]) -> Rot3 {
    let [w, x, y, z] = *q;
    Rot3::from_matrix_unchecked(Mat3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    ))
}

/// Reads `K` values at `at` (zeros past the end: a short row is a caller's bug, not a panic).
fn take<const K: usize>(row: &[Real], at: usize) -> [Real; K] {
    let mut out = [0.0; K];
    for (k, o) in out.iter_mut().enumerate() {
        *o = row.get(at + k).copied().unwrap_or(0.0);
    }
    out
}

fn vec3(a: [Real; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// One recorded input: the measured tool state, the reference and the quadrotors' attitudes.
#[derive(Clone, Copy, Debug)]
pub struct TickInput<const N: usize> {
    /// Measured tool state.
    pub state: ToolState,
    /// Reference at the tick's time.
    pub reference: ToolReference,
    /// Measured quadrotor attitudes and rates.
    pub quads: [QuadAttitudeState; N],
}

impl<const N: usize> TickInput<N> {
    /// Decodes an input row (layout in the module doc).
    pub fn from_row(row: &[Real]) -> Self {
        let state = ToolState {
            position: vec3(take(row, 0)),
            velocity: vec3(take(row, 3)),
            attitude: rotation_of(&take(row, 6)),
            omega: vec3(take(row, 10)),
        };
        let r = STATE_LEN;
        let reference = ToolReference {
            tip_position: vec3(take(row, r)),
            tip_velocity: vec3(take(row, r + 3)),
            tip_acceleration: vec3(take(row, r + 6)),
            attitude: rotation_of(&take(row, r + 9)),
            omega: vec3(take(row, r + 13)),
            omega_dot: vec3(take(row, r + 16)),
            pointing: vec3(take(row, r + 19)),
        };
        let quads = core::array::from_fn(|i| {
            let q = STATE_LEN + REFERENCE_LEN + i * QUAD_LEN;
            QuadAttitudeState {
                attitude: rotation_of(&take(row, q)),
                omega: vec3(take(row, q + 4)),
            }
        });
        Self {
            state,
            reference,
            quads,
        }
    }
}

/// What one tick commands.
#[derive(Clone, Copy, Debug)]
pub struct Commands<const N: usize> {
    /// Desired wrench $[F_d; M_d]$, tool frame (N, N·m); zero when the controller failed.
    pub wrench: Wrench,
    /// Allocation status.
    pub status: AllocationStatus,
    /// Allocation iterations.
    pub iterations: u32,
    /// $\Gamma_i$, tool frame (N).
    pub gammas: [Vec3; N],
    /// $\lambda_i$ (N).
    pub thrusts: [Real; N],
    /// $\tau_i$, body frame (N·m).
    pub torques: [Vec3; N],
    /// Rotor thrusts $f_1..f_4$ per quadrotor (N).
    pub rotors: [[Real; 4]; N],
}

/// A small integer for an allocation status (0 optimal, 1 best effort, 2 max iterations, 3 error).
pub fn status_code(s: AllocationStatus) -> Real {
    match s {
        AllocationStatus::Optimal => 0.0,
        AllocationStatus::BestEffort => 1.0,
        AllocationStatus::MaxIterations => 2.0,
        AllocationStatus::Error => 3.0,
    }
}

impl<const N: usize> Commands<N> {
    /// Writes the output row (layout: [`output_len`]) into `out`; values past `out`'s end are
    /// dropped. Returns the number written.
    pub fn write_row(&self, out: &mut [Real]) -> usize {
        let mut n = 0;
        let mut push = |v: Real| {
            if let Some(slot) = out.get_mut(n) {
                *slot = v;
                n += 1;
            }
        };
        for v in self.wrench.force.iter().chain(self.wrench.moment.iter()) {
            push(*v);
        }
        push(status_code(self.status));
        push(Real::from(self.iterations));
        for g in &self.gammas {
            g.iter().for_each(|v| push(*v));
        }
        for i in 0..N {
            push(self.thrusts[i]);
            self.torques[i].iter().for_each(|v| push(*v));
            self.rotors[i].iter().for_each(|v| push(*v));
        }
        n
    }
}

/// Why a tick could not be set up.
#[derive(Clone, Copy, Debug)]
pub enum SetupError {
    /// The model parameters were rejected.
    Model(smqt_core::ModelError),
    /// The allocator's settings were rejected.
    Allocator(smqt_core::alloc::AllocatorConfigError),
    /// The controller's gains were rejected.
    Controller(smqt_core::control::ConfigError),
    /// A quadrotor's attitude parameters were rejected.
    Attitude(smqt_core::attitude::AttitudeParamError),
    /// A quadrotor's mixer parameters were rejected.
    Mixer(smqt_core::mixer::MixerError),
    /// The model has fewer quadrotors than `N`.
    QuadCount,
    /// The robust layer's settings were rejected (or its horizon does not fit the history).
    Robust(smqt_core::robust::RobustError),
}

/// The attitude half for `N` quadrotors: per quadrotor the thrust-direction parameters and the
/// mixer, and the yaw policy.
pub struct QuadChain<const N: usize> {
    attitude: [AttitudeParams; N],
    mixers: [Mixer; N],
    yaw: YawPolicy,
}

impl<const N: usize> QuadChain<N> {
    /// Attitude parameters and mixers of the quadrotors of `model`.
    pub fn new(
        model: &SmqtModel<N>,
        gains: AttitudeGains,
        yaw: YawPolicy,
    ) -> Result<Self, SetupError> {
        let quads = &model.params().quadrotors;
        let q0 = quads.first().ok_or(SetupError::QuadCount)?;
        let p0 = AttitudeParams::for_quadrotor(q0, gains).map_err(SetupError::Attitude)?;
        let m0 = Mixer::new(q0).map_err(SetupError::Mixer)?;
        let mut attitude = [p0; N];
        let mut mixers = [m0; N];
        // (a range, not `enumerate`: its counter would carry an overflow check)
        for i in 0..N {
            let q = &quads[i];
            attitude[i] = AttitudeParams::for_quadrotor(q, gains).map_err(SetupError::Attitude)?;
            mixers[i] = Mixer::new(q).map_err(SetupError::Mixer)?;
        }
        Ok(Self {
            attitude,
            mixers,
            yaw,
        })
    }

    /// The commands of the allocation `allocation` of `wrench`: N × (thrust-direction control
    /// for the tool attitude `tool_attitude` → mixer), written straight into the command row's
    /// arrays (`smqt_core::stack::AttitudeStack::tick` makes the same two calls per quadrotor but
    /// returns each one's whole output, which costs copies the firmware does not need).
    // A range, not `enumerate`: its counter would carry an overflow check (a panic path).
    #[allow(clippy::needless_range_loop)]
    pub fn run(
        &self,
        wrench: Wrench,
        allocation: &Allocation<N>,
        tool_attitude: &Rot3,
        quads: &[QuadAttitudeState; N],
    ) -> Commands<N> {
        let mut out = Commands {
            wrench,
            status: allocation.status,
            iterations: allocation.iterations,
            gammas: allocation.gammas,
            thrusts: [0.0; N],
            torques: [Vec3::zeros(); N],
            rotors: [[0.0; 4]; N],
        };
        for i in 0..N {
            let command = ThrustCommand::new(allocation.gammas[i], *tool_attitude, self.yaw);
            let att = thrust_direction_control(&self.attitude[i], &command, &quads[i]);
            let mix = self.mixers[i].mix(&ThrustTorque {
                thrust: att.thrust,
                torque: att.torque,
            });
            out.thrusts[i] = att.thrust;
            out.torques[i] = att.torque;
            out.rotors[i] = mix.rotor_thrusts;
        }
        out
    }
}

/// The whole on-board chain for `N` quadrotors: controller, allocator, and the attitude half.
pub struct Tick<const N: usize, C, A> {
    controller: C,
    allocator: A,
    quads: QuadChain<N>,
}

impl<const N: usize, C: ToolController<N>, A: Allocate<N>> Tick<N, C, A> {
    /// Builds the chain; attitude parameters and mixers come from the controller's model.
    pub fn new(
        controller: C,
        allocator: A,
        gains: AttitudeGains,
        yaw: YawPolicy,
    ) -> Result<Self, SetupError> {
        let quads = QuadChain::new(controller.model(), gains, yaw)?;
        Ok(Self {
            controller,
            allocator,
            quads,
        })
    }

    /// One tick: controller → allocator → N × (thrust-direction control → mixer).
    pub fn run(&mut self, input: &TickInput<N>) -> Commands<N> {
        let (wrench, allocation) =
            match self.controller.update(&input.state, &input.reference, None) {
                Ok((wrench, _diagnostics)) => (wrench, self.allocator.allocate(&wrench)),
                Err(_) => {
                    let nan = Wrench::new(Vec3::repeat(Real::NAN), Vec3::repeat(Real::NAN));
                    let mut a = self.allocator.allocate(&nan);
                    a.status = AllocationStatus::Error;
                    (Wrench::zero(), a)
                }
            };
        self.quads
            .run(wrench, &allocation, &input.state.attitude, &input.quads)
    }
}

/// The S3QT tick: Theorem 2, real-time SOCP, 3 quadrotors.
pub type S3qtTick = Tick<3, S3qtController<3>, RealtimeAllocator<3>>;
/// The S2QT tick: Theorem 1 (with its roll damping), closed-form allocation, 2 quadrotors.
pub type S2qtTick = Tick<2, S2qtController, ClosedFormAllocator>;

/// Tool-law gains from `[k_e, k_y, k_x, k_omega, k_r]`.
pub fn gains_of(g: &[Real; 5]) -> Gains {
    Gains {
        k_e: g[0],
        k_y: g[1],
        k_x: g[2],
        k_omega: g[3],
        k_r: g[4],
    }
}

/// What a tick is built from besides the model preset (written by the recorder with the states).
#[derive(Clone, Copy, Debug)]
pub struct TickConfig {
    /// `[k_e, k_y, k_x, k_omega, k_r]` of the tool law.
    pub gains: [Real; 5],
    /// S2QT roll damping $k_\phi$ (N·m·s/rad); `None` for the controller's default (or S3QT).
    pub roll_damping: Option<Real>,
    /// Attitude gains `[k_r, k_omega]`.
    pub attitude_gains: [Real; 2],
    /// Yaw policy: `None` = tool North, `Some(psi)` = world heading (rad).
    pub yaw: Option<Real>,
}

fn yaw_of(c: &TickConfig) -> YawPolicy {
    match c.yaw {
        None => YawPolicy::ToolNorth,
        Some(psi) => YawPolicy::WorldHeading(psi),
    }
}

fn attitude_gains_of(c: &TickConfig) -> AttitudeGains {
    AttitudeGains {
        k_r: c.attitude_gains[0],
        k_omega: c.attitude_gains[1],
    }
}

/// The S3QT tool law and allocator on `ModelParams::s3qt()` with the default allocator settings.
fn s3qt_parts(
    config: &TickConfig,
) -> Result<(S3qtController<3>, RealtimeAllocator<3>), SetupError> {
    let model = SmqtModel::new(ModelParams::<3>::s3qt()).map_err(SetupError::Model)?;
    let controller =
        S3qtController::new(model, gains_of(&config.gains)).map_err(SetupError::Controller)?;
    let allocator = RealtimeAllocator::new(&model, AllocatorConfig::default())
        .map_err(SetupError::Allocator)?;
    Ok((controller, allocator))
}

/// The S2QT tool law (with the configured roll damping) and closed-form allocator on
/// `ModelParams::s2qt_ideal()` with the default allocator settings.
fn s2qt_parts(config: &TickConfig) -> Result<(S2qtController, ClosedFormAllocator), SetupError> {
    let model = SmqtModel::new(ModelParams::<2>::s2qt_ideal()).map_err(SetupError::Model)?;
    let mut controller =
        S2qtController::new(model, gains_of(&config.gains)).map_err(SetupError::Controller)?;
    if let Some(k) = config.roll_damping {
        controller = controller
            .with_roll_damping(k)
            .map_err(SetupError::Controller)?;
    }
    let allocator = ClosedFormAllocator::new(model, &AllocatorConfig::default())
        .map_err(SetupError::Allocator)?;
    Ok((controller, allocator))
}

/// The S3QT tick on `ModelParams::s3qt()` with the default allocator settings.
pub fn s3qt_tick(config: &TickConfig) -> Result<S3qtTick, SetupError> {
    let (controller, allocator) = s3qt_parts(config)?;
    Tick::new(
        controller,
        allocator,
        attitude_gains_of(config),
        yaw_of(config),
    )
}

/// The S2QT tick on `ModelParams::s2qt_ideal()` with the default allocator settings.
pub fn s2qt_tick(config: &TickConfig) -> Result<S2qtTick, SetupError> {
    let (controller, allocator) = s2qt_parts(config)?;
    Tick::new(
        controller,
        allocator,
        attitude_gains_of(config),
        yaw_of(config),
    )
}

/// The measurement's age $\ell$ the robust ticks are given (s): the latency at which the paper's
/// law leaves the Fig. 5 rectangle's 5 m bound and the robust layer holds 1.47 mm
/// (docs/ROBUST.md, "Results").
pub const ROBUST_LATENCY: Real = 0.030;

/// The robust layer of the robust ticks: prediction over the latency (no actuation delay, as in
/// simulation; the default `max_step`, 50 ms: one RK4 step) and the observer at $K_o$ = 5 1/s, the gains of
/// docs/ROBUST.md's "predict + K_o 5" rows, with the default clipping (20 N, 5 N·m).
pub fn robust_config() -> RobustConfig {
    RobustConfig {
        predict: true,
        observer_gain: 5.0,
        ..RobustConfig::default()
    }
}

/// Values a robust tick appends to its command row: the horizon $h$ (s), the predicted state the
/// law was given ($x_0$ world m, $\dot x_0$ world m/s, $\omega_0$ tool rad/s), the estimate
/// $\hat F_e$ (force world N, torque tool N·m) and its compensated (clipped) part.
pub const ROBUST_EXTRA: usize = 1 + 9 + 6 + 6;

/// What one robust tick commands: the commands and what the robust layer made of the measurement.
#[derive(Clone, Copy, Debug)]
pub struct RobustCommands<const N: usize> {
    /// The commands, as for the paper's law.
    pub commands: Commands<N>,
    /// The robust layer's prediction and estimate.
    pub robust: RobustOutput,
}

impl<const N: usize> RobustCommands<N> {
    /// Writes the command row ([`Commands::write_row`]) and then the [`ROBUST_EXTRA`] values;
    /// values past `out`'s end are dropped. Returns the number written.
    pub fn write_row(&self, out: &mut [Real]) -> usize {
        let mut n = self.commands.write_row(out);
        let r = &self.robust;
        let p = &r.predicted;
        let extra = core::iter::once(r.horizon)
            .chain(p.position.iter().copied())
            .chain(p.velocity.iter().copied())
            .chain(p.omega.iter().copied())
            .chain(r.estimate.force_world.iter().copied())
            .chain(r.estimate.torque_tool.iter().copied())
            .chain(r.compensated.force_world.iter().copied())
            .chain(r.compensated.torque_tool.iter().copied());
        for v in extra {
            if let Some(slot) = out.get_mut(n) {
                *slot = v;
                n += 1;
            }
        }
        n
    }
}

/// The on-board chain with the robust layer (module doc): smqt-core's [`ToolStack`] with a
/// [`Robust`] layer, and the attitude half, on the recording's timeline.
pub struct RobustTick<const N: usize, C, A> {
    tool: ToolStack<N, C, A>,
    quads: QuadChain<N>,
    /// $\Delta$: time between two rows (s).
    spacing: Real,
    /// $\ell$: the measurement's age (s).
    latency: Real,
}

impl<const N: usize, C: ToolController<N>, A: Allocate<N>> RobustTick<N, C, A> {
    /// Builds the chain for rows `spacing` s apart, measured `latency` s before their tick: the
    /// layer's settings are checked against that timeline (`RobustConfig::validate_horizon`:
    /// one command recorded per row, $K_o\Delta < 1$, the horizon within the history).
    pub fn new(
        controller: C,
        allocator: A,
        gains: AttitudeGains,
        yaw: YawPolicy,
        robust: RobustConfig,
        spacing: Real,
        latency: Real,
    ) -> Result<Self, SetupError> {
        robust
            .validate_horizon(latency, spacing, spacing)
            .map_err(SetupError::Robust)?;
        let layer = Robust::new(robust).map_err(SetupError::Robust)?;
        let quads = QuadChain::new(controller.model(), gains, yaw)?;
        Ok(Self {
            tool: ToolStack::new(controller, allocator).with_robust(layer),
            quads,
            spacing,
            latency,
        })
    }

    /// The tick of row `k` (at $t_k = k\Delta$, measured at $t_k - \ell$; module doc): the tool
    /// half with the robust layer (`ToolStack::tick_measured`), then thrust-direction control
    /// and mixing for the predicted tool attitude, as the simulation's attitude loop does.
    pub fn run(&mut self, k: u32, input: &TickInput<N>) -> RobustCommands<N> {
        let now = Real::from(k) * self.spacing;
        let measurement = Measurement {
            state: input.state,
            time: now - self.latency,
            tip_force_world: None,
        };
        let tick = self
            .tool
            .tick_measured(now, &measurement, &input.reference, false);
        // a tool stack with a robust layer always reports it; without one the law would have
        // run on the measurement itself
        let robust = tick.robust.unwrap_or(RobustOutput {
            predicted: input.state,
            horizon: 0.0,
            estimate: ExternalWrench::zero(),
            compensated: ExternalWrench::zero(),
            unactuated_estimate: 0.0,
        });
        let commands = self.quads.run(
            tick.wrench,
            &tick.allocation,
            &robust.predicted.attitude,
            &input.quads,
        );
        RobustCommands { commands, robust }
    }
}

/// The robust S3QT tick: [`S3qtTick`]'s chain with the robust layer.
pub type RobustS3qtTick = RobustTick<3, S3qtController<3>, RealtimeAllocator<3>>;
/// The robust S2QT tick: [`S2qtTick`]'s chain with the robust layer.
pub type RobustS2qtTick = RobustTick<2, S2qtController, ClosedFormAllocator>;

/// The robust S3QT tick on `ModelParams::s3qt()`, rows `spacing` s apart ([`robust_config`],
/// [`ROBUST_LATENCY`]).
pub fn robust_s3qt_tick(config: &TickConfig, spacing: Real) -> Result<RobustS3qtTick, SetupError> {
    let (controller, allocator) = s3qt_parts(config)?;
    RobustTick::new(
        controller,
        allocator,
        attitude_gains_of(config),
        yaw_of(config),
        robust_config(),
        spacing,
        ROBUST_LATENCY,
    )
}

/// The robust S2QT tick on `ModelParams::s2qt_ideal()`, rows `spacing` s apart.
pub fn robust_s2qt_tick(config: &TickConfig, spacing: Real) -> Result<RobustS2qtTick, SetupError> {
    let (controller, allocator) = s2qt_parts(config)?;
    RobustTick::new(
        controller,
        allocator,
        attitude_gains_of(config),
        yaw_of(config),
        robust_config(),
        spacing,
        ROBUST_LATENCY,
    )
}
