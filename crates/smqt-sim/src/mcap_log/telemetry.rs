//! The `/telemetry/*` channels: protobuf messages (`proto/smqt/telemetry.proto`, compiled by
//! prost-build with protox at build time) that together hold every field of a [`Frame`], both
//! ways: [`Messages::of`] (frame → six messages, on the writer thread) and [`FrameParts`]
//! (messages of one tick → frame, in the reader).
//!
//! Every channel's schema is the file's FileDescriptorSet ([`DESCRIPTOR_SET`], schema encoding
//! `protobuf`, schema name = the message's full name, e.g. `smqt.telemetry.Errors`), so any
//! protobuf reader decodes it. Field names are the Frame's; the extra fields (norms, status
//! code, λ list, …) are derived, plot-friendly values.
//!
//! **Precision.** Time `t` is a `double` and the integer fields are exact; every physical value
//! is a protobuf `float` (IEEE-754 binary32): the writer rounds each `f64` to the nearest `f32`
//! ([`to_f32`], Rust's `as f32`: relative error ≤ 2⁻²⁴ ≈ 6·10⁻⁸ for a normal value, a value
//! beyond ±3.4·10³⁸ becomes ±inf, NaN and ±inf stay NaN and ±inf — nothing is replaced), and the
//! reader widens it back exactly (`f64::from`). Full-precision doubles do not compress (their
//! low bits are noise); the floats halve the telemetry. What needs the exact values — the run's
//! summary — is stored in the log's `smqt.summary` metadata by the run itself.
//!
//! **Earlier logs.** Logs written before (the same messages, every physical value `double`;
//! `proto/smqt/telemetry_f64.proto`) carry the same schema names; [`Precision::of_schema`]
//! tells the two apart by the field types in the channel's schema data, and [`FrameParts`]
//! decodes either. (The JSON channels of still earlier versions are read by the reader.)

use crate::record::{AllocStatus, Frame, QuadFrame, RobustFrame, ToolFrame};

/// The types generated from `proto/smqt/telemetry.proto` (package `smqt.telemetry`).
#[allow(missing_docs, clippy::all)]
pub mod pb {
    include!(concat!(env!("OUT_DIR"), "/smqt.telemetry.rs"));
}

/// The all-`double` messages of earlier logs (`proto/smqt/telemetry_f64.proto`): read only.
#[allow(missing_docs, clippy::all)]
pub mod pb_f64 {
    include!(concat!(env!("OUT_DIR"), "/smqt.telemetry_f64.rs"));
}

/// The FileDescriptorSet of `proto/smqt/telemetry.proto` (without source info): the schema
/// data of every telemetry channel.
pub const DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/telemetry_descriptor.bin"));

/// The telemetry topics. Together they hold every field of a [`Frame`].
pub const TELEMETRY_TOPICS: [&str; 6] = [
    "/telemetry/tool",
    "/telemetry/errors",
    "/telemetry/wrench",
    "/telemetry/allocation",
    "/telemetry/quads",
    "/telemetry/external",
];

/// The robust layer's topic, written only by runs that have `[controller.robust]`
/// (`proto/smqt/robust.proto`), its message and its schema data (a FileDescriptorSet of
/// `robust.proto` and the `telemetry.proto` it imports).
pub const ROBUST_TOPIC: &str = "/telemetry/robust";
/// See [`ROBUST_TOPIC`].
pub const ROBUST_SCHEMA: &str = "smqt.telemetry.Robust";
/// See [`ROBUST_TOPIC`].
pub const ROBUST_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/robust_descriptor.bin"));

/// The protobuf message (full name) of each of [`TELEMETRY_TOPICS`].
pub const TELEMETRY_SCHEMAS: [&str; 6] = [
    "smqt.telemetry.Tool",
    "smqt.telemetry.Errors",
    "smqt.telemetry.Wrench",
    "smqt.telemetry.Allocation",
    "smqt.telemetry.Quads",
    "smqt.telemetry.External",
];

/// The six telemetry messages of one frame, in [`TELEMETRY_TOPICS`] order.
pub(super) struct Messages {
    pub tool: pb::Tool,
    pub errors: pb::Errors,
    pub wrench: pb::Wrench,
    pub allocation: pb::Allocation,
    pub quads: pb::Quads,
    pub external: pb::External,
}

