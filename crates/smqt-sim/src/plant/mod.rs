//! Plants: the physics engines behind one interface, [`Plant`].
//!
//! - [`rapier::RapierPlant`]: rapier3d (f64) multibody — the tool and N quadrotor rigid bodies joined
//!   by reduced-coordinate spherical joints at the quadrotors' centres of mass; joint cones enforced
//!   by a stiff one-sided torque; optional tip contact with a rigid surface; wind drag.
//! - [`reduced::ReducedPlant`]: the reduced model of the paper, eq. (4) for the tool and eq. (5) for
//!   each quadrotor's attitude, integrated with RK4; cones checked (swing recorded), not enforced.
//!
//! Both engines share the actuator model ([`crate::actuator`]): 4 rotors per quadrotor with
//! first-order motor dynamics and thrust saturation, driven by rotor thrust *commands*.
//!
//! ## Conventions (this module and its children)
//! SI units. World {O}: North-East-Down, gravity $+g e_3$. Tool frame {T}: N-E-D at the tool's
//! centre of mass. Quadrotor bodies: forward-right-down, origin at the centre of mass = the joint
//! point $x_i = x_0 + R_0 r_i$ (eq. 2). Rotations are body→world ($R_0$, $R_i$); angular
//! velocities are in the body's own frame ($\omega_0$, $\omega_i$). The rotors' force on quadrotor
//! $i$ is $-\lambda_i R_i e_3$ at its centre of mass; $\Gamma_i = \lambda_i R_0^\top R_i e_3$.
//!
//! ## Swing angle
//! Joint $i$'s swing is the angle between the thrust direction seen from the tool,
//! $R_0^\top R_i e_3$, and the cone axis $p_i$ (rad, in [0, π]); the joint limit (1) is swing ≤ φᵢ.
//! Twist about the joint (the quadrotor's yaw relative to the tool) is free.
// Indexing several per-quadrotor arrays by one index reads clearer than zipped iterators.
#![allow(clippy::needless_range_loop)]

pub mod drag;
pub mod rapier;
pub mod reduced;

use smqt_core::dynamics::ToolState;
use smqt_core::model::ModelError;
use smqt_core::{Real, Rot3, SmqtModel, Vec3};

pub use drag::{drag_force, DragCoefficients};

/// Rotor values of all quadrotors: `[quadrotor][rotor]`, rotor numbering of [`crate::actuator`] (N).
pub type RotorArray<const N: usize> = [[Real; 4]; N];

/// Which physics engine.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum PlantKind {
    /// rapier3d multibody ([`rapier::RapierPlant`]).
    #[default]
    Rapier,
    /// Reduced model, eqs. (4) + (5), RK4 ([`reduced::ReducedPlant`]).
    Reduced,
}

/// Why a plant refused an input or stopped. Never a panic.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A rotor thrust command is NaN or infinite (the command is not applied).
    #[error("rotor command of quadrotor {quad}, rotor {rotor} is not finite ({value})")]
    NonFiniteCommand {
        /// quadrotor index
        quad: usize,
        /// rotor index (0..4)
        rotor: usize,
        /// the offending value (N)
        value: Real,
    },
    /// A disturbance input is NaN or infinite (the input is not applied).
    #[error("disturbance input `{field}` is not finite")]
    NonFiniteInput {
        /// `tip_force_world` or `wind_world`
        field: &'static str,
    },
    /// `dt` must be finite and > 0.
    #[error("step size dt must be finite and > 0 s (got {})", smqt_core::shown::Num(*.0))]
    InvalidStep(Real),
    /// The state became NaN/infinite or left the runaway bounds ([`RunawayLimits`]).
    #[error("simulation diverged at t = {} s: {what}", smqt_core::shown::Num(*.time))]
    Diverged {
        /// simulated time of the failed step (s)
        time: Real,
        /// which quantity (e.g. "tool position", "quadrotor 1 angular velocity")
        what: String,
    },
    /// An invalid plant configuration; names the field.
    #[error("{field}: {reason}")]
    InvalidConfig {
        /// the configuration field, e.g. `contact.normal`
        field: &'static str,
        /// what is wrong
        reason: String,
    },
    /// The model is invalid.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// Translational and rotational state of one quadrotor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuadrotorState {
    /// $x_i$: centre of mass = joint point, world frame (m).
    pub position: Vec3,
    /// $\dot x_i$: world frame (m/s).
    pub velocity: Vec3,
    /// $R_i$: body (FRD) → world.
    pub attitude: Rot3,
    /// $\omega_i$: body frame (rad/s).
    pub omega: Vec3,
}

