//! smqt-sim's plant as the physics of N ArduCopter SITL instances, against fake SITLs written
//! here from the interface's description (ArduPilot's `libraries/SITL/examples/JSON/readme.md`:
//! the servo packet's layout, the reply's keys and frames, the resend after a second without a
//! reply, the counter reset of a restarted SITL) — their own encoder and their own reading of
//! the replies, not the server's code. Everything on loopback, seconds of CI.
//!
//! - the replies field by field and frame by frame (FRD/NED, at rest (0, 0, −g));
//! - lock-step across N = 2 and 3 fakes: no step until every frame arrived, a resent frame is
//!   not a new step, a restart resets the physics;
//! - the server's replies are the physics stepped in-process with the same PWM, bit for bit;
//! - a silent instance is named; the launcher against a fake executable that records its argv,
//!   speaks the protocol and ignores SIGTERM (as SITL does while it waits for physics).

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;

use smqt_mavlink::sitl::ardupilot_json::ServoPacket;
use smqt_mavlink::sitl::ardupilot_physics::{ArduPhysics, PhysicsOptions, Start};
use smqt_mavlink::sitl::ardupilot_server::{ArduServer, ServerOptions, ServerReport};
use smqt_mavlink::sitl::clock::ServeLimits;
use smqt_mavlink::sitl::plant::sitl_scenario;
use smqt_sim::config::RunConfig;
use smqt_sim::scenario::{builtin, Scenario};

const RATE: u16 = 1200;
const SHORT: Duration = Duration::from_millis(150);
const LONG: Duration = Duration::from_secs(5);

/// The built-in scenario without sensor noise.
fn scenario(name: &str) -> Scenario {
    let mut s = builtin(name).unwrap();
    s.sensors.noise = false;
    s
}

/// The scenario's run configuration as the SITL compiles it.
fn config_of<const N: usize>(s: &Scenario) -> RunConfig<N> {
    let c = sitl_scenario(s.clone()).compile().unwrap();
    c.get::<N>().unwrap().clone()
}

/// The built-in's run configuration (no sensor noise).
fn config<const N: usize>(name: &str) -> RunConfig<N> {
    config_of(&scenario(name))
}

/// What a fake SITL reads from one reply: the readme's keys.
#[derive(Clone, Debug, PartialEq)]
struct Reply {
    raw: String,
    timestamp: f64,
    gyro: [f64; 3],
    accel_body: [f64; 3],
    position: [f64; 3],
    velocity: [f64; 3],
    quaternion: [f64; 4],
}

/// A fake SITL instance: its own UDP socket (SITL sends from its own port and reads the reply
/// there), its own packet encoder, and its own reading of the reply.
struct FakeSitl {
    sock: UdpSocket,
    physics: SocketAddr,
    text: String,
}

impl FakeSitl {
    fn new(physics: SocketAddr) -> Self {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        Self {
            sock,
            physics,
            text: String::new(),
        }
    }

    /// A 16-channel packet, little-endian, laid out as the readme's table.
    fn send(&self, frame_count: u32, pwm4: [u16; 4]) {
        let mut b = Vec::with_capacity(40);
        b.extend_from_slice(&18458u16.to_le_bytes());
        b.extend_from_slice(&RATE.to_le_bytes());
        b.extend_from_slice(&frame_count.to_le_bytes());
        let rest = [1500u16; 12];
        for p in pwm4.iter().chain(rest.iter()) {
            b.extend_from_slice(&p.to_le_bytes());
        }
        self.sock.send_to(&b, self.physics).unwrap();
    }

