//! Foxglove-ready MCAP logs: [`McapRecorder`] (a [`Recorder`]) writes them, [`read_log`] reads
//! them back into [`Frame`]s.
//!
//! ## What a log holds
//! Log time = publish time = **simulation time** (ns). zstd-compressed chunks. Foxglove's
//! well-known protobuf schemas (from the `foxglove` crate) for the 3D panel, JSON with a JSON
//! schema for the Plot panel:
//!
//! | topic | schema | content |
//! | --- | --- | --- |
//! | `/tf` | `foxglove.FrameTransforms` | `world` → `ned` (fixed: 180° about X, so the root is right-handed Z-up), `ned` → `tool`, `ned` → `quad_i`, `ned` → `tool_reference` |
//! | `/scene` | `foxglove.SceneUpdate` | tool body and tip, quadrotors, thrust arrows (actual and commanded), joint cones, reference path and tip trail, contact surface |
//! | `/tool/pose` | `foxglove.PoseInFrame` | the tool's centre of mass and attitude $R_0$ (frame `ned`) |
//! | `/tool/tip` | `foxglove.PoseInFrame` | the measured (true) tool tip $y$ with $R_0$ |
//! | `/tool/tip_reference` | `foxglove.PoseInFrame` | the desired tool tip $y_d$ with $R_d$ |
//! | `/telemetry/tool` | JSON | [`Frame`]'s state fields (true and measured tool state, tip and reference) |
//! | `/telemetry/errors` | JSON | tip error (vector and norm), attitude error, velocity error, Lyapunov V |
//! | `/telemetry/wrench` | JSON | desired wrench, allocation residual (and its norm) |
//! | `/telemetry/allocation` | JSON | status (name and code), iterations, solve time |
//! | `/telemetry/quads` | JSON | per quadrotor: Γᵢ, λᵢ (commanded, actual), swing, cone margins, rotor thrusts, torques |
//! | `/telemetry/external` | JSON | external tip force (true, measured), wind |
//! | `/smqt/notes` | `foxglove.Log` | the runner's notes (stop reasons, warnings) |
//!
//! Every `/telemetry/*` message carries `t` and `tick`; together they hold every field of a
//! [`Frame`], which is how [`read_log`] rebuilds the frames. Metadata records: `smqt` (version,
//! scenario name, the scenario TOML, the [`RunInfo`] as JSON), and whatever the caller adds with
//! [`McapRecorder::add_metadata`] (the CLI stores its end-of-run summary as `smqt.summary`).
//!
//! Frames follow the record module's conventions: NED world, body → world quaternions
//! `[w, x, y, z]` (reordered to Foxglove's `{x, y, z, w}` here).
//!
//! ## Never losing a log
//! [`Recorder::finish`] writes the summary section and flushes the file; the runner calls it on
//! every exit path. If it is never called (a panic unwinding, an early `?`), `Drop` finishes the
//! file as a fallback. A file cut short anyway (killed process) is still readable up to its last
//! complete chunk by [`read_log`], which tolerates a missing summary.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use foxglove::messages::{
    self as fg, line_primitive, ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive,
    FrameTransform, FrameTransforms, LinePrimitive, Point3, Pose, PoseInFrame, SceneEntity,
    SceneUpdate, SpherePrimitive, Timestamp,
};
use foxglove::Encode;
use serde_json::{Map, Value};

use serde::Serialize;

use crate::record::{
    AllocStatus, Frame, Note, NoteLevel, QuadFrame, RecordError, Recorder, RunInfo, ToolFrame,
};

/// The smqt version written into every log.
pub const SMQT_VERSION: &str = env!("CARGO_PKG_VERSION");
/// MCAP profile string of smqt logs (empty profile = no ROS conventions).
pub const PROFILE: &str = "";
/// Name of the main metadata record.
pub const METADATA_NAME: &str = "smqt";

/// The telemetry topics (JSON). Together they hold every field of a [`Frame`].
pub const TELEMETRY_TOPICS: [&str; 6] = [
    "/telemetry/tool",
    "/telemetry/errors",
    "/telemetry/wrench",
    "/telemetry/allocation",
    "/telemetry/quads",
    "/telemetry/external",
];

/// Options of [`McapRecorder`].
#[derive(Clone, Debug, PartialEq)]
pub struct McapOptions {
    /// Largest rate of `/tf` and dynamic `/scene` updates, in simulation time (Hz). Poses and
    /// telemetry are written for every recorded frame.
    pub viz_rate: f64,
    /// Period of the full scene (static geometry, paths) in simulation time (s).
    pub scene_period: f64,
    /// zstd level (1 = fastest).
    pub compression_level: u32,
    /// zstd worker threads (0: compress on the simulation's thread; 1, the default: one
    /// background thread compresses finished chunks while the simulation goes on).
    pub compression_threads: u32,
    /// Target chunk size (bytes, before compression).
    pub chunk_size: u64,
    /// Length scale of thrust arrows (m/N).
    pub thrust_arrow_scale: f64,
    /// Sampling period of the drawn reference path and tip trail, in simulation time (s).
    pub path_period: f64,
    /// Most points kept in each drawn path (when exceeded, every other point is dropped and the
    /// sampling period doubles).
    pub max_path_points: usize,
}

