//! `smqt sitl` — the smqt-sim plant with each quadrotor a MAVLink vehicle that behaves like PX4
//! in offboard.
//!
//! ## Starting it
//! ```text
//! smqt sitl SCENARIO.toml              # or: smqt sitl --builtin s2qt-rectangle
//!      [--base-port P]                 # vehicle i on UDP P+i, the mocap on P+N (default 14600;
//!                                      # 0: every endpoint on a free port, printed)
//!      [--lockstep]                    # lock-step clock (see "Clock"), default real time
//!      [--duration S]                  # stop after S s of SITL clock (default: until Ctrl-C)
//!      [--signing-key FILE]            # require MAVLink 2 signing (32 raw bytes or 64 hex digits)
//!      [--target HOST:PORT]            # also send every vehicle's and the mocap's stream there
//!      [--target-base HOST:PORT]       # vehicle i also sends to PORT+i, the mocap to PORT+N
//!                                      # (PX4 SITL's 14540 + i: a ground listening on udpin://)
//!      [--tcp-base-port P]             # vehicle i also listens on TCP P+10 i, the mocap on
//!                                      # P+10 N (ArduPilot SITL's 5760 + 10 i; 0: free ports)
//!      [-o LOG.mcap]                   # the flown periods as an smqt MCAP log
//! ```
//! It prints one line per endpoint, e.g. for two quadrotors on the default base port:
//! ```text
//! vehicle 0  sysid 1    comp 1    udp 127.0.0.1:14600
//! vehicle 1  sysid 2    comp 1    udp 127.0.0.1:14601
//! mocap      sysid 200  comp 197  udp 127.0.0.1:14602
//! hover vehicle 0 thrust_n 8.4315 throttle 0.105394
//! hover vehicle 1 thrust_n 8.4315 throttle 0.105394
//! ready
//! ```
//! (the `hover` lines: each vehicle's share of the level hover, N, and its throttle on the
//! vehicle's thrust curve — what a ground needs to hold the tool at rest.)
//! Every socket binds **127.0.0.1** (loopback only). Ids: vehicle $i$ (0-based, the scenario's
//! quadrotor order) is MAVLink system $1 + i$, component 1 (`MAV_COMP_ID_AUTOPILOT1`); the mocap
//! bridge is system 200, component 197. A ground station talks first (any frame, e.g. its
//! `HEARTBEAT`) and is answered at its address; or give `--target`.
//!
//! ## What each part holds
//! - [`frames`]: NED/FRD on both sides; thrust along body $-z$; `q_ned_frd`; ENU/FLU helpers.
//! - [`plant`]: setpoints → $f_i = T_i(u)R(q)e_3$ → $\Gamma_i = \hat R_0^\top f_i$ → the scenario's
//!   [`smqt_sim::closed_loop::ClosedLoop`]; held / flying / landed / crashed; the land descent;
//!   [`plant::vehicle_thrust_curve`] (the curve the ground must use too).
//! - [`px4_rules`]: arming, modes, the 1-s offboard rule, `COM_OF_LOSS_T` failsafe.
//! - [`ardupilot_json`]: ArduPilot SITL's JSON physics interface, smqt's side (issue #25):
//!   servo packets in, one JSON state per step out, the frame counter, the quad-X motor curve.
//! - `smqt sitl --physics ardupilot-json` (docs/ARDUPILOT_SITL.md), the plant as the physics of
//!   N ArduCopter SITL processes: [`ardupilot_physics`] (PWM → plant, each vehicle's IMU on its
//!   constrained body), [`lockstep`] (one round when every frame arrived), [`ardupilot_server`]
//!   (sockets, status, real-time factor, mocap), [`ardupilot_launch`] (starting and killing the
//!   user's `arducopter`).
//! - [`ardupilot_rules`]: the same as ArduCopter in GUIDED_NOGPS (`SitlOptions::autopilot`):
//!   LAND not armable, setpoints dropped outside a guided mode, disarm refused in the air, the
//!   land detector, LAND's disarm.
//! - [`vehicle`]: the messages a vehicle publishes and answers.
//! - [`mocap_out`]: the tool's `ODOMETRY` / `ATT_POS_MOCAP`, and lock-step step requests.
//! - [`endpoint`]: UDP, parsing, signing, counters of malformed / foreign / unsigned / bad-key /
//!   replayed frames.
//! - [`clock`]: real-time pacing and lock-step serving ([`clock::serve`]).
//!
//! ## Clock
//! The SITL clock advances in whole control periods $T_c$ = 1 / `rates.control` of the scenario
//! (5 ms for the built-ins); per period [`Sitl::advance`] ticks the PX4 rules, steps the plant once
//! (`control_div` physics steps) and publishes. Every time in the rules (1-s offboard rule,
//! `COM_OF_LOSS_T`) is SITL-clock time.
//! - **Real time** ([`clock::ClockMode::RealTime`]): a period is taken when the wall clock reaches
//!   it; a SITL that falls more than 0.25 s behind skips ahead (counted as `overruns`).
//! - **Lock-step** ([`clock::ClockMode::LockStep`]): a period is taken when (a) every vehicle has
//!   received at least one `SET_ATTITUDE_TARGET` since the last period (a *setpoint round*), or (b)
//!   a `COMMAND_LONG MAV_CMD_USER_1` to the mocap system asks for `param1` periods (to let time
//!   pass without setpoints, e.g. to see the failsafe). Nothing else advances it: with the same
//!   inputs in the same order, a run is the same bit for bit. In-process tests drive
//!   [`Sitl::poll`] and [`Sitl::advance`] themselves, single-threaded.

