//! `smqt fly FLIGHT.toml`: a flight with real (or SITL) vehicles over MAVLink — the state
//! machine of `smqt_mavlink::flight` at the flight file's control rate, logged to MCAP like a
//! simulation. Ctrl-C (SIGINT, SIGTERM, SIGHUP) aborts the flight: every vehicle is sent its
//! land mode, the log is finished.
//!
//! `smqt fly --check FLIGHT.toml` validates everything a flight needs — the flight file, its
//! scenario (compiled), its signing key file (read), every link URL (parsed) — and sends
//! nothing, opens no socket: exit 0 when it would fly, 2 with `file:line:column` and the key
//! when not.
//!
//! Exit codes: 0 the flight completed; 3 it aborted (the reason is printed) or its log failed; 2
//! bad input (the flight file, with `file:line:column`, or what it names and cannot be used: the
//! scenario, the signing key file, a URL that does not open); 128 + signal when a signal
//! aborted it.

use std::path::PathBuf;

use clap::Args;
use smqt_mavlink::flight::config::Flight;
use smqt_mavlink::flight::run::{fly, FlightReport, FlyError};
use smqt_sim::mcap_log::McapRecorder;
use smqt_sim::record::{NullRecorder, Recorder};

use crate::failure::Failure;
use crate::output::{self, Output};
use crate::signals::{self, StopSignals};

/// Examples shown after `smqt fly --help`.
pub const AFTER_HELP: &str = "\
Examples:
  smqt sitl --builtin s2qt-rectangle &          two PX4-like SITL vehicles on UDP 14600, 14601, mocap on 14602
  smqt fly flight.toml -o flight.mcap           fly them (see crates/smqt-mavlink/src/flight/config.rs)
  smqt fly flight.toml --no-log --json          the flight report as JSON
  smqt fly --check flight.toml                  validate the flight file, its scenario, key and URLs; send nothing
  smqt summary flight.mcap                      the log, as for a simulation

Ctrl-C aborts: every vehicle is sent its land mode (PX4 AUTO.LAND, ArduPilot LAND).";

/// Arguments of `smqt fly`.
#[derive(Args, Debug)]
pub struct FlyArgs {
    /// The flight file (FLIGHT.toml).
    pub input: PathBuf,
    /// The MCAP log to write (default: flight-<scenario>.mcap).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Write no log.
    #[arg(long, conflicts_with = "output")]
    pub no_log: bool,
    /// Print the flight report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Validate the flight file (its scenario, signing key file, link URLs) and send nothing:
    /// exit 0 when it would fly, 2 when not.
    #[arg(long, conflicts_with_all = ["output", "no_log", "json"])]
    pub check: bool,
}

/// `--check`: what was validated, one line each.
fn check_summary(input: &std::path::Path, flight: &Flight) -> String {
    let f = &flight.file;
    let scenario = f
        .scenario
        .builtin
        .clone()
        .or_else(|| {
            f.scenario
                .file
                .as_ref()
                .map(|p| smqt_sim::show_path::show(p).to_string())
        })
        .unwrap_or_default();
    let mut out = format!(
        "{}: ok (nothing sent)\nscenario: {scenario}, mission {} s at {} Hz\nmocap: system {} at {}\n",
        smqt_sim::show_path::show(input),
        f.flight
            .mission_s
            .map_or_else(|| flight.scenario.duration.to_string(), |m| m.to_string()),
        f.flight.rate_hz,
        f.mocap.system_id,
        f.mocap.url,
    );
    for (i, v) in f.vehicles.iter().enumerate() {
        out += &format!(
            "vehicle {i}: system {} ({:?}) at {}\n",
            v.system_id, v.autopilot, v.url
        );
    }
    out += &format!(
        "signing: {}\n",
        if flight.key.is_some() { "on" } else { "off" }
    );
    out
}

