//! A bounds check of an MCAP file's records before the `mcap` crate parses them.
//!
//! The `mcap` crate (0.26) allocates what a record *claims* before it checks the claim against
//! the input: a 64-byte file whose header says its profile string is 4 GB long makes it reserve
//! 4 GB, and a chunk claiming 6.7e15 uncompressed bytes makes it reserve those and abort the
//! process (both found by the `log_reader` fuzz target; `fuzz/regressions/log_reader/`). This
//! module walks the records first — the data section and the summary section, and the records
//! inside every chunk — and refuses a file in which any length field exceeds what holds it:
//!
//! - a record's length may run past the end of the file (a killed run's cut last record: the
//!   walk stops there, as the reader does);
//! - inside a record, every string, byte array and map length is ≤ the bytes left in the record;
//! - a chunk's uncompressed size is ≤ [`MAX_CHUNK_BYTES`] (smqt writes chunks of ≤ 1 MiB:
//!   `mcap_log/mod.rs`), its compression is `""` or `"zstd"`, and its records decompress to at
//!   most that size.
//!
//! Record layouts are those of the MCAP specification (mcap.dev/spec): opcode `u8`, length `u64`
//! little-endian, body; strings are `u32` length + UTF-8, maps `u32` byte length + entries.
//! Cost: one pass over the file and one zstd decompression of each chunk (well under the
//! protobuf decoding that follows).

/// The largest uncompressed chunk accepted (bytes). smqt's writer closes a chunk at 1 MiB.
pub const MAX_CHUNK_BYTES: u64 = 64 << 20;

/// Why the bytes cannot be parsed safely: the offset in the file and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unsafe {
    /// Byte offset of the record (in the file, or in the chunk's decompressed records).
    pub offset: u64,
    /// What is wrong.
    pub what: String,
}

impl std::fmt::Display for Unsafe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "record at byte {}: {}", self.offset, self.what)
    }
}

/// One field of a record body.
#[derive(Clone, Copy)]
enum Field {
    /// A fixed number of bytes.
    Fixed(usize),
    /// `u32` length + bytes (a string or a `u32`-prefixed byte array).
    Len32,
    /// `u64` length + bytes.
    Len64,
    /// `u32` byte length + `String → String` entries.
    StringMap,
}

use Field::{Fixed, Len32, Len64, StringMap};

/// The fields a record's body starts with (what follows them is opaque bytes), by opcode.
fn layout(opcode: u8) -> &'static [Field] {
    match opcode {
        0x01 => &[Len32, Len32],                      // header: profile, library
        0x03 => &[Fixed(2), Len32, Len32, Len32],     // schema: id, name, encoding, data
        0x04 => &[Fixed(4), Len32, Len32, StringMap], // channel
        0x05 => &[Fixed(22)],                         // message: ids and times, data
        0x07 => &[Fixed(2), Len32],                   // message index
        0x08 => &[Fixed(32), Len32, Fixed(8), Len32, Fixed(16)], // chunk index
        0x09 => &[Fixed(16), Len32, Len32, Len64, Fixed(4)], // attachment
        0x0A => &[Fixed(40), Len32, Len32],           // attachment index
        0x0B => &[Fixed(42), Len32],                  // statistics
        0x0C => &[Len32, StringMap],                  // metadata
        0x0D => &[Fixed(16), Len32],                  // metadata index
        0x0E => &[Fixed(17)],                         // summary offset
        0x02 => &[Fixed(20)],                         // footer
        0x0F => &[Fixed(4)],                          // data end
        _ => &[],                                     // chunk (below), or unknown
    }
}

fn u32_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?) as u64)
}

fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

/// Checks the fields of one record body; returns the position after them.
fn check_fields(body: &[u8], fields: &[Field]) -> Result<usize, String> {
    let mut at = 0usize;
    let left = |at: usize| (body.len() - at.min(body.len())) as u64;
    for f in fields {
        let (prefix, n) = match *f {
            Fixed(n) => (0, n as u64),
            Len32 | StringMap => (4, u32_at(body, at).ok_or("a length past the record's end")?),
            Len64 => (8, u64_at(body, at).ok_or("a length past the record's end")?),
        };
        if n > left(at + prefix) {
            return Err(format!(
                "a field claims {n} bytes where the record has {} left",
                left(at + prefix)
            ));
        }
        let start = at + prefix;
        if let StringMap = f {
            // entries: key (u32 + bytes), value (u32 + bytes)
            let map = &body[start..start + n as usize];
            let mut p = 0usize;
            while p < map.len() {
                p += check_fields(&map[p..], &[Len32, Len32])?;
            }
        }
        at = start + n as usize;
    }
    Ok(at)
}

