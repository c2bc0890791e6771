//! [`LogWriter`]: everything the writer thread does — builds the messages of a frame (poses,
//! transforms, scene, telemetry), encodes them, and hands them to the `mcap` writer, which
//! compresses whole chunks into the [`CommitFile`]; it also decides where chunks end (the chunk
//! policy in the module doc of [`crate::mcap_log`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use foxglove::messages::{self as fg, FrameTransforms, PoseInFrame, SceneUpdate};
use foxglove::Encode;

use super::options::McapOptions;
use super::scene::{self, Trails};
use super::sink::CommitFile;
use super::telemetry::{self, DESCRIPTOR_SET, TELEMETRY_SCHEMAS, TELEMETRY_TOPICS};
use super::{time_ns, METADATA_NAME, PROFILE, SMQT_VERSION};
use crate::record::{Frame, JsonChannel, NoteLevel, RecordError, RunInfo};

pub(super) type McapWriter = mcap::Writer<CommitFile>;

/// Channel ids (all added by `begin`, or by the first frame or note without `begin`).
struct Channels {
    tf: u16,
    scene: u16,
    tool_pose: u16,
    tip: u16,
    tip_reference: u16,
    notes: u16,
    telemetry: [u16; 6],
    /// `/telemetry/robust`, added at the first frame that has the robust layer.
    robust: Option<u16>,
}

/// Uncompressed bytes and first log time of the chunk being filled.
#[derive(Default)]
struct OpenChunk {
    bytes: u64,
    start_ns: Option<u64>,
}

/// Bytes a message adds to a chunk beyond its payload: opcode, record length, channel id,
/// sequence, log time, publish time.
const MESSAGE_OVERHEAD: u64 = 1 + 8 + 2 + 4 + 8 + 8;

fn enc_err(e: impl std::fmt::Display) -> RecordError {
    RecordError::Encode(e.to_string())
}

/// An `mcap` error as a [`RecordError`]: I/O errors keep their kind and message (the sink puts
/// the path in it), `path` names the file otherwise.
pub(super) fn mcap_err(path: &Path, e: mcap::McapError) -> RecordError {
    match e {
        mcap::McapError::Io(io) => RecordError::Io(io),
        other => RecordError::Encode(format!("{}: {other}", path.display())),
    }
}

/// The writer thread's state (see the module doc).
pub(super) struct LogWriter {
    path: PathBuf,
    mcap: McapWriter,
    options: McapOptions,
    channels: Option<Channels>,
    /// The JSON channels added so far, by topic.
    json_channels: BTreeMap<&'static str, u16>,
    info: Option<RunInfo>,
    sequence: u32,
    last_t_ns: u64,
    next_viz_t: f64,
    next_scene_t: f64,
    trails: Trails,
    chunk: OpenChunk,
    buf: Vec<u8>,
}

/// The `mcap` writer options of every smqt log: zstd, chunks buffered whole in memory and
/// ended by [`LogWriter`] only (no automatic size limit), every index and statistic.
pub(super) fn write_options(options: &McapOptions) -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .profile(PROFILE)
        .library(format!("smqt {SMQT_VERSION}"))
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(options.compression_level)
        .compression_threads(options.compression_threads)
        .disable_seeking(true)
        .emit_message_indexes(options.message_indexes)
        .chunk_size(None)
}

impl LogWriter {
    /// Creates the file at `path` and commits the MCAP header (so that the file is a valid,
    /// empty MCAP file from the start).
    pub(super) fn create(path: &Path, options: McapOptions) -> Result<Self, RecordError> {
        let file = CommitFile::create(path)?;
        let mut mcap = write_options(&options)
            .create(file)
            .map_err(|e| mcap_err(path, e))?;
        mcap.flush().map_err(|e| mcap_err(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            mcap,
            trails: Trails::new(options.path_period, options.max_path_points),
            options,
            channels: None,
            json_channels: BTreeMap::new(),
            info: None,
            sequence: 0,
            last_t_ns: 0,
            next_viz_t: f64::NEG_INFINITY,
            next_scene_t: f64::NEG_INFINITY,
            chunk: OpenChunk::default(),
            buf: Vec::with_capacity(4096),
        })
    }

