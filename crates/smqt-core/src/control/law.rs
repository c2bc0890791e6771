//! The passivity-based tool law shared by Theorems 1 and 2, derived here from scratch.
//!
//! ## Errors (eqs. 10-12, generalised to a moving attitude reference)
//! Tool tip $y = x_0 + R_0 d$, $\dot y = \dot x_0 + R_0 S(\omega_0) d$ (eq. 17 with the $d$ the paper
//! drops). Reference angular velocity in the tool frame $\omega_r := R_0^\top R_d\omega_d$ (zero for
//! the S2QT pointing law), $e_\omega := \omega_0 - \omega_r$,
//! $\dot\omega_r = R_0^\top R_d\dot\omega_d + \omega_r\times\omega_0$. Desired centre-of-mass velocity
//! $$\dot x_d := \dot y_d - k_y e_y - R_0 S(\omega_r) d,\qquad e_y := y - y_d,\qquad \dot e_x := \dot x_0 - \dot x_d,$$
//! so that $\dot e_y = -k_y e_y + \dot e_x + R_0 S(e_\omega) d$ (eq. 12), and
//! $\ddot x_d = \ddot y_d - k_y\dot e_y - R_0 S(\omega_0)S(\omega_r)d - R_0 S(\dot\omega_r)d$.
//!
//! ## Lyapunov function
//! $$V = \tfrac{k_e}{2}|e_y|^2 + \tfrac12 s^\top M(R_0)\,s + k_R\,\Psi,\qquad s := [\dot e_x;\ e_\omega],$$
//! with $M$ of eq. (4) and $\Psi$ the attitude error function of the law ($\tfrac12\mathrm{tr}(I - R_d^\top R_0)$
//! for Theorem 2, $1 - \gamma_d^\top R_0 u$ for Theorem 1), whose derivative is $e_\omega^\top e_R$ with
//! $e_R = \tfrac12(R_d^\top R_0 - R_0^\top R_d)^\vee$, resp. $e_R = (R_0^\top\gamma_d)\times u$ (and $\omega_r = 0$).
//! The paper's $V_1, V_2$ are the case $k_e = 1$.
//!
//! ## Derivative
//! Write $M = \begin{bmatrix} mI & M_{12}\\ M_{12}^\top & \bar J\end{bmatrix}$, $M_{12} = -R_0S(\sigma)$,
//! $\sigma = \sum_i m_i r_i$. Two facts: $\dot M_{12}\omega_0 = C_1$ (the first row of C), and
//! $C_2 = \tilde C(\omega_0)\,\omega_0$ with $\tilde C(\omega_0) = -\sum_i m_i S(r_i)S(\omega_0)S(r_i) - S(J_0\omega_0)$
//! skew-symmetric. With eq. (4), $M\dot s = U + F_e - C - G - M[\ddot x_d;\dot\omega_r]$ and
//! $\tfrac12 s^\top\dot M s = \dot e_x^\top\dot M_{12}e_\omega$, hence
//! $$\dot V = k_e e_y^\top(\dot e_x - k_y e_y) + k_e e_\omega^\top S(d)R_0^\top e_y
//!  \quad + \dot e_x^\top\big(U_1 + f_e - \dot M_{12}\omega_r - G_1 - m\ddot x_d - M_{12}\dot\omega_r\big)$$
//! $$\quad + e_\omega^\top\big(U_2 + \tau_e - \tilde C\omega_r - G_2 - M_{12}^\top\ddot x_d - \bar J\dot\omega_r + k_R e_R\big).$$
//! Choosing
//! $$U_1 = -k_e e_y - k_x\dot e_x - \hat f_e + \dot M_{12}\omega_r + G_1 + m\ddot x_d + M_{12}\dot\omega_r,$$
//! $$U_2 = -k_e S(d)R_0^\top e_y - k_\omega e_\omega - k_R e_R - \hat\tau_e + \tilde C\omega_r + G_2 + M_{12}^\top\ddot x_d + \bar J\dot\omega_r$$
//! gives, when the measured (or estimated, `crate::robust`) external wrench $\hat F_e$ equals $F_e$,
//! $$\dot V = -k_e k_y|e_y|^2 - k_x|\dot e_x|^2 - k_\omega|e_\omega|^2 \le 0.$$
//! The desired wrench is $[F_d; M_d] = \bar R^{-1}U = -[R_0^\top U_1;\ U_2]$. Explicitly, with
//! $G_1 = -mge_3$, $G_2 = -g\,S(\sigma)R_0^\top e_3$:
//! $$F_d = R_0^\top\big(k_e e_y + k_x\dot e_x + \hat f_e + mge_3 - m\ddot x_d\big) + S(\omega_0)S(\sigma)\omega_r + S(\sigma)\dot\omega_r,$$
//! $$M_d = k_e S(d)R_0^\top e_y + k_\omega e_\omega + k_R e_R + \hat\tau_e + g\,S(\sigma)R_0^\top e_3
//!  \quad - S(\sigma)R_0^\top\ddot x_d - \bar J\dot\omega_r - \tilde C\omega_r.$$
//!
//! ## Against the paper
//! For $\omega_d = 0$ this is Theorem 2's law with three corrections: the sign of $S(d)R_0^\top e_y$
//! (the paper's $-$ does not cancel the cross term $e_y^\top R_0S(\omega_0)d$), the sign of the $k_R$
//! term (the paper's $[R_0^\top R_d - R_d^\top R_0]^\vee = -2e_R$ adds to $\dot V$ instead of
//! cancelling it), and the feed-forward $-S(\sigma)R_0^\top\ddot x_d$ of the coupling block of $M$ (zero
//! for the paper's symmetric S2QT, where $\sigma = 0$). The paper's extra
//! $\sum_i m_iS(\omega_0)S(r_i)\omega_0$ in $F_d$ is not needed: $\tfrac12 s^\top\dot M s$ cancels $C_1$.
//! In Theorem 1, $\dot x^d$ in $F_d$ is the desired acceleration $\ddot x_d$.

