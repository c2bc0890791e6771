//! The record level of [`super::walk`]: framing, the summary section's index, the channel
//! table, a chunk's fields and its decompressed, CRC-checked records.

use std::collections::BTreeMap;
use std::sync::Arc;

use mcap::records::{op, Record};

use super::super::guard::{fields_fit, MAX_CHUNK_BYTES};
use super::{ChannelInfo, SchemaInfo};

pub(super) fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(
        b.get(at..at.checked_add(4)?)?.try_into().ok()?,
    ))
}

pub(super) fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(
        b.get(at..at.checked_add(8)?)?.try_into().ok()?,
    ))
}

/// Length of a footer record with its opcode and length, and of the closing magic.
pub(super) const FOOTER_LEN: usize = 1 + 8 + 20;
pub(super) const MAGIC_LEN: usize = 8;

/// Parses a complete record body after checking its lengths.
pub(super) fn parse(opcode: u8, body: &[u8]) -> Result<Record<'_>, String> {
    fields_fit(opcode, body)?;
    mcap::parse_record(opcode, body).map_err(|e| e.to_string())
}

/// A framed record: its offset, opcode and body.
pub(super) type Framed<'a> = (usize, u8, &'a [u8]);

/// Frames `bytes` into `(offset, opcode, body)` records; `Err(offset)` where a record runs
/// past the end.
pub(super) fn records(bytes: &[u8]) -> Result<Vec<Framed<'_>>, usize> {
    let mut out = Vec::new();
    let mut at = 0usize;
    while at < bytes.len() {
        let (Some(&opcode), Some(len)) = (bytes.get(at), u64_at(bytes, at + 1)) else {
            return Err(at);
        };
        let start = at + 9;
        let Some(end) = usize::try_from(len)
            .ok()
            .and_then(|l| start.checked_add(l))
            .filter(|&e| e <= bytes.len())
        else {
            return Err(at);
        };
        out.push((at, opcode, &bytes[start..end]));
        at = end;
    }
    Ok(out)
}

/// The summary section's records, when the footer points at one.
#[derive(Default)]
pub(super) struct SummaryIndex {
    pub(super) schemas: BTreeMap<u16, Arc<SchemaInfo>>,
    pub(super) channels: Vec<mcap::records::Channel>,
    /// chunk offset, first and last log time (ns), by offset
    pub(super) chunk_starts: Vec<(u64, u64, u64)>,
    /// offsets of the chunks whose index lists no message index (they hold no messages)
    pub(super) empty_chunks: Vec<u64>,
    pub(super) metadata: Vec<(u64, String)>,
    pub(super) messages: Option<u64>,
}

pub(super) fn summary_index(bytes: &[u8], start: usize, end: usize) -> Option<SummaryIndex> {
    let recs = records(bytes.get(start..end)?).ok()?;
    let mut s = SummaryIndex::default();
    for (_, opcode, body) in recs {
        match parse(opcode, body).ok()? {
            Record::Schema { header, data } => {
                s.schemas.insert(
                    header.id,
                    Arc::new(SchemaInfo {
                        name: header.name,
                        encoding: header.encoding,
                        data: data.into_owned(),
                    }),
                );
            }
            Record::Channel(c) => s.channels.push(c),
            Record::ChunkIndex(c) => {
                if c.message_index_offsets.is_empty() {
                    s.empty_chunks.push(c.chunk_start_offset);
                }
                s.chunk_starts.push((
                    c.chunk_start_offset,
                    c.message_start_time,
                    c.message_end_time,
                ))
            }
            Record::MetadataIndex(m) => s.metadata.push((m.offset, m.name)),
            Record::Statistics(st) => s.messages = Some(st.message_count),
            _ => {}
        }
    }
    s.chunk_starts.sort_unstable();
    Some(s)
}

/// The channel table as records are read.
#[derive(Default)]
pub(super) struct Channels {
    pub(super) schemas: BTreeMap<u16, Arc<SchemaInfo>>,
    pub(super) channels: BTreeMap<u16, Arc<ChannelInfo>>,
}

impl Channels {
    pub(super) fn schema(&mut self, id: u16, info: SchemaInfo) {
        self.schemas.entry(id).or_insert_with(|| Arc::new(info));
    }
    pub(super) fn channel(&mut self, c: mcap::records::Channel) {
        let schema = self.schemas.get(&c.schema_id).cloned();
        self.channels.entry(c.id).or_insert_with(|| {
            Arc::new(ChannelInfo {
                id: c.id,
                topic: c.topic,
                message_encoding: c.message_encoding,
                metadata: c.metadata,
                schema,
            })
        });
    }
}

/// A chunk's fields (MCAP spec): start and end time, uncompressed size and CRC, compression,
/// records.
pub(super) struct ChunkFields<'a> {
    pub(super) uncompressed: u64,
    pub(super) crc: u32,
    pub(super) compression: &'a [u8],
    pub(super) records: &'a [u8],
}

pub(super) fn chunk_fields(body: &[u8]) -> Result<ChunkFields<'_>, String> {
    fields_fit(op::CHUNK, body)?;
    let bad = || "its header does not parse".to_owned();
    let clen = u32_at(body, 28).ok_or_else(bad)? as usize;
    let compression = body.get(32..32 + clen).ok_or_else(bad)?;
    let rlen = u64_at(body, 32 + clen).ok_or_else(bad)?;
    let rstart = 40 + clen;
    let records = usize::try_from(rlen)
        .ok()
        .and_then(|n| body.get(rstart..rstart.checked_add(n)?))
        .ok_or_else(bad)?;
    Ok(ChunkFields {
        uncompressed: u64_at(body, 16).ok_or_else(bad)?,
        crc: u32_at(body, 24).ok_or_else(bad)?,
        compression,
        records,
    })
}

/// The decompressed, CRC-checked records of a chunk, or why not.
pub(super) fn chunk_records(c: &ChunkFields<'_>) -> Result<Vec<u8>, String> {
    if c.uncompressed > MAX_CHUNK_BYTES {
        return Err(format!(
            "it claims {} uncompressed bytes (limit {MAX_CHUNK_BYTES})",
            c.uncompressed
        ));
    }
    let data = match c.compression {
        b"" => c.records.to_vec(),
        b"zstd" => zstd::bulk::decompress(c.records, c.uncompressed as usize)
            .map_err(|e| format!("its records do not decompress ({e})"))?,
        other => {
            return Err(format!(
                "unknown compression `{}`",
                String::from_utf8_lossy(other).escape_debug()
            ))
        }
    };
    if data.len() as u64 != c.uncompressed {
        return Err(format!(
            "its records decompress to {} bytes, its header says {}",
            data.len(),
            c.uncompressed
        ));
    }
    let computed = crc32fast::hash(&data);
    if c.crc != 0 && c.crc != computed {
        return Err(format!(
            "CRC mismatch (stored {:#010x}, computed {computed:#010x} over its decompressed records)",
            c.crc
        ));
    }
    Ok(data)
}
