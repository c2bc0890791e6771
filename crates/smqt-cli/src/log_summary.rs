//! A run's summary as the CLI shows it and reads it back: the table of a
//! [`smqt_sim::summary::Summary`] (computed by smqt-sim's one
//! [`smqt_sim::summary::SummaryAccumulator`]), its exit code, and the summary of a log (the
//! stored one, or one recomputed from the log's f32 telemetry). Used by `run`, `summary`,
//! `recover` and `plot`.

use std::path::Path;

use smqt_sim::scenario::Scenario;

use crate::failure::Failure;

pub use smqt_sim::summary::Summary;

fn fmt_opt(v: Option<f64>, unit: &str, digits: usize) -> String {
    match v {
        Some(x) => format!("{}{unit}", smqt_core::shown::fixed(x, digits)),
        None => "n/a".into(),
    }
}

/// The frames a summary covers: "1201 over t = 0.00 .. 12.00 s", or "1 at t = 0.99 s" (a log
/// decimated to one frame spans no time; its time is not the run's length, which the outcome row
/// and `smqt run` give).
fn frames_row(s: &Summary) -> String {
    use smqt_core::shown::fixed;
    match (s.frames, s.last_frame_time) {
        (0, _) => "none".into(),
        (1, Some(t)) => format!("1 at t = {} s", fixed(t, 2)),
        (n, Some(t)) => format!(
            "{n} over t = {} .. {} s",
            fixed(t - s.sim_time, 2),
            fixed(t, 2)
        ),
        (n, None) => format!("{n} over {} s", fixed(s.sim_time, 2)),
    }
}

/// The human-readable table, with `extra` rows at the end.
pub fn table(s: &Summary, extra: &[(String, String)]) -> String {
    let mut rows: Vec<(String, String)> = vec![
        (
            "scenario".into(),
            smqt_sim::show_path::text(&s.scenario).to_string(),
        ),
        ("logged frames".into(), frames_row(s)),
        (
            "tip error RMS / max".into(),
            format!(
                "{:.2} cm / {:.2} cm",
                100.0 * s.tip_error_rms,
                100.0 * s.tip_error_max
            ),
        ),
        (
            format!("tip error RMS after {:.1} s", s.settle_time),
            fmt_opt(s.tip_error_rms_settled.map(|x| 100.0 * x), " cm", 2),
        ),
        (
            "tip error RMS, measured".into(),
            fmt_opt(s.tip_error_measured_rms.map(|x| 100.0 * x), " cm", 2),
        ),
        (
            "attitude error RMS / max".into(),
            format!(
                "{:.2} deg / {:.2} deg",
                s.attitude_error_rms.to_degrees(),
                s.attitude_error_max.to_degrees()
            ),
        ),
        (
            "max joint swing".into(),
            format!("{:.2} deg", s.max_swing.to_degrees()),
        ),
        (
            "min cone margin".into(),
            format!("{:.2} deg", s.min_cone_margin.to_degrees()),
        ),
        (
            "infeasible allocations".into(),
            format!("{} of {} ticks", s.infeasible_ticks, s.ticks),
        ),
        (
            "max wrench residual".into(),
            format!("{:.3e}", s.max_residual),
        ),
        (
            "solve time p50 / p99".into(),
            format!(
                "{:.1} us / {:.1} us",
                s.solve_time_p50_us, s.solve_time_p99_us
            ),
        ),
        ("wall time".into(), fmt_opt(s.wall_time, " s", 2)),
        (
            "real-time factor".into(),
            fmt_opt(s.real_time_factor, "x", 1),
        ),
    ];
    if let Some(o) = &s.outcome {
        rows.push(("outcome".into(), o.clone()));
    }
    match &s.criteria {
        None => rows.push(("pass criteria".into(), "none in the scenario".into())),
        Some(f) if f.is_empty() => rows.push(("pass criteria".into(), "pass".into())),
        Some(f) => {
            for line in f {
                rows.push(("pass criteria".into(), format!("FAIL: {line}")));
            }
        }
    }
    rows.extend(extra.iter().cloned());
    let w = rows
        .iter()
        .map(|(k, _)| k.chars().count())
        .max()
        .unwrap_or(0);
    let mut out = String::new();
    for (k, v) in rows {
        out.push_str(&format!("  {k:<w$}  {v}\n"));
    }
    out
}

/// How `smqt summary` ends for a log's summary `s`: the run's own status where the log tells it.
///
/// - outcome `completed`, or `interrupted …` (a signal stopped the run, the log was finished):
///   0 when every pass criterion holds, 1 when one failed;
/// - any other outcome (diverged, recorder error, a copy made by `smqt recover` of a killed
///   run's log) and no outcome at all (a log cut short, without the run's summary): 3, the
///   run failed or did not finish.
pub fn exit_code(s: &Summary) -> u8 {
    smqt_sim::metrics::outcome_exit_code(s.outcome.as_deref(), s.passed())
}

