//! The closed loop of one run, one control period at a time: [`ClosedLoop`].
//!
//! This is the only place where a plant is stepped in closed loop. The runner
//! ([`crate::runner::run_scenario`]) is a loop around [`ClosedLoop::step`] with the scenario's own
//! controller; Python's `smqt.Simulation` calls the same entry with the scenario's controller, a
//! user wrench or user thrusts.
//!
//! ## One control period
//! A period is `control_div` physics steps of $\Delta t$ = 1 / physics rate (fewer for the last
//! period of a run whose duration is not a whole number of periods). Per physics step $k$
//! (time $t = k\,\Delta t$):
//! 1. the motion-capture sample (latency, noise) is read; there must be one;
//! 2. first step of the period only — the control half of the **tool tick**
//!    ([`crate::tick::Tick::control`]) on the measured tool state and the reference $y_d(t)$,
//!    $R_d(t)$, by the [`ToolCommand`]: the scenario's tool controller (Theorem 1 or 2) then its
//!    allocator, a given wrench through the same allocator, or given thrusts $\Gamma_i$ (no
//!    allocation); when the controller fails (a non-finite input) the allocator's safe command
//!    with status `Error`, and the run goes on;
//! 3. every `attitude_div` steps — **attitude tick**: per quadrotor, thrust-direction control on
//!    the onboard (IMU) attitude and rate and the measured tool attitude → $\lambda_i, \tau_i$ →
//!    mixer → 4 saturated rotor thrust commands → plant;
//! 4. first step of the period only — the **divergence bounds** on the plant's true state (tip
//!    error $|y - y_d|$ ≤ `max_tip_error`, tilt of $R_0 e_3$ from $R_d e_3$ ≤ `max_tilt`), then the
//!    tick's [`Frame`] ([`crate::tick::Tick::close`]); every `log_decimation`-th frame goes to
//!    the metrics and the recorder;
//! 5. the disturbances at $t$ (tip-force pulses, wind) are set, the plant steps by $\Delta t$, and
//!    the sensors sample the new state (with the prescribed tip force at $t + \Delta t$ plus the
//!    plant's contact force).
//!
//! What a frame holds and how the errors are defined (once, for every front end): [`crate::tick`].
//!
//! A failed period (divergence, plant or recorder error) returns the error; the loop is then
//! halted and every later [`ClosedLoop::step`] returns [`RunError::Halted`] naming the first
//! error. The recorder is given per call: the loop calls only [`Recorder::record`]; `begin`,
//! `note` and `finish` belong to whoever owns the recorder (the runner).
//!
//! **Determinism.** Everything but the solve time is a function of the run configuration and its
//! seed: one seeded ChaCha8 stream for the sensors, fixed iteration order, single-threaded physics.

use smqt_core::attitude::QuadAttitudeState;
use smqt_core::motor::ThrustLag;
use smqt_core::shown::{fixed, Num};
use smqt_core::stack::{AttitudeStack, Measurement, QuadTick};
use smqt_core::trajectory::Trajectory;
use smqt_core::{so3, Rot3, SmqtModel, Vec3};

use crate::config::RunConfig;
pub use crate::error::RunError;
use crate::metrics::Metrics;
use crate::plant::{self, JointLimitLog, Plant, PlantInit, PlantState, SimError};
use crate::record::{arr3, quat_wxyz, Frame, QuadFrame, Recorder};
use crate::sensor::{MocapSample, Sensors};
pub use crate::tick::{build_allocator, ToolCommand, ToolOutput};
use crate::tick::{Observed, Tick};

/// What a tool tick saw, for its divergence check and frame.
struct TickInputs<'a, const N: usize> {
    t: f64,
    measured: &'a MocapSample<N>,
    reference: &'a smqt_core::control::ToolReference,
    tip_force: Vec3,
    wind: Vec3,
}

