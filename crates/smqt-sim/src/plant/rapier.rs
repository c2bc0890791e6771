//! The rapier3d (f64) multibody plant.
//!
//! One multibody: the tool is the (free-floating) root link; each quadrotor is a child link joined
//! by a reduced-coordinate spherical joint whose anchors are $r_i$ on the tool and the quadrotor's
//! centre of mass on the quadrotor. In reduced coordinates the anchors coincide by construction
//! (up to round-off), so the joints cannot drift. Mass properties are set explicitly from the
//! model (the bodies have no massive colliders); gravity is $+g e_3$ (NED); rigid-body damping and
//! rapier's default multibody joint damping are zeroed; bodies never sleep.
//!
//! ## Forces, re-applied every step (rapier's user forces persist, so they are reset first)
//! - quadrotor $i$: $-\lambda_i R_i e_3$ at its centre of mass and the body torque $R_i\tau_i$ (world),
//!   both from the *mean* rotor thrusts over the step of the exact first-order motor response
//!   ([`crate::actuator::Rotors::mean_over`]), including the rotor drag (yaw) torque;
//! - drag $-(c_{lin} + c_{quad}|v - w|)(v - w)$ on each quadrotor and on the tool (at the centres of
//!   mass), $w$ the wind;
//! - the tip force at $y = x_0 + R_0 d$;
//! - the joint-cone limit torques (below).
//!
//! ## Joint cone (pᵢ, φᵢ)
//! rapier's multibody spherical joint has no cone limit. With $b_i = R_0^\top R_i e_3$ and swing
//! $\theta_i = \angle(b_i, p_i)$, when $\theta_i > \phi_i$ a one-sided spring-damper acts about
//! $\hat n_i = p_i\times b_i/|p_i\times b_i|$ (tool frame, the axis of increasing swing):
//! $T_i = \max(0,\ k_i(\theta_i - \phi_i) + c_i\dot\theta_i)$ with $\dot\theta_i = \hat n_i^\top
//! (R_0^\top R_i\omega_i - \omega_0)$; the torque $-T_i R_0\hat n_i$ acts on the quadrotor and
//! $+T_i R_0\hat n_i$ on the tool (equal and opposite, so momentum is untouched; the joint sits at
//! the quadrotor's centre of mass so no force is needed). $k_i = J\omega_n^2$, $c_i = 2\zeta J\omega_n$
//! with $J$ the quadrotor's inertia about its swing axes ([`ConeLimitParams`]). The torque is evaluated
//! at the start of each step (explicit), so keep $\omega_n\,dt \lesssim 0.5$.
//!
//! ## Integration
//! rapier integrates the multibody with [`RapierPlant::substeps`] (default [`DEFAULT_SUBSTEPS`],
//! [`DEFAULT_CONTACT_SUBSTEPS`] with a contact surface) semi-implicit
//! (symplectic) Euler substeps per step, with an implicit gyroscopic term; it is first order in
//! `dt`, unlike the RK4 of the reduced plant. The applied forces are constant over a step.
//!
//! Two ways of stepping ([`RapierStepping`]) run the same rapier dynamics:
//! - [`RapierStepping::Pipeline`]: rapier's `PhysicsPipeline::step` (broad and narrow phase,
//!   islands, constraint solver). Needed with a contact surface.
//! - [`RapierStepping::Direct`] (the default without contact): the multibody's own step
//!   (`Multibody::smqt_step_free`, added by smqt's rapier patch, `vendor/rapier3d-f64/SMQT-PATCH.md`),
//!   which does for the multibody exactly what the pipeline does when nothing collides, and skips
//!   the rest. `tests/sim_plants.rs` checks that both give the same trajectory to round-off.
//!
//! After each step the link bodies carry the end-of-step velocities (the pipeline alone would
//! leave them at the start-of-step ones; the plant writes them back).
//!
//! ## Contact
//! With [`PlantConfig::contact`], a ball collider of radius `tip_radius` sits at the tip $d$ (zero
//! density: it adds no mass) and a fixed half-space collider models the surface. The reported
//! contact force is the **normal** force on the tip (world, N): the solver's normal impulses of the
//! step divided by `dt` (checked against the momentum balance in `tests/sim_plants.rs`). The
//! friction force acts in the simulation but is not included in the readout (rapier stores only
//! per-substep warm-start friction impulses in an internal basis).