impl Default for McapOptions {
    fn default() -> Self {
        Self {
            viz_rate: 50.0,
            scene_period: 0.5,
            compression_level: 1,
            compression_threads: 1,
            chunk_size: 1 << 20,
            thrust_arrow_scale: 0.03,
            path_period: 0.05,
            max_path_points: 1000,
        }
    }
}

type McapWriter = mcap::Writer<BufWriter<File>>;

struct Channels {
    tf: u16,
    scene: u16,
    tool_pose: u16,
    tip: u16,
    tip_reference: u16,
    notes: u16,
    telemetry: [Option<u16>; 6],
}

/// Writes a run to an MCAP file (see the module doc for its layout).
///
/// The file is created by [`McapRecorder::create`], so a path that cannot be written fails
/// before any simulation starts.
pub struct McapRecorder {
    path: PathBuf,
    writer: Option<McapWriter>,
    options: McapOptions,
    channels: Option<Channels>,
    info: Option<RunInfo>,
    sequence: u32,
    last_t_ns: u64,
    next_viz_t: f64,
    next_scene_t: f64,
    ref_path: Vec<[f64; 3]>,
    tip_path: Vec<[f64; 3]>,
    path_period: f64,
    next_path_t: f64,
    frames: u64,
    buf: Vec<u8>,
}

impl std::fmt::Debug for McapRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapRecorder")
            .field("path", &self.path)
            .field("frames", &self.frames)
            .field("finished", &self.writer.is_none())
            .finish_non_exhaustive()
    }
}

fn enc_err(e: impl std::fmt::Display) -> RecordError {
    RecordError::Encode(e.to_string())
}

fn mcap_err(e: mcap::McapError) -> RecordError {
    match e {
        mcap::McapError::Io(io) => RecordError::Io(io),
        other => RecordError::Encode(other.to_string()),
    }
}

/// Simulation time (s) → nanoseconds (clamped at 0).
pub fn time_ns(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round() as u64
    } else {
        0
    }
}

fn stamp(t_ns: u64) -> Timestamp {
    let sec = (t_ns / 1_000_000_000).min(u32::MAX as u64) as u32;
    Timestamp::new(sec, (t_ns % 1_000_000_000) as u32)
}

fn v3(a: &[f64; 3]) -> fg::Vector3 {
    fg::Vector3 {
        x: a[0],
        y: a[1],
        z: a[2],
    }
}

fn p3(a: &[f64; 3]) -> Point3 {
    Point3 {
        x: a[0],
        y: a[1],
        z: a[2],
    }
}

/// `[w, x, y, z]` → Foxglove `{x, y, z, w}` (identity for a zero or non-finite input).
fn quat(q: &[f64; 4]) -> fg::Quaternion {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if !(n.is_finite() && n > 0.0) {
        return fg::Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        };
    }
    fg::Quaternion {
        x: q[1] / n,
        y: q[2] / n,
        z: q[3] / n,
        w: q[0] / n,
    }
}

const IDENTITY: fg::Quaternion = fg::Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

fn pose(p: &[f64; 3], q: fg::Quaternion) -> Option<Pose> {
    Some(Pose {
        position: Some(v3(p)),
        orientation: Some(q),
    })
}

/// Quaternion (Foxglove order) of the shortest rotation taking +x to the unit vector `u`.
fn quat_x_to(u: &[f64; 3]) -> fg::Quaternion {
    let n = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
    if !(n.is_finite() && n > 1e-12) {
        return IDENTITY;
    }
    let u = [u[0] / n, u[1] / n, u[2] / n];
    // q = [1 + x·u, x × u] normalised; x × u = (0, -u_z, u_y)
    let w = 1.0 + u[0];
    if w < 1e-9 {
        // u = -x: half turn about z
        return fg::Quaternion {
            x: 0.0,
            y: 0.0,
            z: 1.0,
            w: 0.0,
        };
    }
    let (x, y, z) = (0.0, -u[2], u[1]);
    let m = (w * w + x * x + y * y + z * z).sqrt();
    fg::Quaternion {
        x: x / m,
        y: y / m,
        z: z / m,
        w: w / m,
    }
}