fn report_json(r: &FlightReport) -> serde_json::Value {
    // the counters serialise with their field names (LinkCounters, MocapCounters derive it)
    let counters = |c: &smqt_mavlink::link::LinkCounters| {
        serde_json::to_value(c).unwrap_or(serde_json::Value::Null)
    };
    serde_json::json!({
        "outcome": r.outcome,
        "abort_reason": r.abort_reason,
        "transitions": r.transitions.iter().map(|(t, from, to, why)| serde_json::json!({
            "t": t, "from": from, "to": to, "reason": why,
        })).collect::<Vec<_>>(),
        "ticks": r.ticks,
        "setpoint_ticks": r.setpoint_ticks,
        "rate_hz": r.rate_hz,
        "late_ticks": r.late_ticks,
        "mission_tip_rms": r.mission_tip_rms,
        "mission_tip_max": r.mission_tip_max,
        "mission": serde_json::to_value(&r.mission).unwrap_or(serde_json::Value::Null),
        "links": r.links.iter().map(counters).collect::<Vec<_>>(),
        "mocap_link": counters(&r.mocap_link),
        "mocap": serde_json::to_value(r.mocap).unwrap_or(serde_json::Value::Null),
        "timing": serde_json::to_value(r.timing).unwrap_or(serde_json::Value::Null),
        "wall_s": r.wall_s,
    })
}

/// Runs `smqt fly`.
pub fn command(args: FlyArgs, quiet: bool) -> Result<u8, Failure> {
    let flight = Flight::from_path(&args.input).map_err(|d| Failure::input(d.to_string()))?;
    if args.check {
        if !quiet {
            output::print_stdout(&check_summary(&args.input, &flight));
        }
        return Ok(0);
    }
    let name = flight
        .file
        .scenario
        .builtin
        .clone()
        .unwrap_or_else(|| "flight".into());
    let log = if args.no_log {
        None
    } else {
        let path = args
            .output
            .clone()
            .unwrap_or_else(|| output::default_log_name(&format!("flight-{name}")));
        let out = Output::prepare(&path, "log")?;
        let rec = McapRecorder::create(out.write_path()).map_err(|e| {
            Failure::input(format!(
                "cannot create the log {}: {e}",
                smqt_sim::show_path::show(&path)
            ))
        })?;
        Some((out, rec, path))
    };
    let stop_signals = StopSignals::install();
    let stop_name = || signals::name(stop_signals.received()).to_string();
    // every transition on stderr as it happens (also with --json, whose report goes to stdout)
    let mut progress = |line: &str| {
        if !quiet {
            output::print_stderr(line);
        }
    };
    let (report, log) = match log {
        Some((out, mut rec, path)) => {
            let r = fly(
                &flight,
                &mut rec,
                &stop_signals.stop,
                &stop_name,
                &mut progress,
            );
            drop(rec);
            (r, Some((out, path)))
        }
        None => {
            let mut null = NullRecorder;
            let rec: &mut dyn Recorder = &mut null;
            (
                fly(&flight, rec, &stop_signals.stop, &stop_name, &mut progress),
                None,
            )
        }
    };
    // what the flight file names and cannot be used (its scenario, signing key file, a URL that
    // does not open) is bad input, exit 2, with the file; a failing log is a run failure, 3
    let report = report.map_err(|e| match e {
        FlyError::Setup(m) => {
            Failure::input(format!("{}: {m}", smqt_sim::show_path::show(&args.input)))
        }
        other => Failure::run(other.to_string()),
    })?;
    if let Some((out, path)) = log {
        out.commit()?;
        if !quiet && !args.json {
            output::print_stderr(&format!("log: {}", smqt_sim::show_path::show(&path)));
        }
    }
    if args.json {
        output::print_stdout(&format!("{}\n", report_json(&report)));
    } else if !quiet {
        let rms = report
            .mission_tip_rms
            .map_or("-".into(), |r| format!("{:.4} m", r));
        output::print_stdout(&format!(
            "outcome: {}{}\nticks: {} ({:.1} Hz, {} late), setpoint ticks: {}\nmission tip error RMS: {rms}\n",
            report.outcome,
            report
                .abort_reason
                .as_ref()
                .map_or(String::new(), |r| format!(" ({r})")),
            report.ticks,
            report.rate_hz,
            report.late_ticks,
            report.setpoint_ticks,
        ));
    }
    Ok(match (&report.abort_reason, stop_signals.received()) {
        (None, _) => 0,
        (Some(_), Some(s)) => signals::exit_code(Some(s)),
        (Some(_), None) => 3,
    })
}
