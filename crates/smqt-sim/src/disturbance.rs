//! Disturbances at run time: trapezoidal tip-force pulses and wind (steady + discrete gusts), as
//! compiled from a scenario's `[disturbances]` (`crate::scenario::compile`). Drag coefficients
//! and the contact surface are plant options ([`crate::plant::PlantConfig`]).
//!
//! Every profile is a pure function of time $t$ (s). World frame NED, SI units.

use smqt_core::{Real, Vec3};

use crate::plant::DisturbanceInput;

/// A trapezoidal tip-force pulse: from 0 at `start` the force ramps linearly to `force` over
/// `ramp`, holds for `hold`, and ramps back to 0 over `ramp`:
/// $$f(t) = F\,s(t),\quad s = \begin{cases}(t - t_s)/\tau & t_s \le t < t_s + \tau\\ 1 & \text{held}\\
/// (t_e - t)/\tau & t_e - \tau \le t < t_e\\ 0 & \text{otherwise}\end{cases},\quad t_e = t_s + 2\tau + T_h.$$
/// `ramp = 0` is a step (Fig. 6 of the paper uses ramps of 0.5 s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipForcePulse {
    /// Start of the ramp-up $t_s$ (s).
    pub start: Real,
    /// Ramp time $\tau$ (s), ≥ 0.
    pub ramp: Real,
    /// Time at full force $T_h$ (s), > 0.
    pub hold: Real,
    /// The full force $F$ at the tool tip, world (N).
    pub force: Vec3,
}

impl TipForcePulse {
    /// The pulse's force at `t` (world, N).
    pub fn at(&self, t: Real) -> Vec3 {
        let t1 = self.start + self.ramp;
        let t2 = t1 + self.hold;
        let t3 = t2 + self.ramp;
        let s = if t < self.start || t >= t3 {
            0.0
        } else if t < t1 {
            (t - self.start) / self.ramp
        } else if t < t2 {
            1.0
        } else {
            (t3 - t) / self.ramp
        };
        self.force * s
    }
    /// End of the ramp-down $t_e$ (s).
    pub fn end(&self) -> Real {
        self.start + 2.0 * self.ramp + self.hold
    }
}

/// A discrete "1 − cos" gust:
/// $w(t) = \tfrac12 w_{peak}\left(1 - \cos\frac{2\pi (t - t_s)}{T}\right)$ on $[t_s, t_s + T]$, zero
/// outside (peak at mid-gust).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gust {
    /// Start time $t_s$ (s).
    pub start: Real,
    /// Duration $T$ (s), > 0.
    pub duration: Real,
    /// Peak wind velocity $w_{peak}$, world (m/s).
    pub peak: Vec3,
}

impl Gust {
    /// The gust's wind velocity at `t` (world, m/s).
    pub fn at(&self, t: Real) -> Vec3 {
        if t < self.start || t > self.start + self.duration {
            return Vec3::zeros();
        }
        let ph = 2.0 * core::f64::consts::PI * (t - self.start) / self.duration;
        self.peak * (0.5 * (1.0 - ph.cos()))
    }
}

/// Steady wind plus discrete gusts (world frame).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Wind {
    /// Steady wind velocity, world (m/s).
    pub steady: Vec3,
    /// Gusts, summed on top of the steady wind.
    pub gusts: Vec<Gust>,
}

impl Wind {
    /// Wind velocity at `t` (world, m/s).
    pub fn at(&self, t: Real) -> Vec3 {
        self.gusts.iter().fold(self.steady, |w, g| w + g.at(t))
    }
}

/// The prescribed disturbances of a run: tip-force pulses and wind.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Disturbances {
    /// Tip-force pulses (summed).
    pub tip_force: Vec<TipForcePulse>,
    /// Wind.
    pub wind: Wind,
}