use super::drag::drag_force;
use super::*;
use crate::actuator::{swing_inertia, thrust_and_torque, Rotors};
use ::rapier3d_f64::prelude as rp;
use rp::{
    CCDSolver, ColliderBuilder, ColliderHandle, ColliderSet, DefaultBroadPhase, ImpulseJointSet,
    IntegrationParameters, IslandManager, MassProperties, MultibodyIndex, MultibodyJointSet,
    NarrowPhase, PhysicsPipeline, RigidBodyBuilder, RigidBodyHandle, RigidBodySet, SharedShape,
    SphericalJointBuilder,
};
use smqt_core::shown::Num;
use smqt_core::Mat3;

type DVec3 = rp::Vector;
type DQuat = rp::Rotation;
type DMat3 = rp::Matrix;
type DPose = rp::Pose;

#[inline]
fn to_d(v: &Vec3) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}
#[inline]
fn from_d(v: DVec3) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}
fn mat_to_d(m: &Mat3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
        DVec3::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
        DVec3::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
    )
}
fn rot_to_d(r: &Rot3) -> DQuat {
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(r);
    DQuat::from_xyzw(q.i, q.j, q.k, q.w).normalize()
}
fn rot_from_d(q: &DQuat) -> Rot3 {
    let uq =
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z));
    uq.to_rotation_matrix()
}

/// The default number of substeps per step (`num_solver_iterations`) without a contact surface.
/// One substep keeps the open-loop agreement with the reduced engine well inside its tolerances
/// (`tests/sim_plants.rs`) and costs a quarter of rapier's default 4.
pub const DEFAULT_SUBSTEPS: usize = 1;

/// The default number of substeps per step with a contact surface (rapier's default): the
/// contact solver needs them.
pub const DEFAULT_CONTACT_SUBSTEPS: usize = 4;

/// How a [`RapierPlant`] advances rapier (module documentation, *Integration*).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum RapierStepping {
    /// rapier's `PhysicsPipeline::step`: collision detection, islands and the constraint solver.
    Pipeline,
    /// The multibody's own step (`Multibody::smqt_step_free`): the same dynamics without the
    /// collision pipeline; only without a contact surface.
    Direct,
}

/// The rapier3d multibody plant. See the module documentation.
pub struct RapierPlant<const N: usize> {
    model: SmqtModel<N>,
    config: PlantConfig,
    time: Real,
    gravity: DVec3,
    params: IntegrationParameters,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad_phase: DefaultBroadPhase,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: rp::SoftBodySet,
    ccd: CCDSolver,
    stepping: RapierStepping,
    multibody: MultibodyIndex,
    tool: RigidBodyHandle,
    quads: [RigidBodyHandle; N],
    tip_collider: Option<ColliderHandle>,
    surface_collider: Option<ColliderHandle>,
    rotors: [Rotors; N],
    cone_stiffness: [Real; N],
    cone_damping: [Real; N],
    /// Last cone-limit torque applied to each quadrotor (world, N·m).
    cone_torque: [Vec3; N],
    input: DisturbanceInput,
    /// The state after the last step (read once per step from rapier's bodies).
    state: PlantState<N>,
    contact_force: Option<Vec3>,
    log: JointLimitLog<N>,
}

