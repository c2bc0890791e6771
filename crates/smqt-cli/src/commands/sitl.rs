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
  smqt sitl --builtin s2qt-rectangle --autopilot ardupilot --ardupilot-boot-mode land   # ArduCopter's rules";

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
}

/// Runs `smqt sitl`.
pub fn command(args: SitlArgs, quiet: bool) -> Result<u8, Failure> {
    let scenario = input::scenario_from(args.input.as_deref(), args.builtin.as_deref())?;
    if let Some(d) = args.duration {
        input::check_duration(d)?;
    }
    if !(args.thrust_expo.is_finite() && (0.0..=1.0).contains(&args.thrust_expo)) {
        return Err(Failure::input(format!(
            "--thrust-expo must be in [0, 1] (got {})",
            smqt_core::shown::Num(args.thrust_expo)
        )));
    }
    if !(args.ground_depth.is_finite() && args.ground_depth > 0.0) {
        return Err(Failure::input(format!(
            "--ground-depth must be a positive number of metres (got {})",
            smqt_core::shown::Num(args.ground_depth)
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