/// Quaternion (Foxglove order) of the shortest rotation taking +z to the unit vector `u`.
fn quat_z_to(u: &[f64; 3]) -> fg::Quaternion {
    let n = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
    if !(n.is_finite() && n > 1e-12) {
        return IDENTITY;
    }
    let u = [u[0] / n, u[1] / n, u[2] / n];
    // z × u = (-u_y, u_x, 0)
    let w = 1.0 + u[2];
    if w < 1e-9 {
        return fg::Quaternion {
            x: 1.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
    }
    let (x, y, z) = (-u[1], u[0], 0.0);
    let m = (w * w + x * x + y * y + z * z).sqrt();
    fg::Quaternion {
        x: x / m,
        y: y / m,
        z: z / m,
        w: w / m,
    }
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

fn entity(t_ns: u64, frame_id: &str, id: &str) -> SceneEntity {
    SceneEntity {
        timestamp: Some(stamp(t_ns)),
        frame_id: frame_id.to_owned(),
        id: id.to_owned(),
        frame_locked: true,
        ..Default::default()
    }
}

/// Frame id of quadrotor `i` (0-based index, 1-based name as in the paper: `quad_1`, `quad_2`, …).
pub fn quad_frame_id(i: usize) -> String {
    format!("quad_{}", i + 1)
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

// The telemetry messages: borrowed views of a Frame, serialised straight into the message
// buffer (no intermediate JSON tree). Field names are the Frame's, so the reader can merge the
// messages of one tick back into a Frame; the extra fields are derived, plot-friendly values.
// serde_json writes NaN and ±inf as null.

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

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

impl McapRecorder {
    /// Creates (truncates) the file at `path` and writes the MCAP header.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, RecordError> {
        Self::with_options(path, McapOptions::default())
    }

    /// As [`McapRecorder::create`], with options.
    pub fn with_options(path: impl AsRef<Path>, options: McapOptions) -> Result<Self, RecordError> {
        let path = path.as_ref().to_path_buf();
        let path_period = options.path_period.max(1e-6);
        let file = File::create(&path)?;
        let writer = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(format!("smqt {SMQT_VERSION}"))
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(options.compression_level)
            .compression_threads(options.compression_threads)
            .chunk_size(Some(options.chunk_size))
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(mcap_err)?;
        Ok(Self {
            path,
            writer: Some(writer),
            options,
            channels: None,
            info: None,
            sequence: 0,
            last_t_ns: 0,
            next_viz_t: f64::NEG_INFINITY,
            next_scene_t: f64::NEG_INFINITY,
            ref_path: Vec::new(),
            tip_path: Vec::new(),
            path_period,
            next_path_t: f64::NEG_INFINITY,
            frames: 0,
            buf: Vec::with_capacity(4096),
        })
    }

    /// The output path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of frames recorded so far.
    pub fn frame_count(&self) -> u64 {
        self.frames
    }

    /// True once the file was finished.
    pub fn is_finished(&self) -> bool {
        self.writer.is_none()
    }

    fn writer(&mut self) -> Result<&mut McapWriter, RecordError> {
        self.writer
            .as_mut()
            .ok_or_else(|| RecordError::State("the MCAP file is already finished".into()))
    }

    /// Writes a metadata record (e.g. a summary). Allowed until [`Recorder::finish`].
    pub fn add_metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        let md = mcap::records::Metadata {
            name: name.to_owned(),
            metadata: entries,
        };
        self.writer()?.write_metadata(&md).map_err(mcap_err)
    }

    fn add_channels(&mut self) -> Result<(), RecordError> {
        let w = self
            .writer
            .as_mut()
            .ok_or_else(|| RecordError::State("finished".into()))?;
        let none = BTreeMap::new();
        let proto = |w: &mut McapWriter,
                     schema: Option<foxglove::Schema>,
                     topic: &str|
         -> Result<u16, RecordError> {
            let s = schema.ok_or_else(|| RecordError::Encode(format!("no schema for {topic}")))?;
            let sid = w
                .add_schema(&s.name, &s.encoding, &s.data)
                .map_err(mcap_err)?;
            w.add_channel(sid, topic, "protobuf", &none)
                .map_err(mcap_err)
        };
        let tf = proto(w, FrameTransforms::get_schema(), "/tf")?;
        let scene = proto(w, SceneUpdate::get_schema(), "/scene")?;
        let tool_pose = proto(w, PoseInFrame::get_schema(), "/tool/pose")?;
        let tip = proto(w, PoseInFrame::get_schema(), "/tool/tip")?;
        let tip_reference = proto(w, PoseInFrame::get_schema(), "/tool/tip_reference")?;
        let notes = proto(w, fg::Log::get_schema(), "/smqt/notes")?;
        self.channels = Some(Channels {
            tf,
            scene,
            tool_pose,
            tip,
            tip_reference,
            notes,
            telemetry: [None; 6],
        });
        Ok(())
    }

    fn write_raw(
        &mut self,
        channel_id: u16,
        t_ns: u64,
        data_from_buf: bool,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.sequence = self.sequence.wrapping_add(1);
        let w = self
            .writer
            .as_mut()
            .ok_or_else(|| RecordError::State("finished".into()))?;
        let r = if data_from_buf {
            w.write_to_known_channel(&header, &self.buf)
        } else {
            w.write_to_known_channel(&header, data)
        };
        r.map_err(mcap_err)
    }

    fn write_proto<T: Encode>(
        &mut self,
        channel_id: u16,
        t_ns: u64,
        msg: &T,
    ) -> Result<(), RecordError> {
        self.buf.clear();
        msg.encode(&mut self.buf).map_err(enc_err)?;
        self.write_raw(channel_id, t_ns, true, &[])
    }

    fn write_json<T: Serialize>(
        &mut self,
        k: usize,
        t_ns: u64,
        msg: &T,
    ) -> Result<(), RecordError> {
        let known = self.channels.as_ref().and_then(|c| c.telemetry[k]);
        let id = match known {
            Some(id) => id,
            None => {
                // the first message of a topic gives its JSON schema (for Foxglove's Plot panel)
                let topic = TELEMETRY_TOPICS[k];
                let sample = serde_json::to_value(msg).map_err(enc_err)?;
                let data = serde_json::to_vec(&infer_json_schema(&sample)).map_err(enc_err)?;
                let w = self.writer()?;
                let sid = w
                    .add_schema(
                        &format!("smqt.{}", topic.trim_start_matches('/').replace('/', ".")),
                        "jsonschema",
                        &data,
                    )
                    .map_err(mcap_err)?;
                let id = w
                    .add_channel(sid, topic, "json", &BTreeMap::new())
                    .map_err(mcap_err)?;
                if let Some(c) = self.channels.as_mut() {
                    c.telemetry[k] = Some(id);
                }
                id
            }
        };
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).map_err(enc_err)?;
        self.write_raw(id, t_ns, true, &[])
    }

    fn write_telemetry(&mut self, t_ns: u64, f: &Frame) -> Result<(), RecordError> {
        let (t, tick) = (f.t, f.tick);
        let residual_norm = norm(&f.wrench_residual);
        self.write_json(
            0,
            t_ns,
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
        self.write_json(
            1,
            t_ns,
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
        self.write_json(
            2,
            t_ns,
            &WrenchMsg {
                t,
                tick,
                wrench_desired: &f.wrench_desired,
                wrench_residual: &f.wrench_residual,
                residual_norm,
            },
        )?;
        self.write_json(
            3,
            t_ns,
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
        self.write_json(
            4,
            t_ns,
            &QuadsMsg {
                t,
                tick,
                quads: &f.quads,
                lambda: f.quads.iter().map(|q| q.lambda).collect(),
                min_cone_margin: f.min_cone_margin(),
                max_swing: f.max_swing(),
            },
        )?;
        self.write_json(
            5,
            t_ns,
            &ExternalMsg {
                t,
                tick,
                tip_force_world: &f.tip_force_world,
                tip_force_measured_world: &f.tip_force_measured_world,
                wind_world: &f.wind_world,
            },
        )
    }

    fn transforms(&self, t_ns: u64, f: &Frame) -> FrameTransforms {
        let ts = Some(stamp(t_ns));
        let mut transforms = Vec::with_capacity(f.quads.len() + 3);
        transforms.push(FrameTransform {
            timestamp: ts,
            parent_frame_id: "world".into(),
            child_frame_id: "ned".into(),
            translation: Some(v3(&[0.0; 3])),
            // NED → right-handed Z-up: half turn about X, (N, E, D) ↦ (N, −E, −D)
            rotation: Some(fg::Quaternion {
                x: 1.0,
                y: 0.0,
                z: 0.0,
                w: 0.0,
            }),
        });
        transforms.push(FrameTransform {
            timestamp: ts,
            parent_frame_id: "ned".into(),
            child_frame_id: "tool".into(),
            translation: Some(v3(&f.tool.position_world)),
            rotation: Some(quat(&f.tool.attitude)),
        });
        transforms.push(FrameTransform {
            timestamp: ts,
            parent_frame_id: "ned".into(),
            child_frame_id: "tool_reference".into(),
            translation: Some(v3(&f.tip_ref_position_world)),
            rotation: Some(quat(&f.ref_attitude)),
        });
        for (i, q) in f.quads.iter().enumerate() {
            transforms.push(FrameTransform {
                timestamp: ts,
                parent_frame_id: "ned".into(),
                child_frame_id: quad_frame_id(i),
                translation: Some(v3(&q.position_world)),
                rotation: Some(quat(&q.attitude)),
            });
        }
        FrameTransforms { transforms }
    }

    /// Entities that only depend on the run (tool body, quadrotors, cones, surface).
    fn static_entities(&self, t_ns: u64, out: &mut Vec<SceneEntity>) {
        let Some(info) = &self.info else { return };
        // tool: a rod from the centre of mass to the tip and to each joint, spheres at both ends
        let mut tool = entity(t_ns, "tool", "tool");
        let mut points = Vec::new();
        for a in &info.attachments {
            points.push(p3(&[0.0; 3]));
            points.push(p3(&a.r_tool));
        }
        points.push(p3(&[0.0; 3]));
        points.push(p3(&info.tip_tool));
        tool.lines.push(LinePrimitive {
            r#type: line_primitive::Type::LineList as i32,
            pose: pose(&[0.0; 3], IDENTITY),
            thickness: 0.02,
            scale_invariant: false,
            points,
            color: color(0.75, 0.75, 0.78, 1.0),
            ..Default::default()
        });
        tool.spheres.push(SpherePrimitive {
            pose: pose(&[0.0; 3], IDENTITY),
            size: Some(v3(&[0.06; 3])),
            color: color(0.6, 0.6, 0.65, 1.0),
        });
        tool.spheres.push(SpherePrimitive {
            pose: pose(&info.tip_tool, IDENTITY),
            size: Some(v3(&[0.05; 3])),
            color: color(0.9, 0.15, 0.15, 1.0),
        });
        out.push(tool);
        for (i, a) in info.attachments.iter().enumerate() {
            // joint cone: apex at r_i, opening along −p_i (where the rotors' thrust points)
            let h = 0.25;
            let phi = a.cone_half_angle.clamp(0.01, 80f64.to_radians());
            let radius = h * phi.tan();
            let up = [
                -a.cone_axis_tool[0],
                -a.cone_axis_tool[1],
                -a.cone_axis_tool[2],
            ];
            let un = norm(&up).max(1e-12);
            let centre = [
                a.r_tool[0] + up[0] / un * h / 2.0,
                a.r_tool[1] + up[1] / un * h / 2.0,
                a.r_tool[2] + up[2] / un * h / 2.0,
            ];
            let mut cone = entity(t_ns, "tool", &format!("cone_{}", i + 1));
            cone.cylinders.push(CylinderPrimitive {
                pose: pose(&centre, quat_z_to(&up)),
                size: Some(v3(&[2.0 * radius, 2.0 * radius, h])),
                bottom_scale: 0.0,
                top_scale: 1.0,
                color: color(0.2, 0.6, 1.0, 0.18),
            });
            out.push(cone);
            // quadrotor: two crossed arms, four rotor discs (X configuration), a hub
            let l = a.arm_length;
            let mut quad = entity(t_ns, &quad_frame_id(i), &quad_frame_id(i));
            let s = std::f64::consts::FRAC_1_SQRT_2;
            for angle in [std::f64::consts::FRAC_PI_4, -std::f64::consts::FRAC_PI_4] {
                let (sz, cz) = ((angle / 2.0).sin(), (angle / 2.0).cos());
                quad.cubes.push(CubePrimitive {
                    pose: pose(
                        &[0.0; 3],
                        fg::Quaternion {
                            x: 0.0,
                            y: 0.0,
                            z: sz,
                            w: cz,
                        },
                    ),
                    size: Some(v3(&[2.0 * l, 0.02, 0.015])),
                    color: color(0.15, 0.15, 0.18, 1.0),
                });
            }
            for (k, (x, y)) in [(1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0)]
                .iter()
                .enumerate()
            {
                let front = *x > 0.0;
                quad.cylinders.push(CylinderPrimitive {
                    pose: pose(&[x * l * s, y * l * s, -0.02], IDENTITY),
                    size: Some(v3(&[0.75 * l, 0.75 * l, 0.005])),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: if front {
                        color(0.95, 0.55, 0.1, 0.55)
                    } else {
                        color(0.3, 0.3, 0.35, 0.55)
                    },
                });
                let _ = k;
            }
            quad.cubes.push(CubePrimitive {
                pose: pose(&[0.0; 3], IDENTITY),
                size: Some(v3(&[0.08, 0.08, 0.04])),
                color: color(0.1, 0.1, 0.12, 1.0),
            });
            out.push(quad);
        }
        if let Some(s) = &info.contact_surface {
            let mut e = entity(t_ns, "ned", "surface");
            e.frame_locked = false;
            let n = s.normal_world;
            let nn = norm(&n).max(1e-12);
            let centre = [
                s.point_world[0] - n[0] / nn * 0.005,
                s.point_world[1] - n[1] / nn * 0.005,
                s.point_world[2] - n[2] / nn * 0.005,
            ];
            e.cubes.push(CubePrimitive {
                pose: pose(&centre, quat_z_to(&n)),
                size: Some(v3(&[3.0, 3.0, 0.01])),
                color: color(0.55, 0.45, 0.35, 0.5),
            });
            out.push(e);
        }
    }

    /// Entities that change every frame (thrust arrows, reference tip marker).
    fn dynamic_entities(&self, t_ns: u64, f: &Frame, out: &mut Vec<SceneEntity>) {
        let scale = self.options.thrust_arrow_scale;
        // rotors' force on quadrotor i is −λ R_i e₃: an arrow along −z of the body (FRD)
        let up_body = quat_x_to(&[0.0, 0.0, -1.0]);
        for (i, q) in f.quads.iter().enumerate() {
            let mut e = entity(t_ns, &quad_frame_id(i), &format!("thrust_{}", i + 1));
            let len = (q.lambda * scale).max(0.0);
            e.arrows.push(ArrowPrimitive {
                pose: pose(&[0.0; 3], up_body),
                shaft_length: len * 0.8,
                shaft_diameter: 0.015,
                head_length: len * 0.2,
                head_diameter: 0.04,
                color: color(1.0, 0.45, 0.0, 0.95),
            });
            out.push(e);
            // commanded Γ_i drawn at the joint in the tool frame, as a force (−Γ_i)
            if let Some(a) = self.info.as_ref().and_then(|info| info.attachments.get(i)) {
                let g = [-q.gamma_tool[0], -q.gamma_tool[1], -q.gamma_tool[2]];
                let len = norm(&g) * scale;
                let mut e = entity(t_ns, "tool", &format!("gamma_cmd_{}", i + 1));
                e.arrows.push(ArrowPrimitive {
                    pose: pose(&a.r_tool, quat_x_to(&g)),
                    shaft_length: len * 0.8,
                    shaft_diameter: 0.008,
                    head_length: len * 0.2,
                    head_diameter: 0.025,
                    color: color(0.1, 0.8, 0.3, 0.7),
                });
                out.push(e);
            }
        }
        let mut r = entity(t_ns, "ned", "tip_reference");
        r.frame_locked = false;
        r.spheres.push(SpherePrimitive {
            pose: pose(&f.tip_ref_position_world, IDENTITY),
            size: Some(v3(&[0.04; 3])),
            color: color(0.1, 0.85, 0.2, 0.9),
        });
        out.push(r);
    }

    fn path_entities(&self, t_ns: u64, out: &mut Vec<SceneEntity>) {
        for (id, pts, c) in [
            ("reference_path", &self.ref_path, color(0.1, 0.85, 0.2, 0.9)),
            ("tip_trail", &self.tip_path, color(0.9, 0.15, 0.15, 0.9)),
        ] {
            if pts.len() < 2 {
                continue;
            }
            let mut e = entity(t_ns, "ned", id);
            e.frame_locked = false;
            e.lines.push(LinePrimitive {
                r#type: line_primitive::Type::LineStrip as i32,
                pose: pose(&[0.0; 3], IDENTITY),
                thickness: 2.0,
                scale_invariant: true,
                points: pts.iter().map(p3).collect(),
                color: c,
                ..Default::default()
            });
            out.push(e);
        }
    }

    fn push_path_point(&mut self, f: &Frame) {
        if f.t < self.next_path_t - 1e-6 {
            return;
        }
        self.next_path_t = f.t + self.path_period;
        self.ref_path.push(f.tip_ref_position_world);
        self.tip_path.push(f.tip_position_world);
        if self.ref_path.len() > self.options.max_path_points.max(4) {
            // thin out: keep every other point, and sample half as often from now on
            for p in [&mut self.ref_path, &mut self.tip_path] {
                let kept: Vec<[f64; 3]> = p.iter().step_by(2).copied().collect();
                *p = kept;
            }
            self.path_period *= 2.0;
        }
    }

    fn finish_inner(&mut self) -> Result<(), RecordError> {
        let Some(mut w) = self.writer.take() else {
            return Ok(());
        };
        w.finish().map_err(mcap_err)?;
        let mut buf = w.into_inner();
        buf.flush()?;
        // the file is closed here; no fsync: the data is safe from a crash of this process (the
        // OS has it), and a 10-s run should not wait for the disk
        buf.into_inner()
            .map_err(|e| RecordError::Io(e.into_error()))?;
        Ok(())
    }
}

impl Recorder for McapRecorder {
    fn begin(&mut self, info: &RunInfo) -> Result<(), RecordError> {
        if self.channels.is_some() {
            return Err(RecordError::State("begin called twice".into()));
        }
        self.info = Some(info.clone());
        self.add_channels()?;
        let mut md = BTreeMap::new();
        md.insert("smqt_version".to_owned(), SMQT_VERSION.to_owned());
        md.insert("scenario_name".to_owned(), info.scenario_name.clone());
        md.insert("scenario_toml".to_owned(), info.scenario_toml.clone());
        md.insert("engine".to_owned(), info.engine.clone());
        md.insert("controller".to_owned(), info.controller.clone());
        md.insert("allocator".to_owned(), info.allocator.clone());
        md.insert("seed".to_owned(), info.seed.to_string());
        md.insert(
            "run_info".to_owned(),
            serde_json::to_string(info).map_err(enc_err)?,
        );
        self.add_metadata(METADATA_NAME, md)
    }

    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        if self.writer.is_none() {
            return Err(RecordError::State("record after finish".into()));
        }
        if self.channels.is_none() {
            self.add_channels()?;
        }
        let t_ns = time_ns(frame.t).max(self.last_t_ns);
        self.last_t_ns = t_ns;
        self.frames += 1;
        let ch = self
            .channels
            .as_ref()
            .map(|c| (c.tf, c.scene, c.tool_pose, c.tip, c.tip_reference));
        let Some((tf, scene, tool_pose, tip, tip_reference)) = ch else {
            return Err(RecordError::State("no channels".into()));
        };
        self.push_path_point(frame);

        let ts = Some(stamp(t_ns));
        let pif = |p: &[f64; 3], q: &[f64; 4]| PoseInFrame {
            timestamp: ts,
            frame_id: "ned".into(),
            pose: pose(p, quat(q)),
        };
        self.write_proto(
            tool_pose,
            t_ns,
            &pif(&frame.tool.position_world, &frame.tool.attitude),
        )?;
        self.write_proto(
            tip,
            t_ns,
            &pif(&frame.tip_position_world, &frame.tool.attitude),
        )?;
        self.write_proto(
            tip_reference,
            t_ns,
            &pif(&frame.tip_ref_position_world, &frame.ref_attitude),
        )?;

        // 1 µs of slack: frame times are multiples of the tick, not exactly of the display period
        if frame.t >= self.next_viz_t - 1e-6 {
            self.next_viz_t = frame.t + 1.0 / self.options.viz_rate.max(1e-3);
            let tfs = self.transforms(t_ns, frame);
            self.write_proto(tf, t_ns, &tfs)?;
            let mut entities = Vec::new();
            if frame.t >= self.next_scene_t - 1e-6 {
                self.next_scene_t = frame.t + self.options.scene_period.max(1e-3);
                self.static_entities(t_ns, &mut entities);
                self.path_entities(t_ns, &mut entities);
            }
            self.dynamic_entities(t_ns, frame, &mut entities);
            self.write_proto(
                scene,
                t_ns,
                &SceneUpdate {
                    deletions: Vec::new(),
                    entities,
                },
            )?;
        }

        self.write_telemetry(t_ns, frame)
    }

    fn note(&mut self, t: f64, level: NoteLevel, message: &str) -> Result<(), RecordError> {
        if self.channels.is_none() {
            self.add_channels()?;
        }
        let Some(id) = self.channels.as_ref().map(|c| c.notes) else {
            return Ok(());
        };
        let t_ns = time_ns(t).max(self.last_t_ns);
        let level = match level {
            NoteLevel::Info => fg::log::Level::Info,
            NoteLevel::Warning => fg::log::Level::Warning,
            NoteLevel::Error => fg::log::Level::Error,
        };
        let msg = fg::Log {
            timestamp: Some(stamp(t_ns)),
            level: level as i32,
            message: message.to_owned(),
            name: "smqt".into(),
            file: String::new(),
            line: 0,
        };
        self.write_proto(id, t_ns, &msg)
    }

    fn finish(&mut self) -> Result<(), RecordError> {
        if self.writer.is_none() {
            return Err(RecordError::State("finish called twice".into()));
        }
        self.finish_inner()
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        // fallback: a recorder dropped without `finish` (early return, panic) still leaves a
        // complete, readable file
        let _ = self.finish_inner();
    }
}

/// Everything [`read_log`] gets back out of a log.
#[derive(Clone, Debug, Default)]
pub struct LogContents {
    /// The run description from the `smqt` metadata record (absent in foreign files).
    pub info: Option<RunInfo>,
    /// Every metadata record, by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The frames rebuilt from the `/telemetry/*` topics, in tick order.
    pub frames: Vec<Frame>,
    /// The notes from `/smqt/notes`.
    pub notes: Vec<Note>,
    /// Messages per topic.
    pub message_counts: BTreeMap<String, u64>,
    /// Schema name per topic.
    pub schemas: BTreeMap<String, String>,
    /// True when the file ended early (no summary/footer): what was read is every complete chunk.
    pub truncated: bool,
}

/// Why a log could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// the file
        path: PathBuf,
        /// the cause
        source: std::io::Error,
    },
    /// The file is not a valid MCAP file.
    #[error("{path} is not a readable MCAP file: {message}")]
    Format {
        /// the file
        path: PathBuf,
        /// the cause
        message: String,
    },
}