impl Disturbances {
    /// Prescribed tip force at `t` (world, N); contact forces are the plant's.
    pub fn tip_force_at(&self, t: Real) -> Vec3 {
        self.tip_force
            .iter()
            .fold(Vec3::zeros(), |f, p| f + p.at(t))
    }
    /// Wind velocity at `t` (world, m/s).
    pub fn wind_at(&self, t: Real) -> Vec3 {
        self.wind.at(t)
    }
    /// The plant's disturbance inputs at `t`.
    pub fn input_at(&self, t: Real) -> DisturbanceInput {
        DisturbanceInput {
            tip_force_world: self.tip_force_at(t),
            wind_world: self.wind_at(t),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Trapezoid-rule integral of `f` over [a, b] with `n` intervals.
    fn integral(f: impl Fn(Real) -> Real, a: Real, b: Real, n: usize) -> Real {
        let h = (b - a) / n as Real;
        let inner: Real = (1..n).map(|k| f(a + k as Real * h)).sum();
        h * (0.5 * (f(a) + f(b)) + inner)
    }

    #[test]
    fn pulse_shape() {
        let p = TipForcePulse {
            start: 1.0,
            ramp: 0.5,
            hold: 2.0,
            force: Vec3::new(2.0, 0.0, -1.0),
        };
        assert_eq!(p.at(0.9), Vec3::zeros());
        assert_relative_eq!(p.at(1.25), p.force * 0.5, epsilon = 1e-12);
        assert_eq!(p.at(2.0), p.force);
        assert_relative_eq!(p.at(3.75), p.force * 0.5, epsilon = 1e-12);
        assert_eq!(p.at(p.end()), Vec3::zeros());
        assert_eq!(p.end(), 4.0);
    }

    #[test]
    fn pulse_impulse_is_the_trapezoid_area() {
        // ∫ f dt = F (T_h + τ): two triangles of area τ/2 and the hold.
        for (ramp, hold) in [(0.5, 2.0), (0.0, 1.5), (1.25, 0.25)] {
            let p = TipForcePulse {
                start: 0.3,
                ramp,
                hold,
                force: Vec3::new(2.0, -3.0, 0.5),
            };
            let exact = hold + ramp;
            let got = integral(|t| p.at(t).x, 0.0, p.end() + 1.0, 400_000) / p.force.x;
            // the trapezoid rule is exact on each linear piece; only the kinks cost O(h)
            assert!((got - exact).abs() < 1e-4, "ramp {ramp}: {got} vs {exact}");
        }
    }

    #[test]
    fn gust_is_one_minus_cos_with_the_closed_form_mean() {
        let g = Gust {
            start: 1.0,
            duration: 2.0,
            peak: Vec3::new(0.0, 6.0, 0.0),
        };
        assert_eq!(g.at(0.9), Vec3::zeros());
        assert_relative_eq!(g.at(2.0), g.peak, epsilon = 1e-12);
        assert_relative_eq!(g.at(1.5), g.peak * 0.5, epsilon = 1e-12);
        assert_eq!(g.at(3.1), Vec3::zeros());
        // ∫ ½ w (1 − cos(2π s/T)) ds over one gust = w T / 2
        let got = integral(|t| g.at(t).y, 0.0, 4.0, 100_000);
        assert!((got - 6.0 * 2.0 / 2.0).abs() < 1e-6, "{got}");
    }

    #[test]
    fn disturbances_sum_pulses_and_gusts() {
        let pulse = |start: Real, f: [Real; 3]| TipForcePulse {
            start,
            ramp: 0.0,
            hold: 2.0,
            force: Vec3::new(f[0], f[1], f[2]),
        };
        let d = Disturbances {
            tip_force: vec![pulse(1.0, [2.0, 0.0, 0.0]), pulse(2.0, [0.0, 0.0, -4.0])],
            wind: Wind {
                steady: Vec3::new(1.0, 0.0, 0.0),
                gusts: vec![Gust {
                    start: 1.0,
                    duration: 2.0,
                    peak: Vec3::new(0.0, 6.0, 0.0),
                }],
            },
        };
        assert_eq!(d.tip_force_at(0.5), Vec3::zeros());
        assert_eq!(d.tip_force_at(2.5), Vec3::new(2.0, 0.0, -4.0));
        assert_eq!(d.tip_force_at(3.5), Vec3::new(0.0, 0.0, -4.0));
        let i = d.input_at(2.0);
        assert_eq!(i.tip_force_world, Vec3::new(2.0, 0.0, -4.0));
        assert_relative_eq!(i.wind_world, Vec3::new(1.0, 6.0, 0.0), epsilon = 1e-12);
    }
}
