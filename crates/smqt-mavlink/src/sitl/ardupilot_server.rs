//! `smqt sitl --physics ardupilot-json`: the UDP side of smqt-sim's plant as the physics of N
//! ArduCopter SITL instances (issue #25).
//!
//! - **Sockets.** Instance $i$ sends its servo packets ([`super::ardupilot_json`]) to UDP
//!   `base_port + 10 i` (`9002 + 10 i`, SITL's default for `-I i`) on 127.0.0.1; the reply goes
//!   back to the address the newest packet came from. Base port 0: free ports (tests), printed.
//!   One receiving thread per socket (a blocking read with a 50 ms timeout, so that it sees the
//!   stop flag) hands the datagrams to the serving thread over one channel; the serving thread
//!   alone steps the physics and sends, so the order is the channel's.
//! - **Lock-step** ([`super::lockstep`]): one round when every instance has a new frame, of
//!   $\Delta t$ = 1 / `frame_rate` (the packets' SITL frame rate: the time step SITL advances
//!   its clock by when it reads the reply's timestamp; the plant takes it in substeps no longer
//!   than the scenario's physics step, [`super::ardupilot_physics`]). Instances with different
//!   rates step at the highest (noted once).
//! - **Motion capture**: the tool's `ODOMETRY` / `ATT_POS_MOCAP` as in `smqt sitl`
//!   ([`super::mocap_out`]), each new sample of the scenario's mocap (rate, noise, latency),
//!   stamped with the physics time.
//! - **Bounded waits**: the serving thread waits at most 20 ms for a datagram; every
//!   `status_every` it reports the physics time, the rounds and the real-time factor, and names
//!   the instances the round is waiting for once no round came for `silence_after`; with
//!   `idle_timeout` it ends ("idle") naming them.
//! - **Real-time factor**: physics time over wall time since the first round (steps per wall
//!   second / frame rate), in every status line and at the end.

use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use smqt_sim::config::RunConfig;

use super::ardupilot_json::{ServoPacket, BASE_PORT};
use super::ardupilot_launch::{InstanceParams, LaunchSpec, Launched};
use super::ardupilot_physics::{ArduPhysics, PhysicsEvent, PhysicsOptions};
use super::clock::ServeLimits;
use super::endpoint::Endpoint;
use super::lockstep::{Arrival, Lockstep, LockstepCounters};
use super::mocap_out::{MocapOut, DEFAULT_MOCAP_SYSID, MOCAP_COMPONENT};
use super::SitlError;

/// The receive threads' read timeout: how soon they see the stop flag.
pub const READ_TIMEOUT: Duration = Duration::from_millis(50);
/// The serving thread's longest wait for a datagram.
pub const WAIT: Duration = Duration::from_millis(20);
/// How often the serving thread asks whether a launched instance exited: a dead instance
/// holds every round up until then (the others wait for their replies).
pub const HEALTH_EVERY: Duration = Duration::from_millis(50);
/// Largest datagram read (a 32-channel servo packet is 72 bytes).
const DATAGRAM_MAX: usize = 128;

/// How the server is set up.
#[derive(Clone, Debug)]
pub struct ServerOptions {
    /// Address every socket binds (default 127.0.0.1).
    pub bind_ip: IpAddr,
    /// Instance $i$'s physics port is `base_port + 10 i` (default 9002); 0: free ports.
    pub base_port: u16,
    /// The mocap's MAVLink port (0: a free port).
    pub mocap_port: u16,
    /// The mocap's system id.
    pub mocap_sysid: u8,
    /// Also send the mocap stream here.
    pub target: Option<SocketAddr>,
    /// The physics (motors' curve, ground, stand).
    pub physics: PhysicsOptions,
    /// Status line period.
    pub status_every: Duration,
    /// Name the instances a round waits for once no round came for this long.
    pub silence_after: Duration,
}

impl Default for ServerOptions {
    fn default() -> Self {
        Self {
            bind_ip: IpAddr::V4(Ipv4Addr::LOCALHOST),
            base_port: BASE_PORT,
            mocap_port: super::DEFAULT_BASE_PORT,
            mocap_sysid: DEFAULT_MOCAP_SYSID,
            target: None,
            physics: PhysicsOptions::default(),
            status_every: Duration::from_secs(5),
            silence_after: Duration::from_secs(2),
        }
    }
}

