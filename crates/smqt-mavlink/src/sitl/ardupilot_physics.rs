//! smqt-sim's plant as the physics of N ArduCopter SITL instances (issue #25): PWM in, the
//! state each vehicle's sensors read out, one plant step per lock-step round
//! ([`super::lockstep`] decides when; [`super::ardupilot_server`] carries the packets).
//!
//! Conventions as in [`smqt_sim::plant`]: world NED with gravity $+g e_3$, bodies FRD, rotations
//! body → world, body rates in the body frame, SI units.
//!
//! ## PWM → rotor commands
//! Vehicle $i$'s servo outputs 1–4 are ArduCopter's quad-X motors 1–4 ([`super::ardupilot_json::QUAD_X`]: front right
//! CCW, rear left CCW, front left CW, rear right CW). [`QuadXMotors::rotor_thrust`] turns each PWM
//! into a thrust (N) on the motors' curve (`MOT_PWM_MIN/MAX`, `MOT_SPIN_MIN/MAX`,
//! `MOT_THST_EXPO` of [`MotorCurve`], the scenario's `rotor_thrust_max`). smqt-sim's rotors
//! ([`smqt_sim::actuator`]) are numbered as PX4's quad-x: 0 front right CCW, 1 rear left CCW,
//! 2 front left CW, 3 rear right CW — the same places and spins, so
//! [`PLANT_ROTOR_OF_MOTOR`] is the identity (the test `motor_order_rolls_pitches_and_yaws_the_plant`
//! checks it by the torque signs of the plant's own mixer map).
//!
//! ## Air density
//! The scenario's rotor thrusts are at sea-level density; at the vehicle's altitude
//! $z_i = z_{home} - p_{i,z}$ (NED $p_i$ from home) each PWM's thrust is $\sigma(z_i)$ times it
//! ([`super::atmosphere`]: the standard atmosphere, the one ArduPilot's SITL simulates its
//! barometer with), as a real rotor's. ArduCopter divides its outputs by its estimate of
//! $\sigma$; without this factor it would get $1/\sigma$ times the thrust it asked for.
//!
//! ## What each instance reads (its IMU on the constrained body)
//! Over a step of $\Delta t$ from state 0 to state 1, quadrotor $i$ (its IMU at its centre of
//! mass, which is also its joint point) reads
//! $$ a_i = \frac{v_{i,1} - v_{i,0}}{\Delta t}, \qquad
//!    f_{b,i} = \bar R_i^\top (a_i - g e_3), \qquad \omega_{b,i} = \omega_{i,1}, $$
//! with $\bar R_i$ the mid-step attitude (the slerp of $R_{i,0}$ and $R_{i,1}$ at ½). $a_i$ is the
//! acceleration of the quadrotor's own motion, so $f_{b,i}$ includes every force on it but
//! gravity: its rotors, its drag and the **joint reaction** of the tool. At rest (on the stand,
//! or hovering still) $a_i = 0$ and a level quadrotor reads $(0, 0, -g)$.
//!
//! *Accuracy.* $\Delta v/\Delta t$ is exactly the mean acceleration over the step, whatever the
//! integrator; it differs from the acceleration at the step's middle by
//! $\frac{\Delta t^2}{24}\,\ddot a$ and from the one at its end by $\frac{\Delta t}{2}\dot a$
//! (a jerk of 10 m/s³ at 1200 Hz: 4 mm/s²). Rotating it with $\bar R_i$ instead of the true
//! attitude along the step errs by $O(|\omega|^2 \Delta t^2)\,|a - g e_3|$ (1 rad/s at 1200 Hz:
//! under 1e-5 m/s²); with $R_{i,1}$ it would be $\frac{|\omega|\Delta t}{2}|a - g e_3|$
//! (4 mm/s²). For a constant acceleration (rest, free fall) both are exact to rounding.
//!
//! ## Motion capture
//! The scenario's sensors ([`smqt_sim::sensor`]: the mocap rate, noise, latency, all counted in
//! the scenario's physics steps $\Delta t_s$) are fed on the scenario's own grid
//! $k\,\Delta t_s$, whatever the frame rate: after each substep, every grid instant it passed is
//! sampled with the substep's end state (late by less than one substep, 0.83 ms at 1200-Hz
//! frames). SITL's frame rate is not constant — it reads its rate back from the reply's
//! timestamps and nudges it by 1 Hz a frame towards `SIM_RATE_HZ` (`SIM_JSON.cpp`), so the
//! rate in the packets can alternate by 1 Hz — and a cadence counted in substeps would drift with it.
//!
//! ## Phases
//! - **Held** (start, and after each touchdown): the tool stands still (on its stand at the
//!   scenario's initial pose, or where it touched down, at rest): the plant is not stepped, the
//!   physics time advances, every vehicle reads rest. It is released when the rotors lift:
//!   $\sum_i \lambda_i (R_i e_3)_z \ge k\, m g$ ($\lambda_i$ the sum of vehicle $i$'s
//!   commanded rotor thrusts), $k$ = [`LIFT_FRACTION`] on the stand (as `smqt sitl`), $k$ = 1
//!   on the ground (no less than the weight: a ground does not let a sinking tool go, and
//!   releasing it would touch down again at once); the plant is then rebuilt at the held state
//!   with its motors at the commanded thrusts (they spun up while held).
//! - **Flying**: each round sets the rotor commands, the scenario's disturbances at the step's
//!   start, and steps the plant by $\Delta t$ in the fewest equal substeps no longer than the
//!   scenario's physics step (the cone limit's stiffness is sized for it).
//! - **Touchdown**: the tool tip reached the ground plane ([`ArduPhysics::ground_z`],
//!   `ground_depth` below the initial tip) moving down: the plant is rebuilt at rest there →
//!   Held on the ground.
//! - **Crashed**: the plant failed (runaway, NaN): final, the reason is kept.

