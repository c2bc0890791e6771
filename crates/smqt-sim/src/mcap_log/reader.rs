//! Reading a log back: [`read_log`] checks that the file is an MCAP file and an smqt log, then
//! rebuilds the [`Frame`]s from the `/telemetry/*` topics, the notes from `/smqt/notes`, and
//! returns the metadata, per-topic counts and schemas.
//!
//! The telemetry of this version holds physical values as `f32` (see
//! [`telemetry`](super::telemetry)): the frames read back are the run's frames with every such
//! value rounded to the nearest `f32` (relative 2⁻²⁴), `t` and the integers exact. Earlier logs
//! read as they were written: protobuf with all-`double` fields (told apart by the channel's
//! schema) exactly, and JSON telemetry with NaN/±inf written as `null` (read as `f64::MAX`).
//!
//! A log without its summary section (a killed run: see the module doc of
//! [`crate::mcap_log`]) is read up to its last complete chunk and reported as `truncated`.
//! [`read_log_bytes`] never panics on any input (a fuzz target calls it): whatever is not a log
//! is a [`ReadError`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use foxglove::messages as fg;
use serde_json::{Map, Value};

use super::telemetry::{decode_robust, FrameParts, Precision, ROBUST_TOPIC, TELEMETRY_TOPICS};
use super::verify::{self, Ending, Integrity, Item};
use super::METADATA_NAME;
use crate::record::{Frame, Note, NoteLevel, RunInfo};
use crate::show_path::show;

/// Everything [`read_log`] gets back out of a log.
#[derive(Clone, Debug, Default)]
pub struct LogContents {
    /// The run description from the `smqt` metadata record.
    pub info: Option<RunInfo>,
    /// Every metadata record, by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The frames rebuilt from the `/telemetry/*` topics, in tick order (ticks whose six
    /// messages are not all there, e.g. cut off by a kill, are left out).
    pub frames: Vec<Frame>,
    /// The notes from `/smqt/notes`.
    pub notes: Vec<Note>,
    /// Messages per topic.
    pub message_counts: BTreeMap<String, u64>,
    /// Schema name per topic.
    pub schemas: BTreeMap<String, String>,
    /// True when the file has no summary section (the writer was killed): what was read is
    /// every complete chunk.
    pub truncated: bool,
    /// What the checks found ([`super::verify`]): whole, or which chunks and records were left
    /// out. [`read_log`] refuses a log that is not whole; [`recover`](super::recover) copies
    /// the whole parts and records this.
    pub integrity: Integrity,
}

/// Why a file could not be read as an smqt log. `path` is `<bytes>` for [`read_log_bytes`].
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be read.
    #[error("cannot read {}: {source}", show(path))]
    Io {
        /// the file
        path: PathBuf,
        /// the cause
        source: std::io::Error,
    },
    /// The file does not start with the MCAP magic (empty, text, another format).
    #[error(
        "{} is not an MCAP file (it does not start with the MCAP magic bytes)",
        show(path)
    )]
    NotMcap {
        /// the file
        path: PathBuf,
    },
    /// The file could not be read whole (missing, a directory, larger than its bound, ...).
    #[error(transparent)]
    Input(#[from] crate::input_file::InputError),
    /// An MCAP file without the `smqt` metadata record (written by another tool).
    #[error(
        "{} is an MCAP file but not an smqt log: no `smqt` metadata",
        show(path)
    )]
    NotSmqt {
        /// the file
        path: PathBuf,
    },
    /// A log that fails a CRC or structure check: what is lost, chunk by chunk.
    #[error("{} is damaged: {}", show(path), damage_text(integrity))]
    Damaged {
        /// the file
        path: PathBuf,
        /// what the checks found
        integrity: Box<Integrity>,
    },
    /// An MCAP file whose structure is broken before its end.
    #[error("{} is not a readable MCAP file: {message}", show(path))]
    Format {
        /// the file
        path: PathBuf,
        /// the cause
        message: String,
    },
}

impl ReadError {
    /// The same error about `path`.
    pub(super) fn at(self, p: &Path) -> Self {
        let path = p.to_path_buf();
        match self {
            ReadError::Io { source, .. } => ReadError::Io { path, source },
            ReadError::NotMcap { .. } => ReadError::NotMcap { path },
            ReadError::NotSmqt { .. } => ReadError::NotSmqt { path },
            ReadError::Format { message, .. } => ReadError::Format { path, message },
            ReadError::Damaged { integrity, .. } => ReadError::Damaged { path, integrity },
            ReadError::Input(e) => ReadError::Input(e),
        }
    }
}

/// The damage of a log in one message: what is lost, then each finding.
fn damage_text(i: &Integrity) -> String {
    let lost = i.messages_lost();
    let mut s = if lost > 0 {
        format!(
            "{lost} messages lost in {} damaged chunk(s) of {}",
            i.damaged.len(),
            i.chunks
        )
    } else {
        format!("{} of {} chunks damaged", i.damaged.len(), i.chunks)
    };
    for line in i.describe() {
        s.push_str("\n  ");
        s.push_str(&line);
    }
    s
}

