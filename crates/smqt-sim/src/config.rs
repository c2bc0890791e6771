//! The run configuration: everything one closed-loop run needs, typed, validated, built and in
//! SI units (angles in radians) — [`RunConfig`]`<N>` (the tool law as [`ControllerConfig`], the
//! allocator choice, attitude gains, reference, sensors, disturbances, rates, divergence bounds,
//! `[mismatch]`'s true plant model) and [`CompiledScenario`], the `RunConfig` of a scenario's
//! number of quadrotors.
//!
//! This is the layer between the file format and the loop: [`crate::scenario`] parses a file
//! and compiles it into a `RunConfig` ([`crate::scenario::Scenario::compile`]); the tick, the
//! closed loop, the runner, `smqt fly` and the Python bindings read the `RunConfig` and never
//! the scenario. The size rules of the tool laws and allocators are checked in one place,
//! [`check_sizes`].

use std::any::Any;

use serde::{Deserialize, Serialize};
use smqt_core::alloc::AllocatorConfig;
use smqt_core::attitude::{AttitudeGains, YawPolicy};
use smqt_core::control::{
    ConfigError, ControlError, Diagnostics, Gains, S2qtController, S3qtController, ToolController,
    ToolReference,
};
use smqt_core::robust::RobustConfig;
use smqt_core::tip_force_filter::TipForceFilter;
use smqt_core::trajectory::{self, MinJerk, Trajectory};
use smqt_core::{ExternalWrench, ModelError, Real, Rot3, SmqtModel, ToolState, Vec3, Wrench};

use crate::disturbance::Disturbances;
use crate::error::ScenarioError;
use crate::metrics::Criteria;
use crate::plant::{PlantConfig, PlantKind};
use crate::record::{arr3, AttachmentInfo, RunInfo, SurfaceInfo};
use crate::sensor::SensorConfig;

/// Which tool controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Theorem 1 (two quadrotors, pointing objective).
    S2qt,
    /// Theorem 2 (fully actuated, full pose).
    S3qt,
}

impl ControllerKind {
    /// `s2qt` / `s3qt`.
    pub fn as_str(self) -> &'static str {
        match self {
            ControllerKind::S2qt => "s2qt",
            ControllerKind::S3qt => "s3qt",
        }
    }
    /// The controller's default gains (`S2qtController::default_gains`, `S3qtController::default_gains`).
    pub fn default_gains(self) -> Gains {
        match self {
            ControllerKind::S2qt => S2qtController::default_gains(),
            ControllerKind::S3qt => S3qtController::<3>::default_gains(),
        }
    }
}

/// Which allocator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AllocatorKind {
    /// `smqt_core::alloc::realtime::RealtimeAllocator` (dual Newton, no heap). Default.
    #[default]
    Realtime,
    /// `smqt_core::alloc::clarabel::ClarabelAllocator` (interior point, reference).
    Clarabel,
    /// `smqt_core::alloc::closed_form::ClosedFormAllocator` (eqs. 14–16; two quadrotors only).
    ClosedForm,
}

impl AllocatorKind {
    /// `realtime`, `clarabel`, `closed-form`.
    pub fn as_str(self) -> &'static str {
        match self {
            AllocatorKind::Realtime => "realtime",
            AllocatorKind::Clarabel => "clarabel",
            AllocatorKind::ClosedForm => "closed-form",
        }
    }
}

/// The size rules of a run, in one place: the S2QT law (Theorem 1) needs exactly two
/// quadrotors, the S3QT law (Theorem 2) at least three, the closed-form allocator (eqs. 14–16)
/// exactly two. `n` is the model's number of quadrotors; the error names the scenario key.
pub fn check_sizes(
    controller: ControllerKind,
    allocator: AllocatorKind,
    n: usize,
) -> Result<(), ScenarioError> {
    check_controller_size(controller, n)?;
    check_allocator_size(allocator, n)
}

/// The tool law's half of [`check_sizes`].
pub fn check_controller_size(controller: ControllerKind, n: usize) -> Result<(), ScenarioError> {
    match controller {
        ControllerKind::S2qt if n != 2 => Err(ScenarioError::new(
            "controller.kind",
            format!("s2qt needs exactly two quadrotors (the model has {n})"),
        )),
        ControllerKind::S3qt if n < 3 => Err(ScenarioError::new(
            "controller.kind",
            format!("s3qt needs at least three quadrotors (the model has {n})"),
        )),
        _ => Ok(()),
    }
}