/// One run's closed loop of N quadrotors: plant, sensors, disturbances, the scenario's tool
/// controller and allocator, the attitude loop and the metrics, stepped one control period per
/// [`ClosedLoop::step`].
pub struct ClosedLoop<const N: usize> {
    config: RunConfig<N>,
    tick: Tick<N>,
    attitude: AttitudeStack<N>,
    plant: Box<dyn Plant<N>>,
    sensors: Sensors<N>,
    /// Physics steps taken.
    k: u64,
    /// No physics step at or past this one (`None`: unbounded).
    end: Option<u64>,
    /// The plant's tip contact force after the last step (world, N).
    contact: Vec3,
    last_quads: Option<[QuadTick; N]>,
    /// The controller model's estimate of the thrusts the rotors produce (robust layer: the
    /// applied thrusts' magnitudes).
    thrust_lag: ThrustLag<N>,
    /// The first error, once a period failed: (time, message).
    halted: Option<(f64, String)>,
}

impl<const N: usize> ClosedLoop<N> {
    /// Builds the loop of `config`: its controller and allocator, the attitude loop, the plant at
    /// hover in `config.initial_tool`, and the sensors with their first sample. The loop ends
    /// after `config.timing.total_steps` physics steps (see [`ClosedLoop::without_end`]).
    pub fn new(config: RunConfig<N>) -> Result<Self, RunError> {
        let tick = Tick::new(&config)?;
        let attitude =
            AttitudeStack::new(&config.model, config.attitude.gains, config.attitude.yaw)
                .map_err(|e| RunError::Build(e.to_string()))?;
        // `[mismatch]`: the plant is the true model, its tool frame at the true centre of mass
        let (plant_model, plant_tool) = match &config.plant_model {
            Some(p) => (p.model, p.plant_tool(&config.initial_tool)),
            None => (config.model, config.initial_tool),
        };
        let init = PlantInit::hover(&plant_model, plant_tool);
        let plant = plant::build(config.engine, plant_model, &config.plant, &init)
            .map_err(RunError::Plant)?;
        let mut sensors = Sensors::<N>::new(&config.sensors, config.seed);
        sensors.on_physics_step(
            &seen(&config, plant.state()),
            &config.disturbances.tip_force_at(0.0),
        );
        Ok(Self {
            tick,
            attitude,
            plant,
            sensors,
            k: 0,
            end: Some(config.timing.total_steps),
            contact: Vec3::zeros(),
            last_quads: None,
            thrust_lag: ThrustLag::new(&config.model, plant::hover_thrusts(&config.model), 0.0),
            halted: None,
            config,
        })
    }

    /// The same loop without an end: every [`ClosedLoop::step`] is a whole control period, past
    /// the configured duration too (Python's `Simulation`).
    pub fn without_end(mut self) -> Self {
        self.end = None;
        self
    }

    /// One control period with the tool command `command` (see the module doc); frames of every
    /// `log_decimation`-th tick go to `recorder`. Returns this tick's frame, recorded or not.
    pub fn step(
        &mut self,
        command: ToolCommand<N>,
        recorder: &mut dyn Recorder,
    ) -> Result<Frame, RunError> {
        if let Some((time, what)) = &self.halted {
            return Err(RunError::Halted {
                time: *time,
                what: what.clone(),
            });
        }
        let result = self.period(&command, recorder);
        if let Err(e) = &result {
            let time = match e {
                RunError::Diverged { time, .. } => *time,
                _ => self.time(),
            };
            self.halted = Some((time, e.to_string()));
        }
        result
    }

    fn period(
        &mut self,
        command: &ToolCommand<N>,
        recorder: &mut dyn Recorder,
    ) -> Result<Frame, RunError> {
        let timing = self.config.timing;
        let steps = match self.end {
            Some(end) => end.saturating_sub(self.k).min(timing.control_div),
            None => timing.control_div,
        };
        if steps == 0 {
            return Err(RunError::Halted {
                time: self.time(),
                what: format!(
                    "the run's duration ({} s) is over",
                    Num(self.config.duration)
                ),
            });
        }
        let mut frame = None;
        for j in 0..steps {
            let t = self.time();
            let Some(measured) = self.sensors.mocap().copied() else {
                return Err(RunError::Diverged {
                    time: t,
                    what: "no sensor sample".into(),
                });
            };
            let reference = if j == 0 {
                let r = self.config.reference.sample(t);
                let lead = self.tick.lead();
                let r_law = if lead > 0.0 {
                    self.config.reference.sample(t + lead)
                } else {
                    r
                };
                let m = Measurement {
                    state: measured.tool,
                    time: measured.time,
                    tip_force_world: Some(measured.tip_force_world),
                };
                self.tick.control(command, t, &m, &r_law);
                Some(r)
            } else {
                None
            };
            // `k % n == 0` rather than `is_multiple_of` keeps the workspace MSRV (1.85).
            #[allow(clippy::manual_is_multiple_of)]
            if self.k % timing.attitude_div == 0 {
                // the thrusts were computed for the predicted attitude, when predicted
                let tool_attitude = self
                    .tick
                    .predicted_attitude()
                    .unwrap_or(measured.tool.attitude);
                self.attitude_tick(&tool_attitude, t)?;
            }
            let dist = &self.config.disturbances;
            let tip_force = dist.tip_force_at(t);
            let wind = dist.wind_at(t);
            if let Some(r) = &reference {
                let f = self.observe(
                    &TickInputs {
                        t,
                        measured: &measured,
                        reference: r,
                        tip_force,
                        wind,
                    },
                    recorder,
                )?;
                frame = Some(f);
            }
            self.physics_step(t, tip_force, wind)?;
        }
        // `steps ≥ 1`, and the first step made the frame.
        frame.ok_or_else(|| RunError::Build("a control period without a tool tick".into()))
    }

