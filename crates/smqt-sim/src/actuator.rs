//! Rotors: 4 per quadrotor, X configuration, first-order motor dynamics, thrust saturation and
//! rotor drag (yaw) torque; and the map from the 4 rotor thrusts to (λ, τ body).
//!
//! ## Geometry — the numbering and spins of [`smqt_core::mixer`] (PX4 "quad x")
//! Body frame FRD. With $h = L/\sqrt2$ (`arm_length` $L$), rotor `k` (index 0..3 = the mixer's
//! rotors 1..4):
//!
//! | k | position $(x, y)$ | place       | spin (seen from above) | yaw sign $\sigma_k$ |
//! |---|-------------------|-------------|------------------------|--------------------|
//! | 0 | $(+h, +h)$        | front right | counter-clockwise      | +1 |
//! | 1 | $(-h, -h)$        | rear left   | counter-clockwise      | +1 |
//! | 2 | $(+h, -h)$        | front left  | clockwise              | −1 |
//! | 3 | $(-h, +h)$        | rear right  | clockwise              | −1 |
//!
//! Each rotor pushes along $-e_3$ (up) with thrust $f_k \ge 0$ and its drag reaction on the body
//! is $\sigma_k c_\tau f_k e_3$, $c_\tau = k_m/k_f$ (m), so
//! $$\lambda = \sum_k f_k,\quad \tau = \sum_k p_k\times(-f_k e_3) + c_\tau\sum_k \sigma_k f_k\, e_3,$$
//! i.e. $\tau_x = -\sum_k f_k p_{k,y}$ (roll), $\tau_y = \sum_k f_k p_{k,x}$ (pitch, nose up),
//! $\tau_z = c_\tau\sum_k\sigma_k f_k$ (nose right). The test `matches_core_mixer` checks this
//! against `smqt_core::mixer::Mixer::forward`.
//!
//! ## Motor dynamics
//! $T\dot f = \mathrm{sat}(u) - f$ with $\mathrm{sat}(u) = \min(\max(u, 0), f_{\max})$, discretised
//! exactly for a command held over the step: $f(t_0 + s) = c + (f(t_0) - c)\,e^{-s/T}$.
// Indexing several per-quadrotor arrays by one index reads clearer than zipped iterators.
#![allow(clippy::needless_range_loop)]

use smqt_core::model::QuadrotorParams;
use smqt_core::{Mat3, Real, Vec3};

/// Where rotor `k` is and which way it spins.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RotorGeometry {
    /// Rotor hub position, body frame FRD (m).
    pub position: Vec3,
    /// Yaw-reaction sign σₖ: the rotor's drag torque on the body is $\sigma_k c_\tau f_k e_3$.
    pub yaw_sign: Real,
}

/// The rotor geometry of a quadrotor with arm length `arm_length` (m); see the module table.
pub fn rotor_geometry(arm_length: Real) -> [RotorGeometry; 4] {
    let h = arm_length * core::f64::consts::FRAC_1_SQRT_2;
    let g = |x: Real, y: Real, yaw_sign: Real| RotorGeometry {
        position: Vec3::new(x, y, 0.0),
        yaw_sign,
    };
    [g(h, h, 1.0), g(-h, -h, 1.0), g(h, -h, -1.0), g(-h, h, -1.0)]
}

/// The 4×4 effectiveness matrix $A$ with $[\lambda; \tau_x; \tau_y; \tau_z] = A f$ (rows: N, N·m).
pub fn effectiveness(params: &QuadrotorParams) -> nalgebra::Matrix4<Real> {
    let geo = rotor_geometry(params.arm_length);
    let c = params.torque_per_thrust();
    let mut a = nalgebra::Matrix4::zeros();
    for (k, g) in geo.iter().enumerate() {
        a[(0, k)] = 1.0;
        a[(1, k)] = -g.position.y;
        a[(2, k)] = g.position.x;
        a[(3, k)] = g.yaw_sign * c;
    }
    a
}

/// Total thrust λ (N) and body torque τ (FRD, N·m, about the centre of mass) of 4 rotor thrusts (N).
#[inline]
pub fn thrust_and_torque(params: &QuadrotorParams, thrusts: &[Real; 4]) -> (Real, Vec3) {
    let h = params.arm_length * core::f64::consts::FRAC_1_SQRT_2;
    let c = params.torque_per_thrust();
    let [f0, f1, f2, f3] = *thrusts;
    let lambda = f0 + f1 + f2 + f3;
    let tau = Vec3::new(
        h * (-f0 + f1 + f2 - f3),
        h * (f0 - f1 + f2 - f3),
        c * (f0 + f1 - f2 - f3),
    );
    (lambda, tau)
}

/// Saturates a thrust command to $[0, f_{\max}]$ (N).
#[inline]
pub fn saturate(params: &QuadrotorParams, command: Real) -> Real {
    command.clamp(0.0, params.rotor_thrust_max)
}

