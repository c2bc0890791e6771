//! The metrics a study can keep: every field of the run summary ([`Metrics`]), by name, in the
//! summary's units (m, rad, ns, counts). The solve times and the real-time factor are wall-clock
//! figures: they differ between two runs of the same scenario.

use crate::metrics::Metrics;

/// A metric's value: a float or a count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MetricValue {
    /// A float (m, rad, …).
    Float(f64),
    /// A count or a time in ns.
    Count(u64),
}

/// Every metric name, and whether it is a count (`UInt64` column) rather than a float.
pub const METRICS: &[(&str, bool)] = &[
    ("frames", true),
    ("t_start", false),
    ("t_end", false),
    ("tip_rms", false),
    ("tip_max", false),
    ("tip_final", false),
    ("tip_final_mean", false),
    ("tip_measured_rms", false),
    ("attitude_rms", false),
    ("attitude_max", false),
    ("attitude_final", false),
    ("rotation_from_reference_max", false),
    ("tool_tilt_max", false),
    ("quad_tilt_max", false),
    ("swing_max", false),
    ("cone_margin_min", false),
    ("cone_excursion_frames", true),
    ("infeasible_ticks", true),
    ("error_ticks", true),
    ("residual_max", false),
    ("solve_p50_ns", true),
    ("solve_p99_ns", true),
    ("solve_max_ns", true),
    ("iterations_mean", false),
    ("lyapunov_max", false),
    ("real_time_factor", false),
];

/// The metrics a study keeps when it names none (deterministic ones only).
pub const DEFAULT_METRICS: &[&str] = &[
    "tip_rms",
    "tip_max",
    "tip_final",
    "attitude_rms",
    "attitude_max",
    "swing_max",
    "cone_margin_min",
    "infeasible_ticks",
];

/// True when `name` is a count.
pub fn is_count(name: &str) -> Option<bool> {
    METRICS.iter().find(|(n, _)| *n == name).map(|(_, c)| *c)
}

/// The value of metric `name` in `m` (`None` for an unknown name, or a real-time factor the
/// runner did not set).
pub fn value(m: &Metrics, name: &str) -> Option<MetricValue> {
    use MetricValue::{Count as C, Float as F};
    Some(match name {
        "frames" => C(m.frames),
        "t_start" => F(m.t_start),
        "t_end" => F(m.t_end),
        "tip_rms" => F(m.tip_rms),
        "tip_max" => F(m.tip_max),
        "tip_final" => F(m.tip_final),
        "tip_final_mean" => F(m.tip_final_mean),
        "tip_measured_rms" => F(m.tip_measured_rms),
        "attitude_rms" => F(m.attitude_rms),
        "attitude_max" => F(m.attitude_max),
        "attitude_final" => F(m.attitude_final),
        "rotation_from_reference_max" => F(m.rotation_from_reference_max),
        "tool_tilt_max" => F(m.tool_tilt_max),
        "quad_tilt_max" => F(m.quad_tilt_max),
        "swing_max" => F(m.swing_max),
        "cone_margin_min" => F(m.cone_margin_min),
        "cone_excursion_frames" => C(m.cone_excursion_frames),
        "infeasible_ticks" => C(m.infeasible_ticks),
        "error_ticks" => C(m.error_ticks),
        "residual_max" => F(m.residual_max),
        "solve_p50_ns" => C(m.solve_p50_ns),
        "solve_p99_ns" => C(m.solve_p99_ns),
        "solve_max_ns" => C(m.solve_max_ns),
        "iterations_mean" => F(m.iterations_mean),
        "lyapunov_max" => F(m.lyapunov_max),
        "real_time_factor" => F(m.real_time_factor?),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_list_is_every_summary_field() {
        let m = Metrics {
            real_time_factor: Some(1.0),
            ..Metrics::default()
        };
        let json = serde_json::to_value(&m).unwrap();
        let fields: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        let listed: Vec<&str> = METRICS.iter().map(|(n, _)| *n).collect();
        let mut a = fields.clone();
        let mut b = listed.clone();
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a, b);
        for (name, count) in METRICS {
            let v = value(&m, name).unwrap();
            assert_eq!(matches!(v, MetricValue::Count(_)), *count, "{name}");
            assert_eq!(json[name].is_u64(), *count, "{name}");
        }
    }
}