fn bytes_path() -> PathBuf {
    PathBuf::from("<bytes>")
}

/// Reads a log written by [`McapRecorder`](super::McapRecorder) back into frames, notes and
/// metadata (see the module doc).
pub fn read_log(path: impl AsRef<Path>) -> Result<LogContents, ReadError> {
    let path = path.as_ref();
    let bytes = crate::input_file::read_bytes_if(path, crate::input_file::Kind::Log, mcap::MAGIC)?;
    read_log_bytes(&bytes).map_err(|e| e.at(path))
}

/// [`read_log`] on bytes in memory. Never panics; errors name the path `<bytes>`. A log that
/// fails any check of [`super::verify`] (a chunk CRC, the data or summary section CRC, its
/// structure) is refused as [`ReadError::Damaged`], which says what is lost.
pub fn read_log_bytes(bytes: &[u8]) -> Result<LogContents, ReadError> {
    let c = read_whole_parts(bytes)?;
    if c.integrity.is_whole() {
        Ok(c)
    } else {
        Err(ReadError::Damaged {
            path: bytes_path(),
            integrity: Box::new(c.integrity),
        })
    }
}

/// What [`read_log_bytes`] reads, damaged or not: the frames, notes and metadata of the parts
/// that pass every check, and in `integrity` what was left out ([`recover`](super::recover)
/// copies these parts).
pub(super) fn read_whole_parts(bytes: &[u8]) -> Result<LogContents, ReadError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(ReadError::NotMcap { path: bytes_path() });
    }
    let mut out = LogContents::default();
    let mut parts: BTreeMap<u64, FrameParts> = BTreeMap::new();
    // per protobuf telemetry channel: f32 messages (this version) or f64 (earlier logs), from
    // its schema
    let mut precision: BTreeMap<u16, Precision> = BTreeMap::new();
    // telemetry of logs written before the protobuf channels (JSON, NaN/inf as null)
    let mut json: BTreeMap<u64, Map<String, Value>> = BTreeMap::new();
    let mut visit = |item: Item<'_>| match item {
        Item::Metadata(m) => {
            out.metadata.insert(m.name, m.metadata);
        }
        Item::Message {
            channel,
            header,
            data,
        } => {
            let topic = &channel.topic;
            *out.message_counts.entry(topic.clone()).or_insert(0) += 1;
            if let Some(s) = &channel.schema {
                if !out.schemas.contains_key(topic) {
                    out.schemas.insert(topic.clone(), s.name.clone());
                }
            }
            if let Some(k) = TELEMETRY_TOPICS.iter().position(|t| t == topic) {
                match channel.message_encoding.as_str() {
                    "protobuf" => {
                        let p = *precision.entry(channel.id).or_insert_with(|| {
                            channel
                                .schema
                                .as_ref()
                                .map_or(Precision::F32, |s| Precision::of_schema(&s.data))
                        });
                        if let Some((_, tick)) = FrameParts::decode(k, p, data) {
                            parts.entry(tick).or_default().merge(k, p, data);
                        }
                    }
                    "json" => {
                        if let Ok(Value::Object(m)) = serde_json::from_slice::<Value>(data) {
                            if let Some(tick) = m.get("tick").and_then(Value::as_u64) {
                                json.entry(tick).or_default().extend(m);
                            }
                        }
                    }
                    _ => {}
                }
            } else if topic == ROBUST_TOPIC && channel.message_encoding == "protobuf" {
                if let Some((tick, r)) = decode_robust(data) {
                    parts.entry(tick).or_default().set_robust(r);
                }
            } else if topic == "/smqt/notes" {
                if let Some(note) = note(header.log_time, data) {
                    out.notes.push(note);
                }
            }
        }
    };
    let (integrity, ending) = verify::walk(bytes, &mut visit);
    out.integrity = integrity;
    out.truncated = ending == Ending::Unfinished;
    // without its `smqt` record an MCAP file is another tool's, unless that record may have
    // been in a damaged part (then what is whole is still read, for `recover`)
    if !out.metadata.contains_key(METADATA_NAME) && out.integrity.is_whole() {
        return Err(ReadError::NotSmqt { path: bytes_path() });
    }
    out.info = out
        .metadata
        .get(METADATA_NAME)
        .and_then(|md| md.get("run_info"))
        .and_then(|j| serde_json::from_str(j).ok());
    out.frames = parts
        .into_values()
        .filter_map(FrameParts::into_frame)
        .collect();
    for (_, mut m) in json {
        null_to_max(&mut m);
        // a tick cut off mid-way in a truncated file does not deserialise: skipped
        if let Ok(f) = serde_json::from_value::<Frame>(Value::Object(m)) {
            out.frames.push(f);
        }
    }
    Ok(out)
}