/// The allocator's half of [`check_sizes`].
pub fn check_allocator_size(allocator: AllocatorKind, n: usize) -> Result<(), ScenarioError> {
    if allocator == AllocatorKind::ClosedForm && n != 2 {
        return Err(ScenarioError::new(
            "allocator.kind",
            format!("closed-form needs exactly two quadrotors (the model has {n})"),
        ));
    }
    Ok(())
}

/// `model` as the two-quadrotor model when `N` = 2, else the S2QT size error.
pub(crate) fn two_quadrotor_model<const N: usize>(
    model: &SmqtModel<N>,
) -> Result<SmqtModel<2>, ScenarioError> {
    check_controller_size(ControllerKind::S2qt, N)?;
    same_type::<SmqtModel<N>, SmqtModel<2>>(*model)
        .ok_or_else(|| ScenarioError::new("controller.kind", "an S2QT model must be SmqtModel<2>"))
}

/// The plant's true model and where its tool frame sits in the controller's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantModel<const N: usize> {
    /// The true model (tool frame at the true centre of mass).
    pub model: SmqtModel<N>,
    /// $c$: the true centre of mass from the model's, tool frame (m).
    pub com_offset: Vec3,
    /// The true tip from the model's centre of mass, tool frame (m): $d + \delta$.
    pub tip: Vec3,
}

impl<const N: usize> PlantModel<N> {
    /// The plant's tool state (true centre of mass) of a tool state in the controller's frame.
    pub fn plant_tool(&self, s: &ToolState) -> ToolState {
        let c = self.com_offset;
        ToolState {
            position: s.position + s.attitude * c,
            velocity: s.velocity + s.attitude * s.omega.cross(&c),
            ..*s
        }
    }

    /// The controller-frame tool state (the model's centre of mass) of the plant's.
    pub fn model_tool(&self, s: &ToolState) -> ToolState {
        let c = self.com_offset;
        ToolState {
            position: s.position - s.attitude * c,
            velocity: s.velocity - s.attitude * s.omega.cross(&c),
            ..*s
        }
    }
}

/// The tool controller of a run, with its parameters resolved (unset gains from the
/// controller's defaults, the S2QT roll damping from the model when unset).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ControllerConfig {
    /// Theorem 1 (`smqt_core::control::S2qtController`), two quadrotors.
    S2qt {
        /// The gains.
        gains: Gains,
        /// Roll damping $k_\phi$ (N·m·s/rad, ≥ 0).
        roll_damping: Real,
    },
    /// Theorem 2 (`smqt_core::control::S3qtController`), N ≥ 3, fully actuated.
    S3qt {
        /// The gains.
        gains: Gains,
    },
}

impl ControllerConfig {
    /// Which controller.
    pub fn kind(&self) -> ControllerKind {
        match self {
            ControllerConfig::S2qt { .. } => ControllerKind::S2qt,
            ControllerConfig::S3qt { .. } => ControllerKind::S3qt,
        }
    }
    /// Its gains.
    pub fn gains(&self) -> &Gains {
        match self {
            ControllerConfig::S2qt { gains, .. } | ControllerConfig::S3qt { gains } => gains,
        }
    }
}

/// The allocator of a run: which one, and its validated configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AllocatorChoice<const N: usize> {
    /// Which allocator.
    pub kind: AllocatorKind,
    /// Its settings.
    pub config: AllocatorConfig<N>,
}

/// The per-quadrotor thrust-direction controller's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeConfig {
    /// Inertia-normalised gains.
    pub gains: AttitudeGains,
    /// How each quadrotor's heading is chosen.
    pub yaw: YawPolicy,
}

/// Where a run stops as diverged (besides the plant's runaway limits).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DivergenceBounds {
    /// Largest tip error $|y - y_d|$ (m).
    pub max_tip_error: Real,
    /// Largest angle between $R_0 e_3$ and $R_d e_3$ (rad).
    pub max_tilt: Real,
}

