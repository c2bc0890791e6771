//! [`recover`]: a finished log (summary section, chunk and message indexes, statistics) from
//! whatever a killed run left — its complete chunks, or the messages that can be read — with the
//! run's metrics recomputed from the frames (the `smqt.recovered` metadata record).
//!
//! Every message is copied as it is (topic, schema, log and publish time, sequence, payload),
//! every metadata record too; nothing is re-encoded. The output is written like a live log
//! (whole chunks, a footer after each: see [`super::sink`]), so a recover that is itself killed
//! leaves a readable file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::options::McapOptions;
use super::reader::{read_whole_parts, LogContents, ReadError};
use super::sink::CommitFile;
use super::verify::{self, ChannelInfo, Integrity, Item};
use super::writer::{mcap_err, write_options};
use crate::metrics::MetricsAccumulator;
use crate::record::RecordError;

/// Name of the metadata record [`recover`] adds.
pub const RECOVERED_METADATA: &str = "smqt.recovered";

/// What [`recover`] found and wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct RecoverReport {
    /// The input already had its summary section (it was a finished log).
    pub input_was_finished: bool,
    /// Messages copied.
    pub messages: u64,
    /// Complete frames read back (the recomputed metrics use these).
    pub frames: usize,
    /// Simulation time of the last complete frame (s); `None` without frames.
    pub last_frame_time: Option<f64>,
    /// Metadata records copied (the `smqt.recovered` record not counted).
    pub metadata_records: usize,
    /// Bytes of the input.
    pub input_bytes: u64,
    /// Bytes of the output.
    pub output_bytes: u64,
    /// What the checks of the input found: the chunks dropped (damaged: their messages are not
    /// copied) and the other damage. Also in the copy's `smqt.recovered` record
    /// (`input_was_whole`, `messages_lost`, `dropped_chunks` as JSON, `damage`).
    pub integrity: Integrity,
}

/// Why [`recover`] failed.
#[derive(Debug, thiserror::Error)]
pub enum RecoverError {
    /// The input is not an smqt log (or cannot be read).
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The output could not be written.
    #[error(
        "cannot write the recovered log {}: {source}",
        crate::show_path::show(path)
    )]
    Write {
        /// the output
        path: PathBuf,
        /// the cause
        source: RecordError,
    },
    /// The output path is the input.
    #[error(
        "the recovered log must go to another file than its input {}",
        crate::show_path::show(path)
    )]
    SamePath {
        /// the input
        path: PathBuf,
    },
}

