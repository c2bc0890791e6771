//! The `/telemetry/*` channels: protobuf messages (`proto/smqt/telemetry.proto`, compiled by
//! prost-build with protox at build time) that together hold every field of a [`Frame`], both
//! ways: [`Messages::of`] (frame → six messages, on the writer thread) and [`FrameParts`]
//! (messages of one tick → frame, in the reader).
//!
//! Every channel's schema is the file's FileDescriptorSet ([`DESCRIPTOR_SET`], schema encoding
//! `protobuf`, schema name = the message's full name, e.g. `smqt.telemetry.Errors`), so any
//! protobuf reader decodes it. Doubles are written as they are: protobuf holds NaN and ±inf
//! bit-exactly, so nothing is replaced (the JSON channels of earlier versions wrote `null`).
//! Field names are the Frame's; the extra fields (norms, status code, λ list, …) are derived,
//! plot-friendly values.

use crate::record::{AllocStatus, Frame, QuadFrame, ToolFrame};

/// The types generated from `proto/smqt/telemetry.proto` (package `smqt.telemetry`).
#[allow(missing_docs, clippy::all)]
pub mod pb {
    include!(concat!(env!("OUT_DIR"), "/smqt.telemetry.rs"));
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

fn v(a: &[f64]) -> Vec<f64> {
    a.to_vec()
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
        lambda_cmd: q.lambda_cmd,
        lambda: q.lambda,
        thrust_axis_tool: v(&q.thrust_axis_tool),
        swing: q.swing,
        cone_margin: q.cone_margin,
        gamma_cone_margin: q.gamma_cone_margin,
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
        let residual_norm = super::norm(&f.wrench_residual);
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
                tip_error_norm: f.tip_error_norm(),
                attitude_error_angle: f.attitude_error_angle,
                attitude_error_tool: v(&f.attitude_error_tool),
                velocity_error_world: v(&f.velocity_error_world),
                lyapunov: f.lyapunov,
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
                solve_time_us: f.solve_time_ns as f64 * 1e-3,
                residual_norm,
            },
            quads: pb::Quads {
                t,
                tick,
                quads: f.quads.iter().map(quad).collect(),
                lambda: f.quads.iter().map(|q| q.lambda).collect(),
                min_cone_margin: f.min_cone_margin(),
                max_swing: f.max_swing(),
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

/// Copies `src` into a fixed-size array; false (and the array untouched beyond `src`) when the
/// length is wrong (a foreign or damaged message).
fn arr<const K: usize>(dst: &mut [f64; K], src: &[f64]) -> bool {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = *s;
    }
    src.len() == K
}

fn tool_frame(dst: &mut ToolFrame, s: &pb::ToolState) -> bool {
    arr(&mut dst.position_world, &s.position_world)
        & arr(&mut dst.velocity_world, &s.velocity_world)
        & arr(&mut dst.attitude, &s.attitude)
        & arr(&mut dst.omega_tool, &s.omega_tool)
}

fn quad_frame(q: &pb::Quad) -> (QuadFrame, bool) {
    let mut f = QuadFrame {
        lambda_cmd: q.lambda_cmd,
        lambda: q.lambda,
        swing: q.swing,
        cone_margin: q.cone_margin,
        gamma_cone_margin: q.gamma_cone_margin,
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

/// A [`Frame`] being rebuilt from the telemetry messages of one tick (in any order); complete
/// once all six arrived, each with the right vector lengths.
#[derive(Default)]
pub(super) struct FrameParts {
    frame: Frame,
    /// Bit `k`: the message of [`TELEMETRY_TOPICS`]`[k]` arrived and was well-formed.
    seen: u8,
}

impl FrameParts {
    /// Decodes `data`, the message of telemetry topic `k`, into the frame; its `(t, tick)`, or
    /// `None` when it does not decode.
    pub(super) fn decode(k: usize, data: &[u8]) -> Option<(f64, u64)> {
        use prost::Message as _;
        Some(match k {
            0 => pb::Tool::decode(data).map(|m| (m.t, m.tick)).ok()?,
            1 => pb::Errors::decode(data).map(|m| (m.t, m.tick)).ok()?,
            2 => pb::Wrench::decode(data).map(|m| (m.t, m.tick)).ok()?,
            3 => pb::Allocation::decode(data).map(|m| (m.t, m.tick)).ok()?,
            4 => pb::Quads::decode(data).map(|m| (m.t, m.tick)).ok()?,
            5 => pb::External::decode(data).map(|m| (m.t, m.tick)).ok()?,
            _ => return None,
        })
    }

    /// Merges `data`, the message of telemetry topic `k`; false when it does not decode or is
    /// malformed (the frame then stays incomplete).
    pub(super) fn merge(&mut self, k: usize, data: &[u8]) -> bool {
        use prost::Message as _;
        let f = &mut self.frame;
        let ok = match k {
            0 => pb::Tool::decode(data).is_ok_and(|m| {
                f.t = m.t;
                f.tick = m.tick;
                let empty = pb::ToolState::default();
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
            1 => pb::Errors::decode(data).is_ok_and(|m| {
                f.attitude_error_angle = m.attitude_error_angle;
                f.lyapunov = m.lyapunov;
                arr(&mut f.tip_error_world, &m.tip_error_world)
                    & arr(&mut f.attitude_error_tool, &m.attitude_error_tool)
                    & arr(&mut f.velocity_error_world, &m.velocity_error_world)
            }),
            2 => pb::Wrench::decode(data).is_ok_and(|m| {
                arr(&mut f.wrench_desired, &m.wrench_desired)
                    & arr(&mut f.wrench_residual, &m.wrench_residual)
            }),
            3 => pb::Allocation::decode(data).is_ok_and(|m| {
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
            4 => pb::Quads::decode(data).is_ok_and(|m| {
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
            5 => pb::External::decode(data).is_ok_and(|m| {
                arr(&mut f.tip_force_world, &m.tip_force_world)
                    & arr(&mut f.tip_force_measured_world, &m.tip_force_measured_world)
                    & arr(&mut f.wind_world, &m.wind_world)
            }),
            _ => false,
        };
        if ok {
            self.seen |= 1 << k;
        }
        ok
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

    /// Every field of a frame survives the six messages, bit for bit (NaN and ±inf included).
    #[test]
    fn frame_round_trips_through_the_messages() {
        let mut f = crate::mcap_log::recorder::tests::frame(7);
        f.lyapunov = f64::NAN;
        f.wrench_residual[2] = f64::INFINITY;
        f.tool_measured.omega_tool = [1.5, -2.0, f64::NEG_INFINITY];
        f.alloc_status = AllocStatus::BestEffort;
        f.quads[1].rotor_commands = [1.0, 2.0, 3.0, 4.0];
        let m = Messages::of(&f);
        let encoded = [
            m.tool.encode_to_vec(),
            m.errors.encode_to_vec(),
            m.wrench.encode_to_vec(),
            m.allocation.encode_to_vec(),
            m.quads.encode_to_vec(),
            m.external.encode_to_vec(),
        ];
        let mut parts = FrameParts::default();
        for (k, data) in encoded.iter().enumerate().rev() {
            assert_eq!(FrameParts::decode(k, data), Some((f.t, f.tick)));
            assert!(parts.merge(k, data), "topic {k}");
        }
        let back = parts.into_frame().unwrap();
        assert!(back.lyapunov.is_nan());
        let (mut a, mut b) = (back.clone(), f.clone());
        a.lyapunov = 0.0;
        b.lyapunov = 0.0;
        assert_eq!(a, b);
        assert_eq!(back.wrench_residual[2], f64::INFINITY);
    }

    #[test]
    fn a_missing_or_malformed_message_leaves_the_frame_incomplete() {
        let f = crate::mcap_log::recorder::tests::frame(1);
        let m = Messages::of(&f);
        let mut parts = FrameParts::default();
        assert!(parts.merge(0, &m.tool.encode_to_vec()));
        let mut short = m.errors.clone();
        short.tip_error_world.pop();
        assert!(!parts.merge(1, &short.encode_to_vec()));
        assert!(!parts.merge(2, b"\xff\xff\xff"));
        assert!(parts.into_frame().is_none());
    }

    #[test]
    fn the_descriptor_set_holds_every_schema() {
        let fds = prost_types_lite::decode_names(DESCRIPTOR_SET);
        for name in TELEMETRY_SCHEMAS {
            let short = name.trim_start_matches("smqt.telemetry.");
            assert!(fds.iter().any(|n| n == short), "{name} not in {fds:?}");
        }
    }

    /// Just enough of `google.protobuf.FileDescriptorSet` to list the message names.
    mod prost_types_lite {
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
        }
        pub fn decode_names(bytes: &[u8]) -> Vec<String> {
            use prost::Message as _;
            let set = Set::decode(bytes).unwrap();
            set.file
                .iter()
                .filter(|f| f.package.as_deref() == Some("smqt.telemetry"))
                .flat_map(|f| f.message_type.iter().filter_map(|d| d.name.clone()))
                .collect()
        }
    }
}
