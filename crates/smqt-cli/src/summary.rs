//! The end-of-run summary: tracking errors, joint swing and cone margins, infeasible allocations,
//! solve times and the real-time factor — computed from frames by `smqt run` (and stored in its
//! log) — and the `smqt summary` command itself ([`command`]: the stored summary, or one
//! recomputed from the log's f32 telemetry when the log has none; exit codes, `--quiet`).
//!
//! **Non-finite values in the stored summary.** The run writes its summary into the log as JSON
//! (`smqt.summary`). JSON has no NaN or ±inf: a number field that is not finite is written as
//! the string `"inf"`, `"-inf"` or `"nan"` ([`nonfinite`]), and read back from such a string,
//! from a number, or from the `null` that earlier versions wrote. So an infinite residual no
//! longer makes the whole stored summary unreadable (which lost the run's outcome and wall time).

use std::path::Path;

use serde::{Deserialize, Serialize};
use smqt_sim::metrics::Metrics;
use smqt_sim::record::Frame;
use smqt_sim::scenario::PassCriteria;

/// The end-of-run summary. Lengths in m, angles in rad (the table prints cm and degrees).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Simulated time covered by the frames (s).
    #[serde(with = "nonfinite")]
    pub sim_time: f64,
    /// Frames summarised.
    pub frames: usize,
    /// RMS of |y − y_d| (m).
    #[serde(with = "nonfinite")]
    pub tip_error_rms: f64,
    /// Max of |y − y_d| (m).
    #[serde(with = "nonfinite")]
    pub tip_error_max: f64,
    /// RMS of |y − y_d| after the settling time (m); `None` when no frame is that late.
    #[serde(with = "nonfinite::option", default)]
    pub tip_error_rms_settled: Option<f64>,
    /// RMS of the tip error as the sensors see it, |ŷ − y_d| (m; smqt-sim's
    /// `metrics::measured_tip_error`): what a flight's report can give, for a like-for-like
    /// comparison with one. `None` in a summary stored by an earlier version.
    #[serde(with = "nonfinite::option", default)]
    pub tip_error_measured_rms: Option<f64>,
    /// Settling time excluded from `*_settled` (s).
    #[serde(with = "nonfinite")]
    pub settle_time: f64,
    /// RMS of the attitude error angle (rad).
    #[serde(with = "nonfinite")]
    pub attitude_error_rms: f64,
    /// Max of the attitude error angle (rad).
    #[serde(with = "nonfinite")]
    pub attitude_error_max: f64,
    /// Largest joint swing of any quadrotor (rad).
    #[serde(with = "nonfinite")]
    pub max_swing: f64,
    /// Smallest cone margin of any quadrotor (rad); negative = a joint left its range.
    #[serde(with = "nonfinite")]
    pub min_cone_margin: f64,
    /// Recorded ticks whose allocation was not `optimal`.
    pub infeasible_ticks: usize,
    /// Recorded ticks.
    pub ticks: usize,
    /// Median allocation solve time (µs).
    #[serde(with = "nonfinite")]
    pub solve_time_p50_us: f64,
    /// 99th-percentile allocation solve time (µs).
    #[serde(with = "nonfinite")]
    pub solve_time_p99_us: f64,
    /// Largest wrench residual norm (mixed N, N·m).
    #[serde(with = "nonfinite")]
    pub max_residual: f64,
    /// Wall-clock time of the run (s), when known.
    #[serde(with = "nonfinite::option", default)]
    pub wall_time: Option<f64>,
    /// Simulated seconds per wall-clock second, when known.
    #[serde(with = "nonfinite::option", default)]
    pub real_time_factor: Option<f64>,
    /// How the run ended (`completed`, `interrupted`, `diverged: …`), when known.
    pub outcome: Option<String>,
    /// The scenario's failed pass criteria (`None` without criteria; empty = all passed).
    pub criteria: Option<Vec<String>>,
}

impl Summary {
    /// False when some pass criterion failed (true without criteria).
    pub fn passed(&self) -> bool {
        self.criteria.as_ref().is_none_or(|f| f.is_empty())
    }
}

