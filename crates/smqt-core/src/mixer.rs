//! Rotor mixer of an X quadrotor: collective thrust $\lambda$ and body torque $\tau$ to four rotor
//! thrusts $f_1..f_4 \in [0, f_{\max}]$, with a documented saturation priority, and the inverse map
//! (rotor thrusts to $\lambda, \tau$) for simulators.
//!
//! ## Geometry (FRD body frame: x forward, y right, z down)
//! The rotors sit at `arm_length` $L$ from the centre, at azimuths measured from forward towards
//! right; with $d = L/\sqrt2$:
//!
//! | rotor | azimuth | position $(x, y)$ | place       | spin (seen from above) | yaw sign $s_j$ |
//! |-------|---------|-------------------|-------------|------------------------|----------------|
//! | 1     | +45°    | $(+d, +d)$        | front right | counter-clockwise      | +1             |
//! | 2     | −135°   | $(-d, -d)$        | rear left   | counter-clockwise      | +1             |
//! | 3     | −45°    | $(+d, -d)$        | front left  | clockwise              | −1             |
//! | 4     | +135°   | $(-d, +d)$        | rear right  | clockwise              | −1             |
//!
//! (the PX4 "quad x" numbering). Rotor $j$ pushes the body with $-f_j e_3$ (up) at $r_j$, so its
//! moment is $r_j \times (-f_j e_3) = f_j(-y_j, x_j, 0)$. A rotor spinning counter-clockwise seen
//! from above has its spin vector along $-e_3$; its drag reaction on the body is
//! $+k_m\varpi_j^2 e_3 = +c_\tau f_j e_3$ with $c_\tau = k_m/k_f$ (m)
//! ([`QuadrotorParams::torque_per_thrust`]); a positive $\tau_z$ (FRD) turns the nose right.
//! Hence the effectiveness map
//! $$\begin{bmatrix}\lambda\\ \tau_x\\ \tau_y\\ \tau_z\end{bmatrix} =
//! \begin{bmatrix}1 & 1 & 1 & 1\\ -d & d & d & -d\\ d & -d & d & -d\\ c_\tau & c_\tau & -c_\tau & -c_\tau
//! \end{bmatrix} f .$$
//! Its rows are orthogonal, so the inverse is
//! $f = \tfrac14\big(\lambda\,u_\lambda + \tfrac{\tau_x}{d}u_x + \tfrac{\tau_y}{d}u_y + \tfrac{\tau_z}{c_\tau}u_z\big)$
//! with $u_\lambda = (1,1,1,1)$, $u_x = (-1,1,1,-1)$, $u_y = (1,-1,1,-1)$, $u_z = (1,1,-1,-1)$.
//!
//! ## Saturation: thrust first, then roll/pitch, then yaw
//! 1. $\lambda$ is clamped to $[0, 4f_{\max}]$; the base $f^\lambda = \frac\lambda4 u_\lambda$ is then
//!    feasible and the total thrust is *never* given up beyond this clamp.
//! 2. The roll/pitch part $f^{xy}$ is scaled by the largest $\alpha\in [0, 1]$ for which *some* yaw
//!    scale $\beta\in [0, 1]$ gives $f^\lambda + \alpha f^{xy} + \beta f^z \in [0, f_{\max}]^4$. Scaling
//!    keeps the direction of $(\tau_x, \tau_y)$, which is what the thrust-direction controller needs.
//! 3. The yaw part $f^{z}$ is then scaled by the largest such $\beta$.
//!
//! This is the lexicographic maximum of $(\alpha, \beta)$ over a polygon of $[0, 1]^2$, in closed
//! form: each rotor bounds $\beta$ between two affine functions of $\alpha$ (or bounds $\alpha$ alone
//! when it has no yaw increment); $\alpha^*$ is the smallest root, in $[0, 1]$, of a lower bound
//! rising above an upper bound (at most 25 pairs), and $\beta^*$ the least upper bound at $\alpha^*$.
//! (Choosing $\alpha$ with the yaw set to zero would be simpler but wrong: some feasible requests,
//! e.g. one rotor alone, need their yaw to make the roll/pitch part fit.)
//!
//! When the request is feasible, $\alpha = \beta = 1$ and it is reproduced exactly. (The bounds
//! carry a slack of $10^{-12} f_{\max}$ so that rounding does not flag feasible requests; the final
//! clamp can therefore move $\lambda$ by at most $4\cdot10^{-12} f_{\max}$.) The result is
//! finally clamped to $[0, f_{\max}]$ (only rounding can move it) and the *achieved* $(\lambda, \tau)$
//! is computed from the returned rotor thrusts by the forward map. Non-finite request components
//! are replaced by 0 and flagged. Everything is allocation- and panic-free.