    /// The attitude tick: thrust-direction control and mixing on the IMU, rotor commands to the
    /// plant.
    fn attitude_tick(&mut self, tool_attitude: &Rot3, t: f64) -> Result<(), RunError> {
        let truth = self.plant.state();
        let mut quads = [QuadAttitudeState {
            attitude: Rot3::identity(),
            omega: Vec3::zeros(),
        }; N];
        for (q, s) in quads.iter_mut().zip(truth.quadrotors.iter()) {
            let (attitude, omega) = self.sensors.imu(s);
            *q = QuadAttitudeState { attitude, omega };
        }
        let qt = self
            .attitude
            .tick(self.tick.gammas(), tool_attitude, &quads);
        let mut commands = [[0.0; 4]; N];
        for (c, q) in commands.iter_mut().zip(qt.iter()) {
            *c = q.mixer.rotor_thrusts;
        }
        if self.config.robust.is_some() {
            // the thrusts as the quadrotors produce them, Γᵢ = λᵢ R₀ᵀ Rᵢ e₃ (their IMU attitudes;
            // λᵢ the mixer's achieved thrust through the motors' lag, its mean over the attitude
            // period), for the robust layer's history
            let period = self.config.timing.dt * self.config.timing.attitude_div as f64;
            self.thrust_lag
                .command(t, &qt.map(|q| q.mixer.achieved.thrust));
            let lambda = self.thrust_lag.mean_ahead(period);
            let mut applied = [Vec3::zeros(); N];
            for (i, (g, s)) in applied.iter_mut().zip(quads.iter()).enumerate() {
                *g = plant::thrust_in_tool(tool_attitude, &s.attitude, lambda[i]);
            }
            self.tick.record_applied(t, &applied);
        }
        self.plant
            .set_rotor_commands(&commands)
            .map_err(|e| RunError::Diverged {
                time: t,
                what: e.to_string(),
            })?;
        self.last_quads = Some(qt);
        Ok(())
    }

    /// Disturbances at `t`, one physics step, the sensors on the new state.
    fn physics_step(&mut self, t: f64, tip_force: Vec3, wind: Vec3) -> Result<(), RunError> {
        let dt = self.config.timing.dt;
        self.plant
            .set_disturbance(&plant::DisturbanceInput {
                tip_force_world: tip_force,
                wind_world: wind,
            })
            .map_err(|e| RunError::Diverged {
                time: t,
                what: e.to_string(),
            })?;
        self.plant.step(dt).map_err(|e| match e {
            SimError::Diverged { time, what } => RunError::Diverged { time, what },
            other => RunError::Plant(other),
        })?;
        self.contact = self.plant.tip_contact_force().unwrap_or_else(Vec3::zeros);
        let measured_force = self.config.disturbances.tip_force_at(t + dt) + self.contact;
        self.sensors
            .on_physics_step(&seen(&self.config, self.plant.state()), &measured_force);
        self.k += 1;
        Ok(())
    }

