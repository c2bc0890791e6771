//! `smqt sitl`: the scenario's plant with each quadrotor a MAVLink vehicle behaving like PX4 in
//! offboard (crates/smqt-mavlink, module `sitl`: ports, ids, clock and rules are documented
//! there).
//!
//! Prints one line per endpoint (`vehicle i  sysid …  comp …  udp ADDR`, with ` tcp ADDR` when
//! listening on TCP, then `mocap …`), then
//! `ready`, on stdout; every vehicle event (arming, mode changes, refusals, failsafes, release,
//! touchdown) on stderr unless `--quiet`; at the end one `counters` line per endpoint on stderr.
//! Exit code: 0 at the duration or on a stop signal's own code (130 for Ctrl-C), 3 when the
//! plant failed (a runaway state), 2 for bad input.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

use clap::Args;
use smqt_mavlink::sitl::clock::{ClockMode, ServeLimits};
use smqt_mavlink::sitl::endpoint::read_signing_key;
use smqt_mavlink::sitl::{self as engine, SitlOptions};
use smqt_sim::mcap_log::McapRecorder;
use smqt_sim::record::NullRecorder;

use crate::failure::Failure;
use crate::input;
use crate::output::{self, Output};
use crate::signals::{self, StopSignals};

/// Examples shown after `smqt sitl --help`.
pub const AFTER_HELP: &str = "\
Each quadrotor i is MAVLink system 1+i, component 1, on UDP 127.0.0.1:(base-port + i); the
tool's motion capture (ODOMETRY, ATT_POS_MOCAP) comes from system 200, component 197, on
base-port + N. A ground station talks first (e.g. its HEARTBEAT) and is answered at its address.

Examples:
  smqt sitl --builtin s2qt-rectangle                 # real time, ports 14600.. until Ctrl-C
  smqt sitl --builtin s3qt-pose --base-port 0        # free ports, printed
  smqt sitl scenarios/s2qt-rectangle.toml --lockstep --duration 20 -o sitl.mcap
  smqt sitl --builtin s2qt-rectangle --signing-key key.bin   # require MAVLink 2 signing
  smqt sitl --builtin s2qt-rectangle --tcp-base-port 5760    # also TCP 5760, 5770 (+ mocap 5780)
  smqt sitl --builtin s2qt-rectangle --target-base 127.0.0.1:14540   # to a ground on udpin://
  smqt sitl --builtin s2qt-rectangle --autopilot ardupilot --ardupilot-boot-mode land   # ArduCopter's rules

ArduPilot SITL on smqt's physics (docs/ARDUPILOT_SITL.md): the plant answers N ArduCopter SITL
instances over ArduPilot's JSON interface, lock-step, instance i on UDP 9002 + 10 i; the mocap
as above. Point --ardupilot-bin at your own arducopter build to have smqt start (and kill) them:
  smqt sitl --builtin s2qt-rectangle --physics ardupilot-json           # you start the SITLs
  smqt sitl --builtin s3qt-pose --physics ardupilot-json \
            --ardupilot-bin ~/ardupilot/build/sitl/bin/arducopter --defaults my-copter.parm";

