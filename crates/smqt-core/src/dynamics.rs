//! Reduced dynamics of the tool, eq. (4), and of each quadrotor's attitude, eq. (5).
//!
//! $$M(R_0)\,\dot\xi + C(R_0,\omega_0) + G(R_0) = U + F_e,\qquad \xi = [\dot x_0;\ \omega_0],$$
//! with (n quadrotors, $s := \sum_i m_i r_i$, $m := \sum_{i=0}^n m_i$)
//! $$M = \begin{bmatrix} m I & -R_0 S(s) \\ S(s) R_0^\top & J_0 - \sum_i m_i S(r_i)^2\end{bmatrix},\quad
//! C = \begin{bmatrix} -\sum_i m_i R_0 S(\omega_0) S(r_i)\omega_0 \\
//!  \quad -\sum_i m_i S(r_i)S(\omega_0)S(r_i)\omega_0 + S(\omega_0)J_0\omega_0\end{bmatrix},$$
//! $$G = \begin{bmatrix} -m g e_3 \\ -g\,S(s) R_0^\top e_3\end{bmatrix},\quad
//! U = \bar R B\Gamma = -\begin{bmatrix}R_0\sum_i\Gamma_i \\ \sum_i S(r_i)\Gamma_i\end{bmatrix},\quad
//! F_e = \begin{bmatrix} f_e \\ \tau_e\end{bmatrix}.$$
//! $\dot x_0$, $f_e$ are in the world frame; $\omega_0$, $\tau_e$ in the tool frame; $f_e,\tau_e$ act at the
//! tool's centre of mass. The quadrotors' attitude dynamics (5), $J_i\dot\omega_i = -S(\omega_i)J_i\omega_i + \tau_i$,
//! are decoupled because each joint sits at a quadrotor's centre of mass.
//!
//! Solving (4) for $\dot\xi$ uses the block structure: the Schur complement
//! $\bar J + S(s)^2/m$ of M is the inertia about the system's centre of mass and does not depend on
//! $R_0$, so its inverse is computed once per model.

use crate::so3::{integrate_body, skew};
use crate::{Mat3, Mat6, Real, Rot3, SmqtModel, Vec3, Vec6};

/// The tool's state.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ToolState {
    /// $x_0$: position of the tool's centre of mass, world frame (m).
    pub position: Vec3,
    /// $\dot x_0$: its velocity, world frame (m/s).
    pub velocity: Vec3,
    /// $R_0$: tool → world rotation.
    pub attitude: Rot3,
    /// $\omega_0$: angular velocity, tool frame (rad/s).
    pub omega: Vec3,
}

impl Default for ToolState {
    fn default() -> Self {
        Self {
            position: Vec3::zeros(),
            velocity: Vec3::zeros(),
            attitude: Rot3::identity(),
            omega: Vec3::zeros(),
        }
    }
}

impl ToolState {
    /// A state at rest at `position` with attitude `attitude`.
    pub fn at_rest(position: Vec3, attitude: Rot3) -> Self {
        Self {
            position,
            velocity: Vec3::zeros(),
            attitude,
            omega: Vec3::zeros(),
        }
    }
    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        crate::math::all_finite(&self.position)
            && crate::math::all_finite(&self.velocity)
            && crate::math::all_finite(self.attitude.matrix())
            && crate::math::all_finite(&self.omega)
    }
    /// Tool-tip position $y = x_0 + R_0 d$ (world, m).
    pub fn tip_position(&self, d: &Vec3) -> Vec3 {
        self.position + self.attitude * d
    }
    /// Tool-tip velocity $\dot y = \dot x_0 + R_0 S(\omega_0) d$ (world, m/s) — eq. (10)/(17).
    pub fn tip_velocity(&self, d: &Vec3) -> Vec3 {
        self.velocity + self.attitude * self.omega.cross(d)
    }
    /// $\xi = [\dot x_0; \omega_0]$.
    pub fn xi(&self) -> Vec6 {
        Vec6::new(
            self.velocity.x,
            self.velocity.y,
            self.velocity.z,
            self.omega.x,
            self.omega.y,
            self.omega.z,
        )
    }
}