/// Reads a log written by [`McapRecorder`] back into frames, notes and metadata.
///
/// Uses the `mcap` crate's reader; a file without its summary section (a killed process) is read
/// up to its last complete chunk and reported as `truncated`.
pub fn read_log(path: impl AsRef<Path>) -> Result<LogContents, ReadError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_log_bytes(&bytes).map_err(|message| ReadError::Format {
        path: path.to_path_buf(),
        message,
    })
}

/// [`read_log`] on bytes in memory.
pub fn read_log_bytes(bytes: &[u8]) -> Result<LogContents, String> {
    let mut out = LogContents::default();
    let complete = mcap::read::footer(bytes).is_ok();
    out.truncated = !complete;
    let opts: enumset::EnumSet<mcap::read::Options> = if complete {
        enumset::EnumSet::empty()
    } else {
        mcap::read::Options::IgnoreEndMagic.into()
    };
    // metadata records sit outside chunks
    let linear =
        mcap::read::LinearReader::new_with_options(bytes, opts).map_err(|e| e.to_string())?;
    for rec in linear {
        match rec {
            Ok(mcap::records::Record::Metadata(m)) => {
                out.metadata.insert(m.name.clone(), m.metadata);
            }
            Ok(_) => {}
            Err(e) => {
                if complete {
                    return Err(e.to_string());
                }
                break;
            }
        }
    }
    if let Some(md) = out.metadata.get(METADATA_NAME) {
        if let Some(j) = md.get("run_info") {
            out.info = serde_json::from_str(j).ok();
        }
    }
    let mut by_tick: BTreeMap<u64, Map<String, Value>> = BTreeMap::new();
    let stream = mcap::MessageStream::new_with_options(bytes, opts).map_err(|e| e.to_string())?;
    for msg in stream {
        let msg = match msg {
            Ok(m) => m,
            Err(e) => {
                if complete {
                    return Err(e.to_string());
                }
                out.truncated = true;
                break;
            }
        };
        let topic = msg.channel.topic.clone();
        *out.message_counts.entry(topic.clone()).or_insert(0) += 1;
        if let Some(s) = &msg.channel.schema {
            out.schemas
                .entry(topic.clone())
                .or_insert_with(|| s.name.clone());
        }
        if topic.starts_with("/telemetry/") && msg.channel.message_encoding == "json" {
            let Ok(Value::Object(m)) = serde_json::from_slice::<Value>(&msg.data) else {
                continue;
            };
            let Some(tick) = m.get("tick").and_then(Value::as_u64) else {
                continue;
            };
            by_tick.entry(tick).or_default().extend(m);
        } else if topic == "/smqt/notes" {
            use prost::Message as _;
            if let Ok(log) = fg::Log::decode(msg.data.as_ref()) {
                let level = match log.level {
                    x if x == fg::log::Level::Error as i32 || x == fg::log::Level::Fatal as i32 => {
                        NoteLevel::Error
                    }
                    x if x == fg::log::Level::Warning as i32 => NoteLevel::Warning,
                    _ => NoteLevel::Info,
                };
                out.notes.push(Note {
                    t: msg.log_time as f64 * 1e-9,
                    level,
                    message: log.message,
                });
            }
        }
    }
    for (_, mut m) in by_tick {
        null_to_nan(&mut m);
        match serde_json::from_value::<Frame>(Value::Object(m)) {
            Ok(f) => out.frames.push(f),
            Err(_) => {
                // a tick cut off mid-way in a truncated file: skip it
                continue;
            }
        }
    }
    Ok(out)
}