pub mod ardupilot_json;
pub mod ardupilot_launch;
pub mod ardupilot_physics;
pub mod ardupilot_rules;
pub mod ardupilot_server;
pub mod atmosphere;
pub mod clock;
pub mod endpoint;
pub mod frames;
pub mod lockstep;
pub mod mocap_out;
pub mod plant;
pub mod px4_rules;
pub mod vehicle;

use std::net::{IpAddr, Ipv4Addr, SocketAddr};

use smqt_sim::record::{NoteLevel, Recorder};
use smqt_sim::scenario::RunConfig;

use crate::autopilot::Autopilot;
use crate::flight::truth::{SitlTiming, SITL_METADATA};
use ardupilot_rules::{ArduCopterVehicle, ArduMode, ArduParams};
use endpoint::{Counters, Endpoint};
use mocap_out::{MocapOut, DEFAULT_MOCAP_SYSID, MOCAP_COMPONENT};
use plant::{Phase, SitlPlant, StepEvent};
use px4_rules::{Demand, Px4Params, Px4Vehicle};
use vehicle::{Rules, Vehicle, VehicleCounters, VehicleNote, AUTOPILOT_COMPONENT};

/// Default base UDP port.
pub const DEFAULT_BASE_PORT: u16 = 14600;
/// Default system id of vehicle 0 (vehicle $i$ is this + $i$).
pub const DEFAULT_FIRST_SYSID: u8 = 1;

/// How a SITL is set up.
#[derive(Clone, Debug)]
pub struct SitlOptions {
    /// Address every endpoint binds (default 127.0.0.1).
    pub bind_ip: IpAddr,
    /// Vehicle $i$ on `base_port + i`, the mocap on `base_port + N`; 0: every endpoint on a free
    /// port.
    pub base_port: u16,
    /// System id of vehicle 0.
    pub first_sysid: u8,
    /// System id of the mocap bridge.
    pub mocap_sysid: u8,
    /// Also send every stream here.
    pub target: Option<SocketAddr>,
    /// Vehicle $i$ also sends to this port + $i$, the mocap to port + N (PX4 SITL instance $i$'s
    /// remote port 14540 + $i$, for a ground listening with `udpin://`).
    pub target_base: Option<SocketAddr>,
    /// Vehicle $i$ also listens on TCP this + 10 $i$, the mocap on this + 10 N (ArduPilot SITL
    /// instance $i$'s SERIAL0 on 5760 + 10 $i$); 0: free ports.
    pub tcp_base_port: Option<u16>,
    /// Require MAVLink 2 signing with this key.
    pub signing_key: Option<[u8; 32]>,
    /// Whose rules the vehicles follow (PX4 offboard, or ArduCopter GUIDED_NOGPS).
    pub autopilot: Autopilot,
    /// PX4's timing parameters.
    pub px4: Px4Params,
    /// ArduCopter's timing parameters.
    pub ardupilot: ArduParams,
    /// ArduCopter's boot mode (its `INITIAL_MODE`; LAND stands for "after a flight").
    pub ardupilot_boot_mode: ArduMode,
    /// Exponent of the command → thrust curve (a PX4 with `THR_MDL_FAC` = 0 and motors of this
    /// exponent).
    pub thrust_expo: f64,
    /// Ground plane below the initial tip (m).
    pub ground_depth: f64,
}

