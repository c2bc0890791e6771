//! Tests of [`super::walk`] and its checks.
use super::*;
use crate::mcap_log::recorder::tests::{recording, temp_dir};
use crate::mcap_log::{read_log_bytes, recover, McapOptions, ReadError, RECOVERED_METADATA};
use crate::record::Recorder;

/// A finished log of 300 frames in 8-KiB chunks, and its chunk indexes (offset, length,
/// messages) as the `mcap` crate's summary reader gives them: the reference the damage
/// is located against.
/// (offset, length, messages) of each chunk
type Chunks = Vec<(u64, u64, u64)>;

fn log() -> (Vec<u8>, Chunks, Vec<crate::record::Frame>) {
    let path = temp_dir("verify-").join("v.mcap");
    let options = McapOptions {
        chunk_size: 8 << 10,
        ..Default::default()
    };
    let (mut r, frames) = recording(&path, options, 300);
    r.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunks = summary
        .chunk_indexes
        .iter()
        .map(|c| {
            let n = summary.stream_chunk(&bytes, c).unwrap().count();
            (c.chunk_start_offset, c.chunk_length, n as u64)
        })
        .collect();
    (bytes, chunks, frames)
}

fn damaged(bytes: &[u8]) -> Integrity {
    match read_log_bytes(bytes) {
        Err(ReadError::Damaged { integrity, .. }) => *integrity,
        other => panic!("not refused as damaged: {:?}", other.map(|c| c.integrity)),
    }
}

#[test]
fn a_whole_log_passes_every_check() {
    let (bytes, chunks, frames) = log();
    let c = read_log_bytes(&bytes).unwrap();
    assert!(c.integrity.is_whole());
    assert_eq!(c.integrity.chunks, chunks.len());
    assert_eq!(c.integrity.data_crc, Crc::Matches);
    assert_eq!(c.integrity.summary_crc, Crc::Matches);
    assert_eq!(c.frames, frames);
}

/// One bit flipped in the middle of each chunk's compressed records: exactly that chunk is
/// reported (offset and message count as the summary's indexes say), the others read; the
/// recovered copy holds every frame outside that chunk unchanged, says what was dropped, and
/// reads back whole.
#[test]
fn a_flipped_bit_in_a_chunk_is_found_and_only_that_chunk_dropped() {
    let (bytes, chunks, frames) = log();
    assert!(chunks.len() >= 4, "{}", chunks.len());
    let dir = temp_dir("verify-flip-");
    for (k, &(offset, length, messages)) in chunks.iter().enumerate() {
        let mut bad = bytes.clone();
        let at = (offset + length * 3 / 4) as usize;
        bad[at] ^= 0x10;
        let i = damaged(&bad);
        assert_eq!(i.damaged.len(), 1, "chunk {k}: {:?}", i.describe());
        assert_eq!(i.damaged[0].index, k);
        assert_eq!(i.damaged[0].offset, offset);
        assert_eq!(i.damaged[0].messages, Some(messages));
        assert_eq!(i.messages_lost(), messages);
        assert!(matches!(i.data_crc, Crc::Mismatch { .. }));
        let input = dir.join(format!("bad{k}.mcap"));
        std::fs::write(&input, &bad).unwrap();
        let out = dir.join(format!("rec{k}.mcap"));
        let report = recover(&input, &out).unwrap();
        assert_eq!(report.integrity.damaged.len(), 1);
        let back = read_log_bytes(&std::fs::read(&out).unwrap()).unwrap();
        assert!(back.integrity.is_whole());
        for f in &back.frames {
            assert_eq!(f, &frames[f.tick as usize]);
        }
        let total: u64 = chunks.iter().map(|c| c.2).sum();
        assert_eq!(report.messages, total - messages);
        assert!(back.frames.len() <= frames.len());
        let rec = &back.metadata[RECOVERED_METADATA];
        assert_eq!(rec["input_was_whole"], "false");
        assert_eq!(rec["messages_lost"], messages.to_string());
        assert!(rec["dropped_chunks"].contains(&format!("\"offset\":{offset}")));
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A bit flipped in a chunk's header (its uncompressed CRC, its size, its length field),
/// in a metadata record, in the summary section: each refused, each said where.
#[test]
fn flips_outside_the_chunk_records_are_found() {
    let (bytes, chunks, _) = log();
    let (offset, _, messages) = chunks[1];
    let o = offset as usize;
    // the chunk's stored CRC (record: opcode 1, length 8, start 8, end 8, size 8, crc 4)
    let mut bad = bytes.clone();
    bad[o + 9 + 24] ^= 1;
    let i = damaged(&bad);
    assert_eq!(i.damaged.len(), 1);
    assert!(i.damaged[0].why.contains("CRC"), "{}", i.damaged[0].why);
    // its start time: the records are whole, the header disagrees with them
    let mut bad = bytes.clone();
    bad[o + 9] ^= 1;
    let i = damaged(&bad);
    assert!(i.damaged.is_empty());
    assert_eq!(i.damaged_headers.len(), 1, "{:?}", i.describe());
    // its record length: the walk resumes at the next chunk the summary knows
    let mut bad = bytes.clone();
    bad[o + 1 + 5] ^= 0x40;
    let i = damaged(&bad);
    assert_eq!(i.damaged.len(), 1, "{:?}", i.describe());
    assert_eq!(i.damaged[0].offset, offset);
    assert!(i.messages_lost() >= messages, "{:?}", i.describe());
    // the summary section: the data is whole, the summary's CRC is not
    let footer = mcap::read::footer(&bytes).unwrap();
    let mut bad = bytes.clone();
    bad[footer.summary_start as usize + 20] ^= 1;
    let i = damaged(&bad);
    assert!(matches!(i.summary_crc, Crc::Mismatch { .. }));
    assert!(i.damaged.is_empty());
    // the `smqt` metadata record (in the data section, before the first chunk)
    let first = chunks[0].0 as usize;
    let mut bad = bytes.clone();
    bad[first - 5] ^= 1;
    let i = damaged(&bad);
    assert!(
        matches!(i.data_crc, Crc::Mismatch { .. }),
        "{:?}",
        i.describe()
    );
}

/// A killed run's file (no summary, no data end) with a flipped bit: still found by the
/// chunk CRC.
#[test]
fn a_flip_in_a_cut_log_is_found() {
    let (bytes, chunks, _) = log();
    let (offset, length, _) = chunks[2];
    let mut bad = bytes[..chunks[4].0 as usize + 100].to_vec();
    bad[(offset + length / 2) as usize] ^= 4;
    let i = damaged(&bad);
    assert_eq!(i.damaged.len(), 1);
    assert_eq!(i.damaged[0].offset, offset);
    assert_eq!(i.data_crc, Crc::Absent);
}
