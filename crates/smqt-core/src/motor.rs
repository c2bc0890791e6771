//! The rotors' first-order response: the thrust a quadrotor produces for the thrust it is
//! commanded (docs/ROBUST.md, "The applied thrusts").
//!
//! Each rotor follows $T\dot f = c - f$ ($T$ = `QuadrotorParams::motor_time_constant`, s; $c$ the
//! saturated command, N), exactly, for a command held over a step of length $s$:
//! $$f(t_0 + s) = c + (f(t_0) - c)\,e^{-s/T},\qquad
//! \bar f = \frac1{dt}\int_0^{dt} f\,ds = c + (f(t_0) - c)\,\frac{T}{dt}\big(1 - e^{-dt/T}\big).$$
//! The four rotors of a quadrotor share $T$, so their sum, the thrust magnitude
//! $\lambda = \sum_k f_k$, follows the same law with the summed command: [`ThrustLag`] keeps one
//! $\lambda$ per quadrotor (the plant keeps the rotors, `smqt_sim::actuator::Rotors`).

use crate::{math, Real, SmqtModel};

/// The thrust (N) `s` seconds after a step start with thrust `f0` and saturated command `c`,
/// $c + (f_0 - c)e^{-s/T}$ ($T$ = `time_constant`, s > 0).
#[inline]
pub fn thrust_after(f0: Real, c: Real, time_constant: Real, s: Real) -> Real {
    c + (f0 - c) * math::exp(-s / time_constant)
}

/// The mean thrust (N) over a step of length `dt` of the response of [`thrust_after`]:
/// $c + (f_0 - c)\,\frac{T}{dt}(1 - e^{-dt/T})$ (the exact impulse divided by `dt`).
#[inline]
pub fn mean_thrust(f0: Real, c: Real, time_constant: Real, dt: Real) -> Real {
    let x = dt / time_constant;
    // (1 − e^{−x})/x, with a series below 1e-6 (error O(x³))
    let ratio = if x < 1e-6 {
        1.0 - 0.5 * x + x * x / 6.0
    } else {
        -math::exp_m1(-x) / x
    };
    c + (f0 - c) * ratio
}

/// The thrust magnitude $\lambda_i$ (N) each quadrotor's rotors produce, from the commanded
/// magnitudes, each held from its time until the next, with the model's motor time constants
/// (module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrustLag<const N: usize> {
    /// $\lambda_i$ at `since` (N)
    thrust: [Real; N],
    /// the (saturated) commands held from `since` (N)
    command: [Real; N],
    /// the time of the last command (s)
    since: Real,
    /// $T_i$ (s)
    time_constant: [Real; N],
}

impl<const N: usize> ThrustLag<N> {
    /// The rotors of `model` producing `thrust` (N per quadrotor) at `t` (s), and commanded it.
    pub fn new(model: &SmqtModel<N>, thrust: [Real; N], t: Real) -> Self {
        Self {
            thrust,
            command: thrust,
            since: t,
            time_constant: core::array::from_fn(|i| {
                model.params().quadrotors[i].motor_time_constant
            }),
        }
    }

    /// The commanded magnitudes `commands` (N, saturated) from `t` (s) on: the thrusts move to
    /// `t` under the commands held until then. A time before the last command's counts as it.
    pub fn command(&mut self, t: Real, commands: &[Real; N]) {
        self.thrust = self.at(t);
        self.command = *commands;
        self.since = if t > self.since { t } else { self.since };
    }

    /// The thrusts produced at `t` (N) under the commands held since the last one (a time before
    /// it counts as it).
    pub fn at(&self, t: Real) -> [Real; N] {
        let s = if t > self.since { t - self.since } else { 0.0 };
        core::array::from_fn(|i| {
            thrust_after(self.thrust[i], self.command[i], self.time_constant[i], s)
        })
    }

    /// The mean thrusts over the `dt` (s) from the last command, if it is held that long (its
    /// impulse over `dt`, N): what a history entry of that period holds.
    pub fn mean_ahead(&self, dt: Real) -> [Real; N] {
        core::array::from_fn(|i| {
            mean_thrust(self.thrust[i], self.command[i], self.time_constant[i], dt)
        })
    }
}