impl Default for SitlOptions {
    fn default() -> Self {
        Self {
            bind_ip: IpAddr::V4(Ipv4Addr::LOCALHOST),
            base_port: DEFAULT_BASE_PORT,
            first_sysid: DEFAULT_FIRST_SYSID,
            mocap_sysid: DEFAULT_MOCAP_SYSID,
            target: None,
            target_base: None,
            tcp_base_port: None,
            signing_key: None,
            autopilot: Autopilot::Px4,
            px4: Px4Params::default(),
            ardupilot: ArduParams::default(),
            ardupilot_boot_mode: ArduMode::Stabilize,
            thrust_expo: plant::DEFAULT_THRUST_EXPO,
            ground_depth: plant::DEFAULT_GROUND_DEPTH,
        }
    }
}

/// Why a SITL could not start.
#[derive(Debug, thiserror::Error)]
pub enum SitlError {
    /// The scenario or its plant.
    #[error("{0}")]
    Build(String),
    /// A socket.
    #[error("cannot bind UDP {addr}: {source}")]
    Bind {
        /// the address
        addr: SocketAddr,
        /// the OS error
        source: std::io::Error,
    },
}

/// One endpoint as printed at start.
#[derive(Clone, Debug, PartialEq)]
pub struct EndpointInfo {
    /// `vehicle 0`, …, `mocap`.
    pub name: String,
    /// MAVLink system id.
    pub sysid: u8,
    /// Component id.
    pub compid: u8,
    /// Bound address.
    pub addr: SocketAddr,
    /// The TCP listening address, if listening.
    pub tcp: Option<SocketAddr>,
    /// A vehicle's hover share $\lambda_{h,i}$ (N) and its throttle on the vehicle's curve.
    pub hover: Option<(f64, f64)>,
}

impl std::fmt::Display for EndpointInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:<10} sysid {:<4} comp {:<4} udp {}",
            self.name, self.sysid, self.compid, self.addr
        )?;
        match self.tcp {
            Some(t) => write!(f, " tcp {t}"),
            None => Ok(()),
        }
    }
}

/// What [`Sitl::poll`] saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PollResult {
    /// Every vehicle has had a setpoint since the last period.
    pub round_complete: bool,
    /// Periods asked for by `MAV_CMD_USER_1` (lock-step).
    pub step_requests: u64,
}

/// Counters of a whole SITL.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SitlStats {
    /// Control periods taken.
    pub periods: u64,
    /// SITL clock (s).
    pub clock: f64,
    /// Per vehicle: link and vehicle counters.
    pub vehicles: Vec<(Counters, VehicleCounters)>,
    /// The mocap link's counters and samples sent.
    pub mocap: (Counters, u64),
}

/// The SITL of N quadrotors.
pub struct Sitl<const N: usize> {
    plant: SitlPlant<N>,
    vehicles: Vec<Vehicle>,
    mocap: MocapOut,
    period: f64,
    periods: u64,
    next_slow: u64,
    slow_every: u64,
    mocap_every: u64,
    release_clock: f64,
    last_mocap: Option<f64>,
    fresh: [bool; N],
    notes: Vec<VehicleNote>,
    notes_logged: usize,
    lockstep: bool,
}