/// `x` rounded to the nearest `f32` (ties to even; beyond the f32 range ±inf; NaN and ±inf
/// unchanged): relative error ≤ 2⁻²⁴ for a value in the normal range.
pub fn to_f32(x: f64) -> f32 {
    x as f32
}

fn v(a: &[f64]) -> Vec<f32> {
    a.iter().copied().map(to_f32).collect()
}

fn tool_state(s: &ToolFrame) -> pb::ToolState {
    pb::ToolState {
        position_world: v(&s.position_world),
        velocity_world: v(&s.velocity_world),
        attitude: v(&s.attitude),
        omega_tool: v(&s.omega_tool),
    }
}

fn quad(q: &QuadFrame) -> pb::Quad {
    pb::Quad {
        position_world: v(&q.position_world),
        velocity_world: v(&q.velocity_world),
        attitude: v(&q.attitude),
        omega_body: v(&q.omega_body),
        gamma_tool: v(&q.gamma_tool),
        lambda_cmd: to_f32(q.lambda_cmd),
        lambda: to_f32(q.lambda),
        thrust_axis_tool: v(&q.thrust_axis_tool),
        swing: to_f32(q.swing),
        cone_margin: to_f32(q.cone_margin),
        gamma_cone_margin: to_f32(q.gamma_cone_margin),
        rotor_thrusts: v(&q.rotor_thrusts),
        rotor_commands: v(&q.rotor_commands),
        torque_cmd_body: v(&q.torque_cmd_body),
    }
}

fn status(s: AllocStatus) -> pb::AllocStatus {
    match s {
        AllocStatus::Optimal => pb::AllocStatus::Optimal,
        AllocStatus::BestEffort => pb::AllocStatus::BestEffort,
        AllocStatus::MaxIterations => pb::AllocStatus::MaxIterations,
        AllocStatus::Error => pb::AllocStatus::Error,
    }
}

impl Messages {
    /// The messages of frame `f`.
    pub(super) fn of(f: &Frame) -> Self {
        let (t, tick) = (f.t, f.tick);
        let residual_norm = to_f32(super::norm(&f.wrench_residual));
        Self {
            tool: pb::Tool {
                t,
                tick,
                tool: Some(tool_state(&f.tool)),
                tool_measured: Some(tool_state(&f.tool_measured)),
                tip_position_world: v(&f.tip_position_world),
                tip_velocity_world: v(&f.tip_velocity_world),
                tip_ref_position_world: v(&f.tip_ref_position_world),
                tip_ref_velocity_world: v(&f.tip_ref_velocity_world),
                ref_attitude: v(&f.ref_attitude),
            },
            errors: pb::Errors {
                t,
                tick,
                tip_error_world: v(&f.tip_error_world),
                tip_error_norm: to_f32(f.tip_error_norm()),
                attitude_error_angle: to_f32(f.attitude_error_angle),
                attitude_error_tool: v(&f.attitude_error_tool),
                velocity_error_world: v(&f.velocity_error_world),
                lyapunov: to_f32(f.lyapunov),
            },
            wrench: pb::Wrench {
                t,
                tick,
                wrench_desired: v(&f.wrench_desired),
                wrench_residual: v(&f.wrench_residual),
                residual_norm,
            },
            allocation: pb::Allocation {
                t,
                tick,
                alloc_status: status(f.alloc_status) as i32,
                status_code: f.alloc_status.code() as u32,
                feasible: f.alloc_status.is_feasible(),
                alloc_iterations: f.alloc_iterations,
                solve_time_ns: f.solve_time_ns,
                solve_time_us: to_f32(f.solve_time_ns as f64 * 1e-3),
                residual_norm,
            },
            quads: pb::Quads {
                t,
                tick,
                quads: f.quads.iter().map(quad).collect(),
                lambda: f.quads.iter().map(|q| to_f32(q.lambda)).collect(),
                min_cone_margin: to_f32(f.min_cone_margin()),
                max_swing: to_f32(f.max_swing()),
            },
            external: pb::External {
                t,
                tick,
                tip_force_world: v(&f.tip_force_world),
                tip_force_measured_world: v(&f.tip_force_measured_world),
                wind_world: v(&f.wind_world),
            },
        }
    }
}

