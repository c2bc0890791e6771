//! Reading a log's records with every check the MCAP format offers, and an account of what does
//! not pass: [`walk`] hands the caller the records that are whole (every record of a chunk whose
//! CRC matches, every top-level metadata record that parses) and returns an [`Integrity`] saying
//! exactly what was left out and why.
//!
//! The checks (MCAP specification, mcap.dev/spec; a stored CRC of 0 means "not computed" and is
//! not checked):
//! - **chunks**: the records decompress to the chunk's `uncompressed_size` and their CRC-32 is
//!   its `uncompressed_crc`; every record inside parses; the log times of its messages are the
//!   chunk header's start and end; its message index records (which follow it) count as many
//!   messages as it holds. A chunk failing any of these is *damaged*: none of its messages is
//!   read (a bit flip may have changed a value without breaking the encoding), and the account
//!   says how many messages it held (from its message indexes, which lie outside it) and the
//!   time range they span;
//! - **data section**: the CRC-32 of every byte from the start of the file to the `DataEnd`
//!   record is the one that record holds (a killed run's file has no `DataEnd`);
//! - **summary section**: the CRC-32 of the summary section and the footer up to its CRC field
//!   is the footer's `summary_crc`;
//! - **structure**: the records tile the data section exactly. A record length that runs past
//!   the end of a file which ends in the closing magic, or an unknown opcode, is damage (a file
//!   cut short by a kill ends *inside* a record: that is a cut, not damage). After such a break
//!   the walk resumes at the next chunk the summary section's chunk index knows, when the
//!   summary section passes its own CRC.
//!
//! Channels and schemas are taken from the whole chunks, and from the summary section when it
//! passes its CRC, so a chunk's damage does not take the channels it defined with it.
//!
//! Everything here is bounded by the input: lengths are checked against what holds them
//! ([`super::guard`]) before the `mcap` crate parses a record body, and a chunk decompresses to
//! at most [`MAX_CHUNK_BYTES`](super::guard::MAX_CHUNK_BYTES).

use std::collections::BTreeMap;
use std::sync::Arc;

use mcap::records::{op, Record};

use records::{
    chunk_fields, chunk_records, parse, records, summary_index, u32_at, u64_at, Channels,
    SummaryIndex, FOOTER_LEN, MAGIC_LEN,
};

mod records;

/// A CRC stored in the file, checked.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Crc {
    /// The file has no record holding this CRC (a killed run's file: no `DataEnd`, no summary).
    #[default]
    Absent,
    /// Stored as 0: the writer did not compute it.
    NotComputed,
    /// Stored and equal to the computed one.
    Matches,
    /// Stored and different from the computed one.
    Mismatch {
        /// the stored CRC
        stored: u32,
        /// the CRC of the bytes
        computed: u32,
    },
}

/// A chunk (or a record in a chunk's place) left out of what is read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DamagedChunk {
    /// Its number among the data section's chunks, from 0 in file order.
    pub index: usize,
    /// Byte offset of its record in the file.
    pub offset: u64,
    /// Messages it held, by its message index records (`None` when they are missing or
    /// damaged too).
    pub messages: Option<u64>,
    /// Log time of its first and last message (ns), from its message indexes where they read,
    /// else from its header (which may itself be damaged).
    pub time_ns: Option<(u64, u64)>,
    /// What is wrong with it.
    pub why: String,
}

/// What [`walk`] found: what is whole and what is not.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Integrity {
    /// Chunks in the data section (whole and damaged).
    pub chunks: usize,
    /// Chunks whose messages were left out, in file order.
    pub damaged: Vec<DamagedChunk>,
    /// Whole chunks whose header or message indexes disagree with their (CRC-checked) records:
    /// the messages are read, but the file is damaged there. Offset and what disagrees.
    pub damaged_headers: Vec<(u64, String)>,
    /// Top-level records (metadata, ...) that do not parse, or regions that could not be read
    /// (after a broken record length): offset and what.
    pub damaged_records: Vec<(u64, String)>,
    /// Metadata records lost in an unreadable region, by name (from the summary's metadata
    /// index).
    pub lost_metadata: Vec<String>,
    /// Messages on channels no whole chunk and no whole summary defines: they cannot be read.
    pub orphan_messages: u64,
    /// The data section's CRC (`DataEnd`).
    pub data_crc: Crc,
    /// The summary section's CRC (footer).
    pub summary_crc: Crc,
    /// Messages read (from whole chunks).
    pub messages_read: u64,
    /// Messages the summary's statistics say the file holds, when the summary passes its CRC.
    pub messages_stated: Option<u64>,
}