/// Arguments of `smqt sitl`.
#[derive(Args, Debug)]
pub struct SitlArgs {
    /// The scenario file (or give --builtin).
    #[arg(value_name = "SCENARIO", required_unless_present = "builtin")]
    pub input: Option<PathBuf>,
    /// A built-in scenario instead of a file.
    #[arg(long, value_name = "NAME", conflicts_with = "input")]
    pub builtin: Option<String>,
    /// Vehicle i on UDP port P+i, the mocap on P+N; 0: free ports.
    #[arg(long, value_name = "P", default_value_t = engine::DEFAULT_BASE_PORT)]
    pub base_port: u16,
    /// Lock-step clock: one control period per setpoint round or MAV_CMD_USER_1 step request.
    #[arg(long)]
    pub lockstep: bool,
    /// Stop after this much SITL-clock time (s); default: until Ctrl-C.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Require MAVLink 2 signing with the key in FILE (32 raw bytes or 64 hex digits).
    #[arg(long, value_name = "FILE")]
    pub signing_key: Option<PathBuf>,
    /// Also send every vehicle's and the mocap's stream to this address.
    #[arg(long, value_name = "HOST:PORT")]
    pub target: Option<SocketAddr>,
    /// Vehicle i also sends its stream to PORT+i, the mocap to PORT+N (PX4 SITL instance i's
    /// remote port 14540+i): for a ground listening with udpin://HOST:PORT+i.
    #[arg(long, value_name = "HOST:PORT")]
    pub target_base: Option<SocketAddr>,
    /// Vehicle i also listens on TCP port P+10i, the mocap on P+10N (ArduPilot SITL instance
    /// i's SERIAL0 on 5760+10i): for a ground connecting with tcp://; 0: free ports, printed.
    #[arg(long, value_name = "P")]
    pub tcp_base_port: Option<u16>,
    /// Exponent of the vehicles' command → thrust curve, in [0, 1] (a PX4 with THR_MDL_FAC = 0
    /// and motors of this exponent).
    #[arg(long, value_name = "E", default_value_t = engine::plant::DEFAULT_THRUST_EXPO)]
    pub thrust_expo: f64,
    /// Whose rules the vehicles follow: `px4` (offboard) or `ardupilot` (ArduCopter in
    /// GUIDED_NOGPS: LAND not armable, setpoints dropped outside a guided mode, disarm refused
    /// in the air; crates/smqt-mavlink/src/sitl/ardupilot_rules.rs).
    #[arg(long, value_name = "AUTOPILOT", default_value = "px4", value_parser = ["px4", "ardupilot"])]
    pub autopilot: String,
    /// ArduPilot only: the mode the vehicles boot in (`land` stands for "after a flight").
    #[arg(long, value_name = "MODE", default_value = "stabilize", value_parser = ["stabilize", "land", "guided_nogps"])]
    pub ardupilot_boot_mode: String,
    /// Depth of the ground plane below the initial tool tip (m).
    #[arg(long, value_name = "M", default_value_t = engine::plant::DEFAULT_GROUND_DEPTH)]
    pub ground_depth: f64,
    /// Write the flown periods to this MCAP log.
    #[arg(short = 'o', long = "output", value_name = "LOG.mcap")]
    pub output: Option<PathBuf>,
    /// The ArduPilot SITL options (`--physics ardupilot-json`).
    #[command(flatten)]
    pub ardupilot: Box<ArduJsonArgs>,
}

/// `smqt sitl`'s options of ArduPilot SITL on smqt's physics (boxed: the command's arguments
/// stay small).
#[derive(Args, Debug)]
#[command(next_help_heading = "ArduPilot SITL on smqt's physics")]
pub struct ArduJsonArgs {
    /// Whose vehicles fly the plant: `smqt` (smqt's PX4/ArduCopter stand-ins, MAVLink per
    /// vehicle) or `ardupilot-json` (N ArduCopter SITL processes over ArduPilot's JSON physics
    /// interface, lock-step; docs/ARDUPILOT_SITL.md).
    #[arg(long, value_name = "PHYSICS", default_value = "smqt", value_parser = ["smqt", "ardupilot-json"])]
    pub physics: String,
    /// ardupilot-json: instance i's physics port is P + 10 i (SITL's 9002 + 10 i for `-I i`).
    #[arg(long, value_name = "P", default_value_t = smqt_mavlink::sitl::ardupilot_json::BASE_PORT)]
    pub physics_port: u16,
    /// ardupilot-json: start one instance of this `arducopter` binary per quadrotor (and kill
    /// them at the end).
    #[arg(long, value_name = "PATH")]
    pub ardupilot_bin: Option<PathBuf>,
    /// ardupilot-json with --ardupilot-bin: your parameter defaults file, read before smqt's.
    #[arg(long, value_name = "FILE", requires = "ardupilot_bin")]
    pub defaults: Option<PathBuf>,
    /// ardupilot-json: every instance's home, LAT,LON,ALT,HDG (passed to the instances with
    /// --ardupilot-bin; give your own SITLs the same). Its altitude sets the air density the
    /// rotors push (docs/ARDUPILOT_SITL.md, "Air density").
    #[arg(long, value_name = "LAT,LON,ALT,HDG", allow_hyphen_values = true, default_value = smqt_mavlink::sitl::ardupilot_launch::DEFAULT_HOME)]
    pub home: String,
    /// ardupilot-json with --ardupilot-bin: the instances' directory (default: a new one in
    /// the temporary directory).
    #[arg(long, value_name = "DIR", requires = "ardupilot_bin")]
    pub ardupilot_dir: Option<PathBuf>,
    /// ardupilot-json with --ardupilot-bin: SITL's --speedup (each SITL paces itself to this
    /// many times real time; the lock-step's real-time factor is at most this).
    #[arg(
        long,
        value_name = "S",
        requires = "ardupilot_bin",
        default_value_t = 1.0
    )]
    pub speedup: f64,
    /// ardupilot-json: stop when no round came for this long (s); default: wait (Ctrl-C).
    #[arg(long, value_name = "S")]
    pub idle_timeout: Option<f64>,
}