    /// The next reply within `timeout`, read as the readme describes it: one JSON object
    /// between two line ends; `None` when none came.
    fn reply(&mut self, timeout: Duration) -> Option<Reply> {
        self.sock.set_read_timeout(Some(timeout)).unwrap();
        let mut buf = [0u8; 2048];
        let (n, from) = self.sock.recv_from(&mut buf).ok()?;
        assert_eq!(from, self.physics, "the reply comes from the physics port");
        self.text = String::from_utf8(buf[..n].to_vec()).unwrap();
        assert!(
            self.text.starts_with('\n') && self.text.ends_with('\n'),
            "framed by line ends: {:?}",
            self.text
        );
        let line = self.text.trim_matches('\n');
        assert!(!line.contains('\n') && !line.contains(": "), "{line}");
        Some(Reply {
            raw: line.to_string(),
            timestamp: scalar(line, "\"timestamp\":"),
            gyro: vector(after(line, "\"imu\":"), "\"gyro\":"),
            accel_body: vector(after(line, "\"imu\":"), "\"accel_body\":"),
            position: vector(line, "\"position\":"),
            velocity: vector(line, "\"velocity\":"),
            quaternion: vector(line, "\"quaternion\":"),
        })
    }
}

fn after<'a>(s: &'a str, key: &str) -> &'a str {
    &s[s.find(key)
        .unwrap_or_else(|| panic!("{key} missing in {s}"))
        + key.len()..]
}
fn scalar(s: &str, key: &str) -> f64 {
    let v = after(s, key);
    v[..v.find([',', '}']).unwrap()].parse().unwrap()
}
fn vector<const K: usize>(s: &str, key: &str) -> [f64; K] {
    let v = after(s, key);
    let inner = &v[1..v.find(']').unwrap()];
    let parts: Vec<f64> = inner.split(',').map(|x| x.parse().unwrap()).collect();
    parts.try_into().unwrap()
}

/// Starts a server of `N` vehicles of `scenario` on free ports in its own thread (a plant is
/// not `Send`: the thread builds it); returns its physics ports, the stop flag and the thread.
fn start_server<const N: usize>(
    name: &'static str,
    idle_timeout: Option<Duration>,
) -> (Vec<SocketAddr>, Arc<AtomicBool>, JoinHandle<ServerReport>) {
    start_server_with::<N>(scenario(name), PhysicsOptions::default(), idle_timeout)
}

/// [`start_server`] of any scenario and physics options.
fn start_server_with<const N: usize>(
    scenario: Scenario,
    physics: PhysicsOptions,
    idle_timeout: Option<Duration>,
) -> (Vec<SocketAddr>, Arc<AtomicBool>, JoinHandle<ServerReport>) {
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel();
    let flag = Arc::clone(&stop);
    let handle = std::thread::spawn(move || {
        let opts = ServerOptions {
            base_port: 0,
            mocap_port: 0,
            status_every: Duration::from_millis(100),
            silence_after: Duration::from_millis(100),
            physics,
            ..ServerOptions::default()
        };
        let mut server = ArduServer::<N>::new(config_of::<N>(&scenario), &opts).unwrap();
        tx.send(server.info().physics).unwrap();
        let limits = ServeLimits {
            duration: None,
            stop: Some(flag),
            idle_timeout,
        };
        server
            .serve(&limits, &mut Vec::new, &mut |l| eprintln!("server: {l}"))
            .unwrap()
    });
    let ports = rx.recv_timeout(LONG).unwrap();
    (ports, stop, handle)
}

/// Quadrotor i's position at the start, from the scenario's own description (eq. 2:
/// $x_i = x_0 + R_0 r_i$), NED.
fn expected_position<const N: usize>(c: &RunConfig<N>, i: usize) -> [f64; 3] {
    let t = &c.initial_tool;
    (t.position + t.attitude * c.model.params().attachments[i].r).into()
}