/// JSON nulls (written for NaN/inf) to `f64::MAX`, recursively, so that `f64` fields deserialise.
fn null_to_nan(m: &mut Map<String, Value>) {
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
    use crate::record::{AttachmentInfo, QuadFrame};

    fn info() -> RunInfo {
        RunInfo {
            scenario_name: "test".into(),
            scenario_toml: "name = \"test\"\n".into(),
            quad_count: 2,
            engine: "reduced".into(),
            controller: "s2qt".into(),
            allocator: "realtime".into(),
            seed: 7,
            duration: 1.0,
            physics_rate: 1000.0,
            attitude_rate: 500.0,
            control_rate: 100.0,
            log_decimation: 1,
            tip_tool: [0.75, 0.0, 0.0],
            tool_mass: 0.34,
            attachments: (0..2)
                .map(|i| AttachmentInfo {
                    r_tool: [if i == 0 { -0.35 } else { 0.35 }, 0.0, -0.05],
                    cone_axis_tool: [0.0, 0.0, 1.0],
                    cone_half_angle: 0.55,
                    arm_length: 0.17,
                    quad_mass: 0.6,
                    rotor_thrust_max: 5.0,
                })
                .collect(),
            gravity: 9.81,
            contact_surface: None,
        }
    }

    fn frame(k: u64) -> Frame {
        let t = k as f64 * 0.01;
        Frame {
            t,
            tick: k,
            tip_position_world: [t, 0.0, -1.0],
            tip_ref_position_world: [t + 0.01, 0.0, -1.0],
            tip_error_world: [-0.01, 0.0, 0.0],
            tool: crate::record::ToolFrame {
                attitude: [1.0, 0.0, 0.0, 0.0],
                ..Default::default()
            },
            ref_attitude: [1.0, 0.0, 0.0, 0.0],
            solve_time_ns: 1000 + k,
            lyapunov: 1.0 / (1.0 + t),
            quads: vec![
                QuadFrame {
                    lambda: 7.5,
                    attitude: [1.0, 0.0, 0.0, 0.0],
                    cone_margin: 0.5,
                    ..Default::default()
                };
                2
            ],
            ..Default::default()
        }
    }

    #[test]
    fn round_trip_frames_notes_metadata() {
        let dir = std::env::temp_dir().join(format!("smqt-mcap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rt.mcap");
        let mut r = McapRecorder::create(&path).unwrap();
        r.begin(&info()).unwrap();
        let frames: Vec<Frame> = (0..300).map(frame).collect();
        for f in &frames {
            r.record(f).unwrap();
        }
        r.note(2.5, NoteLevel::Warning, "hello").unwrap();
        r.add_metadata(
            "smqt.summary",
            BTreeMap::from([("k".to_owned(), "v".to_owned())]),
        )
        .unwrap();
        r.finish().unwrap();
        assert!(r.finish().is_err());
        let log = read_log(&path).unwrap();
        assert!(!log.truncated);
        assert_eq!(log.info.as_ref().unwrap(), &info());
        assert_eq!(log.frames.len(), frames.len());
        for (a, b) in log.frames.iter().zip(&frames) {
            assert_eq!(a, b);
        }
        assert_eq!(log.notes.len(), 1);
        assert_eq!(log.notes[0].message, "hello");
        assert_eq!(log.metadata["smqt.summary"]["k"], "v");
        assert_eq!(log.metadata[METADATA_NAME]["smqt_version"], SMQT_VERSION);
        assert_eq!(log.message_counts["/tool/tip"], 300);
        assert_eq!(log.message_counts["/telemetry/quads"], 300);
        // 50 Hz of 100 Hz frames
        assert_eq!(log.message_counts["/tf"], 150);
        assert_eq!(log.schemas["/tf"], "foxglove.FrameTransforms");
        assert_eq!(log.schemas["/scene"], "foxglove.SceneUpdate");
        assert_eq!(log.schemas["/tool/tip_reference"], "foxglove.PoseInFrame");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn drop_finishes_the_file() {
        let dir = std::env::temp_dir().join(format!("smqt-mcap-drop-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("drop.mcap");
        {
            let mut r = McapRecorder::create(&path).unwrap();
            r.begin(&info()).unwrap();
            for k in 0..10 {
                r.record(&frame(k)).unwrap();
            }
        }
        let log = read_log(&path).unwrap();
        assert!(!log.truncated);
        assert_eq!(log.frames.len(), 10);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn unwritable_path_fails_at_create() {
        assert!(McapRecorder::create("/nonexistent-dir-smqt/x.mcap").is_err());
    }

    #[test]
    fn rotations() {
        let q = quat_x_to(&[0.0, 0.0, -1.0]);
        // rotate x by q: should give -z
        let v = rotate(&q, [1.0, 0.0, 0.0]);
        assert!((v[2] + 1.0).abs() < 1e-12 && v[0].abs() < 1e-12);
        let q = quat_z_to(&[0.0, 1.0, 0.0]);
        let v = rotate(&q, [0.0, 0.0, 1.0]);
        assert!((v[1] - 1.0).abs() < 1e-12);
        let q = quat_z_to(&[0.0, 0.0, -1.0]);
        let v = rotate(&q, [0.0, 0.0, 1.0]);
        assert!((v[2] + 1.0).abs() < 1e-12);
    }

    fn rotate(q: &fg::Quaternion, v: [f64; 3]) -> [f64; 3] {
        let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q.w, q.x, q.y, q.z,
        ));
        let o = r * nalgebra::Vector3::new(v[0], v[1], v[2]);
        [o.x, o.y, o.z]
    }
}