impl<const N: usize> RapierPlant<N> {
    /// Builds the multibody from `model`, `config` and the initial condition `init`.
    ///
    /// Errors: invalid contact surface (zero/non-finite normal, negative friction or radius),
    /// invalid cone-limit parameters, non-finite initial values.
    pub fn new(
        model: SmqtModel<N>,
        config: &PlantConfig,
        init: &PlantInit<N>,
    ) -> Result<Self, SimError> {
        check_commands(&init.rotor_thrusts)?;
        let cl = &config.cone_limit;
        if !(cl.frequency_hz.is_finite() && cl.frequency_hz > 0.0) {
            return Err(SimError::InvalidConfig {
                field: "cone_limit.frequency_hz",
                reason: format!("must be finite and > 0 (got {})", Num(cl.frequency_hz)),
            });
        }
        if !(cl.damping_ratio.is_finite() && cl.damping_ratio >= 0.0) {
            return Err(SimError::InvalidConfig {
                field: "cone_limit.damping_ratio",
                reason: format!("must be finite and >= 0 (got {})", Num(cl.damping_ratio)),
            });
        }
        let p = *model.params();
        let t0 = init.tool;
        let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
        if !(finite(&t0.position)
            && finite(&t0.velocity)
            && finite(&t0.omega)
            && t0.attitude.matrix().iter().all(|x| x.is_finite())
            && init.quad_omegas.iter().all(finite))
        {
            return Err(SimError::InvalidConfig {
                field: "init",
                reason: "initial state is not finite".into(),
            });
        }

        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut multibody_joints = MultibodyJointSet::new();

        let q0 = rot_to_d(&t0.attitude);
        let omega0_world = t0.attitude * t0.omega;
        let tool_body = RigidBodyBuilder::dynamic()
            .pose(DPose::from_parts(to_d(&t0.position), q0))
            .additional_mass_properties(MassProperties::with_inertia_matrix(
                DVec3::ZERO,
                p.tool.mass,
                mat_to_d(&p.tool.inertia),
            ))
            .linvel(to_d(&t0.velocity))
            .angvel(to_d(&omega0_world))
            .linear_damping(0.0)
            .angular_damping(0.0)
            .can_sleep(false)
            .build();
        let tool = bodies.insert(tool_body);

        let mut quads = [tool; N];
        let mut rotors = [Rotors::new(&p.quadrotors[0], &[0.0; 4]); N];
        let mut cone_stiffness = [0.0; N];
        let mut cone_damping = [0.0; N];
        let wn = 2.0 * core::f64::consts::PI * cl.frequency_hz;
        for i in 0..N {
            let q = &p.quadrotors[i];
            let r = p.attachments[i].r;
            let ri = init.quad_attitudes[i];
            let x_i = t0.position + t0.attitude * r;
            let v_i = t0.velocity + t0.attitude * t0.omega.cross(&r);
            let w_i = ri * init.quad_omegas[i];
            let qi = rot_to_d(&ri);
            let body = RigidBodyBuilder::dynamic()
                .pose(DPose::from_parts(to_d(&x_i), qi))
                .additional_mass_properties(MassProperties::with_inertia_matrix(
                    DVec3::ZERO,
                    q.mass,
                    mat_to_d(&q.inertia),
                ))
                .linvel(to_d(&v_i))
                .angvel(to_d(&w_i))
                .linear_damping(0.0)
                .angular_damping(0.0)
                .can_sleep(false)
                .build();
            quads[i] = bodies.insert(body);
            // At zero joint coordinates frame1 (tool) and frame2 (quadrotor) coincide:
            // R₀·I = Rᵢ·(Rᵢᵀ R₀), so the initial relative attitude is encoded in frame2.
            let joint = SphericalJointBuilder::new()
                .local_frame1(DPose::from_parts(to_d(&r), DQuat::IDENTITY))
                .local_frame2(DPose::from_parts(DVec3::ZERO, qi.inverse() * q0))
                .contacts_enabled(false)
                .build();
            multibody_joints
                .insert(tool, quads[i], joint, true)
                .ok_or_else(|| SimError::InvalidConfig {
                    field: "model",
                    reason: format!("rapier refused the spherical joint of quadrotor {i}"),
                })?;
            rotors[i] = Rotors::new(q, &init.rotor_thrusts[i]);
            let j = swing_inertia(&q.inertia);
            cone_stiffness[i] = j * wn * wn;
            cone_damping[i] = 2.0 * cl.damping_ratio * j * wn;
        }

        // Contact surface and tip ball.
        let (mut tip_collider, mut surface_collider) = (None, None);
        if let Some(c) = &config.contact {
            let nn = c.normal.norm();
            if !(nn.is_finite() && nn > 1e-12) {
                return Err(SimError::InvalidConfig {
                    field: "contact.normal",
                    reason: "must be finite and non-zero".into(),
                });
            }
            if !finite(&c.point) {
                return Err(SimError::InvalidConfig {
                    field: "contact.point",
                    reason: "must be finite".into(),
                });
            }
            if !(c.friction.is_finite() && c.friction >= 0.0) {
                return Err(SimError::InvalidConfig {
                    field: "contact.friction",
                    reason: format!("must be finite and >= 0 (got {})", Num(c.friction)),
                });
            }
            if !(c.tip_radius.is_finite() && c.tip_radius > 0.0) {
                return Err(SimError::InvalidConfig {
                    field: "contact.tip_radius",
                    reason: format!("must be finite and > 0 (got {})", Num(c.tip_radius)),
                });
            }
            let tip = ColliderBuilder::ball(c.tip_radius)
                .translation(to_d(&p.tip))
                .density(0.0)
                .friction(c.friction)
                .restitution(0.0)
                .build();
            tip_collider = Some(colliders.insert_with_parent(tip, tool, &mut bodies));
            let ground = bodies.insert(RigidBodyBuilder::fixed().build());
            let surface = ColliderBuilder::new(SharedShape::halfspace(to_d(&(c.normal / nn))))
                .translation(to_d(&c.point))
                .friction(c.friction)
                .restitution(0.0)
                .build();
            surface_collider = Some(colliders.insert_with_parent(surface, ground, &mut bodies));
        }

        // rapier merges the additional mass properties into the bodies' (local and world) mass
        // properties lazily, in the pipeline's first step; the direct stepping needs them now.
        for h in core::iter::once(tool).chain(quads.iter().copied()) {
            bodies[h].recompute_mass_properties_from_colliders(&colliders);
        }

        // Make the root a free joint now (rapier does it lazily at the first step, with zero
        // root velocity), remove the default joint damping, and set the generalized velocities.
        let link =
            *multibody_joints
                .rigid_body_link(tool)
                .ok_or_else(|| SimError::InvalidConfig {
                    field: "model",
                    reason: "the tool is not part of a multibody".into(),
                })?;
        let mb = multibody_joints
            .get_multibody_mut(link.multibody)
            .ok_or_else(|| SimError::InvalidConfig {
                field: "model",
                reason: "multibody not found".into(),
            })?;
        mb.forward_kinematics(&bodies, true);
        mb.update_rigid_bodies(&mut bodies, true);
        mb.damping_mut().fill(0.0);
        if mb.ndofs() != 6 + 3 * N {
            return Err(SimError::InvalidConfig {
                field: "model",
                reason: format!("unexpected multibody size: {} dofs", mb.ndofs()),
            });
        }
        {
            let mut v = mb.generalized_velocity_mut();
            for k in 0..3 {
                v[k] = t0.velocity[k];
                v[3 + k] = omega0_world[k];
            }
            for i in 0..N {
                // joint velocity in frame1 = tool axes: R₀ᵀ(ωᵢ,world − ω₀,world)
                let w_rel = t0.attitude.inverse()
                    * (init.quad_attitudes[i] * init.quad_omegas[i] - omega0_world);
                for k in 0..3 {
                    v[6 + 3 * i + k] = w_rel[k];
                }
            }
        }

        let has_contact = config.contact.is_some();
        let mut params = IntegrationParameters {
            normalized_max_linear_velocity: Real::MAX,
            num_solver_iterations: if has_contact {
                DEFAULT_CONTACT_SUBSTEPS
            } else {
                DEFAULT_SUBSTEPS
            },
            // no CCD (the tip ball is slow and the surface a half-space)
            max_ccd_substeps: 0,
            ..IntegrationParameters::default()
        };
        if !has_contact {
            // Without colliders there are no contact constraints (and the joints are reduced
            // coordinates, with no limits or motors): no stabilization pass is needed.
            params.num_internal_stabilization_iterations = 0;
        }
        let mut pipeline = PhysicsPipeline::new();
        // rapier's profiling counters read the clock ~30 times per step
        pipeline.counters.disable();

        let mut plant = Self {
            model,
            config: *config,
            time: 0.0,
            gravity: DVec3::new(0.0, 0.0, p.gravity),
            params,
            pipeline,
            islands: IslandManager::new(),
            broad_phase: DefaultBroadPhase::new(),
            narrow_phase: NarrowPhase::new(),
            bodies,
            colliders,
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints,
            soft_bodies: rp::SoftBodySet::new(),
            ccd: CCDSolver::new(),
            stepping: if has_contact {
                RapierStepping::Pipeline
            } else {
                RapierStepping::Direct
            },
            multibody: link.multibody,
            tool,
            quads,
            tip_collider,
            surface_collider,
            rotors,
            cone_stiffness,
            cone_damping,
            cone_torque: [Vec3::zeros(); N],
            input: DisturbanceInput::default(),
            state: PlantState {
                time: 0.0,
                tool: t0,
                quadrotors: [QuadrotorState {
                    position: Vec3::zeros(),
                    velocity: Vec3::zeros(),
                    attitude: Rot3::identity(),
                    omega: Vec3::zeros(),
                }; N],
                swing: [0.0; N],
            },
            contact_force: None,
            log: JointLimitLog::default(),
        };
        plant.state = plant.read_state();
        check_state(&plant.state, &config.limits).map_err(|what| SimError::InvalidConfig {
            field: "init",
            reason: format!("initial {what} is not finite or out of bounds"),
        })?;
        Ok(plant)
    }

