//! The real-time flight loop: per control period (1 / `flight.rate_hz`),
//! 1. read every vehicle link (heartbeat → status, `ATTITUDE_QUATERNION` → attitude and yaw,
//!    `SYS_STATUS` → battery, `COMMAND_ACK` → the machine) and the mocap link;
//! 2. step the [`Machine`] on what was observed (tip error and tilt of the previous tick's
//!    reference: one period of lag in the checks);
//! 3. the reference of the machine's plan (rest pose, ramps, the scenario's reference), the
//!    scenario's tool controller and allocator on the mocap state → $\Gamma_i$;
//! 4. when the machine streams: each vehicle's `SET_ATTITUDE_TARGET` ([`crate::setpoint`]);
//! 5. a heartbeat on every link at 1 Hz, and the tick's [`Frame`] to the recorder.
//!
//! The rest pose is the measured tool pose when preflight passes; each vehicle holds the yaw
//! it had then ([`crate::setpoint::twist_yaw`] of its `ATTITUDE_QUATERNION`).
//!
//! **The log** has a simulation's channels: each frame's "true" tool state is the measured one
//! (a flight has no truth), a quadrotor's position is its joint point $x_0 + R_0 r_i$, its
//! actual thrust `lambda` is the commanded one (no rotor telemetry), rotor fields are zero.
//! Transitions and link counters are notes (`smqt summary` shows them).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mavlink::dialects::common::MavMessage;
use smqt_core::alloc::{Allocate, Allocation};
use smqt_core::control::ToolReference;
use smqt_core::stack::ToolStack;
use smqt_core::trajectory::Trajectory;
use smqt_core::{so3, Rot3, ToolState, Vec3, Wrench};
use smqt_sim::closed_loop::build_allocator;
use smqt_sim::record::{
    arr3, quat_wxyz, tool_frame, AllocStatus, Frame, NoteLevel, QuadFrame, Recorder,
};
use smqt_sim::scenario::RunConfig;

use super::config::Flight;
use super::links_log::{LinksMessage, MocapLink, VehicleLink, LINKS_CHANNEL, LINKS_RATE_HZ};
use super::machine::{
    Limits, Machine, Observation, Output, Phase, ReferencePlan, VehicleObservation,
};
use super::reference::{at_rest, ramp};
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
    /// Per vehicle link counters.
    pub links: Vec<LinkCounters>,
    /// The mocap link's counters.
    pub mocap_link: LinkCounters,
    /// The mocap decoder's counters.
    pub mocap: MocapCounters,
    /// Wall time (s).
    pub wall_s: f64,
}

/// A boxed allocator as a type (the stack is generic over its allocator).
struct Boxed<const N: usize>(Box<dyn Allocate<N>>);

impl<const N: usize> Allocate<N> for Boxed<N> {
    fn allocate(&mut self, wrench: &Wrench) -> Allocation<N> {
        self.0.allocate(wrench)
    }
}

/// Per vehicle, what its link said.
#[derive(Clone, Copy, Debug, Default)]
struct VehicleState {
    last_heartbeat: Option<f64>,
    last_attitude: Option<f64>,
    status: Option<VehicleStatus>,
    attitude: Option<(Rot3, Vec3)>,
    battery_v: Option<f64>,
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
    let law = config.tool_law().map_err(|e| setup(e.to_string()))?;
    let alloc = build_allocator(config).map_err(|e| setup(e.to_string()))?;
    let mut tool = ToolStack::new(law, Boxed(alloc));
    let key = match &flight.key_path {
        Some(p) => Some(SigningKey::from_file(p).map_err(setup)?),
        None => None,
    };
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
    let s = &file.safety;
    let limits = Limits {
        max_tip_error: s.max_tip_error,
        max_tilt_deg: s.max_tilt_deg,
        geofence: (s.geofence_min, s.geofence_max),
        mocap_timeout_s: s.mocap_timeout_s,
        link_timeout_s: s.link_timeout_s,
        heartbeat_timeout_s: s.heartbeat_timeout_s,
        min_battery_v: s.min_battery_v,
        warmup_s: f.warmup_s,
        ramp_s: f.ramp_s,
        mission_s,
        preflight_timeout_s: f.preflight_timeout_s,
        command_timeout_s: f.command_timeout_s,
        command_attempts: f.command_attempts,
        state_timeout_s: f.state_timeout_s,
    };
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
    let (mut sq, mut n_mission, mut max_mission) = (0.0, 0u64, 0.0f64);
    let mut logged_transitions = 0usize;
    let links_every = ((f.rate_hz / LINKS_RATE_HZ).round() as u64).max(1);
    let mut next_stream_request = 0.0f64;
    let mut stop_text: Option<String> = None;
    let mut boot_ms = 0u32;
    // bounded: the machine always ends (every phase has a timeout); the cap is a backstop
    let max_ticks = ((f.preflight_timeout_s
        + 4.0 * (f.state_timeout_s + 2.0)
        + f.warmup_s
        + 2.0 * f.ramp_s
        + mission_s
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
            let tick = tool.tick(&s.tool, &reference, None);
            let gammas = tick.allocation.gammas;
            let sps = encoder.setpoints(&gammas, &s.tool.attitude);
            finite = tick.error.is_none() && sps.iter().all(|p| !p.flags.non_finite_input);
            let y = s.tool.tip_position(&d);
            let e = y - reference.tip_position;
            tip_error = e.norm();
            tilt_deg = so3::angle_between_vectors(
                &(s.tool.attitude * Vec3::z()),
                &(reference.attitude * Vec3::z()),
            )
            .to_degrees();
            if matches!(out.reference, ReferencePlan::Mission(_)) {
                sq += tip_error * tip_error;
                n_mission += 1;
                max_mission = max_mission.max(tip_error);
            }
            // 4. setpoints
            if out.stream {
                for (i, link) in links.iter_mut().enumerate() {
                    link.send(&set_attitude_target(&sps[i], &encoder.targets[i], boot_ms));
                }
                setpoint_ticks += 1;
            }
            // 5. the log
            let frame = frame_of(&FrameInputs {
                t: now,
                tick: ticks,
                model: &model,
                tool: &s.tool,
                reference: &reference,
                d,
                gammas: &gammas,
                allocation: &tick.allocation,
                wrench: &tick.wrench,
                diagnostics: &tick.diagnostics,
                vehicles: &vehicles,
            });
            recorder.record(&frame)?;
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
    recorder.finish()?;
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
        mission_tip_rms: (n_mission > 0).then(|| (sq / n_mission as f64).sqrt()),
        mission_tip_max: (n_mission > 0).then_some(max_mission),
        links: links_c,
        mocap_link,
        mocap: mocap.counters(),
        wall_s,
    })
}

