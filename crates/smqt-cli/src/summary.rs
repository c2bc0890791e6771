//! The end-of-run summary: tracking errors, joint swing and cone margins, infeasible allocations,
//! solve times and the real-time factor — computed from frames, so that `smqt run` (from the
//! frames it records) and `smqt summary LOG.mcap` (from the frames read back) agree exactly.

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
    pub sim_time: f64,
    /// Frames summarised.
    pub frames: usize,
    /// RMS of |y − y_d| (m).
    pub tip_error_rms: f64,
    /// Max of |y − y_d| (m).
    pub tip_error_max: f64,
    /// RMS of |y − y_d| after the settling time (m); `None` when no frame is that late.
    pub tip_error_rms_settled: Option<f64>,
    /// Settling time excluded from `*_settled` (s).
    pub settle_time: f64,
    /// RMS of the attitude error angle (rad).
    pub attitude_error_rms: f64,
    /// Max of the attitude error angle (rad).
    pub attitude_error_max: f64,
    /// Largest joint swing of any quadrotor (rad).
    pub max_swing: f64,
    /// Smallest cone margin of any quadrotor (rad); negative = a joint left its range.
    pub min_cone_margin: f64,
    /// Recorded ticks whose allocation was not `optimal`.
    pub infeasible_ticks: usize,
    /// Recorded ticks.
    pub ticks: usize,
    /// Median allocation solve time (µs).
    pub solve_time_p50_us: f64,
    /// 99th-percentile allocation solve time (µs).
    pub solve_time_p99_us: f64,
    /// Largest wrench residual norm (mixed N, N·m).
    pub max_residual: f64,
    /// Wall-clock time of the run (s), when known.
    pub wall_time: Option<f64>,
    /// Simulated seconds per wall-clock second, when known.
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
}