    /// Sets the internal substeps per [`Plant::step`] (rapier's `num_solver_iterations`, default
    /// [`DEFAULT_SUBSTEPS`], or [`DEFAULT_CONTACT_SUBSTEPS`] with a contact surface); each is one symplectic-Euler step of `dt / substeps`. Fewer is faster
    /// and less accurate (first order). `0` is treated as 1.
    pub fn set_substeps(&mut self, substeps: usize) {
        self.params.num_solver_iterations = substeps.max(1);
    }

    /// The number of internal substeps per step.
    pub fn substeps(&self) -> usize {
        self.params.num_solver_iterations
    }

    /// How the plant advances rapier ([`RapierStepping::Direct`] by default without a contact
    /// surface, [`RapierStepping::Pipeline`] with one).
    pub fn stepping(&self) -> RapierStepping {
        self.stepping
    }

    /// Chooses how the plant advances rapier. Errors: [`RapierStepping::Direct`] with a contact
    /// surface (contacts need the pipeline's solver).
    pub fn set_stepping(&mut self, stepping: RapierStepping) -> Result<(), SimError> {
        if stepping == RapierStepping::Direct && self.config.contact.is_some() {
            return Err(SimError::InvalidConfig {
                field: "contact",
                reason: "direct rapier stepping has no contact solver: use the pipeline".into(),
            });
        }
        self.stepping = stepping;
        Ok(())
    }

