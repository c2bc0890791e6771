//! [`McapRecorder`]: the [`Recorder`] that writes a run to an MCAP file. On the simulation's
//! thread it only copies each [`Frame`] (and each note and metadata record) into a bounded
//! queue; one writer thread ([`LogWriter`]) builds, encodes, compresses and writes every
//! message (see the module doc of [`crate::mcap_log`] for the topics and the chunk policy).
//!
//! Errors of the writer thread (a full disk, an unwritable file) end that thread; the next
//! [`Recorder::record`], [`Recorder::note`], [`McapRecorder::add_metadata`] or
//! [`Recorder::finish`] returns the error with its cause and the path. [`Recorder::finish`]
//! joins the thread; dropping an unfinished recorder finishes the file too.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, SyncSender};
use std::thread::JoinHandle;

use super::options::McapOptions;
use super::writer::LogWriter;
use crate::record::{Frame, JsonChannel, NoteLevel, RecordError, Recorder, RunInfo};

/// What the simulation thread sends the writer thread.
enum Command {
    Begin(Box<RunInfo>),
    Frame(Box<Frame>),
    Note(f64, NoteLevel, String),
    Json(f64, JsonChannel, String),
    Metadata(String, BTreeMap<String, String>),
}

/// Writes a run to an MCAP file on a writer thread (see the module doc).
///
/// The file is created by [`McapRecorder::create`], so a path that cannot be written fails
/// before any simulation starts.
pub struct McapRecorder {
    path: PathBuf,
    queue: Option<SyncSender<Command>>,
    thread: Option<JoinHandle<Result<(), RecordError>>>,
    /// The writer thread's error, once returned (later calls repeat its message).
    failed: Option<String>,
    begun: bool,
    frames: u64,
}

impl std::fmt::Debug for McapRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapRecorder")
            .field("path", &self.path)
            .field("frames", &self.frames)
            .field("finished", &self.is_finished())
            .finish_non_exhaustive()
    }
}

/// The writer thread: commands until the queue closes, then the end of the file. Returns at
/// the first error (which closes the queue, so the next send fails and collects it).
fn writer_thread(
    mut w: LogWriter,
    queue: std::sync::mpsc::Receiver<Command>,
) -> Result<(), RecordError> {
    for cmd in queue {
        match cmd {
            Command::Begin(info) => w.begin(*info)?,
            Command::Frame(f) => w.record(&f)?,
            Command::Note(t, level, msg) => w.note(t, level, &msg)?,
            Command::Json(t, channel, msg) => w.json(t, &channel, &msg)?,
            Command::Metadata(name, entries) => w.metadata(&name, entries)?,
        }
    }
    w.finish()
}