    fn err(&self, e: mcap::McapError) -> RecordError {
        mcap_err(&self.path, e)
    }

    /// Writes a metadata record and commits it (it sits between chunks).
    pub(super) fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        let md = mcap::records::Metadata {
            name: name.to_owned(),
            metadata: entries,
        };
        self.mcap.write_metadata(&md).map_err(|e| self.err(e))?;
        self.end_chunk()
    }

    /// Ends the open chunk (if any) and commits it to the file.
    fn end_chunk(&mut self) -> Result<(), RecordError> {
        self.chunk = OpenChunk::default();
        self.mcap.flush().map_err(|e| mcap_err(&self.path, e))
    }

    fn add_channels(&mut self) -> Result<(), RecordError> {
        let path = self.path.clone();
        let w = &mut self.mcap;
        let none = BTreeMap::new();
        let mut add = |name: &str, data: &[u8], topic: &str| -> Result<u16, RecordError> {
            let sid = w
                .add_schema(name, "protobuf", data)
                .map_err(|e| mcap_err(&path, e))?;
            w.add_channel(sid, topic, "protobuf", &none)
                .map_err(|e| mcap_err(&path, e))
        };
        let mut foxglove = |schema: Option<foxglove::Schema>, topic: &str| {
            let s = schema.ok_or_else(|| RecordError::Encode(format!("no schema for {topic}")))?;
            add(&s.name, &s.data, topic)
        };
        let tf = foxglove(FrameTransforms::get_schema(), "/tf")?;
        let scene = foxglove(SceneUpdate::get_schema(), "/scene")?;
        let tool_pose = foxglove(PoseInFrame::get_schema(), "/tool/pose")?;
        let tip = foxglove(PoseInFrame::get_schema(), "/tool/tip")?;
        let tip_reference = foxglove(PoseInFrame::get_schema(), "/tool/tip_reference")?;
        let notes = foxglove(fg::Log::get_schema(), "/smqt/notes")?;
        let mut ids = [0u16; 6];
        for (k, topic) in TELEMETRY_TOPICS.iter().enumerate() {
            ids[k] = add(TELEMETRY_SCHEMAS[k], DESCRIPTOR_SET, topic)?;
        }
        self.channels = Some(Channels {
            tf,
            scene,
            tool_pose,
            tip,
            tip_reference,
            notes,
            telemetry: ids,
            robust: None,
        });
        Ok(())
    }

    /// The `/telemetry/robust` channel, added on first use (a run without the robust layer has
    /// none: its log is what it was before the channel existed).
    fn robust_channel(&mut self) -> Result<u16, RecordError> {
        if let Some(id) = self.channels.as_ref().and_then(|c| c.robust) {
            return Ok(id);
        }
        let sid = self
            .mcap
            .add_schema(
                telemetry::ROBUST_SCHEMA,
                "protobuf",
                telemetry::ROBUST_DESCRIPTOR_SET,
            )
            .map_err(|e| mcap_err(&self.path, e))?;
        let id = self
            .mcap
            .add_channel(sid, telemetry::ROBUST_TOPIC, "protobuf", &BTreeMap::new())
            .map_err(|e| mcap_err(&self.path, e))?;
        if let Some(c) = self.channels.as_mut() {
            c.robust = Some(id);
        }
        Ok(id)
    }

    fn channels(&mut self) -> Result<&Channels, RecordError> {
        if self.channels.is_none() {
            self.add_channels()?;
        }
        self.channels
            .as_ref()
            .ok_or_else(|| RecordError::State("no channels".into()))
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
        self.chunk.bytes += self.buf.len() as u64 + MESSAGE_OVERHEAD;
        self.chunk.start_ns.get_or_insert(t_ns);
        self.mcap
            .write_to_known_channel(&header, &self.buf)
            .map_err(|e| mcap_err(&self.path, e))
    }

    /// Encodes one message into the reused buffer with `encode` and writes it.
    fn write_encoded<E: std::fmt::Display>(
        &mut self,
        channel_id: u16,
        t_ns: u64,
        encode: impl FnOnce(&mut Vec<u8>) -> Result<(), E>,
    ) -> Result<(), RecordError> {
        self.buf.clear();
        encode(&mut self.buf).map_err(enc_err)?;
        self.write_buf(channel_id, t_ns)
    }

    /// A Foxglove schema message.
    fn write_proto<T: Encode>(
        &mut self,
        channel_id: u16,
        t_ns: u64,
        msg: &T,
    ) -> Result<(), RecordError> {
        self.write_encoded(channel_id, t_ns, |b| msg.encode(b))
    }

    /// A telemetry message (prost, `proto/smqt/telemetry.proto`).
    fn write_prost<T: prost::Message>(
        &mut self,
        channel_id: u16,
        t_ns: u64,
        msg: &T,
    ) -> Result<(), RecordError> {
        self.write_encoded(channel_id, t_ns, |b| msg.encode(b))
    }

    pub(super) fn begin(&mut self, info: RunInfo) -> Result<(), RecordError> {
        if self.channels.is_some() {
            return Err(RecordError::State("begin called twice".into()));
        }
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
            serde_json::to_string(&info).map_err(enc_err)?,
        );
        self.info = Some(info);
        self.metadata(METADATA_NAME, md)
    }

    /// Every frame: the three `/tool/*` poses and the six telemetry messages (and the robust
    /// layer's, when the frame has it). At most
    /// `viz_rate`: `/tf` and a `/scene` update with the dynamic entities; at most every
    /// `scene_period`, that update also holds the static geometry and the paths. Then, at this
    /// frame boundary, the chunk ends if it is full or long enough (see the module doc).
    pub(super) fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        let ch = self.channels()?;
        let (tf, scene, tool_pose, tip, tip_reference, tele) = (
            ch.tf,
            ch.scene,
            ch.tool_pose,
            ch.tip,
            ch.tip_reference,
            ch.telemetry,
        );
        let t_ns = time_ns(frame.t).max(self.last_t_ns);
        self.last_t_ns = t_ns;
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

        let msgs = telemetry::Messages::of(frame);
        self.write_prost(tele[0], t_ns, &msgs.tool)?;
        self.write_prost(tele[1], t_ns, &msgs.errors)?;
        self.write_prost(tele[2], t_ns, &msgs.wrench)?;
        self.write_prost(tele[3], t_ns, &msgs.allocation)?;
        self.write_prost(tele[4], t_ns, &msgs.quads)?;
        self.write_prost(tele[5], t_ns, &msgs.external)?;
        if let Some(robust) = telemetry::robust_message(frame) {
            let id = self.robust_channel()?;
            self.write_prost(id, t_ns, &robust)?;
        }

        let long = self.chunk.start_ns.is_some_and(|t0| {
            (t_ns.saturating_sub(t0) as f64) * 1e-9 >= self.options.chunk_duration
        });
        if self.chunk.bytes >= self.options.chunk_size || long {
            self.end_chunk()?;
        }
        Ok(())
    }

    pub(super) fn note(
        &mut self,
        t: f64,
        level: NoteLevel,
        message: &str,
    ) -> Result<(), RecordError> {
        let id = self.channels()?.notes;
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

    /// A JSON message on `channel` (added with its JSON Schema on first use) at time `t`.
    pub(super) fn json(
        &mut self,
        t: f64,
        channel: &JsonChannel,
        message: &str,
    ) -> Result<(), RecordError> {
        self.channels()?;
        let id = match self.json_channels.get(channel.topic) {
            Some(id) => *id,
            None => {
                let sid = self
                    .mcap
                    .add_schema(channel.schema_name, "jsonschema", channel.schema.as_bytes())
                    .map_err(|e| mcap_err(&self.path, e))?;
                let id = self
                    .mcap
                    .add_channel(sid, channel.topic, "json", &BTreeMap::new())
                    .map_err(|e| mcap_err(&self.path, e))?;
                self.json_channels.insert(channel.topic, id);
                id
            }
        };
        let t_ns = time_ns(t).max(self.last_t_ns);
        self.buf.clear();
        self.buf.extend_from_slice(message.as_bytes());
        self.write_buf(id, t_ns)
    }

    /// Ends the last chunk, writes the summary section and footer, and closes the file.
    pub(super) fn finish(mut self) -> Result<(), RecordError> {
        self.mcap.finish().map_err(|e| mcap_err(&self.path, e))?;
        self.mcap.into_inner().finish()?;
        Ok(())
    }
}