    /// A check of smqt's rapier patch (`vendor/rapier3d-f64/SMQT-PATCH.md`) at the current state:
    /// the largest entry of $|M_{fast} - M_{ref}|$ and of $|\tilde M_{fast} - \tilde M_{ref}|$
    /// (the multibody's mass matrix and its augmented, gyroscopic-and-Coriolis-implicit version
    /// for a step of `dt`), relative to the largest entry of the reference, where *fast* is the
    /// patched `update_mass_matrix` and *ref* upstream's algorithm; and the same for the
    /// solution of $\tilde M x = b$ by the patch's LU and by nalgebra's. Round-off (≲ 1e-14)
    /// when the patch is right. Leaves the dynamics state unchanged.
    pub fn mass_matrix_patch_gap(&mut self, dt: Real) -> Real {
        let Some(mb) = self.multibody_joints.get_multibody_mut(self.multibody) else {
            return Real::NAN;
        };
        let [m, ma, m_ref, ma_ref, x, x_ref] =
            mb.smqt_mass_matrices_fast_and_reference(dt, &self.bodies);
        let rel = |a: &nalgebra::DMatrix<Real>, b: &nalgebra::DMatrix<Real>| {
            (a - b).amax() / b.amax().max(Real::MIN_POSITIVE)
        };
        rel(&m, &m_ref).max(rel(&ma, &ma_ref)).max(rel(&x, &x_ref))
    }

    /// Distance (m) between each joint's two anchors, $|x_i - (x_0 + R_0 r_i)|$, from rapier's body
    /// poses; zero up to round-off in reduced coordinates.
    pub fn joint_anchor_errors(&self) -> [Real; N] {
        let tool = &self.bodies[self.tool];
        let p = self.model.params();
        core::array::from_fn(|i| {
            let anchor1 = tool.position().transform_point(to_d(&p.attachments[i].r));
            let anchor2 = self.bodies[self.quads[i]].translation();
            (anchor1 - anchor2).length()
        })
    }

    /// The cone-limit torque applied on each quadrotor during the last step (world, N·m); the tool
    /// received the opposite.
    pub fn cone_torques(&self) -> &[Vec3; N] {
        &self.cone_torque
    }