/// External wrench $F_e = [f_e; \tau_e]$ at the tool's centre of mass.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ExternalWrench {
    /// $f_e$: force, world frame (N).
    pub force_world: Vec3,
    /// $\tau_e$: torque about the centre of mass, tool frame (N·m).
    pub torque_tool: Vec3,
}

impl ExternalWrench {
    /// No external wrench.
    pub fn zero() -> Self {
        Self::default()
    }
    /// A point force $f^y_e$ (world, N) at the tool tip $d$: $f_e = f^y_e$, $\tau_e = S(d) R_0^\top f^y_e$.
    pub fn at_tip(tip: &Vec3, attitude: &Rot3, force_world: &Vec3) -> Self {
        Self {
            force_world: *force_world,
            torque_tool: tip.cross(&(attitude.inverse() * force_world)),
        }
    }
    /// Stacked $[f_e; \tau_e]$.
    pub fn to_vector(&self) -> Vec6 {
        vec6_from_halves(&self.force_world, &self.torque_tool)
    }
}

/// The 6-vector $[a; b]$ of two 3-vectors (upper half `a`, lower half `b`).
#[inline]
pub(crate) fn vec6_from_halves(a: &Vec3, b: &Vec3) -> Vec6 {
    Vec6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// The upper and lower 3-vector halves of a 6-vector (inverse of [`vec6_from_halves`]).
#[inline]
pub(crate) fn vec6_halves(v: &Vec6) -> (Vec3, Vec3) {
    (Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]))
}

