//! [`McapRecorder`]: the MCAP file of a run — its channels and metadata, which topic is written
//! at which rate, and finishing the file on every exit path (see the module doc of
//! [`crate::mcap_log`] for the topics).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use foxglove::messages::{self as fg, FrameTransforms, PoseInFrame, SceneUpdate};
use foxglove::Encode;
use serde::Serialize;

use super::scene::{self, Trails};
use super::telemetry::{self, TelemetrySink, TELEMETRY_TOPICS};
use super::{time_ns, METADATA_NAME, PROFILE, SMQT_VERSION};
use crate::record::{Frame, NoteLevel, RecordError, Recorder, RunInfo};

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

/// Channel ids of the protobuf topics (added by `begin`) and of the telemetry topics (each added
/// with its first message, whose JSON schema it gets).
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
    trails: Trails,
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

impl McapRecorder {
    /// Creates (truncates) the file at `path` and writes the MCAP header.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, RecordError> {
        Self::with_options(path, McapOptions::default())
    }

    /// As [`McapRecorder::create`], with options.
    pub fn with_options(path: impl AsRef<Path>, options: McapOptions) -> Result<Self, RecordError> {
        let path = path.as_ref().to_path_buf();
        let trails = Trails::new(options.path_period, options.max_path_points);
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
            trails,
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

    /// Writes the message in `self.buf` on `channel_id` at log (and publish) time `t_ns`.
    fn write_buf(&mut self, channel_id: u16, t_ns: u64) -> Result<(), RecordError> {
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
        w.write_to_known_channel(&header, &self.buf)
            .map_err(mcap_err)
    }

    fn write_proto<T: Encode>(
        &mut self,
        channel_id: u16,
        t_ns: u64,
        msg: &T,
    ) -> Result<(), RecordError> {
        self.buf.clear();
        msg.encode(&mut self.buf).map_err(enc_err)?;
        self.write_buf(channel_id, t_ns)
    }

    /// Writes `msg` as JSON on telemetry topic `k`; its first message also adds the channel, with
    /// the JSON schema inferred from that message (for Foxglove's Plot panel).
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
                let topic = TELEMETRY_TOPICS[k];
                let sample = serde_json::to_value(msg).map_err(enc_err)?;
                let data =
                    serde_json::to_vec(&telemetry::infer_json_schema(&sample)).map_err(enc_err)?;
                let w = self.writer()?;
                let sid = w
                    .add_schema(&telemetry::schema_name(topic), "jsonschema", &data)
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
        self.write_buf(id, t_ns)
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

/// The recorder at one log time, as the sink of a frame's telemetry messages.
struct TelemetryAt<'a> {
    recorder: &'a mut McapRecorder,
    t_ns: u64,
}

impl TelemetrySink for TelemetryAt<'_> {
    fn write<T: Serialize>(&mut self, k: usize, msg: &T) -> Result<(), RecordError> {
        self.recorder.write_json(k, self.t_ns, msg)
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

    /// Every frame: the three `/tool/*` poses and the six telemetry messages. At most
    /// `viz_rate`: `/tf` and a `/scene` update with the dynamic entities; at most every
    /// `scene_period`, that update also holds the static geometry and the paths.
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
        self.trails.push(frame);

        let (tool, tip_pos) = (&frame.tool, &frame.tip_position_world);
        let pose = scene::pose_in_ned(t_ns, &tool.position_world, &tool.attitude);
        self.write_proto(tool_pose, t_ns, &pose)?;
        self.write_proto(
            tip,
            t_ns,
            &scene::pose_in_ned(t_ns, tip_pos, &tool.attitude),
        )?;
        let reference =
            scene::pose_in_ned(t_ns, &frame.tip_ref_position_world, &frame.ref_attitude);
        self.write_proto(tip_reference, t_ns, &reference)?;

        // 1 µs of slack: frame times are multiples of the tick, not exactly of the display period
        if frame.t >= self.next_viz_t - 1e-6 {
            self.next_viz_t = frame.t + 1.0 / self.options.viz_rate.max(1e-3);
            self.write_proto(tf, t_ns, &scene::transforms(t_ns, frame))?;
            let mut entities = Vec::new();
            if frame.t >= self.next_scene_t - 1e-6 {
                self.next_scene_t = frame.t + self.options.scene_period.max(1e-3);
                if let Some(info) = &self.info {
                    scene::static_entities(info, t_ns, &mut entities);
                }
                self.trails.entities(t_ns, &mut entities);
            }
            let attachments = self.info.as_ref().map_or(&[][..], |i| &i.attachments[..]);
            let scale = self.options.thrust_arrow_scale;
            scene::dynamic_entities(attachments, scale, t_ns, frame, &mut entities);
            self.write_proto(
                scene,
                t_ns,
                &SceneUpdate {
                    deletions: Vec::new(),
                    entities,
                },
            )?;
        }

        let mut sink = TelemetryAt {
            recorder: self,
            t_ns,
        };
        telemetry::write_frame(frame, &mut sink)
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
            timestamp: Some(scene::stamp(t_ns)),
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

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::mcap_log::{read_log, METADATA_NAME, SMQT_VERSION};
    use crate::record::{AttachmentInfo, QuadFrame};

    /// A two-quadrotor run description.
    pub(in crate::mcap_log) fn info() -> RunInfo {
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

    /// Frame `k` of a 100-Hz run (deterministic, solve time included).
    pub(in crate::mcap_log) fn frame(k: u64) -> Frame {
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

    /// A fresh temporary directory for one test.
    pub(in crate::mcap_log) fn temp_dir(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("smqt-mcap-{tag}{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// A recorder on `path`, begun with [`info`], that has recorded frames `0..n` (returned).
    pub(in crate::mcap_log) fn recording(
        path: &Path,
        options: McapOptions,
        n: u64,
    ) -> (McapRecorder, Vec<Frame>) {
        let mut r = McapRecorder::with_options(path, options).unwrap();
        r.begin(&info()).unwrap();
        let frames: Vec<Frame> = (0..n).map(frame).collect();
        for f in &frames {
            r.record(f).unwrap();
        }
        (r, frames)
    }

    #[test]
    fn round_trip_frames_notes_metadata() {
        let dir = temp_dir("");
        let path = dir.join("rt.mcap");
        let (mut r, frames) = recording(&path, McapOptions::default(), 300);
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
        let dir = temp_dir("drop-");
        let path = dir.join("drop.mcap");
        drop(recording(&path, McapOptions::default(), 10));
        let log = read_log(&path).unwrap();
        assert!(!log.truncated);
        assert_eq!(log.frames.len(), 10);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn unwritable_path_fails_at_create() {
        assert!(McapRecorder::create("/nonexistent-dir-smqt/x.mcap").is_err());
    }
}