use core::fmt;

use crate::math;
use crate::model::QuadrotorParams;
use crate::{Real, Vec3};

/// Collective thrust and body torque of one quadrotor.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ThrustTorque {
    /// $\lambda$: collective thrust (N), along $-e_3$ of the body.
    pub thrust: Real,
    /// $\tau$: body torque, FRD body frame (N·m).
    pub torque: Vec3,
}

/// Why a mixer cannot be built; names the [`QuadrotorParams`] field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MixerError {
    /// The value must be finite and > 0.
    NonPositive {
        /// the field
        field: &'static str,
        /// its value
        value: Real,
    },
}

impl fmt::Display for MixerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            MixerError::NonPositive { field, value } => {
                write!(
                    f,
                    "{field}: must be positive and finite (got {})",
                    crate::shown::Num(value)
                )
            }
        }
    }
}

impl core::error::Error for MixerError {}

/// Azimuth of each rotor from the forward axis towards the right (rad), rotors 1..4.
pub const ROTOR_AZIMUTH: [Real; 4] = [
    core::f64::consts::FRAC_PI_4,
    -3.0 * core::f64::consts::FRAC_PI_4,
    -core::f64::consts::FRAC_PI_4,
    3.0 * core::f64::consts::FRAC_PI_4,
];

/// Yaw sign $s_j$ of each rotor: +1 counter-clockwise seen from above (reaction $+c_\tau f_j e_3$),
/// −1 clockwise.
pub const ROTOR_YAW_SIGN: [Real; 4] = [1.0, 1.0, -1.0, -1.0];

const U_X: [Real; 4] = [-1.0, 1.0, 1.0, -1.0];
const U_Y: [Real; 4] = [1.0, -1.0, 1.0, -1.0];
const U_Z: [Real; 4] = ROTOR_YAW_SIGN;

/// The geometry-dependent constants of one X quadrotor's mixer (computed once).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Mixer {
    /// $d = L/\sqrt2$: lever arm of each rotor about the x and y axes (m).
    lever: Real,
    /// $c_\tau = k_m / k_f$ (m).
    torque_per_thrust: Real,
    /// $f_{\max}$ per rotor (N).
    rotor_thrust_max: Real,
}

/// The result of [`Mixer::mix`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MixerOutput {
    /// $f_1..f_4$ (N), each in $[0, f_{\max}]$; numbering in the module doc.
    pub rotor_thrusts: [Real; 4],
    /// What these rotor thrusts produce (the forward map).
    pub achieved: ThrustTorque,
    /// True when anything of the request was given up ($\lambda$ clamped, $\alpha < 1$ or $\beta < 1$).
    pub saturated: bool,
    /// True when the requested $\lambda$ was outside $[0, 4 f_{\max}]$ and was clamped.
    pub thrust_clamped: bool,
    /// $\alpha$: the factor applied to the roll/pitch torque, in [0, 1].
    pub roll_pitch_scale: Real,
    /// $\beta$: the factor applied to the yaw torque, in [0, 1].
    pub yaw_scale: Real,
    /// A request component was NaN or infinite and was replaced by 0.
    pub non_finite_input: bool,
}

/// Relative slack of the rotor bounds in the scale computation, so that a request that is feasible
/// up to rounding (e.g. a rotor at exactly 0 N) is reported unsaturated; the final clamp removes it.
const BOUND_SLACK: Real = 1e-12;

/// An affine function $c_0 + c_1\alpha$.
#[derive(Clone, Copy)]
struct Affine(Real, Real);