/// On the stand, every reply of two fakes, field by field: the time advances by 1/rate per
/// round; a level vehicle at rest reads (0, 0, −g) in FRD, no rates; its NED position is its
/// joint point; its attitude level (w = 1). The text is valid JSON too (serde_json reads the
/// same numbers).
#[test]
fn replies_field_by_field_at_rest() {
    let (ports, stop, server) = start_server::<2>("s2qt-rectangle", None);
    let c = config::<2>("s2qt-rectangle");
    let g = c.model.gravity();
    let mut fakes: Vec<FakeSitl> = ports.iter().map(|p| FakeSitl::new(*p)).collect();
    for k in 1..=20u32 {
        for f in &fakes {
            f.send(k, [1000; 4]);
        }
        for (i, f) in fakes.iter_mut().enumerate() {
            let r = f.reply(LONG).expect("a reply");
            // timestamps: k steps of 1/1200 s, summed in f64 (20 additions: ≤ 20 ulps of 0.017)
            assert!((r.timestamp - f64::from(k) / 1200.0).abs() < 1e-15, "{r:?}");
            assert_eq!(r.accel_body, [0.0, 0.0, -g], "{r:?}");
            assert_eq!(r.gyro, [0.0; 3]);
            assert_eq!(r.velocity, [0.0; 3]);
            assert_eq!(r.quaternion, [1.0, 0.0, 0.0, 0.0]);
            let want = expected_position(&c, i);
            for a in 0..3 {
                // the plant's joint point against eq. 2: rapier stores poses in f64: ulps
                assert!((r.position[a] - want[a]).abs() < 1e-12, "{r:?} vs {want:?}");
            }
            let j: serde_json::Value = serde_json::from_str(&r.raw).unwrap();
            assert_eq!(j["imu"]["accel_body"][2].as_f64(), Some(-g));
            assert_eq!(j["timestamp"].as_f64(), Some(r.timestamp));
        }
    }
    // the two joint points differ: vehicle 0 and 1 are not the same body
    assert_ne!(expected_position(&c, 0), expected_position(&c, 1));
    stop.store(true, Ordering::Relaxed);
    let report = server.join().unwrap();
    assert_eq!(report.lockstep.rounds, 20);
    assert_eq!(report.malformed, vec![0, 0]);
}

/// FRD/NED on a tilted stand (the tool at roll 10°, pitch −5°, yaw 90°, the quadrotors aligned
/// with it): each reply's quaternion is the ZYX Euler formula's, and its specific force the
/// accelerometer's tilt formula $f_b = -g(-\sin\theta,\ \sin\phi\cos\theta,\ \cos\phi\cos\theta)$
/// (a body-frame reading: with the vector in NED it would stay (0, 0, −g)). Tolerance: trig
/// and rotation-matrix rounding, 1e-12.
#[test]
fn frames_on_a_tilted_stand() {
    let mut s = scenario("s2qt-rectangle");
    let (phi, theta, psi) = (10f64.to_radians(), (-5f64).to_radians(), 90f64.to_radians());
    s.initial.attitude_offset_deg = [10.0, -5.0, 90.0];
    let g = config_of::<2>(&s).model.gravity();
    let (ports, stop, server) = start_server_with::<2>(s, PhysicsOptions::default(), None);
    let mut f: Vec<FakeSitl> = ports.iter().map(|p| FakeSitl::new(*p)).collect();
    let r = round(&mut f, 1, &[[1000; 4]; 2]);
    let (c1, s1) = ((phi / 2.0).cos(), (phi / 2.0).sin());
    let (c2, s2) = ((theta / 2.0).cos(), (theta / 2.0).sin());
    let (c3, s3) = ((psi / 2.0).cos(), (psi / 2.0).sin());
    let q = [
        c1 * c2 * c3 + s1 * s2 * s3,
        s1 * c2 * c3 - c1 * s2 * s3,
        c1 * s2 * c3 + s1 * c2 * s3,
        c1 * c2 * s3 - s1 * s2 * c3,
    ];
    let fb = [
        g * theta.sin(),
        -g * phi.sin() * theta.cos(),
        -g * phi.cos() * theta.cos(),
    ];
    for ri in &r {
        for k in 0..4 {
            assert!((ri.quaternion[k] - q[k]).abs() < 1e-12, "{ri:?} vs {q:?}");
        }
        for k in 0..3 {
            assert!((ri.accel_body[k] - fb[k]).abs() < 1e-12, "{ri:?} vs {fb:?}");
        }
    }
    stop.store(true, Ordering::Relaxed);
    server.join().unwrap();
}