use smqt_core::{Rot3, SmqtModel, ToolState, Vec3};
use smqt_sim::config::RunConfig;
use smqt_sim::plant::{self, PlantInit, PlantState, RotorArray, SimError};
use smqt_sim::sensor::{MocapSample, Sensors};

use super::ardupilot_json::{PhysicsState, QuadXMotors, ServoPacket};
pub use super::plant::LIFT_FRACTION;

/// smqt-sim's rotor index of ArduCopter's quad-X motor `k` (servo output `k + 1`): the same
/// places and spins (module doc).
pub const PLANT_ROTOR_OF_MOTOR: [usize; 4] = [0, 1, 2, 3];

/// The motors' curve as ArduCopter is configured with (the launcher writes these parameters,
/// the physics inverts them: one source for both).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorCurve {
    /// `MOT_PWM_MIN`, `MOT_PWM_MAX` (µs).
    pub pwm_range: [f64; 2],
    /// `MOT_SPIN_MIN`, `MOT_SPIN_MAX`.
    pub spin: [f64; 2],
    /// `MOT_THST_EXPO`.
    pub expo: f64,
}

impl Default for MotorCurve {
    /// ArduCopter's defaults (`MOT_SPIN_MIN` 0.15, `MOT_SPIN_MAX` 0.95, `MOT_THST_EXPO` 0.65)
    /// with the PWM range 1000–2000 µs.
    fn default() -> Self {
        Self {
            pwm_range: [1000.0, 2000.0],
            spin: [0.15, 0.95],
            expo: 0.65,
        }
    }
}

impl MotorCurve {
    /// Checks the curve: PWM min < max, 0 ≤ spin min < spin max ≤ 1, expo in [−1, 1]; the
    /// message names the parameter.
    pub fn validate(&self) -> Result<(), String> {
        let [p0, p1] = self.pwm_range;
        if !(p0.is_finite() && p1.is_finite() && p0 < p1) {
            return Err(format!("MOT_PWM_MIN {p0} must be below MOT_PWM_MAX {p1}"));
        }
        let [s0, s1] = self.spin;
        if !(s0.is_finite() && s1.is_finite() && 0.0 <= s0 && s0 < s1 && s1 <= 1.0) {
            return Err(format!(
                "MOT_SPIN_MIN {s0} and MOT_SPIN_MAX {s1} must satisfy 0 <= min < max <= 1"
            ));
        }
        if !(self.expo.is_finite() && (-1.0..=1.0).contains(&self.expo)) {
            return Err(format!("MOT_THST_EXPO {} must be in [-1, 1]", self.expo));
        }
        Ok(())
    }

    /// The motor model of a quadrotor of `quad`'s rotors on this curve.
    pub fn motors(&self, quad: &smqt_core::model::QuadrotorParams) -> QuadXMotors {
        QuadXMotors {
            pwm_range: self.pwm_range,
            spin: self.spin,
            expo: self.expo,
            rotor_thrust_max: quad.rotor_thrust_max,
            arm_length: quad.arm_length,
            yaw_per_thrust: quad.torque_per_thrust(),
        }
    }
}

/// How the physics is set up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicsOptions {
    /// The motors' curve.
    pub motors: MotorCurve,
    /// Ground plane below the initial tool tip (m).
    pub ground_depth: f64,
    /// How the physics starts.
    pub start: Start,
    /// Home's altitude above mean sea level (m): the air the rotors push (module doc).
    pub home_altitude: f64,
}

/// The altitude (m above mean sea level) of ArduPilot's default SITL home, CMAC: the default air
/// (module doc, "Air density").
pub const DEFAULT_HOME_ALTITUDE: f64 = 584.0;

/// How the physics starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Start {
    /// On the stand (Held): what a SITL run uses.
    #[default]
    Held,
    /// Flying from the scenario's initial state, the motors at the hover thrusts (tests).
    Hovering,
    /// Flying, the motors stopped (tests: free fall).
    MotorsOff,
}

