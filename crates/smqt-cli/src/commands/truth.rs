//! `smqt truth FLIGHT.mcap --sitl SITL.mcap`: the true tip error of a flight's mission, from the
//! log of the SITL it flew against ([`smqt_mavlink::flight::truth`]: each mission frame's
//! reference paired with the plant's true tip through the mocap clock's offset the flight kept).
//! A log that is not an smqt log, or damaged, is bad input (exit 2, the reader's message); so is
//! a flight log without its `smqt.flight` record, or a SITL log that does not cover the mission
//! (each message names the file and the key or the times).

use std::collections::BTreeMap;
use std::path::Path;

use smqt_mavlink::flight::truth::{
    mission_truth, FlightTiming, SitlTiming, Truth, TruthError, FLIGHT_METADATA, SITL_METADATA,
};
use smqt_sim::show_path::show;

use crate::failure::Failure;
use crate::{log_summary, print};

fn mm(x: f64) -> String {
    smqt_core::shown::fixed(1e3 * x, 2).to_string()
}

/// The report's table.
fn table(t: &Truth) -> String {
    let shifted = |s: Option<f64>| s.map_or_else(|| "n/a".into(), |x| format!("{} mm", mm(x)));
    let rows = [
        ("mission frames".to_string(), t.frames.to_string()),
        (
            "tip error RMS / max, true".into(),
            format!("{} mm / {} mm", mm(t.tip_rms), mm(t.tip_max)),
        ),
        (
            "mean tip error N / E / D, true".into(),
            format!(
                "{} / {} / {} mm",
                mm(t.tip_error_mean_world[0]),
                mm(t.tip_error_mean_world[1]),
                mm(t.tip_error_mean_world[2])
            ),
        ),
        (
            "tip error RMS, measured (mocap)".into(),
            format!("{} mm", mm(t.measured_tip_rms)),
        ),
        (
            "clock offset (fly − SITL), release".into(),
            format!(
                "{} s, {} s",
                smqt_core::shown::fixed(t.clock_offset_s, 6),
                smqt_core::shown::fixed(t.release_clock_s, 3)
            ),
        ),
        (
            "true RMS with the offset +1 / −1 ms".into(),
            format!(
                "{} / {}",
                shifted(t.tip_rms_shifted[0]),
                shifted(t.tip_rms_shifted[1])
            ),
        ),
        (
            "SITL frame spacing, largest".into(),
            format!(
                "{} ms",
                smqt_core::shown::fixed(1e3 * t.sitl_spacing_max_s, 2)
            ),
        ),
    ];
    let w = rows
        .iter()
        .map(|(k, _)| k.chars().count())
        .max()
        .unwrap_or(0);
    rows.iter()
        .map(|(k, v)| format!("{k:<w$}  {v}\n"))
        .collect()
}

/// The metadata record `name` of the log at `path`, parsed by `parse`; its absence or a bad value
/// is bad input naming the file (`writer`: the command and the version that write it).
fn record<T>(
    c: &smqt_sim::mcap_log::LogContents,
    path: &Path,
    name: &str,
    writer: &str,
    parse: impl Fn(&BTreeMap<String, String>) -> Result<T, TruthError>,
) -> Result<T, Failure> {
    let m = c.metadata.get(name).ok_or_else(|| {
        Failure::input(format!(
            "{}: no `{name}` metadata: not a log of {writer}",
            show(path)
        ))
    })?;
    parse(m).map_err(|e| Failure::input(format!("{}: {e}", show(path))))
}

/// Runs `smqt truth`.
pub fn command(flight: &Path, sitl: &Path, json: bool, quiet: bool) -> Result<u8, Failure> {
    let f = log_summary::read(flight, quiet)?;
    let s = log_summary::read(sitl, quiet)?;
    let timing = record(
        &f,
        flight,
        FLIGHT_METADATA,
        "`smqt fly`, or one written before flights kept their clock offset",
        FlightTiming::from_metadata,
    )?;
    let sitl_timing = record(
        &s,
        sitl,
        SITL_METADATA,
        "`smqt sitl -o`, or one written before SITLs kept their release clock",
        SitlTiming::from_metadata,
    )?;
    let truth = mission_truth(&f.frames, &timing, &s.frames, &sitl_timing)
        .map_err(|e| Failure::input(format!("{} against {}: {e}", show(flight), show(sitl))))?;
    if json {
        print::println(
            &serde_json::to_string_pretty(&truth).map_err(|e| Failure::run(e.to_string()))?,
        );
    } else if !quiet {
        print::write_stdout(&table(&truth));
    }
    Ok(0)
}
