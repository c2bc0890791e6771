//! The `/telemetry/*` channels: JSON messages that together hold every field of a [`Frame`],
//! their JSON schemas (inferred from a first message, for Foxglove's Plot panel), and the JSON
//! conventions both ways (NaN and ±inf are written as `null`, read back as `f64::MAX`).
//!
//! The messages are borrowed views of a Frame, serialised straight into the message buffer (no
//! intermediate JSON tree). Field names are the Frame's, so the reader can merge the messages of
//! one tick back into a Frame; the extra fields (norms, status code, λ list, …) are derived,
//! plot-friendly values.

use serde::Serialize;
use serde_json::{Map, Value};

use super::norm;
use crate::record::{AllocStatus, Frame, QuadFrame, RecordError, ToolFrame};

/// The telemetry topics (JSON). Together they hold every field of a [`Frame`].
pub const TELEMETRY_TOPICS: [&str; 6] = [
    "/telemetry/tool",
    "/telemetry/errors",
    "/telemetry/wrench",
    "/telemetry/allocation",
    "/telemetry/quads",
    "/telemetry/external",
];

/// Name of the JSON schema of a telemetry topic: `/telemetry/tool` → `smqt.telemetry.tool`.
pub(super) fn schema_name(topic: &str) -> String {
    format!("smqt.{}", topic.trim_start_matches('/').replace('/', "."))
}

/// A JSON schema describing `v` (types inferred from one sample; arrays by their first item).
pub fn infer_json_schema(v: &Value) -> Value {
    match v {
        Value::Null => serde_json::json!({}),
        Value::Bool(_) => serde_json::json!({"type": "boolean"}),
        Value::Number(_) => serde_json::json!({"type": "number"}),
        Value::String(_) => serde_json::json!({"type": "string"}),
        Value::Array(a) => match a.first() {
            Some(x) => serde_json::json!({"type": "array", "items": infer_json_schema(x)}),
            None => serde_json::json!({"type": "array"}),
        },
        Value::Object(m) => {
            let props: Map<String, Value> = m
                .iter()
                .map(|(k, x)| (k.clone(), infer_json_schema(x)))
                .collect();
            serde_json::json!({"type": "object", "properties": props})
        }
    }
}

/// Where the telemetry messages of a frame go: `write(k, msg)` gets the message of topic
/// [`TELEMETRY_TOPICS`]`[k]`.
pub(super) trait TelemetrySink {
    /// Writes `msg` on telemetry topic `k`.
    fn write<T: Serialize>(&mut self, k: usize, msg: &T) -> Result<(), RecordError>;
}

/// Hands the six telemetry messages of frame `f` to `sink`, in topic order.
pub(super) fn write_frame(f: &Frame, sink: &mut impl TelemetrySink) -> Result<(), RecordError> {
    let (t, tick) = (f.t, f.tick);
    let residual_norm = norm(&f.wrench_residual);
    sink.write(
        0,
        &ToolMsg {
            t,
            tick,
            tool: &f.tool,
            tool_measured: &f.tool_measured,
            tip_position_world: &f.tip_position_world,
            tip_velocity_world: &f.tip_velocity_world,
            tip_ref_position_world: &f.tip_ref_position_world,
            tip_ref_velocity_world: &f.tip_ref_velocity_world,
            ref_attitude: &f.ref_attitude,
        },
    )?;
    sink.write(
        1,
        &ErrorsMsg {
            t,
            tick,
            tip_error_world: &f.tip_error_world,
            tip_error_norm: f.tip_error_norm(),
            attitude_error_angle: f.attitude_error_angle,
            attitude_error_tool: &f.attitude_error_tool,
            velocity_error_world: &f.velocity_error_world,
            lyapunov: f.lyapunov,
        },
    )?;
    sink.write(
        2,
        &WrenchMsg {
            t,
            tick,
            wrench_desired: &f.wrench_desired,
            wrench_residual: &f.wrench_residual,
            residual_norm,
        },
    )?;
    sink.write(
        3,
        &AllocationMsg {
            t,
            tick,
            alloc_status: f.alloc_status,
            status_code: f.alloc_status.code(),
            feasible: f.alloc_status.is_feasible(),
            alloc_iterations: f.alloc_iterations,
            solve_time_ns: f.solve_time_ns,
            solve_time_us: f.solve_time_ns as f64 * 1e-3,
            residual_norm,
        },
    )?;
    sink.write(
        4,
        &QuadsMsg {
            t,
            tick,
            quads: &f.quads,
            lambda: f.quads.iter().map(|q| q.lambda).collect(),
            min_cone_margin: f.min_cone_margin(),
            max_swing: f.max_swing(),
        },
    )?;
    sink.write(
        5,
        &ExternalMsg {
            t,
            tick,
            tip_force_world: &f.tip_force_world,
            tip_force_measured_world: &f.tip_force_measured_world,
            wind_world: &f.wind_world,
        },
    )
}