/// The lexicographic scales $(\alpha, \beta)$ of the module doc for a feasible `base`, roll/pitch
/// increments `v` and yaw increments `w` (see the module doc, step 2–3).
fn priority_scales(base: &[Real; 4], v: &[Real; 4], w: &[Real; 4], f_max: Real) -> (Real, Real) {
    let slack = BOUND_SLACK * f_max;
    let (lower, upper) = (-slack, f_max + slack);
    // β bounds as affine functions of α: 4 rotors (at most one lower and one upper each) + [0, 1]
    let mut lo = [Affine(0.0, 0.0); 5];
    let mut hi = [Affine(1.0, 0.0); 5];
    let mut alpha_max: Real = 1.0;
    for ((((b, vj), wj), l), h) in base
        .iter()
        .zip(v.iter())
        .zip(w.iter())
        .zip(lo.iter_mut().skip(1))
        .zip(hi.iter_mut().skip(1))
    {
        if *wj == 0.0 {
            // a bound on α alone: lower ≤ b + α v ≤ upper
            if *vj > 0.0 {
                alpha_max = alpha_max.min(((upper - b) / vj).max(0.0));
            } else if *vj < 0.0 {
                alpha_max = alpha_max.min(((lower - b) / vj).max(0.0));
            }
            continue;
        }
        // lower ≤ b + α v + β w ≤ upper  ⇔  β between (lower − b − α v)/w and (upper − b − α v)/w
        let at_lower = Affine((lower - b) / wj, -vj / wj);
        let at_upper = Affine((upper - b) / wj, -vj / wj);
        if *wj > 0.0 {
            *l = at_lower;
            *h = at_upper;
        } else {
            *l = at_upper;
            *h = at_lower;
        }
    }
    // largest α with lo_j(α) ≤ hi_k(α) for every pair (each holds at α = 0)
    for l in lo.iter() {
        for h in hi.iter() {
            let c0 = l.0 - h.0;
            let c1 = l.1 - h.1;
            if c1 > 0.0 {
                alpha_max = alpha_max.min((-c0 / c1).max(0.0));
            }
        }
    }
    let alpha = alpha_max.clamp(0.0, 1.0);
    let beta = hi
        .iter()
        .fold(1.0 as Real, |m, h| m.min(h.0 + h.1 * alpha))
        .clamp(0.0, 1.0);
    (alpha, beta)
}

fn finite_or_zero(x: Real, flag: &mut bool) -> Real {
    if x.is_finite() {
        x
    } else {
        *flag = true;
        0.0
    }
}