impl Default for PhysicsOptions {
    fn default() -> Self {
        Self {
            motors: MotorCurve::default(),
            ground_depth: super::plant::DEFAULT_GROUND_DEPTH,
            start: Start::Held,
            home_altitude: DEFAULT_HOME_ALTITUDE,
        }
    }
}

/// Where the physics is.
#[derive(Clone, Debug, PartialEq)]
pub enum PhysicsPhase {
    /// Standing still (stand or ground), waiting for the rotors to lift.
    Held,
    /// Standing on the ground after a touchdown.
    Landed,
    /// Stepped every round.
    Flying,
    /// The plant failed (final).
    Crashed(String),
}

/// What one round did.
#[derive(Clone, Debug, PartialEq)]
pub enum PhysicsEvent {
    /// Nothing new.
    None,
    /// Lifted off the stand or the ground.
    Released,
    /// The tip reached the ground plane (now held there).
    Touchdown,
    /// The plant failed.
    Crashed(String),
}

/// The physics of N ArduCopter instances: the scenario's plant, its motion capture, the
/// motors' PWM map and each vehicle's IMU.
pub struct ArduPhysics<const N: usize> {
    config: RunConfig<N>,
    /// The true model (the scenario's `[mismatch]` plant model when given).
    plant_model: SmqtModel<N>,
    /// The true tip from the model's centre of mass, tool frame (m).
    tip: Vec3,
    motors: [QuadXMotors; N],
    plant: Box<dyn plant::Plant<N>>,
    /// The scenario's sensors, fed on the scenario's physics grid (module doc).
    sensors: Sensors<N>,
    /// The next instant of that grid (s).
    sensor_next: f64,
    phase: PhysicsPhase,
    /// Physics time since start or reset (s).
    time: f64,
    /// The held state (Held), else the last stepped.
    state: PlantState<N>,
    /// Mean world acceleration of each quadrotor over the last step (m/s²).
    accel_world: [Vec3; N],
    /// Mid-step attitude of each quadrotor over the last step.
    mid_attitude: [Rot3; N],
    ground_z: f64,
    opts: PhysicsOptions,
    rounds: u64,
}

impl<const N: usize> ArduPhysics<N> {
    /// The physics of `config` (compiled from [`super::plant::sitl_scenario`]) with `opts`.
    pub fn new(config: RunConfig<N>, opts: PhysicsOptions) -> Result<Self, String> {
        opts.motors.validate()?;
        super::atmosphere::check_altitude(opts.home_altitude)?;
        if !(opts.ground_depth.is_finite() && opts.ground_depth > 0.0) {
            return Err(format!(
                "ground depth must be a positive number of metres (got {})",
                opts.ground_depth
            ));
        }
        let (plant_model, tool0, tip) = match &config.plant_model {
            Some(p) => (p.model, p.plant_tool(&config.initial_tool), p.tip),
            None => (config.model, config.initial_tool, config.model.tip()),
        };
        let params = plant_model.params();
        let motors = core::array::from_fn(|i| opts.motors.motors(&params.quadrotors[i]));
        let mut tool = tool0;
        if opts.start == Start::Held {
            tool.velocity = Vec3::zeros();
            tool.omega = Vec3::zeros();
        }
        let mut init = PlantInit::hover(&plant_model, tool);
        if opts.start == Start::MotorsOff {
            init.rotor_thrusts = [[0.0; 4]; N];
        }
        let plant = plant::build(config.engine, plant_model, &config.plant, &init)
            .map_err(|e| e.to_string())?;
        let state = plant.state();
        let mut me = Self {
            plant,
            plant_model,
            tip,
            motors,
            sensors: Sensors::new(&config.sensors, config.seed),
            sensor_next: config.timing.dt,
            phase: if opts.start == Start::Held {
                PhysicsPhase::Held
            } else {
                PhysicsPhase::Flying
            },
            time: 0.0,
            state,
            accel_world: [Vec3::zeros(); N],
            mid_attitude: core::array::from_fn(|i| state.quadrotors[i].attitude),
            ground_z: 0.0,
            opts,
            rounds: 0,
            config,
        };
        me.ground_z = me.tip_z(&state) + opts.ground_depth;
        // sample 0: the initial state (as smqt-sim's closed loop does)
        let seen = me.seen(&state);
        let force = me.config.disturbances.tip_force_at(0.0);
        me.sensors.on_physics_step(&seen, &force);
        Ok(me)
    }

    /// Back to the start (a restarted SITL): the plant rebuilt as [`ArduPhysics::new`] built it,
    /// time 0.
    pub fn reset(&mut self) -> Result<(), String> {
        *self = Self::new(self.config.clone(), self.opts)?;
        Ok(())
    }

    /// The tool tip's z (NED, m) in `s` (plant frame).
    fn tip_z(&self, s: &PlantState<N>) -> f64 {
        self.seen(s).tool.tip_position(&self.tip).z
    }

