//! Thrust (N) ⇄ an autopilot's normalised thrust $u \in [0, 1]$, per vehicle.
//!
//! `SET_ATTITUDE_TARGET.thrust` is not a force: a vehicle's curve is its total thrust as a
//! function of that field *as its autopilot takes it*, in the one-parameter family
//!
//! $$ T(u) = T_{\max}\,\big((1-e)\,u + e\,u^2\big), \qquad 0 \le e \le 1. $$
//!
//! Both autopilots can linearise their motors on board with this same family (PX4 `THR_MDL_FAC`
//! in its output driver, ArduPilot `MOT_THST_EXPO` between `MOT_SPIN_MIN` and `MOT_SPIN_MAX`);
//! then `thrust` is already the thrust fraction and the curve here must be linear ($e = 0$), or
//! the exponent is applied twice. ArduPilot always linearises, so its vehicles' curves are
//! linear ([`crate::autopilot::Autopilot::thrust_is_linear`]); a PX4 with `THR_MDL_FAC` = 0
//! (its default) takes the motors' exponent here. The inverse is taken in the form that has no
//! cancellation at $e \to 0$ nor at $u \to 0$:
//!
//! $$ u(T) = \frac{2\tau}{(1-e) + \sqrt{(1-e)^2 + 4e\tau}}, \qquad \tau = T / T_{\max}. $$
//!
//! A vehicle's curve comes from the scenario's rotor model ([`ThrustCurve::expo`] with four rotors'
//! maximum thrust), from a hover calibration ([`ThrustCurve::from_hover`]: the throttle $u_h$
//! that holds the vehicle's own weight, and an exponent), or from a measured table
//! ([`ThrustCurve::table`], thrust-stand points, linear between them).
//!
//! Battery sag: at voltage $V$ the thrust at a given throttle scales about as $(V/V_0)^2$
//! ([`ThrustCurve::throttle_at_voltage`]); ArduPilot compensates on board (`MOT_BAT_VOLT_MAX`,
//! `MOT_BAT_VOLT_MIN`), PX4 only with `THR_MDL_FAC` plus its battery scale option. No flight-file
//! key enables it: `smqt fly` sends no voltage compensation of its own.
//!
//! Every conversion is allocation-free and total: non-finite input gives $u = 0$ (motors idle),
//! and $u$ is clamped to $[0, 1]$.

use core::fmt;
use smqt_core::shown::Num;

/// The most points of a [`ThrustCurve::table`].
pub const MAX_TABLE_POINTS: usize = 32;

/// A vehicle's thrust curve.
// The table variant is 520 bytes and the expo one 16: kept inline (no Box) because the setpoint
// tick that reads it allocates nothing and a curve is stored once per vehicle.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ThrustCurve {
    /// $T(u) = T_{\max}((1-e)u + e u^2)$.
    Expo {
        /// $T_{\max}$: total thrust at $u = 1$ (N).
        max_thrust_n: f64,
        /// $e \in [0, 1]$: the motors' exponent where the autopilot does not linearise them
        /// itself (module doc).
        expo: f64,
    },
    /// Measured points $(u_k, T_k)$, strictly increasing in both, linear between them; the first
    /// point is $(0, 0)$ (added if missing) and thrust above the last point is unreachable.
    Table {
        /// Throttle values $u_k$ (first `len` used).
        throttle: [f64; MAX_TABLE_POINTS],
        /// Thrust values $T_k$ (N).
        thrust_n: [f64; MAX_TABLE_POINTS],
        /// How many points are used (2..=[`MAX_TABLE_POINTS`]).
        len: usize,
    },
}

/// Why a thrust curve was refused; the message names the parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum CurveError {
    /// A parameter out of its range.
    Parameter {
        /// The parameter's name (as in a flight file).
        name: &'static str,
        /// What it must be.
        must_be: &'static str,
        /// The value given.
        value: f64,
    },
    /// A table that is not strictly increasing, too short or too long.
    Table(&'static str),
}

impl fmt::Display for CurveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CurveError::Parameter {
                name,
                must_be,
                value,
            } => write!(f, "`{name}` must be {must_be} (got {})", Num(*value)),
            CurveError::Table(why) => write!(f, "thrust table: {why}"),
        }
    }
}

impl std::error::Error for CurveError {}

fn check(
    name: &'static str,
    value: f64,
    ok: bool,
    must_be: &'static str,
) -> Result<(), CurveError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(CurveError::Parameter {
            name,
            must_be,
            value,
        })
    }
}

impl ThrustCurve {
    /// $T(u) = T_{\max}((1-e)u + e u^2)$: `max_thrust_n` > 0 (N), `expo` in [0, 1].
    pub fn expo(max_thrust_n: f64, expo: f64) -> Result<Self, CurveError> {
        check(
            "max_thrust",
            max_thrust_n,
            max_thrust_n > 0.0,
            "a positive number of newtons",
        )?;
        check("expo", expo, (0.0..=1.0).contains(&expo), "in [0, 1]")?;
        Ok(Self::Expo { max_thrust_n, expo })
    }