/// Free fall over the wire (the physics started flying with its motors stopped, no air drag):
/// every reply reads zero specific force and the NED velocity g t, and the fall is rapier's
/// semi-implicit Euler solution g Δt² k(k+1)/2 (tolerances as the unit test's: rounding,
/// 1e-12).
#[test]
fn free_fall_over_the_wire() {
    let mut s = scenario("s2qt-rectangle");
    let d = &mut s.disturbances.drag;
    (
        d.quad_linear,
        d.quad_quadratic,
        d.tool_linear,
        d.tool_quadratic,
    ) = (0.0, 0.0, 0.0, 0.0);
    let c = config_of::<2>(&s);
    let g = c.model.gravity();
    let z0 = [expected_position(&c, 0)[2], expected_position(&c, 1)[2]];
    let physics = PhysicsOptions {
        start: Start::MotorsOff,
        ..PhysicsOptions::default()
    };
    let (ports, stop, server) = start_server_with::<2>(s, physics, None);
    let mut f: Vec<FakeSitl> = ports.iter().map(|p| FakeSitl::new(*p)).collect();
    let dt = 1.0 / f64::from(RATE);
    for k in 1..=60u32 {
        let r = round(&mut f, k, &[[1000; 4]; 2]);
        let t = f64::from(k) * dt;
        let fall = g * dt * dt * f64::from(k) * f64::from(k + 1) / 2.0;
        for (i, ri) in r.iter().enumerate() {
            assert!(ri.accel_body.iter().all(|a| a.abs() < 1e-12), "{ri:?}");
            assert!((ri.velocity[2] - g * t).abs() < 1e-12, "{ri:?}");
            // positions near 1.5 m: their rounding (2e-16 each step) dominates, 1e-12
            assert!((ri.position[2] - z0[i] - fall).abs() < 1e-12, "{ri:?}");
        }
    }
    stop.store(true, Ordering::Relaxed);
    server.join().unwrap();
}

/// One round: every fake sends frame `k` with its PWM, then reads its reply.
fn round(fakes: &mut [FakeSitl], k: u32, pwm: &[[u16; 4]]) -> Vec<Reply> {
    for (f, p) in fakes.iter().zip(pwm.iter()) {
        f.send(k, *p);
    }
    fakes
        .iter_mut()
        .map(|f| f.reply(LONG).expect("a reply"))
        .collect()
}

/// Lock-step across `N` fakes: `N − 1` frames are not a round (no reply within 150 ms); the
/// last makes it (all get the same timestamp); a resent frame gets the same bytes again and is
/// not a step (the next round is at 2 Δt, not 3 Δt); a restart of one instance (its count back
/// to 0) resets the physics (the round it completes is at Δt again).
fn lockstep_across<const N: usize>(scenario: &'static str) {
    let (ports, stop, server) = start_server::<N>(scenario, None);
    let dt = 1.0 / f64::from(RATE);
    let idle = [[1000u16; 4]; N];
    let mut f: Vec<FakeSitl> = ports.iter().map(|p| FakeSitl::new(*p)).collect();
    for x in &f[..N - 1] {
        x.send(1, [1000; 4]);
    }
    for x in &mut f[..N - 1] {
        assert!(x.reply(SHORT).is_none(), "no step before every frame");
    }
    f[N - 1].send(1, [1000; 4]);
    let r1: Vec<Reply> = f.iter_mut().map(|x| x.reply(LONG).unwrap()).collect();
    assert!(r1.iter().all(|x| x.timestamp == dt), "{r1:?}");
    // SITL resends frame 1 after a second without a reply: the same reply, no step
    f[1].send(1, [1000; 4]);
    let again = f[1].reply(LONG).unwrap();
    assert_eq!(again.raw, r1[1].raw);
    assert!(
        f[0].reply(SHORT).is_none(),
        "a resend does not make a round"
    );
    let r2 = round(&mut f, 2, &idle);
    assert!(r2.iter().all(|x| x.timestamp == 2.0 * dt), "{r2:?}");
    let r3 = round(&mut f, 3, &idle);
    assert!(r3.iter().all(|x| x.timestamp == 3.0 * dt), "{r3:?}");
    // instance 0 restarts: its counter starts again
    for (i, x) in f.iter().enumerate() {
        x.send(if i == 0 { 0 } else { 4 }, [1000; 4]);
    }
    let r4: Vec<Reply> = f.iter_mut().map(|x| x.reply(LONG).unwrap()).collect();
    assert!(r4.iter().all(|x| x.timestamp == dt), "reset: {r4:?}");
    assert_eq!(r4[0].position, r1[0].position);
    stop.store(true, Ordering::Relaxed);
    let report = server.join().unwrap();
    assert_eq!(
        (
            report.lockstep.rounds,
            report.lockstep.resends,
            report.lockstep.restarts
        ),
        (4, 1, 1)
    );
}