/// Summarises `frames` with smqt-sim's metrics (`Metrics::from_frames`); `settle_time` (s) is
/// excluded from the settled RMS.
pub fn summarise(scenario: &str, frames: &[Frame], settle_time: f64) -> Summary {
    let m = Metrics::from_frames(frames, f64::NEG_INFINITY);
    let settled = Metrics::from_frames(frames, settle_time);
    let t0 = frames.first().map_or(0.0, |f| f.t);
    let t1 = frames.last().map_or(0.0, |f| f.t);
    Summary {
        scenario: scenario.to_owned(),
        sim_time: t1 - t0,
        frames: frames.len(),
        tip_error_rms: m.tip_rms,
        tip_error_max: m.tip_max,
        tip_error_rms_settled: (settled.frames > 0).then_some(settled.tip_rms),
        tip_error_measured_rms: Some(m.tip_measured_rms),
        settle_time,
        attitude_error_rms: m.attitude_rms,
        attitude_error_max: m.attitude_max,
        max_swing: m.swing_max,
        min_cone_margin: m.cone_margin_min,
        infeasible_ticks: m.infeasible_ticks as usize,
        ticks: frames.len(),
        solve_time_p50_us: m.solve_p50_ns as f64 * 1e-3,
        solve_time_p99_us: m.solve_p99_ns as f64 * 1e-3,
        max_residual: m.residual_max,
        wall_time: None,
        real_time_factor: None,
        outcome: None,
        criteria: None,
    }
}

/// The failed pass criteria of `frames` (empty = passed), by smqt-sim's `Metrics::check` on the
/// frames with `t ≥ pass.after`.
pub fn check_criteria(pass: &PassCriteria, frames: &[Frame]) -> Vec<String> {
    Metrics::from_frames(frames, pass.after).check(&pass.criteria())
}

fn fmt_opt(v: Option<f64>, unit: &str, digits: usize) -> String {
    match v {
        Some(x) => format!("{x:.digits$}{unit}"),
        None => "n/a".into(),
    }
}