impl<const N: usize> SmqtModel<N> {
    /// The lumped inertia $M(R_0)$ of eq. (4) (symmetric positive definite).
    pub fn mass_matrix(&self, attitude: &Rot3) -> Mat6 {
        let r0 = attitude.matrix();
        let s = skew(&self.first_moment());
        let upper_right = -(r0 * s);
        let mut m = Mat6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Mat3::identity() * self.mass_total()));
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&upper_right);
        m.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&upper_right.transpose());
        m.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&self.inertia_bar());
        m
    }

    /// The Coriolis/centrifugal term $C(R_0, \omega_0)$ of eq. (4).
    pub fn coriolis(&self, attitude: &Rot3, omega: &Vec3) -> Vec6 {
        let (c1, c2) = self.coriolis_parts(attitude, omega);
        vec6_from_halves(&c1, &c2)
    }

    fn coriolis_parts(&self, attitude: &Rot3, omega: &Vec3) -> (Vec3, Vec3) {
        let s = self.first_moment();
        // Σ m_i S(ω)S(r_i)ω = S(ω)S(s)ω = ω × (s × ω)
        let c1 = -(attitude * omega.cross(&s.cross(omega)));
        let j0 = self.params().tool.inertia;
        let mut c2 = omega.cross(&(j0 * omega));
        for i in 0..N {
            let r = self.r(i);
            c2 -= r.cross(&omega.cross(&r.cross(omega))) * self.params().quadrotors[i].mass;
        }
        (c1, c2)
    }

    /// The gravity term $G(R_0)$ of eq. (4).
    pub fn gravity_term(&self, attitude: &Rot3) -> Vec6 {
        let g = self.gravity();
        let e3_tool = attitude.inverse() * Vec3::z();
        vec6_from_halves(
            &(-Vec3::z() * (self.mass_total() * g)),
            &(-self.first_moment().cross(&e3_tool) * g),
        )
    }

    /// The control action $U = \bar R B\Gamma$, $\bar R = -\mathrm{diag}(R_0, I)$.
    pub fn control_action(&self, attitude: &Rot3, gammas: &[Vec3; N]) -> Vec6 {
        let w = self.wrench_of(gammas);
        vec6_from_halves(&(-(attitude * w.force)), &(-w.moment))
    }

    /// The control action of a wrench $[F; M]$ (tool frame) produced exactly: $U = \bar R\,[F; M]$.
    pub fn control_action_of_wrench(&self, attitude: &Rot3, w: &crate::Wrench) -> Vec6 {
        vec6_from_halves(&(-(attitude * w.force)), &(-w.moment))
    }

    /// Forward dynamics of eq. (4) for a given control action U:
    /// $\dot\xi = M^{-1}(U + F_e - C - G)$, i.e. $[\ddot x_0$ (world, m/s²)$;\ \dot\omega_0$ (tool, rad/s²)$]$.
    pub fn forward_dynamics_u(&self, state: &ToolState, u: &Vec6, ext: &ExternalWrench) -> Vec6 {
        let r0 = &state.attitude;
        let (c1, c2) = self.coriolis_parts(r0, &state.omega);
        let gt = self.gravity_term(r0);
        let rhs = u + ext.to_vector() - vec6_from_halves(&c1, &c2) - gt;
        let (b1, b2) = vec6_halves(&rhs);
        // M = [m I, A; Aᵀ, J̄] with A = −R₀ S(s): eliminate ẍ₀.
        let m = self.mass_total();
        let s = self.first_moment();
        // Aᵀ b1 = S(s) R₀ᵀ b1 = s × (R₀ᵀ b1)
        let at_b1 = s.cross(&(r0.inverse() * b1));
        let omega_dot = self.schur_inverse() * (b2 - at_b1 / m);
        // A ω̇ = −R₀ (s × ω̇)
        let x_ddot = (b1 + r0 * s.cross(&omega_dot)) / m;
        vec6_from_halves(&x_ddot, &omega_dot)
    }

    /// Forward dynamics of eq. (4) under thrusts Γ (tool frame): $\dot\xi = M^{-1}(\bar R B\Gamma + F_e - C - G)$.
    pub fn forward_dynamics(
        &self,
        state: &ToolState,
        gammas: &[Vec3; N],
        ext: &ExternalWrench,
    ) -> Vec6 {
        let u = self.control_action(&state.attitude, gammas);
        self.forward_dynamics_u(state, &u, ext)
    }

    /// The generalised momentum $p = M(R_0)\,\xi$ of eq. (4) without forming $M$ (the observer's
    /// per-tick quantity, docs/ROBUST.md): from $M_{12} = -R_0S(\sigma)$ and
    /// $M_{21} = M_{12}^\top = S(\sigma)R_0^\top$,
    /// $$p = \begin{bmatrix} m\,\dot x_0 - R_0(\sigma\times\omega_0) \\
    ///   \sigma\times(R_0^\top\dot x_0) + \bar J\omega_0 \end{bmatrix}$$
    /// (N·s, N·m·s; `tests/reduced_dynamics.rs` checks it against [`Self::mass_matrix`]).
    pub fn momentum(&self, state: &ToolState) -> Vec6 {
        let r0 = &state.attitude;
        let s = self.first_moment();
        let p1 = state.velocity * self.mass_total() - r0 * s.cross(&state.omega);
        let p2 = s.cross(&(r0.inverse() * state.velocity)) + self.inertia_bar() * state.omega;
        vec6_from_halves(&p1, &p2)
    }

    /// Kinetic energy $\tfrac12\xi^\top M\xi$ of the tool and the quadrotors' translation (J).
    pub fn kinetic_energy(&self, state: &ToolState) -> Real {
        let xi = state.xi();
        0.5 * xi.dot(&(self.mass_matrix(&state.attitude) * xi))
    }

    /// Gravitational potential energy $-g\,e_3^\top(m x_0 + R_0 s)$ (J; NED, so height is $-e_3^\top x$).
    pub fn potential_energy(&self, state: &ToolState) -> Real {
        -self.gravity()
            * (self.mass_total() * state.position.z + (state.attitude * self.first_moment()).z)
    }

    /// Total mechanical energy of the tool dynamics (4) (J); conserved when U = 0 and F_e = 0.
    pub fn energy(&self, state: &ToolState) -> Real {
        self.kinetic_energy(state) + self.potential_energy(state)
    }

    /// Quadrotor attitude dynamics (5): $\dot\omega_i = J_i^{-1}(\tau_i - \omega_i\times J_i\omega_i)$ (rad/s²).
    ///
    /// Returns zero for a quadrotor index out of range.
    pub fn quad_angular_acceleration(&self, i: usize, omega_i: &Vec3, tau_i: &Vec3) -> Vec3 {
        let Some(q) = self.params().quadrotors.get(i) else {
            return Vec3::zeros();
        };
        let j = q.inertia;
        let rhs = tau_i - omega_i.cross(&(j * omega_i));
        j.cholesky()
            .map(|c| c.solve(&rhs))
            .unwrap_or_else(Vec3::zeros)
    }
}