/// The `/telemetry/robust` message of frame `f`, when it has the robust layer.
pub(super) fn robust_message(f: &Frame) -> Option<pb::Robust> {
    let r = f.robust.as_ref()?;
    Some(pb::Robust {
        t: f.t,
        tick: f.tick,
        horizon: to_f32(r.horizon),
        predicted: Some(tool_state(&r.predicted)),
        predicted_tip_world: v(&r.predicted_tip_world),
        estimate_force_world: v(&r.estimate_force_world),
        estimate_torque_tool: v(&r.estimate_torque_tool),
        compensated_force_world: v(&r.compensated_force_world),
        compensated_torque_tool: v(&r.compensated_torque_tool),
        unactuated_moment: to_f32(r.unactuated_moment),
    })
}

/// A `/telemetry/robust` message read back: its tick and the robust frame, or `None` when it
/// does not decode or a vector has the wrong length.
pub(super) fn decode_robust(data: &[u8]) -> Option<(u64, RobustFrame)> {
    use prost::Message as _;
    let m = pb::Robust::decode(data).ok()?;
    let mut r = RobustFrame {
        horizon: m.horizon.into(),
        unactuated_moment: m.unactuated_moment.into(),
        ..Default::default()
    };
    let p = m.predicted.unwrap_or_default();
    let ok = tool_state_into(
        &mut r.predicted,
        [&p.position_world, &p.velocity_world, &p.omega_tool],
        &p.attitude,
    ) & arr(&mut r.predicted_tip_world, &m.predicted_tip_world)
        & arr(&mut r.estimate_force_world, &m.estimate_force_world)
        & arr(&mut r.estimate_torque_tool, &m.estimate_torque_tool)
        & arr(&mut r.compensated_force_world, &m.compensated_force_world)
        & arr(&mut r.compensated_torque_tool, &m.compensated_torque_tool);
    ok.then_some((m.tick, r))
}

/// Copies `src` into a fixed-size array, widened to f64 (exact); false (and the array untouched
/// beyond `src`) when the length is wrong (a foreign or damaged message).
fn arr<T: Copy + Into<f64>, const K: usize>(dst: &mut [f64; K], src: &[T]) -> bool {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = (*s).into();
    }
    src.len() == K
}

/// A `ToolState` message's vectors (position, velocity, ω; attitude) into `dst`; false when a
/// length is wrong.
fn tool_state_into<T: Copy + Into<f64>>(
    dst: &mut ToolFrame,
    [position, velocity, omega]: [&[T]; 3],
    attitude: &[T],
) -> bool {
    arr(&mut dst.position_world, position)
        & arr(&mut dst.velocity_world, velocity)
        & arr(&mut dst.attitude, attitude)
        & arr(&mut dst.omega_tool, omega)
}

/// Which message types a telemetry channel holds, from its schema.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) enum Precision {
    /// `proto/smqt/telemetry.proto`: physical values `float` (this version).
    #[default]
    F32,
    /// `proto/smqt/telemetry_f64.proto`: every value `double` (logs of earlier versions).
    F64,
}

impl Precision {
    /// The precision of a channel whose schema data (a FileDescriptorSet) is `schema`: `F64`
    /// when no field of a message of package `smqt.telemetry` is a `float` (the earlier,
    /// all-double schema), else `F32` (also when the schema does not decode: the current
    /// writer's messages are tried).
    pub(super) fn of_schema(schema: &[u8]) -> Self {
        match descriptor::field_types(schema) {
            Some(types) if !types.is_empty() && !types.contains(&descriptor::TYPE_FLOAT) => {
                Precision::F64
            }
            _ => Precision::F32,
        }
    }
}

/// Just enough of `google.protobuf.FileDescriptorSet` to list message names and field types.
mod descriptor {
    /// `FieldDescriptorProto.Type.TYPE_FLOAT`.
    pub const TYPE_FLOAT: i32 = 2;