/// First-order motor response held over one step: the thrust (N) `s` seconds after a step start
/// with thrust `f0` and saturated command `c`, $c + (f_0 - c)e^{-s/T}$.
///
/// The plant's own, with the platform's $e^x$: `smqt_core::motor` has the controller's model of
/// the same law with `libm`'s (`no_std`), which differs from it in the last bit for some
/// arguments (−0.2, −1/12, −1/3 among the usual $-\delta/T$; not −0.05 or −0.1, the shipped
/// presets'), so that the plant stays bit for bit what it was; the test
/// `the_controllers_thrust_lag_is_the_plants_rotors_summed` holds the two together.
#[inline]
pub fn thrust_after(f0: Real, c: Real, time_constant: Real, s: Real) -> Real {
    c + (f0 - c) * (-s / time_constant).exp()
}

/// Mean thrust (N) over a step of length `dt` of the response of [`thrust_after`]:
/// $c + (f_0 - c)\,\frac{T}{dt}(1 - e^{-dt/T})$ (the exact impulse divided by `dt`).
#[inline]
pub fn mean_thrust(f0: Real, c: Real, time_constant: Real, dt: Real) -> Real {
    let x = dt / time_constant;
    // (1 − e^{−x})/x, with a series below 1e-6 (error O(x³))
    let ratio = if x < 1e-6 {
        1.0 - 0.5 * x + x * x / 6.0
    } else {
        -(-x).exp_m1() / x
    };
    c + (f0 - c) * ratio
}

/// The 4 rotors of one quadrotor: the actual thrusts and the (saturated) commands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rotors {
    /// Actual rotor thrusts (N).
    pub thrust: [Real; 4],
    /// Saturated commands $\mathrm{sat}(u_k)$ (N), held until changed.
    pub command: [Real; 4],
}

impl Rotors {
    /// Rotors with actual thrusts `thrust` (saturated) and the same commands.
    pub fn new(params: &QuadrotorParams, thrust: &[Real; 4]) -> Self {
        let t = thrust.map(|f| saturate(params, f));
        Self {
            thrust: t,
            command: t,
        }
    }
    /// Sets the commands (N), saturated to $[0, f_{\max}]$. The caller checks finiteness.
    pub fn set_command(&mut self, params: &QuadrotorParams, command: &[Real; 4]) {
        self.command = command.map(|u| saturate(params, u));
    }
    /// Thrusts `s` seconds into a step that starts now (N).
    pub fn thrust_after(&self, params: &QuadrotorParams, s: Real) -> [Real; 4] {
        let mut out = [0.0; 4];
        for k in 0..4 {
            out[k] = thrust_after(
                self.thrust[k],
                self.command[k],
                params.motor_time_constant,
                s,
            );
        }
        out
    }
    /// Mean thrusts over a step of length `dt` that starts now (N).
    pub fn mean_over(&self, params: &QuadrotorParams, dt: Real) -> [Real; 4] {
        let mut out = [0.0; 4];
        for k in 0..4 {
            out[k] = mean_thrust(
                self.thrust[k],
                self.command[k],
                params.motor_time_constant,
                dt,
            );
        }
        out
    }
    /// Advances the motors by `dt` (s), exactly.
    pub fn advance(&mut self, params: &QuadrotorParams, dt: Real) {
        self.thrust = self.thrust_after(params, dt);
    }
}