/// Runs `smqt sitl`.
pub fn command(args: SitlArgs, quiet: bool) -> Result<u8, Failure> {
    let scenario = input::scenario_from(args.input.as_deref(), args.builtin.as_deref())?;
    if let Some(d) = args.duration {
        input::check_duration(d)?;
    }
    if !(args.ground_depth.is_finite() && args.ground_depth > 0.0) {
        return Err(Failure::input(format!(
            "--ground-depth must be a positive number of metres (got {})",
            smqt_core::shown::Num(args.ground_depth)
        )));
    }
    if args.ardupilot.physics == "ardupilot-json" {
        return ardupilot_json(&args, &scenario, quiet);
    }
    for (given, name) in [
        (args.ardupilot.ardupilot_bin.is_some(), "--ardupilot-bin"),
        (args.ardupilot.idle_timeout.is_some(), "--idle-timeout"),
        (
            args.ardupilot.physics_port != smqt_mavlink::sitl::ardupilot_json::BASE_PORT,
            "--physics-port",
        ),
    ] {
        if given {
            return Err(Failure::input(format!(
                "{name} needs --physics ardupilot-json"
            )));
        }
    }
    if !(args.thrust_expo.is_finite() && (0.0..=1.0).contains(&args.thrust_expo)) {
        return Err(Failure::input(format!(
            "--thrust-expo must be in [0, 1] (got {})",
            smqt_core::shown::Num(args.thrust_expo)
        )));
    }
    let signing_key = match &args.signing_key {
        Some(p) => Some(read_signing_key(p).map_err(Failure::input)?),
        None => None,
    };
    let opts = SitlOptions {
        base_port: args.base_port,
        target: args.target,
        target_base: args.target_base,
        tcp_base_port: args.tcp_base_port,
        signing_key,
        thrust_expo: args.thrust_expo,
        ground_depth: args.ground_depth,
        autopilot: if args.autopilot == "ardupilot" {
            smqt_mavlink::autopilot::Autopilot::Ardupilot
        } else {
            smqt_mavlink::autopilot::Autopilot::Px4
        },
        ardupilot_boot_mode: match args.ardupilot_boot_mode.as_str() {
            "land" => smqt_mavlink::sitl::ardupilot_rules::ArduMode::Land,
            "guided_nogps" => smqt_mavlink::sitl::ardupilot_rules::ArduMode::GuidedNoGps,
            _ => smqt_mavlink::sitl::ardupilot_rules::ArduMode::Stabilize,
        },
        ..SitlOptions::default()
    };
    let mode = if args.lockstep {
        ClockMode::LockStep
    } else {
        ClockMode::RealTime
    };
    let signals = StopSignals::install();
    let limits = ServeLimits {
        duration: args.duration,
        stop: Some(Arc::clone(&signals.stop)),
        idle_timeout: None,
    };
    let mut log = match &args.output {
        Some(p) => {
            let out = Output::prepare(p, "log")?;
            let rec = McapRecorder::create(out.write_path()).map_err(|e| {
                Failure::input(format!(
                    "cannot create the log {}: {e}",
                    smqt_sim::show_path::show(p)
                ))
            })?;
            Some((out, rec))
        }
        None => None,
    };
    let mut null = NullRecorder;
    let recorder: &mut dyn smqt_sim::record::Recorder = match log.as_mut() {
        Some((_, rec)) => rec,
        None => &mut null,
    };
    let mut on_ready = |eps: &[engine::EndpointInfo]| {
        let mut text = String::new();
        for e in eps {
            text.push_str(&format!("{e}\n"));
        }
        for e in eps {
            if let Some((thrust, throttle)) = e.hover {
                text.push_str(&format!(
                    "hover {} thrust_n {thrust:.4} throttle {throttle:.6}\n",
                    e.name
                ));
            }
        }
        text.push_str("ready\n");
        output::print_stdout(&text);
    };
    let mut on_note = |n: &engine::vehicle::VehicleNote| {
        if quiet {
            return;
        }
        let who = if n.index == usize::MAX {
            "plant".to_string()
        } else {
            format!("vehicle {}", n.index)
        };
        output::print_stderr(&format!("[{:9.3} s] {who}: {}", n.t, n.text));
    };
    let report = engine::run_scenario(
        &scenario,
        &opts,
        mode,
        &limits,
        recorder,
        &mut on_ready,
        &mut on_note,
    )
    .map_err(|e| match e {
        engine::SitlError::Bind { .. } => Failure::input(e.to_string()),
        engine::SitlError::Build(m) => Failure::input(m),
    })?;
    if let Some((out, rec)) = log {
        drop(rec);
        out.commit()?;
    }
    if !quiet {
        output::print_stderr(&format!(
            "sitl ended ({}) after {:.2} s wall; {} real-time overruns",
            report.ended_by, report.wall, report.overruns
        ));
    }
    if !quiet {
        for (i, (link, v)) in report.stats.vehicles.iter().enumerate() {
            output::print_stderr(&format!(
                "counters vehicle {i}: setpoints {} (bad {}), commands {}, attitude sent {}, \
                 heartbeats {}; datagrams {}, malformed {}, foreign {}, unsigned {}, \
                 bad signature {}, replayed {}; tcp clients {} (refused {}, lost {})",
                v.setpoints,
                v.bad_setpoints,
                v.commands,
                v.attitude_sent,
                v.heartbeats_sent,
                link.datagrams,
                link.malformed,
                link.foreign,
                link.unsigned,
                link.bad_signature,
                link.replayed,
                link.tcp_accepted,
                link.tcp_refused,
                link.tcp_lost
            ));
        }
        let (link, samples) = report.stats.mocap;
        output::print_stderr(&format!(
            "counters mocap: samples sent {samples}; datagrams {}, malformed {}, foreign {}; \
             tcp clients {} (refused {}, lost {})",
            link.datagrams,
            link.malformed,
            link.foreign,
            link.tcp_accepted,
            link.tcp_refused,
            link.tcp_lost
        ));
    }
    if let Some(why) = &report.crash {
        output::print_stderr(&format!("error: the plant failed: {why}"));
        return Ok(3);
    }
    if report.ended_by == "stopped" {
        return Ok(signals::exit_code(signals.received()));
    }
    Ok(0)
}