    #[derive(Clone, PartialEq, prost::Message)]
    struct Set {
        #[prost(message, repeated, tag = "1")]
        file: Vec<File>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    struct File {
        #[prost(string, optional, tag = "2")]
        package: Option<String>,
        #[prost(message, repeated, tag = "4")]
        message_type: Vec<Desc>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    struct Desc {
        #[prost(string, optional, tag = "1")]
        name: Option<String>,
        #[prost(message, repeated, tag = "2")]
        field: Vec<Field>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    struct Field {
        #[prost(int32, optional, tag = "5")]
        r#type: Option<i32>,
    }

    fn files(bytes: &[u8]) -> Option<Vec<File>> {
        use prost::Message as _;
        let set = Set::decode(bytes).ok()?;
        Some(
            set.file
                .into_iter()
                .filter(|f| f.package.as_deref() == Some("smqt.telemetry"))
                .collect(),
        )
    }

    /// The field types of every message of package `smqt.telemetry`; `None` when `bytes` is
    /// not a FileDescriptorSet.
    pub fn field_types(bytes: &[u8]) -> Option<Vec<i32>> {
        Some(
            files(bytes)?
                .iter()
                .flat_map(|f| &f.message_type)
                .flat_map(|d| &d.field)
                .filter_map(|f| f.r#type)
                .collect(),
        )
    }

    /// A FileDescriptorSet of one file of package `package` with one message `Errors` whose
    /// fields have the types `types`.
    #[cfg(test)]
    pub fn set(package: &str, types: &[i32]) -> Vec<u8> {
        use prost::Message as _;
        Set {
            file: vec![File {
                package: Some(package.into()),
                message_type: vec![Desc {
                    name: Some("Errors".into()),
                    field: types.iter().map(|&t| Field { r#type: Some(t) }).collect(),
                }],
            }],
        }
        .encode_to_vec()
    }

    /// The message names of package `smqt.telemetry`.
    #[cfg(test)]
    pub fn names(bytes: &[u8]) -> Vec<String> {
        files(bytes)
            .unwrap_or_default()
            .iter()
            .flat_map(|f| f.message_type.iter().filter_map(|d| d.name.clone()))
            .collect()
    }
}

/// A [`Frame`] being rebuilt from the telemetry messages of one tick (in any order); complete
/// once all six arrived, each with the right vector lengths.
#[derive(Default)]
pub(super) struct FrameParts {
    frame: Frame,
    /// Bit `k`: the message of [`TELEMETRY_TOPICS`]`[k]` arrived and was well-formed.
    seen: u8,
}

/// `decode` and `merge` of [`FrameParts`] for the message types of module `$pb` (`pb` or
/// `pb_f64`: the same fields, `f32` or `f64`; every value is widened with `f64::from`/`Into`).
macro_rules! frame_parts_impl {
    ($pb:ident, $decode:ident, $merge:ident) => {
        fn $decode(k: usize, data: &[u8]) -> Option<(f64, u64)> {
            use prost::Message as _;
            Some(match k {
                0 => $pb::Tool::decode(data).map(|m| (m.t, m.tick)).ok()?,
                1 => $pb::Errors::decode(data).map(|m| (m.t, m.tick)).ok()?,
                2 => $pb::Wrench::decode(data).map(|m| (m.t, m.tick)).ok()?,
                3 => $pb::Allocation::decode(data).map(|m| (m.t, m.tick)).ok()?,
                4 => $pb::Quads::decode(data).map(|m| (m.t, m.tick)).ok()?,
                5 => $pb::External::decode(data).map(|m| (m.t, m.tick)).ok()?,
                _ => return None,
            })
        }

        fn $merge(f: &mut Frame, k: usize, data: &[u8]) -> bool {
            use prost::Message as _;
            fn tool_frame(dst: &mut ToolFrame, s: &$pb::ToolState) -> bool {
                tool_state_into(
                    dst,
                    [&s.position_world, &s.velocity_world, &s.omega_tool],
                    &s.attitude,
                )
            }
            fn quad_frame(q: &$pb::Quad) -> (QuadFrame, bool) {
                let mut f = QuadFrame {
                    lambda_cmd: q.lambda_cmd.into(),
                    lambda: q.lambda.into(),
                    swing: q.swing.into(),
                    cone_margin: q.cone_margin.into(),
                    gamma_cone_margin: q.gamma_cone_margin.into(),
                    ..Default::default()
                };
                let ok = arr(&mut f.position_world, &q.position_world)
                    & arr(&mut f.velocity_world, &q.velocity_world)
                    & arr(&mut f.attitude, &q.attitude)
                    & arr(&mut f.omega_body, &q.omega_body)
                    & arr(&mut f.gamma_tool, &q.gamma_tool)
                    & arr(&mut f.thrust_axis_tool, &q.thrust_axis_tool)
                    & arr(&mut f.rotor_thrusts, &q.rotor_thrusts)
                    & arr(&mut f.rotor_commands, &q.rotor_commands)
                    & arr(&mut f.torque_cmd_body, &q.torque_cmd_body);
                (f, ok)
            }
            match k {
                0 => $pb::Tool::decode(data).is_ok_and(|m| {
                    f.t = m.t;
                    f.tick = m.tick;
                    let empty = $pb::ToolState::default();
                    tool_frame(&mut f.tool, m.tool.as_ref().unwrap_or(&empty))
                        & tool_frame(
                            &mut f.tool_measured,
                            m.tool_measured.as_ref().unwrap_or(&empty),
                        )
                        & arr(&mut f.tip_position_world, &m.tip_position_world)
                        & arr(&mut f.tip_velocity_world, &m.tip_velocity_world)
                        & arr(&mut f.tip_ref_position_world, &m.tip_ref_position_world)
                        & arr(&mut f.tip_ref_velocity_world, &m.tip_ref_velocity_world)
                        & arr(&mut f.ref_attitude, &m.ref_attitude)
                }),
                1 => $pb::Errors::decode(data).is_ok_and(|m| {
                    f.attitude_error_angle = m.attitude_error_angle.into();
                    f.lyapunov = m.lyapunov.into();
                    arr(&mut f.tip_error_world, &m.tip_error_world)
                        & arr(&mut f.attitude_error_tool, &m.attitude_error_tool)
                        & arr(&mut f.velocity_error_world, &m.velocity_error_world)
                }),
                2 => $pb::Wrench::decode(data).is_ok_and(|m| {
                    arr(&mut f.wrench_desired, &m.wrench_desired)
                        & arr(&mut f.wrench_residual, &m.wrench_residual)
                }),
                3 => $pb::Allocation::decode(data).is_ok_and(|m| {
                    f.alloc_iterations = m.alloc_iterations;
                    f.solve_time_ns = m.solve_time_ns;
                    match u8::try_from(m.status_code)
                        .ok()
                        .and_then(AllocStatus::from_code)
                    {
                        Some(s) => {
                            f.alloc_status = s;
                            true
                        }
                        None => false,
                    }
                }),
                4 => $pb::Quads::decode(data).is_ok_and(|m| {
                    let mut ok = true;
                    f.quads = m
                        .quads
                        .iter()
                        .map(|q| {
                            let (q, good) = quad_frame(q);
                            ok &= good;
                            q
                        })
                        .collect();
                    ok
                }),
                5 => $pb::External::decode(data).is_ok_and(|m| {
                    arr(&mut f.tip_force_world, &m.tip_force_world)
                        & arr(&mut f.tip_force_measured_world, &m.tip_force_measured_world)
                        & arr(&mut f.wind_world, &m.wind_world)
                }),
                _ => false,
            }
        }
    };
}

frame_parts_impl!(pb, decode_f32, merge_f32);
frame_parts_impl!(pb_f64, decode_f64, merge_f64);

impl FrameParts {
    /// Decodes `data`, the message of telemetry topic `k` in the types of `p`, into the frame;
    /// its `(t, tick)`, or `None` when it does not decode.
    pub(super) fn decode(k: usize, p: Precision, data: &[u8]) -> Option<(f64, u64)> {
        match p {
            Precision::F32 => decode_f32(k, data),
            Precision::F64 => decode_f64(k, data),
        }
    }

    /// Merges `data`, the message of telemetry topic `k` in the types of `p`; false when it
    /// does not decode or is malformed (the frame then stays incomplete).
    pub(super) fn merge(&mut self, k: usize, p: Precision, data: &[u8]) -> bool {
        let ok = match p {
            Precision::F32 => merge_f32(&mut self.frame, k, data),
            Precision::F64 => merge_f64(&mut self.frame, k, data),
        };
        if ok {
            self.seen |= 1 << k;
        }
        ok
    }

    /// The robust layer's part of the frame (`/telemetry/robust`; optional: a run without the
    /// layer has none).
    pub(super) fn set_robust(&mut self, r: RobustFrame) {
        self.frame.robust = Some(r);
    }

    /// The frame, once all six messages arrived well-formed.
    pub(super) fn into_frame(self) -> Option<Frame> {
        (self.seen == 0b11_1111).then_some(self.frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message as _;

    fn encoded(m: &Messages) -> [Vec<u8>; 6] {
        [
            m.tool.encode_to_vec(),
            m.errors.encode_to_vec(),
            m.wrench.encode_to_vec(),
            m.allocation.encode_to_vec(),
            m.quads.encode_to_vec(),
            m.external.encode_to_vec(),
        ]
    }

    fn read_back(data: &[Vec<u8>; 6], p: Precision, t: f64, tick: u64) -> Frame {
        let mut parts = FrameParts::default();
        for (k, data) in data.iter().enumerate().rev() {
            assert_eq!(FrameParts::decode(k, p, data), Some((t, tick)));
            assert!(parts.merge(k, p, data), "topic {k}");
        }
        parts.into_frame().unwrap()
    }

    /// Every field of a frame survives the six messages: `t` and the integers bit for bit, the
    /// physical values as the nearest f32 (checked against f32 literals written by hand: the
    /// reference is the compiler's decimal → f32 rounding, not `as f32`), NaN and ±inf kept.
    #[test]
    fn frame_round_trips_through_the_messages() {
        let mut f = crate::mcap_log::recorder::tests::frame(7);
        f.t = 0.07; // not an f32: stays exact
        f.lyapunov = f64::NAN;
        f.wrench_residual[2] = f64::INFINITY;
        f.wrench_residual[3] = 1e300; // beyond f32: +inf
        f.tool_measured.omega_tool = [1.5, -2.0, f64::NEG_INFINITY];
        f.tip_error_world = [0.1, -1.0 / 3.0, 2.5];
        f.quads[1].lambda = 7.123456789;
        f.alloc_status = AllocStatus::BestEffort;
        f.quads[1].rotor_commands = [1.0, 2.0, 3.0, 4.0];
        let back = read_back(&encoded(&Messages::of(&f)), Precision::F32, f.t, f.tick);
        assert_eq!(back.t, 0.07);
        assert_eq!(back.tick, 7);
        assert_eq!(back.solve_time_ns, f.solve_time_ns);
        assert_eq!(back.alloc_status, AllocStatus::BestEffort);
        assert!(back.lyapunov.is_nan());
        assert_eq!(back.wrench_residual[2], f64::INFINITY);
        assert_eq!(back.wrench_residual[3], f64::INFINITY);
        assert_eq!(
            back.tool_measured.omega_tool,
            [1.5, -2.0, f64::NEG_INFINITY]
        );
        assert_eq!(
            back.tip_error_world,
            [f64::from(0.1_f32), f64::from(-0.333_333_34_f32), 2.5]
        );
        assert_eq!(back.quads[1].lambda, f64::from(7.123_457_f32));
        assert_eq!(back.quads[1].rotor_commands, [1.0, 2.0, 3.0, 4.0]);
        // rounding to nearest: within 2^-24 relative of the f64 value
        for (a, b) in back.tip_error_world.iter().zip(&f.tip_error_world) {
            assert!((a - b).abs() <= b.abs() * 2f64.powi(-24), "{a} vs {b}");
        }
        // values that are f32 already come back bit for bit (all of the recorder's test frame,
        // apart from the fields changed above)
        let g = crate::mcap_log::recorder::tests::frame(7);
        let back = read_back(&encoded(&Messages::of(&g)), Precision::F32, g.t, g.tick);
        assert_eq!(back, g);
    }

    /// A log of an earlier version (all-double messages under the same schema names) reads
    /// exactly, and its schema is told apart from this version's.
    #[test]
    fn double_messages_of_earlier_logs_read_exactly() {
        assert_eq!(Precision::of_schema(DESCRIPTOR_SET), Precision::F32);
        // the earlier schema: package smqt.telemetry, no float field (double = 1, uint64 = 4)
        let old = descriptor::set("smqt.telemetry", &[1, 4, 1]);
        assert_eq!(Precision::of_schema(&old), Precision::F64);
        // a float field anywhere: this version's (float = 2)
        assert_eq!(
            Precision::of_schema(&descriptor::set("smqt.telemetry", &[1, 4, 2])),
            Precision::F32
        );
        // not a descriptor set, or none of smqt.telemetry: the current types are tried
        assert_eq!(Precision::of_schema(b"\xff\xff"), Precision::F32);
        assert_eq!(
            Precision::of_schema(&descriptor::set("other", &[1])),
            Precision::F32
        );

        let mut f = crate::mcap_log::recorder::tests::frame(3);
        f.tip_error_world = [0.1, -1.0 / 3.0, 2.5];
        f.lyapunov = f64::INFINITY;
        let state = |s: &ToolFrame| pb_f64::ToolState {
            position_world: s.position_world.to_vec(),
            velocity_world: s.velocity_world.to_vec(),
            attitude: s.attitude.to_vec(),
            omega_tool: s.omega_tool.to_vec(),
        };
        let quad = |q: &QuadFrame| pb_f64::Quad {
            position_world: q.position_world.to_vec(),
            velocity_world: q.velocity_world.to_vec(),
            attitude: q.attitude.to_vec(),
            omega_body: q.omega_body.to_vec(),
            gamma_tool: q.gamma_tool.to_vec(),
            lambda_cmd: q.lambda_cmd,
            lambda: q.lambda,
            thrust_axis_tool: q.thrust_axis_tool.to_vec(),
            swing: q.swing,
            cone_margin: q.cone_margin,
            gamma_cone_margin: q.gamma_cone_margin,
            rotor_thrusts: q.rotor_thrusts.to_vec(),
            rotor_commands: q.rotor_commands.to_vec(),
            torque_cmd_body: q.torque_cmd_body.to_vec(),
        };
        let (t, tick) = (f.t, f.tick);
        let data = [
            pb_f64::Tool {
                t,
                tick,
                tool: Some(state(&f.tool)),
                tool_measured: Some(state(&f.tool_measured)),
                tip_position_world: f.tip_position_world.to_vec(),
                tip_velocity_world: f.tip_velocity_world.to_vec(),
                tip_ref_position_world: f.tip_ref_position_world.to_vec(),
                tip_ref_velocity_world: f.tip_ref_velocity_world.to_vec(),
                ref_attitude: f.ref_attitude.to_vec(),
            }
            .encode_to_vec(),
            pb_f64::Errors {
                t,
                tick,
                tip_error_world: f.tip_error_world.to_vec(),
                attitude_error_angle: f.attitude_error_angle,
                attitude_error_tool: f.attitude_error_tool.to_vec(),
                velocity_error_world: f.velocity_error_world.to_vec(),
                lyapunov: f.lyapunov,
                ..Default::default()
            }
            .encode_to_vec(),
            pb_f64::Wrench {
                t,
                tick,
                wrench_desired: f.wrench_desired.to_vec(),
                wrench_residual: f.wrench_residual.to_vec(),
                ..Default::default()
            }
            .encode_to_vec(),
            pb_f64::Allocation {
                t,
                tick,
                status_code: f.alloc_status.code() as u32,
                alloc_iterations: f.alloc_iterations,
                solve_time_ns: f.solve_time_ns,
                ..Default::default()
            }
            .encode_to_vec(),
            pb_f64::Quads {
                t,
                tick,
                quads: f.quads.iter().map(quad).collect(),
                ..Default::default()
            }
            .encode_to_vec(),
            pb_f64::External {
                t,
                tick,
                tip_force_world: f.tip_force_world.to_vec(),
                tip_force_measured_world: f.tip_force_measured_world.to_vec(),
                wind_world: f.wind_world.to_vec(),
            }
            .encode_to_vec(),
        ];
        assert_eq!(read_back(&data, Precision::F64, t, tick), f);
    }

    #[test]
    fn a_missing_or_malformed_message_leaves_the_frame_incomplete() {
        let f = crate::mcap_log::recorder::tests::frame(1);
        let m = Messages::of(&f);
        let mut parts = FrameParts::default();
        assert!(parts.merge(0, Precision::F32, &m.tool.encode_to_vec()));
        let mut short = m.errors.clone();
        short.tip_error_world.pop();
        assert!(!parts.merge(1, Precision::F32, &short.encode_to_vec()));
        assert!(!parts.merge(2, Precision::F32, b"\xff\xff\xff"));
        assert!(parts.into_frame().is_none());
    }

    #[test]
    fn the_descriptor_set_holds_every_schema() {
        let names = descriptor::names(DESCRIPTOR_SET);
        for name in TELEMETRY_SCHEMAS {
            let short = name.trim_start_matches("smqt.telemetry.");
            assert!(names.iter().any(|n| n == short), "{name} not in {names:?}");
        }
    }
}