    /// The state as the model sees it (its tool frame at the model's centre of mass).
    fn seen(&self, s: &PlantState<N>) -> PlantState<N> {
        let mut s = *s;
        if let Some(p) = &self.config.plant_model {
            s.tool = p.model_tool(&s.tool);
        }
        s.time = self.time;
        s
    }

    /// Physics time (s).
    pub fn time(&self) -> f64 {
        self.time
    }
    /// The phase.
    pub fn phase(&self) -> &PhysicsPhase {
        &self.phase
    }
    /// The ground plane's z (NED, m).
    pub fn ground_z(&self) -> f64 {
        self.ground_z
    }
    /// Rounds taken.
    pub fn rounds(&self) -> u64 {
        self.rounds
    }
    /// The motor model of vehicle `i`.
    pub fn motors(&self, i: usize) -> Option<&QuadXMotors> {
        self.motors.get(i)
    }
    /// The plant's state (the held state while held), plant frame, physics time.
    pub fn state(&self) -> PlantState<N> {
        let mut s = self.state;
        s.time = self.time;
        s
    }
    /// The latest motion-capture sample (the scenario's rate, noise, latency).
    pub fn measured(&self) -> Option<&MocapSample<N>> {
        self.sensors.mocap()
    }
    /// The model.
    pub fn model(&self) -> &SmqtModel<N> {
        &self.config.model
    }

    /// The hover shares $\lambda_{h,i}$ (N) of the true model, and each as a thrust fraction of
    /// its four rotors (what ArduCopter's `MOT_THST_HOVER` estimates).
    pub fn hover_fractions(&self) -> [(f64, f64); N] {
        let l = plant::hover_thrusts(&self.plant_model);
        let q = &self.plant_model.params().quadrotors;
        core::array::from_fn(|i| (l[i], l[i] / q[i].thrust_max()))
    }

    /// The plant's rotor commands (N, plant order) of each vehicle's servo packet, in the air
    /// at each vehicle's altitude (module doc).
    pub fn rotor_commands(&self, packets: &[ServoPacket; N]) -> RotorArray<N> {
        let mut out = [[0.0; 4]; N];
        for (i, (o, p)) in out.iter_mut().zip(packets.iter()).enumerate() {
            let t = self.motors[i].rotor_thrusts(p);
            let sigma = self.density_ratio(i);
            for (k, &r) in PLANT_ROTOR_OF_MOTOR.iter().enumerate() {
                o[r] = sigma * t[k];
            }
        }
        out
    }

    /// $\sigma$ at vehicle `i`'s altitude (module doc).
    pub fn density_ratio(&self, i: usize) -> f64 {
        let down = self.state.quadrotors.get(i).map_or(0.0, |q| q.position.z);
        super::atmosphere::density_ratio(self.opts.home_altitude - down)
    }

    /// Do the commanded thrusts lift the held system (`fraction` of its weight, module doc)?
    fn lifts(&self, commands: &RotorArray<N>, fraction: f64) -> bool {
        let up: f64 = (0..N)
            .map(|i| {
                let l: f64 = commands[i].iter().sum();
                l * (self.state.quadrotors[i].attitude * Vec3::z()).z
            })
            .sum();
        up >= fraction * self.plant_model.mass_total() * self.plant_model.gravity()
    }

    /// Rebuilds the plant at rest in `s` with its motors at `commands`.
    fn rebuild_at_rest(&mut self, commands: &RotorArray<N>) -> Result<(), SimError> {
        let s = self.state;
        let init = PlantInit {
            tool: ToolState {
                velocity: Vec3::zeros(),
                omega: Vec3::zeros(),
                ..s.tool
            },
            quad_attitudes: core::array::from_fn(|i| s.quadrotors[i].attitude),
            quad_omegas: [Vec3::zeros(); N],
            rotor_thrusts: *commands,
        };
        self.plant = plant::build(
            self.config.engine,
            self.plant_model,
            &self.config.plant,
            &init,
        )?;
        self.state = self.plant.state();
        Ok(())
    }

    /// After a substep: the sensors take every instant $k\,\Delta t_s$ of the scenario's physics
    /// grid passed since the last call, each with `seen` (the state at the substep's end, at
    /// most one substep later than the instant) and the tip force `force`.
    fn sense(&mut self, seen: &PlantState<N>, force: &Vec3) {
        let dt_s = self.config.timing.dt;
        while self.sensor_next <= self.time + 1e-9 * dt_s {
            self.sensors.on_physics_step(seen, force);
            self.sensor_next += dt_s;
        }
    }

