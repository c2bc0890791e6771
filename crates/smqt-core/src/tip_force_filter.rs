//! A first-order low-pass of the measured tip force before it is fed forward (the $f_e$ terms of
//! Theorems 1/2), as a force/torque sensor's own filter setting would do.
//!
//! With time constant $\tau$ (s) and the measurements' timestamps $t_k$, the filter is the exact
//! discretisation of $\tau\dot{\hat f} = f - \hat f$ with $f$ held between samples:
//! $$\hat f_k = \hat f_{k-1} + \alpha_k\,(f_k - \hat f_{k-1}),\qquad
//! \alpha_k = 1 - e^{-(t_k - t_{k-1})/\tau},\qquad \hat f_0 = f_0,$$
//! so it follows a constant force exactly, lags a ramp of rate $\dot f$ in steady state by
//! $T e^{-T/\tau}/(1 - e^{-T/\tau})\,\dot f \approx (\tau - T/2)\,\dot f$ ($T$ the sample period), and divides the variance of white sample noise by $(2-\alpha)/\alpha$ ($\approx 2\tau/T$ for
//! a sample period $T\ll\tau$: at $T$ = 5 ms and $\tau$ = 50 ms, noise std × 0.22).
//!
//! A measurement no newer than the last one (the same sample read twice, $t_k \le t_{k-1}$)
//! returns the current output and changes nothing. A non-finite measured force is passed through
//! unchanged, so the tool law refuses it as it does without the filter, and the state is kept
//! (one bad sample does not poison the filter); a non-finite timestamp is treated the same way.
//! Nothing allocates and nothing panics.

use crate::{math, Real, Vec3};

/// Why a [`TipForceFilter`] could not be built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TipForceFilterError {
    /// The time constant is not finite and > 0 (s).
    TimeConstant(Real),
}

impl core::fmt::Display for TipForceFilterError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::TimeConstant(t) => write!(
                f,
                "the tip-force filter's time constant must be finite and > 0 s, not {t}"
            ),
        }
    }
}

impl core::error::Error for TipForceFilterError {}

/// The filter of the module doc: its time constant and its state (the last time and output).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipForceFilter {
    time_constant: Real,
    state: Option<(Real, Vec3)>,
}

impl TipForceFilter {
    /// A filter of time constant `time_constant` (s, finite and > 0), empty (its first sample
    /// passes through).
    pub fn new(time_constant: Real) -> Result<Self, TipForceFilterError> {
        if !(time_constant.is_finite() && time_constant > 0.0) {
            return Err(TipForceFilterError::TimeConstant(time_constant));
        }
        Ok(Self {
            time_constant,
            state: None,
        })
    }

    /// The time constant τ (s).
    pub fn time_constant(&self) -> Real {
        self.time_constant
    }

    /// The filtered force (world, N) after the measurement `force` taken at `time` (s).
    pub fn update(&mut self, time: Real, force: Vec3) -> Vec3 {
        if !(time.is_finite() && math::all_finite(&force)) {
            return force;
        }
        let out = match self.state {
            None => force,
            Some((t, f)) if time <= t => return f,
            Some((t, f)) => {
                let alpha = 1.0 - math::exp(-(time - t) / self.time_constant);
                f + (force - f) * alpha
            }
        };
        self.state = Some((time, out));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_time_constant_is_refused() {
        for t in [0.0, -0.1, Real::NAN, Real::INFINITY] {
            assert!(TipForceFilter::new(t).is_err(), "{t}");
        }
    }

    /// Against closed forms: a step applied at t₀ gives y(t) = s(1 − e^{−t/τ}) at every sample (the
    /// continuous filter's response: the discretisation is exact for a held input), and a ramp
    /// of rate a is followed, in steady state, with the lag a T e/(1 − e), e = e^{−T/τ} (solve
    /// y_k = e y_{k−1} + (1 − e) a k T for y_k = a k T − L), ≈ a(τ − T/2).
    #[test]
    fn it_is_the_exact_step_response_and_lags_a_ramp_by_tau() {
        let tau = 0.05;
        let dt = 0.005;
        let mut f = TipForceFilter::new(tau).unwrap();
        assert_eq!(f.update(0.0, Vec3::zeros()), Vec3::zeros());
        let step = Vec3::new(2.0, -1.0, 0.5);
        for k in 1..=200 {
            let t = k as Real * dt;
            let y = f.update(t, step);
            let exact = step * (1.0 - math::exp(-t / tau));
            assert!((y - exact).norm() < 1e-14, "t {t}: {y} vs {exact}");
        }
        let mut f = TipForceFilter::new(tau).unwrap();
        let a = 3.0; // N/s
        let mut y = Vec3::zeros();
        for k in 0..=400 {
            let t = k as Real * dt;
            y = f.update(t, Vec3::new(a * t, 0.0, 0.0));
        }
        let lag = a * 400.0 * dt - y.x;
        let e = math::exp(-dt / tau);
        let exact_lag = a * dt * e / (1.0 - e);
        assert!((lag - exact_lag).abs() < 1e-9, "{lag} vs {exact_lag}");
        assert!(
            (lag - a * tau).abs() < a * dt,
            "lag {lag} ≈ a τ = {}",
            a * tau
        );
    }

    #[test]
    fn repeated_and_bad_samples_change_nothing() {
        let mut f = TipForceFilter::new(0.05).unwrap();
        f.update(0.0, Vec3::new(1.0, 0.0, 0.0));
        let y1 = f.update(0.01, Vec3::new(2.0, 0.0, 0.0));
        assert_eq!(f.update(0.01, Vec3::new(9.0, 9.0, 9.0)), y1);
        assert_eq!(f.update(0.005, Vec3::new(9.0, 9.0, 9.0)), y1);
        let nan = Vec3::new(Real::NAN, 0.0, 0.0);
        assert!(f.update(0.02, nan).x.is_nan());
        assert!(f.update(Real::NAN, Vec3::zeros()) == Vec3::zeros());
        let y2 = f.update(0.02, Vec3::new(2.0, 0.0, 0.0));
        let alpha = 1.0 - math::exp(-0.01 / 0.05);
        assert!((y2.x - (y1.x + alpha * (2.0 - y1.x))).abs() < 1e-15);
    }

    #[test]
    fn it_divides_white_noise_variance_as_derived() {
        // deterministic pseudo-random ±1 samples (a xorshift), variance 1: the filtered
        // variance is α²/(1 − e²) = α/(2 − α) in steady state. 200 000 samples with a
        // correlation time of 2τ/T = 20 samples are ≈ 10 000 independent ones: the estimate's
        // relative std is √(2/10 000) ≈ 1.4 %, so the bound is 5 % (3.5 σ)
        let (tau, dt) = (0.05, 0.005);
        let alpha = 1.0 - math::exp(-dt / tau);
        let mut f = TipForceFilter::new(tau).unwrap();
        let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
        let (mut sum2, mut n) = (0.0, 0.0);
        for k in 0..200_000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let u = if s & 1 == 0 { 1.0 } else { -1.0 };
            let y = f.update(k as Real * dt, Vec3::new(u, 0.0, 0.0));
            if k > 1000 {
                sum2 += y.x * y.x;
                n += 1.0;
            }
        }
        let var = sum2 / n;
        let expected = alpha / (2.0 - alpha);
        assert!((var / expected - 1.0).abs() < 0.05, "{var} vs {expected}");
    }
}