impl Integrity {
    /// True when every check passed: nothing was left out and no CRC differs.
    pub fn is_whole(&self) -> bool {
        self.damaged.is_empty()
            && self.damaged_headers.is_empty()
            && self.damaged_records.is_empty()
            && self.lost_metadata.is_empty()
            && self.orphan_messages == 0
            && !matches!(self.data_crc, Crc::Mismatch { .. })
            && !matches!(self.summary_crc, Crc::Mismatch { .. })
    }

    /// Messages known to be lost: those of the damaged chunks and the orphans, or, when the
    /// summary's statistics are trusted and say more, their count minus those read.
    pub fn messages_lost(&self) -> u64 {
        let counted =
            self.damaged.iter().filter_map(|d| d.messages).sum::<u64>() + self.orphan_messages;
        match self.messages_stated {
            Some(n) => counted.max(n.saturating_sub(self.messages_read)),
            None => counted,
        }
    }

    /// One line per finding, for a person: which chunks, how many messages, which times.
    pub fn describe(&self) -> Vec<String> {
        let mut out = Vec::new();
        for d in &self.damaged {
            let msgs = d
                .messages
                .map_or("an unknown number of messages".to_owned(), |n| {
                    format!("{n} messages")
                });
            let span = d.time_ns.map_or(String::new(), |(a, b)| {
                format!(", t = {:.3} .. {:.3} s", a as f64 * 1e-9, b as f64 * 1e-9)
            });
            out.push(format!(
                "chunk {} of {} (byte {}; {msgs}{span}): {}",
                d.index + 1,
                self.chunks,
                d.offset,
                d.why
            ));
        }
        for (at, what) in &self.damaged_headers {
            out.push(format!(
                "chunk at byte {at}: {what} (its records pass their CRC and are kept)"
            ));
        }
        for (at, what) in &self.damaged_records {
            out.push(format!("byte {at}: {what}"));
        }
        for name in &self.lost_metadata {
            out.push(format!(
                "metadata record `{name}` lost (in the unreadable region)"
            ));
        }
        if self.orphan_messages > 0 {
            out.push(format!(
                "{} messages on channels defined only in damaged chunks cannot be read",
                self.orphan_messages
            ));
        }
        if let Crc::Mismatch { stored, computed } = self.data_crc {
            out.push(format!(
                "the data section's CRC does not match (stored {stored:#010x}, computed {computed:#010x}): a byte of it is damaged"
            ));
        }
        if let Crc::Mismatch { stored, computed } = self.summary_crc {
            out.push(format!(
                "the summary section's CRC does not match (stored {stored:#010x}, computed {computed:#010x}): its indexes and statistics are not used"
            ));
        }
        if let Some(n) = self.messages_stated {
            if n > self.messages_read && !self.is_whole() {
                out.push(format!(
                    "{} of the {n} messages the summary counts were not read",
                    n - self.messages_read
                ));
            }
        }
        out
    }
}

/// A schema, from a whole chunk or a whole summary.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SchemaInfo {
    /// schema name
    pub name: String,
    /// schema encoding
    pub encoding: String,
    /// schema data
    pub data: Vec<u8>,
}

/// A channel, from a whole chunk or a whole summary.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChannelInfo {
    /// channel id in the file
    pub id: u16,
    /// topic
    pub topic: String,
    /// message encoding
    pub message_encoding: String,
    /// channel metadata
    pub metadata: BTreeMap<String, String>,
    /// its schema (`None` for schema id 0, or one not defined anywhere whole)
    pub schema: Option<Arc<SchemaInfo>>,
}

/// A whole record handed to [`walk`]'s visitor.
pub enum Item<'a> {
    /// A metadata record.
    Metadata(mcap::records::Metadata),
    /// A message with its channel.
    Message {
        /// its channel
        channel: Arc<ChannelInfo>,
        /// its header (ids, sequence, times)
        header: mcap::records::MessageHeader,
        /// its payload
        data: &'a [u8],
    },
}