    /// Total linear momentum (world, kg·m/s) and angular momentum about the world origin
    /// (world, kg·m²/s) of all bodies, from rapier's velocities and mass properties.
    pub fn momentum(&self) -> (Vec3, Vec3) {
        let mut lin = Vec3::zeros();
        let mut ang = Vec3::zeros();
        let p = self.model.params();
        let mut add = |h: RigidBodyHandle, m: Real, j: &Mat3| {
            let b = &self.bodies[h];
            let r = rot_from_d(b.rotation());
            let x = from_d(b.translation());
            let v = from_d(b.linvel());
            let w = from_d(b.angvel());
            lin += v * m;
            ang += x.cross(&(v * m)) + r * (j * (r.inverse() * w));
        };
        add(self.tool, p.tool.mass, &p.tool.inertia);
        for i in 0..N {
            add(
                self.quads[i],
                p.quadrotors[i].mass,
                &p.quadrotors[i].inertia,
            );
        }
        (lin, ang)
    }

    /// Total kinetic energy of all bodies (J), including the quadrotors' rotation.
    pub fn kinetic_energy(&self) -> Real {
        let s = self.state();
        let p = self.model.params();
        let t = &s.tool;
        let mut e = 0.5 * p.tool.mass * t.velocity.norm_squared()
            + 0.5 * t.omega.dot(&(p.tool.inertia * t.omega));
        for i in 0..N {
            let q = &s.quadrotors[i];
            let qp = &p.quadrotors[i];
            e += 0.5 * qp.mass * q.velocity.norm_squared()
                + 0.5 * q.omega.dot(&(qp.inertia * q.omega));
        }
        e
    }

    fn body_state(&self, h: RigidBodyHandle) -> (Vec3, Vec3, Rot3, Vec3) {
        let b = &self.bodies[h];
        let r = rot_from_d(b.rotation());
        let w_body = r.inverse() * from_d(b.angvel());
        (from_d(b.translation()), from_d(b.linvel()), r, w_body)
    }

    /// The state read from rapier's bodies (cached by [`Plant::state`] after each step).
    fn read_state(&self) -> PlantState<N> {
        let (x0, v0, r0, w0) = self.body_state(self.tool);
        let tool = ToolState {
            position: x0,
            velocity: v0,
            attitude: r0,
            omega: w0,
        };
        let quadrotors = core::array::from_fn(|i| {
            let (x, v, r, w) = self.body_state(self.quads[i]);
            QuadrotorState {
                position: x,
                velocity: v,
                attitude: r,
                omega: w,
            }
        });
        let swing = core::array::from_fn(|i| {
            swing_angle(&r0, &quadrotors[i].attitude, &self.model.cones()[i].axis)
        });
        PlantState {
            time: self.time,
            tool,
            quadrotors,
            swing,
        }
    }

    /// Cone-limit torques on each quadrotor (world) for the current state.
    fn cone_limit_torques(&self, s: &PlantState<N>) -> [Vec3; N] {
        let r0 = &s.tool.attitude;
        core::array::from_fn(|i| {
            let cone = &self.model.cones()[i];
            let over = s.swing[i] - cone.half_angle;
            if over <= 0.0 {
                return Vec3::zeros();
            }
            let q = &s.quadrotors[i];
            let b = r0.inverse() * (q.attitude * Vec3::z());
            let axis = cone.axis.cross(&b);
            let n = axis.norm();
            let n_hat = if n > 1e-12 {
                axis / n
            } else {
                smqt_core::so3::any_perpendicular(&cone.axis)
            };
            let w_rel = r0.inverse() * (q.attitude * q.omega) - s.tool.omega;
            let theta_dot = n_hat.dot(&w_rel);
            let t = (self.cone_stiffness[i] * over + self.cone_damping[i] * theta_dot).max(0.0);
            -(r0 * n_hat) * t
        })
    }

    /// Normal contact force on the tip (world, N): the solver's normal impulses over the step / dt.
    fn read_contact_force(&self) -> Option<Vec3> {
        let (tip, surface) = (self.tip_collider?, self.surface_collider?);
        let pair = self.narrow_phase.contact_pair(tip, surface)?;
        if !pair.has_any_active_contact() {
            return None;
        }
        let mut impulse = DVec3::ZERO;
        for m in pair.manifolds() {
            for pt in m.points.iter() {
                impulse += m.data.normal * pt.data.impulse;
            }
        }
        // rapier's manifold normal points out of collider1: the impulses act on collider2
        let on_tip = if pair.collider1 == tip {
            -impulse
        } else {
            impulse
        };
        Some(from_d(on_tip) / self.params.dt)
    }
}