/// Checks the records in `bytes` (a file after its magic, or a chunk's decompressed records);
/// `base` is the offset of `bytes` in the file. `chunk_len` is, inside a chunk, the chunk's
/// uncompressed size: no record may claim more than it leaves, and where `bytes` is only the
/// decoded prefix of a cut chunk (shorter than `chunk_len`) the walk stops at the record the
/// prefix ends in. Returns the number of records walked.
fn walk(bytes: &[u8], base: u64, chunk_len: Option<u64>) -> Result<usize, Unsafe> {
    let mut at = 0usize;
    let mut n = 0usize;
    while at + 9 <= bytes.len() {
        let opcode = bytes[at];
        let len = u64_at(bytes, at + 1).unwrap_or(u64::MAX);
        let offset = base + at as u64;
        let left = (bytes.len() - at - 9) as u64;
        if let Some(chunk_len) = chunk_len {
            let room = chunk_len.saturating_sub(at as u64 + 9);
            if len > room {
                return Err(Unsafe {
                    offset,
                    what: format!("claims {len} bytes inside a chunk with {room} left"),
                });
            }
            if len > left {
                break; // a cut chunk's decoded prefix ends inside this record
            }
        }
        if len > left {
            // A cut last record (a killed run): the reader stops here, but it has already begun
            // on it — it adds the claimed length to its read position and starts decompressing
            // a chunk from its header — so bound what is there (fuzz/regressions/log_reader/
            // mcap-cut-chunk-*, mcap-capacity-overflow-*, mcap-linear-reader-543-*).
            if len > MAX_CHUNK_BYTES + CHUNK_HEADER_SLACK {
                return Err(Unsafe {
                    offset,
                    what: format!(
                        "a cut last record claims {len} bytes (limit {})",
                        MAX_CHUNK_BYTES + CHUNK_HEADER_SLACK
                    ),
                });
            }
            if opcode == 0x06 {
                check_cut_chunk(&bytes[at + 9..], offset)?;
            }
            break;
        }
        let body = &bytes[at + 9..at + 9 + len as usize];
        let bad = |what: String| Unsafe { offset, what };
        if opcode == 0x06 {
            if chunk_len.is_some() {
                return Err(bad("a chunk inside a chunk".into()));
            }
            check_chunk(body, offset)?;
        } else {
            check_fields(body, layout(opcode)).map_err(bad)?;
        }
        at += 9 + len as usize;
        n += 1;
    }
    Ok(n)
}

/// Room for a chunk's own fields around its records (bytes): a record longer than
/// [`MAX_CHUNK_BYTES`] plus this holds nothing smqt writes.
const CHUNK_HEADER_SLACK: u64 = 4096;

/// The part of a cut chunk that is present: its uncompressed size and its compression, when
/// their bytes are there, are held to the same bounds as a whole chunk's.
fn check_cut_chunk(present: &[u8], offset: u64) -> Result<(), Unsafe> {
    let bad = |what: String| Unsafe { offset, what };
    if let Some(uncompressed) = u64_at(present, 16) {
        if uncompressed > MAX_CHUNK_BYTES {
            return Err(bad(format!(
                "a cut chunk claims {uncompressed} uncompressed bytes (limit {MAX_CHUNK_BYTES})"
            )));
        }
    }
    if let Some(clen) = u32_at(present, 28) {
        if let Some(compression) = present.get(32..32 + clen as usize) {
            if compression != b"" && compression != b"zstd" {
                return Err(bad(format!(
                    "chunk compression `{}` is not supported (smqt writes zstd)",
                    String::from_utf8_lossy(compression)
                )));
            }
        } else if clen > 4 {
            return Err(bad(format!(
                "a cut chunk's compression name claims {clen} bytes"
            )));
        }
    }
    check_cut_chunk_records(present)
}