use super::{ControlError, Diagnostics, Gains, ToolReference};
use crate::{ExternalWrench, Real, SmqtModel, ToolState, Vec3, Vec6, Wrench};

/// Which attitude objective the law serves.
#[derive(Clone, Copy, Debug)]
pub(crate) enum AttitudeObjective {
    /// Full attitude $R_d$ with rate $\omega_d$ (Theorem 2).
    Full,
    /// Pointing of the tool-frame unit axis `u` at $\gamma_d$ (Theorem 1); $\omega_r = 0$.
    Pointing(Vec3),
}

/// Validates the inputs, then evaluates the law. Returns the full (6-DOF) desired wrench and the
/// diagnostics (with V), or the reason there is none.
pub(crate) fn desired_wrench<const N: usize>(
    model: &SmqtModel<N>,
    gains: &Gains,
    objective: AttitudeObjective,
    state: &ToolState,
    reference: &ToolReference,
    tip_force_world: Option<Vec3>,
    estimate: Option<&ExternalWrench>,
) -> Result<(Wrench, Diagnostics), ControlError> {
    if !state.is_finite() {
        return Err(ControlError::NonFiniteState);
    }
    if !reference.is_finite() {
        return Err(ControlError::NonFiniteReference);
    }
    let f_meas = tip_force_world.unwrap_or_else(Vec3::zeros);
    if !crate::math::all_finite(&f_meas) {
        return Err(ControlError::NonFiniteForce);
    }
    if let Some(e) = estimate {
        if !crate::math::all_finite(&e.to_vector()) {
            return Err(ControlError::NonFiniteForce);
        }
    }
    let r0 = &state.attitude;
    let r0t = r0.inverse();
    let omega0 = state.omega;
    let d = model.tip();
    let m = model.mass_total();
    let g = model.gravity();
    let sigma = model.first_moment();
    let e3 = Vec3::z();

    // attitude error, its function Ψ and the reference rate (tool frame)
    let (e_r, psi, omega_r, omega_r_dot, angle) = match objective {
        AttitudeObjective::Full => {
            let q = reference.attitude.inverse() * r0; // R_dᵀ R₀
            let e_r = crate::so3::vee(q.matrix());
            let psi = 0.5 * (3.0 - q.matrix().trace());
            let rel = r0t * reference.attitude; // R₀ᵀ R_d
            let omega_r = rel * reference.omega;
            let omega_r_dot = rel * reference.omega_dot + omega_r.cross(&omega0);
            let angle = crate::so3::angle_between(r0, &reference.attitude);
            (e_r, psi, omega_r, omega_r_dot, angle)
        }
        AttitudeObjective::Pointing(u) => {
            let n = reference.pointing.norm();
            if n <= 1e-12 {
                return Err(ControlError::NonFiniteReference);
            }
            let gamma_tool = r0t * (reference.pointing / n);
            let e_r = gamma_tool.cross(&u);
            let psi = 1.0 - gamma_tool.dot(&u);
            let angle = crate::so3::angle_between_vectors(&gamma_tool, &u);
            (e_r, psi, Vec3::zeros(), Vec3::zeros(), angle)
        }
    };
    let e_omega = omega0 - omega_r;

    // tip kinematics and errors (world)
    let y = state.position + r0 * d;
    let y_dot = state.velocity + r0 * omega0.cross(&d);
    let e_y = y - reference.tip_position;
    let e_y_dot = y_dot - reference.tip_velocity;
    let x_d_dot = reference.tip_velocity - e_y * gains.k_y - r0 * omega_r.cross(&d);
    let e_x_dot = state.velocity - x_d_dot;
    let x_d_ddot = reference.tip_acceleration
        - e_y_dot * gains.k_y
        - r0 * omega0.cross(&omega_r.cross(&d))
        - r0 * omega_r_dot.cross(&d);

    // measured external wrench at the centre of mass: f̂ₑ (world), τ̂ₑ = d × R₀ᵀ f̂ₑ (tool)
    let f_tool = r0t * f_meas;
    let tau_meas = d.cross(&f_tool);

    // F_d = R₀ᵀ(k_e e_y + k_x ė_x + f̂ + m g e₃ − m ẍ_d) + ω₀ × (σ × ω_r) + σ × ω̇_r
    // (the estimate, when given, is added last: without it the arithmetic is the paper law's)
    let mut force_world =
        e_y * gains.k_e + e_x_dot * gains.k_x + f_meas + e3 * (m * g) - x_d_ddot * m;
    if let Some(e) = estimate {
        force_world += e.force_world;
    }
    let force =
        r0t * force_world + omega0.cross(&sigma.cross(&omega_r)) + sigma.cross(&omega_r_dot);
    // C̃(ω₀) ω_r = −Σ m_i r_i × (ω₀ × (r_i × ω_r)) − (J₀ω₀) × ω_r
    let mut c_tilde_omega_r = -(model.params().tool.inertia * omega0).cross(&omega_r);
    for i in 0..N {
        let r = model.r(i);
        c_tilde_omega_r -=
            r.cross(&omega0.cross(&r.cross(&omega_r))) * model.params().quadrotors[i].mass;
    }
    let moment = d.cross(&(r0t * e_y)) * gains.k_e
        + e_omega * gains.k_omega
        + e_r * gains.k_r
        + tau_meas
        + sigma.cross(&(r0t * e3)) * g
        - sigma.cross(&(r0t * x_d_ddot))
        - model.inertia_bar() * omega_r_dot
        - c_tilde_omega_r;
    let moment = match estimate {
        Some(e) => moment + e.torque_tool,
        None => moment,
    };

    // V = k_e/2 |e_y|² + ½ sᵀ M s + k_R Ψ
    let s = Vec6::new(
        e_x_dot.x, e_x_dot.y, e_x_dot.z, e_omega.x, e_omega.y, e_omega.z,
    );
    let lyapunov = 0.5 * gains.k_e * e_y.norm_squared()
        + 0.5 * s.dot(&(model.mass_matrix(r0) * s))
        + gains.k_r * psi;

    let wrench = Wrench::new(force, moment);
    if !wrench.is_finite() || !lyapunov.is_finite() {
        return Err(ControlError::Overflow);
    }
    let diagnostics = Diagnostics {
        tip_error: e_y,
        velocity_error: e_x_dot,
        attitude_error: e_r,
        attitude_error_angle: angle,
        omega_error: e_omega,
        lyapunov,
        unactuated_removed: 0.0,
    };
    Ok((wrench, diagnostics))
}

/// Removes the unactuated component of an S2QT wrench by changing only the moment about the joint
/// line (point `c` on it, unit direction `u`): $M_d \leftarrow M_d - u\,u^\top(M_d - c\times F_d)$.
/// Returns the new wrench and the removed moment $u^\top(M_d - c\times F_d)$ (N·m).
///
/// When the line passes through the centre of mass ($c \times F_d \parallel$ nothing along u, the
/// paper's eq. 9) this is the paper's $e_1^\top M_d = 0$.
pub(crate) fn remove_joint_line_moment(w: &Wrench, c: &Vec3, u: &Vec3) -> (Wrench, Real) {
    let about_line = u.dot(&(w.moment - c.cross(&w.force)));
    (Wrench::new(w.force, w.moment - u * about_line), about_line)
}