    /// The divergence bounds on the true state, then the tick's frame ([`Tick::close`]: recorded
    /// and pushed to the metrics every `log_decimation`-th tick).
    fn observe(
        &mut self,
        x: &TickInputs<'_, N>,
        recorder: &mut dyn Recorder,
    ) -> Result<Frame, RunError> {
        let truth = seen(&self.config, self.plant.state());
        let r = x.reference;
        let model = &self.config.model;
        let bounds = &self.config.bounds;
        let d = self
            .config
            .plant_model
            .as_ref()
            .map_or(model.tip(), |p| p.tip);
        let y = truth.tool.tip_position(&d);
        let e_y = y - r.tip_position;
        if !e_y.norm().is_finite() || e_y.norm() > bounds.max_tip_error {
            return Err(RunError::Diverged {
                time: x.t,
                what: format!(
                    "tip error {} m exceeds plant.max_tip_error = {} m",
                    fixed(e_y.norm(), 3),
                    Num(bounds.max_tip_error)
                ),
            });
        }
        let tilt = so3::angle_between_vectors(
            &(truth.tool.attitude * Vec3::z()),
            &(r.attitude * Vec3::z()),
        );
        if !tilt.is_finite() || tilt > bounds.max_tilt {
            return Err(RunError::Diverged {
                time: x.t,
                what: format!(
                    "tool tilt {} deg exceeds plant.max_tilt_deg = {} deg",
                    fixed(tilt.to_degrees(), 1),
                    Num(as_given_deg(bounds.max_tilt))
                ),
            });
        }
        let cones = model.cones();
        let true_cones = match &self.config.plant_model {
            Some(p) => p.model.cones(),
            None => cones,
        };
        let thrusts = self.plant.rotor_thrusts();
        let r0t = truth.tool.attitude.inverse();
        let qts = self.last_quads.as_ref();
        let gammas = self.tick.gammas();
        let quads = (0..N)
            .map(|i| {
                let s = &truth.quadrotors[i];
                let swing = truth.swing[i];
                let qt = qts.map(|q| q[i]);
                QuadFrame {
                    position_world: arr3(&s.position),
                    velocity_world: arr3(&s.velocity),
                    attitude: quat_wxyz(&s.attitude),
                    omega_body: arr3(&s.omega),
                    gamma_tool: arr3(&gammas[i]),
                    lambda_cmd: qt.map(|q| q.attitude.thrust).unwrap_or(0.0),
                    lambda: thrusts[i].iter().sum(),
                    thrust_axis_tool: arr3(&(r0t * (s.attitude * Vec3::z()))),
                    swing,
                    cone_margin: true_cones[i].half_angle - swing,
                    gamma_cone_margin: cones[i].margin(&gammas[i]),
                    rotor_thrusts: thrusts[i],
                    rotor_commands: qt.map(|q| q.mixer.rotor_thrusts).unwrap_or([0.0; 4]),
                    torque_cmd_body: qt.map(|q| arr3(&q.attitude.torque)).unwrap_or([0.0; 3]),
                }
            })
            .collect();
        let feedforward = self.tick.feeds_tip_force_forward();
        self.tick.close(
            Observed {
                t: x.t,
                tool: &truth.tool,
                tool_measured: &x.measured.tool,
                tip_offset: d,
                reference: r,
                quads,
                tip_force_world: x.tip_force + self.contact,
                tip_force_measured_world: feedforward.then_some(x.measured.tip_force_world),
                wind_world: x.wind,
            },
            recorder,
        )
    }

    /// Simulated time (s): physics steps taken × $\Delta t$.
    pub fn time(&self) -> f64 {
        self.k as f64 * self.config.timing.dt
    }
    /// Physics steps taken.
    pub fn physics_steps(&self) -> u64 {
        self.k
    }
    /// Tool ticks taken (recorded or not).
    pub fn tool_ticks(&self) -> u64 {
        self.tick.ticks()
    }
    /// True once the configured duration is simulated (never without an end).
    pub fn is_done(&self) -> bool {
        self.end.is_some_and(|end| self.k >= end)
    }
    /// The control period `control_div` × $\Delta t$ (s).
    pub fn control_period(&self) -> f64 {
        self.config.timing.control_div as f64 * self.config.timing.dt
    }
    /// The run configuration.
    pub fn config(&self) -> &RunConfig<N> {
        &self.config
    }
    /// The model.
    pub fn model(&self) -> &SmqtModel<N> {
        &self.config.model
    }
    /// The plant (true state, rotor thrusts, joint-limit log).
    pub fn plant(&self) -> &dyn Plant<N> {
        self.plant.as_ref()
    }
    /// The latest motion-capture sample (what a tool controller should use), if any yet.
    pub fn measured(&self) -> Option<&MocapSample<N>> {
        self.sensors.mocap()
    }
    /// The thrusts in use (tool frame, N); zero before the first tool tick.
    pub fn gammas(&self) -> &[Vec3; N] {
        self.tick.gammas()
    }
    /// What the last tool tick produced, `None` before the first.
    pub fn last_tool(&self) -> Option<&ToolOutput<N>> {
        self.tick.last()
    }
    /// Metrics of the recorded frames with `t ≥ pass.after` (0 without pass criteria) so far.
    pub fn metrics(&self) -> Metrics {
        self.tick.metrics()
    }
    /// Joint excursions and largest swings over every physics step so far.
    pub fn joint_limits(&self) -> &JointLimitLog<N> {
        self.plant.joint_limits()
    }
}