/// JSON nulls (written for NaN/inf by the JSON telemetry of earlier versions) to `f64::MAX`,
/// recursively, so that `f64` fields deserialise.
fn null_to_max(m: &mut Map<String, Value>) {
    fn value(v: &mut Value) {
        match v {
            Value::Null => *v = Value::from(f64::MAX),
            Value::Array(a) => a.iter_mut().for_each(value),
            Value::Object(m) => null_to_max(m),
            _ => {}
        }
    }
    m.values_mut().for_each(value);
}

/// A `/smqt/notes` message (`foxglove.Log`, protobuf) at log time `log_time` (ns) as a [`Note`]
/// (`Fatal` reads as an error); `None` if it does not decode.
fn note(log_time: u64, data: &[u8]) -> Option<Note> {
    use prost::Message as _;
    let log = fg::Log::decode(data).ok()?;
    let level = match log.level {
        x if x == fg::log::Level::Error as i32 || x == fg::log::Level::Fatal as i32 => {
            NoteLevel::Error
        }
        x if x == fg::log::Level::Warning as i32 => NoteLevel::Warning,
        _ => NoteLevel::Info,
    };
    Some(Note {
        t: log_time as f64 * 1e-9,
        level,
        message: log.message,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_log::recorder::tests::{info, recording, temp_dir};
    use crate::mcap_log::McapOptions;
    use crate::record::Recorder;

    /// A file cut short (a killed process): every complete chunk is read back, unchanged.
    #[test]
    fn cut_short_file_reads_its_complete_chunks() {
        let dir = temp_dir("cut-");
        let path = dir.join("cut.mcap");
        let options = McapOptions {
            chunk_size: 8 << 10,
            ..Default::default()
        };
        let (mut r, frames) = recording(&path, options, 300);
        r.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let whole = read_log_bytes(&bytes).unwrap();
        assert!(!whole.truncated);
        assert_eq!(whole.frames.len(), 300);

        let cut = read_log_bytes(&bytes[..bytes.len() / 2]).unwrap();
        assert!(cut.truncated);
        assert_eq!(cut.info.as_ref(), Some(&info()));
        assert!(
            !cut.frames.is_empty() && cut.frames.len() < 300,
            "{}",
            cut.frames.len()
        );
        for f in &cut.frames {
            assert_eq!(f, &frames[f.tick as usize]);
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Empty, text, random bytes, TOML: not MCAP; an MCAP file without `smqt` metadata: not an
    /// smqt log. Each error says which.
    #[test]
    fn what_is_not_an_smqt_log_is_refused() {
        let not_mcap: [&[u8]; 5] = [
            b"",
            b"\x89MCA",
            b"PK\x03\x04 not an MCAP file",
            b"name = \"x\"\nduration = 2.0\n",
            &[0x5a; 4096],
        ];
        for bytes in not_mcap {
            let e = read_log_bytes(bytes).unwrap_err();
            assert!(matches!(e, ReadError::NotMcap { .. }), "{e}");
            assert!(e.to_string().contains("not an MCAP file"), "{e}");
        }
        // a foreign MCAP file: a message on a channel, no smqt metadata
        let mut buf = std::io::Cursor::new(Vec::new());
        let mut w = mcap::Writer::new(&mut buf).unwrap();
        let ch = w
            .add_channel(0, "/chatter", "json", &BTreeMap::new())
            .unwrap();
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 1,
            publish_time: 1,
        };
        w.write_to_known_channel(&header, b"{}").unwrap();
        w.finish().unwrap();
        drop(w);
        let e = read_log_bytes(buf.get_ref()).unwrap_err();
        assert!(matches!(e, ReadError::NotSmqt { .. }), "{e}");
        assert!(e.to_string().contains("not an smqt log"), "{e}");
        // read_log names the path
        let dir = temp_dir("refuse-");
        let path = dir.join("x.toml");
        std::fs::write(&path, "a = 1\n").unwrap();
        let e = read_log(&path).unwrap_err();
        assert!(e.to_string().contains("x.toml"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Every prefix of a small log reads without panicking: an error (too short for the
    /// metadata) or the frames of its complete chunks, each equal to the one written.
    #[test]
    fn every_prefix_reads_without_panic() {
        let dir = temp_dir("prefix-");
        let path = dir.join("p.mcap");
        let options = McapOptions {
            chunk_size: 4 << 10,
            ..Default::default()
        };
        let (mut r, frames) = recording(&path, options, 40);
        r.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let mut last = 0;
        for n in 0..=bytes.len() {
            if let Ok(c) = read_log_bytes(&bytes[..n]) {
                for f in &c.frames {
                    assert_eq!(f, &frames[f.tick as usize]);
                }
                assert!(c.frames.len() >= last || n == bytes.len());
                last = c.frames.len();
            }
        }
        assert_eq!(last, 40);
        std::fs::remove_dir_all(&dir).ok();
    }
}