struct FrameInputs<'a, const N: usize> {
    t: f64,
    tick: u64,
    model: &'a smqt_core::SmqtModel<N>,
    tool: &'a ToolState,
    reference: &'a ToolReference,
    d: Vec3,
    gammas: &'a [Vec3; N],
    allocation: &'a Allocation<N>,
    wrench: &'a Wrench,
    diagnostics: &'a smqt_core::control::Diagnostics,
    vehicles: &'a [VehicleState; N],
}

/// The log frame of one flight tick (module doc: what stands for what).
fn frame_of<const N: usize>(x: &FrameInputs<'_, N>) -> Frame {
    let s = x.tool;
    let y = s.tip_position(&x.d);
    let e = y - x.reference.tip_position;
    let cones = x.model.cones();
    let r0t = s.attitude.inverse();
    let quads = (0..N)
        .map(|i| {
            let r_i = x.model.r(i);
            let (att, omega) = x.vehicles[i]
                .attitude
                .unwrap_or((Rot3::identity(), Vec3::zeros()));
            let axis = r0t * (att * Vec3::z());
            let swing = so3::angle_between_vectors(&axis, &cones[i].axis);
            let lambda = x.gammas[i].norm();
            QuadFrame {
                position_world: arr3(&(s.position + s.attitude * r_i)),
                velocity_world: arr3(&(s.velocity + s.attitude * s.omega.cross(&r_i))),
                attitude: quat_wxyz(&att),
                omega_body: arr3(&omega),
                gamma_tool: arr3(&x.gammas[i]),
                lambda_cmd: lambda,
                lambda,
                thrust_axis_tool: arr3(&axis),
                swing,
                cone_margin: cones[i].half_angle - swing,
                gamma_cone_margin: cones[i].margin(&x.gammas[i]),
                rotor_thrusts: [0.0; 4],
                rotor_commands: [0.0; 4],
                torque_cmd_body: [0.0; 3],
            }
        })
        .collect();
    let w = x.wrench.to_vector();
    let res = x.allocation.residual.to_vector();
    Frame {
        t: x.t,
        tick: x.tick,
        tool: tool_frame(s),
        tool_measured: tool_frame(s),
        tip_position_world: arr3(&y),
        tip_velocity_world: arr3(&s.tip_velocity(&x.d)),
        tip_ref_position_world: arr3(&x.reference.tip_position),
        tip_ref_velocity_world: arr3(&x.reference.tip_velocity),
        ref_attitude: quat_wxyz(&x.reference.attitude),
        tip_error_world: arr3(&e),
        attitude_error_angle: so3::angle_between(&s.attitude, &x.reference.attitude),
        attitude_error_tool: arr3(&x.diagnostics.attitude_error),
        velocity_error_world: arr3(&x.diagnostics.velocity_error),
        wrench_desired: [w[0], w[1], w[2], w[3], w[4], w[5]],
        wrench_residual: [res[0], res[1], res[2], res[3], res[4], res[5]],
        alloc_status: AllocStatus::from(x.allocation.status),
        alloc_iterations: x.allocation.iterations,
        solve_time_ns: 0,
        lyapunov: x.diagnostics.lyapunov,
        tip_force_world: [0.0; 3],
        tip_force_measured_world: [0.0; 3],
        wind_world: [0.0; 3],
        quads,
    }
}