/// Time derivative of a [`ToolState`] as a tuple (ẋ₀, ẍ₀, Ṙ₀ as a matrix, ω̇₀).
type StateDot = (Vec3, Vec3, Mat3, Vec3);

fn state_dot<const N: usize, F: Fn(Real, &ToolState) -> Vec6>(
    model: &SmqtModel<N>,
    t: Real,
    state: &ToolState,
    u_of: &F,
    ext: &ExternalWrench,
) -> StateDot {
    let u = u_of(t, state);
    let acc = model.forward_dynamics_u(state, &u, ext);
    let (xdd, wd) = vec6_halves(&acc);
    (
        state.velocity,
        xdd,
        state.attitude.matrix() * skew(&state.omega),
        wd,
    )
}

fn advance(state: &ToolState, k: &StateDot, h: Real) -> ToolState {
    ToolState {
        position: state.position + k.0 * h,
        velocity: state.velocity + k.1 * h,
        attitude: Rot3::from_matrix_unchecked(state.attitude.matrix() + k.2 * h),
        omega: state.omega + k.3 * h,
    }
}

/// One classical RK4 step of eq. (4) from time `t` (s) of length `dt` (s), with the control action
/// given as a function of time and the (intermediate) state, e.g. an ideal-actuation controller
/// `|t, x| model.control_action_of_wrench(&x.attitude, &law(t, x))`. The attitude is integrated as a
/// matrix and re-orthonormalised at the end by one polar Newton step
/// ([`crate::so3::reorthonormalize`]): the matrix RK4 leaves $|R^\top R - I| = O((|\omega|\,dt)^5)$,
/// the step its square, with no square root (nalgebra's `renormalize`, used before, iterates a
/// polar decomposition through a quaternion: a third of the robust tick's cost on a Cortex-M7).
pub fn rk4_step<const N: usize, F: Fn(Real, &ToolState) -> Vec6>(
    model: &SmqtModel<N>,
    t: Real,
    state: &ToolState,
    u_of: F,
    ext: &ExternalWrench,
    dt: Real,
) -> ToolState {
    let h = dt * 0.5;
    let k1 = state_dot(model, t, state, &u_of, ext);
    let k2 = state_dot(model, t + h, &advance(state, &k1, h), &u_of, ext);
    let k3 = state_dot(model, t + h, &advance(state, &k2, h), &u_of, ext);
    let k4 = state_dot(model, t + dt, &advance(state, &k3, dt), &u_of, ext);
    let sum = (
        k1.0 + k2.0 * 2.0 + k3.0 * 2.0 + k4.0,
        k1.1 + k2.1 * 2.0 + k3.1 * 2.0 + k4.1,
        k1.2 + k2.2 * 2.0 + k3.2 * 2.0 + k4.2,
        k1.3 + k2.3 * 2.0 + k3.3 * 2.0 + k4.3,
    );
    let mut next = advance(state, &sum, dt / 6.0);
    next.attitude = crate::so3::reorthonormalize(&next.attitude);
    next
}

/// One step of a quadrotor's attitude (5) by RK4 on ω and the exponential map on R.
pub fn quad_attitude_step<const N: usize>(
    model: &SmqtModel<N>,
    i: usize,
    attitude: &Rot3,
    omega: &Vec3,
    tau: &Vec3,
    dt: Real,
) -> (Rot3, Vec3) {
    let f = |w: &Vec3| model.quad_angular_acceleration(i, w, tau);
    let k1 = f(omega);
    let k2 = f(&(omega + k1 * (dt * 0.5)));
    let k3 = f(&(omega + k2 * (dt * 0.5)));
    let k4 = f(&(omega + k3 * dt));
    let omega_next = omega + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
    // midpoint rate for the rotation update
    let r_next = integrate_body(attitude, &((omega + omega_next) * 0.5), dt);
    (r_next, omega_next)
}