/// What the server bound and what each vehicle needs, as printed at start.
#[derive(Clone, Debug, PartialEq)]
pub struct ServerInfo {
    /// Instance $i$'s physics socket.
    pub physics: Vec<SocketAddr>,
    /// The mocap's MAVLink socket.
    pub mocap: SocketAddr,
    /// Per vehicle: hover share $\lambda_{h,i}$ (N) and as a thrust fraction (`MOT_THST_HOVER`).
    pub hover: Vec<(f64, f64)>,
    /// The launched instances' working directory (with `--ardupilot-bin`).
    pub launched_dir: Option<std::path::PathBuf>,
}

/// How serving ended.
#[derive(Clone, Debug, PartialEq)]
pub struct ServerReport {
    /// `duration`, `stopped`, `idle` (no round for the idle timeout), `every instance exited`,
    /// `crashed` (the plant failed: [`ServerReport::crash`]), `sockets closed`.
    pub ended_by: &'static str,
    /// The message of the end (which instance was silent), if any.
    pub why: Option<String>,
    /// Each instance that exited while served, with its message (its vehicle flew on with
    /// its motors off: [`super::lockstep::Lockstep::retire`]).
    pub exited: Vec<(usize, String)>,
    /// The plant's failure.
    pub crash: Option<String>,
    /// Physics time (s) at the end.
    pub physics_time: f64,
    /// Wall time from the first round to the last (s).
    pub wall_lockstep: f64,
    /// Physics time over that wall time (0 before two rounds).
    pub real_time_factor: f64,
    /// The lock-step counters.
    pub lockstep: LockstepCounters,
    /// Datagrams per instance that were not servo packets.
    pub malformed: Vec<u64>,
    /// Replies that could not be sent.
    pub send_errors: u64,
    /// Mocap samples sent.
    pub mocap_samples: u64,
}

struct Datagram {
    instance: usize,
    from: SocketAddr,
    len: usize,
    buf: [u8; DATAGRAM_MAX],
}

/// The receive threads of the physics sockets; stopped and joined on drop.
struct Receivers {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl Receivers {
    fn start(sockets: &[UdpSocket]) -> std::io::Result<(Self, Receiver<Datagram>)> {
        let (tx, rx) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::with_capacity(sockets.len());
        for (instance, s) in sockets.iter().enumerate() {
            let sock = s.try_clone()?;
            sock.set_read_timeout(Some(READ_TIMEOUT))?;
            let tx = tx.clone();
            let stop = Arc::clone(&stop);
            threads.push(std::thread::spawn(move || {
                let mut buf = [0u8; DATAGRAM_MAX];
                while !stop.load(Ordering::Relaxed) {
                    match sock.recv_from(&mut buf) {
                        Ok((len, from)) => {
                            let d = Datagram {
                                instance,
                                from,
                                len,
                                buf,
                            };
                            if tx.send(d).is_err() {
                                return;
                            }
                        }
                        // timeouts, and ICMP errors of an earlier send (a peer gone): read on
                        Err(_) => continue,
                    }
                }
            }));
        }
        Ok((Self { stop, threads }, rx))
    }
}

impl Drop for Receivers {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// The physics server of N instances.
pub struct ArduServer<const N: usize> {
    sockets: Vec<UdpSocket>,
    physics: ArduPhysics<N>,
    lockstep: Lockstep<N>,
    peers: [Option<SocketAddr>; N],
    replies: Vec<String>,
    malformed: [u64; N],
    send_errors: u64,
    rate_note: bool,
    mocap: MocapOut,
    last_mocap: Option<f64>,
    status_every: Duration,
    silence_after: Duration,
}

fn bind_udp(addr: SocketAddr) -> Result<UdpSocket, SitlError> {
    UdpSocket::bind(addr).map_err(|source| SitlError::Bind { addr, source })
}

impl<const N: usize> ArduServer<N> {
    /// Builds the physics of `config` and binds every socket.
    pub fn new(config: RunConfig<N>, opts: &ServerOptions) -> Result<Self, SitlError> {
        let physics = ArduPhysics::new(config, opts.physics).map_err(SitlError::Build)?;
        let mut sockets = Vec::with_capacity(N);
        for i in 0..N {
            let port = if opts.base_port == 0 {
                0
            } else {
                let off = u16::try_from(i)
                    .ok()
                    .and_then(|i| i.checked_mul(10))
                    .and_then(|o| opts.base_port.checked_add(o));
                off.ok_or_else(|| {
                    SitlError::Build(format!(
                        "--physics-port {} + 10 x {i} is past port 65535",
                        opts.base_port
                    ))
                })?
            };
            sockets.push(bind_udp(SocketAddr::new(opts.bind_ip, port))?);
        }
        let maddr = SocketAddr::new(opts.bind_ip, opts.mocap_port);
        let ep = Endpoint::bind(maddr, opts.mocap_sysid, MOCAP_COMPONENT, opts.target, None)
            .map_err(|source| SitlError::Bind {
                addr: maddr,
                source,
            })?;
        Ok(Self {
            sockets,
            physics,
            lockstep: Lockstep::default(),
            peers: [None; N],
            replies: vec![String::with_capacity(320); N],
            malformed: [0; N],
            send_errors: 0,
            rate_note: false,
            mocap: MocapOut::new(ep),
            last_mocap: None,
            status_every: opts.status_every,
            silence_after: opts.silence_after,
        })
    }