impl McapRecorder {
    /// Creates (truncates) the file at `path`, writes the MCAP header and starts the writer
    /// thread.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, RecordError> {
        Self::with_options(path, McapOptions::default())
    }

    /// As [`McapRecorder::create`], with options.
    pub fn with_options(path: impl AsRef<Path>, options: McapOptions) -> Result<Self, RecordError> {
        let path = path.as_ref().to_path_buf();
        let (tx, rx) = sync_channel(options.queue_depth.max(1));
        let writer = LogWriter::create(&path, options)?;
        let thread = std::thread::Builder::new()
            .name("smqt-mcap".into())
            .spawn(move || writer_thread(writer, rx))
            .map_err(|e| {
                RecordError::Io(std::io::Error::new(
                    e.kind(),
                    format!("cannot start the log writer thread: {e}"),
                ))
            })?;
        Ok(Self {
            path,
            queue: Some(tx),
            thread: Some(thread),
            failed: None,
            begun: false,
            frames: 0,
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

    /// True once the file was finished (or its writer failed).
    pub fn is_finished(&self) -> bool {
        self.queue.is_none()
    }

    /// Writes a metadata record (e.g. a summary). Allowed until [`Recorder::finish`].
    pub fn add_metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        self.send(Command::Metadata(name.to_owned(), entries))
    }

    /// Joins the writer thread (the queue must be closed) and returns its result.
    fn join(&mut self) -> Result<(), RecordError> {
        self.queue = None;
        let Some(thread) = self.thread.take() else {
            return Ok(());
        };
        let result = thread.join().unwrap_or_else(|_| {
            Err(RecordError::State(format!(
                "the writer thread of {} panicked",
                self.path.display()
            )))
        });
        if let Err(e) = &result {
            self.failed = Some(e.to_string());
        }
        result
    }

    fn send(&mut self, cmd: Command) -> Result<(), RecordError> {
        if let Some(msg) = &self.failed {
            return Err(RecordError::State(format!(
                "the log writer failed earlier: {msg}"
            )));
        }
        let Some(queue) = &self.queue else {
            return Err(RecordError::State(format!(
                "the MCAP file {} is already finished",
                self.path.display()
            )));
        };
        if queue.send(cmd).is_ok() {
            return Ok(());
        }
        // the writer thread ended early: its error
        self.join()?;
        Err(RecordError::State(format!(
            "the writer thread of {} stopped",
            self.path.display()
        )))
    }
}

impl Recorder for McapRecorder {
    fn begin(&mut self, info: &RunInfo) -> Result<(), RecordError> {
        if self.begun {
            return Err(RecordError::State("begin called twice".into()));
        }
        self.begun = true;
        self.send(Command::Begin(Box::new(info.clone())))
    }

    /// Queues a copy of the frame (see the module doc of [`crate::mcap_log`] for its messages).
    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        if self.queue.is_none() && self.failed.is_none() {
            return Err(RecordError::State("record after finish".into()));
        }
        self.send(Command::Frame(Box::new(frame.clone())))?;
        self.frames += 1;
        Ok(())
    }

    fn note(&mut self, t: f64, level: NoteLevel, message: &str) -> Result<(), RecordError> {
        self.send(Command::Note(t, level, message.to_owned()))
    }

    fn json(&mut self, t: f64, channel: &JsonChannel, json: &str) -> Result<(), RecordError> {
        self.send(Command::Json(t, *channel, json.to_owned()))
    }

    /// Closes the queue and joins the writer thread, which ends the last chunk and writes the
    /// summary section and footer.
    fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        self.add_metadata(name, entries)
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        if self.queue.is_none() {
            return match &self.failed {
                Some(msg) => Err(RecordError::State(format!(
                    "the log writer failed earlier: {msg}"
                ))),
                None => Err(RecordError::State("finish called twice".into())),
            };
        }
        self.join()
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        // fallback: a recorder dropped without `finish` (early return, panic) still leaves a
        // complete, readable file
        let _ = self.join();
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

    /// Frame `k` of a 100-Hz run (deterministic, solve time included). Its physical values are
    /// f32 numbers (`r`: the precision of the log's telemetry), so a frame read back equals it.
    pub(in crate::mcap_log) fn frame(k: u64) -> Frame {
        let t = k as f64 * 0.01;
        let r = |x: f64| f64::from(x as f32);
        Frame {
            t,
            tick: k,
            tip_position_world: [r(t), 0.0, -1.0],
            tip_ref_position_world: [r(t + 0.01), 0.0, -1.0],
            tip_error_world: [r(-0.01), 0.0, 0.0],
            tool: crate::record::ToolFrame {
                attitude: [1.0, 0.0, 0.0, 0.0],
                ..Default::default()
            },
            ref_attitude: [1.0, 0.0, 0.0, 0.0],
            solve_time_ns: 1000 + k,
            lyapunov: r(1.0 / (1.0 + t)),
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

    /// Issue #22: the robust layer's frame goes on `/telemetry/robust` and comes back with the
    /// frame; a run without the layer has no such channel, and its log holds no trace of the
    /// robust schema (its bytes are those of a log written before the channel existed).
    #[test]
    fn the_robust_layer_has_its_own_channel_and_only_when_present() {
        let dir = temp_dir("robust-");
        let r = |x: f64| f64::from(x as f32);
        let robust = |k: u64| crate::record::RobustFrame {
            horizon: r(0.025),
            predicted: crate::record::ToolFrame {
                position_world: [r(0.1 * k as f64), 0.0, -1.5],
                attitude: [1.0, 0.0, 0.0, 0.0],
                ..Default::default()
            },
            predicted_tip_world: [r(0.1 * k as f64), 0.0, r(-1.2)],
            estimate_force_world: [r(0.3), r(-1.0 / (1.0 + k as f64)), 4.5],
            estimate_torque_tool: [0.0, r(0.01), 0.0],
            compensated_force_world: [r(0.3), 0.0, 4.5],
            compensated_torque_tool: [0.0, r(0.01), 0.0],
            unactuated_moment: r(-0.02),
        };
        let with = dir.join("with.mcap");
        let mut rec = McapRecorder::with_options(&with, McapOptions::default()).unwrap();
        rec.begin(&info()).unwrap();
        let frames: Vec<Frame> = (0..50)
            .map(|k| Frame {
                robust: Some(robust(k)),
                ..frame(k)
            })
            .collect();
        for f in &frames {
            rec.record(f).unwrap();
        }
        rec.finish().unwrap();
        let log = read_log(&with).unwrap();
        assert_eq!(log.frames, frames);
        assert_eq!(log.message_counts["/telemetry/robust"], 50);
        assert_eq!(log.schemas["/telemetry/robust"], "smqt.telemetry.Robust");

        let without = dir.join("without.mcap");
        let (mut rec, frames) = recording(&without, McapOptions::default(), 50);
        rec.finish().unwrap();
        let log = read_log(&without).unwrap();
        assert_eq!(log.frames, frames);
        assert!(!log.message_counts.contains_key("/telemetry/robust"));
        let bytes = std::fs::read(&without).unwrap();
        assert!(!bytes.windows(6).any(|w| w == b"Robust"));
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