fn bind(opts: &SitlOptions, offset: usize, sysid: u8, compid: u8) -> Result<Endpoint, SitlError> {
    let port = if opts.base_port == 0 {
        0
    } else {
        let p = usize::from(opts.base_port) + offset;
        u16::try_from(p).map_err(|_| {
            SitlError::Build(format!(
                "--base-port {} + {offset} is past port 65535",
                opts.base_port
            ))
        })?
    };
    let addr = SocketAddr::new(opts.bind_ip, port);
    let link_id = u8::try_from(offset).unwrap_or(u8::MAX);
    let mut ep = Endpoint::bind(
        addr,
        sysid,
        compid,
        opts.target,
        opts.signing_key.map(|k| (k, link_id)),
    )
    .map_err(|source| SitlError::Bind { addr, source })?;
    let past = |what: &str, base: u16, k: usize| {
        let p = usize::from(base) + k;
        u16::try_from(p)
            .map_err(|_| SitlError::Build(format!("{what} {base} + {k} is past port 65535")))
    };
    if let Some(base) = opts.target_base {
        let p = past("--target-base", base.port(), offset)?;
        ep.add_target(SocketAddr::new(base.ip(), p));
    }
    if let Some(base) = opts.tcp_base_port {
        let p = if base == 0 {
            0
        } else {
            past("--tcp-base-port", base, 10 * offset)?
        };
        let tcp = SocketAddr::new(opts.bind_ip, p);
        ep.listen_tcp(tcp)
            .map_err(|source| SitlError::Bind { addr: tcp, source })?;
    }
    Ok(ep)
}

impl<const N: usize> Sitl<N> {
    /// The SITL of `config` (compile it from [`plant::sitl_scenario`]) with `opts`; `lockstep`
    /// only changes how the mocap port answers step requests.
    pub fn new(
        config: RunConfig<N>,
        opts: &SitlOptions,
        lockstep: bool,
    ) -> Result<Self, SitlError> {
        let timing = config.timing;
        let period = timing.control_div as f64 * timing.dt;
        let mocap_steps = config.sensors.steps_per_sample.max(1);
        let plant = SitlPlant::new(
            config,
            opts.thrust_expo,
            opts.ground_depth,
            opts.px4.land_speed,
        )
        .map_err(SitlError::Build)?;
        let mut vehicles = Vec::with_capacity(N);
        for i in 0..N {
            let sysid = u8::try_from(usize::from(opts.first_sysid) + i)
                .ok()
                .filter(|s| *s != 0 && *s != opts.mocap_sysid)
                .ok_or_else(|| {
                    SitlError::Build(format!(
                        "vehicle {i}'s system id {} + {i} is not a free id in 1..=255",
                        opts.first_sysid
                    ))
                })?;
            let ep = bind(opts, i, sysid, AUTOPILOT_COMPONENT)?;
            let rules = match opts.autopilot {
                Autopilot::Px4 => Rules::Px4(Px4Vehicle::new(opts.px4)),
                Autopilot::Ardupilot => Rules::ArduCopter(ArduCopterVehicle::new(
                    opts.ardupilot,
                    opts.ardupilot_boot_mode,
                )),
            };
            vehicles.push(Vehicle::with_rules(i, ep, rules));
        }
        let mocap = MocapOut::new(bind(opts, N, opts.mocap_sysid, MOCAP_COMPONENT)?);
        let per_second = (1.0 / period).round().max(1.0) as u64;
        let mocap_every = (mocap_steps as f64 / timing.control_div as f64)
            .ceil()
            .max(1.0) as u64;
        Ok(Self {
            plant,
            vehicles,
            mocap,
            period,
            periods: 0,
            next_slow: 0,
            slow_every: per_second,
            mocap_every,
            release_clock: 0.0,
            last_mocap: None,
            fresh: [false; N],
            notes: Vec::new(),
            notes_logged: 0,
            lockstep,
        })
    }