/// The human-readable table, with `extra` rows at the end.
pub fn table(s: &Summary, extra: &[(String, String)]) -> String {
    let mut rows: Vec<(String, String)> = vec![
        ("scenario".into(), s.scenario.clone()),
        (
            "simulated time".into(),
            format!("{:.2} s ({} frames)", s.sim_time, s.frames),
        ),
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
    match s.outcome.as_deref() {
        Some(o) if o == "completed" || o.starts_with("interrupted") => {
            if s.passed() {
                0
            } else {
                1
            }
        }
        _ => 3,
    }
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
/// from the log's frames ([`crate::run::summary_of_log`]), whose physical values are f32 (each
/// within 2⁻²⁴ relative of the run's), so its metrics may differ from the run's in the last
/// digits.
pub fn of_log(c: &smqt_sim::mcap_log::LogContents) -> (Summary, Source) {
    let stored: Option<Summary> = c
        .metadata
        .get(crate::run::SUMMARY_METADATA)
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
        None => (crate::run::summary_of_log(c), Source::Recomputed),
    }
}

/// `smqt summary LOG`: the table (or `--json`) of the log's summary ([`of_log`]: the run's own
/// when stored, else recomputed from the frames, and said so: a `summary` row in the table, a
/// note on stderr), and [`exit_code`]. What is not an smqt log (empty, random bytes, TOML, an
/// MCAP file of another tool, unreadable) is bad input: exit 2 with the reader's message.
/// `quiet` prints nothing but errors (`--json` is still printed: it was asked for).
pub fn command(log: &Path, json: bool, quiet: bool) -> Result<u8, crate::Failure> {
    let c = smqt_sim::mcap_log::read_log(log).map_err(|e| crate::Failure::input(e.to_string()))?;
    if c.truncated && !quiet {
        crate::out::eprintln(&format!(
            "warning: {} has no summary section (the writer was killed?); read {} frames up to its last complete chunk",
            log.display(),
            c.frames.len()
        ));
    }
    let (s, source) = of_log(&c);
    if json {
        if source == Source::Recomputed && !quiet {
            crate::out::eprintln(&format!(
                "note: the log holds no run summary: {}",
                source.describe()
            ));
        }
        crate::out::println(
            &serde_json::to_string_pretty(&s).map_err(|e| crate::Failure::run(e.to_string()))?,
        );
    } else if !quiet {
        crate::out::write_stdout(&table(&s, &[("summary".into(), source.describe().into())]));
    }
    let code = exit_code(&s);
    if quiet && !json {
        match code {
            1 => crate::out::eprintln("error: the run's pass criteria failed"),
            3 => crate::out::eprintln(&format!(
                "error: the run did not complete: {}",
                s.outcome
                    .as_deref()
                    .unwrap_or("the log holds no run summary")
            )),
            _ => {}
        }
    }
    Ok(code)
}

/// Serde for the summary's `f64` fields: finite numbers as numbers, others as `"inf"`, `"-inf"`,
/// `"nan"`; read from a number, one of these strings (also `"infinity"`, any case) or `null`
/// (NaN: what earlier versions wrote for a non-finite value).
pub mod nonfinite {
    use serde::{Deserialize, Deserializer, Serializer};

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Number(f64),
        Text(String),
        Null(()),
    }

    fn from_repr<E: serde::de::Error>(r: Repr) -> Result<f64, E> {
        match r {
            Repr::Number(x) => Ok(x),
            Repr::Null(()) => Ok(f64::NAN),
            Repr::Text(t) => match t.to_ascii_lowercase().as_str() {
                "inf" | "+inf" | "infinity" => Ok(f64::INFINITY),
                "-inf" | "-infinity" => Ok(f64::NEG_INFINITY),
                "nan" => Ok(f64::NAN),
                _ => Err(E::custom(format!("not a number: {t:?}"))),
            },
        }
    }

    /// Serialises `x` (see the module doc).
    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if x.is_finite() {
            s.serialize_f64(*x)
        } else if x.is_nan() {
            s.serialize_str("nan")
        } else if *x > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }

    /// Deserialises (see the module doc).
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        from_repr(Repr::deserialize(d)?)
    }

    /// The same for `Option<f64>` (`None` ↔ `null`).
    pub mod option {
        use super::*;

        /// Serialises `x`.
        pub fn serialize<S: Serializer>(x: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
            match x {
                Some(x) => super::serialize(x, s),
                None => s.serialize_none(),
            }
        }

        /// Deserialises (`null` is `None`).
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
            match Option::<Repr>::deserialize(d)? {
                None | Some(Repr::Null(())) => Ok(None),
                Some(r) => from_repr(r).map(Some),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_of_constant_error() {
        let frames: Vec<Frame> = (0..10)
            .map(|k| Frame {
                t: k as f64 * 0.1,
                tick: k,
                tip_error_world: [0.03, 0.04, 0.0],
                alloc_status: smqt_sim::record::AllocStatus::Optimal,
                ..Default::default()
            })
            .collect();
        let s = summarise("x", &frames, 0.5);
        assert!((s.tip_error_rms - 0.05).abs() < 1e-12);
        assert!((s.tip_error_max - 0.05).abs() < 1e-12);
        assert_eq!(s.infeasible_ticks, 0);
        assert!(table(&s, &[]).contains("5.00 cm / 5.00 cm"));
    }

    /// A summary with an infinite residual and a NaN RMS keeps its outcome and wall time
    /// through JSON, and reads back the same values; the `null` of earlier versions reads as NaN.
    #[test]
    fn non_finite_values_survive_the_stored_summary() {
        let mut s = summarise("x", &[], 0.5);
        s.max_residual = f64::INFINITY;
        s.min_cone_margin = f64::NEG_INFINITY;
        s.tip_error_rms = f64::NAN;
        s.wall_time = Some(1.25);
        s.real_time_factor = Some(f64::INFINITY);
        s.outcome = Some("completed".into());
        let j = serde_json::to_string(&s).unwrap();
        assert!(j.contains("\"max_residual\":\"inf\""), "{j}");
        let back: Summary = serde_json::from_str(&j).unwrap();
        assert_eq!(back.max_residual, f64::INFINITY);
        assert_eq!(back.min_cone_margin, f64::NEG_INFINITY);
        assert!(back.tip_error_rms.is_nan());
        assert_eq!(back.real_time_factor, Some(f64::INFINITY));
        assert_eq!(back.wall_time, Some(1.25));
        assert_eq!(back.outcome.as_deref(), Some("completed"));
        let old = j.replace("\"inf\"", "null");
        let back: Summary = serde_json::from_str(&old).unwrap();
        assert!(back.max_residual.is_nan());
        assert_eq!(back.real_time_factor, None);
        assert_eq!(back.outcome.as_deref(), Some("completed"));
        assert!(serde_json::from_str::<Summary>(&j.replace("\"inf\"", "\"big\"")).is_err());
    }

    #[test]
    fn exit_code_is_the_runs_status() {
        let mut s = summarise("x", &[], 0.5);
        for (outcome, criteria, code) in [
            (Some("completed"), None, 0),
            (Some("completed"), Some(vec!["tip".to_owned()]), 1),
            (Some("interrupted at t = 1.00 s of 10 s"), Some(vec![]), 0),
            (Some("the run diverged at t = 1.2 s: |x0| > 100 m"), None, 3),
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