    /// The bound sockets and the hover shares.
    pub fn info(&self) -> ServerInfo {
        let unbound = SocketAddr::new(IpAddr::V4(Ipv4Addr::UNSPECIFIED), 0);
        ServerInfo {
            physics: self
                .sockets
                .iter()
                .map(|s| s.local_addr().unwrap_or(unbound))
                .collect(),
            mocap: self.mocap.endpoint().local_addr().unwrap_or(unbound),
            hover: self.physics.hover_fractions().to_vec(),
            launched_dir: None,
        }
    }

    /// The physics.
    pub fn physics(&self) -> &ArduPhysics<N> {
        &self.physics
    }

    /// Serves until `limits` (or the plant fails, or every instance exited); `health` is
    /// asked at most every [`HEALTH_EVERY`] which launched instances exited since it was last
    /// asked: each is retired from the lock-step (its vehicle's motors off, the plant goes on
    /// with the others); every note and status line goes to `on_line`.
    pub fn serve(
        &mut self,
        limits: &ServeLimits,
        health: &mut dyn FnMut() -> Vec<(usize, String)>,
        on_line: &mut dyn FnMut(&str),
    ) -> Result<ServerReport, SitlError> {
        let (receivers, rx) = Receivers::start(&self.sockets)
            .map_err(|e| SitlError::Build(format!("physics sockets: {e}")))?;
        let mut first_round: Option<(Instant, f64)> = None;
        let mut last_round = Instant::now();
        let mut next_status = Instant::now() + self.status_every;
        let mut window = (Instant::now(), 0.0f64);
        let mut crash = None;
        let mut why = None;
        let mut exited = Vec::new();
        let mut next_health = Instant::now();
        let ended_by = loop {
            if limits.stop_requested() {
                break "stopped";
            }
            if limits
                .duration
                .is_some_and(|d| self.physics.time() >= d - 1e-9)
            {
                break "duration";
            }
            match rx.recv_timeout(WAIT) {
                Ok(d) => {
                    let rounds = self.lockstep.counters().rounds;
                    if let Err(e) = self.handle(&d, on_line) {
                        crash = Some(e);
                        break "crashed";
                    }
                    if self.lockstep.counters().rounds != rounds {
                        last_round = Instant::now();
                        if first_round.is_none() {
                            first_round = Some((last_round, self.physics.time()));
                            window = (last_round, self.physics.time());
                        }
                        if rounds & 63 == 0 {
                            self.mocap.poll(false);
                        }
                    }
                }
                Err(RecvTimeoutError::Timeout) => {
                    self.mocap.poll(false);
                }
                Err(RecvTimeoutError::Disconnected) => break "sockets closed",
            }
            let now = Instant::now();
            if now >= next_health {
                next_health = now + HEALTH_EVERY;
                let rounds = self.lockstep.counters().rounds;
                if let Err(e) = self.retire(health(), &mut exited, on_line) {
                    crash = Some(e);
                    break "crashed";
                }
                if self.lockstep.counters().rounds != rounds {
                    last_round = Instant::now();
                }
                if self.lockstep.live() == 0 {
                    break "every instance exited";
                }
            }
            if now >= next_status {
                next_status = now + self.status_every;
                let dt_wall = now.duration_since(window.0).as_secs_f64();
                let rtf = if first_round.is_some() && dt_wall > 0.0 {
                    (self.physics.time() - window.1) / dt_wall
                } else {
                    0.0
                };
                window = (now, self.physics.time());
                let mut line = format!(
                    "physics t {:.3} s, rounds {}, real-time factor {rtf:.2}",
                    self.physics.time(),
                    self.lockstep.counters().rounds
                );
                if last_round.elapsed() >= self.silence_after {
                    line.push_str(&format!("; waiting for {}", self.silent_list()));
                }
                on_line(&line);
            }
            if let Some(idle) = limits.idle_timeout {
                if last_round.elapsed() > idle {
                    why = Some(format!(
                        "no round for {:.1} s: waiting for {}",
                        idle.as_secs_f64(),
                        self.silent_list()
                    ));
                    break "idle";
                }
            }
        };
        drop(receivers);
        let (wall, rtf) = match first_round {
            Some((t0, p0)) => {
                let w = last_round.duration_since(t0).as_secs_f64();
                let rtf = if w > 0.0 {
                    (self.physics.time() - p0) / w
                } else {
                    0.0
                };
                (w, rtf)
            }
            None => (0.0, 0.0),
        };
        Ok(ServerReport {
            ended_by,
            why,
            exited,
            crash,
            physics_time: self.physics.time(),
            wall_lockstep: wall,
            real_time_factor: rtf,
            lockstep: self.lockstep.counters(),
            malformed: self.malformed.to_vec(),
            send_errors: self.send_errors,
            mocap_samples: self.mocap.samples_sent(),
        })
    }