#[test]
fn lockstep_across_two_fakes() {
    lockstep_across::<2>("s2qt-rectangle");
}

#[test]
fn lockstep_across_three_fakes() {
    lockstep_across::<3>("s3qt-pose");
}

/// Climbing at full thrust: the server's replies are, bit for bit, the in-process physics
/// stepped with the same packets (the server adds the lock-step and the wire, nothing else);
/// the vehicles leave the stand (released), climb (NED velocity z < 0) and read a specific force
/// beyond g upwards (FRD z < −g) — more than their weight on the rotors.
#[test]
fn replies_are_the_physics_stepped_in_process() {
    let (ports, stop, server) = start_server::<2>("s2qt-rectangle", None);
    let mut direct =
        ArduPhysics::<2>::new(config::<2>("s2qt-rectangle"), PhysicsOptions::default()).unwrap();
    let mut f: Vec<FakeSitl> = ports.iter().map(|p| FakeSitl::new(*p)).collect();
    let g = direct.model().gravity();
    let pwm = [[1900u16, 1900, 1900, 1900]; 2];
    let mut json = String::new();
    for k in 1..=60u32 {
        let r = round(&mut f, k, &pwm);
        let packets: [ServoPacket; 2] = core::array::from_fn(|i| {
            let mut p = [1500u16; 32];
            p[..4].copy_from_slice(&pwm[i]);
            p[16..].fill(0);
            ServoPacket {
                frame_rate: RATE,
                frame_count: k,
                pwm: p,
                channels: 16,
            }
        });
        direct.step(&packets, 1.0 / f64::from(RATE));
        for (i, ri) in r.iter().enumerate() {
            direct
                .vehicle_state(i)
                .unwrap()
                .write_json(&mut json)
                .unwrap();
            assert_eq!(ri.raw, json.trim_matches('\n'), "round {k}, vehicle {i}");
        }
        if k == 60 {
            for ri in &r {
                assert!(ri.velocity[2] < 0.0 && ri.accel_body[2] < -g, "{ri:?}");
            }
        }
    }
    stop.store(true, Ordering::Relaxed);
    server.join().unwrap();
}

/// A silent instance is named: with an idle timeout of 300 ms and one of two fakes sending,
/// serving ends `idle` and names instance 1 and its port.
#[test]
fn a_silent_instance_is_named() {
    let (ports, _stop, server) =
        start_server::<2>("s2qt-rectangle", Some(Duration::from_millis(300)));
    let f = FakeSitl::new(ports[0]);
    f.send(1, [1000; 4]);
    let report = server.join().unwrap();
    assert_eq!(report.ended_by, "idle");
    let why = report.why.unwrap();
    assert!(
        why.contains(&format!("instance 1 (UDP {}, no frame yet)", ports[1]))
            && !why.contains("instance 0"),
        "{why}"
    );
}

