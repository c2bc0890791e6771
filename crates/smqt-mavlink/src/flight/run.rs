//! The real-time flight loop: per control period (1 / `flight.rate_hz`),
//! 1. read every vehicle link (heartbeat → status, `ATTITUDE_QUATERNION` → attitude and yaw,
//!    `SYS_STATUS` → battery, `COMMAND_ACK` → the machine) and the mocap link;
//! 2. step the [`Machine`] on what was observed (tip error and tilt of the previous tick's
//!    reference: one period of lag in the checks);
//! 3. the reference of the machine's plan (rest pose, ramps, the scenario's reference), and the
//!    control half of smqt-sim's one [`Tick`] (the scenario's tool controller and allocator) on
//!    the mocap state → $\Gamma_i$;
//! 4. when the machine streams: each vehicle's `SET_ATTITUDE_TARGET` ([`crate::setpoint`]);
//! 5. a heartbeat on every link at 1 Hz, and the tick's frame ([`Tick::close`], with the
//!    simulation's definitions) to the recorder; the mission's frames to the report's metrics.
//!
//! The rest pose is the measured tool pose when preflight passes; each vehicle holds the yaw
//! it had then ([`crate::setpoint::twist_yaw`] of its `ATTITUDE_QUATERNION`).
//!
//! **The log** has a simulation's channels: each frame's "true" tool state is the measured one
//! (a flight has no truth), a quadrotor's position is its joint point $x_0 + R_0 r_i$, its
//! actual thrust `lambda` is the commanded one (no rotor telemetry), rotor fields are zero.
//! Transitions and link counters are notes (`smqt summary` shows them). The `smqt.flight`
//! metadata record keeps the mocap clock's offset and the mission's span, so that a flight
//! against `smqt sitl -o` gets its true tip error (`smqt truth`, [`super::truth`]).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mavlink::dialects::common::MavMessage;
use smqt_core::control::ToolReference;
use smqt_core::motor::ThrustLag;
use smqt_core::robust::latency::LatencyEstimator;
use smqt_core::stack::Measurement;
use smqt_core::trajectory::Trajectory;
use smqt_core::{so3, Rot3, SmqtModel, ToolState, Vec3};
use smqt_sim::closed_loop::RunError;
use smqt_sim::metrics::{Metrics, MetricsAccumulator};
use smqt_sim::record::{arr3, quat_wxyz, NoteLevel, QuadFrame, Recorder};
use smqt_sim::scenario::RunConfig;
use smqt_sim::tick::{Observed, Tick, ToolCommand};

use super::config::Flight;
use super::links_log::{LinksMessage, MocapLink, VehicleLink, LINKS_CHANNEL, LINKS_RATE_HZ};
use super::machine::{Machine, Observation, Output, Phase, ReferencePlan, VehicleObservation};
use super::reference::{at_rest, ramp};
use super::truth::{FlightTiming, FLIGHT_METADATA};
use crate::autopilot::{attitude_stream_request, VehicleStatus};
use crate::link::{Framer, Link, LinkCounters, SigningKey};
use crate::mocap::{unit_quaternion, MavlinkMocap, MocapCounters, MocapSource};
use crate::setpoint::{set_attitude_target, twist_yaw, SetpointEncoder, VehicleTarget};