/// The full state of a plant at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantState<const N: usize> {
    /// Simulated time (s).
    pub time: Real,
    /// The tool: $x_0, \dot x_0$ (world), $R_0$, $\omega_0$ (tool frame).
    pub tool: ToolState,
    /// The quadrotors.
    pub quadrotors: [QuadrotorState; N],
    /// Swing of each joint: the angle of $R_0^\top R_i e_3$ from $p_i$ (rad).
    pub swing: [Real; N],
}

/// Disturbance inputs held from one [`Plant::step`] to the next (set them before each step).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct DisturbanceInput {
    /// Force applied at the tool tip $y = x_0 + R_0 d$, world frame (N).
    pub tip_force_world: Vec3,
    /// Wind (air) velocity, world frame (m/s); acts as drag on the quadrotors and the tool.
    pub wind_world: Vec3,
}

/// A rigid surface the tool tip can push on (rapier only): a half-space, world frame.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ContactSurface {
    /// A point on the surface, world frame (m).
    pub point: Vec3,
    /// Outward normal (pointing into the free side, where the tool is), world frame; normalised.
    pub normal: Vec3,
    /// Coulomb friction coefficient (–).
    pub friction: Real,
    /// Radius of the ball collider at the tool tip $d$ (m).
    pub tip_radius: Real,
}

/// The one-sided spring-damper that enforces each joint cone in [`rapier::RapierPlant`].
///
/// Beyond φᵢ the torque on the quadrotor is $-(k\,(\theta-\phi) + c\,\dot\theta)\,\hat n$ (clamped to be
/// restoring), equal and opposite on the tool, with $\hat n$ the unit axis of increasing swing,
/// $k = J\omega_n^2$, $c = 2\zeta J\omega_n$ and $J$ the quadrotor's inertia about its swing axes
/// (body x-y plane, the smaller principal value).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConeLimitParams {
    /// Natural frequency of the limit spring, $\omega_n/2\pi$ (Hz). Keep $\omega_n\,dt \lesssim 0.5$.
    pub frequency_hz: Real,
    /// Damping ratio ζ (–).
    pub damping_ratio: Real,
}

impl Default for ConeLimitParams {
    fn default() -> Self {
        Self {
            frequency_hz: 60.0,
            damping_ratio: 1.0,
        }
    }
}

/// Bounds beyond which a step fails with [`SimError::Diverged`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunawayLimits {
    /// Largest |position| of any body (m).
    pub max_position: Real,
    /// Largest |velocity| of any body (m/s).
    pub max_speed: Real,
    /// Largest |angular velocity| of any body (rad/s).
    pub max_angular_rate: Real,
}

impl Default for RunawayLimits {
    fn default() -> Self {
        Self {
            max_position: 1.0e4,
            max_speed: 1.0e3,
            max_angular_rate: 1.0e3,
        }
    }
}

/// Plant options beyond the model.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct PlantConfig {
    /// Wind drag on the quadrotors and the tool.
    pub drag: DragCoefficients,
    /// Optional tip contact surface (rapier only; the reduced plant rejects it).
    pub contact: Option<ContactSurface>,
    /// Cone enforcement (rapier only).
    pub cone_limit: ConeLimitParams,
    /// Divergence bounds.
    pub limits: RunawayLimits,
}

/// Initial condition of a plant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantInit<const N: usize> {
    /// The tool's state (the quadrotors' positions and velocities follow from eq. 2).
    pub tool: ToolState,
    /// $R_i$ (body → world).
    pub quad_attitudes: [Rot3; N],
    /// $\omega_i$ (body frame, rad/s).
    pub quad_omegas: [Vec3; N],
    /// Initial actual rotor thrusts, also the initial commands (N).
    pub rotor_thrusts: RotorArray<N>,
}