/// Loop rates and their ratios in whole physics steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timing {
    /// Physics step rate (Hz).
    pub physics_rate: Real,
    /// Attitude (thrust-direction) control rate (Hz).
    pub attitude_rate: Real,
    /// Tool control (controller + allocator) rate (Hz).
    pub control_rate: Real,
    /// Physics step $\Delta t$ = 1 / `physics_rate` (s).
    pub dt: Real,
    /// Physics steps per tool tick.
    pub control_div: u64,
    /// Physics steps per attitude tick.
    pub attitude_div: u64,
    /// Physics steps of the whole run: round(duration · physics_rate).
    pub total_steps: u64,
    /// One frame is recorded every this many tool ticks (≥ 1).
    pub log_decimation: u64,
}

/// The tool-tip reference of a run: a core trajectory or a sequence of minimum-jerk moves.
#[derive(Clone, Debug, PartialEq)]
pub enum Reference {
    /// A constant pose.
    Hold(trajectory::Hold),
    /// One minimum-jerk move.
    MinJerk(MinJerk),
    /// The rectangle of Fig. 5.
    Rectangle(trajectory::Rectangle),
    /// A circle.
    Circle(trajectory::Circle),
    /// Consecutive minimum-jerk moves, non-overlapping, in time order (the first one also holds
    /// before its start, the last one after its end).
    Sequence(Vec<MinJerk>),
}

impl Trajectory for Reference {
    fn sample(&self, t: Real) -> ToolReference {
        match self {
            Reference::Hold(x) => x.sample(t),
            Reference::MinJerk(x) => x.sample(t),
            Reference::Rectangle(x) => x.sample(t),
            Reference::Circle(x) => x.sample(t),
            Reference::Sequence(moves) => {
                // The last move that has started (or the first one before any starts).
                let k = moves
                    .iter()
                    .rposition(|m| t >= m.t0)
                    .unwrap_or(0)
                    .min(moves.len().saturating_sub(1));
                match moves.get(k) {
                    Some(m) => m.sample(t),
                    None => ToolReference::hold(Vec3::zeros(), Rot3::identity()),
                }
            }
        }
    }
}

/// Everything one closed-loop run of `N` quadrotors needs, validated and in SI units. Built by
/// [`Scenario::compile`] / [`Scenario::compile_n`]; nothing at run time reads the scenario.
#[derive(Clone, Debug)]
pub struct RunConfig<const N: usize> {
    /// Scenario name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// The scenario as TOML (every default filled in), for the log's run info.
    pub scenario_toml: String,
    /// Seed of every random draw.
    pub seed: u64,
    /// Simulated duration (s).
    pub duration: Real,
    /// Physics engine.
    pub engine: PlantKind,
    /// The validated model.
    pub model: SmqtModel<N>,
    /// The tool controller.
    pub controller: ControllerConfig,
    /// Feed the measured tip force forward (the $f_e$ terms of Theorems 1/2).
    pub tip_force_feedforward: bool,
    /// The fed-forward force's low-pass (validated); `None`: the raw measurement.
    pub tip_force_filter: Option<TipForceFilter>,
    /// Latency compensation and disturbance estimation (validated, on); `None`: the paper's law.
    pub robust: Option<RobustConfig>,
    /// The thrust allocator.
    pub allocator: AllocatorChoice<N>,
    /// The thrust-direction controller.
    pub attitude: AttitudeConfig,
    /// The tool-tip reference.
    pub reference: Reference,
    /// The tool's initial state (at rest, offset from the reference at t = 0).
    pub initial_tool: ToolState,
    /// Plant options (drag, contact, cone enforcement, runaway limits).
    pub plant: PlantConfig,
    /// Divergence bounds of the loop.
    pub bounds: DivergenceBounds,
    /// Rates and step counts.
    pub timing: Timing,
    /// Sensor noise, rate and latency.
    pub sensors: SensorConfig,
    /// Tip-force pulses and wind.
    pub disturbances: Disturbances,
    /// Pass criteria (radians), if any.
    pub pass: Option<Criteria>,
    /// The plant's true model when it differs from `model` (`[mismatch]`); `None`: the plant
    /// is built from `model`.
    pub plant_model: Option<PlantModel<N>>,
}

