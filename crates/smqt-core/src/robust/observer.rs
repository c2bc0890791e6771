//! A generalised-momentum observer of the external wrench on the tool, on the reduced dynamics
//! (4) (docs/ROBUST.md, "The observer").
//!
//! With the generalised momentum $p = M(R_0)\,\xi$, eq. (4) reads
//! $$\dot p = U + F_e + \beta(R_0, \xi),\qquad \beta = \dot M\xi - C - G,$$
//! $$\dot M\xi = \begin{bmatrix} -R_0\,(\omega_0\times(\sigma\times\omega_0)) \\
//!   -\sigma\times(\omega_0\times R_0^\top\dot x_0)\end{bmatrix}$$
//! ($M_{12} = -R_0S(\sigma)$, $\dot M_{12} = -R_0S(\omega_0)S(\sigma)$, $\dot M_{21} = -S(\sigma)S(\omega_0)R_0^\top$;
//! the upper half equals $C_1$, so $\beta_1 = -G_1 = mge_3$). The residual
//! $$r(t) = K_o\Big(p(t) - p(t_0) - \int_{t_0}^t \big(U + F_k + \beta + r\big)\,ds\Big)$$
//! ($F_k$ the known part of the external wrench, the measured tip force) obeys
//! $\dot r = K_o\,(F_e - F_k - r)$: a first-order estimate of the unknown wrench with bandwidth
//! $K_o$ (1/s) that needs no acceleration. $U$ is the control action of the thrusts that were
//! **allocated** (achieved), not of the desired wrench, so a saturated allocation does not wind
//! the estimate up: it still converges to the wrench the tool really feels.
//!
//! Discretely, at sample times $t_k$: the integral by the left rectangle rule on $\beta + F_k + r$
//! and exactly over the piecewise-constant commands (their breakpoints from the history, the
//! attitude held at $R_0(t_{k-1})$).

use super::history::WrenchHistory;
use crate::dynamics::{vec6_from_halves, vec6_halves};
use crate::{ExternalWrench, Real, Rot3, SmqtModel, ToolState, Vec6};

/// The observer's state (module doc). [`MomentumObserver::update`] once per new measurement.
#[derive(Clone, Copy, Debug)]
pub struct MomentumObserver {
    gain: Real,
    /// $K_2$ (1/s²): the integral stage; 0 = the first-order observer
    integral_gain: Real,
    /// $\tau$ (s): the estimate's lead, $\hat d = r + \tau K_2 q$
    lead: Real,
    /// time, attitude, and $\beta + F_k$ of the previous sample (`None` before the first)
    last: Option<(Real, Rot3, Vec6)>,
    p0: Vec6,
    integral: Vec6,
    /// $q = p - p_0 - \int(U + F_k + \beta + r)$ at the last sample
    q: Vec6,
    /// $\int q\,dt$ (trapezoid rule)
    q_integral: Vec6,
}

impl MomentumObserver {
    /// An observer of bandwidth `gain` $K_o$ (1/s, > 0; validated by the caller).
    pub fn new(gain: Real) -> Self {
        Self {
            gain,
            integral_gain: 0.0,
            lead: 0.0,
            last: None,
            p0: Vec6::zeros(),
            integral: Vec6::zeros(),
            q: Vec6::zeros(),
            q_integral: Vec6::zeros(),
        }
    }

    /// The second-order observer (docs/ROBUST.md, "The second-order observer"): $r = K_1 q +
    /// K_2\int q$ with $K_1$ = `gain`, $K_2$ = `integral_gain` (1/s², ≥ 0), and the estimate led
    /// by `lead` $\tau$ (s, ≥ 0): $\hat d = r + \tau K_2 q$. With $K_2 = 0$ it is [`Self::new`]'s.
    pub fn with_integral(mut self, integral_gain: Real, lead: Real) -> Self {
        self.integral_gain = integral_gain;
        self.lead = lead;
        self
    }

    /// Forgets everything observed: the estimate is zero, and the next sample starts the observer
    /// anew (its momentum the new $p_0$). For a front end whose tool is held by a support the
    /// model does not know (a stand, the ground before lift-off), which the observer would
    /// otherwise take for an external wrench and carry into the flight.
    pub fn restart(&mut self) {
        *self = Self::new(self.gain).with_integral(self.integral_gain, self.lead);
    }