/// Reads `input` (a log, finished or cut short), writes a finished copy to `output` and returns
/// what was recovered; the copy gets an `smqt.recovered` metadata record holding the
/// [`Metrics`](crate::metrics::Metrics) of its frames as JSON (`metrics`), and `frames`,
/// `last_frame_time`, `input_was_finished`.
///
/// `extra` adds metadata records computed from what was read (the CLI adds its run summary,
/// `smqt.summary`, when the input had none or was damaged); they replace the input's records
/// of the same name.
///
/// A damaged input (see [`super::verify`]) is recovered too: only what passes every check is
/// copied — the messages of the whole chunks and the metadata records that parse — and the
/// report and the `smqt.recovered` record say what was dropped. Nothing damaged is given a
/// fresh CRC.
pub fn recover_with(
    input: &Path,
    output: &Path,
    extra: impl FnOnce(&LogContents) -> Vec<(String, BTreeMap<String, String>)>,
) -> Result<RecoverReport, RecoverError> {
    if let (Ok(a), Ok(b)) = (input.canonicalize(), output.canonicalize()) {
        if a == b {
            return Err(RecoverError::SamePath {
                path: input.to_path_buf(),
            });
        }
    }
    let bytes = crate::input_file::read_bytes_if(input, crate::input_file::Kind::Log, mcap::MAGIC)
        .map_err(ReadError::from)?;
    let contents = read_whole_parts(&bytes).map_err(|e| e.at(input))?;
    let werr = |source: RecordError| RecoverError::Write {
        path: output.to_path_buf(),
        source,
    };
    let options = McapOptions::default();
    let file = CommitFile::create(output).map_err(|e| werr(e.into()))?;
    let mut w = write_options(&options)
        .create(file)
        .map_err(|e| werr(mcap_err(output, e)))?;

    // the messages of the whole chunks, in file order, on channels (and schemas) added as they
    // first appear
    let mut channels: BTreeMap<u16, u16> = BTreeMap::new();
    let mut messages = 0u64;
    let mut chunk_bytes = 0u64;
    let mut failed: Option<RecordError> = None;
    let mut copy = |channel: &ChannelInfo,
                    header: mcap::records::MessageHeader,
                    data: &[u8]|
     -> Result<(), RecordError> {
        let id = match channels.get(&channel.id) {
            Some(id) => *id,
            None => {
                let sid = match &channel.schema {
                    Some(s) => w
                        .add_schema(&s.name, &s.encoding, &s.data)
                        .map_err(|e| mcap_err(output, e))?,
                    None => 0,
                };
                let id = w
                    .add_channel(
                        sid,
                        &channel.topic,
                        &channel.message_encoding,
                        &channel.metadata,
                    )
                    .map_err(|e| mcap_err(output, e))?;
                channels.insert(channel.id, id);
                id
            }
        };
        let header = mcap::records::MessageHeader {
            channel_id: id,
            ..header
        };
        w.write_to_known_channel(&header, data)
            .map_err(|e| mcap_err(output, e))?;
        messages += 1;
        chunk_bytes += data.len() as u64 + 31;
        if chunk_bytes >= options.chunk_size {
            chunk_bytes = 0;
            w.flush().map_err(|e| mcap_err(output, e))?;
        }
        Ok(())
    };
    verify::walk(&bytes, &mut |item| {
        if let (
            None,
            Item::Message {
                channel,
                header,
                data,
            },
        ) = (&failed, item)
        {
            failed = copy(&channel, header, data).err();
        }
    });
    if let Some(e) = failed {
        return Err(werr(e));
    }

    let mut acc = MetricsAccumulator::new(f64::NEG_INFINITY);
    for f in &contents.frames {
        acc.push(f);
    }
    let metrics = acc.finish();
    let mut records: Vec<(String, BTreeMap<String, String>)> = contents
        .metadata
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    let copied = records.len();
    if !contents.metadata.contains_key(super::METADATA_NAME) {
        // lost with a damaged part of the input: the copy says so (and stays an smqt log)
        records.push((
            super::METADATA_NAME.to_owned(),
            BTreeMap::from([
                ("version".to_owned(), super::SMQT_VERSION.to_owned()),
                (
                    "lost".to_owned(),
                    "the input's `smqt` record (scenario, run info) was in a damaged part"
                        .to_owned(),
                ),
            ]),
        ));
    }
    for (name, entries) in extra(&contents) {
        match records.iter_mut().find(|(n, _)| *n == name) {
            Some(r) => r.1 = entries,
            None => records.push((name, entries)),
        }
    }
    let last_frame_time = contents.frames.last().map(|f| f.t);
    let mut rec = BTreeMap::new();
    rec.insert(
        "metrics".to_owned(),
        serde_json::to_string(&metrics).map_err(|e| werr(RecordError::Encode(e.to_string())))?,
    );
    rec.insert("frames".to_owned(), contents.frames.len().to_string());
    rec.insert(
        "last_frame_time".to_owned(),
        last_frame_time.map_or("none".to_owned(), |t| t.to_string()),
    );
    rec.insert(
        "input_was_finished".to_owned(),
        (!contents.truncated).to_string(),
    );
    let integrity = &contents.integrity;
    rec.insert(
        "input_was_whole".to_owned(),
        integrity.is_whole().to_string(),
    );
    rec.insert(
        "messages_lost".to_owned(),
        integrity.messages_lost().to_string(),
    );
    rec.insert(
        "dropped_chunks".to_owned(),
        serde_json::Value::Array(
            integrity
                .damaged
                .iter()
                .map(|d| {
                    serde_json::json!({
                        "chunk": d.index,
                        "offset": d.offset,
                        "messages": d.messages,
                        "t_start": d.time_ns.map(|t| t.0 as f64 * 1e-9),
                        "t_end": d.time_ns.map(|t| t.1 as f64 * 1e-9),
                        "why": d.why,
                    })
                })
                .collect(),
        )
        .to_string(),
    );
    rec.insert("damage".to_owned(), integrity.describe().join("\n"));
    records.push((RECOVERED_METADATA.to_owned(), rec));
    for (name, metadata) in records {
        w.write_metadata(&mcap::records::Metadata { name, metadata })
            .map_err(|e| werr(mcap_err(output, e)))?;
    }
    w.finish().map_err(|e| werr(mcap_err(output, e)))?;
    let output_bytes = w.into_inner().finish().map_err(|e| werr(e.into()))?;
    Ok(RecoverReport {
        input_was_finished: !contents.truncated,
        messages,
        frames: contents.frames.len(),
        last_frame_time,
        metadata_records: copied,
        input_bytes: bytes.len() as u64,
        output_bytes,
        integrity: contents.integrity,
    })
}

/// [`recover_with`] without extra metadata.
pub fn recover(input: &Path, output: &Path) -> Result<RecoverReport, RecoverError> {
    recover_with(input, output, |_| Vec::new())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_log::read_log;
    use crate::mcap_log::recorder::tests::{recording, temp_dir};
    use crate::record::Recorder;

    /// A log cut at several places: the recovered copy is finished, holds every frame of the
    /// complete chunks unchanged, and its metrics are those of these frames.
    #[test]
    fn recover_finishes_a_cut_log() {
        let dir = temp_dir("recover-");
        let path = dir.join("whole.mcap");
        let options = McapOptions {
            chunk_size: 8 << 10,
            ..Default::default()
        };
        let (mut r, frames) = recording(&path, options, 300);
        r.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        for cut in [bytes.len() / 3, bytes.len() / 2, bytes.len() - 100] {
            let input = dir.join(format!("cut{cut}.mcap"));
            std::fs::write(&input, &bytes[..cut]).unwrap();
            let before = read_log(&input).unwrap();
            assert!(before.truncated);
            let out = dir.join(format!("rec{cut}.mcap"));
            let report = recover(&input, &out).unwrap();
            assert!(!report.input_was_finished);
            assert_eq!(report.frames, before.frames.len());
            let after = read_log(&out).unwrap();
            assert!(!after.truncated);
            assert_eq!(after.frames, before.frames);
            for f in &after.frames {
                assert_eq!(f, &frames[f.tick as usize]);
            }
            assert_eq!(after.message_counts, before.message_counts);
            let m: crate::metrics::Metrics =
                serde_json::from_str(&after.metadata[RECOVERED_METADATA]["metrics"]).unwrap();
            assert_eq!(
                m,
                crate::metrics::Metrics::from_frames(&before.frames, f64::NEG_INFINITY)
            );
            assert_eq!(after.info, before.info);
        }
        assert!(matches!(
            recover(&path, &path),
            Err(RecoverError::SamePath { .. })
        ));
        let toml = dir.join("x.toml");
        std::fs::write(&toml, "a = 1\n").unwrap();
        assert!(matches!(
            recover(&toml, &dir.join("y.mcap")),
            Err(RecoverError::Read(ReadError::NotMcap { .. }))
        ));
        std::fs::remove_dir_all(&dir).ok();
    }
}