impl Mixer {
    /// The mixer of `quad` (arm length, $k_m/k_f$, $f_{\max}$), validated.
    pub fn new(quad: &QuadrotorParams) -> Result<Self, MixerError> {
        let check = |field: &'static str, value: Real| {
            if value.is_finite() && value > 0.0 {
                Ok(value)
            } else {
                Err(MixerError::NonPositive { field, value })
            }
        };
        let arm = check("arm_length", quad.arm_length)?;
        check("rotor_thrust_coefficient", quad.rotor_thrust_coefficient)?;
        check("rotor_drag_coefficient", quad.rotor_drag_coefficient)?;
        let c = check("torque_per_thrust", quad.torque_per_thrust())?;
        let f_max = check("rotor_thrust_max", quad.rotor_thrust_max)?;
        Ok(Self {
            lever: arm * core::f64::consts::FRAC_1_SQRT_2,
            torque_per_thrust: c,
            rotor_thrust_max: f_max,
        })
    }

    /// $f_{\max}$ per rotor (N).
    pub fn rotor_thrust_max(&self) -> Real {
        self.rotor_thrust_max
    }

    /// $d = L/\sqrt2$ (m).
    pub fn lever(&self) -> Real {
        self.lever
    }

    /// $c_\tau = k_m/k_f$ (m).
    pub fn torque_per_thrust(&self) -> Real {
        self.torque_per_thrust
    }

    /// Rotor positions in the body frame (m), rotors 1..4.
    pub fn rotor_positions(&self) -> [Vec3; 4] {
        let d = self.lever;
        [
            Vec3::new(d, d, 0.0),
            Vec3::new(-d, -d, 0.0),
            Vec3::new(d, -d, 0.0),
            Vec3::new(-d, d, 0.0),
        ]
    }

    /// The forward (effectiveness) map: rotor thrusts (N) → $(\lambda, \tau)$. For simulators.
    pub fn forward(&self, f: &[Real; 4]) -> ThrustTorque {
        let mut thrust = 0.0;
        let mut torque = Vec3::zeros();
        let rows = U_X.iter().zip(U_Y.iter()).zip(U_Z.iter());
        for (fj, ((ux, uy), uz)) in f.iter().zip(rows) {
            thrust += fj;
            torque.x += ux * self.lever * fj;
            torque.y += uy * self.lever * fj;
            torque.z += uz * self.torque_per_thrust * fj;
        }
        ThrustTorque { thrust, torque }
    }

    /// Rotor thrusts for a request, saturated with the priority thrust > roll/pitch > yaw (module
    /// doc), and what they achieve.
    ///
    /// ```
    /// use approx::assert_relative_eq;
    /// use smqt_core::mixer::{Mixer, ThrustTorque};
    /// use smqt_core::{model::hummingbird, Vec3};
    ///
    /// let mixer = Mixer::new(&hummingbird()).unwrap(); // 0.17 m arms, 5 N rotors
    /// // feasible: reproduced exactly
    /// let out = mixer.mix(&ThrustTorque { thrust: 8.0, torque: Vec3::new(0.1, -0.05, 0.01) });
    /// assert!(!out.saturated);
    /// assert_relative_eq!(out.achieved.torque, Vec3::new(0.1, -0.05, 0.01), epsilon = 1e-12);
    /// // too much roll for 8 N: the thrust is kept, roll/pitch scaled down together
    /// let out = mixer.mix(&ThrustTorque { thrust: 8.0, torque: Vec3::new(2.0, 1.0, 0.0) });
    /// assert!(out.saturated);
    /// assert_relative_eq!(out.achieved.thrust, 8.0, epsilon = 1e-9);
    /// assert_relative_eq!(out.achieved.torque.x, 2.0 * out.achieved.torque.y, epsilon = 1e-12);
    /// assert!(out.rotor_thrusts.iter().all(|f| (0.0..=5.0).contains(f)));
    /// ```
    pub fn mix(&self, request: &ThrustTorque) -> MixerOutput {
        let f_max = self.rotor_thrust_max;
        let mut non_finite_input = false;
        let lambda = finite_or_zero(request.thrust, &mut non_finite_input);
        let tx = finite_or_zero(request.torque.x, &mut non_finite_input);
        let ty = finite_or_zero(request.torque.y, &mut non_finite_input);
        let tz = finite_or_zero(request.torque.z, &mut non_finite_input);

        let lambda_c = math::clamp(lambda, 0.0, 4.0 * f_max);
        let thrust_clamped = lambda_c != lambda;
        let base = [0.25 * lambda_c; 4];
        let (kx, ky, kz) = (
            0.25 * tx / self.lever,
            0.25 * ty / self.lever,
            0.25 * tz / self.torque_per_thrust,
        );
        let mut v_xy = [0.0; 4];
        let mut v_z = [0.0; 4];
        let rows = U_X.iter().zip(U_Y.iter()).zip(U_Z.iter());
        for ((vxy, vz), ((ux, uy), uz)) in v_xy.iter_mut().zip(v_z.iter_mut()).zip(rows) {
            *vxy = kx * ux + ky * uy;
            *vz = kz * uz;
        }
        // fast path: the unsaturated request already fits every rotor
        let fits = base
            .iter()
            .zip(v_xy.iter().zip(v_z.iter()))
            .all(|(b, (vxy, vz))| (0.0..=f_max).contains(&(b + vxy + vz)));
        let (alpha, beta) = if fits {
            (1.0, 1.0)
        } else {
            priority_scales(&base, &v_xy, &v_z, f_max)
        };
        let mut rotor_thrusts = base;
        for ((f, vxy), vz) in rotor_thrusts.iter_mut().zip(v_xy.iter()).zip(v_z.iter()) {
            *f = math::clamp(*f + alpha * vxy + beta * vz, 0.0, f_max);
        }
        // a rotor thrust can only be non-finite with non-finite parameters; keep the guarantee
        for f in rotor_thrusts.iter_mut() {
            if !f.is_finite() {
                *f = 0.0;
            }
        }
        MixerOutput {
            rotor_thrusts,
            achieved: self.forward(&rotor_thrusts),
            saturated: thrust_clamped || alpha < 1.0 || beta < 1.0,
            thrust_clamped,
            roll_pitch_scale: alpha,
            yaw_scale: beta,
            non_finite_input,
        }
    }
}