/// How the walk of a file ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ending {
    /// The file has a footer pointing at a summary section (a finished log).
    Finished,
    /// The file ends in a provisional footer (no summary) or is cut inside a record: what a
    /// killed run leaves.
    Unfinished,
}

/// The chunk being accounted for: its message indexes follow it.
struct OpenChunk {
    offset: u64,
    /// `Some(why)` when damaged
    damage: Option<String>,
    header_time: (u64, u64),
    /// messages read from it (whole) and their time span
    read: u64,
    read_time: Option<(u64, u64)>,
    /// from its message index records
    indexed: u64,
    index_time: Option<(u64, u64)>,
    index_damaged: bool,
    /// a record of unknown opcode: a chunk only if message indexes follow it
    unknown: bool,
}

impl OpenChunk {
    fn new(offset: usize, header_time: (u64, u64)) -> Self {
        OpenChunk {
            offset: offset as u64,
            damage: None,
            header_time,
            read: 0,
            read_time: None,
            indexed: 0,
            index_time: None,
            index_damaged: false,
            unknown: false,
        }
    }
}

fn widen(span: &mut Option<(u64, u64)>, t: u64) {
    *span = Some(match *span {
        None => (t, t),
        Some((a, b)) => (a.min(t), b.max(t)),
    });
}

