//! The reduced-model plant: eq. (4) for the tool and eq. (5) for each quadrotor's attitude,
//! integrated together with classical RK4.
//!
//! State: $x_0, \dot x_0$ (world), $R_0$, $\omega_0$ (tool frame), and per quadrotor $R_i$,
//! $\omega_i$ (body frame); the quadrotors' positions and velocities follow from eq. (2),
//! $x_i = x_0 + R_0 r_i$, $\dot x_i = \dot x_0 + R_0(\omega_0\times r_i)$. Within a step the rotor
//! thrusts follow the exact first-order motor response ([`crate::actuator`]), evaluated at each RK4
//! stage, and $\Gamma_i = \lambda_i R_0^\top R_i e_3$ is formed from the *stage* attitudes.
//!
//! External forces: the tip force $f^y_e$ (world) at $y = x_0 + R_0 d$ enters as
//! $F_e = [f^y_e;\ d\times R_0^\top f^y_e]$; drag on the tool acts at its centre of mass; drag $f_i$
//! (world) on quadrotor $i$ acts at its centre of mass = joint point, so it enters as
//! $[f_i;\ r_i\times R_0^\top f_i]$ (eq. 3 with the joint force eliminated).
//!
//! Joint cones are *checked* (swing recorded in [`JointLimitLog`]), not enforced. No contact
//! surface (the constructor rejects one).
//!
//! Rotations are integrated as matrices ($\dot R = R S(\omega)$) and re-orthonormalised once per
//! step; the projection error is $O(dt^5)$.

use super::drag::drag_force;
use super::*;
use crate::actuator::{thrust_and_torque, Rotors};
use smqt_core::dynamics::ExternalWrench;
use smqt_core::so3::skew;
use smqt_core::{Mat3, Vec6};

/// The reduced-model plant (eqs. 4 + 5, RK4). See the module documentation.
#[derive(Clone, Debug)]
pub struct ReducedPlant<const N: usize> {
    model: SmqtModel<N>,
    config: PlantConfig,
    time: Real,
    tool: ToolState,
    quad_attitude: [Rot3; N],
    quad_omega: [Vec3; N],
    rotors: [Rotors; N],
    inertia_inv: [Mat3; N],
    input: DisturbanceInput,
    log: JointLimitLog<N>,
}

/// The integrated state (rotations as plain matrices between re-orthonormalisations).
#[derive(Clone, Copy)]
struct X<const N: usize> {
    x0: Vec3,
    v0: Vec3,
    r0: Mat3,
    w0: Vec3,
    ri: [Mat3; N],
    wi: [Vec3; N],
}

impl<const N: usize> X<N> {
    fn axpy(&self, k: &X<N>, h: Real) -> X<N> {
        let mut out = *self;
        out.x0 += k.x0 * h;
        out.v0 += k.v0 * h;
        out.r0 += k.r0 * h;
        out.w0 += k.w0 * h;
        for i in 0..N {
            out.ri[i] += k.ri[i] * h;
            out.wi[i] += k.wi[i] * h;
        }
        out
    }
}

impl<const N: usize> ReducedPlant<N> {
    /// Builds the plant. Errors: a contact surface in `config` (not supported), non-finite initial
    /// values, or a quadrotor inertia that cannot be inverted.
    pub fn new(
        model: SmqtModel<N>,
        config: &PlantConfig,
        init: &PlantInit<N>,
    ) -> Result<Self, SimError> {
        if config.contact.is_some() {
            return Err(SimError::InvalidConfig {
                field: "contact",
                reason: "the reduced plant has no contact model; use the rapier plant".into(),
            });
        }
        check_commands(&init.rotor_thrusts)?;
        let p = model.params();
        let mut inertia_inv = [Mat3::identity(); N];
        let mut rotors = [Rotors::new(&p.quadrotors[0], &[0.0; 4]); N];
        for i in 0..N {
            inertia_inv[i] =
                p.quadrotors[i]
                    .inertia
                    .try_inverse()
                    .ok_or(SimError::InvalidConfig {
                        field: "model.quadrotors.inertia",
                        reason: format!("quadrotor {i}: inertia is singular"),
                    })?;
            rotors[i] = Rotors::new(&p.quadrotors[i], &init.rotor_thrusts[i]);
        }
        let plant = Self {
            model,
            config: *config,
            time: 0.0,
            tool: init.tool,
            quad_attitude: init.quad_attitudes,
            quad_omega: init.quad_omegas,
            rotors,
            inertia_inv,
            input: DisturbanceInput::default(),
            log: JointLimitLog::default(),
        };
        check_state(&plant.state(), &config.limits).map_err(|what| SimError::InvalidConfig {
            field: "init",
            reason: format!("initial {what} is not finite or out of bounds"),
        })?;
        Ok(plant)
    }

    fn pack(&self) -> X<N> {
        X {
            x0: self.tool.position,
            v0: self.tool.velocity,
            r0: *self.tool.attitude.matrix(),
            w0: self.tool.omega,
            ri: self.quad_attitude.map(|r| *r.matrix()),
            wi: self.quad_omega,
        }
    }