/// Datagrams that are not servo packets are counted and never stepped on.
#[test]
fn foreign_datagrams_are_ignored() {
    let (ports, stop, server) = start_server::<2>("s2qt-rectangle", None);
    let mut f: Vec<FakeSitl> = ports.iter().map(|p| FakeSitl::new(*p)).collect();
    f[0].sock.send_to(b"hello", ports[0]).unwrap();
    f[1].sock.send_to(&[0u8; 40], ports[1]).unwrap();
    let r = round(&mut f, 1, &[[1000; 4]; 2]);
    assert_eq!(r[0].timestamp, 1.0 / f64::from(RATE));
    stop.store(true, Ordering::Relaxed);
    let report = server.join().unwrap();
    assert_eq!(report.malformed, vec![1, 1]);
    assert_eq!(report.lockstep.rounds, 1);
}

/// A fresh directory under the temporary directory for one test.
#[cfg(target_os = "linux")]
fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("smqt-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The fake `arducopter` (tests/fake_arducopter.py, executable in git), run where it is: a copy
/// written by one test thread can be exec'd while another thread's fork still holds it open
/// for writing, and the exec fails with ETXTBSY ("text file busy"), as it once did here.
#[cfg(target_os = "linux")]
fn fake_binary(_dir: &std::path::Path) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fake_arducopter.py")
}