/// Walks every record of `bytes` (a whole file, starting with the MCAP magic), calls `visit`
/// on each whole metadata record and message, in file order, and returns what is whole and
/// how the file ends. The caller checks the magic first.
pub fn walk(bytes: &[u8], visit: &mut dyn FnMut(Item<'_>)) -> (Integrity, Ending) {
    let mut out = Integrity::default();
    let n = bytes.len();
    // the footer: a finished log ends in footer + magic with a summary start
    let ends_in_footer = n >= MAGIC_LEN + FOOTER_LEN + MAGIC_LEN
        && bytes.ends_with(mcap::MAGIC)
        && bytes.get(n - MAGIC_LEN - FOOTER_LEN) == Some(&op::FOOTER)
        && u64_at(bytes, n - MAGIC_LEN - FOOTER_LEN + 1) == Some(20);
    let footer_at = n.saturating_sub(MAGIC_LEN + FOOTER_LEN);
    let summary_start = if ends_in_footer {
        u64_at(bytes, footer_at + 9).unwrap_or(0)
    } else {
        0
    };
    let finished = summary_start != 0 && (summary_start as usize) < footer_at;
    let mut summary = None;
    if finished {
        let start = summary_start as usize;
        let stored = u32_at(bytes, footer_at + 25).unwrap_or(0);
        let computed = crc32fast::hash(&bytes[start..footer_at + 25]);
        out.summary_crc = if stored == 0 {
            Crc::NotComputed
        } else if stored == computed {
            Crc::Matches
        } else {
            Crc::Mismatch { stored, computed }
        };
        if !matches!(out.summary_crc, Crc::Mismatch { .. }) {
            summary = summary_index(bytes, start, footer_at);
            if summary.is_none() {
                out.damaged_records.push((
                    summary_start,
                    "the summary section does not parse".to_owned(),
                ));
            }
        }
    }
    let mut channels = Channels::default();
    if let Some(s) = &summary {
        channels.schemas = s.schemas.clone();
        for c in &s.channels {
            channels.channel(c.clone());
        }
        out.messages_stated = s.messages;
    }
    // the data section: up to the summary, or the provisional footer, or the end (a cut file)
    let limit = if finished {
        summary_start as usize
    } else if ends_in_footer {
        footer_at
    } else {
        n
    };
    let cut_is_normal = !ends_in_footer;
    let mut at = MAGIC_LEN;
    let mut open: Option<OpenChunk> = None;
    let empty_chunks: Vec<u64> = summary
        .as_ref()
        .map(|s| s.empty_chunks.clone())
        .unwrap_or_default();
    // `whole_index`: the chunk's message indexes were read to the next record (a file cut
    // after a chunk may end inside them)
    let close_with = |open: &mut Option<OpenChunk>, out: &mut Integrity, whole_index: bool| {
        let Some(c) = open.take() else { return };
        if c.unknown && c.indexed == 0 && !c.index_damaged {
            out.damaged_records
                .push((c.offset, c.damage.unwrap_or_default()));
            return;
        }
        let index = out.chunks;
        out.chunks += 1;
        match c.damage {
            Some(why) => out.damaged.push(DamagedChunk {
                index,
                offset: c.offset,
                // no message index after it: it held none if the summary's index says so
                messages: if c.index_damaged {
                    None
                } else if c.indexed > 0 || empty_chunks.contains(&c.offset) {
                    Some(c.indexed)
                } else {
                    None
                },
                time_ns: c.index_time.or(Some(c.header_time)),
                why,
            }),
            None => {
                if let Some((a, b)) = c.read_time {
                    if (a, b) != c.header_time {
                        out.damaged_headers.push((
                            c.offset,
                            format!(
                                "its header's time range {} .. {} ns differs from its messages' {a} .. {b} ns",
                                c.header_time.0, c.header_time.1
                            ),
                        ));
                    }
                }
                if whole_index && (c.index_damaged || (c.indexed != 0 && c.indexed != c.read)) {
                    out.damaged_headers.push((
                        c.offset,
                        format!(
                            "its message indexes count {} messages, it holds {}",
                            c.indexed, c.read
                        ),
                    ));
                }
            }
        }
    };
    let close = |open: &mut Option<OpenChunk>, out: &mut Integrity| close_with(open, out, true);
    let mut cut = false;
    while at < limit {
        let region = &bytes[at..limit];
        let (opcode, len) = match (region.first(), u64_at(region, 1)) {
            (Some(&o), Some(l)) => (o, l),
            _ => {
                if !cut_is_normal {
                    out.damaged_records
                        .push((at as u64, "a record is cut short".to_owned()));
                }
                cut = true;
                break;
            }
        };
        let end = usize::try_from(len)
            .ok()
            .and_then(|l| (at + 9).checked_add(l))
            .filter(|&e| e <= limit);
        let Some(end) = end else {
            if cut_is_normal {
                // a killed run's cut last record: not damage, what the kill cost
                cut = true;
                break;
            }
            close(&mut open, &mut out);
            at = resync(at, limit, len, summary.as_ref(), &mut out);
            continue;
        };
        let body = &bytes[at + 9..end];
        match opcode {
            op::CHUNK => {
                close(&mut open, &mut out);
                let mut c = OpenChunk::new(
                    at,
                    (u64_at(body, 0).unwrap_or(0), u64_at(body, 8).unwrap_or(0)),
                );
                match chunk_fields(body).and_then(|f| chunk_records(&f)) {
                    Err(why) => c.damage = Some(why),
                    Ok(data) => match inner(&data) {
                        Err(why) => c.damage = Some(why),
                        Ok(recs) => {
                            for r in recs {
                                match r {
                                    Record::Schema { header, data } => channels.schema(
                                        header.id,
                                        SchemaInfo {
                                            name: header.name,
                                            encoding: header.encoding,
                                            data: data.into_owned(),
                                        },
                                    ),
                                    Record::Channel(ch) => channels.channel(ch),
                                    Record::Message { header, data } => {
                                        c.read += 1;
                                        widen(&mut c.read_time, header.log_time);
                                        match channels.channels.get(&header.channel_id) {
                                            Some(ch) => {
                                                out.messages_read += 1;
                                                visit(Item::Message {
                                                    channel: ch.clone(),
                                                    header,
                                                    data: &data,
                                                })
                                            }
                                            None => out.orphan_messages += 1,
                                        }
                                    }
                                    _ => {}
                                }
                            }
                        }
                    },
                }
                open = Some(c);
            }
            op::MESSAGE_INDEX => match (open.as_mut(), parse(opcode, body)) {
                (Some(c), Ok(Record::MessageIndex(ix))) => {
                    c.indexed += ix.records.len() as u64;
                    for e in &ix.records {
                        widen(&mut c.index_time, e.log_time);
                    }
                }
                (Some(c), _) => c.index_damaged = true,
                (None, _) => {}
            },
            op::DATA_END => {
                close(&mut open, &mut out);
                let stored = u32_at(body, 0).unwrap_or(0);
                let computed = crc32fast::hash(&bytes[..at]);
                out.data_crc = if stored == 0 {
                    Crc::NotComputed
                } else if stored == computed {
                    Crc::Matches
                } else {
                    Crc::Mismatch { stored, computed }
                };
            }
            op::HEADER | op::ATTACHMENT => {
                close(&mut open, &mut out);
                if let Err(why) = parse(opcode, body) {
                    out.damaged_records
                        .push((at as u64, format!("a record does not parse: {why}")));
                }
            }
            op::METADATA => {
                close(&mut open, &mut out);
                match parse(opcode, body) {
                    Ok(Record::Metadata(m)) => visit(Item::Metadata(m)),
                    Ok(_) | Err(_) => out
                        .damaged_records
                        .push((at as u64, "a metadata record does not parse".to_owned())),
                }
            }
            op::SCHEMA | op::CHANNEL | op::MESSAGE => {
                // outside chunks (smqt writes none there): read like a chunk's
                close(&mut open, &mut out);
                match parse(opcode, body) {
                    Ok(Record::Schema { header, data }) => channels.schema(
                        header.id,
                        SchemaInfo {
                            name: header.name,
                            encoding: header.encoding,
                            data: data.into_owned(),
                        },
                    ),
                    Ok(Record::Channel(ch)) => channels.channel(ch),
                    Ok(Record::Message { header, data }) => {
                        match channels.channels.get(&header.channel_id) {
                            Some(ch) => {
                                out.messages_read += 1;
                                visit(Item::Message {
                                    channel: ch.clone(),
                                    header,
                                    data: &data,
                                })
                            }
                            None => out.orphan_messages += 1,
                        }
                    }
                    _ => out
                        .damaged_records
                        .push((at as u64, "a record does not parse".to_owned())),
                }
            }
            op::CHUNK_INDEX
            | op::ATTACHMENT_INDEX
            | op::STATISTICS
            | op::METADATA_INDEX
            | op::SUMMARY_OFFSET => close(&mut open, &mut out),
            other => {
                // an unknown opcode in an smqt log is a damaged byte (smqt writes none); if
                // message indexes follow, it was a chunk
                close(&mut open, &mut out);
                let mut c = OpenChunk::new(at, (0, 0));
                c.unknown = true;
                c.damage = Some(if other == op::FOOTER {
                    "a footer in the middle of the data section".to_owned()
                } else {
                    format!("its opcode reads {other:#04x}, not a chunk's (0x06)")
                });
                open = Some(c);
            }
        }
        at = end;
    }
    close_with(&mut open, &mut out, !cut);
    let ending = if finished {
        Ending::Finished
    } else {
        Ending::Unfinished
    };
    (out, ending)
}

/// The records inside a chunk's decompressed bytes, each parsed.
fn inner(data: &[u8]) -> Result<Vec<Record<'_>>, String> {
    let recs =
        records(data).map_err(|at| format!("a record inside it at byte {at} runs past its end"))?;
    recs.into_iter()
        .map(|(at, opcode, body)| {
            parse(opcode, body)
                .map_err(|e| format!("a record inside it at byte {at} does not parse: {e}"))
        })
        .collect()
}