/// The records in the present part of a cut chunk: the reader decompresses what is there and
/// reserves each record's claimed length as it goes (fuzz/regressions/log_reader/
/// mcap-cut-chunk-uncompressed-size-2.6e13: a record in the prefix claimed 2.6e13 bytes), so
/// the prefix is decompressed here too (at most the chunk's uncompressed size, ≤
/// [`MAX_CHUNK_BYTES`]) and each record in it may claim at most what that size leaves.
fn check_cut_chunk_records(present: &[u8]) -> Result<(), Unsafe> {
    use std::io::Read;
    let (Some(uncompressed), Some(clen)) = (u64_at(present, 16), u32_at(present, 28)) else {
        return Ok(());
    };
    let start = 32 + clen as usize + 8; // after the compression name and the records' length
    let Some(data) = present.get(start..) else {
        return Ok(());
    };
    let prefix: std::borrow::Cow<[u8]> = match present.get(32..32 + clen as usize) {
        Some(b"zstd") => {
            let mut out = Vec::new();
            if let Ok(decoder) = zstd::stream::read::Decoder::with_buffer(data) {
                // a cut stream ends in an error: what was decoded before it is kept
                let _ = decoder.take(uncompressed).read_to_end(&mut out);
            }
            std::borrow::Cow::Owned(out)
        }
        _ => std::borrow::Cow::Borrowed(data),
    };
    // offsets in the decoded records, as for a whole chunk
    walk(&prefix, 0, Some(uncompressed)).map(|_| ())
}

/// A chunk: start/end times, uncompressed size and CRC, compression, records (`u64` + bytes).
fn check_chunk(body: &[u8], offset: u64) -> Result<(), Unsafe> {
    let bad = |what: String| Unsafe { offset, what };
    let end = check_fields(body, &[Fixed(16), Fixed(12), Len32, Len64]).map_err(bad)?;
    let uncompressed = u64_at(body, 16).unwrap_or(u64::MAX);
    if uncompressed > MAX_CHUNK_BYTES {
        return Err(bad(format!(
            "a chunk claims {uncompressed} uncompressed bytes (limit {MAX_CHUNK_BYTES})"
        )));
    }
    let clen = u32_at(body, 28).unwrap_or(0) as usize;
    let compression = &body[32..32 + clen];
    let records_len = u64_at(body, 32 + clen).unwrap_or(0) as usize;
    let records = &body[end - records_len..end];
    let inner = match compression {
        b"" => {
            if records.len() as u64 != uncompressed {
                return Err(bad(format!(
                    "an uncompressed chunk of {} bytes claims {uncompressed}",
                    records.len()
                )));
            }
            std::borrow::Cow::Borrowed(records)
        }
        b"zstd" => std::borrow::Cow::Owned(
            zstd::bulk::decompress(records, uncompressed as usize)
                .map_err(|e| bad(format!("a zstd chunk does not decompress: {e}")))?,
        ),
        other => {
            return Err(bad(format!(
                "chunk compression `{}` is not supported (smqt writes zstd)",
                String::from_utf8_lossy(other)
            )))
        }
    };
    walk(&inner, 0, Some(inner.len() as u64)).map(|_| ())
}