#[cfg(target_os = "linux")]
fn pid_of(dir: &std::path::Path, i: usize) -> u32 {
    let f = dir.join(format!("instance-{i}/pid.txt"));
    for _ in 0..200 {
        if let Ok(s) = std::fs::read_to_string(&f) {
            if let Ok(p) = s.trim().parse() {
                return p;
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    panic!("no {}", f.display());
}

/// A launched run of the fakes on `s3qt-pose` (noise off) for `duration` s of physics: the
/// launch spec in `dir/run` (`defaults` given), free ports, a status line every `status_every`.
#[cfg(target_os = "linux")]
fn launched_run(
    dir: &std::path::Path,
    defaults: Option<std::path::PathBuf>,
    duration: f64,
    status_every: Duration,
) -> (
    smqt_mavlink::sitl::ardupilot_launch::LaunchSpec,
    ServerOptions,
    ServeLimits,
    Scenario,
) {
    use smqt_mavlink::sitl::ardupilot_launch::{LaunchSpec, DEFAULT_HOME};
    let spec = LaunchSpec {
        binary: fake_binary(dir),
        defaults,
        home: DEFAULT_HOME.into(),
        first_sysid: 1,
        speedup: 1.0,
        dir: dir.join("run"),
    };
    let opts = ServerOptions {
        base_port: 0,
        mocap_port: 0,
        status_every,
        ..ServerOptions::default()
    };
    let limits = ServeLimits {
        duration: Some(duration),
        stop: None,
        idle_timeout: Some(Duration::from_secs(20)),
    };
    let mut s = builtin("s3qt-pose").unwrap();
    s.sensors.noise = false;
    (spec, opts, limits, s)
}

/// The launcher end to end: `run_scenario` starts three fake `arducopter`s (each records its
/// argv, speaks the protocol, ignores SIGTERM), serves 0.25 s of physics in lock-step with them
/// (300 rounds at 1200 Hz), and stops them: after it returns no process is left (SIGKILL after
/// the grace, reaped). Each got SITL's command line: `--model JSON`, `-I i`, `--sysid 1+i`,
/// `--home`, `--sim-port-out` = the port bound for it, `--defaults USER,instance-i/smqt.parm`.
#[cfg(target_os = "linux")]
#[test]
fn launcher_starts_serves_and_kills() {
    use smqt_mavlink::sitl::ardupilot_launch::DEFAULT_HOME;
    use smqt_mavlink::sitl::ardupilot_server::run_scenario;
    let dir = temp_dir("launch");
    let user = dir.join("user.parm");
    std::fs::write(&user, "SIM_RATE_HZ 1200\n").unwrap();
    let (spec, opts, limits, s) =
        launched_run(&dir, Some(user.clone()), 0.25, Duration::from_secs(5));
    let mut ports = Vec::new();
    let report = run_scenario(
        &s,
        &opts,
        Some(&spec),
        &limits,
        &mut |info| ports = info.physics.iter().map(|a| a.port()).collect(),
        &mut |l| eprintln!("server: {l}"),
    )
    .unwrap();
    assert_eq!(report.ended_by, "duration", "{report:?}");
    assert_eq!(report.lockstep.rounds, 300);
    eprintln!(
        "fake SITLs x3: real-time factor {:.2} over {:.2} s",
        report.real_time_factor, report.wall_lockstep
    );
    for (i, port) in ports.iter().enumerate() {
        let d = dir.join(format!("run/instance-{i}"));
        let argv = std::fs::read_to_string(d.join("argv.txt")).unwrap();
        let a: Vec<&str> = argv.lines().collect();
        let value = |flag: &str| a[a.iter().position(|x| *x == flag).unwrap() + 1];
        assert_eq!(value("--model"), "JSON");
        assert_eq!(value("-I"), i.to_string());
        assert_eq!(value("--sysid"), (i + 1).to_string());
        assert_eq!(value("--home"), DEFAULT_HOME);
        assert_eq!(value("--sim-port-out"), port.to_string());
        assert_eq!(
            value("--serial0"),
            "tcp:0",
            "SERIAL0 must not hold the boot"
        );
        let defaults = value("--defaults");
        let (u, ours) = defaults.split_once(',').unwrap();
        assert_eq!(std::path::Path::new(u), user.canonicalize().unwrap());
        assert!(
            ours.ends_with(&format!("instance-{i}/smqt.parm")),
            "{defaults}"
        );
        let parm = std::fs::read_to_string(ours).unwrap();
        assert!(
            parm.contains("\nFRAME_CLASS 1\n") && parm.contains("\nMOT_THST_HOVER "),
            "{parm}"
        );
        let pid = pid_of(&dir.join("run"), i);
        assert!(
            !std::path::Path::new(&format!("/proc/{pid}")).exists(),
            "instance {i} (pid {pid}) still runs"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// An instance killed mid-run (its autopilot died): the server retires it — its vehicle's
/// motors off — and the plant goes on in lock-step with the other two to the end, which a
/// ground station needs to see the failure and land the rest (before, the whole plant stopped:
/// every other SITL waited for its reply, frozen, and answered no LAND). The run reports it.
#[cfg(target_os = "linux")]
#[test]
fn a_killed_instance_is_retired_and_the_others_fly_on() {
    use smqt_mavlink::sitl::ardupilot_server::run_scenario;
    let dir = temp_dir("kill");
    let (spec, opts, limits, s) = launched_run(&dir, None, 2.0, Duration::from_millis(20));
    let run = dir.join("run");
    // kill instance 1 from the first status line past 0.1 s of physics (every 20 ms of wall
    // time), so that it dies mid-run, whatever the machine's speed
    let mut killed = None;
    let mut lines = Vec::new();
    let report = run_scenario(&s, &opts, Some(&spec), &limits, &mut |_| {}, &mut |l| {
        eprintln!("server: {l}");
        let t: Option<f64> = l
            .strip_prefix("physics t ")
            .and_then(|r| r.split(' ').next())
            .and_then(|x| x.parse().ok());
        if killed.is_none() && t.is_some_and(|t| t > 0.1) {
            let pid = pid_of(&run, 1);
            let _ = std::process::Command::new("kill")
                .args(["-9", &pid.to_string()])
                .status();
            killed = Some((pid, t.unwrap_or(0.0)));
        }
        lines.push(l.to_string());
    })
    .unwrap();
    let (pid, t_kill) = killed.expect("no status line past 0.1 s");
    assert!(t_kill < 1.0, "killed at {t_kill} s: not mid-run");
    assert_eq!(report.ended_by, "duration", "{report:?}");
    assert_eq!(report.lockstep.rounds, 2400, "2 s at 1200 Hz");
    assert_eq!(report.exited.len(), 1, "{report:?}");
    assert_eq!(report.exited[0].0, 1);
    assert!(
        report.exited[0].1.contains("instance 1 exited"),
        "{report:?}"
    );
    assert!(
        lines
            .iter()
            .any(|l| l.contains("motors are off") && l.contains("with 2 instance(s)")),
        "{lines:?}"
    );
    assert!(!std::path::Path::new(&format!("/proc/{pid}")).exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Dropping the launcher (an error path: nothing calls `stop`) kills the instances too, though
/// they ignore SIGTERM; a missing binary is refused naming it, before anything starts.
#[cfg(target_os = "linux")]
#[test]
fn dropped_launcher_kills_and_bad_binary_is_named() {
    use smqt_mavlink::sitl::ardupilot_launch::{
        InstanceParams, LaunchSpec, Launched, DEFAULT_HOME, GRACE,
    };
    use smqt_mavlink::sitl::ardupilot_physics::MotorCurve;
    let dir = temp_dir("drop");
    let spec = LaunchSpec {
        binary: fake_binary(&dir),
        defaults: None,
        home: DEFAULT_HOME.into(),
        first_sysid: 5,
        speedup: 1.0,
        dir: dir.join("run"),
    };
    let p = InstanceParams {
        motors: MotorCurve::default(),
        hover_fraction: 0.3,
    };
    // nobody answers on these ports: the fakes resend every second, as SITL does
    let l = Launched::start(&spec, &[p, p], &[1, 2]).unwrap();
    let pids = [pid_of(&dir.join("run"), 0), pid_of(&dir.join("run"), 1)];
    assert_eq!(l.pids(), pids.to_vec());
    let t0 = std::time::Instant::now();
    drop(l);
    // SIGTERM is ignored: the kill comes after the grace
    assert!(t0.elapsed() >= GRACE, "{:?}", t0.elapsed());
    for pid in pids {
        assert!(
            !std::path::Path::new(&format!("/proc/{pid}")).exists(),
            "pid {pid} still runs"
        );
    }
    let bad = LaunchSpec {
        binary: dir.join("no-such-arducopter"),
        ..spec
    };
    let e = Launched::start(&bad, &[p], &[1]).unwrap_err().to_string();
    assert!(
        e.contains("--ardupilot-bin") && e.contains("no-such-arducopter"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// An instances' directory given relative to the working directory (`--ardupilot-dir run`) is
/// made absolute: each instance runs in its own `instance-i`, where a relative `--defaults` path
/// to its `smqt.parm` would not exist (ArduPilot would not find its parameters; the fake exits).
#[cfg(target_os = "linux")]
#[test]
fn a_relative_instance_directory_is_made_absolute() {
    use smqt_mavlink::sitl::ardupilot_launch::{
        InstanceParams, LaunchSpec, Launched, DEFAULT_HOME,
    };
    use smqt_mavlink::sitl::ardupilot_physics::MotorCurve;
    let dir = temp_dir("relative");
    // the same directory, relative to the working directory: up to / and down again
    let cwd = std::env::current_dir().unwrap();
    let mut rel = std::path::PathBuf::new();
    for _ in cwd.components().skip(1) {
        rel.push("..");
    }
    rel.push(dir.strip_prefix("/").unwrap());
    rel.push("run");
    assert!(rel.is_relative());
    let spec = LaunchSpec {
        binary: fake_binary(&dir),
        defaults: None,
        home: DEFAULT_HOME.into(),
        first_sysid: 1,
        speedup: 1.0,
        dir: rel,
    };
    let p = InstanceParams {
        motors: MotorCurve::default(),
        hover_fraction: 0.3,
    };
    let l = Launched::start(&spec, &[p], &[1]).unwrap();
    let _ = pid_of(&dir.join("run"), 0);
    let argv = std::fs::read_to_string(dir.join("run/instance-0/argv.txt")).unwrap();
    let a: Vec<&str> = argv.lines().collect();
    let defaults = a[a.iter().position(|x| *x == "--defaults").unwrap() + 1];
    let parm = std::path::Path::new(defaults);
    assert!(parm.is_absolute(), "{defaults}");
    assert!(parm.exists(), "{defaults}");
    drop(l);
    let _ = std::fs::remove_dir_all(&dir);
}