    /// Retires each instance of `gone` (index, message) from the lock-step, names it on
    /// `on_line`, and takes the round its frame was holding up; `Err` when the plant failed.
    fn retire(
        &mut self,
        gone: Vec<(usize, String)>,
        exited: &mut Vec<(usize, String)>,
        on_line: &mut dyn FnMut(&str),
    ) -> Result<(), String> {
        for (i, msg) in gone {
            if i >= N {
                continue;
            }
            on_line(&format!(
                "[{:9.3} s] {msg}: its vehicle's motors are off from now on; the plant goes on with {} instance(s)",
                self.physics.time(),
                self.lockstep.live().saturating_sub(1)
            ));
            self.peers[i] = None;
            let ready = self.lockstep.retire(i);
            exited.push((i, msg));
            if ready {
                self.round(on_line)?;
            }
        }
        Ok(())
    }

    /// "instance 1 (UDP 127.0.0.1:9012, no frame yet)", … for the instances the round waits for.
    fn silent_list(&self) -> String {
        let mut out = Vec::new();
        for i in self.lockstep.waiting_for() {
            let addr = self.sockets[i]
                .local_addr()
                .map_or_else(|_| "?".into(), |a| a.to_string());
            let seen = if self.peers[i].is_some() {
                "answered, no new frame"
            } else {
                "no frame yet"
            };
            out.push(format!("instance {i} (UDP {addr}, {seen})"));
        }
        out.join(", ")
    }

    /// One datagram of instance `d.instance`; `Err` when the plant failed.
    fn handle(&mut self, d: &Datagram, on_line: &mut dyn FnMut(&str)) -> Result<(), String> {
        let i = d.instance;
        let packet = match ServoPacket::parse(&d.buf[..d.len.min(DATAGRAM_MAX)]) {
            Ok(p) => p,
            Err(e) => {
                if self.malformed[i] == 0 {
                    on_line(&format!("instance {i}: {e} (from {}; ignored)", d.from));
                }
                self.malformed[i] += 1;
                return Ok(());
            }
        };
        self.peers[i] = Some(d.from);
        match self.lockstep.accept(i, packet) {
            Arrival::Wait => Ok(()),
            Arrival::Resend => {
                self.send(i);
                Ok(())
            }
            Arrival::Ready => self.round(on_line),
            Arrival::Restart { ready } => {
                on_line(&format!(
                    "instance {i} restarted (frame count {} after a higher one): physics reset to the start",
                    packet.frame_count
                ));
                self.physics.reset()?;
                self.last_mocap = None;
                if ready {
                    self.round(on_line)
                } else {
                    Ok(())
                }
            }
        }
    }

    fn send(&mut self, i: usize) {
        let Some(peer) = self.peers[i] else { return };
        if self.sockets[i]
            .send_to(self.replies[i].as_bytes(), peer)
            .is_err()
        {
            self.send_errors += 1;
        }
    }