/// `smqt sitl --physics ardupilot-json`: the plant as the physics of N ArduCopter SITL
/// instances (crates/smqt-mavlink/src/sitl/ardupilot_server.rs; docs/ARDUPILOT_SITL.md).
/// Prints the physics ports, the mocap endpoint, each vehicle's hover share, `ready`; a status
/// line every 5 s and every plant event on stderr; at the end the real-time factor reached.
/// Exit code: 0 at the duration, the stop signal's code on Ctrl-C, 3 when the plant failed
/// or an instance exited or stayed silent past --idle-timeout (the run failed), 2 for bad input.
fn ardupilot_json(
    args: &SitlArgs,
    scenario: &smqt_sim::scenario::Scenario,
    quiet: bool,
) -> Result<u8, Failure> {
    use smqt_mavlink::sitl::ardupilot_launch::LaunchSpec;
    use smqt_mavlink::sitl::ardupilot_physics::PhysicsOptions;
    use smqt_mavlink::sitl::ardupilot_server::{self as server, ServerInfo, ServerOptions};
    for (given, name) in [
        (args.lockstep, "--lockstep (it is always lock-step)"),
        (args.signing_key.is_some(), "--signing-key"),
        (args.output.is_some(), "-o"),
        (
            args.tcp_base_port.is_some(),
            "--tcp-base-port (ArduPilot's SITLs serve their own TCP ports)",
        ),
        (args.target_base.is_some(), "--target-base"),
        (
            args.autopilot != "px4",
            "--autopilot (the vehicles are ArduPilot's)",
        ),
    ] {
        if given {
            return Err(Failure::input(format!(
                "{name} is not an option of --physics ardupilot-json"
            )));
        }
    }
    let n = scenario
        .quad_count()
        .map_err(|e| Failure::input(e.to_string()))?;
    let idle_timeout = match args.ardupilot.idle_timeout {
        Some(s) if s.is_finite() && s > 0.0 => Some(std::time::Duration::from_secs_f64(s)),
        Some(s) => {
            return Err(Failure::input(format!(
                "--idle-timeout must be a positive number of seconds (got {})",
                smqt_core::shown::Num(s)
            )))
        }
        None => None,
    };
    let mocap_port = if args.base_port == 0 {
        0
    } else {
        u16::try_from(usize::from(args.base_port) + n).map_err(|_| {
            Failure::input(format!(
                "--base-port {} + {n} is past port 65535",
                args.base_port
            ))
        })?
    };
    let opts = ServerOptions {
        base_port: args.ardupilot.physics_port,
        mocap_port,
        target: args.target,
        physics: PhysicsOptions {
            ground_depth: args.ground_depth,
            home_altitude: smqt_mavlink::sitl::ardupilot_launch::home_altitude(
                &args.ardupilot.home,
            )
            .map_err(Failure::input)?,
            ..PhysicsOptions::default()
        },
        ..ServerOptions::default()
    };
    let launch = args.ardupilot.ardupilot_bin.as_ref().map(|bin| LaunchSpec {
        binary: bin.clone(),
        defaults: args.ardupilot.defaults.clone(),
        home: args.ardupilot.home.clone(),
        first_sysid: engine::DEFAULT_FIRST_SYSID,
        speedup: args.ardupilot.speedup,
        dir: args.ardupilot.ardupilot_dir.clone().unwrap_or_else(|| {
            std::env::temp_dir().join(format!("smqt-ardupilot-{}", std::process::id()))
        }),
    });
    let signals = StopSignals::install();
    let limits = ServeLimits {
        duration: args.duration,
        stop: Some(Arc::clone(&signals.stop)),
        idle_timeout,
    };
    let mut on_ready = |info: &ServerInfo| {
        let mut text = String::new();
        for (i, a) in info.physics.iter().enumerate() {
            text.push_str(&format!(
                "physics {i}  sysid {:<4} udp {a}\n",
                usize::from(engine::DEFAULT_FIRST_SYSID) + i
            ));
        }
        text.push_str(&format!(
            "mocap      sysid {:<4} comp {:<4} udp {}\n",
            smqt_mavlink::sitl::mocap_out::DEFAULT_MOCAP_SYSID,
            smqt_mavlink::sitl::mocap_out::MOCAP_COMPONENT,
            info.mocap
        ));
        for (i, (thrust, fraction)) in info.hover.iter().enumerate() {
            text.push_str(&format!(
                "hover vehicle {i} thrust_n {thrust:.4} thrust_fraction {fraction:.6}\n"
            ));
        }
        if let Some(d) = &info.launched_dir {
            text.push_str(&format!(
                "ardupilot {n} instances in {} (MAVLink: tcp 127.0.0.1:5760 + 10 i)\n",
                smqt_sim::show_path::show(d)
            ));
        }
        text.push_str("ready\n");
        output::print_stdout(&text);
    };
    let mut on_line = |l: &str| {
        if !quiet {
            output::print_stderr(l);
        }
    };
    let report = server::run_scenario(
        scenario,
        &opts,
        launch.as_ref(),
        &limits,
        &mut on_ready,
        &mut on_line,
    )
    .map_err(|e| match e {
        engine::SitlError::Bind { .. } => Failure::input(e.to_string()),
        engine::SitlError::Build(m) => Failure::input(m),
    })?;
    if !quiet {
        let c = report.lockstep;
        output::print_stderr(&format!(
            "sitl ended ({}) at physics t {:.3} s: {} rounds, real-time factor {:.2} \
             (physics time / wall time over {:.2} s of lock-step); resent frames answered {}, \
             restarts {}, frames replaced before their round {}, malformed datagrams {:?}, \
             send errors {}, mocap samples {}",
            report.ended_by,
            report.physics_time,
            c.rounds,
            report.real_time_factor,
            report.wall_lockstep,
            c.resends,
            c.restarts,
            c.replaced,
            report.malformed,
            report.send_errors,
            report.mocap_samples
        ));
    }
    if let Some(why) = &report.why {
        output::print_stderr(&format!("error: {why}"));
    }
    for (_, why) in &report.exited {
        output::print_stderr(&format!("error: {why}"));
    }
    if let Some(why) = &report.crash {
        output::print_stderr(&format!("error: the plant failed: {why}"));
        return Ok(3);
    }
    match report.ended_by {
        "stopped" => Ok(signals::exit_code(signals.received())),
        "idle" | "every instance exited" => Ok(3),
        // an instance that died mid-run is a failed run, though the plant went on
        _ if !report.exited.is_empty() => Ok(3),
        _ => Ok(0),
    }
}