    /// The endpoints (vehicles in order, then the mocap).
    pub fn endpoints(&self) -> Vec<EndpointInfo> {
        let unbound = SocketAddr::new(IpAddr::V4(Ipv4Addr::UNSPECIFIED), 0);
        let mut out: Vec<EndpointInfo> = self
            .vehicles
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let share = self.plant.hover_share().get(i).copied().unwrap_or(0.0);
                let u = self.plant.curve(i).map_or(0.0, |c| c.throttle(share));
                EndpointInfo {
                    name: format!("vehicle {i}"),
                    sysid: v.sysid(),
                    compid: AUTOPILOT_COMPONENT,
                    addr: v.local_addr().unwrap_or(unbound),
                    tcp: v.tcp_addr(),
                    hover: Some((share, u)),
                }
            })
            .collect();
        out.push(EndpointInfo {
            name: "mocap".into(),
            sysid: self.mocap.endpoint().sysid(),
            compid: MOCAP_COMPONENT,
            addr: self.mocap.endpoint().local_addr().unwrap_or(unbound),
            tcp: self.mocap.endpoint().tcp_addr(),
            hover: None,
        });
        out
    }

    /// SITL clock (s): periods taken × $T_c$.
    pub fn clock(&self) -> f64 {
        self.periods as f64 * self.period
    }
    /// The control period $T_c$ (s).
    pub fn period(&self) -> f64 {
        self.period
    }
    /// The plant.
    pub fn plant(&self) -> &SitlPlant<N> {
        &self.plant
    }
    /// Vehicle `i`.
    pub fn vehicle(&self, i: usize) -> Option<&Vehicle> {
        self.vehicles.get(i)
    }
    /// Takes the notes (mode changes, refusals, failsafes, plant events) since the last call.
    pub fn take_notes(&mut self) -> Vec<VehicleNote> {
        self.notes_logged = 0;
        std::mem::take(&mut self.notes)
    }

    /// Counters of every endpoint.
    pub fn stats(&self) -> SitlStats {
        SitlStats {
            periods: self.periods,
            clock: self.clock(),
            vehicles: self
                .vehicles
                .iter()
                .map(|v| (v.link_counters(), v.counters()))
                .collect(),
            mocap: (self.mocap.counters(), self.mocap.samples_sent()),
        }
    }

    /// Reads every socket (non-blocking) and handles what came, at the current SITL clock.
    pub fn poll(&mut self) -> PollResult {
        let t = self.clock();
        let flying = self.plant.flying();
        for (v, fresh) in self.vehicles.iter_mut().zip(self.fresh.iter_mut()) {
            if v.poll(t, flying, &mut self.notes) > 0 {
                *fresh = true;
            }
        }
        let step_requests = self.mocap.poll(self.lockstep);
        PollResult {
            round_complete: self.fresh.iter().all(|f| *f),
            step_requests,
        }
    }

    /// One control period: the plant steps with the vehicles' demands (frames to `recorder`),
    /// the clock advances, the rules tick, and everything due is published.
    pub fn advance(&mut self, recorder: &mut dyn Recorder) -> StepEvent {
        self.fresh = [false; N];
        let mut demands = [Demand::Idle; N];
        for (d, v) in demands.iter_mut().zip(self.vehicles.iter()) {
            *d = v.rules().demand();
        }
        let event = self.plant.step(&demands, recorder);
        let t = self.clock();
        let plant_t = self.plant.closed_loop().time();
        match &event {
            StepEvent::None => {}
            StepEvent::Released => {
                self.release_clock = t;
                self.plant_note(
                    t,
                    "released: every vehicle armed in its external mode, lifting the tool".into(),
                );
            }
            StepEvent::Touchdown => {
                // each vehicle's land detector disarms it in its tick below
                self.plant_note(t, format!("touchdown at plant t = {plant_t:.3} s"));
            }
            StepEvent::Crashed(why) => {
                for v in &mut self.vehicles {
                    v.crash();
                }
                self.plant_note(t, format!("plant failed: {why}"));
            }
        }
        self.periods += 1;
        let t = self.clock();
        let flying = self.plant.flying();
        for v in &mut self.vehicles {
            v.tick(t, self.period, flying, &mut self.notes);
        }
        self.publish(t);
        // every note since the last period goes to the log too (at plant time)
        for n in self.notes.get(self.notes_logged..).unwrap_or(&[]) {
            let who = if n.index == usize::MAX {
                "plant".to_string()
            } else {
                format!("vehicle {}", n.index)
            };
            let _ = recorder.note(plant_t, NoteLevel::Info, &format!("{who}: {}", n.text));
        }
        self.notes_logged = self.notes.len();
        event
    }

    fn plant_note(&mut self, t: f64, text: String) {
        self.notes.push(VehicleNote {
            index: usize::MAX,
            t,
            text,
        });
    }

    fn publish(&mut self, t: f64) {
        let state = self.plant.closed_loop().plant().state();
        for (v, q) in self.vehicles.iter_mut().zip(state.quadrotors.iter()) {
            v.send_attitude(t, q);
        }
        let flying = self.plant.flying();
        if let Some(sample) = self.plant.measured().copied() {
            if flying {
                if self.last_mocap != Some(sample.time) {
                    self.last_mocap = Some(sample.time);
                    self.mocap
                        .publish(&sample, self.release_clock + sample.time);
                }
            } else if self.periods.is_multiple_of(self.mocap_every) {
                self.mocap.publish(&sample, t);
            }
        }
        if self.periods >= self.next_slow {
            self.next_slow = self.periods + self.slow_every;
            for v in &mut self.vehicles {
                v.send_heartbeat();
                v.send_sys_status();
                v.send_extended_sys_state(flying);
            }
        }
    }

    /// The SITL clock at which the plant was released from its stand, its time 0 (s; `None`
    /// while held): a flying plant's mocap stamps are this plus the plant's time.
    pub fn release_clock(&self) -> Option<f64> {
        (!matches!(self.plant.phase(), Phase::Held)).then_some(self.release_clock)
    }

    /// True once the plant can no longer fly (landed or crashed).
    pub fn finished(&self) -> bool {
        matches!(self.plant.phase(), Phase::Landed | Phase::Crashed(_))
    }
}