    /// One round of `dt` (s, > 0) with every vehicle's servo packet (module doc).
    pub fn step(&mut self, packets: &[ServoPacket; N], dt: f64) -> PhysicsEvent {
        if let PhysicsPhase::Crashed(why) = &self.phase {
            return PhysicsEvent::Crashed(why.clone());
        }
        if !(dt.is_finite() && dt > 0.0) {
            return self.crash(format!("step of {dt} s is not a positive time"));
        }
        self.rounds += 1;
        let commands = self.rotor_commands(packets);
        let substeps = (dt / self.config.timing.dt - 1e-9).ceil().max(1.0);
        let h = dt / substeps;
        let mut event = PhysicsEvent::None;
        let support = match self.phase {
            PhysicsPhase::Held => Some(LIFT_FRACTION),
            PhysicsPhase::Landed => Some(1.0),
            _ => None,
        };
        if let Some(fraction) = support {
            if self.lifts(&commands, fraction) {
                if let Err(e) = self.rebuild_at_rest(&commands) {
                    return self.crash(e.to_string());
                }
                self.phase = PhysicsPhase::Flying;
                event = PhysicsEvent::Released;
            } else {
                // at rest: a = 0; the sensors sample the held state
                for _ in 0..substeps as u64 {
                    self.time += h;
                    let seen = self.seen(&self.state);
                    self.sense(&seen, &Vec3::zeros());
                }
                self.accel_world = [Vec3::zeros(); N];
                self.mid_attitude = core::array::from_fn(|i| self.state.quadrotors[i].attitude);
                return event;
            }
        }
        let before = self.plant.state();
        if let Err(e) = self.plant.set_rotor_commands(&commands) {
            return self.crash(e.to_string());
        }
        for _ in 0..substeps as u64 {
            let dist = self.config.disturbances.input_at(self.time);
            if let Err(e) = self.plant.set_disturbance(&dist) {
                return self.crash(e.to_string());
            }
            if let Err(e) = self.plant.step(h) {
                return self.crash(e.to_string());
            }
            self.time += h;
            let contact = self.plant.tip_contact_force().unwrap_or_else(Vec3::zeros);
            let force = self.config.disturbances.tip_force_at(self.time) + contact;
            let seen = self.seen(&self.plant.state());
            self.sense(&seen, &force);
        }
        let after = self.plant.state();
        self.state = after;
        for i in 0..N {
            let (q0, q1) = (&before.quadrotors[i], &after.quadrotors[i]);
            self.accel_world[i] = (q1.velocity - q0.velocity) / dt;
            self.mid_attitude[i] = q0.attitude.slerp(&q1.attitude, 0.5);
        }
        let tool = self.seen(&after).tool;
        if tool.tip_position(&self.tip).z >= self.ground_z && tool.tip_velocity(&self.tip).z > 0.0 {
            if let Err(e) = self.rebuild_at_rest(&commands) {
                return self.crash(e.to_string());
            }
            // the ground stopped it: from this round on the vehicles read rest (the impact's
            // deceleration is not modelled)
            self.accel_world = [Vec3::zeros(); N];
            self.mid_attitude = core::array::from_fn(|i| self.state.quadrotors[i].attitude);
            self.phase = PhysicsPhase::Landed;
            return PhysicsEvent::Touchdown;
        }
        event
    }

    fn crash(&mut self, why: String) -> PhysicsEvent {
        self.phase = PhysicsPhase::Crashed(why.clone());
        PhysicsEvent::Crashed(why)
    }

