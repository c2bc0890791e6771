//! Reading a log back: [`read_log`] rebuilds the [`Frame`]s from the `/telemetry/*` topics, the
//! notes from `/smqt/notes`, and returns the metadata, per-topic counts and schemas.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use foxglove::messages as fg;
use serde_json::{Map, Value};

use super::telemetry::null_to_nan;
use super::METADATA_NAME;
use crate::record::{Frame, Note, NoteLevel, RunInfo};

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

/// Reads a log written by [`McapRecorder`](super::McapRecorder) back into frames, notes and
/// metadata.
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
            if let Some(note) = note(msg.log_time, &msg.data) {
                out.notes.push(note);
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
            compression_threads: 0,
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
        // bytes that are not MCAP at all read as a truncated log holding nothing (as before the
        // split; the CLI's `summary` then reports no frames)
        let junk = read_log_bytes(b"PK\x03\x04 not an MCAP file").unwrap();
        assert!(junk.truncated && junk.frames.is_empty() && junk.info.is_none());
        std::fs::remove_dir_all(&dir).ok();
    }
}