impl<const N: usize> Plant<N> for RapierPlant<N> {
    fn kind(&self) -> PlantKind {
        PlantKind::Rapier
    }
    fn model(&self) -> &SmqtModel<N> {
        &self.model
    }
    fn time(&self) -> Real {
        self.time
    }
    fn state(&self) -> PlantState<N> {
        self.state
    }
    fn set_rotor_commands(&mut self, commands: &RotorArray<N>) -> Result<(), SimError> {
        command_rotors(&mut self.rotors, &self.model, commands)
    }
    fn set_disturbance(&mut self, input: &DisturbanceInput) -> Result<(), SimError> {
        check_disturbance(input)?;
        self.input = *input;
        Ok(())
    }
    fn step(&mut self, dt: Real) -> Result<(), SimError> {
        check_step(dt)?;
        let p = *self.model.params();
        let s = self.state;
        let cone = self.cone_limit_torques(&s);
        let wind = self.input.wind_world;
        let drag = self.config.drag;
        let mut tool_torque = Vec3::zeros();
        for i in 0..N {
            let q = &p.quadrotors[i];
            let f = self.rotors[i].mean_over(q, dt);
            let (lambda, tau) = thrust_and_torque(q, &f);
            let qs = &s.quadrotors[i];
            let force = -(qs.attitude * Vec3::z()) * lambda
                + drag_force(drag.quad_linear, drag.quad_quadratic, &qs.velocity, &wind);
            let torque = qs.attitude * tau + cone[i];
            tool_torque -= cone[i];
            let b = &mut self.bodies[self.quads[i]];
            b.reset_forces(false);
            b.reset_torques(false);
            b.add_force(to_d(&force), false);
            b.add_torque(to_d(&torque), false);
        }
        let tip_world = s.tool.tip_position(&p.tip);
        let tool_force = drag_force(
            drag.tool_linear,
            drag.tool_quadratic,
            &s.tool.velocity,
            &wind,
        );

        {
            let b = &mut self.bodies[self.tool];
            b.reset_forces(false);
            b.reset_torques(false);
            b.add_force(to_d(&tool_force), false);
            b.add_force_at_point(to_d(&self.input.tip_force_world), to_d(&tip_world), false);
            b.add_torque(to_d(&tool_torque), false);
        }
        self.cone_torque = cone;
        self.params.dt = dt;
        match self.stepping {
            RapierStepping::Pipeline => self.pipeline.step(
                self.gravity,
                &self.params,
                &mut self.islands,
                &mut self.broad_phase,
                &mut self.narrow_phase,
                &mut self.bodies,
                &mut self.colliders,
                &mut self.impulse_joints,
                &mut self.multibody_joints,
                &mut self.soft_bodies,
                &mut self.ccd,
                &(),
                &(),
            ),
            RapierStepping::Direct => {}
        }
        let mb = self
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .ok_or_else(|| SimError::Diverged {
                time: self.time,
                what: "rapier lost the multibody".into(),
            })?;
        match self.stepping {
            RapierStepping::Pipeline => mb.update_velocities(&mut self.bodies),
            RapierStepping::Direct => {
                let substeps = self.params.num_solver_iterations.max(1);
                let h = dt / substeps as Real;
                for _ in 0..substeps {
                    mb.smqt_step_free(h, self.gravity, &mut self.bodies);
                }
            }
        }
        for i in 0..N {
            self.rotors[i].advance(&p.quadrotors[i], dt);
        }
        self.time += dt;
        self.state = self.read_state();
        let s = self.state;
        check_state(&s, &self.config.limits).map_err(|what| SimError::Diverged {
            time: self.time,
            what,
        })?;
        self.contact_force = self.read_contact_force();
        self.log.record(self.time, dt, &s.swing, &self.model);
        Ok(())
    }
    fn rotor_thrusts(&self) -> RotorArray<N> {
        self.rotors.map(|r| r.thrust)
    }
    fn tip_contact_force(&self) -> Option<Vec3> {
        self.contact_force
    }
    fn joint_limits(&self) -> &JointLimitLog<N> {
        &self.log
    }
}
