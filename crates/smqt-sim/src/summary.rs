//! The end-of-run summary of a run or a flight — tracking errors, joint swing and cone margins,
//! infeasible allocations, solve times — and its one computation, [`SummaryAccumulator`]: two
//! [`MetricsAccumulator`]s (every frame, and the frames after the settling time) over the
//! recorded frames. `smqt run` streams its frames into it (no frame kept in memory), `smqt
//! summary` and `smqt recover` push a log's frames ([`summary_of_frames`]), Python's `smqt.run`
//! gives its keys.
//!
//! **Non-finite values in the stored summary.** A run writes its summary into the log as JSON
//! (`smqt.summary`). JSON has no NaN or ±inf: a number field that is not finite is written as
//! the string `"inf"`, `"-inf"` or `"nan"` ([`nonfinite`]), and read back from such a string,
//! from a number, or from `null`. So an infinite residual does not make the whole stored summary
//! unreadable (which would lose the run's outcome and wall time).

use serde::{Deserialize, Serialize};

use crate::metrics::MetricsAccumulator;
use crate::record::Frame;
use crate::scenario::{PassCriteria, Scenario};

/// Settling time excluded from `tip_error_rms_settled` when a scenario gives no pass criteria
/// (s); with criteria it is their `after`.
pub const DEFAULT_SETTLE_TIME: f64 = 1.0;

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
    /// Time of the last frame summarised (s); `None` without frames, and in a summary stored by
    /// an earlier version. With `sim_time` it gives the frames' span `t = last − sim_time .. last`.
    #[serde(with = "nonfinite::option", default)]
    pub last_frame_time: Option<f64>,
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

/// Streaming [`Summary`] of the frames pushed so far (see the module doc).
#[derive(Clone, Debug)]
pub struct SummaryAccumulator {
    name: String,
    settle: f64,
    pass: Option<PassCriteria>,
    /// Every frame.
    all: MetricsAccumulator,
    /// Frames with `t ≥ settle`; `settle` is `pass.after` when there are criteria, so this also
    /// gives the criteria's metrics.
    settled: MetricsAccumulator,
    frames: usize,
    t_first: Option<f64>,
    t_last: f64,
}

impl SummaryAccumulator {
    /// For a run of `scenario` (its pass criteria, or none), named `name`.
    pub fn new(scenario: Option<&Scenario>, name: &str) -> Self {
        let pass = scenario.and_then(|s| s.pass);
        let settle = pass.map_or(DEFAULT_SETTLE_TIME, |p| p.after);
        Self {
            name: name.to_owned(),
            settle,
            pass,
            all: MetricsAccumulator::new(f64::NEG_INFINITY),
            settled: MetricsAccumulator::new(settle),
            frames: 0,
            t_first: None,
            t_last: 0.0,
        }
    }

    /// Adds one frame.
    pub fn push(&mut self, f: &Frame) {
        self.all.push(f);
        self.settled.push(f);
        self.frames += 1;
        self.t_first.get_or_insert(f.t);
        self.t_last = f.t;
    }

    /// Frames so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Time of the last frame (s; 0 before any).
    pub fn last_time(&self) -> f64 {
        self.t_last
    }

    /// The summary of the frames so far (wall time, real-time factor and outcome unset).
    pub fn summary(&self) -> Summary {
        let m = self.all.finish();
        let settled = self.settled.finish();
        Summary {
            scenario: self.name.clone(),
            sim_time: self.t_last - self.t_first.unwrap_or(0.0),
            frames: self.frames,
            last_frame_time: self.t_first.map(|_| self.t_last),
            tip_error_rms: m.tip_rms,
            tip_error_max: m.tip_max,
            tip_error_rms_settled: (settled.frames > 0).then_some(settled.tip_rms),
            tip_error_measured_rms: Some(m.tip_measured_rms),
            settle_time: self.settle,
            attitude_error_rms: m.attitude_rms,
            attitude_error_max: m.attitude_max,
            max_swing: m.swing_max,
            min_cone_margin: m.cone_margin_min,
            infeasible_ticks: m.infeasible_ticks as usize,
            ticks: self.frames,
            solve_time_p50_us: m.solve_p50_ns as f64 * 1e-3,
            solve_time_p99_us: m.solve_p99_ns as f64 * 1e-3,
            max_residual: m.residual_max,
            wall_time: None,
            real_time_factor: None,
            outcome: None,
            criteria: self.pass.map(|p| settled.check(&p.criteria())),
        }
    }
}

/// The summary of `frames` of a run of `scenario` (its pass criteria evaluated; none without a
/// scenario): the frames pushed through a [`SummaryAccumulator`].
pub fn summary_of_frames(scenario: Option<&Scenario>, name: &str, frames: &[Frame]) -> Summary {
    let mut acc = SummaryAccumulator::new(scenario, name);
    for f in frames {
        acc.push(f);
    }
    acc.summary()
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

    fn summarise(frames: &[Frame]) -> Summary {
        summary_of_frames(None, "x", frames)
    }

    /// Independent reference: the RMS and max of a constant 3-4-5 error by hand.
    #[test]
    fn summary_of_constant_error() {
        let frames: Vec<Frame> = (0..10)
            .map(|k| Frame {
                t: k as f64 * 0.1,
                tick: k,
                tip_error_world: [0.03, 0.04, 0.0],
                alloc_status: crate::record::AllocStatus::Optimal,
                ..Default::default()
            })
            .collect();
        let s = summarise(&frames);
        assert!((s.tip_error_rms - 0.05).abs() < 1e-12);
        assert!((s.tip_error_max - 0.05).abs() < 1e-12);
        assert_eq!(s.infeasible_ticks, 0);
        assert_eq!(s.frames, 10);
        assert!((s.sim_time - 0.9).abs() < 1e-12);
        assert_eq!(s.settle_time, DEFAULT_SETTLE_TIME);
        // no frame at t ≥ 1 s
        assert_eq!(s.tip_error_rms_settled, None);
        assert_eq!(s.criteria, None);
    }

    /// A summary with an infinite residual and a NaN RMS keeps its outcome and wall time
    /// through JSON, and reads back the same values; `null` reads as NaN.
    #[test]
    fn non_finite_values_survive_the_stored_summary() {
        let mut s = summarise(&[]);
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
}