    /// The curve through a hover calibration: throttle `hover_throttle` $u_h \in (0, 1)$ holds
    /// `hover_thrust_n` $T_h$ (N, the vehicle's weight when it hovers alone), with exponent $e$:
    /// $T_{\max} = T_h / ((1-e)u_h + e u_h^2)$.
    pub fn from_hover(
        hover_throttle: f64,
        hover_thrust_n: f64,
        expo: f64,
    ) -> Result<Self, CurveError> {
        check(
            "hover_throttle",
            hover_throttle,
            hover_throttle > 0.0 && hover_throttle < 1.0,
            "in (0, 1)",
        )?;
        check(
            "hover_thrust",
            hover_thrust_n,
            hover_thrust_n > 0.0,
            "a positive number of newtons",
        )?;
        check("expo", expo, (0.0..=1.0).contains(&expo), "in [0, 1]")?;
        let shape = (1.0 - expo) * hover_throttle + expo * hover_throttle * hover_throttle;
        Self::expo(hover_thrust_n / shape, expo)
    }

    /// A measured table of `(throttle, thrust_n)` points, strictly increasing in both; $(0, 0)$ is
    /// prepended when the first throttle is above 0.
    pub fn table(points: &[(f64, f64)]) -> Result<Self, CurveError> {
        let mut throttle = [0.0; MAX_TABLE_POINTS];
        let mut thrust_n = [0.0; MAX_TABLE_POINTS];
        let mut len = 0;
        let starts_at_zero = points.first().is_some_and(|p| p.0 == 0.0);
        if !starts_at_zero {
            len = 1; // (0, 0)
        }
        if points.len() + len > MAX_TABLE_POINTS {
            return Err(CurveError::Table("more than 32 points"));
        }
        for &(u, t) in points {
            if !(u.is_finite() && t.is_finite() && (0.0..=1.0).contains(&u)) || t < 0.0 {
                return Err(CurveError::Table(
                    "every throttle must be in [0, 1] and every thrust finite and ≥ 0",
                ));
            }
            if len > 0 && (u <= throttle[len - 1] || t <= thrust_n[len - 1]) {
                return Err(CurveError::Table(
                    "throttle and thrust must both be strictly increasing",
                ));
            }
            throttle[len] = u;
            thrust_n[len] = t;
            len += 1;
        }
        if len < 2 {
            return Err(CurveError::Table(
                "at least one point above (0, 0) is needed",
            ));
        }
        Ok(Self::Table {
            throttle,
            thrust_n,
            len,
        })
    }

    /// The largest thrust the curve reaches, at $u = 1$ or at the table's last point (N).
    pub fn max_thrust_n(&self) -> f64 {
        match *self {
            ThrustCurve::Expo { max_thrust_n, .. } => max_thrust_n,
            ThrustCurve::Table { thrust_n, len, .. } => thrust_n[len - 1],
        }
    }

    /// $T(u)$ (N) for a throttle $u$, clamped to $[0, 1]$ (the table: to its range); a non-finite
    /// throttle gives 0.
    pub fn thrust_n(&self, u: f64) -> f64 {
        if !u.is_finite() {
            return 0.0;
        }
        match *self {
            ThrustCurve::Expo { max_thrust_n, expo } => {
                let u = u.clamp(0.0, 1.0);
                max_thrust_n * ((1.0 - expo) * u + expo * u * u)
            }
            ThrustCurve::Table {
                throttle,
                thrust_n,
                len,
            } => interpolate(&throttle[..len], &thrust_n[..len], u),
        }
    }

    /// $u(T)$: the throttle for a thrust `thrust_n` (N), clamped to $[0, 1]$; a non-finite or
    /// negative thrust gives 0.
    pub fn throttle(&self, thrust_n: f64) -> f64 {
        if !(thrust_n.is_finite() && thrust_n > 0.0) {
            return 0.0;
        }
        match *self {
            ThrustCurve::Expo { max_thrust_n, expo } => {
                let tau = (thrust_n / max_thrust_n).min(1.0);
                let a = 1.0 - expo;
                let d = a + libm_sqrt(a * a + 4.0 * expo * tau);
                if d > 0.0 {
                    (2.0 * tau / d).clamp(0.0, 1.0)
                } else {
                    0.0
                }
            }
            ThrustCurve::Table {
                throttle,
                thrust_n: t,
                len,
            } => interpolate(&t[..len], &throttle[..len], thrust_n),
        }
    }

