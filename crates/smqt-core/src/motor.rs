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
/// magnitudes held over each period, with the model's motor time constants (module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrustLag<const N: usize> {
    /// $\lambda_i$ at the start of the next period (N)
    thrust: [Real; N],
    /// $T_i$ (s)
    time_constant: [Real; N],
}

impl<const N: usize> ThrustLag<N> {
    /// The rotors of `model` producing `thrust` (N per quadrotor) now.
    pub fn new(model: &SmqtModel<N>, thrust: [Real; N]) -> Self {
        Self {
            thrust,
            time_constant: core::array::from_fn(|i| {
                model.params().quadrotors[i].motor_time_constant
            }),
        }
    }

    /// The thrusts produced now (N).
    pub fn thrust(&self) -> &[Real; N] {
        &self.thrust
    }

    /// The commanded magnitudes `commands` (N, saturated) held for the coming `dt` (s): the mean
    /// thrust each quadrotor produces over it (its impulse over `dt`, N); the state moves to the
    /// period's end.
    pub fn hold(&mut self, commands: &[Real; N], dt: Real) -> [Real; N] {
        core::array::from_fn(|i| {
            let (f0, c, tc) = (self.thrust[i], commands[i], self.time_constant[i]);
            self.thrust[i] = thrust_after(f0, c, tc, dt);
            mean_thrust(f0, c, tc, dt)
        })
    }
}