/// Why a flight could not run (a flight that ran and aborted is a [`FlightReport`]).
#[derive(Debug, thiserror::Error)]
pub enum FlyError {
    /// Setting up (scenario, controller, sockets, key).
    #[error("{0}")]
    Setup(String),
    /// The recorder failed.
    #[error(transparent)]
    Record(#[from] smqt_sim::record::RecordError),
}

/// What a flight did.
#[derive(Clone, Debug)]
pub struct FlightReport {
    /// The final phase's name (`done`, `aborted`).
    pub outcome: String,
    /// The abort reason, if aborted.
    pub abort_reason: Option<String>,
    /// Every transition `(t, from, to, reason)`.
    pub transitions: Vec<(f64, String, String, String)>,
    /// Control ticks run.
    pub ticks: u64,
    /// Setpoint ticks (each sends one message per vehicle).
    pub setpoint_ticks: u64,
    /// Measured mean control rate (Hz).
    pub rate_hz: f64,
    /// Ticks that started more than one period late.
    pub late_ticks: u64,
    /// Tip error RMS over the mission phase (m, measured), and its maximum.
    pub mission_tip_rms: Option<f64>,
    /// Largest tip error over the mission (m).
    pub mission_tip_max: Option<f64>,
    /// The metrics of the mission's frames, by smqt-sim's definitions (a simulation's, with the
    /// motion capture as the true state; `frames` = 0 when no mission tick ran).
    pub mission: Metrics,
    /// Per vehicle link counters.
    pub links: Vec<LinkCounters>,
    /// The mocap link's counters.
    pub mocap_link: LinkCounters,
    /// The mocap decoder's counters.
    pub mocap: MocapCounters,
    /// The log's `smqt.flight` record ([`super::truth`]): the mocap clock's offset and the
    /// mission's first and last frame times.
    pub timing: FlightTiming,
    /// Wall time (s).
    pub wall_s: f64,
}

/// Per vehicle, what its link said.
#[derive(Clone, Copy, Debug, Default)]
struct VehicleState {
    last_heartbeat: Option<f64>,
    last_attitude: Option<f64>,
    status: Option<VehicleStatus>,
    attitude: Option<(Rot3, Vec3)>,
    /// the attitude's measurement time on our clock (its `time_boot_ms` through the vehicle's
    /// [`LatencyEstimator`])
    attitude_time: Option<f64>,
    battery_v: Option<f64>,
}

/// The last [`RECENT`] entries of something, by time: the motors' lag states after each sent
/// command (acting from send time + actuation delay) and the mocap measurements, for the observer, which takes a
/// measurement only once the vehicles' attitudes cover its time (docs/ROBUST.md, "Latency in
/// flight"). A fixed ring: nothing allocated in the loop.
const RECENT: usize = 64;

#[derive(Clone, Copy)]
struct Recent<T: Copy> {
    ring: [(f64, T); RECENT],
    len: usize,
    next: usize,
}

impl<T: Copy> Recent<T> {
    fn new(fill: T) -> Self {
        Self {
            ring: [(f64::NEG_INFINITY, fill); RECENT],
            len: 0,
            next: 0,
        }
    }
    fn push(&mut self, t: f64, v: T) {
        if let Some(slot) = self.ring.get_mut(self.next) {
            *slot = (t, v);
        }
        self.next = (self.next + 1) % RECENT;
        self.len = (self.len + 1).min(RECENT);
    }
    /// The entries, oldest first.
    fn iter(&self) -> impl Iterator<Item = &(f64, T)> {
        let start = (self.next + RECENT - self.len) % RECENT;
        (0..self.len).filter_map(move |k| self.ring.get((start + k) % RECENT))
    }
    /// The newest entry's time (−∞ when empty).
    fn newest_time(&self) -> f64 {
        self.ring
            .get((self.next + RECENT - 1) % RECENT)
            .filter(|_| self.len > 0)
            .map_or(f64::NEG_INFINITY, |e| e.0)
    }
    /// The newest entry at or before `t`.
    fn at(&self, t: f64) -> Option<&T> {
        self.iter()
            .filter(|(at, _)| *at <= t)
            .last()
            .map(|(_, v)| v)
    }
}

/// Flies `flight`, recording to `recorder`; `stop` is raised by a signal (then the flight is
/// aborted and every vehicle lands), `stop_name` names it.
pub fn fly(
    flight: &Flight,
    recorder: &mut dyn Recorder,
    stop: &AtomicBool,
    stop_name: &dyn Fn() -> String,
    progress: &mut dyn FnMut(&str),
) -> Result<FlightReport, FlyError> {
    let compiled = flight
        .scenario
        .compile()
        .map_err(|e| FlyError::Setup(format!("scenario: {e}")))?;
    smqt_sim::with_run_config!(&compiled, N, c => fly_n::<N>(flight, c, recorder, stop, stop_name, progress), else Err(
        FlyError::Setup(smqt_sim::sizes::unsupported_message(compiled.quad_count()))
    ))
}

fn fly_n<const N: usize>(
    flight: &Flight,
    config: &RunConfig<N>,
    recorder: &mut dyn Recorder,
    stop: &AtomicBool,
    stop_name: &dyn Fn() -> String,
    progress: &mut dyn FnMut(&str),
) -> Result<FlightReport, FlyError> {
    let setup = |e: String| FlyError::Setup(e);
    let file = &flight.file;
    let f = &file.flight;
    let mut tick = Tick::new(config)
        .map_err(|e| setup(e.to_string()))?
        .every_frame();
    // the mocap samples' measurement times: the scenario's motion-capture latency is the floor
    // (docs/ROBUST.md, "Latency in flight"); 1e-4 s/s follows a crystal clock's drift
    let mut latency = LatencyEstimator::new(
        config.sensors.latency_steps as f64 * config.sensors.dt,
        1e-4,
    );
    // the observer (robust layer) takes a measurement once the vehicles' attitudes, hence the
    // thrusts they applied, cover its time; each vehicle's attitude stamp through its own
    // estimator, the link's least latency taken as the actuation delay (a symmetric link)
    let actuation_delay = config.robust.map_or(0.0, |r| r.actuation_delay);
    let observing = config.robust.is_some_and(|r| r.observer_gain > 0.0);
    if observing {
        tick.observe_apart();
    }
    let mut att_latency = [LatencyEstimator::new(actuation_delay, 1e-4); N];
    // the thrusts the rotors produce for what was sent (the model's motor lag, docs/ROBUST.md
    // "The applied thrusts"), and its state after each tick's command, for the observer
    let mut sent_lag = ThrustLag::new(&config.model, [0.0; N], 0.0);
    let mut sent_lags: Recent<ThrustLag<N>> = Recent::new(sent_lag);
    let mut measurements: Recent<Measurement> = Recent::new(Measurement {
        state: ToolState::at_rest(Vec3::zeros(), Rot3::identity()),
        time: f64::NEG_INFINITY,
        tip_force_world: None,
    });
    // the time of the last thrusts measured into the history, of the last measurement observed
    let (mut applied_until, mut observed_until) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    // read once, when the flight file was validated (config.rs): the one key read
    let key: Option<SigningKey> = flight.key.clone();
    let framer = || {
        let fr = Framer::new(f.system_id, f.component_id);
        match &key {
            Some(k) => fr.with_signing(k.clone(), 0),
            None => fr,
        }
    };
    let mut links = Vec::with_capacity(N);
    for (i, (v, ep)) in file.vehicles.iter().zip(&flight.endpoints).enumerate() {
        let t = ep
            .open()
            .map_err(|e| setup(format!("vehicles[{i}].url {}: {e}", v.url)))?;
        links.push(Link::new(t, framer(), v.system_id, key.clone()));
    }
    let mocap_transport = flight
        .mocap_endpoint
        .open()
        .map_err(|e| setup(format!("mocap.url {}: {e}", file.mocap.url)))?;
    let mut mocap = MavlinkMocap::new(Link::new(
        mocap_transport,
        framer(),
        file.mocap.system_id,
        key.clone(),
    ));
    let mission_s = f.mission_s.unwrap_or(config.duration);
    let limits = super::config::limits(&file.safety, f, mission_s);
    let mut machine = Machine::new(
        limits,
        file.vehicles.iter().map(|v| v.autopilot).collect(),
        file.vehicles
            .iter()
            .map(|v| (v.system_id, v.component_id))
            .collect(),
        (f.system_id, f.component_id),
    );
    let mut encoder = SetpointEncoder::<N>::new(core::array::from_fn(|i| VehicleTarget {
        system_id: file.vehicles[i].system_id,
        component_id: file.vehicles[i].component_id,
        curve: flight.curves[i],
        yaw_rad: 0.0,
    }));
    let mut info = config.run_info();
    info.scenario_name = format!("flight of {}", info.scenario_name);
    info.engine = "flight".into();
    info.duration = mission_s;
    info.control_rate = f.rate_hz;
    info.log_decimation = 1;
    recorder.begin(&info)?;

    let model = config.model;
    let d = model.tip();
    let period = flight.period_s();
    let start = Instant::now();
    let mut vehicles = [VehicleState::default(); N];
    let mut rest: Option<ToolReference> = None;
    let mut reference: ToolReference;
    let (mut tip_error, mut tilt_deg, mut finite) = (0.0, 0.0, true);
    let (mut ticks, mut setpoint_ticks, mut late) = (0u64, 0u64, 0u64);
    let mut mission = MetricsAccumulator::new(f64::NEG_INFINITY);
    // the fly-clock times of the mission's first and last frames (the log's `smqt.flight`)
    let mut mission_span: Option<(f64, f64)> = None;
    let mut logged_transitions = 0usize;
    let links_every = ((f.rate_hz / LINKS_RATE_HZ).round() as u64).max(1);
    let mut next_stream_request = 0.0f64;
    let mut stop_text: Option<String> = None;
    let mut boot_ms = 0u32;
    // per link (the vehicles, then the mocap): its first failed send was reported
    let mut send_error_reported = vec![false; N + 1];
    // per link: the peer a listening (udpin://) link locked in was noted
    let mut lock_noted = vec![false; N + 1];
    // bounded: the machine always ends (every phase has a timeout); the cap is a backstop
    // (every term finite and bounded: config.rs)
    let command_s = f.command_timeout_s * f64::from(f.command_attempts);
    let max_ticks = ((f.preflight_timeout_s
        + 5.0 * (f.state_timeout_s + command_s + 2.0)
        + 2.0 * f.warmup_s
        + 2.0 * f.ramp_s
        + mission_s
        + f.land_timeout_s
        + 30.0)
        * f.rate_hz) as u64;
    while ticks < max_ticks {
        let deadline = start + Duration::from_secs_f64(ticks as f64 * period);
        let now_i = Instant::now();
        if deadline > now_i {
            std::thread::sleep(deadline - now_i);
        } else if now_i - deadline > Duration::from_secs_f64(period) {
            late += 1;
        }
        let now = start.elapsed().as_secs_f64();
        boot_ms = u32::try_from((now * 1000.0) as u64).unwrap_or(boot_ms);

        // 1. read
        for (i, link) in links.iter_mut().enumerate() {
            let v = &mut vehicles[i];
            let ap = file.vehicles[i].autopilot;
            let m = &mut machine;
            link.poll(64, |a| {
                match &a.message {
                    MavMessage::HEARTBEAT(h) => {
                        v.last_heartbeat = Some(now);
                        v.status = Some(ap.status(h));
                    }
                    MavMessage::ATTITUDE_QUATERNION(q) => {
                        if let Some(u) = unit_quaternion([q.q1, q.q2, q.q3, q.q4]) {
                            v.last_attitude = Some(now);
                            v.attitude_time = Some(
                                att_latency[i].measured_at(now, f64::from(q.time_boot_ms) * 1e-3),
                            );
                            let w = Vec3::new(
                                f64::from(q.rollspeed),
                                f64::from(q.pitchspeed),
                                f64::from(q.yawspeed),
                            );
                            v.attitude = Some((u.to_rotation_matrix(), w));
                        }
                    }
                    MavMessage::SYS_STATUS(st) if st.voltage_battery != u16::MAX => {
                        v.battery_v = Some(f64::from(st.voltage_battery) * 1e-3);
                    }
                    _ => {}
                }
                m.on_message(i, &a.message, now);
            });
            link.heartbeat_if_due(now);
        }
        // preflight: ask every vehicle for its attitude stream, once a second
        if f.attitude_rate_hz > 0.0
            && matches!(machine.phase(), Phase::Preflight)
            && now >= next_stream_request
        {
            for (link, v) in links.iter_mut().zip(&file.vehicles) {
                link.send(&attitude_stream_request(
                    (v.system_id, v.component_id),
                    f.attitude_rate_hz,
                ));
            }
            next_stream_request = now + 1.0;
        }
        mocap.poll(now);
        mocap.link_mut().heartbeat_if_due(now);
        let sample = mocap.latest().copied();
        // a listening link says once which address it locked in (who the vehicle is)
        let peers = links
            .iter()
            .map(|l| l.locked_peer())
            .chain(std::iter::once(mocap.link_mut().locked_peer()));
        let urls = file.vehicles.iter().map(|v| v.url.as_str());
        for (k, (url, peer)) in urls
            .chain(std::iter::once(file.mocap.url.as_str()))
            .zip(peers)
            .enumerate()
        {
            if let (Some(peer), Some(done)) = (peer, lock_noted.get_mut(k)) {
                if !*done {
                    *done = true;
                    let who = if k == N {
                        "mocap".to_owned()
                    } else {
                        format!("vehicle {k}")
                    };
                    let text = format!("{who}: {url} locked in its peer {peer}");
                    recorder.note(now, NoteLevel::Info, &text)?;
                    progress(&text);
                }
            }
        }
        // a link whose sends fail says so once, with the OS's words (a preflight that then times
        // out on "no heartbeat" has its cause in the log)
        let urls = file.vehicles.iter().map(|v| (v.url.as_str(), "vehicle"));
        let errors = links
            .iter()
            .map(|l| l.last_send_error().map(str::to_owned))
            .chain(std::iter::once(
                mocap.link_mut().last_send_error().map(str::to_owned),
            ));
        for (k, ((url, what), e)) in urls
            .chain(std::iter::once((file.mocap.url.as_str(), "mocap")))
            .zip(errors)
            .enumerate()
        {
            if let (Some(e), Some(done)) = (e, send_error_reported.get_mut(k)) {
                if !*done {
                    *done = true;
                    let who = if what == "mocap" {
                        "mocap".to_owned()
                    } else {
                        format!("vehicle {k}")
                    };
                    let text = format!("{who}: sending to {url} fails: {e}");
                    recorder.note(now, NoteLevel::Error, &text)?;
                    progress(&text);
                }
            }
        }

        // 2. the machine
        if stop_text.is_none() && stop.load(Ordering::Relaxed) {
            stop_text = Some(stop_name());
        }
        let obs_v: [VehicleObservation; N] = core::array::from_fn(|i| {
            let v = &vehicles[i];
            VehicleObservation {
                heartbeat_age_s: v.last_heartbeat.map(|t| now - t),
                attitude_age_s: v.last_attitude.map(|t| now - t),
                status: v.status,
                battery_v: v.battery_v,
            }
        });
        let was_preflight = matches!(machine.phase(), Phase::Preflight);
        let obs = Observation {
            t: now,
            mocap_age_s: sample.map(|s| now - s.received_s),
            tool_position: sample.map(|s| arr3(&s.tool.position)),
            tip_error,
            tilt_deg,
            setpoints_finite: finite,
            vehicles: &obs_v,
            stop: stop_text.as_deref(),
        };
        let out: Output = machine.step(&obs, &mut |i, c| {
            if let Some(l) = links.get_mut(i) {
                l.send(&c);
            }
        });
        if was_preflight && !matches!(machine.phase(), Phase::Preflight) {
            if let Some(s) = &sample {
                let y = s.tool.tip_position(&d);
                rest = Some(ToolReference::hold(y, s.tool.attitude));
            }
            for (t, v) in encoder.targets.iter_mut().zip(&vehicles) {
                if let Some((r, _)) = v.attitude {
                    t.yaw_rad = twist_yaw(&crate::setpoint::q_ned_frd_from_smqt(&r));
                }
            }
        }
        for tr in machine.transitions().iter().skip(logged_transitions) {
            let text = format!("t = {:.3} s: {} → {}: {}", tr.t, tr.from, tr.to, tr.reason);
            let level = if tr.to == "abort" {
                NoteLevel::Error
            } else {
                NoteLevel::Info
            };
            recorder.note(now, level, &text)?;
            progress(&text);
        }
        let changed = machine.transitions().len() != logged_transitions;
        logged_transitions = machine.transitions().len();
        if changed || ticks.is_multiple_of(links_every) {
            let v: [VehicleLink; N] = core::array::from_fn(|i| VehicleLink {
                system_id: file.vehicles[i].system_id,
                heartbeat_age_s: obs_v[i].heartbeat_age_s,
                attitude_age_s: obs_v[i].attitude_age_s,
                armed: obs_v[i].status.map(|s| s.armed),
                external_mode: obs_v[i].status.map(|s| s.external),
                landing: obs_v[i].status.map(|s| s.landing),
                battery_v: obs_v[i].battery_v,
                counters: links[i].counters(),
            });
            let m = LinksMessage {
                t: now,
                phase: machine.phase().name(),
                vehicles: &v,
                mocap: MocapLink {
                    age_s: obs.mocap_age_s,
                    link: mocap.link_counters().unwrap_or_default(),
                    decoder: mocap.counters(),
                },
            };
            recorder.json(now, &LINKS_CHANNEL, &m.to_json())?;
        }
        if machine.phase().is_final() {
            if !machine.pending() {
                break;
            }
            ticks += 1;
            continue;
        }

        // 3. reference and controller
        if let (Some(r0), Some(s)) = (&rest, &sample) {
            let end = at_rest(&config.reference.sample(mission_s));
            reference = match out.reference {
                ReferencePlan::Rest => *r0,
                ReferencePlan::RampUp(t) => ramp(r0, &config.reference.sample(0.0), t, f.ramp_s),
                ReferencePlan::Mission(t) => config.reference.sample(t.min(mission_s)),
                ReferencePlan::RampDown(t) => ramp(&end, r0, t, f.ramp_s),
            };
            // the law's reference leads by the actuation delay (robust layer; 0 without it)
            let lead = tick.lead();
            let reference_law = match out.reference {
                ReferencePlan::Mission(t) if lead > 0.0 => {
                    config.reference.sample((t + lead).min(mission_s))
                }
                _ => reference,
            };
            // the sample's measurement time from its stamp (robust/latency.rs); no force sensor
            let stamp = match s.sender_time_us {
                0 => f64::NAN,
                us => us as f64 * 1e-6,
            };
            let measured = Measurement {
                state: s.tool,
                time: latency.measured_at(s.received_s, stamp),
                tip_force_world: None,
            };
            let controller_failed = tick
                .control(&ToolCommand::Controller, now, &measured, &reference_law)
                .error
                .is_some();
            let gammas = *tick.gammas();
            // the thrust ramps (machine::Output::thrust_scale): every thrust vector scaled,
            // its direction kept
            let sent = gammas.map(|g| g * out.thrust_scale);
            // the robust layer's prediction integrates what the vehicles were sent: scaled by
            // the ramps, nothing when not streaming
            let streamed = if out.stream { sent } else { [Vec3::zeros(); N] };
            // ... as the rotors produce them: each magnitude through the motors' lag, its mean
            // over the coming period, the direction as sent
            let magnitudes = streamed.map(|g| g.norm());
            sent_lag.command(now + actuation_delay, &magnitudes);
            let produced = sent_lag.mean_ahead(period);
            let lagged: [Vec3; N] = core::array::from_fn(|i| match magnitudes[i] {
                n if n > 0.0 => streamed[i] * (produced[i] / n),
                _ => Vec3::zeros(),
            });
            tick.record_sent(now, &lagged);
            if observing {
                sent_lags.push(now + actuation_delay, sent_lag);
                if measured.time > measurements.newest_time() {
                    measurements.push(measured.time, measured);
                }
                if out.stream && out.thrust_scale >= 1.0 {
                    observe_applied(
                        &mut tick,
                        &vehicles,
                        &s.tool.attitude,
                        &sent_lags,
                        &measurements,
                        &mut applied_until,
                        &mut observed_until,
                    );
                } else {
                    // the tool rests on a support the model does not know (a stand, the
                    // ground), which the observer would take for a disturbance
                    tick.restart_observer();
                    observed_until = measured.time;
                }
            }
            let sps = encoder.setpoints(&sent, &s.tool.attitude);
            finite = !controller_failed && sps.iter().all(|p| !p.flags.non_finite_input);
            let y = s.tool.tip_position(&d);
            tip_error = (y - reference.tip_position).norm();
            tilt_deg = so3::angle_between_vectors(
                &(s.tool.attitude * Vec3::z()),
                &(reference.attitude * Vec3::z()),
            )
            .to_degrees();
            // 4. setpoints
            if out.stream {
                for (i, link) in links.iter_mut().enumerate() {
                    link.send(&set_attitude_target(&sps[i], &encoder.targets[i], boot_ms));
                }
                setpoint_ticks += 1;
            }
            // 5. the log: the tick's frame (the motion capture is the flight's truth)
            match tick.close(
                observed(now, &model, &s.tool, &reference, &sent, &vehicles),
                recorder,
            ) {
                Ok(frame) => {
                    if matches!(out.reference, ReferencePlan::Mission(_)) {
                        mission.push(&frame);
                        let first = mission_span.map_or(frame.t, |(a, _)| a);
                        mission_span = Some((first, frame.t));
                    }
                }
                // a non-finite output: not logged, and the machine aborts on the next tick
                Err(RunError::Diverged { .. }) => finite = false,
                Err(RunError::Record(e)) => return Err(FlyError::Record(e)),
                Err(e) => return Err(FlyError::Setup(e.to_string())),
            }
        }
        ticks += 1;
    }
    if !machine.phase().is_final() {
        recorder.note(
            start.elapsed().as_secs_f64(),
            NoteLevel::Error,
            "the flight loop hit its tick bound",
        )?;
    }
    let wall_s = start.elapsed().as_secs_f64();
    let links_c: Vec<LinkCounters> = links.iter().map(|l| l.counters()).collect();
    let mocap_link = mocap.link_counters().unwrap_or_default();
    for (i, c) in links_c.iter().enumerate() {
        recorder.note(wall_s, NoteLevel::Info, &format!("link vehicle {i}: {c:?}"))?;
    }
    recorder.note(
        wall_s,
        NoteLevel::Info,
        &format!("link mocap: {mocap_link:?}; mocap: {:?}", mocap.counters()),
    )?;
    let timing = FlightTiming {
        clock_offset_s: latency.clock_offset(),
        mission_start_s: mission_span.map(|s| s.0),
        mission_end_s: mission_span.map(|s| s.1),
    };
    recorder.metadata(FLIGHT_METADATA, timing.to_metadata())?;
    recorder.finish()?;
    let mission_metrics = mission.finish();
    let (outcome, abort_reason) = match machine.phase() {
        Phase::Aborted(r) | Phase::Abort(r) => ("aborted".to_string(), Some(r.to_string())),
        p => (p.name().to_string(), None),
    };
    Ok(FlightReport {
        outcome,
        abort_reason,
        transitions: machine
            .transitions()
            .iter()
            .map(|t| (t.t, t.from.to_string(), t.to.to_string(), t.reason.clone()))
            .collect(),
        ticks,
        setpoint_ticks,
        rate_hz: ticks as f64 / wall_s.max(1e-9),
        late_ticks: late,
        mission_tip_rms: (mission_metrics.frames > 0).then_some(mission_metrics.tip_rms),
        mission_tip_max: (mission_metrics.frames > 0).then_some(mission_metrics.tip_max),
        mission: mission_metrics,
        links: links_c,
        mocap_link,
        mocap: mocap.counters(),
        timing,
        wall_s,
    })
}

/// The thrusts the vehicles applied, $\Gamma_i = \lambda_i R_0^\top R_i e_3$ at the oldest of
/// their latest attitudes' times (the magnitude: the one sent, through the motors' lag,
/// [`ThrustLag`]; no rotor telemetry), into the robust layer's history; then every measurement
/// up to that time to the observer, in order (docs/ROBUST.md, "Latency in flight").
fn observe_applied<const N: usize>(
    tick: &mut Tick<N>,
    vehicles: &[VehicleState; N],
    tool_attitude: &Rot3,
    sent_lags: &Recent<ThrustLag<N>>,
    measurements: &Recent<Measurement>,
    applied_until: &mut f64,
    observed_until: &mut f64,
) {
    let mut until = f64::INFINITY;
    for v in vehicles {
        match v.attitude_time {
            Some(t) if v.attitude.is_some() => until = until.min(t),
            _ => return,
        }
    }
    if until > *applied_until {
        let lambda = sent_lags.at(until).map_or([0.0; N], |lag| lag.at(until));
        let applied: [Vec3; N] = core::array::from_fn(|i| {
            let r_i = vehicles[i].attitude.map_or(Rot3::identity(), |a| a.0);
            smqt_sim::plant::thrust_in_tool(tool_attitude, &r_i, lambda[i])
        });
        tick.record_measured(*applied_until, until, &applied);
        *applied_until = until;
    }
    for (t, m) in measurements.iter() {
        if *t > *observed_until && *t <= *applied_until {
            tick.observe(m);
            *observed_until = *t;
        }
    }
}

/// What a flight tick observed, for the tick's frame (module doc: what stands for what): the
/// motion capture is both the true and the measured tool state; a quadrotor's position is its
/// joint point $x_0 + R_0 r_i$, its attitude and rates its `ATTITUDE_QUATERNION`, its thrust the
/// commanded $|\Gamma_i|$ (no rotor telemetry).
fn observed<'a, const N: usize>(
    t: f64,
    model: &SmqtModel<N>,
    tool: &'a ToolState,
    reference: &'a ToolReference,
    gammas: &[Vec3; N],
    vehicles: &[VehicleState; N],
) -> Observed<'a> {
    let cones = model.cones();
    let r0t = tool.attitude.inverse();
    let quads = (0..N)
        .map(|i| {
            let r_i = model.r(i);
            let (att, omega) = vehicles[i]
                .attitude
                .unwrap_or((Rot3::identity(), Vec3::zeros()));
            let axis = r0t * (att * Vec3::z());
            let swing = so3::angle_between_vectors(&axis, &cones[i].axis);
            let lambda = gammas[i].norm();
            QuadFrame {
                position_world: arr3(&(tool.position + tool.attitude * r_i)),
                velocity_world: arr3(&(tool.velocity + tool.attitude * tool.omega.cross(&r_i))),
                attitude: quat_wxyz(&att),
                omega_body: arr3(&omega),
                gamma_tool: arr3(&gammas[i]),
                lambda_cmd: lambda,
                lambda,
                thrust_axis_tool: arr3(&axis),
                swing,
                cone_margin: cones[i].half_angle - swing,
                gamma_cone_margin: cones[i].margin(&gammas[i]),
                rotor_thrusts: [0.0; 4],
                rotor_commands: [0.0; 4],
                torque_cmd_body: [0.0; 3],
            }
        })
        .collect();
    Observed {
        t,
        tool,
        tool_measured: tool,
        tip_offset: model.tip(),
        reference,
        quads,
        tip_force_world: Vec3::zeros(),
        tip_force_measured_world: None,
        wind_world: Vec3::zeros(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use smqt_sim::record::NullRecorder;

    /// The ring keeps the last `RECENT` entries oldest first (across its wrap) and finds the
    /// newest at or before a time (reference: a plain list of the same pushes).
    #[test]
    fn the_recent_ring_keeps_the_last_entries_in_order() {
        let mut r: Recent<u32> = Recent::new(0);
        assert_eq!(r.at(1.0), None);
        assert_eq!(r.newest_time(), f64::NEG_INFINITY);
        let n = RECENT as u32 + 10;
        for k in 0..n {
            r.push(f64::from(k) * 0.01, k);
        }
        let kept: Vec<u32> = r.iter().map(|e| e.1).collect();
        assert_eq!(kept, (10..n).collect::<Vec<_>>());
        assert_eq!(r.at(0.205), Some(&20));
        assert_eq!(r.at(0.2), Some(&20));
        assert_eq!(r.at(0.05), None); // older than every entry kept
        assert_eq!(r.at(100.0), Some(&(n - 1)));
        assert_eq!(r.newest_time(), f64::from(n - 1) * 0.01);
    }

    /// A flight's frame measures an S2QT's attitude error as the simulation does: the pointing
    /// error of the controlled axis, not the full rotation. Reference: a rotation of the tool
    /// about its own pointing axis by 10° leaves the pointing error 0 (it is the unactuated
    /// rotation about the joint line) while the full rotation from the reference is 10°; the
    /// flight's frame before the one tick reported the 10°.
    #[test]
    fn an_s2qt_flight_frame_reports_the_pointing_error() {
        let s = smqt_sim::scenario::builtin("s2qt-rectangle").unwrap();
        let compiled = s.compile().unwrap();
        let config = compiled.get::<2>().unwrap();
        let mut tick = Tick::new(config).unwrap().every_frame();
        let reference = config.reference.sample(0.0);
        let axis = config.pointing_axis();
        let roll = Rot3::from_axis_angle(
            &nalgebra::Unit::new_normalize(reference.attitude * axis),
            10f64.to_radians(),
        );
        let mut tool = ToolState::at_rest(Vec3::zeros(), roll * reference.attitude);
        tool.position = reference.tip_position - tool.attitude * config.model.tip();
        let measured = Measurement {
            state: tool,
            time: 0.0,
            tip_force_world: None,
        };
        tick.control(&ToolCommand::Controller, 0.0, &measured, &reference);
        let gammas = *tick.gammas();
        let vehicles = [VehicleState::default(); 2];
        let f = tick
            .close(
                observed(0.0, &config.model, &tool, &reference, &gammas, &vehicles),
                &mut NullRecorder,
            )
            .unwrap();
        let full = so3::angle_between(&tool.attitude, &reference.attitude);
        assert!((full - 10f64.to_radians()).abs() < 1e-12, "{full}");
        let pointing =
            so3::angle_between_vectors(&(reference.attitude * axis), &reference.pointing);
        assert!(
            (f.attitude_error_angle - pointing).abs() < 1e-12,
            "{} vs {pointing}",
            f.attitude_error_angle
        );
        let e: f64 = f.tip_error_world.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(e < 1e-12, "{e}");
    }
}