impl<const N: usize> PartialEq for RunConfig<N> {
    /// Equal configurations give the same run; the scenario text (formatting) is not compared.
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
            && self.description == other.description
            && self.seed == other.seed
            && self.duration == other.duration
            && self.engine == other.engine
            && self.model == other.model
            && self.controller == other.controller
            && self.tip_force_feedforward == other.tip_force_feedforward
            && self.tip_force_filter == other.tip_force_filter
            && self.robust == other.robust
            && self.allocator == other.allocator
            && self.attitude == other.attitude
            && self.reference == other.reference
            && self.initial_tool == other.initial_tool
            && self.plant == other.plant
            && self.bounds == other.bounds
            && self.timing == other.timing
            && self.sensors == other.sensors
            && self.disturbances == other.disturbances
            && self.pass == other.pass
            && self.plant_model == other.plant_model
    }
}

/// `value` as a `U` when `T` and `U` are the same type — how size-generic code reaches the
/// two-quadrotor types (`SmqtModel<2>`, `ClosedFormAllocator`) when `N` = 2.
/// Moved through an `Option` on the stack: no allocation.
pub fn same_type<T: 'static, U: 'static>(value: T) -> Option<U> {
    let mut slot = Some(value);
    (&mut slot as &mut dyn Any)
        .downcast_mut::<Option<U>>()
        .and_then(Option::take)
}

/// The tool controller of a run, for any `N` (static dispatch).
#[derive(Clone, Copy, Debug)]
// Built once per run and held by value: boxing the S2QT variant would cost an indirection per tick.
#[allow(clippy::large_enum_variant)]
pub enum ToolLaw<const N: usize> {
    /// Theorem 1, with the model it was built for (the same model as `SmqtModel<N>`, N = 2).
    S2qt(S2qtController, SmqtModel<N>),
    /// Theorem 2.
    S3qt(S3qtController<N>),
}

impl<const N: usize> ToolController<N> for ToolLaw<N> {
    fn model(&self) -> &SmqtModel<N> {
        match self {
            ToolLaw::S2qt(_, m) => m,
            ToolLaw::S3qt(c) => c.model(),
        }
    }
    fn update_compensated(
        &self,
        state: &ToolState,
        reference: &ToolReference,
        tip_force_world: Option<Vec3>,
        estimate: Option<&ExternalWrench>,
    ) -> Result<(Wrench, Diagnostics), ControlError> {
        match self {
            ToolLaw::S2qt(c, _) => {
                c.update_compensated(state, reference, tip_force_world, estimate)
            }
            ToolLaw::S3qt(c) => c.update_compensated(state, reference, tip_force_world, estimate),
        }
    }
}

/// A controller error at `controller.*` (the gains and the roll damping are checked once, by
/// the controllers' constructors).
pub(crate) fn controller_error(e: &ConfigError) -> ScenarioError {
    match e {
        ConfigError::Gain { name, .. } => {
            ScenarioError::from_core(format!("controller.gains.{name}"), e)
        }
        ConfigError::RollDamping(_) => ScenarioError::from_core("controller.roll_damping", e),
        // rank B from the actuation analysis (Prop. 1): the attachments are the cause
        ConfigError::Model(ModelError::NotFullyActuated) => ScenarioError::new(
            "model.attachments",
            "the model is under-actuated (rank B = 5: the attachment points are collinear); \
             the s3qt controller needs three non-collinear attachment points",
        ),
        ConfigError::Model(m) => ScenarioError::from_core("controller.kind", m),
    }
}

impl ControllerConfig {
    /// Builds the controller for `model`.
    pub fn build<const N: usize>(&self, model: &SmqtModel<N>) -> Result<ToolLaw<N>, ScenarioError> {
        match *self {
            ControllerConfig::S2qt {
                gains,
                roll_damping,
            } => {
                let two = two_quadrotor_model(model)?;
                let c = S2qtController::new(two, gains)
                    .and_then(|c| c.with_roll_damping(roll_damping))
                    .map_err(|e| controller_error(&e))?;
                Ok(ToolLaw::S2qt(c, *model))
            }
            ControllerConfig::S3qt { gains } => S3qtController::new(*model, gains)
                .map(ToolLaw::S3qt)
                .map_err(|e| controller_error(&e)),
        }
    }
}

impl<const N: usize> RunConfig<N> {
    /// The tool controller.
    pub fn tool_law(&self) -> Result<ToolLaw<N>, ScenarioError> {
        self.controller.build(&self.model)
    }