    /// Time derivative at stage time `s` (s after the step start).
    fn deriv(&self, x: &X<N>, s: Real) -> X<N> {
        let p = self.model.params();
        let r0t = x.r0.transpose();
        let mut gammas = [Vec3::zeros(); N];
        let mut out = *x;
        // external wrench at the tool's centre of mass: tip force + drag (tool and quadrotors)
        let f_tip = self.input.tip_force_world;
        let wind = self.input.wind_world;
        let drag = &self.config.drag;
        let mut f_e = f_tip + drag_force(drag.tool_linear, drag.tool_quadratic, &x.v0, &wind);
        let mut tau_e = p.tip.cross(&(r0t * f_tip));
        let drag_on = drag.quad_linear != 0.0 || drag.quad_quadratic != 0.0;
        for i in 0..N {
            let q = &p.quadrotors[i];
            let f = self.rotors[i].thrust_after(q, s);
            let (lambda, tau) = thrust_and_torque(q, &f);
            gammas[i] = r0t * (x.ri[i].column(2) * lambda);
            // eq. (5)
            let w = x.wi[i];
            out.wi[i] = self.inertia_inv[i] * (tau - w.cross(&(q.inertia * w)));
            out.ri[i] = x.ri[i] * skew(&w);
            if drag_on {
                let r = p.attachments[i].r;
                let v_i = x.v0 + x.r0 * x.w0.cross(&r);
                let f_d = drag_force(drag.quad_linear, drag.quad_quadratic, &v_i, &wind);
                f_e += f_d;
                tau_e += r.cross(&(r0t * f_d));
            }
        }
        // eq. (4)
        let tool = ToolState {
            position: x.x0,
            velocity: x.v0,
            attitude: Rot3::from_matrix_unchecked(x.r0),
            omega: x.w0,
        };
        let ext = ExternalWrench {
            force_world: f_e,
            torque_tool: tau_e,
        };
        let acc: Vec6 = self.model.forward_dynamics(&tool, &gammas, &ext);
        out.x0 = x.v0;
        out.v0 = Vec3::new(acc[0], acc[1], acc[2]);
        out.r0 = x.r0 * skew(&x.w0);
        out.w0 = Vec3::new(acc[3], acc[4], acc[5]);
        out
    }
}

/// Back to SO(3) after an RK4 step on the matrix (its orthogonality error is O(dt⁵), far below
/// 1e-6 at the steps used), by one polar step ([`smqt_core::so3::reorthonormalize`]: error²).
fn orthonormalize(m: Mat3) -> Rot3 {
    smqt_core::so3::reorthonormalize(&Rot3::from_matrix_unchecked(m))
}

impl<const N: usize> Plant<N> for ReducedPlant<N> {
    fn kind(&self) -> PlantKind {
        PlantKind::Reduced
    }
    fn model(&self) -> &SmqtModel<N> {
        &self.model
    }
    fn time(&self) -> Real {
        self.time
    }
    fn state(&self) -> PlantState<N> {
        self.make_state(self.time, &self.tool, &self.quad_attitude, &self.quad_omega)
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
        let x = self.pack();
        let k1 = self.deriv(&x, 0.0);
        let k2 = self.deriv(&x.axpy(&k1, 0.5 * dt), 0.5 * dt);
        let k3 = self.deriv(&x.axpy(&k2, 0.5 * dt), 0.5 * dt);
        let k4 = self.deriv(&x.axpy(&k3, dt), dt);
        let mut sum = k1;
        let k23 = k2.axpy(&k3, 1.0);
        sum = sum.axpy(&k23, 2.0).axpy(&k4, 1.0);
        let next = x.axpy(&sum, dt / 6.0);
        let tool = ToolState {
            position: next.x0,
            velocity: next.v0,
            attitude: orthonormalize(next.r0),
            omega: next.w0,
        };
        let quad_attitude = next.ri.map(orthonormalize);
        let time = self.time + dt;
        // check before committing
        let state = self.make_state(time, &tool, &quad_attitude, &next.wi);
        check_state(&state, &self.config.limits)
            .map_err(|what| SimError::Diverged { time, what })?;
        self.tool = tool;
        self.quad_attitude = quad_attitude;
        self.quad_omega = next.wi;
        let p = self.model.params();
        for i in 0..N {
            self.rotors[i].advance(&p.quadrotors[i], dt);
        }
        self.time = time;
        self.log.record(time, dt, &state.swing, &self.model);
        Ok(())
    }
    fn rotor_thrusts(&self) -> RotorArray<N> {
        self.rotors.map(|r| r.thrust)
    }
    fn tip_contact_force(&self) -> Option<Vec3> {
        None
    }
    fn joint_limits(&self) -> &JointLimitLog<N> {
        &self.log
    }
}

impl<const N: usize> ReducedPlant<N> {
    fn make_state(
        &self,
        time: Real,
        tool: &ToolState,
        quad_attitude: &[Rot3; N],
        quad_omega: &[Vec3; N],
    ) -> PlantState<N> {
        let p = self.model.params();
        let quadrotors = core::array::from_fn(|i| {
            let r = p.attachments[i].r;
            QuadrotorState {
                position: tool.position + tool.attitude * r,
                velocity: tool.velocity + tool.attitude * tool.omega.cross(&r),
                attitude: quad_attitude[i],
                omega: quad_omega[i],
            }
        });
        let swing = core::array::from_fn(|i| {
            swing_angle(
                &tool.attitude,
                &quad_attitude[i],
                &self.model.cones()[i].axis,
            )
        });
        PlantState {
            time,
            tool: *tool,
            quadrotors,
            swing,
        }
    }
}