impl<const N: usize> PlantInit<N> {
    /// Hover at rest: the tool at `tool` (its velocities are used as given), each quadrotor's frame
    /// aligned with the tool frame ($R_i = R_0$, $\omega_i = \omega_0$), and the minimum-norm rotor
    /// thrusts that balance gravity (force and moment) when $R_0 e_3 = e_3$ (level tool, any yaw):
    /// $\sum_i\lambda_i = m g$, $\sum_i \lambda_i (r_{i,x}, r_{i,y}) = g \sum_i m_i (r_{i,x}, r_{i,y})$,
    /// each $\lambda_i$ split equally over its 4 rotors.
    pub fn hover(model: &SmqtModel<N>, tool: ToolState) -> Self {
        let lambda = hover_thrusts(model);
        let mut rotor_thrusts = [[0.0; 4]; N];
        for (r, l) in rotor_thrusts.iter_mut().zip(lambda.iter()) {
            *r = [l / 4.0; 4];
        }
        Self {
            tool,
            quad_attitudes: [tool.attitude; N],
            quad_omegas: [tool.omega; N],
            rotor_thrusts,
        }
    }
}

/// Minimum-norm total thrusts λᵢ (N) that hold a level model in equilibrium (see [`PlantInit::hover`]).
pub fn hover_thrusts<const N: usize>(model: &SmqtModel<N>) -> [Real; N] {
    let g = model.gravity();
    let p = model.params();
    let mut a = nalgebra::DMatrix::<Real>::zeros(3, N);
    let mut b = nalgebra::DVector::<Real>::zeros(3);
    b[0] = model.mass_total() * g;
    for i in 0..N {
        let r = p.attachments[i].r;
        let m = p.quadrotors[i].mass;
        a[(0, i)] = 1.0;
        a[(1, i)] = r.x;
        a[(2, i)] = r.y;
        b[1] += g * m * r.x;
        b[2] += g * m * r.y;
    }
    let lambda = a
        .svd(true, true)
        .solve(&b, 1e-12)
        .unwrap_or_else(|_| nalgebra::DVector::from_element(N, b[0] / N as Real));
    let mut out = [0.0; N];
    for (o, l) in out.iter_mut().zip(lambda.iter()) {
        *o = *l;
    }
    out
}

/// Swing of a joint: the angle (rad) between $R_0^\top R_i e_3$ and the cone axis $p$ (tool frame).
pub fn swing_angle(tool_attitude: &Rot3, quad_attitude: &Rot3, p: &Vec3) -> Real {
    let b = tool_attitude.inverse() * (quad_attitude * Vec3::z());
    smqt_core::so3::angle_between_vectors(&b, p)
}

/// One excursion of a joint beyond its cone half-angle φᵢ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Excursion {
    /// Joint (quadrotor) index.
    pub joint: usize,
    /// Time of the first step that ended beyond φᵢ (s).
    pub start: Real,
    /// Time of the first step that ended back inside, `None` while still outside (s).
    pub end: Option<Real>,
    /// Largest swing − φᵢ during the excursion (rad, > 0).
    pub peak_overshoot: Real,
}

/// Joint-limit bookkeeping, updated after every step (end-of-step swings).
#[derive(Clone, Debug, PartialEq)]
pub struct JointLimitLog<const N: usize> {
    /// Largest swing seen per joint (rad).
    pub max_swing: [Real; N],
    /// Largest swing − φᵢ seen per joint (rad); negative if never outside.
    pub max_overshoot: [Real; N],
    /// Total time spent beyond φᵢ per joint (s), counted in whole steps.
    pub time_outside: [Real; N],
    /// Every excursion beyond φᵢ, in order of start.
    pub excursions: Vec<Excursion>,
    open: [Option<usize>; N],
}