#[derive(Serialize)]
struct ToolMsg<'a> {
    t: f64,
    tick: u64,
    tool: &'a ToolFrame,
    tool_measured: &'a ToolFrame,
    tip_position_world: &'a [f64; 3],
    tip_velocity_world: &'a [f64; 3],
    tip_ref_position_world: &'a [f64; 3],
    tip_ref_velocity_world: &'a [f64; 3],
    ref_attitude: &'a [f64; 4],
}

#[derive(Serialize)]
struct ErrorsMsg<'a> {
    t: f64,
    tick: u64,
    tip_error_world: &'a [f64; 3],
    tip_error_norm: f64,
    attitude_error_angle: f64,
    attitude_error_tool: &'a [f64; 3],
    velocity_error_world: &'a [f64; 3],
    lyapunov: f64,
}

#[derive(Serialize)]
struct WrenchMsg<'a> {
    t: f64,
    tick: u64,
    wrench_desired: &'a [f64; 6],
    wrench_residual: &'a [f64; 6],
    residual_norm: f64,
}

#[derive(Serialize)]
struct AllocationMsg {
    t: f64,
    tick: u64,
    alloc_status: AllocStatus,
    status_code: u8,
    feasible: bool,
    alloc_iterations: u32,
    solve_time_ns: u64,
    solve_time_us: f64,
    residual_norm: f64,
}

#[derive(Serialize)]
struct QuadsMsg<'a> {
    t: f64,
    tick: u64,
    quads: &'a [QuadFrame],
    lambda: Vec<f64>,
    min_cone_margin: f64,
    max_swing: f64,
}

#[derive(Serialize)]
struct ExternalMsg<'a> {
    t: f64,
    tick: u64,
    tip_force_world: &'a [f64; 3],
    tip_force_measured_world: &'a [f64; 3],
    wind_world: &'a [f64; 3],
}

/// JSON nulls (written for NaN/inf) to `f64::MAX`, recursively, so that `f64` fields deserialise.
pub(super) fn null_to_nan(m: &mut Map<String, Value>) {
    for v in m.values_mut() {
        null_value_to_nan(v);
    }
}

fn null_value_to_nan(v: &mut Value) {
    match v {
        // JSON cannot hold NaN or inf (the writer wrote null) and serde_json refuses null for an
        // f64 field: read such a value back as f64::MAX, a visibly "not finite" magnitude
        Value::Null => *v = Value::from(f64::MAX),
        Value::Array(a) => a.iter_mut().for_each(null_value_to_nan),
        Value::Object(m) => null_to_nan(m),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schema_of_a_sample() {
        let sample = serde_json::json!({
            "t": 0.5, "ok": true, "status": "optimal", "gap": null,
            "quads": [{"lambda": 7.5}], "empty": []
        });
        let expected = serde_json::json!({"type": "object", "properties": {
            "t": {"type": "number"},
            "ok": {"type": "boolean"},
            "status": {"type": "string"},
            "gap": {},
            "quads": {"type": "array", "items":
                {"type": "object", "properties": {"lambda": {"type": "number"}}}},
            "empty": {"type": "array"}
        }});
        assert_eq!(infer_json_schema(&sample), expected);
        assert_eq!(schema_name("/telemetry/quads"), "smqt.telemetry.quads");
    }

    #[test]
    fn nulls_read_back_as_max() {
        let Value::Object(mut m) =
            serde_json::json!({"a": null, "b": [1.0, null], "c": {"d": null}, "e": "x"})
        else {
            unreachable!()
        };
        null_to_nan(&mut m);
        let expected = serde_json::json!({
            "a": f64::MAX, "b": [1.0, f64::MAX], "c": {"d": f64::MAX}, "e": "x"
        });
        assert_eq!(Value::Object(m), expected);
    }
}