/// The plant's state as the rest of the loop sees it: with `[mismatch]`, the tool at the
/// controller's model centre of mass instead of the true one
/// ([`crate::config::PlantModel::model_tool`]); unchanged otherwise.
fn seen<const N: usize>(config: &RunConfig<N>, mut state: PlantState<N>) -> PlantState<N> {
    if let Some(p) = &config.plant_model {
        state.tool = p.model_tool(&state.tool);
    }
    state
}

/// An angle (rad) in degrees as a configured limit was written: rounded to 9 decimals, so that
/// 75° prints as "75", not "75.00000000000001".
fn as_given_deg(rad: f64) -> f64 {
    (rad.to_degrees() * 1e9).round() / 1e9
}

#[cfg(test)]
mod tests {
    //! The runner is a loop around [`ClosedLoop::step`]: its frames must be the frames of the
    //! loop stepped by hand, bit for bit (the independent reference here is the runner's own
    //! recorder output; the hand-stepped loop shares no code with the runner's loop body).
    use super::*;
    use crate::record::{AllocStatus, MemoryRecorder, NullRecorder};
    use crate::runner::{run_scenario, RunOptions};
    use crate::scenario::{builtin, builtin_names, Scenario};

    fn short(name: &str, duration: f64) -> Scenario {
        let mut s = builtin(name).unwrap();
        s.duration = duration;
        s
    }

    /// Frames equal bit for bit (Debug prints each f64 exactly: shortest round trip, -0 ≠ 0),
    /// except the wall-clock solve time.
    fn same_bits(a: &Frame, b: &Frame) -> bool {
        let mut a = a.clone();
        a.solve_time_ns = b.solve_time_ns;
        format!("{a:?}") == format!("{b:?}")
    }

    /// Steps the loop of `s` by hand with the scenario's controller until it is done.
    fn by_hand(s: &Scenario) -> (Vec<Frame>, Vec<Frame>, Result<(), String>) {
        let compiled = s.compile().unwrap();
        crate::with_run_config!(&compiled, N, c => {
            let mut lp = ClosedLoop::<N>::new(c.clone()).unwrap();
            let mut rec = MemoryRecorder::new();
            let mut all = Vec::new();
            let mut end = Ok(());
            while !lp.is_done() {
                match lp.step(ToolCommand::Controller, &mut rec) {
                    Ok(f) => all.push(f),
                    Err(e) => {
                        end = Err(e.to_string());
                        break;
                    }
                }
            }
            (rec.frames, all, end)
        }, else unreachable!())
    }

    fn runner(s: &Scenario) -> (Vec<Frame>, Result<(), String>) {
        let mut rec = MemoryRecorder::new();
        let r = run_scenario(s, &mut rec, &RunOptions::default());
        (rec.frames, r.map(|_| ()).map_err(|e| e.to_string()))
    }

    #[test]
    fn the_runner_is_the_loop_stepped_by_hand_for_every_builtin() {
        for name in builtin_names() {
            let s = short(name, 0.4);
            let (ours, all, end) = by_hand(&s);
            let (theirs, their_end) = runner(&s);
            assert_eq!(end, their_end, "{name}");
            assert_eq!(ours.len(), theirs.len(), "{name}");
            assert_eq!(ours.len(), 80, "{name}: 0.4 s at 200 Hz");
            for (a, b) in ours.iter().zip(&theirs) {
                assert!(same_bits(a, b), "{name}: frame {} differs", a.tick);
            }
            // decimation 1: every returned frame is the recorded one
            assert!(all.iter().zip(&ours).all(|(a, b)| same_bits(a, b)));
        }
    }