impl<const N: usize> Default for JointLimitLog<N> {
    fn default() -> Self {
        Self {
            max_swing: [0.0; N],
            max_overshoot: [Real::NEG_INFINITY; N],
            time_outside: [0.0; N],
            excursions: Vec::new(),
            open: [None; N],
        }
    }
}

impl<const N: usize> JointLimitLog<N> {
    /// Records the swings at the end of a step of length `dt` ending at `time`.
    pub fn record(&mut self, time: Real, dt: Real, swing: &[Real; N], model: &SmqtModel<N>) {
        for i in 0..N {
            let over = swing[i] - model.cones()[i].half_angle;
            self.max_swing[i] = self.max_swing[i].max(swing[i]);
            self.max_overshoot[i] = self.max_overshoot[i].max(over);
            match (over > 0.0, self.open[i]) {
                (true, Some(k)) => {
                    let e = &mut self.excursions[k];
                    e.peak_overshoot = e.peak_overshoot.max(over);
                    self.time_outside[i] += dt;
                }
                (true, None) => {
                    self.open[i] = Some(self.excursions.len());
                    self.excursions.push(Excursion {
                        joint: i,
                        start: time,
                        end: None,
                        peak_overshoot: over,
                    });
                    self.time_outside[i] += dt;
                }
                (false, Some(k)) => {
                    self.excursions[k].end = Some(time);
                    self.open[i] = None;
                }
                (false, None) => {}
            }
        }
    }
    /// True while joint `i` is beyond its cone.
    pub fn is_outside(&self, i: usize) -> bool {
        self.open.get(i).is_some_and(|o| o.is_some())
    }
}

/// A physics engine for an SmQT system with `N` quadrotors. Object safe (`Box<dyn Plant<N>>`).
///
/// Protocol per physics step: [`set_rotor_commands`](Plant::set_rotor_commands) and
/// [`set_disturbance`](Plant::set_disturbance) (both are held until changed), then
/// [`step`](Plant::step). Both setters reject non-finite values without applying them.
pub trait Plant<const N: usize> {
    /// Which engine this is.
    fn kind(&self) -> PlantKind;
    /// The model simulated.
    fn model(&self) -> &SmqtModel<N>;
    /// Simulated time (s), starting at 0.
    fn time(&self) -> Real;
    /// The current state (tool, quadrotors, swing angles).
    fn state(&self) -> PlantState<N>;
    /// Rotor thrust commands (N), `[quadrotor][rotor]`; saturated to [0, rotor_thrust_max] by the
    /// actuator. A NaN/inf entry → [`SimError::NonFiniteCommand`] and nothing is applied.
    fn set_rotor_commands(&mut self, commands: &RotorArray<N>) -> Result<(), SimError>;
    /// Disturbance inputs for the following steps. Non-finite → [`SimError::NonFiniteInput`].
    fn set_disturbance(&mut self, input: &DisturbanceInput) -> Result<(), SimError>;
    /// Advances by `dt` (s). A NaN or runaway state → [`SimError::Diverged`] (the plant should
    /// then be discarded).
    fn step(&mut self, dt: Real) -> Result<(), SimError>;
    /// Actual rotor thrusts (N) after the motor dynamics, `[quadrotor][rotor]`.
    fn rotor_thrusts(&self) -> RotorArray<N>;
    /// Normal contact force on the tool tip from the surface, world frame (N), if in contact
    /// (friction acts but is not included; always `None` for the reduced plant).
    fn tip_contact_force(&self) -> Option<Vec3>;
    /// Joint-limit bookkeeping (max swing, every excursion beyond φᵢ).
    fn joint_limits(&self) -> &JointLimitLog<N>;

    /// Thrust vectors $\Gamma_i = \lambda_i R_0^\top R_i e_3$ (tool frame, N) from the actual rotor
    /// thrusts and the current attitudes.
    fn gammas(&self) -> [smqt_core::Vec3; N] {
        let s = self.state();
        let f = self.rotor_thrusts();
        let mut out = [Vec3::zeros(); N];
        for i in 0..N {
            let lambda: Real = f[i].iter().sum();
            out[i] = thrust_in_tool(&s.tool.attitude, &s.quadrotors[i].attitude, lambda);
        }
        out
    }
}