/// Inertia (kg·m²) of a quadrotor about its swing axes (axes in its body x-y plane): the smaller
/// eigenvalue of the upper-left 2×2 block of `j`. Sizing a limit spring with it bounds the limit's
/// natural frequency from above.
pub(crate) fn swing_inertia(j: &Mat3) -> Real {
    let (a, b, c) = (j[(0, 0)], 0.5 * (j[(0, 1)] + j[(1, 0)]), j[(1, 1)]);
    0.5 * (a + c) - (0.25 * (a - c) * (a - c) + b * b).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use smqt_core::model::hummingbird;

    /// The controller's model of the rotors (`smqt_core::motor::ThrustLag`, one λ per quadrotor)
    /// against the plant's four rotors under the same held commands: the mean λ of each period
    /// and the λ at its end agree to round-off (1e-12 N: the two evaluate e^x with different
    /// libraries, libm and the platform's), also while a command saturates.
    #[test]
    fn the_controllers_thrust_lag_is_the_plants_rotors_summed() {
        let model = smqt_core::SmqtModel::new(smqt_core::ModelParams::<2>::s2qt_ideal()).unwrap();
        let params = model.params().quadrotors;
        let start = [[1.5, 1.6, 1.4, 1.5], [2.0, 1.0, 1.2, 1.8]];
        let mut rotors = [
            Rotors::new(&params[0], &start[0]),
            Rotors::new(&params[1], &start[1]),
        ];
        let mut lag = smqt_core::motor::ThrustLag::new(
            &model,
            core::array::from_fn(|i| rotors[i].thrust.iter().sum()),
            0.0,
        );
        let dt = 0.002;
        for k in 0..200 {
            let commands: [[Real; 4]; 2] = core::array::from_fn(|i| {
                core::array::from_fn(|j| {
                    2.0 + 1.5 * ((k as Real) * 0.05 + (i * 4 + j) as Real).sin()
                        + if k > 100 { 1e3 } else { 0.0 } * (j as Real - 1.5).signum().max(0.0)
                })
            });
            let mut saturated = [0.0; 2];
            let mut mean = [0.0; 2];
            for i in 0..2 {
                rotors[i].set_command(&params[i], &commands[i]);
                saturated[i] = rotors[i].command.iter().sum();
                mean[i] = rotors[i].mean_over(&params[i], dt).iter().sum();
                rotors[i].advance(&params[i], dt);
            }
            let t = k as Real * dt;
            lag.command(t, &saturated);
            let got = lag.mean_ahead(dt);
            for i in 0..2 {
                let end: Real = rotors[i].thrust.iter().sum();
                assert_relative_eq!(got[i], mean[i], epsilon = 1e-12);
                assert_relative_eq!(lag.at(t + dt)[i], end, epsilon = 1e-12);
            }
        }
    }

    #[test]
    fn closed_form_matches_effectiveness_matrix() {
        let p = hummingbird();
        let a = effectiveness(&p);
        let f = [1.0, 2.5, 0.3, 4.0];
        let (l, t) = thrust_and_torque(&p, &f);
        let v = a * nalgebra::Vector4::from(f);
        assert_relative_eq!(l, v[0], epsilon = 1e-14);
        assert_relative_eq!(t, Vec3::new(v[1], v[2], v[3]), epsilon = 1e-14);
        // invertible (a mixer exists)
        assert!(a.try_inverse().is_some());
    }

    /// The torque is Σ p_k × (−f_k e₃) + yaw reaction: compare with the cross products.
    #[test]
    fn torque_is_sum_of_rotor_moments() {
        let p = hummingbird();
        let f = [0.7, 1.9, 2.2, 0.1];
        let geo = rotor_geometry(p.arm_length);
        let mut tau = Vec3::zeros();
        for k in 0..4 {
            tau += geo[k].position.cross(&(-Vec3::z() * f[k]));
            tau += Vec3::z() * (geo[k].yaw_sign * p.torque_per_thrust() * f[k]);
        }
        assert_relative_eq!(thrust_and_torque(&p, &f).1, tau, epsilon = 1e-14);
        // front rotors (0 and 2) pitch the nose up (+y torque in FRD)
        let (_, t) = thrust_and_torque(&p, &[1.0, 0.0, 1.0, 0.0]);
        assert!(t.y > 0.0 && t.x.abs() < 1e-15);
    }

    #[test]
    fn matches_core_mixer() {
        let p = hummingbird();
        let m = smqt_core::mixer::Mixer::new(&p).unwrap();
        let f = [0.7, 1.9, 2.2, 0.1];
        let tt = m.forward(&f);
        let (l, t) = thrust_and_torque(&p, &f);
        assert_relative_eq!(l, tt.thrust, epsilon = 1e-14);
        assert_relative_eq!(t, tt.torque, epsilon = 1e-14);
        let geo = rotor_geometry(p.arm_length);
        for (g, q) in geo.iter().zip(m.rotor_positions().iter()) {
            assert_relative_eq!(g.position, *q, epsilon = 1e-15);
        }
    }

    #[test]
    fn motor_is_exact_first_order() {
        let p = hummingbird();
        let mut r = Rotors::new(&p, &[1.0; 4]);
        r.set_command(&p, &[3.0, -1.0, 100.0, f64::MAX]);
        assert_eq!(r.command, [3.0, 0.0, 5.0, 5.0]);
        // two half steps equal one full step
        let mut r2 = r;
        r.advance(&p, 0.01);
        r2.advance(&p, 0.005);
        r2.advance(&p, 0.005);
        for k in 0..4 {
            assert_relative_eq!(r.thrust[k], r2.thrust[k], epsilon = 1e-14);
        }
        // mean thrust = integral / dt (Simpson on a fine grid)
        let (f0, c, tc, dt) = (1.0, 3.0, 0.02, 0.01);
        let n = 1000;
        let h = dt / n as Real;
        let mut s = 0.0;
        for i in 0..=n {
            let w = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            s += w * thrust_after(f0, c, tc, i as Real * h);
        }
        assert_relative_eq!(
            mean_thrust(f0, c, tc, dt),
            s * h / 3.0 / dt,
            epsilon = 1e-12
        );
    }
}