    /// The stages $(q, \int q\,dt)$ (N·s, N·s²; force world, torque tool; $\int q$ stays zero for
    /// the first-order observer): what the composite function of docs/ROBUST.md is made of.
    pub fn stages(&self) -> (Vec6, Vec6) {
        (self.q, self.q_integral)
    }

    /// The residual $r = K_oq$, or $K_1q + K_2\int q$ with the integral stage (module doc).
    fn residual(&self) -> Vec6 {
        if self.integral_gain > 0.0 {
            self.q * self.gain + self.q_integral * self.integral_gain
        } else {
            self.q * self.gain
        }
    }

    /// The estimate $\hat F_e - F_k$: force (world, N) and torque about the centre of mass (tool,
    /// N·m). Zero until two samples have been seen. With the integral stage, $r + \tau K_2 q$.
    pub fn estimate(&self) -> ExternalWrench {
        let d = if self.integral_gain > 0.0 {
            self.residual() + self.q * (self.lead * self.integral_gain)
        } else {
            self.residual()
        };
        let (f, t) = vec6_halves(&d);
        ExternalWrench {
            force_world: f,
            torque_tool: t,
        }
    }

    /// Takes the measurement `state` of time `t` (s), the commands that acted since the previous
    /// one (`history`, times on the same clock) and the known external wrench `known` (the
    /// measured tip force's, zero without a force sensor). A sample not newer than the previous
    /// one, or not finite, is ignored; a non-finite estimate restarts the observer.
    pub fn update<const N: usize>(
        &mut self,
        model: &SmqtModel<N>,
        history: &WrenchHistory,
        state: &ToolState,
        t: Real,
        known: &ExternalWrench,
    ) -> ExternalWrench {
        if !(state.is_finite() && t.is_finite() && crate::math::all_finite(&known.to_vector())) {
            return self.estimate();
        }
        let p = model.momentum(state);
        let drift = beta(model, state) + known.to_vector();
        match self.last {
            None => {
                self.p0 = p;
                self.integral = Vec6::zeros();
                self.q = Vec6::zeros();
                self.q_integral = Vec6::zeros();
            }
            Some((t_prev, prev, drift_prev)) => {
                if t <= t_prev {
                    return self.estimate();
                }
                let dt = t - t_prev;
                self.integral += (drift_prev + self.residual()) * dt
                    + command_impulse(model, history, &prev, t_prev, t);
                let q = p - self.p0 - self.integral;
                if self.integral_gain > 0.0 {
                    // ∫q by the trapezoid rule
                    self.q_integral += (self.q + q) * (0.5 * dt);
                }
                self.q = q;
                if !crate::math::all_finite(&self.residual()) {
                    *self = Self::new(self.gain).with_integral(self.integral_gain, self.lead);
                    return self.estimate();
                }
            }
        }
        self.last = Some((t, state.attitude, drift));
        self.estimate()
    }
}

/// $\beta = \dot M\xi - C - G$ at `state` (module doc).
pub(crate) fn beta<const N: usize>(model: &SmqtModel<N>, state: &ToolState) -> Vec6 {
    let r0 = &state.attitude;
    let w = state.omega;
    let s = model.first_moment();
    let m_dot_xi = vec6_from_halves(
        &(-(r0 * w.cross(&s.cross(&w)))),
        &(-s.cross(&w.cross(&(r0.inverse() * state.velocity)))),
    );
    m_dot_xi - model.coriolis(r0, &w) - model.gravity_term(r0)
}

/// $\int_{t_0}^{t_1} U\,dt$ of the piecewise-constant commands of `history`, the attitude held at
/// `attitude` (N·s, N·m·s).
fn command_impulse<const N: usize>(
    model: &SmqtModel<N>,
    history: &WrenchHistory,
    attitude: &Rot3,
    t0: Real,
    t1: Real,
) -> Vec6 {
    let mut sum = Vec6::zeros();
    let mut t = t0;
    // at most one segment per command held, and the last one
    for _ in 0..=super::history::HISTORY_LEN {
        if t >= t1 {
            break;
        }
        let (w, change) = history.segment(t, t1);
        let end = change.unwrap_or(t1);
        let u = model.control_action_of_wrench(attitude, &w);
        sum += u * (end - t);
        t = end;
    }
    sum
}