    #[test]
    fn decimation_and_a_partial_last_period_match_the_runner() {
        let mut s = short("s3qt-gust", 0.2033);
        s.rates.log_decimation = 3;
        s.engine = crate::plant::PlantKind::Reduced;
        let (ours, all, end) = by_hand(&s);
        let (theirs, their_end) = runner(&s);
        assert_eq!((end, their_end), (Ok(()), Ok(())));
        // 203 physics steps: 41 tool ticks (the last one with 3 steps), frames 0, 3, …, 39
        assert_eq!(all.len(), 41);
        assert_eq!(ours.len(), 14);
        assert_eq!(theirs.len(), 14);
        for (a, b) in ours.iter().zip(&theirs) {
            assert!(same_bits(a, b), "frame {} differs", a.tick);
        }
        for (i, f) in ours.iter().enumerate() {
            assert_eq!(f.tick, 3 * i as u64);
            assert!(same_bits(f, &all[3 * i]));
        }
    }

    #[test]
    fn a_diverging_loop_stops_where_the_runner_stops_and_stays_stopped() {
        // The true tool 20 times the controller's model (7 kg against 40 N of thrust): it falls
        // until the tip error passes its bound.
        let mut s = short("s2qt-rectangle", 5.0);
        s.mismatch = Some(crate::scenario::MismatchSpec {
            tool_mass_scale: 20.0,
            ..Default::default()
        });
        let (ours, _, end) = by_hand(&s);
        let (theirs, their_end) = runner(&s);
        let msg = end.unwrap_err();
        assert_eq!(Err(msg.clone()), their_end);
        assert!(msg.contains("plant.max_tip_error"), "{msg}");
        assert_eq!(ours.len(), theirs.len());
        assert!(ours.iter().zip(&theirs).all(|(a, b)| same_bits(a, b)));

        let compiled = s.compile().unwrap();
        let c = compiled.get::<2>().unwrap().clone();
        let mut lp = ClosedLoop::new(c).unwrap();
        let first = loop {
            if let Err(e) = lp.step(ToolCommand::Controller, &mut NullRecorder) {
                break e;
            }
        };
        let again = lp
            .step(ToolCommand::Controller, &mut NullRecorder)
            .unwrap_err();
        match (&first, &again) {
            (RunError::Diverged { time, what }, RunError::Halted { time: t2, what: w2 }) => {
                assert_eq!(time, t2);
                assert!(w2.contains(what.as_str()));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn given_thrusts_are_not_an_allocation() {
        let s = short("s3qt-pose", 0.05);
        let c = s.compile().unwrap().get::<3>().unwrap().clone();
        let mut lp = ClosedLoop::new(c).unwrap().without_end();
        let hover = lp.model().hover_wrench();
        let w = lp
            .step(ToolCommand::Wrench(hover), &mut NullRecorder)
            .unwrap();
        assert_eq!(w.alloc_status, AllocStatus::Optimal);
        // the allocation is timed (wall clock, ns resolution on the supported hosts)
        assert!(w.solve_time_ns > 0);
        let g = *lp.gammas();
        let f = lp.step(ToolCommand::Gammas(g), &mut NullRecorder).unwrap();
        assert_eq!(f.alloc_status, AllocStatus::Error);
        assert_eq!((f.alloc_iterations, f.solve_time_ns), (0, 0));
        assert_eq!(f.wrench_residual, [0.0; 6]);
        // the wrench of given thrusts is B Γ: here the hover wrench the allocator produced
        let bg = lp.model().wrench_of(&g).to_vector();
        assert_eq!(f.wrench_desired.to_vec(), bg.as_slice().to_vec());
        for (a, b) in f.wrench_desired.iter().zip(hover.to_vector().iter()) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
        // unbounded: stepping past the duration goes on
        for _ in 0..20 {
            lp.step(ToolCommand::Controller, &mut NullRecorder).unwrap();
        }
        assert!(lp.time() > 0.1 && !lp.is_done());
    }
}