/// Rotor speed $\varpi_j = \sqrt{f_j / k_f}$ (rad/s) for a rotor thrust (N) ≥ 0; 0 for ≤ 0.
pub fn rotor_speed(quad: &QuadrotorParams, thrust: Real) -> Real {
    if thrust > 0.0 && quad.rotor_thrust_coefficient > 0.0 {
        math::sqrt(thrust / quad.rotor_thrust_coefficient)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::hummingbird;
    use proptest::prelude::*;

    fn mixer() -> Mixer {
        Mixer::new(&hummingbird()).unwrap()
    }

    /// Independent reference: sum the rotor forces $-f_j e_3$ at $r_j = L(\cos a_j, \sin a_j, 0)$ and
    /// their moments $r_j\times F_j$ plus the drag reactions $s_j c_\tau f_j e_3$.
    fn reference_wrench(q: &QuadrotorParams, f: &[f64; 4]) -> (f64, Vec3) {
        let mut force = Vec3::zeros();
        let mut moment = Vec3::zeros();
        for j in 0..4 {
            let a = ROTOR_AZIMUTH[j];
            let r = Vec3::new(a.cos(), a.sin(), 0.0) * q.arm_length;
            let fj = Vec3::new(0.0, 0.0, -f[j]);
            force += fj;
            moment += r.cross(&fj)
                + Vec3::z()
                    * (ROTOR_YAW_SIGN[j] * q.rotor_drag_coefficient / q.rotor_thrust_coefficient
                        * f[j]);
        }
        assert!(force.x == 0.0 && force.y == 0.0);
        (-force.z, moment)
    }

    fn rotor_thrusts() -> impl Strategy<Value = [f64; 4]> {
        [0.0..5.0f64, 0.0..5.0f64, 0.0..5.0f64, 0.0..5.0f64]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// Whatever is asked (including far outside the envelope), every rotor is in [0, f_max];
        /// the achieved (λ, τ) is the forward map of the returned rotor thrusts.
        #[test]
        fn never_exceeds_rotor_limits(
            lambda in -10.0..40.0f64, tx in -3.0..3.0f64, ty in -3.0..3.0f64, tz in -1.0..1.0f64
        ) {
            let m = mixer();
            let out = m.mix(&ThrustTorque { thrust: lambda, torque: Vec3::new(tx, ty, tz) });
            for f in out.rotor_thrusts {
                prop_assert!((0.0..=5.0).contains(&f), "{:?}", out.rotor_thrusts);
            }
            let (l, t) = reference_wrench(&hummingbird(), &out.rotor_thrusts);
            prop_assert!((l - out.achieved.thrust).abs() < 1e-12);
            prop_assert!((t - out.achieved.torque).norm() < 1e-12);
        }

        /// Feasible requests (made from random admissible rotor thrusts by the independent geometric
        /// reference) are reproduced exactly, unsaturated, with the same rotor thrusts.
        #[test]
        fn reproduces_feasible_requests(f in rotor_thrusts()) {
            let q = hummingbird();
            let m = mixer();
            let (lambda, tau) = reference_wrench(&q, &f);
            let out = m.mix(&ThrustTorque { thrust: lambda, torque: tau });
            prop_assert!(!out.saturated);
            prop_assert!((out.achieved.thrust - lambda).abs() < 1e-12);
            prop_assert!((out.achieved.torque - tau).norm() < 1e-12);
            for (a, b) in out.rotor_thrusts.iter().zip(f.iter()) {
                prop_assert!((a - b).abs() < 1e-12);
            }
            // forward agrees with the reference
            let fw = m.forward(&f);
            prop_assert!((fw.thrust - lambda).abs() < 1e-12 && (fw.torque - tau).norm() < 1e-12);
        }

        /// Priority: the thrust is kept whenever λ ∈ [0, 4 f_max]; roll/pitch are scaled together
        /// (direction kept) by a maximal α; yaw by β, and yaw is only reduced once roll/pitch are
        /// either fully achieved or at a rotor limit.
        #[test]
        fn saturation_keeps_thrust_then_roll_pitch(
            lambda in 0.0..20.0f64, tx in -2.0..2.0f64, ty in -2.0..2.0f64, tz in -0.5..0.5f64
        ) {
            let m = mixer();
            let tau = Vec3::new(tx, ty, tz);
            let out = m.mix(&ThrustTorque { thrust: lambda, torque: tau });
            prop_assert!((out.achieved.thrust - lambda).abs() < 1e-9);
            let a = out.roll_pitch_scale;
            let b = out.yaw_scale;
            prop_assert!((0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b));
            prop_assert!((out.achieved.torque.x - a * tx).abs() < 1e-9);
            prop_assert!((out.achieved.torque.y - a * ty).abs() < 1e-9);
            prop_assert!((out.achieved.torque.z - b * tz).abs() < 1e-9);
            // α is maximal: with thrust kept and no yaw, a slightly larger roll/pitch is infeasible
            if a < 1.0 - 1e-9 {
                let at = out.achieved.torque;
                let bigger = ThrustTorque { thrust: lambda, torque: Vec3::new(tx * (a + 1e-6), ty * (a + 1e-6), 0.0) };
                let o2 = m.mix(&bigger);
                prop_assert!(o2.saturated, "alpha {} not maximal ({:?})", a, at);
            }
            // β is maximal given α: some rotor that yaw pushes outward is at a bound
            if b < 1.0 - 1e-9 {
                let at_bound = out.rotor_thrusts.iter().zip(ROTOR_YAW_SIGN.iter()).any(|(f, s)| {
                    let dir = s * tz;
                    (dir > 0.0 && *f >= 5.0 - 1e-9) || (dir < 0.0 && *f <= 1e-9)
                });
                prop_assert!(at_bound, "{:?}", out);
            }
            // a feasible roll/pitch request is never reduced because of yaw
            let rp_only = m.mix(&ThrustTorque { thrust: lambda, torque: Vec3::new(tx, ty, 0.0) });
            if !rp_only.saturated {
                prop_assert!((a - 1.0).abs() < 1e-12);
            }
        }
    }

    /// Independent inverse: the 4×4 effectiveness matrix of the geometric reference, inverted by
    /// nalgebra.
    fn reference_rotor_thrusts(request: &[f64; 4]) -> [f64; 4] {
        let q = hummingbird();
        let mut b = nalgebra::Matrix4::<f64>::zeros();
        for j in 0..4 {
            let mut unit = [0.0; 4];
            unit[j] = 1.0;
            let (l, t) = reference_wrench(&q, &unit);
            b.set_column(j, &nalgebra::Vector4::new(l, t.x, t.y, t.z));
        }
        let f = b.try_inverse().unwrap() * nalgebra::Vector4::from_column_slice(request);
        [f[0], f[1], f[2], f[3]]
    }

    fn feasible(f: &[f64; 4]) -> bool {
        f.iter().all(|x| (-1e-9..=5.0 + 1e-9).contains(x))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        /// The lexicographic priority against a brute-force grid over (α, β) with the independent
        /// inverse: the returned scales are feasible, no feasible grid point has a larger α, and
        /// none with the returned α a larger β.
        #[test]
        fn priority_matches_brute_force(
            lambda in 0.0..20.0f64, tx in -1.5..1.5f64, ty in -1.5..1.5f64, tz in -0.3..0.3f64
        ) {
            let m = mixer();
            let out = m.mix(&ThrustTorque { thrust: lambda, torque: Vec3::new(tx, ty, tz) });
            let (a, b) = (out.roll_pitch_scale, out.yaw_scale);
            let f_of = |a: f64, b: f64| reference_rotor_thrusts(&[lambda, a * tx, a * ty, b * tz]);
            prop_assert!(feasible(&f_of(a, b)), "returned scales infeasible");
            let n = 200;
            let mut best_alpha: f64 = 0.0;
            for i in 0..=n {
                let ai = i as f64 / n as f64;
                if (0..=n).any(|k| feasible(&f_of(ai, k as f64 / n as f64))) {
                    best_alpha = best_alpha.max(ai);
                }
            }
            prop_assert!(a >= best_alpha - 1e-9, "alpha {} < grid {}", a, best_alpha);
            // (the returned scales are feasible, so α is at most the true maximum)
            let best_beta = (0..=n)
                .map(|k| k as f64 / n as f64)
                .filter(|bk| feasible(&f_of(a, *bk)))
                .fold(0.0f64, f64::max);
            prop_assert!(b >= best_beta - 1e-9, "beta {} < grid {}", b, best_beta);
        }
    }

    #[test]
    fn hover_and_pure_torques() {
        let m = mixer();
        let out = m.mix(&ThrustTorque {
            thrust: 8.0,
            torque: Vec3::zeros(),
        });
        assert_eq!(out.rotor_thrusts, [2.0; 4]);
        // positive roll (right side down) needs the left rotors (2, 3) up
        let out = m.mix(&ThrustTorque {
            thrust: 8.0,
            torque: Vec3::new(0.1, 0.0, 0.0),
        });
        let f = out.rotor_thrusts;
        assert!(f[1] > 2.0 && f[2] > 2.0 && f[0] < 2.0 && f[3] < 2.0);
        // positive pitch (nose up) needs the front rotors (1, 3) up
        let f = m
            .mix(&ThrustTorque {
                thrust: 8.0,
                torque: Vec3::new(0.0, 0.1, 0.0),
            })
            .rotor_thrusts;
        assert!(f[0] > 2.0 && f[2] > 2.0 && f[1] < 2.0 && f[3] < 2.0);
        // positive yaw (nose right) needs the counter-clockwise rotors (1, 2) up
        let f = m
            .mix(&ThrustTorque {
                thrust: 8.0,
                torque: Vec3::new(0.0, 0.0, 0.01),
            })
            .rotor_thrusts;
        assert!(f[0] > 2.0 && f[1] > 2.0 && f[2] < 2.0 && f[3] < 2.0);
    }

    #[test]
    fn extremes_and_bad_input() {
        let m = mixer();
        // thrust beyond 4 f_max: clamped, all rotors at f_max, no torque possible
        let out = m.mix(&ThrustTorque {
            thrust: 100.0,
            torque: Vec3::new(1.0, 0.0, 0.0),
        });
        assert!(out.saturated && out.thrust_clamped);
        for f in out.rotor_thrusts {
            assert!((f - 5.0).abs() < 1e-9);
        }
        assert!(out.roll_pitch_scale < 1e-9);
        // negative and zero thrust: all rotors off
        for l in [-3.0, 0.0] {
            let out = m.mix(&ThrustTorque {
                thrust: l,
                torque: Vec3::new(0.2, -0.1, 0.05),
            });
            // (up to the 1e-12 f_max bound slack)
            assert!(out.rotor_thrusts.iter().all(|f| *f < 1e-10), "{out:?}");
            assert!(out.achieved.torque.norm() < 1e-10);
        }
        // NaN components are replaced by 0 and flagged
        let out = m.mix(&ThrustTorque {
            thrust: 8.0,
            torque: Vec3::new(f64::NAN, 0.0, f64::INFINITY),
        });
        assert!(out.non_finite_input);
        assert_eq!(out.rotor_thrusts, [2.0; 4]);
        let out = m.mix(&ThrustTorque {
            thrust: f64::NAN,
            torque: Vec3::zeros(),
        });
        assert!(out.non_finite_input);
        assert_eq!(out.rotor_thrusts, [0.0; 4]);
    }

    #[test]
    fn validation_names_the_field() {
        let mut q = hummingbird();
        q.arm_length = 0.0;
        assert!(format!("{}", Mixer::new(&q).unwrap_err()).starts_with("arm_length"));
        let mut q = hummingbird();
        q.rotor_thrust_max = f64::NAN;
        assert!(format!("{}", Mixer::new(&q).unwrap_err()).starts_with("rotor_thrust_max"));
        let mut q = hummingbird();
        q.rotor_drag_coefficient = -1.0;
        assert!(format!("{}", Mixer::new(&q).unwrap_err()).starts_with("rotor_drag_coefficient"));
        let q = hummingbird();
        assert!((rotor_speed(&q, 5.0) - (5.0f64 / 6.1e-6).sqrt()).abs() < 1e-9);
        assert_eq!(rotor_speed(&q, -1.0), 0.0);
    }
}