/// After a record at `at` whose length (`len`) runs past the data section: where the walk
/// resumes (the next chunk the summary's index knows, else the end), with what lies between
/// accounted for in `out`.
fn resync(
    at: usize,
    limit: usize,
    len: u64,
    summary: Option<&SummaryIndex>,
    out: &mut Integrity,
) -> usize {
    let next = summary.and_then(|s| {
        s.chunk_starts
            .iter()
            .map(|&(o, _, _)| o as usize)
            .find(|&o| o > at && o < limit)
    });
    let resume = next.unwrap_or(limit);
    out.damaged_records.push((
        at as u64,
        format!(
            "a record's length ({len} bytes) runs past the data section: bytes {at} .. {resume} cannot be read{}",
            if next.is_some() {
                " (reading resumes at the next chunk the summary's index knows)"
            } else if summary.is_some() {
                ""
            } else {
                " (no whole summary section to resume from)"
            }
        ),
    ));
    if let Some(s) = summary {
        for &(o, a, b) in &s.chunk_starts {
            if (o as usize) >= at && (o as usize) < resume {
                out.damaged.push(DamagedChunk {
                    index: out.chunks,
                    offset: o,
                    messages: None,
                    time_ns: Some((a, b)),
                    why: "it lies in the unreadable region".to_owned(),
                });
                out.chunks += 1;
            }
        }
        for (o, name) in &s.metadata {
            if (*o as usize) >= at && (*o as usize) < resume {
                out.lost_metadata.push(name.clone());
            }
        }
    }
    resume
}

#[cfg(test)]
mod tests;