    /// The joint-line direction (tool frame) for the S2QT pointing error; $e_1$ without a joint
    /// line.
    pub fn pointing_axis(&self) -> Vec3 {
        self.model
            .actuation()
            .joint_line
            .map(|(_, u)| u)
            .unwrap_or_else(Vec3::x)
    }

    /// The run description for the recorder.
    pub fn run_info(&self) -> RunInfo {
        let model = &self.model;
        let p = model.params();
        let t = &self.timing;
        RunInfo {
            scenario_name: self.name.clone(),
            scenario_toml: self.scenario_toml.clone(),
            quad_count: N,
            engine: match self.engine {
                PlantKind::Rapier => "rapier".into(),
                PlantKind::Reduced => "reduced".into(),
            },
            controller: self.controller.kind().as_str().to_owned(),
            allocator: self.allocator.kind.as_str().into(),
            seed: self.seed,
            duration: self.duration,
            physics_rate: t.physics_rate,
            attitude_rate: t.attitude_rate,
            control_rate: t.control_rate,
            log_decimation: u32::try_from(t.log_decimation).unwrap_or(u32::MAX),
            tip_tool: arr3(&p.tip),
            tool_mass: p.tool.mass,
            attachments: (0..N)
                .map(|i| AttachmentInfo {
                    r_tool: arr3(&p.attachments[i].r),
                    cone_axis_tool: arr3(&model.cones()[i].axis),
                    cone_half_angle: model.cones()[i].half_angle,
                    arm_length: p.quadrotors[i].arm_length,
                    quad_mass: p.quadrotors[i].mass,
                    rotor_thrust_max: p.quadrotors[i].rotor_thrust_max,
                })
                .collect(),
            gravity: p.gravity,
            contact_surface: self.plant.contact.as_ref().map(|c| SurfaceInfo {
                point_world: arr3(&c.point),
                normal_world: arr3(&c.normal),
            }),
        }
    }
}

macro_rules! compiled_scenario {
    ($($n:literal $v:ident),*) => {
        /// A compiled scenario: the [`RunConfig`] of its number of quadrotors.
        #[derive(Clone, Debug, PartialEq)]
        pub enum CompiledScenario {
            $(
                #[doc = concat!("N = ", stringify!($n))]
                $v(Box<RunConfig<$n>>),
            )*
        }

        $(
            impl From<RunConfig<$n>> for CompiledScenario {
                fn from(c: RunConfig<$n>) -> Self {
                    CompiledScenario::$v(Box::new(c))
                }
            }
        )*

        impl CompiledScenario {
            /// Number of quadrotors.
            pub fn quad_count(&self) -> usize {
                match self {
                    $(CompiledScenario::$v(_) => $n,)*
                }
            }
            /// The configuration as a `RunConfig<N>`, when the scenario has `N` quadrotors.
            pub fn get<const N: usize>(&self) -> Option<&RunConfig<N>> {
                match self {
                    $(CompiledScenario::$v(c) => (c.as_ref() as &dyn Any).downcast_ref(),)*
                }
            }
            /// The scenario's name.
            pub fn name(&self) -> &str {
                match self {
                    $(CompiledScenario::$v(c) => &c.name,)*
                }
            }
        }
    };
}

crate::for_each_quad_count!(compiled_scenario);

/// Runs `$body` with `$c` bound to the `&RunConfig<N>` of a [`CompiledScenario`] (and the const
/// `N` in scope as `$N`):
///
/// ```
/// use smqt_sim::scenario::{builtin, RunConfig};
/// fn steps<const N: usize>(c: &RunConfig<N>) -> u64 { c.timing.total_steps }
/// let compiled = builtin("s2qt-gust").unwrap().compile().unwrap();
/// let n = smqt_sim::with_run_config!(&compiled, N, c => steps::<N>(c), else 0);
/// assert_eq!(n, 10_000);
/// ```
#[macro_export]
macro_rules! with_run_config {
    ($compiled:expr, $N:ident, $c:ident => $body:expr, else $other:expr) => {{
        let compiled: &$crate::config::CompiledScenario = $compiled;
        $crate::with_quad_count!(compiled.quad_count(), $N => match compiled.get::<$N>() {
            Some($c) => $body,
            None => $other,
        }, else $other)
    }};
}