/// Where the summary `smqt summary` prints comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// The run's own summary, stored in the log (`smqt.summary`), computed from the run's f64
    /// frames: exact.
    Stored,
    /// Stored by `smqt recover`, which recomputed it from the frames of a cut log.
    Recovered,
    /// No summary in the log (a cut log): recomputed now from the log's frames, whose
    /// telemetry is f32.
    Recomputed,
}

impl Source {
    /// The line the table shows for it.
    pub fn describe(self) -> &'static str {
        match self {
            Source::Stored => "the run's own (stored in the log)",
            Source::Recovered => {
                "recomputed from the log's frames (telemetry stored as f32) by smqt recover"
            }
            Source::Recomputed => "recomputed from the log's frames (telemetry stored as f32)",
        }
    }
}

/// The summary of a log read back: the run's own stored summary (`smqt.summary`, exact: the
/// run computed it from its f64 frames) when the log has one that reads, else one recomputed
/// from the log's frames ([`summary_of_log`]), whose physical values are f32 (each
/// within 2⁻²⁴ relative of the run's), so its metrics may differ from the run's in the last
/// digits.
pub fn of_log(c: &smqt_sim::mcap_log::LogContents) -> (Summary, Source) {
    let stored: Option<Summary> = c
        .metadata
        .get(SUMMARY_METADATA)
        .and_then(|m| m.get("json"))
        .and_then(|j| serde_json::from_str(j).ok());
    match stored {
        Some(s) => {
            let recovered = s
                .outcome
                .as_deref()
                .is_some_and(|o| o.starts_with("recovered"));
            let source = if recovered {
                Source::Recovered
            } else {
                Source::Stored
            };
            (s, source)
        }
        None => (summary_of_log(c), Source::Recomputed),
    }
}

/// Reads a log for `summary` and `plot`: a log that is not whole (a chunk, data or summary
/// CRC that does not match, a broken record: see smqt-sim's `mcap_log::verify`) is bad input,
/// exit 2, with what is lost chunk by chunk and how to keep the rest (`smqt recover`); a log
/// without its summary section (a killed run) is read up to its last complete chunk, with a
/// warning unless `quiet`.
pub fn read(log: &Path, quiet: bool) -> Result<smqt_sim::mcap_log::LogContents, Failure> {
    let c = smqt_sim::mcap_log::read_log(log).map_err(|e| match e {
        smqt_sim::mcap_log::ReadError::Damaged { .. } => Failure::input(format!(
            "{e}\n  nothing of it is used; `smqt recover {} -o OUT.mcap` copies the chunks that are whole and says which were dropped",
            smqt_sim::show_path::show(log)
        )),
        e => Failure::input(e.to_string()),
    })?;
    if c.truncated && !quiet {
        crate::print::eprintln(&format!(
            "warning: {} has no summary section (the writer was killed?); read {} frames up to its last complete chunk",
            smqt_sim::show_path::show(log),
            c.frames.len()
        ));
    }
    Ok(c)
}

/// The summary of a log: recomputed from its frames and the scenario stored in it; wall time and
/// outcome from the `smqt.summary` metadata the run wrote (they cannot be recomputed).
pub fn summary_of_log(c: &smqt_sim::mcap_log::LogContents) -> Summary {
    let stored: Option<Summary> = c
        .metadata
        .get(SUMMARY_METADATA)
        .and_then(|m| m.get("json"))
        .and_then(|j| serde_json::from_str(j).ok());
    let name = c
        .info
        .as_ref()
        .map(|i| i.scenario_name.clone())
        .unwrap_or_else(|| "unknown".into());
    let scenario: Option<Scenario> = c
        .info
        .as_ref()
        .and_then(|i| toml::from_str(&i.scenario_toml).ok());
    let mut s = smqt_sim::summary::summary_of_frames(scenario.as_ref(), &name, &c.frames);
    if let Some(st) = stored {
        s.wall_time = st.wall_time;
        s.real_time_factor = st.real_time_factor;
        s.outcome = st.outcome;
        if scenario.is_none() {
            s.criteria = st.criteria;
        }
    }
    s
}

/// Name of the metadata record holding the run's summary.
pub const SUMMARY_METADATA: &str = "smqt.summary";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_code_is_the_runs_status() {
        let mut s = smqt_sim::summary::summary_of_frames(None, "x", &[]);
        for (outcome, criteria, code) in [
            (Some("completed"), None, 0),
            (Some("completed"), Some(vec!["tip".to_owned()]), 1),
            (Some("interrupted at t = 1.00 s of 10 s"), Some(vec![]), 0),
            (Some("the run diverged at t = 1.2 s: |x0| > 100 m"), None, 3),
            // the outcome `smqt run` gives such a run: it failed, for `run` as for `summary`
            (
                Some("completed, but every allocation was infeasible (10 of 10 ticks)"),
                None,
                3,
            ),
            (
                Some("recovered: the run's log was cut short at t = 1.00 s"),
                None,
                3,
            ),
            (None, None, 3),
        ] {
            s.outcome = outcome.map(str::to_owned);
            s.criteria = criteria;
            assert_eq!(exit_code(&s), code, "{outcome:?}");
        }
    }
}