    /// The throttle for `thrust_n` at battery voltage `voltage_v`, with the thrust at a given
    /// throttle scaling as $(V/V_0)^2$ from the curve's voltage `nominal_v` $V_0$: $u(T (V_0/V)^2)$.
    /// A non-finite or non-positive voltage leaves the thrust uncompensated.
    pub fn throttle_at_voltage(&self, thrust_n: f64, voltage_v: f64, nominal_v: f64) -> f64 {
        if voltage_v.is_finite() && voltage_v > 0.0 && nominal_v.is_finite() && nominal_v > 0.0 {
            let s = nominal_v / voltage_v;
            self.throttle(thrust_n * s * s)
        } else {
            self.throttle(thrust_n)
        }
    }
}

/// Linear interpolation of $y(x)$ through increasing `xs`, clamped to the ends.
fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let (Some(&x0), Some(&xn)) = (xs.first(), xs.last()) else {
        return 0.0;
    };
    if x <= x0 {
        return ys.first().copied().unwrap_or(0.0);
    }
    if x >= xn {
        return ys.last().copied().unwrap_or(0.0);
    }
    for ((xa, xb), (ya, yb)) in xs
        .iter()
        .zip(xs.iter().skip(1))
        .zip(ys.iter().zip(ys.iter().skip(1)))
    {
        if x <= *xb {
            return ya + (yb - ya) * (x - xa) / (xb - xa);
        }
    }
    ys.last().copied().unwrap_or(0.0)
}

fn libm_sqrt(x: f64) -> f64 {
    x.max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// $u(T(u)) = u$ over the whole range for several exponents. Reference: the forward map,
    /// exact polynomial; the inverse is a closed form, so round-off only: 1e-15 relative.
    #[test]
    fn expo_inverse_round_trips() {
        for &e in &[0.0, 0.1, 0.5, 0.9, 1.0] {
            let c = ThrustCurve::expo(34.0, e).unwrap();
            for k in 0..=1000 {
                let u = k as f64 / 1000.0;
                let back = c.throttle(c.thrust_n(u));
                assert!((back - u).abs() <= 2e-15, "e={e} u={u} back={back}");
            }
        }
    }

    /// The inverse against the textbook root of $e u^2 + (1-e) u - \tau = 0$, solved here by
    /// bisection (independent of the closed form); bisection to 1e-15 bounds the tolerance.
    #[test]
    fn expo_inverse_matches_bisection() {
        for &e in &[0.05, 0.3, 0.7, 1.0] {
            let c = ThrustCurve::expo(20.0, e).unwrap();
            for k in 1..200 {
                let t = 20.0 * k as f64 / 200.0;
                let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
                for _ in 0..80 {
                    let mid = 0.5 * (lo + hi);
                    if 20.0 * ((1.0 - e) * mid + e * mid * mid) < t {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                assert!((c.throttle(t) - 0.5 * (lo + hi)).abs() < 1e-14);
            }
        }
    }

    /// The hover calibration passes through its point: $T(u_h) = T_h$ (round-off).
    #[test]
    fn hover_calibration_passes_through_hover() {
        let c = ThrustCurve::from_hover(0.42, 1.5 * 9.81, 0.65).unwrap();
        assert!((c.thrust_n(0.42) - 1.5 * 9.81).abs() < 1e-13);
        assert!((c.throttle(1.5 * 9.81) - 0.42).abs() < 1e-15);
    }

    /// A table is linear between its points, and the inverse goes back; (0, 0) is prepended.
    #[test]
    fn table_interpolates_and_inverts() {
        let c = ThrustCurve::table(&[(0.2, 2.0), (0.6, 10.0), (1.0, 30.0)]).unwrap();
        assert_eq!(c.thrust_n(0.1), 1.0);
        assert!((c.thrust_n(0.4) - 6.0).abs() < 1e-15);
        assert!((c.throttle(20.0) - 0.8).abs() < 1e-15);
        assert_eq!(c.throttle(100.0), 1.0);
        assert_eq!(c.max_thrust_n(), 30.0);
    }

    /// Bad parameters are refused with their name; non-finite inputs never give NaN.
    #[test]
    fn bad_input_is_refused_or_idle() {
        let e = ThrustCurve::from_hover(1.2, 10.0, 0.5).unwrap_err();
        assert!(e.to_string().contains("hover_throttle"), "{e}");
        assert!(ThrustCurve::expo(f64::INFINITY, 0.5).is_err());
        assert!(ThrustCurve::expo(10.0, 1.5).is_err());
        assert!(ThrustCurve::table(&[(0.5, 3.0), (0.4, 4.0)]).is_err());
        let c = ThrustCurve::expo(10.0, 0.5).unwrap();
        assert_eq!(c.throttle(f64::NAN), 0.0);
        assert_eq!(c.throttle(-1.0), 0.0);
        assert_eq!(c.thrust_n(f64::NAN), 0.0);
        assert_eq!(c.throttle_at_voltage(5.0, f64::NAN, 16.8), c.throttle(5.0));
        // a sagging battery needs more throttle for the same thrust
        assert!(c.throttle_at_voltage(5.0, 14.0, 16.8) > c.throttle(5.0));
    }
}