/// Checks a whole MCAP file in memory (starting with the magic). `Ok` means every length the
/// `mcap` crate will read is bounded by the input.
pub fn check(bytes: &[u8]) -> Result<(), Unsafe> {
    let magic = mcap::MAGIC.len();
    if bytes.len() < magic {
        return Ok(());
    }
    walk(&bytes[magic..], magic as u64, None).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_log::recorder::tests::{recording, temp_dir};
    use crate::mcap_log::McapOptions;
    use crate::record::Recorder;

    #[test]
    fn a_real_log_and_every_prefix_of_it_pass() {
        let path = temp_dir("guard").join("g.mcap");
        let (mut r, _) = recording(&path, McapOptions::default(), 300);
        r.finish().unwrap();
        let log = std::fs::read(&path).unwrap();
        assert_eq!(check(&log), Ok(()));
        // every cut of a valid log is safe (a killed run): the walk stops at the cut record
        for cut in (0..log.len()).step_by(97) {
            assert!(check(&log[..cut]).is_ok(), "cut at {cut}");
        }
    }

    /// A log written without message indexes (optional in the MCAP spec; 3000 frames, 31
    /// chunks, a note and a summary record): the guard accepts it and the reader gets every
    /// frame back (the Python `mcap` 1.6 `make_reader` and `NonSeekingReader` read all 30,001
    /// messages of the same file).
    #[test]
    fn a_log_without_message_indexes_passes_and_reads_back() {
        let path = temp_dir("guard-noidx").join("g.mcap");
        let options = McapOptions {
            message_indexes: false,
            ..McapOptions::default()
        };
        let (mut r, frames) = recording(&path, options, 3000);
        r.note(2.5, crate::record::NoteLevel::Warning, "a note")
            .unwrap();
        r.add_metadata(
            "smqt.summary",
            std::collections::BTreeMap::from([(
                "json".to_owned(),
                "{\"frames\": 3000}".to_owned(),
            )]),
        )
        .unwrap();
        r.finish().unwrap();
        let log = std::fs::read(&path).unwrap();
        assert_eq!(check(&log), Ok(()));
        let back = crate::mcap_log::read_log_bytes(&log).unwrap();
        assert!(!back.truncated);
        assert_eq!(back.frames, frames);
    }

    #[test]
    fn claimed_lengths_beyond_the_input_are_refused() {
        // a header whose profile string claims 4 GB
        let mut b = mcap::MAGIC.to_vec();
        b.push(0x01);
        b.extend_from_slice(&8u64.to_le_bytes());
        b.extend_from_slice(&0xFF00_0000u32.to_le_bytes());
        b.extend_from_slice(&0u32.to_le_bytes());
        let e = check(&b).unwrap_err();
        assert!(e.what.contains("4278190080"), "{e}");
        // a chunk claiming 6.7e15 uncompressed bytes
        let mut c = mcap::MAGIC.to_vec();
        let mut body = vec![0u8; 16];
        body.extend_from_slice(&6_700_000_000_000_000u64.to_le_bytes());
        body.extend_from_slice(&0u32.to_le_bytes());
        body.extend_from_slice(&4u32.to_le_bytes());
        body.extend_from_slice(b"zstd");
        body.extend_from_slice(&0u64.to_le_bytes());
        c.push(0x06);
        c.extend_from_slice(&(body.len() as u64).to_le_bytes());
        c.extend_from_slice(&body);
        let e = check(&c).unwrap_err();
        assert!(e.what.contains("uncompressed"), "{e}");
    }

    /// A cut last chunk whose present part decompresses to a record claiming 2.6e13 bytes
    /// (`fuzz/regressions/log_reader/mcap-cut-chunk-uncompressed-size-2.6e13` found it: the
    /// reader reserves what such a record claims as it decompresses): refused, compressed or
    /// not. The records are 300 kB of noise after the bad header, so the zstd stream has
    /// several blocks and its cut prefix decodes to the header.
    #[test]
    fn a_record_claiming_more_than_a_cut_chunk_holds_is_refused() {
        use rand::{RngCore, SeedableRng};
        let mut records = vec![0x05u8];
        records.extend_from_slice(&25_875_030_474_752u64.to_le_bytes());
        let mut noise = vec![0u8; 300_000];
        rand_chacha::ChaCha8Rng::seed_from_u64(7).fill_bytes(&mut noise);
        records.extend_from_slice(&noise);
        for compression in ["zstd", ""] {
            let data = match compression {
                "zstd" => zstd::bulk::compress(&records, 1).unwrap(),
                _ => records.clone(),
            };
            let mut body = vec![0u8; 16];
            body.extend_from_slice(&(records.len() as u64).to_le_bytes());
            body.extend_from_slice(&0u32.to_le_bytes());
            body.extend_from_slice(&(compression.len() as u32).to_le_bytes());
            body.extend_from_slice(compression.as_bytes());
            body.extend_from_slice(&(data.len() as u64).to_le_bytes());
            body.extend_from_slice(&data);
            let mut file = mcap::MAGIC.to_vec();
            file.push(0x06);
            file.extend_from_slice(&(body.len() as u64).to_le_bytes());
            // the file ends at 60 % of the chunk's records (a killed run's cut last chunk)
            file.extend_from_slice(&body[..body.len() - data.len() * 2 / 5]);
            let e = check(&file).unwrap_err();
            assert!(
                e.what.contains("claims 25875030474752 bytes"),
                "{compression:?}: {e}"
            );
            // the reader gets no further than the guard
            assert!(crate::mcap_log::read_log_bytes(&file).is_err());
        }
    }
}