    /// What vehicle `i`'s SITL reads now (module doc; `None` past N).
    pub fn vehicle_state(&self, i: usize) -> Option<PhysicsState> {
        let q = self.state.quadrotors.get(i)?;
        let g = self.plant_model.gravity();
        let f = self.mid_attitude[i].inverse() * (self.accel_world[i] - g * Vec3::z());
        let rq = nalgebra::UnitQuaternion::from_rotation_matrix(&q.attitude);
        let s = if rq.w < 0.0 { -1.0 } else { 1.0 };
        let held = matches!(self.phase, PhysicsPhase::Held | PhysicsPhase::Landed);
        let v = if held { Vec3::zeros() } else { q.velocity };
        let w = if held { Vec3::zeros() } else { q.omega };
        Some(PhysicsState {
            timestamp_s: self.time,
            gyro_frd: w.into(),
            accel_body_frd: f.into(),
            position_ned: q.position.into(),
            velocity_ned: v.into(),
            quaternion: [s * rq.w, s * rq.i, s * rq.j, s * rq.k],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use smqt_sim::scenario::builtin;

    /// The S2QT of `s2qt-rectangle`, no sensor noise, no air drag (so that free fall is g).
    fn physics(start: Start) -> ArduPhysics<2> {
        let mut s = builtin("s2qt-rectangle").unwrap();
        s.sensors.noise = false;
        let d = &mut s.disturbances.drag;
        (
            d.quad_linear,
            d.quad_quadratic,
            d.tool_linear,
            d.tool_quadratic,
        ) = (0.0, 0.0, 0.0, 0.0);
        let c = super::super::plant::sitl_scenario(s).compile().unwrap();
        let cfg = c.get::<2>().unwrap().clone();
        ArduPhysics::new(
            cfg,
            PhysicsOptions {
                start,
                ..PhysicsOptions::default()
            },
        )
        .unwrap()
    }

    fn packet(pwm: [u16; 4], count: u32) -> ServoPacket {
        let mut p = [0u16; 32];
        p[..4].copy_from_slice(&pwm);
        ServoPacket {
            frame_rate: 1200,
            frame_count: count,
            pwm: p,
            channels: 16,
        }
    }

    /// ArduCopter's motor order on the plant, by the plant's own map from rotor thrusts to body
    /// torque (`smqt_sim::actuator::thrust_and_torque`, an independent table): more thrust on
    /// the left motors (3 front left, 2 rear left) rolls right (+x), on the rear motors (2, 4)
    /// pitches down (−y), on the CW motors (3, 4) yaws left (−z). Each torque equals
    /// QuadXMotors' own wrench of the same PWM (two geometries agreeing).
    #[test]
    fn motor_order_rolls_pitches_and_yaws_the_plant() {
        let ph = physics(Start::Held);
        let quad = ph.plant_model.params().quadrotors[0];
        let torque_of = |pwm: [u16; 4]| {
            let c = ph.rotor_commands(&[packet(pwm, 1), packet(pwm, 1)]);
            let (l, tau) = smqt_sim::actuator::thrust_and_torque(&quad, &c[0]);
            let m = ph.motors(0).unwrap();
            // in the air at the vehicle's altitude (module doc, "Air density")
            let sigma = ph.density_ratio(0);
            let (l2, tau2) = m.body_wrench(&m.rotor_thrusts(&packet(pwm, 1)).map(|t| sigma * t));
            // the same sums in another order: a few ulps of N·m
            assert!((l - l2).abs() < 1e-12, "{l} {l2}");
            for k in 0..3 {
                assert!((tau[k] - tau2[k]).abs() < 1e-12, "{tau:?} {tau2:?}");
            }
            tau
        };
        let (lo, hi) = (1500, 1600);
        let roll_right = torque_of([lo, hi, hi, lo]);
        assert!(roll_right.x > 0.0 && roll_right.y.abs() < 1e-12 && roll_right.z.abs() < 1e-12);
        let pitch_down = torque_of([lo, hi, lo, hi]);
        assert!(pitch_down.y < 0.0 && pitch_down.x.abs() < 1e-12);
        let yaw_left = torque_of([lo, lo, hi, hi]);
        assert!(yaw_left.z < 0.0 && yaw_left.x.abs() < 1e-12 && yaw_left.y.abs() < 1e-12);
    }

    /// On the stand a level quadrotor reads (0, 0, −g) exactly, no rates, no velocity, and the
    /// time advances by the frame's step; idle PWM does not release it.
    #[test]
    fn held_vehicles_read_rest() {
        let mut ph = physics(Start::Held);
        let g = ph.plant_model.gravity();
        for k in 1..=5 {
            let ev = ph.step(&[packet([1000; 4], k), packet([1000; 4], k)], 1.0 / 1200.0);
            assert_eq!(ev, PhysicsEvent::None);
        }
        let s = ph.vehicle_state(0).unwrap();
        assert!((s.timestamp_s - 5.0 / 1200.0).abs() < 1e-15);
        // the initial attitude is level (identity): R^T(0 - g e3) = (0, 0, -g) exactly
        assert_eq!(s.accel_body_frd, [0.0, 0.0, -g]);
        assert_eq!(s.gyro_frd, [0.0; 3]);
        assert_eq!(s.velocity_ned, [0.0; 3]);
        assert_eq!(s.quaternion, [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(ph.phase(), &PhysicsPhase::Held);
        assert!(ph.measured().is_some());
    }

    /// Free fall (motors stopped, no air drag, started flying): every body falls with g, the
    /// joints carry nothing, so each IMU reads zero specific force (Newton: a = g e₃), the
    /// velocity is g t and the fall is rapier's semi-implicit Euler solution of it,
    /// g Δt² n(n+1)/2 after n steps (½ g t² + g Δt t / 2).
    /// Tolerances: Δv/Δt of velocities near 1 m/s rounds to a few ulps / Δt (2.2e-16 / 8.3e-4 s
    /// ≈ 3e-13 m/s² each); positions near 1.5 m, summed over 120 steps: 1e-12 m. (Measured:
    /// 5e-14 m/s², 4e-16 m/s.)
    #[test]
    fn free_fall_reads_zero_specific_force() {
        let mut ph = physics(Start::MotorsOff);
        let g = ph.plant_model.gravity();
        let z0 = ph.state().quadrotors[0].position.z;
        let dt = 1.0 / 1200.0;
        let n = 120u32;
        for k in 1..=n {
            assert_eq!(
                ph.step(&[packet([1000; 4], k), packet([1000; 4], k)], dt),
                PhysicsEvent::None
            );
        }
        let t = ph.time();
        for i in 0..2 {
            let s = ph.vehicle_state(i).unwrap();
            for a in s.accel_body_frd {
                assert!(a.abs() < 1e-12, "vehicle {i}: {:?}", s.accel_body_frd);
            }
            assert!(
                (s.velocity_ned[2] - g * t).abs() < 1e-12,
                "{:?}",
                s.velocity_ned
            );
        }
        let fell = ph.state().quadrotors[0].position.z - z0;
        let euler = g * dt * dt * f64::from(n) * f64::from(n + 1) / 2.0;
        assert!((fell - euler).abs() < 1e-12, "{fell} vs {euler}");
    }

    /// Hover with ArduCopter's PWM for each rotor's hover share (its forward formula, written in
    /// the test from AP_MotorsMulticopter's output): the plant barely moves and each level IMU
    /// reads (0, 0, −g) to what the 1-µs PWM quantisation allows. The thrust error per rotor is
    /// at most δ = ½ µs × T_max (1 + e)/((s₁ − s₀) · 1000 µs); the eight rotors' errors on the
    /// whole mass m give ≤ 8 δ / m; a quadrotor's own reading adds the tool's rotation, bounded
    /// here by the same again (factor 2).
    #[test]
    fn hover_reads_minus_g() {
        let mut ph = physics(Start::Hovering);
        let m = *ph.motors(0).unwrap();
        let pwm_of = |f_rotor: f64| {
            let f = f_rotor / m.rotor_thrust_max;
            let e = m.expo;
            let x = ((e - 1.0) + ((1.0 - e) * (1.0 - e) + 4.0 * e * f).sqrt()) / (2.0 * e);
            let a = m.spin[0] + (m.spin[1] - m.spin[0]) * x;
            (m.pwm_range[0] + (m.pwm_range[1] - m.pwm_range[0]) * a).round() as u16
        };
        let shares = ph.hover_fractions();
        // the air at the vehicles' altitude (584 m home): 1/σ times the sea-level thrust
        let p: [ServoPacket; 2] = core::array::from_fn(|i| {
            packet([pwm_of(shares[i].0 / 4.0 / ph.density_ratio(i)); 4], 1)
        });
        let g = ph.plant_model.gravity();
        let dt = 1.0 / 1200.0;
        for _ in 0..24 {
            ph.step(&p, dt);
        }
        let delta = 0.5 * m.rotor_thrust_max * (1.0 + m.expo) / ((m.spin[1] - m.spin[0]) * 1000.0);
        let tol = 2.0 * 8.0 * delta / ph.plant_model.mass_total();
        for i in 0..2 {
            let s = ph.vehicle_state(i).unwrap();
            let e = Vec3::from(s.accel_body_frd) - Vec3::new(0.0, 0.0, -g);
            assert!(
                e.norm() < tol,
                "vehicle {i}: {:?} (tol {tol})",
                s.accel_body_frd
            );
        }
    }

    /// Every rotor's thrust is σ at its vehicle's altitude times the sea-level curve's
    /// (module doc, "Air density"): the same PWM at a 2000-m home and at sea level differ by
    /// σ(2000 + h)/σ(h) (h the vehicle's height above home); a retired instance's motors-off
    /// frame gives no thrust.
    #[test]
    fn air_density_scales_every_rotor() {
        let at = |home_altitude: f64| {
            let mut s = builtin("s2qt-rectangle").unwrap();
            s.sensors.noise = false;
            let c = super::super::plant::sitl_scenario(s).compile().unwrap();
            ArduPhysics::new(
                c.get::<2>().unwrap().clone(),
                PhysicsOptions {
                    home_altitude,
                    ..PhysicsOptions::default()
                },
            )
            .unwrap()
        };
        let (sea, high) = (at(0.0), at(2000.0));
        let p = [packet([1500; 4], 1), packet([1600; 4], 1)];
        let (a, b) = (sea.rotor_commands(&p), high.rotor_commands(&p));
        let m = *sea.motors(0).unwrap();
        for i in 0..2 {
            let h = -sea.state.quadrotors[i].position.z;
            let want = super::super::atmosphere::density_ratio(2000.0 + h)
                / super::super::atmosphere::density_ratio(h);
            assert_eq!(
                sea.density_ratio(i),
                super::super::atmosphere::density_ratio(h)
            );
            for k in 0..4 {
                let sea_level = m.rotor_thrust(p[i].pwm[k]);
                assert!((a[i][k] - sea.density_ratio(i) * sea_level).abs() < 1e-12);
                assert!((b[i][k] / a[i][k] - want).abs() < 1e-12, "{i} {k}");
            }
        }
        assert!(b[0][0] < 0.83 * a[0][0]);
        let off = high.rotor_commands(&[ServoPacket::motors_off(); 2]);
        assert_eq!(off, [[0.0; 4]; 2]);
        assert!(ArduPhysics::new(
            sea.config.clone(),
            PhysicsOptions {
                home_altitude: 12_000.0,
                ..PhysicsOptions::default()
            }
        )
        .is_err());
    }

    /// The lift rule: just below LIFT_FRACTION of the weight the stand holds, at full thrust it
    /// releases, and then the plant flies up (negative z velocity).
    #[test]
    fn full_thrust_releases_and_climbs() {
        let mut ph = physics(Start::Held);
        let full = [packet([2000; 4], 1), packet([2000; 4], 1)];
        assert_eq!(ph.step(&full, 1.0 / 1200.0), PhysicsEvent::Released);
        for _ in 0..60 {
            ph.step(&full, 1.0 / 1200.0);
        }
        assert!(ph.vehicle_state(0).unwrap().velocity_ned[2] < 0.0);
        assert_eq!(ph.phase(), &PhysicsPhase::Flying);
        ph.reset().unwrap();
        assert_eq!(ph.phase(), &PhysicsPhase::Held);
        assert_eq!(ph.time(), 0.0);
    }

    /// A fall from the stand ends on the ground plane: one touchdown, then the vehicles read
    /// rest there (no release/touchdown chatter); thrust short of the weight does not lift it
    /// off the ground (k = 1 there), full thrust does.
    #[test]
    fn touchdown_holds_on_the_ground() {
        let mut ph = physics(Start::Held);
        let dt = 1.0 / 1200.0;
        let full = [packet([2000; 4], 1), packet([2000; 4], 1)];
        let idle = [packet([1000; 4], 1), packet([1000; 4], 1)];
        assert_eq!(ph.step(&full, dt), PhysicsEvent::Released);
        let mut events = Vec::new();
        // idle from 2.5 mm above the stand: 1 m down in about 0.45 s; 1 s is enough
        for _ in 0..1200 {
            let e = ph.step(&idle, dt);
            if e != PhysicsEvent::None {
                events.push((ph.time(), e));
            }
        }
        assert_eq!(events.len(), 1, "{events:?}");
        assert_eq!(events[0].1, PhysicsEvent::Touchdown);
        // (the round of the touchdown already reads rest, checked below after 1 s)
        assert_eq!(ph.phase(), &PhysicsPhase::Landed);
        let tip = ph.seen(&ph.state()).tool.tip_position(&ph.tip).z;
        // one step past the plane at most: |v| Δt ≈ 4.4 m/s / 1200 Hz ≈ 4 mm
        assert!(
            tip >= ph.ground_z() && tip - ph.ground_z() < 5e-3,
            "{tip} {}",
            ph.ground_z()
        );
        let g = ph.plant_model.gravity();
        let s = ph.vehicle_state(0).unwrap();
        assert_eq!(s.velocity_ned, [0.0; 3]);
        // level at touchdown (no torque in the fall): the rest reading
        for (a, b) in s.accel_body_frd.iter().zip([0.0, 0.0, -g]) {
            assert!((a - b).abs() < 1e-9, "{:?}", s.accel_body_frd);
        }
        // 97 % of the weight lifts off a stand, not off the ground
        let m = *ph.motors(0).unwrap();
        let w = ph.plant_model.mass_total() * g;
        let pwm = (1000..=2000)
            .find(|&p| 8.0 * m.rotor_thrust(p) >= 0.97 * w)
            .unwrap();
        assert!(8.0 * m.rotor_thrust(pwm) < w, "{pwm}");
        let near = [packet([pwm; 4], 1), packet([pwm; 4], 1)];
        assert_eq!(ph.step(&near, dt), PhysicsEvent::None);
        assert_eq!(ph.phase(), &PhysicsPhase::Landed);
        assert_eq!(ph.step(&full, dt), PhysicsEvent::Released);
    }

    /// The mocap keeps the scenario's cadence while SITL's frame rate alternates between 1199
    /// and 1200 Hz (as SITL's rate nudging can make it): consecutive samples are one mocap
    /// period apart to within one substep (each grid instant takes the state of the substep
    /// that passed it), over 1 s.
    #[test]
    fn mocap_keeps_its_cadence_when_the_frame_rate_moves() {
        let mut ph = physics(Start::Held);
        let period = ph.config.sensors.steps_per_sample as f64 * ph.config.timing.dt;
        let mut times: Vec<f64> = ph.measured().map(|m| m.time).into_iter().collect();
        for k in 0..1200u32 {
            let rate = if k % 2 == 0 { 1199u16 } else { 1200 };
            let mut p = [packet([1000; 4], k + 1), packet([1000; 4], k + 1)];
            for x in &mut p {
                x.frame_rate = rate;
            }
            ph.step(&p, 1.0 / f64::from(rate));
            let t = ph.measured().unwrap().time;
            if times.last() != Some(&t) {
                times.push(t);
            }
        }
        let h = 1.0 / 1199.0;
        for w in times.windows(2) {
            let gap = w[1] - w[0];
            assert!(
                (gap - period).abs() <= h + 1e-12,
                "gap {gap} vs {period}: {times:?}"
            );
        }
        // about 1 s / period samples after the first
        let n = (ph.time() / period).floor() as usize;
        let samples = times.len() - 1;
        assert!(
            samples + 1 >= n && samples <= n + 1,
            "{} vs {n}",
            times.len()
        );
    }
}