/// Compiles `scenario` for the SITL ([`plant::sitl_scenario`]), binds every endpoint, calls
/// `on_ready` with them, then serves it ([`clock::serve`]) with `recorder` (begun with the run's
/// description, finished at the end). One dispatch over the quadrotor counts (2..=8) of smqt-sim.
pub fn run_scenario(
    scenario: &smqt_sim::scenario::Scenario,
    opts: &SitlOptions,
    mode: clock::ClockMode,
    limits: &clock::ServeLimits,
    recorder: &mut dyn Recorder,
    on_ready: &mut dyn FnMut(&[EndpointInfo]),
    on_note: &mut dyn FnMut(&VehicleNote),
) -> Result<clock::ServeReport, SitlError> {
    let compiled = plant::sitl_scenario(scenario.clone())
        .compile()
        .map_err(|e| SitlError::Build(e.to_string()))?;
    smqt_sim::with_run_config!(&compiled, N, c => {
        serve_config::<N>(c.clone(), opts, mode, limits, recorder, on_ready, on_note)
    }, else Err(SitlError::Build(smqt_sim::sizes::unsupported_message(compiled.quad_count()))))
}

fn serve_config<const N: usize>(
    config: RunConfig<N>,
    opts: &SitlOptions,
    mode: clock::ClockMode,
    limits: &clock::ServeLimits,
    recorder: &mut dyn Recorder,
    on_ready: &mut dyn FnMut(&[EndpointInfo]),
    on_note: &mut dyn FnMut(&VehicleNote),
) -> Result<clock::ServeReport, SitlError> {
    let info = config.run_info();
    let mut sitl = Sitl::<N>::new(config, opts, mode == clock::ClockMode::LockStep)?;
    on_ready(&sitl.endpoints());
    recorder
        .begin(&info)
        .map_err(|e| SitlError::Build(format!("log: {e}")))?;
    let report = clock::serve(&mut sitl, mode, limits, recorder, on_note);
    // the plant's time 0 on the SITL clock: a flight's truth pairs with it (`smqt truth`)
    let timing = SitlTiming {
        release_clock_s: sitl.release_clock(),
    };
    recorder
        .metadata(SITL_METADATA, timing.to_metadata())
        .map_err(|e| SitlError::Build(format!("log: {e}")))?;
    recorder
        .finish()
        .map_err(|e| SitlError::Build(format!("log: {e}")))?;
    Ok(report)
}