/// A quadrotor's thrust vector in the tool frame, $\Gamma_i = \lambda_i R_0^\top R_i e_3$ (N), from
/// the tool's and the quadrotor's attitudes and its collective thrust $\lambda_i$ (N).
pub fn thrust_in_tool(tool_attitude: &Rot3, quad_attitude: &Rot3, lambda: Real) -> Vec3 {
    tool_attitude.inverse() * (quad_attitude * Vec3::z()) * lambda
}

/// Builds a plant of the given kind.
pub fn build<const N: usize>(
    kind: PlantKind,
    model: SmqtModel<N>,
    config: &PlantConfig,
    init: &PlantInit<N>,
) -> Result<Box<dyn Plant<N>>, SimError> {
    Ok(match kind {
        PlantKind::Rapier => Box::new(rapier::RapierPlant::new(model, config, init)?),
        PlantKind::Reduced => Box::new(reduced::ReducedPlant::new(model, config, init)?),
    })
}

/// Checks a state against the runaway limits; `Err(what)` names the offending quantity.
pub(crate) fn check_state<const N: usize>(
    s: &PlantState<N>,
    limits: &RunawayLimits,
) -> Result<(), String> {
    let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
    // `None` is the tool, `Some(i)` quadrotor i; the message is formatted only on failure.
    let check = |body: Option<usize>, p: &Vec3, v: &Vec3, w: &Vec3, r: &Rot3| {
        let what = if !finite(p) || p.norm() > limits.max_position {
            "position"
        } else if !finite(v) || v.norm() > limits.max_speed {
            "velocity"
        } else if !finite(w) || w.norm() > limits.max_angular_rate {
            "angular velocity"
        } else if !r.matrix().iter().all(|x| x.is_finite()) {
            "attitude"
        } else {
            return Ok(());
        };
        Err(match body {
            None => format!("tool {what}"),
            Some(i) => format!("quadrotor {i} {what}"),
        })
    };
    let t = &s.tool;
    check(None, &t.position, &t.velocity, &t.omega, &t.attitude)?;
    for (i, q) in s.quadrotors.iter().enumerate() {
        check(Some(i), &q.position, &q.velocity, &q.omega, &q.attitude)?;
    }
    Ok(())
}

/// Rejects non-finite commands.
pub(crate) fn check_commands<const N: usize>(c: &RotorArray<N>) -> Result<(), SimError> {
    for (quad, row) in c.iter().enumerate() {
        for (rotor, &value) in row.iter().enumerate() {
            if !value.is_finite() {
                return Err(SimError::NonFiniteCommand { quad, rotor, value });
            }
        }
    }
    Ok(())
}

/// [`Plant::set_rotor_commands`] of every plant: rejects non-finite commands, then hands quadrotor
/// `i`'s four rotor commands (N) to its rotors (motor lag from the model's `quadrotors[i]`).
pub(crate) fn command_rotors<const N: usize>(
    rotors: &mut [crate::actuator::Rotors; N],
    model: &SmqtModel<N>,
    commands: &RotorArray<N>,
) -> Result<(), SimError> {
    check_commands(commands)?;
    let p = model.params();
    for i in 0..N {
        rotors[i].set_command(&p.quadrotors[i], &commands[i]);
    }
    Ok(())
}

/// Rejects a time step that is not finite and > 0 (s).
pub(crate) fn check_step(dt: Real) -> Result<(), SimError> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(SimError::InvalidStep(dt))
    }
}

/// Rejects non-finite disturbance inputs.
pub(crate) fn check_disturbance(d: &DisturbanceInput) -> Result<(), SimError> {
    if !d.tip_force_world.iter().all(|x| x.is_finite()) {
        return Err(SimError::NonFiniteInput {
            field: "tip_force_world",
        });
    }
    if !d.wind_world.iter().all(|x| x.is_finite()) {
        return Err(SimError::NonFiniteInput {
            field: "wind_world",
        });
    }
    Ok(())
}
