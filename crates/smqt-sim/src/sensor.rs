//! Sensors: motion-capture-like pose and velocity of the tool and of each quadrotor (at a set
//! rate, with seeded Gaussian noise and latency), onboard quadrotor attitude and rate (IMU, at the
//! attitude rate, noise only), and the measured tool-tip force for the controller's $f_e$ term.
//!
//! **Noise.** Zero-mean Gaussian, independent per component, from one ChaCha8 stream seeded with the
//! scenario seed; the draws happen in a fixed order (tool, then quadrotors in index order, then
//! force), so a seed fixes the whole series. Attitude noise is a small rotation in the body frame:
//! $\tilde R = R\exp(S(\eta))$, $\eta\sim N(0, \sigma^2 I)$ (rad).
//!
//! **Latency.** Motion-capture samples are taken every `physics / rate` physics steps and enter a
//! ring buffer; the controller sees the newest sample that is at least `latency` old (rounded to
//! whole physics steps). Before the first sample is that old, the oldest sample is returned.
//!
//! Conventions: world NED, body→world rotations, body-frame angular velocities, SI units.

use std::collections::VecDeque;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use smqt_core::so3;
use smqt_core::{Real, Rot3, ToolState, Vec3};

use crate::plant::{PlantState, QuadrotorState};

/// Noise standard deviations, in SI (rad for angles).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct NoiseStd {
    /// Position (m).
    pub position: Real,
    /// Velocity (m/s).
    pub velocity: Real,
    /// Attitude (rad).
    pub attitude: Real,
    /// Angular velocity (rad/s).
    pub omega: Real,
}

/// What the sensors need, in SI units and whole physics steps (compiled from a scenario's
/// `[sensors]` and `rates.physics`, `crate::scenario::compile`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorConfig {
    /// Master switch for every noise.
    pub noise: bool,
    /// Physics steps between motion-capture samples (≥ 1).
    pub steps_per_sample: u64,
    /// Motion-capture latency in physics steps.
    pub latency_steps: u64,
    /// Physics step (s).
    pub dt: Real,
    /// Motion-capture noise standard deviations.
    pub mocap_std: NoiseStd,
    /// Onboard (IMU) attitude noise std (rad).
    pub imu_attitude_std: Real,
    /// Onboard gyro noise std (rad/s).
    pub gyro_std: Real,
    /// Tip force sensor noise std (N).
    pub force_std: Real,
}

impl SensorConfig {
    /// Perfect sensing (no noise, no latency), one sample every `steps_per_sample` physics steps
    /// of `dt` (s).
    pub fn ideal(steps_per_sample: u64, dt: Real) -> Self {
        Self {
            noise: false,
            steps_per_sample: steps_per_sample.max(1),
            latency_steps: 0,
            dt,
            mocap_std: NoiseStd::default(),
            imu_attitude_std: 0.0,
            gyro_std: 0.0,
            force_std: 0.0,
        }
    }
}

/// One motion-capture measurement of every body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MocapSample<const N: usize> {
    /// Time the sample was taken (s).
    pub time: Real,
    /// The tool.
    pub tool: ToolState,
    /// The quadrotors.
    pub quadrotors: [QuadrotorState; N],
    /// Measured tip force (world, N).
    pub tip_force_world: Vec3,
}

/// The sensor suite of one run. Call [`Sensors::on_physics_step`] after every physics step; read
/// [`Sensors::mocap`] and [`Sensors::imu`] when the controllers run.
#[derive(Clone, Debug)]
pub struct Sensors<const N: usize> {
    rng: ChaCha8Rng,
    noise_on: bool,
    mocap_std: NoiseStd,
    imu_attitude_std: Real,
    gyro_std: Real,
    force_std: Real,
    steps_per_sample: u64,
    latency_steps: u64,
    dt: Real,
    buffer: VecDeque<(u64, MocapSample<N>)>,
    step: u64,
}

