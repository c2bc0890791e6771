//! Bounds of an MCAP record's length fields, checked before the `mcap` crate parses a body.
//!
//! The `mcap` crate (0.26) allocates what a record *claims* before it checks the claim against
//! the input: a 64-byte file whose header says its profile string is 4 GB long makes it reserve
//! 4 GB, and a chunk claiming 6.7e15 uncompressed bytes makes it reserve those and abort the
//! process (both found by the `log_reader` fuzz target; `fuzz/regressions/log_reader/`). So the
//! reader ([`super::verify`]) never hands the crate a stream: it frames the records itself, and
//! before each body is parsed [`fields_fit`] checks that every string, byte array and map length
//! in it is ≤ the bytes left in the record; a chunk's uncompressed size is ≤
//! [`MAX_CHUNK_BYTES`] (smqt writes chunks of ≤ 1 MiB: `mcap_log/mod.rs`).
//!
//! Record layouts are those of the MCAP specification (mcap.dev/spec): opcode `u8`, length `u64`
//! little-endian, body; strings are `u32` length + UTF-8, maps `u32` byte length + entries.

/// The largest uncompressed chunk accepted (bytes). smqt's writer closes a chunk at 1 MiB.
pub const MAX_CHUNK_BYTES: u64 = 64 << 20;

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

/// Checks that the length fields of one complete record body (`opcode`, body after the opcode
/// and length) fit in it: what [`super::verify`] runs before the `mcap` crate parses a body.
pub(super) fn fields_fit(opcode: u8, body: &[u8]) -> Result<(), String> {
    let fields: &[Field] = if opcode == 0x06 {
        &[Fixed(16), Fixed(12), Len32, Len64]
    } else {
        layout(opcode)
    };
    check_fields(body, fields).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_log::read_log_bytes;
    use crate::mcap_log::recorder::tests::{recording, temp_dir};
    use crate::mcap_log::McapOptions;
    use crate::record::Recorder;

    #[test]
    fn a_real_log_and_every_prefix_of_it_read() {
        let path = temp_dir("guard").join("g.mcap");
        let (mut r, _) = recording(&path, McapOptions::default(), 300);
        r.finish().unwrap();
        let log = std::fs::read(&path).unwrap();
        assert!(read_log_bytes(&log).is_ok());
        // every cut of a valid log reads or is refused, without panicking (a killed run)
        for cut in (0..log.len()).step_by(97) {
            let _ = read_log_bytes(&log[..cut]);
        }
    }

    /// A log written without message indexes (optional in the MCAP spec; 3000 frames, 31
    /// chunks, a note and a summary record): the reader gets every frame back (the Python
    /// `mcap` 1.6 `make_reader` and `NonSeekingReader` read all 30,001 messages of the same
    /// file).
    #[test]
    fn a_log_without_message_indexes_reads_back() {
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
        let back = read_log_bytes(&log).unwrap();
        assert!(!back.truncated);
        assert!(back.integrity.is_whole(), "{:?}", back.integrity);
        assert_eq!(back.frames, frames);
    }

    #[test]
    fn claimed_lengths_beyond_the_input_are_refused() {
        // a header whose profile string claims 4 GB
        let mut b = Vec::new();
        b.extend_from_slice(&0xFF00_0000u32.to_le_bytes());
        b.extend_from_slice(&0u32.to_le_bytes());
        let e = fields_fit(0x01, &b).unwrap_err();
        assert!(e.contains("4278190080"), "{e}");
        let mut file = mcap::MAGIC.to_vec();
        file.push(0x01);
        file.extend_from_slice(&8u64.to_le_bytes());
        file.extend_from_slice(&b);
        assert!(read_log_bytes(&file).is_err());
        // a chunk claiming 6.7e15 uncompressed bytes: refused, not allocated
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
        c.extend_from_slice(mcap::MAGIC);
        let e = read_log_bytes(&c).unwrap_err().to_string();
        assert!(e.contains("uncompressed"), "{e}");
    }

    /// A cut last chunk whose present part decompresses to a record claiming 2.6e13 bytes
    /// (`fuzz/regressions/log_reader/mcap-cut-chunk-uncompressed-size-2.6e13`): refused without
    /// reserving it, compressed or not.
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
            assert!(read_log_bytes(&file).is_err());
            // whole, the chunk is refused as damaged: its one record runs past its end
            let mut whole = mcap::MAGIC.to_vec();
            whole.push(0x06);
            whole.extend_from_slice(&(body.len() as u64).to_le_bytes());
            whole.extend_from_slice(&body);
            whole.extend_from_slice(mcap::MAGIC);
            assert!(read_log_bytes(&whole).is_err());
        }
    }
}