    /// The round: one physics step, every reply, the mocap.
    fn round(&mut self, on_line: &mut dyn FnMut(&str)) -> Result<(), String> {
        let Some(frames) = self.lockstep.take_round() else {
            return Ok(());
        };
        let rate = frames.iter().map(|f| f.frame_rate).max().unwrap_or(0);
        if rate == 0 {
            return Err("every instance sent frame rate 0: no time step to take".into());
        }
        // a retired instance's motors-off frame has rate 0 and sets no step
        if !self.rate_note
            && frames
                .iter()
                .any(|f| f.frame_rate != rate && f.frame_rate != 0)
        {
            self.rate_note = true;
            let rates: Vec<String> = frames.iter().map(|f| f.frame_rate.to_string()).collect();
            on_line(&format!(
                "instances run at different frame rates ({} Hz; SIM_RATE_HZ): stepping at {rate} Hz",
                rates.join(", ")
            ));
        }
        let t = self.physics.time();
        match self.physics.step(&frames, 1.0 / f64::from(rate)) {
            PhysicsEvent::None => {}
            PhysicsEvent::Released => on_line(&format!(
                "[{t:9.3} s] plant: released: the rotors lift the tool"
            )),
            PhysicsEvent::Touchdown => {
                on_line(&format!("[{t:9.3} s] plant: touchdown: held on the ground"))
            }
            PhysicsEvent::Crashed(why) => return Err(why),
        }
        for i in 0..N {
            let Some(s) = self.physics.vehicle_state(i) else {
                continue;
            };
            s.write_json(&mut self.replies[i])
                .map_err(|e| format!("vehicle {i}: {e}"))?;
            self.send(i);
        }
        if let Some(sample) = self.physics.measured().copied() {
            if self.last_mocap != Some(sample.time) {
                self.last_mocap = Some(sample.time);
                self.mocap.publish(&sample, sample.time);
            }
        }
        Ok(())
    }
}

/// The launcher's parameters of every vehicle of `server` with `opts`' motors.
fn instance_params<const N: usize>(
    server: &ArduServer<N>,
    opts: &ServerOptions,
) -> Vec<InstanceParams> {
    server
        .physics
        .hover_fractions()
        .iter()
        .map(|&(_, f)| InstanceParams {
            motors: opts.physics.motors,
            hover_fraction: f,
        })
        .collect()
}

/// Compiles `scenario` for the SITL ([`super::plant::sitl_scenario`]), binds every socket,
/// starts the instances of `launch` (if given; stopped when this returns, on every path),
/// calls `on_ready`, then serves. One dispatch over smqt-sim's quadrotor counts.
pub fn run_scenario(
    scenario: &smqt_sim::scenario::Scenario,
    opts: &ServerOptions,
    launch: Option<&LaunchSpec>,
    limits: &ServeLimits,
    on_ready: &mut dyn FnMut(&ServerInfo),
    on_line: &mut dyn FnMut(&str),
) -> Result<ServerReport, SitlError> {
    let compiled = super::plant::sitl_scenario(scenario.clone())
        .compile()
        .map_err(|e| SitlError::Build(e.to_string()))?;
    smqt_sim::with_run_config!(&compiled, N, c => {
        serve_config::<N>(c.clone(), opts, launch, limits, on_ready, on_line)
    }, else Err(SitlError::Build(smqt_sim::sizes::unsupported_message(compiled.quad_count()))))
}

fn serve_config<const N: usize>(
    config: RunConfig<N>,
    opts: &ServerOptions,
    launch: Option<&LaunchSpec>,
    limits: &ServeLimits,
    on_ready: &mut dyn FnMut(&ServerInfo),
    on_line: &mut dyn FnMut(&str),
) -> Result<ServerReport, SitlError> {
    let mut server = ArduServer::<N>::new(config, opts)?;
    let mut info = server.info();
    let mut launched = match launch {
        Some(spec) => {
            let ports: Vec<u16> = info.physics.iter().map(SocketAddr::port).collect();
            let l = Launched::start(spec, &instance_params(&server, opts), &ports)
                .map_err(|e| SitlError::Build(e.to_string()))?;
            info.launched_dir = Some(l.dir().to_path_buf());
            Some(l)
        }
        None => None,
    };
    on_ready(&info);
    let mut health = || launched.as_mut().map(Launched::exited).unwrap_or_default();
    let report = server.serve(limits, &mut health, on_line);
    if let Some(l) = launched.as_mut() {
        l.stop();
    }
    report
}