impl<const N: usize> Sensors<N> {
    /// Sensors for `config`, seeded with `seed`.
    pub fn new(config: &SensorConfig, seed: u64) -> Self {
        Self {
            // A distinct stream from any other consumer of the same seed.
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_5E45_0000_0001),
            noise_on: config.noise,
            mocap_std: config.mocap_std,
            imu_attitude_std: config.imu_attitude_std,
            gyro_std: config.gyro_std,
            force_std: config.force_std,
            steps_per_sample: config.steps_per_sample.max(1),
            latency_steps: config.latency_steps,
            dt: config.dt,
            buffer: VecDeque::new(),
            step: 0,
        }
    }

    fn gauss(&mut self, std: Real) -> Real {
        if !self.noise_on || std == 0.0 {
            return 0.0;
        }
        let z: f64 = StandardNormal.sample(&mut self.rng);
        z * std
    }

    fn gauss3(&mut self, std: Real) -> Vec3 {
        let x = self.gauss(std);
        let y = self.gauss(std);
        let z = self.gauss(std);
        Vec3::new(x, y, z)
    }

    fn noisy_rotation(&mut self, r: &Rot3, std: Real) -> Rot3 {
        let eta = self.gauss3(std);
        if eta == Vec3::zeros() {
            return *r;
        }
        so3::reorthonormalize(&(r * so3::exp(&eta)))
    }

    /// Records the state reached after physics step number `step_index` (0 = the initial state,
    /// 1 = after the first step, …) when it is a sampling instant. `tip_force_world` is the true
    /// force at the tip (world, N).
    #[allow(clippy::manual_is_multiple_of)] // MSRV 1.85
    pub fn on_physics_step(&mut self, state: &PlantState<N>, tip_force_world: &Vec3) {
        self.step += 1;
        if (self.step - 1) % self.steps_per_sample != 0 {
            return;
        }
        let s = self.mocap_std;
        let t = &state.tool;
        let tool = ToolState {
            position: t.position + self.gauss3(s.position),
            velocity: t.velocity + self.gauss3(s.velocity),
            attitude: self.noisy_rotation(&t.attitude, s.attitude),
            omega: t.omega + self.gauss3(s.omega),
        };
        let mut quadrotors = state.quadrotors;
        for q in quadrotors.iter_mut() {
            q.position += self.gauss3(s.position);
            q.velocity += self.gauss3(s.velocity);
            q.attitude = self.noisy_rotation(&q.attitude, s.attitude);
            q.omega += self.gauss3(s.omega);
        }
        let f = tip_force_world + self.gauss3(self.force_std);
        let sample = MocapSample {
            time: state.time,
            tool,
            quadrotors,
            tip_force_world: f,
        };
        let k = self.step - 1;
        self.buffer.push_back((k, sample));
        // Keep only what latency can still ask for (plus the newest eligible sample).
        while self.buffer.len() > 1 {
            let second = self.buffer[1].0;
            if second + self.latency_steps <= k {
                self.buffer.pop_front();
            } else {
                break;
            }
        }
    }

    /// The newest motion-capture sample at least `latency` old; `None` before the first sample.
    pub fn mocap(&self) -> Option<&MocapSample<N>> {
        let now = self.step.saturating_sub(1);
        self.buffer
            .iter()
            .rev()
            .find(|(k, _)| k + self.latency_steps <= now)
            .or_else(|| self.buffer.front())
            .map(|(_, s)| s)
    }

    /// Onboard (IMU) attitude and rate of quadrotor `i`, noise only (no latency), from the true
    /// state `q`.
    pub fn imu(&mut self, q: &QuadrotorState) -> (Rot3, Vec3) {
        let std = self.imu_attitude_std;
        let r = self.noisy_rotation(&q.attitude, std);
        let g = self.gyro_std;
        (r, q.omega + self.gauss3(g))
    }

    /// Latency in physics steps.
    pub fn latency_steps(&self) -> u64 {
        self.latency_steps
    }
    /// Physics steps between motion-capture samples.
    pub fn steps_per_sample(&self) -> u64 {
        self.steps_per_sample
    }
    /// Latency (s), after rounding to physics steps.
    pub fn latency(&self) -> Real {
        self.latency_steps as Real * self.dt
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(t: f64, x: f64) -> PlantState<2> {
        let q = QuadrotorState {
            position: Vec3::zeros(),
            velocity: Vec3::zeros(),
            attitude: Rot3::identity(),
            omega: Vec3::zeros(),
        };
        PlantState {
            time: t,
            tool: ToolState::at_rest(Vec3::new(x, 0.0, 0.0), Rot3::identity()),
            quadrotors: [q; 2],
            swing: [0.0; 2],
        }
    }

    #[test]
    fn latency_and_rate() {
        let config = SensorConfig {
            latency_steps: 8,
            ..SensorConfig::ideal(4, 1e-3)
        };
        let mut s = Sensors::<2>::new(&config, 0);
        assert_eq!(s.steps_per_sample(), 4);
        assert_eq!(s.latency_steps(), 8);
        for k in 0..40u64 {
            let t = k as f64 * 1e-3;
            s.on_physics_step(&state(t, t), &Vec3::zeros());
            let m = s.mocap().unwrap();
            // newest sample taken at a multiple of 4 steps and at least 8 steps old
            let expect = if k < 8 { 0 } else { ((k - 8) / 4) * 4 };
            assert!(
                (m.time - expect as f64 * 1e-3).abs() < 1e-12,
                "k={k} got {}",
                m.time
            );
            assert_eq!(m.tool.position.x, m.time);
        }
        assert!(s.buffer.len() <= 4);
    }

    #[test]
    fn noise_is_seeded_and_has_the_right_spread() {
        let position_std = 0.0005;
        let config = SensorConfig {
            noise: true,
            latency_steps: 5,
            mocap_std: NoiseStd {
                position: position_std,
                velocity: 0.005,
                attitude: 0.1f64.to_radians(),
                omega: 0.01,
            },
            ..SensorConfig::ideal(5, 1e-3)
        };
        let run = |seed| {
            let mut s = Sensors::<2>::new(&config, seed);
            let mut xs = Vec::new();
            for k in 0..20_000u64 {
                s.on_physics_step(&state(k as f64 * 1e-3, 0.0), &Vec3::zeros());
                if k % 5 == 0 {
                    xs.push(s.mocap().unwrap().tool.position.x);
                }
            }
            xs
        };
        let a = run(7);
        assert_eq!(a, run(7));
        assert_ne!(a, run(8));
        let n = a.len() as f64;
        let mean = a.iter().sum::<f64>() / n;
        let std = (a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!((std - position_std).abs() < 0.1 * position_std, "{std}");
    }

    #[test]
    fn ideal_sensors_are_exact() {
        let mut s = Sensors::<2>::new(&SensorConfig::ideal(1, 1e-3), 3);
        s.on_physics_step(&state(0.0, 1.5), &Vec3::new(1.0, 2.0, 3.0));
        let m = s.mocap().unwrap();
        assert_eq!(m.tool.position.x, 1.5);
        assert_eq!(m.tip_force_world, Vec3::new(1.0, 2.0, 3.0));
    }
}
